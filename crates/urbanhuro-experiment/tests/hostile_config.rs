//! Hostile experiment files and `--set` overrides (RELIABILITY.md, "Hostile inputs"): proptest
//! fuzzing of the TOML parser and the typed configuration (arbitrary bytes, mutated valid files,
//! random overrides), and tables of unknown keys and impossible values, each failing with a message
//! that names the key.
//!
//! Run: `cargo test --release -p urbanhuro-experiment --test hostile_config`.

#[path = "../../urbanhuro-data/tests/support/mod.rs"]
mod support;

use proptest::prelude::*;
use std::path::Path;
use support::{hostile, peak_heap, PeakAlloc, HEAP_LIMIT};
use urbanhuro_experiment::config::{ConfigFileError, ExperimentConfig};

#[global_allocator]
static ALLOC: PeakAlloc = PeakAlloc;

const MIN: &str = "[sweep]\nmodels = [\"fastd\"]\nrvs = [10]\nseeds = [1]\n";

fn parse(text: &str, overrides: &[&str]) -> Result<ExperimentConfig, ConfigFileError> {
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    ExperimentConfig::from_toml_str(text, Path::new("cfg/x.toml"), &o)
}

/// Every key with its default, as a valid file (the seed of the mutations).
fn resolved() -> String {
    parse(MIN, &[]).expect("MIN loads").resolved_toml()
}

/// What must hold for every parse: an error names the file (or the override), a success is
/// valid and survives its own `resolved.toml` unchanged; at most `HEAP_LIMIT` bytes of heap.
fn check(text: &str, overrides: &[&str]) {
    let (r, peak) = peak_heap(|| parse(text, overrides));
    assert!(peak <= HEAP_LIMIT, "parsing held {peak} bytes");
    match r {
        Ok(cfg) => {
            let again = parse(&cfg.resolved_toml(), &[])
                .unwrap_or_else(|e| panic!("resolved.toml does not load: {e}"));
            assert_eq!(again, cfg, "resolved.toml changes the configuration");
        }
        Err(e) => {
            let shown = e.to_string();
            match &e {
                ConfigFileError::Override { arg, .. } => {
                    assert!(overrides.contains(&arg.as_str()), "{shown}");
                    assert!(shown.starts_with(&format!("--set {arg}: ")), "{shown}");
                }
                ConfigFileError::Invalid { key, .. } => {
                    assert!(
                        !key.is_empty() && shown.contains(&format!("`{key}`")),
                        "{shown}"
                    );
                    assert!(shown.starts_with("cfg/x.toml: "), "{shown}");
                }
                _ => assert!(shown.starts_with("cfg/x.toml: "), "{shown}"),
            }
        }
    }
}

/// Dotted keys the overrides aim at, valid or not.
const KEYS: &[&str] = &[
    "name",
    "sim.duration_min",
    "sim.start_minute",
    "sim.courier_speed_m_per_min",
    "sim.rv_capacity",
    "sim.late_discount",
    "reward.nbr_weight",
    "sweep.rvs",
    "sweep.seeds",
    "sweep.models",
    "scenario.kind",
    "scenario.cell_m",
    "scenario.synthetic.days",
    "scenario.synthetic.orders_per_day",
    "scenario.synthetic.restaurants",
    "scenario.synthetic.width_m",
    "scenario.weather.date",
    "scenario.road_options.max_snap_m",
    "load.couriers_at_noon",
    "ksubmr",
    "sim",
    "sim.x.y",
    "",
    ".",
    "a..b",
];

