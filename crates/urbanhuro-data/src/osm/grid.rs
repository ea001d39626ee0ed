//! The road network on the simulator's grid (model-spec section 2): road cells for the robots,
//! courier move speeds, the calibrated open-grid speed and snapping a scenario to the roads (see
//! the parent module's doc, "On the grid").

use super::{centre_of, graph, rules, RoadNetwork};
use crate::place::{bounds, Equirectangular, MetreBox};
use crate::report::{LoadError, LoadErrorKind, LoadReport, RuleKind};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::Path;
use urbanhuro_sim::{CellId, CourierRoads, Dir, Grid, Scenario};

/// Rasterizes the segment `a -> b` (grid metres) onto `grid`: calls `f` on the cell of a point
/// every quarter cell along it, in order (consecutive cells are equal or 8-neighbours; points
/// outside the grid are skipped).
fn edge_cells(grid: &Grid, a: (f64, f64), b: (f64, f64), mut f: impl FnMut(CellId)) {
    let len = (a.0 - b.0).hypot(a.1 - b.1);
    let steps = ((len / (grid.cell_m / 4.0)).ceil() as usize).clamp(1, 1_000_000);
    for i in 0..=steps {
        let t = i as f64 / steps as f64;
        if let Some(c) = grid.cell_of_point(a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t) {
            f(c);
        }
    }
}

/// Courier speed of a move that no road makes (walking the bike across a square, or through a
/// gap of a clipped extract), km/h. It keeps every cell reachable while routes stay on roads.
pub const OFFROAD_COURIER_KMH: f64 = 4.0;

/// Road cells on a grid (see the module doc).
#[derive(Clone, Debug, PartialEq)]
pub struct RoadCells {
    /// Per cell: a kept road crosses it and it is in the largest 8-connected group.
    pub open: Vec<bool>,
    /// Road cells dropped because they were in smaller groups.
    pub dropped_island_cells: u64,
    /// Kept edges with no point inside the grid.
    pub edges_outside_grid: u64,
}

impl RoadCells {
    /// Number of road cells kept.
    pub fn count(&self) -> usize {
        self.open.iter().filter(|&&o| o).count()
    }
}

impl RoadNetwork {
    /// The projection about the extract's centre (its `<bounds>`, else the mean node).
    pub fn centre_projection(&self) -> Equirectangular {
        centre_of(self.bounds, &self.nodes)
    }

    /// Rasterizes the kept edges onto `grid`; `to_metres(lat, lon)` gives grid metres.
    pub fn road_cells(&self, grid: &Grid, to_metres: &dyn Fn(f64, f64) -> (f64, f64)) -> RoadCells {
        let mut open = vec![false; grid.len()];
        let xy: Vec<(f64, f64)> = self.nodes.iter().map(|n| to_metres(n.lat, n.lon)).collect();
        let mut outside = 0;
        for e in &self.edges {
            let mut any = false;
            edge_cells(grid, xy[e.from as usize], xy[e.to as usize], |c| {
                open[c as usize] = true;
                any = true;
            });
            if !any {
                outside += 1;
            }
        }
        // Largest 8-connected group (ties: the group with the smallest cell).
        let mut group = vec![u32::MAX; grid.len()];
        let mut best: Option<(usize, u32)> = None;
        let mut sizes = Vec::new();
        let mut queue = Vec::new();
        for s in 0..grid.len() {
            if !open[s] || group[s] != u32::MAX {
                continue;
            }
            let g = sizes.len() as u32;
            group[s] = g;
            queue.push(s as CellId);
            let mut n = 0usize;
            while let Some(c) = queue.pop() {
                n += 1;
                for d in Dir::ALL {
                    if let Some(nb) = grid.neighbour(c, d) {
                        if open[nb as usize] && group[nb as usize] == u32::MAX {
                            group[nb as usize] = g;
                            queue.push(nb);
                        }
                    }
                }
            }
            sizes.push(n);
            if best.is_none_or(|(bn, _)| n > bn) {
                best = Some((n, g));
            }
        }
        let mut dropped = 0;
        for c in 0..grid.len() {
            if open[c] && Some(group[c]) != best.map(|b| b.1) {
                open[c] = false;
                dropped += 1;
            }
        }
        RoadCells {
            open,
            dropped_island_cells: dropped,
            edges_outside_grid: outside,
        }
    }

