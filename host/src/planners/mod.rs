//! The comparison table's baselines (DESIGN §6, reference §8), each a [`Planner`] behind the
//! closed loop of [`crate::sim::run_method`]: same plant (single integrator, `Δt = 0.1 s`,
//! `|u| ≤ 2 m/s`), same replayed crowd, same forecasts (the raw samples, not only their
//! moments), same metrics and timing as DRCC-MPC.
//!
//! - [`exhaustive`]: exhaustive search over 9 velocity primitives in 0.4 s segments with the
//!   expected exponential collision cost (the paper's "Exhaustive", reference §8.2).
//! - [`bic`]: buffered input cells: an LQ tracker projected onto the robot's buffered Voronoi
//!   cell (reference §8.1). It uses the pedestrians' current positions only.
//! - [`entropic`]: a sampling MPC over 17 nominal control blocks scored by the entropic risk of
//!   the sampled costs, in the spirit of RSSAC (reference §8.3) but without its sequential
//!   action control (SAC) perturbation step.
//!
//! The baselines share the reference's cost model ([`CostParams`], `params_cost.jl`) and its
//! target trajectory ([`TargetTrajectory`], `utils.jl` `get_nominal_trajectory`): the cost of
//! a control sequence `u_0 … u_{K−1}` from `p_0`, for forecast sample `m`, is
//! ```text
//! J_m = Δt Σ_{k=0}^{K−1} [ ½ c_u |u_k|² + ½ c_p |p_k − r(t_k)|² + Σ_i α e^{−|p_k − a_i^m(t_k)|²/(2λ)} ]
//!       + β_pos ½ c_p |p_K − r(t_K)|² + β_col Σ_i α e^{−|p_K − a_i^m(t_K)|²/(2λ)}
//! ```
//! (`forward_backward_simulation.jl` `integrate_costs`), with `r` the target trajectory and
//! `a_i^m` sample `m` of pedestrian `i`'s forecast. The reference integrates on a 0.02 s grid;
//! these baselines integrate on the plant's 0.1 s control grid (the plant they run on).

pub mod bic;
pub mod entropic;
pub mod exhaustive;

use crate::replay::Interpolation;

pub use bic::{Bic, BicConfig, BicPlant};
pub use entropic::{Entropic, EntropicConfig};
pub use exhaustive::{Exhaustive, ExhaustiveConfig};

/// One pedestrian as a planner sees it at a control step: where it is now and the forecast in
/// use.
#[derive(Clone, Copy, Debug)]
pub struct PedestrianForecast<'a> {
    /// Pedestrian id.
    pub id: u32,
    /// Position now (m).
    pub position: [f64; 2],
    /// Position observed when the forecast was made (the forecast's node 0).
    pub origin: [f64; 2],
    /// Time (s) the forecast was made.
    pub made_at: f64,
    /// `samples[m][h]`: sample `m`'s position at `made_at + (h+1)·Δt_pred`. Empty for planners
    /// that do not use forecasts ([`Planner::uses_forecasts`]).
    pub samples: &'a [Vec<[f64; 2]>],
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
    /// The velocity applied for the next `dt` (m/s), `|u| ≤ u_max`.
    pub control: [f64; 2],
    /// Whether this step ran the optimization (a control update, timed by the closed loop);
    /// `false` where a committed schedule was only read out.
    pub updated: bool,
    /// `false` where the planner had to fall back (BIC: empty or unreachable cell).
    pub feasible: bool,
    /// Planned robot positions after this step (for plots).
    pub plan: Vec<[f64; 2]>,
    /// The chosen plan's objective (risk value, cost), for plots and diagnostics.
    pub objective: f64,
}

