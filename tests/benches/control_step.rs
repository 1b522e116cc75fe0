//! One control step of the paper's configuration (`K = 40, N = 400, E = 40, I = 5`) with 1, 8,
//! 16 and 32 pedestrians in a crowd crossing the robot's path, and with the tight and exact risk
//! models at 16 pedestrians.
//!
//! `cargo bench -p drcc-tests --bench control_step`
//! Throughput is reported as rollout-steps × pedestrians (`N·I·K·P` per control step).

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use drcc_core::{Controller, ControllerConfig, Moments, Predictions, RiskModel, Sym2, Vec2};
use rand_core::SeedableRng;
use std::hint::black_box;

/// A deterministic crowd: pedestrians on a 4 × 8 grid around the robot's straight path,
/// walking across it at 1 m/s, with covariance growing linearly in time (0.05 m²/s).
fn crowd<const P: usize>(count: usize) -> Predictions<P, 40> {
    let mut preds = Predictions::new();
    for i in 0..count {
        let col = (i % 8) as f32;
        let row = (i / 8) as f32;
        let start = Vec2::new(-3.5 + col, if i % 2 == 0 { -2.5 - row } else { 2.5 + row });
        let vel = Vec2::new(0.1, if i % 2 == 0 { 1.0 } else { -1.0 });
        let mut steps = [Moments::default(); 40];
        for (k, m) in steps.iter_mut().enumerate() {
            let t = (k + 1) as f32 * 0.1;
            *m = Moments {
                mean: start + vel * t,
                cov: Sym2::new(0.05 * t, 0.01 * t, 0.05 * t),
            };
        }
        preds.push(i as u32, &steps).expect("valid crowd");
    }
    preds
}

fn bench_p<const P: usize>(c: &mut Criterion, count: usize) {
    bench_model::<P>(c, count, RiskModel::Paper, "paper");
}

fn bench_model<const P: usize>(c: &mut Criterion, count: usize, model: RiskModel, name: &str) {
    let mut group = c.benchmark_group("control_step");
    group.throughput(Throughput::Elements((400 * 5 * 40 * count.max(1)) as u64));
    let preds = crowd::<P>(count);
    let mut config = ControllerConfig::default();
    config.risk.model = model;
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
    bench_p::<32>(c, 32);
    bench_model::<16>(c, 16, RiskModel::Tight, "tight");
    bench_model::<16>(c, 16, RiskModel::Exact, "exact");
}

criterion_group!(group, benches);
criterion_main!(group);
