//! Hostile inputs for every loader of this crate (RELIABILITY.md, "Hostile inputs"): proptest byte
//! fuzzing (arbitrary bytes and mutated valid files: byte flips, truncation, duplicated, deleted
//! and swapped lines, inserted garbage) and one table of edge cases per loader.
//!
//! Properties checked on every fuzzed input:
//! * no panic;
//! * an error is a [`LoadError`] naming the file it is about (and, for a fault on a line or in a
//!   column, that line, within the input, and that column);
//! * a success accounts for every row (`rows_read = accepted + rejected`), counts repairs and
//!   notes of accepted rows only, and gives a scenario that validates;
//! * the load holds at most [`support::HEAP_LIMIT`] bytes of heap at once.
//!
//! Run: `cargo test --release -p urbanhuro-data --test hostile`.

mod support;

use proptest::prelude::*;
use std::collections::BTreeMap;
use std::path::Path;
use support::{hostile, line_count, peak_heap, PeakAlloc, HEAP_LIMIT};
use urbanhuro_data::csv_orders::{
    load_orders_csv_bytes, BoxSpec, CsvOrdersOptions, LoadedOrders, MAX_MINUTE,
};
use urbanhuro_data::eleme::{load_eleme_bytes, ElemeOptions};
use urbanhuro_data::mdrplib::{load_mdrplib, LoadedMdrp, MdrpOptions};
use urbanhuro_data::osm::{load_osm_bytes, snap_scenario, RoadNetwork};
use urbanhuro_data::report::{LoadError, LoadErrorKind as K, LoadReport, RuleKind};
use urbanhuro_data::weather::{load_weather_bytes, parse_date, WeatherOptions, WeatherSeries};
use urbanhuro_sim::Grid;

#[global_allocator]
static ALLOC: PeakAlloc = PeakAlloc;

/// Cases per fuzzing test: 1,000, or `PROPTEST_CASES` for a longer run.
fn cases() -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1000)
}

// ---------------------------------------------------------------------------------------------
// Valid inputs (the seeds of the mutations).

const ORDERS: &str = "\
id,created,pickup_x,pickup_y,dropoff_x,dropoff_y,deadline,fee,ready
1,600,100,100,900,900,640,5.5,
2,\"601\",10.5,20,30,40,2024-03-01 11:00,4,605
3,2024-03-01 10:02:30,500,500,510,505,2024-03-01 10:40,\"6.0\",
4,599,0,0,1000,1000,700,3,598
";

const COURIERS: &str = "id,on,off,x,y\n1,480,960,100,100\n2,500,1000,900,900\n3,2024-03-01 09:00,2024-03-01 17:00,500,500\n";

const ELEME_HEADER: &str = "amt,fee,p_t,shop_long,shop_lat,user_long,user_lat,create,hour\n";

fn eleme_valid() -> String {
    let mut s = ELEME_HEADER.to_string();
    for i in 0..6 {
        s += &format!(
            "30.0,{:.1},1800.0,121.47{i}123,31.23{i}456,121.46{i}789,31.22{i}321,2024-05-16 11:{:02}:00,11\n",
            4.0 + f64::from(i) * 0.2,
            30 - i * 2
        );
    }
    s
}

const MDRP_FILES: [&str; 5] = [
    "instance_parameters.txt",
    "restaurants.txt",
    "orders.txt",
    "couriers.txt",
    "instance_characteristics.txt",
];

fn mdrp_valid() -> [String; 5] {
    [
        "meters_per_minute\tpickup service minutes\tdropoff service minutes\ttarget click-to-door\tmaximum click-to-door\tpay per order\tguaranteed pay per hour\n320\t4\t4\t40\t90\t10\t15\n".into(),
        "restaurant\tx\ty\nr1\t1000\t1000\nr2\t2000\t1500\n".into(),
        "order\tx\ty\tplacement_time\trestaurant\tready_time\no1\t1500\t1200\t600\tr1\t615\no2\t2500\t2000\t590\tr2\t600\no3\t1010\t1010\t620.5\tr1\t610\n".into(),
        "courier\tx\ty\ton_time\toff_time\nc1\t1100\t1100\t500\t800\nc2\t2100\t1400\t550\t700\n".into(),
        "number of orders: 3\nnumber of restaurants: 2\nnumber of couriers: 2\n".into(),
    ]
}

const OSM: &str = "<?xml version='1.0' encoding='utf-8'?>
<osm version=\"0.6\">
<bounds minlat=\"31.229\" minlon=\"121.469\" maxlat=\"31.241\" maxlon=\"121.481\"/>
<node id=\"1\" lat=\"31.230\" lon=\"121.470\"/>
<node id=\"2\" lat=\"31.230\" lon=\"121.480\"/>
<node id=\"3\" lat=\"31.240\" lon=\"121.480\"><tag k=\"highway\" v=\"traffic_signals\"/></node>
<node id=\"4\" lat=\"31.240\" lon=\"121.470\"/>
<node id=\"5\" lat=\"31.235\" lon=\"121.475\"/>
<way id=\"10\"><nd ref=\"1\"/><nd ref=\"2\"/><nd ref=\"3\"/><nd ref=\"4\"/><nd ref=\"1\"/><tag k=\"highway\" v=\"residential\"/></way>
<way id=\"11\"><nd ref=\"1\"/><nd ref=\"5\"/><nd ref=\"3\"/><tag k=\"highway\" v=\"primary\"/><tag k=\"oneway\" v=\"yes\"/><tag k=\"maxspeed\" v=\"30 mph\"/></way>
<way id=\"12\"><nd ref=\"3\"/><nd ref=\"5\"/><nd ref=\"1\"/><tag k=\"highway\" v=\"service\"/><tag k=\"junction\" v=\"roundabout\"/></way>
<way id=\"13\"><nd ref=\"2\"/><nd ref=\"4\"/><tag k=\"building\" v=\"yes\"/></way>
</osm>
";

const WEATHER_HEADER: &str =
    "No,year,month,day,hour,season,PM_US Post,DEWP,HUMI,PRES,TEMP,cbwd,Iws,precipitation,Iprec\n";

fn weather_valid() -> String {
    let mut s = WEATHER_HEADER.to_string();
    for h in 0..48 {
        let p = match h {
            12 => "9.0",
            13 | 30 => "NA",
            14 => "1.0",
            _ => "0",
        };
        s += &format!(
            "{h},2013,7,{},{},1,NA,1,50,1000,20,NE,3,{p},0\n",
            8 + h / 24,
            h % 24
        );
    }
    s
}

// ---------------------------------------------------------------------------------------------
// Checks shared by the loaders.

