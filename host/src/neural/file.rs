//! The neural forecaster's model file (`.dnf`).
//!
//! All integers and floats little endian:
//! ```text
//! magic       8 bytes  "DRCCNFM1"
//! version     u32      1
//! seed        u64      the training seed
//! best_epoch  u32      the epoch whose weights these are
//! windows     u32      training windows
//! sources     u32 count, then per source: u32 byte length + UTF-8 name (≤ 4096 bytes)
//! log         u32 epochs (≤ 10 000), then per epoch: u32 epoch, f32 train ES, f32 validation ES,
//!             f32 validation best-of-20 ADE, f32 seconds
//! shape       8 × u32  EGO, NB_FEAT, SLOTS, HIDDEN, NB_HIDDEN, ATT, LATENT, HORIZON
//! constants   4 × f32  SCALE_FLOOR, RADIUS, POSITION_SCALE, FLOOR_SPEED
//! layers      u32 n (9), then per layer u32 fan_in, u32 fan_out, then per layer
//!             f32 weight[fan_in·fan_out] (input-major), f32 bias[fan_out]
//! checksum    u64      FNV-1a-64 (crate::seeds::fnv1a) of every byte before it
//! ```
//! Reading checks the magic, the version, the checksum, that the shape and the constants are
//! this build's (a network of another shape, or features computed with other constants, would
//! forecast nonsense), every bound and that every number is finite, and names the file and the
//! problem otherwise.

use std::path::{Path, PathBuf};

use crate::data::SceneName;
use crate::nn::Reader;

use super::network::{Weights, layer_shapes};
use super::train::EpochLog;
use super::{
    ATT, EGO, FLOOR_SPEED, HIDDEN, HORIZON, LATENT, NB_FEAT, NB_HIDDEN, POSITION_SCALE, RADIUS,
    SCALE_FLOOR, SLOTS,
};

/// The file's first bytes.
pub const MAGIC: &[u8; 8] = b"DRCCNFM1";
/// The format version this build reads and writes.
pub const FORMAT_VERSION: u32 = 1;
/// The largest model file read (bytes); a model is about 210 KB.
pub const MAX_FILE_BYTES: u64 = 16 << 20;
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

/// What is wrong with a model file.
#[derive(Debug, thiserror::Error)]
#[error("{}: {problem}", path.display())]
pub struct ModelFileError {
    /// The file.
    pub path: PathBuf,
    /// What is wrong.
    pub problem: String,
}

/// A trained model: its weights and how it was trained.
#[derive(Clone, Debug, PartialEq)]
pub struct ModelFile {
    /// The network's parameters.
    pub weights: Weights,
    /// The training seed.
    pub seed: u64,
    /// The epoch whose weights these are.
    pub best_epoch: u32,
    /// Training windows.
    pub windows: u32,
    /// The training files.
    pub sources: Vec<String>,
    /// The training record.
    pub log: Vec<EpochLog>,
}

impl ModelFile {
    /// The training files that come from `scene`'s test recordings (the learned forecaster's
    /// rule, [`crate::learned::Model::sources_from`]).
    pub fn sources_from(&self, scene: SceneName) -> Vec<&str> {
        scene.own_sources(&self.sources)
    }

    /// The file's bytes ([module docs](self)).
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(1024 + 4 * self.weights.parameter_count());
        let u32s = |out: &mut Vec<u8>, v: u32| out.extend_from_slice(&v.to_le_bytes());
        out.extend_from_slice(MAGIC);
        u32s(&mut out, FORMAT_VERSION);
        out.extend_from_slice(&self.seed.to_le_bytes());
        u32s(&mut out, self.best_epoch);
        u32s(&mut out, self.windows);
        u32s(&mut out, self.sources.len() as u32);
        for s in &self.sources {
            u32s(&mut out, s.len() as u32);
            out.extend_from_slice(s.as_bytes());
        }
        u32s(&mut out, self.log.len() as u32);
        for e in &self.log {
            u32s(&mut out, e.epoch);
            for v in [e.train_energy, e.val_energy, e.val_best_ade, e.seconds] {
                out.extend_from_slice(&v.to_le_bytes());
            }
        }
        for v in SHAPE {
            u32s(&mut out, v);
        }
        for v in CONSTANTS {
            out.extend_from_slice(&v.to_le_bytes());
        }
        crate::nn::write_layers_and_checksum(&mut out, &self.weights.layers);
        out
    }

    /// Reads a model file's bytes ([`ModelFile::to_bytes`]); `path` names it in errors.
    pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<Self, ModelFileError> {
        let err = |problem: String| ModelFileError {
            path: path.to_path_buf(),
            problem,
        };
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
        if version != FORMAT_VERSION {
            return Err(err(format!(
                "format version {version}; this build reads version {FORMAT_VERSION} ({retrain})"
            )));
        }
        let stored = u64::from_le_bytes(tail.try_into().unwrap_or_default());
        if crate::seeds::fnv1a(body) != stored {
            return Err(err(format!(
                "checksum mismatch: the file is damaged or truncated ({retrain})"
            )));
        }
        let seed = r.u64();
        let best_epoch = r.u32();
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
        let epochs = r.u32() as usize;
        if epochs > MAX_EPOCHS || epochs * 20 > r.left() {
            return Err(err(format!("{epochs} epochs in the training record")));
        }
        let mut log = Vec::with_capacity(epochs);
        for _ in 0..epochs {
            log.push(EpochLog {
                epoch: r.u32(),
                train_energy: r.f32(),
                val_energy: r.f32(),
                val_best_ade: r.f32(),
                seconds: r.f32(),
            });
        }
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
        let layers =
            crate::nn::read_layers(&mut r, &layer_shapes(), "this build's network").map_err(err)?;
        Ok(Self {
            weights: Weights { layers },
            seed,
            best_epoch,
            windows,
            sources,
            log,
        })
    }

    /// Reads the model file at `path` (a regular file of at most [`MAX_FILE_BYTES`]).
    pub fn load(path: &Path) -> Result<Self, ModelFileError> {
        let bytes = crate::nn::read_model_file(
            path,
            "neural forecaster model",
            "train one with `drcc fit-forecaster --kind neural --scene SCENE`",
            MAX_FILE_BYTES,
        )
        .map_err(|problem| ModelFileError {
            path: path.to_path_buf(),
            problem,
        })?;
        Self::from_bytes(&bytes, path)
    }

    /// Writes the file atomically (nothing half-written on failure).
    pub fn save(&self, path: &Path) -> Result<(), ModelFileError> {
        crate::output::write_atomic(path, &self.to_bytes()).map_err(|e| ModelFileError {
            path: path.to_path_buf(),
            problem: format!("cannot write the model: {e}"),
        })
    }
}
