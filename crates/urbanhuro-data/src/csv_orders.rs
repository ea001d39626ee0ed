//! The generic orders CSV loader (model-spec sections 1-3), with an
//! optional couriers CSV that gives shifts.
//!
//! It turns an orders file (and a couriers file) into the pieces of an
//! [`urbanhuro_sim::Scenario`]: the [`Grid`] over the scenario's box, the orders sorted by
//! `(created, id)` and the courier shifts, plus one [`LoadReport`] per file that accounts for
//! every row. [`LoadedOrders::into_scenario`] assembles a scenario from them.
//!
//! # File format
//!
//! Comma-separated, first record = header, UTF-8 (a leading byte-order mark is skipped), LF or
//! CRLF line ends, fields may be quoted (`"a,b"`, `""` for a quote inside). Blank lines are
//! skipped and are not rows. Header names are matched after trimming white space and ASCII
//! lower-casing; values are trimmed. Every record must have as many fields as the header.
//!
//! ## Orders columns
//!
//! | column | required | meaning |
//! |---|---|---|
//! | `id` | yes | order id, an unsigned integer (unique; see `duplicate_id`) |
//! | `created` | yes | creation time ([time](#times)) |
//! | `pickup_x`, `pickup_y` | one pair | pickup point in metres (any planar metric projection) |
//! | `pickup_lat`, `pickup_lng` | one pair | pickup point in degrees (WGS-84-like lat/lng) |
//! | `dropoff_x`, `dropoff_y` | one pair | drop-off point in metres |
//! | `dropoff_lat`, `dropoff_lng` | one pair | drop-off point in degrees |
//! | `deadline` | one of | promised deadline ([time](#times)) |
//! | `promised_min` | one of | promised duration in minutes (a number); deadline = created + it |
//! | `fee` | yes | delivery fee (a number, currency units) |
//! | `ready` | no | earliest pickup ([time](#times)); missing column or empty cell: `created` |
//!
//! Pickup and drop-off must both be in metres or both in degrees. Any other column is an error
//! ([`LoadErrorKind::UnknownColumn`], naming every unknown column) so that typos are caught,
//! unless [`CsvOrdersOptions::allow_extra_columns`] is set; ignored columns are listed in the
//! report.
//!
//! ## Couriers columns
//!
//! `id` (unsigned integer), `on` and `off` (shift start, inclusive, and end, exclusive;
//! [times](#times)), and the start point as `x`, `y` (metres) or `lat`, `lng` (degrees), in the
//! same coordinate system as the orders. Couriers keep their file order.
//!
//! ## Times
//!
//! A time cell is either an integer minute since midnight of day 0 (`615` = 10:15 on day 0,
//! `1500` = 01:00 on day 1), or a timestamp `YYYY-MM-DD HH:MM[:SS[.fff]]` (a `T` may replace the
//! space). Timestamps are turned into minutes since midnight of the earliest date found in any
//! timestamp of either file (among rows not rejected by one of the first six rules below, which
//! look at a row alone), and seconds are truncated to the minute. Integer minutes and timestamps may be mixed; day 0 is then that
//! earliest date. The date of minute 0 is returned as [`LoadedOrders::reference_date`].
//! Fractional `promised_min` values are truncated as well.
//!
//! # Box, projection and cells
//!
//! The box comes from [`CsvOrdersOptions::bbox`]:
//! * [`BoxSpec::FromData`] (default, margin [`DEFAULT_MARGIN_M`] = 200 m): the bounding box of the
//!   pickup and drop-off points of the orders that pass the per-row checks, enlarged by the
//!   margin on every side. Couriers do not enlarge it. With no such point the box is a single cell
//!   with its south-west corner at (0, 0).
//! * [`BoxSpec::Metres`]: a box in the data's metre coordinates (orders in x/y only).
//! * [`BoxSpec::Degrees`]: south-west and north-east corners in degrees (orders in lat/lng only).
//!
//! Degrees are projected to metres with an equirectangular projection about the box centre
//! ([`Equirectangular`], sphere of radius [`EARTH_RADIUS_M`]); for [`BoxSpec::FromData`] the
//! centre is the centre of the data's lat/lng bounding box. Longitudes are not wrapped around the
//! antimeridian. The grid is `Grid::covering(w, h, cell_m)` with its origin at the box's south-west
//! corner, and points get their cell from [`Grid::cell_of_point`]; a point on the north or east
//! edge of the box belongs to the last row or column. A grid of more than
//! [`CsvOrdersOptions::max_cells`] cells (or more than `u32::MAX`, or more than `i32::MAX` columns
//! or rows) is a [`LoadErrorKind::TooLarge`]
//! error: give an explicit box when the data has far-away outliers.
//!
//! # Faults
//!
//! Structural faults stop the load with a [`LoadError`] carrying file, line and column: an empty
//! file (zero bytes, only a byte-order mark or only blank lines), a missing required column,
//! an unknown or repeated column, conflicting columns (both metres and degrees for one point, both
//! `deadline` and `promised_min`, couriers in another coordinate system than orders), a record with
//! the wrong number of fields (this includes a truncated last line and an unclosed quote), a value
//! that does not parse (`12.5` as a minute, `5,3` as a fee, an impossible date, an empty required
//! cell), bytes that are not UTF-8, invalid options, a grid that is too large. A file with a header
//! and no rows is not a fault.
//!
//! Bad values in well-formed rows are handled by the rules below, each counted in the file's
//! report under its key. A rejected row is counted under the first rule that rejects it, in this
//! order:
//!
//! | key | rows | policy |
//! |---|---|---|
//! | `rejected.nan_coordinate` | orders, couriers | a coordinate is NaN or infinite: reject |
//! | `rejected.invalid_degrees` | orders, couriers | latitude outside [-90, 90] or longitude outside [-180, 180]: reject |
//! | `rejected.nan_fee` | orders | fee is NaN or infinite: reject |
//! | `rejected.negative_fee` | orders | fee below zero: reject |
//! | `rejected.nan_promised` | orders | `promised_min` is NaN or infinite: reject |
//! | `rejected.time_out_of_range` | orders, couriers | a time is negative or after [`MAX_MINUTE`] (3,660 days after minute 0): reject |
//! | `rejected.deadline_before_creation` | orders | deadline before `created` (or negative `promised_min`): reject |
//! | `rejected.shift_ends_before_start` | couriers | `off` before `on`: reject |
//! | `rejected.out_of_box` | orders, couriers | pickup, drop-off or start point outside the box: reject |
//! | `rejected.duplicate_id` | orders, couriers | id already taken by an earlier accepted row: reject (the first acceptable row with an id is kept) |
//! | `repaired.ready_before_creation` | orders | `ready` before `created`: set to `created` |
//! | `repaired.unsorted_times` | orders | the row's `(created, id)` is below that of an earlier accepted row: the orders are stably sorted by `(created, id)`; counts the rows that were out of order |
//! | `note.pickup_equals_dropoff` | orders | pickup and drop-off fall in the same cell (includes identical points): accepted unchanged |
//!
//! Repairs and notes are counted for accepted rows only. The loader never panics, whatever the
//! bytes.
use crate::place::{bounds, degree_box, degree_box_around, make_grid, Placer};
pub use crate::place::{
    BoxSpec, CoordSystem, Equirectangular, MetreBox, DEFAULT_MARGIN_M, DEFAULT_MAX_CELLS,
    EARTH_RADIUS_M,
};
use crate::report::{LoadError, LoadErrorKind, LoadReport};
use crate::table::{Columns, Reader};
use crate::time::RawTime;
pub use crate::time::{CivilDate, MAX_MINUTE};
use serde::{Deserialize, Serialize};
use std::collections::HashSet;
use std::path::Path;
use urbanhuro_sim::{CourierSpec, Environment, Grid, OrderSpec, Scenario};

