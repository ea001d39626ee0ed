//! End-to-end tests of the `urbanhuro` binary on the tiny experiment.

mod common;

use common::{assert_ok, bin, tiny};

fn column(header: &str, name: &str) -> usize {
    header
        .split(',')
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name}"))
}

#[test]
fn run_writes_every_record_and_conserves_orders() {
    let out = tempfile::tempdir().unwrap();
    let status = bin()
        .arg("run")
        .arg(tiny())
        .arg("--out")
        .arg(out.path())
        .args([
            "--set",
            "sim.duration_min=45",
            "--set",
            "sweep.seeds=[3]",
            "--jobs",
            "2",
            "-q",
        ])
        .status()
        .unwrap();
    assert!(status.success());
    for f in ["summary.csv", "hourly.csv", "timing.csv", "resolved.toml"] {
        assert!(out.path().join(f).is_file(), "{f} missing");
    }
    let summary = std::fs::read_to_string(out.path().join("summary.csv")).unwrap();
    let mut lines = summary.lines();
    let header = lines.next().unwrap();
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 2, "2 fleet sizes x 1 seed");
    let n = |row: &Vec<&str>, c: &str| row[column(header, c)].parse::<u64>().unwrap();
    for row in &rows {
        assert_eq!(row[column(header, "seed")], "3");
        assert_eq!(
            n(row, "orders_total"),
            n(row, "delivered_on_time")
                + n(row, "delivered_late")
                + n(row, "cancelled")
                + n(row, "pending_at_end")
        );
        assert!(n(row, "orders_total") > 0);
    }
    let resolved = std::fs::read_to_string(out.path().join("resolved.toml")).unwrap();
    assert!(resolved.contains("duration_min = 45"), "{resolved}");
    assert!(
        resolved.contains("late_discount = 0.98"),
        "defaults are filled in"
    );
    let hourly = std::fs::read_to_string(out.path().join("hourly.csv")).unwrap();
    assert!(hourly.starts_with("model,rvs,seed,hour,overdue,coverage_cells,courier_income_per_hour,courier_revenue_per_hour,orders_created,orders_delivered"));
}

#[test]
fn unknown_key_fails_with_its_name() {
    let out = bin()
        .arg("run")
        .arg(tiny())
        .args(["--set", "sim.duraton_min=45"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("duraton_min"), "{err}");
}

#[test]
fn plan_prints_the_matrix() {
    let out = bin().arg("plan").arg(tiny()).output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("# run matrix: 4 runs"), "{text}");
}

/// `bench sim` runs every model of the sweep, and with `--against` the same runs on another
/// city's scenario side by side (here the 20 km lattice city against the default box).
#[test]
fn bench_sim_prints_json() {
    let out = bin()
        .args([
            "bench",
            "sim",
            "--json",
            "--set",
            "sim.duration_min=20",
            "--set",
            "sweep.rvs=[100]",
            "--set",
            r#"sweep.models=["fastd","jointds"]"#,
            "--against",
            concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../../experiments/city20km.toml"
            ),
        ])
        .output()
        .unwrap();
    assert_ok(&out);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for k in [
        "rvs",
        "seed",
        "models",
        "peak_rss_mb",
        "peak_rss_mb_own_runs",
    ] {
        assert!(v.get(k).is_some(), "missing {k}: {v}");
    }
    assert_eq!(v["rvs"], 100);
    for m in ["fastd", "jointds"] {
        let run = &v["models"][m];
        for k in [
            "slots",
            "wall_s",
            "step_ms_p50",
            "step_ms_p99",
            "ceiling_share",
            "wall_ratio",
        ] {
            assert!(run.get(k).is_some(), "missing {m}.{k}: {v}");
        }
        assert_eq!(run["slots"], 20);
        assert_eq!(run["cells"], 1_410 * 844);
        assert_eq!(run["against"]["cells"], 400 * 400);
    }
}
