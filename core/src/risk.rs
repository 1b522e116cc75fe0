//! The distributionally robust collision constraint (DESIGN §1.3–1.5).
//!
//! For robot position `p` and one pedestrian's moments `(μ, Σ)` at one step:
//!
//! ```text
//! r = p − μ,  ρ = |r|,  d = ρ − r_c               clearance of the mean      (§1.3)
//! n = r/ρ,   t = (−n_y, n_x)                      towards the robot, across
//! E = n nᵀ/d² + t tᵀ/R²,  R = max(R_min, d)       collision-free ellipsoid
//! DR-CVaR_ε = −1 + tr(ΣE)/ε = −1 + (nᵀΣn/d² + tᵀΣt/R²)/ε          (paper, Theorem 1)
//! ```
//!
//! The constraint is `DR-CVaR_ε ≤ 0`. It is safe for *every* distribution with mean `μ` and
//! covariance `Σ`: the ellipsoid `{x : (x−μ)ᵀE(x−μ) ≤ 1}` lies in the half-plane
//! `n·(x−μ) ≤ d`, the collision disk in `n·(x−μ) > d`, so by Markov's inequality
//! `P(collision) ≤ E[(x−μ)ᵀE(x−μ)] = tr(ΣE) ≤ ε`.
//!
//! The tight half-plane form (§1.4) uses Cantelli's inequality instead:
//! `sup P(n·(x−μ) ≥ d) = σ²/(σ²+d²)`, `σ² = nᵀΣn`, so `σ²/(σ²+d²) ≤ ε` ⇔
//! `−1 + (1−ε)·σ²/(ε d²) ≤ 0`: the same guarantee, never more conservative.
//!
//! The reference implementation builds `E` as `Q D Qᵀ` (DESIGN §1.3, reference §2.4), which
//! reflects the ellipse (the sign of the `Σ₁₂` term flips) and over-scales it; it is available
//! only as the explicit [`RiskModel::ReferenceCompat`] for reproducing the reference's numbers.

use crate::geom::{Sym2, Vec2};
use crate::moments::Moments;

/// The paper's `R_min = 100 m`: the ellipsoid's semi-axis across the line of sight.
pub const R_MIN: f32 = 100.0;

/// Cap on the constraint value of a step whose mean clearance is positive (`d > 0`), so that
/// every value stays finite.
pub const RISK_CAP: f32 = 1.0e3;

/// Base risk value of a step whose mean clearance is `d ≤ 0` (the robot overlaps the
/// pedestrian's mean): such a step scores `PENETRATION_RISK·(1 − d/r_c) ∈ [1e6, 2e6]`. It grows
/// with penetration, so the least-risk search of the CEM has a direction (DESIGN §1.7 step 3),
/// and it exceeds the risk score of any plan without penetration (at most `K·RISK_CAP`, 4e4
/// for the paper's horizon), so the fallback first avoids contact and only then trades off
/// the remaining risk.
pub const PENETRATION_RISK: f32 = 1.0e6;

/// Which closed-form bound turns moments into a risk value.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum RiskModel {
    /// The paper's DR-CVaR with the correct ellipsoid `E = n nᵀ/d² + t tᵀ/R²` (DESIGN §1.3).
    #[default]
    Paper,
    /// Cantelli's tight half-plane bound `−1 + (1−ε)nᵀΣn/(ε d²)` (DESIGN §1.4).
    Tight,
    /// The exact worst case for the collision disk (DESIGN §1.4b, [`crate::exact`]):
    /// `1/(1+δ²) ≤ ε` ⇔ `−1 + (1−ε)/(ε δ²) ≤ 0`, `δ²` the Mahalanobis distance from the mean
    /// to the disk, taken no larger than Cantelli's value computed in `f64` ([`exact_ceiling`]):
    /// never more conservative than [`RiskModel::Tight`] (up to the latter's `f32` rounding).
    Exact,
    /// Baseline, **not robust**: the Gaussian chance constraint on the half-plane,
    /// `1 − Φ(d/σ) ≤ ε` ⇔ `−1 + z²σ²/d² ≤ 0` with `σ² = nᵀΣn` and `z = Φ⁻¹(1−ε)` (the `1−ε`
    /// quantile of the forecast along the line of sight). Safe only if the forecast really is
    /// Gaussian.
    Gaussian,
    /// Baseline, **not robust**: the forecast means only, no covariance: feasible iff
    /// `|p − μ| > r_c` (value `−1`).
    MeanOnly,
    /// The reference code's reflected, over-scaled ellipse with `R = ∞`:
    /// `−1 + (Σ₁₁r_x² − 2Σ₁₂r_x r_y + Σ₂₂r_y²)/(ε d⁴)` (reference §2.2). **Not safe** for
    /// correlated `Σ`; offered only to reproduce the reference's numbers.
    ReferenceCompat,
}

/// Which probability `ε` bounds (DESIGN §1.5).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum RiskAllocation {
    /// Each (pedestrian, step) pair separately has `P(collision) ≤ ε` (the paper).
    #[default]
    PerStep,
    /// Bonferroni: each of the `P·K` pairs gets `ε/(P·K)`, so the probability of any collision
    /// over the plan is at most `ε`.
    Joint,
}

impl RiskAllocation {
    /// The per-pair level: `ε` for [`RiskAllocation::PerStep`], `ε/(P·K)` for
    /// [`RiskAllocation::Joint`] (`P` pedestrians present, horizon `K`).
    pub fn per_pair_epsilon(self, epsilon: f32, pedestrians: usize, horizon: usize) -> f32 {
        match self {
            Self::PerStep => epsilon,
            Self::Joint => {
                let pairs = (pedestrians.max(1) * horizon.max(1)) as f32;
                epsilon / pairs
            }
        }
    }
}

/// The parts of one risk evaluation, for callers that report them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RiskEval {
    /// Clearance of the mean `d = |p − μ| − r_c` (m).
    pub clearance: f32,
    /// The bound on the collision probability: `tr(ΣE)` (paper), `σ²/(σ²+d²)` (tight),
    /// `1/(1+δ²)` (exact), or the reference's trace; `1` when `d ≤ 0`.
    pub bound: f32,
    /// The constraint value (`≤ 0` is safe), capped at [`RISK_CAP`] when `d > 0`.
    pub value: f32,
}

