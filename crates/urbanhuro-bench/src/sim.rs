//! Whole-run benchmarks (`urbanhuro bench sim|roads|trajectories`): a simulated day of the
//! built-in benchmark experiment, the courier route queries of a road scenario against their
//! references, and the cost of recording trajectories. Each returns one JSON object.

use anyhow::{bail, Result};
use serde_json::Value;
use std::path::Path;
use std::time::Instant;
use urbanhuro_experiment::records::stats;
use urbanhuro_experiment::runner::{self, Quiet};
use urbanhuro_experiment::ExperimentConfig;

/// The built-in benchmark experiment: default scenario, FastD, 4,000 robots, one day
/// (`--set sweep.models=[...]` benchmarks several models in turn).
pub const SIM_BENCH: &str = r#"
name = "bench-sim"
[sweep]
models = ["fastd"]
rvs = [4000]
seeds = [1]
"#;

/// Peak resident set size of this process in MB (Linux `VmHWM`), if known.
pub fn peak_rss_mb() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

/// One run of `spec` on `cfg`'s scenario: wall, step times.
fn one_day(
    cfg: &ExperimentConfig,
    scenario: &urbanhuro_sim::Scenario,
    spec: &runner::RunSpec,
) -> Result<Value> {
    let record = runner::run_one(cfg, scenario, spec, &Quiet)?;
    let steps: Vec<f64> = record
        .outcome
        .timings
        .iter()
        .map(|t| t.total_s * 1e3)
        .collect();
    let (mean, p50, p99) = stats(steps);
    Ok(serde_json::json!({
        "wall_s": record.wall_s,
        "slots": record.outcome.timings.len(),
        "cells": scenario.grid.len(),
        "open_cells": scenario.grid.cells_open_to_any(),
        "events": record.outcome.events,
        "ceiling_share": record.outcome.metrics.coverage_ceiling_share(),
        "step_ms_mean": mean,
        "step_ms_p50": p50,
        "step_ms_p99": p99,
    }))
}

/// `bench sim`: one day of every model of [`SIM_BENCH`]'s sweep (with `set`'s overrides; one
/// fleet size and seed), and, with `against`, the same runs on the scenario of that experiment
/// file (same overrides, same model, fleet and seed) side by side: each model's walls and
/// their ratio. `peak_rss_mb` is the process's peak after the benchmark's own runs (they come
/// first) and after all runs.
pub fn sim(set: &[String], against: Option<&Path>) -> Result<Value> {
    let cfg = ExperimentConfig::from_toml_str(SIM_BENCH, Path::new("<bench sim>"), set)?;
    if cfg.sweep.rvs.len() != 1 || cfg.sweep.seeds.len() != 1 {
        bail!("bench sim runs one fleet size and one seed; the overrides give several");
    }
    let specs = runner::plan(&cfg);
    let (rvs, seed) = (cfg.sweep.rvs[0], cfg.sweep.seeds[0]);
    let t0 = Instant::now();
    let scenario = runner::build_scenario(&cfg, seed, rvs)?;
    let scenario_s = t0.elapsed().as_secs_f64();
    let mut runs = Vec::new();
    for spec in &specs {
        runs.push((spec.model.name(), one_day(&cfg, &scenario, spec)?));
    }
    let own_peak = peak_rss_mb();
    drop(scenario);
    if let Some(file) = against {
        let mut set = set.to_vec();
        set.push(format!(
            "sweep.models=[{}]",
            specs
                .iter()
                .map(|s| format!("\"{}\"", s.model.name()))
                .collect::<Vec<_>>()
                .join(",")
        ));
        set.push(format!("sweep.rvs=[{rvs}]"));
        set.push(format!("sweep.seeds=[{seed}]"));
        let other = ExperimentConfig::load(file, &set)?;
        let scenario = runner::build_scenario(&other, seed, rvs)?;
        for (spec, (_, run)) in runner::plan(&other).iter().zip(runs.iter_mut()) {
            let theirs = one_day(&other, &scenario, spec)?;
            let ratio = run["wall_s"].as_f64().unwrap_or(0.0)
                / theirs["wall_s"].as_f64().unwrap_or(f64::NAN);
            run["against"] = theirs;
            run["wall_ratio"] = ratio.into();
        }
    }
    let models: serde_json::Map<String, Value> =
        runs.into_iter().map(|(m, v)| (m.to_string(), v)).collect();
    Ok(serde_json::json!({
        "bench": "sim",
        "rvs": rvs,
        "seed": seed,
        "scenario_s": scenario_s,
        "against": against.map(|p| p.display().to_string()),
        "models": models,
        "peak_rss_mb_own_runs": own_peak,
        "peak_rss_mb": peak_rss_mb(),
        "threads": rayon::current_num_threads(),
    }))
}

