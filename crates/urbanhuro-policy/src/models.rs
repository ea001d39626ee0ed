//! The one place where model names become models: each model is a dispatch rule plus a robot
//! router (model-spec section 7). Add a model by adding a [`ModelKind`] variant and its arm in
//! [`build`].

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
use crate::routers::territory::{TerritoryConfig, TerritorySweep};
use crate::routers::tsmtc::Tsmtc;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use std::sync::Arc;
use urbanhuro_sim::{DispatchPolicy, Model, RoutingPolicy};

/// Parameters of every policy, one section per policy family (`[ksubmr]`, ... in an experiment).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PolicyConfig {
    /// The baselines and their robot routers (`[baselines]`).
    pub baselines: BaselinesConfig,
    /// KSubMR order dispatch (`[ksubmr]`).
    pub ksubmr: KsubmrConfig,
    /// DSRQN robot routing and its checkpoint (`[dsrqn]`).
    pub dsrqn: urbanhuro_dsrqn::DsrqnConfig,
    /// Checkpoints of the Eq. 2 ablations (`[dsrqn_ablations]`).
    pub dsrqn_ablations: DsrqnAblations,
    /// The territory sweep router (`[territory]`, beyond the paper).
    pub territory: TerritoryConfig,
}

/// Where the three Eq. 2 ablations of UrbanHuRo (paper Fig. 5) load their Q-networks from: each
/// is a DSRQN trained with one reward term switched off (`urbanhuro train experiments/train.toml
/// --set reward.regional=false`, ...), used with the same KSubMR dispatch and `[dsrqn]` inference
/// settings as `urbanhuro`. Kept apart from `[dsrqn]` so that the training hash of a `[dsrqn]`
/// section stays what it was. The loader cannot tell which reward a checkpoint was trained with
/// (its hash covers it, but not in a recoverable form): the path is trusted.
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
    /// The configuration a model is built with for `rvs` robots on `grid`: `[dsrqn] checkpoint`
    /// becomes the network for the grid's layout and the fleet's density
    /// ([`urbanhuro_dsrqn::DsrqnConfig::checkpoint_for`]).
    pub fn for_grid(&self, grid: &urbanhuro_sim::Grid, rvs: usize) -> PolicyConfig {
        let mut c = self.clone();
        if c.dsrqn.open_checkpoint.is_some() {
            let open = grid.cells_open_to_rvs();
            let chosen = c.dsrqn.checkpoint_for(rvs, open, grid.len()).cloned();
            if chosen != c.dsrqn.checkpoint {
                // The ensemble's members are lattice networks like `checkpoint`.
                c.dsrqn.ensemble.clear();
            }
            c.dsrqn.checkpoint = chosen;
        }
        c
    }

    /// Rejects values no policy can use; the error names the dotted key (e.g. `ksubmr.top_n`).
    pub fn validate(&self) -> Result<(), urbanhuro_sim::ConfigError> {
        self.baselines.validate()?;
        self.territory.validate()?;
        self.dsrqn
            .validate()
            .map_err(|(key, reason)| urbanhuro_sim::ConfigError { key, reason })?;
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

/// The models this build knows, by the name written in results.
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
    /// UrbanHuRo: KSubMR dispatch, DSRQN robots (loaded from `[dsrqn] checkpoint`) whose values
    /// feed `v_s` back to dispatch.
    Urbanhuro,
    /// Ablation: KSubMR dispatch, random-walk robots (direct-route `v_s`).
    KsubmrRandomWalk,
    /// Ablation: KSubMR dispatch, TSMTC robots (direct-route `v_s`).
    KsubmrTsmtc,
    /// Ablation: KSubMR dispatch, REASSIGN robots (JointDS's router; direct-route `v_s`).
    KsubmrReassign,
    /// Ablation: KSubMR dispatch, shortest-path robots (direct-route `v_s`): UrbanHuRo's dispatch
    /// without DSRQN.
    KsubmrShortest,
    /// Ablation -r_R (Fig. 5): UrbanHuRo with a DSRQN trained without the regional term.
    UrbanhuroNoRegional,
    /// Ablation -r_N (Fig. 5): UrbanHuRo with a DSRQN trained without the neighbour term.
    UrbanhuroNoNeighbor,
    /// Ablation -r_P (Fig. 5): UrbanHuRo with a DSRQN trained without the timeout penalty.
    UrbanhuroNoPenalty,
    /// Ablation of the hybrid feedback: UrbanHuRo's checkpoint and dispatch, but DSRQN feeds no
    /// sensing value back (`v_s = 0` for every robot pair; couriers' `v_s` is computed by the
    /// dispatch itself and stays).
    UrbanhuroNoFeedback,
    /// Beyond the paper: UrbanHuRo whose robots follow REASSIGN's moves unless the network values
    /// another move more than `dsrqn.guide_bonus` above it (the same checkpoint, dispatch and
    /// feedback).
    UrbanhuroGuided,
    /// Beyond the paper: UrbanHuRo whose robots take the territory sweep's moves first (robots
    /// with nothing left to sense head home) and the network's where the sweep has none
    /// (`Dsrqn::with_guide_first`; the same checkpoint, dispatch and feedback).
    UrbanhuroGuidedTerritory,
    /// Beyond the paper: KSubMR dispatch, territory sweep robots (direct-route `v_s`).
    KsubmrTerritory,
}

