//! Loaders on the real files of `shared/data` (beside the repository: `../shared/data` from the
//! workspace root). Each test skips with a message when the folder is absent (a machine without
//! the data) and fails when it is absent in CI (`CI` set), where the data is always present.

use std::path::{Path, PathBuf};
use urbanhuro_data::{eleme, mdrplib, osm, weather};

fn data_dir() -> Option<PathBuf> {
    let d = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data")).to_path_buf();
    if d.is_dir() {
        return Some(d);
    }
    assert!(
        std::env::var_os("CI").is_none(),
        "shared/data is missing at {} in CI",
        d.display()
    );
    eprintln!(
        "SKIPPED: {} is absent (no real data on this machine)",
        d.display()
    );
    None
}

#[test]
fn every_mdrplib_instance_loads_every_order_and_courier() {
    let Some(d) = data_dir() else { return };
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(d.join("mdrplib/instances"))
        .expect("instances folder")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.is_dir())
        .collect();
    dirs.sort();
    assert_eq!(dirs.len(), 120);
    for dir in dirs {
        let l = mdrplib::load_mdrplib(&dir, &mdrplib::MdrpOptions::default())
            .unwrap_or_else(|e| panic!("{e}"));
        let lines = |f: &str| {
            std::fs::read_to_string(dir.join(f))
                .unwrap()
                .lines()
                .skip(1)
                .filter(|l| !l.trim().is_empty())
                .count() as u64
        };
        for r in l.reports() {
            r.check().unwrap();
            assert_eq!(r.rejected_total(), 0, "{}: {r}", dir.display());
        }
        assert_eq!(
            l.loaded.orders.len() as u64,
            lines("orders.txt"),
            "{}",
            dir.display()
        );
        assert_eq!(
            l.loaded.couriers.as_ref().unwrap().len() as u64,
            lines("couriers.txt")
        );
        assert!(
            l.characteristics_mismatches.is_empty(),
            "{:?}",
            l.characteristics_mismatches
        );
        let s = l.loaded.clone().into_scenario("t");
        s.validate(0).unwrap();
        let speed = l.parameters.meters_per_minute;
        assert!([314.0, 320.0, 419.0, 427.0].contains(&speed), "{speed}");
    }
}

#[test]
fn osm_extract_counts_match_the_readme() {
    let Some(d) = data_dir() else { return };
    let net = osm::load_osm(&d.join("roads/shanghai_central.osm")).unwrap();
    net.report.check().unwrap();
    let st = &net.stats;
    assert_eq!(st.nodes, 2958);
    assert_eq!(st.ways, 796);
    assert_eq!(st.directed_edges, 3387, "{st:?}");
    assert_eq!(st.components, 1300, "{st:?}");
    assert_eq!(st.largest_component_nodes, 1505, "{st:?}");
    println!("{st:?}\n{}", net.report);
    // The extract's shortest road paths are about twice the straight line (one-way streets).
    let v = net.calibrated_courier_speed(300.0).unwrap();
    assert!(v > 100.0 && v <= 300.0, "{v}");
}

#[test]
fn eleme_sample_loads_with_every_fault_counted() {
    let Some(d) = data_dir() else { return };
    let l = eleme::load_eleme(
        &d.join("eleme-format-sample/orders.csv"),
        &eleme::ElemeOptions::default(),
    )
    .unwrap();
    let r = &l.orders_report;
    r.check().unwrap();
    println!("{r}");
    assert_eq!(r.rows_read, 601);
    for rule in [
        eleme::rules::DUPLICATE_ROW,
        eleme::rules::CLAMPED_COORDINATE,
        eleme::rules::FAR_OUTLIER,
    ] {
        assert!(r.rejected(rule) >= 1, "{rule}: {r}");
    }
    for rule in [
        eleme::rules::FEE_OUTLIER,
        eleme::rules::PROMISED_TOO_SHORT,
        eleme::rules::PROMISED_TOO_LONG,
        eleme::rules::UNSORTED_TIMES,
    ] {
        assert!(r.repaired(rule) >= 1, "{rule}: {r}");
    }
    assert!(r.noted(eleme::rules::PICKUP_EQUALS_DROPOFF) >= 1, "{r}");
    l.into_scenario("t").validate(0).unwrap();
}

