//! The world as policies see it (paper Sec. II, the state `s_t`): agents, orders, sensing memory,
//! and the read-only queries that every policy needs (travel times, next stops, estimated
//! arrivals, unsensed cells on a route, nearby available agents).
//!
//! Policies get `&City` and can change nothing; the simulator owns all mutation.

use crate::config::{RewardConfig, SimConfig};
use crate::events::{AgentIdx, OrderIdx};
use crate::grid::{CellId, Dir, Grid, GridPath};
use crate::index::AgentIndex;
use crate::scenario::{Environment, OrderSpec};
use serde::{Deserialize, Serialize};

/// Human courier or robot vehicle (the paper's `type^i`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum AgentKind {
    /// A human courier `c^i`.
    Courier,
    /// A robot vehicle `rv^i`.
    Robot,
}

/// One agent `d^i`.
#[derive(Clone, Debug, PartialEq)]
pub struct Agent {
    /// Courier or robot.
    pub kind: AgentKind,
    /// External id (courier id from the data, or robot number).
    pub ext_id: u64,
    /// Current cell `g_t^i`.
    pub cell: CellId,
    /// Shift start (inclusive); 0 for robots.
    pub shift_on: u32,
    /// Shift end (exclusive); `u32::MAX` for robots.
    pub shift_off: u32,
    /// On duty now (couriers: inside the shift; robots: always).
    pub on_duty: bool,
    /// Orders assigned and not yet delivered, in assignment order (`O_t^i`).
    pub orders: Vec<OrderIdx>,
    /// The agent is serving a pickup or drop-off and cannot move before this minute.
    pub busy_until: u32,
    /// Move budget in cell lengths carried within and across slots.
    pub budget: f64,
    /// Last cell this agent sensed (`g_t^{i,last}`).
    pub last_sensed: CellId,
    /// Sum of Eq. (1) rewards of orders this agent delivered.
    pub income: f64,
    /// Orders this agent delivered.
    pub delivered: u32,
}

/// Where an order stands.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OrderState {
    /// Not created yet.
    Future,
    /// Created, waiting for dispatch.
    Pending,
    /// Assigned to an agent that has not picked it up.
    Assigned(AgentIdx),
    /// On board the agent.
    PickedUp(AgentIdx),
    /// Handed over at minute `at`.
    Delivered { agent: AgentIdx, at: u32 },
    /// Cancelled at minute `at` (never assigned).
    Cancelled { at: u32 },
}

/// One order in the run.
#[derive(Clone, Debug, PartialEq)]
pub struct Order {
    /// The order's data.
    pub spec: OrderSpec,
    /// Its state.
    pub state: OrderState,
}

impl Order {
    /// The agent holding the order (assigned or on board).
    pub fn holder(&self) -> Option<AgentIdx> {
        match self.state {
            OrderState::Assigned(a) | OrderState::PickedUp(a) => Some(a),
            _ => None,
        }
    }
}

/// Order of candidate stops: earlier deadline, then nearer, then lower order index.
fn stop_key_less(a: (u32, f64, OrderIdx), b: (u32, f64, OrderIdx)) -> bool {
    a.0.cmp(&b.0)
        .then(a.1.total_cmp(&b.1))
        .then(a.2.cmp(&b.2))
        .is_lt()
}

/// A nearby agent returned by [`City::nearest_available`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Nearby {
    /// The agent.
    pub agent: AgentIdx,
    /// Travel minutes from the agent's cell to the query cell (ignoring its current orders).
    pub minutes: f64,
}

