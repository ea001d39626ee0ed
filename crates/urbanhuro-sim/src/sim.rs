//! The per-slot step (paper Sec. III-A, "Simulator": agent operations from slot `t` to `t + 1`).
//!
//! One slot, in this order:
//! 1. orders created in the slot become pending;
//! 2. courier shifts start and end;
//! 3. the dispatch layer assigns pending orders (each assignment validated);
//! 4. agents move in sub-steps: each agent's move budget grows by `speed * weather / cell_m` cells
//!    per slot (a diagonal move costs sqrt 2, a fractional remainder carries to the next slot);
//!    couriers step along their fastest route to their next stop; robots ask the routing layer for
//!    one of 8 moves, masked to open cells and, while they hold orders, to deadline-safe moves
//!    (with no safe move left a robot follows its shortest path); every cell entered is sensed;
//!    an agent that reaches a pickup (food ready) or drop-off serves it and is busy for the
//!    service time;
//! 5. deadlines that pass undelivered make orders overdue (robot holders get `r_pen`); orders left
//!    unassigned `max_wait` minutes past their deadline are cancelled.
//!
//! Nothing panics on a bad decision: it becomes a [`Event::Rejected`] and a safe fallback is used.

use crate::city::{Agent, AgentKind, City, Order, OrderState};
use crate::config::{ConfigError, RewardConfig, SimConfig};
use crate::events::{AgentIdx, Event, OrderIdx, RejectReason};
use crate::grid::{CellId, Dir};
use crate::index::AgentIndex;
use crate::mdrp::{Bundle, MdrpState, Place};
use crate::policy::{Model, MoveFeedback, Mover, SensingValue};
use crate::reward;
use crate::scenario::{Scenario, ScenarioError};
use crate::tally::SensingTally;
use std::time::Instant;

/// Why a simulator could not be built.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// Bad configuration value.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// Bad scenario.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
}

/// Final order accounting from the simulator's state.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct OrderCounts {
    /// Orders created inside the run.
    pub total: u64,
    /// Delivered at or before the deadline.
    pub delivered_on_time: u64,
    /// Delivered after the deadline.
    pub delivered_late: u64,
    /// Cancelled (never assigned).
    pub cancelled: u64,
    /// Pending, assigned or on board at the end of the run.
    pub pending_at_end: u64,
}

/// Wall-clock timing of one slot (not part of the event stream: timing is not deterministic).
#[derive(Clone, Copy, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct SlotTiming {
    /// Seconds spent in the dispatch policy.
    pub dispatch_s: f64,
    /// Seconds spent in the routing policy.
    pub routing_s: f64,
    /// Seconds for the whole slot.
    pub total_s: f64,
}

/// The simulator: owns the [`City`] and advances it slot by slot.
pub struct Simulator {
    city: City,
    events: Vec<Event>,
    start: u32,
    end: u32,
    next_order: usize,
    by_deadline: Vec<Vec<OrderIdx>>,
    by_cancel: Vec<Vec<OrderIdx>>,
    orders_before_start: u64,
    orders_after_end: u64,
    // Scratch buffers reused across slots.
    movers: Vec<Mover>,
    forced: Vec<(AgentIdx, Option<Dir>)>,
    feedback: Vec<MoveFeedback>,
    penalties: Vec<(AgentIdx, f64)>,
}

