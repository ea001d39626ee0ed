//! Couriers of a scenario whose source has none (model-spec section 2): shifts from
//! `[scenario.couriers]` (`urbanhuro_data::supply::CourierSupply`), starting near the pickups.

use urbanhuro_data::supply::CourierSupply;
use urbanhuro_sim::{CellId, Scenario};

/// Adds couriers from `[scenario.couriers]` to a loaded scenario that has none.
pub(super) fn synthesize_fleet(
    s: &mut Scenario,
    supply: &CourierSupply,
    seed: u64,
    notes: &mut Vec<String>,
) {
    let mut per_hour: std::collections::HashMap<u32, u32> = std::collections::HashMap::new();
    for o in &s.orders {
        *per_hour.entry(o.created / 60).or_insert(0) += 1;
    }
    let peak = per_hour.values().copied().max().unwrap_or(0);
    let days = s.orders.iter().map(|o| o.created / 1440).max().unwrap_or(0) + 1;
    let near: Vec<CellId> = s.orders.iter().map(|o| o.pickup).collect();
    s.couriers = supply.shifts(&s.grid, &near, peak, days, seed);
    let targets = supply.targets(peak);
    notes.push(format!(
        "couriers synthesized from [scenario.couriers]: {} shifts over {days} day(s), {} on duty \
         at the peak hour (busiest hour: {peak} orders), starts near pickups, seed {seed}",
        s.couriers.len(),
        targets.iter().max().unwrap_or(&0),
    ));
}
