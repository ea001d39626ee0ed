//! AJRP (paper Sec. IV-A.4, after liu2023demand; model-spec section 7): a cost-to-go estimate
//! based only on sensing gain decides who gets an order, human couriers first; when no courier is
//! available, the same rule over robots. Robots are routed by SDPR ([`crate::routers::sdpr`],
//! after lai2022optimized).
//!
//! liu2023demand scores decisions by an approximate cost-to-go (value-function) estimate. This
//! implementation reads "a cost-to-go based solely on sensing gain" as the discounted sensing
//! gain the agent collects from the moment it can start the order, with no delivery-time or fee
//! term:
//!
//! ```text
//! J(o, d) = sum_{c on route} gamma^{tau_c} * w(c) * [c unsensed]  +  gamma^{tau_drop} * V(drop-off)
//! V(g)    = sum of w(c) * [c unsensed] over the cells within `value_radius` (Chebyshev) of g
//! ```
//!
//! - The route is the one the agent will actually drive for this order: from where it ends its
//!   current plan (orders held and given earlier in the slot) to the pickup, then to the drop-off
//!   (open-grid path; each cell counted once, at its first visit).
//! - `tau_c` is the estimated minute (from now) the agent enters cell `c`: its plan's end, then
//!   its speed along the path, waiting at the pickup for the food and serving it; `tau_drop` is
//!   its arrival at the drop-off. The discount `gamma` per minute values gains reached sooner —
//!   an agent that is busy for a long time is worth less — and `V` is the terminal value: the
//!   unsensed weight around where the agent ends up, the sensing it can still do from there.
//! - Highest `J` wins. Couriers are tried first; an order with no courier candidate (none
//!   available with room within the reach bound) is scored the same way over the robot
//!   candidates. The candidates, capacity, reach bound, fallback and tie rules are those of
//!   [`crate::baselines::candidates`].
//!
//! Parameters: `[baselines.ajrp]` (`gamma_per_min` = 0.98, `value_radius` = 3 cells) and
//! `[baselines.dispatch]` (`candidates` = 10; `max_pickup_min` = 20 under `rules = "guarded"` only).

use crate::baselines::candidates::{
    best_by, Candidate, DispatchConfig, SlotPlans, COURIERS_THEN_ROBOTS,
};
use serde::{Deserialize, Serialize};
use urbanhuro_sim::{Assignment, CellId, City, DispatchPolicy, OrderIdx, SensingValue};

/// AJRP parameters (`[baselines.ajrp]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AjrpConfig {
    /// Discount `gamma` per minute of the sensing gain-to-go (0.98: a gain an hour away is worth
    /// 30 % of one now).
    pub gamma_per_min: f64,
    /// Radius in cells (Chebyshev) of the terminal value `V` around the drop-off.
    pub value_radius: u32,
}

impl Default for AjrpConfig {
    fn default() -> Self {
        AjrpConfig {
            gamma_per_min: 0.98,
            value_radius: 3,
        }
    }
}

/// Sensing cost-to-go dispatch, couriers first.
#[doc(alias = "AJRP")]
#[derive(Default)]
pub struct Ajrp {
    cfg: AjrpConfig,
    dispatch: DispatchConfig,
    plans: SlotPlans,
}

impl Ajrp {
    /// An AJRP dispatcher.
    pub fn new(cfg: AjrpConfig, dispatch: DispatchConfig) -> Ajrp {
        Ajrp {
            cfg,
            dispatch,
            plans: SlotPlans::default(),
        }
    }
}

/// Unsensed weight within Chebyshev `radius` of `g` (the terminal value `V`).
pub fn area_value(city: &City, g: CellId, radius: u32) -> f64 {
    let (x, y) = city.grid.xy(g);
    let r = radius as i32;
    let mut v = 0.0;
    for yy in y - r..=y + r {
        for xx in x - r..=x + r {
            if let Some(c) = city.grid.cell(xx, yy) {
                if city.is_unsensed(c) {
                    v += city.grid.weight(c) as f64;
                }
            }
        }
    }
    v
}

