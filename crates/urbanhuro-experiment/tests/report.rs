//! `urbanhuro report` from records alone: every file, numbers equal to the means of
//! `summary.csv`, and a snapshot of a small table.

use std::path::Path;
use urbanhuro_experiment::records::write_all;
use urbanhuro_experiment::records::{mean_sd, Records};
use urbanhuro_experiment::report::{build_report, TABLE1_MD, TABLE1_TEX};
use urbanhuro_experiment::runner::{run_sweep, Quiet};
use urbanhuro_experiment::ExperimentConfig;

const SUMMARY: &str = "model,rvs,seed,orders_total,delivered_on_time,delivered_late,cancelled,pending_at_end,overdue,coverage_cells,coverage_normalized,courier_income_per_hour,wall_s,overdue_per_hour,courier_revenue_per_hour,coverage_ceiling_share
fastd,500,1,100,90,5,0,5,7,400,0.5000,4.0000,0.1,7.0000,4.5000,0.1000
fastd,500,2,100,91,4,0,5,9,440,0.5500,5.0000,0.1,9.0000,5.5000,0.1200
urbanhuro,500,1,100,95,1,0,4,2,800,1.0000,6.0000,0.1,2.0000,6.5000,0.2000
urbanhuro,500,2,100,95,1,0,4,4,800,1.0000,6.5000,0.1,4.0000,7.0000,0.2000
";
const HOURLY: &str = "model,rvs,seed,hour,overdue,coverage_cells,courier_income_per_hour,courier_revenue_per_hour,orders_created,orders_delivered
fastd,500,1,11,7,400,4.0,4.5,50,45
fastd,500,2,11,9,440,5.0,5.5,50,45
urbanhuro,500,1,11,2,800,6.0,6.5,50,48
urbanhuro,500,2,11,4,800,6.5,7.0,50,48
";

/// Table I (Markdown, LaTeX) of [`SUMMARY`] and [`HOURLY`] under the name `name`.
fn table1_of_the_small_records(name: &str) -> (String, String) {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("summary.csv"), SUMMARY).unwrap();
    std::fs::write(dir.path().join("hourly.csv"), HOURLY).unwrap();
    build_report(dir.path(), name).unwrap();
    let read = |f: &str| std::fs::read_to_string(dir.path().join(f)).unwrap();
    (read(TABLE1_MD), read(TABLE1_TEX))
}

/// Cancelled orders appear beside the overdue ones where a model cancelled any.
#[test]
fn cancelled_orders_are_shown_beside_overdue_ones() {
    let d = tempfile::tempdir().unwrap();
    let cancelled = SUMMARY.replace(
        "urbanhuro,500,1,100,95,1,0,4,2,",
        "urbanhuro,500,1,100,95,1,6,4,2,",
    );
    std::fs::write(d.path().join("summary.csv"), cancelled).unwrap();
    std::fs::write(d.path().join("hourly.csv"), HOURLY).unwrap();
    build_report(d.path(), "t").unwrap();
    let md = std::fs::read_to_string(d.path().join(TABLE1_MD)).unwrap();
    assert!(
        md.contains("| UrbanHuRo | 3.0 ± 1.4 (72/day, 3 cancelled) |"),
        "{md}"
    );
    assert!(md.contains("| FastD | 8.0 ± 1.4 (192/day) |"), "{md}");
}

