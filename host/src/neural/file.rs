//! The neural forecaster's model file (`.dnf`): an ensemble of one or more members, networks of
//! the same shape trained on the same windows with different seeds (their samples are mixed,
//! [`super::Neural`]).
//!
//! All integers and floats little endian. Version 2:
//! ```text
//! magic       8 bytes  "DRCCNFM1"
//! version     u32      2
//! windows     u32      training windows
//! sources     u32 count, then per source: u32 byte length + UTF-8 name (≤ 4096 bytes)
//! shape       8 × u32  EGO, NB_FEAT, SLOTS, HIDDEN, NB_HIDDEN, ATT, LATENT, HORIZON
//! constants   4 × f32  SCALE_FLOOR, RADIUS, POSITION_SCALE, FLOOR_SPEED
//! members     u32 M (1 … 16), then per member:
//!               seed u64 (the training seed), best_epoch u32 (the epoch whose weights these
//!               are), log: u32 epochs (≤ 10 000), then per epoch u32 epoch, f32 train ES,
//!               f32 validation ES, f32 validation best-of-20 ADE, f32 seconds
//! layers      u32 n (9·M), then per layer u32 fan_in, u32 fan_out, then per layer
//!             f32 weight[fan_in·fan_out] (input-major), f32 bias[fan_out]; member by member
//! checksum    u64      FNV-1a-64 (crate::seeds::fnv1a) of every byte before it
//! ```
//! Version 1 (one network) is read too: after the version, `seed u64, best_epoch u32,
//! windows u32`, the sources, the log, the shape, the constants, then the 9 layers and the
//! checksum.
//!
//! Reading checks the magic, the version, the checksum, that the shape and the constants are
//! this build's (a network of another shape, or features computed with other constants, would
//! forecast nonsense), every bound and that every number is finite, and names the file and the
//! problem otherwise.

use std::path::Path;

use crate::data::SceneName;
pub use crate::nn::ModelFileError;
use crate::nn::Reader;

use super::network::{Weights, layer_shapes};
use super::train::EpochLog;
use super::{
    ATT, EGO, FLOOR_SPEED, HIDDEN, HORIZON, LATENT, NB_FEAT, NB_HIDDEN, POSITION_SCALE, RADIUS,
    SCALE_FLOOR, SLOTS,
};

/// The file's first bytes.
pub const MAGIC: &[u8; 8] = b"DRCCNFM1";
/// The format version this build writes (it reads this one and version 1).
pub const FORMAT_VERSION: u32 = 2;
/// The largest model file read (bytes); a member is about 310 KB.
pub const MAX_FILE_BYTES: u64 = 16 << 20;
/// The most members a file holds.
pub const MAX_MEMBERS: usize = 16;
const MAX_SOURCES: usize = 64;
const MAX_NAME: usize = 4096;
const MAX_EPOCHS: usize = 10_000;

/// The network's shape as the file records it.
pub const SHAPE: [u32; 8] = [
    EGO as u32,
    NB_FEAT as u32,
    SLOTS as u32,
    HIDDEN as u32,
    NB_HIDDEN as u32,
    ATT as u32,
    LATENT as u32,
    HORIZON as u32,
];

/// The feature constants as the file records them.
pub const CONSTANTS: [f32; 4] = [
    SCALE_FLOOR as f32,
    RADIUS as f32,
    POSITION_SCALE as f32,
    FLOOR_SPEED as f32,
];

/// One trained network of an ensemble.
#[derive(Clone, Debug, PartialEq)]
pub struct Member {
    /// The network's parameters.
    pub weights: Weights,
    /// The training seed.
    pub seed: u64,
    /// The epoch whose weights these are.
    pub best_epoch: u32,
    /// The training record.
    pub log: Vec<EpochLog>,
}

/// A trained model: its members and what they were trained on.
#[derive(Clone, Debug, PartialEq)]
pub struct ModelFile {
    /// The networks (at least one), trained on the same windows with different seeds.
    pub members: Vec<Member>,
    /// Training windows.
    pub windows: u32,
    /// The training files.
    pub sources: Vec<String>,
}

impl ModelFile {
    /// The training files that come from `scene`'s test recordings (the learned forecaster's
    /// rule, [`crate::learned::Model::sources_from`]).
    pub fn sources_from(&self, scene: SceneName) -> Vec<&str> {
        scene.own_sources(&self.sources)
    }

