//! The planners behind the closed loop ([`crate::sim::run_method`]), each a [`Planner`]: one
//! plant (single integrator, `Δt = 0.1 s`, `|u| ≤ 2 m/s`), one replayed crowd, the same
//! forecasts (the raw samples and their per-step moments), the same metrics and timing.
//!
//! - [`drcc`]: DRCC-MPC, the core's constrained CEM with the DR-CVaR constraint (and the risk
//!   models the comparison needs: tight, exact, Gaussian, mean-only), on the CPU or the GPU.
//! - [`exhaustive`]: exhaustive search over 9 velocity primitives in 0.4 s segments with the
//!   expected exponential collision cost (the paper's "Exhaustive", reference §8.2).
//! - [`bic`]: buffered input cells: an LQ tracker projected onto the robot's buffered Voronoi
//!   cell (reference §8.1). It uses the pedestrians' current positions only.
//! - [`rssac`]: RSSAC, risk-sensitive sequential action control (reference §8.3): 17 nominal
//!   schedules scored by the entropic risk, the costates of the best, the optimal action
//!   `u* = −C_u⁻¹ c(τ)`, its application time and duration, kept only if the risk improves.
//! - [`entropic`]: the nominal search of RSSAC alone (17 nominal control blocks scored by the
//!   entropic risk of the sampled costs), without the sequential action control step; its own
//!   row, not RSSAC.
//!
//! The baselines share the reference's cost model ([`CostParams`], `params_cost.jl`) and its
//! target trajectory ([`TargetTrajectory`], `utils.jl` `get_nominal_trajectory`), in [`cost`]:
//! the cost of a control sequence `u_0 … u_{K−1}` from `p_0`, for forecast sample `m`, is
//! ```text
//! J_m = Δt Σ_{k=0}^{K−1} [ ½ c_u |u_k|² + ½ c_p |p_k − r(t_k)|² + Σ_i α e^{−|p_k − a_i^m(t_k)|²/(2λ)} ]
//!       + β_pos ½ c_p |p_K − r(t_K)|² + β_col Σ_i α e^{−|p_K − a_i^m(t_K)|²/(2λ)}
//! ```
//! (`forward_backward_simulation.jl` `integrate_costs`), with `r` the target trajectory and
//! `a_i^m` sample `m` of pedestrian `i`'s forecast. The reference integrates on a 0.02 s grid;
//! these baselines integrate on the plant's 0.1 s control grid (the plant they run on).
//!
//! Planners layer: imports the forecasters' types and the replay's interpolation only.

pub mod bic;
pub mod cost;
pub mod drcc;
pub mod entropic;
pub mod exhaustive;
pub mod rssac;
pub mod sarl;

use drcc_core::{ControllerConfig, Moments};

use crate::replay::Interpolation;

pub use bic::{Bic, BicConfig, BicPlant};
pub use cost::{
    CostParams, TargetTrajectory, commit_schedule, dist2, entropic_risk, sample_grid, saturate,
    steps_in,
};
pub use drcc::{Backend, CAPACITY, DrccPlanner, EvalController, EvalPredictions};
pub use entropic::{Entropic, EntropicConfig};
pub use exhaustive::{Exhaustive, ExhaustiveConfig};
pub use rssac::{CostateModel, Rssac, RssacConfig};
pub use sarl::{SarlConfig, SarlDeploy, SarlModel, SarlPlanner};