/// The world state.
pub struct City {
    /// Simulator parameters.
    pub cfg: SimConfig,
    /// Sensing reward parameters (Eq. 2).
    pub reward: RewardConfig,
    /// The grid.
    pub grid: Grid,
    /// Hourly environment.
    pub env: Environment,
    /// Current slot (minute).
    pub now: u32,
    /// Agents: couriers `0..n_couriers`, then robots.
    pub agents: Vec<Agent>,
    /// Number of couriers.
    pub n_couriers: usize,
    /// Orders of the run, in scenario order.
    pub orders: Vec<Order>,
    /// Pending orders, ascending.
    pub(crate) pending: Vec<OrderIdx>,
    /// Minute each cell was last sensed (`i32::MIN / 2` = never; i32 halves the array that
    /// every robot reads around itself, 4.8 MB on the 1.19 M-cell box; runs end before minute
    /// 2^31, [`SimConfig::validate`]).
    pub(crate) last_sensed: Vec<i32>,
    /// Sensed-within-memory counts per block, kept with `last_sensed` ([`crate::tally`]).
    pub(crate) tally: crate::tally::SensingTally,
    /// Spatial index of available agents, rebuilt before each dispatch.
    pub(crate) index: AgentIndex,
    /// Couriers' state under MDRP rules ([`crate::mdrp`]), when the scenario has them.
    pub(crate) mdrp: Option<crate::mdrp::MdrpState>,
    /// Courier road paths already searched this run (see [`Memo`]).
    pub(crate) road_paths: Memo<Option<GridPath>>,
    /// Robot path lengths over open cells already searched this run (see [`Memo`]).
    pub(crate) rv_lens: Memo<Option<f64>>,
}

/// Answers of a pure search by (from, to) cell: the courier road paths (`Grid::courier_path` at
/// the run's reference speed) and robot path lengths (`Grid::rv_path_len`), both A* over the
/// cell grid. A remembered answer is the very answer a new search gives, so results do not
/// depend on what is remembered, on which thread searched first, or on the limit. The same
/// pairs come back often (an idle courier's cell to the pickups of several slots, a robot's
/// deadline mask over the neighbours it will stand on next). Behind a mutex because KSubMR's
/// candidate scoring reads the city from several threads; emptied when it holds
/// [`Memo::LIMIT`] answers.
pub(crate) struct Memo<V> {
    answers: std::sync::Mutex<std::collections::HashMap<(CellId, CellId), V>>,
}

impl<V> Default for Memo<V> {
    fn default() -> Self {
        Memo {
            answers: Default::default(),
        }
    }
}

impl<V: Clone> Memo<V> {
    /// Answers kept at most (a few tens of MB on a city of roads).
    pub const LIMIT: usize = 200_000;

    fn get_or(&self, key: (CellId, CellId), search: impl FnOnce() -> V) -> V {
        if let Some(v) = self.lock().get(&key) {
            return v.clone();
        }
        let v = search();
        let mut m = self.lock();
        if m.len() >= Self::LIMIT {
            m.clear();
        }
        m.insert(key, v.clone());
        v
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, std::collections::HashMap<(CellId, CellId), V>> {
        self.answers.lock().unwrap_or_else(|e| e.into_inner())
    }
}

impl City {
    /// Pending orders (created, not assigned, not cancelled), ascending by index.
    pub fn pending(&self) -> &[OrderIdx] {
        &self.pending
    }

    /// Robot agent indices.
    pub fn robots(&self) -> std::ops::Range<AgentIdx> {
        self.n_couriers as AgentIdx..self.agents.len() as AgentIdx
    }

    /// Courier agent indices.
    pub fn couriers(&self) -> std::ops::Range<AgentIdx> {
        0..self.n_couriers as AgentIdx
    }

    /// The agent with this index.
    pub fn agent(&self, a: AgentIdx) -> &Agent {
        &self.agents[a as usize]
    }

    /// The order with this index.
    pub fn order(&self, o: OrderIdx) -> &Order {
        &self.orders[o as usize]
    }

    /// Capacity `c_d` of an agent kind.
    pub fn capacity(&self, kind: AgentKind) -> u32 {
        match kind {
            AgentKind::Courier => self.cfg.courier_capacity,
            AgentKind::Robot => self.cfg.rv_capacity,
        }
    }

    /// Whether the agent can take new orders now (`avail_t^i`): on duty, inside its shift, robots
    /// not grounded by weather.
    pub fn accepts_orders(&self, a: AgentIdx) -> bool {
        let ag = self.agent(a);
        match ag.kind {
            AgentKind::Courier => match &self.mdrp {
                // One bundle at a time: free, or (assignment update, or the bundle begun in this
                // slot) not yet picked up.
                Some(st) => {
                    ag.on_duty
                        && st.couriers[a as usize].bundle.as_ref().is_none_or(|b| {
                            !b.picked && (st.rules.assignment_update || b.updated_at == self.now)
                        })
                }
                None => ag.on_duty,
            },
            AgentKind::Robot => !self.env.rv_grounded(self.now),
        }
    }

