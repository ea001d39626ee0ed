//! Cluster mode of `urbanhuro run` with two processes on 127.0.0.1 (free ports, a generated host
//! file), in both `--distribute` modes: the records match the in-process run exactly (except
//! `wall_s`), killing either process ends the other with an error within seconds, and after a
//! killed sweep of runs `--resume` finishes it with the records of an uninterrupted one.
#![cfg(feature = "distributed")]

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{channel, Receiver};
use std::time::{Duration, Instant};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_urbanhuro"));
    // The shipped DSRQN checkpoint is found from the workspace root.
    c.current_dir(root()).env_remove("RUST_BACKTRACE");
    c
}

/// `urbanhuro run tiny args --out out -q` in one process; it must succeed.
fn run_in_one_process(tiny: &Path, args: &[&str], out: &Path) {
    let st = bin()
        .arg("run")
        .arg(tiny)
        .args(args)
        .arg("--out")
        .arg(out)
        .arg("-q")
        .status()
        .unwrap();
    assert!(st.success(), "{}: {st}", out.display());
}

/// A host file with two free loopback ports.
fn hostfile(dir: &Path) -> PathBuf {
    let a = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let b = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let text = format!(
        "127.0.0.1:{}\n127.0.0.1:{}\n",
        a.local_addr().unwrap().port(),
        b.local_addr().unwrap().port()
    );
    let p = dir.join("hosts.txt");
    std::fs::write(&p, text).unwrap();
    p
}

const SHORT: [&str; 8] = [
    "--set",
    "sim.duration_min=20",
    "--set",
    "sweep.rvs=[20]",
    "--set",
    "sweep.seeds=[1]",
    "--set",
    "sweep.models=[\"urbanhuro\",\"fastd\"]",
];

fn cluster_args(cmd: &mut Command, hosts: &Path, process: usize) {
    cmd.args(["--workers", "2", "--processes", "2", "--process"])
        .arg(process.to_string())
        .arg("--hostfile")
        .arg(hosts);
}

