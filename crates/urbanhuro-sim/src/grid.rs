//! The city grid (paper Sec. II, "region (grid) ID"; model-spec section 1).
//!
//! The scenario's bounding box, in metres, is cut into square cells of side `cell_m`
//! (paper: GS = (0.05 km)^2, so 50 m). Cells are numbered row-major from the south-west corner.
//! Each cell carries `prop(g)`: a region type, accessibility for robots and a sensing weight.
//! Agents move between 8-neighbours; a diagonal move has length sqrt(2) cells.
//!
//! Distances on the grid are octile distances (the exact shortest 8-connected path length when
//! every cell is open). When some cells are closed to robots, [`Grid::rv_path_len`] and
//! [`Grid::rv_next_step`] run an A* search restricted to open cells, so robot routes stay exact.
//!
//! Couriers move on the open grid at one speed unless a road network is loaded
//! ([`CourierRoads`], model-spec section 2: "couriers follow the road graph when loaded"). Then
//! each of the 8 moves out of a cell has the speed of the fastest road that makes it (one-way
//! streets give a move in one direction only), and a move with no road has a slow off-road speed
//! (walking the bike across a square, or a gap a clipped extract leaves), so every cell stays
//! reachable. [`Grid::courier_path`] runs the same A* over these move times, or answers from a
//! [`RouteTable`] when the scenario built one ([`CourierRoads::with_table`],
//! [`Grid::build_rv_table`] for robots: a road extract inside an open grid).
//!
//! A grid may carry a street lattice ([`StreetLattice`], the generated street network of the
//! synthetic city): then only street cells are open, to couriers and robots alike, moves are
//! along streets (no diagonal neighbour), and distances and next steps on the open grid
//! ([`Grid::open_dist`], [`Grid::open_next_step`]) are the lattice's closed forms.

use crate::route_table::RouteTable;
pub use crate::streets::StreetLattice;
use serde::{Deserialize, Serialize};
use std::cmp::Ordering;
use std::collections::BinaryHeap;
use std::sync::Arc;

/// A cell index, `row * width + col`.
pub type CellId = u32;

/// sqrt(2), the length of a diagonal move in cells.
pub const DIAG: f64 = std::f64::consts::SQRT_2;

/// One of the 8 moves of the paper's action space `A^s` (8-connected directions).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[repr(u8)]
pub enum Dir {
    N = 0,
    NE = 1,
    E = 2,
    SE = 3,
    S = 4,
    SW = 5,
    W = 6,
    NW = 7,
}

impl Dir {
    /// All directions in action-index order.
    pub const ALL: [Dir; 8] = [
        Dir::N,
        Dir::NE,
        Dir::E,
        Dir::SE,
        Dir::S,
        Dir::SW,
        Dir::W,
        Dir::NW,
    ];

    /// Column and row offsets (north is +row).
    pub fn delta(self) -> (i32, i32) {
        match self {
            Dir::N => (0, 1),
            Dir::NE => (1, 1),
            Dir::E => (1, 0),
            Dir::SE => (1, -1),
            Dir::S => (0, -1),
            Dir::SW => (-1, -1),
            Dir::W => (-1, 0),
            Dir::NW => (-1, 1),
        }
    }

    /// Move length in cells (1 or sqrt 2).
    pub fn len(self) -> f64 {
        if (self as u8) % 2 == 1 {
            DIAG
        } else {
            1.0
        }
    }

    /// The action index 0..8.
    pub fn index(self) -> usize {
        self as usize
    }

    /// The direction with this action index.
    pub fn from_index(i: usize) -> Option<Dir> {
        Dir::ALL.get(i).copied()
    }

    /// The direction of a unit offset, if it is one.
    pub fn from_delta(dx: i32, dy: i32) -> Option<Dir> {
        Dir::ALL.iter().copied().find(|d| d.delta() == (dx, dy))
    }
}

