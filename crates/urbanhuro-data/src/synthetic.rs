//! The synthetic Shanghai-like default scenario (model-spec sections 1-3; calibrated on the
//! statistics of a real one-day Ele.me export for central Shanghai listed in
//! `shared/data/README.md`). Fully determined by its seed; needs no data file.
//!
//! * Sensing box: the grid, `sensing_width_m x sensing_height_m` (default 70.5 km x 42.2 km,
//!   1,410 x 844 cells of 50 m: the study box of the paper's authors, lon 121.135-121.8833,
//!   lat 31.0-31.3821, `shared/docs/paper-regime.md` section 6). Coverage counts all of it.
//!   0 makes it the delivery city's box.
//! * Delivery city: a `width_m x height_m` box (default 20 km x 20 km) inside the sensing box,
//!   centred at `city_centre_m` (default 31.56 km east, 26.51 km north of the box's south-west
//!   corner: lon 121.47, lat 31.24, the centre of the real orders' core). Every shop, pickup,
//!   drop-off and courier start lies in it.
//! * Streets: none by default (every cell open to every agent, octile moves), as in the
//!   authors' grid. `street_spacing_m > 0` lays a lattice of streets one cell wide every
//!   `street_spacing_m` over the whole grid, [`urbanhuro_sim::StreetLattice`]: couriers and
//!   robots move only on street cells, along the streets; blocks are entered and sensed by
//!   nobody. At 200 m, 43.75 % of the cells are streets. Every pickup, drop-off and courier
//!   start is then moved to the nearest street cell (a door is on a street).
//! * Restaurants: `restaurants` shops (default 2,250). A share `tail_share` (default 2 %) lies
//!   uniformly over the whole box (the long tail of a real day, out to the edge); the others are
//!   scattered around `hotspots` hot spots (default 40) whose centres follow a normal law around
//!   the city centre (sd `hotspot_spread_m`, default 350 m), each shop within
//!   `restaurant_spread_m` (sd, default 250 m) of its hot spot. With the real trip lengths this
//!   puts 89 % of pickups and drop-offs in the central 3.3 km x 3.5 km, as in a real
//!   one-day export of central Shanghai (`shared/docs/paper-regime.md` section 3; test
//!   `demand_is_concentrated_like_a_real_day`). Shop popularity is log-normal (sd 1), so a few
//!   shops get many orders.
//! * Orders: `orders_per_day` (default 23,000) split over hours by the real hourly profile
//!   (largest-remainder rounding, so the day total is exact), minute uniform in the hour; pickup =
//!   a shop by popularity; drop-off at a straight-line distance drawn from the real distance
//!   quantiles in a uniform direction (redrawn up to 10 times if it leaves the box, then clamped);
//!   fee and promised duration drawn from their real quantiles (piecewise-linear inverse CDFs);
//!   food is ready at creation here (the preparation time is drawn afterwards for every source
//!   without ready times, [`crate::preparation`]).
//! * Couriers: `[scenario.couriers]` ([`crate::supply::CourierSupply`]: by default the paper's
//!   authors' hourly on-duty counts, 2,192 at 11:00), shifts starting near a random shop.
//! * Robots: start cells uniform over the open cells of the whole sensing box (as the
//!   authors' robots start); the first `n` of the list form the fleet of a
//!   run with `n` robots, so smaller fleets are subsets of larger ones.

use crate::supply::{normal, CourierSupply};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use urbanhuro_sim::{Environment, Grid, OrderSpec, Scenario, StreetLattice};

/// Orders per hour 0..23 of the real one-day Ele.me export (28,194 orders).
pub const HOURLY_ORDERS: [f64; 24] = [
    148.0, 109.0, 67.0, 43.0, 22.0, 23.0, 78.0, 271.0, 712.0, 819.0, 2808.0, 7735.0, 3659.0,
    1874.0, 1321.0, 1008.0, 1109.0, 1753.0, 1729.0, 1199.0, 785.0, 431.0, 329.0, 162.0,
];

