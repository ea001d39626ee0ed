//! JointDS, "Joint-Delivery and Sensing Efficiency" (paper Sec. IV-A.4, after xiang2021reusing;
//! model-spec section 7): each order goes to the agent with the highest ratio of newly sensed
//! cells to driving distance. Robots are routed by REASSIGN ([`crate::routers::reassign`], after
//! lesmana2019balancing).
//!
//! How this implementation reads the description:
//!
//! - "Newly sensed cells" are the cells of the agent's route for the order (current cell ->
//!   pickup -> drop-off) not sensed within the sensing memory, weighted by sensing weight — the
//!   same route value HighS uses (couriers directly, robots through the routing layer's
//!   `SensingValue`).
//! - "Driving distance" is the length of that route in cells for the agent's kind
//!   ([`urbanhuro_sim::City::path_len`]: open grid for couriers, open cells for robots), floored
//!   at one cell so an agent standing on a pickup whose drop-off is the same cell does not divide
//!   by zero.
//! - Ratio = value / distance; the highest wins. The candidates, capacity, reach bound, fallback
//!   and tie rules are those of [`crate::baselines::candidates`] (couriers and robots together);
//!   with no unsensed cell around, every ratio is 0 and the earlier estimated drop-off wins.
//!
//! Parameters: `[baselines.dispatch]` (`candidates` = 10; `max_pickup_min` = 20 under `rules = "guarded"` only).

use crate::baselines::candidates::{best_by, route_gains, DispatchConfig, SlotPlans, ANY_KIND};
use urbanhuro_sim::{Assignment, City, DispatchPolicy, SensingValue};

/// Sensing-per-distance dispatch.
#[doc(alias = "JointDS")]
#[derive(Default)]
pub struct JointDs {
    cfg: DispatchConfig,
    plans: SlotPlans,
}

impl JointDs {
    /// A JointDS dispatcher with these candidate rules.
    pub fn new(cfg: DispatchConfig) -> JointDs {
        JointDs {
            cfg,
            plans: SlotPlans::default(),
        }
    }
}

/// Driving distance in cells of `kind` from `from` via `pickup` to `dropoff`, at least 1.
pub fn route_len(
    city: &City,
    c: &crate::baselines::candidates::Candidate,
    o: urbanhuro_sim::OrderIdx,
) -> f64 {
    let spec = &city.order(o).spec;
    (city.path_len(c.kind, c.cell, spec.pickup) + city.path_len(c.kind, spec.pickup, spec.dropoff))
        .max(1.0)
}

impl DispatchPolicy for JointDs {
    fn dispatch(&mut self, city: &City, value: &mut dyn SensingValue) -> Vec<Assignment> {
        self.plans
            .dispatch_slot(city, &self.cfg, ANY_KIND, |city, o, _, cands| {
                let gains = route_gains(city, value, o, cands);
                best_by(cands, |i, c| gains[i] / route_len(city, c, o))
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::baselines::highs::HighS;
    use crate::baselines::testkit::{assignments, west_east, with_shortest, Toy};

    #[test]
    fn picks_the_highest_sensing_per_distance_ratio() {
        // Courier 0: value 28 over 22 cells (1.27); courier 1: value 18 over 6 cells (3).
        let toy = west_east();
        let got = assignments(&mut toy.sim(5), &mut with_shortest(JointDs::default()), 1);
        assert_eq!(got, vec![(0, 1)]);
        // HighS, on the same city, takes the larger absolute value.
        let got = assignments(&mut toy.sim(5), &mut with_shortest(HighS::default()), 1);
        assert_eq!(got, vec![(0, 0)]);
    }

    #[test]
    fn ratio_is_value_over_route_length() {
        // A diagonal route covers fewer cells per cell length than a straight one.
        let toy = Toy::new(41, 41)
            .courier(12, 20, 0) // straight: 8 cells over length 8, ratio 1
            .courier(25, 25, 0) // diagonal: 5 cells over length 7.07 (nearer), ratio 0.71
            .order(0, (20, 20), (20, 20), 40);
        let got = assignments(&mut toy.sim(5), &mut with_shortest(JointDs::default()), 1);
        assert_eq!(got, vec![(0, 0)]);
        let got = assignments(
            &mut toy.sim(5),
            &mut with_shortest(crate::baselines::fastd::FastD::default()),
            1,
        );
        assert_eq!(got, vec![(0, 1)]);
    }
}
