//! The paper's evaluation protocol (DESIGN §4): which runs, scenes, ε, forecaster and method an
//! evaluation covers ([`EvalOptions`], [`all_methods`] for the full comparison). Running them is
//! [`run`], summarising [`summary`], combining shard files [`mod@merge`]; the Markdown / CSV / JSON
//! reports and figures are [`report`] (its motion part [`motion_report`]). Evaluation layer: imports the closed loop and below;
//! only [`report`] draws.

pub mod episode_report;
pub mod merge;
pub mod motion_report;
pub mod paper_report;
pub mod report;
pub mod run;
pub mod summary;

use drcc_core::{RiskAllocation, RiskModel};

use crate::crowd::scenario::{CrowdNavParams, Layout};
use crate::crowd::{CrowdError, CrowdKind};
use crate::data::{DataDir, SceneName};
use crate::forecasters::PredictorChoice;
use crate::planners::drcc::{ControlOptions, allocation_name, model_name};
use crate::planners::{
    Backend, BicConfig, BicPlant, CAPACITY, CostateModel, EntropicConfig, ExhaustiveConfig, Method,
    RssacConfig, SarlConfig, SarlDeploy, SarlModel,
};
use crate::replay::Interpolation;
use crate::seeds::run_seed;

pub use merge::merge;
pub use run::{EvalError, EvalFile, RunRecord, evaluate, evaluate_set};
pub use summary::{Failure, Paired, Summary, failures, paired, summarize};

/// Most runs one `--runs` may name (the protocol file has 1000 start positions).
pub const MAX_RUNS: usize = 100_000;

/// The crowd an evaluation runs against ([`crate::crowd`]).
#[derive(Clone, Debug, PartialEq)]
pub struct CrowdOptions {
    /// Replay (the paper's protocol), ORCA or social force. A reactive kind turns every
    /// recorded scene into a data-seeded crowd.
    pub kind: CrowdKind,
    /// Whether the humans see the robot; `None`: yes in a data-seeded crowd, no in CrowdNav's
    /// scenarios (CrowdNav's default, `[robot] visible = false`).
    pub robot_visible: Option<bool>,
    /// CrowdNav's scenarios to run besides the recorded scenes.
    pub layouts: Vec<Layout>,
    /// Humans per CrowdNav episode; each count is a scenario of its own.
    pub humans: Vec<usize>,
    /// Radius (m) of CrowdNav's circle (and so of the robot's start and goal); CrowdNav's 4.
    pub circle_radius: f64,
}

impl Default for CrowdOptions {
    fn default() -> Self {
        Self {
            kind: CrowdKind::Replay,
            robot_visible: None,
            layouts: Vec::new(),
            humans: vec![5],
            circle_radius: CrowdNavParams::default().circle_radius,
        }
    }
}

impl CrowdOptions {
    /// Whether the robot is visible in a data-seeded crowd (default yes).
    pub fn visible_in_recording(&self) -> bool {
        self.robot_visible.unwrap_or(true)
    }

    /// Whether the robot is visible in a CrowdNav scenario (default no).
    pub fn visible_in_layout(&self) -> bool {
        self.robot_visible.unwrap_or(false)
    }

    /// The scenario name of a recorded scene in the records: `eth` for a replay,
    /// `eth/orca/visible` for a data-seeded crowd.
    pub fn scene_label(&self, scene: SceneName) -> String {
        if self.kind.reactive() {
            format!(
                "{}/{}/{}",
                scene.as_str(),
                self.kind.name(),
                visibility(self.visible_in_recording())
            )
        } else {
            scene.as_str().to_string()
        }
    }

    /// The scenario name of a CrowdNav layout: `circle-crossing-5/orca/invisible`
    /// (`circle-crossing-20-r6/…` on a circle of another radius).
    pub fn layout_label(&self, layout: Layout, humans: usize) -> String {
        format!(
            "{}/{}/{}",
            self.layout_seed_name(layout, humans),
            self.kind.name(),
            visibility(self.visible_in_layout())
        )
    }

    /// The name the episodes' seeds derive from ([`layout_seed_name`]), with the circle's
    /// radius when it is not CrowdNav's (`circle-crossing-20-r6`).
    pub fn layout_seed_name(&self, layout: Layout, humans: usize) -> String {
        let base = layout_seed_name(layout, humans);
        if self.circle_radius == CrowdNavParams::default().circle_radius {
            base
        } else {
            format!("{base}-r{}", self.circle_radius)
        }
    }

