//! Raw records of a sweep, long format, one observation per row. All output file names are
//! defined here and nowhere else.
//!
//! * `summary.csv`: one row per run. `coverage_cells` = sum over hours of distinct cells sensed in
//!   the hour by any agent (cell-hours); `coverage_normalized` (C_N) = that of the run divided by
//!   the `urbanhuro` run of the same fleet size and seed, empty when that run is not in the sweep;
//!   `overdue` = overdue orders over the whole run window; `courier_income_per_hour` = the
//!   paper's courier income (Sec. IV-A.3): couriers' Eq. (1) revenue minus `sim.overdue_penalty`
//!   per overdue order a courier held, per courier-hour on duty.
//!   Columns after `wall_s` are extra metrics (`overdue_by_couriers`, `overdue_by_rvs`,
//!   `overdue_unassigned`: who held each overdue order when its deadline passed; and, last, the
//!   paper's units: `overdue_per_hour` = `overdue` / hours of the run window (`sim.duration_min`
//!   / 60), Table I's unit; `courier_revenue_per_hour` = couriers' Eq. (1) revenue / courier-hours,
//!   no penalty; `coverage_ceiling_share` = `coverage_cells` / (cells open to some agent x window
//!   hours), 1 = saturated; `dsrqn_checkpoint`, the network a run loaded; then `assigned_late`,
//!   assignments whose agent's plan handed the order over after its deadline from the start,
//!   and `overdue_by_couriers_assigned_late`, `overdue_by_rvs_assigned_late`, the courier- and
//!   robot-held overdue orders among them, the rest of each kind being lost on the way).
//!   `wall_s` is the only non-deterministic column.
//! * `hourly.csv`: one row per run and hour: `overdue` (deadlines passed in the hour),
//!   `coverage_cells` (distinct cells sensed in the hour), `courier_income_per_hour` (the paper's
//!   income in the hour: revenue minus the penalty of the hour's courier-held overdue orders, per
//!   courier-hour), `courier_revenue_per_hour` (revenue only), orders created and delivered,
//!   `rv_coverage_cells`, `delivered_by_rvs` (orders robots delivered in the hour).
//! * `timing.csv`: per run, dispatch and routing wall time per slot (mean, p50, p99), in ms.
//! * `heatmap.csv`: per model, for the sweep's first seed and the fleet size the heat maps show
//!   only ([`heat_fleet`]: all runs would be tens of MB on the default box), and block of 10 x 10
//!   cells:
//!   the cell-hours sensed, the block's open cell-hours and their ratio, `share`.
//! * `resolved.toml`: the configuration with every default filled in.
//! * `load_report.md`, `load_report.json`: what the scenario's input files did (one report per
//!   file, notes, `[sim]` values the inputs replaced); `weather.csv`: the weather series used.
//! * Under MDRP rules (`[scenario.mdrplib] rules = "mdrp"`): `mdrp/<model>-rvs<N>-seed<S>/`, the
//!   run as the three solution files of the MDRPLIB evaluator
//!   (`urbanhuro_data::mdrplib_solution`), and `mdrp.csv`, one row per run with the evaluator's
//!   headline metrics as computed here (orders delivered, click-to-door mean and p90, share over
//!   the target, total courier payment) and what the export leaves out (robot deliveries,
//!   orders of bundles the run ended before delivering).

use crate::config::ExperimentConfig;
use crate::runner::RunRecord;
use std::path::{Path, PathBuf};
use urbanhuro_sim::CourierPay;

