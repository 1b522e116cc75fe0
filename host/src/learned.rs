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
//! Fitting also fits the calibrated constant-velocity noise ([`CvNoise::fit`], the `cv`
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
//! DRCC-MPC's closed-loop success on ETH (README, "Forecasters and forecast quality").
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

use std::fmt;
use std::path::{Path, PathBuf};

use drcc_core::rng::{Normal, uniform};
use rand_core::Rng;
use rand_pcg::Pcg64Mcg;

use crate::data::{SceneName, Track};
use crate::kdtree::{KdTree, Neighbour};
use crate::predict::{
    ConstantVelocity, Cov, CvNoise, ForecastSpec, PredictError, Predictor, Query, Samples,
};
use crate::sim::fnv1a;

/// Observed positions a window holds (the current one included): 8, as in the benchmark.
pub const HISTORY: usize = 8;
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

const MAGIC: &[u8; 8] = b"DRCCFCM1";
const VERSION: u32 = 3;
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
    /// (`drcc forecast-eval --split val`; README, "Forecasters and forecast quality").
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
    pub fn validate(&self) -> Result<(), String> {
        if self.k == 0 || self.k > MAX_K {
            return Err(format!("k = {} outside 1..={MAX_K}", self.k));
        }
        if !(self.gamma.is_finite() && (0.0..=4.0).contains(&self.gamma)) {
            return Err(format!("gamma = {} outside 0..=4", self.gamma));
        }
        if !(self.jitter.is_finite() && (0.0..=1.0).contains(&self.jitter)) {
            return Err(format!("jitter = {} outside 0..=1 m", self.jitter));
        }
        if !(self.speed_weight.is_finite() && (0.0..=100.0).contains(&self.speed_weight)) {
            return Err(format!(
                "speed weight = {} outside 0..=100",
                self.speed_weight
            ));
        }
        if !(self.cv_weight.is_finite() && (0.0..=1.0).contains(&self.cv_weight)) {
            return Err(format!("cv weight = {} outside 0..=1", self.cv_weight));
        }
        if !(self.social_weight.is_finite() && (0.0..=100.0).contains(&self.social_weight)) {
            return Err(format!(
                "social weight = {} outside 0..=100",
                self.social_weight
            ));
        }
        if !(self.bandwidth.is_finite() && (0.01..=1000.0).contains(&self.bandwidth)) {
            return Err(format!(
                "bandwidth = {} outside 0.01..=1000",
                self.bandwidth
            ));
        }
        Ok(())
    }
}

/// The fitted model: the windows and the hyperparameters.
#[derive(Clone, Debug, PartialEq)]
pub struct Model {
    /// Hyperparameters.
    pub config: Config,
    /// Names of the training files.
    pub sources: Vec<String>,
    /// Observed positions of each window (1 … [`HISTORY`]).
    pub hist_len: Vec<u8>,
    /// Local past positions, `PAST × 2` per window.
    pub past: Vec<f32>,
    /// Local future positions, `HORIZON × 2` per window.
    pub future: Vec<f32>,
    /// Speed at the forecast time (m/s).
    pub speed: Vec<f32>,
    /// The nearest neighbour's features of eq. F5, [`SOCIAL`] per window (empty in files
    /// before version 3; then `config.social_weight` is 0).
    pub social: Vec<f32>,
    /// The constant-velocity component of eq. F4, fitted on the same tracks (`None` in
    /// version 1 files; then `config.cv_weight` is 0).
    pub cv: Option<CvNoise>,
}

/// The pedestrian frame of eq. F1 for a history (newest first): the unit heading `u`.
pub fn heading(history: &[[f64; 2]]) -> [f64; 2] {
    let p0 = history[0];
    for q in history.iter().skip(1) {
        let d = [p0[0] - q[0], p0[1] - q[1]];
        let n = (d[0] * d[0] + d[1] * d[1]).sqrt();
        if n > STILL {
            return [d[0] / n, d[1] / n];
        }
    }
    [1.0, 0.0]
}

