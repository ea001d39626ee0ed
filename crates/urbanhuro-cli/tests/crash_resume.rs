//! Crash safety of `urbanhuro train` (RELIABILITY.md, "Crash-safe training"): SIGKILL at random
//! points, then `--resume`, ends bit-identical to an uninterrupted run; a kill during the
//! checkpoint write (a stale temporary file), a truncated or flipped newest checkpoint, or one from
//! another configuration fall back to the previous good checkpoint with a warning and still end
//! bit-identical.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use urbanhuro_dsrqn::checkpoint::{load_any_train_state, previous_path, TrainState};

fn experiment() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../experiments/tiny-train.toml")
}

fn train(dir: &Path, resume: bool, extra: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_urbanhuro"));
    c.arg("train").arg(experiment()).arg("--out").arg(dir);
    if resume {
        c.arg("--resume");
    }
    c.args(extra).stdout(Stdio::null());
    c
}

/// Runs to completion; returns stderr (warnings).
fn finish(dir: &Path, resume: bool, extra: &[&str]) -> String {
    let out = train(dir, resume, extra)
        .stderr(Stdio::piped())
        .output()
        .expect("spawn urbanhuro train");
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "train failed: {err}");
    err
}

fn state(dir: &Path) -> TrainState {
    load_any_train_state(&dir.join("train.ckpt")).expect("final checkpoint loads")
}

/// Everything of a training state that a resumed run must reproduce exactly.
fn assert_same(a: &TrainState, b: &TrainState, what: &str) {
    assert_eq!(a.config_hash, b.config_hash, "{what}: config hash");
    assert_eq!(a.online, b.online, "{what}: online weights");
    assert_eq!(a.target, b.target, "{what}: target weights");
    assert!(a.optimizer == b.optimizer, "{what}: Adam state");
    assert!(a.replay == b.replay, "{what}: replay buffer");
    assert_eq!(a.rng_explore, b.rng_explore, "{what}: exploration rng");
    assert_eq!(a.rng_sample, b.rng_sample, "{what}: sampling rng");
    assert_eq!(
        (a.episodes_done, a.transitions, a.train_steps, a.since_train),
        (b.episodes_done, b.transitions, b.train_steps, b.since_train),
        "{what}: counters"
    );
    assert_eq!(a.curve, b.curve, "{what}: training curve");
}

fn reference() -> (tempfile::TempDir, Duration) {
    let dir = tempfile::tempdir().unwrap();
    let t0 = Instant::now();
    finish(dir.path(), false, &["-q"]);
    let elapsed = t0.elapsed();
    // The training curve and its plot (drawn by `urbanhuro train` from curve.csv).
    let svg = std::fs::read_to_string(dir.path().join("curve.svg")).expect("curve.svg");
    assert!(svg.contains("Reward per transition") && svg.contains("Loss"));
    assert!(
        std::fs::metadata(dir.path().join("curve.png"))
            .unwrap()
            .len()
            > 0
    );
    (dir, elapsed)
}

/// Episodes done according to the checkpoint in `dir` (0 while there is none: between the
/// rename of the old one and the write of the new one there is briefly no `train.ckpt`).
fn episodes_done(dir: &Path) -> u32 {
    load_any_train_state(&dir.join("train.ckpt")).map_or(0, |s| s.episodes_done)
}

