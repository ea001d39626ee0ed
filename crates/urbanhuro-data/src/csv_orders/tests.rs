use super::*;
use crate::report::LoadErrorKind as K;
use proptest::prelude::*;
use std::collections::BTreeMap;
use std::path::PathBuf;

const H: &str = "id,created,pickup_x,pickup_y,dropoff_x,dropoff_y,deadline,fee\n";

/// A 1 km x 1 km metre box: a 20 x 20 grid of 50 m cells.
fn km_box() -> CsvOrdersOptions {
    CsvOrdersOptions {
        bbox: BoxSpec::metres(0.0, 0.0, 1000.0, 1000.0),
        ..CsvOrdersOptions::default()
    }
}

/// A file in its own temporary directory.
struct TmpFile {
    _dir: tempfile::TempDir,
    path: PathBuf,
}

fn write(name: &str, bytes: &[u8]) -> TmpFile {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join(name);
    std::fs::write(&path, bytes).expect("write");
    TmpFile { _dir: dir, path }
}

fn load(bytes: &[u8], opts: &CsvOrdersOptions) -> (TmpFile, Result<LoadedOrders, LoadError>) {
    let f = write("orders.csv", bytes);
    let r = load_orders_csv(&f.path, None, opts);
    (f, r)
}

/// Loads, expects success and a balanced report; checks the scenario invariants.
fn load_ok(bytes: &[u8], opts: &CsvOrdersOptions) -> LoadedOrders {
    let (_f, r) = load(bytes, opts);
    let l = r.unwrap_or_else(|e| panic!("load failed: {e}"));
    l.orders_report.check().expect("balanced report");
    assert_eq!(l.orders_report.rows_accepted, l.orders.len() as u64);
    l.clone()
        .into_scenario("t")
        .validate(0)
        .expect("valid scenario");
    l
}

/// Loads, expects a structural error and checks kind, file, line and column.
fn load_err(
    bytes: &[u8],
    opts: &CsvOrdersOptions,
    kind: LoadErrorKind,
    line: Option<u64>,
    column: Option<&str>,
) -> LoadError {
    let (f, r) = load(bytes, opts);
    let e = r.expect_err("expected a load error");
    assert_eq!(e.kind, kind, "{e}");
    assert_eq!(e.file, f.path, "{e}");
    assert_eq!(e.line, line, "{e}");
    assert_eq!(e.column.as_deref(), column, "{e}");
    e
}

fn rules(pairs: &[(&str, u64)]) -> BTreeMap<String, u64> {
    pairs.iter().map(|&(k, n)| (k.to_string(), n)).collect()
}

fn csv(rows: &[&str]) -> Vec<u8> {
    let mut s = H.to_string();
    for r in rows {
        s.push_str(r);
        s.push('\n');
    }
    s.into_bytes()
}

#[test]
fn good_file_loads() {
    let l = load_ok(
        &csv(&["1,600,100,100,900,900,640,5.5", "2,601,10,20,30,40,650,4"]),
        &km_box(),
    );
    assert_eq!((l.grid.width, l.grid.height), (20, 20));
    assert_eq!((l.grid.origin_x, l.grid.origin_y), (0.0, 0.0));
    assert_eq!(l.coords, CoordSystem::Metres);
    assert_eq!(l.reference_date, None);
    let r = &l.orders_report;
    assert_eq!((r.rows_read, r.rows_accepted), (2, 2));
    assert_eq!(r.rules, rules(&[("note.pickup_equals_dropoff", 1)]));
    assert_eq!(
        l.orders[0],
        OrderSpec {
            id: 1,
            created: 600,
            pickup: l.grid.cell(2, 2).unwrap(),
            dropoff: l.grid.cell(18, 18).unwrap(),
            deadline: 640,
            fee: 5.5,
            ready: 600,
        }
    );
    assert_eq!(l.orders[1].pickup, 0);
    assert_eq!(l.orders[1].dropoff, 0);
}

#[test]
fn empty_file_is_an_error() {
    let e = load_err(b"", &km_box(), K::EmptyFile, Some(1), None);
    assert!(e.to_string().contains("orders.csv:1: empty file"), "{e}");
    load_err(b"\xEF\xBB\xBF", &km_box(), K::EmptyFile, Some(1), None);
    load_err(b"\n\r\n\n", &km_box(), K::EmptyFile, Some(1), None);
}

