//! The reading stage of the OSM loader (paper Sec. III-A; model-spec section 2) for OSM XML 0.6:
//! elements to nodes and ways, with errors that name the file, line and attribute (see the parent
//! module's doc for the format).

use super::{NetworkStats, RoadNode};
use crate::report::{LoadError, LoadErrorKind};
use quick_xml::events::{BytesStart, Event};
use std::collections::HashMap;
use std::path::Path;

/// What the file holds, before any per-way rule.
pub(super) struct Extract {
    /// Every node, first occurrence of an id kept.
    pub(super) nodes: Vec<RoadNode>,
    /// Node index by OSM id.
    pub(super) index: HashMap<i64, u32>,
    /// Every `<way>`, in file order.
    pub(super) ways: Vec<WayBuild>,
    /// `<bounds>` as (south, west, north, east).
    pub(super) bounds: Option<(f64, f64, f64, f64)>,
    /// Node and way counts so far.
    pub(super) stats: NetworkStats,
}

/// Line numbers of increasing byte positions, counted incrementally.
struct LineCounter<'a> {
    text: &'a [u8],
    pos: usize,
    pub(super) line: u64,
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

/// Adds a node unless its id was read before (the first is kept; counted as a duplicate). A node
/// with degrees out of range is an error, made by `error` from the message and given the
/// attribute at fault as its column.
pub(super) fn add_node(
    nodes: &mut Vec<RoadNode>,
    index: &mut HashMap<i64, u32>,
    stats: &mut NetworkStats,
    node: RoadNode,
    error: impl FnOnce(String) -> LoadError,
) -> Result<(), LoadError> {
    let RoadNode { id, lat, lon } = node;
    let lat_ok = (-90.0..=90.0).contains(&lat);
    if !(lat_ok && (-180.0..=180.0).contains(&lon)) {
        let column = if lat_ok { "lon" } else { "lat" };
        return Err(
            error(format!("node {id}: degrees out of range ({lat}, {lon})")).in_column(column),
        );
    }
    match index.entry(id) {
        std::collections::hash_map::Entry::Vacant(v) => {
            v.insert(nodes.len() as u32);
            nodes.push(node);
        }
        std::collections::hash_map::Entry::Occupied(_) => stats.duplicate_nodes += 1,
    }
    Ok(())
}

/// A `<way>` as read: its refs and the tags the loader uses.
pub(super) struct WayBuild {
    pub(super) id: i64,
    pub(super) refs: Vec<i64>,
    pub(super) highway: Option<String>,
    pub(super) oneway: Option<String>,
    pub(super) junction: Option<String>,
    pub(super) line: u64,
}

/// The value of attribute `key` of `e`, if it has one; `bad` makes the error of a malformed
/// attribute.
fn attr_value(
    e: &BytesStart,
    key: &str,
    bad: &dyn Fn(String) -> LoadError,
) -> Result<Option<String>, LoadError> {
    for a in e.attributes() {
        let a = a.map_err(|x| bad(format!("bad attribute: {x}")))?;
        if a.key.as_ref() == key {
            let v = a
                .normalized_value(quick_xml::XmlVersion::Implicit1_0)
                .map_err(|x| bad(format!("bad attribute value: {x}")))?;
            return Ok(Some(v.into_owned()));
        }
    }
    Ok(None)
}

/// The value of attribute `key` of the `<what>` element `e` parsed as a `T` that `ok` accepts;
/// else an error naming the attribute (`kind`: "a numeric", "an integer").
fn parsed_attr<T: std::str::FromStr>(
    e: &BytesStart,
    key: &str,
    what: &str,
    kind: &str,
    ok: impl Fn(&T) -> bool,
    bad: &dyn Fn(String) -> LoadError,
) -> Result<T, LoadError> {
    let v = attr_value(e, key, bad)?.unwrap_or_default();
    v.trim()
        .parse::<T>()
        .ok()
        .filter(|x| ok(x))
        .ok_or_else(|| bad(format!("<{what}> needs {kind} `{key}`, got {v:?}")).in_column(key))
}

/// `data` as text without a leading byte-order mark (not markup), or the error naming the line
/// of the first byte that is not UTF-8.
fn utf8_text<'a>(file: &Path, data: &'a [u8]) -> Result<&'a str, LoadError> {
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
    Ok(text.strip_prefix('\u{feff}').unwrap_or(text))
}

/// Reads the nodes, the ways (with the tags the loader uses) and the bounds of an OSM XML file.
pub(super) fn read_extract(file: &Path, data: &[u8]) -> Result<Extract, LoadError> {
    let text = utf8_text(file, data)?;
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
        let bad = |m: String| err_at(pos, LoadErrorKind::Unparsable, m);
        let attr = |key: &str| attr_value(&e, key, &bad);
        let num = |key: &str, what: &str| {
            parsed_attr(&e, key, what, "a numeric", |x: &f64| x.is_finite(), &bad)
        };
        let int =
            |key: &str, what: &str| parsed_attr(&e, key, what, "an integer", |_: &i64| true, &bad);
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
                add_node(
                    &mut nodes,
                    &mut index,
                    &mut stats,
                    RoadNode { id, lat, lon },
                    |m| err_at(pos, LoadErrorKind::Unparsable, m),
                )?;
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
    Ok(Extract {
        nodes,
        index,
        ways,
        bounds,
        stats,
    })
}
