//! Training of the neural forecaster (eq. N7) on the windows of a scene's leave-one-out train
//! split, with the validation split for early stopping.
//!
//! Each epoch visits every training window once in an order shuffled by the seed, each one
//! mirrored (`y → −y`, the neighbours too) with probability ½, in mini-batches of
//! [`TrainConfig::batch`]; each window gets [`TrainConfig::samples`] fresh latent draws, and Adam
//! (`β = (0.9, 0.999)`) takes a step on the batch's mean loss (eq. N8: the energy score plus
//! [`TrainConfig::variety`] times the best sample's ADE). The learning rate falls
//! from [`TrainConfig::learning_rate`] to a tenth of it along a cosine over
//! [`TrainConfig::epochs`]. After each epoch the validation windows (a fixed subset of at most
//! [`TrainConfig::val_windows`], with latent draws fixed by the seed) are scored by the same
//! energy score (eq. N7 alone) with 20 samples; the weights of the best epoch are kept, and
//! training stops
//! after [`TrainConfig::patience`] epochs without a better one, or once
//! [`TrainConfig::max_minutes`] have passed; a loss or a validation score that is not finite ends
//! it with [`TrainError::Diverged`]. Every random choice comes from PCG streams seeded by
//! the seed, so a seed fixes the model (on one machine: `burn`'s CPU kernels are deterministic
//! for a given thread count).

use std::time::Instant;

use burn::optim::{AdamConfig, GradientsParams};
use burn::tensor::{Device, Tensor, TensorData};
use drcc_core::rng::{Normal, uniform};
use rand_core::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;
use serde::Serialize;

use crate::seeds::{combine, hash_str};

use super::features::Windows;
use super::network::{Batch, Network, Weights, energy_loss};
use super::{EGO, HORIZON, LATENT, NB_FEAT, SLOTS};

/// Training settings (the defaults were chosen on the validation split, docs/forecasters.md).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct TrainConfig {
    /// Largest number of epochs (the cosine schedule's length).
    pub epochs: usize,
    /// Windows per mini-batch.
    pub batch: usize,
    /// Latent draws per window `M` in the loss (≥ 2).
    pub samples: usize,
    /// Adam's initial learning rate.
    pub learning_rate: f64,
    /// Epochs without a better validation score before stopping.
    pub patience: usize,
    /// Validation windows scored after each epoch (a fixed subset).
    pub val_windows: usize,
    /// Wall-clock budget (minutes): no epoch starts after it.
    pub max_minutes: f64,
    /// Speed augmentation: each training window is rescaled
    /// ([`super::features::rescale`]) by a factor drawn log-uniformly from `[1/a, a]`; 1 turns
    /// it off.
    pub speed_augment: f64,
    /// Weight `λ` of the variety term: the loss is `ES + λ·minₘ ADE` (0: the energy score
    /// alone, a proper score; above 0 the samples are pushed apart, as best-of-N rewards).
    pub variety: f64,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            epochs: 80,
            batch: 256,
            samples: 8,
            learning_rate: 2e-3,
            patience: 80,
            val_windows: 8192,
            max_minutes: 55.0,
            speed_augment: 1.0,
            variety: 3.0,
        }
    }
}

/// One epoch of the training record.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct EpochLog {
    /// Epoch, from 1.
    pub epoch: u32,
    /// Mean energy score of the epoch's mini-batches (m, `samples` draws).
    pub train_energy: f32,
    /// Mean energy score on the validation windows (m, 20 draws).
    pub val_energy: f32,
    /// Mean best-of-20 ADE on the validation windows (m).
    pub val_best_ade: f32,
    /// Seconds since training began.
    pub seconds: f32,
}

/// What training produced.
#[derive(Clone, Debug, PartialEq)]
pub struct Trained {
    /// The weights of the best epoch.
    pub weights: Weights,
    /// One entry per epoch run.
    pub log: Vec<EpochLog>,
    /// The epoch whose weights were kept (from 1).
    pub best_epoch: u32,
}

/// Why training could not run.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum TrainError {
    /// No training or validation window.
    #[error("no {0} window: every track is shorter than 13 rows")]
    NoWindow(&'static str),
    /// A setting out of range.
    #[error("{0}")]
    Config(String),
    /// The loss, or the validation score, became NaN or infinite.
    #[error("epoch {0}: the loss or the validation score is not finite (lower --learning-rate)")]
    Diverged(u32),
}

