//! The timely dataflow and the two roles: [`Cluster`] (process 0, owns the simulation) and
//! [`serve`] (every other process).

use crate::{ClusterConfig, Error};
use serde::{Deserialize, Serialize};
use std::cell::RefCell;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::rc::Rc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{channel, Receiver, RecvTimeoutError, Sender};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use timely::communication::allocator::zero_copy::initialize::initialize_networking_from_sockets;
use timely::communication::allocator::{AllocatorBuilder, ProcessBuilder};
use timely::communication::Hooks;
use timely::dataflow::operators::vec::{Input, Map};
use timely::dataflow::operators::{Exchange, Probe};
use timely::dataflow::{InputHandleVec, ProbeHandle};
use timely::worker::Worker;
use timely::{CommunicationConfig, WorkerConfig};
use urbanhuro_policy::ksubmr::{
    map_task, Instance, KsubmrConfig, PartitionResult, PartitionTask, Solution, Split,
};

/// Worker 0 advances the timestamp this often when no dispatch round comes, so serving workers
/// can tell a live but idle process 0 from a hung one.
pub const HEARTBEAT: Duration = Duration::from_millis(500);

/// Longest park of a worker between steps: bounds how long a worker takes to notice that a
/// peer's connection closed (timely poisons the queues, the next step panics).
pub const PARK: Duration = Duration::from_millis(100);

/// One partition task of one round, on its way to the worker of its partition.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct TaskMsg {
    round: u64,
    cfg: KsubmrConfig,
    task: PartitionTask,
}

/// One partition's result, on its way to worker 0.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct ResultMsg {
    round: u64,
    result: PartitionResult,
}

/// A dispatch round asked of worker 0.
struct Request {
    inst: Arc<Instance>,
    cfg: KsubmrConfig,
    reply: Sender<Result<Solution, String>>,
}

/// What each worker thread reports when it ends: its global index and how it ended.
type Done = (usize, Result<(), String>);

/// State shared by the worker closures of one process.
struct Shared {
    /// Requests for worker 0 (taken by it; `None` in serving processes).
    requests: Mutex<Option<Receiver<Request>>>,
    timeout: Duration,
}

pub(crate) fn panic_message(p: Box<dyn std::any::Any + Send>) -> String {
    let msg = p
        .downcast_ref::<String>()
        .cloned()
        .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
        .unwrap_or_else(|| "a worker panicked".into());
    if msg.contains("timely communication error") || msg.contains("MergeQueue poisoned") {
        let msg = NETWORK_ERROR.get().cloned().unwrap_or(msg);
        format!(
            "{msg} (a process of the cluster died or closed its connection, or the processes \
             were started with different --workers or --processes)"
        )
    } else {
        msg
    }
}

/// The first error of timely's network threads in this process (the cause; the workers only see
/// their queues poisoned).
static NETWORK_ERROR: std::sync::OnceLock<String> = std::sync::OnceLock::new();

/// Makes panics of timely's own threads (`timely:work-*`, `timely:send-*`, `timely:recv-*`) print
/// one line without a backtrace: when a peer dies every thread of every survivor panics, and the
/// cause is reported once more as an [`Error::Cluster`]. Other threads keep the previous hook.
/// Installed once per process by [`Cluster::start`] and [`serve`].
pub fn quiet_timely_panics() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            let thread = std::thread::current();
            let name = thread.name().unwrap_or("");
            if name.starts_with("timely:") {
                let msg = info
                    .payload()
                    .downcast_ref::<String>()
                    .map(String::as_str)
                    .or_else(|| info.payload().downcast_ref::<&str>().copied())
                    .unwrap_or("panic");
                if msg.starts_with("timely communication error") {
                    // timely names its network threads by the peer process they serve.
                    let peer = name
                        .strip_prefix("timely:recv-")
                        .or_else(|| name.strip_prefix("timely:send-"))
                        .and_then(|p| p.parse::<usize>().ok());
                    let _ = NETWORK_ERROR.set(match peer {
                        Some(p) => format!("lost process {p}: {msg}"),
                        None => msg.to_string(),
                    });
                }
                match info.location() {
                    Some(l) => eprintln!("{name}: {msg} ({}:{})", l.file(), l.line()),
                    None => eprintln!("{name}: {msg}"),
                }
            } else {
                previous(info);
            }
        }));
    });
}

/// The running timely computation of this process.
pub(crate) struct Running {
    guards: timely::communication::WorkerGuards<()>,
    pub(crate) done: Receiver<Done>,
    workers: usize,
}

