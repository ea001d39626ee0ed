//! Ele.me-format order exports (`shared/data/README.md`, "Ele.me-format order export").
//!
//! # File format
//!
//! Comma-separated with the header `amt,fee,p_t,shop_long,shop_lat,user_long,user_lat,create,hour`
//! (columns in any order; names trimmed and lower-cased; `amt` and `hour` optional): `amt` basket
//! value (read, not used), `fee` delivery fee, `p_t` promised duration in seconds from `create`,
//! shop = pickup and user = drop-off in degrees (GCJ-02; used as they are: the datum's offset of a
//! few hundred metres is the same for every point of a city and does not change distances),
//! `create` = `YYYY-MM-DD HH:MM:SS` (an integer minute is accepted too), `hour` = hour of `create`.
//! Other columns are an [`LoadErrorKind::UnknownColumn`] error unless
//! [`ElemeOptions::allow_extra_columns`]. Structural faults (empty file, missing/unknown/repeated
//! column, wrong number of fields, a value that does not parse, bytes that are not UTF-8) stop the
//! load with file, line and column, as in [`crate::csv_orders`].
//!
//! # Mapping
//!
//! * Order id = the row's 1-based position among the file's data rows (stable, unique).
//! * Minute 0 = midnight of the earliest `create` date (returned as `reference_date`); seconds
//!   are truncated to the minute. Deadline = created + `floor(p_t / 60)` minutes. Ready = created.
//! * Box: the bounding box of the accepted rows' points plus `margin_m` (default 200 m)
//!   ([`BoxSpec::FromData`]), or an explicit [`BoxSpec::Degrees`] box (points outside are
//!   rejected). Degrees are projected with [`crate::place::Equirectangular`] about the box's
//!   centre; the grid is built exactly as in [`crate::csv_orders`].
//! * No couriers: the export has none; the scenario synthesizes them (see
//!   `urbanhuro_data::supply::CourierSupply`, `[scenario.couriers]`).
//!
//! # Faults of real exports and their rules
//!
//! A rejected row counts under the first rule that rejects it, in this order. File statistics
//! (medians, extremes) are taken over the rows that pass the first four rules.
//!
//! | key | policy |
//! |---|---|
//! | `rejected.nan_value` | `fee`, `p_t` or a coordinate is NaN or infinite: reject |
//! | `rejected.invalid_degrees` | a latitude outside [-90, 90] or longitude outside [-180, 180]: reject |
//! | `rejected.time_out_of_range` | `create` is a negative integer minute, or `create` or the deadline is after [`crate::time::MAX_MINUTE`] (3,660 days after minute 0): reject |
//! | `rejected.duplicate_row` | the row is an exact copy (every field, after trimming) of an earlier row: reject (real exports repeat rows; the first copy is kept) |
//! | `rejected.clamped_coordinate` | a latitude or longitude equals the smallest or largest value of its axis in the file (pickups and drop-offs together) and is a multiple of 0.01 degree: the exporter clamped an unknown position to its box edge; reject (real positions have 5-7 decimals, so a round extreme is a clamp) |
//! | `rejected.far_outlier` | a point is more than `max_radius_m` (default 25 km) from the file's median point (median latitude, median longitude), or pickup and drop-off are more than `max_trip_m` (default 8 km, twice the real p99 of 3.8 km) apart: reject |
//! | `rejected.out_of_box` | with an explicit box, a point outside it: reject |
//! | `repaired.fee_outlier` | fee negative or above `fee_outlier_factor` (default 10) times the file's median fee (real outliers reach 300x; the real p99 is 2x): set to the median fee |
//! | `repaired.promised_too_short` | `p_t` below `min_promised_s` (default 1 s): set to the file's median `p_t` among rows with `p_t` in range |
//! | `repaired.promised_too_long` | `p_t` above `max_promised_s` (default 7,200 s = 2 h): set to that median |
//! | `repaired.unsorted_times` | `(created, id)` below an earlier accepted row's: orders are sorted; counts the rows out of order |
//! | `note.hour_mismatch` | `hour` differs from the hour of `create` (`create` is used) |
//! | `note.pickup_equals_dropoff` | pickup and drop-off in the same cell (identical points included): accepted unchanged |
//!
//! The loader never panics, whatever the bytes.

