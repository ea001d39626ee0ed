//! The generated Ele.me-format day: the loader reads it, its report accounts for every
//! injected fault under the rule meant for it, the accepted day keeps the published
//! statistics, and one seed gives one file.

use std::path::Path;
use urbanhuro_data::eleme::{load_eleme_bytes, ElemeOptions};
use urbanhuro_data::eleme_gen::{eleme_day, FaultRates};
use urbanhuro_data::synthetic::SyntheticConfig;

#[test]
fn the_loader_accounts_for_every_injected_fault() {
    let day = eleme_day(
        &SyntheticConfig::default(),
        28_194,
        "2024-03-15",
        7,
        &FaultRates::default(),
    )
    .unwrap();
    assert_eq!(day.orders, 28_194);
    assert_eq!(day.rows, 28_194 + day.faults["duplicate"]);
    assert!(day.faults.values().all(|&k| k > 0), "{:?}", day.faults);
    let loaded = load_eleme_bytes(
        Path::new("generated.csv"),
        day.csv.as_bytes(),
        &ElemeOptions::default(),
    )
    .unwrap();
    let rep = &loaded.orders_report;
    rep.check().unwrap();
    let rule = |k: &str| rep.rules.get(k).copied().unwrap_or(0) as usize;
    assert_eq!(rep.rows_read as usize, day.rows);
    assert_eq!(rule("rejected.duplicate_row"), day.faults["duplicate"]);
    assert_eq!(rule("rejected.clamped_coordinate"), day.faults["clamped"]);
    assert_eq!(rule("rejected.far_outlier"), day.faults["far_outlier"]);
    assert_eq!(rule("repaired.fee_outlier"), day.faults["fee_outlier"]);
    assert_eq!(
        rule("repaired.promised_too_short"),
        day.faults["promised_zero"]
    );
    assert_eq!(
        rule("repaired.promised_too_long"),
        day.faults["promised_too_long"]
    );
    assert!(rule("note.pickup_equals_dropoff") >= day.faults["pickup_is_dropoff"]);
    assert!(rule("repaired.unsorted_times") > 0, "the rows are shuffled");
    let kept = 28_194 - day.faults["clamped"] - day.faults["far_outlier"];
    assert_eq!(loaded.orders.len(), kept);
    // The busiest hour is 11:00, as in the real export (7,735 of 28,194 orders).
    let mut hours = [0usize; 24];
    for o in &loaded.orders {
        hours[(o.created / 60 % 24) as usize] += 1;
    }
    assert_eq!(hours.iter().enumerate().max_by_key(|h| h.1).unwrap().0, 11);
    assert!((7_600..=7_800).contains(&hours[11]), "{}", hours[11]);
}

#[test]
fn one_seed_one_file_and_no_faults_when_asked() {
    let cfg = SyntheticConfig::default();
    let a = eleme_day(&cfg, 2_000, "2024-03-15", 3, &FaultRates::default()).unwrap();
    let b = eleme_day(&cfg, 2_000, "2024-03-15", 3, &FaultRates::default()).unwrap();
    assert_eq!(a, b);
    assert_ne!(
        a.csv,
        eleme_day(&cfg, 2_000, "2024-03-15", 4, &FaultRates::default())
            .unwrap()
            .csv
    );
    let clean = eleme_day(&cfg, 2_000, "2024-03-15", 3, &FaultRates::none()).unwrap();
    assert_eq!(clean.rows, 2_000);
    let loaded = load_eleme_bytes(
        Path::new("clean.csv"),
        clean.csv.as_bytes(),
        &ElemeOptions::default(),
    )
    .unwrap();
    assert_eq!(loaded.orders.len(), 2_000);
    let r = &loaded.orders_report.rules;
    assert!(
        r.keys().all(|k| k == "note.pickup_equals_dropoff"),
        "a clean day trips no rule but same-cell trips: {r:?}"
    );
}
