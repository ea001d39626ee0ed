//! Property tests of the simulator's invariants under an adversarial random policy that proposes
//! invalid assignments and masked moves: order conservation, capacities, robots only on open
//! cells, the sliding sensing memory, and that every bad decision is rejected (never a panic).

use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use urbanhuro_sim::*;

struct Chaos {
    rng: ChaCha8Rng,
}

impl SensingValue for Chaos {}

impl DispatchPolicy for Chaos {
    fn dispatch(&mut self, city: &City, _v: &mut dyn SensingValue) -> Vec<Assignment> {
        let n_orders = city.orders.len() as u32 + 2;
        let n_agents = city.agents.len() as u32 + 2;
        (0..self.rng.random_range(0..6))
            .map(|_| Assignment {
                order: if self.rng.random_bool(0.7) && !city.pending().is_empty() {
                    city.pending()[self.rng.random_range(0..city.pending().len())]
                } else {
                    self.rng.random_range(0..n_orders)
                },
                agent: self.rng.random_range(0..n_agents),
            })
            .collect()
    }
}

impl RoutingPolicy for Chaos {
    fn route(&mut self, _city: &City, movers: &[Mover]) -> Vec<Option<Dir>> {
        let n = movers.len() + usize::from(self.rng.random_bool(0.05));
        (0..n)
            .map(|_| Dir::from_index(self.rng.random_range(0..9)))
            .collect()
    }
}

fn scenario(
    seed: u64,
    w: u32,
    h: u32,
    n_orders: usize,
    n_couriers: usize,
    n_rvs: usize,
) -> Scenario {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    let mut grid = Grid::open(w, h, 50.0);
    let open: Vec<bool> = (0..w * h).map(|_| r.random_bool(0.85)).collect();
    let open_cells: Vec<u32> = (0..w * h).filter(|&c| open[c as usize]).collect();
    grid.rv_open = Some(open);
    let cells = w * h;
    let mut orders: Vec<OrderSpec> = (0..n_orders)
        .map(|i| {
            let created = r.random_range(0..60);
            OrderSpec {
                id: i as u64,
                created,
                pickup: r.random_range(0..cells),
                dropoff: r.random_range(0..cells),
                deadline: created + r.random_range(0..40),
                fee: r.random_range(1.0..10.0),
                ready: created + r.random_range(0..5),
            }
        })
        .collect();
    orders.sort_by_key(|o| (o.created, o.id));
    let couriers = (0..n_couriers)
        .map(|i| {
            let on = r.random_range(0..50);
            CourierSpec {
                id: i as u64,
                on,
                off: on + r.random_range(1..60),
                start: r.random_range(0..cells),
            }
        })
        .collect();
    let rv_starts = (0..n_rvs)
        .map(|_| open_cells[r.random_range(0..open_cells.len())])
        .collect();
    Scenario {
        name: "chaos".into(),
        grid,
        orders,
        couriers,
        rv_starts,
        environment: Environment::default(),
        mdrp: None,
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]
    #[test]
    fn invariants_hold_under_chaos(seed in 0u64..10_000, w in 3u32..14, h in 3u32..14,
                                   n_orders in 0usize..60, n_couriers in 0usize..6, n_rvs in 0usize..6) {
        let sc = scenario(seed, w, h, n_orders, n_couriers, n_rvs);
        let cfg = SimConfig { duration_min: 90, ..Default::default() };
        let mut sim = Simulator::new(&sc, n_rvs, cfg, RewardConfig::default()).unwrap();
        let mut model = Model {
            name: "chaos".into(),
            dispatch: Box::new(Chaos { rng: ChaCha8Rng::seed_from_u64(seed ^ 1) }),
            routing: Box::new(Chaos { rng: ChaCha8Rng::seed_from_u64(seed ^ 2) }),
        };
        let mut last: Vec<Option<u32>> = vec![None; sc.grid.len()];
        let mut delivered = std::collections::BTreeSet::new();
        while !sim.is_done() {
            sim.step(&mut model);
            let city = sim.city();
            for a in 0..city.agents.len() as u32 {
                let ag = city.agent(a);
                prop_assert!(ag.orders.len() as u32 <= city.capacity(ag.kind), "capacity exceeded");
                if ag.kind == AgentKind::Robot {
                    prop_assert!(city.grid.rv_accessible(ag.cell), "robot on a closed cell");
                }
                for &o in &ag.orders {
                    prop_assert_eq!(city.order(o).holder(), Some(a));
                }
            }
            for e in sim.events() {
                match *e {
                    Event::Sensed { t, cell, fresh, .. } => {
                        // The sliding hour of the sensing memory.
                        let expect = last[cell as usize].is_none_or(|l| t - l >= 60);
                        prop_assert_eq!(fresh, expect, "sensing memory wrong at cell {}", cell);
                        last[cell as usize] = Some(t);
                    }
                    Event::OrderDelivered { order, .. } => {
                        prop_assert!(delivered.insert(order), "order delivered twice");
                    }
                    _ => {}
                }
            }
        }
        // Conservation, checked again from the final state.
        let c = sim.order_counts();
        prop_assert_eq!(c.total, c.delivered_on_time + c.delivered_late + c.cancelled + c.pending_at_end);
        prop_assert_eq!(c.total as usize, sc.orders.len());
    }

    #[test]
    fn run_to_end_conserves_orders(seed in 0u64..10_000) {
        let sc = scenario(seed, 8, 8, 40, 3, 3);
        let cfg = SimConfig { duration_min: 120, ..Default::default() };
        let mut sim = Simulator::new(&sc, 3, cfg, RewardConfig::default()).unwrap();
        let mut model = Model {
            name: "chaos".into(),
            dispatch: Box::new(Chaos { rng: ChaCha8Rng::seed_from_u64(seed) }),
            routing: Box::new(Chaos { rng: ChaCha8Rng::seed_from_u64(seed + 1) }),
        };
        let out = run_to_end(&mut sim, &mut model, |_, _| {}).unwrap();
        prop_assert_eq!(out.counts.total, 40);
        prop_assert!(out.metrics.rejected > 0, "the chaos policy always proposes something invalid");
    }
}

#[test]
fn impossible_fleet_is_an_error() {
    let sc = scenario(1, 5, 5, 3, 1, 2);
    let e = Simulator::new(&sc, 5, SimConfig::default(), RewardConfig::default())
        .err()
        .unwrap();
    assert!(e.to_string().contains("5 robots requested"), "{e}");
    let bad = SimConfig {
        rv_capacity: 0,
        ..Default::default()
    };
    let e = Simulator::new(&sc, 1, bad, RewardConfig::default())
        .err()
        .unwrap();
    assert!(e.to_string().contains("sim.rv_capacity"), "{e}");
}
