//! The replay page in a real browser: a short run with trajectories, `urbanhuro replay`, then
//! headless Chromium (Debian's `chromium`, which `.ci/run` installs) opens the page at a given
//! minute. The page must report itself ready at that minute with no JavaScript error, and its
//! screenshot must show a drawn map (many colours in the map area) with a robot's dot exactly
//! where the trajectory file puts a robot at that minute.

mod common;

use common::{assert_ok, bin};
use std::path::Path;
use std::process::Command;
use urbanhuro_experiment::trajectory::Trajectory;

const ROBOT_COLOURS: [[u8; 3]; 2] = [[31, 119, 180], [8, 48, 107]];
const MINUTE: u32 = 640;

fn chromium() -> Option<String> {
    let exe = std::env::var("URBANHURO_CHROMIUM").unwrap_or_else(|_| "chromium".into());
    let ok = Command::new(&exe)
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    ok.then_some(exe)
}

/// Runs headless Chromium on `url` with `extra` arguments; returns stdout and stderr.
fn browse(exe: &str, profile: &Path, url: &str, extra: &[&str]) -> (String, String) {
    let out = Command::new(exe)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--hide-scrollbars",
            "--force-device-scale-factor=1",
            "--window-size=1400,1100",
            "--virtual-time-budget=30000",
            "--enable-logging=stderr",
            "--v=0",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .args(extra)
        .arg(url)
        .output()
        .expect("chromium runs");
    (
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// The value of `data-NAME` on the dumped DOM's `<body>`.
fn body_attr(dom: &str, name: &str) -> Option<String> {
    let body = &dom[dom.find("<body")?..];
    let body = &body[..body.find('>')?];
    let key = format!("data-{name}=\"");
    let at = body.find(&key)? + key.len();
    Some(body[at..at + body[at..].find('"')?].to_string())
}

#[test]
fn replay_page_draws_the_map_and_robots_in_headless_chromium() {
    let Some(exe) = chromium() else {
        assert!(
            std::env::var_os("CI").is_none() && std::env::var_os("URBANHURO_REQUIRE_TOOLS").is_none(),
            "chromium (Debian's chromium package) is missing in CI (URBANHURO_REQUIRE_TOOLS is set)"
        );
        eprintln!("SKIPPED: chromium is not installed");
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    let out = bin()
        .args([
            "run",
            "experiments/tiny.toml",
            "-q",
            "--trajectories",
            "--out",
        ])
        .arg(&run)
        .args([
            "--set",
            r#"sweep.models=["fastd","urbanhuro"]"#,
            "--set",
            "sweep.rvs=[30]",
            "--set",
            "sweep.seeds=[1]",
            "--set",
            "sim.duration_min=60",
        ])
        .current_dir(common::repo(""))
        .output()
        .unwrap();
    assert_ok(&out);
    let page = tmp.path().join("replay.html");
    let out = bin()
        .arg("replay")
        .arg(&run)
        .args(["--models", "urbanhuro,fastd", "--out"])
        .arg(&page)
        .output()
        .unwrap();
    assert_ok(&out);

    let url = format!("file://{}#minute={MINUTE}", page.display());
    let profile = tmp.path().join("profile");
    let (dom, log) = browse(&exe, &profile, &url, &["--dump-dom"]);
    assert_eq!(
        body_attr(&dom, "status").as_deref(),
        Some("ready"),
        "page not ready; browser log:\n{log}"
    );
    assert_eq!(body_attr(&dom, "errors").as_deref(), Some("0"), "{dom}");
    assert!(!log.contains("Uncaught"), "JavaScript error:\n{log}");
    assert_eq!(body_attr(&dom, "minute"), Some(MINUTE.to_string()));

    let shot = tmp.path().join("shot.png");
    let (_, log) = browse(
        &exe,
        &profile,
        &url,
        &[&format!("--screenshot={}", shot.display())],
    );
    let decoder = png::Decoder::new(std::io::BufReader::new(
        std::fs::File::open(&shot).unwrap_or_else(|e| panic!("no screenshot ({e}):\n{log}")),
    ));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    let channels = info.color_type.samples();
    let pixel = |x: f64, y: f64| -> [u8; 3] {
        let (x, y) = (x.floor() as usize, y.floor() as usize);
        assert!(
            x < info.width as usize && y < info.height as usize,
            "({x}, {y}) off the screenshot"
        );
        let i = (y * info.width as usize + x) * channels;
        [buf[i], buf[i + 1], buf[i + 2]]
    };

    let traj = Trajectory::decode(
        &std::fs::read(run.join("trajectories/urbanhuro-rvs30-seed1.uhtr")).unwrap(),
    )
    .unwrap();
    let map: Vec<f64> = body_attr(&dom, "map0")
        .expect("panel 0 reports its map")
        .split(',')
        .map(|v| v.parse().unwrap())
        .collect();
    let (left, top, scale) = (map[0], map[1], map[2]);
    assert_eq!((map[3], map[4]), (traj.width as f64, traj.height as f64));

    // The map is drawn: many distinct colours inside its area.
    let mut colours = std::collections::BTreeSet::new();
    for j in 0..40 {
        for i in 0..40 {
            let x = left + (i as f64 + 0.5) / 40.0 * traj.width as f64 * scale;
            let y = top + (j as f64 + 0.5) / 40.0 * traj.height as f64 * scale;
            colours.insert(pixel(x, y));
        }
    }
    assert!(
        colours.len() >= 8,
        "map looks blank: {} colours",
        colours.len()
    );

    // A robot alone (no other agent within 3 cells) is drawn at its cell's centre.
    let f = &traj.frames[(MINUTE - traj.start) as usize];
    let w = traj.width as i64;
    let xy = |c: u32| (c as i64 % w, c as i64 / w);
    let shown: Vec<usize> = (0..f.cells.len())
        .filter(|&a| a >= traj.couriers as usize || f.states[a] != 0)
        .collect();
    let alone = (traj.couriers as usize..f.cells.len())
        .find(|&r| {
            let (x, y) = xy(f.cells[r]);
            shown.iter().all(|&a| {
                let (ax, ay) = xy(f.cells[a]);
                a == r || (ax - x).abs().max((ay - y).abs()) > 3
            })
        })
        .expect("some robot has no agent near it");
    let (x, y) = xy(f.cells[alone]);
    let px = left + (x as f64 + 0.5) * scale;
    let py = top + ((traj.height as i64 - 1 - y) as f64 + 0.5) * scale;
    let got = pixel(px, py);
    assert!(
        ROBOT_COLOURS.contains(&got),
        "robot {alone} at cell ({x}, {y}) = pixel ({px}, {py}) shows {got:?}"
    );
}
