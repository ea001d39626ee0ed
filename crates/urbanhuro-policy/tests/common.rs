//! Shared helpers for the policy integration tests: a tiny synthetic city and a runner.
#![allow(dead_code)]

use urbanhuro_data::synthetic::{generate, SyntheticConfig};
use urbanhuro_policy::{build, ModelKind, PolicyConfig};
use urbanhuro_sim::{run_to_end, RewardConfig, RunOutcome, Scenario, SimConfig, Simulator};

/// A 4 km x 4 km city with 1,500 orders a day and 120 couriers at noon.
pub fn tiny_scenario(seed: u64, rvs: usize) -> Scenario {
    let cfg = SyntheticConfig {
        sensing_width_m: 0.0,
        sensing_height_m: 0.0,
        width_m: 4_000.0,
        height_m: 4_000.0,
        orders_per_day: 1_500,
        restaurants: 80,
        hotspots: 6,
        hotspot_spread_m: 800.0,
        ..Default::default()
    };
    let supply = urbanhuro_data::supply::CourierSupply {
        couriers_at_noon: Some(120),
        ..Default::default()
    };
    generate(&cfg, &supply, 50.0, seed, rvs).expect("valid tiny config")
}

/// Simulates `minutes` from 10:00 with the given model.
pub fn run(
    kind: ModelKind,
    scenario: &Scenario,
    rvs: usize,
    minutes: u32,
    seed: u64,
) -> RunOutcome {
    let sim_cfg = SimConfig {
        start_minute: 600,
        duration_min: minutes,
        ..Default::default()
    };
    let mut sim =
        Simulator::new(scenario, rvs, sim_cfg, RewardConfig::default()).expect("valid run");
    let mut model = build(kind, &PolicyConfig::default(), seed).expect("model builds");
    run_to_end(&mut sim, &mut model, |_, _| {}).expect("orders conserved")
}
