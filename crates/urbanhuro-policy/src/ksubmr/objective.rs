//! The dispatch objective of paper Eqs. (6)-(7) and (13)-(14), evaluated from scratch and
//! incrementally:
//!
//! `f(S) = R_d(S) + V(S) * (1 - rho(S))`, `R_d(S) = sum r_d(o, d)`, `V(S) = lambda * sum v_s(o, d)`,
//! `rho(S) = 1 / (|S| (|S| - 1)) * sum_{m != n} k(dis_mn)` (and `rho = 0` when `|S| < 2`).
//!
//! **`dis_mn`** (the paper leaves it open; model-spec section 5 suggests this): the mean of the
//! pickup-pickup and the drop-off-drop-off straight-line distances of the two assignments' orders,
//! in metres. It depends on the orders only, never on the agents, so two assignments of one set
//! (distinct orders) are compared by where their deliveries start and end.
//!
//! **Kernel.** Eq. (14) prints `exp(-dis / (2 sigma^2))`. With `dis` in metres and `sigma` = 250 m
//! that is `exp(-dis / 125 km)`: nearly 1 for any two points of a city, so `rho` is about 1 and the
//! sensing term nearly vanishes — not what "sigma controls the effective influence radius" means.
//! The default [`KernelShape::Gaussian`] reads it as the usual RBF `exp(-dis^2 / (2 sigma^2))`
//! (0.61 at 250 m, 0.14 at 500 m, 3.4e-4 at 1 km); [`KernelShape::Exponential`] keeps the printed form.
//!
//! **Truncation (exact statement).** The kernel used everywhere, in the incremental gains and in
//! [`Objective::evaluate`] alike, is `k(d) = kernel(d)` for `d <= cutoff` and `0` beyond, with
//! `cutoff = cutoff_sigmas * sigma` (default 1 km). So incremental and from-scratch values are the
//! same function (tested); the truncated objective differs from the untruncated Gaussian one by at
//! most `exp(-cutoff^2 / (2 sigma^2))` per pair in `rho`, i.e. `|delta rho| <= 3.4e-4` by default.
//!
//! **Incremental gains.** With `n = |S|`, `P = sum_{m < n} k`, the gain of adding `e = (o, d)` is
//! `r_d + v (1 - rho') + V (rho - rho')` with `rho' = 2 (P + K_o) / ((n + 1) n)` and
//! `K_o = sum_{m in S} k(dis(o, m))`. `K_o` is kept for every order: inserting an assignment pushes
//! its kernel value to the orders within the cutoff, found in a spatial hash of order midpoints
//! (cells of side `>= cutoff`; `dis <= cutoff` implies the midpoints are within `cutoff`, hence in
//! adjacent cells). A gain then costs O(1) and an insertion O(orders within the cutoff), never
//! O(|S|). (Pushing to orders rather than pulling from the chosen set gives the same numbers and is
//! cheaper here, because the threshold greedy asks for many more gains than it makes insertions.)

use super::config::{KernelShape, KsubmrConfig};
use super::instance::{InstOrder, Instance};

/// How the objective is evaluated.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Objective {
    /// `lambda` of Eq. (5).
    pub lambda: f64,
    /// The redundancy kernel, `None` for the modular objective.
    pub redundancy: Option<RedundancyKernel>,
}

/// The truncated kernel `k(dis)` of Eq. (14).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RedundancyKernel {
    /// Shape.
    pub kernel: KernelShape,
    /// `sigma`, metres.
    pub sigma_m: f64,
    /// Beyond this distance (metres) the kernel is 0.
    pub cutoff_m: f64,
}

impl RedundancyKernel {
    /// `dis_mn`: mean of pickup-pickup and drop-off-drop-off distances, metres.
    #[inline]
    pub fn dis(a: &InstOrder, b: &InstOrder) -> f64 {
        let dp = (a.pickup[0] - b.pickup[0]).hypot(a.pickup[1] - b.pickup[1]);
        let dq = (a.dropoff[0] - b.dropoff[0]).hypot(a.dropoff[1] - b.dropoff[1]);
        0.5 * (dp + dq)
    }

