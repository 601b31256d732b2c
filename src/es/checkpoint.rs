//! Checkpoints: the resolved config plus the whole state, in a compact
//! binary format, written atomically.
//!
//! Layout (little-endian): magic `SHESCKPT`, format version (u32), from
//! version 2 the bits fingerprint of the build that wrote it (u32 1 and the
//! u64, or u32 0 for none; version 1 files have none), then
//! length-prefixed sections: the config as TOML text, θ, Adam's m and v
//! (f32 arrays), Adam's t, the observation sums, sums of squares (f64 arrays)
//! and count, generation, env steps, failed rollouts (u64), and last an
//! FNV-1a 64 checksum of everything before it. The bytes depend only on the
//! config, the state and the build's bits, never on the clock or the thread
//! count.
//!
//! Writing goes to a temporary file beside the target, fsynced, then renamed
//! over it ([`crate::fsutil`]): a kill at any moment leaves either the old or
//! the new file whole.

use std::path::Path;

use super::adam::AdamState;
use super::strategy::EsState;
use crate::hash::{Fingerprint, fnv1a};
use crate::policy::ObsStats;

const MAGIC: &[u8; 8] = b"SHESCKPT";
/// Bump on any change of layout (1: no bits fingerprint; still read).
pub const VERSION: u32 = 2;

/// A decoded checkpoint.
#[derive(Debug)]
pub struct Checkpoint {
    /// The resolved config, as TOML text.
    pub config: String,
    /// The bits fingerprint of the build that wrote it (`None` for a
    /// version-1 file, written before checkpoints recorded one).
    pub bits: Option<Fingerprint>,
    /// One state per co-evolved policy.
    pub states: Vec<EsState>,
}

#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error("{path}: {cause}")]
    Io { path: String, cause: std::io::Error },
    #[error("{path}: not a shes checkpoint (bad magic bytes)")]
    NotACheckpoint { path: String },
    #[error("{path}: checkpoint format version {found}, this build reads versions 1 to {VERSION}")]
    Version { path: String, found: u32 },
    #[error("{path}: truncated while reading {field}")]
    Truncated { path: String, field: &'static str },
    #[error("{path}: corrupt (checksum mismatch)")]
    Corrupt { path: String },
    #[error("{path}: {field}: {message}")]
    Invalid {
        path: String,
        field: &'static str,
        message: String,
    },
}

/// Appends little-endian values.
#[derive(Default)]
pub struct Writer {
    pub bytes: Vec<u8>,
}

impl Writer {
    pub fn u32(&mut self, v: u32) {
        self.bytes.extend_from_slice(&v.to_le_bytes());
    }
    pub fn u64(&mut self, v: u64) {
        self.bytes.extend_from_slice(&v.to_le_bytes());
    }
    pub fn f64(&mut self, v: f64) {
        self.bytes.extend_from_slice(&v.to_le_bytes());
    }
    pub fn str(&mut self, s: &str) {
        self.u64(s.len() as u64);
        self.bytes.extend_from_slice(s.as_bytes());
    }
    pub fn f32s(&mut self, v: &[f32]) {
        self.u64(v.len() as u64);
        for x in v {
            self.bytes.extend_from_slice(&x.to_le_bytes());
        }
    }
    pub fn f64s(&mut self, v: &[f64]) {
        self.u64(v.len() as u64);
        for x in v {
            self.f64(*x);
        }
    }
}

/// Reads what [`Writer`] wrote; every read names its field for errors.
pub struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
    path: &'a str,
}

