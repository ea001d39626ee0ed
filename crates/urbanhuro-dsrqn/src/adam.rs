//! The optimizer of the DQN step (model-spec section 6: Adam, global gradient-norm clipping):
//! Adam (Kingma & Ba 2015, Algorithm 1) and clipping by the global L2 norm, applied to the plain
//! weights of an [`Mlp`] with the gradients that burn's autodiff computed.
//!
//! Why not burn's `Adam`: at this network size (about 25,000 weights in six tensors) burn's
//! optimizer issues some thirteen tensor operations per parameter tensor, each allocating a
//! fresh tensor, and the clipping needs two more per tensor plus a read-back; together they took
//! about a quarter of a gradient step on the 2-core build machine. Here the same update is one
//! pass over each tensor. `urbanhuro bench train` measures both side by side
//! (`train_steps_per_s` and `burn_adam_train_steps_per_s`).
//!
//! The update is burn's `Adam` with its defaults (beta1 0.9, beta2 0.999, epsilon 1e-5, no
//! weight decay), written in the same algebraic form: with `t` the step count,
//! `m <- b1 m + (1 - b1) g`, `v <- b2 v + (1 - b2) g^2`, `c2 = sqrt(1 - b2^t)`,
//! `theta <- theta - lr (m c2 / (1 - b1^t)) / (sqrt(v) + eps c2)`, which is algebraically the
//! paper's `theta - lr m_hat / (sqrt(v_hat) + eps)` with the bias corrections folded in.
//! Every element is updated by its own fixed sequence of correctly rounded operations (Rust never
//! fuses a multiply and an add on its own, and nothing is reassociated), so results are
//! bit-identical on every machine, whether the loop runs as compiled for AVX-512, for AVX2 or for
//! the baseline target (the widths [`SimdKernel::detect`] picks; only the vector width differs).

use crate::network::{Mlp, SimdKernel};

/// Adam's hyper-parameters (burn's and PyTorch's defaults except epsilon, which is burn's).
pub const BETA1: f32 = 0.9;
/// Second-moment decay.
pub const BETA2: f32 = 0.999;
/// Denominator term.
pub const EPSILON: f32 = 1e-5;

/// Adam's moments of every parameter tensor and the step count: the optimizer state a
/// checkpoint holds.
#[derive(Clone, Debug, PartialEq)]
pub struct AdamState {
    /// Steps taken.
    pub time: u64,
    /// First moments, laid out as [`Mlp::params`].
    pub m: [Vec<f32>; 6],
    /// Second moments.
    pub v: [Vec<f32>; 6],
}

impl AdamState {
    /// Zero moments for the parameters of `mlp` (step 0).
    pub fn new(mlp: &Mlp) -> AdamState {
        let zeros = || std::array::from_fn(|i| vec![0.0; mlp.params[i].len()]);
        AdamState {
            time: 0,
            m: zeros(),
            v: zeros(),
        }
    }

    /// One Adam step of `params` with gradients `grads` (same layout) at learning rate `lr`.
    pub fn step(&mut self, params: &mut [Vec<f32>; 6], grads: &[Vec<f32>; 6], lr: f32) {
        self.step_with(SimdKernel::detect(), params, grads, lr)
    }

    /// As [`AdamState::step`], compiled for `kernel`'s vector width (which must be
    /// [`SimdKernel::available`]).
    pub fn step_with(
        &mut self,
        kernel: SimdKernel,
        params: &mut [Vec<f32>; 6],
        grads: &[Vec<f32>; 6],
        lr: f32,
    ) {
        assert!(
            kernel.available(),
            "{kernel:?} is not available on this CPU"
        );
        self.time += 1;
        let t = self.time.min(i32::MAX as u64) as i32;
        let c2 = (1.0 - (BETA2 as f64).powi(t)).sqrt();
        let c1 = 1.0 - (BETA1 as f64).powi(t);
        let factor = (c2 / c1) as f32;
        let eps = EPSILON * c2 as f32;
        for i in 0..6 {
            let (p, g) = (&mut params[i], &grads[i]);
            let (m, v) = (&mut self.m[i], &mut self.v[i]);
            assert!(
                p.len() == g.len() && p.len() == m.len() && p.len() == v.len(),
                "lengths of parameter {i}"
            );
            let c = Coef { factor, eps, lr };
            match kernel {
                // SAFETY: `detect` found the CPU features these functions are compiled for.
                #[cfg(target_arch = "x86_64")]
                SimdKernel::Avx512 => unsafe { update_avx512(p, g, m, v, c) },
                #[cfg(target_arch = "x86_64")]
                SimdKernel::Avx2 => unsafe { update_avx2(p, g, m, v, c) },
                _ => update(p, g, m, v, c),
            }
        }
    }

