//! Simulator parameters (`[sim]` and `[reward]` of an experiment file).
//!
//! Every field is a default from the paper or from `model-spec.md`, named after the paper's symbol
//! in its doc comment. [`SimConfig::validate`] rejects impossible values with the key's name.

use serde::{Deserialize, Serialize};

/// Parameters of the world and its clock (model-spec sections 1-3).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct SimConfig {
    /// First simulated minute (0 = midnight of day 0).
    pub start_minute: u32,
    /// Number of 1-minute slots to simulate (paper: 1,440 per day).
    pub duration_min: u32,
    /// Courier speed in metres per minute before weather, along the path the courier follows.
    /// Default 300 (18 km/h), the spec's, on the default city's open grid; with
    /// `scenario.preparation.reach_min = 17` it gives FastD 13.7 overdue orders per hour at 1,000
    /// robots on evaluation seeds 101-110, the paper's 14-16 (docs/city.md, "Calibration"). On a
    /// street lattice (Manhattan paths, about 1.27 x the straight line) 350 keeps about 275 m/min
    /// of straight-line progress (`experiments/city20km.toml`).
    pub courier_speed_m_per_min: f64,
    /// Robot speed in metres per minute before weather (spec: 200).
    pub rv_speed_m_per_min: f64,
    /// Courier capacity `c_d` (spec: 3 concurrent orders).
    pub courier_capacity: u32,
    /// Robot capacity `c_d` (spec: 2).
    pub rv_capacity: u32,
    /// Minutes an agent spends at a pickup (spec: 2).
    pub pickup_service_min: u32,
    /// Minutes an agent spends at a drop-off (spec: 2).
    pub dropoff_service_min: u32,
    /// Minutes after its deadline that an unassigned order is cancelled (spec: 30).
    pub max_wait_min: u32,
    /// Late-delivery discount `beta` per minute of delay in Eq. (1) (spec: 0.98).
    pub late_discount: f64,
    /// Sensing memory: a cell sensed within this many minutes is not "unsensed" (paper: one hour).
    pub sensing_memory_min: u32,
    /// Minutes of slack the robot move mask keeps in hand (deviation, not in the paper or the
    /// spec): a move is deadline-safe only if every held order would still be delivered this many
    /// minutes before its deadline. The plan walk is exact to the cell, but a robot's next stop
    /// can be a few sub-steps off a straight line and drop-offs land in whole slots, so a plan
    /// with zero margin was late by under a minute now and then. 0 gives the spec's plain mask;
    /// a negative margin lets robots plan to be that many minutes late (DSRQN training loosens
    /// the mask so in some episodes, `dsrqn.loose_mask_every`).
    pub rv_mask_margin_min: f64,
    /// Overdue penalty of the courier income metric (paper Sec. IV-A.3: "total revenue from
    /// assigned orders minus overdue penalties", size not given): subtracted from the couriers'
    /// Eq. (1) revenue once per order a courier held when its deadline passed undelivered (spec
    /// section 4's `penalty`, 10). A metric only: it changes no decision and no event.
    pub overdue_penalty: f64,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            start_minute: 0,
            duration_min: 1440,
            courier_speed_m_per_min: 300.0,
            rv_speed_m_per_min: 200.0,
            courier_capacity: 3,
            rv_capacity: 2,
            pickup_service_min: 2,
            dropoff_service_min: 2,
            max_wait_min: 30,
            late_discount: 0.98,
            sensing_memory_min: 60,
            rv_mask_margin_min: 1.0,
            overdue_penalty: 10.0,
        }
    }
}

/// The sensing reward of Eq. (2), each term switchable (the paper's ablations -r_R, -r_N, -r_P).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct RewardConfig {
    /// Use the regional term `r_reg` (off = ablation -r_R).
    pub regional: bool,
    /// Use the neighbouring term `r_nbr` (off = ablation -r_N).
    pub neighbor: bool,
    /// Use the timeout penalty `r_pen` (off = ablation -r_P).
    pub penalty: bool,
    /// Scale of `r_nbr`: the fraction of the 8 neighbours' weight that is unsensed, times this (spec: 0.5).
    pub nbr_weight: f64,
    /// `r_pen` per order of this robot that passes its deadline undelivered in the slot (spec: 10).
    pub penalty_per_order: f64,
}

