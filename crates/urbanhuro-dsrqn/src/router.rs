//! The trained DSRQN as the `urbanhuro` model's lower layer: greedy masked moves (Eq. 9) for all
//! movers of a sub-step in one batched forward pass, and the sensing value fed to KSubMR
//! (Eqs. 10-12):
//!
//! - `V_reg(g | s) = max_a Q(s at g, a)`, the state of the same robot as if it stood in `g`
//!   ([`Featurizer::features_at`]), the maximum over the moves open from `g` (the robot-open
//!   neighbours: a hypothetical location has no deadline mask);
//! - `v_s(o, d) = V_reg(drop-off of o | s_d) - V_reg(current cell of d | s_d)`, all pairs of one
//!   dispatch call in one forward pass (one row per pair plus one per distinct robot): the
//!   spec's value (`ksubmr.sensing_value = "gross"`);
//! - the net value in cells (`"net"`, the default): `w - (1 - gamma) max(V_reg(current), 0) n +
//!   V_reg(drop-off) - V_reg(current)`, with `w` and `n` the unsensed weight and the length in
//!   cells of the direct route current -> pickup -> drop-off. A Q-value is a discounted sum of
//!   cells sensed per move, so `(1 - gamma) V_reg(current)` is the cells per move the robot
//!   senses on its own where it is: the first two terms are the cells the delivery senses beyond
//!   what the robot would in the same moves, the last the Eq. 10-12 change of its prospects at
//!   the end, and the whole is in the unit of a courier's net value (cells), so that one
//!   `ksubmr.lambda` weighs both against `r_d`.
//!
//! Moves of one sub-step are assigned in turn, not independently ([`assign_moves`],
//! `dsrqn.claim_cells`, on by default): the robots of a sub-step are all scored on one snapshot
//! of the city, so neighbours that see the same unsensed cell all step into it and only the
//! first senses anything. In descending order of their best allowed Q-value, each robot takes
//! its best allowed move whose target cell no robot before it claimed in this sub-step (its
//! best allowed move if all are claimed), and claims that cell. The policy is still Eq. 9's
//! argmax, over the moves left open by the robots that chose before it.
//!
//! Beyond the paper, two inference options, both off for `urbanhuro`:
//!
//! - **An ensemble** (`dsrqn.ensemble`): the Q-values are the mean of several independently
//!   trained networks' ([`Mlp::forward_mean`]); the policy is the argmax of the mean, `V_reg`
//!   its masked max.
//! - **A guide** (the `urbanhuro-guided` model, [`Dsrqn::with_guide`], `dsrqn.guide_bonus`): a
//!   guide router (REASSIGN, JointDS's router, with its distinct target regions across the
//!   fleet) is asked for every robot's move, and its move's Q-value gets a bonus before the
//!   sub-step assignment: a robot follows the guide unless the network values another move by
//!   more than the bonus (a cell worth sensing on the way). The guide supplies the fleet-wide
//!   coordination that one shared local policy with a 0.9 discount does not learn; the network
//!   supplies the local detours. The value fed back to dispatch is the network's alone.
//! - **A guide that goes first** (the `urbanhuro-guided-territory` model, in `urbanhuro-policy`,
//!   with the territory sweep as its guide; [`Dsrqn::with_guide_first`]): after the fixed moves,
//!   every robot the guide has an allowed move for takes it, in mover order, unless a robot before
//!   it claimed that cell ([`take_guide_moves`]); the network is evaluated for, and assigns, only
//!   the robots left (no guide move, or a claimed one). It is the limit of a guide bonus above
//!   every Q-value difference, which the sweep's bonus of 100 was (chosen on seeds 101-110
//!   from 1, 3 and 100), without the forward passes the bonus made useless; the robots the bonus
//!   left to the guide were ordered by their Q-values, here by mover index.
//!
//! A robot holding an order already past its deadline drives the shortest path to its next stop
//! (configurable, [`crate::DsrqnConfig::late_orders_shortest_path`]): the mask stops constraining
//! it there, and wandering would only make the late order later.

use crate::features::{Featurizer, Layout};
use crate::network::{masked_argmax, masked_max, Mlp, Scratch, N_ACTIONS};
use urbanhuro_sim::{AgentIdx, CellId, City, Dir, Mover, OrderIdx, RoutingPolicy, SensingValue};