/// The mini-batch `idx` of `w` (mirrored where `flip`) as tensors, with the futures `[B, 24]`.
fn gather(
    w: &Windows,
    idx: &[usize],
    flip: &[bool],
    scale: &[f32],
    device: &Device,
) -> (Batch, Tensor<2>) {
    let b = idx.len();
    let (mut ego, mut nb, mut mask) = (
        Vec::with_capacity(b * EGO),
        Vec::with_capacity(b * SLOTS * NB_FEAT),
        Vec::with_capacity(b * SLOTS),
    );
    let (mut sigma, mut stride, mut fut) = (
        Vec::with_capacity(b),
        Vec::with_capacity(b),
        Vec::with_capacity(b * 2 * HORIZON),
    );
    for (&i, &f) in idx.iter().zip(flip) {
        let s = if f { -1.0 } else { 1.0 };
        // Mirroring negates every local y: the history's odd entries (the masks and the
        // speed, after them, stay), a neighbour's y position and y velocity, the future's odd
        // entries.
        ego.extend(w.ego[i * EGO..][..EGO].iter().enumerate().map(|(k, v)| {
            if k < 2 * super::PAST && k % 2 == 1 {
                s * v
            } else {
                *v
            }
        }));
        nb.extend(
            w.nb[i * SLOTS * NB_FEAT..][..SLOTS * NB_FEAT]
                .iter()
                .enumerate()
                .map(|(k, v)| {
                    if matches!(k % NB_FEAT, 1 | 3) {
                        s * v
                    } else {
                        *v
                    }
                }),
        );
        mask.extend_from_slice(&w.mask[i * SLOTS..][..SLOTS]);
        sigma.push(w.sigma[i]);
        stride.push(w.stride[i]);
        fut.extend(
            w.future[i * 2 * HORIZON..][..2 * HORIZON]
                .iter()
                .enumerate()
                .map(|(k, v)| if k % 2 == 1 { s * v } else { *v }),
        );
        let c = scale[sigma.len() - 1];
        if c != 1.0 {
            let (e0, n0, f0) = (
                ego.len() - EGO,
                nb.len() - SLOTS * NB_FEAT,
                fut.len() - 2 * HORIZON,
            );
            let last = sigma.len() - 1;
            super::features::rescale(
                &mut ego[e0..],
                &mut nb[n0..],
                &w.mask[i * SLOTS..][..SLOTS],
                &mut sigma[last],
                &mut stride[last],
                &mut fut[f0..],
                c,
            );
        }
    }
    let y = Tensor::from_data(TensorData::new(fut, [b, 2 * HORIZON]), device);
    (Batch::new(ego, nb, mask, sigma, stride, device), y)
}

fn latent(b: usize, m: usize, normal: &Normal, rng: &mut Pcg64Mcg, device: &Device) -> Tensor<3> {
    let z: Vec<f32> = (0..b * m * LATENT).map(|_| normal.sample(rng)).collect();
    Tensor::from_data(TensorData::new(z, [b, m, LATENT]), device)
}

/// The validation windows' mean energy score and best-of-20 ADE under `weights`, with latent
/// draws from a stream fixed by `seed`.
pub fn validate(weights: &Weights, val: &Windows, idx: &[usize], seed: u64) -> (f64, f64) {
    let device = Device::flex();
    let net = Network::from_weights(weights, &device);
    let normal = Normal::new();
    let mut rng = Pcg64Mcg::seed_from_u64(combine(seed, hash_str("neural-val")));
    let (mut es, mut ade) = (0.0, 0.0);
    for chunk in idx.chunks(512) {
        let (flip, scale) = (vec![false; chunk.len()], vec![1.0; chunk.len()]);
        let (x, y) = gather(val, chunk, &flip, &scale, &device);
        let z = latent(chunk.len(), 20, &normal, &mut rng, &device);
        let (e, a) = energy_loss(net.forward(&x, z), y);
        let n = chunk.len() as f64;
        es += f64::from(e.into_scalar::<f32>()) * n;
        ade += f64::from(a.into_scalar::<f32>()) * n;
    }
    let n = idx.len().max(1) as f64;
    (es / n, ade / n)
}

fn shuffle(v: &mut [usize], rng: &mut Pcg64Mcg) {
    for i in (1..v.len()).rev() {
        let j = (rng.next_u64() % (i as u64 + 1)) as usize;
        v.swap(i, j);
    }
}

