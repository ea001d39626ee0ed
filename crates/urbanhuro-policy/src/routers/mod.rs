//! Robot routers used by the baselines, one file each: SDPR (k-shortest diversified paths; its
//! k = 1 case is the shortest-path router FastD uses), TSMTC (HighS) and REASSIGN (JointDS), and
//! the random walk that DSRQN is compared with; and, beyond the paper, the territory sweep.

pub mod random_walk;
pub mod reassign;
pub mod sdpr;
pub mod shortest;
pub mod territory;
pub mod tsmtc;

use urbanhuro_sim::{CellId, City};

/// Whether cell `c` is worth sensing now: nobody sensed it in the current clock hour (`clock_hour`,
/// what the coverage metric counts, [`City::is_unsensed_this_hour`]) or within the sensing memory
/// (the paper's "unsensed", [`City::is_unsensed`]).
#[inline]
pub fn unsensed(city: &City, c: CellId, clock_hour: bool) -> bool {
    if clock_hour {
        city.is_unsensed_this_hour(c)
    } else {
        city.is_unsensed(c)
    }
}