/// `tr(ΣE)` for the paper's ellipsoid, `E = n nᵀ/d² + t tᵀ/R²`, `R = max(R_MIN, d)`
/// (DESIGN §1.3), given the unit vector `n` towards the robot and `d > 0`.
// A hint: the C API's step called it out of line (Cortex-M4 small step 1 761 280 -> 1 751 360
// instructions with it; the firmware's step inlined it already).
#[inline]
pub fn trace_sigma_e(cov: Sym2, n: Vec2, d: f32) -> f32 {
    let r = libm::fmaxf(R_MIN, d);
    cov.quad(n) / (d * d) + cov.quad(n.perp()) / (r * r)
}

/// The exact model's ceiling (DESIGN §1.4b): Cantelli's bound of DESIGN §1.4 for robot
/// position `p` and moments `m`, evaluated like [`evaluate`] (same clearance test in `f32`, same
/// penetration value, same cap) but with `σ² = nᵀΣn = rᵀΣr/|r|²` and `d = |r| − r_c` computed in
/// `f64` from the `f32` offset `r = p − μ`, and bound `σ²/(σ² + d²)` and value
/// `−1 + (1−ε)σ²/(ε d²)` each rounded to `f32` once.
///
/// The exact worst case is never above Cantelli's (`δ² ≥ d²/nᵀΣn`), so [`RiskModel::Exact`]
/// takes the minimum of its root solve and this, and the optimizer skips the root solve of a
/// pair whose ceiling is already feasible or not above a step's running maximum
/// ([`crate::cem`]): `evaluate(RiskModel::Exact, ..).value ≤ exact_ceiling(..).value` always.
/// Why `f64`: in `f32`, `nᵀΣn` cancels when `Σ` is nearly singular and `n` lies along its minor
/// axis (relative error up to about `2⁻²⁴·λ_max/λ_min`; 5 % observed at anisotropy 10⁶), and the
/// clearance loses the digits of `|r|` near the disk (`2⁻²⁴·|r|/d`), which made the minimum
/// optimistic. In `f64` they are exact to about `1e-16·λ_max/λ_min` and `1e-16·|r|/d`, so the
/// minimum is never optimistic beyond the final rounding to `f32` (half an ulp).
/// [`RiskModel::Tight`] itself stays in `f32`.
pub fn exact_ceiling(p: Vec2, m: &Moments, r_c: f32, epsilon: f32) -> RiskEval {
    let r = p - m.mean;
    let d = r.norm() - r_c;
    if !(d > 0.0) {
        return penetration(d, r_c);
    }
    let (bound, value) = cantelli_f64(m.cov, r, r_c, epsilon);
    RiskEval {
        clearance: d,
        bound,
        value: libm::fminf(value, RISK_CAP),
    }
}

/// Cantelli's `(bound, value)` of [`exact_ceiling`] in `f64`; `(1, +∞)` where the `f64`
/// clearance is not positive (the `f32` one may be, by a rounding).
fn cantelli_f64(cov: Sym2, r: Vec2, r_c: f32, epsilon: f32) -> (f32, f32) {
    let (rx, ry) = (f64::from(r.x), f64::from(r.y));
    let rho2 = rx * rx + ry * ry;
    let d = libm::sqrt(rho2) - f64::from(r_c);
    if !(d > 0.0) {
        return (1.0, f32::INFINITY);
    }
    let (xx, xy, yy) = (f64::from(cov.xx), f64::from(cov.xy), f64::from(cov.yy));
    let s2 = (xx * rx * rx + 2.0 * xy * rx * ry + yy * ry * ry) / rho2;
    let d2 = d * d;
    let e = f64::from(epsilon);
    (
        (s2 / (s2 + d2)) as f32,
        (-1.0 + (1.0 - e) * s2 / (e * d2)) as f32,
    )
}

/// The evaluation of a step whose mean clearance is `d ≤ 0`: bound 1, value
/// `PENETRATION_RISK·(1 − d/r_c)`.
fn penetration(d: f32, r_c: f32) -> RiskEval {
    RiskEval {
        clearance: d,
        bound: 1.0,
        value: PENETRATION_RISK * (1.0 - d / r_c),
    }
}

/// Evaluates the risk of robot position `p` against pedestrian moments `m` with collision radius
/// `r_c` and per-pair level `epsilon` (DESIGN §1.3/§1.4; see the module docs for the formulas).
///
/// When `d ≤ 0` the step is infeasible outright: `value = PENETRATION_RISK·(1 − d/r_c)`.
pub fn evaluate(model: RiskModel, p: Vec2, m: &Moments, r_c: f32, epsilon: f32) -> RiskEval {
    let r = p - m.mean;
    let rho = r.norm();
    let d = rho - r_c;
    if !(d > 0.0) {
        return penetration(d, r_c);
    }
    let n = r * (1.0 / rho);
    let (bound, value) = match model {
        RiskModel::Paper => {
            let tr = trace_sigma_e(m.cov, n, d);
            (tr, paper_value(tr, epsilon))
        }
        RiskModel::Tight => {
            let s2 = m.cov.quad(n);
            (s2 / (s2 + d * d), tight_value(s2, d, epsilon))
        }
        RiskModel::Exact => {
            // The exact bound is never above Cantelli's (the disk lies in the half-plane), but
            // the solve's eigenvalue floor makes it more conservative than Cantelli's where Σ is
            // (nearly) singular; the minimum with Cantelli's value keeps the better of two valid
            // bounds. Cantelli's is computed in f64 ([`exact_ceiling`]): the f32 `nᵀΣn` cancels
            // for a nearly singular Σ with `n` along its minor axis and made the minimum
            // optimistic.
            let delta2 = crate::exact::mahalanobis_to_disk(m.cov, r, r_c);
            let (c_bound, c_value) = cantelli_f64(m.cov, r, r_c, epsilon);
            let exact = crate::exact::constraint_value(delta2, epsilon);
            let bound = (1.0 / (1.0 + delta2)) as f32;
            (libm::fminf(bound, c_bound), libm::fminf(exact, c_value))
        }
        RiskModel::Gaussian => {
            let s2 = m.cov.quad(n);
            let z = libm::fmaxf(normal_quantile(1.0 - epsilon), 0.0);
            let sd = crate::geom::sqrtf(s2);
            let tail = 0.5 * libm::erfcf(d / (sd * core::f32::consts::SQRT_2));
            (
                if sd > 0.0 { tail } else { 0.0 },
                -1.0 + z * z * s2 / (d * d),
            )
        }
        RiskModel::MeanOnly => (0.0, -1.0),
        RiskModel::ReferenceCompat => {
            // Reflected direction [r_x, −r_y], scaled by 1/d twice (reference §2.2, §2.4).
            let reflected = Sym2::new(m.cov.xx, -m.cov.xy, m.cov.yy).quad(r);
            let d2 = d * d;
            let tr = reflected / (d2 * d2);
            (tr, -1.0 + tr / epsilon)
        }
    };
    RiskEval {
        clearance: d,
        bound,
        value: libm::fminf(value, RISK_CAP),
    }
}

