//! The models beyond the paper, one router each (the paper's method and baselines are in
//! [`crate::ksubmr`], [`crate::baselines`] and [`crate::routers`]; DESIGN.md, "Beyond the paper"):
//!
//! - [`territory_sweep`]: each robot sweeps a territory of its own once per clock hour (a
//!   planner, no learning); the model `ksubmr-territory` runs it under KSubMR dispatch.
//! - [`guided_territory`]: the paper's DSRQN whose robots take the territory sweep's moves
//!   first; the model `urbanhuro-guided-territory`.

pub mod guided_territory;
pub mod territory_sweep;
