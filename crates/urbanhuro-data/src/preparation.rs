//! Food preparation (`[scenario.preparation]`): the minute an order's food is ready
//! (`OrderSpec::ready`; a courier or robot that reaches the pickup earlier waits). Model-spec
//! section 3 leaves it open and the paper's data has none, but real restaurants take time
//! (`shared/docs/paper-regime.md` section 5).
//!
//! * `mode = "auto"` (default): ready times from the data where the source has them (MDRPLIB;
//!   a CSV with a `ready` column), drawn otherwise (the synthetic city, Ele.me exports, a CSV
//!   without the column); `"drawn"`: always drawn; `"none"`: food ready at creation.
//! * Drawn preparation: a piecewise-linear inverse CDF through `quantiles_min` (`[p, minutes]`
//!   knots, `p` from 0 to 1, minutes non-decreasing). The default knots are the quantiles of
//!   `ready_time - placement_time` over all 104,200 orders of the Grubhub MDRPLIB instances:
//!   p1 1, p5 2, p10 5, p25 10, p50 17, p75 26, p90 35, p95 40, p99 62 minutes (p10-p90 as quoted
//!   in paper-regime.md, the tails measured on the same files), with 0 at p0 and 90 at p100 (the
//!   largest there is 147; the end is cut at the benchmark's maximum click-to-door).
//! * `fit_promise = true` (default): a platform promises what it can meet, so a drawn
//!   preparation is capped at the promised duration minus `reach_min` (default 17: minutes kept
//!   for a courier to reach the shop), the direct trip (the couriers' route at
//!   `sim.courier_speed_m_per_min`: the road graph's when roads are loaded, else octile cells)
//!   and the two service times; never below 0. The number of
//!   orders capped is reported. `false` keeps the draw as it is. `reach_min` is one of the two
//!   parameters the default city was calibrated with, beside `sim.courier_speed_m_per_min`
//!   (FastD at 1,000 robots on the default box at 300 m/min, evaluation seeds 101-110: 16.5
//!   overdue orders per hour with 15, 13.7 with 17, 11.4 with 20; docs/city.md's calibration
//!   table).
//! * Random stream [`PREPARATION_STREAM`] of the seed, one draw per order in order index: the
//!   same seed gives the same ready times, and changing another part of the scenario never
//!   shifts them.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use urbanhuro_sim::{Grid, OrderSpec};

/// Random stream of the drawn preparation times.
pub const PREPARATION_STREAM: u64 = 5;

/// Whether ready times come from the data, are drawn, or are the creation minute.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PreparationMode {
    /// From the data where the source has them, drawn otherwise.
    Auto,
    /// Always drawn.
    Drawn,
    /// Food ready at creation.
    None,
}

/// `[scenario.preparation]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Preparation {
    /// Where ready times come from.
    pub mode: PreparationMode,
    /// `[p, minutes]` knots of the preparation time's inverse CDF.
    pub quantiles_min: Vec<[f64; 2]>,
    /// Cap a drawn preparation so that the promise stays reachable (see the module doc).
    pub fit_promise: bool,
    /// Minutes of the promise the cap keeps for a courier to reach the shop.
    pub reach_min: f64,
}

/// The MDRPLIB preparation quantiles (see the module doc).
pub const MDRPLIB_QUANTILES: [[f64; 2]; 11] = [
    [0.0, 0.0],
    [0.01, 1.0],
    [0.05, 2.0],
    [0.10, 5.0],
    [0.25, 10.0],
    [0.50, 17.0],
    [0.75, 26.0],
    [0.90, 35.0],
    [0.95, 40.0],
    [0.99, 62.0],
    [1.0, 90.0],
];

impl Default for Preparation {
    fn default() -> Self {
        Preparation {
            mode: PreparationMode::Auto,
            quantiles_min: MDRPLIB_QUANTILES.to_vec(),
            fit_promise: true,
            reach_min: 17.0,
        }
    }
}

/// A `[scenario.preparation]` value that cannot be used.
#[derive(Debug, thiserror::Error, PartialEq)]
#[error("invalid value for `{key}`: {reason}")]
pub struct PreparationError {
    /// Dotted key, e.g. `scenario.preparation.quantiles_min`.
    pub key: &'static str,
    /// What is wrong.
    pub reason: String,
}

/// What drawing did to a scenario's orders.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PreparationStats {
    /// Orders given a drawn ready time.
    pub drawn: usize,
    /// Of those, capped to keep the promise reachable.
    pub capped: usize,
    /// Mean drawn preparation, minutes (after the cap).
    pub mean_min: f64,
}

impl Preparation {
    /// Rejects knots that are not an inverse CDF: fewer than two, `p` not rising from 0 to 1,
    /// minutes not finite, negative or falling.
    pub fn validate(&self) -> Result<(), PreparationError> {
        let q = &self.quantiles_min;
        let bad = |reason: String| {
            Err(PreparationError {
                key: "scenario.preparation.quantiles_min",
                reason,
            })
        };
        if q.len() < 2 {
            return bad(format!(
                "needs at least two [p, minutes] knots, got {}",
                q.len()
            ));
        }
        if !(self.reach_min.is_finite() && self.reach_min >= 0.0) {
            return Err(PreparationError {
                key: "scenario.preparation.reach_min",
                reason: format!("{} is not a number of minutes >= 0", self.reach_min),
            });
        }
        for (i, [p, m]) in q.iter().enumerate() {
            if !(p.is_finite() && (0.0..=1.0).contains(p)) {
                return bad(format!("knot {i}: p = {p} is not in [0, 1]"));
            }
            if !(m.is_finite() && *m >= 0.0) {
                return bad(format!("knot {i}: {m} is not a number of minutes >= 0"));
            }
        }
        if q[0][0] != 0.0 || q[q.len() - 1][0] != 1.0 {
            return bad("the first knot's p must be 0 and the last one's 1".into());
        }
        for (i, w) in q.windows(2).enumerate() {
            if w[1][0] <= w[0][0] || w[1][1] < w[0][1] {
                return bad(format!(
                    "knot {}: p must rise and minutes must not fall",
                    i + 1
                ));
            }
        }
        Ok(())
    }

