//! Candidate agents for the baseline dispatchers (HighS, JointDS, LSTAlloc, AJRP): the shared
//! rules that make every baseline fair and competent, so that the baselines differ only in the
//! scoring rule the paper gives them (model-spec sections 5 and 7).
//!
//! Rules, identical for every baseline that uses this module:
//!
//! - **Order sequence**: pending orders are dispatched one at a time, oldest first (ascending order
//!   index, i.e. by creation), each to at most one agent.
//! - **Candidates from the spatial index**: for an order, the `candidates` (K) available agents
//!   nearest to its pickup by travel time, from [`City::nearest_available`] (never all pairs).
//!   Agents saturated by this slot's own assignments are skipped; the query asks for K plus the
//!   number of saturated agents, so up to K usable candidates are always found when they exist.
//! - **Capacity across the slot**: an agent takes at most its spare capacity over all assignments
//!   of the slot.
//! - **Plan-aware estimates**: each candidate's estimated arrival at the pickup and at the
//!   drop-off is computed after the orders it already holds ([`City::finish_plan`]) *and* after
//!   the orders given to it earlier in the same slot (served in sequence after its plan).
//! - **Reach bound** (only under `[baselines] rules = "guarded"`; the paper's rules have none,
//!   see [`super`]): a candidate whose estimated arrival at the pickup is later than
//!   `max_pickup_min` minutes from now is skipped, and so is a robot that cannot reach the
//!   pickup or the drop-off at all (closed cells).
//! - **No order starves**: when no candidate passes the bound (in any tier a baseline tries, e.g.
//!   couriers then robots), the order goes to the available agent of any kind (among the K
//!   nearest, no distance bound) with the earliest estimated drop-off — what
//!   FastD would do; an order with no available agent at all stays pending for the next slot.
//! - **Ties**: equal scores go to the earlier estimated drop-off, then the lower agent index.
//!
//! What this module deliberately does not do: it does not forecast how the slot's other
//! assignments change which cells are unsensed (every score reads the sensing memory as it is at
//! the start of the slot), exactly like the per-order greedy rules the baselines describe.

use serde::{Deserialize, Serialize};
use urbanhuro_sim::{AgentIdx, AgentKind, Assignment, CellId, City, OrderIdx};

/// Candidate-selection parameters shared by the baseline dispatchers (`[baselines.dispatch]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DispatchConfig {
    /// K: number of nearest available agents (by travel time to the pickup) scored per order.
    pub candidates: usize,
    /// Reach bound: candidates whose estimated arrival at the pickup (after the orders they hold)
    /// is later than this many minutes from now are skipped.
    pub max_pickup_min: f64,
}

impl Default for DispatchConfig {
    fn default() -> Self {
        DispatchConfig {
            candidates: 10,
            max_pickup_min: 20.0,
        }
    }
}

/// One candidate agent for one order, with plan-aware estimates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Candidate {
    /// The agent.
    pub agent: AgentIdx,
    /// Courier or robot.
    pub kind: AgentKind,
    /// The agent's cell now.
    pub cell: CellId,
    /// Where the agent ends the orders it already holds (this slot's included).
    pub plan_end: CellId,
    /// Minutes from now until it ends them.
    pub plan_min: f64,
    /// Estimated minutes from now until it reaches the pickup.
    pub pickup_min: f64,
    /// Estimated minutes from now until it reaches the drop-off (before drop-off service).
    pub delivery_min: f64,
}

/// Per-slot bookkeeping: capacity used by the slot's assignments and each agent's plan end.
#[derive(Default)]
pub struct SlotPlans {
    used: Vec<u32>,
    plan: Vec<Option<(CellId, f64)>>,
    /// Orders given to each agent in this slot (kept only under MDRP rules, where they decide
    /// which further orders the agent's bundle may take).
    slot: Vec<Vec<OrderIdx>>,
    touched: Vec<AgentIdx>,
    saturated: usize,
    out: Vec<Assignment>,
}

impl SlotPlans {
    /// Starts a slot: forgets the previous slot's assignments.
    pub fn begin(&mut self, city: &City) {
        let n = city.agents.len();
        if self.used.len() != n {
            self.used = vec![0; n];
            self.plan = vec![None; n];
            self.slot = vec![Vec::new(); n];
        } else {
            for &a in &self.touched {
                self.used[a as usize] = 0;
                self.plan[a as usize] = None;
                self.slot[a as usize].clear();
            }
        }
        self.touched.clear();
        self.saturated = 0;
        self.out.clear();
    }

    /// The assignments made since [`SlotPlans::begin`].
    pub fn finish(&mut self) -> Vec<Assignment> {
        std::mem::take(&mut self.out)
    }

