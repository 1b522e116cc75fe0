//! GPU (drcc-gpu, wgpu compute) against the core (drcc-core), on identical inputs.
//!
//! - Per candidate: candidate sequences generated once on the CPU, the same moments; the GPU's
//!   cost, max risk and risk score agree with `Problem::evaluate` within [`REL_TOL`]
//!   (relative, floor 1), feasibility agrees outside a band of [`FEASIBILITY_BAND`] around 0.
//!   On an IEEE-exact device (Mesa's lavapipe is one) every number is bit-identical, and the
//!   tests demand it there.
//! - A full controller step on both backends with the same seed, over random scenes (proptest):
//!   on an exact device the plans are bit-identical; elsewhere the control agrees within a
//!   tolerance unless the selection met a near-tie (see `controller_step_matches_core`).
//! - The exact model (`RiskModel::Exact`): the shader solves the secular equation in `f32`, the
//!   core in `f64`, so only the cost is bit-identical; max risk and score agree within
//!   [`EXACT_REL_TOL`] of the scale of [`exact_scales`], feasibility outside
//!   [`EXACT_FEASIBILITY_BAND`], and the GPU is never more optimistic than the core beyond that
//!   tolerance, so it never calls feasible what the core finds clearly infeasible
//!   (`exact_per_candidate_within_tolerance`,
//!   `exact_gpu_never_feasible_where_core_is_clearly_infeasible`). Its controller steps are
//!   compared in the tolerance mode (`controller_step_exact_within_tolerance`).
//! - The GPU-side reduction visits a superset of the elites, in increasing index order.
//! - A steady stream of paper-sized batches creates no GPU buffer.
//!
//! Where no adapter exists these tests print that they were skipped (on stderr, past the test
//! harness's capture); with `DRCC_REQUIRE_GPU=1` a missing adapter is a failure.

use std::io::Write;

use drcc_core::cem::{Evaluation, RiskContext};
use drcc_core::cost::CostWeights;
use drcc_core::dynamics::{InputBound, Plant, SingleIntegrator};
use drcc_core::{
    BatchEvaluator, Controller, ControllerConfig, Moments, Predictions, Problem, RiskModel, Status,
    Sym2, Vec2,
};
use drcc_gpu::GpuEvaluator;
use drcc_tests::{
    RecordedBatch, covariance_f32, hard_crowd, hard_shape, random_crowd, uniform_f32,
};
use proptest::test_runner::{Config, TestCaseError, TestRunner};
use rand_core::{Rng, SeedableRng};

/// Relative tolerance of cost, max risk and risk score on a device that is not IEEE-exact:
/// `|gpu − core| ≤ REL_TOL·max(scale, 1)`, the scale being `|cost|` for the cost (a sum of
/// positive terms) and the first-order condition magnitude of the computation for the max risk
/// and the score ([`scales`]: the sizes of the terms they are computed from, so cancellation is
/// accounted for). f32 rounds at 6e-8; a faithful evaluation (with or without fused
/// multiply-add, with a division of a few ulp) stays within ≲ 100 ulp of those terms.
const REL_TOL: f32 = 1e-5;

/// Feasibility (`max_risk ≤ 0`) may differ only where the core's max risk is within this of 0
/// (absolute: risk values are `O(1)` near the boundary, where they are `−1 + bound/ε`), or
/// within the rounding bound `REL_TOL·scale` of an ill-conditioned pair, if larger.
const FEASIBILITY_BAND: f32 = 1e-4;

/// Writes past the test harness's output capture, so CI logs show it.
fn say(msg: &str) {
    let _ = writeln!(std::io::stderr(), "{msg}");
}

/// The GPU backend, or `None` (after saying so) when there is no adapter; with
/// `DRCC_REQUIRE_GPU=1` a missing adapter panics instead.
fn gpu(test: &str) -> Option<GpuEvaluator> {
    match GpuEvaluator::new() {
        Ok(g) => Some(g),
        Err(e) => {
            if std::env::var("DRCC_REQUIRE_GPU").as_deref() == Ok("1") {
                panic!("{test}: DRCC_REQUIRE_GPU=1 but no GPU: {e}");
            }
            say(&format!("{test}: SKIPPED, no GPU adapter ({e})"));
            None
        }
    }
}

/// Whether the device is expected to be bit-exact: Mesa's software driver (lavapipe) evaluates
/// WGSL f32 arithmetic with IEEE-exact `+ − × ÷ sqrt` and no contraction (measured by these
/// tests). Hardware drivers may fuse `a·b + c` and use approximate division.
fn exact_device(g: &GpuEvaluator) -> bool {
    g.adapter().name.contains("llvmpipe")
}

/// A random robot start (`x` in [−4, −2], `y` in [−1, 1]) and goal (`x` in [2, 5], `y` in
/// [−2, 2]), drawn in that order.
fn endpoints<G: Rng>(rng: &mut G) -> (Vec2, Vec2) {
    let robot = Vec2::new(uniform_f32(rng, -4.0, -2.0), uniform_f32(rng, -1.0, 1.0));
    let goal = Vec2::new(uniform_f32(rng, 2.0, 5.0), uniform_f32(rng, -2.0, 2.0));
    (robot, goal)
}

/// `n` candidate sequences: a random heading and speed plus per-step noise, bounded like the
/// controller bounds its samples, so trajectories sweep through the crowd.
fn candidates<G: Rng>(rng: &mut G, n: usize, bound: InputBound) -> Vec<[Vec2; 40]> {
    (0..n)
        .map(|_| {
            let th = uniform_f32(rng, -1.2, 1.2);
            let v = uniform_f32(rng, 0.0, 2.5);
            let noise = uniform_f32(rng, 0.0, 1.5);
            let mut u = [Vec2::ZERO; 40];
            for x in u.iter_mut() {
                let base = Vec2::new(v * th.cos(), v * th.sin());
                let e = Vec2::new(
                    uniform_f32(rng, -noise, noise),
                    uniform_f32(rng, -noise, noise),
                );
                *x = bound.apply(base + e);
            }
            u
        })
        .collect()
}

struct Deviation {
    cost: f32,
    risk: f32,
    score: f32,
    compared: usize,
    identical: usize,
    feasible: usize,
    feasibility_flips: usize,
}

/// `|a − b| / scale` (0 when bit-identical).
fn rel(a: f32, b: f32, scale: f64) -> f32 {
    if a.to_bits() == b.to_bits() {
        return 0.0;
    }
    ((f64::from(a) - f64::from(b)).abs() / scale.max(1.0)) as f32
}

