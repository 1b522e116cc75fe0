//! A learned, multimodal pedestrian forecaster: non-parametric motion retrieval.
//!
//! # Method
//! Fitting stores every training situation ("window") of the train split, in an order shuffled
//! by a seed: a pedestrian's
//! observed past (up to [`HISTORY`] positions, 0.4 s apart) and its recorded future
//! ([`HORIZON`] positions), both expressed in the pedestrian's own frame at the forecast time —
//! origin at the current position `p₀`, x axis along the last displacement `p₀ − p₋₁` (eq. F1):
//!
//! ```text
//! u = (p₀ − p₋₁)/|p₀ − p₋₁|,  u⊥ = (−u_y, u_x),   local(q) = (u·(q − p₀), u⊥·(q − p₀))
//! ```
//!
//! (for a pedestrian standing still, `u` comes from the longest displacement of the history,
//! or is the world x axis). Each window is stored twice, once mirrored (`y → −y`), so left and
//! right turns are equally likely a priori.
//!
//! A forecast for a query with `L` observed positions finds the `k` windows whose first `L`
//! positions are nearest in the weighted, shape-normalised feature (eqs. F2, F2')
//!
//! ```text
//! f = ( (j^−γ · local(p₋ⱼ) / max(s·Δt, 4 cm))_{j ∈ {1, 2, 4, 7}, j < L},  w_s · s ),
//! d² = |f_q − f_w|²
//! ```
//!
//! (`s = |p₀ − p₋₁|/Δt` the current speed, `w_s` = [`Config::speed_weight`]; without
//! [`Config::normalize`] the divisor is 1) with an exact k-d tree (one per history length,
//! [`crate::kdtree`]; equally near windows are taken in the shuffled order), weights them with a Gaussian
//! kernel `wᵢ ∝ exp(−dᵢ²/(2h²))`, `h` = [`Config::bandwidth`] × the median neighbour distance
//! (floored at 1 cm), and draws the `M` samples by systematic resampling of the weights (each
//! neighbour `i` appears `⌊M wᵢ⌋` or `⌈M wᵢ⌉` times). A sample is the neighbour's future scaled
//! by the speed ratio (eq. F3)
//!
//! ```text
//! r = clamp(s_query / s_window, 1/2, 2)   (both faster than 0.1 m/s, else r = 1)
//! ```
//!
//! ([`Config::speed_correct`]) plus isotropic Gaussian jitter `jitter · h · z` metres at step
//! `h` with one `z ~ N(0, I)` per sample (a kernel density estimate over whole paths rather than
//! a resampling of a finite set), mapped back to the world frame. Shape features and the speed
//! ratio make the retrieval transfer between scenes whose pedestrians walk at different speeds
//! (ETH's recording runs 5/3 too fast on the 0.4 s grid, `shared/data/eth-ucy/README.md`).
//! A query with a longer history than any training window is compared on the longest history
//! the model holds. A pedestrian seen once (`L = 1`) has no heading: its samples are futures of
//! random windows,
//! each rotated by a uniform random angle.
//!
//! Multimodality comes from the data: the neighbours of a pedestrian approaching a junction
//! include those who turned either way.
//!
//! # Neighbours (eq. F5)
//! With [`Config::social_weight`] `w_n > 0` the feature also holds the nearest other pedestrian
//! within 4 m ([`social_feature`]), in the query's frame: its position / 2 m and its velocity
//! relative to the query's, divided by the query's speed (floored at 0.3 m/s),
//!
//! ```text
//! f ← ( f,  w_n · ( local(p_n)/2 m,  (u·Δv, u⊥·Δv)/max(s, 0.3 m/s) ) )                  (F5)
//! ```
//!
//! (with no one in range, `(2, 0, 0, 0)`: someone 4 m ahead walking alongside). A window is
//! then a situation, not only a path: a walker closing on someone ahead retrieves the futures
//! of walkers who were closing on someone ahead. Fitting computes the feature of every window
//! from the others present in the same recording at that row (the velocity from the previous
//! row), and queries take it from [`crate::predict::Query::neighbours`]. The mirrored copy
//! mirrors it too. On the validation split `w_n` = 0.5 and 1 tie (average best-of-20
//! ADE/FDE 0.2219/0.3997 and 0.2217/0.4003, energy score 0.9929 and 0.9925 m, against
//! 0.2255/0.4052 and 1.0067 without neighbours; 0.25: 0.2228/0.4000, 0.9988; 2: 0.2232/0.4017,
//! 0.9955), and 0.5 searches faster (ETH's frames of 27 pedestrians at most 5.3 against 6.6 ms,
//! measured before the k-d tree's box pruning), so 0.5 is the default. `w_n = 0` is the forecaster without neighbours.
//!
//! # Defensive mixture (eqs. F4, F4')
//! Fitting also fits the calibrated constant-velocity noise ([`crate::predict::CvNoise::fit`], the `cv`
//! forecaster's model) on the same tracks, and a forecast of `M` samples is the mixture
//!
//! ```text
//! n_cv = round(ρ·M) if s_query ≤ s₉₅, else 0                                  (F4')
//! n_cv samples from constant velocity + (M − n_cv) retrieval samples,          (F4)
//! ```
//!
//! `ρ` = [`Config::cv_weight`] (default 0.35), `s_query` the query's current speed and `s₉₅`
//! the [`CV_SPEED_QUANTILE`] quantile of the training windows' speeds
//! ([`Learned::cv_max_speed`]). Retrieval draws only futures that happened in the training
//! scenes; the constant-velocity component keeps mass on "keeps walking, with the training
//! scenes' error spread" when a test scene's crowd behaves unlike any of them. That spread is
//! calibrated on the training walkers, so the component serves only queries within their
//! speeds (F4'): a pedestrian faster than 95 % of them (ETH's walkers under its compressed
//! clock) is forecast by retrieval alone, whose futures are scaled to the query's speed (F3).
//! On the validation parts of the training sequences every `ρ` in 0.2 … 0.5 gives a lower
//! best-of-20 ADE than either component alone, and the speed limit at the 0.9 or 0.95 quantile
//! lowers the average FDE further (0.4050 and 0.4052 against 0.4075 without it and 0.4097 for
//! retrieval alone; ADE 0.2257 / 0.2255 / 0.2257 / 0.2290). Without the limit the mixture lowers
//! DRCC-MPC's closed-loop success on ETH (docs/forecasters.md).
//!
//! # Model file (`.dfm`, little-endian)
//! ```text
//! magic      8 bytes  "DRCCFCM1"
//! version    u32      3 (version 1 files, without ρ and the CV block, load with ρ = 0;
//!                     versions 1 and 2, without w_n and the neighbour block, with w_n = 0)
//! k          u32      neighbours per query (1 … 4096)
//! history    u32      8        horizon  u32  12
//! flags      u32      bit 0: windows include mirrored copies; bit 1: speed ratio (F3);
//!                     bit 2: shape-normalised features (F2'); bit 3: the CV block is present;
//!                     bit 4: the neighbour block is present
//! gamma      f32      feature weight exponent γ      jitter f32   bandwidth f32
//! speed_w    f32      speed feature weight (per m/s)  dt f32 (0.4 s)
//! cv_weight  f32      ρ of eq. F4, 0 … 1 (version ≥ 2; > 0 needs the CV block)
//! social_w   f32      w_n of eq. F5, 0 … 100 (version 3; > 0 needs the neighbour block)
//! sources    u32 count, then per source: u32 byte length + UTF-8 name (≤ 4096 bytes)
//! windows    u32 n (≤ 20 000 000)
//! hist_len   n × u8            (1 … history)
//! past       n × (history−1) × 2 × f32   local positions p₋₁ … p₋₇ (0 where absent)
//! future     n × horizon × 2 × f32       local positions p₁ … p₁₂
//! speed      n × f32           |p₀ − p₋₁|/dt (0 when hist_len = 1)
//! neighbour  (flag bit 4) n × 4 × f32   the unweighted F5 feature of each window
//! CV block   (flag bit 3) threshold f64 (m/s); steps u32 (= horizon); then moving, slow and
//!            fresh, each steps × [xx, xy, yy] f64 (m²); counts 3 × u64   (see `CvNoise`)
//! checksum   u64      FNV-1a of every byte before it
//! ```
//! Loading checks the magic, version, every bound, that every number is finite, that the CV
//! covariances are positive semi-definite and the checksum, and names the file and the problem
//! otherwise.
//!
//! # Files
//! [`features`] computes the pedestrian frame and the feature vectors (eqs. F1–F3, F5),
//! [`model`] fits the windows and reads and writes the model file; this module holds the
//! hyperparameters and the forecaster that searches the windows.

