//! Territory sweep robots (beyond the paper, not one of its baselines): the router of
//! `ksubmr-territory` under KSubMR dispatch, and the guide of `urbanhuro-guided-territory`
//! ([`crate::variants::guided_territory`]).
//!
//! Measured (default city, Table I seeds 1-3, `docs/results/table1.md`): 1.068x the best
//! baseline's (JointDS's) coverage at 500 robots (99.9 % of the ceiling) and 100.0 % of the
//! ceiling from 1,000 robots, with 1.5-1.9 overdue orders per hour (UrbanHuRo 1.4-1.7).
//!
//! Coverage is counted per clock hour (distinct cells sensed in each hour, paper Sec. IV-A.2;
//! [`urbanhuro_sim::metrics`]), so a fleet that visits every robot-open cell once in every clock
//! hour saturates it. At 500 robots on the default city each robot has about 140 street cells to
//! itself and makes 240 moves an hour: enough for one sweep an hour if robots do not share cells.
//! This router gives each robot a territory of its own and sweeps it once per clock hour:
//!
//! - **Territories** ([`urbanhuro_sim::Territories`]): the robot-open cells in Hilbert-curve
//!   order cut into as many runs of equal length as there are robots (a run of a Hilbert curve
//!   is compact); the robots sorted by the Hilbert index of their start cells take the runs in
//!   order, so each robot's territory lies near its start. Built once, at the first routing call
//!   of a run.
//! - **Sweeping**: an idle robot (no orders) steps onto a neighbouring cell of its territory that
//!   nobody sensed in the current clock hour ("fresh"), keeping its heading where it can (long
//!   straight runs along a street), else the fresh neighbour with the fewest fresh neighbours of
//!   its own (so a sweep does not strand single cells). With no fresh neighbour it heads along the
//!   shortest robot path for the nearest fresh cell of its territory, found breadth-first over
//!   robot-open cells (at most `[territory] search_cells` cells searched; farther away, the
//!   territory's fresh cell nearest in octile distance), and keeps that goal while it stays fresh.
//! - **Helping**: a robot whose territory has no fresh cell left this hour sweeps the fresh cells
//!   of other territories in the same way, taking goals within `[territory] help_radius_cells`
//!   moves (24, chosen on seeds 101-110 from 12, 24 and 48: 12 covers 0.09 % less at 500 robots,
//!   48 as much), else waits for the next hour (with `[territory] clock_hour = false`, "fresh" is
//!   the sliding sensing memory the other routers use instead of the clock hour, and a waiting
//!   robot looks again at every move). As the guide of `urbanhuro-guided-territory`
//!   ([`TerritorySweep::homing`]) a robot with nothing left heads back into its territory instead.
//! - **Robots holding orders** take the shortest path to their next stop under the simulator's
//!   mask ([`crate::routers::shortest`]), as under REASSIGN, and return to their territory after.
//!
//! Freshness by the clock hour ([`City::is_unsensed_by`], `[territory] clock_hour`, the one
//! switch of the clock-hour notion) is not the paper's: REASSIGN as JointDS runs it, TSMTC, DSRQN
//! and Eq. 2's `r_reg` use the sliding hour of the sensing memory. On the sliding hour this
//! router covers 95.4 % of the ceiling at 500 robots against 99.9 % on the clock, and REASSIGN
//! given the clock hour 95.3 % against 93.6 % (`results/studies/territory/`): the territories
//! and the clock together make the gain.
//!
//! Breadth-first distances count moves: on the street lattice (no diagonal moves) they are the
//! travel times; on an open grid a diagonal counts as one move though it costs sqrt(2) cells.
//! Written by hand: the search stops at the first fresh cell and reuses one visit-stamp array
//! across calls, which a general graph library's search does not do.

use crate::routers::shortest::step_to_next_stop;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use urbanhuro_sim::{
    AgentIdx, CellId, City, Dir, Mover, RoutingPolicy, SensingValue, Territories,
    NO_TERRITORY as NONE,
};