/// Straight-line pickup-to-drop-off distance quantiles (probability, metres).
const DISTANCE_Q: [(f64, f64); 8] = [
    (0.0, 50.0),
    (0.10, 242.0),
    (0.25, 486.0),
    (0.50, 916.0),
    (0.75, 1428.0),
    (0.90, 2058.0),
    (0.99, 3821.0),
    (1.0, 6000.0),
];

/// Delivery fee quantiles (probability, CNY).
const FEE_Q: [(f64, f64); 7] = [
    (0.0, 3.0),
    (0.01, 3.8),
    (0.25, 4.3),
    (0.50, 5.3),
    (0.90, 6.3),
    (0.99, 10.3),
    (1.0, 15.0),
];

/// Promised duration quantiles (probability, minutes).
const PROMISE_Q: [(f64, f64); 8] = [
    (0.0, 15.0),
    (0.10, 30.0),
    (0.25, 33.0),
    (0.50, 39.0),
    (0.75, 50.0),
    (0.90, 60.0),
    (0.99, 74.0),
    (1.0, 90.0),
];

/// Parameters of the synthetic city (`[scenario]` with `kind = "synthetic"`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SyntheticConfig {
    /// Width of the sensing box (the grid) in metres; 0: the delivery city's `width_m`.
    pub sensing_width_m: f64,
    /// Height of the sensing box in metres; 0: the delivery city's `height_m`.
    pub sensing_height_m: f64,
    /// Centre of the delivery city in the sensing box, metres east and north of its south-west
    /// corner (ignored when the sensing box is the city's box).
    pub city_centre_m: [f64; 2],
    /// Width of the delivery city in metres.
    pub width_m: f64,
    /// Height of the delivery city in metres.
    pub height_m: f64,
    /// Number of simulated days of orders and shifts.
    pub days: u32,
    /// Orders per day.
    pub orders_per_day: u32,
    /// Restaurant hot spots.
    pub hotspots: u32,
    /// Standard deviation of hot-spot centres around the city centre, metres.
    pub hotspot_spread_m: f64,
    /// Restaurants (shops).
    pub restaurants: u32,
    /// Standard deviation of a shop around its hot spot, metres.
    pub restaurant_spread_m: f64,
    /// Share of the shops placed uniformly over the whole box (the tail of a real day).
    pub tail_share: f64,
    /// Distance between parallel streets of the generated street lattice, metres (0: no
    /// streets, every cell open to every agent).
    pub street_spacing_m: f64,
}

impl Default for SyntheticConfig {
    fn default() -> Self {
        SyntheticConfig {
            sensing_width_m: 70_500.0,
            sensing_height_m: 42_200.0,
            city_centre_m: [31_560.0, 26_510.0],
            width_m: 20_000.0,
            height_m: 20_000.0,
            days: 1,
            orders_per_day: 23_000,
            hotspots: 40,
            hotspot_spread_m: 350.0,
            restaurants: 2_250,
            restaurant_spread_m: 250.0,
            tail_share: 0.02,
            street_spacing_m: 0.0,
        }
    }
}

/// A synthetic configuration that cannot generate a city.
#[derive(Debug, thiserror::Error, PartialEq)]
#[error("invalid value for `scenario.{key}`: {reason}")]
pub struct SyntheticError {
    /// Dotted key under `scenario` (`cell_m`, `synthetic.days`, ...).
    pub key: &'static str,
    /// What is wrong.
    pub reason: String,
}

/// Largest `width_m * height_m / cell_m^2`, in cells.
pub const MAX_CELLS: f64 = 1e8;
/// Largest `days` (the longest weather window, [`crate::time::MAX_MINUTE`]).
pub const MAX_DAYS: u32 = 3660;
/// Largest `days * orders_per_day` (about 1 GB of orders).
pub const MAX_ORDERS: u64 = 20_000_000;
/// Largest `restaurants`.
pub const MAX_RESTAURANTS: u32 = 1_000_000;
/// Largest `hotspots`.
pub const MAX_HOTSPOTS: u32 = 100_000;
/// Largest `couriers_at_noon` (also the limit of a synthesized fleet for a loaded scenario).
pub const MAX_COURIERS_AT_NOON: u32 = 1_000_000;