use crate::csv_orders::{CsvOrdersOptions, LoadedOrders};
use crate::place::{
    bounds, degree_box, degree_box_around, make_grid, BoxSpec, CoordSystem, Equirectangular,
    MetreBox, Placer, DEFAULT_MARGIN_M, DEFAULT_MAX_CELLS,
};
use crate::report::{LoadError, LoadErrorKind, LoadReport};
use crate::table::{Columns, Reader};
use crate::time::{CivilDate, RawTime, MAX_MINUTE};
use serde::{Deserialize, Serialize};
use std::collections::HashSet;
use std::path::Path;
use urbanhuro_sim::{Grid, OrderSpec};

/// Rule names of this loader.
pub mod rules {
    pub use crate::report::rules::{
        INVALID_DEGREES, OUT_OF_BOX, PICKUP_EQUALS_DROPOFF, TIME_OUT_OF_RANGE, UNSORTED_TIMES,
    };
    /// A number is NaN or infinite.
    pub const NAN_VALUE: &str = "nan_value";
    /// Exact copy of an earlier row.
    pub const DUPLICATE_ROW: &str = "duplicate_row";
    /// A coordinate clamped to a box edge.
    pub const CLAMPED_COORDINATE: &str = "clamped_coordinate";
    /// A point far from the city or a trip far too long.
    pub const FAR_OUTLIER: &str = "far_outlier";
    /// Fee repaired to the median.
    pub const FEE_OUTLIER: &str = "fee_outlier";
    /// Promised time under the minimum.
    pub const PROMISED_TOO_SHORT: &str = "promised_too_short";
    /// Promised time over the maximum.
    pub const PROMISED_TOO_LONG: &str = "promised_too_long";
    /// `hour` column disagrees with `create`.
    pub const HOUR_MISMATCH: &str = "hour_mismatch";
}

/// Options of [`load_eleme`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ElemeOptions {
    /// Cell side in metres.
    pub cell_m: f64,
    /// Box: [`BoxSpec::FromData`] or [`BoxSpec::Degrees`] ([`BoxSpec::Metres`] is a config error).
    pub bbox: BoxSpec,
    /// Ignore unknown columns (listed in the report) instead of failing.
    pub allow_extra_columns: bool,
    /// Fees above this times the median are outliers.
    pub fee_outlier_factor: f64,
    /// Smallest plausible promised duration, seconds.
    pub min_promised_s: f64,
    /// Largest plausible promised duration, seconds.
    pub max_promised_s: f64,
    /// Largest distance of a point from the median point, metres.
    pub max_radius_m: f64,
    /// Largest pickup-to-drop-off straight line, metres.
    pub max_trip_m: f64,
    /// Largest grid, in cells.
    pub max_cells: u64,
}

impl Default for ElemeOptions {
    fn default() -> Self {
        ElemeOptions {
            cell_m: 50.0,
            bbox: BoxSpec::FromData {
                margin_m: DEFAULT_MARGIN_M,
            },
            allow_extra_columns: false,
            fee_outlier_factor: 10.0,
            min_promised_s: 1.0,
            max_promised_s: 7200.0,
            max_radius_m: 25_000.0,
            max_trip_m: 8_000.0,
            max_cells: DEFAULT_MAX_CELLS,
        }
    }
}

const COLUMNS: &[&str] = &[
    "amt",
    "fee",
    "p_t",
    "shop_long",
    "shop_lat",
    "user_long",
    "user_lat",
    "create",
    "hour",
];

struct Raw {
    line: u64,
    id: u64,
    fee: f64,
    p_t: f64,
    /// (lat, lng)
    shop: (f64, f64),
    user: (f64, f64),
    created: RawTime,
    hour: Option<i64>,
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    })
}

fn round_hundredth(v: f64) -> bool {
    let s = v * 100.0;
    (s - s.round()).abs() < 1e-7
}

/// Loads an Ele.me-format export (see the module doc).
pub fn load_eleme(path: &Path, opts: &ElemeOptions) -> Result<LoadedOrders, LoadError> {
    let bytes =
        std::fs::read(path).map_err(|e| LoadError::new(LoadErrorKind::Io, path, e.to_string()))?;
    load_eleme_bytes(path, &bytes, opts)
}