impl Simulator {
    /// Builds a run of `scenario` with the first `rvs` robot start cells.
    pub fn new(
        scenario: &Scenario,
        rvs: usize,
        cfg: SimConfig,
        reward: RewardConfig,
    ) -> Result<Simulator, SimError> {
        cfg.validate()?;
        reward.validate()?;
        scenario.validate(rvs)?;
        let start = cfg.start_minute;
        let end = start
            .checked_add(cfg.duration_min)
            .ok_or_else(|| ConfigError {
                key: "sim.duration_min".into(),
                reason: "start + duration overflows".into(),
            })?;
        let mut orders = Vec::new();
        let mut kept = Vec::new();
        let (mut before, mut after) = (0u64, 0u64);
        for (i, o) in scenario.orders.iter().enumerate() {
            if o.created < start {
                before += 1;
            } else if o.created >= end {
                after += 1;
            } else {
                kept.push(i);
                orders.push(Order {
                    spec: o.clone(),
                    state: OrderState::Future,
                });
            }
        }
        let slots = (end - start) as usize;
        let mut by_deadline = vec![Vec::new(); slots];
        let mut by_cancel = vec![Vec::new(); slots];
        for (i, o) in orders.iter().enumerate() {
            let d = o.spec.deadline;
            if d >= start && d < end {
                by_deadline[(d - start) as usize].push(i as OrderIdx);
            }
            let c = d.saturating_add(cfg.max_wait_min);
            if c >= start && c < end {
                by_cancel[(c - start) as usize].push(i as OrderIdx);
            }
        }
        let mut agents = Vec::with_capacity(scenario.couriers.len() + rvs);
        for c in &scenario.couriers {
            agents.push(Agent {
                kind: AgentKind::Courier,
                ext_id: c.id,
                cell: c.start,
                shift_on: c.on,
                shift_off: c.off,
                on_duty: false,
                orders: Vec::new(),
                busy_until: 0,
                budget: 0.0,
                last_sensed: c.start,
                income: 0.0,
                delivered: 0,
            });
        }
        for (i, &cell) in scenario.rv_starts[..rvs].iter().enumerate() {
            agents.push(Agent {
                kind: AgentKind::Robot,
                ext_id: i as u64,
                cell,
                shift_on: 0,
                shift_off: u32::MAX,
                on_duty: true,
                orders: Vec::new(),
                busy_until: 0,
                budget: 0.0,
                last_sensed: cell,
                income: 0.0,
                delivered: 0,
            });
        }
        let n_cells = scenario.grid.len();
        let tally = SensingTally::new(&scenario.grid, cfg.sensing_memory_min, start);
        let city = City {
            cfg,
            reward,
            grid: scenario.grid.clone(),
            env: scenario.environment.clone(),
            now: start,
            agents,
            n_couriers: scenario.couriers.len(),
            orders,
            pending: Vec::new(),
            last_sensed: vec![i32::MIN / 2; n_cells],
            tally,
            index: AgentIndex::default(),
            mdrp: scenario.mdrp.as_ref().map(|r| MdrpState::new(r, &kept)),
            road_paths: Default::default(),
            rv_lens: Default::default(),
        };
        Ok(Simulator {
            city,
            events: Vec::new(),
            start,
            end,
            next_order: 0,
            by_deadline,
            by_cancel,
            orders_before_start: before,
            orders_after_end: after,
            movers: Vec::new(),
            forced: Vec::new(),
            feedback: Vec::new(),
            penalties: Vec::new(),
        })
    }

    /// The world, read-only.
    pub fn city(&self) -> &City {
        &self.city
    }

    /// Events of the last slot.
    pub fn events(&self) -> &[Event] {
        &self.events
    }

    /// First minute of the run.
    pub fn start(&self) -> u32 {
        self.start
    }

    /// End minute of the run (exclusive).
    pub fn end(&self) -> u32 {
        self.end
    }

    /// True once every slot has been simulated.
    pub fn is_done(&self) -> bool {
        self.city.now >= self.end
    }

    /// Scenario orders created before the run's first minute / at or after its end (not simulated).
    pub fn orders_outside_run(&self) -> (u64, u64) {
        (self.orders_before_start, self.orders_after_end)
    }

    /// Order accounting from the state (the runner checks it against the metrics from events).
    pub fn order_counts(&self) -> OrderCounts {
        let mut c = OrderCounts {
            total: self.next_order as u64,
            ..Default::default()
        };
        for o in &self.city.orders[..self.next_order] {
            match o.state {
                OrderState::Delivered { at, .. } => {
                    if at <= o.spec.deadline {
                        c.delivered_on_time += 1
                    } else {
                        c.delivered_late += 1
                    }
                }
                OrderState::Cancelled { .. } => c.cancelled += 1,
                OrderState::Pending | OrderState::Assigned(_) | OrderState::PickedUp(_) => {
                    c.pending_at_end += 1
                }
                OrderState::Future => unreachable!("orders before the cursor are created"),
            }
        }
        c
    }