/// First-order condition magnitude of one risk value (`f64`): the size of the terms the value
/// is computed from, so that `REL_TOL·scale` bounds the rounding of any faithful f32 evaluation
/// (contracted or not): `1 + (Σ|terms of nᵀΣn|)/(ε d²)·(1 + k ρ/d)` with `k` the power of `d`
/// in the denominator (the cancellation in `d = ρ − r_c`), `1000·(1 + ρ)` when penetrating.
fn risk_scale(model: RiskModel, p: Vec2, m: &Moments, rc: f32, eps: f32) -> f64 {
    let (rx, ry) = (f64::from(p.x - m.mean.x), f64::from(p.y - m.mean.y));
    let rho = (rx * rx + ry * ry).sqrt();
    let d = rho - f64::from(rc);
    let (xx, xy, yy) = (
        f64::from(m.cov.xx).abs(),
        f64::from(m.cov.xy).abs(),
        f64::from(m.cov.yy).abs(),
    );
    if d <= 1e-3 {
        // Penetration values are PENETRATION_RISK·(1 − d/r_c) (drcc_core::risk).
        return 1.0e6 * (2.0 + rho / f64::from(rc)) + 1.0 / (d.abs() + 1e-3);
    }
    let (nx, ny) = (rx.abs() / rho, ry.abs() / rho);
    let q = xx * nx * nx + 2.0 * xy * nx * ny + yy * ny * ny;
    let (terms, power) = match model {
        RiskModel::ReferenceCompat => (q * rho * rho / (d * d), 4.0),
        RiskModel::Paper => (q + (xx + yy + 2.0 * xy) * d * d / (d * d).max(1e4), 2.0),
        _ => (q, 2.0),
    };
    (1.0 + terms / (f64::from(eps) * d * d) * (1.0 + power * rho / d)).min(1e3 * (1.0 + rho))
}

/// Condition scales of a candidate's max risk (`max` is 1-Lipschitz, so the largest pair scale)
/// and risk score (`Σ γ^k` of the step scales).
fn scales(problem: &Problem<'_, 40, 16>, u: &[Vec2; 40]) -> (f64, f64) {
    let mut pos = [Vec2::ZERO; 40];
    problem.plant.rollout(problem.pose(), u, &mut pos);
    let ctx = &problem.risk;
    let (mut max_s, mut score_s, mut g) = (1.0f64, 0.0f64, 1.0f64);
    for (k, p) in pos.iter().enumerate() {
        g *= f64::from(ctx.discount);
        let mut step = 1.0f64;
        for ped in problem.predictions.steps() {
            step = step.max(risk_scale(
                ctx.model,
                *p,
                &ped[k],
                ctx.collision_radius,
                ctx.epsilon,
            ));
        }
        max_s = max_s.max(step);
        score_s += g * step;
    }
    (max_s, score_s)
}

#[test]
fn per_candidate_equivalence() {
    let Some(mut g) = gpu("per_candidate_equivalence") else {
        return;
    };
    say(&format!(
        "per_candidate_equivalence: adapter {}",
        g.adapter()
    ));
    let exact = exact_device(&g);
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(0x5eed);
    let mut dev = Deviation {
        cost: 0.0,
        risk: 0.0,
        score: 0.0,
        compared: 0,
        identical: 0,
        feasible: 0,
        feasibility_flips: 0,
    };
    let models = [
        RiskModel::Paper,
        RiskModel::Tight,
        RiskModel::ReferenceCompat,
        RiskModel::Gaussian,
        RiskModel::MeanOnly,
    ];
    for scene in 0..12 {
        let model = models[scene % models.len()];
        let (robot, goal) = endpoints(&mut rng);
        let count = [0, 1, 5, 16][scene % 4];
        let preds = random_crowd::<16, 40, _>(&mut rng, count, robot, goal);
        let plant = SingleIntegrator::default();
        let epsilon = [0.05, 0.1, 0.15, 0.01][scene % 4];
        let problem = Problem {
            robot,
            goal,
            predictions: &preds,
            risk: RiskContext {
                model,
                collision_radius: 0.4,
                epsilon,
                discount: 0.99,
            },
            plant: Plant::SingleIntegrator(plant),
            heading: 0.0,
            cost: CostWeights::default(),
            candidates: 0,
        };
        let cands = candidates(&mut rng, 2048, plant.bound);
        let mut got = vec![
            Evaluation {
                cost: f32::NAN,
                max_risk: f32::NAN,
                score: f32::NAN,
            };
            cands.len()
        ];
        g.evaluate_all(&problem, &cands, &mut got)
            .expect("GPU evaluation");
        let mut pos = [Vec2::ZERO; 40];
        for (c, (u, e)) in cands.iter().zip(&got).enumerate() {
            let want = problem.evaluate(u, &mut pos);
            let (risk_s, score_s) = scales(&problem, u);
            let (dc, dr, ds) = (
                rel(e.cost, want.cost, f64::from(want.cost.abs())),
                rel(e.max_risk, want.max_risk, risk_s),
                rel(e.score, want.score, score_s),
            );
            dev.cost = dev.cost.max(dc);
            dev.risk = dev.risk.max(dr);
            dev.score = dev.score.max(ds);
            dev.compared += 1;
            let same = e.cost.to_bits() == want.cost.to_bits()
                && e.max_risk.to_bits() == want.max_risk.to_bits()
                && e.score.to_bits() == want.score.to_bits();
            dev.identical += usize::from(same);
            let (fg, fc) = (e.max_risk <= 0.0, want.max_risk <= 0.0);
            dev.feasible += usize::from(fc);
            if fg != fc {
                dev.feasibility_flips += 1;
                let band = FEASIBILITY_BAND.max(REL_TOL * risk_s as f32);
                assert!(
                    want.max_risk.abs() <= band,
                    "scene {scene} ({model:?}) candidate {c}: feasibility differs outside the \
                     band: gpu {e:?} core {want:?}"
                );
            }
            assert!(
                dc <= REL_TOL && dr <= REL_TOL && ds <= REL_TOL,
                "scene {scene} ({model:?}) candidate {c}: gpu {e:?} core {want:?}"
            );
            if exact {
                assert!(
                    same,
                    "scene {scene} ({model:?}) candidate {c}: the exact device differs: \
                     gpu {e:?} core {want:?}"
                );
            }
        }
    }
    say(&format!(
        "per_candidate_equivalence: {} candidates ({} feasible), {} bit-identical; largest \
         deviation (relative to the condition scale) cost {:.3e}, max risk {:.3e}, score \
         {:.3e}; feasibility flips {} (tolerance {REL_TOL:e}, band {FEASIBILITY_BAND:e})",
        dev.compared,
        dev.feasible,
        dev.identical,
        dev.cost,
        dev.risk,
        dev.score,
        dev.feasibility_flips
    ));
    assert!(
        dev.feasible > 0 && dev.feasible < dev.compared,
        "scenes exercise both modes"
    );
}

