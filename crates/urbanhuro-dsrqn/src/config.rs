//! `[dsrqn]`: the network, its training (model-spec section 6) and the checkpoint it is loaded
//! from. Every field has a default; the paper's value is named where it gives one.

use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// DSRQN parameters (`[dsrqn]` of an experiment file).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DsrqnConfig {
    /// Checkpoint the `urbanhuro` model loads its Q-network from (weights-only or full training
    /// checkpoint). Relative paths are taken from the working directory, then from the
    /// workspace root. Default: the shipped `models/dsrqn-default.ckpt`. On open grids with a
    /// dense enough fleet `open_checkpoint` runs instead: to run this network everywhere, set
    /// `open_checkpoint_min_share` above 1 as well.
    pub checkpoint: Option<PathBuf>,
    /// More networks whose Q-values are averaged with `checkpoint`'s at inference (an ensemble
    /// of independently trained networks; beyond the paper). The policy is still Eq. 9's masked
    /// argmax, of the mean Q-value, and `V_reg` is the masked max of the mean. Empty (the
    /// default): `checkpoint` alone. Used only where `checkpoint` runs (not with
    /// `open_checkpoint`, not by the ablations, which load their own networks).
    pub ensemble: Vec<PathBuf>,
    /// A second network for open layouts (beyond the paper, which trains on one city): where
    /// at least `open_checkpoint_min_share` of the grid's cells are open to robots and the fleet
    /// has at least `open_checkpoint_min_density` robots per 1,000 open cells, the
    /// `urbanhuro` and `urbanhuro-no-feedback` models load this checkpoint instead of
    /// `checkpoint` ([`DsrqnConfig::checkpoint_for`]). A network learns the layout it was trained
    /// on and transfers neither from the street lattice to the open grid nor back, and one
    /// network trained across both layouts learned the lattice worse than a lattice-only one
    /// (`results/layouts/README.md`, `results/territory-state/README.md`). Default: the shipped
    /// `models/dsrqn-open.ckpt`. `None`: `checkpoint` everywhere.
    pub open_checkpoint: Option<PathBuf>,
    /// The share of robot-open cells from which `open_checkpoint` is used (default
    /// [`OPEN_MIN_SHARE`], 0.875, chosen on the synthetic layouts only); above 1, never (e.g.
    /// `--set dsrqn.open_checkpoint_min_share=2` runs `checkpoint` on every layout).
    pub open_checkpoint_min_share: f64,
    /// The fewest robots per 1,000 robot-open cells for `open_checkpoint` (default
    /// [`OPEN_MIN_DENSITY`], 0: any fleet). A floor for networks that, unlike the shipped
    /// pair, cover less than `checkpoint` with a sparse fleet on the open grid.
    pub open_checkpoint_min_density: f64,
    /// Width of the two hidden layers (`[state -> 64 -> 64 -> 8]`; the paper gives no size).
    /// 64 since 2026-12-18: a third of 128's multiply-adds, and on the held-out seeds 101-110
    /// the best of training seeds 1-2 covered 1.29 M robot cell-hours a run against 128's 1.31 M
    /// (plain DQN target), while a day at 4,000 robots ran in 14.5 s instead of 22.4 s.
    pub hidden: usize,
    /// Replay buffer capacity in transitions (paper: 10^6).
    pub replay_capacity: usize,
    /// Mini-batch size (paper: 128).
    pub batch_size: usize,
    /// Adam learning rate (paper: 0.01, 40-100x the usual DQN values; 0.01 diverged in our
    /// runs, 5e-4 trains: see the README).
    pub lr: f64,
    /// Learning rate after `lr_decay_steps` gradient steps (linear from `lr`; beyond the paper).
    pub lr_end: f64,
    /// Gradient steps over which the learning rate falls linearly from `lr` to `lr_end`; 0 keeps
    /// `lr` throughout (the default).
    pub lr_decay_steps: u64,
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
    /// Robot fleet size during training (`N^rv`) when `train_fleets` is empty.
    pub train_rvs: usize,
    /// Fleet sizes of the episodes, used in turn (episode `e` has entry `e mod len` robots); empty:
    /// every episode has `train_rvs`. The fleet of `n` is the first `n` robots of the scenario,
    /// as in a sweep.
    pub train_fleets: Vec<usize>,
    /// Street spacings of the synthetic city, in metres, for training across layouts: the
    /// episodes go through them in blocks of one full turn of `train_fleets` (episode `e` uses
    /// entry `(e / max(1, len(train_fleets))) mod len`), so that every fleet size is seen on
    /// every layout. The command line builds one scenario per entry with
    /// `scenario.synthetic.street_spacing_m` set to it (0: the open grid). Empty (the default):
    /// every episode runs on the scenario as configured.
    pub train_street_spacings_m: Vec<f64>,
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
    /// Seed of the scenario and of every training random stream.
    pub seed: u64,
    /// Write a full training checkpoint every this many episodes (and after the last one).
    pub checkpoint_every: u32,
    /// Robots holding an order that is already past its deadline take the shortest path (the
    /// mask no longer constrains them); off lets the network route them too.
    pub late_orders_shortest_path: bool,
    /// Probability of a uniformly random allowed move at inference (0 = greedy, Eq. 9, the
    /// default). With state layout 1 a small value (0.05) broke the herding of robots that
    /// share one deterministic policy (robot coverage 2.49 M cell-hours against 2.21 M greedy,
    /// 2026-12-13); with layout 2 and the sub-step assignment the greedy policy covers as much or
    /// more (ceiling share 84.8 % against 84.5 % at 1,000 robots, 90.0 % against 89.0 % at
    /// 4,000, held-out seeds 101-102, 2026-12-18), so exploration at inference is off.
    pub infer_epsilon: f64,
    /// The `urbanhuro-guided` model's bonus (in Q-value units, cells) added at inference to the
    /// Q-value of the move a guide router (REASSIGN) would make: each robot takes the masked
    /// argmax of `Q(s, a) + guide_bonus [a = guide's move]`, i.e. follows the guide unless
    /// another move is worth more than the bonus (beyond the paper; `urbanhuro` has no guide).
    pub guide_bonus: f64,
    /// The moves of one sub-step are assigned in turn, each robot avoiding the target cells of
    /// the robots that chose before it (`router::assign_moves`), in training and inference; off,
    /// every robot takes its own argmax on the same snapshot.
    pub claim_cells: bool,
    /// Double DQN targets (van Hasselt et al., 2016): the online network picks the next move
    /// (masked argmax), the target network values it, instead of the target network's own
    /// masked max (the paper's DQN target, `false`). On by default: at hidden width 64, over
    /// training seeds 1-3 on the held-out seeds 101-110 (500 and 2,000 robots), robot coverage
    /// 1.40 / 1.21 / 1.27 M cell-hours a run against 1.19 / 1.29 / 1.12 M with the plain target
    /// (2026-12-18).
    pub double_dqn: bool,
    /// Moves per stored transition (n-step returns, Sutton and Barto ch. 7): the rewards of the
    /// robot's next `n_step` moves, discounted, and a bootstrap `gamma^n_step` later. 1 is
    /// one-step Q-learning (the paper's DQN, the default).
    pub n_step: u32,
    /// Prioritized experience replay (Schaul et al., 2016, proportional variant;
    /// [`crate::priority`]): transitions are drawn with probability proportional to
    /// `(|TD error| + 0.001)^priority_alpha` and their losses weighted by importance sampling
    /// with exponent `priority_beta`, rising linearly to 1 over `priority_beta_steps` gradient
    /// steps. Off (uniform sampling, the paper's DQN) by default: at 48 episodes, training seeds
    /// 1-2 covered 1.35 M and 1.31 M robot cell-hours a run on the held-out seeds 101-110 with
    /// it against 1.42 M and 1.43 M without (2026-12-18, `results/train-v3/README.md`).
    pub prioritized_replay: bool,
    /// Priority exponent `alpha` (0 = uniform; Schaul et al.: 0.6).
    pub priority_alpha: f64,
    /// Importance-sampling exponent `beta` at the first gradient step (Schaul et al.: 0.4).
    pub priority_beta: f64,
    /// Gradient steps over which `beta` rises linearly to 1.
    pub priority_beta_steps: u64,
    /// Weight `lambda_E` of a large-margin imitation loss toward a teacher router's moves
    /// (DQfD, Hester et al. 2018: `max_a [Q(s, a) + l(a_E, a)] - Q(s, a_E)` on every sampled
    /// state the teacher labelled; beyond the paper). `urbanhuro train` uses the router of
    /// `teacher` (REASSIGN, JointDS's router, by default), asked every sub-step for every
    /// robot while DQN acts; its moves are labels, taken only with `explore_with_teacher`. 0
    /// (the default) and no `explore_with_teacher` ask no teacher.
    pub imitation_weight: f64,
    /// The margin `l(a_E, a)` of that loss for every move `a` but the teacher's.
    pub imitation_margin: f64,
    /// Exploration moves (probability epsilon) are the teacher router's move where it has an
    /// allowed one, instead of a uniformly random allowed move (beyond the paper; the teacher
    /// as for `imitation_weight`).
    pub explore_with_teacher: bool,
    /// Training acts as the `urbanhuro-guided` model does (beyond the paper): every greedy move
    /// is the masked argmax of the online Q-values plus this bonus on the teacher router's move
    /// (the teacher as for `imitation_weight`), so the replay holds the states a guided fleet
    /// visits; the learning targets are unchanged. 0 (the default): no guide in training.
    pub train_guide_bonus: f64,
    /// Train on feature layout 3 (beyond the paper; [`crate::features::Layout::Territory`]): the
    /// state of layout 2 and 14 features of the robot's own territory
    /// ([`urbanhuro_sim::Territories`]), so that a shared policy can tell its share of the city
    /// from the others'. A trained network carries its layout; inference follows it.
    pub territory_features: bool,
    /// The teacher router of `imitation_weight`, `explore_with_teacher` and `train_guide_bonus`
    /// for `urbanhuro train`: `"reassign"` (JointDS's router, the default) or `"territory"` (the
    /// territory sweep of `ksubmr-territory`, whose moves layout 3's state can represent).
    pub teacher: Teacher,
}