    /// Simulates one slot with `model`. The slot's events are then in [`Simulator::events`].
    pub fn step(&mut self, model: &mut Model) -> SlotTiming {
        let t_slot = Instant::now();
        let mut timing = SlotTiming::default();
        self.events.clear();
        let t = self.city.now;
        self.create_orders(t);
        self.update_shifts(t);

        // Dispatch (upper layer).
        let index = std::mem::take(&mut self.city.index);
        self.city.index = index.rebuilt(&self.city);
        let t0 = Instant::now();
        let value: &mut dyn SensingValue = model.routing.as_mut();
        let assignments = model.dispatch.dispatch(&self.city, value);
        timing.dispatch_s = t0.elapsed().as_secs_f64();
        self.apply_assignments(t, &assignments);

        // Movement (lower layer for robots, fastest routes for couriers).
        timing.routing_s = self.move_agents(t, model);

        // Deadlines, penalties, cancellations.
        self.close_slot(t);
        model.routing.slot_end(&self.city, &self.penalties);
        self.city.now = t + 1;
        let c = &mut self.city;
        c.tally.advance(&c.grid, c.now, &c.last_sensed);
        timing.total_s = t_slot.elapsed().as_secs_f64();
        timing
    }

    fn create_orders(&mut self, t: u32) {
        while self.next_order < self.city.orders.len()
            && self.city.orders[self.next_order].spec.created <= t
        {
            let o = self.next_order as OrderIdx;
            self.city.orders[self.next_order].state = OrderState::Pending;
            self.city.pending.push(o);
            self.events.push(Event::OrderCreated { t, order: o });
            self.next_order += 1;
        }
    }

    fn update_shifts(&mut self, t: u32) {
        for i in 0..self.city.n_couriers {
            let a = &mut self.city.agents[i];
            let on = a.shift_on <= t && t < a.shift_off;
            if on != a.on_duty {
                a.on_duty = on;
                let agent = i as AgentIdx;
                self.events.push(if on {
                    Event::ShiftStarted { t, agent }
                } else {
                    Event::ShiftEnded { t, agent }
                });
            }
        }
    }

    fn apply_assignments(&mut self, t: u32, assignments: &[crate::policy::Assignment]) {
        let mut any = false;
        for asg in assignments {
            let reject = |reason| Event::Rejected {
                t,
                agent: Some(asg.agent),
                order: Some(asg.order),
                reason,
            };
            if asg.order as usize >= self.city.orders.len() {
                self.events.push(reject(RejectReason::UnknownOrder));
                continue;
            }
            if asg.agent as usize >= self.city.agents.len() {
                self.events.push(reject(RejectReason::UnknownAgent));
                continue;
            }
            if self.city.orders[asg.order as usize].state != OrderState::Pending {
                self.events.push(reject(RejectReason::OrderNotPending));
                continue;
            }
            if self.city.is_mdrp_courier(asg.agent) {
                match self.city.mdrp_try_bundle(asg.agent, &[asg.order]) {
                    Ok(plan) => self.set_bundle(t, asg.agent, plan),
                    Err(reason) => {
                        self.events.push(reject(reason));
                        continue;
                    }
                }
            } else if !self.city.accepts_orders(asg.agent) {
                self.events.push(reject(RejectReason::AgentUnavailable));
                continue;
            } else if self.city.spare_capacity(asg.agent) == 0 {
                self.events.push(reject(RejectReason::OverCapacity));
                continue;
            }
            self.city.orders[asg.order as usize].state = OrderState::Assigned(asg.agent);
            self.city.agents[asg.agent as usize].orders.push(asg.order);
            self.events.push(Event::OrderAssigned {
                t,
                order: asg.order,
                agent: asg.agent,
                expected_late: self.city.plan_late_for(asg.agent, asg.order),
            });
            any = true;
        }
        if any {
            self.prune_pending();
        }
    }

    /// Drops from the pending list the orders that are no longer pending (assigned or cancelled
    /// this slot); the list stays ascending.
    fn prune_pending(&mut self) {
        let orders = &self.city.orders;
        self.city
            .pending
            .retain(|&o| orders[o as usize].state == OrderState::Pending);
    }

