//! The DRCC-MPC controller: one constrained-CEM solve per control step (DESIGN §1.7).
//!
//! # Worst-case work per step
//!
//! The work of [`Controller::step`] is bounded by the capacities alone (`K` horizon, `N`
//! samples, `E` elites, `P` pedestrians, `I` iterations), never by the data:
//!
//! | part | count per step |
//! |---|---|
//! | normal pairs drawn (one 64-bit draw each; ≈3 % take the Ziggurat's slow path) | `I·(N−1)·K` |
//! | rollouts of `K` steps, with their cost | `I·N + 2` (`I·N + 1` with [`PlanChoice::BestSample`]) |
//! | risk pair evaluations (square root, divisions) | at most `(I·N + 2)·K·P` |
//! | exact model only: secular-equation iterations per pair | at most 60 |
//! | elite offers (each `O(E)`) | at most `I·N` |
//! | refits | `I·E·K` |
//!
//! Early exits only lower the risk count: a candidate that cannot enter a full feasible elite
//! set is not risk-checked, a feasibility check stops at the first violated pair, and pairs
//! beyond the conservative distance of [`crate::risk::safe_distance_squared`] cost one
//! comparison. `tests/tests/work_bound.rs` counts rollouts and draws.

use rand_core::Rng;

use crate::cem::{self, CemConfig, EliteSet, Evaluation, PlanChoice, RiskContext};
use crate::cost::CostWeights;
use crate::dynamics::{Plant, Pose};
use crate::error::{InputError, MAX_MAGNITUDE, check_point};
use crate::geom::Vec2;
use crate::moments::Predictions;
use crate::risk::{RiskAllocation, RiskModel};
use crate::rng::Normal;

/// The risk constraint's settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RiskConfig {
    /// Which bound (DESIGN §1.3/§1.4).
    pub model: RiskModel,
    /// What `ε` bounds (DESIGN §1.5).
    pub allocation: RiskAllocation,
    /// Risk level `ε ∈ (0, 1)` (paper: 0.05, 0.1, 0.15).
    pub epsilon: f32,
    /// Collision radius `r_c` (m), centre to centre (paper: 0.4 m).
    pub collision_radius: f32,
}

impl RiskConfig {
    /// Paper model, per-step allocation, `ε = 0.05`, `r_c = 0.4 m`.
    pub const PAPER: Self = Self {
        model: RiskModel::Paper,
        allocation: RiskAllocation::PerStep,
        epsilon: 0.05,
        collision_radius: 0.4,
    };
}

impl Default for RiskConfig {
    /// [`RiskConfig::PAPER`].
    fn default() -> Self {
        Self::PAPER
    }
}

/// Everything that configures a [`Controller`].
///
/// The default is the smooth controller: the paper's plant, cost, risk and CEM, with an
/// acceleration limit of 2 m/s² and the CEM mean applied ([`PlanChoice::Mean`]);
/// [`ControllerConfig::PAPER`] is the paper's controller as this project ran it before.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct ControllerConfig {
    /// The plant (paper: single integrator, `Δt = 0.1 s`, `|u| ≤ 2 m/s`, no acceleration
    /// limit; default: the same with `a_max = 2 m/s²`).
    pub plant: Plant,
    /// Cost weights (paper: `Q = Q_K = 0.5 I`, `R = 0.05 I`, `γ = 0.99`).
    pub cost: CostWeights,
    /// Risk constraint.
    pub risk: RiskConfig,
    /// CEM settings.
    pub cem: CemConfig,
}

impl ControllerConfig {
    /// The paper's controller exactly as this project ran it before the smooth default:
    /// [`Plant::PAPER`] (no acceleration limit), the paper's cost and risk settings,
    /// [`CemConfig::PAPER`] (best sample applied).
    pub const PAPER: Self = Self {
        plant: Plant::PAPER,
        cost: CostWeights::PAPER,
        risk: RiskConfig::PAPER,
        cem: CemConfig::PAPER,
    };