fn to_local(u: [f64; 2], p0: [f64; 2], q: [f64; 2]) -> [f64; 2] {
    let d = [q[0] - p0[0], q[1] - p0[1]];
    [u[0] * d[0] + u[1] * d[1], -u[1] * d[0] + u[0] * d[1]]
}

fn to_world(u: [f64; 2], p0: [f64; 2], l: [f64; 2]) -> [f64; 2] {
    [
        p0[0] + u[0] * l[0] - u[1] * l[1],
        p0[1] + u[1] * l[0] + u[0] * l[1],
    ]
}

/// The current velocity of a history (newest first), `(p₀ − p₋₁)/Δt`; zero for a history of
/// one position.
pub fn velocity_of(history: &[[f64; 2]]) -> [f64; 2] {
    match history {
        [a, b, ..] => [(a[0] - b[0]) / DT, (a[1] - b[1]) / DT],
        _ => [0.0; 2],
    }
}

fn speed_of(history: &[[f64; 2]]) -> f64 {
    match history {
        [a, b, ..] => ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt() / DT,
        _ => 0.0,
    }
}

/// Features of the nearest neighbour per window (eq. F5).
pub const SOCIAL: usize = 4;
/// Eq. F5: only a neighbour within this distance (m) counts.
pub const SOCIAL_RADIUS: f64 = 4.0;
/// Eq. F5: the position scale (m).
pub const SOCIAL_POSITION_SCALE: f64 = 2.0;
/// Eq. F5: the floor of the velocity scale (m/s).
pub const SOCIAL_SPEED_FLOOR: f64 = 0.3;

/// Eq. F5, the nearest other pedestrian within [`SOCIAL_RADIUS`] of the query, in the query's
/// frame (F1, heading `u`), with `Δv = v_n − v` its velocity relative to the query's
/// (`v = (p₀ − p₋₁)/Δt`, zero for a history of one):
///
/// ```text
/// n = ( local(p_n)/2 m,  (u·Δv, u⊥·Δv) / max(|v|, 0.3 m/s) )
/// ```
///
/// The velocity is relative to the query's own speed, as the shape features of F2' are, so it
/// transfers between scenes whose clocks differ. With no one in range, `n = (R/2 m, 0, 0, 0)`:
/// a neighbour at the edge of the range, straight ahead, walking alongside, the least
/// constraining one there is. `neighbours` are `[x, y, vx, vy]` (the query itself excluded).
pub fn social_feature(u: [f64; 2], history: &[[f64; 2]], neighbours: &[[f64; 4]]) -> [f64; SOCIAL] {
    let p0 = history[0];
    let v = velocity_of(history);
    let mut best: Option<(f64, &[f64; 4])> = None;
    for n in neighbours {
        let d2 = (n[0] - p0[0]).powi(2) + (n[1] - p0[1]).powi(2);
        if d2 <= SOCIAL_RADIUS * SOCIAL_RADIUS && best.is_none_or(|(b, _)| d2 < b) {
            best = Some((d2, n));
        }
    }
    match best {
        None => [SOCIAL_RADIUS / SOCIAL_POSITION_SCALE, 0.0, 0.0, 0.0],
        Some((_, n)) => {
            let l = to_local(u, p0, [n[0], n[1]]);
            let scale = (v[0] * v[0] + v[1] * v[1]).sqrt().max(SOCIAL_SPEED_FLOOR);
            let dv = [(n[2] - v[0]) / scale, (n[3] - v[1]) / scale];
            [
                l[0] / SOCIAL_POSITION_SCALE,
                l[1] / SOCIAL_POSITION_SCALE,
                u[0] * dv[0] + u[1] * dv[1],
                -u[1] * dv[0] + u[0] * dv[1],
            ]
        }
    }
}

/// The pedestrians of one recording at each grid step: `step → [(id, [x, y, vx, vy])]`.
pub type FrameStates = std::collections::BTreeMap<i64, Vec<(u32, [f64; 4])>>;

