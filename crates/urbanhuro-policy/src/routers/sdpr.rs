//! SDPR, K-shortest diversified path routing (paper Sec. IV-A.4, after lai2022optimized;
//! model-spec section 7). A robot holding orders drives to its next stop along one of `k`
//! shortest-ish paths that differ from each other, the one that covers the most unsensed cells;
//! an idle robot stays. With `k = 1` (the paper's setting, and FastD's router) the only path is
//! the shortest one and SDPR is exactly [`crate::routers::shortest`], which it calls.
//!
//! How this implementation reads lai2022optimized for `k > 1`:
//!
//! - **Candidate paths** come from the iterative penalty method: an A* search over robot-open
//!   cells returns a shortest path; every cell on it then has its entry cost multiplied by
//!   `1 + penalty` per use, and the search runs again, up to `4 k` times. The first path is a
//!   true shortest path (no penalty yet).
//! - **Length bound**: a path is kept only if its length is at most `(1 + max_stretch)` times the
//!   shortest length *and* at most the shortest length plus the robot's slack (the distance it
//!   can still drive before the earliest deadline of the orders it holds, from
//!   [`urbanhuro_sim::City::finish_plan`]), so a detour never makes an order late.
//! - **Diversity rule**: a path is kept only if, with every path kept before it, the share of
//!   shared cells (start and stop excluded) over the interior of the shorter path is at most
//!   `max_overlap`. At most `k` paths are kept.
//! - **Choice**: among the kept paths, the one whose cells (start excluded) carry the most
//!   unsensed weight now; ties to the shorter path, then the earlier one found.
//! - **Following**: a robot plans when its next stop changes (a new order, a pickup or drop-off
//!   done) and follows the plan; it replans when it is off the plan or the plan's next move is
//!   masked, and if the new plan's first move is masked too it takes the shortest-path step.
//! - The search is confined to the bounding box of start and stop grown by the allowed extra
//!   length (a longer path cannot leave it by more than that); outside it nothing is searched.
//!
//! Parameters: `[baselines.sdpr]` (`k` = 1, `max_stretch` = 0.3, `max_overlap` = 0.6,
//! `penalty` = 1). FastD always uses k = 1; LSTAlloc and AJRP read this section.

use crate::routers::shortest::step_to_next_stop;
use serde::{Deserialize, Serialize};
use std::cmp::Ordering;
use urbanhuro_sim::{
    AgentIdx, AgentKind, CellId, City, Dir, Mover, OrderState, RoutingPolicy, SensingValue,
};

/// SDPR parameters (`[baselines.sdpr]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SdprConfig {
    /// `k`: number of diversified paths to choose from (1 = the shortest path, the paper's setting).
    pub k: usize,
    /// A kept path is at most `1 + max_stretch` times as long as the shortest one.
    pub max_stretch: f64,
    /// Diversity rule: at most this share of a kept path's interior cells may lie on another kept path.
    pub max_overlap: f64,
    /// Penalty method: each time a cell lies on a found path its entry cost grows by this factor.
    pub penalty: f64,
}

impl Default for SdprConfig {
    fn default() -> Self {
        SdprConfig {
            k: 1,
            max_stretch: 0.3,
            max_overlap: 0.6,
            penalty: 1.0,
        }
    }
}

/// One candidate path: cells from the start (included) to the stop (included), and its length.
#[derive(Clone, Debug, PartialEq)]
pub struct Path {
    /// Cells, start first.
    pub cells: Vec<CellId>,
    /// Length in cells (diagonal steps count sqrt 2).
    pub len: f64,
}

#[derive(Clone, Debug)]
struct Plan {
    stop: CellId,
    cells: Vec<CellId>,
    pos: usize,
}

/// The SDPR router.
#[doc(alias = "SDPR")]
#[derive(Default)]
pub struct Sdpr {
    cfg: SdprConfig,
    plans: Vec<Option<Plan>>,
}

impl SensingValue for Sdpr {}

impl Sdpr {
    /// An SDPR router.
    pub fn new(cfg: SdprConfig) -> Sdpr {
        Sdpr {
            cfg,
            plans: Vec::new(),
        }
    }

