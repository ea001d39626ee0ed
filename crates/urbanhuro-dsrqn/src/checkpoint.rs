//! The checkpoint container: everything needed to resume training exactly, or the weights alone
//! for inference.
//!
//! Layout (all integers little-endian):
//!
//! ```text
//! magic    8 bytes  "UHDSRQN\0"
//! version  u32      FORMAT_VERSION
//! kind     u8       0 = full training state, 1 = weights only
//! sections u32      count, then per section:
//!            tag [u8; 4], length u64, payload, xxh3-64 of the payload (u64)
//! trailer  u64      xxh3-64 of every byte before it
//! ```
//!
//! Sections: `META` (text `key=value` lines: feature layout version, network sizes, config hash),
//! `ONLN` (online weights, f32), and for a full checkpoint `TRGT` (target weights), `ADAM` (the
//! Adam step count and moments, [`AdamState::to_bytes`]), `RPLY` (the filled part of the replay
//! buffer and its cursor, then its priorities under prioritized replay), `RNGS` (seed, stream
//! and word position of every ChaCha8 stream), `CNTR` (episodes done, transitions, gradient
//! steps, the transitions since the last step), `CURV` (training curve rows so far, CSV).
//!
//! Files are written atomically: a temporary file in the same directory, fsync, rename over the
//! target, fsync of the directory. Reading checks the magic, version, every section's bounds and
//! checksum, the trailer and the section set, and fails with a [`CheckpointError`] that names
//! what is wrong; nothing is ever partially loaded.

use crate::adam::AdamState;
use crate::features::{FEATURES_VERSION, N_FEATURES};
use crate::network::{Arch, Mlp};
use crate::replay::ReplayBuffer;
use rand_chacha::ChaCha8Rng;
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use xxhash_rust::xxh3::xxh3_64;

/// File magic.
pub const MAGIC: &[u8; 8] = b"UHDSRQN\0";
/// Container format version.
pub const FORMAT_VERSION: u32 = 1;