    /// The ensemble of the members of `files`, in order: they must have been trained on the
    /// same files and windows, with distinct seeds, and hold at most [`MAX_MEMBERS`] in all.
    pub fn join(files: Vec<ModelFile>) -> Result<ModelFile, String> {
        let mut it = files.into_iter();
        let mut out = it.next().ok_or("no model to join")?;
        for (i, f) in it.enumerate() {
            let (mut a, mut b) = (out.sources.clone(), f.sources.clone());
            a.sort();
            b.sort();
            if a != b || f.windows != out.windows {
                return Err(format!(
                    "model {} was trained on other files or windows ({} windows from {}) than \
                     the first ({} windows from {})",
                    i + 2,
                    f.windows,
                    f.sources.join(", "),
                    out.windows,
                    out.sources.join(", ")
                ));
            }
            out.members.extend(f.members);
        }
        let mut seeds: Vec<u64> = out.members.iter().map(|m| m.seed).collect();
        seeds.sort_unstable();
        if let Some(w) = seeds.windows(2).find(|w| w[0] == w[1]) {
            return Err(format!(
                "two members have seed {}: they are the same network",
                w[0]
            ));
        }
        if out.members.len() > MAX_MEMBERS {
            return Err(format!(
                "{} members; a model holds at most {MAX_MEMBERS}",
                out.members.len()
            ));
        }
        Ok(out)
    }

    /// The file's bytes, version [`FORMAT_VERSION`] ([module docs](self)).
    pub fn to_bytes(&self) -> Vec<u8> {
        let params: usize = self
            .members
            .iter()
            .map(|m| m.weights.parameter_count())
            .sum();
        let mut out = Vec::with_capacity(1024 + 4 * params);
        let u32s = |out: &mut Vec<u8>, v: u32| out.extend_from_slice(&v.to_le_bytes());
        out.extend_from_slice(MAGIC);
        u32s(&mut out, FORMAT_VERSION);
        u32s(&mut out, self.windows);
        u32s(&mut out, self.sources.len() as u32);
        for s in &self.sources {
            u32s(&mut out, s.len() as u32);
            out.extend_from_slice(s.as_bytes());
        }
        for v in SHAPE {
            u32s(&mut out, v);
        }
        for v in CONSTANTS {
            out.extend_from_slice(&v.to_le_bytes());
        }
        u32s(&mut out, self.members.len() as u32);
        for m in &self.members {
            out.extend_from_slice(&m.seed.to_le_bytes());
            u32s(&mut out, m.best_epoch);
            u32s(&mut out, m.log.len() as u32);
            for e in &m.log {
                u32s(&mut out, e.epoch);
                for v in [e.train_energy, e.val_energy, e.val_best_ade, e.seconds] {
                    out.extend_from_slice(&v.to_le_bytes());
                }
            }
        }
        let layers: Vec<_> = self
            .members
            .iter()
            .flat_map(|m| m.weights.layers.iter().cloned())
            .collect();
        crate::nn::write_layers_and_checksum(&mut out, &layers);
        out
    }

