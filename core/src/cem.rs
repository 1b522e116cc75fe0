//! Constrained cross-entropy method (DESIGN §1.7, the paper's Algorithm 1): candidate
//! evaluation and the bounded, streaming elite set.
//!
//! Candidates are generated, evaluated and either kept in an [`EliteSet`] of capacity `E` or
//! dropped, so the working memory is `O(E·K + P·K)` whatever the number of samples `N`.

use crate::cost::CostWeights;
use crate::dynamics::Dynamics;
use crate::geom::{Sym2, Vec2};
use crate::moments::Moments;
use crate::risk::{self, RiskModel};

/// Which plan a control step returns (and whose first input is applied).
///
/// Only the choice among plans changes: every plan returned as [`crate::Status::Feasible`]
/// satisfies the risk constraint, whichever rule picked it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlanChoice {
    /// The lowest-cost feasible candidate of all iterations, else the lowest risk score (the
    /// paper's Algorithm 1). Its first input is one sample of the CEM distribution, so it
    /// carries that distribution's noise from step to step.
    BestSample,
    /// The sampling distribution's mean after the last refit, made admissible
    /// ([`crate::dynamics::Dynamics::limit`]) and evaluated once more, when it is feasible;
    /// else [`PlanChoice::BestSample`]'s plan.
    Mean,
    /// The mean of the last iteration's elites (unsmoothed), made admissible and evaluated once
    /// more, when that iteration had feasible elites and the mean is feasible; else
    /// [`PlanChoice::BestSample`]'s plan.
    EliteMean,
}

/// Settings of the cross-entropy iterations.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CemConfig {
    /// Iterations `I` per control step (paper: 5).
    pub iterations: usize,
    /// Smoothing `α` of the mean update `m ← α m + (1 − α) m_elite` (0.8, from the reference
    /// code; the paper is silent). `0 ≤ α < 1`. The standard deviation is refit to the elites'
    /// without smoothing, `s ← max(s_min, s_elite)`: the reference also smooths its variance
    /// with `α`, which keeps `s` above 1 m/s after five iterations and leaves the first input
    /// of the best elite mostly noise (a robot with no pedestrians around then wanders up to
    /// 0.5 m off the straight line; refit without smoothing, about 0.1 m).
    pub smoothing: f32,
    /// Floor `s_min > 0` of the sampling standard deviation (m/s), so one elite cannot collapse
    /// the distribution.
    pub std_min: f32,
    /// Start each step from the previous plan shifted by one step (its last input repeated)
    /// instead of zero. The reference code starts from zero.
    pub warm_start: bool,
    /// Which plan the step returns.
    pub choice: PlanChoice,
    /// Time correlation `β ∈ [0, 1)` of the sampling noise: per axis
    /// `ξ_0 = η_0`, `ξ_k = β ξ_{k−1} + √(1−β²) η_k` with `η_k ~ N(0, 1)` independent, so each
    /// `ξ_k ~ N(0, 1)` and `corr(ξ_j, ξ_k) = β^|j−k|` (an AR(1) process: a candidate's
    /// deviation from the mean persists for about `1/(1−β)` steps, as sustained manoeuvres
    /// do). `0` (the paper's): white noise.
    pub noise_correlation: f32,
}

impl CemConfig {
    /// The settings of the paper's controller as this project has run it since its first
    /// release: `I = 5`, `α = 0.8`, `s_min = 0.05 m/s`, warm start on, the best sample applied.
    pub const PAPER: Self = Self {
        iterations: 5,
        smoothing: 0.8,
        std_min: 0.05,
        warm_start: true,
        choice: PlanChoice::BestSample,
        noise_correlation: 0.0,
    };
}

impl Default for CemConfig {
    /// The smooth controller's: [`CemConfig::PAPER`] with [`PlanChoice::Mean`] and noise
    /// correlation `β = 0.9` (chosen by measurement, docs/motion.md).
    fn default() -> Self {
        Self {
            choice: PlanChoice::Mean,
            noise_correlation: 0.9,
            ..Self::PAPER
        }
    }
}

/// Rolls out `x[k+1] = f(x[k], u[k])` from `x0`; `positions[k]` receives the position of
/// `x[k+1]`.
pub fn rollout<D: Dynamics>(plant: &D, x0: D::State, inputs: &[Vec2], positions: &mut [Vec2]) {
    let mut x = x0;
    for (u, out) in inputs.iter().zip(positions.iter_mut()) {
        x = plant.step(x, *u);
        *out = plant.position(x);
    }
}

/// The cost of DESIGN §1.6 for inputs `u[0..K]` and the positions `p[1..=K]` they produce:
/// `J = Σ_{k=0}^{K−1} γ^k [q|p_k − g|² + r|u_k|²] + q_K|p_K − g|²` (summed in `k` order).
pub fn trajectory_cost(
    w: &CostWeights,
    p0: Vec2,
    goal: Vec2,
    inputs: &[Vec2],
    positions: &[Vec2],
) -> f32 {
    let mut j = 0.0f32;
    let mut g = 1.0f32;
    let mut p = p0;
    for (u, next) in inputs.iter().zip(positions.iter()) {
        j += g * w.stage(p, *u, goal);
        g *= w.discount;
        p = *next;
    }
    j + w.terminal(p, goal)
}

