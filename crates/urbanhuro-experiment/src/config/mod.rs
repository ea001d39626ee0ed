//! Experiment files: one typed record per TOML section, every default filled in and written back
//! as `resolved.toml` beside the results (the MATSim discipline: each section belongs to the
//! component that reads it).
//!
//! Sections: `name`, `[scenario]`, `[sim]` ([`SimConfig`]), `[reward]` ([`RewardConfig`]),
//! `[sweep]`, the optional `[load]` ([`LoadConfig`], read by `urbanhuro load` only; `run`
//! ignores it), the optional `[train]` ([`TrainConfig`], read by `urbanhuro train` only, whose
//! defaults are the shipped network's recipe), and the policy sections of [`PolicyConfig`] (`[ksubmr]`, `[baselines]`, ...), which
//! live at the top level of the file. Unknown keys anywhere are errors naming the key.
//! `--set key=value` overrides are applied to the TOML tree before typing, so they are checked
//! exactly like the file.
//!
//! Impossible values fail at load with [`ConfigFileError::Invalid`] naming the dotted key: the
//! checks of each section's owner (`SimConfig`, `RewardConfig`, the policy sections, the
//! synthetic city's `SyntheticConfig::validate`, `WeatherOptions::validate`), and these, which
//! also bound the memory a run can ask for:
//!
//! | key | must be |
//! |---|---|
//! | `scenario.cell_m` | a positive number |
//! | `sim.start_minute + sim.duration_min` | at most `MAX_MINUTE` (3,660 days, the loaders' span) |
//! | `sweep.models`, `sweep.rvs`, `sweep.seeds` | not empty; models known |
//! | `sweep.rvs` | each at most [`MAX_FLEET`] robots |
//! | `load.couriers_at_noon` | not empty, each count in 1..=`MAX_COURIERS_AT_NOON`, none repeated; the scenario's couriers come from `[scenario.couriers]` (not an MDRPLIB instance or a couriers CSV) |
//! | `scenario.<kind>` | present when `scenario.kind` names a file source |
//! | `scenario.{csv,eleme,mdrplib}.margin_m` | a finite number >= 0 |
//! | `scenario.couriers.on_duty_by_hour` | 24 finite counts >= 0 |
//! | `scenario.couriers.couriers_at_noon` | at most `MAX_COURIERS_AT_NOON` (1,000,000) |
//! | `scenario.couriers.orders_per_courier_at_peak` | in [0.1, 10^6] (a smaller value asks for billions of couriers) |
//! | `scenario.preparation.reach_min` | a finite number of minutes >= 0 |
//! | `scenario.preparation.quantiles_min` | `[p, minutes]` knots of an inverse CDF: p from 0 to 1, minutes finite, >= 0, not falling |
//! | `scenario.road_options.max_snap_m` | a number >= 0 |
//! | `scenario.weather.date` | a date `YYYY-MM-DD` |

pub mod scenario;

pub use scenario::{ScenarioConfig, ScenarioKind};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use urbanhuro_data::csv_orders::MAX_MINUTE;
use urbanhuro_data::synthetic::MAX_COURIERS_AT_NOON;
use urbanhuro_data::weather::{parse_date, WeatherOptions};
use urbanhuro_dsrqn::TrainConfig;
use urbanhuro_policy::{ModelKind, PolicyConfig};
use urbanhuro_sim::{RewardConfig, SimConfig};

/// Largest robot fleet of `sweep.rvs` (every robot has a start cell and state in every run).
pub const MAX_FLEET: usize = 100_000;

/// `[sweep]`: the run matrix (models x robot fleet sizes x seeds).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepConfig {
    /// Model names (see `urbanhuro plan` or [`urbanhuro_policy::MODELS`]).
    pub models: Vec<String>,
    /// Robot fleet sizes `N^rv`.
    pub rvs: Vec<usize>,
    /// Seeds; each seed fixes the scenario (orders, couriers, robot starts) and policy randomness.
    pub seeds: Vec<u64>,
}

/// `[load]`: the courier counts of a load experiment (`urbanhuro load`, [`crate::load`]): the
/// sweep is run once per count with `scenario.couriers.couriers_at_noon` set to it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LoadConfig {
    /// Couriers on duty at the peak hour, one load point each (the hourly profile
    /// `scenario.couriers.on_duty_by_hour` is scaled so that its peak equals the count).
    pub couriers_at_noon: Vec<u32>,
}

/// `[record]`: optional records of a sweep.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecordConfig {
    /// Write every run's trajectories (agents' cells per minute, order events, sensed cells) to
    /// `trajectories/` ([`crate::trajectory`]), for `urbanhuro replay`. Off by default.
    #[serde(default)]
    pub trajectories: bool,
}