/// The cost-to-go `J(o, d)` of giving `o` to candidate `c`; `v_drop` is `V(drop-off)`.
pub fn cost_to_go(city: &City, o: OrderIdx, c: &Candidate, gamma: f64, v_drop: f64) -> f64 {
    let spec = &city.order(o).spec;
    let speed = city.speed_cells_per_min(c.kind);
    let mut visits: Vec<(CellId, f64)> = Vec::new();
    let mut t = c.plan_min;
    let mut walk = |from: CellId, to: CellId, t: &mut f64| {
        city.grid.for_each_open_path_step(from, to, |cell, len| {
            *t += len / speed;
            visits.push((cell, *t));
        });
    };
    walk(c.plan_end, spec.pickup, &mut t);
    t = t.max(spec.ready as f64 - city.now as f64) + city.cfg.pickup_service_min as f64;
    walk(spec.pickup, spec.dropoff, &mut t);
    let t_drop = t;
    // Each cell once, at its first visit (stable sort keeps visit order within a cell).
    visits.sort_by_key(|&(cell, _)| cell);
    visits.dedup_by_key(|&mut (cell, _)| cell);
    let mut j = 0.0;
    for &(cell, tau) in &visits {
        if city.is_unsensed(cell) {
            j += gamma.powf(tau.max(0.0)) * city.grid.weight(cell) as f64;
        }
    }
    j + gamma.powf(t_drop.max(0.0)) * v_drop
}

impl DispatchPolicy for Ajrp {
    fn dispatch(&mut self, city: &City, _value: &mut dyn SensingValue) -> Vec<Assignment> {
        let gamma = self.cfg.gamma_per_min.clamp(0.0, 1.0);
        let radius = self.cfg.value_radius;
        self.plans.dispatch_slot(
            city,
            &self.dispatch,
            COURIERS_THEN_ROBOTS,
            |city, o, _, cands| {
                let v_drop = area_value(city, city.order(o).spec.dropoff, radius);
                best_by(cands, |_, c| cost_to_go(city, o, c, gamma, v_drop))
            },
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::baselines::testkit::{assignments, west_east, with_shortest, Toy};
    use urbanhuro_sim::AgentKind;

    #[test]
    fn undiscounted_cost_to_go_is_route_value_plus_dropoff_value() {
        let toy = west_east();
        let sim = toy.sim(5);
        let city = sim.city();
        let c = Candidate {
            agent: 0,
            kind: AgentKind::Courier,
            cell: toy.at(0, 10),
            plan_end: toy.at(0, 10),
            plan_min: 0.0,
            pickup_min: 0.0,
            delivery_min: 0.0,
        };
        let v_drop = area_value(city, toy.at(20, 12), 0);
        assert_eq!(v_drop, 3.0);
        // Route: 19 cells of weight 1, the pickup and two more cells of weight 3.
        assert_eq!(cost_to_go(city, 0, &c, 1.0, v_drop), 28.0 + 3.0);
        // Discounting lowers it, and more for a candidate that starts later.
        let now = cost_to_go(city, 0, &c, 0.98, v_drop);
        let later = cost_to_go(
            city,
            0,
            &Candidate {
                plan_min: 30.0,
                ..c
            },
            0.98,
            v_drop,
        );
        assert!(now < 31.0 && later < now);
        // V covers the square around the drop-off: columns 19 (weight 1), 20 and 21 (weight 3).
        assert_eq!(area_value(city, toy.at(20, 12), 1), 3.0 + 18.0);
    }

    /// AJRP with the terminal value reduced to the drop-off cell, so the route value decides.
    fn route_ajrp() -> Ajrp {
        let cfg = AjrpConfig {
            value_radius: 0,
            ..Default::default()
        };
        Ajrp::new(cfg, DispatchConfig::default())
    }

    #[test]
    fn picks_the_courier_with_the_highest_sensing_cost_to_go() {
        let toy = west_east();
        let got = assignments(&mut toy.sim(5), &mut with_shortest(route_ajrp()), 1);
        assert_eq!(got, vec![(0, 0)]);
    }

    #[test]
    fn couriers_first_then_the_same_rule_over_robots() {
        let base = || {
            Toy::new(41, 21)
                .weights(|x, _| if x >= 20 { 3.0 } else { 1.0 })
                .robot(0, 10)
                .robot(24, 10)
                .order(0, (20, 10), (20, 12), 40)
        };
        // A courier on duty takes the order even though both robots see more value.
        let toy = base().courier(18, 10, 0);
        let got = assignments(&mut toy.sim(3), &mut with_shortest(route_ajrp()), 1);
        assert_eq!(got, vec![(0, 0)]);
        // With the courier off duty, the robots compete by the same cost-to-go: the far west
        // robot's route carries more value (agents: courier 0, robots 1 and 2).
        let toy = base().courier(18, 10, 100);
        let got = assignments(&mut toy.sim(3), &mut with_shortest(route_ajrp()), 1);
        assert_eq!(got, vec![(0, 1)]);
    }
}
