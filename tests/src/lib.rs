//! Shared helpers of the cross-crate tests: `f64` oracles of the risk bounds, and a Monte Carlo
//! harness that checks a bound against several distributions with the same mean and covariance.
//!
//! The oracles are written independently of `drcc-core` (own `f64` formulas, own Box–Muller
//! sampler), so the tests compare the core against a separate computation. Also the scene
//! builders several tests share: deterministic and random crowds on the controller grid
//! ([`constant_velocity`], [`bench_crowd`], [`random_crowd`], [`hard_crowd`]), and
//! [`RecordedBatch`], a batch as a `BatchEvaluator` receives it. And [`prop`], the property
//! suites' proptest configuration (case count and seed from the environment).

pub mod prop;

use drcc_core::cem::{Evaluation, RiskContext};
use drcc_core::cost::CostWeights;
use drcc_core::dynamics::Plant;
use drcc_core::{BatchEvaluator, Moments, Predictions, Problem, Sym2, Vec2};
use rand_core::Rng;

/// A 2-vector in `f64`.
pub type P2 = (f64, f64);

/// One test case: pedestrian moments, collision radius and risk level.
#[derive(Clone, Copy, Debug)]
pub struct Case {
    /// Pedestrian mean `μ`.
    pub mu: P2,
    /// Covariance `(Σ₁₁, Σ₁₂, Σ₂₂)`.
    pub cov: (f64, f64, f64),
    /// Collision radius `r_c`.
    pub rc: f64,
    /// Risk level `ε`.
    pub eps: f64,
}

impl Case {
    /// Rounds every number to `f32` (what the core sees), so oracle and core use the same inputs.
    pub fn rounded(self) -> Self {
        let r = |v: f64| f64::from(v as f32);
        Self {
            mu: (r(self.mu.0), r(self.mu.1)),
            cov: (r(self.cov.0), r(self.cov.1), r(self.cov.2)),
            rc: r(self.rc),
            eps: r(self.eps),
        }
    }

    /// `σ² = vᵀΣv` for a vector `v`.
    pub fn quad(&self, v: P2) -> f64 {
        self.cov.0 * v.0 * v.0 + 2.0 * self.cov.1 * v.0 * v.1 + self.cov.2 * v.1 * v.1
    }

    /// The robot position at distance `rho` from `μ` in direction `phi`, rounded to `f32`.
    pub fn robot(&self, phi: f64, rho: f64) -> P2 {
        let r = |v: f64| f64::from(v as f32);
        (
            r(self.mu.0 + rho * phi.cos()),
            r(self.mu.1 + rho * phi.sin()),
        )
    }

    /// Cholesky factor `L` (lower) of `Σ`, `(l11, l21, l22)`.
    pub fn cholesky(&self) -> (f64, f64, f64) {
        let l11 = self.cov.0.max(0.0).sqrt();
        let l21 = if l11 > 0.0 { self.cov.1 / l11 } else { 0.0 };
        let l22 = (self.cov.2 - l21 * l21).max(0.0).sqrt();
        (l11, l21, l22)
    }
}

/// Geometry of robot `p` against the case: `(n, t, ρ, d)` with `n` the unit vector from `μ` to
/// `p`, `t = n⊥`, `ρ = |p − μ|`, `d = ρ − r_c`.
pub fn geometry(c: &Case, p: P2) -> (P2, P2, f64, f64) {
    let r = (p.0 - c.mu.0, p.1 - c.mu.1);
    let rho = (r.0 * r.0 + r.1 * r.1).sqrt();
    let n = (r.0 / rho, r.1 / rho);
    (n, (-n.1, n.0), rho, rho - c.rc)
}

/// The unit roundoff of `f32`, `u = 2⁻²⁴`.
pub const F32_UNIT: f64 = 1.0 / 16_777_216.0;

