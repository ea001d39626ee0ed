//! Courier supply by hour (paper Sec. IV-A.1, "around 2,200 active couriers at noon"): the
//! `[scenario.couriers]` section shared by every source that has no courier file (the synthetic
//! city, Ele.me exports, CSV orders without a couriers file).
//!
//! * `on_duty_by_hour`: 24 numbers, couriers on duty in each hour of the day. The default is the
//!   hourly count of the paper's authors' own simulation (their public result files, quoted in
//!   `shared/docs/paper-regime.md` section 2: 118 at 0:00, 2,192 at 11:00, 1,764 at 12:00, ...).
//! * `couriers_at_noon`: when set, the list is scaled so that its peak equals this number.
//! * `orders_per_courier_at_peak`: when set (and `couriers_at_noon` is not), the peak is the
//!   busiest hour's orders divided by it (for a loaded day of another size).
//!
//! Shifts ([`synthesize_shifts`]): at each hour of each day, the shifts on duty at the half hour
//! are brought to the hour's target: missing shifts start at a minute uniform in the hour's first
//! half, with a length uniform in 4-9 h; when more are on duty than the target (after a peak), the
//! longest-running ones end at the top of the hour. So the number on duty at every half hour
//! equals the target exactly, down as well as up. Shifts start near a cell drawn uniformly from
//! a list (the shops, or the pickups of a loaded day), with a normal offset of sd 300 m per axis.

use crate::synthetic::MAX_COURIERS_AT_NOON;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use urbanhuro_sim::{CellId, CourierSpec, Grid};

/// Couriers on duty by hour 0..23 in the paper's authors' simulation (paper-regime.md section 2).
pub const AUTHORS_ON_DUTY: [f64; 24] = [
    118.0, 65.0, 48.0, 15.0, 23.0, 17.0, 55.0, 211.0, 441.0, 622.0, 1547.0, 2192.0, 1764.0, 1233.0,
    837.0, 750.0, 829.0, 1104.0, 1091.0, 834.0, 589.0, 354.0, 236.0, 130.0,
];

/// Random stream of the courier shifts (the synthetic city's courier stream).
pub const COURIER_STREAM: u64 = 3;

/// `[scenario.couriers]`: couriers on duty by hour.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CourierSupply {
    /// Couriers on duty in each hour 0..23 (24 numbers >= 0).
    pub on_duty_by_hour: Vec<f64>,
    /// Scale the list so that its peak is this many couriers.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub couriers_at_noon: Option<u32>,
    /// Size the peak from the busiest hour's orders instead (orders per courier in that hour).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub orders_per_courier_at_peak: Option<f64>,
}

impl Default for CourierSupply {
    fn default() -> Self {
        CourierSupply {
            on_duty_by_hour: AUTHORS_ON_DUTY.to_vec(),
            couriers_at_noon: None,
            orders_per_courier_at_peak: None,
        }
    }
}

/// A `[scenario.couriers]` value that cannot be used: the dotted key and why.
#[derive(Debug, thiserror::Error, PartialEq)]
#[error("invalid value for `{key}`: {reason}")]
pub struct SupplyError {
    /// Dotted key, e.g. `scenario.couriers.on_duty_by_hour`.
    pub key: &'static str,
    /// What is wrong.
    pub reason: String,
}

impl CourierSupply {
    /// Rejects a list of the wrong length, negative or non-finite counts and impossible scales.
    pub fn validate(&self) -> Result<(), SupplyError> {
        let err = |key, reason: String| Err(SupplyError { key, reason });
        const KEY: &str = "scenario.couriers.on_duty_by_hour";
        if self.on_duty_by_hour.len() != 24 {
            return err(
                KEY,
                format!(
                    "must hold 24 numbers (hours 0-23), got {}",
                    self.on_duty_by_hour.len()
                ),
            );
        }
        if let Some((h, v)) = self
            .on_duty_by_hour
            .iter()
            .enumerate()
            .find(|(_, v)| !(v.is_finite() && **v >= 0.0))
        {
            return err(KEY, format!("hour {h}: {v} is not a count >= 0"));
        }
        let peak = self.peak_of_list();
        if peak > f64::from(MAX_COURIERS_AT_NOON) {
            return err(KEY, format!("more than {MAX_COURIERS_AT_NOON} couriers"));
        }
        if let Some(n) = self.couriers_at_noon {
            if n > MAX_COURIERS_AT_NOON {
                return err(
                    "scenario.couriers.couriers_at_noon",
                    format!("must be at most {MAX_COURIERS_AT_NOON}"),
                );
            }
            if n > 0 && peak <= 0.0 {
                return err(
                    "scenario.couriers.couriers_at_noon",
                    "cannot scale an all-zero on_duty_by_hour".into(),
                );
            }
        }
        if let Some(p) = self.orders_per_courier_at_peak {
            if !(0.1..=1e6).contains(&p) {
                return err(
                    "scenario.couriers.orders_per_courier_at_peak",
                    "must be in [0.1, 10^6]".into(),
                );
            }
        }
        Ok(())
    }

