//! The one place where model names become models, and where every fact about a model lives: its
//! name in files and results, its display name, its place in Table I, its family, and the DSRQN
//! network it loads ([`ModelKind`], model-spec section 7). Add a model by adding a
//! [`ModelKind`] variant, its row in [`MODELS`] and its arm in [`build_with_solver`].

use crate::baselines::ajrp::Ajrp;
use crate::baselines::fastd::FastD;
use crate::baselines::highs::HighS;
use crate::baselines::jointds::JointDs;
use crate::baselines::lstalloc::LstAlloc;
use crate::baselines::BaselinesConfig;
use crate::ksubmr::{Ksubmr, KsubmrConfig, RoundSolver};
use crate::routers::reassign::Reassign;
use crate::routers::sdpr::Sdpr;
use crate::routers::shortest::ShortestPath;
use crate::routers::tsmtc::Tsmtc;
use crate::variants::guided_territory::GuidedTerritory;
use crate::variants::territory_sweep::{TerritoryConfig, TerritorySweep};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use std::sync::Arc;
use urbanhuro_dsrqn::Dsrqn;
use urbanhuro_sim::{DispatchPolicy, Model, RoutingPolicy};

/// Parameters of every policy, one section per policy family (`[ksubmr]`, ... in an experiment).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PolicyConfig {
    /// The baselines and their robot routers (`[baselines]`).
    pub baselines: BaselinesConfig,
    /// KSubMR order dispatch (`[ksubmr]`).
    pub ksubmr: KsubmrConfig,
    /// The DSRQN networks the models load (`[dsrqn]`).
    pub dsrqn: urbanhuro_dsrqn::DsrqnConfig,
    /// Checkpoints of the Eq. 2 ablations (`[dsrqn_ablations]`).
    pub dsrqn_ablations: DsrqnAblations,
    /// The territory sweep router (`[territory]`, beyond the paper).
    pub territory: TerritoryConfig,
}

/// Where the three Eq. 2 ablations of UrbanHuRo (paper Fig. 5) load their Q-networks from: each
/// is a DSRQN trained with one reward term switched off (`urbanhuro train experiments/train.toml
/// --set reward.regional=false`, ...), used with the same KSubMR dispatch as `urbanhuro`. The
/// loader cannot tell which reward a checkpoint was trained with (its hash covers it, but not in
/// a recoverable form): the path is trusted.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DsrqnAblations {
    /// `urbanhuro-no-regional` (-r_R): trained with `reward.regional = false`.
    pub no_regional: PathBuf,
    /// `urbanhuro-no-neighbor` (-r_N): trained with `reward.neighbor = false`.
    pub no_neighbor: PathBuf,
    /// `urbanhuro-no-penalty` (-r_P): trained with `reward.penalty = false`.
    pub no_penalty: PathBuf,
}

impl Default for DsrqnAblations {
    fn default() -> Self {
        DsrqnAblations {
            no_regional: PathBuf::from("models/dsrqn-no-regional.ckpt"),
            no_neighbor: PathBuf::from("models/dsrqn-no-neighbor.ckpt"),
            no_penalty: PathBuf::from("models/dsrqn-no-penalty.ckpt"),
        }
    }
}

impl PolicyConfig {
    /// Rejects values no policy can use; the error names the dotted key (e.g. `ksubmr.top_n`).
    pub fn validate(&self) -> Result<(), urbanhuro_sim::ConfigError> {
        self.baselines.validate()?;
        self.territory.validate()?;
        self.ksubmr
            .validate()
            .map_err(|e| urbanhuro_sim::ConfigError {
                key: if e.key.starts_with("ksubmr.") {
                    e.key
                } else {
                    format!("ksubmr.{}", e.key)
                },
                reason: e.reason,
            })
    }
}