/// Starts timely with `cfg`, runs `body` on every worker thread, and waits (at most
/// `cfg.timeout`) until every local worker has built its dataflow: `body` calls the `ready`
/// function it is given once it has. Each worker's outcome (a panic becomes an error naming the
/// network's cause when there is one) arrives on [`Running::done`].
pub(crate) fn start<F>(cfg: &ClusterConfig, body: F) -> Result<Running, Error>
where
    F: Fn(&mut Worker, &dyn Fn()) -> Result<(), String> + Send + Sync + 'static,
{
    cfg.validate()?;
    quiet_timely_panics();
    let (ready_tx, ready_rx) = channel::<usize>();
    let (done_tx, done_rx) = channel::<Done>();
    let work = move |worker: &mut Worker| {
        let index = worker.index();
        let ready = || {
            let _ = ready_tx.send(index);
        };
        let outcome = catch_unwind(AssertUnwindSafe(|| body(worker, &ready)))
            .unwrap_or_else(|p| Err(panic_message(p)));
        let _ = done_tx.send((index, outcome));
    };
    let guards = if cfg.processes > 1 {
        // Our own sockets (deadline, handshake, nothing on stdout), then timely's network threads.
        let sockets = crate::connect::connect(cfg)?;
        let hooks = Hooks::default();
        let local = ProcessBuilder::new_typed_vector(cfg.workers, hooks.refill.clone(), None);
        let (builders, comms) =
            initialize_networking_from_sockets(local, sockets, cfg.process, cfg.workers, hooks)
                .map_err(|e| Error::Cluster(format!("start-up: network threads: {e}")))?;
        let builders = builders.into_iter().map(AllocatorBuilder::Tcp).collect();
        timely::execute::execute_from(builders, Box::new(comms), WorkerConfig::default(), work)
    } else {
        let communication = if cfg.workers > 1 {
            CommunicationConfig::Process(cfg.workers)
        } else {
            CommunicationConfig::Thread
        };
        let config = timely::Config {
            communication,
            worker: WorkerConfig::default(),
        };
        timely::execute(config, work)
    }
    .map_err(|e| Error::Cluster(format!("start-up: {e}")))?;
    let deadline = Instant::now() + cfg.timeout;
    for _ in 0..cfg.workers {
        let left = deadline.saturating_duration_since(Instant::now());
        if ready_rx.recv_timeout(left).is_err() {
            let why = done_rx
                .try_recv()
                .ok()
                .and_then(|(_, r)| r.err())
                .unwrap_or_else(|| "workers did not build the dataflow in time".into());
            std::mem::forget(guards);
            return Err(Error::Cluster(format!("start-up: {why}")));
        }
    }
    Ok(Running {
        guards,
        done: done_rx,
        workers: cfg.workers,
    })
}

/// Starts the dispatch dataflow of this process; `requests` goes to worker 0 (process 0 only).
fn start_dispatch(
    cfg: &ClusterConfig,
    requests: Option<Receiver<Request>>,
) -> Result<Running, Error> {
    let shared = Arc::new(Shared {
        requests: Mutex::new(requests),
        timeout: cfg.timeout,
    });
    start(cfg, move |worker, ready| {
        worker_main(worker, &shared, ready)
    })
}

/// Every worker: builds the dataflow, then drives it (global worker 0) or serves it (all others).
fn worker_main(worker: &mut Worker, shared: &Shared, ready: &dyn Fn()) -> Result<(), String> {
    let index = worker.index();
    let mut input = InputHandleVec::<u64, TaskMsg>::new();
    let probe = ProbeHandle::new();
    let gathered: Rc<RefCell<Vec<ResultMsg>>> = Rc::new(RefCell::new(Vec::new()));
    let sink = Rc::clone(&gathered);
    worker.dataflow::<u64, _, _>(|scope| {
        scope
            .input_from(&mut input)
            // Orders travel by their map-round partition: partition j runs on worker j % peers.
            .exchange(|m: &TaskMsg| m.task.partition as u64)
            // Algorithm 1 on the partition, the in-process code.
            .map(|m: TaskMsg| ResultMsg {
                round: m.round,
                result: map_task(&m.task, &m.cfg),
            })
            // Local solutions and shortlists to worker 0 for Algorithm 2.
            .exchange(|_: &ResultMsg| 0)
            .map(move |r: ResultMsg| sink.borrow_mut().push(r))
            .probe_with(&probe);
    });
    ready();
    if index == 0 {
        let requests = shared
            .requests
            .lock()
            .map_err(|_| "request queue lock poisoned".to_string())?
            .take()
            .ok_or("worker 0 runs in process 0 only: this process has no simulation")?;
        drive(worker, input, &probe, &gathered, &requests, shared.timeout)
    } else {
        // Only worker 0 feeds the input; the others' handles close at once.
        drop(input);
        follow(worker, &probe, shared.timeout)
    }
}

