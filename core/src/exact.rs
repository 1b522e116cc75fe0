//! The exact distributionally robust collision bound for the robot disk (DESIGN §1.4b).
//!
//! For a convex set `C` not containing `μ`, the worst case over all distributions with mean `μ`
//! and covariance `Σ` is (Marshall–Olkin; Bertsimas & Popescu 2005)
//!
//! ```text
//! sup_P P(x ∈ C) = 1 / (1 + δ²),     δ² = min_{x ∈ C} (x − μ)ᵀ Σ⁻¹ (x − μ)
//! ```
//!
//! so `P(collision) ≤ ε` for every such distribution iff `δ² ≥ (1 − ε)/ε`. For the disk
//! `|x − p| ≤ r_c`, with `a = p − μ` and `Σ = V diag(w) Vᵀ`, `ā = Vᵀa`, the minimizer is
//! `ȳ(λ) = λ w ⊙ ā ⊘ (1 + λ w)` where `λ > 0` solves the secular equation
//!
//! ```text
//! f(λ) = Σ_i ā_i² / (1 + λ w_i)² = r_c²        (f decreasing from |a|² to 0)
//! ```
//!
//! and then `δ² = Σ_i λ² w_i ā_i² / (1 + λ w_i)²`. The root lies in
//! `[(|a|/r_c − 1)/w_max, (|a|/r_c − 1)/w_min]`; it is found by Newton's method on the nearly
//! linear `φ(λ) = 1/√f(λ) − 1/r_c`, kept inside a shrinking bracket (bisection when a Newton step
//! leaves it), for at most [`MAX_ITERATIONS`] steps, in `f64`.
//!
//! Safety of the numerics: `δ²(λ)` increases with `λ`, and for `λ` below the root the point
//! `ȳ(λ)` lies outside the disk. The solver returns `δ²` at the lower end of its final bracket,
//! which is therefore never above the true `δ²`: numerical error can only make the constraint
//! more conservative. Eigenvalues are floored at `w_min ≥ 1e-9·w_max + 1e-12` m² (a singular `Σ`
//! gets a tiny variance in its null direction), which also only lowers `δ²`.
//!
//! The exact bound is never more conservative than Cantelli's half-plane bound (DESIGN §1.4):
//! the disk lies in the half-plane `n·(x − μ) ≥ d`, whose Mahalanobis distance is `d²/nᵀΣn`, so
//! `δ² ≥ d²/nᵀΣn`. The optimizer uses that to skip the root solve whenever the tight form
//! already says feasible.

use crate::geom::{Sym2, Vec2};

/// Iteration cap of the secular-equation solve.
pub const MAX_ITERATIONS: usize = 60;

/// Relative width of the root bracket, or relative Newton step, at which the solve stops.
const TOLERANCE: f64 = 1.0e-12;

/// Eigen-decomposition of a symmetric 2×2 matrix in `f64`: eigenvalues `(w1 ≥ w2)` and the unit
/// eigenvector `(c, s)` of `w1` (the other is `(−s, c)`).
fn eigen(cov: Sym2) -> (f64, f64, f64, f64) {
    let (a, b, c) = (f64::from(cov.xx), f64::from(cov.xy), f64::from(cov.yy));
    let h = 0.5 * (a - c);
    let r = libm::sqrt(h * h + b * b);
    let m = 0.5 * (a + c);
    let (w1, w2) = (m + r, m - r);
    // Eigenvector of w1: (w1 − c, b), or (b, w1 − a); choose the better conditioned.
    let (vx, vy) = if h >= 0.0 { (w1 - c, b) } else { (b, w1 - a) };
    let n = libm::sqrt(vx * vx + vy * vy);
    if n > 0.0 {
        (w1, w2, vx / n, vy / n)
    } else {
        (w1, w2, 1.0, 0.0)
    }
}

/// The secular equation of one (covariance, disk) pair in the eigenbasis of `Σ`, with its root
/// bracket `[lo, hi]`: `ȳ(lo)` lies outside (or on) the disk and `ȳ(hi)` inside (or on) it, so
/// `g(lo) ≤ δ² ≤ g(hi)` with `g(λ) = λ² Σ_i w_i ā_i²/(1 + λ w_i)²` the squared Mahalanobis
/// norm of `ȳ(λ)`.
struct Secular {
    w1: f64,
    w2: f64,
    b1s: f64,
    b2s: f64,
    rc2: f64,
    lo: f64,
    hi: f64,
    l: f64,
    done: bool,
}

