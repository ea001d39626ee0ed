//! LSTAlloc (paper Sec. IV-A.4, after xiang2023lstaloc; model-spec section 7): couriers first, by
//! a profit score that balances a courier's income so far against its driving distance, so that
//! low-earning nearby couriers are favoured; orders no courier can take go to robots. Robots are
//! routed by SDPR ([`crate::routers::sdpr`], after lai2022optimized).
//!
//! xiang2023lstaloc allocates tasks so that drivers get both short-term gains (little driving for
//! the task) and long-term, stable profits (income spread over drivers). This implementation
//! reads that as a cost to minimise over the courier candidates of an order:
//!
//! ```text
//! cost(c) = w * income(c) / max_income + (1 - w) * drive(c) / max_drive
//! ```
//!
//! - `income(c)` is the courier's income so far ([`urbanhuro_sim::Agent::income`]: the Eq. (1)
//!   rewards of the orders it delivered in this run);
//! - `drive(c)` is the extra driving the order costs it: the path from where it ends its current
//!   plan (orders held and given earlier in the slot) to the pickup, in cells (the pickup ->
//!   drop-off leg is the same for every courier and is left out);
//! - both are normalised by their maximum over the order's candidates (a term whose maximum is 0
//!   contributes 0), so the score is scale-free and `w` is the only knob: `w = 0` is a
//!   nearest-courier rule, `w = 1` a lowest-income rule;
//! - the lowest cost wins; ties go to the earlier estimated drop-off, then the lower index.
//!
//! "Orders left over": an order with no courier candidate (none available with room within the
//! reach bound) goes to the robot candidate with the earliest estimated drop-off (robots have no
//! income to balance). The candidates, capacity, reach bound and fallback rules are those of
//! [`crate::baselines::candidates`].
//!
//! Parameters: `[baselines.lstalloc]` (`income_weight` = 0.5) and `[baselines.dispatch]`
//! (`candidates` = 10; `max_pickup_min` = 20 under `rules = "guarded"` only).

use crate::baselines::candidates::{
    best_by, Candidate, DispatchConfig, SlotPlans, COURIERS_THEN_ROBOTS,
};
use serde::{Deserialize, Serialize};
use urbanhuro_sim::{AgentKind, Assignment, City, DispatchPolicy, SensingValue};

/// LSTAlloc parameters (`[baselines.lstalloc]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LstAllocConfig {
    /// `w` in [0, 1]: weight of the courier's normalised income so far against its normalised
    /// driving distance to the pickup (0.5 = an even balance).
    pub income_weight: f64,
}

impl Default for LstAllocConfig {
    fn default() -> Self {
        LstAllocConfig { income_weight: 0.5 }
    }
}

/// Courier-profit dispatch with robots for the rest.
#[doc(alias = "LSTAlloc")]
#[derive(Default)]
pub struct LstAlloc {
    cfg: LstAllocConfig,
    dispatch: DispatchConfig,
    plans: SlotPlans,
}

impl LstAlloc {
    /// An LSTAlloc dispatcher.
    pub fn new(cfg: LstAllocConfig, dispatch: DispatchConfig) -> LstAlloc {
        LstAlloc {
            cfg,
            dispatch,
            plans: SlotPlans::default(),
        }
    }
}

/// The courier LSTAlloc picks among `cands` (couriers) for order `o`.
pub fn pick_courier(
    city: &City,
    o: urbanhuro_sim::OrderIdx,
    cands: &[Candidate],
    w: f64,
) -> Option<Candidate> {
    let pickup = city.order(o).spec.pickup;
    let income: Vec<f64> = cands
        .iter()
        .map(|c| city.agent(c.agent).income.max(0.0))
        .collect();
    let drive: Vec<f64> = cands
        .iter()
        .map(|c| city.path_len(c.kind, c.plan_end, pickup))
        .collect();
    let norm = |v: &[f64]| {
        let m = v.iter().copied().fold(0.0, f64::max);
        if m > 0.0 && m.is_finite() {
            m
        } else {
            1.0
        }
    };
    let (mi, md) = (norm(&income), norm(&drive));
    best_by(cands, |i, _| {
        -(w * income[i] / mi + (1.0 - w) * drive[i] / md)
    })
}

impl DispatchPolicy for LstAlloc {
    fn dispatch(&mut self, city: &City, _value: &mut dyn SensingValue) -> Vec<Assignment> {
        let w = self.cfg.income_weight.clamp(0.0, 1.0);
        self.plans.dispatch_slot(
            city,
            &self.dispatch,
            COURIERS_THEN_ROBOTS,
            |city, o, tier, cands| match tier {
                Some(AgentKind::Courier) => pick_courier(city, o, cands, w),
                _ => best_by(cands, |_, _| 0.0),
            },
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::baselines::testkit::{assignments, with_shortest, Toy};

    /// Courier 0 at (10, 10) earns an order first; courier 1 at (30, 10) starts at minute 15; at
    /// minute 20 an order appears at (20, 10), ten cells from both.
    fn earner_and_newcomer() -> Toy {
        Toy::new(41, 21)
            .courier(10, 10, 0)
            .courier(30, 10, 15)
            .order(0, (10, 11), (10, 10), 40)
            .order(20, (20, 10), (20, 12), 40)
    }

    fn run(toy: &Toy, w: f64) -> Vec<(u32, u32)> {
        let cfg = LstAllocConfig { income_weight: w };
        let mut model = with_shortest(LstAlloc::new(cfg, DispatchConfig::default()));
        let mut sim = toy.sim(25);
        let mut got = assignments(&mut sim, &mut model, 20);
        assert!(
            sim.city().agent(0).income > 0.0,
            "courier 0 delivered its first order"
        );
        assert_eq!(sim.city().agent(0).cell, toy.at(10, 10));
        assert!(sim.city().agent(0).orders.is_empty());
        got.extend(assignments(&mut sim, &mut model, 1));
        got
    }

    #[test]
    fn prefers_the_lower_earning_courier_at_equal_distance() {
        let toy = earner_and_newcomer();
        assert_eq!(run(&toy, 0.5), vec![(0, 0), (1, 1)]);
        // With no weight on income the tie goes to the lower index.
        assert_eq!(run(&toy, 0.0), vec![(0, 0), (1, 0)]);
    }

    #[test]
    fn prefers_the_nearer_courier_at_equal_income() {
        let toy = Toy::new(41, 21)
            .courier(10, 10, 0)
            .courier(27, 10, 0)
            .order(0, (20, 10), (20, 12), 40);
        let got = assignments(&mut toy.sim(3), &mut with_shortest(LstAlloc::default()), 1);
        assert_eq!(got, vec![(0, 1)]);
    }

    #[test]
    fn leftover_orders_go_to_robots_and_couriers_come_first() {
        // A courier on duty from minute `on` and a nearer robot (agent 1), one order at minute 0.
        let first_slot = |on| {
            let toy =
                Toy::new(41, 21)
                    .courier(10, 10, on)
                    .robot(19, 10)
                    .order(0, (20, 10), (20, 12), 40);
            assignments(&mut toy.sim(3), &mut with_shortest(LstAlloc::default()), 1)
        };
        // The robot is nearer, but the courier is available: courier first.
        assert_eq!(first_slot(0), vec![(0, 0)]);
        // With the courier off duty the order is left over and goes to the robot.
        assert_eq!(first_slot(100), vec![(0, 1)]);
    }
}
