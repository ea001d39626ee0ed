//! Exact shortest paths on a grid that is uniform outside a box (model-spec section 2, "couriers
//! follow the road graph when loaded"; the partial road extract of the real-data experiments).
//!
//! A road extract covers part of a day's area: inside its box couriers move at the speed of each
//! road (or off-road), robots only on road cells; outside it every move is the open grid's, one
//! cost per cell of length. [`Grid::astar`] searches the whole grid for every query. This table
//! answers the same queries by lookup:
//!
//! * the **inner box** is the bounding box of the cells with a move whose cost is not the uniform
//!   one (a road, a slower off-road move, a closed neighbour); every move out of a cell outside it
//!   costs `len * unit`;
//! * the **core** is the inner box grown by one cell (clipped to the grid), the inner box plus a
//!   **ring** of uniform cells around it. For every pair of core cells the table holds the least
//!   cost and the move into the target on one least-cost path (a Dijkstra from each core cell
//!   over the moves between core cells);
//! * outside the core, paths are **staircases**: the least cost between two cells with no
//!   non-uniform move on the way is the octile distance times the unit, reached by the path that
//!   makes its diagonal moves first or the one that makes them last (one per column or row of
//!   the dominant axis; if any octile path avoids the inner box, one of these two does, since
//!   they are the highest and lowest such paths).
//!
//! A query between cells `a` and `b` is then: both in the core, the table; one outside, the
//! least over the ring cells `r` of a staircase to `r` that avoids the inner box plus the table
//! from `r`; both outside, that through two ring cells or the staircase from `a` to `b` when it
//! avoids the inner box. Exact because a least-cost path between core cells never needs to leave
//! the core (outside it every move costs the same, and a path that leaves the ring's bounding
//! rectangle and comes back is no shorter than one along the ring), and a least-cost path from a
//! cell outside the core reaches the core first at a ring cell by a staircase. Tested against
//! the plain search on every pair of random small grids and on random pairs of the shared road
//! extract (`urbanhuro-data`'s real-data tests).
//!
//! Written by hand: the decomposition rests on the grid's own geometry (a uniform outside and a
//! box), which no graph crate knows; on the whole grid as a graph, contraction hierarchies
//! (`fast_paths`) took 53 s to prepare a 38,800-cell extract and answered in 335 us, slower than
//! this table's build and 50x its queries.
//!
//! Ties: among paths of equal cost the table's choice (first ring cell in row order, diagonal
//! moves first) can differ from A*'s; costs agree to rounding (sums in another order).

use crate::grid::{CellId, Dir, Grid, GridPath, DIAG};
use rayon::prelude::*;

/// Core cells at most (the table holds 9 bytes per pair: 151 MB at this size). Larger cores
/// are searched by A* instead.
pub const MAX_CORE_CELLS: usize = 4096;

/// An inclusive cell rectangle.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Rect {
    x0: i32,
    y0: i32,
    x1: i32,
    y1: i32,
}

impl Rect {
    #[inline]
    fn contains(&self, x: i32, y: i32) -> bool {
        x >= self.x0 && x <= self.x1 && y >= self.y0 && y <= self.y1
    }

    fn width(&self) -> usize {
        (self.x1 - self.x0 + 1) as usize
    }

    fn cells(&self) -> usize {
        self.width() * (self.y1 - self.y0 + 1) as usize
    }

    /// Whether the cells `(x, y) + k (ux, uy)` for `k` in `1..=len` meet the rectangle.
    #[inline]
    fn hit_by(&self, (x, y): (i32, i32), (ux, uy): (i32, i32), len: i32) -> bool {
        // The range of k in 1..=len with lo <= v + k u <= hi.
        let range = |v: i32, u: i32, lo: i32, hi: i32| -> (i32, i32) {
            match u {
                0 if v >= lo && v <= hi => (1, len),
                0 => (1, 0),
                1 => ((lo - v).max(1), (hi - v).min(len)),
                _ => ((v - hi).max(1), (v - lo).min(len)),
            }
        };
        let (a0, a1) = range(x, ux, self.x0, self.x1);
        let (b0, b1) = range(y, uy, self.y0, self.y1);
        a0.max(b0) <= a1.min(b1)
    }
}

/// A staircase from one cell to another: its moves as (diagonal, count) then (straight, count)
/// or the other order.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Stair {
    diagonal_first: bool,
}