/// How a loader names the column of an unparsable value.
#[derive(Clone, Copy, PartialEq)]
enum Columns {
    /// Always (tables: every value sits in a named column).
    Always,
    /// When the value of an attribute is at fault (OSM: a fault of the XML itself has no column).
    Attributes,
}

/// What every error from bytes must satisfy.
fn check_error(e: &LoadError, file: &Path, data: &[u8], columns: Columns) {
    let shown = e.to_string();
    assert_eq!(e.file, file, "{shown}");
    assert!(shown.starts_with(&file.display().to_string()), "{shown}");
    assert_ne!(
        e.kind,
        K::Io,
        "bytes in memory cannot fail to read: {shown}"
    );
    let on_a_line = matches!(
        e.kind,
        K::EmptyFile
            | K::MissingColumn
            | K::UnknownColumn
            | K::DuplicateColumn
            | K::ConflictingColumns
            | K::FieldCount
            | K::Unparsable
            | K::InvalidUtf8
    );
    if on_a_line {
        let line = e.line.unwrap_or_else(|| panic!("no line: {shown}"));
        assert!(
            line >= 1 && line <= line_count(data),
            "line {line} of {shown}"
        );
        assert!(shown.contains(&format!(":{line}: ")), "{shown}");
    }
    let in_a_column = matches!(
        e.kind,
        K::MissingColumn | K::UnknownColumn | K::DuplicateColumn | K::ConflictingColumns
    ) || (e.kind == K::Unparsable
        && (columns == Columns::Always
            || e.message.contains(" needs ")
            || e.message.contains("degrees out of range")));
    if in_a_column {
        let col = e
            .column
            .as_deref()
            .unwrap_or_else(|| panic!("no column: {shown}"));
        assert!(shown.contains(&format!("column `{col}`")), "{shown}");
    }
    assert!(!e.message.is_empty(), "{shown}");
}

/// What every report must satisfy: balanced, repairs and notes only on accepted rows.
fn check_report(r: &LoadReport) {
    r.check().unwrap_or_else(|e| panic!("{e}"));
    for kind in [RuleKind::Repaired, RuleKind::Note] {
        for (rule, n) in r.rules_of(kind) {
            assert!(
                n <= r.rows_accepted,
                "{}.{rule} = {n} > accepted\n{r}",
                kind.prefix()
            );
        }
    }
    for lines in r.example_lines.values() {
        assert!(lines.len() <= LoadReport::MAX_EXAMPLE_LINES);
    }
}

/// What every loaded order set must satisfy.
fn check_orders(l: &LoadedOrders, max_cells: u64) {
    for r in l.reports() {
        check_report(r);
    }
    assert_eq!(l.orders_report.rows_accepted, l.orders.len() as u64);
    if let (Some(c), Some(r)) = (&l.couriers, &l.couriers_report) {
        assert_eq!(r.rows_accepted, c.len() as u64);
        assert!(c
            .iter()
            .all(|c| c.on <= c.off && c.off <= MAX_MINUTE + 1_000_000));
    }
    assert!(l.grid.len() as u64 <= max_cells);
    assert!(l
        .orders
        .windows(2)
        .all(|w| (w[0].created, w[0].id) <= (w[1].created, w[1].id)));
    for o in &l.orders {
        assert!(o.created <= MAX_MINUTE, "{o:?}");
        assert!(o.ready >= o.created && o.deadline >= o.created, "{o:?}");
        assert!(o.fee.is_finite() && o.fee >= 0.0, "{o:?}");
    }
    l.clone()
        .into_scenario("hostile")
        .validate(0)
        .unwrap_or_else(|e| panic!("{e}"));
}

/// Runs a load, checks its heap use, and returns its result.
fn bounded<T>(what: &str, f: impl FnOnce() -> T) -> T {
    let (v, peak) = peak_heap(f);
    assert!(
        peak <= HEAP_LIMIT,
        "{what} held {peak} bytes of heap at once"
    );
    v
}

// ---------------------------------------------------------------------------------------------
// The loaders as functions of bytes.

fn metres_box() -> CsvOrdersOptions {
    CsvOrdersOptions {
        bbox: BoxSpec::metres(0.0, 0.0, 1000.0, 1000.0),
        ..CsvOrdersOptions::default()
    }
}

fn csv_orders(orders: &[u8], couriers: Option<&[u8]>) -> Vec<Result<LoadedOrders, LoadError>> {
    [CsvOrdersOptions::default(), metres_box()]
        .iter()
        .map(|opts| {
            let r = bounded("csv", || {
                load_orders_csv_bytes(
                    Path::new("in/orders.csv"),
                    orders,
                    couriers.map(|c| (Path::new("in/couriers.csv"), c)),
                    opts,
                )
            });
            if let Ok(l) = &r {
                check_orders(l, opts.max_cells);
            }
            r
        })
        .collect()
}

fn eleme(data: &[u8], opts: &ElemeOptions) -> Result<LoadedOrders, LoadError> {
    let r = bounded("eleme", || {
        load_eleme_bytes(Path::new("in/eleme.csv"), data, opts)
    });
    match &r {
        Ok(l) => check_orders(l, opts.max_cells),
        Err(e) => check_error(e, Path::new("in/eleme.csv"), data, Columns::Always),
    }
    r
}

/// Writes an instance with `files[i]` as file `MDRP_FILES[i]` (an empty string: no file).
fn mdrp_dir(files: &[String; 5]) -> tempfile::TempDir {
    let d = tempfile::tempdir().expect("tempdir");
    for (name, text) in MDRP_FILES.iter().zip(files) {
        if !text.is_empty() {
            std::fs::write(d.path().join(name), text).expect("write");
        }
    }
    d
}

fn mdrp_bytes(dir: &Path, which: usize, data: &[u8]) -> Result<LoadedMdrp, LoadError> {
    std::fs::write(dir.join(MDRP_FILES[which]), data).expect("write");
    let r = bounded("mdrplib", || load_mdrplib(dir, &MdrpOptions::default()));
    match &r {
        Ok(l) => {
            check_orders(&l.loaded, MdrpOptions::default().max_cells);
            check_report(&l.restaurants_report);
            assert!(l.parameters.meters_per_minute > 0.0);
        }
        // The grid comes from three files together: its error names the instance directory.
        Err(e) if e.kind == K::TooLarge => assert_eq!(e.file, dir, "{e}"),
        // The characteristics file is advice: it cannot fail a load.
        Err(e) if which < 4 => check_error(e, &dir.join(MDRP_FILES[which]), data, Columns::Always),
        Err(e) => panic!("instance_characteristics.txt failed the load: {e}"),
    }
    r
}

