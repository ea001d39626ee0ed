//! The DSRQN state `s_t^i` of one robot (paper Sec. II, model-spec section 6) as a fixed-length
//! `f32` vector, plus local coverage and fleet features.
//!
//! Layout ([`N_FEATURES`] = 71 values, every one roughly in `[-2, 2]`; layout version 2):
//!
//! | index | feature |
//! |---|---|
//! | 0, 1 | time of day `t`: sin, cos of the minute of the day |
//! | 2 | availability `avail_t^i` (accepts new orders now) |
//! | 3 | agent type `type^i` (1 = robot; the network is shared by robots only) |
//! | 4 | orders held / capacity `c_d` |
//! | 5..17 | up to `c_d = 2` held orders `O_t^i`, 6 values each: present, picked up, offset (dx, dy) from the location to the order's next stop (pickup, or drop-off once on board) in units of 40 cells, slack to the deadline after the remaining octile travel and service (minutes / 30, clamped to `[-2, 2]`), fee / 10 |
//! | 17 | `neigh_t^i`: sensed neighbours in the past hour / 8 |
//! | 18, 19 | region properties `prop(g)`: open to robots, sensing weight |
//! | 20..28 | the 8 neighbours in action order: 1 unsensed and open, 0 sensed and open, -1 closed or outside |
//! | 28..36 | the 8 neighbours in action order: 1 if another robot stands there now |
//! | 36..45 | unsensed fraction of the open cells of the robot's 5x5-cell block and of the 8 blocks around it (action order); 0 outside the grid |
//! | 45..53 | same for the 8 15x15-cell blocks around the robot's 15x15 block |
//! | 53..61 | same for the 8 45x45-cell blocks around the robot's 45x45 block (a coarse view to +-67 cells) |
//! | 61 | other robots in the robot's 5x5 block, as a density (see below) |
//! | 62 | other robots in the robot's 15x15 block |
//! | 63..71 | robots in the 8 15x15 blocks around it (action order) |
//!
//! What changed from layout 1, and why (the fleet herded; DESIGN.md, "Robots that coordinate"):
//! the absolute location `g_t^i` (column and row over the grid size) is gone. One shared policy that sees
//! where it is on the map acts as a flow field: every robot in a region takes the same
//! direction and the fleet drifts to one edge. The state now says where the robot is only
//! relative to what matters to it (its orders' stops, unsensed cells and other robots at three
//! scales). The last-sensed offset `g_t^{i,last} - g_t^i` is gone too: every cell a robot
//! enters is sensed, so after its first move it is identically zero, and it was non-zero only
//! in [`Featurizer::features_at`]'s hypothetical states, a value training never showed the
//! network. The fleet features are new: robot density is `min(n / fair, 4) / 2`, where `n`
//! counts the robots in the block (the robot itself excluded) and `fair` is the fleet's share
//! for the block (robots x the block's open cells / all open cells), so the feature means the
//! same at 500 and at 4,000 robots; it is 0 where a block has no open cell.
//!
//! Block unsensed fractions are read once per slot from the city's incremental tally of 5x5
//! blocks ([`City::tally`], what [`City::is_unsensed`] says by block; no pass over the cells),
//! summed to the 15- and 45-cell tilings and cached by `(city.now, grid size)` ([`BlockCache`]):
//! within a slot they are up to one slot stale, the
//! neighbour cells (20..28) are always live. Robot positions (28..36, 61..71) are recounted at
//! every [`Featurizer::prepare`], i.e. every sub-step: they are live. A featurization costs a few
//! dozen loads.
//!
//! [`Featurizer::features_at`] featurizes "the same robot as if it stood in cell `g`" (orders'
//! offsets and slack, neighbours, blocks and robots around `g`; time and availability unchanged):
//! the input of `V_reg(g | s)`.

use urbanhuro_sim::{AgentIdx, CellId, City, Dir, OrderState};

