//! Forecasters behind one [`Predictor`] trait.
//!
//! A forecast is `M` samples × `H` steps of `Δt_pred` (paper: 30 × 10 × 0.4 s) of one
//! pedestrian's future positions, made from what has been observed up to the forecast time.
//!
//! - [`ConstantVelocity`]: constant velocity from the last two observations plus Gaussian
//!   noise whose per-step covariance is fitted on the scene's (leave-one-out) train split.
//! - [`Oracle`]: the recorded future (all samples equal; zero covariance). An upper bound.
//! - [`FileForecasts`]: samples read from a CSV file, so any offline forecaster (e.g.
//!   Trajectron++) can be plugged in. Format in [`FileForecasts::load`]; the reader is [`mod@file`].

pub mod file;

pub use file::{FileForecasts, MAX_SAMPLES, MAX_STEPS, MAX_TIMESTEP};

use std::fmt;

use drcc_core::rng::Normal;
use rand_pcg::Pcg64Mcg;

use crate::data::Track;
use crate::replay::Crowd;

/// What a forecaster is asked for.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ForecastSpec {
    /// Samples `M` (paper: 30).
    pub samples: usize,
    /// Steps `H` (paper: 10).
    pub steps: usize,
    /// Step `Δt_pred` (s) (paper: 0.4).
    pub dt: f64,
}

impl Default for ForecastSpec {
    fn default() -> Self {
        Self {
            samples: 30,
            steps: 10,
            dt: 0.4,
        }
    }
}

impl ForecastSpec {
    /// `Ok` when the spec's step is `dt` (to 1e-9 s), for a forecaster that only forecasts on
    /// that grid; else "{who} works on a {dt} s grid, not {spec.dt} s".
    pub fn require_dt(&self, dt: f64, who: &str) -> Result<(), PredictError> {
        if (self.dt - dt).abs() > 1e-9 {
            return Err(PredictError(format!(
                "{who} works on a {dt} s grid, not {} s",
                self.dt
            )));
        }
        Ok(())
    }
}

/// Observed positions (steps of `Δt_pred`, the current one included) a forecaster is handed: 8,
/// the ETH/UCY benchmark's observation length (3.2 s). The closed loop, the forecast export and
/// benchmark and the learned forecaster's windows all use this one length.
pub const HISTORY: usize = 8;

/// One forecast request: pedestrian `id` at simulation time `time`.
#[derive(Clone, Copy, Debug)]
pub struct Query<'a> {
    /// Pedestrian id.
    pub id: u32,
    /// Simulation time of the forecast (s).
    pub time: f64,
    /// The dataset grid coordinate at that time (an integer with the paper's clock at
    /// multiples of 0.4 s).
    pub grid: f64,
    /// Observed positions at `time − j·Δt_pred`, `j = 0, 1, …` (newest first), as long as the
    /// pedestrian was present. Never empty.
    pub history: &'a [[f64; 2]],
    /// The other pedestrians present at `time`, as `[x, y, vx, vy]` (m, m/s): the velocity
    /// from their last displacement, `(p(time) − p(time − Δt_pred))/Δt_pred`, zero for one
    /// seen for the first time. May be empty; forecasters that ignore neighbours ignore it.
    pub neighbours: &'a [[f64; 4]],
}

/// The neighbours of pedestrian `id` ([`Query::neighbours`]): the states of everyone in
/// `states` (`(id, [x, y, vx, vy])`) but `id`, in their order.
pub fn neighbours_of(states: &[(u32, [f64; 4])], id: u32) -> Vec<[f64; 4]> {
    states
        .iter()
        .filter(|(i, _)| *i != id)
        .map(|(_, s)| *s)
        .collect()
}

impl<'a> Query<'a> {
    /// A request outside a replay (a benchmark window, a test): pedestrian `id` at time 0 on
    /// grid coordinate 0, with its observed history (newest first) and neighbours.
    pub fn untimed(id: u32, history: &'a [[f64; 2]], neighbours: &'a [[f64; 4]]) -> Self {
        Self {
            id,
            time: 0.0,
            grid: 0.0,
            history,
            neighbours,
        }
    }

    /// The query's own precondition: a non-empty history.
    pub fn check(&self) -> Result<(), PredictError> {
        if self.history.is_empty() {
            return Err(PredictError(format!(
                "pedestrian {}: empty history",
                self.id
            )));
        }
        Ok(())
    }
}

