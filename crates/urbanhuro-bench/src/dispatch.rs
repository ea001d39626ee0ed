//! The dispatch benchmark (paper Sec. III-B.2, KSubMR against the exact reference): a geometric instance like a peak slot of the default
//! synthetic scenario, solved by KSubMR and by the exact min-cost flow on the same candidate set.
//!
//! The instance is built directly as plain arrays ([`Instance`]), without a `City`: the benchmark
//! measures the matching, which is what KSubMR and the exact solver do differently; candidate
//! search and scoring are the same for both and are timed separately (`build_ms`). Geometry, in a
//! 20 km x 20 km box like the default scenario: 40 hot spots around the centre (sd 3.5 km); pickups
//! within 400 m (sd) of a hot spot; drop-offs 0.5-4 km away in a uniform direction; couriers around
//! the hot spots (sd 1.5 km) holding 0-2 orders (busy for 5-12 min per order held); robots uniform
//! over the box holding 0-1 order. Travel: straight line x 1.08 at 300 (couriers) / 200 (robots)
//! m/min. `r_d` is Eq. (1) (fee 4-9, deadline 30-50 min after creation, beta = 0.98) at the
//! estimated handover after the agent's current orders, with 2-minute services; `v_s` is the
//! route length in 50 m cells times an unsensed fraction that is low near hot spots (where couriers
//! sense) and high far away — the shape of the direct-route value. Candidates: the `K` nearest
//! agents with spare capacity by travel time within `max_candidate_minutes` (a bucket grid).
//!
//! Deterministic for a seed (ChaCha8); timings are wall-clock medians over repetitions.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::time::Instant;
use urbanhuro_policy::ksubmr::{
    exact_modular, solve, InstOrder, Instance, KsubmrConfig, Objective, Pair,
};

/// What [`bench_dispatch`] measured.
#[derive(Clone, Debug, Serialize)]
pub struct BenchReport {
    /// Pending orders.
    pub orders: usize,
    /// Agents (couriers + robots).
    pub agents: usize,
    /// Robots among the agents.
    pub rvs: usize,
    /// Seed of the instance.
    pub seed: u64,
    /// Rayon threads used.
    pub threads: usize,
    /// Candidate pairs (the same set for KSubMR and the exact solver).
    pub candidates: usize,
    /// Milliseconds to build the instance (candidate search and scoring).
    pub build_ms: f64,
    /// KSubMR on the modular objective (redundancy off), median milliseconds.
    pub ksubmr_ms: f64,
    /// Exact min-cost flow, median milliseconds.
    pub exact_ms: f64,
    /// KSubMR's modular objective `sum r_d + lambda sum v_s`.
    pub ksubmr_objective: f64,
    /// The exact optimum of the modular objective.
    pub exact_objective: f64,
    /// `ksubmr_objective / exact_objective`.
    pub ratio: f64,
    /// Orders KSubMR assigned (modular run).
    pub ksubmr_matched: usize,
    /// Orders the exact solution assigned.
    pub exact_matched: usize,
    /// KSubMR with the configured objective (redundancy as configured), median milliseconds.
    pub full_ms: f64,
    /// Its objective value under the configured objective.
    pub full_objective: f64,
    /// Latency of the configured KSubMR over `reps` runs: median, milliseconds.
    pub latency_p50_ms: f64,
    /// Latency of the configured KSubMR over `reps` runs: 99th percentile (nearest rank).
    pub latency_p99_ms: f64,
    /// Repetitions of the KSubMR runs.
    pub reps: usize,
    /// The configuration used.
    pub config: KsubmrConfig,
}

