//! Running an evaluation: the scenes and forecasters loaded once, every (method, scene, ε, run)
//! job in one parallel pool with one progress bar, each job one closed-loop run recorded as a
//! [`RunRecord`] (the rows of the CSV and JSON files). Deterministic per run seed whatever the
//! number of threads (timings aside).

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::data::{self, DataDir, DataError};
use crate::forecasters::{ForecasterError, build_predictor};
use crate::motion::Motion;
use crate::output::progress_bar;
use crate::planners::drcc::controller_config;
use crate::predict::{ForecastSpec, PredictError, Predictor, SpreadScaled};
use crate::scene::{LoadedScene, load_scene, scene_clock};
use crate::scoring::ForecastCheck;
use crate::seeds::run_seed;
use crate::sim::{self, CollisionEvent, Metrics, RunSetup};
use crate::stats::TimeStats;

use super::EvalOptions;

/// Why an evaluation could not start (a failed *run* is recorded in its [`RunRecord`]).
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// A data file (start positions, a scene) could not be read.
    #[error(transparent)]
    Data(#[from] DataError),
    /// A forecaster could not be built.
    #[error(transparent)]
    Forecaster(#[from] ForecasterError),
    /// The spread factors are out of range.
    #[error(transparent)]
    Spread(#[from] PredictError),
    /// A run index beyond the start positions file.
    #[error("run {run} out of range 1..={max}")]
    RunOutOfRange {
        /// The run asked for.
        run: usize,
        /// The number of start positions.
        max: usize,
    },
}

/// The result of one run, as written to CSV / JSON.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    /// Scene.
    pub scene: String,
    /// Run index (1-based).
    pub run: usize,
    /// ε.
    pub epsilon: f64,
    /// Method label (see [`EvalOptions::method`]).
    pub method: String,
    /// Run seed, written as a decimal string ([`seed_text`]).
    #[serde(with = "seed_text")]
    pub seed: u64,
    /// Start position.
    pub start: [f64; 2],
    /// Excluded because the start is within `r_c` of a pedestrian at t = 0 (not simulated).
    pub excluded: bool,
    /// Error message, if the run failed.
    pub error: Option<String>,
    /// Metrics (absent when excluded or failed).
    pub metrics: Option<Metrics>,
    /// Control-update timing of this run.
    pub comp: TimeStats,
    /// Every control update's wall time (ms).
    pub comp_ms: Vec<f64>,
    /// Control steps without a feasible sample.
    pub infeasible_steps: u32,
    /// Control steps with more than `CAPACITY` visible pedestrians.
    pub capped_steps: u32,
    /// Most pedestrians visible at one control step.
    pub max_visible: usize,
    /// Forecasts held past their end.
    pub held_forecasts: u32,
    /// Every (check, pedestrian) pair closer than `r_c`.
    #[serde(default)]
    pub collision_events: Vec<CollisionEvent>,
    /// The forecasts given to the controller against the recorded futures (empty for methods
    /// that do not forecast, and in files written before it existed).
    #[serde(default)]
    pub forecast_check: ForecastCheck,
    /// Motion and social-navigation metrics ([`Motion`]; absent when excluded or failed, and
    /// in files written before they existed, which then show n/a).
    #[serde(default)]
    pub motion: Option<Motion>,
}

/// The file written by `eval` (and read by `merge`).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct EvalFile {
    /// Free-form description of how it was made.
    pub meta: serde_json::Value,
    /// Per-run results.
    pub runs: Vec<RunRecord>,
}

struct Job {
    row: usize,
    scene: usize,
    run: usize,
    epsilon: f64,
}

/// Runs the evaluation. Deterministic per run seed whatever the number of threads (timings
/// aside).
pub fn evaluate(data: &DataDir, opts: &EvalOptions) -> Result<Vec<RunRecord>, EvalError> {
    evaluate_set(data, opts, std::slice::from_ref(opts))
}

