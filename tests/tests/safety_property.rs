//! The property the user asked for: **whenever the core's bound holds, the collision
//! probability is at most ε** — for every distribution with the forecast's mean and covariance,
//! not only the Gaussian — for the paper's bound, the tight half-plane bound and the exact bound
//! for the disk, each evaluated by `drcc_core::risk::evaluate`. And the power of that check:
//! the same harness rejects deliberately wrong bounds (the `harness_check_*` tests).
//!
//! Cases are biased towards nearly tight constraints (the robot placed on or just beyond the
//! boundary of the bound along a random or eigen-aligned direction) and include strongly
//! anisotropic and correlated covariances. Each accepted case is checked against the families of
//! `drcc_tests::Family` (Gaussian, bimodal mixture, Student-t, and exact two/three-point
//! distributions that make Cantelli's and Markov's inequalities tight), with a one-sided
//! binomial margin of five standard deviations for the sampled ones. The core computes in
//! `f32`: its agreement with the `f64` oracle, and ε, are allowed its stated rounding
//! (`drcc_tests::f32_rounding`: the condition numbers of `nᵀΣn` and of the clearance, 16 ulp
//! each), which matters only for nearly singular covariances with the robot along the minor
//! axis (about 1e-4 relative at anisotropy 10³) or the robot close to the disk.
//!
//! Depth and seed: 192 cases from a fixed seed by default; `PROPTEST_CASES` and
//! `DRCC_PROPTEST_SEED` override them (`drcc_tests::prop`, docs/testing.md).

use drcc_core::risk::RiskModel;
use drcc_tests::{
    Case, Family, P2, boundary_distance, collides, core_value, covariance, exact_value,
    f32_rounding, gaussian_value, paper_value, tight_value, verdicts, worst_case, wrong_reflected,
    wrong_without_epsilon,
};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};
use rand_core::SeedableRng;

/// Case, direction and relative slack beyond the boundary.
fn cases() -> impl Strategy<Value = (Case, f64, f64)> {
    let phi_offset = prop_oneof![
        2 => (0u8..4).prop_map(|k| f64::from(k) * std::f64::consts::FRAC_PI_2),
        3 => 0.0..std::f64::consts::TAU,
    ];
    // Relative offset from the oracle's boundary: both sides, mostly very close, so the core's
    // own decision (not the oracle's) is what the property tests.
    let slack = prop_oneof![
        3 => Just(0.0),
        3 => -1e-3..1e-3,
        2 => -0.05..0.05,
        1 => 0.0..1.0,
    ];
    (
        (-3.0..3.0f64, -3.0..3.0f64),
        -4.0..0.5f64,
        prop_oneof![1 => Just(0.0), 3 => 0.0..3.0f64],
        0.0..std::f64::consts::PI,
        phi_offset,
        0.1..1.0f64,
        0.01..0.3f64,
        slack,
    )
        .prop_map(|(mu, log_l1, log_aniso, theta, phi_off, rc, eps, slack)| {
            let l1 = 10f64.powf(log_l1);
            let l2 = l1 / 10f64.powf(log_aniso);
            let case = Case {
                mu,
                cov: covariance(l1, l2, theta),
                rc,
                eps,
            }
            .rounded();
            (case, theta + phi_off, slack)
        })
}

fn seed_of(c: &Case, phi: f64) -> u64 {
    (c.mu.0.to_bits() ^ c.cov.1.to_bits().rotate_left(17) ^ phi.to_bits().rotate_left(31))
        .wrapping_mul(0x9e37_79b9_7f4a_7c15)
}

/// The properties' configuration: 192 cases from seed `0x5afe`, or what the environment says.
fn config() -> Config {
    drcc_tests::prop::config("safety_property", 192, 0x5afe)
}

/// The harness checks' configuration: always the fixed default (they measure the harness's
/// power on a fixed set of cases; the environment does not deepen them).
fn harness_config() -> Config {
    Config {
        cases: 192,
        rng_seed: RngSeed::Fixed(0x5afe),
        failure_persistence: None,
        ..Config::default()
    }
}

/// Places the robot on the boundary of `bound` (times `1 + slack`), and returns the position if
/// the core's model accepts it.
fn accepted(
    model: RiskModel,
    bound: &dyn Fn(&Case, P2) -> f64,
    c: &Case,
    phi: f64,
    slack: f64,
) -> Option<P2> {
    let rho = boundary_distance(c, phi, bound)?;
    let p = c.robot(phi, rho * (1.0 + slack));
    (core_value(model, c, p) <= 0.0).then_some(p)
}

