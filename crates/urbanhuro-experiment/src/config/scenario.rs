//! `[scenario]` of an experiment file (paper Sec. IV-A.3; model-spec sections 1-3): where a run's
//! city and demand come from (the kinds and their sections are listed in [`crate::scenario`], which
//! builds the scenario from them).
//!
//! The source sections repeat the fields of the data crate's option structs instead of
//! embedding them with `#[serde(flatten)]`: serde cannot combine `flatten` with
//! `deny_unknown_fields`, and a misspelt key must stay an error naming it.

use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use urbanhuro_data::csv_orders::DEFAULT_MARGIN_M;
use urbanhuro_data::eleme::ElemeOptions;
use urbanhuro_data::mdrplib::MdrpFee;
use urbanhuro_data::preparation::Preparation;
use urbanhuro_data::supply::CourierSupply;
use urbanhuro_data::synthetic::SyntheticConfig;
use urbanhuro_data::weather::WeatherOptions;

/// Where the scenario comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ScenarioKind {
    /// The synthetic Shanghai-like city (default; needs no data file).
    Synthetic,
    /// The generic orders CSV (`[scenario.csv]`).
    Csv,
    /// An Ele.me-format order export (`[scenario.eleme]`).
    Eleme,
    /// An MDRPLIB instance directory (`[scenario.mdrplib]`).
    Mdrplib,
}

fn default_margin() -> f64 {
    DEFAULT_MARGIN_M
}

/// `[scenario.csv]`: the generic orders CSV.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CsvSourceConfig {
    /// Orders CSV (columns in `urbanhuro_data::csv_orders`).
    pub orders: PathBuf,
    /// Optional couriers CSV with shifts; without it couriers are synthesized.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub couriers: Option<PathBuf>,
    /// Ignore unknown columns (listed in the report) instead of failing.
    #[serde(default)]
    pub allow_extra_columns: bool,
    /// Margin around the data's bounding box, metres (when no explicit box).
    #[serde(default = "default_margin")]
    pub margin_m: f64,
    /// Explicit box in the data's metres, `[min_x, min_y, max_x, max_y]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bbox_m: Option<[f64; 4]>,
    /// Explicit box in degrees, `[south, west, north, east]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bbox_deg: Option<[f64; 4]>,
}

/// `[scenario.eleme]`: an Ele.me-format export (rules in `urbanhuro_data::eleme`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ElemeSourceConfig {
    /// The export (CSV with header `amt,fee,p_t,shop_long,shop_lat,user_long,user_lat,create,hour`).
    pub orders: PathBuf,
    /// Ignore unknown columns (listed in the report) instead of failing.
    #[serde(default)]
    pub allow_extra_columns: bool,
    /// Margin around the data's bounding box, metres (when no explicit box).
    #[serde(default = "default_margin")]
    pub margin_m: f64,
    /// The sensing box in degrees, `[south, west, north, east]`: the grid covers it and
    /// coverage counts all of it (outside the road extract it is open grid); orders with a point
    /// outside it are rejected and counted. Absent: the orders' bounding box plus `margin_m`.
    /// `experiments/eleme.toml` gives the paper's authors' study box.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bbox_deg: Option<[f64; 4]>,
    /// Fees above this times the median are repaired to the median.
    #[serde(default = "ElemeSourceConfig::d_fee")]
    pub fee_outlier_factor: f64,
    /// Promised durations below this (seconds) are repaired to the median.
    #[serde(default = "ElemeSourceConfig::d_min_pt")]
    pub min_promised_s: f64,
    /// Promised durations above this (seconds) are repaired to the median.
    #[serde(default = "ElemeSourceConfig::d_max_pt")]
    pub max_promised_s: f64,
    /// Points farther than this from the median point (metres) are far outliers.
    #[serde(default = "ElemeSourceConfig::d_radius")]
    pub max_radius_m: f64,
    /// Trips longer than this straight line (metres) are far outliers.
    #[serde(default = "ElemeSourceConfig::d_trip")]
    pub max_trip_m: f64,
}