/// The teacher router of a training (`dsrqn.teacher`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Teacher {
    /// REASSIGN, JointDS's router.
    #[default]
    Reassign,
    /// The territory sweep (`urbanhuro_policy::routers::territory`).
    Territory,
}

/// The default `open_checkpoint_min_share`: midway between 3/4 (the 100 m street lattice of
/// 50 m cells, the most open layout on which the lattice network covers more than the open one:
/// 67 % and 91 % of the ceiling against 33 % and 56 % at 500 and 2,000 robots, seeds 101-110)
/// and 1 (the open grid, where the open network covers 78 % against 39 %, means of 500 and
/// 2,000 robots). Measured for the layout-2 pair shipped until 2026-12-24; the layout-3 pair
/// shipped since keeps the same order (seeds 101-110, robot cell-hours at 500 and 2,000 robots:
/// 100 m lattice 1.04x and 1.16x for the lattice network, 400 m 1.42x and 1.33x, open grid
/// 2.08x and 1.42x for the open network; `results/territory-state/`).
pub const OPEN_MIN_SHARE: f64 = (3.0 / 4.0 + 1.0) / 2.0;

/// The default `open_checkpoint_min_density`, robots per 1,000 robot-open cells: 0, the open
/// network at any density. For the shipped pair of layout-3 networks the open network covers
/// more on the open synthetic grid at every fleet measured (seeds 101-110, 160,000 cells: 1.07x
/// the lattice network's cell-hours at 50 robots, 1.51x at 200, 1.92x at 500, 1.39x at 2,000;
/// `results/territory-state/`). The layout-2 pair shipped before needed 2.19 (the lattice
/// network covered 1.15x the open one's at 50 and 200 robots; `results/layouts/`).
pub const OPEN_MIN_DENSITY: f64 = 0.0;

