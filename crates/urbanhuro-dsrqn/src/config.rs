//! `[dsrqn]` and `[train]`: how the `urbanhuro` model runs its Q-network (the checkpoint it loads)
//! and how `urbanhuro train` trains one (model-spec section 6). `[train]`'s defaults are the
//! recipe of the shipped `models/dsrqn-default.ckpt`, so `urbanhuro train experiments/train.toml`
//! rebuilds it; the paper's value is named where it gives one.

use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// `[dsrqn]`: the network the DSRQN models load (inference only).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DsrqnConfig {
    /// Checkpoint the `urbanhuro` model loads its Q-network from (weights-only or full training
    /// checkpoint). Relative paths are taken from the working directory, then from the
    /// workspace root. Default: the shipped `models/dsrqn-default.ckpt`.
    pub checkpoint: Option<PathBuf>,
}

impl Default for DsrqnConfig {
    fn default() -> Self {
        DsrqnConfig {
            checkpoint: Some(PathBuf::from("models/dsrqn-default.ckpt")),
        }
    }
}

/// `[train]`: DSRQN training (`urbanhuro train`). The defaults are the shipped recipe: the
/// paper's four fleet sizes in turn, 2-hour windows of the day instead of whole days, the
/// timeout penalty seen on every third episode, 48 episodes (DESIGN.md, "DSRQN training").
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainConfig {
    /// Width of the two hidden layers (`[state -> 64 -> 64 -> 8]`; the paper gives no size).
    pub hidden: usize,
    /// Double DQN targets (van Hasselt et al., 2016): the online network picks the next move,
    /// the target network values it; `false` is the paper's DQN target (the target network's
    /// own masked max).
    pub double_dqn: bool,
    /// Replay buffer capacity in transitions (paper: 10^6).
    pub replay_capacity: usize,
    /// Mini-batch size (paper: 128).
    pub batch_size: usize,
    /// Adam learning rate (paper: 0.01, which diverged here; DESIGN.md).
    pub lr: f64,
    /// Discount `gamma` per robot move (paper: 0.9).
    pub gamma: f64,
    /// Hard copy of the online network into the target network every this many gradient steps.
    pub target_sync_steps: u64,
    /// Huber loss threshold `delta` (1 = SB3's `smooth_l1`).
    pub huber_delta: f64,
    /// Global gradient-norm clip over all parameters (SB3: 10); 0 disables it.
    pub max_grad_norm: f64,
    /// Epsilon of the epsilon-greedy schedule at the start.
    pub eps_start: f64,
    /// Epsilon at the end of the linear schedule and after it.
    pub eps_end: f64,
    /// Transitions over which epsilon falls linearly from `eps_start` to `eps_end`.
    pub eps_decay_transitions: u64,
    /// Transitions collected before the first gradient step.
    pub learning_starts: u64,
    /// One gradient step per this many new transitions.
    pub train_every: u64,
    /// Training episodes; each is one window of simulated time with a fresh simulator.
    pub episodes: u32,
    /// Length of an episode in minutes (1,440 = a simulated day).
    pub episode_minutes: u32,
    /// Start minutes of the episodes, used in turn (episode `e` starts at entry `e mod len`).
    pub episode_starts: Vec<u32>,
    /// Fleet sizes of the episodes, used in turn (episode `e` has entry `e mod len` robots). The
    /// fleet of `n` is the first `n` robots of the scenario, as in a sweep.
    pub fleets: Vec<usize>,
    /// Street spacings of the synthetic city, in metres, for training across layouts: the
    /// episodes go through them in blocks of one full turn of `fleets` (episode `e` uses entry
    /// `(e / len(fleets)) mod len`), so that every fleet size is seen on every layout. One
    /// scenario is built per entry with `scenario.synthetic.street_spacing_m` set to it (0: the
    /// open grid). Empty (the default): every episode runs on the scenario as configured.
    pub street_spacings_m: Vec<f64>,
    /// Only the first `learn_rvs` robots of each episode store transitions (0: all): the others
    /// act with the same policy and exploration, so an episode with 4,000 robots costs the
    /// gradient steps of one with `learn_rvs`.
    pub learn_rvs: usize,
    /// Every this many episodes (0: never), episode `e` with `e mod loose_mask_every =
    /// loose_mask_every - 1` runs with the robots' deadline mask loosened to
    /// `sim.rv_mask_margin_min = loose_mask_margin_min`, so that robots can hold orders past their
    /// deadline and the timeout penalty `r_pen` (Eq. 2) is seen in training (with the normal
    /// mask it never fires, and -r_P would train the same weights as the full reward).
    pub loose_mask_every: u32,
    /// The margin of the loosened episodes, in minutes (negative: plans may end that late).
    pub loose_mask_margin_min: f64,
    /// Seed of the scenario and of every training random stream (the shipped network is seed 2,
    /// the better of seeds 1 and 2 on the held-out seeds 101-110).
    pub seed: u64,
    /// Write a full training checkpoint every this many episodes (and after the last one).
    pub checkpoint_every: u32,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            hidden: 64,
            double_dqn: true,
            replay_capacity: 1_000_000,
            batch_size: 128,
            lr: 5e-4,
            gamma: 0.9,
            target_sync_steps: 1_000,
            huber_delta: 1.0,
            max_grad_norm: 10.0,
            eps_start: 1.0,
            eps_end: 0.05,
            eps_decay_transitions: 1_500_000,
            learning_starts: 10_000,
            train_every: 8,
            episodes: 48,
            episode_minutes: 120,
            episode_starts: vec![480, 660, 1020, 180, 840, 1200],
            fleets: vec![500, 1_000, 2_000, 4_000],
            street_spacings_m: Vec::new(),
            learn_rvs: 500,
            loose_mask_every: 3,
            loose_mask_margin_min: -10.0,
            seed: 2,
            checkpoint_every: 1,
        }
    }
}

