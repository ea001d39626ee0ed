//! DSRQN training, CleanRL-style: the whole algorithm top to bottom in this file.
//!
//! 1. Episodes are windows of simulated time (`episode_minutes`, starting in turn at
//!    `episode_starts`), each on a fresh [`Simulator`] of the scenario with the episode's fleet
//!    (`fleets` in turn; with several scenarios, one per street
//!    layout, each takes a block of one turn of the fleets, `layout_of`, so that a network
//!    trained on one layout does not meet another only at inference; a deviation beyond the
//!    paper, which trains on one city) and a fresh dispatch policy from the
//!    caller's factory (KSubMR for `urbanhuro train`), so robots learn with deliveries and at
//!    every fleet size they will be run at. Every `loose_mask_every`-th episode loosens the
//!    robots' deadline mask (`loose_mask_margin_min`), so robots can be late and `r_pen` is
//!    learned. The dispatch layer asks the learner for `v_s` with the current
//!    network, as in inference.
//! 2. Acting: every sub-step, all movers are featurized and evaluated in one batch with the
//!    hand-written forward of the online weights; each robot takes a uniformly random allowed move
//!    with probability epsilon (linear schedule over transitions), else the masked argmax over
//!    the cells not claimed by robots before it in this sub-step ([`assign_moves`], as in
//!    inference). Only the first `learn_rvs` robots store transitions.
//!    Robots holding an order past its deadline drive the shortest path (as in inference) and
//!    store no transition for that move.
//! 3. Transitions: a robot's `(s, a)` stays open while it collects `r_reg + r_nbr` of every
//!    sub-step (forced moves included) and `-r_pen` at the slot end (Eq. 2; each term follows the
//!    simulator's [`RewardConfig`] switches, the ablations -r_R, -r_N, -r_P); it is closed when
//!    the robot next moves, with that state and mask as `(s', mask')`. Open transitions at the
//!    end of an episode are dropped (a time limit is not a terminal state, and there is no `s'`).
//! 4. Learning: after `learning_starts` transitions, one gradient step per `train_every` new
//!    transitions: a uniform batch from the replay buffer, target `r + gamma Q_target(s',
//!    argmax_{a' in mask'} Q(s', a'))` (double DQN, `double_dqn`; the paper's `r + gamma max_{a'
//!    in mask'} Q_target(s', a')` without it; hand-written forward of both weights), Huber loss on `Q(s, a)` (its gradient with respect to `Q` in closed form,
//!    back-propagated through the network by burn's autodiff, see `loss_gradients`), the
//!    gradients clipped by their global norm over all parameters and an Adam step, both on the
//!    plain weights ([`crate::adam`]: burn's clipping is per tensor, and its optimizer cost a
//!    quarter of a step at this size); the target weights are a hard copy every
//!    `target_sync_steps` steps.
//! 5. A NaN or infinity in a reward, an observation, the network's output or the loss stops training at once with
//!    [`TrainError::NonFinite`] naming the step and the source; the last good checkpoint is
//!    never overwritten.
//! 6. A full checkpoint is written every `checkpoint_every` episodes, keeping the one it replaces
//!    as `train.prev.ckpt`; `resume` continues from the newest usable one (a missing, damaged or
//!    foreign `train.ckpt` falls back to `train.prev.ckpt` and is kept as `train.ckpt.rejected`),
//!    after removing temporary files of a write that a kill interrupted.
//!    Because the simulator and dispatch of an episode are rebuilt from the seed and episode
//!    index, and every random stream, counter and the optimizer state are in the checkpoint, a
//!    resumed run ends bit-identical to an uninterrupted one (burn's flex backend runs single
//!    threaded here, so its reductions have a fixed order).
//!
//! Outputs in the output directory: `train.ckpt` (full state) and `curve.csv` (one row per
//! episode; `urbanhuro train` plots it as `curve.svg` and `curve.png` with
//! `urbanhuro_experiment::training_curve`).

