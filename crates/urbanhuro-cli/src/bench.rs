//! `urbanhuro bench ...`: benchmarks that print one JSON object on stdout, so results can be
//! compared side by side and tracked over time. Timing lives here and in `urbanhuro-bench`, never
//! in unit tests; this module parses the arguments and prints.

use anyhow::{bail, Result};
use clap::Subcommand;
use std::path::Path;
use urbanhuro_experiment::ExperimentConfig;

/// Prints a benchmark's JSON object.
fn print(v: serde_json::Value) -> Result<()> {
    println!("{v}");
    Ok(())
}

#[derive(Subcommand)]
pub enum BenchCommand {
    /// A full simulated day of the default scenario with FastD (override with --set, e.g.
    /// `--set sweep.rvs=[1000]` or `--set sim.duration_min=120`).
    Sim {
        /// Override a value of the built-in benchmark experiment.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Also run each model on this experiment file's scenario (same overrides, model, fleet
        /// and seed), side by side, e.g. `experiments/city20km.toml`.
        #[arg(long)]
        against: Option<std::path::PathBuf>,
        /// Print JSON (the only output format; kept for scripts that pass it).
        #[arg(long)]
        json: bool,
    },
    /// DSRQN throughput: gradient steps per second (batch 128) and inference states per second
    /// (batch 4,096), hand-written forward and burn side by side; the hand-written forward and
    /// the train step's target values run on rayon's pool.
    Train {
        /// Seconds per measurement.
        #[arg(long, default_value_t = 3.0)]
        seconds: f64,
        /// Print JSON (the only output format).
        #[arg(long)]
        json: bool,
    },
    /// KSubMR against the exact min-cost-flow optimum on a geometric peak-slot instance.
    Dispatch {
        /// Pending orders.
        #[arg(long, default_value_t = 2000)]
        orders: usize,
        /// Agents in all (couriers + robots).
        #[arg(long, default_value_t = 6200)]
        agents: usize,
        /// How many of the agents are robots.
        #[arg(long, default_value_t = 4000)]
        rvs: usize,
        /// Instance seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Rayon threads for the map phase (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Override a `[ksubmr]` value, e.g. `--set ksubmr.top_n=8`.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Print JSON (the only output format).
        #[arg(long)]
        json: bool,
        /// Also time the rounds on timely dataflow, in one process and in this many processes on
        /// loopback (`distributed` feature; adds the object `distributed` to the output).
        #[arg(long, value_name = "N")]
        processes: Option<usize>,
        /// Worker threads per process for `--processes`.
        #[arg(long, default_value_t = 1)]
        workers: usize,
        /// Rounds timed per setting for `--processes`.
        #[arg(long, default_value_t = 41)]
        reps: usize,
    },
    /// Courier road routing: the route table (`RouteTable`, when the scenario has one) and the
    /// grid A* with landmark bounds against plain Dijkstra on the same cell-move graph for random
    /// cell pairs (times per query, and that they agree), the day's order trips by kind (inside,
    /// outside, crossing the extract: query time, couriers' straight-line progress), and a day of
    /// each of the file's models (its first fleet and seed) with road routing and with
    /// `courier_routing = "grid"`, side by side.
    Roads {
        /// An experiment file with `roads` (default: the Ele.me sample with the shared extract).
        #[arg(default_value = "experiments/eleme.toml")]
        file: std::path::PathBuf,
        /// Random cell pairs to route.
        #[arg(long, default_value_t = 2000)]
        pairs: usize,
        /// Override a value of the file.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Print JSON (the only output format).
        #[arg(long)]
        json: bool,
    },
    /// Trajectory recording (`--trajectories`): every run of the file once without and once with
    /// it, side by side (wall seconds, the overhead, the file's bytes), and the replay page of
    /// the first two models (its bytes).
    Trajectories {
        /// An experiment file (default: the main job's day, with `--set` to narrow it).
        #[arg(default_value = "experiments/quick.toml")]
        file: std::path::PathBuf,
        /// Override a value of the file, e.g. `--set 'sweep.models=["fastd","urbanhuro"]'`.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Print JSON (the only output format).
        #[arg(long)]
        json: bool,
    },
    /// A sweep in one process with `--jobs 1`, then spread over `--processes` processes on
    /// loopback with `--jobs 1` each (`run --distribute runs`), side by side: wall times, their
    /// ratio, and a check that every record is the same (`distributed` feature).
    Sweep {
        /// An experiment file.
        #[arg(default_value = "experiments/quick.toml")]
        file: std::path::PathBuf,
        /// Override a value of the file.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Processes, this one included.
        #[arg(long, default_value_t = 2)]
        processes: usize,
        /// Print JSON (the only output format).
        #[arg(long)]
        json: bool,
    },
    /// A serving process of `bench dispatch --processes` (spawned by it).
    #[command(hide = true)]
    DispatchServe {
        #[command(flatten)]
        cluster: crate::cluster::ClusterArgs,
    },
}