/// The paper's constraint value `−1 + tr(ΣE)/ε` (Theorem 1), uncapped.
#[inline]
fn paper_value(tr: f32, epsilon: f32) -> f32 {
    -1.0 + tr / epsilon
}

/// Cantelli's constraint value `−1 + (1−ε)σ²/(ε d²)` (DESIGN §1.4), uncapped.
#[inline]
fn tight_value(s2: f32, d: f32, epsilon: f32) -> f32 {
    -1.0 + (1.0 - epsilon) * s2 / (epsilon * (d * d))
}

/// The number of pedestrians [`max_value`] evaluates side by side (one block).
pub(crate) const MAX_VALUE_LANES: usize = 8;

/// `max(floor, max_i value_i)` of [`evaluate`]`(model, p, m_i, r_c, ε).value` over the
/// moments `m_i` that `moments` yields, in order, for the paper and tight models: the same
/// operations as [`evaluate`] (so the same bits), arranged branch-free over blocks of eight
/// pedestrians so that the compiler vectorises the square roots and divisions. `None` for the
/// other models.
pub fn max_value<'a>(
    model: RiskModel,
    p: Vec2,
    mut moments: impl Iterator<Item = &'a Moments>,
    r_c: f32,
    epsilon: f32,
    floor: f32,
) -> Option<f32> {
    const C: usize = MAX_VALUE_LANES;
    if !matches!(model, RiskModel::Paper | RiskModel::Tight) {
        return None;
    }
    if floor.is_nan() {
        // `block_max` needs a number to start from; `fmaxf` takes the first value over a NaN.
        return Some(moments.fold(floor, |max, m| {
            libm::fmaxf(max, evaluate(model, p, m, r_c, epsilon).value)
        }));
    }
    let tight = model == RiskModel::Tight;
    let mut max = floor;
    loop {
        // Unused lanes hold zeros; their values are computed and ignored.
        let (mut rx, mut ry) = ([0.0f32; C], [0.0f32; C]);
        let mut cov = [Sym2::new(0.0, 0.0, 0.0); C];
        let mut n = 0;
        for (j, m) in moments.by_ref().take(C).enumerate() {
            let r = p - m.mean;
            (rx[j], ry[j], cov[j]) = (r.x, r.y, m.cov);
            n = j + 1;
        }
        // Nothing left (no pedestrians, or a multiple of C of them): no block of unused lanes.
        if n == 0 {
            return Some(max);
        }
        max = block_max(tight, &rx, &ry, &cov, n, r_c, epsilon, max);
        if n < C {
            return Some(max);
        }
    }
}

/// One block of [`max_value`]: `max(floor, max_{j<n} value_j)` for the offsets `r_j =
/// (rx_j, ry_j) = p − μ_j` and covariances `cov_j` of up to [`MAX_VALUE_LANES`] pedestrians
/// (the lanes from `n` on are computed and ignored), paper or (`tight`) tight model; `floor`
/// must not be NaN (the maximum is taken with [`raise`]).
// Always inlined on 64-bit hosts: out of line, its arrays went through memory, written lane by
// lane and read as vectors, and the closed loop's updates (Zara1) took about a third longer at
// the same instruction count (store-forwarding stalls, presumably). Left to the compiler on
// 32-bit MCUs, where inlining it everywhere cost Cortex-M4 instructions.
#[allow(clippy::too_many_arguments)]
#[cfg_attr(target_pointer_width = "64", inline(always))]
pub(crate) fn block_max(
    tight: bool,
    rx: &[f32; MAX_VALUE_LANES],
    ry: &[f32; MAX_VALUE_LANES],
    cov: &[Sym2; MAX_VALUE_LANES],
    n: usize,
    r_c: f32,
    epsilon: f32,
    floor: f32,
) -> f32 {
    const C: usize = MAX_VALUE_LANES;
    let mut value = [0.0f32; C];
    for j in 0..C {
        let r = Vec2::new(rx[j], ry[j]);
        let rho = r.norm();
        let d = rho - r_c;
        let u = r * (1.0 / rho);
        let v = if tight {
            tight_value(cov[j].quad(u), d, epsilon)
        } else {
            paper_value(trace_sigma_e(cov[j], u, d), epsilon)
        };
        value[j] = if d > 0.0 {
            libm::fminf(v, RISK_CAP)
        } else {
            penetration(d, r_c).value
        };
    }
    let mut max = floor;
    for v in &value[..n.min(C)] {
        max = raise(max, *v);
    }
    max
}

/// `libm::fmaxf(max, v)` for a `max` that is not NaN, in one comparison (`maxss` on x86-64,
/// where `fmaxf` takes three operations and a blend): `fmaxf(x, y)` is `y` where `x` is NaN or
/// `x < y` and `x` otherwise, so for `x` not NaN it is `y` exactly when `y > x`: the same bits,
/// signed zeros and a NaN `v` included. A running maximum that starts at a number and takes
/// only values `v > max` is never NaN.
#[inline(always)]
pub(crate) fn raise(max: f32, v: f32) -> f32 {
    if v > max { v } else { max }
}

/// A conservative squared distance beyond which a pair is certainly feasible, so the optimizer
/// can skip the square root and division (used only to decide feasibility, never to report a
/// value).
///
/// With `λ = λ_max(Σ)`: paper `tr(ΣE) ≤ λ/d² + λ/R² ≤ λ/d² + λ/R_min²`, so `d² ≥ λ/(ε −
/// λ/R_min²)` suffices when `ε > 2λ/R_min²` (else `1/R² ≤ 1/d²` gives `d² ≥ 2λ/ε`); tight
/// `(1−ε)σ²/d² ≤ (1−ε)λ/d²`, so `d² ≥ (1−ε)λ/ε`. The returned
/// `((r_c + 1.001·d_safe)(1 + 1e-5) + 1e-4)²` has a margin far above `f32` rounding at any scale, so the shortcut never changes a feasibility decision
/// (tested against the full evaluation). [`RiskModel::ReferenceCompat`] gets `+∞` (no
/// shortcut).
pub fn safe_distance_squared(model: RiskModel, cov: Sym2, r_c: f32, epsilon: f32) -> f32 {
    safe_distance_squared_of(model, largest_eigenvalue(cov), r_c, epsilon)
}

