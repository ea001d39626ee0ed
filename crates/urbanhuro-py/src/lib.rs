//! # urbanhuro-py
//!
//! The extension module `urbanhuro._core` of the Python package `urbanhuro` (built by maturin
//! from `crates/urbanhuro-py/pyproject.toml`). It is thin: the environments and the runner are
//! the workspace's own ([`urbanhuro_experiment::fleet_env`], [`urbanhuro_experiment::dispatch_env`],
//! [`urbanhuro_experiment::runner`]),
//! and the Python side (`python/urbanhuro/`) adds the PettingZoo and pandas faces. Arrays cross
//! as `bytes` that numpy views without another copy (`np.frombuffer`). Every error becomes a
//! Python `ValueError` with the message the CLI prints; the GIL is released while the simulator
//! runs.

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::pybacked::PyBackedBytes;
use pyo3::types::{PyBytes, PyDict};
use std::path::{Path, PathBuf};
use urbanhuro_experiment::dispatch_env::{DispatchEnv, DispatchStep, PAIR_FEATURES};
use urbanhuro_experiment::fleet_env::{
    EnvError, EnvOptions, FleetEnv, FleetStep, N_ACTIONS, N_FEATURES,
};
use urbanhuro_experiment::frame::Frame;
use urbanhuro_experiment::{records, runner, ExperimentConfig};
use urbanhuro_sim::{CourierPay, RunOutcome};

fn err(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// Reads an experiment file with `key=value` overrides, as `urbanhuro run FILE --set ...`.
fn load(experiment: &str, set: Vec<String>) -> PyResult<ExperimentConfig> {
    ExperimentConfig::load(Path::new(experiment), &set).map_err(err)
}

/// A frame as Python values: (RGB bytes, height, width).
type FrameTuple = Option<(Py<PyBytes>, u32, u32)>;

fn frame_to_py(py: Python<'_>, f: &Option<Frame>) -> FrameTuple {
    f.as_ref()
        .map(|f| (PyBytes::new(py, &f.rgb).unbind(), f.height, f.width))
}

/// The runs of an environment class, one per slot of a batch (a Mutex so the class may be
/// shared with other Python threads; `&mut self` methods reach it without locking).
struct Runs<E> {
    runs: std::sync::Mutex<Vec<Option<E>>>,
}

impl<E: Send> Runs<E> {
    fn new(n: usize) -> PyResult<Runs<E>> {
        if n == 0 {
            return Err(err("a batch holds at least one run"));
        }
        Ok(Runs {
            runs: std::sync::Mutex::new((0..n).map(|_| None).collect()),
        })
    }

    /// The options of each run: one run uses the process's thread pool, several runs side by
    /// side each their share of the cores.
    fn options(&mut self, frame_px: u32) -> EnvOptions {
        let n = self.get().len();
        let cores = std::thread::available_parallelism().map_or(1, |c| c.get());
        EnvOptions {
            frame_px,
            threads: if n == 1 { 0 } else { (cores / n).max(1) },
        }
    }

    fn get(&mut self) -> &mut Vec<Option<E>> {
        self.runs.get_mut().unwrap_or_else(|e| e.into_inner())
    }

    /// Checks that `at` names distinct runs of the batch in increasing order.
    fn check_at(&mut self, at: &[usize]) -> PyResult<()> {
        let n = self.get().len();
        if at.is_empty() || at.windows(2).any(|w| w[0] >= w[1]) || at[at.len() - 1] >= n {
            return Err(err(format!(
                "runs {at:?}: give distinct run indices below {n}, in increasing order"
            )));
        }
        Ok(())
    }

    /// The running runs at `at`, or the error of a step before reset.
    fn running(&mut self, at: &[usize]) -> PyResult<Vec<&mut E>> {
        self.check_at(at)?;
        let mut want = at.iter().peekable();
        let mut out = Vec::with_capacity(at.len());
        for (i, r) in self.get().iter_mut().enumerate() {
            if want.peek() == Some(&&i) {
                want.next();
                out.push(
                    r.as_mut()
                        .ok_or_else(|| err(format!("run {i}: call reset() before step()")))?,
                );
            }
        }
        Ok(out)
    }

    /// Starts the runs at `at` side by side (one thread each, the GIL released) with `start`
    /// and returns their first steps.
    fn start<S: Send>(
        &mut self,
        py: Python<'_>,
        at: &[usize],
        seeds: &[u64],
        start: impl Fn(u64) -> Result<(E, S), EnvError> + Sync,
    ) -> PyResult<Vec<S>> {
        self.check_at(at)?;
        if seeds.len() != at.len() {
            return Err(err(format!("{} seeds for {} runs", seeds.len(), at.len())));
        }
        for &i in at {
            self.get()[i] = None;
        }
        let started = py.allow_threads(|| {
            std::thread::scope(|s| {
                let handles: Vec<_> = seeds
                    .iter()
                    .map(|&seed| {
                        let start = &start;
                        s.spawn(move || start(seed))
                    })
                    .collect();
                handles
                    .into_iter()
                    .map(|h| {
                        h.join()
                            .unwrap_or_else(|_| Err(EnvError::Other("a run panicked".into())))
                    })
                    .collect::<Vec<_>>()
            })
        });
        let mut firsts = Vec::with_capacity(at.len());
        for (&i, r) in at.iter().zip(started) {
            let (env, first) = r.map_err(err)?;
            self.get()[i] = Some(env);
            firsts.push(first);
        }
        Ok(firsts)
    }
}

/// One step as Python values: (obs bytes, mask bytes, active bytes, reward bytes, minute, done,
/// frame).
type StepTuple = (
    Py<PyBytes>,
    Py<PyBytes>,
    Py<PyBytes>,
    Py<PyBytes>,
    u32,
    bool,
    FrameTuple,
);

// numpy reads the arrays as little-endian ("<f4").
#[cfg(not(target_endian = "little"))]
compile_error!("the Python package hands f32 arrays over as little-endian bytes");

/// An `f32` array as the bytes numpy views as `"<f4"`.
fn f32_bytes<'py>(py: Python<'py>, v: &[f32]) -> Bound<'py, PyBytes> {
    PyBytes::new(py, bytemuck::cast_slice(v))
}

