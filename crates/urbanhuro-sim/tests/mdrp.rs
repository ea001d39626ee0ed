//! MDRP rules (`urbanhuro_sim::mdrp`): the timetable of a bundle, one restaurant per bundle, one
//! bundle at a time, the assignment update, no pickup after the shift, sensing along straight
//! legs; and the simulator's invariants under a chaos policy with these rules.

use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::HashMap;
use urbanhuro_sim::*;

/// Dispatch from a script: at minute `t`, these (order, agent) pairs.
struct Script(HashMap<u32, Vec<(u32, u32)>>);

impl SensingValue for Script {}

impl DispatchPolicy for Script {
    fn dispatch(&mut self, city: &City, _v: &mut dyn SensingValue) -> Vec<Assignment> {
        self.0
            .get(&city.now)
            .map(|v| {
                v.iter()
                    .map(|&(order, agent)| Assignment { order, agent })
                    .collect()
            })
            .unwrap_or_default()
    }
}

impl RoutingPolicy for Script {
    fn route(&mut self, _city: &City, movers: &[Mover]) -> Vec<Option<Dir>> {
        vec![None; movers.len()]
    }
}

/// A 2 km x 2 km box of 50 m cells with two restaurants (r1 at (100, 100), r2 at (1900, 100)),
/// one courier starting at (100, 740) on shift `[0, off)`, and orders `(restaurant, drop-off x,
/// y, created, ready)`, each due 40 minutes after creation. 320 m/min, 4 + 4 service minutes.
fn scenario(orders: &[(u32, f64, f64, u32, u32)], off: u32, update: bool) -> Scenario {
    let grid = Grid::open(40, 40, 50.0);
    let rest = [(100.0, 100.0), (1900.0, 100.0)];
    let cell = |x: f64, y: f64| grid.cell_of_point(x, y).unwrap();
    let specs: Vec<OrderSpec> = orders
        .iter()
        .enumerate()
        .map(|(i, &(r, x, y, created, ready))| OrderSpec {
            id: i as u64 + 1,
            created,
            pickup: cell(rest[r as usize].0, rest[r as usize].1),
            dropoff: cell(x, y),
            deadline: created + 40,
            fee: 10.0,
            ready,
        })
        .collect();
    let rules = MdrpRules {
        assignment_update: update,
        restaurants: rest
            .iter()
            .enumerate()
            .map(|(i, &(x, y))| MdrpPoint {
                name: format!("r{}", i + 1),
                x,
                y,
            })
            .collect(),
        orders: orders
            .iter()
            .enumerate()
            .map(|(i, &(r, x, y, _, _))| MdrpOrder {
                name: format!("o{}", i + 1),
                restaurant: r,
                x,
                y,
            })
            .collect(),
        couriers: vec![MdrpPoint {
            name: "c1".into(),
            x: 100.0,
            y: 740.0,
        }],
        ..MdrpRules::benchmark(320.0)
    };
    Scenario {
        name: "mdrp".into(),
        couriers: vec![CourierSpec {
            id: 1,
            on: 0,
            off,
            start: cell(100.0, 740.0),
        }],
        grid,
        orders: specs,
        rv_starts: vec![],
        environment: Environment::default(),
        mdrp: Some(rules),
    }
}

/// Runs `sc` for 120 minutes with the scripted dispatch; returns all events.
fn run(sc: &Scenario, script: &[(u32, &[(u32, u32)])]) -> Vec<Event> {
    let cfg = SimConfig {
        duration_min: 120,
        ..Default::default()
    };
    let mut sim = Simulator::new(sc, 0, cfg, RewardConfig::default()).unwrap();
    let mut model = Model {
        name: "script".into(),
        dispatch: Box::new(Script(
            script.iter().map(|(t, v)| (*t, v.to_vec())).collect(),
        )),
        routing: Box::new(Script(HashMap::new())),
    };
    let mut events = Vec::new();
    run_to_end(&mut sim, &mut model, |s, _| {
        events.extend_from_slice(s.events())
    })
    .unwrap();
    events
}

