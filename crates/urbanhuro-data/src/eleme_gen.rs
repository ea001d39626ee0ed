//! A generated day in the Ele.me export format (`urbanhuro gen eleme`): a real-size, real-format
//! input for the loader, the road model and calibration, with no data file (the shared sample
//! has 601 rows; a real export of central Shanghai has 28,194, `shared/data/README.md`).
//!
//! The orders are the synthetic city's ([`crate::synthetic::generate`], the one place the
//! published statistics of that export live: hourly counts, about 2,250 shops around the core
//! with a tail, trip-length, fee and promised-duration quantiles), written as export rows: shop
//! and user positions at their cells' centres plus a uniform jitter within the cell, in degrees
//! about the authors' study box's south-west corner (lon 121.135, lat 31.0, the synthetic box's
//! corner; [`crate::place::Equirectangular`]), `create` on the given date, `p_t` the promise in
//! seconds (the minutes of the deadline plus a random second), `amt` log-normal around 35 CNY.
//!
//! Then the faults real exports have, each on its own rows, at the rates of
//! [`FaultRates`] (defaults: a few per thousand; the real rates are not published): exact
//! duplicate rows, fee outliers (10-300x), promised times of 0 s and of more than 2 h,
//! coordinates clamped to a round box edge, pickup equal to drop-off, far-away outliers
//! (60 km off), and rows in shuffled order. [`ElemeDay::faults`] counts what was injected,
//! so a test can check that the loader's report accounts for every row
//! (`tests/eleme_gen.rs`). Fully determined by the seed.

use crate::place::Equirectangular;
use crate::supply::{normal, CourierSupply};
use crate::synthetic::{generate, SyntheticConfig, SyntheticError};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write;

/// South-west corner of the generated day's frame (the authors' study box), degrees.
pub const SW_CORNER: (f64, f64) = (31.0, 121.135);

/// Shares of the rows given each fault (each a fraction of the day's orders).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FaultRates {
    /// Rows repeated exactly (the copy is appended).
    pub duplicate: f64,
    /// Fees multiplied by 10-300.
    pub fee_outlier: f64,
    /// Promised duration 0 s.
    pub promised_zero: f64,
    /// Promised duration of 2-6 hours.
    pub promised_too_long: f64,
    /// Drop-off longitude clamped to the file's round west edge.
    pub clamped: f64,
    /// Drop-off at the shop.
    pub pickup_is_dropoff: f64,
    /// Drop-off moved 60 km north-east.
    pub far_outlier: f64,
    /// Whether the rows are shuffled (real exports are not sorted by time).
    pub shuffle: bool,
}

impl Default for FaultRates {
    fn default() -> Self {
        FaultRates {
            duplicate: 0.005,
            fee_outlier: 0.002,
            promised_zero: 0.001,
            promised_too_long: 0.001,
            clamped: 0.001,
            pickup_is_dropoff: 0.002,
            far_outlier: 0.001,
            shuffle: true,
        }
    }
}

impl FaultRates {
    /// No faults, rows in time order.
    pub fn none() -> FaultRates {
        FaultRates {
            duplicate: 0.0,
            fee_outlier: 0.0,
            promised_zero: 0.0,
            promised_too_long: 0.0,
            clamped: 0.0,
            pickup_is_dropoff: 0.0,
            far_outlier: 0.0,
            shuffle: false,
        }
    }
}

/// A generated export.
#[derive(Clone, Debug, PartialEq)]
pub struct ElemeDay {
    /// The CSV text, header included.
    pub csv: String,
    /// Data rows written (orders plus duplicates).
    pub rows: usize,
    /// Orders of the day (rows before duplication).
    pub orders: usize,
    /// Rows given each fault, by the name of [`FaultRates`]' field.
    pub faults: BTreeMap<&'static str, usize>,
}

/// One export row before formatting.
#[derive(Clone, Copy)]
struct Row {
    amt: f64,
    fee: f64,
    p_t: u32,
    shop: (f64, f64),
    user: (f64, f64),
    created: u32,
}