#[test]
fn snapshot_of_a_small_table() {
    let (md, tex) = table1_of_the_small_records("snap");
    let expected = "# Table I: overall comparison (snap)

Mean over 2 seed(s) {1, 2}, ± the sample standard deviation. Overdue orders: per hour (the mean over the run's hours, as the paper's Table I); in parentheses per day (24 x per hour: the day's total for a one-day run). C_N: coverage (cell-hours, all agents) / UrbanHuRo's on the same seed and fleet; in parentheses the coverage ceiling share, cell-hours / (cells open to some agent x hours of the run): near 100% every cell is sensed every hour and coverage cannot tell models apart. Courier income: the paper's (Sec. IV-A.3), couriers' Eq. (1) revenue minus `sim.overdue_penalty` (see resolved.toml; default 10) per overdue order a courier held, per courier-hour on duty, in CNY per hour; in parentheses the revenue alone per courier-hour.

| Model | Overdue Orders per hour (per day) @500 | Coverage C_N (ceiling share) @500 | Courier Income (revenue) @500 |
|---|---:|---:|---:|
| FastD | 8.0 ± 1.4 (192/day) | 0.53 ± 0.04 (11.0%) | 4.50 ± 0.71 (5.00) |
| UrbanHuRo | 3.0 ± 1.4 (72/day) | 1.00 ± 0.00 (20.0%) | 6.25 ± 0.35 (6.75) |
";
    assert_eq!(md, expected);
    assert!(
        tex.contains("\\textbf{FastD} & 8.0 $\\pm$ 1.4 (192/day) & 0.53 $\\pm$ 0.04 (11.0\\%) & 4.50 $\\pm$ 0.71 (5.00) \\\\"),
        "{tex}"
    );
}

/// Table I says plainly that its overdue orders are per hour (the paper's unit), in the
/// Markdown header and notes and in the LaTeX header and comment.
#[test]
fn table1_says_its_overdue_unit_is_per_hour() {
    let (md, tex) = table1_of_the_small_records("unit");
    let header = md.lines().find(|l| l.starts_with("| Model |")).unwrap();
    assert!(header.contains("Overdue Orders per hour"), "{header}");
    assert!(md.contains("Overdue orders: per hour"), "{md}");
    assert!(!md.contains("per run"), "{md}");
    assert!(
        tex.contains("\\textbf{Overdue Orders per hour (per day)}"),
        "{tex}"
    );
    assert!(tex.contains("% Mean over 2 seed(s)"), "{tex}");
}

#[test]
fn report_of_a_recorded_run_writes_every_file_with_the_means() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../experiments/tiny.toml");
    let o: Vec<String> = [
        "sim.duration_min=40",
        "sweep.models=[\"fastd\",\"highs\"]",
        "sweep.rvs=[20]",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let cfg = ExperimentConfig::load(&path, &o).unwrap();
    let records = run_sweep(&cfg, 2, &Quiet).unwrap();
    let dir = tempfile::tempdir().unwrap();
    write_all(dir.path(), &cfg, &records).unwrap();
    let files = build_report(dir.path(), "tiny").unwrap();
    let names: Vec<String> = files
        .iter()
        .map(|f| f.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    for expect in [
        "table1.md",
        "table1.tex",
        "fig3_overdue_by_hour_rv20.svg",
        "fig3_overdue_by_hour_rv20.png",
        "coverage_by_hour_rv20.svg",
        "coverage_by_hour_rv20.png",
        "fig4_income_by_rvs.svg",
        "fig4_income_by_rvs.png",
        "heatmap_fastd_rv20.png",
        "heatmap_highs_rv20.svg",
    ] {
        assert!(
            names.iter().any(|n| n == expect),
            "{expect} missing from {names:?}"
        );
        assert!(
            std::fs::metadata(dir.path().join(expect)).unwrap().len() > 100,
            "{expect} is empty"
        );
    }
    // The table's overdue and income cells are the means over seeds of summary.csv.
    let rec = Records::read(dir.path()).unwrap();
    // Overdue per hour is the run's overdue orders over the window's hours (40 minutes here).
    for r in &rec.summary {
        let want = r.overdue / (40.0 / 60.0);
        assert!((r.overdue_per_hour - want).abs() < 1e-4, "{r:?}");
        assert!(
            r.courier_income_per_hour <= r.courier_revenue_per_hour,
            "{r:?}"
        );
        assert!(r.coverage_ceiling_share > 0.0, "{r:?}");
    }
    let md = std::fs::read_to_string(dir.path().join("table1.md")).unwrap();
    for model in ["fastd", "highs"] {
        let rows: Vec<_> = rec.summary.iter().filter(|r| r.model == model).collect();
        let (od, _) =
            mean_sd(&rows.iter().map(|r| r.overdue_per_hour).collect::<Vec<_>>()).unwrap();
        let (inc, _) = mean_sd(
            &rows
                .iter()
                .map(|r| r.courier_income_per_hour)
                .collect::<Vec<_>>(),
        )
        .unwrap();
        let name = if model == "fastd" { "FastD" } else { "HighS" };
        let line = md
            .lines()
            .find(|l| l.starts_with(&format!("| {name} |")))
            .unwrap();
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        assert!(cells[2].starts_with(&format!("{od:.1}")), "{line}");
        assert!(cells[4].starts_with(&format!("{inc:.2}")), "{line}");
    }
}