fn validate(file: &Path, o: &ElemeOptions) -> Result<(), LoadError> {
    let bad = |m: String| Err(LoadError::new(LoadErrorKind::Config, file, m));
    let csv_opts = CsvOrdersOptions {
        cell_m: o.cell_m,
        bbox: o.bbox.clone(),
        allow_extra_columns: o.allow_extra_columns,
        max_cells: o.max_cells,
    };
    crate::csv_orders::validate_options(file, &csv_opts)?;
    if matches!(o.bbox, BoxSpec::Metres { .. }) {
        return bad("an Ele.me export is in degrees: give the box in degrees".into());
    }
    for (k, v) in [
        ("fee_outlier_factor", o.fee_outlier_factor),
        ("max_radius_m", o.max_radius_m),
        ("max_trip_m", o.max_trip_m),
        ("max_promised_s", o.max_promised_s),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return bad(format!("{k} must be a positive number, got {v}"));
        }
    }
    if !(o.min_promised_s.is_finite()
        && o.min_promised_s >= 0.0
        && o.min_promised_s <= o.max_promised_s)
    {
        return bad(format!(
            "min_promised_s must be in [0, max_promised_s], got {}",
            o.min_promised_s
        ));
    }
    Ok(())
}

/// Like [`load_eleme`], from bytes in memory (`file` names the input in errors and reports).
/// Stages: read the rows and apply the per-row rules, apply the file-level rules (which need
/// the file's medians and extremes), place the box and grid, accept the orders.
pub fn load_eleme_bytes(
    file: &Path,
    data: &[u8],
    opts: &ElemeOptions,
) -> Result<LoadedOrders, LoadError> {
    validate(file, opts)?;
    let mut report = LoadReport::new(file);
    let rows = read_rows(file, data, opts, &mut report)?;
    let (kept, medians) = file_rules(rows, opts, &mut report);
    let (bbox, projection) = match explicit_box(opts) {
        Some((south, west, north, east)) => degree_box(south, west, north, east),
        None => {
            let margin = match opts.bbox {
                BoxSpec::FromData { margin_m } => margin_m,
                _ => DEFAULT_MARGIN_M,
            };
            match bounds(kept.iter().flat_map(|r| [r.shop, r.user])) {
                Some((lo, hi)) => degree_box_around(lo, hi, margin),
                None => (
                    MetreBox {
                        min_x: 0.0,
                        min_y: 0.0,
                        max_x: opts.cell_m,
                        max_y: opts.cell_m,
                    },
                    Equirectangular {
                        lat0: 0.0,
                        lng0: 0.0,
                    },
                ),
            }
        }
    };
    let grid = make_grid(file, &bbox, opts.cell_m, opts.max_cells)?;
    Ok(accept(kept, grid, bbox, projection, &medians, opts, report))
}

/// The explicit box in degrees, `(south, west, north, east)`, when one is given.
fn explicit_box(opts: &ElemeOptions) -> Option<(f64, f64, f64, f64)> {
    match opts.bbox {
        BoxSpec::Degrees {
            south,
            west,
            north,
            east,
        } => Some((south, west, north, east)),
        _ => None,
    }
}

