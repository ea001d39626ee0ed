//! # urbanhuro-experiment
//!
//! Experiments for UrbanHuRo (paper Sec. IV): typed TOML experiment files with `--set`
//! overrides, the run matrix of a sweep run in parallel, and the raw records (`summary.csv`,
//! `hourly.csv`, `timing.csv`, `resolved.toml`), and load experiments ([`load`]: the sweep once
//! per courier count, collected into `load.csv` and a figure).
//!
//! Architecture invariant: this crate wires scenarios, policies and the simulator together and
//! writes files; it never draws on the terminal (progress goes through [`runner::RunObserver`]).

pub mod config;
pub mod dispatch_env;
pub mod fleet_env;
pub mod frame;
pub mod golden;
pub mod load;
pub mod mdrp_suite;
pub mod paired;
pub mod partial;
pub mod plots;
pub mod records;
pub mod replay;
pub mod report;
pub mod runner;
pub mod scenario;
pub mod training;
pub mod training_curve;
pub mod trajectory;

pub use config::{ExperimentConfig, LoadConfig, ScenarioConfig, ScenarioKind, SweepConfig};
pub use runner::{plan, run_sweep, RunObserver, RunRecord, RunSpec};