/// Territory sweep parameters (`[territory]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TerritoryConfig {
    /// Moves around it within which a robot done with its own territory for the hour looks for
    /// fresh cells of others.
    pub help_radius_cells: u32,
    /// Cells one breadth-first search for the nearest fresh cell of the territory may visit.
    pub search_cells: u32,
    /// A cell is fresh when nobody sensed it in the current clock hour (`true`, what the
    /// coverage metric counts) or within the sensing memory (`false`, the sliding hour every
    /// other router and the reward use; kept to measure what the clock buys).
    pub clock_hour: bool,
}

impl Default for TerritoryConfig {
    fn default() -> Self {
        TerritoryConfig {
            help_radius_cells: 24,
            search_cells: 4_096,
            clock_hour: true,
        }
    }
}

impl TerritoryConfig {
    /// Rejects values the router cannot use; the error names the dotted key.
    pub fn validate(&self) -> Result<(), urbanhuro_sim::ConfigError> {
        if self.search_cells == 0 {
            return Err(urbanhuro_sim::ConfigError {
                key: "territory.search_cells".into(),
                reason: "must be at least 1".into(),
            });
        }
        Ok(())
    }
}

/// The territory sweep router (see the module doc).
#[derive(Default)]
pub struct TerritorySweep {
    cfg: TerritoryConfig,
    /// One territory per robot.
    parts: Territories,
    /// Per agent: 1 + the clock hour in which it found nothing left to sense (0 = none).
    idle_in_hour: Vec<u32>,
    /// Per agent: 1 + the clock hour in which its own territory had nothing left to sense.
    helping_in_hour: Vec<u32>,
    /// Per agent: its last move.
    heading: Vec<Option<Dir>>,
    /// Per agent: the fresh cell it is heading for when no neighbour is fresh.
    goal: Vec<Option<CellId>>,
    /// Per agent: the cell of its territory it returns to when it has nothing left to sense.
    home: Vec<Option<CellId>>,
    /// Whether robots with nothing left to sense return to their territories ([`Self::homing`]).
    homing: bool,
    /// Breadth-first search scratch.
    scratch: Search,
}

/// Breadth-first search scratch: visit stamps per cell and the queue.
#[derive(Default)]
struct Search {
    stamp: Vec<u32>,
    round: u32,
    queue: VecDeque<(CellId, u8, u32)>,
}

impl SensingValue for TerritorySweep {}

impl TerritorySweep {
    /// A territory sweep router.
    pub fn new(cfg: TerritoryConfig) -> TerritorySweep {
        TerritorySweep {
            cfg,
            ..Default::default()
        }
    }

    /// The sweep as a guide ([`crate::variants::guided_territory`]): a robot with nothing
    /// left to sense this hour heads back into its own territory instead of waiting, since the
    /// network would move it and it would start the next hour far from home. On seeds 101-110
    /// under `urbanhuro-guided-territory` (then with the guide bonus of 100 and the home cell
    /// recomputed at every move) it covered 1,677,665 cell-hours a run at 500 robots against
    /// 1,677,061 without, with 1.32 overdue orders per hour against 1.46, and halved the run's
    /// time; alone (`ksubmr-territory`, whose robots wait where they are) it covered 1,678,424
    /// against 1,678,485 with 1.45 overdue orders per hour against 1.29, so the sweep alone keeps
    /// waiting (`results/studies/territory/README.md`).
    pub fn homing(mut self) -> TerritorySweep {
        self.homing = true;
        self
    }

    /// The territory of agent `a` (`None` before the first routing call or for a courier).
    pub fn territory_of(&self, a: AgentIdx) -> Option<u32> {
        Some(self.parts.of_agent(a)).filter(|&t| t != NONE)
    }

    /// The cells of territory `t`.
    pub fn cells_of(&self, t: u32) -> &[CellId] {
        self.parts.cells_of(t)
    }

    /// Cuts the robot-open cells into one territory per robot (see the module doc).
    fn build(&mut self, city: &City) {
        let g = &city.grid;
        self.parts = Territories::build(city);
        self.idle_in_hour = vec![0; city.agents.len()];
        self.helping_in_hour = vec![0; city.agents.len()];
        self.heading = vec![None; city.agents.len()];
        self.goal = vec![None; city.agents.len()];
        self.home = vec![None; city.agents.len()];
        self.scratch = Search {
            stamp: vec![0; g.len()],
            round: 0,
            queue: VecDeque::new(),
        };
    }

