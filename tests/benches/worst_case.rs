//! The worst case of one control step and its scaling with the problem's sizes.
//!
//! `worst_case/*`: `Controller<40, 400, 40, 32>` against 32 pedestrians of which none can be
//! passed within the risk level: they stand on a ring of radius 10 m around the robot's start,
//! each with covariance `25·I` m² (σ = 5 m), so every reachable position (at most 8 m from the
//! start in 40 steps of 0.2 m) violates the constraint against every pedestrian at every step,
//! while none is penetrated (a penetration takes the cheap early return of `risk::evaluate`).
//! No candidate is ever feasible, so every candidate of every iteration is risk-checked in full
//! (`N·I·K·P` = 400·5·40·32 evaluations of the constraint): the most work the step's bound
//! allows. The setup asserts that the scenario is still infeasible (`Status::NoFeasibleSample`,
//! no feasible candidate, no penetration in the plan) and panics otherwise. Configurations:
//! `ControllerConfig::PAPER` (`paper_P32`), the smooth default (`default_P32`), and the paper's
//! with the exact risk model (`exact_P32`, whose pruning by Cantelli's ceiling still applies).
//!
//! `scaling/N{N}_K{K}_P{P}`: the paper's configuration (`ControllerConfig::PAPER`, `E = 40`,
//! `I = 5`) on the bench crowd of `P` pedestrians (`drcc_tests::bench_crowd`), against the
//! sample count N ∈ {400, 1024, 2048, 4096} (K = 40, P = 16), the horizon K ∈ {20, 40, 60, 80}
//! (N = 400, P = 16) and the pedestrian count P ∈ {1, 4, 8, 16, 32} (N = 400, K = 40);
//! `N400_K40_P16` is shared by the three sweeps.
//!
//! `cargo bench -p drcc-tests --bench worst_case` (a few minutes). Throughput is reported as
//! rollout-steps × pedestrians (`N·I·K·P` per control step).

use criterion::{BenchmarkGroup, Criterion, Throughput, criterion_group, criterion_main};
use drcc_core::risk::PENETRATION_RISK;
use drcc_core::{Controller, ControllerConfig, Predictions, RiskModel, Status, Sym2, Vec2};
use rand_core::SeedableRng;
use std::hint::black_box;
use std::time::Duration;

/// The robot's start and goal in every bench.
const ROBOT: Vec2 = Vec2::new(-5.0, 0.0);
const GOAL: Vec2 = Vec2::new(5.0, 0.0);

/// CEM iterations of the paper's configuration.
const ITERATIONS: usize = 5;

/// `P` pedestrians standing on a ring of radius 10 m around [`ROBOT`], covariance `25·I` m².
fn infeasible_crowd<const P: usize, const K: usize>() -> Predictions<P, K> {
    let mut preds = Predictions::new();
    for i in 0..P {
        let angle = std::f32::consts::TAU * i as f32 / P as f32;
        let start = ROBOT + Vec2::new(angle.cos(), angle.sin()) * 10.0;
        let steps = drcc_tests::constant_velocity(start, Vec2::new(0.0, 0.0), 0, |_| {
            Sym2::new(25.0, 0.0, 25.0)
        });
        preds
            .push(i as u32, &steps)
            .expect("valid worst-case crowd");
    }
    preds
}

/// Times `ctl.reset(); ctl.step(ROBOT, GOAL, preds, rng)` as `name` in `group`; `check` sees the
/// plan of one step first.
fn bench_step<const K: usize, const N: usize, const P: usize>(
    group: &mut BenchmarkGroup<'_, criterion::measurement::WallTime>,
    name: &str,
    config: ControllerConfig,
    preds: &Predictions<P, K>,
    check: impl Fn(&drcc_core::Plan<K>),
) {
    let mut ctl = Box::new(Controller::<K, N, 40, P>::new(config).expect("valid config"));
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(1);
    check(ctl.step(ROBOT, GOAL, preds, &mut rng).expect("valid step"));
    group.throughput(Throughput::Elements(
        (N * ITERATIONS * K * preds.len().max(1)) as u64,
    ));
    group.bench_function(name, |b| {
        b.iter(|| {
            ctl.reset();
            let plan = ctl
                .step(black_box(ROBOT), black_box(GOAL), preds, &mut rng)
                .expect("valid step");
            black_box(plan.control)
        })
    });
}

fn modest(group: &mut BenchmarkGroup<'_, criterion::measurement::WallTime>) {
    group
        .sample_size(20)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
}

fn worst_case(c: &mut Criterion) {
    let mut group = c.benchmark_group("worst_case");
    modest(&mut group);
    let preds = infeasible_crowd::<32, 40>();
    let infeasible = |plan: &drcc_core::Plan<40>| {
        assert_eq!(
            plan.status,
            Status::NoFeasibleSample,
            "worst case became feasible"
        );
        assert_eq!(
            plan.feasible_candidates, 0,
            "a worst-case candidate was feasible"
        );
        assert!(
            plan.max_risk > 0.0 && plan.max_risk < PENETRATION_RISK,
            "worst-case plan: max risk {} (want a violation without penetration)",
            plan.max_risk
        );
    };
    let mut exact = ControllerConfig::PAPER;
    exact.risk.model = RiskModel::Exact;
    let configs = [
        ("paper_P32", ControllerConfig::PAPER),
        ("default_P32", ControllerConfig::default()),
        ("exact_P32", exact),
    ];
    for (name, config) in configs {
        bench_step::<40, 400, 32>(&mut group, name, config, &preds, infeasible);
    }
    group.finish();
}

/// `scaling/N{N}_K{K}_P{P}` on `bench_crowd::<P, K>(P)`.
fn scale<const K: usize, const N: usize, const P: usize>(
    group: &mut BenchmarkGroup<'_, criterion::measurement::WallTime>,
) {
    let preds = drcc_tests::bench_crowd::<P, K>(P);
    let name = format!("N{N}_K{K}_P{P}");
    bench_step::<K, N, P>(group, &name, ControllerConfig::PAPER, &preds, |_| {});
}

fn scaling(c: &mut Criterion) {
    let mut group = c.benchmark_group("scaling");
    modest(&mut group);
    // N at K = 40, P = 16 (N = 400 is the shared point of the three sweeps).
    scale::<40, 400, 16>(&mut group);
    scale::<40, 1024, 16>(&mut group);
    scale::<40, 2048, 16>(&mut group);
    scale::<40, 4096, 16>(&mut group);
    // K at N = 400, P = 16.
    scale::<20, 400, 16>(&mut group);
    scale::<60, 400, 16>(&mut group);
    scale::<80, 400, 16>(&mut group);
    // P at N = 400, K = 40.
    scale::<40, 400, 1>(&mut group);
    scale::<40, 400, 4>(&mut group);
    scale::<40, 400, 8>(&mut group);
    scale::<40, 400, 32>(&mut group);
    group.finish();
}

criterion_group!(group, worst_case, scaling);
criterion_main!(group);