/// `max(λ_max(Σ), 0)`, the eigenvalue [`safe_distance_squared`] and
/// [`Dominance`] bound `nᵀΣn` and `tᵀΣt` by.
pub(crate) fn largest_eigenvalue(cov: Sym2) -> f32 {
    libm::fmaxf(cov.max_eigenvalue(), 0.0)
}

/// [`safe_distance_squared`] given `lambda = `[`largest_eigenvalue`]`(Σ)`.
pub(crate) fn safe_distance_squared_of(
    model: RiskModel,
    lambda: f32,
    r_c: f32,
    epsilon: f32,
) -> f32 {
    let d2 = match model {
        RiskModel::Paper => {
            let across = lambda / (R_MIN * R_MIN);
            if epsilon > 2.0 * across {
                lambda / (epsilon - across)
            } else {
                2.0 * lambda / epsilon
            }
        }
        // The exact value is never above its ceiling, Cantelli's value (`exact_ceiling`).
        RiskModel::Tight | RiskModel::Exact => (1.0 - epsilon) * lambda / epsilon,
        RiskModel::Gaussian => {
            let z = libm::fmaxf(normal_quantile(1.0 - epsilon), 0.0);
            z * z * lambda
        }
        RiskModel::MeanOnly => 0.0,
        RiskModel::ReferenceCompat => return f32::INFINITY,
    };
    beyond(r_c, d2)
}

/// `((r_c + 1.001·√d2)(1 + 10⁻⁵) + 10⁻⁴)²`: a squared distance `|p − μ|²` beyond which the
/// clearance `d = |p − μ| − r_c`, as [`evaluate`] computes it in `f32`, is at least `√d2` with
/// room to spare. The margin is relative as well as absolute: `f32` rounding of `|p − μ|` grows
/// with the distance.
fn beyond(r_c: f32, d2: f32) -> f32 {
    let s = (r_c + 1.001 * crate::geom::sqrtf(d2)) * (1.0 + 1.0e-5) + 1.0e-4;
    s * s
}

/// A lower bound of [`evaluate`]`(model, p, m, r_c, ε).value` over every position `p` with
/// `|p − μ| ≤ reach`, for the paper and tight models (`−∞` for the others): the optimizer's
/// early exit on the risk score uses it for the steps it has not evaluated yet
/// ([`crate::cem::Screen::risk_summary_below`], with `reach` the pedestrian's distance from the
/// robot plus how far the robot can get by that step).
///
/// With `λ = λ_min(Σ) = tr Σ − λ_max(Σ)` (at least 0) and `d ≤ d_max = reach − r_c`:
/// `nᵀΣn ≥ λ`, so paper `value ≥ −1 + λ/(ε d_max²)` (the term across is not negative) and tight
/// `value ≥ −1 + (1−ε)λ/(ε d_max²)`, both capped at [`RISK_CAP`] like the value; a position in
/// the disk (`d ≤ 0`) has a penetration value above `RISK_CAP`, and when `d_max ≤ 0` every
/// position is in the disk, with a value of at least `PENETRATION_RISK·(1 − d_max/r_c)` (the
/// value decreases with `d`). For `f32` rounding, `λ` is lowered by `10⁻⁵·λ_max` (the
/// subtraction's error is a few `2⁻²⁴·λ_max`), `reach` raised by `10⁻⁵` of itself plus `10⁻⁴`,
/// and the bound lowered by `10⁻³·(1 + |bound|)` (the evaluation's relative rounding is about
/// `10⁻⁶`). Tested against the evaluation on the disk's boundary.
pub fn value_floor(model: RiskModel, cov: Sym2, reach: f32, r_c: f32, epsilon: f32) -> f32 {
    value_floor_of(model, cov, cov.max_eigenvalue(), reach, r_c, epsilon)
}

/// [`value_floor`] given `lambda_max = λ_max(Σ)` (as `Sym2::max_eigenvalue` computes it, or
/// the [`largest_eigenvalue`] clamped to 0).
pub(crate) fn value_floor_of(
    model: RiskModel,
    cov: Sym2,
    lambda_max: f32,
    reach: f32,
    r_c: f32,
    epsilon: f32,
) -> f32 {
    value_floor_given(
        model,
        smallest_eigenvalue_below(cov, lambda_max),
        reach,
        r_c,
        epsilon,
    )
}

/// A lower bound of `λ_min(Σ)`, at least 0: `tr Σ − λ_max` lowered by `10⁻⁵·|λ_max|` (the
/// subtraction's error is a few `2⁻²⁴·λ_max`), given `lambda_max` as [`value_floor_of`] takes
/// it.
pub(crate) fn smallest_eigenvalue_below(cov: Sym2, lambda_max: f32) -> f32 {
    let lambda = (cov.trace() - lambda_max) - 1.0e-5 * libm::fabsf(lambda_max);
    libm::fmaxf(lambda, 0.0)
}

/// [`value_floor`] given `lambda_min`, a lower bound of `λ_min(Σ)` (at least 0, as
/// [`smallest_eigenvalue_below`] gives it): a lower bound of the value for every pedestrian
/// whose covariance has `λ_min(Σ) ≥ lambda_min`, within `reach` of the position (the bound is
/// monotone in `lambda_min`, as are the `f32` operations).
pub(crate) fn value_floor_given(
    model: RiskModel,
    lambda_min: f32,
    reach: f32,
    r_c: f32,
    epsilon: f32,
) -> f32 {
    let a = match model {
        RiskModel::Paper => 1.0,
        RiskModel::Tight => 1.0 - epsilon,
        _ => return f32::NEG_INFINITY,
    };
    let d_max = (reach * (1.0 + 1.0e-5) + 1.0e-4) - r_c;
    if d_max.is_nan() {
        return f32::NEG_INFINITY;
    }
    let bound = if d_max <= 0.0 {
        // Every position is in the disk, its clearance at most `d_max` (monotone rounding).
        penetration(d_max, r_c).value
    } else {
        let v = -1.0 + a * lambda_min / (epsilon * (d_max * d_max));
        libm::fminf(v, RISK_CAP)
    };
    bound - 1.0e-3 * (1.0 + libm::fabsf(bound))
}

