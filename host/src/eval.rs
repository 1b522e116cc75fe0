//! The paper's evaluation protocol (DESIGN §4): scenes, runs, parallel execution, summaries,
//! and the Markdown / CSV / JSON reports.

use std::io::Write;
use std::path::{Path, PathBuf};

use drcc_core::{ControllerConfig, RiskAllocation, RiskModel};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

pub use crate::baselines::Method;
use crate::data::{self, DataDir, SceneName};
use crate::predict::{
    ConstantVelocity, CvNoise, FileForecasts, ForecastSpec, Oracle, Predictor, SpreadScaled,
};
use crate::replay::{Clock, Crowd, Interpolation};
use crate::sim::{self, Metrics, RunSetup};

/// Which forecaster to use.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum PredictorChoice {
    /// Constant velocity with noise calibrated on the scene's train split.
    Cv,
    /// Recorded future.
    Oracle,
    /// Samples from a CSV file; `{scene}` in the path is replaced by the scene name.
    File(String),
    /// The learned forecaster ([`crate::learned`]): fitted on the scene's leave-one-out train
    /// split at start-up (`None`), or read from a model file (`{scene}` replaced).
    Learned(Option<String>),
}

impl PredictorChoice {
    /// Parses `cv`, `oracle`, `learned`, `learned:MODEL` or `file:PATH`.
    pub fn parse(s: &str) -> Result<Self, String> {
        match s {
            "cv" => Ok(Self::Cv),
            "oracle" => Ok(Self::Oracle),
            "learned" => Ok(Self::Learned(None)),
            _ => {
                if let Some(p) = s.strip_prefix("learned:").filter(|p| !p.is_empty()) {
                    return Ok(Self::Learned(Some(p.to_string())));
                }
                s.strip_prefix("file:")
                    .filter(|p| !p.is_empty())
                    .map(|p| Self::File(p.to_string()))
                    .ok_or_else(|| {
                        format!(
                            "unknown forecaster {s:?} (cv, oracle, learned, learned:MODEL, file:PATH)"
                        )
                    })
            }
        }
    }

    /// Short label.
    pub fn label(&self) -> String {
        match self {
            Self::Cv => "cv".into(),
            Self::Oracle => "oracle".into(),
            Self::File(p) => format!("file:{p}"),
            Self::Learned(None) => "learned".into(),
            Self::Learned(Some(p)) => format!("learned:{p}"),
        }
    }
}

/// Name of a risk model as used on the command line.
pub fn model_name(m: RiskModel) -> &'static str {
    match m {
        RiskModel::Paper => "paper",
        RiskModel::Tight => "tight",
        RiskModel::Exact => "exact",
        RiskModel::ReferenceCompat => "reference",
        RiskModel::Gaussian => "gaussian",
        RiskModel::MeanOnly => "mean-only",
    }
}

/// Parses `paper`, `tight`, `exact`, `reference`, or the baselines `gaussian` and `mean-only`.
pub fn parse_model(s: &str) -> Result<RiskModel, String> {
    match s {
        "paper" => Ok(RiskModel::Paper),
        "tight" => Ok(RiskModel::Tight),
        "exact" => Ok(RiskModel::Exact),
        "reference" => Ok(RiskModel::ReferenceCompat),
        "gaussian" => Ok(RiskModel::Gaussian),
        "mean-only" => Ok(RiskModel::MeanOnly),
        _ => Err(format!(
            "unknown risk model {s:?} (paper, tight, exact, reference, gaussian, mean-only)"
        )),
    }
}

/// Name of a risk allocation.
pub fn allocation_name(a: RiskAllocation) -> &'static str {
    match a {
        RiskAllocation::PerStep => "per-step",
        RiskAllocation::Joint => "joint",
    }
}

/// Parses `per-step` or `joint`.
pub fn parse_allocation(s: &str) -> Result<RiskAllocation, String> {
    match s {
        "per-step" | "perstep" => Ok(RiskAllocation::PerStep),
        "joint" => Ok(RiskAllocation::Joint),
        _ => Err(format!("unknown allocation {s:?} (per-step, joint)")),
    }
}

/// Most runs one `--runs` may name (the protocol file has 1000 start positions).
pub const MAX_RUNS: usize = 100_000;

/// Parses `--runs`: `A..B` (inclusive, 1-based), `N` (= `1..N`) or a comma list; at most
/// [`MAX_RUNS`] runs (fuzz/regressions/cli_values).
pub fn parse_runs(s: &str) -> Result<Vec<usize>, String> {
    let bad = || format!("bad --runs {s:?} (e.g. 1..300, 50, or 3,7,9)");
    if let Some((a, b)) = s.split_once("..") {
        let a: usize = a.trim().parse().map_err(|_| bad())?;
        let b: usize = b
            .trim()
            .trim_start_matches('=')
            .parse()
            .map_err(|_| bad())?;
        if a == 0 || b < a || b - a >= MAX_RUNS {
            return Err(bad());
        }
        return Ok((a..=b).collect());
    }
    if s.contains(',') {
        let v: Result<Vec<usize>, _> = s.split(',').map(|x| x.trim().parse::<usize>()).collect();
        let v = v.map_err(|_| bad())?;
        if v.contains(&0) {
            return Err(bad());
        }
        return Ok(v);
    }
    let n: usize = s.trim().parse().map_err(|_| bad())?;
    if n == 0 || n > MAX_RUNS {
        return Err(bad());
    }
    Ok((1..=n).collect())
}

/// Parses `--shard I/N` (`0 ≤ I < N`).
pub fn parse_shard(s: &str) -> Result<(usize, usize), String> {
    let bad = || format!("bad --shard {s:?} (I/N with 0 <= I < N)");
    let (i, n) = s.split_once('/').ok_or_else(bad)?;
    let (i, n): (usize, usize) = (
        i.trim().parse().map_err(|_| bad())?,
        n.trim().parse().map_err(|_| bad())?,
    );
    if n == 0 || i >= n {
        return Err(bad());
    }
    Ok((i, n))
}

/// Parses `--spread-scale S` or `S,F` (pedestrians observed at least twice, first sightings):
/// positive, finite factors.
pub fn parse_spread_scale(s: &str) -> Result<(f64, f64), String> {
    let parse = |t: &str| {
        t.trim()
            .parse::<f64>()
            .ok()
            .filter(|v| *v > 0.0 && v.is_finite())
            .ok_or_else(|| {
                format!("bad --spread-scale {s:?} (S or S,F with positive, finite factors)")
            })
    };
    match s.split_once(',') {
        Some((a, b)) => Ok((parse(a)?, parse(b)?)),
        None => parse(s).map(|v| (v, v)),
    }
}