    /// Checks every field; the error names the first one out of range.
    pub fn validate(&self) -> Result<(), InputError> {
        let bad = |field| Err(InputError::InvalidConfig { field });
        let ok_pos = |v: f32| v.is_finite() && v > 0.0 && v <= MAX_MAGNITUDE;
        let ok_nonneg = |v: f32| v.is_finite() && (0.0..=MAX_MAGNITUDE).contains(&v);
        // A bound below 1e-6 would make its square subnormal and the norm projection inexact.
        let ok_bound = |v: f32| ok_pos(v) && v >= 1.0e-6;
        // A rate limit per step (`a·Δt`) bounds an increment the same way.
        let ok_rate = |a: Option<f32>, dt: f32| a.is_none_or(|a| ok_pos(a) && ok_bound(a * dt));
        let dt = self.plant.dt();
        if !ok_pos(dt) {
            return bad("plant.dt");
        }
        match self.plant {
            Plant::SingleIntegrator(p) => {
                if !ok_bound(p.bound.u_max()) {
                    return bad("plant.bound");
                }
                if !ok_rate(p.accel_max, dt) {
                    return bad("plant.accel_max");
                }
            }
            Plant::DiffDrive(p) => {
                if !ok_bound(p.v_max) {
                    return bad("plant.v_max");
                }
                if !(p.v_min.is_finite() && p.v_min <= 0.0 && p.v_min >= -MAX_MAGNITUDE) {
                    return bad("plant.v_min");
                }
                if !ok_bound(p.omega_max) {
                    return bad("plant.omega_max");
                }
                if !ok_rate(p.accel_max, dt) {
                    return bad("plant.accel_max");
                }
                if !ok_rate(p.alpha_max, dt) {
                    return bad("plant.alpha_max");
                }
            }
        }
        if !ok_nonneg(self.cost.position) {
            return bad("cost.position");
        }
        if !ok_nonneg(self.cost.terminal) {
            return bad("cost.terminal");
        }
        if !ok_nonneg(self.cost.input) {
            return bad("cost.input");
        }
        if !(self.cost.discount > 0.0 && self.cost.discount <= 1.0) {
            return bad("cost.discount");
        }
        if !(self.risk.epsilon >= 1.0e-6 && self.risk.epsilon < 1.0) {
            return bad("risk.epsilon");
        }
        if !ok_pos(self.risk.collision_radius) {
            return bad("risk.collision_radius");
        }
        if self.cem.iterations == 0 || self.cem.iterations > 1000 {
            return bad("cem.iterations");
        }
        if !(self.cem.smoothing >= 0.0 && self.cem.smoothing < 1.0) {
            return bad("cem.smoothing");
        }
        if !(self.cem.noise_correlation >= 0.0 && self.cem.noise_correlation < 1.0) {
            return bad("cem.noise_correlation");
        }
        let s0 = self.plant.initial_std();
        if !(ok_pos(self.cem.std_min) && self.cem.std_min <= libm::fminf(s0.x, s0.y)) {
            return bad("cem.std_min");
        }
        Ok(())
    }
}

/// How a solve ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    /// The returned plan satisfies the risk constraint at every step and for every pedestrian.
    Feasible,
    /// No candidate of any iteration was feasible: the returned plan is the one with the lowest
    /// risk score (the paper's fallback). The caller decides whether to apply it, stop, or slow
    /// down.
    NoFeasibleSample,
}

/// The result of one control step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plan<const K: usize> {
    /// The control to apply now, `u[0]` (within the input bound).
    pub control: Vec2,
    /// The planned inputs `u[0..K]`.
    pub inputs: [Vec2; K],
    /// The planned positions `p[1..=K]`.
    pub positions: [Vec2; K],
    /// Whether the plan is feasible.
    pub status: Status,
    /// Cost `J` of the plan (DESIGN §1.6).
    pub cost: f32,
    /// Largest constraint value of the plan over steps and pedestrians (`≤ 0` iff feasible).
    pub max_risk: f32,
    /// Risk score of the plan (paper eq. 11).
    pub risk_score: f32,
    /// How many candidates, over all iterations, were feasible when checked. Candidates that
    /// could not enter a full feasible elite set on cost are not checked.
    pub feasible_candidates: u32,
}