/// Values for the overrides: numbers at and past every limit, wrong types, TOML fragments.
const VALUES: &[&str] = &[
    "0",
    "-1",
    "1",
    "60",
    "1e300",
    "nan",
    "inf",
    "-inf",
    "4294967295",
    "4294967296",
    "9223372036854775807",
    "18446744073709551616",
    "[]",
    "[-5]",
    "[1000000]",
    "[0, 1]",
    "\"fastd\"",
    "[\"nope\"]",
    "\"csv\"",
    "\"2013-02-30\"",
    "true",
    "{}",
    "{ a = 1 }",
    "[[1]]",
    "1\nother = 2",
    "\"unterminated",
    "=",
    "",
];

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn hostile_files_never_panic(data in hostile(resolved().into_bytes())) {
        // Bytes that are not UTF-8 are an I/O error of `load`, naming the file.
        match std::str::from_utf8(&data) {
            Ok(text) => check(text, &[]),
            Err(_) => {
                let dir = tempfile::tempdir().expect("tempdir");
                let path = dir.path().join("x.toml");
                std::fs::write(&path, &data).expect("write");
                let e = ExperimentConfig::load(&path, &[]).expect_err("not UTF-8");
                prop_assert!(e.to_string().starts_with(&path.display().to_string()), "{}", e);
            }
        }
    }

    #[test]
    fn hostile_overrides_never_panic(
        sets in prop::collection::vec(
            (prop::sample::select(KEYS), prop::sample::select(VALUES))
                .prop_map(|(k, v)| format!("{k}={v}")),
            1..4,
        ),
        garbage in "[ -~]{0,24}",
    ) {
        let mut all: Vec<&str> = sets.iter().map(String::as_str).collect();
        check(MIN, &all);
        all.push(&garbage);
        check(MIN, &all);
    }
}

/// Asserts that `text` with `overrides` fails naming `key`: as [`ConfigFileError::Invalid`] with
/// exactly that key when `exact`, else with a message containing it (serde's type errors).
fn fails_naming(text: &str, overrides: &[&str], key: &str, exact: bool) {
    let e = parse(text, overrides).expect_err(key);
    let shown = e.to_string();
    match &e {
        ConfigFileError::Invalid { key: k, .. } if exact => assert_eq!(k, key, "{shown}"),
        _ if exact => panic!("expected an invalid value for `{key}`, got {shown}"),
        _ => assert!(shown.contains(key), "expected `{key}` in: {shown}"),
    }
}

#[test]
fn unknown_keys_are_named() {
    let cases: &[(&str, &str)] = &[
        ("speeed = 3", "speeed"),
        ("[sim]\nspeeed = 3", "speeed"),
        ("[reward]\nregionl = true", "regionl"),
        ("[scenario]\ncel_m = 50", "cel_m"),
        ("[scenario.synthetic]\norders_per_dy = 5", "orders_per_dy"),
        ("[scenario.road_options]\nsnap = 1", "snap"),
        (
            "[scenario.weather]\nfile = \"w.csv\"\ndate = \"2013-07-08\"\nrain = 1",
            "rain",
        ),
        (
            "[scenario]\nkind = \"csv\"\n[scenario.csv]\norders = \"o.csv\"\nmargin = 1",
            "margin",
        ),
        ("[ksubmr]\nkk = 2", "kk"),
        ("[load]\ncouriers_at_noon = [10]\nseeds = [1]", "seeds"),
        ("[bogus]\nx = 1", "bogus"),
    ];
    for (extra, key) in cases {
        fails_naming(&format!("{MIN}{extra}\n"), &[], key, false);
    }
    // The same through --set.
    for set in [
        "sim.speeed=3",
        "scenario.synthetic.nope=1",
        "load.counts=[1]",
        "bogus.x=1",
    ] {
        let key = set
            .split('=')
            .next()
            .expect("key")
            .rsplit('.')
            .next()
            .expect("leaf");
        fails_naming(MIN, &[set], key, false);
    }
    fails_naming(
        "[sweep]\nmodels = [\"fastd\"]\nrvs = [1]\nseeds = [1]\nmodles = []\n",
        &[],
        "modles",
        false,
    );
}