/// The test that a step's maximum over pedestrians may skip a pair: for every pedestrian whose
/// covariance has largest eigenvalue at most `lambda`, a pair whose clearance, as
/// [`evaluate`] computes it (`d = |p − μ| − r_c` in `f32`), is at least `d` has
/// `evaluate(model, p, m, r_c, ε).value ≤ max` wherever [`Self::covers`]`(max, d)` holds (and
/// the same bits from [`max_value`]), so a maximum that has reached `max` stays the same
/// without it (the optimizer's risk evaluation with the feasibility screen,
/// [`crate::cem::Screen`]). Nothing is covered under the models other than paper and tight.
///
/// With `λ = max(lambda, 0)`, `tᵀΣt ≤ λ`, `nᵀΣn ≤ λ` and `R ≥ R_min`: paper
/// `value ≤ −1 + (λ/d² + λ/R_min²)/ε ≤ max` when `λ ≤ (ε(1 + max) − λ/R_min²)·d²`; tight
/// `value ≤ −1 + (1−ε)λ/(ε d²) ≤ max` when `(1−ε)λ ≤ ε(1 + max)·d²`. The `1 + max` is taken
/// `10⁻³` smaller, far above the relative rounding of the test's and the evaluation's dozen
/// `f32` operations (about `10⁻⁶`); the clearance is the evaluation's own, so it needs no
/// margin. Once `max ≥ RISK_CAP`, every pair outside the collision disk (`d > 0`, whose value
/// is capped there) is covered; a pair in the disk (`d ≤ 0`) never is. Tested against the full
/// evaluation at the smallest clearance it covers.
#[derive(Clone, Copy, Debug)]
pub struct Dominance {
    /// `a·λ`: `λ` (paper) or `(1−ε)λ` (tight); NaN (nothing covered) for the other models.
    need: f32,
    /// `λ/R_min²` (paper) or 0 (tight).
    across: f32,
    epsilon: f32,
}

impl Dominance {
    /// The test for pedestrians whose largest covariance eigenvalue is at most `lambda`.
    pub fn new(model: RiskModel, lambda: f32, epsilon: f32) -> Self {
        let lambda = libm::fmaxf(lambda, 0.0);
        let (need, across) = match model {
            RiskModel::Paper => (lambda, lambda / (R_MIN * R_MIN)),
            RiskModel::Tight => ((1.0 - epsilon) * lambda, 0.0),
            _ => (f32::NAN, f32::NAN),
        };
        Self {
            need,
            across,
            epsilon,
        }
    }

    /// Whether every pair of clearance at least `d` has a value at most `max` (see the type).
    #[inline]
    pub fn covers(&self, max: f32, d: f32) -> bool {
        if !(d > 0.0) || self.need.is_nan() {
            return false;
        }
        if max >= RISK_CAP {
            return true;
        }
        let room = self.epsilon * ((1.0 + max) * (1.0 - 1.0e-3)) - self.across;
        self.need <= room * (d * d)
    }
}