impl Default for DsrqnConfig {
    fn default() -> Self {
        DsrqnConfig {
            checkpoint: Some(PathBuf::from("models/dsrqn-default.ckpt")),
            ensemble: Vec::new(),
            open_checkpoint: Some(PathBuf::from("models/dsrqn-open.ckpt")),
            open_checkpoint_min_share: OPEN_MIN_SHARE,
            open_checkpoint_min_density: OPEN_MIN_DENSITY,
            hidden: 64,
            replay_capacity: 1_000_000,
            batch_size: 128,
            lr: 5e-4,
            lr_end: 5e-5,
            lr_decay_steps: 0,
            gamma: 0.9,
            target_sync_steps: 1_000,
            huber_delta: 1.0,
            max_grad_norm: 10.0,
            eps_start: 1.0,
            eps_end: 0.05,
            eps_decay_transitions: 1_000_000,
            learning_starts: 10_000,
            train_every: 16,
            episodes: 20,
            episode_minutes: 120,
            episode_starts: vec![480, 660, 1020, 180, 840, 1200],
            train_rvs: 500,
            train_fleets: Vec::new(),
            train_street_spacings_m: Vec::new(),
            learn_rvs: 0,
            loose_mask_every: 0,
            loose_mask_margin_min: -10.0,
            seed: 1,
            checkpoint_every: 1,
            late_orders_shortest_path: true,
            infer_epsilon: 0.0,
            guide_bonus: 1.0,
            claim_cells: true,
            double_dqn: true,
            n_step: 1,
            prioritized_replay: false,
            priority_alpha: 0.6,
            priority_beta: 0.4,
            priority_beta_steps: 500_000,
            imitation_weight: 0.0,
            imitation_margin: 0.8,
            explore_with_teacher: false,
            train_guide_bonus: 0.0,
            territory_features: false,
            teacher: Teacher::Reassign,
        }
    }
}