/// Risk of a whole plan: the largest constraint value over steps and pedestrians, and the risk
/// score `Σ_{k=1}^{K} γ^k max_i DR-CVaR_i^k` (paper eq. 11). A step without pedestrians counts
/// as `−1` (the value of a pedestrian with zero covariance).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RiskSummary {
    /// `max_{i,k}` of the constraint value; the plan is feasible iff this is `≤ 0`.
    pub max_risk: f32,
    /// The discounted risk score the CEM ranks infeasible candidates by.
    pub score: f32,
}

/// Common parameters of the risk evaluation of one control step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RiskContext {
    /// The risk model.
    pub model: RiskModel,
    /// Collision radius `r_c` (m).
    pub collision_radius: f32,
    /// Per-pair level (ε after the allocation of DESIGN §1.5).
    pub epsilon: f32,
    /// Discount `γ` of the risk score.
    pub discount: f32,
}

/// Full risk evaluation of positions `p[1..=K]` against `predictions[i][k]` (pedestrian `i` at
/// `p[k+1]`), see [`RiskSummary`] and [`risk::evaluate`].
pub fn risk_summary<const K: usize>(
    ctx: &RiskContext,
    positions: &[Vec2; K],
    predictions: &[[Moments; K]],
) -> RiskSummary {
    match risk_summary_below(ctx, positions, predictions, f32::INFINITY) {
        Some(s) => s,
        // Not reached: with an infinite cutoff the evaluation never stops early.
        None => RiskSummary {
            max_risk: f32::INFINITY,
            score: f32::INFINITY,
        },
    }
}

/// [`risk_summary`], or `None` once the plan is known to be infeasible with a risk score of at
/// least `cutoff` (so it cannot enter a full elite set whose worst score is `cutoff`).
///
/// The bound is exact in `f32`: every step's term `max_i DR-CVaR_i^k` is at least `−1` (the
/// maximum starts there), so each remaining summand `fl(γ^k·max)` is at least `−γ^k`, and
/// `f32` addition is monotone; adding `−γ^k` for the remaining steps to the partial score, in
/// the same order and with the same `γ^k`, gives a lower bound of the final score. It is
/// checked every fourth step once a step has been infeasible.
pub fn risk_summary_below<const K: usize>(
    ctx: &RiskContext,
    positions: &[Vec2; K],
    predictions: &[[Moments; K]],
    cutoff: f32,
) -> Option<RiskSummary> {
    summary_below(
        ctx,
        positions,
        cutoff,
        |p, k| step_max_risk(ctx, p, predictions, k),
        |_| -1.0,
    )
}

/// The loop of [`risk_summary_below`] over steps, given `step_max(p, k)`, the step's
/// `max_i DR-CVaR_i^k` at position `p`, and `floor(k)`, a lower bound of it for every position
/// the plan may have (`−1` always is one: the maximum starts there), which the early exit
/// assumes for the steps not yet evaluated (`h·floor ≤ h·step_max` for `h > 0`, and `f32`
/// addition is monotone).
#[inline]
fn summary_below<const K: usize>(
    ctx: &RiskContext,
    positions: &[Vec2; K],
    cutoff: f32,
    mut step_max: impl FnMut(Vec2, usize) -> f32,
    floor: impl Fn(usize) -> f32,
) -> Option<RiskSummary> {
    let mut max_risk = -1.0f32;
    let mut score = 0.0f32;
    let mut g = 1.0f32;
    for (k, p) in positions.iter().enumerate() {
        g *= ctx.discount;
        let step_max = step_max(*p, k);
        max_risk = risk::raise(max_risk, step_max);
        score += g * step_max;
        if max_risk > 0.0 && cutoff < f32::INFINITY && (k + 1) % 4 == 0 && k + 1 < K {
            let (mut lower, mut h) = (score, g);
            for j in k + 1..K {
                h *= ctx.discount;
                lower += h * floor(j);
            }
            if lower >= cutoff {
                return None;
            }
        }
    }
    Some(RiskSummary { max_risk, score })
}

/// `max_i` of the constraint value at step `k` (`−1` without pedestrians).
///
/// For [`RiskModel::Exact`] the root solve is paid only where it can matter: the exact value
/// never exceeds its ceiling, Cantelli's value in `f64` ([`risk::exact_ceiling`]), so the
/// pedestrian with the largest ceiling is solved first and any other whose ceiling does not
/// exceed the running maximum is skipped.
fn step_max_risk<const K: usize>(
    ctx: &RiskContext,
    p: Vec2,
    predictions: &[[Moments; K]],
    k: usize,
) -> f32 {
    let (rc, eps) = (ctx.collision_radius, ctx.epsilon);
    let mut step_max = -1.0f32;
    let at_k = predictions.iter().map(|ped| &ped[k]);
    if let Some(max) = risk::max_value(ctx.model, p, at_k, rc, eps, step_max) {
        return max;
    }
    if ctx.model != RiskModel::Exact {
        for ped in predictions {
            step_max = risk::raise(
                step_max,
                risk::evaluate(ctx.model, p, &ped[k], rc, eps).value,
            );
        }
        return step_max;
    }
    let ceiling = |ped: &[Moments; K]| risk::exact_ceiling(p, &ped[k], rc, eps).value;
    let mut first: Option<usize> = None;
    let mut t_first = f32::NEG_INFINITY;
    for (i, ped) in predictions.iter().enumerate() {
        let t = ceiling(ped);
        if t > t_first {
            (first, t_first) = (Some(i), t);
        }
    }
    let Some(first) = first else { return step_max };
    step_max = risk::raise(
        step_max,
        risk::evaluate(RiskModel::Exact, p, &predictions[first][k], rc, eps).value,
    );
    for (i, ped) in predictions.iter().enumerate() {
        if i != first && ceiling(ped) > step_max {
            step_max = risk::raise(
                step_max,
                risk::evaluate(RiskModel::Exact, p, &ped[k], rc, eps).value,
            );
        }
    }
    step_max
}

