//! The closed loop: replayed crowd, forecaster, DRCC-MPC controller, single-integrator robot,
//! and the metrics of DESIGN §4.
//!
//! Schedule (one run, `T = 10 s`, `Δt = 0.1 s`): for `k = 0 … 100`, `t = k·Δt`: record the robot
//! and the pedestrians present at `t` (the metrics' 101 checks); stop at `k = 100`; otherwise
//! (timed as one control update) refresh the forecasts every `Δt_pred = 0.4 s` (and forecast at
//! once any visible pedestrian that has none), interpolate them onto the controller grid with
//! `age = t − t_forecast`, solve, and apply `p ← p + u·Δt`.
//!
//! [`run_method`] runs the same loop with a baseline [`crate::baselines::Planner`] in place of
//! the CEM: same plant, crowd, forecasts (the raw samples are kept beside the moments), metrics,
//! collision events, timing and trace.

use std::collections::HashMap;
use std::time::Instant;

use drcc_core::moments::sample_moments;
use drcc_core::{Controller, ControllerConfig, Moments, Plan, Predictions, Status, Vec2};
use rand_core::SeedableRng;
use rand_pcg::Pcg64Mcg;
use serde::{Deserialize, Serialize};

use crate::baselines::{Method, PedestrianForecast, Planner, PlannerInput};
use crate::predict::{ForecastSpec, Predictor, Query, Samples};
use crate::replay::{Crowd, Interpolation};

/// Largest number of pedestrians the evaluation controller considers; beyond it the nearest
/// `CAPACITY` are kept and the run reports it.
pub const CAPACITY: usize = 32;

/// The evaluation controller: the paper's `K = 40`, `N = 400`, `E = 40`, with room for
/// [`CAPACITY`] pedestrians (ETH has up to 27 in one frame).
pub type EvalController = Controller<40, 400, 40, CAPACITY>;

/// Predictions sized for [`EvalController`].
pub type EvalPredictions = Predictions<CAPACITY, 40>;

/// Observation history length (steps of `Δt_pred`) handed to the forecaster.
pub const HISTORY: usize = 8;

/// SplitMix64 finalizer: a bijective 64-bit mix.
pub fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Combines two words into one seed (order matters).
pub fn combine(a: u64, b: u64) -> u64 {
    mix64(a ^ mix64(b).rotate_left(17))
}

/// FNV-1a, 64 bit, of bytes (stable across platforms and releases): run seeds, model-file
/// checksums.
pub fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// FNV-1a of a string ([`fnv1a`] of its UTF-8 bytes).
pub fn hash_str(s: &str) -> u64 {
    fnv1a(s.as_bytes())
}

/// The run seed of DESIGN §4 runs: a function of (run index, scene, ε) only.
pub fn run_seed(scene: &str, run: usize, epsilon: f64) -> u64 {
    combine(combine(hash_str(scene), run as u64), epsilon.to_bits())
}

/// The metrics of one run (DESIGN §4).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    /// Number of (check, pedestrian) pairs with centre distance `< r_c`.
    pub collisions: u32,
    /// Minimum centre distance over checks and pedestrians; `None` if no pedestrian was ever
    /// present.
    pub min_distance: Option<f64>,
    /// No collision in the run.
    pub success: bool,
    /// `Σ_k |p_k − g|² Δt` over the checks `k = 0 … 100`.
    pub positional_cost: f64,
    /// Distance to the goal at the end (m).
    pub final_goal_distance: f64,
}

impl Metrics {
    /// Metrics of a robot path `robot[k]` (positions at the checks) against the pedestrians
    /// present at each check `peds[k]`.
    pub fn from_path(
        robot: &[[f64; 2]],
        peds: &[Vec<[f64; 2]>],
        goal: [f64; 2],
        dt: f64,
        collision_radius: f64,
    ) -> Self {
        let mut collisions = 0u32;
        let mut min_d = f64::INFINITY;
        let mut cost = 0.0;
        for (k, p) in robot.iter().enumerate() {
            let e = [p[0] - goal[0], p[1] - goal[1]];
            cost += (e[0] * e[0] + e[1] * e[1]) * dt;
            if let Some(ps) = peds.get(k) {
                for q in ps {
                    let d = ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt();
                    if d < collision_radius {
                        collisions += 1;
                    }
                    min_d = min_d.min(d);
                }
            }
        }
        let last = robot.last().copied().unwrap_or(goal);
        Self {
            collisions,
            min_distance: min_d.is_finite().then_some(min_d),
            success: collisions == 0,
            positional_cost: cost,
            final_goal_distance: ((last[0] - goal[0]).powi(2) + (last[1] - goal[1]).powi(2)).sqrt(),
        }
    }
}