/// Relative tolerance of the exact model's max risk and risk score ([`RiskModel::Exact`]): the
/// core solves the secular equation in `f64`, the shader in `f32` (WGSL has no portable `f64`),
/// so they agree to a tolerance even on an exact device. `|gpu − core| ≤ EXACT_REL_TOL·scale`,
/// the scale of [`exact_scales`]: `(1 + |value|)·(1 + 2ρ/d + √(w1/w2))` per pair, i.e. relative
/// to `1 + value = (1−ε)/(ε δ²)` (a relative error of `δ²` moves the value by that much) times
/// the conditioning of the `f32` solve: of the clearance `d = ρ − r_c` (`f32` on the GPU, `f64`
/// in the core) and of the eigenvector's angle ([`anisotropy`]). The shader also lowers `δ²` on
/// purpose by a few ulp of that conditioning (see `exact_delta2` in the WGSL), so it errs
/// towards infeasible. Measured on lavapipe (Mesa 22.3.6): largest deviation of the max risk
/// 1.9e-6 of the scale (random crowds), 9.9e-6 (pairs at the boundary, anisotropy to 1e9), of
/// the score 3.0e-6; the GPU's max risk was never below the core's.
const EXACT_REL_TOL: f32 = 5e-5;

/// The safety direction of the exact model: where the core says infeasible, the GPU's max risk
/// is never below the core's by more than `EXACT_OPTIMISM_TOL·(1 + |core|)` — about 8 ulp of
/// `1 + value = (1−ε)/(ε δ²)`, the rounding of that last division, and none of the solve's
/// conditioning: the shader's `f32` solve lowers `δ²` by its rounding bound (see
/// `exact_delta2` in the WGSL), so it errs towards infeasible. Hence the GPU never calls
/// feasible a candidate whose core max risk exceeds this. Measured on lavapipe: the GPU's max
/// risk was never below the core's at all.
const EXACT_OPTIMISM_TOL: f32 = 1e-6;

/// Exact-model feasibility may differ only where the core's max risk is within this of 0, or
/// within `EXACT_REL_TOL·scale` of it if larger (as [`FEASIBILITY_BAND`] for the others).
const EXACT_FEASIBILITY_BAND: f32 = 1e-4;

/// Condition scales of a candidate's exact-model max risk and risk score, as [`scales`] does
/// for the closed-form models (see [`EXACT_REL_TOL`]). A penetrating pair (`d ≤ 0`) is the same
/// `f32` formula on both backends and adds only the rounding of the running score sum.
fn exact_scales(problem: &Problem<'_, 40, 16>, u: &[Vec2; 40]) -> (f64, f64) {
    let mut pos = [Vec2::ZERO; 40];
    problem.plant.rollout(problem.pose(), u, &mut pos);
    let ctx = &problem.risk;
    let (mut max_s, mut score_s, mut g) = (1.0f64, 0.0f64, 1.0f64);
    for (k, p) in pos.iter().enumerate() {
        g *= f64::from(ctx.discount);
        let mut step = 1.0f64;
        let mut magnitude = 0.0f64;
        for ped in problem.predictions.steps() {
            let m = &ped[k];
            let e = drcc_core::risk::evaluate(
                RiskModel::Exact,
                *p,
                m,
                ctx.collision_radius,
                ctx.epsilon,
            );
            magnitude = magnitude.max(f64::from(e.value).abs());
            let d = f64::from(e.clearance);
            if d > 0.0 {
                let rho = d + f64::from(ctx.collision_radius);
                let cond = 1.0 + 2.0 * rho / d + anisotropy(m.cov).sqrt();
                step = step.max((1.0 + f64::from(e.value).abs()) * cond);
            }
        }
        max_s = max_s.max(step);
        // The score is an f32 running sum: where a step is large (a penetration, 1e6), tiny
        // differences in the other terms round it differently by a few ulp of its magnitude
        // (4 ulp ≈ 2.4e-7 = EXACT_REL_TOL·0.005).
        score_s += g * (step + 0.005 * magnitude);
    }
    (max_s, score_s)
}

/// `w1/w2` of `Σ` with the eigenvalue floor of `drcc_core::exact` (`f64`): how much the
/// rounding of the eigenvector's angle can move `δ²` (by up to `√(w1/w2)` ulp).
fn anisotropy(cov: Sym2) -> f64 {
    let (a, b, c) = (f64::from(cov.xx), f64::from(cov.xy), f64::from(cov.yy));
    let h = 0.5 * (a - c);
    let r = (h * h + b * b).sqrt();
    let m = 0.5 * (a + c);
    let floor = 1e-9 * (m + r).max(0.0) + 1e-12;
    (m + r).max(floor) / (m - r).max(floor)
}

/// The per-candidate tolerances of [`Tee`]: of the cost, of the max risk near the feasibility
/// boundary, and of the score, for the problem's model.
fn tolerances(problem: &Problem<'_, 40, 16>, u: &[Vec2; 40], w: &Evaluation) -> (f32, f32, f32) {
    if problem.risk.model == RiskModel::Exact {
        let (risk_s, score_s) = exact_scales(problem, u);
        return (
            REL_TOL * w.cost.abs(),
            EXACT_FEASIBILITY_BAND.max(EXACT_REL_TOL * risk_s as f32),
            EXACT_REL_TOL * score_s.max(1.0) as f32,
        );
    }
    let (risk_s, score_s) = scales(problem, u);
    (
        REL_TOL * w.cost.abs(),
        FEASIBILITY_BAND.max(REL_TOL * risk_s as f32),
        REL_TOL * score_s.max(1.0) as f32,
    )
}

/// What the exact-model comparison saw over a set of scenes.
#[derive(Debug, Default)]
struct ExactReport {
    compared: usize,
    feasible_core: usize,
    feasible_gpu: usize,
    cost_identical: usize,
    risk_identical: usize,
    /// Largest `|gpu − core|/scale` of the max risk and of the score.
    risk_rel: f32,
    score_rel: f32,
    /// Largest `|gpu − core|` of the max risk (absolute).
    risk_abs: f32,
    /// Most negative `gpu − core` of the max risk where the core says infeasible (the unsafe
    /// direction), absolute and relative to `1 + |core|` (see [`EXACT_OPTIMISM_TOL`]).
    unsafe_abs: f32,
    unsafe_rel: f32,
    /// Candidates the GPU calls feasible and the core infeasible, and the reverse.
    gpu_only_feasible: usize,
    core_only_feasible: usize,
    /// Largest core max risk among candidates the GPU calls feasible and the core does not.
    worst_gpu_only_feasible: f32,
    /// Most negative core max risk among candidates the core calls feasible and the GPU does
    /// not (the GPU's conservative side), and how many of those are below
    /// `−EXACT_FEASIBILITY_BAND` (allowed by the conditioning scale only).
    worst_core_only_feasible: f32,
    core_only_beyond_band: usize,
}