/// The most blocks of [`risk::MAX_VALUE_LANES`] pedestrians [`Screen::risk_summary_below`]
/// skips among: all of them, as the screen holds at most 255 pedestrians.
const MAX_BLOCKS: usize = 32;

/// The fewest pedestrians for which [`Screen::risk_summary_below`] skips blocks and assumes
/// floors: four blocks. With three (Zara1's crowd of 17 to 20), they did not pay for the
/// distances and the threshold computed for them: the closed loop's updates took longer.
const PRUNE_FROM: usize = 3 * risk::MAX_VALUE_LANES + 1;

/// Whether [`Screen::risk_summary_below`] assumes the floors for every crowd size (32-bit
/// MCUs: the Cortex-M4F's small step took 1.6 % more instructions without them) or only where
/// it also skips blocks (64-bit hosts, see [`PRUNE_FROM`]). Either way the result is the same.
const FLOORS_ALWAYS: bool = cfg!(target_pointer_width = "32");

/// The smallest of eight values, as a tree of `<` selections (vectorises; with a NaN among
/// them, the result may be NaN or the smallest number).
#[inline]
fn min_lanes(s: [f32; risk::MAX_VALUE_LANES]) -> f32 {
    let pick = |a: f32, b: f32| if b < a { b } else { a };
    let four: [f32; 4] = core::array::from_fn(|j| pick(s[j], s[j + 4]));
    let two = [pick(four[0], four[2]), pick(four[1], four[3])];
    pick(two[0], two[1])
}

/// The numbers the CEM needs of one candidate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Evaluation {
    /// Cost `J` (DESIGN §1.6).
    pub cost: f32,
    /// Largest constraint value over steps and pedestrians (feasible iff `≤ 0`).
    pub max_risk: f32,
    /// Risk score (paper eq. 11).
    pub score: f32,
}

/// Where the robot can be: every planned position `p[k+1]` lies within [`Reach::radius`]`(k)`
/// of `origin` (the robot's position now), so a pedestrian whose safe distance
/// ([`risk::safe_distance_squared`]) at step `k` lies beyond that disc is feasible for every
/// candidate and the [`Screen`] drops it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reach {
    /// The robot's position `p[0]`.
    pub origin: Vec2,
    /// A bound on the distance covered per step, `|p[k+1] − p[k]| ≤ step` (m): `Δt` times the
    /// plant's largest speed ([`crate::dynamics::Plant::speed_bound`]).
    pub step: f32,
}

impl Reach {
    /// `R_k = (k+1)·step·1.001 + (k+1)·10⁻⁶·(|origin|_∞ + (k+1)·step) + 10⁻³`: the distance
    /// `(k+1)·step` plus a margin for the rounding of the rollout's `k+1` additions in `f32`
    /// (each at most `2⁻²⁴` of the position's magnitude), eight times over.
    pub fn radius(&self, k: usize) -> f32 {
        let n = (k + 1) as f32;
        let travel = n * self.step;
        travel * 1.001 + n * 1.0e-6 * (self.origin.max_abs() + travel) + 1.0e-3
    }
}

/// The feasibility screen of one control step: for each step `k` the pedestrians' means and
/// safe squared distances ([`risk::safe_distance_squared`]) in structure-of-arrays form
/// (contiguous, so the distance test of a position against all of them vectorises), how many
/// of them a candidate could come within the safe distance of, and the pair that last made a
/// candidate infeasible, tested first.
///
/// A pair that [`Reach`] proves out of reach (no position the plant can reach at that step is
/// within its safe distance) gets the safe squared distance `−∞` and passes the test; the
/// pedestrians after the last pair in reach are not tested at all. The test skips, without a
/// square root, every pair whose position lies beyond the safe distance. None of this changes
/// a decision: a dropped or skipped pair is feasible, and feasibility is the conjunction over
/// pairs, whatever their order. At most 255 pedestrians (`P ≤ 255`, checked by
/// [`crate::Controller::new`]).
#[derive(Clone, Debug)]
pub struct Screen<const K: usize, const P: usize> {
    x: [[f32; P]; K],
    y: [[f32; P]; K],
    safe_r2: [[f32; P]; K],
    /// The largest covariance eigenvalue of step `k` over all its pedestrians
    /// ([`risk::Dominance`]'s `lambda`).
    lambda: [f32; K],
    /// One more than a lower bound of step `k`'s maximum over pedestrians for every position
    /// in reach ([`risk::value_floor`], at least `−1`; `−1` without a [`Reach`]). Stored plus
    /// one so that the screen starts as zeros: a `−1` initializer made `Controller::new` build
    /// a copy on the Cortex-M4's stack (1.5 KB more at construction). Adding and subtracting 1
    /// moves the bound by an ulp at most, far inside its margin.
    floor: [f32; K],
    /// A lower bound of the smallest covariance eigenvalue of step `k` over all its
    /// pedestrians ([`risk::value_floor_given`]'s `lambda_min`; 0 where not computed).
    lambda_min: [f32; K],
    /// One past the last pedestrian of step `k` in reach.
    len: [u8; K],
    /// Whether dropping plans by their floors at their positions has paid in
    /// [`Self::risk_summary_below`] since the screen was built: `+3` for a plan dropped, `−1`
    /// for one tried and kept, so it grows while more than a quarter are dropped. At `−32`
    /// (the floors are loose for this crowd) only every sixteenth plan is tried.
    credit: i8,
    /// Plans not tried since the credit ran out.
    passed: u8,
    /// `(k, slot)` of the pair that last made a candidate infeasible.
    last: Option<(usize, usize)>,
}