impl ElemeSourceConfig {
    fn d_fee() -> f64 {
        ElemeOptions::default().fee_outlier_factor
    }
    fn d_min_pt() -> f64 {
        ElemeOptions::default().min_promised_s
    }
    fn d_max_pt() -> f64 {
        ElemeOptions::default().max_promised_s
    }
    fn d_radius() -> f64 {
        ElemeOptions::default().max_radius_m
    }
    fn d_trip() -> f64 {
        ElemeOptions::default().max_trip_m
    }
}

fn yes() -> bool {
    true
}

/// `[scenario.mdrplib]`: an MDRPLIB instance directory.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MdrplibSourceConfig {
    /// The instance directory (with `orders.txt`, `restaurants.txt`, `couriers.txt`,
    /// `instance_parameters.txt`).
    pub instance: PathBuf,
    /// Fees: `"flat"` (pay per order) or `"distance"` (pay per order x distance / mean distance).
    #[serde(default)]
    pub fee: MdrpFee,
    /// Margin around the data's bounding box, metres (when no explicit box).
    #[serde(default = "default_margin")]
    pub margin_m: f64,
    /// Explicit box in the instance's metres, `[min_x, min_y, max_x, max_y]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bbox_m: Option<[f64; 4]>,
    /// Replace `sim.courier_speed_m_per_min`, the service minutes and `sim.max_wait_min` by the
    /// instance's parameters.
    #[serde(default = "yes")]
    pub use_instance_parameters: bool,
    /// Whose rules couriers follow: `"mdrp"` (the benchmark's: straight legs of
    /// `ceil(euclidean / meters_per_minute)` minutes, one bundle of one restaurant at a time, no
    /// pickup after the shift; `urbanhuro_sim::mdrp`) or `"urbanhuro"` (the grid simulator's).
    #[serde(default)]
    pub rules: MdrpRuleSet,
    /// Under `rules = "mdrp"`: a courier on its way to a restaurant may be given more of its
    /// orders (the MDRP paper's assignment update).
    #[serde(default)]
    pub assignment_update: bool,
}

/// `scenario.mdrplib.rules`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MdrpRuleSet {
    /// The benchmark's rules.
    #[default]
    Mdrp,
    /// The grid simulator's rules.
    Urbanhuro,
}

/// `[scenario.road_options]`: how a road extract (`roads`) is used.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RoadOptions {
    /// Orders with a pickup or drop-off farther than this (metres) from every road cell are
    /// rejected (the extract does not cover them).
    pub max_snap_m: f64,
    /// How couriers move when roads are loaded.
    pub courier_routing: CourierRouting,
    /// What happens outside the extract's box (a partial extract).
    pub outside: OutsideExtract,
    /// The most core cells a route table may have (`urbanhuro_sim::RouteTable`: the extract's
    /// box and a ring; couriers and robots each get one). A table holds 9 bytes per pair of core
    /// cells (151 MB at the default 4,096) and is built by one Dijkstra per core cell; above the
    /// limit routes are searched by A* per query (about 300 us on a 38,688-cell grid instead of
    /// 5 us). 0: never a table.
    pub route_table_max_cells: usize,
}

/// `outside` in `[scenario.road_options]`: the cells outside the road extract's box.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OutsideExtract {
    /// The open grid (the default): orders there are kept where they are, robots may use those
    /// cells, couriers move into, out of and between them at `sim.courier_speed_m_per_min`.
    #[default]
    OpenGrid,
    /// As inside: every point snapped to the nearest road cell, and orders farther than
    /// `max_snap_m` from every road cell rejected.
    Reject,
}

/// `courier_routing` in `[scenario.road_options]`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CourierRouting {
    /// On the road graph with class speeds, one-way streets honoured (the default).
    Roads,
    /// On the open grid at the one speed calibrated on the road graph (replaces
    /// `sim.courier_speed_m_per_min`).
    Calibrated,
    /// On the open grid at `sim.courier_speed_m_per_min` (roads only shape robots and snapping).
    Grid,
}