pub mod features;
pub mod model;

use std::path::PathBuf;

use drcc_core::rng::{Normal, uniform};
use rand_core::Rng;
use rand_pcg::Pcg64Mcg;

use crate::kdtree::{KdTree, Neighbour};
use crate::predict::{
    ConstantVelocity, ForecastSpec, HISTORY, PredictError, Predictor, Query, Samples,
};

pub use features::{
    FrameStates, LAGS, NORM_FLOOR, RATIO_MIN_SPEED, SOCIAL, SOCIAL_POSITION_SCALE, SOCIAL_RADIUS,
    SOCIAL_SPEED_FLOOR, feature_scale, frame_states, heading, neighbours_at, social_feature,
    speed_ratio, velocity_of,
};
use features::{lags_for, speed_of, to_local, to_world};
pub use model::{Model, ModelError, speed_quantile};

/// Future positions a window holds: 12 (4.8 s), the benchmark's horizon.
pub const HORIZON: usize = 12;
/// Step of the stored windows (s).
pub const DT: f64 = 0.4;
/// Below this displacement per step (m) a pedestrian has no heading of its own.
const STILL: f64 = 1e-3;
/// Largest window count a model file may hold.
pub const MAX_WINDOWS: usize = 20_000_000;
/// Largest `k`.
pub const MAX_K: usize = 4096;
/// Eq. F4': the constant-velocity component serves queries no faster than this quantile of
/// the training windows' speeds (chosen on the validation split, module docs).
pub const CV_SPEED_QUANTILE: f64 = 0.95;