/// A controller behind the closed loop's interface. One planner serves one run (it may keep a
/// control schedule and a target trajectory between steps).
pub trait Planner {
    /// Whether the closed loop must forecast the pedestrians for it (BIC does not).
    fn uses_forecasts(&self) -> bool {
        true
    }
    /// The control for this step.
    fn step(&mut self, input: &PlannerInput<'_>) -> Result<PlannerStep, String>;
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
}

impl Method {
    /// Parses `drcc`, `exhaustive`, `exhaustive-free` (no latency, 4 free segments), `bic`,
    /// `bic-lqstep` (the cell holds for a 0.4 s LQ step), `bic-reference` (the reference's
    /// acceleration/velocity mix), `entropic`, `entropic-free` (no latency).
    pub fn parse(s: &str) -> Result<Self, String> {
        Ok(match s {
            "drcc" => Self::Drcc,
            "exhaustive" => Self::Exhaustive(ExhaustiveConfig::default()),
            "exhaustive-free" => Self::Exhaustive(ExhaustiveConfig {
                latency: false,
                ..ExhaustiveConfig::default()
            }),
            "bic" => Self::Bic(BicConfig::default()),
            "bic-lqstep" => Self::Bic(BicConfig {
                cell_dt: Some(0.4),
                ..BicConfig::default()
            }),
            "bic-reference" => Self::Bic(BicConfig {
                plant: BicPlant::ReferenceAcceleration,
                ..BicConfig::default()
            }),
            "entropic" => Self::Entropic(EntropicConfig::default()),
            "entropic-free" => Self::Entropic(EntropicConfig {
                latency: false,
                ..EntropicConfig::default()
            }),
            _ => {
                return Err(format!(
                    "unknown method {s:?} (drcc, exhaustive, exhaustive-free, bic, bic-lqstep, bic-reference, entropic, entropic-free)"
                ));
            }
        })
    }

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
        }
    }

    /// Whether the method uses the forecaster (every one but BIC).
    pub fn uses_forecasts(&self) -> bool {
        !matches!(self, Self::Bic(_))
    }

    /// Whether the method uses `ε` (only DRCC-MPC does; its risk model may still ignore it).
    pub fn uses_epsilon(&self) -> bool {
        matches!(self, Self::Drcc)
    }

    /// The planner for one run from `start` to `goal`, `None` for DRCC-MPC (the core's
    /// controller, run by the closed loop itself).
    pub fn planner(&self, start: [f64; 2], goal: [f64; 2]) -> Option<Box<dyn Planner>> {
        match self {
            Self::Drcc => None,
            Self::Exhaustive(c) => Some(Box::new(Exhaustive::new(c.clone(), start, goal))),
            Self::Bic(c) => Some(Box::new(Bic::new(c.clone(), start, goal))),
            Self::Entropic(c) => Some(Box::new(Entropic::new(c.clone(), start, goal))),
        }
    }
}

/// The reference baselines' cost weights (`scripts/default_params/params_cost.jl`); the
/// matrices there are multiples of the identity, `Cep = c_p I`, `Cu = c_u I`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CostParams {
    /// Position weight `c_p` (0.5): stage cost `½ c_p |p − r|²`.
    pub position: f64,
    /// Control weight `c_u` (0.2): stage cost `½ c_u |u|²`.
    pub control: f64,
    /// Terminal position factor `β_pos` (0.1).
    pub terminal_position: f64,
    /// Collision magnitude `α_col` (100).
    pub collision: f64,
    /// Terminal collision factor `β_col` (0.1).
    pub terminal_collision: f64,
    /// Collision bandwidth `λ_col` (0.2 m²).
    pub bandwidth: f64,
}

impl Default for CostParams {
    fn default() -> Self {
        Self {
            position: 0.5,
            control: 0.2,
            terminal_position: 0.1,
            collision: 100.0,
            terminal_collision: 0.1,
            bandwidth: 0.2,
        }
    }
}

/// Commits a velocity schedule (one entry per control step) for one step: returns the control
/// applied now (its first entry; zero when empty) and the positions the schedule leads to from
/// `robot` (`p ← p + v·Δt` per entry), and shifts the schedule by one step, appending a zero
/// control (the reference's `pop` + `push [0, 0]`).
pub fn commit_schedule(
    schedule: &mut Vec<[f64; 2]>,
    robot: [f64; 2],
    dt: f64,
) -> ([f64; 2], Vec<[f64; 2]>) {
    let u = schedule.first().copied().unwrap_or([0.0, 0.0]);
    let mut plan = Vec::with_capacity(schedule.len());
    let mut p = robot;
    for v in schedule.iter() {
        p = [p[0] + v[0] * dt, p[1] + v[1] * dt];
        plan.push(p);
    }
    if !schedule.is_empty() {
        schedule.remove(0);
        schedule.push([0.0, 0.0]);
    }
    (u, plan)
}

/// Squared distances beyond which the collision cost is skipped: `α e^{−d²/(2λ)}` with
/// `d² > 2λ·50` is below `α·2·10⁻²²`.
const COLLISION_CUTOFF: f64 = 50.0;

impl CostParams {
    /// Collision cost `α e^{−|p − a|²/(2λ)}` (`cost.jl` `instant_collision_cost`).
    pub fn collision_cost(&self, p: [f64; 2], a: [f64; 2]) -> f64 {
        let d2 = dist2(p, a);
        let x = d2 / (2.0 * self.bandwidth);
        if x > COLLISION_CUTOFF {
            0.0
        } else {
            self.collision * (-x).exp()
        }
    }

    /// Stage cost without the collision term: `½ c_u |u|² + ½ c_p |p − r|²`.
    pub fn tracking_cost(&self, p: [f64; 2], r: [f64; 2], u: [f64; 2]) -> f64 {
        0.5 * self.control * (u[0] * u[0] + u[1] * u[1]) + 0.5 * self.position * dist2(p, r)
    }

    /// Terminal position cost `β_pos ½ c_p |p − r|²`.
    pub fn terminal_tracking_cost(&self, p: [f64; 2], r: [f64; 2]) -> f64 {
        self.terminal_position * 0.5 * self.position * dist2(p, r)
    }
}

