//! End-to-end test of `urbanhuro load` on the tiny experiment: two courier counts, FastD, one
//! hour at 11:00.

mod common;

use common::{bin, tiny};
use std::path::Path;

const SETTINGS: &[&str] = &[
    "--set",
    "load.couriers_at_noon=[120,60]",
    "--set",
    r#"sweep.models=["fastd"]"#,
    "--set",
    "sweep.rvs=[20]",
    "--set",
    "sweep.seeds=[1,2]",
    "--set",
    "sim.duration_min=60",
    "--set",
    "sim.start_minute=660",
];

fn load_into(out: &Path, jobs: &str) -> String {
    let o = bin()
        .arg("load")
        .arg(tiny())
        .arg("--out")
        .arg(out)
        .args(SETTINGS)
        .args(["--jobs", jobs, "-q"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    std::fs::read_to_string(out.join("load.csv")).unwrap()
}

#[test]
fn load_writes_every_point_the_curve_and_the_figure() {
    let out = tempfile::tempdir().unwrap();
    let csv = load_into(out.path(), "2");
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(
        header,
        urbanhuro_experiment::load::LOAD_COLUMNS,
        "load.csv columns"
    );
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let rows: Vec<Vec<String>> = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    // One row per (count, model), counts ascending.
    let keys: Vec<(&str, &str, &str, &str)> = rows
        .iter()
        .map(|r| {
            (
                r[col("couriers_at_noon")].as_str(),
                r[col("model")].as_str(),
                r[col("rvs")].as_str(),
                r[col("seeds")].as_str(),
            )
        })
        .collect();
    assert_eq!(
        keys,
        vec![("60", "fastd", "20", "2"), ("120", "fastd", "20", "2")]
    );
    // On this case twice the couriers does not raise FastD's overdue orders (4.5 -> 1.0 per
    // hour when written, on the street-lattice city).
    let overdue = |r: &Vec<String>| r[col("overdue_per_hour_mean")].parse::<f64>().unwrap();
    assert!(overdue(&rows[1]) <= overdue(&rows[0]), "{csv}");
    for ext in ["svg", "png"] {
        let f = out.path().join(format!("load_overdue_income.{ext}"));
        assert!(
            std::fs::metadata(&f).unwrap().len() > 0,
            "{} empty",
            f.display()
        );
    }
    // Each point's records, as `urbanhuro run` writes them, with the point's count.
    for n in [60, 120] {
        let dir = out.path().join(format!("couriers-{n}"));
        for f in [
            "summary.csv",
            "hourly.csv",
            "timing.csv",
            "resolved.toml",
            "table1.md",
        ] {
            assert!(dir.join(f).is_file(), "couriers-{n}/{f} missing");
        }
        let resolved = std::fs::read_to_string(dir.join("resolved.toml")).unwrap();
        assert!(
            resolved.contains(&format!("couriers_at_noon = {n}")),
            "{resolved}"
        );
        assert!(!resolved.contains("[load]"), "{resolved}");
        let summary = std::fs::read_to_string(dir.join("summary.csv")).unwrap();
        assert_eq!(summary.lines().count(), 3, "1 model x 1 fleet x 2 seeds");
    }
    let resolved = std::fs::read_to_string(out.path().join("resolved.toml")).unwrap();
    assert!(resolved.contains("[load]"), "{resolved}");
    // The same curve with one job.
    let one = tempfile::tempdir().unwrap();
    assert_eq!(
        load_into(one.path(), "1"),
        csv,
        "load.csv depends on --jobs"
    );
}

#[test]
fn load_without_a_load_section_names_the_key() {
    let out = tempfile::tempdir().unwrap();
    let o = bin()
        .arg("load")
        .arg(tiny())
        .arg("--out")
        .arg(out.path())
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("load.couriers_at_noon"), "{err}");
    assert!(err.contains("tiny.toml"), "{err}");
    assert!(!out.path().join("load.csv").exists());
}
