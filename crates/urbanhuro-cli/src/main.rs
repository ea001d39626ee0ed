//! The `urbanhuro` command: parses arguments, wires the crates together, draws progress bars and
//! maps errors to an exit code. No simulation logic lives here.

use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand};
use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::Mutex;
use urbanhuro_experiment::load::{self, LoadObserver};
use urbanhuro_experiment::mdrp_suite;
use urbanhuro_experiment::partial::{Partial, PartialError};
use urbanhuro_experiment::runner::{self, RunObserver, RunRecord, RunSpec};
use urbanhuro_experiment::{records, ExperimentConfig};
use urbanhuro_sim::CourierPay;

mod bench;
mod bench_dist;
mod cluster;
mod train;

#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

#[derive(Parser)]
#[command(
    name = "urbanhuro",
    version,
    about = "Joint food delivery and urban sensing by couriers and robots (UrbanHuRo, ICRA 2026)"
)]
struct Cli {
    /// More log output (-v: debug, -vv: trace).
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    verbose: u8,
    /// Only errors.
    #[arg(short, long, global = true)]
    quiet: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Args, Clone)]
struct ConfigArgs {
    /// Experiment file (TOML).
    experiment: PathBuf,
    /// Override a value, e.g. `--set sweep.seeds=[1]` or `--set 'sweep.models=["fastd"]'`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
}

/// What `run` and `load` share: the experiment, where its records go, how many runs at once.
#[derive(Args, Clone)]
struct SweepArgs {
    #[command(flatten)]
    config: ConfigArgs,
    /// Output directory (default: runs/<experiment name>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Runs in parallel (never changes results; default: number of cores).
    #[arg(long)]
    jobs: Option<usize>,
}

#[derive(Subcommand)]
enum Command {
    /// Run the sweep an experiment file declares and write its records.
    Run {
        #[command(flatten)]
        sweep: SweepArgs,
        #[command(flatten)]
        cluster: cluster::ClusterArgs,
        /// Also write every run's trajectories (DIR/trajectories/, for `urbanhuro replay`), as
        /// `[record] trajectories = true` does.
        #[arg(long)]
        trajectories: bool,
        /// Finish an interrupted sweep in DIR: run only the runs DIR/partial/ does not hold
        /// (the same file and --set values as the interrupted sweep), then write the records.
        #[arg(long, value_name = "DIR")]
        resume: Option<PathBuf>,
        /// With --resume DIR: run nothing; write the records, Table I and plots of the runs
        /// the interrupted sweep has kept so far into OUT (a look at an unfinished sweep; a
        /// model or fleet with fewer seeds is averaged over those it has).
        #[arg(long, value_name = "OUT", requires = "resume")]
        report_kept: Option<PathBuf>,
    },
    /// Run the sweep once per courier count of the file's `[load] couriers_at_noon` and write
    /// each point's records (DIR/couriers-N/), load.csv and load_overdue_income.{svg,png}.
    Load {
        #[command(flatten)]
        sweep: SweepArgs,
    },
    /// Run the sweep once per MDRPLIB instance of the file's `[suite] instances` and write each
    /// instance's records (DIR/<instance>/), suite.csv and suite.md; with --judge, check every
    /// exported solution with the benchmark's evaluator (fails if one is infeasible).
    Suite {
        #[command(flatten)]
        sweep: SweepArgs,
        /// The MDRPLIB evaluator, `compute_performance_summary.py` (e.g.
        /// ../shared/tools/mdrp-evaluator/compute_performance_summary.py).
        #[arg(long)]
        judge: Option<PathBuf>,
        /// Python 3 with pandas and numpy, to run the evaluator.
        #[arg(long, default_value = "python3")]
        python: PathBuf,
    },
    /// Rebuild Table I and every plot of a run directory from its records (no re-simulation).
    Report {
        /// A directory written by `urbanhuro run`.
        run_dir: PathBuf,
    },
    /// Write a self-contained HTML replay (map, agents, orders, sensing age, hourly curves) of a
    /// run directory's trajectories (a sweep run with `--trajectories`).
    Replay {
        /// A directory written by `urbanhuro run --trajectories`.
        run_dir: PathBuf,
        /// Models side by side, comma-separated (default: UrbanHuRo and one other).
        #[arg(long, value_delimiter = ',')]
        models: Option<Vec<String>>,
        /// Fleet size (default: the smallest recorded).
        #[arg(long)]
        rvs: Option<u64>,
        /// Seed (default: the smallest recorded).
        #[arg(long)]
        seed: Option<u64>,
        /// The HTML file to write.
        #[arg(long)]
        out: PathBuf,
    },
    /// Train DSRQN (KSubMR dispatch active) and write its checkpoints and training curve.
    Train {
        #[command(flatten)]
        config: ConfigArgs,
        /// Output directory (default: runs/<experiment name>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Continue from DIR/train.ckpt (it must match the configuration), or from the previous
        /// checkpoint DIR/train.prev.ckpt when that one is missing, damaged or foreign (with
        /// --seeds: each seed from its DIR/seed-S/)
        #[arg(long)]
        resume: bool,
        /// Train one checkpoint per seed (`[dsrqn] seed`) into DIR/seed-S/, over the cluster
        /// the cluster flags describe, then evaluate each and write DIR/seeds.csv and seeds.md.
        #[arg(long, value_delimiter = ',')]
        seeds: Option<Vec<u64>>,
        /// Held-out seeds the checkpoints of --seeds are evaluated on.
        #[arg(
            long,
            value_delimiter = ',',
            default_value = "101,102,103,104,105,106,107,108,109,110"
        )]
        eval_seeds: Vec<u64>,
        /// Seeds trained (and evaluation runs made) at once in this process (default: cores).
        #[arg(long)]
        jobs: Option<usize>,
        #[command(flatten)]
        cluster: cluster::ClusterArgs,
    },
    /// Rerun the golden experiment and compare its summary (metrics and event-log hashes) with
    /// the stored one; fails on any difference.
    Golden {
        /// The golden experiment.
        #[arg(long, default_value = "experiments/golden.toml")]
        experiment: PathBuf,
        /// The stored summary (default: the experiment's path with `.expected.csv`).
        #[arg(long)]
        expected: Option<PathBuf>,
        /// Rewrite the stored summary instead of checking it (after an intended change).
        #[arg(long)]
        bless: bool,
        /// Runs in parallel (never changes results; default: number of cores).
        #[arg(long)]
        jobs: Option<usize>,
    },
    /// Print the resolved configuration and the run matrix.
    Plan {
        #[command(flatten)]
        config: ConfigArgs,
    },
    /// Generate input files (deterministic by seed; never committed data).
    Gen {
        #[command(subcommand)]
        which: GenCommand,
    },
    /// Benchmarks that print one JSON object.
    Bench {
        #[command(subcommand)]
        which: bench::BenchCommand,
    },
}

