//! DSRQN training as an experiment (paper Sec. III-B.3; model-spec section 6): the scenarios of
//! the episodes, one training into a directory (the full checkpoint, the weights-only export the
//! `urbanhuro` model loads, the curve and its figure), and the choice among several training
//! seeds on held-out evaluation seeds (`seeds.csv`, `seeds.md`). The command line only wires
//! these to a progress bar and, for several seeds, to a cluster's task farm.
//!
//! `[train]` holds the recipe; absent, its defaults are the shipped network's, so
//! `urbanhuro train experiments/train.toml` rebuilds `models/dsrqn-default.ckpt`.

use crate::records::{SEEDS_CSV, SEEDS_MD, TRAINING_CHECKPOINT, TRAINING_WEIGHTS};
use crate::runner::{build_scenario, run_sweep, Quiet};
use crate::training_curve::plot_training_curve;
use crate::{ExperimentConfig, ScenarioKind};
use anyhow::{bail, Context, Result};
use std::path::{Path, PathBuf};
use urbanhuro_dsrqn::checkpoint::{export_weights, load_any_train_state};
use urbanhuro_dsrqn::{TrainConfig, TrainObserver, TrainOptions, TrainOutcome};
use urbanhuro_policy::ksubmr::Ksubmr;
use urbanhuro_sim::Scenario;

/// The training recipe of `cfg`: its `[train]`, or the shipped recipe.
pub fn recipe(cfg: &ExperimentConfig) -> TrainConfig {
    cfg.train.clone().unwrap_or_default()
}

/// The scenarios of the training episodes: the configured one, or with `train.street_spacings_m`
/// one synthetic city per street spacing (the rest of `[scenario]` as configured).
pub fn scenarios(cfg: &ExperimentConfig) -> Result<Vec<Scenario>> {
    let t = recipe(cfg);
    let build = |c: &ExperimentConfig| -> Result<Scenario> {
        Ok(build_scenario(c, t.seed, t.max_fleet())?)
    };
    if t.street_spacings_m.is_empty() {
        return Ok(vec![build(cfg)?]);
    }
    if !matches!(cfg.scenario.kind, ScenarioKind::Synthetic) {
        bail!(
            "invalid value for `train.street_spacings_m`: training across street spacings needs \
             `scenario.kind = \"synthetic\"`"
        );
    }
    t.street_spacings_m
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

/// One finished training.
pub struct Trained {
    /// The weights-only checkpoint (`DIR/dsrqn.ckpt`).
    pub weights: PathBuf,
    /// The trainer's outcome (curve, full checkpoint, resume notes).
    pub outcome: TrainOutcome,
}

/// Trains `cfg`'s DSRQN with KSubMR dispatch active into `out`: `train.ckpt` (full state),
/// `dsrqn.ckpt` (weights only), `curve.csv` and its figure.
pub fn train(
    cfg: &ExperimentConfig,
    out: &Path,
    resume: bool,
    observer: &mut dyn TrainObserver,
) -> Result<Trained> {
    let scenarios = scenarios(cfg)?;
    let ksubmr = cfg.policy.ksubmr.clone();
    let outcome = urbanhuro_dsrqn::train(
        &recipe(cfg),
        &scenarios,
        &cfg.sim,
        &cfg.reward,
        &|_| Box::new(Ksubmr::new(ksubmr.clone())),
        &TrainOptions {
            out_dir: out.to_path_buf(),
            resume,
        },
        observer,
    )?;
    debug_assert_eq!(outcome.checkpoint, out.join(TRAINING_CHECKPOINT));
    let weights = out.join(TRAINING_WEIGHTS);
    let state = load_any_train_state(&outcome.checkpoint)?;
    export_weights(&state, &weights).with_context(|| format!("exporting {}", weights.display()))?;
    plot_training_curve(out)?;
    Ok(Trained { weights, outcome })
}

/// One training seed's evaluation on one layout (`None`: the configured city), means per run.
#[derive(Clone, Debug)]
pub struct SeedRow {
    /// Training seed.
    pub seed: u64,
    /// Street spacing of the layout, if training ran across layouts.
    pub layout: Option<f64>,
    /// Robot-sensed cell-hours.
    pub rv: f64,
    /// Sensed cell-hours.
    pub cov: f64,
    /// Robots' share of the coverage ceiling.
    pub rv_share: f64,
    /// Overdue orders per hour.
    pub od: f64,
    /// Training wall seconds.
    pub wall: f64,
}

/// The layouts a training ran on (`None`: the configured city).
fn layouts(cfg: &ExperimentConfig) -> Vec<Option<f64>> {
    let spacings = &recipe(cfg).street_spacings_m;
    if spacings.is_empty() {
        vec![None]
    } else {
        spacings.iter().copied().map(Some).collect()
    }
}

/// Runs each trained network (`weights_of(seed)`, trained in `walls[i]` seconds) as the
/// `urbanhuro` model on the held-out `eval_seeds` at the file's fleet sizes, on every training
/// layout.
pub fn evaluate_seeds(
    cfg: &ExperimentConfig,
    seeds: &[u64],
    walls: &[f64],
    eval_seeds: &[u64],
    weights_of: &dyn Fn(u64) -> PathBuf,
    jobs: usize,
) -> Result<Vec<SeedRow>> {
    let mut rows = Vec::new();
    for (&seed, &wall) in seeds.iter().zip(walls) {
        for layout in layouts(cfg) {
            let mut e = cfg.clone();
            e.sweep.models = vec!["urbanhuro".into()];
            e.sweep.seeds = eval_seeds.to_vec();
            e.policy.dsrqn.checkpoint = Some(std::path::absolute(weights_of(seed))?);
            if let Some(spacing) = layout {
                e.scenario.synthetic.street_spacing_m = spacing;
            }
            let records = run_sweep(&e, jobs, &Quiet)?;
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
                wall,
            });
        }
    }
    Ok(rows)
}