impl ExactReport {
    fn say(&self, name: &str) {
        say(&format!(
            "{name}: {} candidates ({} feasible on the core, {} on the GPU), cost bit-identical \
             {}, max risk bit-identical {}; largest deviation of the max risk {:.3e} of the \
             scale ({:.3e} absolute), of the score {:.3e} of the scale; most negative gpu − core \
             max risk where the core is infeasible {:.3e} ({:.3e} of 1 + |core|); feasibility \
             flips: {} gpu-only (largest core max risk {:.3e}), {} core-only (smallest core max \
             risk {:.3e}, {} below −band) (tolerance {EXACT_REL_TOL:e}, band {EXACT_FEASIBILITY_BAND:e}, optimism \
             {EXACT_OPTIMISM_TOL:e})",
            self.compared,
            self.feasible_core,
            self.feasible_gpu,
            self.cost_identical,
            self.risk_identical,
            self.risk_rel,
            self.risk_abs,
            self.score_rel,
            self.unsafe_abs,
            self.unsafe_rel,
            self.gpu_only_feasible,
            self.worst_gpu_only_feasible,
            self.core_only_feasible,
            self.worst_core_only_feasible,
            self.core_only_beyond_band,
        ));
    }
}

/// Evaluates `cands` with the exact model on the GPU and the core and checks every candidate:
/// cost as for the other models (bit-identical on an exact device), max risk and score within
/// [`EXACT_REL_TOL`] of their scale, feasibility equal outside the band, and — the safety
/// direction — the GPU's max risk never below the core's by more than [`EXACT_OPTIMISM_TOL`]
/// where the core says infeasible, so the GPU never calls feasible a candidate the core finds
/// infeasible by more than that (a band far narrower than [`EXACT_FEASIBILITY_BAND`]).
fn compare_exact(
    g: &mut GpuEvaluator,
    problem: &Problem<'_, 40, 16>,
    cands: &[[Vec2; 40]],
    exact: bool,
    what: &str,
    rep: &mut ExactReport,
) {
    assert_eq!(problem.risk.model, RiskModel::Exact);
    let nan = Evaluation {
        cost: f32::NAN,
        max_risk: f32::NAN,
        score: f32::NAN,
    };
    let mut got = vec![nan; cands.len()];
    g.evaluate_all(problem, cands, &mut got)
        .expect("GPU evaluation");
    let mut pos = [Vec2::ZERO; 40];
    for (c, (u, e)) in cands.iter().zip(&got).enumerate() {
        let want = problem.evaluate(u, &mut pos);
        let (risk_s, score_s) = exact_scales(problem, u);
        let dc = rel(e.cost, want.cost, f64::from(want.cost.abs()));
        let dr = rel(e.max_risk, want.max_risk, risk_s);
        let ds = rel(e.score, want.score, score_s);
        rep.compared += 1;
        rep.risk_rel = rep.risk_rel.max(dr);
        rep.score_rel = rep.score_rel.max(ds);
        rep.risk_abs = rep.risk_abs.max((e.max_risk - want.max_risk).abs());
        rep.cost_identical += usize::from(e.cost.to_bits() == want.cost.to_bits());
        rep.risk_identical += usize::from(e.max_risk.to_bits() == want.max_risk.to_bits());
        let (fg, fc) = (e.max_risk <= 0.0, want.max_risk <= 0.0);
        rep.feasible_core += usize::from(fc);
        rep.feasible_gpu += usize::from(fg);
        let tol = EXACT_REL_TOL * risk_s as f32;
        let band = EXACT_FEASIBILITY_BAND.max(tol);
        let ctx = format!("{what} candidate {c}: gpu {e:?} core {want:?} (scale {risk_s:.3e})");
        if !fc {
            let below = e.max_risk - want.max_risk;
            rep.unsafe_abs = rep.unsafe_abs.min(below);
            let unit = 1.0 + want.max_risk.abs();
            rep.unsafe_rel = rep.unsafe_rel.min(below / unit);
            // Safety: never more optimistic than the core beyond the rounding tolerance...
            assert!(
                below >= -EXACT_OPTIMISM_TOL * unit,
                "{ctx}: the GPU's exact max risk is below the core's by more than the rounding \
                 tolerance"
            );
            // ...so never feasible where the core is clearly infeasible.
            assert!(
                !fg || want.max_risk <= EXACT_OPTIMISM_TOL * unit,
                "{ctx}: the GPU calls feasible a candidate the core finds clearly infeasible"
            );
        }
        if fg != fc {
            if fg {
                rep.gpu_only_feasible += 1;
                rep.worst_gpu_only_feasible = rep.worst_gpu_only_feasible.max(want.max_risk);
            } else {
                rep.core_only_feasible += 1;
                rep.worst_core_only_feasible = rep.worst_core_only_feasible.min(want.max_risk);
                rep.core_only_beyond_band += usize::from(want.max_risk < -EXACT_FEASIBILITY_BAND);
            }
            assert!(
                want.max_risk.abs() <= band,
                "{ctx}: feasibility differs outside the band"
            );
        }
        assert!(dc <= REL_TOL, "{ctx}: cost differs");
        assert!(
            dr <= EXACT_REL_TOL && ds <= EXACT_REL_TOL,
            "{ctx}: max risk or score outside the tolerance ({dr:.3e}, {ds:.3e})"
        );
        if exact {
            assert_eq!(
                e.cost.to_bits(),
                want.cost.to_bits(),
                "{ctx}: the exact device's cost differs"
            );
        }
    }
}

fn exact_problem<'a>(
    robot: Vec2,
    goal: Vec2,
    preds: &'a Predictions<16, 40>,
    epsilon: f32,
) -> Problem<'a, 40, 16> {
    Problem {
        robot,
        goal,
        predictions: preds,
        risk: RiskContext {
            model: RiskModel::Exact,
            collision_radius: 0.4,
            epsilon,
            discount: 0.99,
        },
        plant: Plant::SingleIntegrator(SingleIntegrator::default()),
        heading: 0.0,
        cost: CostWeights::default(),
        candidates: 0,
    }
}

/// The exact model on the scenes of [`per_candidate_equivalence`] (random crowds of 1–16
/// pedestrians, ε from 0.01 to 0.15): the tolerance mode of [`compare_exact`].
#[test]
fn exact_per_candidate_within_tolerance() {
    exact_scenes(
        "exact_per_candidate_within_tolerance",
        0xe8ac7,
        [1, 5, 16, 0],
        [0.05, 0.1, 0.15, 0.01],
        random_crowd::<16, 40, _>,
        "scene",
    );
}

