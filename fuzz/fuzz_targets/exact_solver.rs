//! `drcc_core::exact::{mahalanobis_to_disk, is_safe}` on arbitrary covariance, offset, radius
//! and level, restricted to what the controller can hand them: covariances that pass
//! `moments::check_covariance` (finite, |entry| ≤ 1e6, variances ≥ 0, det ≥ −1e-5·tr²), a
//! radius that passes the config check (0 < r_c ≤ 1e6), a per-pair level in [1e-12, 1) (the
//! joint allocation divides ε ≥ 1e-6 by P·K), and a finite offset (|a| ≤ 1e8).
//!
//! Invariants: `δ²` is finite and ≥ 0; `is_safe` agrees with
//! `constraint_value(mahalanobis_to_disk(..), ε) <= 0`; and, for every model, the controller's
//! fast feasibility check (`cem::is_feasible`, with its distance screen and, for the exact
//! model, the shortcut of its f64 Cantelli ceiling, `risk::exact_ceiling`, and the early-exit
//! solve) agrees with the full evaluation (`cem::risk_summary(..).max_risk <= 0`) on one
//! pedestrian at one step, as `cem` documents.
#![no_main]

use drcc_core::cem::{self, RiskContext, Screen};
use drcc_core::exact::{constraint_value, is_safe, mahalanobis_to_disk};
use drcc_core::moments::check_covariance;
use drcc_core::{Moments, RiskModel, Vec2};
use drcc_fuzz::Src;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let mut s = Src::new(data);
    let (xx, xy, yy) = (s.f32_pos(), s.f32(), s.f32_pos());
    let Ok(cov) = check_covariance(xx, xy, xy, yy, 0, 0) else {
        return;
    };
    let a = Vec2::new(s.f32(), s.f32());
    let r_c = s.f32_pos();
    let eps = s.f32_pos();
    // Offsets: planned positions can leave the ±1e6 input box by the horizon's travel.
    if !a.is_finite() || a.max_abs() > 1.0e8 {
        return;
    }
    // ε: the configuration's ε ≥ 1e-6, divided by P·K under the joint allocation; 1e-12 covers
    // P·K up to 1e6 (a subnormal ε is out of reach).
    if !(r_c > 0.0 && r_c <= 1.0e6) || !(eps >= 1.0e-12 && eps < 1.0) {
        return;
    }

    let d2 = mahalanobis_to_disk(cov, a, r_c);
    assert!(
        d2.is_finite() && d2 >= 0.0,
        "delta2 = {d2} for {cov:?} {a:?} r_c={r_c}"
    );
    // is_safe also applies risk::evaluate's f32 clearance test (d = |a| − r_c > 0).
    let full = a.norm() - r_c > 0.0 && constraint_value(d2, eps) <= 0.0;
    let safe = is_safe(cov, a, r_c, eps);
    assert_eq!(
        safe,
        full,
        "is_safe disagrees with constraint_value: delta2={d2} value={} cov={cov:?} a={a:?} r_c={r_c} eps={eps}",
        constraint_value(d2, eps)
    );

    // The controller's fast path against the full evaluation, one pedestrian at one step:
    // the pedestrian's mean at the origin, the robot at `a`.
    let model = match s.u8() % 4 {
        0 => RiskModel::Paper,
        1 => RiskModel::Tight,
        2 => RiskModel::Exact,
        _ => RiskModel::ReferenceCompat,
    };
    let mean = if s.bool() {
        Vec2::ZERO
    } else {
        Vec2::new(s.f32(), s.f32())
    };
    if !mean.is_finite() || mean.max_abs() > 1.0e6 {
        return;
    }
    let p = mean + a;
    if !p.is_finite() {
        return;
    }
    let ctx = RiskContext {
        model,
        collision_radius: r_c,
        epsilon: eps,
        discount: 0.99,
    };
    let preds = [[Moments { mean, cov }; 1]; 1];
    let mut screen = Screen::<1, 1>::new();
    screen.build(&ctx, &preds, None);
    let positions = [p];
    let fast = screen.is_feasible(&ctx, &positions, &preds);
    let summary = cem::risk_summary(&ctx, &positions, &preds);
    assert!(
        summary.max_risk.is_finite(),
        "max_risk {}",
        summary.max_risk
    );
    assert_eq!(
        fast,
        summary.max_risk <= 0.0,
        "is_feasible disagrees with risk_summary: model={model:?} max_risk={} cov={cov:?} mean={mean:?} p={p:?} r_c={r_c} eps={eps} safe_r2={:?}",
        summary.max_risk,
        screen.safe_distance_squared(0, 0)
    );
});
