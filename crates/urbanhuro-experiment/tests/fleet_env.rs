//! The fleet environment: a whole run driven step by step, deterministic for one seed and one
//! action sequence, with masks, rewards and the end as documented.

use std::path::Path;
use urbanhuro_dsrqn::features::N_FEATURES;
use urbanhuro_experiment::fleet_env::{EnvOptions, FleetEnv, FleetStep, N_ACTIONS, STAY};
use urbanhuro_experiment::ExperimentConfig;

fn framed(px: u32) -> EnvOptions {
    EnvOptions {
        frame_px: px,
        ..EnvOptions::default()
    }
}

/// One thread of the run's own pool (what a batch of runs side by side uses).
const ONE_THREAD: EnvOptions = EnvOptions {
    frame_px: 0,
    threads: 1,
};

fn tiny() -> ExperimentConfig {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../experiments/tiny.toml");
    ExperimentConfig::load(&path, &["sim.duration_min=30".into()]).unwrap()
}

/// Drives a run to its end with a fixed pseudo-random policy that respects the masks; returns
/// every step.
fn drive(seed: u64) -> Vec<FleetStep> {
    let (mut env, first) =
        FleetEnv::start(&tiny(), "urbanhuro", 20, seed, EnvOptions::default()).unwrap();
    let n = env.robots();
    let mut steps = vec![first];
    let mut h: u64 = 7;
    while !steps.last().unwrap().done {
        let s = steps.last().unwrap();
        let actions: Vec<i64> = (0..n)
            .map(|i| {
                h = h
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let allowed: Vec<usize> = (0..N_ACTIONS)
                    .filter(|&a| s.mask[i * N_ACTIONS + a])
                    .collect();
                allowed[(h >> 33) as usize % allowed.len()] as i64
            })
            .collect();
        steps.push(env.step(&actions).unwrap());
        assert!(steps.len() < 100_000, "the run never ends");
    }
    let m = &env.outcome().expect("ended").metrics;
    assert!(m.orders_created > 0);
    assert!(
        env.step(&vec![STAY as i64; n]).is_err(),
        "no step after the end"
    );
    steps
}

#[test]
fn a_run_is_deterministic_step_by_step_and_ends() {
    let a = drive(1);
    let b = drive(1);
    assert_eq!(a, b);
    let n = 20;
    for s in &a[..a.len() - 1] {
        assert_eq!(s.obs.len(), n * N_FEATURES);
        assert_eq!(s.mask.len(), n * N_ACTIONS);
        assert!(s.active.iter().any(|&x| x), "a step has a robot to move");
        for i in 0..n {
            assert!(s.mask[i * N_ACTIONS + STAY], "stay is always allowed");
            if !s.active[i] {
                assert!(!s.mask[i * N_ACTIONS..i * N_ACTIONS + 8].iter().any(|&x| x));
            }
        }
        assert!(s.obs.iter().all(|v| v.is_finite()));
    }
    assert!((600..=630).contains(&a[a.len() - 2].minute));
    let rewarded: f32 = a
        .iter()
        .flat_map(|s| s.reward.iter())
        .map(|r| r.abs())
        .sum();
    assert!(rewarded > 0.0, "robots earn Eq. 2 rewards");
    assert_ne!(a, drive(2), "another seed is another run");
}

#[test]
fn bad_actions_and_models_are_errors() {
    assert!(FleetEnv::start(&tiny(), "nope", 20, 1, EnvOptions::default()).is_err());
    let (mut env, _) = FleetEnv::start(&tiny(), "fastd", 20, 1, EnvOptions::default()).unwrap();
    assert!(env.step(&[0; 3]).is_err());
    assert!(env.step(&[9; 20]).is_err());
    assert!(env.step(&[STAY as i64; 20]).is_ok());
}

#[test]
fn runs_stepped_together_are_the_runs_alone() {
    let alone = |seed: u64| {
        let (mut env, _) =
            FleetEnv::start(&tiny(), "fastd", 20, seed, EnvOptions::default()).unwrap();
        (0..40)
            .map(|_| env.step(&[STAY as i64; 20]).unwrap())
            .collect::<Vec<_>>()
    };
    let (a, _) = FleetEnv::start(&tiny(), "fastd", 20, 1, ONE_THREAD).unwrap();
    let (b, _) = FleetEnv::start(&tiny(), "fastd", 20, 2, ONE_THREAD).unwrap();
    let (mut a, mut b) = (a, b);
    let mut envs = [&mut a, &mut b];
    let stay = [STAY as i64; 20];
    let (mut sa, mut sb) = (Vec::new(), Vec::new());
    for _ in 0..40 {
        let mut s = FleetEnv::step_all(&mut envs, &[&stay, &stay]).unwrap();
        sb.push(s.pop().unwrap());
        sa.push(s.pop().unwrap());
    }
    assert_eq!(sa, alone(1));
    assert_eq!(sb, alone(2));
    assert!(FleetEnv::step_all(&mut envs, &[&stay]).is_err());
}

#[test]
fn frames_show_the_robots_and_are_deterministic() {
    use urbanhuro_experiment::frame::ROBOT;
    let frames = || {
        let (mut env, first) = FleetEnv::start(&tiny(), "fastd", 20, 1, framed(64)).unwrap();
        let mut out = vec![first.frame.expect("a frame")];
        for _ in 0..10 {
            out.push(env.step(&[STAY as i64; 20]).unwrap().frame.unwrap());
        }
        out
    };
    let a = frames();
    assert_eq!(a, frames());
    let f = &a[10];
    assert!(f.width <= 64 && f.height <= 64 && f.width % 2 == 0 && f.height % 2 == 0);
    assert_eq!(f.rgb.len(), (f.width * f.height * 3) as usize);
    let robot_px = (0..f.height)
        .flat_map(|y| (0..f.width).map(move |x| (x, y)))
        .filter(|&(x, y)| ROBOT.contains(&f.pixel(x, y)))
        .count();
    assert!(robot_px > 0, "robots are drawn");
    let (env, first) = FleetEnv::start(&tiny(), "fastd", 20, 1, EnvOptions::default()).unwrap();
    assert!(first.frame.is_none(), "no frame unless asked");
    drop(env);
}