/// Which evaluator runs the CEM's candidates.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Backend {
    /// The core's streaming evaluation on the CPU.
    #[default]
    Cpu,
    /// `drcc-gpu`'s compute shader (one evaluator per worker thread); the same plans as the
    /// CPU up to the GPU's rounding (bit-identical on Mesa's lavapipe).
    Gpu,
}

impl Backend {
    /// Parses `cpu` or `gpu`.
    pub fn parse(s: &str) -> Result<Self, String> {
        match s {
            "cpu" => Ok(Self::Cpu),
            "gpu" => Ok(Self::Gpu),
            _ => Err(format!("unknown backend {s:?} (cpu, gpu)")),
        }
    }
}

thread_local! {
    static GPU: std::cell::RefCell<Option<drcc_gpu::GpuEvaluator>> =
        const { std::cell::RefCell::new(None) };
}

/// One control step on the GPU backend, creating this thread's evaluator on first use. No
/// adapter is an error naming the backend, not a panic.
fn gpu_step(
    controller: &mut EvalController,
    robot: Vec2,
    goal: Vec2,
    preds: &EvalPredictions,
    rng: &mut Pcg64Mcg,
) -> Result<Plan<40>, String> {
    GPU.with(|cell| {
        let mut slot = cell.borrow_mut();
        if slot.is_none() {
            let gpu = drcc_gpu::GpuEvaluator::new().map_err(|e| format!("GPU backend: {e}"))?;
            *slot = Some(gpu);
        }
        let Some(gpu) = slot.as_mut() else {
            return Err("GPU backend: no evaluator".to_string());
        };
        controller
            .step_batched(robot, goal, preds, rng, gpu)
            .copied()
            .map_err(|e| e.to_string())
    })
}

/// Everything one run needs besides the crowd and the forecaster.
#[derive(Clone, Copy, Debug)]
pub struct RunSetup {
    /// Robot start (m, centred frame).
    pub start: [f64; 2],
    /// Goal (m).
    pub goal: [f64; 2],
    /// Run length (s) (paper: [`RUN_DURATION`]).
    pub duration: f64,
    /// Controller configuration (its `plant.dt` is the control step, 0.1 s).
    pub config: ControllerConfig,
    /// The forecaster request.
    pub spec: ForecastSpec,
    /// Run seed (see [`run_seed`]).
    pub seed: u64,
    /// Record a [`Trace`] for plotting.
    pub trace: bool,
    /// CPU or GPU candidate evaluation.
    pub backend: Backend,
}

/// One pedestrian's forecast moments, for plotting.
#[derive(Clone, Debug)]
pub struct PedSnapshot {
    /// Pedestrian id.
    pub id: u32,
    /// Position at the snapshot time.
    pub position: [f64; 2],
    /// The forecast in use: its time, its origin and its moments at `Δt_pred` steps.
    pub forecast_time: f64,
    /// Origin of the forecast.
    pub origin: Vec2,
    /// Moments at each forecast step.
    pub moments: Vec<Moments>,
}

/// The state at one control step, for plotting.
#[derive(Clone, Debug)]
pub struct Snapshot {
    /// Time (s).
    pub time: f64,
    /// Robot position.
    pub robot: [f64; 2],
    /// Planned positions `p[1..=K]`.
    pub plan: Vec<[f64; 2]>,
    /// The control applied.
    pub control: [f64; 2],
    /// Whether the plan was feasible.
    pub feasible: bool,
    /// The plan's largest constraint value.
    pub max_risk: f32,
    /// Pedestrians given to the controller.
    pub pedestrians: Vec<PedSnapshot>,
}

/// Recorded run, for the demo figure.
#[derive(Clone, Debug, Default)]
pub struct Trace {
    /// Robot positions at the checks.
    pub robot: Vec<[f64; 2]>,
    /// One snapshot per control step.
    pub snapshots: Vec<Snapshot>,
}

/// Length of an evaluation run (s): the paper's protocol (DESIGN §4), 101 checks at
/// t = 0.0 … 10.0.
pub const RUN_DURATION: f64 = 10.0;

/// One (check, pedestrian) pair closer than `r_c`, with what the controller knew.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CollisionEvent {
    /// Check time (s).
    pub time: f64,
    /// Pedestrian id.
    pub id: u32,
    /// Centre distance (m).
    pub distance: f64,
    /// How long (s) the pedestrian had been visible in this run at that time.
    pub visible_for: f64,
    /// Whether the control applied just before this check had no feasible sample.
    pub after_infeasible: bool,
}

