//! Helpers shared by the simulator's integration tests (`mask.rs`, `courier_roads.rs`).

use urbanhuro_sim::*;

/// Gives every pending order to agent 0.
pub struct AllToAgentZero;

impl SensingValue for AllToAgentZero {}

impl DispatchPolicy for AllToAgentZero {
    fn dispatch(&mut self, city: &City, _v: &mut dyn SensingValue) -> Vec<Assignment> {
        city.pending()
            .iter()
            .map(|&order| Assignment { order, agent: 0 })
            .collect()
    }
}

/// Leaves every robot where it is (the simulator still steps robots the mask forces).
pub struct Stay;

impl SensingValue for Stay {}

impl RoutingPolicy for Stay {
    fn route(&mut self, _city: &City, movers: &[Mover]) -> Vec<Option<Dir>> {
        vec![None; movers.len()]
    }
}

/// A simulator of `sc` with `rvs` robots for `duration_min` minutes, default parameters otherwise.
pub fn simulator(sc: &Scenario, rvs: usize, duration_min: u32) -> Simulator {
    let cfg = SimConfig {
        duration_min,
        ..Default::default()
    };
    Simulator::new(sc, rvs, cfg, RewardConfig::default()).unwrap()
}

/// Steps `sim` to the end; every delivery as (order, handover minute), in event order.
pub fn deliveries(sim: &mut Simulator, model: &mut Model) -> Vec<(OrderIdx, u32)> {
    let mut out = Vec::new();
    while !sim.is_done() {
        sim.step(model);
        for e in sim.events() {
            if let Event::OrderDelivered { order, at, .. } = *e {
                out.push((order, at));
            }
        }
    }
    out
}

/// Steps `sim` to the end; the minute (handover) of the last delivery, if any.
pub fn last_delivery(sim: &mut Simulator, model: &mut Model) -> Option<u32> {
    deliveries(sim, model).last().map(|&(_, at)| at)
}
