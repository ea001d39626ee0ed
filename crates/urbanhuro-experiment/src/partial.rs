//! Finished runs kept one file each while a sweep goes on (`DIR/partial/`), so that an
//! interrupted sweep, on one machine or a cluster, loses no finished run: `urbanhuro run
//! --resume DIR` reads them, runs only the missing ones and writes the records exactly as an
//! uninterrupted sweep. The same encoding carries a record from a cluster's process to process 0.
//!
//! A record is encoded with bincode (every field, `f64`s bit for bit) behind a magic word and
//! the run's place in the matrix; `partial/config.toml` holds the configuration that ran, and a
//! resume with another configuration is an error rather than a mix of two sweeps. Files are
//! written to a temporary name and renamed, so a crash leaves a whole file or none.

use crate::config::ExperimentConfig;
use crate::records::PARTIAL_CONFIG as CONFIG;
pub use crate::records::PARTIAL_DIR;
use crate::runner::{plan, RunError, RunRecord, RunSpec, SweepRunner};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use urbanhuro_data::mdrplib_solution::MdrpSolution;
use urbanhuro_sim::RunOutcome;

const MAGIC: &[u8; 8] = b"UHREC\x00\x00\x02";

/// The part of a [`RunRecord`] a run produces (the spec travels as its index in the plan; the
/// inputs' report is the receiving side's own).
#[derive(Serialize, Deserialize)]
struct Wire {
    id: u64,
    model: String,
    rvs: u64,
    seed: u64,
    outcome: RunOutcome,
    orders_outside_run: (u64, u64),
    couriers: u64,
    wall_s: f64,
    dsrqn_checkpoint: Option<PathBuf>,
    mdrp: Option<MdrpSolution>,
    trajectory: Option<Vec<u8>>,
}

/// A record that cannot be read back.
#[derive(Debug, thiserror::Error)]
#[error("{}: {message}", path.display())]
pub struct PartialError {
    /// The file or directory.
    pub path: PathBuf,
    /// What is wrong.
    pub message: String,
}

/// A run's record as bytes.
pub fn encode(r: &RunRecord) -> Vec<u8> {
    let w = Wire {
        id: r.spec.id as u64,
        model: r.spec.model.name().to_string(),
        rvs: r.spec.rvs as u64,
        seed: r.spec.seed,
        outcome: r.outcome.clone(),
        orders_outside_run: r.orders_outside_run,
        couriers: r.couriers as u64,
        wall_s: r.wall_s,
        dsrqn_checkpoint: r.dsrqn_checkpoint.clone(),
        mdrp: r.mdrp.clone(),
        trajectory: r.trajectory.clone(),
    };
    let mut out = MAGIC.to_vec();
    out.extend(bincode::serialize(&w).expect("records serialize"));
    out
}

/// The record `bytes` encode, checked against `specs` (the sweep's plan): the run must be the
/// plan's run at its index. `inputs` is left empty.
pub fn decode(bytes: &[u8], specs: &[RunSpec]) -> Result<RunRecord, String> {
    let body = bytes
        .strip_prefix(MAGIC.as_slice())
        .ok_or("not an urbanhuro run record (or one of another version)")?;
    let w: Wire = bincode::deserialize(body).map_err(|e| format!("damaged record: {e}"))?;
    let spec = specs
        .get(w.id as usize)
        .filter(|s| s.model.name() == w.model && s.rvs as u64 == w.rvs && s.seed == w.seed)
        .ok_or_else(|| {
            format!(
                "record of {} rvs={} seed={} at matrix index {} is not a run of this sweep",
                w.model, w.rvs, w.seed, w.id
            )
        })?;
    Ok(RunRecord {
        spec: spec.clone(),
        outcome: w.outcome,
        orders_outside_run: w.orders_outside_run,
        couriers: w.couriers as usize,
        wall_s: w.wall_s,
        dsrqn_checkpoint: w.dsrqn_checkpoint,
        inputs: None,
        mdrp: w.mdrp,
        trajectory: w.trajectory,
    })
}

fn file_of(spec: &RunSpec) -> String {
    format!("{:04}-{}.rec", spec.id, spec.label())
}

/// The finished runs of one sweep's output directory.
pub struct Partial {
    dir: PathBuf,
    specs: Vec<RunSpec>,
}

