//! `urbanhuro train <experiment.toml> [--out DIR] [--resume]`: trains DSRQN with KSubMR dispatch
//! active ([`urbanhuro_experiment::training`]) with a progress bar of loss, epsilon and reward,
//! and writes `train.ckpt` (full state), `dsrqn.ckpt` (weights only, what `[dsrqn] checkpoint`
//! points at), `curve.csv`, and its plot `curve.svg` and `curve.png`.
//!
//! With `--seeds 1,2,3` it trains one checkpoint per training seed (`[train] seed`) into
//! `DIR/seed-S/`, spread over a cluster's processes with the cluster flags of `run` (the task
//! farm of `urbanhuro-distributed`; each seed trains, and resumes with `--resume`, in `DIR/seed-S/`
//! on the host that runs it, and its weights and curve come back to process 0). Then process 0
//! evaluates each checkpoint on the held-out seeds (`--eval-seeds`, default 101-110) and writes
//! `DIR/seeds.csv` and `DIR/seeds.md`, naming the best
//! ([`urbanhuro_experiment::training::write_seed_report`]).

use anyhow::{bail, Result};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use serde::{Deserialize, Serialize};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use urbanhuro_dsrqn::train::{CurveRow, Progress, TrainObserver};
use urbanhuro_experiment::records::{CURVE_CSV, TRAINING_WEIGHTS};
use urbanhuro_experiment::training_curve::plot_training_curve;
use urbanhuro_experiment::{training, ExperimentConfig};

struct Bar {
    pb: ProgressBar,
}

impl TrainObserver for Bar {
    fn started(&mut self, first: u32, total: u32) {
        if first > 0 {
            tracing::info!(episode = first, total, "resuming training");
        }
    }
    fn slot(&mut self, p: &Progress) {
        self.pb.set_length(p.slots as u64);
        self.pb.set_position(p.slot as u64);
        self.pb.set_prefix(format!("episode {}", p.episode));
        self.pb.set_message(format!(
            "loss {:.4} eps {:.3} reward {:.3} steps {}",
            p.loss, p.epsilon, p.reward, p.train_steps
        ));
    }
    fn episode(&mut self, r: &CurveRow) {
        tracing::info!(
            episode = r.episode,
            start = r.start_minute,
            transitions = r.transitions,
            train_steps = r.train_steps,
            epsilon = format!("{:.3}", r.epsilon),
            loss = format!("{:.4}", r.mean_loss),
            reward = format!("{:.4}", r.reward_per_transition),
            rv_fresh_cells = r.rv_fresh_cells,
            overdue = r.overdue,
            "episode done"
        );
    }
}

/// Runs `urbanhuro train` (one seed, the file's `[train] seed`).
pub fn run(cfg: &ExperimentConfig, out: Option<PathBuf>, resume: bool) -> Result<()> {
    let out = out.unwrap_or_else(|| PathBuf::from("runs").join(&cfg.name));
    train_into(cfg, &out, resume, true).map(|_| ())
}

/// Trains `cfg`'s DSRQN into `out` with a progress bar (when `bar_on` and stderr is a
/// terminal); returns the weights-only checkpoint's path.
fn train_into(cfg: &ExperimentConfig, out: &Path, resume: bool, bar_on: bool) -> Result<PathBuf> {
    let t = training::recipe(cfg);
    let target = if bar_on && std::io::stderr().is_terminal() {
        ProgressDrawTarget::stderr()
    } else {
        ProgressDrawTarget::hidden()
    };
    let pb = ProgressBar::with_draw_target(Some(t.episode_minutes as u64), target);
    pb.set_style(
        ProgressStyle::with_template("{prefix:>12} [{bar:30}] {pos}/{len} min {msg}")
            .expect("valid template")
            .progress_chars("=> "),
    );
    let mut bar = Bar { pb };
    tracing::info!(
        experiment = %cfg.name,
        episodes = t.episodes,
        fleets = ?t.fleets,
        minutes = t.episode_minutes,
        out = %out.display(),
        "training DSRQN"
    );
    let t0 = std::time::Instant::now();
    let trained = training::train(cfg, out, resume, &mut bar)?;
    bar.pb.finish_and_clear();
    if let Some(why) = &trained.outcome.resume_note {
        tracing::warn!("resumed from the previous checkpoint: {why}");
    }
    if trained.outcome.stale_temps_removed > 0 {
        tracing::warn!(
            files = trained.outcome.stale_temps_removed,
            "removed temporary files of an interrupted checkpoint write"
        );
    }
    tracing::info!(
        wall_s = format!("{:.1}", t0.elapsed().as_secs_f64()),
        checkpoint = %trained.outcome.checkpoint.display(),
        weights = %trained.weights.display(),
        "training finished"
    );
    Ok(trained.weights)
}