/// Why a planner could not plan a step (the closed loop adds the time).
#[derive(Debug, thiserror::Error)]
pub enum PlannerError {
    /// The core refused its configuration or a forecast (non-finite, non-PSD, over capacity).
    #[error(transparent)]
    Input(#[from] drcc_core::InputError),
    /// The GPU backend could not be started.
    #[error("GPU backend: {0}")]
    Gpu(#[from] drcc_gpu::GpuError),
    /// The GPU backend failed during a step.
    #[error(transparent)]
    GpuStep(#[from] drcc_core::StepError<drcc_gpu::GpuError>),
    /// A planner's configuration is unusable (the message names the value).
    #[error("{0}")]
    Config(String),
    /// A search found no usable candidate.
    #[error("{0}")]
    NoCandidate(&'static str),
    /// The chosen candidate's objective is not a number.
    #[error("{planner} at t={time}: non-finite risk {value}")]
    NonFinite {
        /// The planner.
        planner: &'static str,
        /// Simulation time (s).
        time: f64,
        /// The objective.
        value: f64,
    },
}

/// One pedestrian as a planner sees it at a control step: where it is now and the forecast in
/// use.
#[derive(Clone, Copy, Debug)]
pub struct PedestrianForecast<'a> {
    /// Pedestrian id.
    pub id: u32,
    /// Position now (m).
    pub position: [f64; 2],
    /// Velocity now (m/s): the backward difference over the last `Δt_pred` (0.4 s), the
    /// velocity the forecasters' neighbour features see (zero for a pedestrian not present
    /// then). SARL reads it; the other planners use the forecasts.
    pub velocity: [f64; 2],
    /// Position observed when the forecast was made (the forecast's node 0).
    pub origin: [f64; 2],
    /// Time (s) the forecast was made.
    pub made_at: f64,
    /// `samples[m][h]`: sample `m`'s position at `made_at + (h+1)·Δt_pred`. Empty for planners
    /// that do not use forecasts ([`Planner::uses_forecasts`]).
    pub samples: &'a [Vec<[f64; 2]>],
    /// The samples' per-step moments in `f32` (sample mean, unbiased covariance;
    /// `drcc_core::moments::sample_moments`), the DR-CVaR constraint's input. Empty without
    /// samples.
    pub moments: &'a [Moments],
}

impl PedestrianForecast<'_> {
    /// Number of samples (at least 1: without samples the forecast is the origin, held).
    pub fn sample_count(&self) -> usize {
        self.samples.len().max(1)
    }

    /// Sample `m`'s position `tau` seconds after the forecast was made. Nodes: `0` = the
    /// origin, `h ≥ 1` = forecast step `h`; between nodes linear (`s = τ/Δt_pred`,
    /// `x = (1 − w)·node_⌊s⌋ + w·node_⌊s⌋+1`, `w = s − ⌊s⌋`) or zero-order hold
    /// (`node_⌊s⌋`), the same two rules as the DRCC-MPC path applies to the moments. Past the
    /// last step the forecast is held. `m` wraps around the sample count.
    pub fn position_at(&self, m: usize, tau: f64, dt_pred: f64, interp: Interpolation) -> [f64; 2] {
        if self.samples.is_empty() {
            return self.origin;
        }
        let sample = &self.samples[m % self.samples.len()];
        let h = sample.len();
        let node = |j: usize| -> [f64; 2] {
            if j == 0 {
                self.origin
            } else {
                sample[j.min(h) - 1]
            }
        };
        if h == 0 {
            return self.origin;
        }
        let s = (tau / dt_pred).max(0.0);
        let j = (s + 1e-6).floor() as usize;
        if j >= h {
            return node(h);
        }
        match interp {
            Interpolation::ZeroOrderHold => node(j),
            Interpolation::Linear => {
                let w = (s - j as f64).clamp(0.0, 1.0);
                let (a, b) = (node(j), node(j + 1));
                [a[0] + w * (b[0] - a[0]), a[1] + w * (b[1] - a[1])]
            }
        }
    }
}

/// What a planner is given at every control step (every `dt`).
#[derive(Clone, Copy, Debug)]
pub struct PlannerInput<'a> {
    /// Simulation time (s).
    pub time: f64,
    /// Robot position (m).
    pub robot: [f64; 2],
    /// Robot heading (rad): a differential-drive robot's orientation; 0 for the holonomic
    /// robot, which has none.
    pub heading: f64,
    /// Goal (m).
    pub goal: [f64; 2],
    /// Control step (s) (0.1).
    pub dt: f64,
    /// Forecast step `Δt_pred` (s) (0.4).
    pub dt_pred: f64,
    /// Time (s) of the last measurement, i.e. the last 0.4 s forecast refresh.
    pub measured_at: f64,
    /// How the crowd (and so the forecast nodes) is interpolated in time.
    pub interpolation: Interpolation,
    /// Every visible pedestrian, nearest first.
    pub pedestrians: &'a [PedestrianForecast<'a>],
}