/// Which least-cost route a query takes (see the module doc).
#[derive(Clone, Copy, Debug)]
enum Route {
    /// Both ends in the core.
    Core,
    /// A staircase from end to end.
    Direct(Stair),
    /// A staircase to ring cell `r`, then the core.
    Enter(usize, Stair),
    /// The core to ring cell `r`, then a staircase.
    Leave(usize, Stair),
    /// A staircase to ring cell `p`, the core to ring cell `q`, a staircase.
    Through(usize, Stair, usize, Stair),
}

thread_local! {
    /// A query's staircases out of the ring: ring cell, cost, which staircase.
    static LEAVE: std::cell::RefCell<Vec<(u32, f64, Stair)>> =
        const { std::cell::RefCell::new(Vec::new()) };
}

/// All-pairs least costs over a grid's core and staircases outside it (see the module doc).
#[derive(Clone, PartialEq)]
pub struct RouteTable {
    width: i32,
    height: i32,
    /// The inner box (`None`: every move is uniform, every path a staircase).
    inner: Option<Rect>,
    /// The core: the inner box grown by one cell, clipped to the grid.
    core: Rect,
    /// Cost of a straight and of a diagonal move out of a cell outside the inner box.
    straight: f64,
    diagonal: f64,
    /// No allowed move out of a core cell costs less per cell of length than the outside's
    /// (robots: every move costs its length), so a staircase that avoids the inner box is a
    /// least-cost path between cells outside the core.
    core_no_cheaper: bool,
    /// Core cells.
    n: usize,
    /// `dist[s * n + t]`: least cost from core cell `s` to core cell `t` (local indices, row
    /// major in the core), infinite when unreachable.
    dist: Vec<f64>,
    /// `via[s * n + t]`: index of the move into `t` on the path from `s` (`u8::MAX`: none).
    via: Vec<u8>,
    /// Ring cells: grid column and row, and local index.
    ring: Vec<(i32, i32, usize)>,
    /// Ring cells on the core's west, east, south and north faces: a staircase from a cell
    /// outside the core first meets the core on a face the cell lies beyond, and a path through
    /// a later ring cell is no cheaper than through that first one, so queries try only those.
    faces: [Vec<u32>; 4],
    /// `to_ring[t * R + r]`: least cost from core cell `t` to ring cell `r`.
    to_ring: Vec<f64>,
    /// `from_ring[t * R + r]`: least cost from ring cell `r` to core cell `t`.
    from_ring: Vec<f64>,
}

impl std::fmt::Debug for RouteTable {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RouteTable")
            .field("inner", &self.inner)
            .field("core", &self.core)
            .field("core_cells", &self.n)
            .field("ring_cells", &self.ring.len())
            .finish_non_exhaustive()
    }
}

/// The uniform move costs outside the core and the box of the cells that differ from them: of
/// the candidates one cell in from each corner of `grid` (every move allowed, one cost for
/// straight and one for diagonal moves), the one whose box is smallest; `None` without a
/// candidate. `moves(c)` is the cost of each move out of `c`.
fn uniform_outside(
    grid: &Grid,
    moves: &dyn Fn(CellId) -> [Option<f64>; 8],
) -> Option<(Option<Rect>, f64, f64)> {
    let (w, h) = (grid.width as i32, grid.height as i32);
    // Candidate uniform costs: one cell in from each corner, with every move allowed and one
    // cost for straight and one for diagonal moves.
    let mut best: Option<(Option<Rect>, f64, f64)> = None;
    let mut tried = Vec::new();
    for (x, y) in [(1, 1), (w - 2, 1), (1, h - 2), (w - 2, h - 2)] {
        let m = moves(grid.cell(x, y).expect("inside"));
        let Some(m) = m.iter().copied().collect::<Option<Vec<f64>>>() else {
            continue;
        };
        let (s, d) = (m[0], m[1]);
        let uniform = (0..8).all(|i| m[i] == if i % 2 == 0 { s } else { d });
        // Staircases are least-cost paths outside only when a diagonal costs no less than
        // a straight move and no more than two (the octile metric; here `d = sqrt 2 s`).
        if !(uniform && s > 0.0 && s.is_finite() && d >= s && d <= 2.0 * s) {
            continue;
        }
        if tried.contains(&(s.to_bits(), d.to_bits())) {
            continue;
        }
        tried.push((s.to_bits(), d.to_bits()));
        let mut inner: Option<Rect> = None;
        for c in 0..grid.len() as CellId {
            let m = moves(c);
            let plain = Dir::ALL.iter().enumerate().all(|(i, &dir)| {
                grid.neighbour(c, dir).is_none() || m[i] == Some(if i % 2 == 0 { s } else { d })
            });
            if !plain {
                let (x, y) = grid.xy(c);
                inner = Some(match inner {
                    None => Rect {
                        x0: x,
                        y0: y,
                        x1: x,
                        y1: y,
                    },
                    Some(r) => Rect {
                        x0: r.x0.min(x),
                        y0: r.y0.min(y),
                        x1: r.x1.max(x),
                        y1: r.y1.max(y),
                    },
                });
            }
        }
        let size = |r: &Option<Rect>| r.map_or(0, |r| r.cells());
        if best.as_ref().is_none_or(|b| size(&inner) < size(&b.0)) {
            best = Some((inner, s, d));
        }
    }
    best
}

