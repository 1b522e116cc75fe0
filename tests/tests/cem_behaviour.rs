//! Behaviour of the constrained CEM in small scenes whose right answer is known.

use drcc_core::cem::{self, RiskContext};
use drcc_core::dynamics::SingleIntegrator;
use drcc_core::{ControllerConfig, Moments, PaperController, PaperPredictions, Status, Sym2, Vec2};
use drcc_tests::{Case, paper_value};
use rand_core::{Rng, SeedableRng};

fn standing(mean: Vec2, var: f32) -> [Moments; 40] {
    [Moments {
        mean,
        cov: Sym2::isotropic(var),
    }; 40]
}

/// A pedestrian stands on the straight line to the goal: the robot goes around it, every plan
/// is feasible, and every planned position satisfies the bound by the independent f64 oracle.
#[test]
fn goes_around_a_pedestrian_on_the_straight_line() {
    let mut ctl = PaperController::new(ControllerConfig::default()).unwrap();
    let mut preds = PaperPredictions::new();
    let ped = Vec2::new(0.0, 0.0);
    preds.push(1, &standing(ped, 0.05)).unwrap();
    let case = Case {
        mu: (0.0, 0.0),
        cov: (f64::from(0.05f32), 0.0, f64::from(0.05f32)),
        rc: 0.4,
        eps: 0.05,
    }
    .rounded();
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(3);
    let (mut robot, goal) = (Vec2::new(-3.0, 0.0), Vec2::new(3.0, 0.0));
    let mut max_lateral = 0.0f32;
    let mut min_dist = f32::INFINITY;
    for _ in 0..60 {
        let plan = ctl.step(robot, goal, &preds, &mut rng).unwrap();
        assert_eq!(plan.status, Status::Feasible);
        assert!(plan.max_risk <= 0.0);
        for p in &plan.positions {
            let v = paper_value(&case, (f64::from(p.x), f64::from(p.y)));
            assert!(v <= 1e-4, "planned position {p:?} has oracle risk {v}");
        }
        assert!(plan.control.norm() <= 2.0 + 1e-5);
        robot += plan.control * 0.1;
        max_lateral = max_lateral.max(robot.y.abs());
        min_dist = min_dist.min((robot - ped).norm());
    }
    // The boundary of the constraint: nᵀΣn/d² ≤ ε → d ≥ √(0.05/0.05) = 1 m, so ρ ≥ 1.4 m.
    assert!(min_dist >= 1.39, "closest approach {min_dist}");
    assert!(
        max_lateral > 1.0,
        "the robot must leave the straight line, lateral {max_lateral}"
    );
    assert!((robot - goal).norm() < 0.3, "robot ends at {robot:?}");
}

/// With no pedestrians the plan converges to the straight line to the goal.
#[test]
fn no_pedestrians_straight_line() {
    let mut ctl = PaperController::new(ControllerConfig::default()).unwrap();
    let preds = PaperPredictions::new();
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(4);
    let (mut robot, goal) = (Vec2::new(-2.0, -2.0), Vec2::new(2.0, 2.0));
    for i in 0..40 {
        let plan = ctl.step(robot, goal, &preds, &mut rng).unwrap();
        assert_eq!(plan.status, Status::Feasible);
        robot += plan.control * 0.1;
        // Distance from the diagonal y = x: the first plans carry sampling noise, later ones
        // (warm-started) settle on the line.
        let off = (robot.x - robot.y).abs() / core::f32::consts::SQRT_2;
        let tol = if i < 30 { 0.2 } else { 0.03 };
        assert!(off < tol, "step {i}: {robot:?} is {off} m off the line");
    }
    // 5.66 m at up to 2 m/s takes 2.83 s; after 4 s the robot is at the goal.
    assert!((robot - goal).norm() < 0.15, "robot ends at {robot:?}");
}

/// When the robot starts on top of a pedestrian every sample is infeasible: the status says so,
/// and the plan is less risky than doing nothing and than 2000 random plans.
#[test]
fn all_infeasible_reports_and_returns_least_risky() {
    let mut ctl = PaperController::new(ControllerConfig::default()).unwrap();
    let mut preds = PaperPredictions::new();
    preds.push(1, &standing(Vec2::new(0.05, 0.0), 0.2)).unwrap();
    preds.push(2, &standing(Vec2::new(1.5, 1.5), 0.2)).unwrap();
    let robot = Vec2::new(0.0, 0.0);
    let goal = Vec2::new(3.0, 0.0);
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(5);
    let plan = *ctl.step(robot, goal, &preds, &mut rng).unwrap();
    assert_eq!(plan.status, Status::NoFeasibleSample);
    assert!(plan.max_risk > 0.0);
    assert!(plan.control.is_finite() && plan.control.norm() <= 2.0 + 1e-5);

    let ctx: RiskContext = ctl.risk_context(preds.len());
    let plant = SingleIntegrator::default();
    let score = |inputs: &[Vec2; 40]| {
        let mut pos = [Vec2::ZERO; 40];
        cem::rollout(&plant, robot, inputs, &mut pos);
        cem::risk_summary(&ctx, &pos, preds.steps()).score
    };
    assert!((score(&plan.inputs) - plan.risk_score).abs() <= 1e-3 * plan.risk_score.abs());
    assert!(plan.risk_score < score(&[Vec2::ZERO; 40]));
    let mut r = rand_pcg::Pcg64Mcg::seed_from_u64(99);
    let mut uni = || (r.next_u32() >> 8) as f32 / (1u32 << 24) as f32 * 4.0 - 2.0;
    for _ in 0..2000 {
        let mut u = [Vec2::ZERO; 40];
        for v in u.iter_mut() {
            *v = plant.bound.apply(Vec2::new(uni(), uni()));
        }
        assert!(
            plan.risk_score <= score(&u),
            "a random plan is less risky than the CEM's"
        );
    }
}
