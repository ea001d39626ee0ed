//! Candidate pairs and their scores from the world (model-spec section 5, Eq. 5):
//!
//! * candidates: for each pending order, the `K` available agents nearest to the pickup by travel
//!   time within `max_candidate_minutes`, from the simulator's spatial index (never all pairs);
//! * `r_d(o, d)`: Eq. (1) at the estimated handover if `d` serves `o` after finishing what it holds
//!   (`City::finish_plan`, `City::estimated_delivery_from`, `City::delivery_reward_at`);
//! * `v_s(o, d)`: couriers — the unsensed weight on the route from where the agent will be (its
//!   cell when idle, else the end of its finish plan) via the pickup to the drop-off; robots —
//!   the [`SensingValue`] source of the routing layer (DSRQN's `V_reg` in the `urbanhuro` model,
//!   else the simulator's default direct-route value), called once per slot for all robot pairs.
//!
//! * deadline guard (a documented deviation, `deadline_guard_min`): with `lambda = 1` and sensing
//!   values counted in cells, a far agent's longer route is worth more sensing than the whole fee
//!   of the order, and Eq. (1) charges lateness only through `beta^delay` (a 10-minute delay
//!   costs 18 % of a ~5 CNY fee), so the literal objective buys sensing with lateness: on the
//!   default city, one day, 1,000 robots, KSubMR with the literal objective made 1,462 overdue
//!   orders against 79 with `lambda = 0`. The paper's stated priority is on-time delivery
//!   ("RVs with delivery tasks follow sensing actions under deadlines"), so by default an order
//!   keeps only the candidates expected to hand over at least `deadline_guard_min` minutes before
//!   its deadline, and sensing is maximised within that slack; an order with no such candidate
//!   keeps only its soonest one. A negative guard restores the literal objective. With
//!   `plan_slack` (`all` by default), a candidate's slack is the least over its whole plan with
//!   the order added: agents serve earliest deadline first, so a new order can be served first
//!   and delay the held ones.
//! * joint guard (`joint_guard`, after the solve): the guard judges pairs one at a time, so an
//!   agent given two orders in one slot may be unable to serve both on time; [`joint_guard`]
//!   keeps, oldest first, those its whole plan can take together and leaves the rest pending.
//!
//! Agents are renumbered densely for the instance; `agents[i]` maps instance agent `i` back.

use super::config::{KsubmrConfig, SensingValueKind};
use super::instance::{InstOrder, Instance, Pair};
use rayon::prelude::*;
use urbanhuro_sim::{AgentIdx, AgentKind, Assignment, City, OrderIdx, SensingValue};

/// An instance built from a `City`, with the maps back to the world's indices.
pub struct CityInstance {
    /// The instance.
    pub inst: Instance,
    /// Instance order `i` is world order `orders[i]`.
    pub orders: Vec<OrderIdx>,
    /// Instance agent `i` is world agent `agents[i]` (ascending).
    pub agents: Vec<AgentIdx>,
}

/// One candidate pair with its expected slack and its direct route's (unsensed weight, cells).
#[derive(Clone, Copy)]
struct Scored {
    pair: Pair,
    slack: f64,
    route: (f64, f64),
}

/// Applies the deadline guard to one order's candidates.
fn guard(group: &[Scored], guard_min: f64) -> Vec<Scored> {
    if guard_min < 0.0 {
        return group.to_vec();
    }
    let safe: Vec<Scored> = group
        .iter()
        .filter(|c| c.slack >= guard_min)
        .copied()
        .collect();
    if !safe.is_empty() {
        return safe;
    }
    // No safe candidate: keep the soonest one (largest slack; ties to the nearer candidate,
    // which comes first).
    let best = group
        .iter()
        .enumerate()
        .max_by(|(i, a), (j, b)| a.slack.total_cmp(&b.slack).then(j.cmp(i)))
        .map(|(_, c)| *c);
    best.into_iter().collect()
}

/// Builds the instance of this slot. Candidate search and scoring run in parallel in fixed order.
pub fn build_instance(
    city: &City,
    value: &mut dyn SensingValue,
    cfg: &KsubmrConfig,
) -> CityInstance {
    build_instance_without(city, value, cfg, &[])
}

