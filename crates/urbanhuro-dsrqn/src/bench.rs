//! Throughput benchmarks of the DSRQN training step and of inference (`urbanhuro bench train`,
//! the `bench_train` example), and a fingerprint of the training arithmetic: the learner of
//! [`crate::train`] (Sec. III-B.3, Eqs. 11-12: DQN with replay, target network and Huber loss) on
//! random replay transitions, the hand-written forward of [`crate::network`] against burn's, and
//! the hand-written clipping and Adam of [`crate::adam`] against burn's `Adam` as the baseline.

use crate::adam::AdamState;
use crate::checkpoint::TrainState;
use crate::config::TrainConfig;
use crate::features::N_FEATURES;
use crate::network::{Arch, Mlp, QNet, Scratch, SimdKernel};
use crate::replay::ReplayBuffer;
use crate::train::{stream, training_device, Learner};
use burn::optim::GradientsParams;
use burn::tensor::{Device, Tensor, TensorData};
use rand::Rng;
use xxhash_rust::xxh3::xxh3_64;

/// Throughput of the shipped network size (`urbanhuro bench train`).
#[derive(Clone, Debug)]
pub struct TrainBench {
    /// Network input length.
    pub n_features: usize,
    /// Hidden width.
    pub hidden: usize,
    /// Gradient steps per second at batch 128 (sampling, target values, burn forward/backward,
    /// global-norm clipping, Adam).
    pub train_steps_per_s: f64,
    /// The same with burn's `Adam` and tensor clipping (the baseline, [`bench_burn_adam_train_steps`]).
    pub burn_adam_train_steps_per_s: f64,
    /// States per second through the hand-written forward, batch 4,096.
    pub infer_states_per_s: f64,
    /// States per second through burn's forward (flex, no autodiff), batch 4,096.
    pub burn_infer_states_per_s: f64,
    /// Threads of rayon's pool (the hand-written forward splits batches of 512 rows or more
    /// over them; a gradient step computes the target values on a second one).
    pub threads: usize,
    /// The hand-written forward's kernel on this CPU.
    pub kernel: SimdKernel,
}

/// Measures [`TrainBench`] for about `seconds` per part.
pub fn bench_train(seconds: f64) -> TrainBench {
    let cfg = TrainConfig::default();
    let (train_steps_per_s, burn_adam_train_steps_per_s) = bench_train_steps_side_by_side(seconds);
    TrainBench {
        n_features: N_FEATURES,
        hidden: cfg.hidden,
        train_steps_per_s,
        burn_adam_train_steps_per_s,
        infer_states_per_s: bench_infer(seconds),
        burn_infer_states_per_s: bench_burn_infer(seconds),
        threads: rayon::current_num_threads(),
        kernel: SimdKernel::detect(),
    }
}

/// A learner with the default configuration (replay capacity 50,000, filled with random
/// transitions) for the benchmarks.
fn bench_learner() -> Learner {
    random_learner(50_000)
}

/// A learner with the default configuration and a full replay buffer of `capacity` random
/// transitions (seed 1).
pub(crate) fn random_learner(capacity: usize) -> Learner {
    let cfg = TrainConfig {
        replay_capacity: capacity,
        ..TrainConfig::default()
    };
    let arch = Arch {
        input: N_FEATURES,
        hidden: cfg.hidden,
    };
    let mut rng = stream(1, 9);
    let online = Mlp::init(arch, &mut stream(1, 0));
    let mut replay = ReplayBuffer::new(cfg.replay_capacity, N_FEATURES);
    for _ in 0..cfg.replay_capacity {
        let s: Vec<f32> = (0..N_FEATURES)
            .map(|_| rng.random_range(-1.0..1.0))
            .collect();
        let s2: Vec<f32> = (0..N_FEATURES)
            .map(|_| rng.random_range(-1.0..1.0))
            .collect();
        let mask: [bool; 8] = std::array::from_fn(|_| rng.random_bool(0.8));
        let a = rng.random_range(0..8u8);
        replay.push(&s, a, rng.random_range(0.0..1.5), &s2, &mask, false);
    }
    let state = TrainState {
        config_hash: 0,
        target: online.clone(),
        optimizer: AdamState::new(&online),
        online,
        replay,
        rng_explore: stream(1, 1),
        rng_sample: stream(1, 2),
        episodes_done: 0,
        transitions: 0,
        train_steps: 0,
        since_train: 0,
        curve: Vec::new(),
    };
    Learner::resume(cfg, training_device(), state)
}

/// Full DQN gradient steps per second (batch 128) for about `seconds`.
pub fn bench_train_steps(seconds: f64) -> f64 {
    let mut l = bench_learner();
    steps_per_s(&mut [&mut || l.train_step()], seconds)[0]
}

/// As [`bench_train_steps`] with burn's `Adam` (its defaults, as [`crate::adam`]) and clipping
/// by burn tensor operations in place of [`crate::adam`]: the baseline that shows what the
/// hand-written update saves.
pub fn bench_burn_adam_train_steps(seconds: f64) -> f64 {
    let (mut l, mut optim) = (bench_learner(), burn_adam());
    steps_per_s(&mut [&mut || burn_adam_step(&mut l, &mut optim)], seconds)[0]
}

/// Both of the above, interleaved in slices of a quarter of a second so that both see the
/// same machine load: `(train_steps_per_s, burn_adam_train_steps_per_s)`, about `seconds` each.
pub fn bench_train_steps_side_by_side(seconds: f64) -> (f64, f64) {
    let mut l = bench_learner();
    let (mut lb, mut optim) = (bench_learner(), burn_adam());
    let r = steps_per_s(
        &mut [&mut || l.train_step(), &mut || {
            burn_adam_step(&mut lb, &mut optim)
        }],
        seconds,
    );
    (r[0], r[1])
}

