//! [`DrccConfig`], the C mirror of the core's [`ControllerConfig`], and its conversions.
//!
//! Every field of the core's configuration has a field here; enumerations are `uint32_t` codes
//! (any bit pattern a C caller writes is a valid `DrccConfig`, and an unknown code is reported as
//! the core's `InputError::InvalidConfig` naming the field). The conversion from the core is
//! exact and the conversion back gives the same `ControllerConfig` (tests/api.rs).

use drcc_core::cem::{CemConfig, PlanChoice};
use drcc_core::cost::CostWeights;
use drcc_core::dynamics::{DiffDrive, InputBound, Plant, SingleIntegrator};
use drcc_core::{ControllerConfig, InputError, RiskAllocation, RiskConfig, RiskModel};

/// `DrccConfig::plant`: the holonomic single integrator (the paper's robot).
pub const DRCC_PLANT_SINGLE_INTEGRATOR: u32 = 0;
/// `DrccConfig::plant`: the differential-drive (unicycle) base; inputs are `(v, ω)`.
pub const DRCC_PLANT_DIFF_DRIVE: u32 = 1;
/// `DrccConfig::input_bound`: Euclidean norm bound `|u| ≤ u_max` (the paper's).
pub const DRCC_BOUND_NORM: u32 = 0;
/// `DrccConfig::input_bound`: per-axis box bound `|u_x|, |u_y| ≤ u_max`.
pub const DRCC_BOUND_BOX: u32 = 1;
/// `DrccConfig::risk_model`: the paper's DR-CVaR bound with the correct ellipsoid.
pub const DRCC_RISK_PAPER: u32 = 0;
/// `DrccConfig::risk_model`: Cantelli's tight half-plane bound.
pub const DRCC_RISK_TIGHT: u32 = 1;
/// `DrccConfig::risk_model`: the exact distributionally robust bound for the collision disk.
pub const DRCC_RISK_EXACT: u32 = 2;
/// `DrccConfig::risk_model`: baseline, not robust: the Gaussian chance constraint.
pub const DRCC_RISK_GAUSSIAN: u32 = 3;
/// `DrccConfig::risk_model`: baseline, not robust: the forecast means only.
pub const DRCC_RISK_MEAN_ONLY: u32 = 4;
/// `DrccConfig::risk_model`: the reference code's ellipse (not safe for correlated Σ).
pub const DRCC_RISK_REFERENCE_COMPAT: u32 = 5;
/// `DrccConfig::risk_allocation`: each (pedestrian, step) pair has `P(collision) ≤ ε`.
pub const DRCC_ALLOCATION_PER_STEP: u32 = 0;
/// `DrccConfig::risk_allocation`: Bonferroni, `ε/(P·K)` per pair (`ε` over the whole plan).
pub const DRCC_ALLOCATION_JOINT: u32 = 1;
/// `DrccConfig::cem_choice`: the lowest-cost feasible candidate (the paper's Algorithm 1).
pub const DRCC_CHOICE_BEST_SAMPLE: u32 = 0;
/// `DrccConfig::cem_choice`: the sampling distribution's final mean, when feasible.
pub const DRCC_CHOICE_MEAN: u32 = 1;
/// `DrccConfig::cem_choice`: the last iteration's elite mean, when feasible.
pub const DRCC_CHOICE_ELITE_MEAN: u32 = 2;

