//! MDRPLIB instances (Grubhub Meal Delivery Routing Problem; Reyes, Erera, Savelsbergh,
//! Sahasrabudhe, O'Neil 2018), as described in `shared/data/README.md`.
//!
//! # Instance directory
//!
//! | file | columns (first line = header) |
//! |---|---|
//! | `orders.txt` | `order x y placement_time restaurant ready_time` |
//! | `restaurants.txt` | `restaurant x y` |
//! | `couriers.txt` | `courier x y on_time off_time` |
//! | `instance_parameters.txt` | one row: meters_per_minute, pickup service minutes, drop-off service minutes, target click-to-door, maximum click-to-door, pay per order, guaranteed pay per hour |
//! | `instance_characteristics.txt` | optional; its `number of orders/restaurants/couriers: N` lines are checked against the rows read ([`LoadedMdrp::characteristics_mismatches`]) |
//!
//! Fields are separated by tabs (or, in a line without a tab, by white space); blank lines are
//! skipped. The header of the first three files must name the columns above (lower-cased, in any
//! order, each once); other columns are ignored and listed in the file's report
//! (`ignored_columns`). Structural faults stop the load with a [`LoadError`] naming file, line and column: a
//! missing file, an empty file, a missing column, a row with another number of fields than the
//! header, a number that does not parse, bytes that are not UTF-8, a parameters file without
//! exactly one row of 7 numbers, impossible parameters (speed not positive, negative service
//! times, maximum click-to-door below the target).
//!
//! # Mapping to a scenario
//!
//! * Coordinates are metres (UTM with the zone dropped) and used as they are; the box is the
//!   bounding box of the restaurants, drop-offs and courier starts that pass the per-row checks,
//!   plus `margin_m` (default 200 m), or an explicit [`BoxSpec::Metres`] box.
//! * Times are integer minutes from the start of the operating day; minute 0 of the scenario is
//!   minute 0 of the instance. Non-integer times are floored (`repaired.fractional_time`).
//! * Order: id = the row's 1-based position (equal to the number in `o1, o2, ...` of the Grubhub
//!   files), created = `placement_time`, pickup = its restaurant, drop-off = `(x, y)`, ready =
//!   `ready_time`, deadline = placement + target click-to-door, fee = pay per order
//!   ([`MdrpFee::Flat`], the README's default) or pay per order times the order's straight-line
//!   restaurant-to-drop-off distance over the mean of that distance ([`MdrpFee::Distance`]; the
//!   mean fee stays the pay per order).
//! * Courier: id = 1-based row position, shift `[on_time, off_time)`, start cell = `(x, y)`.
//! * Simulator parameters ([`LoadedMdrp::overrides`], applied by the runner unless disabled):
//!   `sim.courier_speed_m_per_min` = meters_per_minute, `sim.pickup_service_min` and
//!   `sim.dropoff_service_min` = the service minutes (rounded), `sim.max_wait_min` = maximum
//!   minus target click-to-door (an unassigned order is cancelled when the maximum click-to-door
//!   has passed).
//! * The benchmark's own rules ([`LoadedMdrp::mdrp`], an [`MdrpRules`]): the instance's points and
//!   names (restaurants, diners, courier starts, in metres as read), its speed and service
//!   minutes, and the pay per order, guaranteed pay per hour and target click-to-door its metrics
//!   use. A scenario that carries them (`[scenario.mdrplib] rules = "mdrp"`, the experiment's
//!   default) moves couriers as the benchmark does (`urbanhuro_sim::mdrp`: straight legs of
//!   `ceil(euclidean / meters_per_minute)` minutes, one bundle of one restaurant at a time);
//!   without them (`rules = "urbanhuro"`) couriers move on the 8-connected grid (octile distance,
//!   at most 8 % longer than euclidean), so travel times are close but not the evaluator's.
//!
//! # Rules (counted per file; a rejected row counts under the first rule, in this order)
//!
//! | key | file | policy |
//! |---|---|---|
//! | `rejected.nan_coordinate` | all | x or y NaN or infinite: reject |
//! | `rejected.time_out_of_range` | orders, couriers | a time negative, NaN or after [`crate::time::MAX_MINUTE`] (3,660 days): reject |
//! | `rejected.shift_ends_before_start` | couriers | `off_time < on_time`: reject |
//! | `rejected.duplicate_id` | all | the name (`o1`, `r1`, `c1`) already taken by an earlier row: reject (first kept) |
//! | `rejected.unknown_restaurant` | orders | the restaurant is not an accepted row of `restaurants.txt`: reject |
//! | `rejected.out_of_box` | all | with an explicit box, a point outside it: reject |
//! | `repaired.fractional_time` | orders, couriers | a non-integer time: floored |
//! | `repaired.ready_before_creation` | orders | `ready_time < placement_time`: set to placement |
//! | `repaired.unsorted_times` | orders | `(created, id)` below an earlier accepted row's: sorted; counts rows out of order |
//! | `note.pickup_equals_dropoff` | orders | restaurant and drop-off in the same cell |
//!
//! The loader never panics, whatever the bytes.

