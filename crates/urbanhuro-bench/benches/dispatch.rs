//! Criterion bench of KSubMR dispatch over instance sizes, against the exact min-cost flow on the
//! same candidate set (instances from `urbanhuro_bench::dispatch::bench_instance`).
//!   cargo bench -p urbanhuro-bench --bench dispatch

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use std::hint::black_box;
use urbanhuro_bench::dispatch::bench_instance;
use urbanhuro_policy::ksubmr::{exact_modular, solve, KsubmrConfig};

fn dispatch(c: &mut Criterion) {
    let cfg = KsubmrConfig::default();
    let modular = KsubmrConfig {
        redundancy: false,
        ..cfg.clone()
    };
    let mut g = c.benchmark_group("dispatch");
    g.sample_size(10);
    for &(orders, agents, rvs) in &[(200, 6200, 4000), (500, 2200, 0), (2000, 6200, 4000)] {
        let inst = bench_instance(orders, agents, rvs, 1, &cfg);
        let id = format!("{orders}x{agents}");
        g.bench_with_input(BenchmarkId::new("ksubmr", &id), &inst, |b, i| {
            b.iter(|| black_box(solve(i, &cfg)))
        });
        g.bench_with_input(BenchmarkId::new("ksubmr_modular", &id), &inst, |b, i| {
            b.iter(|| black_box(solve(i, &modular)))
        });
        g.bench_with_input(BenchmarkId::new("exact", &id), &inst, |b, i| {
            b.iter(|| black_box(exact_modular(i, cfg.lambda)))
        });
    }
    g.finish();
}

criterion_group!(benches, dispatch);
criterion_main!(benches);
