//! `urbanhuro replay`: one self-contained HTML page that plays back the runs of a run directory
//! (beyond the paper, which shows only aggregate figures): the city's cells coloured by minutes
//! since last sensed (Sec. III-A's sensing memory as the scale), robots and couriers as dots
//! (idle or holding orders), waiting pickups, drop-offs of orders on board and overdue orders, a
//! time slider with play/pause and speed, up to four models side by side on one clock, and the
//! hourly overdue, coverage and courier-income curves of `hourly.csv` with a cursor at the
//! current minute.
//!
//! The page needs no network and no server: the trajectory files ([`crate::trajectory`]) are
//! embedded as base64 and decoded by the browser's own `DecompressionStream("gzip")`. The page
//! is `assets/replay.html` with the runs and the hourly rows filled in. It writes its state to
//! `<body>` data attributes (`data-status` "ready" or "failed", `data-errors`, `data-minute`, and
//! `data-mapI` = "left,top,scale,width,height" of panel I's map canvas), which the headless
//! Chromium test reads; a URL fragment `#minute=M` opens it at minute M of the day, `&speed=S`
//! (1, 5, 15 or 60 minutes per second) sets the speed and `&play` starts playing.

use crate::records::{display_name, model_rank, Records, TRAJECTORIES_DIR};
use crate::trajectory::{file_name, RunLabel, Trajectory};
use base64::Engine;
use std::path::{Path, PathBuf};

const TEMPLATE: &str = include_str!("../assets/replay.html");
/// Most models one page shows side by side.
pub const MAX_MODELS: usize = 4;

/// Which runs of a directory to replay; `None` picks a default.
#[derive(Clone, Debug, Default)]
pub struct ReplaySelection {
    /// Models (default: UrbanHuRo and the first other model in paper order, or the first two).
    pub models: Option<Vec<String>>,
    /// Fleet size (default: the smallest with trajectories).
    pub rvs: Option<u64>,
    /// Seed (default: the smallest with trajectories).
    pub seed: Option<u64>,
}

/// What a replay page holds.
#[derive(Clone, Debug, PartialEq)]
pub struct ReplayPage {
    /// Models shown, in order.
    pub models: Vec<String>,
    /// Fleet size.
    pub rvs: u64,
    /// Seed.
    pub seed: u64,
    /// Bytes of the page.
    pub bytes: u64,
}

/// A replay could not be made.
#[derive(Debug, thiserror::Error)]
#[error("{}: {message}", path.display())]
pub struct ReplayError {
    /// The file or directory concerned.
    pub path: PathBuf,
    /// What is wrong.
    pub message: String,
}

/// The run of each trajectory file in `dir/trajectories/`.
fn available(dir: &Path) -> Result<Vec<RunLabel>, ReplayError> {
    let tdir = dir.join(TRAJECTORIES_DIR);
    let err = |message: String| ReplayError {
        path: tdir.clone(),
        message,
    };
    let entries = std::fs::read_dir(&tdir).map_err(|e| {
        err(format!(
            "{e} (no trajectories: run the sweep with `--trajectories` or `[record] trajectories = true`)"
        ))
    })?;
    let mut out = Vec::new();
    for e in entries {
        let name = e.map_err(|e| err(e.to_string()))?.file_name();
        let name = name.to_string_lossy();
        let Some(stem) = name.strip_suffix(".uhtr") else {
            continue;
        };
        match RunLabel::parse(stem) {
            Some(p) => out.push(p),
            None => return Err(err(format!("`{name}` is not named MODEL-rvsN-seedS.uhtr"))),
        }
    }
    if out.is_empty() {
        return Err(err("no trajectory files".into()));
    }
    out.sort_by_key(|a| (model_rank(&a.model), a.rvs, a.seed));
    Ok(out)
}

