//! Load experiments (`urbanhuro load`): where each method breaks as couriers run short.
//!
//! The paper evaluates one courier supply, the platform's day with "around 2,200 active couriers
//! at noon" (Sec. IV-A.1), and varies only the robot fleet. This goes beyond it: the experiment's
//! whole sweep (models x fleet sizes x seeds) is run once per courier count `N` of
//! `[load] couriers_at_noon`, with `scenario.couriers.couriers_at_noon = N` (the hourly on-duty
//! profile `scenario.couriers.on_duty_by_hour` scaled so that its peak is `N`; everything else,
//! orders and robot starts included, is the same at every point), and the points are collected
//! into one curve per model.
//!
//! Output in the directory `OUT`:
//!
//! * `OUT/couriers-N/`: every record, Table I and plot of the point, exactly as `urbanhuro run`
//!   writes them for the point's configuration (its `resolved.toml` has `couriers_at_noon = N`
//!   and no `[load]`, so `urbanhuro run OUT/couriers-N/resolved.toml` reruns the point);
//! * `OUT/resolved.toml`: the load experiment's configuration, `[load]` included;
//! * `OUT/load.csv` ([`LOAD_COLUMNS`]): one row per (courier count, model, fleet size), the mean
//!   over seeds (and the sample standard deviation) of the point's `summary.csv` columns
//!   `overdue_per_hour`, `courier_income_per_hour`, `courier_revenue_per_hour` and
//!   `coverage_ceiling_share`; rows by count ascending, then models in the paper's order, then
//!   fleet size;
//! * `OUT/load_overdue_income.{svg,png}`: two panels side by side, overdue orders per hour and
//!   courier income per courier-hour (after overdue penalties) against couriers on duty at noon,
//!   one line per model (per model and fleet size when the sweep has several fleet sizes), in the
//!   paper's model names and the colours and line style of [`crate::plots`].
//!
//! Points run one after another, each sweep on the runner's pool of `jobs` threads; `load.csv` is
//! computed from the points' `summary.csv` as written, so it is deterministic and independent of
//! `jobs` like every record of a run.

use crate::config::ExperimentConfig;
use crate::plots::{panels_chart, LineSpec};
use crate::records::{self, RESOLVED_TOML};
use crate::records::{display_name, mean_sd, model_rank, Records, ReportError, SummaryRow};
pub use crate::records::{LOAD_CSV, LOAD_FIGURE};
use crate::report;
use crate::runner::{plan, run_sweep, RunError, RunObserver};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Columns of `load.csv`, in order.
pub const LOAD_COLUMNS: &[&str] = &[
    "couriers_at_noon",
    "model",
    "rvs",
    "seeds",
    "overdue_per_hour_mean",
    "overdue_per_hour_sd",
    "courier_income_per_hour_mean",
    "courier_income_per_hour_sd",
    "courier_revenue_per_hour_mean",
    "coverage_ceiling_share_mean",
];

/// The directory of one load point inside the output directory: `couriers-N`.
pub fn point_dir(out: &Path, couriers_at_noon: u32) -> PathBuf {
    out.join(format!("couriers-{couriers_at_noon}"))
}

