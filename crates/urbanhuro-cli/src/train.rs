//! `urbanhuro train <experiment.toml> [--out DIR] [--resume]`: trains DSRQN with KSubMR dispatch
//! active (the generic trainer of `urbanhuro-dsrqn`, wired to `urbanhuro-policy`'s KSubMR here),
//! draws a progress bar with loss, epsilon and reward, and writes `train.ckpt` (full state),
//! `dsrqn.ckpt` (weights only, what `[dsrqn] checkpoint` points at), `curve.csv`, and its plot
//! `curve.svg` and `curve.png` (`urbanhuro_experiment::training_curve`).

use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;
use std::path::PathBuf;
use urbanhuro_dsrqn::checkpoint::{export_weights, load_any_train_state};
use urbanhuro_dsrqn::train::{CurveRow, Progress, TrainObserver};
use urbanhuro_dsrqn::TrainOptions;
use urbanhuro_experiment::training_curve::plot_training_curve;
use urbanhuro_experiment::ExperimentConfig;
use urbanhuro_policy::ksubmr::Ksubmr;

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

/// Runs `urbanhuro train`.
pub fn run(cfg: &ExperimentConfig, out: Option<PathBuf>, resume: bool) -> Result<()> {
    let d = &cfg.policy.dsrqn;
    let out = out.unwrap_or_else(|| PathBuf::from("runs").join(&cfg.name));
    let scenario = urbanhuro_experiment::runner::build_scenario(cfg, d.seed, d.train_rvs)?;
    let target = if std::io::stderr().is_terminal() {
        ProgressDrawTarget::stderr()
    } else {
        ProgressDrawTarget::hidden()
    };
    let pb = ProgressBar::with_draw_target(Some(d.episode_minutes as u64), target);
    pb.set_style(
        ProgressStyle::with_template("{prefix:>12} [{bar:30}] {pos}/{len} min {msg}")
            .expect("valid template")
            .progress_chars("=> "),
    );
    let mut bar = Bar { pb };
    tracing::info!(
        experiment = %cfg.name,
        episodes = d.episodes,
        rvs = d.train_rvs,
        minutes = d.episode_minutes,
        out = %out.display(),
        "training DSRQN"
    );
    let ksubmr = cfg.policy.ksubmr.clone();
    let t0 = std::time::Instant::now();
    let outcome = urbanhuro_dsrqn::train(
        d,
        &scenario,
        &cfg.sim,
        &cfg.reward,
        &|_| Box::new(Ksubmr::new(ksubmr.clone())),
        &TrainOptions {
            out_dir: out.clone(),
            resume,
        },
        &mut bar,
    )?;
    bar.pb.finish_and_clear();
    if let Some(why) = &outcome.resume_note {
        tracing::warn!("resumed from the previous checkpoint: {why}");
    }
    if outcome.stale_temps_removed > 0 {
        tracing::warn!(
            files = outcome.stale_temps_removed,
            "removed temporary files of an interrupted checkpoint write"
        );
    }
    let weights = out.join("dsrqn.ckpt");
    let state = load_any_train_state(&outcome.checkpoint)?;
    export_weights(&state, &weights).with_context(|| format!("exporting {}", weights.display()))?;
    let figures = plot_training_curve(&out)?;
    tracing::info!(
        wall_s = format!("{:.1}", t0.elapsed().as_secs_f64()),
        checkpoint = %outcome.checkpoint.display(),
        weights = %weights.display(),
        curve = %figures
            .iter()
            .map(|f| f.display().to_string())
            .collect::<Vec<_>>()
            .join(", "),
        "training finished"
    );
    Ok(())
}