/// The test `name`: eight random scenes (robot, goal, `counts[i % 4]` pedestrians from `make`,
/// ε from `epsilons[(i / 2) % 4]`), 2048 candidates each, through [`compare_exact`] on the GPU
/// (skipped as [`gpu`] says); asserts that the scenes exercise both feasible and infeasible
/// candidates.
fn exact_scenes(
    name: &str,
    seed: u64,
    counts: [usize; 4],
    epsilons: [f32; 4],
    make: impl Fn(&mut rand_pcg::Pcg64Mcg, usize, Vec2, Vec2) -> Predictions<16, 40>,
    label: &str,
) {
    let Some(mut g) = gpu(name) else {
        return;
    };
    let exact = exact_device(&g);
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
    let mut rep = ExactReport::default();
    for scene in 0..8 {
        let (robot, goal) = endpoints(&mut rng);
        let count = counts[scene % 4];
        let preds = make(&mut rng, count, robot, goal);
        let epsilon = epsilons[(scene / 2) % 4];
        let problem = exact_problem(robot, goal, &preds, epsilon);
        let cands = candidates(&mut rng, 2048, InputBound::Norm(2.0));
        compare_exact(
            &mut g,
            &problem,
            &cands,
            exact,
            &format!("{label} {scene} (ε {epsilon})"),
            &mut rep,
        );
    }
    rep.say(name);
    assert!(
        rep.feasible_core > 0 && rep.feasible_core < rep.compared,
        "scenes exercise both modes"
    );
}

/// Safety of the `f32` solve: over crowds of ill-conditioned covariances and small ε (down to
/// the joint allocation's ε/(P·K)), the GPU's exact max risk is never below the core's by more
/// than [`EXACT_OPTIMISM_TOL`] (the rounding of the last division) where the core says
/// infeasible, so it never calls feasible a candidate the core finds infeasible beyond that
/// (see [`compare_exact`]).
#[test]
fn exact_gpu_never_feasible_where_core_is_clearly_infeasible() {
    exact_scenes(
        "exact_gpu_never_feasible_where_core_is_clearly_infeasible",
        0x5afe,
        [2, 8, 16, 4],
        [0.2, 0.05, 0.01, 0.1 / 640.0],
        hard_crowd::<16, 40, _>,
        "hard scene",
    );
}

/// Safety of the `f32` solve pair by pair, at the feasibility boundary: one pedestrian with
/// constant moments (covariances as in [`drcc_tests::hard_crowd`], from
/// [`drcc_tests::hard_shape`]: anisotropy up to 1e6 and singular), put where the core's exact
/// bound is `δ² = (1−ε)/ε` along a random ray (found by bisection on the core's
/// [`drcc_core::exact::mahalanobis_to_disk`]); each candidate moves the robot by a small, random
/// step and holds it there, so its max risk is that one pair's value near 0. The checks of
/// [`compare_exact`] apply, the safety direction included.
#[test]
fn exact_pairs_at_the_boundary_are_never_optimistic() {
    let Some(mut g) = gpu("exact_pairs_at_the_boundary_are_never_optimistic") else {
        return;
    };
    let exact = exact_device(&g);
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(0xb0a7d);
    let mut rep = ExactReport::default();
    let rc = 0.4f32;
    for batch in 0..48 {
        let (l1, l2, th) = hard_shape(&mut rng, batch);
        let cov = covariance_f32(l1, l2, th, 1.0);
        let epsilon = [0.2, 0.05, 0.01, 0.1 / 640.0][(batch / 4) % 4];
        let threshold = (1.0 - f64::from(epsilon)) / f64::from(epsilon);
        let phi = uniform_f32(&mut rng, 0.0, std::f32::consts::TAU);
        let n = Vec2::new(phi.cos(), phi.sin());
        // δ² grows with the distance along the ray: bisect for the boundary.
        let delta2 = |rho: f32| drcc_core::exact::mahalanobis_to_disk(cov, n * rho, rc);
        let (mut lo, mut hi) = (rc, 2.0 * rc);
        while delta2(hi) < threshold && hi < 1e4 {
            (lo, hi) = (hi, 2.0 * hi);
        }
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if delta2(mid) < threshold {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let robot = Vec2::ZERO;
        let mean = robot - n * hi;
        let mut preds = Predictions::<16, 40>::new();
        preds.push(0, &[Moments { mean, cov }; 40]).unwrap();
        let problem = exact_problem(robot, Vec2::new(3.0, 0.0), &preds, epsilon);
        // Steps of 10^-7..10^-1 m (at Δt = 0.1 s), the first input only.
        let cands: Vec<[Vec2; 40]> = (0..1024)
            .map(|_| {
                let a = uniform_f32(&mut rng, 0.0, std::f32::consts::TAU);
                let v = 10f32.powf(uniform_f32(&mut rng, -6.0, 0.0));
                let mut u = [Vec2::ZERO; 40];
                u[0] = Vec2::new(v * a.cos(), v * a.sin());
                u
            })
            .collect();
        compare_exact(
            &mut g,
            &problem,
            &cands,
            exact,
            &format!("boundary batch {batch} (ε {epsilon}, Σ {cov:?}, ρ {hi})"),
            &mut rep,
        );
    }
    rep.say("exact_pairs_at_the_boundary_are_never_optimistic");
    assert!(
        rep.feasible_core > 0 && rep.feasible_core < rep.compared,
        "both sides of the boundary exercised"
    );
}

/// Elite count of the paper's configuration.
const E: usize = 40;

/// The selection rule of DESIGN §1.7 step 3 over a whole batch: the `E` best `(key, index)`
/// pairs, keys being costs of feasible candidates if any is feasible, else risk scores (NaN as
/// +∞, like the core's `EliteSet`). Returns the elite indices (sorted), the key of the `E`-th
/// and the next key (for near-tie detection) and whether the batch had a feasible candidate.
fn elites(evals: &[Evaluation]) -> (Vec<u32>, [(f32, u32); 2], bool) {
    let feasible = evals.iter().any(|e| e.max_risk <= 0.0);
    let key = |e: &Evaluation| {
        let k = if feasible { e.cost } else { e.score };
        if k.is_nan() { f32::INFINITY } else { k }
    };
    let mut ranked: Vec<(f32, u32)> = evals
        .iter()
        .enumerate()
        .filter(|(_, e)| !feasible || e.max_risk <= 0.0)
        .map(|(i, e)| (key(e), i as u32))
        .collect();
    ranked.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let none = (f32::INFINITY, u32::MAX);
    let last = ranked
        .get(E.min(ranked.len()).saturating_sub(1))
        .copied()
        .unwrap_or(none);
    let next = ranked.get(E).copied().unwrap_or(none);
    let mut idx: Vec<u32> = ranked.iter().take(E).map(|r| r.1).collect();
    idx.sort_unstable();
    (idx, [last, next], feasible)
}

/// A backend that evaluates each batch on the GPU (and hands the GPU's numbers to the
/// controller) while also evaluating it with the core, and checks that both give the same
/// elite set unless the core's batch has a near-tie: the `E`-th and next key within their
/// rounding bounds (see [`REL_TOL`]), or a candidate's max risk within its rounding bound or
/// [`FEASIBILITY_BAND`] of the feasibility boundary. This is the only way a backend that agrees
/// per candidate to those bounds can change a selection, so the check is sound.
struct Tee<'a> {
    gpu: &'a mut GpuEvaluator,
    batch: RecordedBatch<40, 16>,
    batches: usize,
    near_ties: usize,
    /// Perturb the GPU's numbers by up to 3 ulp before use: a stand-in for a device that is
    /// not bit-exact, to exercise the tolerance logic on an exact one.
    jitter: bool,
}

