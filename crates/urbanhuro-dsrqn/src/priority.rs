//! Prioritized experience replay (Schaul et al., 2016, "Prioritized Experience Replay",
//! proportional variant): the sampling weights of the replay buffer's transitions.
//!
//! Transition `i` has priority `p_i = (|delta_i| + PRIORITY_EPS)^alpha`, `delta_i` its TD error
//! when it was last in a batch; a new transition gets the largest priority seen so far, so it is
//! sampled at least about once. A batch of `n` is drawn stratified: the total priority is cut
//! into `n` equal segments and one transition is drawn in each, with probability `p_i / sum p`
//! inside its segment. Each sample carries the importance-sampling weight
//! `w_i = (len * P(i))^-beta`, divided by the largest weight of its batch (the paper divides by
//! the largest weight over the whole buffer; the batch's is the common practice and needs no
//! minimum tree), which corrects the bias of the non-uniform sampling as `beta` goes to 1.
//!
//! Priorities live in a sum tree over the buffer's slots (a complete binary tree whose inner
//! nodes hold the sums of their children), so that an update and a draw cost `O(log capacity)`.
//! No crate of the workspace has one and the well-kept ones elsewhere are tied to their RL
//! frameworks, so the forty lines are written here. Sums are `f64` and updated in a fixed
//! order, so a run is bit-reproducible from its seed and a checkpoint.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// Added to `|delta|` so that no transition's priority is 0 (it would never be drawn again).
pub const PRIORITY_EPS: f64 = 1e-3;

/// The priority of a transition whose TD error is `td`: `(|td| + PRIORITY_EPS)^alpha`.
pub fn priority(td: f32, alpha: f64) -> f64 {
    (td.abs() as f64 + PRIORITY_EPS).powf(alpha)
}

/// Priorities of a replay buffer's slots in a sum tree.
#[derive(Clone, Debug, PartialEq)]
pub struct SumTree {
    /// Leaves: the first power of two at least the buffer's capacity.
    leaves: usize,
    /// `tree[1]` is the root, `tree[leaves + i]` slot `i`'s priority, `tree[0]` unused.
    tree: Vec<f64>,
    /// The largest priority given so far (new transitions get it).
    max: f64,
}

impl SumTree {
    /// Priorities for `capacity` slots, all 0.
    pub fn new(capacity: usize) -> SumTree {
        let leaves = capacity.max(1).next_power_of_two();
        SumTree {
            leaves,
            tree: vec![0.0; 2 * leaves],
            max: 1.0,
        }
    }

    /// The sum of all priorities.
    pub fn total(&self) -> f64 {
        self.tree[1]
    }

    /// Slot `i`'s priority.
    pub fn get(&self, i: usize) -> f64 {
        self.tree[self.leaves + i]
    }

    /// The largest priority given so far (1 before any update).
    pub fn max(&self) -> f64 {
        self.max
    }

    /// Sets slot `i`'s priority to `p` (finite, >= 0).
    pub fn set(&mut self, i: usize, p: f64) {
        debug_assert!(p.is_finite() && p >= 0.0, "priority {p}");
        let mut k = self.leaves + i;
        self.tree[k] = p;
        self.max = self.max.max(p);
        while k > 1 {
            k /= 2;
            self.tree[k] = self.tree[2 * k] + self.tree[2 * k + 1];
        }
    }

    /// Gives slot `i` the largest priority so far (a new transition).
    pub fn set_max(&mut self, i: usize) {
        self.set(i, self.max);
    }

    /// The slot whose prefix-sum interval holds `u` (`0 <= u < total`), among the first `len`.
    fn find(&self, mut u: f64, len: usize) -> usize {
        let mut k = 1;
        while k < self.leaves {
            let left = self.tree[2 * k];
            if u < left {
                k *= 2;
            } else {
                u -= left;
                k = 2 * k + 1;
            }
        }
        // Rounding can walk past the last non-empty slot; the empty ones have priority 0.
        (k - self.leaves).min(len - 1)
    }

