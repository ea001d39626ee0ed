//! Tests of the scenario builder.

use super::*;
use crate::config::scenario::CourierRouting;
use std::path::PathBuf;

fn cfg(text: &str) -> ExperimentConfig {
    let base = "[sweep]\nmodels = [\"fastd\"]\nrvs = [5]\nseeds = [1]\n";
    ExperimentConfig::from_toml_str(&format!("{base}{text}"), Path::new("x.toml"), &[])
        .unwrap_or_else(|e| panic!("{e}"))
}

/// The scenario of the experiment `text`, built for seed 2 and checked valid for 4 robots.
fn built(text: &str) -> BuiltScenario {
    let b = build_scenario_with_report(&cfg(text), 2, 4).unwrap();
    b.scenario.validate(4).unwrap();
    b
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

const OSM: &str = "<osm><bounds minlat=\"31.229\" minlon=\"121.469\" maxlat=\"31.241\" maxlon=\"121.481\"/>\
<node id=\"1\" lat=\"31.230\" lon=\"121.470\"/><node id=\"2\" lat=\"31.230\" lon=\"121.480\"/>\
<node id=\"3\" lat=\"31.240\" lon=\"121.480\"/><node id=\"4\" lat=\"31.240\" lon=\"121.470\"/>\
<way id=\"1\"><nd ref=\"1\"/><nd ref=\"2\"/><nd ref=\"3\"/><nd ref=\"4\"/><nd ref=\"1\"/><tag k=\"highway\" v=\"residential\"/></way></osm>";

fn weather_csv() -> String {
    let mut s = "No,year,month,day,hour,season,PM_US Post,DEWP,HUMI,PRES,TEMP,cbwd,Iws,precipitation,Iprec\n".to_string();
    for h in 0..24 {
        let p = match h {
            12 => "9.0",
            13 => "NA",
            14 => "1.0",
            _ => "0",
        };
        s += &format!("{h},2013,7,8,{h},1,NA,1,50,1000,20,NE,3,{p},0\n");
    }
    s
}

/// A partial extract: orders beyond the extract's box are kept on the open grid by default
/// (robots may go there, couriers move at the open grid's speed), rejected with
/// `outside = "reject"`; a run on the kept day accounts for every order.
#[test]
fn partial_extract_keeps_the_day_on_the_open_grid() {
    let d = tempfile::tempdir().unwrap();
    let r = write(d.path(), "roads.osm", OSM);
    let mut text = "id,created,pickup_x,pickup_y,dropoff_x,dropoff_y,deadline,fee\n".to_string();
    // Ten orders inside the extract (the box centre is 2,500 m, 2,500 m), ten far outside.
    for i in 0..10 {
        text += &format!("{i},{},2030,2500,2500,1950,{},5\n", 600 + i, 660 + i);
        text += &format!(
            "{},{},300,300,4700,{},{},5\n",
            100 + i,
            600 + i,
            4000 + 50 * i,
            700 + i
        );
    }
    let csv = write(d.path(), "o.csv", &text);
    let config = |outside: &str| {
        cfg(&format!(
            "[scenario]\nkind = \"csv\"\nroads = {:?}\n[scenario.csv]\norders = {:?}\n\
             bbox_m = [0.0, 0.0, 5000.0, 5000.0]\n[scenario.couriers]\ncouriers_at_noon = 10\n\
             [scenario.road_options]\nmax_snap_m = 300.0\noutside = \"{outside}\"\n",
            r.display().to_string(),
            csv.display().to_string()
        ))
    };
    let open = config("open_grid");
    let b = build_scenario_with_report(&open, 1, 4).unwrap();
    b.scenario.validate(4).unwrap();
    assert_eq!(b.scenario.orders.len(), 20);
    let snap = b.inputs.reports.last().unwrap();
    assert_eq!(
        snap.rules.get("note.outside_extract"),
        Some(&10),
        "{snap:?}"
    );
    let g = &b.scenario.grid;
    let corner = g.cell_of_point(300.0, 300.0).unwrap();
    assert!(
        g.rv_accessible(corner),
        "robots may use the open grid outside"
    );
    let far = b.scenario.orders.iter().find(|o| o.id == 100).unwrap();
    assert_eq!(far.pickup, corner, "a point outside is not snapped");
    let roads = g.courier_roads.as_ref().unwrap();
    assert!(roads.move_speed(corner, urbanhuro_sim::Dir::ALL[0]) > roads.offroad_m_per_min as f64);
    let recs = crate::runner::run_sweep(&open, 1, &crate::runner::Quiet).unwrap();
    assert_eq!(recs[0].outcome.metrics.orders_created, 20);
    // Routes by table (the extract inside the open grid), or by A* with a limit of 0: the
    // same travel times.
    assert!(roads.table.is_some() && g.rv_table.is_some());
    let mut no_tables = open.clone();
    no_tables.scenario.road_options.route_table_max_cells = 0;
    let bn = build_scenario_with_report(&no_tables, 1, 4).unwrap();
    let gn = &bn.scenario.grid;
    assert!(gn.courier_roads.as_ref().unwrap().table.is_none() && gn.rv_table.is_none());
    assert!(bn
        .inputs
        .notes
        .iter()
        .any(|n| n.contains("courier routes by A*")));
    let (a, c) = (corner, far.dropoff);
    let (t, s) = (
        g.courier_cost(a, c, 250.0).unwrap(),
        gn.courier_cost(a, c, 250.0).unwrap(),
    );
    assert!((t - s).abs() <= 1e-9 * s, "{t} vs {s}");
    let reject = config("reject");
    let b = build_scenario_with_report(&reject, 1, 4).unwrap();
    assert_eq!(b.scenario.orders.len(), 10);
    let snap = b.inputs.reports.last().unwrap();
    assert_eq!(
        snap.rules.get("rejected.off_road_network"),
        Some(&10),
        "{snap:?}"
    );
    // Rejected while snapping, the orders keep their lines in the orders file (the far
    // orders are every second data row, from line 3).
    assert!(snap.file.contains("o.csv (snapped to "), "{}", snap.file);
    assert_eq!(
        snap.example_lines.get("rejected.off_road_network"),
        Some(&vec![3, 5, 7, 9, 11]),
        "{snap:?}"
    );
    assert!(!b.scenario.grid.rv_accessible(corner));
}

#[test]
fn eleme_with_roads_and_weather() {
    let d = tempfile::tempdir().unwrap();
    let mut orders = "amt,fee,p_t,shop_long,shop_lat,user_long,user_lat,create,hour\n".to_string();
    for i in 0..40 {
        orders += &format!(
            "20,5,1800,121.47{},31.23{}1,121.4{}5,31.23{}9,2024-05-16 11:{:02}:00,11\n",
            i % 10,
            i % 10,
            7 + i % 2,
            (i + 3) % 10,
            i
        );
    }
    let o = write(d.path(), "orders.csv", &orders);
    let r = write(d.path(), "roads.osm", OSM);
    let w = write(d.path(), "w.csv", &weather_csv());
    let c = cfg(&format!(
        "[scenario]\nkind = \"eleme\"\nroads = {:?}\n[scenario.eleme]\norders = {:?}\n\
         [scenario.weather]\nfile = {:?}\ndate = \"2013-07-08\"\n",
        r.display().to_string(),
        o.display().to_string(),
        w.display().to_string()
    ));
    let b = build_scenario_with_report(&c, 1, 5).unwrap();
    let s = &b.scenario;
    s.validate(5).unwrap();
    assert!(s.grid.has_closed_cells());
    assert!(!s.couriers.is_empty());
    for o in &s.orders {
        assert!(s.grid.rv_accessible(o.pickup) && s.grid.rv_accessible(o.dropoff));
    }
    assert_eq!(b.inputs.reports.len(), 4, "{:?}", b.inputs.reports);
    // Couriers are routed on the roads by default; "calibrated" gives one open-grid speed.
    let roads = s
        .grid
        .courier_roads
        .as_ref()
        .expect("courier roads by default");
    assert!(roads.road_moves() > 0);
    assert!(b.inputs.sim_overrides.courier_speed_m_per_min.is_none());
    assert!(b
        .inputs
        .notes
        .iter()
        .any(|n| n.contains("couriers routed on the road graph")));
    let mut cal = c.clone();
    cal.scenario.road_options.courier_routing = CourierRouting::Calibrated;
    let bc = build_scenario_with_report(&cal, 1, 5).unwrap();
    assert!(bc.scenario.grid.courier_roads.is_none());
    assert!(bc.inputs.sim_overrides.courier_speed_m_per_min.is_some());
    assert!(s.environment.rv_grounded(12 * 60));
    assert_eq!(s.environment.speed_factor(13 * 60), 0.7);
    assert_eq!(s.environment.speed_factor(14 * 60), 0.85);
    // Same seed, same scenario; smaller fleets are prefixes.
    let b2 = build_scenario_with_report(&c, 1, 3).unwrap();
    assert_eq!(b2.scenario.rv_starts[..], s.rv_starts[..3]);
    let out = tempfile::tempdir().unwrap();
    b.inputs.write(out.path()).unwrap();
    let md = std::fs::read_to_string(out.path().join("load_report.md")).unwrap();
    assert!(
        md.contains("(snapped to ") && md.contains("### Weather"),
        "{md}"
    );
    assert!(out.path().join("weather.csv").is_file());
    let json = std::fs::read_to_string(out.path().join("load_report.json")).unwrap();
    assert!(json.contains("rows_read"));
    // The resolved config round-trips.
    let again =
        ExperimentConfig::from_toml_str(&c.resolved_toml(), Path::new("r.toml"), &[]).unwrap();
    assert_eq!(again.scenario, c.scenario);
}

#[test]
fn mdrplib_overrides_and_csv_without_couriers() {
    let d = tempfile::tempdir().unwrap();
    let inst = d.path().join("inst");
    std::fs::create_dir(&inst).unwrap();
    write(
        &inst,
        "instance_parameters.txt",
        "a\tb\tc\td\te\tf\tg\n320\t4\t4\t40\t90\t10\t15\n",
    );
    write(
        &inst,
        "restaurants.txt",
        "restaurant\tx\ty\nr1\t1000\t1000\n",
    );
    write(
        &inst,
        "orders.txt",
        "order\tx\ty\tplacement_time\trestaurant\tready_time\no1\t1500\t1200\t600\tr1\t615\n",
    );
    write(
        &inst,
        "couriers.txt",
        "courier\tx\ty\ton_time\toff_time\nc1\t1100\t1100\t500\t800\n",
    );
    let text = format!(
        "[scenario]\nkind = \"mdrplib\"\n[scenario.mdrplib]\ninstance = {:?}\n",
        inst.display().to_string()
    );
    let (b, c) = (built(&text), cfg(&text));
    assert_eq!(b.scenario.couriers.len(), 1);
    assert_eq!(b.inputs.sim_overrides.courier_speed_m_per_min, Some(320.0));
    assert_eq!(b.inputs.reports.len(), 3);
    // resolved.toml is the configuration that ran: the instance's speed, not the default,
    // and rerunning it runs the same configuration again.
    let recs = crate::runner::run_sweep(&c, 1, &crate::runner::Quiet).unwrap();
    let out = d.path().join("out");
    crate::records::write_all(&out, &c, &recs).unwrap();
    let text = std::fs::read_to_string(out.join(crate::records::RESOLVED_TOML)).unwrap();
    let ran = ExperimentConfig::from_toml_str(&text, Path::new("r.toml"), &[]).unwrap();
    assert_eq!(ran.sim.courier_speed_m_per_min, 320.0);
    assert_ne!(c.sim.courier_speed_m_per_min, 320.0);
    let again = crate::runner::run_sweep(&ran, 1, &crate::runner::Quiet).unwrap();
    // Everything but the wall time.
    let no_wall = |r: &[crate::runner::RunRecord]| {
        let text = crate::records::summary_csv(r);
        let rows: Vec<Vec<&str>> = text.lines().map(|l| l.split(',').collect()).collect();
        let w = rows[0].iter().position(|c| *c == "wall_s").unwrap();
        rows.iter()
            .map(|row| [&row[..w], &row[w + 1..]].concat().join(","))
            .collect::<Vec<_>>()
    };
    assert_eq!(no_wall(&again), no_wall(&recs));
    let csv = write(
        d.path(),
        "o.csv",
        "id,created,pickup_x,pickup_y,dropoff_x,dropoff_y,deadline,fee\n1,600,0,0,900,900,640,5\n2,610,100,100,300,300,650,5\n",
    );
    let b = built(&format!(
        "[scenario]\nkind = \"csv\"\n[scenario.csv]\norders = {:?}\n[scenario.couriers]\ncouriers_at_noon = 10\n",
        csv.display().to_string()
    ));
    assert!(!b.scenario.couriers.is_empty());
    assert!(b.inputs.sim_overrides.is_empty());
    // Roads on a metre scenario: centred on the box.
    let r = write(d.path(), "roads.osm", OSM);
    let b = built(&format!(
        "[scenario]\nkind = \"csv\"\nroads = {:?}\n[scenario.csv]\norders = {:?}\n\
         [scenario.road_options]\nmax_snap_m = 5000.0\ncourier_routing = \"grid\"\n",
        r.display().to_string(),
        csv.display().to_string()
    ));
    assert!(b.scenario.grid.has_closed_cells());
    assert!(b.inputs.sim_overrides.is_empty());
}

#[test]
fn config_errors_are_clear() {
    // A source kind without its section and a bad weather date fail when the file loads.
    let load_err = |text: &str| {
        let base = "[sweep]\nmodels = [\"fastd\"]\nrvs = [5]\nseeds = [1]\n";
        ExperimentConfig::from_toml_str(&format!("{base}{text}"), Path::new("x.toml"), &[])
            .unwrap_err()
            .to_string()
    };
    let e = load_err("[scenario]\nkind = \"eleme\"\n");
    assert!(
        e.contains("[scenario.eleme]") && e.contains("x.toml"),
        "{e}"
    );
    let c = cfg("[scenario]\nkind = \"csv\"\n[scenario.csv]\norders = \"/nonexistent.csv\"\n");
    let e = build_scenario_with_report(&c, 1, 1)
        .unwrap_err()
        .to_string();
    assert!(e.contains("/nonexistent.csv"), "{e}");
    let e = ExperimentConfig::from_toml_str(
        "[sweep]\nmodels = [\"fastd\"]\nrvs = [5]\nseeds = [1]\n[scenario.eleme]\norders = \"x\"\nbogus = 1\n",
        Path::new("x.toml"),
        &[],
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("bogus"), "{e}");
    let e = load_err("[scenario.weather]\nfile = \"w.csv\"\ndate = \"2013-02-30\"\n");
    assert!(e.contains("scenario.weather.date"), "{e}");
}

#[test]
fn synthetic_city_is_the_generator_plus_drawn_preparation() {
    let city = "[scenario.synthetic]\nsensing_width_m = 0.0\nsensing_height_m = 0.0\nwidth_m = 3000.0\nheight_m = 3000.0\norders_per_day = 300\nrestaurants = 20\nhotspots = 3\n[scenario.couriers]\ncouriers_at_noon = 20\n";
    let c = cfg(&format!("{city}[scenario.preparation]\nmode = \"none\"\n"));
    let b = build_scenario_with_report(&c, 4, 6).unwrap();
    let direct = urbanhuro_data::synthetic::generate(
        &c.scenario.synthetic,
        &c.scenario.couriers,
        50.0,
        4,
        6,
    )
    .unwrap();
    assert_eq!(b.scenario, direct);
    assert!(b.inputs.reports.is_empty());
    // By default the synthetic city (no ready times of its own) gets drawn preparation.
    let d = build_scenario_with_report(&cfg(city), 4, 6).unwrap();
    assert_eq!(d.scenario.couriers, direct.couriers);
    let waits = d
        .scenario
        .orders
        .iter()
        .filter(|o| o.ready > o.created)
        .count();
    assert!(waits > 200, "{waits} of 300 orders wait for their food");
    assert!(d.scenario.orders.iter().all(|o| o.ready <= o.deadline));
    assert!(d
        .inputs
        .notes
        .iter()
        .any(|n| n.contains("preparation drawn")));
}