/// A bound on the rounding of the core's `f32` risk value at robot `p`, relative to
/// `1 + value` (the scale of `nᵀΣn/d²`, which every model's value is an affine function of):
///
/// ```text
/// 16u·(M_n + M_t d²/R²)/(nᵀΣn + tᵀΣt d²/R²) + 16u·ρ/d,   M_v = |Σ₁₁|v_x² + 2|Σ₁₂||v_x v_y| + |Σ₂₂|v_y²
/// ```
///
/// The first term is the condition number of the quadratic forms (`nᵀΣn` cancels in `f32` when
/// `Σ` is nearly singular and `n` lies along its minor axis: `M_n/nᵀΣn` up to `λ_max/λ_min`),
/// the second that of the clearance `d = ρ − r_c` (`ρ` and `p − μ` are rounded to `f32` first),
/// each with a generous count of roundings (16). The paper's and the tight models compute in
/// `f32`, so they are safe up to this: a position they accept has a true bound of at most
/// `ε·(1 + f32_rounding·(1 + |value|))`. `0` when `d ≤ 0`.
pub fn f32_rounding(c: &Case, p: P2) -> f64 {
    let (n, t, rho, d) = geometry(c, p);
    if d <= 0.0 {
        return 0.0;
    }
    let magnitude = |v: P2| {
        c.cov.0.abs() * v.0 * v.0 + 2.0 * (c.cov.1 * v.0 * v.1).abs() + c.cov.2.abs() * v.1 * v.1
    };
    let r = d.max(100.0);
    let w = d * d / (r * r);
    let quad = c.quad(n) + c.quad(t) * w;
    let cond = if quad > 0.0 {
        (magnitude(n) + magnitude(t) * w) / quad
    } else {
        1.0
    };
    16.0 * F32_UNIT * (cond + rho / d)
}

/// `f64` oracle of the paper's DR-CVaR (DESIGN §1.3): `−1 + (nᵀΣn/d² + tᵀΣt/R²)/ε`.
pub fn paper_value(c: &Case, p: P2) -> f64 {
    let (n, t, _, d) = geometry(c, p);
    if d <= 0.0 {
        return f64::INFINITY;
    }
    let r = d.max(100.0);
    -1.0 + (c.quad(n) / (d * d) + c.quad(t) / (r * r)) / c.eps
}

/// `f64` oracle of the tight form (DESIGN §1.4): `−1 + (1−ε)nᵀΣn/(ε d²)`.
pub fn tight_value(c: &Case, p: P2) -> f64 {
    let (n, _, _, d) = geometry(c, p);
    if d <= 0.0 {
        return f64::INFINITY;
    }
    -1.0 + (1.0 - c.eps) * c.quad(n) / (c.eps * d * d)
}

