//! Prints how long the loaders take on the real files of `../shared/data` (the target: every MDRPLIB
//! instance and the OSM extract in under one second each). Run from the workspace root:
//! `cargo run --release -p urbanhuro-data --example load_timing [DATA_DIR]`.

use std::path::PathBuf;
use std::time::Instant;
use urbanhuro_data::{eleme, mdrplib, osm, weather};

fn main() {
    let dir = std::env::args()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("../shared/data"));
    if !dir.is_dir() {
        eprintln!("{} is absent; nothing to time", dir.display());
        return;
    }
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(dir.join("mdrplib/instances"))
        .map(|r| r.filter_map(|e| e.ok().map(|e| e.path())).collect())
        .unwrap_or_default();
    dirs.sort();
    let mut worst = (0.0f64, PathBuf::new());
    let t_all = Instant::now();
    for d in &dirs {
        let t = Instant::now();
        match mdrplib::load_mdrplib(d, &mdrplib::MdrpOptions::default()) {
            Ok(_) => {}
            Err(e) => eprintln!("{e}"),
        }
        let s = t.elapsed().as_secs_f64();
        if s > worst.0 {
            worst = (s, d.clone());
        }
    }
    println!(
        "mdrplib: {} instances in {:.3} s, slowest {:.4} s ({})",
        dirs.len(),
        t_all.elapsed().as_secs_f64(),
        worst.0,
        worst.1.display()
    );
    let t = Instant::now();
    let net = osm::load_osm(&dir.join("roads/shanghai_central.osm"));
    let load_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let v = net
        .as_ref()
        .ok()
        .and_then(|n| n.calibrated_courier_speed(300.0));
    println!(
        "osm: load {:.4} s, speed calibration {:.4} s ({v:?} m/min), {:?}",
        load_s,
        t.elapsed().as_secs_f64(),
        net.map(|n| n.stats)
    );
    let t = Instant::now();
    let _ = eleme::load_eleme(
        &dir.join("eleme-format-sample/orders.csv"),
        &eleme::ElemeOptions::default(),
    );
    println!("eleme sample: {:.4} s", t.elapsed().as_secs_f64());
    let t = Instant::now();
    if let Some(date) = weather::parse_date("2013-07-08") {
        let _ = weather::load_weather(
            &dir.join("weather/shanghai_hourly_2010_2015.csv"),
            date,
            1,
            &weather::WeatherOptions::default(),
        );
    }
    println!("weather: {:.4} s", t.elapsed().as_secs_f64());
}
