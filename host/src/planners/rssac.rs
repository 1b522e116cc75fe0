//! RSSAC: risk-sensitive sequential action control (Nishimura, Ivanovic, Gaidon, Pavone,
//! Schwager, "Risk-Sensitive Sequential Action Control with Multi-Modal Human Trajectory
//! Forecasting for Safe Crowd-Robot Interaction", IROS 2020), as the DRCC-MPC reference runs
//! it: `src/rs_sac_controller.jl` `sac_control_update` and `src/forward_backward_simulation.jl`
//! of `labicon/DRCC-MPC` (from `StanfordMSL/RiskSensitiveSAC.jl`), with the parameters of
//! `d430a18:notebook/rssac_experiments.ipynb` cell 6 and `scripts/default_params/` (reference
//! §8.3).
//!
//! Every control step (0.1 s) one update, on an integration grid of `dtc = 0.02 s` over the
//! horizon `T = 4.8 s` (`N = 240` steps), from the committed schedule `u_0 … u_{N−1}`:
//!
//! 1. **Nominals** (`get_nominal_u_arrays`): the schedule itself, and 16 copies whose 0.4 s
//!    block starting `tcalc = 0.1 s` ahead is replaced by `a·(cos θ, sin θ)`, `a ∈ {1, 2} m/s`,
//!    `θ = 0°, 45°, …, 315°` (17 in all). Each is scored by the entropic risk of its sampled
//!    costs ([`super::entropic_risk`], `σ` = 0 or 1; the cost `J_m` of the [`super`] module
//!    docs, integrated on the `dtc` grid); the least risk is the best nominal.
//! 2. **Costates** of the best nominal, per forecast sample `m` (`simulate_backward`, backward
//!    Euler): `ρ_N = ∇φ(p_N)`, `ρ_j = ρ_{j+1} + dtc (∇l_j + Aᵀ ρ_{j+1})`, with
//!    `∇_p l_j = c_p (p_j − r_j) + Σ_i (α/λ) e^{−|p_j − a_i^m|²/(2λ)} (a_i^m − p_j)`.
//! 3. **Optimal action** (`get_control_coeffs`, `get_control_schedule`): with the sample
//!    weights `w_m = e^{σ J_m} / Σ_n e^{σ J_n}` (the gradient of `ρ_σ` with respect to `J_m`),
//!    `c_j = Hᵀ Σ_m w_m ρ_j^m`, `u*_j = −C_u⁻¹ c_j` clipped to `|u| ≤ 2 m/s`, scored by the
//!    first-order change of the risk `s_j = ½ u*ᵀ C_u u* + c_jᵀ (u* − u_nom) − ½ u_nomᵀ C_u u_nom`.
//! 4. **Application time** (`determine_control_time`): `τ* = t_j` of least `s_j` over
//!    `t_j ∈ [t + tcalc + max dtexec, t + T]`.
//! 5. **Duration** (`perturbation_candidates`, `get_perturbed_schedule`): for each
//!    `dte ∈ dtexec = {0, 0.001, 0.002, 0.004, 0.008, 0.016, 0.02, 0.04, 0.08} s`, the best
//!    nominal with `u*` over the `dte` seconds that end at `τ*` (shorter than `dtc`: one step,
//!    see [`CostateModel`]), re-scored; the least risk is kept only if it improves on the best
//!    nominal strictly (`improvement_threshold = 0`), else the best nominal.
//! 6. The result is the new schedule; the robot applies its first 0.1 s (the schedule's first
//!    entries, committed at the previous update: `tcalc` is the reference's computation delay),
//!    and a zero control (`u_nominal_base`) is appended at its end.
//!
//! The closed loop's plant steps 0.1 s; the control it applies is the mean of the schedule's
//! five 0.02 s entries, which for a single integrator reaches the same position at every 0.1 s
//! check as the 0.02 s schedule itself.
//!
//! **The costate model.** The plant is a single integrator (`ṗ = u`), for which `A = 0`,
//! `H = I`. The reference's `state_transition.jl` (restored in commit 359ad7e) uses the
//! double-integrator Jacobians `A = [0 I; 0 0]`, `H = [0; I]` with the state `(p, v)`, so its
//! `c_j` is the velocity part `ρ_v` of a costate that integrates `ρ_p` once more. The default
//! [`CostateModel::SingleIntegrator`] is the consistent model, and with it `c_j + C_u u_{j−1}`
//! is the gradient of the sampled risk with respect to the control of step `j − 1` (divided by
//! `dtc`); [`CostateModel::Reference`] is the reference's. The two also differ where the
//! reference is off by one step or drops the nominal:
//!
//! | | single integrator (default) | reference |
//! |---|---|---|
//! | `A`, `H` | `0`, `I` | `[0 I; 0 0]`, `[0; I]` |
//! | `u_nom` in `s_j` | `u_{j−1}`, the control the insertion replaces | `u_j`, the next step's |
//! | insertion of `dte < dtc` | `u_nom + (u* − u_nom)·dte/dtc` (`u*` for `dte`, the nominal after) | `u*·dte/dtc` |
//!
//! Deviations from the reference (both models): the forecast is the fresh one of this step
//! (the reference planned on the previous one, shifted, for the one update after each
//! measurement); our forecaster gives 10 steps of 0.4 s (4 s), so the last 0.8 s of the horizon
//! hold each sample's last position, and between the 0.4 s nodes a forecast is interpolated as
//! the run's `--interpolation` says (the reference holds each node for 0.4 s); the target
//! trajectory is the reference's line at 0.7 m/s, re-planned beyond 2 m of deviation, as for the
//! other baselines ([`super::TargetTrajectory`]).