/// A forecast request made from a replayed crowd, owning what [`Query`] borrows: pedestrian `id`
/// at `now` (its observed position) at simulation time `t`, with up to [`HISTORY`] positions
/// observed every `Δt_pred` while present ([`Crowd::history`]) and the other pedestrians'
/// states ([`neighbours_of`] of `states`, from [`Crowd::states`]). The one place where the
/// closed loop and the forecast export build their queries.
#[derive(Clone, Debug, PartialEq)]
pub struct CrowdQuery {
    /// Pedestrian id.
    pub id: u32,
    /// Simulation time (s).
    pub time: f64,
    /// The dataset grid coordinate at `time` ([`Crowd::grid`]).
    pub grid: f64,
    /// Observed positions, newest first.
    pub history: Vec<[f64; 2]>,
    /// The other pedestrians' `[x, y, vx, vy]`.
    pub neighbours: Vec<[f64; 4]>,
}

impl CrowdQuery {
    /// The request for pedestrian `id`, observed at `now` at time `t`, with `Δt_pred = dt_pred`.
    pub fn new(
        crowd: &Crowd,
        id: u32,
        now: [f64; 2],
        t: f64,
        dt_pred: f64,
        states: &[(u32, [f64; 4])],
    ) -> Self {
        Self {
            id,
            time: t,
            grid: crowd.grid(t),
            history: crowd.history(id, now, t, dt_pred, HISTORY),
            neighbours: neighbours_of(states, id),
        }
    }

    /// The borrowed [`Query`] a [`Predictor`] takes.
    pub fn query(&self) -> Query<'_> {
        Query {
            id: self.id,
            time: self.time,
            grid: self.grid,
            history: &self.history,
            neighbours: &self.neighbours,
        }
    }
}

/// `samples[m][h]` = sample `m`'s position at `(h+1)·Δt_pred` after the forecast. Every sample has
/// the same length, which may be less than the requested `H` (a forecast that ends early).
pub type Samples = Vec<Vec<[f64; 2]>>;

/// Why a forecast failed.
#[derive(Clone, Debug, PartialEq)]
pub struct PredictError(pub String);

impl fmt::Display for PredictError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for PredictError {}

/// A forecaster. Implementations must be deterministic given the generator they are handed.
pub trait Predictor: Send + Sync {
    /// Short name for reports (`cv`, `oracle`, `file:…`).
    fn name(&self) -> String;
    /// The forecast for `query`.
    fn predict(
        &self,
        query: &Query<'_>,
        spec: &ForecastSpec,
        rng: &mut Pcg64Mcg,
    ) -> Result<Samples, PredictError>;
}

/// Symmetric 2×2 in `f64`: `[xx, xy, yy]`.
pub type Cov = [f64; 3];

/// Speed (m/s) separating the `slow` and `moving` regimes of the `cv` forecaster's
/// [`CvNoise`] (every fit in the project uses it).
pub const CV_SPEED_THRESHOLD: f64 = 0.2;

/// Per-step error covariances of the constant-velocity forecast, fitted on training tracks.
///
/// Three regimes: `moving` (speed ≥ `speed_threshold`; covariance in the heading frame
/// `(along, across)` of the observed velocity), `slow` (world frame) and `fresh` (only one
/// observation, so the forecast holds the position; world frame). Each covariance is the
/// second moment `E[e eᵀ]` of the error `e = actual − forecast` (so a bias is included).
#[derive(Clone, Debug, PartialEq)]
pub struct CvNoise {
    /// Moving pedestrians, heading frame, one per step.
    pub moving: Vec<Cov>,
    /// Slow pedestrians, world frame.
    pub slow: Vec<Cov>,
    /// Pedestrians with one observation only, world frame.
    pub fresh: Vec<Cov>,
    /// Speed (m/s) separating `slow` from `moving`.
    pub speed_threshold: f64,
    /// Error samples used per regime at step 1 (moving, slow, fresh).
    pub counts: [usize; 3],
}

fn add_outer(acc: &mut [f64; 4], e: [f64; 2]) {
    acc[0] += e[0] * e[0];
    acc[1] += e[0] * e[1];
    acc[2] += e[1] * e[1];
    acc[3] += 1.0;
}

