//! The Q-network `Q(s, a; theta)` shared by all robots (paper Eq. 9-10): an MLP
//! `[N_FEATURES -> hidden -> hidden -> 8]` with ReLU (`dsrqn.hidden`, 64 by default), one
//! output per move of `A^s`.
//!
//! Two implementations of the same function:
//!
//! - [`QNet`], a burn module on the `flex` CPU backend (or wgpu with the `gpu` feature), used for
//!   the gradient step of training (autodiff, Adam);
//! - [`Mlp`], the same weights as plain `f32` matrices with a hand-written batched forward, used
//!   for everything that needs no gradient: acting, target values and `V_reg` for dispatch.
//!   `urbanhuro bench train` measures both side by side; on the 2-core build machine the
//!   hand-written forward is several times faster at batch 4,096 (burn's forward allocates a fresh
//!   tensor per operation), which is why inference uses it. Its results are bit-identical on
//!   every machine and with any number of threads: each output is a fixed-order sum of
//!   `f32::mul_add` (exactly rounded FMA) over its own input row, computed with AVX-512 or
//!   AVX2+FMA intrinsics (one kernel body over both register widths), or the portable code,
//!   whichever the CPU runs ([`SimdKernel`]); batches of [`PAR_MIN_ROWS`] rows or more are split by rows over
//!   rayon's pool.
//!
//! Weights are created by [`Mlp::init`] from a ChaCha8 stream (uniform in `+-1/sqrt(fan_in)`,
//! burn's and PyTorch's default for linear layers), so initialization never depends on burn's
//! own random generator. Parameter ids of [`QNet`] are fixed (1..=6) so that optimizer state
//! saved in a checkpoint matches the parameters of a rebuilt network.

use burn::module::{Module, Param, ParamId};
use burn::tensor::{activation, Device, Tensor, TensorData};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// Number of actions (the 8 moves, in [`urbanhuro_sim::Dir`] index order).
pub const N_ACTIONS: usize = 8;

/// Layer sizes `[input, hidden..., output]`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Arch {
    /// Input length.
    pub input: usize,
    /// Hidden width (two hidden layers).
    pub hidden: usize,
}

/// The MLP as plain row-major matrices: `w[k * out + j]` is the weight from input `k` to output `j`.
#[derive(Clone, Debug, PartialEq)]
pub struct Mlp {
    /// Layer sizes.
    pub arch: Arch,
    /// Weights and biases of the three layers: `[w1, b1, w2, b2, w3, b3]`.
    pub params: [Vec<f32>; 6],
}

impl Mlp {
    /// Fresh weights from `rng` (uniform `+-1/sqrt(fan_in)` for weights and biases).
    pub fn init(arch: Arch, rng: &mut ChaCha8Rng) -> Mlp {
        let dims = Self::dims_of(&arch);
        let mut params: [Vec<f32>; 6] = Default::default();
        for (l, &(fi, fo)) in dims.iter().enumerate() {
            let k = 1.0 / (fi as f32).sqrt();
            params[2 * l] = (0..fi * fo).map(|_| rng.random_range(-k..k)).collect();
            params[2 * l + 1] = (0..fo).map(|_| rng.random_range(-k..k)).collect();
        }
        Mlp { arch, params }
    }

    fn dims_of(arch: &Arch) -> [(usize, usize); 3] {
        [
            (arch.input, arch.hidden),
            (arch.hidden, arch.hidden),
            (arch.hidden, N_ACTIONS),
        ]
    }

    /// `(fan_in, fan_out)` of each layer.
    pub fn dims(&self) -> [(usize, usize); 3] {
        Self::dims_of(&self.arch)
    }

    /// Number of parameters.
    pub fn num_params(&self) -> usize {
        self.params.iter().map(Vec::len).sum()
    }

    /// True when every weight is finite.
    pub fn is_finite(&self) -> bool {
        self.params.iter().all(|p| p.iter().all(|v| v.is_finite()))
    }