fn delivered_at(events: &[Event], order: u32) -> Option<u32> {
    events.iter().find_map(|e| match *e {
        Event::OrderDelivered { order: o, at, .. } if o == order => Some(at),
        _ => None,
    })
}

fn picked_at(events: &[Event], order: u32) -> Option<u32> {
    events.iter().find_map(|e| match *e {
        Event::OrderPickedUp { order: o, t, .. } if o == order => Some(t),
        _ => None,
    })
}

fn rejections(events: &[Event]) -> Vec<(u32, RejectReason)> {
    events
        .iter()
        .filter_map(|e| match *e {
            Event::Rejected {
                order: Some(o),
                reason,
                ..
            } => Some((o, reason)),
            _ => None,
        })
        .collect()
}

/// Courier at (100, 740), restaurant r1 at (100, 100): 640 m = 2 minutes. Order 0 is ready at
/// minute 10, so the pickup is at 10 (later than arrival + 4 service minutes = 6). Its diner at
/// (100, 1380) is 1,280 m away (4 minutes): arrival 14, drop-off 18. Order 1 of the same
/// restaurant, with its diner at (740, 100) (2 minutes), joins the bundle in the same slot; the
/// sequence with the least summed drop-off serves it first: arrival 12, drop-off 16, then 1,280 +
/// 640 -> ceil(1431 / 320) = 5 minutes to order 0's diner: arrival 21, drop-off 25.
#[test]
fn a_bundle_follows_the_mdrp_timetable() {
    let sc = scenario(
        &[(0, 100.0, 1380.0, 0, 10), (0, 740.0, 100.0, 0, 3)],
        600,
        false,
    );
    let ev = run(&sc, &[(0, &[(0, 0), (1, 0)])]);
    assert!(rejections(&ev).is_empty(), "{:?}", rejections(&ev));
    assert_eq!(picked_at(&ev, 0), Some(10));
    assert_eq!(picked_at(&ev, 1), Some(10));
    assert_eq!(delivered_at(&ev, 1), Some(16));
    assert_eq!(delivered_at(&ev, 0), Some(25));
}

#[test]
fn a_bundle_is_one_restaurant_and_one_at_a_time() {
    let sc = scenario(
        &[
            (0, 100.0, 1380.0, 0, 0),
            (1, 1900.0, 900.0, 0, 0),
            (0, 740.0, 100.0, 1, 1),
        ],
        600,
        false,
    );
    // Minute 0: orders 0 (r1) and 1 (r2) to the courier: order 1 is of another restaurant.
    // Minute 1: order 2 (r1) while the bundle is under way: no assignment update.
    let ev = run(&sc, &[(0, &[(0, 0), (1, 0)]), (1, &[(2, 0)])]);
    assert_eq!(
        rejections(&ev),
        vec![
            (1, RejectReason::OtherRestaurant),
            (2, RejectReason::AgentUnavailable)
        ]
    );
    // With the assignment update, order 2 joins the bundle before the pickup.
    let sc = scenario(
        &[(0, 100.0, 1380.0, 0, 0), (0, 740.0, 100.0, 1, 1)],
        600,
        true,
    );
    let ev = run(&sc, &[(0, &[(0, 0)]), (1, &[(1, 0)])]);
    assert!(rejections(&ev).is_empty(), "{:?}", rejections(&ev));
    assert_eq!(picked_at(&ev, 0), picked_at(&ev, 1));
}