/// What `urbanhuro gen` writes.
#[derive(Subcommand, Debug)]
enum GenCommand {
    /// A real-size day in the Ele.me export format, with the published statistics of a real
    /// export of central Shanghai and the faults real exports have (`urbanhuro_data::eleme_gen`);
    /// prints the rows and the faults injected as JSON.
    Eleme {
        /// The CSV file to write.
        #[arg(long)]
        out: PathBuf,
        /// Orders of the day (the real export: 28,194).
        #[arg(long, default_value_t = 28_194)]
        orders: u32,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// The date of `create` (YYYY-MM-DD).
        #[arg(long, default_value = "2024-03-15")]
        date: String,
        /// Write the rows without faults, in time order.
        #[arg(long)]
        no_faults: bool,
    },
}

/// Progress bars: one per running simulation plus an overall bar; hidden when stderr is not a
/// terminal. In a load experiment the runs of every point count toward the overall bar and each
/// run's bar and log line name the point's courier count.
struct Bars {
    multi: MultiProgress,
    total: ProgressBar,
    bars: Mutex<Vec<Option<ProgressBar>>>,
    /// The load point's `couriers_at_noon` (0: not a load experiment).
    couriers_at_noon: AtomicU32,
}

impl Bars {
    fn new(n: usize) -> Bars {
        let target = if std::io::stderr().is_terminal() {
            ProgressDrawTarget::stderr()
        } else {
            ProgressDrawTarget::hidden()
        };
        let multi = MultiProgress::with_draw_target(target);
        let total = multi.add(ProgressBar::new(n as u64));
        total.set_style(
            ProgressStyle::with_template(
                "{prefix:>12} [{bar:30}] {pos}/{len} runs {elapsed_precise}",
            )
            .expect("valid template")
            .progress_chars("=> "),
        );
        total.set_prefix("sweep");
        Bars {
            multi,
            total,
            bars: Mutex::new(vec![None; n]),
            couriers_at_noon: AtomicU32::new(0),
        }
    }

    /// The load point now running, if any.
    fn point(&self) -> Option<u32> {
        Some(self.couriers_at_noon.load(Ordering::Relaxed)).filter(|&n| n > 0)
    }
}

