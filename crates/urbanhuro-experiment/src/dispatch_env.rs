//! The upper layer as a single-agent environment (beyond the paper; what the Python package's
//! `DispatchEnv` drives): one step is one slot's order dispatch (paper Sec. III-B.2, the
//! decision `a^o` that KSubMR takes), the robots moved by the configured model's router.
//!
//! The candidates are KSubMR's own (`ksubmr::candidates::build_instance`: each pending order's
//! nearest available agents with their `r_d` (Eq. 1 at the estimated handover) and the router's
//! sensing value `v_s`, the deadline guard applied), sorted by Eq. 5's modular score
//! `r_d + lambda * v_s` (best first, ties by order then agent index) and cut at `max_pairs`.
//! Slots with no candidate are run without asking. The caller picks any subset of the pairs;
//! the simulator validates the picks in the order given (a second pick of an order, or one over
//! an agent's capacity, is rejected and counted as a rejected decision), exactly as it does a
//! dispatch policy's.
//!
//! Layout of a [`DispatchStep`] with `P = max_pairs`: `pairs` is `P x PAIR_FEATURES` `f32`
//! rows `[r_d, v_s, is_robot, spare capacity of the agent, minutes to the order's deadline]`,
//! zero past `len`; `mask` is `P` (true for the `len` real pairs); `reward` is the Eq. 1 reward
//! of the orders delivered since the previous step (the platform's revenue), `overdue` the
//! orders whose deadline passed in that time.

use crate::config::ExperimentConfig;
use crate::fleet_env::{frame, prepare, Driven, EnvError, EnvOptions};
use std::sync::mpsc::{channel, Receiver, Sender};
use std::sync::{Arc, Mutex};
use urbanhuro_policy::ksubmr::candidates::build_instance;
use urbanhuro_sim::{
    AgentIdx, AgentKind, Assignment, City, DispatchPolicy, Event, OrderIdx, RunOutcome,
    SensingValue, Simulator,
};

/// Values per candidate pair.
pub const PAIR_FEATURES: usize = 5;

/// What the environment shows after a step (or a reset).
#[derive(Clone, Debug, PartialEq)]
pub struct DispatchStep {
    /// Candidate pairs' features, `max_pairs x PAIR_FEATURES`.
    pub pairs: Vec<f32>,
    /// Which rows are real pairs.
    pub mask: Vec<bool>,
    /// Real pairs (the first `len` rows).
    pub len: usize,
    /// The world's (order, agent) of each real pair.
    pub ids: Vec<(OrderIdx, AgentIdx)>,
    /// Eq. 1 rewards of the deliveries since the previous step.
    pub reward: f64,
    /// Orders whose deadline passed since the previous step.
    pub overdue: u64,
    /// The simulated minute.
    pub minute: u32,
    /// The run has ended.
    pub done: bool,
    /// The city at this step ([`crate::frame`]), when the environment draws frames.
    pub frame: Option<crate::frame::Frame>,
}

/// What accrues between steps.
#[derive(Default)]
struct Accrued {
    reward: f64,
    overdue: u64,
}

struct External {
    out: Sender<DispatchStep>,
    picks: Receiver<Vec<usize>>,
    policy: urbanhuro_policy::ksubmr::KsubmrConfig,
    max_pairs: usize,
    accrued: Arc<Mutex<Accrued>>,
    frame_px: u32,
}

fn take(a: &Mutex<Accrued>) -> Accrued {
    std::mem::take(&mut *a.lock().unwrap_or_else(|e| e.into_inner()))
}

impl DispatchPolicy for External {
    fn dispatch(&mut self, city: &City, value: &mut dyn SensingValue) -> Vec<Assignment> {
        if city.pending().is_empty() {
            return Vec::new();
        }
        let ci = build_instance(city, value, &self.policy);
        if ci.inst.pairs.is_empty() {
            return Vec::new();
        }
        let lambda = self.policy.lambda;
        let mut order: Vec<usize> = (0..ci.inst.pairs.len()).collect();
        let score = |p: usize| ci.inst.score(p, lambda);
        order.sort_by(|&a, &b| {
            let (pa, pb) = (&ci.inst.pairs[a], &ci.inst.pairs[b]);
            score(b)
                .total_cmp(&score(a))
                .then(ci.orders[pa.order as usize].cmp(&ci.orders[pb.order as usize]))
                .then(ci.agents[pa.agent as usize].cmp(&ci.agents[pb.agent as usize]))
        });
        order.truncate(self.max_pairs);
        let mut pairs = vec![0.0f32; self.max_pairs * PAIR_FEATURES];
        let mut mask = vec![false; self.max_pairs];
        let mut ids = Vec::with_capacity(order.len());
        for (row, &p) in order.iter().enumerate() {
            let q = &ci.inst.pairs[p];
            let (o, a) = (ci.orders[q.order as usize], ci.agents[q.agent as usize]);
            let robot = city.agent(a).kind == AgentKind::Robot;
            let left = city.order(o).spec.deadline as f64 - city.now as f64;
            pairs[row * PAIR_FEATURES..(row + 1) * PAIR_FEATURES].copy_from_slice(&[
                q.r_d as f32,
                q.v_s as f32,
                robot as u8 as f32,
                ci.inst.capacity[q.agent as usize] as f32,
                left as f32,
            ]);
            mask[row] = true;
            ids.push((o, a));
        }
        let acc = take(&self.accrued);
        let step = DispatchStep {
            pairs,
            mask,
            len: ids.len(),
            ids: ids.clone(),
            reward: acc.reward,
            overdue: acc.overdue,
            minute: city.now,
            done: false,
            frame: frame(city, self.frame_px),
        };
        if self.out.send(step).is_err() {
            return Vec::new();
        }
        let Ok(picks) = self.picks.recv() else {
            return Vec::new();
        };
        picks
            .into_iter()
            .filter_map(|i| ids.get(i))
            .map(|&(order, agent)| Assignment { order, agent })
            .collect()
    }
}

