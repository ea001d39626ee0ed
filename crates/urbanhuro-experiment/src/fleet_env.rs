//! The robot fleet as a multi-agent environment (beyond the paper; what the Python package's
//! `RobotFleetEnv` drives): one step is one simulated sub-step of robot moves (paper Sec. III-B.3,
//! the lower layer's action `a^s`), observed through DSRQN's state vectors, rewarded with Eq. 2's
//! terms per robot, with the configured model's dispatch layer running inside.
//!
//! The simulator calls its router; here the router is the caller. The run goes on a thread of
//! its own whose router hands each sub-step's state to [`FleetEnv::step`]'s caller and waits for
//! the actions, so the simulator, its validation and every event stay exactly as in a sweep:
//! the same seed and the same actions give the same observations and the same records.
//!
//! Layout of a [`FleetStep`] for `n` robots (robot `i` is agent `couriers + i` of the run):
//! `obs` is `n x F` `f32` (DSRQN's features, [`urbanhuro_dsrqn::features`], `F` =
//! [`N_FEATURES`], the state of the shipped networks), `mask` is
//! `n x 9` (moves N, NE, E, SE, S, SW, W, NW allowed, then stay, always allowed: the simulator
//! replaces an unsafe stay by the shortest path), `active` says which robots await a move this
//! sub-step (the others are serving, or the sub-step is not theirs; their actions are ignored),
//! `reward` is each robot's Eq. 2 reward since its previous step (`r_reg + r_nbr` of its moves
//! minus `r_pen` of the slots ended since).

use crate::config::ExperimentConfig;
use crate::frame::Frame;
use crate::runner::{RunError, SweepRunner};
use std::sync::mpsc::{channel, Receiver, Sender};
use std::sync::{Arc, Mutex};
use urbanhuro_dsrqn::features::Featurizer;
pub use urbanhuro_dsrqn::features::N_FEATURES;
use urbanhuro_policy::ModelKind;
use urbanhuro_sim::{
    run_until, AgentIdx, City, Dir, MoveFeedback, Mover, RoutingPolicy, RunOutcome, SensingValue,
    Simulator,
};

/// Actions per robot: the 8 moves in [`Dir::ALL`] order, then stay.
pub const N_ACTIONS: usize = 9;
/// The stay action.
pub const STAY: usize = 8;

/// What the environment shows after a step (or a reset).
#[derive(Clone, Debug, PartialEq)]
pub struct FleetStep {
    /// Robots' state vectors, `robots x` [`observation_width`].
    pub obs: Vec<f32>,
    /// Allowed actions, `robots x N_ACTIONS`.
    pub mask: Vec<bool>,
    /// Robots awaiting a move in this sub-step.
    pub active: Vec<bool>,
    /// Eq. 2 reward per robot since its previous step.
    pub reward: Vec<f32>,
    /// The simulated minute.
    pub minute: u32,
    /// The run has ended (no more steps).
    pub done: bool,
    /// The city at this step ([`crate::frame`]), when the environment draws frames.
    pub frame: Option<Frame>,
}

/// The environment could not start or the run failed.
#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    /// Building the scenario or the model.
    #[error(transparent)]
    Run(#[from] RunError),
    /// Anything else (a model name, a step after the end, a dead run thread).
    #[error("{0}")]
    Other(String),
}

/// The router of the run thread: sends each sub-step out, takes the actions back.
struct External {
    out: Sender<FleetStep>,
    actions: Receiver<Vec<i64>>,
    featurizer: Featurizer,
    couriers: usize,
    robots: usize,
    /// Rewards since each robot's last step; the run thread takes the last ones at the end.
    reward: Arc<Mutex<Vec<f32>>>,
    buf: Vec<f32>,
    /// Largest side of the frames drawn at each step (0: none).
    frame_px: u32,
}

/// How an environment runs, beyond its run: frames, threads.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct EnvOptions {
    /// With `frame_px > 0` every step carries a [`Frame`] of at most that many pixels a side.
    pub frame_px: u32,
    /// Threads of the run's own rayon pool (the simulator's and the models' parallel parts);
    /// 0 uses the process's global pool. Several runs side by side each take a share of the
    /// cores. Results are the same for every thread count.
    pub threads: usize,
}