    fn step(&mut self, city: &City, m: &Mover) -> Option<Dir> {
        if self.cfg.k <= 1 {
            return step_to_next_stop(city, m);
        }
        let (_, stop) = city.next_stop(m.agent)?;
        let cell = city.agent(m.agent).cell;
        if cell == stop {
            return None;
        }
        let a = m.agent as usize;
        if self.plans.len() < city.agents.len() {
            self.plans.resize(city.agents.len(), None);
        }
        let mut fresh = false;
        let on_plan = match &mut self.plans[a] {
            Some(p) if p.stop == stop => {
                if p.cells.get(p.pos + 1) == Some(&cell) {
                    p.pos += 1;
                }
                p.cells.get(p.pos) == Some(&cell)
            }
            _ => false,
        };
        if !on_plan {
            self.plans[a] = self.plan(city, m.agent, cell, stop);
            fresh = true;
        }
        for attempt in 0..2 {
            if let Some(d) = self.plans[a].as_ref().and_then(|p| next_dir(city, p)) {
                if m.mask[d.index()] {
                    return Some(d);
                }
            }
            if attempt == 0 && !fresh {
                self.plans[a] = self.plan(city, m.agent, cell, stop);
            } else {
                break;
            }
        }
        step_to_next_stop(city, m)
    }

    fn plan(&self, city: &City, a: AgentIdx, from: CellId, stop: CellId) -> Option<Plan> {
        let shortest = city.grid.rv_path_len(from, stop)?;
        let extra = (self.cfg.max_stretch.max(0.0) * shortest).min(slack_cells(city, a));
        let paths = diverse_paths(city, from, stop, shortest + extra, &self.cfg);
        let best = best_path(city, &paths)?;
        Some(Plan {
            stop,
            cells: best.cells.clone(),
            pos: 0,
        })
    }
}

fn next_dir(city: &City, p: &Plan) -> Option<Dir> {
    let (ax, ay) = city.grid.xy(*p.cells.get(p.pos)?);
    let (bx, by) = city.grid.xy(*p.cells.get(p.pos + 1)?);
    Dir::from_delta(bx - ax, by - ay)
}

/// Extra cells robot `a` can drive before the earliest deadline of the orders it holds becomes
/// unreachable (0 when every held order is already late or there is no slack).
pub fn slack_cells(city: &City, a: AgentIdx) -> f64 {
    let ag = city.agent(a);
    let earliest = ag
        .orders
        .iter()
        .filter(|&&o| {
            matches!(
                city.order(o).state,
                OrderState::Assigned(_) | OrderState::PickedUp(_)
            )
        })
        .map(|&o| city.order(o).spec.deadline)
        .filter(|&d| d >= city.now)
        .min();
    let Some(deadline) = earliest else { return 0.0 };
    let (_, finish) = city.finish_plan(a);
    let slack_min = deadline as f64 - city.now as f64 - finish;
    (slack_min * city.speed_cells_per_min(AgentKind::Robot)).max(0.0)
}

/// The kept path with the most unsensed weight (start excluded); ties to the shorter, then the
/// earlier path.
pub fn best_path<'p>(city: &City, paths: &'p [Path]) -> Option<&'p Path> {
    let mut best: Option<(f64, &Path)> = None;
    for p in paths {
        let w: f64 = p.cells[1..]
            .iter()
            .filter(|&&c| city.is_unsensed(c))
            .map(|&c| city.grid.weight(c) as f64)
            .sum();
        if best.is_none_or(|(bw, bp)| w > bw || (w == bw && p.len < bp.len)) {
            best = Some((w, p));
        }
    }
    best.map(|(_, p)| p)
}