use super::cost::{block_velocities, sample_grid_at};
use super::{
    CostParams, Planner, PlannerError, PlannerInput, PlannerStep, TargetTrajectory, dist2,
    entropic_risk, saturate, steps_in,
};

/// Which Jacobians the costates use (see the module docs' table).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CostateModel {
    /// The plant's own: `A = 0`, `H = I` (the default).
    SingleIntegrator,
    /// The reference's double-integrator `A = [0 I; 0 0]`, `H = [0; I]` on the single-integrator
    /// plant, with its `u_nom` index and its short-insertion rule.
    Reference,
}

/// Configuration of RSSAC (reference: `params_control.jl`, `params_cost.jl`,
/// `rssac_experiments.ipynb` cell 6).
#[derive(Clone, Debug, PartialEq)]
pub struct RssacConfig {
    /// Risk sensitivity `σ` (`σ_risk`, 1.0; the paper's table also runs 0).
    pub sigma: f64,
    /// Speeds of the nominal block candidates (m/s) ([1, 2]).
    pub magnitudes: Vec<f64>,
    /// Headings per speed, evenly spaced from 0° (8).
    pub headings: usize,
    /// Duration of a nominal block (s) (`dto` = 0.4).
    pub block: f64,
    /// Computation delay (s) (`tcalc` = 0.1): the first `tcalc` of the schedule is committed.
    pub tcalc: f64,
    /// Integration step of the cost and the costates (s) (`dtc` = 0.02).
    pub dtc: f64,
    /// Horizon (s) (12 prediction steps × 0.4 = 4.8).
    pub horizon: f64,
    /// Insertion durations (s) (`dtexec`); each is 0, shorter than `dtc` or a multiple of it.
    pub dtexec: Vec<f64>,
    /// Speed limit of the inserted action (m/s) (`eamax` = 2.0).
    pub u_max: f64,
    /// Least risk improvement that accepts an insertion (`improvement_threshold` = 0).
    pub improvement_threshold: f64,
    /// The costates' Jacobians.
    pub model: CostateModel,
    /// Cost weights (`params_cost.jl`).
    pub cost: CostParams,
    /// Target trajectory speed (m/s) (0.7, `params_data_trajectron.jl`).
    pub target_speed: f64,
    /// Deviation (m) from the target trajectory that re-plans it (2.0).
    pub max_deviation: f64,
}