#[test]
fn header_only_gives_no_rows() {
    for opts in [km_box(), CsvOrdersOptions::default()] {
        let l = load_ok(H.as_bytes(), &opts);
        assert_eq!(l.orders_report.rows_read, 0);
        assert!(l.orders.is_empty() && l.orders_report.rules.is_empty());
    }
    // Without a trailing newline, and from data: one cell at the origin.
    let l = load_ok(H.trim_end().as_bytes(), &CsvOrdersOptions::default());
    assert_eq!((l.grid.width, l.grid.height), (1, 1));
}

#[test]
fn bom_is_skipped() {
    let mut b = b"\xEF\xBB\xBF".to_vec();
    b.extend(csv(&[
        "1,600,100,100,900,900,640,5.5",
        "2,601,10,20,30,40,650,4",
    ]));
    let l = load_ok(&b, &km_box());
    assert_eq!(l.orders_report.rows_accepted, 2);
    assert_eq!(l.orders[0].id, 1);
}

#[test]
fn crlf_line_ends() {
    let text = H.replace('\n', "\r\n")
        + "1,600,100,100,900,900,640,5.5\r\n2,601,NaN,20,30,40,650,4\r\n3,602,1,1,2,2,650,4.25\r\n";
    let l = load_ok(text.as_bytes(), &km_box());
    let r = &l.orders_report;
    assert_eq!((r.rows_read, r.rows_accepted), (3, 2));
    assert_eq!(
        r.rules,
        rules(&[
            ("rejected.nan_coordinate", 1),
            ("note.pickup_equals_dropoff", 1)
        ])
    );
    assert_eq!(r.example_lines["rejected.nan_coordinate"], vec![3]);
    assert_eq!(r.example_lines["note.pickup_equals_dropoff"], vec![4]);
    assert_eq!(l.orders[1].fee, 4.25);
    // A fault after CRLF lines is reported at the right line.
    let bad = H.replace('\n', "\r\n") + "1,600,1,1,2,2,640,5\r\n2,601,1,1,2,2,650\r\n";
    load_err(bad.as_bytes(), &km_box(), K::FieldCount, Some(3), None);
}

#[test]
fn invalid_utf8_names_line_and_column() {
    let mut b = csv(&["1,600,100,100,900,900,640,5.5"]);
    b.extend(b"2,601,10,20,30,40,650,4\xFF\n");
    let e = load_err(&b, &km_box(), K::InvalidUtf8, Some(3), Some("fee"));
    assert!(
        e.to_string().contains(":3: column `fee`: invalid UTF-8"),
        "{e}"
    );
    // In the header: line 1, no column name.
    let mut b = b"id,created,pick\xC3up_x\n".to_vec();
    b.extend(b"1,2,3\n");
    load_err(&b, &km_box(), K::InvalidUtf8, Some(1), None);
}

#[test]
fn missing_columns() {
    let o = km_box();
    let e = load_err(
        b"id,created,pickup_x,pickup_y,dropoff_x,dropoff_y,deadline\n1,600,1,1,2,2,640\n",
        &o,
        K::MissingColumn,
        Some(1),
        Some("fee"),
    );
    assert!(e.to_string().contains("missing required column"), "{e}");
    load_err(
        b"id,created,dropoff_x,dropoff_y,deadline,fee\n",
        &o,
        K::MissingColumn,
        Some(1),
        Some("pickup_x"),
    );
    load_err(
        b"id,created,pickup_x,dropoff_x,dropoff_y,deadline,fee\n",
        &o,
        K::MissingColumn,
        Some(1),
        Some("pickup_y"),
    );
    load_err(
        b"id,created,pickup_x,pickup_y,dropoff_x,dropoff_y,fee\n",
        &o,
        K::MissingColumn,
        Some(1),
        Some("deadline"),
    );
    load_err(
        b"created,pickup_x,pickup_y,dropoff_x,dropoff_y,deadline,fee\n",
        &o,
        K::MissingColumn,
        Some(1),
        Some("id"),
    );
}

#[test]
fn extra_columns_are_errors_unless_allowed() {
    let text = "id,created,colour,pickup_x,pickup_y,dropoff_x,dropoff_y,deadline,fee,zone\n\
                1,600,red,100,100,900,900,640,5.5,A\n";
    let e = load_err(
        text.as_bytes(),
        &km_box(),
        K::UnknownColumn,
        Some(1),
        Some("colour"),
    );
    assert!(
        e.message.contains("`colour`") && e.message.contains("`zone`"),
        "{e}"
    );
    let opts = CsvOrdersOptions {
        allow_extra_columns: true,
        ..km_box()
    };
    let l = load_ok(text.as_bytes(), &opts);
    assert_eq!(l.orders_report.ignored_columns, vec!["colour", "zone"]);
    assert_eq!(l.orders_report.rows_accepted, 1);
    // Header names are trimmed and case-folded.
    let l = load_ok(
        b" ID , Created,PICKUP_X,pickup_y,dropoff_x,dropoff_y,deadline,fee\n1,600,1,1,2,2,640,5\n",
        &km_box(),
    );
    assert_eq!(l.orders.len(), 1);
}

