//! The golden run (issue 9): a small experiment with fixed seeds whose `summary.csv` (every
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

/// Compares `actual` with the stored `expected` text, matching rows by (model, rvs, seed);
/// `Err` lists rows only in one of them and every differing field as
/// `model,rvs,seed column: expected -> actual` (the first 60 lines, then a count).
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
    if he != ha {
        out.push(format!("columns differ:\n  expected {he}\n  actual   {ha}"));
    }
    let header: Vec<&str> = ha.split(',').collect();
    for (key, fe) in &re {
        match ra.iter().find(|(k, _)| k == key) {
            None => out.push(format!("  {key}: row missing from this run")),
            Some((_, fa)) => {
                for (i, (x, y)) in fe.iter().zip(fa).enumerate() {
                    if x != y {
                        let col = header.get(i).copied().unwrap_or("?");
                        out.push(format!("  {key} {col}: {x} -> {y}"));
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
}