/// A `bool` array as bytes of 0 and 1.
fn bool_bytes<'py>(py: Python<'py>, v: &[bool]) -> Bound<'py, PyBytes> {
    PyBytes::new_with(py, v.len(), |b| {
        for (o, &x) in b.iter_mut().zip(v) {
            *o = x as u8;
        }
        Ok(())
    })
    .expect("filling bytes cannot fail")
}

fn to_py(py: Python<'_>, s: &FleetStep) -> StepTuple {
    (
        f32_bytes(py, &s.obs).unbind(),
        bool_bytes(py, &s.mask).unbind(),
        bool_bytes(py, &s.active).unbind(),
        f32_bytes(py, &s.reward).unbind(),
        s.minute,
        s.done,
        frame_to_py(py, &s.frame),
    )
}

/// The robot fleets of a batch of runs (one run for `urbanhuro.RobotFleetEnv`, several for
/// `urbanhuro.RobotFleetVecEnv`), stepped side by side from Python.
#[pyclass(module = "urbanhuro._core")]
struct FleetCore {
    cfg: ExperimentConfig,
    model: String,
    rvs: usize,
    frame_px: u32,
    runs: Runs<FleetEnv>,
}

#[pymethods]
impl FleetCore {
    #[new]
    #[pyo3(signature = (experiment, model, rvs, set, runs=1, frame_px=0))]
    fn new(
        experiment: &str,
        model: String,
        rvs: usize,
        set: Vec<String>,
        runs: usize,
        frame_px: u32,
    ) -> PyResult<FleetCore> {
        Ok(FleetCore {
            cfg: load(experiment, set)?,
            model,
            rvs,
            frame_px,
            runs: Runs::new(runs)?,
        })
    }

