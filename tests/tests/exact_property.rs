//! The exact distributionally robust bound for the disk (DESIGN §1.4b): it matches an
//! independent `f64` oracle, it is safe for every family of distributions, it is tight (the
//! Marshall–Olkin worst case attains it), and it is never more conservative than the tight
//! half-plane form, which is never more conservative than the paper's.

use drcc_core::exact::mahalanobis_to_disk;
use drcc_core::risk::{self, RiskModel};
use drcc_core::{Moments, Sym2, Vec2};
use drcc_tests::{
    Case, Family, MC_SAMPLES, boundary_distance, collides, core_value, covariance, draw,
    exact_delta2, exact_value, geometry, tight_value, verdicts, worst_case,
};
use proptest::prelude::*;
use proptest::test_runner::Config;
use rand_core::{Rng, SeedableRng};

/// Cases with elongated and correlated covariances (anisotropy up to 10⁴), robot direction
/// random or along an eigenvector, and slack beyond the exact boundary biased towards zero.
fn cases() -> impl Strategy<Value = (Case, f64, f64)> {
    (
        (-3.0..3.0f64, -3.0..3.0f64),
        -3.0..0.3f64,
        prop_oneof![1 => Just(0.0), 4 => 0.0..4.0f64],
        0.0..std::f64::consts::PI,
        prop_oneof![1 => (0u8..4).prop_map(|k| f64::from(k) * std::f64::consts::FRAC_PI_2), 3 => 0.0..std::f64::consts::TAU],
        0.1..1.0f64,
        0.01..0.3f64,
        prop_oneof![3 => Just(0.0), 2 => -1e-3..1e-3, 1 => -0.05..0.5],
    )
        .prop_map(|(mu, l1, an, th, phi, rc, eps, slack)| {
            let l1 = 10f64.powf(l1);
            let c = Case { mu, cov: covariance(l1, l1 / 10f64.powf(an), th), rc, eps }.rounded();
            (c, th + phi, slack)
        })
}

/// `cases` cases from seed `0xe7ac7`, or what the environment says (`drcc_tests::prop`).
fn config(cases: u32) -> Config {
    drcc_tests::prop::config("exact_property", cases, 0xe7ac7)
}

/// The distance along direction `phi` from `μ` at which the core's exact model
/// (`drcc_core::risk::evaluate`, `f32`) turns feasible (`boundary_distance`'s bisection between
/// `r_c` and 10⁴ m); `None` if it is not feasible at 10⁴ m.
fn core_boundary_distance(c: &Case, phi: f64) -> Option<f64> {
    boundary_distance(c, phi, &|c, p| {
        f64::from(core_value(RiskModel::Exact, c, p))
    })
}

fn well_conditioned(c: &Case) -> bool {
    let det = c.cov.0 * c.cov.2 - c.cov.1 * c.cov.1;
    det > 1e-10 * (c.cov.0 + c.cov.2).powi(2)
}