/// The models this build knows.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ModelKind {
    /// Most unsensed cells on the route; TSMTC robots.
    HighS,
    /// Nearest agent; shortest-path robots.
    FastD,
    /// Most newly sensed cells per distance driven; REASSIGN robots.
    JointDs,
    /// Couriers by income / distance balance, robots for the rest; SDPR robots.
    LstAlloc,
    /// Sensing cost-to-go, couriers first; SDPR robots.
    Ajrp,
    /// UrbanHuRo: KSubMR dispatch, DSRQN robots whose values feed `v_s` back to dispatch.
    Urbanhuro,
    /// Ablation -r_R (Fig. 5): UrbanHuRo with a DSRQN trained without the regional term.
    UrbanhuroNoRegional,
    /// Ablation -r_N (Fig. 5): UrbanHuRo with a DSRQN trained without the neighbour term.
    UrbanhuroNoNeighbor,
    /// Ablation -r_P (Fig. 5): UrbanHuRo with a DSRQN trained without the timeout penalty.
    UrbanhuroNoPenalty,
    /// Ablation of the hybrid feedback: UrbanHuRo's network and dispatch, but DSRQN feeds no
    /// sensing value back (`v_s = 0` for every robot pair; couriers' `v_s` is the dispatch's own).
    UrbanhuroNoFeedback,
    /// Routing comparison: KSubMR dispatch, shortest-path robots (UrbanHuRo without DSRQN).
    KsubmrShortest,
    /// Routing comparison: KSubMR dispatch, TSMTC robots.
    KsubmrTsmtc,
    /// Routing comparison: KSubMR dispatch, REASSIGN robots (JointDS's router).
    KsubmrReassign,
    /// Routing comparison: KSubMR dispatch, random-walk robots.
    KsubmrRandomWalk,
    /// Beyond the paper: KSubMR dispatch, territory sweep robots.
    KsubmrTerritory,
    /// Beyond the paper: UrbanHuRo whose robots take the territory sweep's moves first.
    UrbanhuroGuidedTerritory,
}

/// What a model is, for tables and plots.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Family {
    /// One of the paper's six models (Table I).
    Paper,
    /// An ablation of UrbanHuRo: the Eq. 2 reward terms (Fig. 5) and the value feedback.
    Ablation,
    /// KSubMR dispatch with another robot router (not in the paper).
    Routing,
    /// A model beyond the paper ([`crate::variants`]).
    Beyond,
}

/// The DSRQN network a model loads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Network {
    /// `[dsrqn] checkpoint`.
    Default,
    /// `[dsrqn_ablations] no_regional`.
    NoRegional,
    /// `[dsrqn_ablations] no_neighbor`.
    NoNeighbor,
    /// `[dsrqn_ablations] no_penalty`.
    NoPenalty,
}

/// The facts of one model.
#[derive(Clone, Copy, Debug)]
pub struct ModelInfo {
    /// The model.
    pub kind: ModelKind,
    /// Its name in config files, records and file names.
    pub name: &'static str,
    /// Its name in tables and figures (the paper's where it has one).
    pub display: &'static str,
    /// Its family.
    pub family: Family,
    /// The DSRQN network it loads, if it runs DSRQN.
    pub network: Option<Network>,
}

const fn info(
    kind: ModelKind,
    name: &'static str,
    display: &'static str,
    family: Family,
    network: Option<Network>,
) -> ModelInfo {
    ModelInfo {
        kind,
        name,
        display,
        family,
        network,
    }
}

/// Every model, in table order (the paper's Table I first).
pub const MODELS: &[ModelInfo] = {
    use Family::*;
    use ModelKind as K;
    &[
        info(K::HighS, "highs", "HighS", Paper, None),
        info(K::FastD, "fastd", "FastD", Paper, None),
        info(K::JointDs, "jointds", "JointDS", Paper, None),
        info(K::LstAlloc, "lstalloc", "LSTAlloc", Paper, None),
        info(K::Ajrp, "ajrp", "AJRP", Paper, None),
        info(
            K::Urbanhuro,
            "urbanhuro",
            "UrbanHuRo",
            Paper,
            Some(Network::Default),
        ),
        info(
            K::UrbanhuroNoRegional,
            "urbanhuro-no-regional",
            "UrbanHuRo(-r_R)",
            Ablation,
            Some(Network::NoRegional),
        ),
        info(
            K::UrbanhuroNoNeighbor,
            "urbanhuro-no-neighbor",
            "UrbanHuRo(-r_N)",
            Ablation,
            Some(Network::NoNeighbor),
        ),
        info(
            K::UrbanhuroNoPenalty,
            "urbanhuro-no-penalty",
            "UrbanHuRo(-r_P)",
            Ablation,
            Some(Network::NoPenalty),
        ),
        info(
            K::UrbanhuroNoFeedback,
            "urbanhuro-no-feedback",
            "UrbanHuRo(no feedback)",
            Ablation,
            Some(Network::Default),
        ),
        info(
            K::KsubmrShortest,
            "ksubmr-shortest",
            "KSubMR+shortest",
            Routing,
            None,
        ),
        info(
            K::KsubmrTsmtc,
            "ksubmr-tsmtc",
            "KSubMR+TSMTC",
            Routing,
            None,
        ),
        info(
            K::KsubmrReassign,
            "ksubmr-reassign",
            "KSubMR+REASSIGN",
            Routing,
            None,
        ),
        info(
            K::KsubmrRandomWalk,
            "ksubmr-randomwalk",
            "KSubMR+random walk",
            Routing,
            None,
        ),
        info(
            K::KsubmrTerritory,
            "ksubmr-territory",
            "KSubMR+territory sweep",
            Beyond,
            None,
        ),
        info(
            K::UrbanhuroGuidedTerritory,
            "urbanhuro-guided-territory",
            "UrbanHuRo(guided, territory)",
            Beyond,
            Some(Network::Default),
        ),
    ]
};