    /// Starts fresh runs at the batch indices `at` with `seeds` and returns their first steps.
    fn reset(
        &mut self,
        py: Python<'_>,
        at: Vec<usize>,
        seeds: Vec<u64>,
    ) -> PyResult<Vec<StepTuple>> {
        let (cfg, model, rvs) = (&self.cfg, self.model.as_str(), self.rvs);
        let opts = self.runs.options(self.frame_px);
        let firsts = self.runs.start(py, &at, &seeds, |seed| {
            FleetEnv::start(cfg, model, rvs, seed, opts)
        })?;
        Ok(firsts.iter().map(|s| to_py(py, s)).collect())
    }

    /// Applies one action per robot (int64 little-endian bytes) to each run of `at` and returns
    /// their next steps, the runs moving side by side.
    fn step(
        &mut self,
        py: Python<'_>,
        at: Vec<usize>,
        actions: Vec<PyBackedBytes>,
    ) -> PyResult<Vec<StepTuple>> {
        if actions.len() != at.len() {
            return Err(err(format!(
                "{} action arrays for {} runs",
                actions.len(),
                at.len()
            )));
        }
        let mut acts = Vec::with_capacity(at.len());
        for a in &actions {
            if !a.len().is_multiple_of(8) {
                return Err(err("actions must be int64 values"));
            }
            acts.push(
                a.chunks_exact(8)
                    .map(|c| i64::from_le_bytes(c.try_into().expect("8 bytes")))
                    .collect::<Vec<i64>>(),
            );
        }
        let mut envs = self.runs.running(&at)?;
        let refs: Vec<&[i64]> = acts.iter().map(Vec::as_slice).collect();
        let steps = py
            .allow_threads(|| FleetEnv::step_all(&mut envs, &refs))
            .map_err(err)?;
        Ok(steps.iter().map(|s| to_py(py, s)).collect())
    }

    /// Robots in each run.
    #[getter]
    fn robots(&self) -> usize {
        self.rvs
    }

    /// State-vector length (DSRQN's state, 71 values).
    #[getter]
    fn features(&self) -> usize {
        N_FEATURES
    }

    /// Actions per robot (8 moves, then stay).
    #[getter]
    fn actions(&self) -> usize {
        N_ACTIONS
    }

    /// The headline metrics of run `at` once it has ended (None while it runs).
    #[pyo3(signature = (at=0))]
    fn metrics<'py>(&self, py: Python<'py>, at: usize) -> PyResult<Option<Bound<'py, PyDict>>> {
        let guard = self.runs.runs.lock().unwrap_or_else(|e| e.into_inner());
        metrics_dict(
            py,
            guard
                .get(at)
                .and_then(Option::as_ref)
                .and_then(|e| e.outcome()),
        )
    }
}

/// A run's headline metrics as a dict (None while it runs).
fn metrics_dict<'py>(
    py: Python<'py>,
    outcome: Option<&RunOutcome>,
) -> PyResult<Option<Bound<'py, PyDict>>> {
    let Some(o) = outcome else {
        return Ok(None);
    };
    let d = PyDict::new(py);
    let m = &o.metrics;
    d.set_item("orders_created", m.orders_created)?;
    d.set_item("delivered_on_time", m.delivered_on_time)?;
    d.set_item("delivered_late", m.delivered_late)?;
    d.set_item("overdue", m.overdue)?;
    d.set_item("overdue_per_hour", m.overdue_per_hour())?;
    d.set_item("coverage_cells", m.coverage_cells)?;
    d.set_item("rv_coverage_cells", m.rv_coverage_cells)?;
    d.set_item("courier_income_per_hour", m.courier_income_per_hour())?;
    d.set_item("event_hash", format!("{:016x}", o.event_hash))?;
    Ok(Some(d))
}

