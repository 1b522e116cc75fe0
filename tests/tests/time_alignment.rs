//! Time alignment: the robot's planned position `p[k+1]` (index `k` of `Plan::positions`) is
//! checked against the pedestrians' moments of the same step `k`, never of a neighbouring one.
//!
//! Every scene has pedestrians whose moments change from step to step (walking at 1.5 m/s,
//! 0.15 m a step, with covariances growing in time), and every number is checked against an
//! `f64` oracle that pairs `positions[k]` with `moments[k]` explicitly: the risk summary
//! (maximum and score), the fast feasibility check with its distance screen, and the plans of
//! `Controller::step`. Evaluating step `k` against the moments of step `k − 1` (issue 25's
//! first surviving mutant) fails all three.

use drcc_core::cem::{self, RiskContext, Screen};
use drcc_core::{
    ControllerConfig, Moments, PaperController, PaperPredictions, RiskModel, Status, Sym2, Vec2,
};
use drcc_tests::{Case, constant_velocity, paper_value, tight_value, uniform_f32};
use rand_core::SeedableRng;

const RC: f32 = 0.4;

/// Two pedestrians crossing the robot's straight path from (−3, 0) to (3, 0) at 1.5 m/s, one
/// from below and one from above, with covariances growing with the time ahead `t`.
fn crossing() -> PaperPredictions {
    let mut preds = PaperPredictions::new();
    let up = constant_velocity(Vec2::new(0.0, -3.0), Vec2::new(0.2, 1.5), 0, |t| {
        Sym2::new(0.01 + 0.04 * t, 0.01 * t, 0.01 + 0.02 * t)
    });
    let down = constant_velocity(Vec2::new(1.5, 3.5), Vec2::new(-0.3, -1.5), 0, |t| {
        Sym2::isotropic(0.02 + 0.03 * t)
    });
    preds.push(1, &up).unwrap();
    preds.push(2, &down).unwrap();
    preds
}

fn case_of(m: &Moments, eps: f32) -> Case {
    Case {
        mu: (f64::from(m.mean.x), f64::from(m.mean.y)),
        cov: (
            f64::from(m.cov.xx),
            f64::from(m.cov.xy),
            f64::from(m.cov.yy),
        ),
        rc: f64::from(RC),
        eps: f64::from(eps),
    }
}

/// The `f64` oracle of `cem::risk_summary`: `positions[k]` against `moments[k]` of every
/// pedestrian, `max_{i,k}` and `Σ_k γ^{k+1} max_i` of the value (capped at `RISK_CAP`, like the
/// core); `None` if a position penetrates a mean (the core's penetration value is not an
/// oracle's business).
fn oracle(
    model: RiskModel,
    preds: &PaperPredictions,
    positions: &[Vec2; 40],
    eps: f32,
) -> Option<(f64, f64)> {
    let value = match model {
        RiskModel::Paper => paper_value,
        RiskModel::Tight => tight_value,
        _ => unreachable!("paper and tight only"),
    };
    let cap = f64::from(drcc_core::risk::RISK_CAP);
    let (mut max, mut score, mut g) = (-1.0f64, 0.0f64, 1.0f64);
    for (k, p) in positions.iter().enumerate() {
        g *= f64::from(0.99f32);
        let mut step = -1.0f64;
        for ped in preds.steps() {
            let v = value(&case_of(&ped[k], eps), (f64::from(p.x), f64::from(p.y)));
            if !v.is_finite() {
                return None;
            }
            step = step.max(v.min(cap));
        }
        max = max.max(step);
        score += g * step;
    }
    Some((max, score))
}

fn context(model: RiskModel, eps: f32) -> RiskContext {
    RiskContext {
        model,
        collision_radius: RC,
        epsilon: eps,
        discount: 0.99,
    }
}

/// A plan of constant velocity with a random turn: from (−3, 0) towards (3, 0) at up to 2 m/s,
/// bending up or down, so that it passes the crossing pedestrians at many distances.
fn random_positions(rng: &mut rand_pcg::Pcg64Mcg) -> [Vec2; 40] {
    let (vx, vy, turn) = (
        uniform_f32(rng, 0.5, 2.0),
        uniform_f32(rng, -0.6, 0.6),
        uniform_f32(rng, -0.05, 0.05),
    );
    let mut p = Vec2::new(-3.0, 0.0);
    core::array::from_fn(|k| {
        let v = Vec2::new(vx, vy + turn * k as f32);
        p += v * 0.1;
        p
    })
}

