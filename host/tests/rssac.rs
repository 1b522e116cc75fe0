//! RSSAC (reference §8.3) piece by piece against oracles written here: the sampled cost
//! written out from the reference's formulas, the costates against finite differences of it,
//! the sample weights against finite differences of the entropic risk, the optimal action
//! against a brute-force search over the disk, a hand-worked costate without pedestrians for
//! both Jacobians, a whole update re-derived from finite-difference coefficients, and the
//! planner in the closed loop.

mod common;

use drcc_host::planners::rssac::{CostateModel, Rssac, RssacConfig, optimal_action, risk_weights};
use drcc_host::planners::{PedestrianForecast, Planner, PlannerInput, entropic_risk};
use drcc_host::replay::Interpolation;
use rand_core::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;

const DTC: f64 = 0.02;
const N: usize = 240;
const START: [f64; 2] = [-3.0, 0.2];
const GOAL: [f64; 2] = [3.0, 0.0];

fn unit(rng: &mut Pcg64Mcg) -> f64 {
    (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64
}

/// A pedestrian whose forecast samples walk straight: sample `m` is at `origin + v_m·min(τ, 4)`
/// (10 steps of 0.4 s, held after the last), which linear interpolation reproduces exactly.
struct Walker {
    origin: [f64; 2],
    velocities: Vec<[f64; 2]>,
    samples: Vec<Vec<[f64; 2]>>,
}

impl Walker {
    fn new(origin: [f64; 2], velocities: Vec<[f64; 2]>) -> Self {
        let samples = velocities
            .iter()
            .map(|v| {
                (1..=10)
                    .map(|h| {
                        let t = 0.4 * h as f64;
                        [origin[0] + v[0] * t, origin[1] + v[1] * t]
                    })
                    .collect()
            })
            .collect();
        Self {
            origin,
            velocities,
            samples,
        }
    }

    fn at(&self, m: usize, t: f64) -> [f64; 2] {
        let v = self.velocities[m % self.velocities.len()];
        let s = t.min(4.0);
        [self.origin[0] + v[0] * s, self.origin[1] + v[1] * s]
    }
}

/// Two pedestrians near the straight line, six samples each.
fn crowd(rng: &mut Pcg64Mcg) -> Vec<Walker> {
    let mut jitter = |v: [f64; 2]| {
        (0..6)
            .map(|_| {
                [
                    v[0] + 0.4 * (unit(rng) - 0.5),
                    v[1] + 0.4 * (unit(rng) - 0.5),
                ]
            })
            .collect::<Vec<_>>()
    };
    let a = jitter([0.0, 0.9]);
    let b = jitter([-0.3, 0.0]);
    vec![Walker::new([-0.5, -2.0], a), Walker::new([1.0, 0.6], b)]
}

fn views(w: &[Walker]) -> Vec<PedestrianForecast<'_>> {
    common::forecast_views(w.iter().map(|p| (p.origin, p.samples.as_slice())))
}

fn at_start<'a>(robot: [f64; 2], peds: &'a [PedestrianForecast<'a>]) -> PlannerInput<'a> {
    PlannerInput {
        time: 0.0,
        robot,
        heading: 0.0,
        goal: GOAL,
        dt: 0.1,
        dt_pred: 0.4,
        measured_at: 0.0,
        interpolation: Interpolation::Linear,
        pedestrians: peds,
    }
}

/// The reference's sampled cost (`params_cost.jl`: `Cep = 0.5 I`, `Cu = 0.2 I`, `β_pos = 0.1`,
/// `α = 100`, `β_col = 0.1`, `λ = 0.2`) on the 0.02 s grid, the target line at 0.7 m/s from
/// `START`, written out from `compute_costs`/`integrate_costs`.
fn oracle_costs(robot: [f64; 2], u: &[[f64; 2]], peds: &[Walker]) -> Vec<f64> {
    let len = ((GOAL[0] - START[0]).powi(2) + (GOAL[1] - START[1]).powi(2)).sqrt();
    let r = |t: f64| {
        let w = (t * 0.7 / len).clamp(0.0, 1.0);
        [
            START[0] + w * (GOAL[0] - START[0]),
            START[1] + w * (GOAL[1] - START[1]),
        ]
    };
    let sq = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2);
    let m_count = peds.iter().map(|p| p.velocities.len()).max().unwrap_or(1);
    (0..m_count)
        .map(|m| {
            let mut p = robot;
            let mut j = 0.0;
            for (k, uk) in u.iter().enumerate() {
                let t = k as f64 * DTC;
                let col: f64 = peds
                    .iter()
                    .map(|w| 100.0 * (-sq(p, w.at(m, t)) / 0.4).exp())
                    .sum();
                j += DTC * (0.1 * (uk[0] * uk[0] + uk[1] * uk[1]) + 0.25 * sq(p, r(t)) + col);
                p = [p[0] + uk[0] * DTC, p[1] + uk[1] * DTC];
            }
            let t = u.len() as f64 * DTC;
            let col: f64 = peds
                .iter()
                .map(|w| 100.0 * (-sq(p, w.at(m, t)) / 0.4).exp())
                .sum();
            j + 0.1 * 0.25 * sq(p, r(t)) + 0.1 * col
        })
        .collect()
}

