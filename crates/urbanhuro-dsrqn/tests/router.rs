//! The DSRQN state and the sub-step assignment of moves: robots of one sub-step never step into
//! the same cell while another is open, the state does not say where on the map a robot is, a
//! hypothetical state equals the real state of a robot standing there, and the no-feedback
//! router feeds no value back.

use rand::SeedableRng;
use urbanhuro_dsrqn::features::{Featurizer, N_FEATURES};
use urbanhuro_dsrqn::network::{Arch, Mlp, N_ACTIONS};
use urbanhuro_dsrqn::router::{assign_moves, Claims};
use urbanhuro_dsrqn::Dsrqn;
use urbanhuro_sim::*;

fn scenario(w: u32, h: u32, starts: Vec<CellId>) -> Scenario {
    Scenario {
        name: "open".into(),
        grid: Grid::open(w, h, 50.0),
        orders: vec![OrderSpec {
            id: 0,
            created: 0,
            pickup: 0,
            dropoff: 1,
            deadline: 60,
            fee: 5.0,
            ready: 0,
        }],
        couriers: vec![],
        rv_starts: starts,
        environment: Environment::default(),
        mdrp: None,
    }
}

fn sim(sc: &Scenario) -> Simulator {
    let cfg = SimConfig {
        duration_min: 10,
        ..Default::default()
    };
    Simulator::new(sc, sc.rv_starts.len(), cfg, RewardConfig::default()).unwrap()
}

fn dir_index(dx: i32, dy: i32) -> usize {
    Dir::ALL.iter().position(|d| d.delta() == (dx, dy)).unwrap()
}

fn all_moves(city: &City, a: AgentIdx) -> Mover {
    Mover {
        agent: a,
        mask: urbanhuro_dsrqn::router::open_moves(city, city.agent(a).cell),
        substep: 0,
    }
}

#[test]
fn two_robots_after_one_cell_take_different_cells() {
    // Robots at (4, 4) and (6, 4) both value the cell between them, (5, 4), most.
    let g = Grid::open(10, 10, 50.0);
    let sc = scenario(10, 10, vec![g.cell(4, 4).unwrap(), g.cell(6, 4).unwrap()]);
    let s = sim(&sc);
    let city = s.city();
    let movers: Vec<Mover> = city.robots().map(|a| all_moves(city, a)).collect();
    let mut q = vec![0.0f32; movers.len() * N_ACTIONS];
    q[dir_index(1, 0)] = 2.0; // the first robot: east, its best
    q[dir_index(0, 1)] = 1.0; // then north
    q[N_ACTIONS + dir_index(-1, 0)] = 3.0; // the second: west, a better value than the first's
    q[N_ACTIONS + dir_index(0, -1)] = 0.5;
    let fixed = vec![None; movers.len()];
    let mut claims = Claims::default();
    let target = |i: usize, k: usize| {
        g.neighbour(city.agent(movers[i].agent).cell, Dir::ALL[k])
            .unwrap()
    };

    let turn = assign_moves(city, &movers, &q, &fixed, &mut claims);
    // The second robot has the higher value, chooses first and keeps (5, 4); the first takes
    // its next best move.
    assert_eq!(turn[1], Some(dir_index(-1, 0)));
    assert_eq!(turn[0], Some(dir_index(0, 1)));
    assert_ne!(target(0, turn[0].unwrap()), target(1, turn[1].unwrap()));

    // A move fixed in advance (exploration) claims its cell first.
    let fixed = vec![Some(Some(dir_index(1, 0))), None];
    let turn = assign_moves(city, &movers, &q, &fixed, &mut claims);
    assert_eq!(turn[0], Some(dir_index(1, 0)));
    assert_eq!(turn[1], Some(dir_index(0, -1)));
}

#[test]
fn the_state_does_not_say_where_on_the_map_the_robot_is() {
    // Two lone robots 45 cells apart (a whole number of blocks at every scale) in an open,
    // unsensed city see the same surroundings; with layout 1 their x coordinates differed.
    let g = Grid::open(200, 200, 50.0);
    let mut states = Vec::new();
    for cell in [
        g.cell(50, 60).unwrap(),
        g.cell(95, 60).unwrap(),
        g.cell(50, 105).unwrap(),
    ] {
        let sc = scenario(200, 200, vec![cell]);
        let s = sim(&sc);
        let mut f = Featurizer::new();
        f.prepare(s.city());
        let mut x = Vec::new();
        f.features(s.city(), s.city().robots().start, &mut x);
        assert_eq!(x.len(), N_FEATURES);
        states.push(x);
    }
    assert_eq!(states[0], states[1]);
    assert_eq!(states[0], states[2]);
}

#[test]
fn a_hypothetical_state_is_the_state_of_a_robot_standing_there() {
    // `features_at(g)` is the input of V_reg(g): it must be a state training can show, the
    // state of the same robot standing in g.
    let g = Grid::open(120, 120, 50.0);
    let (here, there) = (g.cell(30, 30).unwrap(), g.cell(77, 41).unwrap());
    let s_here = sim(&scenario(120, 120, vec![here]));
    let s_there = sim(&scenario(120, 120, vec![there]));
    let mut f = Featurizer::new();
    f.prepare(s_here.city());
    let mut hypo = Vec::new();
    f.features_at(
        s_here.city(),
        s_here.city().robots().start,
        there,
        &mut hypo,
    );
    let mut f2 = Featurizer::new();
    f2.prepare(s_there.city());
    let mut real = Vec::new();
    f2.features(s_there.city(), s_there.city().robots().start, &mut real);
    assert_eq!(hypo, real);
}

#[test]
fn the_no_feedback_router_feeds_back_nothing() {
    let g = Grid::open(20, 20, 50.0);
    let sc = scenario(20, 20, vec![g.cell(3, 3).unwrap(), g.cell(15, 12).unwrap()]);
    let s = sim(&sc);
    let city = s.city();
    let mlp = Mlp::init(
        Arch {
            input: N_FEATURES,
            hidden: 16,
        },
        &mut rand_chacha::ChaCha8Rng::seed_from_u64(3),
    );
    let pairs: Vec<(AgentIdx, OrderIdx)> = city.robots().map(|a| (a, 0)).collect();
    let routes = vec![(12.0, 20.0), (3.0, 30.0)];
    let mut with = Dsrqn::new(mlp.clone());
    let gross = with.rv_sensing_values(city, &pairs);
    let net = with.rv_net_sensing_values(city, &pairs, &routes, 0.5);
    assert!(gross.iter().chain(&net).all(|v| v.is_finite()));
    assert!(
        gross.iter().any(|&v| v != 0.0),
        "a random network values moves"
    );
    let mut without = Dsrqn::new(mlp).without_feedback();
    assert_eq!(without.rv_sensing_values(city, &pairs), vec![0.0; 2]);
    assert_eq!(
        without.rv_net_sensing_values(city, &pairs, &routes, 0.5),
        vec![0.0; 2]
    );
}
