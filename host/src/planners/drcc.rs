//! DRCC-MPC as a [`Planner`]: the core's constrained CEM ([`drcc_core::Controller`]) at the
//! paper's size with room for [`CAPACITY`] pedestrians, fed the forecasts' per-step moments
//! interpolated onto the controller grid (linear, or zero-order hold for a held replay), on the
//! CPU or on `drcc-gpu`'s compute shader. Also the names of the core's risk models and
//! allocations as the command line and the reports spell them.

use drcc_core::cem::PlanChoice;
use drcc_core::dynamics::{DiffDrive, Plant, Pose, SingleIntegrator};
use drcc_core::{
    Controller, ControllerConfig, Moments, Plan, Predictions, RiskAllocation, RiskModel, Status,
    Vec2,
};
use rand_core::SeedableRng;
use rand_pcg::Pcg64Mcg;

use crate::replay::Interpolation;
use crate::seeds::combine;

use super::{PedestrianForecast, Planner, PlannerError, PlannerInput, PlannerStep};

/// Largest number of pedestrians the evaluation controller considers; beyond it the nearest
/// `CAPACITY` are kept and the run reports it.
pub const CAPACITY: usize = 32;

/// The evaluation controller: the paper's `K = 40`, `N = 400`, `E = 40`, with room for
/// [`CAPACITY`] pedestrians (ETH has up to 27 in one frame).
pub type EvalController = Controller<40, 400, 40, CAPACITY>;

/// Predictions sized for [`EvalController`].
pub type EvalPredictions = Predictions<CAPACITY, 40>;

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

thread_local! {
    static GPU: std::cell::RefCell<Option<drcc_gpu::GpuEvaluator>> =
        const { std::cell::RefCell::new(None) };
}

/// One control step on the GPU backend, creating this thread's evaluator on first use. No
/// adapter is an error naming the backend, not a panic.
fn gpu_step(
    controller: &mut EvalController,
    robot: Pose,
    goal: Vec2,
    preds: &EvalPredictions,
    rng: &mut Pcg64Mcg,
) -> Result<Plan<40>, PlannerError> {
    GPU.with(|cell| {
        let mut slot = cell.borrow_mut();
        let gpu = match slot.as_mut() {
            Some(gpu) => gpu,
            None => slot.insert(drcc_gpu::GpuEvaluator::new()?),
        };
        Ok(*controller.step_batched(robot, goal, preds, rng, gpu)?)
    })
}

/// The control step's position in `f32`, as the core takes it.
pub fn v2(p: [f64; 2]) -> Vec2 {
    Vec2::new(p[0] as f32, p[1] as f32)
}

/// Moments on the controller grid for a zero-order-hold world: at `τ = age + (k+1)·Δt` after
/// the forecast, node `⌊τ/Δt_pred⌋` (node 0 = the observed position `origin` with zero
/// covariance, node `j` = forecast step `j`), held at the last step past its end. This matches
/// a replay that holds each 0.4 s row until the next (the reference's lagging hold, DESIGN ref.
/// §2.2, aligned with the forecast time). Returns the moments and whether the forecast was held.
pub fn zoh_moments(
    origin: Vec2,
    moments: &[Moments],
    age: f64,
    dt_pred: f64,
    dt: f64,
) -> ([Moments; 40], bool) {
    let origin = Moments {
        mean: origin,
        cov: drcc_core::Sym2::ZERO,
    };
    let mut out = [origin; 40];
    let mut held = false;
    for (k, m) in out.iter_mut().enumerate() {
        let tau = age + (k + 1) as f64 * dt;
        let j = (tau / dt_pred + 1e-6).floor() as usize;
        if j > 0 {
            held |= j > moments.len();
            if let Some(last) = moments.get(j.min(moments.len()).wrapping_sub(1)) {
                *m = *last;
            }
        }
    }
    (out, held)
}

/// DRCC-MPC behind the closed loop: the evaluation controller, its predictions buffer and its
/// sampling stream (seeded from the run seed), and the backend that evaluates the candidates.
pub struct DrccPlanner {
    controller: Box<EvalController>,
    predictions: Box<EvalPredictions>,
    rng: Pcg64Mcg,
    backend: Backend,
}

impl DrccPlanner {
    /// The controller with `config` (checked by the core) on `backend`; the CEM's samples come
    /// from a PCG stream seeded by `combine(seed, 0xC0470011)`.
    pub fn new(
        config: ControllerConfig,
        backend: Backend,
        seed: u64,
    ) -> Result<Self, PlannerError> {
        Ok(Self {
            controller: Box::new(EvalController::new(config)?),
            predictions: Box::new(EvalPredictions::new()),
            rng: Pcg64Mcg::seed_from_u64(combine(seed, 0xC047_0011)),
            backend,
        })
    }