/// Length of a state vector.
pub const N_FEATURES: usize = 71;
/// The range of each feature of the layout above (low, high): what the environments declare as
/// their observation space. The order offsets, slack and fee are clamped to `[-2, 2]`, the
/// sensing weight is a cell's configured weight (any value `>= 0`).
pub fn feature_bounds() -> ([f32; N_FEATURES], [f32; N_FEATURES]) {
    let mut lo = [0.0f32; N_FEATURES];
    let mut hi = [1.0f32; N_FEATURES];
    lo[0] = -1.0;
    lo[1] = -1.0;
    for k in 0..ORDER_SLOTS {
        for i in 5 + 6 * k + 2..5 + 6 * k + 6 {
            lo[i] = -2.0;
            hi[i] = 2.0;
        }
    }
    hi[19] = f32::INFINITY;
    lo[20..28].fill(-1.0);
    hi[61..71].fill(2.0);
    (lo, hi)
}

/// Version of the feature layout, stored in checkpoints: a network trained on another layout is
/// refused.
pub const FEATURES_VERSION: u32 = 2;

/// Batches of at least this many states are featurized on several threads
/// ([`Featurizer::features_of`]).
pub const PAR_MIN_STATES: usize = 256;

const SMALL: i32 = 5;
const LARGE: i32 = 15;
const COARSE: i32 = 45;
const _: () = assert!(
    LARGE % SMALL == 0 && COARSE % LARGE == 0 && SMALL as u32 == urbanhuro_sim::TALLY_BLOCK
);
const ORDER_SLOTS: usize = 2;

/// Per-block unsensed fractions at three scales, valid for one slot of one grid.
#[derive(Default, Clone, Debug)]
pub struct BlockCache {
    key: Option<(u32, u32, u32)>,
    small: Blocks,
    large: Blocks,
    coarse: Blocks,
}

/// One tiling of the grid into `size x size` blocks: open cells and unsensed fraction per block.
#[derive(Default, Clone, Debug)]
struct Blocks {
    size: i32,
    bw: i32,
    bh: i32,
    open: Vec<u32>,
    unsensed: Vec<u32>,
    frac: Vec<f32>,
}

impl Blocks {
    /// The tiling of `size x size` blocks of the whole grid, from a pass over the cells,
    /// unsensed as [`City::is_unsensed`] (the reference the tally is tested against).
    #[cfg(test)]
    fn rebuild(&mut self, city: &City, size: i32) {
        let g = &city.grid;
        self.size = size;
        self.bw = (g.width as i32 + size - 1) / size;
        self.bh = (g.height as i32 + size - 1) / size;
        let n = (self.bw * self.bh) as usize;
        self.open = vec![0; n];
        self.unsensed = vec![0; n];
        for c in 0..g.len() as CellId {
            if g.rv_accessible(c) {
                let (x, y) = g.xy(c);
                let b = ((y / size) * self.bw + x / size) as usize;
                self.open[b] += 1;
                self.unsensed[b] += city.is_unsensed(c) as u32;
            }
        }
        self.fractions();
    }

    /// The tiling of [`SMALL`]-cell blocks, read from the city's sensing tally.
    fn read_tally(&mut self, city: &City) {
        let t = city.tally();
        let (bw, bh) = t.blocks();
        self.size = SMALL;
        (self.bw, self.bh) = (bw as i32, bh as i32);
        let n = (bw * bh) as usize;
        self.open.clear();
        self.open.extend((0..n).map(|b| t.open(b)));
        self.unsensed.clear();
        self.unsensed.extend((0..n).map(|b| t.unsensed(b)));
        self.fractions();
    }

    /// The tiling of blocks `k` times as wide as `fine`'s, summed from `fine`'s counts (the same
    /// counts as a pass over the cells: `ceil(ceil(w / s) / k) = ceil(w / (s k))`).
    fn coarsen(&mut self, fine: &Blocks, k: i32) {
        self.size = fine.size * k;
        self.bw = (fine.bw + k - 1) / k;
        self.bh = (fine.bh + k - 1) / k;
        let n = (self.bw * self.bh) as usize;
        self.open.clear();
        self.open.resize(n, 0);
        self.unsensed.clear();
        self.unsensed.resize(n, 0);
        for fy in 0..fine.bh {
            for fx in 0..fine.bw {
                let f = (fy * fine.bw + fx) as usize;
                let b = ((fy / k) * self.bw + fx / k) as usize;
                self.open[b] += fine.open[f];
                self.unsensed[b] += fine.unsensed[f];
            }
        }
        self.fractions();
    }