impl ModelKind {
    /// Every model, in table order.
    pub fn all() -> impl Iterator<Item = ModelKind> {
        MODELS.iter().map(|m| m.kind)
    }

    /// This model's facts.
    pub fn info(self) -> &'static ModelInfo {
        MODELS
            .iter()
            .find(|m| m.kind == self)
            .expect("every model has a row in MODELS")
    }

    /// The name used in config files and results.
    pub fn name(self) -> &'static str {
        self.info().name
    }

    /// The name in tables and figures.
    pub fn display_name(self) -> &'static str {
        self.info().display
    }

    /// Its family.
    pub fn family(self) -> Family {
        self.info().family
    }

    /// Whether its robots run a DSRQN network.
    pub fn runs_dsrqn(self) -> bool {
        self.info().network.is_some()
    }

    /// Its place in table order.
    pub fn rank(self) -> usize {
        MODELS
            .iter()
            .position(|m| m.kind == self)
            .expect("every model has a row in MODELS")
    }

    /// The model with this name.
    pub fn from_name(name: &str) -> Option<ModelKind> {
        MODELS.iter().find(|m| m.name == name).map(|m| m.kind)
    }
}

/// The display name of a result name (the name itself for a model this build does not know).
pub fn display_name(model: &str) -> String {
    ModelKind::from_name(model).map_or_else(|| model.to_string(), |k| k.display_name().into())
}

/// Table order of a result name: known models in [`MODELS`] order, unknown ones after,
/// alphabetically.
pub fn model_rank(model: &str) -> (usize, String) {
    let rank = ModelKind::from_name(model).map_or(MODELS.len(), ModelKind::rank);
    (rank, model.to_string())
}

/// A model that cannot be built (e.g. `urbanhuro` without a usable DSRQN checkpoint).
#[derive(Debug, thiserror::Error)]
#[error("model {model}: {message}")]
pub struct BuildError {
    /// Model name.
    pub model: &'static str,
    /// What is wrong.
    pub message: String,
}

/// The DSRQN checkpoint `kind` loads under `cfg` (after [`PolicyConfig::for_grid`], the network
/// of the grid's layout); `None` for models without DSRQN robots, or when no checkpoint is set.
/// Runs record it (`summary.csv`'s `dsrqn_checkpoint`).
pub fn dsrqn_checkpoint(kind: ModelKind, cfg: &PolicyConfig) -> Option<&PathBuf> {
    let a = &cfg.dsrqn_ablations;
    match kind.info().network? {
        Network::Default => cfg.dsrqn.checkpoint.as_ref(),
        Network::NoRegional => Some(&a.no_regional),
        Network::NoNeighbor => Some(&a.no_neighbor),
        Network::NoPenalty => Some(&a.no_penalty),
    }
}

/// Builds a fresh model. `seed` keys any randomness a policy uses.
pub fn build(kind: ModelKind, cfg: &PolicyConfig, seed: u64) -> Result<Model, BuildError> {
    build_with_solver(kind, cfg, seed, None)
}