/// Region properties `prop(g)`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Grid {
    /// Cell side in metres (paper: 50 m).
    pub cell_m: f64,
    /// Number of columns.
    pub width: u32,
    /// Number of rows.
    pub height: u32,
    /// Metre coordinates of the south-west corner of cell 0.
    pub origin_x: f64,
    /// Metre coordinates of the south-west corner of cell 0.
    pub origin_y: f64,
    /// Accessibility for robots, one flag per cell; `None` means every cell is open.
    pub rv_open: Option<Vec<bool>>,
    /// Sensing weight per cell; `None` means every weight is 1.
    pub weight: Option<Vec<f32>>,
    /// Region type per cell (0 = default); `None` means all 0.
    pub region_type: Option<Vec<u8>>,
    /// Courier move speeds on a road network; `None` means couriers use the open grid.
    #[serde(default)]
    pub courier_roads: Option<CourierRoads>,
    /// A street lattice: only its street cells are open, to every agent (see the module doc).
    #[serde(default)]
    pub streets: Option<StreetLattice>,
    /// The robots' routes by table ([`RouteTable`], see [`Grid::build_rv_table`]); `None`
    /// searches by A*. Not serialized. Made from `rv_open` and `streets`: build it again after
    /// changing them.
    #[serde(skip)]
    pub rv_table: Option<Arc<RouteTable>>,
}

/// Courier speeds of the moves between cells when a road network is loaded (see the module doc).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct CourierRoads {
    /// Per cell and direction ([`Dir::index`]): speed in metres per minute of the fastest road
    /// making that move, 0 when no road does.
    pub speed: Vec<[f32; 8]>,
    /// Speed of a move with no road, metres per minute (> 0).
    pub offroad_m_per_min: f32,
    /// The largest speed of any move (road or off-road), metres per minute.
    pub max_m_per_min: f32,
    /// Landmark travel costs for a tighter A* bound ([`Landmarks`]); `None` searches with the
    /// octile bound at the fastest speed alone. Not serialized (a loaded grid recomputes nothing
    /// and searches with the octile bound).
    #[serde(skip)]
    pub landmarks: Option<Landmarks>,
    /// The couriers' routes by table, costs at the fastest move's speed ([`RouteTable`], see
    /// [`CourierRoads::with_table`]); `None` searches by A*. Not serialized.
    #[serde(skip)]
    pub table: Option<Arc<RouteTable>>,
}

/// Travel costs (cells at a reference speed of 1 m/min: a move costs `len / speed`) from and to a
/// few landmark cells, for the ALT lower bound of A* (Goldberg and Harrelson 2005): by the
/// triangle inequality `d(n, b) >= d(L, b) - d(L, n)` and `d(n, b) >= d(n, L) - d(b, L)`. The
/// bound is exact-admissible, so courier paths stay fastest paths; only which of several equally
/// fast paths is found can differ from the octile bound's.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Landmarks {
    /// Number of landmarks `k`.
    k: usize,
    /// Per cell `c`, at `c * 2k ..`: the cost from each landmark to `c`, then from `c` to each
    /// landmark (one cell's bounds in one or two cache lines).
    costs: Vec<f64>,
}

impl Landmarks {
    /// Landmarks from `from[l][c]` (cost from landmark `l` to cell `c`) and `to[l][c]` (cost from
    /// `c` to `l`), each `k` rows of one cost per cell.
    pub fn new(from: &[Vec<f64>], to: &[Vec<f64>]) -> Landmarks {
        let k = from.len().min(to.len());
        let cells = from.first().map_or(0, Vec::len);
        let mut costs = Vec::with_capacity(cells * 2 * k);
        for c in 0..cells {
            costs.extend(from[..k].iter().map(|f| f[c]));
            costs.extend(to[..k].iter().map(|t| t[c]));
        }
        Landmarks { k, costs }
    }

    /// The landmark lower bound of the cost from `n` to `b` at reference speed 1 m/min.
    #[inline]
    pub fn lower_bound(&self, n: CellId, b: CellId) -> f64 {
        let w = 2 * self.k;
        let (n, b) = (n as usize * w, b as usize * w);
        let (cn, cb) = (&self.costs[n..n + w], &self.costs[b..b + w]);
        let mut h: f64 = 0.0;
        for l in 0..self.k {
            h = h.max(cb[l] - cn[l]).max(cn[self.k + l] - cb[self.k + l]);
        }
        h
    }
}