impl Default for RssacConfig {
    fn default() -> Self {
        Self {
            sigma: 1.0,
            magnitudes: vec![1.0, 2.0],
            headings: 8,
            block: 0.4,
            tcalc: 0.1,
            dtc: 0.02,
            horizon: 4.8,
            dtexec: vec![0.0, 0.001, 0.002, 0.004, 0.008, 0.016, 0.02, 0.04, 0.08],
            u_max: 2.0,
            improvement_threshold: 0.0,
            model: CostateModel::SingleIntegrator,
            cost: CostParams::default(),
            target_speed: 0.7,
            max_deviation: 2.0,
        }
    }
}

impl RssacConfig {
    /// The 16 moving block candidates in the reference's order (speed-major, then heading); the
    /// reference's first candidate, `[0, 0]`, stands for the unchanged schedule.
    pub fn candidates(&self) -> Vec<[f64; 2]> {
        block_velocities(&self.magnitudes, self.headings)
    }

    /// The reference's assertions (`ControlParameter`, `sac_control_update`): every candidate
    /// within `u_max`, `dtexec` values 0, below `dtc` or multiples of it, and a horizon that
    /// leaves an application time after `tcalc + max dtexec`.
    pub fn check(&self) -> Result<(), String> {
        let pos = |v: f64| v.is_finite() && v > 0.0;
        if !(pos(self.dtc) && pos(self.block) && pos(self.horizon) && pos(self.u_max)) {
            return Err(format!(
                "RSSAC: dtc {}, block {}, horizon {} and u_max {} must be positive",
                self.dtc, self.block, self.horizon, self.u_max
            ));
        }
        if !(self.tcalc.is_finite() && self.tcalc >= 0.0 && self.sigma.is_finite()) {
            return Err(format!(
                "RSSAC: tcalc {} must be ≥ 0 and σ {} finite",
                self.tcalc, self.sigma
            ));
        }
        if let Some(c) = self
            .candidates()
            .iter()
            .find(|c| dist2(**c, [0.0, 0.0]).sqrt() > self.u_max + 1e-12)
        {
            return Err(format!(
                "RSSAC: nominal candidate {c:?} is faster than u_max = {}",
                self.u_max
            ));
        }
        for &d in &self.dtexec {
            let k = d / self.dtc;
            if !(d >= 0.0) || (d > self.dtc && (k - k.round()).abs() > 1e-9) {
                return Err(format!(
                    "RSSAC: dtexec {d} s is neither 0, shorter than dtc = {} s nor a multiple of it",
                    self.dtc
                ));
            }
        }
        if self.first_insertion() >= self.steps() {
            return Err(format!(
                "RSSAC: horizon {} s leaves no application time after tcalc + max dtexec",
                self.horizon
            ));
        }
        Ok(())
    }

    /// Horizon steps `N = T/dtc`.
    pub fn steps(&self) -> usize {
        steps_in(self.horizon, self.dtc)
    }

    /// Committed steps `tcalc/dtc`.
    pub fn lag(&self) -> usize {
        (self.tcalc / self.dtc).round() as usize
    }

    /// The first grid index `j` an insertion may end at: `t_j ≥ t + tcalc + max(dtexec, dtc)`
    /// (`determine_control_time`).
    pub fn first_insertion(&self) -> usize {
        let longest = self.dtexec.iter().copied().fold(self.dtc, f64::max);
        ((self.tcalc + longest) / self.dtc - 1e-9).ceil().max(1.0) as usize
    }
}

/// The cost model of one update on the `dtc` grid: target points, every forecast sample's
/// positions, the cost weights.
#[derive(Clone, Debug)]
pub struct SacScene {
    /// Cost weights.
    pub cost: CostParams,
    /// Grid step (s).
    pub dtc: f64,
    /// `refs[j] = r(t + j·dtc)`, `j = 0 … N`.
    pub refs: Vec<[f64; 2]>,
    /// `grid[i][m][j]`: pedestrian `i`'s sample `m` at `t + j·dtc`.
    pub grid: Vec<Vec<Vec<[f64; 2]>>>,
    /// Samples `M` (the most any pedestrian has; 1 without pedestrians); pedestrian `i` uses its
    /// sample `m mod M_i`.
    pub samples: usize,
}