use crate::csv_orders::{CsvOrdersOptions, LoadedOrders};
use crate::overrides::SimOverrides;
use crate::place::{
    bounds, make_grid, BoxSpec, CoordSystem, MetreBox, Placer, DEFAULT_MARGIN_M, DEFAULT_MAX_CELLS,
};
use crate::report::{LoadError, LoadErrorKind, LoadReport};
use crate::table::{read_table, Table};
use crate::time::MAX_MINUTE;
use serde::{Deserialize, Serialize};
use std::collections::{HashMap, HashSet};
use std::path::Path;
use urbanhuro_sim::{CourierSpec, MdrpOrder, MdrpPoint, MdrpRules, OrderSpec};

/// Rule names of this loader.
pub mod rules {
    pub use crate::report::rules::{
        DUPLICATE_ID, NAN_COORDINATE, OUT_OF_BOX, PICKUP_EQUALS_DROPOFF, READY_BEFORE_CREATION,
        SHIFT_ENDS_BEFORE_START, TIME_OUT_OF_RANGE, UNSORTED_TIMES,
    };
    /// Order of an unknown restaurant.
    pub const UNKNOWN_RESTAURANT: &str = "unknown_restaurant";
    /// Non-integer time floored.
    pub const FRACTIONAL_TIME: &str = "fractional_time";
}

/// How order fees are set.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MdrpFee {
    /// Every order pays the instance's pay per order.
    #[default]
    Flat,
    /// Pay per order times distance over mean distance.
    Distance,
}

/// Options of [`load_mdrplib`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MdrpOptions {
    /// Cell side in metres.
    pub cell_m: f64,
    /// Box: [`BoxSpec::FromData`] or [`BoxSpec::Metres`].
    pub bbox: BoxSpec,
    /// Fee rule.
    pub fee: MdrpFee,
    /// Largest grid, in cells.
    pub max_cells: u64,
    /// Under MDRP rules, whether a courier on its way to a restaurant may be given more of its
    /// orders ([`MdrpRules::assignment_update`]).
    pub assignment_update: bool,
}

impl Default for MdrpOptions {
    fn default() -> Self {
        MdrpOptions {
            cell_m: 50.0,
            bbox: BoxSpec::FromData {
                margin_m: DEFAULT_MARGIN_M,
            },
            fee: MdrpFee::Flat,
            max_cells: DEFAULT_MAX_CELLS,
            assignment_update: false,
        }
    }
}

/// `instance_parameters.txt`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MdrpParameters {
    /// Travel speed, metres per minute.
    pub meters_per_minute: f64,
    /// Minutes at a restaurant.
    pub pickup_service_min: f64,
    /// Minutes at a drop-off.
    pub dropoff_service_min: f64,
    /// Target click-to-door minutes (the deadline).
    pub target_click_to_door_min: f64,
    /// Maximum click-to-door minutes.
    pub max_click_to_door_min: f64,
    /// Pay per order.
    pub pay_per_order: f64,
    /// Guaranteed pay per courier hour (not modelled by the simulator).
    pub guaranteed_pay_per_hour: f64,
}