    /// Q-values of `n` states (`x` holds `n * input` values), `n * 8` values into `out`.
    /// `scratch` is reused between calls.
    ///
    /// Batches of at least [`PAR_MIN_ROWS`] rows are split into blocks of rows that run on
    /// rayon's pool. Every output is computed by one fixed-order chain of FMAs over its own row
    /// whatever the split, so the result does not depend on the number of threads.
    pub fn forward(&self, x: &[f32], n: usize, scratch: &mut Scratch, out: &mut Vec<f32>) {
        self.forward_with(x, n, scratch, out, true)
    }

    /// As [`Mlp::forward`] on the calling thread only.
    pub fn forward_serial(&self, x: &[f32], n: usize, scratch: &mut Scratch, out: &mut Vec<f32>) {
        self.forward_with(x, n, scratch, out, false)
    }

    fn forward_with(
        &self,
        x: &[f32],
        n: usize,
        scratch: &mut Scratch,
        out: &mut Vec<f32>,
        parallel: bool,
    ) {
        let [(i0, h1), (_, h2), (_, a)] = self.dims();
        assert_eq!(x.len(), n * i0, "input length");
        scratch.h1.resize(n * h1, 0.0);
        scratch.h2.resize(n * h2, 0.0);
        out.resize(n * a, 0.0);
        let kernel = SimdKernel::detect();
        let parallel = parallel && n >= PAR_MIN_ROWS && rayon::current_num_threads() > 1;
        self.forward_rows(
            kernel,
            parallel,
            x,
            n,
            &mut scratch.h1,
            &mut scratch.h2,
            out,
        );
    }

    /// All three layers for `n` rows; splits in halves (at multiples of [`ROW_BLOCK`]) down to
    /// blocks of at most `PAR_MIN_ROWS` rows when `parallel`.
    #[allow(clippy::too_many_arguments)]
    fn forward_rows(
        &self,
        kernel: SimdKernel,
        parallel: bool,
        x: &[f32],
        n: usize,
        h1: &mut [f32],
        h2: &mut [f32],
        out: &mut [f32],
    ) {
        let [(i0, d1), (_, d2), (_, a)] = self.dims();
        if parallel && n > PAR_MIN_ROWS {
            let half = (n / 2).div_ceil(ROW_BLOCK) * ROW_BLOCK;
            let (xa, xb) = x.split_at(half * i0);
            let (h1a, h1b) = h1.split_at_mut(half * d1);
            let (h2a, h2b) = h2.split_at_mut(half * d2);
            let (oa, ob) = out.split_at_mut(half * a);
            rayon::join(
                || self.forward_rows(kernel, true, xa, half, h1a, h2a, oa),
                || self.forward_rows(kernel, true, xb, n - half, h1b, h2b, ob),
            );
            return;
        }
        let p = &self.params;
        dense(kernel, x, n, i0, &p[0], &p[1], d1, true, h1);
        dense(kernel, h1, n, d1, &p[2], &p[3], d2, true, h2);
        dense(kernel, h2, n, d2, &p[4], &p[5], a, false, out);
    }
}

/// Batches of at least this many rows run on several threads (see [`Mlp::forward`]).
pub const PAR_MIN_ROWS: usize = 512;

/// Parallel splits fall at multiples of this many rows: whole register tiles of both SIMD
/// kernels (8 rows for AVX-512, 6 for AVX2).
const ROW_BLOCK: usize = 24;

/// Reusable hidden-layer buffers of [`Mlp::forward`].
#[derive(Default, Clone, Debug)]
pub struct Scratch {
    h1: Vec<f32>,
    h2: Vec<f32>,
}