/// The rule names of this loader (the part after `rejected.`, `repaired.` or `note.`).
pub mod rules {
    pub use crate::report::rules::{
        DUPLICATE_ID, INVALID_DEGREES, NAN_COORDINATE, OUT_OF_BOX, PICKUP_EQUALS_DROPOFF,
        READY_BEFORE_CREATION, SHIFT_ENDS_BEFORE_START, TIME_OUT_OF_RANGE, UNSORTED_TIMES,
    };
    /// The fee is NaN or infinite.
    pub const NAN_FEE: &str = "nan_fee";
    /// The fee is negative.
    pub const NEGATIVE_FEE: &str = "negative_fee";
    /// `promised_min` is NaN or infinite.
    pub const NAN_PROMISED: &str = "nan_promised";
    /// Deadline before creation.
    pub const DEADLINE_BEFORE_CREATION: &str = "deadline_before_creation";
}

/// Options of [`load_orders_csv`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CsvOrdersOptions {
    /// Cell side in metres (model-spec section 1: `cell_m`, default 50).
    pub cell_m: f64,
    /// The scenario's box.
    pub bbox: BoxSpec,
    /// Ignore unknown columns instead of failing (they are listed in the report).
    pub allow_extra_columns: bool,
    /// Largest grid allowed, in cells.
    pub max_cells: u64,
}

