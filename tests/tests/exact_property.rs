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
/// (`drcc_core::risk::evaluate`, `f32`) turns feasible, by bisection between `r_c` and 10⁴ m;
/// `None` if it is not feasible at 10⁴ m.
fn core_boundary_distance(c: &Case, phi: f64) -> Option<f64> {
    let at = |rho: f64| core_value(RiskModel::Exact, c, c.robot(phi, rho));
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