/// Why a checkpoint cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// The file could not be read or written.
    #[error("checkpoint {path}: {source}")]
    Io {
        /// File.
        path: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
    /// The file is damaged, truncated or not a checkpoint.
    #[error("checkpoint {path} is damaged: {reason}")]
    Damaged {
        /// File.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// The file is intact but does not belong to this configuration or build.
    #[error("checkpoint {path} does not match: {reason}")]
    Mismatch {
        /// File.
        path: PathBuf,
        /// What differs.
        reason: String,
    },
}

/// Everything a training run needs to continue exactly where it stopped.
#[derive(Clone, Debug)]
pub struct TrainState {
    /// Hash of the training configuration (see [`crate::train`]).
    pub config_hash: u64,
    /// Online network.
    pub online: Mlp,
    /// Target network.
    pub target: Mlp,
    /// Adam state.
    pub optimizer: AdamState,
    /// Replay buffer.
    pub replay: ReplayBuffer,
    /// Exploration stream.
    pub rng_explore: ChaCha8Rng,
    /// Replay sampling stream.
    pub rng_sample: ChaCha8Rng,
    /// Episodes completed.
    pub episodes_done: u32,
    /// Transitions stored so far (the epsilon schedule position).
    pub transitions: u64,
    /// Gradient steps so far.
    pub train_steps: u64,
    /// Transitions since the last gradient step.
    pub since_train: u64,
    /// Training curve rows so far (CSV body lines).
    pub curve: Vec<String>,
}

fn mlp_bytes(m: &Mlp) -> Vec<u8> {
    let mut b = Vec::with_capacity(4 * m.num_params());
    for p in &m.params {
        for v in p {
            b.extend_from_slice(&v.to_le_bytes());
        }
    }
    b
}

fn mlp_from(bytes: &[u8], arch: &Arch) -> Result<Mlp, String> {
    let mut m = Mlp {
        arch: arch.clone(),
        params: Default::default(),
    };
    let dims = m.dims();
    let need: usize = dims.iter().map(|(i, o)| 4 * (i * o + o)).sum();
    if bytes.len() != need {
        return Err(format!(
            "weights have {} bytes, the network {:?} needs {need}",
            bytes.len(),
            arch
        ));
    }
    let mut p = 0;
    for (l, &(fi, fo)) in dims.iter().enumerate() {
        for (k, n) in [(2 * l, fi * fo), (2 * l + 1, fo)] {
            m.params[k] = bytes[p..p + 4 * n]
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes")))
                .collect();
            p += 4 * n;
        }
    }
    if !m.is_finite() {
        return Err("weights contain NaN or infinity".into());
    }
    Ok(m)
}

fn rng_bytes(r: &ChaCha8Rng, out: &mut Vec<u8>) {
    out.extend_from_slice(&r.get_seed());
    out.extend_from_slice(&r.get_stream().to_le_bytes());
    out.extend_from_slice(&r.get_word_pos().to_le_bytes());
}

fn rng_from(b: &[u8]) -> ChaCha8Rng {
    use rand::SeedableRng;
    let seed: [u8; 32] = b[..32].try_into().expect("32 bytes");
    let mut r = ChaCha8Rng::from_seed(seed);
    r.set_stream(u64::from_le_bytes(b[32..40].try_into().expect("8 bytes")));
    r.set_word_pos(u128::from_le_bytes(b[40..56].try_into().expect("16 bytes")));
    r
}

fn meta_text(arch: &Arch, config_hash: u64) -> Vec<u8> {
    let version = if arch.input == N_FEATURES {
        FEATURES_VERSION
    } else {
        0
    };
    format!(
        "features_version={version}\nn_features={}\nhidden={}\nconfig_hash={config_hash:016x}\n",
        arch.input, arch.hidden
    )
    .into_bytes()
}

/// Builds the container bytes.
fn encode(kind: u8, sections: &[(&[u8; 4], Vec<u8>)]) -> Vec<u8> {
    // Sized once: a full checkpoint is hundreds of MB, and growing the buffer would copy it.
    let payloads: usize = sections.iter().map(|(_, p)| p.len() + 20).sum();
    let mut b = Vec::with_capacity(MAGIC.len() + 9 + payloads + 8);
    b.extend_from_slice(MAGIC);
    b.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    b.push(kind);
    b.extend_from_slice(&(sections.len() as u32).to_le_bytes());
    for (tag, payload) in sections {
        b.extend_from_slice(*tag);
        b.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        b.extend_from_slice(payload);
        b.extend_from_slice(&xxh3_64(payload).to_le_bytes());
    }
    let h = xxh3_64(&b);
    b.extend_from_slice(&h.to_le_bytes());
    b
}

struct Decoded {
    kind: u8,
    sections: BTreeMap<[u8; 4], Vec<u8>>,
}

fn tag_name(t: &[u8; 4]) -> String {
    String::from_utf8_lossy(t).into_owned()
}

fn decode(b: &[u8]) -> Result<Decoded, String> {
    if b.len() < 8 || &b[..8] != MAGIC {
        return Err("not a DSRQN checkpoint (bad magic)".into());
    }
    if b.len() < 17 {
        return Err(format!("truncated: {} bytes, header needs 17", b.len()));
    }
    let version = u32::from_le_bytes(b[8..12].try_into().expect("4"));
    if version != FORMAT_VERSION {
        return Err(format!(
            "format version {version}, this build reads version {FORMAT_VERSION}"
        ));
    }
    let kind = b[12];
    if kind > 1 {
        return Err(format!("unknown checkpoint kind {kind}"));
    }
    let n = u32::from_le_bytes(b[13..17].try_into().expect("4")) as usize;
    let mut p = 17;
    let mut sections = BTreeMap::new();
    for i in 0..n {
        if b.len() < p + 12 {
            return Err(format!(
                "truncated in the header of section {} of {n}",
                i + 1
            ));
        }
        let tag: [u8; 4] = b[p..p + 4].try_into().expect("4");
        let len = u64::from_le_bytes(b[p + 4..p + 12].try_into().expect("8"));
        p += 12;
        let rest = (b.len() - p) as u64;
        if len.saturating_add(8) > rest {
            return Err(format!(
                "truncated: section {} declares {len} bytes, only {} remain",
                tag_name(&tag),
                rest.saturating_sub(8)
            ));
        }
        let len = len as usize;
        let payload = &b[p..p + len];
        let sum = u64::from_le_bytes(b[p + len..p + len + 8].try_into().expect("8"));
        if xxh3_64(payload) != sum {
            return Err(format!(
                "checksum mismatch in section {} (the file was modified or damaged)",
                tag_name(&tag)
            ));
        }
        if sections.insert(tag, payload.to_vec()).is_some() {
            return Err(format!("section {} appears twice", tag_name(&tag)));
        }
        p += len + 8;
    }
    if b.len() != p + 8 {
        return Err(format!(
            "{} bytes after the last section, expected the 8-byte trailer",
            b.len() - p
        ));
    }
    let trailer = u64::from_le_bytes(b[p..p + 8].try_into().expect("8"));
    if xxh3_64(&b[..p]) != trailer {
        return Err("file checksum mismatch (header modified or damaged)".into());
    }
    Ok(Decoded { kind, sections })
}

impl Decoded {
    fn take(&mut self, tag: &[u8; 4]) -> Result<Vec<u8>, String> {
        self.sections
            .remove(tag)
            .ok_or_else(|| format!("section {} is missing", tag_name(tag)))
    }
}

/// Parsed `META`.
struct Meta {
    arch: Arch,
    config_hash: u64,
}

fn parse_meta(b: &[u8]) -> Result<Meta, String> {
    let text = std::str::from_utf8(b).map_err(|_| "META is not text".to_string())?;
    let mut kv = BTreeMap::new();
    for line in text.lines() {
        if let Some((k, v)) = line.split_once('=') {
            kv.insert(k.to_string(), v.to_string());
        }
    }
    let get = |k: &str| {
        kv.get(k)
            .cloned()
            .ok_or_else(|| format!("META has no `{k}`"))
    };
    let num = |k: &str| -> Result<usize, String> {
        get(k)?
            .parse::<usize>()
            .map_err(|_| format!("META `{k}` is not a number"))
    };
    let fv = num("features_version")?;
    let nf = num("n_features")?;
    if (fv, nf) != (FEATURES_VERSION as usize, N_FEATURES) {
        return Err(format!(
            "MISMATCH:network was trained on feature layout v{fv} with {nf} features; this build knows v{FEATURES_VERSION} with {N_FEATURES}"
        ));
    }
    let hidden = num("hidden")?;
    let config_hash = u64::from_str_radix(&get("config_hash")?, 16)
        .map_err(|_| "META `config_hash` is not hex".to_string())?;
    Ok(Meta {
        arch: Arch { input: nf, hidden },
        config_hash,
    })
}

/// Writes `bytes` to `path` atomically (temp file in the same directory, fsync, rename, fsync dir).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), CheckpointError> {
    let io = |source| CheckpointError::Io {
        path: path.to_path_buf(),
        source,
    };
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&dir).map_err(io)?;
    let name = path
        .file_name()
        .map_or("checkpoint".into(), |n| n.to_string_lossy().into_owned());
    let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    {
        let mut f = std::fs::File::create(&tmp).map_err(io)?;
        f.write_all(bytes).map_err(io)?;
        f.sync_all().map_err(io)?;
    }
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        io(e)
    })?;
    if let Ok(d) = std::fs::File::open(&dir) {
        let _ = d.sync_all();
    }
    Ok(())
}