use crate::adam::{clip_global_norm, AdamState};
use crate::checkpoint::{remove_stale_temps, CheckpointError, TrainState};
use crate::config::TrainConfig;
use crate::curve::write_curve;
pub use crate::curve::CurveRow;
use crate::features::N_FEATURES;
use crate::network::{masked_argmax, masked_max, Arch, Mlp, QNet, Scratch, N_ACTIONS};
use crate::replay::{Batch, ReplayBuffer};
use crate::router::{assign_moves, late_order_step, Workspace};
use burn::optim::GradientsParams;
use burn::tensor::{Device, Tensor, TensorData};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use urbanhuro_sim::{
    check_conservation, AgentIdx, City, Dir, DispatchPolicy, Event, MetricsCollector, Model,
    MoveFeedback, Mover, OrderIdx, RewardConfig, RoutingPolicy, Scenario, SensingValue, SimConfig,
    Simulator,
};
use xxhash_rust::xxh3::xxh3_64;

/// The full training checkpoint's file name in the output directory.
pub const TRAIN_CHECKPOINT: &str = "train.ckpt";

/// Why training stopped.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// A configuration value is impossible.
    #[error("invalid value for `{key}`: {reason}")]
    Config {
        /// Dotted key.
        key: String,
        /// What is wrong.
        reason: String,
    },
    /// The simulator could not be built.
    #[error("episode {episode}: {message}")]
    Sim {
        /// Episode.
        episode: u32,
        /// Cause.
        message: String,
    },
    /// A NaN or infinity appeared.
    #[error("non-finite {source_name} at gradient step {step} (transition {transition}, episode {episode}); training stopped, the last good checkpoint was kept")]
    NonFinite {
        /// What was not finite: `reward`, `observation`, `network output`, `loss`.
        source_name: &'static str,
        /// Gradient steps done.
        step: u64,
        /// Transitions stored.
        transition: u64,
        /// Episode.
        episode: u32,
    },
    /// A checkpoint problem (also a failed write of `curve.csv`).
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
}

/// Where training writes and whether it resumes.
#[derive(Clone, Debug)]
pub struct TrainOptions {
    /// Output directory (`train.ckpt`, `curve.csv`).
    pub out_dir: PathBuf,
    /// Continue from `out_dir/train.ckpt` if it exists (it must match the configuration).
    pub resume: bool,
}

/// Live progress, once per slot.
#[derive(Clone, Debug, Default)]
pub struct Progress {
    /// Episode (0-based).
    pub episode: u32,
    /// Slots done in this episode.
    pub slot: u32,
    /// Slots in an episode.
    pub slots: u32,
    /// Transitions stored so far.
    pub transitions: u64,
    /// Gradient steps so far.
    pub train_steps: u64,
    /// Current epsilon.
    pub epsilon: f64,
    /// Mean loss of this episode so far (NaN before the first step).
    pub loss: f64,
    /// Mean reward per closed transition in this episode so far.
    pub reward: f64,
}

/// Progress callbacks; every method has a no-op default.
pub trait TrainObserver {
    /// Training (re)starts at episode `first` of `total`.
    fn started(&mut self, _first: u32, _total: u32) {}
    /// After every slot.
    fn slot(&mut self, _p: &Progress) {}
    /// After every episode.
    fn episode(&mut self, _row: &CurveRow) {}
}

/// An observer that ignores everything.
pub struct NoObserver;
impl TrainObserver for NoObserver {}

/// What a finished training produced.
#[derive(Clone, Debug)]
pub struct TrainOutcome {
    /// The final online network.
    pub online: Mlp,
    /// The training curve, one row per episode.
    pub curve: Vec<CurveRow>,
    /// The full checkpoint written last.
    pub checkpoint: PathBuf,
    /// Episode training resumed from (0 for a fresh run).
    pub resumed_from: u32,
    /// Why the newest checkpoint was refused when the run resumed from the previous one.
    pub resume_note: Option<String>,
    /// Temporary files of an interrupted checkpoint write removed at the start.
    pub stale_temps_removed: usize,
}

