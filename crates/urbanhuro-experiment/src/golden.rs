//! The golden run: a small experiment with fixed seeds whose `summary.csv` (every
//! metric and the event-log hash of every run, without the wall-clock column) is stored in the
//! repository. `urbanhuro golden` reruns it and fails on any difference; `urbanhuro golden
//! --bless` rewrites the stored file after an intended change of results (commit it with the
//! change and say why).

use crate::records::summary_csv;
use crate::runner::{run_sweep, Quiet};
use crate::ExperimentConfig;
use std::path::Path;

/// The deterministic part of a `summary.csv`: every column except `wall_s`.
pub fn deterministic_summary(summary_csv: &str) -> String {
    let mut lines = summary_csv.lines();
    let Some(header) = lines.next() else {
        return String::new();
    };
    let wall = header.split(',').position(|h| h == "wall_s");
    let keep = |l: &str| {
        l.split(',')
            .enumerate()
            .filter(|(i, _)| Some(*i) != wall)
            .map(|(_, f)| f)
            .collect::<Vec<_>>()
            .join(",")
    };
    let mut out = String::new();
    for l in std::iter::once(header).chain(lines) {
        out.push_str(&keep(l));
        out.push('\n');
    }
    out
}

/// Runs `cfg` (with `jobs` parallel runs: never changes results) and returns its deterministic
/// summary.
pub fn golden_summary(cfg: &ExperimentConfig, jobs: usize) -> anyhow::Result<String> {
    let records = run_sweep(cfg, jobs, &Quiet)?;
    Ok(deterministic_summary(&summary_csv(&records)))
}

/// Compares `actual` with the stored `expected` text, matching rows by (model, rvs, seed) and
/// columns by name; `Err` names the columns only in one of them (a stored file from before a
/// column was added or renamed fails: re-bless it), rows only in one of them and every differing
/// field of the columns both have as `model,rvs,seed column: expected -> actual` (the first 60
/// lines, then a count).
pub fn compare(expected: &str, actual: &str) -> Result<(), String> {
    if expected == actual {
        return Ok(());
    }
    let split = |text: &str| -> (String, Vec<(String, Vec<String>)>) {
        let mut lines = text.lines();
        let header = lines.next().unwrap_or("").to_string();
        let rows = lines
            .map(|l| {
                let f: Vec<String> = l.split(',').map(str::to_string).collect();
                (f.iter().take(3).cloned().collect::<Vec<_>>().join(","), f)
            })
            .collect();
        (header, rows)
    };
    let ((he, re), (ha, ra)) = (split(expected), split(actual));
    let mut out: Vec<String> = Vec::new();
    let (cols_e, cols_a): (Vec<&str>, Vec<&str>) =
        (he.split(',').collect(), ha.split(',').collect());
    if he != ha {
        let only = |a: &[&str], b: &[&str]| {
            a.iter()
                .filter(|c| !b.contains(c))
                .copied()
                .collect::<Vec<_>>()
                .join(", ")
        };
        let (gone, new) = (only(&cols_e, &cols_a), only(&cols_a, &cols_e));
        out.push(format!("columns differ:\n  expected {he}\n  actual   {ha}"));
        if !gone.is_empty() {
            out.push(format!("  columns missing from this run: {gone}"));
        }
        if !new.is_empty() {
            out.push(format!("  new columns, not in the stored summary: {new}"));
        }
    }
    // (index in expected, index in actual, name) of every column both have.
    let shared: Vec<(usize, usize, &str)> = cols_e
        .iter()
        .enumerate()
        .filter_map(|(i, c)| cols_a.iter().position(|x| x == c).map(|j| (i, j, *c)))
        .collect();
    for (key, fe) in &re {
        match ra.iter().find(|(k, _)| k == key) {
            None => out.push(format!("  {key}: row missing from this run")),
            Some((_, fa)) => {
                for &(i, j, col) in &shared {
                    let (x, y) = (fe.get(i), fa.get(j));
                    if x != y {
                        let show =
                            |v: Option<&String>| v.map_or("(none)", |v| v.as_str()).to_string();
                        out.push(format!("  {key} {col}: {} -> {}", show(x), show(y)));
                    }
                }
            }
        }
    }
    for (key, _) in &ra {
        if !re.iter().any(|(k, _)| k == key) {
            out.push(format!("  {key}: new row, not in the stored summary"));
        }
    }
    if out.is_empty() {
        out.push("  rows are the same but in another order or with other line endings".into());
    }
    let more = out.len().saturating_sub(60);
    out.truncate(60);
    if more > 0 {
        out.push(format!("  ... and {more} more differences"));
    }
    Err(out.join("\n") + "\n")
}