pub fn run(cmd: BenchCommand) -> Result<()> {
    match cmd {
        BenchCommand::Sim {
            set,
            against,
            json: _,
        } => print(urbanhuro_bench::sim::sim(&set, against.as_deref())?),
        BenchCommand::Train { seconds, json: _ } => {
            let b = urbanhuro_dsrqn::bench::bench_train(seconds);
            let v = serde_json::json!({
                "bench": "train",
                "network": format!("[{} -> {} -> {} -> 8]", b.n_features, b.hidden, b.hidden),
                "threads": b.threads,
                "train_batch": 128,
                "infer_batch": 4096,
                "train_steps_per_s": b.train_steps_per_s,
                "burn_adam_train_steps_per_s": b.burn_adam_train_steps_per_s,
                "infer_states_per_s": b.infer_states_per_s,
                "burn_infer_states_per_s": b.burn_infer_states_per_s,
                "infer_path": format!("hand-written f32 MLP ({:?} kernel)", b.kernel),
            });
            println!("{}", serde_json::to_string_pretty(&v)?);
            Ok(())
        }
        BenchCommand::Dispatch {
            orders,
            agents,
            rvs,
            seed,
            threads,
            set,
            json: _,
            processes,
            workers,
            reps,
        } => {
            if rvs > agents {
                bail!("--rvs {rvs} exceeds --agents {agents}");
            }
            let cfg = ExperimentConfig::from_toml_str(
                urbanhuro_bench::sim::SIM_BENCH,
                Path::new("<bench dispatch>"),
                &set,
            )?;
            let report = urbanhuro_bench::dispatch::bench_dispatch(
                orders,
                agents,
                rvs,
                seed,
                threads,
                &cfg.policy.ksubmr,
            );
            let mut out = serde_json::to_value(&report)?;
            if let Some(processes) = processes {
                let b = crate::bench_dist::DistBench {
                    orders,
                    agents,
                    rvs,
                    seed,
                    workers,
                    processes,
                    reps,
                };
                let d = crate::bench_dist::run(&b, &cfg.policy.ksubmr)?;
                out["distributed"] = d;
            }
            println!("{}", serde_json::to_string(&out)?);
            Ok(())
        }
        BenchCommand::Roads {
            file,
            pairs,
            set,
            json: _,
        } => print(urbanhuro_bench::sim::roads(&file, pairs, &set)?),
        BenchCommand::Trajectories { file, set, json: _ } => {
            print(urbanhuro_bench::sim::trajectories(&file, &set)?)
        }
        BenchCommand::Sweep {
            file,
            set,
            processes,
            json: _,
        } => {
            println!("{}", crate::bench_dist::sweep(&file, &set, processes)?);
            Ok(())
        }
        BenchCommand::DispatchServe { cluster } => crate::cluster::serve(&cluster),
    }
}
