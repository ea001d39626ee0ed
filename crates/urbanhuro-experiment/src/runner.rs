//! Sweeps: the run matrix of an experiment (models x fleet sizes x seeds), run in parallel on a
//! rayon pool of `jobs` threads. Every run is independent and single-owner, so results do not
//! depend on `jobs`; they are returned in matrix order. Every model of a (scenario, seed) sees the
//! same order stream, courier fleet and robot starts: the scenario is built once per seed with the
//! largest fleet of the sweep, and smaller fleets are its prefixes.

use crate::config::ExperimentConfig;
pub use crate::scenario::{build_scenario, build_scenario_with_report};
use crate::scenario::{ScenarioError, ScenarioInputs};
use crate::trajectory::{RunLabel, TrajectoryRecorder};
use rayon::prelude::*;
use std::sync::Arc;
use std::time::Instant;
use urbanhuro_data::mdrplib_solution::{MdrpSolution, SolutionRecorder};
use urbanhuro_policy::ksubmr::RoundSolver;
use urbanhuro_policy::{build_with_solver, ModelKind};
use urbanhuro_sim::{run_to_end, RunOutcome, Scenario, Simulator};

/// One cell of the run matrix.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RunSpec {
    /// Position in the matrix (stable id for progress reporting).
    pub id: usize,
    /// Model.
    pub model: ModelKind,
    /// Robot fleet size.
    pub rvs: usize,
    /// Seed.
    pub seed: u64,
}

impl RunSpec {
    /// The run's model, fleet size and seed: its name in per-run file names.
    pub fn label(&self) -> RunLabel {
        RunLabel {
            model: self.model.name().to_string(),
            rvs: self.rvs as u64,
            seed: self.seed,
        }
    }
}

/// A finished run.
#[derive(Clone, Debug)]
pub struct RunRecord {
    /// What was run.
    pub spec: RunSpec,
    /// What it produced.
    pub outcome: RunOutcome,
    /// Scenario orders outside the simulated window (before start, at or after end).
    pub orders_outside_run: (u64, u64),
    /// Couriers in the scenario.
    pub couriers: usize,
    /// Wall-clock seconds of the run (not deterministic; kept out of hashed results).
    pub wall_s: f64,
    /// The DSRQN checkpoint the model loaded, as configured (`None` for models without DSRQN
    /// robots).
    pub dsrqn_checkpoint: Option<std::path::PathBuf>,
    /// What the scenario's inputs did (set by [`run_sweep`]; written as `load_report.*`).
    pub inputs: Option<Arc<ScenarioInputs>>,
    /// Under MDRP rules, the run as an MDRPLIB solution (written to `mdrp/`).
    pub mdrp: Option<MdrpSolution>,
    /// With `[record] trajectories`, the run's trajectory file (written to `trajectories/`).
    pub trajectory: Option<Vec<u8>>,
}

/// Progress hooks with no-op defaults, so the library never touches the terminal.
pub trait RunObserver: Sync {
    /// A run is about to start with `slots` slots.
    fn started(&self, _spec: &RunSpec, _slots: u32) {}
    /// A run finished a slot.
    fn slot(&self, _spec: &RunSpec) {}
    /// A run finished.
    fn finished(&self, _record: &RunRecord) {}
}

/// Observer that does nothing.
pub struct Quiet;
impl RunObserver for Quiet {}

/// The run matrix of an experiment, in order: models (file order), then fleet sizes, then seeds.
pub fn plan(cfg: &ExperimentConfig) -> Vec<RunSpec> {
    let mut out = Vec::new();
    for model in cfg.models() {
        for &rvs in &cfg.sweep.rvs {
            for &seed in &cfg.sweep.seeds {
                out.push(RunSpec {
                    id: out.len(),
                    model,
                    rvs,
                    seed,
                });
            }
        }
    }
    out
}