fn finish(acc: &[[f64; 4]]) -> Vec<Cov> {
    acc.iter()
        .map(|a| {
            if a[3] > 0.0 {
                [a[0] / a[3], a[1] / a[3], a[2] / a[3]]
            } else {
                [0.0; 3]
            }
        })
        .collect()
}

impl CvNoise {
    /// Fits the covariances on tracks sampled every `dt` (0.4 s), for `steps` steps.
    ///
    /// For every track point `i ≥ 1` with velocity `v = (p_i − p_{i−1})/dt`, and every `h ≤ steps`
    /// with `p_{i+h}` recorded: `e_h = p_{i+h} − (p_i + v·h·dt)`. Point `i = 0` of each track
    /// (no velocity yet) feeds `fresh` with `e_h = p_h − p_0`.
    pub fn fit(track_sets: &[&[Track]], dt: f64, steps: usize, speed_threshold: f64) -> Self {
        let mut moving = vec![[0.0; 4]; steps];
        let mut slow = vec![[0.0; 4]; steps];
        let mut fresh = vec![[0.0; 4]; steps];
        for &tracks in track_sets {
            for tr in tracks {
                let p = &tr.points;
                for i in 0..p.len() {
                    let v = if i >= 1 {
                        Some([(p[i][0] - p[i - 1][0]) / dt, (p[i][1] - p[i - 1][1]) / dt])
                    } else {
                        None
                    };
                    for h in 1..=steps {
                        if i + h >= p.len() {
                            break;
                        }
                        let actual = p[i + h];
                        match v {
                            None => add_outer(
                                &mut fresh[h - 1],
                                [actual[0] - p[i][0], actual[1] - p[i][1]],
                            ),
                            Some(v) => {
                                let hd = h as f64 * dt;
                                let e = [
                                    actual[0] - (p[i][0] + v[0] * hd),
                                    actual[1] - (p[i][1] + v[1] * hd),
                                ];
                                let speed = (v[0] * v[0] + v[1] * v[1]).sqrt();
                                if speed >= speed_threshold {
                                    let u = [v[0] / speed, v[1] / speed];
                                    let w = [-u[1], u[0]];
                                    add_outer(
                                        &mut moving[h - 1],
                                        [e[0] * u[0] + e[1] * u[1], e[0] * w[0] + e[1] * w[1]],
                                    );
                                } else {
                                    add_outer(&mut slow[h - 1], e);
                                }
                            }
                        }
                    }
                }
            }
        }
        let count = |a: &Vec<[f64; 4]>| a.first().map(|x| x[3] as usize).unwrap_or(0);
        Self {
            counts: [count(&moving), count(&slow), count(&fresh)],
            moving: finish(&moving),
            slow: finish(&slow),
            fresh: finish(&fresh),
            speed_threshold,
        }
    }
}

impl CvNoise {
    /// [`CvNoise::fit`] on named track sets (one per training file, as
    /// [`crate::scene::load_tracks`] returns them) with [`CV_SPEED_THRESHOLD`]: the fit
    /// that the `cv` forecaster, the benchmark and the learned model's CV component share.
    pub fn fit_named(sets: &[(String, Vec<Track>)], dt: f64, steps: usize) -> Self {
        let tracks: Vec<&[Track]> = sets.iter().map(|(_, t)| t.as_slice()).collect();
        Self::fit(&tracks, dt, steps, CV_SPEED_THRESHOLD)
    }
}

/// Any forecaster with its spread scaled: at every step the samples are moved about their sample
/// mean, `x' = x̄ + s·(x − x̄)`, with `s = tracked` for a pedestrian observed at least twice and
/// `s = fresh` for a first sighting (one position). The sample mean is kept and the sample
/// covariance becomes `s²·Σ̂` (eq. S1). For the paper's bound, which is linear in `Σ`, a spread
/// scaled by `s` at level `ε` gives the constraint values of the unscaled forecast at `ε/s²`
/// (tested in `tests/tests/safety_property.rs`). A factor of exactly 1 leaves the samples
/// bit-identical.
pub struct SpreadScaled {
    inner: Box<dyn Predictor>,
    tracked: f64,
    fresh: f64,
}