/// `bench roads`: `pairs` random courier route queries of `file`'s road scenario by the route
/// table, A* with landmarks and Dijkstra, the day's trips by kind ([`trip_progress`]), and each
/// model's day with roads and on the open grid.
pub fn roads(file: &Path, pairs: usize, set: &[String]) -> Result<Value> {
    use rand::{Rng, SeedableRng};
    let text = std::fs::read_to_string(file)?;
    let mut set = set.to_vec();
    let cfg = ExperimentConfig::from_toml_str(&text, file, &set)?;
    // One day per model of the file, at its first fleet and seed.
    let plan = runner::plan(&cfg);
    let spec = plan
        .first()
        .cloned()
        .ok_or_else(|| anyhow::anyhow!("the file's sweep is empty"))?;
    let specs: Vec<_> = plan
        .into_iter()
        .filter(|s| (s.rvs, s.seed) == (spec.rvs, spec.seed))
        .collect();
    let scenario = runner::build_scenario(&cfg, spec.seed, spec.rvs)?;
    let grid = &scenario.grid;
    let Some(roads) = grid.courier_roads.as_ref() else {
        bail!("bench roads needs a scenario with `roads` and courier_routing = \"roads\"");
    };
    let reference = cfg.sim.courier_speed_m_per_min;
    let mut r = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let cells = grid.len() as urbanhuro_sim::CellId;
    let queries: Vec<_> = (0..pairs)
        .map(|_| (r.random_range(0..cells), r.random_range(0..cells)))
        .collect();
    // The same queries three ways: the route table the scenario built (when it has one), the
    // A* with landmark bounds on the same moves without the table, plain Dijkstra.
    let t = Instant::now();
    let table_roads = roads
        .clone()
        .with_table(grid, cfg.scenario.road_options.route_table_max_cells);
    let table_build_s = t.elapsed().as_secs_f64();
    let mut astar_grid = grid.clone();
    let mut plain = roads.clone();
    plain.table = None;
    astar_grid.courier_roads = Some(urbanhuro_data::osm::with_landmarks(plain, grid));
    let time_queries = |g: &urbanhuro_sim::Grid| {
        let t = Instant::now();
        let costs: Vec<Option<f64>> = queries
            .iter()
            .map(|&(a, b)| g.courier_path(a, b, reference).map(|p| p.cost))
            .collect();
        (costs, t.elapsed().as_secs_f64())
    };
    let (table, table_s) = time_queries(grid);
    let (astar, astar_s) = time_queries(&astar_grid);
    let t = Instant::now();
    let graph = urbanhuro_data::osm::CourierMoveGraph::new(grid, roads, reference);
    let graph_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let dijkstra: Vec<Option<f64>> = queries.iter().map(|&(a, b)| graph.cost(a, b)).collect();
    let dijkstra_s = t.elapsed().as_secs_f64();
    let disagree = |found: &[Option<f64>]| {
        found
            .iter()
            .zip(&dijkstra)
            .filter(|(a, d)| match (a, d) {
                (Some(a), Some(d)) => (a - d).abs() > 1e-9 * d.max(1.0),
                (a, d) => a.is_some() != d.is_some(),
            })
            .count()
    };
    // The day with road routing runs on the scenario built above (its couriers have roads, so
    // the file routes them on the roads); the day on the open grid needs its own scenario. Each
    // model's two days run one after the other.
    set.push("scenario.road_options.courier_routing=\"grid\"".into());
    let grid_cfg = ExperimentConfig::from_toml_str(&text, file, &set)?;
    let grid_scenario = runner::build_scenario(&grid_cfg, spec.seed, spec.rvs)?;
    let mut days = Vec::new();
    let (mut roads_total, mut grid_total) = (0.0, 0.0);
    for s in &specs {
        let on_roads = runner::run_one(&cfg, &scenario, s, &Quiet)?;
        let on_grid = runner::run_one(&grid_cfg, &grid_scenario, s, &Quiet)?;
        roads_total += on_roads.wall_s;
        grid_total += on_grid.wall_s;
        days.push(serde_json::json!({
            "model": s.model.name(),
            "roads_wall_s": on_roads.wall_s,
            "grid_wall_s": on_grid.wall_s,
            "ratio": on_roads.wall_s / on_grid.wall_s,
            "roads_overdue": on_roads.outcome.metrics.overdue,
            "grid_overdue": on_grid.outcome.metrics.overdue,
        }));
    }
    let trips = trip_progress(&scenario, reference);
    let per_us = |s: f64| s / pairs.max(1) as f64 * 1e6;
    let out = serde_json::json!({
        "bench": "roads",
        "file": file.display().to_string(),
        "cells": grid.len(),
        "road_moves": roads.road_moves(),
        "pairs": pairs,
        "route_table": roads.table.is_some(),
        "route_table_core_cells": table_roads.table.as_ref().map(|t| t.core_cells()),
        "route_table_build_s": table_build_s,
        "table_us_per_query": per_us(table_s),
        "astar_us_per_query": per_us(astar_s),
        "dijkstra_us_per_query": per_us(dijkstra_s),
        "dijkstra_graph_build_s": graph_s,
        "table_disagreements": disagree(&table),
        "trips": trips,
        "astar_disagreements": disagree(&astar),
        "day_rvs": spec.rvs,
        "day_seed": spec.seed,
        "day_orders": scenario.orders.len(),
        "days": days,
        "days_roads_wall_s": roads_total,
        "days_grid_wall_s": grid_total,
        "days_ratio": roads_total / grid_total,
        "threads": rayon::current_num_threads(),
    });
    Ok(out)
}

