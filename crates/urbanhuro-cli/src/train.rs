//! `urbanhuro train <experiment.toml> [--out DIR] [--resume]`: trains DSRQN with KSubMR dispatch
//! active (the generic trainer of `urbanhuro-dsrqn`, wired to `urbanhuro-policy`'s KSubMR here),
//! draws a progress bar with loss, epsilon and reward, and writes `train.ckpt` (full state),
//! `dsrqn.ckpt` (weights only, what `[dsrqn] checkpoint` points at), `curve.csv`, and its plot
//! `curve.svg` and `curve.png` (`urbanhuro_experiment::training_curve`).
//!
//! With `--seeds 1,2,3` it trains one checkpoint per training seed (`[dsrqn] seed`) into
//! `DIR/seed-S/`, spread over a cluster's processes with the cluster flags of `run` (the task
//! farm of `urbanhuro-distributed`; each seed trains, and resumes with `--resume`, in `DIR/seed-S/`
//! on the host that runs it, and its weights and curve come back to process 0). Then process 0
//! runs each checkpoint's `urbanhuro` model on the held-out evaluation seeds (`--eval-seeds`,
//! default 101-110, at the file's fleet sizes) and writes `DIR/seeds.csv` and `DIR/seeds.md`,
//! naming the checkpoint whose robots cover the most cells. With `[dsrqn]
//! train_street_spacings_m` the episodes run on one synthetic city per street spacing, and each
//! checkpoint is evaluated on every one of them (the best seed: the highest mean, over the
//! layouts, of its robot coverage over the best seed's there).

use anyhow::{bail, Context, Result};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use serde::{Deserialize, Serialize};
use std::io::IsTerminal;
use std::path::Path;
use std::path::PathBuf;
use urbanhuro_dsrqn::checkpoint::{export_weights, load_any_train_state};
use urbanhuro_dsrqn::train::{CurveRow, Progress, TrainObserver};
use urbanhuro_dsrqn::{Teacher, TrainOptions};
use urbanhuro_experiment::training_curve::plot_training_curve;
use urbanhuro_experiment::ExperimentConfig;
use urbanhuro_policy::ksubmr::Ksubmr;
use urbanhuro_policy::routers::reassign::Reassign;
use urbanhuro_policy::routers::territory::TerritorySweep;
use urbanhuro_sim::RoutingPolicy;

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

/// Runs `urbanhuro train` (one seed, the file's `[dsrqn] seed`).
pub fn run(cfg: &ExperimentConfig, out: Option<PathBuf>, resume: bool) -> Result<()> {
    let out = out.unwrap_or_else(|| PathBuf::from("runs").join(&cfg.name));
    train_into(cfg, &out, resume, true).map(|_| ())
}

/// The scenarios of the training episodes: the configured one, or with
/// `[dsrqn] train_street_spacings_m` one synthetic city per street spacing (the rest of
/// `[scenario]` as configured).
fn training_scenarios(cfg: &ExperimentConfig) -> Result<Vec<urbanhuro_sim::Scenario>> {
    let d = &cfg.policy.dsrqn;
    let build = |c: &ExperimentConfig| -> Result<urbanhuro_sim::Scenario> {
        Ok(urbanhuro_experiment::runner::build_scenario(
            c,
            d.seed,
            d.max_fleet(),
        )?)
    };
    if d.train_street_spacings_m.is_empty() {
        return Ok(vec![build(cfg)?]);
    }
    if !matches!(
        cfg.scenario.kind,
        urbanhuro_experiment::ScenarioKind::Synthetic
    ) {
        bail!(
            "invalid value for `dsrqn.train_street_spacings_m`: training across street spacings \
             needs `scenario.kind = \"synthetic\"`"
        );
    }
    d.train_street_spacings_m
        .iter()
        .map(|&spacing| {
            let mut c = cfg.clone();
            c.scenario.synthetic.street_spacing_m = spacing;
            build(&c).with_context(|| {
                format!("building the training layout with street spacing {spacing} m")
            })
        })
        .collect()
}

