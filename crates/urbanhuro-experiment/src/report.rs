//! The paper's evidence rebuilt from raw records only (Sec. IV-B): Table I as Markdown and LaTeX
//! (per model and fleet size, mean over seeds with the sample standard deviation) and the figures
//! of [`crate::plots`]. Table I is in the paper's units:
//!
//! * overdue orders per hour (the mean over the run's hours, as the paper's Table I), with the
//!   day's figure (24 x per hour) beside it, and the orders cancelled in the run where there
//!   are any;
//! * normalized coverage C_N, with the coverage ceiling share beside it (cell-hours over every
//!   open cell sensed every hour: near 100 % the coverage figure is saturated);
//! * courier income as the paper defines it (revenue minus overdue penalties, per courier-hour),
//!   with the revenue alone beside it.
//!
//! `urbanhuro report <run-dir>` calls [`build_report`] on a directory written by `urbanhuro run`
//! (it needs the `summary.csv` columns `overdue_per_hour`, `courier_revenue_per_hour` and
//! `coverage_ceiling_share`); nothing is re-simulated.

use crate::records::{display_name, mean_sd, Records, ReportError};
pub use crate::records::{TABLE1_MD, TABLE1_TEX};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The three metric blocks of Table I (each cell: the metric, and in parentheses the figure the
/// header's parentheses name).
pub const TABLE1_METRICS: [&str; 3] = [
    "Overdue Orders per hour (per day)",
    "Coverage C_N (ceiling share)",
    "Courier Income (revenue)",
];

/// [`table1_cells`] key of the coverage ceiling share (shown beside C_N).
pub const TABLE1_CEILING_SHARE: usize = 3;
/// [`table1_cells`] key of the courier revenue per courier-hour (shown beside the income).
pub const TABLE1_REVENUE: usize = 4;
/// [`table1_cells`] key of the orders cancelled in a run (shown beside the overdue orders when
/// the mean is not 0).
pub const TABLE1_CANCELLED: usize = 5;

/// The notes under Table I: what each cell is, in plain units.
pub const TABLE1_NOTES: &str = "Overdue orders: per hour (the mean over the run's hours, as the paper's Table I); in parentheses per day (24 x per hour: the day's total for a one-day run). C_N: coverage (cell-hours, all agents) / UrbanHuRo's on the same seed and fleet; in parentheses the coverage ceiling share, cell-hours / (cells open to some agent x hours of the run): near 100% every cell is sensed every hour and coverage cannot tell models apart. Courier income: the paper's (Sec. IV-A.3), couriers' Eq. (1) revenue minus `sim.overdue_penalty` (see resolved.toml; default 10) per overdue order a courier held, per courier-hour on duty, in CNY per hour; in parentheses the revenue alone per courier-hour.";

/// Per (model, fleet size, metric): the values over seeds. Metrics 0-2 are
/// [`TABLE1_METRICS`] (overdue per hour, C_N, courier income); [`TABLE1_CEILING_SHARE`] and
/// [`TABLE1_REVENUE`] are the figures shown beside C_N and the income.
pub fn table1_cells(rec: &Records) -> BTreeMap<(String, u64, usize), Vec<f64>> {
    let mut cells: BTreeMap<(String, u64, usize), Vec<f64>> = BTreeMap::new();
    for r in &rec.summary {
        let mut push = |k: usize, v: f64| {
            cells
                .entry((r.model.clone(), r.rvs, k))
                .or_default()
                .push(v);
        };
        push(0, r.overdue_per_hour);
        if let Some(cn) = r.coverage_normalized {
            push(1, cn);
        }
        push(2, r.courier_income_per_hour);
        push(TABLE1_CEILING_SHARE, r.coverage_ceiling_share);
        push(TABLE1_REVENUE, r.courier_revenue_per_hour);
        push(TABLE1_CANCELLED, r.cancelled);
    }
    cells
}

/// One cell of Table I: metric `metric` of (model, fleet size), mean ± sd over seeds, and in
/// parentheses the figure its header names (per day, ceiling share, revenue).
fn fmt_cell(
    cells: &BTreeMap<(String, u64, usize), Vec<f64>>,
    model: &str,
    rvs: u64,
    metric: usize,
    tex: bool,
) -> String {
    let get = |k: usize| cells.get(&(model.to_string(), rvs, k));
    let mean = |k: usize| get(k).and_then(|v| mean_sd(v)).map(|(m, _)| m);
    let main = match get(metric).and_then(|v| mean_sd(v).map(|ms| (ms, v.len()))) {
        None => (if tex { "--" } else { "–" }).to_string(),
        Some(((m, sd), n)) => {
            let pm = if tex { " $\\pm$ " } else { " ± " };
            let (a, b) = match metric {
                0 => (format!("{m:.1}"), format!("{sd:.1}")),
                _ => (format!("{m:.2}"), format!("{sd:.2}")),
            };
            if n > 1 {
                format!("{a}{pm}{b}")
            } else {
                a
            }
        }
    };
    let pct = if tex { "\\%" } else { "%" };
    let side = match metric {
        0 => mean(0).map(|m| match mean(TABLE1_CANCELLED).filter(|&c| c > 0.0) {
            Some(c) => format!("{:.0}/day, {c:.0} cancelled", 24.0 * m),
            None => format!("{:.0}/day", 24.0 * m),
        }),
        1 => mean(TABLE1_CEILING_SHARE).map(|c| format!("{:.1}{pct}", 100.0 * c)),
        2 => mean(TABLE1_REVENUE).map(|r| format!("{r:.2}")),
        _ => None,
    };
    match side {
        Some(x) => format!("{main} ({x})"),
        None => main,
    }
}

/// Table I as Markdown.
pub fn table1_markdown(rec: &Records, title: &str) -> String {
    let cells = table1_cells(rec);
    let rvs = rec.fleet_sizes();
    let seeds: std::collections::BTreeSet<u64> = rec.summary.iter().map(|r| r.seed).collect();
    let mut s = format!(
        "# Table I: overall comparison ({title})\n\nMean over {} seed(s) {:?}, ± the sample standard deviation. {TABLE1_NOTES}\n\n",
        seeds.len(),
        seeds
    );
    s.push_str("| Model |");
    for m in TABLE1_METRICS {
        for r in &rvs {
            s.push_str(&format!(" {m} @{r} |"));
        }
    }
    s.push_str("\n|---|");
    for _ in 0..TABLE1_METRICS.len() * rvs.len() {
        s.push_str("---:|");
    }
    s.push('\n');
    for model in rec.models() {
        s.push_str(&format!("| {} |", display_name(&model)));
        for k in 0..TABLE1_METRICS.len() {
            for &r in &rvs {
                s.push_str(&format!(" {} |", fmt_cell(&cells, &model, r, k, false)));
            }
        }
        s.push('\n');
    }
    s
}

/// Table I as a LaTeX `tabular` in the paper's layout (booktabs).
pub fn table1_latex(rec: &Records, title: &str) -> String {
    let cells = table1_cells(rec);
    let rvs = rec.fleet_sizes();
    let n = rvs.len();
    let mut s = String::new();
    s.push_str(&format!(
        "% Table I rebuilt by `urbanhuro report` ({title}); needs \\usepackage{{booktabs}}\n"
    ));
    let seeds: std::collections::BTreeSet<u64> = rec.summary.iter().map(|r| r.seed).collect();
    let notes = format!(
        "Mean over {} seed(s) {:?}, +- the sample standard deviation. {TABLE1_NOTES}",
        seeds.len(),
        seeds
    );
    for line in wrap(&notes, 96) {
        s.push_str(&format!("% {line}\n"));
    }
    s.push_str("\\begin{tabular}{c|");
    for i in 0..TABLE1_METRICS.len() {
        s.push_str(&"c".repeat(n));
        s.push_str(if i + 1 < TABLE1_METRICS.len() {
            "|"
        } else {
            ""
        });
    }
    s.push_str("}\n\\hline\n\\textbf{\\# RVs}");
    for _ in 0..TABLE1_METRICS.len() {
        for r in &rvs {
            s.push_str(&format!(" & \\textbf{{{r}}}"));
        }
    }
    s.push_str(" \\\\\n\\hline\n\\textbf{Models}");
    for (i, m) in TABLE1_METRICS.iter().enumerate() {
        let m = m.replace("C_N", "$\\mathcal{C}_{\\mathcal{N}}$");
        let sep = if i + 1 < TABLE1_METRICS.len() {
            "c|"
        } else {
            "c"
        };
        s.push_str(&format!(
            " & \\multicolumn{{{n}}}{{{sep}}}{{\\textbf{{{m}}}}}"
        ));
    }
    s.push_str(" \\\\\n\\hline\n");
    for model in rec.models() {
        s.push_str(&format!(
            "\\textbf{{{}}}",
            display_name(&model).replace('_', "\\_")
        ));
        for k in 0..TABLE1_METRICS.len() {
            for &r in &rvs {
                s.push_str(&format!(" & {}", fmt_cell(&cells, &model, r, k, true)));
            }
        }
        s.push_str(" \\\\\n");
    }
    s.push_str("\\hline\n\\end{tabular}\n");
    s
}

/// `text` in lines of at most about `width` characters, broken at spaces.
fn wrap(text: &str, width: usize) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    let mut line = String::new();
    for w in text.split_whitespace() {
        if !line.is_empty() && line.len() + 1 + w.len() > width {
            out.push(std::mem::take(&mut line));
        }
        if !line.is_empty() {
            line.push(' ');
        }
        line.push_str(w);
    }
    if !line.is_empty() {
        out.push(line);
    }
    out
}

/// Rebuilds every table and plot of a run directory from its records; returns the files written.
pub fn build_report(dir: &Path, title: &str) -> Result<Vec<PathBuf>, ReportError> {
    let rec = Records::read(dir)?;
    let mut written = Vec::new();
    let write = |name: &str, text: String, written: &mut Vec<PathBuf>| {
        let p = dir.join(name);
        std::fs::write(&p, text).map_err(|e| ReportError {
            file: p.clone(),
            message: e.to_string(),
        })?;
        written.push(p);
        Ok::<(), ReportError>(())
    };
    write(TABLE1_MD, table1_markdown(&rec, title), &mut written)?;
    write(TABLE1_TEX, table1_latex(&rec, title), &mut written)?;
    if let Some(text) = crate::paired::paired_markdown(&rec, title) {
        write(crate::records::PAIRED_MD, text, &mut written)?;
    }
    written.extend(crate::plots::all_plots(dir, &rec)?);
    Ok(written)
}
