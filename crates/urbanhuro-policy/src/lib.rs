//! # urbanhuro-policy
//!
//! Decisions for the UrbanHuRo simulator (paper Sec. III-B and IV-A.4): the paper's baselines
//! (`baselines/`), KSubMR order dispatch (`ksubmr/`), robot routers (`routers/`), and the model registry (`models`) that pairs a
//! dispatch rule with a router under one name.
//!
//! Architecture invariant: policies read `&City` and return decisions; they never mutate the
//! world and never touch files or the terminal.

pub mod baselines;
pub mod ksubmr;
pub mod models;
pub mod routers;

pub use models::{build, build_with_solver, dsrqn_checkpoint, BuildError, ModelKind, PolicyConfig};
