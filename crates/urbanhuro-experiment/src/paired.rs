//! UrbanHuRo against every other model of a sweep, paired by seed (paper Sec. IV-B, "overall
//! comparison", with the uncertainty the paper does not give): per model and fleet size, over the
//! seeds both ran, the mean of UrbanHuRo's overdue orders per hour minus the model's, of
//! UrbanHuRo's coverage (cell-hours) over the model's, and of UrbanHuRo's courier income over the
//! model's, each with a two-sided 95 % Student-t interval over the seeds (the seeds share the
//! city, orders and robot starts, so the pairs are the unit). An interval that leaves out 0 (for
//! a difference) or 1 (for a ratio) says the two models differ beyond the seeds' noise.
//!
//! Written by `urbanhuro report` (and every run) as `paired.md` when the sweep holds `urbanhuro`
//! and another model on at least two common seeds.

use crate::records::{display_name, Records, SummaryRow};
use statrs::distribution::{ContinuousCDF, StudentsT};
use std::collections::BTreeMap;

/// Per ((model rank, model), fleet size): UrbanHuRo's overdue-per-hour difference, coverage ratio
/// and income ratio, one entry per common seed.
type Pairs = BTreeMap<((usize, String), u64), [Vec<f64>; 3]>;

/// Mean and half-width of the two-sided 95 % Student-t interval of `v` (`None` below 2 values).
pub fn mean_ci95(v: &[f64]) -> Option<(f64, f64)> {
    let n = v.len();
    if n < 2 {
        return None;
    }
    let mean = v.iter().sum::<f64>() / n as f64;
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    let t = StudentsT::new(0.0, 1.0, (n - 1) as f64)
        .expect("positive degrees of freedom")
        .inverse_cdf(0.975);
    Some((mean, t * (var / n as f64).sqrt()))
}

/// `mean [lo, hi]`, and a star where the interval leaves out `null`.
fn cell((mean, half): (f64, f64), null: f64, digits: usize) -> String {
    let star = if mean - half > null || mean + half < null {
        " *"
    } else {
        ""
    };
    format!(
        "{mean:.digits$} [{:.digits$}, {:.digits$}]{star}",
        mean - half,
        mean + half
    )
}

/// `paired.md`, or `None` when the sweep has no model to pair with `urbanhuro`.
pub fn paired_markdown(rec: &Records, title: &str) -> Option<String> {
    let mut by: BTreeMap<(&str, u64, u64), &SummaryRow> = BTreeMap::new();
    for r in &rec.summary {
        by.insert((r.model.as_str(), r.rvs, r.seed), r);
    }
    let mut rows = Pairs::new();
    for (&(m, rvs, seed), r) in &by {
        if m == "urbanhuro" {
            continue;
        }
        let Some(u) = by.get(&("urbanhuro", rvs, seed)) else {
            continue;
        };
        let e = rows
            .entry((crate::records::model_rank(m), rvs))
            .or_default();
        e[0].push(u.overdue_per_hour - r.overdue_per_hour);
        e[1].push(u.coverage_cells / r.coverage_cells.max(1.0));
        e[2].push(u.courier_income_per_hour / r.courier_income_per_hour);
    }
    rows.retain(|_, v| v[0].len() >= 2);
    if rows.is_empty() {
        return None;
    }
    let mut out = format!(
        "# UrbanHuRo against each model, paired by seed ({title})\n\n\
         Per fleet size, over the seeds both models ran: the mean of UrbanHuRo's overdue orders \
         per hour minus the model's, of UrbanHuRo's coverage (cell-hours, all agents) over the \
         model's, and of UrbanHuRo's courier income over the model's, each with its two-sided \
         95 % Student-t interval over the seeds. `*`: the interval leaves out 0 (difference) or \
         1 (ratio), so the two differ beyond the seeds' noise.\n\n\
         | Model | RVs | seeds | overdue / h, UrbanHuRo minus model | coverage, UrbanHuRo / model | courier income, UrbanHuRo / model |\n\
         |---|---:|---:|---:|---:|---:|\n"
    );
    for (((_, m), rvs), v) in &rows {
        let [od, cov, inc] = v
            .each_ref()
            .map(|s| mean_ci95(s).expect("two or more seeds"));
        out.push_str(&format!(
            "| {} | {rvs} | {} | {} | {} | {} |\n",
            display_name(m),
            v[0].len(),
            cell(od, 0.0, 2),
            cell(cov, 1.0, 4),
            cell(inc, 1.0, 4),
        ));
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The interval of a small sample: mean 5, sd sqrt(8/3), n = 4 gives t(3) = 3.1824 and a
    /// half width of 3.1824 x sd / 2.
    #[test]
    fn the_interval_is_the_student_t_one() {
        let (m, h) = mean_ci95(&[3.0, 5.0, 5.0, 7.0]).unwrap();
        let sd = (8.0f64 / 3.0).sqrt();
        assert!((m - 5.0).abs() < 1e-12);
        assert!((h - 3.182_446 * sd / 2.0).abs() < 1e-5, "{h}");
        assert_eq!(mean_ci95(&[1.0]), None);
        assert_eq!(cell((1.0, 0.5), 0.0, 1), "1.0 [0.5, 1.5] *");
        assert_eq!(cell((1.0, 1.5), 0.0, 1), "1.0 [-0.5, 2.5]");
    }
}
