//! Behaviour of the constrained CEM in small scenes whose right answer is known, for the
//! paper's controller and the smooth default (acceleration-limited, which needs more steps to
//! arrive: `(config, steps)`); the sampling floor `s_min` and the joint risk allocation through
//! the controller.

use drcc_core::cem::{self, RiskContext};
use drcc_core::risk::RiskAllocation;
use drcc_core::{
    Controller, ControllerConfig, Moments, PaperController, PaperPredictions, Predictions, Status,
    Sym2, Vec2,
};
use drcc_tests::{CandidateRecorder, Case, paper_value};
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
    for (cfg, steps) in [
        (ControllerConfig::PAPER, 60),
        (ControllerConfig::default(), 90),
    ] {
        goes_around(cfg, steps);
    }
}

fn goes_around(cfg: ControllerConfig, steps: usize) {
    let mut ctl = PaperController::new(cfg).unwrap();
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
    for _ in 0..steps {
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

/// With no pedestrians the plan converges to the straight line to the goal. The paper's
/// controller applies its best sample: its first plans carry sampling noise, later ones
/// (warm-started) settle near the line; 5.66 m at up to 2 m/s takes 2.83 s, so after 4 s it is
/// at the goal. The smooth default applies the CEM mean: close to the line all the way, and
/// (accelerating at most 2 m/s², so about 1 s more) at the goal after 6 s.
///
/// Eight generator seeds, each held to the bounds: the largest deviations over seeds 1–40
/// (measured 24 Dec 2026) were, paper, 0.36 m in the first 30 steps and 0.086 m after them,
/// smooth 0.041 and 0.053 m, and 0.066 m from the goal at the end; the bounds are about 1.3 times
/// those. (The test used to run seed 4 alone against 0.2 / 0.03 m, which 18 of those 40 seeds
/// break: any change of the sampler's stream failed it.)
#[test]
fn no_pedestrians_straight_line() {
    let paper = (ControllerConfig::PAPER, 40, [0.45, 0.11]);
    let smooth = (ControllerConfig::default(), 60, [0.055, 0.07]);
    for (cfg, steps, [early, late]) in [paper, smooth] {
        for seed in 1..=8 {
            let mut ctl = PaperController::new(cfg).unwrap();
            let preds = PaperPredictions::new();
            let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
            let (mut robot, goal) = (Vec2::new(-2.0, -2.0), Vec2::new(2.0, 2.0));
            for i in 0..steps {
                let plan = ctl.step(robot, goal, &preds, &mut rng).unwrap();
                assert_eq!(plan.status, Status::Feasible);
                robot += plan.control * 0.1;
                // Distance from the diagonal y = x.
                let off = (robot.x - robot.y).abs() / core::f32::consts::SQRT_2;
                let tol = if i < 30 { early } else { late };
                assert!(
                    off < tol,
                    "seed {seed} step {i}: {robot:?} is {off} m off the line"
                );
            }
            assert!(
                (robot - goal).norm() < 0.09,
                "seed {seed}: robot ends at {robot:?}"
            );
        }
    }
}

/// When the robot starts on top of a pedestrian every sample is infeasible: the status says so,
/// and the plan is less risky than doing nothing and than 2000 random plans.
/// The random plans obey the same limits as the CEM's (for the smooth default, the
/// acceleration limit from rest). The paper's plan beats every random plan. The smooth
/// default's does not: a random walk that happens to flee at full acceleration scores up to
/// 13 % lower over these 2000 (8.63e6 against 7.52e6), because the CEM samples velocities, and
/// once its spread has shrunk the elites' mean flees more slowly than `a_max` allows (sampling
/// the increments instead is noted on issue 20). It is held to 1.25× the best random plan and
/// must still beat standing still.
#[test]
fn all_infeasible_reports_and_returns_least_risky() {
    for (cfg, slack) in [
        (ControllerConfig::PAPER, 1.0),
        (ControllerConfig::default(), 1.25),
    ] {
        least_risky(cfg, slack);
    }
}

fn least_risky(cfg: ControllerConfig, slack: f32) {
    let mut ctl = PaperController::new(cfg).unwrap();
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
    let plant = cfg.plant;
    let score = |inputs: &[Vec2; 40]| {
        let mut pos = [Vec2::ZERO; 40];
        plant.rollout(robot.into(), inputs, &mut pos);
        cem::risk_summary(&ctx, &pos, preds.steps()).score
    };
    assert!((score(&plan.inputs) - plan.risk_score).abs() <= 1e-3 * plan.risk_score.abs());
    assert!(plan.risk_score < score(&[Vec2::ZERO; 40]));
    let mut r = rand_pcg::Pcg64Mcg::seed_from_u64(99);
    let mut uni = || (r.next_u32() >> 8) as f32 / (1u32 << 24) as f32 * 4.0 - 2.0;
    for _ in 0..2000 {
        let mut u = [Vec2::ZERO; 40];
        for v in u.iter_mut() {
            *v = Vec2::new(uni(), uni());
        }
        plant.limit(Vec2::ZERO, &mut u);
        assert!(
            plan.risk_score <= slack * score(&u),
            "a random plan is less risky than the CEM's: {} vs {}, {:?}",
            score(&u),
            plan.risk_score,
            &u[..5]
        );
    }
}

/// The floor `s_min` of the sampling standard deviation (DESIGN §1.7 step 4): with a single
/// elite the elites' spread is zero, and the next iteration must still sample with spread
/// `s_min`. Paper controller, one elite, no pedestrians, goal 1.1 m away (so the mean stays
/// well inside the input bound and the projection is inactive on the steps used). Oracle: in
/// iterations 2..5, over the steps whose mean input is at least 0.3 m/s inside the bound, the
/// root mean square of `u_c − u_0` (candidate 0 is the mean itself) over candidates, steps and
/// axes is `s_min` within 5 % (a χ² estimate over ≥ 10⁴ normals has a relative standard
/// error below 0.7 %); the first iteration's (spread `u_max = 2`, partly projected onto the
/// input bound) is above 1 m/s.
#[test]
fn sampling_spread_keeps_its_floor_after_the_elites_collapse() {
    let cfg = ControllerConfig::PAPER;
    let s_min = f64::from(cfg.cem.std_min);
    let mut ctl = Controller::<40, 400, 1, 16>::new(cfg).unwrap();
    let preds = Predictions::<16, 40>::new();
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(0xf100);
    let mut rec = CandidateRecorder::<40, 16>::default();
    ctl.step_batched(Vec2::ZERO, Vec2::new(1.0, 0.5), &preds, &mut rng, &mut rec)
        .unwrap();
    assert_eq!(rec.iterations.len(), cfg.cem.iterations);
    for (it, cands) in rec.iterations.iter().enumerate() {
        let mean = &cands[0];
        let (mut sum, mut count) = (0.0f64, 0usize);
        for k in 0..40 {
            if mean[k].norm() > 2.0 - 0.3 {
                continue;
            }
            for c in &cands[1..] {
                let d = c[k] - mean[k];
                sum += f64::from(d.x).powi(2) + f64::from(d.y).powi(2);
                count += 2;
            }
        }
        let rms = (sum / count.max(1) as f64).sqrt();
        eprintln!(
            "iteration {}: rms spread {rms:.5} m/s over {count} normals",
            it + 1
        );
        if it == 0 {
            // Spread u_max, partly projected: well above the floor.
            assert!(rms > 1.0, "iteration 1: spread {rms}");
            continue;
        }
        assert!(
            count >= 10_000,
            "iteration {}: only {count} normals",
            it + 1
        );
        assert!(
            (rms / s_min - 1.0).abs() <= 0.05,
            "iteration {}: sampled spread {rms} m/s, the floor is s_min = {s_min} m/s",
            it + 1
        );
    }
}

/// `RiskAllocation::Joint` through `Controller::step` (DESIGN §1.5): a pedestrian stands on
/// the straight line; with `ε = 0.1` the per-step controller passes it at a distance the joint
/// allocation (`ε/(P·K) = 0.1/40` per pair) refuses. Oracle: the f64 paper bound of every
/// planned position at the per-pair level of each allocation. In a closed loop of 60 steps,
/// the per-step controller returns feasible plans with a pair above the joint level (so the
/// scene tells the two apart), and every feasible plan of the joint controller has every pair
/// within the joint level; the joint controller's plans are feasible (it goes around wider).
#[test]
fn joint_allocation_refuses_a_plan_the_per_step_one_accepts() {
    let preds = {
        let mut p = PaperPredictions::new();
        p.push(1, &standing(Vec2::new(0.0, 0.0), 0.02)).unwrap();
        p
    };
    let case = |eps: f64| {
        Case {
            mu: (0.0, 0.0),
            cov: (f64::from(0.02f32), 0.0, f64::from(0.02f32)),
            rc: 0.4,
            eps,
        }
        .rounded()
    };
    let worst = |plan: &drcc_core::Plan<40>, eps: f64| {
        plan.positions
            .iter()
            .map(|p| paper_value(&case(eps), (f64::from(p.x), f64::from(p.y))))
            .fold(f64::NEG_INFINITY, f64::max)
    };
    let joint_eps = f64::from(0.1f32 / 40.0);
    let mut per_step_beyond_joint = 0;
    let mut joint_feasible = 0;
    for allocation in [RiskAllocation::PerStep, RiskAllocation::Joint] {
        let mut cfg = ControllerConfig::PAPER;
        cfg.risk.epsilon = 0.1;
        cfg.risk.allocation = allocation;
        let mut ctl = PaperController::new(cfg).unwrap();
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(0x1017);
        let (mut robot, goal) = (Vec2::new(-3.0, 0.0), Vec2::new(3.0, 0.0));
        for step in 0..60 {
            let plan = *ctl.step(robot, goal, &preds, &mut rng).unwrap();
            if plan.status == Status::Feasible {
                let at_joint = worst(&plan, joint_eps);
                match allocation {
                    RiskAllocation::PerStep => {
                        assert!(worst(&plan, 0.1) <= 1e-4, "per-step plan {step} infeasible");
                        per_step_beyond_joint += usize::from(at_joint > 0.0);
                    }
                    RiskAllocation::Joint => {
                        assert!(
                            at_joint <= 1e-4,
                            "step {step}: the joint controller's feasible plan has a pair at \
                             oracle value {at_joint} for the per-pair level ε/(P·K) = {joint_eps}"
                        );
                        joint_feasible += 1;
                    }
                }
            }
            robot += plan.control * 0.1;
        }
    }
    assert!(
        per_step_beyond_joint >= 10,
        "only {per_step_beyond_joint} per-step plans beyond the joint level"
    );
    assert!(
        joint_feasible >= 50,
        "only {joint_feasible} joint plans feasible"
    );
}