#[test]
fn repeated_and_conflicting_columns() {
    let o = km_box();
    load_err(
        b"id,created,pickup_x,pickup_y,dropoff_x,dropoff_y,deadline,fee,fee\n",
        &o,
        K::DuplicateColumn,
        Some(1),
        Some("fee"),
    );
    load_err(
        b"id,created,pickup_x,pickup_y,dropoff_x,dropoff_y,deadline,promised_min,fee\n",
        &o,
        K::ConflictingColumns,
        Some(1),
        Some("promised_min"),
    );
    load_err(
        b"id,created,pickup_x,pickup_y,pickup_lat,dropoff_x,dropoff_y,deadline,fee\n",
        &o,
        K::ConflictingColumns,
        Some(1),
        Some("pickup_x"),
    );
    load_err(
        b"id,created,pickup_x,pickup_y,dropoff_lat,dropoff_lng,deadline,fee\n",
        &o,
        K::ConflictingColumns,
        Some(1),
        Some("dropoff_lat"),
    );
}

#[test]
fn quoted_commas() {
    // A decimal comma inside quotes is one field that is not a number.
    let e = load_err(
        &csv(&["1,600,100,100,900,900,640,\"5,3\""]),
        &km_box(),
        K::Unparsable,
        Some(2),
        Some("fee"),
    );
    assert!(e.message.contains("\"5,3\""), "{e}");
    // A quoted comma in a text column does not shift the fields; quoted numbers are fine.
    let text = "id,note,created,pickup_x,pickup_y,dropoff_x,dropoff_y,deadline,fee\n\
                \"7\",\"ring twice, then wait\",600,100,100,900,900,640,\"5.5\"\n\
                8,\"say \"\"hi\"\"\",601,100,100,900,900,640,5\n";
    let opts = CsvOrdersOptions {
        allow_extra_columns: true,
        ..km_box()
    };
    let l = load_ok(text.as_bytes(), &opts);
    assert_eq!(l.orders.len(), 2);
    assert_eq!((l.orders[0].id, l.orders[0].fee), (7, 5.5));
    // Unquoted, the same comma is a field too many.
    load_err(
        b"id,note,created,pickup_x,pickup_y,dropoff_x,dropoff_y,deadline,fee\n\
          7,ring twice, then wait,600,100,100,900,900,640,5\n",
        &opts,
        K::FieldCount,
        Some(2),
        None,
    );
}

#[test]
fn truncated_last_line() {
    let mut b = csv(&["1,600,100,100,900,900,640,5.5", "2,601,10,20,30,40,650,4"]);
    b.extend(b"3,602,10,2");
    let e = load_err(&b, &km_box(), K::FieldCount, Some(4), None);
    assert!(e.message.contains("expected 8 fields"), "{e}");
    assert!(e.message.contains("found 4"), "{e}");
    // An unclosed quote swallows the rest of the file: the record is short.
    let mut b = csv(&["1,600,100,100,900,900,640,5.5"]);
    b.extend(b"2,\"601,10,20,30,40,650,4\n3,602,1,1,2,2,650,4\n");
    load_err(&b, &km_box(), K::FieldCount, Some(3), None);
    // Blank lines before the bad record do not shift its line number.
    let mut b = csv(&["1,600,100,100,900,900,640,5.5"]);
    b.extend(b"\n\n3,602\n");
    load_err(&b, &km_box(), K::FieldCount, Some(5), None);
}

#[test]
fn unparsable_values() {
    let o = km_box();
    let cases: [(&str, &str); 7] = [
        ("1,abc,100,100,900,900,640,5.5", "created"),
        ("1,12.5,100,100,900,900,640,5.5", "created"),
        ("1,600,100,100,900,900,2024-02-30 10:00,5.5", "deadline"),
        ("1,600,100,100,900,900,640,", "fee"),
        ("-1,600,100,100,900,900,640,5", "id"),
        ("1,600,1O0,100,900,900,640,5", "pickup_x"),
        ("1,600,100,100,900,900,640,NA", "fee"),
    ];
    for (row, col) in cases {
        load_err(
            &csv(&["9,600,1,1,2,2,640,5", row]),
            &o,
            K::Unparsable,
            Some(3),
            Some(col),
        );
    }
}

