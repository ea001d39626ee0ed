//! The training curve (`curve.csv`): one row per episode of DSRQN training (paper Sec. III-B.3),
//! written by [`crate::train`] and drawn by the experiment crate's `training_curve`. The rows are
//! also kept in the checkpoint, so a resumed run continues the same curve.
//!
//! The CSV is formatted by hand (Rust's `Display` for every field) rather than through the csv
//! crate: the crate writes floats in another notation, and this keeps earlier curves' bytes.

/// The training curve's file name in the output directory.
pub const CURVE_CSV: &str = "curve.csv";

use crate::checkpoint::{write_atomic, CheckpointError};
use std::path::Path;

/// One row of the training curve (one episode).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CurveRow {
    /// Episode (0-based).
    pub episode: u32,
    /// First minute of the episode.
    pub start_minute: u32,
    /// Transitions stored so far.
    pub transitions: u64,
    /// Gradient steps so far.
    pub train_steps: u64,
    /// Epsilon at the end of the episode.
    pub epsilon: f64,
    /// Mean Huber loss of the episode's gradient steps.
    pub mean_loss: f64,
    /// Mean reward per transition closed in the episode.
    pub reward_per_transition: f64,
    /// Cells robots sensed while unsensed, in the episode.
    pub rv_fresh_cells: u64,
    /// Orders whose deadline passed undelivered in the episode.
    pub overdue: u64,
    /// Orders robots delivered in the episode.
    pub rv_delivered: u64,
}

const CURVE_HEADER: &str = "episode,start_minute,transitions,train_steps,epsilon,mean_loss,reward_per_transition,rv_fresh_cells,overdue,rv_delivered";

impl CurveRow {
    /// The row as a line of `curve.csv`.
    pub(crate) fn csv(&self) -> String {
        format!(
            "{},{},{},{},{},{},{},{},{},{}",
            self.episode,
            self.start_minute,
            self.transitions,
            self.train_steps,
            self.epsilon,
            self.mean_loss,
            self.reward_per_transition,
            self.rv_fresh_cells,
            self.overdue,
            self.rv_delivered
        )
    }
    /// Reads a line written by `csv` (the checkpoint keeps the curve as these lines).
    pub(crate) fn parse(line: &str) -> Option<CurveRow> {
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != 10 {
            return None;
        }
        Some(CurveRow {
            episode: f[0].parse().ok()?,
            start_minute: f[1].parse().ok()?,
            transitions: f[2].parse().ok()?,
            train_steps: f[3].parse().ok()?,
            epsilon: f[4].parse().ok()?,
            mean_loss: f[5].parse().ok()?,
            reward_per_transition: f[6].parse().ok()?,
            rv_fresh_cells: f[7].parse().ok()?,
            overdue: f[8].parse().ok()?,
            rv_delivered: f[9].parse().ok()?,
        })
    }
}

/// Writes `dir/curve.csv` atomically: the header, then a line per episode.
pub(crate) fn write_curve(dir: &Path, curve: &[CurveRow]) -> Result<(), CheckpointError> {
    let mut text = String::from(CURVE_HEADER);
    text.push('\n');
    for r in curve {
        text.push_str(&r.csv());
        text.push('\n');
    }
    write_atomic(&dir.join(CURVE_CSV), text.as_bytes())
}