/// `x` with its low two mantissa bits replaced by a hash of `(i, salt)`: within 3 ulp.
fn jittered(x: f32, i: u32, salt: u32) -> f32 {
    let h = (i ^ salt.rotate_left(16)).wrapping_mul(0x9e37_79b9) >> 30;
    if x.is_finite() && x != 0.0 {
        f32::from_bits((x.to_bits() & !3) | h)
    } else {
        x
    }
}

impl<'a> Tee<'a> {
    fn new(gpu: &'a mut GpuEvaluator) -> Self {
        Self {
            gpu,
            batch: RecordedBatch::default(),
            batches: 0,
            near_ties: 0,
            jitter: false,
        }
    }
}

impl BatchEvaluator<40, 16> for Tee<'_> {
    type Error = drcc_gpu::GpuError;
    fn begin(&mut self, p: &Problem<'_, 40, 16>) -> Result<(), Self::Error> {
        self.batch.begin(p);
        BatchEvaluator::<40, 16>::begin(self.gpu, p)
    }
    fn push(&mut self, index: u32, inputs: &[Vec2; 40]) {
        self.batch.push(index, inputs);
        BatchEvaluator::<40, 16>::push(self.gpu, index, inputs);
    }
    fn evaluate(
        &mut self,
        visit: &mut dyn FnMut(u32, &[Vec2; 40], Evaluation),
    ) -> Result<(), Self::Error> {
        let mut got = Vec::with_capacity(self.batch.inputs.len());
        let jitter = self.jitter;
        BatchEvaluator::<40, 16>::evaluate(self.gpu, &mut |i, u, mut ev| {
            if jitter {
                ev = Evaluation {
                    cost: jittered(ev.cost, i, 1),
                    max_risk: jittered(ev.max_risk, i, 2),
                    score: jittered(ev.score, i, 3),
                };
            }
            got.push(ev);
            visit(i, u, ev);
        })?;
        assert_eq!(
            got.len(),
            self.batch.inputs.len(),
            "no reduction here: every candidate visited"
        );
        let problem = self.batch.problem().expect("begin");
        let want = self.batch.reference().expect("begin");
        // Per-candidate rounding bounds (see REL_TOL, and EXACT_REL_TOL for the exact model):
        // of the key, and of the max risk.
        let tol: Vec<(f32, f32, f32)> = self
            .batch
            .inputs
            .iter()
            .zip(&want)
            .map(|(u, w)| tolerances(&problem, u, w))
            .collect();
        let (eg, _, fg) = elites(&got);
        let (ec, [last, next], fc) = elites(&want);
        let key_tol = |(_, i): (f32, u32)| {
            tol.get(i as usize)
                .map_or(0.0, |t| if fc { t.0 } else { t.2 })
        };
        let near = (next.0 - last.0).abs() <= key_tol(last) + key_tol(next)
            || want.iter().zip(&tol).any(|(e, t)| e.max_risk.abs() <= t.1);
        self.batches += 1;
        self.near_ties += usize::from(near);
        assert!(
            near || (eg == ec && fg == fc),
            "elite sets differ without a near-tie: gpu {eg:?} core {ec:?}"
        );
        Ok(())
    }
}

/// The smooth default or the paper's controller, with the risk settings.
fn scene_config(model: RiskModel, epsilon: f32, paper: bool) -> ControllerConfig {
    let mut cfg = if paper {
        ControllerConfig::PAPER
    } else {
        ControllerConfig::default()
    };
    cfg.risk.model = model;
    cfg.risk.epsilon = epsilon;
    cfg
}

/// A full controller step on both backends, same seed, over random scenes (proptest): on an
/// exact device the plans are bit-identical (status, inputs, cost, risk). Elsewhere every
/// batch's elite set equals the core's unless it met a near-tie (see [`Tee`]), the status
/// agrees in steps without one, and the control agrees within 1e-3 m/s in at least 3/4 of the
/// steps (see the comment at the end for why not in all).
#[test]
fn controller_step_matches_core() {
    controller_cases(
        "controller_step_matches_core",
        true,
        false,
        24,
        &CLOSED_FORM,
    );
}

/// The closed-form models, which the GPU reproduces bit for bit on an exact device.
const CLOSED_FORM: [RiskModel; 5] = [
    RiskModel::Paper,
    RiskModel::Tight,
    RiskModel::ReferenceCompat,
    RiskModel::Gaussian,
    RiskModel::MeanOnly,
];

/// [`controller_step_matches_core`] for the exact model, in the tolerance mode on every device:
/// the GPU's `f32` secular-equation solve is not bit-identical to the core's `f64` one, so each
/// batch's elite set must equal the core's unless it met a near-tie within the exact model's
/// tolerances ([`EXACT_REL_TOL`], [`EXACT_FEASIBILITY_BAND`], see [`Tee`] and [`tolerances`]).
#[test]
fn controller_step_exact_within_tolerance() {
    controller_cases(
        "controller_step_exact_within_tolerance",
        false,
        false,
        16,
        &[RiskModel::Exact],
    );
}

/// The tolerance branch of [`controller_step_matches_core`], exercised on any device by
/// perturbing the GPU's numbers by up to 3 ulp (as an inexact device would).
#[test]
fn controller_step_tolerates_rounding_differences() {
    controller_cases(
        "controller_step_tolerates_rounding_differences",
        false,
        true,
        16,
        &CLOSED_FORM,
    );
}

