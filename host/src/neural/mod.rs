//! A neural, generative, multimodal pedestrian forecaster in the Trajectron++ family, trained
//! and run on the CPU with `burn` (the deep-learning crate of the CrowdNav policy, through
//! [`crate::nn`]).
//!
//! # Network
//! A pedestrian with `L` observed positions (0.4 s apart, newest first) is described in its own
//! frame (the learned forecaster's eq. F1: origin at the current position `p₀`, x axis along the
//! last displacement; a pedestrian seen once is put in a random frame). Lengths are divided by
//! `σ = max(s·Δt, σ_min)` (`s` the current speed, `σ_min` = [`SCALE_FLOOR`]), so the network
//! sees the *shape* of a walk and its futures scale with the walker's stride: this is what makes
//! it transfer to ETH, whose clock runs 5/3 too fast on the 0.4 s grid.
//!
//! ```text
//! ego  = (local(p₋ⱼ)/σ, [j < L])_{j=1…7}                              (N1, features::input)
//! nbᵢ  = (local(pᵢ)/2 m, local(vᵢ − v)/max(s, 0.3 m/s), dᵢ/4 m, 0)   the 8 nearest within 4 m
//! nb₀  = (0, 0, 0, 0, 0, 1)                                           "nobody"        (N2)
//! h    = MLP_h(ego)              21 → 128 → 128, ReLU                 history encoder (N3)
//! eᵢ   = MLP_n(nbᵢ)              6 → 64 → 64, ReLU                    neighbour encoder
//! αᵢ   = softmaxᵢ( (W_q h)·(W_k eᵢ)/√32 ),  a = Σᵢ αᵢ eᵢ              attention       (N4)
//! z    ~ N(0, I₁₆)                                                     the mode        (N5)
//! o    = MLP_d([h, a, z])        208 → 128 → 128 → 24, ReLU between    decoder
//! x̂ₖ   = σ·oₖ + (k·s·Δt, 0),  k = 1 … 12                             the path        (N6)
//! ```
//!
//! `x̂ₖ` is the position at `k·0.4 s` in the local frame: the samples are decoded on the
//! controller's 0.4 s grid, as residuals to constant velocity (the last layer starts at a tenth
//! of PyTorch's initialisation, so an untrained network forecasts close to constant velocity,
//! and a zero last layer exactly that). Each draw
//! of `z` is one sample; the latent is continuous, and its modes come from the decoder.
//!
//! # Training (eqs. N7, N8)
//! The network is fitted by the energy score of `M` samples per window (a strictly proper
//! score, [`crate::scoring::energy_score`]; training a sampler by it is the "engression" of
//! Shen & Meinshausen, "Engression: extrapolation through the lens of distributional
//! regression") over the whole 24-coordinate path in metres, plus `λ` times the best of the
//! `M` samples' ADE (the "variety loss" of Social-GAN, Gupta et al., CVPR 2018):
//!
//! ```text
//! ES   = (1/M) Σₘ ‖x̂ₘ − y‖ − 1/(2M(M−1)) Σ_{m≠m'} ‖x̂ₘ − x̂ₘ'‖                       (N7)
//! loss = ES + λ · minₘ (1/12) Σₖ |x̂ₘ,ₖ − yₖ|,   λ = 3                              (N8)
//! ```
//!
//! The energy score alone is proper: its expectation is lowest when the samples come from the
//! truth's distribution, so it calibrates the forecast. It needs no posterior network and no
//! likelihood (Trajectron++ fits a conditional VAE by the evidence lower bound instead) and
//! trains a sampler directly. The variety term pulls the nearest sample onto the truth, which
//! spreads the samples over the modes; on the validation split (`λ` = 0, 1, 3, 10) it lowers
//! the best-of-20 ADE by 5 % at `λ` = 3 for a 0.4 % worse energy score (40-epoch runs), and
//! the spread the energy score asks for stays within one grid step of 1 (docs/forecasters.md,
//! "The neural forecaster"). [`train`] says how the training runs.
//!
//! # Ensemble (eq. N9)
//! A model holds `M` members: the network trained with seeds `s, s + 1, …, s + M − 1` on the
//! same windows (`fit-forecaster --members M`; the shipped models have one). Seeds change the
//! initial weights, the order of the mini-batches, the mirroring and the latent draws, and on
//! this data they change the forecast as much as the settings do (docs/forecasters.md). A
//! forecast mixes the members in equal shares:
//!
//! ```text
//! sample j ~ member (o + j) mod M,   o ~ U{0, …, M − 1} per forecast               (N9)
//! ```
//!
//! so the samples come from the equal-weight mixture of the members' forecast distributions
//! (stratified: any `M` consecutive samples hold one of each), itself a forecast distribution
//! scored by the same proper scores. A one-member model draws no `o`, so it forecasts exactly as
//! a model of the format before ensembles did. Three members forecast better on the benchmark
//! but the controller collided more often with them at small ε, so one ships
//! (docs/forecasters.md, "An ensemble of networks").
//!
//! # Files
//! [`features`] builds the inputs and training windows, [`network`] the `burn` network and the
//! loss, [`train`] the training, [`mod@file`] the model file (`.dnf`).

