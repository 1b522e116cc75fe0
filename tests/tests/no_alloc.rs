//! Zero heap allocations per control step on the host path, counted by `allocation-counter`'s
//! global allocator. It counts the test thread's allocations only: libtest's main thread
//! allocates now and then while a test runs (under load it did so between two readings of a
//! process-wide counter, and the test failed with 4 allocations that were not the controller's).

use drcc_core::{ControllerConfig, Moments, PaperController, PaperPredictions, Sym2, Vec2};
use rand_core::SeedableRng;

/// For the smooth default, the paper's controller and the differential drive.
#[test]
fn control_step_allocates_nothing() {
    let diff = ControllerConfig {
        plant: drcc_core::dynamics::Plant::DiffDrive(drcc_core::dynamics::DiffDrive::default()),
        ..ControllerConfig::default()
    };
    for cfg in [ControllerConfig::default(), ControllerConfig::PAPER, diff] {
        steps_allocate_nothing(cfg);
    }
}

fn steps_allocate_nothing(cfg: ControllerConfig) {
    let mut ctl = Box::new(PaperController::new(cfg).unwrap());
    let mut preds = Box::new(PaperPredictions::new());
    for i in 0..16u32 {
        let m = Moments {
            mean: Vec2::new(i as f32 * 0.5 - 4.0, 1.0),
            cov: Sym2::isotropic(0.05),
        };
        preds.push(i, &[m; 40]).unwrap();
    }
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(1);
    let mut robot = Vec2::new(-4.0, -1.0);
    let steps = allocation_counter::measure(|| {
        for _ in 0..5 {
            let plan = ctl
                .step(robot, Vec2::new(4.0, 3.0), &preds, &mut rng)
                .unwrap();
            robot += plan.control * 0.1;
        }
    });
    assert_eq!(steps.count_total, 0, "control steps allocated: {steps:?}");
    // The counter works (the assertion above is not vacuous).
    let probe = allocation_counter::measure(|| {
        let v: Vec<u8> = std::hint::black_box(vec![1u8; 10]);
        assert!(v.capacity() >= 10);
    });
    assert_eq!(probe.count_total, 1);
}
