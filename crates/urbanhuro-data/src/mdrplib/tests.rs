//! Tests of the MDRPLIB loader ([`super`]).

use super::*;
use crate::table::parse_table;

const PARAMS: &str = "meters_per_minute\tpickup service minutes\tdropoff service minutes\ttarget click-to-door\tmaximum click-to-door\tpay per order\tguaranteed pay per hour\n320\t4\t4\t40\t90\t10\t15\n";

fn instance(files: &[(&str, &str)]) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let mut all: HashMap<&str, &str> = [
        ("instance_parameters.txt", PARAMS),
        ("restaurants.txt", "restaurant\tx\ty\nr1\t1000\t1000\nr2\t2000\t1500\n"),
        (
            "orders.txt",
            "order\tx\ty\tplacement_time\trestaurant\tready_time\n\
             o1\t1500\t1200\t600\tr1\t615\n\
             o2\t2500\t2000\t590\tr2\t600\n\
             o3\t1010\t1010\t620\tr1\t610\n",
        ),
        (
            "couriers.txt",
            "courier\tx\ty\ton_time\toff_time\nc1\t1100\t1100\t500\t800\nc2\t2100\t1400\t550\t700\n",
        ),
        (
            "instance_characteristics.txt",
            "number of orders: 3\nnumber of restaurants: 2\nnumber of couriers: 2\n",
        ),
    ]
    .into_iter()
    .collect();
    for (k, v) in files {
        all.insert(k, v);
    }
    for (k, v) in all {
        if !v.is_empty() {
            std::fs::write(dir.path().join(k), v).unwrap();
        }
    }
    dir
}

fn check(l: &LoadedMdrp) {
    for r in l.reports() {
        r.check().unwrap();
    }
    let mut s = l.loaded.clone().into_scenario("t");
    s.rv_starts.clear();
    s.validate(0).unwrap();
}

#[test]
fn small_instance_loads_everything() {
    let d = instance(&[]);
    let l = load_mdrplib(d.path(), &MdrpOptions::default()).unwrap();
    check(&l);
    let o = &l.loaded.orders;
    assert_eq!(o.len(), 3);
    assert_eq!(o[0].id, 2);
    assert_eq!(
        (o[0].created, o[0].ready, o[0].deadline, o[0].fee),
        (590, 600, 630, 10.0)
    );
    let r = &l.loaded.orders_report;
    assert_eq!(r.repaired(rules::UNSORTED_TIMES), 1);
    assert_eq!(r.repaired(rules::READY_BEFORE_CREATION), 1);
    assert_eq!(r.noted(rules::PICKUP_EQUALS_DROPOFF), 1);
    let c = l.loaded.couriers.as_ref().unwrap();
    assert_eq!(c.len(), 2);
    assert_eq!((c[1].id, c[1].on, c[1].off), (2, 550, 700));
    assert!(l.characteristics_mismatches.is_empty());
    assert_eq!(l.overrides.courier_speed_m_per_min, Some(320.0));
    assert_eq!(l.overrides.max_wait_min, Some(50));
    assert_eq!(l.overrides.pickup_service_min, Some(4));
    // Box = data bounds + 200 m.
    assert_eq!((l.loaded.bbox.min_x, l.loaded.bbox.max_x), (800.0, 2700.0));
    // Distance fees keep the mean at the pay per order.
    let opts = MdrpOptions {
        fee: MdrpFee::Distance,
        ..MdrpOptions::default()
    };
    let l = load_mdrplib(d.path(), &opts).unwrap();
    let mean: f64 = l.loaded.orders.iter().map(|o| o.fee).sum::<f64>() / 3.0;
    assert!((mean - 10.0).abs() < 1e-9);
}

