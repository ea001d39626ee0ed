//! The figure of a DSRQN training run (Sec. III-B.3): `curve.csv`, which
//! `urbanhuro_dsrqn::train` writes with one row per episode, drawn as `curve.svg` and
//! `curve.png` in the same directory, three panels by episode: mean reward per transition (the
//! Eq. 2 reward the Q-network learns from), mean Huber loss of the episode's gradient steps, and
//! cells robots sensed while unsensed. `urbanhuro train` calls [`plot_training_curve`] after
//! training; the panels are drawn like the paper's figures ([`crate::plots`]: plotters, DejaVu
//! Sans embedded).

use crate::plots::{panels_chart, LineSpec};
use crate::records::ReportError;
pub use crate::records::{CURVE_CSV, CURVE_FIGURE};
use std::path::{Path, PathBuf};

/// The columns of `curve.csv` drawn, with each panel's title and y-axis label.
const PANELS: [(&str, &str, &str); 3] = [
    (
        "reward_per_transition",
        "Reward per transition",
        "mean reward per closed transition",
    ),
    ("mean_loss", "Loss", "mean Huber loss per gradient step"),
    (
        "rv_fresh_cells",
        "Robot sensing",
        "cells robots sensed while unsensed",
    ),
];

/// Reads `dir/curve.csv` and writes `dir/curve.svg` and `dir/curve.png`: the files written.
pub fn plot_training_curve(dir: &Path) -> Result<Vec<PathBuf>, ReportError> {
    let csv_path = dir.join(CURVE_CSV);
    let series = read_columns(&csv_path)?;
    let specs: Vec<LineSpec> = PANELS
        .iter()
        .zip(series)
        .map(|(&(_, title, y_label), points)| LineSpec {
            title: title.into(),
            x_label: "episode".into(),
            y_label: y_label.into(),
            series: vec![("DSRQN".into(), points)],
            shade: Vec::new(),
        })
        .collect();
    let mut files = Vec::new();
    panels_chart(dir, CURVE_FIGURE, &specs, &mut files)?;
    Ok(files)
}

/// `(episode, value)` points of each column of [`PANELS`], in file order.
fn read_columns(path: &Path) -> Result<Vec<Vec<(f64, f64)>>, ReportError> {
    let fail = |message: String| ReportError {
        file: path.to_path_buf(),
        message,
    };
    let mut rd = csv::Reader::from_path(path).map_err(|e| fail(e.to_string()))?;
    let headers = rd.headers().map_err(|e| fail(e.to_string()))?.clone();
    let column = |name: &str| {
        headers
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| fail(format!("no column `{name}`")))
    };
    let episode = column("episode")?;
    let columns = PANELS
        .iter()
        .map(|&(name, _, _)| column(name))
        .collect::<Result<Vec<_>, _>>()?;
    let mut series = vec![Vec::new(); PANELS.len()];
    for (line, record) in rd.records().enumerate() {
        let record = record.map_err(|e| fail(e.to_string()))?;
        let value = |i: usize| -> Result<f64, ReportError> {
            let text = record.get(i).unwrap_or("");
            text.parse().map_err(|_| {
                fail(format!(
                    "row {}: `{text}` in column `{}` is not a number",
                    line + 1,
                    &headers[i]
                ))
            })
        };
        let x = value(episode)?;
        for (points, &c) in series.iter_mut().zip(&columns) {
            points.push((x, value(c)?));
        }
    }
    Ok(series)
}

#[cfg(test)]
mod tests {
    use super::*;

    const CURVE: &str = "episode,start_minute,transitions,train_steps,epsilon,mean_loss,reward_per_transition,rv_fresh_cells,overdue,rv_delivered
0,420,100,0,0.9,0,0.25,40,3,1
1,720,220,30,0.8,0.12,-0.05,55,2,2
2,1020,350,62,0.7,0.09,0.4,61,0,4
";

    #[test]
    fn draws_every_panel_as_svg_and_png() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join(CURVE_CSV), CURVE).unwrap();
        let files = plot_training_curve(dir.path()).unwrap();
        let names: Vec<_> = files.iter().map(|f| f.file_name().unwrap()).collect();
        assert_eq!(names, ["curve.svg", "curve.png"]);
        let svg = std::fs::read_to_string(dir.path().join("curve.svg")).unwrap();
        for (_, title, _) in PANELS {
            assert!(svg.contains(title), "{title}");
        }
        assert!(
            std::fs::metadata(dir.path().join("curve.png"))
                .unwrap()
                .len()
                > 0
        );
    }

    #[test]
    fn an_empty_curve_still_draws_and_a_missing_column_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let header = CURVE.lines().next().unwrap();
        std::fs::write(dir.path().join(CURVE_CSV), format!("{header}\n")).unwrap();
        assert_eq!(plot_training_curve(dir.path()).unwrap().len(), 2);
        std::fs::write(dir.path().join(CURVE_CSV), "episode,mean_loss\n0,1\n").unwrap();
        let err = plot_training_curve(dir.path()).unwrap_err();
        assert!(err.message.contains("reward_per_transition"), "{err}");
    }
}