impl SyntheticConfig {
    /// Rejects values that cannot generate a city, or that would need more memory than the
    /// documented limits of this module ([`MAX_CELLS`], [`MAX_DAYS`], [`MAX_ORDERS`],
    /// [`MAX_RESTAURANTS`], [`MAX_HOTSPOTS`], [`MAX_COURIERS_AT_NOON`]); the error's key is the
    /// dotted key under `scenario` (`cell_m`, `synthetic.width_m`, ...).
    pub fn validate(&self, cell_m: f64) -> Result<(), SyntheticError> {
        let err = |key, reason: String| Err(SyntheticError { key, reason });
        if !(cell_m.is_finite() && cell_m > 0.0) {
            return err("cell_m", "must be a positive number of metres".into());
        }
        for (k, v) in [
            ("synthetic.width_m", self.width_m),
            ("synthetic.height_m", self.height_m),
            ("synthetic.hotspot_spread_m", self.hotspot_spread_m),
            ("synthetic.restaurant_spread_m", self.restaurant_spread_m),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return err(k, "must be a positive number of metres".into());
            }
        }
        for (k, v) in [
            ("synthetic.sensing_width_m", self.sensing_width_m),
            ("synthetic.sensing_height_m", self.sensing_height_m),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return err(
                    k,
                    "must be 0 (the city's box) or a positive number of metres".into(),
                );
            }
        }
        let (bw, bh) = self.sensing_box();
        if bw < self.width_m || bh < self.height_m {
            return err(
                if bw < self.width_m {
                    "synthetic.width_m"
                } else {
                    "synthetic.height_m"
                },
                format!(
                    "the delivery city ({} m x {} m) does not fit in the sensing box ({bw} m x {bh} m; `synthetic.sensing_width_m`, `sensing_height_m`)",
                    self.width_m, self.height_m
                ),
            );
        }
        let cells = (bw / cell_m).ceil() * (bh / cell_m).ceil();
        if cells.is_nan() || cells > MAX_CELLS {
            return err(
                if self.sensing_width_m > 0.0 {
                    "synthetic.sensing_width_m"
                } else {
                    "synthetic.width_m"
                },
                format!("the grid would have {cells:.0} cells, more than {MAX_CELLS:e}"),
            );
        }
        let [cx, cy] = self.city_centre_m;
        let fits = |c: f64, half: f64, side: f64| {
            c.is_finite() && c - half >= -1e-9 && c + half <= side + 1e-9
        };
        if self.is_boxed()
            && !(fits(cx, self.width_m / 2.0, bw) && fits(cy, self.height_m / 2.0, bh))
        {
            return err(
                "synthetic.city_centre_m",
                format!(
                    "a {} m x {} m city centred at [{cx}, {cy}] does not fit in the {bw} m x {bh} m sensing box",
                    self.width_m, self.height_m
                ),
            );
        }
        for (k, v, lo, hi) in [
            ("synthetic.days", self.days, 1, MAX_DAYS),
            ("synthetic.hotspots", self.hotspots, 1, MAX_HOTSPOTS),
            (
                "synthetic.restaurants",
                self.restaurants,
                1,
                MAX_RESTAURANTS,
            ),
        ] {
            if !(lo..=hi).contains(&v) {
                return err(k, format!("must be in {lo}..={hi}, got {v}"));
            }
        }
        if self.street_spacing_m != 0.0 {
            let cells = self.street_spacing_m / cell_m;
            let side = (self.width_m / cell_m).min(self.height_m / cell_m);
            if !(cells.is_finite() && cells.round() >= 2.0 && cells <= side) {
                return err(
                    "synthetic.street_spacing_m",
                    format!(
                        "must be 0 (no streets) or between 2 cells ({} m) and the box's side",
                        2.0 * cell_m
                    ),
                );
            }
        }
        if !(self.tail_share.is_finite() && (0.0..=1.0).contains(&self.tail_share)) {
            return err("synthetic.tail_share", "must be a share in [0, 1]".into());
        }
        let orders = u64::from(self.days) * u64::from(self.orders_per_day);
        if orders > MAX_ORDERS {
            return err(
                "synthetic.orders_per_day",
                format!("days x orders_per_day = {orders}, more than {MAX_ORDERS}"),
            );
        }
        Ok(())
    }

    /// Whether the sensing box is larger than the delivery city (else they are one box).
    fn is_boxed(&self) -> bool {
        (self.sensing_width_m > 0.0 && self.sensing_width_m != self.width_m)
            || (self.sensing_height_m > 0.0 && self.sensing_height_m != self.height_m)
    }

    /// Width and height of the sensing box (the grid), metres.
    pub fn sensing_box(&self) -> (f64, f64) {
        let or = |v: f64, city: f64| if v > 0.0 { v } else { city };
        (
            or(self.sensing_width_m, self.width_m),
            or(self.sensing_height_m, self.height_m),
        )
    }

    /// South-west corner of the delivery city in the sensing box, metres.
    pub fn city_origin(&self) -> (f64, f64) {
        if self.is_boxed() {
            let [cx, cy] = self.city_centre_m;
            (cx - self.width_m / 2.0, cy - self.height_m / 2.0)
        } else {
            (0.0, 0.0)
        }
    }
}