/// Options of an evaluation.
#[derive(Clone, Debug)]
pub struct EvalOptions {
    /// Run indices (1-based rows of `start_positions.csv`).
    pub runs: Vec<usize>,
    /// Scenes.
    pub scenes: Vec<SceneName>,
    /// Risk levels.
    pub epsilons: Vec<f64>,
    /// Forecaster.
    pub predictor: PredictorChoice,
    /// Risk model.
    pub model: RiskModel,
    /// Risk allocation.
    pub allocation: RiskAllocation,
    /// Pedestrian interpolation between rows.
    pub interpolation: Interpolation,
    /// Time-scale factor of the ETH clock (1 = paper, 5/3 = physical).
    pub eth_time_scale: f64,
    /// Forecast samples `M`.
    pub samples: usize,
    /// `Some((i, n))`: only runs with index `≡ i (mod n)`.
    pub shard: Option<(usize, usize)>,
    /// Show a progress bar on stderr.
    pub progress: bool,
    /// Override the start index of every scene (on the 0.4 s grid).
    pub start_index: Option<i64>,
    /// Factor on the forecast's spread about its mean for pedestrians observed at least twice
    /// ([`crate::predict::SpreadScaled`]; 1 = as forecast).
    pub spread_scale: f64,
    /// The factor for first sightings (one observed position); `spread_scale` unless set apart.
    pub spread_scale_fresh: f64,
    /// CPU or GPU candidate evaluation.
    pub backend: sim::Backend,
    /// The controller: DRCC-MPC (with `model`, `allocation`, each ε) or a baseline, which is run
    /// once per scene and run (see [`EvalOptions::epsilon_free`]).
    pub method: Method,
}

impl Default for EvalOptions {
    fn default() -> Self {
        Self {
            runs: (1..=300).collect(),
            scenes: vec![SceneName::Eth, SceneName::Hotel],
            epsilons: vec![0.05, 0.1, 0.15],
            predictor: PredictorChoice::Cv,
            model: RiskModel::Paper,
            allocation: RiskAllocation::PerStep,
            interpolation: Interpolation::Linear,
            eth_time_scale: 1.0,
            samples: 30,
            shard: None,
            progress: true,
            start_index: None,
            spread_scale: 1.0,
            spread_scale_fresh: 1.0,
            backend: sim::Backend::Cpu,
            method: Method::Drcc,
        }
    }
}

impl EvalOptions {
    /// Method label for reports, e.g. `DRCC-MPC cv/paper/per-step`.
    /// Baselines: `Exhaustive search (9 primitives × 4 segments) cv`, `BIC` (no forecaster).
    pub fn method(&self) -> String {
        let mut m = match &self.method {
            Method::Drcc => format!(
                "DRCC-MPC {}/{}/{}",
                self.predictor.label(),
                model_name(self.model),
                allocation_name(self.allocation)
            ),
            b if b.uses_forecasts() => format!("{} {}", b.label(), self.predictor.label()),
            b => b.label(),
        };
        if self.interpolation == Interpolation::ZeroOrderHold {
            m.push_str("/zoh");
        }
        if self.method.uses_forecasts() {
            if (self.spread_scale_fresh - self.spread_scale).abs() > 1e-12 {
                m.push_str(&format!(
                    "/spread×{},first×{}",
                    self.spread_scale, self.spread_scale_fresh
                ));
            } else if (self.spread_scale - 1.0).abs() > 1e-12 {
                m.push_str(&format!("/spread×{}", self.spread_scale));
            }
        }
        if (self.eth_time_scale - 1.0).abs() > 1e-12 {
            m.push_str(&format!("/eth-clock×{:.3}", self.eth_time_scale));
        }
        m
    }
}

impl EvalOptions {
    /// Whether the method ignores ε: every baseline, and DRCC-MPC with the mean-only model.
    /// Such a method runs once per scene and run, with the run seed (so the forecast samples)
    /// of the first ε in `epsilons`, and its records carry `epsilon = 0` (printed `–`).
    pub fn epsilon_free(&self) -> bool {
        !self.method.uses_epsilon() || self.model == RiskModel::MeanOnly
    }

    /// The ε list this method runs: `epsilons`, or only its first for an ε-free method.
    pub fn run_epsilons(&self) -> Vec<f64> {
        if self.epsilon_free() {
            self.epsilons.iter().take(1).copied().collect()
        } else {
            self.epsilons.clone()
        }
    }
}

/// The rows of the full comparison (`drcc eval --all-methods`, the paper's Table I), as
/// variants of `base` (which fixes the runs, scenes, ε list, forecaster and clock):
/// DRCC-MPC with the paper's and the tight (Cantelli) risk model at every ε; the Gaussian
/// chance constraint at every ε; the mean-only constraint; the exhaustive search; BIC; the
/// RSSAC-style entropic-risk search (the last four ε-free).
pub fn all_methods(base: &EvalOptions) -> Vec<EvalOptions> {
    let drcc = |model| EvalOptions {
        method: Method::Drcc,
        model,
        allocation: RiskAllocation::PerStep,
        ..base.clone()
    };
    let baseline = |name: &str| EvalOptions {
        method: Method::parse(name).unwrap_or(Method::Drcc),
        ..drcc(RiskModel::Paper)
    };
    vec![
        drcc(RiskModel::Paper),
        drcc(RiskModel::Tight),
        drcc(RiskModel::Gaussian),
        drcc(RiskModel::MeanOnly),
        baseline("exhaustive"),
        baseline("bic"),
        baseline("entropic"),
    ]
}

/// A loaded scene: the crowd, ready for replay.
#[derive(Clone, Debug)]
pub struct LoadedScene {
    /// Which scene.
    pub name: SceneName,
    /// The crowd (t = 0 at the start index).
    pub crowd: Crowd,
    /// Mean of the file, subtracted from every position.
    pub origin: [f64; 2],
}

/// Loads a scene's (first) test file, centred on its mean, starting at `start` (default: the
/// paper's start index, else 0).
pub fn load_scene(
    data: &DataDir,
    scene: SceneName,
    start: Option<i64>,
    clock: Clock,
    interpolation: Interpolation,
) -> Result<LoadedScene, String> {
    let path = data.all_data(scene.test_sequences()[0]);
    let rec = data::load_trajectron(&path).map_err(|e| e.to_string())?;
    let origin = rec.mean();
    let start = start.or(scene.paper_start_index()).unwrap_or(0);
    Ok(LoadedScene {
        name: scene,
        crowd: Crowd::new(rec.tracks(origin), start, clock, interpolation),
        origin,
    })
}