/// Overrides that make one value impossible, each with the key its error must name.
const EXACT: &[(&str, &str)] = &[
    ("scenario.cell_m=0", "scenario.cell_m"),
    ("scenario.cell_m=-50", "scenario.cell_m"),
    ("scenario.cell_m=nan", "scenario.cell_m"),
    ("scenario.cell_m=inf", "scenario.cell_m"),
    ("sweep.rvs=[]", "sweep.rvs"),
    ("sweep.rvs=[1000000]", "sweep.rvs"),
    ("sweep.seeds=[]", "sweep.seeds"),
    ("sweep.models=[]", "sweep.models"),
    ("sweep.models=[\"nope\"]", "sweep.models"),
    ("sim.duration_min=0", "sim.duration_min"),
    ("sim.duration_min=5270401", "sim.duration_min"),
    ("sim.start_minute=2147483000", "sim.duration_min"),
    (
        "sim.courier_speed_m_per_min=0",
        "sim.courier_speed_m_per_min",
    ),
    ("sim.rv_speed_m_per_min=-1", "sim.rv_speed_m_per_min"),
    ("sim.courier_capacity=0", "sim.courier_capacity"),
    ("sim.rv_capacity=0", "sim.rv_capacity"),
    ("sim.late_discount=1.5", "sim.late_discount"),
    ("reward.nbr_weight=-1", "reward.nbr_weight"),
    ("reward.penalty_per_order=nan", "reward.penalty_per_order"),
    ("scenario.synthetic.days=0", "scenario.synthetic.days"),
    ("scenario.synthetic.days=100000", "scenario.synthetic.days"),
    (
        "scenario.synthetic.restaurants=0",
        "scenario.synthetic.restaurants",
    ),
    (
        "scenario.synthetic.restaurants=4000000000",
        "scenario.synthetic.restaurants",
    ),
    (
        "scenario.synthetic.width_m=-5",
        "scenario.synthetic.width_m",
    ),
    (
        "scenario.synthetic.width_m=1e9",
        "scenario.synthetic.width_m",
    ),
    (
        "scenario.couriers.couriers_at_noon=4000000000",
        "scenario.couriers.couriers_at_noon",
    ),
    (
        "scenario.couriers.on_duty_by_hour=[1,2,3]",
        "scenario.couriers.on_duty_by_hour",
    ),
    (
        "scenario.couriers.on_duty_by_hour=[1,2,3,4,5,6,7,8,9,10,11,-12,13,14,15,16,17,18,19,20,21,22,23,24]",
        "scenario.couriers.on_duty_by_hour",
    ),
    (
        "scenario.preparation.quantiles_min=[[0.0,nan],[1.0,5.0]]",
        "scenario.preparation.quantiles_min",
    ),
    (
        "scenario.preparation.reach_min=-1",
        "scenario.preparation.reach_min",
    ),
    (
        "sim.overdue_penalty=nan",
        "sim.overdue_penalty",
    ),
    (
        "scenario.road_options.max_snap_m=-1",
        "scenario.road_options.max_snap_m",
    ),
    (
        "scenario.road_options.max_snap_m=nan",
        "scenario.road_options.max_snap_m",
    ),
    (
        "train.street_spacings_m=[200.0,-1.0]",
        "train.street_spacings_m",
    ),
    (
        "train.street_spacings_m=[nan]",
        "train.street_spacings_m",
    ),
    ("load.couriers_at_noon=[]", "load.couriers_at_noon"),
    ("load.couriers_at_noon=[0]", "load.couriers_at_noon"),
    ("load.couriers_at_noon=[4000000000]", "load.couriers_at_noon"),
    ("load.couriers_at_noon=[10,10]", "load.couriers_at_noon"),
];