impl CourierRoads {
    /// Move speeds from per-move road speeds (0 = no road) and the off-road speed.
    pub fn new(speed: Vec<[f32; 8]>, offroad_m_per_min: f32) -> CourierRoads {
        let max = speed
            .iter()
            .flatten()
            .fold(offroad_m_per_min, |m, &v| m.max(v));
        CourierRoads {
            speed,
            offroad_m_per_min,
            max_m_per_min: max,
            landmarks: None,
            table: None,
        }
    }

    /// The reference speed of the route table's costs: the fastest move's, so a move costs at
    /// least its length in cells, the scale at which the searches' 1e-9 tolerance is set.
    fn table_ref(&self) -> f64 {
        f64::from(self.max_m_per_min)
    }

    /// These speeds with their route table on `grid` ([`RouteTable::build`] over the move costs
    /// at the fastest move's speed), when the grid has a uniform outside and a core of at most
    /// `max_core_cells` cells (default [`crate::route_table::MAX_CORE_CELLS`]); unchanged otherwise.
    pub fn with_table(mut self, grid: &Grid, max_core_cells: usize) -> CourierRoads {
        let cost = |c, d, _| Some(self.move_cost(c, d, self.table_ref()));
        self.table = RouteTable::build(grid, cost, max_core_cells).map(Arc::new);
        self
    }

    /// Speed of the move out of `c` in direction `d`, metres per minute.
    #[inline]
    pub fn move_speed(&self, c: CellId, d: Dir) -> f64 {
        let v = self.speed[c as usize][d.index()];
        f64::from(if v > 0.0 { v } else { self.offroad_m_per_min })
    }

    /// Cost in cells at `ref_m_per_min` of the move out of `c` in direction `d`: its length
    /// times `ref / speed` (see [`Grid::courier_path`]).
    #[inline]
    pub fn move_cost(&self, c: CellId, d: Dir, ref_m_per_min: f64) -> f64 {
        d.len() * ref_m_per_min / self.move_speed(c, d)
    }

    /// Number of (cell, direction) moves some road makes.
    pub fn road_moves(&self) -> usize {
        self.speed.iter().flatten().filter(|&&v| v > 0.0).count()
    }
}

/// A shortest path found by [`Grid::courier_path`] or the robot search: its cost in cells and its
/// moves in order.
#[derive(Clone, Debug, PartialEq)]
pub struct GridPath {
    /// Cost in cells (for couriers: cells at the reference speed, see [`Grid::courier_path`]).
    pub cost: f64,
    /// Moves from the start to the target.
    pub moves: Vec<Dir>,
}

impl Grid {
    /// An open grid of `width x height` cells of side `cell_m`, origin at (0, 0).
    pub fn open(width: u32, height: u32, cell_m: f64) -> Grid {
        Grid {
            cell_m,
            width,
            height,
            origin_x: 0.0,
            origin_y: 0.0,
            rv_open: None,
            weight: None,
            region_type: None,
            courier_roads: None,
            streets: None,
            rv_table: None,
        }
    }

    /// Builds the robots' route table ([`RouteTable::build`] over the robot moves of
    /// [`Grid::rv_path_len`]) when it has closed cells, a uniform outside and a core of at most
    /// `max_core_cells` cells (default [`crate::route_table::MAX_CORE_CELLS`]); none otherwise.
    pub fn build_rv_table(&mut self, max_core_cells: usize) {
        self.rv_table = None;
        if self.has_closed_cells() {
            let cost = |_, d: Dir, n| self.rv_accessible(n).then(|| d.len());
            let t = RouteTable::build(self, cost, max_core_cells);
            self.rv_table = t.map(Arc::new);
        }
    }

    /// The grid that covers a box of `w_m x h_m` metres with cells of side `cell_m`.
    pub fn covering(w_m: f64, h_m: f64, cell_m: f64) -> Grid {
        let width = (w_m / cell_m).ceil().max(1.0) as u32;
        let height = (h_m / cell_m).ceil().max(1.0) as u32;
        Grid::open(width, height, cell_m)
    }

    /// Number of cells.
    pub fn len(&self) -> usize {
        self.width as usize * self.height as usize
    }

