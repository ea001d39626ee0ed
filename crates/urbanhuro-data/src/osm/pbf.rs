//! The reading stage of the OSM loader (paper Sec. III-A; model-spec section 2) for OSM PBF
//! (`.osm.pbf`), by the `osmpbf` crate: the same nodes, ways and tags as the XML reader, streamed
//! blob by blob from any reader (a city extract is never held whole in memory; `osmpbf` bounds each
//! blob at 32 MiB).
//!
//! Coordinates are taken as integer nanodegrees divided by 10^9, which gives the double nearest
//! the decimal an XML file of the same data writes (up to 9 decimals), so an extract loads to the
//! same graph from either format. The header's bounding box, when present, is the XML
//! `<bounds>`. PBF has no lines: in the report, a way's "line" is its 1-based position among the
//! file's ways, and errors name the element's id.

use super::xml::{add_node, Extract, WayBuild};
use super::{NetworkStats, RoadNode};
use crate::report::{LoadError, LoadErrorKind};
use osmpbf::{BlobDecode, BlobReader, Element};
use std::collections::HashMap;
use std::io::Read;
use std::path::Path;

/// Whether `head` (the first bytes of a file) starts an OSM PBF file: a 4-byte big-endian header
/// length, then a `BlobHeader` whose type is `OSMHeader`.
pub(super) fn looks_like_pbf(head: &[u8]) -> bool {
    // Field 1 (`type`, a string: tag 0x0a) of length 9.
    head.len() >= 15 && head[4] == 0x0a && head[5] == 9 && &head[6..15] == b"OSMHeader"
}

/// Features a reader must implement, of which this one implements these.
const KNOWN_FEATURES: &[&str] = &["OsmSchema-V0.6", "DenseNodes", "HistoricalInformation"];

/// Nanodegrees to degrees (correctly rounded, see the module doc).
fn degrees(nano: i64) -> f64 {
    nano as f64 / 1e9
}

/// Reads the nodes, the ways (with the tags the loader uses) and the header's bounds.
pub(super) fn read_extract(file: &Path, reader: impl Read + Send) -> Result<Extract, LoadError> {
    let bad = |m: String| LoadError::new(LoadErrorKind::Unparsable, file, m);
    let mut nodes: Vec<RoadNode> = Vec::new();
    let mut index: HashMap<i64, u32> = HashMap::new();
    let mut ways: Vec<WayBuild> = Vec::new();
    let mut bounds = None;
    let mut stats = NetworkStats::default();
    let mut header_seen = false;
    for blob in BlobReader::new(reader) {
        let blob = blob.map_err(|e| bad(format!("not a valid OSM PBF file: {e}")))?;
        match blob
            .decode()
            .map_err(|e| bad(format!("not a valid OSM PBF file: {e}")))?
        {
            BlobDecode::OsmHeader(h) => {
                header_seen = true;
                if let Some(f) = h
                    .required_features()
                    .iter()
                    .find(|f| !KNOWN_FEATURES.contains(&f.as_str()))
                {
                    return Err(bad(format!(
                        "the file requires the PBF feature `{f}`, which this reader does not \
                         implement"
                    )));
                }
                // Back to nanodegrees (the crate multiplies by 1e-9), then correctly rounded.
                bounds = h.bbox().map(|b| {
                    let d = |v: f64| degrees((v * 1e9).round() as i64);
                    let (s, n) = (d(b.top).min(d(b.bottom)), d(b.top).max(d(b.bottom)));
                    (s, d(b.left), n, d(b.right))
                });
            }
            BlobDecode::OsmData(block) => {
                if !header_seen {
                    return Err(bad(
                        "data before the OSMHeader block: not an OSM PBF file".into()
                    ));
                }
                for el in block.elements() {
                    let node = match el {
                        Element::Node(n) => Some((n.id(), n.nano_lat(), n.nano_lon())),
                        Element::DenseNode(n) => Some((n.id(), n.nano_lat(), n.nano_lon())),
                        Element::Way(w) => {
                            stats.ways += 1;
                            ways.push(way(file, &w, stats.ways)?);
                            None
                        }
                        Element::Relation(_) => None,
                    };
                    if let Some((id, lat, lon)) = node {
                        stats.nodes += 1;
                        let (lat, lon) = (degrees(lat), degrees(lon));
                        add_node(
                            &mut nodes,
                            &mut index,
                            &mut stats,
                            RoadNode { id, lat, lon },
                            bad,
                        )?;
                    }
                }
            }
            BlobDecode::Unknown(_) => {}
        }
    }
    if !header_seen {
        return Err(LoadError::new(
            LoadErrorKind::EmptyFile,
            file,
            "no OSMHeader block: not an OSM PBF file",
        ));
    }
    Ok(Extract {
        nodes,
        index,
        ways,
        bounds,
        stats,
    })
}

/// A way's refs and the tags the loader uses; `ordinal` stands in for its line.
fn way(file: &Path, w: &osmpbf::Way<'_>, ordinal: u64) -> Result<WayBuild, LoadError> {
    let table = w.raw_stringtable();
    let text = |i: u32| -> Result<&str, LoadError> {
        let bytes = table.get(i as usize).ok_or_else(|| {
            LoadError::new(
                LoadErrorKind::Unparsable,
                file,
                format!(
                    "way {}: a tag names string {i}, past the block's string table",
                    w.id()
                ),
            )
        })?;
        std::str::from_utf8(bytes).map_err(|_| {
            LoadError::new(
                LoadErrorKind::InvalidUtf8,
                file,
                format!("way {}: a tag is not valid UTF-8", w.id()),
            )
        })
    };
    let mut b = WayBuild {
        id: w.id(),
        refs: w.refs().collect(),
        highway: None,
        oneway: None,
        junction: None,
        line: ordinal,
    };
    for (k, v) in w.raw_tags() {
        let slot = match text(k)? {
            "highway" => &mut b.highway,
            "oneway" => &mut b.oneway,
            "junction" => &mut b.junction,
            _ => continue,
        };
        *slot = Some(text(v)?.to_string());
    }
    Ok(b)
}