    fn fractions(&mut self) {
        self.frac.clear();
        self.frac
            .extend(self.open.iter().zip(&self.unsensed).map(|(&o, &u)| {
                if o == 0 {
                    0.0
                } else {
                    u as f32 / o as f32
                }
            }));
    }

    /// The block index of `(bx, by)`, `None` outside the grid.
    #[inline]
    fn index(&self, bx: i32, by: i32) -> Option<usize> {
        (bx >= 0 && by >= 0 && bx < self.bw && by < self.bh).then(|| (by * self.bw + bx) as usize)
    }

    #[inline]
    fn at(&self, bx: i32, by: i32) -> f32 {
        self.index(bx, by).map_or(0.0, |b| self.frac[b])
    }
}

impl BlockCache {
    /// Forgets the cached slot (call when the city changes, e.g. a new episode).
    pub fn reset(&mut self) {
        self.key = None;
    }

    /// Recomputes the block statistics if `city` is at another slot or grid than the cache:
    /// one pass over the tally's blocks.
    pub fn refresh(&mut self, city: &City) {
        let key = (city.now, city.grid.width, city.grid.height);
        if self.key != Some(key) {
            self.small.read_tally(city);
            self.large.coarsen(&self.small, LARGE / SMALL);
            self.coarse.coarsen(&self.large, COARSE / LARGE);
            self.key = Some(key);
        }
    }
}

/// Where the robots stand now: counts per 5x5 and 15x15 block and the occupied cells.
#[derive(Default, Clone, Debug)]
struct Fleet {
    small: Vec<u32>,
    large: Vec<u32>,
    /// Robots per cell (only cells with robots are non-zero; cleared through `cells`).
    at: Vec<u16>,
    cells: Vec<CellId>,
    /// Robots per open cell of the whole grid.
    per_open: f32,
}

impl Fleet {
    fn recount(&mut self, city: &City, blocks: &BlockCache) {
        for &c in &self.cells {
            self.at[c as usize] = 0;
        }
        self.cells.clear();
        self.at.resize(city.grid.len(), 0);
        self.small.clear();
        self.small.resize(blocks.small.open.len(), 0);
        self.large.clear();
        self.large.resize(blocks.large.open.len(), 0);
        let mut n = 0u32;
        for a in city.robots() {
            let c = city.agent(a).cell;
            let (x, y) = city.grid.xy(c);
            if let Some(b) = blocks.small.index(x / SMALL, y / SMALL) {
                self.small[b] += 1;
            }
            if let Some(b) = blocks.large.index(x / LARGE, y / LARGE) {
                self.large[b] += 1;
            }
            if self.at[c as usize] == 0 {
                self.cells.push(c);
            }
            self.at[c as usize] = self.at[c as usize].saturating_add(1);
            n += 1;
        }
        let open: u32 = blocks.large.open.iter().sum();
        self.per_open = if open == 0 {
            0.0
        } else {
            n as f32 / open as f32
        };
    }

    /// Density feature of block `b` of `tiling` holding `count` robots, `own` of which is the
    /// robot being featurized.
    #[inline]
    fn density(&self, tiling: &Blocks, b: Option<usize>, counts: &[u32], own: bool) -> f32 {
        let Some(b) = b else { return 0.0 };
        let fair = self.per_open * tiling.open[b] as f32;
        if fair <= 0.0 {
            return 0.0;
        }
        let n = counts[b].saturating_sub(own as u32) as f32;
        (n / fair).min(4.0) / 2.0
    }
}

/// Builds state vectors; owns the block cache and the fleet counts.
#[derive(Default, Clone, Debug)]
pub struct Featurizer {
    blocks: BlockCache,
    fleet: Fleet,
    /// The minute of the last [`Featurizer::prepare`] and its time-of-day features.
    time: Option<(u32, [f32; 2])>,
}