impl ModelKind {
    /// Every model, in the paper's table order.
    pub const ALL: &'static [ModelKind] = &[
        ModelKind::HighS,
        ModelKind::FastD,
        ModelKind::JointDs,
        ModelKind::LstAlloc,
        ModelKind::Ajrp,
        ModelKind::Urbanhuro,
    ];

    /// Ablations and variants: the paper's Eq. 2 reward ablations (Fig. 5), the feedback
    /// ablation, the guided variant, then routing ablations under KSubMR dispatch (not in the
    /// paper).
    pub const ABLATIONS: &'static [ModelKind] = &[
        ModelKind::UrbanhuroNoRegional,
        ModelKind::UrbanhuroNoNeighbor,
        ModelKind::UrbanhuroNoPenalty,
        ModelKind::UrbanhuroNoFeedback,
        ModelKind::UrbanhuroGuided,
        ModelKind::UrbanhuroGuidedTerritory,
        ModelKind::KsubmrRandomWalk,
        ModelKind::KsubmrTsmtc,
        ModelKind::KsubmrReassign,
        ModelKind::KsubmrShortest,
        ModelKind::KsubmrTerritory,
    ];

    /// The name used in config files and results.
    pub fn name(self) -> &'static str {
        match self {
            ModelKind::HighS => "highs",
            ModelKind::FastD => "fastd",
            ModelKind::JointDs => "jointds",
            ModelKind::LstAlloc => "lstalloc",
            ModelKind::Ajrp => "ajrp",
            ModelKind::Urbanhuro => "urbanhuro",
            ModelKind::KsubmrRandomWalk => "ksubmr-randomwalk",
            ModelKind::KsubmrTsmtc => "ksubmr-tsmtc",
            ModelKind::KsubmrReassign => "ksubmr-reassign",
            ModelKind::KsubmrShortest => "ksubmr-shortest",
            ModelKind::UrbanhuroNoRegional => "urbanhuro-no-regional",
            ModelKind::UrbanhuroNoNeighbor => "urbanhuro-no-neighbor",
            ModelKind::UrbanhuroNoPenalty => "urbanhuro-no-penalty",
            ModelKind::UrbanhuroNoFeedback => "urbanhuro-no-feedback",
            ModelKind::UrbanhuroGuided => "urbanhuro-guided",
            ModelKind::UrbanhuroGuidedTerritory => "urbanhuro-guided-territory",
            ModelKind::KsubmrTerritory => "ksubmr-territory",
        }
    }

    /// The model with this name.
    pub fn from_name(name: &str) -> Option<ModelKind> {
        ModelKind::ALL
            .iter()
            .chain(ModelKind::ABLATIONS)
            .copied()
            .find(|m| m.name() == name)
    }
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