    /// Loads the nearest [`CAPACITY`] pedestrians' moments on the controller grid; returns how
    /// many it loaded and how many of their forecasts ended before the horizon.
    fn load(&mut self, input: &PlannerInput<'_>) -> Result<(usize, u32), PlannerError> {
        let peds: &[PedestrianForecast<'_>] =
            &input.pedestrians[..input.pedestrians.len().min(CAPACITY)];
        self.predictions.clear();
        let mut held = 0u32;
        for p in peds {
            let age = input.time - p.made_at;
            let h = if input.interpolation == Interpolation::ZeroOrderHold {
                let (steps, h) = zoh_moments(v2(p.origin), p.moments, age, input.dt_pred, input.dt);
                self.predictions.push(p.id, &steps)?;
                h
            } else {
                self.predictions.push_forecast(
                    p.id,
                    v2(p.origin),
                    p.moments,
                    input.dt_pred as f32,
                    age as f32,
                    input.dt as f32,
                )?
            };
            held += u32::from(h);
        }
        Ok((peds.len(), held))
    }
}

impl Planner for DrccPlanner {
    fn step(&mut self, input: &PlannerInput<'_>) -> Result<PlannerStep, PlannerError> {
        let (considered, held_forecasts) = self.load(input)?;
        let (goal, robot) = (v2(input.goal), pose(input));
        let plan = match self.backend {
            Backend::Cpu => *self
                .controller
                .step(robot, goal, &self.predictions, &mut self.rng)?,
            Backend::Gpu => gpu_step(
                &mut self.controller,
                robot,
                goal,
                &self.predictions,
                &mut self.rng,
            )?,
        };
        let plant = self.controller.config().plant;
        let v = plant.velocity(robot, plan.control);
        Ok(PlannerStep {
            control: [f64::from(v.x), f64::from(v.y)],
            turn_rate: match plant {
                Plant::SingleIntegrator(_) => 0.0,
                Plant::DiffDrive(_) => f64::from(plan.control.y),
            },
            updated: true,
            feasible: plan.status == Status::Feasible,
            plan: plan
                .positions
                .iter()
                .map(|p| [f64::from(p.x), f64::from(p.y)])
                .collect(),
            objective: f64::from(plan.max_risk),
            considered,
            held_forecasts,
        })
    }
}

/// The robot's pose in `f32`, as the core takes it.
fn pose(input: &PlannerInput<'_>) -> Pose {
    Pose {
        position: v2(input.robot),
        heading: input.heading as f32,
    }
}

/// Which robot DRCC-MPC drives.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Robot {
    /// The paper's holonomic single integrator, `|u| ≤ 2 m/s`.
    #[default]
    SingleIntegrator,
    /// A differential-drive base ([`DiffDrive::default`]: `v ∈ [−0.35, 2] m/s`,
    /// `|ω| ≤ 1.9 rad/s`, `α_max = 3.5 rad/s²`).
    DiffDrive,
}

impl Robot {
    /// The name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Self::SingleIntegrator => "single-integrator",
            Self::DiffDrive => "diff-drive",
        }
    }
}

/// How DRCC-MPC's motion is shaped (issue 20): the robot, its acceleration limit and which
/// plan of the CEM is applied. [`Default`] is the smooth controller; [`ControlOptions::PAPER`]
/// is the paper's controller as this project ran it before (`--paper-cem`), bit for bit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControlOptions {
    /// The robot.
    pub robot: Robot,
    /// Acceleration limit `a_max` (m/s²; the linear one for the differential drive), `None`
    /// for none.
    pub accel_max: Option<f64>,
    /// Which plan is applied.
    pub choice: PlanChoice,
    /// Time correlation `β` of the CEM's sampling noise
    /// ([`drcc_core::cem::CemConfig::noise_correlation`]).
    pub noise_correlation: f64,
}

impl Default for ControlOptions {
    /// The core's smooth default ([`ControllerConfig::default`]): the single integrator with
    /// `a_max = 2 m/s²`, the CEM mean applied, noise correlation 0.9.
    fn default() -> Self {
        let core = ControllerConfig::default();
        Self {
            robot: Robot::SingleIntegrator,
            accel_max: core
                .plant
                .single_integrator()
                .and_then(|p| p.accel_max)
                .map(f64::from),
            choice: core.cem.choice,
            noise_correlation: f64::from(core.cem.noise_correlation),
        }
    }
}

impl ControlOptions {
    /// The paper's controller: no acceleration limit, the best sample applied.
    pub const PAPER: Self = Self {
        robot: Robot::SingleIntegrator,
        accel_max: None,
        choice: PlanChoice::BestSample,
        noise_correlation: 0.0,
    };