#[test]
fn no_pickup_after_the_shift_and_next_bundle_after_delivery() {
    // Off at minute 5: the pickup would be at 6 (arrival 2 + 4 service).
    let sc = scenario(&[(0, 100.0, 1380.0, 0, 0)], 5, false);
    let ev = run(&sc, &[(0, &[(0, 0)])]);
    assert_eq!(rejections(&ev), vec![(0, RejectReason::PickupAfterShift)]);
    let sc = scenario(
        &[(0, 100.0, 1380.0, 0, 0), (0, 740.0, 100.0, 0, 0)],
        60,
        false,
    );
    // Order 0 is delivered at 6 + 4 + 4 = 14; order 1 offered at 14 is refused (the courier is
    // still serving the drop-off slot), at 15 taken, leaving from order 0's diner.
    let ev = run(&sc, &[(0, &[(0, 0)]), (14, &[(1, 0)]), (15, &[(1, 0)])]);
    assert_eq!(delivered_at(&ev, 0), Some(14));
    assert_eq!(rejections(&ev), vec![(1, RejectReason::AgentUnavailable)]);
    // (100, 1380) -> r1: 4 min, arrival 19, pickup 23, (740, 100): 2 min, arrival 25, drop 29.
    assert_eq!(picked_at(&ev, 1), Some(23));
    assert_eq!(delivered_at(&ev, 1), Some(29));
}

#[test]
fn couriers_sense_the_cells_of_their_straight_legs() {
    let sc = scenario(&[(0, 1380.0, 740.0, 0, 0)], 600, false);
    let ev = run(&sc, &[(0, &[(0, 0)])]);
    let sensed: std::collections::BTreeSet<u32> = ev
        .iter()
        .filter_map(|e| match *e {
            Event::Sensed { cell, .. } => Some(cell),
            _ => None,
        })
        .collect();
    let g = &sc.grid;
    // The leg north-south at x = 100 (column 2) from y = 740 to 100, then the diagonal to
    // (1380, 740): every cell of column 2 between rows 2 and 14 and the diner's cell.
    for row in 2..14 {
        assert!(sensed.contains(&g.cell(2, row).unwrap()), "row {row}");
    }
    assert!(sensed.contains(&g.cell_of_point(1380.0, 740.0).unwrap()));
    assert!(!sensed.contains(&g.cell(20, 2).unwrap()), "off the legs");
}

/// Named points `<prefix>0, <prefix>1, ...`.
fn points(prefix: &str, p: &[(f64, f64)]) -> Vec<MdrpPoint> {
    p.iter()
        .enumerate()
        .map(|(i, &(x, y))| MdrpPoint {
            name: format!("{prefix}{i}"),
            x,
            y,
        })
        .collect()
}

/// A random MDRP scenario: four restaurants, `n_orders` orders, `n_couriers` couriers with random
/// shifts, in a 1.5 km box.
fn chaos_scenario(seed: u64, n_orders: usize, n_couriers: usize, update: bool) -> Scenario {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    let grid = Grid::open(30, 30, 50.0);
    let pt = |r: &mut ChaCha8Rng| (r.random_range(0.0..1500.0), r.random_range(0.0..1500.0));
    let rest: Vec<(f64, f64)> = (0..4).map(|_| pt(&mut r)).collect();
    let cell = |p: (f64, f64)| grid.cell_of_point(p.0, p.1).unwrap();
    let mut raw: Vec<(u32, (f64, f64), u32, u32)> = (0..n_orders)
        .map(|_| {
            let created = r.random_range(0..60);
            (
                r.random_range(0..4),
                pt(&mut r),
                created,
                created + r.random_range(0..15),
            )
        })
        .collect();
    raw.sort_by_key(|o| o.2);
    let starts: Vec<(f64, f64)> = (0..n_couriers).map(|_| pt(&mut r)).collect();
    let couriers: Vec<CourierSpec> = starts
        .iter()
        .enumerate()
        .map(|(i, &p)| {
            let on = r.random_range(0..30);
            CourierSpec {
                id: i as u64,
                on,
                off: on + r.random_range(5..90),
                start: cell(p),
            }
        })
        .collect();
    Scenario {
        name: "mdrp-chaos".into(),
        orders: raw
            .iter()
            .enumerate()
            .map(|(i, &(rs, d, created, ready))| OrderSpec {
                id: i as u64,
                created,
                pickup: cell(rest[rs as usize]),
                dropoff: cell(d),
                deadline: created + 40,
                fee: 10.0,
                ready,
            })
            .collect(),
        mdrp: Some(MdrpRules {
            meters_per_minute: 200.0,
            pickup_service_min: 3,
            dropoff_service_min: 2,
            assignment_update: update,
            target_click_to_door_min: 40.0,
            pay_per_order: 10.0,
            guaranteed_pay_per_hour: 15.0,
            restaurants: points("r", &rest),
            orders: raw
                .iter()
                .enumerate()
                .map(|(i, &(rs, d, _, _))| MdrpOrder {
                    name: format!("o{i}"),
                    restaurant: rs,
                    x: d.0,
                    y: d.1,
                })
                .collect(),
            couriers: points("c", &starts),
        }),
        couriers,
        grid,
        rv_starts: vec![],
        environment: Environment::default(),
    }
}

