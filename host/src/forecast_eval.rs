//! The standard forecast benchmark (`drcc forecast-eval`): leave-one-scene-out on ETH/UCY.
//!
//! For each scene (eth, hotel, univ, zara1, zara2) the forecasters are fitted on the `_train`
//! parts of the *other* sequences (`SceneName::train_sequences`) and tested on the scene's test
//! files (`all_data`), as Social-GAN and Trajectron++ do: every pedestrian position with 8
//! observed positions (the current one included) and 12 recorded future positions, 0.4 s apart,
//! is one test window. Metrics:
//!
//! - best-of-`N` (`N` = 20) ADE and FDE over 12 steps (4.8 s) and over the controller's 10
//!   steps (4.0 s): `ADE = min_m (1/H) Σ_h |x̂ₘ,ₕ − xₕ|`, `FDE = min_m |x̂ₘ,H − x_H|`, each
//!   minimised over the samples separately (the benchmark's convention);
//! - calibration: with the controller's `M` = 30 samples, the sample mean `μ̂ₕ` and covariance
//!   `Σ̂ₕ` at each step and the fraction of windows whose truth satisfies
//!   `(xₕ − μ̂ₕ)ᵀ Σ̂ₕ⁻¹ (xₕ − μ̂ₕ) ≤ 1` (1-σ ellipse) or `≤ 4` (2-σ). A Gaussian forecast that
//!   is right covers `1 − e^{−1/2} = 0.393` and `1 − e^{−2} = 0.865` with its true covariance,
//!   but only 0.368 and 0.827 with the covariance of 30 samples ([`gaussian_coverage`]);
//! - time to forecast every pedestrian of a frame (`M` = 30, 10 steps), one thread, the
//!   median of three repetitions per frame.
//!
//! `--split val` evaluates on the `_val` parts of the training sequences instead (never the
//! test scene), which is where the learned forecaster's defaults were chosen.

use std::time::Instant;

use rand_core::SeedableRng;
use rand_pcg::Pcg64Mcg;
use rayon::prelude::*;
use serde::Serialize;

use crate::data::{self, DataDir, SceneName, Track};
use crate::eval::TimeStats;
use crate::learned::{self, Config, FrameStates, Learned, Model};
use crate::predict::{ConstantVelocity, CvNoise, ForecastSpec, Predictor, Query};
use crate::sim::{combine, hash_str};

/// Published best-of-20 ADE/FDE (m), 8 observed / 12 predicted frames, per scene
/// `[eth, hotel, univ, zara1, zara2]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Published {
    /// Method name.
    pub name: &'static str,
    /// Where the numbers are from.
    pub source: &'static str,
    /// `(ADE, FDE)` per scene.
    pub scores: [(f64, f64); 5],
}

/// Trajectron++ (Salzmann, Ivanovic, Chakravarty, Pavone, ECCV 2020, arXiv:2001.03093, Table 1,
/// "Ours (Full)", best-of-20). Average 0.19/0.41. The preprocessing of that version used
/// future positions in the last observed acceleration (StanfordASL/Trajectron-plus-plus issues
/// #26, #40, #53; fixed on its master branch); rerun with the fix, the same model scores
/// 0.67/1.18, 0.18/0.28, 0.30/0.54, 0.25/0.41, 0.18/0.32 ([`TRAJECTRON_PP_FIXED`]).
pub const TRAJECTRON_PP: Published = Published {
    name: "Trajectron++ (published)",
    source: "Salzmann et al., ECCV 2020, Table 1",
    scores: [
        (0.39, 0.83),
        (0.12, 0.21),
        (0.20, 0.44),
        (0.15, 0.33),
        (0.11, 0.25),
    ],
};

/// Trajectron++ rerun after the preprocessing fix (Trajectron-plus-plus issue #53: numbers
/// posted by a user, called reasonable by the maintainer).
pub const TRAJECTRON_PP_FIXED: Published = Published {
    name: "Trajectron++ (fixed preprocessing)",
    source: "StanfordASL/Trajectron-plus-plus issue #53",
    scores: [
        (0.67, 1.18),
        (0.18, 0.28),
        (0.30, 0.54),
        (0.25, 0.41),
        (0.18, 0.32),
    ],
};

/// Social-GAN (Gupta, Johnson, Fei-Fei, Savarese, Alahi, CVPR 2018, arXiv:1803.10892, Table 1,
/// SGAN-20VP-20, best-of-20). Average 0.58/1.18.
pub const SOCIAL_GAN: Published = Published {
    name: "Social-GAN (published)",
    source: "Gupta et al., CVPR 2018, Table 1 (SGAN-20VP-20)",
    scores: [
        (0.81, 1.52),
        (0.72, 1.61),
        (0.60, 1.26),
        (0.34, 0.69),
        (0.42, 0.84),
    ],
};

/// The benchmark scenes in table order.
pub const SCENES: [SceneName; 5] = [
    SceneName::Eth,
    SceneName::Hotel,
    SceneName::Univ,
    SceneName::Zara1,
    SceneName::Zara2,
];

/// Observed positions per test window.
pub const OBSERVED: usize = 8;
/// Predicted positions per test window.
pub const PREDICTED: usize = 12;
/// The controller's horizon (steps of 0.4 s).
pub const CONTROL_STEPS: usize = 10;

/// Which files are tested.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Split {
    /// The held-out scene's test files (the benchmark).
    Test,
    /// The `_val` parts of the training sequences (for choosing hyperparameters).
    Val,
}

/// Options of `drcc forecast-eval`.
#[derive(Clone, Debug)]
pub struct ForecastEvalOptions {
    /// Scenes.
    pub scenes: Vec<SceneName>,
    /// Samples for best-of-N (20).
    pub best_of: usize,
    /// Samples for the calibration and the timing (the controller's 30).
    pub samples: usize,
    /// Learned forecaster hyperparameters.
    pub config: Config,
    /// Seed of the learned model's window order.
    pub seed: u64,
    /// Test or validation files.
    pub split: Split,
    /// Show progress on stderr.
    pub progress: bool,
}

impl Default for ForecastEvalOptions {
    fn default() -> Self {
        Self {
            scenes: SCENES.to_vec(),
            best_of: 20,
            samples: 30,
            config: Config::default(),
            seed: 1,
            split: Split::Test,
            progress: true,
        }
    }
}

/// One test window: 8 observed positions (newest first) and the 12 that followed.
#[derive(Clone, Debug)]
pub struct Window {
    /// Index of the pedestrian's track in the list given to [`windows`] (windows of one
    /// pedestrian overlap, so they are not independent: [`clustered_mean_se`]).
    pub track: usize,
    /// Observed positions, newest first.
    pub history: Vec<[f64; 2]>,
    /// Recorded future.
    pub future: Vec<[f64; 2]>,
    /// The other pedestrians of the recording at the forecast time, `[x, y, vx, vy]`
    /// ([`learned::frame_states`]).
    pub neighbours: Vec<[f64; 4]>,
}