impl<const K: usize, const P: usize> Default for Screen<K, P> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const K: usize, const P: usize> Screen<K, P> {
    /// An empty screen (every candidate feasible).
    pub const fn new() -> Self {
        Self {
            x: [[0.0; P]; K],
            y: [[0.0; P]; K],
            safe_r2: [[0.0; P]; K],
            lambda: [0.0; K],
            floor: [0.0; K],
            lambda_min: [0.0; K],
            len: [0; K],
            credit: 0,
            passed: 0,
            last: None,
        }
    }

    /// Fills the screen for the first `min(P, 255)` pedestrians of `predictions`
    /// (`predictions[i][k]`, pedestrian `i` at `p[k+1]`), dropping the pairs `reach` proves
    /// out of reach (none with `reach = None`).
    pub fn build(
        &mut self,
        ctx: &RiskContext,
        predictions: &[[Moments; K]],
        reach: Option<&Reach>,
    ) {
        self.last = None;
        (self.credit, self.passed) = (0, 0);
        let n = predictions.len().min(P).min(255);
        // The eigenvalues and floors only where `risk_summary_below` reads them.
        let pruned = n >= PRUNE_FROM || FLOORS_ALWAYS;
        // The smallest eigenvalues only where `Self::floors_at` reads them.
        let near_floors = n >= PRUNE_FROM;
        for k in 0..K {
            let radius = reach.map(|r| (r.origin, r.radius(k)));
            let mut len = 0;
            let mut lambda_k = 0.0f32;
            let mut floor_k = -1.0f32;
            let mut lambda_min_k = f32::INFINITY;
            for (i, ped) in predictions[..n].iter().enumerate() {
                let m = &ped[k];
                let lambda = risk::largest_eigenvalue(m.cov);
                if pruned {
                    lambda_k = libm::fmaxf(lambda_k, lambda);
                }
                if near_floors {
                    lambda_min_k =
                        libm::fminf(lambda_min_k, risk::smallest_eigenvalue_below(m.cov, lambda));
                }
                let mut safe_r2 = risk::safe_distance_squared_of(
                    ctx.model,
                    lambda,
                    ctx.collision_radius,
                    ctx.epsilon,
                );
                if let Some((origin, r)) = radius {
                    // Every reachable p has |p − μ| ≥ |μ − origin| − r; with the margins the
                    // f32 test `|p − μ|² ≥ safe_r2` then holds (its rounding is a few 1e-7).
                    let dist = (m.mean - origin).norm();
                    // And |p − μ| ≤ |μ − origin| + r.
                    if pruned {
                        floor_k = libm::fmaxf(
                            floor_k,
                            risk::value_floor_of(
                                ctx.model,
                                m.cov,
                                lambda,
                                dist + r,
                                ctx.collision_radius,
                                ctx.epsilon,
                            ),
                        );
                    }
                    let safe = crate::geom::sqrtf(safe_r2);
                    if dist * (1.0 - 1.0e-5) >= r + safe * (1.0 + 1.0e-4) + 1.0e-4 {
                        safe_r2 = f32::NEG_INFINITY;
                    }
                }
                self.x[k][i] = m.mean.x;
                self.y[k][i] = m.mean.y;
                self.safe_r2[k][i] = safe_r2;
                if safe_r2 > f32::NEG_INFINITY {
                    len = i + 1;
                }
            }
            self.len[k] = len as u8;
            self.lambda[k] = lambda_k;
            self.floor[k] = floor_k + 1.0;
            self.lambda_min[k] = if near_floors { lambda_min_k } else { 0.0 };
        }
    }

    /// [`risk_summary_below`] of positions `p[1..=K]` against the `predictions` the screen was
    /// built from: the same result, bit for bit, or `None` for a plan that is infeasible with a
    /// score of at least `cutoff` (which no full elite set of that cutoff takes: below), with
    /// less work under the paper and tight models from 25 pedestrians on (`PRUNE_FROM`; on
    /// 32-bit MCUs the floors below are assumed for fewer too, `FLOORS_ALWAYS`).
    ///
    /// Each step's maximum over pedestrians evaluates the block of eight (in index order) with
    /// the nearest pedestrian first, then only the blocks whose smallest clearance
    /// [`risk::Dominance`] of the step's largest covariance eigenvalue does not cover at the
    /// maximum so far: every pedestrian of a skipped block has a value at most that
    /// maximum, so each step's maximum and the risk score are those of [`risk_summary_below`]
    /// (`f32` maximum is exact and does not depend on the order).
    ///
    /// The early exit assumes, for each step not yet evaluated, the screen's floor of that step
    /// ([`risk::value_floor`] of the pedestrian that gives the largest, for every position the
    /// [`Reach`] allows; `−1` without one) instead of `−1`, so it drops more candidates, and
    /// only ones [`risk_summary_below`] would have scored at least `cutoff`: the result is
    /// `None` or its summary, bit for bit.
    ///
    /// With a finite `cutoff`, where the skips run, the floors are first taken at the plan's
    /// own positions (each step's nearest pedestrian, `Self::floors_at`): a plan whose sum of
    /// them already proves it infeasible with a score of at least `cutoff` is dropped before
    /// any step is evaluated, and the early exit assumes them for the steps not yet
    /// evaluated. Again `None` only for such a plan, else the summary, bit for bit.
    pub fn risk_summary_below(
        &mut self,
        ctx: &RiskContext,
        positions: &[Vec2; K],
        predictions: &[[Moments; K]],
        cutoff: f32,
    ) -> Option<RiskSummary> {
        if self.prunes(ctx, predictions.len()) {
            let mut floors = [-1.0f32; K];
            if cutoff < f32::INFINITY && self.tries() {
                let (lower, top) = self.floors_at(ctx, positions, predictions.len(), &mut floors);
                if top > 0.0 && lower >= cutoff {
                    self.credit = self.credit.saturating_add(3).min(32);
                    return None;
                }
                self.credit = self.credit.saturating_sub(1).max(-32);
            } else {
                for (k, f) in floors.iter_mut().enumerate() {
                    *f = self.floor(k);
                }
            }
            summary_below(
                ctx,
                positions,
                cutoff,
                |p, k| self.step_max_risk(ctx, p, predictions, k),
                |k| floors[k],
            )
        } else if FLOORS_ALWAYS && matches!(ctx.model, RiskModel::Paper | RiskModel::Tight) {
            summary_below(
                ctx,
                positions,
                cutoff,
                |p, k| step_max_risk(ctx, p, predictions, k),
                |k| self.floor(k),
            )
        } else {
            // The code of the free function, unchanged: on a 64-bit host, with fewer than
            // `PRUNE_FROM` pedestrians the skips and the floors did not pay (see `PRUNE_FROM`).
            risk_summary_below(ctx, positions, predictions, cutoff)
        }
    }