pub mod features;
pub mod file;
pub mod network;
pub mod train;

use std::path::Path;
use std::sync::Arc;

use burn::tensor::{Device, Tensor, TensorData};
use drcc_core::rng::{Normal, uniform};
use rand_core::Rng;
use rand_pcg::Pcg64Mcg;

use crate::predict::{ForecastSpec, HISTORY, PredictError, Predictor, Query, Samples};

pub use file::{ModelFile, ModelFileError};
pub use network::Network;

/// Past positions the history encoder reads (`p₋₁ … p₋₇`).
pub const PAST: usize = HISTORY - 1;
/// Future positions a forecast holds: 12 (4.8 s), the benchmark's horizon (the learned
/// forecaster's windows hold as many).
pub const HORIZON: usize = crate::learned::HORIZON;
/// Eq. N1: the length of `ego`.
pub const EGO: usize = 3 * PAST;
/// Eq. N2: the features of one neighbour slot.
pub const NB_FEAT: usize = 6;
/// Eq. N2: neighbours attended to (the nearest).
pub const NEIGHBOURS: usize = 8;
/// Neighbour slots: the "nobody" slot and [`NEIGHBOURS`].
pub const SLOTS: usize = NEIGHBOURS + 1;
/// Eq. N2: only neighbours within this distance (m) are attended to.
pub const RADIUS: f64 = 4.0;
/// Eq. N2: the position scale (m).
pub const POSITION_SCALE: f64 = 2.0;
/// Eq. N2: the floor of the relative velocity's scale (m/s).
pub const FLOOR_SPEED: f64 = 0.3;
/// Eq. N1: `σ_min` (m), the unit length of a pedestrian slower than `σ_min/Δt` = 0.4 m/s.
pub const SCALE_FLOOR: f64 = 0.16;
/// Width of the history encoder and the decoder.
pub const HIDDEN: usize = 128;
/// Width of the neighbour encoder.
pub const NB_HIDDEN: usize = 64;
/// Width of the attention's query and key.
pub const ATT: usize = 32;
/// Dimension of the latent `z` (eq. N5).
pub const LATENT: usize = 16;
/// Members of a trained model by default (`fit-forecaster --members`): one, as shipped
/// ([module docs](self), eq. N9).
pub const MEMBERS: usize = 1;

/// The neural forecaster: the trained [`Network`]s of a model file's members, on the CPU.
///
/// With `M` members, sample `j` of a forecast comes from member `(o + j) mod M`, `o` drawn
/// uniformly per forecast: the samples are an equal-weight mixture of the members' forecasts
/// (stratified, so 20 samples of 5 members are 4 from each), and a forecast of fewer samples
/// than members still draws from every member with equal odds.
#[derive(Clone, Debug)]
pub struct Neural {
    networks: Arc<Vec<Network>>,
    device: Device,
    normal: Normal,
    /// The model file it was built from.
    pub file: Arc<ModelFile>,
    label: String,
}

impl Neural {
    /// The forecaster of a model file.
    pub fn new(file: ModelFile, label: impl Into<String>) -> Self {
        let device = Device::flex();
        let networks = file
            .members
            .iter()
            .map(|m| Network::from_weights(&m.weights, &device))
            .collect();
        Self {
            networks: Arc::new(networks),
            device,
            normal: Normal::new(),
            file: Arc::new(file),
            label: label.into(),
        }
    }

    /// Reads a model file.
    pub fn load(path: &Path) -> Result<Self, ModelFileError> {
        let file = ModelFile::load(path)?;
        Ok(Self::new(file, format!("neural:{}", path.display())))
    }

    /// The same forecaster under another report label.
    pub fn with_label(mut self, label: impl Into<String>) -> Self {
        self.label = label.into();
        self
    }

