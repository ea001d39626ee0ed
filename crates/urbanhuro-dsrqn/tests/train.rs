//! Training, checkpoint and resume tests on a tiny city with a nearest-agent dispatch.

use std::path::Path;
use urbanhuro_data::synthetic::{generate, SyntheticConfig};
use urbanhuro_dsrqn::checkpoint::{export_weights, load_any_train_state, TrainState};
use urbanhuro_dsrqn::train::{config_hash, NoObserver};
use urbanhuro_dsrqn::{load_policy, train, CheckpointError, Dsrqn, TrainConfig, TrainOptions};
use urbanhuro_sim::{
    run_to_end, Assignment, City, DispatchPolicy, Model, RewardConfig, Scenario, SensingValue,
    SimConfig, Simulator,
};

/// Each pending order to the nearest available agent (greedy, in order).
struct Nearest;
impl DispatchPolicy for Nearest {
    fn dispatch(&mut self, city: &City, value: &mut dyn SensingValue) -> Vec<Assignment> {
        let mut used = std::collections::BTreeMap::new();
        let mut out = Vec::new();
        let mut rv_pairs = Vec::new();
        for &o in city.pending() {
            let p = city.order(o).spec.pickup;
            for nb in city.nearest_available(p, 4, 30.0) {
                let n = used.entry(nb.agent).or_insert(0u32);
                if *n < city.spare_capacity(nb.agent) {
                    *n += 1;
                    out.push(Assignment {
                        order: o,
                        agent: nb.agent,
                    });
                    if nb.agent as usize >= city.n_couriers {
                        rv_pairs.push((nb.agent, o));
                    }
                    break;
                }
            }
        }
        // Exercise the sensing-value path (as KSubMR does).
        let v = value.rv_sensing_values(city, &rv_pairs);
        assert_eq!(v.len(), rv_pairs.len());
        assert!(v.iter().all(|x| x.is_finite()));
        out
    }
}

/// The tiny city on the 200 m street lattice (the default city's layout until the sensing box).
fn scenario() -> Scenario {
    city(200.0)
}

/// The tiny city with streets every `street_spacing_m` (0: the open grid).
fn city(street_spacing_m: f64) -> Scenario {
    let cfg = SyntheticConfig {
        sensing_width_m: 0.0,
        sensing_height_m: 0.0,
        width_m: 3_000.0,
        height_m: 3_000.0,
        orders_per_day: 2_000,
        restaurants: 40,
        hotspots: 4,
        hotspot_spread_m: 600.0,
        street_spacing_m,
        ..Default::default()
    };
    let supply = urbanhuro_data::supply::CourierSupply {
        couriers_at_noon: Some(30),
        ..Default::default()
    };
    generate(&cfg, &supply, 50.0, 7, 20).expect("tiny city")
}

fn tiny_cfg(episodes: u32) -> TrainConfig {
    TrainConfig {
        hidden: 32,
        replay_capacity: 4_000,
        batch_size: 32,
        lr: 1e-3,
        target_sync_steps: 50,
        eps_decay_transitions: 2_000,
        learning_starts: 200,
        train_every: 4,
        episodes,
        episode_minutes: 15,
        episode_starts: vec![600, 700],
        fleets: vec![20],
        learn_rvs: 0,
        loose_mask_every: 0,
        seed: 3,
        ..Default::default()
    }
}

/// The configuration hash of `cfg` on `sc` with the default `[sim]` and `[reward]`.
fn default_hash(cfg: &TrainConfig, sc: &Scenario) -> u64 {
    config_hash(
        cfg,
        std::slice::from_ref(sc),
        &SimConfig::default(),
        &RewardConfig::default(),
    )
}

fn run(
    cfg: &TrainConfig,
    sc: &Scenario,
    dir: &Path,
    resume: bool,
) -> urbanhuro_dsrqn::TrainOutcome {
    run_on(std::slice::from_ref(sc), cfg, dir, resume)
}

/// Trains on one scenario per layout.
fn run_on(
    scenarios: &[Scenario],
    cfg: &TrainConfig,
    dir: &Path,
    resume: bool,
) -> urbanhuro_dsrqn::TrainOutcome {
    try_run_on(scenarios, cfg, dir, resume).expect("training runs")
}

