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
//!   stay, orders are kept, robots may go there and couriers move at the road-calibrated speed
//!   (`outside = "reject"` snaps and rejects there too); couriers routed on the road graph
//!   with class speeds (`courier_routing = "roads"`, the default), or on the open grid at the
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

use crate::config::scenario::{CourierRouting, MdrpRuleSet, OutsideExtract, ScenarioKind};
use crate::config::ExperimentConfig;
pub use crate::records::{LOAD_REPORT_JSON, LOAD_REPORT_MD, WEATHER_CSV};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::Path;
use urbanhuro_data::csv_orders::{self, BoxSpec, CsvOrdersOptions, LoadedOrders};
use urbanhuro_data::eleme::{self, ElemeOptions};
use urbanhuro_data::mdrplib::{self, MdrpOptions};
use urbanhuro_data::osm;
use urbanhuro_data::overrides::SimOverrides;
use urbanhuro_data::report::LoadReport;
use urbanhuro_data::supply::CourierSupply;
use urbanhuro_data::weather::{self, WeatherSeries};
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

fn box_spec(
    margin_m: f64,
    bbox_m: Option<[f64; 4]>,
    bbox_deg: Option<[f64; 4]>,
) -> Result<BoxSpec, String> {
    match (bbox_m, bbox_deg) {
        (Some(_), Some(_)) => Err("give `bbox_m` or `bbox_deg`, not both".into()),
        (Some([min_x, min_y, max_x, max_y]), None) => {
            Ok(BoxSpec::metres(min_x, min_y, max_x, max_y))
        }
        (None, Some([south, west, north, east])) => Ok(BoxSpec::Degrees {
            south,
            west,
            north,
            east,
        }),
        (None, None) => Ok(BoxSpec::FromData { margin_m }),
    }
}

