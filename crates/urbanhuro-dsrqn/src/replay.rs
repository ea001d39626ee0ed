//! Experience replay: a ring buffer of transitions `(s, a, r, s', mask', done, k)` in flat
//! arrays: `r` the discounted rewards of the `k` moves from `s` to `s'` (`k = 1` but for
//! `dsrqn.n_step` returns).
//!
//! Per transition it stores `2 * F` `f32` state values, one action byte (bits 0-2 the move; bit 3
//! set when a teacher router labelled the state, for `dsrqn.imitation_weight`, and bits 4-6 the
//! teacher's move: [`action_byte`]), one `f32` reward, the
//! next state's allowed moves as one bit-mask byte and one byte of `done` (bit 0) and `k - 1`
//! (the bits above; a one-step transition's byte is its `done` flag alone):
//! `8 F + 7` bytes, so 399 bytes at `F = 49` and 399 MB at the default capacity of 10^6
//! ([`ReplayBuffer::bytes_for`]). Storage grows with the buffer (amortized doubling is avoided
//! by reserving the capacity in steps), so a small run never allocates the full capacity.
//! Sampling is uniform with replacement from a caller-supplied ChaCha8 stream, so a run is
//! reproducible from its seed and a checkpoint; a buffer made with
//! [`ReplayBuffer::with_priorities`] can also sample by priority ([`crate::priority`], 8 more
//! bytes a transition and 16 bytes a slot of the sum tree).

use crate::priority::SumTree;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// The replay ring buffer.
#[derive(Clone, Debug, PartialEq)]
pub struct ReplayBuffer {
    capacity: usize,
    f: usize,
    len: usize,
    cursor: usize,
    pub(crate) state: Vec<f32>,
    pub(crate) next: Vec<f32>,
    pub(crate) action: Vec<u8>,
    pub(crate) reward: Vec<f32>,
    pub(crate) mask: Vec<u8>,
    pub(crate) done: Vec<u8>,
    /// Sampling priorities, for prioritized replay.
    pub(crate) priorities: Option<SumTree>,
}

/// One sampled mini-batch, flat.
#[derive(Default, Clone, Debug)]
pub struct Batch {
    /// States, `n * F`.
    pub state: Vec<f32>,
    /// Actions.
    pub action: Vec<i64>,
    /// The teacher's move in each state, if a teacher labelled it.
    pub teacher: Vec<Option<u8>>,
    /// Rewards.
    pub reward: Vec<f32>,
    /// Next states, `n * F`.
    pub next: Vec<f32>,
    /// Allowed moves in the next state.
    pub mask: Vec<[bool; 8]>,
    /// Terminal flags.
    pub done: Vec<bool>,
    /// Moves from the state to the next state (`gamma^steps` discounts the bootstrap).
    pub steps: Vec<u32>,
    /// The buffer slot of each sample.
    pub slots: Vec<usize>,
    /// Importance-sampling weight of each sample's loss (1 for uniform sampling).
    pub weight: Vec<f32>,
}

impl ReplayBuffer {
    /// An empty buffer for `capacity` transitions of states of length `f`.
    pub fn new(capacity: usize, f: usize) -> ReplayBuffer {
        assert!(capacity > 0 && f > 0);
        ReplayBuffer {
            capacity,
            f,
            len: 0,
            cursor: 0,
            state: Vec::new(),
            next: Vec::new(),
            action: Vec::new(),
            reward: Vec::new(),
            mask: Vec::new(),
            done: Vec::new(),
            priorities: None,
        }
    }

    /// This buffer with sampling priorities (prioritized replay); transitions already stored
    /// get priority 1.
    pub fn with_priorities(mut self) -> ReplayBuffer {
        let mut t = SumTree::new(self.capacity);
        for i in 0..self.len {
            t.set_max(i);
        }
        self.priorities = Some(t);
        self
    }

    /// Whether the buffer keeps sampling priorities.
    pub fn is_prioritized(&self) -> bool {
        self.priorities.is_some()
    }

    /// Bytes of transition storage of a full buffer of `capacity` states of length `f`.
    pub fn bytes_for(capacity: usize, f: usize) -> usize {
        capacity * (2 * f * std::mem::size_of::<f32>() + 1 + 4 + 1 + 1)
    }

    /// Capacity in transitions.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// State length.
    pub fn state_len(&self) -> usize {
        self.f
    }

    /// Transitions stored.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Index the next transition is written to.
    pub fn cursor(&self) -> usize {
        self.cursor
    }

    /// Stores one one-step transition, overwriting the oldest when full.
    pub fn push(&mut self, s: &[f32], a: u8, r: f32, s2: &[f32], mask: &[bool; 8], done: bool) {
        self.push_steps(s, a, r, s2, mask, done, 1);
    }

