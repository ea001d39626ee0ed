//! OpenStreetMap road extracts (OSM XML 0.6, e.g. an OSMnx export) for the Environment's road
//! network (paper Sec. III-A; model-spec section 2: couriers follow the road graph when loaded,
//! inaccessible cells are masked for robots).
//!
//! # Parsing
//!
//! An extract is OSM XML or OSM PBF (`.osm.pbf`, read by the `osmpbf` crate, streamed; see
//! [`load_osm`]), told apart by its first bytes, not its name; both give the same nodes, ways and
//! tags, so the same graph. PBF errors name the element's id instead of a line, and a way's line
//! in the report is its position among the file's ways. For XML:
//! `<node id lat lon>` elements, `<way>` elements with `<nd ref>` children and `<tag k v>` tags
//! (`highway`, `oneway`, `junction`), and the optional `<bounds>`; everything else is
//! skipped. Parsed with `quick-xml`; a leading byte-order mark is skipped. Structural faults stop
//! the load with a [`LoadError`] naming the file and line (and the attribute, as the column, when
//! one is at fault): bytes that are not UTF-8, XML that is not well formed (including a file that
//! ends inside an element, as a truncated one does), a node without a
//! numeric `id`, `lat` or `lon` or with degrees out of range, a way without a numeric `id`, an
//! `<nd>` without a numeric `ref`. A second `<node>` with an id already read is ignored (the first
//! is kept) and counted in [`NetworkStats::duplicate_nodes`]; nodes are not rows of the report.
//!
//! # The road graph
//!
//! Rows of the report are the file's `<way>` elements. A way is a road when it has a `highway`
//! tag whose value is not one of [`NOT_ROADS`]. Each pair of consecutive `<nd>` refs that both
//! name a node of the file is a segment (a ref to a node absent from the clipped extract breaks the
//! way there; a segment from a node to itself is skipped). Direction: `oneway=yes|true|1` gives
//! the way's direction only, `oneway=-1|reverse` the opposite one only; `oneway=no|false|0`, any
//! other value, or no tag give both directions, except that `junction=roundabout|circular` and
//! `highway=motorway` without a `oneway` tag are one-way (the OSM convention).
//!
//! Clipped extracts leave dead ends and fragments that cannot be left or reached. The loader
//! keeps the largest strongly connected component of the directed graph (most nodes; ties to the
//! component with the smallest node index) and drops every edge with an endpoint outside it.
//! [`NetworkStats::components`] counts components over all nodes of the file, a node that no
//! segment touches being one by itself (for the README's extract: 1,300, the largest of 1,505).
//!
//! | key | policy |
//! |---|---|
//! | `rejected.duplicate_id` | the way's `id` was taken by an earlier `<way>` (concatenated or repeated extracts): the first is kept |
//! | `rejected.not_a_road` | no `highway` tag, or a value of [`NOT_ROADS`] (not built, not a way for vehicles) |
//! | `rejected.too_few_nodes` | fewer than one segment between nodes present in the file |
//! | `rejected.outside_largest_component` | no segment of the way is in the largest strongly connected component |
//! | `repaired.missing_node_refs` | some `<nd>` refs name nodes absent from the extract: the way is broken at them |
//! | `note.partly_outside_largest_component` | some, not all, of its segments were dropped |
//! | `note.oneway` | the way is one-way (oneway honoured) |
//!
//! # Courier speed
//!
//! Couriers ride e-bikes at one speed on every road, the experiment's
//! `sim.courier_speed_m_per_min` (the spec's 300 m/min, 18 km/h, below the 25 km/h design limit
//! of China's e-bike standard GB 17761-2018): the road network gives their routes (detours,
//! one-way streets), not their pace. OSM's road classes and `maxspeed` tags describe cars, and an
//! e-bike in city traffic is not faster on a primary road than on a residential one. The class
//! speeds this loader once used (10-20 km/h) made the extract's open-grid equivalent 139.6 m/min
//! on a generated real-size day, under half the 314-320 m/min of straight-line progress
//! MDRPLIB's couriers make (DESIGN.md, "Courier speed on roads").
//!
//! # On the grid
//!
//! * [`RoadNetwork::road_cells`] rasterizes every kept edge (points every quarter cell along the
//!   segment, so its cells form an 8-connected path) and keeps the largest 8-connected group of
//!   road cells inside the grid (a road leaving and re-entering the box would otherwise leave
//!   islands robots could not leave); these cells are the robots' accessible cells (`rv_open`).
//! * [`snap_scenario`] moves each pickup, drop-off and courier start to the nearest road cell
//!   (octile distance over the grid); an order whose pickup or drop-off is farther than
//!   `max_snap_m` from every road cell is rejected (the extract does not cover it). Given the
//!   orders' file and each order's line in it (`LoadedOrders::order_lines`), the snap report is
//!   that file's (`FILE (snapped to ROADS)`) and every rejection, repair and note keeps the
//!   order's line, as the loader's own rules do. With the cells
//!   outside the extract's box given ([`RoadNetwork::cells_outside`], the experiment's
//!   `outside = "open_grid"`), a point there is not snapped and its order is kept
//!   (`note.outside_extract`), robots may use those cells, and [`open_outside`] gives courier
//!   moves into or out of them the open grid's speed: a partial extract keeps the day.
//! * Courier routing ([`RoadNetwork::courier_roads`]): couriers follow the road graph on the
//!   grid. Each kept edge, rasterized as above, makes the moves between its consecutive cells in
//!   its own direction at the courier speed (so one-way streets are one-way moves). A move that
//!   no road makes has the off-road
//!   speed [`OFFROAD_COURIER_KMH`] (4 km/h), so a courier can still reach a cell that a clipped
//!   extract cut off, at a walking pace. The simulator's A* over these move times
//!   (`Grid::courier_path`) gives couriers' routes and travel times, for movement and for every
//!   dispatch estimate. Rasterizing on 50 m cells is the documented approximation: two roads
//!   crossing one cell are joined there, and a road's length is its grid path's length.
//! * [`RoadNetwork::calibrated_courier_speed`] gives the one speed at which open-grid (octile)
//!   travel times equal road-graph travel times on average: the courier speed times
//!   `sum of octile metres / sum of shortest-path metres` over node pairs of the kept network
//!   (64 sources drawn from a ChaCha8 stream of seed 0, 4 targets each at least 200 m away
//!   straight). The experiment uses it only when road routing is turned off
//!   (`courier_routing = "calibrated"`), and reports it either way.