    /// Orders the agent may still take now (0 when unavailable).
    pub fn spare_capacity(&self, a: AgentIdx) -> u32 {
        if !self.accepts_orders(a) {
            return 0;
        }
        let ag = self.agent(a);
        self.capacity(ag.kind)
            .saturating_sub(ag.orders.len() as u32)
    }

    /// Speed of an agent kind now, in cells per minute (weather included).
    pub fn speed_cells_per_min(&self, kind: AgentKind) -> f64 {
        let base = match kind {
            AgentKind::Courier => self.cfg.courier_speed_m_per_min,
            AgentKind::Robot => self.cfg.rv_speed_m_per_min,
        };
        base * self.env.speed_factor(self.now) / self.grid.cell_m
    }

    /// Path length in cells for an agent kind (couriers: open grid, or the road network's move
    /// times in cells at `sim.courier_speed_m_per_min` when one is loaded; robots: open cells
    /// only). Unreachable targets give `f64::INFINITY`.
    pub fn path_len(&self, kind: AgentKind, from: CellId, to: CellId) -> f64 {
        match kind {
            // MDRP couriers travel in straight lines.
            AgentKind::Courier if self.mdrp.is_some() => self.grid.euclid(from, to),
            AgentKind::Courier if self.grid.courier_routes_tabled() => self
                .grid
                .courier_cost(from, to, self.cfg.courier_speed_m_per_min)
                .unwrap_or_else(|| self.grid.open_dist(from, to)),
            AgentKind::Courier => match self.courier_path(from, to) {
                Some(p) => p.cost,
                None => self.grid.open_dist(from, to),
            },
            // Remembered where it searches (cells closed to robots beyond a street lattice's
            // blocks, whose closed form is cheaper than a lookup, and no route table, whose
            // lookup is cheaper too).
            AgentKind::Robot if self.grid.rv_open.is_some() && self.grid.rv_table.is_none() => self
                .rv_lens
                .get_or((from, to), || self.grid.rv_path_len(from, to))
                .unwrap_or(f64::INFINITY),
            AgentKind::Robot => self.grid.rv_path_len(from, to).unwrap_or(f64::INFINITY),
        }
    }

    /// The courier's road path when a road network is loaded (remembered, see [`Memo`]).
    fn courier_path(&self, from: CellId, to: CellId) -> Option<crate::grid::GridPath> {
        if self.grid.courier_routes_tabled() {
            return self
                .grid
                .courier_path(from, to, self.cfg.courier_speed_m_per_min);
        }
        self.grid.courier_roads.as_ref()?;
        self.road_paths.get_or((from, to), || {
            self.grid
                .courier_path(from, to, self.cfg.courier_speed_m_per_min)
        })
    }

    /// A courier's first move toward `to` and its cost in cells (see [`City::path_len`]); `None`
    /// when it is there.
    pub fn courier_next_step(&self, from: CellId, to: CellId) -> Option<(Dir, f64)> {
        match self.courier_path(from, to) {
            Some(p) => {
                let d = *p.moves.first()?;
                let roads = self
                    .grid
                    .courier_roads
                    .as_ref()
                    .expect("a road path has roads");
                Some((
                    d,
                    roads.move_cost(from, d, self.cfg.courier_speed_m_per_min),
                ))
            }
            None => self.grid.open_next_step(from, to).map(|d| (d, d.len())),
        }
    }

    /// Calls `f(cell, cost)` on every cell of a courier's route from `from` to `to` (excluding
    /// `from`), with the cost in cells of the move into it (see [`City::path_len`]).
    pub fn for_each_courier_route_cell(
        &self,
        from: CellId,
        to: CellId,
        mut f: impl FnMut(CellId, f64),
    ) {
        if self.mdrp.is_some() {
            let (a, b) = (self.grid.centre(from), self.grid.centre(to));
            let mut prev = a;
            return crate::mdrp::for_each_crossed_cell(&self.grid, a, b, |c| {
                let p = self.grid.centre(c);
                f(c, ((p.0 - prev.0).hypot(p.1 - prev.1)) / self.grid.cell_m);
                prev = p;
            });
        }
        match (self.courier_path(from, to), &self.grid.courier_roads) {
            (Some(p), Some(roads)) => {
                let mut c = from;
                for d in p.moves {
                    let cost = roads.move_cost(c, d, self.cfg.courier_speed_m_per_min);
                    c = self
                        .grid
                        .neighbour(c, d)
                        .expect("a path stays inside the grid");
                    f(c, cost);
                }
            }
            _ => self.grid.for_each_open_path_step(from, to, f),
        }
    }

