//! Trajectory files: what a decoded file says is what the simulator did, slot by slot (cells,
//! states, order events, sensed cells), recording leaves the run unchanged, and damaged files
//! are errors.

use std::collections::BTreeSet;
use std::path::Path;
use urbanhuro_experiment::runner::{run_sweep, Quiet};
use urbanhuro_experiment::scenario::build_scenario;
use urbanhuro_experiment::trajectory::{
    OrderEventKind, RunLabel, Trajectory, TrajectoryRecorder, CARRYING, IDLE, OFF_DUTY, TO_PICKUP,
};
use urbanhuro_experiment::ExperimentConfig;
use urbanhuro_policy::ModelKind;
use urbanhuro_sim::{Event, OrderState, Simulator};

fn tiny(overrides: &[&str]) -> ExperimentConfig {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../experiments/tiny.toml");
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    ExperimentConfig::load(&path, &o).expect("tiny.toml loads")
}

/// What the simulator's state and events say about one slot, computed here independently of
/// the recorder.
struct Seen {
    cells: Vec<u32>,
    states: Vec<u8>,
    events: Vec<(OrderEventKind, u32, Option<u32>)>,
    sensed: Vec<u32>,
}

fn seen(sim: &Simulator) -> Seen {
    let city = sim.city();
    let states = city
        .agents
        .iter()
        .map(|a| {
            let on_board = a
                .orders
                .iter()
                .filter(|&&o| matches!(city.orders[o as usize].state, OrderState::PickedUp(_)))
                .count();
            match (a.on_duty || !a.orders.is_empty(), a.orders.len(), on_board) {
                (false, _, _) => OFF_DUTY,
                (true, 0, _) => IDLE,
                (true, _, 0) => TO_PICKUP,
                _ => CARRYING,
            }
        })
        .collect();
    let mut events = Vec::new();
    let mut sensed = BTreeSet::new();
    for e in sim.events() {
        match *e {
            Event::OrderAssigned { order, agent, .. } => {
                events.push((OrderEventKind::Assigned, order, Some(agent)))
            }
            Event::OrderPickedUp { order, agent, .. } => {
                events.push((OrderEventKind::PickedUp, order, Some(agent)))
            }
            Event::OrderDelivered {
                order,
                agent,
                delay_min,
                ..
            } => events.push((
                if delay_min > 0 {
                    OrderEventKind::DeliveredLate
                } else {
                    OrderEventKind::DeliveredOnTime
                },
                order,
                Some(agent),
            )),
            Event::OrderOverdue { order, agent, .. } => {
                events.push((OrderEventKind::Overdue, order, agent))
            }
            Event::OrderCancelled { order, .. } => {
                events.push((OrderEventKind::Cancelled, order, None))
            }
            Event::Sensed { cell, .. } => {
                sensed.insert(cell);
            }
            _ => {}
        }
    }
    Seen {
        cells: city.agents.iter().map(|a| a.cell).collect(),
        states,
        events,
        sensed: sensed.into_iter().collect(),
    }
}

#[test]
fn a_decoded_file_is_what_the_simulator_did() {
    let cfg = tiny(&["sim.duration_min=90", "sim.start_minute=660"]);
    let rvs = 30;
    let scenario = build_scenario(&cfg, 1, rvs).unwrap();
    let mut sim = Simulator::new(&scenario, rvs, cfg.sim.clone(), cfg.reward.clone()).unwrap();
    let mut model = urbanhuro_policy::build(ModelKind::Urbanhuro, &cfg.policy, 1).unwrap();
    let label = RunLabel {
        model: "urbanhuro".into(),
        rvs: rvs as u64,
        seed: 1,
    };
    let initial: Vec<u32> = sim.city().agents.iter().map(|a| a.cell).collect();
    let mut rec = TrajectoryRecorder::new(&sim, &label);
    let mut slots = Vec::new();
    while !sim.is_done() {
        sim.step(&mut model);
        rec.observe(&sim);
        slots.push(seen(&sim));
    }
    let bytes = rec.finish();
    let t = Trajectory::decode(&bytes).unwrap();
    assert_eq!(t.label, label);
    assert_eq!((t.start, t.frames.len()), (660, 90));
    assert_eq!(
        (t.width, t.height),
        (sim.city().grid.width, sim.city().grid.height)
    );
    assert_eq!(t.couriers as usize, sim.city().n_couriers);
    assert_eq!(t.robots as usize, rvs);
    assert_eq!(t.memory_min, cfg.sim.sensing_memory_min);
    assert_eq!(t.initial, initial);
    let orders = &sim.city().orders;
    assert_eq!(t.orders.len(), orders.len());
    for (a, b) in t.orders.iter().zip(orders) {
        assert_eq!(
            (a.created, a.pickup, a.dropoff, a.deadline),
            (
                b.spec.created,
                b.spec.pickup,
                b.spec.dropoff,
                b.spec.deadline
            )
        );
    }
    let open = (0..sim.city().grid.len() as u32).filter(|&c| sim.city().grid.open_to_any(c));
    assert_eq!(
        t.open.iter().filter(|&&o| o).count(),
        open.count(),
        "open cells"
    );
    let mut moved = 0;
    let mut kinds = BTreeSet::new();
    for (k, (f, s)) in t.frames.iter().zip(&slots).enumerate() {
        assert_eq!(f.cells, s.cells, "cells of frame {k}");
        assert_eq!(f.states, s.states, "states of frame {k}");
        assert_eq!(f.events, s.events, "order events of frame {k}");
        assert_eq!(f.sensed, s.sensed, "sensed cells of frame {k}");
        let prev = if k == 0 {
            &t.initial
        } else {
            &t.frames[k - 1].cells
        };
        moved += f.cells.iter().zip(prev).filter(|(a, b)| a != b).count();
        kinds.extend(f.events.iter().map(|e| e.0 as u8));
    }
    // The run is not degenerate: agents move and orders go through their life.
    assert!(moved > 1000, "{moved} moves");
    for k in [OrderEventKind::Assigned, OrderEventKind::PickedUp] {
        assert!(kinds.contains(&(k as u8)), "{k:?} never seen");
    }
    assert!(t.frames.iter().any(|f| f.states.contains(&CARRYING)));

    // Damage: truncated, foreign, and a flipped byte inside the gzip member.
    assert!(Trajectory::decode(&bytes[..bytes.len() / 2]).is_err());
    assert!(Trajectory::decode(b"not gzip at all").is_err());
    let mut flipped = bytes.clone();
    let mid = flipped.len() / 2;
    flipped[mid] ^= 0x55;
    assert!(Trajectory::decode(&flipped).is_err());
}

#[test]
fn recording_trajectories_changes_no_record() {
    let base = [
        "sim.duration_min=40",
        "sweep.rvs=[20]",
        "sweep.seeds=[1]",
        r#"sweep.models=["fastd","urbanhuro"]"#,
    ];
    let plain = run_sweep(&tiny(&base), 1, &Quiet).unwrap();
    let mut with: Vec<&str> = base.to_vec();
    with.push("record.trajectories=true");
    let recorded = run_sweep(&tiny(&with), 1, &Quiet).unwrap();
    for (a, b) in plain.iter().zip(&recorded) {
        assert!(a.trajectory.is_none());
        assert_eq!(a.outcome.event_hash, b.outcome.event_hash);
        assert_eq!(a.outcome.metrics, b.outcome.metrics);
        let t = Trajectory::decode(b.trajectory.as_ref().expect("recorded")).unwrap();
        assert_eq!(t.frames.len(), 40);
        assert_eq!(t.label.model, b.spec.model.name());
    }
}
