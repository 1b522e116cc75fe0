//! Candidate-evaluation throughput against the batch size `N` (400, 4 096, 16 384, 65 536) for
//! `K = 40`, `P = 16`: the core on one thread (a loop over `Problem::evaluate`), the core on all
//! threads (rayon over candidates), and the GPU (drcc-gpu: upload, dispatch, full readback; and
//! with the GPU-side elite reduction, which reads back only the candidates that can be elite),
//! all with the paper's risk model; and the exact model (`RiskModel::Exact`) on all threads and
//! on the GPU.
//!
//! `cargo bench -p drcc-tests --bench gpu_throughput`
//! Throughput is reported as rollout-steps × pedestrians (`N·K·P` per batch). Where no GPU
//! adapter exists the GPU rows are skipped (said on stderr). `DRCC_BENCH_QUICK=1` shortens the
//! measurement (for a smoke run).

use std::hint::black_box;
use std::time::Duration;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use drcc_core::cem::{Evaluation, RiskContext};
use drcc_core::cost::CostWeights;
use drcc_core::dynamics::{Plant, SingleIntegrator};
use drcc_core::{BatchEvaluator, Problem, RiskModel, Vec2};
use drcc_gpu::GpuEvaluator;
use rand_core::{Rng, SeedableRng};
use rayon::prelude::*;

const K: usize = 40;
const P: usize = 16;
const SIZES: [usize; 4] = [400, 4_096, 16_384, 65_536];

/// `n` bounded random input sequences (like the CEM's first iteration: zero mean, std u_max).
fn candidates(n: usize, plant: &SingleIntegrator) -> Vec<[Vec2; K]> {
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(42);
    let mut unit = || ((rng.next_u32() >> 8) as f32 / (1u32 << 24) as f32) * 4.0 - 2.0;
    (0..n)
        .map(|_| {
            let mut u = [Vec2::ZERO; K];
            for x in u.iter_mut() {
                *x = plant.bound.apply(Vec2::new(unit(), unit()));
            }
            u
        })
        .collect()
}

fn benches(c: &mut Criterion) {
    let quick = std::env::var_os("DRCC_BENCH_QUICK").is_some();
    let preds = drcc_tests::bench_crowd::<P, K>(P);
    let plant = SingleIntegrator::default();
    let base = Problem {
        robot: Vec2::new(-5.0, 0.0),
        goal: Vec2::new(5.0, 0.0),
        predictions: &preds,
        risk: RiskContext {
            model: RiskModel::Paper,
            collision_radius: 0.4,
            epsilon: 0.05,
            discount: 0.99,
        },
        plant: Plant::SingleIntegrator(plant),
        heading: 0.0,
        cost: CostWeights::default(),
        candidates: 0,
    };
    let mut gpu = match GpuEvaluator::new() {
        Ok(g) => {
            eprintln!("gpu_throughput: adapter {}", g.adapter());
            Some(g)
        }
        Err(e) => {
            eprintln!("gpu_throughput: GPU rows SKIPPED: {e}");
            None
        }
    };
    eprintln!(
        "gpu_throughput: {} CPU threads for rayon",
        rayon::current_num_threads()
    );
    let mut group = c.benchmark_group("gpu_throughput");
    for &n in &SIZES {
        let cands = candidates(n, &plant);
        let problem = Problem {
            candidates: n,
            ..base
        };
        let mut out = vec![
            Evaluation {
                cost: 0.0,
                max_risk: 0.0,
                score: 0.0,
            };
            n
        ];
        group.throughput(Throughput::Elements((n * K * P) as u64));
        // Big batches take long on the CPU: few samples, short windows.
        let (samples, secs) = match (quick, n) {
            (true, _) => (10, 0.5),
            (false, n) if n >= 16_384 => (10, 3.0),
            _ => (20, 2.0),
        };
        group.sample_size(samples);
        group.measurement_time(Duration::from_secs_f64(secs));
        group.warm_up_time(Duration::from_secs_f64(secs / 3.0));

        group.bench_with_input(BenchmarkId::new("core_1thread", n), &n, |b, _| {
            b.iter(|| {
                let mut pos = [Vec2::ZERO; K];
                for (u, o) in cands.iter().zip(out.iter_mut()) {
                    *o = problem.evaluate(u, &mut pos);
                }
                black_box(out[n - 1])
            })
        });
        group.bench_with_input(BenchmarkId::new("core_rayon", n), &n, |b, _| {
            b.iter(|| {
                cands.par_iter().zip(out.par_iter_mut()).for_each_init(
                    || [Vec2::ZERO; K],
                    |pos, (u, o)| *o = problem.evaluate(u, pos),
                );
                black_box(out[n - 1])
            })
        });
        if let Some(g) = gpu.as_mut() {
            group.bench_with_input(BenchmarkId::new("gpu", n), &n, |b, _| {
                b.iter(|| {
                    g.evaluate_all(&problem, &cands, &mut out).expect("GPU");
                    black_box(out[n - 1])
                })
            });
            // The controller's path with the elite reduction (E = 40): push, dispatch, select,
            // read back only the candidates that can be elite.
            g.set_reduction(Some(40));
            g.set_reduction_min_candidates(0);
            group.bench_with_input(BenchmarkId::new("gpu_reduced", n), &n, |b, _| {
                b.iter(|| {
                    BatchEvaluator::<K, P>::begin(g, &problem).expect("GPU");
                    for (i, u) in cands.iter().enumerate() {
                        BatchEvaluator::<K, P>::push(g, i as u32, u);
                    }
                    let mut visited = 0u32;
                    BatchEvaluator::<K, P>::evaluate(g, &mut |_, _, _| visited += 1).expect("GPU");
                    black_box(visited)
                })
            });
            g.set_reduction(None);
        }
        // The exact model (DESIGN §1.4b): a secular-equation solve per screened pair, f64 on
        // the core, f32 on the GPU (within the tolerance of tests/gpu_equivalence.rs).
        let exact = Problem {
            risk: RiskContext {
                model: RiskModel::Exact,
                ..problem.risk
            },
            ..problem
        };
        group.bench_with_input(BenchmarkId::new("core_rayon_exact", n), &n, |b, _| {
            b.iter(|| {
                cands.par_iter().zip(out.par_iter_mut()).for_each_init(
                    || [Vec2::ZERO; K],
                    |pos, (u, o)| *o = exact.evaluate(u, pos),
                );
                black_box(out[n - 1])
            })
        });
        if let Some(g) = gpu.as_mut() {
            group.bench_with_input(BenchmarkId::new("gpu_exact", n), &n, |b, _| {
                b.iter(|| {
                    g.evaluate_all(&exact, &cands, &mut out).expect("GPU");
                    black_box(out[n - 1])
                })
            });
        }
    }
    group.finish();
}

criterion_group!(group, benches);
criterion_main!(group);