    /// Fastest courier speed, in cells per minute (the road network's fastest move when loaded);
    /// a lower bound on courier travel times for the spatial index.
    pub fn fastest_courier_cells_per_min(&self) -> f64 {
        let v = self.speed_cells_per_min(AgentKind::Courier);
        match &self.grid.courier_roads {
            Some(r) => v * (f64::from(r.max_m_per_min) / self.cfg.courier_speed_m_per_min).max(1.0),
            None => v,
        }
    }

    /// A lower bound on [`City::travel_min`] where that one searches and the bound is cheaper:
    /// on roads the landmark bound of the courier search (or the open-grid distance a courier
    /// falls back to, when smaller), for robots among cells closed beyond a street lattice's
    /// blocks the octile distance; `None` where the travel time is itself cheap (a closed form or
    /// a route table).
    pub fn travel_min_lower_bound(&self, kind: AgentKind, from: CellId, to: CellId) -> Option<f64> {
        let cells = match kind {
            AgentKind::Courier
                if self.mdrp.is_none()
                    && self.grid.courier_roads.is_some()
                    && !self.grid.courier_routes_tabled() =>
            {
                self.grid
                    .courier_cost_bound(from, to, self.cfg.courier_speed_m_per_min)
                    .min(self.grid.open_dist(from, to))
            }
            AgentKind::Robot if self.grid.rv_open.is_some() && self.grid.rv_table.is_none() => {
                self.grid.octile(from, to)
            }
            _ => return None,
        };
        Some(cells / self.speed_cells_per_min(kind))
    }

    /// Travel minutes for an agent kind between two cells.
    pub fn travel_min(&self, kind: AgentKind, from: CellId, to: CellId) -> f64 {
        self.path_len(kind, from, to) / self.speed_cells_per_min(kind)
    }

    /// The agent's next stop: among its pickups (not yet picked) and drop-offs (on board), the one
    /// of the order with the earliest deadline, ties to the nearer stop, then the lower order index
    /// (earliest-deadline-first keeps orders already held ahead of newer, later ones, so the
    /// dispatch layer's "after its current orders" estimates hold). Returns the order and the cell.
    pub fn next_stop(&self, a: AgentIdx) -> Option<(OrderIdx, CellId)> {
        let ag = self.agent(a);
        let mut best: Option<((u32, f64, OrderIdx), CellId)> = None;
        for &o in &ag.orders {
            let ord = self.order(o);
            let stop = match ord.state {
                OrderState::Assigned(_) => ord.spec.pickup,
                OrderState::PickedUp(_) => ord.spec.dropoff,
                _ => continue,
            };
            let key = (ord.spec.deadline, self.grid.octile(ag.cell, stop), o);
            if best.is_none_or(|(bk, _)| stop_key_less(key, bk)) {
                best = Some((key, stop));
            }
        }
        best.map(|((_, _, o), c)| (o, c))
    }

    /// Estimated minutes for the agent to finish everything it holds, following the same
    /// next-stop rule the simulator uses ([`City::next_stop`]), with service times and ready times;
    /// returns the cell where it ends and the minutes from now.
    pub fn finish_plan(&self, a: AgentIdx) -> (CellId, f64) {
        if self.is_mdrp_courier(a) {
            return self.mdrp_finish(a);
        }
        self.walk_own_plan(a, &[], |_, _| {})
    }

    /// [`City::walk_plan`] from where the agent is, once it is free of its current service.
    fn walk_own_plan(
        &self,
        a: AgentIdx,
        extra: &[OrderIdx],
        delivered: impl FnMut(usize, f64),
    ) -> (CellId, f64) {
        let ag = self.agent(a);
        let t = (ag.busy_until.saturating_sub(self.now)) as f64;
        self.walk_plan(a, ag.cell, t, extra, delivered)
    }

