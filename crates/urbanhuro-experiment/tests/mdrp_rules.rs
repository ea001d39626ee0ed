//! `[scenario.mdrplib] rules = "urbanhuro"` is the grid simulator as it was before the MDRP rules
//! existed: the six models on `0o100t100s1p100` with 50 robots give the event-log hashes that
//! commit d729146 (the last without MDRP rules) gave, except UrbanHuRo's, whose model changed by
//! design since (the paper-state DSRQN of `experiments/train.toml`, the net sensing value, the
//! network retrained on the default box, the rescue of orders the solve leaves): its hash is the
//! one this build gives, so that any later change of the grid path still shows. Skips without `../shared/data` outside CI.

use std::path::Path;
use urbanhuro_experiment::runner::{run_sweep, Quiet};
use urbanhuro_experiment::ExperimentConfig;

/// `event_hash` of `experiments/mdrplib.toml` at d729146 (UrbanHuRo: after the 2026-12-18 model
/// and checkpoint changes, the 2026-12-25 networks of the default box, then KSubMR's rescue on
/// under every rule set), in the file's model order.
const BEFORE: &[(&str, &str)] = &[
    ("highs", "fd5eab6629c992d3"),
    ("fastd", "82f3aa8c1049a9f8"),
    ("jointds", "08115a584ecaba64"),
    ("lstalloc", "832f094cf0638595"),
    ("ajrp", "5035045183da2080"),
    ("urbanhuro", "20077d4752d86abb"),
];

#[test]
fn urbanhuro_rules_reproduce_the_grid_simulator() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let instance = root.join("../shared/data/mdrplib/instances/0o100t100s1p100");
    if !instance.is_dir() {
        assert!(
            std::env::var_os("CI").is_none(),
            "{} missing in CI",
            instance.display()
        );
        eprintln!("SKIPPED: {} is absent", instance.display());
        return;
    }
    let cfg = ExperimentConfig::load(
        &root.join("experiments/mdrplib.toml"),
        &[
            format!("scenario.mdrplib.instance={instance:?}"),
            "scenario.mdrplib.rules=\"urbanhuro\"".into(),
        ],
    )
    .unwrap();
    let records = run_sweep(&cfg, 2, &Quiet).unwrap();
    let got: Vec<(String, String)> = records
        .iter()
        .map(|r| {
            (
                r.spec.model.name().to_string(),
                format!("{:016x}", r.outcome.event_hash),
            )
        })
        .collect();
    let want: Vec<(String, String)> = BEFORE
        .iter()
        .map(|(m, h)| (m.to_string(), h.to_string()))
        .collect();
    assert_eq!(got, want);
    assert!(records.iter().all(|r| r.mdrp.is_none()), "no MDRP export");
}