/// Errors of a sweep.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The scenario could not be built.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// A run could not start or broke an invariant.
    #[error("run {model} rvs={rvs} seed={seed}: {message}")]
    Run {
        /// Model name.
        model: &'static str,
        /// Fleet size.
        rvs: usize,
        /// Seed.
        seed: u64,
        /// Cause.
        message: String,
    },
}

/// The configuration a sweep runs: `cfg` with the `[sim]` values its inputs replace (MDRPLIB
/// parameters, the road-calibrated courier speed). They come from the files, not the seed, so the
/// first seed's apply to every run; this is also what `resolved.toml` records. Applying them
/// again changes nothing, so rerunning a `resolved.toml` runs the same configuration.
pub fn effective_config(
    cfg: &ExperimentConfig,
    inputs: Option<&ScenarioInputs>,
) -> ExperimentConfig {
    let mut eff = cfg.clone();
    if let Some(i) = inputs {
        i.sim_overrides.apply(&mut eff.sim);
    }
    eff
}

/// Runs one cell of the matrix on a prepared scenario.
pub fn run_one(
    cfg: &ExperimentConfig,
    scenario: &Scenario,
    spec: &RunSpec,
    observer: &dyn RunObserver,
) -> Result<RunRecord, RunError> {
    run_one_with(cfg, scenario, spec, observer, None)
}

/// [`run_one`] with KSubMR's rounds on `solver` (cluster mode).
pub fn run_one_with(
    cfg: &ExperimentConfig,
    scenario: &Scenario,
    spec: &RunSpec,
    observer: &dyn RunObserver,
    solver: Option<Arc<dyn RoundSolver>>,
) -> Result<RunRecord, RunError> {
    let fail = |message: String| RunError::Run {
        model: spec.model.name(),
        rvs: spec.rvs,
        seed: spec.seed,
        message,
    };
    let t0 = Instant::now();
    let mut sim = Simulator::new(scenario, spec.rvs, cfg.sim.clone(), cfg.reward.clone())
        .map_err(|e| fail(e.to_string()))?;
    let mut model = build_with_solver(spec.model, &cfg.policy, spec.seed, solver)
        .map_err(|e| fail(e.to_string()))?;
    observer.started(spec, cfg.sim.duration_min);
    let mut solution = sim
        .city()
        .mdrp()
        .map(|st| SolutionRecorder::new(&st.rules, &sim.city().orders, &scenario.couriers));
    let mut trajectory = cfg
        .record
        .trajectories
        .then(|| TrajectoryRecorder::new(&sim, &spec.label()));
    let outcome = run_to_end(&mut sim, &mut model, |sim, _| {
        if let Some(s) = &mut solution {
            s.observe(sim.events());
        }
        if let Some(t) = &mut trajectory {
            t.observe(sim);
        }
        observer.slot(spec)
    })
    .map_err(|e| fail(e.to_string()))?;
    let record = RunRecord {
        spec: spec.clone(),
        orders_outside_run: sim.orders_outside_run(),
        couriers: scenario.couriers.len(),
        outcome,
        wall_s: t0.elapsed().as_secs_f64(),
        dsrqn_checkpoint: urbanhuro_policy::dsrqn_checkpoint(spec.model, &cfg.policy).cloned(),
        inputs: None,
        mdrp: solution.map(SolutionRecorder::finish),
        trajectory: trajectory.map(TrajectoryRecorder::finish),
    };
    observer.finished(&record);
    Ok(record)
}

/// Runs the whole sweep on `jobs` threads; records come back in matrix order.
pub fn run_sweep(
    cfg: &ExperimentConfig,
    jobs: usize,
    observer: &dyn RunObserver,
) -> Result<Vec<RunRecord>, RunError> {
    run_sweep_with(cfg, jobs, observer, None)
}

/// [`run_sweep`] with every KSubMR round on `solver` (cluster mode's timely dataflow; the rounds
/// are bit-identical to the in-process solve, so the records are too).
pub fn run_sweep_with(
    cfg: &ExperimentConfig,
    jobs: usize,
    observer: &dyn RunObserver,
    solver: Option<Arc<dyn RoundSolver>>,
) -> Result<Vec<RunRecord>, RunError> {
    run_specs(cfg, &plan(cfg), jobs, observer, solver)
}