/// The configuration hash a checkpoint is bound to: `[train]` (but its episode count and
/// checkpoint interval), `[sim]`, `[reward]`, the scenarios (one per layout) and the feature
/// layout's version.
pub fn config_hash(
    cfg: &TrainConfig,
    scenarios: &[Scenario],
    sim: &SimConfig,
    reward: &RewardConfig,
) -> u64 {
    let mut text = format!(
        "features v{}\n{}\n{sim:?}\n{reward:?}",
        crate::features::FEATURES_VERSION,
        cfg.training_identity()
    );
    for scenario in scenarios {
        text.push_str(&format!("\n{scenario:?}"));
    }
    xxh3_64(text.as_bytes())
}

/// An open transition of one robot.
#[derive(Clone, Debug)]
struct Open {
    s: Vec<f32>,
    a: u8,
    r: f64,
}

/// Stores a robot's open transition, closed by reaching state `s` with allowed moves `mask`:
/// returns 1 and its reward, or 0 and 0 when the robot had none open.
fn close(
    open: &mut Option<Open>,
    replay: &mut ReplayBuffer,
    s: &[f32],
    mask: &[bool; 8],
) -> (u64, f64) {
    match open.take() {
        Some(o) => {
            replay.push(&o.s, o.a, o.r as f32, s, mask, false);
            (1, o.r)
        }
        None => (0, 0.0),
    }
}

/// The learning agent: networks, optimizer, replay, random streams, counters.
pub(crate) struct Learner {
    pub(crate) cfg: TrainConfig,
    pub(crate) arch: Arch,
    pub(crate) device: Device,
    /// The online weights: acting reads them, each gradient step builds burn's module from them
    /// and writes the Adam update back.
    pub(crate) online: Mlp,
    adam: AdamState,
    grads: [Vec<f32>; 6],
    pub(crate) target: Mlp,
    replay: ReplayBuffer,
    rng_explore: ChaCha8Rng,
    rng_sample: ChaCha8Rng,
    transitions: u64,
    train_steps: u64,
    since_train: u64,
    episode: u32,
    n_couriers: usize,
    /// Per learning robot, its open transition (collecting the rewards of its move).
    open: Vec<Option<Open>>,
    ws: Workspace,
    pub(crate) batch: Batch,
    tq: Vec<f32>,
    tscratch: Scratch,
    /// The online network's Q-values of the next states (double DQN only).
    oq: Vec<f32>,
    oscratch: Scratch,
    error: Option<TrainError>,
    pub(crate) loss_sum: f64,
    loss_n: u64,
    reward_sum: f64,
    reward_n: u64,
}

impl Learner {
    /// A learner continuing from `state` (a checkpoint, or [`initial_state`] for a fresh run):
    /// its networks, optimizer, replay buffer, random streams and counters; no open
    /// transitions and no robots yet (`train` sets them per scenario).
    pub(crate) fn resume(cfg: TrainConfig, device: Device, state: TrainState) -> Learner {
        Learner {
            arch: arch_of(&cfg),
            cfg,
            device,
            online: state.online,
            adam: state.optimizer,
            grads: Default::default(),
            target: state.target,
            replay: state.replay,
            rng_explore: state.rng_explore,
            rng_sample: state.rng_sample,
            transitions: state.transitions,
            train_steps: state.train_steps,
            since_train: state.since_train,
            episode: state.episodes_done,
            n_couriers: 0,
            open: Vec::new(),
            ws: Workspace::default(),
            batch: Batch::default(),
            tq: Vec::new(),
            tscratch: Scratch::default(),
            oq: Vec::new(),
            oscratch: Scratch::default(),
            error: None,
            loss_sum: 0.0,
            loss_n: 0,
            reward_sum: 0.0,
            reward_n: 0,
        }
    }

    fn non_finite(&mut self, source_name: &'static str) {
        if self.error.is_none() {
            self.error = Some(TrainError::NonFinite {
                source_name,
                step: self.train_steps,
                transition: self.transitions,
                episode: self.episode,
            });
        }
    }

    fn slot_of(&self, a: AgentIdx) -> usize {
        a as usize - self.n_couriers
    }