    /// MDRP rules: courier `a`'s bundle becomes `plan` (begun now, or grown before its pickup).
    fn set_bundle(&mut self, t: u32, a: AgentIdx, plan: crate::mdrp::BundlePlan) {
        let st = self.city.mdrp.as_mut().expect("MDRP rules");
        let run = &mut st.couriers[a as usize];
        match &mut run.bundle {
            Some(b) => {
                b.plan = plan;
                b.updated_at = t;
            }
            None => {
                run.bundle = Some(Bundle {
                    plan,
                    from: run.place,
                    updated_at: t,
                    picked: false,
                    delivered: 0,
                })
            }
        }
    }

    /// MDRP rules: every courier with a bundle moves along its straight legs for this minute,
    /// sensing the cells it crosses, and picks up or drops off at the minutes of its timetable.
    fn advance_mdrp_couriers(&mut self, t: u32) {
        for a in self.city.couriers() {
            let st = self.city.mdrp.as_ref().expect("MDRP rules");
            let Some(b) = &st.couriers[a as usize].bundle else {
                continue;
            };
            let p0 = st.position(a, b, t as f64);
            let p1 = st.position(a, b, t as f64 + 1.0);
            let mut crossed = Vec::new();
            if p0 != p1 {
                crate::mdrp::for_each_crossed_cell(&self.city.grid, p0, p1, |c| crossed.push(c));
            }
            let pickup = (!b.picked && b.plan.pickup == t).then(|| b.plan.stops.clone());
            let drops: Vec<OrderIdx> = b.plan.stops[b.delivered..]
                .iter()
                .take_while(|s| s.2 == t)
                .map(|s| s.0)
                .collect();
            for c in crossed {
                self.sense(t, a, c);
            }
            if let Some(c) = self.city.grid.cell_of_point(p1.0, p1.1) {
                self.city.agents[a as usize].cell = c;
            }
            if let Some(stops) = pickup {
                for (o, _, _) in stops {
                    self.city.orders[o as usize].state = OrderState::PickedUp(a);
                    self.events.push(Event::OrderPickedUp {
                        t,
                        order: o,
                        agent: a,
                    });
                }
            }
            for &o in &drops {
                self.deliver(t, a, o, t);
            }
            let st = self.city.mdrp.as_mut().expect("MDRP rules");
            let run = &mut st.couriers[a as usize];
            let b = run.bundle.as_mut().expect("checked above");
            b.picked |= b.plan.pickup <= t;
            b.delivered += drops.len();
            if b.delivered == b.plan.stops.len() {
                let last = b.plan.stops[b.delivered - 1].0;
                run.place = Place::Diner(last);
                run.bundle = None;
            }
        }
    }

    /// Hands order `o` over from agent `a` at minute `at` (Eq. 1 reward, the agent's income).
    fn deliver(&mut self, t: u32, a: AgentIdx, o: OrderIdx, at: u32) {
        let ord = &mut self.city.orders[o as usize];
        let delay = at.saturating_sub(ord.spec.deadline);
        let r = reward::delivery_reward(ord.spec.fee, delay as f64, self.city.cfg.late_discount);
        ord.state = OrderState::Delivered { agent: a, at };
        let ag = &mut self.city.agents[a as usize];
        ag.orders.retain(|&x| x != o);
        ag.income += r;
        ag.delivered += 1;
        self.events.push(Event::OrderDelivered {
            t,
            order: o,
            agent: a,
            at,
            delay_min: delay,
            reward: r,
        });
    }

    /// Marks `cell` sensed by `agent`; returns whether it was unsensed before.
    fn sense(&mut self, t: u32, agent: AgentIdx, cell: CellId) -> bool {
        let fresh = self.city.is_unsensed(cell);
        let c = &mut self.city;
        c.tally
            .sense(&c.grid, cell, t, c.last_sensed[cell as usize], fresh);
        c.last_sensed[cell as usize] = t as i32;
        self.city.agents[agent as usize].last_sensed = cell;
        self.events.push(Event::Sensed {
            t,
            agent,
            cell,
            fresh,
        });
        fresh
    }