fn osm(data: &[u8]) -> Result<RoadNetwork, LoadError> {
    let file = Path::new("in/roads.osm");
    let r = bounded("osm", || load_osm_bytes(file, data));
    match &r {
        Ok(net) => {
            check_report(&net.report);
            assert!(net.edges.iter().all(|e| e.len_m.is_finite()));
            if let Some(v) = net.calibrated_courier_speed(300.0) {
                assert!(v.is_finite() && v > 0.0, "{v}");
            }
            // On a 2 km grid about the extract's centre, with a small scenario snapped to it.
            let p = net.centre_projection();
            let mut grid = Grid::covering(2000.0, 2000.0, 50.0);
            grid.origin_x = -1000.0;
            grid.origin_y = -1000.0;
            let cells = bounded("osm cells", || {
                net.road_cells(&grid, &|la, lo| p.project(la, lo))
            });
            assert_eq!(cells.open.len(), grid.len());
            let mut s = urbanhuro_sim::Scenario {
                name: "s".into(),
                grid,
                orders: vec![],
                couriers: vec![],
                rv_starts: vec![],
                environment: Default::default(),
                mdrp: None,
            };
            if let Ok(rep) = snap_scenario(&mut s, &cells.open, None, 500.0, file, None) {
                check_report(&rep);
            }
        }
        Err(e) => check_error(e, file, data, Columns::Attributes),
    }
    r
}

fn weather(data: &[u8]) -> Result<(WeatherSeries, LoadReport), LoadError> {
    let file = Path::new("in/weather.csv");
    let date = parse_date("2013-07-08").expect("date");
    let r = bounded("weather", || {
        load_weather_bytes(file, data, date, 2, &WeatherOptions::default())
    });
    match &r {
        Ok((series, report)) => {
            check_report(report);
            assert_eq!(series.hours.len(), 48);
            assert!(series.hours.iter().all(|h| h.precipitation_mm.is_finite()
                && h.precipitation_mm >= 0.0
                && h.speed_factor > 0.0
                && h.speed_factor <= 1.0));
            let filled = series.hours.iter().filter(|h| h.filled).count() as u64;
            assert!(u64::from(series.missing_hours) <= filled);
            assert_eq!(report.rows_accepted + u64::from(series.missing_hours), 48);
        }
        Err(e) => check_error(e, file, data, Columns::Always),
    }
    r
}

/// Checks the errors of [`csv_orders`] (the orders or the couriers file).
fn check_csv_errors(rs: &[Result<LoadedOrders, LoadError>], file: &str, data: &[u8]) {
    for r in rs {
        if let Err(e) = r {
            check_error(e, Path::new(file), data, Columns::Always);
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Fuzzing.

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases()))]

    #[test]
    fn csv_orders_survive_hostile_bytes(data in hostile(ORDERS.into())) {
        check_csv_errors(&csv_orders(&data, None), "in/orders.csv", &data);
    }

    #[test]
    fn csv_couriers_survive_hostile_bytes(data in hostile(COURIERS.into())) {
        let rs = csv_orders(ORDERS.as_bytes(), Some(&data));
        check_csv_errors(&rs, "in/couriers.csv", &data);
    }

    #[test]
    fn eleme_survives_hostile_bytes(data in hostile(eleme_valid().into()), explicit in any::<bool>()) {
        let opts = if explicit {
            ElemeOptions {
                bbox: BoxSpec::Degrees { south: 31.2, west: 121.4, north: 31.3, east: 121.5 },
                ..ElemeOptions::default()
            }
        } else {
            ElemeOptions::default()
        };
        let _ = eleme(&data, &opts);
    }

    #[test]
    fn osm_survives_hostile_bytes(data in hostile(OSM.into())) {
        let _ = osm(&data);
    }

    #[test]
    fn weather_survives_hostile_bytes(data in hostile(weather_valid().into())) {
        let _ = weather(&data);
    }
}

proptest! {
    // Each case writes an instance directory: fewer cases.
    #![proptest_config(ProptestConfig::with_cases(cases() / 2))]

    #[test]
    fn mdrplib_survives_hostile_files(
        (which, data) in (0usize..5)
            .prop_flat_map(|i| (Just(i), hostile(mdrp_valid()[i].clone().into_bytes()))),
    ) {
        let dir = mdrp_dir(&mdrp_valid());
        let _ = mdrp_bytes(dir.path(), which, &data);
    }
}

// ---------------------------------------------------------------------------------------------
// Tables of edge cases. Each case names the outcome: an error of a kind at a line and column, or
// the exact counts of the report.

/// The expected outcome of one case.
enum Want {
    /// A structural fault: kind, line, column.
    Err(K, Option<u64>, Option<&'static str>),
    /// A load: rows read, rows accepted, every rule count.
    Ok(u64, u64, &'static [(&'static str, u64)]),
}

/// Checks one case against its expectation; `report` picks the report of the file under test.
fn expect<T>(
    case: &str,
    file: &Path,
    r: &Result<T, LoadError>,
    report: impl Fn(&T) -> &LoadReport,
    want: &Want,
) {
    match (r, want) {
        (Err(e), Want::Err(kind, line, column)) => {
            assert_eq!(
                (e.kind, e.line, e.column.as_deref()),
                (*kind, *line, *column),
                "{case}: {e}"
            );
            assert_eq!(e.file, file, "{case}: {e}");
        }
        (Ok(v), Want::Ok(read, accepted, rules)) => {
            let rep = report(v);
            let want: BTreeMap<String, u64> =
                rules.iter().map(|&(k, n)| (k.to_string(), n)).collect();
            assert_eq!(
                (rep.rows_read, rep.rows_accepted, &rep.rules),
                (*read, *accepted, &want),
                "{case}:\n{rep}"
            );
        }
        (Err(e), Want::Ok(..)) => panic!("{case}: expected a load, got {e}"),
        (Ok(v), Want::Err(..)) => panic!("{case}: expected an error, got\n{}", report(v)),
    }
}

/// `header` and `rows` as a file, every line ended by `eol`.
fn file_of(header: &str, rows: &[&str], eol: &str) -> Vec<u8> {
    let mut s = String::new();
    for l in std::iter::once(header).chain(rows.iter().copied()) {
        s.push_str(l);
        s.push_str(eol);
    }
    s.into_bytes()
}

const OH: &str = "id,created,pickup_x,pickup_y,dropoff_x,dropoff_y,deadline,fee";
const O1: &str = "1,600,100,100,900,900,640,5";
const O2: &str = "2,601,200,200,300,300,650,4";

