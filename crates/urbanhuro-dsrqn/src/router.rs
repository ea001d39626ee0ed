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
//! Moves of one sub-step are assigned in turn, not independently ([`assign_moves`]; a deviation,
//! DESIGN.md): the robots of a sub-step are all scored on one snapshot
//! of the city, so neighbours that see the same unsensed cell all step into it and only the
//! first senses anything. In descending order of their best allowed Q-value, each robot takes
//! its best allowed move whose target cell no robot before it claimed in this sub-step (its
//! best allowed move if all are claimed), and claims that cell. The policy is still Eq. 9's
//! argmax, over the moves left open by the robots that chose before it.
//!
//! A router beyond the paper may decide some robots' moves first and leave the rest to the
//! network ([`Dsrqn::fixed_moves`], [`Dsrqn::route_rest`]; the guided territory model in
//! `urbanhuro-policy`'s `variants`).
//!
//! A robot holding an order already past its deadline drives the shortest path to its next stop
//! (a deviation, DESIGN.md): the mask stops constraining it there, and wandering would only make
//! the late order later.

use crate::features::Featurizer;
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
}

impl Workspace {
    /// Featurizes every mover at its own cell into `self.x` and computes their Q-values.
    pub fn q_of_movers(&mut self, net: &Mlp, city: &City, movers: &[Mover]) {
        self.states_here(city, movers.iter().map(|m| m.agent));
        self.q_of_states(net, movers.len());
    }

    /// The Q-values of the first `n` states of `self.x` into `self.q`.
    fn q_of_states(&mut self, net: &Mlp, n: usize) {
        net.forward(&self.x, n, &mut self.scratch, &mut self.q);
    }