/// How the forecasts given to the controller during a run compare with what the pedestrians then
/// did. The replayed crowd does not react to the robot, so its recorded future is the truth.
/// The sums are per forecast step `h` (index `h − 1`). They pool every forecast made in the run,
/// over the pedestrians still recorded at `t_forecast + h·Δt_pred`. Runs and scenes add up
/// ([`ForecastCheck::merge`]).
///
/// With `μ̂, Σ̂` the sample mean and unbiased covariance
/// ([`crate::forecast_eval::sample_mean_cov`]) and `x` the recorded position:
///
/// ```text
/// RMSE_h   = √( Σ |x − μ̂|² / n_h )           error of the mean the constraint is built on
/// spread_h = √( Σ tr Σ̂ / n_h )               the spread it sees
/// cover_h(c) = #{ (x − μ̂)ᵀ Σ̂⁻¹ (x − μ̂) ≤ c² } / n_h     c-σ ellipse coverage
/// ES_h     = Σ ES(samples at h, x) / n_h     energy score, a proper score
/// ```
///
/// (`ES` of [`crate::forecast_eval::energy_score`]: lower is better, lowest in expectation for
/// the truth's own distribution, so it ranks forecasts without favouring wide or narrow ones).
///
/// A Gaussian forecast of `M` samples with the right moments has `spread = RMSE·√(M/(M+1))`.
/// It covers `1 − e^{−c²/2}` with its true covariance (39.3 % at 1 σ, 86.5 % at 2 σ), but with
/// its sample covariance only 36.8 % and 82.7 % for `M = 30`
/// ([`crate::forecast_eval::gaussian_coverage`], Hotelling's T²).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ForecastCheck {
    /// Forecasts of pedestrians observed at least twice (a velocity is known).
    pub tracked: StepSums,
    /// Forecasts of pedestrians seen for the first time (one position, no velocity).
    pub first_seen: StepSums,
}

impl ForecastCheck {
    /// Adds one forecast made from `history_len` observed positions ([`StepSums::add`]).
    pub fn add(
        &mut self,
        history_len: usize,
        samples: &Samples,
        truth: impl Fn(usize) -> Option<[f64; 2]>,
    ) {
        if history_len >= 2 {
            self.tracked.add(samples, truth);
        } else {
            self.first_seen.add(samples, truth);
        }
    }

    /// Adds another run's (or scene's) sums.
    pub fn merge(&mut self, other: &Self) {
        self.tracked.merge(&other.tracked);
        self.first_seen.merge(&other.first_seen);
    }

    /// [`StepSums::check`] of both groups, the error naming the group.
    pub fn check(&self) -> Result<(), String> {
        self.tracked.check().map_err(|e| format!("tracked: {e}"))?;
        self.first_seen
            .check()
            .map_err(|e| format!("first_seen: {e}"))
    }
}

/// The sums of [`ForecastCheck`] for one group of forecasts, per forecast step.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StepSums {
    /// Forecasts added.
    #[serde(default)]
    pub forecasts: u64,
    /// Their samples, summed (the mean sample count sets the Gaussian reference,
    /// [`crate::forecast_eval::gaussian_coverage`]).
    #[serde(default)]
    pub samples: u64,
    /// Forecasts compared at each step.
    pub n: Vec<u64>,
    /// `Σ |x − μ̂|²` (m²).
    pub err2: Vec<f64>,
    /// `Σ tr Σ̂` (m²).
    pub spread2: Vec<f64>,
    /// Forecasts with the truth inside the 1-σ ellipse.
    pub inside1: Vec<u64>,
    /// Forecasts with the truth inside the 2-σ ellipse.
    pub inside2: Vec<u64>,
    /// `Σ ES` (m): the energy score of the step's position
    /// ([`crate::forecast_eval::energy_score`], a proper score; absent in files written before
    /// it was added, then empty).
    #[serde(default)]
    pub energy: Vec<f64>,
    /// Forecasts summed in `energy` at each step (fewer than `n` once sums from such a file
    /// are merged in; then the step has no energy score).
    #[serde(default)]
    pub energy_n: Vec<u64>,
    /// Per step, `Σ ES` with the spread scaled by each factor of
    /// [`crate::forecast_eval::SPREAD_GRID`] (m, eq. ES-S of
    /// [`crate::forecast_eval::energy_scores_by_spread`]; absent in files written before it was
    /// added, then empty).
    #[serde(default)]
    pub energy_by_spread: Vec<Vec<f64>>,
    /// Forecasts summed in `energy_by_spread` at each step (as `energy_n`).
    #[serde(default)]
    pub energy_by_spread_n: Vec<u64>,
}

impl StepSums {
    fn grow(&mut self, steps: usize) {
        if self.n.len() < steps {
            self.n.resize(steps, 0);
            self.err2.resize(steps, 0.0);
            self.spread2.resize(steps, 0.0);
            self.inside1.resize(steps, 0);
            self.inside2.resize(steps, 0);
        }
        if self.energy.len() < steps {
            self.energy.resize(steps, 0.0);
            self.energy_n.resize(steps, 0);
        }
        if self.energy_by_spread.len() < steps {
            let grid = crate::forecast_eval::SPREAD_GRID.len();
            self.energy_by_spread.resize(steps, vec![0.0; grid]);
            self.energy_by_spread_n.resize(steps, 0);
        }
    }