mod graph;
mod grid;
mod pbf;
mod xml;

pub use graph::{with_landmarks, CourierMoveGraph};
pub use grid::{nearest_open, open_outside, snap_scenario, RoadCells, OFFROAD_COURIER_KMH};

use crate::place::Equirectangular;
use crate::report::{LoadError, LoadErrorKind, LoadReport};
use serde::{Deserialize, Serialize};
use std::io::Read;
use std::path::Path;
use xml::Extract;

/// `highway` values that are not roads for the simulation.
pub const NOT_ROADS: &[&str] = &[
    "proposed",
    "construction",
    "abandoned",
    "disused",
    "razed",
    "platform",
    "raceway",
    "bus_stop",
    "elevator",
    "steps",
    "corridor",
    "escape",
    "emergency_bay",
    "rest_area",
    "services",
];

/// Rule names of this loader.
pub mod rules {
    pub use crate::report::rules::DUPLICATE_ID;
    /// Not a road.
    pub const NOT_A_ROAD: &str = "not_a_road";
    /// No segment between nodes present.
    pub const TOO_FEW_NODES: &str = "too_few_nodes";
    /// Entirely outside the largest strongly connected component.
    pub const OUTSIDE_LARGEST_COMPONENT: &str = "outside_largest_component";
    /// Refs to absent nodes.
    pub const MISSING_NODE_REFS: &str = "missing_node_refs";
    /// Partly outside the largest component.
    pub const PARTLY_OUTSIDE_LARGEST_COMPONENT: &str = "partly_outside_largest_component";
    /// One-way way.
    pub const ONEWAY: &str = "oneway";
    /// Snap report: pickup moved to a road cell.
    pub const SNAPPED_PICKUP: &str = "snapped_pickup";
    /// Snap report: drop-off moved to a road cell.
    pub const SNAPPED_DROPOFF: &str = "snapped_dropoff";
    /// Snap report: courier start moved to a road cell.
    pub const SNAPPED_COURIER_START: &str = "snapped_courier_start";
    /// Snap report: an order with a point outside the extract, kept on the open grid (note).
    pub const OUTSIDE_EXTRACT: &str = "outside_extract";
    /// Snap report: too far from every road cell.
    pub const OFF_ROAD_NETWORK: &str = "off_road_network";
}

/// A node of the file.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RoadNode {
    /// OSM id.
    pub id: i64,
    /// Latitude.
    pub lat: f64,
    /// Longitude.
    pub lon: f64,
}

/// A directed edge (one segment in one direction).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RoadEdge {
    /// Tail node index.
    pub from: u32,
    /// Head node index.
    pub to: u32,
    /// Length, metres.
    pub len_m: f64,
    /// Index of the way in the file's ways.
    pub way: u32,
}