/// Resolves a selection against the files present.
fn choose(
    dir: &Path,
    have: &[RunLabel],
    sel: &ReplaySelection,
) -> Result<(Vec<String>, u64, u64), ReplayError> {
    let err = |message: String| ReplayError {
        path: dir.join(TRAJECTORIES_DIR),
        message,
    };
    let rvs = sel
        .rvs
        .unwrap_or_else(|| have.iter().map(|h| h.rvs).min().expect("not empty"));
    let seed = sel.seed.unwrap_or_else(|| {
        have.iter()
            .filter(|h| h.rvs == rvs)
            .map(|h| h.seed)
            .min()
            .unwrap_or(0)
    });
    let at: Vec<&String> = have
        .iter()
        .filter(|h| h.rvs == rvs && h.seed == seed)
        .map(|h| &h.model)
        .collect();
    let listing = || have.iter().map(file_name).collect::<Vec<_>>().join(", ");
    if at.is_empty() {
        return Err(err(format!(
            "no trajectory for {rvs} RVs and seed {seed}; present: {}",
            listing()
        )));
    }
    let models = match &sel.models {
        Some(m) => {
            if m.is_empty() || m.len() > MAX_MODELS {
                return Err(err(format!(
                    "--models takes 1 to {MAX_MODELS} models, got {}",
                    m.len()
                )));
            }
            for x in m {
                if !at.contains(&x) {
                    return Err(err(format!(
                        "no trajectory of `{x}` for {rvs} RVs and seed {seed}; present: {}",
                        listing()
                    )));
                }
            }
            m.clone()
        }
        None => {
            let mut m: Vec<String> = Vec::new();
            if let Some(u) = at.iter().find(|x| x.as_str() == "urbanhuro") {
                m.push((*u).clone());
            }
            for x in &at {
                if m.len() < 2 && !m.contains(x) {
                    m.push((*x).clone());
                }
            }
            m
        }
    };
    Ok((models, rvs, seed))
}

/// Writes the replay page of `sel`'s runs of `run_dir` to `out`.
pub fn write_replay(
    run_dir: &Path,
    sel: &ReplaySelection,
    out: &Path,
) -> Result<ReplayPage, ReplayError> {
    let have = available(run_dir)?;
    let (models, rvs, seed) = choose(run_dir, &have, sel)?;
    let records = Records::read(run_dir).map_err(|e| ReplayError {
        path: run_dir.to_path_buf(),
        message: e.to_string(),
    })?;
    let experiment = std::fs::read_to_string(run_dir.join(crate::records::RESOLVED_TOML))
        .ok()
        .and_then(|t| t.parse::<toml::Table>().ok())
        .and_then(|t| t.get("name").and_then(|n| n.as_str().map(String::from)))
        .unwrap_or_else(|| run_dir.display().to_string());
    let mut elements = String::new();
    let mut runs = Vec::new();
    for (i, m) in models.iter().enumerate() {
        let label = RunLabel {
            model: m.clone(),
            rvs,
            seed,
        };
        let path = run_dir.join(TRAJECTORIES_DIR).join(file_name(&label));
        let bytes = std::fs::read(&path).map_err(|e| ReplayError {
            path: path.clone(),
            message: e.to_string(),
        })?;
        // Decoded here too, so a damaged file is an error now rather than a blank page later.
        Trajectory::decode(&bytes).map_err(|e| ReplayError {
            path: path.clone(),
            message: e.to_string(),
        })?;
        let b64 = base64::engine::general_purpose::STANDARD.encode(&bytes);
        elements.push_str(&format!(
            "<script type=\"application/octet-stream\" id=\"run-{i}\">{b64}</script>\n"
        ));
        let hourly: Vec<serde_json::Value> = records
            .hourly
            .iter()
            .filter(|h| &h.model == m && h.rvs == rvs && h.seed == seed)
            .map(|h| {
                serde_json::json!({
                    "hour": h.hour,
                    "overdue": h.overdue,
                    "coverage": h.coverage_cells,
                    "income": h.courier_income_per_hour,
                })
            })
            .collect();
        runs.push(serde_json::json!({
            "model": m,
            "name": display_name(m),
            "element": format!("run-{i}"),
            "hourly": hourly,
        }));
    }
    // `<\/` inside a script is `</` to JSON and cannot close the element.
    let data = serde_json::json!({ "experiment": experiment, "runs": runs })
        .to_string()
        .replace("</", "<\\/");
    let page = TEMPLATE
        .replacen("<!--URBANHURO_RUNS-->", &elements, 1)
        .replacen("/*URBANHURO_DATA*/null", &data, 1);
    if let Some(parent) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(|e| ReplayError {
            path: parent.to_path_buf(),
            message: e.to_string(),
        })?;
    }
    std::fs::write(out, &page).map_err(|e| ReplayError {
        path: out.to_path_buf(),
        message: e.to_string(),
    })?;
    Ok(ReplayPage {
        models,
        rvs,
        seed,
        bytes: page.len() as u64,
    })
}
