//! KSubMR: MapReduce-based k-submodular order dispatch, the upper layer of UrbanHuRo
//! (paper Sec. III-B.2, Eqs. 3-7 and 13-14, Algorithms 1-2; model-spec section 5).
//!
//! Per slot: candidate pairs from the spatial index with scores `r(o, d) = r_d + lambda v_s`
//! ([`candidates`]); the objective `R_d(S) + V(S) (1 - rho(S))` with incremental gains
//! ([`objective`]); the map round, Top-N on `M` logical partitions in parallel ([`top_n`]); the
//! reduce round, threshold greedy with capacities ([`threshold`]), a fill pass and RandGreeDi's
//! safeguard ([`solve`]). [`exact`] is the exact reference for the modular case (the benchmark
//! instance and report are in the `urbanhuro-bench` crate). [`rescue`] (beyond the paper) gives
//! orders already past their deadline to the agents that hand them over soonest before the
//! solve, and the orders the solve left unassigned to the free agents after it.
//!
//! **Robot values.** In the `urbanhuro` model the robots' `v_s` comes from the DSRQN router's
//! [`urbanhuro_sim::SensingValue`] (`V_reg` differences, `urbanhuro_dsrqn::router`); the
//! `ksubmr-*` models pair KSubMR with another router and take that router's value, by default the
//! simulator's direct-route stand-in (unsensed weight on the robot's direct path to the pickup
//! and on to the drop-off).
//!
//! Reference: Mirzasoleiman et al., "Distributed submodular maximization" (NeurIPS 2013 / JMLR
//! 2016) for the two-round scheme; Barbosa et al. (RandGreeDi) for the safeguard; Ohsaka & Yoshida
//! (2015) for k-submodular threshold greedy.

pub mod candidates;
pub mod config;
pub mod exact;
pub mod instance;
pub mod objective;
pub mod rescue;
pub mod solve;
pub mod split;
pub mod threshold;
pub mod top_n;

pub use config::{KernelShape, KsubmrConfig, PlanSlack};
pub use exact::{exact_modular, ExactSolution};
pub use instance::{InstOrder, Instance, Pair};
pub use objective::Objective;
pub use solve::{solve, Solution, SolveStats};
pub use split::{map_task, PartitionResult, PartitionTask, Split};
pub use top_n::partition_of;

use std::sync::Arc;
use urbanhuro_sim::{Assignment, City, DispatchPolicy, SensingValue};

/// Something that solves one KSubMR round, as [`solve`] does: the in-process [`solve`] by
/// default, the timely dataflow of `urbanhuro-distributed` in cluster mode (given at construction,
/// [`Ksubmr::with_solver`], through `models::build_with_solver`). An implementation
/// must return exactly what [`solve`] returns for the same instance and configuration; it cannot
/// return an error (a failed cluster panics with its message, which ends the run).
pub trait RoundSolver: Send + Sync {
    /// KSubMR on `inst` (checked).
    fn solve_round(&self, inst: Arc<Instance>, cfg: &KsubmrConfig) -> Solution;
}

/// The KSubMR dispatch policy.
pub struct Ksubmr {
    cfg: KsubmrConfig,
    solver: Option<Arc<dyn RoundSolver>>,
}

impl Ksubmr {
    /// A policy with these parameters (validated by the caller; see [`KsubmrConfig::validate`]).
    /// Rounds go to the in-process [`solve`].
    pub fn new(cfg: KsubmrConfig) -> Ksubmr {
        Ksubmr { cfg, solver: None }
    }

    /// A policy whose rounds always go to `solver`.
    pub fn with_solver(cfg: KsubmrConfig, solver: Arc<dyn RoundSolver>) -> Ksubmr {
        Ksubmr {
            cfg,
            solver: Some(solver),
        }
    }
    /// The slot's solve on `ci` (the rounds, the joint guard and, under MDRP rules, the bundle
    /// guard), as world assignments; none when `ci` has no pair.
    fn solve_slot(&self, city: &City, ci: candidates::CityInstance) -> Vec<Assignment> {
        if ci.inst.pairs.is_empty() {
            return Vec::new();
        }
        let inst = Arc::new(ci.inst);
        let sol = match &self.solver {
            Some(s) => s.solve_round(Arc::clone(&inst), &self.cfg),
            None => solve(&inst, &self.cfg),
        };
        let chosen = if self.cfg.joint_guard {
            let (kept, left) =
                candidates::joint_guard(city, &inst, &ci.orders, &ci.agents, &sol.pairs, &self.cfg);
            if left > 0 {
                tracing::debug!(
                    t = city.now,
                    left,
                    "joint deadline guard left orders pending"
                );
            }
            kept
        } else {
            sol.pairs
        };
        let chosen = if city.mdrp().is_some() {
            candidates::bundle_guard(city, &inst, &ci.orders, &ci.agents, &chosen)
        } else {
            chosen
        };
        chosen
            .iter()
            .map(|&p| {
                let q = &inst.pairs[p];
                Assignment {
                    order: ci.orders[q.order as usize],
                    agent: ci.agents[q.agent as usize],
                }
            })
            .collect()
    }
}

impl DispatchPolicy for Ksubmr {
    fn dispatch(&mut self, city: &City, value: &mut dyn SensingValue) -> Vec<Assignment> {
        if city.pending().is_empty() {
            return Vec::new();
        }
        let rescued = if self.cfg.rescue {
            rescue::rescue(city, &self.cfg)
        } else {
            Vec::new()
        };
        let ci = candidates::build_instance_without(city, value, &self.cfg, &rescued);
        let mut out = self.solve_slot(city, ci);
        out.extend(rescued);
        if self.cfg.rescue {
            rescue::fallback(city, &self.cfg, &mut out);
        }
        if self.cfg.bundle_fill && city.mdrp().is_some() {
            candidates::bundle_fill(city, &self.cfg, &mut out);
        }
        out.sort_unstable();
        out
    }
}