/// The DSRQN checkpoint `kind` loads under `cfg`: `[dsrqn] checkpoint` for `urbanhuro` and
/// `urbanhuro-no-feedback` (after [`PolicyConfig::for_grid`], the network of the grid's layout),
/// the ablation's own for the Eq. 2 ablations; `None` for models without DSRQN robots, or when
/// no checkpoint is set. Runs record it (`summary.csv`'s `dsrqn_checkpoint`).
pub fn dsrqn_checkpoint(kind: ModelKind, cfg: &PolicyConfig) -> Option<&PathBuf> {
    let a = &cfg.dsrqn_ablations;
    match kind {
        ModelKind::UrbanhuroNoRegional => Some(&a.no_regional),
        ModelKind::UrbanhuroNoNeighbor => Some(&a.no_neighbor),
        ModelKind::UrbanhuroNoPenalty => Some(&a.no_penalty),
        ModelKind::Urbanhuro
        | ModelKind::UrbanhuroNoFeedback
        | ModelKind::UrbanhuroGuided
        | ModelKind::UrbanhuroGuidedTerritory => cfg.dsrqn.checkpoint.as_ref(),
        ModelKind::HighS
        | ModelKind::FastD
        | ModelKind::JointDs
        | ModelKind::LstAlloc
        | ModelKind::Ajrp
        | ModelKind::KsubmrRandomWalk
        | ModelKind::KsubmrTsmtc
        | ModelKind::KsubmrReassign
        | ModelKind::KsubmrShortest
        | ModelKind::KsubmrTerritory => None,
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
        | ModelKind::UrbanhuroNoPenalty
        | ModelKind::UrbanhuroNoFeedback
        | ModelKind::UrbanhuroGuided
        | ModelKind::UrbanhuroGuidedTerritory => {
            let checkpoint = dsrqn_checkpoint(kind, cfg);
            let router = urbanhuro_dsrqn::Dsrqn::from_checkpoint(&cfg.dsrqn, checkpoint).map_err(
                |message| BuildError {
                    model: kind.name(),
                    message,
                },
            )?;
            let router = match kind {
                ModelKind::UrbanhuroNoFeedback => router.without_feedback(),
                ModelKind::UrbanhuroGuided => router.with_guide(
                    Box::new(Reassign::new(b.reassign.clone())),
                    cfg.dsrqn.guide_bonus,
                ),
                ModelKind::UrbanhuroGuidedTerritory => router.with_guide_first(Box::new(
                    TerritorySweep::new(cfg.territory.clone()).homing(),
                )),
                _ => router,
            };
            (ksubmr(), Box::new(router))
        }
        ModelKind::KsubmrRandomWalk => (
            ksubmr(),
            Box::new(crate::routers::random_walk::RandomWalk::new(seed)),
        ),
        ModelKind::KsubmrTsmtc => (ksubmr(), Box::new(Tsmtc::new(b.tsmtc.clone()))),
        ModelKind::KsubmrReassign => (ksubmr(), Box::new(Reassign::new(b.reassign.clone()))),
        ModelKind::KsubmrShortest => (ksubmr(), Box::new(ShortestPath)),
        ModelKind::KsubmrTerritory => (
            ksubmr(),
            Box::new(TerritorySweep::new(cfg.territory.clone())),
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
    use urbanhuro_sim::Grid;

    /// The open network on grids at least `open_checkpoint_min_share` open to robots, the
    /// default one below; without an open network, the default one everywhere.
    #[test]
    fn the_network_follows_the_layout() {
        let cfg = PolicyConfig::default();
        // 1,000 cells: 4 robots are 4 per 1,000 open cells on the open grid, 8 on the half.
        let open = Grid::open(40, 25, 50.0);
        let mut half = Grid::open(40, 25, 50.0);
        half.rv_open = Some((0..1_000).map(|c| c % 2 == 0).collect());
        assert_eq!(half.cells_open_to_rvs(), 500);
        assert_eq!(open.cells_open_to_rvs(), 1_000);
        let on = |g: &Grid, c: &PolicyConfig, rvs| c.for_grid(g, rvs).dsrqn.checkpoint;
        assert_eq!(on(&open, &cfg, 4), cfg.dsrqn.open_checkpoint);
        assert_eq!(on(&half, &cfg, 4), cfg.dsrqn.checkpoint);
        assert_ne!(cfg.dsrqn.open_checkpoint, cfg.dsrqn.checkpoint);
        // The shipped pair runs the open network at any density; a density floor keeps the
        // lattice network where the fleet is sparser.
        assert_eq!(on(&open, &cfg, 1), cfg.dsrqn.open_checkpoint);
        let mut floor = cfg.clone();
        floor.dsrqn.open_checkpoint_min_density = 2.0;
        assert_eq!(on(&open, &floor, 1), cfg.dsrqn.checkpoint);
        assert_eq!(on(&open, &floor, 4), cfg.dsrqn.open_checkpoint);
        let mut at_half = cfg.clone();
        at_half.dsrqn.open_checkpoint_min_share = 0.5;
        assert_eq!(on(&half, &at_half, 4), cfg.dsrqn.open_checkpoint);
        let mut never = cfg.clone();
        never.dsrqn.open_checkpoint_min_share = 2.0;
        assert_eq!(on(&open, &never, 4), cfg.dsrqn.checkpoint);
        let mut one = cfg.clone();
        one.dsrqn.open_checkpoint = None;
        assert_eq!(on(&open, &one, 4), cfg.dsrqn.checkpoint);
        // An ensemble of lattice networks stays with the lattice network.
        let mut ens = cfg.clone();
        ens.dsrqn.ensemble = vec!["models/dsrqn-no-penalty.ckpt".into()];
        assert_eq!(ens.for_grid(&half, 4).dsrqn.ensemble, ens.dsrqn.ensemble);
        assert!(ens.for_grid(&open, 4).dsrqn.ensemble.is_empty());
    }
}