/// Everything that configures a controller: the C mirror of the core's `ControllerConfig`.
///
/// Fill it with `drcc_config_default` (the smooth controller) or `drcc_config_paper` (the
/// paper's), then change fields. Flags are `0` or `1`; codes are the `DRCC_PLANT_*`,
/// `DRCC_BOUND_*`, `DRCC_RISK_*`, `DRCC_ALLOCATION_*` and `DRCC_CHOICE_*` constants. Every
/// field is validated when the configuration is used (the core's `ControllerConfig::validate`).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DrccConfig {
    /// `DRCC_PLANT_SINGLE_INTEGRATOR` or `DRCC_PLANT_DIFF_DRIVE`.
    pub plant: u32,
    /// Time step `Δt` (s) of the plant (paper: 0.1 s).
    pub dt: f32,
    /// Single integrator: `DRCC_BOUND_NORM` or `DRCC_BOUND_BOX`.
    pub input_bound: u32,
    /// Single integrator: input bound `u_max` (m/s; paper: 2).
    pub u_max: f32,
    /// `1`: the linear acceleration limit `accel_max` applies (both plants); `0`: unlimited.
    pub has_accel_max: u32,
    /// Linear acceleration limit `a_max` (m/s²; default 2), used when `has_accel_max` is `1`.
    pub accel_max: f32,
    /// Differential drive: largest forward speed `v_max > 0` (m/s).
    pub v_max: f32,
    /// Differential drive: smallest speed `v_min ≤ 0` (m/s).
    pub v_min: f32,
    /// Differential drive: largest turn rate `ω_max > 0` (rad/s).
    pub omega_max: f32,
    /// Differential drive: `1`: the angular acceleration limit `alpha_max` applies.
    pub has_alpha_max: u32,
    /// Differential drive: angular acceleration limit `α_max` (rad/s²).
    pub alpha_max: f32,
    /// Cost: position weight `q` (paper: 0.5).
    pub cost_position: f32,
    /// Cost: terminal position weight `q_K` (paper: 0.5).
    pub cost_terminal: f32,
    /// Cost: input weight `r` (paper: 0.05).
    pub cost_input: f32,
    /// Cost: discount `γ ∈ (0, 1]` (paper: 0.99).
    pub cost_discount: f32,
    /// Risk: one of the `DRCC_RISK_*` models (paper: `DRCC_RISK_PAPER`).
    pub risk_model: u32,
    /// Risk: `DRCC_ALLOCATION_PER_STEP` (paper) or `DRCC_ALLOCATION_JOINT`.
    pub risk_allocation: u32,
    /// Risk level `ε ∈ (0, 1)` (paper: 0.05).
    pub epsilon: f32,
    /// Collision radius `r_c` (m), centre to centre (paper: 0.4).
    pub collision_radius: f32,
    /// CEM iterations per step (paper: 5; at most 1000).
    pub cem_iterations: u32,
    /// CEM mean smoothing `α ∈ [0, 1)` (0.8).
    pub cem_smoothing: f32,
    /// CEM floor of the sampling standard deviation (m/s; 0.05).
    pub cem_std_min: f32,
    /// `1`: warm start from the previous plan shifted by one step; `0`: start from zero.
    pub cem_warm_start: u32,
    /// Which plan a step returns: one of the `DRCC_CHOICE_*` codes.
    pub cem_choice: u32,
    /// Time correlation `β ∈ [0, 1)` of the sampling noise (default 0.9, paper 0).
    pub cem_noise_correlation: f32,
}

/// `Some(v)` if `flag` is 1, `None` if 0, an error naming `field` otherwise.
fn optional(flag: u32, v: f32, field: &'static str) -> Result<Option<f32>, InputError> {
    match flag {
        0 => Ok(None),
        1 => Ok(Some(v)),
        _ => Err(InputError::InvalidConfig { field }),
    }
}

impl DrccConfig {
    /// The C mirror of `c`. Fields of the plant that `c` does not use are filled from the other
    /// plant's default ([`SingleIntegrator::default`], [`DiffDrive::default`]).
    pub fn from_core(c: &ControllerConfig) -> Self {
        let si_default = SingleIntegrator::default();
        let dd_default = DiffDrive::default();
        let (plant, si, dd) = match c.plant {
            Plant::SingleIntegrator(p) => (DRCC_PLANT_SINGLE_INTEGRATOR, p, dd_default),
            Plant::DiffDrive(p) => (DRCC_PLANT_DIFF_DRIVE, si_default, p),
        };
        let (dt, accel) = match c.plant {
            Plant::SingleIntegrator(p) => (p.dt, p.accel_max),
            Plant::DiffDrive(p) => (p.dt, p.accel_max),
        };
        let (input_bound, u_max) = match si.bound {
            InputBound::Norm(m) => (DRCC_BOUND_NORM, m),
            InputBound::Box(m) => (DRCC_BOUND_BOX, m),
        };
        Self {
            plant,
            dt,
            input_bound,
            u_max,
            has_accel_max: u32::from(accel.is_some()),
            accel_max: accel.unwrap_or(2.0),
            v_max: dd.v_max,
            v_min: dd.v_min,
            omega_max: dd.omega_max,
            has_alpha_max: u32::from(dd.alpha_max.is_some()),
            alpha_max: dd.alpha_max.unwrap_or(3.5),
            cost_position: c.cost.position,
            cost_terminal: c.cost.terminal,
            cost_input: c.cost.input,
            cost_discount: c.cost.discount,
            risk_model: match c.risk.model {
                RiskModel::Paper => DRCC_RISK_PAPER,
                RiskModel::Tight => DRCC_RISK_TIGHT,
                RiskModel::Exact => DRCC_RISK_EXACT,
                RiskModel::Gaussian => DRCC_RISK_GAUSSIAN,
                RiskModel::MeanOnly => DRCC_RISK_MEAN_ONLY,
                RiskModel::ReferenceCompat => DRCC_RISK_REFERENCE_COMPAT,
            },
            risk_allocation: match c.risk.allocation {
                RiskAllocation::PerStep => DRCC_ALLOCATION_PER_STEP,
                RiskAllocation::Joint => DRCC_ALLOCATION_JOINT,
            },
            epsilon: c.risk.epsilon,
            collision_radius: c.risk.collision_radius,
            cem_iterations: u32::try_from(c.cem.iterations).unwrap_or(u32::MAX),
            cem_smoothing: c.cem.smoothing,
            cem_std_min: c.cem.std_min,
            cem_warm_start: u32::from(c.cem.warm_start),
            cem_choice: match c.cem.choice {
                PlanChoice::BestSample => DRCC_CHOICE_BEST_SAMPLE,
                PlanChoice::Mean => DRCC_CHOICE_MEAN,
                PlanChoice::EliteMean => DRCC_CHOICE_ELITE_MEAN,
            },
            cem_noise_correlation: c.cem.noise_correlation,
        }
    }