/// The standard normal quantile `Φ⁻¹(q)` for `q ∈ (0, 1)` (Acklam's rational approximation in
/// `f64`, relative error below 1.2e-9; `±∞` at 0 and 1, NaN outside).
pub fn normal_quantile(q: f32) -> f32 {
    const A: [f64; 6] = [
        -3.969683028665376e1,
        2.209460984245205e2,
        -2.759285104469687e2,
        1.383_577_518_672_69e2,
        -3.066479806614716e1,
        2.506628277459239,
    ];
    const B: [f64; 5] = [
        -5.447609879822406e1,
        1.615858368580409e2,
        -1.556989798598866e2,
        6.680131188771972e1,
        -1.328068155288572e1,
    ];
    const C: [f64; 6] = [
        -7.784894002430293e-3,
        -3.223964580411365e-1,
        -2.400758277161838,
        -2.549732539343734,
        4.374664141464968,
        2.938163982698783,
    ];
    const D: [f64; 4] = [
        7.784695709041462e-3,
        3.224671290700398e-1,
        2.445134137142996,
        3.754408661907416,
    ];
    let p = f64::from(q);
    if !(p > 0.0 && p < 1.0) {
        return if p == 0.0 {
            f32::NEG_INFINITY
        } else if p == 1.0 {
            f32::INFINITY
        } else {
            f32::NAN
        };
    }
    let tail = |t: f64| {
        let r = libm::sqrt(-2.0 * libm::log(t));
        (((((C[0] * r + C[1]) * r + C[2]) * r + C[3]) * r + C[4]) * r + C[5])
            / ((((D[0] * r + D[1]) * r + D[2]) * r + D[3]) * r + 1.0)
    };
    let x = if p < 0.02425 {
        tail(p)
    } else if p > 1.0 - 0.02425 {
        -tail(1.0 - p)
    } else {
        let t = p - 0.5;
        let r = t * t;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * t
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    };
    x as f32
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::{rotated, uniform};

    /// Independent `f64` oracle: builds `E = Qᵀ D Q` with rows `Q = [nᵀ; tᵀ]`, `D = diag(1/d²,
    /// 1/R²)` explicitly and returns `−1 + tr(ΣE)/ε`.
    fn oracle_paper(p: (f64, f64), mu: (f64, f64), s: [[f64; 2]; 2], rc: f64, eps: f64) -> f64 {
        let (rx, ry) = (p.0 - mu.0, p.1 - mu.1);
        let rho = (rx * rx + ry * ry).sqrt();
        let d = rho - rc;
        let q = [[rx / rho, ry / rho], [-ry / rho, rx / rho]];
        let rr = d.max(100.0);
        let dd = [1.0 / (d * d), 1.0 / (rr * rr)];
        let mut e = [[0.0f64; 2]; 2];
        for i in 0..2 {
            for j in 0..2 {
                for k in 0..2 {
                    e[i][j] += q[k][i] * dd[k] * q[k][j];
                }
            }
        }
        let tr = s[0][0] * e[0][0] + s[0][1] * e[1][0] + s[1][0] * e[0][1] + s[1][1] * e[1][1];
        -1.0 + tr / eps
    }

    fn m(mx: f32, my: f32, xx: f32, xy: f32, yy: f32) -> Moments {
        Moments {
            mean: Vec2::new(mx, my),
            cov: Sym2::new(xx, xy, yy),
        }
    }

    #[test]
    fn paper_matches_f64_matrix_oracle() {
        let cases = [
            (
                (2.0, 1.0),
                (0.5, -0.3),
                [[0.3, 0.12], [0.12, 0.05]],
                0.4,
                0.05,
            ),
            (
                (-1.0, 3.0),
                (0.0, 0.0),
                [[1.0, -0.9], [-0.9, 1.0]],
                0.4,
                0.1,
            ),
            ((150.0, 0.0), (0.0, 0.0), [[4.0, 1.0], [1.0, 9.0]], 0.5, 0.2),
            (
                (0.3, -0.8),
                (0.0, 0.0),
                [[0.01, 0.0], [0.0, 0.02]],
                0.2,
                0.01,
            ),
        ];
        for (p, mu, s, rc, eps) in cases {
            let want = oracle_paper(p, mu, s, rc, eps);
            let got = evaluate(
                RiskModel::Paper,
                Vec2::new(p.0 as f32, p.1 as f32),
                &m(
                    mu.0 as f32,
                    mu.1 as f32,
                    s[0][0] as f32,
                    s[0][1] as f32,
                    s[1][1] as f32,
                ),
                rc as f32,
                eps as f32,
            );
            let tol = 1e-5 * want.abs().max(1.0);
            assert!(
                (f64::from(got.value) - want).abs() < tol,
                "{p:?}: got {} want {want}",
                got.value
            );
        }
    }

    /// Hand-derived: Σ = [[1, 0.9], [0.9, 1]], robot at (2,2)/√2·(1+…) on the major axis.
    /// n = (1,1)/√2 → nᵀΣn = 1.9; t = (−1,1)/√2 → tᵀΣt = 0.1. With ρ = 2.4, r_c = 0.4: d = 2,
    /// tr(ΣE) = 1.9/4 + 0.1/100² = 0.47501. The reference's reflected ellipse uses
    /// [r_x, −r_y], i.e. the minor axis: 0.1·ρ²/d⁴ = 0.036 — ten times too small.
    #[test]
    fn ellipse_orientation_for_correlated_covariance() {
        let a = 2.4 / core::f32::consts::SQRT_2;
        let p = Vec2::new(a, a);
        let mm = m(0.0, 0.0, 1.0, 0.9, 1.0);
        let e = evaluate(RiskModel::Paper, p, &mm, 0.4, 1.0);
        assert!((e.bound - 0.475_01).abs() < 1e-6, "paper tr = {}", e.bound);
        let r = evaluate(RiskModel::ReferenceCompat, p, &mm, 0.4, 1.0);
        assert!(
            (r.bound - 0.1 * 2.4 * 2.4 / 16.0).abs() < 1e-6,
            "reference tr = {}",
            r.bound
        );
        // The same robot on the minor axis sees the small variance.
        let q = Vec2::new(-a, a);
        let e2 = evaluate(RiskModel::Paper, q, &mm, 0.4, 1.0);
        assert!(
            (e2.bound - (0.1 / 4.0 + 1.9 / 1.0e4)).abs() < 1e-6,
            "minor axis tr = {}",
            e2.bound
        );
    }

    #[test]
    fn tight_is_cantelli_and_never_more_conservative() {
        // σ² = nᵀΣn = 0.5 along x, d = 1.6: Cantelli σ²/(σ²+d²) = 0.5/3.06.
        let mm = m(0.0, 0.0, 0.5, 0.0, 2.0);
        let p = Vec2::new(2.0, 0.0);
        let t = evaluate(RiskModel::Tight, p, &mm, 0.4, 0.2);
        assert!((f64::from(t.bound) - 0.5 / 3.06).abs() < 1e-6);
        let want = -1.0 + 0.8 * 0.5 / (0.2 * 2.56);
        assert!((f64::from(t.value) - want).abs() < 1e-5);
        let pap = evaluate(RiskModel::Paper, p, &mm, 0.4, 0.2);
        assert!(t.value <= pap.value);
        // Feasibility equivalence at the boundary: σ²/(σ²+d²) = ε ⇔ value = 0.
        let eps = 0.5 / 3.06;
        let tb = evaluate(RiskModel::Tight, p, &mm, 0.4, eps as f32);
        assert!(tb.value.abs() < 1e-5, "{}", tb.value);
    }

    #[test]
    fn penetration_is_infeasible_and_grows() {
        let mm = m(0.0, 0.0, 0.0, 0.0, 0.0);
        let a = evaluate(RiskModel::Paper, Vec2::new(0.3, 0.0), &mm, 0.4, 0.1);
        let b = evaluate(RiskModel::Paper, Vec2::new(0.1, 0.0), &mm, 0.4, 0.1);
        let c = evaluate(RiskModel::Paper, Vec2::new(0.0, 0.0), &mm, 0.4, 0.1);
        assert!(a.value >= PENETRATION_RISK && b.value > a.value && c.value > b.value);
        // Any penetration outranks a whole horizon of capped, non-penetrating steps.
        assert!(a.value > 40.0 * RISK_CAP);
        assert!(c.value.is_finite());
        // Zero covariance outside the disk: value −1 exactly.
        let f = evaluate(RiskModel::Paper, Vec2::new(0.5, 0.0), &mm, 0.4, 0.1);
        assert_eq!(f.value, -1.0);
    }

    #[test]
    fn normal_quantile_against_tabulated_values() {
        // Φ⁻¹ to 16 digits (Abramowitz & Stegun / any statistics table).
        for (q, z) in [
            (0.95, 1.644_853_626_951_472_2),
            (0.9, 1.281_551_565_544_600_4),
            (0.99, 2.326_347_874_040_840_8),
            (0.5, 0.0),
            (0.001, -3.090_232_306_167_813_5),
            (0.85, 1.036_433_389_493_789_7),
        ] {
            let got = f64::from(normal_quantile(q as f32));
            // q itself is rounded to f32 first: allow for that.
            assert!(
                (got - z).abs() < 2e-6 * z.abs().max(1.0),
                "Φ⁻¹({q}) = {got}, want {z}"
            );
        }
        assert!(normal_quantile(2.0).is_nan() && normal_quantile(1.0) == f32::INFINITY);
    }

    #[test]
    fn gaussian_and_mean_only_baselines() {
        // σ² = 0.25 along n, d = 1.6: Gaussian feasible iff 1.6 ≥ z·0.5.
        let mm = m(0.0, 0.0, 0.25, 0.0, 4.0);
        let p = Vec2::new(2.0, 0.0);
        let g = evaluate(RiskModel::Gaussian, p, &mm, 0.4, 0.05);
        let z = 1.644_853_6f64;
        assert!((f64::from(g.value) - (-1.0 + z * z * 0.25 / 2.56)).abs() < 1e-5);
        // Reported tail probability 1 − Φ(1.6/0.5) = 1 − Φ(3.2) ≈ 6.871e-4.
        assert!(
            (f64::from(g.bound) - 6.871_379e-4).abs() < 1e-6,
            "{}",
            g.bound
        );
        // Less conservative than the robust forms at the same point.
        assert!(g.value < evaluate(RiskModel::Tight, p, &mm, 0.4, 0.05).value);
        assert_eq!(evaluate(RiskModel::MeanOnly, p, &mm, 0.4, 0.05).value, -1.0);
        assert!(evaluate(RiskModel::MeanOnly, Vec2::new(0.3, 0.0), &mm, 0.4, 0.05).value > 0.0);
    }

    /// Fuzz regressions (fuzz/regressions/exact_solver): where the eigenvalue floor makes the
    /// solve more conservative than Cantelli, the exact model takes Cantelli's value; and the
    /// distance screen stays conservative for a collision radius of kilometres.
    ///
    /// Closed form of the first: `Σ = diag(10⁶, 0)` puts all the pedestrian's mass on the line
    /// `y = 0`, and the disk of radius 0.4 around `(0, 0.5)` lies in `0.1 ≤ y ≤ 0.9`: no
    /// distribution with these moments can collide, the worst case is 0, so the exact value is
    /// `−1` (`δ² = ∞`), and so is Cantelli's (`nᵀΣn = 0`). The solve alone, with its eigenvalue
    /// floor `10⁻⁹·10⁶ m²`, gives `δ² = 0.01/10⁻³ = 10`, value `−1 + 19/10 = 0.9` (infeasible).
    #[test]
    fn fuzz_regressions_exact_ordering_and_screen_margin() {
        let mm = m(0.0, 0.0, 1.0e6, 0.0, 0.0);
        let p = Vec2::new(0.0, 0.5);
        let solve =
            crate::exact::constraint_value(crate::exact::mahalanobis_to_disk(mm.cov, p, 0.4), 0.05);
        assert!((solve - 0.9).abs() < 1e-3, "solve alone {solve}");
        let e = evaluate(RiskModel::Exact, p, &mm, 0.4, 0.05);
        assert_eq!((e.value, e.bound), (-1.0, 0.0), "exact {e:?}");
        let zero = m(0.0, 0.0, 0.0, 0.0, 0.0);
        for model in [RiskModel::Paper, RiskModel::Tight, RiskModel::Exact] {
            let r2 = safe_distance_squared(model, zero.cov, 4096.0, 0.05);
            // The robot at 4096 m is inside the 4096 m disk: the screen must not skip it.
            assert!(Vec2::new(4096.0, 0.0).norm_squared() < r2, "{model:?}");
            assert!(evaluate(model, Vec2::new(4096.0, 0.0), &zero, 4096.0, 0.05).value > 0.0);
        }
    }

    /// The exact model's ceiling against an `f64` oracle on issue 25's nearly singular
    /// covariance, `Σ = (0.02292, 0.04518, 0.08921)` (`det Σ ≈ 3.5e-6`, anisotropy ≈ 3000),
    /// with the robot along its minor axis: the ceiling's bound within 1e-6 relative of
    /// Cantelli's `σ²/(σ² + d²)` from `σ²` and `d` in `f64` (the `f32` `nᵀΣn` is 1.1e-4 low
    /// there, and the exact model's minimum took it), and the exact value never above it.
    #[test]
    fn exact_ceiling_is_cancellation_free_on_a_nearly_singular_covariance() {
        let (a, b, c) = (0.02292f32, 0.04518f32, 0.08921f32);
        let (fa, fb, fc) = (f64::from(a), f64::from(b), f64::from(c));
        // Minor axis of Σ (f64): angle of the major axis + π/2.
        let th = 0.5 * libm::atan2(2.0 * fb, fa - fc) + core::f64::consts::FRAC_PI_2;
        let mm = m(0.0, 0.0, a, b, c);
        for i in 0..200 {
            let rho = 0.45 + 0.01 * f64::from(i);
            let p = Vec2::new((rho * libm::cos(th)) as f32, (rho * libm::sin(th)) as f32);
            let (px, py) = (f64::from(p.x), f64::from(p.y));
            let r = libm::sqrt(px * px + py * py);
            let (nx, ny) = (px / r, py / r);
            let s2 = fa * nx * nx + 2.0 * fb * nx * ny + fc * ny * ny;
            let d = r - 0.4f64;
            let want = s2 / (s2 + d * d);
            let ceil = exact_ceiling(p, &mm, 0.4, 0.05);
            assert!(
                (f64::from(ceil.bound) - want).abs() <= 1e-6 * want,
                "ceiling {} vs oracle {want} at ρ = {rho}",
                ceil.bound
            );
            let e = evaluate(RiskModel::Exact, p, &mm, 0.4, 0.05);
            assert!(
                e.value <= ceil.value && e.bound <= ceil.bound,
                "{e:?} {ceil:?}"
            );
        }
    }

    #[test]
    fn joint_allocation_divides_by_pairs() {
        assert_eq!(RiskAllocation::PerStep.per_pair_epsilon(0.1, 8, 40), 0.1);
        assert!((RiskAllocation::Joint.per_pair_epsilon(0.1, 8, 40) - 0.1 / 320.0).abs() < 1e-12);
        assert_eq!(
            RiskAllocation::Joint.per_pair_epsilon(0.1, 0, 40),
            0.1 / 40.0
        );
    }

    /// A sweep's pair: a covariance with largest eigenvalue `10^(lo + 5u)`, the other equal to
    /// it (`isotropic`) or up to 10³ smaller, along angle `th`; `ε ∈ [0.001, 0.301)`,
    /// `r_c ∈ [0.1, 1.1)`. Returns `(cov, th, ε, r_c)`, drawn in that order.
    fn random_pair(
        next: &mut impl FnMut() -> f32,
        lo: f32,
        isotropic: bool,
    ) -> (Sym2, f32, f32, f32) {
        let l1 = 10f32.powf(lo + 5.0 * next());
        let l2 = if isotropic {
            l1
        } else {
            l1 * 10f32.powf(-3.0 * next())
        };
        let th = core::f32::consts::TAU * next();
        let cov = rotated(l1, l2, th);
        let eps = 0.001 + 0.3 * next();
        let rc = 0.1 + next();
        (cov, th, eps, rc)
    }

    #[test]
    fn value_floor_is_below_every_value_within_reach() {
        // Positions on the boundary `|p − μ| = reach` (the largest clearance, so the smallest
        // values), along the covariance's minor axis among others (where `nᵀΣn = λ_min`, so the
        // bound holds with equality up to the term across), and inside.
        let mut next = uniform(0x6a09_e667_f3bc_c909u64);
        let mut above_minus_one = 0;
        for case in 0..40_000 {
            let (cov, th, eps, rc) = random_pair(&mut next, -3.0, case % 3 == 0);
            let reach = rc * 0.5 + 20.0 * next();
            let mm = Moments {
                mean: Vec2::new(3.0 * next() - 1.5, 3.0 * next() - 1.5),
                cov,
            };
            // The minor axis is (−sin θ, cos θ) (l2 ≤ l1), or any direction.
            let phi = if case % 2 == 0 {
                th + core::f32::consts::FRAC_PI_2
                    + if next() < 0.5 {
                        0.0
                    } else {
                        core::f32::consts::PI
                    }
            } else {
                core::f32::consts::TAU * next()
            };
            let rho = reach * if case % 5 == 0 { next() } else { 1.0 };
            let p = mm.mean + Vec2::new(rho * libm::cosf(phi), rho * libm::sinf(phi));
            for model in [RiskModel::Paper, RiskModel::Tight] {
                let floor = value_floor(model, cov, reach, rc, eps);
                let v = evaluate(model, p, &mm, rc, eps).value;
                assert!(
                    floor <= v,
                    "{model:?} cov {cov:?} eps {eps} rc {rc} reach {reach}: floor {floor} above {v}"
                );
                if floor > -1.0 {
                    above_minus_one += 1;
                }
            }
        }
        // The bound says something in most cases (else the test would prove little).
        assert!(
            above_minus_one > 40_000,
            "only {above_minus_one} floors above −1"
        );
        assert_eq!(
            value_floor(RiskModel::Exact, Sym2::new(1.0, 0.0, 1.0), 1.0, 0.3, 0.05),
            f32::NEG_INFINITY
        );
    }

    #[test]
    fn dominance_never_covers_a_pair_above_the_maximum() {
        // At the smallest clearance the test covers (found by bisection over the `f32`s), with
        // isotropic covariances among them (for which `tr(ΣE) = λ/d² + λ/R²` is the bound
        // with equality up to `R`), every value stays at most the maximum it was covered for.
        let mut next = uniform(0x2545_f491_4f6c_dd1du64);
        let mut tested = 0;
        for case in 0..40_000 {
            let (cov, _, eps, rc) = random_pair(&mut next, -4.0, case % 3 == 0);
            let max = match case % 5 {
                0 => -1.0 + 1.0e-3 * next(),
                1 => -1.0 + 2.0 * next(),
                2 => 100.0 * next(),
                3 => RISK_CAP * next(),
                _ => RISK_CAP * (1.0 + next()),
            };
            // Sometimes the step's largest eigenvalue is another pedestrian's, larger.
            let lambda = cov.max_eigenvalue() * if case % 7 == 0 { 1.0 + next() } else { 1.0 };
            for model in [RiskModel::Paper, RiskModel::Tight] {
                let dominance = Dominance::new(model, lambda, eps);
                if !dominance.covers(max, f32::MAX) {
                    continue;
                }
                // The smallest positive `f32` clearance covered (`covers` is monotone in it).
                let (mut lo, mut hi) = (0u32, f32::MAX.to_bits());
                while hi - lo > 1 {
                    let mid = lo + (hi - lo) / 2;
                    if dominance.covers(max, f32::from_bits(mid)) {
                        hi = mid;
                    } else {
                        lo = mid;
                    }
                }
                let d = f32::from_bits(hi);
                // A position whose clearance, as `evaluate` computes it, is the first at or
                // above `d` along a random direction.
                let phi = core::f32::consts::TAU * next();
                let (c, s) = (libm::cosf(phi), libm::sinf(phi));
                let mut rho = d + rc;
                let at = |rho: f32| Vec2::new(rho * c, rho * s);
                while at(rho).norm() - rc < d {
                    rho = f32::from_bits(rho.to_bits() + 1);
                }
                let (p, mm) = (
                    at(rho),
                    Moments {
                        mean: Vec2::ZERO,
                        cov,
                    },
                );
                let v = evaluate(model, p, &mm, rc, eps).value;
                assert!(
                    v <= max,
                    "{model:?} cov {cov:?} eps {eps} rc {rc} max {max} d {d}: {v} at {p:?}"
                );
                tested += 1;
            }
        }
        assert!(tested > 50_000, "only {tested} maxima covered a clearance");
        // Nothing is covered before anything is known (the floor −1), in the disk, or for the
        // models the step maximum does not prune; everything outside the disk once capped.
        let paper = Dominance::new(RiskModel::Paper, 1.0, 0.05);
        assert!(!paper.covers(-1.0, 1.0e30));
        assert!(!paper.covers(RISK_CAP, 0.0));
        assert!(!paper.covers(RISK_CAP, f32::NAN));
        assert!(paper.covers(RISK_CAP, 1.0e-30));
        assert!(!Dominance::new(RiskModel::Exact, 1.0, 0.05).covers(RISK_CAP, 1.0));
        assert!(!Dominance::new(RiskModel::Gaussian, 1.0, 0.05).covers(RISK_CAP, 1.0));
    }

    #[test]
    fn safe_distance_shortcut_is_conservative() {
        // Deterministic sweep over covariances, directions and distances near the threshold.
        let mut next = uniform(0x9e37_79b9_7f4a_7c15u64);
        for _ in 0..20_000 {
            let l1 = 10f32.powf(-4.0 + 4.0 * next());
            let l2 = l1 * 10f32.powf(-3.0 * next());
            let th = core::f32::consts::TAU * next();
            let cov = rotated(l1, l2, th);
            let eps = 0.001 + 0.3 * next();
            let rc = 0.1 + next();
            for model in [
                RiskModel::Paper,
                RiskModel::Tight,
                RiskModel::Exact,
                RiskModel::Gaussian,
                RiskModel::MeanOnly,
            ] {
                let r2 = safe_distance_squared(model, cov, rc, eps);
                let phi = core::f32::consts::TAU * next();
                let rho = crate::geom::sqrtf(r2) * (1.0 + 1e-3 * next());
                let p = Vec2::new(rho * libm::cosf(phi), rho * libm::sinf(phi));
                let mm = Moments {
                    mean: Vec2::ZERO,
                    cov,
                };
                if p.norm_squared() >= r2 {
                    let v = evaluate(model, p, &mm, rc, eps).value;
                    assert!(v <= 0.0, "{model:?} cov {cov:?} eps {eps} rc {rc}: {v}");
                }
            }
        }
    }
}