    /// Courier move speeds on `grid` (see the module doc): each kept edge, rasterized as in
    /// [`RoadNetwork::road_cells`], makes the moves between consecutive cells in its direction at
    /// `m_per_min`; moves no road makes get [`OFFROAD_COURIER_KMH`].
    pub fn courier_roads(
        &self,
        grid: &Grid,
        to_metres: &dyn Fn(f64, f64) -> (f64, f64),
        m_per_min: f64,
    ) -> CourierRoads {
        let xy: Vec<(f64, f64)> = self.nodes.iter().map(|n| to_metres(n.lat, n.lon)).collect();
        let mut speed = vec![[0.0f32; 8]; grid.len()];
        for e in &self.edges {
            let mut prev: Option<CellId> = None;
            edge_cells(grid, xy[e.from as usize], xy[e.to as usize], |c| {
                if let Some(p) = prev.filter(|&p| p != c) {
                    let ((px, py), (x, y)) = (grid.xy(p), grid.xy(c));
                    if let Some(d) = Dir::from_delta(x - px, y - py) {
                        speed[p as usize][d.index()] = m_per_min as f32;
                    }
                }
                prev = Some(c);
            });
        }
        CourierRoads::new(speed, (OFFROAD_COURIER_KMH * 1000.0 / 60.0) as f32)
    }

    /// Per cell of `grid`: its centre lies outside the extract's box (the file's `<bounds>` or
    /// header box, else the extent of its nodes; `to_metres(lat, lon)` gives grid metres). With
    /// no node at all every cell is outside.
    pub fn cells_outside(
        &self,
        grid: &Grid,
        to_metres: &dyn Fn(f64, f64) -> (f64, f64),
    ) -> Vec<bool> {
        let extent = self.bounds.or_else(|| {
            bounds(self.nodes.iter().map(|n| (n.lat, n.lon)))
                .map(|(lo, hi)| (lo.0, lo.1, hi.0, hi.1))
        });
        let Some((s, w, n, e)) = extent else {
            return vec![true; grid.len()];
        };
        let (x0, y0) = to_metres(s, w);
        let (x1, y1) = to_metres(n, e);
        let extract = MetreBox {
            min_x: x0.min(x1),
            min_y: y0.min(y1),
            max_x: x0.max(x1),
            max_y: y0.max(y1),
        };
        (0..grid.len() as CellId)
            .map(|c| {
                let (x, y) = grid.xy(c);
                let cx = grid.origin_x + (f64::from(x) + 0.5) * grid.cell_m;
                let cy = grid.origin_y + (f64::from(y) + 0.5) * grid.cell_m;
                !extract.contains(cx, cy)
            })
            .collect()
    }

    /// The courier speed (m/min) at which octile travel times match road-graph travel times at
    /// `m_per_min` on average (see the module doc); `None` when the kept network has too few
    /// node pairs.
    pub fn calibrated_courier_speed(&self, m_per_min: f64) -> Option<f64> {
        let proj = self.centre_projection();
        let xy: Vec<(f64, f64)> = self
            .nodes
            .iter()
            .map(|n| proj.project(n.lat, n.lon))
            .collect();
        let kept: Vec<u32> = (0..self.nodes.len() as u32)
            .filter(|&v| self.in_largest[v as usize])
            .collect();
        if kept.len() < 2 {
            return None;
        }
        let graph = graph::lengths(self.nodes.len(), &self.edges);
        let mut r = ChaCha8Rng::seed_from_u64(0);
        let (mut sum_m, mut sum_road_m) = (0.0, 0.0);
        for _ in 0..64 {
            let s = kept[r.random_range(0..kept.len())] as usize;
            let dist = graph::least_costs(&graph, s, false);
            let mut found = 0;
            for _ in 0..32 {
                if found == 4 {
                    break;
                }
                let t = kept[r.random_range(0..kept.len())] as usize;
                let (dx, dy) = ((xy[s].0 - xy[t].0).abs(), (xy[s].1 - xy[t].1).abs());
                if dx.hypot(dy) < 200.0 || !dist[t].is_finite() {
                    continue;
                }
                let (lo, hi) = if dx < dy { (dx, dy) } else { (dy, dx) };
                sum_m += hi + (std::f64::consts::SQRT_2 - 1.0) * lo;
                sum_road_m += dist[t];
                found += 1;
            }
        }
        (sum_road_m > 0.0).then_some(m_per_min * sum_m / sum_road_m)
    }
}