    fn step(&mut self, city: &City, m: &Mover) -> Option<Dir> {
        let a = m.agent as usize;
        if !city.agent(m.agent).orders.is_empty() {
            self.heading[a] = None;
            self.goal[a] = None;
            return step_to_next_stop(city, m);
        }
        let hour = city.now / 60;
        // Under the clock a sensed cell stays sensed until the hour ends, so "nothing left" holds
        // for the rest of the hour; under the sliding memory it does not.
        let clock = self.cfg.clock_hour;
        if clock && self.idle_in_hour[a] == hour + 1 {
            return self.homeward(city, m);
        }
        let fresh = |c: CellId| city.is_unsensed_by(c, clock);
        let own = self.parts.of_agent(m.agent);
        let mut helping = clock && self.helping_in_hour[a] == hour + 1;
        let here = city.agent(m.agent).cell;
        let pick = self
            .neighbour_pick(city, m, here, |c, t| fresh(c) && (helping || t == own))
            .or_else(|| self.towards_goal(city, m, here, |c, t| fresh(c) && (helping || t == own)));
        let pick = pick.or_else(|| {
            if helping {
                return None;
            }
            // A territory no larger than one search is scanned first: when nothing in it is
            // fresh, the search would visit all its cells for nothing.
            let cells = self.parts.cells_of(own);
            let small = cells.len() <= self.cfg.search_cells as usize;
            if !small || cells.iter().any(|&c| fresh(c)) {
                let parts = &self.parts;
                let found = self
                    .scratch
                    .run(city, m, self.cfg.search_cells, u32::MAX, |c| {
                        parts.of_cell(c) == own && fresh(c)
                    });
                if let Some((d, c)) = found {
                    self.goal[a] = Some(c);
                    return Some(d);
                }
            }
            // Nothing fresh of its own within the search: far from home, or done for the hour.
            let g = &city.grid;
            let nearest = cells
                .iter()
                .copied()
                .filter(|&c| fresh(c))
                .min_by(|&p, &q| {
                    g.octile(here, p)
                        .total_cmp(&g.octile(here, q))
                        .then(p.cmp(&q))
                });
            match nearest {
                Some(c) => {
                    self.goal[a] = Some(c);
                    g.rv_next_step(here, c).filter(|d| m.mask[d.index()])
                }
                None => {
                    helping = true;
                    if clock {
                        self.helping_in_hour[a] = hour + 1;
                    }
                    None
                }
            }
        });
        let pick = pick.or_else(|| {
            if !helping {
                return None;
            }
            let found = self
                .scratch
                .run(city, m, u32::MAX, self.cfg.help_radius_cells, fresh);
            match found {
                Some((d, c)) => {
                    self.goal[a] = Some(c);
                    Some(d)
                }
                None => {
                    self.idle_in_hour[a] = hour + 1;
                    self.home[a] = None;
                    self.homeward(city, m)
                }
            }
        });
        self.heading[a] = pick;
        pick
    }

    /// The move of a robot with nothing left to sense this hour: when [homing](Self::homing),
    /// the shortest robot path toward the cell of its territory nearest (octile) to where it ran
    /// out of cells, kept until it next runs out; inside its territory, or not homing, none.
    fn homeward(&mut self, city: &City, m: &Mover) -> Option<Dir> {
        let a = m.agent as usize;
        let own = self.parts.of_agent(m.agent);
        let here = city.agent(m.agent).cell;
        if !self.homing || own == NONE || self.parts.of_cell(here) == own {
            return None;
        }
        let g = &city.grid;
        let home = match self.home[a] {
            Some(c) => c,
            None => {
                let c = self.cells_of(own).iter().copied().min_by(|&p, &q| {
                    g.octile(here, p)
                        .total_cmp(&g.octile(here, q))
                        .then(p.cmp(&q))
                })?;
                self.home[a] = Some(c);
                c
            }
        };
        g.rv_next_step(here, home).filter(|d| m.mask[d.index()])
    }