/// Every window of 8 + 12 consecutive positions in `tracks` (stride one row).
pub fn windows(tracks: &[Track]) -> Vec<Window> {
    let states = learned::frame_states(tracks);
    let mut out = Vec::new();
    for (track, tr) in tracks.iter().enumerate() {
        let p = &tr.points;
        if p.len() < OBSERVED + PREDICTED {
            continue;
        }
        for i in (OBSERVED - 1)..(p.len() - PREDICTED) {
            out.push(Window {
                track,
                history: (0..OBSERVED).map(|j| p[i - j]).collect(),
                future: p[i + 1..=i + PREDICTED].to_vec(),
                neighbours: learned::neighbours_at(&states, tr.first + i as i64, tr.id),
            });
        }
    }
    out
}

/// The windows of pedestrians just seen: for each track with 12 positions after its `len`-th,
/// the window whose history is the first `len` positions (newest first). These are the
/// forecasts the closed loop makes for pedestrians that have just appeared.
/// `states` are the tracks' [`learned::frame_states`].
pub fn young_windows(tracks: &[Track], states: &FrameStates, len: usize) -> Vec<Window> {
    tracks
        .iter()
        .enumerate()
        .filter(|(_, tr)| len >= 1 && tr.points.len() >= len + PREDICTED)
        .map(|(track, tr)| Window {
            track,
            history: (0..len).rev().map(|j| tr.points[j]).collect(),
            future: tr.points[len..len + PREDICTED].to_vec(),
            neighbours: learned::neighbours_at(states, tr.first + len as i64 - 1, tr.id),
        })
        .collect()
}

/// The forecasts for pedestrians with `observations` positions seen so far.
#[derive(Clone, Debug, Serialize)]
pub struct YoungResult {
    /// Number of observed positions `L`.
    pub observations: usize,
    /// Test windows.
    pub windows: usize,
    /// Constant velocity.
    pub cv: Accuracy,
    /// The learned forecaster.
    pub learned: Accuracy,
}

/// Accuracy of one forecaster on one scene.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Accuracy {
    /// Best-of-N ADE over 12 steps (m).
    pub ade12: f64,
    /// Best-of-N FDE at step 12 (m).
    pub fde12: f64,
    /// Best-of-N ADE over 10 steps (m).
    pub ade10: f64,
    /// Best-of-N FDE at step 10 (m).
    pub fde10: f64,
    /// ADE / FDE (12 steps) of the sample mean (a single deterministic forecast).
    pub mean_ade12: f64,
    /// FDE of the sample mean.
    pub mean_fde12: f64,
    /// Mean energy score of the calibration forecasts' 10-step paths (m, [`energy_score`]):
    /// a proper score, lower is better, that rewards neither spread nor sharpness for its own
    /// sake (best-of-N rewards spread).
    pub energy10: f64,
    /// Mean energy score of the same forecasts with their spread scaled by each factor of
    /// [`SPREAD_GRID`] (m, eq. ES-S of [`energy_scores_by_spread`]); `energy10` is the entry at 1.
    pub energy10_by_spread: Vec<f64>,
    /// The factor of [`SPREAD_GRID`] with the lowest `energy10_by_spread` ([`best_spread`]):
    /// the spread the proper score asks for (above 1: too narrow). `NaN` without windows.
    pub best_spread: f64,
    /// Whether `best_spread` is the grid's first or last factor (the best may lie beyond).
    pub best_spread_at_edge: bool,
    /// Per step `h = 1 … 12`: fraction of truths inside the 1-σ ellipse.
    pub inside_1sigma: Vec<f64>,
    /// Per step: fraction inside the 2-σ ellipse.
    pub inside_2sigma: Vec<f64>,
    /// Per step: `√(mean tr Σ̂ₕ)` (m), the spread the controller sees (sharpness); the same
    /// definition as the closed loop's [`crate::sim::StepSums`], whose sums these come from.
    pub spread: Vec<f64>,
}

/// One scene's results.
#[derive(Clone, Debug, Serialize)]
pub struct SceneResult {
    /// Scene.
    pub scene: String,
    /// Test windows.
    pub windows: usize,
    /// Training windows of the learned model (mirrored copies included).
    pub train_windows: usize,
    /// Constant velocity with calibrated noise.
    pub cv: Accuracy,
    /// The learned forecaster.
    pub learned: Accuracy,
    /// Learned − CV on the same windows, with standard errors.
    pub learned_minus_cv: PairedDiff,
    /// Time to forecast all pedestrians of a frame (ms), learned.
    pub frame_ms_learned: TimeStats,
    /// The same for constant velocity.
    pub frame_ms_cv: TimeStats,
    /// Largest number of pedestrians in one timed frame.
    pub max_frame_pedestrians: usize,
    /// Frame times (ms) of the learned forecaster for frames with ≥ 20 pedestrians.
    pub crowded_frame_ms_learned: TimeStats,
    /// Pedestrians just seen, by number of observations `L = 1 … 7`.
    pub young: Vec<YoungResult>,
}

#[derive(Default)]
struct Acc {
    n: usize,
    ade12: f64,
    fde12: f64,
    ade10: f64,
    fde10: f64,
    mean_ade: f64,
    mean_fde: f64,
    /// Sums of the energy scores at the factors of [`SPREAD_GRID`] (empty before the first;
    /// the plain score is the entry [`SPREAD_UNSCALED`]).
    energy_by_spread: Vec<f64>,
    /// Coverage and spread sums of the `samples`-sample forecasts.
    cal: crate::sim::StepSums,
}

impl Acc {
    fn merge(mut self, o: Acc) -> Acc {
        self.n += o.n;
        self.ade12 += o.ade12;
        self.fde12 += o.fde12;
        self.ade10 += o.ade10;
        self.fde10 += o.fde10;
        self.mean_ade += o.mean_ade;
        self.mean_fde += o.mean_fde;
        if self.energy_by_spread.is_empty() {
            self.energy_by_spread = o.energy_by_spread;
        } else {
            for (a, b) in self.energy_by_spread.iter_mut().zip(&o.energy_by_spread) {
                *a += b;
            }
        }
        self.cal.merge(&o.cal);
        self
    }

