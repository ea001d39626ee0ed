//! # urbanhuro-sim
//!
//! The world of UrbanHuRo (paper Sec. II and III-A; `model-spec.md` sections 1-4): a grid of
//! square cells over a city, 1-minute slots, human couriers with shifts and capacity that follow
//! their fastest routes and sense passively, robot vehicles (RVs) moved by a routing policy,
//! orders with pickup, drop-off, deadline and fee, sensing with a memory per cell, the delivery
//! reward of Eq. (1), the sensing reward of Eq. (2), an event stream and metrics from events.
//!
//! Architecture invariant: this crate knows no policy, no file format, no terminal and no neural
//! network library. Policies reach it only through the traits in [`policy`].

pub mod city;
pub mod config;
pub mod events;
pub mod grid;
mod index;
pub mod mdrp;
pub mod metrics;
pub mod policy;
pub mod reward;
pub mod route_table;
pub mod run;
pub mod scenario;
pub mod sim;
pub mod streets;
pub mod tally;
pub mod territories;

pub use city::{Agent, AgentKind, City, Nearby, Order, OrderState};
pub use config::{ConfigError, RewardConfig, SimConfig};
pub use events::{AgentIdx, Event, EventHasher, OrderIdx, RejectReason};
pub use grid::{CellId, CourierRoads, Dir, Grid, GridPath, Landmarks, StreetLattice};
pub use mdrp::{BundlePlan, MdrpOrder, MdrpPoint, MdrpRules, MdrpState, Place};
pub use metrics::{CourierPay, HeatMap, HourMetrics, MetricsCollector, RunMetrics};
pub use policy::{
    Assignment, DispatchPolicy, Model, MoveFeedback, Mover, RoutingPolicy, SensingValue,
};
pub use route_table::RouteTable;
pub use run::{check_conservation, run_to_end, run_until, ConservationError, RunOutcome};
pub use scenario::{CourierSpec, Environment, OrderSpec, Scenario, ScenarioError};
pub use sim::{OrderCounts, SimError, Simulator, SlotTiming};
pub use tally::{SensingTally, TALLY_BLOCK};
pub use territories::{Territories, NO_TERRITORY};