/// Counts that describe the extract.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct NetworkStats {
    /// `<node>` elements.
    pub nodes: u64,
    /// `<node>` elements whose id was already read (ignored; the first is kept).
    pub duplicate_nodes: u64,
    /// `<way>` elements.
    pub ways: u64,
    /// Ways that are roads.
    pub road_ways: u64,
    /// Directed edges of the road graph before the component filter.
    pub directed_edges: u64,
    /// Nodes touched by some segment.
    pub graph_nodes: u64,
    /// Strongly connected components over all nodes of the file (a node that no segment touches
    /// is a component by itself).
    pub components: u64,
    /// Nodes of the largest one.
    pub largest_component_nodes: u64,
    /// Directed edges kept.
    pub kept_edges: u64,
}

/// A loaded road network.
#[derive(Clone, Debug, PartialEq)]
pub struct RoadNetwork {
    /// Every node of the file.
    pub nodes: Vec<RoadNode>,
    /// Kept directed edges (both endpoints in the largest component).
    pub edges: Vec<RoadEdge>,
    /// Per node: in the largest strongly connected component.
    pub in_largest: Vec<bool>,
    /// `<bounds>` as (south, west, north, east), when present.
    pub bounds: Option<(f64, f64, f64, f64)>,
    /// Counts.
    pub stats: NetworkStats,
    /// Report over the ways.
    pub report: LoadReport,
}

/// Loads an OSM extract, XML or PBF as its first bytes say (see the module doc). A PBF file is
/// streamed from disk, never read whole.
pub fn load_osm(path: &Path) -> Result<RoadNetwork, LoadError> {
    let io = |e: std::io::Error| LoadError::new(LoadErrorKind::Io, path, e.to_string());
    let mut f = std::fs::File::open(path).map_err(io)?;
    let mut head = Vec::with_capacity(16);
    (&mut f).take(16).read_to_end(&mut head).map_err(io)?;
    if pbf::looks_like_pbf(&head) {
        let rest = std::io::BufReader::new(f);
        let extract = pbf::read_extract(path, head.as_slice().chain(rest))?;
        return Ok(from_extract(path, extract));
    }
    let mut bytes = head;
    f.read_to_end(&mut bytes).map_err(io)?;
    load_osm_bytes(path, &bytes)
}

/// Like [`load_osm`], from bytes in memory (`file` names the input in errors and reports).
/// Three stages: read the file (XML or PBF), turn each way into directed edges by the per-way
/// rules, keep the largest strongly connected component.
pub fn load_osm_bytes(file: &Path, data: &[u8]) -> Result<RoadNetwork, LoadError> {
    let extract = if pbf::looks_like_pbf(data) {
        pbf::read_extract(file, data)?
    } else {
        xml::read_extract(file, data)?
    };
    Ok(from_extract(file, extract))
}

/// The per-way rules and the component filter on an extract.
fn from_extract(file: &Path, mut extract: Extract) -> RoadNetwork {
    let ways = way_edges(file, &mut extract);
    keep_largest_component(extract, ways)
}

/// The directed edges of every way, with each way's verdict so far.
struct WayEdges {
    report: LoadReport,
    all_edges: Vec<RoadEdge>,
    /// Per way: its range in `all_edges`.
    way_edges: Vec<(usize, usize)>,
    /// Per way: a road with at least one edge.
    way_ok: Vec<bool>,
    way_oneway: Vec<bool>,
    /// Per way: some ref names a node absent from the extract (a repair, counted once accepted).
    way_missing: Vec<bool>,
}

/// The projection about an extract's centre: its `<bounds>`, else the mean node.
fn centre_of(bounds: Option<(f64, f64, f64, f64)>, nodes: &[RoadNode]) -> Equirectangular {
    match bounds {
        Some((s, w, n, e)) => Equirectangular {
            lat0: (s + n) / 2.0,
            lng0: (w + e) / 2.0,
        },
        None => {
            let k = nodes.len().max(1) as f64;
            Equirectangular {
                lat0: nodes.iter().map(|n| n.lat).sum::<f64>() / k,
                lng0: nodes.iter().map(|n| n.lon).sum::<f64>() / k,
            }
        }
    }
}