/// One dispatch step as Python values: (pairs bytes, mask bytes, len, reward, overdue, minute,
/// done, frame).
type DispatchTuple = (
    Py<PyBytes>,
    Py<PyBytes>,
    usize,
    f64,
    u64,
    u32,
    bool,
    FrameTuple,
);

fn dispatch_to_py(py: Python<'_>, s: &DispatchStep) -> DispatchTuple {
    (
        f32_bytes(py, &s.pairs).unbind(),
        bool_bytes(py, &s.mask).unbind(),
        s.len,
        s.reward,
        s.overdue,
        s.minute,
        s.done,
        frame_to_py(py, &s.frame),
    )
}

/// The dispatch layers of a batch of runs (one for `urbanhuro.DispatchEnv`, several for
/// `urbanhuro.DispatchVecEnv`), stepped side by side from Python.
#[pyclass(module = "urbanhuro._core")]
struct DispatchCore {
    cfg: ExperimentConfig,
    model: String,
    rvs: usize,
    max_pairs: usize,
    frame_px: u32,
    runs: Runs<DispatchEnv>,
}

#[pymethods]
impl DispatchCore {
    #[new]
    #[pyo3(signature = (experiment, model, rvs, max_pairs, set, runs=1, frame_px=0))]
    fn new(
        experiment: &str,
        model: String,
        rvs: usize,
        max_pairs: usize,
        set: Vec<String>,
        runs: usize,
        frame_px: u32,
    ) -> PyResult<DispatchCore> {
        Ok(DispatchCore {
            cfg: load(experiment, set)?,
            model,
            rvs,
            max_pairs,
            frame_px,
            runs: Runs::new(runs)?,
        })
    }

    /// Starts fresh runs at the batch indices `at` with `seeds` and returns their first slots
    /// with candidates.
    fn reset(
        &mut self,
        py: Python<'_>,
        at: Vec<usize>,
        seeds: Vec<u64>,
    ) -> PyResult<Vec<DispatchTuple>> {
        let (cfg, model, rvs, p) = (&self.cfg, self.model.as_str(), self.rvs, self.max_pairs);
        let opts = self.runs.options(self.frame_px);
        let firsts = self.runs.start(py, &at, &seeds, |seed| {
            DispatchEnv::start(cfg, model, rvs, seed, p, opts)
        })?;
        Ok(firsts.iter().map(|s| dispatch_to_py(py, s)).collect())
    }

    /// Assigns the picked rows (a list of row indices per run of `at`) and runs each to its
    /// next slot, side by side.
    fn step(
        &mut self,
        py: Python<'_>,
        at: Vec<usize>,
        picks: Vec<Vec<usize>>,
    ) -> PyResult<Vec<DispatchTuple>> {
        if picks.len() != at.len() {
            return Err(err(format!(
                "{} pick lists for {} runs",
                picks.len(),
                at.len()
            )));
        }
        let mut envs = self.runs.running(&at)?;
        let refs: Vec<&[usize]> = picks.iter().map(Vec::as_slice).collect();
        let steps = py
            .allow_threads(|| DispatchEnv::step_all(&mut envs, &refs))
            .map_err(err)?;
        Ok(steps.iter().map(|s| dispatch_to_py(py, s)).collect())
    }

    /// Features per pair.
    #[getter]
    fn pair_features(&self) -> usize {
        PAIR_FEATURES
    }

    /// The headline metrics of run `at` once it has ended (None while it runs).
    #[pyo3(signature = (at=0))]
    fn metrics<'py>(&self, py: Python<'py>, at: usize) -> PyResult<Option<Bound<'py, PyDict>>> {
        let guard = self.runs.runs.lock().unwrap_or_else(|e| e.into_inner());
        metrics_dict(
            py,
            guard
                .get(at)
                .and_then(Option::as_ref)
                .and_then(|e| e.outcome()),
        )
    }
}