    fn route(&mut self, city: &City, movers: &[Mover]) -> Vec<Option<Dir>> {
        if self.error.is_some() {
            return vec![None; movers.len()];
        }
        self.ws.q_of_movers(&self.online, city, movers);
        if !self.ws.x.iter().all(|v| v.is_finite()) {
            self.non_finite("observation");
            return vec![None; movers.len()];
        }
        if !self.ws.q.iter().all(|v| v.is_finite()) {
            self.non_finite("network output");
            return vec![None; movers.len()];
        }
        let eps = self.cfg.epsilon(self.transitions);
        let width = self.ws.feat.n_features();
        let mut fixed: Vec<Option<Option<usize>>> = Vec::with_capacity(movers.len());
        // Moves that open a transition: not a late order's shortest path.
        let mut store: Vec<bool> = Vec::with_capacity(movers.len());
        for (i, m) in movers.iter().enumerate() {
            let s = &self.ws.x[i * width..(i + 1) * width];
            let k = self.slot_of(m.agent);
            let late = late_order_step(city, m);
            if let Some(open) = self.open.get_mut(k) {
                let (n, r) = close(open, &mut self.replay, s, &m.mask);
                self.transitions += n;
                self.since_train += n;
                self.reward_sum += r;
                self.reward_n += n;
            }
            // Exploration draws come first and always, so the stream does not depend on Q.
            let u: f64 = self.rng_explore.random();
            let pick: u32 = self.rng_explore.random();
            if let Some(step) = late {
                fixed.push(Some(step.map(Dir::index)));
                store.push(false);
                continue;
            }
            store.push(true);
            let n_ok = m.mask.iter().filter(|&&b| b).count() as u32;
            fixed.push(if n_ok == 0 {
                Some(None)
            } else if u < eps {
                let want = pick % n_ok;
                Some((0..8).filter(|&j| m.mask[j]).nth(want as usize))
            } else {
                None
            });
        }
        let ws = &mut self.ws;
        let chosen = assign_moves(city, movers, &ws.q, &fixed, &mut ws.claims);
        let mut out = Vec::with_capacity(movers.len());
        for (i, m) in movers.iter().enumerate() {
            let a = chosen[i];
            let k = self.slot_of(m.agent);
            if let (Some(a), true, true) = (a, store[i], k < self.open.len()) {
                let s = &self.ws.x[i * width..(i + 1) * width];
                self.open[k] = Some(Open {
                    s: s.to_vec(),
                    a: a as u8,
                    r: 0.0,
                });
            }
            out.push(a.map(|a| Dir::ALL[a]));
        }
        if self.transitions < self.cfg.learning_starts {
            self.since_train = 0;
        }
        while self.error.is_none() && self.since_train >= self.cfg.train_every {
            self.since_train -= self.cfg.train_every;
            self.train_step();
        }
        out
    }

    fn feedback(&mut self, moves: &[MoveFeedback]) {
        for fb in moves {
            if (fb.agent as usize) < self.n_couriers {
                continue;
            }
            let r = fb.r_reg + fb.r_nbr;
            if !r.is_finite() {
                self.non_finite("reward");
                return;
            }
            let k = self.slot_of(fb.agent);
            if let Some(o) = self.open.get_mut(k).and_then(Option::as_mut) {
                o.r += r;
            }
        }
    }

    fn slot_end(&mut self, penalties: &[(AgentIdx, f64)]) {
        for &(a, p) in penalties {
            if !p.is_finite() {
                self.non_finite("reward");
                return;
            }
            if (a as usize) < self.n_couriers {
                continue;
            }
            let k = self.slot_of(a);
            if let Some(o) = self.open.get_mut(k).and_then(Option::as_mut) {
                o.r -= p;
            }
        }
    }

    /// One DQN gradient step: burn's gradients of the loss, clipped by their global norm, and
    /// an Adam step of the online weights ([`crate::adam`]).
    pub(crate) fn train_step(&mut self) {
        let Some((loss, net, mut gp)) = self.loss_gradients() else {
            return;
        };
        for (i, &id) in net.param_ids().iter().enumerate() {
            let g = if i % 2 == 0 {
                gp.remove::<2>(id).map(Tensor::into_data)
            } else {
                gp.remove::<1>(id).map(Tensor::into_data)
            };
            let len = self.online.params[i].len();
            self.grads[i] = match g {
                Some(d) => d.try_into_vec::<f32>().expect("f32 gradient"),
                // A parameter that did not reach the loss has a zero gradient.
                None => vec![0.0; len],
            };
        }
        if self.cfg.max_grad_norm > 0.0 {
            clip_global_norm(&mut self.grads, self.cfg.max_grad_norm);
        }
        self.adam
            .step(&mut self.online.params, &self.grads, self.cfg.lr as f32);
        self.step_done(loss);
    }