/// [`run_on`] that returns the training's error.
fn try_run_on(
    scenarios: &[Scenario],
    cfg: &TrainConfig,
    dir: &Path,
    resume: bool,
) -> Result<urbanhuro_dsrqn::TrainOutcome, urbanhuro_dsrqn::TrainError> {
    train(
        cfg,
        scenarios,
        &SimConfig::default(),
        &RewardConfig::default(),
        &|_| Box::new(Nearest),
        &TrainOptions {
            out_dir: dir.to_path_buf(),
            resume,
        },
        &mut NoObserver,
    )
}

/// The router of `mlp` runs a 30-minute window of `sc` with 20 robots in the paper's
/// (sliding-memory) simulation, moves robots and never makes a rejected move.
fn routes_a_window(sc: &Scenario, mlp: urbanhuro_dsrqn::network::Mlp) {
    let mut sim = Simulator::new(
        sc,
        20,
        SimConfig {
            start_minute: 600,
            duration_min: 30,
            ..Default::default()
        },
        RewardConfig::default(),
    )
    .unwrap();
    let mut model = Model {
        name: "urbanhuro".into(),
        dispatch: Box::new(Nearest),
        routing: Box::new(Dsrqn::new(mlp)),
    };
    let out = run_to_end(&mut sim, &mut model, |_, _| {}).unwrap();
    assert_eq!(out.metrics.rejected, 0);
    assert!(out.metrics.rv_moves > 0);
}

#[test]
fn resume_is_bit_identical_and_checkpoints_are_checked() {
    let sc = scenario();
    let a = tempfile::tempdir().unwrap();
    let b = tempfile::tempdir().unwrap();
    let full = run(&tiny_cfg(3), &sc, a.path(), false);
    assert!(
        full.curve.iter().any(|r| r.train_steps > 0),
        "{:?}",
        full.curve
    );
    // Interrupted after one episode, resumed to three.
    let first = run(&tiny_cfg(1), &sc, b.path(), false);
    assert_eq!(first.curve.len(), 1);
    let resumed = run(&tiny_cfg(3), &sc, b.path(), true);
    assert_eq!(resumed.resumed_from, 1);
    assert_eq!(resumed.online, full.online, "weights differ after resume");
    assert_eq!(resumed.curve, full.curve);
    let fa = std::fs::read(a.path().join("train.ckpt")).unwrap();
    let fb = std::fs::read(b.path().join("train.ckpt")).unwrap();
    let h = default_hash(&tiny_cfg(3), &sc);
    let sa = TrainState::load(&a.path().join("train.ckpt"), h).unwrap();
    let sb = TrainState::load(&b.path().join("train.ckpt"), h).unwrap();
    assert_eq!(sa.replay, sb.replay);
    assert_eq!(sa.target, sb.target);
    assert_eq!(sa.transitions, sb.transitions);
    assert_eq!(sa.rng_sample, sb.rng_sample);
    assert_eq!(sa.rng_explore, sb.rng_explore);
    assert_eq!(sa.optimizer, sb.optimizer);
    // Round trip: the bytes of a loaded state are the file's bytes.
    assert_eq!(sa.to_bytes(), fa);
    // The resumed run's checkpoint is the uninterrupted run's, byte for byte.
    assert!(fa == fb, "checkpoint files differ after resume");

    // Another configuration refuses the checkpoint.
    let other = TrainConfig {
        lr: 2e-3,
        ..tiny_cfg(4)
    };
    let err = try_run_on(std::slice::from_ref(&sc), &other, a.path(), true).unwrap_err();
    assert!(
        err.to_string().contains("another training configuration"),
        "{err}"
    );

    // Truncated and damaged files are refused with a reason.
    let p = a.path().join("bad.ckpt");
    std::fs::write(&p, &fa[..fa.len() / 2]).unwrap();
    match TrainState::load(&p, h) {
        Err(CheckpointError::Damaged { reason, .. }) => {
            assert!(reason.contains("truncated"), "{reason}")
        }
        other => panic!("{other:?}"),
    }
    let mut flipped = fa.clone();
    let i = flipped.len() / 3;
    flipped[i] ^= 0x10;
    std::fs::write(&p, &flipped).unwrap();
    match TrainState::load(&p, h) {
        Err(CheckpointError::Damaged { reason, .. }) => {
            assert!(reason.contains("checksum"), "{reason}")
        }
        other => panic!("{other:?}"),
    }
    std::fs::write(&p, b"hello").unwrap();
    assert!(load_policy(&p).unwrap_err().to_string().contains("magic"));

    // Weights-only export loads for inference and equals the online weights; it cannot resume.
    let w = a.path().join("weights.ckpt");
    export_weights(
        &load_any_train_state(&a.path().join("train.ckpt")).unwrap(),
        &w,
    )
    .unwrap();
    assert!(std::fs::metadata(&w).unwrap().len() < fa.len() as u64 / 4);
    let mlp = load_policy(&w).unwrap();
    assert_eq!(mlp, full.online);
    assert!(TrainState::load(&w, h).is_err());
    // The curve is a CSV only: `urbanhuro train` draws it (urbanhuro_experiment::training_curve).
    assert!(a.path().join("curve.csv").exists() && !a.path().join("curve.svg").exists());

    // The trained router runs a window and never makes a rejected move.
    routes_a_window(&sc, mlp);
}

