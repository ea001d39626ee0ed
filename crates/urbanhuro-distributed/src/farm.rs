//! A task farm on timely dataflow: many independent tasks (a sweep's runs, training seeds)
//! spread over every worker of every process, their results gathered at process 0.
//!
//! ```text
//! every worker: "w has k free slots" --exchange(0)--> worker 0, which holds the task queue
//! worker 0: the next tasks, addressed to w --exchange(w)--> worker w
//!     w hands them to its process's pool of `jobs` threads, asks again as each one ends, and
//!     sends each result --exchange(0)--> worker 0 --> the caller of `farm_lead`
//! ```
//!
//! Workers pull tasks as their threads free up (work stealing from one queue, in the caller's
//! order: put the longest first), so a long task does not hold up a worker that is owed others.
//! Which worker runs a task depends on timing, but a task's result depends only on its payload,
//! so the results are those of one process running every task. Tasks run on the pool, never on
//! a worker thread, so every worker keeps stepping: a process that dies closes its sockets and
//! the survivors' next step (at most [`PARK`] later) fails with an error; a process that hangs
//! holds the result stream's frontier still, and worker 0 gives up after the timeout (every
//! worker advances its inputs every [`HEARTBEAT`]).

use crate::driver::{finish, start, Running, HEARTBEAT, PARK};
use crate::{ClusterConfig, Error};
use serde::{Deserialize, Serialize};
use std::cell::RefCell;
use std::rc::Rc;
use std::sync::mpsc::{channel, RecvTimeoutError, Sender};
use std::sync::{Arc, Mutex};
use std::time::Instant;
use timely::dataflow::operators::vec::{Input, Map};
use timely::dataflow::operators::{Exchange, Probe};
use timely::dataflow::{InputHandleVec, ProbeHandle};
use timely::worker::Worker;

/// What runs one task: its payload in, its result (or why it failed) out. Called on the pool's
/// threads, any number at once.
pub type Task = Arc<dyn Fn(Vec<u8>) -> Result<Vec<u8>, String> + Send + Sync>;

#[derive(Clone, Debug, Serialize, Deserialize)]
struct TaskMsg {
    /// The worker that asked for it.
    worker: u64,
    position: u64,
    payload: Vec<u8>,
}

/// A worker's request for `slots` more tasks.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct AskMsg {
    worker: u64,
    slots: u64,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
struct ResultMsg {
    position: u64,
    result: Result<Vec<u8>, String>,
}

/// One task's result as process 0 receives it.
pub type FarmResult = (usize, Result<Vec<u8>, String>);

struct Lead {
    tasks: Vec<Vec<u8>>,
    results: Sender<FarmResult>,
}

/// The pool of one process, shared by its workers.
fn pool(jobs: usize) -> Result<Arc<rayon::ThreadPool>, Error> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(jobs.max(1))
        .thread_name(|i| format!("urbanhuro-farm-{i}"))
        .build()
        .map(Arc::new)
        .map_err(|e| Error::Cluster(format!("thread pool: {e}")))
}

fn start_farm(
    cfg: &ClusterConfig,
    jobs: usize,
    task: Task,
    lead: Option<Lead>,
) -> Result<Running, Error> {
    let pool = pool(jobs)?;
    let lead = Arc::new(Mutex::new(lead));
    let timeout = cfg.timeout;
    // Each worker keeps its share of the process's threads busy.
    let slots = (jobs / cfg.workers).max(1);
    start(cfg, move |worker, ready| {
        let lead = if worker.index() == 0 {
            let taken = lead.lock().map_err(|_| "farm lock poisoned")?.take();
            Some(taken.ok_or("worker 0 runs in process 0 only: this process has no tasks")?)
        } else {
            None
        };
        work(worker, ready, &pool, &task, lead, slots, timeout)
    })
}

/// Worker 0: answers the requests `asked` with tasks from `queue` (as many as each asker has
/// free slots) and advances the task input after a send or on a heartbeat.
fn hand_out(
    input: &mut InputHandleVec<u64, TaskMsg>,
    asked: &mut Vec<AskMsg>,
    queue: &mut std::collections::VecDeque<(u64, Vec<u8>)>,
    beat_now: bool,
) {
    let mut sent = false;
    for ask in asked.drain(..) {
        for _ in 0..ask.slots {
            let Some((position, payload)) = queue.pop_front() else {
                break;
            };
            input.send(TaskMsg {
                worker: ask.worker,
                position,
                payload,
            });
            sent = true;
        }
    }
    if sent || beat_now {
        let next = *input.time() + 1;
        input.advance_to(next);
    }
}