/// What a planner returns at a control step.
#[derive(Clone, Debug, PartialEq)]
pub struct PlannerStep {
    /// The world-frame velocity applied for the next `dt` (m/s), `|u| ≤ u_max` (for a
    /// differential-drive robot `v (cos θ, sin θ)`).
    pub control: [f64; 2],
    /// The turn rate `ω` (rad/s) applied with it: the heading advances by `ω·dt` (0 for the
    /// holonomic robot).
    pub turn_rate: f64,
    /// Whether this step ran the optimization (a control update, timed by the closed loop);
    /// `false` where a committed schedule was only read out.
    pub updated: bool,
    /// `false` where the planner had to fall back (BIC: empty or unreachable cell).
    pub feasible: bool,
    /// Planned robot positions after this step (for plots).
    pub plan: Vec<[f64; 2]>,
    /// The chosen plan's objective (risk value, cost), for plots and diagnostics.
    pub objective: f64,
    /// How many of the input's pedestrians (nearest first) the plan took into account: all of
    /// them, or the first [`CAPACITY`] for DRCC-MPC.
    pub considered: usize,
    /// Forecasts that ended before the planner's horizon and were held at their last step.
    pub held_forecasts: u32,
}

impl PlannerStep {
    /// The step of a holonomic baseline that always finds a plan: `control` with no turn,
    /// feasible, every visible pedestrian of `input` considered, no forecast held.
    pub fn holonomic(
        input: &PlannerInput<'_>,
        control: [f64; 2],
        updated: bool,
        plan: Vec<[f64; 2]>,
        objective: f64,
    ) -> Self {
        Self {
            control,
            turn_rate: 0.0,
            updated,
            feasible: true,
            plan,
            objective,
            considered: input.pedestrians.len(),
            held_forecasts: 0,
        }
    }
}