/// Reusable buffers for batched featurization and inference.
#[derive(Default, Clone, Debug)]
pub struct Workspace {
    /// Featurizer with its block cache.
    pub feat: Featurizer,
    /// States, `rows * feat.n_features()`.
    pub x: Vec<f32>,
    /// Q-values, `rows * 8`.
    pub q: Vec<f32>,
    /// Target cells claimed in the current sub-step.
    pub claims: Claims,
    scratch: Scratch,
    spare: Vec<f32>,
    member: Vec<f32>,
}

impl Workspace {
    /// Empty buffers and a featurizer of `layout`.
    pub fn with_layout(layout: Layout) -> Workspace {
        Workspace {
            feat: Featurizer::with_layout(layout),
            ..Workspace::default()
        }
    }

    /// Featurizes every mover at its own cell into `self.x` and computes their Q-values (the
    /// mean over `nets`, see [`Mlp::forward_mean`]).
    pub fn q_of_movers(&mut self, nets: &[Mlp], city: &City, movers: &[Mover]) {
        self.states_here(city, movers.iter().map(|m| m.agent));
        self.q_of_states(nets, movers.len());
    }

    /// The mean Q-values over `nets` of the first `n` states of `self.x` into `self.q`.
    fn q_of_states(&mut self, nets: &[Mlp], n: usize) {
        let (x, q) = (&self.x, &mut self.q);
        Mlp::forward_mean(nets, x, n, &mut self.scratch, q, &mut self.member);
    }

    /// Q-values of the movers listed in `rows` only (the others' rows are left 0): featurized
    /// and evaluated in one batch.
    pub fn q_of_rows(&mut self, nets: &[Mlp], city: &City, movers: &[Mover], rows: &[usize]) {
        self.states_here(city, rows.iter().map(|&i| movers[i].agent));
        let mut q = std::mem::take(&mut self.spare);
        if !rows.is_empty() {
            let n = rows.len();
            Mlp::forward_mean(
                nets,
                &self.x,
                n,
                &mut self.scratch,
                &mut q,
                &mut self.member,
            );
        }
        self.q.clear();
        self.q.resize(movers.len() * N_ACTIONS, 0.0);
        for (r, &i) in rows.iter().enumerate() {
            self.q[i * N_ACTIONS..(i + 1) * N_ACTIONS]
                .copy_from_slice(&q[r * N_ACTIONS..(r + 1) * N_ACTIONS]);
        }
        self.spare = q;
    }

    /// The states of `robots`, each at its own cell, into `self.x` (after preparing the
    /// featurizer for this sub-step).
    fn states_here(&mut self, city: &City, robots: impl Iterator<Item = AgentIdx>) {
        self.feat.prepare(city);
        self.x.clear();
        let at: Vec<(AgentIdx, CellId)> = robots.map(|a| (a, city.agent(a).cell)).collect();
        self.feat.features_of(city, &at, &mut self.x);
    }

    /// `v_s` of each `(robot, order)` pair (the gross value, see the module docs).
    pub fn sensing_values(
        &mut self,
        nets: &[Mlp],
        city: &City,
        pairs: &[(AgentIdx, OrderIdx)],
    ) -> Vec<f64> {
        self.values(nets, city, pairs)
            .into_iter()
            .map(|v| v.0)
            .collect()
    }

    /// The net `v_s` of each pair in cells (see the module docs): `routes[i] = (weight, cells)`
    /// of the pair's direct route.
    pub fn net_sensing_values(
        &mut self,
        nets: &[Mlp],
        city: &City,
        pairs: &[(AgentIdx, OrderIdx)],
        routes: &[(f64, f64)],
        gamma: f64,
    ) -> Vec<f64> {
        self.values(nets, city, pairs)
            .into_iter()
            .zip(routes)
            .map(|((dv, here), &(w, n))| w - (1.0 - gamma) * here.max(0.0) * n + dv)
            .collect()
    }