    /// Adds one forecast (`samples[m][h]`, every sample of the same length) against `truth(h)`,
    /// the recorded position at step `h + 1` (`None` once the pedestrian has left).
    pub fn add(&mut self, samples: &Samples, truth: impl Fn(usize) -> Option<[f64; 2]>) {
        let steps = samples.first().map_or(0, Vec::len);
        if samples.len() < 2 {
            return;
        }
        self.grow(steps);
        self.forecasts += 1;
        self.samples += samples.len() as u64;
        let mut pts = Vec::with_capacity(samples.len());
        for h in 0..steps {
            let Some(x) = truth(h) else { break };
            pts.clear();
            pts.extend(samples.iter().map(|s| s[h]));
            let (mu, cov) = crate::forecast_eval::sample_mean_cov(&pts);
            let d2 = crate::forecast_eval::mahalanobis2_of(mu, cov, x);
            self.n[h] += 1;
            self.err2[h] += (x[0] - mu[0]).powi(2) + (x[1] - mu[1]).powi(2);
            self.spread2[h] += cov[0] + cov[2];
            self.inside1[h] += u64::from(d2 <= 1.0);
            self.inside2[h] += u64::from(d2 <= 4.0);
            let by_spread = crate::forecast_eval::energy_scores_by_spread(
                samples,
                h..h + 1,
                |_| x,
                &crate::forecast_eval::SPREAD_GRID,
            );
            self.energy[h] += by_spread[crate::forecast_eval::SPREAD_UNSCALED];
            self.energy_n[h] += 1;
            for (a, e) in self.energy_by_spread[h].iter_mut().zip(&by_spread) {
                *a += e;
            }
            self.energy_by_spread_n[h] += 1;
        }
    }

    /// Adds another group's sums. Never panics on sums that do not fit together (a damaged
    /// file; [`Self::check`] finds them): a step that one of `other`'s vectors lacks adds
    /// nothing there, and steps beyond `n` have no forecasts, so they report nothing.
    pub fn merge(&mut self, other: &Self) {
        self.grow(
            other
                .n
                .len()
                .max(other.energy.len())
                .max(other.energy_by_spread.len()),
        );
        self.forecasts += other.forecasts;
        self.samples += other.samples;
        let f = |v: &[f64], h: usize| v.get(h).copied().unwrap_or(0.0);
        let c = |v: &[u64], h: usize| v.get(h).copied().unwrap_or(0);
        for h in 0..other.n.len() {
            self.n[h] += other.n[h];
            self.err2[h] += f(&other.err2, h);
            self.spread2[h] += f(&other.spread2, h);
            self.inside1[h] += c(&other.inside1, h);
            self.inside2[h] += c(&other.inside2, h);
        }
        for (h, (e, n)) in other.energy.iter().zip(&other.energy_n).enumerate() {
            self.energy[h] += e;
            self.energy_n[h] += n;
        }
        for (h, (e, n)) in other
            .energy_by_spread
            .iter()
            .zip(&other.energy_by_spread_n)
            .enumerate()
        {
            for (a, b) in self.energy_by_spread[h].iter_mut().zip(e) {
                *a += b;
            }
            self.energy_by_spread_n[h] += n;
        }
    }

    /// Checks what a file read back must hold for [`Self::merge`] and the reports: the per-step
    /// vectors of each kind equally long (`n`, `err2`, `spread2`, `inside1`, `inside2`; `energy`
    /// and `energy_n`; `energy_by_spread` and `energy_by_spread_n`), one score per factor of
    /// [`crate::forecast_eval::SPREAD_GRID`] at every step, counts no larger than `n`, and every
    /// sum finite. The error names the field and the step.
    pub fn check(&self) -> Result<(), String> {
        let steps = self.n.len();
        for (name, len) in [
            ("err2", self.err2.len()),
            ("spread2", self.spread2.len()),
            ("inside1", self.inside1.len()),
            ("inside2", self.inside2.len()),
        ] {
            if len != steps {
                return Err(format!("{name} has {len} steps, n has {steps}"));
            }
        }
        if self.energy.len() != self.energy_n.len() {
            return Err(format!(
                "energy has {} steps, energy_n has {}",
                self.energy.len(),
                self.energy_n.len()
            ));
        }
        if self.energy_by_spread.len() != self.energy_by_spread_n.len() {
            return Err(format!(
                "energy_by_spread has {} steps, energy_by_spread_n has {}",
                self.energy_by_spread.len(),
                self.energy_by_spread_n.len()
            ));
        }
        let grid = crate::forecast_eval::SPREAD_GRID.len();
        for h in 0..steps
            .max(self.energy.len())
            .max(self.energy_by_spread.len())
        {
            let n = self.n.get(h).copied().unwrap_or(0);
            let counts = [
                ("inside1", self.inside1.get(h)),
                ("inside2", self.inside2.get(h)),
                ("energy_n", self.energy_n.get(h)),
                ("energy_by_spread_n", self.energy_by_spread_n.get(h)),
            ];
            if let Some((name, c)) = counts.iter().find(|(_, c)| c.is_some_and(|&c| c > n)) {
                return Err(format!(
                    "step {}: {name} = {} is more than n = {n}",
                    h + 1,
                    c.copied().unwrap_or(0)
                ));
            }
            let sums = [
                ("err2", self.err2.get(h)),
                ("spread2", self.spread2.get(h)),
                ("energy", self.energy.get(h)),
            ];
            if let Some((name, _)) = sums.iter().find(|(_, v)| v.is_some_and(|v| !v.is_finite())) {
                return Err(format!("step {}: {name} is not finite", h + 1));
            }
            if let Some(v) = self.energy_by_spread.get(h) {
                if v.len() != grid {
                    return Err(format!(
                        "step {}: energy_by_spread has {} factors, not {grid}",
                        h + 1,
                        v.len()
                    ));
                }
                if v.iter().any(|x| !x.is_finite()) {
                    return Err(format!("step {}: energy_by_spread is not finite", h + 1));
                }
            }
        }
        Ok(())
    }