/// The frame of `city` in at most `px` pixels a side, if `px > 0`.
pub(crate) fn frame(city: &City, px: u32) -> Option<Frame> {
    (px > 0).then(|| crate::frame::draw(city, px))
}

fn take(reward: &Mutex<Vec<f32>>) -> Vec<f32> {
    let mut r = reward.lock().unwrap_or_else(|e| e.into_inner());
    let n = r.len();
    std::mem::replace(&mut *r, vec![0.0; n])
}

impl SensingValue for External {}

impl External {
    fn snapshot(&mut self, city: &City, movers: &[Mover], done: bool) -> FleetStep {
        let n = self.robots;
        let mut mask = vec![false; n * N_ACTIONS];
        let mut active = vec![false; n];
        for m in movers {
            let i = m.agent as usize - self.couriers;
            active[i] = true;
            mask[i * N_ACTIONS..i * N_ACTIONS + 8].copy_from_slice(&m.mask);
        }
        for i in 0..n {
            mask[i * N_ACTIONS + STAY] = true;
        }
        self.featurizer.prepare(city);
        self.buf.clear();
        for i in 0..n {
            self.featurizer
                .features(city, (self.couriers + i) as AgentIdx, &mut self.buf);
        }
        FleetStep {
            obs: self.buf.clone(),
            mask,
            active,
            reward: take(&self.reward),
            minute: city.now,
            done,
            frame: frame(city, self.frame_px),
        }
    }
}

impl RoutingPolicy for External {
    fn route(&mut self, city: &City, movers: &[Mover]) -> Vec<Option<Dir>> {
        let step = self.snapshot(city, movers, false);
        if self.out.send(step).is_err() {
            // The environment was dropped: finish the run standing still.
            return vec![None; movers.len()];
        }
        let Ok(actions) = self.actions.recv() else {
            return vec![None; movers.len()];
        };
        movers
            .iter()
            .map(|m| {
                let a = actions
                    .get(m.agent as usize - self.couriers)
                    .copied()
                    .unwrap_or(STAY as i64);
                usize::try_from(a).ok().and_then(Dir::from_index)
            })
            .collect()
    }

    fn feedback(&mut self, _city: &City, moves: &[MoveFeedback]) {
        let mut r = self.reward.lock().unwrap_or_else(|e| e.into_inner());
        for fb in moves {
            if let Some(i) = (fb.agent as usize).checked_sub(self.couriers) {
                r[i] += (fb.r_reg + fb.r_nbr) as f32;
            }
        }
    }

    fn slot_end(&mut self, _city: &City, penalties: &[(AgentIdx, f64)]) {
        let mut r = self.reward.lock().unwrap_or_else(|e| e.into_inner());
        for &(a, p) in penalties {
            if let Some(i) = (a as usize).checked_sub(self.couriers) {
                r[i] -= p as f32;
            }
        }
    }
}

/// A run driven by its caller, shared by this environment and [`crate::dispatch_env`]: the
/// simulator and model of one seed, run to its end on a thread of its own; its policy sends each
/// step of type `S` out and waits for the caller's answer of type `A`.
pub(crate) struct Driven<S, A> {
    /// Set when the environment is dropped: the run thread stops before its next slot.
    abandoned: Arc<std::sync::atomic::AtomicBool>,
    answers: Option<Sender<A>>,
    steps: Receiver<S>,
    run: Option<std::thread::JoinHandle<Result<RunOutcome, String>>>,
    done: bool,
    outcome: Option<RunOutcome>,
}

/// The simulator and the model of `model` for one run of seed `seed` with `rvs` robots (the
/// configuration a sweep of that run would use).
pub(crate) fn prepare(
    cfg: &ExperimentConfig,
    model: &str,
    rvs: usize,
    seed: u64,
) -> Result<(Simulator, urbanhuro_sim::Model), EnvError> {
    let kind = ModelKind::from_name(model).ok_or_else(|| {
        EnvError::Other(format!(
            "unknown model `{model}`; known: {}",
            ModelKind::all()
                .map(ModelKind::name)
                .collect::<Vec<_>>()
                .join(", ")
        ))
    })?;
    let mut c = cfg.clone();
    c.sweep.rvs = vec![rvs];
    c.sweep.seeds = vec![seed];
    let runner = SweepRunner::new(&c)?;
    let (scenario, _) = runner.scenario(seed)?;
    let run_cfg = runner.config();
    let sim = Simulator::new(&scenario, rvs, run_cfg.sim.clone(), run_cfg.reward.clone())
        .map_err(|e| EnvError::Other(e.to_string()))?;
    let model = urbanhuro_policy::build(kind, &run_cfg.policy, seed)
        .map_err(|e| EnvError::Other(e.to_string()))?;
    Ok((sim, model))
}