const PAST: usize = HISTORY - 1;

/// Hyperparameters of the forecaster.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Config {
    /// Neighbours per query `k`.
    pub k: usize,
    /// Feature weight exponent `γ` of eq. F2.
    pub gamma: f32,
    /// Jitter (m per step of horizon).
    pub jitter: f32,
    /// Kernel bandwidth as a multiple of the median neighbour distance.
    pub bandwidth: f32,
    /// Weight of the current speed as a feature (per m/s; eq. F2).
    pub speed_weight: f32,
    /// Scale each neighbour's future by the speed ratio of eq. F3.
    pub speed_correct: bool,
    /// Compare histories by shape: features divided by the displacement per step (eq. F2').
    pub normalize: bool,
    /// Store mirrored copies of the windows.
    pub mirror: bool,
    /// Share `ρ` of the samples drawn from the constant-velocity component (eq. F4).
    pub cv_weight: f32,
    /// Weight `w_n` of the nearest neighbour's features (eq. F5; 0: neighbours ignored).
    pub social_weight: f32,
}

impl Default for Config {
    /// The defaults, chosen on the validation parts of the training sequences
    /// (`drcc forecast-eval --split val`; docs/forecasters.md).
    fn default() -> Self {
        Self {
            k: 64,
            gamma: 0.5,
            jitter: 0.01,
            bandwidth: 2.0,
            speed_weight: 1.0,
            speed_correct: true,
            normalize: true,
            mirror: true,
            cv_weight: 0.35,
            social_weight: 0.5,
        }
    }
}