    /// Counters and the target copy after a gradient step with loss `loss`.
    pub(crate) fn step_done(&mut self, loss: f64) {
        self.train_steps += 1;
        self.loss_sum += loss;
        self.loss_n += 1;
        if self.train_steps.is_multiple_of(self.cfg.target_sync_steps) {
            self.target = self.online.clone();
        }
    }

    /// Samples a batch, computes the TD targets with the target weights and the Huber loss of
    /// the online weights as a burn module, and runs burn's backward pass: the loss, the module
    /// and its gradients, or `None` after recording a non-finite loss.
    pub(crate) fn loss_gradients(&mut self) -> Option<(f64, QNet, GradientsParams)> {
        let b = self.cfg.batch_size;
        self.replay.sample(b, &mut self.rng_sample, &mut self.batch);
        let gamma = self.cfg.gamma as f32;
        let dev = &self.device;
        let net = QNet::from_mlp(&self.online, dev);
        let x = Tensor::<2>::from_data(
            TensorData::new(self.batch.state.clone(), [b, self.arch.input]),
            dev,
        );
        // Targets from the target network (no gradient, hand-written forward) on a pool thread
        // while burn runs the online forward on this one; both only read the batch, so the
        // result is the same as one after the other. Double DQN: the online weights (the same
        // hand-written forward) choose the next move, the target weights value it.
        let (target, online, batch) = (&self.target, &self.online, &self.batch);
        let (tscratch, tq) = (&mut self.tscratch, &mut self.tq);
        let (oscratch, oq) = (&mut self.oscratch, &mut self.oq);
        let double = self.cfg.double_dqn;
        let mut y: Vec<f32> = Vec::with_capacity(b);
        let q = rayon::in_place_scope(|s| {
            s.spawn(|_| {
                target.forward_serial(&batch.next, b, tscratch, tq);
                if double {
                    online.forward_serial(&batch.next, b, oscratch, oq);
                }
                y.extend((0..b).map(|i| {
                    let row = i * N_ACTIONS..(i + 1) * N_ACTIONS;
                    let next = if batch.done[i] {
                        None
                    } else if double {
                        masked_argmax(&oq[row.clone()], &batch.mask[i]).map(|k| tq[row][k])
                    } else {
                        masked_max(&tq[row], &batch.mask[i])
                    };
                    batch.reward[i] + gamma * next.unwrap_or(0.0)
                }));
            });
            net.forward(x)
        });
        let qv = q
            .clone()
            .into_data()
            .try_into_vec::<f32>()
            .expect("f32 Q-values");
        // Huber loss of d = Q(s, a) - y: 0.5 d^2 for |d| <= delta, delta (|d| - delta / 2)
        // beyond, averaged over the batch. Its gradient with respect to Q(s_i, a_i) is
        // clamp(d_i, -delta, delta) / b (zero for the other actions); burn back-propagates it
        // through the network as the gradient of sum(Q * C), with C that gradient as a constant.
        // The same gradients as writing the loss in tensor operations, in 2 operations instead
        // of 9 plus a gather.
        let delta = self.cfg.huber_delta;
        let mut loss = 0.0f64;
        let mut c = vec![0.0f32; b * N_ACTIONS];
        for i in 0..b {
            let a = self.batch.action[i] as usize;
            let d = qv[i * N_ACTIONS + a] - y[i];
            let ad = d.abs() as f64;
            loss += if ad <= delta {
                0.5 * ad * ad
            } else {
                delta * (ad - 0.5 * delta)
            };
            let bound = delta as f32;
            c[i * N_ACTIONS + a] = d.clamp(-bound, bound) / b as f32;
        }
        let loss = loss / b as f64;
        if !loss.is_finite() {
            self.non_finite("loss");
            return None;
        }
        let c = Tensor::<2>::from_data(TensorData::new(c, [b, N_ACTIONS]), dev);
        let gp = GradientsParams::from_grads((q * c).sum().backward(), &net);
        Some((loss, net, gp))
    }