    fn peak_of_list(&self) -> f64 {
        self.on_duty_by_hour.iter().copied().fold(0.0, f64::max)
    }

    /// The target on duty in each hour 0..23 for a day whose busiest hour has `peak_orders`
    /// orders (see the module doc), rounded to whole couriers.
    pub fn targets(&self, peak_orders: u32) -> [u32; 24] {
        let peak = self.peak_of_list();
        let want = match (self.couriers_at_noon, self.orders_per_courier_at_peak) {
            (Some(n), _) => Some(f64::from(n)),
            (None, Some(per)) => Some((f64::from(peak_orders) / per).ceil().max(1.0)),
            (None, None) => None,
        };
        let scale = match want {
            Some(w) if peak > 0.0 => w / peak,
            _ => 1.0,
        };
        let mut out = [0u32; 24];
        for (o, v) in out.iter_mut().zip(&self.on_duty_by_hour) {
            *o = (v * scale)
                .round()
                .clamp(0.0, f64::from(MAX_COURIERS_AT_NOON)) as u32;
        }
        out
    }

    /// Shifts for a scenario on `grid` spanning `days` days whose busiest hour has
    /// `peak_orders` orders; each starts near a cell drawn from `near` (the grid's centre when
    /// empty). Random stream [`COURIER_STREAM`] of `seed`.
    pub fn shifts(
        &self,
        grid: &Grid,
        near: &[CellId],
        peak_orders: u32,
        days: u32,
        seed: u64,
    ) -> Vec<CourierSpec> {
        let mut r = ChaCha8Rng::seed_from_u64(seed);
        r.set_stream(COURIER_STREAM);
        let centre = grid
            .cell(grid.width as i32 / 2, grid.height as i32 / 2)
            .unwrap_or(0);
        synthesize_shifts(&self.targets(peak_orders), days, &mut r, |r| {
            let Some(&c) = near.get(r.random_range(0..near.len().max(1))) else {
                return centre;
            };
            near_cell(grid, c, 300.0, r)
        })
    }
}

/// A cell near `c`: a normal offset of sd `sd_m` metres per axis, clamped to the grid, moved to
/// the nearest street on a street lattice.
pub fn near_cell(grid: &Grid, c: CellId, sd_m: f64, r: &mut ChaCha8Rng) -> CellId {
    let (x, y) = grid.xy(c);
    let dx = (normal(r) * sd_m / grid.cell_m).round() as i32;
    let dy = (normal(r) * sd_m / grid.cell_m).round() as i32;
    let cx = x
        .saturating_add(dx)
        .clamp(0, (grid.width as i32 - 1).max(0));
    let cy = y
        .saturating_add(dy)
        .clamp(0, (grid.height as i32 - 1).max(0));
    grid.nearest_street(grid.cell(cx, cy).unwrap_or(c))
}