/// Table I in Markdown.
pub const TABLE1_MD: &str = "table1.md";
/// Table I in LaTeX.
pub const TABLE1_TEX: &str = "table1.tex";
/// The figure's file stem (`curve.svg`, `curve.png`).
pub const CURVE_FIGURE: &str = "curve";
/// Directory of the finished runs inside a sweep's output directory.
pub const PARTIAL_DIR: &str = "partial";
/// The configuration of a sweep kept for `--resume`, inside `partial/`.
pub const PARTIAL_CONFIG: &str = "config.toml";
/// Per-run table of the suite.
pub const SUITE_CSV: &str = "suite.csv";
/// The suite's Markdown table.
pub const SUITE_MD: &str = "suite.md";
/// Folder of the evaluator's output, inside an instance's folder.
pub const JUDGE_DIR: &str = "judge";
/// What the scenario's input files did (load reports, notes, `[sim]` values replaced), Markdown.
pub const LOAD_REPORT_MD: &str = "load_report.md";
/// The same as JSON.
pub const LOAD_REPORT_JSON: &str = "load_report.json";
/// The hourly weather series used (only with `[scenario.weather]`).
pub const WEATHER_CSV: &str = "weather.csv";
/// The curve file name.
pub const LOAD_CSV: &str = "load.csv";
/// The figure's file stem (`.svg` and `.png`).
pub const LOAD_FIGURE: &str = "load_overdue_income";
/// The training curve (written by `urbanhuro_dsrqn::train`).
pub use urbanhuro_dsrqn::curve::CURVE_CSV;
/// The training's full checkpoint (written by `urbanhuro_dsrqn::train`).
pub use urbanhuro_dsrqn::train::TRAIN_CHECKPOINT as TRAINING_CHECKPOINT;
/// The weights-only export of a training, what `[dsrqn] checkpoint` points at.
pub const TRAINING_WEIGHTS: &str = "dsrqn.ckpt";
/// The evaluation of several training seeds (`urbanhuro train --seeds`).
pub const SEEDS_CSV: &str = "seeds.csv";
/// The same as a Markdown table.
pub const SEEDS_MD: &str = "seeds.md";
/// Folder of the MDRPLIB solution files, one subfolder per run.
pub const MDRP_DIR: &str = "mdrp";
/// Per-run MDRPLIB metrics file name.
pub const MDRP_CSV: &str = "mdrp.csv";
/// Columns of `mdrp.csv`.
pub const MDRP_COLUMNS: &[&str] = &[
    "model",
    "rvs",
    "seed",
    "orders_total",
    "orders_delivered",
    "click_to_door_mean",
    "click_to_door_p90",
    "share_over_target",
    "total_payment",
    "bundles",
    "robot_deliveries",
    "unfinished_orders",
];
/// Summary file name.
pub const SUMMARY_CSV: &str = "summary.csv";
/// Hourly file name.
pub const HOURLY_CSV: &str = "hourly.csv";
/// Timing file name.
pub const TIMING_CSV: &str = "timing.csv";
/// Heat-map file name (cell-hours sensed per 500 m block).
pub const HEATMAP_CSV: &str = "heatmap.csv";
/// UrbanHuRo against each model, paired by seed, with 95 % intervals ([`crate::paired`]).
pub const PAIRED_MD: &str = "paired.md";
/// Resolved configuration file name.
pub const RESOLVED_TOML: &str = "resolved.toml";

/// Columns of `summary.csv`, in order.
pub const SUMMARY_COLUMNS: &[&str] = &[
    "model",
    "rvs",
    "seed",
    "orders_total",
    "delivered_on_time",
    "delivered_late",
    "cancelled",
    "pending_at_end",
    "overdue",
    "coverage_cells",
    "coverage_normalized",
    "courier_income_per_hour",
    "wall_s",
    "rv_coverage_cells",
    "coverage_cells_distinct",
    "delivered_by_couriers",
    "delivered_by_rvs",
    "overdue_by_couriers",
    "overdue_by_rvs",
    "overdue_unassigned",
    "mean_delay_min",
    "rv_idle_share",
    "rejected_decisions",
    "couriers",
    "orders_outside_run",
    "events",
    "event_hash",
    "overdue_per_hour",
    "courier_revenue_per_hour",
    "coverage_ceiling_share",
    "dsrqn_checkpoint",
    "assigned_late",
    "overdue_by_couriers_assigned_late",
    "overdue_by_rvs_assigned_late",
];

/// Columns of `hourly.csv`, in order.
pub const HOURLY_COLUMNS: &[&str] = &[
    "model",
    "rvs",
    "seed",
    "hour",
    "overdue",
    "coverage_cells",
    "courier_income_per_hour",
    "courier_revenue_per_hour",
    "orders_created",
    "orders_delivered",
    "rv_coverage_cells",
    "delivered_by_rvs",
];

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return 0.0;
    }
    let i = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[i]
}