#[test]
fn csv_orders_table() {
    let bom = [b"\xef\xbb\xbf".as_slice(), &file_of(OH, &[O1], "\n")].concat();
    let cases: Vec<(&str, Vec<u8>, Want)> = vec![
        ("empty file", vec![], Want::Err(K::EmptyFile, Some(1), None)),
        ("header only", file_of(OH, &[], "\n"), Want::Ok(0, 0, &[])),
        ("BOM", bom, Want::Ok(1, 1, &[])),
        ("CRLF", file_of(OH, &[O1, O2], "\r\n"), Want::Ok(2, 2, &[])),
        (
            "invalid UTF-8",
            [
                file_of(OH, &[O1], "\n"),
                b"2,601,200,200,300,300,650,\xff\n".to_vec(),
            ]
            .concat(),
            Want::Err(K::InvalidUtf8, Some(3), Some("fee")),
        ),
        (
            "missing column",
            file_of(
                "id,created,pickup_x,pickup_y,dropoff_x,dropoff_y,deadline",
                &[],
                "\n",
            ),
            Want::Err(K::MissingColumn, Some(1), Some("fee")),
        ),
        (
            "extra column",
            file_of(&format!("{OH},note"), &[&format!("{O1},x")], "\n"),
            Want::Err(K::UnknownColumn, Some(1), Some("note")),
        ),
        (
            "renamed column",
            file_of(&OH.replace("dropoff_x", "drop_x"), &[O1], "\n"),
            Want::Err(K::UnknownColumn, Some(1), Some("drop_x")),
        ),
        (
            "quoted comma (one field, not two)",
            file_of(OH, &["1,600,100,100,900,900,640,\"5,5\""], "\n"),
            Want::Err(K::Unparsable, Some(2), Some("fee")),
        ),
        (
            "quoted numbers",
            file_of(OH, &["\"1\",\"600\",100,100,900,900,640,\"5\""], "\n"),
            Want::Ok(1, 1, &[]),
        ),
        (
            "truncated last line",
            [file_of(OH, &[O1], "\n"), b"2,601,200".to_vec()].concat(),
            Want::Err(K::FieldCount, Some(3), None),
        ),
        (
            "NaN coordinate",
            file_of(OH, &[O1, "2,601,NaN,200,300,300,650,4"], "\n"),
            Want::Ok(2, 1, &[("rejected.nan_coordinate", 1)]),
        ),
        (
            "infinite coordinate",
            file_of(OH, &[O1, "2,601,200,-inf,300,300,650,4"], "\n"),
            Want::Ok(2, 1, &[("rejected.nan_coordinate", 1)]),
        ),
        (
            "out-of-box coordinate",
            file_of(OH, &[O1, "2,601,200,200,1300,300,650,4"], "\n"),
            Want::Ok(2, 1, &[("rejected.out_of_box", 1)]),
        ),
        (
            "deadline before creation",
            file_of(OH, &[O1, "2,601,200,200,300,300,600,4"], "\n"),
            Want::Ok(2, 1, &[("rejected.deadline_before_creation", 1)]),
        ),
        (
            "duplicate id",
            file_of(OH, &[O1, "1,601,200,200,300,300,650,4"], "\n"),
            Want::Ok(2, 1, &[("rejected.duplicate_id", 1)]),
        ),
        (
            "unsorted times",
            file_of(OH, &[O2, O1], "\n"),
            Want::Ok(2, 2, &[("repaired.unsorted_times", 1)]),
        ),
        (
            "time after MAX_MINUTE",
            file_of(
                OH,
                &[
                    O1,
                    &format!("2,{},200,200,300,300,{},4", MAX_MINUTE + 1, MAX_MINUTE + 9),
                ],
                "\n",
            ),
            Want::Ok(2, 1, &[("rejected.time_out_of_range", 1)]),
        ),
    ];
    let file = Path::new("in/orders.csv");
    for (case, data, want) in &cases {
        let r = load_orders_csv_bytes(file, data, None, &metres_box());
        expect(case, file, &r, |l| &l.orders_report, want);
    }
}

#[test]
fn csv_couriers_table() {
    const CH: &str = "id,on,off,x,y";
    const C1: &str = "1,480,960,100,100";
    let cases: Vec<(&str, Vec<u8>, Want)> = vec![
        ("empty file", vec![], Want::Err(K::EmptyFile, Some(1), None)),
        ("header only", file_of(CH, &[], "\n"), Want::Ok(0, 0, &[])),
        (
            "BOM and CRLF",
            [
                b"\xef\xbb\xbf".to_vec(),
                file_of(CH, &[C1, "2,500,900,200,200"], "\r\n"),
            ]
            .concat(),
            Want::Ok(2, 2, &[]),
        ),
        (
            "invalid UTF-8",
            file_of(CH, &["1,480,9\u{0}60,100,100"], "\n")
                .into_iter()
                .map(|b| if b == 0 { 0xff } else { b })
                .collect(),
            Want::Err(K::InvalidUtf8, Some(2), Some("off")),
        ),
        (
            "renamed column",
            file_of("id,on,off,east,y", &[C1], "\n"),
            Want::Err(K::UnknownColumn, Some(1), Some("east")),
        ),
        (
            "truncated last line",
            [file_of(CH, &[C1], "\n"), b"2,500".to_vec()].concat(),
            Want::Err(K::FieldCount, Some(3), None),
        ),
        (
            "NaN start",
            file_of(CH, &[C1, "2,500,900,NaN,200"], "\n"),
            Want::Ok(2, 1, &[("rejected.nan_coordinate", 1)]),
        ),
        (
            "out-of-box start",
            file_of(CH, &[C1, "2,500,900,-5,200"], "\n"),
            Want::Ok(2, 1, &[("rejected.out_of_box", 1)]),
        ),
        (
            "shift ends before start",
            file_of(CH, &[C1, "2,900,500,200,200"], "\n"),
            Want::Ok(2, 1, &[("rejected.shift_ends_before_start", 1)]),
        ),
        (
            "duplicate id",
            file_of(CH, &[C1, "1,500,900,200,200"], "\n"),
            Want::Ok(2, 1, &[("rejected.duplicate_id", 1)]),
        ),
        (
            "unsorted shifts keep file order",
            file_of(CH, &["2,500,900,200,200", C1], "\n"),
            Want::Ok(2, 2, &[]),
        ),
    ];
    let orders = file_of(OH, &[O1], "\n");
    let file = Path::new("in/couriers.csv");
    for (case, data, want) in &cases {
        let r = load_orders_csv_bytes(
            Path::new("in/orders.csv"),
            &orders,
            Some((file, data)),
            &metres_box(),
        );
        expect(
            case,
            file,
            &r,
            |l| l.couriers_report.as_ref().expect("report"),
            want,
        );
    }
}

