//! Hostile inputs never panic: every step gives either an error value or a finite control
//! within the input bound. And the optimizer's feasibility shortcut never changes an answer.

use drcc_core::cem::PlanChoice;
use drcc_core::cem::{self, RiskContext};
use drcc_core::controller::RiskConfig;
use drcc_core::dynamics::{DiffDrive, InputBound, Plant, SingleIntegrator};
use drcc_core::risk::{RiskAllocation, RiskModel};
use drcc_core::{Controller, ControllerConfig, InputError, Moments, Predictions, Sym2, Vec2};
use proptest::prelude::*;
use proptest::test_runner::Config;
use rand_core::SeedableRng;

/// Floats that include NaN, ±∞, huge, tiny and ordinary values.
fn nasty() -> impl Strategy<Value = f32> {
    prop_oneof![
        4 => -5.0f32..5.0,
        1 => Just(f32::NAN),
        1 => Just(f32::INFINITY),
        1 => Just(f32::NEG_INFINITY),
        1 => Just(f32::MAX),
        1 => Just(-1.0e7f32),
        1 => Just(1.0e-38f32),
        1 => Just(0.0f32),
        1 => any::<f32>(),
    ]
}

fn moments() -> impl Strategy<Value = Moments> {
    (nasty(), nasty(), nasty(), nasty(), nasty()).prop_map(|(x, y, a, b, c)| Moments {
        mean: Vec2::new(x, y),
        cov: Sym2::new(a, b, c),
    })
}

fn config() -> impl Strategy<Value = ControllerConfig> {
    (
        prop_oneof![3 => Just(0.1f32), 1 => nasty()],
        prop_oneof![3 => Just(2.0f32), 1 => nasty()],
        any::<bool>(),
        prop_oneof![3 => Just(0.05f32), 1 => nasty()],
        prop_oneof![3 => Just(0.4f32), 1 => nasty()],
        prop_oneof![
            Just(RiskModel::Paper),
            Just(RiskModel::Tight),
            Just(RiskModel::Exact),
            Just(RiskModel::ReferenceCompat)
        ],
        any::<bool>(),
        prop_oneof![3 => Just(0.99f32), 1 => nasty()],
        0usize..4,
        (
            prop_oneof![1 => Just(None), 2 => Just(Some(2.0f32)), 1 => nasty().prop_map(Some)],
            0u8..3,
            any::<bool>(),
        ),
    )
        .prop_map(
            |(dt, umax, boxed, eps, rc, model, joint, gamma, iters, (accel, choice, diff))| {
                let plant = if diff {
                    Plant::DiffDrive(DiffDrive {
                        dt,
                        v_max: umax,
                        accel_max: accel,
                        ..DiffDrive::default()
                    })
                } else {
                    Plant::SingleIntegrator(SingleIntegrator {
                        dt,
                        bound: if boxed {
                            InputBound::Box(umax)
                        } else {
                            InputBound::Norm(umax)
                        },
                        accel_max: accel,
                    })
                };
                let mut c = ControllerConfig {
                    plant,
                    risk: RiskConfig {
                        model,
                        allocation: if joint {
                            RiskAllocation::Joint
                        } else {
                            RiskAllocation::PerStep
                        },
                        epsilon: eps,
                        collision_radius: rc,
                    },
                    ..ControllerConfig::default()
                };
                c.cost.discount = gamma;
                c.cem.iterations = iters;
                c.cem.choice = [
                    PlanChoice::BestSample,
                    PlanChoice::Mean,
                    PlanChoice::EliteMean,
                ][usize::from(choice)];
                c
            },
        )
}

type Small = Controller<6, 24, 4, 3>;

/// 512 cases from seed `0xbad`, or what the environment says (`drcc_tests::prop`).
fn cfg() -> Config {
    drcc_tests::prop::config("robustness", 512, 0xbad)
}

/// The largest step `|p[k+1] − p[k]|` of a path from `origin` through `pos` (the reach that
/// covers it).
fn largest_step(origin: Vec2, pos: &[Vec2]) -> f32 {
    let mut step = 0.0f32;
    let mut last = origin;
    for p in pos {
        step = step.max((*p - last).norm());
        last = *p;
    }
    step
}