impl SacScene {
    /// The scene of `input` over `n` steps of `dtc`, tracking `target`.
    pub fn new(
        input: &PlannerInput<'_>,
        target: &TargetTrajectory,
        cost: CostParams,
        dtc: f64,
        n: usize,
    ) -> Self {
        let refs = (0..=n)
            .map(|j| target.at(input.time + j as f64 * dtc))
            .collect();
        let grid = sample_grid_at(input, n, dtc);
        let samples = grid.iter().map(Vec::len).max().unwrap_or(1).max(1);
        Self {
            cost,
            dtc,
            refs,
            grid,
            samples,
        }
    }

    /// Horizon steps `N`.
    pub fn steps(&self) -> usize {
        self.refs.len() - 1
    }

    /// The positions `p_0 … p_N` of `schedule` from `p0` (`p_{j+1} = p_j + u_j·dtc`).
    pub fn path(&self, p0: [f64; 2], schedule: &[[f64; 2]]) -> Vec<[f64; 2]> {
        let mut path = Vec::with_capacity(schedule.len() + 1);
        let mut p = p0;
        path.push(p);
        for u in schedule {
            p = [p[0] + u[0] * self.dtc, p[1] + u[1] * self.dtc];
            path.push(p);
        }
        path
    }

    /// The sampled costs `J_m` of `schedule` (`N` controls) from `p0`:
    /// `J_m = dtc Σ_{j<N} [½c_u|u_j|² + ½c_p|p_j − r_j|² + Σ_i α e^{−|p_j − a_i^m(j)|²/(2λ)}]
    /// + β_pos ½c_p|p_N − r_N|² + β_col Σ_i α e^{−|p_N − a_i^m(N)|²/(2λ)}`
    /// (`compute_costs`, `integrate_costs`).
    pub fn sample_costs(&self, p0: [f64; 2], schedule: &[[f64; 2]]) -> Vec<f64> {
        let n = self.steps();
        let path = self.path(p0, &schedule[..n]);
        let c = &self.cost;
        let mut det = 0.0;
        for j in 0..n {
            det += c.tracking_cost(path[j], self.refs[j], schedule[j]) * self.dtc;
        }
        det += c.terminal_tracking_cost(path[n], self.refs[n]);
        (0..self.samples)
            .map(|m| {
                let mut col = 0.0;
                for ped in &self.grid {
                    let s = &ped[m % ped.len()];
                    let mut run = 0.0;
                    for j in 0..n {
                        run += c.collision_cost(path[j], s[j]);
                    }
                    col += run * self.dtc + c.terminal_collision * c.collision_cost(path[n], s[n]);
                }
                det + col
            })
            .collect()
    }

    /// `∇_p l_j` for sample `m` at `p` (stage `j < N`) or `∇φ` (`j = N`): the position and
    /// collision gradients (`instant_*_cost_gradient`, `terminal_*_cost_gradient`).
    fn gradient(&self, p: [f64; 2], j: usize, m: usize) -> [f64; 2] {
        let c = &self.cost;
        let n = self.steps();
        let (wp, wc) = if j == n {
            (c.terminal_position, c.terminal_collision)
        } else {
            (1.0, 1.0)
        };
        let r = self.refs[j];
        let mut g = [
            wp * c.position * (p[0] - r[0]),
            wp * c.position * (p[1] - r[1]),
        ];
        for ped in &self.grid {
            let q = c.collision_gradient(p, ped[m % ped.len()][j]);
            g[0] += wc * q[0];
            g[1] += wc * q[1];
        }
        g
    }