    fn finish(&self) -> Accuracy {
        let n = self.n.max(1) as f64;
        let per_step = |pick: fn((f64, f64, f64, f64)) -> f64| -> Vec<f64> {
            (1..=PREDICTED)
                .map(|h| self.cal.at(h).map_or(f64::NAN, pick))
                .collect()
        };
        let by_spread: Vec<f64> = self.energy_by_spread.iter().map(|e| e / n).collect();
        let best = best_spread(&SPREAD_GRID, &by_spread);
        Accuracy {
            ade12: self.ade12 / n,
            fde12: self.fde12 / n,
            ade10: self.ade10 / n,
            fde10: self.fde10 / n,
            mean_ade12: self.mean_ade / n,
            mean_fde12: self.mean_fde / n,
            energy10: by_spread.get(SPREAD_UNSCALED).copied().unwrap_or(0.0),
            best_spread: best.map_or(f64::NAN, |b| b.0),
            best_spread_at_edge: best.is_some_and(|b| b.1),
            energy10_by_spread: by_spread,
            inside_1sigma: per_step(|a| a.2),
            inside_2sigma: per_step(|a| a.3),
            spread: per_step(|a| a.1),
        }
    }
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

/// Best-of-N `(ADE, FDE)` over the first `h` steps of `samples` against `truth`.
pub fn best_of(samples: &[Vec<[f64; 2]>], truth: &[[f64; 2]], h: usize) -> (f64, f64) {
    let mut best = (f64::INFINITY, f64::INFINITY);
    for s in samples {
        let ade = (0..h).map(|k| dist(s[k], truth[k])).sum::<f64>() / h as f64;
        best.0 = best.0.min(ade);
        best.1 = best.1.min(dist(s[h - 1], truth[h - 1]));
    }
    best
}

/// The energy score of an `M`-sample path forecast against the truth, the paths' positions at
/// the steps `steps` (0-based indices into each sample; `truth(h)` the true position at step
/// `h`) stacked into vectors of `2·|steps|` coordinates (Gneiting & Raftery 2007, JASA 102(477), eq. 22 with
/// β = 1; the "fair" ensemble estimator, unbiased for the score of the distribution the
/// samples come from):
///
/// ```text
/// ES = (1/M) Σₘ ‖xₘ − y‖ − 1/(2M(M−1)) Σ_{m≠m'} ‖xₘ − xₘ'‖      (m)
/// ```
///
/// Strictly proper: its expectation over the truth is lowest when the forecast distribution is
/// the truth's. Lower is better; over one step it is the 2-D analogue of the CRPS (and in 1-D,
/// the CRPS). `NaN` for fewer than 2 samples, an empty range, or a sample shorter than the
/// range. The same as [`energy_scores_by_spread`] at the factor 1.
pub fn energy_score(
    samples: &[Vec<[f64; 2]>],
    steps: std::ops::Range<usize>,
    truth: impl Fn(usize) -> [f64; 2],
) -> f64 {
    energy_scores_by_spread(samples, steps, truth, &[1.0])[0]
}

/// Spread factors of the proper-score calibration ([`energy_scores_by_spread`],
/// [`Accuracy::energy10_by_spread`]): `2^(i/4)`, `i = −4 … 6`, that is 0.5 … 2.83 in steps of
/// about 19 %.
pub const SPREAD_GRID: [f64; 11] = [
    0.5,
    0.594_603_557_501_360_6,
    std::f64::consts::FRAC_1_SQRT_2,
    0.840_896_415_253_714_5,
    1.0,
    1.189_207_115_002_721,
    std::f64::consts::SQRT_2,
    1.681_792_830_507_429,
    2.0,
    2.378_414_230_005_442,
    2.0 * std::f64::consts::SQRT_2,
];

/// The index of the factor 1 in [`SPREAD_GRID`].
pub const SPREAD_UNSCALED: usize = 4;
const _: () = assert!(SPREAD_GRID[SPREAD_UNSCALED] == 1.0);

/// [`energy_score`] of the forecast with its spread scaled by each factor `s` of `scales`, the
/// samples moved about their per-step mean as `drcc eval --spread-scale` does
/// ([`crate::predict::scale_spread`], eq. S1: `x'ₘ = x̄ + s·(xₘ − x̄)`). Since
/// `‖x'ₘ − x'ₘ'‖ = s‖xₘ − xₘ'‖`, the pairwise sum is computed once:
///
/// ```text
/// ES(s) = (1/M) Σₘ ‖x̄ + s(xₘ − x̄) − y‖ − s/(2M(M−1)) Σ_{m≠m'} ‖xₘ − xₘ'‖          (ES-S)
/// ```
///
/// The factor with the lowest mean score over many forecasts is the spread a proper score asks
/// for: above 1, the forecast is too narrow; below 1, too wide. At a factor of exactly 1 the
/// samples are used as they are (no rounding through the mean). Every entry is `NaN` in the
/// cases [`energy_score`] is.
pub fn energy_scores_by_spread(
    samples: &[Vec<[f64; 2]>],
    steps: std::ops::Range<usize>,
    truth: impl Fn(usize) -> [f64; 2],
    scales: &[f64],
) -> Vec<f64> {
    let m = samples.len();
    if m < 2 || steps.is_empty() || samples.iter().any(|x| x.len() < steps.end) {
        return vec![f64::NAN; scales.len()];
    }
    let norm = |a: &dyn Fn(usize) -> [f64; 2], b: &dyn Fn(usize) -> [f64; 2]| -> f64 {
        steps
            .clone()
            .map(|h| {
                let (p, q) = (a(h), b(h));
                (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)
            })
            .sum::<f64>()
            .sqrt()
    };
    let mut between = 0.0;
    for (i, a) in samples.iter().enumerate() {
        for b in &samples[i + 1..] {
            between += norm(&|h| a[h], &|h| b[h]);
        }
    }
    // Σ over ordered pairs m ≠ m' is twice the sum over i < j.
    let between = between / (m * (m - 1)) as f64;
    // The per-step means of the scored steps (`mean[h − steps.start]`).
    let mean: Vec<[f64; 2]> = steps
        .clone()
        .map(|h| {
            let sum = samples
                .iter()
                .fold([0.0; 2], |a, x| [a[0] + x[h][0], a[1] + x[h][1]]);
            [sum[0] / m as f64, sum[1] / m as f64]
        })
        .collect();
    scales
        .iter()
        .map(|&s| {
            let to_truth: f64 = if s == 1.0 {
                samples.iter().map(|x| norm(&|h| x[h], &truth)).sum::<f64>()
            } else {
                let moved = |x: &[[f64; 2]], h: usize| {
                    let c = mean[h - steps.start];
                    [c[0] + s * (x[h][0] - c[0]), c[1] + s * (x[h][1] - c[1])]
                };
                samples
                    .iter()
                    .map(|x| norm(&|h| moved(x, h), &truth))
                    .sum::<f64>()
            };
            to_truth / m as f64 - s * between
        })
        .collect()
}

/// The factor of `grid` with the lowest finite `score` (the first on a tie), and whether it lies
/// on the grid's edge (the best factor may then be beyond it). `None` when no score is finite
/// or the lengths differ.
pub fn best_spread(grid: &[f64], score: &[f64]) -> Option<(f64, bool)> {
    if grid.len() != score.len() {
        return None;
    }
    let (i, _) = score
        .iter()
        .enumerate()
        .filter(|(_, v)| v.is_finite())
        .fold(None, |best: Option<(usize, f64)>, (i, &v)| match best {
            Some((_, b)) if b <= v => best,
            _ => Some((i, v)),
        })?;
    Some((grid[i], i == 0 || i + 1 == grid.len()))
}

/// Sample mean `μ̂ = (1/M) Σ xₘ` and unbiased sample covariance
/// `Σ̂ = 1/(M−1) Σ (xₘ − μ̂)(xₘ − μ̂)ᵀ` as `[xx, xy, yy]` (`1/max(M−1, 1)`).
pub fn sample_mean_cov(pts: &[[f64; 2]]) -> ([f64; 2], [f64; 3]) {
    let m = pts.len() as f64;
    let mu = pts
        .iter()
        .fold([0.0; 2], |a, p| [a[0] + p[0] / m, a[1] + p[1] / m]);
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for p in pts {
        let d = [p[0] - mu[0], p[1] - mu[1]];
        sxx += d[0] * d[0];
        sxy += d[0] * d[1];
        syy += d[1] * d[1];
    }
    let k = 1.0 / (m - 1.0).max(1.0);
    (mu, [sxx * k, sxy * k, syy * k])
}

/// How often the truth falls inside the `c`-σ ellipse of `m` samples' mean and unbiased
/// covariance when forecast and truth are draws of the same 2-D Gaussian. By Hotelling's T²,
/// `m/(m+1) · d² ~ 2(m−1)/(m−2) · F(2, m−2)`, and `P(F(2, n) ≤ f) = 1 − (1 + 2f/n)^{−n/2}`:
///
/// ```text
/// P(d² ≤ c²) = 1 − (1 + c²·m/((m+1)(m−1)))^{−(m−2)/2}     → 1 − e^{−c²/2} as m → ∞
/// ```
///
/// (0.368 and 0.827 at 1 σ and 2 σ for `m = 30`). `NaN` for `m < 3`, where the sample
/// covariance is singular.
pub fn gaussian_coverage(c: f64, m: f64) -> f64 {
    if m.is_nan() || m < 3.0 {
        return f64::NAN;
    }
    if m.is_infinite() {
        return 1.0 - (-c * c / 2.0).exp();
    }
    1.0 - (1.0 + c * c * m / ((m + 1.0) * (m - 1.0))).powf(-(m - 2.0) / 2.0)
}

/// Squared Mahalanobis distance `(x − μ)ᵀ Σ⁻¹ (x − μ)` (`∞` when `Σ` is singular and `x` is off
/// the mean, 0 on it).
pub fn mahalanobis2_of(mu: [f64; 2], cov: [f64; 3], x: [f64; 2]) -> f64 {
    let [sxx, sxy, syy] = cov;
    let det = sxx * syy - sxy * sxy;
    let e = [x[0] - mu[0], x[1] - mu[1]];
    if det <= 1e-18 * (sxx + syy).powi(2).max(1e-300) {
        return if e[0].abs() + e[1].abs() < 1e-12 {
            0.0
        } else {
            f64::INFINITY
        };
    }
    (syy * e[0] * e[0] - 2.0 * sxy * e[0] * e[1] + sxx * e[1] * e[1]) / det
}

/// Squared Mahalanobis distance of `x` from the sample mean of `pts` under their unbiased
/// sample covariance ([`sample_mean_cov`], [`mahalanobis2_of`]).
pub fn mahalanobis2(pts: &[[f64; 2]], x: [f64; 2]) -> f64 {
    let (mu, cov) = sample_mean_cov(pts);
    mahalanobis2_of(mu, cov, x)
}

fn score(
    pr: &dyn Predictor,
    wins: &[Window],
    scene_seed: u64,
    opts: &ForecastEvalOptions,
) -> Result<Accuracy, String> {
    score_windows(pr, wins, scene_seed, opts).map(|(a, _)| a)
}

/// [`score`], with each window's best-of-N `[ADE, FDE]` over 12 steps and energy score over
/// 10 ([`energy_score`]), in window order.
fn score_windows(
    pr: &dyn Predictor,
    wins: &[Window],
    scene_seed: u64,
    opts: &ForecastEvalOptions,
) -> Result<(Accuracy, Vec<[f64; 3]>), String> {
    let best_spec = ForecastSpec {
        samples: opts.best_of,
        steps: PREDICTED,
        dt: 0.4,
    };
    let cal_spec = ForecastSpec {
        samples: opts.samples.max(2),
        ..best_spec
    };
    let accs = wins
        .par_iter()
        .enumerate()
        .map(|(i, w)| -> Result<Acc, String> {
            let mut rng = Pcg64Mcg::seed_from_u64(combine(scene_seed, i as u64));
            let q = Query {
                id: i as u32,
                time: 0.0,
                grid: 0.0,
                history: &w.history,
                neighbours: &w.neighbours,
            };
            let s = pr.predict(&q, &best_spec, &mut rng).map_err(|e| e.0)?;
            if s.is_empty() || s.iter().any(|x| x.len() < PREDICTED) {
                return Err(format!("{}: short forecast", pr.name()));
            }
            let (ade12, fde12) = best_of(&s, &w.future, PREDICTED);
            let (ade10, fde10) = best_of(&s, &w.future, CONTROL_STEPS);
            let c = pr.predict(&q, &cal_spec, &mut rng).map_err(|e| e.0)?;
            let by_spread =
                energy_scores_by_spread(&c, 0..CONTROL_STEPS, |h| w.future[h], &SPREAD_GRID);
            let mut a = Acc {
                n: 1,
                ade12,
                fde12,
                ade10,
                fde10,
                energy_by_spread: by_spread,
                ..Acc::default()
            };
            a.cal.add(&c, |h| w.future.get(h).copied());
            let mut pts = Vec::with_capacity(c.len());
            for h in 0..PREDICTED {
                pts.clear();
                pts.extend(c.iter().map(|x| x[h]));
                let mu = sample_mean_cov(&pts).0;
                let d = dist(mu, w.future[h]);
                a.mean_ade += d / PREDICTED as f64;
                if h == PREDICTED - 1 {
                    a.mean_fde += d;
                }
            }
            Ok(a)
        })
        .collect::<Result<Vec<Acc>, String>>()?;
    let each = accs
        .iter()
        .map(|a| [a.ade12, a.fde12, a.energy_by_spread[SPREAD_UNSCALED]])
        .collect();
    // Summed in window order, so the report is bit-identical whatever the thread count.
    let acc = accs.into_iter().fold(Acc::default(), Acc::merge);
    Ok((acc.finish(), each))
}

/// Mean of `values` and its standard error when the values come in correlated clusters
/// (`cluster[i]` is value `i`'s): the cluster-robust ("sandwich") variance
///
/// ```text
/// d̄ = Σᵢ dᵢ / N,   Var(d̄) = C/(C − 1) · Σ_c (Σ_{i∈c} (dᵢ − d̄))² / N²
/// ```
///
/// with `C` clusters; for one value per cluster it is the usual `s²/N`. Returns `(d̄, SE, C)`;
/// the SE is NaN with fewer than two clusters.
pub fn clustered_mean_se(values: &[f64], cluster: &[usize]) -> (f64, f64, usize) {
    let n = values.len().min(cluster.len());
    if n == 0 {
        return (f64::NAN, f64::NAN, 0);
    }
    let mean = values[..n].iter().sum::<f64>() / n as f64;
    // Per cluster, the sum of deviations from the mean (in cluster order: deterministic).
    let mut sums: std::collections::BTreeMap<usize, f64> = std::collections::BTreeMap::new();
    for (&v, &c) in values[..n].iter().zip(&cluster[..n]) {
        *sums.entry(c).or_insert(0.0) += v - mean;
    }
    let k = sums.len();
    if k < 2 {
        return (mean, f64::NAN, k);
    }
    let ss: f64 = sums.values().map(|s| s * s).sum();
    let var = k as f64 / (k - 1) as f64 * ss / (n as f64 * n as f64);
    (mean, var.sqrt(), k)
}

/// Learned minus CV on the same windows: best-of-N ADE and FDE (12 steps) and the energy score
/// (10 steps), each `(mean, SE)` with the SE clustered by pedestrian ([`clustered_mean_se`]: a pedestrian's windows overlap).
#[derive(Clone, Debug, Serialize)]
pub struct PairedDiff {
    /// ADE, learned − CV (m): mean and standard error.
    pub ade12: (f64, f64),
    /// FDE, learned − CV (m).
    pub fde12: (f64, f64),
    /// Energy score over the controller's 10 steps, learned − CV (m, [`energy_score`]).
    pub energy10: (f64, f64),
    /// Pedestrians (clusters) the windows come from.
    pub pedestrians: usize,
}

impl PairedDiff {
    fn of(learned: &[[f64; 3]], cv: &[[f64; 3]], wins: &[Window]) -> Self {
        let cluster: Vec<usize> = wins.iter().map(|w| w.track).collect();
        let diff =
            |k: usize| -> Vec<f64> { learned.iter().zip(cv).map(|(l, c)| l[k] - c[k]).collect() };
        let (a, sa, n) = clustered_mean_se(&diff(0), &cluster);
        let (f, sf, _) = clustered_mean_se(&diff(1), &cluster);
        let (e, se, _) = clustered_mean_se(&diff(2), &cluster);
        PairedDiff {
            ade12: (a, sa),
            fde12: (f, sf),
            energy10: (e, se),
            pedestrians: n,
        }
    }
}

/// Frame timings (ms): every frame of `tracks`, all pedestrians present with their history
/// (up to 8 positions), `samples` × 10 steps, one thread.
fn frame_times(
    pr: &dyn Predictor,
    tracks: &[Track],
    samples: usize,
) -> Result<(Vec<f64>, Vec<usize>), String> {
    let spec = ForecastSpec {
        samples,
        steps: CONTROL_STEPS,
        dt: 0.4,
    };
    let last = tracks.iter().map(Track::last).max().unwrap_or(0);
    let first = tracks.iter().map(|t| t.first).min().unwrap_or(0);
    let mut times = Vec::new();
    let mut counts = Vec::new();
    let mut rng = Pcg64Mcg::seed_from_u64(7);
    let mut histories: Vec<Vec<[f64; 2]>> = Vec::new();
    for step in first..=last {
        histories.clear();
        for tr in tracks {
            if step < tr.first || step > tr.last() {
                continue;
            }
            let i = (step - tr.first) as usize;
            histories.push(
                (0..=i.min(OBSERVED - 1))
                    .map(|j| tr.points[i - j])
                    .collect(),
            );
        }
        if histories.is_empty() {
            continue;
        }
        // The median of three repetitions, against the noise of a shared machine.
        let mut reps = [0.0f64; 3];
        for r in &mut reps {
            let t0 = Instant::now();
            // The frame's state, and each query's neighbours, are part of the work timed.
            let states: Vec<(u32, [f64; 4])> = histories
                .iter()
                .enumerate()
                .map(|(id, h)| {
                    let v = learned::velocity_of(h);
                    (id as u32, [h[0][0], h[0][1], v[0], v[1]])
                })
                .collect();
            for (id, h) in histories.iter().enumerate() {
                let neighbours = crate::predict::neighbours_of(&states, id as u32);
                let q = Query {
                    id: id as u32,
                    time: 0.0,
                    grid: 0.0,
                    history: h,
                    neighbours: &neighbours,
                };
                let s = pr.predict(&q, &spec, &mut rng).map_err(|e| e.0)?;
                std::hint::black_box(&s);
            }
            *r = t0.elapsed().as_secs_f64() * 1e3;
        }
        reps.sort_by(f64::total_cmp);
        times.push(reps[1]);
        counts.push(histories.len());
    }
    Ok((times, counts))
}

/// The `_train` (`train`) or `_val` parts of `seqs`: each file's name and its tracks, centred on
/// the file's mean (as the forecasters are fitted).
pub fn load_tracks(
    data: &DataDir,
    seqs: &[&str],
    train: bool,
) -> Result<Vec<(String, Vec<Track>)>, String> {
    let mut out = Vec::new();
    for seq in seqs {
        let path = if train {
            data.train(seq)
        } else {
            data.val(seq)
        };
        let rec = data::load_trajectron(&path).map_err(|e| e.to_string())?;
        out.push((
            path.file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default(),
            rec.tracks(rec.mean()),
        ));
    }
    Ok(out)
}

/// Fits the learned forecaster on `scene`'s leave-one-out train split.
pub fn fit_learned(
    data: &DataDir,
    scene: SceneName,
    config: Config,
    seed: u64,
    progress: impl FnMut(usize),
) -> Result<Model, String> {
    let sets = load_tracks(data, &scene.train_sequences(), true)?;
    Model::fit(&sets, config, seed, progress)
}

/// Runs the benchmark.
pub fn run(data: &DataDir, opts: &ForecastEvalOptions) -> Result<Vec<SceneResult>, String> {
    let mut out = Vec::new();
    let pb = crate::eval::progress_bar(opts.progress, opts.scenes.len() as u64 * 4, "{msg}");
    for &scene in &opts.scenes {
        pb.set_message(format!("{}: fitting", scene.as_str()));
        let train = load_tracks(data, &scene.train_sequences(), true)?;
        let cv = ConstantVelocity::coherent(CvNoise::fit_named(&train, 0.4, PREDICTED));
        let model = Model::fit(&train, opts.config, opts.seed, |_| {})?;
        let train_windows = model.windows();
        let learned = Learned::new(model, "learned")?;
        pb.inc(1);
        let test: Vec<(String, Vec<Track>)> = match opts.split {
            Split::Test => {
                let mut v = Vec::new();
                for seq in scene.test_sequences() {
                    let rec =
                        data::load_trajectron(&data.all_data(seq)).map_err(|e| e.to_string())?;
                    v.push((seq.to_string(), rec.tracks(rec.mean())));
                }
                v
            }
            Split::Val => load_tracks(data, &scene.train_sequences(), false)?,
        };
        // Track indices made distinct across the scene's sequences (one cluster per pedestrian).
        let mut wins: Vec<Window> = Vec::new();
        let mut offset = 0;
        for (_, t) in &test {
            wins.extend(windows(t).into_iter().map(|mut w| {
                w.track += offset;
                w
            }));
            offset += t.len();
        }
        if wins.is_empty() {
            return Err(format!("{}: no test window", scene.as_str()));
        }
        let seed = hash_str(scene.as_str());
        pb.set_message(format!(
            "{}: {} windows, constant velocity",
            scene.as_str(),
            wins.len()
        ));
        let (cv_acc, cv_each) = score_windows(&cv, &wins, seed, opts)?;
        let mut young = Vec::new();
        let test_states: Vec<FrameStates> =
            test.iter().map(|(_, t)| learned::frame_states(t)).collect();
        for len in 1..OBSERVED {
            let yw: Vec<Window> = test
                .iter()
                .zip(&test_states)
                .flat_map(|((_, t), st)| young_windows(t, st, len))
                .collect();
            if !yw.is_empty() {
                let s = combine(seed, len as u64);
                young.push(YoungResult {
                    observations: len,
                    windows: yw.len(),
                    cv: score(&cv, &yw, s, opts)?,
                    learned: score(&learned, &yw, s, opts)?,
                });
            }
        }
        pb.inc(1);
        pb.set_message(format!(
            "{}: {} windows, learned",
            scene.as_str(),
            wins.len()
        ));
        let (learned_acc, learned_each) = score_windows(&learned, &wins, seed, opts)?;
        let learned_minus_cv = PairedDiff::of(&learned_each, &cv_each, &wins);
        pb.inc(1);
        pb.set_message(format!("{}: frame timing", scene.as_str()));
        let (mut tl, mut counts, mut tc) = (Vec::new(), Vec::new(), Vec::new());
        for (_, t) in &test {
            let (a, c) = frame_times(&learned, t, opts.samples)?;
            tl.extend(a);
            counts.extend(c);
            tc.extend(frame_times(&cv, t, opts.samples)?.0);
        }
        let crowded: Vec<f64> = tl
            .iter()
            .zip(&counts)
            .filter(|(_, c)| **c >= 20)
            .map(|(t, _)| *t)
            .collect();
        pb.inc(1);
        out.push(SceneResult {
            scene: scene.as_str().to_string(),
            windows: wins.len(),
            train_windows,
            cv: cv_acc,
            learned: learned_acc,
            learned_minus_cv,
            frame_ms_learned: TimeStats::of(&tl),
            frame_ms_cv: TimeStats::of(&tc),
            max_frame_pedestrians: counts.iter().copied().max().unwrap_or(0),
            crowded_frame_ms_learned: TimeStats::of(&crowded),
            young,
        });
    }
    pb.finish_and_clear();
    Ok(out)
}

fn scene_index(name: &str) -> Option<usize> {
    SCENES.iter().position(|s| s.as_str() == name)
}

fn pair(a: f64, b: f64) -> String {
    format!("{a:.2}/{b:.2}")
}

/// The CV and learned cells of a table row, the one that is lower on both ADE and FDE in bold
/// (neither when each wins one).
fn cv_and_learned(cv: (f64, f64), learned: (f64, f64)) -> (String, String) {
    let (c, l) = (pair(cv.0, cv.1), pair(learned.0, learned.1));
    if learned.0 < cv.0 && learned.1 < cv.1 {
        (c, format!("**{l}**"))
    } else if cv.0 < learned.0 && cv.1 < learned.1 {
        (format!("**{c}**"), l)
    } else {
        (c, l)
    }
}

/// The best spread factor of a forecaster as a table cell ([`spread_factor_label`], `—`
/// without windows).
fn spread_factor_cell(a: &Accuracy) -> String {
    if !a.best_spread.is_finite() {
        return "—".into();
    }
    spread_factor_label(a.best_spread, a.best_spread_at_edge)
}

/// A best spread factor ([`best_spread`]) in reports: `1.68`, or `≥ 2.83` / `≤ 0.50` when it is
/// at the grid's edge and the best may lie beyond.
pub fn spread_factor_label(factor: f64, at_edge: bool) -> String {
    let edge = match (at_edge, factor > 1.0) {
        (false, _) => "",
        (true, true) => "≥ ",
        (true, false) => "≤ ",
    };
    format!("{edge}{factor:.2}")
}

/// The energy score at the factor 1 and at the best factor, as a table cell.
fn spread_score_cell(a: &Accuracy) -> String {
    let best = SPREAD_GRID
        .iter()
        .position(|&g| g == a.best_spread)
        .and_then(|i| a.energy10_by_spread.get(i));
    match best {
        Some(b) => format!("{:.3} / {b:.3}", a.energy10),
        None => "—".into(),
    }
}

/// The Markdown report.
pub fn markdown(results: &[SceneResult], opts: &ForecastEvalOptions, machine: &str) -> String {
    let mut s = String::new();
    let split = match opts.split {
        Split::Test => "test (leave-one-scene-out)",
        Split::Val => "validation parts of the training sequences",
    };
    s.push_str(&format!(
        "# Forecast benchmark — ETH/UCY, 8 observed / 12 predicted frames (0.4 s), {split}\n\n"
    ));
    s.push_str(&format!(
        "Learned forecaster: {}.\nConstant velocity: last displacement / 0.4 s, Gaussian noise \
         fitted on the same train split (moving / slow / fresh regimes), coherent sample paths.\n\n",
        learned::describe_config(&opts.config)
    ));
    s.push_str(&format!(
        "## Best-of-{} ADE/FDE (m), 12 steps (4.8 s)\n\n",
        opts.best_of
    ));
    s.push_str("| scene | windows | CV (mean only) | CV | learned | Trajectron++ (published) | Trajectron++ (fixed, #53) | Social-GAN (published) |\n|---|---:|---|---|---|---|---|---|\n");
    let mut avg = [[0.0f64; 2]; 6];
    let mut n_pub = 0usize;
    for r in results {
        let idx = scene_index(&r.scene);
        let pubcell = |p: &Published| {
            idx.map(|i| pair(p.scores[i].0, p.scores[i].1))
                .unwrap_or_else(|| "n/a".into())
        };
        let (cv, learned) =
            cv_and_learned((r.cv.ade12, r.cv.fde12), (r.learned.ade12, r.learned.fde12));
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} |\n",
            r.scene,
            r.windows,
            pair(r.cv.mean_ade12, r.cv.mean_fde12),
            cv,
            learned,
            pubcell(&TRAJECTRON_PP),
            pubcell(&TRAJECTRON_PP_FIXED),
            pubcell(&SOCIAL_GAN),
        ));
        for (k, v) in [
            (r.cv.mean_ade12, r.cv.mean_fde12),
            (r.cv.ade12, r.cv.fde12),
            (r.learned.ade12, r.learned.fde12),
        ]
        .iter()
        .enumerate()
        {
            avg[k][0] += v.0;
            avg[k][1] += v.1;
        }
        if let Some(i) = idx {
            n_pub += 1;
            for (k, p) in [TRAJECTRON_PP, TRAJECTRON_PP_FIXED, SOCIAL_GAN]
                .iter()
                .enumerate()
            {
                avg[3 + k][0] += p.scores[i].0;
                avg[3 + k][1] += p.scores[i].1;
            }
        }
    }
    let n = results.len().max(1) as f64;
    let np = n_pub.max(1) as f64;
    let (cv, learned) = cv_and_learned(
        (avg[1][0] / n, avg[1][1] / n),
        (avg[2][0] / n, avg[2][1] / n),
    );
    s.push_str(&format!(
        "| **average** | | {} | {} | {} | {} | {} | {} |\n\n",
        pair(avg[0][0] / n, avg[0][1] / n),
        cv,
        learned,
        pair(avg[3][0] / np, avg[3][1] / np),
        pair(avg[4][0] / np, avg[4][1] / np),
        pair(avg[5][0] / np, avg[5][1] / np),
    ));
    s.push_str(
        "Published numbers: Trajectron++ — Salzmann et al., ECCV 2020 (arXiv:2001.03093), Table 1, \
         best-of-20; its preprocessing used future positions in the last observed acceleration, \
         and the rerun with the fix posted in StanfordASL/Trajectron-plus-plus issue #53 is the \
         'fixed' column. Social-GAN — Gupta et al., CVPR 2018 (arXiv:1803.10892), Table 1, \
         SGAN-20VP-20. 'CV (mean only)' is the mean of the CV samples, a single forecast. Bold: the lower of CV and learned on both ADE and FDE (neither when each wins one).\n\n",
    );
    s.push_str(&format!(
        "## Learned − CV on the same windows, best-of-{} (m), 12 steps\n\nMean difference ± standard error, clustered by pedestrian (a pedestrian's windows overlap, so they are not independent); negative: learned better. Two standard errors either way is a difference unlikely to be chance. The energy score (of the {}-sample forecasts' 10-step paths, Gneiting & Raftery 2007) is a proper score: unlike best-of-N, it does not reward spread for its own sake.\n\n| scene | windows | pedestrians | ADE, learned − CV | FDE, learned − CV | energy score (10 steps), learned − CV |\n|---|---:|---:|---:|---:|---:|\n",
        opts.best_of,
        opts.samples
    ));
    for r in results {
        let d = &r.learned_minus_cv;
        s.push_str(&format!(
            "| {} | {} | {} | {:+.4} ± {:.4} | {:+.4} ± {:.4} | {:+.4} ± {:.4} |\n",
            r.scene,
            r.windows,
            d.pedestrians,
            d.ade12.0,
            d.ade12.1,
            d.fde12.0,
            d.fde12.1,
            d.energy10.0,
            d.energy10.1
        ));
    }
    s.push('\n');
    s.push_str(&format!(
        "## The controller's horizon: best-of-{} ADE/FDE and energy score ({} samples) (m), 10 steps (4.0 s)\n\n| scene | CV | learned | CV energy score | learned energy score |\n|---|---|---|---:|---:|\n",
        opts.best_of, opts.samples
    ));
    for r in results {
        let (cv, learned) =
            cv_and_learned((r.cv.ade10, r.cv.fde10), (r.learned.ade10, r.learned.fde10));
        s.push_str(&format!(
            "| {} | {cv} | {learned} | {:.3} | {:.3} |\n",
            r.scene, r.cv.energy10, r.learned.energy10
        ));
    }
    s.push_str(&format!(
        "\n## Calibration ({} samples): fraction of truths inside the predicted ellipse\n\n\
         Gaussian reference with the covariance of {} samples: 1-σ {:.3}, 2-σ {:.3} (with the true covariance 0.393, 0.865). Sample mean and unbiased covariance per step.\n\n\
         | scene | forecaster | 1-σ @0.4 s | 1-σ @2.0 s | 1-σ @4.0 s | 2-σ @0.4 s | 2-σ @2.0 s | 2-σ @4.0 s | spread √(mean tr Σ̂) @2.0 s / @4.0 s (m) |\n|---|---|---:|---:|---:|---:|---:|---:|---|\n",
        opts.samples,
        opts.samples,
        gaussian_coverage(1.0, opts.samples as f64),
        gaussian_coverage(2.0, opts.samples as f64),
    ));
    for r in results {
        for (name, a) in [("CV", &r.cv), ("learned", &r.learned)] {
            let g = |v: &Vec<f64>, h: usize| v.get(h).copied().unwrap_or(f64::NAN);
            s.push_str(&format!(
                "| {} | {} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.2} / {:.2} |\n",
                r.scene,
                name,
                g(&a.inside_1sigma, 0),
                g(&a.inside_1sigma, 4),
                g(&a.inside_1sigma, 9),
                g(&a.inside_2sigma, 0),
                g(&a.inside_2sigma, 4),
                g(&a.inside_2sigma, 9),
                g(&a.spread, 4),
                g(&a.spread, 9),
            ));
        }
    }
    s.push_str(&format!(
        "\n## Spread by the proper score ({} samples, 10 steps)\n\n\
         The factor on each forecast's spread (about its per-step mean, as `drcc eval --spread-scale S` applies it) with the lowest mean energy score, over the factors {:.2} … {:.2} in steps of 2^(1/4): above 1 the forecast is too narrow for its errors, below 1 too wide. The paper's bound is linear in Σ, so a factor S at level ε gives the controller the constraints of the unscaled forecast at ε/S². ≥ or ≤: the best factor is at the grid's edge and may lie beyond it.\n\n\
         | scene | CV best factor | CV energy score at 1 / at best | learned best factor | learned energy score at 1 / at best |\n|---|---:|---|---:|---|\n",
        opts.samples,
        SPREAD_GRID[0],
        SPREAD_GRID[SPREAD_GRID.len() - 1],
    ));
    for r in results {
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} |\n",
            r.scene,
            spread_factor_cell(&r.cv),
            spread_score_cell(&r.cv),
            spread_factor_cell(&r.learned),
            spread_score_cell(&r.learned),
        ));
    }
    s.push_str(
        "\n## Pedestrians just seen (the closed loop's new arrivals), pooled over scenes\n\n\
         | observations | windows | CV best-of-N ADE/FDE | learned best-of-N ADE/FDE | CV 2-σ @4.0 s | learned 2-σ @4.0 s | CV spread @4.0 s (m) | learned spread @4.0 s (m) | CV energy score | learned energy score |\n|---:|---:|---|---|---:|---:|---:|---:|---:|---:|\n",
    );
    for len in 1..OBSERVED {
        let rows: Vec<&YoungResult> = results
            .iter()
            .flat_map(|r| r.young.iter().filter(move |y| y.observations == len))
            .collect();
        let n: usize = rows.iter().map(|y| y.windows).sum();
        if n == 0 {
            continue;
        }
        let avg = |f: &dyn Fn(&YoungResult) -> f64| {
            rows.iter().map(|y| f(y) * y.windows as f64).sum::<f64>() / n as f64
        };
        s.push_str(&format!(
            "| {len} | {n} | {} | {} | {:.3} | {:.3} | {:.2} | {:.2} | {:.3} | {:.3} |\n",
            pair(avg(&|y| y.cv.ade12), avg(&|y| y.cv.fde12)),
            pair(avg(&|y| y.learned.ade12), avg(&|y| y.learned.fde12)),
            avg(&|y| y.cv.inside_2sigma[9]),
            avg(&|y| y.learned.inside_2sigma[9]),
            avg(&|y| y.cv.spread[9]),
            avg(&|y| y.learned.spread[9]),
            avg(&|y| y.cv.energy10),
            avg(&|y| y.learned.energy10),
        ));
    }
    s.push_str(&format!(
        "\n## Time to forecast every pedestrian of a frame ({} samples × 10 steps, one thread, median of 3 repetitions, {machine})\n\n\
         | scene | frames | max pedestrians | learned median / p99 / max (ms) | learned, frames ≥ 20 pedestrians: median / max (ms) | CV median / p99 (ms) |\n|---|---:|---:|---|---|---|\n",
        opts.samples,
    ));
    for r in results {
        let t = &r.frame_ms_learned;
        let c = &r.crowded_frame_ms_learned;
        s.push_str(&format!(
            "| {} | {} | {} | {:.3} / {:.3} / {:.3} | {} | {:.3} / {:.3} |\n",
            r.scene,
            t.n,
            r.max_frame_pedestrians,
            t.median,
            t.p99,
            t.max,
            if c.n > 0 {
                format!("{:.3} / {:.3} ({} frames)", c.median, c.max, c.n)
            } else {
                "—".into()
            },
            r.frame_ms_cv.median,
            r.frame_ms_cv.p99,
        ));
    }
    s
}