impl<const K: usize> Plan<K> {
    const EMPTY: Self = Self {
        control: Vec2::ZERO,
        inputs: [Vec2::ZERO; K],
        positions: [Vec2::ZERO; K],
        status: Status::NoFeasibleSample,
        cost: 0.0,
        max_risk: 0.0,
        risk_score: 0.0,
        feasible_candidates: 0,
    };
}

/// DRCC-MPC with horizon `K`, `N` samples per iteration, `E` elites and up to `P` pedestrians.
///
/// All storage is inline and fixed: `size_of::<Controller<K, N, E, P>>()` grows with
/// `E·K + P·K` and not with `N`. A step never allocates and never panics.
#[derive(Clone, Debug)]
pub struct Controller<const K: usize, const N: usize, const E: usize, const P: usize> {
    config: ControllerConfig,
    normal: Normal,
    mean: [Vec2; K],
    std: [Vec2; K],
    /// The last iteration's elite mean (for [`PlanChoice::EliteMean`]), valid if `elite_mean_ok`.
    elite_mean: [Vec2; K],
    elite_mean_ok: bool,
    /// The input applied before this step, `u[−1]` of the acceleration limit.
    previous: Vec2,
    elites: EliteSet<E, K>,
    screen: [[cem::Screen; P]; K],
    candidate: [Vec2; K],
    positions: [Vec2; K],
    plan: Plan<K>,
    has_plan: bool,
}

/// The configuration of the paper: horizon 40 (4 s), 400 samples, 40 elites, up to 16
/// pedestrians.
pub type PaperController = Controller<40, 400, 40, 16>;

/// Predictions sized for [`PaperController`].
pub type PaperPredictions = Predictions<16, 40>;