/// Logical random streams, so that changing one part never shifts another.
#[derive(Clone, Copy)]
enum Stream {
    Restaurants = 1,
    Orders = 2,
    // 3 is the courier stream, [`crate::supply::COURIER_STREAM`].
    Robots = 4,
}

fn rng(seed: u64, s: Stream) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(s as u64);
    r
}

/// Piecewise-linear inverse CDF through `(p, value)` knots.
fn quantile(q: &[(f64, f64)], u: f64) -> f64 {
    for w in q.windows(2) {
        let ((p0, v0), (p1, v1)) = (w[0], w[1]);
        if u <= p1 {
            return v0 + (v1 - v0) * (u - p0) / (p1 - p0);
        }
    }
    q[q.len() - 1].1
}

/// Splits `total` over weights with largest-remainder rounding (exact total).
fn apportion(total: u32, w: &[f64]) -> Vec<u32> {
    let s: f64 = w.iter().sum();
    let raw: Vec<f64> = w.iter().map(|x| x / s * total as f64).collect();
    let mut n: Vec<u32> = raw.iter().map(|x| x.floor() as u32).collect();
    let mut left = total - n.iter().sum::<u32>();
    let mut idx: Vec<usize> = (0..w.len()).collect();
    idx.sort_by(|&a, &b| {
        (raw[b] - raw[b].floor())
            .total_cmp(&(raw[a] - raw[a].floor()))
            .then(a.cmp(&b))
    });
    for &i in &idx {
        if left == 0 {
            break;
        }
        n[i] += 1;
        left -= 1;
    }
    n
}

