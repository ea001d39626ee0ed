//! The paper's baselines (Sec. IV-A.4; model-spec section 7), one file each, with the candidate
//! rules they share in [`candidates`] and their parameters in [`BaselinesConfig`].
//!
//! Two rule sets (`[baselines] rules`):
//!
//! * `"paper"` (default; what Table I uses): each baseline chooses by its rule as the paper
//!   states it (FastD the nearest agent, HighS the most unsensed cells on the route, JointDS
//!   sensed cells per distance, LSTAlloc income against distance with leftovers to robots, AJRP
//!   the sensing cost-to-go, couriers first) among the `dispatch.candidates` nearest available
//!   agents with room, with no reach bound: the paper names none, nor a deadline check
//!   (`shared/docs/paper-regime.md` section 4). The K nearest are an implementation bound of
//!   the spatial index, as FastD's.
//! * `"guarded"`: the stronger, fairer variant of earlier versions of this project, kept as an
//!   extra comparison: the same rules, but a candidate whose estimated arrival at the pickup is
//!   more than `dispatch.max_pickup_min` minutes away is skipped (with the fastest agent as the
//!   fallback when none is left), so no baseline sends an agent across the city for a few cells
//!   of sensing.

pub mod ajrp;
pub mod candidates;
pub mod fastd;
pub mod highs;
pub mod jointds;
pub mod lstalloc;
#[cfg(test)]
pub(crate) mod testkit;

use serde::{Deserialize, Serialize};
use urbanhuro_sim::ConfigError;

/// Parameters of the baselines and their robot routers (`[baselines]` and its sub-tables).
/// Which rule set the baselines dispatch by (see the module doc).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BaselineRules {
    /// Each baseline's rule as the paper states it, no reach bound.
    #[default]
    Paper,
    /// The same rules inside the shared reach bound `dispatch.max_pickup_min`.
    Guarded,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BaselinesConfig {
    /// `"paper"` (default) or `"guarded"`.
    pub rules: BaselineRules,
    /// Candidate rules shared by HighS, JointDS, LSTAlloc and AJRP (K nearest, reach bound).
    pub dispatch: candidates::DispatchConfig,
    /// LSTAlloc's income / distance balance.
    pub lstalloc: lstalloc::LstAllocConfig,
    /// AJRP's sensing cost-to-go.
    pub ajrp: ajrp::AjrpConfig,
    /// SDPR router of LSTAlloc and AJRP (FastD always uses k = 1).
    pub sdpr: crate::routers::sdpr::SdprConfig,
    /// TSMTC router of HighS.
    pub tsmtc: crate::routers::tsmtc::TsmtcConfig,
    /// REASSIGN router of JointDS.
    pub reassign: crate::routers::reassign::ReassignConfig,
}

fn check(ok: bool, key: &str, reason: &str) -> Result<(), ConfigError> {
    ConfigError::check(ok, format!("baselines.{key}"), reason)
}

impl BaselinesConfig {
    /// The candidate rules the baselines use under [`BaselinesConfig::rules`]: `dispatch` as
    /// given for `guarded`, without the reach bound for `paper`.
    pub fn effective_dispatch(&self) -> candidates::DispatchConfig {
        match self.rules {
            BaselineRules::Guarded => self.dispatch.clone(),
            BaselineRules::Paper => candidates::DispatchConfig {
                max_pickup_min: f64::INFINITY,
                ..self.dispatch.clone()
            },
        }
    }

    /// Rejects values no baseline can use, naming the key (e.g. `baselines.sdpr.k`).
    pub fn validate(&self) -> Result<(), ConfigError> {
        let d = &self.dispatch;
        check(
            d.candidates >= 1,
            "dispatch.candidates",
            "must be at least 1",
        )?;
        check(
            d.max_pickup_min >= 0.0,
            "dispatch.max_pickup_min",
            "must be a number of minutes >= 0",
        )?;
        let w = self.lstalloc.income_weight;
        check(
            (0.0..=1.0).contains(&w),
            "lstalloc.income_weight",
            "must be in [0, 1]",
        )?;
        let g = self.ajrp.gamma_per_min;
        check(
            g > 0.0 && g <= 1.0,
            "ajrp.gamma_per_min",
            "must be in (0, 1]",
        )?;
        let s = &self.sdpr;
        check(s.k >= 1, "sdpr.k", "must be at least 1")?;
        ConfigError::non_negative(s.max_stretch, "baselines.sdpr.max_stretch")?;
        check(
            (0.0..=1.0).contains(&s.max_overlap),
            "sdpr.max_overlap",
            "must be in [0, 1]",
        )?;
        ConfigError::non_negative(s.penalty, "baselines.sdpr.penalty")?;
        let r = &self.reassign;
        check(
            r.block_cells >= 1,
            "reassign.block_cells",
            "must be at least 1",
        )?;
        check(
            r.rebalance_every_min >= 1,
            "reassign.rebalance_every_min",
            "must be at least 1",
        )?;
        check(
            r.max_robots_per_block >= 1,
            "reassign.max_robots_per_block",
            "must be at least 1",
        )?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_the_paper_setting() {
        let c = BaselinesConfig::default();
        c.validate().unwrap();
        assert_eq!(c.sdpr.k, 1, "the paper's SDPR is k = 1");
    }

    #[test]
    fn parses_partial_toml_and_rejects_unknown_keys() {
        let c: BaselinesConfig = toml::from_str("[sdpr]\nk = 3\n[tsmtc]\nradius = 5\n").unwrap();
        assert_eq!(c.sdpr.k, 3);
        assert_eq!(c.tsmtc.radius, 5);
        assert_eq!(c.reassign, Default::default());
        assert!(toml::from_str::<BaselinesConfig>("[sdpr]\nkk = 3\n").is_err());
        assert!(toml::from_str::<BaselinesConfig>("[nope]\n").is_err());
    }

    #[test]
    fn paper_rules_drop_the_reach_bound_and_guarded_keeps_it() {
        let c = BaselinesConfig::default();
        assert_eq!(c.rules, BaselineRules::Paper);
        assert_eq!(c.effective_dispatch().max_pickup_min, f64::INFINITY);
        assert_eq!(c.effective_dispatch().candidates, c.dispatch.candidates);
        let g: BaselinesConfig = toml::from_str("rules = \"guarded\"").unwrap();
        assert_eq!(g.effective_dispatch(), g.dispatch);
        assert_eq!(g.effective_dispatch().max_pickup_min, 20.0);
        let e = toml::from_str::<BaselinesConfig>("rules = \"strict\"").unwrap_err();
        assert!(e.to_string().contains("rules"), "{e}");
    }

    #[test]
    fn bad_values_name_their_key() {
        let mut c = BaselinesConfig::default();
        c.sdpr.k = 0;
        assert_eq!(c.validate().unwrap_err().key, "baselines.sdpr.k");
        let mut c = BaselinesConfig::default();
        c.lstalloc.income_weight = 1.5;
        assert_eq!(
            c.validate().unwrap_err().key,
            "baselines.lstalloc.income_weight"
        );
        let mut c = BaselinesConfig::default();
        c.dispatch.max_pickup_min = f64::NAN;
        assert_eq!(
            c.validate().unwrap_err().key,
            "baselines.dispatch.max_pickup_min"
        );
    }
}