impl TrainConfig {
    /// Rejects values no training can use; the error names the dotted key (`train.lr`).
    pub fn validate(&self) -> Result<(), (String, String)> {
        let bad = |k: &str, r: &str| Err((format!("train.{k}"), r.to_string()));
        if self.hidden == 0 || !self.hidden.is_multiple_of(8) {
            return bad("hidden", "must be a positive multiple of 8");
        }
        if self.replay_capacity == 0 {
            return bad("replay_capacity", "must be at least 1");
        }
        if self.batch_size == 0 {
            return bad("batch_size", "must be at least 1");
        }
        if !(self.lr.is_finite() && self.lr > 0.0) {
            return bad("lr", "must be a positive number");
        }
        if !(0.0..1.0).contains(&self.gamma) {
            return bad("gamma", "must be in [0, 1)");
        }
        if self.target_sync_steps == 0 {
            return bad("target_sync_steps", "must be at least 1");
        }
        if !(self.huber_delta.is_finite() && self.huber_delta > 0.0) {
            return bad("huber_delta", "must be a positive number");
        }
        if !(self.max_grad_norm.is_finite() && self.max_grad_norm >= 0.0) {
            return bad("max_grad_norm", "must be a finite number >= 0");
        }
        for (k, v) in [("eps_start", self.eps_start), ("eps_end", self.eps_end)] {
            if !(0.0..=1.0).contains(&v) {
                return bad(k, "must be in [0, 1]");
            }
        }
        if self.train_every == 0 {
            return bad("train_every", "must be at least 1");
        }
        if self.episode_minutes == 0 {
            return bad("episode_minutes", "must be at least 1");
        }
        if self.episode_starts.is_empty() {
            return bad("episode_starts", "needs at least one start minute");
        }
        if self.fleets.is_empty() || self.fleets.contains(&0) {
            return bad(
                "fleets",
                "needs at least one fleet, each of at least 1 robot",
            );
        }
        if self
            .street_spacings_m
            .iter()
            .any(|s| !(s.is_finite() && *s >= 0.0))
        {
            return bad(
                "street_spacings_m",
                "every spacing must be a finite number of metres >= 0",
            );
        }
        if !self.loose_mask_margin_min.is_finite() {
            return bad(
                "loose_mask_margin_min",
                "must be a finite number of minutes",
            );
        }
        if self.checkpoint_every == 0 {
            return bad("checkpoint_every", "must be at least 1");
        }
        Ok(())
    }

    /// Robots of episode `e`.
    pub fn fleet_of(&self, e: u32) -> usize {
        self.fleets[e as usize % self.fleets.len()]
    }

    /// First minute of episode `e` (`episode_starts` in turn).
    pub fn start_of(&self, e: u32) -> u32 {
        self.episode_starts[e as usize % self.episode_starts.len()]
    }

    /// Which of `layouts` scenarios episode `e` runs on (see `street_spacings_m`).
    pub fn layout_of(&self, e: u32, layouts: usize) -> usize {
        (e as usize / self.fleets.len().max(1)) % layouts.max(1)
    }

    /// The most robots of any episode (the scenario must have this many robot starts).
    pub fn max_fleet(&self) -> usize {
        self.fleets.iter().copied().max().unwrap_or(0)
    }

    /// Whether episode `e` runs with the loosened deadline mask.
    pub fn loose_mask(&self, e: u32) -> bool {
        self.loose_mask_every > 0 && e % self.loose_mask_every == self.loose_mask_every - 1
    }

    /// Epsilon after `transitions` transitions (linear schedule).
    pub fn epsilon(&self, transitions: u64) -> f64 {
        if self.eps_decay_transitions == 0 || transitions >= self.eps_decay_transitions {
            return self.eps_end;
        }
        let f = transitions as f64 / self.eps_decay_transitions as f64;
        self.eps_start + (self.eps_end - self.eps_start) * f
    }

    /// The part of the configuration a training run's result depends on, as text (everything
    /// except the checkpoint interval and the episode count, so that a run may be resumed to
    /// train longer).
    pub fn training_identity(&self) -> String {
        let c = TrainConfig {
            checkpoint_every: 1,
            episodes: 0,
            ..self.clone()
        };
        format!("{c:?}")
    }
}