/// The brute-force risk summary at discount 0.99: the largest value over every pair, and the
/// score `Σ_k 0.99^(k+1) max(−1, max_i value_ik)`.
fn brute_force_summary(
    model: RiskModel,
    rc: f32,
    eps: f32,
    pos: &[Vec2; 8],
    pr: &[[Moments; 8]],
) -> (f32, f32) {
    let mut brute = -1.0f32;
    let mut score = 0.0f32;
    let mut g = 1.0f32;
    for (k, p) in pos.iter().enumerate() {
        g *= 0.99;
        let mut step = -1.0f32;
        for ped in pr {
            step = step.max(drcc_core::risk::evaluate(model, *p, &ped[k], rc, eps).value);
        }
        brute = brute.max(step);
        score += g * step;
    }
    (brute, score)
}

proptest! {
    #![proptest_config(cfg())]

    #[test]
    fn garbage_never_panics(
        config in config(),
        robot in (nasty(), nasty()),
        goal in (nasty(), nasty()),
        peds in proptest::collection::vec(proptest::collection::vec(moments(), 6), 0..6),
        seed in any::<u64>(),
    ) {
        let Ok(mut ctl) = Small::new(config) else {
            // Rejected configuration: fine, as long as it is an error value.
            return Ok(());
        };
        let mut preds = Predictions::<3, 6>::new();
        for (i, p) in peds.iter().enumerate() {
            let mut steps = [Moments::default(); 6];
            steps.copy_from_slice(p);
            match preds.push(i as u32, &steps) {
                Ok(()) => prop_assert!(i < 3),
                Err(InputError::CapacityExceeded { capacity, .. }) => prop_assert_eq!(capacity, 3),
                Err(_) => {}
            }
        }
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
        if let Ok(plan) = ctl.step(Vec2::new(robot.0, robot.1), Vec2::new(goal.0, goal.1), &preds, &mut rng) {
            let u = plan.control;
            prop_assert!(u.is_finite());
            // From rest: the first input is within the acceleration limit as well as the bound.
            let step = |a: Option<f32>| a.map_or(f32::INFINITY, |a| a * config.plant.dt() * (1.0 + 1e-5));
            match config.plant {
                Plant::SingleIntegrator(p) => {
                    let u_max = p.bound.u_max();
                    let limit = match p.bound {
                        InputBound::Norm(_) => u.norm(),
                        InputBound::Box(_) => u.max_abs(),
                    };
                    prop_assert!(limit <= u_max, "control {:?} exceeds {}", u, u_max);
                    prop_assert!(u.norm() <= step(p.accel_max), "control {:?} from rest", u);
                }
                Plant::DiffDrive(p) => {
                    prop_assert!(u.x >= p.v_min && u.x <= p.v_max && u.y.abs() <= p.omega_max, "{:?}", u);
                    prop_assert!(u.x.abs() <= step(p.accel_max) && u.y.abs() <= step(p.alpha_max), "{:?}", u);
                }
            }
            prop_assert!(plan.max_risk.is_finite() && plan.cost.is_finite() && plan.risk_score.is_finite());
        }
    }

    /// `is_feasible` (early exit + distance shortcut) agrees with the full evaluation.
    #[test]
    fn feasibility_shortcut_agrees_with_full_evaluation(
        model in prop_oneof![
            Just(RiskModel::Paper),
            Just(RiskModel::Tight),
            Just(RiskModel::Exact),
            Just(RiskModel::ReferenceCompat)
        ],
        eps in 0.001f32..0.5,
        rc in 0.1f32..1.0,
        path in proptest::collection::vec((-4.0f32..4.0, -4.0f32..4.0), 8),
        peds in proptest::collection::vec(((-4.0f32..4.0, -4.0f32..4.0), (-4.0f32..0.5, 0.0f32..3.0, 0.0f32..3.2)), 0..12),
        origin in (-4.0f32..4.0, -4.0f32..4.0),
        cutoff in prop_oneof![-8.0f32..8.0, 1.0e3f32..1.0e7],
    ) {
        let ctx = RiskContext { model, collision_radius: rc, epsilon: eps, discount: 0.99 };
        let mut pos = [Vec2::ZERO; 8];
        for (p, q) in pos.iter_mut().zip(path.iter()) {
            *p = Vec2::new(q.0, q.1);
        }
        let mut pr: Vec<[Moments; 8]> = Vec::new();
        for ((mx, my), (ll, la, th)) in &peds {
            let l1 = 10f32.powf(*ll);
            let l2 = l1 / 10f32.powf(*la);
            let (s, c) = th.sin_cos();
            let cov = Sym2::new(l1 * c * c + l2 * s * s, (l1 - l2) * c * s, l1 * s * s + l2 * c * c);
            let m = Moments { mean: Vec2::new(*mx, *my), cov };
            pr.push([m; 8]);
        }
        let full = cem::risk_summary(&ctx, &pos, &pr).max_risk <= 0.0;
        let mut screen = cem::Screen::<8, 12>::new();
        screen.build(&ctx, &pr, None);
        prop_assert_eq!(screen.is_feasible(&ctx, &pos, &pr), full);
        // Asked twice, the second time testing first the pair that decided the first.
        prop_assert_eq!(screen.is_feasible(&ctx, &pos, &pr), full);
        // With the reach of a plant that covers at most `step` per step from `origin` (the
        // largest step the path takes), the pairs it drops change nothing.
        let origin = Vec2::new(origin.0, origin.1);
        let step = largest_step(origin, &pos);
        let mut reached = cem::Screen::<8, 12>::new();
        reached.build(&ctx, &pr, Some(&cem::Reach { origin, step }));
        prop_assert_eq!(reached.is_feasible(&ctx, &pos, &pr), full);
        // A step of 0.2 m drops pairs (when pedestrians are far) but may not cover the path;
        // within its reach it still agrees.
        let mut near = cem::Screen::<8, 12>::new();
        let short = cem::Reach { origin, step: 0.2 };
        near.build(&ctx, &pr, Some(&short));
        let inside = pos.iter().enumerate().all(|(k, p)| (*p - origin).norm() <= (k + 1) as f32 * 0.2);
        if inside {
            prop_assert_eq!(near.is_feasible(&ctx, &pos, &pr), full);
        }
        // The early exit on score: `None` only for an infeasible plan scoring at least the
        // cutoff, else the full summary, bit for bit.
        let summary = cem::risk_summary(&ctx, &pos, &pr);
        match cem::risk_summary_below(&ctx, &pos, &pr, cutoff) {
            None => prop_assert!(summary.max_risk > 0.0 && summary.score >= cutoff, "{summary:?} below {cutoff}"),
            Some(s) => prop_assert_eq!(s, summary),
        }
        // The summary's screened maximum equals the brute-force maximum of every pair.
        let (brute, score) = brute_force_summary(model, rc, eps, &pos, &pr);
        let summary = cem::risk_summary(&ctx, &pos, &pr);
        prop_assert_eq!(summary.max_risk, brute);
        prop_assert_eq!(summary.score, score);
    }
}

