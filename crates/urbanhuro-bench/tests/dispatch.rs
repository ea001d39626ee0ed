//! The dispatch benchmark: its targets on a small instance, and as ignored tests that print JSON
//! (the CLI calls the same function):
//!   cargo test --release -p urbanhuro-bench --test dispatch -- --ignored --nocapture
//! Sizes from the environment: KSUBMR_BENCH="orders,agents,rvs" (default 2000,6200,4000).

use urbanhuro_bench::dispatch::{bench_dispatch, bench_instance, sweep_top_n};
use urbanhuro_policy::ksubmr::split::solve_split;
use urbanhuro_policy::ksubmr::{solve, KsubmrConfig};

fn sizes() -> (usize, usize, usize) {
    let s = std::env::var("KSUBMR_BENCH").unwrap_or_else(|_| "2000,6200,4000".into());
    let v: Vec<usize> = s
        .split(',')
        .map(|x| x.trim().parse().expect("a number"))
        .collect();
    (v[0], v[1], v[2])
}

#[test]
#[ignore]
fn bench_report() {
    let (o, a, r) = sizes();
    for seed in [1, 2, 3] {
        let rep = bench_dispatch(o, a, r, seed, None, &KsubmrConfig::default());
        println!("{}", serde_json::to_string(&rep).unwrap());
    }
}

#[test]
#[ignore]
fn quality_vs_n() {
    let (o, a, r) = sizes();
    for seed in [1, 2] {
        let pts = sweep_top_n(
            o,
            a,
            r,
            seed,
            &[1, 2, 3, 5, 8, 12],
            &KsubmrConfig::default(),
        );
        for p in pts {
            println!("seed {seed} {}", serde_json::to_string(&p).unwrap());
        }
    }
}

/// Dispatch latency of the `urbanhuro` model in the simulator at the lunch peak of the default
/// synthetic city (the authors' courier counts, 2,192 at 11:00; 4,000 robots): 11:30-12:10, per-slot dispatch time.
#[test]
#[ignore]
fn peak_slot_latency_in_the_simulator() {
    use urbanhuro_data::synthetic::{generate, SyntheticConfig};
    use urbanhuro_policy::{build, ModelKind, PolicyConfig};
    use urbanhuro_sim::{RewardConfig, SimConfig, Simulator};
    let rvs = 4000;
    let supply = urbanhuro_data::supply::CourierSupply::default();
    let scenario =
        generate(&SyntheticConfig::default(), &supply, 50.0, 1, rvs).expect("default city");
    let cfg = SimConfig {
        start_minute: 690,
        duration_min: 40,
        ..Default::default()
    };
    let mut sim = Simulator::new(&scenario, rvs, cfg, RewardConfig::default()).unwrap();
    let mut model = build(ModelKind::Urbanhuro, &PolicyConfig::default(), 1).expect("model builds");
    let mut ms = Vec::new();
    let mut pending = Vec::new();
    while !sim.is_done() {
        let t = sim.step(&mut model);
        let assigned = sim
            .events()
            .iter()
            .filter(|e| matches!(e, urbanhuro_sim::Event::OrderAssigned { .. }))
            .count();
        pending.push(assigned + sim.city().pending().len());
        ms.push(t.dispatch_s * 1e3);
    }
    let mut sorted = ms.clone();
    sorted.sort_by(f64::total_cmp);
    let p = |q: f64| sorted[((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len()) - 1];
    println!(
        "{{\"slots\":{},\"max_orders_in_a_slot\":{},\"dispatch_p50_ms\":{:.3},\"dispatch_p99_ms\":{:.3},\"dispatch_max_ms\":{:.3}}}",
        ms.len(),
        pending.iter().max().unwrap(),
        p(0.5),
        p(0.99),
        sorted[sorted.len() - 1]
    );
}

#[test]
fn bench_meets_its_targets_on_a_small_instance() {
    let r = bench_dispatch(300, 900, 500, 7, Some(2), &KsubmrConfig::default());
    assert_eq!(r.orders, 300);
    assert!(r.candidates > 0);
    assert!(
        r.ratio >= 0.97 && r.ratio <= 1.0 + 1e-9,
        "ratio {}",
        r.ratio
    );
    assert!(r.latency_p99_ms >= r.latency_p50_ms);
}

/// The two-round split of KSubMR (the distributed driver's map and reduce) gives the in-process
/// solve's pairs, objective and statistics on geometric instances.
#[test]
fn split_equals_solve_on_geometric_instances() {
    for seed in 1..=6u64 {
        for (redundancy, cover) in [(true, 1.0), (false, 0.0), (true, 0.0)] {
            let cfg = KsubmrConfig {
                redundancy,
                contention_cover: cover,
                partitions: 1 + (seed as u32 % 5) * 3,
                ..Default::default()
            };
            let inst = bench_instance(300, 400, 250, seed, &cfg);
            inst.check().unwrap();
            let a = solve(&inst, &cfg);
            let b = solve_split(&inst, &cfg);
            assert_eq!(a.pairs, b.pairs, "seed {seed}");
            assert_eq!(a.objective.to_bits(), b.objective.to_bits());
            assert_eq!(a.stats, b.stats);
        }
    }
}