impl Default for CsvOrdersOptions {
    fn default() -> Self {
        CsvOrdersOptions {
            cell_m: 50.0,
            bbox: BoxSpec::default(),
            allow_extra_columns: false,
            max_cells: DEFAULT_MAX_CELLS,
        }
    }
}

/// What the loader produced.
#[derive(Clone, Debug, PartialEq)]
pub struct LoadedOrders {
    /// The grid over the box, origin at its south-west corner, every cell open.
    pub grid: Grid,
    /// The box in metres (projected when the data is in degrees).
    pub bbox: MetreBox,
    /// The coordinate system of the files.
    pub coords: CoordSystem,
    /// The projection used, when the data is in degrees.
    pub projection: Option<Equirectangular>,
    /// The date of minute 0, when some time was a timestamp.
    pub reference_date: Option<CivilDate>,
    /// Accepted orders, sorted by `(created, id)`, ids unique.
    pub orders: Vec<OrderSpec>,
    /// The 1-based line of each order in its file (parallel to `orders`), so that a later stage
    /// (road snapping) can name the line of an order it rejects.
    pub order_lines: Vec<u64>,
    /// Accepted courier shifts in file order, when a couriers file was given.
    pub couriers: Option<Vec<CourierSpec>>,
    /// Whether the source gives ready times (a CSV `ready` column, MDRPLIB); without them the
    /// experiment draws preparation times (`urbanhuro_data::preparation`).
    pub has_ready_times: bool,
    /// Report of the orders file.
    pub orders_report: LoadReport,
    /// Report of the couriers file, when given.
    pub couriers_report: Option<LoadReport>,
}

impl LoadedOrders {
    /// The reports, orders first.
    pub fn reports(&self) -> Vec<&LoadReport> {
        std::iter::once(&self.orders_report)
            .chain(self.couriers_report.as_ref())
            .collect()
    }

    /// A scenario from these pieces: no robot start cells and the default (neutral) environment;
    /// the caller places robots and adds weather. Without a couriers file there are no couriers.
    pub fn into_scenario(self, name: impl Into<String>) -> Scenario {
        Scenario {
            name: name.into(),
            grid: self.grid,
            orders: self.orders,
            couriers: self.couriers.unwrap_or_default(),
            rv_starts: Vec::new(),
            environment: Environment::default(),
            mdrp: None,
        }
    }
}

/// Loads an orders CSV file and, optionally, a couriers CSV file (see the module doc).
pub fn load_orders_csv(
    orders: &Path,
    couriers: Option<&Path>,
    opts: &CsvOrdersOptions,
) -> Result<LoadedOrders, LoadError> {
    let read = |p: &Path| {
        std::fs::read(p).map_err(|e| LoadError::new(LoadErrorKind::Io, p, e.to_string()))
    };
    let orders_bytes = read(orders)?;
    let couriers_bytes = couriers.map(read).transpose()?;
    load_orders_csv_bytes(
        orders,
        &orders_bytes,
        couriers.zip(couriers_bytes.as_deref()),
        opts,
    )
}

