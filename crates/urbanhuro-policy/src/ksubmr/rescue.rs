//! Graceful overload (beyond the paper; `ksubmr.rescue`, on by default under every rule set):
//! no order is left to be cancelled while an agent that may take it is free.
//!
//! The slot objective (Eq. 3) values an order by its Eq. 1 reward and its sensing value; it does
//! not see that an order left pending is eventually cancelled, and its candidates are the `K`
//! nearest available agents within `ksubmr.max_candidate_minutes`. When agents are scarce,
//! every agent freed in a slot goes to a fresh order it can still serve on time, an order that is
//! already late is passed over slot after slot, and an order with no candidate in reach waits
//! while agents farther away stand idle, until both are cancelled: on MDRPLIB instances under
//! the benchmark's rules UrbanHuRo left 8 % of the orders undelivered where FastD, oldest order
//! first, left 0.1 %; on the default box at 1,000 couriers at noon it cancelled 797 orders a day
//! (seeds 101-110) and had 83.1 overdue orders an hour against FastD's 68.1. Two steps:
//!
//! - [`rescue`], before the solve: each pending order whose deadline has passed (oldest first)
//!   goes to the available agent, among its `ksubmr.candidates` nearest at any distance that may
//!   take it ([`City::can_take_with`]), with the earliest estimated handover (least lateness;
//!   ties to the lower agent index); an agent takes at most one such order per slot and then
//!   sits out the slot's solve.
//! - [`fallback`], after the solve: each pending order the solve left unassigned (oldest first)
//!   goes the same way to an agent the slot has not assigned: the agent that loses least, since
//!   Eq. 1's reward falls with the handover's lateness.
//!
//! An order the solve could serve is untouched, so a run in which every order finds a candidate
//! and no order is pending past its deadline is bit-identical with and without it. The measured
//! choice (seeds 101-110 and the shared even-seed MDRPLIB instances) is in DESIGN.md, "KSubMR
//! under scarcity".

use super::config::KsubmrConfig;
use urbanhuro_sim::{AgentIdx, Assignment, City, OrderIdx};

/// The rescue assignments of this slot, in pending order.
pub fn rescue(city: &City, cfg: &KsubmrConfig) -> Vec<Assignment> {
    let mut out = Vec::new();
    give_out(city, cfg, &mut out, |o| {
        city.order(o).spec.deadline < city.now
    });
    out
}

/// After the solve: each pending order the solve left unassigned, oldest first, goes to the
/// available agent not assigned this slot (among its `ksubmr.candidates` nearest at any
/// distance, plus one per agent already taken) with the earliest estimated handover.
pub fn fallback(city: &City, cfg: &KsubmrConfig, taken: &mut Vec<Assignment>) {
    give_out(city, cfg, taken, |_| true);
}

/// Gives each pending order outside `taken` that `wanted` picks, oldest first, to the soonest
/// free agent ([`soonest_free`]), appending to `taken`.
fn give_out(
    city: &City,
    cfg: &KsubmrConfig,
    taken: &mut Vec<Assignment>,
    wanted: impl Fn(OrderIdx) -> bool,
) {
    for &o in city.pending() {
        if !wanted(o) || taken.iter().any(|t| t.order == o) {
            continue;
        }
        if let Some(agent) = soonest_free(city, cfg, o, taken) {
            taken.push(Assignment { order: o, agent });
        }
    }
}

/// The available agent outside `taken` that may take `o` and hands it over soonest (ties to the
/// lower agent index).
fn soonest_free(
    city: &City,
    cfg: &KsubmrConfig,
    o: OrderIdx,
    taken: &[Assignment],
) -> Option<AgentIdx> {
    let k = cfg.candidates as usize + taken.len();
    city.nearest_available(city.order(o).spec.pickup, k, f64::INFINITY)
        .into_iter()
        .filter(|n| {
            !taken.iter().any(|t| t.agent == n.agent) && city.can_take_with(n.agent, &[], o)
        })
        .map(|n| (city.estimated_delivery_min(n.agent, o), n.agent))
        .filter(|(m, _)| m.is_finite())
        .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)))
        .map(|(_, a)| a)
}
