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

/// What the scenario's input files did (load reports, notes, `[sim]` values replaced), Markdown.
pub const LOAD_REPORT_MD: &str = "load_report.md";
/// The same as JSON.
pub const LOAD_REPORT_JSON: &str = "load_report.json";
/// The hourly weather series used (only with `[scenario.weather]`).
pub const WEATHER_CSV: &str = "weather.csv";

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
mod tests {
    use super::*;
    use std::path::PathBuf;

    fn cfg(text: &str) -> ExperimentConfig {
        let base = "[sweep]\nmodels = [\"fastd\"]\nrvs = [5]\nseeds = [1]\n";
        ExperimentConfig::from_toml_str(&format!("{base}{text}"), Path::new("x.toml"), &[])
            .unwrap_or_else(|e| panic!("{e}"))
    }

    /// The scenario of the experiment `text`, built for seed 2 and checked valid for 4 robots.
    fn built(text: &str) -> BuiltScenario {
        let b = build_scenario_with_report(&cfg(text), 2, 4).unwrap();
        b.scenario.validate(4).unwrap();
        b
    }

    fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    const OSM: &str = "<osm><bounds minlat=\"31.229\" minlon=\"121.469\" maxlat=\"31.241\" maxlon=\"121.481\"/>\
<node id=\"1\" lat=\"31.230\" lon=\"121.470\"/><node id=\"2\" lat=\"31.230\" lon=\"121.480\"/>\
<node id=\"3\" lat=\"31.240\" lon=\"121.480\"/><node id=\"4\" lat=\"31.240\" lon=\"121.470\"/>\
<way id=\"1\"><nd ref=\"1\"/><nd ref=\"2\"/><nd ref=\"3\"/><nd ref=\"4\"/><nd ref=\"1\"/><tag k=\"highway\" v=\"residential\"/></way></osm>";

    fn weather_csv() -> String {
        let mut s = "No,year,month,day,hour,season,PM_US Post,DEWP,HUMI,PRES,TEMP,cbwd,Iws,precipitation,Iprec\n".to_string();
        for h in 0..24 {
            let p = match h {
                12 => "9.0",
                13 => "NA",
                14 => "1.0",
                _ => "0",
            };
            s += &format!("{h},2013,7,8,{h},1,NA,1,50,1000,20,NE,3,{p},0\n");
        }
        s
    }