/// The [`FrameStates`] of one recording, the velocity from the previous row of the track (zero
/// at its first row): the neighbours that training windows and benchmark queries see
/// ([`neighbours_at`]).
pub fn frame_states(tracks: &[Track]) -> FrameStates {
    let mut m = FrameStates::new();
    for tr in tracks {
        for (i, p) in tr.points.iter().enumerate() {
            let v = match i.checked_sub(1) {
                Some(j) => velocity_of(&[*p, tr.points[j]]),
                None => [0.0; 2],
            };
            m.entry(tr.first + i as i64)
                .or_default()
                .push((tr.id, [p[0], p[1], v[0], v[1]]));
        }
    }
    m
}

/// The neighbours of pedestrian `id` at grid step `step`: everyone else in [`frame_states`].
pub fn neighbours_at(states: &FrameStates, step: i64, id: u32) -> Vec<[f64; 4]> {
    states
        .get(&step)
        .map_or_else(Vec::new, |v| crate::predict::neighbours_of(v, id))
}

impl Model {
    /// Fits the model on tracks sampled every [`DT`]: one window per track point with
    /// [`HORIZON`] recorded positions after it (and its mirror image if `config.mirror`), stored
    /// in an order shuffled by `seed` (so that neighbours at equal distance are a random, not
    /// the first file's, subset), and the CV component of eq. F4 on the same tracks. `progress`
    /// is called once per track set.
    pub fn fit(
        track_sets: &[(String, Vec<Track>)],
        config: Config,
        seed: u64,
        mut progress: impl FnMut(usize),
    ) -> Result<Self, String> {
        config.validate()?;
        let mut m = Model {
            config,
            sources: track_sets.iter().map(|(n, _)| n.clone()).collect(),
            hist_len: Vec::new(),
            past: Vec::new(),
            future: Vec::new(),
            speed: Vec::new(),
            social: Vec::new(),
            cv: None,
        };
        let mut history = Vec::with_capacity(HISTORY);
        for (set, (_, tracks)) in track_sets.iter().enumerate() {
            let states = frame_states(tracks);
            for tr in tracks {
                let pts = &tr.points;
                for i in 0..pts.len().saturating_sub(HORIZON) {
                    history.clear();
                    history.extend((0..HISTORY).map_while(|j| i.checked_sub(j).map(|k| pts[k])));
                    let u = heading(&history);
                    let p0 = pts[i];
                    let n = social_feature(
                        u,
                        &history,
                        &neighbours_at(&states, tr.first + i as i64, tr.id),
                    );
                    let copies: &[f64] = if config.mirror { &[1.0, -1.0] } else { &[1.0] };
                    for &s in copies {
                        // Mirroring flips the lateral position and velocity.
                        m.social
                            .extend([n[0], s * n[1], n[2], s * n[3]].map(|x| x as f32));
                        m.hist_len.push(history.len() as u8);
                        for j in 1..HISTORY {
                            let l = history.get(j).map_or([0.0; 2], |&q| to_local(u, p0, q));
                            m.past.extend([l[0] as f32, (s * l[1]) as f32]);
                        }
                        for h in 1..=HORIZON {
                            let l = to_local(u, p0, pts[i + h]);
                            m.future.extend([l[0] as f32, (s * l[1]) as f32]);
                        }
                        m.speed.push(speed_of(&history) as f32);
                    }
                }
            }
            progress(set);
        }
        if m.hist_len.is_empty() {
            return Err("no training window: every track is shorter than 13 rows".into());
        }
        if m.hist_len.len() > MAX_WINDOWS {
            return Err(format!(
                "{} windows exceed the limit {MAX_WINDOWS}",
                m.hist_len.len()
            ));
        }
        m.shuffle(seed);
        m.cv = Some(CvNoise::fit_named(track_sets, DT, HORIZON));
        Ok(m)
    }