    /// True when the grid has no cell.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Column and row of a cell.
    #[inline]
    pub fn xy(&self, c: CellId) -> (i32, i32) {
        ((c % self.width) as i32, (c / self.width) as i32)
    }

    /// The cell at column `x`, row `y`, if inside.
    #[inline]
    pub fn cell(&self, x: i32, y: i32) -> Option<CellId> {
        if x < 0 || y < 0 || x >= self.width as i32 || y >= self.height as i32 {
            None
        } else {
            Some(y as u32 * self.width + x as u32)
        }
    }

    /// The cell containing metre point (mx, my), if inside the box.
    pub fn cell_of_point(&self, mx: f64, my: f64) -> Option<CellId> {
        let fx = (mx - self.origin_x) / self.cell_m;
        let fy = (my - self.origin_y) / self.cell_m;
        if !fx.is_finite() || !fy.is_finite() || fx < 0.0 || fy < 0.0 {
            return None;
        }
        self.cell(fx.floor() as i32, fy.floor() as i32)
    }

    /// Metre coordinates of a cell centre.
    pub fn centre(&self, c: CellId) -> (f64, f64) {
        let (x, y) = self.xy(c);
        (
            self.origin_x + (x as f64 + 0.5) * self.cell_m,
            self.origin_y + (y as f64 + 0.5) * self.cell_m,
        )
    }

    /// The neighbour of `c` in direction `d`, if inside the grid (on a street lattice, only
    /// the four straight moves have one).
    #[inline]
    pub fn neighbour(&self, c: CellId, d: Dir) -> Option<CellId> {
        let (x, y) = self.xy(c);
        let (dx, dy) = d.delta();
        if self.streets.is_some() && dx != 0 && dy != 0 {
            return None;
        }
        self.cell(x + dx, y + dy)
    }

    /// Whether `c` is a cell of the grid and, on a street lattice, a street cell.
    #[inline]
    pub fn on_street(&self, c: CellId) -> bool {
        if (c as usize) >= self.len() {
            return false;
        }
        match self.streets {
            None => true,
            Some(l) => {
                let (x, y) = self.xy(c);
                l.is_street(x, y)
            }
        }
    }

    /// The 8 neighbours of `c` by [`Dir::index`], each as [`Grid::neighbour`] gives it, with the
    /// cell's coordinates computed once.
    #[inline]
    pub fn neighbours(&self, c: CellId) -> [Option<CellId>; 8] {
        let (x, y) = self.xy(c);
        let straight_only = self.streets.is_some();
        std::array::from_fn(|i| {
            let (dx, dy) = Dir::ALL[i].delta();
            if straight_only && dx != 0 && dy != 0 {
                None
            } else {
                self.cell(x + dx, y + dy)
            }
        })
    }

    /// The neighbours of `c` a robot may enter, by [`Dir::index`]: the same cells as
    /// [`Grid::neighbour`] filtered by [`Grid::rv_accessible`], with the cell's coordinates and
    /// lattice offsets computed once (the robot move mask asks this for every robot in every
    /// sub-step).
    #[inline]
    pub fn rv_neighbours(&self, c: CellId) -> [Option<CellId>; 8] {
        let mut out = [None; 8];
        if (c as usize) >= self.len() {
            return out;
        }
        let (x, y) = self.xy(c);
        let (w, h) = (self.width as i32, self.height as i32);
        let lattice = self.streets.map(|l| {
            let s = l.spacing as i32;
            (s, x.rem_euclid(s), y.rem_euclid(s))
        });
        for d in Dir::ALL {
            let (dx, dy) = d.delta();
            let (nx, ny) = (x + dx, y + dy);
            if nx < 0 || ny < 0 || nx >= w || ny >= h {
                continue;
            }
            if let Some((s, xm, ym)) = lattice {
                // Offsets along a street line are in 0..s, so a neighbour's is in -1..=s.
                let line = |v: i32| v == 0 || v == s;
                if (dx != 0 && dy != 0) || !(line(xm + dx) || line(ym + dy)) {
                    continue;
                }
            }
            let n = (ny * w + nx) as CellId;
            if self
                .rv_open
                .as_ref()
                .is_some_and(|v| !v.get(n as usize).copied().unwrap_or(false))
            {
                continue;
            }
            out[d.index()] = Some(n);
        }
        out
    }

