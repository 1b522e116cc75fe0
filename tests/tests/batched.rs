//! The batched step (the GPU's entry point) with an exact CPU backend gives the streaming step's
//! plan bit for bit: one selection rule, two evaluation paths.

use drcc_core::cem::Evaluation;
use drcc_core::{BatchEvaluator, Moments, PaperController, PaperPredictions, Problem, Sym2, Vec2};
use drcc_core::{ControllerConfig, Predictions};
use drcc_tests::{RecordedBatch, constant_velocity};
use rand_core::SeedableRng;

/// Stores the batch and evaluates it with the core's reference evaluation.
#[derive(Default)]
struct CpuBatch {
    batch: RecordedBatch<40, 16>,
    pushes: usize,
}

impl BatchEvaluator<40, 16> for CpuBatch {
    type Error = &'static str;
    fn begin(&mut self, p: &Problem<'_, 40, 16>) -> Result<(), Self::Error> {
        self.batch.begin(p);
        Ok(())
    }
    fn push(&mut self, index: u32, inputs: &[Vec2; 40]) {
        self.batch.push(index, inputs);
        self.pushes += 1;
    }
    fn evaluate(
        &mut self,
        visit: &mut dyn FnMut(u32, &[Vec2; 40], Evaluation),
    ) -> Result<(), Self::Error> {
        let problem = self.batch.problem().ok_or("begin not called")?;
        let mut pos = [Vec2::ZERO; 40];
        for (i, u) in self.batch.inputs.iter().enumerate() {
            visit(i as u32, u, problem.evaluate(u, &mut pos));
        }
        Ok(())
    }
}

fn scene(t: usize) -> PaperPredictions {
    let mut preds = Predictions::new();
    for i in 0..7u32 {
        let base = Vec2::new(-2.5 + 0.8 * i as f32, if i % 2 == 0 { -1.5 } else { 1.5 });
        let v = Vec2::new(0.05, if i % 2 == 0 { 0.7 } else { -0.7 });
        let steps = constant_velocity(base, v, t, |tau| {
            Sym2::new(0.03 * tau, -0.01 * tau, 0.02 * tau)
        });
        preds.push(i, &steps).unwrap();
    }
    preds
}

#[test]
fn batched_equals_streaming_bit_for_bit() {
    let mut a = PaperController::new(ControllerConfig::default()).unwrap();
    let mut b = PaperController::new(ControllerConfig::default()).unwrap();
    let mut ra = rand_pcg::Pcg64Mcg::seed_from_u64(21);
    let mut rb = rand_pcg::Pcg64Mcg::seed_from_u64(21);
    let mut backend = CpuBatch::default();
    let (mut pa, mut pb) = (Vec2::new(-3.0, 0.0), Vec2::new(-3.0, 0.0));
    let goal = Vec2::new(3.0, 0.2);
    for t in 0..25 {
        let preds = scene(t);
        let x = *a.step(pa, goal, &preds, &mut ra).unwrap();
        let y = *b
            .step_batched(pb, goal, &preds, &mut rb, &mut backend)
            .unwrap();
        assert_eq!(x.status, y.status, "t = {t}");
        assert_eq!(x.inputs, y.inputs, "t = {t}");
        assert_eq!(x.positions, y.positions);
        assert_eq!(
            (x.cost.to_bits(), x.max_risk.to_bits()),
            (y.cost.to_bits(), y.max_risk.to_bits())
        );
        pa += x.control * 0.1;
        pb += y.control * 0.1;
    }
    assert_eq!(backend.pushes, 25 * 5 * 400);
}

#[test]
fn batched_equals_streaming_when_nothing_is_feasible() {
    let mut preds = PaperPredictions::new();
    preds
        .push(
            1,
            &[Moments {
                mean: Vec2::new(0.05, 0.0),
                cov: Sym2::isotropic(0.2),
            }; 40],
        )
        .unwrap();
    let mut a = PaperController::new(ControllerConfig::default()).unwrap();
    let mut b = PaperController::new(ControllerConfig::default()).unwrap();
    let mut ra = rand_pcg::Pcg64Mcg::seed_from_u64(8);
    let mut rb = rand_pcg::Pcg64Mcg::seed_from_u64(8);
    let x = *a
        .step(Vec2::ZERO, Vec2::new(3.0, 0.0), &preds, &mut ra)
        .unwrap();
    let y = *b
        .step_batched(
            Vec2::ZERO,
            Vec2::new(3.0, 0.0),
            &preds,
            &mut rb,
            &mut CpuBatch::default(),
        )
        .unwrap();
    assert_eq!(x.status, drcc_core::Status::NoFeasibleSample);
    assert_eq!(x.inputs, y.inputs);
    assert_eq!(x.risk_score.to_bits(), y.risk_score.to_bits());
}