    /// Bytes of the state: the step count (u64), then each tensor's first moments and second
    /// moments as little-endian f32.
    pub fn to_bytes(&self) -> Vec<u8> {
        let n: usize = self.m.iter().map(Vec::len).sum();
        let mut b = Vec::with_capacity(8 + 8 * n);
        b.extend_from_slice(&self.time.to_le_bytes());
        for i in 0..6 {
            for x in self.m[i].iter().chain(&self.v[i]) {
                b.extend_from_slice(&x.to_le_bytes());
            }
        }
        b
    }

    /// The state in `bytes` for the parameters of `mlp`, or what is wrong with them.
    pub fn from_bytes(bytes: &[u8], mlp: &Mlp) -> Result<AdamState, String> {
        let n: usize = mlp.params.iter().map(Vec::len).sum();
        if bytes.len() != 8 + 8 * n {
            return Err(format!(
                "Adam state has {} bytes, the network needs {}",
                bytes.len(),
                8 + 8 * n
            ));
        }
        let mut s = AdamState::new(mlp);
        s.time = u64::from_le_bytes(bytes[..8].try_into().expect("8 bytes"));
        let mut words = bytes[8..]
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes")));
        for i in 0..6 {
            for x in s.m[i].iter_mut().chain(s.v[i].iter_mut()) {
                *x = words.next().expect("length checked");
            }
        }
        if !s
            .m
            .iter()
            .chain(&s.v)
            .all(|t| t.iter().all(|x| x.is_finite()))
        {
            return Err("Adam state holds a NaN or infinity".into());
        }
        Ok(s)
    }
}

/// The per-step constants of the update.
#[derive(Clone, Copy)]
struct Coef {
    factor: f32,
    eps: f32,
    lr: f32,
}