impl Config {
    /// Checks the bounds.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |field, value: &dyn std::fmt::Display, allowed| {
            Err(ConfigError {
                field,
                value: value.to_string(),
                allowed,
            })
        };
        if self.k == 0 || self.k > MAX_K {
            return bad("k", &self.k, "1..=4096");
        }
        let within = |v: f32, lo: f32, hi: f32| v.is_finite() && (lo..=hi).contains(&v);
        if !within(self.gamma, 0.0, 4.0) {
            return bad("gamma", &self.gamma, "0..=4");
        }
        if !within(self.jitter, 0.0, 1.0) {
            return bad("jitter", &self.jitter, "0..=1 m");
        }
        if !within(self.speed_weight, 0.0, 100.0) {
            return bad("speed weight", &self.speed_weight, "0..=100");
        }
        if !within(self.cv_weight, 0.0, 1.0) {
            return bad("cv weight", &self.cv_weight, "0..=1");
        }
        if !within(self.social_weight, 0.0, 100.0) {
            return bad("social weight", &self.social_weight, "0..=100");
        }
        if !within(self.bandwidth, 0.01, 1000.0) {
            return bad("bandwidth", &self.bandwidth, "0.01..=1000");
        }
        Ok(())
    }
}

const _: () = assert!(MAX_K == 4096, "ConfigError's range for k names 4096");

/// A hyperparameter outside its bounds ([`Config::validate`]).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{field} = {value} outside {allowed}")]
pub struct ConfigError {
    /// The hyperparameter.
    pub field: &'static str,
    /// Its value, as given.
    pub value: String,
    /// The values allowed.
    pub allowed: &'static str,
}

/// Why a model cannot be fitted or searched.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum LearnedError {
    /// A hyperparameter is out of bounds.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// No track of the training files is long enough for a window.
    #[error("no training window: every track is shorter than {} rows", HORIZON + 1)]
    NoWindow,
    /// More windows than a model may hold.
    #[error("{windows} windows exceed the limit {MAX_WINDOWS}")]
    TooManyWindows {
        /// Windows found.
        windows: usize,
    },
    /// A search tree could not be built.
    #[error(transparent)]
    Tree(#[from] crate::kdtree::KdTreeError),
}

/// The forecaster: a [`Model`] with one k-d tree per history length.
#[derive(Clone, Debug)]
pub struct Learned {
    model: Model,
    /// `trees[L − 2]` over the windows with at least `L` observed positions, `L = 2 … 8`.
    trees: Vec<(KdTree, Vec<u32>)>,
    weights: [f32; PAST],
    normal: Normal,
    cv: Option<ConstantVelocity>,
    cv_max_speed: f64,
    label: String,
}

impl Learned {
    /// Builds the search trees of a model.
    pub fn new(model: Model, label: impl Into<String>) -> Result<Self, LearnedError> {
        model.config.validate()?;
        let mut weights = [0f32; PAST];
        for (j, w) in weights.iter_mut().enumerate() {
            *w = ((j + 1) as f32).powf(-model.config.gamma);
        }
        let social = model.uses_neighbours();
        let ws = model.config.social_weight;
        let mut trees = Vec::with_capacity(PAST);
        for len in 2..=HISTORY {
            let lags = lags_for(len);
            let dim = 2 * lags.len() + 1 + if social { SOCIAL } else { 0 };
            let members: Vec<u32> = (0..model.windows() as u32)
                .filter(|&i| model.hist_len[i as usize] as usize >= len)
                .collect();
            let mut pts = Vec::with_capacity(members.len() * dim);
            for &i in &members {
                let row = &model.past[i as usize * PAST * 2..][..2 * PAST];
                let norm = feature_scale(&model.config, f64::from(model.speed[i as usize]));
                for &j in lags {
                    let w = weights[j - 1] * norm;
                    pts.extend([row[2 * (j - 1)] * w, row[2 * (j - 1) + 1] * w]);
                }
                pts.push(model.speed[i as usize] * model.config.speed_weight);
                if social {
                    pts.extend(
                        model.social[i as usize * SOCIAL..][..SOCIAL]
                            .iter()
                            .map(|x| x * ws),
                    );
                }
            }
            trees.push((KdTree::build(&pts, dim)?, members));
        }
        let cv = model.cv.clone().map(ConstantVelocity::coherent);
        let cv_max_speed = speed_quantile(&model, CV_SPEED_QUANTILE);
        Ok(Self {
            model,
            trees,
            weights,
            normal: Normal::new(),
            cv,
            cv_max_speed,
            label: label.into(),
        })
    }

