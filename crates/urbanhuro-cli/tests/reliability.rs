//! The determinism promises of RELIABILITY.md, checked on the binary in separate processes: the
//! golden run reproduces its stored summary (every metric and event-log hash) with 1, 2 and 4
//! threads and 20 times in a row under a competing CPU load; two training processes with one seed
//! write identical weights.

mod common;

use common::{assert_ok, bin, repo};
use std::process::Output;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

fn golden(jobs: usize) -> Output {
    bin()
        .arg("golden")
        .arg("--experiment")
        .arg(repo("experiments/golden.toml"))
        .args(["--jobs", &jobs.to_string(), "-q"])
        .output()
        .expect("spawn urbanhuro golden")
}

fn assert_golden(jobs: usize, what: &str) {
    let out = golden(jobs);
    assert!(
        out.status.success(),
        "{what}: {}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn golden_run_matches_with_1_2_and_4_threads() {
    for jobs in [1, 2, 4] {
        assert_golden(jobs, &format!("{jobs} threads"));
    }
}

#[test]
fn twenty_runs_under_competing_load_give_one_result() {
    let stop = Arc::new(AtomicBool::new(false));
    let load: Vec<_> = (0..3)
        .map(|i| {
            let stop = stop.clone();
            std::thread::spawn(move || {
                let mut x = i as u64 + 1;
                while !stop.load(Ordering::Relaxed) {
                    for _ in 0..10_000 {
                        x = x
                            .wrapping_mul(6364136223846793005)
                            .wrapping_add(1442695040888963407);
                    }
                    std::hint::black_box(x);
                }
            })
        })
        .collect();
    for i in 0..20 {
        assert_golden(2, &format!("run {i} under load"));
    }
    stop.store(true, Ordering::Relaxed);
    load.into_iter().for_each(|t| t.join().unwrap());
}

#[test]
fn golden_check_fails_on_a_changed_summary_and_bless_rewrites_it() {
    let dir = tempfile::tempdir().unwrap();
    let stored = std::fs::read_to_string(repo("experiments/golden.expected.csv")).unwrap();
    let expected = dir.path().join("golden.expected.csv");
    // One metric of one run changed by hand.
    let mut lines: Vec<String> = stored.lines().map(str::to_string).collect();
    let header: Vec<&str> = lines[0].split(',').collect();
    let overdue = header.iter().position(|h| *h == "overdue").unwrap();
    let mut f: Vec<String> = lines[1].split(',').map(str::to_string).collect();
    f[overdue] = "12345".into();
    lines[1] = f.join(",");
    std::fs::write(&expected, lines.join("\n") + "\n").unwrap();
    let run = |bless: bool| {
        let mut c = bin();
        c.arg("golden")
            .arg("--experiment")
            .arg(repo("experiments/golden.toml"))
            .arg("--expected")
            .arg(&expected);
        if bless {
            c.arg("--bless");
        }
        c.output().unwrap()
    };
    let out = run(false);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("overdue: 12345 ->") && err.contains("--bless"),
        "{err}"
    );
    assert!(run(true).status.success());
    assert_eq!(std::fs::read_to_string(&expected).unwrap(), stored);
    assert!(run(false).status.success());
}

#[test]
fn two_training_processes_write_identical_weights() {
    let dirs = [tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap()];
    for d in &dirs {
        let out = bin()
            .arg("train")
            .arg(repo("experiments/tiny-train.toml"))
            .arg("--out")
            .arg(d.path())
            .args(["--set", "train.episodes=4", "-q"])
            .output()
            .unwrap();
        assert_ok(&out);
    }
    let w: Vec<Vec<u8>> = dirs
        .iter()
        .map(|d| std::fs::read(d.path().join("dsrqn.ckpt")).unwrap())
        .collect();
    assert!(!w[0].is_empty());
    assert!(w[0] == w[1], "weights differ between two processes");
    let c: Vec<String> = dirs
        .iter()
        .map(|d| std::fs::read_to_string(d.path().join("curve.csv")).unwrap())
        .collect();
    assert_eq!(c[0], c[1]);
}
