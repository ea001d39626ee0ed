//! # urbanhuro-policy
//!
//! Decisions for the UrbanHuRo simulator (paper Sec. III-B and IV-A.4): the paper's baselines
//! (`baselines/`), KSubMR order dispatch (`ksubmr/`), the baselines' robot routers (`routers/`),
//! the models beyond the paper (`variants/`, one router each), and the model registry (`models`)
//! that pairs a dispatch rule with a router under one name and holds every fact about a model.
//!
//! Architecture invariant: policies read `&City` and return decisions; they never mutate the
//! world and never touch files or the terminal.

pub mod baselines;
pub mod ksubmr;
pub mod models;
pub mod routers;
pub mod variants;

pub use models::{
    build, build_with_solver, display_name, dsrqn_checkpoint, model_rank, BuildError, Family,
    ModelInfo, ModelKind, Network, PolicyConfig, MODELS,
};