impl RouteTable {
    /// The table of `grid`'s moves priced by `cost(cell, dir, neighbour)` (`None`: not allowed),
    /// or `None` when no uniform outside is found (no candidate reference cell, see below) or
    /// the core has more than `max_core_cells` cells. The uniform move costs are those of a cell
    /// one in from a corner of the grid (each corner is tried; the smallest core wins), with a
    /// diagonal move costing between one and two straight ones.
    pub fn build(
        grid: &Grid,
        cost: impl Fn(CellId, Dir, CellId) -> Option<f64> + Sync,
        max_core_cells: usize,
    ) -> Option<RouteTable> {
        let (w, h) = (grid.width as i32, grid.height as i32);
        if w < 3 || h < 3 {
            return None;
        }
        let moves = |c: CellId| -> [Option<f64>; 8] {
            Dir::ALL.map(|d| grid.neighbour(c, d).and_then(|n| cost(c, d, n)))
        };
        let (inner, straight, diagonal) = uniform_outside(grid, &moves)?;
        let core = match inner {
            None => Rect {
                x0: 0,
                y0: 0,
                x1: -1,
                y1: -1,
            },
            Some(r) => Rect {
                x0: (r.x0 - 1).max(0),
                y0: (r.y0 - 1).max(0),
                x1: (r.x1 + 1).min(w - 1),
                y1: (r.y1 + 1).min(h - 1),
            },
        };
        let n = if inner.is_some() { core.cells() } else { 0 };
        if n > max_core_cells {
            return None;
        }
        let outside_unit = straight.max(diagonal / DIAG);
        let core_no_cheaper = (0..n).all(|l| {
            let c = grid
                .cell(
                    core.x0 + (l % core.width()) as i32,
                    core.y0 + (l / core.width()) as i32,
                )
                .expect("a core cell is inside the grid");
            Dir::ALL
                .iter()
                .zip(moves(c))
                .all(|(d, m)| m.is_none_or(|m| m / d.len() >= outside_unit))
        });
        let cw = core.width();
        let global = |l: usize| -> CellId {
            grid.cell(core.x0 + (l % cw) as i32, core.y0 + (l / cw) as i32)
                .expect("a core cell is inside the grid")
        };
        let local = |c: CellId| -> usize {
            let (x, y) = grid.xy(c);
            (y - core.y0) as usize * cw + (x - core.x0) as usize
        };
        let mut dist = vec![f64::INFINITY; n * n];
        let mut via = vec![u8::MAX; n * n];
        // One Dijkstra per core cell, on rayon's pool (each thread has its own search labels;
        // rows are disjoint, so the table is the same for any thread count).
        let in_core = |c: CellId| {
            let (x, y) = grid.xy(c);
            core.contains(x, y)
        };
        dist.par_chunks_mut(n.max(1))
            .zip(via.par_chunks_mut(n.max(1)))
            .enumerate()
            .for_each(|(s, (dist, via))| {
                grid.shortest_tree(
                    global(s),
                    |c, d, nb| if in_core(nb) { cost(c, d, nb) } else { None },
                    |c, g, v| {
                        let t = local(c);
                        dist[t] = g;
                        via[t] = v;
                    },
                );
            });
        let ring: Vec<(i32, i32, usize)> = match inner {
            None => Vec::new(),
            Some(r) => (0..n)
                .filter_map(|l| {
                    let (x, y) = (core.x0 + (l % cw) as i32, core.y0 + (l / cw) as i32);
                    (!r.contains(x, y)).then_some((x, y, l))
                })
                .collect(),
        };
        let rn = ring.len();
        // The ring cells on each face of the core (west, east, south, north).
        let faces = [0, 1, 2, 3].map(|f| {
            (0..rn as u32)
                .filter(|&r| {
                    let (x, y, _) = ring[r as usize];
                    [x == core.x0, x == core.x1, y == core.y0, y == core.y1][f]
                })
                .collect::<Vec<u32>>()
        });
        let mut to_ring = vec![f64::INFINITY; n * rn];
        let mut from_ring = vec![f64::INFINITY; n * rn];
        for t in 0..n {
            for (r, &(_, _, l)) in ring.iter().enumerate() {
                to_ring[t * rn + r] = dist[t * n + l];
                from_ring[t * rn + r] = dist[l * n + t];
            }
        }
        Some(RouteTable {
            width: w,
            height: h,
            inner,
            core,
            straight,
            diagonal,
            core_no_cheaper,
            n,
            dist,
            via,
            ring,
            faces,
            to_ring,
            from_ring,
        })
    }