    /// `samples` local paths of [`HORIZON`] steps (m) for `input`, flat, sample by sample:
    /// sample `j` from member `(o + j) mod M` ([`Neural`]), with `o` and the latent draws from
    /// `rng`.
    fn sample(&self, input: &features::Input, samples: usize, rng: &mut Pcg64Mcg) -> Vec<f32> {
        let m = self.networks.len();
        if m == 0 {
            return Vec::new();
        }
        let offset = if m == 1 {
            0
        } else {
            (rng.next_u64() % m as u64) as usize
        };
        let x = network::Batch::new(
            input.ego.to_vec(),
            input.nb.iter().flatten().copied().collect(),
            input.mask.to_vec(),
            vec![input.frame.sigma as f32],
            vec![input.frame.stride as f32],
            &self.device,
        );
        let width = 2 * HORIZON;
        let mut out = vec![0f32; samples * width];
        for (k, net) in self.networks.iter().enumerate() {
            // This member's samples: j = (k − o) mod M, then every M-th.
            let first = (k + m - offset) % m;
            let mine: Vec<usize> = (first..samples).step_by(m).collect();
            if mine.is_empty() {
                continue;
            }
            let z: Vec<f32> = (0..mine.len() * LATENT)
                .map(|_| self.normal.sample(rng))
                .collect();
            let z =
                Tensor::<3>::from_data(TensorData::new(z, [1, mine.len(), LATENT]), &self.device);
            let y = net
                .forward(&x, z)
                .into_data()
                .try_into_vec::<f32>()
                .unwrap_or_default();
            if y.len() != mine.len() * width {
                return Vec::new();
            }
            for (path, &j) in y.chunks_exact(width).zip(&mine) {
                out[j * width..][..width].copy_from_slice(path);
            }
        }
        out
    }
}

impl Predictor for Neural {
    fn name(&self) -> String {
        self.label.clone()
    }

    fn predict(
        &self,
        query: &Query<'_>,
        spec: &ForecastSpec,
        rng: &mut Pcg64Mcg,
    ) -> Result<Samples, PredictError> {
        query.check()?;
        spec.require_dt(crate::learned::DT, "the neural forecaster")?;
        let steps = spec.steps.min(HORIZON);
        if spec.samples == 0 {
            return Ok(Vec::new());
        }
        let u = (query.history.len() == 1).then(|| {
            let a = uniform(rng) * std::f64::consts::TAU;
            [a.cos(), a.sin()]
        });
        let input = features::input(query.history, query.neighbours, u);
        let out = self.sample(&input, spec.samples, rng);
        if out.len() != spec.samples * 2 * HORIZON || out.iter().any(|v| !v.is_finite()) {
            return Err(PredictError(format!(
                "pedestrian {}: the network gave a non-finite forecast",
                query.id
            )));
        }
        Ok(out
            .chunks_exact(2 * HORIZON)
            .map(|s| {
                (0..steps)
                    .map(|k| {
                        input
                            .frame
                            .to_world([f64::from(s[2 * k]), f64::from(s[2 * k + 1])])
                    })
                    .collect()
            })
            .collect())
    }
}

/// The training and validation windows of a held-out scene.
#[derive(Clone, Debug)]
pub struct SceneWindows {
    /// The `_train` parts of the other scenes' sequences.
    pub train: features::Windows,
    /// Their `_val` parts (early stopping; never the held-out scene's files).
    pub val: features::Windows,
    /// The training files.
    pub sources: Vec<String>,
}

/// The windows [`train::train`] fits `scene`'s model on ([`features::windows`]), one set per
/// seed of `seeds` (an ensemble's members): the tracks are read once, and the random headings
/// of one-position windows come from a stream seeded by each seed.
pub fn scene_windows(
    data: &crate::data::DataDir,
    scene: crate::data::SceneName,
    seeds: &[u64],
) -> Result<Vec<SceneWindows>, crate::data::DataError> {
    use rand_core::SeedableRng;
    let train = crate::scene::load_tracks(data, &scene.train_sequences(), true)?;
    let val = crate::scene::load_tracks(data, &scene.train_sequences(), false)?;
    Ok(seeds
        .iter()
        .map(|&seed| {
            let mut rng = Pcg64Mcg::seed_from_u64(crate::seeds::combine(
                seed,
                crate::seeds::hash_str("neural-heading"),
            ));
            let mut angle = || uniform(&mut rng) * std::f64::consts::TAU;
            SceneWindows {
                train: features::windows(&train, &mut angle),
                val: features::windows(&val, &mut angle),
                sources: train.iter().map(|(n, _)| n.clone()).collect(),
            }
        })
        .collect())
}

/// The shipped models, one per held-out scene: `host/models/neural/forecaster-{scene}.dnf`
/// beside the sources, or the pattern in `DRCC_NEURAL_MODELS` (`{scene}` is replaced by the
/// scene's name).
pub fn default_models() -> String {
    std::env::var("DRCC_NEURAL_MODELS").unwrap_or_else(|_| {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("models/neural/forecaster-{scene}.dnf")
            .display()
            .to_string()
    })
}
