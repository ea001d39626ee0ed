//! The benchmarks across processes on loopback (the other processes are this binary, spawned):
//!
//! - `urbanhuro bench dispatch --processes N`: per-round latency of KSubMR in process, on
//!   timely in one process, and on timely across N processes (spawned as `urbanhuro bench
//!   dispatch-serve`), on the benchmark's peak-slot instance and on a near-empty one. Every
//!   distributed answer is checked against the in-process one.
//! - `urbanhuro bench sweep`: a whole sweep in one process with `--jobs 1`, then spread over N
//!   processes with `--jobs 1` each (`run --distribute runs`, spawned as `urbanhuro run ...
//!   --process I`), side by side: wall times, their ratio, and whether every record is the same.

use anyhow::Result;
use urbanhuro_policy::ksubmr::KsubmrConfig;

/// What to measure (read only by the `distributed` build).
#[cfg_attr(not(feature = "distributed"), allow(dead_code))]
pub struct DistBench {
    pub orders: usize,
    pub agents: usize,
    pub rvs: usize,
    pub seed: u64,
    pub workers: usize,
    pub processes: usize,
    pub reps: usize,
}

#[cfg(feature = "distributed")]
pub fn run(b: &DistBench, cfg: &KsubmrConfig) -> Result<serde_json::Value> {
    imp::run(b, cfg)
}

#[cfg(not(feature = "distributed"))]
pub fn run(_b: &DistBench, _cfg: &KsubmrConfig) -> Result<serde_json::Value> {
    anyhow::bail!(NO_FEATURE)
}

#[cfg(not(feature = "distributed"))]
const NO_FEATURE: &str = "this benchmark needs the `distributed` feature: rebuild with \
     `cargo build --release -p urbanhuro-cli --features distributed`";

/// `urbanhuro bench sweep`: FILE with `set` in one process, then over `processes` processes.
#[cfg(feature = "distributed")]
pub fn sweep(
    file: &std::path::Path,
    set: &[String],
    processes: usize,
) -> Result<serde_json::Value> {
    imp::sweep(file, set, processes)
}

#[cfg(not(feature = "distributed"))]
pub fn sweep(
    _file: &std::path::Path,
    _set: &[String],
    _processes: usize,
) -> Result<serde_json::Value> {
    anyhow::bail!(NO_FEATURE)
}

#[cfg(feature = "distributed")]
mod imp {
    use super::DistBench;
    use anyhow::{bail, Context, Result};
    use serde_json::json;
    use std::path::{Path, PathBuf};
    use std::process::{Child, Command, Stdio};
    use std::sync::Arc;
    use std::time::{Duration, Instant};
    use urbanhuro_bench::dispatch::bench_instance;
    use urbanhuro_distributed::{Cluster, ClusterConfig};
    use urbanhuro_experiment::records::stats;
    use urbanhuro_policy::ksubmr::{solve, Instance, KsubmrConfig};