    /// Writes the full training state to `path`, keeping the checkpoint it replaces. The replay
    /// buffer (575 MB at the shipped capacity) is moved into the state for the write and back,
    /// not copied.
    fn save(
        &mut self,
        config_hash: u64,
        curve: &[CurveRow],
        path: &std::path::Path,
    ) -> Result<(), TrainError> {
        // A placeholder of one slot holds no memory (the buffer allocates on first use).
        let empty = ReplayBuffer::new(1, self.replay.state_len());
        let replay = std::mem::replace(&mut self.replay, empty);
        let state = self.state(config_hash, curve, replay);
        let saved = state.save_keeping_previous(path);
        self.replay = state.replay;
        Ok(saved?)
    }

    fn state(&self, config_hash: u64, curve: &[CurveRow], replay: ReplayBuffer) -> TrainState {
        TrainState {
            config_hash,
            online: self.online.clone(),
            target: self.target.clone(),
            optimizer: self.adam.clone(),
            replay,
            rng_explore: self.rng_explore.clone(),
            rng_sample: self.rng_sample.clone(),
            episodes_done: self.episode,
            transitions: self.transitions,
            train_steps: self.train_steps,
            since_train: self.since_train,
            curve: curve.iter().map(CurveRow::csv).collect(),
        }
    }
}

/// The routing policy the simulator sees during training.
struct TrainRouter(Arc<Mutex<Learner>>);

impl SensingValue for TrainRouter {
    fn rv_sensing_values(&mut self, city: &City, pairs: &[(AgentIdx, OrderIdx)]) -> Vec<f64> {
        let v = {
            let mut l = self.0.lock().expect("learner lock");
            let l = &mut *l;
            l.ws.sensing_values(&l.online, city, pairs)
        };
        self.checked(v)
    }

    fn rv_net_sensing_values(
        &mut self,
        city: &City,
        pairs: &[(AgentIdx, OrderIdx)],
        routes: &[(f64, f64)],
        _per_cell: f64,
    ) -> Vec<f64> {
        let v = {
            let mut l = self.0.lock().expect("learner lock");
            let l = &mut *l;
            let gamma = l.cfg.gamma;
            l.ws.net_sensing_values(&l.online, city, pairs, routes, gamma)
        };
        self.checked(v)
    }
}

impl TrainRouter {
    fn checked(&self, v: Vec<f64>) -> Vec<f64> {
        if v.iter().all(|x| x.is_finite()) {
            v
        } else {
            self.0
                .lock()
                .expect("learner lock")
                .non_finite("network output");
            vec![0.0; v.len()]
        }
    }
}

impl RoutingPolicy for TrainRouter {
    fn route(&mut self, city: &City, movers: &[Mover]) -> Vec<Option<Dir>> {
        self.0.lock().expect("learner lock").route(city, movers)
    }
    fn feedback(&mut self, _city: &City, moves: &[MoveFeedback]) {
        self.0.lock().expect("learner lock").feedback(moves);
    }
    fn slot_end(&mut self, _city: &City, penalties: &[(AgentIdx, f64)]) {
        self.0.lock().expect("learner lock").slot_end(penalties);
    }
}

/// Random stream `k` of `seed` (0: initial weights, 1: exploration, 2: replay sampling).
pub(crate) fn stream(seed: u64, k: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(k);
    r
}

/// The device training runs on: burn's flex CPU backend with autodiff.
pub fn training_device() -> Device {
    Device::flex().autodiff()
}

/// The network layout of `cfg`.
fn arch_of(cfg: &TrainConfig) -> Arch {
    Arch {
        input: N_FEATURES,
        hidden: cfg.hidden,
    }
}

