//! Spatial index of available agents: a uniform bucket grid over the city (written by hand: the
//! query needs per-kind speeds and the simulator's availability rule, and a bucket grid is a few
//! dozen lines). Dispatch policies use it to find candidate agents near a pickup without ever
//! scanning all order x agent pairs (model-spec section 5).

use crate::city::{City, Nearby};
use crate::events::AgentIdx;
use crate::grid::CellId;

/// Side of one bucket, in cells (10 cells = 500 m at the default cell size).
const BUCKET: i32 = 10;

/// Buckets of available agents.
#[derive(Default)]
pub(crate) struct AgentIndex {
    bw: i32,
    bh: i32,
    buckets: Vec<Vec<AgentIdx>>,
}

impl AgentIndex {
    /// Rebuilds the index from the agents with spare capacity.
    pub(crate) fn rebuilt(mut self, city: &City) -> AgentIndex {
        let bw = (city.grid.width as i32 + BUCKET - 1) / BUCKET;
        let bh = (city.grid.height as i32 + BUCKET - 1) / BUCKET;
        let mut buckets = std::mem::take(&mut self.buckets);
        buckets.resize_with((bw * bh) as usize, Vec::new);
        for b in buckets.iter_mut() {
            b.clear();
        }
        for a in 0..city.agents.len() as AgentIdx {
            if city.spare_capacity(a) > 0 {
                let (x, y) = city.grid.xy(city.agent(a).cell);
                buckets[((y / BUCKET) * bw + x / BUCKET) as usize].push(a);
            }
        }
        AgentIndex { bw, bh, buckets }
    }

    /// The `k` nearest agents passing `keep`, by travel minutes, ascending by `(minutes, agent)`.
    pub(crate) fn nearest(
        &self,
        city: &City,
        cell: CellId,
        k: usize,
        max_minutes: f64,
        keep: impl Fn(AgentIdx) -> bool,
    ) -> Vec<Nearby> {
        let mut out: Vec<Nearby> = Vec::new();
        if k == 0 || self.buckets.is_empty() {
            return out;
        }
        let fastest = city
            .fastest_courier_cells_per_min()
            .max(city.speed_cells_per_min(crate::city::AgentKind::Robot));
        let (cx, cy) = city.grid.xy(cell);
        let (bx, by) = (cx / BUCKET, cy / BUCKET);
        let max_ring = self.bw.max(self.bh);
        for r in 0..=max_ring {
            // Every agent in ring r is at least (r - 1) * BUCKET cells away.
            let lower = ((r - 1).max(0) * BUCKET) as f64 / fastest;
            if lower > max_minutes {
                break;
            }
            if out.len() >= k && lower > out[k - 1].minutes {
                break;
            }
            // The k-th best so far: an agent whose lower bound is above it (or above
            // `max_minutes`) cannot enter the answer, so its search is skipped. Exact: the bound
            // never exceeds the travel time, and ties at the k-th are searched.
            let cut = if out.len() >= k {
                out[k - 1].minutes.min(max_minutes)
            } else {
                max_minutes
            };
            for y in (by - r)..=(by + r) {
                if y < 0 || y >= self.bh {
                    continue;
                }
                let on_edge_row = y == by - r || y == by + r;
                let step = if on_edge_row { 1 } else { (2 * r).max(1) };
                let mut x = bx - r;
                while x <= bx + r {
                    if x >= 0 && x < self.bw {
                        for &a in &self.buckets[(y * self.bw + x) as usize] {
                            if !keep(a) {
                                continue;
                            }
                            let ag = city.agent(a);
                            let bound = city.travel_min_lower_bound(ag.kind, ag.cell, cell);
                            if bound.is_some_and(|b| b > cut) {
                                continue;
                            }
                            let m = city.travel_min(ag.kind, ag.cell, cell);
                            if m <= max_minutes {
                                out.push(Nearby {
                                    agent: a,
                                    minutes: m,
                                });
                            }
                        }
                    }
                    x += step;
                }
            }
            out.sort_by(|p, q| p.minutes.total_cmp(&q.minutes).then(p.agent.cmp(&q.agent)));
            out.truncate(k);
        }
        out
    }
}