    /// The street cell nearest to `c` (`c` itself without a street lattice).
    pub fn nearest_street(&self, c: CellId) -> CellId {
        match self.streets {
            None => c,
            Some(l) => {
                let (x, y) = self.xy(c);
                let (sx, sy) = l.nearest_street(x, y, self.width as i32, self.height as i32);
                self.cell(sx, sy).unwrap_or(c)
            }
        }
    }

    /// Whether robots may enter `c`.
    #[inline]
    pub fn rv_accessible(&self, c: CellId) -> bool {
        self.on_street(c)
            && match &self.rv_open {
                None => true,
                Some(v) => v.get(c as usize).copied().unwrap_or(false),
            }
    }

    /// Whether some agent (a courier or a robot) may be in `c`: the cells a coverage figure can
    /// reach at most (the denominator of `RunMetrics::coverage_ceiling_share`). Couriers may be
    /// in every cell of an open grid (roads have off-road moves), so this is every cell, except
    /// the blocks of a street lattice, which nobody enters.
    #[inline]
    pub fn open_to_any(&self, c: CellId) -> bool {
        self.on_street(c)
    }

    /// Number of cells for which [`Grid::open_to_any`] holds.
    pub fn cells_open_to_any(&self) -> u64 {
        (0..self.len() as CellId)
            .filter(|&c| self.open_to_any(c))
            .count() as u64
    }

    /// Number of cells robots may enter (all on an open grid, 7/16 on the default street
    /// lattice of 50 m cells every 200 m).
    pub fn cells_open_to_rvs(&self) -> usize {
        (0..self.len() as CellId)
            .filter(|&c| self.rv_accessible(c))
            .count()
    }

    /// True when some cell is closed to robots (a street lattice closes its blocks).
    pub fn has_closed_cells(&self) -> bool {
        self.streets.is_some() || self.rv_open.as_ref().is_some_and(|v| v.iter().any(|o| !o))
    }

    /// Shortest path length in cells on the open grid: the octile distance, or on a street
    /// lattice the street distance (between street cells; the octile distance otherwise).
    #[inline]
    pub fn open_dist(&self, a: CellId, b: CellId) -> f64 {
        match self.streets {
            Some(l) if self.on_street(a) && self.on_street(b) => l.dist(
                self.xy(a),
                self.xy(b),
                self.width as i32,
                self.height as i32,
            ),
            _ => self.octile(a, b),
        }
    }

    /// Straight-line distance between cell centres, in cells.
    #[inline]
    pub fn euclid(&self, a: CellId, b: CellId) -> f64 {
        let (ax, ay) = self.xy(a);
        let (bx, by) = self.xy(b);
        f64::from(ax - bx).hypot(f64::from(ay - by))
    }

    /// Sensing weight of a cell (default 1).
    #[inline]
    pub fn weight(&self, c: CellId) -> f32 {
        match &self.weight {
            None => 1.0,
            Some(w) => w[c as usize],
        }
    }

    /// Region type of a cell (default 0).
    pub fn region_type(&self, c: CellId) -> u8 {
        self.region_type.as_ref().map_or(0, |r| r[c as usize])
    }

    /// Octile distance between two cells, in cells.
    #[inline]
    pub fn octile(&self, a: CellId, b: CellId) -> f64 {
        let (ax, ay) = self.xy(a);
        let (bx, by) = self.xy(b);
        let dx = (ax - bx).unsigned_abs() as f64;
        let dy = (ay - by).unsigned_abs() as f64;
        let (lo, hi) = if dx < dy { (dx, dy) } else { (dy, dx) };
        lo * DIAG + (hi - lo)
    }

    /// Straight-line (Euclidean) distance between cell centres, in metres.
    pub fn euclid_m(&self, a: CellId, b: CellId) -> f64 {
        let (ax, ay) = self.xy(a);
        let (bx, by) = self.xy(b);
        let dx = (ax - bx) as f64;
        let dy = (ay - by) as f64;
        (dx * dx + dy * dy).sqrt() * self.cell_m
    }