/// The calibration figure lines: the mean over scenes (each scene weighted equally, like the
/// benchmark's average).
pub fn coverage_lines(results: &[SceneResult]) -> Vec<crate::plot::CoverageLine> {
    let n = results.len().max(1) as f64;
    let pooled = |f: &dyn Fn(&SceneResult) -> &Vec<f64>| -> Vec<(f64, f64)> {
        (0..PREDICTED)
            .map(|h| {
                let v: f64 = results
                    .iter()
                    .map(|r| f(r).get(h).copied().unwrap_or(0.0))
                    .sum();
                (0.4 * (h + 1) as f64, v / n)
            })
            .collect()
    };
    vec![
        crate::plot::CoverageLine {
            label: "learned, 1-σ".into(),
            points: pooled(&|r| &r.learned.inside_1sigma),
            dashed: false,
            colour: 0,
        },
        crate::plot::CoverageLine {
            label: "learned, 2-σ".into(),
            points: pooled(&|r| &r.learned.inside_2sigma),
            dashed: true,
            colour: 0,
        },
        crate::plot::CoverageLine {
            label: "constant velocity, 1-σ".into(),
            points: pooled(&|r| &r.cv.inside_1sigma),
            dashed: false,
            colour: 1,
        },
        crate::plot::CoverageLine {
            label: "constant velocity, 2-σ".into(),
            points: pooled(&|r| &r.cv.inside_2sigma),
            dashed: true,
            colour: 1,
        },
    ]
}