    /// Samples per forecast, on average (`NaN` without forecasts).
    pub fn mean_samples(&self) -> f64 {
        self.samples as f64 / self.forecasts as f64
    }

    /// The 1-σ and 2-σ coverage of a right Gaussian forecast with the mean sample count
    /// (`NaN` without forecasts).
    pub fn reference(&self) -> (f64, f64) {
        let m = self.mean_samples();
        (
            crate::forecast_eval::gaussian_coverage(1.0, m),
            crate::forecast_eval::gaussian_coverage(2.0, m),
        )
    }

    /// The mean energy score at step `h` (1-based, m): `None` without data, or when some of the
    /// step's forecasts come from a file written before the score was added.
    pub fn energy_at(&self, h: usize) -> Option<f64> {
        let i = h.checked_sub(1)?;
        let n = *self.n.get(i).filter(|&&n| n > 0)?;
        (self.energy_n.get(i) == Some(&n)).then(|| self.energy[i] / n as f64)
    }

    /// The spread factor of [`crate::forecast_eval::SPREAD_GRID`] whose mean energy score at step
    /// `h` (1-based) is lowest, and whether it is at the grid's edge
    /// ([`crate::forecast_eval::best_spread`]): above 1 the step's forecasts are too narrow for
    /// their errors. `None` as for [`Self::energy_at`].
    pub fn best_spread_at(&self, h: usize) -> Option<(f64, bool)> {
        let i = h.checked_sub(1)?;
        let n = *self.n.get(i).filter(|&&n| n > 0)?;
        if self.energy_by_spread_n.get(i) != Some(&n) {
            return None;
        }
        crate::forecast_eval::best_spread(
            &crate::forecast_eval::SPREAD_GRID,
            self.energy_by_spread.get(i)?,
        )
    }

    /// `(RMSE, spread, 1-σ coverage, 2-σ coverage)` at step `h` (1-based), `None` without data.
    pub fn at(&self, h: usize) -> Option<(f64, f64, f64, f64)> {
        let i = h.checked_sub(1)?;
        let n = *self.n.get(i).filter(|&&n| n > 0)? as f64;
        Some((
            (self.err2[i] / n).sqrt(),
            (self.spread2[i] / n).sqrt(),
            self.inside1[i] as f64 / n,
            self.inside2[i] as f64 / n,
        ))
    }
}

/// The outcome of one closed-loop run.
#[derive(Clone, Debug)]
pub struct RunOutcome {
    /// DESIGN §4 metrics.
    pub metrics: Metrics,
    /// Wall time of each control update (prediction + optimization), ms.
    pub comp_ms: Vec<f64>,
    /// Control steps whose plan was [`Status::NoFeasibleSample`].
    pub infeasible_steps: u32,
    /// Control steps at which more than [`CAPACITY`] pedestrians were visible.
    pub capped_steps: u32,
    /// Largest number of pedestrians visible at a control step.
    pub max_visible: usize,
    /// Forecasts that ended before the controller horizon and were held.
    pub held_forecasts: u32,
    /// Every (check, pedestrian) pair closer than `r_c`.
    pub collision_events: Vec<CollisionEvent>,
    /// The forecasts given to the controller against the recorded futures.
    pub forecast_check: ForecastCheck,
    /// The trace, when asked for.
    pub trace: Option<Trace>,
}