/// Mean, p50 and p99 of a sample.
pub fn stats(mut v: Vec<f64>) -> (f64, f64, f64) {
    v.sort_by(f64::total_cmp);
    let mean = if v.is_empty() {
        0.0
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    };
    (mean, percentile(&v, 0.5), percentile(&v, 0.99))
}

/// Writes every record file of a sweep into `dir`; `resolved.toml` is the configuration that
/// ran ([`crate::runner::effective_config`]: `cfg` with the `[sim]` values the inputs replace).
pub fn write_all(dir: &Path, cfg: &ExperimentConfig, records: &[RunRecord]) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)?;
    let inputs = records.first().and_then(|r| r.inputs.as_deref());
    let ran = crate::runner::effective_config(cfg, inputs);
    std::fs::write(dir.join(RESOLVED_TOML), ran.resolved_toml())?;
    if let Some(inputs) = inputs {
        inputs.write(dir)?;
    }
    write_summary(&dir.join(SUMMARY_CSV), records)?;
    write_hourly(&dir.join(HOURLY_CSV), records)?;
    write_timing(&dir.join(TIMING_CSV), records)?;
    write_mdrp(dir, records)?;
    write_trajectories(dir, records)?;
    write_heatmap(&dir.join(HEATMAP_CSV), records)
}

/// Directory of a sweep's trajectory files (`[record] trajectories`).
pub const TRAJECTORIES_DIR: &str = "trajectories";

fn write_trajectories(dir: &Path, records: &[RunRecord]) -> std::io::Result<()> {
    for r in records {
        if let Some(bytes) = &r.trajectory {
            let d = dir.join(TRAJECTORIES_DIR);
            std::fs::create_dir_all(&d)?;
            let name = crate::trajectory::file_name(&r.spec.label());
            std::fs::write(d.join(name), bytes)?;
        }
    }
    Ok(())
}

/// The solution directory of one run under MDRP rules, relative to the sweep's directory.
pub fn mdrp_solution_dir(r: &RunRecord) -> std::path::PathBuf {
    Path::new(MDRP_DIR).join(r.spec.label().to_string())
}

fn write_mdrp(dir: &Path, records: &[RunRecord]) -> std::io::Result<()> {
    if records.iter().all(|r| r.mdrp.is_none()) {
        return Ok(());
    }
    let mut w = csv::Writer::from_path(dir.join(MDRP_CSV)).map_err(io)?;
    w.write_record(MDRP_COLUMNS).map_err(io)?;
    for r in records {
        let Some(sol) = &r.mdrp else { continue };
        sol.write_dir(&dir.join(mdrp_solution_dir(r)))?;
        w.write_record(mdrp_row(r, &sol.metrics)).map_err(io)?;
    }
    w.flush()
}

/// The fields of a run's `mdrp.csv` row ([`MDRP_COLUMNS`]).
pub fn mdrp_row(r: &RunRecord, m: &urbanhuro_data::mdrplib_solution::MdrpMetrics) -> Vec<String> {
    vec![
        r.spec.model.name().to_string(),
        r.spec.rvs.to_string(),
        r.spec.seed.to_string(),
        m.orders_total.to_string(),
        m.orders_delivered.to_string(),
        format!("{:.4}", m.click_to_door_mean),
        format!("{:.4}", m.click_to_door_p90),
        format!("{:.4}", m.share_over_target),
        format!("{:.2}", m.total_payment),
        m.bundles.to_string(),
        m.robot_deliveries.to_string(),
        m.unfinished_orders.to_string(),
    ]
}