    /// The model.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// `s₉₅` of eq. F4' (m/s): the fastest query the constant-velocity component serves.
    pub fn cv_max_speed(&self) -> f64 {
        self.cv_max_speed
    }

    /// `samples` forecasts of [`HORIZON`] steps in the world frame for `history` (newest first,
    /// non-empty).
    fn world_samples(
        &self,
        history: &[[f64; 2]],
        neighbours: &[[f64; 4]],
        samples: usize,
        rng: &mut Pcg64Mcg,
        scratch: &mut Vec<Neighbour>,
    ) -> Vec<[[f64; 2]; HORIZON]> {
        let cfg = &self.model.config;
        // The longest history length, up to the query's, that some training window has (a
        // model fitted on short tracks may have none of 8).
        let mut len = history.len().min(HISTORY);
        while len >= 2 && self.trees[len - 2].1.is_empty() {
            len -= 1;
        }
        let mut out = Vec::with_capacity(samples);
        if len < 2 {
            // No heading: random windows, each turned by a uniform random angle.
            let n = self.model.windows() as u64;
            let p0 = history[0];
            for _ in 0..samples {
                let i = (rng.next_u64() % n) as usize;
                let a = uniform(rng) * std::f64::consts::TAU;
                let (s, c) = a.sin_cos();
                let mut f = [[0.0; 2]; HORIZON];
                for (h, p) in f.iter_mut().enumerate() {
                    let l = self.future(i, h);
                    *p = [p0[0] + c * l[0] - s * l[1], p0[1] + s * l[0] + c * l[1]];
                }
                out.push(f);
            }
            return out;
        }
        let u = heading(&history[..len]);
        let p0 = history[0];
        let s_q = speed_of(history);
        let mut q = [0f32; 2 * LAGS.len() + 1 + SOCIAL];
        let norm = feature_scale(cfg, s_q);
        let lags = lags_for(len);
        for (c, &j) in lags.iter().enumerate() {
            let l = to_local(u, p0, history[j]);
            let w = self.weights[j - 1] * norm;
            q[2 * c] = l[0] as f32 * w;
            q[2 * c + 1] = l[1] as f32 * w;
        }
        q[2 * lags.len()] = s_q as f32 * cfg.speed_weight;
        let mut dim = 2 * lags.len() + 1;
        if self.model.uses_neighbours() {
            let n = social_feature(u, &history[..len], neighbours);
            for (c, x) in n.iter().enumerate() {
                q[dim + c] = *x as f32 * cfg.social_weight;
            }
            dim += SOCIAL;
        }
        let (tree, members) = &self.trees[len - 2];
        tree.nearest(&q[..dim], cfg.k, scratch);
        if scratch.is_empty() {
            return out;
        }
        // Kernel weights with the median neighbour distance as bandwidth.
        let bw = f64::from(cfg.bandwidth);
        let h2 = (f64::from(scratch[scratch.len() / 2].dist2) * bw * bw).max(1e-4);
        let w: Vec<f64> = scratch
            .iter()
            .map(|nb| (-f64::from(nb.dist2) / (2.0 * h2)).exp())
            .collect();
        let total: f64 = w.iter().sum();
        // Systematic resampling.
        let offset = uniform(rng);
        let mut acc = 0.0;
        let mut idx = 0;
        for m in 0..samples {
            let target = (m as f64 + offset) / samples as f64 * total;
            while idx + 1 < w.len() && acc + w[idx] < target {
                acc += w[idx];
                idx += 1;
            }
            let win = members[scratch[idx].index as usize] as usize;
            // One jitter direction per sample, growing with the horizon: a coherent path.
            let (z1, z2) = if cfg.jitter > 0.0 {
                (
                    f64::from(self.normal.sample(rng)),
                    f64::from(self.normal.sample(rng)),
                )
            } else {
                (0.0, 0.0)
            };
            let ratio = speed_ratio(cfg, s_q, f64::from(self.model.speed[win]));
            let mut f = [[0.0; 2]; HORIZON];
            for (h, p) in f.iter_mut().enumerate() {
                let l = self.future(win, h);
                let t = (h + 1) as f64;
                let sd = f64::from(cfg.jitter) * t;
                *p = [l[0] * ratio + sd * z1, l[1] * ratio + sd * z2];
            }
            out.push(f);
        }
        // Back to the world frame.
        for f in &mut out {
            for p in f.iter_mut() {
                *p = to_world(u, p0, *p);
            }
        }
        out
    }

