//! TSMTC, Trajectory Scheduling for Maximum Task Coverage (paper Sec. IV-A.4, after
//! fan2019joint; model-spec section 7): every robot move goes to the neighbouring cell with the
//! highest coverage potential. HighS's router.
//!
//! How this implementation reads the description:
//!
//! - **Coverage potential** of a neighbour `n`: the cells within `radius` cells of `n` (a
//!   `(2 radius + 1)^2` square, Chebyshev distance) that nobody sensed within the sensing memory,
//!   each counted with its sensing weight divided by `1 + d`, `d` its octile distance to `n`.
//!   The decay is what makes the greedy rule cover anything: with a flat window sum every
//!   neighbour of a robot next to a small unsensed pocket has the same potential, and the robot
//!   circles the pocket without ever entering it; with the decay the potential rises toward
//!   unsensed cells and is highest on them. Each sub-step a robot takes the allowed move (the simulator's mask: open
//!   cells and, for a robot holding orders, deadline-safe moves) whose neighbour has the highest
//!   potential.
//! - **Tabu**: even with the decay, two pockets on opposite sides pull a robot back and forth
//!   between two cells forever. The potential rule therefore does not re-enter the cells of the
//!   robot's last `tabu_cells` moves unless every allowed move leads into one (a standard tabu
//!   list; it only removes moves that cover nothing).
//! - **Ties**, deterministically: a robot holding orders prefers the neighbour nearer (octile) to
//!   its next stop; an idle robot keeps its previous heading if it is among the best, else the
//!   lowest direction index (N, NE, E, ... clockwise).
//! - **Robots holding orders** follow the potential too, within the mask, so they sense on the
//!   way while the mask keeps every order deliverable on time; when the potential is flat (0
//!   everywhere around) they take the shortest-path step, and a robot holding an order whose
//!   deadline has already passed (the mask no longer constrains it) drives the shortest path to
//!   its next stop so the late order is not delayed further.
//! - **Flat potential, idle robot**: a robot in a fully sensed neighbourhood would otherwise
//!   stand still forever; it heads for the nearest robot-open unsensed cell (of positive weight) within
//!   `escape_radius` cells (ring search, ties to the lower cell index; kept until reached or
//!   sensed), and stays if there is none.
//!
//! Parameters: `[baselines.tsmtc]` (`radius` = 3, `escape_radius` = 40, `tabu_cells` = 4).

use crate::routers::shortest::step_to_next_stop;
use serde::{Deserialize, Serialize};
use urbanhuro_sim::{CellId, City, Dir, Mover, RoutingPolicy, SensingValue};

/// TSMTC parameters (`[baselines.tsmtc]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TsmtcConfig {
    /// Radius in cells (Chebyshev) of the coverage potential around a neighbour (3 = 150 m).
    pub radius: u32,
    /// Radius in cells of the search for an unsensed cell when the potential is flat.
    pub escape_radius: u32,
    /// Tabu memory: the potential rule does not step back into the cells of a robot's last this
    /// many moves (unless nothing else is allowed), which breaks back-and-forth loops.
    pub tabu_cells: u32,
}

impl Default for TsmtcConfig {
    fn default() -> Self {
        TsmtcConfig {
            radius: 3,
            escape_radius: 40,
            tabu_cells: 4,
        }
    }
}

/// The TSMTC router.
#[doc(alias = "TSMTC")]
#[derive(Default)]
pub struct Tsmtc {
    cfg: TsmtcConfig,
    heading: Vec<Option<Dir>>,
    recent: Vec<Vec<CellId>>,
    escape: Vec<Option<CellId>>,
    no_escape_until: Vec<u32>,
    patch: Vec<f64>,
    decay: Vec<f64>,
}

impl SensingValue for Tsmtc {}

impl Tsmtc {
    /// A TSMTC router.
    pub fn new(cfg: TsmtcConfig) -> Tsmtc {
        Tsmtc {
            cfg,
            ..Default::default()
        }
    }