/// The reference's target trajectory (`utils.jl` `get_nominal_trajectory`): the straight line
/// from `from` (at time `t0`) to the goal at `speed`, then held at the goal:
/// `r(t) = from + (goal − from)·clamp((t − t0)/T, 0, 1)`, `T = |goal − from|/speed`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TargetTrajectory {
    /// Start of the line.
    pub from: [f64; 2],
    /// Time at `from` (s).
    pub t0: f64,
    /// The goal.
    pub goal: [f64; 2],
    /// Travel time `T` (s).
    pub duration: f64,
}

impl TargetTrajectory {
    /// The line from `from` at `t0` to `goal` at `speed` (m/s, > 0).
    pub fn new(from: [f64; 2], t0: f64, goal: [f64; 2], speed: f64) -> Self {
        Self {
            from,
            t0,
            goal,
            duration: dist2(from, goal).sqrt() / speed.max(1e-9),
        }
    }

    /// `r(t)`.
    pub fn at(&self, t: f64) -> [f64; 2] {
        let w = if self.duration > 0.0 {
            ((t - self.t0) / self.duration).clamp(0.0, 1.0)
        } else {
            1.0
        };
        [
            self.from[0] + w * (self.goal[0] - self.from[0]),
            self.from[1] + w * (self.goal[1] - self.from[1]),
        ]
    }

    /// The reference's re-planning rule (`evaluation.jl`): when the robot at `p` is more than
    /// `max_deviation` from `r(t)`, the line restarts from `p` at `t`. Returns whether it did.
    pub fn replan_if_deviated(
        &mut self,
        p: [f64; 2],
        t: f64,
        max_deviation: f64,
        speed: f64,
    ) -> bool {
        if dist2(p, self.at(t)) > max_deviation * max_deviation {
            *self = Self::new(p, t, self.goal, speed);
            true
        } else {
            false
        }
    }
}

/// The entropic risk of sampled costs `J_1 … J_N` (`forward_backward_simulation.jl`
/// `integrate_costs`): `ρ_σ(J) = (1/σ)·log((1/N) Σ_i e^{σ J_i})` for `σ ≠ 0`, the mean for
/// `σ = 0`. Evaluated as `J* + (1/σ)·log((1/N) Σ_i e^{σ(J_i − J*)})` with `J* = max J` (`σ > 0`)
/// or `min J` (`σ < 0`), which cannot overflow. `ρ_σ` increases with `σ` from the minimum
/// (`σ → −∞`) through the mean (`σ → 0`) to the maximum (`σ → ∞`). NaN for no costs.
pub fn entropic_risk(costs: &[f64], sigma: f64) -> f64 {
    if costs.is_empty() {
        return f64::NAN;
    }
    let n = costs.len() as f64;
    if sigma == 0.0 {
        return costs.iter().sum::<f64>() / n;
    }
    let pivot = if sigma > 0.0 {
        costs.iter().copied().fold(f64::NEG_INFINITY, f64::max)
    } else {
        costs.iter().copied().fold(f64::INFINITY, f64::min)
    };
    let s: f64 = costs.iter().map(|j| (sigma * (j - pivot)).exp()).sum();
    pivot + (s / n).ln() / sigma
}

/// `|a − b|²`.
pub fn dist2(a: [f64; 2], b: [f64; 2]) -> f64 {
    let (x, y) = (a[0] - b[0], a[1] - b[1]);
    x * x + y * y
}

/// `u` scaled down to norm `u_max` if longer (radial saturation).
pub fn saturate(u: [f64; 2], u_max: f64) -> [f64; 2] {
    let n = (u[0] * u[0] + u[1] * u[1]).sqrt();
    if n > u_max && n > 0.0 {
        [u[0] * u_max / n, u[1] * u_max / n]
    } else {
        u
    }
}

/// Every pedestrian sample's position at the `steps + 1` grid times `t + k·dt`,
/// `k = 0 … steps`: `out[i][m][k]`. Pedestrians without samples get one "sample", their
/// forecast origin held (a static obstacle).
pub fn sample_grid(input: &PlannerInput<'_>, steps: usize) -> Vec<Vec<Vec<[f64; 2]>>> {
    input
        .pedestrians
        .iter()
        .map(|ped| {
            let age = input.time - ped.made_at;
            (0..ped.sample_count())
                .map(|m| {
                    (0..=steps)
                        .map(|k| {
                            ped.position_at(
                                m,
                                age + k as f64 * input.dt,
                                input.dt_pred,
                                input.interpolation,
                            )
                        })
                        .collect()
                })
                .collect()
        })
        .collect()
}

/// The control steps in one `duration` (both in seconds), at least 1.
pub fn steps_in(duration: f64, dt: f64) -> usize {
    ((duration / dt).round() as usize).max(1)
}