/// [`build_instance`] without the orders and agents of `taken` (assignments already made this
/// slot, by [`super::rescue::rescue`]).
pub fn build_instance_without(
    city: &City,
    value: &mut dyn SensingValue,
    cfg: &KsubmrConfig,
    taken: &[Assignment],
) -> CityInstance {
    let orders: Vec<OrderIdx> = city
        .pending()
        .iter()
        .copied()
        .filter(|o| !taken.iter().any(|t| t.order == *o))
        .collect();
    let k = cfg.candidates as usize;
    let near: Vec<Vec<AgentIdx>> = orders
        .par_iter()
        .map(|&o| {
            city.nearest_available(city.order(o).spec.pickup, k, cfg.max_candidate_minutes)
                .into_iter()
                .map(|n| n.agent)
                .filter(|&a| !taken.iter().any(|t| t.agent == a))
                // MDRP rules: only couriers that may add the order to their bundle.
                .filter(|&a| city.mdrp().is_none() || city.can_take_with(a, &[], o))
                .collect()
        })
        .collect();
    let mut agents: Vec<AgentIdx> = near.iter().flatten().copied().collect();
    agents.sort_unstable();
    agents.dedup();
    let local = |a: AgentIdx| agents.binary_search(&a).expect("candidate agent is listed") as u32;
    let plans: Vec<(u32, f64)> = agents.par_iter().map(|&a| city.finish_plan(a)).collect();
    let capacity: Vec<u32> = agents.iter().map(|&a| city.spare_capacity(a)).collect();
    // Pairs in (order, nearest-first) order; r_d and courier v_s in parallel.
    let flat: Vec<(u32, AgentIdx)> = near
        .iter()
        .enumerate()
        .flat_map(|(i, ns)| ns.iter().map(move |&a| (i as u32, a)))
        .collect();
    let scored = flat
        .par_iter()
        .map(|&(i, a)| {
            let o = orders[i as usize];
            let la = local(a);
            let (end, t0) = plans[la as usize];
            let minutes = city.estimated_delivery_from(a, o, end, t0);
            let r_d = city.delivery_reward_at(o, minutes);
            let handover = city.now as f64 + minutes + city.cfg.dropoff_service_min as f64;
            let ag = city.agent(a);
            let mut slack = city.order(o).spec.deadline as f64 - handover;
            if cfg.plan_slack.covers(ag.kind == AgentKind::Robot) {
                slack = slack.min(city.plan_slack_with(a, &[o]));
            }
            let spec = &city.order(o).spec;
            let from = match ag.kind {
                AgentKind::Courier if !ag.orders.is_empty() => end,
                _ => ag.cell,
            };
            let route = city.route_sensing(from, spec.pickup, spec.dropoff);
            Scored {
                pair: Pair {
                    order: i,
                    agent: la,
                    r_d,
                    v_s: route.0,
                },
                slack,
                route,
            }
        })
        .collect::<Vec<Scored>>();
    // The slot's unsensed weight per route cell, over every candidate route (the net value's
    // baseline).
    let (w_all, n_all) = scored
        .iter()
        .fold((0.0, 0.0), |(w, n), s| (w + s.route.0, n + s.route.1));
    let per_cell = if n_all > 0.0 { w_all / n_all } else { 0.0 };
    let net = cfg.sensing_value == SensingValueKind::Net;
    let mut routes: Vec<(f64, f64)> = Vec::new();
    let mut slacks: Vec<f64> = Vec::new();
    let mut pairs: Vec<Pair> = Vec::with_capacity(scored.len());
    for group in scored.chunk_by(|a, b| a.pair.order == b.pair.order) {
        for c in guard(group, cfg.deadline_guard_min) {
            let mut p = c.pair;
            if net {
                p.v_s = c.route.0 - per_cell * c.route.1;
            }
            pairs.push(p);
            routes.push(c.route);
            slacks.push(c.slack);
        }
    }
    let robot_pairs: Vec<usize> = (0..pairs.len())
        .filter(|&p| city.agent(agents[pairs[p].agent as usize]).kind == AgentKind::Robot)
        .collect();
    if !robot_pairs.is_empty() {
        let query: Vec<(AgentIdx, OrderIdx)> = robot_pairs
            .iter()
            .map(|&p| {
                (
                    agents[pairs[p].agent as usize],
                    orders[pairs[p].order as usize],
                )
            })
            .collect();
        let vals = if net {
            let rr: Vec<(f64, f64)> = robot_pairs.iter().map(|&p| routes[p]).collect();
            value.rv_net_sensing_values(city, &query, &rr, per_cell)
        } else {
            value.rv_sensing_values(city, &query)
        };
        for (&p, v) in robot_pairs.iter().zip(vals) {
            pairs[p].v_s = if v.is_finite() { v } else { 0.0 };
        }
    }
    for (p, &slack) in pairs.iter_mut().zip(&slacks) {
        if net {
            // A delivery never scores below its r_d: the threshold greedy only takes positive
            // gains, and an order whose every candidate had a negative sum would starve.
            p.v_s = p.v_s.max(0.0);
        }
        if cfg.sensing_slack_min > 0.0 {
            p.v_s *= (slack / cfg.sensing_slack_min).clamp(0.0, 1.0);
        }
    }
    let inst_orders = orders
        .iter()
        .map(|&o| {
            let spec = &city.order(o).spec;
            let (px, py) = city.grid.centre(spec.pickup);
            let (dx, dy) = city.grid.centre(spec.dropoff);
            InstOrder {
                key: spec.id,
                pickup: [px, py],
                dropoff: [dx, dy],
            }
        })
        .collect();
    CityInstance {
        inst: Instance {
            orders: inst_orders,
            capacity,
            pairs,
        },
        orders,
        agents,
    }
}