impl MdrpParameters {
    /// The simulator parameters these imply (see the module doc).
    pub fn overrides(&self) -> SimOverrides {
        SimOverrides {
            courier_speed_m_per_min: Some(self.meters_per_minute),
            pickup_service_min: Some(self.pickup_service_min.round() as u32),
            dropoff_service_min: Some(self.dropoff_service_min.round() as u32),
            max_wait_min: Some(
                (self.max_click_to_door_min - self.target_click_to_door_min)
                    .round()
                    .max(0.0) as u32,
            ),
        }
    }
}

/// A loaded instance.
#[derive(Clone, Debug, PartialEq)]
pub struct LoadedMdrp {
    /// Grid, orders (report: `orders.txt`) and couriers (report: `couriers.txt`).
    pub loaded: LoadedOrders,
    /// Report of `restaurants.txt`.
    pub restaurants_report: LoadReport,
    /// The instance parameters.
    pub parameters: MdrpParameters,
    /// Simulator parameters implied by the instance.
    pub overrides: SimOverrides,
    /// Lines where `instance_characteristics.txt` disagrees with the rows read (empty when it
    /// agrees or is absent).
    pub characteristics_mismatches: Vec<String>,
    /// The instance's points, names and travel model, for a scenario under MDRP rules
    /// ([`urbanhuro_sim::mdrp`]; `orders` parallel to `loaded.orders`, `couriers` to
    /// `loaded.couriers`).
    pub mdrp: MdrpRules,
}

impl LoadedMdrp {
    /// Every report: orders, couriers, restaurants.
    pub fn reports(&self) -> Vec<&LoadReport> {
        let mut v = self.loaded.reports();
        v.push(&self.restaurants_report);
        v
    }
}

/// A time in minutes: `Err(())` when out of range, `Ok((minute, fractional))`.
fn minute(v: f64) -> Result<(u32, bool), ()> {
    if !v.is_finite() || v < 0.0 || v.floor() > f64::from(MAX_MINUTE) {
        return Err(());
    }
    Ok((v.floor() as u32, v.fract() != 0.0))
}

fn parse_parameters(file: &Path) -> Result<MdrpParameters, LoadError> {
    let t = read_table(file)?;
    let bad = |m: String| LoadError::new(LoadErrorKind::Config, file, m);
    if t.names.len() != 7 || t.rows.len() != 1 {
        return Err(bad(format!(
            "expected a header of 7 columns and one row of 7 numbers, found {} columns and {} rows",
            t.names.len(),
            t.rows.len()
        ))
        .at_line(t.rows.get(1).map_or(t.header_line, |r| r.0)));
    }
    let (line, f) = &t.rows[0];
    let mut v = [0.0; 7];
    for (i, slot) in v.iter_mut().enumerate() {
        *slot = t.number(*line, f, i)?;
    }
    let p = MdrpParameters {
        meters_per_minute: v[0],
        pickup_service_min: v[1],
        dropoff_service_min: v[2],
        target_click_to_door_min: v[3],
        max_click_to_door_min: v[4],
        pay_per_order: v[5],
        guaranteed_pay_per_hour: v[6],
    };
    let fail = |col: usize, m: &str| {
        Err(bad(m.to_string())
            .at_line(*line)
            .in_column(t.names[col].clone()))
    };
    if !(p.meters_per_minute.is_finite() && p.meters_per_minute > 0.0) {
        return fail(0, "the speed must be a positive number");
    }
    for (i, x) in v.iter().enumerate().skip(1) {
        if !(x.is_finite() && *x >= 0.0 && *x < 1e6) {
            return fail(i, "must be a finite number in [0, 10^6)");
        }
    }
    if p.max_click_to_door_min < p.target_click_to_door_min {
        return fail(4, "the maximum click-to-door is below the target");
    }
    Ok(p)
}

