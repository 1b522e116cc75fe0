//! The work of one control step is fixed by the capacities (see the `controller` module docs):
//! `I·N` rollouts of `K` steps, `I·(N−1)·K` pairs of normal draws, whatever the scene.

use drcc_core::cem::Evaluation;
use drcc_core::{
    BatchEvaluator, ControllerConfig, Moments, PaperController, PaperPredictions, Problem, Sym2,
    Vec2,
};
use rand_core::{Rng, SeedableRng, TryRng};
use std::convert::Infallible;

/// Counts the generator calls.
struct Counting {
    inner: rand_pcg::Pcg64Mcg,
    u32s: usize,
    u64s: usize,
}

impl TryRng for Counting {
    type Error = Infallible;
    fn try_next_u32(&mut self) -> Result<u32, Infallible> {
        self.u32s += 1;
        Ok(self.inner.next_u32())
    }
    fn try_next_u64(&mut self) -> Result<u64, Infallible> {
        self.u64s += 1;
        Ok(self.inner.next_u64())
    }
    fn try_fill_bytes(&mut self, dst: &mut [u8]) -> Result<(), Infallible> {
        self.inner.fill_bytes(dst);
        Ok(())
    }
}

/// Counts rollouts handed to a backend, and evaluates them with the reference.
struct CountingBackend {
    pushed: usize,
    evaluated: usize,
    inputs: Vec<[Vec2; 40]>,
    problem: Option<(
        Vec2,
        Vec2,
        PaperPredictions,
        ControllerConfig,
        drcc_core::cem::RiskContext,
    )>,
}

impl BatchEvaluator<40, 16> for CountingBackend {
    type Error = Infallible;
    fn begin(&mut self, p: &Problem<'_, 40, 16>) -> Result<(), Infallible> {
        let config = ControllerConfig {
            plant: p.plant,
            cost: p.cost,
            ..ControllerConfig::default()
        };
        self.problem = Some((p.robot, p.goal, p.predictions.clone(), config, p.risk));
        self.inputs.clear();
        Ok(())
    }
    fn push(&mut self, _index: u32, inputs: &[Vec2; 40]) {
        self.pushed += 1;
        self.inputs.push(*inputs);
    }
    fn evaluate(
        &mut self,
        visit: &mut dyn FnMut(u32, &[Vec2; 40], Evaluation),
    ) -> Result<(), Infallible> {
        let (robot, goal, preds, config, risk) = self.problem.as_ref().expect("begin");
        let problem = Problem {
            robot: *robot,
            heading: 0.0,
            goal: *goal,
            predictions: preds,
            risk: *risk,
            plant: config.plant,
            cost: config.cost,
            candidates: self.inputs.len(),
        };
        let mut pos = [Vec2::ZERO; 40];
        for (i, u) in self.inputs.iter().enumerate() {
            self.evaluated += 1;
            visit(i as u32, u, problem.evaluate(u, &mut pos));
        }
        self.inputs.clear();
        Ok(())
    }
}

fn crowd(n: u32, spread: f32) -> PaperPredictions {
    let mut p = PaperPredictions::new();
    for i in 0..n {
        let m = Moments {
            mean: Vec2::new(spread * (i as f32 - 3.0), 0.3 * i as f32),
            cov: Sym2::isotropic(0.1),
        };
        p.push(i, &[m; 40]).unwrap();
    }
    p
}

const K: usize = 40;
const N: usize = 400;
const I: usize = 5;

#[test]
fn rollouts_and_draws_per_step_are_fixed_by_the_capacities() {
    let scenes = [crowd(0, 1.0), crowd(16, 0.5), crowd(5, 3.0)];
    let mut counts = Vec::new();
    for preds in &scenes {
        let mut ctl = PaperController::new(ControllerConfig::default()).unwrap();
        let mut rng = Counting {
            inner: rand_pcg::Pcg64Mcg::seed_from_u64(3),
            u32s: 0,
            u64s: 0,
        };
        let mut backend = CountingBackend {
            pushed: 0,
            evaluated: 0,
            inputs: Vec::new(),
            problem: None,
        };
        ctl.step_batched(
            Vec2::new(-4.0, 0.0),
            Vec2::new(4.0, 0.0),
            preds,
            &mut rng,
            &mut backend,
        )
        .unwrap();
        // Exactly I·N rollouts handed out and evaluated.
        assert_eq!(backend.pushed, I * N);
        assert_eq!(backend.evaluated, I * N);
        // One 64-bit draw per pair of normals, I·(N−1)·K pairs; the Ziggurat's slow path (the
        // top strip and the wedges, about 3 % of samples) adds a uniform and sometimes a retry.
        let pairs = I * (N - 1) * K;
        assert!(
            rng.u64s >= pairs && rng.u64s + rng.u32s <= pairs + pairs / 10,
            "{} + {}",
            rng.u64s,
            rng.u32s
        );
        counts.push((rng.u32s, rng.u64s));
        // The streaming step draws exactly the same numbers.
        let mut ctl2 = PaperController::new(ControllerConfig::default()).unwrap();
        let mut rng2 = Counting {
            inner: rand_pcg::Pcg64Mcg::seed_from_u64(3),
            u32s: 0,
            u64s: 0,
        };
        ctl2.step(Vec2::new(-4.0, 0.0), Vec2::new(4.0, 0.0), preds, &mut rng2)
            .unwrap();
        assert_eq!((rng2.u32s, rng2.u64s), (rng.u32s, rng.u64s));
    }
    // The randomness consumed does not depend on the scene.
    assert!(counts.windows(2).all(|w| w[0] == w[1]), "{counts:?}");
}
