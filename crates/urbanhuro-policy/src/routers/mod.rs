//! Robot routers used by the baselines, one file each: SDPR (k-shortest diversified paths; its
//! k = 1 case is the shortest-path router FastD uses), TSMTC (HighS) and REASSIGN (JointDS), and
//! the random walk that DSRQN is compared with. The routers beyond the paper are in
//! [`crate::variants`].

pub mod random_walk;
pub mod reassign;
pub mod sdpr;
pub mod shortest;
pub mod tsmtc;