#[test]
fn weather_file_covers_every_hour() {
    let Some(d) = data_dir() else { return };
    let date = weather::parse_date("2013-07-08").unwrap();
    let (w, r) = weather::load_weather(
        &d.join("weather/shanghai_hourly_2010_2015.csv"),
        date,
        2,
        &weather::WeatherOptions::default(),
    )
    .unwrap();
    r.check().unwrap();
    assert_eq!(r.rows_read, 52_584);
    assert_eq!(r.rows_accepted, 48);
    assert_eq!(w.hours.len(), 48);
    assert_eq!(w.missing_hours, 0);
    assert_eq!(r.rejected(weather::rules::NOT_IN_WINDOW), 52_584 - 48);
}

/// The shared XML extract converted to PBF by `osmium` (Debian's osmium-tool, which `.ci/run`
/// installs) loads to the same graph, streamed from disk or from bytes, and damaged copies of
/// the PBF give errors or graphs, never a panic.
#[test]
fn osm_pbf_of_the_extract_loads_to_the_same_graph() {
    let Some(d) = data_dir() else { return };
    let xml = d.join("roads/shanghai_central.osm");
    let tmp = tempfile::tempdir().unwrap();
    let pbf = tmp.path().join("shanghai_central.osm.pbf");
    let made = std::process::Command::new("osmium")
        .arg("cat")
        .arg(&xml)
        .arg("-o")
        .arg(&pbf)
        .arg("--overwrite")
        .status();
    if !made.is_ok_and(|s| s.success()) {
        assert!(
            std::env::var_os("CI").is_none()
                && std::env::var_os("URBANHURO_REQUIRE_TOOLS").is_none(),
            "osmium (osmium-tool) is missing in CI (URBANHURO_REQUIRE_TOOLS is set)"
        );
        eprintln!("SKIPPED: osmium (Debian's osmium-tool) is not installed");
        return;
    }
    let t = std::time::Instant::now();
    let a = osm::load_osm(&xml).unwrap();
    let xml_s = t.elapsed().as_secs_f64();
    let t = std::time::Instant::now();
    let b = osm::load_osm(&pbf).unwrap();
    let pbf_s = t.elapsed().as_secs_f64();
    println!(
        "load: XML {:.1} ms ({} bytes), PBF {:.1} ms ({} bytes)",
        xml_s * 1e3,
        std::fs::metadata(&xml).unwrap().len(),
        pbf_s * 1e3,
        std::fs::metadata(&pbf).unwrap().len()
    );
    assert_eq!(a.nodes, b.nodes);
    assert_eq!(a.edges, b.edges);
    assert_eq!(a.in_largest, b.in_largest);
    assert_eq!(a.bounds, b.bounds);
    assert_eq!(a.stats, b.stats);
    assert_eq!(a.report.rules, b.report.rules);
    assert_eq!(
        (a.report.rows_read, a.report.rows_accepted),
        (b.report.rows_read, b.report.rows_accepted)
    );
    b.report.check().unwrap();
    assert_eq!(
        a.calibrated_courier_speed(300.0).map(f64::to_bits),
        b.calibrated_courier_speed(300.0).map(f64::to_bits)
    );
    let bytes = std::fs::read(&pbf).unwrap();
    assert_eq!(osm::load_osm_bytes(&pbf, &bytes).unwrap(), b);
    for cut in (0..bytes.len()).step_by(331) {
        if let Ok(n) = osm::load_osm_bytes(&pbf, &bytes[..cut]) {
            n.report.check().unwrap();
        }
    }
    let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
    let mut next = || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        x
    };
    for _ in 0..300 {
        let mut m = bytes.clone();
        for _ in 0..1 + next() % 8 {
            let i = (next() % m.len() as u64) as usize;
            m[i] = next() as u8;
        }
        if let Ok(n) = osm::load_osm_bytes(&pbf, &m) {
            n.report.check().unwrap();
        }
    }
}

/// The shared road extract, its projection and a 50 m grid over its box with `margin_m` more on
/// every side; `None` without the shared data.
fn extract_grid(
    margin_m: f64,
) -> Option<(
    osm::RoadNetwork,
    urbanhuro_data::place::Equirectangular,
    urbanhuro_sim::Grid,
)> {
    let d = data_dir()?;
    let net = osm::load_osm(&d.join("roads/shanghai_central.osm")).unwrap();
    let proj = net.centre_projection();
    let (s, w, n, e) = net.bounds.unwrap();
    let ((x0, y0), (x1, y1)) = (proj.project(s, w), proj.project(n, e));
    let mut grid =
        urbanhuro_sim::Grid::covering(x1 - x0 + 2.0 * margin_m, y1 - y0 + 2.0 * margin_m, 50.0);
    grid.origin_x = x0 - margin_m;
    grid.origin_y = y0 - margin_m;
    Some((net, proj, grid))
}