/// The day's order trips (pickup to drop-off) by kind: both ends in the route table's core
/// (the road extract's box and its ring), both outside, or one of each (crossing). Per kind: the
/// route queries' mean time, and the couriers' straight-line progress (metres a minute, sum of
/// straight-line metres over sum of road minutes) by straight-line distance band.
fn trip_progress(scenario: &urbanhuro_sim::Scenario, reference: f64) -> Value {
    let grid = &scenario.grid;
    let table = grid.courier_roads.as_ref().and_then(|r| r.table.as_ref());
    let bands_km = [0.5, 1.0, 2.0, 4.0, f64::INFINITY];
    let mut out = serde_json::Map::new();
    for kind in ["inside", "outside", "crossing"] {
        let pairs: Vec<(urbanhuro_sim::CellId, urbanhuro_sim::CellId)> = scenario
            .orders
            .iter()
            .map(|o| (o.pickup, o.dropoff))
            .filter(|&(a, b)| {
                let inside = |c| table.is_some_and(|t| t.in_core(grid, c));
                match (inside(a), inside(b)) {
                    (true, true) => kind == "inside",
                    (false, false) => kind == "outside",
                    _ => kind == "crossing",
                }
            })
            .collect();
        let t = Instant::now();
        let costs: Vec<Option<f64>> = pairs
            .iter()
            .map(|&(a, b)| grid.courier_cost(a, b, reference))
            .collect();
        let us = t.elapsed().as_secs_f64() / pairs.len().max(1) as f64 * 1e6;
        let mut metres = vec![0.0; bands_km.len()];
        let mut minutes = vec![0.0; bands_km.len()];
        let mut trips = vec![0u64; bands_km.len()];
        for (&(a, b), c) in pairs.iter().zip(&costs) {
            let (Some(c), m) = (c, grid.euclid_m(a, b)) else {
                continue;
            };
            if m == 0.0 {
                continue;
            }
            let band = bands_km
                .iter()
                .position(|&k| m < k * 1000.0)
                .expect("last is infinite");
            metres[band] += m;
            // A cost is cells at the reference speed.
            minutes[band] += c * grid.cell_m / reference;
            trips[band] += 1;
        }
        let bands: Vec<Value> = (0..bands_km.len())
            .map(|i| {
                serde_json::json!({
                    "below_km": if bands_km[i].is_finite() { Value::from(bands_km[i]) } else { Value::Null },
                    "trips": trips[i],
                    "straight_m_per_min": (minutes[i] > 0.0).then(|| metres[i] / minutes[i]),
                })
            })
            .collect();
        let all_m: f64 = metres.iter().sum();
        let all_min: f64 = minutes.iter().sum();
        out.insert(
            kind.into(),
            serde_json::json!({
                "trips": pairs.len(),
                "us_per_query": us,
                "straight_m_per_min": (all_min > 0.0).then(|| all_m / all_min),
                "bands": bands,
            }),
        );
    }
    Value::Object(out)
}