impl Featurizer {
    /// A featurizer with an empty cache.
    pub fn new() -> Featurizer {
        Featurizer::default()
    }

    /// Values per state.
    pub fn n_features(&self) -> usize {
        N_FEATURES
    }

    /// Forgets cached block statistics (call at a new episode or run).
    pub fn reset(&mut self) {
        self.blocks.reset();
    }

    /// Brings the block cache to the city's current slot and recounts the robots (call once
    /// before featurizing a batch).
    pub fn prepare(&mut self, city: &City) {
        self.blocks.refresh(city);
        self.fleet.recount(city, &self.blocks);
        self.time = Some((city.now, time_of_day(city.now)));
    }

    /// Features 0 and 1 at minute `now` (computed once per slot in [`Featurizer::prepare`]).
    #[inline]
    fn time_of_day(&self, now: u32) -> [f32; 2] {
        match self.time {
            Some((t, v)) if t == now => v,
            _ => time_of_day(now),
        }
    }

    /// The state of robot `a` at its own cell, appended to `out`.
    pub fn features(&self, city: &City, a: AgentIdx, out: &mut Vec<f32>) {
        self.features_at(city, a, city.agent(a).cell, out)
    }

    /// The states of the `(robot, cell)` pairs `at` ([`Featurizer::features_at`] of each),
    /// appended to `out` in order. Batches of at least [`PAR_MIN_STATES`] run on rayon's pool;
    /// every row is the same whatever the split.
    pub fn features_of(&self, city: &City, at: &[(AgentIdx, CellId)], out: &mut Vec<f32>) {
        use rayon::prelude::*;
        let start = out.len();
        let width = self.n_features();
        out.resize(start + at.len() * width, 0.0);
        let rows = &mut out[start..];
        // The cells the state of pair `i` reads most (its 3 x 3 neighbourhood's sensing times
        // and robot counts) start loading two pairs ahead: on a large grid they are cache misses.
        let prefetch = |i: usize| {
            if let Some(&(_, c)) = at.get(i) {
                city.prefetch_window(c, 1);
                urbanhuro_sim::city::prefetch_window(&city.grid, &self.fleet.at, c, 1);
            }
        };
        let one =
            |buf: &mut Vec<f32>,
             (i, (row, &(a, c))): (usize, (&mut [f32], &(AgentIdx, CellId)))| {
                prefetch(i + 2);
                buf.clear();
                self.features_at(city, a, c, buf);
                row.copy_from_slice(buf);
            };
        if at.len() >= PAR_MIN_STATES && rayon::current_num_threads() > 1 {
            rows.par_chunks_mut(width)
                .zip(at)
                .enumerate()
                .with_min_len(PAR_MIN_STATES / 2)
                .for_each_init(|| Vec::with_capacity(width), one);
        } else {
            prefetch(0);
            prefetch(1);
            let mut buf = Vec::with_capacity(width);
            rows.chunks_mut(width)
                .zip(at)
                .enumerate()
                .for_each(|r| one(&mut buf, r));
        }
    }