#[test]
fn nan_and_infinite_values_are_rejected() {
    let l = load_ok(
        &csv(&[
            "1,600,NaN,100,900,900,640,5.5",
            "2,600,100,100,900,inf,640,5.5",
            "3,600,100,100,900,900,640,nan",
            "4,600,100,100,900,900,640,-inf",
            "5,600,100,100,900,900,640,5",
            "6,600,-Infinity,100,900,900,640,NaN",
        ]),
        &km_box(),
    );
    let r = &l.orders_report;
    assert_eq!((r.rows_read, r.rows_accepted), (6, 1));
    assert_eq!(
        r.rules,
        rules(&[("rejected.nan_coordinate", 3), ("rejected.nan_fee", 2)])
    );
    assert_eq!(r.example_lines["rejected.nan_coordinate"], vec![2, 3, 7]);
    assert_eq!(l.orders[0].id, 5);
    // promised_min too.
    let l = load_ok(
        b"id,created,pickup_x,pickup_y,dropoff_x,dropoff_y,promised_min,fee\n\
          1,600,1,1,2,2,NaN,5\n2,600,1,1,2,2,30,5\n",
        &km_box(),
    );
    assert_eq!(
        l.orders_report.rules,
        rules(&[
            ("rejected.nan_promised", 1),
            ("note.pickup_equals_dropoff", 1)
        ])
    );
    assert_eq!(l.orders[0].deadline, 630);
}

#[test]
fn out_of_box_is_rejected() {
    let l = load_ok(
        &csv(&[
            "1,600,1500,100,900,900,640,5.5",
            "2,600,100,100,900,-0.5,640,5.5",
            "3,600,1000,1000,0,0,640,5",
            "4,600,999.9,0,0,1000.0001,640,5",
        ]),
        &km_box(),
    );
    let r = &l.orders_report;
    assert_eq!((r.rows_read, r.rows_accepted), (4, 1));
    assert_eq!(r.rules, rules(&[("rejected.out_of_box", 3)]));
    // The north-east corner belongs to the last cell.
    assert_eq!(l.orders[0].pickup, 399);
    assert_eq!(l.orders[0].dropoff, 0);
}

#[test]
fn deadline_before_creation_is_rejected() {
    let l = load_ok(
        &csv(&[
            "1,600,1,1,900,900,599,5.5",
            "2,600,1,1,900,900,600,5.5",
            "3,700,1,1,900,900,10,5.5",
        ]),
        &km_box(),
    );
    assert_eq!(
        l.orders_report.rules,
        rules(&[("rejected.deadline_before_creation", 2)])
    );
    assert_eq!(l.orders[0].id, 2);
    let l = load_ok(
        b"id,created,pickup_x,pickup_y,dropoff_x,dropoff_y,promised_min,fee\n\
          1,600,1,1,900,2,-5,5\n2,600,1,1,900,2,39.9,5\n3,600,1,1,900,2,0,5\n",
        &km_box(),
    );
    assert_eq!(
        l.orders_report.rules,
        rules(&[("rejected.deadline_before_creation", 1)])
    );
    assert_eq!(l.orders[0].deadline, 639);
    assert_eq!(l.orders[1].deadline, 600);
}

#[test]
fn negative_fee_is_rejected() {
    let l = load_ok(
        &csv(&[
            "1,600,1,1,900,900,640,-0.5",
            "2,600,1,1,900,900,640,0",
            "3,600,1,1,900,900,640,-0",
        ]),
        &km_box(),
    );
    assert_eq!(
        l.orders_report.rules,
        rules(&[("rejected.negative_fee", 1)])
    );
    assert_eq!(l.orders.len(), 2);
}

#[test]
fn duplicate_ids_keep_the_first() {
    let l = load_ok(
        &csv(&[
            "1,600,1,1,900,900,640,1",
            "2,600,1,1,900,900,640,2",
            "1,601,1,1,900,900,640,3",
            "3,600,1,1,900,900,640,4",
            "2,600,1,1,900,900,640,5",
            // The first row with id 4 is rejected, so the second one is kept.
            "4,600,NaN,1,900,900,640,6",
            "4,600,1,1,900,900,640,7",
        ]),
        &km_box(),
    );
    let r = &l.orders_report;
    assert_eq!((r.rows_read, r.rows_accepted), (7, 4));
    assert_eq!(
        r.rules,
        rules(&[("rejected.duplicate_id", 2), ("rejected.nan_coordinate", 1)])
    );
    assert_eq!(r.example_lines["rejected.duplicate_id"], vec![4, 6]);
    let fees: Vec<(u64, f64)> = l.orders.iter().map(|o| (o.id, o.fee)).collect();
    assert_eq!(fees, vec![(1, 1.0), (2, 2.0), (3, 4.0), (4, 7.0)]);
}