    /// (name, instance, in-process pairs) of each measured instance.
    type Case = (&'static str, Arc<Instance>, Vec<usize>);

    fn ms<T>(f: impl FnOnce() -> T) -> (T, f64) {
        let t0 = Instant::now();
        let out = f();
        (out, t0.elapsed().as_secs_f64() * 1e3)
    }

    fn summary(v: Vec<f64>) -> serde_json::Value {
        let (mean, p50, p99) = stats(v);
        json!({ "mean_ms": mean, "p50_ms": p50, "p99_ms": p99 })
    }

    /// Rounds on `cluster` for every case: latency summary per case; errors if any answer differs.
    fn rounds(
        cluster: &Cluster,
        cases: &[Case],
        cfg: &KsubmrConfig,
        reps: usize,
    ) -> Result<serde_json::Value> {
        let mut out = serde_json::Map::new();
        for (name, inst, want) in cases {
            for _ in 0..2 {
                cluster.solve(Arc::clone(inst), cfg)?;
            }
            let mut lat = Vec::with_capacity(reps);
            for _ in 0..reps {
                let (sol, t) = ms(|| cluster.solve(Arc::clone(inst), cfg));
                if &sol?.pairs != want {
                    bail!("the distributed answer differs from the in-process one on `{name}`");
                }
                lat.push(t);
            }
            out.insert(name.to_string(), summary(lat));
        }
        Ok(out.into())
    }

    fn free_port() -> Result<u16> {
        Ok(std::net::TcpListener::bind("127.0.0.1:0")?
            .local_addr()?
            .port())
    }

    /// Processes 1..n of a loopback cluster: a temporary directory with the host file, the
    /// addresses, and the children `command(i, hostfile)` starts.
    fn loopback(
        n: usize,
        command: impl Fn(usize, &Path) -> std::io::Result<Command>,
    ) -> Result<(PathBuf, Vec<String>, Children)> {
        let dir = std::env::temp_dir().join(format!("urbanhuro-bench-{}", std::process::id()));
        std::fs::create_dir_all(&dir)?;
        let hostfile = dir.join("hosts.txt");
        let addresses: Vec<String> = (0..n)
            .map(|_| free_port().map(|p| format!("127.0.0.1:{p}")))
            .collect::<Result<_>>()?;
        std::fs::write(&hostfile, addresses.join("\n") + "\n")?;
        let mut children = Children(Vec::new());
        for i in 1..n {
            let child = command(i, &hostfile)
                .context("locating this binary")?
                .stdout(Stdio::null())
                .spawn()
                .context("spawning a serving process")?;
            children.0.push(child);
        }
        Ok((dir, addresses, children))
    }

    /// Kills the serving children if the measurement fails half-way.
    struct Children(Vec<Child>);

    impl Children {
        /// Waits for every child; an unsuccessful one is an error.
        fn wait(&mut self) -> Result<()> {
            for ch in &mut self.0 {
                let st = ch.wait()?;
                if !st.success() {
                    bail!("a serving process ended with {st}");
                }
            }
            Ok(())
        }
    }
    impl Drop for Children {
        fn drop(&mut self) {
            for c in &mut self.0 {
                if matches!(c.try_wait(), Ok(None)) {
                    let _ = c.kill();
                    let _ = c.wait();
                }
            }
        }
    }

    pub fn run(b: &DistBench, cfg: &KsubmrConfig) -> Result<serde_json::Value> {
        if b.processes < 2 {
            bail!("--processes must be at least 2 (process 0 is this one)");
        }
        let reps = b.reps.max(1);
        let mut cases: Vec<Case> = Vec::new();
        for (name, n, a, r) in [
            ("peak", b.orders, b.agents, b.rvs),
            ("near_empty", 10, 40, 20),
        ] {
            let inst = bench_instance(n, a, r, b.seed, cfg);
            let want = solve(&inst, cfg).pairs;
            cases.push((name, Arc::new(inst), want));
        }
        // In process, on the current rayon pool (the simulator's path).
        let mut in_process = serde_json::Map::new();
        for (name, inst, _) in &cases {
            let lat: Vec<f64> = (0..reps).map(|_| ms(|| solve(inst, cfg)).1).collect();
            in_process.insert(name.to_string(), summary(lat));
        }
        // timely, one process.
        let (one, one_start) = {
            let (c, start) = ms(|| Cluster::start(&ClusterConfig::local(b.workers)));
            let c = c?;
            let r = rounds(&c, &cases, cfg, reps)?;
            c.shutdown()?;
            (r, start)
        };
        // timely, N processes on loopback.
        let (dir, addresses, mut children) = loopback(b.processes, |i, hostfile| {
            let mut c = Command::new(std::env::current_exe()?);
            c.args(["-q", "bench", "dispatch-serve"])
                .args(["--workers", &b.workers.to_string()])
                .args(["--processes", &b.processes.to_string()])
                .args(["--process", &i.to_string()])
                .arg("--hostfile")
                .arg(hostfile);
            Ok(c)
        })?;
        let cc = ClusterConfig {
            workers: b.workers,
            processes: b.processes,
            process: 0,
            addresses,
            timeout: Duration::from_secs(30),
        };
        let (c, many_start) = ms(|| Cluster::start(&cc));
        let c = c?;
        let many = rounds(&c, &cases, cfg, reps)?;
        c.shutdown()?;
        children.wait()?;
        let _ = std::fs::remove_dir_all(&dir);
        let mut out = json!({
            "workers_per_process": b.workers,
            "processes": b.processes,
            "reps": reps,
            "identical": true,
            "peak_instance": {
                "orders": b.orders, "agents": b.agents, "rvs": b.rvs,
                "pairs": cases[0].1.pairs.len(),
            },
            "near_empty_instance": { "orders": 10, "agents": 40, "pairs": cases[1].1.pairs.len() },
            "in_process_solve": in_process,
            "timely_1_process": one,
            "timely_1_process_start_ms": one_start,
        });
        out[format!("timely_{}_processes_loopback", b.processes)] = many;
        out[format!("timely_{}_processes_start_ms", b.processes)] = json!(many_start);
        Ok(out)
    }

    pub fn sweep(file: &Path, set: &[String], processes: usize) -> Result<serde_json::Value> {
        use urbanhuro_experiment::runner::{self, Quiet};
        if processes < 2 {
            bail!("--processes must be at least 2 (process 0 is this one)");
        }
        let cfg = urbanhuro_experiment::ExperimentConfig::load(file, set)?;
        let specs = runner::plan(&cfg);
        let t0 = Instant::now();
        let local = runner::run_sweep(&cfg, 1, &Quiet)?;
        let local_s = t0.elapsed().as_secs_f64();
        let t0 = Instant::now();
        let (dir, _, mut children) = loopback(processes, |i, hostfile| {
            let mut c = Command::new(std::env::current_exe()?);
            c.args(["-q", "run"]).arg(file);
            for s in set {
                c.arg("--set").arg(s);
            }
            c.args(["--jobs", "1", "--processes", &processes.to_string()])
                .args(["--process", &i.to_string()])
                .arg("--hostfile")
                .arg(hostfile);
            Ok(c)
        })?;
        let args = crate::cluster::ClusterArgs {
            processes: Some(processes),
            process: Some(0),
            hostfile: Some(dir.join("hosts.txt")),
            cluster_timeout_s: 30.0,
            ..Default::default()
        };
        let spread = crate::cluster::sweep_runs(&cfg, &specs, 1, &args, &mut |_| Ok(()))?;
        let spread_s = t0.elapsed().as_secs_f64();
        children.wait()?;
        let _ = std::fs::remove_dir_all(&dir);
        let same = |a: &runner::RunRecord, b: &runner::RunRecord| {
            a.spec == b.spec
                && a.outcome.event_hash == b.outcome.event_hash
                && a.outcome.metrics == b.outcome.metrics
                && a.outcome.hours == b.outcome.hours
                && a.outcome.heat == b.outcome.heat
                && a.outcome.counts == b.outcome.counts
                && a.mdrp == b.mdrp
                && a.trajectory == b.trajectory
        };
        let identical =
            local.len() == spread.len() && local.iter().zip(&spread).all(|(a, b)| same(a, b));
        if !identical {
            bail!("the records of the spread sweep differ from the in-process ones");
        }
        let runs: Vec<serde_json::Value> = local
            .iter()
            .map(|r| json!({"model": r.spec.model.name(), "rvs": r.spec.rvs, "seed": r.spec.seed, "wall_s": r.wall_s}))
            .collect();
        Ok(json!({
            "bench": "sweep",
            "file": file.display().to_string(),
            "runs": runs,
            "processes": processes,
            "jobs_per_process": 1,
            "in_process_wall_s": local_s,
            "spread_wall_s": spread_s,
            "ratio": spread_s / local_s,
            "identical": identical,
        }))
    }
}