/// What every bound's property checks, for `model` with its `f64` oracle `bound`: the robot on
/// the oracle's boundary times `1 + slack` along `phi` ([`accepted`]; a case the core's model
/// does not accept is rejected), the core agreeing with the oracle to 1e-4 plus its stated f32
/// rounding (`drcc_tests::f32_rounding`), and every family's collision probability within its
/// limit plus ε times that rounding. Returns the accepted position.
fn bound_holds(
    model: RiskModel,
    bound: &dyn Fn(&Case, P2) -> f64,
    c: &Case,
    phi: f64,
    slack: f64,
) -> Result<P2, TestCaseError> {
    let Some(p) = accepted(model, bound, c, phi, slack) else {
        return Err(TestCaseError::reject(
            "the core's model does not accept the position",
        ));
    };
    let want = bound(c, p);
    let got = f64::from(core_value(model, c, p));
    let rounding = f32_rounding(c, p) * (1.0 + want.abs());
    prop_assert!(
        (got - want).abs() <= 1e-4 * want.abs().max(1.0) + rounding,
        "core {got} vs oracle {want}"
    );
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed_of(c, phi));
    for v in verdicts(c, p, &mut rng) {
        prop_assert!(
            v.probability <= v.limit + c.eps * rounding,
            "{c:?} robot {p:?}: {v:?} (rounding {rounding:e})"
        );
    }
    Ok(p)
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn paper_bound_holds_for_every_family((c, phi, slack) in cases()) {
        bound_holds(RiskModel::Paper, &paper_value, &c, phi, slack)?;
    }

    #[test]
    fn tight_bound_holds_for_every_family((c, phi, slack) in cases()) {
        bound_holds(RiskModel::Tight, &tight_value, &c, phi, slack)?;
    }

    /// The exact bound for the disk (DESIGN §1.4b), through `drcc_core` like the two above:
    /// the robot on the f64 oracle's exact boundary (dense search over the disk,
    /// `drcc_tests::exact_value`) times `1 + slack`, kept when the core's `Exact` model accepts
    /// it; the core agrees with the oracle, every family stays within ε, and so does the
    /// Marshall–Olkin worst case (its atom alone carries `1/(1 + δ²)`).
    #[test]
    fn exact_bound_holds_for_every_family((c, phi, slack) in cases()) {
        let p = bound_holds(RiskModel::Exact, &exact_value, &c, phi, slack)?;
        let (atom, q, _) = worst_case(&c, p);
        prop_assert!(collides(&c, p, atom));
        prop_assert!(q <= c.eps * (1.0 + 1e-5), "worst case {q} > ε = {} at {p:?}", c.eps);
    }

    /// The tight form is never more conservative than the paper's.
    #[test]
    fn tight_never_more_conservative((c, phi, slack) in cases()) {
        let rho = 0.05 + c.rc * (1.0 + slack) + slack;
        let p = c.robot(phi, rho);
        prop_assert!(core_value(RiskModel::Tight, &c, p) <= core_value(RiskModel::Paper, &c, p));
    }

    /// The paper's bound is linear in `Σ`: a forecast whose spread is scaled by `τ` (covariance
    /// by `τ²`) gives at `ε` the constraint values of the unscaled forecast at `ε/τ²`. So a
    /// forecaster that is over- or under-confident by a factor acts on the controller as a
    /// change of `ε` (docs/forecasters.md).
    #[test]
    fn paper_spread_and_epsilon_trade_one_for_one(
        (c, phi, slack) in cases(),
        tau in 0.3..3.0f64,
    ) {
        let p = c.robot(phi, 0.05 + c.rc * (1.0 + slack.abs()) + slack.abs());
        let t2 = tau * tau;
        let wider = Case { cov: (c.cov.0 * t2, c.cov.1 * t2, c.cov.2 * t2), ..c }.rounded();
        let looser = Case { eps: c.eps / t2, ..c }.rounded();
        // Independent f64 oracle: the closed form of either case, which are equal in exact
        // arithmetic up to the f32 rounding of the inputs.
        let want = paper_value(&wider, p);
        let a = f64::from(core_value(RiskModel::Paper, &wider, p));
        let b = f64::from(core_value(RiskModel::Paper, &looser, p));
        let cap = f64::from(drcc_core::risk::RISK_CAP);
        let tol = 1e-4 * want.abs().max(1.0);
        prop_assert!((a - want.min(cap)).abs() <= tol, "scaled Σ: core {a} vs oracle {want}");
        prop_assert!((b - want.min(cap)).abs() <= tol, "ε/τ²: core {b} vs oracle {want}");
    }
}