/// A controller behind the closed loop's interface. One planner serves one run (it may keep a
/// control schedule and a target trajectory between steps).
pub trait Planner {
    /// Whether the closed loop must forecast the pedestrians for it (BIC does not).
    fn uses_forecasts(&self) -> bool {
        true
    }
    /// The control for this step.
    fn step(&mut self, input: &PlannerInput<'_>) -> Result<PlannerStep, PlannerError>;
}

/// Which controller a run uses.
#[derive(Clone, Debug, PartialEq)]
pub enum Method {
    /// DRCC-MPC (the core's constrained CEM; its risk model and ε come from the run's
    /// `ControllerConfig`). Also the mean-only and Gaussian baselines, which are risk models.
    Drcc,
    /// Exhaustive search over motion primitives (reference §8.2).
    Exhaustive(ExhaustiveConfig),
    /// Buffered input cells (reference §8.1).
    Bic(BicConfig),
    /// RSSAC-style entropic-risk search (reference §8.3, without the SAC step).
    Entropic(EntropicConfig),
    /// RSSAC (reference §8.3).
    Rssac(RssacConfig),
    /// CrowdNav's SARL, a trained value network (reference §8.4).
    Sarl(SarlConfig),
}

impl Method {
    /// Short name, as on the command line.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Drcc => "drcc",
            Self::Exhaustive(c) if !c.latency => "exhaustive-free",
            Self::Exhaustive(_) => "exhaustive",
            Self::Bic(c) if c.plant == BicPlant::ReferenceAcceleration => "bic-reference",
            Self::Bic(c) if c.cell_dt.is_some() => "bic-lqstep",
            Self::Bic(_) => "bic",
            Self::Entropic(c) if !c.latency => "entropic-free",
            Self::Entropic(_) => "entropic",
            Self::Rssac(c) => match (c.model, c.sigma == 0.0) {
                (CostateModel::SingleIntegrator, false) => "rssac",
                (CostateModel::SingleIntegrator, true) => "rssac-sigma0",
                (CostateModel::Reference, false) => "rssac-reference",
                (CostateModel::Reference, true) => "rssac-reference-sigma0",
            },
            Self::Sarl(c) => match c.deploy {
                SarlDeploy::Velocity => "crowdnav",
                SarlDeploy::ReferenceAcceleration => "crowdnav-reference",
            },
        }
    }

    /// Label for reports (without the forecaster).
    pub fn label(&self) -> String {
        match self {
            Self::Drcc => "DRCC-MPC".into(),
            Self::Exhaustive(c) => format!(
                "Exhaustive search ({} primitives × {} segments{})",
                c.primitives().len(),
                c.segments,
                if c.latency { "" } else { ", no latency" }
            ),
            Self::Bic(c) => match (c.plant, c.cell_dt) {
                (BicPlant::ReferenceAcceleration, _) => "BIC (reference accel.-as-velocity)".into(),
                (BicPlant::Velocity, Some(d)) => format!("BIC (cell held {d} s)"),
                (BicPlant::Velocity, None) => "BIC".into(),
            },
            Self::Entropic(c) => format!(
                "Entropic-risk search (RSSAC-style, σ = {}{})",
                c.sigma,
                if c.latency { "" } else { ", no latency" }
            ),
            Self::Rssac(c) => format!(
                "RSSAC (σ = {}{})",
                c.sigma,
                match c.model {
                    CostateModel::SingleIntegrator => "",
                    CostateModel::Reference => ", reference double-integrator costates",
                }
            ),
            Self::Sarl(c) => match c.deploy {
                SarlDeploy::Velocity => "CrowdNav (SARL)".into(),
                SarlDeploy::ReferenceAcceleration => {
                    "CrowdNav (SARL, reference accel.-as-velocity)".into()
                }
            },
        }
    }

    /// Whether the method uses the forecaster (every one but BIC and SARL).
    pub fn uses_forecasts(&self) -> bool {
        !matches!(self, Self::Bic(_) | Self::Sarl(_))
    }

    /// Whether the method uses `ε` (only DRCC-MPC does; its risk model may still ignore it).
    pub fn uses_epsilon(&self) -> bool {
        matches!(self, Self::Drcc)
    }

    /// The method for a robot of another size and speed (CrowdNav's scenarios): BIC's speed
    /// bound and buffer distance (`2 r_c`), the exhaustive search's primitive speed and the
    /// entropic search's and RSSAC's block speeds (scaled so the fastest is `max_speed`, and RSSAC's
    /// action limit) follow the robot;
    /// DRCC-MPC takes them from its configuration ([`drcc::with_robot`]).
    pub fn for_robot(&self, r_c: f64, max_speed: f64) -> Self {
        match self {
            Self::Drcc => Self::Drcc,
            Self::Exhaustive(c) => Self::Exhaustive(ExhaustiveConfig {
                speed: max_speed,
                ..c.clone()
            }),
            Self::Bic(c) => Self::Bic(BicConfig {
                u_max: max_speed,
                min_dist: 2.0 * r_c,
                ..c.clone()
            }),
            Self::Entropic(c) => Self::Entropic(EntropicConfig {
                magnitudes: cost::scaled_to(&c.magnitudes, max_speed),
                ..c.clone()
            }),
            Self::Rssac(c) => Self::Rssac(RssacConfig {
                magnitudes: cost::scaled_to(&c.magnitudes, max_speed),
                u_max: max_speed,
                ..c.clone()
            }),
            Self::Sarl(c) => Self::Sarl(SarlConfig {
                v_pref: max_speed,
                radius: r_c / 2.0,
                ..c.clone()
            }),
        }
    }

    /// The planner for one run from `start` to `goal`: DRCC-MPC is the core's controller with
    /// `config` on `backend`, its sampling stream seeded by `seed`; the baselines ignore those.
    pub fn planner(
        &self,
        start: [f64; 2],
        goal: [f64; 2],
        config: ControllerConfig,
        backend: Backend,
        seed: u64,
    ) -> Result<Box<dyn Planner>, PlannerError> {
        Ok(match self {
            Self::Drcc => Box::new(DrccPlanner::new(config, backend, seed)?),
            Self::Exhaustive(c) => Box::new(Exhaustive::new(c.clone(), start, goal)),
            Self::Bic(c) => Box::new(Bic::new(c.clone(), start, goal)),
            Self::Entropic(c) => Box::new(Entropic::new(c.clone(), start, goal)),
            Self::Rssac(c) => Box::new(Rssac::new(c.clone(), start, goal)?),
            Self::Sarl(c) => Box::new(SarlPlanner::new(c.clone())?),
        })
    }
}