/// `[suite]`: the MDRPLIB instances of a suite (`urbanhuro suite`, [`crate::mdrp_suite`]): the
/// sweep is run once per instance with `scenario.mdrplib.instance` set to it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SuiteConfig {
    /// Instance directories.
    pub instances: Vec<PathBuf>,
}

/// A whole experiment file, typed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ExperimentConfig {
    /// Experiment name (written into results).
    pub name: String,
    /// `[scenario]`.
    pub scenario: ScenarioConfig,
    /// `[sim]`.
    pub sim: SimConfig,
    /// `[reward]`.
    pub reward: RewardConfig,
    /// `[sweep]`.
    pub sweep: SweepConfig,
    /// `[load]` (only `urbanhuro load` reads it).
    pub load: Option<LoadConfig>,
    /// The optional `[suite]`.
    pub suite: Option<SuiteConfig>,
    /// `[record]`: what a sweep writes beside its summary.
    pub record: RecordConfig,
    /// The optional `[train]` (only `urbanhuro train` reads it; absent, its defaults).
    pub train: Option<TrainConfig>,
    /// Policy sections.
    pub policy: PolicyConfig,
}

/// The experiment-owned part of the file (policy sections are split off before typing).
#[derive(Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
struct Head {
    #[serde(default)]
    name: Option<String>,
    #[serde(default)]
    scenario: ScenarioConfig,
    #[serde(default)]
    sim: SimConfig,
    #[serde(default)]
    reward: RewardConfig,
    sweep: SweepConfig,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    load: Option<LoadConfig>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    suite: Option<SuiteConfig>,
    #[serde(default)]
    record: RecordConfig,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    train: Option<TrainConfig>,
}

const HEAD_KEYS: &[&str] = &[
    "name", "scenario", "sim", "reward", "sweep", "load", "suite", "record", "train",
];