/// Trains `cfg`'s DSRQN into `out`; returns the weights-only checkpoint's path.
fn train_into(cfg: &ExperimentConfig, out: &Path, resume: bool, bar_on: bool) -> Result<PathBuf> {
    let d = &cfg.policy.dsrqn;
    let out = out.to_path_buf();
    let scenarios = training_scenarios(cfg)?;
    let target = if bar_on && std::io::stderr().is_terminal() {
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
    // The teacher of `dsrqn.imitation_weight`, `explore_with_teacher` and `train_guide_bonus`
    // (asked only when one of them is on): `dsrqn.teacher`, REASSIGN (JointDS's router) or the
    // territory sweep as `urbanhuro-guided-territory`'s guide (homing).
    let reassign = cfg.policy.baselines.reassign.clone();
    let territory = cfg.policy.territory.clone();
    let kind = d.teacher;
    let teacher = move || -> Box<dyn RoutingPolicy> {
        match kind {
            Teacher::Reassign => Box::new(Reassign::new(reassign.clone())),
            Teacher::Territory => Box::new(TerritorySweep::new(territory.clone()).homing()),
        }
    };
    let t0 = std::time::Instant::now();
    let outcome = urbanhuro_dsrqn::train_with_teacher(
        d,
        &scenarios,
        &cfg.sim,
        &cfg.reward,
        &|_| Box::new(Ksubmr::new(ksubmr.clone())),
        Some(&teacher),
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
    Ok(weights)
}

/// What one training seed sends back to process 0.
#[derive(Serialize, Deserialize)]
struct Trained {
    seed: u64,
    weights: Vec<u8>,
    curve_csv: Vec<u8>,
    wall_s: f64,
}

/// One training seed's evaluation on one layout (`None`: the configured city), means per run.
struct SeedRow {
    seed: u64,
    layout: Option<f64>,
    rv: f64,
    cov: f64,
    rv_share: f64,
    od: f64,
    wall: f64,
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
        cfg.policy.dsrqn.seed = seed;
        let t0 = std::time::Instant::now();
        let weights = train_into(&cfg, &dir, resume, false).map_err(|e| format!("{e:#}"))?;
        let read = |p: &Path| std::fs::read(p).map_err(|e| format!("{}: {e}", p.display()));
        let t = Trained {
            seed,
            weights: read(&weights)?,
            curve_csv: read(&dir.join("curve.csv"))?,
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
        std::fs::write(dir.join("dsrqn.ckpt"), &t.weights).map_err(io)?;
        std::fs::write(dir.join("curve.csv"), &t.curve_csv).map_err(io)?;
        plot_training_curve(&dir).map_err(|e| e.to_string())?;
        walls[i] = t.wall_s;
        tracing::info!(
            seed = t.seed,
            wall_s = format!("{:.1}", t.wall_s),
            "seed trained"
        );
        Ok(())
    })?;
    // Each checkpoint's robots on the held-out seeds, with the file's dispatch and fleet sizes,
    // on every training layout (the configured city when there is one).
    let spacings = &cfg.policy.dsrqn.train_street_spacings_m;
    let layouts: Vec<Option<f64>> = if spacings.is_empty() {
        vec![None]
    } else {
        spacings.iter().copied().map(Some).collect()
    };
    let mut rows = Vec::new();
    for (&seed, wall) in seeds.iter().zip(&walls) {
        for &layout in &layouts {
            let mut e = cfg.clone();
            e.sweep.models = vec!["urbanhuro".into()];
            e.sweep.seeds = eval_seeds.to_vec();
            e.policy.dsrqn.checkpoint = Some(std::path::absolute(dir_of(seed).join("dsrqn.ckpt"))?);
            // The trained network on every layout, never the shipped open-grid one.
            e.policy.dsrqn.open_checkpoint = None;
            if let Some(spacing) = layout {
                e.scenario.synthetic.street_spacing_m = spacing;
            }
            let records = urbanhuro_experiment::runner::run_sweep(
                &e,
                jobs,
                &urbanhuro_experiment::runner::Quiet,
            )?;
            let mean = |f: &dyn Fn(&urbanhuro_sim::RunMetrics) -> f64| {
                records.iter().map(|r| f(&r.outcome.metrics)).sum::<f64>() / records.len() as f64
            };
            rows.push(SeedRow {
                seed,
                layout,
                rv: mean(&|m| m.rv_coverage_cells as f64),
                cov: mean(&|m| m.coverage_cells as f64),
                rv_share: mean(&|m| m.rv_coverage_ceiling_share()),
                od: mean(&|m| m.overdue_per_hour()),
                wall: *wall,
            });
        }
    }
    // The score of a seed: over the layouts, the mean of its robot coverage over the best
    // seed's on that layout (so a larger layout does not outweigh a smaller one).
    let score = |seed: u64| {
        layouts
            .iter()
            .map(|&l| {
                let of = |r: &&SeedRow| r.layout == l;
                let top = rows.iter().filter(of).map(|r| r.rv).fold(0.0, f64::max);
                let mine = rows
                    .iter()
                    .filter(of)
                    .find(|r| r.seed == seed)
                    .map_or(0.0, |r| r.rv);
                if top > 0.0 {
                    mine / top
                } else {
                    0.0
                }
            })
            .sum::<f64>()
            / layouts.len() as f64
    };
    let best = seeds
        .iter()
        .copied()
        .max_by(|&a, &b| score(a).total_cmp(&score(b)).then(b.cmp(&a)))
        .expect("one seed at least");
    let mut csv = String::from(
        "seed,rv_coverage_cells,coverage_cells,overdue_per_hour,train_wall_s,best,\
         street_spacing_m,rv_ceiling_share,score\n",
    );
    let eval_list = eval_seeds
        .iter()
        .map(u64::to_string)
        .collect::<Vec<_>>()
        .join(", ");
    let layout_text = if spacings.is_empty() {
        String::new()
    } else {
        format!(
            " on each training layout (street spacings {spacings:?} m); a seed's score is the \
             mean over the layouts of its robot coverage over the best seed's there"
        )
    };
    let mut md = format!(
        "# DSRQN training seeds of `{}`\n\nEach checkpoint's `urbanhuro` model on the held-out \
         evaluation seeds {eval_list} (fleet sizes {:?}){layout_text}; means per run. Best: seed \
         {best} (the highest score: robot-sensed cell-hours over the best seed's), \
         `seed-{best}/dsrqn.ckpt`. Training wall seconds are this invocation's: after \
         `--resume`, only the part it ran.\n\n| seed | street \
         spacing m | robot coverage (cell-hours) | robot share of the ceiling | coverage \
         (cell-hours) | overdue per hour | training wall s |\n|---|---|---|---|---|---|---|\n",
        cfg.name, cfg.sweep.rvs
    );
    for r in &rows {
        let mark = if r.seed == best { "yes" } else { "no" };
        let spacing = match (r.layout, &cfg.scenario.kind) {
            (Some(s), _) => s.to_string(),
            (None, urbanhuro_experiment::ScenarioKind::Synthetic) => {
                cfg.scenario.synthetic.street_spacing_m.to_string()
            }
            (None, _) => "-".to_string(),
        };
        let (seed, rv, cov, od, wall, share) = (r.seed, r.rv, r.cov, r.od, r.wall, r.rv_share);
        csv.push_str(&format!(
            "{seed},{rv:.1},{cov:.1},{od:.4},{wall:.1},{mark},{spacing},{share:.4},{:.4}\n",
            score(seed)
        ));
        let star = if seed == best { " (best)" } else { "" };
        md.push_str(&format!(
            "| {seed}{star} | {spacing} | {rv:.0} | {:.1} % | {cov:.0} | {od:.2} | {wall:.1} |\n",
            share * 100.0
        ));
    }
    std::fs::write(out.join("seeds.csv"), csv)?;
    std::fs::write(out.join("seeds.md"), md)?;
    tracing::info!(best, out = %out.display(), "wrote seeds.csv and seeds.md");
    Ok(())
}