/// Runs a sweep as `urbanhuro run` does; writes its records into `out` (when given) and
/// returns `summary.csv` as text.
#[pyfunction]
#[pyo3(signature = (experiment, out, set, jobs))]
fn run(
    py: Python<'_>,
    experiment: &str,
    out: Option<PathBuf>,
    set: Vec<String>,
    jobs: Option<usize>,
) -> PyResult<String> {
    let cfg = load(experiment, set)?;
    let jobs = jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    py.allow_threads(|| -> Result<String, String> {
        let recs = runner::run_sweep(&cfg, jobs, &runner::Quiet).map_err(|e| e.to_string())?;
        if let Some(dir) = &out {
            records::write_all(dir, &cfg, &recs)
                .map_err(|e| format!("writing records into {}: {e}", dir.display()))?;
            urbanhuro_experiment::report::build_report(dir, &cfg.name)
                .map_err(|e| e.to_string())?;
        }
        Ok(records::summary_csv(&recs))
    })
    .map_err(err)
}

/// Rebuilds Table I and the plots of a run directory; returns the files written.
#[pyfunction]
fn report(py: Python<'_>, run_dir: PathBuf) -> PyResult<Vec<String>> {
    let title = run_dir
        .file_name()
        .map_or("run".into(), |n| n.to_string_lossy().into_owned());
    let files = py
        .allow_threads(|| urbanhuro_experiment::report::build_report(&run_dir, &title))
        .map_err(err)?;
    Ok(files.iter().map(|f| f.display().to_string()).collect())
}

/// The same run driven from Rust with uniformly random allowed actions (a ChaCha8 stream of
/// `seed`) for at most `steps` steps: `(steps made, robot sub-steps made, seconds)`, the
/// reference of `python -m urbanhuro.bench`.
#[pyfunction]
#[pyo3(signature = (experiment, model, rvs, seed, set, steps))]
fn drive_random(
    py: Python<'_>,
    experiment: &str,
    model: &str,
    rvs: usize,
    seed: u64,
    set: Vec<String>,
    steps: usize,
) -> PyResult<(usize, u64, f64)> {
    use rand::{Rng, SeedableRng};
    let cfg = load(experiment, set)?;
    py.allow_threads(|| {
        let (mut env, mut s) =
            FleetEnv::start(&cfg, model, rvs, seed, EnvOptions::default()).map_err(err)?;
        let n = env.robots();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let (mut made, mut moves) = (0usize, 0u64);
        let t0 = std::time::Instant::now();
        let mut a = vec![0i64; n];
        let mut allowed = Vec::with_capacity(N_ACTIONS);
        while made < steps && !s.done {
            for (i, x) in a.iter_mut().enumerate() {
                allowed.clear();
                allowed.extend((0..N_ACTIONS).filter(|&k| s.mask[i * N_ACTIONS + k]));
                *x = allowed[rng.random_range(0..allowed.len())] as i64;
            }
            moves += s.active.iter().filter(|&&x| x).count() as u64;
            s = env.step(&a).map_err(err)?;
            made += 1;
        }
        Ok((made, moves, t0.elapsed().as_secs_f64()))
    })
}

/// Where the Rust core finds a checkpoint path (as given, else under `URBANHURO_DATA`, else
/// under the workspace it was built in).
#[pyfunction]
fn resolve_checkpoint(path: PathBuf) -> PathBuf {
    urbanhuro_dsrqn::router::resolve_checkpoint(&path)
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<FleetCore>()?;
    m.add_class::<DispatchCore>()?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(report, m)?)?;
    m.add_function(wrap_pyfunction!(drive_random, m)?)?;
    m.add_function(wrap_pyfunction!(resolve_checkpoint, m)?)?;
    m.add("N_FEATURES", N_FEATURES)?;
    m.add("N_ACTIONS", N_ACTIONS)?;
    let (lo, hi) = urbanhuro_dsrqn::features::feature_bounds();
    m.add("FEATURE_LOW", lo.to_vec())?;
    m.add("FEATURE_HIGH", hi.to_vec())?;
    m.add("ROBOT_COLOURS", urbanhuro_experiment::frame::ROBOT.to_vec())?;
    Ok(())
}