/// A configuration problem, with the file and the key when known.
#[derive(Debug, thiserror::Error)]
pub enum ConfigFileError {
    /// The file could not be read.
    #[error("{file}: {source}")]
    Io {
        /// File.
        file: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
    /// TOML syntax or type error (the message names the key and position).
    #[error("{file}: {message}")]
    Parse {
        /// File.
        file: PathBuf,
        /// Parser message.
        message: String,
    },
    /// A `--set` override is malformed.
    #[error("--set {arg}: {message}")]
    Override {
        /// The override as given.
        arg: String,
        /// What is wrong.
        message: String,
    },
    /// A value is impossible.
    #[error("{file}: invalid value for `{key}`: {reason}")]
    Invalid {
        /// File.
        file: PathBuf,
        /// Dotted key.
        key: String,
        /// What is wrong.
        reason: String,
    },
}

/// Applies `key.path=value` to a TOML tree; `value` is TOML (`[1,2]`, `"x"`, `3`), or a bare string.
pub fn apply_override(root: &mut toml::Table, arg: &str) -> Result<(), ConfigFileError> {
    let err = |m: &str| ConfigFileError::Override {
        arg: arg.to_string(),
        message: m.to_string(),
    };
    let (key, raw) = arg
        .split_once('=')
        .ok_or_else(|| err("expected key=value"))?;
    let key = key.trim();
    if key.is_empty() || key.split('.').any(|p| p.is_empty()) {
        return Err(err("empty key"));
    }
    // `raw` is one TOML value when it parses as exactly that; anything else is a bare string
    // (a value smuggling more keys, as in `1\nother = 2`, is not silently half-applied).
    let value: toml::Value = match toml::from_str::<toml::Table>(&format!("v = {raw}")) {
        Ok(mut t) if t.len() == 1 => t
            .remove("v")
            .ok_or_else(|| err("the value does not parse"))?,
        Ok(_) => return Err(err("the value must be one TOML value, not several keys")),
        Err(_) => toml::Value::String(raw.to_string()),
    };
    let parts: Vec<&str> = key.split('.').collect();
    let mut table = root;
    for p in &parts[..parts.len() - 1] {
        let entry = table
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        table = entry
            .as_table_mut()
            .ok_or_else(|| err(&format!("`{p}` is not a table")))?;
    }
    table.insert(parts[parts.len() - 1].to_string(), value);
    Ok(())
}

impl ExperimentConfig {
    /// Reads an experiment file and applies `--set` overrides.
    pub fn load(path: &Path, overrides: &[String]) -> Result<ExperimentConfig, ConfigFileError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigFileError::Io {
            file: path.to_path_buf(),
            source,
        })?;
        Self::from_toml_str(&text, path, overrides)
    }

    /// Parses experiment TOML text (`path` is used in messages only).
    pub fn from_toml_str(
        text: &str,
        path: &Path,
        overrides: &[String],
    ) -> Result<ExperimentConfig, ConfigFileError> {
        let parse = |message: String| ConfigFileError::Parse {
            file: path.to_path_buf(),
            message,
        };
        let mut root: toml::Table = toml::from_str(text).map_err(|e| parse(e.to_string()))?;
        for o in overrides {
            apply_override(&mut root, o)?;
        }
        let mut head = toml::Table::new();
        for k in HEAD_KEYS {
            if let Some(v) = root.remove(*k) {
                head.insert(k.to_string(), v);
            }
        }
        let head: Head = head
            .try_into()
            .map_err(|e: toml::de::Error| parse(e.to_string()))?;
        let policy: PolicyConfig = root.try_into().map_err(|e: toml::de::Error| {
            parse(format!(
                "{e} (top-level keys other than {HEAD_KEYS:?} are policy sections)"
            ))
        })?;
        let cfg = ExperimentConfig {
            name: head.name.unwrap_or_else(|| {
                path.file_stem()
                    .map_or("experiment".into(), |s| s.to_string_lossy().into_owned())
            }),
            scenario: head.scenario,
            sim: head.sim,
            reward: head.reward,
            sweep: head.sweep,
            load: head.load,
            suite: head.suite,
            record: head.record,
            train: head.train,
            policy,
        };
        cfg.validate(path)?;
        Ok(cfg)
    }

    fn validate(&self, path: &Path) -> Result<(), ConfigFileError> {
        let invalid = |key: &str, reason: String| ConfigFileError::Invalid {
            file: path.to_path_buf(),
            key: key.to_string(),
            reason,
        };
        self.sim
            .validate()
            .and_then(|_| self.reward.validate())
            .and_then(|_| self.policy.validate())
            .map_err(|e| invalid(&e.key, e.reason))?;
        if let Some(train) = &self.train {
            train.validate().map_err(|(k, r)| invalid(&k, r))?;
        }
        if !(self.scenario.cell_m.is_finite() && self.scenario.cell_m > 0.0) {
            return Err(invalid(
                "scenario.cell_m",
                "must be a positive number of metres".into(),
            ));
        }
        if self.sweep.models.is_empty() {
            return Err(invalid("sweep.models", "lists no model".into()));
        }
        for m in &self.sweep.models {
            if ModelKind::from_name(m).is_none() {
                let known: Vec<&str> = ModelKind::all().map(ModelKind::name).collect();
                return Err(invalid(
                    "sweep.models",
                    format!("unknown model `{m}`; known: {known:?}"),
                ));
            }
        }
        if self.sweep.rvs.is_empty() {
            return Err(invalid("sweep.rvs", "lists no fleet size".into()));
        }
        if let Some(n) = self.sweep.rvs.iter().find(|&&n| n > MAX_FLEET) {
            return Err(invalid(
                "sweep.rvs",
                format!("a fleet of {n} robots is more than the limit of {MAX_FLEET}"),
            ));
        }
        if self.sweep.seeds.is_empty() {
            return Err(invalid("sweep.seeds", "lists no seed".into()));
        }
        let end = u64::from(self.sim.start_minute) + u64::from(self.sim.duration_min);
        if end > u64::from(MAX_MINUTE) {
            return Err(invalid(
                "sim.duration_min",
                format!(
                    "start_minute + duration_min = {end}, after minute {MAX_MINUTE} (3,660 days)"
                ),
            ));
        }
        self.validate_scenario().map_err(|(k, r)| invalid(&k, r))?;
        self.validate_load()
            .map_err(|r| invalid("load.couriers_at_noon", r))
    }

    /// The checks of `[load]` (see the module doc); `Err(reason)` for `load.couriers_at_noon`.
    fn validate_load(&self) -> Result<(), String> {
        let Some(load) = &self.load else {
            return Ok(());
        };
        let counts = &load.couriers_at_noon;
        if counts.is_empty() {
            return Err("lists no courier count".into());
        }
        if let Some(n) = counts
            .iter()
            .find(|&&n| !(1..=MAX_COURIERS_AT_NOON).contains(&n))
        {
            return Err(format!(
                "{n} couriers: each count must be in 1..={MAX_COURIERS_AT_NOON}"
            ));
        }
        let mut seen = std::collections::BTreeSet::new();
        if let Some(n) = counts.iter().find(|&&n| !seen.insert(n)) {
            return Err(format!("{n} is listed twice (one load point per count)"));
        }
        let sc = &self.scenario;
        match sc.kind {
            ScenarioKind::Mdrplib => {
                return Err(
                    "an MDRPLIB instance brings its own couriers; `[load]` scales \
                     `[scenario.couriers]`, which this scenario does not use"
                        .into(),
                )
            }
            ScenarioKind::Csv if sc.csv.as_ref().is_some_and(|c| c.couriers.is_some()) => {
                return Err(
                    "`scenario.csv.couriers` brings its own couriers; `[load]` scales \
                     `[scenario.couriers]`, which this scenario does not use"
                        .into(),
                )
            }
            _ => {}
        }
        if sc.couriers.on_duty_by_hour.iter().all(|&v| v <= 0.0) {
            return Err("cannot scale an all-zero `scenario.couriers.on_duty_by_hour`".into());
        }
        Ok(())
    }

    /// The checks of `[scenario]` (see the module doc); `Err((dotted key, reason))`.
    fn validate_scenario(&self) -> Result<(), (String, String)> {
        let sc = &self.scenario;
        let fail = |k: &str, r: &str| Err((k.to_string(), r.to_string()));
        let section = match sc.kind {
            ScenarioKind::Synthetic => {
                return sc
                    .synthetic
                    .validate(sc.cell_m)
                    .map_err(|e| (format!("scenario.{}", e.key), e.reason))
                    .and_then(|_| self.validate_extras());
            }
            ScenarioKind::Csv => sc.csv.as_ref().map(|c| c.margin_m),
            ScenarioKind::Eleme => sc.eleme.as_ref().map(|c| c.margin_m),
            ScenarioKind::Mdrplib => sc.mdrplib.as_ref().map(|c| c.margin_m),
        };
        let name = match sc.kind {
            ScenarioKind::Synthetic => "synthetic",
            ScenarioKind::Csv => "csv",
            ScenarioKind::Eleme => "eleme",
            ScenarioKind::Mdrplib => "mdrplib",
        };
        let Some(margin_m) = section else {
            return fail(
                &format!("scenario.{name}"),
                &format!("`scenario.kind = \"{name}\"` needs a `[scenario.{name}]` section"),
            );
        };
        if !(margin_m.is_finite() && margin_m >= 0.0) {
            return fail(
                &format!("scenario.{name}.margin_m"),
                "must be a finite number of metres >= 0",
            );
        }
        self.validate_extras()
    }

    /// Couriers, preparation, roads and weather, for any kind.
    fn validate_extras(&self) -> Result<(), (String, String)> {
        let sc = &self.scenario;
        sc.couriers
            .validate()
            .map_err(|e| (e.key.to_string(), e.reason))?;
        sc.preparation
            .validate()
            .map_err(|e| (e.key.to_string(), e.reason))?;
        let snap = sc.road_options.max_snap_m;
        if snap.is_nan() || snap < 0.0 {
            return Err((
                "scenario.road_options.max_snap_m".into(),
                "must be a number of metres >= 0".into(),
            ));
        }
        if let Some(w) = &sc.weather {
            if parse_date(&w.date).is_none() {
                return Err((
                    "scenario.weather.date".into(),
                    format!("{:?} is not a date YYYY-MM-DD", w.date),
                ));
            }
            let opts = WeatherOptions {
                rain_mm_per_h: w.rain_mm_per_h,
                heavy_mm_per_h: w.heavy_mm_per_h,
                rain_speed_factor: w.rain_speed_factor,
                heavy_speed_factor: w.heavy_speed_factor,
                ground_rvs_in_heavy_rain: w.ground_rvs_in_heavy_rain,
            };
            opts.validate()
                .map_err(|(k, r)| (format!("scenario.weather.{k}"), r))?;
        }
        Ok(())
    }

    /// The full configuration with every default filled in, as TOML.
    pub fn resolved_toml(&self) -> String {
        let head = Head {
            name: Some(self.name.clone()),
            scenario: self.scenario.clone(),
            sim: self.sim.clone(),
            reward: self.reward.clone(),
            sweep: self.sweep.clone(),
            load: self.load.clone(),
            suite: self.suite.clone(),
            record: self.record.clone(),
            train: self.train.clone(),
        };
        let mut t = toml::Table::try_from(&head).expect("config serializes");
        let p = toml::Table::try_from(&self.policy).expect("policy config serializes");
        t.extend(p);
        toml::to_string_pretty(&t).expect("table serializes")
    }

    /// The models of the sweep, in the file's order.
    pub fn models(&self) -> Vec<ModelKind> {
        self.sweep
            .models
            .iter()
            .map(|m| ModelKind::from_name(m).expect("validated"))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MIN: &str = "[sweep]\nmodels = [\"fastd\"]\nrvs = [10]\nseeds = [1]\n";

    fn load(text: &str, o: &[&str]) -> Result<ExperimentConfig, ConfigFileError> {
        let o: Vec<String> = o.iter().map(|s| s.to_string()).collect();
        ExperimentConfig::from_toml_str(text, Path::new("x.toml"), &o)
    }

    #[test]
    fn defaults_fill_in_and_round_trip() {
        let c = load(MIN, &[]).unwrap();
        assert_eq!(c.sim, SimConfig::default());
        assert_eq!(c.name, "x");
        let again = load(&c.resolved_toml(), &[]).unwrap();
        assert_eq!(again, c);
    }

    #[test]
    fn overrides_replace_values() {
        let c = load(
            MIN,
            &["sweep.seeds=[3,4]", "sim.duration_min=60", "name=abc"],
        )
        .unwrap();
        assert_eq!(c.sweep.seeds, vec![3, 4]);
        assert_eq!(c.sim.duration_min, 60);
        assert_eq!(c.name, "abc");
    }

    #[test]
    fn unknown_keys_are_named() {
        let e = load(&format!("{MIN}[sim]\nspeeed = 3\n"), &[])
            .unwrap_err()
            .to_string();
        assert!(e.contains("speeed"), "{e}");
        let e = load(&format!("{MIN}[bogus]\nx = 1\n"), &[])
            .unwrap_err()
            .to_string();
        assert!(e.contains("bogus"), "{e}");
        let e = load(MIN, &["sim.nope=1"]).unwrap_err().to_string();
        assert!(e.contains("nope"), "{e}");
    }

    #[test]
    fn impossible_values_name_the_key() {
        let e = load(MIN, &["scenario.cell_m=0"]).unwrap_err().to_string();
        assert!(e.contains("scenario.cell_m"), "{e}");
        let e = load(MIN, &["sim.rv_capacity=0"]).unwrap_err().to_string();
        assert!(e.contains("sim.rv_capacity"), "{e}");
        let e = load(MIN, &["sweep.rvs=[-5]"]).unwrap_err().to_string();
        assert!(e.contains("rvs"), "{e}");
        let e = load(MIN, &["sweep.models=[\"nope\"]"])
            .unwrap_err()
            .to_string();
        assert!(e.contains("unknown model `nope`"), "{e}");
        let e = load(MIN, &["sim.late_discount=nan"])
            .unwrap_err()
            .to_string();
        assert!(e.contains("sim.late_discount"), "{e}");
    }

    #[test]
    fn load_section_parses_overrides_and_round_trips() {
        let c = load(MIN, &[]).unwrap();
        assert_eq!(c.load, None);
        assert!(!c.resolved_toml().contains("[load]"));
        let c = load(
            &format!("{MIN}[load]\ncouriers_at_noon = [1000, 2000]\n"),
            &[],
        )
        .unwrap();
        assert_eq!(c.load.as_ref().unwrap().couriers_at_noon, vec![1000, 2000]);
        assert_eq!(load(&c.resolved_toml(), &[]).unwrap(), c);
        let c = load(MIN, &["load.couriers_at_noon=[5,7]"]).unwrap();
        assert_eq!(c.load.unwrap().couriers_at_noon, vec![5, 7]);
    }

    #[test]
    fn impossible_load_values_name_the_key() {
        for set in [
            "load.couriers_at_noon=[]",
            "load.couriers_at_noon=[0]",
            "load.couriers_at_noon=[1000001]",
            "load.couriers_at_noon=[10,20,10]",
        ] {
            let e = load(MIN, &[set]).unwrap_err().to_string();
            assert!(e.contains("`load.couriers_at_noon`"), "{set}: {e}");
        }
        let e = load(MIN, &["load.couriers_at_noon=[-1]"])
            .unwrap_err()
            .to_string();
        assert!(e.contains("couriers_at_noon"), "{e}");
        let e = load(MIN, &["load.couriers=[10]"]).unwrap_err().to_string();
        assert!(e.contains("couriers"), "{e}");
        let e = load(
            MIN,
            &[
                "load.couriers_at_noon=[10]",
                "scenario.couriers.on_duty_by_hour=[0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0]",
            ],
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("`load.couriers_at_noon`"), "{e}");
        let e = load(
            &format!("{MIN}[scenario]\nkind = \"mdrplib\"\n[scenario.mdrplib]\ninstance = \"x\"\n"),
            &["load.couriers_at_noon=[10]"],
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("`load.couriers_at_noon`"), "{e}");
    }
}