/// Like [`load_orders_csv`], from bytes already in memory; the paths only name the inputs in
/// errors and reports.
pub fn load_orders_csv_bytes(
    orders_file: &Path,
    orders: &[u8],
    couriers: Option<(&Path, &[u8])>,
    opts: &CsvOrdersOptions,
) -> Result<LoadedOrders, LoadError> {
    validate_options(orders_file, opts)?;
    let mut orders_report = LoadReport::new(orders_file);
    let (coords, raw_orders) = read_orders(orders_file, orders, opts, &mut orders_report)?;
    let mut couriers_part = match couriers {
        Some((file, bytes)) => {
            let mut report = LoadReport::new(file);
            let raw = read_couriers(file, bytes, coords, opts, &mut report)?;
            Some((raw, report))
        }
        None => None,
    };

    let (bbox, projection) = make_box(orders_file, coords, &raw_orders, opts)?;
    let grid = make_grid(orders_file, &bbox, opts.cell_m, opts.max_cells)?;
    let place = Placer {
        grid: &grid,
        bbox,
        projection,
    };

    let ref_day = raw_orders
        .iter()
        .flat_map(|o| o.times())
        .chain(
            couriers_part
                .iter()
                .flat_map(|(c, _)| c.iter().flat_map(|c| [c.on, c.off])),
        )
        .filter_map(|t| match t {
            RawTime::Stamp { day, .. } => Some(day),
            RawTime::Minute(_) => None,
        })
        .min();
    let resolve = |t: RawTime| -> Option<u32> {
        let m = match t {
            RawTime::Minute(m) => i128::from(m),
            RawTime::Stamp { day, sec } => {
                (i128::from(day) - i128::from(ref_day.unwrap_or(day))) * 1440 + i128::from(sec / 60)
            }
        };
        u32::try_from(m).ok().filter(|&m| m <= MAX_MINUTE)
    };

    let has_ready_times = raw_orders.iter().any(|r| r.ready.is_some());
    let (orders, order_lines) = accept_orders(raw_orders, &place, &resolve, &mut orders_report);
    let couriers = couriers_part
        .as_mut()
        .map(|(raw, report)| accept_couriers(std::mem::take(raw), &place, &resolve, report));
    let couriers_report = couriers_part.map(|(_, r)| r);

    Ok(LoadedOrders {
        grid,
        bbox,
        coords,
        projection,
        reference_date: ref_day.map(CivilDate::from_days_since_epoch),
        orders,
        order_lines,
        couriers,
        has_ready_times,
        orders_report,
        couriers_report,
    })
}

// ---------------------------------------------------------------------------------------------
// Options, box and grid.

pub(crate) fn validate_options(file: &Path, opts: &CsvOrdersOptions) -> Result<(), LoadError> {
    let bad = |m: String| Err(LoadError::new(LoadErrorKind::Config, file, m));
    if !(opts.cell_m.is_finite() && opts.cell_m > 0.0) {
        return bad(format!(
            "cell_m must be a positive number, got {}",
            opts.cell_m
        ));
    }
    match opts.bbox {
        BoxSpec::FromData { margin_m } => {
            if !(margin_m.is_finite() && margin_m >= 0.0) {
                return bad(format!(
                    "box margin must be a non-negative number of metres, got {margin_m}"
                ));
            }
        }
        BoxSpec::Metres {
            min_x,
            min_y,
            max_x,
            max_y,
        } => {
            let finite = [min_x, min_y, max_x, max_y].iter().all(|v| v.is_finite());
            if !(finite && min_x < max_x && min_y < max_y) {
                return bad(format!(
                    "metre box needs finite min < max, got x {min_x}..{max_x}, y {min_y}..{max_y}"
                ));
            }
        }
        BoxSpec::Degrees {
            south,
            west,
            north,
            east,
        } => {
            let lat_ok = |v: f64| (-90.0..=90.0).contains(&v);
            let lng_ok = |v: f64| (-180.0..=180.0).contains(&v);
            if !(lat_ok(south)
                && lat_ok(north)
                && lng_ok(west)
                && lng_ok(east)
                && south < north
                && west < east)
            {
                return bad(format!(
                    "degree box needs -90 <= south < north <= 90 and -180 <= west < east <= 180, \
                     got south {south}, west {west}, north {north}, east {east}"
                ));
            }
        }
    }
    Ok(())
}