    /// Each step's floor at the positions themselves, into `floors`: the larger of the
    /// screen's floor and [`risk::value_floor_given`] of the step's smallest eigenvalue bound at
    /// the distance of the nearest pedestrian (a lower bound of that pedestrian's value, so of
    /// the step's maximum), and their sum `Σ γ^k·floor_k` as [`summary_below`] sums the score
    /// (in the same order, with the same `γ^k`; each term at most the step's, so the sum at
    /// most the score: `f32` multiplication by `γ^k > 0` and addition are monotone), with the
    /// largest floor (`> 0`: the plan is infeasible).
    fn floors_at(
        &self,
        ctx: &RiskContext,
        positions: &[Vec2; K],
        n: usize,
        floors: &mut [f32; K],
    ) -> (f32, f32) {
        const C: usize = risk::MAX_VALUE_LANES;
        let n = n.min(P).min(255);
        let (mut lower, mut g, mut top) = (0.0f32, 1.0f32, -1.0f32);
        for (k, (p, floor)) in positions.iter().zip(floors.iter_mut()).enumerate() {
            g *= ctx.discount;
            let (xs, ys) = (&self.x[k][..n], &self.y[k][..n]);
            // The smallest squared distance, lane-wise over blocks of eight, then across. (The
            // distances of `step_max_risk`'s scan, in a loop of their own: computed per block
            // through one shared function, the worst-case bench took 13 to 26 % more
            // instructions.)
            let mut s = [f32::INFINITY; C];
            let (mut bx, mut by) = (xs, ys);
            while let (Some((cx, rx)), Some((cy, ry))) =
                (bx.split_first_chunk::<C>(), by.split_first_chunk::<C>())
            {
                for j in 0..C {
                    let (dx, dy) = (p.x - cx[j], p.y - cy[j]);
                    let d2 = dx * dx + dy * dy;
                    s[j] = if d2 < s[j] { d2 } else { s[j] };
                }
                (bx, by) = (rx, ry);
            }
            for ((s, x), y) in s.iter_mut().zip(bx).zip(by) {
                let (dx, dy) = (p.x - x, p.y - y);
                let d2 = dx * dx + dy * dy;
                *s = if d2 < *s { d2 } else { *s };
            }
            let near = risk::value_floor_given(
                ctx.model,
                self.lambda_min[k],
                crate::geom::sqrtf(min_lanes(s)),
                ctx.collision_radius,
                ctx.epsilon,
            );
            *floor = risk::raise(self.floor(k), near);
            top = risk::raise(top, *floor);
            lower += g * *floor;
        }
        (lower, top)
    }

    /// Whether to try dropping the next plan by its floors at its positions (see `credit`).
    fn tries(&mut self) -> bool {
        if self.credit > -32 {
            return true;
        }
        self.passed += 1;
        if self.passed < 16 {
            return false;
        }
        self.passed = 0;
        true
    }

    /// The floor of step `k` (see the field; never below `−1`, as the stored value is not
    /// below 0 and `f32` subtraction is monotone).
    fn floor(&self, k: usize) -> f32 {
        self.floor[k] - 1.0
    }

    /// Whether [`Self::risk_summary_below`] skips blocks and assumes floors for `n`
    /// pedestrians under `ctx`'s model.
    fn prunes(&self, ctx: &RiskContext, n: usize) -> bool {
        (PRUNE_FROM..=P.min(255)).contains(&n)
            && matches!(ctx.model, RiskModel::Paper | RiskModel::Tight)
    }