/// Which implementation of [`dense`] runs. All give bit-identical results: each output is
/// `b[j]` followed by `f32::mul_add` (one exactly rounded FMA) over `k = 0..K` in order, and the
/// ReLU is `max(v, 0)`; they differ only in vector width and register blocking.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SimdKernel {
    /// Portable code (the same arithmetic, whatever the compiler makes of it).
    Generic,
    /// AVX2+FMA intrinsics (6 rows x 16 outputs in 12 registers).
    Avx2,
    /// AVX-512F intrinsics (8 rows x 32 outputs in 16 registers).
    Avx512,
}

impl SimdKernel {
    /// The fastest kernel this CPU runs.
    pub fn detect() -> SimdKernel {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f")
                && std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                return SimdKernel::Avx512;
            }
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                return SimdKernel::Avx2;
            }
        }
        SimdKernel::Generic
    }

    /// True when this CPU can run `self`.
    pub fn available(self) -> bool {
        match self {
            SimdKernel::Generic => true,
            SimdKernel::Avx2 | SimdKernel::Avx512 => {
                let best = SimdKernel::detect();
                best == SimdKernel::Avx512 || best == self
            }
        }
    }
}

/// One call of a dense layer: `n` rows of `k` inputs `x`, weights `w` (`k x m`), biases `b`,
/// ReLU or not; every kernel below takes it with the output slice.
#[derive(Clone, Copy)]
struct Layer<'a> {
    x: &'a [f32],
    n: usize,
    k: usize,
    w: &'a [f32],
    b: &'a [f32],
    m: usize,
    relu: bool,
}

/// `out[r][j] = act(b[j] + sum_k x[r][k] * w[k][j])` with `kernel` (which must be
/// [`SimdKernel::available`]).
#[allow(clippy::too_many_arguments)]
pub fn dense(
    kernel: SimdKernel,
    x: &[f32],
    n: usize,
    k: usize,
    w: &[f32],
    b: &[f32],
    m: usize,
    relu: bool,
    out: &mut [f32],
) {
    assert!(x.len() >= n * k && w.len() == k * m && b.len() == m && out.len() >= n * m);
    assert!(
        kernel.available(),
        "kernel {kernel:?} not supported by this CPU"
    );
    let l = &Layer {
        x,
        n,
        k,
        w,
        b,
        m,
        relu,
    };
    match kernel {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: the CPU supports the features the functions are compiled for (checked above),
        // and the slice lengths were checked.
        SimdKernel::Avx512 => unsafe { simd::dense_avx512(l, out) },
        #[cfg(target_arch = "x86_64")]
        // SAFETY: as above.
        SimdKernel::Avx2 => unsafe { simd::dense_avx2(l, out) },
        _ => dense_generic(l, out),
    }
}

/// The SIMD kernels: one generic body ([`simd::rows`], [`simd::tile`]) over a register type,
/// compiled once per instruction set by the two `#[target_feature]` entry points.
#[cfg(target_arch = "x86_64")]
mod simd {
    use super::Layer;
    use std::arch::x86_64::*;

    /// A SIMD register of `f32` lanes and the operations the kernel does on it. One generic
    /// body ([`rows`], [`tile`]) serves both register widths; each operation is one AVX-512 or
    /// AVX2 intrinsic, so each width does the same operations in the same order as a kernel
    /// written out for it.
    trait Lanes: Copy {
        /// Lanes per register.
        const WIDTH: usize;
        /// Unaligned load of `WIDTH` values.
        unsafe fn load(p: *const f32) -> Self;
        /// `v` in every lane.
        unsafe fn splat(v: f32) -> Self;
        /// `a * b + c` with one rounding per lane (FMA).
        unsafe fn mul_add(a: Self, b: Self, c: Self) -> Self;
        /// `max(v, 0)` per lane: the second operand (0) for NaN and for zeros of either sign,
        /// as `f32::max(v, 0.0)` in the portable kernel.
        unsafe fn relu(v: Self) -> Self;
        /// Unaligned store of `WIDTH` values.
        unsafe fn store(self, p: *mut f32);
    }