/// Trains the network ([module docs](self)); `progress(epoch, batch, batches, last)` reports
/// each mini-batch (`last`: the latest epoch's log entry, once there is one).
pub fn train(
    train: &Windows,
    val: &Windows,
    config: &TrainConfig,
    seed: u64,
    mut progress: impl FnMut(usize, usize, usize, Option<&EpochLog>),
) -> Result<Trained, TrainError> {
    if train.is_empty() {
        return Err(TrainError::NoWindow("training"));
    }
    if val.is_empty() {
        return Err(TrainError::NoWindow("validation"));
    }
    if config.samples < 2 || config.batch == 0 || config.epochs == 0 {
        return Err(TrainError::Config(format!(
            "samples ≥ 2, batch ≥ 1 and epochs ≥ 1 are needed ({config:?})"
        )));
    }
    if !(config.speed_augment.is_finite() && (1.0..=4.0).contains(&config.speed_augment)) {
        return Err(TrainError::Config(format!(
            "speed augmentation {} outside 1..=4",
            config.speed_augment
        )));
    }
    if !(config.learning_rate.is_finite() && config.learning_rate > 0.0) {
        return Err(TrainError::Config(format!(
            "learning rate {} must be positive",
            config.learning_rate
        )));
    }
    let t0 = Instant::now();
    let device = Device::flex().autodiff();
    let mut net = Network::from_weights(&Weights::init(seed), &device);
    let mut optim = AdamConfig::new().init();
    let normal = Normal::new();
    let mut rng = Pcg64Mcg::seed_from_u64(combine(seed, hash_str("neural-train")));
    let mut val_idx: Vec<usize> = (0..val.len()).collect();
    let mut vrng = Pcg64Mcg::seed_from_u64(combine(seed, hash_str("neural-val-subset")));
    shuffle(&mut val_idx, &mut vrng);
    val_idx.truncate(config.val_windows.max(1));
    val_idx.sort_unstable();
    let mut order: Vec<usize> = (0..train.len()).collect();
    let batches = train.len().div_ceil(config.batch);
    let mut log: Vec<EpochLog> = Vec::new();
    let mut best: Option<(f64, u32, Weights)> = None;
    for epoch in 1..=config.epochs as u32 {
        if epoch > 1 && t0.elapsed().as_secs_f64() > config.max_minutes * 60.0 {
            break;
        }
        let frac = (epoch - 1) as f64 / config.epochs.max(2).saturating_sub(1) as f64;
        let lr =
            config.learning_rate * (0.1 + 0.9 * 0.5 * (1.0 + (std::f64::consts::PI * frac).cos()));
        shuffle(&mut order, &mut rng);
        let mut sum = 0.0;
        for (k, idx) in order.chunks(config.batch).enumerate() {
            let flip: Vec<bool> = idx.iter().map(|_| rng.next_u32() & 1 == 1).collect();
            let scale: Vec<f32> = idx
                .iter()
                .map(|_| {
                    if config.speed_augment == 1.0 {
                        1.0
                    } else {
                        let l = config.speed_augment.ln();
                        (l * (2.0 * uniform(&mut rng) - 1.0)).exp() as f32
                    }
                })
                .collect();
            let (x, y) = gather(train, idx, &flip, &scale, &device);
            let z = latent(idx.len(), config.samples, &normal, &mut rng, &device);
            let (es, best) = energy_loss(net.forward(&x, z), y);
            let loss = if config.variety > 0.0 {
                es.clone() + best * config.variety
            } else {
                es.clone()
            };
            let value = f64::from(es.into_scalar::<f32>());
            if !value.is_finite() {
                return Err(TrainError::Diverged(epoch));
            }
            sum += value * idx.len() as f64;
            let grads = GradientsParams::from_grads(loss.backward(), &net);
            net = optim.step(lr, net, grads);
            progress(epoch as usize, k + 1, batches, log.last());
        }
        let weights = net.weights();
        let (val_es, val_ade) = validate(&weights, val, &val_idx, seed);
        // A network that forecasts non-finite samples on the validation windows is as broken
        // as a non-finite loss (and the model file refuses such a training record).
        if !(val_es.is_finite() && val_ade.is_finite()) {
            return Err(TrainError::Diverged(epoch));
        }
        log.push(EpochLog {
            epoch,
            train_energy: (sum / train.len() as f64) as f32,
            val_energy: val_es as f32,
            val_best_ade: val_ade as f32,
            seconds: t0.elapsed().as_secs_f32(),
        });
        progress(epoch as usize, batches, batches, log.last());
        if best.as_ref().is_none_or(|b| val_es < b.0) {
            best = Some((val_es, epoch, weights));
        } else if best
            .as_ref()
            .is_some_and(|b| epoch - b.1 >= config.patience as u32)
        {
            break;
        }
    }
    let (_, best_epoch, weights) = best.ok_or(TrainError::NoWindow("training"))?;
    Ok(Trained {
        weights,
        log,
        best_epoch,
    })
}