    /// Coverage potential of each of the 8 neighbours of `c` (0 outside the grid).
    pub fn potentials(&mut self, city: &City, c: CellId) -> [f64; 8] {
        let r = self.cfg.radius as i32;
        let side = 2 * r + 3; // the union of the 8 windows
        let s = side as usize;
        let win = (2 * r + 1) as usize;
        if self.decay.len() != win * win {
            // 1 / (1 + octile offset) for every offset of a window.
            self.decay = (0..win * win)
                .map(|k| {
                    let (dx, dy) = ((k % win) as i32 - r, (k / win) as i32 - r);
                    let (lo, hi) = (dx.abs().min(dy.abs()) as f64, dx.abs().max(dy.abs()) as f64);
                    1.0 / (1.0 + lo * std::f64::consts::SQRT_2 + (hi - lo))
                })
                .collect();
        }
        // Unsensed weight over the patch centred on `c`.
        self.patch.clear();
        let (cx, cy) = city.grid.xy(c);
        let (ox, oy) = (cx - r - 1, cy - r - 1);
        for j in 0..side {
            city.unsensed_weights_row(ox, ox + side - 1, oy + j, &mut self.patch);
        }
        // The 8 windows at once (8 independent chains the CPU overlaps), each summed in the
        // order of a window alone: row by row, each row from its first cell, starting from the
        // neutral element of `f64`'s `Sum`, so every potential has the bits of that order.
        // The neighbour's window starts at patch column dx + 1, row dy + 1.
        let start = Dir::ALL.map(|d| {
            let (dx, dy) = d.delta();
            (dy + 1) as usize * s + (dx + 1) as usize
        });
        let zero: f64 = std::iter::empty::<f64>().sum();
        let mut out = [0.0f64; 8];
        for wj in 0..win {
            let dec = &self.decay[wj * win..(wj + 1) * win];
            let mut row = [zero; 8];
            for (k, &kk) in dec.iter().enumerate() {
                for (r, &o) in row.iter_mut().zip(&start) {
                    *r += self.patch[o + wj * s + k] * kk;
                }
            }
            for (p, r) in out.iter_mut().zip(row) {
                *p += r;
            }
        }
        for d in Dir::ALL {
            if city.grid.neighbour(c, d).is_none() {
                out[d.index()] = 0.0;
            }
        }
        out
    }

    fn step(&mut self, city: &City, m: &Mover) -> Option<Dir> {
        let a = m.agent as usize;
        if self.heading.len() < city.agents.len() {
            self.heading.resize(city.agents.len(), None);
            self.escape.resize(city.agents.len(), None);
            self.no_escape_until.resize(city.agents.len(), 0);
            self.recent.resize(city.agents.len(), Vec::new());
        }
        let ag = city.agent(m.agent);
        let holding = !ag.orders.is_empty();
        if holding {
            self.escape[a] = None;
            let overdue = ag
                .orders
                .iter()
                .any(|&o| city.order(o).spec.deadline < city.now);
            if overdue {
                return step_to_next_stop(city, m);
            }
        }
        // Tabu: the cells of the last `tabu_cells` moves are not re-entered by the potential
        // rule unless every allowed move leads into one.
        let recent = &mut self.recent[a];
        if recent.last() != Some(&ag.cell) {
            recent.push(ag.cell);
            let keep = self.cfg.tabu_cells as usize + 1;
            if recent.len() > keep {
                recent.drain(..recent.len() - keep);
            }
        }
        let mut ok = m.mask;
        for d in Dir::ALL {
            if let Some(n) = city.grid.neighbour(ag.cell, d) {
                if recent.contains(&n) {
                    ok[d.index()] = false;
                }
            }
        }
        if !ok.iter().any(|&x| x) {
            ok = m.mask;
        }
        let pot = self.potentials(city, ag.cell);
        let best = Dir::ALL
            .iter()
            .filter(|d| ok[d.index()])
            .map(|d| pot[d.index()])
            .fold(0.0, f64::max);
        let choice = if best > 0.0 {
            let ties = Dir::ALL
                .iter()
                .copied()
                .filter(|d| ok[d.index()] && pot[d.index()] == best);
            if holding {
                let stop = city.next_stop(m.agent).map(|(_, s)| s);
                ties.min_by(|p, q| {
                    let dist = |d: &Dir| match (stop, city.grid.neighbour(ag.cell, *d)) {
                        (Some(s), Some(n)) => city.grid.octile(n, s),
                        _ => 0.0,
                    };
                    dist(p).total_cmp(&dist(q)).then(p.index().cmp(&q.index()))
                })
            } else {
                let ties: Vec<Dir> = ties.collect();
                match self.heading[a] {
                    Some(h) if ties.contains(&h) => Some(h),
                    _ => ties.first().copied(),
                }
            }
        } else if holding {
            step_to_next_stop(city, m)
        } else {
            self.escape_step(city, m)
        };
        self.heading[a] = choice;
        if choice.is_some() && !holding && best > 0.0 {
            self.escape[a] = None;
        }
        choice
    }

