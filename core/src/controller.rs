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
//! Early exits only lower the risk count, and none changes a plan: a candidate that cannot
//! enter a full feasible elite set is not risk-checked; a feasibility check tests first the
//! pair that made the last candidate infeasible and stops at the first violated pair; pairs
//! beyond the conservative distance of [`crate::risk::safe_distance_squared`] cost one
//! comparison, and pairs that no reachable position comes within it of are not in the screen
//! at all ([`cem::Screen`], [`cem::Reach`]); while no candidate is feasible, a candidate's risk
//! evaluation stops once its score provably cannot get below the worst of a full elite set
//! ([`cem::risk_summary_below`]). `tests/tests/work_bound.rs` counts rollouts and draws.
//!
//! Candidates are drawn, made admissible, rolled out and costed in blocks of eight on 64-bit
//! targets (structure of arrays, so that square roots and divisions of different candidates
//! run side by side) and then selected one by one in index order, which makes the plan
//! independent of the block size (one candidate per block on 32-bit targets).

use rand_core::Rng;

use crate::cem::{self, CemConfig, EliteSet, Evaluation, PlanChoice, Reach, RiskContext};
use crate::cost::CostWeights;
use crate::dynamics::{Dynamics, Plant, Pose};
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
    screen: cem::Screen<K, P>,
    plan: Plan<K>,
    has_plan: bool,
}

/// The configuration of the paper: horizon 40 (4 s), 400 samples, 40 elites, up to 16
/// pedestrians.
pub type PaperController = Controller<40, 400, 40, 16>;

/// Predictions sized for [`PaperController`].
pub type PaperPredictions = Predictions<16, 40>;

