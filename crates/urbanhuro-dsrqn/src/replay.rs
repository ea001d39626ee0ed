//! Experience replay: a ring buffer of transitions `(s, a, r, s', mask', done)` in flat arrays.
//!
//! Per transition it stores `2 * F` `f32` state values, one action byte, one `f32` reward, the
//! next state's allowed moves as one bit-mask byte and one `done` byte: `8 F + 7` bytes, so 399
//! bytes at `F = 49` and 399 MB at the default capacity of 10^6 ([`ReplayBuffer::bytes_for`]).
//! Storage grows with the buffer (amortized doubling is avoided by reserving the capacity in
//! steps), so a small run never allocates the full capacity. Sampling is uniform with
//! replacement from a caller-supplied ChaCha8 stream, so a run is reproducible from its seed and
//! a checkpoint.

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
}

/// One sampled mini-batch, flat.
#[derive(Default, Clone, Debug)]
pub struct Batch {
    /// States, `n * F`.
    pub state: Vec<f32>,
    /// Actions.
    pub action: Vec<i64>,
    /// Rewards.
    pub reward: Vec<f32>,
    /// Next states, `n * F`.
    pub next: Vec<f32>,
    /// Allowed moves in the next state.
    pub mask: Vec<[bool; 8]>,
    /// Terminal flags.
    pub done: Vec<bool>,
    /// The buffer slot of each sample.
    pub slots: Vec<usize>,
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
        }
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

    /// Stores one transition, overwriting the oldest when full.
    pub fn push(&mut self, s: &[f32], a: u8, r: f32, s2: &[f32], mask: &[bool; 8], done: bool) {
        assert_eq!(s.len(), self.f);
        assert_eq!(s2.len(), self.f);
        let bits = pack_mask(mask);
        let done = done as u8;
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

    /// Samples `n` transitions uniformly with replacement into `out`.
    pub fn sample(&self, n: usize, rng: &mut ChaCha8Rng, out: &mut Batch) {
        assert!(!self.is_empty(), "sampling an empty replay buffer");
        out.slots.clear();
        out.slots
            .extend((0..n).map(|_| rng.random_range(0..self.len)));
        self.gather(out);
    }

    /// Copies the transitions of `out.slots` into `out`'s other columns.
    fn gather(&self, out: &mut Batch) {
        let f = self.f;
        out.state.clear();
        out.next.clear();
        out.action.clear();
        out.reward.clear();
        out.mask.clear();
        out.done.clear();
        for &i in &out.slots {
            out.state.extend_from_slice(&self.state[i * f..(i + 1) * f]);
            out.next.extend_from_slice(&self.next[i * f..(i + 1) * f]);
            out.action.push(self.action[i] as i64);
            out.reward.push(self.reward[i]);
            out.mask.push(unpack_mask(self.mask[i]));
            out.done.push(self.done[i] != 0);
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
        let need = 32 + len * (8 * f + 7);
        if b.len() != need {
            return Err(format!(
                "replay section has {} bytes, expected {need} for {len} transitions",
                b.len()
            ));
        }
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
        })
    }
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
}
