//! The closed loop: replayed crowd, forecaster, planner (DRCC-MPC or a baseline, one
//! [`Planner`] interface), single-integrator robot, and the metrics of DESIGN §4.
//!
//! Schedule (one run, `T = 10 s`, `Δt = 0.1 s`): for `k = 0 … 100`, `t = k·Δt`: record the robot
//! and the pedestrians present at `t` (the metrics' 101 checks); stop at `k = 100`; otherwise
//! (timed as one control update) refresh the forecasts every `Δt_pred = 0.4 s` (and forecast at
//! once any visible pedestrian that has none), hand the planner every visible pedestrian
//! nearest first with its forecast (samples and per-step moments), and apply `p ← p + u·Δt`.
//! Planners that use no forecast (BIC) are not forecast for. Closed-loop layer: imports the
//! forecasters, the planners and the scoring accumulators.

use std::collections::HashMap;
use std::time::Instant;

use drcc_core::moments::sample_moments;
use drcc_core::{ControllerConfig, Moments, Vec2};
use rand_core::SeedableRng;
use rand_pcg::Pcg64Mcg;
use serde::{Deserialize, Serialize};

use crate::crowd::{AgentState, ReactiveCrowd};
use crate::motion::{GOAL_RADIUS, Motion};
use crate::planners::drcc::v2;
use crate::planners::{Backend, Method, PedestrianForecast, Planner, PlannerError, PlannerInput};
use crate::predict::{CrowdQuery, ForecastSpec, PredictError, Predictor, Samples};
use crate::replay::Crowd;
use crate::scoring::ForecastCheck;
use crate::seeds::combine;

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
    /// The reference's positional cost with `Cep = I` ([`crate::paper::reference_positional_cost`]:
    /// `½ Σ_{k<K} |p_k − g|² Δt + β_pos ½ |p_K − g|²`), the unit of the paper's DRCC-MPC rows;
    /// `None` in files written before it was recorded.
    #[serde(default)]
    pub reference_positional_cost: Option<f64>,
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
            reference_positional_cost: Some(crate::paper::reference_positional_cost(
                robot, goal, dt,
            )),
            final_goal_distance: ((last[0] - goal[0]).powi(2) + (last[1] - goal[1]).powi(2)).sqrt(),
        }
    }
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
    /// Run seed (see [`crate::seeds::run_seed`]).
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

/// What the closed loop runs against.
#[derive(Clone, Debug)]
pub enum World<'a> {
    /// Recorded pedestrians, replayed (they never react).
    Replay(&'a Crowd),
    /// A simulated crowd ([`crate::crowd`]) that reacts; the humans see the robot (if they
    /// can) as a disk of `robot_radius` moving with the control it applied last.
    Reactive {
        /// The crowd, at step 0.
        crowd: Box<ReactiveCrowd>,
        /// The robot's radius as the humans see it (m).
        robot_radius: f64,
    },
}

/// When a run ends before its time, and what counts as discomfort: CrowdNav's episode rules
/// (`crowd_sim.py`, `step`: a collision or reaching the goal ends the episode).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EpisodeRules {
    /// End when the robot's centre is within this distance (m) of its goal (CrowdNav: the
    /// robot's radius, 0.3); `None`: run to the end.
    pub goal_tolerance: Option<f64>,
    /// End at the first check with a collision.
    pub end_at_collision: bool,
    /// Gap (m) between the robot's and a human's disks (centre distance minus `r_c`) below
    /// which a check counts as discomfort (CrowdNav's `discomfort_dist`, 0.2).
    pub discomfort_dist: f64,
}

impl EpisodeRules {
    /// CrowdNav's: end at the goal (within 0.3 m) or at a collision; discomfort below 0.2 m.
    pub const CROWDNAV: Self = Self {
        goal_tolerance: Some(0.3),
        end_at_collision: true,
        discomfort_dist: 0.2,
    };

    /// The replay protocol's: the whole run; discomfort below 0.2 m.
    pub const FULL_RUN: Self = Self {
        goal_tolerance: None,
        end_at_collision: false,
        discomfort_dist: 0.2,
    };
}