/// Fits the CV noise on `scene`'s leave-one-out train split (0.4 s rows, 10 steps).
pub fn fit_cv_noise(
    data: &DataDir,
    scene: SceneName,
    spec: &ForecastSpec,
) -> Result<CvNoise, String> {
    let train = crate::forecast_eval::load_tracks(data, &scene.train_sequences(), true)?;
    Ok(CvNoise::fit_named(&train, spec.dt, spec.steps))
}

/// Builds the forecaster for a scene.
pub fn build_predictor(
    data: &DataDir,
    choice: &PredictorChoice,
    scene: &LoadedScene,
    spec: &ForecastSpec,
) -> Result<Box<dyn Predictor>, String> {
    Ok(match choice {
        PredictorChoice::Cv => {
            Box::new(ConstantVelocity::new(fit_cv_noise(data, scene.name, spec)?))
        }
        PredictorChoice::Oracle => Box::new(Oracle::new(scene.crowd.clone())),
        PredictorChoice::File(p) => {
            let path = PathBuf::from(p.replace("{scene}", scene.name.as_str()));
            Box::new(FileForecasts::load(&path).map_err(|e| e.to_string())?)
        }
        PredictorChoice::Learned(path) => {
            let (model, label) = match path {
                None => (
                    crate::forecast_eval::fit_learned(
                        data,
                        scene.name,
                        crate::learned::Config::default(),
                        1,
                        |_| {},
                    )?,
                    "learned".to_string(),
                ),
                Some(p) => {
                    let path = PathBuf::from(p.replace("{scene}", scene.name.as_str()));
                    let model = crate::learned::Model::load(&path).map_err(|e| e.to_string())?;
                    let own = model.sources_from(scene.name);
                    if !own.is_empty() {
                        return Err(format!(
                            "{}: fitted on {}, from the {} recording this run replays, so it \
                             would forecast futures it was fitted on; fit one without it: \
                             drcc fit-forecaster --scene {} --out FILE",
                            path.display(),
                            own.join(", "),
                            scene.name,
                            scene.name
                        ));
                    }
                    (model, format!("learned:{}", path.display()))
                }
            };
            Box::new(crate::learned::Learned::new(model, label)?)
        }
    })
}

/// Summary of a set of timings (ms).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TimeStats {
    /// Number of control updates.
    pub n: usize,
    /// Mean.
    pub mean: f64,
    /// Standard deviation (population).
    pub std: f64,
    /// Median (nearest rank, the lower of the two middle values).
    #[serde(default)]
    pub median: f64,
    /// 99th percentile (nearest rank).
    pub p99: f64,
    /// Maximum.
    pub max: f64,
}

impl TimeStats {
    /// Stats of `v`.
    pub fn of(v: &[f64]) -> Self {
        if v.is_empty() {
            return Self::default();
        }
        let (mean, std) = mean_std(v);
        let mut s = v.to_vec();
        s.sort_by(f64::total_cmp);
        let rank = ((0.99 * s.len() as f64).ceil() as usize).clamp(1, s.len());
        Self {
            n: v.len(),
            mean,
            std,
            median: s[(s.len() - 1) / 2],
            p99: s[rank - 1],
            max: s[s.len() - 1],
        }
    }
}

/// Mean and population standard deviation.
pub fn mean_std(v: &[f64]) -> (f64, f64) {
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / n;
    (m, var.sqrt())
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
    /// Run seed.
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
    pub collision_events: Vec<sim::CollisionEvent>,
    /// The forecasts given to the controller against the recorded futures (empty for methods
    /// that do not forecast, and in files written before it existed).
    #[serde(default)]
    pub forecast_check: sim::ForecastCheck,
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

/// The tool's progress bar on stderr: `{elapsed} [bar] {pos}/{len}` followed by `tail` (an
/// indicatif template, e.g. `"runs ({eta} left) {msg}"`); hidden unless `show`.
pub fn progress_bar(show: bool, len: u64, tail: &str) -> indicatif::ProgressBar {
    if !show {
        return indicatif::ProgressBar::hidden();
    }
    let pb = indicatif::ProgressBar::new(len);
    let template = format!("{{elapsed_precise}} [{{bar:40}}] {{pos}}/{{len}} {tail}");
    if let Ok(style) = indicatif::ProgressStyle::with_template(&template) {
        pb.set_style(style.progress_chars("=> "));
    }
    pb
}

/// Runs the evaluation. Deterministic per run seed whatever the number of threads (timings
/// aside).
pub fn evaluate(data: &DataDir, opts: &EvalOptions) -> Result<Vec<RunRecord>, String> {
    evaluate_set(data, opts, std::slice::from_ref(opts))
}

/// Runs several methods (`rows`, e.g. [`all_methods`]) on the same runs in one parallel pool
/// with one progress bar. `base` fixes what the rows share: runs, shard, scenes, forecaster,
/// samples, clock, interpolation, start index and progress; each row brings its method, risk
/// model, allocation, ε list and backend. Records come row by row, then by scene, ε and run.
pub fn evaluate_set(
    data: &DataDir,
    base: &EvalOptions,
    rows: &[EvalOptions],
) -> Result<Vec<RunRecord>, String> {
    let opts = base;
    let spec = ForecastSpec {
        samples: opts.samples,
        ..ForecastSpec::default()
    };
    let starts = data::load_start_positions(&data.start_positions()).map_err(|e| e.to_string())?;
    let mut scenes = Vec::new();
    for &s in &opts.scenes {
        let scale = if s == SceneName::Eth {
            opts.eth_time_scale
        } else {
            1.0
        };
        let clock = Clock {
            time_scale: scale,
            ..Clock::default()
        };
        let sc = load_scene(data, s, opts.start_index, clock, opts.interpolation)?;
        let pr = SpreadScaled::wrap(
            build_predictor(data, &opts.predictor, &sc, &spec)?,
            opts.spread_scale,
            opts.spread_scale_fresh,
        )?;
        scenes.push((sc, pr));
    }
    let runs: Vec<usize> = match opts.shard {
        Some((i, n)) => opts.runs.iter().copied().filter(|r| r % n == i).collect(),
        None => opts.runs.clone(),
    };
    for &r in &runs {
        if r == 0 || r > starts.len() {
            return Err(format!("run {r} out of range 1..={}", starts.len()));
        }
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

/// The controller configuration of the evaluation: the paper's, with the chosen risk settings.
pub fn controller_config(
    model: RiskModel,
    allocation: RiskAllocation,
    epsilon: f64,
) -> ControllerConfig {
    let mut cfg = ControllerConfig::default();
    cfg.risk.model = model;
    cfg.risk.allocation = allocation;
    cfg.risk.epsilon = epsilon as f32;
    cfg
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
    let seed = sim::run_seed(sc.name.as_str(), run, epsilon);
    let config = controller_config(opts.model, opts.allocation, epsilon);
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
        forecast_check: sim::ForecastCheck::default(),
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
            rec.comp = TimeStats::of(&out.comp_ms);
            rec.comp_ms = out.comp_ms;
            rec.infeasible_steps = out.infeasible_steps;
            rec.capped_steps = out.capped_steps;
            rec.max_visible = out.max_visible;
            rec.held_forecasts = out.held_forecasts;
            rec.collision_events = out.collision_events;
            rec.forecast_check = out.forecast_check;
        }
        Err(e) => rec.error = Some(e),
    }
    rec
}

/// Aggregate of one (method, scene, ε) group.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Summary {
    /// Method label.
    pub method: String,
    /// Scene.
    pub scene: String,
    /// ε.
    pub epsilon: f64,
    /// Runs simulated (not excluded, not failed).
    pub runs: usize,
    /// Runs excluded (start within `r_c`), with their indices.
    pub excluded: Vec<usize>,
    /// Failed runs, with their indices.
    pub failed: Vec<usize>,
    /// Collisions (mean, std).
    pub collision: (f64, f64),
    /// Minimum distance (mean, std) over runs that saw a pedestrian.
    pub min_distance: (f64, f64),
    /// Success rate (%).
    pub success_pct: f64,
    /// Positional cost (mean, std).
    pub positional_cost: (f64, f64),
    /// Control-update timing over every update of every run.
    pub comp: TimeStats,
    /// Fraction of control steps without a feasible sample.
    pub infeasible_fraction: f64,
    /// Runs with at least one step where more than `CAPACITY` pedestrians were visible.
    pub capped_runs: usize,
    /// Runs with a collision, with their indices.
    pub colliding_runs: Vec<usize>,
    /// The pedestrians the robot came within `r_c` of, with the number of runs in which it did,
    /// most often hit first (then by id).
    pub pedestrians_hit: Vec<(u32, usize)>,
    /// The forecasts of every run pooled ([`sim::ForecastCheck`]).
    pub forecast_check: sim::ForecastCheck,
}