    /// The heading if it leads onto a cell `ok` accepts (given the cell and its territory), else
    /// the accepted neighbour with the fewest accepted onward cells, so that a sweep does not
    /// strand single cells (ties to the lower direction index).
    fn neighbour_pick(
        &self,
        city: &City,
        m: &Mover,
        here: CellId,
        ok: impl Fn(CellId, u32) -> bool,
    ) -> Option<Dir> {
        let accept = |c: CellId| ok(c, self.parts.of_cell(c));
        let near = city.grid.rv_neighbours(here);
        let mut fewest: Option<(usize, Dir)> = None;
        for d in Dir::ALL {
            let Some(n) = near[d.index()].filter(|&n| m.mask[d.index()] && accept(n)) else {
                continue;
            };
            if self.heading[m.agent as usize] == Some(d) {
                return Some(d);
            }
            let onward = city
                .grid
                .rv_neighbours(n)
                .into_iter()
                .flatten()
                .filter(|&x| x != here && accept(x))
                .count();
            if fewest.is_none_or(|(k, _)| onward < k) {
                fewest = Some((onward, d));
            }
        }
        fewest.map(|(_, d)| d)
    }

    /// The shortest-path move toward the robot's remembered goal while `ok` still accepts it.
    fn towards_goal(
        &mut self,
        city: &City,
        m: &Mover,
        here: CellId,
        ok: impl Fn(CellId, u32) -> bool,
    ) -> Option<Dir> {
        let a = m.agent as usize;
        let g = self.goal[a].filter(|&c| c != here && ok(c, self.parts.of_cell(c)));
        self.goal[a] = g;
        g.and_then(|c| city.grid.rv_next_step(here, c))
            .filter(|d| m.mask[d.index()])
    }
}

impl Search {
    /// The first move of a breadth-first path from the mover's cell to the nearest cell that
    /// `goal` accepts, and that cell, searching at most `max_cells` cells and `max_moves` moves;
    /// the first move obeys the mask.
    fn run(
        &mut self,
        city: &City,
        m: &Mover,
        max_cells: u32,
        max_moves: u32,
        goal: impl Fn(CellId) -> bool,
    ) -> Option<(Dir, CellId)> {
        let g = &city.grid;
        self.round = self.round.wrapping_add(1);
        if self.round == 0 {
            self.stamp.iter_mut().for_each(|s| *s = 0);
            self.round = 1;
        }
        let from = city.agent(m.agent).cell;
        self.stamp[from as usize] = self.round;
        self.queue.clear();
        let mut visited = 1u32;
        let near = g.rv_neighbours(from);
        for d in Dir::ALL {
            if !m.mask[d.index()] {
                continue;
            }
            if let Some(n) = near[d.index()] {
                self.stamp[n as usize] = self.round;
                self.queue.push_back((n, d.index() as u8, 1));
            }
        }
        while let Some((c, first, moves)) = self.queue.pop_front() {
            if goal(c) {
                return Dir::from_index(first as usize).map(|d| (d, c));
            }
            if moves >= max_moves || visited >= max_cells {
                continue;
            }
            for n in g.rv_neighbours(c).into_iter().flatten() {
                if self.stamp[n as usize] != self.round {
                    self.stamp[n as usize] = self.round;
                    visited += 1;
                    self.queue.push_back((n, first, moves + 1));
                }
            }
        }
        None
    }
}