/// An Ele.me row near (31.23, 121.47); `i` keeps points distinct and unround.
fn erow(i: u32, fee: &str, p_t: &str, create: &str) -> String {
    format!("30.0,{fee},{p_t},121.47{i}123,31.23{i}456,121.46{i}789,31.22{i}321,{create},11")
}

#[test]
fn eleme_table() {
    let h = ELEME_HEADER.trim_end();
    let t = |m: u32| format!("2024-05-16 11:{m:02}:00");
    let (r0, r1, r2) = (
        erow(0, "4", "1800", &t(10)),
        erow(1, "5", "1800", &t(12)),
        erow(2, "6", "1800", &t(14)),
    );
    let base = [r0.as_str(), r1.as_str(), r2.as_str()];
    let with = |extra: &str| {
        let mut v = base.to_vec();
        v.push(extra);
        file_of(h, &v, "\n")
    };
    let bad_utf8 = erow(3, "5", "1800", &t(16)).replace("31.223321", "31.22\u{0}");
    let cases: Vec<(&str, Vec<u8>, Want)> = vec![
        ("empty file", vec![], Want::Err(K::EmptyFile, Some(1), None)),
        ("header only", file_of(h, &[], "\n"), Want::Ok(0, 0, &[])),
        (
            "BOM",
            [b"\xef\xbb\xbf".to_vec(), file_of(h, &base, "\n")].concat(),
            Want::Ok(3, 3, &[]),
        ),
        ("CRLF", file_of(h, &base, "\r\n"), Want::Ok(3, 3, &[])),
        (
            "invalid UTF-8",
            with(&bad_utf8)
                .into_iter()
                .map(|b| if b == 0 { 0xfe } else { b })
                .collect(),
            Want::Err(K::InvalidUtf8, Some(5), Some("user_lat")),
        ),
        (
            "missing column",
            file_of(&h.replace(",p_t", ""), &[], "\n"),
            Want::Err(K::MissingColumn, Some(1), Some("p_t")),
        ),
        (
            "extra column",
            file_of(&format!("{h},rider"), &[&format!("{r0},7")], "\n"),
            Want::Err(K::UnknownColumn, Some(1), Some("rider")),
        ),
        (
            "renamed column",
            file_of(&h.replace("create", "created"), &base, "\n"),
            Want::Err(K::UnknownColumn, Some(1), Some("created")),
        ),
        (
            "quoted comma (one field, not two)",
            with(&erow(3, "\"5,5\"", "1800", &t(16))),
            Want::Err(K::Unparsable, Some(5), Some("fee")),
        ),
        (
            "truncated last line",
            [file_of(h, &base, "\n"), b"30.0,5,1800,121.4".to_vec()].concat(),
            Want::Err(K::FieldCount, Some(5), None),
        ),
        (
            "NaN coordinate",
            with(&erow(3, "5", "1800", &t(16)).replace("31.233456", "NaN")),
            Want::Ok(4, 3, &[("rejected.nan_value", 1)]),
        ),
        (
            "infinite fee",
            with(&erow(3, "inf", "1800", &t(16))),
            Want::Ok(4, 3, &[("rejected.nan_value", 1)]),
        ),
        (
            "latitude out of range",
            with(&erow(3, "5", "1800", &t(16)).replace("31.233456", "91.233456")),
            Want::Ok(4, 3, &[("rejected.invalid_degrees", 1)]),
        ),
        (
            "far from the city",
            with(&erow(3, "5", "1800", &t(16)).replace("121.473123", "121.912345")),
            Want::Ok(4, 3, &[("rejected.far_outlier", 1)]),
        ),
        (
            "deadline before creation (negative promise)",
            with(&erow(3, "5", "-60", &t(16))),
            Want::Ok(4, 4, &[("repaired.promised_too_short", 1)]),
        ),
        (
            "duplicate row",
            with(&r1),
            Want::Ok(4, 3, &[("rejected.duplicate_row", 1)]),
        ),
        (
            "unsorted times",
            file_of(h, &[&r2, &r0, &r1], "\n"),
            Want::Ok(3, 3, &[("repaired.unsorted_times", 2)]),
        ),
        (
            "time after MAX_MINUTE",
            with(&erow(3, "5", "1800", &(MAX_MINUTE + 1).to_string())),
            Want::Ok(4, 3, &[("rejected.time_out_of_range", 1)]),
        ),
    ];
    let file = Path::new("in/eleme.csv");
    for (case, data, want) in &cases {
        let r = load_eleme_bytes(file, data, &ElemeOptions::default());
        expect(case, file, &r, |l| &l.orders_report, want);
    }
    // Out of an explicit box.
    let opts = ElemeOptions {
        bbox: BoxSpec::Degrees {
            south: 31.2,
            west: 121.4,
            north: 31.233,
            east: 121.5,
        },
        ..ElemeOptions::default()
    };
    // Row 3's shop is at 31.233456 N.
    let r = load_eleme_bytes(file, &with(&erow(3, "5", "1800", &t(16))), &opts);
    expect(
        "out of box",
        file,
        &r,
        |l| &l.orders_report,
        &Want::Ok(4, 3, &[("rejected.out_of_box", 1)]),
    );
}

/// Loads the valid instance with file `which` replaced by `data`.
fn mdrp_case(which: usize, data: &[u8]) -> (tempfile::TempDir, Result<LoadedMdrp, LoadError>) {
    let mut files = mdrp_valid();
    files[2] = "order\tx\ty\tplacement_time\trestaurant\tready_time\no1\t1500\t1200\t600\tr1\t615\no2\t2500\t2000\t610\tr2\t615\n".into();
    let dir = mdrp_dir(&files);
    std::fs::write(dir.path().join(MDRP_FILES[which]), data).expect("write");
    let r = load_mdrplib(dir.path(), &MdrpOptions::default());
    (dir, r)
}

fn mdrp_report(l: &LoadedMdrp, which: usize) -> &LoadReport {
    match which {
        1 => &l.restaurants_report,
        2 => &l.loaded.orders_report,
        _ => l.loaded.couriers_report.as_ref().expect("couriers report"),
    }
}