/// How an episode ended (every run with a reactive crowd has one).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeOutcome {
    /// The robot reached its goal (within the rules' tolerance, else [`GOAL_RADIUS`]) before
    /// any collision.
    pub reached_goal: bool,
    /// When it did (s).
    pub time_to_goal: Option<f64>,
    /// Time of the first collision (s), if any.
    pub collided_at: Option<f64>,
    /// Neither reached nor collided when the time was up.
    pub timed_out: bool,
    /// Time (s) at checks closer than the discomfort gap to some human's disk (collisions
    /// included), `Δt` per check.
    pub discomfort_s: f64,
    /// Length of the episode (s).
    pub duration_s: f64,
}

/// The outcome of one closed-loop run.
#[derive(Clone, Debug)]
pub struct RunOutcome {
    /// DESIGN §4 metrics.
    pub metrics: Metrics,
    /// Motion and social-navigation metrics ([`Motion::from_run`]): from the applied controls,
    /// the path, and at each check the pedestrians present with their velocities by backward
    /// difference over `Δt_pred` = 0.4 s ([`Crowd::states`], the velocity the forecasters'
    /// neighbour features see; zero for a pedestrian not present 0.4 s before).
    pub motion: Motion,
    /// Wall time of each control update (prediction + optimization), ms.
    pub comp_ms: Vec<f64>,
    /// Control steps whose plan was [`drcc_core::Status::NoFeasibleSample`].
    pub infeasible_steps: u32,
    /// Control steps at which the planner considered fewer pedestrians than were visible
    /// (DRCC-MPC beyond [`crate::planners::CAPACITY`]).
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
    /// How the episode ended (reactive crowds only).
    pub episode: Option<EpisodeOutcome>,
    /// What the simulated crowd did (reactive crowds only): one track per human.
    pub crowd: Option<Crowd>,
}