    /// The truncated kernel at distance `d`.
    #[inline]
    pub fn k(&self, d: f64) -> f64 {
        if d > self.cutoff_m {
            return 0.0;
        }
        let s2 = 2.0 * self.sigma_m * self.sigma_m;
        match self.kernel {
            KernelShape::Gaussian => (-(d * d) / s2).exp(),
            KernelShape::Exponential => (-d / s2).exp(),
        }
    }
}

impl Objective {
    /// The objective a configuration asks for.
    pub fn from_config(cfg: &KsubmrConfig) -> Objective {
        Objective {
            lambda: cfg.lambda,
            redundancy: cfg.redundancy.then(|| RedundancyKernel {
                kernel: cfg.kernel,
                sigma_m: cfg.sigma_m,
                cutoff_m: cfg.cutoff_m(),
            }),
        }
    }

    /// The modular objective `sum r_d + lambda * sum v_s` (the exact solver's objective).
    pub fn modular(lambda: f64) -> Objective {
        Objective {
            lambda,
            redundancy: None,
        }
    }

    /// `f(S)` from scratch for the pairs `chosen` (indices into `inst.pairs`), summing all
    /// `|S|(|S|-1)/2` kernel pairs. For tests and reports; the solvers never call it.
    pub fn evaluate(&self, inst: &Instance, chosen: &[usize]) -> f64 {
        let r: f64 = chosen.iter().map(|&p| inst.pairs[p].r_d).sum();
        let v: f64 = chosen
            .iter()
            .map(|&p| self.lambda * inst.pairs[p].v_s)
            .sum();
        let Some(kr) = &self.redundancy else {
            return r + v;
        };
        let n = chosen.len();
        let mut pk = 0.0;
        for i in 0..n {
            let a = &inst.orders[inst.pairs[chosen[i]].order as usize];
            for &pj in &chosen[i + 1..] {
                let b = &inst.orders[inst.pairs[pj].order as usize];
                pk += kr.k(RedundancyKernel::dis(a, b));
            }
        }
        r + v * (1.0 - rho(n, pk))
    }
}

/// `rho` for `n` assignments whose unordered kernel sum is `pk`.
#[inline]
pub(crate) fn rho(n: usize, pk: f64) -> f64 {
    if n < 2 {
        0.0
    } else {
        2.0 * pk / (n as f64 * (n as f64 - 1.0))
    }
}

/// Spatial hash of order midpoints, cells of side `>= cutoff` (CSR, orders ascending per cell).
/// A partition's hash holds only its own orders: a local state never needs the others' `K_o`.
pub(crate) struct OrderHash {
    w: i64,
    h: i64,
    cell_of: Vec<u32>,
    start: Vec<u32>,
    items: Vec<u32>,
    /// Midpoint of each item (parallel to `items`), for the cheap pre-filter.
    item_mid: Vec<[f64; 2]>,
}

/// At most this many hash cells per axis (a huge cutoff gives one cell: every order is a neighbour).
const MAX_CELLS_PER_AXIS: f64 = 256.0;

impl OrderHash {
    /// The hash of every order of the instance.
    pub(crate) fn new(inst: &Instance, cutoff_m: f64) -> OrderHash {
        let all: Vec<u32> = (0..inst.orders.len() as u32).collect();
        OrderHash::of_members(inst, &all, cutoff_m)
    }