    /// Core cells in the table.
    pub fn core_cells(&self) -> usize {
        self.n
    }

    /// Whether cell `c` lies in the core (the box of the non-uniform moves and its ring).
    pub fn in_core(&self, grid: &Grid, c: CellId) -> bool {
        self.local(grid.xy(c)).is_some()
    }

    /// The least cost from `a` to `b`, `None` when unreachable.
    pub fn cost(&self, grid: &Grid, a: CellId, b: CellId) -> Option<f64> {
        self.best(grid.xy(a), grid.xy(b)).map(|(c, _)| c)
    }

    /// A least-cost path from `a` to `b` (its cost and moves), `None` when unreachable.
    pub fn path(&self, grid: &Grid, a: CellId, b: CellId) -> Option<GridPath> {
        let (pa, pb) = (grid.xy(a), grid.xy(b));
        let (cost, route) = self.best(pa, pb)?;
        let mut moves = Vec::new();
        match route {
            Route::Core => self.core_moves(pa, pb, &mut moves),
            Route::Direct(s) => stair_moves(pa, pb, s, &mut moves),
            Route::Enter(r, s) => {
                let pr = self.ring_xy(r);
                stair_moves(pa, pr, s, &mut moves);
                self.core_moves(pr, pb, &mut moves);
            }
            Route::Leave(r, s) => {
                let pr = self.ring_xy(r);
                self.core_moves(pa, pr, &mut moves);
                stair_moves(pr, pb, s, &mut moves);
            }
            Route::Through(p, sp, q, sq) => {
                let (pp, pq) = (self.ring_xy(p), self.ring_xy(q));
                stair_moves(pa, pp, sp, &mut moves);
                self.core_moves(pp, pq, &mut moves);
                stair_moves(pq, pb, sq, &mut moves);
            }
        }
        Some(GridPath { cost, moves })
    }