impl LoadObserver for Bars {
    fn point_started(&self, couriers_at_noon: u32, index: usize, points: usize, runs: usize) {
        self.couriers_at_noon
            .store(couriers_at_noon, Ordering::Relaxed);
        let mut bars = self.bars.lock().expect("bars lock");
        if bars.len() < runs {
            bars.resize(runs, None);
        }
        tracing::info!(
            couriers_at_noon,
            point = format!("{}/{points}", index + 1),
            runs,
            "starting load point"
        );
    }
    fn point_written(&self, couriers_at_noon: u32, dir: &std::path::Path) {
        tracing::info!(couriers_at_noon, out = %dir.display(), "wrote load point records");
    }
}

impl RunObserver for Bars {
    fn started(&self, spec: &RunSpec, slots: u32) {
        let pb = self.multi.add(ProgressBar::new(slots as u64));
        pb.set_style(
            ProgressStyle::with_template("{prefix:>24} [{bar:30}] {pos}/{len} min {per_sec}")
                .expect("valid template")
                .progress_chars("=> "),
        );
        let point = self.point().map_or(String::new(), |n| format!("c={n} "));
        pb.set_prefix(format!(
            "{point}{} rv={} s={}",
            spec.model.name(),
            spec.rvs,
            spec.seed
        ));
        self.bars.lock().expect("bars lock")[spec.id] = Some(pb);
    }
    fn slot(&self, spec: &RunSpec) {
        if let Some(pb) = &self.bars.lock().expect("bars lock")[spec.id] {
            pb.inc(1);
        }
    }
    fn finished(&self, r: &RunRecord) {
        if let Some(pb) = self.bars.lock().expect("bars lock")[r.spec.id].take() {
            pb.finish_and_clear();
            self.multi.remove(&pb);
        }
        self.total.inc(1);
        let m = &r.outcome.metrics;
        tracing::info!(
            couriers_at_noon = self.point(),
            model = r.spec.model.name(),
            rvs = r.spec.rvs,
            seed = r.spec.seed,
            orders = r.outcome.counts.total,
            overdue = m.overdue,
            overdue_per_hour = format!("{:.1}", m.overdue_per_hour()),
            coverage = m.coverage_cells,
            income_per_hour = format!("{:.2}", m.courier_income_per_hour()),
            revenue_per_hour = format!("{:.2}", m.courier_revenue_per_hour()),
            wall_s = format!("{:.1}", r.wall_s),
            "run finished"
        );
    }
}

/// The progress bars, and each finished run kept in `DIR/partial/` for `--resume`.
struct Keeping<'a> {
    bars: &'a Bars,
    partial: &'a Partial,
    error: Mutex<Option<PartialError>>,
}

impl<'a> Keeping<'a> {
    fn new(bars: &'a Bars, partial: &'a Partial) -> Keeping<'a> {
        Keeping {
            bars,
            partial,
            error: Mutex::new(None),
        }
    }

    /// The first run that could not be kept, as an error.
    fn check(self) -> Result<()> {
        match self.error.into_inner().unwrap_or_else(|e| e.into_inner()) {
            Some(e) => Err(e.into()),
            None => Ok(()),
        }
    }
}

impl RunObserver for Keeping<'_> {
    fn started(&self, spec: &RunSpec, slots: u32) {
        self.bars.started(spec, slots)
    }
    fn slot(&self, spec: &RunSpec) {
        self.bars.slot(spec)
    }
    fn finished(&self, r: &RunRecord) {
        self.bars.finished(r);
        if let Err(e) = self.partial.save(r) {
            let mut slot = self.error.lock().unwrap_or_else(|e| e.into_inner());
            slot.get_or_insert(e);
        }
    }
}

fn init_logging(verbose: u8, quiet: bool) {
    let level = match (quiet, verbose) {
        (true, _) => "error",
        (false, 0) => "info",
        (false, 1) => "debug",
        _ => "trace",
    };
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(level));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_target(false)
        .init();
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    init_logging(cli.verbose, cli.quiet);
    match dispatch(cli.command) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn load(c: &ConfigArgs) -> Result<ExperimentConfig> {
    Ok(ExperimentConfig::load(&c.experiment, &c.set)?)
}

/// `--jobs`, or every core.
fn jobs_or_cores(jobs: Option<usize>) -> usize {
    jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
}