/// The state of a fresh run, bound to `config_hash`: online weights from stream 0 of the seed,
/// the target a copy of them, Adam at step 0, an empty replay buffer, exploration and sampling
/// on streams 1 and 2, every counter 0.
fn initial_state(cfg: &TrainConfig, config_hash: u64) -> TrainState {
    let online = Mlp::init(arch_of(cfg), &mut stream(cfg.seed, 0));

    TrainState {
        config_hash,
        target: online.clone(),
        optimizer: AdamState::new(&online),
        online,
        replay: ReplayBuffer::new(cfg.replay_capacity, arch_of(cfg).input),
        rng_explore: stream(cfg.seed, 1),
        rng_sample: stream(cfg.seed, 2),
        episodes_done: 0,
        transitions: 0,
        train_steps: 0,
        since_train: 0,
        curve: Vec::new(),
    }
}

/// The first of the training scenarios, after checking there is one and that every layout has
/// the same couriers.
fn check_layouts(scenarios: &[Scenario]) -> Result<&Scenario, TrainError> {
    let Some(first) = scenarios.first() else {
        return Err(TrainError::Config {
            key: "train.street_spacings_m".into(),
            reason: "training needs at least one scenario".into(),
        });
    };
    if let Some(other) = scenarios
        .iter()
        .find(|s| s.couriers.len() != first.couriers.len())
    {
        return Err(TrainError::Config {
            key: "train.street_spacings_m".into(),
            reason: format!(
                "every layout needs the same couriers ({} against {})",
                first.couriers.len(),
                other.couriers.len()
            ),
        });
    }
    Ok(first)
}

/// The simulator of episode `e` on `scenario`: its window, its fleet, and the loosened mask on
/// the episodes that have it.
fn episode_sim(
    cfg: &TrainConfig,
    scenario: &Scenario,
    sim_cfg: &SimConfig,
    reward_cfg: &RewardConfig,
    e: u32,
) -> Result<Simulator, TrainError> {
    let mut sc = SimConfig {
        start_minute: cfg.start_of(e),
        duration_min: cfg.episode_minutes,
        ..sim_cfg.clone()
    };
    if cfg.loose_mask(e) {
        sc.rv_mask_margin_min = cfg.loose_mask_margin_min;
    }
    Simulator::new(scenario, cfg.fleet_of(e), sc, reward_cfg.clone()).map_err(|err| {
        TrainError::Sim {
            episode: e,
            message: err.to_string(),
        }
    })
}

/// Adds a slot's events to the episode's curve row: fresh cells robots sensed, overdue orders,
/// robot deliveries.
fn count_events(row: &mut CurveRow, events: &[Event], n_couriers: AgentIdx) {
    for ev in events {
        match *ev {
            Event::Sensed {
                agent, fresh: true, ..
            } if agent >= n_couriers => row.rv_fresh_cells += 1,
            Event::OrderOverdue { .. } => row.overdue += 1,
            Event::OrderDelivered { agent, .. } if agent >= n_couriers => row.rv_delivered += 1,
            _ => {}
        }
    }
}