proptest! {
    #![proptest_config(cfg())]

    /// The screen's risk summary (`Screen::risk_summary_below`, which skips the blocks of eight
    /// pedestrians that `risk::Dominance` proves cannot raise a step's maximum, and drops a
    /// plan whose score its floors at the plan's own positions prove at least the cutoff) is
    /// `None` only for an infeasible plan whose score is at least the cutoff, else
    /// [`cem::risk_summary_below`]'s, bit for bit, and its maximum and score are the
    /// brute-force ones over every pair. Crowds of up to 40 pedestrians (five blocks), many of
    /// them at nearly the same distance from the path (a ring around it, where the skip is
    /// closest to its threshold), covariances that change with the step or nearly equal ones.
    /// (A threshold 1 % too optimistic fails it.)
    #[test]
    fn screened_risk_summary_is_the_full_one_bit_for_bit(
        model in prop_oneof![Just(RiskModel::Paper), Just(RiskModel::Tight), Just(RiskModel::Exact)],
        eps in 0.001f32..0.5,
        rc in 0.1f32..1.0,
        path in proptest::collection::vec((-3.0f32..3.0, -3.0f32..3.0), 8),
        ring in 0.0f32..8.0,
        similar in prop_oneof![Just(None), ((-2.0f32..1.0), prop_oneof![Just(0.05f32), Just(0.0)]).prop_map(Some)],
        peds in proptest::collection::vec(((0.0f32..1.0, -0.05f32..0.05), (-3.0f32..1.5, 0.0f32..3.0, 0.0f32..3.2, 0.0f32..0.3)), 0..41),
        cutoff in prop_oneof![Just(f32::INFINITY), -8.0f32..8.0, 1.0e3f32..1.0e7],
        decoy in proptest::option::of((0.0f32..0.05, 0.0f32..0.02, 0.1f32..2.0)),
        origin in (-3.0f32..3.0, -3.0f32..3.0),
        near_cutoff in proptest::option::of(-0.01f32..0.01),
    ) {
        let ctx = RiskContext { model, collision_radius: rc, epsilon: eps, discount: 0.99 };
        let mut pos = [Vec2::ZERO; 8];
        for (p, q) in pos.iter_mut().zip(path.iter()) {
            *p = Vec2::new(q.0, q.1);
        }
        let mut pr: Vec<[Moments; 8]> = Vec::new();
        for ((angle, jitter), (ll, la, th, growth)) in &peds {
            let a = std::f32::consts::TAU * angle;
            let r = ring * (1.0 + jitter);
            let mean = Vec2::new(r * a.cos(), r * a.sin());
            let mut steps = [Moments { mean, cov: Sym2::new(0.0, 0.0, 0.0) }; 8];
            for (k, m) in steps.iter_mut().enumerate() {
                // `similar`: nearly isotropic covariances within 5 % of each other, so that the
                // nearest pedestrian's value is not always the step's largest and many values
                // lie close to the skip's threshold; or (spread 0) one isotropic covariance for
                // all, where the floors at the positions are within 0.1 % of the values.
                let (l1, l2) = match similar {
                    Some((base, spread)) => {
                        let l1 = 10f32.powf(base) * (1.0 + spread * (ll + 3.0) / 4.5);
                        (l1, l1 * (1.0 - spread / 5.0 * la / 3.0))
                    }
                    None => {
                        let l1 = 10f32.powf(*ll) * (1.0 + growth * k as f32);
                        (l1, l1 / 10f32.powf(*la))
                    }
                };
                let (s, c) = th.sin_cos();
                m.cov = Sym2::new(l1 * c * c + l2 * s * s, (l1 - l2) * c * s, l1 * s * s + l2 * c * c);
            }
            pr.push(steps);
        }
        // A decoy: pedestrian 0 at clearance `c` from every step's position, isotropic `λ = 1`,
        // and pedestrian 9 (another block) a factor `1 + δ` farther with `λ = (1 + δ)²(1 + η)`,
        // so its value is the larger by a factor `1 + η` of `1 + value`: a skip of its block
        // by a threshold too optimistic by more than `η` changes the maximum.
        if let (Some((delta, eta, c)), true) = (decoy, pr.len() > 9) {
            for k in 0..8 {
                let far = (1.0 + delta) * (1.0 + delta) * (1.0 + eta);
                pr[0][k] = Moments { mean: pos[k] + Vec2::new(rc + c, 0.0), cov: Sym2::new(1.0, 0.0, 1.0) };
                pr[9][k] = Moments {
                    mean: pos[k] + Vec2::new(0.0, rc + c * (1.0 + delta)),
                    cov: Sym2::new(far, 0.0, far),
                };
            }
        }
        let (brute, score) = brute_force_summary(model, rc, eps, &pos, &pr);
        // `near_cutoff`: a cutoff within 1 % of the score itself, where a floor or a sum that
        // is too optimistic by more than that drops a plan below it.
        let cutoff = near_cutoff.map_or(cutoff, |rel| score + rel * (1.0 + score.abs()));
        let mut screen = cem::Screen::<8, 40>::new();
        screen.build(&ctx, &pr, None);
        let full = cem::risk_summary_below(&ctx, &pos, &pr, cutoff);
        let screened = screen.risk_summary_below(&ctx, &pos, &pr, cutoff);
        let bits = |s: cem::RiskSummary| (s.max_risk.to_bits(), s.score.to_bits());
        match screened {
            None => prop_assert!(brute > 0.0 && score >= cutoff, "max {brute} score {score} below {cutoff}"),
            Some(s) => {
                prop_assert_eq!(Some(bits(s)), full.map(bits));
                prop_assert_eq!(bits(s), (brute.to_bits(), score.to_bits()));
            }
        }
        let all = screen.risk_summary_below(&ctx, &pos, &pr, f32::INFINITY);
        prop_assert_eq!(all.map(|s| (s.max_risk.to_bits(), s.score.to_bits())), Some((brute.to_bits(), score.to_bits())));
        // Built with a reach that covers the path (from a random origin, the path's largest
        // step), the screen's early exit also assumes each later step's floor
        // (`risk::value_floor`): `None` only for an infeasible plan whose score is at least the
        // cutoff, else the full summary, bit for bit.
        let origin = Vec2::new(origin.0, origin.1);
        let step = largest_step(origin, &pos);
        let mut reached = cem::Screen::<8, 40>::new();
        reached.build(&ctx, &pr, Some(&cem::Reach { origin, step }));
        match reached.risk_summary_below(&ctx, &pos, &pr, cutoff) {
            None => prop_assert!(brute > 0.0 && score >= cutoff, "max {brute} score {score} below {cutoff}"),
            Some(s) => prop_assert_eq!((s.max_risk.to_bits(), s.score.to_bits()), (brute.to_bits(), score.to_bits())),
        }
    }
}