/// `urbanhuro run`: the sweep in this process or over a cluster, resumable, then the records,
/// Table I and the plots.
fn run_command(
    SweepArgs { config, out, jobs }: SweepArgs,
    cluster: cluster::ClusterArgs,
    trajectories: bool,
    resume: Option<PathBuf>,
    report_kept: Option<PathBuf>,
) -> Result<()> {
    let mut cfg = load(&config)?;
    cfg.record.trajectories |= trajectories;
    let jobs = jobs_or_cores(jobs);
    if cluster.serves() {
        return match cluster.distribute {
            cluster::Distribute::Runs => cluster::serve_runs(&cluster, jobs),
            cluster::Distribute::Slots => cluster::serve(&cluster),
        };
    }
    if resume.is_some() && out.is_some() {
        anyhow::bail!("--resume DIR writes into DIR: give it or --out, not both");
    }
    let out = resume
        .clone()
        .or(out)
        .unwrap_or_else(|| PathBuf::from("runs").join(&cfg.name));
    let partial = Partial::open(&out, &cfg, resume.is_some())?;
    let done = if resume.is_some() {
        partial.load()?
    } else {
        Vec::new()
    };
    if let Some(kept) = report_kept {
        let n = done.len();
        let records = urbanhuro_experiment::partial::merge(&cfg, done, Vec::new())?;
        records::write_all(&kept, &cfg, &records)
            .with_context(|| format!("writing records into {}", kept.display()))?;
        urbanhuro_experiment::report::build_report(&kept, &cfg.name)?;
        tracing::info!(out = %kept.display(), kept = n, of = partial.specs().len(), "wrote the kept runs' records, Table I and plots");
        return Ok(());
    }
    let specs = partial.missing(&done);
    tracing::info!(
        experiment = %cfg.name,
        runs = specs.len(),
        kept = done.len(),
        jobs,
        out = %out.display(),
        "starting sweep"
    );
    let bars = Bars::new(partial.specs().len());
    bars.total.set_length(specs.len() as u64);
    let fresh = match (cluster.is_set(), cluster.distribute) {
        (true, cluster::Distribute::Runs) => {
            cluster::sweep_runs(&cfg, &specs, jobs, &cluster, &mut |r| {
                bars.finished(r);
                Ok(partial.save(r)?)
            })?
        }
        (true, cluster::Distribute::Slots) => {
            let keep = Keeping::new(&bars, &partial);
            let r = cluster::sweep(&cfg, &specs, jobs, &keep, &cluster)?;
            keep.check()?;
            r
        }
        (false, _) => {
            let keep = Keeping::new(&bars, &partial);
            let r = runner::run_specs(&cfg, &specs, jobs, &keep, None)?;
            keep.check()?;
            r
        }
    };
    bars.total.finish_and_clear();
    let records = urbanhuro_experiment::partial::merge(&cfg, done, fresh)?;
    records::write_all(&out, &cfg, &records)
        .with_context(|| format!("writing records into {}", out.display()))?;
    let files = urbanhuro_experiment::report::build_report(&out, &cfg.name)?;
    partial.finish()?;
    tracing::info!(out = %out.display(), files = files.len() + 5, "wrote records, Table I and plots");
    Ok(())
}

/// `urbanhuro load`: the sweep once per courier count, `load.csv` and its figure.
fn load_command(SweepArgs { config, out, jobs }: SweepArgs) -> Result<()> {
    let cfg = load(&config)?;
    let points = load::points(&cfg).with_context(|| format!("{}", config.experiment.display()))?;
    let out = out.unwrap_or_else(|| PathBuf::from("runs").join(&cfg.name));
    let runs = runner::plan(&cfg).len();
    let jobs = jobs_or_cores(jobs);
    tracing::info!(
        experiment = %cfg.name,
        couriers_at_noon = ?points,
        runs = runs * points.len(),
        jobs,
        out = %out.display(),
        "starting load experiment"
    );
    let bars = Bars::new(runs);
    bars.total.set_length((runs * points.len()) as u64);
    let outcome = load::run_load(&cfg, &out, jobs, &bars)
        .with_context(|| format!("load experiment into {}", out.display()))?;
    bars.total.finish_and_clear();
    tracing::info!(
        out = %out.display(),
        files = outcome.files.len(),
        rows = outcome.rows.len(),
        "wrote every point's records, load.csv and the load figure"
    );
    Ok(())
}