/// `roads` with every move into or out of a cell `outside` the extract at `m_per_min` (the
/// open grid's speed there), unless a road makes it faster.
pub fn open_outside(
    roads: CourierRoads,
    grid: &Grid,
    outside: &[bool],
    m_per_min: f32,
) -> CourierRoads {
    let offroad = roads.offroad_m_per_min;
    let mut speed = roads.speed;
    for c in 0..grid.len() as CellId {
        for d in Dir::ALL {
            let Some(nb) = grid.neighbour(c, d) else {
                continue;
            };
            if outside[c as usize] || outside[nb as usize] {
                let v = &mut speed[c as usize][d.index()];
                *v = v.max(m_per_min);
            }
        }
    }
    CourierRoads::new(speed, offroad)
}

/// The open cell nearest to `c` by octile distance in cells (ties: the lower cell index) and
/// that distance, if one lies within `max_cells`. On the grid with every move allowed the least
/// path length between two cells is their octile distance, so no search is needed: the square
/// rings around `c` are scanned outward until a ring's nearest possible distance (its radius)
/// passes the best found or `max_cells`.
pub fn nearest_open(
    grid: &Grid,
    open: &[bool],
    c: CellId,
    max_cells: f64,
) -> Option<(CellId, f64)> {
    let (x, y) = grid.xy(c);
    let reach = grid.width.max(grid.height) as i32;
    let mut best: Option<(f64, CellId)> = None;
    let consider = |best: &mut Option<(f64, CellId)>, cx: i32, cy: i32| {
        let Some(o) = grid.cell(cx, cy) else {
            return;
        };
        if !open.get(o as usize).copied().unwrap_or(false) {
            return;
        }
        let d = grid.octile(c, o);
        if d <= max_cells && best.is_none_or(|(bd, bo)| d < bd || (d == bd && o < bo)) {
            *best = Some((d, o));
        }
    };
    for r in 0..=reach {
        let rf = f64::from(r);
        if rf > max_cells || best.is_some_and(|(d, _)| rf > d) {
            break;
        }
        if r == 0 {
            consider(&mut best, x, y);
            continue;
        }
        for cx in x - r..=x + r {
            consider(&mut best, cx, y - r);
            consider(&mut best, cx, y + r);
        }
        for cy in y - r + 1..y + r {
            consider(&mut best, x - r, cy);
            consider(&mut best, x + r, cy);
        }
    }
    best.map(|(d, o)| (o, d))
}