proptest! {
    #![proptest_config(config(128))]

    /// `δ²` agrees with the dense-search oracle and never exceeds it (the safe side).
    #[test]
    fn delta2_matches_dense_search((c, phi, slack) in cases(), far in 1.0..12.0f64) {
        prop_assume!(well_conditioned(&c));
        let p = c.robot(phi, c.rc * far * (1.0 + slack) + 0.01);
        // The core sees the offset a = p − μ rounded to f32; so does the oracle.
        let a = Vec2::new((p.0 - c.mu.0) as f32, (p.1 - c.mu.1) as f32);
        let pa = (c.mu.0 + f64::from(a.x), c.mu.1 + f64::from(a.y));
        let want = exact_delta2(&c, pa).0;
        let cov = Sym2::new(c.cov.0 as f32, c.cov.1 as f32, c.cov.2 as f32);
        let got = mahalanobis_to_disk(cov, a, c.rc as f32);
        prop_assert!(got <= want * (1.0 + 1e-7) + 1e-12, "got {got} above oracle {want}");
        prop_assert!((want - got) <= 1e-6 * want + 1e-12, "got {got}, oracle {want}");
    }

    /// Whenever the exact bound holds, every family stays within ε.
    #[test]
    fn exact_bound_holds_for_every_family((c, phi, slack) in cases()) {
        prop_assume!(well_conditioned(&c));
        let rho = boundary_distance(&c, phi, &exact_value);
        prop_assume!(rho.is_some());
        let p = c.robot(phi, rho.unwrap() * (1.0 + slack));
        prop_assume!(core_value(RiskModel::Exact, &c, p) <= 0.0);
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(c.mu.0.to_bits() ^ phi.to_bits());
        for v in verdicts(&c, p, &mut rng) {
            prop_assert!(!v.violates(), "{c:?} robot {p:?}: {v:?}");
        }
        // The worst case itself: its atom alone has mass 1/(1 + δ²) ≥ every family's risk.
        let (atom, q, _) = worst_case(&c, p);
        prop_assert!(collides(&c, p, atom));
        prop_assert!(q <= c.eps * (1.0 + 1e-5), "worst case {q} > ε = {} at {p:?}", c.eps);
    }

    /// Tightness of the core's exact model: at the first position along a ray that the core's
    /// `Exact` model accepts (bisection on `drcc_core::risk::evaluate`), the Marshall–Olkin
    /// worst-case distribution of the f64 oracle collides with probability ε — its atom carries
    /// `1/(1 + δ²) = ε` within 1e-3 relative, and a Monte Carlo of the whole mixture is within
    /// the two-sided binomial margin. A core that is optimistic puts the boundary where the
    /// worst case exceeds ε; one that is conservative by more than 0.1 % of `δ²` puts it where
    /// the worst case is below ε by more than the tolerance.
    #[test]
    fn exact_bound_is_attained_on_the_boundary((c, phi, _slack) in cases()) {
        prop_assume!(well_conditioned(&c));
        let rho = core_boundary_distance(&c, phi);
        prop_assume!(rho.is_some());
        let p = c.robot(phi, rho.unwrap());
        let (atom, q, rest) = worst_case(&c, p);
        prop_assert!(collides(&c, p, atom));
        // The atom alone carries almost all of ε.
        prop_assert!(q >= c.eps * (1.0 - 1e-3) && q <= c.eps * (1.0 + 1e-3), "q = {q}, ε = {} at the core's boundary {p:?}", c.eps);
        // Monte Carlo of the whole mixture: within the two-sided binomial margin of ε.
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(c.cov.1.to_bits() ^ phi.to_bits());
        let n = MC_SAMPLES;
        let mut hits = 0usize;
        for _ in 0..n {
            let u = (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
            let x = if u < q { atom } else { draw(&rest, Family::Gaussian, &mut rng) };
            hits += usize::from(collides(&c, p, x));
        }
        let f = hits as f64 / n as f64;
        let margin = 5.0 * (c.eps * (1.0 - c.eps) / n as f64).sqrt() + 1.0 / n as f64;
        prop_assert!((f - c.eps).abs() <= margin, "frequency {f} vs ε {} ± {margin}", c.eps);
    }

    /// Exact ≤ Tight ≤ Paper, value by value. The core's exact value is held against the f64
    /// oracle of the tight bound (`drcc_tests::tight_value`), not the core's own tight value
    /// (which the exact model's minimum would make true by construction): the exact model is
    /// never more conservative than Cantelli. The core's tight and paper values are two
    /// different formulas; 1e-5 relative slack for their `f32` rounding (for the exact value
    /// against the oracle, times `ρ/d`: the core rounds `p − μ` to `f32`, which moves the
    /// clearance `d` by an ulp of `ρ`).
    #[test]
    fn exact_tight_paper_ordering((c, phi, slack) in cases(), far in 1.0..6.0f64) {
        let p = c.robot(phi, c.rc * far * (1.0 + slack) + 0.01);
        let (e, t, pa) = (
            core_value(RiskModel::Exact, &c, p),
            core_value(RiskModel::Tight, &c, p),
            core_value(RiskModel::Paper, &c, p),
        );
        let (_, _, rho, d) = geometry(&c, p);
        if d > 0.0 {
            let t64 = tight_value(&c, p).min(f64::from(risk::RISK_CAP));
            let tol = 1e-5 * (1.0 + t64.abs()) * (rho / d).max(1.0);
            prop_assert!(f64::from(e) <= t64 + tol, "core exact {e} > oracle tight {t64}");
        }
        let tol = |v: f32| 1e-5 * v.abs().max(1.0);
        prop_assert!(t <= pa + tol(pa), "tight {t} > paper {pa}");
    }
}

/// The DESIGN's example: Σ = diag(1, 0.01), robot 2 m away at 45°: the exact worst case is
/// about 0.0094 while the paper's bound is about 0.197 (twenty times more conservative).
#[test]
fn design_example_exact_versus_paper() {
    let c = Case {
        mu: (0.0, 0.0),
        cov: (1.0, 0.0, 0.01),
        rc: 0.4,
        eps: 0.05,
    }
    .rounded();
    let p = c.robot(std::f64::consts::FRAC_PI_4, 2.0);
    let m = Moments {
        mean: Vec2::ZERO,
        cov: Sym2::new(1.0, 0.0, 0.01),
    };
    let pv = Vec2::new(p.0 as f32, p.1 as f32);
    let exact = risk::evaluate(RiskModel::Exact, pv, &m, 0.4, 0.05);
    let paper = risk::evaluate(RiskModel::Paper, pv, &m, 0.4, 0.05);
    assert!((exact.bound - 0.0094).abs() < 5e-4, "exact {}", exact.bound);
    assert!((paper.bound - 0.197).abs() < 5e-3, "paper {}", paper.bound);
    assert!(exact.value <= 0.0 && paper.value > 0.0);
}

/// The largest relative optimism of the core's exact bound allowed against the f64 oracle:
/// 1e-6, about 16 ulp of `f32` (the bound `1/(1 + δ²)` and the value are rounded to `f32` once,
/// and the solve's `δ²` is exact to about 1e-12; see [`drcc_core::exact`]).
const EXACT_OPTIMISM_TOL: f64 = 1e-6;

/// Nearly singular covariances (anisotropy 10² to 10⁶) with the robot along the minor axis, or
/// within a small angle of it: there `nᵀΣn` cancels in `f32`, and the exact model's minimum with
/// Cantelli's value (DESIGN §1.4b) must not pick up that cancellation. Against the f64 dense
/// search of `drcc_tests::exact_delta2` (fed the same `f32` offset `p − μ` the core sees), the
/// core's bound `1/(1 + δ²)` is never below the oracle's by more than [`EXACT_OPTIMISM_TOL`]
/// relative, nor its value below the oracle's by more than one `f32` ulp plus that times
/// `1 + value` (the scale on which a relative error of `δ²` moves it). 20 000 deterministic cases and the covariance of
/// issue 25, `Σ = (0.02292, 0.04518, 0.08921)`, where `f32` gave 1.1e-4 relative.
#[test]
fn exact_never_optimistic_for_nearly_singular_covariances() {
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(0x5196);
    let mut uni =
        |lo: f64, hi: f64| lo + (hi - lo) * ((rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64);
    let mut worst = (0.0f64, 0.0f64, String::new());
    let mut checked = 0usize;
    for i in 0..20_000 {
        let (cov, theta) = if i < 64 {
            // Issue 25's covariance; its minor axis by eigen-decomposition.
            let (a, b, c) = (0.02292f64, 0.04518f64, 0.08921f64);
            ((a, b, c), 0.5 * (2.0 * b).atan2(a - c))
        } else {
            let l1 = 10f64.powf(uni(-3.0, 0.5));
            let th = uni(0.0, std::f64::consts::PI);
            (covariance(l1, l1 / 10f64.powf(uni(2.0, 6.0)), th), th)
        };
        let c = Case {
            mu: (uni(-2.0, 2.0), uni(-2.0, 2.0)),
            cov,
            rc: uni(0.1, 1.0),
            eps: uni(0.01, 0.3),
        }
        .rounded();
        // Minor axis (θ + π/2), either way, off by up to 10^-1 rad in a third of the cases.
        let off = if i % 3 == 0 {
            uni(-1.0, 1.0) * 10f64.powf(uni(-5.0, -1.0))
        } else {
            0.0
        };
        let phi = theta + std::f64::consts::FRAC_PI_2 * if i % 2 == 0 { 1.0 } else { -1.0 } + off;
        let dir = (phi.cos(), phi.sin());
        // Clearance 1 to 30 standard deviations along that direction: bounds from 0.5 to 1e-3.
        let sd = c.quad(dir).sqrt();
        let p = c.robot(phi, c.rc + sd * 10f64.powf(uni(0.0, 1.5)));
        let m = Moments {
            mean: Vec2::new(c.mu.0 as f32, c.mu.1 as f32),
            cov: Sym2::new(c.cov.0 as f32, c.cov.1 as f32, c.cov.2 as f32),
        };
        let pv = Vec2::new(p.0 as f32, p.1 as f32);
        let got = risk::evaluate(RiskModel::Exact, pv, &m, c.rc as f32, c.eps as f32);
        if got.clearance <= 0.0 {
            continue;
        }
        // The oracle sees the core's f32 offset.
        let a = pv - m.mean;
        let pa = (c.mu.0 + f64::from(a.x), c.mu.1 + f64::from(a.y));
        let (d2, _) = exact_delta2(&c, pa);
        let bound = 1.0 / (1.0 + d2);
        let value = -1.0 + (1.0 - c.eps) / (c.eps * d2);
        let rel_bound = (bound - f64::from(got.bound)) / bound;
        // The value is an f32 near −1 where the bound is small: its own rounding (one ulp) is
        // allowed on top of the relative tolerance.
        let ulp = {
            let v = (value as f32).abs();
            f64::from(f32::from_bits(v.to_bits() + 1)) - f64::from(v)
        };
        let rel_value = if value < f64::from(risk::RISK_CAP) {
            (value - f64::from(got.value) - ulp).max(0.0) / (1.0 + value)
        } else {
            0.0
        };
        checked += 1;
        let opt = rel_bound.max(rel_value);
        if opt > worst.0 {
            worst = (
                opt,
                rel_bound,
                format!(
                    "case {i}: {c:?} robot {p:?}: core {got:?}, oracle bound {bound:.8e} value {value:.8e}"
                ),
            );
        }
    }
    eprintln!(
        "{checked} nearly singular cases: worst optimism {:.3e} relative (bound {:.3e}) at {}",
        worst.0, worst.1, worst.2
    );
    assert!(
        checked > 19_000,
        "only {checked} cases with positive clearance"
    );
    assert!(
        worst.0 <= EXACT_OPTIMISM_TOL,
        "the exact model is optimistic by {:.3e} > {EXACT_OPTIMISM_TOL:e} relative at {}",
        worst.0,
        worst.2
    );
}