/// The deadline guard for agents given several orders in one slot (`ksubmr.joint_guard`).
/// Candidates are judged one order at a time, so two orders that are each safe for an agent may
/// not be safe together. For each agent with more than one chosen pair, in pending order (oldest
/// order first), an order is kept if the agent's whole plan with it and the orders kept before it
/// (`City::plan_slack_with`) has at least the slack of the plan with that order alone, capped at
/// the guard; otherwise it is left pending for the next slot, where it is dispatched again.
/// Returns the kept pairs (ascending) and the number left pending. Only agents whose kind
/// `plan_slack` covers.
pub fn joint_guard(
    city: &City,
    inst: &Instance,
    orders: &[OrderIdx],
    agents: &[AgentIdx],
    chosen: &[usize],
    cfg: &KsubmrConfig,
) -> (Vec<usize>, usize) {
    if cfg.deadline_guard_min < 0.0 {
        return (chosen.to_vec(), 0);
    }
    let mut by_agent: Vec<(u32, u32, usize)> = chosen
        .iter()
        .map(|&p| {
            let q = &inst.pairs[p];
            (q.agent, q.order, p)
        })
        .collect();
    by_agent.sort_unstable();
    let mut kept = Vec::with_capacity(chosen.len());
    let mut left = 0;
    for group in by_agent.chunk_by(|a, b| a.0 == b.0) {
        let a = agents[group[0].0 as usize];
        let covered = cfg
            .plan_slack
            .covers(city.agent(a).kind == AgentKind::Robot);
        if group.len() == 1 || !covered {
            kept.extend(group.iter().map(|g| g.2));
            continue;
        }
        let mut plan: Vec<OrderIdx> = Vec::with_capacity(group.len());
        for &(_, order, p) in group {
            let o = orders[order as usize];
            let alone = city.plan_slack_with(a, &[o]);
            plan.push(o);
            if city.plan_slack_with(a, &plan) >= alone.min(cfg.deadline_guard_min) {
                kept.push(p);
            } else {
                plan.pop();
                left += 1;
            }
        }
    }
    kept.sort_unstable();
    (kept, left)
}

/// MDRP rules ([`urbanhuro_sim::mdrp`]): a courier carries one bundle of one restaurant, so of
/// the orders the solve gave one agent, oldest first, those it may take together
/// ([`City::can_take_with`]) are kept and the rest left pending for the next slot. The solve
/// itself does not know the rule (its objective is k-submodular over (order, agent) pairs); this
/// keeps what it chose feasible. Returns the kept pairs, ascending.
pub fn bundle_guard(
    city: &City,
    inst: &Instance,
    orders: &[OrderIdx],
    agents: &[AgentIdx],
    chosen: &[usize],
) -> Vec<usize> {
    let mut by_agent: Vec<(u32, u32, usize)> = chosen
        .iter()
        .map(|&p| (inst.pairs[p].agent, inst.pairs[p].order, p))
        .collect();
    by_agent.sort_unstable();
    let mut kept = Vec::with_capacity(chosen.len());
    for group in by_agent.chunk_by(|a, b| a.0 == b.0) {
        let a = agents[group[0].0 as usize];
        let mut taken: Vec<OrderIdx> = Vec::with_capacity(group.len());
        for &(_, order, p) in group {
            let o = orders[order as usize];
            if city.can_take_with(a, &taken, o) {
                taken.push(o);
                kept.push(p);
            }
        }
    }
    kept.sort_unstable();
    kept
}