    /// `(V_reg(drop-off) - V_reg(current), V_reg(current))` of each pair, in one forward pass.
    fn values(
        &mut self,
        nets: &[Mlp],
        city: &City,
        pairs: &[(AgentIdx, OrderIdx)],
    ) -> Vec<(f64, f64)> {
        if pairs.is_empty() {
            return Vec::new();
        }
        self.feat.prepare(city);
        self.x.clear();
        let mut at: Vec<(AgentIdx, CellId)> = pairs
            .iter()
            .map(|&(a, o)| (a, city.order(o).spec.dropoff))
            .collect();
        // One "current cell" row per distinct robot, in agent order.
        let mut agents: Vec<AgentIdx> = pairs.iter().map(|p| p.0).collect();
        agents.sort_unstable();
        agents.dedup();
        at.extend(agents.iter().map(|&a| (a, city.agent(a).cell)));
        self.feat.features_of(city, &at, &mut self.x);
        self.q_of_states(nets, at.len());
        let v = |r: usize| {
            let mask = open_moves(city, at[r].1);
            masked_max(&self.q[r * N_ACTIONS..(r + 1) * N_ACTIONS], &mask).unwrap_or(0.0) as f64
        };
        let here: Vec<f64> = (0..agents.len()).map(|i| v(pairs.len() + i)).collect();
        pairs
            .iter()
            .enumerate()
            .map(|(i, &(a, _))| {
                let k = agents.binary_search(&a).expect("agent listed");
                (v(i) - here[k], here[k])
            })
            .collect()
    }
}

/// Target cells claimed in the current sub-step (a generation stamp per cell, so starting a
/// sub-step costs nothing).
#[derive(Default, Clone, Debug)]
pub struct Claims {
    stamp: Vec<u32>,
    generation: u32,
}

impl Claims {
    /// Starts a sub-step on a grid of `cells` cells: nothing is claimed.
    pub fn begin(&mut self, cells: usize) {
        if self.stamp.len() < cells {
            self.stamp.resize(cells, 0);
        }
        self.generation = self.generation.wrapping_add(1);
        if self.generation == 0 {
            self.stamp.fill(0);
            self.generation = 1;
        }
    }

    fn is_claimed(&self, c: CellId) -> bool {
        self.stamp[c as usize] == self.generation
    }

    fn claim(&mut self, c: CellId) {
        self.stamp[c as usize] = self.generation;
    }
}

/// The moves of one sub-step's movers (see the module docs). `fixed[i]` is `Some(choice)` for a
/// mover whose move is already decided (an exploration move, a late order's shortest path):
/// those claim their targets first, in mover order. The others choose in descending order of
/// their best allowed Q-value (ties: lower mover index first), each its best allowed move into a
/// cell not yet claimed, else its best allowed move; with `claim = false`, each simply takes its
/// best allowed move (the independent argmax).
pub fn assign_moves(
    city: &City,
    movers: &[Mover],
    q: &[f32],
    fixed: &[Option<Option<usize>>],
    claim: bool,
    claims: &mut Claims,
) -> Vec<Option<usize>> {
    let best = |i: usize| masked_argmax(&q[i * N_ACTIONS..(i + 1) * N_ACTIONS], &movers[i].mask);
    if !claim {
        return (0..movers.len())
            .map(|i| fixed[i].unwrap_or_else(|| best(i)))
            .collect();
    }
    let g = &city.grid;
    let width = g.width as i64;
    let cells: Vec<CellId> = movers.iter().map(|m| city.agent(m.agent).cell).collect();
    // The target of an allowed move (it stays on the grid), by cell arithmetic: no division.
    let target = |i: usize, k: usize| {
        let (dx, dy) = Dir::ALL[k].delta();
        let t = (cells[i] as i64 + dx as i64 + dy as i64 * width) as CellId;
        debug_assert_eq!(Some(t), g.neighbour(cells[i], Dir::ALL[k]));
        t
    };
    claims.begin(g.len());
    let mut out: Vec<Option<usize>> = vec![None; movers.len()];
    // Sort keys: descending best Q-value (in `f32::total_cmp`'s order), then ascending index.
    let key = |q: f32, i: usize| {
        let b = q.to_bits() as i32;
        let ordered = (b ^ (((b >> 31) as u32) >> 1) as i32) as u32 ^ 0x8000_0000;
        ((!ordered as u64) << 32) | i as u64
    };
    let mut free: Vec<u64> = Vec::with_capacity(movers.len());
    for (i, f) in fixed.iter().enumerate() {
        match f {
            Some(choice) => {
                out[i] = *choice;
                if let Some(k) = *choice {
                    claims.claim(target(i, k));
                }
            }
            None => {
                out[i] = best(i);
                if let Some(k) = out[i] {
                    free.push(key(q[i * N_ACTIONS + k], i));
                }
            }
        }
    }
    free.sort_unstable();
    for i in free.into_iter().map(|k| k as u32 as usize) {
        let first = out[i].expect("listed with a best move");
        // The best allowed move is the best unclaimed one when its own target is free (the
        // first maximum of a subset holding it); otherwise scan the unclaimed moves.
        let k = if !claims.is_claimed(target(i, first)) {
            first
        } else {
            let mut open = movers[i].mask;
            for (k, ok) in open.iter_mut().enumerate() {
                *ok = *ok && !claims.is_claimed(target(i, k));
            }
            masked_argmax(&q[i * N_ACTIONS..(i + 1) * N_ACTIONS], &open).unwrap_or(first)
        };
        claims.claim(target(i, k));
        out[i] = Some(k);
    }
    out
}