    /// Fisher–Yates shuffle of the windows with a PCG stream seeded by `seed`.
    fn shuffle(&mut self, seed: u64) {
        use rand_core::SeedableRng;
        let mut rng = Pcg64Mcg::seed_from_u64(seed);
        let n = self.windows();
        for i in (1..n).rev() {
            let j = (rng.next_u64() % (i as u64 + 1)) as usize;
            if i == j {
                continue;
            }
            self.hist_len.swap(i, j);
            self.speed.swap(i, j);
            for c in 0..SOCIAL {
                self.social.swap(i * SOCIAL + c, j * SOCIAL + c);
            }
            for c in 0..2 * PAST {
                self.past.swap(i * 2 * PAST + c, j * 2 * PAST + c);
            }
            for c in 0..2 * HORIZON {
                self.future.swap(i * 2 * HORIZON + c, j * 2 * HORIZON + c);
            }
        }
    }

    /// The training sources recorded in `scene`'s own sequences ([`SceneName::test_sequences`],
    /// e.g. `biwi_hotel_train.txt` for Hotel). A closed loop on `scene` with such a model
    /// forecasts pedestrians whose recorded futures it holds: not leave-one-scene-out.
    pub fn sources_from(&self, scene: SceneName) -> Vec<&str> {
        self.sources
            .iter()
            .map(String::as_str)
            .filter(|s| {
                let name = s.rsplit(['/', '\\']).next().unwrap_or(s);
                scene.test_sequences().iter().any(|seq| {
                    name.strip_prefix(seq)
                        .is_some_and(|rest| rest.is_empty() || rest.starts_with(['_', '.']))
                })
            })
            .collect()
    }

    /// Number of windows.
    pub fn windows(&self) -> usize {
        self.hist_len.len()
    }

    /// Whether forecasts compare the nearest neighbour (eq. F5): a weight above 0 and the
    /// features stored.
    pub fn uses_neighbours(&self) -> bool {
        self.config.social_weight > 0.0 && self.social.len() == SOCIAL * self.windows()
    }

