//! The demo run (`drcc demo`): one closed-loop run with its trace, among the real pedestrians of a
//! scene when the data is there, else in the synthetic crowd ([`crate::scene::synthetic_crowd`]);
//! its summary ([`summary`], with the motion metrics of [`crate::motion`]) and per-step CSV
//! ([`trace_csv`]); the CLI draws it with [`crate::plot::demo_svg`] (the map and, beneath it,
//! the velocity profile). Evaluation layer.

use drcc_core::{ControllerConfig, RiskAllocation, RiskModel};

use crate::crowd::scenario::Layout;
use crate::data::{self, DataDir, SceneName};
use crate::eval::run::{data_seeded_world, layout_run};
use crate::eval::{CrowdOptions, EvalError};
use crate::forecasters::{
    PredictorChoice, build_layout_predictor, build_predictor, synthetic_predictor,
};
use crate::motion;
use crate::planners::drcc::{ControlOptions, controller_config};
use crate::planners::{Backend, Method};
use crate::predict::{ForecastSpec, Predictor, SpreadScaled};
use crate::replay::{Crowd, Interpolation};
use crate::scene::{load_scene, scene_clock, synthetic_crowd};
use crate::seeds::run_seed;
use crate::sim::{self, EpisodeRules, RunError, RunOutcome, RunSetup, Trace};
use crate::stats::TimeStats;

/// What a demo run is.
#[derive(Clone, Debug)]
pub struct DemoOptions {
    /// Scene of the real-data demo.
    pub scene: SceneName,
    /// Run index (row of `start_positions.csv`).
    pub run: usize,
    /// Risk level ε.
    pub epsilon: f64,
    /// The synthetic crowd even when data is available.
    pub synthetic: bool,
    /// Forecaster.
    pub forecaster: PredictorChoice,
    /// Risk model.
    pub model: RiskModel,
    /// Risk allocation.
    pub allocation: RiskAllocation,
    /// Pedestrians between rows.
    pub interpolation: Interpolation,
    /// Time-scale factor of the ETH clock.
    pub eth_time_scale: f64,
    /// Forecast samples `M` (at least 2).
    pub samples: usize,
    /// Spread factors (tracked, first sightings), as `eval --spread-scale`.
    pub spread: (f64, f64),
    /// CPU or GPU candidate evaluation.
    pub backend: Backend,
    /// The planner.
    pub method: Method,
    /// DRCC-MPC's robot, acceleration limit and plan choice.
    pub control: ControlOptions,
    /// The crowd: replay, or reactive humans (the scene data-seeded); its first human count
    /// is the layout's.
    pub crowd: CrowdOptions,
    /// A CrowdNav scenario instead of the scene (needs a reactive crowd).
    pub layout: Option<Layout>,
}