/// Groups records by (method, scene, ε), in first-seen order of methods, then scene, then ε.
pub fn summarize(records: &[RunRecord]) -> Vec<Summary> {
    let mut keys: Vec<(String, String, f64)> = Vec::new();
    for r in records {
        let k = (r.method.clone(), r.scene.clone(), r.epsilon);
        if !keys.contains(&k) {
            keys.push(k);
        }
    }
    keys.iter()
        .map(|(m, s, e)| {
            let g: Vec<&RunRecord> = records
                .iter()
                .filter(|r| &r.method == m && &r.scene == s && r.epsilon == *e)
                .collect();
            let ok: Vec<&RunRecord> = g.iter().copied().filter(|r| r.metrics.is_some()).collect();
            let mets: Vec<&Metrics> = ok.iter().filter_map(|r| r.metrics.as_ref()).collect();
            let col: Vec<f64> = mets.iter().map(|m| f64::from(m.collisions)).collect();
            let md: Vec<f64> = mets.iter().filter_map(|m| m.min_distance).collect();
            let pc: Vec<f64> = mets.iter().map(|m| m.positional_cost).collect();
            let all_ms: Vec<f64> = ok.iter().flat_map(|r| r.comp_ms.iter().copied()).collect();
            let steps: usize = ok.iter().map(|r| r.comp_ms.len()).sum();
            let inf: u64 = ok.iter().map(|r| u64::from(r.infeasible_steps)).sum();
            Summary {
                method: m.clone(),
                scene: s.clone(),
                epsilon: *e,
                runs: ok.len(),
                excluded: g.iter().filter(|r| r.excluded).map(|r| r.run).collect(),
                failed: g
                    .iter()
                    .filter(|r| r.error.is_some())
                    .map(|r| r.run)
                    .collect(),
                collision: mean_std(&col),
                min_distance: mean_std(&md),
                success_pct: if mets.is_empty() {
                    f64::NAN
                } else {
                    100.0 * mets.iter().filter(|m| m.success).count() as f64 / mets.len() as f64
                },
                positional_cost: mean_std(&pc),
                comp: TimeStats::of(&all_ms),
                infeasible_fraction: if steps == 0 {
                    0.0
                } else {
                    inf as f64 / steps as f64
                },
                capped_runs: ok.iter().filter(|r| r.capped_steps > 0).count(),
                colliding_runs: ok
                    .iter()
                    .filter(|r| r.metrics.as_ref().is_some_and(|m| !m.success))
                    .map(|r| r.run)
                    .collect(),
                pedestrians_hit: pedestrians_hit(&ok),
                forecast_check: ok.iter().fold(sim::ForecastCheck::default(), |mut a, r| {
                    a.merge(&r.forecast_check);
                    a
                }),
            }
        })
        .collect()
}

/// Each pedestrian id in the runs' collision events with the number of runs it appears in,
/// sorted by that number (descending), then id.
fn pedestrians_hit(runs: &[&RunRecord]) -> Vec<(u32, usize)> {
    let mut counts: Vec<(u32, usize)> = Vec::new();
    for r in runs {
        let mut ids: Vec<u32> = r.collision_events.iter().map(|e| e.id).collect();
        ids.sort_unstable();
        ids.dedup();
        for id in ids {
            match counts.iter_mut().find(|c| c.0 == id) {
                Some(c) => c.1 += 1,
                None => counts.push((id, 1)),
            }
        }
    }
    counts.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
    counts
}

/// `96 (11), 97 (1)`: pedestrian ids with their run counts; `–` for none.
fn hit_list(hits: &[(u32, usize)]) -> String {
    if hits.is_empty() {
        return "–".into();
    }
    hits.iter()
        .map(|(id, n)| format!("{id} ({n})"))
        .collect::<Vec<_>>()
        .join(", ")
}

fn pm(v: (f64, f64), digits: usize) -> String {
    if v.0.is_nan() {
        "n/a".into()
    } else {
        format!("{:.d$} ± {:.d$}", v.0, v.1, d = digits)
    }
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map(|x| format!("{x:.digits$}"))
        .unwrap_or_else(|| "n/a".into())
}

/// A paper row's five published figures (collision, min distance, success %, positional cost,
/// computation ms) at the reports' precisions, joined by `sep`.
fn paper_cells(p: &crate::paper::PaperRow, sep: &str) -> String {
    [
        opt(p.collision, 4),
        opt(p.min_distance, 4),
        opt(p.success_pct, 1),
        opt(p.positional_cost, 2),
        opt(p.comp_ms, 2),
    ]
    .join(sep)
}