impl<'a> Reader<'a> {
    /// Reads `bytes` from the start; `path` names them in errors.
    pub fn new(bytes: &'a [u8], path: &'a str) -> Reader<'a> {
        Reader { bytes, at: 0, path }
    }

    /// Whether every byte has been read.
    pub fn is_done(&self) -> bool {
        self.at == self.bytes.len()
    }

    /// The bytes not read yet (all of them are then read).
    pub fn rest(&mut self) -> &'a [u8] {
        let rest = &self.bytes[self.at..];
        self.at = self.bytes.len();
        rest
    }

    fn take(&mut self, n: usize, field: &'static str) -> Result<&'a [u8], CheckpointError> {
        if self.bytes.len() - self.at < n {
            return Err(CheckpointError::Truncated {
                path: self.path.into(),
                field,
            });
        }
        let out = &self.bytes[self.at..self.at + n];
        self.at += n;
        Ok(out)
    }
    pub fn u32(&mut self, field: &'static str) -> Result<u32, CheckpointError> {
        Ok(u32::from_le_bytes(
            self.take(4, field)?.try_into().expect("4 bytes"),
        ))
    }
    pub fn u64(&mut self, field: &'static str) -> Result<u64, CheckpointError> {
        Ok(u64::from_le_bytes(
            self.take(8, field)?.try_into().expect("8 bytes"),
        ))
    }
    pub fn f64(&mut self, field: &'static str) -> Result<f64, CheckpointError> {
        Ok(f64::from_bits(self.u64(field)?))
    }
    fn len(&mut self, field: &'static str, item: usize) -> Result<usize, CheckpointError> {
        let n = self.u64(field)? as usize;
        if n.checked_mul(item)
            .is_none_or(|b| b > self.bytes.len() - self.at)
        {
            return Err(CheckpointError::Truncated {
                path: self.path.into(),
                field,
            });
        }
        Ok(n)
    }
    pub fn str(&mut self, field: &'static str) -> Result<String, CheckpointError> {
        let n = self.len(field, 1)?;
        String::from_utf8(self.take(n, field)?.to_vec()).map_err(|_| CheckpointError::Invalid {
            path: self.path.into(),
            field,
            message: "not UTF-8".into(),
        })
    }
    pub fn f32s(&mut self, field: &'static str) -> Result<Vec<f32>, CheckpointError> {
        let n = self.len(field, 4)?;
        Ok(self
            .take(4 * n, field)?
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes(c.try_into().expect("4")))
            .collect())
    }
    pub fn f64s(&mut self, field: &'static str) -> Result<Vec<f64>, CheckpointError> {
        let n = self.len(field, 8)?;
        Ok(self
            .take(8 * n, field)?
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().expect("8")))
            .collect())
    }
}

impl EsState {
    pub fn write_to(&self, w: &mut Writer) {
        w.f32s(&self.theta);
        w.f32s(&self.adam.m);
        w.f32s(&self.adam.v);
        w.u64(self.adam.t);
        w.f64s(&self.obs.sum);
        w.f64s(&self.obs.sumsq);
        w.f64(self.obs.count);
        w.u64(self.generation);
        w.u64(self.env_steps);
        w.u64(self.failed_rollouts);
    }

    pub fn read_from(r: &mut Reader) -> Result<EsState, CheckpointError> {
        let theta = r.f32s("theta")?;
        let m = r.f32s("adam.m")?;
        let v = r.f32s("adam.v")?;
        let t = r.u64("adam.t")?;
        let sum = r.f64s("obs.sum")?;
        let sumsq = r.f64s("obs.sumsq")?;
        let count = r.f64("obs.count")?;
        let state = EsState {
            adam: AdamState { m, v, t },
            obs: ObsStats { sum, sumsq, count },
            generation: r.u64("generation")?,
            env_steps: r.u64("env_steps")?,
            failed_rollouts: r.u64("failed_rollouts")?,
            theta,
        };
        let invalid = |field, message: String| CheckpointError::Invalid {
            path: r.path.into(),
            field,
            message,
        };
        if state.adam.m.len() != state.theta.len() || state.adam.v.len() != state.theta.len() {
            return Err(invalid(
                "adam",
                format!(
                    "moments of {} and {} values for {} parameters",
                    state.adam.m.len(),
                    state.adam.v.len(),
                    state.theta.len()
                ),
            ));
        }
        if state.obs.sumsq.len() != state.obs.sum.len() {
            return Err(invalid("obs", "sums of different lengths".into()));
        }
        Ok(state)
    }
}

/// The bytes of a checkpoint of `states` (one per co-evolved policy) under
/// `config_toml`, trained on `bits`.
pub fn encode(config_toml: &str, bits: Option<Fingerprint>, states: &[&EsState]) -> Vec<u8> {
    let mut w = Writer::default();
    w.bytes.extend_from_slice(MAGIC);
    w.u32(VERSION);
    match bits {
        Some(f) => {
            w.u32(1);
            w.u64(f.0);
        }
        None => w.u32(0),
    }
    w.str(config_toml);
    w.u64(states.len() as u64);
    for s in states {
        s.write_to(&mut w);
    }
    let sum = fnv1a(&w.bytes);
    w.u64(sum);
    w.bytes
}