    /// Whether `a` can take one more order this slot.
    pub fn has_room(&self, city: &City, a: AgentIdx) -> bool {
        self.used[a as usize] < city.spare_capacity(a)
    }

    /// Whether `a` can take `o` besides this slot's orders: room and, under MDRP rules, one
    /// restaurant per courier bundle and a pickup inside the shift ([`City::can_take_with`]).
    pub fn may_take(&self, city: &City, a: AgentIdx, o: OrderIdx) -> bool {
        self.has_room(city, a)
            && (!city.is_mdrp_courier(a) || city.can_take_with(a, &self.slot[a as usize], o))
    }

    /// Where `a` ends its current plan and in how many minutes (this slot's orders included).
    pub fn plan(&mut self, city: &City, a: AgentIdx) -> (CellId, f64) {
        if let Some(p) = self.plan[a as usize] {
            return p;
        }
        let p = city.finish_plan(a);
        self.plan[a as usize] = Some(p);
        self.touched.push(a);
        p
    }

    /// Gives `o` to `c.agent` and extends its plan: it now ends at the drop-off after service.
    pub fn assign(&mut self, city: &City, o: OrderIdx, c: &Candidate) {
        let a = c.agent as usize;
        if self.plan[a].is_none() {
            self.touched.push(c.agent);
        }
        self.used[a] += 1;
        if city.is_mdrp_courier(c.agent) {
            self.slot[a].push(o);
        }
        let spec = &city.order(o).spec;
        self.plan[a] = Some((
            spec.dropoff,
            c.delivery_min + city.cfg.dropoff_service_min as f64,
        ));
        if self.used[a] >= city.spare_capacity(c.agent) {
            self.saturated += 1;
        }
        self.out.push(Assignment {
            order: o,
            agent: c.agent,
        });
    }

    fn estimate(&mut self, city: &City, o: OrderIdx, a: AgentIdx) -> Candidate {
        let (end, t0) = self.plan(city, a);
        let ag = city.agent(a);
        let pickup = city.order(o).spec.pickup;
        if city.is_mdrp_courier(a) {
            // MDRP rules: the bundle's own timetable with this slot's orders and `o`.
            let mut extra = self.slot[a as usize].clone();
            extra.push(o);
            let plan = city.mdrp_try_bundle(a, &extra).ok();
            let at = |m: Option<u32>| m.map_or(f64::INFINITY, |m| m as f64 - city.now as f64);
            return Candidate {
                agent: a,
                kind: ag.kind,
                cell: ag.cell,
                plan_end: end,
                plan_min: t0,
                pickup_min: at(plan.as_ref().map(|p| p.arrive)),
                delivery_min: at(plan
                    .as_ref()
                    .and_then(|p| p.stops.iter().find(|s| s.0 == o).map(|s| s.1))),
            };
        }
        Candidate {
            agent: a,
            kind: ag.kind,
            cell: ag.cell,
            plan_end: end,
            plan_min: t0,
            pickup_min: t0 + city.travel_min(ag.kind, end, pickup),
            delivery_min: city.estimated_delivery_from(a, o, end, t0),
        }
    }

    fn query(
        &self,
        city: &City,
        o: OrderIdx,
        kind: Option<AgentKind>,
        k: usize,
        max_minutes: f64,
    ) -> Vec<AgentIdx> {
        let pickup = city.order(o).spec.pickup;
        let want = k.saturating_add(self.saturated);
        let near = match kind {
            None => city.nearest_available(pickup, want, max_minutes),
            Some(kind) => city.nearest_available_of(kind, pickup, want, max_minutes),
        };
        near.into_iter()
            .map(|n| n.agent)
            .filter(|&a| self.may_take(city, a, o))
            .take(k)
            .collect()
    }

    /// The up-to-`cfg.candidates` nearest available agents (of `kind`, or any kind) with room in
    /// this slot whose estimated pickup arrival is within `cfg.max_pickup_min`.
    pub fn candidates(
        &mut self,
        city: &City,
        o: OrderIdx,
        kind: Option<AgentKind>,
        cfg: &DispatchConfig,
    ) -> Vec<Candidate> {
        // The direct travel time is a lower bound of the plan-aware pickup arrival, so the index
        // query can use the same bound.
        let agents = self.query(city, o, kind, cfg.candidates, cfg.max_pickup_min);
        agents
            .into_iter()
            .map(|a| self.estimate(city, o, a))
            .filter(|c| c.pickup_min <= cfg.max_pickup_min && c.delivery_min.is_finite())
            .collect()
    }