    /// Per sample `m`, the costate's part that multiplies the control, `Hᵀρ_j^m`, for
    /// `j = 0 … N` along `path` (`simulate_backward`): with [`CostateModel::SingleIntegrator`]
    /// `ρ_N = ∇φ`, `ρ_j = ρ_{j+1} + dtc ∇l_j`, returned as is; with
    /// [`CostateModel::Reference`] also `ρ_{v,N} = 0`, `ρ_{v,j} = ρ_{v,j+1} + dtc ρ_{p,j+1}`
    /// (`Aᵀρ = (0, ρ_p)`), and `Hᵀρ = ρ_v` is returned.
    pub fn costates(&self, path: &[[f64; 2]], model: CostateModel) -> Vec<Vec<[f64; 2]>> {
        let n = self.steps();
        (0..self.samples)
            .map(|m| {
                let mut rho_p = vec![[0.0; 2]; n + 1];
                let mut rho_v = vec![[0.0; 2]; n + 1];
                rho_p[n] = self.gradient(path[n], n, m);
                for j in (0..n).rev() {
                    let g = self.gradient(path[j], j, m);
                    rho_p[j] = [
                        rho_p[j + 1][0] + self.dtc * g[0],
                        rho_p[j + 1][1] + self.dtc * g[1],
                    ];
                    rho_v[j] = [
                        rho_v[j + 1][0] + self.dtc * rho_p[j + 1][0],
                        rho_v[j + 1][1] + self.dtc * rho_p[j + 1][1],
                    ];
                }
                match model {
                    CostateModel::SingleIntegrator => rho_p,
                    CostateModel::Reference => rho_v,
                }
            })
            .collect()
    }
}

/// The weights of the samples in the gradient of the entropic risk,
/// `w_m = ∂ρ_σ/∂J_m = e^{σ(J_m − J*)} / Σ_n e^{σ(J_n − J*)}` (`J*` the maximum for `σ ≥ 0`,
/// the minimum for `σ < 0`; `get_control_coeffs`); uniform for `σ = 0`.
pub fn risk_weights(costs: &[f64], sigma: f64) -> Vec<f64> {
    let pivot = if sigma >= 0.0 {
        costs.iter().copied().fold(f64::NEG_INFINITY, f64::max)
    } else {
        costs.iter().copied().fold(f64::INFINITY, f64::min)
    };
    let e: Vec<f64> = costs.iter().map(|j| (sigma * (j - pivot)).exp()).collect();
    let s: f64 = e.iter().sum();
    e.into_iter().map(|x| x / s).collect()
}

/// The chosen action of one update (steps 3 and 4).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Insertion {
    /// Grid index `j` the insertion ends at (`τ* = t + j·dtc`).
    pub index: usize,
    /// `u*_j`.
    pub control: [f64; 2],
    /// Its score `s_j` (first-order change of the risk per second of insertion).
    pub score: f64,
}

/// Everything one RSSAC update computed.
#[derive(Clone, Debug, PartialEq)]
pub struct RssacUpdate {
    /// The 17 nominals' risks (the schedule first, then the candidates' order).
    pub nominal_risks: Vec<f64>,
    /// Index of the best nominal.
    pub best_nominal: usize,
    /// The best nominal's schedule.
    pub nominal: Vec<[f64; 2]>,
    /// `c_j = Hᵀ Σ_m w_m ρ_j^m`, `j = 0 … N`.
    pub coefficients: Vec<[f64; 2]>,
    /// `u*`, `τ*` and the score.
    pub insertion: Insertion,
    /// The risk of each `dtexec` perturbation (the first, `dte = 0`, is the nominal's).
    pub perturbation_risks: Vec<f64>,
    /// Index into `dtexec` of the schedule kept (0: the nominal).
    pub chosen: usize,
    /// The new schedule (`N` controls).
    pub schedule: Vec<[f64; 2]>,
    /// Its risk.
    pub risk: f64,
}

/// `(u*, s)`: the score of inserting `u* = sat(−c/c_u)` in place of `u_nom`,
/// `s = ½c_u|u*|² + cᵀ(u* − u_nom) − ½c_u|u_nom|²` (`get_control_schedule`).
pub fn optimal_action(c: [f64; 2], u_nom: [f64; 2], c_u: f64, u_max: f64) -> ([f64; 2], f64) {
    let u = saturate([-c[0] / c_u, -c[1] / c_u], u_max);
    let s = 0.5 * c_u * (u[0] * u[0] + u[1] * u[1])
        + c[0] * (u[0] - u_nom[0])
        + c[1] * (u[1] - u_nom[1])
        - 0.5 * c_u * (u_nom[0] * u_nom[0] + u_nom[1] * u_nom[1]);
    (u, s)
}