#[test]
fn unsorted_times_are_sorted_and_counted() {
    let l = load_ok(
        &csv(&[
            "1,610,1,1,900,900,640,1",
            "2,600,1,1,900,900,640,1",
            "3,605,1,1,900,900,640,1",
            "4,620,1,1,900,900,640,1",
            "5,615,1,1,900,900,640,1",
            "7,620,1,1,900,900,640,1",
            "6,620,1,1,900,900,640,1",
        ]),
        &km_box(),
    );
    let r = &l.orders_report;
    assert_eq!((r.rows_read, r.rows_accepted), (7, 7));
    assert_eq!(r.rules, rules(&[("repaired.unsorted_times", 4)]));
    assert_eq!(r.example_lines["repaired.unsorted_times"], vec![3, 4, 6, 8]);
    let keys: Vec<(u32, u64)> = l.orders.iter().map(|o| (o.created, o.id)).collect();
    assert_eq!(
        keys,
        vec![
            (600, 2),
            (605, 3),
            (610, 1),
            (615, 5),
            (620, 4),
            (620, 6),
            (620, 7)
        ]
    );
}

#[test]
fn pickup_equal_to_dropoff_is_a_note() {
    let l = load_ok(
        &csv(&["1,600,10,10,10,10,640,1", "2,600,10,10,40,40,640,1"]),
        &km_box(),
    );
    let r = &l.orders_report;
    assert_eq!((r.rows_read, r.rows_accepted), (2, 2));
    assert_eq!(r.rules, rules(&[("note.pickup_equals_dropoff", 2)]));
}

#[test]
fn ready_times() {
    let l = load_ok(
        b"id,created,ready,pickup_x,pickup_y,dropoff_x,dropoff_y,deadline,fee\n\
          1,600,610,1,1,900,900,640,1\n2,600,,1,1,900,900,640,1\n3,600,590,1,1,900,900,640,1\n",
        &km_box(),
    );
    let ready: Vec<u32> = l.orders.iter().map(|o| o.ready).collect();
    assert_eq!(ready, vec![610, 600, 600]);
    assert_eq!(
        l.orders_report.rules,
        rules(&[("repaired.ready_before_creation", 1)])
    );
}

#[test]
fn times_out_of_range_are_rejected() {
    let l = load_ok(
        &csv(&[
            "1,-1,1,1,900,900,640,1",
            "2,600,1,1,900,900,4294967296,1",
            "3,5270400,1,1,900,900,5270400,1",
            "4,5270401,1,1,900,900,5270401,1",
            "5,600,1,1,900,900,5270401,1",
            "6,2024-01-01 00:00,1,1,900,900,2035-01-01 00:00,1",
        ]),
        &km_box(),
    );
    assert_eq!(
        l.orders_report.rules,
        rules(&[("rejected.time_out_of_range", 5)])
    );
    assert_eq!(l.orders[0].created, MAX_MINUTE);
}

#[test]
fn timestamps_count_from_the_earliest_midnight() {
    let l = load_ok(
        &csv(&[
            "1,2024-05-01 23:59:30,1,1,900,900,2024-05-02 00:30,1",
            "2,2024-05-01T10:00,1,1,900,900,2024-05-01 10:40:59.250,1",
            "3,2024-05-02 00:10:00,1,1,900,900,1500,1",
        ]),
        &km_box(),
    );
    assert_eq!(
        l.reference_date,
        Some(CivilDate {
            year: 2024,
            month: 5,
            day: 1
        })
    );
    let t: Vec<(u64, u32, u32)> = l
        .orders
        .iter()
        .map(|o| (o.id, o.created, o.deadline))
        .collect();
    assert_eq!(t, vec![(2, 600, 640), (1, 1439, 1470), (3, 1450, 1500)]);
    assert_eq!(
        l.orders_report.rules,
        rules(&[("repaired.unsorted_times", 1)])
    );
}

