//! # urbanhuro-dsrqn
//!
//! DSRQN, the lower layer of UrbanHuRo (paper Sec. III-B.3, Eqs. 8-12; model-spec section 6): a
//! Q-network shared by all robot vehicles that picks one of 8 masked moves per sub-step, trained
//! with DQN (replay, target network, Huber loss, global gradient-norm clipping, Adam,
//! epsilon-greedy) on simulated days with the dispatch layer active, and the sensing value
//! `v_s(o, d) = V_reg(drop-off) - V_reg(current)` it feeds back to dispatch.
//!
//! - [`adam`]: the Adam step and global-norm clipping on the plain weights;
//! - [`features`]: the state vector of one robot;
//! - [`network`]: the MLP on burn and the same MLP as plain matrices with a hand-written forward;
//! - [`replay`]: the replay buffer;
//! - [`router`]: the trained router ([`Dsrqn`], a `RoutingPolicy` + `SensingValue`);
//! - [`train`]: the training loop, generic over the dispatch policy;
//! - [`checkpoint`]: the checkpoint container (exact resume, weights-only export);
//! - [`bench`]: throughput of the training step and of inference, and a fingerprint of the
//!   training arithmetic (`urbanhuro bench train`).
//!
//! Architecture invariant: this crate depends on the simulator and burn only; the dispatch layer
//! comes in as a `DispatchPolicy` factory, so `urbanhuro-policy` can depend on this crate.

pub mod adam;
pub mod bench;
pub mod checkpoint;
pub mod config;
pub mod curve;
pub mod features;
pub mod network;
pub mod replay;
pub mod router;
pub mod train;

pub use checkpoint::{load_policy, CheckpointError};
pub use config::{DsrqnConfig, TrainConfig};
pub use router::Dsrqn;
pub use train::{train, TrainError, TrainObserver, TrainOptions, TrainOutcome};