/// Runs task `m` on `pool`, sending its result (a panic becomes an error) to `tx` and waking
/// the worker, which parks between steps.
fn spawn_task(pool: &rayon::ThreadPool, task: &Task, m: TaskMsg, tx: Sender<ResultMsg>) {
    let task = Arc::clone(task);
    let waker = std::thread::current();
    pool.spawn(move || {
        let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| task(m.payload)))
            .unwrap_or_else(|p| Err(crate::driver::panic_message(p)));
        let _ = tx.send(ResultMsg {
            position: m.position,
            result,
        });
        waker.unpark();
    });
}

fn work(
    worker: &mut Worker,
    ready: &dyn Fn(),
    pool: &rayon::ThreadPool,
    task: &Task,
    lead: Option<Lead>,
    slots: usize,
    timeout: std::time::Duration,
) -> Result<(), String> {
    let me = worker.index() as u64;
    let mut asks_in = InputHandleVec::<u64, AskMsg>::new();
    let mut tasks_in = InputHandleVec::<u64, TaskMsg>::new();
    let mut results_in = InputHandleVec::<u64, ResultMsg>::new();
    let task_probe = ProbeHandle::new();
    let result_probe = ProbeHandle::new();
    let asked: Rc<RefCell<Vec<AskMsg>>> = Rc::default();
    let arrived: Rc<RefCell<Vec<TaskMsg>>> = Rc::default();
    let gathered: Rc<RefCell<Vec<ResultMsg>>> = Rc::default();
    let (q, a, g) = (Rc::clone(&asked), Rc::clone(&arrived), Rc::clone(&gathered));
    worker.dataflow::<u64, _, _>(|scope| {
        scope
            .input_from(&mut asks_in)
            .exchange(|_: &AskMsg| 0)
            .map(move |m: AskMsg| q.borrow_mut().push(m));
        scope
            .input_from(&mut tasks_in)
            .exchange(|m: &TaskMsg| m.worker)
            .map(move |m: TaskMsg| a.borrow_mut().push(m))
            .probe_with(&task_probe);
        scope
            .input_from(&mut results_in)
            .exchange(|_: &ResultMsg| 0)
            .map(move |r: ResultMsg| g.borrow_mut().push(r))
            .probe_with(&result_probe);
    });
    ready();
    // Worker 0 holds the queue; the other workers never send tasks.
    let mut queue: std::collections::VecDeque<(u64, Vec<u8>)> = match &lead {
        Some(l) => l
            .tasks
            .iter()
            .cloned()
            .enumerate()
            .map(|(i, t)| (i as u64, t))
            .collect(),
        None => Default::default(),
    };
    // (Dropped explicitly: a shadowed handle would stay open to the end of the function.)
    let mut tasks_in = if lead.is_some() && !queue.is_empty() {
        Some(tasks_in)
    } else {
        drop(tasks_in);
        None
    };
    let mut asks_in = Some(asks_in);
    asks_in.as_mut().expect("open").send(AskMsg {
        worker: me,
        slots: slots as u64,
    });
    let (done_tx, done_rx) = channel::<ResultMsg>();
    let mut results_in = Some(results_in);
    let mut outstanding = 0usize;
    let mut beat = Instant::now();
    let mut first = true;
    let frontier = || result_probe.with_frontier(|f| f.iter().next().copied());
    let (mut last, mut moved) = (frontier(), Instant::now());
    loop {
        let alive = worker.step_or_park(Some(PARK));
        // Worker 0: answer the requests from the queue, then close the task input when empty.
        let beat_now = beat.elapsed() >= HEARTBEAT;
        // Inputs advance only after a send (which flushes it) or on a heartbeat: advancing at
        // every step would wake every worker of every process at every step, a busy loop.
        if let Some(input) = tasks_in.as_mut() {
            hand_out(input, &mut asked.borrow_mut(), &mut queue, beat_now);
        }
        if queue.is_empty() {
            drop(tasks_in.take());
        }
        asked.borrow_mut().clear();
        for m in arrived.borrow_mut().drain(..) {
            outstanding += 1;
            spawn_task(pool, task, m, done_tx.clone());
        }
        let mut finished = 0u64;
        while let Ok(r) = done_rx.try_recv() {
            outstanding -= 1;
            finished += 1;
            if let Some(input) = results_in.as_mut() {
                input.send(r);
            }
        }
        if let Some(input) = asks_in.as_mut() {
            if finished > 0 {
                input.send(AskMsg {
                    worker: me,
                    slots: finished,
                });
            }
            if finished > 0 || beat_now || first {
                let next = *input.time() + 1;
                input.advance_to(next);
            }
        }
        first = false;
        if let Some(input) = results_in.as_mut() {
            if finished > 0 || beat_now {
                let next = *input.time() + 1;
                input.advance_to(next);
            }
        }
        if beat_now {
            beat = Instant::now();
        }
        // No task will come any more and every one given here is done: close the inputs.
        if task_probe.done() && outstanding == 0 && arrived.borrow().is_empty() {
            drop(asks_in.take());
            drop(results_in.take());
        }
        if let Some(l) = &lead {
            for r in gathered.borrow_mut().drain(..) {
                let _ = l.results.send((r.position as usize, r.result));
            }
            let now = frontier();
            if now != last {
                (last, moved) = (now, Instant::now());
            } else if now.is_some() && moved.elapsed() > timeout {
                return Err(format!(
                    "no progress from the other processes for {timeout:?} (one hung or the \
                     network is down)"
                ));
            }
        }
        if !alive {
            return Ok(());
        }
    }
}