    /// Whether the agent's plan, as it stands now, hands its held order `o` over after the
    /// order's deadline (under MDRP rules, the bundle's timetable; elsewhere the plan that
    /// [`City::finish_plan`] follows). `false` if the agent does not hold `o`. The simulator marks
    /// each assignment with it ([`crate::Event::OrderAssigned`]'s `expected_late`).
    pub fn plan_late_for(&self, a: AgentIdx, o: OrderIdx) -> bool {
        let deadline = self.order(o).spec.deadline as f64;
        if self.is_mdrp_courier(a) {
            let st = self.mdrp.as_ref().expect("MDRP rules");
            return st
                .bundle(a)
                .and_then(|p| p.dropoff_of(o))
                .is_some_and(|at| at as f64 > deadline);
        }
        let ag = self.agent(a);
        let mut late = false;
        self.walk_own_plan(a, &[], |i, done| {
            if ag.orders[i] == o {
                late = self.now as f64 + done > deadline + 1e-9;
            }
        });
        late
    }

    /// The least slack (deadline minus handover, minutes) over the agent's held orders and
    /// `new` (pending orders, not yet its own) if they were added to its plan now, following the
    /// plan as [`City::finish_plan`] does (earliest deadline first, every stop of a cell served
    /// at once). The dispatch layer's whole-plan deadline check (`ksubmr.plan_slack`).
    pub fn plan_slack_with(&self, a: AgentIdx, new: &[OrderIdx]) -> f64 {
        if self.is_mdrp_courier(a) {
            // MDRP: the bundle's timetable with `new` added; no bundle possible: no slack.
            return match self.mdrp_try_bundle(a, new) {
                Ok(p) => p
                    .stops
                    .iter()
                    .map(|s| self.order(s.0).spec.deadline as f64 - s.2 as f64)
                    .fold(f64::INFINITY, f64::min),
                Err(_) => f64::NEG_INFINITY,
            };
        }
        let ag = self.agent(a);
        let n = ag.orders.len();
        let mut slack = f64::INFINITY;
        self.walk_own_plan(a, new, |i, done| {
            let oi = if i < n { ag.orders[i] } else { new[i - n] };
            let s = self.order(oi).spec.deadline as f64 - (self.now as f64 + done);
            slack = slack.min(s);
        });
        slack
    }

    /// Walks the agent's plan (the [`City::next_stop`] rule: earliest deadline first, ties to the
    /// nearer stop) as if it stood in `cell` at `t` minutes from now, with service and ready
    /// times, and with the orders of `extra` (not yet picked up) added to its own. Calls
    /// `delivered(i, t)` for each order (`i` indexes the agent's order list, then `extra`) with
    /// the minute from now its drop-off service ends; returns the end cell and minute.
    fn walk_plan(
        &self,
        a: AgentIdx,
        cell: CellId,
        t: f64,
        extra: &[OrderIdx],
        mut delivered: impl FnMut(usize, f64),
    ) -> (CellId, f64) {
        let ag = self.agent(a);
        let speed = self.speed_cells_per_min(ag.kind);
        let (mut cell, mut t) = (cell, t);
        // Simulated stops: (order, picked) with local state, capacity <= a few orders.
        let mut picked: Vec<(OrderIdx, bool)> = ag
            .orders
            .iter()
            .map(|&o| (o, matches!(self.order(o).state, OrderState::PickedUp(_))))
            .chain(extra.iter().map(|&o| (o, false)))
            .collect();
        let mut done = vec![false; picked.len()];
        loop {
            let mut best: Option<((u32, f64, OrderIdx), usize, CellId)> = None;
            for (i, &(o, p)) in picked.iter().enumerate() {
                if done[i] {
                    continue;
                }
                let spec = &self.order(o).spec;
                let stop = if p { spec.dropoff } else { spec.pickup };
                let key = (spec.deadline, self.grid.octile(cell, stop), o);
                if best.is_none_or(|(bk, _, _)| stop_key_less(key, bk)) {
                    best = Some((key, i, stop));
                }
            }
            let Some((_, i, stop)) = best else { break };
            t += self.path_len(ag.kind, cell, stop) / speed;
            cell = stop;
            if !picked[i].1 {
                let ready = self.order(picked[i].0).spec.ready as f64 - self.now as f64;
                t = t.max(ready);
            }
            // Serve every stop at this cell at once, as the simulator does: drop-offs of orders
            // on board, pickups that are ready; the service takes the longer of the two times.
            let (mut any_pick, mut any_drop) = (false, false);
            for (j, (o, p)) in picked.iter_mut().enumerate() {
                if done[j] {
                    continue;
                }
                let spec = &self.order(*o).spec;
                if *p && spec.dropoff == cell {
                    done[j] = true;
                    any_drop = true;
                    delivered(j, t + self.cfg.dropoff_service_min as f64);
                } else if !*p && spec.pickup == cell && spec.ready as f64 <= self.now as f64 + t {
                    *p = true;
                    any_pick = true;
                }
            }
            let pick_s = if any_pick {
                self.cfg.pickup_service_min
            } else {
                0
            };
            let drop_s = if any_drop {
                self.cfg.dropoff_service_min
            } else {
                0
            };
            t += pick_s.max(drop_s) as f64;
        }
        (cell, t)
    }

