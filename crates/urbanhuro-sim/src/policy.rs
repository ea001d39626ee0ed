//! The contract between the world and decision-making (paper Sec. III-B): the upper layer
//! `F_o` ([`DispatchPolicy`]) assigns orders, the lower layer `F_s` ([`RoutingPolicy`]) moves
//! robots and supplies the sensing value `v_s(o, d)` for robot candidates ([`SensingValue`]) —
//! the paper's hybrid reward-value feedback. Policies see `&City` only and return decisions;
//! the simulator validates every decision and records rejected ones as events.

use crate::city::City;
use crate::events::{AgentIdx, OrderIdx};
use crate::grid::Dir;

/// One dispatch decision: order `o` goes to agent `d`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Assignment {
    /// The order.
    pub order: OrderIdx,
    /// The agent.
    pub agent: AgentIdx,
}

/// A robot that can make a move now, with the moves it may take.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mover {
    /// The robot.
    pub agent: AgentIdx,
    /// Allowed moves, indexed by [`Dir::index`] (inside the grid, open, deadline-safe).
    pub mask: [bool; 8],
    /// Sub-step within the slot (0 = first move of the slot).
    pub substep: u32,
}

/// What one robot move earned (Eq. 2 location terms), reported after every sub-step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MoveFeedback {
    /// The robot.
    pub agent: AgentIdx,
    /// The move made, `None` if it stayed.
    pub dir: Option<Dir>,
    /// Whether the move was forced by deadline safety (the policy's choice was not used).
    pub forced: bool,
    /// `r_reg` of the cell entered (0 when switched off or already sensed).
    pub r_reg: f64,
    /// `r_nbr` of the cell entered (0 when switched off).
    pub r_nbr: f64,
}

/// Source of `v_s(o, d)` for robot candidates (model-spec section 5).
pub trait SensingValue {
    /// Sensing value of giving each order to each robot, one value per `(agent, order)` pair.
    /// The default is the direct route value: unsensed weight on the robot's path to the pickup
    /// and on to the drop-off — the stand-in used by routers that have no value function.
    fn rv_sensing_values(&mut self, city: &City, pairs: &[(AgentIdx, OrderIdx)]) -> Vec<f64> {
        pairs
            .iter()
            .map(|&(a, o)| {
                let spec = &city.order(o).spec;
                city.unsensed_weight_on_route(city.agent(a).cell, spec.pickup, spec.dropoff)
            })
            .collect()
    }

    /// KSubMR's net sensing value of giving each order to each robot, in cells newly sensed
    /// beyond what the robot's time would sense otherwise (`ksubmr.sensing_value = "net"`).
    /// `routes[i] = (weight, cells)` is the unsensed weight and the length in cells of pair `i`'s
    /// direct route (current cell -> pickup -> drop-off, [`City::route_sensing`]); `per_cell` is
    /// the slot's unsensed weight per route cell over all candidate routes. The default, for
    /// routers with no value function, is `weight - per_cell * cells`: the route's sensing beyond
    /// that of an average route of its length.
    fn rv_net_sensing_values(
        &mut self,
        _city: &City,
        pairs: &[(AgentIdx, OrderIdx)],
        routes: &[(f64, f64)],
        per_cell: f64,
    ) -> Vec<f64> {
        debug_assert_eq!(pairs.len(), routes.len());
        routes.iter().map(|&(w, n)| w - per_cell * n).collect()
    }
}

/// The lower layer `F_s`: moves robots, one sub-step at a time.
pub trait RoutingPolicy: SensingValue + Send {
    /// Chooses a move (or `None` to stay) for each mover, in the order given.
    fn route(&mut self, city: &City, movers: &[Mover]) -> Vec<Option<Dir>>;

    /// Called after every sub-step with what each mover's move earned. Default: ignore.
    fn feedback(&mut self, _city: &City, _moves: &[MoveFeedback]) {}

    /// Called at the end of every slot with the timeout penalties `r_pen` per robot. Default: ignore.
    fn slot_end(&mut self, _city: &City, _penalties: &[(AgentIdx, f64)]) {}
}

/// The upper layer `F_o`: assigns pending orders to agents.
pub trait DispatchPolicy: Send {
    /// Returns the assignments of this slot. `value` supplies `v_s` for robot candidates.
    fn dispatch(&mut self, city: &City, value: &mut dyn SensingValue) -> Vec<Assignment>;
}

/// A complete model: one dispatch rule and one robot router under one name.
pub struct Model {
    /// Model name as written in the results (e.g. `fastd`).
    pub name: String,
    /// Upper layer.
    pub dispatch: Box<dyn DispatchPolicy>,
    /// Lower layer.
    pub routing: Box<dyn RoutingPolicy>,
}