/// Reads the rows and applies the per-row rules (values, degrees, time range, duplicate rows).
fn read_rows(
    file: &Path,
    data: &[u8],
    opts: &ElemeOptions,
    report: &mut LoadReport,
) -> Result<Vec<Raw>, LoadError> {
    let mut recs = Reader::new(file, data);
    let header = recs.header(COLUMNS, opts.allow_extra_columns, report)?;
    let cells = Columns {
        file,
        header: &header,
    };
    let c_fee = cells.require("fee")?;
    let c_pt = cells.require("p_t")?;
    let c_slng = cells.require("shop_long")?;
    let c_slat = cells.require("shop_lat")?;
    let c_ulng = cells.require("user_long")?;
    let c_ulat = cells.require("user_lat")?;
    let c_create = cells.require("create")?;
    let c_amt = header.index.get("amt").copied();
    let c_hour = header.index.get("hour").copied();

    let mut seen: HashSet<String> = HashSet::new();
    let mut rows: Vec<Raw> = Vec::new();
    while let Some(line) = recs.next()? {
        let f = recs.fields(line, Some(&header))?;
        report.rows_read += 1;
        let id = report.rows_read;
        if let Some(c) = c_amt {
            if !cells.get(&f, c).is_empty() {
                cells.number(line, &f, c)?;
            }
        }
        let hour = match c_hour {
            Some(c) if !cells.get(&f, c).is_empty() => {
                let v = cells.get(&f, c);
                Some(
                    v.parse::<i64>()
                        .map_err(|_| cells.unparsable(line, c, v, "an hour (integer)"))?,
                )
            }
            _ => None,
        };
        let r = Raw {
            line,
            id,
            fee: cells.number(line, &f, c_fee)?,
            p_t: cells.number(line, &f, c_pt)?,
            shop: (
                cells.number(line, &f, c_slat)?,
                cells.number(line, &f, c_slng)?,
            ),
            user: (
                cells.number(line, &f, c_ulat)?,
                cells.number(line, &f, c_ulng)?,
            ),
            created: cells.time(line, &f, c_create)?,
            hour,
        };
        let finite = [r.fee, r.p_t, r.shop.0, r.shop.1, r.user.0, r.user.1]
            .iter()
            .all(|v| v.is_finite());
        let deg_ok =
            |p: (f64, f64)| (-90.0..=90.0).contains(&p.0) && (-180.0..=180.0).contains(&p.1);
        let rule = if !finite {
            Some(rules::NAN_VALUE)
        } else if !(deg_ok(r.shop) && deg_ok(r.user)) {
            Some(rules::INVALID_DEGREES)
        } else if matches!(r.created, RawTime::Minute(m) if !(0..=i64::from(MAX_MINUTE)).contains(&m))
        {
            Some(rules::TIME_OUT_OF_RANGE)
        } else if !seen.insert(f.join("\u{1f}")) {
            Some(rules::DUPLICATE_ROW)
        } else {
            None
        };
        match rule {
            Some(rule) => report.reject_at(rule, line),
            None => rows.push(r),
        }
    }

    Ok(rows)
}

/// The file's medians used by the repairs.
struct Medians {
    fee: f64,
    promised_s: f64,
}

/// The file-level rules over the rows that passed the per-row rules: clamped coordinates, far
/// outliers (from the median point), points outside an explicit box.
fn file_rules(rows: Vec<Raw>, opts: &ElemeOptions, report: &mut LoadReport) -> (Vec<Raw>, Medians) {
    let fee_median =
        median(rows.iter().map(|r| r.fee).filter(|f| *f >= 0.0).collect()).unwrap_or(0.0);
    let pt_median = median(
        rows.iter()
            .map(|r| r.p_t)
            .filter(|p| (opts.min_promised_s..=opts.max_promised_s).contains(p))
            .collect(),
    )
    .unwrap_or(opts.max_promised_s.min(1800.0).max(opts.min_promised_s));
    let lats: Vec<f64> = rows.iter().flat_map(|r| [r.shop.0, r.user.0]).collect();
    let lngs: Vec<f64> = rows.iter().flat_map(|r| [r.shop.1, r.user.1]).collect();
    let ext = |v: &[f64]| {
        v.iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| {
                (lo.min(x), hi.max(x))
            })
    };
    let (lat_lo, lat_hi) = ext(&lats);
    let (lng_lo, lng_hi) = ext(&lngs);
    let clamped_lat = |v: f64| (v == lat_lo || v == lat_hi) && round_hundredth(v);
    let clamped_lng = |v: f64| (v == lng_lo || v == lng_hi) && round_hundredth(v);
    let centre = Equirectangular {
        lat0: median(lats).unwrap_or(0.0),
        lng0: median(lngs).unwrap_or(0.0),
    };
    let explicit = explicit_box(opts);
    let mut kept: Vec<Raw> = Vec::with_capacity(rows.len());
    for r in rows {
        let clamped = [r.shop, r.user]
            .iter()
            .any(|p| clamped_lat(p.0) || clamped_lng(p.1));
        let far = {
            let s = centre.project(r.shop.0, r.shop.1);
            let u = centre.project(r.user.0, r.user.1);
            let d = |a: (f64, f64), b: (f64, f64)| (a.0 - b.0).hypot(a.1 - b.1);
            d(s, (0.0, 0.0)) > opts.max_radius_m
                || d(u, (0.0, 0.0)) > opts.max_radius_m
                || d(s, u) > opts.max_trip_m
        };
        let outside = explicit.is_some_and(|(s, w, n, e)| {
            [r.shop, r.user]
                .iter()
                .any(|p| !(p.0 >= s && p.0 <= n && p.1 >= w && p.1 <= e))
        });
        let rule = if clamped {
            Some(rules::CLAMPED_COORDINATE)
        } else if far {
            Some(rules::FAR_OUTLIER)
        } else if outside {
            Some(rules::OUT_OF_BOX)
        } else {
            None
        };
        match rule {
            Some(rule) => report.reject_at(rule, r.line),
            None => kept.push(r),
        }
    }

    let medians = Medians {
        fee: fee_median,
        promised_s: pt_median,
    };
    (kept, medians)
}