/// What one control step decided, for the loop's shared bookkeeping.
struct AppliedStep {
    /// The control applied for the next `Δt`.
    control: [f64; 2],
    /// Wall time (ms) of this step if it was a control update (the computation time), taken
    /// right after the solve.
    comp_ms: Option<f64>,
    /// The plan was feasible.
    feasible: bool,
    /// The step had no feasible sample (counted in `infeasible_steps`).
    infeasible: bool,
    /// The plan's objective / largest constraint value.
    max_risk: f32,
    /// Planned positions (only when tracing).
    plan: Vec<[f64; 2]>,
    /// Pedestrian snapshots (only when tracing).
    pedestrians: Vec<PedSnapshot>,
}

struct Forecast {
    origin: Vec2,
    moments: Vec<Moments>,
    made_at: f64,
    /// The observed position at `made_at` in `f64` (`origin` rounded to `f32` is the core's).
    position: [f64; 2],
    /// The raw samples the moments came from (for the baselines).
    samples: Samples,
    /// Observed positions the forecast was made from.
    history_len: usize,
}

fn v2(p: [f64; 2]) -> Vec2 {
    Vec2::new(p[0] as f32, p[1] as f32)
}

/// Forecast of pedestrian `id` at simulation time `t` from its observed past (positions at
/// `t − j·Δt_pred` while present), reduced to per-step moments.
#[allow(clippy::too_many_arguments)]
fn forecast(
    crowd: &Crowd,
    predictor: &dyn Predictor,
    spec: &ForecastSpec,
    id: u32,
    now: [f64; 2],
    t: f64,
    states: &[(u32, [f64; 4])],
    rng_seed: u64,
) -> Result<Forecast, String> {
    let history = crowd.history(id, now, t, spec.dt, HISTORY);
    let neighbours = crate::predict::neighbours_of(states, id);
    let mut rng = Pcg64Mcg::seed_from_u64(rng_seed);
    let q = Query {
        id,
        time: t,
        grid: crowd.grid(t),
        history: &history,
        neighbours: &neighbours,
    };
    let samples = predictor
        .predict(&q, spec, &mut rng)
        .map_err(|e| e.to_string())?;
    let h = samples.first().map(Vec::len).unwrap_or(0);
    if samples.iter().any(|s| s.len() != h) {
        return Err(format!(
            "pedestrian {id} at t={t}: samples of unequal length"
        ));
    }
    let mut moments = Vec::with_capacity(h);
    let mut buf = Vec::with_capacity(samples.len());
    for step in 0..h {
        buf.clear();
        buf.extend(samples.iter().map(|s| v2(s[step])));
        moments.push(sample_moments(&buf).map_err(|e| format!("pedestrian {id} at t={t}: {e}"))?);
    }
    Ok(Forecast {
        origin: v2(now),
        moments,
        made_at: t,
        position: now,
        samples,
        history_len: history.len(),
    })
}

/// Moments on the controller grid for a zero-order-hold world: at `τ = age + (k+1)·Δt` after
/// the forecast, node `⌊τ/Δt_pred⌋` (node 0 = the observed position with zero covariance,
/// node `j` = forecast step `j`), held at the last step past its end. This matches a replay
/// that holds each 0.4 s row until the next (the reference's lagging hold, DESIGN ref. §2.2,
/// aligned with the forecast time). Returns the moments and whether the forecast was held.
fn zoh_moments(f: &Forecast, age: f64, dt_pred: f64, dt: f64) -> ([Moments; 40], bool) {
    let origin = Moments {
        mean: f.origin,
        cov: drcc_core::Sym2::ZERO,
    };
    let mut out = [origin; 40];
    let mut held = false;
    for (k, m) in out.iter_mut().enumerate() {
        let tau = age + (k + 1) as f64 * dt;
        let j = (tau / dt_pred + 1e-6).floor() as usize;
        if j > 0 {
            held |= j > f.moments.len();
            if let Some(last) = f.moments.get(j.min(f.moments.len()).wrapping_sub(1)) {
                *m = *last;
            }
        }
    }
    (out, held)
}

/// Runs one closed loop with DRCC-MPC ([`run_method`] with [`Method::Drcc`]).
pub fn run(
    crowd: &Crowd,
    predictor: &dyn Predictor,
    setup: &RunSetup,
) -> Result<RunOutcome, String> {
    run_method(crowd, predictor, setup, &Method::Drcc)
}