/// Orders in degrees around People's Square, Shanghai.
const LL: &str = "id,created,pickup_lat,pickup_lng,dropoff_lat,dropoff_lng,promised_min,fee\n";

#[test]
fn degrees_from_data() {
    let text = format!(
        "{LL}1,600,31.2300,121.4700,31.2400,121.4800,40,5\n\
         2,601,31.2350,121.4750,31.2350,121.4750,40,5\n\
         3,602,95,121.47,31.24,121.48,40,5\n\
         4,603,31.23,181,31.24,121.48,40,5\n"
    );
    let l = load_ok(text.as_bytes(), &CsvOrdersOptions::default());
    let r = &l.orders_report;
    assert_eq!((r.rows_read, r.rows_accepted), (4, 2));
    assert_eq!(
        r.rules,
        rules(&[
            ("rejected.invalid_degrees", 2),
            ("note.pickup_equals_dropoff", 1)
        ])
    );
    let p = l.projection.expect("projection");
    assert!((p.lat0 - 31.235).abs() < 1e-9 && (p.lng0 - 121.475).abs() < 1e-9);
    // 0.01 degree of latitude is about 1,112 m, of longitude about 951 m at 31.2 N.
    let (w, h) = (l.bbox.width(), l.bbox.height());
    assert!((w - 400.0 - 951.6).abs() < 2.0, "{w}");
    assert!((h - 400.0 - 1111.9).abs() < 2.0, "{h}");
    assert_eq!(l.grid.width, (w / 50.0).ceil() as u32);
    assert_eq!(
        (l.grid.origin_x, l.grid.origin_y),
        (l.bbox.min_x, l.bbox.min_y)
    );
    // The first pickup is 200 m inside the south-west corner: cell (4, 4).
    assert_eq!(l.orders[0].pickup, l.grid.cell(4, 4).unwrap());
    let (x, y) = l.grid.centre(l.orders[1].pickup);
    assert!(x.abs() < 50.0 && y.abs() < 50.0);
    let (lat, lng) = p.unproject(x, y);
    assert!((lat - 31.235).abs() < 1e-3 && (lng - 121.475).abs() < 1e-3);
}

#[test]
fn degrees_box_and_mismatches() {
    let opts = CsvOrdersOptions {
        bbox: BoxSpec::Degrees {
            south: 31.22,
            west: 121.46,
            north: 31.25,
            east: 121.49,
        },
        ..CsvOrdersOptions::default()
    };
    let text = format!(
        "{LL}1,600,31.2300,121.4700,31.2400,121.4800,40,5\n\
         2,601,31.2100,121.4750,31.2350,121.4750,40,5\n"
    );
    let l = load_ok(text.as_bytes(), &opts);
    assert_eq!(l.orders_report.rules, rules(&[("rejected.out_of_box", 1)]));
    // A metre box cannot hold points in degrees, and the other way round.
    load_err(text.as_bytes(), &km_box(), K::Config, None, None);
    load_err(&csv(&["1,600,1,1,2,2,640,5"]), &opts, K::Config, None, None);
}

#[test]
fn bad_options() {
    let o = CsvOrdersOptions {
        cell_m: 0.0,
        ..km_box()
    };
    load_err(&csv(&[]), &o, K::Config, None, None);
    let o = CsvOrdersOptions {
        bbox: BoxSpec::FromData { margin_m: f64::NAN },
        ..CsvOrdersOptions::default()
    };
    load_err(&csv(&[]), &o, K::Config, None, None);
    let o = CsvOrdersOptions {
        bbox: BoxSpec::metres(5.0, 0.0, 5.0, 1.0),
        ..CsvOrdersOptions::default()
    };
    load_err(&csv(&[]), &o, K::Config, None, None);
}

#[test]
fn far_outliers_make_the_grid_too_large() {
    let rows = csv(&["1,600,0,0,100,100,640,5", "2,600,0,0,1e9,100,640,5"]);
    let e = load_err(&rows, &CsvOrdersOptions::default(), K::TooLarge, None, None);
    assert!(e.message.contains("explicit box"), "{e}");
    // With an explicit box the outlier is just out of the box.
    let l = load_ok(&rows, &km_box());
    assert_eq!(l.orders_report.rules, rules(&[("rejected.out_of_box", 1)]));
}