fn make_box(
    file: &Path,
    coords: CoordSystem,
    orders: &[RawOrder],
    opts: &CsvOrdersOptions,
) -> Result<(MetreBox, Option<Equirectangular>), LoadError> {
    let mismatch = |want: &str| {
        Err(LoadError::new(
            LoadErrorKind::Config,
            file,
            format!("the box is given in {want} but the orders' points are not"),
        ))
    };
    match (&opts.bbox, coords) {
        (
            &BoxSpec::Metres {
                min_x,
                min_y,
                max_x,
                max_y,
            },
            CoordSystem::Metres,
        ) => Ok((
            MetreBox {
                min_x,
                min_y,
                max_x,
                max_y,
            },
            None,
        )),
        (BoxSpec::Metres { .. }, CoordSystem::Degrees) => mismatch("metres"),
        (
            &BoxSpec::Degrees {
                south,
                west,
                north,
                east,
            },
            CoordSystem::Degrees,
        ) => {
            let (b, p) = degree_box(south, west, north, east);
            Ok((b, Some(p)))
        }
        (BoxSpec::Degrees { .. }, CoordSystem::Metres) => mismatch("degrees"),
        (&BoxSpec::FromData { margin_m }, _) => {
            let points = orders.iter().flat_map(|o| [o.pickup, o.dropoff]);
            let Some((lo, hi)) = bounds(points) else {
                // No usable point: a single cell at the origin.
                let projection = (coords == CoordSystem::Degrees).then_some(Equirectangular {
                    lat0: 0.0,
                    lng0: 0.0,
                });
                let b = MetreBox {
                    min_x: 0.0,
                    min_y: 0.0,
                    max_x: opts.cell_m,
                    max_y: opts.cell_m,
                };
                return Ok((b, projection));
            };
            match coords {
                CoordSystem::Metres => Ok((
                    MetreBox {
                        min_x: lo.0 - margin_m,
                        min_y: lo.1 - margin_m,
                        max_x: hi.0 + margin_m,
                        max_y: hi.1 + margin_m,
                    },
                    None,
                )),
                // Points are (lat, lng).
                CoordSystem::Degrees => {
                    let (b, p) = degree_box_around(lo, hi, margin_m);
                    Ok((b, Some(p)))
                }
            }
        }
    }
}

#[derive(Clone, Copy, Debug)]
enum RawDeadline {
    At(RawTime),
    Promised(f64),
}

#[derive(Clone, Debug)]
struct RawOrder {
    line: u64,
    id: u64,
    created: RawTime,
    deadline: RawDeadline,
    ready: Option<RawTime>,
    pickup: (f64, f64),
    dropoff: (f64, f64),
    fee: f64,
}

impl RawOrder {
    fn times(&self) -> impl Iterator<Item = RawTime> + '_ {
        let deadline = match self.deadline {
            RawDeadline::At(t) => Some(t),
            RawDeadline::Promised(_) => None,
        };
        std::iter::once(self.created)
            .chain(deadline)
            .chain(self.ready)
    }
}

#[derive(Clone, Debug)]
struct RawCourier {
    line: u64,
    id: u64,
    on: RawTime,
    off: RawTime,
    start: (f64, f64),
}

/// First per-row check on a point: `Some(rule)` when it must be rejected.
fn point_fault(p: (f64, f64), coords: CoordSystem) -> Option<&'static str> {
    if !(p.0.is_finite() && p.1.is_finite()) {
        return Some(rules::NAN_COORDINATE);
    }
    if coords == CoordSystem::Degrees
        && !((-90.0..=90.0).contains(&p.0) && (-180.0..=180.0).contains(&p.1))
    {
        return Some(rules::INVALID_DEGREES);
    }
    None
}

const ORDER_COLUMNS: &[&str] = &[
    "id",
    "created",
    "pickup_x",
    "pickup_y",
    "pickup_lat",
    "pickup_lng",
    "dropoff_x",
    "dropoff_y",
    "dropoff_lat",
    "dropoff_lng",
    "deadline",
    "promised_min",
    "fee",
    "ready",
];

const COURIER_COLUMNS: &[&str] = &["id", "on", "off", "x", "y", "lat", "lng"];