fn write_heatmap(path: &Path, records: &[RunRecord]) -> std::io::Result<()> {
    let mut w = csv::Writer::from_path(path).map_err(io)?;
    w.write_record([
        "model",
        "rvs",
        "seed",
        "block_x",
        "block_y",
        "cell_hours",
        "open_cell_hours",
        "share",
    ])
    .map_err(io)?;
    let first_seed = records.iter().map(|r| r.spec.seed).min();
    let fleets: Vec<u64> = records.iter().map(|r| r.spec.rvs as u64).collect();
    let fleet = heat_fleet(&fleets);
    for r in records
        .iter()
        .filter(|r| Some(r.spec.seed) == first_seed && r.spec.rvs as u64 == fleet)
    {
        let h = &r.outcome.heat;
        for (i, v) in h.cell_hours.iter().enumerate() {
            let b = i as u32;
            w.write_record([
                r.spec.model.name().to_string(),
                r.spec.rvs.to_string(),
                r.spec.seed.to_string(),
                (b % h.width).to_string(),
                (b / h.width).to_string(),
                v.to_string(),
                (h.open_cells[i] * h.hours).to_string(),
                format!("{:.4}", h.share(i)),
            ])
            .map_err(io)?;
        }
    }
    w.flush()
}

fn io(e: csv::Error) -> std::io::Error {
    std::io::Error::other(e)
}

fn write_summary(path: &Path, records: &[RunRecord]) -> std::io::Result<()> {
    summary_to(csv::Writer::from_path(path).map_err(io)?, records)
}

/// The text `summary.csv` holds for `records`.
pub fn summary_csv(records: &[RunRecord]) -> String {
    let mut buf = Vec::new();
    summary_to(csv::Writer::from_writer(&mut buf), records).expect("writing to memory");
    String::from_utf8(buf).expect("the summary is UTF-8")
}

fn summary_to<W: std::io::Write>(
    mut w: csv::Writer<W>,
    records: &[RunRecord],
) -> std::io::Result<()> {
    w.write_record(SUMMARY_COLUMNS).map_err(io)?;
    for r in records {
        let m = &r.outcome.metrics;
        let reference = records.iter().find(|x| {
            x.spec.model.name() == "urbanhuro"
                && x.spec.rvs == r.spec.rvs
                && x.spec.seed == r.spec.seed
        });
        let cn = reference.map_or(String::new(), |u| {
            let base = u.outcome.metrics.coverage_cells;
            if base == 0 {
                String::new()
            } else {
                format!("{:.4}", m.coverage_cells as f64 / base as f64)
            }
        });
        let c = &r.outcome.counts;
        w.write_record([
            r.spec.model.name().to_string(),
            r.spec.rvs.to_string(),
            r.spec.seed.to_string(),
            c.total.to_string(),
            c.delivered_on_time.to_string(),
            c.delivered_late.to_string(),
            c.cancelled.to_string(),
            c.pending_at_end.to_string(),
            m.overdue.to_string(),
            m.coverage_cells.to_string(),
            cn,
            format!("{:.4}", m.courier_income_per_hour()),
            format!("{:.3}", r.wall_s),
            m.rv_coverage_cells.to_string(),
            m.coverage_cells_distinct.to_string(),
            m.delivered_by_couriers.to_string(),
            m.delivered_by_rvs.to_string(),
            m.overdue_by_couriers.to_string(),
            m.overdue_by_rvs.to_string(),
            m.overdue_unassigned.to_string(),
            format!("{:.4}", m.mean_delay_min()),
            format!("{:.4}", m.rv_idle_share()),
            m.rejected.to_string(),
            r.couriers.to_string(),
            (r.orders_outside_run.0 + r.orders_outside_run.1).to_string(),
            r.outcome.events.to_string(),
            format!("{:016x}", r.outcome.event_hash),
            format!("{:.4}", m.overdue_per_hour()),
            format!("{:.4}", m.courier_revenue_per_hour()),
            format!("{:.4}", m.coverage_ceiling_share()),
            r.dsrqn_checkpoint
                .as_ref()
                .map_or(String::new(), |p| p.display().to_string()),
            m.assigned_late.to_string(),
            m.overdue_by_couriers_assigned_late.to_string(),
            m.overdue_by_rvs_assigned_late.to_string(),
        ])
        .map_err(io)?;
    }
    w.flush()
}