impl crate::fleet_env::Last for DispatchStep {
    fn is_last(&self) -> bool {
        self.done
    }
}

/// One run of `cfg`'s scenario with the caller's dispatch and `model`'s robot router.
pub struct DispatchEnv {
    run: Driven<DispatchStep, Vec<usize>>,
    last_len: usize,
}

impl DispatchEnv {
    /// Starts the run (robots routed by `model`'s router, `rvs` of them, seed `seed`) and
    /// returns the first slot with candidates.
    pub fn start(
        cfg: &ExperimentConfig,
        model: &str,
        rvs: usize,
        seed: u64,
        max_pairs: usize,
        opts: EnvOptions,
    ) -> Result<(DispatchEnv, DispatchStep), EnvError> {
        if max_pairs == 0 {
            return Err(EnvError::Other("max_pairs must be at least 1".into()));
        }
        let (sim, mut model) = prepare(cfg, model, rvs, seed)?;
        let (step_tx, step_rx) = channel();
        let (pick_tx, pick_rx) = channel();
        let accrued = Arc::new(Mutex::new(Accrued::default()));
        model.dispatch = Box::new(External {
            out: step_tx.clone(),
            picks: pick_rx,
            policy: cfg.policy.ksubmr.clone(),
            max_pairs,
            accrued: Arc::clone(&accrued),
            frame_px: opts.frame_px,
        });
        let acc = Arc::clone(&accrued);
        let on_slot = move |sim: &Simulator| {
            let mut a = acc.lock().unwrap_or_else(|e| e.into_inner());
            for e in sim.events() {
                match e {
                    Event::OrderDelivered { reward, .. } => a.reward += reward,
                    Event::OrderOverdue { .. } => a.overdue += 1,
                    _ => {}
                }
            }
        };
        let last = move |sim: &Simulator| {
            let acc = take(&accrued);
            DispatchStep {
                pairs: vec![0.0; max_pairs * PAIR_FEATURES],
                mask: vec![false; max_pairs],
                len: 0,
                ids: Vec::new(),
                reward: acc.reward,
                overdue: acc.overdue,
                minute: sim.city().now,
                done: true,
                frame: frame(sim.city(), opts.frame_px),
            }
        };
        let (run, first) = Driven::spawn(
            ("urbanhuro-dispatch-env", opts.threads),
            sim,
            model,
            (step_tx, step_rx),
            pick_tx,
            on_slot,
            last,
        )?;
        let last_len = first.len;
        Ok((DispatchEnv { run, last_len }, first))
    }

    /// Assigns the picked pairs (row indices of the last step, in the order given) and runs to
    /// the next slot with candidates.
    pub fn step(&mut self, picks: &[usize]) -> Result<DispatchStep, EnvError> {
        self.check(picks)?;
        let s = self.run.answer(picks.to_vec())?;
        self.last_len = s.len;
        Ok(s)
    }

    /// Steps several runs at once: sends each its picks, then waits for them all (each run is on
    /// its own thread). Every run's result is what [`DispatchEnv::step`] would give it alone.
    pub fn step_all(
        envs: &mut [&mut DispatchEnv],
        picks: &[&[usize]],
    ) -> Result<Vec<DispatchStep>, EnvError> {
        if envs.len() != picks.len() {
            return Err(EnvError::Other(format!(
                "{} pick lists for {} runs",
                picks.len(),
                envs.len()
            )));
        }
        for (env, p) in envs.iter().zip(picks) {
            env.check(p)?;
        }
        for (env, p) in envs.iter_mut().zip(picks) {
            env.run.send(p.to_vec())?;
        }
        envs.iter_mut()
            .map(|e| {
                let s = e.run.receive()?;
                e.last_len = s.len;
                Ok(s)
            })
            .collect()
    }

    fn check(&self, picks: &[usize]) -> Result<(), EnvError> {
        match picks.iter().find(|&&p| p >= self.last_len) {
            Some(p) => Err(EnvError::Other(format!(
                "pair {p} is not one of this slot's {} candidates",
                self.last_len
            ))),
            None => Ok(()),
        }
    }

    /// The ended run's metrics and event hash.
    pub fn outcome(&self) -> Option<&RunOutcome> {
        self.run.outcome()
    }
}