    /// Reads a model file's bytes ([`ModelFile::to_bytes`], or version 1); `path` names it in
    /// errors.
    pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<Self, ModelFileError> {
        let err = |problem: String| ModelFileError::new(path, problem);
        let retrain = "retrain it with `drcc fit-forecaster --kind neural`, or restore it from the repository";
        if bytes.len() < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
            return Err(err(
                "not a neural forecaster model (it does not start with \"DRCCNFM1\")".into(),
            ));
        }
        if bytes.len() < 8 + 4 + 8 {
            return Err(err(format!("truncated: {} bytes", bytes.len())));
        }
        let (body, tail) = bytes.split_at(bytes.len() - 8);
        let mut r = Reader::new(body, 8);
        let version = r.u32();
        if version != FORMAT_VERSION && version != 1 {
            return Err(err(format!(
                "format version {version}; this build reads versions 1 and {FORMAT_VERSION} \
                 ({retrain})"
            )));
        }
        let stored = u64::from_le_bytes(tail.try_into().unwrap_or_default());
        if crate::seeds::fnv1a(body) != stored {
            return Err(err(format!(
                "checksum mismatch: the file is damaged or truncated ({retrain})"
            )));
        }
        // Version 1 holds one member, whose seed and epoch come first.
        let v1 = (version == 1).then(|| (r.u64(), r.u32()));
        let windows = r.u32();
        let n = r.u32() as usize;
        if n > MAX_SOURCES {
            return Err(err(format!("{n} training files; at most {MAX_SOURCES}")));
        }
        let mut sources = Vec::with_capacity(n);
        for i in 0..n {
            let len = r.u32() as usize;
            if len > MAX_NAME || len > r.left() {
                return Err(err(format!("training file {i}: name of {len} bytes")));
            }
            let name = std::str::from_utf8(r.bytes(len))
                .map_err(|_| err(format!("training file {i}: name is not UTF-8")))?;
            sources.push(name.to_string());
        }
        let read_log = |r: &mut Reader<'_>| {
            let epochs = r.u32() as usize;
            if epochs > MAX_EPOCHS || epochs * 20 > r.left() {
                return Err(err(format!("{epochs} epochs in the training record")));
            }
            let log: Vec<EpochLog> = (0..epochs)
                .map(|_| EpochLog {
                    epoch: r.u32(),
                    train_energy: r.f32(),
                    val_energy: r.f32(),
                    val_best_ade: r.f32(),
                    seconds: r.f32(),
                })
                .collect();
            // Training stops at a loss or a validation score that is not finite, so a record
            // that holds one was not written by it: the file is damaged behind a rewritten
            // checksum.
            if let Some(e) = log.iter().find(|e| {
                ![e.train_energy, e.val_energy, e.val_best_ade, e.seconds]
                    .iter()
                    .all(|v| v.is_finite())
            }) {
                return Err(err(format!(
                    "the training record of epoch {} holds a non-finite number ({retrain})",
                    e.epoch
                )));
            }
            Ok(log)
        };
        // (seed, best_epoch, log) of version 1's one member, whose log follows the sources.
        let v1 = v1
            .map(|(seed, best_epoch)| read_log(&mut r).map(|log| (seed, best_epoch, log)))
            .transpose()?;
        let shape: Vec<u32> = (0..SHAPE.len()).map(|_| r.u32()).collect();
        if shape != SHAPE {
            return Err(err(format!(
                "network shape {shape:?} (EGO, NB_FEAT, SLOTS, HIDDEN, NB_HIDDEN, ATT, LATENT, \
                 HORIZON); this build's is {SHAPE:?} ({retrain})"
            )));
        }
        let constants: Vec<f32> = (0..CONSTANTS.len()).map(|_| r.f32()).collect();
        if constants != CONSTANTS {
            return Err(err(format!(
                "feature constants {constants:?} (SCALE_FLOOR, RADIUS, POSITION_SCALE, \
                 FLOOR_SPEED); this build's are {CONSTANTS:?} ({retrain})"
            )));
        }
        // (seed, best_epoch, log) per member.
        let heads = match v1 {
            Some(head) => vec![head],
            None => {
                let m = r.u32() as usize;
                if m == 0 || m > MAX_MEMBERS {
                    return Err(err(format!(
                        "{m} members; a model holds 1 to {MAX_MEMBERS}"
                    )));
                }
                let mut heads = Vec::with_capacity(m);
                for _ in 0..m {
                    let (seed, best_epoch) = (r.u64(), r.u32());
                    heads.push((seed, best_epoch, read_log(&mut r)?));
                }
                heads
            }
        };
        let shapes = layer_shapes();
        let expected: Vec<_> = (0..heads.len())
            .flat_map(|_| shapes.iter().copied())
            .collect();
        let mut layers = crate::nn::read_layers(&mut r, &expected, "this build's network")
            .map_err(err)?
            .into_iter();
        let members = heads
            .into_iter()
            .map(|(seed, best_epoch, log)| Member {
                weights: Weights {
                    layers: layers.by_ref().take(shapes.len()).collect(),
                },
                seed,
                best_epoch,
                log,
            })
            .collect();
        Ok(Self {
            members,
            windows,
            sources,
        })
    }

    /// Reads the model file at `path` (a regular file of at most [`MAX_FILE_BYTES`]).
    pub fn load(path: &Path) -> Result<Self, ModelFileError> {
        let bytes = crate::nn::read_model_file(
            path,
            "neural forecaster model",
            "train one with `drcc fit-forecaster --kind neural --scene SCENE`",
            MAX_FILE_BYTES,
        )?;
        Self::from_bytes(&bytes, path)
    }

    /// Writes the file atomically (nothing half-written on failure).
    pub fn save(&self, path: &Path) -> Result<(), ModelFileError> {
        crate::output::write_atomic(path, &self.to_bytes())
            .map_err(|e| ModelFileError::new(path, format!("cannot write the model: {e}")))
    }
}