    /// The hash of the orders `members` (ascending); any order of the instance may be queried.
    pub(crate) fn of_members(inst: &Instance, members: &[u32], cutoff_m: f64) -> OrderHash {
        let mids: Vec<[f64; 2]> = inst.orders.iter().map(midpoint).collect();
        let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
        for m in members.iter().map(|&o| &mids[o as usize]) {
            x0 = x0.min(m[0]);
            y0 = y0.min(m[1]);
            x1 = x1.max(m[0]);
            y1 = y1.max(m[1]);
        }
        if members.is_empty() {
            (x0, y0, x1, y1) = (0.0, 0.0, 0.0, 0.0);
        }
        let extent = (x1 - x0).max(y1 - y0).max(1.0);
        let side = cutoff_m.max(extent / MAX_CELLS_PER_AXIS).max(1e-9);
        let w = ((x1 - x0) / side).floor() as i64 + 1;
        let h = ((y1 - y0) / side).floor() as i64 + 1;
        let cell_of: Vec<u32> = mids
            .iter()
            .map(|m| {
                let cx = (((m[0] - x0) / side).floor() as i64).clamp(0, w - 1);
                let cy = (((m[1] - y0) / side).floor() as i64).clamp(0, h - 1);
                (cy * w + cx) as u32
            })
            .collect();
        let mut start = vec![0u32; (w * h) as usize + 1];
        for &o in members {
            start[cell_of[o as usize] as usize + 1] += 1;
        }
        for i in 0..(w * h) as usize {
            start[i + 1] += start[i];
        }
        let mut fill = start.clone();
        let mut items = vec![0u32; members.len()];
        let mut item_mid = vec![[0.0; 2]; members.len()];
        for &o in members {
            let c = cell_of[o as usize] as usize;
            items[fill[c] as usize] = o;
            item_mid[fill[c] as usize] = mids[o as usize];
            fill[c] += 1;
        }
        OrderHash {
            w,
            h,
            cell_of,
            start,
            items,
            item_mid,
        }
    }

    /// Calls `f` on every order in the 3 x 3 cells around order `o` (including `o`) whose midpoint
    /// lies within `radius` of `mid` (a necessary condition for `dis <= radius`), in a fixed order.
    #[inline]
    pub(crate) fn for_each_near(&self, o: u32, mid: [f64; 2], radius: f64, mut f: impl FnMut(u32)) {
        // A little slack so rounding never drops a pair that `k` keeps (`k` applies the exact cutoff).
        let r = radius * (1.0 + 1e-9) + 1e-9;
        let r2 = r * r;
        let c = self.cell_of[o as usize] as i64;
        let (cx, cy) = (c % self.w, c / self.w);
        for y in (cy - 1).max(0)..=(cy + 1).min(self.h - 1) {
            for x in (cx - 1).max(0)..=(cx + 1).min(self.w - 1) {
                let k = (y * self.w + x) as usize;
                let range = self.start[k] as usize..self.start[k + 1] as usize;
                for (&q, m) in self.items[range.clone()].iter().zip(&self.item_mid[range]) {
                    let (dx, dy) = (m[0] - mid[0], m[1] - mid[1]);
                    if dx * dx + dy * dy <= r2 {
                        f(q);
                    }
                }
            }
        }
    }
}

pub(crate) fn midpoint(o: &InstOrder) -> [f64; 2] {
    [
        0.5 * (o.pickup[0] + o.dropoff[0]),
        0.5 * (o.pickup[1] + o.dropoff[1]),
    ]
}

/// A partial assignment with everything its gains need: sums, per-order kernel sums `K_o`,
/// agent loads.
pub(crate) struct ObjState<'a> {
    inst: &'a Instance,
    obj: Objective,
    hash: Option<&'a OrderHash>,
    n: usize,
    r_sum: f64,
    v_sum: f64,
    p_sum: f64,
    kern: Vec<f64>,
    /// Chosen pair per order (`u32::MAX` = none).
    pub(crate) of_order: Vec<u32>,
    /// Orders taken per agent.
    pub(crate) load: Vec<u32>,
    /// Chosen pairs in insertion order.
    pub(crate) chosen: Vec<u32>,
}

/// No pair chosen for this order.
pub(crate) const NONE: u32 = u32::MAX;