fn read(path: &Path) -> Result<Decoded, CheckpointError> {
    let bytes = std::fs::read(path).map_err(|source| CheckpointError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    decode(&bytes).map_err(|reason| CheckpointError::Damaged {
        path: path.to_path_buf(),
        reason,
    })
}

fn classify(path: &Path, reason: String) -> CheckpointError {
    match reason.strip_prefix("MISMATCH:") {
        Some(r) => CheckpointError::Mismatch {
            path: path.to_path_buf(),
            reason: r.to_string(),
        },
        None => CheckpointError::Damaged {
            path: path.to_path_buf(),
            reason,
        },
    }
}

impl TrainState {
    /// The container bytes of this state.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut rngs = Vec::new();
        rng_bytes(&self.rng_explore, &mut rngs);
        rng_bytes(&self.rng_sample, &mut rngs);
        let mut cntr = Vec::new();
        cntr.extend_from_slice(&(self.episodes_done as u64).to_le_bytes());
        for v in [self.transitions, self.train_steps, self.since_train] {
            cntr.extend_from_slice(&v.to_le_bytes());
        }
        encode(
            0,
            &[
                (b"META", meta_text(&self.online.arch, self.config_hash)),
                (b"ONLN", mlp_bytes(&self.online)),
                (b"TRGT", mlp_bytes(&self.target)),
                (b"ADAM", self.optimizer.to_bytes()),
                (b"RPLY", self.replay.to_bytes()),
                (b"RNGS", rngs),
                (b"CNTR", cntr),
                (b"CURV", self.curve.join("\n").into_bytes()),
            ],
        )
    }

    /// Writes the state atomically.
    pub fn save(&self, path: &Path) -> Result<(), CheckpointError> {
        write_atomic(path, &self.to_bytes())
    }

    /// Writes the state to `path` and keeps the checkpoint it replaces as
    /// [`previous_path`]`(path)`: the current file is renamed to the previous one, then the new
    /// one is written atomically. A kill at any point leaves at least one intact checkpoint of
    /// the two (the previous one while the new one is being written).
    pub fn save_keeping_previous(&self, path: &Path) -> Result<(), CheckpointError> {
        if path.exists() {
            std::fs::rename(path, previous_path(path)).map_err(|source| CheckpointError::Io {
                path: path.to_path_buf(),
                source,
            })?;
        }
        self.save(path)
    }

    /// Reads the checkpoint a resumed run continues from: `path`, or when `path` is missing,
    /// damaged or from another configuration, the previous good checkpoint kept beside it
    /// ([`previous_path`]). A rejected newer file is renamed to `<path>.rejected` (kept for
    /// inspection, never rotated in again) and reported in [`ResumePoint::rejected`]. `Ok(None)`:
    /// neither file exists (a fresh start). When neither file is usable the error names both.
    pub fn load_for_resume(
        path: &Path,
        config_hash: u64,
    ) -> Result<Option<ResumePoint>, CheckpointError> {
        let prev = previous_path(path);
        let newest = if path.exists() {
            match TrainState::load(path, config_hash) {
                Ok(state) => {
                    return Ok(Some(ResumePoint {
                        state,
                        from: path.to_path_buf(),
                        rejected: None,
                    }))
                }
                Err(e @ (CheckpointError::Damaged { .. } | CheckpointError::Mismatch { .. })) => {
                    Some(e)
                }
                Err(e) => return Err(e),
            }
        } else {
            None
        };
        if !prev.exists() {
            return match newest {
                Some(e) => Err(e),
                None => Ok(None),
            };
        }
        match TrainState::load(&prev, config_hash) {
            Ok(state) => {
                if newest.is_some() {
                    let kept = rejected_path(path);
                    std::fs::rename(path, &kept).map_err(|source| CheckpointError::Io {
                        path: path.to_path_buf(),
                        source,
                    })?;
                }
                Ok(Some(ResumePoint {
                    state,
                    from: prev,
                    rejected: newest.map(|e| e.to_string()),
                }))
            }
            Err(e_prev) => Err(match newest {
                None => e_prev,
                Some(e_new) => CheckpointError::Damaged {
                    path: path.to_path_buf(),
                    reason: format!(
                        "no usable checkpoint to resume from: {e_new}; and the previous one: {e_prev}"
                    ),
                },
            }),
        }
    }

    /// Reads a full checkpoint and checks that it belongs to `config_hash`.
    pub fn load(path: &Path, config_hash: u64) -> Result<TrainState, CheckpointError> {
        let mut d = read(path)?;
        if d.kind != 0 {
            return Err(CheckpointError::Mismatch {
                path: path.to_path_buf(),
                reason: "a weights-only export cannot resume training".into(),
            });
        }
        Self::from_decoded(&mut d, config_hash).map_err(|r| classify(path, r))
    }

    fn from_decoded(d: &mut Decoded, config_hash: u64) -> Result<TrainState, String> {
        let meta = parse_meta(&d.take(b"META")?)?;
        if meta.config_hash != config_hash {
            return Err(format!(
                "MISMATCH:written for another training configuration (config hash {:016x}, this run {config_hash:016x}); \
                 the scenario, [sim], [reward] and [dsrqn] (except checkpoint, checkpoint_every, episodes) must be the same",
                meta.config_hash
            ));
        }
        let online = mlp_from(&d.take(b"ONLN")?, &meta.arch).map_err(|e| format!("ONLN: {e}"))?;
        let target = mlp_from(&d.take(b"TRGT")?, &meta.arch).map_err(|e| format!("TRGT: {e}"))?;
        if d.sections.contains_key(b"OPTM") {
            return Err(
                "MISMATCH:written by an earlier build, whose optimizer state (section OPTM, \
                 burn's Adam) this build cannot resume from; start training afresh (its weights \
                 still load for inference as `[dsrqn] checkpoint`)"
                    .into(),
            );
        }
        let optimizer =
            AdamState::from_bytes(&d.take(b"ADAM")?, &online).map_err(|e| format!("ADAM: {e}"))?;
        let replay =
            ReplayBuffer::from_bytes(&d.take(b"RPLY")?).map_err(|e| format!("RPLY: {e}"))?;
        if replay.state_len() != meta.arch.input {
            return Err("RPLY: state length differs from the network input".into());
        }
        let rngs = d.take(b"RNGS")?;
        if rngs.len() != 112 {
            return Err(format!("RNGS has {} bytes, expected 112", rngs.len()));
        }
        let cntr = d.take(b"CNTR")?;
        if cntr.len() != 32 {
            return Err(format!("CNTR has {} bytes, expected 32", cntr.len()));
        }
        let w = |i: usize| u64::from_le_bytes(cntr[8 * i..8 * i + 8].try_into().expect("8"));
        let curv = String::from_utf8(d.take(b"CURV")?).map_err(|_| "CURV is not text")?;
        Ok(TrainState {
            config_hash,
            online,
            target,
            optimizer,
            replay,
            rng_explore: rng_from(&rngs[..56]),
            rng_sample: rng_from(&rngs[56..]),
            episodes_done: w(0) as u32,
            transitions: w(1),
            train_steps: w(2),
            since_train: w(3),
            curve: curv.lines().map(str::to_string).collect(),
        })
    }
}