/// Whether a step is the last one.
pub(crate) trait Last {
    fn is_last(&self) -> bool;
}

impl<S: Last + Send + 'static, A: Send + 'static> Driven<S, A> {
    /// Runs `sim` with `model` on a new thread (`on_slot` after each slot, `last` makes the
    /// final step) on its own pool of `threads` threads (0: the global pool) and waits for the
    /// first step. The model's policy holds the other ends of `steps` and `answers`.
    pub(crate) fn spawn(
        (name, threads): (&str, usize),
        mut sim: Simulator,
        mut model: urbanhuro_sim::Model,
        steps: (Sender<S>, Receiver<S>),
        answers: Sender<A>,
        mut on_slot: impl FnMut(&Simulator) + Send + 'static,
        last: impl FnOnce(&Simulator) -> S + Send + 'static,
    ) -> Result<(Driven<S, A>, S), EnvError> {
        let (tx, rx) = steps;
        let abandoned = Arc::new(std::sync::atomic::AtomicBool::new(false));
        let stop = Arc::clone(&abandoned);
        let run = std::thread::Builder::new()
            .name(name.into())
            .spawn(move || {
                let body = move || {
                    let outcome = run_until(
                        &mut sim,
                        &mut model,
                        |sim, _| on_slot(sim),
                        || stop.load(std::sync::atomic::Ordering::Relaxed),
                    )
                    .map_err(|e| e.to_string())?
                    .ok_or_else(|| "abandoned".to_string());
                    let _ = tx.send(last(&sim));
                    outcome
                };
                if threads == 0 {
                    return body();
                }
                rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .map_err(|e| format!("the run's thread pool: {e}"))?
                    .install(body)
            })
            .map_err(|e| EnvError::Other(format!("starting the run thread: {e}")))?;
        let mut d = Driven {
            abandoned,
            answers: Some(answers),
            steps: rx,
            run: Some(run),
            done: false,
            outcome: None,
        };
        let first = d.next()?;
        Ok((d, first))
    }

    fn next(&mut self) -> Result<S, EnvError> {
        let step = self
            .steps
            .recv()
            .map_err(|_| EnvError::Other("the run thread ended without a result".into()))?;
        if step.is_last() {
            self.done = true;
            self.answers = None;
            let outcome = self
                .run
                .take()
                .expect("one end")
                .join()
                .map_err(|_| EnvError::Other("the run thread panicked".into()))?
                .map_err(EnvError::Other)?;
            self.outcome = Some(outcome);
        }
        Ok(step)
    }

    /// Sends the caller's answer without waiting (the run thread goes on to the next step).
    pub(crate) fn send(&mut self, a: A) -> Result<(), EnvError> {
        if self.done {
            return Err(EnvError::Other(
                "the run has ended: reset the environment".into(),
            ));
        }
        self.answers
            .as_ref()
            .expect("open while running")
            .send(a)
            .map_err(|_| EnvError::Other("the run thread ended".into()))
    }

    /// Waits for the step after the answer [`Driven::send`] sent.
    pub(crate) fn receive(&mut self) -> Result<S, EnvError> {
        self.next()
    }

    /// Sends the caller's answer and waits for the next step.
    pub(crate) fn answer(&mut self, a: A) -> Result<S, EnvError> {
        self.send(a)?;
        self.next()
    }

    /// Whether the run has ended.
    pub(crate) fn done(&self) -> bool {
        self.done
    }

    /// The ended run's metrics and event hash.
    pub(crate) fn outcome(&self) -> Option<&RunOutcome> {
        self.outcome.as_ref()
    }
}

impl Last for FleetStep {
    fn is_last(&self) -> bool {
        self.done
    }
}