#[test]
fn sigkill_at_random_points_then_resume_is_bit_identical() {
    let (full, wall) = reference();
    let episodes = state(full.path()).episodes_done;
    let dir = tempfile::tempdir().unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    // Five kill points spread over the run: after a random number of finished episodes (in
    // increasing order), plus a random part of the next episode (mid-episode, or mid-write).
    let mut after: Vec<u32> = (0..5).map(|_| rng.random_range(0..episodes - 2)).collect();
    after.sort_unstable();
    let per_episode = wall / episodes;
    let mut kills = 0;
    for &k in &after {
        let mut child = train(dir.path(), true, &["-q"])
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let t0 = Instant::now();
        while episodes_done(dir.path()) < k && child.try_wait().unwrap().is_none() {
            assert!(t0.elapsed() < wall * 20, "training makes no progress");
            std::thread::sleep(Duration::from_millis(5));
        }
        std::thread::sleep(per_episode.mul_f64(rng.random_range(0.0..1.0)));
        if child.try_wait().unwrap().is_none() {
            child.kill().unwrap(); // SIGKILL
            kills += 1;
        }
        child.wait().unwrap();
    }
    assert!(kills >= 5, "only {kills} of 5 kills hit a running training");
    let log = finish(dir.path(), true, &[]);
    assert!(!log.contains("ERROR"), "{log}");
    assert_same(&state(full.path()), &state(dir.path()), "after 5 kills");
    assert!(
        !std::fs::read_dir(dir.path())
            .unwrap()
            .flatten()
            .any(|e| e.file_name().to_string_lossy().contains(".tmp-")),
        "temporary files left behind"
    );
    // The checkpoint files are the same bytes too.
    assert!(
        std::fs::read(full.path().join("train.ckpt")).unwrap()
            == std::fs::read(dir.path().join("train.ckpt")).unwrap(),
        "after 5 kills: checkpoint files differ"
    );
}

/// Stops a fresh run after `episodes` episodes (a clean stop, as after a kill between episodes).
fn partial(episodes: u32) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    finish(
        dir.path(),
        false,
        &["--set", &format!("train.episodes={episodes}"), "-q"],
    );
    dir
}

#[test]
fn damaged_or_foreign_newest_checkpoint_falls_back_to_the_previous_one() {
    let (full, _) = reference();
    let foreign = tempfile::tempdir().unwrap();
    finish(
        foreign.path(),
        false,
        &["--set", "train.episodes=2", "--set", "train.lr=0.002", "-q"],
    );
    let good = std::fs::read(partial(6).path().join("train.ckpt")).unwrap();
    type Damage = fn(&[u8], &Path) -> Vec<u8>;
    let cases: [(&str, Damage, &str); 3] = [
        ("truncated", |b, _| b[..b.len() / 2].to_vec(), "is damaged"),
        (
            "flipped byte",
            |b, _| {
                let mut v = b.to_vec();
                v[b.len() / 3] ^= 0x04;
                v
            },
            "checksum",
        ),
        (
            "another configuration",
            |_, foreign| std::fs::read(foreign.join("train.ckpt")).unwrap(),
            "another training configuration",
        ),
    ];
    for (what, damage, expect) in cases {
        let dir = partial(6);
        let ckpt = dir.path().join("train.ckpt");
        assert!(
            previous_path(&ckpt).exists(),
            "{what}: previous checkpoint kept"
        );
        std::fs::write(&ckpt, damage(&good, foreign.path())).unwrap();
        // A kill during a checkpoint write leaves a temporary file beside it.
        let stale = dir.path().join(".train.ckpt.tmp-999999");
        std::fs::write(&stale, &good[..1000]).unwrap();
        let log = finish(dir.path(), true, &[]);
        assert!(
            log.contains("resumed from the previous checkpoint") && log.contains(expect),
            "{what}: {log}"
        );
        assert!(log.contains("removed temporary files"), "{what}: {log}");
        assert!(!stale.exists(), "{what}: stale temp file removed");
        assert!(
            dir.path().join("train.ckpt.rejected").exists(),
            "{what}: the refused file is kept for inspection"
        );
        assert_same(&state(full.path()), &state(dir.path()), what);
    }
}

#[test]
fn no_usable_checkpoint_is_an_error_naming_both_files() {
    let dir = partial(3);
    let ckpt = dir.path().join("train.ckpt");
    std::fs::write(&ckpt, b"not a checkpoint").unwrap();
    std::fs::write(previous_path(&ckpt), b"nor this").unwrap();
    let out = train(dir.path(), true, &["-q"])
        .stderr(Stdio::piped())
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("train.ckpt") && err.contains("train.prev.ckpt") && err.contains("magic"),
        "{err}"
    );
    // Nothing was overwritten.
    assert_eq!(std::fs::read(&ckpt).unwrap(), b"not a checkpoint");
}
