//! Stage 4 of a scenario: food preparation (`[scenario.preparation]`;
//! `urbanhuro_data::preparation`): ready times drawn where the source has none, after the roads
//! have placed the pickups and drop-offs.

use super::Stage;
use crate::config::ExperimentConfig;

/// Draws the orders' preparation times of `st`'s scenario when `[scenario.preparation]` asks for
/// it.
pub(super) fn draw(cfg: &ExperimentConfig, st: &mut Stage, seed: u64) {
    let sc = &cfg.scenario;
    if !sc.preparation.draws_for(st.has_ready) {
        return;
    }
    let mut sim = cfg.sim.clone();
    st.inputs.sim_overrides.apply(&mut sim);
    let service = f64::from(sim.pickup_service_min + sim.dropoff_service_min);
    let drawn = sc.preparation.draw(
        &mut st.scenario.orders,
        &st.scenario.grid,
        sim.courier_speed_m_per_min,
        service,
        seed,
    );
    st.inputs.notes.push(format!(
        "preparation drawn ([scenario.preparation]): {} orders, mean {:.1} min, {} capped so \
         that a courier waiting at the shop meets the promise",
        drawn.drawn, drawn.mean_min, drawn.capped
    ));
}