    /// The model file bytes (format in the module docs).
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut b = Vec::with_capacity(
            64 + self.windows() * (1 + 4 * (2 * PAST + 2 * HORIZON + 1 + SOCIAL)),
        );
        b.extend_from_slice(MAGIC);
        let flags = u32::from(self.config.mirror)
            | (u32::from(self.config.speed_correct) << 1)
            | (u32::from(self.config.normalize) << 2)
            | (u32::from(self.cv.is_some()) << 3)
            | (u32::from(!self.social.is_empty()) << 4);
        for v in [
            VERSION,
            self.config.k as u32,
            HISTORY as u32,
            HORIZON as u32,
            flags,
        ] {
            b.extend_from_slice(&v.to_le_bytes());
        }
        for v in [
            self.config.gamma,
            self.config.jitter,
            self.config.bandwidth,
            self.config.speed_weight,
            DT as f32,
            self.config.cv_weight,
            self.config.social_weight,
        ] {
            b.extend_from_slice(&v.to_le_bytes());
        }
        b.extend_from_slice(&(self.sources.len() as u32).to_le_bytes());
        for s in &self.sources {
            b.extend_from_slice(&(s.len() as u32).to_le_bytes());
            b.extend_from_slice(s.as_bytes());
        }
        b.extend_from_slice(&(self.windows() as u32).to_le_bytes());
        b.extend_from_slice(&self.hist_len);
        for v in self
            .past
            .iter()
            .chain(&self.future)
            .chain(&self.speed)
            .chain(&self.social)
        {
            b.extend_from_slice(&v.to_le_bytes());
        }
        if let Some(cv) = &self.cv {
            b.extend_from_slice(&cv.speed_threshold.to_le_bytes());
            b.extend_from_slice(&(HORIZON as u32).to_le_bytes());
            for set in [&cv.moving, &cv.slow, &cv.fresh] {
                for h in 0..HORIZON {
                    let c = set.get(h).copied().unwrap_or([0.0; 3]);
                    for v in c {
                        b.extend_from_slice(&v.to_le_bytes());
                    }
                }
            }
            for n in cv.counts {
                b.extend_from_slice(&(n as u64).to_le_bytes());
            }
        }
        let sum = fnv1a(&b);
        b.extend_from_slice(&sum.to_le_bytes());
        b
    }

    /// Parses model file bytes; `what` names the source in errors.
    pub fn from_bytes(bytes: &[u8], what: &str) -> Result<Self, ModelError> {
        let err = |msg: String| ModelError {
            path: what.to_string(),
            message: msg,
        };
        if bytes.len() < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
            return Err(err("not a DRCC forecaster model (bad magic)".into()));
        }
        if bytes.len() < MAGIC.len() + 8 {
            return Err(err("truncated".into()));
        }
        let (body, tail) = bytes.split_at(bytes.len() - 8);
        let mut sum = [0u8; 8];
        sum.copy_from_slice(tail);
        let mut r = Reader {
            b: body,
            at: MAGIC.len(),
        };
        let version = r.u32().map_err(err)?;
        if !(1..=VERSION).contains(&version) {
            return Err(err(format!(
                "version {version} (this build reads versions 1 to {VERSION})"
            )));
        }
        if u64::from_le_bytes(sum) != fnv1a(body) {
            return Err(err(
                "checksum mismatch: the file is corrupt or truncated".into()
            ));
        }
        let k = r.u32().map_err(err)? as usize;
        let (history, horizon) = (r.u32().map_err(err)?, r.u32().map_err(err)?);
        if history as usize != HISTORY || horizon as usize != HORIZON {
            return Err(err(format!(
                "history {history} / horizon {horizon} (expected {HISTORY} / {HORIZON})"
            )));
        }
        let flags = r.u32().map_err(err)?;
        if flags > [7, 15, 31][version as usize - 1] {
            return Err(err(format!("unknown flags {flags:#x}")));
        }
        let gamma = r.f32().map_err(err)?;
        let jitter = r.f32().map_err(err)?;
        let bandwidth = r.f32().map_err(err)?;
        let speed_weight = r.f32().map_err(err)?;
        let dt = r.f32().map_err(err)?;
        if (f64::from(dt) - DT).abs() > 1e-6 {
            return Err(err(format!("dt = {dt} s (expected {DT})")));
        }
        let cv_weight = if version == 1 {
            0.0
        } else {
            r.f32().map_err(err)?
        };
        let social_weight = if version < 3 {
            0.0
        } else {
            r.f32().map_err(err)?
        };
        let has_cv = flags & 8 != 0;
        let has_social = flags & 16 != 0;
        let config = Config {
            k,
            gamma,
            jitter,
            bandwidth,
            speed_weight,
            mirror: flags & 1 != 0,
            speed_correct: flags & 2 != 0,
            normalize: flags & 4 != 0,
            cv_weight,
            social_weight,
        };
        config.validate().map_err(err)?;
        if cv_weight > 0.0 && !has_cv {
            return Err(err(format!(
                "cv weight {cv_weight} without the constant-velocity block"
            )));
        }
        if social_weight > 0.0 && !has_social {
            return Err(err(format!(
                "social weight {social_weight} without the neighbour features"
            )));
        }
        let n_src = r.u32().map_err(err)? as usize;
        if n_src > 1024 {
            return Err(err(format!("{n_src} sources (at most 1024)")));
        }
        let mut sources = Vec::with_capacity(n_src);
        for _ in 0..n_src {
            let len = r.u32().map_err(err)? as usize;
            if len > 4096 {
                return Err(err(format!("source name of {len} bytes (at most 4096)")));
            }
            let s = std::str::from_utf8(r.take(len).map_err(err)?)
                .map_err(|_| err("source name is not UTF-8".into()))?;
            sources.push(s.to_string());
        }
        let n = r.u32().map_err(err)? as usize;
        if n == 0 || n > MAX_WINDOWS {
            return Err(err(format!("{n} windows (1 ..= {MAX_WINDOWS})")));
        }
        let per_window = 1 + 4 * (2 * PAST + 2 * HORIZON + 1 + if has_social { SOCIAL } else { 0 });
        let need = n * per_window + if has_cv { CV_BLOCK } else { 0 };
        if r.b.len() - r.at != need {
            return Err(err(format!(
                "{} bytes of window data for {n} windows (expected {need})",
                r.b.len() - r.at
            )));
        }
        let hist_len = r.take(n).map_err(err)?.to_vec();
        if let Some(i) = hist_len
            .iter()
            .position(|&h| h == 0 || h as usize > HISTORY)
        {
            return Err(err(format!(
                "window {i}: history length {} outside 1..={HISTORY}",
                hist_len[i]
            )));
        }
        let mut floats = |count: usize, name: &str| -> Result<Vec<f32>, ModelError> {
            let raw = r.take(count * 4).map_err(err)?;
            let v: Vec<f32> = raw
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect();
            match v.iter().position(|x| !x.is_finite() || x.abs() > 1e6) {
                Some(i) => Err(err(format!(
                    "{name} value {i} is {} (not finite or > 1e6)",
                    v[i]
                ))),
                None => Ok(v),
            }
        };
        let past = floats(n * PAST * 2, "past")?;
        let future = floats(n * HORIZON * 2, "future")?;
        let speed = floats(n, "speed")?;
        let social = if has_social {
            floats(n * SOCIAL, "neighbour feature")?
        } else {
            Vec::new()
        };
        let cv = if has_cv {
            Some(read_cv(&mut r).map_err(err)?)
        } else {
            None
        };
        Ok(Model {
            config,
            sources,
            hist_len,
            past,
            future,
            speed,
            social,
            cv,
        })
    }

    /// Writes the model file atomically (a temporary file renamed into place).
    pub fn save(&self, path: &Path) -> Result<(), ModelError> {
        crate::eval::write_atomic(path, &self.to_bytes()).map_err(|e| ModelError {
            path: path.display().to_string(),
            message: e.to_string(),
        })
    }

    /// Reads a model file.
    pub fn load(path: &Path) -> Result<Self, ModelError> {
        let bytes = std::fs::read(path).map_err(|e| ModelError {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        Self::from_bytes(&bytes, &path.display().to_string())
    }
}

/// Bytes of the CV block: threshold, steps, 3 × HORIZON covariances, 3 counts.
const CV_BLOCK: usize = 8 + 4 + 3 * HORIZON * 3 * 8 + 3 * 8;

/// Reads and checks the CV block (format in the module docs).
fn read_cv(r: &mut Reader<'_>) -> Result<CvNoise, String> {
    let threshold = r.f64()?;
    if !(threshold.is_finite() && (0.0..=10.0).contains(&threshold)) {
        return Err(format!("CV speed threshold {threshold} outside 0..=10 m/s"));
    }
    let steps = r.u32()?;
    if steps as usize != HORIZON {
        return Err(format!("CV block of {steps} steps (expected {HORIZON})"));
    }
    let mut sets: [Vec<Cov>; 3] = Default::default();
    for (set, name) in sets.iter_mut().zip(["moving", "slow", "fresh"]) {
        for h in 0..HORIZON {
            let c = [r.f64()?, r.f64()?, r.f64()?];
            let psd = c.iter().all(|v| v.is_finite() && v.abs() <= 1e6)
                && c[0] >= 0.0
                && c[2] >= 0.0
                && c[1] * c[1] <= c[0] * c[2] * (1.0 + 1e-9) + 1e-300;
            if !psd {
                return Err(format!(
                    "CV {name} covariance at step {} is not a covariance: {c:?}",
                    h + 1
                ));
            }
            set.push(c);
        }
    }
    let mut counts = [0usize; 3];
    for c in &mut counts {
        *c = usize::try_from(r.u64()?).map_err(|_| "CV count too large".to_string())?;
    }
    let [moving, slow, fresh] = sets;
    Ok(CvNoise {
        moving,
        slow,
        fresh,
        speed_threshold: threshold,
        counts,
    })
}

/// A model file that cannot be used: the file and the reason.
#[derive(Clone, Debug, PartialEq)]
pub struct ModelError {
    /// The file (or source) named.
    pub path: String,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for ModelError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.path, self.message)
    }
}

