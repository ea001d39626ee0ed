//! KSubMR on random instances: feasibility, determinism (input order, thread count), the bound of
//! the threshold loop, agreement with brute force and with the exact min-cost flow.

use proptest::prelude::*;
use urbanhuro_policy::ksubmr::{
    exact_modular, solve, InstOrder, Instance, KernelShape, KsubmrConfig, Objective, Pair, Solution,
};

/// A random instance: `n` orders within 3 km, `m` agents with capacity 0-3, random candidate
/// subsets, `r_d` in [0, 10] and `v_s` in [-2, 20] (DSRQN values may be negative).
fn instance(max_orders: usize, max_agents: usize) -> impl Strategy<Value = Instance> {
    (1..=max_orders, 1..=max_agents).prop_flat_map(|(n, m)| {
        let orders = prop::collection::vec(
            (
                0.0..3000.0f64,
                0.0..3000.0f64,
                0.0..3000.0f64,
                0.0..3000.0f64,
            ),
            n,
        );
        let caps = prop::collection::vec(0u32..=3, m);
        let cand = prop::collection::vec(
            prop::collection::vec((any::<bool>(), 0.0..10.0f64, -2.0..20.0f64), m),
            n,
        );
        (orders, caps, cand).prop_map(|(orders, capacity, cand)| {
            let orders: Vec<InstOrder> = orders
                .into_iter()
                .enumerate()
                .map(|(i, (a, b, c, d))| InstOrder {
                    key: (i as u64).wrapping_mul(7919) + 3,
                    pickup: [a, b],
                    dropoff: [c, d],
                })
                .collect();
            let mut pairs = Vec::new();
            for (o, row) in cand.into_iter().enumerate() {
                for (a, (keep, r_d, v_s)) in row.into_iter().enumerate() {
                    if keep {
                        pairs.push(Pair {
                            order: o as u32,
                            agent: a as u32,
                            r_d,
                            v_s,
                        });
                    }
                }
            }
            Instance {
                orders,
                capacity,
                pairs,
            }
        })
    })
}

fn configs() -> impl Strategy<Value = KsubmrConfig> {
    (
        1u32..=4,
        1u32..=3,
        any::<bool>(),
        any::<bool>(),
        any::<bool>(),
        0.05..0.5f64,
    )
        .prop_map(|(m, n, redundancy, fix, gauss, eps)| KsubmrConfig {
            partitions: m,
            top_n: n,
            max_top_n: n + 3,
            contention_cover: if fix { 1.0 } else { 0.0 },
            fill_pass: fix,
            safeguard: fix,
            redundancy,
            epsilon: eps,
            kernel: if gauss {
                KernelShape::Gaussian
            } else {
                KernelShape::Exponential
            },
            cutoff_sigmas: 2.0,
            ..Default::default()
        })
}

/// The solution as `(order key, agent)`, sorted.
fn keyed(inst: &Instance, s: &Solution) -> Vec<(u64, u32)> {
    let mut v: Vec<(u64, u32)> = s
        .pairs
        .iter()
        .map(|&p| {
            (
                inst.orders[inst.pairs[p].order as usize].key,
                inst.pairs[p].agent,
            )
        })
        .collect();
    v.sort_unstable();
    v
}

fn check_feasible(inst: &Instance, s: &Solution) {
    let mut order_used = vec![false; inst.orders.len()];
    let mut load = vec![0u32; inst.capacity.len()];
    for &p in &s.pairs {
        let q = &inst.pairs[p];
        assert!(
            !order_used[q.order as usize],
            "order {} assigned twice",
            q.order
        );
        order_used[q.order as usize] = true;
        load[q.agent as usize] += 1;
    }
    for (a, (&l, &c)) in load.iter().zip(&inst.capacity).enumerate() {
        assert!(l <= c, "agent {a} takes {l} > spare capacity {c}");
    }
}

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
}

