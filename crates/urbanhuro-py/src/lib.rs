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
use pyo3::types::{PyBytes, PyDict};
use std::path::{Path, PathBuf};
use urbanhuro_experiment::dispatch_env::{DispatchEnv, DispatchStep, PAIR_FEATURES};
use urbanhuro_experiment::fleet_env::{FleetEnv, FleetStep, N_ACTIONS, N_FEATURES};
use urbanhuro_experiment::{records, runner, ExperimentConfig};
use urbanhuro_sim::CourierPay;

fn err(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// The run an environment class holds (a Mutex so the class may be shared with other Python
/// threads; `&mut self` methods reach it without locking).
fn held<T>(m: &mut std::sync::Mutex<Option<T>>) -> &mut Option<T> {
    m.get_mut().unwrap_or_else(|e| e.into_inner())
}

/// The running environment, or the error of a step before reset.
fn running<T>(m: &mut std::sync::Mutex<Option<T>>) -> PyResult<&mut T> {
    held(m)
        .as_mut()
        .ok_or_else(|| err("call reset() before step()"))
}

/// Reads an experiment file with `key=value` overrides, as `urbanhuro run FILE --set ...`.
fn load(experiment: &str, set: Vec<String>) -> PyResult<ExperimentConfig> {
    ExperimentConfig::load(Path::new(experiment), &set).map_err(err)
}

/// One step as Python values: (obs bytes, mask bytes, active bytes, reward bytes, minute, done).
type StepTuple = (
    Py<PyBytes>,
    Py<PyBytes>,
    Py<PyBytes>,
    Py<PyBytes>,
    u32,
    bool,
);

fn to_py(py: Python<'_>, s: &FleetStep) -> StepTuple {
    let f32s = |v: &[f32]| -> Vec<u8> { v.iter().flat_map(|x| x.to_le_bytes()).collect() };
    let bools = |v: &[bool]| -> Vec<u8> { v.iter().map(|&b| b as u8).collect() };
    (
        PyBytes::new(py, &f32s(&s.obs)).unbind(),
        PyBytes::new(py, &bools(&s.mask)).unbind(),
        PyBytes::new(py, &bools(&s.active)).unbind(),
        PyBytes::new(py, &f32s(&s.reward)).unbind(),
        s.minute,
        s.done,
    )
}

/// The robot fleet of one run, stepped from Python (`urbanhuro.RobotFleetEnv` wraps it).
#[pyclass(module = "urbanhuro._core")]
struct FleetCore {
    cfg: ExperimentConfig,
    model: String,
    rvs: usize,
    /// The run (a Mutex so the class may be shared with other Python threads).
    env: std::sync::Mutex<Option<FleetEnv>>,
    robots: usize,
}

#[pymethods]
impl FleetCore {
    #[new]
    #[pyo3(signature = (experiment, model, rvs, set))]
    fn new(experiment: &str, model: String, rvs: usize, set: Vec<String>) -> PyResult<FleetCore> {
        Ok(FleetCore {
            cfg: load(experiment, set)?,
            model,
            rvs,
            env: std::sync::Mutex::new(None),
            robots: rvs,
        })
    }

    /// Starts the run of `seed` (a fresh run every time) and returns its first step.
    fn reset(&mut self, py: Python<'_>, seed: u64) -> PyResult<StepTuple> {
        *held(&mut self.env) = None;
        let (cfg, model, rvs) = (&self.cfg, self.model.as_str(), self.rvs);
        let (env, first) = py
            .allow_threads(|| FleetEnv::start(cfg, model, rvs, seed))
            .map_err(err)?;
        self.robots = env.robots();
        *held(&mut self.env) = Some(env);
        Ok(to_py(py, &first))
    }

    /// Applies one action per robot (int64 little-endian bytes) and returns the next step.
    fn step(&mut self, py: Python<'_>, actions: &[u8]) -> PyResult<StepTuple> {
        let env = running(&mut self.env)?;
        if !actions.len().is_multiple_of(8) {
            return Err(err("actions must be int64 values"));
        }
        let a: Vec<i64> = actions
            .chunks_exact(8)
            .map(|c| i64::from_le_bytes(c.try_into().expect("8 bytes")))
            .collect();
        let s = py.allow_threads(|| env.step(&a)).map_err(err)?;
        Ok(to_py(py, &s))
    }

    /// Robots in the run.
    #[getter]
    fn robots(&self) -> usize {
        self.robots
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

    /// The ended run's headline metrics (None while it runs).
    fn metrics<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let guard = self.env.lock().unwrap_or_else(|e| e.into_inner());
        let Some(o) = guard.as_ref().and_then(|e| e.outcome()) else {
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
}

/// One dispatch step as Python values: (pairs bytes, mask bytes, len, reward, overdue, minute,
/// done).
type DispatchTuple = (Py<PyBytes>, Py<PyBytes>, usize, f64, u64, u32, bool);

fn dispatch_to_py(py: Python<'_>, s: &DispatchStep) -> DispatchTuple {
    let pairs: Vec<u8> = s.pairs.iter().flat_map(|x| x.to_le_bytes()).collect();
    let mask: Vec<u8> = s.mask.iter().map(|&b| b as u8).collect();
    (
        PyBytes::new(py, &pairs).unbind(),
        PyBytes::new(py, &mask).unbind(),
        s.len,
        s.reward,
        s.overdue,
        s.minute,
        s.done,
    )
}

/// The dispatch layer of one run, stepped from Python (`urbanhuro.DispatchEnv` wraps it).
#[pyclass(module = "urbanhuro._core")]
struct DispatchCore {
    cfg: ExperimentConfig,
    model: String,
    rvs: usize,
    max_pairs: usize,
    env: std::sync::Mutex<Option<DispatchEnv>>,
}

#[pymethods]
impl DispatchCore {
    #[new]
    #[pyo3(signature = (experiment, model, rvs, max_pairs, set))]
    fn new(
        experiment: &str,
        model: String,
        rvs: usize,
        max_pairs: usize,
        set: Vec<String>,
    ) -> PyResult<DispatchCore> {
        Ok(DispatchCore {
            cfg: load(experiment, set)?,
            model,
            rvs,
            max_pairs,
            env: std::sync::Mutex::new(None),
        })
    }

    /// Starts the run of `seed` and returns its first slot with candidates.
    fn reset(&mut self, py: Python<'_>, seed: u64) -> PyResult<DispatchTuple> {
        *held(&mut self.env) = None;
        let (cfg, model, rvs, p) = (&self.cfg, self.model.as_str(), self.rvs, self.max_pairs);
        let (env, first) = py
            .allow_threads(|| DispatchEnv::start(cfg, model, rvs, seed, p))
            .map_err(err)?;
        *held(&mut self.env) = Some(env);
        Ok(dispatch_to_py(py, &first))
    }

    /// Assigns the picked rows (a list of row indices) and runs to the next slot.
    fn step(&mut self, py: Python<'_>, picks: Vec<usize>) -> PyResult<DispatchTuple> {
        let env = running(&mut self.env)?;
        let s = py.allow_threads(|| env.step(&picks)).map_err(err)?;
        Ok(dispatch_to_py(py, &s))
    }

    /// Features per pair.
    #[getter]
    fn pair_features(&self) -> usize {
        PAIR_FEATURES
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
        let (mut env, mut s) = FleetEnv::start(&cfg, model, rvs, seed).map_err(err)?;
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

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<FleetCore>()?;
    m.add_class::<DispatchCore>()?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(report, m)?)?;
    m.add_function(wrap_pyfunction!(drive_random, m)?)?;
    m.add("N_FEATURES", N_FEATURES)?;
    m.add("N_ACTIONS", N_ACTIONS)?;
    Ok(())
}