fn parse_characteristics(file: &Path) -> Option<HashMap<String, u64>> {
    let text = std::fs::read_to_string(file).ok()?;
    let mut out = HashMap::new();
    for line in text.lines() {
        if let Some((k, v)) = line.split_once(':') {
            let k = k.trim().to_ascii_lowercase();
            if let Some(what) = k.strip_prefix("number of ") {
                if let Ok(n) = v.trim().parse::<u64>() {
                    out.insert(what.to_string(), n);
                }
            }
        }
    }
    Some(out)
}

/// A courier row that passed the per-row rules: (line, id, on, off, start, fractional time,
/// name).
type RawC = (u64, u64, u32, u32, (f64, f64), bool, String);

/// An order row that passed the per-row rules.
struct RawO {
    line: u64,
    id: u64,
    created: u32,
    ready: u32,
    pickup: (f64, f64),
    drop: (f64, f64),
    fractional: bool,
    name: String,
    restaurant: String,
}

/// Whether a point lies outside an explicit box (never without one).
fn outside(explicit: Option<MetreBox>, p: (f64, f64)) -> bool {
    explicit.is_some_and(|b| !b.contains(p.0, p.1))
}

/// Checks the options and that `dir` is a directory.
fn validate(dir: &Path, opts: &MdrpOptions) -> Result<(), LoadError> {
    let csv_opts = CsvOrdersOptions {
        cell_m: opts.cell_m,
        bbox: opts.bbox.clone(),
        allow_extra_columns: false,
        max_cells: opts.max_cells,
    };
    crate::csv_orders::validate_options(dir, &csv_opts)?;
    if matches!(opts.bbox, BoxSpec::Degrees { .. }) {
        return Err(LoadError::new(
            LoadErrorKind::Config,
            dir,
            "an MDRPLIB instance is in metres: give the box in metres",
        ));
    }
    if !dir.is_dir() {
        return Err(LoadError::new(
            LoadErrorKind::Io,
            dir,
            "not a directory (expected an MDRPLIB instance directory with orders.txt, \
             restaurants.txt, couriers.txt, instance_parameters.txt)",
        ));
    }
    Ok(())
}

/// Loads the instance in directory `dir` (see the module doc). Stages: read the four tables,
/// apply the per-row rules to restaurants, orders and couriers, place the box and grid, accept
/// the orders (cells, fees, repairs) and couriers.
pub fn load_mdrplib(dir: &Path, opts: &MdrpOptions) -> Result<LoadedMdrp, LoadError> {
    validate(dir, opts)?;
    let parameters = parse_parameters(&dir.join("instance_parameters.txt"))?;
    let rt = read_table(&dir.join("restaurants.txt"))?;
    let ot = read_table(&dir.join("orders.txt"))?;
    let ct = read_table(&dir.join("couriers.txt"))?;
    let explicit = match opts.bbox {
        BoxSpec::Metres {
            min_x,
            min_y,
            max_x,
            max_y,
        } => Some(MetreBox {
            min_x,
            min_y,
            max_x,
            max_y,
        }),
        _ => None,
    };
    let (rrep, restaurants, restaurant_points) = restaurant_rows(&rt, explicit)?;
    let (mut orep, raw_orders) = order_rows(&ot, &restaurants, explicit)?;
    let (mut crep, raw_couriers) = courier_rows(&ct, explicit)?;
    let bbox = match explicit {
        Some(b) => b,
        None => {
            let margin = match opts.bbox {
                BoxSpec::FromData { margin_m } => margin_m,
                _ => DEFAULT_MARGIN_M,
            };
            let pts = restaurants
                .values()
                .copied()
                .chain(raw_orders.iter().map(|o| o.drop))
                .chain(raw_couriers.iter().map(|c| c.4));
            match bounds(pts) {
                Some((lo, hi)) => MetreBox {
                    min_x: lo.0 - margin,
                    min_y: lo.1 - margin,
                    max_x: hi.0 + margin,
                    max_y: hi.1 + margin,
                },
                None => MetreBox {
                    min_x: 0.0,
                    min_y: 0.0,
                    max_x: opts.cell_m,
                    max_y: opts.cell_m,
                },
            }
        }
    };
    let grid = make_grid(dir, &bbox, opts.cell_m, opts.max_cells)?;
    let place = Placer {
        grid: &grid,
        bbox,
        projection: None,
    };
    let (orders, order_lines, mdrp_orders) = accept_orders(
        &raw_orders,
        &place,
        &restaurant_points,
        &parameters,
        opts,
        &mut orep,
    );
    let (couriers, courier_points) = accept_couriers(raw_couriers, &place, &mut crep);
    let mismatches = characteristics_mismatches(dir, &orep, &rrep, &crep);
    let overrides = parameters.overrides();
    let mdrp = MdrpRules {
        meters_per_minute: parameters.meters_per_minute,
        pickup_service_min: parameters.pickup_service_min.ceil() as u32,
        dropoff_service_min: parameters.dropoff_service_min.ceil() as u32,
        assignment_update: opts.assignment_update,
        target_click_to_door_min: parameters.target_click_to_door_min,
        pay_per_order: parameters.pay_per_order,
        guaranteed_pay_per_hour: parameters.guaranteed_pay_per_hour,
        restaurants: restaurant_points,
        orders: mdrp_orders,
        couriers: courier_points,
    };
    Ok(LoadedMdrp {
        mdrp,
        loaded: LoadedOrders {
            grid,
            bbox,
            coords: CoordSystem::Metres,
            projection: None,
            reference_date: None,
            orders,
            order_lines,
            couriers: Some(couriers),
            has_ready_times: true,
            orders_report: orep,
            couriers_report: Some(crep),
        },
        restaurants_report: rrep,
        parameters,
        overrides,
        characteristics_mismatches: mismatches,
    })
}