#[test]
fn mdrplib_table() {
    const OH: &str = "order\tx\ty\tplacement_time\trestaurant\tready_time";
    const A: &str = "o1\t1500\t1200\t600\tr1\t615";
    const B: &str = "o2\t2500\t2000\t610\tr2\t615";
    const CH: &str = "courier\tx\ty\ton_time\toff_time";
    let (o, c, r) = (2, 3, 1);
    let cases: Vec<(&str, usize, Vec<u8>, Want)> = vec![
        (
            "empty file",
            o,
            vec![],
            Want::Err(K::EmptyFile, Some(1), None),
        ),
        (
            "header only",
            o,
            file_of(OH, &[], "\n"),
            Want::Ok(0, 0, &[]),
        ),
        (
            "BOM",
            o,
            [b"\xef\xbb\xbf".to_vec(), file_of(OH, &[A, B], "\n")].concat(),
            Want::Ok(2, 2, &[]),
        ),
        ("CRLF", o, file_of(OH, &[A, B], "\r\n"), Want::Ok(2, 2, &[])),
        (
            "spaces for tabs",
            o,
            file_of(&OH.replace('\t', " "), &[&A.replace('\t', "  ")], "\n"),
            Want::Ok(1, 1, &[]),
        ),
        (
            "invalid UTF-8",
            o,
            [
                file_of(OH, &[A], "\n"),
                b"o2\t2500\t2000\t610\tr\xff\t615\n".to_vec(),
            ]
            .concat(),
            Want::Err(K::InvalidUtf8, Some(3), Some("restaurant")),
        ),
        (
            "missing column",
            o,
            file_of("order\tx\ty\tplacement_time\trestaurant", &[], "\n"),
            Want::Err(K::MissingColumn, Some(1), Some("ready_time")),
        ),
        (
            "renamed column",
            o,
            file_of(&OH.replace("placement_time", "placement"), &[A], "\n"),
            Want::Err(K::MissingColumn, Some(1), Some("placement_time")),
        ),
        (
            "repeated column",
            r,
            file_of("restaurant\tx\ty\tx", &["r1\t1\t2\t3"], "\n"),
            Want::Err(K::DuplicateColumn, Some(1), Some("x")),
        ),
        (
            "truncated last line",
            o,
            [file_of(OH, &[A], "\n"), b"o2\t2500".to_vec()].concat(),
            Want::Err(K::FieldCount, Some(3), None),
        ),
        (
            "NaN coordinate",
            o,
            file_of(OH, &[A, &B.replace("2500", "NaN")], "\n"),
            Want::Ok(2, 1, &[("rejected.nan_coordinate", 1)]),
        ),
        (
            "infinite time",
            o,
            file_of(OH, &[A, &B.replace("610", "inf")], "\n"),
            Want::Ok(2, 1, &[("rejected.time_out_of_range", 1)]),
        ),
        (
            "negative time",
            o,
            file_of(OH, &[A, &B.replace("610", "-1")], "\n"),
            Want::Ok(2, 1, &[("rejected.time_out_of_range", 1)]),
        ),
        (
            "time after MAX_MINUTE",
            o,
            file_of(
                OH,
                &[A, &B.replace("610", &(MAX_MINUTE + 1).to_string())],
                "\n",
            ),
            Want::Ok(2, 1, &[("rejected.time_out_of_range", 1)]),
        ),
        (
            "ready before creation",
            o,
            file_of(OH, &[A, &B.replace("\t615", "\t605")], "\n"),
            Want::Ok(2, 2, &[("repaired.ready_before_creation", 1)]),
        ),
        (
            "duplicate id",
            o,
            file_of(OH, &[A, &B.replace("o2", "o1")], "\n"),
            Want::Ok(2, 1, &[("rejected.duplicate_id", 1)]),
        ),
        (
            "unsorted times",
            o,
            file_of(OH, &[B, A], "\n"),
            Want::Ok(2, 2, &[("repaired.unsorted_times", 1)]),
        ),
        (
            "unknown restaurant",
            o,
            file_of(OH, &[A, &B.replace("r2", "r9")], "\n"),
            Want::Ok(2, 1, &[("rejected.unknown_restaurant", 1)]),
        ),
        (
            "shift ends before start",
            c,
            file_of(
                CH,
                &["c1\t1100\t1100\t500\t800", "c2\t2100\t1400\t700\t550"],
                "\n",
            ),
            Want::Ok(2, 1, &[("rejected.shift_ends_before_start", 1)]),
        ),
    ];
    for (case, which, data, want) in &cases {
        let (dir, r) = mdrp_case(*which, data);
        let file = dir.path().join(MDRP_FILES[*which]);
        expect(case, &file, &r, |l| mdrp_report(l, *which), want);
    }
}

#[test]
fn mdrplib_extra_columns_parameters_and_claimed_counts() {
    // An extra column is used by nothing and listed in the report.
    let (_d, r) = mdrp_case(
        1,
        b"restaurant\tx\ty\tname\nr1\t1000\t1000\tA\nr2\t2000\t1500\tB\n",
    );
    let l = r.expect("loads");
    assert_eq!(
        l.restaurants_report.ignored_columns,
        vec!["name".to_string()]
    );
    // An impossible parameter names its column.
    let params = mdrp_valid()[0].replace("\n320\t", "\n-320\t");
    let (d, r) = mdrp_case(0, params.as_bytes());
    let e = r.expect_err("negative speed");
    assert_eq!(
        (e.kind, e.line, e.column.as_deref()),
        (K::Config, Some(2), Some("meters_per_minute"))
    );
    assert_eq!(e.file, d.path().join(MDRP_FILES[0]));
    // A huge claimed count allocates nothing: it is compared, and the mismatch is reported.
    let (_d, r) = bounded("claimed counts", || {
        mdrp_case(
            4,
            b"number of orders: 18446744073709551615\nnumber of couriers: 99999999999999999999\n",
        )
    });
    let l = r.expect("loads");
    assert_eq!(
        l.characteristics_mismatches.len(),
        1,
        "{:?}",
        l.characteristics_mismatches
    );
}