/// [`build`] with KSubMR's rounds on `solver` (cluster mode's timely dataflow) instead of the
/// in-process [`crate::ksubmr::solve`]; models without KSubMR ignore it.
pub fn build_with_solver(
    kind: ModelKind,
    cfg: &PolicyConfig,
    seed: u64,
    solver: Option<Arc<dyn RoundSolver>>,
) -> Result<Model, BuildError> {
    let ksubmr = || -> Box<dyn DispatchPolicy> {
        Box::new(match &solver {
            Some(s) => Ksubmr::with_solver(cfg.ksubmr.clone(), Arc::clone(s)),
            None => Ksubmr::new(cfg.ksubmr.clone()),
        })
    };
    let dsrqn = || {
        Dsrqn::from_checkpoint(dsrqn_checkpoint(kind, cfg)).map_err(|message| BuildError {
            model: kind.name(),
            message,
        })
    };
    let b = &cfg.baselines;
    let (dispatch, routing): (Box<dyn DispatchPolicy>, Box<dyn RoutingPolicy>) = match kind {
        ModelKind::HighS => (
            Box::new(HighS::new(b.effective_dispatch())),
            Box::new(Tsmtc::new(b.tsmtc.clone())),
        ),
        ModelKind::FastD => (Box::new(FastD::default()), Box::new(ShortestPath)),
        ModelKind::JointDs => (
            Box::new(JointDs::new(b.effective_dispatch())),
            Box::new(Reassign::new(b.reassign.clone())),
        ),
        ModelKind::LstAlloc => (
            Box::new(LstAlloc::new(b.lstalloc.clone(), b.effective_dispatch())),
            Box::new(Sdpr::new(b.sdpr.clone())),
        ),
        ModelKind::Ajrp => (
            Box::new(Ajrp::new(b.ajrp.clone(), b.effective_dispatch())),
            Box::new(Sdpr::new(b.sdpr.clone())),
        ),
        ModelKind::Urbanhuro
        | ModelKind::UrbanhuroNoRegional
        | ModelKind::UrbanhuroNoNeighbor
        | ModelKind::UrbanhuroNoPenalty => (ksubmr(), Box::new(dsrqn()?)),
        ModelKind::UrbanhuroNoFeedback => (ksubmr(), Box::new(dsrqn()?.without_feedback())),
        ModelKind::KsubmrShortest => (ksubmr(), Box::new(ShortestPath)),
        ModelKind::KsubmrTsmtc => (ksubmr(), Box::new(Tsmtc::new(b.tsmtc.clone()))),
        ModelKind::KsubmrReassign => (ksubmr(), Box::new(Reassign::new(b.reassign.clone()))),
        ModelKind::KsubmrRandomWalk => (
            ksubmr(),
            Box::new(crate::routers::random_walk::RandomWalk::new(seed)),
        ),
        ModelKind::KsubmrTerritory => (
            ksubmr(),
            Box::new(TerritorySweep::new(cfg.territory.clone())),
        ),
        ModelKind::UrbanhuroGuidedTerritory => (
            ksubmr(),
            Box::new(GuidedTerritory::new(
                dsrqn()?,
                TerritorySweep::new(cfg.territory.clone()),
            )),
        ),
    };
    Ok(Model {
        name: kind.name().into(),
        dispatch,
        routing,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every model has one row of facts, names are unique and round-trip, the paper's six come
    /// first in Table I order, and exactly the models with a network run DSRQN.
    #[test]
    fn every_model_has_one_row_of_facts() {
        let all: Vec<ModelKind> = ModelKind::all().collect();
        assert_eq!(all.len(), MODELS.len());
        for (i, &k) in all.iter().enumerate() {
            assert_eq!(ModelKind::from_name(k.name()), Some(k));
            assert_eq!(k.rank(), i);
            assert_eq!(display_name(k.name()), k.display_name());
        }
        let paper: Vec<&str> = MODELS
            .iter()
            .filter(|m| m.family == Family::Paper)
            .map(|m| m.name)
            .collect();
        assert_eq!(
            paper,
            ["highs", "fastd", "jointds", "lstalloc", "ajrp", "urbanhuro"]
        );
        assert!(MODELS.iter().filter(|m| m.family == Family::Beyond).count() <= 3);
        assert!(ModelKind::Urbanhuro.runs_dsrqn() && !ModelKind::KsubmrTerritory.runs_dsrqn());
        assert_eq!(model_rank("zzz").0, MODELS.len());
        assert_eq!(display_name("zzz"), "zzz");
    }
}