/// Steps until the probe has passed everything before `time`, at most `timeout`.
fn wait_for(
    worker: &mut Worker,
    probe: &ProbeHandle<u64>,
    time: u64,
    timeout: Duration,
) -> Result<(), String> {
    let t0 = Instant::now();
    while probe.less_than(&time) {
        worker.step_or_park(Some(PARK));
        if t0.elapsed() > timeout {
            return Err(format!(
                "round {} got no answer from the other workers within {timeout:?} (a process hung?)",
                time - 1
            ));
        }
    }
    Ok(())
}

/// Worker 0: one timestamp per dispatch round, a heartbeat timestamp when idle.
fn drive(
    worker: &mut Worker,
    mut input: InputHandleVec<u64, TaskMsg>,
    probe: &ProbeHandle<u64>,
    gathered: &RefCell<Vec<ResultMsg>>,
    requests: &Receiver<Request>,
    timeout: Duration,
) -> Result<(), String> {
    loop {
        match requests.recv_timeout(HEARTBEAT) {
            Ok(req) => {
                let round = *input.time();
                let (split, tasks) = Split::new(&req.inst, &req.cfg);
                for task in tasks {
                    input.send(TaskMsg {
                        round,
                        cfg: req.cfg.clone(),
                        task,
                    });
                }
                input.advance_to(round + 1);
                if let Err(e) = wait_for(worker, probe, round + 1, timeout) {
                    let _ = req.reply.send(Err(e.clone()));
                    return Err(e);
                }
                let results: Vec<PartitionResult> = gathered
                    .borrow_mut()
                    .drain(..)
                    .filter(|r| r.round == round)
                    .map(|r| r.result)
                    .collect();
                let _ = req.reply.send(split.reduce(&req.inst, &req.cfg, results));
            }
            Err(RecvTimeoutError::Timeout) => {
                let next = *input.time() + 1;
                input.advance_to(next);
                wait_for(worker, probe, next, timeout)?;
            }
            Err(RecvTimeoutError::Disconnected) => break,
        }
    }
    // Closing the input completes the dataflow on every worker of every process.
    drop(input);
    let t0 = Instant::now();
    while worker.step_or_park(Some(PARK)) {
        if t0.elapsed() > timeout {
            return Err(format!(
                "shut-down: the other workers did not finish within {timeout:?}"
            ));
        }
    }
    Ok(())
}

/// Every other worker: steps (parking when idle) until the dataflow completes; gives up when the
/// timestamp has not moved for `timeout` (process 0 heartbeats every [`HEARTBEAT`]).
fn follow(worker: &mut Worker, probe: &ProbeHandle<u64>, timeout: Duration) -> Result<(), String> {
    let frontier = || probe.with_frontier(|f| f.iter().next().copied());
    let mut last = frontier();
    let mut since = Instant::now();
    while worker.step_or_park(Some(PARK)) {
        let now = frontier();
        if now != last {
            last = now;
            since = Instant::now();
        } else if since.elapsed() > timeout {
            return Err(format!(
                "no progress from process 0 for {timeout:?} (it hung or the network is down)"
            ));
        }
    }
    Ok(())
}

/// Process 0's handle on the cluster: sends dispatch rounds into the dataflow.
pub struct Cluster {
    requests: Option<Sender<Request>>,
    rounds: AtomicU64,
    running: Mutex<Option<Running>>,
    timeout: Duration,
    peers: usize,
}

impl Cluster {
    /// Starts the computation of process 0 (`cfg.process` must be 0) and waits until every
    /// process has connected (at most `cfg.timeout`).
    pub fn start(cfg: &ClusterConfig) -> Result<Cluster, Error> {
        if cfg.process != 0 {
            return Err(Error::Config(format!(
                "process {} serves; only process 0 starts the cluster handle",
                cfg.process
            )));
        }
        let (tx, rx) = channel();
        let running = start_dispatch(cfg, Some(rx))?;
        Ok(Cluster {
            requests: Some(tx),
            rounds: AtomicU64::new(0),
            running: Mutex::new(Some(running)),
            timeout: cfg.timeout,
            peers: cfg.workers * cfg.processes,
        })
    }

