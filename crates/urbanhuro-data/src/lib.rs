//! # urbanhuro-data
//!
//! Scenarios for the UrbanHuRo simulator (paper Sec. IV-A.3; `model-spec.md` sections 1-3):
//! the synthetic Shanghai-like default city, loaders for real data, courier supply by hour (`supply`) and food preparation (`preparation`), each with a load report
//! that accounts for every input row.
//!
//! Architecture invariant: this crate builds `urbanhuro_sim::Scenario` values and knows nothing of
//! policies, experiments or the terminal.

pub mod csv_orders;
pub mod eleme;
pub mod eleme_gen;
pub mod mdrplib;
pub mod mdrplib_solution;
pub mod osm;
pub mod overrides;
pub mod place;
pub mod preparation;
pub mod report;
pub mod supply;
pub mod synthetic;
pub(crate) mod table;
pub mod time;
pub mod weather;