/// Runs several methods (`rows`, e.g. [`super::all_methods`]) on the same runs in one parallel pool
/// with one progress bar. `base` fixes what the rows share: runs, shard, scenes, forecaster,
/// samples, clock, interpolation, start index and progress; each row brings its method, risk
/// model, allocation, ε list and backend. Records come row by row, then by scene, ε and run.
pub fn evaluate_set(
    data: &DataDir,
    base: &EvalOptions,
    rows: &[EvalOptions],
) -> Result<Vec<RunRecord>, EvalError> {
    let opts = base;
    let spec = ForecastSpec {
        samples: opts.samples,
        ..ForecastSpec::default()
    };
    // The runs are checked before the scenes and forecasters are loaded (a learned forecaster
    // is fitted at start-up).
    let starts = data::load_start_positions(&data.start_positions())?;
    let runs: Vec<usize> = match opts.shard {
        Some((i, n)) => opts.runs.iter().copied().filter(|r| r % n == i).collect(),
        None => opts.runs.clone(),
    };
    for &r in &runs {
        if r == 0 || r > starts.len() {
            return Err(EvalError::RunOutOfRange {
                run: r,
                max: starts.len(),
            });
        }
    }
    let mut scenes = Vec::new();
    for &s in &opts.scenes {
        let clock = scene_clock(s, opts.eth_time_scale);
        let sc = load_scene(data, s, opts.start_index, clock, opts.interpolation)?;
        let pr = SpreadScaled::wrap(
            build_predictor(data, &opts.predictor, &sc, &spec)?,
            opts.spread_scale,
            opts.spread_scale_fresh,
        )?;
        scenes.push((sc, pr));
    }
    let mut jobs = Vec::new();
    for (ri, row) in rows.iter().enumerate() {
        for si in 0..scenes.len() {
            for epsilon in row.run_epsilons() {
                for &run in &runs {
                    jobs.push(Job {
                        row: ri,
                        scene: si,
                        run,
                        epsilon,
                    });
                }
            }
        }
    }
    let pb = progress_bar(opts.progress, jobs.len() as u64, "runs ({eta} left) {msg}");
    let methods: Vec<String> = rows.iter().map(EvalOptions::method).collect();
    let records: Vec<RunRecord> = jobs
        .par_iter()
        .map(|job| {
            let (sc, pr) = &scenes[job.scene];
            let start = starts[job.run - 1];
            let rec = run_one(
                sc,
                pr.as_ref(),
                &rows[job.row],
                &spec,
                job.run,
                start,
                job.epsilon,
                &methods[job.row],
            );
            pb.inc(1);
            rec
        })
        .collect();
    pb.finish_and_clear();
    Ok(records)
}

#[allow(clippy::too_many_arguments)]
fn run_one(
    sc: &LoadedScene,
    predictor: &dyn Predictor,
    opts: &EvalOptions,
    spec: &ForecastSpec,
    run: usize,
    start: [f64; 2],
    epsilon: f64,
    method: &str,
) -> RunRecord {
    let seed = run_seed(sc.name.as_str(), run, epsilon);
    let config = controller_config(opts.model, opts.allocation, epsilon, &opts.control);
    let r_c = f64::from(config.risk.collision_radius);
    let mut rec = RunRecord {
        scene: sc.name.as_str().to_string(),
        run,
        epsilon: if opts.epsilon_free() { 0.0 } else { epsilon },
        method: method.to_string(),
        seed,
        start,
        excluded: sim::starts_in_collision(&sc.crowd, start, r_c),
        error: None,
        metrics: None,
        comp: TimeStats::default(),
        comp_ms: Vec::new(),
        infeasible_steps: 0,
        capped_steps: 0,
        max_visible: 0,
        held_forecasts: 0,
        collision_events: Vec::new(),
        forecast_check: ForecastCheck::default(),
        motion: None,
    };
    if rec.excluded {
        return rec;
    }
    let setup = RunSetup {
        start,
        goal: [-start[0], -start[1]],
        duration: sim::RUN_DURATION,
        config,
        spec: *spec,
        seed,
        trace: false,
        backend: opts.backend,
    };
    match sim::run_method(&sc.crowd, predictor, &setup, &opts.method) {
        Ok(out) => {
            rec.metrics = Some(out.metrics);
            rec.motion = Some(out.motion);
            rec.comp = TimeStats::of(&out.comp_ms);
            rec.comp_ms = out.comp_ms;
            rec.infeasible_steps = out.infeasible_steps;
            rec.capped_steps = out.capped_steps;
            rec.max_visible = out.max_visible;
            rec.held_forecasts = out.held_forecasts;
            rec.collision_events = out.collision_events;
            rec.forecast_check = out.forecast_check;
        }
        Err(e) => rec.error = Some(e.to_string()),
    }
    rec
}

