//! Incremental per-block sensing tallies (paper Sec. II, "sensing"; model-spec section 3): for
//! every block of [`TALLY_BLOCK`] x [`TALLY_BLOCK`] cells, how many of its robot-open cells
//! (and how much of their sensing weight) were sensed within the sensing memory, kept up to
//! date as cells are sensed and as their memory runs out, so that routers and the DSRQN state
//! read region values without a pass over the grid.
//!
//! A cell sensed at minute `t` stays sensed until minute `t + memory` ([`City::is_unsensed`]).
//! The tally counts a cell when it turns from unsensed to sensed, and keeps the cells sensed at
//! each of the last `memory` minutes in a ring of buckets (one entry per cell and minute, the
//! cells the agents touched). At minute `now` the bucket of `now - memory` is emptied: a cell
//! in it whose last sensing is still that minute turns unsensed and leaves the count. So the
//! work per slot is proportional to the cells sensed, never to the grid: at 1.19 M cells and
//! 4,000 robots a slot touches about 16,000 cells.
//!
//! Tested against a recount from [`City::is_unsensed`] over every cell
//! (`tests::tally_equals_a_recount`).
//!
//! [`City::is_unsensed`]: crate::City::is_unsensed

use crate::grid::{CellId, Grid};

/// Side of a tally block, in cells (the DSRQN state's finest block, Sec. III-B).
pub const TALLY_BLOCK: u32 = 5;

/// Sensed-within-memory counts per [`TALLY_BLOCK`]-cell block of one grid.
#[derive(Clone, Debug, Default)]
pub struct SensingTally {
    /// Blocks per row and per column.
    bw: u32,
    bh: u32,
    /// Robot-open cells per block, and their summed sensing weight.
    open: Vec<u32>,
    open_weight: Vec<f64>,
    /// Robot-open cells sensed within the memory per block, and their summed weight.
    sensed: Vec<u32>,
    sensed_weight: Vec<f64>,
    /// Bucket `t % memory`: robot-open cells sensed at minute `t` (each at most once).
    ring: Vec<Vec<CellId>>,
    /// Every minute before this one has been expired.
    expired_to: i64,
}

impl SensingTally {
    /// An empty tally (nothing sensed) of `grid` with a sensing memory of `memory` minutes,
    /// starting at minute `start`.
    pub fn new(grid: &Grid, memory: u32, start: u32) -> SensingTally {
        let b = TALLY_BLOCK;
        let (bw, bh) = (grid.width.div_ceil(b), grid.height.div_ceil(b));
        let n = (bw * bh) as usize;
        let mut open = vec![0u32; n];
        let mut open_weight = vec![0.0f64; n];
        for c in 0..grid.len() as CellId {
            if grid.rv_accessible(c) {
                let i = block_index(grid, bw, c);
                open[i] += 1;
                open_weight[i] += f64::from(grid.weight(c));
            }
        }
        SensingTally {
            bw,
            bh,
            open,
            open_weight,
            sensed: vec![0; n],
            sensed_weight: vec![0.0; n],
            ring: vec![Vec::new(); memory.max(1) as usize],
            expired_to: i64::from(start) - i64::from(memory.max(1)),
        }
    }

    /// Records that `c` is sensed at minute `t`; `last` is the minute it was last sensed before
    /// (`i32::MIN / 2`: never) and `was_unsensed` what [`crate::City::is_unsensed`] said.
    pub(crate) fn sense(&mut self, grid: &Grid, c: CellId, t: u32, last: i32, was_unsensed: bool) {
        if !grid.rv_accessible(c) {
            return;
        }
        let i = block_index(grid, self.bw, c);
        if was_unsensed {
            self.sensed[i] += 1;
            self.sensed_weight[i] += f64::from(grid.weight(c));
        }
        if i64::from(last) != i64::from(t) {
            let m = self.ring.len();
            self.ring[t as usize % m].push(c);
        }
    }