/// Accepts the kept rows: times against the reference day, cells, repairs and notes.
fn accept(
    kept: Vec<Raw>,
    grid: Grid,
    bbox: MetreBox,
    projection: Equirectangular,
    medians: &Medians,
    opts: &ElemeOptions,
    mut report: LoadReport,
) -> LoadedOrders {
    let (fee_median, pt_median) = (medians.fee, medians.promised_s);
    let place = Placer {
        grid: &grid,
        bbox,
        projection: Some(projection),
    };
    let ref_day = kept
        .iter()
        .filter_map(|r| match r.created {
            RawTime::Stamp { day, .. } => Some(day),
            RawTime::Minute(_) => None,
        })
        .min();
    let mut orders: Vec<(OrderSpec, u64)> = Vec::with_capacity(kept.len());
    let mut max_key: Option<(u32, u64)> = None;
    for r in kept {
        let (created, hour_of_create) = match r.created {
            RawTime::Minute(m) => (u32::try_from(m).ok(), (m / 60) % 24),
            RawTime::Stamp { day, sec } => (
                u32::try_from(
                    (i128::from(day) - i128::from(ref_day.unwrap_or(day))) * 1440
                        + i128::from(sec / 60),
                )
                .ok(),
                i64::from(sec / 3600),
            ),
        };
        let created = created.filter(|&c| c <= MAX_MINUTE);
        let (Some(created), Some(pickup), Some(dropoff)) =
            (created, place.cell(r.shop), place.cell(r.user))
        else {
            // A point on the box edge always gets a cell, so only an absurd time lands here.
            report.reject_at(rules::TIME_OUT_OF_RANGE, r.line);
            continue;
        };
        let (p_t, pt_rule) = if r.p_t < opts.min_promised_s {
            (pt_median, Some(rules::PROMISED_TOO_SHORT))
        } else if r.p_t > opts.max_promised_s {
            (pt_median, Some(rules::PROMISED_TOO_LONG))
        } else {
            (r.p_t, None)
        };
        let deadline = created.saturating_add((p_t / 60.0).floor().max(0.0) as u32);
        if deadline > MAX_MINUTE {
            report.reject_at(rules::TIME_OUT_OF_RANGE, r.line);
            continue;
        }
        let mut fee = r.fee;
        if fee < 0.0 || fee > opts.fee_outlier_factor * fee_median {
            fee = fee_median;
            report.repair_at(rules::FEE_OUTLIER, r.line);
        }
        if let Some(rule) = pt_rule {
            report.repair_at(rule, r.line);
        }
        if r.hour.is_some_and(|h| h != hour_of_create) {
            report.note_at(rules::HOUR_MISMATCH, r.line);
        }
        if pickup == dropoff {
            report.note_at(rules::PICKUP_EQUALS_DROPOFF, r.line);
        }
        let key = (created, r.id);
        match max_key {
            Some(m) if key < m => report.repair_at(rules::UNSORTED_TIMES, r.line),
            _ => max_key = Some(key),
        }
        orders.push((
            OrderSpec {
                id: r.id,
                created,
                pickup,
                dropoff,
                deadline,
                fee,
                ready: created,
            },
            r.line,
        ));
    }
    orders.sort_by_key(|o| (o.0.created, o.0.id));
    report.rows_accepted = orders.len() as u64;
    let (orders, order_lines) = orders.into_iter().unzip();
    LoadedOrders {
        grid,
        bbox,
        coords: CoordSystem::Degrees,
        projection: Some(projection),
        reference_date: ref_day.map(CivilDate::from_days_since_epoch),
        orders,
        order_lines,
        couriers: None,
        has_ready_times: false,
        orders_report: report,
        couriers_report: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const H: &str = "amt,fee,p_t,shop_long,shop_lat,user_long,user_lat,create,hour\n";

    fn load(rows: &[&str]) -> LoadedOrders {
        let mut s = H.to_string();
        for r in rows {
            s.push_str(r);
            s.push('\n');
        }
        let l = load_eleme_bytes(Path::new("e.csv"), s.as_bytes(), &ElemeOptions::default())
            .unwrap_or_else(|e| panic!("{e}"));
        l.orders_report.check().unwrap();
        assert_eq!(l.orders_report.rows_accepted, l.orders.len() as u64);
        l.clone().into_scenario("t").validate(0).unwrap();
        l
    }

    /// Ten good rows around (31.23, 121.47), times unsorted, one hour mismatch.
    fn good() -> Vec<String> {
        (0..10)
            .map(|i| {
                let m = 30 - i * 2;
                format!(
                    "30.0,{:.1},1800.0,121.47{i}123,31.23{i}456,121.46{i}789,31.22{i}321,2024-05-16 11:{m:02}:00,11",
                    4.0 + i as f64 * 0.2
                )
            })
            .collect()
    }

    #[test]
    fn good_rows_load_sorted_with_deadlines() {
        let rows = good();
        let refs: Vec<&str> = rows.iter().map(String::as_str).collect();
        let l = load(&refs);
        let r = &l.orders_report;
        assert_eq!((r.rows_read, r.rows_accepted), (10, 10));
        assert_eq!(r.repaired(rules::UNSORTED_TIMES), 9);
        assert_eq!(l.orders[0].id, 10);
        assert_eq!(l.orders[0].created, 11 * 60 + 12);
        assert_eq!(l.orders[0].deadline, l.orders[0].created + 30);
        assert_eq!(
            l.reference_date,
            Some(CivilDate {
                year: 2024,
                month: 5,
                day: 16
            })
        );
        assert_eq!(l.coords, CoordSystem::Degrees);
    }

    #[test]
    fn every_fault_of_real_exports_is_counted() {
        let mut rows = good();
        // Exact duplicate of row 1.
        rows.push(rows[0].clone());
        // Fee outlier (300x).
        rows.push("30.0,1500.0,1800.0,121.471,31.231,121.461,31.221,2024-05-16 12:00:00,12".into());
        // Promised time under a second and over two hours.
        rows.push("30.0,5.0,0.2,121.472,31.232,121.462,31.222,2024-05-16 12:01:00,12".into());
        rows.push("30.0,5.0,9000.0,121.473,31.233,121.463,31.223,2024-05-16 12:02:00,12".into());
        // Clamped to the box edge (latitude 31.0, the axis minimum).
        rows.push("30.0,5.0,1800.0,121.474,31.0,121.464,31.0,2024-05-16 12:03:00,12".into());
        // Pickup equal to drop-off.
        rows.push("30.0,5.0,1800.0,121.475,31.235,121.475,31.235,2024-05-16 12:04:00,12".into());
        // Far outlier: drop-off about 11 km away.
        rows.push("30.0,5.0,1800.0,121.476,31.236,121.585,31.283,2024-05-16 12:05:00,12".into());
        // NaN fee, hour mismatch.
        rows.push("30.0,NaN,1800.0,121.477,31.237,121.467,31.227,2024-05-16 12:06:00,12".into());
        rows.push("30.0,5.0,1800.0,121.478,31.238,121.468,31.228,2024-05-16 12:07:00,9".into());
        let refs: Vec<&str> = rows.iter().map(String::as_str).collect();
        let l = load(&refs);
        let r = &l.orders_report;
        assert_eq!(r.rows_read, 19);
        assert_eq!(r.rejected(rules::DUPLICATE_ROW), 1);
        assert_eq!(r.rejected(rules::CLAMPED_COORDINATE), 1);
        assert_eq!(r.rejected(rules::FAR_OUTLIER), 1);
        assert_eq!(r.rejected(rules::NAN_VALUE), 1);
        assert_eq!(r.repaired(rules::FEE_OUTLIER), 1);
        assert_eq!(r.repaired(rules::PROMISED_TOO_SHORT), 1);
        assert_eq!(r.repaired(rules::PROMISED_TOO_LONG), 1);
        assert_eq!(r.noted(rules::PICKUP_EQUALS_DROPOFF), 1);
        assert_eq!(r.noted(rules::HOUR_MISMATCH), 1);
        assert_eq!(r.rows_accepted, 15);
        let fee_fixed = l.orders.iter().find(|o| o.id == 12).unwrap();
        assert!(
            fee_fixed.fee > 3.0 && fee_fixed.fee < 10.0,
            "{}",
            fee_fixed.fee
        );
        let short = l.orders.iter().find(|o| o.id == 13).unwrap();
        assert_eq!(short.deadline - short.created, 30);
        assert_eq!(r.example_lines["rejected.duplicate_row"], vec![12]);
    }

    #[test]
    fn explicit_box_rejects_outside_points() {
        let rows = good();
        let mut s = H.to_string();
        for r in &rows {
            s += r;
            s.push('\n');
        }
        let opts = ElemeOptions {
            bbox: BoxSpec::Degrees {
                south: 31.22,
                west: 121.46,
                north: 31.236,
                east: 121.48,
            },
            ..ElemeOptions::default()
        };
        let l = load_eleme_bytes(Path::new("e.csv"), s.as_bytes(), &opts).unwrap();
        l.orders_report.check().unwrap();
        assert_eq!(l.orders_report.rejected(rules::OUT_OF_BOX), 4);
        let bad = ElemeOptions {
            bbox: BoxSpec::metres(0.0, 0.0, 1.0, 1.0),
            ..ElemeOptions::default()
        };
        let e = load_eleme_bytes(Path::new("e.csv"), s.as_bytes(), &bad).unwrap_err();
        assert_eq!(e.kind, LoadErrorKind::Config);
    }

    #[test]
    fn structural_faults_name_line_and_column() {
        let o = ElemeOptions::default();
        let e = load_eleme_bytes(Path::new("e.csv"), b"", &o).unwrap_err();
        assert_eq!(e.kind, LoadErrorKind::EmptyFile);
        let e = load_eleme_bytes(Path::new("e.csv"), b"amt,fee\n1,2\n", &o).unwrap_err();
        assert_eq!(e.kind, LoadErrorKind::MissingColumn);
        assert_eq!(e.column.as_deref(), Some("p_t"));
        let s = format!("{H}30,5,1800,121.4,31.2,121.4,31.2,2024-05-16 11:00:00,11\n30,5,1800,121.4,31.2,121.4,31.2,2024-05-16 25:00:00,11\n");
        let e = load_eleme_bytes(Path::new("e.csv"), s.as_bytes(), &o).unwrap_err();
        assert_eq!(e.kind, LoadErrorKind::Unparsable);
        assert_eq!((e.line, e.column.as_deref()), (Some(3), Some("create")));
        let s = format!("{H}30,5,1800,121.4,31.2,121.4\n");
        let e = load_eleme_bytes(Path::new("e.csv"), s.as_bytes(), &o).unwrap_err();
        assert_eq!((e.kind, e.line), (LoadErrorKind::FieldCount, Some(2)));
        let s = format!("{}x\n", H.trim_end().to_string() + ",extra");
        let e = load_eleme_bytes(Path::new("e.csv"), s.as_bytes(), &o).unwrap_err();
        assert_eq!(e.kind, LoadErrorKind::UnknownColumn);
    }

    #[test]
    fn header_only_and_random_bytes_never_panic() {
        let l = load(&[]);
        assert!(l.orders.is_empty());
        let mut x: u64 = 0x2545_f491_4f6c_dd1d;
        for len in 0..300 {
            let mut b = H.as_bytes().to_vec();
            for _ in 0..len {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                b.push(b"0123456789,.\n -:NaN"[(x % 19) as usize]);
            }
            if let Ok(l) = load_eleme_bytes(Path::new("e.csv"), &b, &ElemeOptions::default()) {
                l.orders_report.check().unwrap();
            }
        }
    }
}
