use super::*;
use urbanhuro_sim::{CellId, CourierSpec, Dir, Environment, Grid, OrderSpec, Scenario};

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
    s += "<bounds minlat=\"31.229\" minlon=\"121.469\" maxlat=\"31.237\" maxlon=\"121.474\"/>\n";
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
    let v = net.calibrated_courier_speed(300.0).unwrap();
    // Detours make the open-grid equivalent slower than the speed on the roads.
    assert!(v > 150.0 && v <= 300.0, "{v}");
    assert_eq!(net.calibrated_courier_speed(150.0), Some(v / 2.0));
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
    let rep = snap_scenario(&mut s, &rc.open, None, 150.0, Path::new("r.osm"), None).unwrap();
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
    assert!(snap_scenario(&mut s, &rc2.open, None, 200.0, Path::new("r.osm"), None).is_err());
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
    assert_eq!(net.calibrated_courier_speed(300.0), None);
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
            let _ = net.calibrated_courier_speed(300.0);
        }
    }
}

#[test]
fn courier_roads_follow_edges_and_their_direction() {
    let net = load(&xml()).unwrap();
    let (proj, mut grid) = square_box(&net);
    let to_m = |lat, lon| proj.project(lat, lon);
    // Every road at the one courier speed (the residential ways, the service way and the
    // spur's `maxspeed` tag alike).
    let riding = 280.0f32;
    let roads = net.courier_roads(&grid, &to_m, f64::from(riding));
    assert!(roads.road_moves() >= 8, "{}", roads.road_moves());
    assert_eq!(roads.max_m_per_min, riding);
    assert!(roads
        .speed
        .iter()
        .flatten()
        .all(|&v| v == 0.0 || v == riding));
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
    // Along the south side (nodes 1 -> 2) the route costs its road minutes.
    grid.courier_roads = Some(roads);
    let cell = |n: usize| {
        let (x, y) = to_m(net.nodes[n].lat, net.nodes[n].lon);
        grid.cell_of_point(x, y).unwrap()
    };
    let (a, b) = (cell(0), cell(1));
    let p = grid.courier_path(a, b, 300.0).unwrap();
    let road_cost = grid.octile(a, b) * 300.0 / f64::from(riding);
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
            way: 0,
        }],
        in_largest: vec![true, true],
        bounds: None,
        stats: NetworkStats::default(),
        report: LoadReport::new("t.osm"),
    };
    // Node 1 at x = 25 m, node 2 at x = 475 m (cells 0 and 9).
    let roads = net.courier_roads(&grid, &|_, lon| (25.0 + 450.0 * lon, 25.0), 250.0);
    for c in 0..9usize {
        assert_eq!(roads.speed[c][Dir::E.index()], 250.0, "cell {c}");
        assert_eq!(roads.speed[c + 1][Dir::W.index()], 0.0, "cell {c}");
    }
    assert_eq!(roads.road_moves(), 9);
}

#[test]
fn pbf_is_told_from_xml_by_content() {
    assert!(!pbf::looks_like_pbf(xml().as_bytes()));
    assert!(!pbf::looks_like_pbf(b""));
    let mut head = vec![0, 0, 0, 13, 0x0a, 9];
    head.extend_from_slice(b"OSMHeader");
    assert!(pbf::looks_like_pbf(&head));
    // A PBF-looking header with nothing after it is a typed error, not a panic.
    let e = load_osm_bytes(Path::new("x.osm.pbf"), &head).unwrap_err();
    assert_eq!(e.kind, LoadErrorKind::Unparsable);
}

/// `nearest_open` is the brute-force nearest open cell by octile distance (ties: the lower
/// index) within the limit, on random masks.
#[test]
fn nearest_open_is_the_nearest_by_octile_distance() {
    use rand::{Rng, SeedableRng};
    let mut r = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    for _ in 0..200 {
        let g = urbanhuro_sim::Grid::open(r.random_range(1..12), r.random_range(1..12), 50.0);
        let share = [0.0, 0.05, 0.3][r.random_range(0..3)];
        let open: Vec<bool> = (0..g.len()).map(|_| r.random_bool(share)).collect();
        let max = [1.5, 4.0, f64::INFINITY][r.random_range(0..3)];
        for c in 0..g.len() as urbanhuro_sim::CellId {
            let want = (0..g.len() as urbanhuro_sim::CellId)
                .filter(|&o| open[o as usize] && g.octile(c, o) <= max)
                .map(|o| (g.octile(c, o), o))
                .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)))
                .map(|(d, o)| (o, d));
            assert_eq!(super::nearest_open(&g, &open, c, max), want);
        }
    }
}