/// A standard normal draw (Box-Muller: two lines, no crate needed).
pub fn normal(r: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = r.random::<f64>().max(1e-300);
    let u2: f64 = r.random();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// Shifts whose number on duty at every half hour equals `target[hour % 24]` over `days` days
/// (see the module doc); `start` draws each shift's start cell. Ids are 0, 1, 2, ... in creation
/// order.
pub fn synthesize_shifts(
    target: &[u32; 24],
    days: u32,
    r: &mut ChaCha8Rng,
    mut start: impl FnMut(&mut ChaCha8Rng) -> CellId,
) -> Vec<CourierSpec> {
    let mut couriers: Vec<CourierSpec> = Vec::new();
    // Indices of the shifts on duty, in start order (oldest first).
    let mut on_duty: Vec<usize> = Vec::new();
    // Hours whose shifts end within u32 minutes (a longer span cannot be simulated anyway).
    let hours = days.saturating_mul(24).min((u32::MAX - 600) / 60);
    for hour in 0..hours {
        let top = hour * 60;
        let probe = top + 30;
        on_duty.retain(|&i| couriers[i].off > probe);
        let want = target[(hour % 24) as usize] as usize;
        if on_duty.len() > want {
            let excess = on_duty.len() - want;
            for &i in &on_duty[..excess] {
                couriers[i].off = couriers[i].off.min(top);
            }
            on_duty.drain(..excess);
        }
        for _ in on_duty.len()..want {
            let on = top + r.random_range(0..30);
            let len = r.random_range(240..=540);
            let start = start(r);
            on_duty.push(couriers.len());
            couriers.push(CourierSpec {
                id: couriers.len() as u64,
                on,
                off: on + len,
                start,
            });
        }
    }
    couriers
}

#[cfg(test)]
mod tests {
    use super::*;

    fn on_duty_at(c: &[CourierSpec], minute: u32) -> usize {
        c.iter()
            .filter(|s| s.on <= minute && minute < s.off)
            .count()
    }

    #[test]
    fn on_duty_equals_the_target_at_every_half_hour_up_and_down() {
        let grid = Grid::open(20, 20, 50.0);
        let s = CourierSupply::default();
        let c = s.shifts(&grid, &[5, 17, 300], 0, 2, 7);
        for hour in 0..48u32 {
            assert_eq!(
                on_duty_at(&c, hour * 60 + 30),
                AUTHORS_ON_DUTY[(hour % 24) as usize] as usize,
                "hour {hour}"
            );
        }
        assert!(c.iter().all(|s| s.on < s.off));
        assert_eq!(c, s.shifts(&grid, &[5, 17, 300], 0, 2, 7), "same seed");
        assert_ne!(c, s.shifts(&grid, &[5, 17, 300], 0, 2, 8));
    }

    #[test]
    fn scaling_by_the_peak_or_by_orders_per_courier() {
        let s = CourierSupply {
            couriers_at_noon: Some(1096),
            ..Default::default()
        };
        let t = s.targets(0);
        assert_eq!(t[11], 1096);
        assert_eq!(t[12], 882);
        let s = CourierSupply {
            orders_per_courier_at_peak: Some(3.5),
            ..Default::default()
        };
        assert_eq!(s.targets(7735)[11], 2210);
        assert_eq!(CourierSupply::default().targets(7735)[11], 2192);
    }

    #[test]
    fn bad_lists_name_the_key() {
        let with_hour_5 = |v: f64| {
            let mut l = AUTHORS_ON_DUTY.to_vec();
            l[5] = v;
            l
        };
        let cases = [
            (vec![1.0; 23], "24 numbers"),
            (vec![1.0; 25], "24 numbers"),
            (with_hour_5(-1.0), "hour 5"),
            (with_hour_5(f64::NAN), "hour 5"),
            (with_hour_5(f64::INFINITY), "hour 5"),
        ];
        for (on_duty_by_hour, says) in cases {
            let s = CourierSupply {
                on_duty_by_hour,
                ..Default::default()
            };
            let e = s.validate().unwrap_err();
            assert_eq!(e.key, "scenario.couriers.on_duty_by_hour");
            assert!(e.to_string().contains(says), "{e}");
        }
        let s = CourierSupply {
            orders_per_courier_at_peak: Some(0.0),
            ..Default::default()
        };
        assert_eq!(
            s.validate().unwrap_err().key,
            "scenario.couriers.orders_per_courier_at_peak"
        );
        CourierSupply::default().validate().unwrap();
    }

    #[test]
    fn absurd_spans_stay_in_u32_minutes() {
        let mut r = ChaCha8Rng::seed_from_u64(1);
        assert!(synthesize_shifts(&[0; 24], u32::MAX, &mut r, |_| 0).is_empty());
    }
}