    /// `impl Lanes` for one register type from its intrinsics.
    macro_rules! lanes {
        (
            $t:ty, $width:expr, $load:ident, $set1:ident, $fmadd:ident, $max:ident, $zero:ident,
            $store:ident
        ) => {
            impl Lanes for $t {
                const WIDTH: usize = $width;
                #[inline(always)]
                unsafe fn load(p: *const f32) -> Self {
                    $load(p)
                }
                #[inline(always)]
                unsafe fn splat(v: f32) -> Self {
                    $set1(v)
                }
                #[inline(always)]
                unsafe fn mul_add(a: Self, b: Self, c: Self) -> Self {
                    $fmadd(a, b, c)
                }
                #[inline(always)]
                unsafe fn relu(v: Self) -> Self {
                    $max(v, $zero())
                }
                #[inline(always)]
                unsafe fn store(self, p: *mut f32) {
                    $store(p, self)
                }
            }
        };
    }
    lanes!(
        __m512,
        16,
        _mm512_loadu_ps,
        _mm512_set1_ps,
        _mm512_fmadd_ps,
        _mm512_max_ps,
        _mm512_setzero_ps,
        _mm512_storeu_ps
    );
    lanes!(
        __m256,
        8,
        _mm256_loadu_ps,
        _mm256_set1_ps,
        _mm256_fmadd_ps,
        _mm256_max_ps,
        _mm256_setzero_ps,
        _mm256_storeu_ps
    );

    /// AVX-512 `dense`: tiles of 8 rows x 32 outputs (16 accumulators), 8 x 16 where `m` is a
    /// multiple of 16 only, 8 x 8 (AVX2 registers) where it is a multiple of 8 only; shorter
    /// tiles for the last rows; other widths fall back to the portable code.
    #[target_feature(enable = "avx512f,avx2,fma")]
    #[allow(clippy::too_many_arguments)]
    pub(super) unsafe fn dense_avx512(l: &Layer, out: &mut [f32]) {
        let m = l.m;
        if m.is_multiple_of(32) {
            rows::<__m512, 8, 2>(l, out)
        } else if m.is_multiple_of(16) {
            rows::<__m512, 8, 1>(l, out)
        } else if m.is_multiple_of(8) {
            rows::<__m256, 8, 1>(l, out)
        } else {
            super::dense_generic(l, out)
        }
    }

    /// AVX2 `dense`: tiles of 6 rows x 16 outputs (12 of the 16 registers accumulate, 2 hold
    /// weights, 1 the broadcast input) where `m` is a multiple of 16, 8 x 8 where it is a
    /// multiple of 8 only; other widths fall back to the portable code.
    #[target_feature(enable = "avx2,fma")]
    #[allow(clippy::too_many_arguments)]
    pub(super) unsafe fn dense_avx2(l: &Layer, out: &mut [f32]) {
        let m = l.m;
        if m.is_multiple_of(16) {
            rows::<__m256, 6, 2>(l, out)
        } else if m.is_multiple_of(8) {
            rows::<__m256, 8, 1>(l, out)
        } else {
            super::dense_generic(l, out)
        }
    }

