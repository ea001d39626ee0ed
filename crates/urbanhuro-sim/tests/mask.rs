//! The robot move mask judges the whole plan of a robot's held orders (model-spec section 2):
//! a robot whose router wanders at random among the allowed moves still delivers every order
//! that its plan could deliver on time.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use urbanhuro_sim::*;

mod support;
use support::{deliveries, last_delivery, simulator, AllToAgentZero, Stay};

/// Picks uniformly among the allowed moves and staying put.
struct Wander(ChaCha8Rng);

impl SensingValue for Wander {}

impl RoutingPolicy for Wander {
    fn route(&mut self, _city: &City, movers: &[Mover]) -> Vec<Option<Dir>> {
        movers
            .iter()
            .map(|m| {
                let allowed: Vec<Dir> =
                    Dir::ALL.into_iter().filter(|d| m.mask[d.index()]).collect();
                let k = self.0.random_range(0..=allowed.len());
                allowed.get(k).copied()
            })
            .collect()
    }
}

/// Every order to the robot, moves at random inside the mask (stream `seed`).
fn wander(seed: u64) -> Model {
    Model {
        name: "wander".into(),
        dispatch: Box::new(AllToAgentZero),
        routing: Box::new(Wander(ChaCha8Rng::seed_from_u64(seed))),
    }
}

/// A 40 x 1 street, the robot at x = 20, two orders picked up at x = 21: the first (earlier
/// deadline, lots of slack on its own) goes to x = 0, the second to x = 39. The plan (pick both,
/// west end, east end) ends about 21 minutes in; the second deadline is 26. Judging each order
/// alone lets the robot spend the first order's slack, after which the second cannot be on time.
fn street() -> Scenario {
    let grid = Grid::open(40, 1, 50.0);
    let order = |id: u64, dropoff: u32, deadline: u32| OrderSpec {
        id,
        created: 0,
        pickup: 21,
        dropoff,
        deadline,
        fee: 5.0,
        ready: 0,
    };
    Scenario {
        name: "street".into(),
        grid,
        orders: vec![order(0, 0, 25), order(1, 39, 26)],
        couriers: vec![],
        rv_starts: vec![20],
        environment: Environment::default(),
        mdrp: None,
    }
}

#[test]
fn wandering_robot_keeps_every_plan_deadline() {
    let sc = street();
    for seed in 0..32u64 {
        let mut sim = simulator(&sc, 1, 60);
        let mut model = wander(seed);
        let out = run_to_end(&mut sim, &mut model, |_, _| {}).unwrap();
        assert_eq!(out.counts.total, 2);
        assert_eq!(
            out.counts.delivered_on_time, 2,
            "seed {seed}: {:?}",
            out.counts
        );
    }
}

/// The street with one order that cannot be on time: picked up at x = 21 for x = 39 (18 cells,
/// about 9 minutes with both services) by minute 3.
fn hopeless() -> Scenario {
    let mut sc = street();
    sc.orders = vec![OrderSpec {
        id: 0,
        created: 0,
        pickup: 21,
        dropoff: 39,
        deadline: 3,
        fee: 5.0,
        ready: 0,
    }];
    sc
}

/// An order that can no longer be on time leaves no slack: the robot takes the shortest path
/// (pick up at x = 21, 18 cells east, about 9 minutes with both services) instead of wandering.
#[test]
fn hopeless_order_is_delivered_by_the_shortest_path() {
    let sc = hopeless();
    for seed in 0..16u64 {
        let mut sim = simulator(&sc, 1, 60);
        let mut model = wander(seed);
        let at = last_delivery(&mut sim, &mut model)
            .unwrap_or_else(|| panic!("seed {seed}: never delivered"));
        assert!(at <= 12, "seed {seed}: delivered at minute {at}");
    }
}

