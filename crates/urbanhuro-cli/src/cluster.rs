//! Cluster mode of `urbanhuro run` (`--workers W --processes N --process I --hostfile FILE`,
//! timely's `-w -n -p -h`), in one of two ways (`--distribute`):
//!
//! - `runs` (the default): the sweep's (model, fleet, seed) runs are spread over every worker
//!   of every process by the task farm of `urbanhuro-distributed` (workers pull the next run as
//!   their threads free up, the longest runs first), each process running `--jobs` at once; process 0 sends
//!   each run its configuration, gathers every record, keeps each in `DIR/partial/` as it
//!   arrives (so `--resume DIR` loses no finished run) and writes the output as an in-process
//!   sweep does. The records are those of `--jobs 1` on one machine, except `wall_s`.
//! - `slots`: process 0 runs the sweep with every KSubMR dispatch round on the timely dataflow
//!   (given to every KSubMR policy at construction, `runner::run_specs`); every other process
//!   serves the map rounds until process 0 is done. Dispatch rules other than KSubMR, the
//!   routers and the world run in process 0. The records are again the in-process ones (the
//!   distributed rounds are bit-identical), except `wall_s`.

use clap::{Args, ValueEnum};
use std::path::PathBuf;

/// What runs one task of a farm ([`farm`]): its payload in, its result out.
pub type Task = std::sync::Arc<dyn Fn(Vec<u8>) -> Result<Vec<u8>, String> + Send + Sync>;

/// What cluster mode spreads over the processes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ValueEnum)]
pub enum Distribute {
    /// Whole runs of the sweep.
    #[default]
    Runs,
    /// The KSubMR map round of every dispatch slot of every run.
    Slots,
}

/// Cluster flags of `urbanhuro run`.
#[derive(Args, Clone, Debug, Default)]
pub struct ClusterArgs {
    /// Distributed KSubMR dispatch: worker threads per process (timely's -w).
    #[arg(long, short = 'w', value_name = "W")]
    pub workers: Option<usize>,
    /// Distributed KSubMR dispatch: number of processes (timely's -n).
    #[arg(long, short = 'n', value_name = "N")]
    pub processes: Option<usize>,
    /// Distributed KSubMR dispatch: index of this process, 0 owns the simulation (timely's -p).
    #[arg(long, short = 'p', value_name = "I")]
    pub process: Option<usize>,
    /// Distributed KSubMR dispatch: host file, one host:port per process, process 0 first
    /// (timely's -h).
    #[arg(long, value_name = "FILE")]
    pub hostfile: Option<PathBuf>,
    /// Distributed KSubMR dispatch: seconds to wait for start-up, for one dispatch round, and
    /// (serving processes) for a heartbeat of process 0 before giving up with an error.
    #[arg(long, value_name = "SECONDS", default_value_t = 30.0)]
    pub cluster_timeout_s: f64,
    /// What the processes share: whole runs of the sweep (`runs`), or the KSubMR map round of
    /// every dispatch slot (`slots`). Every process needs the same value.
    #[arg(long, value_enum, default_value_t = Distribute::Runs)]
    pub distribute: Distribute,
}

impl ClusterArgs {
    /// Whether any cluster flag was given (then dispatch rounds go through timely).
    pub fn is_set(&self) -> bool {
        self.workers.is_some()
            || self.processes.is_some()
            || self.process.is_some()
            || self.hostfile.is_some()
    }

    /// Whether this process only serves dispatch rounds (`--process` above 0).
    pub fn serves(&self) -> bool {
        self.process.unwrap_or(0) > 0
    }
}

#[cfg(feature = "distributed")]
mod imp {
    use super::ClusterArgs;
    use super::Task;
    use anyhow::{anyhow, bail, Context, Result};
    use std::panic::{catch_unwind, AssertUnwindSafe};
    use std::sync::Arc;
    use std::time::{Duration, Instant};
    use urbanhuro_distributed::{farm_lead, farm_serve, read_hostfile, Cluster, ClusterConfig};
    use urbanhuro_experiment::partial;
    use urbanhuro_experiment::runner::{self, RunObserver, RunRecord, RunSpec};
    use urbanhuro_experiment::ExperimentConfig;