    /// Rows in tiles of `R` (at most 8), outputs in tiles of `V` registers of `L`; inlined into
    /// each `#[target_feature]` entry point.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    unsafe fn rows<L: Lanes, const R: usize, const V: usize>(l: &Layer, out: &mut [f32]) {
        let Layer {
            x,
            n,
            k,
            w,
            b,
            m,
            relu,
        } = *l;
        let (xp, wp, bp, op) = (x.as_ptr(), w.as_ptr(), b.as_ptr(), out.as_mut_ptr());
        let mut r0 = 0;
        while r0 < n {
            let rows = (n - r0).min(R);
            let mut j0 = 0;
            while j0 < m {
                let (xr, orow) = (xp.add(r0 * k), op.add(r0 * m + j0));
                let (wj, bj) = (wp.add(j0), bp.add(j0));
                match rows {
                    8 => tile::<L, 8, V>(xr, k, wj, bj, m, relu, orow),
                    7 => tile::<L, 7, V>(xr, k, wj, bj, m, relu, orow),
                    6 => tile::<L, 6, V>(xr, k, wj, bj, m, relu, orow),
                    5 => tile::<L, 5, V>(xr, k, wj, bj, m, relu, orow),
                    4 => tile::<L, 4, V>(xr, k, wj, bj, m, relu, orow),
                    3 => tile::<L, 3, V>(xr, k, wj, bj, m, relu, orow),
                    2 => tile::<L, 2, V>(xr, k, wj, bj, m, relu, orow),
                    _ => tile::<L, 1, V>(xr, k, wj, bj, m, relu, orow),
                }
                j0 += L::WIDTH * V;
            }
            r0 += R;
        }
    }

    /// `R` rows x `V * L::WIDTH` outputs: `x` at the tile's first row (row stride `k`), `w` and
    /// `b` at its first output column (row stride `m` for `w`), `out` at its first element
    /// (stride `m`). Each accumulator starts at the bias and takes one FMA per `k` in order.
    #[inline(always)]
    unsafe fn tile<L: Lanes, const R: usize, const V: usize>(
        x: *const f32,
        k: usize,
        w: *const f32,
        b: *const f32,
        m: usize,
        relu: bool,
        out: *mut f32,
    ) {
        let bias: [L; V] = std::array::from_fn(|v| L::load(b.add(L::WIDTH * v)));
        let mut acc = [bias; R];
        for kk in 0..k {
            let wv: [L; V] = std::array::from_fn(|v| L::load(w.add(kk * m + L::WIDTH * v)));
            for (r, row) in acc.iter_mut().enumerate() {
                let a = L::splat(*x.add(r * k + kk));
                for v in 0..V {
                    row[v] = L::mul_add(a, wv[v], row[v]);
                }
            }
        }
        for (r, row) in acc.iter().enumerate() {
            for (v, &val) in row.iter().enumerate() {
                let val = if relu { L::relu(val) } else { val };
                val.store(out.add(r * m + L::WIDTH * v));
            }
        }
    }
}

#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn dense_generic(l: &Layer, out: &mut [f32]) {
    let m = l.m;
    if m.is_multiple_of(16) {
        dense_lanes::<16>(l, out)
    } else if m.is_multiple_of(8) {
        dense_lanes::<8>(l, out)
    } else {
        dense_lanes::<1>(l, out)
    }
}

#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn dense_lanes<const L: usize>(l: &Layer, out: &mut [f32]) {
    let Layer {
        x,
        n,
        k,
        w,
        b,
        m,
        relu,
    } = *l;
    const R: usize = 4;
    let mut r0 = 0;
    while r0 < n {
        let rows = (n - r0).min(R);
        let mut j0 = 0;
        while j0 < m {
            let mut acc = [[0.0f32; L]; R];
            for row in acc.iter_mut() {
                row.copy_from_slice(&b[j0..j0 + L]);
            }
            if rows == R {
                let xr: [&[f32]; R] = std::array::from_fn(|r| &x[(r0 + r) * k..(r0 + r + 1) * k]);
                for kk in 0..k {
                    let wr: &[f32; L] = w[kk * m + j0..kk * m + j0 + L].try_into().expect("lane");
                    for r in 0..R {
                        let a = xr[r][kk];
                        for j in 0..L {
                            acc[r][j] = a.mul_add(wr[j], acc[r][j]);
                        }
                    }
                }
            } else {
                for r in 0..rows {
                    let xr = &x[(r0 + r) * k..(r0 + r + 1) * k];
                    for (kk, &a) in xr.iter().enumerate() {
                        let wr = &w[kk * m + j0..kk * m + j0 + L];
                        for j in 0..L {
                            acc[r][j] = a.mul_add(wr[j], acc[r][j]);
                        }
                    }
                }
            }
            for r in 0..rows {
                let o = &mut out[(r0 + r) * m + j0..(r0 + r) * m + j0 + L];
                for j in 0..L {
                    o[j] = if relu { acc[r][j].max(0.0) } else { acc[r][j] };
                }
            }
            j0 += L;
        }
        r0 += R;
    }
}

