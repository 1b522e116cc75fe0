//! The smooth controller (issue 20): the acceleration limit holds for every applied and every
//! planned input, the CEM mean is applied only when an independent `f64` check finds it
//! feasible, the time-correlated sampling noise has the AR(1) correlation it documents, and
//! the differential-drive plant reaches a goal within its bounds. Each oracle is computed here
//! in `f64`, not by the core.

use drcc_core::cem::PlanChoice;
use drcc_core::dynamics::{DiffDrive, InputBound, Plant, Pose, SingleIntegrator};
use drcc_core::{Controller, ControllerConfig, PaperController, PaperPredictions, Status, Vec2};
use drcc_tests::{CandidateRecorder, Case, paper_value, random_crowd};
use rand_core::SeedableRng;

/// `|a − b|` in `f64`.
fn dist(a: Vec2, b: Vec2) -> f64 {
    (f64::from(a.x) - f64::from(b.x)).hypot(f64::from(a.y) - f64::from(b.y))
}

/// The largest paper DR-CVaR value of `positions` against `preds`, from the `f64` oracle.
fn oracle_max_risk(positions: &[Vec2; 40], preds: &PaperPredictions, eps: f64) -> f64 {
    let mut worst = f64::NEG_INFINITY;
    for ped in preds.steps() {
        for (k, p) in positions.iter().enumerate() {
            let m = ped[k];
            let c = Case {
                mu: (f64::from(m.mean.x), f64::from(m.mean.y)),
                cov: (
                    f64::from(m.cov.xx),
                    f64::from(m.cov.xy),
                    f64::from(m.cov.yy),
                ),
                rc: f64::from(0.4f32),
                eps,
            };
            worst = worst.max(paper_value(&c, (f64::from(p.x), f64::from(p.y))));
        }
    }
    worst
}

/// Closed loop on the holonomic plant through random crowds: every applied control is within
/// `a_max·Δt` of the previous one (from rest), every planned sequence too, and every plan
/// reported feasible is feasible by the `f64` oracle.
#[test]
fn applied_and_planned_inputs_respect_the_acceleration_limit() {
    let cfg = ControllerConfig::default();
    let a_dt = 2.0 * 0.1 * (1.0 + 1e-5);
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(20);
    let mut feasible_plans = 0;
    for episode in 0..4 {
        let mut ctl = PaperController::new(cfg).unwrap();
        let (mut robot, goal) = (Vec2::new(-4.0, 0.3 * episode as f32), Vec2::new(4.0, 0.0));
        let mut prev = Vec2::ZERO;
        for _ in 0..30 {
            let preds: PaperPredictions = random_crowd(&mut rng, 6, robot, goal);
            let plan = *ctl.step(robot, goal, &preds, &mut rng).unwrap();
            assert!(
                dist(plan.control, prev) <= a_dt,
                "{:?} after {prev:?}",
                plan.control
            );
            assert!(f64::from(plan.control.norm()) <= 2.0);
            let mut last = prev;
            for u in plan.inputs {
                assert!(dist(u, last) <= a_dt, "planned {u:?} after {last:?}");
                last = u;
            }
            if plan.status == Status::Feasible {
                feasible_plans += 1;
                let r = oracle_max_risk(&plan.positions, &preds, 0.05);
                assert!(r <= 1e-4, "feasible plan with oracle risk {r}");
            }
            prev = plan.control;
            robot += plan.control * 0.1;
        }
    }
    assert!(feasible_plans > 60, "only {feasible_plans} feasible plans");
}