    /// Dispatch rounds solved so far.
    pub fn rounds(&self) -> u64 {
        self.rounds.load(Ordering::Relaxed)
    }

    /// Workers in the whole cluster.
    pub fn peers(&self) -> usize {
        self.peers
    }

    /// The first error a local worker reported, waiting a little for it.
    fn failure(&self, fallback: &str) -> Error {
        let msg = self.running.lock().ok().and_then(|r| {
            let r = r.as_ref()?;
            let t0 = Instant::now();
            while t0.elapsed() < Duration::from_secs(2) {
                match r.done.recv_timeout(Duration::from_millis(200)) {
                    Ok((i, Err(e))) => return Some(format!("worker {i}: {e}")),
                    Ok(_) => continue,
                    Err(RecvTimeoutError::Timeout) => continue,
                    Err(RecvTimeoutError::Disconnected) => return None,
                }
            }
            None
        });
        Error::Cluster(msg.unwrap_or_else(|| fallback.to_string()))
    }

    /// KSubMR on `inst` (checked) through the dataflow: bit-identical to
    /// `urbanhuro_policy::ksubmr::solve(&inst, cfg)`. Rounds from several threads are served one
    /// at a time.
    pub fn solve(&self, inst: Arc<Instance>, cfg: &KsubmrConfig) -> Result<Solution, Error> {
        let (tx, rx) = channel();
        let sent = self.requests.as_ref().is_some_and(|r| {
            r.send(Request {
                inst,
                cfg: cfg.clone(),
                reply: tx,
            })
            .is_ok()
        });
        if !sent {
            return Err(self.failure("worker 0 is gone"));
        }
        match rx.recv_timeout(self.timeout) {
            Ok(Ok(sol)) => {
                self.rounds.fetch_add(1, Ordering::Relaxed);
                Ok(sol)
            }
            Ok(Err(e)) => Err(Error::Cluster(e)),
            Err(RecvTimeoutError::Timeout) => Err(Error::Cluster(format!(
                "no solution within {:?} (a process hung?)",
                self.timeout
            ))),
            Err(RecvTimeoutError::Disconnected) => Err(self.failure("worker 0 failed")),
        }
    }

    /// Closes the input, waits until every worker of every process has finished (at most the
    /// timeout) and joins the local workers.
    pub fn shutdown(mut self) -> Result<(), Error> {
        self.requests = None;
        let running = self.running.lock().ok().and_then(|mut r| r.take());
        match running {
            Some(r) => finish(r, Some(self.timeout)),
            None => Ok(()),
        }
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        // Without `shutdown` (an error path): never block on the workers.
        self.requests = None;
        if let Some(r) = self.running.get_mut().ok().and_then(|r| r.take()) {
            std::mem::forget(r.guards);
        }
    }
}

/// Waits for every local worker's report; joins them only when all ended well.
pub(crate) fn finish(r: Running, timeout: Option<Duration>) -> Result<(), Error> {
    let deadline = timeout.map(|t| Instant::now() + t);
    for _ in 0..r.workers {
        let got = match deadline {
            Some(d) => r
                .done
                .recv_timeout(d.saturating_duration_since(Instant::now()))
                .map_err(|_| "the workers did not finish in time".to_string()),
            None => r
                .done
                .recv()
                .map_err(|_| "the workers ended without a report".to_string()),
        };
        match got {
            Ok((_, Ok(()))) => {}
            Ok((i, Err(e))) => {
                std::mem::forget(r.guards);
                return Err(Error::Cluster(format!("worker {i}: {e}")));
            }
            Err(e) => {
                std::mem::forget(r.guards);
                return Err(Error::Cluster(e));
            }
        }
    }
    for j in r.guards.join() {
        j.map_err(|e| Error::Cluster(format!("a worker thread failed: {e}")))?;
    }
    Ok(())
}

/// A serving process (`cfg.process` > 0): runs the map round of every dispatch round until
/// process 0 closes the input (`Ok`), or fails as soon as a worker fails (`Err`: a peer died,
/// or no heartbeat from process 0 for `cfg.timeout`).
pub fn serve(cfg: &ClusterConfig) -> Result<(), Error> {
    if cfg.process == 0 {
        return Err(Error::Config(
            "process 0 owns the simulation; it does not serve".into(),
        ));
    }
    let running = start_dispatch(cfg, None)?;
    finish(running, None)
}