/// Index of the largest Q-value among allowed moves (ties to the lower index), `None` if no move
/// is allowed.
pub fn masked_argmax(q: &[f32], mask: &[bool; 8]) -> Option<usize> {
    let mut best: Option<(usize, f32)> = None;
    for (i, (&v, &ok)) in q.iter().zip(mask).enumerate() {
        if ok && best.is_none_or(|(_, bv)| v > bv) {
            best = Some((i, v));
        }
    }
    best.map(|(i, _)| i)
}

/// Largest Q-value among allowed moves, `None` if no move is allowed.
pub fn masked_max(q: &[f32], mask: &[bool; 8]) -> Option<f32> {
    masked_argmax(q, mask).map(|i| q[i])
}

/// The Q-network as a burn module (used for the gradient step).
#[derive(Module, Debug)]
pub struct QNet {
    /// Layer 1 weights `[input, hidden]`.
    pub w1: Param<Tensor<2>>,
    /// Layer 1 bias.
    pub b1: Param<Tensor<1>>,
    /// Layer 2 weights `[hidden, hidden]`.
    pub w2: Param<Tensor<2>>,
    /// Layer 2 bias.
    pub b2: Param<Tensor<1>>,
    /// Layer 3 weights `[hidden, 8]`.
    pub w3: Param<Tensor<2>>,
    /// Layer 3 bias.
    pub b3: Param<Tensor<1>>,
}

impl QNet {
    /// A trainable module holding `mlp`'s weights on `device` (parameter ids 1..=6).
    pub fn from_mlp(mlp: &Mlp, device: &Device) -> QNet {
        let dims = mlp.dims();
        let grad = |t: Tensor<2>| {
            if device.is_autodiff() {
                t.require_grad()
            } else {
                t
            }
        };
        let grad1 = |t: Tensor<1>| {
            if device.is_autodiff() {
                t.require_grad()
            } else {
                t
            }
        };
        let w = |l: usize| {
            let (fi, fo) = dims[l];
            let t = grad(Tensor::<2>::from_data(
                TensorData::new(mlp.params[2 * l].clone(), [fi, fo]),
                device,
            ));
            Param::initialized(ParamId::from(2 * l as u64 + 1), t)
        };
        let b = |l: usize| {
            let fo = dims[l].1;
            let t = grad1(Tensor::<1>::from_data(
                TensorData::new(mlp.params[2 * l + 1].clone(), [fo]),
                device,
            ));
            Param::initialized(ParamId::from(2 * l as u64 + 2), t)
        };
        QNet {
            w1: w(0),
            b1: b(0),
            w2: w(1),
            b2: b(1),
            w3: w(2),
            b3: b(2),
        }
    }

    /// Q-values `[batch, 8]` of states `[batch, input]`.
    pub fn forward(&self, x: Tensor<2>) -> Tensor<2> {
        let h = activation::relu(x.matmul(self.w1.val()) + self.b1.val().unsqueeze::<2>());
        let h = activation::relu(h.matmul(self.w2.val()) + self.b2.val().unsqueeze::<2>());
        h.matmul(self.w3.val()) + self.b3.val().unsqueeze::<2>()
    }