/// `bench trajectories`: each run of `file` with and without trajectory recording (same events),
/// and the replay page of the recorded runs.
pub fn trajectories(file: &Path, set: &[String]) -> Result<Value> {
    let mut cfg = ExperimentConfig::load(file, set)?;
    cfg.record.trajectories = false;
    let mut with = cfg.clone();
    with.record.trajectories = true;
    let mut runs = Vec::new();
    let mut records = Vec::new();
    for spec in runner::plan(&cfg) {
        let scenario = runner::build_scenario(&cfg, spec.seed, spec.rvs)?;
        let plain = runner::run_one(&cfg, &scenario, &spec, &Quiet)?;
        let recorded = runner::run_one(&with, &scenario, &spec, &Quiet)?;
        if plain.outcome.event_hash != recorded.outcome.event_hash {
            bail!("recording changed the run of {}", spec.model.name());
        }
        let bytes = recorded.trajectory.as_ref().map_or(0, Vec::len);
        runs.push(serde_json::json!({
            "model": spec.model.name(),
            "rvs": spec.rvs,
            "seed": spec.seed,
            "slots": plain.outcome.timings.len(),
            "plain_wall_s": plain.wall_s,
            "trajectories_wall_s": recorded.wall_s,
            "overhead_pct": (recorded.wall_s / plain.wall_s - 1.0) * 100.0,
            "trajectory_bytes": bytes,
        }));
        records.push(recorded);
    }
    let dir = tempfile::tempdir()?;
    urbanhuro_experiment::records::write_all(dir.path(), &with, &records)?;
    let page = dir.path().join("replay.html");
    let models: Vec<String> = cfg.sweep.models.iter().take(2).cloned().collect();
    let first = &records[0].spec;
    let sel = urbanhuro_experiment::replay::ReplaySelection {
        models: Some(models),
        rvs: Some(first.rvs as u64),
        seed: Some(first.seed),
    };
    let replay = urbanhuro_experiment::replay::write_replay(dir.path(), &sel, &page)?;
    let out = serde_json::json!({
        "bench": "trajectories",
        "file": file.display().to_string(),
        "runs": runs,
        "replay_models": replay.models,
        "replay_bytes": replay.bytes,
        "threads": rayon::current_num_threads(),
    });
    Ok(out)
}
