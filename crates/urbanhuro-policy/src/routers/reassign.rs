//! REASSIGN (paper Sec. IV-A.4, after lesmana2019balancing; model-spec section 7): idle robots
//! are (re)assigned to distinct high-value unsensed target regions, balancing the load between
//! robots, and the assignment is rebalanced as coverage changes. JointDS's router.
//!
//! How this implementation reads the description:
//!
//! - **Regions** are square blocks of `block_cells x block_cells` cells. A block's value is the
//!   sensing weight of its robot-open cells that nobody sensed within the sensing memory.
//! - **Assignment** (every `rebalance_every_min` slots, and at the next slot whenever a robot's
//!   target runs out of unsensed cells or a robot becomes idle): every idle robot (no orders) is
//!   paired with every valuable block within `search_radius_blocks` blocks (Chebyshev) of its
//!   own, with score `value / (block_cells + distance)` — value per cell driven, the distance in
//!   cells (octile) from the robot to the block's centre. Pairs are taken greedily by descending
//!   score (ties to the lower robot, then block index). In the first round a block takes at most
//!   one robot, so targets are distinct; a robot that finds no free valuable block in range may
//!   join an already targeted block in a later round (at most `max_robots_per_block` robots per
//!   block; in round `j` a block's value counts as `value / (j + 1)`), which balances the load
//!   when robots outnumber valuable blocks. A robot with no pair stays where it is.
//! - **Moving**: an idle robot with a target heads for the unsensed robot-open cell (of positive weight) of its block
//!   nearest to it (octile, ties to the lower cell index) along the shortest robot path; once
//!   inside, this sweeps the block cell by cell. When the block has nothing left to sense the
//!   target is dropped and the robot waits for the next rebalance (the next slot).
//! - **Robots holding orders** drop their target and take the shortest path to their next stop
//!   under the simulator's mask ([`crate::routers::shortest`]).
//!
//! Parameters: `[baselines.reassign]` (`block_cells` = 10, `rebalance_every_min` = 5,
//! `search_radius_blocks` = 6, `max_robots_per_block` = 2).

use crate::routers::shortest::step_to_next_stop;
use serde::{Deserialize, Serialize};
use urbanhuro_sim::{
    AgentIdx, CellId, City, Dir, Grid, Mover, RoutingPolicy, SensingValue, TALLY_BLOCK,
};

/// REASSIGN parameters (`[baselines.reassign]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReassignConfig {
    /// Side of a target region (block) in cells (10 = 500 m at the default cell size).
    pub block_cells: u32,
    /// Slots between two periodic rebalances of the idle robots' targets.
    pub rebalance_every_min: u32,
    /// Blocks (Chebyshev, in blocks) around a robot's own block that it may be sent to.
    pub search_radius_blocks: u32,
    /// Most robots sharing one target block (1 = strictly distinct targets).
    pub max_robots_per_block: u32,
}

impl Default for ReassignConfig {
    fn default() -> Self {
        ReassignConfig {
            block_cells: 10,
            rebalance_every_min: 5,
            search_radius_blocks: 6,
            max_robots_per_block: 2,
        }
    }
}

/// The REASSIGN router.
#[doc(alias = "REASSIGN")]
#[derive(Default)]
pub struct Reassign {
    cfg: ReassignConfig,
    /// Target block per agent index.
    target: Vec<Option<u32>>,
    /// Idle robots the last rebalance found no block for (they wait for the next periodic one).
    parked: Vec<bool>,
    slot: Option<u32>,
    last_rebalance: Option<u32>,
    dirty: bool,
    /// The (score, robot, block) pairs of the last rebalance, kept to reuse the allocation.
    pairs: Vec<(f64, AgentIdx, u32)>,
}

impl SensingValue for Reassign {}

impl Reassign {
    /// A REASSIGN router.
    pub fn new(cfg: ReassignConfig) -> Reassign {
        Reassign {
            cfg: ReassignConfig {
                block_cells: cfg.block_cells.max(1),
                ..cfg
            },
            ..Default::default()
        }
    }

    /// The target block of agent `a`, if it has one (block index = `by * blocks_wide + bx`).
    pub fn target_of(&self, a: AgentIdx) -> Option<u32> {
        self.target.get(a as usize).copied().flatten()
    }

    fn blocks(&self, city: &City) -> (i32, i32) {
        let b = self.cfg.block_cells as i32;
        (
            (city.grid.width as i32 + b - 1) / b,
            (city.grid.height as i32 + b - 1) / b,
        )
    }

    fn block_of(&self, city: &City, c: CellId) -> (i32, i32) {
        let (x, y) = city.grid.xy(c);
        let b = self.cfg.block_cells as i32;
        (x / b, y / b)
    }