    /// The weights as plain matrices.
    pub fn to_mlp(&self, arch: &Arch) -> Mlp {
        let v2 = |p: &Param<Tensor<2>>| {
            p.val()
                .into_data()
                .try_into_vec::<f32>()
                .expect("f32 weights")
        };
        let v1 =
            |p: &Param<Tensor<1>>| p.val().into_data().try_into_vec::<f32>().expect("f32 bias");
        Mlp {
            arch: arch.clone(),
            params: [
                v2(&self.w1),
                v1(&self.b1),
                v2(&self.w2),
                v1(&self.b2),
                v2(&self.w3),
                v1(&self.b3),
            ],
        }
    }

    /// Parameter ids in `[w1, b1, w2, b2, w3, b3]` order.
    pub fn param_ids(&self) -> [ParamId; 6] {
        [
            self.w1.id, self.b1.id, self.w2.id, self.b2.id, self.w3.id, self.b3.id,
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn hand_written_forward_matches_burn() {
        let arch = Arch {
            input: 13,
            hidden: 64,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mlp = Mlp::init(arch.clone(), &mut rng);
        let n = 7;
        let x: Vec<f32> = (0..n * 13).map(|_| rng.random_range(-1.0..1.0)).collect();
        let mut out = Vec::new();
        mlp.forward(&x, n, &mut Scratch::default(), &mut out);
        let device = Device::flex();
        let net = QNet::from_mlp(&mlp, &device);
        let q = net.forward(Tensor::<2>::from_data(TensorData::new(x, [n, 13]), &device));
        let q = q.into_data().try_into_vec::<f32>().unwrap();
        for (a, b) in out.iter().zip(&q) {
            assert!((a - b).abs() < 1e-4, "{a} vs {b}");
        }
        assert_eq!(net.to_mlp(&arch), mlp);
    }

    /// Random values with exact zeros, negative zeros and repeated values mixed in.
    fn values(rng: &mut ChaCha8Rng, n: usize, scale: f32) -> Vec<f32> {
        (0..n)
            .map(|_| match rng.random_range(0..10) {
                0 => 0.0,
                1 => -0.0,
                2 => 0.5,
                _ => rng.random_range(-scale..scale),
            })
            .collect()
    }

    fn bits(v: &[f32]) -> Vec<u32> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    #[test]
    fn every_kernel_gives_the_same_bits() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let kernels = [SimdKernel::Generic, SimdKernel::Avx2, SimdKernel::Avx512];
        for &(k, m) in &[
            (49, 128),
            (128, 128),
            (128, 8),
            (13, 64),
            (5, 48),
            (9, 16),
            (7, 24),
            (6, 3),
        ] {
            let w = values(&mut rng, k * m, 0.5);
            let b = values(&mut rng, m, 0.5);
            for n in [1, 2, 3, 7, 8, 9, 15, 16, 17, 40, 129] {
                let x = values(&mut rng, n * k, 1.0);
                for relu in [false, true] {
                    let mut want = vec![f32::NAN; n * m];
                    dense(SimdKernel::Generic, &x, n, k, &w, &b, m, relu, &mut want);
                    for kernel in kernels.into_iter().filter(|k| k.available()) {
                        let mut got = vec![f32::NAN; n * m];
                        dense(kernel, &x, n, k, &w, &b, m, relu, &mut got);
                        assert_eq!(bits(&got), bits(&want), "{kernel:?} k={k} m={m} n={n}");
                    }
                }
            }
        }
    }

    #[test]
    fn relu_of_nan_and_zeros_matches_the_portable_kernel() {
        // b = NaN, -0.0, +0.0 with all-zero inputs: the pre-activation is the bias itself.
        let (k, m) = (3, 32);
        let w = vec![0.0f32; k * m];
        let b: Vec<f32> = (0..m).map(|j| [f32::NAN, -0.0, 0.0, -1.0][j % 4]).collect();
        let x = vec![0.0f32; 9 * k];
        let mut want = vec![1.0f32; 9 * m];
        dense(SimdKernel::Generic, &x, 9, k, &w, &b, m, true, &mut want);
        for kernel in [SimdKernel::Avx2, SimdKernel::Avx512] {
            if kernel.available() {
                let mut got = vec![1.0f32; 9 * m];
                dense(kernel, &x, 9, k, &w, &b, m, true, &mut got);
                assert_eq!(bits(&got), bits(&want), "{kernel:?}");
            }
        }
    }

    #[test]
    fn threaded_forward_is_the_serial_forward_bit_for_bit() {
        let arch = Arch {
            input: crate::features::N_FEATURES,
            hidden: 128,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mlp = Mlp::init(arch.clone(), &mut rng);
        for n in [PAR_MIN_ROWS, PAR_MIN_ROWS + 1, 4096, 4099] {
            let x = values(&mut rng, n * arch.input, 1.0);
            let (mut a, mut b) = (Vec::new(), Vec::new());
            mlp.forward(&x, n, &mut Scratch::default(), &mut a);
            mlp.forward_serial(&x, n, &mut Scratch::default(), &mut b);
            assert_eq!(bits(&a), bits(&b), "n={n}");
            // Row by row with the portable kernel (the reference arithmetic).
            let mut h1 = vec![0.0; 128];
            let mut h2 = vec![0.0; 128];
            let mut q = vec![0.0; 8];
            for r in (0..n).step_by(97) {
                let p = &mlp.params;
                let xr = &x[r * arch.input..(r + 1) * arch.input];
                dense(
                    SimdKernel::Generic,
                    xr,
                    1,
                    arch.input,
                    &p[0],
                    &p[1],
                    128,
                    true,
                    &mut h1,
                );
                dense(
                    SimdKernel::Generic,
                    &h1,
                    1,
                    128,
                    &p[2],
                    &p[3],
                    128,
                    true,
                    &mut h2,
                );
                dense(
                    SimdKernel::Generic,
                    &h2,
                    1,
                    128,
                    &p[4],
                    &p[5],
                    8,
                    false,
                    &mut q,
                );
                assert_eq!(bits(&q), bits(&a[r * 8..(r + 1) * 8]), "row {r}");
            }
        }
    }

    #[test]
    fn shipped_checkpoint_gives_the_same_bits_with_every_kernel() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../models/dsrqn-default.ckpt"
        );
        let mlp = crate::checkpoint::load_policy(std::path::Path::new(path)).expect("shipped");
        let [(i0, d1), (_, d2), (_, a)] = mlp.dims();
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let n = 1000;
        let x = values(&mut rng, n * i0, 1.0);
        let run = |kernel: SimdKernel| {
            let p = &mlp.params;
            let (mut h1, mut h2, mut q) = (vec![0.0; n * d1], vec![0.0; n * d2], vec![0.0; n * a]);
            dense(kernel, &x, n, i0, &p[0], &p[1], d1, true, &mut h1);
            dense(kernel, &h1, n, d1, &p[2], &p[3], d2, true, &mut h2);
            dense(kernel, &h2, n, d2, &p[4], &p[5], a, false, &mut q);
            bits(&q)
        };
        let want = run(SimdKernel::Generic);
        for kernel in [SimdKernel::Avx2, SimdKernel::Avx512] {
            if kernel.available() {
                assert_eq!(run(kernel), want, "{kernel:?}");
            }
        }
        let mut got = Vec::new();
        mlp.forward(&x, n, &mut Scratch::default(), &mut got);
        assert_eq!(bits(&got), want);
    }

    #[test]
    fn masked_argmax_respects_mask() {
        let q = [5.0, 1.0, 2.0, 9.0, 0.0, 0.0, 0.0, 3.0];
        let mut mask = [true; 8];
        assert_eq!(masked_argmax(&q, &mask), Some(3));
        mask[3] = false;
        mask[0] = false;
        assert_eq!(masked_argmax(&q, &mask), Some(7));
        assert_eq!(masked_argmax(&q, &[false; 8]), None);
    }
}