/// NaN watchdog. A checkpoint holding a NaN weight is refused at load (resume falls back to the
/// previous one and says why). Weights that are finite but overflow f32 in the forward pass get
/// through the loader; training then stops at once with the source named (the online network's
/// output when acting; the loss when only the target network is poisoned), and neither
/// checkpoint file is overwritten.
#[test]
fn nan_in_the_network_stops_training_and_keeps_the_checkpoints() {
    let sc = scenario();
    let h = default_hash(&tiny_cfg(3), &sc);
    let resume = |dir: &Path| try_run_on(std::slice::from_ref(&sc), &tiny_cfg(3), dir, true);
    {
        let dir = tempfile::tempdir().unwrap();
        run(&tiny_cfg(2), &sc, dir.path(), false);
        let ckpt = dir.path().join("train.ckpt");
        let mut s = TrainState::load(&ckpt, h).unwrap();
        s.online.params[2][5] = f32::NAN;
        s.save(&ckpt).unwrap();
        let out = resume(dir.path()).expect("falls back to the previous checkpoint");
        assert_eq!(out.resumed_from, 1);
        let note = out.resume_note.unwrap_or_default();
        assert!(note.contains("NaN"), "{note}");
    }
    for (poison_online, expect) in [(true, "network output"), (false, "loss")] {
        let dir = tempfile::tempdir().unwrap();
        run(&tiny_cfg(2), &sc, dir.path(), false);
        let ckpt = dir.path().join("train.ckpt");
        let mut s = TrainState::load(&ckpt, h).unwrap();
        let overflow = |m: &mut urbanhuro_dsrqn::network::Mlp| {
            m.params[2].iter_mut().for_each(|w| *w = f32::MAX);
            m.params[4].iter_mut().for_each(|w| *w = f32::MAX);
        };
        if poison_online {
            overflow(&mut s.online);
        }
        overflow(&mut s.target);
        s.save(&ckpt).unwrap();
        let poisoned = std::fs::read(&ckpt).unwrap();
        let prev = urbanhuro_dsrqn::checkpoint::previous_path(&ckpt);
        let prev_bytes = std::fs::read(&prev).unwrap();
        let err = resume(dir.path()).unwrap_err();
        match &err {
            urbanhuro_dsrqn::TrainError::NonFinite {
                source_name,
                episode,
                ..
            } => {
                assert_eq!(*source_name, expect, "{err}");
                assert_eq!(*episode, 2, "{err}");
            }
            other => panic!("expected NonFinite, got {other}"),
        }
        let msg = err.to_string();
        assert!(
            msg.contains(expect) && msg.contains("gradient step"),
            "{msg}"
        );
        assert_eq!(
            std::fs::read(&ckpt).unwrap(),
            poisoned,
            "checkpoint overwritten"
        );
        assert_eq!(
            std::fs::read(&prev).unwrap(),
            prev_bytes,
            "previous overwritten"
        );
    }
}