impl DsrqnConfig {
    /// Rejects values no training can use; the error names the key.
    pub fn validate(&self) -> Result<(), (String, String)> {
        let bad = |k: &str, r: &str| Err((format!("dsrqn.{k}"), r.to_string()));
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
        if !(self.lr_end.is_finite() && self.lr_end > 0.0) {
            return bad("lr_end", "must be a positive number");
        }
        if !(1..=64).contains(&self.n_step) {
            return bad("n_step", "must be in 1..=64");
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
        if self.train_fleets.contains(&0) {
            return bad("train_fleets", "every fleet needs at least 1 robot");
        }
        if self
            .train_street_spacings_m
            .iter()
            .any(|s| !(s.is_finite() && *s >= 0.0))
        {
            return bad(
                "train_street_spacings_m",
                "every spacing must be a finite number of metres >= 0",
            );
        }
        if !self.loose_mask_margin_min.is_finite() {
            return bad(
                "loose_mask_margin_min",
                "must be a finite number of minutes",
            );
        }
        for (k, v) in [
            ("priority_alpha", self.priority_alpha),
            ("priority_beta", self.priority_beta),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return bad(k, "must be in [0, 1]");
            }
        }
        for (k, v) in [
            ("imitation_weight", self.imitation_weight),
            ("imitation_margin", self.imitation_margin),
            ("train_guide_bonus", self.train_guide_bonus),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(k, "must be a finite number >= 0");
            }
        }
        if self.priority_beta_steps == 0 {
            return bad("priority_beta_steps", "must be at least 1");
        }
        if !(self.open_checkpoint_min_share.is_finite() && self.open_checkpoint_min_share >= 0.0) {
            return bad(
                "open_checkpoint_min_share",
                "must be a finite number >= 0 (above 1: never)",
            );
        }
        if !(self.open_checkpoint_min_density.is_finite()
            && self.open_checkpoint_min_density >= 0.0)
        {
            return bad(
                "open_checkpoint_min_density",
                "must be a finite number of robots per 1,000 cells >= 0",
            );
        }
        if !(self.guide_bonus.is_finite() && self.guide_bonus >= 0.0) {
            return bad("guide_bonus", "must be a finite number >= 0");
        }
        if self.checkpoint_every == 0 {
            return bad("checkpoint_every", "must be at least 1");
        }
        Ok(())
    }

    /// The checkpoint the `urbanhuro` model loads with `rvs` robots on a grid of `cells` cells,
    /// `open_cells` of them open to robots: `open_checkpoint` where the open share is at least
    /// `open_checkpoint_min_share` and the fleet at least `open_checkpoint_min_density` robots per
    /// 1,000 open cells, else `checkpoint`.
    pub fn checkpoint_for(&self, rvs: usize, open_cells: usize, cells: usize) -> Option<&PathBuf> {
        let share = open_cells as f64 / cells.max(1) as f64;
        let density = rvs as f64 * 1_000.0 / open_cells.max(1) as f64;
        match &self.open_checkpoint {
            Some(open)
                if share >= self.open_checkpoint_min_share
                    && density >= self.open_checkpoint_min_density =>
            {
                Some(open)
            }
            _ => self.checkpoint.as_ref(),
        }
    }

    /// Robots of episode `e`.
    pub fn fleet_of(&self, e: u32) -> usize {
        if self.train_fleets.is_empty() {
            self.train_rvs
        } else {
            self.train_fleets[e as usize % self.train_fleets.len()]
        }
    }

    /// Which of `layouts` scenarios episode `e` runs on (see `train_street_spacings_m`).
    pub fn layout_of(&self, e: u32, layouts: usize) -> usize {
        (e as usize / self.train_fleets.len().max(1)) % layouts.max(1)
    }

    /// The most robots of any episode (the scenario must have this many robot starts).
    pub fn max_fleet(&self) -> usize {
        self.train_fleets
            .iter()
            .copied()
            .max()
            .unwrap_or(self.train_rvs)
    }

    /// Whether episode `e` runs with the loosened deadline mask.
    pub fn loose_mask(&self, e: u32) -> bool {
        self.loose_mask_every > 0 && e % self.loose_mask_every == self.loose_mask_every - 1
    }

    /// Prioritized replay's importance-sampling exponent after `train_steps` gradient steps.
    pub fn priority_beta_at(&self, train_steps: u64) -> f64 {
        linear(
            self.priority_beta,
            1.0,
            train_steps,
            self.priority_beta_steps,
        )
    }

    /// The learning rate of the gradient step after `train_steps` steps (linear schedule).
    pub fn lr_at(&self, train_steps: u64) -> f64 {
        if self.lr_decay_steps == 0 {
            return self.lr;
        }
        linear(self.lr, self.lr_end, train_steps, self.lr_decay_steps)
    }

    /// Epsilon after `transitions` transitions (linear schedule).
    pub fn epsilon(&self, transitions: u64) -> f64 {
        if self.eps_decay_transitions == 0 || transitions >= self.eps_decay_transitions {
            return self.eps_end;
        }
        linear(
            self.eps_start,
            self.eps_end,
            transitions,
            self.eps_decay_transitions,
        )
    }

    /// The part of the configuration a training run's result depends on, as text (everything
    /// except the checkpoint path, the checkpoint interval and the episode count, so that a run
    /// may be resumed to train longer).
    pub fn training_identity(&self) -> String {
        let mut c = self.clone();
        c.checkpoint = None;
        c.ensemble.clear();
        c.open_checkpoint = None;
        // Inference-only keys, pinned to the defaults they had when this identity was defined
        // (not to today's defaults), so that a checkpoint's hash does not move with them.
        c.open_checkpoint_min_share = 0.875;
        c.open_checkpoint_min_density = 2.1875;
        c.checkpoint_every = 1;
        c.episodes = 0;
        c.infer_epsilon = 0.0;
        c.guide_bonus = 0.0;
        format!("{c:?}")
    }
}