#[test]
fn osm_table() {
    let way = |id: u32, refs: &str, tags: &str| format!("<way id=\"{id}\">{refs}{tags}</way>");
    let node =
        |id: u32, lat: &str, lon: &str| format!("<node id=\"{id}\" lat=\"{lat}\" lon=\"{lon}\"/>");
    let nd = |ids: &[u32]| {
        ids.iter()
            .map(|i| format!("<nd ref=\"{i}\"/>"))
            .collect::<String>()
    };
    let road = "<tag k=\"highway\" v=\"residential\"/>";
    let nodes = [
        node(1, "31.230", "121.470"),
        node(2, "31.230", "121.480"),
        node(3, "31.240", "121.480"),
    ]
    .concat();
    let ring = way(10, &nd(&[1, 2, 3, 1]), road);
    let doc = |body: &str| {
        format!("<?xml version=\"1.0\"?>\n<osm version=\"0.6\">\n{nodes}\n{body}\n</osm>\n")
            .into_bytes()
    };
    let cases: Vec<(&str, Vec<u8>, Want)> = vec![
        ("empty file", vec![], Want::Err(K::EmptyFile, Some(1), None)),
        (
            "declaration only",
            b"<?xml version=\"1.0\"?>\n".to_vec(),
            Want::Err(K::EmptyFile, Some(1), None),
        ),
        (
            "no ways",
            b"<osm version=\"0.6\"/>".to_vec(),
            Want::Ok(0, 0, &[]),
        ),
        (
            "BOM",
            [b"\xef\xbb\xbf".to_vec(), doc(&ring)].concat(),
            Want::Ok(1, 1, &[]),
        ),
        (
            "CRLF",
            String::from_utf8(doc(&ring))
                .expect("utf8")
                .replace('\n', "\r\n")
                .into_bytes(),
            Want::Ok(1, 1, &[]),
        ),
        (
            "invalid UTF-8",
            [doc(&ring), b"<!-- \xff -->\n".to_vec()].concat(),
            Want::Err(K::InvalidUtf8, Some(6), None),
        ),
        (
            "truncated inside a way",
            doc(&ring)[..doc(&ring).len() - 20].to_vec(),
            Want::Err(K::Unparsable, Some(4), None),
        ),
        (
            "node without lat",
            doc("<node id=\"7\" lon=\"121.5\"/>"),
            Want::Err(K::Unparsable, Some(4), Some("lat")),
        ),
        (
            "NaN latitude",
            doc(&node(7, "NaN", "121.5")),
            Want::Err(K::Unparsable, Some(4), Some("lat")),
        ),
        (
            "infinite longitude",
            doc(&node(7, "31.2", "inf")),
            Want::Err(K::Unparsable, Some(4), Some("lon")),
        ),
        (
            "latitude out of range",
            doc(&node(7, "95", "121.5")),
            Want::Err(K::Unparsable, Some(4), Some("lat")),
        ),
        (
            "longitude out of range",
            doc(&node(7, "31.2", "-181")),
            Want::Err(K::Unparsable, Some(4), Some("lon")),
        ),
        (
            "way id not a number",
            doc("<way id=\"x\"/>"),
            Want::Err(K::Unparsable, Some(4), Some("id")),
        ),
        (
            "duplicate way id",
            doc(&[ring.clone(), way(10, &nd(&[1, 3]), road)].concat()),
            Want::Ok(2, 1, &[("rejected.duplicate_id", 1)]),
        ),
        (
            "missing ref on a kept way",
            doc(&[
                ring.clone(),
                way(
                    11,
                    &nd(&[3, 99, 2, 1]),
                    "<tag k=\"highway\" v=\"service\"/><tag k=\"oneway\" v=\"yes\"/>",
                ),
            ]
            .concat()),
            Want::Ok(
                2,
                2,
                &[("note.oneway", 1), ("repaired.missing_node_refs", 1)],
            ),
        ),
        (
            // Regression: the repair was counted for a way that the component filter then
            // rejected (a repair of a row not used). Way 10 is the one-way spur 1 -> 4.
            "missing ref on a way outside the largest component",
            doc(&[
                node(4, "31.250", "121.470"),
                ring.clone(),
                way(
                    11,
                    &nd(&[1, 4, 99]),
                    &format!("{road}<tag k=\"oneway\" v=\"yes\"/>"),
                ),
            ]
            .concat()),
            Want::Ok(2, 1, &[("rejected.outside_largest_component", 1)]),
        ),
    ];
    let file = Path::new("in/roads.osm");
    for (case, data, want) in &cases {
        let r = load_osm_bytes(file, data);
        expect(case, file, &r, |n| &n.report, want);
    }
    // A second node with a taken id is ignored and counted.
    let net = load_osm_bytes(file, &doc(&[node(1, "0", "0"), ring].concat())).expect("loads");
    assert_eq!(
        (net.stats.nodes, net.stats.duplicate_nodes, net.nodes.len()),
        (4, 1, 3)
    );
    assert_eq!(net.nodes[0].lat, 31.23);
}

#[test]
fn weather_table() {
    let h = WEATHER_HEADER.trim_end();
    let row = |hour: u32, p: &str| format!("{hour},2013,7,8,{hour},1,NA,1,50,1000,20,NE,3,{p},0");
    let (r0, r1) = (row(0, "0"), row(1, "2.5"));
    let cases: Vec<(&str, Vec<u8>, Want)> = vec![
        ("empty file", vec![], Want::Err(K::EmptyFile, Some(1), None)),
        ("header only", file_of(h, &[], "\n"), Want::Ok(0, 0, &[])),
        (
            "BOM",
            [b"\xef\xbb\xbf".to_vec(), file_of(h, &[&r0], "\n")].concat(),
            Want::Ok(1, 1, &[]),
        ),
        ("CRLF", file_of(h, &[&r0, &r1], "\r\n"), Want::Ok(2, 2, &[])),
        (
            "invalid UTF-8",
            [
                file_of(h, &[&r0], "\n"),
                row(1, "\u{0}")
                    .replace('\0', "\u{fffd}")
                    .into_bytes()
                    .iter()
                    .map(|&b| if b == 0xef { 0xff } else { b })
                    .collect::<Vec<u8>>(),
                b"\n".to_vec(),
            ]
            .concat(),
            Want::Err(K::InvalidUtf8, Some(3), Some("precipitation")),
        ),
        (
            "missing column",
            file_of(&h.replace(",hour", ""), &[], "\n"),
            Want::Err(K::MissingColumn, Some(1), Some("hour")),
        ),
        (
            "renamed column",
            file_of(&h.replace("precipitation", "precip"), &[], "\n"),
            Want::Err(K::MissingColumn, Some(1), Some("precipitation")),
        ),
        (
            "extra column",
            file_of(&format!("{h},source"), &[&format!("{r0},x")], "\n"),
            Want::Ok(1, 1, &[]),
        ),
        (
            "quoted comma in an ignored column",
            file_of(h, &[&r0.replace(",NE,", ",\"N,E\",")], "\n"),
            Want::Ok(1, 1, &[]),
        ),
        (
            "truncated last line",
            [file_of(h, &[&r0], "\n"), b"1,2013,7".to_vec()].concat(),
            Want::Err(K::FieldCount, Some(3), None),
        ),
        (
            "NaN precipitation",
            file_of(h, &[&r0, &row(1, "NaN")], "\n"),
            Want::Ok(2, 2, &[("repaired.invalid_precipitation", 1)]),
        ),
        (
            "infinite precipitation",
            file_of(h, &[&r0, &row(1, "inf")], "\n"),
            Want::Ok(2, 2, &[("repaired.invalid_precipitation", 1)]),
        ),
        (
            "negative precipitation",
            file_of(h, &[&r0, &row(1, "-3")], "\n"),
            Want::Ok(2, 2, &[("repaired.invalid_precipitation", 1)]),
        ),
        (
            "NA precipitation",
            file_of(h, &[&r0, &row(1, "NA")], "\n"),
            Want::Ok(2, 2, &[("repaired.na_precipitation", 1)]),
        ),
        (
            "hour out of range",
            file_of(h, &[&r0, &row(24, "0")], "\n"),
            Want::Ok(2, 1, &[("rejected.invalid_time", 1)]),
        ),
        (
            "impossible date",
            file_of(h, &[&r0, &r1.replace(",7,8,", ",2,30,")], "\n"),
            Want::Ok(2, 1, &[("rejected.invalid_time", 1)]),
        ),
        (
            "duplicate hour",
            file_of(h, &[&r0, &row(0, "5")], "\n"),
            Want::Ok(2, 1, &[("rejected.duplicate_hour", 1)]),
        ),
        (
            "outside the window",
            file_of(h, &[&r0, &r1.replace("2013", "2012")], "\n"),
            Want::Ok(2, 1, &[("rejected.not_in_window", 1)]),
        ),
        (
            "unsorted times",
            file_of(h, &[&r1, &r0], "\n"),
            Want::Ok(2, 2, &[]),
        ),
    ];
    let file = Path::new("in/weather.csv");
    let date = parse_date("2013-07-08").expect("date");
    for (case, data, want) in &cases {
        let r = load_weather_bytes(file, data, date, 2, &WeatherOptions::default());
        expect(case, file, &r, |(_, rep)| rep, want);
    }
    // Unsorted rows give the series of sorted ones.
    let load = |rows: &[&str]| {
        load_weather_bytes(
            file,
            &file_of(h, rows, "\n"),
            date,
            1,
            &WeatherOptions::default(),
        )
        .expect("loads")
        .0
    };
    assert_eq!(load(&[&r1, &r0]), load(&[&r0, &r1]));
    // The extra column is listed as ignored.
    let (_, rep) = load_weather_bytes(
        file,
        &file_of(&format!("{h},source"), &[&format!("{r0},x")], "\n"),
        date,
        1,
        &WeatherOptions::default(),
    )
    .expect("loads");
    assert_eq!(rep.ignored_columns, vec!["source".to_string()]);
}