/// One row of the quality-against-N sweep.
#[derive(Clone, Debug, Serialize)]
pub struct TopNPoint {
    /// `N`.
    pub top_n: u32,
    /// Plain Top-N (no contention fix, no fill pass, no safeguard): ratio to the exact optimum.
    pub plain_ratio: f64,
    /// Orders the plain variant assigned.
    pub plain_matched: usize,
    /// With the contention fix as configured: ratio to the exact optimum.
    pub fixed_ratio: f64,
    /// Orders the fixed variant assigned.
    pub fixed_matched: usize,
    /// Median milliseconds of the fixed variant.
    pub fixed_ms: f64,
}

const BOX_M: f64 = 20_000.0;
const DETOUR: f64 = 1.08;

/// Builds the benchmark instance (see the module doc).
pub fn bench_instance(
    orders: usize,
    agents: usize,
    rvs: usize,
    seed: u64,
    cfg: &KsubmrConfig,
) -> Instance {
    let rvs = rvs.min(agents);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let normal = |rng: &mut ChaCha8Rng| {
        let u1: f64 = rng.random::<f64>().max(1e-300);
        let u2: f64 = rng.random();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    };
    let clamp = |x: f64| x.clamp(0.0, BOX_M - 1.0);
    let hot: Vec<[f64; 2]> = (0..40)
        .map(|_| {
            [
                clamp(BOX_M / 2.0 + 3500.0 * normal(&mut rng)),
                clamp(BOX_M / 2.0 + 3500.0 * normal(&mut rng)),
            ]
        })
        .collect();
    let unsensed = |p: [f64; 2]| {
        let d2 = hot
            .iter()
            .map(|h| (h[0] - p[0]).powi(2) + (h[1] - p[1]).powi(2))
            .fold(f64::MAX, f64::min);
        1.0 - 0.9 * (-d2 / (2.0 * 2000.0f64.powi(2))).exp()
    };
    // Orders: (pickup, dropoff, age, deadline offset, ready offset, fee).
    let mut inst_orders = Vec::with_capacity(orders);
    let mut meta = Vec::with_capacity(orders);
    for i in 0..orders {
        let h = hot[rng.random_range(0..hot.len())];
        let p = [
            clamp(h[0] + 400.0 * normal(&mut rng)),
            clamp(h[1] + 400.0 * normal(&mut rng)),
        ];
        let ang = rng.random::<f64>() * std::f64::consts::TAU;
        let dist = rng.random_range(500.0..4000.0);
        let q = [
            clamp(p[0] + dist * ang.cos()),
            clamp(p[1] + dist * ang.sin()),
        ];
        let age: f64 = rng.random_range(0.0..5.0);
        let deadline = rng.random_range(30.0..50.0) - age; // minutes from now
        let ready = (rng.random_range(5.0..15.0) - age).max(0.0);
        let fee = rng.random_range(4.0..9.0);
        inst_orders.push(InstOrder {
            key: 1_000_003 * i as u64 + 17,
            pickup: p,
            dropoff: q,
        });
        meta.push((deadline, ready, fee));
    }
    // Agents: (position, speed m/min, busy minutes, spare capacity).
    let mut ag = Vec::with_capacity(agents);
    for i in 0..agents {
        if i < agents - rvs {
            let h = hot[rng.random_range(0..hot.len())];
            let p = [
                clamp(h[0] + 1500.0 * normal(&mut rng)),
                clamp(h[1] + 1500.0 * normal(&mut rng)),
            ];
            let u: f64 = rng.random();
            let held = if u < 0.5 {
                0
            } else if u < 0.8 {
                1
            } else {
                2
            };
            let busy = (0..held).map(|_| rng.random_range(5.0..12.0)).sum::<f64>();
            ag.push((p, 300.0, busy, 3 - held));
        } else {
            let p = [rng.random::<f64>() * BOX_M, rng.random::<f64>() * BOX_M];
            let held = (rng.random::<f64>() < 0.2) as u32;
            let busy = held as f64 * rng.random_range(8.0..20.0);
            ag.push((p, 200.0, busy, 2 - held));
        }
    }
    // Bucket grid of agents with spare capacity.
    const B: f64 = 500.0;
    let nb = (BOX_M / B).ceil() as i64;
    let mut buckets: Vec<Vec<u32>> = vec![Vec::new(); (nb * nb) as usize];
    for (a, x) in ag.iter().enumerate() {
        if x.3 > 0 {
            let bx = ((x.0[0] / B) as i64).clamp(0, nb - 1);
            let by = ((x.0[1] / B) as i64).clamp(0, nb - 1);
            buckets[(by * nb + bx) as usize].push(a as u32);
        }
    }
    let dist = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).hypot(a[1] - b[1]) * DETOUR;
    let k = cfg.candidates as usize;
    let mut pairs = Vec::with_capacity(orders * k);
    let mut found: Vec<(f64, u32)> = Vec::new();
    for (i, o) in inst_orders.iter().enumerate() {
        found.clear();
        let bx = ((o.pickup[0] / B) as i64).clamp(0, nb - 1);
        let by = ((o.pickup[1] / B) as i64).clamp(0, nb - 1);
        for r in 0..=nb {
            let lower = ((r - 1).max(0) as f64 * B) / 300.0;
            if lower > cfg.max_candidate_minutes || (found.len() >= k && lower > found[k - 1].0) {
                break;
            }
            for y in (by - r).max(0)..=(by + r).min(nb - 1) {
                for x in (bx - r).max(0)..=(bx + r).min(nb - 1) {
                    if (x - bx).abs() != r && (y - by).abs() != r {
                        continue;
                    }
                    for &a in &buckets[(y * nb + x) as usize] {
                        let m = dist(ag[a as usize].0, o.pickup) / ag[a as usize].1;
                        if m <= cfg.max_candidate_minutes {
                            found.push((m, a));
                        }
                    }
                }
            }
            found.sort_by(|p, q| p.0.total_cmp(&q.0).then(p.1.cmp(&q.1)));
            found.truncate(k);
        }
        let (deadline, ready, fee) = meta[i];
        let leg = dist(o.pickup, o.dropoff);
        for &(m, a) in &found {
            let (pos, speed, busy, _) = ag[a as usize];
            let t = (busy + m).max(ready) + 2.0 + leg / speed + 2.0;
            let delay = (t - deadline).max(0.0);
            let r_d = fee * 0.98f64.powf(delay);
            let cells = (dist(pos, o.pickup) + leg) / 50.0;
            let u = (unsensed(pos) + unsensed(o.pickup) + unsensed(o.dropoff)) / 3.0;
            pairs.push(Pair {
                order: i as u32,
                agent: a,
                r_d,
                v_s: cells * u,
            });
        }
    }
    Instance {
        orders: inst_orders,
        capacity: ag.iter().map(|x| x.3).collect(),
        pairs,
    }
}