impl Secular {
    /// `None` when the mean is inside the disk (`δ² = 0`).
    fn new(cov: Sym2, a: Vec2, r_c: f32) -> Option<Self> {
        let rc = f64::from(r_c);
        let (ax, ay) = (f64::from(a.x), f64::from(a.y));
        let rho = libm::sqrt(ax * ax + ay * ay);
        if !(rho > rc) {
            return None;
        }
        let (w1, w2, c, s) = eigen(cov);
        let floor = 1.0e-9 * w1.max(0.0) + 1.0e-12;
        let (w1, w2) = (w1.max(floor), w2.max(floor));
        let (b1, b2) = (c * ax + s * ay, -s * ax + c * ay);
        let ratio = rho / rc - 1.0;
        let (lo, hi) = (ratio / w1, ratio / w2);
        Some(Self {
            w1,
            w2,
            b1s: b1 * b1,
            b2s: b2 * b2,
            rc2: rc * rc,
            lo,
            hi,
            l: lo,
            done: false,
        })
    }

    /// `g(λ)`, the squared Mahalanobis norm of `ȳ(λ)`.
    fn g(&self, l: f64) -> f64 {
        let (d1, d2) = (1.0 + l * self.w1, 1.0 + l * self.w2);
        l * l * (self.w1 * self.b1s / (d1 * d1) + self.w2 * self.b2s / (d2 * d2))
    }

    /// One guarded Newton step on `φ(λ) = f(λ)^{-1/2} − 1/r_c` (bisection when the step leaves
    /// the bracket); sets `done` once the bracket or the step is negligible.
    fn step(&mut self) {
        let l = self.l;
        let (d1, d2) = (1.0 + l * self.w1, 1.0 + l * self.w2);
        let fl = self.b1s / (d1 * d1) + self.b2s / (d2 * d2);
        if fl >= self.rc2 {
            self.lo = l;
        } else {
            self.hi = l;
        }
        if self.hi - self.lo <= TOLERANCE * self.hi {
            self.done = true;
            return;
        }
        let fp = -2.0 * (self.b1s * self.w1 / (d1 * d1 * d1) + self.b2s * self.w2 / (d2 * d2 * d2));
        let sq = libm::sqrt(fl);
        let phi = 1.0 / sq - 1.0 / libm::sqrt(self.rc2);
        let dphi = -0.5 * fp / (fl * sq);
        let next = if dphi > 0.0 { l - phi / dphi } else { f64::NAN };
        // Converged when the Newton step is negligible at a point outside the disk (`lo`).
        if l == self.lo && libm::fabs(next - l) <= TOLERANCE * l {
            self.done = true;
            return;
        }
        self.l = if next > self.lo && next < self.hi {
            next
        } else {
            0.5 * (self.lo + self.hi)
        };
    }
}

/// Squared Mahalanobis distance `δ²` from the mean to the closed disk of radius `r_c` around the
/// robot, where `a = p − μ` is the robot position relative to the mean (see the module docs).
///
/// Returns `0` when the mean is inside the disk (`|a| ≤ r_c`), and a lower bound of the true
/// `δ²` that is exact to about `1e-12` relative otherwise.
pub fn mahalanobis_to_disk(cov: Sym2, a: Vec2, r_c: f32) -> f64 {
    let Some(mut eq) = Secular::new(cov, a, r_c) else {
        return 0.0;
    };
    for _ in 0..MAX_ITERATIONS {
        eq.step();
        if eq.done {
            break;
        }
    }
    eq.g(eq.lo)
}

/// The exact model's constraint value `−1 + (1 − ε)/(ε δ²)` (`≤ 0` iff `1/(1+δ²) ≤ ε`), capped
/// at `f32::MAX`; `+∞`-like (`f32::MAX`) when `δ² = 0`.
pub fn constraint_value(delta2: f64, epsilon: f32) -> f32 {
    let e = f64::from(epsilon);
    let v = if delta2 > 0.0 {
        -1.0 + (1.0 - e) / (e * delta2)
    } else {
        f64::INFINITY
    };
    v.min(f64::from(f32::MAX)) as f32
}

