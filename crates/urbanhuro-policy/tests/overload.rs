//! KSubMR when agents are scarce: the rescue of orders already past their deadline and of orders
//! the solve left unassigned (`ksubmr.rescue`) and, under MDRP rules, bundles of one restaurant
//! (`ksubmr.bundle_fill`).

use urbanhuro_policy::ksubmr::config::SensingValueKind;
use urbanhuro_policy::ksubmr::{Ksubmr, KsubmrConfig};
use urbanhuro_policy::routers::shortest::ShortestPath;
use urbanhuro_sim::*;

fn order(id: u64, created: u32, pickup: u32, dropoff: u32, deadline: u32) -> OrderSpec {
    OrderSpec {
        id,
        created,
        pickup,
        dropoff,
        deadline,
        fee: 5.0,
        ready: created,
    }
}

/// The minute-`t` assignments of KSubMR with `cfg` on `sc` (simulated from minute 0).
fn assigned_at(sc: &Scenario, sim_cfg: SimConfig, cfg: KsubmrConfig, t: u32) -> Vec<(u32, u32)> {
    let mut sim = Simulator::new(sc, 0, sim_cfg, RewardConfig::default()).unwrap();
    let mut model = Model {
        name: "ksubmr".into(),
        dispatch: Box::new(Ksubmr::new(cfg)),
        routing: Box::new(ShortestPath),
    };
    let mut out = Vec::new();
    while !sim.is_done() {
        sim.step(&mut model);
        for e in sim.events() {
            if let Event::OrderAssigned {
                t: at,
                order,
                agent,
                ..
            } = *e
            {
                if at == t {
                    out.push((order, agent));
                }
            }
        }
    }
    out
}

/// A `width` x 1 street of 50 m cells with `orders` and one courier on duty from `on` at `start`.
fn street(width: u32, orders: Vec<OrderSpec>, on: u32, start: u32) -> Scenario {
    Scenario {
        name: "street".into(),
        grid: Grid::open(width, 1, 50.0),
        orders,
        couriers: vec![CourierSpec {
            id: 0,
            on,
            off: on + 900,
            start,
        }],
        rv_starts: vec![],
        environment: Environment::default(),
        mdrp: None,
    }
}

/// The minute-`t` assignments on `sc` of KSubMR with `ksubmr.rescue` set to `rescue`.
fn with_rescue(sc: &Scenario, sim_cfg: &SimConfig, rescue: bool, t: u32) -> Vec<(u32, u32)> {
    let cfg = KsubmrConfig {
        rescue,
        ..Default::default()
    };
    assigned_at(sc, sim_cfg.clone(), cfg, t)
}

/// A 200 x 1 street; one courier of capacity 1 at x = 100 comes on duty at minute 10. Order 0
/// (created at 0, due at 5) is already late and unassigned then; order 1 (created at 9, due at
/// 200) can be served on time. Without the rescue, the slot objective gives the one courier to
/// the on-time order; with it (the default), the late order goes first.
#[test]
fn an_order_past_its_deadline_is_served_before_fresher_ones() {
    let sc = street(
        200,
        vec![order(0, 0, 101, 110, 5), order(1, 9, 102, 111, 200)],
        10,
        100,
    );
    let sim_cfg = SimConfig {
        duration_min: 12,
        courier_capacity: 1,
        ..Default::default()
    };
    assert_eq!(with_rescue(&sc, &sim_cfg, true, 10), vec![(0, 0)]);
    assert_eq!(with_rescue(&sc, &sim_cfg, false, 10), vec![(1, 0)]);
}

/// A 2,000 x 1 street; one courier at x = 0 and one order from x = 1,500 (75 km away, beyond
/// `ksubmr.max_candidate_minutes`), due in ten hours. The solve has no candidate for it; the
/// rescue's second step gives it to the free courier at once, and without the rescue it waits.
#[test]
fn an_order_out_of_every_candidates_reach_goes_to_a_free_agent() {
    let sc = street(2000, vec![order(0, 0, 1500, 1510, 600)], 0, 0);
    let sim_cfg = SimConfig {
        duration_min: 2,
        ..Default::default()
    };
    assert_eq!(with_rescue(&sc, &sim_cfg, true, 0), vec![(0, 0)]);
    assert_eq!(with_rescue(&sc, &sim_cfg, false, 0), vec![]);
}

