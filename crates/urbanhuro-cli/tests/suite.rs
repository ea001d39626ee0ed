//! End-to-end test of `urbanhuro suite` on two dev MDRPLIB instances (no judge: the evaluator is
//! tested in `urbanhuro-experiment/tests/mdrp_evaluator.rs`), and its errors. Skips without
//! `../shared/data` outside CI.

mod common;

use common::{assert_ok, bin, repo};
use std::path::PathBuf;

fn instances() -> Option<PathBuf> {
    let d = repo("../shared/data/mdrplib/instances");
    if d.is_dir() {
        return Some(d);
    }
    assert!(
        std::env::var_os("CI").is_none(),
        "{} missing in CI",
        d.display()
    );
    eprintln!("SKIPPED: {} is absent", d.display());
    None
}

#[test]
fn suite_runs_every_instance_and_writes_its_tables() {
    let Some(d) = instances() else { return };
    let out = tempfile::tempdir().unwrap();
    let list = format!(
        "suite.instances=[{:?},{:?}]",
        d.join("0o50t75s1p100"),
        d.join("0r50t100s1p100")
    );
    let o = bin()
        .arg("suite")
        .arg(repo("experiments/mdrplib-suite.toml"))
        .arg("--out")
        .arg(out.path())
        .args([
            "--set",
            &list,
            "--set",
            r#"sweep.models=["fastd","urbanhuro"]"#,
        ])
        .args(["--jobs", "2", "-q"])
        .output()
        .unwrap();
    assert_ok(&o);
    let csv = std::fs::read_to_string(out.path().join("suite.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 1 + 2 * 2, "{csv}");
    assert!(lines[1].starts_with("0o50t75s1p100,fastd,0,1,"), "{csv}");
    assert!(
        lines[4].starts_with("0r50t100s1p100,urbanhuro,0,1,"),
        "{csv}"
    );
    for i in ["0o50t75s1p100", "0r50t100s1p100"] {
        let sol = out.path().join(i).join("mdrp/fastd-rvs0-seed1");
        for f in [
            "solution_info_assignments.txt",
            "solution_info_orders.txt",
            "solution_info_couriers.txt",
        ] {
            assert!(sol.join(f).is_file(), "{}", sol.join(f).display());
        }
    }
    let md = std::fs::read_to_string(out.path().join("suite.md")).unwrap();
    assert!(
        md.contains("| 0o50t75s1p100 | FastD | 0 | not judged |"),
        "{md}"
    );
    assert!(md.contains("Mean over the instances"), "{md}");
}

/// Runs `urbanhuro suite` on `experiment` with `extra` arguments; asserts that it fails with an
/// error that contains `needle`.
fn fails_naming(experiment: &str, extra: &[&str], needle: &str) {
    let out = tempfile::tempdir().unwrap();
    let o = bin()
        .arg("suite")
        .arg(repo(experiment))
        .arg("--out")
        .arg(out.path())
        .args(extra)
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains(needle), "{err}");
}

#[test]
fn suite_errors_name_what_is_missing() {
    fails_naming("experiments/tiny.toml", &["-q"], "suite.instances");
    fails_naming(
        "experiments/mdrplib-suite.toml",
        &[
            "--set",
            "scenario.mdrplib.rules=urbanhuro",
            "--judge",
            "x.py",
            "-q",
        ],
        "rules = \"mdrp\"",
    );
}