    /// Stores a transition of `steps` moves (1..=128; `r` their discounted rewards).
    #[allow(clippy::too_many_arguments)]
    pub fn push_steps(
        &mut self,
        s: &[f32],
        a: u8,
        r: f32,
        s2: &[f32],
        mask: &[bool; 8],
        done: bool,
        steps: u32,
    ) {
        assert_eq!(s.len(), self.f);
        assert_eq!(s2.len(), self.f);
        assert!((1..=128).contains(&steps), "{steps} steps");
        let bits = pack_mask(mask);
        let done = done as u8 | ((steps - 1) as u8) << 1;
        if let Some(t) = &mut self.priorities {
            t.set_max(self.cursor);
        }
        if self.len < self.capacity && self.cursor == self.len {
            if self.action.len() == self.action.capacity() {
                let more = self.len.max(1024).min(self.capacity - self.len);
                self.state.reserve_exact(more * self.f);
                self.next.reserve_exact(more * self.f);
                self.action.reserve_exact(more);
                self.reward.reserve_exact(more);
                self.mask.reserve_exact(more);
                self.done.reserve_exact(more);
            }
            self.state.extend_from_slice(s);
            self.next.extend_from_slice(s2);
            self.action.push(a);
            self.reward.push(r);
            self.mask.push(bits);
            self.done.push(done);
            self.len += 1;
        } else {
            let i = self.cursor;
            self.state[i * self.f..(i + 1) * self.f].copy_from_slice(s);
            self.next[i * self.f..(i + 1) * self.f].copy_from_slice(s2);
            self.action[i] = a;
            self.reward[i] = r;
            self.mask[i] = bits;
            self.done[i] = done;
        }
        self.cursor = (self.cursor + 1) % self.capacity;
    }

    /// Samples `n` transitions uniformly with replacement into `out` (weights 1).
    pub fn sample(&self, n: usize, rng: &mut ChaCha8Rng, out: &mut Batch) {
        assert!(!self.is_empty(), "sampling an empty replay buffer");
        out.slots.clear();
        out.slots
            .extend((0..n).map(|_| rng.random_range(0..self.len)));
        out.weight.clear();
        out.weight.resize(n, 1.0);
        self.gather(out);
    }

    /// Samples `n` transitions by priority into `out`, with their importance-sampling weights
    /// for `beta` ([`SumTree::sample`]); uniform when the buffer has no priorities.
    pub fn sample_prioritized(&self, n: usize, beta: f64, rng: &mut ChaCha8Rng, out: &mut Batch) {
        let Some(t) = &self.priorities else {
            return self.sample(n, rng, out);
        };
        assert!(!self.is_empty(), "sampling an empty replay buffer");
        t.sample(n, self.len, beta, rng, &mut out.slots, &mut out.weight);
        self.gather(out);
    }

    /// Sets the priorities of the transitions in `slots` from their TD errors `td`
    /// ([`crate::priority::priority`]). Nothing without priorities.
    pub fn update_priorities(&mut self, slots: &[usize], td: &[f32], alpha: f64) {
        if let Some(t) = &mut self.priorities {
            for (&i, &d) in slots.iter().zip(td) {
                t.set(i, crate::priority::priority(d, alpha));
            }
        }
    }

    /// Copies the transitions of `out.slots` into `out`'s other columns.
    fn gather(&self, out: &mut Batch) {
        let f = self.f;
        out.state.clear();
        out.next.clear();
        out.action.clear();
        out.teacher.clear();
        out.reward.clear();
        out.mask.clear();
        out.done.clear();
        out.steps.clear();
        for &i in &out.slots {
            out.state.extend_from_slice(&self.state[i * f..(i + 1) * f]);
            out.next.extend_from_slice(&self.next[i * f..(i + 1) * f]);
            let a = self.action[i];
            out.action.push((a & 7) as i64);
            out.teacher.push((a & 8 != 0).then_some((a >> 4) & 7));
            out.reward.push(self.reward[i]);
            out.mask.push(unpack_mask(self.mask[i]));
            out.done.push(self.done[i] & 1 != 0);
            out.steps.push(1 + u32::from(self.done[i] >> 1));
        }
    }