/// The score of `seed` among `rows`: over the layouts, the mean of its robot coverage over the
/// best seed's on that layout (so a larger layout does not outweigh a smaller one).
pub fn score(rows: &[SeedRow], seed: u64) -> f64 {
    let mut layouts: Vec<Option<f64>> = Vec::new();
    for r in rows {
        if !layouts.contains(&r.layout) {
            layouts.push(r.layout);
        }
    }
    let per = |l: Option<f64>| {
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
    };
    layouts.iter().map(|&l| per(l)).sum::<f64>() / layouts.len().max(1) as f64
}

/// The best of `seeds` by [`score`] (ties: the lower seed).
pub fn best_seed(rows: &[SeedRow], seeds: &[u64]) -> Option<u64> {
    seeds
        .iter()
        .copied()
        .max_by(|&a, &b| score(rows, a).total_cmp(&score(rows, b)).then(b.cmp(&a)))
}

/// Writes `seeds.csv` and `seeds.md` of the evaluated `rows` into `out`; returns the best seed.
pub fn write_seed_report(
    cfg: &ExperimentConfig,
    out: &Path,
    seeds: &[u64],
    eval_seeds: &[u64],
    rows: &[SeedRow],
) -> Result<u64> {
    let best = best_seed(rows, seeds).context("no training seed")?;
    let spacings = recipe(cfg).street_spacings_m;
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
         `seed-{best}/{TRAINING_WEIGHTS}`. Training wall seconds are this invocation's: after \
         `--resume`, only the part it ran.\n\n| seed | street \
         spacing m | robot coverage (cell-hours) | robot share of the ceiling | coverage \
         (cell-hours) | overdue per hour | training wall s |\n|---|---|---|---|---|---|---|\n",
        cfg.name, cfg.sweep.rvs
    );
    for r in rows {
        let mark = if r.seed == best { "yes" } else { "no" };
        let spacing = match (r.layout, &cfg.scenario.kind) {
            (Some(s), _) => s.to_string(),
            (None, ScenarioKind::Synthetic) => cfg.scenario.synthetic.street_spacing_m.to_string(),
            (None, _) => "-".to_string(),
        };
        let (seed, rv, cov, od, wall, share) = (r.seed, r.rv, r.cov, r.od, r.wall, r.rv_share);
        csv.push_str(&format!(
            "{seed},{rv:.1},{cov:.1},{od:.4},{wall:.1},{mark},{spacing},{share:.4},{:.4}\n",
            score(rows, seed)
        ));
        let star = if seed == best { " (best)" } else { "" };
        md.push_str(&format!(
            "| {seed}{star} | {spacing} | {rv:.0} | {:.1} % | {cov:.0} | {od:.2} | {wall:.1} |\n",
            share * 100.0
        ));
    }
    std::fs::write(out.join(SEEDS_CSV), csv)?;
    std::fs::write(out.join(SEEDS_MD), md)?;
    Ok(best)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(seed: u64, layout: Option<f64>, rv: f64) -> SeedRow {
        SeedRow {
            seed,
            layout,
            rv,
            cov: 0.0,
            rv_share: 0.0,
            od: 0.0,
            wall: 0.0,
        }
    }

    /// A seed's score is its coverage over the best seed's, averaged over the layouts, so a
    /// seed best on the small layout and close on the large one beats one that wins the large
    /// layout by less than it loses the small one; ties go to the lower seed.
    #[test]
    fn the_best_seed_is_best_on_average_over_the_layouts() {
        let rows = [
            row(1, Some(0.0), 100.0),
            row(1, Some(200.0), 900.0),
            row(2, Some(0.0), 50.0),
            row(2, Some(200.0), 1_000.0),
        ];
        assert!((score(&rows, 1) - 0.95).abs() < 1e-12);
        assert!((score(&rows, 2) - 0.75).abs() < 1e-12);
        assert_eq!(best_seed(&rows, &[1, 2]), Some(1));
        let tie = [row(3, None, 10.0), row(4, None, 10.0)];
        assert_eq!(best_seed(&tie, &[3, 4]), Some(3));
    }
}