    fn future(&self, win: usize, h: usize) -> [f64; 2] {
        let at = win * HORIZON * 2 + 2 * h;
        [
            f64::from(self.model.future[at]),
            f64::from(self.model.future[at + 1]),
        ]
    }
}

impl Predictor for Learned {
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
        spec.require_dt(DT, "the learned forecaster")?;
        let steps = spec.steps.min(HORIZON);
        // Eq. F4: round(ρ·M) samples from the constant-velocity component, in f32, the
        // precision ρ is stored in (0.35 · 30 = 10.5 → 11); none above s₉₅ (F4').
        let n_cv = self
            .cv
            .as_ref()
            .filter(|_| speed_of(query.history) <= self.cv_max_speed)
            .map_or(0, |_| {
                ((self.model.config.cv_weight * spec.samples as f32).round() as usize)
                    .min(spec.samples)
            });
        let mut scratch = Vec::with_capacity(self.model.config.k);
        let mut out: Samples = Vec::with_capacity(spec.samples);
        if spec.samples > n_cv {
            let world = self.world_samples(
                query.history,
                query.neighbours,
                spec.samples - n_cv,
                rng,
                &mut scratch,
            );
            out.extend(world.iter().map(|f| f[..steps].to_vec()));
        }
        if let Some(cv) = self.cv.as_ref().filter(|_| n_cv > 0) {
            let cv_spec = ForecastSpec {
                samples: n_cv,
                steps,
                dt: DT,
            };
            out.extend(cv.predict(query, &cv_spec, rng)?);
        }
        Ok(out)
    }
}

/// The hyperparameters in words, for reports.
pub fn describe_config(c: &Config) -> String {
    format!(
        "motion retrieval (k = {}, γ = {}, speed weight {} s/m, bandwidth {} × median distance, jitter = {} m/step, speed ratio {}, shape features {}, mirroring {}{}){}",
        c.k,
        c.gamma,
        c.speed_weight,
        c.bandwidth,
        c.jitter,
        if c.speed_correct { "on" } else { "off" },
        if c.normalize { "on" } else { "off" },
        if c.mirror { "on" } else { "off" },
        if c.social_weight > 0.0 {
            format!(
                ", nearest neighbour within {SOCIAL_RADIUS} m with weight {} (eq. F5)",
                c.social_weight
            )
        } else {
            String::new()
        },
        if c.cv_weight > 0.0 {
            format!(
                ", mixed with constant velocity (ρ = {}, eq. F4) up to the {} quantile of the training speeds (F4')",
                c.cv_weight, CV_SPEED_QUANTILE
            )
        } else {
            String::new()
        },
    )
}

/// A model and where it came from, for reports.
pub fn describe(model: &Model, path: Option<&PathBuf>) -> String {
    format!(
        "{}, {} windows from {}{}",
        describe_config(&model.config),
        model.windows(),
        model.sources.join(", "),
        path.map(|p| format!(" ({})", p.display()))
            .unwrap_or_default()
    )
}