    /// Cells of block `(bx, by)`, row by row.
    fn block_cells<'c>(
        &self,
        city: &'c City,
        bx: i32,
        by: i32,
    ) -> impl Iterator<Item = CellId> + 'c {
        block_cells(&city.grid, self.cfg.block_cells as i32, bx, by)
    }

    /// Summed weight of the robot-open cells of every block unsensed now: from the city's
    /// sensing tally when a block is a whole number of tally blocks (the default, 10 = 2 x 5),
    /// else by a pass over the cells.
    fn block_values(&self, city: &City) -> Vec<f64> {
        let (bw, bh) = self.blocks(city);
        let mut value = vec![0.0f64; (bw * bh) as usize];
        let b = self.cfg.block_cells;
        if b.is_multiple_of(TALLY_BLOCK) {
            let k = b / TALLY_BLOCK;
            let t = city.tally();
            let (tw, th) = t.blocks();
            for ty in 0..th {
                for tx in 0..tw {
                    let i = ((ty / k) * bw as u32 + tx / k) as usize;
                    value[i] += t.unsensed_weight((ty * tw + tx) as usize);
                }
            }
            return value;
        }
        for by in 0..bh {
            for bx in 0..bw {
                value[(by * bw + bx) as usize] = self
                    .block_cells(city, bx, by)
                    .filter(|&c| city.grid.rv_accessible(c) && city.is_unsensed(c))
                    .map(|c| city.grid.weight(c) as f64)
                    .sum();
            }
        }
        value
    }

    /// Recomputes every idle robot's target (see the module doc).
    pub fn rebalance(&mut self, city: &City) {
        let n = city.agents.len();
        self.target.clear();
        self.target.resize(n, None);
        self.parked.clear();
        self.parked.resize(n, false);
        self.last_rebalance = Some(city.now);
        self.dirty = false;
        let (bw, bh) = self.blocks(city);
        let value = self.block_values(city);
        let b = self.cfg.block_cells as i32;
        let s = self.cfg.search_radius_blocks as i32;
        // (score, robot, block)
        let mut pairs = std::mem::take(&mut self.pairs);
        pairs.clear();
        let idle: Vec<AgentIdx> = city
            .robots()
            .filter(|&a| city.agent(a).orders.is_empty())
            .collect();
        for &a in &idle {
            let cell = city.agent(a).cell;
            let (rx, ry) = self.block_of(city, cell);
            for by in (ry - s).max(0)..=(ry + s).min(bh - 1) {
                for bx in (rx - s).max(0)..=(rx + s).min(bw - 1) {
                    let bi = (by * bw + bx) as usize;
                    if value[bi] <= 0.0 {
                        continue;
                    }
                    let cx = (bx * b + b / 2).min(city.grid.width as i32 - 1);
                    let cy = (by * b + b / 2).min(city.grid.height as i32 - 1);
                    let centre = city
                        .grid
                        .cell(cx, cy)
                        .expect("block centre inside the grid");
                    let dist = city.grid.octile(cell, centre);
                    pairs.push((value[bi] / (b as f64 + dist), a, bi as u32));
                }
            }
        }
        // A total order (score, then robot, then block), so the unstable sort is deterministic.
        pairs.sort_unstable_by(|p, q| q.0.total_cmp(&p.0).then(p.1.cmp(&q.1)).then(p.2.cmp(&q.2)));
        let mut count = vec![0u32; value.len()];
        for round in 0..self.cfg.max_robots_per_block.max(1) {
            for &(_, a, bi) in &pairs {
                if self.target[a as usize].is_none() && count[bi as usize] == round {
                    self.target[a as usize] = Some(bi);
                    count[bi as usize] += 1;
                }
            }
        }
        for &a in &idle {
            self.parked[a as usize] = self.target[a as usize].is_none();
        }
        self.pairs = pairs;
    }

    fn step(&mut self, city: &City, m: &Mover) -> Option<Dir> {
        let a = m.agent as usize;
        let ag = city.agent(m.agent);
        if !ag.orders.is_empty() {
            self.target[a] = None;
            self.parked[a] = false;
            return step_to_next_stop(city, m);
        }
        let Some(bi) = self.target[a] else {
            if !self.parked[a] {
                self.dirty = true; // newly idle: wants a target at the next slot
            }
            return None;
        };
        let (bw, _) = self.blocks(city);
        let (bx, by) = (bi as i32 % bw, bi as i32 / bw);
        let goal = self
            .block_cells(city, bx, by)
            .filter(|&c| {
                c != ag.cell
                    && city.grid.rv_accessible(c)
                    && city.is_unsensed(c)
                    && city.grid.weight(c) > 0.0
            })
            .map(|c| (city.grid.octile(ag.cell, c), c))
            .min_by(|p, q| p.0.total_cmp(&q.0).then(p.1.cmp(&q.1)));
        let Some((_, goal)) = goal else {
            self.target[a] = None;
            self.dirty = true;
            return None;
        };
        step_toward(city, m, ag.cell, goal)
    }
}

/// Cells of block `(bx, by)` of side `b`, row by row.
fn block_cells(grid: &Grid, b: i32, bx: i32, by: i32) -> impl Iterator<Item = CellId> + '_ {
    (by * b..(by + 1) * b)
        .flat_map(move |y| (bx * b..(bx + 1) * b).map(move |x| (x, y)))
        .filter_map(move |(x, y)| grid.cell(x, y))
}

