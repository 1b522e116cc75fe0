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
//!   but only 0.368 and 0.827 with the covariance of 30 samples ([`crate::scoring::gaussian_coverage`]);
//! - time to forecast every pedestrian of a frame (`M` = 30, 10 steps), one thread, the
//!   median of three repetitions per frame.
//!
//! `--split val` evaluates on the `_val` parts of the training sequences instead (never the
//! test scene), which is where the learned forecaster's defaults were chosen.
//!
//! Running the benchmark is this module, the neural forecaster's part of it [`neural`]; its
//! Markdown report and figure data are [`report`].
//! Evaluation layer: imports the forecasters, the scoring rules and the statistics.

pub mod neural;
pub mod report;

pub use neural::NeuralResult;

use std::time::Instant;

use rand_core::SeedableRng;
use rand_pcg::Pcg64Mcg;
use rayon::prelude::*;
use serde::Serialize;

use crate::data::{self, DataDir, DataError, SceneName, Track};
use crate::learned::{self, Config, FrameStates, Learned, LearnedError, Model};
use crate::output::progress_bar;
use crate::predict::{
    ConstantVelocity, CvNoise, ForecastSpec, HISTORY, PredictError, Predictor, Query,
};
use crate::scene::load_tracks;
use crate::scoring::{
    SPREAD_GRID, SPREAD_UNSCALED, StepSums, best_of, best_spread, energy_scores_by_spread,
    sample_mean_cov,
};
use crate::seeds::{combine, hash_str};
use crate::stats::{TimeStats, clustered_mean_se};

