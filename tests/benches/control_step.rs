//! One control step of the paper's configuration (`K = 40, N = 400, E = 40, I = 5`) with 1, 8,
//! 16 and 32 pedestrians in a crowd crossing the robot's path, and with the tight and exact risk
//! models at 16 pedestrians: the smooth default controller, and at 16 pedestrians also the
//! paper's (`ControllerConfig::PAPER`, `paper_cem_P16`) for the side-by-side ratio.
//!
//! `cargo bench -p drcc-tests --bench control_step`
//! Throughput is reported as rollout-steps × pedestrians (`N·I·K·P` per control step).

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use drcc_core::{Controller, ControllerConfig, RiskModel, Vec2};
use rand_core::SeedableRng;
use std::hint::black_box;

fn bench_p<const P: usize>(c: &mut Criterion, count: usize) {
    bench_model::<P>(c, count, RiskModel::Paper, "paper");
}

fn bench_model<const P: usize>(c: &mut Criterion, count: usize, model: RiskModel, name: &str) {
    let mut config = ControllerConfig::default();
    config.risk.model = model;
    bench_config::<P>(c, count, config, name);
}

fn bench_config<const P: usize>(
    c: &mut Criterion,
    count: usize,
    config: ControllerConfig,
    name: &str,
) {
    let mut group = c.benchmark_group("control_step");
    group.throughput(Throughput::Elements((400 * 5 * 40 * count.max(1)) as u64));
    let preds = drcc_tests::bench_crowd::<P, 40>(count);
    let mut ctl = Box::new(Controller::<40, 400, 40, P>::new(config).unwrap());
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(1);
    let (robot, goal) = (Vec2::new(-5.0, 0.0), Vec2::new(5.0, 0.0));
    group.bench_function(format!("{name}_P{count}"), |b| {
        b.iter(|| {
            ctl.reset();
            let plan = ctl
                .step(black_box(robot), black_box(goal), &preds, &mut rng)
                .unwrap();
            black_box(plan.control)
        })
    });
    group.finish();
}

fn benches(c: &mut Criterion) {
    bench_p::<1>(c, 1);
    bench_p::<8>(c, 8);
    bench_p::<16>(c, 16);
    bench_config::<16>(c, 16, ControllerConfig::PAPER, "paper_cem");
    bench_p::<32>(c, 32);
    bench_model::<16>(c, 16, RiskModel::Tight, "tight");
    bench_model::<16>(c, 16, RiskModel::Exact, "exact");
}

criterion_group!(group, benches);
criterion_main!(group);