#[test]
fn bad_rows_are_counted() {
    let d = instance(&[
        (
            "orders.txt",
            "order\tx\ty\tplacement_time\trestaurant\tready_time\n\
             o1\t1500\t1200\t600\tr1\t615\n\
             o1\t1500\t1200\t600\tr1\t615\n\
             o3\tNaN\t1200\t600\tr1\t615\n\
             o4\t1500\t1200\t-5\tr1\t615\n\
             o5\t1500\t1200\t600.5\tr9\t615\n\
             o6\t1500\t1200\t600.5\tr2\t615\n",
        ),
        (
            "couriers.txt",
            "courier\tx\ty\ton_time\toff_time\nc1\t1100\t1100\t500\t400\nc2\t2100\t1400\t550\t700\nc2\t2100\t1400\t550\t700\n",
        ),
        ("instance_characteristics.txt", "number of orders: 5\n"),
    ]);
    let l = load_mdrplib(d.path(), &MdrpOptions::default()).unwrap();
    check(&l);
    let r = &l.loaded.orders_report;
    assert_eq!((r.rows_read, r.rows_accepted), (6, 2));
    assert_eq!(r.rejected(rules::DUPLICATE_ID), 1);
    assert_eq!(r.rejected(rules::NAN_COORDINATE), 1);
    assert_eq!(r.rejected(rules::TIME_OUT_OF_RANGE), 1);
    assert_eq!(r.rejected(rules::UNKNOWN_RESTAURANT), 1);
    assert_eq!(r.repaired(rules::FRACTIONAL_TIME), 1);
    let c = l.loaded.couriers_report.as_ref().unwrap();
    assert_eq!(c.rejected(rules::SHIFT_ENDS_BEFORE_START), 1);
    assert_eq!(c.rejected(rules::DUPLICATE_ID), 1);
    assert_eq!(l.characteristics_mismatches.len(), 1);
    // Explicit box.
    let opts = MdrpOptions {
        bbox: BoxSpec::metres(0.0, 0.0, 1900.0, 2000.0),
        ..MdrpOptions::default()
    };
    let l = load_mdrplib(d.path(), &opts).unwrap();
    check(&l);
    assert_eq!(l.restaurants_report.rejected(rules::OUT_OF_BOX), 1);
    assert_eq!(
        l.loaded
            .couriers_report
            .as_ref()
            .unwrap()
            .rejected(rules::OUT_OF_BOX),
        1
    );
}

#[test]
fn structural_faults_name_file_line_column() {
    let d = instance(&[("couriers.txt", "")]);
    let e = load_mdrplib(d.path(), &MdrpOptions::default()).unwrap_err();
    assert_eq!(e.kind, LoadErrorKind::Io);
    assert!(e.file.ends_with("couriers.txt"), "{e}");
    let d = instance(&[(
        "orders.txt",
        "order\tx\ty\tplacement_time\trestaurant\tready_time\no1\t1\t2\t3\tr1\n",
    )]);
    let e = load_mdrplib(d.path(), &MdrpOptions::default()).unwrap_err();
    assert_eq!((e.kind, e.line), (LoadErrorKind::FieldCount, Some(2)));
    let d = instance(&[(
        "orders.txt",
        "order\tx\ty\tplacement_time\trestaurant\tready_time\no1\t1\tabc\t3\tr1\t4\n",
    )]);
    let e = load_mdrplib(d.path(), &MdrpOptions::default()).unwrap_err();
    assert_eq!(e.kind, LoadErrorKind::Unparsable);
    assert_eq!((e.line, e.column.as_deref()), (Some(2), Some("y")));
    let d = instance(&[("restaurants.txt", "name\tx\ty\nr1\t1\t1\n")]);
    let e = load_mdrplib(d.path(), &MdrpOptions::default()).unwrap_err();
    assert_eq!(e.kind, LoadErrorKind::MissingColumn);
    assert_eq!(e.column.as_deref(), Some("restaurant"));
    let d = instance(&[(
        "instance_parameters.txt",
        "a b c d e f g\n0 4 4 40 90 10 15\n",
    )]);
    let e = load_mdrplib(d.path(), &MdrpOptions::default()).unwrap_err();
    assert_eq!(e.kind, LoadErrorKind::Config);
    let d = instance(&[("instance_parameters.txt", "a b c\n1 2 3\n")]);
    let e = load_mdrplib(d.path(), &MdrpOptions::default()).unwrap_err();
    assert_eq!(e.kind, LoadErrorKind::Config);
    let e = load_mdrplib(Path::new("/nonexistent/instance"), &MdrpOptions::default()).unwrap_err();
    assert_eq!(e.kind, LoadErrorKind::Io);
    let e = parse_table(Path::new("x.txt"), b"a\tb\n1\t\xff\n")
        .err()
        .unwrap();
    assert_eq!((e.kind, e.line), (LoadErrorKind::InvalidUtf8, Some(2)));
    assert_eq!(e.column.as_deref(), Some("b"));
    let e = parse_table(Path::new("x.txt"), b"a b  c\n1 2\xff 3\n")
        .err()
        .unwrap();
    assert_eq!((e.line, e.column.as_deref()), (Some(2), Some("b")));
    let e = parse_table(Path::new("x.txt"), b"a b  c\n1 2 \xff3\n")
        .err()
        .unwrap();
    assert_eq!(e.column.as_deref(), Some("c"));
}

#[test]
fn random_tables_never_panic() {
    let mut x: u64 = 0x1234_5678_9abc_def1;
    for len in 0..300 {
        let mut b = b"order\tx\ty\tplacement_time\trestaurant\tready_time\n".to_vec();
        for _ in 0..len {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            b.push(b"0123456789\t\n.-r1o "[(x % 18) as usize]);
        }
        let s = String::from_utf8_lossy(&b).into_owned();
        let d = instance(&[("orders.txt", &s)]);
        if let Ok(l) = load_mdrplib(d.path(), &MdrpOptions::default()) {
            check(&l);
        }
    }
}
