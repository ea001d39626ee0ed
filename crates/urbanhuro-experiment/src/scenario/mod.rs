//! `[scenario]` (paper Sec. IV-A.3; model-spec sections 1-3): where a run's city and demand come
//! from, and how it is built for one seed. Each source lives in `urbanhuro-data`; this file only
//! maps configuration to loaders, so adding a source means one variant, one config section and one
//! match arm here.
//!
//! # Kinds
//!
//! | `kind` | section | source |
//! |---|---|---|
//! | `synthetic` (default) | `[scenario.synthetic]` | the synthetic Shanghai-like city, needs no file |
//! | `csv` | `[scenario.csv]` | the generic orders CSV (+ optional couriers CSV) of `urbanhuro_data::csv_orders` |
//! | `eleme` | `[scenario.eleme]` | an Ele.me-format order export (`urbanhuro_data::eleme`) |
//! | `mdrplib` | `[scenario.mdrplib]` | an MDRPLIB instance directory (`urbanhuro_data::mdrplib`) |
//!
//! For every kind, `roads = "file.osm"` adds an OSM road extract (`[scenario.road_options]`) and
//! `[scenario.weather]` an hourly weather file and a date.
//!
//! **Paths** in these sections are used as written: a relative path resolves against the current
//! directory of the process (the experiments in `experiments/` are run from the repository root,
//! so their paths start with `../shared/data/`).
//!
//! # What a file-based scenario gets
//!
//! * Couriers: from the file when it has them (MDRPLIB, CSV with a couriers file); otherwise
//!   from `[scenario.couriers]` (`urbanhuro_data::supply::CourierSupply`: couriers on duty by
//!   hour, by default the paper's authors' hourly counts, scaled by `couriers_at_noon` or by
//!   `orders_per_courier_at_peak`), the same section the synthetic city uses; shifts start near
//!   the pickups, random stream of the seed.
//! * Food preparation: `[scenario.preparation]` (`urbanhuro_data::preparation`): ready times from
//!   the data where the source has them (MDRPLIB, a CSV `ready` column), drawn from the MDRPLIB
//!   preparation quantiles otherwise, after the roads have placed the orders.
//! * Robot start cells: uniform (with replacement) over the robot-open cells, from a ChaCha8
//!   stream keyed by the seed; the first `n` form a fleet of `n`. (The synthetic city keeps its
//!   own starts unless roads are loaded, which re-draws them on road cells.)
//! * Roads: robot-open cells = cells crossed by the extract's largest strongly connected
//!   component; pickups, drop-offs and courier starts snapped to the nearest road cell; orders
//!   farther than `max_snap_m` from every road cell rejected; outside the extract's box
//!   (`[scenario.road_options] outside = "open_grid"`, the default) the open grid instead: points
//!   stay, orders are kept, robots may go there and couriers move at the open grid's speed
//!   (`outside = "reject"` snaps and rejects there too); couriers routed on the road graph
//!   at their one speed (`courier_routing = "roads"`, the default), or on the open grid at the
//!   speed calibrated on the road graph (`"calibrated"`) or at `sim.courier_speed_m_per_min`
//!   (`"grid"`) (see `urbanhuro_data::osm`). Data in degrees (CSV in lat/lng, Ele.me) is placed by its own
//!   projection; data in metres (synthetic, MDRPLIB, CSV in x/y) has no geographic anchor, so the
//!   extract's centre is placed at the centre of the scenario's box.
//! * Weather: the series from `date`, for as many days as the run and the scenario span;
//!   speed factors and robot grounding per hour (see `urbanhuro_data::weather`).
//! * MDRPLIB: the instance's speed, service times and maximum click-to-door replace the `[sim]`
//!   values unless `use_instance_parameters = false`.
//!
//! Every report (one per input file, plus the road snapping) and the `[sim]` values replaced are
//! returned by [`build_scenario_with_report`] and written beside the results as
//! `load_report.md` / `load_report.json` (and the weather series as `weather.csv`). The reports do
//! not depend on the seed (only synthesized couriers and robot starts do).

mod city;
mod couriers;
mod preparation;
mod roads;
mod weather;

use crate::config::ExperimentConfig;
pub use crate::records::{LOAD_REPORT_JSON, LOAD_REPORT_MD, WEATHER_CSV};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::Path;
use urbanhuro_data::overrides::SimOverrides;
use urbanhuro_data::report::LoadReport;
use urbanhuro_data::weather::WeatherSeries;
use urbanhuro_sim::{CellId, Scenario};

/// A scenario that could not be built: a loader's error (naming file, line and column) or a
/// configuration the sources cannot serve.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("scenario (seed {seed}): {message}")]
pub struct ScenarioError {
    /// Seed.
    pub seed: u64,
    /// Cause.
    pub message: String,
}

/// What the inputs of a scenario did: one report per input file, free-form notes, the `[sim]`
/// values the sources replace, and the weather series used.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ScenarioInputs {
    /// The scenario's name.
    pub scenario: String,
    /// Load reports, in loading order.
    pub reports: Vec<LoadReport>,
    /// Facts about the inputs (network statistics, synthesized fleet, ...).
    pub notes: Vec<String>,
    /// `[sim]` values the sources replace (applied by the runner).
    pub sim_overrides: SimOverrides,
    /// The weather series used, when `[scenario.weather]` is given.
    pub weather: Option<WeatherSeries>,
}