    /// Serves the pickups (food ready) and drop-offs at the agent's cell; returns true if it served.
    fn serve(&mut self, t: u32, a: AgentIdx) -> bool {
        let ai = a as usize;
        let cell = self.city.agents[ai].cell;
        let (mut picked, mut dropped) = (false, false);
        let held = self.city.agents[ai].orders.clone();
        for o in held {
            let ord = &mut self.city.orders[o as usize];
            match ord.state {
                OrderState::Assigned(_) if ord.spec.pickup == cell && ord.spec.ready <= t => {
                    ord.state = OrderState::PickedUp(a);
                    self.events.push(Event::OrderPickedUp {
                        t,
                        order: o,
                        agent: a,
                    });
                    picked = true;
                }
                OrderState::PickedUp(_) if ord.spec.dropoff == cell => {
                    let at = t + self.city.cfg.dropoff_service_min;
                    self.deliver(t, a, o, at);
                    dropped = true;
                }
                _ => {}
            }
        }
        if picked || dropped {
            let cfg = &self.city.cfg;
            let service = (if picked { cfg.pickup_service_min } else { 0 }).max(if dropped {
                cfg.dropoff_service_min
            } else {
                0
            });
            let ag = &mut self.city.agents[ai];
            ag.busy_until = t + service;
            ag.budget = 0.0;
            service > 0
        } else {
            false
        }
    }

    /// Moves agents through the slot's sub-steps; returns seconds spent in the routing policy.
    fn move_agents(&mut self, t: u32, model: &mut Model) -> f64 {
        let mut routing_s = 0.0;
        let grounded = self.city.env.rv_grounded(t);
        let speed_c = self.city.speed_cells_per_min(AgentKind::Courier);
        let speed_r = self.city.speed_cells_per_min(AgentKind::Robot);
        let mdrp = self.city.mdrp.is_some();
        if mdrp {
            self.advance_mdrp_couriers(t);
        }
        // Serve stops at the current cell first (e.g. an order assigned to an agent at its pickup).
        for a in 0..self.city.agents.len() as AgentIdx {
            let ag = &self.city.agents[a as usize];
            if ag.busy_until <= t && !ag.orders.is_empty() && !self.city.is_mdrp_courier(a) {
                self.serve(t, a);
            }
        }
        for ag in self.city.agents.iter_mut() {
            let speed = match ag.kind {
                // MDRP couriers follow their timetables (advance_mdrp_couriers).
                AgentKind::Courier if mdrp => 0.0,
                AgentKind::Courier => speed_c,
                AgentKind::Robot if grounded => 0.0,
                AgentKind::Robot => speed_r,
            };
            if ag.busy_until > t {
                ag.budget = 0.0;
            } else {
                ag.budget += speed;
            }
        }
        let (mut rv_moves, mut rv_idle) = (0u32, 0u32);
        // On roads a courier's move can cost several cells: it is made once the budget covers
        // it, so arrival times match the road travel times. On the open grid a move starts with
        // one cell of budget and a diagonal's extra carries as debt (at most sqrt(2) - 1).
        let on_roads = self.city.grid.courier_roads.is_some();
        for substep in 0u32.. {
            // Couriers: fastest route to the next stop.
            let any = self.move_couriers(t, on_roads);
            // Robots: the routing policy, masked.
            self.collect_movers(t, substep, speed_r);
            if !any && self.movers.is_empty() && self.forced.is_empty() {
                break;
            }
            let t0 = Instant::now();
            let choices = if self.movers.is_empty() {
                Vec::new()
            } else {
                model.routing.route(&self.city, &self.movers)
            };
            routing_s += t0.elapsed().as_secs_f64();
            self.feedback.clear();
            let movers = std::mem::take(&mut self.movers);
            for (i, m) in movers.iter().enumerate() {
                let choice = choices.get(i).copied().flatten();
                let dir = self.checked_move(t, m, choice, speed_r);
                let fb = self.move_robot(t, m.agent, dir, false);
                rv_moves += fb.dir.is_some() as u32;
                rv_idle += fb.dir.is_none() as u32;
                self.feedback.push(fb);
            }
            if choices.len() > movers.len() {
                self.events.push(Event::Rejected {
                    t,
                    agent: None,
                    order: None,
                    reason: RejectReason::NotAMover,
                });
            }
            self.movers = movers;
            let forced = std::mem::take(&mut self.forced);
            for &(a, step) in &forced {
                let fb = self.move_robot(t, a, step, true);
                rv_moves += fb.dir.is_some() as u32;
                rv_idle += fb.dir.is_none() as u32;
                self.feedback.push(fb);
            }
            self.forced = forced;
            if !self.feedback.is_empty() {
                let t0 = Instant::now();
                model.routing.feedback(&self.city, &self.feedback);
                routing_s += t0.elapsed().as_secs_f64();
            }
        }
        // Idle agents do not bank budget; a fractional remainder (or diagonal debt) carries over.
        // A courier on roads keeps what it saved toward its next move.
        for ag in self.city.agents.iter_mut() {
            if !(on_roads && ag.kind == AgentKind::Courier) {
                ag.budget = ag.budget.clamp(-1.0, 1.0);
            }
            if ag.kind == AgentKind::Courier && ag.orders.is_empty() {
                ag.budget = 0.0;
            }
        }
        let on_duty = self.city.agents[..self.city.n_couriers]
            .iter()
            .filter(|a| a.on_duty)
            .count() as u32;
        self.events.push(Event::SlotEnded {
            t,
            couriers_on_duty: on_duty,
            rv_moves,
            rv_idle,
        });
        routing_s
    }