    /// The ring cells on the faces of the core that `(x, y)` (outside it) lies beyond.
    fn facing(&self, (x, y): (i32, i32)) -> impl Iterator<Item = usize> + '_ {
        let c = &self.core;
        let beyond = [x < c.x0, x > c.x1, y < c.y0, y > c.y1];
        self.faces
            .iter()
            .zip(beyond)
            .filter(|(_, b)| *b)
            .flat_map(|(f, _)| f.iter().map(|&r| r as usize))
    }

    fn ring_xy(&self, r: usize) -> (i32, i32) {
        let (x, y, _) = self.ring[r];
        (x, y)
    }

    #[inline]
    fn local(&self, (x, y): (i32, i32)) -> Option<usize> {
        (self.n > 0 && self.core.contains(x, y))
            .then(|| (y - self.core.y0) as usize * self.core.width() + (x - self.core.x0) as usize)
    }

    /// The cost of a staircase from `a` to `b` (the octile distance at the outside's costs),
    /// whether or not one avoids the inner box.
    #[inline]
    fn stair_cost(&self, a: (i32, i32), b: (i32, i32)) -> f64 {
        let (ax, ay) = ((b.0 - a.0).abs(), (b.1 - a.1).abs());
        let (m, k) = (ax.min(ay), ax.max(ay) - ax.min(ay));
        f64::from(k) * self.straight + f64::from(m) * self.diagonal
    }

    /// The staircase between a cell outside the core and a ring cell on a face the cell lies
    /// beyond, and its cost. It never meets the inner box: on the way, the coordinate across
    /// that face stays on the cell's side of the ring (west face: every column at most the
    /// ring's, which is left of the inner box), so the first staircase tried is the one
    /// [`RouteTable::stair`] finds, without its box test.
    #[inline]
    fn ring_stair(&self, a: (i32, i32), b: (i32, i32)) -> (f64, Stair) {
        let s = Stair {
            diagonal_first: true,
        };
        debug_assert_eq!(self.stair(a, b).map(|x| x.1), Some(s));
        (self.stair_cost(a, b), s)
    }

    /// The cost of the staircase from `a` to `b` and which one, when one avoids the inner box.
    #[inline]
    fn stair(&self, a: (i32, i32), b: (i32, i32)) -> Option<(f64, Stair)> {
        let cost = self.stair_cost(a, b);
        let Some(inner) = self.inner else {
            return Some((
                cost,
                Stair {
                    diagonal_first: true,
                },
            ));
        };
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let (ax, ay) = (dx.abs(), dy.abs());
        let (m, k) = (ax.min(ay), ax.max(ay) - ax.min(ay));
        let (sx, sy) = (dx.signum(), dy.signum());
        let diag = (sx, sy);
        let straight = if ax >= ay { (sx, 0) } else { (0, sy) };
        let at = |p: (i32, i32), u: (i32, i32), k: i32| (p.0 + u.0 * k, p.1 + u.1 * k);
        // Diagonal first (m diagonal moves, then k straight ones), else straight first.
        for diagonal_first in [true, false] {
            let (first, n1, then, n2) = if diagonal_first {
                (diag, m, straight, k)
            } else {
                (straight, k, diag, m)
            };
            let corner = at(a, first, n1);
            if !inner.hit_by(a, first, n1) && !inner.hit_by(corner, then, n2) {
                return Some((cost, Stair { diagonal_first }));
            }
        }
        None
    }

    /// The cheapest way between `p` (outside the core) and a core cell through one ring cell
    /// `r` on a face `p` lies beyond: a staircase from `p` to `r` then the core's `row[r]`
    /// (`entering`), or `row[r]` then a staircase from `r` to `p`. Returns the cost, the ring
    /// cell and the staircase; `None` when nothing is finite.
    fn through_ring(
        &self,
        p: (i32, i32),
        row: &[f64],
        entering: bool,
    ) -> Option<(f64, usize, Stair)> {
        let mut best: Option<(f64, usize, Stair)> = None;
        for r in self.facing(p) {
            let bound = best.map_or(f64::INFINITY, |b| b.0);
            if row[r] >= bound {
                continue;
            }
            let ring = self.ring_xy(r);
            let (c, s) = if entering {
                self.ring_stair(p, ring)
            } else {
                self.ring_stair(ring, p)
            };
            if c + row[r] < bound {
                best = Some((c + row[r], r, s));
            }
        }
        best
    }

    /// The least cost and route from `a` to `b` (grid columns and rows).
    fn best(&self, a: (i32, i32), b: (i32, i32)) -> Option<(f64, Route)> {
        debug_assert!(
            a.0 < self.width && a.1 < self.height && b.0 < self.width && b.1 < self.height
        );
        let rn = self.ring.len();
        let found = match (self.local(a), self.local(b)) {
            (Some(la), Some(lb)) => (self.dist[la * self.n + lb], Route::Core),
            (None, Some(lb)) => {
                match self.through_ring(a, &self.from_ring[lb * rn..][..rn], true) {
                    Some((c, r, s)) => (c, Route::Enter(r, s)),
                    None => (f64::INFINITY, Route::Core),
                }
            }
            (Some(la), None) => match self.through_ring(b, &self.to_ring[la * rn..][..rn], false) {
                Some((c, r, s)) => (c, Route::Leave(r, s)),
                None => (f64::INFINITY, Route::Core),
            },
            (None, None) => {
                let mut best = match self.stair(a, b) {
                    Some((c, s)) => (c, Route::Direct(s)),
                    None => (f64::INFINITY, Route::Core),
                };
                if self.core_no_cheaper && best.0.is_finite() {
                    // No move of the core is cheaper per cell than the outside's: the
                    // staircase is a least-cost path.
                    return Some(best);
                }
                LEAVE.with_borrow_mut(|leave| {
                    // Staircases from the ring cells to `b` (the cheapest first found), then
                    // from `a` to them.
                    leave.clear();
                    let mut cheapest = f64::INFINITY;
                    for q in self.facing(b) {
                        let (x, y, _) = self.ring[q];
                        let (c, s) = self.ring_stair((x, y), b);
                        cheapest = cheapest.min(c);
                        leave.push((q as u32, c, s));
                    }
                    for p in self.facing(a) {
                        let (x, y, lp) = self.ring[p];
                        let (cp, sp) = self.ring_stair(a, (x, y));
                        if cp + cheapest >= best.0 {
                            continue;
                        }
                        let row = &self.to_ring[lp * rn..lp * rn + rn];
                        for &(q, cq, sq) in leave.iter() {
                            let c = cp + row[q as usize] + cq;
                            if c < best.0 {
                                best = (c, Route::Through(p, sp, q as usize, sq));
                            }
                        }
                    }
                });
                best
            }
        };
        found.0.is_finite().then_some(found)
    }

    /// Appends the core moves from `a` to `b` (both core cells).
    fn core_moves(&self, a: (i32, i32), b: (i32, i32), moves: &mut Vec<Dir>) {
        let (la, mut lb) = (
            self.local(a).expect("a core cell"),
            self.local(b).expect("a core cell"),
        );
        let start = moves.len();
        let (mut x, mut y) = b;
        while lb != la {
            let d = Dir::ALL[self.via[la * self.n + lb] as usize];
            moves.push(d);
            let (dx, dy) = d.delta();
            (x, y) = (x - dx, y - dy);
            lb = self.local((x, y)).expect("a core path stays in the core");
        }
        moves[start..].reverse();
    }
}