    /// Estimated handover minute (from now) if `o` is given to `a` and served after the agent's
    /// current orders: finish the plan, go to the pickup, wait for readiness, serve, go to the
    /// drop-off. Used by the dispatch layer's `r_d(o, d)` (Eq. 5).
    pub fn estimated_delivery_min(&self, a: AgentIdx, o: OrderIdx) -> f64 {
        let (end, t0) = self.finish_plan(a);
        self.estimated_delivery_from(a, o, end, t0)
    }

    /// Like [`City::estimated_delivery_min`] with the agent's finish plan already computed.
    pub fn estimated_delivery_from(&self, a: AgentIdx, o: OrderIdx, end: CellId, t0: f64) -> f64 {
        if self.is_mdrp_courier(a) {
            // MDRP: the bundle's timetable (`end` and `t0` are implied by it).
            return self.mdrp_delivery_with(a, &[], o);
        }
        let kind = self.agent(a).kind;
        let spec = &self.order(o).spec;
        let speed = self.speed_cells_per_min(kind);
        let mut t = t0 + self.path_len(kind, end, spec.pickup) / speed;
        let ready = spec.ready as f64 - self.now as f64;
        if t < ready {
            t = ready;
        }
        t + self.cfg.pickup_service_min as f64
            + self.path_len(kind, spec.pickup, spec.dropoff) / speed
    }

    /// Eq. (1) at an estimated handover `minutes_from_now` (the handover includes drop-off service).
    pub fn delivery_reward_at(&self, o: OrderIdx, minutes_from_now: f64) -> f64 {
        let spec = &self.order(o).spec;
        let handover = self.now as f64 + minutes_from_now + self.cfg.dropoff_service_min as f64;
        crate::reward::delivery_reward(
            spec.fee,
            handover - spec.deadline as f64,
            self.cfg.late_discount,
        )
    }

    /// Whether nobody sensed `c` within the sensing memory (the paper's sliding hour).
    #[inline]
    pub fn is_unsensed(&self, c: CellId) -> bool {
        self.now as i64 - i64::from(self.last_sensed[c as usize])
            >= self.cfg.sensing_memory_min as i64
    }

    /// Appends, for the cells of row `y` from column `x0` to `x1` (inclusive), each one's
    /// sensing weight if nobody sensed it within the memory ([`City::is_unsensed`]) and 0 if it
    /// was sensed or lies outside the grid: one contiguous pass over the row (TSMTC's window).
    pub fn unsensed_weights_row(&self, x0: i32, x1: i32, y: i32, out: &mut Vec<f64>) {
        let (w, h) = (self.grid.width as i32, self.grid.height as i32);
        if y < 0 || y >= h || x1 < 0 || x0 >= w {
            out.extend(std::iter::repeat_n(0.0, (x1 - x0 + 1).max(0) as usize));
            return;
        }
        let (a, b) = (x0.max(0), x1.min(w - 1));
        out.extend(std::iter::repeat_n(0.0, (a - x0) as usize));
        let base = (y * w) as usize;
        let now = self.now as i64;
        let memory = self.cfg.sensing_memory_min as i64;
        let row = &self.last_sensed[base + a as usize..=base + b as usize];
        match &self.grid.weight {
            None => out.extend(
                row.iter()
                    .map(|&t| f64::from(u8::from(now - i64::from(t) >= memory))),
            ),
            Some(wt) => {
                let wt = &wt[base + a as usize..=base + b as usize];
                out.extend(row.iter().zip(wt).map(|(&t, &g)| {
                    if now - i64::from(t) >= memory {
                        g as f64
                    } else {
                        0.0
                    }
                }))
            }
        }
        out.extend(std::iter::repeat_n(0.0, (x1 - b) as usize));
    }