/// summary.csv without the `wall_s` column.
fn summary(dir: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(dir.join("summary.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let wall = header.iter().position(|h| *h == "wall_s").unwrap();
    std::iter::once(header.join(","))
        .chain(lines.map(|l| {
            l.split(',')
                .enumerate()
                .filter(|(i, _)| *i != wall)
                .map(|(_, v)| v)
                .collect::<Vec<_>>()
                .join(",")
        }))
        .collect()
}

#[test]
fn two_processes_on_loopback_match_the_in_process_summary() {
    let dir = tempfile::tempdir().unwrap();
    let tiny = root().join("experiments/tiny.toml");
    run_in_one_process(&tiny, &SHORT, &dir.path().join("local"));
    let a = summary(&dir.path().join("local"));
    assert_eq!(a.len(), 3, "header + 2 runs");
    for mode in ["runs", "slots"] {
        let hosts = hostfile(dir.path());
        let mut serve = bin();
        serve
            .arg("run")
            .arg(&tiny)
            .args(SHORT)
            .args(["-q", "--distribute", mode]);
        cluster_args(&mut serve, &hosts, 1);
        let mut server = serve.stdout(Stdio::null()).spawn().unwrap();
        let mut main = bin();
        main.arg("run")
            .arg(&tiny)
            .args(SHORT)
            .arg("--out")
            .arg(dir.path().join(mode))
            .args(["-q", "--distribute", mode]);
        cluster_args(&mut main, &hosts, 0);
        let st = main.stdout(Stdio::null()).status().unwrap();
        assert!(st.success(), "{mode}: process 0: {st}");
        let deadline = Instant::now() + Duration::from_secs(20);
        let st1 = loop {
            if let Some(s) = server.try_wait().unwrap() {
                break s;
            }
            assert!(Instant::now() < deadline, "{mode}: process 1 did not exit");
            std::thread::sleep(Duration::from_millis(50));
        };
        assert!(st1.success(), "{mode}: process 1: {st1}");
        assert_eq!(a, summary(&dir.path().join(mode)), "{mode}");
        assert!(!dir.path().join(mode).join("partial").exists());
    }
}

/// Lines of a child's stderr as they come.
fn lines(child: &mut Child) -> Receiver<String> {
    let (tx, rx) = channel();
    let err = child.stderr.take().unwrap();
    std::thread::spawn(move || {
        for line in BufReader::new(err).lines() {
            let Ok(line) = line else { break };
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    rx
}

/// The long sweep of the kill tests: six day-long runs of one model.
const LONG: [&str; 12] = [
    "--set",
    "sim.start_minute=0",
    "--set",
    "sim.duration_min=1440",
    "--set",
    "sweep.rvs=[200]",
    "--set",
    "sweep.seeds=[1,2,3,4,5,6]",
    "--set",
    "sweep.models=[\"urbanhuro\"]",
    "--jobs",
    "1",
];

/// Starts both processes of the long sweep in `mode` and waits until process 0 has logged a
/// line containing `wait_for`.
fn long_cluster(
    dir: &Path,
    mode: &str,
    wait_for: &str,
) -> (Child, Child, Receiver<String>, Receiver<String>) {
    let tiny = root().join("experiments/tiny.toml");
    let hosts = hostfile(dir);
    let mut serve = bin();
    serve
        .arg("run")
        .arg(&tiny)
        .args(LONG)
        .args(["--distribute", mode]);
    cluster_args(&mut serve, &hosts, 1);
    let mut p1 = serve
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut main = bin();
    main.arg("run")
        .arg(&tiny)
        .args(LONG)
        .args(["--distribute", mode])
        .arg("--out")
        .arg(dir.join("out"));
    cluster_args(&mut main, &hosts, 0);
    let mut p0 = main
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let (l0, l1) = (lines(&mut p0), lines(&mut p1));
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        let line = l0
            .recv_timeout(deadline.saturating_duration_since(Instant::now()))
            .unwrap_or_else(|_| panic!("process 0 never logged `{wait_for}`"));
        if line.contains(wait_for) {
            break;
        }
    }
    // Let a few dispatch rounds happen.
    std::thread::sleep(Duration::from_millis(300));
    (p0, p1, l0, l1)
}

/// Waits (at most `limit`) for `child` to exit; returns its status and how long it took.
fn exit_within(child: &mut Child, limit: Duration) -> (std::process::ExitStatus, Duration) {
    let t0 = Instant::now();
    loop {
        if let Some(s) = child.try_wait().unwrap() {
            return (s, t0.elapsed());
        }
        if t0.elapsed() > limit {
            let _ = child.kill();
            panic!("the surviving process still runs {limit:?} after its peer died");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn stderr_text(rx: &Receiver<String>) -> String {
    let mut out = String::new();
    while let Ok(l) = rx.recv_timeout(Duration::from_millis(500)) {
        out.push_str(&l);
        out.push('\n');
    }
    out
}

/// Starts the long sweep in `mode`, kills process 1 once process 0 has logged `wait_for`, and
/// returns how process 0 ended, how long after the kill, and what it wrote on stderr.
fn kill_the_serving_process(
    dir: &Path,
    mode: &str,
    wait_for: &str,
) -> (std::process::ExitStatus, Duration, String) {
    let (mut p0, mut p1, l0, _l1) = long_cluster(dir, mode, wait_for);
    assert!(
        p0.try_wait().unwrap().is_none(),
        "the sweep is still running"
    );
    p1.kill().unwrap();
    p1.wait().unwrap();
    let (st, took) = exit_within(&mut p0, Duration::from_secs(10));
    (st, took, stderr_text(&l0))
}

#[test]
fn killing_the_serving_process_ends_process_0_with_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let (st, took, err) = kill_the_serving_process(dir.path(), "slots", "cluster up");
    assert!(!st.success());
    assert!(
        err.contains("error: distributed dispatch"),
        "took {took:?}: {err}"
    );
    assert!(!dir.path().join("out/summary.csv").exists());
}

#[test]
fn killing_process_0_ends_the_serving_process_with_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let (mut p0, mut p1, _l0, l1) = long_cluster(dir.path(), "slots", "cluster up");
    assert!(p1.try_wait().unwrap().is_none());
    p0.kill().unwrap();
    p0.wait().unwrap();
    let (st, took) = exit_within(&mut p1, Duration::from_secs(10));
    assert!(!st.success());
    let err = stderr_text(&l1);
    assert!(
        err.contains("error: distributed dispatch"),
        "took {took:?}: {err}"
    );
}

/// A sweep of runs whose serving process is killed after the first record came back: process 0
/// fails within 5 s naming the lost connection, keeps the finished runs, and `--resume` (here
/// in one process) completes the sweep with the records of an uninterrupted run.
#[test]
fn a_killed_sweep_of_runs_fails_fast_and_resumes_to_the_same_records() {
    let dir = tempfile::tempdir().unwrap();
    let (st, took, err) = kill_the_serving_process(dir.path(), "runs", "run finished");
    assert!(!st.success());
    assert!(took <= Duration::from_secs(5), "took {took:?}: {err}");
    assert!(err.contains("error: distributed dispatch"), "{err}");
    assert!(
        err.contains("lost process 1"),
        "the error names the process: {err}"
    );
    let out = dir.path().join("out");
    assert!(!out.join("summary.csv").exists());
    let kept = std::fs::read_dir(out.join("partial"))
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .unwrap()
                .path()
                .extension()
                .is_some_and(|x| x == "rec")
        })
        .count();
    assert!((1..6).contains(&kept), "{kept} runs kept");

    let tiny = root().join("experiments/tiny.toml");
    // A look at the unfinished sweep: the kept runs' records, nothing run, nothing resumed.
    // `run tiny --resume out` with `extra` arguments, which must succeed.
    let resume = |extra: &[&std::ffi::OsStr]| {
        let o = bin()
            .arg("run")
            .arg(&tiny)
            .args(LONG)
            .arg("--resume")
            .arg(&out)
            .args(extra)
            .arg("-q")
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    let look = dir.path().join("kept");
    resume(&["--report-kept".as_ref(), look.as_os_str()]);
    let rows = summary(&look);
    assert_eq!(rows.len(), kept + 1, "{rows:?}");
    assert!(look.join("table1.md").exists());
    assert!(out.join("partial").exists() && !out.join("summary.csv").exists());

    resume(&[]);
    run_in_one_process(&tiny, &LONG, &dir.path().join("whole"));
    assert_eq!(summary(&out), summary(&dir.path().join("whole")));
    for f in [
        "hourly.csv",
        "heatmap.csv",
        "resolved.toml",
        "load_report.json",
    ] {
        assert_eq!(
            std::fs::read(out.join(f)).unwrap(),
            std::fs::read(dir.path().join("whole").join(f)).unwrap(),
            "{f}"
        );
    }
    assert!(!out.join("partial").exists());

    // Nothing is left to resume in a finished sweep: refused with an error.
    let other = bin()
        .arg("run")
        .arg(&tiny)
        .args(["--set", "sweep.seeds=[1]", "--resume"])
        .arg(dir.path().join("whole"))
        .arg("-q")
        .output()
        .unwrap();
    assert!(!other.status.success());
}

/// `train --seeds` over two processes trains the same checkpoints as one process (bit for bit)
/// and writes the same evaluation table (but the wall times).
#[test]
fn training_seeds_over_two_processes_match_one_process() {
    let dir = tempfile::tempdir().unwrap();
    let file = root().join("experiments/tiny-train.toml");
    let args = [
        "--seeds",
        "1,2,3",
        "--eval-seeds",
        "101",
        "--set",
        "train.episodes=3",
        "--set",
        "sim.start_minute=600",
        "--set",
        "sim.duration_min=60",
        "-q",
    ];
    let one = bin()
        .arg("train")
        .arg(&file)
        .args(args)
        .arg("--out")
        .arg(dir.path().join("one"))
        .status()
        .unwrap();
    assert!(one.success());
    let hosts = hostfile(dir.path());
    let mut serve = bin();
    serve
        .arg("train")
        .arg(&file)
        .args(args)
        .args(["--jobs", "1"]);
    cluster_args(&mut serve, &hosts, 1);
    // The serving process trains its seeds in its own directory (the path process 0 sends).
    let mut server = serve.stdout(Stdio::null()).spawn().unwrap();
    let mut main = bin();
    main.arg("train")
        .arg(&file)
        .args(args)
        .args(["--jobs", "1", "--out"])
        .arg(dir.path().join("two"));
    cluster_args(&mut main, &hosts, 0);
    assert!(main.stdout(Stdio::null()).status().unwrap().success());
    assert!(server.wait().unwrap().success());
    for s in 1..=3 {
        let f = format!("seed-{s}/dsrqn.ckpt");
        assert_eq!(
            std::fs::read(dir.path().join("one").join(&f)).unwrap(),
            std::fs::read(dir.path().join("two").join(&f)).unwrap(),
            "{f}"
        );
    }
    let table = |d: &str| -> Vec<String> {
        std::fs::read_to_string(dir.path().join(d).join("seeds.csv"))
            .unwrap()
            .lines()
            .map(|l| {
                let c: Vec<&str> = l.split(',').collect();
                format!("{},{},{},{},{}", c[0], c[1], c[2], c[3], c[5])
            })
            .collect()
    };
    let t = table("one");
    assert_eq!(t.len(), 4, "{t:?}");
    assert_eq!(t, table("two"));
    assert_eq!(t.iter().filter(|l| l.ends_with(",yes")).count(), 1);
}

/// `train --seeds` across street layouts: every checkpoint is evaluated on every training
/// layout (one row per seed and street spacing, with the layout's own ceiling), and the best
/// seed, by its coverage over the best seed's averaged over the layouts, is marked on each of
/// its rows.
#[test]
fn training_across_layouts_evaluates_every_layout() {
    let dir = tempfile::tempdir().unwrap();
    let out = bin()
        .arg("train")
        .arg(root().join("experiments/tiny-train.toml"))
        .args([
            "--seeds",
            "1,2",
            "--eval-seeds",
            "101",
            "--set",
            "train.episodes=2",
            "--set",
            "train.street_spacings_m=[200.0, 0.0]",
            "--set",
            "sim.start_minute=600",
            "--set",
            "sim.duration_min=30",
            "-q",
            "--out",
        ])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let csv = std::fs::read_to_string(dir.path().join("seeds.csv")).unwrap();
    let rows: Vec<Vec<&str>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    let layout: Vec<(&str, &str)> = rows.iter().map(|r| (r[0], r[6])).collect();
    assert_eq!(
        layout,
        [("1", "200"), ("1", "0"), ("2", "200"), ("2", "0")],
        "{csv}"
    );
    // The open grid has more open cells than the lattice, so another ceiling.
    let share = |r: &Vec<&str>| r[7].parse::<f64>().unwrap();
    let cells = |r: &Vec<&str>| r[1].parse::<f64>().unwrap();
    assert!(cells(&rows[0]) > 0.0 && cells(&rows[1]) > 0.0, "{csv}");
    assert!(
        (cells(&rows[0]) / share(&rows[0]) - cells(&rows[1]) / share(&rows[1])).abs() > 1.0,
        "{csv}"
    );
    let best: Vec<&str> = rows
        .iter()
        .filter(|r| r[5] == "yes")
        .map(|r| r[0])
        .collect();
    assert!(best == ["1", "1"] || best == ["2", "2"], "{csv}");
    let score = |i: usize| rows[i][8].parse::<f64>().unwrap();
    assert_eq!(score(0), score(1));
    assert_eq!(score(2), score(3));
    let top = if best[0] == "1" { score(0) } else { score(2) };
    assert!(top >= score(0).max(score(2)) && top <= 1.0, "{csv}");
}