impl RoutingPolicy for TerritorySweep {
    fn route(&mut self, city: &City, movers: &[Mover]) -> Vec<Option<Dir>> {
        if !self.parts.fits(city.agents.len()) {
            self.build(city);
        }
        movers.iter().map(|m| self.step(city, m)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::baselines::fastd::FastD;
    use crate::baselines::testkit::{mover, with_router, Toy};
    use urbanhuro_sim::Event;

    #[test]
    fn territories_partition_the_open_cells_evenly_and_lie_near_their_robots() {
        let toy = Toy::new(16, 16)
            .robot(1, 1)
            .robot(14, 14)
            .robot(1, 14)
            .robot(14, 1);
        let sim = toy.sim(1);
        let mut r = TerritorySweep::default();
        r.build(sim.city());
        let mut all: Vec<CellId> = (0..4).flat_map(|t| r.cells_of(t).to_vec()).collect();
        assert!((0..4).all(|t| r.cells_of(t).len() == 64));
        all.sort_unstable();
        assert_eq!(all, (0..256).collect::<Vec<CellId>>());
        // A Hilbert curve of order 4 visits the quadrants one after another: each robot gets the
        // quadrant it starts in.
        for (a, (x, y)) in [(0, (1, 1)), (1, (14, 14)), (2, (1, 14)), (3, (14, 1))] {
            let t = r.territory_of(a).expect("a robot has a territory");
            assert!(r.cells_of(t).contains(&toy.at(x, y)), "robot {a}");
        }
    }

    #[test]
    fn one_robot_senses_its_whole_territory_within_the_hour() {
        // 12 x 12 = 144 cells, one robot of 4 moves a minute: one sweep takes about 36 minutes.
        let toy = Toy::new(12, 12).robot(5, 5);
        let mut sim = toy.sim(70);
        let mut model = with_router(FastD::default(), TerritorySweep::default());
        for _ in 0..55 {
            sim.step(&mut model);
        }
        let city = sim.city();
        let seen = (0..144)
            .filter(|&c| city.last_sensed_at(c).is_some())
            .count();
        assert_eq!(seen, 144, "every cell sensed in the first hour");
        // Done before the hour ends: the robot waits (no move in the last minutes).
        let moves_late = sim
            .events()
            .iter()
            .filter(|e| matches!(e, Event::Sensed { t, agent: 0, .. } if *t >= 54))
            .count();
        assert_eq!(moves_late, 0);
        // A new clock hour makes every cell fresh again: the sweep starts over.
        for _ in 0..8 {
            sim.step(&mut model);
        }
        let moves_next_hour = sim
            .events()
            .iter()
            .filter(|e| matches!(e, Event::Sensed { t, agent: 0, .. } if *t >= 60))
            .count();
        assert!(moves_next_hour > 0);
    }

    #[test]
    fn robots_stay_in_their_own_territories() {
        let toy = Toy::new(20, 10).robot(2, 5).robot(17, 5);
        let mut sim = toy.sim(20);
        let mut model = with_router(FastD::default(), TerritorySweep::default());
        let mut r = TerritorySweep::default();
        r.build(sim.city());
        for _ in 0..16 {
            sim.step(&mut model);
        }
        for e in sim.events() {
            if let Event::Sensed { agent, cell, t, .. } = e {
                if *t > 0 && *agent < 2 {
                    let t_of = r.territory_of(*agent).unwrap();
                    assert!(r.cells_of(t_of).contains(cell), "agent {agent} left at {t}");
                }
            }
        }
    }

    #[test]
    fn a_homing_robot_with_nothing_left_heads_back_to_its_territory() {
        // Territories from robots in the west and the east half; then robot 0 stands in the
        // east half with nothing left to sense this hour.
        let home = Toy::new(20, 10).robot(2, 5).robot(17, 5);
        let away = Toy::new(20, 10).robot(15, 5).robot(17, 5);
        let sim = away.sim(5);
        let city = sim.city();
        let movers = [mover(city, 0)];
        for homing in [false, true] {
            let mut r = TerritorySweep::default();
            if homing {
                r = r.homing();
            }
            r.build(home.sim(5).city());
            assert!(r
                .cells_of(r.territory_of(0).unwrap())
                .contains(&home.at(2, 5)));
            r.idle_in_hour[0] = city.now / 60 + 1;
            let step = r.route(city, &movers)[0];
            assert_eq!(step.is_some(), homing, "homing {homing}");
            if let Some(d) = step {
                let g = &city.grid;
                let own = r.cells_of(r.territory_of(0).unwrap());
                let dist = |c: CellId| own.iter().map(|&o| g.octile(c, o)).fold(f64::MAX, f64::min);
                let here = city.agent(0).cell;
                let next = g.neighbour(here, d).unwrap();
                assert!(
                    dist(here) > 0.0 && dist(next) < dist(here),
                    "a step toward home"
                );
            }
        }
    }
}