/// What one training seed sends back to process 0.
#[derive(Serialize, Deserialize)]
struct Trained {
    seed: u64,
    weights: Vec<u8>,
    curve_csv: Vec<u8>,
    wall_s: f64,
}

/// One seed of `--seeds` as a farm task: the configuration, the seed, its directory, resume.
type SeedTask = (String, u64, PathBuf, bool);

fn train_task() -> crate::cluster::Task {
    std::sync::Arc::new(|payload: Vec<u8>| {
        let (text, seed, dir, resume): SeedTask =
            bincode::deserialize(&payload).map_err(|e| format!("damaged task: {e}"))?;
        let mut cfg = ExperimentConfig::from_toml_str(
            &text,
            Path::new("<configuration from process 0>"),
            &[],
        )
        .map_err(|e| e.to_string())?;
        cfg.train.get_or_insert_with(Default::default).seed = seed;
        let t0 = std::time::Instant::now();
        let weights = train_into(&cfg, &dir, resume, false).map_err(|e| format!("{e:#}"))?;
        let read = |p: &Path| std::fs::read(p).map_err(|e| format!("{}: {e}", p.display()));
        let t = Trained {
            seed,
            weights: read(&weights)?,
            curve_csv: read(&dir.join(CURVE_CSV))?,
            wall_s: t0.elapsed().as_secs_f64(),
        };
        Ok(bincode::serialize(&t).expect("serializes"))
    })
}

/// `urbanhuro train --seeds`: one checkpoint per seed over the cluster (or this process), then
/// their evaluation on `eval_seeds` in this process, `seeds.csv` and `seeds.md`.
pub fn run_seeds(
    cfg: &ExperimentConfig,
    out: Option<PathBuf>,
    resume: bool,
    seeds: &[u64],
    eval_seeds: &[u64],
    jobs: usize,
    cluster: &crate::cluster::ClusterArgs,
) -> Result<()> {
    if cluster.serves() {
        return crate::cluster::serve_farm(cluster, jobs, train_task());
    }
    if seeds.is_empty() || eval_seeds.is_empty() {
        bail!("--seeds and --eval-seeds need at least one seed each");
    }
    if let Some(s) = seeds.iter().find(|s| eval_seeds.contains(s)) {
        bail!("seed {s} is both a training and an evaluation seed: evaluation seeds are held out");
    }
    let out = out.unwrap_or_else(|| PathBuf::from("runs").join(&cfg.name));
    let text = cfg.resolved_toml();
    let dir_of = |s: u64| out.join(format!("seed-{s}"));
    let tasks: Vec<Vec<u8>> = seeds
        .iter()
        .map(|&s| {
            let t: SeedTask = (text.clone(), s, std::path::absolute(dir_of(s))?, resume);
            Ok(bincode::serialize(&t).expect("serializes"))
        })
        .collect::<Result<_>>()?;
    tracing::info!(seeds = ?seeds, processes = cluster.processes.unwrap_or(1), "training one checkpoint per seed");
    let mut walls = vec![0.0; seeds.len()];
    crate::cluster::farm(cluster, jobs, tasks, train_task(), &mut |i, bytes| {
        let t: Trained = bincode::deserialize(&bytes).map_err(|e| e.to_string())?;
        let dir = dir_of(t.seed);
        let io = |e: std::io::Error| format!("{}: {e}", dir.display());
        std::fs::create_dir_all(&dir).map_err(io)?;
        std::fs::write(dir.join(TRAINING_WEIGHTS), &t.weights).map_err(io)?;
        std::fs::write(dir.join(CURVE_CSV), &t.curve_csv).map_err(io)?;
        plot_training_curve(&dir).map_err(|e| e.to_string())?;
        walls[i] = t.wall_s;
        tracing::info!(
            seed = t.seed,
            wall_s = format!("{:.1}", t.wall_s),
            "seed trained"
        );
        Ok(())
    })?;
    let rows = training::evaluate_seeds(
        cfg,
        seeds,
        &walls,
        eval_seeds,
        &|s| dir_of(s).join(TRAINING_WEIGHTS),
        jobs,
    )?;
    let best = training::write_seed_report(cfg, &out, seeds, eval_seeds, &rows)?;
    tracing::info!(best, out = %out.display(), "wrote seeds.csv and seeds.md");
    Ok(())
}