/// The update of one tensor (iterators, so that the compiler vectorizes it).
#[inline(always)]
fn update(p: &mut [f32], g: &[f32], m: &mut [f32], v: &mut [f32], c: Coef) {
    for (((p, &g), m), v) in p.iter_mut().zip(g).zip(m.iter_mut()).zip(v.iter_mut()) {
        *m = BETA1 * *m + (1.0 - BETA1) * g;
        *v = BETA2 * *v + (1.0 - BETA2) * (g * g);
        *p -= c.lr * ((*m * c.factor) / (v.sqrt() + c.eps));
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2")]
fn update_avx512(p: &mut [f32], g: &[f32], m: &mut [f32], v: &mut [f32], c: Coef) {
    update(p, g, m, v, c)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn update_avx2(p: &mut [f32], g: &[f32], m: &mut [f32], v: &mut [f32], c: Coef) {
    update(p, g, m, v, c)
}

/// Sum of squares in `f64` over eight interleaved partial sums combined in a fixed order (the
/// same on every machine and vector width; a single running sum would wait on each add).
fn sum_sq(x: &[f32]) -> f64 {
    match SimdKernel::detect() {
        // SAFETY: `detect` found the CPU features these functions are compiled for.
        #[cfg(target_arch = "x86_64")]
        SimdKernel::Avx512 => unsafe { sum_sq_avx512(x) },
        #[cfg(target_arch = "x86_64")]
        SimdKernel::Avx2 => unsafe { sum_sq_avx2(x) },
        _ => sum_sq_portable(x),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2")]
fn sum_sq_avx512(x: &[f32]) -> f64 {
    sum_sq_portable(x)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn sum_sq_avx2(x: &[f32]) -> f64 {
    sum_sq_portable(x)
}

#[inline(always)]
fn sum_sq_portable(x: &[f32]) -> f64 {
    let mut acc = [0.0f64; 8];
    let chunks = x.chunks_exact(8);
    let tail = chunks.remainder();
    for c in chunks {
        for j in 0..8 {
            acc[j] += (c[j] as f64) * (c[j] as f64);
        }
    }
    for (j, &t) in tail.iter().enumerate() {
        acc[j] += (t as f64) * (t as f64);
    }
    ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7]))
}

/// Scales `grads` so that their global L2 norm (over all tensors, summed in `f64` in a fixed
/// order) is at most `max`; returns the norm before scaling.
pub fn clip_global_norm(grads: &mut [Vec<f32>; 6], max: f64) -> f64 {
    let sq: f64 = grads.iter().map(|g| sum_sq(g)).sum();
    let norm = sq.sqrt();
    if norm > max {
        let scale = (max / (norm + 1e-6)) as f32;
        for g in grads.iter_mut() {
            g.iter_mut().for_each(|x| *x *= scale);
        }
    }
    norm
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::network::Arch;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn mlp() -> Mlp {
        Mlp::init(
            Arch {
                input: 5,
                hidden: 4,
            },
            &mut ChaCha8Rng::seed_from_u64(3),
        )
    }

    /// Adam's first step moves every weight with a nonzero gradient by about `lr` against the
    /// gradient's sign (m_hat / sqrt(v_hat) = g / |g|), whatever the gradient's size.
    #[test]
    fn first_step_is_lr_times_sign() {
        let mut net = mlp();
        let before = net.clone();
        let grads: [Vec<f32>; 6] = std::array::from_fn(|i| {
            (0..net.params[i].len())
                .map(|k| if k % 2 == 0 { 3.0 } else { -0.02 })
                .collect()
        });
        let mut s = AdamState::new(&net);
        s.step(&mut net.params, &grads, 0.01);
        for i in 0..6 {
            for k in 0..net.params[i].len() {
                let d = net.params[i][k] - before.params[i][k];
                let want = if k % 2 == 0 { -0.01 } else { 0.01 };
                assert!((d - want).abs() < 2e-5, "param {i}[{k}] moved {d}");
            }
        }
        assert_eq!(s.time, 1);
    }

    /// Adam minimizes a quadratic: `f(w) = sum (w - 1)^2` from the initial weights.
    #[test]
    fn minimizes_a_quadratic() {
        let mut net = mlp();
        let mut s = AdamState::new(&net);
        for _ in 0..3000 {
            let grads: [Vec<f32>; 6] =
                std::array::from_fn(|i| net.params[i].iter().map(|w| 2.0 * (w - 1.0)).collect());
            s.step(&mut net.params, &grads, 0.01);
        }
        for p in &net.params {
            for w in p {
                assert!((w - 1.0).abs() < 1e-2, "{w}");
            }
        }
    }

    /// The update compiled for every vector width this CPU runs gives the same bits.
    #[test]
    fn every_kernel_gives_the_same_bits() {
        let net = mlp();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        use rand::Rng;
        let grads: Vec<[Vec<f32>; 6]> = (0..5)
            .map(|_| {
                std::array::from_fn(|i| {
                    (0..net.params[i].len())
                        .map(|_| rng.random_range(-2.0..2.0f32))
                        .collect()
                })
            })
            .collect();
        let run = |k: SimdKernel| {
            let mut n = net.clone();
            let mut s = AdamState::new(&n);
            for g in &grads {
                s.step_with(k, &mut n.params, g, 0.01);
            }
            (n, s)
        };
        let want = run(SimdKernel::Generic);
        for k in [SimdKernel::Avx2, SimdKernel::Avx512] {
            if k.available() {
                let got = run(k);
                let bits = |m: &Mlp| -> Vec<u32> {
                    m.params.iter().flatten().map(|v| v.to_bits()).collect()
                };
                assert_eq!(bits(&got.0), bits(&want.0), "{k:?}");
                assert_eq!(got.1.to_bytes(), want.1.to_bytes(), "{k:?}");
            }
        }
    }

    #[test]
    fn bytes_round_trip_and_bad_lengths_are_errors() {
        let mut net = mlp();
        let mut s = AdamState::new(&net);
        let grads: [Vec<f32>; 6] = std::array::from_fn(|i| vec![0.5; net.params[i].len()]);
        s.step(&mut net.params, &grads, 0.01);
        let b = s.to_bytes();
        assert_eq!(AdamState::from_bytes(&b, &net).unwrap(), s);
        let err = AdamState::from_bytes(&b[..b.len() - 4], &net).unwrap_err();
        assert!(err.contains("bytes"), "{err}");
        let mut nan = b.clone();
        nan[8..12].copy_from_slice(&f32::NAN.to_le_bytes());
        assert!(AdamState::from_bytes(&nan, &net).is_err());
    }

    #[test]
    fn clipping_bounds_the_global_norm() {
        let mut g: [Vec<f32>; 6] = std::array::from_fn(|i| vec![3.0; i + 1]);
        // 21 entries of 3: norm sqrt(189).
        let norm = clip_global_norm(&mut g, 2.0);
        assert!((norm - 189f64.sqrt()).abs() < 1e-9);
        let after: f64 = g
            .iter()
            .flatten()
            .map(|&x| (x as f64).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!((after - 2.0).abs() < 1e-5, "{after}");
        let mut small: [Vec<f32>; 6] = std::array::from_fn(|_| vec![0.1]);
        let before = small.clone();
        clip_global_norm(&mut small, 2.0);
        assert_eq!(small, before);
    }
}