/// The move `router` would make for each mover, where the mover's mask allows it (a guide's
/// moves at inference, a teacher's labels in training).
pub fn allowed_moves_of(
    router: &mut dyn RoutingPolicy,
    city: &City,
    movers: &[Mover],
) -> Vec<Option<u8>> {
    let dirs = router.route(city, movers);
    movers
        .iter()
        .enumerate()
        .map(|(i, m)| {
            let d = dirs.get(i).copied().flatten()?.index();
            m.mask[d].then_some(d as u8)
        })
        .collect()
}

/// Makes `moves[i]`, the guide's allowed move, the fixed move of every mover not yet `fixed`,
/// in mover order, unless its target cell is claimed by a fixed mover or a guided one before it
/// (with `claim = false`, always): the guide-first assignment ([`Dsrqn::with_guide_first`]).
pub fn take_guide_moves(
    city: &City,
    movers: &[Mover],
    moves: &[Option<u8>],
    fixed: &mut [Option<Option<usize>>],
    claim: bool,
    claims: &mut Claims,
) {
    let g = &city.grid;
    let target = |i: usize, k: usize| {
        g.neighbour(city.agent(movers[i].agent).cell, Dir::ALL[k])
            .expect("an allowed move stays on the grid")
    };
    claims.begin(g.len());
    for (i, f) in fixed.iter().enumerate() {
        if let Some(Some(k)) = *f {
            claims.claim(target(i, k));
        }
    }
    for (i, m) in moves.iter().enumerate() {
        let Some(k) = m.map(usize::from) else {
            continue;
        };
        if fixed[i].is_some() {
            continue;
        }
        let t = target(i, k);
        if !claim || !claims.is_claimed(t) {
            claims.claim(t);
            fixed[i] = Some(Some(k));
        }
    }
}

/// Adds `bonus` to the Q-value of `moves[i]` for every mover whose move is not `fixed` (the
/// guided argmax: `dsrqn.guide_bonus`, `dsrqn.train_guide_bonus`).
pub fn add_bonus(q: &mut [f32], moves: &[Option<u8>], fixed: &[Option<Option<usize>>], bonus: f32) {
    for (i, (m, f)) in moves.iter().zip(fixed).enumerate() {
        if let (Some(d), None) = (m, f) {
            q[i * N_ACTIONS + *d as usize] += bonus;
        }
    }
}

/// The moves from `g` into robot-open cells.
pub fn open_moves(city: &City, g: CellId) -> [bool; 8] {
    city.grid.rv_neighbours(g).map(|n| n.is_some())
}

/// The shortest-path step of a robot holding an order already past its deadline, if any.
pub fn late_order_step(city: &City, m: &Mover) -> Option<Option<Dir>> {
    let ag = city.agent(m.agent);
    let late = ag
        .orders
        .iter()
        .any(|&o| city.order(o).spec.deadline < city.now);
    if !late {
        return None;
    }
    let step = city
        .next_stop(m.agent)
        .and_then(|(_, stop)| city.grid.rv_next_step(ag.cell, stop))
        .filter(|d| m.mask[d.index()]);
    Some(step)
}

/// Resolves a checkpoint path: as given (absolute, or relative to the working directory), else
/// relative to the workspace root this crate was built in (so tests, which run in their crate's
/// directory, find the shipped `models/` checkpoint).
pub fn resolve_checkpoint(p: &std::path::Path) -> std::path::PathBuf {
    if p.is_absolute() || p.exists() {
        return p.to_path_buf();
    }
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let alt = root.join(p);
    if alt.exists() {
        alt
    } else {
        p.to_path_buf()
    }
}