/// `urbanhuro suite`: the sweep once per MDRPLIB instance, judged by the benchmark's evaluator.
fn suite_command(
    SweepArgs { config, out, jobs }: SweepArgs,
    judge: Option<PathBuf>,
    python: PathBuf,
) -> Result<()> {
    let cfg = load(&config)?;
    let out = out.unwrap_or_else(|| PathBuf::from("runs").join(&cfg.name));
    let runs = runner::plan(&cfg).len();
    let instances = cfg.suite.as_ref().map_or(0, |s| s.instances.len());
    let jobs = jobs_or_cores(jobs);
    tracing::info!(experiment = %cfg.name, instances, runs = runs * instances, jobs,
        out = %out.display(), "starting MDRPLIB suite");
    let bars = Bars::new(runs);
    bars.total.set_length((runs * instances) as u64);
    let judge = judge.map(|script| mdrp_suite::Judge { python, script });
    let (rows, infeasible) = mdrp_suite::run_suite(&cfg, &out, jobs, &bars, judge.as_ref())
        .with_context(|| format!("MDRPLIB suite into {}", out.display()))?;
    bars.total.finish_and_clear();
    tracing::info!(out = %out.display(), rows, infeasible, "wrote every instance's records, suite.csv and suite.md");
    if infeasible > 0 {
        anyhow::bail!(
            "the evaluator found {infeasible} infeasible solution(s): see {}",
            out.display()
        );
    }
    Ok(())
}

fn dispatch(cmd: Command) -> Result<()> {
    match cmd {
        Command::Run {
            sweep,
            cluster,
            trajectories,
            resume,
            report_kept,
        } => run_command(sweep, cluster, trajectories, resume, report_kept),
        Command::Load { sweep } => load_command(sweep),
        Command::Suite {
            sweep,
            judge,
            python,
        } => suite_command(sweep, judge, python),
        Command::Replay {
            run_dir,
            models,
            rvs,
            seed,
            out,
        } => {
            let sel = urbanhuro_experiment::replay::ReplaySelection { models, rvs, seed };
            let page = urbanhuro_experiment::replay::write_replay(&run_dir, &sel, &out)?;
            tracing::info!(
                out = %out.display(),
                models = %page.models.join(","),
                rvs = page.rvs,
                seed = page.seed,
                mib = format!("{:.1}", page.bytes as f64 / (1 << 20) as f64),
                "wrote replay"
            );
            Ok(())
        }
        Command::Report { run_dir } => {
            let title = run_dir
                .file_name()
                .map_or("run".into(), |n| n.to_string_lossy().into_owned());
            let files = urbanhuro_experiment::report::build_report(&run_dir, &title)?;
            for f in files {
                println!("{}", f.display());
            }
            Ok(())
        }
        Command::Gen {
            which:
                GenCommand::Eleme {
                    out,
                    orders,
                    seed,
                    date,
                    no_faults,
                },
        } => {
            use urbanhuro_data::eleme_gen::{eleme_day, FaultRates};
            let faults = if no_faults {
                FaultRates::none()
            } else {
                FaultRates::default()
            };
            let city = urbanhuro_data::synthetic::SyntheticConfig::default();
            let day = eleme_day(&city, orders, &date, seed, &faults)
                .map_err(|e| anyhow::anyhow!("{e}"))?;
            std::fs::write(&out, &day.csv).with_context(|| format!("writing {}", out.display()))?;
            let json = serde_json::json!({
                "file": out.display().to_string(),
                "rows": day.rows,
                "orders": day.orders,
                "seed": seed,
                "faults": day.faults,
            });
            println!("{json}");
            Ok(())
        }
        Command::Plan { config } => {
            let cfg = load(&config)?;
            println!("{}", cfg.resolved_toml());
            println!("# run matrix: {} runs", runner::plan(&cfg).len());
            println!("# id,model,rvs,seed");
            for s in runner::plan(&cfg) {
                println!("# {},{},{},{}", s.id, s.model.name(), s.rvs, s.seed);
            }
            Ok(())
        }
        Command::Train {
            config,
            out,
            resume,
            seeds,
            eval_seeds,
            jobs,
            cluster,
        } => {
            let cfg = load(&config)?;
            let jobs = jobs_or_cores(jobs);
            match seeds {
                None if !cluster.is_set() => train::run(&cfg, out, resume),
                None => anyhow::bail!("the cluster flags of `train` need --seeds"),
                Some(seeds) => {
                    train::run_seeds(&cfg, out, resume, &seeds, &eval_seeds, jobs, &cluster)
                }
            }
        }
        Command::Bench { which } => bench::run(which),
        Command::Golden {
            experiment,
            expected,
            bless,
            jobs,
        } => {
            let cfg = ExperimentConfig::load(&experiment, &[])?;
            let expected = expected.unwrap_or_else(|| experiment.with_extension("expected.csv"));
            let jobs = jobs_or_cores(jobs);
            urbanhuro_experiment::golden::check_or_bless(&cfg, &expected, bless, jobs)?;
            if bless {
                println!("blessed {}", expected.display());
            } else {
                println!("golden run matches {}", expected.display());
            }
            Ok(())
        }
    }
}