fn random_schedule(rng: &mut Pcg64Mcg) -> Vec<[f64; 2]> {
    (0..N)
        .map(|_| [1.2 * unit(rng) - 0.2, 0.6 * (unit(rng) - 0.5)])
        .collect()
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / (1.0 + a.abs().max(b.abs()))
}

#[test]
fn sampled_cost_is_the_reference_formula() {
    let mut rng = Pcg64Mcg::seed_from_u64(1);
    let peds = crowd(&mut rng);
    let v = views(&peds);
    let planner = Rssac::new(RssacConfig::default(), START, GOAL).unwrap();
    for _ in 0..5 {
        let u = random_schedule(&mut rng);
        let robot = [START[0] + unit(&mut rng), START[1]];
        let scene = planner.scene(&at_start(robot, &v));
        let ours = scene.sample_costs(robot, &u);
        let oracle = oracle_costs(robot, &u, &peds);
        assert_eq!(ours.len(), 6);
        for (a, b) in ours.iter().zip(&oracle) {
            assert!(rel(*a, *b) < 1e-12, "{a} vs {b}");
        }
    }
}

/// `ρ_{s+1}^m = (1/dtc) ∂J_m/∂u_s − c_u u_s` (the discrete costate of a single integrator), by
/// central differences of the oracle cost, `h = 1e-4`, agreement to `1e-6` relative.
#[test]
fn costate_is_the_gradient_of_the_sampled_cost() {
    let mut rng = Pcg64Mcg::seed_from_u64(2);
    let peds = crowd(&mut rng);
    let v = views(&peds);
    let planner = Rssac::new(RssacConfig::default(), START, GOAL).unwrap();
    let u = random_schedule(&mut rng);
    let scene = planner.scene(&at_start(START, &v));
    let rho = scene.costates(&scene.path(START, &u), CostateModel::SingleIntegrator);
    let h = 1e-4;
    let mut checked = 0;
    for s in (0..N).step_by(7) {
        for d in 0..2 {
            let mut up = u.clone();
            let mut dn = u.clone();
            up[s][d] += h;
            dn[s][d] -= h;
            let (jp, jn) = (
                oracle_costs(START, &up, &peds),
                oracle_costs(START, &dn, &peds),
            );
            for m in 0..6 {
                let fd = (jp[m] - jn[m]) / (2.0 * h) / DTC - 0.2 * u[s][d];
                let ours = rho[m][s + 1][d];
                assert!(
                    (fd - ours).abs() < 1e-6 * (1.0 + fd.abs()),
                    "s={s} d={d} m={m}: fd {fd} vs costate {ours}"
                );
                checked += 1;
            }
        }
    }
    assert!(checked > 400);
}