impl Default for RewardConfig {
    fn default() -> Self {
        RewardConfig {
            regional: true,
            neighbor: true,
            penalty: true,
            nbr_weight: 0.5,
            penalty_per_order: 10.0,
        }
    }
}

/// A configuration value that cannot be simulated, with the key that holds it.
#[derive(Debug, thiserror::Error, PartialEq)]
#[error("invalid value for `{key}`: {reason}")]
pub struct ConfigError {
    /// Dotted key, e.g. `sim.rv_speed_m_per_min`.
    pub key: String,
    /// What is wrong.
    pub reason: String,
}

impl ConfigError {
    /// `Ok` when `ok`, else the error for `key` with `reason` (every config section's validator
    /// uses this, so messages look the same everywhere).
    pub fn check(ok: bool, key: impl Into<String>, reason: &str) -> Result<(), ConfigError> {
        if ok {
            Ok(())
        } else {
            Err(ConfigError {
                key: key.into(),
                reason: reason.to_string(),
            })
        }
    }

    /// `Ok` when `v` is a finite number `>= 0`, else the error for `key`.
    pub fn non_negative(v: f64, key: impl Into<String>) -> Result<(), ConfigError> {
        ConfigError::check(
            v.is_finite() && v >= 0.0,
            key,
            "must be a finite number >= 0",
        )
    }
}

fn check(ok: bool, key: &str, reason: &str) -> Result<(), ConfigError> {
    ConfigError::check(ok, key, reason)
}

impl SimConfig {
    /// Rejects values no simulation can use.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check(
            self.duration_min > 0,
            "sim.duration_min",
            "must be at least 1 slot",
        )?;
        check(
            u64::from(self.start_minute) + u64::from(self.duration_min) < 1 << 31,
            "sim.duration_min",
            "the run must end before minute 2^31 (start_minute + duration_min)",
        )?;
        for (k, v) in [
            ("sim.courier_speed_m_per_min", self.courier_speed_m_per_min),
            ("sim.rv_speed_m_per_min", self.rv_speed_m_per_min),
        ] {
            check(v.is_finite() && v > 0.0, k, "must be a positive number")?;
        }
        check(
            self.courier_capacity > 0,
            "sim.courier_capacity",
            "must be at least 1",
        )?;
        check(
            self.rv_capacity > 0,
            "sim.rv_capacity",
            "must be at least 1",
        )?;
        check(
            self.late_discount > 0.0 && self.late_discount <= 1.0,
            "sim.late_discount",
            "beta must be in (0, 1]",
        )?;
        check(
            self.sensing_memory_min > 0,
            "sim.sensing_memory_min",
            "must be at least 1",
        )?;
        check(
            self.rv_mask_margin_min.is_finite(),
            "sim.rv_mask_margin_min",
            "must be a finite number of minutes",
        )?;
        ConfigError::non_negative(self.overdue_penalty, "sim.overdue_penalty")?;
        Ok(())
    }
}

impl RewardConfig {
    /// Rejects values no simulation can use.
    pub fn validate(&self) -> Result<(), ConfigError> {
        ConfigError::non_negative(self.nbr_weight, "reward.nbr_weight")?;
        ConfigError::non_negative(self.penalty_per_order, "reward.penalty_per_order")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The income metric's penalty defaults to spec section 4's `penalty` and must be a finite
    /// number >= 0; a bad one names its key.
    #[test]
    fn overdue_penalty_is_validated_by_key() {
        assert_eq!(SimConfig::default().overdue_penalty, 10.0);
        for ok in [0.0, 2.5] {
            let c = SimConfig {
                overdue_penalty: ok,
                ..Default::default()
            };
            assert_eq!(c.validate(), Ok(()));
        }
        for bad in [-1.0, f64::NAN, f64::INFINITY] {
            let c = SimConfig {
                overdue_penalty: bad,
                ..Default::default()
            };
            assert_eq!(c.validate().unwrap_err().key, "sim.overdue_penalty");
        }
    }
}
