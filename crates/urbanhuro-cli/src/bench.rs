//! `urbanhuro bench ...`: benchmarks that print one JSON object on stdout, so results can be
//! compared side by side and tracked over time. Timing lives here, never in unit tests.

use anyhow::{bail, Result};
use clap::Subcommand;
use std::path::Path;
use std::time::Instant;
use urbanhuro_experiment::records::stats;
use urbanhuro_experiment::runner::{self, Quiet};
use urbanhuro_experiment::ExperimentConfig;

#[derive(Subcommand)]
pub enum BenchCommand {
    /// A full simulated day of the default scenario with FastD (override with --set, e.g.
    /// `--set sweep.rvs=[1000]` or `--set sim.duration_min=120`).
    Sim {
        /// Override a value of the built-in benchmark experiment.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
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
    /// cell pairs (times per query, and that they agree), and a FastD day of the file with road
    /// routing and with `courier_routing = "grid"`, side by side.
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

/// The built-in benchmark experiment: default scenario, FastD, 4,000 robots, one day.
const SIM_BENCH: &str = r#"
name = "bench-sim"
[sweep]
models = ["fastd"]
rvs = [4000]
seeds = [1]
"#;

/// Peak resident set size of this process in MB (Linux `VmHWM`), if known.
pub fn peak_rss_mb() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

pub fn run(cmd: BenchCommand) -> Result<()> {
    match cmd {
        BenchCommand::Sim { set, json: _ } => bench_sim(&set),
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
            let cfg =
                ExperimentConfig::from_toml_str(SIM_BENCH, Path::new("<bench dispatch>"), &set)?;
            let report = urbanhuro_policy::ksubmr::bench::bench_dispatch(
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
        } => bench_roads(&file, pairs, &set),
        BenchCommand::Trajectories { file, set, json: _ } => bench_trajectories(&file, &set),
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

fn bench_sim(set: &[String]) -> Result<()> {
    let cfg = ExperimentConfig::from_toml_str(SIM_BENCH, Path::new("<bench sim>"), set)?;
    let specs = runner::plan(&cfg);
    if specs.len() != 1 {
        bail!(
            "bench sim runs exactly one model, fleet size and seed; the overrides give {} runs",
            specs.len()
        );
    }
    let spec = &specs[0];
    let t0 = Instant::now();
    let scenario = runner::build_scenario(&cfg, spec.seed, spec.rvs)?;
    let scenario_s = t0.elapsed().as_secs_f64();
    let record = runner::run_one(&cfg, &scenario, spec, &Quiet)?;
    let steps: Vec<f64> = record
        .outcome
        .timings
        .iter()
        .map(|t| t.total_s * 1e3)
        .collect();
    let (mean, p50, p99) = stats(steps);
    let out = serde_json::json!({
        "bench": "sim",
        "model": spec.model.name(),
        "slots": record.outcome.timings.len(),
        "wall_s": record.wall_s,
        "scenario_s": scenario_s,
        "rvs": spec.rvs,
        "couriers": scenario.couriers.len(),
        "orders": record.outcome.counts.total,
        "events": record.outcome.events,
        "step_ms_mean": mean,
        "step_ms_p50": p50,
        "step_ms_p99": p99,
        "peak_rss_mb": peak_rss_mb(),
        "threads": rayon::current_num_threads(),
    });
    println!("{out}");
    Ok(())
}

fn bench_roads(file: &Path, pairs: usize, set: &[String]) -> Result<()> {
    use rand::{Rng, SeedableRng};
    let text = std::fs::read_to_string(file)?;
    let mut set = set.to_vec();
    set.push("sweep.models=[\"fastd\"]".into());
    let cfg = ExperimentConfig::from_toml_str(&text, file, &set)?;
    let spec = runner::plan(&cfg)
        .into_iter()
        .next()
        .ok_or_else(|| anyhow::anyhow!("the file's sweep is empty"))?;
    let scenario = runner::build_scenario(&cfg, spec.seed, spec.rvs)?;
    let grid = &scenario.grid;
    let Some(roads) = grid.courier_roads.as_ref() else {
        bail!("bench roads needs a scenario with `roads` and courier_routing = \"roads\"");
    };
    let reference = cfg.sim.courier_speed_m_per_min;
    let mut r = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let cells = grid.len() as urbanhuro_sim::CellId;
    let queries: Vec<_> = (0..pairs)
        .map(|_| (r.random_range(0..cells), r.random_range(0..cells)))
        .collect();
    // The same queries three ways: the route table the scenario built (when it has one), the
    // A* with landmark bounds on the same moves without the table, plain Dijkstra.
    let t = Instant::now();
    let table_roads = roads
        .clone()
        .with_table(grid, cfg.scenario.road_options.route_table_max_cells);
    let table_build_s = t.elapsed().as_secs_f64();
    let mut astar_grid = grid.clone();
    let mut plain = roads.clone();
    plain.table = None;
    astar_grid.courier_roads = Some(urbanhuro_data::osm::with_landmarks(plain, grid));
    let time_queries = |g: &urbanhuro_sim::Grid| {
        let t = Instant::now();
        let costs: Vec<Option<f64>> = queries
            .iter()
            .map(|&(a, b)| g.courier_path(a, b, reference).map(|p| p.cost))
            .collect();
        (costs, t.elapsed().as_secs_f64())
    };
    let (table, table_s) = time_queries(grid);
    let (astar, astar_s) = time_queries(&astar_grid);
    let t = Instant::now();
    let graph = urbanhuro_data::osm::CourierMoveGraph::new(grid, roads, reference);
    let graph_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let dijkstra: Vec<Option<f64>> = queries.iter().map(|&(a, b)| graph.cost(a, b)).collect();
    let dijkstra_s = t.elapsed().as_secs_f64();
    let disagree = |found: &[Option<f64>]| {
        found
            .iter()
            .zip(&dijkstra)
            .filter(|(a, d)| match (a, d) {
                (Some(a), Some(d)) => (a - d).abs() > 1e-9 * d.max(1.0),
                (a, d) => a.is_some() != d.is_some(),
            })
            .count()
    };
    // The day with road routing runs on the scenario built above (its couriers have roads, so
    // the file routes them on the roads); the day on the open grid needs its own scenario.
    let day = |c: &ExperimentConfig, sc: &urbanhuro_sim::Scenario| -> Result<(f64, u64)> {
        let rec = runner::run_one(c, sc, &spec, &Quiet)?;
        Ok((rec.wall_s, rec.outcome.metrics.overdue))
    };
    let (roads_s, roads_overdue) = day(&cfg, &scenario)?;
    set.push("scenario.road_options.courier_routing=\"grid\"".into());
    let grid_cfg = ExperimentConfig::from_toml_str(&text, file, &set)?;
    let grid_scenario = runner::build_scenario(&grid_cfg, spec.seed, spec.rvs)?;
    let (grid_s, grid_overdue) = day(&grid_cfg, &grid_scenario)?;
    let per_us = |s: f64| s / pairs.max(1) as f64 * 1e6;
    let out = serde_json::json!({
        "bench": "roads",
        "file": file.display().to_string(),
        "cells": grid.len(),
        "road_moves": roads.road_moves(),
        "pairs": pairs,
        "route_table": roads.table.is_some(),
        "route_table_core_cells": table_roads.table.as_ref().map(|t| t.core_cells()),
        "route_table_build_s": table_build_s,
        "table_us_per_query": per_us(table_s),
        "astar_us_per_query": per_us(astar_s),
        "dijkstra_us_per_query": per_us(dijkstra_s),
        "dijkstra_graph_build_s": graph_s,
        "table_disagreements": disagree(&table),
        "astar_disagreements": disagree(&astar),
        "day_model": spec.model.name(),
        "day_rvs": spec.rvs,
        "day_orders": scenario.orders.len(),
        "day_roads_wall_s": roads_s,
        "day_grid_wall_s": grid_s,
        "day_roads_overdue": roads_overdue,
        "day_grid_overdue": grid_overdue,
        "threads": rayon::current_num_threads(),
    });
    println!("{out}");
    Ok(())
}

fn bench_trajectories(file: &Path, set: &[String]) -> Result<()> {
    let mut cfg = ExperimentConfig::load(file, set)?;
    cfg.record.trajectories = false;
    let mut with = cfg.clone();
    with.record.trajectories = true;
    let mut runs = Vec::new();
    let mut records = Vec::new();
    for spec in runner::plan(&cfg) {
        let scenario = runner::build_scenario(&cfg, spec.seed, spec.rvs)?;
        let plain = runner::run_one(&cfg, &scenario, &spec, &Quiet)?;
        let recorded = runner::run_one(&with, &scenario, &spec, &Quiet)?;
        if plain.outcome.event_hash != recorded.outcome.event_hash {
            bail!("recording changed the run of {}", spec.model.name());
        }
        let bytes = recorded.trajectory.as_ref().map_or(0, Vec::len);
        runs.push(serde_json::json!({
            "model": spec.model.name(),
            "rvs": spec.rvs,
            "seed": spec.seed,
            "slots": plain.outcome.timings.len(),
            "plain_wall_s": plain.wall_s,
            "trajectories_wall_s": recorded.wall_s,
            "overhead_pct": (recorded.wall_s / plain.wall_s - 1.0) * 100.0,
            "trajectory_bytes": bytes,
        }));
        records.push(recorded);
    }
    let dir = tempfile::tempdir()?;
    urbanhuro_experiment::records::write_all(dir.path(), &with, &records)?;
    let page = dir.path().join("replay.html");
    let models: Vec<String> = cfg.sweep.models.iter().take(2).cloned().collect();
    let first = &records[0].spec;
    let sel = urbanhuro_experiment::replay::ReplaySelection {
        models: Some(models),
        rvs: Some(first.rvs as u64),
        seed: Some(first.seed),
    };
    let replay = urbanhuro_experiment::replay::write_replay(dir.path(), &sel, &page)?;
    let out = serde_json::json!({
        "bench": "trajectories",
        "file": file.display().to_string(),
        "runs": runs,
        "replay_models": replay.models,
        "replay_bytes": replay.bytes,
        "threads": rayon::current_num_threads(),
    });
    println!("{out}");
    Ok(())
}
