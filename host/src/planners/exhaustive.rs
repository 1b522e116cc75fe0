//! Exhaustive search over motion primitives with an expected collision cost: the paper's
//! "Exhaustive" baseline (reference §8.2: the RSSAC code path of `rs_sac_controller.jl`
//! `get_nominal_u_arrays` with `dtexec = [0]`, `d430a18:notebook/exhaustive_experiments.ipynb`
//! cell 6).
//!
//! Primitives: `{0} ∪ {v·(cos θ, sin θ) : θ = 0°, 45°, …, 315°}` with `v = 1.2 m/s` (9
//! velocities); a candidate holds one primitive per segment of 0.4 s over 4 segments (1.6 s).
//! Every 0.4 s the candidate of least expected cost (the module docs of [`super`]: `σ = 0`, the
//! mean of `J_m` over the forecast samples) becomes the control schedule, which the robot then
//! executes step by step.
//!
//! Kept from the reference (cheap, and part of what the paper's row measured):
//! - **Latency** (`latency = true`, default): the first segment keeps the controls committed at
//!   the previous update (the reference's `tcalc = 0.4 s`), so a decision takes effect 0.4 s
//!   later; the initial schedule is zero, so the robot waits the first 0.4 s. Only segments
//!   2–4 are free: the reference's 9⁴ = 6561 candidates contain 729 distinct ones (its 4th
//!   segment starts at `t + 1.6 s`, outside its 1.6 s schedule, and is skipped). We evaluate the
//!   729 once each, in the reference's order, plus its candidate 1, which is all zeros
//!   including the committed segment (an immediate stop). Ties go to the first.
//! - Target trajectory: the straight line start → goal at 1.0 m/s (the notebook's
//!   `target_speed`), re-planned from the robot when it deviates by more than 2 m.
//!
//! Deviations: the prediction is the fresh forecast of this 0.4 s step (the reference planned
//! on the previous prediction shifted by the pedestrians' last displacement, because it did
//! not await the new one); the cost is integrated on the 0.1 s control grid (reference 0.02 s);
//! `latency = false` (`--method exhaustive-free`) makes all 4 segments free (9⁴ candidates, the
//! first applied at once). Costs are shared along the search tree (a segment's cost depends only
//! on where it starts), which makes the search exact at a fraction of the naive work.

use super::{
    CostParams, Planner, PlannerError, PlannerInput, PlannerStep, TargetTrajectory,
    commit_schedule, dist2, sample_grid, steps_in,
};

/// Configuration of the exhaustive search.
#[derive(Clone, Debug, PartialEq)]
pub struct ExhaustiveConfig {
    /// Speed of the moving primitives (m/s) (1.2).
    pub speed: f64,
    /// Number of headings, evenly spaced from 0° (8).
    pub headings: usize,
    /// Segments per candidate (4).
    pub segments: usize,
    /// Duration of a segment and re-planning period (s) (0.4).
    pub segment_duration: f64,
    /// The first segment keeps the committed controls (the reference's 0.4 s latency).
    pub latency: bool,
    /// Cost weights.
    pub cost: CostParams,
    /// Target trajectory speed (m/s) (1.0).
    pub target_speed: f64,
    /// Deviation (m) from the target trajectory that re-plans it (2.0).
    pub max_deviation: f64,
}

impl Default for ExhaustiveConfig {
    fn default() -> Self {
        Self {
            speed: 1.2,
            headings: 8,
            segments: 4,
            segment_duration: 0.4,
            latency: true,
            cost: CostParams::default(),
            target_speed: 1.0,
            max_deviation: 2.0,
        }
    }
}

impl ExhaustiveConfig {
    /// The primitives in the reference's order: `[0, 0]`, then `v·(cos θ_j, sin θ_j)`,
    /// `θ_j = j·360°/headings`.
    pub fn primitives(&self) -> Vec<[f64; 2]> {
        let mut p = vec![[0.0, 0.0]];
        for j in 0..self.headings {
            let th = (j as f64) * std::f64::consts::TAU / self.headings as f64;
            p.push([self.speed * th.cos(), self.speed * th.sin()]);
        }
        p
    }