/// The per-row rules on restaurants; returns the report, the accepted points by name and the
/// accepted restaurants in file order (for the MDRP rules).
#[allow(clippy::type_complexity)]
fn restaurant_rows(
    rt: &Table,
    explicit: Option<MetreBox>,
) -> Result<(LoadReport, HashMap<String, (f64, f64)>, Vec<MdrpPoint>), LoadError> {
    let mut rrep = LoadReport::new(&rt.file);
    rrep.ignored_columns = rt.unknown(&["restaurant", "x", "y"]);
    let (rn, rx, ry) = (rt.col("restaurant")?, rt.col("x")?, rt.col("y")?);
    let mut restaurants: HashMap<String, (f64, f64)> = HashMap::new();
    // Accepted restaurants in file order, for the MDRP rules.
    let mut restaurant_points: Vec<MdrpPoint> = Vec::new();
    for (line, f) in &rt.rows {
        rrep.rows_read += 1;
        let p = (rt.number(*line, f, rx)?, rt.number(*line, f, ry)?);
        let rule = if !(p.0.is_finite() && p.1.is_finite()) {
            Some(rules::NAN_COORDINATE)
        } else if restaurants.contains_key(&f[rn]) {
            Some(rules::DUPLICATE_ID)
        } else if outside(explicit, p) {
            Some(rules::OUT_OF_BOX)
        } else {
            None
        };
        match rule {
            Some(r) => rrep.reject_at(r, *line),
            None => {
                restaurants.insert(f[rn].clone(), p);
                restaurant_points.push(MdrpPoint {
                    name: f[rn].clone(),
                    x: p.0,
                    y: p.1,
                });
                rrep.rows_accepted += 1;
            }
        }
    }

    Ok((rrep, restaurants, restaurant_points))
}

