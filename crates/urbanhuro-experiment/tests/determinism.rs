//! Determinism: the same config and seed give identical records and event hashes, whatever the
//! number of threads (1, 2, 4: runs and KSubMR's parallel map share the pool); a different seed
//! gives a different event stream.

use std::path::Path;
use urbanhuro_experiment::golden::golden_summary;
use urbanhuro_experiment::runner::{run_sweep, Quiet};
use urbanhuro_experiment::ExperimentConfig;

fn tiny(overrides: &[&str]) -> ExperimentConfig {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../experiments/tiny.toml");
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    ExperimentConfig::load(&path, &o).expect("tiny.toml loads")
}

/// summary.csv without the wall-clock column.
fn summary_without_wall(cfg: &ExperimentConfig, jobs: usize) -> String {
    golden_summary(cfg, jobs).expect("sweep runs")
}

#[test]
fn same_seed_same_records_for_any_job_count() {
    let cfg = tiny(&[
        "sim.duration_min=60",
        r#"sweep.models=["fastd","urbanhuro","ksubmr-tsmtc"]"#,
    ]);
    let one = summary_without_wall(&cfg, 1);
    let two = summary_without_wall(&cfg, 2);
    let four = summary_without_wall(&cfg, 4);
    let again = summary_without_wall(&cfg, 2);
    assert_eq!(one, two);
    assert_eq!(one, four);
    assert_eq!(two, again);
    assert!(one.lines().count() == 13, "{one}");
}

#[test]
fn different_seed_different_event_hash() {
    let a = run_sweep(
        &tiny(&["sweep.seeds=[1]", "sweep.rvs=[20]", "sim.duration_min=30"]),
        1,
        &Quiet,
    )
    .unwrap();
    let b = run_sweep(
        &tiny(&["sweep.seeds=[2]", "sweep.rvs=[20]", "sim.duration_min=30"]),
        1,
        &Quiet,
    )
    .unwrap();
    assert_ne!(a[0].outcome.event_hash, b[0].outcome.event_hash);
}

/// `summary.csv` names the network each run's DSRQN robots loaded, and nothing for models
/// without them.
#[test]
fn records_name_the_network_that_ran() {
    let cfg = tiny(&[
        "sim.duration_min=10",
        r#"sweep.models=["fastd","urbanhuro"]"#,
        "sweep.seeds=[1]",
        "sweep.rvs=[20]",
    ]);
    let lattice = cfg.policy.dsrqn.checkpoint.clone().expect("a network");
    let summary = summary_without_wall(&cfg, 1);
    let mut rows = csv::Reader::from_reader(summary.as_bytes());
    let col = rows
        .headers()
        .unwrap()
        .iter()
        .position(|h| h == "dsrqn_checkpoint")
        .expect("a dsrqn_checkpoint column");
    let named: Vec<(String, String)> = rows
        .records()
        .map(|r| {
            let r = r.unwrap();
            (r[0].to_string(), r[col].to_string())
        })
        .collect();
    assert_eq!(
        named,
        [
            ("fastd".to_string(), String::new()),
            ("urbanhuro".to_string(), lattice.display().to_string()),
        ]
    );
}