/// Random (often invalid) assignments.
struct Chaos(ChaCha8Rng);

impl SensingValue for Chaos {}

impl DispatchPolicy for Chaos {
    fn dispatch(&mut self, city: &City, _v: &mut dyn SensingValue) -> Vec<Assignment> {
        let n = city.agents.len() as u32 + 1;
        (0..self.0.random_range(0..6))
            .filter(|_| !city.pending().is_empty())
            .map(|_| Assignment {
                order: city.pending()[self.0.random_range(0..city.pending().len())],
                agent: self.0.random_range(0..n),
            })
            .collect()
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]
    /// Under chaos: orders are conserved, every bundle is of one restaurant, is picked up inside
    /// the courier's shift and not before its food is ready, and a courier starts a bundle only
    /// once the previous one is delivered.
    #[test]
    fn mdrp_rules_hold_under_chaos(seed in 0u64..10_000, n_orders in 0usize..50,
                                   n_couriers in 1usize..5, update in any::<bool>()) {
        let sc = chaos_scenario(seed, n_orders, n_couriers, update);
        let cfg = SimConfig { duration_min: 200, ..Default::default() };
        let mut sim = Simulator::new(&sc, 0, cfg, RewardConfig::default()).unwrap();
        let mut model = Model {
            name: "chaos".into(),
            dispatch: Box::new(Chaos(ChaCha8Rng::seed_from_u64(seed))),
            routing: Box::new(Script(HashMap::new())),
        };
        let rules = sc.mdrp.as_ref().unwrap();
        // Per courier: orders held and not delivered, and whether the bundle was picked up.
        let mut held: Vec<Vec<u32>> = vec![Vec::new(); n_couriers];
        let mut picked = vec![false; n_couriers];
        while !sim.is_done() {
            sim.step(&mut model);
            for e in sim.events() {
                match *e {
                    Event::OrderAssigned { order, agent, .. } => {
                        let a = agent as usize;
                        prop_assert!(!picked[a], "a new order for a courier carrying a bundle");
                        if let Some(&first) = held[a].first() {
                            prop_assert_eq!(rules.orders[first as usize].restaurant,
                                            rules.orders[order as usize].restaurant);
                        }
                        held[a].push(order);
                    }
                    Event::OrderPickedUp { t, order, agent } => {
                        let a = agent as usize;
                        prop_assert!(t <= sc.couriers[a].off, "pickup after the shift");
                        prop_assert!(t >= sim.city().order(order).spec.ready);
                        picked[a] = true;
                    }
                    Event::OrderDelivered { order, agent, at, t, .. } => {
                        prop_assert_eq!(at, t);
                        let a = agent as usize;
                        held[a].retain(|&o| o != order);
                        if held[a].is_empty() {
                            picked[a] = false;
                        }
                    }
                    _ => {}
                }
            }
        }
        let c = sim.order_counts();
        prop_assert_eq!(c.total, c.delivered_on_time + c.delivered_late + c.cancelled + c.pending_at_end);
        prop_assert_eq!(c.total as usize, sc.orders.len());
    }
}