impl ScenarioInputs {
    /// `load_report.md`.
    pub fn to_markdown(&self) -> String {
        let mut s = format!("# Inputs of scenario `{}`\n\n", self.scenario);
        if self.reports.is_empty() {
            s.push_str("No input file (generated scenario).\n\n");
        }
        for r in &self.reports {
            s.push_str(&r.to_markdown());
            s.push('\n');
        }
        if !self.notes.is_empty() {
            s.push_str("### Notes\n\n");
            for n in &self.notes {
                s.push_str(&format!("- {n}\n"));
            }
            s.push('\n');
        }
        let mut sim = urbanhuro_sim::SimConfig::default();
        let lines = self.sim_overrides.apply(&mut sim);
        if !lines.is_empty() {
            s.push_str("### `[sim]` values replaced by the inputs\n\n");
            for l in lines {
                let key = l.split(':').next().unwrap_or_default();
                let new = l.rsplit("-> ").next().unwrap_or_default();
                s.push_str(&format!("- `{key}` = {new}\n"));
            }
            s.push('\n');
        }
        if let Some(w) = &self.weather {
            let (d, r, h) = w.class_counts();
            s.push_str(&format!(
                "### Weather\n\nFrom {}: {} hours ({d} dry, {r} rain, {h} heavy rain), {} hours \
                 missing from the file (filled); series in `weather.csv`.\n",
                w.date,
                w.hours.len(),
                w.missing_hours
            ));
        }
        s
    }

    /// Writes `load_report.md`, `load_report.json` and, with weather, `weather.csv` into `dir`.
    pub fn write(&self, dir: &Path) -> std::io::Result<()> {
        std::fs::create_dir_all(dir)?;
        std::fs::write(dir.join(LOAD_REPORT_MD), self.to_markdown())?;
        let json = serde_json::to_string_pretty(self).map_err(std::io::Error::other)?;
        std::fs::write(dir.join(LOAD_REPORT_JSON), json)?;
        if let Some(w) = &self.weather {
            std::fs::write(dir.join(WEATHER_CSV), w.to_csv())?;
        }
        Ok(())
    }
}

/// A scenario with what its inputs did.
#[derive(Clone, Debug, PartialEq)]
pub struct BuiltScenario {
    /// The scenario.
    pub scenario: Scenario,
    /// Reports, notes, overrides, weather.
    pub inputs: ScenarioInputs,
}

/// Builds the scenario of one seed with `rvs` robot start cells.
pub fn build_scenario(
    cfg: &ExperimentConfig,
    seed: u64,
    rvs: usize,
) -> Result<Scenario, ScenarioError> {
    build_scenario_with_report(cfg, seed, rvs).map(|b| b.scenario)
}

/// A scenario being built: the scenario so far, what its inputs did, and what later stages
/// need to know of the source.
struct Stage {
    scenario: Scenario,
    inputs: ScenarioInputs,
    /// Projection of degree data (None: metres).
    projection: Option<urbanhuro_data::place::Equirectangular>,
    /// Whether the source placed the robots' start cells itself (the synthetic city).
    own_starts: bool,
    /// Whether the source gives ready times of its own.
    has_ready: bool,
    /// The orders' file and each order's line in it, when the orders come from a file.
    order_source: Option<(std::path::PathBuf, Vec<u64>)>,
}

/// Builds the scenario of one seed with `rvs` robot start cells, with its inputs' reports, in
/// stages: the city and demand ([`city`]), roads ([`roads`]), weather ([`weather`]), food
/// preparation ([`preparation`]), then the robots' start cells.
pub fn build_scenario_with_report(
    cfg: &ExperimentConfig,
    seed: u64,
    rvs: usize,
) -> Result<BuiltScenario, ScenarioError> {
    let fail = |message: String| ScenarioError { seed, message };
    let sc = &cfg.scenario;
    let mut st = city::load(cfg, seed, rvs)?;
    if let Some(path) = &sc.roads {
        roads::add(cfg, &mut st, path, &fail)?;
    }
    if let Some(w) = &sc.weather {
        weather::add(cfg, &mut st, w, &fail)?;
    }
    preparation::draw(cfg, &mut st, seed);
    if !st.own_starts {
        robot_starts(&mut st, rvs, seed, &fail)?;
    }
    let Stage {
        scenario,
        mut inputs,
        ..
    } = st;
    for r in &inputs.reports {
        r.check().map_err(|e| fail(e.to_string()))?;
    }
    inputs.scenario = scenario.name.clone();
    Ok(BuiltScenario { scenario, inputs })
}

/// Robot start cells: uniform (with replacement) over the robot-open cells, from stream 7 of
/// the seed.
fn robot_starts(
    st: &mut Stage,
    rvs: usize,
    seed: u64,
    fail: &dyn Fn(String) -> ScenarioError,
) -> Result<(), ScenarioError> {
    let open: Vec<CellId> = (0..st.scenario.grid.len() as u32)
        .filter(|&c| st.scenario.grid.rv_accessible(c))
        .collect();
    if open.is_empty() && rvs > 0 {
        return Err(fail("no cell is open to robots".into()));
    }
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(7);
    st.scenario.rv_starts = (0..rvs)
        .map(|_| open[r.random_range(0..open.len())])
        .collect();
    Ok(())
}

#[cfg(test)]
mod tests;