    /// The cluster configuration the flags describe.
    pub fn config(args: &ClusterArgs) -> Result<ClusterConfig> {
        let processes = args.processes.unwrap_or(1);
        let addresses = match &args.hostfile {
            Some(p) => read_hostfile(p)?,
            None if processes > 1 => bail!("--processes {processes} needs --hostfile"),
            None => Vec::new(),
        };
        if !(args.cluster_timeout_s.is_finite() && args.cluster_timeout_s > 0.0) {
            bail!("--cluster-timeout-s must be a positive number of seconds");
        }
        let cfg = ClusterConfig {
            workers: args.workers.unwrap_or(1),
            processes,
            process: args.process.unwrap_or(0),
            addresses: if processes > 1 { addresses } else { Vec::new() },
            timeout: Duration::from_secs_f64(args.cluster_timeout_s),
        };
        cfg.validate()?;
        Ok(cfg)
    }

    pub fn serve(args: &ClusterArgs) -> Result<()> {
        let cfg = config(args)?;
        tracing::info!(
            process = cfg.process,
            processes = cfg.processes,
            workers = cfg.workers,
            "serving KSubMR dispatch rounds for process 0"
        );
        urbanhuro_distributed::serve(&cfg)?;
        tracing::info!("process 0 closed the computation");
        Ok(())
    }

    fn panic_text(p: Box<dyn std::any::Any + Send>) -> String {
        p.downcast_ref::<String>()
            .cloned()
            .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
            .unwrap_or_else(|| "a run panicked".into())
    }

    /// Process 0 of `--distribute runs`: `specs` over the cluster's workers; `on_record` sees
    /// each record as it arrives (any order); the records come back in the order of `specs`.
    pub fn sweep_runs(
        cfg: &ExperimentConfig,
        specs: &[RunSpec],
        jobs: usize,
        args: &ClusterArgs,
        on_record: &mut dyn FnMut(&RunRecord) -> Result<()>,
    ) -> Result<Vec<RunRecord>> {
        let cc = config(args)?;
        // The farm hands tasks out in this order as workers free up: the longest runs first
        // (DSRQN's inference dominates, then the fleet size), so none is left for last.
        let cost = |s: &RunSpec| {
            let dsrqn = s.model.runs_dsrqn();
            (s.rvs as u64 + 1) * if dsrqn { 10 } else { 1 }
        };
        let mut order: Vec<usize> = (0..specs.len()).collect();
        order.sort_by_key(|&i| std::cmp::Reverse(cost(&specs[i])));
        let tasks: Vec<Vec<u8>> = order
            .iter()
            .map(|&i| partial::task_payload(cfg, &specs[i]))
            .collect();
        let plan = runner::plan(cfg);
        let mut out: Vec<Option<RunRecord>> = vec![None; specs.len()];
        tracing::info!(
            processes = cc.processes,
            workers = cc.workers,
            runs = specs.len(),
            "spreading the sweep's runs over the cluster"
        );
        farm_lead(&cc, jobs, tasks, run_tasks(), |i, bytes| {
            let r = partial::decode(&bytes, &plan)?;
            on_record(&r).map_err(|e| format!("{e:#}"))?;
            out[order[i]] = Some(r);
            Ok(())
        })?;
        Ok(out.into_iter().map(|r| r.expect("every run")).collect())
    }

    /// Process 0 of a farm of `tasks` on the cluster the flags describe (this process alone
    /// when none is given).
    pub fn farm(
        args: &ClusterArgs,
        jobs: usize,
        tasks: Vec<Vec<u8>>,
        task: super::Task,
        on_result: &mut dyn FnMut(usize, Vec<u8>) -> Result<(), String>,
    ) -> Result<()> {
        let cc = config(args)?;
        farm_lead(&cc, jobs, tasks, task, on_result)?;
        Ok(())
    }

    /// Every other process of a farm.
    pub fn serve_farm(args: &ClusterArgs, jobs: usize, task: super::Task) -> Result<()> {
        let cc = config(args)?;
        farm_serve(&cc, jobs, task)?;
        Ok(())
    }

    /// The task of `--distribute runs`: one run from its configuration and index.
    fn run_tasks() -> Task {
        let tasks = Arc::new(partial::RunTasks::default());
        Arc::new(move |payload: Vec<u8>| tasks.run(&payload))
    }

    /// Every other process of `--distribute runs`.
    pub fn serve_runs(args: &ClusterArgs, jobs: usize) -> Result<()> {
        let cfg = config(args)?;
        tracing::info!(
            process = cfg.process,
            processes = cfg.processes,
            workers = cfg.workers,
            jobs,
            "serving runs of process 0's sweep"
        );
        farm_serve(&cfg, jobs, run_tasks())?;
        tracing::info!("process 0 has every record");
        Ok(())
    }