/// Generates the synthetic city with `rvs` robot start cells and couriers from `supply`.
pub fn generate(
    cfg: &SyntheticConfig,
    supply: &CourierSupply,
    cell_m: f64,
    seed: u64,
    rvs: usize,
) -> Result<Scenario, SyntheticError> {
    cfg.validate(cell_m)?;
    let (bw, bh) = cfg.sensing_box();
    let mut grid = Grid::covering(bw, bh, cell_m);
    if cfg.street_spacing_m > 0.0 {
        grid.streets = Some(StreetLattice {
            spacing: (cfg.street_spacing_m / cell_m).round() as u32,
        });
    }
    // Shops and orders are drawn in the city's frame, `[0, w) x [0, h)`, then moved to the
    // city's place in the sensing box.
    let (w, h) = (cfg.width_m, cfg.height_m);
    let (ox, oy) = cfg.city_origin();
    let clamp = |x: f64, y: f64| (x.clamp(0.0, w - 1e-6), y.clamp(0.0, h - 1e-6));
    // The street cell nearest to a point of the city (the point's own cell without streets).
    let cell_at = |x: f64, y: f64| {
        let (x, y) = clamp(x, y);
        let (x, y) = ((x + ox).min(bw - 1e-6), (y + oy).min(bh - 1e-6));
        grid.nearest_street(
            grid.cell_of_point(x, y)
                .expect("clamped point lies inside the box"),
        )
    };

    // Restaurants around hot spots.
    let mut r = rng(seed, Stream::Restaurants);
    let spots: Vec<(f64, f64)> = (0..cfg.hotspots)
        .map(|_| {
            clamp(
                w / 2.0 + normal(&mut r) * cfg.hotspot_spread_m,
                h / 2.0 + normal(&mut r) * cfg.hotspot_spread_m,
            )
        })
        .collect();
    let mut shops = Vec::with_capacity(cfg.restaurants as usize);
    let mut cum = Vec::with_capacity(cfg.restaurants as usize);
    let mut acc = 0.0;
    for _ in 0..cfg.restaurants {
        if r.random::<f64>() < cfg.tail_share {
            shops.push(clamp(r.random::<f64>() * w, r.random::<f64>() * h));
        } else {
            let (sx, sy) = spots[r.random_range(0..spots.len())];
            shops.push(clamp(
                sx + normal(&mut r) * cfg.restaurant_spread_m,
                sy + normal(&mut r) * cfg.restaurant_spread_m,
            ));
        }
        acc += normal(&mut r).exp();
        cum.push(acc);
    }
    let pick_shop = |r: &mut ChaCha8Rng| {
        let u = r.random::<f64>() * acc;
        cum.partition_point(|&c| c < u).min(shops.len() - 1)
    };

    // Orders.
    let mut r = rng(seed, Stream::Orders);
    let per_hour = apportion(cfg.orders_per_day, &HOURLY_ORDERS);
    let mut orders =
        Vec::with_capacity((u64::from(cfg.orders_per_day) * u64::from(cfg.days)) as usize);
    for day in 0..cfg.days {
        for (hour, &n) in per_hour.iter().enumerate() {
            for _ in 0..n {
                let created = day * 1440 + hour as u32 * 60 + r.random_range(0..60);
                let (px, py) = shops[pick_shop(&mut r)];
                let dist = quantile(&DISTANCE_Q, r.random());
                let mut drop = None;
                for _ in 0..10 {
                    let a = r.random::<f64>() * std::f64::consts::TAU;
                    let (dx, dy) = (px + dist * a.cos(), py + dist * a.sin());
                    if dx >= 0.0 && dy >= 0.0 && dx < w && dy < h {
                        drop = Some((dx, dy));
                        break;
                    }
                }
                let (dx, dy) = drop.unwrap_or_else(|| clamp(px + dist, py));
                let fee = (quantile(&FEE_Q, r.random()) * 100.0).round() / 100.0;
                let promise = quantile(&PROMISE_Q, r.random()).round() as u32;
                orders.push(OrderSpec {
                    id: 0,
                    created,
                    pickup: cell_at(px, py),
                    dropoff: cell_at(dx, dy),
                    deadline: created + promise,
                    fee,
                    ready: created,
                });
            }
        }
    }
    orders.sort_by_key(|o| o.created);
    for (i, o) in orders.iter_mut().enumerate() {
        o.id = i as u64;
    }

    // Courier shifts near the shops.
    let peak = per_hour.iter().copied().max().unwrap_or(0);
    let shop_cells: Vec<urbanhuro_sim::CellId> =
        shops.iter().map(|&(x, y)| cell_at(x, y)).collect();
    let couriers = supply.shifts(&grid, &shop_cells, peak, cfg.days, seed);

    // Robots.
    let mut r = rng(seed, Stream::Robots);
    // Uniform over the open cells of the sensing box: redrawn until one is (about 2.3 draws
    // at 200 m street spacing).
    let rv_starts = (0..rvs)
        .map(|_| loop {
            let c = r.random_range(0..grid.len() as u32);
            if grid.rv_accessible(c) {
                break c;
            }
        })
        .collect();

    Ok(Scenario {
        name: format!("synthetic-shanghai(seed={seed})"),
        grid,
        orders,
        couriers,
        rv_starts,
        environment: Environment::default(),
        mdrp: None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 5 km city that is its own sensing box.
    fn small() -> SyntheticConfig {
        SyntheticConfig {
            sensing_width_m: 0.0,
            sensing_height_m: 0.0,
            width_m: 5_000.0,
            height_m: 5_000.0,
            orders_per_day: 2_000,
            restaurants: 100,
            hotspots: 5,
            hotspot_spread_m: 350.0,
            ..Default::default()
        }
    }

    fn supply() -> CourierSupply {
        CourierSupply {
            couriers_at_noon: Some(200),
            ..Default::default()
        }
    }

    fn gen(
        cfg: &SyntheticConfig,
        cell_m: f64,
        seed: u64,
        rvs: usize,
    ) -> Result<Scenario, SyntheticError> {
        generate(cfg, &supply(), cell_m, seed, rvs)
    }

    #[test]
    fn demand_is_concentrated_like_a_real_day() {
        // paper-regime.md section 3: 90 % of pickups and drop-offs of a real day in a central
        // 3.3 km x 3.5 km, a tail out to the edge of the box.
        let cfg = SyntheticConfig::default();
        let s = gen(&cfg, 50.0, 3, 0).unwrap();
        let [cx, cy] = cfg.city_centre_m;
        let mut inside = 0usize;
        let mut far = 0usize;
        for o in &s.orders {
            for c in [o.pickup, o.dropoff] {
                let (x, y) = s.grid.centre(c);
                if (x - cx).abs() <= 1_650.0 && (y - cy).abs() <= 1_750.0 {
                    inside += 1;
                }
                if (x - cx).abs().max((y - cy).abs()) > 6_000.0 {
                    far += 1;
                }
            }
        }
        let share = inside as f64 / (2 * s.orders.len()) as f64;
        assert!((0.87..=0.93).contains(&share), "core share {share}");
        assert!(far > 100, "{far} points more than 6 km out");
    }

    #[test]
    fn the_city_lies_in_the_sensing_box_and_robots_spread_over_it() {
        let cfg = SyntheticConfig {
            orders_per_day: 2_000,
            ..Default::default()
        };
        let s = gen(&cfg, 50.0, 4, 2_000).unwrap();
        let g = &s.grid;
        assert_eq!((g.width, g.height), (1_410, 844));
        assert_eq!(g.cells_open_to_any() as usize, g.len());
        let (ox, oy) = cfg.city_origin();
        let near_city = |c, m: f64| {
            let (x, y) = g.centre(c);
            (ox - m..ox + cfg.width_m + m).contains(&x)
                && (oy - m..oy + cfg.height_m + m).contains(&y)
        };
        let in_city = |c| near_city(c, 0.0);
        assert!(s
            .orders
            .iter()
            .all(|o| in_city(o.pickup) && in_city(o.dropoff)));
        // A courier starts within a normal 300 m (sd) of a shop.
        assert!(s.couriers.iter().all(|c| near_city(c.start, 2_000.0)));
        // Robots uniform over the box: the city holds 400 / 2,975 = 13.4 % of its area.
        let share = s.rv_starts.iter().filter(|&&c| in_city(c)).count() as f64 / 2_000.0;
        assert!((0.11..0.16).contains(&share), "{share}");
        s.validate(2_000).unwrap();
        let off = SyntheticConfig {
            city_centre_m: [5_000.0, 20_000.0],
            ..cfg
        };
        assert_eq!(
            off.validate(50.0).unwrap_err().key,
            "synthetic.city_centre_m"
        );
    }

    #[test]
    fn everything_lies_on_the_streets() {
        let streets = SyntheticConfig {
            street_spacing_m: 200.0,
            ..small()
        };
        let s = gen(&streets, 50.0, 5, 50).unwrap();
        let g = &s.grid;
        assert_eq!(g.streets, Some(StreetLattice { spacing: 4 }));
        assert!(s
            .orders
            .iter()
            .all(|o| g.on_street(o.pickup) && g.on_street(o.dropoff)));
        assert!(s.couriers.iter().all(|c| g.on_street(c.start)));
        assert!(s.rv_starts.iter().all(|&c| g.rv_accessible(c)));
        s.validate(50).unwrap();
        let open = g.cells_open_to_any() as f64 / g.len() as f64;
        assert!((0.43..0.45).contains(&open), "{open}");
        let flat = gen(&small(), 50.0, 5, 50).unwrap();
        assert_eq!(flat.grid.streets, None);
        assert_eq!(flat.grid.cells_open_to_any() as usize, flat.grid.len());
        for bad in [50.0, -1.0, f64::NAN, 1e6] {
            let cfg = SyntheticConfig {
                street_spacing_m: bad,
                ..streets.clone()
            };
            assert_eq!(
                gen(&cfg, 50.0, 1, 1).unwrap_err().key,
                "synthetic.street_spacing_m"
            );
        }
    }

    #[test]
    fn same_seed_same_city_other_seed_other_city() {
        let a = gen(&small(), 50.0, 7, 10).unwrap();
        let b = gen(&small(), 50.0, 7, 10).unwrap();
        let c = gen(&small(), 50.0, 8, 10).unwrap();
        assert_eq!(a, b);
        assert_ne!(a.orders, c.orders);
    }

    #[test]
    fn exact_daily_total_and_valid_scenario() {
        let s = gen(&small(), 50.0, 1, 10).unwrap();
        assert_eq!(s.orders.len(), 2_000);
        s.validate(10).unwrap();
        // The noon hour is the busiest.
        let noon = s.orders.iter().filter(|o| o.created / 60 == 11).count();
        let four = s.orders.iter().filter(|o| o.created / 60 == 4).count();
        assert!(noon > 10 * four);
    }

    #[test]
    fn noon_supply_matches_target() {
        let s = gen(&small(), 50.0, 1, 0).unwrap();
        let probe = 11 * 60 + 30;
        let on = s
            .couriers
            .iter()
            .filter(|c| c.on <= probe && probe < c.off)
            .count();
        assert_eq!(on, 200, "couriers on duty at 11:30");
    }

    #[test]
    fn smaller_fleet_is_a_prefix() {
        let a = gen(&small(), 50.0, 3, 5).unwrap();
        let b = gen(&small(), 50.0, 3, 9).unwrap();
        assert_eq!(a.rv_starts[..], b.rv_starts[..5]);
    }

    #[test]
    fn distances_follow_the_real_median() {
        let s = gen(&SyntheticConfig::default(), 50.0, 2, 0).unwrap();
        let mut d: Vec<f64> = s
            .orders
            .iter()
            .map(|o| s.grid.euclid_m(o.pickup, o.dropoff))
            .collect();
        d.sort_by(f64::total_cmp);
        let med = d[d.len() / 2];
        assert!((800.0..1050.0).contains(&med), "median distance {med} m");
    }

    #[test]
    fn bad_values_name_the_key() {
        let bad = SyntheticConfig {
            width_m: -1.0,
            ..Default::default()
        };
        assert_eq!(gen(&bad, 50.0, 1, 1).unwrap_err().key, "synthetic.width_m");
        assert_eq!(
            gen(&SyntheticConfig::default(), 0.0, 1, 1).unwrap_err().key,
            "cell_m"
        );
    }

    #[test]
    fn sizes_beyond_the_limits_name_the_key() {
        // Each would allocate gigabytes (or overflow `days * orders_per_day` in u32) if accepted.
        let cases: [(SyntheticConfig, &str); 7] = [
            (SyntheticConfig { days: 0, ..small() }, "synthetic.days"),
            (
                SyntheticConfig {
                    days: MAX_DAYS + 1,
                    ..small()
                },
                "synthetic.days",
            ),
            (
                SyntheticConfig {
                    days: 2,
                    orders_per_day: 2_147_483_648,
                    ..small()
                },
                "synthetic.orders_per_day",
            ),
            (
                SyntheticConfig {
                    restaurants: u32::MAX,
                    ..small()
                },
                "synthetic.restaurants",
            ),
            (
                SyntheticConfig {
                    hotspots: u32::MAX,
                    ..small()
                },
                "synthetic.hotspots",
            ),
            (
                SyntheticConfig {
                    tail_share: 1.5,
                    ..small()
                },
                "synthetic.tail_share",
            ),
            (
                SyntheticConfig {
                    sensing_width_m: 1e9,
                    ..small()
                },
                "synthetic.sensing_width_m",
            ),
        ];
        for (cfg, key) in cases {
            let e = gen(&cfg, 50.0, 1, 1).unwrap_err();
            assert_eq!(e.key, key, "{e}");
            assert!(e.to_string().contains(&format!("`scenario.{key}`")), "{e}");
        }
        let at_limit = SyntheticConfig {
            days: 1,
            orders_per_day: 10,
            ..small()
        };
        assert!(at_limit.validate(50.0).is_ok());
    }
}