/// Why the demo could not run: its scene, forecaster or run could not be set up (the errors
/// an evaluation has), or the run failed.
#[derive(Debug, thiserror::Error)]
pub enum DemoError {
    /// Loading the scene, the start positions or the forecaster.
    #[error(transparent)]
    Setup(#[from] EvalError),
    /// The run failed.
    #[error(transparent)]
    Run(#[from] RunError),
}

/// A demo run and what it ran in.
pub struct Demo {
    /// `Hotel run 1 (start index 401), ε = 0.05, cv` or `synthetic crowd, ε = 0.05, cv`.
    pub label: String,
    /// Whether it ran among recorded pedestrians.
    pub real: bool,
    /// The crowd.
    pub crowd: Crowd,
    /// Robot start and goal.
    pub start: [f64; 2],
    /// Goal (`−start`).
    pub goal: [f64; 2],
    /// The controller configuration.
    pub config: ControllerConfig,
    /// Whether the start is within `r_c` of a pedestrian (such runs are excluded in `eval`).
    pub excluded: bool,
    /// The run, with its trace.
    pub outcome: RunOutcome,
}

/// Whether the shared data folder holds what the real-data demo needs.
pub fn data_available(data: Option<&DataDir>) -> bool {
    data.is_some_and(|d| d.all_data("biwi_hotel").is_file() && d.start_positions().is_file())
}

/// Runs the demo: on real data when `data` holds it and `opts.synthetic` is off, else in the
/// synthetic crowd from `(−5, −1)`. The seed is the run seed of the scene (or `synthetic`),
/// run and ε.
pub fn run(data: Option<&DataDir>, opts: &DemoOptions) -> Result<Demo, DemoError> {
    let spec = ForecastSpec {
        samples: opts.samples.max(2),
        ..ForecastSpec::default()
    };
    if let Some(layout) = opts.layout {
        let data = data.filter(|_| data_available(data)).ok_or_else(|| {
            EvalError::Crowd(crate::crowd::CrowdError::new(
                "--scene",
                format!(
                    "{}: the forecaster of CrowdNav's scenarios is fitted on the ETH/UCY train files, which were not found (--data DIR)",
                    layout.name()
                ),
            ))
        })?;
        return run_layout(data, opts, layout, &spec);
    }
    let config = controller_config(opts.model, opts.allocation, opts.epsilon, &opts.control);
    let real = !opts.synthetic && data_available(data);
    let (crowd, predictor, start, label): (Crowd, Box<dyn Predictor>, [f64; 2], String) = match data
        .filter(|_| real)
    {
        Some(data) => {
            let clock = scene_clock(opts.scene, opts.eth_time_scale);
            let sc = load_scene(data, opts.scene, None, clock, opts.interpolation)
                .map_err(EvalError::from)?;
            let pr =
                build_predictor(data, &opts.forecaster, &sc, &spec).map_err(EvalError::from)?;
            let starts =
                data::load_start_positions(&data.start_positions()).map_err(EvalError::from)?;
            let start = *starts
                .get(opts.run.wrapping_sub(1))
                .ok_or(EvalError::RunOutOfRange {
                    run: opts.run,
                    max: starts.len(),
                })?;
            let label = format!(
                "{} run {} (start index {}), ε = {}",
                opts.scene, opts.run, sc.crowd.start, opts.epsilon
            );
            (sc.crowd, pr, start, label)
        }
        None => (
            synthetic_crowd(),
            Box::new(synthetic_predictor(&spec)),
            [-5.0, -1.0],
            format!("synthetic crowd, ε = {}", opts.epsilon),
        ),
    };
    let predictor =
        SpreadScaled::wrap(predictor, opts.spread.0, opts.spread.1).map_err(EvalError::from)?;
    let label = format!("{label}, {}", predictor.name());
    let goal = [-start[0], -start[1]];
    let scene = if real {
        opts.scene.as_str()
    } else {
        "synthetic"
    };
    let setup = RunSetup {
        start,
        goal,
        duration: sim::RUN_DURATION,
        config,
        spec,
        seed: run_seed(scene, opts.run, opts.epsilon),
        trace: true,
        backend: opts.backend,
    };
    let r_c = f64::from(config.risk.collision_radius);
    let excluded = sim::starts_in_collision(&crowd, start, r_c);
    if opts.crowd.kind.reactive() {
        let world = data_seeded_world(&crowd, &opts.crowd, f64::from(config.plant.dt()), r_c)
            .map_err(EvalError::from)?;
        let mut outcome = sim::run_world(
            world,
            predictor.as_ref(),
            &setup,
            &opts.method,
            &EpisodeRules::FULL_RUN,
        )?;
        return Ok(Demo {
            label: format!("{label}, {} crowd", opts.crowd.scene_label(opts.scene)),
            real,
            crowd: outcome.crowd.take().unwrap_or(crowd),
            start,
            goal,
            config,
            excluded,
            outcome,
        });
    }
    let outcome = sim::run_method(&crowd, predictor.as_ref(), &setup, &opts.method)?;
    Ok(Demo {
        label,
        real,
        crowd,
        start,
        goal,
        config,
        excluded,
        outcome,
    })
}

/// The demo of a CrowdNav scenario: episode `opts.run` of `layout` with the first human count.
fn run_layout(
    data: &DataDir,
    opts: &DemoOptions,
    layout: Layout,
    spec: &ForecastSpec,
) -> Result<Demo, DemoError> {
    let humans = opts.crowd.humans.first().copied().unwrap_or(5);
    // The evaluation's checks, for this one scenario (it needs a reactive crowd).
    let crowd = CrowdOptions {
        layouts: vec![layout],
        humans: vec![humans],
        ..opts.crowd.clone()
    };
    crowd.check(&opts.forecaster).map_err(EvalError::from)?;
    let params = crowd.layout_params(humans).map_err(EvalError::from)?;
    let predictor =
        build_layout_predictor(data, &opts.forecaster, spec).map_err(EvalError::from)?;
    let predictor =
        SpreadScaled::wrap(predictor, opts.spread.0, opts.spread.1).map_err(EvalError::from)?;
    let episode = layout_run(
        layout,
        &params,
        &crowd,
        &opts.method,
        controller_config(opts.model, opts.allocation, opts.epsilon, &opts.control),
        spec,
        opts.backend,
        true,
        opts.run,
        opts.epsilon,
    )
    .map_err(EvalError::from)?;
    let mut outcome = sim::run_world(
        episode.world,
        predictor.as_ref(),
        &episode.setup,
        &episode.method,
        &episode.rules,
    )?;
    let (start, goal, config) = (
        episode.setup.start,
        episode.setup.goal,
        episode.setup.config,
    );
    Ok(Demo {
        label: format!(
            "{} episode {}, ε = {}, {}",
            opts.crowd.layout_label(layout, humans),
            opts.run,
            opts.epsilon,
            predictor.name()
        ),
        real: true,
        crowd: outcome.crowd.take().unwrap_or_else(|| {
            Crowd::new(
                Vec::new(),
                0,
                crate::replay::Clock::default(),
                Interpolation::Linear,
            )
        }),
        start,
        goal,
        config,
        excluded: false,
        outcome,
    })
}

/// The control step of a demo run's trace (s): the time between its first two snapshots, or
/// the run's length over its steps for a run of one step.
fn control_step(trace: &Trace) -> f64 {
    match trace.snapshots.as_slice() {
        [a, b, ..] => b.time - a.time,
        s => sim::RUN_DURATION / s.len().max(1) as f64,
    }
}

/// The per-step CSV of a demo run: time, robot, control, feasibility, the plan's largest
/// constraint value, the pedestrians given to the planner and the nearest of them, then the
/// speed `|u_k|` (m/s) and the acceleration `|u_k − u_{k−1}|/Δt` (m/s², from rest at `k = 0`;
/// [`motion::accelerations`]).
pub fn trace_csv(demo: &Demo) -> String {
    let mut csv = String::from(
        "t,robot_x,robot_y,u_x,u_y,feasible,max_risk,pedestrians,nearest_id,nearest_distance,speed_mps,accel_mps2\n",
    );
    let Some(trace) = demo.outcome.trace.as_ref() else {
        return csv;
    };
    let controls: Vec<[f64; 2]> = trace.snapshots.iter().map(|s| s.control).collect();
    let speed = motion::speeds(&controls);
    let accel = motion::accelerations(&controls, control_step(trace));
    for (k, s) in trace.snapshots.iter().enumerate() {
        let near = s
            .pedestrians
            .iter()
            .map(|p| {
                (
                    p.id,
                    ((p.position[0] - s.robot[0]).powi(2) + (p.position[1] - s.robot[1]).powi(2))
                        .sqrt(),
                )
            })
            .min_by(|a, b| a.1.total_cmp(&b.1));
        csv.push_str(&format!(
            "{:.1},{:.4},{:.4},{:.4},{:.4},{},{},{},{},{},{:.4},{:.4}\n",
            s.time,
            s.robot[0],
            s.robot[1],
            s.control[0],
            s.control[1],
            s.feasible,
            s.max_risk,
            s.pedestrians.len(),
            near.map(|n| n.0.to_string()).unwrap_or_default(),
            near.map(|n| format!("{:.4}", n.1)).unwrap_or_default(),
            speed[k],
            accel[k]
        ));
    }
    csv
}

/// What `drcc demo` prints: the planner and the run, start and goal, the DESIGN §4 metrics, the
/// control updates and their timing, and the motion metrics ([`motion::Motion`]).
pub fn summary(demo: &Demo, method: &Method) -> String {
    let out = &demo.outcome;
    let stats = TimeStats::of(&out.comp_ms);
    let m = &out.metrics;
    let (start, goal) = (demo.start, demo.goal);
    let mut s = format!("{} demo: {}\n", method.label(), demo.label);
    s += &format!(
        "  start ({:.3}, {:.3}) -> goal ({:.3}, {:.3}){}\n",
        start[0],
        start[1],
        goal[0],
        goal[1],
        if demo.excluded {
            "  [start within r_c of a pedestrian: excluded in eval]"
        } else {
            ""
        }
    );
    s += &format!(
        "  collisions (step, pedestrian pairs < {} m): {}\n",
        demo.config.risk.collision_radius, m.collisions
    );
    if let Some(e) = &out.episode {
        s += &format!(
            "  episode of {:.1} s: {}; discomfort (within 0.2 m of a human's disk) {:.1} s\n",
            e.duration_s,
            match (e.time_to_goal, e.collided_at) {
                (Some(t), _) => format!("goal reached at t = {t:.1} s"),
                (None, Some(t)) => format!("collision at t = {t:.1} s"),
                _ => "timed out".to_string(),
            },
            e.discomfort_s
        );
    }
    s += &format!(
        "  minimum distance: {}\n",
        m.min_distance
            .map(|d| format!("{d:.4} m"))
            .unwrap_or_else(|| "n/a (no pedestrian)".into())
    );
    s += &format!("  success: {}\n", m.success);
    s += &format!("  positional cost: {:.2}\n", m.positional_cost);
    s += &format!("  final distance to goal: {:.3} m\n", m.final_goal_distance);
    s += &format!(
        "  control updates: {} (infeasible: {}), max visible pedestrians: {}\n",
        stats.n, out.infeasible_steps, out.max_visible
    );
    s += &format!(
        "  comp time per update: mean {:.2} ± {:.2} ms, p99 {:.2} ms, max {:.2} ms",
        stats.mean, stats.std, stats.p99, stats.max
    );
    s + &motion_lines(&out.motion)
}

/// The demo summary's motion lines (each starting with a line break).
fn motion_lines(m: &motion::Motion) -> String {
    let or_na = |v: Option<f64>, digits: usize, unit: &str| {
        v.map_or_else(|| "n/a".into(), |x| format!("{x:.digits$}{unit}"))
    };
    let goal = match m.time_to_goal {
        Some(t) => format!("reached (within {} m) at t = {t:.1} s", motion::GOAL_RADIUS),
        None => format!("not reached (within {} m)", motion::GOAL_RADIUS),
    };
    let mut s = format!(
        "\n  path: {:.2} m, efficiency {}, heading change {}; goal {goal}",
        m.path_length,
        or_na(m.path_efficiency, 3, ""),
        or_na(m.heading_change_per_m, 3, " rad/m"),
    );
    s += &format!(
        "\n  acceleration: mean {:.2} m/s², p95 {:.2} m/s², max {:.2} m/s²; jerk mean {:.1} m/s³",
        m.accel_mean, m.accel_p95, m.accel_max, m.jerk_mean
    );
    s += &format!(
        "\n  stalled (< {} m/s, away from the goal): {:.1} % of steps",
        motion::STALL_SPEED,
        100.0 * m.stalled_fraction
    );
    s += &format!(
        "\n  nearest pedestrian closer than {} m (intimate) / {} m (personal): {:.1} % / {:.1} % of checks; min time to collision: {}",
        motion::INTIMATE_DISTANCE,
        motion::PERSONAL_DISTANCE,
        100.0 * m.intimate_fraction,
        100.0 * m.personal_fraction,
        m.min_ttc.map_or_else(
            || "none (never on a collision course)".into(),
            |t| format!("{t:.2} s")
        )
    );
    s
}