    /// The core's configuration, validated with [`ControllerConfig::validate`]. An unknown code
    /// or flag is `InvalidConfig` naming the field (`plant`, `plant.bound`, `plant.accel_max`,
    /// `plant.alpha_max`, `risk.model`, `risk.allocation`, `cem.warm_start`, `cem.choice`).
    pub fn to_core(&self) -> Result<ControllerConfig, InputError> {
        let bad = |field| Err(InputError::InvalidConfig { field });
        let accel_max = optional(self.has_accel_max, self.accel_max, "plant.accel_max")?;
        let plant = match self.plant {
            DRCC_PLANT_SINGLE_INTEGRATOR => Plant::SingleIntegrator(SingleIntegrator {
                dt: self.dt,
                bound: match self.input_bound {
                    DRCC_BOUND_NORM => InputBound::Norm(self.u_max),
                    DRCC_BOUND_BOX => InputBound::Box(self.u_max),
                    _ => return bad("plant.bound"),
                },
                accel_max,
            }),
            DRCC_PLANT_DIFF_DRIVE => Plant::DiffDrive(DiffDrive {
                dt: self.dt,
                v_max: self.v_max,
                v_min: self.v_min,
                omega_max: self.omega_max,
                accel_max,
                alpha_max: optional(self.has_alpha_max, self.alpha_max, "plant.alpha_max")?,
            }),
            _ => return bad("plant"),
        };
        let model = match self.risk_model {
            DRCC_RISK_PAPER => RiskModel::Paper,
            DRCC_RISK_TIGHT => RiskModel::Tight,
            DRCC_RISK_EXACT => RiskModel::Exact,
            DRCC_RISK_GAUSSIAN => RiskModel::Gaussian,
            DRCC_RISK_MEAN_ONLY => RiskModel::MeanOnly,
            DRCC_RISK_REFERENCE_COMPAT => RiskModel::ReferenceCompat,
            _ => return bad("risk.model"),
        };
        let allocation = match self.risk_allocation {
            DRCC_ALLOCATION_PER_STEP => RiskAllocation::PerStep,
            DRCC_ALLOCATION_JOINT => RiskAllocation::Joint,
            _ => return bad("risk.allocation"),
        };
        let warm_start = match self.cem_warm_start {
            0 => false,
            1 => true,
            _ => return bad("cem.warm_start"),
        };
        let choice = match self.cem_choice {
            DRCC_CHOICE_BEST_SAMPLE => PlanChoice::BestSample,
            DRCC_CHOICE_MEAN => PlanChoice::Mean,
            DRCC_CHOICE_ELITE_MEAN => PlanChoice::EliteMean,
            _ => return bad("cem.choice"),
        };
        let config = ControllerConfig {
            plant,
            cost: CostWeights {
                position: self.cost_position,
                terminal: self.cost_terminal,
                input: self.cost_input,
                discount: self.cost_discount,
            },
            risk: RiskConfig {
                model,
                allocation,
                epsilon: self.epsilon,
                collision_radius: self.collision_radius,
            },
            cem: CemConfig {
                iterations: self.cem_iterations as usize,
                smoothing: self.cem_smoothing,
                std_min: self.cem_std_min,
                warm_start,
                choice,
                noise_correlation: self.cem_noise_correlation,
            },
        };
        config.validate()?;
        Ok(config)
    }
}