fn write_hourly(path: &Path, records: &[RunRecord]) -> std::io::Result<()> {
    let mut w = csv::Writer::from_path(path).map_err(io)?;
    w.write_record(HOURLY_COLUMNS).map_err(io)?;
    for r in records {
        for h in &r.outcome.hours {
            w.write_record([
                r.spec.model.name().to_string(),
                r.spec.rvs.to_string(),
                r.spec.seed.to_string(),
                h.hour.to_string(),
                h.overdue.to_string(),
                h.coverage_cells.to_string(),
                format!("{:.4}", h.courier_income_per_hour()),
                format!("{:.4}", h.courier_revenue_per_hour()),
                h.orders_created.to_string(),
                h.orders_delivered.to_string(),
                h.rv_coverage_cells.to_string(),
                h.delivered_by_rvs.to_string(),
            ])
            .map_err(io)?;
        }
    }
    w.flush()
}

fn write_timing(path: &Path, records: &[RunRecord]) -> std::io::Result<()> {
    let mut w = csv::Writer::from_path(path).map_err(io)?;
    w.write_record([
        "model",
        "rvs",
        "seed",
        "slots",
        "dispatch_ms_mean",
        "dispatch_ms_p50",
        "dispatch_ms_p99",
        "routing_ms_mean",
        "routing_ms_p50",
        "routing_ms_p99",
        "step_ms_mean",
        "step_ms_p99",
    ])
    .map_err(io)?;
    for r in records {
        let t = &r.outcome.timings;
        let ms = |f: fn(&urbanhuro_sim::SlotTiming) -> f64| {
            t.iter().map(|x| f(x) * 1e3).collect::<Vec<_>>()
        };
        let (dm, d50, d99) = stats(ms(|x| x.dispatch_s));
        let (rm, r50, r99) = stats(ms(|x| x.routing_s));
        let (sm, _, s99) = stats(ms(|x| x.total_s));
        w.write_record([
            r.spec.model.name().to_string(),
            r.spec.rvs.to_string(),
            r.spec.seed.to_string(),
            t.len().to_string(),
            format!("{dm:.3}"),
            format!("{d50:.3}"),
            format!("{d99:.3}"),
            format!("{rm:.3}"),
            format!("{r50:.3}"),
            format!("{r99:.3}"),
            format!("{sm:.3}"),
            format!("{s99:.3}"),
        ])
        .map_err(io)?;
    }
    w.flush()
}

// ---------------------------------------------------------------------------------------------
// Reading records back (for Table I, the plots and the load and suite summaries).

pub use urbanhuro_policy::{display_name, model_rank};

/// A report problem: a missing or malformed record file.
#[derive(Debug, thiserror::Error)]
#[error("{file}: {message}")]
pub struct ReportError {
    /// File.
    pub file: PathBuf,
    /// What is wrong.
    pub message: String,
}

/// One row of `summary.csv` (the columns the report uses).
#[derive(Clone, Debug, PartialEq, serde::Deserialize)]
pub struct SummaryRow {
    /// Model name.
    pub model: String,
    /// Fleet size.
    pub rvs: u64,
    /// Seed.
    pub seed: u64,
    /// Overdue orders over the run.
    pub overdue: f64,
    /// Orders cancelled over the run (never delivered; 0 in records that predate the column).
    #[serde(default)]
    pub cancelled: f64,
    /// Cell-hours sensed.
    pub coverage_cells: f64,
    /// C_N when the `urbanhuro` run is present.
    pub coverage_normalized: Option<f64>,
    /// Courier income per courier-hour (the paper's: revenue minus overdue penalties).
    pub courier_income_per_hour: f64,
    /// Overdue orders per hour of the run window (Table I's unit).
    pub overdue_per_hour: f64,
    /// Couriers' Eq. (1) revenue per courier-hour (no penalty).
    pub courier_revenue_per_hour: f64,
    /// Cell-hours sensed / (cells open to some agent x window hours).
    pub coverage_ceiling_share: f64,
}

/// One row of `hourly.csv`.
#[derive(Clone, Debug, PartialEq, serde::Deserialize)]
pub struct HourlyRow {
    /// Model name.
    pub model: String,
    /// Fleet size.
    pub rvs: u64,
    /// Seed.
    pub seed: u64,
    /// Hour since the scenario start.
    pub hour: u64,
    /// Overdue orders in the hour.
    pub overdue: f64,
    /// Distinct cells sensed in the hour.
    pub coverage_cells: f64,
    /// Courier income per courier-hour in the hour.
    pub courier_income_per_hour: f64,
}