    /// Draws `n` slots among the first `len`, one per equal segment of the total priority, into
    /// `slots`, with their importance-sampling weights for `beta` (largest 1) into `weights`.
    pub fn sample(
        &self,
        n: usize,
        len: usize,
        beta: f64,
        rng: &mut ChaCha8Rng,
        slots: &mut Vec<usize>,
        weights: &mut Vec<f32>,
    ) {
        assert!(len > 0 && self.total() > 0.0, "sampling empty priorities");
        slots.clear();
        weights.clear();
        let total = self.total();
        let segment = total / n as f64;
        let mut raw = Vec::with_capacity(n);
        for k in 0..n {
            let u = ((k as f64 + rng.random::<f64>()) * segment).min(total * (1.0 - 1e-12));
            let i = self.find(u, len);
            slots.push(i);
            // A slot of priority 0 (possible only by rounding) is weighted as the smallest.
            let p = self.get(i).max(f64::MIN_POSITIVE) / total;
            raw.push((len as f64 * p).powf(-beta));
        }
        let top = raw.iter().copied().fold(0.0f64, f64::max);
        weights.extend(raw.iter().map(|w| (w / top) as f32));
    }

    /// The leaves of the first `len` slots and the largest priority, little-endian, for a
    /// checkpoint.
    pub fn to_bytes(&self, len: usize) -> Vec<u8> {
        let mut b = Vec::with_capacity(8 * (len + 1));
        b.extend_from_slice(&self.max.to_le_bytes());
        for i in 0..len {
            b.extend_from_slice(&self.get(i).to_le_bytes());
        }
        b
    }

    /// Inverse of [`SumTree::to_bytes`] for a buffer of `capacity` slots.
    pub fn from_bytes(b: &[u8], capacity: usize, len: usize) -> Result<SumTree, String> {
        if b.len() != 8 * (len + 1) {
            return Err(format!(
                "replay priorities have {} bytes, expected {} for {len} transitions",
                b.len(),
                8 * (len + 1)
            ));
        }
        let word = |k: usize| f64::from_le_bytes(b[8 * k..8 * k + 8].try_into().expect("8 bytes"));
        let mut t = SumTree::new(capacity);
        for i in 0..len {
            let p = word(i + 1);
            if !(p.is_finite() && p >= 0.0) {
                return Err(format!("replay priority {i} is {p}"));
            }
            t.set(i, p);
        }
        t.max = word(0);
        if !(t.max.is_finite() && t.max > 0.0) {
            return Err(format!("largest replay priority is {}", t.max));
        }
        Ok(t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn sums_and_draws_follow_the_priorities() {
        let mut t = SumTree::new(5);
        for (i, p) in [1.0, 0.0, 3.0, 0.5, 0.5].into_iter().enumerate() {
            t.set(i, p);
        }
        assert_eq!(t.total(), 5.0);
        assert_eq!(t.max(), 3.0);
        // Prefix intervals: slot 0 [0, 1), slot 2 [1, 4), slot 3 [4, 4.5), slot 4 [4.5, 5).
        assert_eq!(t.find(0.99, 5), 0);
        assert_eq!(t.find(1.0, 5), 2);
        assert_eq!(t.find(4.2, 5), 3);
        assert_eq!(t.find(4.9, 5), 4);
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let (mut slots, mut w) = (vec![], vec![]);
        let mut count = [0u32; 5];
        for _ in 0..2_000 {
            t.sample(10, 5, 1.0, &mut rng, &mut slots, &mut w);
            for &i in &slots {
                count[i] += 1;
            }
        }
        assert_eq!(count[1], 0, "a slot of priority 0 is never drawn");
        let share = |i: usize| count[i] as f64 / 20_000.0;
        assert!((share(0) - 0.2).abs() < 0.02, "{count:?}");
        assert!((share(2) - 0.6).abs() < 0.02, "{count:?}");
        // beta = 1: weights are inversely proportional to the priority, the largest 1.
        t.sample(10, 5, 1.0, &mut rng, &mut slots, &mut w);
        for (&i, &wi) in slots.iter().zip(&w) {
            let expect = (0.5 / t.get(i)) as f32;
            assert!((wi - expect).abs() < 1e-6, "slot {i}: {wi} vs {expect}");
        }
    }

    #[test]
    fn round_trips_through_bytes() {
        let mut t = SumTree::new(6);
        for i in 0..4 {
            t.set(i, 0.25 * (i + 1) as f64);
        }
        t.set_max(4);
        let back = SumTree::from_bytes(&t.to_bytes(5), 6, 5).unwrap();
        assert_eq!(back, t);
        assert!(SumTree::from_bytes(&t.to_bytes(5), 6, 4).is_err());
    }
}