impl<const K: usize, const N: usize, const E: usize, const P: usize> Controller<K, N, E, P> {
    /// A controller with a validated configuration. `K`, `N` and `E` must be at least 1, `P` at
    /// most 255 (the feasibility screen counts a step's pedestrians in a byte), and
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
        if P > 255 {
            return Err(InputError::InvalidConfig { field: "P" });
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
            screen: cem::Screen::new(),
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
        // The candidates' working storage lives on the stack for the step only (on a 32-bit
        // MCU about `4·K·4` bytes for the block and as much for the lane), not in the
        // controller, whose size is RAM for as long as it lives.
        let mut w = Work::new();
        for _ in 0..cfg.cem.iterations {
            self.elites.clear();
            let mut feasible_mode = false;
            let mut c0 = 0;
            while c0 < N {
                let len = self.next_block(&mut w.block, c0, keep, rng, Some((robot, goal)));
                for j in 0..len {
                    let cost = w.block.cost[j];
                    let index = (c0 + j) as u32;
                    if feasible_mode {
                        if !self.elites.accepts(cost) {
                            continue;
                        }
                        w.load_lane(j);
                        if self.screen.is_feasible(&ctx, &w.positions, peds) {
                            best.feasible_count = best.feasible_count.saturating_add(1);
                            self.elites.offer(cost, index, &w.candidate);
                        }
                        continue;
                    }
                    w.load_lane(j);
                    // A full set of infeasible elites: a candidate whose score cannot get below
                    // the worst one is dropped as soon as that is certain (it is infeasible,
                    // so it could only have entered by score).
                    let cutoff = self.elites.worst_key().unwrap_or(f32::INFINITY);
                    let Some(summary) =
                        self.screen
                            .risk_summary_below(&ctx, &w.positions, peds, cutoff)
                    else {
                        continue;
                    };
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
                        &w.candidate,
                        ev,
                    );
                }
                c0 += len;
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
        let mut w = Work::new();
        for _ in 0..cfg.cem.iterations {
            let mut c0 = 0;
            while c0 < N {
                let len = self.next_block(&mut w.block, c0, keep, rng, None);
                for j in 0..len {
                    w.load_lane(j);
                    backend.push((c0 + j) as u32, &w.candidate);
                }
                c0 += len;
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
        let reach = Reach {
            origin: robot.position,
            step: self.config.plant.dt() * self.config.plant.speed_bound(),
        };
        self.screen.build(&ctx, predictions.steps(), Some(&reach));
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
        crate::geom::sqrtf(1.0 - beta * beta)
    }

    /// Draws candidates `c0..c0 + len` into the lanes of `b`: `m` for candidate 0,
    /// else `m + s ⊙ ξ` with `ξ` from two standard normals per step, candidate after candidate
    /// and step after step (one pair each, [`Normal::sample_pairs`], so the generator's stream is
    /// what it was before candidates were drawn in blocks, and does not depend on the block
    /// size).
    ///
    /// With a noise correlation `β > 0` the normals are filtered,
    /// `ξ_k = β ξ_{k−1} + √(1−β²) η_k` ([`CemConfig::noise_correlation`]); the draws are the
    /// same. `keep` is [`Self::noise_keep`], computed once per step. [`Self::next_block`]
    /// then makes the inputs admissible.
    fn draw_block<G: Rng + ?Sized>(
        &self,
        b: &mut Block<K>,
        c0: usize,
        len: usize,
        keep: f32,
        rng: &mut G,
    ) {
        let beta = self.config.cem.noise_correlation;
        for j in 0..len.min(LANES) {
            if c0 + j == 0 {
                continue;
            }
            self.normal.sample_pairs(rng, K, |k, x, y| {
                (b.ux[k][j], b.uy[k][j]) = (x, y);
            });
        }
        // The normals η become inputs, lane by lane: ξ_k filtered, u_k = m_k + s_k ⊙ ξ_k.
        let (mut xi_x, mut xi_y) = ([0.0f32; LANES], [0.0f32; LANES]);
        for k in 0..K {
            let (m, s) = (self.mean[k], self.std[k]);
            for j in 0..LANES {
                let (eta_x, eta_y) = (b.ux[k][j], b.uy[k][j]);
                if beta == 0.0 || k == 0 {
                    (xi_x[j], xi_y[j]) = (eta_x, eta_y);
                } else {
                    xi_x[j] = beta * xi_x[j] + keep * eta_x;
                    xi_y[j] = beta * xi_y[j] + keep * eta_y;
                }
                b.ux[k][j] = m.x + s.x * xi_x[j];
                b.uy[k][j] = m.y + s.y * xi_y[j];
            }
        }
        if c0 == 0 {
            for k in 0..K {
                b.ux[k][0] = self.mean[k].x;
                b.uy[k][0] = self.mean[k].y;
            }
        }
    }

    /// Draws the block of candidates from `c0` on ([`Self::draw_block`]) and makes their inputs
    /// admissible ([`crate::dynamics::Dynamics::limit`] from the previous input); with
    /// `Some((robot, goal))` also rolls them out from `robot` and costs them (DESIGN §1.6, the
    /// operations of [`Plant::rollout`] and [`cem::trajectory_cost`]), which a batched step
    /// leaves to its backend. Returns how many lanes the block holds (`LANES`, fewer at the
    /// end).
    fn next_block<G: Rng + ?Sized>(
        &self,
        b: &mut Block<K>,
        c0: usize,
        keep: f32,
        rng: &mut G,
        evaluate: Option<(Pose, Vec2)>,
    ) -> usize {
        let len = LANES.min(N.saturating_sub(c0));
        self.draw_block(b, c0, len, keep, rng);
        let (prev, cost) = (self.previous, self.config.cost);
        match (self.config.plant, evaluate) {
            (Plant::SingleIntegrator(p), None) => b.limit(&p, prev),
            (Plant::DiffDrive(p), None) => b.limit(&p, prev),
            (Plant::SingleIntegrator(p), Some((robot, goal))) => {
                b.evaluate(&p, robot, prev, &cost, goal)
            }
            (Plant::DiffDrive(p), Some((robot, goal))) => b.evaluate(&p, robot, prev, &cost, goal),
        }
        len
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
        let mut positions = [Vec2::ZERO; K];
        if let Some(mut inputs) = mean {
            cfg.plant.limit(self.previous, &mut inputs);
            cfg.plant.rollout(robot, &inputs, &mut positions);
            let summary = cem::risk_summary(ctx, &positions, peds);
            let feasible = summary.max_risk <= 0.0;
            if feasible || (!best.feasible && summary.score <= best.key) {
                let count = best.feasible_count;
                return self.store(robot, goal, (&inputs, &positions), feasible, summary, count);
            }
        }
        cfg.plant.rollout(robot, &best.inputs, &mut positions);
        let summary = cem::risk_summary(ctx, &positions, peds);
        let inputs = best.inputs;
        self.store(
            robot,
            goal,
            (&inputs, &positions),
            best.feasible,
            summary,
            best.feasible_count,
        )
    }

    /// Stores the plan `inputs`, with its `positions`, as the step's result.
    fn store(
        &mut self,
        robot: Pose,
        goal: Vec2,
        (inputs, positions): (&[Vec2; K], &[Vec2; K]),
        feasible: bool,
        summary: cem::RiskSummary,
        feasible_count: u32,
    ) -> &Plan<K> {
        let cfg = self.config;
        self.plan = Plan {
            control: inputs[0],
            inputs: *inputs,
            positions: *positions,
            status: if feasible {
                Status::Feasible
            } else {
                Status::NoFeasibleSample
            },
            cost: cem::trajectory_cost(&cfg.cost, robot.position, goal, inputs, positions),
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
                libm::fmaxf(cem_cfg.std_min, crate::geom::sqrtf(vx)),
                libm::fmaxf(cem_cfg.std_min, crate::geom::sqrtf(vy)),
            );
        }
    }
}

/// Candidates per block on 64-bit targets, where evaluating several candidates side by side
/// lets the processor overlap (and the compiler vectorise) their independent square roots and
/// divisions; one on 32-bit microcontrollers, which gain nothing from it and keep the RAM.
/// Plans do not depend on it: lanes never interact, and selection visits candidates in index
/// order.
const LANES: usize = if cfg!(target_pointer_width = "64") {
    8
} else {
    1
};

/// A block of candidates in structure-of-arrays form: lane `j` is candidate `c0 + j`, with its
/// inputs `u[k]` and positions `p[k+1]` at `[k][j]` and its cost.
#[derive(Clone, Debug)]
struct Block<const K: usize> {
    ux: [[f32; LANES]; K],
    uy: [[f32; LANES]; K],
    px: [[f32; LANES]; K],
    py: [[f32; LANES]; K],
    cost: [f32; LANES],
}

impl<const K: usize> Block<K> {
    const fn new() -> Self {
        Self {
            ux: [[0.0; LANES]; K],
            uy: [[0.0; LANES]; K],
            px: [[0.0; LANES]; K],
            py: [[0.0; LANES]; K],
            cost: [0.0; LANES],
        }
    }

    /// Every lane's inputs made admissible in place, `u[k] = limit_step(u[k−1], u[k])` with
    /// `u[−1] = prev` (the operations of [`Dynamics::limit`], so the same bits).
    fn limit<D: Dynamics>(&mut self, plant: &D, prev: Vec2) {
        let (mut last_x, mut last_y) = ([prev.x; LANES], [prev.y; LANES]);
        for (ux, uy) in self.ux.iter_mut().zip(self.uy.iter_mut()) {
            plant.limit_lanes(&last_x, &last_y, ux, uy);
            (last_x, last_y) = (*ux, *uy);
        }
    }

    /// Every lane: the inputs made admissible in place as [`Self::limit`] does, then rolled
    /// out from `start` (`x[k+1] = f(x[k], u[k])`, [`crate::cem::rollout`]) and costed,
    /// `J = Σ_{k=0}^{K−1} γ^k [q|p_k − g|² + r|u_k|²] + q_K|p_K − g|²` summed in `k` order with
    /// [`CostWeights::stage`] and [`CostWeights::terminal`] (the operations of
    /// [`cem::trajectory_cost`], so the same bits). Limit, rollout and cost share one pass over
    /// the steps: as two passes (limit, then the rest) the streaming step took 8–14 % longer.
    fn evaluate<D: Dynamics>(
        &mut self,
        plant: &D,
        start: Pose,
        prev: Vec2,
        w: &CostWeights,
        goal: Vec2,
    ) {
        let (mut last_x, mut last_y) = ([prev.x; LANES], [prev.y; LANES]);
        let mut state = [plant.state(start); LANES];
        let mut pos = [start.position; LANES];
        let mut cost = [0.0f32; LANES];
        let mut g = 1.0f32;
        for k in 0..K {
            plant.limit_lanes(&last_x, &last_y, &mut self.ux[k], &mut self.uy[k]);
            (last_x, last_y) = (self.ux[k], self.uy[k]);
            for j in 0..LANES {
                let u = Vec2::new(self.ux[k][j], self.uy[k][j]);
                cost[j] += g * w.stage(pos[j], u, goal);
                state[j] = plant.step(state[j], u);
                let p = plant.position(state[j]);
                pos[j] = p;
                self.px[k][j] = p.x;
                self.py[k][j] = p.y;
            }
            g *= w.discount;
        }
        for j in 0..LANES {
            self.cost[j] = cost[j] + w.terminal(pos[j], goal);
        }
    }
}

/// A step's working storage for its candidates: the block, and one lane of it as the
/// `[Vec2; K]` arrays that selection, the risk checks and the elite set take.
struct Work<const K: usize> {
    block: Block<K>,
    candidate: [Vec2; K],
    positions: [Vec2; K],
}

impl<const K: usize> Work<K> {
    fn new() -> Self {
        Self {
            block: Block::new(),
            candidate: [Vec2::ZERO; K],
            positions: [Vec2::ZERO; K],
        }
    }

    /// Copies lane `j` of the block into `candidate` and `positions`.
    fn load_lane(&mut self, j: usize) {
        let b = &self.block;
        for k in 0..K {
            self.candidate[k] = Vec2::new(b.ux[k][j], b.uy[k][j]);
            self.positions[k] = Vec2::new(b.px[k][j], b.py[k][j]);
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
    use crate::cost::CostWeights;
    use crate::dynamics::{InputBound, SingleIntegrator};

    /// The block's lanes against the scalar reference, bit for bit: `Plant::limit` (for the
    /// fused pass and for `Block::limit` alone), then
    /// `Plant::rollout` and `cem::trajectory_cost` on each lane's inputs, for the paper's plant,
    /// the acceleration-limited default, the box bound and the unicycle, with inputs inside
    /// and outside the bounds.
    #[test]
    fn block_lanes_equal_the_scalar_rollout_and_cost() {
        use crate::dynamics::DiffDrive;
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut uni = |lo: f32, hi: f32| {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            lo + (hi - lo) * ((seed >> 40) as f32 / (1u64 << 24) as f32)
        };
        let mut boxed = SingleIntegrator::PAPER;
        boxed.bound = InputBound::Box(1.5);
        let plants = [
            Plant::PAPER,
            Plant::default(),
            Plant::SingleIntegrator(boxed),
            Plant::DiffDrive(DiffDrive::default()),
        ];
        let cost = CostWeights::PAPER;
        for plant in plants {
            for _ in 0..50 {
                let start = Pose {
                    position: Vec2::new(uni(-5.0, 5.0), uni(-5.0, 5.0)),
                    heading: uni(-3.0, 3.0),
                };
                let goal = Vec2::new(uni(-5.0, 5.0), uni(-5.0, 5.0));
                let prev = plant.project(Vec2::new(uni(-3.0, 3.0), uni(-3.0, 3.0)));
                let mut block = Block::<12>::new();
                for k in 0..12 {
                    for j in 0..LANES {
                        block.ux[k][j] = uni(-4.0, 4.0);
                        block.uy[k][j] = uni(-4.0, 4.0);
                    }
                }
                let drawn = block.clone();
                // The batched step's limit alone, and the streaming step's fused pass.
                let mut limited = block.clone();
                match plant {
                    Plant::SingleIntegrator(p) => {
                        limited.limit(&p, prev);
                        block.evaluate(&p, start, prev, &cost, goal);
                    }
                    Plant::DiffDrive(p) => {
                        limited.limit(&p, prev);
                        block.evaluate(&p, start, prev, &cost, goal);
                    }
                }
                for j in 0..LANES {
                    let mut inputs: [Vec2; 12] =
                        core::array::from_fn(|k| Vec2::new(drawn.ux[k][j], drawn.uy[k][j]));
                    plant.limit(prev, &mut inputs);
                    let mut positions = [Vec2::ZERO; 12];
                    plant.rollout(start, &inputs, &mut positions);
                    let want =
                        cem::trajectory_cost(&cost, start.position, goal, &inputs, &positions);
                    for k in 0..12 {
                        assert_eq!(inputs[k], Vec2::new(block.ux[k][j], block.uy[k][j]));
                        assert_eq!(inputs[k], Vec2::new(limited.ux[k][j], limited.uy[k][j]));
                        assert_eq!(positions[k], Vec2::new(block.px[k][j], block.py[k][j]));
                    }
                    assert_eq!(
                        want.to_bits(),
                        block.cost[j].to_bits(),
                        "{plant:?} lane {j}"
                    );
                }
            }
        }
    }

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
