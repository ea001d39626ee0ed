//! Dropping an environment mid-run stops its run thread (a training loop that resets often
//! must not leave whole days running behind it). Its own test binary, so no other test's run
//! threads are counted.

use std::path::Path;
use std::time::{Duration, Instant};
use urbanhuro_experiment::fleet_env::{EnvOptions, FleetEnv, STAY};
use urbanhuro_experiment::ExperimentConfig;

/// Threads of this process whose name starts with `prefix` (Linux: /proc/self/task/*/comm).
fn threads(prefix: &str) -> usize {
    std::fs::read_dir("/proc/self/task")
        .unwrap()
        .filter_map(|t| std::fs::read_to_string(t.ok()?.path().join("comm")).ok())
        .filter(|n| n.starts_with(prefix))
        .count()
}

#[test]
fn a_dropped_environment_stops_its_run() {
    // The main job's day at 1,000 robots: left to run, the rest of it takes many seconds.
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../experiments/quick.toml");
    let cfg = ExperimentConfig::load(&path, &[]).unwrap();
    for _ in 0..2 {
        let (mut env, _) =
            FleetEnv::start(&cfg, "urbanhuro", 1000, 1, EnvOptions::default()).unwrap();
        for _ in 0..5 {
            env.step(&[STAY as i64; 1000]).unwrap();
        }
        // The run thread, and the threads it started (the rayon pool's take its name).
        let running = threads("urbanhuro-fleet");
        assert!(running >= 1);
        drop(env);
        let t0 = Instant::now();
        while threads("urbanhuro-fleet") >= running {
            assert!(
                t0.elapsed() < Duration::from_secs(5),
                "the run thread still runs"
            );
            std::thread::sleep(Duration::from_millis(10));
        }
    }
}
