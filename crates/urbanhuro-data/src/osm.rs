//! OpenStreetMap road extracts (OSM XML 0.6, e.g. an OSMnx export) for the Environment's road
//! network (paper Sec. III-A; model-spec section 2: couriers follow the road graph when loaded,
//! inaccessible cells are masked for robots).
//!
//! # Parsing
//!
//! `<node id lat lon>` elements, `<way>` elements with `<nd ref>` children and `<tag k v>` tags
//! (`highway`, `oneway`, `junction`, `maxspeed`), and the optional `<bounds>`; everything else is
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
//! # Speeds by road class
//!
//! Courier (e-bike) speeds in km/h: motorway and trunk 20, primary and secondary 18, tertiary 16,
//! unclassified 14, residential 12, service 10, living_street 8, pedestrian, footway, path,
//! cycleway, track 10, any other class 12; `*_link` as its class. A `maxspeed` tag (km/h, or
//! `N mph`) caps the class speed; a value below [`MIN_MAXSPEED_KMH`] (1 km/h, not a speed limit of
//! a road; `0`, `1e-300`) or one that is not a number (`walk`, `none`) is ignored. These are documented assumptions for central-city riding,
//! not values fitted to a data set.
//!
//! # On the grid
//!
//! * [`RoadNetwork::road_cells`] rasterizes every kept edge (points every quarter cell along the
//!   segment, so its cells form an 8-connected path) and keeps the largest 8-connected group of
//!   road cells inside the grid (a road leaving and re-entering the box would otherwise leave
//!   islands robots could not leave); these cells are the robots' accessible cells (`rv_open`).
//! * [`snap_scenario`] moves each pickup, drop-off and courier start to the nearest road cell
//!   (octile distance over the grid); an order whose pickup or drop-off is farther than
//!   `max_snap_m` from every road cell is rejected (the extract does not cover it).
//! * Courier routing ([`RoadNetwork::courier_roads`]): couriers follow the road graph on the
//!   grid. Each kept edge, rasterized as above, gives its class speed to the moves between its
//!   consecutive cells in its own direction (so one-way streets are one-way moves; where several
//!   edges make the same move the fastest wins). A move that no road makes has the off-road
//!   speed [`OFFROAD_COURIER_KMH`] (4 km/h), so a courier can still reach a cell that a clipped
//!   extract cut off, at a walking pace. The simulator's A* over these move times
//!   (`Grid::courier_path`) gives couriers' routes and travel times, for movement and for every
//!   dispatch estimate. Rasterizing on 50 m cells is the documented approximation: two roads
//!   crossing one cell are joined there, and a road's length is its grid path's length.
//! * [`RoadNetwork::calibrated_courier_speed`] gives the one speed at which open-grid (octile)
//!   travel times equal road-graph travel times on average:
//!   `sum of octile metres / sum of fastest-path minutes` over node pairs of the kept network
//!   (64 sources drawn from a ChaCha8 stream of seed 0, 4 targets each at least 200 m away
//!   straight). The experiment uses it only when road routing is turned off
//!   (`courier_routing = "calibrated"`), and reports it either way.

use crate::place::Equirectangular;
use crate::report::{LoadError, LoadErrorKind, LoadReport};
use quick_xml::events::{BytesStart, Event};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashMap};
use std::path::Path;
use urbanhuro_sim::{CellId, CourierRoads, Dir, Grid, Scenario};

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

/// Smallest `maxspeed` honoured, km/h (see the module doc).
pub const MIN_MAXSPEED_KMH: f64 = 1.0;

/// Rule names of this loader.
pub mod rules {
    /// A way id already read.
    pub const DUPLICATE_ID: &str = "duplicate_id";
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
    /// Snap report: too far from every road cell.
    pub const OFF_ROAD_NETWORK: &str = "off_road_network";
}

/// Courier speed of a class in km/h (see the module doc).
pub fn class_speed_kmh(highway: &str) -> f64 {
    let base = highway.strip_suffix("_link").unwrap_or(highway);
    match base {
        "motorway" | "trunk" => 20.0,
        "primary" | "secondary" => 18.0,
        "tertiary" => 16.0,
        "unclassified" => 14.0,
        "residential" => 12.0,
        "service" => 10.0,
        "living_street" => 8.0,
        "pedestrian" | "footway" | "path" | "cycleway" | "track" => 10.0,
        _ => 12.0,
    }
}

fn parse_maxspeed(v: &str) -> Option<f64> {
    let v = v.trim();
    let (num, mph) = match v.strip_suffix("mph") {
        Some(n) => (n.trim(), true),
        None => (v, false),
    };
    let n: f64 = num.parse().ok()?;
    let kmh = if mph { n * 1.609_344 } else { n };
    (kmh.is_finite() && kmh >= MIN_MAXSPEED_KMH).then_some(kmh)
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
    /// Courier speed, metres per minute.
    pub speed_m_per_min: f64,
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

/// Line numbers of increasing byte positions, counted incrementally.
struct LineCounter<'a> {
    text: &'a [u8],
    pos: usize,
    line: u64,
}