/// Process 0: runs `tasks` over the cluster (`task` runs them here too), calling `on_result`
/// with each task's position and result as it arrives (any order), and returns when every
/// task is done and every process has finished. Fails as soon as a task fails, `on_result`
/// fails, or a process dies or hangs.
pub fn farm_lead(
    cfg: &ClusterConfig,
    jobs: usize,
    tasks: Vec<Vec<u8>>,
    task: Task,
    mut on_result: impl FnMut(usize, Vec<u8>) -> Result<(), String>,
) -> Result<(), Error> {
    if cfg.process != 0 {
        return Err(Error::Config(format!(
            "process {} serves; only process 0 leads the farm",
            cfg.process
        )));
    }
    let n = tasks.len();
    let (tx, rx) = channel();
    let running = start_farm(cfg, jobs, task, Some(Lead { tasks, results: tx }))?;
    let mut left = n;
    let fail = |running: Running, e: String| {
        // A local worker's error says more than the symptom seen here.
        let cause = running
            .done
            .recv_timeout(std::time::Duration::from_secs(2))
            .ok()
            .and_then(|(i, r)| r.err().map(|e| format!("worker {i}: {e}")));
        std::mem::forget(running);
        Error::Cluster(cause.unwrap_or(e))
    };
    while left > 0 {
        match rx.recv_timeout(PARK) {
            Ok((position, Ok(bytes))) => {
                left -= 1;
                if let Err(e) = on_result(position, bytes) {
                    return Err(fail(running, e));
                }
            }
            Ok((position, Err(e))) => return Err(fail(running, format!("task {position}: {e}"))),
            Err(RecvTimeoutError::Timeout) => {
                if let Ok((i, Err(e))) = running.done.try_recv() {
                    std::mem::forget(running);
                    return Err(Error::Cluster(format!("worker {i}: {e}")));
                }
            }
            Err(RecvTimeoutError::Disconnected) => {
                return Err(fail(running, "worker 0 ended before every result".into()))
            }
        }
    }
    finish(running, Some(cfg.timeout))
}

/// Every other process: runs the tasks the farm assigns to its workers until process 0 has
/// every result (`Ok`), or fails as soon as a worker fails (a peer died or hung).
pub fn farm_serve(cfg: &ClusterConfig, jobs: usize, task: Task) -> Result<(), Error> {
    if cfg.process == 0 {
        return Err(Error::Config(
            "process 0 leads the farm; it does not serve".into(),
        ));
    }
    let running = start_farm(cfg, jobs, task, None)?;
    finish(running, None)
}

/// The results of a farm in task order, for callers that want them all at the end.
pub fn farm_collect(
    cfg: &ClusterConfig,
    jobs: usize,
    tasks: Vec<Vec<u8>>,
    task: Task,
) -> Result<Vec<Vec<u8>>, Error> {
    let mut out: Vec<Option<Vec<u8>>> = vec![None; tasks.len()];
    farm_lead(cfg, jobs, tasks, task, |i, b| {
        out[i] = Some(b);
        Ok(())
    })?;
    Ok(out.into_iter().map(|b| b.expect("every task")).collect())
}