/// Generates the day of `seed` with `orders` orders (the real export: 28,194) on `date`
/// (`YYYY-MM-DD`), the synthetic city's other parameters from `city`.
pub fn eleme_day(
    city: &SyntheticConfig,
    orders: u32,
    date: &str,
    seed: u64,
    faults: &FaultRates,
) -> Result<ElemeDay, SyntheticError> {
    let cfg = SyntheticConfig {
        orders_per_day: orders,
        days: 1,
        ..city.clone()
    };
    let cell_m = 50.0;
    let scenario = generate(&cfg, &CourierSupply::default(), cell_m, seed, 0)?;
    let grid = &scenario.grid;
    let proj = Equirectangular {
        lat0: SW_CORNER.0,
        lng0: SW_CORNER.1,
    };
    let mut r = ChaCha8Rng::seed_from_u64(seed ^ 0x656c_656d_655f_6765); // "eleme_ge"
    let place = |r: &mut ChaCha8Rng, c| {
        let (x, y) = grid.centre(c);
        let jx = (r.random::<f64>() - 0.5) * cell_m;
        let jy = (r.random::<f64>() - 0.5) * cell_m;
        let (lat, lng) = proj.unproject(x - grid.origin_x + jx, y - grid.origin_y + jy);
        (lng, lat)
    };
    let mut rows: Vec<Row> = scenario
        .orders
        .iter()
        .map(|o| {
            let shop = place(&mut r, o.pickup);
            let user = place(&mut r, o.dropoff);
            Row {
                amt: (35f64.ln() + 0.5 * normal(&mut r)).exp(),
                fee: o.fee,
                p_t: (o.deadline - o.created) * 60 + r.random_range(0..60),
                shop,
                user,
                created: o.created,
            }
        })
        .collect();
    let n = rows.len();
    // Each fault on its own rows: a shuffled order of the rows, taken in turn.
    let mut pick: Vec<usize> = (0..n).collect();
    pick.shuffle(&mut r);
    let mut next = pick.into_iter();
    let mut take = |share: f64| -> Vec<usize> {
        let k = (share * n as f64).round() as usize;
        next.by_ref().take(k).collect()
    };
    let mut counts = BTreeMap::new();
    let fee_rows = take(faults.fee_outlier);
    for &i in &fee_rows {
        rows[i].fee *= r.random_range(10.0..300.0);
    }
    counts.insert("fee_outlier", fee_rows.len());
    let zero = take(faults.promised_zero);
    for &i in &zero {
        rows[i].p_t = 0;
    }
    counts.insert("promised_zero", zero.len());
    let long = take(faults.promised_too_long);
    for &i in &long {
        rows[i].p_t = r.random_range(7_300..21_600);
    }
    counts.insert("promised_too_long", long.len());
    let same = take(faults.pickup_is_dropoff);
    for &i in &same {
        rows[i].user = rows[i].shop;
    }
    counts.insert("pickup_is_dropoff", same.len());
    let far = take(faults.far_outlier);
    for &i in &far {
        // 60 km north-east, off any round value.
        rows[i].user = (rows[i].user.0 + 0.4471, rows[i].user.1 + 0.3893);
    }
    counts.insert("far_outlier", far.len());
    let clamped = take(faults.clamped);
    if !clamped.is_empty() {
        // The exporter's clamp: a round value at or beyond the west edge of every position.
        let west = rows
            .iter()
            .flat_map(|row| [row.shop.0, row.user.0])
            .fold(f64::INFINITY, f64::min);
        let edge = ((west * 100.0).floor() - 1.0) / 100.0;
        for &i in &clamped {
            rows[i].user.0 = edge;
        }
    }
    counts.insert("clamped", clamped.len());
    let dups = take(faults.duplicate);
    counts.insert("duplicate", dups.len());
    let copies: Vec<Row> = dups.iter().map(|&i| rows[i]).collect();
    let mut all = rows;
    all.extend(copies);
    if faults.shuffle {
        all.shuffle(&mut r);
    }
    let mut csv = String::with_capacity(all.len() * 96);
    csv.push_str("amt,fee,p_t,shop_long,shop_lat,user_long,user_lat,create,hour\n");
    for row in &all {
        let (h, m) = (row.created / 60, row.created % 60);
        let _ = writeln!(
            csv,
            "{:.2},{:.2},{},{:.6},{:.6},{:.6},{:.6},{date} {:02}:{:02}:00,{h}",
            row.amt, row.fee, row.p_t, row.shop.0, row.shop.1, row.user.0, row.user.1, h, m
        );
    }
    Ok(ElemeDay {
        csv,
        rows: all.len(),
        orders: n,
        faults: counts,
    })
}