/// Up to `cfg.k` diversified paths from `from` to `to` over robot-open cells, each at most
/// `max_len` long, by the iterative penalty method with the diversity rule of the module doc.
pub fn diverse_paths(
    city: &City,
    from: CellId,
    to: CellId,
    max_len: f64,
    cfg: &SdprConfig,
) -> Vec<Path> {
    let grid = &city.grid;
    let k = cfg.k.max(1);
    let margin = ((max_len - grid.octile(from, to)).max(0.0).ceil() as i32) + 1;
    let (fx, fy) = grid.xy(from);
    let (tx, ty) = grid.xy(to);
    let x0 = (fx.min(tx) - margin).max(0);
    let y0 = (fy.min(ty) - margin).max(0);
    let x1 = (fx.max(tx) + margin).min(grid.width as i32 - 1);
    let y1 = (fy.max(ty) + margin).min(grid.height as i32 - 1);
    let area = BoxArea {
        x0,
        y0,
        w: x1 - x0 + 1,
        h: y1 - y0 + 1,
    };
    let mut uses = vec![0u32; area.len()];
    let mut kept: Vec<Path> = Vec::new();
    let mut interiors: Vec<Vec<CellId>> = Vec::new();
    for _ in 0..4 * k {
        let Some(path) = penalised_astar(city, &area, from, to, &uses, cfg.penalty.max(0.0)) else {
            break;
        };
        let mut interior: Vec<CellId> = path.cells[1..path.cells.len() - 1].to_vec();
        for &c in &interior {
            uses[area.local(grid.xy(c))] += 1;
        }
        interior.sort_unstable();
        let short_enough = path.len <= max_len + 1e-9;
        let diverse = interiors
            .iter()
            .all(|q| overlap(&interior, q) <= cfg.max_overlap + 1e-12);
        let duplicate = kept.iter().any(|q| q.cells == path.cells);
        if (kept.is_empty() || (short_enough && diverse)) && !duplicate {
            kept.push(path);
            interiors.push(interior);
            if kept.len() >= k {
                break;
            }
        }
    }
    kept
}

/// Shared cells over the interior of the shorter path (both sorted); 1 when one is empty.
fn overlap(p: &[CellId], q: &[CellId]) -> f64 {
    let n = p.len().min(q.len());
    if n == 0 {
        return 1.0;
    }
    let (mut i, mut j, mut shared) = (0, 0, 0usize);
    while i < p.len() && j < q.len() {
        match p[i].cmp(&q[j]) {
            Ordering::Less => i += 1,
            Ordering::Greater => j += 1,
            Ordering::Equal => {
                shared += 1;
                i += 1;
                j += 1;
            }
        }
    }
    shared as f64 / n as f64
}

struct BoxArea {
    x0: i32,
    y0: i32,
    w: i32,
    h: i32,
}

impl BoxArea {
    fn len(&self) -> usize {
        (self.w * self.h) as usize
    }
    fn contains(&self, (x, y): (i32, i32)) -> bool {
        x >= self.x0 && y >= self.y0 && x < self.x0 + self.w && y < self.y0 + self.h
    }
    fn local(&self, (x, y): (i32, i32)) -> usize {
        ((y - self.y0) * self.w + (x - self.x0)) as usize
    }
}

/// A* inside `area` over robot-open cells; entering a cell used `u` times costs
/// `len * (1 + penalty * u)`. Returns the path and its true (unpenalised) length.
fn penalised_astar(
    city: &City,
    area: &BoxArea,
    from: CellId,
    to: CellId,
    uses: &[u32],
    penalty: f64,
) -> Option<Path> {
    let grid = &city.grid;
    if !grid.rv_accessible(to) || !area.contains(grid.xy(from)) || !area.contains(grid.xy(to)) {
        return None;
    }
    // The grid's one A* (octile heuristic, still a lower bound since penalties only add).
    let found = grid.astar(from, to, 1.0, |_, d, n| {
        let xy = grid.xy(n);
        (area.contains(xy) && grid.rv_accessible(n))
            .then(|| d.len() * (1.0 + penalty * uses[area.local(xy)] as f64))
    })?;
    let mut cells = Vec::with_capacity(found.moves.len() + 1);
    cells.push(from);
    let (mut c, mut len) = (from, 0.0);
    for d in &found.moves {
        c = grid
            .neighbour(c, *d)
            .expect("a path move stays inside the grid");
        cells.push(c);
        len += d.len();
    }
    Some(Path { cells, len })
}