// ---------------------------------------------------------------------------------------------
// Pathological sizes: a few bytes that claim a huge extent or span.

#[test]
fn huge_extents_are_too_large_errors_without_allocating() {
    let file = Path::new("in/orders.csv");
    let cases: [(&str, String, CsvOrdersOptions); 4] = [
        (
            "points 10^15 m apart",
            format!("{OH}\n1,600,0,0,1e15,1e15,640,5\n"),
            CsvOrdersOptions::default(),
        ),
        (
            "a thin box of 10^12 m by 1 m",
            format!("{OH}\n1,600,0,0,1e12,0,640,5\n"),
            CsvOrdersOptions { max_cells: u64::MAX, bbox: BoxSpec::FromData { margin_m: 0.0 }, ..CsvOrdersOptions::default() },
        ),
        (
            "the whole globe in degrees",
            "id,created,pickup_lat,pickup_lng,dropoff_lat,dropoff_lng,deadline,fee\n1,600,-90,-180,90,180,640,5\n".into(),
            CsvOrdersOptions::default(),
        ),
        (
            "a tiny cell",
            format!("{OH}\n1,600,0,0,1000,1000,640,5\n"),
            CsvOrdersOptions { cell_m: 1e-3, ..CsvOrdersOptions::default() },
        ),
    ];
    for (case, data, opts) in &cases {
        let r = bounded(case, || {
            load_orders_csv_bytes(file, data.as_bytes(), None, opts)
        });
        let e = r.expect_err(case);
        assert_eq!(e.kind, K::TooLarge, "{case}: {e}");
        assert!(
            e.to_string().contains("give an explicit box"),
            "{case}: {e}"
        );
    }
    // The same extents in an Ele.me export are far outliers, not a grid.
    let far = format!(
        "{ELEME_HEADER}{}\n{}\n",
        erow(0, "5", "1800", "600"),
        erow(1, "5", "1800", "601").replace("121.461789", "-179.5")
    );
    let l = bounded("eleme far", || {
        load_eleme_bytes(Path::new("e.csv"), far.as_bytes(), &ElemeOptions::default())
    })
    .expect("loads");
    assert!(l.grid.len() < 1_000_000, "{}", l.grid.len());
}

#[test]
fn a_long_span_is_bounded_by_max_minute() {
    // Times up to u32::MAX minutes were accepted and made every structure sized by the span
    // (synthesized shifts over 8,000 years, the weather series) unbounded.
    let data =
        format!("{OH}\n1,600,100,100,900,900,640,5\n2,4294967000,100,100,900,900,4294967295,5\n");
    let l = load_orders_csv_bytes(Path::new("o.csv"), data.as_bytes(), None, &metres_box())
        .expect("loads");
    assert_eq!(l.orders_report.rejected("time_out_of_range"), 1);
    assert!(l.orders.iter().all(|o| o.deadline <= MAX_MINUTE));
}

#[test]
fn weather_window_is_bounded() {
    let date = parse_date("2013-07-08").expect("date");
    let data = weather_valid();
    let e = bounded("weather window", || {
        load_weather_bytes(
            Path::new("w.csv"),
            data.as_bytes(),
            date,
            u32::MAX,
            &WeatherOptions::default(),
        )
    })
    .expect_err("too long");
    assert_eq!(e.kind, K::Config);
}

#[test]
fn mutation_helper_edits_what_it_says() {
    use support::{apply, Mutation as M};
    let d = b"a\nb\nc\n";
    assert_eq!(apply(d, &M::DeleteLine(4)), b"a\nc\n");
    assert_eq!(apply(d, &M::DuplicateLine(3)), b"a\na\nb\nc\n");
    assert_eq!(apply(d, &M::SwapLines(0, 2)), b"c\nb\na\n");
    assert_eq!(apply(d, &M::Truncate(3)), b"a\nb");
    assert_eq!(apply(d, &M::Insert(7, b"x".to_vec())), b"xa\nb\nc\n");
    assert_eq!(apply(d, &M::Flip(1, 0x20)), b"a*b\nc\n");
    assert_eq!(apply(b"", &M::Flip(5, 1)), b"");
    assert_eq!(apply(b"", &M::Insert(5, b"x".to_vec())), b"x");
}