/// MDRP rules: bundles of one restaurant. Left alone, KSubMR hands a restaurant's orders of one
/// slot to different couriers, or leaves them pending, and all but never bundles (1.00 orders per
/// bundle on the MDRPLIB suite, against 1.13-1.15 for the greedy baselines; 1.01 also with
/// `lambda = 0`, so the sensing term and its redundancy kernel are not the cause: each pair's
/// `r_d` is scored as if the order were the courier's only new one). After
/// the solve, each courier given orders in this slot (`out`) also takes the other pending
/// orders of its restaurant that nobody was given, oldest first, while the courier may take them
/// ([`City::can_take_with`]) and the least slack of its bundle (`City::plan_slack_with`) stays at
/// least the smaller of the slack before the addition and `deadline_guard_min`. Couriers in
/// ascending index order.
pub fn bundle_fill(city: &City, cfg: &KsubmrConfig, out: &mut Vec<Assignment>) {
    let Some(st) = city.mdrp() else { return };
    let mut agents: Vec<AgentIdx> = out
        .iter()
        .map(|a| a.agent)
        .filter(|&a| city.is_mdrp_courier(a))
        .collect();
    agents.sort_unstable();
    agents.dedup();
    for a in agents {
        let mut mine: Vec<OrderIdx> = out
            .iter()
            .filter(|x| x.agent == a)
            .map(|x| x.order)
            .collect();
        let restaurant = st.restaurant_of(mine[0]);
        for &o in city.pending() {
            if st.restaurant_of(o) != restaurant || out.iter().any(|x| x.order == o) {
                continue;
            }
            if !city.can_take_with(a, &mine, o) {
                continue;
            }
            let before = city.plan_slack_with(a, &mine);
            mine.push(o);
            if city.plan_slack_with(a, &mine) >= before.min(cfg.deadline_guard_min) {
                out.push(Assignment { order: o, agent: a });
            } else {
                mine.pop();
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::baselines::testkit::with_shortest;
    use crate::ksubmr::config::PlanSlack;
    use std::sync::{Arc, Mutex};
    use urbanhuro_sim::{
        Assignment, CourierSpec, DispatchPolicy, Environment, Grid, OrderSpec, RewardConfig,
        Scenario, SimConfig, Simulator,
    };

    /// An order created at minute 0, ready at once, fee 5.
    fn order(id: u64, pickup: u32, dropoff: u32, deadline: u32) -> OrderSpec {
        OrderSpec {
            id,
            created: 0,
            pickup,
            dropoff,
            deadline,
            fee: 5.0,
            ready: 0,
        }
    }

    /// A 200 x 1 street with these orders and one courier on shift (minutes 0-600) per start cell;
    /// no robots.
    fn street(orders: Vec<OrderSpec>, courier_starts: &[u32]) -> Scenario {
        Scenario {
            name: "street".into(),
            grid: Grid::open(200, 1, 50.0),
            orders,
            couriers: courier_starts
                .iter()
                .enumerate()
                .map(|(i, &start)| CourierSpec {
                    id: i as u64,
                    on: 0,
                    off: 600,
                    start,
                })
                .collect(),
            rv_starts: vec![],
            environment: Environment::default(),
            mdrp: None,
        }
    }

    /// What the probe saw at minute 1: the two slacks of courier 0 for order 1, and the couriers
    /// the guard kept for order 1 under `plan_slack = off` and `all`.
    #[derive(Default)]
    struct Seen {
        own_slack: f64,
        plan_slack: f64,
        kept_off: Vec<AgentIdx>,
        kept_all: Vec<AgentIdx>,
    }

    /// Minute 0: order 0 to courier 0. Minute 1: builds the instance of order 1 twice, with the
    /// guard set between courier 0's two slacks, and assigns nothing.
    struct Probe(Arc<Mutex<Seen>>);

    impl DispatchPolicy for Probe {
        fn dispatch(&mut self, city: &City, value: &mut dyn SensingValue) -> Vec<Assignment> {
            if city.now == 0 {
                return vec![Assignment { order: 0, agent: 0 }];
            }
            if city.now != 1 {
                return vec![];
            }
            let mut seen = self.0.lock().unwrap();
            let minutes = city.estimated_delivery_min(0, 1);
            let handover = city.now as f64 + minutes + city.cfg.dropoff_service_min as f64;
            seen.own_slack = city.order(1).spec.deadline as f64 - handover;
            seen.plan_slack = city.plan_slack_with(0, &[1]);
            for plan_slack in [PlanSlack::Off, PlanSlack::All] {
                let cfg = KsubmrConfig {
                    deadline_guard_min: (seen.own_slack + seen.plan_slack) / 2.0,
                    plan_slack,
                    ..Default::default()
                };
                let ci = build_instance(city, value, &cfg);
                let kept: Vec<AgentIdx> = ci
                    .inst
                    .pairs
                    .iter()
                    .filter(|p| ci.orders[p.order as usize] == 1)
                    .map(|p| ci.agents[p.agent as usize])
                    .collect();
                match plan_slack {
                    PlanSlack::Off => seen.kept_off = kept,
                    _ => seen.kept_all = kept,
                }
            }
            vec![]
        }
    }

    /// A 200 x 1 street. Courier 0 at x = 170 holds order 0 (170 -> 190, deadline 1,001);
    /// order 1 (0 -> 5, deadline 1,000) is due first, so the courier would serve it first, going
    /// west and back, and hand order 0 over about 25 minutes later than if it served order 1
    /// second. Courier 1 idles at x = 3. Under `off` the guard judges courier 0 by order 1's own
    /// slack (served after order 0) and keeps it; under `all` by its whole plan, and drops it.
    #[test]
    fn whole_plan_slack_guards_a_courier_s_held_order() {
        let sc = street(
            vec![order(0, 170, 190, 1001), order(1, 0, 5, 1000)],
            &[170, 3],
        );
        let cfg = SimConfig {
            duration_min: 5,
            ..Default::default()
        };
        let mut sim = Simulator::new(&sc, 0, cfg, RewardConfig::default()).unwrap();
        let seen = Arc::new(Mutex::new(Seen::default()));
        let mut model = with_shortest(Probe(seen.clone()));
        sim.step(&mut model);
        assert_eq!(sim.city().agent(0).orders, vec![0]);
        sim.step(&mut model);
        let seen = seen.lock().unwrap();
        assert!(
            seen.plan_slack < seen.own_slack - 10.0,
            "plan slack {} against own slack {}",
            seen.plan_slack,
            seen.own_slack
        );
        assert_eq!(seen.kept_off, vec![1, 0], "nearest first, both safe");
        assert_eq!(seen.kept_all, vec![1]);
    }

    /// Orders `joint_guard` kept for courier 0, and how many it left pending.
    type JointSeen = Option<(Vec<OrderIdx>, usize)>;

    /// Minute 0: builds the instance and asks `joint_guard` about courier 0 taking every order
    /// it is a candidate for; records what it kept and left.
    struct JointProbe(Arc<Mutex<JointSeen>>);

    impl DispatchPolicy for JointProbe {
        fn dispatch(&mut self, city: &City, value: &mut dyn SensingValue) -> Vec<Assignment> {
            if city.now == 0 {
                let cfg = KsubmrConfig::default();
                let ci = build_instance(city, value, &cfg);
                let chosen: Vec<usize> = (0..ci.inst.pairs.len())
                    .filter(|&p| ci.agents[ci.inst.pairs[p].agent as usize] == 0)
                    .collect();
                let (kept, left) =
                    joint_guard(city, &ci.inst, &ci.orders, &ci.agents, &chosen, &cfg);
                let kept = kept
                    .iter()
                    .map(|&p| ci.orders[ci.inst.pairs[p].order as usize])
                    .collect();
                *self.0.lock().unwrap() = Some((kept, left));
            }
            vec![]
        }
    }

    /// Two couriers at x = 100 of a 200 x 1 street, two orders picked up there at minute 0, one
    /// going 50 cells east, one 50 cells west, both due at minute 20: either alone is on time
    /// with about 7 minutes to spare, but one courier serving both hands the second over about
    /// 30 minutes in. The joint guard keeps the older order for courier 0 and leaves the other
    /// pending; KSubMR with the guard delivers both on time, without it one late.
    #[test]
    fn joint_guard_keeps_one_agent_s_orders_of_a_slot_on_time_together() {
        let sc = street(
            vec![order(0, 100, 150, 20), order(1, 100, 50, 20)],
            &[100, 100],
        );
        let cfg = SimConfig {
            duration_min: 60,
            ..Default::default()
        };
        let seen = Arc::new(Mutex::new(None));
        let mut sim = Simulator::new(&sc, 0, cfg.clone(), RewardConfig::default()).unwrap();
        let mut model = with_shortest(JointProbe(seen.clone()));
        sim.step(&mut model);
        assert_eq!(*seen.lock().unwrap(), Some((vec![0], 1)));
        for joint_guard in [true, false] {
            let mut sim = Simulator::new(&sc, 0, cfg.clone(), RewardConfig::default()).unwrap();
            let mut model = with_shortest(crate::ksubmr::Ksubmr::new(KsubmrConfig {
                joint_guard,
                ..Default::default()
            }));
            let out = urbanhuro_sim::run_to_end(&mut sim, &mut model, |_, _| {}).unwrap();
            assert_eq!(out.counts.total, 2);
            // Without the guard, KSubMR gives both to one courier and one is late.
            let late = if joint_guard { 0 } else { 1 };
            assert_eq!(out.counts.delivered_late, late, "{:?}", out.counts);
        }
    }
}