impl<'a> LineCounter<'a> {
    fn new(text: &'a str) -> Self {
        LineCounter {
            text: text.as_bytes(),
            pos: 0,
            line: 1,
        }
    }

    fn line(&mut self, pos: u64) -> u64 {
        let end = usize::try_from(pos)
            .unwrap_or(usize::MAX)
            .min(self.text.len());
        if end < self.pos {
            return line_of_bytes(self.text, end);
        }
        self.line += self.text[self.pos..end]
            .iter()
            .filter(|&&b| b == b'\n')
            .count() as u64;
        self.pos = end;
        self.line
    }
}

fn line_of_bytes(text: &[u8], end: usize) -> u64 {
    text[..end.min(text.len())]
        .iter()
        .filter(|&&b| b == b'\n')
        .count() as u64
        + 1
}

fn line_of(text: &str, pos: u64) -> u64 {
    let end = usize::try_from(pos).unwrap_or(usize::MAX).min(text.len());
    text.as_bytes()[..end]
        .iter()
        .filter(|&&b| b == b'\n')
        .count() as u64
        + 1
}

/// Loads an OSM XML file (see the module doc).
pub fn load_osm(path: &Path) -> Result<RoadNetwork, LoadError> {
    let bytes =
        std::fs::read(path).map_err(|e| LoadError::new(LoadErrorKind::Io, path, e.to_string()))?;
    load_osm_bytes(path, &bytes)
}

struct WayBuild {
    id: i64,
    refs: Vec<i64>,
    highway: Option<String>,
    oneway: Option<String>,
    junction: Option<String>,
    maxspeed: Option<String>,
    line: u64,
}