/// The trained router (inference only).
pub struct Dsrqn {
    /// The network, then the ensemble's other members (`dsrqn.ensemble`).
    nets: Vec<Mlp>,
    ws: Workspace,
    late_orders_shortest_path: bool,
    claim_cells: bool,
    gamma: f64,
    no_feedback: bool,
    epsilon: f64,
    rng: rand_chacha::ChaCha8Rng,
    /// A guide router and how its moves are used.
    guide: Option<(Box<dyn RoutingPolicy>, Guide)>,
}

/// How a guide's moves enter the argmax.
#[derive(Clone, Copy, Debug)]
enum Guide {
    /// Added to the Q-value of the guide's move (`urbanhuro-guided`, `dsrqn.guide_bonus`).
    Bonus(f32),
    /// Taken before the network is asked ([`take_guide_moves`]).
    First,
}

impl Dsrqn {
    /// A router with these weights.
    pub fn new(mlp: Mlp, late_orders_shortest_path: bool) -> Dsrqn {
        let layout = Layout::of_input(mlp.arch.input).expect("network input length of a layout");
        use rand::SeedableRng;
        Dsrqn {
            nets: vec![mlp],
            ws: Workspace::with_layout(layout),
            late_orders_shortest_path,
            claim_cells: true,
            gamma: crate::DsrqnConfig::default().gamma,
            no_feedback: false,
            epsilon: 0.0,
            rng: rand_chacha::ChaCha8Rng::seed_from_u64(0),
            guide: None,
        }
    }

    /// Loads the router from a checkpoint named in `[dsrqn] checkpoint` (see
    /// [`resolve_checkpoint`]); a missing, damaged or mismatched file is an error, never a
    /// fallback.
    pub fn from_config(cfg: &crate::DsrqnConfig) -> Result<Dsrqn, String> {
        Self::from_checkpoint(cfg, cfg.checkpoint.as_ref())
    }

    /// As [`Dsrqn::from_config`], with the network from `checkpoint` instead of
    /// `cfg.checkpoint` (the Eq. 2 ablations load their own networks).
    pub fn from_checkpoint(
        cfg: &crate::DsrqnConfig,
        checkpoint: Option<&std::path::PathBuf>,
    ) -> Result<Dsrqn, String> {
        let p = checkpoint.ok_or_else(|| {
            "model `urbanhuro` needs a trained network: set `[dsrqn] checkpoint = \"...\"` \
             (train one with `urbanhuro train experiments/train.toml`)"
                .to_string()
        })?;
        let path = resolve_checkpoint(p);
        let load = |path: &std::path::Path| -> Result<Mlp, String> {
            let mlp = crate::checkpoint::load_policy(path).map_err(|e| e.to_string())?;
            if mlp.arch.hidden != cfg.hidden {
                return Err(format!(
                    "checkpoint {} has hidden width {}, `[dsrqn] hidden` is {}",
                    path.display(),
                    mlp.arch.hidden,
                    cfg.hidden
                ));
            }
            Ok(mlp)
        };
        let mut d = Dsrqn::new(load(&path)?, cfg.late_orders_shortest_path);
        if checkpoint == cfg.checkpoint.as_ref() {
            for member in &cfg.ensemble {
                let path = resolve_checkpoint(member);
                let m = load(&path)?;
                if m.arch.input != d.nets[0].arch.input {
                    return Err(format!(
                        "ensemble member {} takes {} features, `[dsrqn] checkpoint` {}: \
                         members must share one feature layout",
                        path.display(),
                        m.arch.input,
                        d.nets[0].arch.input
                    ));
                }
                d.nets.push(m);
            }
        }
        d.set_epsilon(cfg.infer_epsilon, cfg.seed);
        d.claim_cells = cfg.claim_cells;
        d.gamma = cfg.gamma;
        Ok(d)
    }

    /// Random moves with probability `epsilon`, from a ChaCha8 stream keyed by `seed`.
    pub fn set_epsilon(&mut self, epsilon: f64, seed: u64) {
        use rand::SeedableRng;
        self.epsilon = epsilon;
        self.rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        self.rng.set_stream(11);
    }

    /// Feeds no sensing value back to the dispatch (`v_s = 0` for every robot pair): the
    /// `urbanhuro-no-feedback` model, which shows what the hybrid feedback buys.
    pub fn without_feedback(mut self) -> Dsrqn {
        self.no_feedback = true;
        self
    }

