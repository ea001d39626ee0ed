//! MDRPLIB suites (`urbanhuro suite`), beyond the paper: the experiment's whole sweep run once per
//! MDRPLIB instance of `[suite] instances` (with `scenario.mdrplib.instance` set to it, under the
//! scenario's `rules`), and, with a judge, every run's exported solution checked by the
//! benchmark's own evaluator (`compute_performance_summary.py`, called as a program; never part
//! of this project).
//!
//! Output in the directory `OUT`:
//!
//! * `OUT/<instance>/`: every record of the instance's sweep, exactly as `urbanhuro run` writes
//!   them (with `mdrp/` and `mdrp.csv` under MDRP rules), and with a judge
//!   `OUT/<instance>/judge/<model>-rvs<N>-seed<S>/`, the evaluator's `feasibility_check.txt` and
//!   (when feasible) `solution_performance.txt`;
//! * `OUT/suite.csv` ([`suite_columns`]): one row per instance and run, this project's metrics
//!   (`mdrp.csv`) and, with a judge, the evaluator's verdict and its figures
//!   (`judge_*`, read from `solution_performance.txt`);
//! * `OUT/suite.md`: per instance and model, orders delivered, click-to-door mean and p90, mean
//!   overage and total payment as the evaluator reports them (this project's own when there is no
//!   judge), the share of delivered orders over the target (this project's: the evaluator does
//!   not print it), and a mean over instances per model.

use crate::config::scenario::MdrpRuleSet;
use crate::config::ExperimentConfig;
use crate::records::display_name;
use crate::records::{self, mdrp_solution_dir, MDRP_COLUMNS};
pub use crate::records::{JUDGE_DIR, SUITE_CSV, SUITE_MD};
use crate::runner::{run_sweep, RunError, RunObserver};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The evaluator's columns of `suite.csv`, after `instance` and the [`MDRP_COLUMNS`] of the run.
pub const JUDGE_COLUMNS: &[&str] = &[
    "judge_verdict",
    "judge_orders_delivered",
    "judge_click_to_door_mean",
    "judge_click_to_door_p90",
    "judge_overage_mean",
    "judge_ready_to_pickup_mean",
    "judge_total_payment",
    "judge_utilization_mean",
    "judge_orders_per_bundle_mean",
];

/// Columns of `suite.csv`: `instance`, the run's `mdrp.csv` columns, then [`JUDGE_COLUMNS`].
pub fn suite_columns() -> Vec<&'static str> {
    std::iter::once("instance")
        .chain(MDRP_COLUMNS.iter().copied())
        .chain(JUDGE_COLUMNS.iter().copied())
        .collect()
}

/// A suite's problem.
#[derive(Debug, thiserror::Error)]
pub enum SuiteError {
    /// No `[suite]` section, or it lists nothing.
    #[error(
        "the experiment has no `[suite]` instances: set `suite.instances` (for example \
         `[suite] instances = [\"../shared/data/mdrplib/instances/0o100t100s1p100\"]`)"
    )]
    NoSuite,
    /// The scenario is not an MDRPLIB one.
    #[error("a suite runs MDRPLIB instances: set `scenario.kind = \"mdrplib\"` and `[scenario.mdrplib]`")]
    NotMdrplib,
    /// A judge was asked for runs that export no solution.
    #[error(
        "the evaluator judges MDRP solutions: runs under scenario.mdrplib.rules = \"urbanhuro\" \
         export none (set rules = \"mdrp\", or run without a judge)"
    )]
    JudgeNeedsMdrpRules,
    /// An instance's sweep failed.
    #[error("instance {instance}: {source}")]
    Run {
        /// The instance.
        instance: String,
        /// Cause.
        source: RunError,
    },
    /// The evaluator could not be run or its output not read.
    #[error("evaluator on {solution}: {message}")]
    Judge {
        /// The solution folder.
        solution: PathBuf,
        /// Cause.
        message: String,
    },
    /// A file could not be written or read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
}

/// The benchmark's evaluator and the Python that runs it (with pandas and numpy).
#[derive(Clone, Debug)]
pub struct Judge {
    /// The interpreter.
    pub python: PathBuf,
    /// `compute_performance_summary.py`.
    pub script: PathBuf,
}

/// What the evaluator said about one solution.
#[derive(Clone, Debug, PartialEq)]
pub struct Judged {
    /// `feasibility_check.txt`.
    pub feasibility: String,
    /// Its figures, when feasible.
    pub performance: Option<Performance>,
}

impl Judged {
    /// Whether the verdict is `FEASIBLE`.
    pub fn feasible(&self) -> bool {
        self.feasibility.trim_end().ends_with("FEASIBLE")
            && !self.feasibility.contains("INFEASIBLE")
    }
}