/// The value `done / over` of the way from `from` to `to`, held at `to` from `over` on (the
/// linear schedules of epsilon, the learning rate and prioritized replay's beta).
fn linear(from: f64, to: f64, done: u64, over: u64) -> f64 {
    let f = (done as f64 / over as f64).min(1.0);
    from + (to - from) * f
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The learning rate falls linearly from `lr` to `lr_end` over `lr_decay_steps` gradient
    /// steps and stays there; with no decay it is `lr` throughout.
    #[test]
    fn learning_rate_falls_linearly_then_holds() {
        let mut c = DsrqnConfig {
            lr: 1e-3,
            lr_end: 1e-4,
            lr_decay_steps: 0,
            ..DsrqnConfig::default()
        };
        assert_eq!(c.lr_at(0), 1e-3);
        assert_eq!(c.lr_at(u64::MAX), 1e-3);
        c.lr_decay_steps = 1_000;
        assert_eq!(c.lr_at(0), 1e-3);
        assert!((c.lr_at(500) - 5.5e-4).abs() < 1e-12);
        assert!((c.lr_at(1_000) - 1e-4).abs() < 1e-12);
        assert!((c.lr_at(50_000) - 1e-4).abs() < 1e-12);
        c.lr_end = 0.0;
        assert!(c.validate().is_err());
    }
}
