//! The reference baselines' shared cost model (`params_cost.jl`, `cost.jl`,
//! `forward_backward_simulation.jl`) and helpers: the cost weights, the target trajectory and
//! its re-planning rule, the entropic risk, the committed schedule, the forecast samples on the
//! control grid. The formula of `J_m` is in the [`crate::planners`] module docs.

use super::PlannerInput;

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

    /// Gradient of [`CostParams::collision_cost`] with respect to the robot position `p`:
    /// `∇_p α e^{−|p − a|²/(2λ)} = (α/λ) e^{−|p − a|²/(2λ)} (a − p)` (`cost.jl`
    /// `instant_collision_cost_gradient`), zero beyond the same cut-off.
    pub fn collision_gradient(&self, p: [f64; 2], a: [f64; 2]) -> [f64; 2] {
        let d2 = dist2(p, a);
        let x = d2 / (2.0 * self.bandwidth);
        if x > COLLISION_CUTOFF {
            [0.0, 0.0]
        } else {
            let g = self.collision * (-x).exp() / self.bandwidth;
            [g * (a[0] - p[0]), g * (a[1] - p[1])]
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

/// Every pedestrian sample's position at the `steps + 1` grid times `t + k·dt` of the control
/// step `dt` ([`sample_grid_at`] with `input.dt`).
pub fn sample_grid(input: &PlannerInput<'_>, steps: usize) -> Vec<Vec<Vec<[f64; 2]>>> {
    sample_grid_at(input, steps, input.dt)
}

/// Every pedestrian sample's position at the `steps + 1` grid times `t + k·dt`,
/// `k = 0 … steps`: `out[i][m][k]`. Pedestrians without samples get one "sample", their
/// forecast origin held (a static obstacle).
pub fn sample_grid_at(input: &PlannerInput<'_>, steps: usize, dt: f64) -> Vec<Vec<Vec<[f64; 2]>>> {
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
                                age + k as f64 * dt,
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

/// The block velocities of the entropic search and RSSAC, in the reference's order
/// (`params_control.jl` `u_nominal_cand` without its `[0, 0]`): speed-major, then heading,
/// `a·(cos θ_j, sin θ_j)`, `θ_j = j·360°/headings`.
pub fn block_velocities(magnitudes: &[f64], headings: usize) -> Vec<[f64; 2]> {
    let mut v = Vec::with_capacity(magnitudes.len() * headings);
    for &a in magnitudes {
        for j in 0..headings {
            let th = (j as f64) * std::f64::consts::TAU / headings as f64;
            v.push([a * th.cos(), a * th.sin()]);
        }
    }
    v
}

/// `magnitudes` scaled so that the fastest is `max_speed` (unchanged if all are 0): the block
/// speeds for a robot of another top speed ([`super::Method::for_robot`]).
pub fn scaled_to(magnitudes: &[f64], max_speed: f64) -> Vec<f64> {
    let top = magnitudes.iter().copied().fold(0.0, f64::max);
    let scale = if top > 0.0 { max_speed / top } else { 1.0 };
    magnitudes.iter().map(|m| m * scale).collect()
}

/// The control steps in one `duration` (both in seconds), at least 1.
pub fn steps_in(duration: f64, dt: f64) -> usize {
    ((duration / dt).round() as usize).max(1)
}