/// Seeds in the JSON files as decimal strings: as JSON numbers, seeds above 2⁵³ lose digits in
/// jq or JavaScript, and a file filtered through them would then fail `drcc merge`. Files that
/// hold seeds as numbers (written before) still load; a number that is not an exact integer
/// (a rounded seed) is refused, saying so.
pub mod seed_text {
    use serde::de::{self, Visitor};
    use serde::{Deserializer, Serializer};

    /// Writes `seed` as a string.
    pub fn serialize<S: Serializer>(seed: &u64, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&seed.to_string())
    }

    /// Reads a seed written as a string or as an integer.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<u64, D::Error> {
        struct Seed;
        impl Visitor<'_> for Seed {
            type Value = u64;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("a seed: a decimal string or an integer below 2^64")
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<u64, E> {
                v.parse()
                    .map_err(|_| E::custom(format!("seed {v:?} is not an integer below 2^64")))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<u64, E> {
                Ok(v)
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<u64, E> {
                u64::try_from(v).map_err(|_| E::custom(format!("seed {v} is negative")))
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<u64, E> {
                Err(E::custom(format!(
                    "seed {v} is not an exact integer (rounded by a JSON tool? drcc writes seeds as strings)"
                )))
            }
        }
        d.deserialize_any(Seed)
    }
}

/// A run record read back that cannot be right: the field and what is wrong.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{field} {problem}")]
pub struct RecordError {
    /// The field.
    pub field: &'static str,
    /// What is wrong with it.
    pub problem: String,
}

impl RunRecord {
    /// Checks what a record read back must hold: ε 0 (a method that ignores it) or in (0, 1), a
    /// 1-based run, a finite start, and metrics, timings and collision distances that are finite
    /// and not negative, with `success` meaning no collision, and motion metrics that can be
    /// ([`Motion::invalid`]).
    pub fn check(&self) -> Result<(), RecordError> {
        let bad = |field, problem: String| Err(RecordError { field, problem });
        let non_negative = |v: f64| v.is_finite() && v >= 0.0;
        if !(self.epsilon == 0.0 || (self.epsilon > 0.0 && self.epsilon < 1.0)) {
            return bad(
                "epsilon",
                format!("= {}: not 0 (ε-free) or in (0, 1)", self.epsilon),
            );
        }
        if self.run == 0 {
            return bad("run", "= 0: runs count from 1".into());
        }
        if !self.start.iter().all(|x| x.is_finite()) {
            return bad("start", format!("= {:?}: not finite", self.start));
        }
        if let Some(m) = &self.metrics {
            if let Some(d) = m.min_distance.filter(|d| !non_negative(*d)) {
                return bad(
                    "metrics.min_distance",
                    format!("= {d}: negative or not finite"),
                );
            }
            for (field, v) in [
                ("metrics.positional_cost", m.positional_cost),
                ("metrics.final_goal_distance", m.final_goal_distance),
            ] {
                if !non_negative(v) {
                    return bad(field, format!("= {v}: negative or not finite"));
                }
            }
            if m.success != (m.collisions == 0) {
                return bad(
                    "metrics.success",
                    format!("= {} with {} collisions", m.success, m.collisions),
                );
            }
        }
        if let Some((field, problem)) = self.motion.as_ref().and_then(Motion::invalid) {
            return bad(field, problem);
        }
        if let Some(t) = self.comp_ms.iter().find(|t| !non_negative(**t)) {
            return bad("comp_ms", format!("holds {t}: negative or not finite"));
        }
        if let Some(e) = self
            .collision_events
            .iter()
            .find(|e| !(non_negative(e.distance) && non_negative(e.time)))
        {
            return bad(
                "collision_events",
                format!(
                    "holds a distance {} at time {}: negative or not finite",
                    e.distance, e.time
                ),
            );
        }
        Ok(())
    }
}
