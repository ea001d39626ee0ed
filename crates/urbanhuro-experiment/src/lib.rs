//! # urbanhuro-experiment
//!
//! Experiments for UrbanHuRo (paper Sec. IV): typed TOML experiment files with `--set`
//! overrides, the run matrix of a sweep run in parallel, and the raw records (`summary.csv`,
//! `hourly.csv`, `timing.csv`, `resolved.toml`).
//!
//! Architecture invariant: this crate wires scenarios, policies and the simulator together and
//! writes files; it never draws on the terminal (progress goes through [`runner::RunObserver`]).

pub mod config;
pub mod golden;
pub mod plots;
pub mod records;
pub mod report;
pub mod runner;
pub mod scenario_source;

pub use config::{ExperimentConfig, ScenarioConfig, ScenarioKind, SweepConfig};
pub use runner::{plan, run_sweep, RunObserver, RunRecord, RunSpec};