/// `City::plan_slack_with` walks the whole plan with the new order added: alone, it is the new
/// order's own slack; beside a held order with a later deadline and the other way along the
/// street, the new order is served first (earliest deadline) and the held order loses slack.
#[test]
fn plan_slack_with_judges_the_whole_plan() {
    let mut sc = street();
    sc.orders = vec![
        OrderSpec {
            id: 0,
            created: 0,
            pickup: 21,
            dropoff: 39,
            deadline: 40,
            fee: 5.0,
            ready: 0,
        },
        OrderSpec {
            id: 1,
            created: 5,
            pickup: 21,
            dropoff: 0,
            deadline: 30,
            fee: 5.0,
            ready: 5,
        },
    ];
    // Idle robot: the new order's own slack.
    let sim = simulator(&sc, 1, 60);
    let city = sim.city();
    let alone = 40.0
        - (city.now as f64
            + city.estimated_delivery_min(0, 0)
            + city.cfg.dropoff_service_min as f64);
    assert!((city.plan_slack_with(0, &[0]) - alone).abs() < 1e-9);
    // Holding order 0, order 1 not yet created: its addition costs order 0 the detour west.
    let mut sim = simulator(&sc, 1, 60);
    let mut model = Model {
        name: "all-to-robot".into(),
        dispatch: Box::new(support::AllToAgentZero),
        routing: Box::new(Stay),
    };
    sim.step(&mut model);
    let city = sim.city();
    assert_eq!(city.agent(0).orders, vec![0]);
    let held_alone = 40.0 - (city.now as f64 + city.finish_plan(0).1);
    let with_new = city.plan_slack_with(0, &[1]);
    assert!(
        with_new < held_alone - 10.0,
        "slack {with_new} with the new order, {held_alone} without"
    );
}

/// Per seed, the least minutes to spare at handover (deadline minus handover minute) over the
/// street's orders, for a wandering robot under mask margin `margin`.
fn least_spare(margin: f64, seeds: std::ops::Range<u64>) -> Vec<i64> {
    let sc = street();
    seeds
        .map(|seed| {
            let cfg = SimConfig {
                duration_min: 60,
                rv_mask_margin_min: margin,
                ..Default::default()
            };
            let mut sim = Simulator::new(&sc, 1, cfg, RewardConfig::default()).unwrap();
            let done = deliveries(&mut sim, &mut wander(seed));
            assert_eq!(done.len(), 2, "seed {seed}");
            done.iter()
                .map(|&(order, at)| sc.orders[order as usize].deadline as i64 - at as i64)
                .min()
                .unwrap()
        })
        .collect()
}

/// `sim.rv_mask_margin_min` keeps minutes in hand: with a 3-minute margin a wandering robot hands
/// every order over at least 2 minutes early (the plan walk is exact to the cell; handovers land
/// in whole slots, so up to a minute of the margin can go), while the plain mask lets it spend
/// more of the slack.
#[test]
fn mask_margin_keeps_minutes_in_hand() {
    let with = least_spare(3.0, 0..16);
    let without = least_spare(0.0, 0..16);
    assert!(with.iter().all(|&s| s >= 2), "spare minutes {with:?}");
    assert!(without.iter().any(|&s| s < 2), "spare minutes {without:?}");
}

/// Each assignment says whether the holder's plan already hands the order over after its
/// deadline (`expected_late`), and the run's metrics count the overdue orders given out so: the
/// street's two orders are on time by the plan; the hopeless one (deadline 3, about 9 minutes
/// of work) is given out late, becomes overdue in the robot's hands and is counted as such.
#[test]
fn assignments_say_whether_the_plan_is_already_late() {
    let flags = |sc: &Scenario| {
        let mut sim = simulator(sc, 1, 60);
        let mut model = wander(0);
        let mut out = Vec::new();
        let mut metrics = MetricsCollector::for_city(sim.city());
        while !sim.is_done() {
            sim.step(&mut model);
            metrics.observe(sim.events());
            for e in sim.events() {
                if let Event::OrderAssigned {
                    order,
                    expected_late,
                    ..
                } = *e
                {
                    out.push((order, expected_late));
                }
            }
        }
        (out, metrics.run().clone())
    };
    let (on_time, m) = flags(&street());
    assert_eq!(on_time, vec![(0, false), (1, false)]);
    assert_eq!((m.assigned_late, m.overdue_by_rvs_assigned_late), (0, 0));

    let sc = hopeless();
    let (late, m) = flags(&sc);
    assert_eq!(late, vec![(0, true)]);
    assert_eq!(
        (
            m.assigned_late,
            m.overdue_by_rvs,
            m.overdue_by_rvs_assigned_late
        ),
        (1, 1, 1)
    );
    assert_eq!(m.overdue_by_couriers_assigned_late, 0);
}