/// The Markdown report: the paper's layout (rows: method/ε; per scene: Collision, Min dist,
/// Success %, Positional cost, Comp time ms — mean ± std), the paper's published rows next to
/// ours, then a diagnostics table.
pub fn markdown(summaries: &[Summary], header: &str) -> String {
    let mut scenes: Vec<String> = Vec::new();
    let mut rows: Vec<(String, f64)> = Vec::new();
    for s in summaries {
        if !scenes.contains(&s.scene) {
            scenes.push(s.scene.clone());
        }
        if !rows.iter().any(|(m, e)| m == &s.method && *e == s.epsilon) {
            rows.push((s.method.clone(), s.epsilon));
        }
    }
    let mut out = String::new();
    out.push_str(header);
    out.push_str("\n\n| Method | ε |");
    for sc in &scenes {
        for c in [
            "Collision",
            "Min dist (m)",
            "Success %",
            "Pos. cost",
            "Comp (ms)",
        ] {
            out.push_str(&format!(" {} {c} |", title(sc)));
        }
    }
    out.push_str("\n|---|---|");
    for _ in &scenes {
        out.push_str("---:|---:|---:|---:|---:|");
    }
    out.push('\n');
    let mut eps_seen: Vec<f64> = Vec::new();
    for (m, e) in &rows {
        out.push_str(&format!("| {m} | {} |", eps_label(*e)));
        for sc in &scenes {
            match summaries
                .iter()
                .find(|s| &s.method == m && s.epsilon == *e && &s.scene == sc)
            {
                Some(s) => out.push_str(&format!(
                    " {} | {} | {} | {} | {} |",
                    pm(s.collision, 4),
                    pm(s.min_distance, 4),
                    opt(Some(s.success_pct).filter(|v| v.is_finite()), 1),
                    pm(s.positional_cost, 2),
                    pm((s.comp.mean, s.comp.std), 2)
                )),
                None => out.push_str(" | | | | |"),
            }
        }
        out.push('\n');
        if !eps_seen.contains(e) {
            eps_seen.push(*e);
        }
    }
    for e in &eps_seen {
        if scenes
            .iter()
            .any(|sc| crate::paper::lookup(sc, *e).is_some())
        {
            out.push_str(&format!(
                "| DRCC-MPC, paper (Trajectron++, RTX 3060) | {e} |"
            ));
            for sc in &scenes {
                match crate::paper::lookup(sc, *e) {
                    Some(p) => out.push_str(&format!(" {} |", paper_cells(p, " | "))),
                    None => out.push_str(" n/a | n/a | n/a | n/a | n/a |"),
                }
            }
            out.push('\n');
        }
    }
    out.push_str("\nPaper rows: means only, as quoted in DESIGN §4; cells marked n/a are not available to this project.\n");
    out.push_str("\n### Diagnostics\n\n| Method | Scene | ε | runs | excluded | failed | colliding runs | pedestrians hit (runs) | infeasible steps | comp p99 / max (ms) | runs over capacity |\n|---|---|---|---:|---|---|---|---|---:|---:|---:|\n");
    for s in summaries {
        out.push_str(&format!(
            "| {} | {} | {} | {} | {} {:?} | {} | {} {:?} | {} | {:.2} % | {:.2} / {:.2} | {} |\n",
            s.method,
            s.scene,
            eps_label(s.epsilon),
            s.runs,
            s.excluded.len(),
            s.excluded,
            s.failed.len(),
            s.colliding_runs.len(),
            s.colliding_runs,
            hit_list(&s.pedestrians_hit),
            100.0 * s.infeasible_fraction,
            s.comp.p99,
            s.comp.max,
            s.capped_runs
        ));
    }
    out.push_str(&forecast_markdown(summaries));
    out
}

/// Most lines the forecast and trade-off figures draw; a report with more (method, scene)
/// groups (e.g. `--all-methods`) has the tables only.
pub const MAX_FIGURE_LINES: usize = 8;

/// The lines of the forecast figure: for each (method, scene) that forecast (its first ε; every
/// ε sees the same pedestrians), the 2-σ coverage of the tracked pedestrians' forecasts per
/// step. Empty when there are none or more than [`MAX_FIGURE_LINES`].
pub fn forecast_lines(summaries: &[Summary]) -> Vec<crate::plot::CoverageLine> {
    let dt = ForecastSpec::default().dt;
    let mut seen: Vec<(&str, &str)> = Vec::new();
    let mut lines = Vec::new();
    for s in summaries {
        let t = &s.forecast_check.tracked;
        if t.at(1).is_none() || seen.contains(&(s.method.as_str(), s.scene.as_str())) {
            continue;
        }
        seen.push((s.method.as_str(), s.scene.as_str()));
        lines.push(crate::plot::CoverageLine {
            label: format!("{}, {}", s.method, title(&s.scene)),
            points: (1..=t.n.len())
                .filter_map(|h| t.at(h).map(|(_, _, _, c2)| (h as f64 * dt, c2)))
                .collect(),
            dashed: lines.len() >= 4,
            colour: lines.len(),
        });
    }
    if lines.len() > MAX_FIGURE_LINES {
        lines.clear();
    }
    lines
}

/// The lines of the trade-off figure ([`crate::plot::frontier_svg`]): every (method, scene) run
/// at two or more ε, its points in increasing ε. Empty when there is none, or more than
/// [`MAX_FIGURE_LINES`] lines.
pub fn frontier_lines(summaries: &[Summary]) -> Vec<crate::plot::FrontierLine> {
    let mut lines: Vec<crate::plot::FrontierLine> = Vec::new();
    for s in summaries.iter().filter(|s| s.runs > 0) {
        let n = s.runs as f64;
        let p = s.success_pct / 100.0;
        let point = crate::plot::FrontierPoint {
            epsilon: s.epsilon,
            cost: s.positional_cost.0,
            cost_se: s.positional_cost.1 / n.sqrt(),
            success_pct: s.success_pct,
            success_se: 100.0 * (p * (1.0 - p) / n).sqrt(),
        };
        let scene = title(&s.scene);
        match lines
            .iter_mut()
            .find(|l| l.label == s.method && l.scene == scene)
        {
            Some(l) => l.points.push(point),
            None => lines.push(crate::plot::FrontierLine {
                label: s.method.clone(),
                scene,
                points: vec![point],
            }),
        }
    }
    lines.retain(|l| l.points.len() >= 2);
    for l in &mut lines {
        l.points.sort_by(|a, b| a.epsilon.total_cmp(&b.epsilon));
    }
    if lines.len() > MAX_FIGURE_LINES {
        lines.clear();
    }
    lines
}