impl Partial {
    /// Starts keeping the finished runs of `cfg`'s sweep in `out/partial/`; with `resume`, an
    /// existing directory must hold the same configuration and its runs are kept, otherwise it
    /// is emptied.
    pub fn open(out: &Path, cfg: &ExperimentConfig, resume: bool) -> Result<Partial, PartialError> {
        let dir = out.join(PARTIAL_DIR);
        let err = |path: &Path, e: std::io::Error| PartialError {
            path: path.to_path_buf(),
            message: e.to_string(),
        };
        let text = cfg.resolved_toml();
        let config = dir.join(CONFIG);
        if resume {
            match std::fs::read_to_string(&config) {
                Ok(t) if t == text => {}
                Ok(_) => {
                    return Err(PartialError {
                        path: config,
                        message: "the interrupted sweep ran another configuration (its file \
                                  or --set values differ); resume it with the same ones"
                            .into(),
                    })
                }
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                    return Err(PartialError {
                        path: config,
                        message: "nothing to resume: no interrupted sweep in this directory".into(),
                    })
                }
                Err(e) => return Err(err(&config, e)),
            }
        } else {
            if dir.exists() {
                std::fs::remove_dir_all(&dir).map_err(|e| err(&dir, e))?;
            }
            std::fs::create_dir_all(&dir).map_err(|e| err(&dir, e))?;
            std::fs::write(&config, text).map_err(|e| err(&config, e))?;
        }
        Ok(Partial {
            dir,
            specs: plan(cfg),
        })
    }

    /// The sweep's plan.
    pub fn specs(&self) -> &[RunSpec] {
        &self.specs
    }

    /// Keeps one finished run.
    pub fn save(&self, r: &RunRecord) -> Result<(), PartialError> {
        let path = self.dir.join(file_of(&r.spec));
        let tmp = path.with_extension("tmp");
        let io = |e: std::io::Error| PartialError {
            path: path.clone(),
            message: e.to_string(),
        };
        std::fs::write(&tmp, encode(r)).map_err(io)?;
        std::fs::rename(&tmp, &path).map_err(io)
    }

    /// The finished runs kept so far, in plan order (a damaged file is an error naming it;
    /// leftover temporary files are ignored).
    pub fn load(&self) -> Result<Vec<RunRecord>, PartialError> {
        let mut out = Vec::new();
        for spec in &self.specs {
            let path = self.dir.join(file_of(spec));
            match std::fs::read(&path) {
                Ok(b) => out.push(decode(&b, &self.specs).map_err(|message| PartialError {
                    path: path.clone(),
                    message,
                })?),
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                Err(e) => {
                    return Err(PartialError {
                        path,
                        message: e.to_string(),
                    })
                }
            }
        }
        Ok(out)
    }

    /// The runs of the plan not kept yet.
    pub fn missing(&self, done: &[RunRecord]) -> Vec<RunSpec> {
        self.specs
            .iter()
            .filter(|s| done.iter().all(|r| r.spec.id != s.id))
            .cloned()
            .collect()
    }

    /// The sweep is written: the kept runs are no longer needed.
    pub fn finish(self) -> Result<(), PartialError> {
        std::fs::remove_dir_all(&self.dir).map_err(|e| PartialError {
            path: self.dir.clone(),
            message: e.to_string(),
        })
    }
}

/// The whole sweep's records in plan order from the runs kept before (`done`) and those just
/// run (`fresh`). The first record carries its seed's input report, as an uninterrupted sweep's
/// does (`records::write_all` takes the report and the effective configuration from it); when
/// it was kept from before, its scenario is built again for that.
pub fn merge(
    cfg: &ExperimentConfig,
    done: Vec<RunRecord>,
    fresh: Vec<RunRecord>,
) -> Result<Vec<RunRecord>, RunError> {
    let mut all: Vec<RunRecord> = done.into_iter().chain(fresh).collect();
    all.sort_by_key(|r| r.spec.id);
    all.dedup_by_key(|r| r.spec.id);
    if let Some(first) = all.first_mut() {
        if first.inputs.is_none() {
            let runner = SweepRunner::new(cfg)?;
            first.inputs = Some(runner.scenario(first.spec.seed)?.1);
        }
    }
    Ok(all)
}

/// One run of a sweep as a task for another process: the configuration that runs it (as TOML,
/// so the receiving process needs no file of its own beyond the scenario's inputs) and the run's
/// index in the plan.
pub fn task_payload(cfg: &ExperimentConfig, spec: &RunSpec) -> Vec<u8> {
    bincode::serialize(&(cfg.resolved_toml(), spec.id as u64)).expect("payload serializes")
}

/// Runs the tasks of [`task_payload`] and returns each record [`encode`]d; holds the sweep's
/// [`SweepRunner`] (one per configuration received), so each seed's scenario is built once per
/// process.
#[derive(Default)]
pub struct RunTasks {
    runner: std::sync::Mutex<Option<(String, std::sync::Arc<SweepRunner>)>>,
}

impl RunTasks {
    /// Runs one task.
    pub fn run(&self, payload: &[u8]) -> Result<Vec<u8>, String> {
        let (text, id): (String, u64) =
            bincode::deserialize(payload).map_err(|e| format!("damaged task: {e}"))?;
        let runner = {
            let mut slot = self.runner.lock().unwrap_or_else(|e| e.into_inner());
            match slot.as_ref() {
                Some((t, r)) if *t == text => r.clone(),
                _ => {
                    let cfg = ExperimentConfig::from_toml_str(
                        &text,
                        Path::new("<configuration from process 0>"),
                        &[],
                    )
                    .map_err(|e| e.to_string())?;
                    let r = std::sync::Arc::new(SweepRunner::new(&cfg).map_err(|e| e.to_string())?);
                    *slot = Some((text, r.clone()));
                    r
                }
            }
        };
        let specs = plan(runner.config());
        let spec = specs
            .get(id as usize)
            .ok_or_else(|| format!("run {id} is not in the sweep's plan"))?;
        let record = runner
            .run(spec, &crate::runner::Quiet, None)
            .map_err(|e| e.to_string())?;
        Ok(encode(&record))
    }
}