/// Checks (or with `bless`, rewrites) the stored golden summary at `expected_path`.
pub fn check_or_bless(
    cfg: &ExperimentConfig,
    expected_path: &Path,
    bless: bool,
    jobs: usize,
) -> anyhow::Result<()> {
    let actual = golden_summary(cfg, jobs)?;
    if bless {
        std::fs::write(expected_path, &actual)
            .map_err(|e| anyhow::anyhow!("writing {}: {e}", expected_path.display()))?;
        return Ok(());
    }
    let expected = std::fs::read_to_string(expected_path).map_err(|e| {
        anyhow::anyhow!(
            "reading the golden summary {}: {e} (create it with `urbanhuro golden --bless`)",
            expected_path.display()
        )
    })?;
    compare(&expected, &actual).map_err(|diff| {
        anyhow::anyhow!(
            "the golden run differs from {}:\n{diff}if the change of results is intended, run \
             `urbanhuro golden --bless` and commit the file with the reason",
            expected_path.display()
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The golden experiment runs every model this build knows, in table order.
    #[test]
    fn the_golden_run_covers_every_model() {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../experiments/golden.toml");
        let cfg = crate::ExperimentConfig::load(&path, &[]).expect("golden.toml loads");
        let all: Vec<urbanhuro_policy::ModelKind> = urbanhuro_policy::ModelKind::all().collect();
        assert_eq!(cfg.models(), all);
    }

    #[test]
    fn wall_clock_column_is_dropped_and_differences_are_named() {
        let a = "model,rvs,seed,wall_s,overdue\nfastd,20,1,0.5,3\n";
        let b = "model,rvs,seed,wall_s,overdue\nfastd,20,1,9.9,4\n";
        assert_eq!(
            deterministic_summary(a),
            "model,rvs,seed,overdue\nfastd,20,1,3\n"
        );
        let (da, db) = (deterministic_summary(a), deterministic_summary(b));
        assert!(compare(&da, &da).is_ok());
        let err = compare(&da, &db).unwrap_err();
        assert!(err.contains("fastd,20,1 overdue: 3 -> 4"), "{err}");
        let err = compare(&da, "model,rvs,seed,overdue\n").unwrap_err();
        assert!(err.contains("fastd,20,1: row missing"), "{err}");
        let err = compare(&da, &format!("{da}highs,20,1,0\n")).unwrap_err();
        assert!(err.contains("highs,20,1: new row"), "{err}");
    }

    /// Columns are matched by name: a new column is named as such, and the fields of the
    /// columns both files have are compared where they are, not by position.
    #[test]
    fn new_and_moved_columns_are_named_and_shared_ones_compared() {
        let stored = "model,rvs,seed,overdue,income\nfastd,20,1,3,5.0\n";
        let now = "model,rvs,seed,income,overdue,overdue_per_hour\nfastd,20,1,4.5,3,1.5\n";
        let err = compare(stored, now).unwrap_err();
        assert!(
            err.contains("new columns, not in the stored summary: overdue_per_hour"),
            "{err}"
        );
        assert!(err.contains("fastd,20,1 income: 5.0 -> 4.5"), "{err}");
        assert!(!err.contains("overdue: "), "{err}");
        let err = compare(now, stored).unwrap_err();
        assert!(
            err.contains("columns missing from this run: overdue_per_hour"),
            "{err}"
        );
    }
}