/// Forecast steps (of 0.4 s) the forecast table reports: 2 s and 4 s.
pub const CHECK_STEPS: [usize; 2] = [5, 10];

/// The "Forecasts given to the controller" section ([`sim::ForecastCheck`]); empty when no row
/// forecast.
pub fn forecast_markdown(summaries: &[Summary]) -> String {
    let rows: Vec<&Summary> = summaries
        .iter()
        .filter(|s| {
            s.forecast_check.tracked.at(1).is_some() || s.forecast_check.first_seen.at(1).is_some()
        })
        .collect();
    if rows.is_empty() {
        return String::new();
    }
    let dt = ForecastSpec::default().dt;
    let mut out = String::from(
        "\n### Forecasts given to the controller\n\nEvery forecast made in the runs against the recorded future (the replay does not react to the robot), split into pedestrians observed at least twice and first sightings (one position, no velocity): error of the sample mean (RMSE), spread √(mean tr Σ̂), and how often the truth fell inside the 1-σ / 2-σ ellipse of the sample covariance (reference: what a right Gaussian forecast with as many samples covers, 36.8 % / 82.7 % for 30; 39.3 % / 86.5 % with the true covariance). Spread below RMSE and coverage below the reference mean an overconfident forecast. The energy score (ES, m) of the position at that step is a proper score: lower is better, it rewards neither spread nor narrowness for its own sake. 'ES asks ×' is the factor on the spread (about the mean, as `--spread-scale`; 0.5 … 2.83 in steps of 2^(1/4), ≤/≥ at the edges) with the lowest mean ES at that step: above 1 the forecasts are too narrow for their errors, below 1 too wide.\n\n| Method | Scene | ε | history | reference 1σ / 2σ |",
    );
    for h in CHECK_STEPS {
        let t = h as f64 * dt;
        out.push_str(&format!(
            " forecasts {t} s | RMSE {t} s (m) | spread {t} s (m) | 1σ / 2σ {t} s | ES {t} s (m) | ES asks × {t} s |"
        ));
    }
    out.push_str("\n|---|---|---|---|---:|");
    for _ in CHECK_STEPS {
        out.push_str("---:|---:|---:|---:|---:|---:|");
    }
    out.push('\n');
    for s in rows {
        let c = &s.forecast_check;
        for (label, sums) in [
            ("≥ 2 positions", &c.tracked),
            ("first sighting", &c.first_seen),
        ] {
            let (r1, r2) = sums.reference();
            let reference = if r1.is_finite() && r2.is_finite() {
                format!("{:.1} % / {:.1} %", 100.0 * r1, 100.0 * r2)
            } else {
                "n/a".into()
            };
            out.push_str(&format!(
                "| {} | {} | {} | {label} | {reference} |",
                s.method,
                s.scene,
                eps_label(s.epsilon)
            ));
            for h in CHECK_STEPS {
                match sums.at(h) {
                    Some((rmse, spread, c1, c2)) => out.push_str(&format!(
                        " {} | {rmse:.3} | {spread:.3} | {:.1} % / {:.1} % | {} | {} |",
                        sums.n[h - 1],
                        100.0 * c1,
                        100.0 * c2,
                        sums.energy_at(h)
                            .map_or_else(|| "n/a".into(), |e| format!("{e:.3}")),
                        sums.best_spread_at(h).map_or_else(
                            || "n/a".into(),
                            |(f, edge)| crate::forecast_eval::spread_factor_label(f, edge)
                        )
                    )),
                    None => out.push_str(" 0 | n/a | n/a | n/a | n/a | n/a |"),
                }
            }
            out.push('\n');
        }
    }
    out
}

/// The paper's published row for one of our rows, if this project has it: only DRCC-MPC with
/// the paper's risk model and per-step allocation is the paper's method ([`crate::paper`]).
pub fn paper_row(
    method: &str,
    scene: &str,
    epsilon: f64,
) -> Option<&'static crate::paper::PaperRow> {
    if method.starts_with("DRCC-MPC ") && method.contains("/paper/per-step") {
        crate::paper::lookup(scene, epsilon)
    } else {
        None
    }
}

/// The comparison report (`drcc eval --all-methods`, or any report with several methods): one
/// table per scene with a row per (method, ε) — mean ± std of collisions, minimum distance,
/// success, positional cost and computation time per control update, its p99 — and the paper's
/// published numbers beside ours where [`paper_row`] has them, then the diagnostics table.
pub fn comparison_markdown(summaries: &[Summary], header: &str) -> String {
    let mut scenes: Vec<String> = Vec::new();
    for s in summaries {
        if !scenes.contains(&s.scene) {
            scenes.push(s.scene.clone());
        }
    }
    let mut out = String::new();
    out.push_str(header);
    out.push('\n');
    for sc in &scenes {
        out.push_str(&format!(
            "\n### {}\n\n| Method | ε | Collision | Min dist (m) | Success % | Pos. cost | Comp (ms) | Comp p99 (ms) | Paper: collision / min dist / success % / pos. cost / ms |\n|---|---|---:|---:|---:|---:|---:|---:|---|\n",
            title(sc)
        ));
        for s in summaries.iter().filter(|s| &s.scene == sc) {
            let paper = paper_row(&s.method, sc, s.epsilon)
                .map(|p| paper_cells(p, " / "))
                .unwrap_or_else(|| "n/a".into());
            out.push_str(&format!(
                "| {} | {} | {} | {} | {} | {} | {} | {:.3} | {} |\n",
                s.method,
                eps_label(s.epsilon),
                pm(s.collision, 4),
                pm(s.min_distance, 4),
                opt(Some(s.success_pct).filter(|v| v.is_finite()), 1),
                pm(s.positional_cost, 2),
                pm((s.comp.mean, s.comp.std), 3),
                s.comp.p99,
                paper
            ));
        }
    }
    out.push_str("\nPaper column: Ryu & Mehr, Table I, as quoted in DESIGN §4 (Trajectron++ forecaster, RTX 3060; means only; its positional cost has the reference's ½ factor); n/a = not available to this project. ε `–`: the method does not use ε (one run per start). Comp: wall time of one control update (forecast + optimization); the exhaustive search updates every 0.4 s, the others every 0.1 s.\n");
    let md = markdown(summaries, "");
    if let Some(i) = md.find("\n### Diagnostics") {
        out.push_str(&md[i..]);
    }
    out
}