/// Adds couriers from `[scenario.couriers]` to a loaded scenario that has none.
fn synthesize_fleet(s: &mut Scenario, supply: &CourierSupply, seed: u64, notes: &mut Vec<String>) {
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

/// The scenario of a loaded orders file, keeping the file (as its load report names it) and
/// each order's line in it in `source` for the road snapping's report.
fn orders_scenario(
    mut l: LoadedOrders,
    name: String,
    source: &mut Option<(std::path::PathBuf, Vec<u64>)>,
) -> Scenario {
    let file = std::path::PathBuf::from(&l.orders_report.file);
    *source = Some((file, std::mem::take(&mut l.order_lines)));
    l.into_scenario(name)
}

/// Builds the scenario of one seed with `rvs` robot start cells, with its inputs' reports.
pub fn build_scenario_with_report(
    cfg: &ExperimentConfig,
    seed: u64,
    rvs: usize,
) -> Result<BuiltScenario, ScenarioError> {
    let fail = |message: String| ScenarioError { seed, message };
    let sc = &cfg.scenario;
    let cell_m = sc.cell_m;
    let mut inputs = ScenarioInputs::default();
    // Projection of degree data (None: metres).
    let mut projection = None;
    let mut own_starts = false;
    // Whether the source gives ready times of its own.
    let mut has_ready = false;
    // The orders' file and each order's line in it, when the orders come from a file.
    let mut order_source = None;
    let missing = |k: &str| {
        fail(format!(
            "`scenario.kind = \"{k}\"` needs a `[scenario.{k}]` section"
        ))
    };
    let mut scenario = match sc.kind {
        ScenarioKind::Synthetic => {
            own_starts = true;
            urbanhuro_data::synthetic::generate(&sc.synthetic, &sc.couriers, cell_m, seed, rvs)
                .map_err(|e| fail(e.to_string()))?
        }
        ScenarioKind::Csv => {
            let c = sc.csv.as_ref().ok_or_else(|| missing("csv"))?;
            let opts = CsvOrdersOptions {
                cell_m,
                bbox: box_spec(c.margin_m, c.bbox_m, c.bbox_deg)
                    .map_err(|m| fail(format!("scenario.csv: {m}")))?,
                allow_extra_columns: c.allow_extra_columns,
                ..CsvOrdersOptions::default()
            };
            let l = csv_orders::load_orders_csv(&c.orders, c.couriers.as_deref(), &opts)
                .map_err(|e| fail(e.to_string()))?;
            projection = l.projection;
            inputs.reports.extend(l.reports().into_iter().cloned());
            let has_couriers = l.couriers.is_some();
            has_ready = l.has_ready_times;
            let mut s =
                orders_scenario(l, format!("csv({})", c.orders.display()), &mut order_source);
            if !has_couriers {
                synthesize_fleet(&mut s, &sc.couriers, seed, &mut inputs.notes);
            }
            s
        }
        ScenarioKind::Eleme => {
            let c = sc.eleme.as_ref().ok_or_else(|| missing("eleme"))?;
            let opts = ElemeOptions {
                cell_m,
                bbox: box_spec(c.margin_m, None, c.bbox_deg)
                    .map_err(|m| fail(format!("scenario.eleme: {m}")))?,
                allow_extra_columns: c.allow_extra_columns,
                fee_outlier_factor: c.fee_outlier_factor,
                min_promised_s: c.min_promised_s,
                max_promised_s: c.max_promised_s,
                max_radius_m: c.max_radius_m,
                max_trip_m: c.max_trip_m,
                ..ElemeOptions::default()
            };
            let l = eleme::load_eleme(&c.orders, &opts).map_err(|e| fail(e.to_string()))?;
            projection = l.projection;
            if let Some(d) = l.reference_date {
                inputs
                    .notes
                    .push(format!("minute 0 of the orders is midnight of {d}"));
            }
            inputs.reports.push(l.orders_report.clone());
            let mut s = orders_scenario(
                l,
                format!("eleme({})", c.orders.display()),
                &mut order_source,
            );
            synthesize_fleet(&mut s, &sc.couriers, seed, &mut inputs.notes);
            s
        }
        ScenarioKind::Mdrplib => {
            let c = sc.mdrplib.as_ref().ok_or_else(|| missing("mdrplib"))?;
            let opts = MdrpOptions {
                cell_m,
                bbox: box_spec(c.margin_m, c.bbox_m, None)
                    .map_err(|m| fail(format!("scenario.mdrplib: {m}")))?,
                fee: c.fee,
                assignment_update: c.assignment_update,
                ..MdrpOptions::default()
            };
            let l = mdrplib::load_mdrplib(&c.instance, &opts).map_err(|e| fail(e.to_string()))?;
            inputs.reports.extend(l.reports().into_iter().cloned());
            inputs
                .notes
                .extend(l.characteristics_mismatches.iter().cloned());
            inputs
                .notes
                .push(format!("instance parameters: {:?}", l.parameters));
            if c.use_instance_parameters {
                inputs.sim_overrides.merge(&l.overrides);
            }
            has_ready = l.loaded.has_ready_times;
            let mut s = orders_scenario(
                l.loaded,
                format!("mdrplib({})", c.instance.display()),
                &mut order_source,
            );
            if c.rules == MdrpRuleSet::Mdrp {
                inputs.notes.push(format!(
                    "MDRP rules: couriers travel ceil(euclidean / {} m/min) between the                      instance's points, one bundle of one restaurant at a time{}",
                    l.mdrp.meters_per_minute,
                    if c.assignment_update {
                        ", with assignment updates"
                    } else {
                        ""
                    }
                ));
                s.mdrp = Some(l.mdrp);
            }
            s
        }
    };

    // Roads.
    if let Some(path) = &sc.roads {
        if scenario.mdrp.is_some() {
            return Err(fail(
                "scenario.roads: couriers under scenario.mdrplib.rules = \"mdrp\" travel the \
                 benchmark's straight legs and use no roads; set rules = \"urbanhuro\" to route \
                 them on the road network"
                    .into(),
            ));
        }
        let net = osm::load_osm(path).map_err(|e| fail(e.to_string()))?;
        let st = &net.stats;
        inputs.notes.push(format!(
            "roads {}: {} nodes, {} ways ({} roads), {} directed edges, {} strongly connected \
             components, largest {} nodes, {} directed edges kept",
            path.display(),
            st.nodes,
            st.ways,
            st.road_ways,
            st.directed_edges,
            st.components,
            st.largest_component_nodes,
            st.kept_edges
        ));
        inputs.reports.push(net.report.clone());
        let g = &scenario.grid;
        let to_metres: Box<dyn Fn(f64, f64) -> (f64, f64)> = match projection {
            Some(p) => Box::new(move |lat, lon| p.project(lat, lon)),
            None => {
                let p = net.centre_projection();
                let cx = g.origin_x + f64::from(g.width) * g.cell_m / 2.0;
                let cy = g.origin_y + f64::from(g.height) * g.cell_m / 2.0;
                inputs.notes.push(
                    "the scenario is in metres: the road extract's centre is placed at the centre \
                     of the scenario's box"
                        .into(),
                );
                Box::new(move |lat, lon| {
                    let (x, y) = p.project(lat, lon);
                    (x + cx, y + cy)
                })
            }
        };
        let cells = net.road_cells(g, &*to_metres);
        inputs.notes.push(format!(
            "road cells open to robots: {} of {} ({} cells in smaller islands closed, {} kept \
             edges outside the box)",
            cells.count(),
            g.len(),
            cells.dropped_island_cells,
            cells.edges_outside_grid
        ));
        let outside = (sc.road_options.outside == OutsideExtract::OpenGrid)
            .then(|| net.cells_outside(g, &*to_metres));
        if let Some(out) = &outside {
            inputs.notes.push(format!(
                "cells outside the extract's box (open grid): {} of {}",
                out.iter().filter(|&&o| o).count(),
                g.len()
            ));
        }
        let snap = osm::snap_scenario(
            &mut scenario,
            &cells.open,
            outside.as_deref(),
            sc.road_options.max_snap_m,
            path,
            order_source
                .as_ref()
                .map(|(f, lines)| (f.as_path(), lines.as_slice())),
        )
        .map_err(|e| fail(e.to_string()))?;
        inputs.notes.push(format!(
            "orders with a point outside the extract (kept on the open grid): {} of {}",
            snap.noted(osm::rules::OUTSIDE_EXTRACT),
            scenario.orders.len()
        ));
        inputs.reports.push(snap);
        own_starts = false;
        let calibrated = net.calibrated_courier_speed();
        if let Some(v) = calibrated {
            inputs.notes.push(format!(
                "courier speed calibrated on the road graph (open-grid equivalent): {v:.1} m/min"
            ));
        }
        match sc.road_options.courier_routing {
            CourierRouting::Roads => {
                let mut roads = net.courier_roads(&scenario.grid, &*to_metres);
                if let Some(out) = &outside {
                    let open_speed = calibrated.unwrap_or(cfg.sim.courier_speed_m_per_min);
                    roads = osm::open_outside(roads, &scenario.grid, out, open_speed as f32);
                }
                let roads = roads.with_table(&scenario.grid, sc.road_options.route_table_max_cells);
                inputs.notes.push(match &roads.table {
                    Some(t) => format!(
                        "courier routes by table: {} core cells (the road extract's box and a \
                         ring), staircases outside",
                        t.core_cells()
                    ),
                    None => "courier routes by A* (no uniform outside, or a core over \
                             scenario.road_options.route_table_max_cells)"
                        .into(),
                });
                let roads = if roads.table.is_none() {
                    osm::with_landmarks(roads, &scenario.grid)
                } else {
                    roads
                };
                inputs.notes.push(format!(
                    "couriers routed on the road graph: {} cell moves on roads, fastest {:.0} \
                     m/min, off-road moves {:.1} m/min",
                    roads.road_moves(),
                    roads.max_m_per_min,
                    roads.offroad_m_per_min
                ));
                scenario.grid.courier_roads = Some(roads);
            }
            CourierRouting::Calibrated => {
                if let Some(v) = calibrated {
                    inputs.sim_overrides.merge(&SimOverrides {
                        courier_speed_m_per_min: Some(v),
                        ..SimOverrides::default()
                    });
                }
            }
            CourierRouting::Grid => {}
        }
        scenario
            .grid
            .build_rv_table(sc.road_options.route_table_max_cells);
        inputs.notes.push(match &scenario.grid.rv_table {
            Some(t) => format!("robot routes by table: {} core cells", t.core_cells()),
            None => "robot routes by A*".into(),
        });
    }

    // Weather.
    if let Some(w) = &sc.weather {
        let date = weather::parse_date(&w.date).ok_or_else(|| {
            fail(format!(
                "scenario.weather.date: {:?} is not a date YYYY-MM-DD",
                w.date
            ))
        })?;
        let last = scenario
            .orders
            .iter()
            .map(|o| o.deadline)
            .chain(scenario.couriers.iter().map(|c| c.off))
            .chain(std::iter::once(
                cfg.sim.start_minute.saturating_add(cfg.sim.duration_min),
            ))
            .max()
            .unwrap_or(0);
        let days = last.div_ceil(1440).max(1);
        let (series, report) = weather::load_weather(&w.file, date, days, &w.options())
            .map_err(|e| fail(e.to_string()))?;
        scenario.environment = series.environment();
        inputs.reports.push(report);
        inputs.weather = Some(series);
    }

    // Food preparation, after the roads have placed the pickups and drop-offs.
    if sc.preparation.draws_for(has_ready) {
        let mut sim = cfg.sim.clone();
        inputs.sim_overrides.apply(&mut sim);
        let service = f64::from(sim.pickup_service_min + sim.dropoff_service_min);
        let st = sc.preparation.draw(
            &mut scenario.orders,
            &scenario.grid,
            sim.courier_speed_m_per_min,
            service,
            seed,
        );
        inputs.notes.push(format!(
            "preparation drawn ([scenario.preparation]): {} orders, mean {:.1} min, {} capped so \
             that a courier waiting at the shop meets the promise",
            st.drawn, st.mean_min, st.capped
        ));
    }

    // Robot starts.
    if !own_starts {
        let open: Vec<CellId> = (0..scenario.grid.len() as u32)
            .filter(|&c| scenario.grid.rv_accessible(c))
            .collect();
        if open.is_empty() && rvs > 0 {
            return Err(fail("no cell is open to robots".into()));
        }
        let mut r = ChaCha8Rng::seed_from_u64(seed);
        r.set_stream(7);
        scenario.rv_starts = (0..rvs)
            .map(|_| open[r.random_range(0..open.len())])
            .collect();
    }

    for r in &inputs.reports {
        r.check().map_err(|e| fail(e.to_string()))?;
    }
    inputs.scenario = scenario.name.clone();
    Ok(BuiltScenario { scenario, inputs })
}

#[cfg(test)]
mod tests;