/// `cem::risk_summary` (the CEM's full evaluation, the batched path's reference) against the
/// oracle, for the paper and tight models: maximum within 1e-4 of `max(1, |oracle|)`, score
/// within 1e-4 of the sum of `|terms|`.
#[test]
fn risk_summary_pairs_each_position_with_its_step() {
    let preds = crossing();
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(0x7a11);
    let mut checked = 0;
    for model in [RiskModel::Paper, RiskModel::Tight] {
        for i in 0..500 {
            let eps = [0.05, 0.1, 0.15][i % 3];
            let pos = random_positions(&mut rng);
            let Some((max, score)) = oracle(model, &preds, &pos, eps) else {
                continue;
            };
            let s = cem::risk_summary(&context(model, eps), &pos, preds.steps());
            let scale = 40.0 * max.abs().max(1.0);
            assert!(
                (f64::from(s.max_risk) - max).abs() <= 1e-4 * max.abs().max(1.0),
                "{model:?} plan {i}: core max risk {} vs oracle {max}",
                s.max_risk
            );
            assert!(
                (f64::from(s.score) - score).abs() <= 1e-4 * scale,
                "{model:?} plan {i}: core score {} vs oracle {score}",
                s.score
            );
            checked += 1;
        }
    }
    assert!(checked > 500, "only {checked} plans without penetration");
}

/// `cem::is_feasible` (the streaming path's check, with its distance screen from
/// `cem::Screen::build`) agrees with the oracle's sign on every plan whose oracle maximum is not
/// within 1e-4 of 0, and the plans include both answers.
#[test]
fn feasibility_screen_pairs_each_position_with_its_step() {
    let preds = crossing();
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(0x5c4ee);
    let (mut feasible, mut infeasible) = (0, 0);
    for model in [RiskModel::Paper, RiskModel::Tight] {
        for i in 0..1000 {
            let eps = [0.05, 0.1, 0.15][i % 3];
            let ctx = context(model, eps);
            let mut screen = Screen::<40, 16>::new();
            screen.build(&ctx, preds.steps(), None);
            let pos = random_positions(&mut rng);
            let Some((max, _)) = oracle(model, &preds, &pos, eps) else {
                continue;
            };
            if max.abs() <= 1e-4 {
                continue;
            }
            let got = screen.is_feasible(&ctx, &pos, preds.steps());
            assert_eq!(
                got,
                max <= 0.0,
                "{model:?} plan {i}: is_feasible {got}, oracle max risk {max}"
            );
            if got {
                feasible += 1;
            } else {
                infeasible += 1;
            }
        }
    }
    assert!(
        feasible > 50 && infeasible > 50,
        "{feasible} feasible, {infeasible} infeasible plans: both answers must be exercised"
    );
}

/// Through `Controller::step`, for the paper's controller and the smooth default, in a closed
/// loop past the crossing pedestrians (their moments re-based every step, as a forecaster's
/// would be): every plan's reported maximum risk equals the oracle's for its positions, and
/// every plan reported feasible is feasible by the oracle.
#[test]
fn controller_plans_are_checked_against_the_moments_of_their_step() {
    for cfg in [ControllerConfig::PAPER, ControllerConfig::default()] {
        let mut ctl = PaperController::new(cfg).unwrap();
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(0xa119);
        let (mut robot, goal) = (Vec2::new(-3.0, 0.0), Vec2::new(3.0, 0.0));
        let mut feasible = 0;
        for step in 0..40 {
            let mut preds = PaperPredictions::new();
            let up = constant_velocity(Vec2::new(0.0, -3.0), Vec2::new(0.2, 1.5), step, |t| {
                Sym2::new(0.01 + 0.04 * t, 0.01 * t, 0.01 + 0.02 * t)
            });
            let down = constant_velocity(Vec2::new(1.5, 3.5), Vec2::new(-0.3, -1.5), step, |t| {
                Sym2::isotropic(0.02 + 0.03 * t)
            });
            preds.push(1, &up).unwrap();
            preds.push(2, &down).unwrap();
            let plan = *ctl.step(robot, goal, &preds, &mut rng).unwrap();
            let (max, _) = oracle(RiskModel::Paper, &preds, &plan.positions, 0.05)
                .expect("the plans never overlap a pedestrian's mean");
            assert!(
                (f64::from(plan.max_risk) - max).abs() <= 1e-4 * max.abs().max(1.0),
                "step {step}: plan max risk {} vs oracle {max}",
                plan.max_risk
            );
            if plan.status == Status::Feasible {
                assert!(
                    max <= 1e-4,
                    "step {step}: a feasible plan has oracle risk {max}"
                );
                feasible += 1;
            }
            robot += plan.control * 0.1;
        }
        assert!(feasible >= 30, "only {feasible} of 40 plans feasible");
    }
}