/// Parses checkpoint bytes (format version 1 or 2); `path` names them in
/// errors.
pub fn decode(bytes: &[u8], path: &str) -> Result<Checkpoint, CheckpointError> {
    if bytes.len() < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
        return Err(CheckpointError::NotACheckpoint { path: path.into() });
    }
    let mut r = Reader {
        bytes,
        at: MAGIC.len(),
        path,
    };
    let version = r.u32("version")?;
    if !(1..=VERSION).contains(&version) {
        return Err(CheckpointError::Version {
            path: path.into(),
            found: version,
        });
    }
    if bytes.len() < r.at + 8 {
        return Err(CheckpointError::Truncated {
            path: path.into(),
            field: "checksum",
        });
    }
    let (body, tail) = bytes.split_at(bytes.len() - 8);
    let stored = u64::from_le_bytes(tail.try_into().expect("8 bytes"));
    let mut r = Reader {
        bytes: body,
        at: r.at,
        path,
    };
    let bits = match version {
        1 => None,
        _ => match r.u32("bits fingerprint")? {
            0 => None,
            1 => Some(Fingerprint(r.u64("bits fingerprint")?)),
            other => {
                return Err(CheckpointError::Invalid {
                    path: path.into(),
                    field: "bits fingerprint",
                    message: format!("marker {other}, expected 0 or 1"),
                });
            }
        },
    };
    let config = r.str("config")?;
    let n = r.u64("states")?;
    let mut states = Vec::new();
    for _ in 0..n {
        states.push(EsState::read_from(&mut r)?);
    }
    if fnv1a(body) != stored {
        return Err(CheckpointError::Corrupt { path: path.into() });
    }
    if r.at != body.len() {
        return Err(CheckpointError::Invalid {
            path: path.into(),
            field: "end",
            message: "trailing bytes".into(),
        });
    }
    Ok(Checkpoint {
        config,
        bits,
        states,
    })
}

/// Writes a checkpoint atomically ([`crate::fsutil::write_atomically`]).
pub fn save(
    path: &Path,
    config_toml: &str,
    bits: Option<Fingerprint>,
    states: &[&EsState],
) -> Result<(), CheckpointError> {
    crate::fsutil::write_atomically(path, &encode(config_toml, bits, states)).map_err(|cause| {
        CheckpointError::Io {
            path: path.display().to_string(),
            cause,
        }
    })
}

/// Reads a one-policy ES checkpoint for `task`: its config and state,
/// checked against the task's parameter and observation sizes.
pub fn load_es<T: super::Task>(
    path: &Path,
    task: &T,
) -> Result<(super::EsConfig, EsState), CheckpointError> {
    let Checkpoint {
        config: config_toml,
        mut states,
        ..
    } = load(path)?;
    let p = path.display().to_string();
    let invalid = |field, message: String| CheckpointError::Invalid {
        path: p.clone(),
        field,
        message,
    };
    let config: super::EsConfig =
        toml::from_str(&config_toml).map_err(|e| invalid("config", e.to_string()))?;
    config
        .validate()
        .map_err(|e| invalid("config", e.to_string()))?;
    if states.len() != 1 {
        return Err(invalid(
            "states",
            format!("{} policies, expected 1", states.len()),
        ));
    }
    let state = states.pop().expect("one state");
    if state.theta.len() != task.num_params() {
        return Err(invalid(
            "theta",
            format!(
                "{} parameters, the task has {}",
                state.theta.len(),
                task.num_params()
            ),
        ));
    }
    if state.obs.dim() != task.obs_dim() {
        return Err(invalid(
            "obs",
            format!(
                "statistics of {} values, the task observes {}",
                state.obs.dim(),
                task.obs_dim()
            ),
        ));
    }
    Ok((config, state))
}

/// Reads a checkpoint.
pub fn load(path: &Path) -> Result<Checkpoint, CheckpointError> {
    let bytes = std::fs::read(path).map_err(|cause| CheckpointError::Io {
        path: path.display().to_string(),
        cause,
    })?;
    decode(&bytes, &path.display().to_string())
}