    /// The run seed of CrowdNav episode `run` at `epsilon`: [`run_seed`] of
    /// [`CrowdOptions::layout_seed_name`] (the same for every crowd model and visibility).
    pub fn layout_seed(&self, layout: Layout, humans: usize, run: usize, epsilon: f64) -> u64 {
        run_seed(&self.layout_seed_name(layout, humans), run, epsilon)
    }

    /// The episode parameters of `layout` with `humans` humans (CrowdNav's, on a circle of
    /// `circle_radius`, checked).
    pub fn layout_params(&self, humans: usize) -> Result<CrowdNavParams, CrowdError> {
        let p = CrowdNavParams {
            humans,
            circle_radius: self.circle_radius,
            ..CrowdNavParams::default()
        };
        p.check()?;
        Ok(p)
    }

    /// Checks the combination before any run: CrowdNav's scenarios need a reactive crowd,
    /// the recorded future (oracle) and recorded forecast files need a replay, every human
    /// count must fit.
    pub fn check(&self, predictor: &PredictorChoice) -> Result<(), CrowdError> {
        if !self.kind.reactive() && !self.layouts.is_empty() {
            return Err(CrowdError::new(
                "--scenario",
                format!(
                    "{}: CrowdNav's scenarios need humans that move themselves: add --crowd orca or --crowd social-force",
                    self.layouts[0].name()
                ),
            ));
        }
        if self.kind.reactive() {
            match predictor {
                PredictorChoice::Oracle => {
                    return Err(CrowdError::new(
                        "--forecaster",
                        format!(
                            "oracle: the recorded future does not exist for a reactive crowd (--crowd {}); use cv, learned or neural",
                            self.kind.name()
                        ),
                    ));
                }
                PredictorChoice::File(p) => {
                    return Err(CrowdError::new(
                        "--forecaster",
                        format!(
                            "file:{p}: a forecast file holds forecasts of the recording, not of a reactive crowd (--crowd {}); use cv, learned or neural",
                            self.kind.name()
                        ),
                    ));
                }
                _ => {}
            }
        }
        if !self.layouts.is_empty() {
            for &h in &self.humans {
                self.layout_params(h)?;
            }
        }
        Ok(())
    }
}

fn visibility(v: bool) -> &'static str {
    if v { "visible" } else { "invisible" }
}

/// The name a CrowdNav episode's seeds derive from (`circle-crossing-5`): the same for every
/// method, ε, crowd model and visibility, so they all meet the same humans.
pub fn layout_seed_name(layout: Layout, humans: usize) -> String {
    format!("{}-{humans}", layout.name())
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
    pub backend: Backend,
    /// The controller: DRCC-MPC (with `model`, `allocation`, each ε) or a baseline, which is run
    /// once per scene and run (see [`EvalOptions::epsilon_free`]).
    pub method: Method,
    /// DRCC-MPC's robot, acceleration limit and plan choice (the baselines ignore it).
    pub control: ControlOptions,
    /// The crowd: replay, or reactive humans, and CrowdNav's scenarios.
    pub crowd: CrowdOptions,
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
            backend: Backend::Cpu,
            method: Method::Drcc,
            control: ControlOptions::default(),
            crowd: CrowdOptions::default(),
        }
    }
}