    /// Moves every courier that has budget one step along its fastest route to its next stop
    /// (serving stops it reaches); whether any courier used budget.
    fn move_couriers(&mut self, t: u32, on_roads: bool) -> bool {
        let mut any = false;
        for a in self.city.couriers() {
            let ag = &self.city.agents[a as usize];
            if ag.budget < 1.0 || ag.busy_until > t {
                continue;
            }
            let Some((_, stop)) = self.city.next_stop(a) else {
                self.city.agents[a as usize].budget = 0.0;
                continue;
            };
            let step = self.city.courier_next_step(ag.cell, stop);
            if let Some((_, cost)) = step {
                if on_roads && ag.budget < cost {
                    continue; // saving up for a slow road or off-road move
                }
            }
            any = true;
            match step {
                None => self.city.agents[a as usize].budget -= 1.0, // waiting for food
                Some((d, cost)) => {
                    let next = self
                        .city
                        .grid
                        .neighbour(ag.cell, d)
                        .expect("step toward a cell");
                    let ag = &mut self.city.agents[a as usize];
                    ag.cell = next;
                    ag.budget -= cost;
                    self.sense(t, a, next);
                    self.serve(t, a);
                }
            }
        }
        any
    }

    /// The robots that move in sub-step `substep`: `self.movers` with their deadline masks, and
    /// in `self.forced` those holding orders with no deadline-safe move (their shortest-path
    /// step).
    fn collect_movers(&mut self, t: u32, substep: u32, speed_r: f64) {
        self.movers.clear();
        self.forced.clear();
        for a in self.city.robots() {
            let ag = &self.city.agents[a as usize];
            if ag.budget < 1.0 || ag.busy_until > t {
                continue;
            }
            let elapsed = slot_elapsed(ag.budget, speed_r);
            let mask = self.city.rv_move_mask(a, elapsed);
            if !ag.orders.is_empty() && !mask.iter().any(|&m| m) {
                // No deadline-safe move: follow the shortest path to the next stop.
                let step = self
                    .city
                    .next_stop(a)
                    .and_then(|(_, stop)| self.city.grid.rv_next_step(ag.cell, stop));
                self.forced.push((a, step));
            } else {
                self.movers.push(Mover {
                    agent: a,
                    mask,
                    substep,
                });
            }
        }
    }

