//! A sampling MPC with an entropic-risk collision cost, in the spirit of RSSAC (Nishimura et
//! al., "RAT iLQR"/"Risk-sensitive SAC"; reference §8.3: `rs_sac_controller.jl`
//! `sac_control_update` with `d430a18:notebook/rssac_experiments.ipynb` cell 6 and
//! `scripts/default_params/params_control.jl`).
//!
//! Every control step (0.1 s) the planner scores 17 nominal schedules: the current schedule,
//! and the current schedule with one 0.4 s block replaced by one of the 16 velocities
//! `a·(cos θ, sin θ)`, `a ∈ {1, 2} m/s`, `θ = 0°, 45°, …, 315°`. The block starts one control
//! step ahead (the reference's `tcalc = 0.1 s` latency: the control applied now was committed
//! at the previous step; `latency = false` starts it now). A schedule's score is the entropic
//! risk (see [`super::entropic_risk`]) over the forecast samples of its cost (the module docs of
//! [`super`]):
//! ```text
//! ρ_σ = (1/σ) log( (1/M) Σ_m e^{σ J_m} ),   σ = 1
//! ```
//! The least-risk schedule is kept; each step its first control is applied and a zero is
//! appended at its end (4.8 s = 12 forecast steps of 0.4 s, the reference's horizon).
//!
//! This is **not RSSAC itself**: RSSAC then perturbs the best nominal with the
//! risk-sensitive optimal control of its costates (sequential action control: costate
//! backward pass, `u*(τ) = −C_u⁻¹ c(τ)`, application time and duration search). That step is
//! not implemented; reports call this method "Entropic-risk search (RSSAC-style)".
//!
//! Deviations: our forecaster gives 10 steps (4 s), so the last 0.8 s of the 4.8 s horizon hold
//! each sample's last forecast position; the forecast is the fresh one (the reference planned
//! on the previous one, shifted, for one update after each measurement); costs are integrated
//! on the 0.1 s control grid (reference 0.02 s). The target trajectory is the reference's
//! straight line at `target_speed = 0.7 m/s` (`params_data_trajectron.jl`, not overridden in
//! the RSSAC notebook), re-planned beyond 2 m of deviation.

use super::cost::block_velocities;
use super::{
    CostParams, Planner, PlannerError, PlannerInput, PlannerStep, TargetTrajectory,
    commit_schedule, entropic_risk, sample_grid, steps_in,
};

/// Configuration of the entropic-risk search.
#[derive(Clone, Debug, PartialEq)]
pub struct EntropicConfig {
    /// Risk sensitivity `σ` (1.0; 0 = the mean, `σ → ∞` = the worst sample).
    pub sigma: f64,
    /// Speeds of the candidate blocks (m/s) ([1, 2]).
    pub magnitudes: Vec<f64>,
    /// Headings per speed, evenly spaced from 0° (8).
    pub headings: usize,
    /// Duration of a candidate block (s) (0.4).
    pub block: f64,
    /// The block starts one control step ahead (the reference's `tcalc = 0.1 s`).
    pub latency: bool,
    /// Planning horizon (s) (4.8 = 12 × 0.4).
    pub horizon: f64,
    /// Cost weights.
    pub cost: CostParams,
    /// Target trajectory speed (m/s) (0.7).
    pub target_speed: f64,
    /// Deviation (m) from the target trajectory that re-plans it (2.0).
    pub max_deviation: f64,
}

impl Default for EntropicConfig {
    fn default() -> Self {
        Self {
            sigma: 1.0,
            magnitudes: vec![1.0, 2.0],
            headings: 8,
            block: 0.4,
            latency: true,
            horizon: 4.8,
            cost: CostParams::default(),
            target_speed: 0.7,
            max_deviation: 2.0,
        }
    }
}

impl EntropicConfig {
    /// The candidate block velocities in the reference's order (speed-major, then heading).
    pub fn blocks(&self) -> Vec<[f64; 2]> {
        block_velocities(&self.magnitudes, self.headings)
    }
}