fn burn_adam() -> burn::optim::ModuleOptimizer {
    burn::optim::AdamConfig::new().init()
}

/// One gradient step of the baseline.
fn burn_adam_step(l: &mut Learner, optim: &mut burn::optim::ModuleOptimizer) {
    let Some((loss, net, mut gp)) = l.loss_gradients() else {
        return;
    };
    if l.cfg.max_grad_norm > 0.0 {
        burn_clip_global_norm(&mut gp, &net, l.cfg.max_grad_norm);
    }
    let net = optim.step(l.cfg.lr, net, gp);
    l.online = net.to_mlp(&l.arch);
    l.step_done(loss);
}

/// The baseline's clipping with burn tensor operations: scales all gradients so that their global
/// L2 norm is at most `max` (how training clipped before [`crate::adam`]).
fn burn_clip_global_norm(gp: &mut GradientsParams, net: &QNet, max: f64) {
    let ids = net.param_ids();
    let mut sq = 0.0f64;
    for (i, &id) in ids.iter().enumerate() {
        let s = if i % 2 == 0 {
            gp.get::<2>(id)
                .map(|g| g.square().sum().into_scalar::<f32>())
        } else {
            gp.get::<1>(id)
                .map(|g| g.square().sum().into_scalar::<f32>())
        };
        sq += s.unwrap_or(0.0) as f64;
    }
    let norm = sq.sqrt();
    if norm > max {
        let scale = (max / (norm + 1e-6)) as f32;
        for (i, &id) in ids.iter().enumerate() {
            if i % 2 == 0 {
                if let Some(g) = gp.remove::<2>(id) {
                    gp.register::<2>(id, g.mul_scalar(scale));
                }
            } else if let Some(g) = gp.remove::<1>(id) {
                gp.register::<1>(id, g.mul_scalar(scale));
            }
        }
    }
}

/// Calls each of `steps` 20 times to warm up, then in turn for slices of a quarter of a
/// second (50 calls at a time) until each has run about `seconds`: calls per second of each.
fn steps_per_s<const N: usize>(steps: &mut [&mut dyn FnMut(); N], seconds: f64) -> [f64; N] {
    use std::time::{Duration, Instant};
    for step in steps.iter_mut() {
        for _ in 0..20 {
            step();
        }
    }
    let mut calls = [0u64; N];
    let mut spent = [Duration::ZERO; N];
    let slice = 0.25f64.min(seconds);
    while spent.iter().any(|d| d.as_secs_f64() < seconds) {
        for (k, step) in steps.iter_mut().enumerate() {
            let t0 = Instant::now();
            while t0.elapsed().as_secs_f64() < slice {
                for _ in 0..50 {
                    step();
                }
                calls[k] += 50;
            }
            spent[k] += t0.elapsed();
        }
    }
    std::array::from_fn(|k| calls[k] as f64 / spent[k].as_secs_f64())
}

/// Random inputs and weights of the inference benchmarks (batch 4,096).
fn bench_inputs() -> (Mlp, Vec<f32>, usize) {
    let cfg = TrainConfig::default();
    let arch = Arch {
        input: N_FEATURES,
        hidden: cfg.hidden,
    };
    let online = Mlp::init(arch, &mut stream(1, 0));
    let mut rng = stream(1, 10);
    let n = 4096;
    let x: Vec<f32> = (0..n * N_FEATURES)
        .map(|_| rng.random_range(-1.0..1.0))
        .collect();
    (online, x, n)
}

/// States per second through the hand-written forward at batch 4,096 for about `seconds`.
pub fn bench_infer(seconds: f64) -> f64 {
    use std::time::Instant;
    let (online, x, n) = bench_inputs();
    let mut scratch = Scratch::default();
    let mut q = Vec::new();
    online.forward(&x, n, &mut scratch, &mut q);
    let t0 = Instant::now();
    let mut rows = 0usize;
    while t0.elapsed().as_secs_f64() < seconds {
        online.forward(&x, n, &mut scratch, &mut q);
        rows += n;
    }
    rows as f64 / t0.elapsed().as_secs_f64()
}

/// States per second through burn's forward (flex, no autodiff) at batch 4,096.
pub fn bench_burn_infer(seconds: f64) -> f64 {
    use std::time::Instant;
    let (online, x, n) = bench_inputs();
    let dev = Device::flex();
    let net = QNet::from_mlp(&online, &dev);
    let run = || {
        let t = Tensor::<2>::from_data(TensorData::new(x.clone(), [n, N_FEATURES]), &dev);
        net.forward(t).into_data()
    };
    let _ = run();
    let t0 = Instant::now();
    let mut rows = 0usize;
    while t0.elapsed().as_secs_f64() < seconds {
        let _ = run();
        rows += n;
    }
    rows as f64 / t0.elapsed().as_secs_f64()
}

/// Runs `steps` gradient steps of the benchmark learner and hashes the resulting online and
/// target weights and the loss sum (xxh3-64 of their little-endian bytes): a fingerprint that
/// shows whether a change of the training path changed its arithmetic.
pub fn bench_train_fingerprint(steps: u64) -> u64 {
    let mut l = bench_learner();
    for _ in 0..steps {
        l.train_step();
    }
    let online = &l.online;
    let mut bytes = Vec::new();
    for p in online.params.iter().chain(l.target.params.iter()) {
        for v in p {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
    }
    bytes.extend_from_slice(&l.loss_sum.to_le_bytes());
    xxh3_64(&bytes)
}