/// The lines of the spread figure ([`crate::plot::spread_score_svg`]): one panel per
/// forecaster (CV, learned), one line per scene, each `(factor, energy score at the factor /
/// at 1)` over [`SPREAD_GRID`].
pub fn spread_panels(results: &[SceneResult]) -> Vec<(String, Vec<crate::plot::CoverageLine>)> {
    let lines = |pick: fn(&SceneResult) -> &Accuracy| -> Vec<crate::plot::CoverageLine> {
        results
            .iter()
            .enumerate()
            .map(|(i, r)| {
                let a = pick(r);
                crate::plot::CoverageLine {
                    label: format!("{} (best {})", r.scene, spread_factor_cell(a)),
                    points: SPREAD_GRID
                        .iter()
                        .zip(&a.energy10_by_spread)
                        .map(|(&g, &e)| (g, e / a.energy10))
                        .collect(),
                    dashed: false,
                    colour: i,
                }
            })
            .collect()
    };
    vec![
        ("constant velocity".into(), lines(|r| &r.cv)),
        ("learned".into(), lines(|r| &r.learned)),
    ]
}

/// The forecast file of `drcc export-forecasts` (the `file:` forecaster's format,
/// `crate::predict::FileForecasts`): every pedestrian present at each 0.4 s row
/// `start … start + rows` of the scene's test file, with its history as the closed loop sees it
/// (up to 8 positions while present), `spec.samples` × `spec.steps` positions. Deterministic:
/// the sample stream of (row, pedestrian) is seeded by both.
pub fn export_forecasts(
    scene: &crate::eval::LoadedScene,
    predictor: &dyn Predictor,
    spec: &ForecastSpec,
    rows: i64,
) -> Result<String, String> {
    use std::fmt::Write as _;
    let crowd = &scene.crowd;
    let mut out = String::from("timestep,ped_id,sample,step,x,y\n");
    for r in 0..=rows {
        let t = r as f64 * spec.dt;
        let timestep = crowd.start + r;
        let present = crowd.present(t);
        let states = crowd.states(&present, t, spec.dt);
        for &(id, p) in &present {
            let history = crowd.history(id, p, t, spec.dt, crate::sim::HISTORY);
            let neighbours = crate::predict::neighbours_of(&states, id);
            let q = Query {
                id,
                time: t,
                grid: crowd.grid(t),
                history: &history,
                neighbours: &neighbours,
            };
            let seed = combine(combine(hash_str("export"), timestep as u64), u64::from(id));
            let mut rng = Pcg64Mcg::seed_from_u64(seed);
            let samples = predictor
                .predict(&q, spec, &mut rng)
                .map_err(|e| format!("row {timestep}, pedestrian {id}: {}", e.0))?;
            for (m, s) in samples.iter().enumerate() {
                for (h, x) in s.iter().enumerate() {
                    // `{:?}` prints the shortest text that reads back to the same f64.
                    let _ = writeln!(out, "{timestep},{id},{m},{},{:?},{:?}", h + 1, x[0], x[1]);
                }
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::{clustered_mean_se, cv_and_learned};

    #[test]
    fn the_clustered_standard_error_matches_hand_computation() {
        // Two pedestrians with two windows each: mean 4, cluster sums of deviations −5 and +5,
        // Var = 2/(2 − 1) · 50 / 4² = 6.25, SE = 2.5; the order of the windows does not matter.
        let (m, se, k) = clustered_mean_se(&[1.0, 2.0, 3.0, 10.0], &[0, 0, 1, 1]);
        assert_eq!((m, se, k), (4.0, 2.5, 2));
        let (m, se, k) = clustered_mean_se(&[1.0, 3.0, 2.0, 10.0], &[7, 9, 7, 9]);
        assert_eq!((m, se, k), (4.0, 2.5, 2));
        // One window per pedestrian: the usual s/√n, with s the (n − 1) sample deviation.
        let v = [0.3, -1.2, 2.5, 0.7, 0.1];
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        let s2 = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
        let (m, se, k) = clustered_mean_se(&v, &[0, 1, 2, 3, 4]);
        assert!((m - mean).abs() < 1e-15 && (se - (s2 / n).sqrt()).abs() < 1e-15 && k == 5);
        // A single pedestrian gives no error estimate; no window, no mean.
        assert!(clustered_mean_se(&v, &[3; 5]).1.is_nan());
        assert!(clustered_mean_se(&[], &[]).0.is_nan());
    }

    #[test]
    fn bold_marks_the_forecaster_lower_on_both_ade_and_fde() {
        // Univ on the test split: CV 0.2726/0.5183, learned 0.2828/0.5283 — CV is the better.
        assert_eq!(
            cv_and_learned((0.2726, 0.5183), (0.2828, 0.5283)),
            ("**0.27/0.52**".to_string(), "0.28/0.53".to_string())
        );
        assert_eq!(
            cv_and_learned((0.6118, 1.1571), (0.5418, 0.8799)),
            ("0.61/1.16".to_string(), "**0.54/0.88**".to_string())
        );
        // Each wins one: neither is bold.
        assert_eq!(
            cv_and_learned((0.22, 0.40), (0.21, 0.41)),
            ("0.22/0.40".to_string(), "0.21/0.41".to_string())
        );
    }
}