/// The evaluator's figures from `solution_performance.txt`, as printed (two decimals).
#[derive(Clone, Debug, PartialEq)]
pub struct Performance {
    /// Orders delivered.
    pub orders_delivered: u64,
    /// Orders of the instance.
    pub orders_total: u64,
    /// Total courier payment.
    pub total_payment: String,
    /// Mean click-to-door.
    pub click_to_door_mean: String,
    /// 90th percentile click-to-door.
    pub click_to_door_p90: String,
    /// Mean click-to-door overage over the target.
    pub overage_mean: String,
    /// Mean ready-to-pickup.
    pub ready_to_pickup_mean: String,
    /// Mean courier utilization.
    pub utilization_mean: String,
    /// Mean orders per bundle.
    pub orders_per_bundle_mean: String,
}

/// Reads `solution_performance.txt`: the delivered and payment lines, the order table's `mean`
/// and `90%` rows (columns click-to-door, ready-to-door, ready-to-pickup, click-to-door overage),
/// the courier table's mean utilization (its third column) and the bundle table's mean size.
pub fn parse_performance(text: &str) -> Result<Performance, String> {
    let line = |label: &str| {
        text.lines()
            .find_map(|l| l.trim_start().strip_prefix(label))
            .map(|r| r.split_whitespace().map(str::to_string).collect::<Vec<_>>())
            .ok_or_else(|| format!("no `{label}` line"))
    };
    let delivered = line("number of orders delivered:")?;
    let num = |v: &[String], i: usize, what: &str| {
        v.get(i)
            .cloned()
            .ok_or_else(|| format!("`{what}` has no field {i}"))
    };
    let parse_u = |s: String| s.parse::<u64>().map_err(|e| format!("{s}: {e}"));
    let mean = line("mean")?;
    let p90 = line("90%")?;
    let means: Vec<Vec<String>> = text
        .lines()
        .filter_map(|l| l.trim_start().strip_prefix("mean"))
        .map(|r| r.split_whitespace().map(str::to_string).collect())
        .collect();
    let courier = means.get(1).ok_or("no courier table")?;
    let bundle = means.get(2).ok_or("no bundle table")?;
    Ok(Performance {
        orders_delivered: parse_u(num(&delivered, 0, "delivered")?)?,
        orders_total: parse_u(num(&delivered, 3, "delivered")?)?,
        total_payment: num(&line("total payment:")?, 0, "total payment")?,
        click_to_door_mean: num(&mean, 0, "mean")?,
        click_to_door_p90: num(&p90, 0, "90%")?,
        ready_to_pickup_mean: num(&mean, 2, "mean")?,
        overage_mean: num(&mean, 3, "mean")?,
        utilization_mean: num(courier, 2, "courier mean")?,
        orders_per_bundle_mean: num(bundle, 0, "bundle mean")?,
    })
}

impl Judge {
    /// Runs the evaluator on `solution` (the three files) for `instance`, writing its output into
    /// `out`.
    pub fn evaluate(&self, instance: &Path, solution: &Path, out: &Path) -> Result<Judged, String> {
        std::fs::create_dir_all(out).map_err(|e| e.to_string())?;
        let o = Command::new(&self.python)
            .arg(&self.script)
            .arg(format!("instance_dir={}", instance.display()))
            .arg(format!("input_dir={}", solution.display()))
            .arg(format!("output_dir={}", out.display()))
            .output()
            .map_err(|e| format!("{}: {e}", self.python.display()))?;
        if !o.status.success() {
            return Err(format!(
                "exited with {}: {}",
                o.status,
                String::from_utf8_lossy(&o.stderr)
            ));
        }
        let feasibility = std::fs::read_to_string(out.join("feasibility_check.txt"))
            .map_err(|e| format!("feasibility_check.txt: {e}"))?;
        let performance = match std::fs::read_to_string(out.join("solution_performance.txt")) {
            Ok(t) => Some(parse_performance(&t)?),
            Err(_) => None,
        };
        Ok(Judged {
            feasibility,
            performance,
        })
    }
}

/// The folder of one instance inside the output directory: its directory name.
pub fn instance_out(out: &Path, instance: &Path) -> PathBuf {
    out.join(instance_name(instance))
}

fn instance_name(instance: &Path) -> String {
    instance.file_name().map_or_else(
        || instance.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    )
}

/// One row of `suite.csv`.
#[derive(Clone, Debug)]
struct Row {
    instance: String,
    fields: Vec<String>,
    judged: Option<Judged>,
}