    /// The preparation minutes at probability `u` (piecewise-linear inverse CDF).
    pub fn minutes_at(&self, u: f64) -> f64 {
        let q = &self.quantiles_min;
        for w in q.windows(2) {
            let ([p0, v0], [p1, v1]) = (w[0], w[1]);
            if u <= p1 {
                return v0 + (v1 - v0) * (u - p0) / (p1 - p0);
            }
        }
        q[q.len() - 1][1]
    }

    /// Whether a source with (`true`) or without ready times of its own gets drawn ones.
    pub fn draws_for(&self, source_has_ready: bool) -> bool {
        match self.mode {
            PreparationMode::Auto => !source_has_ready,
            PreparationMode::Drawn => true,
            PreparationMode::None => false,
        }
    }

    /// Draws every order's ready time (see the module doc). `courier_m_per_min` and the service
    /// minutes are the `[sim]` values the promise cap uses.
    pub fn draw(
        &self,
        orders: &mut [OrderSpec],
        grid: &Grid,
        courier_m_per_min: f64,
        service_min: f64,
        seed: u64,
    ) -> PreparationStats {
        let mut r = ChaCha8Rng::seed_from_u64(seed);
        r.set_stream(PREPARATION_STREAM);
        let mut st = PreparationStats::default();
        let mut sum = 0.0;
        for o in orders.iter_mut() {
            let mut prep = self.minutes_at(r.random::<f64>()).round();
            if self.fit_promise {
                // The couriers' own route: the road graph's when one is loaded.
                let cells = grid
                    .courier_cost(o.pickup, o.dropoff, courier_m_per_min)
                    .unwrap_or_else(|| grid.octile(o.pickup, o.dropoff));
                let trip = cells * grid.cell_m / courier_m_per_min;
                let room = (f64::from(o.deadline.saturating_sub(o.created))
                    - trip
                    - service_min
                    - self.reach_min)
                    .floor()
                    .max(0.0);
                if prep > room {
                    prep = room;
                    st.capped += 1;
                }
            }
            o.ready = o.created.saturating_add(prep as u32);
            st.drawn += 1;
            sum += prep;
        }
        if st.drawn > 0 {
            st.mean_min = sum / st.drawn as f64;
        }
        st
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn orders(n: usize) -> Vec<OrderSpec> {
        (0..n)
            .map(|i| OrderSpec {
                id: i as u64,
                created: 100,
                pickup: 0,
                dropoff: 99,
                deadline: 140,
                fee: 5.0,
                ready: 100,
            })
            .collect()
    }

    #[test]
    fn default_draws_follow_the_mdrplib_median_and_keep_the_promise_reachable() {
        let grid = Grid::open(100, 1, 50.0);
        let p = Preparation {
            fit_promise: false,
            ..Default::default()
        };
        let mut o = orders(4000);
        let st = p.draw(&mut o, &grid, 300.0, 4.0, 1);
        let mut prep: Vec<u32> = o.iter().map(|o| o.ready - o.created).collect();
        prep.sort();
        assert!((15..=19).contains(&prep[2000]), "median {}", prep[2000]);
        assert_eq!(st.capped, 0);
        // 99 cells = 4,950 m at 300 m/min: 16.5 min of trip and 4 of service in a 40-minute
        // promise leave 19 minutes for the kitchen.
        let fit = Preparation {
            reach_min: 0.0,
            ..Default::default()
        };
        let mut o = orders(4000);
        let st = fit.draw(&mut o, &grid, 300.0, 4.0, 1);
        assert!(o.iter().all(|o| o.ready - o.created <= 19));
        assert!(st.capped > 1000 && st.capped < 3000, "{st:?}");
        let mut again = orders(4000);
        fit.draw(&mut again, &grid, 300.0, 4.0, 1);
        assert_eq!(o, again, "same seed, same ready times");
    }

    #[test]
    fn modes_choose_data_or_draws() {
        let p = Preparation::default();
        assert!(p.draws_for(false) && !p.draws_for(true));
        let d = Preparation {
            mode: PreparationMode::Drawn,
            ..Default::default()
        };
        assert!(d.draws_for(true));
        let n = Preparation {
            mode: PreparationMode::None,
            ..Default::default()
        };
        assert!(!n.draws_for(false));
        let m: Preparation = toml::from_str("mode = \"none\"").unwrap();
        assert_eq!(m.mode, PreparationMode::None);
        assert!(toml::from_str::<Preparation>("mode = \"sometimes\"").is_err());
    }

    #[test]
    fn bad_knots_are_rejected() {
        for q in [
            vec![[0.0, 1.0]],
            vec![[0.0, f64::NAN], [1.0, 5.0]],
            vec![[0.0, 1.0], [1.0, -5.0]],
            vec![[0.1, 1.0], [1.0, 5.0]],
            vec![[0.0, 6.0], [0.5, 5.0], [1.0, 9.0]],
            vec![[0.0, 1.0], [f64::NAN, 3.0], [1.0, 5.0]],
        ] {
            let p = Preparation {
                quantiles_min: q.clone(),
                ..Default::default()
            };
            let e = p.validate().unwrap_err();
            assert!(
                e.to_string().contains("scenario.preparation.quantiles_min"),
                "{q:?}: {e}"
            );
        }
        Preparation::default().validate().unwrap();
    }
}