/// Best objective over every feasible assignment (tiny instances only).
fn brute_force(inst: &Instance, obj: &Objective) -> f64 {
    let mut by_order: Vec<Vec<usize>> = vec![Vec::new(); inst.orders.len()];
    for (p, q) in inst.pairs.iter().enumerate() {
        by_order[q.order as usize].push(p);
    }
    fn rec(
        o: usize,
        inst: &Instance,
        obj: &Objective,
        by_order: &[Vec<usize>],
        load: &mut Vec<u32>,
        chosen: &mut Vec<usize>,
        best: &mut f64,
    ) {
        if o == by_order.len() {
            *best = best.max(obj.evaluate(inst, chosen));
            return;
        }
        rec(o + 1, inst, obj, by_order, load, chosen, best);
        for &p in &by_order[o] {
            let a = inst.pairs[p].agent as usize;
            if load[a] < inst.capacity[a] {
                load[a] += 1;
                chosen.push(p);
                rec(o + 1, inst, obj, by_order, load, chosen, best);
                chosen.pop();
                load[a] -= 1;
            }
        }
    }
    let mut best = 0.0f64;
    rec(
        0,
        inst,
        obj,
        &by_order,
        &mut vec![0; inst.capacity.len()],
        &mut Vec::new(),
        &mut best,
    );
    best
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(96))]

    #[test]
    fn feasible_and_objective_is_exact(inst in instance(40, 12), cfg in configs()) {
        let s = solve(&inst, &cfg);
        check_feasible(&inst, &s);
        let scratch = Objective::from_config(&cfg).evaluate(&inst, &s.pairs);
        prop_assert!((scratch - s.objective).abs() <= 1e-9 * (1.0 + scratch.abs()),
            "reported {} vs from scratch {}", s.objective, scratch);
        let bound = cfg.threshold_rounds();
        prop_assert!(s.stats.reduce.rounds <= bound && s.stats.fill.rounds <= bound);
    }

    #[test]
    fn independent_of_input_order_and_threads(
        inst in instance(40, 12),
        cfg in configs(),
        seed in any::<u64>(),
    ) {
        let base = pool(1).install(|| solve(&inst, &cfg));
        let two = pool(2).install(|| solve(&inst, &cfg));
        prop_assert_eq!(&base, &two);
        // Permute the orders and the pairs.
        let n = inst.orders.len();
        let mut perm: Vec<usize> = (0..n).collect();
        let mut x = seed | 1;
        for i in (1..n).rev() {
            x ^= x << 13; x ^= x >> 7; x ^= x << 17;
            perm.swap(i, (x % (i as u64 + 1)) as usize);
        }
        let mut inv = vec![0u32; n];
        for (new, &old) in perm.iter().enumerate() {
            inv[old] = new as u32;
        }
        let mut shuffled = Instance {
            orders: perm.iter().map(|&old| inst.orders[old]).collect(),
            capacity: inst.capacity.clone(),
            pairs: inst.pairs.iter().map(|p| Pair { order: inv[p.order as usize], ..*p }).collect(),
        };
        shuffled.pairs.reverse();
        let other = pool(2).install(|| solve(&shuffled, &cfg));
        prop_assert_eq!(keyed(&inst, &base), keyed(&shuffled, &other));
        prop_assert_eq!(base.objective.to_bits(), other.objective.to_bits());
    }

    #[test]
    fn tiny_instances_against_brute_force(inst in instance(5, 3), cfg in configs()) {
        let obj = Objective::from_config(&cfg);
        let best = brute_force(&inst, &obj);
        let s = solve(&inst, &cfg);
        prop_assert!(s.objective <= best + 1e-9, "{} > optimum {}", s.objective, best);
        // The exact solver is optimal for the modular objective.
        let modular = Objective::modular(cfg.lambda);
        let opt = brute_force(&inst, &modular);
        let ex = exact_modular(&inst, cfg.lambda);
        prop_assert!((ex.objective - opt).abs() <= 0.01 * inst.orders.len() as f64 + 1e-9,
            "exact {} vs brute force {}", ex.objective, opt);
        // Greedy with capacities and the fill pass stays within a constant factor on the modular case.
        if !cfg.redundancy && cfg.fill_pass {
            prop_assert!(s.objective >= 0.4 * opt - 1e-9, "{} vs optimum {}", s.objective, opt);
        }
    }
}

#[test]
fn exact_matches_brute_force_on_a_contended_example() {
    // Two orders, one agent of capacity 1 that both prefer; the second has an alternative.
    let o = |key| InstOrder {
        key,
        pickup: [0.0, 0.0],
        dropoff: [100.0, 0.0],
    };
    let inst = Instance {
        orders: vec![o(1), o(2)],
        capacity: vec![1, 1],
        pairs: vec![
            Pair {
                order: 0,
                agent: 0,
                r_d: 10.0,
                v_s: 0.0,
            },
            Pair {
                order: 1,
                agent: 0,
                r_d: 9.9,
                v_s: 0.0,
            },
            Pair {
                order: 0,
                agent: 1,
                r_d: 2.0,
                v_s: 0.0,
            },
            Pair {
                order: 1,
                agent: 1,
                r_d: 9.8,
                v_s: 0.0,
            },
        ],
    };
    let ex = exact_modular(&inst, 1.0);
    assert!((ex.objective - 19.8).abs() < 1e-9);
    assert_eq!(ex.pairs, vec![0, 3]);
}