/// Why a run stopped.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The planner could not be built.
    #[error(transparent)]
    Planner(#[from] PlannerError),
    /// A forecast failed or was unusable.
    #[error("{0}")]
    Forecast(#[from] PredictError),
    /// The forecast's samples have no moments (fewer than two, or not finite).
    #[error("pedestrian {id} at t={time}: {source}")]
    Moments {
        /// Pedestrian.
        id: u32,
        /// Simulation time (s).
        time: f64,
        /// Why.
        source: drcc_core::InputError,
    },
    /// The forecast's samples are of unequal length.
    #[error("pedestrian {id} at t={time}: samples of unequal length")]
    Ragged {
        /// Pedestrian.
        id: u32,
        /// Simulation time (s).
        time: f64,
    },
    /// The planner failed at a step.
    #[error("t={time}: {source}")]
    Step {
        /// Simulation time (s).
        time: f64,
        /// Why.
        source: PlannerError,
    },
    /// The planner returned a control that is not a number.
    #[error("t={time}: non-finite control {control:?}")]
    NonFinite {
        /// Simulation time (s).
        time: f64,
        /// The control.
        control: [f64; 2],
    },
}

/// A forecast in use: made at `made_at` from the position `position`, its raw samples and their
/// per-step moments.
struct Forecast {
    made_at: f64,
    /// The observed position at `made_at` (the forecast's node 0).
    position: [f64; 2],
    /// The raw samples (the baselines' input).
    samples: Samples,
    /// Their per-step moments in `f32` (DRCC-MPC's input).
    moments: Vec<Moments>,
    /// Observed positions the forecast was made from.
    history_len: usize,
}

/// Forecast of pedestrian `id` at simulation time `t` from its observed past
/// ([`CrowdQuery`]), with the per-step moments of its samples.
fn forecast(
    predictor: &dyn Predictor,
    spec: &ForecastSpec,
    query: &CrowdQuery,
    now: [f64; 2],
    rng_seed: u64,
) -> Result<Forecast, RunError> {
    let (id, t) = (query.id, query.time);
    let mut rng = Pcg64Mcg::seed_from_u64(rng_seed);
    let samples = predictor.predict(&query.query(), spec, &mut rng)?;
    let h = samples.first().map(Vec::len).unwrap_or(0);
    if samples.iter().any(|s| s.len() != h) {
        return Err(RunError::Ragged { id, time: t });
    }
    let mut moments = Vec::with_capacity(h);
    let mut buf = Vec::with_capacity(samples.len());
    for step in 0..h {
        buf.clear();
        buf.extend(samples.iter().map(|s| v2(s[step])));
        moments.push(sample_moments(&buf).map_err(|source| RunError::Moments {
            id,
            time: t,
            source,
        })?);
    }
    Ok(Forecast {
        made_at: t,
        position: now,
        samples,
        moments,
        history_len: query.history.len(),
    })
}

/// Runs one closed loop with DRCC-MPC ([`run_method`] with [`Method::Drcc`]).
pub fn run(
    crowd: &Crowd,
    predictor: &dyn Predictor,
    setup: &RunSetup,
) -> Result<RunOutcome, RunError> {
    run_method(crowd, predictor, setup, &Method::Drcc)
}

/// Runs one closed loop with `method`'s [`Planner`] against a replayed crowd
/// ([`run_world`] with [`World::Replay`] and [`EpisodeRules::FULL_RUN`], no episode outcome).
pub fn run_method(
    crowd: &Crowd,
    predictor: &dyn Predictor,
    setup: &RunSetup,
    method: &Method,
) -> Result<RunOutcome, RunError> {
    run_world(
        World::Replay(crowd),
        predictor,
        setup,
        method,
        &EpisodeRules::FULL_RUN,
    )
}

/// Runs one closed loop with `method`'s [`Planner`] (DRCC-MPC configured by `setup.config` on
/// `setup.backend`, or a baseline) on the plant, crowd, forecasts, metrics and timing shared by
/// all. Every visible pedestrian is handed over nearest first (ties by id) with its forecast
/// samples and moments; a pedestrian without a forecast (for a planner that uses none) comes
/// with its current position and no samples. `comp_ms` holds one entry per control *update*
/// (every step for DRCC-MPC, BIC and the entropic search; every 0.4 s for the exhaustive
/// search): the wall time from the forecast refresh to the planner's answer.
///
/// With a reactive crowd the humans move after the robot at every step (seeing its position
/// and last control when visible), their past is the crowd's record (what the forecasters
/// see), the forecasts are scored against it at the end of the run, and `rules` may end the
/// run early (CrowdNav's episodes).
pub fn run_world(
    world: World<'_>,
    predictor: &dyn Predictor,
    setup: &RunSetup,
    method: &Method,
    rules: &EpisodeRules,
) -> Result<RunOutcome, RunError> {
    let (replay, mut reactive) = match world {
        World::Replay(c) => (Some(c), None),
        World::Reactive {
            crowd,
            robot_radius,
        } => (None, Some((crowd, robot_radius))),
    };
    let mut planner: Box<dyn Planner> = method.planner(
        setup.start,
        setup.goal,
        setup.config,
        setup.backend,
        setup.seed,
    )?;
    let forecasting = planner.uses_forecasts();
    // The plant's `f32` step (0.1f32 = 0.10000000149…) rounded to the microsecond, so that
    // `k·Δt` lands on the 0.4 s rows exactly instead of drifting past them.
    let dt = (f64::from(setup.config.plant.dt()) * 1e6).round() / 1e6;
    let r_c = f64::from(setup.config.risk.collision_radius);
    let steps = (setup.duration / dt).round() as usize;
    let refresh = ((setup.spec.dt / dt).round() as usize).max(1);
    let goal = setup.goal;
    let mut robot = setup.start;
    // The differential drive's heading (the holonomic robot's planners return ω = 0): it
    // starts facing the goal.
    let mut heading = (goal[1] - robot[1]).atan2(goal[0] - robot[0]);
    let mut path = Vec::with_capacity(steps + 1);
    // For the motion metrics: every applied control, and the pedestrians' states at each check.
    let mut controls: Vec<[f64; 2]> = Vec::with_capacity(steps);
    let mut ped_states: Vec<Vec<[f64; 4]>> = Vec::with_capacity(steps + 1);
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
    let none: Samples = Vec::new();
    // Reactive crowds: forecasts scored at the end, against the record.
    let mut pending: Vec<(u32, f64, usize, Samples)> = Vec::new();
    let mut last_u = [0.0f64; 2];
    let (mut time_to_goal, mut collided_at, mut discomfort) = (None, None, 0.0f64);
    let goal_tol = rules.goal_tolerance.unwrap_or(GOAL_RADIUS);

    for k in 0..=steps {
        let t = k as f64 * dt;
        let (crowd, present): (&Crowd, _) = match (&replay, &reactive) {
            (Some(c), _) => (c, c.present(t)),
            (None, Some((c, _))) => (c.record(), c.present()),
            (None, None) => unreachable!("a world is a replay or a reactive crowd"),
        };
        let mut gap = f64::INFINITY;
        for (id, p) in &present {
            let seen = *first_seen.entry(*id).or_insert(t);
            let d = ((p[0] - robot[0]).powi(2) + (p[1] - robot[1]).powi(2)).sqrt();
            gap = gap.min(d - r_c);
            if d < r_c {
                collided_at.get_or_insert(t);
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
        // The crowd's state (positions and velocities) at this check, once: the motion
        // metrics' pedestrians and the neighbours of every forecast query.
        let states = crowd.states(&present, t, setup.spec.dt);
        ped_states.push(states.iter().map(|(_, s)| *s).collect());
        if gap < rules.discomfort_dist {
            discomfort += dt;
        }
        let to_goal = ((robot[0] - goal[0]).powi(2) + (robot[1] - goal[1]).powi(2)).sqrt();
        if to_goal < goal_tol && collided_at.is_none() && time_to_goal.is_none() {
            time_to_goal = Some(t);
        }
        let ended = (rules.end_at_collision && collided_at.is_some())
            || (rules.goal_tolerance.is_some() && time_to_goal.is_some());
        if k == steps || ended {
            break;
        }
        let timer = Instant::now();
        if k % refresh == 0 {
            forecasts.clear();
            measured_at = t;
        }
        forecasts.retain(|id, _| present.iter().any(|(i, _)| i == id));
        for (id, p) in &present {
            if forecasting && !forecasts.contains_key(id) {
                let seed = combine(combine(setup.seed, k as u64), u64::from(*id));
                let query = CrowdQuery::new(crowd, *id, *p, t, setup.spec.dt, &states);
                forecasts.insert(*id, forecast(predictor, &setup.spec, &query, *p, seed)?);
                made.push(*id);
            }
        }
        // Nearest first (ties by id), each with its state at this check (`states` holds the
        // present pedestrians' positions and velocities).
        let mut order: Vec<(f64, u32, [f64; 2], [f64; 2])> = states
            .iter()
            .map(|&(id, s)| {
                (
                    (s[0] - robot[0]).powi(2) + (s[1] - robot[1]).powi(2),
                    id,
                    [s[0], s[1]],
                    [s[2], s[3]],
                )
            })
            .collect();
        order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        max_visible = max_visible.max(order.len());
        let peds: Vec<PedestrianForecast<'_>> = order
            .iter()
            .map(|&(_, id, position, velocity)| match forecasts.get(&id) {
                Some(f) => PedestrianForecast {
                    id,
                    position,
                    velocity,
                    origin: f.position,
                    made_at: f.made_at,
                    samples: &f.samples,
                    moments: &f.moments,
                },
                None => PedestrianForecast {
                    id,
                    position,
                    velocity,
                    origin: position,
                    made_at: t,
                    samples: &none,
                    moments: &[],
                },
            })
            .collect();
        let input = PlannerInput {
            time: t,
            robot,
            heading,
            goal,
            dt,
            dt_pred: setup.spec.dt,
            measured_at,
            interpolation: crowd.interpolation,
            pedestrians: &peds,
        };
        let step = planner
            .step(&input)
            .map_err(|source| RunError::Step { time: t, source })?;
        let elapsed = timer.elapsed().as_secs_f64() * 1e3;
        let u = step.control;
        if !(u[0].is_finite() && u[1].is_finite()) {
            return Err(RunError::NonFinite {
                time: t,
                control: u,
            });
        }
        controls.push(u);
        if step.updated {
            comp_ms.push(elapsed);
        }
        capped += u32::from(step.considered < peds.len());
        held += step.held_forecasts;
        last_infeasible = !step.feasible;
        infeasible += u32::from(last_infeasible);
        if let Some(tr) = trace.as_mut() {
            tr.snapshots.push(Snapshot {
                time: t,
                robot,
                plan: step.plan,
                control: u,
                feasible: step.feasible,
                max_risk: step.objective as f32,
                pedestrians: peds[..step.considered.min(peds.len())]
                    .iter()
                    .map(|pf| PedSnapshot {
                        id: pf.id,
                        position: pf.position,
                        forecast_time: pf.made_at,
                        origin: v2(pf.origin),
                        moments: pf.moments.to_vec(),
                    })
                    .collect(),
            });
        }
        // Outside the timed update: score the forecasts made at this step (a reactive crowd's
        // at the end, when their future has happened).
        for id in made.drain(..) {
            if let Some(f) = forecasts.get(&id) {
                if reactive.is_some() {
                    pending.push((id, f.made_at, f.history_len, f.samples.clone()));
                } else {
                    let at =
                        |h: usize| crowd.position(id, f.made_at + (h + 1) as f64 * setup.spec.dt);
                    check.add(f.history_len, &f.samples, at);
                }
            }
        }
        if let Some((c, radius)) = reactive.as_mut() {
            c.advance(&AgentState {
                position: robot,
                velocity: last_u,
                radius: *radius,
            });
        }
        last_u = u;
        robot = [robot[0] + u[0] * dt, robot[1] + u[1] * dt];
        heading += step.turn_rate * dt;
    }
    let duration_s = (path.len() - 1) as f64 * dt;
    if let Some((c, _)) = &reactive {
        for (id, made_at, history_len, samples) in &pending {
            let at = |h: usize| {
                c.record()
                    .position(*id, made_at + (h + 1) as f64 * setup.spec.dt)
            };
            check.add(*history_len, samples, at);
        }
    }
    let peds_at: Vec<Vec<[f64; 2]>> = ped_states
        .iter()
        .map(|ps| ps.iter().map(|s| [s[0], s[1]]).collect())
        .collect();
    let metrics = Metrics::from_path(&path, &peds_at, goal, dt, r_c);
    let motion = Motion::from_run(&controls, &path, &ped_states, goal, dt, r_c);
    if let Some(tr) = trace.as_mut() {
        tr.robot = path;
    }
    Ok(RunOutcome {
        metrics,
        motion,
        comp_ms,
        infeasible_steps: infeasible,
        capped_steps: capped,
        max_visible,
        held_forecasts: held,
        collision_events: events,
        forecast_check: check,
        trace,
        episode: reactive.as_ref().map(|_| EpisodeOutcome {
            reached_goal: time_to_goal.is_some(),
            time_to_goal,
            collided_at,
            timed_out: time_to_goal.is_none() && collided_at.is_none(),
            discomfort_s: discomfort,
            duration_s,
        }),
        crowd: reactive.map(|(c, _)| c.record().clone()),
    })
}

/// Whether a run starting at `start` begins within `r_c` of a pedestrian present at `t = 0`
/// (such runs are excluded from the means, DESIGN §4).
pub fn starts_in_collision(crowd: &Crowd, start: [f64; 2], collision_radius: f64) -> bool {
    crowd.present(0.0).iter().any(|(_, p)| {
        ((p[0] - start[0]).powi(2) + (p[1] - start[1]).powi(2)).sqrt() < collision_radius
    })
}