/// The test `name`: `cases` proptest scenes of two closed-loop steps each on the core and on the
/// GPU through [`Tee`] (GPU numbers jittered if `jitter`), the models drawn from `models`;
/// plans must be bit-identical where `bit_identical_if_exact` and the device is exact
/// ([`exact_device`]), else the tolerance mode applies. Skipped as [`gpu`] says.
fn controller_cases(
    name: &str,
    bit_identical_if_exact: bool,
    jitter: bool,
    cases: u32,
    models: &[RiskModel],
) {
    let Some(g) = gpu(name) else {
        return;
    };
    let exact = bit_identical_if_exact && exact_device(&g);
    let g = std::cell::RefCell::new(g);
    let mut runner = TestRunner::new(Config {
        cases,
        failure_persistence: None,
        ..Config::default()
    });
    let stats = std::cell::RefCell::new((0usize, 0usize, 0usize, 0usize, 0.0f32, 0usize));
    let strategy = (
        any_seed(),
        0usize..=16,
        0usize..models.len(),
        0usize..3,
        proptest::bool::ANY,
    );
    runner
        .run(&strategy, |(seed, count, model, eps, paper)| {
            let model = models[model];
            let cfg = scene_config(model, [0.05, 0.1, 0.15][eps], paper);
            let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
            let (robot, goal) = endpoints(&mut rng);
            let preds = random_crowd::<16, 40, _>(&mut rng, count, robot, goal);
            let mut a = Controller::<40, 400, 40, 16>::new(cfg).unwrap();
            let mut b = Controller::<40, 400, 40, 16>::new(cfg).unwrap();
            let (mut pa, mut pb) = (robot, robot);
            let mut ra = rand_pcg::Pcg64Mcg::seed_from_u64(seed ^ 1);
            let mut rb = rand_pcg::Pcg64Mcg::seed_from_u64(seed ^ 1);
            // Two closed-loop steps: the second is warm-started from the first plan.
            let mut g = g.borrow_mut();
            let mut stats = stats.borrow_mut();
            for _ in 0..2 {
                let x = *a.step(pa, goal, &preds, &mut ra).unwrap();
                let mut tee = Tee::new(&mut g);
                tee.jitter = jitter;
                let y = *b
                    .step_batched(pb, goal, &preds, &mut rb, &mut tee)
                    .map_err(|e| TestCaseError::fail(e.to_string()))?;
                let near = tee.near_ties;
                stats.0 += 1;
                stats.1 += tee.batches;
                stats.2 += near;
                let du = (x.control - y.control).norm();
                stats.4 = stats.4.max(du);
                if x.inputs == y.inputs {
                    stats.3 += 1;
                }
                if exact {
                    proptest::prop_assert_eq!(x.status, y.status);
                    proptest::prop_assert_eq!(x.inputs, y.inputs);
                    proptest::prop_assert_eq!(x.cost.to_bits(), y.cost.to_bits());
                    proptest::prop_assert_eq!(x.max_risk.to_bits(), y.max_risk.to_bits());
                    proptest::prop_assert_eq!(x.risk_score.to_bits(), y.risk_score.to_bits());
                } else if near == 0 {
                    proptest::prop_assert_eq!(x.status, y.status);
                }
                stats.5 += usize::from(du <= 1e-3);
                pa += x.control * 0.1;
                pb += y.control * 0.1;
                if x.status == Status::NoFeasibleSample && y.status == Status::NoFeasibleSample {
                    break;
                }
            }
            Ok(())
        })
        .unwrap();
    say(&format!(
        "{name}: {} steps ({} batches, {} with a near-tie), {} plans \
         bit-identical, {} with the control within 1e-3 m/s, largest control difference \
         {:.3e} m/s (exact device: {exact})",
        stats.borrow().0,
        stats.borrow().1,
        stats.borrow().2,
        stats.borrow().3,
        stats.borrow().5,
        stats.borrow().4
    ));
    // Off an exact device the CEM is chaotic: the core's elite set keeps its members in an
    // order that depends on every key comparison, so a rounding difference below the near-tie
    // bounds can still reorder the refit sum by an ulp, and the next iteration's samples (and,
    // rarely, its selection) move with it. The per-batch selection is held exactly by `Tee`;
    // the control is required to agree within 1e-3 m/s in most steps.
    let s = stats.borrow();
    assert!(
        exact || 4 * s.5 >= 3 * s.0,
        "control within 1e-3 m/s in only {} of {} steps",
        s.5,
        s.0
    );
}

fn any_seed() -> impl proptest::strategy::Strategy<Value = u64> {
    proptest::num::u64::ANY
}

/// With the reduction, only candidates that can be elite are visited, in increasing index
/// order, and they include every elite of the full batch (both selection modes).
#[test]
fn reduction_visits_a_superset_of_the_elites() {
    let Some(mut g) = gpu("reduction_visits_a_superset_of_the_elites") else {
        return;
    };
    g.set_reduction(Some(E));
    g.set_reduction_min_candidates(1024);
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(77);
    let plant = SingleIntegrator::default();
    let mut modes = [0usize; 2];
    for scene in 0..6 {
        let robot = Vec2::new(-3.0, 0.0);
        let goal = Vec2::new(3.0, uniform_f32(&mut rng, -1.0, 1.0));
        // Odd scenes: a pedestrian on the robot, so nothing is feasible.
        let mut preds = random_crowd::<16, 40, _>(&mut rng, 8, robot, goal);
        if scene % 2 == 1 {
            preds
                .push(
                    99,
                    &[Moments {
                        mean: robot,
                        cov: Sym2::isotropic(0.5),
                    }; 40],
                )
                .unwrap();
        }
        let n = [1024, 5000, 16_384][scene % 3];
        let cands = candidates(&mut rng, n, plant.bound);
        let problem = Problem {
            robot,
            goal,
            predictions: &preds,
            risk: RiskContext {
                model: RiskModel::Paper,
                collision_radius: 0.4,
                epsilon: 0.1,
                discount: 0.99,
            },
            plant: Plant::SingleIntegrator(plant),
            heading: 0.0,
            cost: CostWeights::default(),
            candidates: n,
        };
        let mut full = vec![
            Evaluation {
                cost: 0.0,
                max_risk: 0.0,
                score: 0.0
            };
            n
        ];
        g.evaluate_all(&problem, &cands, &mut full).unwrap();
        let (want, _, feasible) = elites(&full);
        modes[usize::from(feasible)] += 1;
        BatchEvaluator::<40, 16>::begin(&mut g, &problem).unwrap();
        for (i, c) in cands.iter().enumerate() {
            BatchEvaluator::<40, 16>::push(&mut g, i as u32, c);
        }
        let before = g.stats();
        let mut seen: Vec<(u32, Evaluation)> = Vec::new();
        BatchEvaluator::<40, 16>::evaluate(&mut g, &mut |i, u, ev| {
            assert_eq!(u, &cands[i as usize], "inputs handed back unchanged");
            seen.push((i, ev));
        })
        .unwrap();
        assert_eq!(g.stats().reduced_batches, before.reduced_batches + 1);
        assert!(
            seen.windows(2).all(|w| w[0].0 < w[1].0),
            "increasing index order"
        );
        for (i, ev) in &seen {
            assert_eq!(ev, &full[*i as usize], "same numbers as the full readback");
            assert!(
                !feasible || ev.max_risk <= 0.0,
                "only feasible ones in feasible mode"
            );
        }
        let visited: Vec<u32> = seen.iter().map(|s| s.0).collect();
        for e in &want {
            assert!(
                visited.binary_search(e).is_ok(),
                "scene {scene}: elite {e} not visited"
            );
        }
        assert!(
            visited.len() <= 2 * E,
            "scene {scene}: {} visited of {n}",
            visited.len()
        );
        say(&format!(
            "reduction: scene {scene}, N = {n}, feasible mode {feasible}: visited {} (E = {E})",
            visited.len()
        ));
    }
    assert!(
        modes[0] > 0 && modes[1] > 0,
        "both selection modes exercised: {modes:?}"
    );
}