/// Like [`load_osm`], from bytes in memory (`file` names the input in errors and reports).
pub fn load_osm_bytes(file: &Path, data: &[u8]) -> Result<RoadNetwork, LoadError> {
    let text = std::str::from_utf8(data).map_err(|e| {
        let line = data[..e.valid_up_to()]
            .iter()
            .filter(|&&b| b == b'\n')
            .count() as u64
            + 1;
        LoadError::new(
            LoadErrorKind::InvalidUtf8,
            file,
            "the file is not valid UTF-8",
        )
        .at_line(line)
    })?;
    // A leading byte-order mark is not markup.
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut reader = quick_xml::Reader::from_str(text);
    // Elements open at the current position: a file that ends inside one is truncated.
    let mut open: Vec<String> = Vec::new();
    let mut nodes: Vec<RoadNode> = Vec::new();
    let mut index: HashMap<i64, u32> = HashMap::new();
    let mut ways: Vec<WayBuild> = Vec::new();
    let mut current: Option<WayBuild> = None;
    let mut bounds = None;
    let mut stats = NetworkStats::default();
    let mut root_seen = false;
    let mut lines = LineCounter::new(text);

    let err_at = |pos: u64, kind: LoadErrorKind, m: String| {
        LoadError::new(kind, file, m).at_line(line_of(text, pos))
    };
    loop {
        let pos = reader.buffer_position();
        let ev = reader.read_event().map_err(|e| {
            err_at(
                reader.error_position(),
                LoadErrorKind::Unparsable,
                format!("not well-formed XML: {e}"),
            )
        })?;
        let (e, empty): (BytesStart, bool) = match ev {
            Event::Start(e) => (e, false),
            Event::Empty(e) => (e, true),
            Event::End(e) => {
                open.pop();
                if e.name().as_ref() == "way" {
                    if let Some(w) = current.take() {
                        ways.push(w);
                    }
                }
                continue;
            }
            Event::Eof => {
                if let Some(name) = open.last() {
                    return Err(err_at(
                        text.len() as u64,
                        LoadErrorKind::Unparsable,
                        format!("the file ends inside <{name}> (truncated?)"),
                    ));
                }
                break;
            }
            _ => continue,
        };
        let name = e.name().as_ref().to_string();
        if !empty {
            open.push(name.clone());
        }
        let attr = |key: &str| -> Result<Option<String>, LoadError> {
            for a in e.attributes() {
                let a = a.map_err(|x| {
                    err_at(
                        pos,
                        LoadErrorKind::Unparsable,
                        format!("bad attribute: {x}"),
                    )
                })?;
                if a.key.as_ref() == key {
                    let v = a
                        .normalized_value(quick_xml::XmlVersion::Implicit1_0)
                        .map_err(|x| {
                            err_at(
                                pos,
                                LoadErrorKind::Unparsable,
                                format!("bad attribute value: {x}"),
                            )
                        })?;
                    return Ok(Some(v.into_owned()));
                }
            }
            Ok(None)
        };
        let num = |key: &str, what: &str| -> Result<f64, LoadError> {
            let v = attr(key)?.unwrap_or_default();
            v.trim()
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| {
                    err_at(
                        pos,
                        LoadErrorKind::Unparsable,
                        format!("<{what}> needs a numeric `{key}`, got {v:?}"),
                    )
                    .in_column(key)
                })
        };
        let int = |key: &str, what: &str| -> Result<i64, LoadError> {
            let v = attr(key)?.unwrap_or_default();
            v.trim().parse::<i64>().map_err(|_| {
                err_at(
                    pos,
                    LoadErrorKind::Unparsable,
                    format!("<{what}> needs an integer `{key}`, got {v:?}"),
                )
                .in_column(key)
            })
        };
        match name.as_str() {
            "osm" => root_seen = true,
            "bounds" => {
                let b = (
                    num("minlat", "bounds")?,
                    num("minlon", "bounds")?,
                    num("maxlat", "bounds")?,
                    num("maxlon", "bounds")?,
                );
                bounds = Some(b);
            }
            "node" => {
                stats.nodes += 1;
                let id = int("id", "node")?;
                let lat = num("lat", "node")?;
                let lon = num("lon", "node")?;
                if !((-90.0..=90.0).contains(&lat) && (-180.0..=180.0).contains(&lon)) {
                    return Err(err_at(
                        pos,
                        LoadErrorKind::Unparsable,
                        format!("node {id}: degrees out of range ({lat}, {lon})"),
                    )
                    .in_column(if (-90.0..=90.0).contains(&lat) {
                        "lon"
                    } else {
                        "lat"
                    }));
                }
                match index.entry(id) {
                    std::collections::hash_map::Entry::Vacant(v) => {
                        v.insert(nodes.len() as u32);
                        nodes.push(RoadNode { id, lat, lon });
                    }
                    std::collections::hash_map::Entry::Occupied(_) => stats.duplicate_nodes += 1,
                }
            }
            "way" => {
                stats.ways += 1;
                let id = int("id", "way")?;
                let w = WayBuild {
                    id,
                    refs: Vec::new(),
                    highway: None,
                    oneway: None,
                    junction: None,
                    maxspeed: None,
                    line: lines.line(pos),
                };
                if empty {
                    ways.push(w);
                } else {
                    current = Some(w);
                }
            }
            "nd" if current.is_some() => {
                let r = int("ref", "nd")?;
                if let Some(w) = current.as_mut() {
                    w.refs.push(r);
                }
            }
            "tag" if current.is_some() => {
                let k = attr("k")?.unwrap_or_default();
                let v = attr("v")?.unwrap_or_default();
                if let Some(w) = current.as_mut() {
                    match k.as_str() {
                        "highway" => w.highway = Some(v),
                        "oneway" => w.oneway = Some(v),
                        "junction" => w.junction = Some(v),
                        "maxspeed" => w.maxspeed = Some(v),
                        _ => {}
                    }
                }
            }
            _ => {}
        }
    }
    if let Some(w) = current.take() {
        ways.push(w);
    }
    if !root_seen {
        return Err(LoadError::new(
            LoadErrorKind::EmptyFile,
            file,
            "no <osm> element: not an OSM XML file",
        )
        .at_line(1));
    }

    // Segments and directed edges.
    let proj = match bounds {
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
    };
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
        let kmh = match w.maxspeed.as_deref().and_then(parse_maxspeed) {
            Some(m) => class_speed_kmh(hw).min(m),
            None => class_speed_kmh(hw),
        };
        let speed = kmh * 1000.0 / 60.0;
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
                    speed_m_per_min: speed,
                    way: wi as u32,
                });
            }
            if bwd {
                all_edges.push(RoadEdge {
                    from: b,
                    to: a,
                    len_m,
                    speed_m_per_min: speed,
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

    // Largest strongly connected component.
    let (comp, ncomp, touched) = scc(nodes.len(), &all_edges);
    stats.graph_nodes = touched.iter().filter(|&&t| t).count() as u64;
    let mut size = vec![0u64; ncomp];
    let mut first = vec![usize::MAX; ncomp];
    for (v, &c) in comp.iter().enumerate() {
        if touched[v] {
            size[c] += 1;
            first[c] = first[c].min(v);
        }
    }
    let untouched = touched.iter().filter(|&&t| !t).count() as u64;
    stats.components = size.iter().filter(|&&s| s > 0).count() as u64 + untouched;
    let best = (0..ncomp)
        .filter(|&c| size[c] > 0)
        .max_by(|&a, &b| size[a].cmp(&size[b]).then(first[b].cmp(&first[a])));
    stats.largest_component_nodes = best.map_or(0, |c| size[c]);
    let in_largest: Vec<bool> = (0..nodes.len())
        .map(|v| touched[v] && Some(comp[v]) == best)
        .collect();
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
    Ok(RoadNetwork {
        nodes,
        edges,
        in_largest,
        bounds,
        stats,
        report,
    })
}

/// Strongly connected components (iterative Tarjan). Returns the component of every node, the
/// number of components and which nodes some edge touches.
fn scc(n: usize, edges: &[RoadEdge]) -> (Vec<usize>, usize, Vec<bool>) {
    let mut start = vec![0usize; n + 1];
    let mut touched = vec![false; n];
    for e in edges {
        start[e.from as usize + 1] += 1;
        touched[e.from as usize] = true;
        touched[e.to as usize] = true;
    }
    for i in 0..n {
        start[i + 1] += start[i];
    }
    let mut adj = vec![0u32; edges.len()];
    let mut fill = start.clone();
    for e in edges {
        adj[fill[e.from as usize]] = e.to;
        fill[e.from as usize] += 1;
    }
    const NONE: usize = usize::MAX;
    let mut idx = vec![NONE; n];
    let mut low = vec![0usize; n];
    let mut on_stack = vec![false; n];
    let mut comp = vec![NONE; n];
    let mut stack: Vec<usize> = Vec::new();
    let mut call: Vec<(usize, usize)> = Vec::new();
    let mut counter = 0;
    let mut ncomp = 0;
    for root in 0..n {
        if idx[root] != NONE {
            continue;
        }
        call.push((root, start[root]));
        idx[root] = counter;
        low[root] = counter;
        counter += 1;
        stack.push(root);
        on_stack[root] = true;
        while let Some(&mut (v, ref mut next)) = call.last_mut() {
            if *next < start[v + 1] {
                let w = adj[*next] as usize;
                *next += 1;
                if idx[w] == NONE {
                    idx[w] = counter;
                    low[w] = counter;
                    counter += 1;
                    stack.push(w);
                    on_stack[w] = true;
                    call.push((w, start[w]));
                } else if on_stack[w] {
                    low[v] = low[v].min(idx[w]);
                }
            } else {
                call.pop();
                if let Some(&(u, _)) = call.last() {
                    low[u] = low[u].min(low[v]);
                }
                if low[v] == idx[v] {
                    while let Some(w) = stack.pop() {
                        on_stack[w] = false;
                        comp[w] = ncomp;
                        if w == v {
                            break;
                        }
                    }
                    ncomp += 1;
                }
            }
        }
    }
    (comp, ncomp, touched)
}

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
        match self.bounds {
            Some((s, w, n, e)) => Equirectangular {
                lat0: (s + n) / 2.0,
                lng0: (w + e) / 2.0,
            },
            None => {
                let k = self.nodes.len().max(1) as f64;
                Equirectangular {
                    lat0: self.nodes.iter().map(|n| n.lat).sum::<f64>() / k,
                    lng0: self.nodes.iter().map(|n| n.lon).sum::<f64>() / k,
                }
            }
        }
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
    /// [`RoadNetwork::road_cells`], gives its class speed to the moves between consecutive cells
    /// in its direction (the fastest edge wins); moves no road makes get
    /// [`OFFROAD_COURIER_KMH`].
    pub fn courier_roads(
        &self,
        grid: &Grid,
        to_metres: &dyn Fn(f64, f64) -> (f64, f64),
    ) -> CourierRoads {
        let xy: Vec<(f64, f64)> = self.nodes.iter().map(|n| to_metres(n.lat, n.lon)).collect();
        let mut speed = vec![[0.0f32; 8]; grid.len()];
        for e in &self.edges {
            let mut prev: Option<CellId> = None;
            edge_cells(grid, xy[e.from as usize], xy[e.to as usize], |c| {
                if let Some(p) = prev.filter(|&p| p != c) {
                    let ((px, py), (x, y)) = (grid.xy(p), grid.xy(c));
                    if let Some(d) = Dir::from_delta(x - px, y - py) {
                        let v = &mut speed[p as usize][d.index()];
                        *v = v.max(e.speed_m_per_min as f32);
                    }
                }
                prev = Some(c);
            });
        }
        CourierRoads::new(speed, (OFFROAD_COURIER_KMH * 1000.0 / 60.0) as f32)
    }

    /// The courier speed (m/min) at which octile travel times match road-graph travel times on
    /// average (see the module doc); `None` when the kept network has too few node pairs.
    pub fn calibrated_courier_speed(&self) -> Option<f64> {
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
        let n = self.nodes.len();
        let mut start = vec![0usize; n + 1];
        for e in &self.edges {
            start[e.from as usize + 1] += 1;
        }
        for i in 0..n {
            start[i + 1] += start[i];
        }
        let mut adj: Vec<(u32, f64)> = vec![(0, 0.0); self.edges.len()];
        let mut fill = start.clone();
        for e in &self.edges {
            adj[fill[e.from as usize]] = (e.to, e.len_m / e.speed_m_per_min);
            fill[e.from as usize] += 1;
        }
        let mut r = ChaCha8Rng::seed_from_u64(0);
        let (mut sum_m, mut sum_min) = (0.0, 0.0);
        let mut dist = vec![f64::INFINITY; n];
        for _ in 0..64 {
            let s = kept[r.random_range(0..kept.len())] as usize;
            dist.iter_mut().for_each(|d| *d = f64::INFINITY);
            dist[s] = 0.0;
            let mut heap = BinaryHeap::new();
            heap.push((Reverse(OrdF(0.0)), s));
            while let Some((Reverse(OrdF(d)), v)) = heap.pop() {
                if d > dist[v] {
                    continue;
                }
                for &(w, c) in &adj[start[v]..start[v + 1]] {
                    let nd = d + c;
                    if nd < dist[w as usize] {
                        dist[w as usize] = nd;
                        heap.push((Reverse(OrdF(nd)), w as usize));
                    }
                }
            }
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
                sum_min += dist[t];
                found += 1;
            }
        }
        (sum_min > 0.0).then_some(sum_m / sum_min)
    }
}