    /// Serializes the filled part (little-endian) for a checkpoint.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut b = Vec::with_capacity(32 + self.len * (8 * self.f + 7));
        for v in [self.capacity, self.f, self.len, self.cursor] {
            b.extend_from_slice(&(v as u64).to_le_bytes());
        }
        for v in self.state.iter().chain(&self.next) {
            b.extend_from_slice(&v.to_le_bytes());
        }
        for v in &self.reward {
            b.extend_from_slice(&v.to_le_bytes());
        }
        b.extend_from_slice(&self.action);
        b.extend_from_slice(&self.mask);
        b.extend_from_slice(&self.done);
        if let Some(t) = &self.priorities {
            b.extend_from_slice(&t.to_bytes(self.len));
        }
        b
    }

    /// Inverse of [`ReplayBuffer::to_bytes`]; describes what is wrong on failure.
    pub fn from_bytes(b: &[u8]) -> Result<ReplayBuffer, String> {
        let word = |i: usize| -> Result<usize, String> {
            b.get(i * 8..i * 8 + 8)
                .map(|s| u64::from_le_bytes(s.try_into().expect("8 bytes")) as usize)
                .ok_or_else(|| "replay header truncated".to_string())
        };
        let (capacity, f, len, cursor) = (word(0)?, word(1)?, word(2)?, word(3)?);
        if capacity == 0 || f == 0 || len > capacity || cursor >= capacity {
            return Err(format!(
                "replay header inconsistent (capacity {capacity}, state length {f}, len {len}, cursor {cursor})"
            ));
        }
        // The transitions, then (prioritized replay) the largest priority and one per transition.
        let need = 32 + len * (8 * f + 7);
        let with_priorities = need + 8 * (len + 1);
        if b.len() != need && b.len() != with_priorities {
            return Err(format!(
                "replay section has {} bytes, expected {need} for {len} transitions (or \
                 {with_priorities} with their priorities)",
                b.len()
            ));
        }
        let priorities = if b.len() == with_priorities {
            Some(SumTree::from_bytes(&b[need..], capacity, len)?)
        } else {
            None
        };
        let mut p = 32;
        let mut floats = |n: usize| {
            let v: Vec<f32> = b[p..p + 4 * n]
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes")))
                .collect();
            p += 4 * n;
            v
        };
        let state = floats(len * f);
        let next = floats(len * f);
        let reward = floats(len);
        let mut bytes = |n: usize| {
            let v = b[p..p + n].to_vec();
            p += n;
            v
        };
        let action = bytes(len);
        let mask = bytes(len);
        let done = bytes(len);
        Ok(ReplayBuffer {
            capacity,
            f,
            len,
            cursor,
            state,
            next,
            action,
            reward,
            mask,
            done,
            priorities,
        })
    }
}

/// The stored action byte of move `a` (0..8) with the teacher's move `teacher`, if any: bits 0-2
/// the move, bit 3 set with a teacher, bits 4-6 its move. Without a teacher the byte is the move
/// alone, as in buffers written before teachers existed.
pub fn action_byte(a: u8, teacher: Option<u8>) -> u8 {
    debug_assert!(a < 8 && teacher.is_none_or(|t| t < 8));
    a | teacher.map_or(0, |t| 8 | (t << 4))
}

fn pack_mask(m: &[bool; 8]) -> u8 {
    m.iter()
        .enumerate()
        .fold(0u8, |acc, (i, &ok)| acc | ((ok as u8) << i))
}

fn unpack_mask(b: u8) -> [bool; 8] {
    std::array::from_fn(|i| b & (1 << i) != 0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn million_transitions_fit_in_600_mb() {
        let bytes = ReplayBuffer::bytes_for(1_000_000, crate::features::N_FEATURES);
        assert!(bytes < 600_000_000, "{bytes} bytes");
        assert_eq!(bytes, 1_000_000 * (8 * crate::features::N_FEATURES + 7));
    }

    #[test]
    fn ring_overwrites_oldest_and_round_trips() {
        let mut rb = ReplayBuffer::new(3, 2);
        for i in 0..5 {
            let v = i as f32;
            let mut m = [false; 8];
            m[i % 8] = true;
            rb.push(&[v, v], i as u8, v, &[v + 1.0, v], &m, i == 4);
        }
        assert_eq!(rb.len(), 3);
        assert_eq!(rb.cursor(), 2);
        assert_eq!(rb.action, vec![3, 4, 2]);
        let back = ReplayBuffer::from_bytes(&rb.to_bytes()).unwrap();
        assert_eq!(back, rb);
        let mut b1 = Batch::default();
        let mut b2 = Batch::default();
        rb.sample(16, &mut ChaCha8Rng::seed_from_u64(1), &mut b1);
        back.sample(16, &mut ChaCha8Rng::seed_from_u64(1), &mut b2);
        assert_eq!(b1.action, b2.action);
        assert!(b1
            .mask
            .iter()
            .zip(&b1.action)
            .all(|(m, &a)| m[(a as usize) % 8]));
        let bytes = rb.to_bytes();
        assert!(ReplayBuffer::from_bytes(&bytes[..bytes.len() - 1]).is_err());
    }

    /// A teacher's label rides in the action byte: a transition samples back as its move and
    /// the teacher's, one without a teacher as its move and no label (its byte is the move).
    #[test]
    fn teacher_labels_ride_in_the_action_byte() {
        let mut rb = ReplayBuffer::new(2, 1);
        let m = [true; 8];
        rb.push(&[0.0], action_byte(5, Some(2)), 0.0, &[0.0], &m, false);
        rb.push(&[1.0], action_byte(7, None), 0.0, &[1.0], &m, false);
        assert_eq!(rb.action[1], 7);
        let mut b = Batch::default();
        rb.sample(32, &mut ChaCha8Rng::seed_from_u64(3), &mut b);
        for i in 0..32 {
            let want = if b.state[i] == 0.0 {
                (5, Some(2))
            } else {
                (7, None)
            };
            assert_eq!((b.action[i], b.teacher[i]), want);
        }
    }
}