/// Trains DSRQN on `scenarios` (one per layout, episode `e` on `cfg.layout_of(e, len)`; each
/// must have at least `cfg.max_fleet()` robot starts and the same number of couriers) with the
/// dispatch policies `make_dispatch(episode_seed)` builds. See the module docs.
pub fn train(
    cfg: &TrainConfig,
    scenarios: &[Scenario],
    sim_cfg: &SimConfig,
    reward_cfg: &RewardConfig,
    make_dispatch: &dyn Fn(u64) -> Box<dyn DispatchPolicy>,
    opts: &TrainOptions,
    observer: &mut dyn TrainObserver,
) -> Result<TrainOutcome, TrainError> {
    cfg.validate()
        .map_err(|(key, reason)| TrainError::Config { key, reason })?;
    let first = check_layouts(scenarios)?;
    let hash = config_hash(cfg, scenarios, sim_cfg, reward_cfg);
    let ckpt = opts.out_dir.join(TRAIN_CHECKPOINT);
    let stale_temps_removed = remove_stale_temps(&opts.out_dir)?;
    let (resumed, resume_note) = if opts.resume {
        match TrainState::load_for_resume(&ckpt, hash)? {
            Some(p) => (Some(p.state), p.rejected),
            None => (None, None),
        }
    } else {
        (None, None)
    };
    let state = resumed.unwrap_or_else(|| initial_state(cfg, hash));
    let mut curve: Vec<CurveRow> = state
        .curve
        .iter()
        .filter_map(|l| CurveRow::parse(l))
        .collect();
    let mut l = Learner::resume(cfg.clone(), training_device(), state);
    let ep0 = l.episode;
    l.n_couriers = first.couriers.len();
    let learners = match cfg.learn_rvs {
        0 => cfg.max_fleet(),
        n => n.min(cfg.max_fleet()),
    };
    l.open = vec![None; learners];
    let learner = Arc::new(Mutex::new(l));
    observer.started(ep0, cfg.episodes);
    for e in ep0..cfg.episodes {
        let scenario = &scenarios[cfg.layout_of(e, scenarios.len())];
        let start = cfg.start_of(e);
        let mut sim = episode_sim(cfg, scenario, sim_cfg, reward_cfg, e)?;
        let mut ledger = MetricsCollector::for_city(sim.city());
        {
            let mut l = learner.lock().expect("learner lock");
            l.episode = e;
            l.open.iter_mut().for_each(|o| *o = None);
            l.ws.feat.reset();
            l.loss_sum = 0.0;
            l.loss_n = 0;
            l.reward_sum = 0.0;
            l.reward_n = 0;
        }
        let episode_seed = xxh3_64(&[cfg.seed.to_le_bytes(), (e as u64).to_le_bytes()].concat());
        let mut model = Model {
            name: "dsrqn-train".into(),
            dispatch: make_dispatch(episode_seed),
            routing: Box::new(TrainRouter(learner.clone())),
        };
        let mut row = CurveRow {
            episode: e,
            start_minute: start,
            ..Default::default()
        };
        let n_couriers = scenario.couriers.len() as AgentIdx;
        let mut slot = 0;
        while !sim.is_done() {
            sim.step(&mut model);
            slot += 1;
            ledger.observe(sim.events());
            count_events(&mut row, sim.events(), n_couriers);
            let mut l = learner.lock().expect("learner lock");
            if let Some(err) = l.error.take() {
                return Err(err);
            }
            observer.slot(&Progress {
                episode: e,
                slot,
                slots: cfg.episode_minutes,
                transitions: l.transitions,
                train_steps: l.train_steps,
                epsilon: cfg.epsilon(l.transitions),
                loss: l.loss_sum / l.loss_n as f64,
                reward: l.reward_sum / l.reward_n.max(1) as f64,
            });
        }
        drop(model);
        // Every order of the episode is accounted for, as at the end of every run.
        check_conservation(sim.order_counts(), ledger.run()).map_err(|err| TrainError::Sim {
            episode: e,
            message: err.to_string(),
        })?;
        let mut l = learner.lock().expect("learner lock");
        row.transitions = l.transitions;
        row.train_steps = l.train_steps;
        row.epsilon = cfg.epsilon(l.transitions);
        row.mean_loss = if l.loss_n == 0 {
            0.0
        } else {
            l.loss_sum / l.loss_n as f64
        };
        row.reward_per_transition = l.reward_sum / l.reward_n.max(1) as f64;
        observer.episode(&row);
        curve.push(row);
        l.episode = e + 1;
        if (e + 1) % cfg.checkpoint_every == 0 || e + 1 == cfg.episodes {
            l.save(hash, &curve, &ckpt)?;
        }
    }
    let mut l = learner.lock().expect("learner lock");
    if ep0 >= cfg.episodes && !ckpt.exists() {
        l.save(hash, &curve, &ckpt)?;
    }
    write_curve(&opts.out_dir, &curve)?;
    Ok(TrainOutcome {
        online: l.online.clone(),
        curve,
        checkpoint: ckpt,
        resumed_from: ep0,
        resume_note,
        stale_temps_removed,
    })
}

#[cfg(test)]
mod tests;