impl std::error::Error for ModelError {}

struct Reader<'a> {
    b: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.b.len());
        match end {
            Some(e) => {
                let s = &self.b[self.at..e];
                self.at = e;
                Ok(s)
            }
            None => Err(format!("truncated at byte {}", self.at)),
        }
    }
    fn u32(&mut self) -> Result<u32, String> {
        let s = self.take(4)?;
        Ok(u32::from_le_bytes([s[0], s[1], s[2], s[3]]))
    }
    fn f32(&mut self) -> Result<f32, String> {
        Ok(f32::from_bits(self.u32()?))
    }
    fn u64(&mut self) -> Result<u64, String> {
        let s = self.take(8)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(s);
        Ok(u64::from_le_bytes(a))
    }
    fn f64(&mut self) -> Result<f64, String> {
        Ok(f64::from_bits(self.u64()?))
    }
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

/// The `q` quantile (nearest rank below, `0 ≤ q ≤ 1`) of the speeds of the windows that moved
/// (speed > 0; one-position windows have none); +∞ when there are none.
pub fn speed_quantile(model: &Model, q: f64) -> f64 {
    let mut sp: Vec<f32> = model.speed.iter().copied().filter(|&x| x > 0.0).collect();
    sp.sort_by(f32::total_cmp);
    let i = ((q.clamp(0.0, 1.0) * sp.len() as f64) as usize).min(sp.len().saturating_sub(1));
    sp.get(i).map_or(f64::INFINITY, |&v| f64::from(v))
}

