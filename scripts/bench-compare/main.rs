//! One control step of `Controller<40, 400, 40, P>`, timed with `std::time::Instant`: the bench
//! of scripts/bench-compare.sh, built twice from this one source, against the base revision's
//! drcc-core (crate `bench-base`, feature `base`) and the working tree's (crate `bench-new`).
//!
//! `bench-{base,new} CASE [STEPS] [WARMUP]` runs WARMUP untimed steps, then STEPS timed ones
//! (each `ctl.reset(); ctl.step(robot, goal, &preds, &mut rng)`, robot (−5, 0), goal (5, 0),
//! `Pcg64Mcg::seed_from_u64(1)`), and prints one line
//! `RESULT case=CASE steps=N median_ms=… q1_ms=… q3_ms=… min_ms=… mean_ms=… control=(…) cost=…
//! feasible=…` (the last plan: the same in base and new when both do the same work).
//!
//! Cases: `paper_P1`, `paper_P16`, `paper_P32`, `exact_P16` (the paper's configuration:
//! `ControllerConfig::default()` at the base revision f3cea39, `ControllerConfig::PAPER` since),
//! and, in bench-new only, `default_P16` (today's smooth default `ControllerConfig::default()`).
//!
//! `bench_crowd` and `constant_velocity` are copied verbatim from tests/src/lib.rs.

use drcc_core::{Controller, ControllerConfig, Moments, Predictions, RiskModel, Sym2, Vec2};
use rand_core::SeedableRng;
use std::hint::black_box;
use std::time::Instant;

/// `count` pedestrians crossing the robot's path in two columns of eight, walking at 1 m/s in
/// alternate directions; covariance growing linearly with time. Panics if `count > P`.
///
/// A copy of `drcc_tests::bench_crowd` (and [`constant_velocity`] of `drcc_tests`), kept here on
/// purpose: this bench builds against drcc-core alone at the base revision too, where the
/// tests crate's API differs, and both builds must run the same crowd.
pub fn bench_crowd<const P: usize, const K: usize>(count: usize) -> Predictions<P, K> {
    let mut preds = Predictions::new();
    for i in 0..count {
        let col = (i % 8) as f32;
        let row = (i / 8) as f32;
        let start = Vec2::new(-3.5 + col, if i % 2 == 0 { -2.5 - row } else { 2.5 + row });
        let vel = Vec2::new(0.1, if i % 2 == 0 { 1.0 } else { -1.0 });
        let steps = constant_velocity(start, vel, 0, |t| Sym2::new(0.05 * t, 0.01 * t, 0.05 * t));
        preds.push(i as u32, &steps).expect("valid bench crowd");
    }
    preds
}

/// Moments of a pedestrian walking at constant velocity on the controller grid, `K` steps of
/// 0.1 s starting `offset` steps from now: step `k` has mean `start + vel·τ` and covariance
/// `cov(τ)`, `τ = 0.1·(offset + k + 1)` s.
pub fn constant_velocity<const K: usize>(
    start: Vec2,
    vel: Vec2,
    offset: usize,
    cov: impl Fn(f32) -> Sym2,
) -> [Moments; K] {
    let mut steps = [Moments::default(); K];
    for (k, m) in steps.iter_mut().enumerate() {
        let tau = (offset + k + 1) as f32 * 0.1;
        *m = Moments {
            mean: start + vel * tau,
            cov: cov(tau),
        };
    }
    steps
}

/// The paper's configuration in this build's drcc-core.
#[cfg(feature = "base")]
fn paper() -> ControllerConfig {
    ControllerConfig::default()
}

/// The paper's configuration in this build's drcc-core.
#[cfg(not(feature = "base"))]
fn paper() -> ControllerConfig {
    ControllerConfig::PAPER
}

/// Per-step times in ms of `steps` timed steps after `warmup` untimed ones, and a summary of
/// the last plan (`control`, `cost`, `feasible_candidates`), which base and new should share
/// when they do the same work.
fn run<const P: usize>(
    count: usize,
    config: ControllerConfig,
    steps: usize,
    warmup: usize,
) -> (Vec<f64>, String) {
    run_on::<P>(&bench_crowd::<P, 40>(count), config, steps, warmup)
}