/// `|a| − r_c > 0` in `f32` (the clearance test of [`crate::risk::evaluate`]) and
/// `constraint_value(mahalanobis_to_disk(cov, a, r_c), ε) <= 0`, the latter decided early where the bracket
/// already separates the threshold `δ² = (1−ε)/ε` by a relative margin of `1e-6` (then the full
/// value is at least `1e-7` away from zero, so the answer is the same); otherwise by the full
/// value.
pub fn is_safe(cov: Sym2, a: Vec2, r_c: f32, epsilon: f32) -> bool {
    // The same clearance test as `risk::evaluate`, in f32: a pair it calls penetrating is never
    // safe, even where the f64 distance is a hair above `r_c` (fuzz/regressions/exact_solver).
    if !(a.norm() - r_c > 0.0) {
        return false;
    }
    let Some(mut eq) = Secular::new(cov, a, r_c) else {
        return false;
    };
    let e = f64::from(epsilon);
    let threshold = (1.0 - e) / e;
    for _ in 0..MAX_ITERATIONS {
        if eq.g(eq.lo) >= threshold * (1.0 + 1.0e-6) {
            return true;
        }
        if eq.g(eq.hi) <= threshold * (1.0 - 1.0e-6) {
            return false;
        }
        eq.step();
        if eq.done {
            break;
        }
    }
    constraint_value(eq.g(eq.lo), epsilon) <= 0.0
}

/// The exact worst-case collision probability `1/(1 + δ²)` (DESIGN §1.4b).
pub fn worst_case_probability(cov: Sym2, a: Vec2, r_c: f32) -> f64 {
    1.0 / (1.0 + mahalanobis_to_disk(cov, a, r_c))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_values() {
        // Isotropic: δ² = d²/σ² (the disk's nearest point is on the line of centres).
        let d2 = mahalanobis_to_disk(Sym2::isotropic(0.25), Vec2::new(0.0, 2.4), 0.4);
        let d = f64::from(2.4f32) - f64::from(0.4f32);
        assert!((d2 - d * d / 0.25).abs() < 1e-9, "{d2}");
        // DESIGN §1.4b: Σ = diag(1, 0.01), robot 2 m away at 45°, r_c = 0.4 m:
        // exact worst case ≈ 0.0094 (the paper's bound there is ≈ 0.197).
        let a = Vec2::new(core::f32::consts::SQRT_2, core::f32::consts::SQRT_2);
        let p = worst_case_probability(Sym2::new(1.0, 0.0, 0.01), a, 0.4);
        assert!((p - 0.0094).abs() < 5e-4, "{p}");
        // Mean inside the disk: δ² = 0, worst case 1.
        assert_eq!(
            mahalanobis_to_disk(Sym2::isotropic(1.0), Vec2::new(0.1, 0.2), 0.4),
            0.0
        );
    }

    /// Fuzz regression (fuzz/regressions/exact_solver/penetration-f32-vs-f64-clearance): the
    /// f32 clearance is 0 (penetrating) while the f64 distance is a hair above `r_c`.
    #[test]
    fn is_safe_uses_the_f32_clearance() {
        let a = Vec2::new(1.0e6, 2.3125);
        assert!(!(a.norm() - 1.0e6 > 0.0));
        assert!(!is_safe(Sym2::ZERO, a, 1.0e6, 0.703125));
        assert!(is_safe(Sym2::ZERO, Vec2::new(2.0, 0.0), 1.0, 0.1));
    }

    #[test]
    fn singular_covariance() {
        // Σ = diag(1, 0): all mass on the line y = 0 through the mean. The disk at (2, 0.3)
        // with r_c = 0.5 cuts the line at x = 2 − 0.4, so δ² = 1.6² / 1.
        let d2 = mahalanobis_to_disk(Sym2::new(1.0, 0.0, 0.0), Vec2::new(2.0, 0.3), 0.5);
        let dy = f64::from(0.3f32);
        let x = 2.0 - (0.25 - dy * dy).sqrt();
        assert!(
            (d2 - x * x).abs() < 1e-3 && d2 <= x * x * (1.0 + 1e-9),
            "{d2} vs {}",
            x * x
        );
        // A disk that misses the line by 0.1 m can never be hit; with the eigenvalue floor of
        // 1e-9 m² the bound is δ² ≈ 0.1²/1e-9 = 1e7 (worst case 1e-7), still conservative.
        let far = mahalanobis_to_disk(Sym2::new(1.0, 0.0, 0.0), Vec2::new(2.0, 0.6), 0.5);
        assert!(far > 5e6 && far < 2e7, "{far}");
        // Zero covariance: deterministic pedestrian, never hit unless the mean is inside.
        assert!(mahalanobis_to_disk(Sym2::ZERO, Vec2::new(0.5, 0.0), 0.4) > 1e9);
        // Extreme inputs stay finite and non-negative.
        for cov in [
            Sym2::new(1e12, 0.0, 1e-12),
            Sym2::new(1e-20, 0.0, 1e-20),
            Sym2::new(1e6, 1e6, 1e6),
        ] {
            let v = mahalanobis_to_disk(cov, Vec2::new(1e6, -1e6), 0.4);
            assert!(v.is_finite() && v >= 0.0, "{cov:?}: {v}");
        }
    }
}