impl<const K: usize, const N: usize, const E: usize, const P: usize> Controller<K, N, E, P> {
    /// A controller with a validated configuration. `K`, `N` and `E` must be at least 1 and
    /// `N`, `E` fit in `u32`.
    pub fn new(config: ControllerConfig) -> Result<Self, InputError> {
        config.validate()?;
        if K == 0 {
            return Err(InputError::InvalidConfig { field: "K" });
        }
        if N == 0 || N > u32::MAX as usize {
            return Err(InputError::InvalidConfig { field: "N" });
        }
        if E == 0 {
            return Err(InputError::InvalidConfig { field: "E" });
        }
        Ok(Self {
            config,
            normal: Normal::new(),
            mean: [Vec2::ZERO; K],
            std: [Vec2::ZERO; K],
            elite_mean: [Vec2::ZERO; K],
            elite_mean_ok: false,
            previous: Vec2::ZERO,
            elites: EliteSet::new(),
            screen: [[cem::Screen::default(); P]; K],
            candidate: [Vec2::ZERO; K],
            positions: [Vec2::ZERO; K],
            plan: Plan::EMPTY,
            has_plan: false,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &ControllerConfig {
        &self.config
    }

    /// Forgets the previous plan, so the next step starts from zero (a new episode), with the
    /// robot at rest (previous input zero).
    pub fn reset(&mut self) {
        self.has_plan = false;
        self.previous = Vec2::ZERO;
    }

    /// The input `u[−1]` the acceleration limit counts the next step's first increment from:
    /// the control of the last plan, zero after construction or [`Self::reset`].
    pub fn previous_input(&self) -> Vec2 {
        self.previous
    }

    /// Tells the controller which input was actually applied last (for example after an
    /// emergency stop overrode the plan), so the next step's first input is limited from it.
    /// It is projected onto the input bound.
    pub fn set_previous_input(&mut self, u: Vec2) -> Result<(), InputError> {
        check_point(u, "previous_input")?;
        self.previous = self.config.plant.project(u);
        Ok(())
    }

    /// The last plan, if a step has run since construction or [`Self::reset`].
    pub fn last_plan(&self) -> Option<&Plan<K>> {
        if self.has_plan {
            Some(&self.plan)
        } else {
            None
        }
    }

    /// The risk context of a step with `pedestrians` present.
    pub fn risk_context(&self, pedestrians: usize) -> RiskContext {
        let r = &self.config.risk;
        RiskContext {
            model: r.model,
            collision_radius: r.collision_radius,
            epsilon: r.allocation.per_pair_epsilon(r.epsilon, pedestrians, K),
            discount: self.config.cost.discount,
        }
    }

    /// One control step: plans from the robot's pose `robot` (a [`Vec2`] position converts
    /// with heading 0, which is all the single integrator needs; a differential-drive plant
    /// needs the true heading) towards `goal` against the pedestrians' moments on the
    /// controller grid, drawing all randomness from `rng`.
    ///
    /// Algorithm (DESIGN §1.7): for `I` iterations draw `N` input sequences
    /// `u = limit(m + s ⊙ ξ)`, `ξ ~ N(0, I)` (candidate 0 is `limit(m)` itself), where `limit`
    /// projects onto the input bound and the acceleration limit counted from the previously
    /// applied input ([`crate::dynamics::Dynamics::limit`]); roll out, and keep the `E`
    /// lowest-cost feasible candidates, or — while none is feasible — the `E` lowest risk
    /// scores; refit `m ← α m + (1−α) m_elite`, `s ← max(s_min, s_elite)`. The best plan over
    /// all iterations is the lowest-cost feasible candidate, else the lowest risk score
    /// ([`Status::NoFeasibleSample`]); [`CemConfig::choice`] decides whether it or the
    /// (feasible) CEM mean is returned.
    ///
    /// Candidates are evaluated one at a time as they are drawn (streaming), with early exits:
    /// a candidate that cannot enter a full feasible elite set on cost is not risk-checked.
    ///
    /// Errors: non-finite or out-of-range `robot` or `goal`. The same inputs, state and
    /// generator state give bit-identical outputs on every target.
    pub fn step<G: Rng + ?Sized>(
        &mut self,
        robot: impl Into<Pose>,
        goal: Vec2,
        predictions: &Predictions<P, K>,
        rng: &mut G,
    ) -> Result<&Plan<K>, InputError> {
        let robot = robot.into();
        let ctx = self.begin(robot, goal, predictions)?;
        let cfg = self.config;
        let peds = predictions.steps();
        let keep = self.noise_keep();
        let mut best = Best::new();
        for _ in 0..cfg.cem.iterations {
            self.elites.clear();
            let mut feasible_mode = false;
            for c in 0..N {
                self.draw_candidate(c, keep, rng);
                cfg.plant
                    .rollout(robot, &self.candidate, &mut self.positions);
                let cost = cem::trajectory_cost(
                    &cfg.cost,
                    robot.position,
                    goal,
                    &self.candidate,
                    &self.positions,
                );
                let index = c as u32;
                if feasible_mode {
                    if !self.elites.accepts(cost) {
                        continue;
                    }
                    if cem::is_feasible(&ctx, &self.positions, peds, &self.screen) {
                        best.feasible_count = best.feasible_count.saturating_add(1);
                        self.elites.offer(cost, index, &self.candidate);
                    }
                } else {
                    let summary = cem::risk_summary(&ctx, &self.positions, peds);
                    let ev = cem::Evaluation {
                        cost,
                        max_risk: summary.max_risk,
                        score: summary.score,
                    };
                    select(
                        &mut self.elites,
                        &mut feasible_mode,
                        &mut best,
                        index,
                        &self.candidate,
                        ev,
                    );
                }
            }
            self.end_iteration(feasible_mode, &mut best);
        }
        Ok(self.finish(robot, goal, &ctx, predictions, &best))
    }

    /// The same control step as [`Self::step`], with the candidates of each iteration evaluated
    /// as one batch by `backend` (for example a GPU).
    ///
    /// The candidates are drawn exactly as in [`Self::step`] (same generator calls, same order)
    /// and handed to [`BatchEvaluator::push`]; [`BatchEvaluator::evaluate`] reports each
    /// candidate's cost, maximum risk and risk score, and selection then follows the same rules.
    /// A backend that evaluates like the core therefore gives a bit-identical plan; the
    /// `feasible_candidates` count may differ (the streaming path skips some checks).
    pub fn step_batched<G: Rng + ?Sized, B: BatchEvaluator<K, P>>(
        &mut self,
        robot: impl Into<Pose>,
        goal: Vec2,
        predictions: &Predictions<P, K>,
        rng: &mut G,
        backend: &mut B,
    ) -> Result<&Plan<K>, StepError<B::Error>> {
        let robot = robot.into();
        let ctx = self
            .begin(robot, goal, predictions)
            .map_err(StepError::Input)?;
        let cfg = self.config;
        let problem = Problem {
            robot: robot.position,
            heading: robot.heading,
            goal,
            predictions,
            risk: ctx,
            plant: cfg.plant,
            cost: cfg.cost,
            candidates: N,
        };
        backend.begin(&problem).map_err(StepError::Backend)?;
        let keep = self.noise_keep();
        let mut best = Best::new();
        for _ in 0..cfg.cem.iterations {
            for c in 0..N {
                self.draw_candidate(c, keep, rng);
                backend.push(c as u32, &self.candidate);
            }
            self.elites.clear();
            let mut feasible_mode = false;
            let elites = &mut self.elites;
            let best_ref = &mut best;
            backend
                .evaluate(&mut |index, inputs, ev| {
                    select(elites, &mut feasible_mode, best_ref, index, inputs, ev);
                })
                .map_err(StepError::Backend)?;
            self.end_iteration(feasible_mode, &mut best);
        }
        Ok(self.finish(robot, goal, &ctx, predictions, &best))
    }

    /// Validates the inputs, builds the feasibility screen and the initial sampling
    /// distribution (warm start: the previous plan shifted by one step, its last input
    /// repeated; else zero; standard deviation `u_max`).
    fn begin(
        &mut self,
        robot: Pose,
        goal: Vec2,
        predictions: &Predictions<P, K>,
    ) -> Result<RiskContext, InputError> {
        check_point(robot.position, "robot")?;
        check_point(Vec2::new(robot.heading, 0.0), "robot.heading")?;
        check_point(goal, "goal")?;
        let ctx = self.risk_context(predictions.len());
        cem::build_screen(&ctx, predictions.steps(), &mut self.screen);
        let s0 = self.config.plant.initial_std();
        let warm = self.config.cem.warm_start && self.has_plan;
        for k in 0..K {
            self.mean[k] = if warm {
                self.plan.inputs[if k + 1 < K { k + 1 } else { K - 1 }]
            } else {
                Vec2::ZERO
            };
            self.std[k] = s0;
        }
        self.elite_mean_ok = false;
        Ok(ctx)
    }

    /// `√(1−β²)`, the weight of the fresh normal in the AR(1) noise
    /// ([`CemConfig::noise_correlation`]).
    fn noise_keep(&self) -> f32 {
        let beta = self.config.cem.noise_correlation;
        libm::sqrtf(1.0 - beta * beta)
    }

    /// Draws candidate `c` into `self.candidate`: `limit(m)` for `c = 0`, else
    /// `limit(m + s ⊙ ξ)` with `ξ` from two standard normals per step (`limit` from the
    /// previous input, [`crate::dynamics::Dynamics::limit`]).
    ///
    /// With a noise correlation `β > 0` the normals are filtered,
    /// `ξ_k = β ξ_{k−1} + √(1−β²) η_k` ([`CemConfig::noise_correlation`]); the draws are the
    /// same.
    /// `keep` is [`Self::noise_keep`], computed once per step.
    fn draw_candidate<G: Rng + ?Sized>(&mut self, c: usize, keep: f32, rng: &mut G) {
        let beta = self.config.cem.noise_correlation;
        let mut xi = Vec2::ZERO;
        for k in 0..K {
            let m = self.mean[k];
            self.candidate[k] = if c == 0 {
                m
            } else {
                let s = self.std[k];
                let (eta_x, eta_y) = self.normal.sample_pair(rng);
                xi = if beta == 0.0 || k == 0 {
                    Vec2::new(eta_x, eta_y)
                } else {
                    Vec2::new(beta * xi.x + keep * eta_x, beta * xi.y + keep * eta_y)
                };
                Vec2::new(m.x + s.x * xi.x, m.y + s.y * xi.y)
            };
        }
        self.config.plant.limit(self.previous, &mut self.candidate);
    }

    /// Keeps the iteration's best elite if it beats the best so far, then refits.
    fn end_iteration(&mut self, feasible_mode: bool, best: &mut Best<K>) {
        if let Some((key, inputs)) = self.elites.best() {
            let better = match (feasible_mode, best.feasible) {
                (true, false) => true,
                (false, true) => false,
                _ => !best.have || key < best.key,
            };
            if better {
                best.feasible = feasible_mode;
                best.key = key;
                best.inputs = *inputs;
                best.have = true;
            }
        }
        self.refit(self.config.cem, self.config.plant, feasible_mode);
    }

    /// Evaluates the chosen plan fully, for the figures the caller logs, and stores it.
    ///
    /// With [`PlanChoice::Mean`] or [`PlanChoice::EliteMean`] the mean is made admissible,
    /// rolled out and fully evaluated; it replaces the best plan only when it is feasible.
    fn finish(
        &mut self,
        robot: Pose,
        goal: Vec2,
        ctx: &RiskContext,
        predictions: &Predictions<P, K>,
        best: &Best<K>,
    ) -> &Plan<K> {
        let cfg = self.config;
        let peds = predictions.steps();
        let mean = match cfg.cem.choice {
            PlanChoice::BestSample => None,
            PlanChoice::Mean => Some(self.mean),
            PlanChoice::EliteMean => self.elite_mean_ok.then_some(self.elite_mean),
        };
        if let Some(mut inputs) = mean {
            cfg.plant.limit(self.previous, &mut inputs);
            cfg.plant.rollout(robot, &inputs, &mut self.positions);
            let summary = cem::risk_summary(ctx, &self.positions, peds);
            let feasible = summary.max_risk <= 0.0;
            if feasible || (!best.feasible && summary.score <= best.key) {
                return self.store(robot, goal, &inputs, feasible, summary, best.feasible_count);
            }
        }
        cfg.plant.rollout(robot, &best.inputs, &mut self.positions);
        let summary = cem::risk_summary(ctx, &self.positions, peds);
        let inputs = best.inputs;
        self.store(
            robot,
            goal,
            &inputs,
            best.feasible,
            summary,
            best.feasible_count,
        )
    }

    /// Stores the plan `inputs` (whose positions are in `self.positions`) as the step's result.
    fn store(
        &mut self,
        robot: Pose,
        goal: Vec2,
        inputs: &[Vec2; K],
        feasible: bool,
        summary: cem::RiskSummary,
        feasible_count: u32,
    ) -> &Plan<K> {
        let cfg = self.config;
        self.plan = Plan {
            control: inputs[0],
            inputs: *inputs,
            positions: self.positions,
            status: if feasible {
                Status::Feasible
            } else {
                Status::NoFeasibleSample
            },
            cost: cem::trajectory_cost(&cfg.cost, robot.position, goal, inputs, &self.positions),
            max_risk: summary.max_risk,
            risk_score: summary.score,
            feasible_candidates: feasible_count,
        };
        self.previous = inputs[0];
        self.has_plan = true;
        &self.plan
    }

    /// Refits the sampling distribution to the elites (DESIGN §1.7 step 4).
    ///
    /// The elites are summed in increasing candidate index, so the result depends only on
    /// which candidates are elite, not on the order they were offered in (a backend that skips
    /// candidates which cannot be elite gives the same bits).
    ///
    /// The unsmoothed elite mean is kept for [`PlanChoice::EliteMean`] when the elites were
    /// feasible (`feasible_mode`).
    fn refit(&mut self, cem_cfg: CemConfig, plant: Plant, feasible_mode: bool) {
        let order = self.elites.index_order();
        let all = self.elites.inputs();
        let n = all.len();
        if n == 0 {
            self.elite_mean_ok = false;
            return;
        }
        self.elite_mean_ok = feasible_mode;
        let elites = || order[..n].iter().filter_map(|&s| all.get(s));
        let a = cem_cfg.smoothing;
        let inv_n = 1.0 / n as f32;
        for k in 0..K {
            let mut sum = Vec2::ZERO;
            for e in elites() {
                sum += e[k];
            }
            let me = sum * inv_n;
            self.elite_mean[k] = me;
            let (mut vx, mut vy) = (0.0f32, 0.0f32);
            if n > 1 {
                for e in elites() {
                    let d = e[k] - me;
                    vx += d.x * d.x;
                    vy += d.y * d.y;
                }
                let inv = 1.0 / (n - 1) as f32;
                vx *= inv;
                vy *= inv;
            }
            let m = self.mean[k];
            self.mean[k] = plant.project(Vec2::new(
                a * m.x + (1.0 - a) * me.x,
                a * m.y + (1.0 - a) * me.y,
            ));
            self.std[k] = Vec2::new(
                libm::fmaxf(cem_cfg.std_min, libm::sqrtf(vx)),
                libm::fmaxf(cem_cfg.std_min, libm::sqrtf(vy)),
            );
        }
    }
}

/// The best plan over the iterations of one step.
struct Best<const K: usize> {
    feasible: bool,
    key: f32,
    have: bool,
    inputs: [Vec2; K],
    feasible_count: u32,
}

impl<const K: usize> Best<K> {
    fn new() -> Self {
        Self {
            feasible: false,
            key: f32::INFINITY,
            have: false,
            inputs: [Vec2::ZERO; K],
            feasible_count: 0,
        }
    }
}

/// The selection rule of DESIGN §1.7 step 3 for one fully evaluated candidate, in index order:
/// until the first feasible candidate, elites are ranked by risk score; at the first feasible
/// one the set is cleared and from then on only feasible candidates enter, ranked by cost.
/// Streaming this way gives the same elites as selecting over the whole batch.
fn select<const E: usize, const K: usize>(
    elites: &mut EliteSet<E, K>,
    feasible_mode: &mut bool,
    best: &mut Best<K>,
    index: u32,
    inputs: &[Vec2; K],
    ev: Evaluation,
) {
    let feasible = ev.max_risk <= 0.0;
    if feasible {
        best.feasible_count = best.feasible_count.saturating_add(1);
        if !*feasible_mode {
            *feasible_mode = true;
            elites.clear();
        }
        elites.offer(ev.cost, index, inputs);
    } else if !*feasible_mode {
        elites.offer(ev.score, index, inputs);
    }
}

/// One control step's problem, as a [`BatchEvaluator`] needs it.
#[derive(Clone, Copy, Debug)]
pub struct Problem<'a, const K: usize, const P: usize> {
    /// Robot position `p[0]`.
    pub robot: Vec2,
    /// Robot heading `θ[0]` (rad; only a differential-drive plant reads it).
    pub heading: f32,
    /// Goal `g`.
    pub goal: Vec2,
    /// Pedestrian moments on the controller grid.
    pub predictions: &'a Predictions<P, K>,
    /// Risk model, radius, per-pair `ε` and discount.
    pub risk: RiskContext,
    /// The plant.
    pub plant: Plant,
    /// Cost weights.
    pub cost: CostWeights,
    /// Candidates per iteration (`N`).
    pub candidates: usize,
}

impl<const K: usize, const P: usize> Problem<'_, K, P> {
    /// The robot's pose `(robot, heading)`.
    pub fn pose(&self) -> Pose {
        Pose {
            position: self.robot,
            heading: self.heading,
        }
    }

    /// Full evaluation of one candidate: rollout, cost (DESIGN §1.6) and risk summary
    /// ([`cem::risk_summary`]). This is the reference a batch backend must reproduce;
    /// `positions` receives `p[1..=K]`.
    pub fn evaluate(&self, inputs: &[Vec2; K], positions: &mut [Vec2; K]) -> Evaluation {
        self.plant.rollout(self.pose(), inputs, positions);
        let cost = cem::trajectory_cost(&self.cost, self.robot, self.goal, inputs, positions);
        let s = cem::risk_summary(&self.risk, positions, self.predictions.steps());
        Evaluation {
            cost,
            max_risk: s.max_risk,
            score: s.score,
        }
    }
}

/// A backend that evaluates whole batches of candidates (for example on a GPU).
///
/// Per control step: [`Self::begin`] once, then for each CEM iteration [`Self::push`] for
/// candidates `0..N` in order and one [`Self::evaluate`]. An exact backend reports, for every
/// candidate, the numbers of [`Problem::evaluate`] (cost of DESIGN §1.6, the maximum risk and risk
/// score of [`cem::risk_summary`]). A backend may skip candidates that cannot be elite (for a
/// GPU-side reduction), but must visit the others in increasing index order.
pub trait BatchEvaluator<const K: usize, const P: usize> {
    /// The backend's error.
    type Error;
    /// Starts a control step with its problem data.
    fn begin(&mut self, problem: &Problem<'_, K, P>) -> Result<(), Self::Error>;
    /// Stores candidate `index`'s inputs `u[0..K]`.
    fn push(&mut self, index: u32, inputs: &[Vec2; K]);
    /// Evaluates the pushed candidates and calls `visit(index, inputs, evaluation)` for them in
    /// increasing index order.
    fn evaluate(
        &mut self,
        visit: &mut dyn FnMut(u32, &[Vec2; K], Evaluation),
    ) -> Result<(), Self::Error>;
}

/// Why a batched step failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StepError<B> {
    /// Invalid input.
    Input(InputError),
    /// The backend failed.
    Backend(B),
}

impl<B: core::fmt::Display> core::fmt::Display for StepError<B> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Input(e) => write!(f, "{e}"),
            Self::Backend(e) => write!(f, "backend: {e}"),
        }
    }
}

impl<B: core::fmt::Debug + core::fmt::Display> core::error::Error for StepError<B> {}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamics::{InputBound, SingleIntegrator};

    /// Fuzz regression (fuzz/regressions/controller_step): a bound so small that `u_max²` is
    /// subnormal cannot be projected exactly, so the configuration rejects it.
    #[test]
    fn tiny_input_bound_is_rejected() {
        let mut c = ControllerConfig::PAPER;
        let mut plant = SingleIntegrator::PAPER;
        plant.bound = InputBound::Norm(1.0e-20);
        c.plant = Plant::SingleIntegrator(plant);
        assert_eq!(
            c.validate(),
            Err(InputError::InvalidConfig {
                field: "plant.bound"
            })
        );
        plant.bound = InputBound::Norm(1.0e-6);
        c.plant = Plant::SingleIntegrator(plant);
        c.cem.std_min = 1.0e-6;
        assert_eq!(c.validate(), Ok(()));
    }
}
