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

/// Risk value assigned to a step whose mean clearance is `d ≤ 0` (the robot overlaps the
/// pedestrian's mean), and the cap on every other risk value. A penetrating step scores
/// `PENETRATION_RISK·(1 − d)`: always at least the cap, finite, and growing with penetration so
/// the least-risk search of the CEM has a direction (DESIGN §1.7 step 3).
pub const PENETRATION_RISK: f32 = 1.0e3;

/// Which closed-form bound turns moments into a risk value.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum RiskModel {
    /// The paper's DR-CVaR with the correct ellipsoid `E = n nᵀ/d² + t tᵀ/R²` (DESIGN §1.3).
    #[default]
    Paper,
    /// Cantelli's tight half-plane bound `−1 + (1−ε)nᵀΣn/(ε d²)` (DESIGN §1.4).
    Tight,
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
    /// The bound on the collision probability: `tr(ΣE)` (paper), `σ²/(σ²+d²)` (tight), or the
    /// reference's trace; `1` when `d ≤ 0`.
    pub bound: f32,
    /// The constraint value (`≤ 0` is safe), capped at [`PENETRATION_RISK`] when `d > 0`.
    pub value: f32,
}

/// `tr(ΣE)` for the paper's ellipsoid, `E = n nᵀ/d² + t tᵀ/R²`, `R = max(R_MIN, d)`
/// (DESIGN §1.3), given the unit vector `n` towards the robot and `d > 0`.
pub fn trace_sigma_e(cov: Sym2, n: Vec2, d: f32) -> f32 {
    let r = libm::fmaxf(R_MIN, d);
    cov.quad(n) / (d * d) + cov.quad(n.perp()) / (r * r)
}

/// Evaluates the risk of robot position `p` against pedestrian moments `m` with collision radius
/// `r_c` and per-pair level `epsilon` (DESIGN §1.3/§1.4; see the module docs for the formulas).
///
/// When `d ≤ 0` the step is infeasible outright: `value = PENETRATION_RISK·(1 − d)`.
pub fn evaluate(model: RiskModel, p: Vec2, m: &Moments, r_c: f32, epsilon: f32) -> RiskEval {
    let r = p - m.mean;
    let rho = r.norm();
    let d = rho - r_c;
    if !(d > 0.0) {
        return RiskEval { clearance: d, bound: 1.0, value: PENETRATION_RISK * (1.0 - d) };
    }
    let n = r * (1.0 / rho);
    let (bound, value) = match model {
        RiskModel::Paper => {
            let tr = trace_sigma_e(m.cov, n, d);
            (tr, -1.0 + tr / epsilon)
        }
        RiskModel::Tight => {
            let s2 = m.cov.quad(n);
            let d2 = d * d;
            (s2 / (s2 + d2), -1.0 + (1.0 - epsilon) * s2 / (epsilon * d2))
        }
        RiskModel::ReferenceCompat => {
            // Reflected direction [r_x, −r_y], scaled by 1/d twice (reference §2.2, §2.4).
            let reflected = Sym2::new(m.cov.xx, -m.cov.xy, m.cov.yy).quad(r);
            let d2 = d * d;
            let tr = reflected / (d2 * d2);
            (tr, -1.0 + tr / epsilon)
        }
    };
    RiskEval { clearance: d, bound, value: libm::fminf(value, PENETRATION_RISK) }
}

/// A conservative squared distance beyond which a pair is certainly feasible, so the optimizer
/// can skip the square root and division (used only to decide feasibility, never to report a
/// value).
///
/// With `λ = λ_max(Σ)`: paper `tr(ΣE) ≤ λ(1/d² + 1/R²) ≤ 2λ/d²`, tight `(1−ε)σ²/d² ≤ (1−ε)λ/d²`,
/// so `d ≥ sqrt(cλ/ε)` (`c = 2` resp. `1−ε`) implies `value ≤ 0`. The returned
/// `(r_c + 1.001·sqrt(cλ/ε) + 1e-4)²` has a margin far above `f32` rounding, so the shortcut never
/// changes a feasibility decision. [`RiskModel::ReferenceCompat`] gets `+∞` (no shortcut).
pub fn safe_distance_squared(model: RiskModel, cov: Sym2, r_c: f32, epsilon: f32) -> f32 {
    let c = match model {
        RiskModel::Paper => 2.0,
        RiskModel::Tight => 1.0 - epsilon,
        RiskModel::ReferenceCompat => return f32::INFINITY,
    };
    let lambda = libm::fmaxf(cov.max_eigenvalue(), 0.0);
    let s = r_c + 1.001 * libm::sqrtf(c * lambda / epsilon) + 1.0e-4;
    s * s
}