/// Reads the orders file and applies the per-row rules; returns the surviving rows.
fn read_orders(
    file: &Path,
    data: &[u8],
    opts: &CsvOrdersOptions,
    report: &mut LoadReport,
) -> Result<(CoordSystem, Vec<RawOrder>), LoadError> {
    let mut recs = Reader::new(file, data);
    let header = recs.header(ORDER_COLUMNS, opts.allow_extra_columns, report)?;
    let cells = Columns {
        file,
        header: &header,
    };
    let id = cells.require("id")?;
    let created = cells.require("created")?;
    let (coords, px, py) = cells.point("pickup_")?;
    let (dcoords, dx, dy) = cells.point("dropoff_")?;
    if coords != dcoords {
        let col = header.names[dx].clone();
        return Err(cells.conflict(
            &col,
            "pickup and drop-off must both be in metres (x/y) or both in degrees (lat/lng)".into(),
        ));
    }
    let deadline = match (cells.col("deadline"), cells.col("promised_min")) {
        (Some(_), Some(_)) => {
            return Err(cells.conflict(
                "promised_min",
                "give either `deadline` or `promised_min`, not both".into(),
            ))
        }
        (Some(c), None) => Ok(c),
        (None, Some(c)) => Err(c),
        (None, None) => {
            return Err(cells.missing(
                "deadline",
                "need `deadline` (a time) or `promised_min` (minutes after creation)",
            ))
        }
    };
    let fee = cells.require("fee")?;
    let ready = cells.col("ready");

    let mut out = Vec::new();
    while let Some(line) = recs.next()? {
        let f = recs.fields(line, Some(&header))?;
        report.rows_read += 1;
        let row = RawOrder {
            line,
            id: cells.id(line, &f, id)?,
            created: cells.time(line, &f, created)?,
            pickup: (cells.number(line, &f, px)?, cells.number(line, &f, py)?),
            dropoff: (cells.number(line, &f, dx)?, cells.number(line, &f, dy)?),
            deadline: match deadline {
                Ok(c) => RawDeadline::At(cells.time(line, &f, c)?),
                Err(c) => RawDeadline::Promised(cells.number(line, &f, c)?),
            },
            fee: cells.number(line, &f, fee)?,
            ready: match ready {
                Some(c) => cells.opt_time(line, &f, c)?,
                None => None,
            },
        };
        let fault = point_fault(row.pickup, coords)
            .or_else(|| point_fault(row.dropoff, coords))
            .or_else(|| (!row.fee.is_finite()).then_some(rules::NAN_FEE))
            .or_else(|| (row.fee < 0.0).then_some(rules::NEGATIVE_FEE))
            .or_else(|| match row.deadline {
                RawDeadline::Promised(p) if !p.is_finite() => Some(rules::NAN_PROMISED),
                _ => None,
            })
            .or_else(|| {
                (!row.times().all(RawTime::minute_in_range)).then_some(rules::TIME_OUT_OF_RANGE)
            });
        match fault {
            Some(rule) => report.reject_at(rule, line),
            None => out.push(row),
        }
    }
    Ok((coords, out))
}

/// Reads the couriers file and applies the per-row rules; returns the surviving rows.
fn read_couriers(
    file: &Path,
    data: &[u8],
    coords: CoordSystem,
    opts: &CsvOrdersOptions,
    report: &mut LoadReport,
) -> Result<Vec<RawCourier>, LoadError> {
    let mut recs = Reader::new(file, data);
    let header = recs.header(COURIER_COLUMNS, opts.allow_extra_columns, report)?;
    let cells = Columns {
        file,
        header: &header,
    };
    let id = cells.require("id")?;
    let on = cells.require("on")?;
    let off = cells.require("off")?;
    let (ccoords, x, y) = cells.point("")?;
    if ccoords != coords {
        let col = header.names[x].clone();
        return Err(cells.conflict(
            &col,
            format!(
                "couriers are in {} but orders are in {}",
                describe_coords(ccoords),
                describe_coords(coords)
            ),
        ));
    }
    let mut out = Vec::new();
    while let Some(line) = recs.next()? {
        let f = recs.fields(line, Some(&header))?;
        report.rows_read += 1;
        let row = RawCourier {
            line,
            id: cells.id(line, &f, id)?,
            on: cells.time(line, &f, on)?,
            off: cells.time(line, &f, off)?,
            start: (cells.number(line, &f, x)?, cells.number(line, &f, y)?),
        };
        let fault = point_fault(row.start, coords).or_else(|| {
            (!(row.on.minute_in_range() && row.off.minute_in_range()))
                .then_some(rules::TIME_OUT_OF_RANGE)
        });
        match fault {
            Some(rule) => report.reject_at(rule, line),
            None => out.push(row),
        }
    }
    Ok(out)
}