    fn escape_step(&mut self, city: &City, m: &Mover) -> Option<Dir> {
        let a = m.agent as usize;
        let cell = city.agent(m.agent).cell;
        let valid = |t: CellId| t != cell && city.is_unsensed(t);
        if !self.escape[a].is_some_and(valid) {
            // A robot whose search found nothing searches again next slot, not every sub-step
            // (no cell becomes unsensed within a slot).
            if self.no_escape_until[a] > city.now {
                return None;
            }
            self.escape[a] = nearest_unsensed(city, cell, 1, self.cfg.escape_radius);
            if self.escape[a].is_none() {
                self.no_escape_until[a] = city.now + 1;
            }
        }
        let target = self.escape[a]?;
        let d = city.grid.rv_next_step(cell, target)?;
        m.mask[d.index()].then_some(d)
    }
}

/// The robot-open unsensed cell of positive weight nearest (octile) to `c` on the Chebyshev rings `r0..=r1`, ties to
/// the lower cell index. Rings are scanned outward and the search stops at the first ring where
/// a cell is found once no farther ring can hold a nearer or equally near one.
pub fn nearest_unsensed(city: &City, c: CellId, r0: u32, r1: u32) -> Option<CellId> {
    let (cx, cy) = city.grid.xy(c);
    let mut best: Option<(f64, CellId)> = None;
    for r in r0.max(1) as i32..=r1 as i32 {
        // Every cell on ring r is at least r away (octile >= Chebyshev).
        if best.is_some_and(|(d, _)| d < r as f64) {
            break;
        }
        for y in cy - r..=cy + r {
            let edge = y == cy - r || y == cy + r;
            let step = if edge { 1 } else { 2 * r as usize };
            for x in (cx - r..=cx + r).step_by(step) {
                let Some(g) = city.grid.cell(x, y) else {
                    continue;
                };
                if !city.is_unsensed(g) || !city.grid.rv_accessible(g) || city.grid.weight(g) <= 0.0
                {
                    continue;
                }
                let d = city.grid.octile(c, g);
                if best.is_none_or(|(bd, bg)| d < bd || (d == bd && g < bg)) {
                    best = Some((d, g));
                }
            }
        }
    }
    best.map(|(_, g)| g)
}