/// `f64` oracle of the non-robust Gaussian baseline: `−1 + z²nᵀΣn/d²`, `z = Φ⁻¹(1−ε)` found
/// by bisection on `Φ` from `libm::erfc` (independent of the core's rational approximation).
pub fn gaussian_value(c: &Case, p: P2) -> f64 {
    let (n, _, _, d) = geometry(c, p);
    if d <= 0.0 {
        return f64::INFINITY;
    }
    let (mut lo, mut hi) = (-10.0f64, 10.0f64);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if 0.5 * libm::erfc(-mid / std::f64::consts::SQRT_2) < 1.0 - c.eps {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let z = lo.max(0.0);
    -1.0 + z * z * c.quad(n) / (d * d)
}

/// A deliberately wrong bound: the paper's constraint without the `1/ε`, `−1 + tr(ΣE)`.
pub fn wrong_without_epsilon(c: &Case, p: P2) -> f64 {
    paper_value(c, p) * c.eps + c.eps - 1.0
}

/// A deliberately wrong bound: the reference code's reflected ellipse,
/// `−1 + (Σ₁₁r_x² − 2Σ₁₂r_x r_y + Σ₂₂r_y²)/(ε d⁴)` (reference-implementation.md §2.2).
pub fn wrong_reflected(c: &Case, p: P2) -> f64 {
    let (_, _, rho, d) = geometry(c, p);
    if d <= 0.0 {
        return f64::INFINITY;
    }
    let r = (p.0 - c.mu.0, p.1 - c.mu.1);
    let q = c.cov.0 * r.0 * r.0 - 2.0 * c.cov.1 * r.0 * r.1 + c.cov.2 * r.1 * r.1;
    let _ = rho;
    -1.0 + q / (c.eps * d * d * d * d)
}

/// Smallest distance `ρ` along direction `phi` at which `value ≤ 0`, by bisection (every bound
/// here decreases with distance along a ray once `d > 0`). Returns `None` if even 10⁴ m is not
/// enough.
pub fn boundary_distance(c: &Case, phi: f64, value: &dyn Fn(&Case, P2) -> f64) -> Option<f64> {
    let at = |rho: f64| value(c, (c.mu.0 + rho * phi.cos(), c.mu.1 + rho * phi.sin()));
    let (mut lo, mut hi) = (c.rc, 1.0e4);
    if at(hi) > 0.0 {
        return None;
    }
    for _ in 0..80 {
        let mid = 0.5 * (lo + hi);
        if at(mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Some(hi)
}

/// Standard normal pair by Box–Muller, in `f64` (independent of the core's Ziggurat).
pub fn normal_pair<G: Rng>(rng: &mut G) -> P2 {
    let u1 = ((rng.next_u64() >> 11) as f64 + 0.5) / 9_007_199_254_740_992.0;
    let u2 = (rng.next_u64() >> 11) as f64 / 9_007_199_254_740_992.0;
    let r = (-2.0 * u1.ln()).sqrt();
    let a = std::f64::consts::TAU * u2;
    (r * a.cos(), r * a.sin())
}

/// Distributions that all have mean `μ` and covariance `Σ` of the case.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Family {
    /// Gaussian `N(μ, Σ)`.
    Gaussian,
    /// Two Gaussians at `μ ± a·u` along the major axis, each with covariance `Σ − a²uuᵀ`.
    Bimodal,
    /// Student-t with 3 degrees of freedom scaled to covariance `Σ` (heavy tails).
    StudentT,
    /// Cantelli-tight along `n`: `Y ∈ {a, −qa/(1−q)}` with `P(Y=a) = q = σ²/(σ²+a²)`,
    /// `a` just past the clearance `d`; lateral coordinate matched to `Σ` with a three-point
    /// variable that is zero with high probability. Exact atoms, no sampling.
    CantelliAtoms,
    /// Chebyshev/Markov-tight three-point along `n`: `Y ∈ {−a, 0, a}` with masses
    /// `q/2, 1−q, q/2`, `q = σ²/a²`; lateral as above. Exact atoms.
    MarkovAtoms,
}

/// All families, in a fixed order.
pub const FAMILIES: [Family; 5] = [
    Family::Gaussian,
    Family::Bimodal,
    Family::StudentT,
    Family::CantelliAtoms,
    Family::MarkovAtoms,
];

fn inside(c: &Case, p: P2, x: P2) -> bool {
    let (dx, dy) = (x.0 - p.0, x.1 - p.1);
    dx * dx + dy * dy < c.rc * c.rc
}

/// Atoms `(position, mass)` of the discrete families, with mean `μ` and covariance `Σ` exactly.
/// Returns `None` when the construction does not apply (e.g. `σ² > a²` for the Markov atoms).
pub fn atoms(c: &Case, p: P2, family: Family) -> Option<Vec<(P2, f64)>> {
    let (n, t, _, d) = geometry(c, p);
    if d <= 0.0 {
        return None;
    }
    let s_nn = c.quad(n);
    let s_nt = c.cov.0 * n.0 * t.0 + c.cov.1 * (n.0 * t.1 + n.1 * t.0) + c.cov.2 * n.1 * t.1;
    let s_tt = c.quad(t);
    let a = d + 1e-7 * d.max(1.0);
    let ys: Vec<(f64, f64)> = match family {
        Family::CantelliAtoms => {
            let q = s_nn / (s_nn + a * a);
            if q >= 1.0 {
                return None;
            }
            vec![(a, q), (-q * a / (1.0 - q), 1.0 - q)]
        }
        Family::MarkovAtoms => {
            let q = s_nn / (a * a);
            if q > 1.0 {
                return None;
            }
            vec![(a, q / 2.0), (0.0, 1.0 - q), (-a, q / 2.0)]
        }
        _ => return None,
    };
    // lateral = cY + Z, c = Σ_nt/Σ_nn, Var Z = Σ_tt − Σ_nt²/Σ_nn (the Schur complement).
    let cc = if s_nn > 0.0 { s_nt / s_nn } else { 0.0 };
    let vz = (s_tt - cc * s_nt).max(0.0);
    let z = 10.0 * vz.sqrt() + 10.0;
    let w = vz / (z * z);
    let zs = [(-z, w / 2.0), (0.0, 1.0 - w), (z, w / 2.0)];
    let mut out = Vec::new();
    for &(y, my) in &ys {
        for &(zv, mz) in &zs {
            let l = cc * y + zv;
            out.push((
                (c.mu.0 + y * n.0 + l * t.0, c.mu.1 + y * n.1 + l * t.1),
                my * mz,
            ));
        }
    }
    Some(out)
}

/// One draw of a sampled family.
pub fn draw<G: Rng>(c: &Case, family: Family, rng: &mut G) -> P2 {
    let (l11, l21, l22) = c.cholesky();
    let corr = |z: P2| (l11 * z.0, l21 * z.0 + l22 * z.1);
    match family {
        Family::Gaussian => {
            let x = corr(normal_pair(rng));
            (c.mu.0 + x.0, c.mu.1 + x.1)
        }
        Family::StudentT => {
            let z = normal_pair(rng);
            let w = {
                let (a, b) = normal_pair(rng);
                let (e, _) = normal_pair(rng);
                a * a + b * b + e * e
            };
            // Cov = Σ·(ν−2)·E[1/χ²_ν] = Σ for ν = 3.
            let s = (1.0 / w).sqrt();
            let x = corr(z);
            (c.mu.0 + s * x.0, c.mu.1 + s * x.1)
        }
        Family::Bimodal => {
            // Major axis u and a² = 0.9 / (uᵀΣ⁻¹u) keep Σ − a²uuᵀ PSD.
            let (xx, xy, yy) = c.cov;
            let h = 0.5 * (xx - yy);
            let lmax = 0.5 * (xx + yy) + (h * h + xy * xy).sqrt();
            let u = if xy.abs() > 1e-300 {
                (lmax - yy, xy)
            } else if xx >= yy {
                (1.0, 0.0)
            } else {
                (0.0, 1.0)
            };
            let un = (u.0 * u.0 + u.1 * u.1).sqrt();
            let u = (u.0 / un, u.1 / un);
            let a2 = 0.9 * lmax;
            let a = a2.sqrt();
            let within = Case {
                cov: (
                    xx - a2 * u.0 * u.0,
                    xy - a2 * u.0 * u.1,
                    yy - a2 * u.1 * u.1,
                ),
                ..*c
            };
            let (m11, m21, m22) = within.cholesky();
            let z = normal_pair(rng);
            let sgn = if rng.next_u32() & 1 == 0 { 1.0 } else { -1.0 };
            (
                c.mu.0 + sgn * a * u.0 + m11 * z.0,
                c.mu.1 + sgn * a * u.1 + m21 * z.0 + m22 * z.1,
            )
        }
        Family::CantelliAtoms | Family::MarkovAtoms => c.mu,
    }
}

/// The verdict of one family on one case.
#[derive(Clone, Debug)]
pub struct Verdict {
    /// The family.
    pub family: Family,
    /// Estimated (or exact, for atoms) collision probability.
    pub probability: f64,
    /// The largest value still accepted as `≤ ε` (ε plus the binomial margin).
    pub limit: f64,
}

impl Verdict {
    /// `true` if the probability exceeds the limit: a counterexample to the bound.
    pub fn violates(&self) -> bool {
        self.probability > self.limit
    }
}

/// Number of Monte Carlo samples per sampled family.
pub const MC_SAMPLES: usize = 20_000;

/// Collision probability of robot `p` under every family. Sampled families get a one-sided
/// binomial margin of 5 standard deviations (`P(false alarm) < 3·10⁻⁷` per check), the exact
/// families a margin of `1e-9`.
pub fn verdicts<G: Rng>(c: &Case, p: P2, rng: &mut G) -> Vec<Verdict> {
    let mut out = Vec::new();
    for family in FAMILIES {
        match family {
            Family::CantelliAtoms | Family::MarkovAtoms => {
                if let Some(at) = atoms(c, p, family) {
                    let prob: f64 = at
                        .iter()
                        .filter(|(x, _)| inside(c, p, *x))
                        .map(|(_, m)| m)
                        .sum();
                    out.push(Verdict {
                        family,
                        probability: prob,
                        limit: c.eps + 1e-9,
                    });
                }
            }
            _ => {
                let hits = (0..MC_SAMPLES)
                    .filter(|_| inside(c, p, draw(c, family, rng)))
                    .count();
                let n = MC_SAMPLES as f64;
                let margin = 5.0 * (c.eps * (1.0 - c.eps) / n).sqrt() + 1.0 / n;
                out.push(Verdict {
                    family,
                    probability: hits as f64 / n,
                    limit: c.eps + margin,
                });
            }
        }
    }
    out
}

/// A covariance from eigenvalues and angle: `R(θ) diag(λ₁, λ₂) R(θ)ᵀ`.
pub fn covariance(l1: f64, l2: f64, theta: f64) -> (f64, f64, f64) {
    let (s, c) = theta.sin_cos();
    (
        l1 * c * c + l2 * s * s,
        (l1 - l2) * c * s,
        l1 * s * s + l2 * c * c,
    )
}

/// `f64` oracle of the exact bound's `δ²` (DESIGN §1.4b) by dense search over the disk boundary
/// with the explicit inverse `Σ⁻¹`, refined by golden-section search around the best angle.
/// Returns `(δ², θ*)`, the closest boundary point being `p + r_c(cos θ*, sin θ*)`; `(0, 0)` when
/// the mean is inside the disk.
pub fn exact_delta2(c: &Case, p: P2) -> (f64, f64) {
    let a = (p.0 - c.mu.0, p.1 - c.mu.1);
    if (a.0 * a.0 + a.1 * a.1).sqrt() <= c.rc {
        return (0.0, 0.0);
    }
    let (xx, xy, yy) = c.cov;
    let det = xx * yy - xy * xy;
    let q = |t: f64| {
        let (x, y) = (a.0 + c.rc * t.cos(), a.1 + c.rc * t.sin());
        (yy * x * x - 2.0 * xy * x * y + xx * y * y) / det
    };
    let n = 4_000;
    let mut best = (f64::INFINITY, 0.0);
    for i in 0..n {
        let t = std::f64::consts::TAU * i as f64 / n as f64;
        let v = q(t);
        if v < best.0 {
            best = (v, t);
        }
    }
    let h = std::f64::consts::TAU / n as f64;
    let (mut lo, mut hi) = (best.1 - h, best.1 + h);
    let g = 0.5 * (5f64.sqrt() - 1.0);
    for _ in 0..100 {
        let (m1, m2) = (hi - g * (hi - lo), lo + g * (hi - lo));
        if q(m1) < q(m2) {
            hi = m2;
        } else {
            lo = m1;
        }
    }
    let t = 0.5 * (lo + hi);
    if q(t) < best.0 { (q(t), t) } else { best }
}

/// `f64` oracle of the exact model's value `−1 + (1−ε)/(ε δ²)`.
pub fn exact_value(c: &Case, p: P2) -> f64 {
    let (d2, _) = exact_delta2(c, p);
    if d2 <= 0.0 {
        f64::INFINITY
    } else {
        -1.0 + (1.0 - c.eps) / (c.eps * d2)
    }
}

/// The Marshall–Olkin worst-case distribution for robot `p`: an atom of mass
/// `q = 1/(1 + δ_a²)` at a point just inside the disk next to the Mahalanobis-closest point
/// (`δ_a²` its squared Mahalanobis distance), and the rest a Gaussian with mean `−q y/(1−q)` and
/// covariance `(Σ − y yᵀ/δ_a²)/(1−q)`, so that the mixture has mean `μ` and covariance `Σ`
/// exactly. Returns `(atom, q, rest)` with `rest` a [`Case`] holding the Gaussian's moments.
pub fn worst_case(c: &Case, p: P2) -> (P2, f64, Case) {
    let (_, t) = exact_delta2(c, p);
    let r = c.rc * (1.0 - 1e-6);
    let atom = (p.0 + r * t.cos(), p.1 + r * t.sin());
    let y = (atom.0 - c.mu.0, atom.1 - c.mu.1);
    let (xx, xy, yy) = c.cov;
    let det = xx * yy - xy * xy;
    let d2 = (yy * y.0 * y.0 - 2.0 * xy * y.0 * y.1 + xx * y.1 * y.1) / det;
    let q = 1.0 / (1.0 + d2);
    let k = 1.0 / d2;
    let m = (-q * y.0 / (1.0 - q), -q * y.1 / (1.0 - q));
    let cov = (
        (xx - k * y.0 * y.0) / (1.0 - q),
        (xy - k * y.0 * y.1) / (1.0 - q),
        (yy - k * y.1 * y.1) / (1.0 - q),
    );
    (
        atom,
        q,
        Case {
            mu: (c.mu.0 + m.0, c.mu.1 + m.1),
            cov,
            ..*c
        },
    )
}

/// `true` when `x` is strictly inside the collision disk around `p`.
pub fn collides(c: &Case, p: P2, x: P2) -> bool {
    inside(c, p, x)
}

/// The core's (`f32`) constraint value for the case's moments and robot position `p`, as the
/// controller computes it.
pub fn core_value(model: drcc_core::RiskModel, c: &Case, p: P2) -> f32 {
    let m = drcc_core::Moments {
        mean: drcc_core::Vec2::new(c.mu.0 as f32, c.mu.1 as f32),
        cov: drcc_core::Sym2::new(c.cov.0 as f32, c.cov.1 as f32, c.cov.2 as f32),
    };
    let robot = drcc_core::Vec2::new(p.0 as f32, p.1 as f32);
    drcc_core::risk::evaluate(model, robot, &m, c.rc as f32, c.eps as f32).value
}

/// The benchmarks' deterministic crowd (`benches/control_step.rs`, `benches/gpu_throughput.rs`):
/// `count` pedestrians on a grid of columns of 8 around the robot's straight path, walking
/// across it at 1 m/s (alternately up and down, drifting 0.1 m/s along it), with covariance
/// growing linearly in time (`0.05·t` on the diagonal, `0.01·t` off it, `t = 0.1·(k+1)` s).
/// Panics if `count > P` (a bench set-up error).
pub fn bench_crowd<const P: usize, const K: usize>(count: usize) -> Predictions<P, K> {
    let mut preds = Predictions::new();
    for i in 0..count {
        let col = (i % 8) as f32;
        let row = (i / 8) as f32;
        let start = Vec2::new(-3.5 + col, if i % 2 == 0 { -2.5 - row } else { 2.5 + row });
        let vel = Vec2::new(0.1, if i % 2 == 0 { 1.0 } else { -1.0 });
        let steps = constant_velocity(start, vel, 0, |t| Sym2::new(0.05 * t, 0.01 * t, 0.05 * t));
        preds.push(i as u32, &steps).expect("valid bench crowd");
    }
    preds
}

/// Moments of a pedestrian walking at constant velocity on the controller grid, `K` steps of
/// 0.1 s starting `offset` steps from now: step `k` has mean `start + vel·τ` and covariance
/// `cov(τ)`, `τ = 0.1·(offset + k + 1)` s.
pub fn constant_velocity<const K: usize>(
    start: Vec2,
    vel: Vec2,
    offset: usize,
    cov: impl Fn(f32) -> Sym2,
) -> [Moments; K] {
    let mut steps = [Moments::default(); K];
    for (k, m) in steps.iter_mut().enumerate() {
        let tau = (offset + k + 1) as f32 * 0.1;
        *m = Moments {
            mean: start + vel * tau,
            cov: cov(tau),
        };
    }
    steps
}

/// Uniform between `lo` and `hi` in `f32`, from the top 24 bits of one `next_u32`.
pub fn uniform_f32<G: Rng>(rng: &mut G, lo: f32, hi: f32) -> f32 {
    lo + (hi - lo) * ((rng.next_u32() >> 8) as f32 / (1u32 << 24) as f32)
}

/// A covariance from eigenvalues and angle in `f32`, scaled: `a·R(θ) diag(λ₁, λ₂) R(θ)ᵀ`, `a`
/// the `scale` (the `f64` [`covariance`] times `a`), evaluated left to right as
/// `a·(λ₁c² + λ₂s²)`, `a·(λ₁ − λ₂)·c·s`, `a·(λ₁s² + λ₂c²)` with `(c, s) = (cos θ, sin θ)`; for
/// `a = 1` exactly the unscaled products.
pub fn covariance_f32(l1: f32, l2: f32, theta: f32, scale: f32) -> Sym2 {
    let (c, sn) = (theta.cos(), theta.sin());
    Sym2::new(
        scale * (l1 * c * c + l2 * sn * sn),
        scale * (l1 - l2) * c * sn,
        scale * (l1 * sn * sn + l2 * c * c),
    )
}

/// `count` pedestrians near the robot's path from `robot` to `goal`, walking at constant
/// velocity: pedestrian `i` starts at a uniform point of the path (10 %–90 %) offset by up to
/// `±spread` per axis, walks with up to `±speed` per axis, and has the covariance
/// `a·R(θ) diag(λ₁, λ₂) R(θ)ᵀ` of `(λ₁, λ₂, θ, grow) = shape(rng, i)`, `a = t` if `grow`, else 1.
/// Panics if `count > P`.
fn crowd_near_path<const P: usize, const K: usize, G: Rng>(
    rng: &mut G,
    (count, robot, goal): (usize, Vec2, Vec2),
    spread: Vec2,
    speed: f32,
    shape: impl Fn(&mut G, usize) -> (f32, f32, f32, bool),
) -> Predictions<P, K> {
    let mut preds = Predictions::new();
    for i in 0..count {
        let s = uniform_f32(rng, 0.1, 0.9);
        let offset = Vec2::new(
            uniform_f32(rng, -spread.x, spread.x),
            uniform_f32(rng, -spread.y, spread.y),
        );
        let start = Vec2::lerp(robot, goal, s) + offset;
        let vel = Vec2::new(
            uniform_f32(rng, -speed, speed),
            uniform_f32(rng, -speed, speed),
        );
        let (l1, l2, th, grow) = shape(rng, i);
        let steps = constant_velocity(start, vel, 0, |t| {
            covariance_f32(l1, l2, th, if grow { t } else { 1.0 })
        });
        preds.push(i as u32, &steps).expect("valid crowd");
    }
    preds
}

/// A random crowd of `count` pedestrians near the robot's path from `robot` to `goal`
/// (offsets up to ±2 m along x, ±2.5 m along y, velocities up to ±1.2 m/s per axis), with
/// covariances growing linearly in time (random orientation, anisotropy up to 200 and
/// correlation). Panics if `count > P`.
pub fn random_crowd<const P: usize, const K: usize, G: Rng>(
    rng: &mut G,
    count: usize,
    robot: Vec2,
    goal: Vec2,
) -> Predictions<P, K> {
    let spread = Vec2::new(2.0, 2.5);
    crowd_near_path(rng, (count, robot, goal), spread, 1.2, |rng, _| {
        let (l1, l2) = (uniform_f32(rng, 0.005, 0.2), uniform_f32(rng, 0.001, 0.05));
        let th = uniform_f32(rng, 0.0, std::f32::consts::TAU);
        (l1, l2, th, true)
    })
}

/// Eigenvalues and angle `(λ₁, λ₂, θ)` of a covariance that stresses an `f32` solve, by
/// `i % 4`: singular (`λ₂ = 0`), anisotropy 10³–10⁶, or anisotropy up to 10³; `λ₁` from 10⁻⁴ to
/// 10^0.5, log-uniform.
pub fn hard_shape<G: Rng>(rng: &mut G, i: usize) -> (f32, f32, f32) {
    let l1 = 10f32.powf(uniform_f32(rng, -4.0, 0.5));
    let l2 = match i % 4 {
        0 => 0.0,
        1 => l1 * 10f32.powf(uniform_f32(rng, -6.0, -3.0)),
        _ => l1 * 10f32.powf(uniform_f32(rng, -3.0, 0.0)),
    };
    let th = uniform_f32(rng, 0.0, std::f32::consts::TAU);
    (l1, l2, th)
}

/// A crowd whose covariances stress the `f32` solve ([`hard_shape`] for pedestrian `i`):
/// anisotropy up to 10⁶, singular and near-zero covariances, large variances, constant in time
/// (every third pedestrian) or growing linearly; offsets up to ±1.5 m and velocities up to
/// ±1 m/s per axis. Panics if `count > P`.
pub fn hard_crowd<const P: usize, const K: usize, G: Rng>(
    rng: &mut G,
    count: usize,
    robot: Vec2,
    goal: Vec2,
) -> Predictions<P, K> {
    let spread = Vec2::new(1.5, 1.5);
    crowd_near_path(rng, (count, robot, goal), spread, 1.0, |rng, i| {
        let (l1, l2, th) = hard_shape(rng, i);
        (l1, l2, th, i % 3 != 0)
    })
}

/// A batch as a `BatchEvaluator<K, P>` receives it: the problem of `begin` and the candidates of
/// `push`, so that a test backend can evaluate it with the core's reference,
/// [`Problem::evaluate`].
#[derive(Clone, Debug, Default)]
pub struct RecordedBatch<const K: usize, const P: usize> {
    /// The candidates, by index.
    pub inputs: Vec<[Vec2; K]>,
    /// Robot position of the problem.
    pub robot: Vec2,
    /// Robot heading of the problem.
    pub heading: f32,
    /// Goal of the problem.
    pub goal: Vec2,
    /// Predictions of the problem (a copy).
    pub preds: Predictions<P, K>,
    /// Risk context, plant and cost weights of the problem; `None` before [`Self::begin`].
    pub config: Option<(RiskContext, Plant, CostWeights)>,
}

impl<const K: usize, const P: usize> RecordedBatch<K, P> {
    /// Records the problem of a new batch, and `p.candidates` zero candidates.
    pub fn begin(&mut self, p: &Problem<'_, K, P>) {
        (self.robot, self.goal, self.preds) = (p.robot, p.goal, p.predictions.clone());
        self.heading = p.heading;
        self.config = Some((p.risk, p.plant, p.cost));
        self.inputs = vec![[Vec2::ZERO; K]; p.candidates];
    }

    /// Records candidate `index` (panics if it is not below the batch's candidate count).
    pub fn push(&mut self, index: u32, inputs: &[Vec2; K]) {
        self.inputs[index as usize] = *inputs;
    }

    /// The recorded problem, with `candidates` the recorded count; `None` before
    /// [`Self::begin`].
    pub fn problem(&self) -> Option<Problem<'_, K, P>> {
        let (risk, plant, cost) = self.config?;
        Some(Problem {
            robot: self.robot,
            heading: self.heading,
            goal: self.goal,
            predictions: &self.preds,
            risk,
            plant,
            cost,
            candidates: self.inputs.len(),
        })
    }

    /// The core's evaluation of every recorded candidate, in index order; `None` before
    /// [`Self::begin`].
    pub fn reference(&self) -> Option<Vec<Evaluation>> {
        let problem = self.problem()?;
        let mut pos = [Vec2::ZERO; K];
        Some(
            self.inputs
                .iter()
                .map(|u| problem.evaluate(u, &mut pos))
                .collect(),
        )
    }
}

/// A test backend for `Controller::step_batched`: evaluates each batch with the core's
/// reference ([`RecordedBatch::reference`]) and keeps every batch's candidates, one entry per
/// CEM iteration.
#[derive(Clone, Debug, Default)]
pub struct CandidateRecorder<const K: usize, const P: usize> {
    /// The batch being evaluated.
    pub batch: RecordedBatch<K, P>,
    /// The candidates of every evaluated batch, in order.
    pub iterations: Vec<Vec<[Vec2; K]>>,
}

impl<const K: usize, const P: usize> BatchEvaluator<K, P> for CandidateRecorder<K, P> {
    type Error = &'static str;
    fn begin(&mut self, p: &Problem<'_, K, P>) -> Result<(), Self::Error> {
        self.batch.begin(p);
        Ok(())
    }
    fn push(&mut self, index: u32, inputs: &[Vec2; K]) {
        self.batch.push(index, inputs);
    }
    fn evaluate(
        &mut self,
        visit: &mut dyn FnMut(u32, &[Vec2; K], Evaluation),
    ) -> Result<(), Self::Error> {
        self.iterations.push(self.batch.inputs.clone());
        let evals = self.batch.reference().ok_or("begin not called")?;
        for (i, (u, e)) in self.batch.inputs.iter().zip(evals).enumerate() {
            visit(i as u32, u, e);
        }
        Ok(())
    }
}