#[test]
fn impossible_values_name_the_key() {
    let exact = EXACT;
    for (set, key) in exact {
        fails_naming(MIN, &[set], key, true);
    }
    // Unknown names of a choice: serde's error, which names the key.
    for (set, key) in [
        (
            "scenario.preparation.mode=\"sometimes\"",
            "scenario.preparation.mode",
        ),
        ("baselines.rules=\"strict\"", "baselines.rules"),
    ] {
        fails_naming(MIN, &[set], key, false);
    }
    // Two keys together.
    fails_naming(
        MIN,
        &[
            "scenario.synthetic.days=2",
            "scenario.synthetic.orders_per_day=4000000000",
        ],
        "scenario.synthetic.orders_per_day",
        true,
    );
    fails_naming(
        MIN,
        &["sim.start_minute=5270000", "sim.duration_min=1440"],
        "sim.duration_min",
        true,
    );
    // File sources.
    fails_naming(MIN, &["scenario.kind=\"csv\""], "scenario.csv", true);
    let csv = "[scenario]\nkind = \"csv\"\n[scenario.csv]\norders = \"o.csv\"\n";
    fails_naming(
        &format!("{MIN}{csv}"),
        &["scenario.csv.margin_m=-1"],
        "scenario.csv.margin_m",
        true,
    );
    fails_naming(
        &format!("{MIN}{csv}"),
        &["scenario.couriers.orders_per_courier_at_peak=0"],
        "scenario.couriers.orders_per_courier_at_peak",
        true,
    );
    fails_naming(
        &format!("{MIN}{csv}"),
        &["scenario.couriers.orders_per_courier_at_peak=1e-300"],
        "scenario.couriers.orders_per_courier_at_peak",
        true,
    );
    fails_naming(
        &format!("{MIN}{csv}"),
        &["scenario.couriers.couriers_at_noon=2000000"],
        "scenario.couriers.couriers_at_noon",
        true,
    );
    let weather = "[scenario.weather]\nfile = \"w.csv\"\ndate = \"2013-07-08\"\n";
    fails_naming(
        &format!("{MIN}{weather}"),
        &["scenario.weather.date=\"2013-02-30\""],
        "scenario.weather.date",
        true,
    );
    fails_naming(
        &format!("{MIN}{weather}"),
        &["scenario.weather.rain_speed_factor=2"],
        "scenario.weather.rain_speed_factor",
        true,
    );
    // Type errors name the key in serde's words: a negative fleet, a fractional count.
    fails_naming(MIN, &["sweep.rvs=[-5]"], "rvs", false);
    fails_naming(MIN, &["scenario.synthetic.days=1.5"], "days", false);
    fails_naming(MIN, &["sim.duration_min=-60"], "duration_min", false);
    // The limits themselves load.
    parse(
        MIN,
        &[
            "sweep.rvs=[100000]",
            "sim.start_minute=0",
            "sim.duration_min=5270400",
        ],
    )
    .expect("at the limits");
}

#[test]
fn malformed_overrides_name_the_argument() {
    for set in [
        "noequals",
        "=5",
        "sim..x=1",
        ".x=1",
        "sim.=1",
        "sim.duration_min=1\nname = \"x\"",
    ] {
        let e = parse(MIN, &[set]).expect_err(set);
        assert!(matches!(e, ConfigFileError::Override { .. }), "{set}: {e}");
        assert!(e.to_string().starts_with(&format!("--set {set}: ")), "{e}");
    }
    // A value that is not TOML is a bare string (then typed like the file).
    fails_naming(MIN, &["sim.duration_min=sixty"], "duration_min", false);
    let c = parse(MIN, &["name=a b"]).expect("bare string");
    assert_eq!(c.name, "a b");
}

#[test]
fn deep_nesting_is_an_error_not_a_stack_overflow() {
    for depth in [1_000usize, 100_000] {
        let arrays = format!("x = {}{}\n", "[".repeat(depth), "]".repeat(depth));
        let tables = format!("x = {}1{}\n", "{ a = ".repeat(depth), " }".repeat(depth));
        for text in [arrays, tables] {
            let (r, peak) = peak_heap(|| parse(&format!("{MIN}{text}"), &[]));
            assert!(r.is_err());
            assert!(peak <= HEAP_LIMIT, "{peak}");
        }
    }
}