#[test]
fn from_data_margin() {
    let l = load_ok(
        &csv(&["1,600,1000,2000,1100,2050,640,5"]),
        &CsvOrdersOptions::default(),
    );
    assert_eq!(
        l.bbox,
        MetreBox {
            min_x: 800.0,
            min_y: 1800.0,
            max_x: 1300.0,
            max_y: 2250.0
        }
    );
    assert_eq!((l.grid.width, l.grid.height), (10, 9));
    assert_eq!(l.orders[0].pickup, l.grid.cell(4, 4).unwrap());
    assert_eq!(l.orders[0].dropoff, l.grid.cell(6, 5).unwrap());
}

#[test]
fn missing_file_is_an_io_error() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("nope.csv");
    let e = load_orders_csv(&p, None, &km_box()).unwrap_err();
    assert_eq!((e.kind, &e.file, e.line), (K::Io, &p, None));
}

const COURIERS_OK: &str = "id,on,off,x,y\n\
    10,480,960,100,100\n\
    11,600,1200,999,999\n\
    12,700,650,100,100\n\
    13,480,960,NaN,100\n\
    14,480,960,5000,100\n\
    10,480,960,200,200\n\
    15,-3,960,200,200\n\
    16,2024-05-01 08:00,2024-05-01 16:30:10,0,0\n";

#[test]
fn couriers_file() {
    let orders = write("orders.csv", &csv(&["1,600,1,1,900,900,640,5"]));
    let couriers = write("couriers.csv", COURIERS_OK.as_bytes());
    let l = load_orders_csv(&orders.path, Some(&couriers.path), &km_box()).unwrap();
    let r = l.couriers_report.as_ref().unwrap();
    assert_eq!(r.file, couriers.path.display().to_string());
    assert_eq!((r.rows_read, r.rows_accepted), (8, 3));
    assert_eq!(
        r.rules,
        rules(&[
            ("rejected.duplicate_id", 1),
            ("rejected.nan_coordinate", 1),
            ("rejected.out_of_box", 1),
            ("rejected.shift_ends_before_start", 1),
            ("rejected.time_out_of_range", 1),
        ])
    );
    r.check().unwrap();
    assert_eq!(l.reports().len(), 2);
    let c = l.couriers.clone().unwrap();
    assert_eq!(
        c,
        vec![
            CourierSpec {
                id: 10,
                on: 480,
                off: 960,
                start: l.grid.cell(2, 2).unwrap()
            },
            CourierSpec {
                id: 11,
                on: 600,
                off: 1200,
                start: 399
            },
            CourierSpec {
                id: 16,
                on: 480,
                off: 990,
                start: 0
            },
        ]
    );
    let s = l.into_scenario("csv");
    assert_eq!(s.couriers.len(), 3);
    s.validate(0).unwrap();
}

#[test]
fn couriers_structural_faults_name_the_couriers_file() {
    let orders = write("orders.csv", &csv(&["1,600,1,1,900,900,640,5"]));
    type Case<'a> = (&'a [u8], LoadErrorKind, Option<u64>, Option<&'a str>);
    let cases: [Case; 5] = [
        (b"", K::EmptyFile, Some(1), None),
        (
            b"id,on,off,lat,lng\n",
            K::ConflictingColumns,
            Some(1),
            Some("lat"),
        ),
        (b"id,on,x,y\n", K::MissingColumn, Some(1), Some("off")),
        (
            b"id,on,off,x,y,shift\n",
            K::UnknownColumn,
            Some(1),
            Some("shift"),
        ),
        (b"id,on,off,x,y\n1,2,3,4\n", K::FieldCount, Some(2), None),
    ];
    for (bytes, kind, line, col) in cases {
        let couriers = write("couriers.csv", bytes);
        let e = load_orders_csv(&orders.path, Some(&couriers.path), &km_box()).unwrap_err();
        assert_eq!(e.file, couriers.path, "{e}");
        assert_eq!(
            (e.kind, e.line, e.column.as_deref()),
            (kind, line, col),
            "{e}"
        );
    }
}

#[test]
fn report_renders() {
    let l = load_ok(
        &csv(&["1,600,NaN,1,900,900,640,5", "2,600,1,1,900,900,640,5"]),
        &km_box(),
    );
    let md = l.orders_report.to_string();
    assert!(md.contains("2 rows read, 1 accepted, 1 rejected"), "{md}");
    assert!(md.contains("| rejected.nan_coordinate | 1 | 2 |"), "{md}");
}

// -----------------------------------------------------------------------------------------
// Property tests.