    /// Q-values of the movers listed in `rows` only (the others' rows are left 0): featurized
    /// and evaluated in one batch.
    pub fn q_of_rows(&mut self, net: &Mlp, city: &City, movers: &[Mover], rows: &[usize]) {
        self.states_here(city, rows.iter().map(|&i| movers[i].agent));
        let mut q = std::mem::take(&mut self.spare);
        if !rows.is_empty() {
            net.forward(&self.x, rows.len(), &mut self.scratch, &mut q);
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
        net: &Mlp,
        city: &City,
        pairs: &[(AgentIdx, OrderIdx)],
    ) -> Vec<f64> {
        self.values(net, city, pairs)
            .into_iter()
            .map(|v| v.0)
            .collect()
    }

    /// The net `v_s` of each pair in cells (see the module docs): `routes[i] = (weight, cells)`
    /// of the pair's direct route.
    pub fn net_sensing_values(
        &mut self,
        net: &Mlp,
        city: &City,
        pairs: &[(AgentIdx, OrderIdx)],
        routes: &[(f64, f64)],
        gamma: f64,
    ) -> Vec<f64> {
        self.values(net, city, pairs)
            .into_iter()
            .zip(routes)
            .map(|((dv, here), &(w, n))| w - (1.0 - gamma) * here.max(0.0) * n + dv)
            .collect()
    }

    /// `(V_reg(drop-off) - V_reg(current), V_reg(current))` of each pair, in one forward pass.
    fn values(
        &mut self,
        net: &Mlp,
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
        self.q_of_states(net, at.len());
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

    /// Whether a robot before claimed `c` in this sub-step.
    pub fn is_claimed(&self, c: CellId) -> bool {
        self.stamp[c as usize] == self.generation
    }

    /// Claims `c` for this sub-step.
    pub fn claim(&mut self, c: CellId) {
        self.stamp[c as usize] = self.generation;
    }
}

/// The moves of one sub-step's movers (see the module docs). `fixed[i]` is `Some(choice)` for a
/// mover whose move is already decided (an exploration move, a late order's shortest path):
/// those claim their targets first, in mover order. The others choose in descending order of
/// their best allowed Q-value (ties: lower mover index first), each its best allowed move into a
/// cell not yet claimed, else its best allowed move.
pub fn assign_moves(
    city: &City,
    movers: &[Mover],
    q: &[f32],
    fixed: &[Option<Option<usize>>],
    claims: &mut Claims,
) -> Vec<Option<usize>> {
    let best = |i: usize| masked_argmax(&q[i * N_ACTIONS..(i + 1) * N_ACTIONS], &movers[i].mask);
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

/// The environment variable naming a folder that holds the shipped `models/` (the Python wheel
/// sets it to the copy inside the package).
pub const DATA_DIR_VAR: &str = "URBANHURO_DATA";

/// Resolves a checkpoint path: as given (absolute, or relative to the working directory), else
/// relative to the folder [`DATA_DIR_VAR`] names, else relative to the workspace root this
/// crate was built in (so tests, which run in their crate's directory, find the shipped
/// `models/` checkpoint).
pub fn resolve_checkpoint(p: &std::path::Path) -> std::path::PathBuf {
    if p.is_absolute() || p.exists() {
        return p.to_path_buf();
    }
    let data = std::env::var_os(DATA_DIR_VAR).map(std::path::PathBuf::from);
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    data.into_iter()
        .chain([root])
        .map(|dir| dir.join(p))
        .find(|alt| alt.exists())
        .unwrap_or_else(|| p.to_path_buf())
}

/// The trained router (inference only).
pub struct Dsrqn {
    net: Mlp,
    ws: Workspace,
    gamma: f64,
    no_feedback: bool,
}

impl Dsrqn {
    /// A router with these weights.
    pub fn new(mlp: Mlp) -> Dsrqn {
        Dsrqn {
            net: mlp,
            ws: Workspace::default(),
            gamma: crate::TrainConfig::default().gamma,
            no_feedback: false,
        }
    }

    /// Loads the router from `checkpoint` (a path of `[dsrqn]` or `[dsrqn_ablations]`, see
    /// [`resolve_checkpoint`]); a missing, damaged or mismatched file is an error, never a
    /// fallback.
    pub fn from_checkpoint(checkpoint: Option<&std::path::PathBuf>) -> Result<Dsrqn, String> {
        let p = checkpoint.ok_or_else(|| {
            "model `urbanhuro` needs a trained network: set `[dsrqn] checkpoint = \"...\"` \
             (train one with `urbanhuro train experiments/train.toml`)"
                .to_string()
        })?;
        let path = resolve_checkpoint(p);
        let mlp = crate::checkpoint::load_policy(&path).map_err(|e| e.to_string())?;
        Ok(Dsrqn::new(mlp))
    }

    /// Feeds no sensing value back to the dispatch (`v_s = 0` for every robot pair): the
    /// `urbanhuro-no-feedback` model, which shows what the hybrid feedback buys.
    pub fn without_feedback(mut self) -> Dsrqn {
        self.no_feedback = true;
        self
    }

    /// The moves decided before the network is asked, one per mover: `Some(step)` for a robot
    /// holding a late order (its shortest-path step) or with no allowed move (`Some(None)`),
    /// `None` where the network chooses.
    pub fn fixed_moves(&self, city: &City, movers: &[Mover]) -> Vec<Option<Option<usize>>> {
        movers
            .iter()
            .map(|m| {
                if let Some(step) = late_order_step(city, m) {
                    return Some(step.map(Dir::index));
                }
                // With no allowed move, the argmax needs no forward pass.
                (!m.mask.iter().any(|&b| b)).then_some(None)
            })
            .collect()
    }

    /// The moves of `movers` given the ones already `fixed`: the network is evaluated for the
    /// others only, and every move is assigned in turn ([`assign_moves`]).
    pub fn route_rest(
        &mut self,
        city: &City,
        movers: &[Mover],
        fixed: &[Option<Option<usize>>],
    ) -> Vec<Option<Dir>> {
        let rows: Vec<usize> = (0..movers.len()).filter(|&i| fixed[i].is_none()).collect();
        self.ws.q_of_rows(&self.net, city, movers, &rows);
        let ws = &mut self.ws;
        assign_moves(city, movers, &ws.q, fixed, &mut ws.claims)
            .into_iter()
            .map(|k| k.map(|k| Dir::ALL[k]))
            .collect()
    }
}

impl SensingValue for Dsrqn {
    fn rv_sensing_values(&mut self, city: &City, pairs: &[(AgentIdx, OrderIdx)]) -> Vec<f64> {
        if self.no_feedback {
            return vec![0.0; pairs.len()];
        }
        self.ws.sensing_values(&self.net, city, pairs)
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
            .net_sensing_values(&self.net, city, pairs, routes, self.gamma)
    }
}

impl RoutingPolicy for Dsrqn {
    fn route(&mut self, city: &City, movers: &[Mover]) -> Vec<Option<Dir>> {
        let fixed = self.fixed_moves(city, movers);
        self.route_rest(city, movers, &fixed)
    }
}