impl SpreadScaled {
    /// Wraps `inner`; the factors must be positive and finite.
    pub fn new(inner: Box<dyn Predictor>, tracked: f64, fresh: f64) -> Result<Self, PredictError> {
        for (what, v) in [("tracked", tracked), ("first-sighting", fresh)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(PredictError(format!(
                    "spread factor ({what}) = {v}: must be positive and finite"
                )));
            }
        }
        Ok(Self {
            inner,
            tracked,
            fresh,
        })
    }

    /// `inner` itself when both factors are 1, else `inner` wrapped (errors as [`Self::new`]).
    pub fn wrap(
        inner: Box<dyn Predictor>,
        tracked: f64,
        fresh: f64,
    ) -> Result<Box<dyn Predictor>, PredictError> {
        if tracked == 1.0 && fresh == 1.0 {
            Ok(inner)
        } else {
            Ok(Box::new(Self::new(inner, tracked, fresh)?))
        }
    }
}

/// Moves every step's samples about their mean by the factor `s` (eq. S1 of [`SpreadScaled`]).
pub fn scale_spread(samples: &mut Samples, s: f64) {
    if s == 1.0 || samples.is_empty() {
        return;
    }
    let steps = samples.iter().map(Vec::len).min().unwrap_or(0);
    let n = samples.len() as f64;
    for h in 0..steps {
        let mut mean = [0.0f64; 2];
        for x in samples.iter() {
            mean[0] += x[h][0];
            mean[1] += x[h][1];
        }
        mean = [mean[0] / n, mean[1] / n];
        for x in samples.iter_mut() {
            x[h] = [
                mean[0] + s * (x[h][0] - mean[0]),
                mean[1] + s * (x[h][1] - mean[1]),
            ];
        }
    }
}

impl Predictor for SpreadScaled {
    fn name(&self) -> String {
        if self.tracked == self.fresh {
            format!("{}, spread ×{}", self.inner.name(), self.tracked)
        } else {
            format!(
                "{}, spread ×{}, first sightings ×{}",
                self.inner.name(),
                self.tracked,
                self.fresh
            )
        }
    }

    fn predict(
        &self,
        query: &Query<'_>,
        spec: &ForecastSpec,
        rng: &mut Pcg64Mcg,
    ) -> Result<Samples, PredictError> {
        let mut out = self.inner.predict(query, spec, rng)?;
        let s = if query.history.len() >= 2 {
            self.tracked
        } else {
            self.fresh
        };
        scale_spread(&mut out, s);
        Ok(out)
    }
}

/// Cholesky factor `L` (lower, `[l11, l21, l22]`) of a PSD 2×2; clamps tiny negative pivots.
pub fn cholesky(c: Cov) -> [f64; 3] {
    let l11 = c[0].max(0.0).sqrt();
    let l21 = if l11 > 1e-12 { c[1] / l11 } else { 0.0 };
    let l22 = (c[2] - l21 * l21).max(0.0).sqrt();
    [l11, l21, l22]
}

/// Rotates a heading-frame covariance `S` into the world frame: `R S Rᵀ`, `R = [u w]`.
pub fn rotate(s: Cov, u: [f64; 2]) -> Cov {
    let w = [-u[1], u[0]];
    // Σ = S_aa u uᵀ + S_aw (u wᵀ + w uᵀ) + S_ww w wᵀ
    let xx = s[0] * u[0] * u[0] + 2.0 * s[1] * u[0] * w[0] + s[2] * w[0] * w[0];
    let xy = s[0] * u[0] * u[1] + s[1] * (u[0] * w[1] + w[0] * u[1]) + s[2] * w[0] * w[1];
    let yy = s[0] * u[1] * u[1] + 2.0 * s[1] * u[1] * w[1] + s[2] * w[1] * w[1];
    [xx, xy, yy]
}

/// Constant velocity with calibrated Gaussian noise.
#[derive(Clone, Debug)]
pub struct ConstantVelocity {
    /// The fitted noise.
    pub noise: CvNoise,
    /// Draw one standard-normal pair per sample and scale it by every step's Cholesky factor
    /// (a coherent path: the same marginals, errors perfectly correlated over the horizon),
    /// instead of independent draws per step. The controller uses only per-step moments, for
    /// which both are the same model; trajectory metrics (best-of-N ADE) need coherent paths.
    pub coherent: bool,
    normal: Normal,
}