/// A load experiment's problem.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// The experiment has no `[load]` section.
    #[error(
        "the experiment has no `[load]` section: set `load.couriers_at_noon` (for example \
         `[load] couriers_at_noon = [1000, 2000]`, or `--set load.couriers_at_noon=[1000,2000]`)"
    )]
    NoLoadSection,
    /// A point's sweep failed.
    #[error("load point couriers_at_noon = {couriers_at_noon}: {source}")]
    Run {
        /// The point.
        couriers_at_noon: u32,
        /// Cause.
        source: RunError,
    },
    /// A file could not be written.
    #[error("{}: {source}", path.display())]
    Io {
        /// File or directory.
        path: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
    /// A point's records could not be read back, or a plot failed.
    #[error(transparent)]
    Report(#[from] ReportError),
}

/// Progress of a load experiment, on top of the runs' [`RunObserver`]; no-op defaults.
pub trait LoadObserver: RunObserver {
    /// Point `index` (0-based) of `points` starts: `runs` runs with `couriers_at_noon`.
    fn point_started(&self, _couriers_at_noon: u32, _index: usize, _points: usize, _runs: usize) {}
    /// A point's records, Table I and plots are written into `dir`.
    fn point_written(&self, _couriers_at_noon: u32, _dir: &Path) {}
}

impl LoadObserver for crate::runner::Quiet {}

/// The courier counts of the load points, ascending; [`LoadError::NoLoadSection`] without
/// `[load]`.
pub fn points(cfg: &ExperimentConfig) -> Result<Vec<u32>, LoadError> {
    let load = cfg.load.as_ref().ok_or(LoadError::NoLoadSection)?;
    let mut v = load.couriers_at_noon.clone();
    v.sort_unstable();
    v.dedup();
    Ok(v)
}

/// The configuration of one point: the experiment with `scenario.couriers.couriers_at_noon =
/// couriers_at_noon` (which replaces any `orders_per_courier_at_peak`) and no `[load]`.
pub fn point_config(cfg: &ExperimentConfig, couriers_at_noon: u32) -> ExperimentConfig {
    let mut c = cfg.clone();
    c.scenario.couriers.couriers_at_noon = Some(couriers_at_noon);
    c.scenario.couriers.orders_per_courier_at_peak = None;
    c.load = None;
    c
}

/// One row of `load.csv`.
#[derive(Clone, Debug, PartialEq)]
pub struct LoadRow {
    /// Couriers on duty at the peak hour.
    pub couriers_at_noon: u32,
    /// Model name.
    pub model: String,
    /// Robot fleet size.
    pub rvs: u64,
    /// Seeds averaged.
    pub seeds: usize,
    /// Overdue orders per hour: mean and sample standard deviation over seeds.
    pub overdue_per_hour: (f64, f64),
    /// Courier income per courier-hour (after overdue penalties): mean and sd over seeds.
    pub courier_income_per_hour: (f64, f64),
    /// Courier revenue per courier-hour (no penalty): mean over seeds.
    pub courier_revenue_per_hour: f64,
    /// Coverage ceiling share: mean over seeds.
    pub coverage_ceiling_share: f64,
}

/// The rows of `load.csv` from each point's `summary.csv` rows: per point (ascending count), per
/// model (paper order) and fleet size (ascending), the statistics over that group's seeds.
pub fn aggregate(points: &[(u32, Vec<SummaryRow>)]) -> Vec<LoadRow> {
    let mut sorted: Vec<&(u32, Vec<SummaryRow>)> = points.iter().collect();
    sorted.sort_by_key(|(n, _)| *n);
    let mut out = Vec::new();
    for (n, rows) in sorted {
        let mut groups: BTreeMap<((usize, String), u64), Vec<&SummaryRow>> = BTreeMap::new();
        for r in rows {
            groups
                .entry((model_rank(&r.model), r.rvs))
                .or_default()
                .push(r);
        }
        for (((_, model), rvs), g) in groups {
            let col = |f: fn(&SummaryRow) -> f64| g.iter().map(|r| f(r)).collect::<Vec<f64>>();
            let ms = |f: fn(&SummaryRow) -> f64| mean_sd(&col(f)).unwrap_or((0.0, 0.0));
            out.push(LoadRow {
                couriers_at_noon: *n,
                model,
                rvs,
                seeds: g.len(),
                overdue_per_hour: ms(|r| r.overdue_per_hour),
                courier_income_per_hour: ms(|r| r.courier_income_per_hour),
                courier_revenue_per_hour: ms(|r| r.courier_revenue_per_hour).0,
                coverage_ceiling_share: ms(|r| r.coverage_ceiling_share).0,
            });
        }
    }
    out
}

/// The text of `load.csv` for `rows` (4 decimals, as `summary.csv`).
pub fn load_csv(rows: &[LoadRow]) -> String {
    let mut w = csv::Writer::from_writer(Vec::new());
    let mut put = |rec: Vec<String>| w.write_record(rec).expect("writing to memory");
    put(LOAD_COLUMNS.iter().map(|c| c.to_string()).collect());
    for r in rows {
        put(vec![
            r.couriers_at_noon.to_string(),
            r.model.clone(),
            r.rvs.to_string(),
            r.seeds.to_string(),
            format!("{:.4}", r.overdue_per_hour.0),
            format!("{:.4}", r.overdue_per_hour.1),
            format!("{:.4}", r.courier_income_per_hour.0),
            format!("{:.4}", r.courier_income_per_hour.1),
            format!("{:.4}", r.courier_revenue_per_hour),
            format!("{:.4}", r.coverage_ceiling_share),
        ]);
    }
    let bytes = w.into_inner().expect("writing to memory");
    String::from_utf8(bytes).expect("load.csv is UTF-8")
}

/// The two panels of the figure: one series per model (per model and fleet size when there are
/// several), points by courier count.
fn figure_panels(rows: &[LoadRow]) -> Vec<LineSpec> {
    let mut fleets: Vec<u64> = rows.iter().map(|r| r.rvs).collect();
    fleets.sort_unstable();
    fleets.dedup();
    let mut keys: Vec<((usize, String), u64)> =
        rows.iter().map(|r| (model_rank(&r.model), r.rvs)).collect();
    keys.sort();
    keys.dedup();
    let series = |f: fn(&LoadRow) -> f64| -> Vec<(String, Vec<(f64, f64)>)> {
        keys.iter()
            .map(|((_, m), rvs)| {
                let name = if fleets.len() > 1 {
                    format!("{}, {rvs} RVs", display_name(m))
                } else {
                    display_name(m)
                };
                let pts = rows
                    .iter()
                    .filter(|r| &r.model == m && r.rvs == *rvs)
                    .map(|r| (f64::from(r.couriers_at_noon), f(r)))
                    .collect();
                (name, pts)
            })
            .collect()
    };
    let fleet = match fleets.as_slice() {
        [one] => format!(", {one} RVs"),
        _ => String::new(),
    };
    let x_label = "couriers on duty at noon (the peak hour)".to_string();
    vec![
        LineSpec {
            title: format!("Overdue orders per hour by courier supply{fleet}"),
            x_label: x_label.clone(),
            y_label: "overdue orders per hour".into(),
            series: series(|r| r.overdue_per_hour.0),
            shade: Vec::new(),
        },
        LineSpec {
            title: format!("Courier income by courier supply{fleet}"),
            x_label,
            y_label: "courier income per courier-hour, after overdue penalties (CNY/h)".into(),
            series: series(|r| r.courier_income_per_hour.0),
            shade: Vec::new(),
        },
    ]
}

/// Writes `load.csv` and the figure for `rows` into `out`; returns the files written.
pub fn write_curve(out: &Path, rows: &[LoadRow]) -> Result<Vec<PathBuf>, LoadError> {
    let csv_path = out.join(LOAD_CSV);
    std::fs::write(&csv_path, load_csv(rows)).map_err(|source| LoadError::Io {
        path: csv_path.clone(),
        source,
    })?;
    let mut files = vec![csv_path];
    panels_chart(out, LOAD_FIGURE, &figure_panels(rows), &mut files)?;
    Ok(files)
}

/// What a load experiment produced.
#[derive(Clone, Debug)]
pub struct LoadOutcome {
    /// The rows of `load.csv`.
    pub rows: Vec<LoadRow>,
    /// Every file written (each point's records are in its `couriers-N` directory).
    pub files: Vec<PathBuf>,
}

/// Runs the load experiment `cfg` into `out` on `jobs` threads (see the module doc).
pub fn run_load<O: LoadObserver>(
    cfg: &ExperimentConfig,
    out: &Path,
    jobs: usize,
    observer: &O,
) -> Result<LoadOutcome, LoadError> {
    let counts = points(cfg)?;
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| LoadError::Io { path, source }
    };
    std::fs::create_dir_all(out).map_err(io(out))?;
    let resolved = out.join(RESOLVED_TOML);
    std::fs::write(&resolved, cfg.resolved_toml()).map_err(io(&resolved))?;
    let mut files = vec![resolved];
    let mut summaries = Vec::new();
    for (i, &n) in counts.iter().enumerate() {
        let pc = point_config(cfg, n);
        observer.point_started(n, i, counts.len(), plan(&pc).len());
        let recs = run_sweep(&pc, jobs, observer).map_err(|source| LoadError::Run {
            couriers_at_noon: n,
            source,
        })?;
        let dir = point_dir(out, n);
        records::write_all(&dir, &pc, &recs).map_err(io(&dir))?;
        files.extend(report::build_report(
            &dir,
            &format!("{}, {n} couriers at noon", pc.name),
        )?);
        summaries.push((n, Records::read(&dir)?.summary));
        observer.point_written(n, &dir);
    }
    let rows = aggregate(&summaries);
    files.extend(write_curve(out, &rows)?);
    Ok(LoadOutcome { rows, files })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(model: &str, rvs: u64, seed: u64, overdue: f64, income: f64) -> SummaryRow {
        SummaryRow {
            model: model.into(),
            rvs,
            seed,
            overdue: overdue * 24.0,
            cancelled: 0.0,
            coverage_cells: 100.0,
            coverage_normalized: None,
            courier_income_per_hour: income,
            overdue_per_hour: overdue,
            courier_revenue_per_hour: income + 1.0,
            coverage_ceiling_share: 0.1 * seed as f64,
        }
    }

    #[test]
    fn aggregation_groups_by_point_model_and_fleet() {
        // Points given out of order, models out of paper order, two seeds and two fleets.
        let points = vec![
            (
                2000,
                vec![
                    row("urbanhuro", 500, 1, 2.0, 6.0),
                    row("fastd", 500, 1, 1.0, 4.0),
                    row("fastd", 500, 2, 3.0, 5.0),
                ],
            ),
            (
                1000,
                vec![
                    row("urbanhuro", 500, 1, 9.0, 7.0),
                    row("fastd", 1000, 1, 5.0, 3.0),
                    row("fastd", 500, 1, 8.0, 2.0),
                ],
            ),
        ];
        let rows = aggregate(&points);
        let keys: Vec<(u32, &str, u64, usize)> = rows
            .iter()
            .map(|r| (r.couriers_at_noon, r.model.as_str(), r.rvs, r.seeds))
            .collect();
        assert_eq!(
            keys,
            vec![
                (1000, "fastd", 500, 1),
                (1000, "fastd", 1000, 1),
                (1000, "urbanhuro", 500, 1),
                (2000, "fastd", 500, 2),
                (2000, "urbanhuro", 500, 1),
            ]
        );
        let two = &rows[3];
        assert_eq!(two.overdue_per_hour.0, 2.0);
        assert!((two.overdue_per_hour.1 - 2f64.sqrt()).abs() < 1e-12);
        assert_eq!(two.courier_income_per_hour.0, 4.5);
        assert!((two.courier_income_per_hour.1 - 0.5f64.sqrt()).abs() < 1e-12);
        assert_eq!(two.courier_revenue_per_hour, 5.5);
        assert!((two.coverage_ceiling_share - 0.15).abs() < 1e-12);
        assert_eq!(rows[0].overdue_per_hour, (8.0, 0.0), "one seed: sd 0");
        let text = load_csv(&rows);
        let mut lines = text.lines();
        assert_eq!(lines.next(), Some(LOAD_COLUMNS.join(",").as_str()));
        assert_eq!(
            lines.nth(3),
            Some("2000,fastd,500,2,2.0000,1.4142,4.5000,0.7071,5.5000,0.1500")
        );
        assert_eq!(text.lines().count(), 6);
    }

    #[test]
    fn figure_has_one_series_per_model_and_two_panels() {
        let points = vec![
            (1000, vec![row("urbanhuro", 500, 1, 9.0, 7.0)]),
            (2000, vec![row("urbanhuro", 500, 1, 2.0, 6.0)]),
        ];
        let rows = aggregate(&points);
        let panels = figure_panels(&rows);
        assert_eq!(panels.len(), 2);
        assert_eq!(panels[0].series.len(), 1);
        assert_eq!(panels[0].series[0].0, "UrbanHuRo");
        assert_eq!(panels[0].series[0].1, vec![(1000.0, 9.0), (2000.0, 2.0)]);
        assert_eq!(panels[1].series[0].1, vec![(1000.0, 7.0), (2000.0, 6.0)]);
        let dir = tempfile::tempdir().unwrap();
        let files = write_curve(dir.path(), &rows).unwrap();
        assert_eq!(files.len(), 3);
        for f in files {
            assert!(std::fs::metadata(&f).unwrap().len() > 0, "{}", f.display());
        }
    }

    #[test]
    fn point_config_sets_the_count_and_drops_load() {
        let text = "[sweep]\nmodels = [\"fastd\"]\nrvs = [10]\nseeds = [1]\n[load]\ncouriers_at_noon = [30, 10]\n";
        let cfg = ExperimentConfig::from_toml_str(text, Path::new("x.toml"), &[]).unwrap();
        assert_eq!(points(&cfg).unwrap(), vec![10, 30]);
        let p = point_config(&cfg, 30);
        assert_eq!(p.scenario.couriers.couriers_at_noon, Some(30));
        assert_eq!(p.load, None);
        assert!(!p.resolved_toml().contains("[load]"));
        let again =
            ExperimentConfig::from_toml_str(&p.resolved_toml(), Path::new("p.toml"), &[]).unwrap();
        assert_eq!(again, p);
        let mut none = cfg.clone();
        none.load = None;
        let e = points(&none).unwrap_err().to_string();
        assert!(e.contains("load.couriers_at_noon"), "{e}");
    }
}