/// Runs `specs` (a part of `plan(cfg)`, e.g. the runs a resumed sweep still lacks) on `jobs`
/// threads; records come back in the order of `specs`, each the same as in the whole sweep.
pub fn run_specs(
    cfg: &ExperimentConfig,
    specs: &[RunSpec],
    jobs: usize,
    observer: &dyn RunObserver,
    solver: Option<Arc<dyn RoundSolver>>,
) -> Result<Vec<RunRecord>, RunError> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs.max(1))
        .build()
        .map_err(|e| ScenarioError {
            seed: 0,
            message: format!("thread pool: {e}"),
        })?;
    pool.install(|| {
        let runner = SweepRunner::new(cfg)?;
        let mut seeds: Vec<u64> = specs.iter().map(|s| s.seed).collect();
        seeds.sort_unstable();
        seeds.dedup();
        seeds
            .par_iter()
            .try_for_each(|&s| runner.scenario(s).map(|_| ()))?;
        specs
            .par_iter()
            .map(|spec| runner.run(spec, observer, solver.clone()))
            .collect()
    })
}

type Built = Result<(Arc<Scenario>, Arc<ScenarioInputs>), ScenarioError>;

/// The runs of one sweep, one at a time or from many threads: builds each seed's scenario once,
/// when a run first needs it, and runs every spec with the sweep's [`effective_config`] (taken
/// from the first seed of the sweep, which it builds at once). A cluster's processes each hold
/// one and get the same records as one process.
pub struct SweepRunner {
    /// The sweep's configuration, which builds the scenarios.
    base: ExperimentConfig,
    /// The configuration the runs use.
    cfg: ExperimentConfig,
    max_rvs: usize,
    seeds: std::sync::Mutex<std::collections::BTreeMap<u64, Arc<std::sync::OnceLock<Built>>>>,
}

impl SweepRunner {
    /// The runner of `cfg`'s sweep.
    pub fn new(cfg: &ExperimentConfig) -> Result<SweepRunner, RunError> {
        let mut r = SweepRunner {
            base: cfg.clone(),
            cfg: cfg.clone(),
            max_rvs: cfg.sweep.rvs.iter().copied().max().unwrap_or(0),
            seeds: Default::default(),
        };
        if let Some(&first) = cfg.sweep.seeds.iter().min() {
            let (_, inputs) = r.scenario(first)?;
            r.cfg = effective_config(cfg, Some(&inputs));
        }
        Ok(r)
    }

    /// The configuration the runs use (the sweep's, with the inputs' `[sim]` values).
    pub fn config(&self) -> &ExperimentConfig {
        &self.cfg
    }

    /// The scenario of `seed` and what its inputs did, built on first use.
    pub fn scenario(&self, seed: u64) -> Result<(Arc<Scenario>, Arc<ScenarioInputs>), RunError> {
        let cell = {
            let mut seeds = self.seeds.lock().unwrap_or_else(|e| e.into_inner());
            seeds.entry(seed).or_default().clone()
        };
        let built = cell.get_or_init(|| {
            build_scenario_with_report(&self.base, seed, self.max_rvs)
                .map(|b| (Arc::new(b.scenario), Arc::new(b.inputs)))
        });
        built.clone().map_err(RunError::from)
    }

    /// Runs one spec of the sweep.
    pub fn run(
        &self,
        spec: &RunSpec,
        observer: &dyn RunObserver,
        solver: Option<Arc<dyn RoundSolver>>,
    ) -> Result<RunRecord, RunError> {
        let (sc, inputs) = self.scenario(spec.seed)?;
        let mut r = run_one_with(&self.cfg, &sc, spec, observer, solver)?;
        r.inputs = Some(inputs);
        Ok(r)
    }
}