    /// The fallback when no candidate passes the reach bound: among the `cfg.candidates` nearest
    /// available agents (of `kind`, or any kind) with room, at any distance, the one with the
    /// earliest estimated drop-off.
    pub fn fastest(
        &mut self,
        city: &City,
        o: OrderIdx,
        kind: Option<AgentKind>,
        cfg: &DispatchConfig,
    ) -> Option<Candidate> {
        let agents = self.query(city, o, kind, cfg.candidates.max(1), f64::INFINITY);
        let cands: Vec<Candidate> = agents
            .into_iter()
            .map(|a| self.estimate(city, o, a))
            .filter(|c| c.delivery_min.is_finite())
            .collect();
        best_by(&cands, |_, _| 0.0)
    }
}

/// The candidate with the highest `score(index, candidate)`; ties to the earlier estimated drop-off, then the lower
/// agent index. `None` for an empty slice.
pub fn best_by(
    cands: &[Candidate],
    mut score: impl FnMut(usize, &Candidate) -> f64,
) -> Option<Candidate> {
    let mut best: Option<(f64, Candidate)> = None;
    for (i, c) in cands.iter().enumerate() {
        let s = score(i, c);
        let better = match &best {
            None => true,
            Some((bs, b)) => {
                s > *bs
                    || (s == *bs
                        && (c.delivery_min < b.delivery_min
                            || (c.delivery_min == b.delivery_min && c.agent < b.agent)))
            }
        };
        if better {
            best = Some((s, *c));
        }
    }
    best.map(|(_, c)| c)
}

/// Unsensed weight on each candidate's route for `o` (current cell -> pickup -> drop-off): for a
/// courier computed directly ([`City::unsensed_weight_on_route`]); for a robot from the routing
/// layer's [`urbanhuro_sim::SensingValue`] (the paper's value feedback; the baseline routers keep
/// the trait's default, which is the same direct route value).
pub fn route_gains(
    city: &City,
    value: &mut dyn urbanhuro_sim::SensingValue,
    o: OrderIdx,
    cands: &[Candidate],
) -> Vec<f64> {
    let spec = &city.order(o).spec;
    let mut gains: Vec<f64> = cands
        .iter()
        .map(|c| match c.kind {
            AgentKind::Courier => city.unsensed_weight_on_route(c.cell, spec.pickup, spec.dropoff),
            AgentKind::Robot => 0.0,
        })
        .collect();
    let pairs: Vec<(AgentIdx, OrderIdx)> = cands
        .iter()
        .filter(|c| c.kind == AgentKind::Robot)
        .map(|c| (c.agent, o))
        .collect();
    if !pairs.is_empty() {
        let vals = value.rv_sensing_values(city, &pairs);
        let mut it = vals.into_iter();
        for (g, c) in gains.iter_mut().zip(cands) {
            if c.kind == AgentKind::Robot {
                *g = it.next().unwrap_or(0.0);
            }
        }
    }
    gains
}

/// One tier of candidates of any kind: couriers and robots compete together.
pub const ANY_KIND: &[Option<AgentKind>] = &[None];

/// Two tiers: couriers first, then (for an order no courier can take) robots.
pub const COURIERS_THEN_ROBOTS: &[Option<AgentKind>] =
    &[Some(AgentKind::Courier), Some(AgentKind::Robot)];

impl SlotPlans {
    /// One slot of a baseline: [`SlotPlans::begin`], then the common per-order loop, then the
    /// slot's assignments ([`SlotPlans::finish`]). For each pending order, oldest first, the
    /// candidate tiers are tried in turn (e.g. [`COURIERS_THEN_ROBOTS`]; `None` = any kind) and
    /// `pick` chooses among the first non-empty tier's candidates; with no candidate in any tier
    /// the order goes to the fastest available agent of any kind ([`SlotPlans::fastest`]).
    pub fn dispatch_slot(
        &mut self,
        city: &City,
        cfg: &DispatchConfig,
        tiers: &[Option<AgentKind>],
        mut pick: impl FnMut(&City, OrderIdx, Option<AgentKind>, &[Candidate]) -> Option<Candidate>,
    ) -> Vec<Assignment> {
        self.begin(city);
        for &o in city.pending() {
            let mut chosen = None;
            for &tier in tiers {
                let cands = self.candidates(city, o, tier, cfg);
                if !cands.is_empty() {
                    chosen = pick(city, o, tier, &cands);
                    break;
                }
            }
            if chosen.is_none() {
                chosen = self.fastest(city, o, None, cfg);
            }
            if let Some(c) = chosen {
                self.assign(city, o, &c);
            }
        }
        self.finish()
    }
}