    /// `max_i` of the constraint value at step `k` ([`step_max_risk`]), skipping the blocks of
    /// pedestrians that cannot raise it (see [`Self::risk_summary_below`]); only where
    /// [`Self::prunes`] holds.
    fn step_max_risk(
        &self,
        ctx: &RiskContext,
        p: Vec2,
        predictions: &[[Moments; K]],
        k: usize,
    ) -> f32 {
        const C: usize = risk::MAX_VALUE_LANES;
        let n = predictions.len();
        let (xs, ys) = (&self.x[k][..n], &self.y[k][..n]);
        let blocks = n.div_ceil(C);
        // Each block's smallest squared distance `|p − μ_i|²` (the operations of
        // `risk::evaluate`'s `r`, so the same bits; unused lanes +∞), branch-free. A NaN
        // distance may or may not come out of the minimum (then the block is evaluated); either
        // way the maximum is the same, as its pair's value is NaN, which no maximum takes.
        let mut nearest = [f32::INFINITY; MAX_BLOCKS];
        let (mut first, mut s_first) = (0, f32::INFINITY);
        for (b, near) in nearest.iter_mut().enumerate().take(blocks) {
            let mut s = [f32::INFINITY; C];
            let (bx, by) = (&xs[b * C..], &ys[b * C..]);
            if let (Some(bx), Some(by)) = (bx.first_chunk::<C>(), by.first_chunk::<C>()) {
                // A full block: fixed-size, so it vectorises.
                for j in 0..C {
                    let (dx, dy) = (p.x - bx[j], p.y - by[j]);
                    s[j] = dx * dx + dy * dy;
                }
            } else {
                for ((s, x), y) in s.iter_mut().zip(bx).zip(by) {
                    let (dx, dy) = (p.x - x, p.y - y);
                    *s = dx * dx + dy * dy;
                }
            }
            *near = min_lanes(s);
            if *near < s_first {
                (first, s_first) = (b, *near);
            }
        }
        let (rc, eps) = (ctx.collision_radius, ctx.epsilon);
        let tight = ctx.model == RiskModel::Tight;
        // `risk::max_value`'s block, its offsets `p − μ` from the screen's copy of the means
        // (the same subtraction of the same numbers, so the same bits), the covariances from
        // `predictions`; the lanes of a partial block hold zeros and are ignored.
        let block_max = |b: usize, floor: f32| {
            let lo = b * C;
            let (mut rx, mut ry) = ([0.0f32; C], [0.0f32; C]);
            let mut cov = [Sym2::new(0.0, 0.0, 0.0); C];
            let full = (
                xs[lo..].first_chunk::<C>(),
                ys[lo..].first_chunk::<C>(),
                predictions[lo..].first_chunk::<C>(),
            );
            if let (Some(bx), Some(by), Some(peds)) = full {
                for j in 0..C {
                    (rx[j], ry[j], cov[j]) = (p.x - bx[j], p.y - by[j], peds[j][k].cov);
                }
            } else {
                for (j, ped) in predictions[lo..n].iter().enumerate() {
                    (rx[j], ry[j], cov[j]) = (p.x - xs[lo + j], p.y - ys[lo + j], ped[k].cov);
                }
            }
            risk::block_max(tight, &rx, &ry, &cov, n - lo, rc, eps, floor)
        };
        let mut max = -1.0f32;
        let dominance = risk::Dominance::new(ctx.model, self.lambda[k], eps);
        // The nearest block first, then the others in order, each unless the maximum so far
        // covers its smallest clearance: `d_j = √s_j − r_c` is the evaluation's clearance of
        // pair `j`, at least `√s_min − r_c` (a correctly rounded square root and `f32`
        // subtraction are monotone). That clearance does not depend on the maximum, so its
        // square root is off the chain of blocks. A NaN distance evaluates the block.
        for i in 0..blocks {
            let b = match i {
                0 => first,
                _ if i <= first => i - 1,
                _ => i,
            };
            if !dominance.covers(max, crate::geom::sqrtf(nearest[b]) - rc) {
                max = block_max(b, max);
            }
        }
        max
    }

    /// How many pedestrians of step `k` the test visits (one past the last in reach).
    pub fn pairs(&self, k: usize) -> usize {
        self.len.get(k).map_or(0, |&n| usize::from(n))
    }

    /// Feasibility only (`max_risk ≤ 0`) of positions `p[1..=K]` against the `predictions` the
    /// screen was built from, with early exit: the same answer as
    /// [`risk_summary`]`.max_risk <= 0`, faster, for positions within the [`Reach`] the screen
    /// was built with (any positions without one).
    // Out of line on 32-bit targets, so that every caller gets the same code for its loop over
    // steps: inlined into the C API's step (drcc-ffi), LLVM kept ten pointers of that loop live
    // and spilled them, 48 Cortex-M4 instructions an iteration against the firmware's 24, 5.7 %
    // of the paper step (scripts/check-ffi.sh now fails on more than 5 %). Inlined on 64-bit
    // hosts, which have the registers: out of line, the x86-64 step with 32 pedestrians took
    // 7 % longer (scripts/bench-compare.sh, 9 rounds).
    #[cfg_attr(target_pointer_width = "32", inline(never))]
    pub fn is_feasible(
        &mut self,
        ctx: &RiskContext,
        positions: &[Vec2; K],
        predictions: &[[Moments; K]],
    ) -> bool {
        if let Some((k, slot)) = self.last
            && !self.pair_feasible(ctx, positions, predictions, k, slot)
        {
            return false;
        }
        for (k, p) in positions.iter().enumerate() {
            let n = usize::from(self.len[k]);
            let (xs, ys, r2s) = (&self.x[k][..n], &self.y[k][..n], &self.safe_r2[k][..n]);
            // Branch-free over the step's pairs (vectorises); the rare hits are decided below.
            let mut hit = false;
            for ((x, y), r2) in xs.iter().zip(ys).zip(r2s) {
                let (dx, dy) = (p.x - x, p.y - y);
                hit |= dx * dx + dy * dy < *r2;
            }
            if !hit {
                continue;
            }
            for slot in 0..n {
                if !self.pair_feasible(ctx, positions, predictions, k, slot) {
                    self.last = Some((k, slot));
                    return false;
                }
            }
        }
        true
    }

