//! The timely driver returns exactly what the in-process `solve` returns: same pairs, same
//! objective bits, same counters, on random instances, for one process with several workers and
//! for two processes connected over loopback (both inside this test process).

mod common;

use common::{free_port, two_processes};
use std::sync::Arc;
use std::time::Duration;
use urbanhuro_bench::dispatch::bench_instance;
use urbanhuro_distributed::{serve, Cluster, ClusterConfig};
use urbanhuro_policy::ksubmr::{solve, Instance, KsubmrConfig};

/// Configurations that exercise every branch of the map and reduce rounds.
fn configs(seed: u64) -> Vec<KsubmrConfig> {
    let d = KsubmrConfig::default();
    vec![
        d.clone(),
        KsubmrConfig {
            redundancy: false,
            contention_cover: 0.0,
            fill_pass: false,
            partitions: 1 + (seed % 7) as u32,
            ..d.clone()
        },
        KsubmrConfig {
            partitions: 3 + (seed % 11) as u32,
            top_n: 2,
            safeguard: true,
            lambda: 0.5 + (seed % 3) as f64,
            ..d.clone()
        },
        KsubmrConfig {
            partitions: 16,
            sigma_m: 600.0,
            ..d
        },
    ]
}

fn instances(seed: u64, cfg: &KsubmrConfig) -> Vec<Instance> {
    let n = 20 + (seed as usize * 37) % 300;
    let agents = 10 + (seed as usize * 53) % 400;
    let mut v = vec![
        bench_instance(n, agents, agents / 2, seed, cfg),
        // Capacity-bound: few agents, many orders.
        bench_instance(n * 2, 5 + agents / 20, 0, seed + 1000, cfg),
    ];
    // Degenerate: one order, no pairs at all.
    if seed == 1 {
        v.push(bench_instance(1, 1, 1, seed, cfg));
        v.push(Instance::default());
    }
    v
}

fn check_all(cluster: &Cluster, seeds: std::ops::Range<u64>) {
    for seed in seeds {
        for cfg in configs(seed) {
            for inst in instances(seed, &cfg) {
                inst.check().unwrap();
                let want = solve(&inst, &cfg);
                let got = cluster.solve(Arc::new(inst), &cfg).unwrap();
                assert_eq!(want.pairs, got.pairs, "seed {seed} cfg {cfg:?}");
                assert_eq!(want.objective.to_bits(), got.objective.to_bits());
                assert_eq!(want.stats, got.stats);
            }
        }
    }
}

#[test]
fn one_process_three_workers_matches_solve() {
    let cluster = Cluster::start(&ClusterConfig::local(3)).unwrap();
    assert_eq!(cluster.peers(), 3);
    check_all(&cluster, 1..13);
    cluster.shutdown().unwrap();
}

#[test]
fn two_processes_on_loopback_match_solve() {
    let [c0, c1] = two_processes();
    let server = std::thread::spawn(move || serve(&c1));
    let cluster = Cluster::start(&c0).unwrap();
    assert_eq!(cluster.peers(), 4);
    check_all(&cluster, 1..9);
    // Idle longer than a heartbeat: the server must not give up.
    std::thread::sleep(urbanhuro_distributed::HEARTBEAT * 3);
    check_all(&cluster, 9..10);
    cluster.shutdown().unwrap();
    server.join().unwrap().unwrap();
}

#[test]
fn start_up_times_out_when_a_process_never_comes() {
    let addresses = vec![
        format!("127.0.0.1:{}", free_port()),
        format!("127.0.0.1:{}", free_port()),
    ];
    let cfg = ClusterConfig {
        workers: 1,
        processes: 2,
        process: 0,
        addresses,
        timeout: Duration::from_secs(2),
    };
    let t0 = std::time::Instant::now();
    let err = Cluster::start(&cfg).err().expect("no peer: start-up fails");
    assert!(t0.elapsed() < Duration::from_secs(10));
    assert!(err.to_string().contains("start-up"), "{err}");
}

#[test]
fn different_worker_counts_are_refused_at_start_up() {
    let addresses = vec![
        format!("127.0.0.1:{}", free_port()),
        format!("127.0.0.1:{}", free_port()),
    ];
    let cfg = |process, workers| ClusterConfig {
        workers,
        processes: 2,
        process,
        addresses: addresses.clone(),
        timeout: Duration::from_secs(10),
    };
    let server = {
        let c = cfg(1, 1);
        std::thread::spawn(move || serve(&c))
    };
    let err = Cluster::start(&cfg(0, 2)).err().expect("mismatch refused");
    assert!(err.to_string().contains("--workers"), "{err}");
    let err1 = server.join().unwrap().unwrap_err();
    assert!(err1.to_string().contains("--workers"), "{err1}");
}
