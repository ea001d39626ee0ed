//! # urbanhuro-distributed
//!
//! KSubMR order dispatch (paper Sec. III-B.2, Algorithms 1-2) on timely dataflow 0.32: the map
//! round runs on every worker thread of every process, the reduce round on worker 0.
//!
//! **Dataflow** (built once, kept alive across slots; one timestamp per dispatch round):
//!
//! ```text
//! worker 0: Instance --Split::new--> PartitionTask (one per logical partition j, M in all)
//!     --exchange(j)--> worker j % peers: map_task = Algorithm 1 on partition j
//!     --exchange(0)--> worker 0: Split::reduce = Algorithm 2 + fill pass + safeguard
//! ```
//!
//! A partition task carries the partition's orders, their candidate pairs and the states (spare
//! capacity, contention demand) of exactly the agents those pairs name, so a worker needs nothing
//! else; the partition is the in-process driver's `partition_of(order key) % M`, and the map code
//! is the in-process code, so the assignments are bit-identical to
//! [`urbanhuro_policy::ksubmr::solve`] for any number of workers and processes (tested).
//!
//! **Roles.** Process 0 owns the simulation: [`Cluster::start`] returns a handle whose
//! [`Cluster::solve`] sends one instance into the dataflow and waits for its solution;
//! [`timely_ksubmr`] makes the `Ksubmr` [`urbanhuro_sim::DispatchPolicy`] use it, and [`install`]
//! makes every `Ksubmr` of the process use it (cluster mode of `urbanhuro run`). Every other process calls
//! [`serve`], which runs the map round for whatever arrives until process 0 closes the input.
//!
//! **Failures.** Timely has no fault tolerance. A process that dies closes its TCP connections;
//! timely's network threads then poison the workers' queues, the workers panic at their next step
//! (they park at most [`PARK`] at a time), and the survivors report
//! [`Error::Cluster`] and exit. A process that hangs without closing its sockets is caught by
//! timeouts: process 0 waits at most `timeout` for any round, and worker 0 advances the timestamp
//! every [`HEARTBEAT`] when idle, so serving workers that see no progress for `timeout` give up.
//! Start-up is bounded by `timeout` too: the processes connect with their own handshake
//! (protocol, build, `--processes`, `--workers` and process index must agree; timely itself would
//! retry forever and crash on a mismatch) before timely's network threads take the sockets.

mod connect;
mod driver;
mod farm;
mod policy;

pub use driver::{quiet_timely_panics, serve, Cluster, HEARTBEAT, PARK};
pub use farm::{farm_collect, farm_lead, farm_serve, FarmResult, Task};
pub use policy::timely_ksubmr;

use std::path::Path;
use std::time::Duration;

/// Where this process sits in a timely cluster (timely's `-w`, `-n`, `-p`, `-h`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ClusterConfig {
    /// Worker threads per process (`-w`).
    pub workers: usize,
    /// Processes (`-n`).
    pub processes: usize,
    /// Index of this process (`-p`), `0..processes`.
    pub process: usize,
    /// `host:port` of every process, in process order (`-h` host file); empty for one process.
    pub addresses: Vec<String>,
    /// Longest wait for start-up, for one dispatch round, or (serving) for a heartbeat.
    pub timeout: Duration,
}

/// Errors of the distributed driver.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The cluster arguments are inconsistent.
    #[error("cluster configuration: {0}")]
    Config(String),
    /// The host file cannot be read or parsed.
    #[error("host file {path}: {message}")]
    Hostfile {
        /// Path.
        path: String,
        /// Cause.
        message: String,
    },
    /// The computation failed: a process died or hung, or a worker failed.
    #[error("distributed dispatch: {0}")]
    Cluster(String),
}

impl ClusterConfig {
    /// One process with `workers` threads.
    pub fn local(workers: usize) -> ClusterConfig {
        ClusterConfig {
            workers,
            processes: 1,
            process: 0,
            addresses: Vec::new(),
            timeout: Duration::from_secs(30),
        }
    }

    /// Checks the numbers and that there is one address per process.
    pub fn validate(&self) -> Result<(), Error> {
        let bad = |m: String| Err(Error::Config(m));
        if self.workers == 0 {
            return bad("--workers must be at least 1".into());
        }
        if self.processes == 0 {
            return bad("--processes must be at least 1".into());
        }
        if self.process >= self.processes {
            return bad(format!(
                "--process {} is not below --processes {}",
                self.process, self.processes
            ));
        }
        if self.processes > 1 && self.addresses.len() != self.processes {
            return bad(format!(
                "{} processes need {} addresses in the host file, found {}",
                self.processes,
                self.processes,
                self.addresses.len()
            ));
        }
        if self.timeout.is_zero() {
            return bad("the cluster timeout must be positive".into());
        }
        Ok(())
    }
}

/// Reads a timely host file: one `host:port` per line, process 0 first; blank lines and `#`
/// comments are skipped.
pub fn read_hostfile(path: &Path) -> Result<Vec<String>, Error> {
    let fail = |message: String| Error::Hostfile {
        path: path.display().to_string(),
        message,
    };
    let text = std::fs::read_to_string(path).map_err(|e| fail(e.to_string()))?;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let ok = line
            .rsplit_once(':')
            .is_some_and(|(h, p)| !h.is_empty() && p.parse::<u16>().is_ok());
        if !ok {
            return Err(fail(format!(
                "line {}: expected host:port, got {line:?}",
                i + 1
            )));
        }
        out.push(line.to_string());
    }
    if out.is_empty() {
        return Err(fail("no addresses".into()));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hostfile_parses_and_rejects() {
        let dir = std::env::temp_dir().join(format!("uh-hosts-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("hosts.txt");
        std::fs::write(
            &p,
            "# cluster\n127.0.0.1:2101\n\n127.0.0.1:2102  # second\n",
        )
        .unwrap();
        assert_eq!(
            read_hostfile(&p).unwrap(),
            vec!["127.0.0.1:2101", "127.0.0.1:2102"]
        );
        std::fs::write(&p, "127.0.0.1\n").unwrap();
        assert!(read_hostfile(&p).is_err());
        let mut c = ClusterConfig::local(1);
        c.processes = 2;
        c.addresses = vec!["a:1".into()];
        assert!(c.validate().is_err());
        c.addresses.push("b:2".into());
        c.validate().unwrap();
        c.process = 2;
        assert!(c.validate().is_err());
    }
}