    /// A partial extract: orders beyond the extract's box are kept on the open grid by default
    /// (robots may go there, couriers move at the calibrated speed), rejected with
    /// `outside = "reject"`; a run on the kept day accounts for every order.
    #[test]
    fn partial_extract_keeps_the_day_on_the_open_grid() {
        let d = tempfile::tempdir().unwrap();
        let r = write(d.path(), "roads.osm", OSM);
        let mut text =
            "id,created,pickup_x,pickup_y,dropoff_x,dropoff_y,deadline,fee\n".to_string();
        // Ten orders inside the extract (the box centre is 2,500 m, 2,500 m), ten far outside.
        for i in 0..10 {
            text += &format!("{i},{},2030,2500,2500,1950,{},5\n", 600 + i, 660 + i);
            text += &format!(
                "{},{},300,300,4700,{},{},5\n",
                100 + i,
                600 + i,
                4000 + 50 * i,
                700 + i
            );
        }
        let csv = write(d.path(), "o.csv", &text);
        let config = |outside: &str| {
            cfg(&format!(
                "[scenario]\nkind = \"csv\"\nroads = {:?}\n[scenario.csv]\norders = {:?}\n\
                 bbox_m = [0.0, 0.0, 5000.0, 5000.0]\n[scenario.couriers]\ncouriers_at_noon = 10\n\
                 [scenario.road_options]\nmax_snap_m = 300.0\noutside = \"{outside}\"\n",
                r.display().to_string(),
                csv.display().to_string()
            ))
        };
        let open = config("open_grid");
        let b = build_scenario_with_report(&open, 1, 4).unwrap();
        b.scenario.validate(4).unwrap();
        assert_eq!(b.scenario.orders.len(), 20);
        let snap = b.inputs.reports.last().unwrap();
        assert_eq!(
            snap.rules.get("note.outside_extract"),
            Some(&10),
            "{snap:?}"
        );
        let g = &b.scenario.grid;
        let corner = g.cell_of_point(300.0, 300.0).unwrap();
        assert!(
            g.rv_accessible(corner),
            "robots may use the open grid outside"
        );
        let far = b.scenario.orders.iter().find(|o| o.id == 100).unwrap();
        assert_eq!(far.pickup, corner, "a point outside is not snapped");
        let roads = g.courier_roads.as_ref().unwrap();
        assert!(
            roads.move_speed(corner, urbanhuro_sim::Dir::ALL[0]) > roads.offroad_m_per_min as f64
        );
        let recs = crate::runner::run_sweep(&open, 1, &crate::runner::Quiet).unwrap();
        assert_eq!(recs[0].outcome.metrics.orders_created, 20);
        // Routes by table (the extract inside the open grid), or by A* with a limit of 0: the
        // same travel times.
        assert!(roads.table.is_some() && g.rv_table.is_some());
        let mut no_tables = open.clone();
        no_tables.scenario.road_options.route_table_max_cells = 0;
        let bn = build_scenario_with_report(&no_tables, 1, 4).unwrap();
        let gn = &bn.scenario.grid;
        assert!(gn.courier_roads.as_ref().unwrap().table.is_none() && gn.rv_table.is_none());
        assert!(bn
            .inputs
            .notes
            .iter()
            .any(|n| n.contains("courier routes by A*")));
        let (a, c) = (corner, far.dropoff);
        let (t, s) = (
            g.courier_cost(a, c, 250.0).unwrap(),
            gn.courier_cost(a, c, 250.0).unwrap(),
        );
        assert!((t - s).abs() <= 1e-9 * s, "{t} vs {s}");
        let reject = config("reject");
        let b = build_scenario_with_report(&reject, 1, 4).unwrap();
        assert_eq!(b.scenario.orders.len(), 10);
        let snap = b.inputs.reports.last().unwrap();
        assert_eq!(
            snap.rules.get("rejected.off_road_network"),
            Some(&10),
            "{snap:?}"
        );
        // Rejected while snapping, the orders keep their lines in the orders file (the far
        // orders are every second data row, from line 3).
        assert!(snap.file.contains("o.csv (snapped to "), "{}", snap.file);
        assert_eq!(
            snap.example_lines.get("rejected.off_road_network"),
            Some(&vec![3, 5, 7, 9, 11]),
            "{snap:?}"
        );
        assert!(!b.scenario.grid.rv_accessible(corner));
    }