/// Why the benchmark could not run.
#[derive(Debug, thiserror::Error)]
pub enum ForecastEvalError {
    /// A split file could not be read.
    #[error(transparent)]
    Data(#[from] DataError),
    /// The learned forecaster could not be fitted.
    #[error(transparent)]
    Learned(#[from] LearnedError),
    /// A forecast failed.
    #[error(transparent)]
    Predict(#[from] PredictError),
    /// A forecaster returned fewer steps than the benchmark scores.
    #[error("{forecaster}: short forecast")]
    ShortForecast {
        /// The forecaster's name.
        forecaster: String,
    },
    /// A neural model file could not be read.
    #[error(transparent)]
    NeuralModel(#[from] crate::neural::ModelFileError),
    /// A neural model trained on the recording it would be tested on.
    #[error(
        "{path}: trained on {sources}, from the {scene} recording it would be tested on; \
         train one without it: drcc fit-forecaster --kind neural --scene {scene}"
    )]
    NeuralSeen {
        /// The model file.
        path: String,
        /// Its training files from the scene.
        sources: String,
        /// The scene.
        scene: SceneName,
    },
    /// A scene without a single test window.
    #[error("{scene}: no test window")]
    NoWindow {
        /// The scene.
        scene: SceneName,
    },
}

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
    /// The neural forecaster's model files (`{scene}` replaced by the scene), or `None` to
    /// leave it out.
    pub neural: Option<String>,
    /// Factors on the neural forecaster's spread `(tracked, first sightings)`
    /// ([`crate::predict::SpreadScaled`], eq. S1; `(1, 1)`: as forecast), as `drcc eval
    /// --spread-scale` applies them in the closed loop.
    pub neural_spread: (f64, f64),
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
            neural: None,
            neural_spread: (1.0, 1.0),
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
        if p.len() < HISTORY + PREDICTED {
            continue;
        }
        for i in (HISTORY - 1)..(p.len() - PREDICTED) {
            out.push(Window {
                track,
                history: (0..HISTORY).map(|j| p[i - j]).collect(),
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
    /// Mean energy score of the calibration forecasts' 10-step paths (m, [`crate::scoring::energy_score`]):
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
    /// definition as the closed loop's [`crate::scoring::StepSums`], whose sums these come from.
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
    /// The neural forecaster, when evaluated.
    pub neural: Option<NeuralResult>,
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
    cal: StepSums,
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

fn score(
    pr: &dyn Predictor,
    wins: &[Window],
    scene_seed: u64,
    opts: &ForecastEvalOptions,
) -> Result<Accuracy, ForecastEvalError> {
    score_windows(pr, wins, scene_seed, opts).map(|(a, _)| a)
}

/// [`score`], with each window's best-of-N `[ADE, FDE]` over 12 steps and energy score over
/// 10 ([`crate::scoring::energy_score`]), in window order.
fn score_windows(
    pr: &dyn Predictor,
    wins: &[Window],
    scene_seed: u64,
    opts: &ForecastEvalOptions,
) -> Result<(Accuracy, Vec<[f64; 3]>), ForecastEvalError> {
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
        .map(|(i, w)| -> Result<Acc, ForecastEvalError> {
            let mut rng = Pcg64Mcg::seed_from_u64(combine(scene_seed, i as u64));
            let q = Query::untimed(i as u32, &w.history, &w.neighbours);
            let s = pr.predict(&q, &best_spec, &mut rng)?;
            if s.is_empty() || s.iter().any(|x| x.len() < PREDICTED) {
                return Err(ForecastEvalError::ShortForecast {
                    forecaster: pr.name(),
                });
            }
            let (ade12, fde12) = best_of(&s, &w.future, PREDICTED);
            let (ade10, fde10) = best_of(&s, &w.future, CONTROL_STEPS);
            let c = pr.predict(&q, &cal_spec, &mut rng)?;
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
        .collect::<Result<Vec<Acc>, ForecastEvalError>>()?;
    let each = accs
        .iter()
        .map(|a| [a.ade12, a.fde12, a.energy_by_spread[SPREAD_UNSCALED]])
        .collect();
    // Summed in window order, so the report is bit-identical whatever the thread count.
    let acc = accs.into_iter().fold(Acc::default(), Acc::merge);
    Ok((acc.finish(), each))
}

/// Learned minus CV on the same windows: best-of-N ADE and FDE (12 steps) and the energy score
/// (10 steps), each `(mean, SE)` with the SE clustered by pedestrian ([`clustered_mean_se`]: a pedestrian's windows overlap).
#[derive(Clone, Debug, Serialize)]
pub struct PairedDiff {
    /// ADE, learned − CV (m): mean and standard error.
    pub ade12: (f64, f64),
    /// FDE, learned − CV (m).
    pub fde12: (f64, f64),
    /// Energy score over the controller's 10 steps, learned − CV (m, [`crate::scoring::energy_score`]).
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

/// [`frame_times`] of every recording of `test`, one after the other: the times (ms) and each
/// frame's pedestrians.
fn test_frame_times(
    pr: &dyn Predictor,
    test: &[(String, Vec<Track>)],
    samples: usize,
) -> Result<(Vec<f64>, Vec<usize>), ForecastEvalError> {
    let (mut times, mut counts) = (Vec::new(), Vec::new());
    for (_, t) in test {
        let (a, c) = frame_times(pr, t, samples)?;
        times.extend(a);
        counts.extend(c);
    }
    Ok((times, counts))
}

/// The times of the frames whose pedestrian count `keep` accepts.
fn frames_where(times: &[f64], counts: &[usize], keep: impl Fn(usize) -> bool) -> Vec<f64> {
    times
        .iter()
        .zip(counts)
        .filter(|(_, c)| keep(**c))
        .map(|(t, _)| *t)
        .collect()
}

/// Frame timings (ms): every frame of `tracks`, all pedestrians present with their history
/// (up to 8 positions), `samples` × 10 steps, one thread.
fn frame_times(
    pr: &dyn Predictor,
    tracks: &[Track],
    samples: usize,
) -> Result<(Vec<f64>, Vec<usize>), ForecastEvalError> {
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
            histories.push((0..=i.min(HISTORY - 1)).map(|j| tr.points[i - j]).collect());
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
                let q = Query::untimed(id as u32, h, &neighbours);
                let s = pr.predict(&q, &spec, &mut rng)?;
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

/// Runs the benchmark.
pub fn run(
    data: &DataDir,
    opts: &ForecastEvalOptions,
) -> Result<Vec<SceneResult>, ForecastEvalError> {
    let mut out = Vec::new();
    let pb = progress_bar(opts.progress, opts.scenes.len() as u64 * 4, "{msg}");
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
                    let rec = data::load_trajectron(&data.all_data(seq))?;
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
            return Err(ForecastEvalError::NoWindow { scene });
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
        for len in 1..HISTORY {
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
        let (tl, counts) = test_frame_times(&learned, &test, opts.samples)?;
        let tc = test_frame_times(&cv, &test, opts.samples)?.0;
        let crowded = frames_where(&tl, &counts, |c| c >= 20);
        let neural = match &opts.neural {
            None => None,
            Some(pattern) => {
                pb.set_message(format!(
                    "{}: {} windows, neural",
                    scene.as_str(),
                    wins.len()
                ));
                Some(neural::evaluate(
                    pattern,
                    scene,
                    opts,
                    &wins,
                    seed,
                    (&learned_each, &cv_each),
                    &test,
                    &test_states,
                )?)
            }
        };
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
            neural,
        });
    }
    pb.finish_and_clear();
    Ok(out)
}