fn median(xs: &mut [f64]) -> f64 {
    xs.sort_by(f64::total_cmp);
    xs[xs.len() / 2]
}

fn timed<T>(f: impl FnOnce() -> T) -> (T, f64) {
    let t = Instant::now();
    let out = f();
    (out, t.elapsed().as_secs_f64() * 1e3)
}

fn in_pool<T: Send>(threads: Option<usize>, f: impl FnOnce() -> T + Send) -> T {
    match threads {
        None => f(),
        Some(n) => rayon::ThreadPoolBuilder::new()
            .num_threads(n.max(1))
            .build()
            .expect("a rayon pool")
            .install(f),
    }
}

/// Runs the benchmark: `orders` pending orders, `agents` agents of which `rvs` are robots, the
/// instance of `seed`, `threads` rayon threads (`None`: the current pool), parameters `cfg`.
pub fn bench_dispatch(
    orders: usize,
    agents: usize,
    rvs: usize,
    seed: u64,
    threads: Option<usize>,
    cfg: &KsubmrConfig,
) -> BenchReport {
    in_pool(threads, || {
        let (inst, build_ms) = timed(|| bench_instance(orders, agents, rvs, seed, cfg));
        let modular_cfg = KsubmrConfig {
            redundancy: false,
            ..cfg.clone()
        };
        let modular = Objective::modular(cfg.lambda);
        let reps = 21;
        let mut ms_mod = Vec::new();
        let mut sol_mod = None;
        for _ in 0..reps {
            let (s, ms) = timed(|| solve(&inst, &modular_cfg));
            ms_mod.push(ms);
            sol_mod = Some(s);
        }
        let sol_mod = sol_mod.expect("at least one repetition");
        let mut ms_exact = Vec::new();
        let mut ex = None;
        for _ in 0..3 {
            let (e, ms) = timed(|| exact_modular(&inst, cfg.lambda));
            ms_exact.push(ms);
            ex = Some(e);
        }
        let ex = ex.expect("at least one repetition");
        let mut ms_full = Vec::new();
        let mut full = None;
        for _ in 0..reps {
            let (s, ms) = timed(|| solve(&inst, cfg));
            ms_full.push(ms);
            full = Some(s);
        }
        let full = full.expect("at least one repetition");
        let ksubmr_objective = modular.evaluate(&inst, &sol_mod.pairs);
        let exact_objective = ex.objective;
        let mut sorted = ms_full.clone();
        sorted.sort_by(f64::total_cmp);
        let p99 = sorted[((0.99 * reps as f64).ceil() as usize).clamp(1, reps) - 1];
        BenchReport {
            orders,
            agents,
            rvs: rvs.min(agents),
            seed,
            threads: rayon::current_num_threads(),
            candidates: inst.pairs.len(),
            build_ms,
            ksubmr_ms: median(&mut ms_mod),
            exact_ms: median(&mut ms_exact),
            ksubmr_objective,
            exact_objective,
            ratio: if exact_objective > 0.0 {
                ksubmr_objective / exact_objective
            } else {
                1.0
            },
            ksubmr_matched: sol_mod.pairs.len(),
            exact_matched: ex.pairs.len(),
            full_ms: median(&mut ms_full.clone()),
            full_objective: full.objective,
            latency_p50_ms: median(&mut ms_full),
            latency_p99_ms: p99,
            reps,
            config: cfg.clone(),
        }
    })
}