/// Without pedestrians the applied mean drives straight at the goal: from rest its speed grows
/// by at most `a_max·Δt = 0.2 m/s` per step and passes 1.9 m/s within 2.5 s, and the path never
/// strays more than 5 cm from the straight line — the best sample of the paper's controller
/// strays further.
#[test]
fn the_mean_goes_straight_and_ramps_at_a_max() {
    let preds = PaperPredictions::new();
    let wander = |cfg: ControllerConfig| {
        let mut ctl = PaperController::new(cfg).unwrap();
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(7);
        let (mut robot, goal) = (Vec2::new(-4.0, 0.0), Vec2::new(4.0, 0.0));
        let mut off = 0.0f64;
        let mut speeds = Vec::new();
        for _ in 0..40 {
            let plan = *ctl.step(robot, goal, &preds, &mut rng).unwrap();
            speeds.push(f64::from(plan.control.norm()));
            robot += plan.control * 0.1;
            off = off.max(f64::from(robot.y).abs());
        }
        (off, speeds)
    };
    let (smooth, speeds) = wander(ControllerConfig::default());
    let mut last = 0.0;
    for (k, s) in speeds.iter().enumerate() {
        assert!(
            s - last <= 0.2 * (1.0 + 1e-5),
            "step {k}: speed {s} after {last}"
        );
        last = *s;
    }
    assert!(speeds[..25].iter().any(|s| *s > 1.9), "{speeds:?}");
    assert!(smooth < 0.05, "smooth controller strays {smooth} m");
    let (paper, _) = wander(ControllerConfig::PAPER);
    assert!(paper > smooth, "paper {paper} vs smooth {smooth}");
}

/// The first iteration's candidates are `box(m + s ξ)` with `m = 0`, `s = u_max`, so without
/// an acceleration limit `u/u_max` is `ξ` clipped to `[−1, 1]`. Its sample variance and lag-1
/// and lag-3 moments over 399 candidates × 2 axes are compared with a Monte Carlo oracle in
/// `f64` (200 000 AR(1) paths of the documented recursion from an independent normal
/// generator, clipped the same way); tolerance 0.03, about 6 standard errors.
#[test]
fn sampling_noise_has_the_documented_ar1_correlation() {
    for beta in [0.0f32, 0.6, 0.9] {
        let mut cfg = ControllerConfig::PAPER;
        cfg.plant = Plant::SingleIntegrator(SingleIntegrator {
            bound: InputBound::Box(1.0e3),
            ..SingleIntegrator::PAPER
        });
        cfg.cem.std_min = 0.05;
        cfg.cem.noise_correlation = beta;
        let mut ctl: Controller<40, 400, 40, 16> = Controller::new(cfg).unwrap();
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(u64::from(beta.to_bits()));
        let mut rec = CandidateRecorder::<40, 16>::default();
        let preds = PaperPredictions::new();
        ctl.step_batched(Vec2::ZERO, Vec2::new(3.0, 0.0), &preds, &mut rng, &mut rec)
            .unwrap();
        let cands = rec.iterations.swap_remove(0);
        let u_max = 1.0e3f64;
        let (mut s0, mut s1, mut s3, mut n0, mut n1, mut n3) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        for c in &cands[1..] {
            let xi =
                |k: usize, axis: usize| f64::from(if axis == 0 { c[k].x } else { c[k].y }) / u_max;
            for axis in 0..2 {
                for k in 0..40 {
                    s0 += xi(k, axis).powi(2);
                    n0 += 1.0;
                    if k >= 1 {
                        s1 += xi(k, axis) * xi(k - 1, axis);
                        n1 += 1.0;
                    }
                    if k >= 3 {
                        s3 += xi(k, axis) * xi(k - 3, axis);
                        n3 += 1.0;
                    }
                }
            }
        }
        let (var, r1, r3) = (s0 / n0, s1 / n1, s3 / n3);
        let (want0, want1, want3) = clipped_ar1_moments(f64::from(beta));
        assert!(
            (var - want0).abs() < 0.03,
            "β = {beta}: variance {var} vs {want0}"
        );
        assert!(
            (r1 - want1).abs() < 0.03,
            "β = {beta}: lag-1 {r1} vs {want1}"
        );
        assert!(
            (r3 - want3).abs() < 0.03,
            "β = {beta}: lag-3 {r3} vs {want3}"
        );
    }
}

/// Monte Carlo oracle: `E[c(ξ_k)²]`, `E[c(ξ_k) c(ξ_{k−1})]`, `E[c(ξ_k) c(ξ_{k−3})]` of the
/// stationary AR(1) `ξ_k = β ξ_{k−1} + √(1−β²) η_k`, `c` the clip to `[−1, 1]`.
fn clipped_ar1_moments(beta: f64) -> (f64, f64, f64) {
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(99);
    let keep = (1.0 - beta * beta).sqrt();
    let clip = |x: f64| x.clamp(-1.0, 1.0);
    let (mut m0, mut m1, mut m3) = (0.0, 0.0, 0.0);
    let n = 200_000;
    for _ in 0..n {
        let mut xi = [0.0f64; 4];
        xi[0] = drcc_tests::normal_pair(&mut rng).0;
        for k in 1..4 {
            xi[k] = beta * xi[k - 1] + keep * drcc_tests::normal_pair(&mut rng).0;
        }
        m0 += clip(xi[3]).powi(2);
        m1 += clip(xi[3]) * clip(xi[2]);
        m3 += clip(xi[3]) * clip(xi[0]);
    }
    let n = f64::from(n);
    (m0 / n, m1 / n, m3 / n)
}

