//! HighS, "High-Sensing" (paper Sec. IV-A.4; model-spec section 7): each order goes to the agent
//! whose route covers the most cells not sensed in the past hour. Robots are routed by TSMTC
//! ([`crate::routers::tsmtc`], after fan2019joint).
//!
//! How this implementation reads the description:
//!
//! - "Its route" is the agent's fastest route for the order: from its current cell to the pickup
//!   and on to the drop-off (the open-grid path couriers follow). "Cells not sensed in the past
//!   hour" are those [`urbanhuro_sim::City::is_unsensed`] reports (sensing memory, 60 minutes by
//!   default), each counted with its sensing weight (default 1, so a plain count of cells).
//! - For couriers the value is computed directly; for robots it comes from the routing layer's
//!   `SensingValue` (the trait's default: the same direct route value), as the paper's two-layer
//!   design prescribes.
//! - The candidates, capacity, reach bound, fallback and tie rules are those of
//!   [`crate::baselines::candidates`] (couriers and robots compete together); among equal
//!   coverage the earlier estimated drop-off wins, so in a fully sensed area HighS behaves like a
//!   nearest-agent rule instead of an arbitrary one.
//!
//! Parameters: `[baselines.dispatch]` (`candidates` = 10; `max_pickup_min` = 20 under `rules = "guarded"` only).

use crate::baselines::candidates::{best_by, route_gains, DispatchConfig, SlotPlans, ANY_KIND};
use urbanhuro_sim::{Assignment, City, DispatchPolicy, SensingValue};

/// Most-unsensed-cells dispatch.
#[derive(Default)]
pub struct HighS {
    cfg: DispatchConfig,
    plans: SlotPlans,
}

impl HighS {
    /// A HighS dispatcher with these candidate rules.
    pub fn new(cfg: DispatchConfig) -> HighS {
        HighS {
            cfg,
            plans: SlotPlans::default(),
        }
    }
}

impl DispatchPolicy for HighS {
    fn dispatch(&mut self, city: &City, value: &mut dyn SensingValue) -> Vec<Assignment> {
        self.plans
            .dispatch_slot(city, &self.cfg, ANY_KIND, |city, o, _, cands| {
                let gains = route_gains(city, value, o, cands);
                best_by(cands, |i, _| gains[i])
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::baselines::fastd::FastD;
    use crate::baselines::testkit::{assignments, west_east, with_shortest, Toy};
    use urbanhuro_sim::{AgentIdx, OrderIdx};

    #[test]
    fn picks_the_agent_with_most_unsensed_weight_on_its_route() {
        // Route values: courier 0 = 19 * 1 + 3 (pickup) + 2 * 3 = 28; courier 1 = 4 * 3 + 6 = 18.
        let toy = west_east();
        let got = assignments(&mut toy.sim(5), &mut with_shortest(HighS::default()), 1);
        assert_eq!(got, vec![(0, 0)]);
        // FastD takes the nearer courier: the rule, not the city, makes the difference.
        let got = assignments(&mut toy.sim(5), &mut with_shortest(FastD::default()), 1);
        assert_eq!(got, vec![(0, 1)]);
    }

    /// HighS's first slot on [`west_east`] under a reach bound of `max_pickup_min` minutes.
    fn bounded(max_pickup_min: f64) -> Vec<(OrderIdx, AgentIdx)> {
        let cfg = DispatchConfig {
            max_pickup_min,
            ..Default::default()
        };
        assignments(
            &mut west_east().sim(5),
            &mut with_shortest(HighS::new(cfg)),
            1,
        )
    }

    #[test]
    fn reach_bound_excludes_far_candidates() {
        // Courier 0 needs 20 cells / 6 cells per minute = 3.3 minutes: beyond a 2-minute bound.
        assert_eq!(bounded(2.0), vec![(0, 1)]);
    }

    #[test]
    fn an_order_beyond_every_bound_still_goes_to_the_fastest_agent() {
        assert_eq!(bounded(0.1), vec![(0, 1)]);
    }

    #[test]
    fn respects_capacity_across_the_slot() {
        // One robot (capacity 2), three orders at once: two assigned, the third waits.
        let toy = Toy::new(20, 20)
            .robot(5, 5)
            .order(0, (6, 5), (9, 5), 40)
            .order(0, (5, 7), (5, 9), 40)
            .order(0, (4, 4), (1, 1), 40);
        let got = assignments(&mut toy.sim(3), &mut with_shortest(HighS::default()), 1);
        assert_eq!(got.len(), 2);
        assert!(got.iter().all(|&(_, a)| a == 0));
    }

    #[test]
    fn equal_coverage_goes_to_the_earlier_delivery() {
        // Nothing to sense anywhere: HighS becomes a nearest-agent rule.
        let toy = west_east().weights(|_, _| 0.0);
        let got = assignments(&mut toy.sim(5), &mut with_shortest(HighS::default()), 1);
        assert_eq!(got, vec![(0, 1)]);
    }
}