/// The RSSAC planner of one run.
#[derive(Clone, Debug)]
pub struct Rssac {
    cfg: RssacConfig,
    candidates: Vec<[f64; 2]>,
    target: TargetTrajectory,
    schedule: Vec<[f64; 2]>,
}

impl Rssac {
    /// The planner for a run from `start` (at `t = 0`) to `goal`; the schedule starts at zero.
    pub fn new(cfg: RssacConfig, start: [f64; 2], goal: [f64; 2]) -> Result<Self, PlannerError> {
        cfg.check().map_err(PlannerError::Config)?;
        let candidates = cfg.candidates();
        let target = TargetTrajectory::new(start, 0.0, goal, cfg.target_speed);
        let schedule = vec![[0.0, 0.0]; cfg.steps()];
        Ok(Self {
            cfg,
            candidates,
            target,
            schedule,
        })
    }

    /// The committed schedule on the `dtc` grid (the next control first).
    pub fn schedule(&self) -> &[[f64; 2]] {
        &self.schedule
    }

    /// The scene of this update (for tests and plots).
    pub fn scene(&self, input: &PlannerInput<'_>) -> SacScene {
        SacScene::new(
            input,
            &self.target,
            self.cfg.cost,
            self.cfg.dtc,
            self.cfg.steps(),
        )
    }

    /// One update (steps 1–5 of the module docs) from the committed schedule, without
    /// committing anything.
    pub fn update(&self, input: &PlannerInput<'_>) -> RssacUpdate {
        let cfg = &self.cfg;
        let scene = self.scene(input);
        let n = cfg.steps();
        let lag = cfg.lag();
        let block = steps_in(cfg.block, cfg.dtc);
        let risk = |s: &[[f64; 2]]| entropic_risk(&scene.sample_costs(input.robot, s), cfg.sigma);
        // 1. Nominals.
        let mut nominals = vec![self.schedule.clone()];
        for u in &self.candidates {
            let mut s = self.schedule.clone();
            for e in s.iter_mut().skip(lag).take(block) {
                *e = *u;
            }
            nominals.push(s);
        }
        let costs: Vec<Vec<f64>> = nominals
            .iter()
            .map(|s| scene.sample_costs(input.robot, s))
            .collect();
        let nominal_risks: Vec<f64> = costs.iter().map(|c| entropic_risk(c, cfg.sigma)).collect();
        let mut best = 0;
        for (i, r) in nominal_risks.iter().enumerate() {
            if *r < nominal_risks[best] {
                best = i;
            }
        }
        let nominal = nominals.swap_remove(best);
        // 2.–3. Costates and coefficients.
        let path = scene.path(input.robot, &nominal);
        let rho = scene.costates(&path, cfg.model);
        let w = risk_weights(&costs[best], cfg.sigma);
        let coefficients: Vec<[f64; 2]> = (0..=n)
            .map(|j| {
                let mut c = [0.0; 2];
                for (m, wm) in w.iter().enumerate() {
                    c[0] += wm * rho[m][j][0];
                    c[1] += wm * rho[m][j][1];
                }
                c
            })
            .collect();
        // 4. Application time: t_j in [t + tcalc + max dtexec, t + T], j < N.
        let mut insertion: Option<Insertion> = None;
        for (j, c) in coefficients
            .iter()
            .enumerate()
            .take(n)
            .skip(cfg.first_insertion())
        {
            let u_nom = match cfg.model {
                CostateModel::SingleIntegrator => nominal[j - 1],
                CostateModel::Reference => nominal[j],
            };
            let (u, s) = optimal_action(*c, u_nom, cfg.cost.control, cfg.u_max);
            if insertion.is_none_or(|b| s < b.score) {
                insertion = Some(Insertion {
                    index: j,
                    control: u,
                    score: s,
                });
            }
        }
        let insertion = insertion.unwrap_or(Insertion {
            index: n,
            control: [0.0, 0.0],
            score: 0.0,
        });
        // 5. Durations.
        let perturbed: Vec<Vec<[f64; 2]>> = cfg
            .dtexec
            .iter()
            .map(|&dte| self.perturb(&nominal, insertion, dte))
            .collect();
        let nominal_risk = nominal_risks[best];
        // A zero duration leaves the best nominal as it is: its risk is known.
        let perturbation_risks: Vec<f64> = cfg
            .dtexec
            .iter()
            .zip(&perturbed)
            .map(|(&dte, s)| if dte <= 0.0 { nominal_risk } else { risk(s) })
            .collect();
        let mut chosen = 0;
        let mut min = f64::INFINITY;
        for (i, r) in perturbation_risks.iter().enumerate() {
            if *r < min {
                min = *r;
                chosen = i;
            }
        }
        let improves = min - nominal_risk < -cfg.improvement_threshold && perturbed.len() > 1;
        let (schedule, risk_kept, chosen) = if improves {
            (perturbed[chosen].clone(), min, chosen)
        } else {
            (nominal.clone(), nominal_risk, 0)
        };
        RssacUpdate {
            nominal_risks,
            best_nominal: best,
            nominal,
            coefficients,
            insertion,
            perturbation_risks,
            chosen,
            schedule,
            risk: risk_kept,
        }
    }