impl Learned {
    /// Builds the search trees of a model.
    pub fn new(model: Model, label: impl Into<String>) -> Result<Self, String> {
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

/// Past positions compared (`j` of eq. F2): a subset of `1 … 7`, which keeps the k-d trees at
/// ≤ 8 dimensions (fast) while still seeing the whole 2.8 s history.
pub const LAGS: [usize; 4] = [1, 2, 4, 7];

/// The lags available with `len` observed positions (`j < len`).
fn lags_for(len: usize) -> &'static [usize] {
    let n = LAGS.iter().take_while(|&&j| j < len).count();
    &LAGS[..n]
}

/// Slowest speed (m/s) for which a speed ratio is applied (eq. F3).
pub const RATIO_MIN_SPEED: f64 = 0.1;
/// Floor of the normalising displacement `s·Δt` (m) of eq. F2'.
pub const NORM_FLOOR: f64 = 0.04;

/// Eq. F3: the factor on a neighbour's future, `clamp(s_query / s_window, 1/2, 2)` when both
/// move faster than [`RATIO_MIN_SPEED`], else 1.
pub fn speed_ratio(c: &Config, s_query: f64, s_window: f64) -> f64 {
    if c.speed_correct && s_query > RATIO_MIN_SPEED && s_window > RATIO_MIN_SPEED {
        (s_query / s_window).clamp(0.5, 2.0)
    } else {
        1.0
    }
}

/// Eq. F2': the factor on a window's features, `1 / max(s·Δt, 4 cm)` when normalising (the
/// history's shape, not its size, is compared), else 1.
pub fn feature_scale(c: &Config, speed: f64) -> f32 {
    if c.normalize {
        (1.0 / (speed * DT).max(NORM_FLOOR)) as f32
    } else {
        1.0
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
        if (spec.dt - DT).abs() > 1e-9 {
            return Err(PredictError(format!(
                "the learned forecaster works on a {DT} s grid, not {} s",
                spec.dt
            )));
        }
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