/// The per-row rules on orders.
fn order_rows(
    ot: &Table,
    restaurants: &HashMap<String, (f64, f64)>,
    explicit: Option<MetreBox>,
) -> Result<(LoadReport, Vec<RawO>), LoadError> {
    let mut orep = LoadReport::new(&ot.file);
    orep.ignored_columns = ot.unknown(&[
        "order",
        "x",
        "y",
        "placement_time",
        "restaurant",
        "ready_time",
    ]);
    let (on, ox, oy, op, or, ordy) = (
        ot.col("order")?,
        ot.col("x")?,
        ot.col("y")?,
        ot.col("placement_time")?,
        ot.col("restaurant")?,
        ot.col("ready_time")?,
    );
    let mut seen = HashSet::new();
    let mut raw_orders = Vec::with_capacity(ot.rows.len());
    for (line, f) in &ot.rows {
        orep.rows_read += 1;
        let id = orep.rows_read;
        let drop = (ot.number(*line, f, ox)?, ot.number(*line, f, oy)?);
        let (placed, ready) = (ot.number(*line, f, op)?, ot.number(*line, f, ordy)?);
        let verdict = (|| {
            if !(drop.0.is_finite() && drop.1.is_finite()) {
                return Err(rules::NAN_COORDINATE);
            }
            let (created, fc) = minute(placed).map_err(|_| rules::TIME_OUT_OF_RANGE)?;
            let (ready, fr) = minute(ready).map_err(|_| rules::TIME_OUT_OF_RANGE)?;
            if !seen.insert(f[on].clone()) {
                return Err(rules::DUPLICATE_ID);
            }
            let pickup = *restaurants.get(&f[or]).ok_or(rules::UNKNOWN_RESTAURANT)?;
            if outside(explicit, drop) {
                return Err(rules::OUT_OF_BOX);
            }
            Ok(RawO {
                line: *line,
                id,
                created,
                ready,
                pickup,
                drop,
                fractional: fc || fr,
                name: f[on].clone(),
                restaurant: f[or].clone(),
            })
        })();
        match verdict {
            Ok(o) => raw_orders.push(o),
            Err(r) => orep.reject_at(r, *line),
        }
    }

    Ok((orep, raw_orders))
}

/// The per-row rules on couriers.
fn courier_rows(
    ct: &Table,
    explicit: Option<MetreBox>,
) -> Result<(LoadReport, Vec<RawC>), LoadError> {
    let mut crep = LoadReport::new(&ct.file);
    crep.ignored_columns = ct.unknown(&["courier", "x", "y", "on_time", "off_time"]);
    let (cn, cx, cy, con, coff) = (
        ct.col("courier")?,
        ct.col("x")?,
        ct.col("y")?,
        ct.col("on_time")?,
        ct.col("off_time")?,
    );
    let mut cseen = HashSet::new();
    let mut raw_couriers: Vec<RawC> = Vec::new();
    for (line, f) in &ct.rows {
        crep.rows_read += 1;
        let id = crep.rows_read;
        let p = (ct.number(*line, f, cx)?, ct.number(*line, f, cy)?);
        let (a, b) = (ct.number(*line, f, con)?, ct.number(*line, f, coff)?);
        let verdict = (|| {
            if !(p.0.is_finite() && p.1.is_finite()) {
                return Err(rules::NAN_COORDINATE);
            }
            let (on, fa) = minute(a).map_err(|_| rules::TIME_OUT_OF_RANGE)?;
            let (off, fb) = minute(b).map_err(|_| rules::TIME_OUT_OF_RANGE)?;
            if off < on {
                return Err(rules::SHIFT_ENDS_BEFORE_START);
            }
            if !cseen.insert(f[cn].clone()) {
                return Err(rules::DUPLICATE_ID);
            }
            if outside(explicit, p) {
                return Err(rules::OUT_OF_BOX);
            }
            Ok((*line, id, on, off, p, fa || fb, f[cn].clone()))
        })();
        match verdict {
            Ok(c) => raw_couriers.push(c),
            Err(r) => crep.reject_at(r, *line),
        }
    }

    Ok((crep, raw_couriers))
}