/// Each pending order to the nearest available robot (couriers get nothing).
struct RobotsOnly;
impl DispatchPolicy for RobotsOnly {
    fn dispatch(&mut self, city: &City, _value: &mut dyn SensingValue) -> Vec<Assignment> {
        let mut used = std::collections::BTreeMap::new();
        let mut out = Vec::new();
        for &o in city.pending() {
            let p = city.order(o).spec.pickup;
            for nb in city.nearest_available_of(urbanhuro_sim::AgentKind::Robot, p, 4, 60.0) {
                let n = used.entry(nb.agent).or_insert(0u32);
                if *n < city.spare_capacity(nb.agent) {
                    *n += 1;
                    out.push(Assignment {
                        order: o,
                        agent: nb.agent,
                    });
                    break;
                }
            }
        }
        out
    }
}

/// With the robots' deadline mask loosened in training (`loose_mask_every`), robots hold orders
/// past their deadline and `r_pen` reaches the learner, so turning the penalty off (the -r_P
/// ablation) trains other weights. Episodes alternate fleets of 20 and 10 robots, of which the
/// first 10 learn.
#[test]
fn loosened_mask_episodes_make_the_penalty_a_real_ablation() {
    let sc = scenario();
    let cfg = TrainConfig {
        loose_mask_every: 1,
        loose_mask_margin_min: -30.0,
        fleets: vec![20, 10],
        learn_rvs: 10,
        episode_minutes: 90,
        ..tiny_cfg(2)
    };
    let train_with = |penalty: bool| {
        let dir = tempfile::tempdir().unwrap();
        train(
            &cfg,
            std::slice::from_ref(&sc),
            &SimConfig::default(),
            &RewardConfig {
                penalty,
                ..Default::default()
            },
            &|_| Box::new(RobotsOnly),
            &TrainOptions {
                out_dir: dir.path().to_path_buf(),
                resume: false,
            },
            &mut NoObserver,
        )
        .expect("training runs")
    };
    let with = train_with(true);
    let without = train_with(false);
    assert!(
        with.curve
            .iter()
            .any(|r| r.overdue > 0 && r.rv_delivered > 0),
        "no robot delivered or no order went late: {:?}",
        with.curve
    );
    assert_eq!(with.curve.len(), 2);
    assert!(
        with.online != without.online,
        "the penalty never reached the learner"
    );
}

/// Training across layouts: episode `e` runs on scenario `layout_of(e, len)`, so two copies of
/// one scenario train the weights of that scenario alone, a second layout changes the episodes
/// it is used for (and only those), and a run across layouts resumes bit for bit. Layouts with
/// different couriers are refused with the key named.
#[test]
fn training_across_layouts_uses_each_scenario_in_turn() {
    let lattice = scenario();
    let open = city(0.0);
    assert_ne!(format!("{:?}", lattice.grid), format!("{:?}", open.grid));
    let cfg = tiny_cfg(3);
    let dirs: Vec<_> = (0..4).map(|_| tempfile::tempdir().unwrap()).collect();
    let single = run_on(std::slice::from_ref(&lattice), &cfg, dirs[0].path(), false);
    let twice = run_on(
        &[lattice.clone(), lattice.clone()],
        &cfg,
        dirs[1].path(),
        false,
    );
    assert_eq!(twice.online, single.online);
    assert_eq!(twice.curve, single.curve);
    let both = [lattice.clone(), open.clone()];
    let mixed = run_on(&both, &cfg, dirs[2].path(), false);
    // Episodes 0 and 2 on the lattice, episode 1 on the open grid.
    assert_eq!(mixed.curve[0], single.curve[0]);
    assert_ne!(mixed.curve[1], single.curve[1]);
    assert_ne!(mixed.online, single.online);
    // Interrupted after one episode and resumed: the uninterrupted run's weights and curve.
    run_on(&both, &tiny_cfg(1), dirs[3].path(), false);
    let resumed = run_on(&both, &cfg, dirs[3].path(), true);
    assert_eq!(resumed.resumed_from, 1);
    assert_eq!(resumed.online, mixed.online);
    assert_eq!(resumed.curve, mixed.curve);
    // The single-layout checkpoint belongs to another configuration than the two-layout one.
    assert_ne!(default_hash(&cfg, &lattice), {
        config_hash(&cfg, &both, &SimConfig::default(), &RewardConfig::default())
    });

    let mut fewer = open.clone();
    fewer.couriers.pop();
    let err = try_run_on(&[lattice, fewer], &cfg, dirs[0].path(), false).unwrap_err();
    assert!(
        err.to_string().contains("train.street_spacings_m")
            && err.to_string().contains("same couriers"),
        "{err}"
    );
}