/// One scored candidate schedule.
#[derive(Clone, Debug, PartialEq)]
pub struct Candidate {
    /// The schedule (one control per step).
    pub schedule: Vec<[f64; 2]>,
    /// Its sampled costs `J_m`.
    pub costs: Vec<f64>,
    /// Its entropic risk `ρ_σ`.
    pub risk: f64,
}

/// The entropic-risk planner of one run.
#[derive(Clone, Debug)]
pub struct Entropic {
    cfg: EntropicConfig,
    blocks: Vec<[f64; 2]>,
    target: TargetTrajectory,
    schedule: Vec<[f64; 2]>,
}

impl Entropic {
    /// The planner for a run from `start` (at `t = 0`) to `goal`.
    pub fn new(cfg: EntropicConfig, start: [f64; 2], goal: [f64; 2]) -> Self {
        let blocks = cfg.blocks();
        let target = TargetTrajectory::new(start, 0.0, goal, cfg.target_speed);
        Self {
            cfg,
            blocks,
            target,
            schedule: Vec::new(),
        }
    }

    /// The committed control schedule (the next control first).
    pub fn schedule(&self) -> &[[f64; 2]] {
        &self.schedule
    }

    /// Every candidate of this step, scored, in the reference's order (the current schedule
    /// first).
    pub fn candidates(&self, input: &PlannerInput<'_>) -> Vec<Candidate> {
        let dt = input.dt;
        let h = steps_in(self.cfg.horizon, dt);
        let b = steps_in(self.cfg.block, dt);
        let lag = usize::from(self.cfg.latency);
        let mut current = self.schedule.clone();
        current.resize(h, [0.0, 0.0]);
        let refs: Vec<[f64; 2]> = (0..=h)
            .map(|k| self.target.at(input.time + k as f64 * dt))
            .collect();
        let grid = sample_grid(input, h);
        let m_count = grid.iter().map(Vec::len).max().unwrap_or(1).max(1);
        let cost = &self.cfg.cost;
        let mut schedules = vec![current.clone()];
        for u in &self.blocks {
            let mut s = current.clone();
            for e in s.iter_mut().skip(lag).take(b) {
                *e = *u;
            }
            schedules.push(s);
        }
        schedules
            .into_iter()
            .map(|s| {
                let mut p = input.robot;
                let mut path = Vec::with_capacity(h + 1);
                let mut det = 0.0;
                for (k, u) in s.iter().enumerate() {
                    path.push(p);
                    det += cost.tracking_cost(p, refs[k], *u) * dt;
                    p = [p[0] + u[0] * dt, p[1] + u[1] * dt];
                }
                path.push(p);
                det += cost.terminal_tracking_cost(p, refs[h]);
                let costs: Vec<f64> = (0..m_count)
                    .map(|m| {
                        let mut c = 0.0;
                        for ped in &grid {
                            let sample = &ped[m % ped.len()];
                            for (k, q) in path.iter().enumerate().take(h) {
                                c += cost.collision_cost(*q, sample[k]) * dt;
                            }
                            c += cost.terminal_collision * cost.collision_cost(path[h], sample[h]);
                        }
                        det + c
                    })
                    .collect();
                let risk = entropic_risk(&costs, self.cfg.sigma);
                Candidate {
                    schedule: s,
                    costs,
                    risk,
                }
            })
            .collect()
    }
}

impl Planner for Entropic {
    fn step(&mut self, input: &PlannerInput<'_>) -> Result<PlannerStep, PlannerError> {
        self.target.replan_if_deviated(
            input.robot,
            input.time,
            self.cfg.max_deviation,
            self.cfg.target_speed,
        );
        let mut best: Option<Candidate> = None;
        for c in self.candidates(input) {
            if best.as_ref().is_none_or(|b| c.risk < b.risk) {
                best = Some(c);
            }
        }
        let best = best.ok_or(PlannerError::NoCandidate("entropic search: no candidate"))?;
        if !best.risk.is_finite() {
            return Err(PlannerError::NonFinite {
                planner: "entropic search",
                time: input.time,
                value: best.risk,
            });
        }
        self.schedule = best.schedule;
        let (u, plan) = commit_schedule(&mut self.schedule, input.robot, input.dt);
        Ok(PlannerStep::holonomic(input, u, true, plan, best.risk))
    }
}
