//! The dispatch environment: a whole run dispatched step by step by the caller, deterministic
//! for one seed and one pick sequence; picking nothing leaves every order undelivered by
//! assignment; picks outside the slot's candidates are errors.

use std::path::Path;
use urbanhuro_experiment::dispatch_env::{DispatchEnv, DispatchStep, PAIR_FEATURES};
use urbanhuro_experiment::fleet_env::EnvOptions;
use urbanhuro_experiment::ExperimentConfig;

fn framed(px: u32) -> EnvOptions {
    EnvOptions {
        frame_px: px,
        threads: 1,
    }
}

fn tiny() -> ExperimentConfig {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../experiments/tiny.toml");
    ExperimentConfig::load(&path, &["sim.duration_min=40".into()]).unwrap()
}

/// Picks the first candidate of every order (rows come best first).
fn greedy(s: &DispatchStep) -> Vec<usize> {
    let mut seen = std::collections::BTreeSet::new();
    (0..s.len).filter(|&i| seen.insert(s.ids[i].0)).collect()
}

fn drive(seed: u64, pick: fn(&DispatchStep) -> Vec<usize>) -> (Vec<DispatchStep>, f64) {
    let (mut env, first) =
        DispatchEnv::start(&tiny(), "urbanhuro", 20, seed, 64, EnvOptions::default()).unwrap();
    let mut steps = vec![first];
    while !steps.last().unwrap().done {
        let picks = pick(steps.last().unwrap());
        steps.push(env.step(&picks).unwrap());
    }
    let revenue = steps.iter().map(|s| s.reward).sum();
    assert!(env.step(&[]).is_err());
    assert!(env.outcome().is_some());
    (steps, revenue)
}

#[test]
fn a_dispatched_run_is_deterministic_and_earns() {
    let (a, ra) = drive(1, greedy);
    let (b, rb) = drive(1, greedy);
    assert_eq!(a, b);
    assert_eq!(ra, rb);
    assert!(a.len() > 10);
    for s in &a[..a.len() - 1] {
        assert!(s.len > 0 && s.len <= 64);
        assert_eq!(s.pairs.len(), 64 * PAIR_FEATURES);
        assert_eq!(s.mask.iter().filter(|&&m| m).count(), s.len);
        let score = |i: usize| s.pairs[i * PAIR_FEATURES] + s.pairs[i * PAIR_FEATURES + 1];
        assert!(
            (1..s.len).all(|i| score(i - 1) >= score(i) - 1e-3),
            "best first"
        );
    }
    assert!(ra > 0.0, "greedy dispatch delivers");
    let (_, none) = drive(1, |_| Vec::new());
    assert!(none < ra, "dispatching nothing earns less: {none} vs {ra}");
}

#[test]
fn picks_outside_the_candidates_are_errors() {
    let (mut env, first) =
        DispatchEnv::start(&tiny(), "fastd", 20, 1, 8, EnvOptions::default()).unwrap();
    assert!(env.step(&[first.len]).is_err());
    assert!(DispatchEnv::start(&tiny(), "fastd", 20, 1, 0, EnvOptions::default()).is_err());
}

#[test]
fn dispatch_runs_stepped_together_are_the_runs_alone() {
    let alone = |seed: u64| {
        let (mut env, mut s) =
            DispatchEnv::start(&tiny(), "fastd", 20, seed, 16, framed(32)).unwrap();
        let mut out = Vec::new();
        while !s.done {
            s = env.step(&greedy(&s)).unwrap();
            out.push(s.clone());
        }
        out
    };
    let (a, fa) = DispatchEnv::start(&tiny(), "fastd", 20, 1, 16, framed(32)).unwrap();
    let (b, fb) = DispatchEnv::start(&tiny(), "fastd", 20, 2, 16, framed(32)).unwrap();
    assert!(fa.frame.is_some());
    let (mut a, mut b) = (a, b);
    let mut envs = [&mut a, &mut b];
    let (mut last, mut got) = ([fa, fb], [Vec::new(), Vec::new()]);
    while !(last[0].done && last[1].done) {
        if last[0].done || last[1].done {
            break;
        }
        let picks = [greedy(&last[0]), greedy(&last[1])];
        let s = DispatchEnv::step_all(&mut envs, &[&picks[0], &picks[1]]).unwrap();
        for (i, st) in s.into_iter().enumerate() {
            got[i].push(st.clone());
            last[i] = st;
        }
    }
    let (ra, rb) = (alone(1), alone(2));
    let n = got[0].len();
    assert!(n > 3);
    assert_eq!(got[0][..], ra[..n]);
    assert_eq!(got[1][..], rb[..n]);
}