    #[test]
    fn eleme_with_roads_and_weather() {
        let d = tempfile::tempdir().unwrap();
        let mut orders =
            "amt,fee,p_t,shop_long,shop_lat,user_long,user_lat,create,hour\n".to_string();
        for i in 0..40 {
            orders += &format!(
                "20,5,1800,121.47{},31.23{}1,121.4{}5,31.23{}9,2024-05-16 11:{:02}:00,11\n",
                i % 10,
                i % 10,
                7 + i % 2,
                (i + 3) % 10,
                i
            );
        }
        let o = write(d.path(), "orders.csv", &orders);
        let r = write(d.path(), "roads.osm", OSM);
        let w = write(d.path(), "w.csv", &weather_csv());
        let c = cfg(&format!(
            "[scenario]\nkind = \"eleme\"\nroads = {:?}\n[scenario.eleme]\norders = {:?}\n\
             [scenario.weather]\nfile = {:?}\ndate = \"2013-07-08\"\n",
            r.display().to_string(),
            o.display().to_string(),
            w.display().to_string()
        ));
        let b = build_scenario_with_report(&c, 1, 5).unwrap();
        let s = &b.scenario;
        s.validate(5).unwrap();
        assert!(s.grid.has_closed_cells());
        assert!(!s.couriers.is_empty());
        for o in &s.orders {
            assert!(s.grid.rv_accessible(o.pickup) && s.grid.rv_accessible(o.dropoff));
        }
        assert_eq!(b.inputs.reports.len(), 4, "{:?}", b.inputs.reports);
        // Couriers are routed on the roads by default; "calibrated" gives one open-grid speed.
        let roads = s
            .grid
            .courier_roads
            .as_ref()
            .expect("courier roads by default");
        assert!(roads.road_moves() > 0);
        assert!(b.inputs.sim_overrides.courier_speed_m_per_min.is_none());
        assert!(b
            .inputs
            .notes
            .iter()
            .any(|n| n.contains("couriers routed on the road graph")));
        let mut cal = c.clone();
        cal.scenario.road_options.courier_routing = CourierRouting::Calibrated;
        let bc = build_scenario_with_report(&cal, 1, 5).unwrap();
        assert!(bc.scenario.grid.courier_roads.is_none());
        assert!(bc.inputs.sim_overrides.courier_speed_m_per_min.is_some());
        assert!(s.environment.rv_grounded(12 * 60));
        assert_eq!(s.environment.speed_factor(13 * 60), 0.7);
        assert_eq!(s.environment.speed_factor(14 * 60), 0.85);
        // Same seed, same scenario; smaller fleets are prefixes.
        let b2 = build_scenario_with_report(&c, 1, 3).unwrap();
        assert_eq!(b2.scenario.rv_starts[..], s.rv_starts[..3]);
        let out = tempfile::tempdir().unwrap();
        b.inputs.write(out.path()).unwrap();
        let md = std::fs::read_to_string(out.path().join("load_report.md")).unwrap();
        assert!(
            md.contains("(snapped to ") && md.contains("### Weather"),
            "{md}"
        );
        assert!(out.path().join("weather.csv").is_file());
        let json = std::fs::read_to_string(out.path().join("load_report.json")).unwrap();
        assert!(json.contains("rows_read"));
        // The resolved config round-trips.
        let again =
            ExperimentConfig::from_toml_str(&c.resolved_toml(), Path::new("r.toml"), &[]).unwrap();
        assert_eq!(again.scenario, c.scenario);
    }

    #[test]
    fn mdrplib_overrides_and_csv_without_couriers() {
        let d = tempfile::tempdir().unwrap();
        let inst = d.path().join("inst");
        std::fs::create_dir(&inst).unwrap();
        write(
            &inst,
            "instance_parameters.txt",
            "a\tb\tc\td\te\tf\tg\n320\t4\t4\t40\t90\t10\t15\n",
        );
        write(
            &inst,
            "restaurants.txt",
            "restaurant\tx\ty\nr1\t1000\t1000\n",
        );
        write(
            &inst,
            "orders.txt",
            "order\tx\ty\tplacement_time\trestaurant\tready_time\no1\t1500\t1200\t600\tr1\t615\n",
        );
        write(
            &inst,
            "couriers.txt",
            "courier\tx\ty\ton_time\toff_time\nc1\t1100\t1100\t500\t800\n",
        );
        let text = format!(
            "[scenario]\nkind = \"mdrplib\"\n[scenario.mdrplib]\ninstance = {:?}\n",
            inst.display().to_string()
        );
        let (b, c) = (built(&text), cfg(&text));
        assert_eq!(b.scenario.couriers.len(), 1);
        assert_eq!(b.inputs.sim_overrides.courier_speed_m_per_min, Some(320.0));
        assert_eq!(b.inputs.reports.len(), 3);
        // resolved.toml is the configuration that ran: the instance's speed, not the default,
        // and rerunning it runs the same configuration again.
        let recs = crate::runner::run_sweep(&c, 1, &crate::runner::Quiet).unwrap();
        let out = d.path().join("out");
        crate::records::write_all(&out, &c, &recs).unwrap();
        let text = std::fs::read_to_string(out.join(crate::records::RESOLVED_TOML)).unwrap();
        let ran = ExperimentConfig::from_toml_str(&text, Path::new("r.toml"), &[]).unwrap();
        assert_eq!(ran.sim.courier_speed_m_per_min, 320.0);
        assert_ne!(c.sim.courier_speed_m_per_min, 320.0);
        let again = crate::runner::run_sweep(&ran, 1, &crate::runner::Quiet).unwrap();
        // Everything but the wall time.
        let no_wall = |r: &[crate::runner::RunRecord]| {
            let text = crate::records::summary_csv(r);
            let rows: Vec<Vec<&str>> = text.lines().map(|l| l.split(',').collect()).collect();
            let w = rows[0].iter().position(|c| *c == "wall_s").unwrap();
            rows.iter()
                .map(|row| [&row[..w], &row[w + 1..]].concat().join(","))
                .collect::<Vec<_>>()
        };
        assert_eq!(no_wall(&again), no_wall(&recs));
        let csv = write(
            d.path(),
            "o.csv",
            "id,created,pickup_x,pickup_y,dropoff_x,dropoff_y,deadline,fee\n1,600,0,0,900,900,640,5\n2,610,100,100,300,300,650,5\n",
        );
        let b = built(&format!(
            "[scenario]\nkind = \"csv\"\n[scenario.csv]\norders = {:?}\n[scenario.couriers]\ncouriers_at_noon = 10\n",
            csv.display().to_string()
        ));
        assert!(!b.scenario.couriers.is_empty());
        assert!(b.inputs.sim_overrides.is_empty());
        // Roads on a metre scenario: centred on the box.
        let r = write(d.path(), "roads.osm", OSM);
        let b = built(&format!(
            "[scenario]\nkind = \"csv\"\nroads = {:?}\n[scenario.csv]\norders = {:?}\n\
             [scenario.road_options]\nmax_snap_m = 5000.0\ncourier_routing = \"grid\"\n",
            r.display().to_string(),
            csv.display().to_string()
        ));
        assert!(b.scenario.grid.has_closed_cells());
        assert!(b.inputs.sim_overrides.is_empty());
    }