    /// Number of segments the search chooses (`segments − 1` with latency).
    pub fn free_segments(&self) -> usize {
        if self.latency {
            self.segments.saturating_sub(1)
        } else {
            self.segments
        }
    }
}

/// The exhaustive-search planner of one run.
#[derive(Clone, Debug)]
pub struct Exhaustive {
    cfg: ExhaustiveConfig,
    prims: Vec<[f64; 2]>,
    target: TargetTrajectory,
    schedule: Vec<[f64; 2]>,
    steps_done: usize,
    last_objective: f64,
}

/// The cost model of one update, shared by the search and its tests.
struct Scene {
    cost: CostParams,
    dt: f64,
    /// `refs[k] = r(t + k·dt)`.
    refs: Vec<[f64; 2]>,
    /// `grid[i][m][k]`.
    grid: Vec<Vec<Vec<[f64; 2]>>>,
}

impl Scene {
    /// Expected collision cost at grid step `k`: `Σ_i (1/M_i) Σ_m α e^{−|p − a_i^m|²/(2λ)}`.
    fn collision(&self, p: [f64; 2], k: usize) -> f64 {
        let mut c = 0.0;
        for ped in &self.grid {
            let mut s = 0.0;
            for sample in ped {
                s += self.cost.collision_cost(p, sample[k]);
            }
            c += s / ped.len() as f64;
        }
        c
    }

    /// Stage costs of steps `k0 … k0 + controls.len() − 1` from `p`; returns the cost and the
    /// end position.
    fn run(&self, mut p: [f64; 2], k0: usize, controls: &[[f64; 2]]) -> (f64, [f64; 2]) {
        let mut c = 0.0;
        for (j, u) in controls.iter().enumerate() {
            let k = k0 + j;
            c += (self.cost.tracking_cost(p, self.refs[k], *u) + self.collision(p, k)) * self.dt;
            p = [p[0] + u[0] * self.dt, p[1] + u[1] * self.dt];
        }
        (c, p)
    }

    /// Cost of `n` steps of the constant control `u` from `p` starting at step `k0`.
    fn segment(&self, p: [f64; 2], k0: usize, n: usize, u: [f64; 2]) -> (f64, [f64; 2]) {
        let mut c = 0.0;
        for j in 0..n {
            let q = [
                p[0] + j as f64 * u[0] * self.dt,
                p[1] + j as f64 * u[1] * self.dt,
            ];
            c += (self.cost.tracking_cost(q, self.refs[k0 + j], u) + self.collision(q, k0 + j))
                * self.dt;
        }
        let n = n as f64;
        (c, [p[0] + n * u[0] * self.dt, p[1] + n * u[1] * self.dt])
    }

    /// Terminal cost at step `k`: `β_pos ½ c_p |p − r|² + β_col·collision`.
    fn terminal(&self, p: [f64; 2], k: usize) -> f64 {
        self.cost.terminal_tracking_cost(p, self.refs[k])
            + self.cost.terminal_collision * self.collision(p, k)
    }
}

struct Search<'s> {
    scene: &'s Scene,
    prims: &'s [[f64; 2]],
    seg_steps: usize,
    segments: usize,
    best: f64,
    best_seq: Vec<usize>,
    seq: Vec<usize>,
}

impl Search<'_> {
    fn descend(&mut self, s: usize, p: [f64; 2], acc: f64) {
        if s == self.segments {
            let total = acc + self.scene.terminal(p, s * self.seg_steps);
            if total < self.best {
                self.best = total;
                self.best_seq.clone_from(&self.seq);
            }
            return;
        }
        for (i, u) in self.prims.iter().enumerate() {
            let (c, q) = self
                .scene
                .segment(p, s * self.seg_steps, self.seg_steps, *u);
            self.seq.push(i);
            self.descend(s + 1, q, acc + c);
            self.seq.pop();
        }
    }
}