/// Quality against `N`: for each `N` in `ns`, the plain Top-N and the configured contention fix,
/// both on the modular objective, as ratios to the exact optimum of the same instance.
pub fn sweep_top_n(
    orders: usize,
    agents: usize,
    rvs: usize,
    seed: u64,
    ns: &[u32],
    cfg: &KsubmrConfig,
) -> Vec<TopNPoint> {
    let inst = bench_instance(orders, agents, rvs, seed, cfg);
    let modular = Objective::modular(cfg.lambda);
    let opt = exact_modular(&inst, cfg.lambda).objective.max(1e-300);
    ns.iter()
        .map(|&n| {
            let fixed = KsubmrConfig {
                top_n: n,
                max_top_n: cfg.max_top_n.max(n),
                redundancy: false,
                ..cfg.clone()
            };
            let plain = KsubmrConfig {
                contention_cover: 0.0,
                fill_pass: false,
                safeguard: false,
                ..fixed.clone()
            };
            let sp = solve(&inst, &plain);
            let mut ms = Vec::new();
            let mut sf = None;
            for _ in 0..5 {
                let (s, t) = timed(|| solve(&inst, &fixed));
                ms.push(t);
                sf = Some(s);
            }
            let sf = sf.expect("at least one repetition");
            TopNPoint {
                top_n: n,
                plain_ratio: modular.evaluate(&inst, &sp.pairs) / opt,
                plain_matched: sp.pairs.len(),
                fixed_ratio: modular.evaluate(&inst, &sf.pairs) / opt,
                fixed_matched: sf.pairs.len(),
                fixed_ms: median(&mut ms),
            }
        })
        .collect()
}