    #[test]
    fn config_errors_are_clear() {
        // A source kind without its section and a bad weather date fail when the file loads.
        let load_err = |text: &str| {
            let base = "[sweep]\nmodels = [\"fastd\"]\nrvs = [5]\nseeds = [1]\n";
            ExperimentConfig::from_toml_str(&format!("{base}{text}"), Path::new("x.toml"), &[])
                .unwrap_err()
                .to_string()
        };
        let e = load_err("[scenario]\nkind = \"eleme\"\n");
        assert!(
            e.contains("[scenario.eleme]") && e.contains("x.toml"),
            "{e}"
        );
        let c = cfg("[scenario]\nkind = \"csv\"\n[scenario.csv]\norders = \"/nonexistent.csv\"\n");
        let e = build_scenario_with_report(&c, 1, 1)
            .unwrap_err()
            .to_string();
        assert!(e.contains("/nonexistent.csv"), "{e}");
        let e = ExperimentConfig::from_toml_str(
            "[sweep]\nmodels = [\"fastd\"]\nrvs = [5]\nseeds = [1]\n[scenario.eleme]\norders = \"x\"\nbogus = 1\n",
            Path::new("x.toml"),
            &[],
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("bogus"), "{e}");
        let e = load_err("[scenario.weather]\nfile = \"w.csv\"\ndate = \"2013-02-30\"\n");
        assert!(e.contains("scenario.weather.date"), "{e}");
    }

    #[test]
    fn synthetic_city_is_the_generator_plus_drawn_preparation() {
        let city = "[scenario.synthetic]\nwidth_m = 3000.0\nheight_m = 3000.0\norders_per_day = 300\nrestaurants = 20\nhotspots = 3\n[scenario.couriers]\ncouriers_at_noon = 20\n";
        let c = cfg(&format!("{city}[scenario.preparation]\nmode = \"none\"\n"));
        let b = build_scenario_with_report(&c, 4, 6).unwrap();
        let direct = urbanhuro_data::synthetic::generate(
            &c.scenario.synthetic,
            &c.scenario.couriers,
            50.0,
            4,
            6,
        )
        .unwrap();
        assert_eq!(b.scenario, direct);
        assert!(b.inputs.reports.is_empty());
        // By default the synthetic city (no ready times of its own) gets drawn preparation.
        let d = build_scenario_with_report(&cfg(city), 4, 6).unwrap();
        assert_eq!(d.scenario.couriers, direct.couriers);
        let waits = d
            .scenario
            .orders
            .iter()
            .filter(|o| o.ready > o.created)
            .count();
        assert!(waits > 200, "{waits} of 300 orders wait for their food");
        assert!(d.scenario.orders.iter().all(|o| o.ready <= o.deadline));
        assert!(d
            .inputs
            .notes
            .iter()
            .any(|n| n.contains("preparation drawn")));
    }
}