impl Exhaustive {
    /// The planner for a run from `start` (at `t = 0`) to `goal`.
    pub fn new(cfg: ExhaustiveConfig, start: [f64; 2], goal: [f64; 2]) -> Self {
        let prims = cfg.primitives();
        let target = TargetTrajectory::new(start, 0.0, goal, cfg.target_speed);
        Self {
            cfg,
            prims,
            target,
            schedule: Vec::new(),
            steps_done: 0,
            last_objective: f64::NAN,
        }
    }

    /// The committed control schedule (one entry per control step, the next first).
    pub fn schedule(&self) -> &[[f64; 2]] {
        &self.schedule
    }

    /// The target trajectory in use.
    pub fn target(&self) -> &TargetTrajectory {
        &self.target
    }

    /// Runs the search for `input` and returns the best schedule and its expected cost,
    /// without committing it.
    pub fn search(&self, input: &PlannerInput<'_>) -> (Vec<[f64; 2]>, f64) {
        let seg_steps = steps_in(self.cfg.segment_duration, input.dt);
        let horizon = seg_steps * self.cfg.segments;
        let mut committed = self.schedule.clone();
        committed.resize(horizon, [0.0, 0.0]);
        let scene = Scene {
            cost: self.cfg.cost,
            dt: input.dt,
            refs: (0..=horizon)
                .map(|k| self.target.at(input.time + k as f64 * input.dt))
                .collect(),
            grid: sample_grid(input, horizon),
        };
        let fixed = self.cfg.segments - self.cfg.free_segments();
        let (c0, p0) = scene.run(input.robot, 0, &committed[..fixed * seg_steps]);
        let mut search = Search {
            scene: &scene,
            prims: &self.prims,
            seg_steps,
            segments: self.cfg.segments,
            best: f64::INFINITY,
            best_seq: Vec::new(),
            seq: Vec::new(),
        };
        // The reference's candidate 1 (all zeros, the committed segment included).
        let mut zero_best = false;
        if self.cfg.latency {
            let zeros = vec![[0.0, 0.0]; horizon];
            let (c, p) = scene.run(input.robot, 0, &zeros);
            search.best = c + scene.terminal(p, horizon);
            zero_best = true;
        }
        let before = search.best;
        search.descend(fixed, p0, c0);
        if search.best < before {
            zero_best = false;
        }
        let mut sched = Vec::with_capacity(horizon);
        if zero_best {
            sched.resize(horizon, [0.0, 0.0]);
        } else {
            sched.extend_from_slice(&committed[..fixed * seg_steps]);
            for &i in &search.best_seq {
                for _ in 0..seg_steps {
                    sched.push(self.prims[i]);
                }
            }
        }
        (sched, search.best)
    }
}

impl Planner for Exhaustive {
    fn step(&mut self, input: &PlannerInput<'_>) -> Result<PlannerStep, PlannerError> {
        self.target.replan_if_deviated(
            input.robot,
            input.time,
            self.cfg.max_deviation,
            self.cfg.target_speed,
        );
        let seg_steps = steps_in(self.cfg.segment_duration, input.dt);
        let updated = self.steps_done.is_multiple_of(seg_steps);
        if updated {
            let (sched, best) = self.search(input);
            self.schedule = sched;
            self.last_objective = best;
        }
        let (u, plan) = commit_schedule(&mut self.schedule, input.robot, input.dt);
        self.steps_done += 1;
        debug_assert!(dist2(u, [0.0, 0.0]).sqrt() <= self.cfg.speed + 1e-9);
        Ok(PlannerStep::holonomic(
            input,
            u,
            updated,
            plan,
            self.last_objective,
        ))
    }
}
