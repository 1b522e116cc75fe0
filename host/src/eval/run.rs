//! Running an evaluation: the scenes and forecasters loaded once, every (method, scene, ε, run)
//! job in one parallel pool with one progress bar, each job one closed-loop run recorded as a
//! [`RunRecord`] (the rows of the CSV and JSON files). Deterministic per run seed whatever the
//! number of threads (timings aside).

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::crowd::scenario::{self, CrowdNavParams, Layout};
use crate::crowd::{CrowdError, CrowdParams, GoalTolerance, ReactiveCrowd};
use crate::data::{self, DataDir, DataError};
use crate::forecasters::{ForecasterError, build_layout_predictor, build_predictor};
use crate::motion::Motion;
use crate::output::progress_bar;
use drcc_core::ControllerConfig;

use crate::planners::drcc::{controller_config, with_robot};
use crate::planners::{Backend, Method};
use crate::predict::{ForecastSpec, PredictError, Predictor, SpreadScaled};
use crate::replay::Crowd;
use crate::scene::{LoadedScene, load_scene, scene_clock};
use crate::scoring::ForecastCheck;
use crate::seeds::{combine, hash_str, run_seed};
use crate::sim::{self, CollisionEvent, EpisodeOutcome, EpisodeRules, Metrics, RunSetup, World};
use crate::stats::TimeStats;

use super::{CrowdOptions, EvalOptions};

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
    /// The crowd or a scenario cannot be simulated.
    #[error(transparent)]
    Crowd(#[from] CrowdError),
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
    /// How the episode ended (reactive crowds only; absent in replay runs and older files).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub episode: Option<EpisodeOutcome>,
}

/// The file written by `eval` (and read by `merge`).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct EvalFile {
    /// Free-form description of how it was made.
    pub meta: serde_json::Value,
    /// Per-run results.
    pub runs: Vec<RunRecord>,
}

/// A scenario of the evaluation: a recorded scene (replayed or data-seeded) or one of
/// CrowdNav's layouts with a number of humans.
#[derive(Clone, Copy)]
enum Setting {
    Scene(usize),
    Layout(usize),
}

struct Job {
    row: usize,
    setting: Setting,
    run: usize,
    epsilon: f64,
}

/// Radius (m) of a data-seeded human: half the collision radius `r_c = 0.4`, so the robot's
/// disk is the same size and two humans keep their centres 0.4 m apart, as `r_c` does.
pub const DATA_SEEDED_RADIUS: f64 = 0.2;

/// The crowd's behaviour for one run: CrowdNav's parameters with the evaluation's model and
/// the robot's visibility; a data-seeded crowd's walkers land on their goals and leave.
fn crowd_params(crowd: &CrowdOptions, visible: bool, dt: f64, crowdnav: bool) -> CrowdParams {
    let mut p = CrowdParams::CROWDNAV;
    p.kind = crowd.kind;
    p.robot_visible = visible;
    if !crowdnav {
        // A data-seeded walker lands on its goal and leaves (module docs of crate::crowd).
        p.arrival_time = dt;
        p.goal_tolerance = GoalTolerance::Distance(1e-6);
    }
    p
}

/// The data-seeded crowd of a run in the recording `recorded` ([`scenario::data_seeded`] over
/// the run's 10 s, humans of [`DATA_SEEDED_RADIUS`]), moved every `dt`; the robot, of radius
/// `r_c − DATA_SEEDED_RADIUS`, visible as `crowd` says.
pub fn data_seeded_world(
    recorded: &Crowd,
    crowd: &CrowdOptions,
    dt: f64,
    r_c: f64,
) -> Result<World<'static>, CrowdError> {
    let humans = scenario::data_seeded(recorded, sim::RUN_DURATION, dt, DATA_SEEDED_RADIUS);
    let params = crowd_params(crowd, crowd.visible_in_recording(), dt, false);
    Ok(World::Reactive {
        crowd: Box::new(ReactiveCrowd::new(humans, params, dt)?),
        robot_radius: r_c - DATA_SEEDED_RADIUS,
    })
}

/// One CrowdNav episode, ready for [`sim::run_world`]: the world, its rules, the run's setup
/// and the method, all sized for CrowdNav's robot.
pub struct LayoutRun {
    /// The humans, at step 0.
    pub world: World<'static>,
    /// CrowdNav's rules: the goal within the robot's radius, the first collision, the
    /// discomfort distance.
    pub rules: EpisodeRules,
    /// The run: from `(0, −R)` to `(0, R)` for the time limit, with the episode's seed.
    pub setup: RunSetup,
    /// The method for CrowdNav's robot ([`Method::for_robot`]).
    pub method: Method,
}