/// Runs the suite into `out` (see the module doc); returns the number of runs and, with a judge,
/// of infeasible solutions.
pub fn run_suite(
    cfg: &ExperimentConfig,
    out: &Path,
    jobs: usize,
    observer: &dyn RunObserver,
    judge: Option<&Judge>,
) -> Result<(usize, usize), SuiteError> {
    let instances = cfg
        .suite
        .as_ref()
        .map(|s| s.instances.clone())
        .filter(|v| !v.is_empty())
        .ok_or(SuiteError::NoSuite)?;
    let Some(base) = cfg.scenario.mdrplib.as_ref() else {
        return Err(SuiteError::NotMdrplib);
    };
    if judge.is_some() && base.rules != MdrpRuleSet::Mdrp {
        return Err(SuiteError::JudgeNeedsMdrpRules);
    }
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| SuiteError::Io { path, source }
    };
    std::fs::create_dir_all(out).map_err(io(out))?;
    std::fs::write(out.join(records::RESOLVED_TOML), cfg.resolved_toml())
        .map_err(io(&out.join(records::RESOLVED_TOML)))?;
    let mut rows = Vec::new();
    let mut infeasible = 0;
    for inst in &instances {
        let mut point = cfg.clone();
        point.suite = None;
        let mut m = base.clone();
        m.instance = inst.clone();
        point.scenario.mdrplib = Some(m);
        let name = instance_name(inst);
        let recs = run_sweep(&point, jobs, observer).map_err(|source| SuiteError::Run {
            instance: name.clone(),
            source,
        })?;
        let dir = instance_out(out, inst);
        records::write_all(&dir, &point, &recs).map_err(io(&dir))?;
        for r in &recs {
            let Some(sol) = &r.mdrp else {
                continue;
            };
            let judged = match judge {
                Some(j) => {
                    let sdir = dir.join(mdrp_solution_dir(r));
                    let jdir = dir
                        .join(JUDGE_DIR)
                        .join(sdir.file_name().expect("a run folder"));
                    let v =
                        j.evaluate(inst, &sdir, &jdir)
                            .map_err(|message| SuiteError::Judge {
                                solution: sdir.clone(),
                                message,
                            })?;
                    infeasible += usize::from(!v.feasible());
                    Some(v)
                }
                None => None,
            };
            rows.push(Row {
                instance: name.clone(),
                fields: records::mdrp_row(r, &sol.metrics),
                judged,
            });
        }
    }
    let csv_path = out.join(SUITE_CSV);
    write_csv(&csv_path, &rows).map_err(io(&csv_path))?;
    let md = out.join(SUITE_MD);
    std::fs::write(&md, suite_markdown(cfg, &rows, judge.is_some())).map_err(io(&md))?;
    Ok((rows.len(), infeasible))
}

fn write_csv(path: &Path, rows: &[Row]) -> std::io::Result<()> {
    let mut w = csv::Writer::from_path(path).map_err(std::io::Error::other)?;
    w.write_record(suite_columns())
        .map_err(std::io::Error::other)?;
    for r in rows {
        let mut rec = vec![r.instance.clone()];
        rec.extend(r.fields.iter().cloned());
        match &r.judged {
            Some(j) => {
                rec.push(
                    if j.feasible() {
                        "FEASIBLE"
                    } else {
                        "INFEASIBLE"
                    }
                    .into(),
                );
                match &j.performance {
                    Some(p) => rec.extend([
                        p.orders_delivered.to_string(),
                        p.click_to_door_mean.clone(),
                        p.click_to_door_p90.clone(),
                        p.overage_mean.clone(),
                        p.ready_to_pickup_mean.clone(),
                        p.total_payment.clone(),
                        p.utilization_mean.clone(),
                        p.orders_per_bundle_mean.clone(),
                    ]),
                    None => rec.extend(std::iter::repeat_n(String::new(), JUDGE_COLUMNS.len() - 1)),
                }
            }
            None => rec.extend(std::iter::repeat_n(String::new(), JUDGE_COLUMNS.len())),
        }
        w.write_record(&rec).map_err(std::io::Error::other)?;
    }
    w.flush()
}