/// Runs one closed loop with `method`: DRCC-MPC (the core's controller configured by
/// `setup.config`), or a baseline [`Planner`] on the same plant, crowd, forecasts, metrics and
/// timing. A baseline sees every visible pedestrian (no [`CAPACITY`]) with its forecast
/// samples; planners that use no forecast (BIC) are not forecast for, and their updates are
/// timed without it. `comp_ms` holds one entry per control *update* (every step for
/// DRCC-MPC, BIC and the entropic search; every 0.4 s for the exhaustive search).
pub fn run_method(
    crowd: &Crowd,
    predictor: &dyn Predictor,
    setup: &RunSetup,
    method: &Method,
) -> Result<RunOutcome, String> {
    let mut planner: Option<Box<dyn Planner>> = method.planner(setup.start, setup.goal);
    let forecasting = planner.as_ref().is_none_or(|p| p.uses_forecasts());
    // The plant's `f32` step (0.1f32 = 0.10000000149…) rounded to the microsecond, so that
    // `k·Δt` lands on the 0.4 s rows exactly instead of drifting past them.
    let dt = (f64::from(setup.config.plant.dt) * 1e6).round() / 1e6;
    let r_c = f64::from(setup.config.risk.collision_radius);
    let steps = (setup.duration / dt).round() as usize;
    let refresh = ((setup.spec.dt / dt).round() as usize).max(1);
    let mut controller = Box::new(EvalController::new(setup.config).map_err(|e| e.to_string())?);
    let mut preds = Box::new(EvalPredictions::new());
    let mut rng = Pcg64Mcg::seed_from_u64(combine(setup.seed, 0xC047_0011));
    let goal = setup.goal;
    let mut robot = setup.start;
    let mut path = Vec::with_capacity(steps + 1);
    let mut peds_at = Vec::with_capacity(steps + 1);
    let mut forecasts: HashMap<u32, Forecast> = HashMap::new();
    let mut comp_ms = Vec::with_capacity(steps);
    let (mut infeasible, mut capped, mut max_visible, mut held) = (0u32, 0u32, 0usize, 0u32);
    let mut trace = setup.trace.then(Trace::default);
    let mut first_seen: HashMap<u32, f64> = HashMap::new();
    let mut events = Vec::new();
    let mut last_infeasible = false;
    let mut measured_at = 0.0;
    let mut check = ForecastCheck::default();
    let mut made: Vec<u32> = Vec::new();

    for k in 0..=steps {
        let t = k as f64 * dt;
        let present = crowd.present(t);
        for (id, p) in &present {
            let seen = *first_seen.entry(*id).or_insert(t);
            let d = ((p[0] - robot[0]).powi(2) + (p[1] - robot[1]).powi(2)).sqrt();
            if d < r_c {
                events.push(CollisionEvent {
                    time: t,
                    id: *id,
                    distance: d,
                    visible_for: t - seen,
                    after_infeasible: k > 0 && last_infeasible,
                });
            }
        }
        path.push(robot);
        peds_at.push(present.iter().map(|(_, p)| *p).collect::<Vec<_>>());
        if k == steps {
            break;
        }
        let timer = Instant::now();
        if k % refresh == 0 {
            forecasts.clear();
            measured_at = t;
        }
        forecasts.retain(|id, _| present.iter().any(|(i, _)| i == id));
        // The crowd's state (positions and velocities), computed once per step if a new
        // forecast needs it: the neighbours of every query.
        let mut states: Option<Vec<(u32, [f64; 4])>> = None;
        for (id, p) in &present {
            if forecasting && !forecasts.contains_key(id) {
                let seed = combine(combine(setup.seed, k as u64), u64::from(*id));
                let st = states.get_or_insert_with(|| crowd.states(&present, t, setup.spec.dt));
                let f = forecast(crowd, predictor, &setup.spec, *id, *p, t, st, seed)?;
                forecasts.insert(*id, f);
                made.push(*id);
            }
        }
        // Nearest first; keep at most CAPACITY.
        let mut order: Vec<(f64, u32)> = present
            .iter()
            .map(|(id, p)| ((p[0] - robot[0]).powi(2) + (p[1] - robot[1]).powi(2), *id))
            .collect();
        order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        max_visible = max_visible.max(order.len());
        let traced = trace.is_some();
        let step = if let Some(pl) = planner.as_mut() {
            let none: Samples = Vec::new();
            let peds: Vec<PedestrianForecast<'_>> = order
                .iter()
                .filter_map(|(_, id)| {
                    let pos = present.iter().find(|(i, _)| i == id).map(|(_, p)| *p)?;
                    Some(match forecasts.get(id) {
                        Some(f) => PedestrianForecast {
                            id: *id,
                            position: pos,
                            origin: f.position,
                            made_at: f.made_at,
                            samples: &f.samples,
                        },
                        None => PedestrianForecast {
                            id: *id,
                            position: pos,
                            origin: pos,
                            made_at: t,
                            samples: &none,
                        },
                    })
                })
                .collect();
            let input = PlannerInput {
                time: t,
                robot,
                goal,
                dt,
                dt_pred: setup.spec.dt,
                measured_at,
                interpolation: crowd.interpolation,
                pedestrians: &peds,
            };
            let st = pl.step(&input).map_err(|e| format!("t={t}: {e}"))?;
            let elapsed = timer.elapsed().as_secs_f64() * 1e3;
            let u = st.control;
            if !(u[0].is_finite() && u[1].is_finite()) {
                return Err(format!("t={t}: non-finite control {u:?}"));
            }
            AppliedStep {
                control: u,
                comp_ms: st.updated.then_some(elapsed),
                feasible: st.feasible,
                infeasible: !st.feasible,
                max_risk: st.objective as f32,
                plan: if traced { st.plan } else { Vec::new() },
                pedestrians: if traced {
                    peds.iter()
                        .map(|pf| PedSnapshot {
                            id: pf.id,
                            position: pf.position,
                            forecast_time: pf.made_at,
                            origin: v2(pf.origin),
                            moments: forecasts
                                .get(&pf.id)
                                .map(|f| f.moments.clone())
                                .unwrap_or_default(),
                        })
                        .collect()
                } else {
                    Vec::new()
                },
            }
        } else {
            if order.len() > CAPACITY {
                capped += 1;
                order.truncate(CAPACITY);
            }
            preds.clear();
            for (_, id) in &order {
                let f = &forecasts[id];
                let age = t - f.made_at;
                let h = if crowd.interpolation == Interpolation::ZeroOrderHold {
                    let (steps, h) = zoh_moments(f, age, setup.spec.dt, dt);
                    preds.push(*id, &steps).map_err(|e| format!("t={t}: {e}"))?;
                    h
                } else {
                    preds
                        .push_forecast(
                            *id,
                            f.origin,
                            &f.moments,
                            setup.spec.dt as f32,
                            age as f32,
                            dt as f32,
                        )
                        .map_err(|e| format!("t={t}: {e}"))?
                };
                held += u32::from(h);
            }
            let plan = match setup.backend {
                Backend::Cpu => *controller
                    .step(v2(robot), v2(goal), &preds, &mut rng)
                    .map_err(|e| format!("t={t}: {e}"))?,
                Backend::Gpu => gpu_step(&mut controller, v2(robot), v2(goal), &preds, &mut rng)
                    .map_err(|e| format!("t={t}: {e}"))?,
            };
            let elapsed = timer.elapsed().as_secs_f64() * 1e3;
            AppliedStep {
                control: [f64::from(plan.control.x), f64::from(plan.control.y)],
                comp_ms: Some(elapsed),
                feasible: plan.status == Status::Feasible,
                infeasible: plan.status == Status::NoFeasibleSample,
                max_risk: plan.max_risk,
                plan: if traced {
                    plan.positions
                        .iter()
                        .map(|p| [f64::from(p.x), f64::from(p.y)])
                        .collect()
                } else {
                    Vec::new()
                },
                pedestrians: if traced {
                    order
                        .iter()
                        .map(|(_, id)| {
                            let f = &forecasts[id];
                            let pos = present
                                .iter()
                                .find(|(i, _)| i == id)
                                .map(|(_, p)| *p)
                                .unwrap_or([0.0; 2]);
                            PedSnapshot {
                                id: *id,
                                position: pos,
                                forecast_time: f.made_at,
                                origin: f.origin,
                                moments: f.moments.clone(),
                            }
                        })
                        .collect()
                } else {
                    Vec::new()
                },
            }
        };
        comp_ms.extend(step.comp_ms);
        // Outside the timed update: score the forecasts made at this step.
        for id in made.drain(..) {
            if let Some(f) = forecasts.get(&id) {
                let at = |h: usize| crowd.position(id, f.made_at + (h + 1) as f64 * setup.spec.dt);
                check.add(f.history_len, &f.samples, at);
            }
        }
        last_infeasible = step.infeasible;
        if last_infeasible {
            infeasible += 1;
        }
        let u = step.control;
        if let Some(tr) = trace.as_mut() {
            tr.snapshots.push(Snapshot {
                time: t,
                robot,
                plan: step.plan,
                control: u,
                feasible: step.feasible,
                max_risk: step.max_risk,
                pedestrians: step.pedestrians,
            });
        }
        robot = [robot[0] + u[0] * dt, robot[1] + u[1] * dt];
    }
    let metrics = Metrics::from_path(&path, &peds_at, goal, dt, r_c);
    if let Some(tr) = trace.as_mut() {
        tr.robot = path;
    }
    Ok(RunOutcome {
        metrics,
        comp_ms,
        infeasible_steps: infeasible,
        capped_steps: capped,
        max_visible,
        held_forecasts: held,
        collision_events: events,
        forecast_check: check,
        trace,
    })
}

/// Whether a run starting at `start` begins within `r_c` of a pedestrian present at `t = 0`
/// (such runs are excluded from the means, DESIGN §4).
pub fn starts_in_collision(crowd: &Crowd, start: [f64; 2], collision_radius: f64) -> bool {
    crowd.present(0.0).iter().any(|(_, p)| {
        ((p[0] - start[0]).powi(2) + (p[1] - start[1]).powi(2)).sqrt() < collision_radius
    })
}