/// Without pedestrians, standing at `(1, 0)` with the target at the origin (start = goal):
/// `∇l = c_p (1, 0)`, `∇φ = β_pos c_p (1, 0)`, so `ρ_{p,j} = 0.05 + 0.5·dtc·(N − j)` and the
/// reference's `ρ_{v,j} = dtc Σ_{k=j+1}^{N} ρ_{p,k}`.
#[test]
fn costates_of_both_models_by_hand() {
    let planner = Rssac::new(RssacConfig::default(), [0.0, 0.0], [0.0, 0.0]).unwrap();
    let none: Vec<PedestrianForecast<'_>> = Vec::new();
    let mut input = at_start([1.0, 0.0], &none);
    input.goal = [0.0, 0.0];
    let scene = planner.scene(&input);
    let path = scene.path([1.0, 0.0], &vec![[0.0, 0.0]; N]);
    let p = scene.costates(&path, CostateModel::SingleIntegrator);
    let v = scene.costates(&path, CostateModel::Reference);
    assert_eq!((p.len(), v.len()), (1, 1));
    let rho_p = |j: usize| 0.05 + 0.5 * DTC * (N - j) as f64;
    for j in 0..=N {
        assert!((p[0][j][0] - rho_p(j)).abs() < 1e-12, "ρ_p[{j}]");
        assert_eq!(p[0][j][1], 0.0);
        let rho_v: f64 = (j + 1..=N).map(|k| DTC * rho_p(k)).sum();
        assert!(
            (v[0][j][0] - rho_v).abs() < 1e-12,
            "ρ_v[{j}]: {} vs {rho_v}",
            v[0][j][0]
        );
    }
    // The two models point the same way here but differ in size by the time left.
    assert!(v[0][0][0] > p[0][0][0]);
    assert_eq!(v[0][N][0], 0.0);
}

/// `w_m = ∂ρ_σ/∂J_m`, by central differences of the entropic risk.
#[test]
fn weights_are_the_gradient_of_the_entropic_risk() {
    let mut rng = Pcg64Mcg::seed_from_u64(3);
    for sigma in [0.0, 1.0, 3.0, -0.5] {
        let j: Vec<f64> = (0..8).map(|_| 50.0 * unit(&mut rng)).collect();
        let w = risk_weights(&j, sigma);
        assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        for m in 0..j.len() {
            let h = 1e-5;
            let mut a = j.clone();
            let mut b = j.clone();
            a[m] += h;
            b[m] -= h;
            let fd = (entropic_risk(&a, sigma) - entropic_risk(&b, sigma)) / (2.0 * h);
            assert!(
                (fd - w[m]).abs() < 1e-7,
                "σ={sigma} m={m}: {fd} vs {}",
                w[m]
            );
        }
    }
}

/// `u* = sat(−c/c_u)` is the least score `½c_u|u|² + cᵀ(u − u_nom) − ½c_u|u_nom|²` over the
/// disk `|u| ≤ 2` (polar grid of 400 × 721 points), and the score is that expression.
#[test]
fn optimal_action_minimises_the_score_on_the_disk() {
    let mut rng = Pcg64Mcg::seed_from_u64(4);
    for _ in 0..40 {
        let c = [2.0 * (unit(&mut rng) - 0.5), 2.0 * (unit(&mut rng) - 0.5)];
        let u_nom = [unit(&mut rng), unit(&mut rng) - 0.5];
        let (u, s) = optimal_action(c, u_nom, 0.2, 2.0);
        let score = |x: [f64; 2]| {
            0.1 * (x[0] * x[0] + x[1] * x[1]) + c[0] * (x[0] - u_nom[0]) + c[1] * (x[1] - u_nom[1])
                - 0.1 * (u_nom[0] * u_nom[0] + u_nom[1] * u_nom[1])
        };
        assert!((s - score(u)).abs() < 1e-12);
        assert!((u[0] * u[0] + u[1] * u[1]).sqrt() <= 2.0 + 1e-12);
        let mut best = f64::INFINITY;
        for i in 0..=400 {
            let r = 2.0 * i as f64 / 400.0;
            for k in 0..721 {
                let th = std::f64::consts::TAU * k as f64 / 720.0;
                best = best.min(score([r * th.cos(), r * th.sin()]));
            }
        }
        assert!(s <= best + 1e-9, "u* {u:?} scores {s}, the grid {best}");
        assert!(s >= best - 0.02, "the grid is fine enough: {s} vs {best}");
    }
}