/// The Markdown table: one row per instance and run, then the mean over instances per model.
fn suite_markdown(cfg: &ExperimentConfig, rows: &[Row], judged: bool) -> String {
    let mut s = String::new();
    let source = if judged {
        "the official MDRPLIB evaluator's `solution_performance.txt`"
    } else {
        "this project's export (no evaluator was run; bundle size and utilization are then not \
         given)"
    };
    let _ = writeln!(
        s,
        "# {}: MDRPLIB suite\n\nDelivered, click-to-door (CtD, minutes) mean and p90, mean overage \
         over the 40-minute target, mean orders per bundle, mean courier utilization and total \
         payment from {source}; the share of delivered orders over the target is this project's \
         count (the evaluator does not print it). Couriers only (the benchmark has no robots).\n",
        cfg.name
    );
    let _ = writeln!(
        s,
        "| instance | model | RVs | verdict | delivered | CtD mean | CtD p90 | over target | mean overage | orders / bundle | utilization | payment |\n|---|---|---|---|---|---|---|---|---|---|---|---|"
    );
    let num = |x: &str| x.parse::<f64>().unwrap_or(f64::NAN);
    // Per (model, rvs): (delivered, total, sums of mean, p90, share, overage, bundle, util, pay; instances).
    type Acc = (String, String, u64, u64, [f64; 7], u32);
    let mut means: Vec<Acc> = Vec::new();
    for r in rows {
        let f = &r.fields;
        let (model, rvs) = (&f[0], &f[1]);
        let perf = r.judged.as_ref().and_then(|j| j.performance.clone());
        let verdict = match &r.judged {
            Some(j) if j.feasible() => "FEASIBLE",
            Some(_) => "INFEASIBLE",
            None => "not judged",
        };
        let share = num(&f[7]);
        let (delivered, total) = (
            f[4].parse::<u64>().unwrap_or(0),
            f[3].parse::<u64>().unwrap_or(0),
        );
        let v = match &perf {
            Some(p) => [
                num(&p.click_to_door_mean),
                num(&p.click_to_door_p90),
                100.0 * share,
                num(&p.overage_mean),
                num(&p.orders_per_bundle_mean),
                num(&p.utilization_mean),
                num(&p.total_payment),
            ],
            None => [
                num(&f[5]),
                num(&f[6]),
                100.0 * share,
                f64::NAN,
                f64::NAN,
                f64::NAN,
                num(&f[8]),
            ],
        };
        let (delivered, total) = match &perf {
            Some(p) => (p.orders_delivered, p.orders_total),
            None => (delivered, total),
        };
        let _ = writeln!(
            s,
            "| {} | {} | {rvs} | {verdict} | {delivered} / {total} | {:.2} | {:.2} | {:.1} % | {:.2} | {:.2} | {:.2} | {:.2} |",
            r.instance,
            display_name(model),
            v[0],
            v[1],
            v[2],
            v[3],
            v[4],
            v[5],
            v[6]
        );
        match means.iter_mut().find(|a| &a.0 == model && &a.1 == rvs) {
            Some(a) => {
                a.2 += delivered;
                a.3 += total;
                for (x, y) in a.4.iter_mut().zip(v) {
                    *x += y;
                }
                a.5 += 1;
            }
            None => means.push((model.clone(), rvs.clone(), delivered, total, v, 1)),
        }
    }
    let _ = writeln!(
        s,
        "\nMean over the instances (undelivered: pooled over them):\n\n| model | RVs | instances | undelivered | CtD mean | CtD p90 | over target | mean overage | orders / bundle | utilization | payment |\n|---|---|---|---|---|---|---|---|---|---|---|"
    );
    for (model, rvs, delivered, total, acc, k) in &means {
        let k = f64::from(*k);
        let undelivered = 100.0 * total.saturating_sub(*delivered) as f64 / (*total).max(1) as f64;
        let _ = writeln!(
            s,
            "| {} | {rvs} | {k} | {undelivered:.2} % | {:.2} | {:.2} | {:.1} % | {:.2} | {:.2} | {:.2} | {:.2} |",
            display_name(model),
            acc[0] / k,
            acc[1] / k,
            acc[2] / k,
            acc[3] / k,
            acc[4] / k,
            acc[5] / k,
            acc[6] / k
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn performance_is_read_from_the_evaluator_s_layout() {
        let text = "number of orders delivered: 505 out of 505\ntotal payment: 5340.00\n\
                    proportion of couriers receiving minimum guaranteed compensation: 0.28\n\n\n\
                    \x20      click-to-door  ready-to-door  ready-to-pickup  click-to-door overage\n\
                    count         505.00         505.00           505.00                 505.00\n\
                    mean           33.09          16.06             4.15                   1.30\n\
                    std             9.09           8.05             6.43                   3.70\n\
                    90%            44.00          27.00            13.60                   4.00\n\n\
                    \x20      orders_per_hour  bundles_per_hour  utilization\n\
                    mean 1.00 0.90 0.55\n\n\x20      orders_per_bundle\nmean 1.06\n";
        let p = parse_performance(text).unwrap();
        assert_eq!(p.orders_delivered, 505);
        assert_eq!(p.orders_total, 505);
        assert_eq!(p.total_payment, "5340.00");
        assert_eq!(p.click_to_door_mean, "33.09");
        assert_eq!(p.click_to_door_p90, "44.00");
        assert_eq!(p.ready_to_pickup_mean, "4.15");
        assert_eq!(p.overage_mean, "1.30");
        assert_eq!(p.utilization_mean, "0.55");
        assert_eq!(p.orders_per_bundle_mean, "1.06");
        assert!(parse_performance("nothing").is_err());
    }
}