/// CrowdNav episode `run` of `layout` at `epsilon` (`eval` and `demo` both run it this way, so
/// `demo --run R` draws `eval`'s episode `R`). Its humans are placed from
/// `combine(hash(name), run)` (`name` = [`CrowdOptions::layout_seed_name`]: the same humans for
/// every method and ε), moved every control step. `config` takes the robot's size and speed
/// ([`with_robot`]); the seed is [`CrowdOptions::layout_seed`].
#[allow(clippy::too_many_arguments)]
pub fn layout_run(
    layout: Layout,
    params: &CrowdNavParams,
    crowd: &CrowdOptions,
    method: &Method,
    config: ControllerConfig,
    spec: &ForecastSpec,
    backend: Backend,
    trace: bool,
    run: usize,
    epsilon: f64,
) -> Result<LayoutRun, CrowdError> {
    let r_c = params.robot_radius + params.human_radius;
    let config = with_robot(config, r_c, params.robot_v_pref);
    let dt = f64::from(config.plant.dt());
    let name = crowd.layout_seed_name(layout, params.humans);
    let humans = scenario::crowdnav_humans(layout, params, combine(hash_str(&name), run as u64))?;
    let c = ReactiveCrowd::new(
        humans,
        crowd_params(crowd, crowd.visible_in_layout(), dt, true),
        dt,
    )?;
    let (start, goal) = params.robot();
    Ok(LayoutRun {
        world: World::Reactive {
            crowd: Box::new(c),
            robot_radius: params.robot_radius,
        },
        rules: EpisodeRules {
            goal_tolerance: Some(params.robot_radius),
            end_at_collision: true,
            discomfort_dist: params.discomfort_dist,
        },
        setup: RunSetup {
            start,
            goal,
            duration: params.time_limit,
            config,
            spec: *spec,
            seed: crowd.layout_seed(layout, params.humans, run, epsilon),
            trace,
            backend,
        },
        method: method.for_robot(r_c, params.robot_v_pref),
    })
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
    opts.crowd.check(&opts.predictor)?;
    let mut layouts: Vec<(Layout, CrowdNavParams)> = Vec::new();
    for &l in &opts.crowd.layouts {
        for &h in &opts.crowd.humans {
            layouts.push((l, opts.crowd.layout_params(h)?));
        }
    }
    let layout_predictor = if layouts.is_empty() {
        None
    } else {
        Some(SpreadScaled::wrap(
            build_layout_predictor(data, &opts.predictor, &spec)?,
            opts.spread_scale,
            opts.spread_scale_fresh,
        )?)
    };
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
    let settings: Vec<Setting> = (0..scenes.len())
        .map(Setting::Scene)
        .chain((0..layouts.len()).map(Setting::Layout))
        .collect();
    for (ri, row) in rows.iter().enumerate() {
        for &setting in &settings {
            for epsilon in row.run_epsilons() {
                for &run in &runs {
                    jobs.push(Job {
                        row: ri,
                        setting,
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
            let rec = match job.setting {
                Setting::Scene(si) => {
                    let (sc, pr) = &scenes[si];
                    let start = starts[job.run - 1];
                    run_one(
                        sc,
                        pr.as_ref(),
                        &rows[job.row],
                        &spec,
                        job.run,
                        start,
                        job.epsilon,
                        &methods[job.row],
                    )
                }
                Setting::Layout(li) => {
                    let (layout, params) = &layouts[li];
                    let pr = layout_predictor.as_ref().map(|p| p.as_ref());
                    run_layout(
                        *layout,
                        params,
                        pr.expect("a layout has a predictor"),
                        &rows[job.row],
                        &spec,
                        job.run,
                        job.epsilon,
                        &methods[job.row],
                    )
                }
            };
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
    let mut rec = RunRecord::blank(
        opts.crowd.scene_label(sc.name),
        run,
        if opts.epsilon_free() { 0.0 } else { epsilon },
        method,
        seed,
        start,
        sim::starts_in_collision(&sc.crowd, start, r_c),
    );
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
    let world = if opts.crowd.kind.reactive() {
        match data_seeded_world(&sc.crowd, &opts.crowd, f64::from(config.plant.dt()), r_c) {
            Ok(w) => w,
            Err(e) => {
                rec.error = Some(e.to_string());
                return rec;
            }
        }
    } else {
        World::Replay(&sc.crowd)
    };
    finish(
        rec,
        sim::run_world(
            world,
            predictor,
            &setup,
            &opts.method,
            &EpisodeRules::FULL_RUN,
        ),
    )
}

/// One CrowdNav episode: the humans of `layout` placed from the episode's seed (the same for
/// every method and ε), the robot from `(0, −R)` to `(0, R)` with CrowdNav's radius and speed,
/// up to 25 s, ended at the goal or at a collision.
#[allow(clippy::too_many_arguments)]
fn run_layout(
    layout: Layout,
    params: &CrowdNavParams,
    predictor: &dyn Predictor,
    opts: &EvalOptions,
    spec: &ForecastSpec,
    run: usize,
    epsilon: f64,
    method: &str,
) -> RunRecord {
    let mut rec = RunRecord::blank(
        opts.crowd.layout_label(layout, params.humans),
        run,
        if opts.epsilon_free() { 0.0 } else { epsilon },
        method,
        opts.crowd.layout_seed(layout, params.humans, run, epsilon),
        params.robot().0,
        false,
    );
    let config = controller_config(opts.model, opts.allocation, epsilon, &opts.control);
    let episode = layout_run(
        layout,
        params,
        &opts.crowd,
        &opts.method,
        config,
        spec,
        opts.backend,
        false,
        run,
        epsilon,
    );
    match episode {
        Ok(lr) => finish(
            rec,
            sim::run_world(lr.world, predictor, &lr.setup, &lr.method, &lr.rules),
        ),
        Err(e) => {
            rec.error = Some(e.to_string());
            rec
        }
    }
}

/// `rec` completed with a run's outcome (or its error).
fn finish(mut rec: RunRecord, outcome: Result<sim::RunOutcome, sim::RunError>) -> RunRecord {
    match outcome {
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
            rec.episode = out.episode;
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
    /// The record of a run not simulated yet: its identity, no metrics, no error.
    pub fn blank(
        scene: String,
        run: usize,
        epsilon: f64,
        method: &str,
        seed: u64,
        start: [f64; 2],
        excluded: bool,
    ) -> Self {
        Self {
            scene,
            run,
            epsilon,
            method: method.to_string(),
            seed,
            start,
            excluded,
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
            episode: None,
        }
    }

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