/// One row of `heatmap.csv`.
#[derive(Clone, Debug, PartialEq, serde::Deserialize)]
pub struct HeatRow {
    /// Model name.
    pub model: String,
    /// Fleet size.
    pub rvs: u64,
    /// Seed.
    pub seed: u64,
    /// Block column.
    #[serde(rename = "block_x")]
    pub x: u32,
    /// Block row.
    #[serde(rename = "block_y")]
    pub y: u32,
    /// Cell-hours sensed in the block.
    pub cell_hours: f64,
    /// The block's open cell-hours (open cells x clock hours of the window).
    pub open_cell_hours: f64,
    /// `cell_hours / open_cell_hours` (0 for a block with no open cell).
    pub share: f64,
}

/// Records read back from a run directory.
#[derive(Clone, Debug, Default)]
pub struct Records {
    /// `summary.csv`.
    pub summary: Vec<SummaryRow>,
    /// `hourly.csv`.
    pub hourly: Vec<HourlyRow>,
    /// `heatmap.csv` (empty when absent).
    pub heat: Vec<HeatRow>,
}

/// Reads the rows of a CSV file with a header (serde through the `csv` crate; columns the row
/// type does not name are ignored). Errors name the file, the line and the column.
fn read_csv<T: serde::de::DeserializeOwned>(path: &Path) -> Result<Vec<T>, ReportError> {
    let err = |message: String| ReportError {
        file: path.to_path_buf(),
        message,
    };
    let mut r = csv::Reader::from_path(path).map_err(|e| err(e.to_string()))?;
    let header = r.headers().map_err(|e| err(e.to_string()))?.clone();
    r.deserialize()
        .map(|row| {
            row.map_err(|e| match e.kind() {
                csv::ErrorKind::Deserialize { pos, err: de } => {
                    let line = pos.as_ref().map_or(0, |p| p.line());
                    match de.field().and_then(|i| header.get(i as usize)) {
                        Some(name) => err(format!("line {line}: column `{name}`: {}", de.kind())),
                        None => err(format!("line {line}: {}", de.kind())),
                    }
                }
                _ => err(e.to_string()),
            })
        })
        .collect()
}

impl Records {
    /// Reads the records of a run directory.
    pub fn read(dir: &Path) -> Result<Records, ReportError> {
        let heat = dir.join(HEATMAP_CSV);
        Ok(Records {
            summary: read_csv(&dir.join(SUMMARY_CSV))?,
            hourly: read_csv(&dir.join(HOURLY_CSV))?,
            heat: if heat.is_file() {
                read_csv(&heat)?
            } else {
                Vec::new()
            },
        })
    }

    /// Models present, in paper order.
    pub fn models(&self) -> Vec<String> {
        let mut m: Vec<String> = self.summary.iter().map(|r| r.model.clone()).collect();
        m.sort_by_key(|x| model_rank(x));
        m.dedup();
        m
    }

    /// Fleet sizes present, ascending.
    pub fn fleet_sizes(&self) -> Vec<u64> {
        let mut v: Vec<u64> = self.summary.iter().map(|r| r.rvs).collect();
        v.sort_unstable();
        v.dedup();
        v
    }
}

/// The fleet size the heat maps show among the sweep's sorted fleet sizes `rvs`: 1,000 robots
/// when the sweep has it, else the largest (the only fleet `heatmap.csv` keeps).
pub fn heat_fleet(rvs: &[u64]) -> u64 {
    if rvs.contains(&1000) {
        1000
    } else {
        rvs.iter().copied().max().unwrap_or(0)
    }
}

/// Mean and sample standard deviation (0 for one value).
pub fn mean_sd(v: &[f64]) -> Option<(f64, f64)> {
    if v.is_empty() {
        return None;
    }
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let sd = if v.len() > 1 {
        (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
    } else {
        0.0
    };
    Some((mean, sd))
}