/// Checks what must hold for every successful load.
fn check_loaded(l: &LoadedOrders) {
    for r in l.reports() {
        assert!(r.is_balanced(), "{r}");
    }
    assert_eq!(l.orders_report.rows_accepted, l.orders.len() as u64);
    if let (Some(c), Some(r)) = (&l.couriers, &l.couriers_report) {
        assert_eq!(r.rows_accepted, c.len() as u64);
    }
    l.clone()
        .into_scenario("prop")
        .validate(0)
        .expect("loaded scenario is valid");
}

fn cell_strategy() -> impl Strategy<Value = String> {
    prop_oneof![
        4 => (-100i64..1100).prop_map(|v| v.to_string()),
        1 => (-100.0f64..1100.0).prop_map(|v| format!("{v:.3}")),
        1 => prop::sample::select(vec![
            "NaN", "inf", "-inf", "-1", "0", "1e12", "4294967296", "1000",
        ])
        .prop_map(str::to_string),
    ]
}

fn time_strategy() -> impl Strategy<Value = String> {
    prop_oneof![
        4 => (0u32..3000).prop_map(|v| v.to_string()),
        1 => (-5i64..5).prop_map(|v| v.to_string()),
        1 => Just("4294967296".to_string()),
        2 => (1u32..4, 0u32..24, 0u32..60, 0u32..60)
            .prop_map(|(d, h, m, s)| format!("2024-03-{d:02} {h:02}:{m:02}:{s:02}")),
    ]
}

fn row_strategy() -> impl Strategy<Value = String> {
    (
        0u64..12,
        time_strategy(),
        prop::collection::vec(cell_strategy(), 4),
        time_strategy(),
        cell_strategy(),
    )
        .prop_map(|(id, created, xy, deadline, fee)| {
            format!("{id},{created},{},{deadline},{fee}", xy.join(","))
        })
}

fn courier_row_strategy() -> impl Strategy<Value = String> {
    (
        0u64..6,
        time_strategy(),
        time_strategy(),
        cell_strategy(),
        cell_strategy(),
    )
        .prop_map(|(id, on, off, x, y)| format!("{id},{on},{off},{x},{y}"))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn random_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..300)) {
        for opts in [km_box(), CsvOrdersOptions::default()] {
            if let Ok(l) = load_orders_csv_bytes(Path::new("o.csv"), &bytes, None, &opts) {
                check_loaded(&l);
            }
        }
    }

    #[test]
    fn random_csv_like_bytes_never_panic(
        body in prop::collection::vec(
            prop::sample::select(b"0123456789,,,,..\n\n\r\"-: eNaif\xff\xc3".to_vec()),
            0..400,
        ),
        header in 0usize..2,
    ) {
        let mut bytes = if header == 0 { H.as_bytes().to_vec() } else { b"id,on,off,x,y\n".to_vec() };
        bytes.extend(&body);
        let orders = csv(&["1,600,1,1,900,900,640,5"]);
        for opts in [km_box(), CsvOrdersOptions::default()] {
            if let Ok(l) = load_orders_csv_bytes(Path::new("o.csv"), &bytes, None, &opts) {
                check_loaded(&l);
            }
            let couriers = Some((Path::new("c.csv"), bytes.as_slice()));
            if let Ok(l) = load_orders_csv_bytes(Path::new("o.csv"), &orders, couriers, &opts) {
                check_loaded(&l);
            }
        }
    }

    #[test]
    fn every_row_is_accounted_for(
        rows in prop::collection::vec(row_strategy(), 0..40),
        courier_rows in prop::collection::vec(courier_row_strategy(), 0..10),
        from_data in any::<bool>(),
    ) {
        let opts = if from_data { CsvOrdersOptions::default() } else { km_box() };
        let refs: Vec<&str> = rows.iter().map(String::as_str).collect();
        let orders = csv(&refs);
        let mut couriers = "id,on,off,x,y\n".to_string();
        for r in &courier_rows {
            couriers.push_str(r);
            couriers.push('\n');
        }
        let l = load_orders_csv_bytes(
            Path::new("o.csv"),
            &orders,
            Some((Path::new("c.csv"), couriers.as_bytes())),
            &opts,
        );
        // Coordinates up to 1e12 m from data can exceed the grid limit; nothing else fails.
        let l = match l {
            Err(e) if e.kind == LoadErrorKind::TooLarge && from_data => return Ok(()),
            other => other.expect("well-formed rows load"),
        };
        check_loaded(&l);
        prop_assert_eq!(l.orders_report.rows_read, rows.len() as u64);
        prop_assert_eq!(
            l.couriers_report.as_ref().map(|r| r.rows_read),
            Some(courier_rows.len() as u64)
        );
    }
}