    /// Whether pedestrian `slot` at step `k` is feasible: beyond its safe distance, or
    /// feasible by the risk model's value.
    fn pair_feasible(
        &self,
        ctx: &RiskContext,
        positions: &[Vec2; K],
        predictions: &[[Moments; K]],
        k: usize,
        slot: usize,
    ) -> bool {
        let p = positions[k];
        let (dx, dy) = (p.x - self.x[k][slot], p.y - self.y[k][slot]);
        if dx * dx + dy * dy >= self.safe_r2[k][slot] {
            return true;
        }
        let Some(m) = predictions.get(slot).map(|ped| &ped[k]) else {
            return true;
        };
        let (rc, eps) = (ctx.collision_radius, ctx.epsilon);
        // Exact: the exact model's ceiling (Cantelli's value in f64) decides every pair it can
        // (the exact value is their minimum); only the rest pay for the root solve, which stops
        // once its bracket decides.
        if ctx.model == RiskModel::Exact {
            return risk::exact_ceiling(p, m, rc, eps).value <= 0.0
                || crate::exact::is_safe(m.cov, p - m.mean, rc, eps);
        }
        risk::evaluate(ctx.model, p, m, rc, eps).value <= 0.0
    }

    /// The safe squared distance of pedestrian `slot` at step `k` (`−∞` if out of reach; for
    /// diagnostics).
    pub fn safe_distance_squared(&self, k: usize, slot: usize) -> Option<f32> {
        (slot < self.pairs(k)).then(|| self.safe_r2[k][slot])
    }
}

/// The best `E` candidates seen so far by a key (lower is better), in fixed storage.
///
/// Ties are broken by the candidate's index (earlier wins), so the contents depend only on the
/// sequence of offers. Offering is `O(E)` in the worst case; there is no allocation.
#[derive(Clone, Debug)]
pub struct EliteSet<const E: usize, const K: usize> {
    len: usize,
    keys: [f32; E],
    index: [u32; E],
    inputs: [[Vec2; K]; E],
    worst: usize,
}

impl<const E: usize, const K: usize> Default for EliteSet<E, K> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const E: usize, const K: usize> EliteSet<E, K> {
    /// An empty set.
    pub const fn new() -> Self {
        Self {
            len: 0,
            keys: [0.0; E],
            index: [0; E],
            inputs: [[Vec2::ZERO; K]; E],
            worst: 0,
        }
    }

    /// Empties the set.
    pub fn clear(&mut self) {
        self.len = 0;
        self.worst = 0;
    }

    /// Number of elites held.
    pub fn len(&self) -> usize {
        self.len
    }

    /// `true` when no elite is held.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// `true` when `E` elites are held.
    pub fn is_full(&self) -> bool {
        self.len >= E
    }

    fn worse(ka: f32, ia: u32, kb: f32, ib: u32) -> bool {
        ka > kb || (ka == kb && ia > ib)
    }

    /// The key of the worst elite when the set is full (a candidate enters only below it).
    pub fn worst_key(&self) -> Option<f32> {
        if self.is_full() && E > 0 {
            self.keys.get(self.worst).copied()
        } else {
            None
        }
    }

    /// `true` if a candidate with this key would enter the set (NaN counts as `+∞`).
    pub fn accepts(&self, key: f32) -> bool {
        let key = if key.is_nan() { f32::INFINITY } else { key };
        !self.is_full() || (E > 0 && key < self.keys[self.worst])
    }

    /// Offers candidate `index` with `key`; it is kept if the set is not full or it beats the
    /// current worst (which is then dropped). Returns whether it was kept.
    pub fn offer(&mut self, key: f32, index: u32, inputs: &[Vec2; K]) -> bool {
        let key = if key.is_nan() { f32::INFINITY } else { key };
        let slot = if self.len < E {
            self.len += 1;
            self.len - 1
        } else if E > 0 && Self::worse(self.keys[self.worst], self.index[self.worst], key, index) {
            self.worst
        } else {
            return false;
        };
        self.keys[slot] = key;
        self.index[slot] = index;
        self.inputs[slot] = *inputs;
        let mut w = 0;
        for s in 1..self.len {
            if Self::worse(self.keys[s], self.index[s], self.keys[w], self.index[w]) {
                w = s;
            }
        }
        self.worst = w;
        true
    }

    /// The best elite: `(key, inputs)`.
    pub fn best(&self) -> Option<(f32, &[Vec2; K])> {
        let mut b: Option<usize> = None;
        for s in 0..self.len {
            b = match b {
                Some(c)
                    if !Self::worse(self.keys[c], self.index[c], self.keys[s], self.index[s]) =>
                {
                    Some(c)
                }
                _ => Some(s),
            };
        }
        b.map(|s| (self.keys[s], &self.inputs[s]))
    }

    /// The elites' input sequences (in storage order).
    pub fn inputs(&self) -> &[[Vec2; K]] {
        &self.inputs[..self.len]
    }