/// The per-way rules: duplicate ids, roads, direction, segments between present nodes.
fn way_edges(file: &Path, x: &mut Extract) -> WayEdges {
    let Extract {
        nodes,
        index,
        ways,
        bounds,
        stats,
    } = x;
    let proj = centre_of(*bounds, nodes);
    let xy: Vec<(f64, f64)> = nodes.iter().map(|n| proj.project(n.lat, n.lon)).collect();
    let mut report = LoadReport::new(file);
    report.rows_read = ways.len() as u64;
    // Per way: verdict so far (None = road with edges) and its edge range.
    let mut all_edges: Vec<RoadEdge> = Vec::new();
    let mut way_edges: Vec<(usize, usize)> = Vec::with_capacity(ways.len());
    let mut way_ok: Vec<bool> = Vec::with_capacity(ways.len());
    let mut way_oneway: Vec<bool> = vec![false; ways.len()];
    // Repairs are counted for accepted ways only, so they wait for the component filter.
    let mut way_missing: Vec<bool> = vec![false; ways.len()];
    let mut way_ids = std::collections::HashSet::with_capacity(ways.len());
    for (wi, w) in ways.iter().enumerate() {
        let start = all_edges.len();
        if !way_ids.insert(w.id) {
            report.reject_at(rules::DUPLICATE_ID, w.line);
            way_edges.push((start, start));
            way_ok.push(false);
            continue;
        }
        let Some(hw) = w.highway.as_deref().filter(|h| !NOT_ROADS.contains(h)) else {
            report.reject_at(rules::NOT_A_ROAD, w.line);
            way_edges.push((start, start));
            way_ok.push(false);
            continue;
        };
        stats.road_ways += 1;
        let ow = w.oneway.as_deref().map(str::trim);
        let (fwd, bwd) = match ow {
            Some("yes" | "true" | "1") => (true, false),
            Some("-1" | "reverse") => (false, true),
            Some(_) => (true, true),
            None => {
                let implied = hw == "motorway"
                    || matches!(w.junction.as_deref(), Some("roundabout" | "circular"));
                (true, !implied)
            }
        };
        let mut missing = false;
        for pair in w.refs.windows(2) {
            let (a, b) = (index.get(&pair[0]), index.get(&pair[1]));
            let (Some(&a), Some(&b)) = (a, b) else {
                missing = true;
                continue;
            };
            if a == b {
                continue;
            }
            let (pa, pb) = (xy[a as usize], xy[b as usize]);
            let len_m = (pa.0 - pb.0).hypot(pa.1 - pb.1);
            if fwd {
                all_edges.push(RoadEdge {
                    from: a,
                    to: b,
                    len_m,
                    way: wi as u32,
                });
            }
            if bwd {
                all_edges.push(RoadEdge {
                    from: b,
                    to: a,
                    len_m,
                    way: wi as u32,
                });
            }
        }
        if w.refs.iter().any(|r| !index.contains_key(r)) {
            missing = true;
        }
        let end = all_edges.len();
        way_edges.push((start, end));
        if end == start {
            report.reject_at(rules::TOO_FEW_NODES, w.line);
            way_ok.push(false);
            continue;
        }
        way_missing[wi] = missing;
        way_ok.push(true);
        way_oneway[wi] = fwd != bwd;
    }
    stats.directed_edges = all_edges.len() as u64;
    WayEdges {
        report,
        all_edges,
        way_edges,
        way_ok,
        way_oneway,
        way_missing,
    }
}

/// Keeps the largest strongly connected component (the accept stage): the report's verdict on
/// every road way and the kept edges.
fn keep_largest_component(x: Extract, w: WayEdges) -> RoadNetwork {
    let Extract {
        nodes,
        ways,
        bounds,
        mut stats,
        ..
    } = x;
    let WayEdges {
        mut report,
        all_edges,
        way_edges,
        way_ok,
        way_oneway,
        way_missing,
    } = w;
    let largest = graph::largest_component(nodes.len(), &all_edges);
    stats.graph_nodes = largest.graph_nodes;
    stats.components = largest.components;
    stats.largest_component_nodes = largest.nodes;
    let in_largest = largest.member;
    let keep = |e: &RoadEdge| in_largest[e.from as usize] && in_largest[e.to as usize];
    for (wi, w) in ways.iter().enumerate() {
        if !way_ok[wi] {
            continue;
        }
        let (s, e) = way_edges[wi];
        let kept = all_edges[s..e].iter().filter(|x| keep(x)).count();
        if kept == 0 {
            report.reject_at(rules::OUTSIDE_LARGEST_COMPONENT, w.line);
        } else {
            report.rows_accepted += 1;
            if way_missing[wi] {
                report.repair_at(rules::MISSING_NODE_REFS, w.line);
            }
            if way_oneway[wi] {
                report.note_at(rules::ONEWAY, w.line);
            }
            if kept < e - s {
                report.note_at(rules::PARTLY_OUTSIDE_LARGEST_COMPONENT, w.line);
            }
        }
    }
    let edges: Vec<RoadEdge> = all_edges.into_iter().filter(|e| keep(e)).collect();
    stats.kept_edges = edges.len() as u64;
    RoadNetwork {
        nodes,
        edges,
        in_largest,
        bounds,
        stats,
        report,
    }
}

#[cfg(test)]
mod tests;
