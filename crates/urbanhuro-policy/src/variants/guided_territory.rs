//! UrbanHuRo guided by the territory sweep (beyond the paper; the model
//! `urbanhuro-guided-territory`): the same DSRQN network, KSubMR dispatch and value feedback as
//! `urbanhuro`, but each robot takes the territory sweep's move first
//! ([`crate::variants::territory_sweep`], with robots that have nothing left to sense heading
//! home), and the network moves the others.
//!
//! After the network's fixed moves (late orders' shortest paths, robots with no allowed move;
//! [`Dsrqn::fixed_moves`]), every robot the sweep has an allowed move for takes it, in mover
//! order, unless a robot before it claimed that cell; the network is evaluated for, and assigns,
//! only the robots left ([`Dsrqn::route_rest`]). The value fed back to dispatch is the network's
//! alone. It is the limit of a bonus on the guide's move above every Q-value difference (the
//! bonus of 100 the first version used, chosen on seeds 101-110 from 1, 3 and 100), without the
//! forward passes such a bonus makes useless.
//!
//! Measured (default city, Table I seeds 1-3, `docs/results/table1.md`): it covers as much as
//! `ksubmr-territory` (1.068x the best baseline at 500 robots, 100.0 % of the ceiling from 1,000)
//! with 1.5-1.7 overdue orders per hour and UrbanHuRo's courier income.

use crate::variants::territory_sweep::TerritorySweep;
use urbanhuro_dsrqn::router::Claims;
use urbanhuro_dsrqn::Dsrqn;
use urbanhuro_sim::{
    AgentIdx, City, Dir, MoveFeedback, Mover, OrderIdx, RoutingPolicy, SensingValue,
};

/// DSRQN with the territory sweep's moves taken first.
pub struct GuidedTerritory {
    dsrqn: Dsrqn,
    sweep: TerritorySweep,
    claims: Claims,
}

impl GuidedTerritory {
    /// The network `dsrqn` guided by `sweep` (made to head home, [`TerritorySweep::homing`]).
    pub fn new(dsrqn: Dsrqn, sweep: TerritorySweep) -> GuidedTerritory {
        GuidedTerritory {
            dsrqn,
            sweep: sweep.homing(),
            claims: Claims::default(),
        }
    }
}

/// Makes the sweep's allowed move the fixed move of every mover not yet `fixed`, in mover order,
/// unless its target cell is claimed by a fixed mover or a guided one before it.
fn take_guide_moves(
    city: &City,
    movers: &[Mover],
    moves: &[Option<Dir>],
    fixed: &mut [Option<Option<usize>>],
    claims: &mut Claims,
) {
    let g = &city.grid;
    let target = |i: usize, k: usize| {
        g.neighbour(city.agent(movers[i].agent).cell, Dir::ALL[k])
            .expect("an allowed move stays on the grid")
    };
    claims.begin(g.len());
    for (i, f) in fixed.iter().enumerate() {
        if let Some(Some(k)) = *f {
            claims.claim(target(i, k));
        }
    }
    for (i, m) in movers.iter().enumerate() {
        let Some(k) = moves.get(i).copied().flatten().map(Dir::index) else {
            continue;
        };
        if fixed[i].is_some() || !m.mask[k] {
            continue;
        }
        let t = target(i, k);
        if !claims.is_claimed(t) {
            claims.claim(t);
            fixed[i] = Some(Some(k));
        }
    }
}

impl SensingValue for GuidedTerritory {
    fn rv_sensing_values(&mut self, city: &City, pairs: &[(AgentIdx, OrderIdx)]) -> Vec<f64> {
        self.dsrqn.rv_sensing_values(city, pairs)
    }

    fn rv_net_sensing_values(
        &mut self,
        city: &City,
        pairs: &[(AgentIdx, OrderIdx)],
        routes: &[(f64, f64)],
        per_cell: f64,
    ) -> Vec<f64> {
        self.dsrqn
            .rv_net_sensing_values(city, pairs, routes, per_cell)
    }
}

impl RoutingPolicy for GuidedTerritory {
    fn route(&mut self, city: &City, movers: &[Mover]) -> Vec<Option<Dir>> {
        let mut fixed = self.dsrqn.fixed_moves(city, movers);
        let moves = self.sweep.route(city, movers);
        take_guide_moves(city, movers, &moves, &mut fixed, &mut self.claims);
        self.dsrqn.route_rest(city, movers, &fixed)
    }

    fn feedback(&mut self, city: &City, moves: &[MoveFeedback]) {
        self.sweep.feedback(city, moves);
    }

    fn slot_end(&mut self, city: &City, penalties: &[(AgentIdx, f64)]) {
        self.sweep.slot_end(city, penalties);
    }
}