/// The courier A* (`Grid::courier_path`) over the shared extract's road move speeds finds the
/// fastest travel time, checked against petgraph's Dijkstra on the same cell-move graph for
/// random cell pairs (the reference any faster router must match).
#[test]
fn courier_astar_matches_dijkstra_on_the_extract() {
    use rand::{Rng, SeedableRng};
    use urbanhuro_sim::CellId;
    let Some((net, proj, mut grid)) = extract_grid(0.0) else {
        return;
    };
    let roads = net.courier_roads(&grid, &|lat, lon| proj.project(lat, lon), 300.0);
    let reference = 250.0;
    let reference_graph = osm::CourierMoveGraph::new(&grid, &roads, reference);
    grid.courier_roads = Some(roads);
    let mut r = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    for _ in 0..300 {
        let a = r.random_range(0..grid.len() as CellId);
        let b = r.random_range(0..grid.len() as CellId);
        let path = grid.courier_path(a, b, reference).unwrap();
        let dist = reference_graph.cost(a, b).unwrap();
        assert!(
            (path.cost - dist).abs() <= 1e-9 * dist.max(1.0),
            "{a} -> {b}: A* {} vs Dijkstra {dist}",
            path.cost
        );
        // The moves lead from a to b.
        let end = path
            .moves
            .iter()
            .fold(a, |c, &m| grid.neighbour(c, m).unwrap());
        assert_eq!(end, b);
    }
}

/// The route tables (`urbanhuro_sim::RouteTable`) on the shared extract inside a wider open grid
/// (the partial-extract case of `outside = "open_grid"`): courier costs equal petgraph's
/// Dijkstra on the same cell-move graph and the A* without the table, robot path lengths the
/// robot A*, for random cell pairs, and every path's moves lead from one cell to the other.
#[test]
fn route_tables_match_dijkstra_on_the_extract_in_a_wider_grid() {
    use rand::{Rng, SeedableRng};
    use urbanhuro_sim::{CellId, Grid};
    // 1.5 km of open grid on every side of the extract.
    let Some((net, proj, mut grid)) = extract_grid(1500.0) else {
        return;
    };
    let to_metres = |lat, lon| proj.project(lat, lon);
    let outside = net.cells_outside(&grid, &to_metres);
    let mut open = net.road_cells(&grid, &to_metres).open;
    for (o, &out) in open.iter_mut().zip(&outside) {
        *o |= out;
    }
    grid.rv_open = Some(open);
    let roads = osm::open_outside(
        net.courier_roads(&grid, &to_metres, 300.0),
        &grid,
        &outside,
        240.0,
    );
    let reference = 250.0;
    let reference_graph = osm::CourierMoveGraph::new(&grid, &roads, reference);
    let tabled = roads
        .clone()
        .with_table(&grid, urbanhuro_sim::route_table::MAX_CORE_CELLS);
    let table = tabled
        .table
        .clone()
        .expect("a uniform outside and a small core");
    assert!(table.core_cells() < grid.len() / 2);
    let mut plain = grid.clone();
    plain.courier_roads = Some(roads);
    grid.courier_roads = Some(tabled);
    grid.build_rv_table(urbanhuro_sim::route_table::MAX_CORE_CELLS);
    assert!(grid.rv_table.is_some());
    let mut r = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let follow = |grid: &Grid, a: CellId, moves: &[urbanhuro_sim::Dir]| {
        moves.iter().fold(a, |c, &m| grid.neighbour(c, m).unwrap())
    };
    for _ in 0..300 {
        let a = r.random_range(0..grid.len() as CellId);
        let b = r.random_range(0..grid.len() as CellId);
        let path = grid.courier_path(a, b, reference).unwrap();
        let dist = reference_graph.cost(a, b).unwrap();
        let astar = plain.courier_path(a, b, reference).unwrap().cost;
        for (name, v) in [("Dijkstra", dist), ("A*", astar)] {
            assert!(
                (path.cost - v).abs() <= 1e-9 * v.max(1.0),
                "{a} -> {b}: table {} vs {name} {v}",
                path.cost
            );
        }
        assert_eq!(follow(&grid, a, &path.moves), b);
        let (rt, ra) = (grid.rv_path_len(a, b), plain.rv_path_len(a, b));
        match (rt, ra) {
            (Some(t), Some(s)) => assert!((t - s).abs() <= 1e-9 * s.max(1.0), "{a} -> {b}"),
            (t, s) => assert_eq!(t.is_some(), s.is_some(), "{a} -> {b}"),
        }
        if let Some(dir) = grid.rv_next_step(a, b) {
            assert!(grid.rv_accessible(grid.neighbour(a, dir).unwrap()));
        }
    }
}