    /// Adds `bonus` to the Q-value of the move `guide` would make, for every robot the network
    /// routes (see `dsrqn.guide_bonus`); the value fed back to dispatch stays the network's.
    pub fn with_guide(mut self, guide: Box<dyn RoutingPolicy>, bonus: f64) -> Dsrqn {
        self.guide = Some((guide, Guide::Bonus(bonus as f32)));
        self
    }

    /// Takes the move `guide` would make for every robot it has an allowed, unclaimed one for,
    /// and lets the network route the others (see the module docs); the value fed back to
    /// dispatch stays the network's.
    pub fn with_guide_first(mut self, guide: Box<dyn RoutingPolicy>) -> Dsrqn {
        self.guide = Some((guide, Guide::First));
        self
    }

    /// The network (the first of an ensemble).
    pub fn mlp(&self) -> &Mlp {
        &self.nets[0]
    }

    /// The networks whose mean Q-values it acts on (one unless `dsrqn.ensemble` names more).
    pub fn nets(&self) -> &[Mlp] {
        &self.nets
    }
}

impl SensingValue for Dsrqn {
    fn rv_sensing_values(&mut self, city: &City, pairs: &[(AgentIdx, OrderIdx)]) -> Vec<f64> {
        if self.no_feedback {
            return vec![0.0; pairs.len()];
        }
        self.ws.sensing_values(&self.nets, city, pairs)
    }

    fn rv_net_sensing_values(
        &mut self,
        city: &City,
        pairs: &[(AgentIdx, OrderIdx)],
        routes: &[(f64, f64)],
        _per_cell: f64,
    ) -> Vec<f64> {
        if self.no_feedback {
            return vec![0.0; pairs.len()];
        }
        self.ws
            .net_sensing_values(&self.nets, city, pairs, routes, self.gamma)
    }
}

impl RoutingPolicy for Dsrqn {
    fn route(&mut self, city: &City, movers: &[Mover]) -> Vec<Option<Dir>> {
        let mut fixed: Vec<Option<Option<usize>>> = movers
            .iter()
            .map(|m| {
                if self.late_orders_shortest_path {
                    if let Some(step) = late_order_step(city, m) {
                        return Some(step.map(Dir::index));
                    }
                }
                if self.epsilon > 0.0 {
                    use rand::Rng;
                    let u: f64 = self.rng.random();
                    let pick: u32 = self.rng.random();
                    let n = m.mask.iter().filter(|&&b| b).count() as u32;
                    if u < self.epsilon && n > 0 {
                        return Some((0..8).filter(|&j| m.mask[j]).nth((pick % n) as usize));
                    }
                }
                // With no allowed move, the argmax needs no forward pass.
                (!m.mask.iter().any(|&b| b)).then_some(None)
            })
            .collect();
        let mut bonus_moves = None;
        if let Some((guide, mode)) = self.guide.as_mut() {
            let moves = allowed_moves_of(guide.as_mut(), city, movers);
            match *mode {
                Guide::First => take_guide_moves(
                    city,
                    movers,
                    &moves,
                    &mut fixed,
                    self.claim_cells,
                    &mut self.ws.claims,
                ),
                Guide::Bonus(b) => bonus_moves = Some((moves, b)),
            }
        }
        let rows: Vec<usize> = (0..movers.len()).filter(|&i| fixed[i].is_none()).collect();
        self.ws.q_of_rows(&self.nets, city, movers, &rows);
        if let Some((moves, bonus)) = bonus_moves {
            add_bonus(&mut self.ws.q, &moves, &fixed, bonus);
        }
        let ws = &mut self.ws;
        assign_moves(
            city,
            movers,
            &ws.q,
            &fixed,
            self.claim_cells,
            &mut ws.claims,
        )
        .into_iter()
        .map(|k| k.map(|k| Dir::ALL[k]))
        .collect()
    }

    fn feedback(&mut self, city: &City, moves: &[urbanhuro_sim::MoveFeedback]) {
        if let Some((guide, _)) = self.guide.as_mut() {
            guide.feedback(city, moves);
        }
    }

    fn slot_end(&mut self, city: &City, penalties: &[(AgentIdx, f64)]) {
        if let Some((guide, _)) = self.guide.as_mut() {
            guide.slot_end(city, penalties);
        }
    }
}