/// The shortest-path step from `cell` toward `goal` if the mask allows it, else the allowed move
/// that brings the robot strictly nearer (octile), else `None`.
fn step_toward(city: &City, m: &Mover, cell: CellId, goal: CellId) -> Option<Dir> {
    if let Some(d) = city.grid.rv_next_step(cell, goal) {
        if m.mask[d.index()] {
            return Some(d);
        }
    }
    let here = city.grid.octile(cell, goal);
    Dir::ALL
        .iter()
        .copied()
        .filter(|d| m.mask[d.index()])
        .filter_map(|d| {
            city.grid
                .neighbour(cell, d)
                .map(|n| (city.grid.octile(n, goal), d))
        })
        .filter(|&(dist, _)| dist < here)
        .min_by(|p, q| p.0.total_cmp(&q.0).then(p.1.index().cmp(&q.1.index())))
        .map(|(_, d)| d)
}

impl RoutingPolicy for Reassign {
    fn route(&mut self, city: &City, movers: &[Mover]) -> Vec<Option<Dir>> {
        if self.slot != Some(city.now) {
            self.slot = Some(city.now);
            let every = self.cfg.rebalance_every_min.max(1);
            let due = self.last_rebalance.is_none_or(|t| city.now >= t + every);
            if due || self.dirty || self.target.len() != city.agents.len() {
                self.rebalance(city);
            }
        }
        movers.iter().map(|m| self.step(city, m)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::baselines::fastd::FastD;
    use crate::baselines::testkit::{mover, with_router, Toy};

    #[test]
    fn two_idle_robots_get_distinct_targets() {
        // Two 10 x 10 blocks; both robots start in the west one.
        let toy = Toy::new(20, 10).robot(4, 5).robot(4, 5);
        let sim = toy.sim(5);
        let city = sim.city();
        let mut r = Reassign::default();
        let moves = r.route(city, &[mover(city, 0), mover(city, 1)]);
        let (t0, t1) = (r.target_of(0), r.target_of(1));
        assert!(t0.is_some() && t1.is_some());
        assert_ne!(t0, t1);
        // The robot sent east moves east; the other sweeps its own block.
        let east = if t0 == Some(1) { 0 } else { 1 };
        assert!(moves[east].expect("moves").delta().0 > 0);
        assert!(moves[1 - east].is_some());
    }

    #[test]
    fn targets_favour_value_per_distance() {
        // The east block is worth 3x the west one: the single robot goes east although it
        // starts in the west block.
        let toy = Toy::new(20, 10)
            .weights(|x, _| if x >= 10 { 3.0 } else { 1.0 })
            .robot(4, 5);
        let sim = toy.sim(5);
        let mut r = Reassign::default();
        r.rebalance(sim.city());
        assert_eq!(r.target_of(0), Some(1));
    }

    #[test]
    fn robots_outnumbering_blocks_share_at_most_the_cap() {
        let toy = Toy::new(20, 10)
            .robot(4, 5)
            .robot(4, 5)
            .robot(4, 5)
            .robot(4, 5)
            .robot(4, 5);
        let sim = toy.sim(5);
        let mut r = Reassign::new(ReassignConfig {
            max_robots_per_block: 2,
            ..Default::default()
        });
        r.rebalance(sim.city());
        let targets: Vec<Option<u32>> = (0..5).map(|a| r.target_of(a)).collect();
        for b in [0, 1] {
            assert_eq!(targets.iter().filter(|&&t| t == Some(b)).count(), 2);
        }
        assert_eq!(targets.iter().filter(|t| t.is_none()).count(), 1);
    }

    #[test]
    fn robots_with_orders_head_to_their_stop() {
        let toy = Toy::new(20, 10).robot(4, 5).order(0, (4, 9), (4, 1), 60);
        let mut sim = toy.sim(5);
        let mut model = with_router(FastD::default(), Reassign::default());
        sim.step(&mut model);
        let city = sim.city();
        assert_eq!(city.agent(0).orders.len(), 1);
        let (x, y) = city.grid.xy(city.agent(0).cell);
        assert_eq!(x, 4);
        assert!(y > 5, "went north to the pickup");
    }

    #[test]
    fn an_exhausted_target_is_replaced() {
        // A single valuable cell per block; once the robot senses its cell it gets the other.
        let toy = Toy::new(20, 10)
            .weights(|x, y| {
                if (x, y) == (3, 5) || (x, y) == (15, 5) {
                    1.0
                } else {
                    0.0
                }
            })
            .robot(4, 5);
        let mut sim = toy.sim(20);
        let mut model = with_router(FastD::default(), Reassign::default());
        for _ in 0..10 {
            sim.step(&mut model);
        }
        let city = sim.city();
        assert!(!city.is_unsensed(toy.at(3, 5)));
        assert!(!city.is_unsensed(toy.at(15, 5)));
    }
}