    /// Asks the CPU to start loading the sensing times of the square of cells within `r` cells
    /// (Chebyshev) of `c`, which [`City::unsensed_weights_row`] or [`City::is_unsensed`] is
    /// about to read: a router that reads a window around each robot in turn hides one robot's
    /// cache misses behind the previous robot's work. Changes nothing else.
    #[inline]
    pub fn prefetch_window(&self, c: CellId, r: i32) {
        prefetch_window(&self.grid, &self.last_sensed, c, r);
    }

    /// Whether nobody sensed `c` in the current clock hour (the hour the coverage metric counts,
    /// [`crate::metrics`]), whatever the sensing memory.
    #[inline]
    pub fn is_unsensed_this_hour(&self, c: CellId) -> bool {
        let now = self.now as i64;
        i64::from(self.last_sensed[c as usize]) < now - now % 60
    }

    /// Whether `c` is unsensed by the clock hour (`clock_hour`: [`City::is_unsensed_this_hour`],
    /// what the coverage metric counts) or by the simulation's memory ([`City::is_unsensed`]):
    /// the one place the clock-hour notion is decided (the territory sweep's `clock_hour`).
    #[inline]
    pub fn is_unsensed_by(&self, c: CellId, clock_hour: bool) -> bool {
        if clock_hour {
            self.is_unsensed_this_hour(c)
        } else {
            self.is_unsensed(c)
        }
    }

    /// Robot-open cells sensed within the memory per block of [`crate::TALLY_BLOCK`] cells, up to
    /// date at [`City::now`] (what [`City::is_unsensed`] says of every cell, by block).
    pub fn tally(&self) -> &crate::tally::SensingTally {
        &self.tally
    }

    /// Minute `c` was last sensed, if ever.
    pub fn last_sensed_at(&self, c: CellId) -> Option<u32> {
        let v = self.last_sensed[c as usize];
        (v >= 0).then_some(v as u32)
    }

    /// Number of the 8 neighbours of `c` sensed within the memory (the paper's `neigh_t^i`).
    pub fn sensed_neighbours(&self, c: CellId) -> u32 {
        self.sensed_among(&self.grid.neighbours(c))
    }

    /// How many of the cells `near` (a cell's [`Grid::neighbours`]) were sensed within the
    /// memory: [`City::sensed_neighbours`] for a caller that already has the neighbours.
    pub fn sensed_among(&self, near: &[Option<CellId>; 8]) -> u32 {
        near.iter()
            .flatten()
            .filter(|&&n| !self.is_unsensed(n))
            .count() as u32
    }

    /// Sensing weight of unsensed cells on the courier route `from -> via -> to` (open grid, or
    /// roads when loaded), each cell once per leg (the direct sensing value of a courier's route,
    /// model-spec section 5).
    pub fn unsensed_weight_on_route(&self, from: CellId, via: CellId, to: CellId) -> f64 {
        self.route_sensing(from, via, to).0
    }

    /// The unsensed weight on the courier route `from -> via -> to` (as
    /// [`City::unsensed_weight_on_route`]) and the number of cells the route enters.
    pub fn route_sensing(&self, from: CellId, via: CellId, to: CellId) -> (f64, f64) {
        let (mut w, mut n) = (0.0, 0.0);
        let mut add = |c: CellId| {
            n += 1.0;
            if self.is_unsensed(c) {
                w += self.grid.weight(c) as f64;
            }
        };
        self.for_each_courier_route_cell(from, via, |c, _| add(c));
        self.for_each_courier_route_cell(via, to, |c, _| add(c));
        (w, n)
    }

    /// The `k` available agents (spare capacity > 0) nearest to `cell` by travel time, ascending
    /// by `(minutes, agent)`; `max_minutes` bounds the search. Uses the spatial index the simulator
    /// rebuilt at the start of the slot's dispatch.
    pub fn nearest_available(&self, cell: CellId, k: usize, max_minutes: f64) -> Vec<Nearby> {
        self.index.nearest(self, cell, k, max_minutes, |_| true)
    }