/// Appends the moves of the staircase from `a` to `b`.
fn stair_moves(a: (i32, i32), b: (i32, i32), s: Stair, moves: &mut Vec<Dir>) {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (ax, ay) = (dx.abs(), dy.abs());
    let (m, k) = (ax.min(ay), ax.max(ay) - ax.min(ay));
    let diag = Dir::from_delta(dx.signum(), dy.signum());
    let straight = if ax >= ay {
        Dir::from_delta(dx.signum(), 0)
    } else {
        Dir::from_delta(0, dy.signum())
    };
    let mut push = |d: Option<Dir>, count: i32| {
        if let Some(d) = d {
            moves.extend(std::iter::repeat_n(d, count as usize));
        }
    };
    if s.diagonal_first {
        push(diag, m);
        push(straight, k);
    } else {
        push(straight, k);
        push(diag, m);
    }
}

/// The octile length of a staircase with `k` straight and `m` diagonal moves, for tests.
#[cfg(test)]
fn octile_len(k: i32, m: i32) -> f64 {
    f64::from(k) + f64::from(m) * DIAG
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// A random grid: uniform speed outside a random box, random road speeds, off-road moves
    /// and closed cells inside it. Returns the grid and the move cost.
    fn random_case(r: &mut rand_chacha::ChaCha8Rng) -> (Grid, Vec<[Option<f64>; 8]>) {
        let (w, h) = (r.random_range(3..14), r.random_range(3..14));
        let g = Grid::open(w, h, 50.0);
        let bx0 = r.random_range(0..w as i32);
        let by0 = r.random_range(0..h as i32);
        let bx1 = r.random_range(bx0..w as i32);
        let by1 = r.random_range(by0..h as i32);
        let closed_share = if r.random_bool(0.5) { 0.0 } else { 0.3 };
        let outside_speed = 3.0;
        // Sometimes no inside move is faster than the outside (the robots' case).
        let speeds: &[f64] = if r.random_bool(0.3) {
            &[1.0, 2.0, 3.0]
        } else {
            &[1.0, 2.0, 5.0, 8.0]
        };
        let mut closed = vec![false; g.len()];
        let mut speed = vec![[outside_speed; 8]; g.len()];
        for c in 0..g.len() as CellId {
            let (x, y) = g.xy(c);
            if x >= bx0 && x <= bx1 && y >= by0 && y <= by1 {
                closed[c as usize] = r.random_bool(closed_share);
                for v in speed[c as usize].iter_mut() {
                    *v = speeds[r.random_range(0..speeds.len())];
                }
            }
        }
        let costs = (0..g.len() as CellId)
            .map(|c| {
                Dir::ALL.map(|d| {
                    let n = g.neighbour(c, d)?;
                    (!closed[n as usize]).then(|| d.len() / speed[c as usize][d.index()])
                })
            })
            .collect();
        (g, costs)
    }

    #[test]
    fn table_equals_the_search_on_every_pair_of_random_grids() {
        let mut r = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut used = 0;
        for _ in 0..300 {
            let (g, costs) = random_case(&mut r);
            let cost = |c: CellId, d: Dir, _n: CellId| costs[c as usize][d.index()];
            let Some(t) = RouteTable::build(&g, cost, MAX_CORE_CELLS) else {
                continue;
            };
            used += 1;
            for a in 0..g.len() as CellId {
                for b in 0..g.len() as CellId {
                    let want = g.astar(a, b, 0.0, cost).map(|p| p.cost);
                    let got = t.path(&g, a, b);
                    match (want, &got) {
                        (None, None) => {}
                        (Some(w), Some(p)) => {
                            assert!(
                                (w - p.cost).abs() <= 1e-9 * w.max(1.0),
                                "{a}->{b}: {w} vs {}",
                                p.cost
                            );
                            // The moves are allowed and sum to the cost, ending at b.
                            let mut c = a;
                            let mut sum = 0.0;
                            for &d in &p.moves {
                                let n = g.neighbour(c, d).expect("inside the grid");
                                sum += cost(c, d, n).expect("an allowed move");
                                c = n;
                            }
                            assert_eq!(c, b);
                            assert!((sum - p.cost).abs() <= 1e-9 * sum.max(1.0));
                            assert_eq!(t.cost(&g, a, b), Some(p.cost));
                        }
                        _ => panic!("{a}->{b}: search {want:?}, table {got:?}"),
                    }
                }
            }
        }
        assert!(used > 200, "{used} grids had a table");
    }

    #[test]
    fn a_grid_with_no_uniform_corner_has_no_table_and_an_open_grid_has_staircases() {
        let g = Grid::open(6, 5, 50.0);
        let all = |_c: CellId, d: Dir, _n: CellId| Some(d.len());
        let t = RouteTable::build(&g, all, MAX_CORE_CELLS).unwrap();
        assert_eq!(t.core_cells(), 0);
        let (a, b) = (g.cell(0, 0).unwrap(), g.cell(5, 2).unwrap());
        let p = t.path(&g, a, b).unwrap();
        assert!((p.cost - octile_len(3, 2)).abs() < 1e-12);
        assert_eq!(p.moves.len(), 5);
        // Straight moves of different costs: no uniform outside.
        let varied = |_c: CellId, d: Dir, _n: CellId| Some(d.len() * (1.0 + d.index() as f64));
        assert!(RouteTable::build(&g, varied, MAX_CORE_CELLS).is_none());
        // Diagonals dearer than two straight moves, or cheaper than one: staircases would not
        // be least-cost paths, so no table.
        for f in [3.0, 0.5] {
            let odd =
                move |_c: CellId, d: Dir, _n: CellId| Some(if d.len() > 1.0 { f } else { 1.0 });
            assert!(RouteTable::build(&g, odd, MAX_CORE_CELLS).is_none());
        }
        // A core over the limit.
        let one = |c: CellId, d: Dir, _n: CellId| Some(d.len() * if c == 14 { 2.0 } else { 1.0 });
        assert_eq!(
            RouteTable::build(&g, one, MAX_CORE_CELLS)
                .unwrap()
                .core_cells(),
            9
        );
        assert!(RouteTable::build(&g, one, 8).is_none());
    }

    #[test]
    fn rectangle_hits_match_walking_the_cells() {
        let mut r = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for _ in 0..20_000 {
            let rect = Rect {
                x0: r.random_range(-5..5),
                y0: r.random_range(-5..5),
                x1: r.random_range(-5..8),
                y1: r.random_range(-5..8),
            };
            let p = (r.random_range(-8..8), r.random_range(-8..8));
            let u = (r.random_range(-1..=1), r.random_range(-1..=1));
            let len = r.random_range(0..10);
            let walk = (1..=len).any(|k| rect.contains(p.0 + u.0 * k, p.1 + u.1 * k));
            assert_eq!(rect.hit_by(p, u, len), walk, "{rect:?} {p:?} {u:?} {len}");
        }
    }
}