    /// The state of robot `a` as if it stood in `cell`, appended to `out`
    /// ([`Featurizer::n_features`] values).
    /// Call [`Featurizer::prepare`] for this sub-step first.
    pub fn features_at(&self, city: &City, a: AgentIdx, cell: CellId, out: &mut Vec<f32>) {
        let g = &city.grid;
        let ag = city.agent(a);
        let start = out.len();
        let (x, y) = g.xy(cell);
        let (ox, oy) = g.xy(ag.cell);
        out.extend_from_slice(&self.time_of_day(city.now));
        out.push(city.accepts_orders(a) as u8 as f32);
        out.push(1.0);
        let cap = city.capacity(ag.kind).max(1);
        out.push(ag.orders.len() as f32 / cap as f32);
        let speed = city.speed_cells_per_min(ag.kind).max(1e-9);
        let cfg = &city.cfg;
        for k in 0..ORDER_SLOTS {
            match ag.orders.get(k) {
                None => out.extend_from_slice(&[0.0; 6]),
                Some(&o) => {
                    let ord = city.order(o);
                    let spec = &ord.spec;
                    let picked = matches!(ord.state, OrderState::PickedUp(_));
                    let stop = if picked { spec.dropoff } else { spec.pickup };
                    let (sx, sy) = g.xy(stop);
                    let rest = if picked {
                        g.octile(cell, spec.dropoff) / speed
                    } else {
                        (g.octile(cell, spec.pickup) + g.octile(spec.pickup, spec.dropoff)) / speed
                            + cfg.pickup_service_min as f64
                    } + cfg.dropoff_service_min as f64;
                    let slack = spec.deadline as f64 - city.now as f64 - rest;
                    out.push(1.0);
                    out.push(picked as u8 as f32);
                    out.push(clamp2((sx - x) as f32 / 40.0));
                    out.push(clamp2((sy - y) as f32 / 40.0));
                    out.push(clamp2((slack / 30.0) as f32));
                    out.push(clamp2((spec.fee / 10.0) as f32));
                }
            }
        }
        // `neigh_t^i` (`City::sensed_neighbours`) from the neighbours found once.
        let near = g.neighbours(cell);
        let sensed = near
            .iter()
            .flatten()
            .filter(|&&n| !city.is_unsensed(n))
            .count();
        out.push(sensed as f32 / 8.0);
        out.push(g.rv_accessible(cell) as u8 as f32);
        out.push(g.weight(cell));
        let fleet = &self.fleet;
        let open = g.rv_neighbours(cell);
        let mut occupied = [0.0f32; 8];
        for i in 0..8 {
            out.push(match open[i] {
                Some(n) => city.is_unsensed(n) as u8 as f32,
                None => -1.0,
            });
            if let Some(n) = near[i] {
                let others = fleet.at[n as usize].saturating_sub((n == ag.cell) as u16);
                occupied[i] = (others > 0) as u8 as f32;
            }
        }
        out.extend_from_slice(&occupied);
        let b = &self.blocks;
        // Block coordinates at the three scales (divisions by constants: no integer divide).
        let (sx, sy) = (x / SMALL, y / SMALL);
        let (lx, ly) = (x / LARGE, y / LARGE);
        let own_small = (sx, sy) == (ox / SMALL, oy / SMALL);
        let own_large = (ox / LARGE, oy / LARGE);
        let ring = |t: &Blocks, (bx, by): (i32, i32), out: &mut Vec<f32>| {
            for d in Dir::ALL {
                let (dx, dy) = d.delta();
                out.push(t.at(bx + dx, by + dy));
            }
        };
        out.push(b.small.at(sx, sy));
        ring(&b.small, (sx, sy), out);
        ring(&b.large, (lx, ly), out);
        ring(&b.coarse, (x / COARSE, y / COARSE), out);
        let small_b = b.small.index(sx, sy);
        out.push(fleet.density(&b.small, small_b, &fleet.small, own_small));
        let large_b = b.large.index(lx, ly);
        out.push(fleet.density(&b.large, large_b, &fleet.large, (lx, ly) == own_large));
        for d in Dir::ALL {
            let (dx, dy) = d.delta();
            let (bx, by) = (lx + dx, ly + dy);
            let bi = b.large.index(bx, by);
            out.push(fleet.density(&b.large, bi, &fleet.large, (bx, by) == own_large));
        }
        debug_assert_eq!(out.len() - start, N_FEATURES);
    }
}

/// The sine and cosine of the minute of the day (features 0 and 1).
fn time_of_day(now: u32) -> [f32; 2] {
    let day = (now % 1440) as f32 / 1440.0 * std::f32::consts::TAU;
    [day.sin(), day.cos()]
}