    /// The move a robot makes for the policy's `choice`: the choice where its mask allows it;
    /// else (a rejected move, or staying when that makes a held order late) an
    /// `Event::Rejected` and the fallback step.
    fn checked_move(
        &mut self,
        t: u32,
        m: &Mover,
        choice: Option<Dir>,
        speed_r: f64,
    ) -> Option<Dir> {
        match choice {
            Some(d) if m.mask[d.index()] => Some(d),
            Some(d) => {
                let blocked = self
                    .city
                    .grid
                    .neighbour(self.city.agent(m.agent).cell, d)
                    .is_none_or(|n| !self.city.grid.rv_accessible(n));
                self.events.push(Event::Rejected {
                    t,
                    agent: Some(m.agent),
                    order: None,
                    reason: if blocked {
                        RejectReason::BlockedMove
                    } else {
                        RejectReason::UnsafeMove
                    },
                });
                // Fallback: toward the next stop when holding orders, else stay.
                self.fallback_step(m.agent, &m.mask)
            }
            None => {
                let ag = self.city.agent(m.agent);
                let elapsed = slot_elapsed(ag.budget, speed_r);
                if self.city.rv_stay_safe(m.agent, elapsed) {
                    None
                } else {
                    // Staying would make a held order late: take the plan's next step.
                    self.events.push(Event::Rejected {
                        t,
                        agent: Some(m.agent),
                        order: None,
                        reason: RejectReason::UnsafeMove,
                    });
                    self.fallback_step(m.agent, &m.mask)
                }
            }
        }
    }

    fn fallback_step(&self, a: AgentIdx, mask: &[bool; 8]) -> Option<Dir> {
        let ag = self.city.agent(a);
        if ag.orders.is_empty() {
            return None;
        }
        let (_, stop) = self.city.next_stop(a)?;
        let d = self.city.grid.rv_next_step(ag.cell, stop)?;
        mask[d.index()].then_some(d)
    }

    /// Applies one robot sub-step (a move or a stay) and returns its Eq. (2) location terms.
    fn move_robot(&mut self, t: u32, a: AgentIdx, dir: Option<Dir>, forced: bool) -> MoveFeedback {
        let mut fb = MoveFeedback {
            agent: a,
            dir: None,
            forced,
            r_reg: 0.0,
            r_nbr: 0.0,
        };
        let cell = self.city.agents[a as usize].cell;
        let target = dir.and_then(|d| {
            self.city
                .grid
                .neighbour(cell, d)
                .filter(|&n| self.city.grid.rv_accessible(n))
                .map(|n| (d, n))
        });
        match target {
            None => self.city.agents[a as usize].budget -= 1.0,
            Some((d, n)) => {
                let ag = &mut self.city.agents[a as usize];
                ag.cell = n;
                ag.budget -= d.len();
                let fresh = self.sense(t, a, n);
                let (reg, nbr) =
                    reward::sensing_terms(&self.city.grid, &self.city.reward, n, fresh, |c| {
                        self.city.is_unsensed(c)
                    });
                fb.dir = Some(d);
                fb.r_reg = reg;
                fb.r_nbr = nbr;
                self.serve(t, a);
            }
        }
        fb
    }

    fn close_slot(&mut self, t: u32) {
        self.penalties.clear();
        let slot = (t - self.start) as usize;
        let due = std::mem::take(&mut self.by_deadline[slot]);
        for &o in &due {
            let ord = &self.city.orders[o as usize];
            let late_holder = match ord.state {
                OrderState::Delivered { at, agent } if at > ord.spec.deadline => Some(Some(agent)),
                OrderState::Delivered { .. } => None,
                OrderState::Assigned(a) | OrderState::PickedUp(a) => Some(Some(a)),
                OrderState::Pending => Some(None),
                OrderState::Cancelled { .. } | OrderState::Future => None,
            };
            if let Some(agent) = late_holder {
                self.events.push(Event::OrderOverdue { t, order: o, agent });
                if let Some(a) = agent.filter(|&a| a as usize >= self.city.n_couriers) {
                    let p = reward::penalty_term(&self.city.reward, 1);
                    match self.penalties.iter_mut().find(|(x, _)| *x == a) {
                        Some((_, v)) => *v += p,
                        None => self.penalties.push((a, p)),
                    }
                }
            }
        }
        let cancel = std::mem::take(&mut self.by_cancel[slot]);
        let mut any = false;
        for &o in &cancel {
            if self.city.orders[o as usize].state == OrderState::Pending {
                self.city.orders[o as usize].state = OrderState::Cancelled { at: t };
                self.events.push(Event::OrderCancelled { t, order: o });
                any = true;
            }
        }
        if any {
            self.prune_pending();
        }
    }
}

/// The fraction of the slot a robot with move budget `budget` has used, at `speed` cells per slot.
fn slot_elapsed(budget: f64, speed: f64) -> f64 {
    ((speed - budget) / speed).clamp(0.0, 1.0)
}