/// Sets the scenario's robot mask to `open`, plus the cells `outside` the extract when given
/// (intersected with any mask it has), and snaps pickups, drop-offs and courier starts to the
/// nearest open road cell (see the module doc); a point on a cell outside the extract stays where
/// it is and its order is kept (`note.outside_extract`). Returns the snap report (rows = orders
/// then couriers; file = `roads_file (snapping)`). With `orders_source = (file, lines)` (the
/// orders' file and each order's line in it, parallel to `s.orders`), the report's file is
/// `file (snapped to roads_file)` and every order rule keeps the order's line there, as the
/// loader's own rules do.
pub fn snap_scenario(
    s: &mut Scenario,
    open: &[bool],
    outside: Option<&[bool]>,
    max_snap_m: f64,
    roads_file: &Path,
    orders_source: Option<(&Path, &[u64])>,
) -> Result<LoadReport, LoadError> {
    let n = s.grid.len();
    let at = |v: &[bool], c: usize| v.get(c).copied().unwrap_or(false);
    let out = |c: CellId| outside.is_some_and(|o| at(o, c as usize));
    let mut road: Vec<bool> = (0..n).map(|c| at(open, c)).collect();
    let mut mask: Vec<bool> = (0..n).map(|c| at(open, c) || out(c as CellId)).collect();
    if let Some(old) = &s.grid.rv_open {
        for ((r, m), o) in road.iter_mut().zip(mask.iter_mut()).zip(old) {
            *r &= *o;
            *m &= *o;
        }
    }
    if !road.iter().any(|&o| o) {
        return Err(LoadError::new(
            LoadErrorKind::Config,
            roads_file,
            "no road of the extract's largest component crosses the scenario's box; use an \
             extract that covers the scenario",
        ));
    }
    let file = match orders_source {
        Some((orders_file, _)) => format!(
            "{} (snapped to {})",
            orders_file.display(),
            roads_file.display()
        ),
        None => format!("{} (snapping)", roads_file.display()),
    };
    let mut report = LoadReport {
        file,
        ..LoadReport::default()
    };
    if let Some((_, lines)) = orders_source {
        if lines.len() != s.orders.len() {
            return Err(LoadError::new(
                LoadErrorKind::Config,
                roads_file,
                format!(
                    "{} order lines for {} orders (a loader bug)",
                    lines.len(),
                    s.orders.len()
                ),
            ));
        }
    }
    let line_of = |i: usize| orders_source.map(|(_, l)| l[i]);
    let count = |report: &mut LoadReport, kind: RuleKind, rule: &str, line: Option<u64>| match line
    {
        Some(l) => report.add_at(kind, rule, l),
        None => report.add(kind, rule, 1),
    };
    let max_cells = if max_snap_m.is_finite() {
        max_snap_m / s.grid.cell_m
    } else {
        f64::INFINITY
    };
    // Outside the extract a point stays where it is, at distance 0.
    let snap = |c: CellId, max: f64| {
        if out(c) {
            Some((c, 0.0))
        } else {
            nearest_open(&s.grid, &road, c, max)
        }
    };
    let mut orders = Vec::with_capacity(s.orders.len());
    for (i, mut o) in std::mem::take(&mut s.orders).into_iter().enumerate() {
        report.rows_read += 1;
        let line = line_of(i);
        let near = |c: CellId| snap(c, max_cells + 1e-9);
        let (Some((p, _)), Some((d, _))) = (near(o.pickup), near(o.dropoff)) else {
            count(
                &mut report,
                RuleKind::Rejected,
                rules::OFF_ROAD_NETWORK,
                line,
            );
            continue;
        };
        if out(o.pickup) || out(o.dropoff) {
            count(&mut report, RuleKind::Note, rules::OUTSIDE_EXTRACT, line);
        }
        if p != o.pickup {
            count(&mut report, RuleKind::Repaired, rules::SNAPPED_PICKUP, line);
            o.pickup = p;
        }
        if d != o.dropoff {
            count(
                &mut report,
                RuleKind::Repaired,
                rules::SNAPPED_DROPOFF,
                line,
            );
            o.dropoff = d;
        }
        orders.push(o);
    }
    s.orders = orders;
    for c in &mut s.couriers {
        report.rows_read += 1;
        if let Some((p, _)) = snap(c.start, f64::INFINITY) {
            if p != c.start {
                report.repair(rules::SNAPPED_COURIER_START);
                c.start = p;
            }
        }
    }
    report.rows_accepted = (s.orders.len() + s.couriers.len()) as u64;
    s.grid.rv_open = Some(mask);
    Ok(report)
}