    /// `--distribute slots`: the ordinary sweep of `specs` (`runner::run_specs`) with the
    /// cluster as the solver of every KSubMR round.
    pub fn sweep(
        cfg: &ExperimentConfig,
        specs: &[RunSpec],
        jobs: usize,
        observer: &dyn RunObserver,
        args: &ClusterArgs,
    ) -> Result<Vec<RunRecord>> {
        let cc = config(args)?;
        let t0 = Instant::now();
        let cluster = Arc::new(Cluster::start(&cc)?);
        tracing::info!(
            processes = cc.processes,
            workers = cc.workers,
            peers = cluster.peers(),
            start_s = format!("{:.2}", t0.elapsed().as_secs_f64()),
            "cluster up: KSubMR dispatch rounds run on timely"
        );
        let solver: Arc<dyn urbanhuro_policy::ksubmr::RoundSolver> = cluster.clone();
        let out = catch_unwind(AssertUnwindSafe(|| {
            runner::run_specs(cfg, specs, jobs, observer, Some(solver))
        }));
        match out {
            Ok(Ok(records)) => {
                tracing::info!(
                    rounds = cluster.rounds(),
                    "KSubMR rounds solved on the cluster"
                );
                Arc::try_unwrap(cluster)
                    .map_err(|_| anyhow!("cluster handle still shared after the sweep"))?
                    .shutdown()
                    .context("closing the cluster")?;
                Ok(records)
            }
            Ok(Err(e)) => Err(e.into()),
            Err(p) => Err(anyhow!("{}", panic_text(p))),
        }
    }
}

/// The same entry points in a build without the `distributed` feature: each refuses with how to
/// rebuild, except [`farm`] without cluster flags, which runs the tasks in this process.
#[cfg(not(feature = "distributed"))]
mod imp {
    use super::{ClusterArgs, Task};
    use anyhow::{anyhow, bail, Result};
    use urbanhuro_experiment::runner::{RunObserver, RunRecord, RunSpec};
    use urbanhuro_experiment::ExperimentConfig;

    const NO_FEATURE: &str = "this `urbanhuro` was built without the `distributed` feature; \
         rebuild with `cargo build --release -p urbanhuro-cli --features distributed`";

    pub fn serve(_: &ClusterArgs) -> Result<()> {
        bail!(NO_FEATURE)
    }

    pub fn sweep(
        _: &ExperimentConfig,
        _: &[RunSpec],
        _: usize,
        _: &dyn RunObserver,
        _: &ClusterArgs,
    ) -> Result<Vec<RunRecord>> {
        bail!(NO_FEATURE)
    }

    pub fn sweep_runs(
        _: &ExperimentConfig,
        _: &[RunSpec],
        _: usize,
        _: &ClusterArgs,
        _: &mut dyn FnMut(&RunRecord) -> Result<()>,
    ) -> Result<Vec<RunRecord>> {
        bail!(NO_FEATURE)
    }

    pub fn serve_runs(_: &ClusterArgs, _: usize) -> Result<()> {
        bail!(NO_FEATURE)
    }

    pub fn farm(
        args: &ClusterArgs,
        _: usize,
        tasks: Vec<Vec<u8>>,
        task: Task,
        on_result: &mut dyn FnMut(usize, Vec<u8>) -> Result<(), String>,
    ) -> Result<()> {
        if args.is_set() {
            bail!(NO_FEATURE)
        }
        for (i, t) in tasks.into_iter().enumerate() {
            let r = task(t).map_err(|e| anyhow!("task {i}: {e}"))?;
            on_result(i, r).map_err(|e| anyhow!(e))?;
        }
        Ok(())
    }

    pub fn serve_farm(_: &ClusterArgs, _: usize, _: Task) -> Result<()> {
        bail!(NO_FEATURE)
    }
}

/// Process 0 of a farm of `tasks` (`urbanhuro train --seeds`): over the cluster the flags
/// describe, or in this process alone when none is given.
pub use imp::farm;
/// Serves dispatch rounds until process 0 is done (`--process` above 0).
pub use imp::serve;
/// Every other process of a farm.
pub use imp::serve_farm;
/// Every other process of `--distribute runs`: runs its share of process 0's sweep.
pub use imp::serve_runs;
/// Process 0 of `--distribute slots`: the sweep of `specs` with distributed KSubMR dispatch.
pub use imp::sweep;
/// Process 0 of `--distribute runs`: `specs` spread over the cluster.
pub use imp::sweep_runs;