/// MDRP rules: two orders of one restaurant placed in the same minute and one courier beside it.
/// The bundle fill gives both to the courier in that slot (one bundle); without it KSubMR gives
/// the courier one of them.
#[test]
fn orders_of_one_restaurant_are_bundled_under_mdrp_rules() {
    let grid = Grid::open(40, 40, 50.0);
    let cell = |x: f64, y: f64| grid.cell_of_point(x, y).unwrap();
    let (rx, ry) = (500.0, 500.0);
    let diners = [(900.0, 500.0), (950.0, 600.0)];
    let sc = Scenario {
        name: "bundle".into(),
        orders: diners
            .iter()
            .enumerate()
            .map(|(i, &(x, y))| order(i as u64, 0, cell(rx, ry), cell(x, y), 40))
            .collect(),
        couriers: vec![CourierSpec {
            id: 0,
            on: 0,
            off: 600,
            start: cell(520.0, 500.0),
        }],
        mdrp: Some(MdrpRules {
            restaurants: vec![MdrpPoint {
                name: "r1".into(),
                x: rx,
                y: ry,
            }],
            orders: diners
                .iter()
                .enumerate()
                .map(|(i, &(x, y))| MdrpOrder {
                    name: format!("o{}", i + 1),
                    restaurant: 0,
                    x,
                    y,
                })
                .collect(),
            couriers: vec![MdrpPoint {
                name: "c1".into(),
                x: 520.0,
                y: 500.0,
            }],
            ..MdrpRules::benchmark(320.0)
        }),
        grid,
        rv_starts: vec![],
        environment: Environment::default(),
    };
    let sim_cfg = SimConfig {
        duration_min: 3,
        ..Default::default()
    };
    // The spec's (gross) sensing values: the redundancy penalty on two nearby assignments of
    // large sensing value keeps the second order out of the courier's bundle unless the bundle
    // fill adds it.
    let gross = |bundle_fill: bool| KsubmrConfig {
        sensing_value: SensingValueKind::Gross,
        bundle_fill,
        ..Default::default()
    };
    let with = assigned_at(&sc, sim_cfg.clone(), gross(true), 0);
    assert_eq!(with, vec![(0, 0), (1, 0)]);
    let without = assigned_at(&sc, sim_cfg.clone(), gross(false), 0);
    assert_eq!(without.len(), 1, "{without:?}");
    // The net values (the default) do not pay for a second route, so the bundle forms anyway.
    let net = assigned_at(&sc, sim_cfg, KsubmrConfig::default(), 0);
    assert_eq!(net, vec![(0, 0), (1, 0)]);
}

/// Records the `v_s` of every pair KSubMR's `build_instance` makes in the first slot with
/// pending orders, as (agent, v_s).
struct Probe {
    cfg: KsubmrConfig,
    pairs: std::sync::Arc<std::sync::Mutex<Vec<(u32, f64)>>>,
}

impl DispatchPolicy for Probe {
    fn dispatch(&mut self, city: &City, v: &mut dyn SensingValue) -> Vec<Assignment> {
        let mut pairs = self.pairs.lock().unwrap();
        if pairs.is_empty() && !city.pending().is_empty() {
            let ci = urbanhuro_policy::ksubmr::candidates::build_instance(city, v, &self.cfg);
            pairs.extend(
                ci.inst
                    .pairs
                    .iter()
                    .map(|p| (ci.agents[p.agent as usize], p.v_s)),
            );
        }
        Vec::new()
    }
}

/// The `v_s` of each candidate (agent, value) of the one order of a 200 x 1 street, all cells
/// unsensed: couriers at x = 95 (near, agent 0) and x = 60 (far, agent 1), the order from
/// x = 100 to x = 110, due in two hours.
fn street_values(cfg: KsubmrConfig) -> Vec<(u32, f64)> {
    let courier = |id: u64, start: u32| CourierSpec {
        id,
        on: 0,
        off: 600,
        start,
    };
    let sc = Scenario {
        name: "street".into(),
        grid: Grid::open(200, 1, 50.0),
        orders: vec![order(0, 0, 100, 110, 120)],
        couriers: vec![courier(0, 95), courier(1, 60)],
        rv_starts: vec![],
        environment: Environment::default(),
        mdrp: None,
    };
    let sim_cfg = SimConfig {
        duration_min: 2,
        ..Default::default()
    };
    let mut sim = Simulator::new(&sc, 0, sim_cfg, RewardConfig::default()).unwrap();
    let pairs = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
    let mut model = Model {
        name: "probe".into(),
        dispatch: Box::new(Probe {
            cfg,
            pairs: pairs.clone(),
        }),
        routing: Box::new(ShortestPath),
    };
    sim.step(&mut model);
    let mut out = pairs.lock().unwrap().clone();
    out.sort_by_key(|p| p.0);
    out
}

/// The spec's value pays a farther courier for its longer route (the far courier's route
/// crosses 50 unsensed cells, the near one's 15); the net value (the default) counts only
/// sensing beyond what a route of that length senses on average, never below 0, and sensing
/// may spend only slack beyond `sensing_slack_min`.
#[test]
fn the_net_sensing_value_does_not_pay_for_a_longer_route() {
    let gross = street_values(KsubmrConfig {
        sensing_value: SensingValueKind::Gross,
        sensing_slack_min: 0.0,
        ..Default::default()
    });
    assert_eq!(gross, vec![(0, 15.0), (1, 50.0)]);
    let net = street_values(KsubmrConfig {
        sensing_slack_min: 0.0,
        ..Default::default()
    });
    assert_eq!(net.len(), 2);
    assert!(net.iter().all(|&(_, v)| v == 0.0), "{net:?}");
    // Both routes are all unsensed, so each is worth what an average route of its length is.
    // With slack scaling (the default) the values can only shrink.
    let scaled = street_values(KsubmrConfig {
        sensing_value: SensingValueKind::Gross,
        sensing_slack_min: 1_000.0,
        ..Default::default()
    });
    assert!(scaled[0].1 > 0.0 && scaled[0].1 < 15.0 && scaled[1].1 < 50.0);
    assert!(
        scaled[1].1 / 50.0 < scaled[0].1 / 15.0,
        "the far courier has less slack"
    );
}