/// Runs the harness on cases accepted by `bound` (robot on its boundary) and returns the first
/// counterexample found, if any, with the number of cases tried.
fn find_counterexample(
    bound: &dyn Fn(&Case, P2) -> f64,
    correlated_only: bool,
) -> (Option<(Case, P2, Family, f64)>, usize) {
    use proptest::strategy::ValueTree;
    let mut runner = proptest::test_runner::TestRunner::new(harness_config());
    let strategy = cases();
    for tried in 1..=300 {
        let (c, phi, slack) = strategy.new_tree(&mut runner).unwrap().current();
        if correlated_only && c.cov.1.abs() < 0.3 * (c.cov.0 * c.cov.2).sqrt() {
            continue;
        }
        let Some(rho) = boundary_distance(&c, phi, bound) else {
            continue;
        };
        let p = c.robot(phi, rho * (1.0 + slack.min(1e-3)));
        if bound(&c, p) > 0.0 {
            continue;
        }
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed_of(&c, phi));
        if let Some(v) = verdicts(&c, p, &mut rng).into_iter().find(|v| v.violates()) {
            return (Some((c, p, v.family, v.probability)), tried);
        }
    }
    (None, 300)
}

// The three `harness_check_*` tests below are checks of the test harness, not of the project:
// they call only the oracles and the Monte Carlo harness of `drcc_tests` (no `drcc_core` code),
// so no change to the core can make them fail. They show the harness's power — that the
// families and the boundary placement the properties above rely on do find a counterexample to
// a bound that is wrong — and fail if a change to `tests/src` takes that power away.

/// Harness check: the paper's bound without its `1/ε` is found unsafe.
#[test]
fn harness_check_finds_the_bound_without_one_over_epsilon_unsafe() {
    let (found, tried) = find_counterexample(&wrong_without_epsilon, false);
    let (c, p, family, prob) = found.expect("the harness must find a counterexample");
    eprintln!(
        "without 1/ε: after {tried} cases, {family:?} gives P = {prob:.4} > ε = {:.3} at {c:?}, robot {p:?}",
        c.eps
    );
    assert!(prob > c.eps);
}

/// Harness check: the reference code's reflected ellipse is found unsafe (for correlated
/// covariances), where the correct ellipse's oracle rejects the position.
#[test]
fn harness_check_finds_the_reference_reflected_ellipse_unsafe() {
    let (found, tried) = find_counterexample(&wrong_reflected, true);
    let (c, p, family, prob) = found.expect("the harness must find a counterexample");
    eprintln!(
        "reflected ellipse: after {tried} cases, {family:?} gives P = {prob:.4} > ε = {:.3} at {c:?}, robot {p:?}",
        c.eps
    );
    assert!(prob > c.eps);
    // The correct ellipse rejects that very position.
    assert!(paper_value(&c, p) > 0.0);
}

/// Harness check (sensitivity): the tight form with ε inflated by only 10 % is found unsafe by
/// the Cantelli atoms.
#[test]
fn harness_check_finds_a_tight_bound_ten_percent_too_loose_unsafe() {
    let loose = |c: &Case, p: P2| {
        tight_value(
            &Case {
                eps: c.eps * 1.1,
                ..*c
            },
            p,
        )
    };
    let (found, tried) = find_counterexample(&loose, false);
    let (c, _p, family, prob) = found.expect("the harness must find a counterexample");
    eprintln!(
        "tight ×1.1: after {tried} cases, {family:?} gives P = {prob:.5} > ε = {:.4}",
        c.eps
    );
    assert!(prob > c.eps);
}

/// The Gaussian chance constraint (a baseline) holds for Gaussian forecasts but is not
/// distributionally robust: the harness finds a non-Gaussian distribution with the same moments
/// that collides more often than ε, while the Gaussian family itself never does.
#[test]
fn gaussian_baseline_is_safe_for_gaussians_only() {
    use proptest::strategy::ValueTree;
    let (found, tried) = find_counterexample(&gaussian_value, false);
    let (c, _p, family, prob) = found.expect("a non-Gaussian counterexample must exist");
    eprintln!(
        "Gaussian baseline: after {tried} cases, {family:?} gives P = {prob:.4} > ε = {:.3}",
        c.eps
    );
    assert_ne!(family, Family::Gaussian);
    let mut runner = proptest::test_runner::TestRunner::new(harness_config());
    let strategy = cases();
    for _ in 0..64 {
        let (c, phi, slack) = strategy.new_tree(&mut runner).unwrap().current();
        let Some(rho) = boundary_distance(&c, phi, &gaussian_value) else {
            continue;
        };
        let p = c.robot(phi, rho * (1.0 + slack.abs()));
        if core_value(RiskModel::Gaussian, &c, p) > 0.0 {
            continue;
        }
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed_of(&c, phi));
        let v = verdicts(&c, p, &mut rng)
            .into_iter()
            .find(|v| v.family == Family::Gaussian)
            .unwrap();
        assert!(
            !v.violates(),
            "Gaussian family violates the Gaussian constraint: {v:?}"
        );
    }
}