/// One method against a reference method on the same runs of one scene and ε (same start, and
/// the same seed: run seeds depend on scene, run and ε only): what the two rows of means do not
/// show, whether the difference holds run by run.
#[derive(Clone, Debug, PartialEq)]
pub struct Paired {
    /// The method.
    pub method: String,
    /// The reference method (the report's first).
    pub reference: String,
    /// Scene.
    pub scene: String,
    /// ε.
    pub epsilon: f64,
    /// Runs that both completed from the same start.
    pub runs: usize,
    /// Positional cost, method − reference: mean over the runs and its standard error
    /// (population std / √n, as in the trade-off figure).
    pub cost_diff: (f64, f64),
    /// Runs in which the method's positional cost is the lower.
    pub cost_lower: usize,
    /// Runs in which only the method collides (`b`).
    pub only_method_collides: usize,
    /// Runs in which only the reference collides (`c`).
    pub only_reference_collides: usize,
    /// Exact two-sided McNemar p-value of the success difference ([`mcnemar_exact`]).
    pub p_success: f64,
}

/// Exact two-sided McNemar test: with `b` and `c` the runs where only one of two methods
/// collides, `p = min(1, 2·P(X ≤ min(b, c)))`, `X ~ Bin(b + c, ½)`; 1 when `b + c = 0`. Below
/// 0.05, a split as uneven as this one is unlikely if both methods were equally safe.
pub fn mcnemar_exact(b: usize, c: usize) -> f64 {
    let n = b + c;
    let ln_half_n = -(n as f64) * std::f64::consts::LN_2;
    // ln C(n, i), accumulated: C(n, i) = C(n, i − 1)·(n − i + 1)/i.
    let mut ln_choose = 0.0;
    let mut tail = 0.0;
    for i in 0..=b.min(c) {
        if i > 0 {
            ln_choose += ((n - i + 1) as f64).ln() - (i as f64).ln();
        }
        tail += (ln_choose + ln_half_n).exp();
    }
    (2.0 * tail).min(1.0)
}

/// Every method after the first against the first (the reference), per scene and ε, on the
/// runs both completed from the same start. Empty with one method.
pub fn paired(records: &[RunRecord]) -> Vec<Paired> {
    let mut methods: Vec<&str> = Vec::new();
    for r in records {
        if !methods.contains(&r.method.as_str()) {
            methods.push(&r.method);
        }
    }
    let Some((&reference, others)) = methods.split_first() else {
        return Vec::new();
    };
    let done = |r: &&RunRecord| r.metrics.is_some();
    let refs: std::collections::HashMap<(&str, u64, usize), &RunRecord> = records
        .iter()
        .filter(|r| r.method == reference)
        .filter(done)
        .map(|r| ((r.scene.as_str(), r.epsilon.to_bits(), r.run), r))
        .collect();
    let mut out = Vec::new();
    for &m in others {
        let mut keys: Vec<(&str, f64)> = Vec::new();
        for r in records.iter().filter(|r| r.method == m) {
            if !keys.contains(&(r.scene.as_str(), r.epsilon)) {
                keys.push((&r.scene, r.epsilon));
            }
        }
        for (scene, epsilon) in keys {
            let pairs: Vec<(&Metrics, &Metrics)> = records
                .iter()
                .filter(|r| r.method == m && r.scene == scene && r.epsilon == epsilon)
                .filter(done)
                .filter_map(|r| {
                    let q = refs.get(&(scene, epsilon.to_bits(), r.run))?;
                    (q.start == r.start).then_some((r.metrics.as_ref()?, q.metrics.as_ref()?))
                })
                .collect();
            if pairs.is_empty() {
                continue;
            }
            let d: Vec<f64> = pairs
                .iter()
                .map(|(a, b)| a.positional_cost - b.positional_cost)
                .collect();
            let (mean, sd) = mean_std(&d);
            let b = pairs
                .iter()
                .filter(|(a, q)| !a.success && q.success)
                .count();
            let c = pairs
                .iter()
                .filter(|(a, q)| a.success && !q.success)
                .count();
            out.push(Paired {
                method: m.to_string(),
                reference: reference.to_string(),
                scene: scene.to_string(),
                epsilon,
                runs: pairs.len(),
                cost_diff: (mean, sd / (pairs.len() as f64).sqrt()),
                cost_lower: d.iter().filter(|&&x| x < 0.0).count(),
                only_method_collides: b,
                only_reference_collides: c,
                p_success: mcnemar_exact(b, c),
            });
        }
    }
    out
}

/// The table of [`paired`] (empty string when there is nothing to pair).
pub fn paired_markdown(pairs: &[Paired]) -> String {
    let Some(first) = pairs.first() else {
        return String::new();
    };
    let mut out = format!(
        "\n### Paired against {}\n\nThe same runs (same start and seed), method minus reference. McNemar p: exact two-sided test of the success difference from the runs where only one of the two collides; below 0.05 the split is unlikely to be chance.\n\n| Method | Scene | ε | paired runs | pos. cost, method − reference | lower cost in | collide: method only / reference only | McNemar p |\n|---|---|---|---:|---:|---:|---:|---:|\n",
        first.reference
    );
    for p in pairs {
        out.push_str(&format!(
            "| {} | {} | {} | {} | {:+.2} ± {:.2} | {} of {} | {} / {} | {:.3} |\n",
            p.method,
            title(&p.scene),
            eps_label(p.epsilon),
            p.runs,
            p.cost_diff.0,
            p.cost_diff.1,
            p.cost_lower,
            p.runs,
            p.only_method_collides,
            p.only_reference_collides,
            p.p_success
        ));
    }
    out
}

/// `ε` for a table: `–` for the ε-free methods' `0`.
fn eps_label(e: f64) -> String {
    if e == 0.0 {
        "–".into()
    } else {
        format!("{e}")
    }
}

fn title(s: &str) -> String {
    match s {
        "eth" => "ETH".into(),
        "hotel" => "Hotel".into(),
        other => {
            let mut c = other.chars();
            c.next()
                .map(|f| f.to_uppercase().collect::<String>() + c.as_str())
                .unwrap_or_default()
        }
    }
}