    /// The first move of the open-grid shortest path from `a` to `b` ("diagonal first": diagonal
    /// while both offsets are non-zero, then straight; on a street lattice the lattice's route
    /// between street cells). `None` when `a == b`.
    #[inline]
    pub fn open_next_step(&self, a: CellId, b: CellId) -> Option<Dir> {
        if let Some(l) = self.streets {
            if self.on_street(a) && self.on_street(b) {
                let (w, h) = (self.width as i32, self.height as i32);
                return l.next_step(self.xy(a), self.xy(b), w, h);
            }
        }
        let (ax, ay) = self.xy(a);
        let (bx, by) = self.xy(b);
        let dx = (bx - ax).signum();
        let dy = (by - ay).signum();
        Dir::from_delta(dx, dy)
    }

    /// Calls `f` on every cell of the open-grid shortest path from `a` to `b`, excluding `a`.
    pub fn for_each_open_path_cell(&self, a: CellId, b: CellId, mut f: impl FnMut(CellId)) {
        self.for_each_open_path_step(a, b, |c, _| f(c));
    }

    /// Like [`Grid::for_each_open_path_cell`], with the length in cells of the move into each
    /// cell (1 straight, sqrt 2 diagonal).
    pub fn for_each_open_path_step(&self, a: CellId, b: CellId, mut f: impl FnMut(CellId, f64)) {
        let mut c = a;
        while let Some(d) = self.open_next_step(c, b) {
            // The step stays inside the grid because it moves toward `b`.
            c = self
                .neighbour(c, d)
                .expect("a step toward a cell stays inside the grid");
            f(c, d.len());
        }
    }

    /// Length in cells of the shortest robot path from `a` to `b` over open cells
    /// (octile when no cell is closed, the street distance on a street lattice without other
    /// closures); `None` when `b` is unreachable.
    pub fn rv_path_len(&self, a: CellId, b: CellId) -> Option<f64> {
        if self.streets.is_some() && self.rv_open.is_none() {
            return (self.on_street(a) && self.on_street(b)).then(|| self.open_dist(a, b));
        }
        if let Some(t) = &self.rv_table {
            return self.rv_accessible(b).then(|| t.cost(self, a, b)).flatten();
        }
        if !self.has_closed_cells() {
            return Some(self.octile(a, b));
        }
        self.rv_search(a, b).map(|p| p.cost)
    }

    /// The first move of a shortest robot path from `a` to `b` over open cells;
    /// `None` when `a == b` or `b` is unreachable.
    pub fn rv_next_step(&self, a: CellId, b: CellId) -> Option<Dir> {
        if a == b {
            return None;
        }
        if self.streets.is_some() && self.rv_open.is_none() {
            return (self.on_street(a) && self.on_street(b))
                .then(|| self.open_next_step(a, b))
                .flatten();
        }
        if self.rv_table.is_none() && !self.has_closed_cells() {
            return self.open_next_step(a, b);
        }
        self.rv_search(a, b).and_then(|p| p.moves.first().copied())
    }

    fn rv_search(&self, a: CellId, b: CellId) -> Option<GridPath> {
        if !self.rv_accessible(b) {
            return None;
        }
        if let Some(t) = &self.rv_table {
            return t.path(self, a, b);
        }
        self.astar(a, b, 1.0, |_, d, n| self.rv_accessible(n).then(|| d.len()))
    }

    /// The fastest courier path from `a` to `b` over the road move speeds, its cost in cells at
    /// `ref_m_per_min` (a move of length `l` cells at speed `v` costs `l * ref / v`, so the
    /// minutes are `cost * cell_m / ref`). `None` without a road network (couriers then use the
    /// open grid, [`Grid::octile`] and [`Grid::open_next_step`]).
    pub fn courier_path(&self, a: CellId, b: CellId, ref_m_per_min: f64) -> Option<GridPath> {
        let roads = self.courier_roads.as_ref()?;
        if let Some(t) = &roads.table {
            return t.path(self, a, b).map(|mut p| {
                p.cost *= ref_m_per_min / roads.table_ref();
                p
            });
        }
        let h = ref_m_per_min / f64::from(roads.max_m_per_min);
        let cost = |c, d, _| Some(roads.move_cost(c, d, ref_m_per_min));
        match &roads.landmarks {
            None => self.astar(a, b, h, cost),
            Some(_) => {
                let bound = |n| self.courier_cost_bound(n, b, ref_m_per_min);
                self.astar_with(a, b, bound, cost)
            }
        }
    }