/// One update re-derived by the test: the 17 nominals scored by the oracle, the best one's
/// coefficients `c_j = (1/dtc) ∂ρ_σ/∂u_{j−1} − c_u u_{j−1}` by finite differences of the
/// oracle risk, `τ*` and `u*` by scanning `j ∈ [9, N)`, the nine perturbations built here and
/// scored by the oracle, the best kept only if it beats the nominal.
#[test]
fn update_matches_a_finite_difference_rederivation() {
    let mut rng = Pcg64Mcg::seed_from_u64(5);
    let peds = crowd(&mut rng);
    let v = views(&peds);
    for sigma in [0.0, 1.0] {
        let cfg = RssacConfig {
            sigma,
            ..RssacConfig::default()
        };
        let planner = Rssac::new(cfg.clone(), START, GOAL).unwrap();
        let robot = [-1.6, 0.1];
        let input = at_start(robot, &v);
        let up = planner.update(&input);
        let risk = |s: &[[f64; 2]]| entropic_risk(&oracle_costs(robot, s, &peds), sigma);
        // Nominals: the zero schedule, then block [5, 25) = a(cos θ, sin θ).
        let mut nominals = vec![vec![[0.0, 0.0]; N]];
        for a in [1.0, 2.0] {
            for k in 0..8 {
                let th = std::f64::consts::TAU * k as f64 / 8.0;
                let mut s = vec![[0.0, 0.0]; N];
                for e in &mut s[5..25] {
                    *e = [a * th.cos(), a * th.sin()];
                }
                nominals.push(s);
            }
        }
        let risks: Vec<f64> = nominals.iter().map(|s| risk(s)).collect();
        for (a, b) in up.nominal_risks.iter().zip(&risks) {
            assert!(rel(*a, *b) < 1e-10, "σ={sigma}: nominal risk {a} vs {b}");
        }
        let best = (0..17).fold(0, |b, i| if risks[i] < risks[b] { i } else { b });
        assert_eq!(up.best_nominal, best);
        let nom = &nominals[best];
        // Coefficients by finite differences.
        let h = 1e-4;
        let mut scan: Option<(usize, [f64; 2], f64)> = None;
        for j in 9..N {
            let mut c = [0.0; 2];
            for (d, cd) in c.iter_mut().enumerate() {
                let mut a = nom.clone();
                let mut b = nom.clone();
                a[j - 1][d] += h;
                b[j - 1][d] -= h;
                *cd = (risk(&a) - risk(&b)) / (2.0 * h) / DTC - 0.2 * nom[j - 1][d];
            }
            let ours = up.coefficients[j];
            assert!(
                (c[0] - ours[0]).abs() < 1e-5 * (1.0 + c[0].abs())
                    && (c[1] - ours[1]).abs() < 1e-5 * (1.0 + c[1].abs()),
                "σ={sigma} j={j}: {c:?} vs {ours:?}"
            );
            let (u, s) = optimal_action(c, nom[j - 1], 0.2, 2.0);
            if scan.is_none_or(|b| s < b.2) {
                scan = Some((j, u, s));
            }
        }
        let (j, u, _) = scan.unwrap();
        assert_eq!(up.insertion.index, j, "σ={sigma}: τ*");
        assert!((up.insertion.control[0] - u[0]).abs() < 1e-4);
        assert!((up.insertion.control[1] - u[1]).abs() < 1e-4);
        // Perturbations: u* for dte before τ*, short ones blended into the step.
        let ui = up.insertion.control;
        let mut kept = (risks[best], nom.clone());
        for (i, dte) in cfg.dtexec.iter().enumerate() {
            let mut s = nom.clone();
            if *dte > 0.0 && *dte < DTC {
                let f = dte / DTC;
                let e = s[j - 1];
                s[j - 1] = [e[0] + f * (ui[0] - e[0]), e[1] + f * (ui[1] - e[1])];
            } else if *dte > 0.0 {
                let k = (dte / DTC).round() as usize;
                for e in &mut s[j - k..j] {
                    *e = ui;
                }
            }
            let r = risk(&s);
            assert!(
                rel(up.perturbation_risks[i], r) < 1e-10,
                "σ={sigma} dte={dte}"
            );
            if r < kept.0 {
                kept = (r, s);
            }
        }
        assert!(rel(up.risk, kept.0) < 1e-10);
        assert_eq!(up.schedule, kept.1, "σ={sigma}: the schedule kept");
        assert!(up.risk <= risks[best]);
    }
}