/// Per-run CSV (no per-step timings).
pub fn csv(records: &[RunRecord]) -> String {
    let mut out = String::from(
        "method,scene,epsilon,run,seed,start_x,start_y,excluded,error,collisions,min_distance,success,positional_cost,final_goal_distance,comp_mean_ms,comp_std_ms,comp_p99_ms,comp_max_ms,infeasible_steps,capped_steps,max_visible,held_forecasts\n",
    );
    for r in records {
        let m = r.metrics.as_ref();
        let f = |v: Option<f64>| v.map(|x| format!("{x}")).unwrap_or_default();
        out.push_str(&format!(
            "\"{}\",{},{},{},{},{},{},{},\"{}\",{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
            r.method.replace('"', "'"),
            r.scene,
            r.epsilon,
            r.run,
            r.seed,
            r.start[0],
            r.start[1],
            r.excluded,
            r.error.as_deref().unwrap_or("").replace('"', "'"),
            m.map(|m| m.collisions.to_string()).unwrap_or_default(),
            f(m.and_then(|m| m.min_distance)),
            m.map(|m| m.success.to_string()).unwrap_or_default(),
            f(m.map(|m| m.positional_cost)),
            f(m.map(|m| m.final_goal_distance)),
            r.comp.mean,
            r.comp.std,
            r.comp.p99,
            r.comp.max,
            r.infeasible_steps,
            r.capped_steps,
            r.max_visible,
            r.held_forecasts
        ));
    }
    out
}

/// Writes `bytes` to `path` atomically: a temporary file in the same folder, then a rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir)?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    let tmp = dir.join(format!(".{name}.tmp.{}", std::process::id()));
    {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    std::fs::rename(&tmp, path)
}

/// Writes `<dir>/<stem>.{md,csv,json}`; returns the paths written.
pub fn write_reports(
    dir: &Path,
    stem: &str,
    records: &[RunRecord],
    meta: serde_json::Value,
    header: &str,
) -> Result<(String, Vec<PathBuf>), String> {
    let summaries = summarize(records);
    let mut methods: Vec<&str> = summaries.iter().map(|s| s.method.as_str()).collect();
    methods.dedup();
    let md = if methods.len() > 1 {
        comparison_markdown(&summaries, header) + &paired_markdown(&paired(records))
    } else {
        markdown(&summaries, header)
    };
    let file = EvalFile {
        meta,
        runs: records.to_vec(),
    };
    let json = serde_json::to_vec(&file).map_err(|e| e.to_string())?;
    let paths = [
        dir.join(format!("{stem}.md")),
        dir.join(format!("{stem}.csv")),
        dir.join(format!("{stem}.json")),
    ];
    write_atomic(&paths[0], md.as_bytes()).map_err(|e| format!("{}: {e}", paths[0].display()))?;
    write_atomic(&paths[1], csv(records).as_bytes())
        .map_err(|e| format!("{}: {e}", paths[1].display()))?;
    write_atomic(&paths[2], &json).map_err(|e| format!("{}: {e}", paths[2].display()))?;
    let mut paths = paths.to_vec();
    let lines = forecast_lines(&summaries);
    if !lines.is_empty() {
        let samples = summaries
            .iter()
            .find(|s| s.forecast_check.tracked.forecasts > 0)
            .map_or(0, |s| {
                s.forecast_check.tracked.mean_samples().round() as usize
            });
        let svg = crate::plot::calibration_svg(
            "Closed loop: truth inside the 2-σ ellipse of the forecasts the controller got (pedestrians seen ≥ 2 times)",
            samples,
            &lines,
        )
        .map_err(|e| format!("forecast figure: {e}"))?;
        let path = dir.join(format!("{stem}-forecasts.svg"));
        write_atomic(&path, svg.as_bytes()).map_err(|e| format!("{}: {e}", path.display()))?;
        paths.push(path);
    }
    let lines = frontier_lines(&summaries);
    if !lines.is_empty() {
        let svg = crate::plot::frontier_svg(
            "Safety against positional cost, one point per ε (±1 standard error)",
            &lines,
        )
        .map_err(|e| format!("trade-off figure: {e}"))?;
        let path = dir.join(format!("{stem}-frontier.svg"));
        write_atomic(&path, svg.as_bytes()).map_err(|e| format!("{}: {e}", path.display()))?;
        paths.push(path);
    }
    Ok((md, paths))
}

/// Reads shard JSON files and combines their runs (a run present in several files — same
/// method, scene, ε and run — is kept once, the first seen). Each run's forecast sums must pass
/// [`sim::ForecastCheck::check`]. Runs are deterministic, so two
/// copies of a run must agree on start, seed, outcome and metrics (timings may differ). Copies
/// that disagree come from different code or options under one method label: an error.
/// Runs are sorted by method order of appearance, scene, ε and run.
pub fn merge(files: &[PathBuf]) -> Result<Vec<RunRecord>, String> {
    let mut all: Vec<RunRecord> = Vec::new();
    let mut seen: std::collections::HashMap<(String, String, u64, usize), (usize, usize)> =
        std::collections::HashMap::new();
    for (fi, f) in files.iter().enumerate() {
        let text = std::fs::read_to_string(f).map_err(|e| format!("{}: {e}", f.display()))?;
        let ef: EvalFile =
            serde_json::from_str(&text).map_err(|e| format!("{}: {e}", f.display()))?;
        for r in ef.runs {
            r.forecast_check.check().map_err(|e| {
                format!(
                    "{}: {} run {} at ε {} of {:?}: forecast_check.{e}",
                    f.display(),
                    r.scene,
                    r.run,
                    r.epsilon,
                    r.method
                )
            })?;
            let key = (
                r.method.clone(),
                r.scene.clone(),
                r.epsilon.to_bits(),
                r.run,
            );
            match seen.entry(key) {
                std::collections::hash_map::Entry::Vacant(v) => {
                    v.insert((fi, all.len()));
                    all.push(r);
                }
                std::collections::hash_map::Entry::Occupied(o) => {
                    let (first, i) = *o.get();
                    let q = &all[i];
                    let same = (q.start, q.seed, q.excluded, &q.error, &q.metrics)
                        == (r.start, r.seed, r.excluded, &r.error, &r.metrics);
                    if !same {
                        return Err(format!(
                            "{}: {} run {} at ε {} of {:?} differs from the same run in {} \
                             (another code version or options under one method label); \
                             merge only files of one configuration",
                            f.display(),
                            r.scene,
                            r.run,
                            r.epsilon,
                            r.method,
                            files[first].display()
                        ));
                    }
                }
            }
        }
    }
    let mut methods: Vec<String> = Vec::new();
    for r in &all {
        if !methods.contains(&r.method) {
            methods.push(r.method.clone());
        }
    }
    all.sort_by(|a, b| {
        let ma = methods.iter().position(|m| m == &a.method);
        let mb = methods.iter().position(|m| m == &b.method);
        ma.cmp(&mb)
            .then(scene_order(&a.scene).cmp(&scene_order(&b.scene)))
            .then(a.epsilon.total_cmp(&b.epsilon))
            .then(a.run.cmp(&b.run))
    });
    Ok(all)
}

fn scene_order(s: &str) -> usize {
    SceneName::ALL
        .iter()
        .position(|n| n.as_str() == s)
        .unwrap_or(usize::MAX)
}