    /// Like [`City::nearest_available`] restricted to one agent kind.
    pub fn nearest_available_of(
        &self,
        kind: AgentKind,
        cell: CellId,
        k: usize,
        max_minutes: f64,
    ) -> Vec<Nearby> {
        self.index
            .nearest(self, cell, k, max_minutes, |a| self.agent(a).kind == kind)
    }

    /// The moves a robot may take now: inside the grid, open to robots and, while it holds orders,
    /// deadline-safe (model-spec section 2). `elapsed` is the fraction of the slot already used.
    ///
    /// Safety is judged on the whole plan, not order by order: a move is safe when every held
    /// order stays on time if the robot follows its plan ([`City::finish_plan`]'s walk) from the
    /// neighbour, one move later. Checking each order alone let a capacity-2 robot spend one
    /// order's slack on a detour that the other order, served after it, needed. When some held
    /// order cannot be on time even on the plan from here ("no slack left"), every move is masked
    /// and the simulator takes the shortest path to the next stop, so late orders are delivered
    /// as soon as possible instead of imposing nothing. "On time" keeps `sim.rv_mask_margin_min`
    /// minutes in hand (a deviation; see [`SimConfig::rv_mask_margin_min`]).
    pub fn rv_move_mask(&self, a: AgentIdx, elapsed: f64) -> [bool; 8] {
        let ag = self.agent(a);
        let mut mask = [false; 8];
        let speed = self.speed_cells_per_min(AgentKind::Robot);
        if !ag.orders.is_empty() && !self.rv_plan_on_time(a, ag.cell, elapsed) {
            return mask;
        }
        let open = self.grid.rv_neighbours(ag.cell);
        for d in Dir::ALL {
            let Some(n) = open[d.index()] else {
                continue;
            };
            mask[d.index()] =
                ag.orders.is_empty() || self.rv_plan_on_time(a, n, elapsed + d.len() / speed);
        }
        mask
    }

    /// Whether a robot holding orders may stay where it is for one sub-step (a stay costs a
    /// straight move's time) and still deliver every held order on time by its plan. Robots
    /// without orders may always stay.
    pub fn rv_stay_safe(&self, a: AgentIdx, elapsed: f64) -> bool {
        let ag = self.agent(a);
        let speed = self.speed_cells_per_min(AgentKind::Robot);
        ag.orders.is_empty() || self.rv_plan_on_time(a, ag.cell, elapsed + 1.0 / speed)
    }

    /// Whether robot `a`, following its plan from `cell` at `t` minutes from now, delivers every
    /// held order at least `sim.rv_mask_margin_min` minutes before its deadline.
    fn rv_plan_on_time(&self, a: AgentIdx, cell: CellId, t: f64) -> bool {
        let ag = self.agent(a);
        let margin = self.cfg.rv_mask_margin_min;
        let mut ok = true;
        self.walk_plan(a, cell, t, &[], |i, done| {
            ok &= self.now as f64 + done + margin
                <= self.order(ag.orders[i]).spec.deadline as f64 + 1e-9;
        });
        ok
    }
}

/// A hint to the CPU to start loading the entries of `values` (one per cell of `grid`) within
/// `r` cells (Chebyshev) of `c`: the first and last cell of each row of the square (a row of a
/// small square spans one or two cache lines). It reads nothing and changes nothing; off x86-64
/// it does nothing.
#[inline]
pub fn prefetch_window<T>(grid: &Grid, values: &[T], c: CellId, r: i32) {
    #[cfg(target_arch = "x86_64")]
    {
        let (w, h) = (grid.width as i32, grid.height as i32);
        let (cx, cy) = grid.xy(c);
        let (a, b) = ((cx - r).max(0), (cx + r).min(w - 1));
        for y in (cy - r).max(0)..=(cy + r).min(h - 1) {
            let base = (y * w) as usize;
            for x in [a, b] {
                if let Some(v) = values.get(base + x as usize) {
                    let p = v as *const T as *const i8;
                    // SAFETY: a prefetch of an address inside a live slice; it reads nothing.
                    unsafe {
                        std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(p)
                    };
                }
            }
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (grid, values, c, r);
}