/// A controller step of N = 16 384 with the reduction gives the core's elite sets; the plan
/// matches the core's control (the refit may round differently, see `with_reduction`).
#[test]
fn reduced_controller_step_matches_core() {
    let Some(g) = gpu("reduced_controller_step_matches_core") else {
        return;
    };
    let mut g = g.with_reduction(E);
    let cfg = ControllerConfig::default();
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(5);
    let (robot, goal) = (Vec2::new(-3.0, 0.0), Vec2::new(3.0, 0.5));
    let preds = random_crowd::<16, 40, _>(&mut rng, 10, robot, goal);
    let mut a = Box::new(Controller::<40, 16_384, 40, 16>::new(cfg).unwrap());
    let mut b = Box::new(Controller::<40, 16_384, 40, 16>::new(cfg).unwrap());
    let mut ra = rand_pcg::Pcg64Mcg::seed_from_u64(3);
    let mut rb = rand_pcg::Pcg64Mcg::seed_from_u64(3);
    let x = *a.step(robot, goal, &preds, &mut ra).unwrap();
    let y = *b
        .step_batched(robot, goal, &preds, &mut rb, &mut g)
        .unwrap();
    let st = g.stats();
    say(&format!(
        "reduced_controller_step_matches_core: {} batches reduced, {} of {} candidates visited; \
         control core {:?} gpu {:?}, plans bit-identical: {}",
        st.reduced_batches,
        st.visited,
        st.candidates,
        x.control,
        y.control,
        x.inputs == y.inputs
    ));
    assert_eq!(st.reduced_batches, 5);
    assert!(st.visited <= 5 * 2 * E as u64);
    assert_eq!(x.status, y.status);
    assert!((x.control - y.control).norm() <= 1e-3, "{x:?} vs {y:?}");
}

/// Paper-sized batches (N = 400, K = 40, P = 16) reuse the device buffers: after the first
/// step, no GPU buffer is created.
#[test]
fn paper_batches_allocate_no_buffers() {
    let Some(mut g) = gpu("paper_batches_allocate_no_buffers") else {
        return;
    };
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(9);
    let (mut robot, goal) = (Vec2::new(-3.0, 0.0), Vec2::new(3.0, 0.0));
    let preds = random_crowd::<16, 40, _>(&mut rng, 16, robot, goal);
    let mut ctl = drcc_core::PaperController::new(ControllerConfig::default()).unwrap();
    let mut after_first = None;
    for _ in 0..10 {
        let plan = *ctl
            .step_batched(robot, goal, &preds, &mut rng, &mut g)
            .unwrap();
        robot += plan.control * 0.1;
        after_first.get_or_insert(g.stats().buffer_allocations);
    }
    let st = g.stats();
    assert_eq!(Some(st.buffer_allocations), after_first, "{st:?}");
    assert_eq!(st.batches, 50);
}

/// `GpuEvaluator::new()` returns an error value, not a panic, where no adapter exists: the
/// test re-runs itself with the Vulkan loader pointed at no driver.
#[test]
fn no_adapter_is_an_error_value() {
    if std::env::var_os("DRCC_GPU_CHILD").is_some() {
        let r = GpuEvaluator::new();
        assert!(
            matches!(r, Err(drcc_gpu::GpuError::NoAdapter(_))),
            "expected NoAdapter, got {r:?}"
        );
        say(&format!("no adapter: {}", r.unwrap_err()));
        return;
    }
    let exe = std::env::current_exe().unwrap();
    let out = std::process::Command::new(exe)
        .args(["--exact", "no_adapter_is_an_error_value", "--nocapture"])
        .env("DRCC_GPU_CHILD", "1")
        .env("VK_ICD_FILENAMES", "/nonexistent/drcc-no-driver.json")
        .env("VK_DRIVER_FILES", "/nonexistent/drcc-no-driver.json")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "child failed: {}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Massive ties at the elite threshold (every candidate the same) overflow the compacted
/// read-back; the backend then reads back and visits everything, which is always correct. A
/// batch with missing pushes is an error value.
#[test]
fn reduction_ties_fall_back_and_incomplete_batches_are_errors() {
    let Some(mut g) = gpu("reduction_ties_fall_back_and_incomplete_batches_are_errors") else {
        return;
    };
    g.set_reduction(Some(E));
    g.set_reduction_min_candidates(1024);
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(4);
    let (robot, goal) = (Vec2::new(-3.0, 0.0), Vec2::new(3.0, 0.0));
    let preds = random_crowd::<16, 40, _>(&mut rng, 4, robot, goal);
    let same = candidates(&mut rng, 1, InputBound::Norm(2.0))[0];
    let n = 2048;
    let problem = Problem {
        robot,
        goal,
        predictions: &preds,
        risk: RiskContext {
            model: RiskModel::Tight,
            collision_radius: 0.4,
            epsilon: 0.1,
            discount: 0.99,
        },
        plant: Plant::SingleIntegrator(SingleIntegrator::default()),
        heading: 0.0,
        cost: CostWeights::default(),
        candidates: n,
    };
    BatchEvaluator::<40, 16>::begin(&mut g, &problem).unwrap();
    for i in 0..n as u32 {
        BatchEvaluator::<40, 16>::push(&mut g, i, &same);
    }
    let mut visited = 0usize;
    BatchEvaluator::<40, 16>::evaluate(&mut g, &mut |i, _, _| {
        assert_eq!(i as usize, visited);
        visited += 1;
    })
    .unwrap();
    assert_eq!(visited, n);
    assert_eq!(g.stats().reduced_batches, 0);

    BatchEvaluator::<40, 16>::begin(&mut g, &problem).unwrap();
    BatchEvaluator::<40, 16>::push(&mut g, 0, &same);
    let r = BatchEvaluator::<40, 16>::evaluate(&mut g, &mut |_, _, _| {});
    assert_eq!(
        r,
        Err(drcc_gpu::GpuError::IncompleteBatch {
            pushed: 1,
            expected: n
        })
    );
}

/// The shader rolls out the single integrator only: a differential-drive problem is refused
/// with an error that names the plant, and a controller step on the GPU backend passes it on.
#[test]
fn diff_drive_is_refused_with_an_error() {
    let Some(mut g) = gpu("diff_drive_is_refused_with_an_error") else {
        return;
    };
    let cfg = ControllerConfig {
        plant: Plant::DiffDrive(drcc_core::dynamics::DiffDrive::default()),
        ..ControllerConfig::default()
    };
    let mut ctl = Controller::<40, 400, 40, 16>::new(cfg).unwrap();
    let preds = Predictions::<16, 40>::new();
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(1);
    let r = ctl.step_batched(Vec2::ZERO, Vec2::new(3.0, 0.0), &preds, &mut rng, &mut g);
    match r {
        Err(drcc_core::StepError::Backend(e @ drcc_gpu::GpuError::UnsupportedPlant(_))) => {
            assert!(e.to_string().contains("differential drive"), "{e}");
        }
        other => panic!(
            "expected UnsupportedPlant, got {:?}",
            other.map(|p| p.control)
        ),
    }
}