    /// [`Grid::courier_path`]'s cost alone (by the route table when there is one, with no path
    /// made).
    pub fn courier_cost(&self, a: CellId, b: CellId, ref_m_per_min: f64) -> Option<f64> {
        let roads = self.courier_roads.as_ref()?;
        match roads.table.as_ref() {
            Some(t) => t
                .cost(self, a, b)
                .map(|c| c * (ref_m_per_min / roads.table_ref())),
            None => self.courier_path(a, b, ref_m_per_min).map(|p| p.cost),
        }
    }

    /// Whether courier road routes come from a route table (cheap; nothing to remember).
    pub fn courier_routes_tabled(&self) -> bool {
        self.courier_roads
            .as_ref()
            .is_some_and(|r| r.table.is_some())
    }

    /// A lower bound on [`Grid::courier_path`]'s cost from `n` to `b` (cells at
    /// `ref_m_per_min`): the landmark bound, shaved by 1e-9 against rounding (it scales costs
    /// computed at 1 m/min), never below the octile bound at the fastest road speed; the octile
    /// bound alone without landmarks; 0 without roads.
    pub fn courier_cost_bound(&self, n: CellId, b: CellId, ref_m_per_min: f64) -> f64 {
        let Some(roads) = self.courier_roads.as_ref() else {
            return 0.0;
        };
        let octile = self.octile(n, b) * (ref_m_per_min / f64::from(roads.max_m_per_min));
        match &roads.landmarks {
            None => octile,
            Some(l) => (l.lower_bound(n, b) * ref_m_per_min * (1.0 - 1e-9)).max(octile),
        }
    }

    /// A* with the octile heuristic scaled by `h_scale` (which must make it a lower bound of the
    /// move costs); `cost(cell, dir, neighbour)` is a move's cost, `None` when it is not allowed.
    /// Written by hand because the search needs the grid's own move costs and masks; it is a
    /// textbook A* (Hart, Nilsson, Raphael 1968). Per-cell labels live in a per-thread scratch
    /// reset by a generation stamp, so a search allocates nothing but its path. The one A* of the
    /// workspace: robot paths, courier road paths and SDPR's penalised detours all use it.
    pub fn astar(
        &self,
        a: CellId,
        b: CellId,
        h_scale: f64,
        cost: impl Fn(CellId, Dir, CellId) -> Option<f64>,
    ) -> Option<GridPath> {
        self.astar_with(a, b, |n| self.octile(n, b) * h_scale, cost)
    }

    /// [`Grid::astar`] with any consistent lower bound `bound(cell)` of the cost from a cell to
    /// `b` (the landmark bound of [`Landmarks`] for couriers).
    pub fn astar_with(
        &self,
        a: CellId,
        b: CellId,
        bound: impl Fn(CellId) -> f64,
        cost: impl Fn(CellId, Dir, CellId) -> Option<f64>,
    ) -> Option<GridPath> {
        if a == b {
            return Some(GridPath {
                cost: 0.0,
                moves: Vec::new(),
            });
        }
        SEARCH.with_borrow_mut(|sc| {
            let g = self.search(sc, a, Some(b), bound, cost)?;
            let mut moves = Vec::new();
            let mut c = b;
            while let Some((_, via)) = sc.get(c).filter(|&(_, v)| v != NO_MOVE) {
                let d = Dir::ALL[via as usize];
                moves.push(d);
                let (dx, dy) = d.delta();
                let (x, y) = self.xy(c);
                c = self
                    .cell(x - dx, y - dy)
                    .expect("a path cell has its predecessor");
            }
            moves.reverse();
            Some(GridPath { cost: g, moves })
        })
    }