    /// Expires every minute up to `now - memory` (call when the clock reaches `now`, before
    /// anything is sensed at `now`); `last_sensed` is the city's minute of last sensing per cell.
    pub(crate) fn advance(&mut self, grid: &Grid, now: u32, last_sensed: &[i32]) {
        let m = self.ring.len() as i64;
        let until = i64::from(now) - m;
        while self.expired_to <= until {
            let t = self.expired_to;
            self.expired_to += 1;
            if t < 0 {
                continue;
            }
            let bucket = std::mem::take(&mut self.ring[(t % m) as usize]);
            for &c in &bucket {
                if i64::from(last_sensed[c as usize]) == t {
                    let i = block_index(grid, self.bw, c);
                    self.sensed[i] -= 1;
                    self.sensed_weight[i] -= f64::from(grid.weight(c));
                }
            }
            let mut bucket = bucket;
            bucket.clear();
            self.ring[(t % m) as usize] = bucket;
        }
    }

    /// Blocks per row and per column.
    pub fn blocks(&self) -> (u32, u32) {
        (self.bw, self.bh)
    }

    /// The block of cell `c` (index `by * bw + bx`).
    #[inline]
    pub fn block_of(&self, grid: &Grid, c: CellId) -> usize {
        block_index(grid, self.bw, c)
    }

    /// Robot-open cells of block `b`.
    #[inline]
    pub fn open(&self, b: usize) -> u32 {
        self.open[b]
    }

    /// Robot-open cells of block `b` unsensed now.
    #[inline]
    pub fn unsensed(&self, b: usize) -> u32 {
        self.open[b] - self.sensed[b]
    }

    /// Summed sensing weight of the robot-open cells of block `b` unsensed now (never below 0).
    #[inline]
    pub fn unsensed_weight(&self, b: usize) -> f64 {
        (self.open_weight[b] - self.sensed_weight[b]).max(0.0)
    }
}

#[inline]
fn block_index(grid: &Grid, bw: u32, c: CellId) -> usize {
    let (x, y) = (c % grid.width, c / grid.width);
    ((y / TALLY_BLOCK) * bw + x / TALLY_BLOCK) as usize
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The tally after random sensing equals a recount of every block from the last-sensed
    /// minutes, at every minute, on a grid with closed and weighted cells and blocks cut by
    /// the grid's edge.
    #[test]
    fn tally_equals_a_recount() {
        let mut grid = Grid::open(23, 17, 50.0);
        let n = grid.len();
        grid.rv_open = Some((0..n).map(|c| c % 7 != 3).collect());
        grid.weight = Some((0..n).map(|c| 0.25 * (c % 5) as f32).collect());
        let memory = 6;
        let mut tally = SensingTally::new(&grid, memory, 10);
        let mut last = vec![i32::MIN / 2; n];
        let mut state = 12345u64;
        let mut rand = |k: u64| {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 33) % k
        };
        for t in 10..60u32 {
            tally.advance(&grid, t, &last);
            for _ in 0..rand(40) {
                let c = rand(n as u64) as usize;
                let unsensed = i64::from(t) - i64::from(last[c]) >= i64::from(memory);
                tally.sense(&grid, c as CellId, t, last[c], unsensed);
                last[c] = t as i32;
            }
            // Recount as `City::is_unsensed` at the next minute.
            let next = i64::from(t) + 1;
            tally.advance(&grid, t + 1, &last);
            let (bw, bh) = tally.blocks();
            let mut unsensed = vec![0u32; (bw * bh) as usize];
            let mut weight = vec![0.0f64; unsensed.len()];
            for (c, &l) in last.iter().enumerate() {
                let c = c as CellId;
                if grid.rv_accessible(c) && next - i64::from(l) >= i64::from(memory) {
                    let b = tally.block_of(&grid, c);
                    unsensed[b] += 1;
                    weight[b] += f64::from(grid.weight(c));
                }
            }
            for (b, (&u, &w)) in unsensed.iter().zip(&weight).enumerate() {
                assert_eq!(tally.unsensed(b), u, "minute {t}, block {b}");
                assert_eq!(tally.unsensed_weight(b), w, "minute {t}, block {b}");
            }
        }
    }
}
