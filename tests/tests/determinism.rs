//! Same seed and inputs → bit-identical outputs, twice in one process.

use drcc_core::{ControllerConfig, Moments, PaperController, PaperPredictions, Plan, Sym2, Vec2};
use rand_core::SeedableRng;

fn bits(p: &Plan<40>) -> Vec<u32> {
    let mut v = vec![
        p.control.x.to_bits(),
        p.control.y.to_bits(),
        p.cost.to_bits(),
    ];
    v.extend([
        p.max_risk.to_bits(),
        p.risk_score.to_bits(),
        p.feasible_candidates,
    ]);
    for (u, q) in p.inputs.iter().zip(p.positions.iter()) {
        v.extend([u.x.to_bits(), u.y.to_bits(), q.x.to_bits(), q.y.to_bits()]);
    }
    v
}

fn episode(seed: u64) -> Vec<Vec<u32>> {
    let mut ctl = PaperController::new(ControllerConfig::default()).unwrap();
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
    let mut robot = Vec2::new(-3.0, 0.5);
    let goal = Vec2::new(3.0, 0.0);
    let mut out = Vec::new();
    for t in 0..15 {
        let mut preds = PaperPredictions::new();
        for i in 0..6u32 {
            let mut steps = [Moments::default(); 40];
            for (k, m) in steps.iter_mut().enumerate() {
                let tau = (t + k + 1) as f32 * 0.1;
                let base = Vec2::new(-2.0 + i as f32, if i % 2 == 0 { -2.0 } else { 2.0 });
                let v = Vec2::new(0.1, if i % 2 == 0 { 0.8 } else { -0.8 });
                *m = Moments {
                    mean: base + v * tau,
                    cov: Sym2::new(0.02 * tau, 0.01 * tau, 0.03 * tau),
                };
            }
            preds.push(i, &steps).unwrap();
        }
        let plan = ctl.step(robot, goal, &preds, &mut rng).unwrap();
        out.push(bits(plan));
        robot += plan.control * 0.1;
    }
    out
}

#[test]
fn bit_identical_twice() {
    let a = episode(11);
    let b = episode(11);
    assert_eq!(a, b);
    // And the seed matters (the comparison above is not vacuous).
    assert_ne!(a, episode(12));
}

/// The core's square root with the feature `std` (the standard library's `f32::sqrt`, which
/// this crate enables) is `libm::sqrtf` (what the core uses without it, on the Cortex-M4F
/// among others) bit for bit: every `f32` whose top 20 bits are any pattern, with random low
/// bits, plus the special values (both are IEEE 754 correctly rounded square roots).
#[test]
fn std_square_root_is_libm_bit_for_bit() {
    let mut seed = 0x9E37_79B9_7F4A_7C15u64;
    let check = |x: f32| {
        let (a, b) = (drcc_core::geom::sqrtf(x), libm::sqrtf(x));
        assert!(
            a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()),
            "sqrt({x:e}) = {a:e} (core) vs {b:e} (libm)"
        );
    };
    for high in 0u32..1 << 20 {
        seed = seed.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
        check(f32::from_bits(high << 12 | (seed >> 52) as u32));
    }
    for x in [
        0.0,
        -0.0,
        f32::MIN_POSITIVE,
        f32::from_bits(1),
        f32::MAX,
        f32::INFINITY,
        -1.0,
        f32::NAN,
        4.0,
        4.0f32.next_up(),
    ] {
        check(x);
    }
}