impl RoutingPolicy for Tsmtc {
    fn route(&mut self, city: &City, movers: &[Mover]) -> Vec<Option<Dir>> {
        // The window two robots ahead starts loading while this one is scored.
        let r = self.cfg.radius as i32 + 1;
        let prefetch = |i: usize| {
            if let Some(m) = movers.get(i) {
                city.prefetch_window(city.agent(m.agent).cell, r);
            }
        };
        prefetch(0);
        prefetch(1);
        movers
            .iter()
            .enumerate()
            .map(|(i, m)| {
                prefetch(i + 2);
                self.step(city, m)
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::baselines::fastd::FastD;
    use crate::baselines::testkit::{mover, with_router, Toy};
    use urbanhuro_sim::Event;

    /// Where `r` sends robot 0 of `toy` in the first slot.
    fn first_move(mut r: Tsmtc, toy: &Toy) -> Option<Dir> {
        let sim = toy.sim(5);
        r.route(sim.city(), &[mover(sim.city(), 0)])[0]
    }

    #[test]
    fn moves_toward_the_unsensed_side() {
        // A robot at (20, 10) of a city whose cell weights are `w`.
        let first = |w: fn(i32, i32) -> f32| {
            let toy = Toy::new(41, 21).weights(w).robot(20, 10);
            first_move(Tsmtc::default(), &toy).expect("a move")
        };
        let d = first(|x, _| if x > 20 { 1.0 } else { 0.0 });
        // E, NE and SE see the same unsensed mass (ties to the lowest direction index).
        assert!(d.delta().0 > 0, "into the unsensed half, not {d:?}");
        assert_eq!(d, Dir::NE);
        // Mirror image: the robot goes west.
        let d = first(|x, _| if x < 20 { 1.0 } else { 0.0 });
        assert!(d.delta().0 < 0, "into the unsensed half, not {d:?}");
    }

    #[test]
    fn row_weights_are_the_cells_unsensed_weights() {
        let toy = Toy::new(9, 7)
            .weights(|x, y| (x * 7 + y) as f32 * 0.25)
            .robot(4, 3);
        let mut sim = toy.sim(5);
        let mut model = with_router(FastD::default(), Tsmtc::default());
        for _ in 0..3 {
            sim.step(&mut model);
        }
        let city = sim.city();
        let sensed = (0..63).filter(|&c| !city.is_unsensed(c)).count();
        assert!(sensed > 1, "the robot has sensed cells");
        for y in -2..9 {
            for (x0, x1) in [(-3, 2), (0, 8), (5, 12), (-4, 11), (9, 12), (-5, -1)] {
                let mut got = Vec::new();
                city.unsensed_weights_row(x0, x1, y, &mut got);
                let want: Vec<f64> = (x0..=x1)
                    .map(|x| {
                        city.grid
                            .cell(x, y)
                            .filter(|&g| city.is_unsensed(g))
                            .map_or(0.0, |g| city.grid.weight(g) as f64)
                    })
                    .collect();
                assert_eq!(got, want, "row {y}, columns {x0}..={x1}");
            }
        }
    }

    #[test]
    fn potential_decays_with_distance() {
        let toy = Toy::new(21, 21)
            .weights(|x, y| if (x, y) == (13, 10) { 1.0 } else { 0.0 })
            .robot(10, 10);
        let sim = toy.sim(5);
        let pot = Tsmtc::default().potentials(sim.city(), toy.at(10, 10));
        // East neighbour (11, 10) is 2 cells from the pocket, NE and SE are 1 + sqrt 2.
        assert!((pot[Dir::E.index()] - 1.0 / 3.0).abs() < 1e-12);
        assert!(pot[Dir::E.index()] > pot[Dir::NE.index()]);
        assert_eq!(pot[Dir::NE.index()], pot[Dir::SE.index()]);
        assert_eq!(
            pot[Dir::W.index()],
            0.0,
            "the pocket is 4 cells from the west neighbour"
        );
    }

    #[test]
    fn flat_potential_heads_for_the_nearest_unsensed_cell() {
        let toy = Toy::new(41, 21)
            .weights(|x, y| if (x, y) == (35, 10) { 1.0 } else { 0.0 })
            .robot(20, 10);
        assert_eq!(first_move(Tsmtc::default(), &toy), Some(Dir::E));
        // Beyond the escape radius the robot stays.
        let cfg = TsmtcConfig {
            escape_radius: 10,
            ..Default::default()
        };
        assert_eq!(first_move(Tsmtc::new(cfg), &toy), None);
    }

    #[test]
    fn sweeps_an_unsensed_field_without_dithering() {
        // One idle robot in a 30 x 30 unsensed field: nearly every move senses a new cell.
        let toy = Toy::new(30, 30).robot(15, 15);
        let mut sim = toy.sim(60);
        let mut model = with_router(FastD::default(), Tsmtc::default());
        let (mut moves, mut fresh) = (0, 0);
        for _ in 0..60 {
            sim.step(&mut model);
            for e in sim.events() {
                if let Event::Sensed { fresh: f, .. } = e {
                    moves += 1;
                    fresh += *f as u32;
                }
            }
        }
        assert!(moves >= 160, "the robot keeps moving: {moves}");
        assert!(
            fresh as f64 >= 0.85 * moves as f64,
            "{fresh} fresh of {moves}"
        );
    }

    #[test]
    fn a_robot_with_an_overdue_order_drives_the_shortest_path() {
        // Deadline 1 minute after creation, pickup 30 cells away: overdue after the first slot.
        let toy = Toy::new(41, 21)
            .weights(|_, y| if y > 10 { 1.0 } else { 0.0 })
            .robot(5, 10)
            .order(0, (35, 10), (35, 5), 1);
        let mut sim = toy.sim(10);
        let mut model = with_router(FastD::default(), Tsmtc::default());
        sim.step(&mut model);
        sim.step(&mut model);
        let city = sim.city();
        assert!(!city.agent(0).orders.is_empty());
        // No slack left: every move is masked, so the simulator drives the shortest path to the
        // pickup itself (east along row 10) instead of asking the router.
        let m = mover(city, 0);
        assert!(m.mask.iter().all(|&ok| !ok), "{:?}", m.mask);
        let (x0, _) = city.grid.xy(city.agent(0).cell);
        sim.step(&mut model);
        let (x1, y1) = sim.city().grid.xy(sim.city().agent(0).cell);
        assert!(x1 > x0 && y1 == 10, "({x0}, 10) -> ({x1}, {y1})");
    }
}