/// Where a resumed run found its state.
#[derive(Debug)]
pub struct ResumePoint {
    /// The state.
    pub state: TrainState,
    /// The file it was read from (the checkpoint, or the previous one kept beside it).
    pub from: PathBuf,
    /// Why the newer checkpoint was refused, when the previous one had to be used.
    pub rejected: Option<String>,
}

/// The previous good checkpoint kept beside `path` by [`TrainState::save_keeping_previous`]
/// (`train.ckpt` -> `train.prev.ckpt`).
pub fn previous_path(path: &Path) -> PathBuf {
    let stem = path
        .file_stem()
        .map_or("checkpoint".into(), |s| s.to_string_lossy().into_owned());
    path.with_file_name(format!("{stem}.prev.ckpt"))
}

fn rejected_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map_or("checkpoint".into(), |s| s.to_string_lossy().into_owned());
    path.with_file_name(format!("{name}.rejected"))
}

/// Removes temporary files that [`write_atomic`] left in `dir` when a process was killed while
/// writing (`.<name>.tmp-<pid>`); returns how many were removed. Only one training run may use
/// a directory at a time.
pub fn remove_stale_temps(dir: &Path) -> Result<usize, CheckpointError> {
    let entries = match std::fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(0),
        Err(source) => {
            return Err(CheckpointError::Io {
                path: dir.to_path_buf(),
                source,
            })
        }
    };
    let mut removed = 0;
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        if name.starts_with('.') && name.contains(".tmp-") {
            std::fs::remove_file(entry.path()).map_err(|source| CheckpointError::Io {
                path: entry.path(),
                source,
            })?;
            removed += 1;
        }
    }
    Ok(removed)
}