    /// What the method label adds for these options: nothing for the default, `/paper-cem`
    /// for [`Self::PAPER`], else the settings that differ from the default.
    ///
    /// Settings are compared as the core receives them (`f32`), so `--noise-correlation 0.9`
    /// is the default.
    pub fn label_suffix(&self) -> String {
        let core = |c: &Self| (c.robot, c.plant(), c.choice, c.noise_correlation as f32);
        if core(self) == core(&Self::default()) {
            return String::new();
        }
        if core(self) == core(&Self::PAPER) {
            return "/paper-cem".into();
        }
        let d = Self::default();
        let mut s = String::new();
        if self.robot != d.robot {
            s.push_str(&format!("/{}", self.robot.name()));
        }
        if self.accel_max.map(|a| a as f32) != d.accel_max.map(|a| a as f32) {
            match self.accel_max {
                Some(a) => s.push_str(&format!("/a_max={a}")),
                None => s.push_str("/a_max=none"),
            }
        }
        if self.choice != d.choice {
            s.push_str(&format!("/{}", choice_name(self.choice)));
        }
        if self.noise_correlation as f32 != d.noise_correlation as f32 {
            s.push_str(&format!("/β={}", self.noise_correlation));
        }
        s
    }

    /// The options as the JSON `meta` records them.
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "robot": self.robot.name(),
            "accel_max": self.accel_max,
            "plan_choice": choice_name(self.choice),
            "noise_correlation": self.noise_correlation,
        })
    }

    /// The core's plant for these options.
    pub fn plant(&self) -> Plant {
        let a = self.accel_max.map(|a| a as f32);
        match self.robot {
            Robot::SingleIntegrator => Plant::SingleIntegrator(SingleIntegrator {
                accel_max: a,
                ..SingleIntegrator::PAPER
            }),
            Robot::DiffDrive => Plant::DiffDrive(DiffDrive {
                accel_max: a,
                ..DiffDrive::default()
            }),
        }
    }
}

/// Name of a plan choice as used on the command line.
pub fn choice_name(c: PlanChoice) -> &'static str {
    match c {
        PlanChoice::BestSample => "best-sample",
        PlanChoice::Mean => "mean",
        PlanChoice::EliteMean => "elite-mean",
    }
}

/// The controller configuration of the evaluation: the paper's cost, risk and CEM settings
/// with the chosen risk settings, and the robot and plan choice of `control`.
/// `controller_config(.., &ControlOptions::PAPER)` is [`ControllerConfig::PAPER`] with the risk
/// settings.
pub fn controller_config(
    model: RiskModel,
    allocation: RiskAllocation,
    epsilon: f64,
    control: &ControlOptions,
) -> ControllerConfig {
    let mut cfg = ControllerConfig::PAPER;
    cfg.risk.model = model;
    cfg.risk.allocation = allocation;
    cfg.risk.epsilon = epsilon as f32;
    cfg.plant = control.plant();
    cfg.cem.choice = control.choice;
    cfg.cem.noise_correlation = control.noise_correlation as f32;
    cfg
}

/// `cfg` for a robot of another size and speed: collision radius `r_c` (robot plus
/// pedestrian radius) and largest speed `max_speed` (the single integrator's bound, the
/// differential drive's `v_max`), everything else kept.
pub fn with_robot(mut cfg: ControllerConfig, r_c: f64, max_speed: f64) -> ControllerConfig {
    use drcc_core::dynamics::InputBound;
    cfg.risk.collision_radius = r_c as f32;
    let v = max_speed as f32;
    match &mut cfg.plant {
        Plant::SingleIntegrator(si) => {
            si.bound = match si.bound {
                InputBound::Norm(_) => InputBound::Norm(v),
                InputBound::Box(_) => InputBound::Box(v),
            }
        }
        Plant::DiffDrive(dd) => dd.v_max = v,
    }
    cfg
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

/// Name of a risk allocation.
pub fn allocation_name(a: RiskAllocation) -> &'static str {
    match a {
        RiskAllocation::PerStep => "per-step",
        RiskAllocation::Joint => "joint",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `--paper-cem` is the core's paper configuration with the run's risk settings, the
    /// default is the smooth one, and the label says which.
    #[test]
    fn control_options_map_onto_the_core() {
        let paper = controller_config(
            RiskModel::Tight,
            RiskAllocation::Joint,
            0.1,
            &ControlOptions::PAPER,
        );
        let mut want = ControllerConfig::PAPER;
        want.risk.model = RiskModel::Tight;
        want.risk.allocation = RiskAllocation::Joint;
        want.risk.epsilon = 0.1;
        assert_eq!(paper, want);
        let smooth = controller_config(
            RiskModel::Paper,
            RiskAllocation::PerStep,
            0.05,
            &ControlOptions::default(),
        );
        assert_eq!(smooth, ControllerConfig::default());
        assert_eq!(ControlOptions::default().label_suffix(), "");
        assert_eq!(ControlOptions::PAPER.label_suffix(), "/paper-cem");
        let dd = ControlOptions {
            robot: Robot::DiffDrive,
            accel_max: Some(4.0),
            ..ControlOptions::default()
        };
        assert_eq!(dd.label_suffix(), "/diff-drive/a_max=4");
        assert!(matches!(
            controller_config(RiskModel::Paper, RiskAllocation::PerStep, 0.05, &dd).plant,
            Plant::DiffDrive(DiffDrive {
                accel_max: Some(4.0),
                ..
            })
        ));
    }
}