impl ConstantVelocity {
    /// A forecaster with the given noise model.
    pub fn new(noise: CvNoise) -> Self {
        Self {
            noise,
            coherent: false,
            normal: Normal::new(),
        }
    }

    /// The same forecaster drawing coherent paths (see [`Self::coherent`]).
    pub fn coherent(noise: CvNoise) -> Self {
        Self {
            coherent: true,
            ..Self::new(noise)
        }
    }

    /// The forecast mean and world-frame covariance at each step (used by the sampler and tests).
    pub fn mean_and_cov(&self, history: &[[f64; 2]], spec: &ForecastSpec) -> Vec<([f64; 2], Cov)> {
        let p0 = history[0];
        let (v, regime) = if history.len() >= 2 {
            let v = [
                (p0[0] - history[1][0]) / spec.dt,
                (p0[1] - history[1][1]) / spec.dt,
            ];
            let speed = (v[0] * v[0] + v[1] * v[1]).sqrt();
            if speed >= self.noise.speed_threshold {
                (v, 0)
            } else {
                (v, 1)
            }
        } else {
            ([0.0, 0.0], 2)
        };
        let speed = (v[0] * v[0] + v[1] * v[1]).sqrt();
        (1..=spec.steps)
            .map(|h| {
                let hd = h as f64 * spec.dt;
                let mean = [p0[0] + v[0] * hd, p0[1] + v[1] * hd];
                let pick =
                    |set: &Vec<Cov>| set.get(h - 1).or(set.last()).copied().unwrap_or([0.0; 3]);
                let cov = match regime {
                    0 => rotate(pick(&self.noise.moving), [v[0] / speed, v[1] / speed]),
                    1 => pick(&self.noise.slow),
                    _ => pick(&self.noise.fresh),
                };
                (mean, cov)
            })
            .collect()
    }
}

impl Predictor for ConstantVelocity {
    fn name(&self) -> String {
        "cv".into()
    }

    fn predict(
        &self,
        query: &Query<'_>,
        spec: &ForecastSpec,
        rng: &mut Pcg64Mcg,
    ) -> Result<Samples, PredictError> {
        query.check()?;
        let steps: Vec<([f64; 2], [f64; 3])> = self
            .mean_and_cov(query.history, spec)
            .into_iter()
            .map(|(m, c)| (m, cholesky(c)))
            .collect();
        let mut out = Vec::with_capacity(spec.samples);
        for _ in 0..spec.samples {
            let mut z = (0.0, 0.0);
            if self.coherent {
                z = (
                    f64::from(self.normal.sample(rng)),
                    f64::from(self.normal.sample(rng)),
                );
            }
            let s: Vec<[f64; 2]> = steps
                .iter()
                .map(|(m, l)| {
                    let (z1, z2) = if self.coherent {
                        z
                    } else {
                        (
                            f64::from(self.normal.sample(rng)),
                            f64::from(self.normal.sample(rng)),
                        )
                    };
                    [m[0] + l[0] * z1, m[1] + l[1] * z1 + l[2] * z2]
                })
                .collect();
            out.push(s);
        }
        Ok(out)
    }
}

/// The recorded future (ground truth), replayed with the same crowd as the simulation.
#[derive(Clone, Debug)]
pub struct Oracle {
    crowd: Crowd,
}

impl Oracle {
    /// An oracle over `crowd` (a copy of the simulation's crowd).
    pub fn new(crowd: Crowd) -> Self {
        Self { crowd }
    }
}

impl Predictor for Oracle {
    fn name(&self) -> String {
        "oracle".into()
    }

    fn predict(
        &self,
        query: &Query<'_>,
        spec: &ForecastSpec,
        _rng: &mut Pcg64Mcg,
    ) -> Result<Samples, PredictError> {
        let mut fut = Vec::new();
        for h in 1..=spec.steps {
            match self
                .crowd
                .position(query.id, query.time + h as f64 * spec.dt)
            {
                Some(p) => fut.push(p),
                None => break,
            }
        }
        if fut.is_empty() {
            // Leaves before the first step: hold the current position for one step.
            fut.push(query.history[0]);
        }
        Ok(vec![fut; spec.samples.max(2)])
    }
}