/// Writes the online weights of `state` alone (what inference needs) to `path`, atomically.
pub fn export_weights(state: &TrainState, path: &Path) -> Result<(), CheckpointError> {
    let bytes = encode(
        1,
        &[
            (b"META", meta_text(&state.online.arch, state.config_hash)),
            (b"ONLN", mlp_bytes(&state.online)),
        ],
    );
    write_atomic(path, &bytes)
}

/// Reads the online weights of a full or weights-only checkpoint for inference.
pub fn load_policy(path: &Path) -> Result<Mlp, CheckpointError> {
    let mut d = read(path)?;
    let meta = parse_meta(&d.take(b"META").map_err(|r| classify(path, r))?)
        .map_err(|r| classify(path, r))?;
    let w = d.take(b"ONLN").map_err(|r| classify(path, r))?;
    mlp_from(&w, &meta.arch).map_err(|r| classify(path, format!("ONLN: {r}")))
}

/// Reads a full checkpoint without checking its configuration (for `export`).
pub fn load_any_train_state(path: &Path) -> Result<TrainState, CheckpointError> {
    let mut d = read(path)?;
    if d.kind != 0 {
        return Err(CheckpointError::Mismatch {
            path: path.to_path_buf(),
            reason: "already a weights-only export".into(),
        });
    }
    let meta = parse_meta(
        d.sections
            .get(b"META")
            .ok_or_else(|| classify(path, "section META is missing".into()))?,
    )
    .map_err(|r| classify(path, r))?;
    TrainState::from_decoded(&mut d, meta.config_hash).map_err(|r| classify(path, r))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::network::Arch;
    use rand::SeedableRng;

    fn state() -> TrainState {
        state_of(N_FEATURES)
    }

    fn state_of(input: usize) -> TrainState {
        let online = Mlp::init(Arch { input, hidden: 8 }, &mut ChaCha8Rng::seed_from_u64(1));
        TrainState {
            config_hash: 7,
            target: online.clone(),
            optimizer: AdamState::new(&online),
            online,
            replay: ReplayBuffer::new(4, input),
            rng_explore: ChaCha8Rng::seed_from_u64(2),
            rng_sample: ChaCha8Rng::seed_from_u64(3),
            episodes_done: 1,
            transitions: 2,
            train_steps: 3,
            since_train: 0,
            curve: vec![],
        }
    }

    #[test]
    fn state_round_trips() {
        let s = state();
        let mut d = decode(&s.to_bytes()).unwrap();
        let back = TrainState::from_decoded(&mut d, 7).unwrap();
        assert_eq!(back.optimizer, s.optimizer);
        assert_eq!(back.to_bytes(), s.to_bytes());
    }

    /// A full checkpoint of a build that kept burn's optimizer state (section `OPTM`) is refused
    /// with a message that says so, not read as a damaged file.
    #[test]
    fn earlier_optimizer_section_is_named() {
        let mut d = decode(&state().to_bytes()).unwrap();
        let adam = d.sections.remove(b"ADAM").unwrap();
        d.sections.insert(*b"OPTM", adam);
        let err = TrainState::from_decoded(&mut d, 7).unwrap_err();
        assert!(
            err.starts_with("MISMATCH:") && err.contains("OPTM"),
            "{err}"
        );
    }

    /// A weights-only export records its network's feature layout: the current layout loads
    /// back, a network of another width is refused with the layout this build knows named.
    #[test]
    fn exports_record_their_feature_layout() {
        let dir = std::env::temp_dir().join(format!("uh-layout-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("v2.ckpt");
        export_weights(&state_of(N_FEATURES), &path).unwrap();
        assert_eq!(load_policy(&path).unwrap().arch.input, N_FEATURES);
        let path = dir.join("odd.ckpt");
        export_weights(&state_of(N_FEATURES + 14), &path).unwrap();
        let err = load_policy(&path).unwrap_err().to_string();
        assert!(err.contains("v2") && err.contains("85 features"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