    /// Dijkstra from `a` over the moves `cost` allows (the search of [`Grid::astar_with`] with
    /// no target and a zero bound): calls `each(cell, cost, via)` for every cell reached, with
    /// its least cost from `a` and the index of the move into it on one least-cost path
    /// (`u8::MAX` for `a`), in the order the search settled them.
    pub fn shortest_tree(
        &self,
        a: CellId,
        cost: impl Fn(CellId, Dir, CellId) -> Option<f64>,
        mut each: impl FnMut(CellId, f64, u8),
    ) {
        SEARCH.with_borrow_mut(|sc| {
            self.search(sc, a, None, |_| 0.0, cost);
            for &c in &sc.settled {
                let (g, via) = sc.get(c).expect("a settled cell has a label");
                each(c, g, via);
            }
        })
    }

    /// The search loop shared by [`Grid::astar_with`] and [`Grid::shortest_tree`]: labels in
    /// `sc`, stopping when `goal` is settled (its cost returned) or the queue is empty (then
    /// `sc.settled` lists every reached cell).
    fn search(
        &self,
        sc: &mut Search,
        a: CellId,
        goal: Option<CellId>,
        bound: impl Fn(CellId) -> f64,
        cost: impl Fn(CellId, Dir, CellId) -> Option<f64>,
    ) -> Option<f64> {
        sc.reset(self.len());
        sc.set(a, 0.0, NO_MOVE);
        sc.heap.push(Node {
            f: bound(a),
            g: 0.0,
            cell: a,
        });
        while let Some(Node { g, cell, .. }) = sc.heap.pop() {
            let (gb, _) = sc.get(cell).expect("a pushed cell has a label");
            if g > gb + 1e-9 {
                continue;
            }
            if goal == Some(cell) {
                sc.heap.clear();
                return Some(g);
            }
            if goal.is_none() {
                sc.settled.push(cell);
            }
            for d in Dir::ALL {
                let Some(n) = self.neighbour(cell, d) else {
                    continue;
                };
                let Some(step) = cost(cell, d, n) else {
                    continue;
                };
                let ng = g + step;
                let better = sc.get(n).is_none_or(|(og, _)| ng < og - 1e-9);
                if better {
                    sc.set(n, ng, d.index() as u8);
                    sc.heap.push(Node {
                        f: ng + bound(n),
                        g: ng,
                        cell: n,
                    });
                }
            }
        }
        None
    }
}

/// An A* queue entry.
#[derive(PartialEq)]
struct Node {
    f: f64,
    g: f64,
    cell: CellId,
}

impl Eq for Node {}

impl Ord for Node {
    fn cmp(&self, o: &Self) -> Ordering {
        o.f.total_cmp(&self.f).then_with(|| o.cell.cmp(&self.cell))
    }
}

impl PartialOrd for Node {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}

/// `via` of the start cell.
const NO_MOVE: u8 = u8::MAX;

/// Per-thread A* labels: best cost and the move that reached each cell, valid when the cell's
/// stamp equals the current search's.
#[derive(Default)]
struct Search {
    g: Vec<f64>,
    via: Vec<u8>,
    stamp: Vec<u32>,
    current: u32,
    heap: BinaryHeap<Node>,
    /// Cells settled by a search with no goal, in order.
    settled: Vec<CellId>,
}

impl Search {
    fn reset(&mut self, cells: usize) {
        if self.stamp.len() != cells || self.current == u32::MAX {
            self.g = vec![0.0; cells];
            self.via = vec![NO_MOVE; cells];
            self.stamp = vec![0; cells];
            self.current = 0;
        }
        self.current += 1;
        self.heap.clear();
        self.settled.clear();
    }

    #[inline]
    fn get(&self, c: CellId) -> Option<(f64, u8)> {
        let i = c as usize;
        (self.stamp[i] == self.current).then(|| (self.g[i], self.via[i]))
    }

    #[inline]
    fn set(&mut self, c: CellId, g: f64, via: u8) {
        let i = c as usize;
        self.stamp[i] = self.current;
        self.g[i] = g;
        self.via[i] = via;
    }
}

thread_local! {
    static SEARCH: std::cell::RefCell<Search> = std::cell::RefCell::new(Search::default());
}

#[cfg(test)]
mod tests;