impl<'a> ObjState<'a> {
    /// The empty set. `hash` is required when the objective has a redundancy kernel.
    pub(crate) fn new(inst: &'a Instance, obj: Objective, hash: Option<&'a OrderHash>) -> Self {
        assert!(
            obj.redundancy.is_none() || hash.is_some(),
            "redundancy needs the order hash"
        );
        ObjState {
            inst,
            obj,
            hash,
            n: 0,
            r_sum: 0.0,
            v_sum: 0.0,
            p_sum: 0.0,
            kern: if obj.redundancy.is_some() {
                vec![0.0; inst.orders.len()]
            } else {
                Vec::new()
            },
            of_order: vec![NONE; inst.orders.len()],
            load: vec![0; inst.capacity.len()],
            chosen: Vec::new(),
        }
    }

    /// `f(S)`.
    pub(crate) fn value(&self) -> f64 {
        self.r_sum + self.v_sum * (1.0 - rho(self.n, self.p_sum))
    }

    /// Whether pair `p` may be added: its order is free and its agent has spare capacity.
    #[inline]
    pub(crate) fn feasible(&self, p: u32) -> bool {
        let q = &self.inst.pairs[p as usize];
        self.of_order[q.order as usize] == NONE
            && self.load[q.agent as usize] < self.inst.capacity[q.agent as usize]
    }

    /// `f(S + p) - f(S)` in O(1).
    #[inline]
    pub(crate) fn gain(&self, p: u32) -> f64 {
        let q = &self.inst.pairs[p as usize];
        let v = self.obj.lambda * q.v_s;
        if self.obj.redundancy.is_none() {
            return q.r_d + v;
        }
        let rho_old = rho(self.n, self.p_sum);
        let rho_new = rho(self.n + 1, self.p_sum + self.kern[q.order as usize]);
        q.r_d + v * (1.0 - rho_new) + self.v_sum * (rho_old - rho_new)
    }

