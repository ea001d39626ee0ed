//! Hand-built toy cities for the baseline and router unit tests: an open grid of 50 m cells,
//! couriers, robots and orders placed by hand, cell weights set per cell (weight 0 = nothing to
//! sense there), and helpers that step a simulator and read back the assignments.

use crate::routers::shortest::ShortestPath;
use urbanhuro_sim::{
    AgentIdx, CellId, City, CourierSpec, DispatchPolicy, Environment, Event, Grid, Model, Mover,
    OrderIdx, OrderSpec, RewardConfig, RoutingPolicy, Scenario, SimConfig, Simulator,
};

/// A toy city under construction.
pub struct Toy {
    pub grid: Grid,
    pub orders: Vec<OrderSpec>,
    pub couriers: Vec<CourierSpec>,
    pub robots: Vec<CellId>,
}

impl Toy {
    /// An open `w x h` grid with every weight 1.
    pub fn new(w: u32, h: u32) -> Toy {
        Toy {
            grid: Grid::open(w, h, 50.0),
            orders: Vec::new(),
            couriers: Vec::new(),
            robots: Vec::new(),
        }
    }

    /// The cell at column `x`, row `y`.
    pub fn at(&self, x: i32, y: i32) -> CellId {
        self.grid.cell(x, y).expect("toy cell inside the grid")
    }

    /// Sets every cell's weight from `f(x, y)`.
    pub fn weights(mut self, f: impl Fn(i32, i32) -> f32) -> Toy {
        let w = (0..self.grid.len() as CellId)
            .map(|c| {
                let (x, y) = self.grid.xy(c);
                f(x, y)
            })
            .collect();
        self.grid.weight = Some(w);
        self
    }

    /// A courier at `(x, y)` on duty from minute `on`.
    pub fn courier(mut self, x: i32, y: i32, on: u32) -> Toy {
        let start = self.at(x, y);
        let id = self.couriers.len() as u64;
        self.couriers.push(CourierSpec {
            id,
            on,
            off: 10_000,
            start,
        });
        self
    }

    /// A robot at `(x, y)`.
    pub fn robot(mut self, x: i32, y: i32) -> Toy {
        let c = self.at(x, y);
        self.robots.push(c);
        self
    }

    /// An order created at `created` from `p` to `d`, due `promise` minutes later.
    pub fn order(mut self, created: u32, p: (i32, i32), d: (i32, i32), promise: u32) -> Toy {
        let id = self.orders.len() as u64;
        let (pickup, dropoff) = (self.at(p.0, p.1), self.at(d.0, d.1));
        self.orders.push(OrderSpec {
            id,
            created,
            pickup,
            dropoff,
            deadline: created + promise,
            fee: 5.0,
            ready: created,
        });
        self
    }

    /// A simulator of this city from minute 0 for `minutes` slots.
    pub fn sim(&self, minutes: u32) -> Simulator {
        let scenario = Scenario {
            name: "toy".into(),
            grid: self.grid.clone(),
            orders: self.orders.clone(),
            couriers: self.couriers.clone(),
            rv_starts: self.robots.clone(),
            environment: Environment::default(),
            mdrp: None,
        };
        let cfg = SimConfig {
            start_minute: 0,
            duration_min: minutes,
            ..Default::default()
        };
        Simulator::new(&scenario, self.robots.len(), cfg, RewardConfig::default())
            .expect("valid toy")
    }
}

/// The baselines' two-courier city: courier 0 far west on a valuable side (weight 1 west of
/// x = 20, 3 east of it), courier 1 near on the east; pickup (20, 10), drop-off (20, 12).
pub fn west_east() -> Toy {
    Toy::new(41, 21)
        .weights(|x, _| if x >= 20 { 3.0 } else { 1.0 })
        .courier(0, 10, 0)
        .courier(24, 10, 0)
        .order(0, (20, 10), (20, 12), 40)
}

/// Robot `a` as the router sees it at the start of a slot (its move mask with no time used).
pub fn mover(city: &City, a: AgentIdx) -> Mover {
    Mover {
        agent: a,
        mask: city.rv_move_mask(a, 0.0),
        substep: 0,
    }
}

/// A model of `dispatch` with shortest-path robots.
pub fn with_shortest(dispatch: impl DispatchPolicy + 'static) -> Model {
    with_router(dispatch, ShortestPath)
}

/// A model of `dispatch` and `routing`.
pub fn with_router(
    dispatch: impl DispatchPolicy + 'static,
    routing: impl RoutingPolicy + 'static,
) -> Model {
    Model {
        name: "test".into(),
        dispatch: Box::new(dispatch),
        routing: Box::new(routing),
    }
}

/// Steps `n` slots and returns every assignment made, in order, asserting no rejected decision.
pub fn assignments(sim: &mut Simulator, model: &mut Model, n: u32) -> Vec<(OrderIdx, AgentIdx)> {
    let mut out = Vec::new();
    for _ in 0..n {
        sim.step(model);
        for e in sim.events() {
            match e {
                Event::OrderAssigned { order, agent, .. } => out.push((*order, *agent)),
                Event::Rejected { .. } => panic!("rejected decision: {e:?}"),
                _ => {}
            }
        }
    }
    out
}