/// One run of `cfg`'s scenario with `model`'s dispatch and the caller's robot moves.
pub struct FleetEnv {
    run: Driven<FleetStep, Vec<i64>>,
    robots: usize,
}

impl FleetEnv {
    /// Starts the run of `model` (a model name, its dispatch layer is used) with `rvs` robots on
    /// seed `seed` of `cfg`'s scenario and returns the first sub-step.
    pub fn start(
        cfg: &ExperimentConfig,
        model: &str,
        rvs: usize,
        seed: u64,
        opts: EnvOptions,
    ) -> Result<(FleetEnv, FleetStep), EnvError> {
        let (sim, mut model) = prepare(cfg, model, rvs, seed)?;
        let couriers = sim.city().n_couriers;
        let robots = sim.city().agents.len() - couriers;
        let (step_tx, step_rx) = channel();
        let (act_tx, act_rx) = channel();
        let reward = Arc::new(Mutex::new(vec![0.0; robots]));
        let featurizer = Featurizer::new();
        let width = N_FEATURES;
        model.routing = Box::new(External {
            out: step_tx.clone(),
            actions: act_rx,
            featurizer,
            couriers,
            robots,
            reward: Arc::clone(&reward),
            buf: Vec::with_capacity(robots * width),
            frame_px: opts.frame_px,
        });
        // The end, with the rewards of the moves and slots after the last sub-step.
        let last = move |sim: &Simulator| FleetStep {
            obs: vec![0.0; robots * width],
            mask: vec![false; robots * N_ACTIONS],
            active: vec![false; robots],
            reward: take(&reward),
            minute: sim.city().now,
            done: true,
            frame: frame(sim.city(), opts.frame_px),
        };
        let (run, first) = Driven::spawn(
            ("urbanhuro-fleet-env", opts.threads),
            sim,
            model,
            (step_tx, step_rx),
            act_tx,
            |_| {},
            last,
        )?;
        Ok((FleetEnv { run, robots }, first))
    }

    /// Robots in the run.
    pub fn robots(&self) -> usize {
        self.robots
    }

    /// Applies one action per robot (an index into [`N_ACTIONS`]; robots not awaiting a move
    /// are ignored, an action the mask forbids is rejected by the simulator and the robot
    /// stays) and runs to the next sub-step.
    pub fn step(&mut self, actions: &[i64]) -> Result<FleetStep, EnvError> {
        self.check(actions)?;
        self.run.answer(actions.to_vec())
    }

    /// Steps several runs at once: sends each its actions, then waits for them all, so the runs
    /// (each on its own thread) move side by side. Every run's result is what
    /// [`FleetEnv::step`] would give it alone.
    pub fn step_all(
        envs: &mut [&mut FleetEnv],
        actions: &[&[i64]],
    ) -> Result<Vec<FleetStep>, EnvError> {
        if envs.len() != actions.len() {
            return Err(EnvError::Other(format!(
                "{} action arrays for {} runs",
                actions.len(),
                envs.len()
            )));
        }
        for (env, a) in envs.iter().zip(actions) {
            env.check(a)?;
        }
        for (env, a) in envs.iter_mut().zip(actions) {
            env.run.send(a.to_vec())?;
        }
        envs.iter_mut().map(|e| e.run.receive()).collect()
    }

    fn check(&self, actions: &[i64]) -> Result<(), EnvError> {
        if !self.run.done() && actions.len() != self.robots {
            return Err(EnvError::Other(format!(
                "{} actions for {} robots",
                actions.len(),
                self.robots
            )));
        }
        if let Some(a) = actions.iter().find(|&&a| a < 0 || a >= N_ACTIONS as i64) {
            return Err(EnvError::Other(format!(
                "action {a} is not in 0..{N_ACTIONS} (8 moves, then stay)"
            )));
        }
        Ok(())
    }

    /// The run's metrics and event hash, once it has ended.
    pub fn outcome(&self) -> Option<&RunOutcome> {
        self.run.outcome()
    }
}

impl<S, A> Drop for Driven<S, A> {
    fn drop(&mut self) {
        // The run thread stops before its next slot (its policy, waiting for an answer, sees
        // the channel close and stands still or dispatches nothing for the rest of this one);
        // it is not waited for.
        self.abandoned
            .store(true, std::sync::atomic::Ordering::Relaxed);
        self.answers = None;
    }
}