/// Accepts the orders: cells, fees, repairs and notes, sorted by `(created, id)`.
fn accept_orders(
    raw_orders: &[RawO],
    place: &Placer,
    restaurant_points: &[MdrpPoint],
    parameters: &MdrpParameters,
    opts: &MdrpOptions,
    orep: &mut LoadReport,
) -> (Vec<OrderSpec>, Vec<u64>, Vec<MdrpOrder>) {
    let dist = |o: &RawO| (o.pickup.0 - o.drop.0).hypot(o.pickup.1 - o.drop.1);
    let mean_d = if raw_orders.is_empty() {
        0.0
    } else {
        raw_orders.iter().map(dist).sum::<f64>() / raw_orders.len() as f64
    };
    let mut orders: Vec<(OrderSpec, u64, MdrpOrder)> = Vec::with_capacity(raw_orders.len());
    let restaurant_index: HashMap<&str, u32> = restaurant_points
        .iter()
        .enumerate()
        .map(|(i, r)| (r.name.as_str(), i as u32))
        .collect();
    let mut max_key: Option<(u32, u64)> = None;
    for o in raw_orders {
        let (Some(pickup), Some(dropoff)) = (place.cell(o.pickup), place.cell(o.drop)) else {
            orep.reject_at(rules::OUT_OF_BOX, o.line);
            continue;
        };
        if o.fractional {
            orep.repair_at(rules::FRACTIONAL_TIME, o.line);
        }
        let mut ready = o.ready;
        if ready < o.created {
            ready = o.created;
            orep.repair_at(rules::READY_BEFORE_CREATION, o.line);
        }
        if pickup == dropoff {
            orep.note_at(rules::PICKUP_EQUALS_DROPOFF, o.line);
        }
        let key = (o.created, o.id);
        match max_key {
            Some(m) if key < m => orep.repair_at(rules::UNSORTED_TIMES, o.line),
            _ => max_key = Some(key),
        }
        let fee = match opts.fee {
            MdrpFee::Distance if mean_d > 0.0 => parameters.pay_per_order * dist(o) / mean_d,
            _ => parameters.pay_per_order,
        };
        let spec = OrderSpec {
            id: o.id,
            created: o.created,
            pickup,
            dropoff,
            deadline: o
                .created
                .saturating_add(parameters.target_click_to_door_min.round() as u32),
            fee,
            ready,
        };
        let mdrp = MdrpOrder {
            name: o.name.clone(),
            restaurant: restaurant_index[o.restaurant.as_str()],
            x: o.drop.0,
            y: o.drop.1,
        };
        orders.push((spec, o.line, mdrp));
    }
    orders.sort_by_key(|o| (o.0.created, o.0.id));
    orep.rows_accepted = orders.len() as u64;
    let mut out = (Vec::new(), Vec::new(), Vec::new());
    for (spec, line, mdrp) in orders {
        out.0.push(spec);
        out.1.push(line);
        out.2.push(mdrp);
    }
    out
}

/// Accepts the couriers: start cells and repairs.
fn accept_couriers(
    raw_couriers: Vec<RawC>,
    place: &Placer,
    crep: &mut LoadReport,
) -> (Vec<CourierSpec>, Vec<MdrpPoint>) {
    let mut couriers = Vec::with_capacity(raw_couriers.len());
    let mut courier_points = Vec::with_capacity(raw_couriers.len());
    for (line, id, on, off, p, fractional, name) in raw_couriers {
        let Some(start) = place.cell(p) else {
            crep.reject_at(rules::OUT_OF_BOX, line);
            continue;
        };
        if fractional {
            crep.repair_at(rules::FRACTIONAL_TIME, line);
        }
        couriers.push(CourierSpec { id, on, off, start });
        courier_points.push(MdrpPoint {
            name,
            x: p.0,
            y: p.1,
        });
    }
    crep.rows_accepted = couriers.len() as u64;

    (couriers, courier_points)
}

/// Where `instance_characteristics.txt` (when present) disagrees with the tables' row counts.
fn characteristics_mismatches(
    dir: &Path,
    orep: &LoadReport,
    rrep: &LoadReport,
    crep: &LoadReport,
) -> Vec<String> {
    let mut mismatches = Vec::new();
    if let Some(ch) = parse_characteristics(&dir.join("instance_characteristics.txt")) {
        for (what, rows) in [
            ("orders", orep.rows_read),
            ("restaurants", rrep.rows_read),
            ("couriers", crep.rows_read),
        ] {
            if let Some(&n) = ch.get(what) {
                if n != rows {
                    mismatches.push(format!(
                        "instance_characteristics.txt says {n} {what}, the file has {rows} rows"
                    ));
                }
            }
        }
    }

    mismatches
}

#[cfg(test)]
mod tests;