    /// Adds pair `p` (the caller checked [`ObjState::feasible`]).
    pub(crate) fn insert(&mut self, p: u32) {
        let q = self.inst.pairs[p as usize];
        debug_assert!(self.feasible(p));
        self.of_order[q.order as usize] = p;
        self.load[q.agent as usize] += 1;
        self.chosen.push(p);
        self.r_sum += q.r_d;
        self.v_sum += self.obj.lambda * q.v_s;
        self.n += 1;
        if let (Some(kr), Some(hash)) = (self.obj.redundancy, self.hash) {
            self.p_sum += self.kern[q.order as usize];
            let orders = &self.inst.orders;
            let a = &orders[q.order as usize];
            let kern = &mut self.kern;
            let of_order = &self.of_order;
            // Assigned orders never need their K_o again, so they are skipped.
            hash.for_each_near(q.order, midpoint(a), kr.cutoff_m, |o| {
                if of_order[o as usize] == NONE {
                    kern[o as usize] += kr.k(RedundancyKernel::dis(a, &orders[o as usize]));
                }
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ksubmr::instance::Pair;

    fn inst() -> Instance {
        let o = |key, x: f64, y: f64| InstOrder {
            key,
            pickup: [x, y],
            dropoff: [x + 300.0, y - 200.0],
        };
        Instance {
            orders: vec![
                o(1, 0.0, 0.0),
                o(2, 100.0, 50.0),
                o(3, 2000.0, 0.0),
                o(4, 400.0, 400.0),
            ],
            capacity: vec![2, 2],
            pairs: vec![
                Pair {
                    order: 0,
                    agent: 0,
                    r_d: 5.0,
                    v_s: 3.0,
                },
                Pair {
                    order: 1,
                    agent: 0,
                    r_d: 4.0,
                    v_s: 6.0,
                },
                Pair {
                    order: 2,
                    agent: 1,
                    r_d: 6.0,
                    v_s: 1.0,
                },
                Pair {
                    order: 3,
                    agent: 1,
                    r_d: 2.0,
                    v_s: 9.0,
                },
            ],
        }
    }

    #[test]
    fn incremental_matches_from_scratch_by_hand() {
        let inst = inst();
        let cfg = KsubmrConfig::default();
        let obj = Objective::from_config(&cfg);
        let hash = OrderHash::new(&inst, cfg.cutoff_m());
        let mut st = ObjState::new(&inst, obj, Some(&hash));
        let mut chosen = Vec::new();
        for p in [1u32, 0, 3, 2] {
            let before = obj.evaluate(&inst, &chosen);
            let g = st.gain(p);
            chosen.push(p as usize);
            let after = obj.evaluate(&inst, &chosen);
            assert!(
                (after - before - g).abs() < 1e-9,
                "{p}: {g} vs {}",
                after - before
            );
            st.insert(p);
            assert!((st.value() - after).abs() < 1e-9);
        }
    }

    #[test]
    fn kernel_truncates_exactly_at_the_cutoff() {
        let k = RedundancyKernel {
            kernel: KernelShape::Gaussian,
            sigma_m: 250.0,
            cutoff_m: 1000.0,
        };
        assert_eq!(k.k(0.0), 1.0);
        assert!((k.k(250.0) - (-0.5f64).exp()).abs() < 1e-15);
        assert!(k.k(1000.0) > 0.0);
        assert_eq!(k.k(1000.0 + 1e-9), 0.0);
        let e = RedundancyKernel {
            kernel: KernelShape::Exponential,
            ..k
        };
        // The printed form is nearly flat: 0.992 at 1 km.
        assert!((e.k(1000.0) - (-1000.0f64 / 125_000.0).exp()).abs() < 1e-15);
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(64))]

        /// Random instances and random insertion sequences: every incremental gain equals the
        /// difference of two from-scratch evaluations, for both kernels and tight cutoffs.
        #[test]
        fn incremental_gain_equals_from_scratch_difference(
            pts in proptest::collection::vec((0.0..2500.0f64, 0.0..2500.0f64, 0.0..2500.0f64,
                0.0..2500.0f64, 0.0..10.0f64, -2.0..20.0f64, 0u32..4), 1..60),
            gauss in proptest::bool::ANY,
            cutoff in 50.0..3000.0f64,
            lambda in 0.0..2.0f64,
        ) {
            let inst = Instance {
                orders: pts.iter().enumerate().map(|(i, p)| InstOrder {
                    key: i as u64, pickup: [p.0, p.1], dropoff: [p.2, p.3],
                }).collect(),
                capacity: vec![u32::MAX; 4],
                pairs: pts.iter().enumerate().map(|(i, p)| Pair {
                    order: i as u32, agent: p.6, r_d: p.4, v_s: p.5,
                }).collect(),
            };
            let obj = Objective {
                lambda,
                redundancy: Some(RedundancyKernel {
                    kernel: if gauss { KernelShape::Gaussian } else { KernelShape::Exponential },
                    sigma_m: 250.0,
                    cutoff_m: cutoff,
                }),
            };
            let hash = OrderHash::new(&inst, cutoff);
            let mut st = ObjState::new(&inst, obj, Some(&hash));
            let mut chosen = Vec::new();
            let mut before = 0.0;
            // Insert in a scrambled order; check the gain of every remaining pair each time.
            let mut seq: Vec<u32> = (0..inst.pairs.len() as u32).collect();
            seq.sort_by_key(|&p| (p as u64).wrapping_mul(0x9E37_79B9) % 1009);
            for &p in &seq {
                for &q in &seq {
                    if st.feasible(q) {
                        let mut with = chosen.clone();
                        with.push(q as usize);
                        let d = obj.evaluate(&inst, &with) - before;
                        let g = st.gain(q);
                        proptest::prop_assert!((d - g).abs() <= 1e-9 * (1.0 + before.abs()),
                            "gain {} vs from scratch {}", g, d);
                    }
                }
                st.insert(p);
                chosen.push(p as usize);
                before = obj.evaluate(&inst, &chosen);
                proptest::prop_assert!((st.value() - before).abs() <= 1e-9 * (1.0 + before.abs()));
            }
        }
    }
}