impl EvalOptions {
    /// Method label for reports, e.g. `DRCC-MPC cv/paper/per-step`.
    /// Baselines: `Exhaustive search (9 primitives × 4 segments) cv`, `BIC` (no forecaster).
    pub fn method(&self) -> String {
        let mut m = match &self.method {
            Method::Drcc => {
                format!(
                    "DRCC-MPC {}/{}/{}",
                    self.predictor.label(),
                    model_name(self.model),
                    allocation_name(self.allocation)
                ) + &self.control.label_suffix()
            }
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
    /// The `meta` object of the JSON file: the tool, method, scenes, ε list, run count, shard,
    /// samples, data folder, threads, wall time (s) and the controller's pedestrian capacity.
    pub fn meta(&self, data: &DataDir, wall_s: f64) -> serde_json::Value {
        serde_json::json!({
            "tool": concat!("drcc ", env!("CARGO_PKG_VERSION")),
            "method": self.method(),
            "scenes": self.scenes.iter().map(|s| s.as_str()).collect::<Vec<_>>(),
            "epsilons": self.epsilons,
            "runs": self.runs.len(),
            "shard": self.shard.map(|(i, n)| format!("{i}/{n}")),
            "samples": self.samples,
            "data": data.root.display().to_string(),
            "threads": rayon::current_num_threads(),
            "wall_s": wall_s,
            "capacity": CAPACITY,
            "controller": self.control.to_json(),
            "crowd": {
                "kind": self.crowd.kind.name(),
                "robot_visible": self.crowd.robot_visible,
                "layouts": self.crowd.layouts.iter().map(|l| l.name()).collect::<Vec<_>>(),
                "humans": self.crowd.humans,
            },
        })
    }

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
/// variants of `base` (which fixes the runs, scenes, ε list, forecaster, clock and DRCC-MPC's
/// controller), in the paper's order first:
/// - the paper's rows ([`crate::paper::paper_key`]): BIC; CrowdNav's SARL (`crowdnav`, when
///   `crowdnav` gives a model); the exhaustive search over all
///   9⁴ = 6561 primitive sequences (no latency); RSSAC at σ = 0 and σ = 1; DRCC-MPC with the
///   paper's risk model and the paper's CEM (`ControlOptions::PAPER`) at every ε;
/// - the rows the paper does not have: DRCC-MPC with `base`'s controller where it is not the
///   paper's (the smooth default); the tight (Cantelli), exact (Marshall–Olkin) and Gaussian
///   constraints at every ε and the mean-only constraint, with `base`'s controller; the
///   reference's exhaustive search with its 0.4 s latency (729 distinct sequences); the
///   reference's BIC (its acceleration applied as a velocity); RSSAC with
///   the reference's double-integrator costates (σ = 1); SARL with the reference's
///   acceleration applied as a velocity (`crowdnav-reference`); the entropic-risk search
///   (RSSAC's nominal search alone).
///
/// The baselines and the mean-only constraint are ε-free (one run per start).
pub fn all_methods(base: &EvalOptions, crowdnav: Option<&SarlModel>) -> Vec<EvalOptions> {
    let drcc = |model, control| EvalOptions {
        method: Method::Drcc,
        model,
        allocation: RiskAllocation::PerStep,
        control,
        ..base.clone()
    };
    let baseline = |method| EvalOptions {
        method,
        ..drcc(RiskModel::Paper, base.control)
    };
    let rssac = |sigma, model| {
        baseline(Method::Rssac(RssacConfig {
            sigma,
            model,
            ..RssacConfig::default()
        }))
    };
    let sarl = |deploy| {
        crowdnav.map(|m| {
            baseline(Method::Sarl(SarlConfig {
                deploy,
                ..SarlConfig::new(m.clone())
            }))
        })
    };
    let mut rows = vec![baseline(Method::Bic(BicConfig::default()))];
    rows.extend(sarl(SarlDeploy::Velocity));
    rows.extend([
        baseline(Method::Exhaustive(ExhaustiveConfig {
            latency: false,
            ..ExhaustiveConfig::default()
        })),
        rssac(0.0, CostateModel::SingleIntegrator),
        rssac(1.0, CostateModel::SingleIntegrator),
        drcc(RiskModel::Paper, ControlOptions::PAPER),
    ]);
    if base.control != ControlOptions::PAPER {
        rows.push(drcc(RiskModel::Paper, base.control));
    }
    rows.extend([
        drcc(RiskModel::Tight, base.control),
        drcc(RiskModel::Exact, base.control),
        drcc(RiskModel::Gaussian, base.control),
        drcc(RiskModel::MeanOnly, base.control),
        baseline(Method::Exhaustive(ExhaustiveConfig::default())),
        baseline(Method::Bic(BicConfig {
            plant: BicPlant::ReferenceAcceleration,
            ..BicConfig::default()
        })),
        rssac(1.0, CostateModel::Reference),
    ]);
    rows.extend(sarl(SarlDeploy::ReferenceAcceleration));
    rows.push(baseline(Method::Entropic(EntropicConfig::default())));
    rows
}