#[derive(PartialEq, Clone, Copy)]
struct OrdF(f64);
impl Eq for OrdF {}
impl PartialOrd for OrdF {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for OrdF {
    fn cmp(&self, o: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&o.0)
    }
}

/// For every cell, the nearest open cell and its octile distance in cells (multi-source
/// Dijkstra over the whole grid); `None` where no open cell exists.
pub fn nearest_open(grid: &Grid, open: &[bool]) -> Vec<Option<(CellId, f64)>> {
    let mut best: Vec<Option<(CellId, f64)>> = vec![None; grid.len()];
    let mut heap = BinaryHeap::new();
    for (c, &o) in open.iter().enumerate().take(grid.len()) {
        if o {
            best[c] = Some((c as CellId, 0.0));
            heap.push((Reverse(OrdF(0.0)), c as CellId, c as CellId));
        }
    }
    while let Some((Reverse(OrdF(d)), c, src)) = heap.pop() {
        if best[c as usize].is_some_and(|(s, bd)| bd < d || (bd == d && s != src)) {
            continue;
        }
        for dir in Dir::ALL {
            let Some(nb) = grid.neighbour(c, dir) else {
                continue;
            };
            let nd = d + dir.len();
            if best[nb as usize].is_none_or(|(_, bd)| nd < bd - 1e-12) {
                best[nb as usize] = Some((src, nd));
                heap.push((Reverse(OrdF(nd)), nb, src));
            }
        }
    }
    best
}

