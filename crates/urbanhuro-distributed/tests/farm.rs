//! The task farm: every task's result arrives once, equal to running it locally, with one or
//! two processes and any worker and job counts; a failing task fails the farm with its message.

mod common;

use common::two_processes;
use std::sync::Arc;
use std::time::Duration;
use urbanhuro_distributed::{farm_collect, farm_serve, ClusterConfig, Task};

/// A task whose result depends only on its payload, with some work and a payload-dependent
/// duration, so results arrive out of order.
fn task() -> Task {
    Arc::new(|p: Vec<u8>| {
        let n = u64::from_le_bytes(p[..8].try_into().unwrap());
        if n == 999 {
            return Err("task 999 refuses".into());
        }
        std::thread::sleep(Duration::from_millis(n % 7 * 3));
        let mut h = n;
        for _ in 0..10_000 {
            h = h
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
        }
        Ok(h.to_le_bytes().to_vec())
    })
}

fn tasks(n: u64) -> Vec<Vec<u8>> {
    (0..n)
        .map(|i| (i * 13 + 5).to_le_bytes().to_vec())
        .collect()
}

fn local(ts: &[Vec<u8>]) -> Vec<Vec<u8>> {
    let t = task();
    ts.iter().map(|p| t(p.clone()).unwrap()).collect()
}

#[test]
fn one_process_gives_every_result_in_order() {
    let ts = tasks(40);
    for (workers, jobs) in [(1, 1), (3, 2)] {
        let got = farm_collect(&ClusterConfig::local(workers), jobs, ts.clone(), task()).unwrap();
        assert_eq!(got, local(&ts), "workers {workers} jobs {jobs}");
    }
}

#[test]
fn two_processes_on_loopback_give_every_result() {
    let ts = tasks(30);
    let [c0, c1] = two_processes();
    let server = std::thread::spawn(move || farm_serve(&c1, 2, task()));
    let got = farm_collect(&c0, 1, ts.clone(), task()).unwrap();
    server.join().unwrap().unwrap();
    assert_eq!(got, local(&ts));
}

#[test]
fn a_failing_task_fails_the_farm_with_its_message() {
    let mut ts = tasks(10);
    ts[4] = 999u64.to_le_bytes().to_vec();
    let err = farm_collect(&ClusterConfig::local(2), 2, ts, task()).unwrap_err();
    assert!(err.to_string().contains("task 999 refuses"), "{err}");
}