#[inline]
fn clamp2(v: f32) -> f32 {
    v.clamp(-2.0, 2.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use urbanhuro_sim::{
        Assignment, DispatchPolicy, Environment, Grid, Mover, RewardConfig, RoutingPolicy,
        Scenario, SensingValue, SimConfig, Simulator,
    };

    /// Assigns nothing; moves every robot east (or north-east) while it can.
    struct Nothing;
    impl SensingValue for Nothing {}
    impl DispatchPolicy for Nothing {
        fn dispatch(&mut self, _: &City, _: &mut dyn SensingValue) -> Vec<Assignment> {
            Vec::new()
        }
    }
    impl RoutingPolicy for Nothing {
        fn route(&mut self, _: &City, movers: &[Mover]) -> Vec<Option<Dir>> {
            movers
                .iter()
                .map(|m| [Dir::E, Dir::NE].into_iter().find(|d| m.mask[d.index()]))
                .collect()
        }
    }

    /// `n` robots on an open `w x h` grid (robot `i` starting in cell `i * stride` mod the
    /// grid), no orders, after `minutes` slots of [`Nothing`]'s east-bound moves.
    fn east_bound(w: u32, h: u32, n: usize, stride: u32, minutes: u32) -> Simulator {
        let sc = Scenario {
            name: "east".into(),
            grid: Grid::open(w, h, 50.0),
            orders: vec![],
            couriers: vec![],
            rv_starts: (0..n as u32).map(|i| (i * stride) % (w * h)).collect(),
            environment: Environment::default(),
            mdrp: None,
        };
        let cfg = SimConfig {
            duration_min: minutes,
            ..Default::default()
        };
        let mut sim = Simulator::new(&sc, n, cfg, RewardConfig::default()).unwrap();
        let mut model = urbanhuro_sim::Model {
            name: "east".into(),
            dispatch: Box::new(Nothing),
            routing: Box::new(Nothing),
        };
        for _ in 0..minutes {
            sim.step(&mut model);
        }
        sim
    }

    /// A batch featurized on the pool ([`Featurizer::features_of`], above [`PAR_MIN_STATES`]
    /// rows) is the rows of [`Featurizer::features_at`] one by one, in order.
    #[test]
    fn batched_states_are_the_states_one_by_one() {
        let (w, h) = (60u32, 50u32);
        let sim = east_bound(w, h, PAR_MIN_STATES + 44, 7_919, 3);
        let city = sim.city();
        let mut f = Featurizer::new();
        f.prepare(city);
        let at: Vec<(AgentIdx, CellId)> = city
            .robots()
            .enumerate()
            .map(|(i, a)| (a, (i as u32 * 31) % (w * h)))
            .collect();
        assert!(at.len() >= PAR_MIN_STATES);
        let mut batched = vec![9.0];
        f.features_of(city, &at, &mut batched);
        let mut one_by_one = vec![9.0];
        for &(a, c) in &at {
            f.features_at(city, a, c, &mut one_by_one);
        }
        assert_eq!(batched, one_by_one);
    }

    /// The 5-cell tiling read from the city's tally, and the 15- and 45-cell tilings summed
    /// from it, equal a pass over the cells, on a grid whose sides are no multiple of the block
    /// sizes, after robots sensed some cells.
    #[test]
    fn coarse_tilings_summed_from_fine_ones_equal_a_pass_over_the_cells() {
        let (w, h) = (101u32, 97u32);
        // 75 minutes: the cells sensed in the first 15 have left the 60-minute memory.
        let sim = east_bound(w, h, 40, 2_473, 75);
        let city = sim.city();
        let mut small = Blocks::default();
        small.read_tally(city);
        let mut direct = Blocks::default();
        direct.rebuild(city, SMALL);
        assert_eq!(
            (small.bw, small.bh, &small.open, &small.unsensed),
            (direct.bw, direct.bh, &direct.open, &direct.unsensed)
        );
        for (k, size) in [(LARGE / SMALL, LARGE), (COARSE / SMALL, COARSE)] {
            let mut direct = Blocks::default();
            direct.rebuild(city, size);
            let mut summed = Blocks::default();
            summed.coarsen(&small, k);
            assert_eq!(
                (summed.bw, summed.bh, &summed.open, &summed.unsensed),
                (direct.bw, direct.bh, &direct.open, &direct.unsensed)
            );
            assert_eq!(summed.frac, direct.frac);
        }
        assert!(
            small.unsensed.iter().sum::<u32>() < w * h,
            "nothing was sensed"
        );
    }
}
