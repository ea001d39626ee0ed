//! The dispatch benchmark as an ignored test that prints JSON (the CLI calls the same function):
//!   cargo test -p urbanhuro-policy --test ksubmr_bench -- --ignored --nocapture
//! Sizes from the environment: KSUBMR_BENCH="orders,agents,rvs" (default 2000,6200,4000).

use urbanhuro_policy::ksubmr::{bench_dispatch, sweep_top_n, KsubmrConfig};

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