    /// Storage slots sorted by increasing candidate index (the first [`Self::len`] entries are
    /// valid): an order that does not depend on the order of the offers. Insertion sort, `O(E²)`.
    pub fn index_order(&self) -> [usize; E] {
        let mut order = [0usize; E];
        for (i, o) in order.iter_mut().enumerate() {
            *o = i;
        }
        for i in 1..self.len {
            let mut j = i;
            while j > 0 && self.index[order[j - 1]] > self.index[order[j]] {
                order.swap(j - 1, j);
                j -= 1;
            }
        }
        order
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn elite_set_keeps_the_e_smallest_like_a_full_sort() {
        let mut seed = 12345u64;
        let mut keys = [0f32; 300];
        for k in keys.iter_mut() {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            // Few distinct values, so ties are exercised.
            *k = ((seed >> 33) % 50) as f32;
        }
        let mut set = EliteSet::<16, 1>::new();
        for (i, &k) in keys.iter().enumerate() {
            set.offer(k, i as u32, &[Vec2::new(i as f32, 0.0)]);
        }
        // Oracle: sort (key, index) and take 16.
        let mut all: [(f32, u32); 300] = [(0.0, 0); 300];
        for (i, &k) in keys.iter().enumerate() {
            all[i] = (k, i as u32);
        }
        all.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let mut kept = [0u32; 16];
        for (dst, inp) in kept.iter_mut().zip(set.inputs()) {
            *dst = inp[0].x as u32;
        }
        kept.sort_unstable();
        let mut want = [0u32; 16];
        for (dst, a) in want.iter_mut().zip(all.iter()) {
            *dst = a.1;
        }
        want.sort_unstable();
        assert_eq!(kept, want);
        assert_eq!(
            set.best().map(|(k, i)| (k, i[0].x as u32)),
            Some((all[0].0, all[0].1))
        );
        assert!(!set.accepts(all[15].0) && set.accepts(all[15].0 - 0.5));
        // index_order lists the kept candidates by increasing index.
        let order = set.index_order();
        let by_order: [u32; 16] = core::array::from_fn(|i| set.inputs()[order[i]][0].x as u32);
        assert_eq!(by_order, want);
    }

    #[test]
    fn floors_at_the_positions_are_below_each_steps_maximum() {
        // Crowds of 25 to 32 (where the screen computes them), anisotropic covariances up to
        // 10⁴ apart, the position at each step beside a pedestrian along its minor axis (where
        // the value is smallest for its distance), sometimes inside its collision disk: each
        // step's floor is at most its maximum over every pair (`risk::evaluate`), and their
        // discounted sum at most the score, which is summed the same way.
        const K: usize = 6;
        let mut next = crate::test_support::uniform(0x853c_49e6_748f_ea9bu64);
        let mut tight = 0;
        for case in 0..3_000 {
            let model = if case % 2 == 0 {
                RiskModel::Paper
            } else {
                RiskModel::Tight
            };
            let ctx = RiskContext {
                model,
                collision_radius: 0.1 + next(),
                epsilon: 0.001 + 0.4 * next(),
                discount: 0.9 + 0.1 * next(),
            };
            let n = 25 + (next() * 8.0) as usize;
            let equal = case % 3 == 0;
            let mut peds = [[Moments::default(); K]; 32];
            for ped in peds.iter_mut().take(n) {
                let (a, r) = (core::f32::consts::TAU * next(), 1.0 + 6.0 * next());
                let l1 = libm::powf(10.0, 2.0 * next() - 1.0);
                let l2 = l1 / libm::powf(10.0, 4.0 * next());
                let th = core::f32::consts::PI * next();
                for (k, m) in ped.iter_mut().enumerate() {
                    let grow = 1.0 + 0.3 * k as f32;
                    m.mean = Vec2::new(r * libm::cosf(a) + 0.1 * k as f32, r * libm::sinf(a));
                    m.cov = if equal {
                        Sym2::new(0.5, 0.0, 0.5)
                    } else {
                        crate::test_support::rotated(l1 * grow, l2 * grow, th)
                    };
                }
            }
            let peds = &peds[..n];
            let mut positions = [Vec2::ZERO; K];
            for (k, p) in positions.iter_mut().enumerate() {
                let m = &peds[(next() * n as f32) as usize % n][k];
                // The minor axis of `Σ`: perpendicular to the major one.
                let th = 0.5 * libm::atan2f(2.0 * m.cov.xy, m.cov.xx - m.cov.yy);
                let minor = Vec2::new(-libm::sinf(th), libm::cosf(th));
                *p = m.mean + minor * (ctx.collision_radius * 3.0 * next());
            }
            let mut screen = Screen::<K, 32>::new();
            screen.build(&ctx, peds, None);
            let mut floors = [0.0f32; K];
            let (lower, top) = screen.floors_at(&ctx, &positions, n, &mut floors);
            let (mut score, mut g, mut max_risk) = (0.0f32, 1.0f32, -1.0f32);
            for (k, p) in positions.iter().enumerate() {
                g *= ctx.discount;
                let mut max = -1.0f32;
                for ped in peds {
                    max = libm::fmaxf(
                        max,
                        risk::evaluate(model, *p, &ped[k], ctx.collision_radius, ctx.epsilon).value,
                    );
                }
                assert!(
                    floors[k] <= max,
                    "case {case} step {k}: floor {} above {max}",
                    floors[k]
                );
                if floors[k] >= max - 0.01 * (1.0 + libm::fabsf(max)) {
                    tight += 1;
                }
                max_risk = libm::fmaxf(max_risk, max);
                score += g * max;
            }
            assert!(
                lower <= score,
                "case {case}: {lower} above the score {score}"
            );
            assert!(top <= max_risk);
        }
        // The floors are not vacuous: many are within 1 % of the maximum.
        assert!(
            tight > 3_000,
            "only {tight} floors within 1 % of their maximum"
        );
    }
}