impl RoutingPolicy for Sdpr {
    fn route(&mut self, city: &City, movers: &[Mover]) -> Vec<Option<Dir>> {
        movers.iter().map(|m| self.step(city, m)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::baselines::fastd::FastD;
    use crate::baselines::testkit::{with_router, Toy};
    use crate::routers::shortest::ShortestPath;
    use urbanhuro_sim::{run_to_end, Simulator};

    fn sdpr(k: usize) -> Sdpr {
        Sdpr::new(SdprConfig {
            k,
            ..Default::default()
        })
    }

    /// A 30 x 20 city with a wall robots must go around, two robots and a stream of orders.
    fn walled() -> Toy {
        let mut toy = Toy::new(30, 20).robot(2, 2).robot(27, 17);
        let mut open = vec![true; toy.grid.len()];
        for y in 0..15 {
            open[toy.at(15, y) as usize] = false;
        }
        toy.grid.rv_open = Some(open);
        for i in 0..12u32 {
            let (px, dx) = if i % 2 == 0 { (3, 27) } else { (26, 4) };
            toy = toy.order(
                i * 5,
                (px, (i % 5) as i32 + 2),
                (dx, (i % 7) as i32 + 1),
                60,
            );
        }
        toy
    }

    #[test]
    fn k1_is_exactly_the_shortest_path_router() {
        let toy = walled();
        let mut a = with_router(FastD::default(), ShortestPath);
        let mut b = with_router(FastD::default(), sdpr(1));
        let ra = run_to_end(&mut toy.sim(90), &mut a, |_, _| {}).unwrap();
        let rb = run_to_end(&mut toy.sim(90), &mut b, |_, _| {}).unwrap();
        assert!(ra.metrics.delivered_by_rvs > 0);
        assert_eq!(ra.event_hash, rb.event_hash);
        assert_eq!(ra.metrics, rb.metrics);
    }

    #[test]
    fn k3_paths_are_short_diverse_and_start_with_the_shortest() {
        let toy = Toy::new(30, 21).robot(2, 10);
        let sim = toy.sim(5);
        let city = sim.city();
        let (from, to) = (toy.at(2, 10), toy.at(22, 10));
        let cfg = SdprConfig {
            k: 3,
            ..Default::default()
        };
        let paths = diverse_paths(city, from, to, 26.0, &cfg);
        assert_eq!(paths.len(), 3);
        assert!(
            (paths[0].len - 20.0).abs() < 1e-9,
            "the first path is a shortest one"
        );
        for p in &paths {
            assert_eq!((p.cells[0], *p.cells.last().unwrap()), (from, to));
            assert!(p.len <= 26.0 + 1e-9);
            for w in p.cells.windows(2) {
                let ((ax, ay), (bx, by)) = (city.grid.xy(w[0]), city.grid.xy(w[1]));
                assert!(
                    Dir::from_delta(bx - ax, by - ay).is_some(),
                    "steps are moves"
                );
            }
        }
        let interior = |p: &Path| {
            let mut v = p.cells[1..p.cells.len() - 1].to_vec();
            v.sort_unstable();
            v
        };
        for i in 0..3 {
            for j in 0..i {
                assert!(overlap(&interior(&paths[i]), &interior(&paths[j])) <= cfg.max_overlap);
            }
        }
    }

    /// A robot at (2, 10) and an order from (22, 10) to `dropoff`, due `promise` minutes after
    /// minute 0, in a city where only the cells north of row 10 are worth sensing.
    fn north_worth(dropoff: (i32, i32), promise: u32) -> Toy {
        Toy::new(30, 21)
            .weights(|_, y| if y >= 11 { 1.0 } else { 0.0 })
            .robot(2, 10)
            .order(0, (22, 10), dropoff, promise)
    }

    /// The simulator of `toy` after one slot of FastD with SDPR at `k`.
    fn one_slot(toy: &Toy, k: usize) -> Simulator {
        let mut sim = toy.sim(5);
        sim.step(&mut with_router(FastD::default(), sdpr(k)));
        sim
    }

    /// The row robot 0 stands on.
    fn row(sim: &Simulator) -> i32 {
        sim.city().grid.xy(sim.city().agent(0).cell).1
    }

    #[test]
    fn k3_takes_the_path_with_most_unsensed_weight() {
        let toy = north_worth((22, 12), 90);
        let sim = one_slot(&toy, 3);
        // First move NE onto the northern path, then east along it.
        assert_eq!(sim.city().agent(0).orders.len(), 1);
        assert_eq!(row(&sim), 11);
        // The same city with k = 1 stays on the straight line.
        assert_eq!(row(&one_slot(&toy, 1)), 10);
    }

    #[test]
    fn no_slack_means_no_detour() {
        // Deadline just reachable on the shortest path: the plan is the shortest path.
        let sim = one_slot(&north_worth((22, 10), 9), 3);
        assert_eq!(row(&sim), 10);
        assert_eq!(slack_cells(sim.city(), 0), 0.0);
    }
}