/// `P` pedestrians standing still on a ring of radius 10 m around the robot's start (−5, 0),
/// covariance `25·I` m² at every step: every position the robot can reach violates the
/// constraint against each of them and penetrates none, so no candidate is ever feasible and
/// every candidate's risk is evaluated (the worst case of tests/benches/worst_case.rs).
fn ring<const P: usize>() -> Predictions<P, 40> {
    let mut preds = Predictions::new();
    for i in 0..P {
        let angle = std::f32::consts::TAU * i as f32 / P as f32;
        let start = Vec2::new(-5.0 + 10.0 * angle.cos(), 10.0 * angle.sin());
        let steps = constant_velocity(start, Vec2::new(0.0, 0.0), 0, |_| Sym2::new(25.0, 0.0, 25.0));
        preds.push(i as u32, &steps).expect("valid ring");
    }
    preds
}

/// [`run`] on given predictions.
fn run_on<const P: usize>(
    preds: &Predictions<P, 40>,
    config: ControllerConfig,
    steps: usize,
    warmup: usize,
) -> (Vec<f64>, String) {
    let preds = preds.clone();
    let mut ctl = Box::new(Controller::<40, 400, 40, P>::new(config).expect("valid config"));
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(1);
    let (robot, goal) = (Vec2::new(-5.0, 0.0), Vec2::new(5.0, 0.0));
    let mut times = Vec::with_capacity(steps);
    let mut last = String::new();
    for i in 0..warmup + steps {
        let t0 = Instant::now();
        ctl.reset();
        let plan = ctl
            .step(black_box(robot), black_box(goal), &preds, &mut rng)
            .expect("valid step");
        black_box(plan.control);
        let dt = t0.elapsed();
        if i >= warmup {
            times.push(dt.as_secs_f64() * 1e3);
        }
        if i + 1 == warmup + steps {
            last = format!(
                "control=({:.5},{:.5}) cost={:.4} feasible={}",
                plan.control.x, plan.control.y, plan.cost, plan.feasible_candidates
            );
        }
    }
    (times, last)
}

/// The `q`-quantile of sorted `v`, linear interpolation.
fn quantile(v: &[f64], q: f64) -> f64 {
    let x = q * (v.len() - 1) as f64;
    let (lo, hi) = (x.floor() as usize, x.ceil() as usize);
    v[lo] + (v[hi] - v[lo]) * (x - lo as f64)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let usage = || -> ! {
        eprintln!("usage: {} CASE [STEPS=300] [WARMUP=20]", args[0]);
        eprintln!("cases: paper_P1 paper_P16 paper_P32 exact_P16 worst_P32, and new only default_P1 default_P16 default_P32");
        std::process::exit(2)
    };
    let case = args.get(1).map(String::as_str).unwrap_or_else(|| usage());
    let num = |i: usize, d: usize| {
        args.get(i)
            .map(|s| s.parse::<usize>().unwrap_or_else(|_| usage()))
            .unwrap_or(d)
    };
    let (steps, warmup) = (num(2, 300).max(1), num(3, 20));
    let exact = || {
        let mut c = paper();
        c.risk.model = RiskModel::Exact;
        c
    };
    let (mut times, last) = match case {
        "paper_P1" => run::<1>(1, paper(), steps, warmup),
        "paper_P16" => run::<16>(16, paper(), steps, warmup),
        "paper_P32" => run::<32>(32, paper(), steps, warmup),
        "exact_P16" => run::<16>(16, exact(), steps, warmup),
        "worst_P32" => run_on::<32>(&ring::<32>(), paper(), steps, warmup),
        #[cfg(not(feature = "base"))]
        "default_P16" => run::<16>(16, ControllerConfig::default(), steps, warmup),
        #[cfg(not(feature = "base"))]
        "default_P1" => run::<1>(1, ControllerConfig::default(), steps, warmup),
        #[cfg(not(feature = "base"))]
        "default_P32" => run::<32>(32, ControllerConfig::default(), steps, warmup),
        _ => usage(),
    };
    times.sort_by(f64::total_cmp);
    let mean = times.iter().sum::<f64>() / times.len() as f64;
    println!(
        "RESULT case={case} steps={} median_ms={:.4} q1_ms={:.4} q3_ms={:.4} min_ms={:.4} mean_ms={:.4} {last}",
        times.len(),
        quantile(&times, 0.5),
        quantile(&times, 0.25),
        quantile(&times, 0.75),
        times[0],
        mean
    );
}