fn describe_coords(c: CoordSystem) -> &'static str {
    match c {
        CoordSystem::Metres => "metres (x/y)",
        CoordSystem::Degrees => "degrees (lat/lng)",
    }
}

// ---------------------------------------------------------------------------------------------
// Second pass: times, box, duplicates, sorting.

fn accept_orders(
    raw: Vec<RawOrder>,
    place: &Placer<'_>,
    resolve: &dyn Fn(RawTime) -> Option<u32>,
    report: &mut LoadReport,
) -> (Vec<OrderSpec>, Vec<u64>) {
    let mut seen = HashSet::with_capacity(raw.len());
    let mut out: Vec<(OrderSpec, u64)> = Vec::with_capacity(raw.len());
    let mut max_key: Option<(u32, u64)> = None;
    for r in raw {
        let verdict = (|| {
            let created = resolve(r.created).ok_or(rules::TIME_OUT_OF_RANGE)?;
            let ready = match r.ready {
                Some(t) => Some(resolve(t).ok_or(rules::TIME_OUT_OF_RANGE)?),
                None => None,
            };
            let deadline = match r.deadline {
                RawDeadline::At(t) => {
                    let d = resolve(t).ok_or(rules::TIME_OUT_OF_RANGE)?;
                    if d < created {
                        return Err(rules::DEADLINE_BEFORE_CREATION);
                    }
                    d
                }
                RawDeadline::Promised(p) => {
                    let p = p.floor();
                    if p < 0.0 {
                        return Err(rules::DEADLINE_BEFORE_CREATION);
                    }
                    let d = f64::from(created) + p;
                    if d > f64::from(MAX_MINUTE) {
                        return Err(rules::TIME_OUT_OF_RANGE);
                    }
                    d as u32
                }
            };
            let pickup = place.cell(r.pickup).ok_or(rules::OUT_OF_BOX)?;
            let dropoff = place.cell(r.dropoff).ok_or(rules::OUT_OF_BOX)?;
            if !seen.insert(r.id) {
                return Err(rules::DUPLICATE_ID);
            }
            Ok(OrderSpec {
                id: r.id,
                created,
                pickup,
                dropoff,
                deadline,
                fee: r.fee,
                ready: ready.unwrap_or(created),
            })
        })();
        match verdict {
            Err(rule) => report.reject_at(rule, r.line),
            Ok(mut o) => {
                if o.ready < o.created {
                    o.ready = o.created;
                    report.repair_at(rules::READY_BEFORE_CREATION, r.line);
                }
                if o.pickup == o.dropoff {
                    report.note_at(rules::PICKUP_EQUALS_DROPOFF, r.line);
                }
                let key = (o.created, o.id);
                match max_key {
                    Some(m) if key < m => report.repair_at(rules::UNSORTED_TIMES, r.line),
                    _ => max_key = Some(key),
                }
                out.push((o, r.line));
            }
        }
    }
    out.sort_by_key(|o| (o.0.created, o.0.id));
    report.rows_accepted = out.len() as u64;
    out.into_iter().unzip()
}

fn accept_couriers(
    raw: Vec<RawCourier>,
    place: &Placer<'_>,
    resolve: &dyn Fn(RawTime) -> Option<u32>,
    report: &mut LoadReport,
) -> Vec<CourierSpec> {
    let mut seen = HashSet::with_capacity(raw.len());
    let mut out = Vec::with_capacity(raw.len());
    for r in raw {
        let verdict = (|| {
            let on = resolve(r.on).ok_or(rules::TIME_OUT_OF_RANGE)?;
            let off = resolve(r.off).ok_or(rules::TIME_OUT_OF_RANGE)?;
            if off < on {
                return Err(rules::SHIFT_ENDS_BEFORE_START);
            }
            let start = place.cell(r.start).ok_or(rules::OUT_OF_BOX)?;
            if !seen.insert(r.id) {
                return Err(rules::DUPLICATE_ID);
            }
            Ok(CourierSpec {
                id: r.id,
                on,
                off,
                start,
            })
        })();
        match verdict {
            Err(rule) => report.reject_at(rule, r.line),
            Ok(c) => out.push(c),
        }
    }
    report.rows_accepted = out.len() as u64;
    out
}

#[cfg(test)]
mod tests;