/// The differential drive reaches a goal behind it within 15 s: the heading it starts with is integrated
/// here in `f64` from the applied `(v, ω)` (forward Euler, as documented) and agrees with the
/// plan's first position; every input is within `v ∈ [v_min, v_max]`, `|ω| ≤ ω_max` and both
/// rate limits; the robot ends within 0.3 m of the goal.
#[test]
fn diff_drive_reaches_the_goal_within_its_limits() {
    let dd = DiffDrive::default();
    let mut cfg = ControllerConfig {
        plant: Plant::DiffDrive(dd),
        ..ControllerConfig::default()
    };
    cfg.cem.choice = PlanChoice::Mean;
    let mut ctl = PaperController::new(cfg).unwrap();
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(3);
    let preds = PaperPredictions::new();
    let goal = Vec2::new(-2.0, 1.5);
    let (mut x, mut y, mut th) = (1.0f64, 0.0f64, 0.0f64);
    let mut prev = (0.0f64, 0.0f64);
    for _ in 0..150 {
        let pose = Pose {
            position: Vec2::new(x as f32, y as f32),
            heading: th as f32,
        };
        let plan = *ctl.step(pose, goal, &preds, &mut rng).unwrap();
        let (v, w) = (f64::from(plan.control.x), f64::from(plan.control.y));
        assert!(
            v >= f64::from(dd.v_min) && v <= f64::from(dd.v_max),
            "v = {v}"
        );
        assert!(w.abs() <= f64::from(dd.omega_max), "ω = {w}");
        assert!(
            (v - prev.0).abs() <= 0.2 * (1.0 + 1e-5),
            "Δv {}",
            v - prev.0
        );
        assert!(
            (w - prev.1).abs() <= 0.35 * (1.0 + 1e-5),
            "Δω {}",
            w - prev.1
        );
        prev = (v, w);
        x += v * th.cos() * 0.1;
        y += v * th.sin() * 0.1;
        th += w * 0.1;
        let p1 = plan.positions[0];
        assert!((f64::from(p1.x) - x).abs() < 1e-4 && (f64::from(p1.y) - y).abs() < 1e-4);
    }
    let d = (x + 2.0).hypot(y - 1.5);
    assert!(d < 0.3, "ends {d} m from the goal");
}

/// Configuration checks name the new fields.
#[test]
fn new_settings_are_validated() {
    let field = |cfg: ControllerConfig| match PaperController::new(cfg) {
        Err(drcc_core::InputError::InvalidConfig { field }) => field,
        other => panic!("accepted: {:?}", other.map(|_| ())),
    };
    let mut c = ControllerConfig::default();
    c.cem.noise_correlation = 1.0;
    assert_eq!(field(c), "cem.noise_correlation");
    c.cem.noise_correlation = f32::NAN;
    assert_eq!(field(c), "cem.noise_correlation");
    let c = ControllerConfig {
        plant: Plant::SingleIntegrator(SingleIntegrator {
            accel_max: Some(-1.0),
            ..SingleIntegrator::PAPER
        }),
        ..ControllerConfig::default()
    };
    assert_eq!(field(c), "plant.accel_max");
    for (dd, name) in [
        (
            DiffDrive {
                v_min: 0.5,
                ..DiffDrive::default()
            },
            "plant.v_min",
        ),
        (
            DiffDrive {
                omega_max: 0.0,
                ..DiffDrive::default()
            },
            "plant.omega_max",
        ),
        (
            DiffDrive {
                alpha_max: Some(f32::INFINITY),
                ..DiffDrive::default()
            },
            "plant.alpha_max",
        ),
    ] {
        let c = ControllerConfig {
            plant: Plant::DiffDrive(dd),
            ..ControllerConfig::default()
        };
        assert_eq!(field(c), name);
    }
}