/// The reference's variant: `u_nom` of the step after `τ*` in the score, `u*·dte/dtc` for a
/// short insertion, the velocity costate.
#[test]
fn reference_variant_differs_where_documented() {
    let mut rng = Pcg64Mcg::seed_from_u64(6);
    let peds = crowd(&mut rng);
    let v = views(&peds);
    let cfg = RssacConfig {
        model: CostateModel::Reference,
        ..RssacConfig::default()
    };
    let planner = Rssac::new(cfg.clone(), START, GOAL).unwrap();
    let input = at_start([-1.6, 0.1], &v);
    let up = planner.update(&input);
    let scene = planner.scene(&input);
    let path = scene.path(input.robot, &up.nominal);
    let rho = scene.costates(&path, CostateModel::Reference);
    let costs = scene.sample_costs(input.robot, &up.nominal);
    let w = risk_weights(&costs, cfg.sigma);
    let j = up.insertion.index;
    let c: [f64; 2] = [0, 1].map(|d| (0..w.len()).map(|m| w[m] * rho[m][j][d]).sum());
    assert!((c[0] - up.coefficients[j][0]).abs() < 1e-12);
    let (u, s) = optimal_action(c, up.nominal[j], 0.2, 2.0);
    assert_eq!((u, s), (up.insertion.control, up.insertion.score));
    let short = planner.perturb(&up.nominal, up.insertion, 0.004);
    let f = 0.004 / DTC;
    assert_eq!(short[j - 1], [u[0] * f, u[1] * f]);
    assert_eq!(&short[..j - 1], &up.nominal[..j - 1]);
}

#[test]
fn configuration_errors_name_the_value() {
    for (cfg, needle) in [
        (
            RssacConfig {
                dtexec: vec![0.0, 0.03],
                ..RssacConfig::default()
            },
            "dtexec 0.03",
        ),
        (
            RssacConfig {
                magnitudes: vec![1.0, 3.0],
                ..RssacConfig::default()
            },
            "faster than u_max",
        ),
        (
            RssacConfig {
                horizon: 0.1,
                ..RssacConfig::default()
            },
            "horizon 0.1",
        ),
    ] {
        let e = Rssac::new(cfg, START, GOAL).unwrap_err().to_string();
        assert!(e.contains(needle), "{e}");
    }
}

/// In the closed loop: every step an update, the first 0.1 s the committed zero, the applied
/// control the mean of the schedule's five 0.02 s entries, and the robot walks around a
/// standing pedestrian on its line instead of through it.
#[test]
fn closed_loop_steps_and_avoids_a_standing_pedestrian() {
    let ped = Walker::new([0.0, 0.0], vec![[0.0, 0.0]; 4]);
    let peds = [ped];
    for sigma in [0.0, 1.0] {
        let cfg = RssacConfig {
            sigma,
            ..RssacConfig::default()
        };
        let mut planner = Rssac::new(cfg, START, GOAL).unwrap();
        let mut p = START;
        let mut closest = f64::INFINITY;
        for k in 0..100 {
            let v = views(&peds);
            let mut input = at_start(p, &v);
            input.time = k as f64 * 0.1;
            let before: Vec<[f64; 2]> = planner.schedule()[..5].to_vec();
            let step = planner.step(&input).unwrap();
            assert!(step.updated);
            if k == 0 {
                assert_eq!(
                    step.control,
                    [0.0, 0.0],
                    "the first 0.1 s was committed at zero"
                );
            }
            // The applied 0.1 s is the committed part of the schedule, averaged.
            let mean = [0, 1].map(|d| before.iter().map(|u| u[d]).sum::<f64>() / 5.0);
            assert!(
                (step.control[0] - mean[0]).abs() < 1e-12
                    && (step.control[1] - mean[1]).abs() < 1e-12
            );
            assert!((step.control[0].powi(2) + step.control[1].powi(2)).sqrt() <= 2.0 + 1e-9);
            p = [p[0] + step.control[0] * 0.1, p[1] + step.control[1] * 0.1];
            closest = closest.min((p[0].powi(2) + p[1].powi(2)).sqrt());
            assert_eq!(planner.schedule().len(), N);
        }
        assert!(
            closest > 0.4,
            "σ={sigma}: came within {closest} m of the pedestrian"
        );
        assert!(p[0] > 1.5, "σ={sigma}: got past it ({p:?})");
    }
}