impl Default for RoadOptions {
    fn default() -> Self {
        RoadOptions {
            max_snap_m: 500.0,
            courier_routing: CourierRouting::Roads,
            outside: OutsideExtract::OpenGrid,
            route_table_max_cells: urbanhuro_sim::route_table::MAX_CORE_CELLS,
        }
    }
}

/// `[scenario.weather]`: an hourly weather file and the date of the scenario's minute 0.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WeatherSourceConfig {
    /// The hourly weather CSV (format in `urbanhuro_data::weather`).
    pub file: PathBuf,
    /// Date of minute 0, `YYYY-MM-DD`.
    pub date: String,
    /// Precipitation (mm/h) from which an hour is rainy.
    #[serde(default = "WeatherSourceConfig::d_rain")]
    pub rain_mm_per_h: f64,
    /// Precipitation (mm/h) from which an hour is heavy rain.
    #[serde(default = "WeatherSourceConfig::d_heavy")]
    pub heavy_mm_per_h: f64,
    /// Speed multiplier in rain.
    #[serde(default = "WeatherSourceConfig::d_rain_f")]
    pub rain_speed_factor: f64,
    /// Speed multiplier in heavy rain.
    #[serde(default = "WeatherSourceConfig::d_heavy_f")]
    pub heavy_speed_factor: f64,
    /// Ground robots in heavy rain.
    #[serde(default = "yes")]
    pub ground_rvs_in_heavy_rain: bool,
}

impl WeatherSourceConfig {
    fn d_rain() -> f64 {
        WeatherOptions::default().rain_mm_per_h
    }
    fn d_heavy() -> f64 {
        WeatherOptions::default().heavy_mm_per_h
    }
    fn d_rain_f() -> f64 {
        WeatherOptions::default().rain_speed_factor
    }
    fn d_heavy_f() -> f64 {
        WeatherOptions::default().heavy_speed_factor
    }

    /// The data crate's weather options of this section.
    pub(crate) fn options(&self) -> WeatherOptions {
        WeatherOptions {
            rain_mm_per_h: self.rain_mm_per_h,
            heavy_mm_per_h: self.heavy_mm_per_h,
            rain_speed_factor: self.rain_speed_factor,
            heavy_speed_factor: self.heavy_speed_factor,
            ground_rvs_in_heavy_rain: self.ground_rvs_in_heavy_rain,
        }
    }
}

/// `[scenario]`: the city and its demand.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ScenarioConfig {
    /// Source of the scenario.
    pub kind: ScenarioKind,
    /// Cell side in metres (paper: GS = (0.05 km)^2, so 50).
    pub cell_m: f64,
    /// OSM XML road extract (optional, any kind); relative to the current directory.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub roads: Option<PathBuf>,
    /// Parameters of the synthetic city (`[scenario.synthetic]`).
    pub synthetic: SyntheticConfig,
    /// Couriers on duty by hour, for every source without a courier file (`[scenario.couriers]`).
    pub couriers: CourierSupply,
    /// Food preparation times (`[scenario.preparation]`).
    pub preparation: Preparation,
    /// The generic CSV source (`[scenario.csv]`, required when `kind = "csv"`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub csv: Option<CsvSourceConfig>,
    /// The Ele.me source (`[scenario.eleme]`, required when `kind = "eleme"`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub eleme: Option<ElemeSourceConfig>,
    /// The MDRPLIB source (`[scenario.mdrplib]`, required when `kind = "mdrplib"`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mdrplib: Option<MdrplibSourceConfig>,
    /// How `roads` is used (`[scenario.road_options]`).
    pub road_options: RoadOptions,
    /// Hourly weather (`[scenario.weather]`, optional, any kind).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub weather: Option<WeatherSourceConfig>,
}

impl Default for ScenarioConfig {
    fn default() -> Self {
        ScenarioConfig {
            kind: ScenarioKind::Synthetic,
            cell_m: 50.0,
            roads: None,
            synthetic: SyntheticConfig::default(),
            couriers: CourierSupply::default(),
            preparation: Preparation::default(),
            csv: None,
            eleme: None,
            mdrplib: None,
            road_options: RoadOptions::default(),
            weather: None,
        }
    }
}