    /// The nominal with `u*` over the `dte` seconds that end at `τ*` (`perturbation_candidates`):
    /// `dte = 0` is the nominal; `dte ≤ dtc` changes the one step before `τ*` (see
    /// [`CostateModel`]); a multiple `k·dtc` sets the `k` steps before `τ*`.
    pub fn perturb(&self, nominal: &[[f64; 2]], ins: Insertion, dte: f64) -> Vec<[f64; 2]> {
        let dtc = self.cfg.dtc;
        let mut s = nominal.to_vec();
        let j = ins.index.min(s.len());
        if dte <= 0.0 || j == 0 {
            return s;
        }
        let u = ins.control;
        if dte <= dtc {
            let f = dte / dtc;
            let v = &mut s[j - 1];
            *v = match self.cfg.model {
                CostateModel::SingleIntegrator => {
                    [v[0] + (u[0] - v[0]) * f, v[1] + (u[1] - v[1]) * f]
                }
                CostateModel::Reference => [u[0] * f, u[1] * f],
            };
        } else {
            let k = (dte / dtc).round() as usize;
            for e in &mut s[j.saturating_sub(k)..j] {
                *e = u;
            }
        }
        s
    }
}

impl Planner for Rssac {
    fn step(&mut self, input: &PlannerInput<'_>) -> Result<PlannerStep, PlannerError> {
        let per = input.dt / self.cfg.dtc;
        let k = per.round() as usize;
        if k == 0 || (per - k as f64).abs() > 1e-9 {
            return Err(PlannerError::Config(format!(
                "RSSAC: the control step {} s is not a multiple of dtc = {} s",
                input.dt, self.cfg.dtc
            )));
        }
        self.target.replan_if_deviated(
            input.robot,
            input.time,
            self.cfg.max_deviation,
            self.cfg.target_speed,
        );
        let up = self.update(input);
        if !up.risk.is_finite() {
            return Err(PlannerError::NonFinite {
                planner: "RSSAC",
                time: input.time,
                value: up.risk,
            });
        }
        self.schedule = up.schedule;
        // The plant's 0.1 s steps: each the mean of its k grid entries.
        let mean = |chunk: &[[f64; 2]]| {
            let n = chunk.len().max(1) as f64;
            let s = chunk
                .iter()
                .fold([0.0, 0.0], |a, u| [a[0] + u[0], a[1] + u[1]]);
            [s[0] / n, s[1] / n]
        };
        let control = mean(&self.schedule[..k.min(self.schedule.len())]);
        let mut plan = Vec::with_capacity(self.schedule.len() / k);
        let mut p = input.robot;
        for chunk in self.schedule.chunks(k) {
            let u = mean(chunk);
            p = [p[0] + u[0] * input.dt, p[1] + u[1] * input.dt];
            plan.push(p);
        }
        self.schedule.drain(..k.min(self.schedule.len()));
        self.schedule.resize(self.cfg.steps(), [0.0, 0.0]);
        Ok(PlannerStep::holonomic(input, control, true, plan, up.risk))
    }
}