/// Sets the scenario's robot mask to `open` (intersected with any mask it has) and snaps pickups,
/// drop-offs and courier starts to the nearest open cell (see the module doc). Returns the snap
/// report (rows = orders then couriers; file = `roads_file (snapping)`).
pub fn snap_scenario(
    s: &mut Scenario,
    open: &[bool],
    max_snap_m: f64,
    roads_file: &Path,
) -> Result<LoadReport, LoadError> {
    let n = s.grid.len();
    let mut mask: Vec<bool> = (0..n)
        .map(|c| open.get(c).copied().unwrap_or(false))
        .collect();
    if let Some(old) = &s.grid.rv_open {
        for (m, o) in mask.iter_mut().zip(old) {
            *m &= *o;
        }
    }
    if !mask.iter().any(|&o| o) {
        return Err(LoadError::new(
            LoadErrorKind::Config,
            roads_file,
            "no road of the extract's largest component crosses the scenario's box; use an \
             extract that covers the scenario",
        ));
    }
    let near = nearest_open(&s.grid, &mask);
    let mut report = LoadReport {
        file: format!("{} (snapping)", roads_file.display()),
        ..LoadReport::default()
    };
    let max_cells = if max_snap_m.is_finite() {
        max_snap_m / s.grid.cell_m
    } else {
        f64::INFINITY
    };
    let snap = |c: CellId| near.get(c as usize).copied().flatten();
    let mut orders = Vec::with_capacity(s.orders.len());
    for mut o in std::mem::take(&mut s.orders) {
        report.rows_read += 1;
        let (Some((p, dp)), Some((d, dd))) = (snap(o.pickup), snap(o.dropoff)) else {
            report.reject(rules::OFF_ROAD_NETWORK);
            continue;
        };
        if dp > max_cells + 1e-9 || dd > max_cells + 1e-9 {
            report.reject(rules::OFF_ROAD_NETWORK);
            continue;
        }
        if p != o.pickup {
            report.repair(rules::SNAPPED_PICKUP);
            o.pickup = p;
        }
        if d != o.dropoff {
            report.repair(rules::SNAPPED_DROPOFF);
            o.dropoff = d;
        }
        orders.push(o);
    }
    s.orders = orders;
    for c in &mut s.couriers {
        report.rows_read += 1;
        if let Some((p, _)) = snap(c.start) {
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

#[cfg(test)]
mod tests {
    use super::*;
    use urbanhuro_sim::{CourierSpec, Environment, OrderSpec};

    /// A small extract: a two-way square 0-1-2-3 (about 100 m sides near 31.23 N), a one-way spur
    /// 3 -> 4 (a dead end: its own component), a footway-free way, a building way (not a road),
    /// a way with a missing node, and a one-node way.
    fn xml() -> String {
        let d = 0.003; // about 330 m of latitude
        let nodes = [
            (1, 31.23, 121.47),
            (2, 31.23, 121.47 + d),
            (3, 31.23 + d, 121.47 + d),
            (4, 31.23 + d, 121.47),
            (5, 31.23 + 2.0 * d, 121.47),
        ];
        let mut s = String::from("<?xml version='1.0' encoding='utf-8'?>\n<osm version=\"0.6\">\n");
        s +=
            "<bounds minlat=\"31.229\" minlon=\"121.469\" maxlat=\"31.237\" maxlon=\"121.474\"/>\n";
        for (id, lat, lon) in nodes {
            s += &format!("<node id=\"{id}\" lat=\"{lat}\" lon=\"{lon}\"><tag k=\"highway\" v=\"crossing\"/></node>\n");
        }
        s += "<way id=\"10\"><nd ref=\"1\"/><nd ref=\"2\"/><nd ref=\"3\"/><nd ref=\"4\"/><nd ref=\"1\"/><tag k=\"highway\" v=\"residential\"/><tag k=\"oneway\" v=\"no\"/></way>\n";
        s += "<way id=\"11\"><nd ref=\"4\"/><nd ref=\"5\"/><tag k=\"highway\" v=\"primary\"/><tag k=\"oneway\" v=\"yes\"/><tag k=\"maxspeed\" v=\"10\"/></way>\n";
        s += "<way id=\"12\"><nd ref=\"1\"/><nd ref=\"3\"/><tag k=\"building\" v=\"yes\"/></way>\n";
        s += "<way id=\"13\"><nd ref=\"2\"/><nd ref=\"99\"/><nd ref=\"3\"/><nd ref=\"1\"/><tag k=\"highway\" v=\"service\"/></way>\n";
        s += "<way id=\"14\"><nd ref=\"2\"/><tag k=\"highway\" v=\"service\"/></way>\n";
        s += "<way id=\"15\"><nd ref=\"1\"/><nd ref=\"4\"/><tag k=\"highway\" v=\"construction\"/></way>\n";
        s += "</osm>\n";
        s
    }

    /// The extract's projection and a 1 km grid box centred on the square of [`xml`].
    fn square_box(net: &RoadNetwork) -> (Equirectangular, Grid) {
        let proj = net.centre_projection();
        let mut grid = Grid::open(20, 20, 50.0);
        let (cx, cy) = proj.project(31.2315, 121.4715);
        grid.origin_x = cx - 500.0;
        grid.origin_y = cy - 500.0;
        (proj, grid)
    }

    fn load(s: &str) -> Result<RoadNetwork, LoadError> {
        load_osm_bytes(Path::new("r.osm"), s.as_bytes())
    }

    #[test]
    fn graph_components_and_report() {
        let net = load(&xml()).unwrap();
        net.report.check().unwrap();
        let st = &net.stats;
        assert_eq!((st.nodes, st.ways, st.road_ways), (5, 6, 4));
        // Square: 4 segments x 2; spur: 1; way 13: segment 3-1 x 2.
        assert_eq!(st.directed_edges, 11);
        assert_eq!(st.graph_nodes, 5);
        assert_eq!(st.components, 2);
        assert_eq!(st.largest_component_nodes, 4);
        assert_eq!(st.kept_edges, 10);
        let r = &net.report;
        assert_eq!(r.rows_read, 6);
        assert_eq!(r.rejected(rules::NOT_A_ROAD), 2);
        assert_eq!(r.rejected(rules::TOO_FEW_NODES), 1);
        assert_eq!(r.rejected(rules::OUTSIDE_LARGEST_COMPONENT), 1);
        assert_eq!(r.repaired(rules::MISSING_NODE_REFS), 1);
        assert_eq!(r.noted(rules::ONEWAY), 0);
        assert_eq!(r.rows_accepted, 2);
        assert!(!net.in_largest[4]);
        assert_eq!(net.bounds, Some((31.229, 121.469, 31.237, 121.474)));
        let v = net.calibrated_courier_speed().unwrap();
        // Residential at 12 km/h = 200 m/min; detours make the calibrated speed lower, the
        // diagonal 3-1 service way (10 km/h) is slower too.
        assert!(v > 100.0 && v < 260.0, "{v}");
    }

    #[test]
    fn oneway_is_honoured() {
        // A one-way triangle is strongly connected; reversing one side breaks it.
        let base = "<osm><node id=\"1\" lat=\"0\" lon=\"0\"/><node id=\"2\" lat=\"0\" lon=\"0.001\"/><node id=\"3\" lat=\"0.001\" lon=\"0\"/>";
        let ok = format!("{base}<way id=\"1\"><nd ref=\"1\"/><nd ref=\"2\"/><nd ref=\"3\"/><nd ref=\"1\"/><tag k=\"highway\" v=\"primary\"/><tag k=\"oneway\" v=\"yes\"/></way></osm>");
        let net = load(&ok).unwrap();
        assert_eq!(
            (net.stats.directed_edges, net.stats.largest_component_nodes),
            (3, 3)
        );
        let broken = format!("{base}<way id=\"1\"><nd ref=\"1\"/><nd ref=\"2\"/><nd ref=\"3\"/><tag k=\"highway\" v=\"primary\"/><tag k=\"oneway\" v=\"yes\"/></way><way id=\"2\"><nd ref=\"1\"/><nd ref=\"3\"/><tag k=\"highway\" v=\"primary\"/><tag k=\"oneway\" v=\"yes\"/></way></osm>");
        let net = load(&broken).unwrap();
        assert_eq!(net.stats.largest_component_nodes, 1);
        // The same way reversed closes the cycle again.
        let broken = broken.replace("v=\"yes\"/></way></osm>", "v=\"-1\"/></way></osm>");
        assert_eq!(load(&broken).unwrap().stats.largest_component_nodes, 3);
        let broken = broken.replace("v=\"-1\"/></way></osm>", "v=\"yes\"/></way></osm>");
        let net = load(&broken).unwrap();
        assert_eq!(net.stats.largest_component_nodes, 1);
        assert_eq!(net.stats.components, 3);
        // Roundabouts are one-way without a tag.
        let round = format!("{base}<way id=\"1\"><nd ref=\"1\"/><nd ref=\"2\"/><tag k=\"highway\" v=\"primary\"/><tag k=\"junction\" v=\"roundabout\"/></way></osm>");
        assert_eq!(load(&round).unwrap().stats.directed_edges, 1);
    }

    #[test]
    fn cells_and_snapping() {
        let net = load(&xml()).unwrap();
        let (proj, grid) = square_box(&net);
        let rc = net.road_cells(&grid, &|lat, lon| proj.project(lat, lon));
        assert!(rc.count() >= 8, "{}", rc.count());
        assert_eq!(rc.dropped_island_cells, 0);
        let road = (0..grid.len() as u32)
            .find(|&c| rc.open[c as usize])
            .unwrap();
        let far = grid.cell(0, 0).unwrap();
        let near_off = grid.cell(10, 10).unwrap();
        let mut s = Scenario {
            name: "t".into(),
            grid: grid.clone(),
            orders: vec![
                OrderSpec {
                    id: 1,
                    created: 0,
                    pickup: road,
                    dropoff: near_off,
                    deadline: 30,
                    fee: 5.0,
                    ready: 0,
                },
                OrderSpec {
                    id: 2,
                    created: 1,
                    pickup: far,
                    dropoff: road,
                    deadline: 30,
                    fee: 5.0,
                    ready: 1,
                },
            ],
            couriers: vec![CourierSpec {
                id: 1,
                on: 0,
                off: 60,
                start: far,
            }],
            rv_starts: vec![],
            environment: Environment::default(),
            mdrp: None,
        };
        let rep = snap_scenario(&mut s, &rc.open, 150.0, Path::new("r.osm")).unwrap();
        rep.check().unwrap();
        assert_eq!(rep.rows_read, 3);
        assert_eq!(rep.rejected(rules::OFF_ROAD_NETWORK), 1);
        assert_eq!(rep.repaired(rules::SNAPPED_COURIER_START), 1);
        assert_eq!(s.orders.len(), 1);
        assert!(s.grid.rv_accessible(s.orders[0].pickup));
        assert!(s.grid.rv_accessible(s.orders[0].dropoff));
        assert!(s.grid.rv_accessible(s.couriers[0].start));
        s.validate(0).unwrap();
        // A box the roads miss is an error.
        let mut g2 = grid.clone();
        g2.origin_x += 1e6;
        let rc2 = net.road_cells(&g2, &|lat, lon| proj.project(lat, lon));
        assert_eq!(rc2.count(), 0);
        s.grid = g2;
        s.grid.rv_open = None;
        assert!(snap_scenario(&mut s, &rc2.open, 200.0, Path::new("r.osm")).is_err());
    }

    #[test]
    fn structural_faults() {
        let e = load("<osm><node id=\"x\" lat=\"1\" lon=\"2\"/></osm>").unwrap_err();
        assert_eq!(
            (e.kind, e.column.as_deref()),
            (LoadErrorKind::Unparsable, Some("id"))
        );
        let e = load("<osm>\n<node id=\"1\" lat=\"100\" lon=\"2\"/></osm>").unwrap_err();
        assert_eq!(e.line, Some(2));
        let e = load("<osm><way id=\"1\"><nd ref=\"a\"/></way></osm>").unwrap_err();
        assert_eq!(e.column.as_deref(), Some("ref"));
        assert!(load("<osm><node id=\"1\" lat=\"1\" lon=\"2\"></way></osm>").is_err());
        assert_eq!(load("").unwrap_err().kind, LoadErrorKind::EmptyFile);
        assert_eq!(
            load_osm_bytes(Path::new("r.osm"), b"<osm>\xff</osm>")
                .unwrap_err()
                .kind,
            LoadErrorKind::InvalidUtf8
        );
        let net = load("<osm></osm>").unwrap();
        assert_eq!(net.stats.components, 0);
        assert_eq!(net.calibrated_courier_speed(), None);
    }

    #[test]
    fn random_bytes_never_panic() {
        let base = xml();
        let bytes = base.as_bytes();
        let mut x: u64 = 0xdead_beef_cafe_f00d;
        for i in 0..400 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let cut = (x as usize) % bytes.len();
            let mut b = bytes[..cut].to_vec();
            b.extend_from_slice(&bytes[(cut + i % 7).min(bytes.len())..]);
            if let Ok(net) = load_osm_bytes(Path::new("r.osm"), &b) {
                net.report.check().unwrap();
                let _ = net.calibrated_courier_speed();
            }
        }
    }

    #[test]
    fn maxspeed_caps_class_speed() {
        assert_eq!(parse_maxspeed("30"), Some(30.0));
        assert!((parse_maxspeed("10 mph").unwrap() - 16.09344).abs() < 1e-9);
        assert_eq!(parse_maxspeed("signals"), None);
        // Below 1 km/h is no speed limit: honouring it would make the calibrated courier speed
        // vanish (1e-300 km/h gave 1e-298 m/min).
        for v in ["0", "0.5", "1e-300", "0.5 mph", "-5", "inf", "NaN"] {
            assert_eq!(parse_maxspeed(v), None, "{v}");
        }
        assert_eq!(parse_maxspeed("1"), Some(1.0));
        assert_eq!(class_speed_kmh("primary_link"), 18.0);
        let net = load(&xml()).unwrap();
        // The spur (primary capped at 10 km/h) is dropped; kept edges are 12 and 10 km/h.
        assert!(net.edges.iter().all(|e| e.speed_m_per_min <= 200.0 + 1e-9));
    }

    #[test]
    fn courier_roads_follow_edges_and_their_direction() {
        let net = load(&xml()).unwrap();
        let (proj, mut grid) = square_box(&net);
        let to_m = |lat, lon| proj.project(lat, lon);
        let roads = net.courier_roads(&grid, &to_m);
        let residential = (class_speed_kmh("residential") * 1000.0 / 60.0) as f32;
        assert!(roads.road_moves() >= 8, "{}", roads.road_moves());
        assert_eq!(roads.max_m_per_min, residential);
        assert!(
            (f64::from(roads.offroad_m_per_min) - OFFROAD_COURIER_KMH * 1000.0 / 60.0).abs() < 1e-3
        );
        // Every kept edge of this network is two-way: each road move has its reverse.
        for c in 0..grid.len() as CellId {
            for d in Dir::ALL {
                if roads.speed[c as usize][d.index()] > 0.0 {
                    let n = grid.neighbour(c, d).unwrap();
                    let back = Dir::from_delta(-d.delta().0, -d.delta().1).unwrap();
                    assert!(roads.speed[n as usize][back.index()] > 0.0);
                }
            }
        }
        // Along the south side (nodes 1 -> 2, residential) the route costs its road minutes.
        grid.courier_roads = Some(roads);
        let cell = |n: usize| {
            let (x, y) = to_m(net.nodes[n].lat, net.nodes[n].lon);
            grid.cell_of_point(x, y).unwrap()
        };
        let (a, b) = (cell(0), cell(1));
        let p = grid.courier_path(a, b, 300.0).unwrap();
        let road_cost = grid.octile(a, b) * 300.0 / f64::from(residential);
        assert!(
            (p.cost - road_cost).abs() < 1e-6,
            "{} vs {road_cost}",
            p.cost
        );
    }

    #[test]
    fn one_way_edge_gives_one_way_moves() {
        let grid = Grid::open(10, 1, 50.0);
        let net = RoadNetwork {
            nodes: vec![
                RoadNode {
                    id: 1,
                    lat: 0.0,
                    lon: 0.0,
                },
                RoadNode {
                    id: 2,
                    lat: 0.0,
                    lon: 1.0,
                },
            ],
            edges: vec![RoadEdge {
                from: 0,
                to: 1,
                len_m: 400.0,
                speed_m_per_min: 250.0,
                way: 0,
            }],
            in_largest: vec![true, true],
            bounds: None,
            stats: NetworkStats::default(),
            report: LoadReport::new("t.osm"),
        };
        // Node 1 at x = 25 m, node 2 at x = 475 m (cells 0 and 9).
        let roads = net.courier_roads(&grid, &|_, lon| (25.0 + 450.0 * lon, 25.0));
        for c in 0..9usize {
            assert_eq!(roads.speed[c][Dir::E.index()], 250.0, "cell {c}");
            assert_eq!(roads.speed[c + 1][Dir::W.index()], 0.0, "cell {c}");
        }
        assert_eq!(roads.road_moves(), 9);
    }
}
