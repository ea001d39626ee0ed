//! # urbanhuro-bench
//!
//! Benchmark fixtures and measurements, kept out of the library crates: the geometric dispatch
//! instance and the KSubMR-against-exact report ([`dispatch`], paper Sec. III-B.2), which
//! `urbanhuro bench dispatch`, the criterion bench `benches/dispatch.rs` and the distributed
//! driver's tests use; and the whole-run benchmarks of the simulator, roads and trajectories
//! ([`sim`]) behind `urbanhuro bench`.
//!
//! DSRQN's training and inference benchmarks stay in `urbanhuro_dsrqn::bench`: they time the
//! learner's private training step, which this crate cannot reach.

pub mod dispatch;
pub mod sim;
