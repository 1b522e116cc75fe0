//! Zero heap allocations per control step on the host path, counted by a global allocator.
//! Only the test thread's allocations count: libtest's main thread allocates now and then while
//! a test runs (under load it did so between the two readings of a process-wide counter, and
//! the test failed with 4 allocations that were not the controller's).
#![allow(unsafe_code)] // a counting GlobalAlloc needs `unsafe impl`; the core itself has none.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use drcc_core::{ControllerConfig, Moments, PaperController, PaperPredictions, Sym2, Vec2};
use rand_core::SeedableRng;

struct Counting;

thread_local! {
    /// Allocations made by this thread (const-initialized: reading it never allocates).
    static ALLOCS: Cell<usize> = const { Cell::new(0) };
}

/// This thread's allocation count.
fn allocs() -> usize {
    ALLOCS.with(Cell::get)
}

// SAFETY: forwards to the system allocator unchanged and only counts calls.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        // `try_with`: a thread being torn down has no counter any more.
        let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(p, l) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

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
    let before = allocs();
    let mut robot = Vec2::new(-4.0, -1.0);
    for _ in 0..5 {
        let plan = ctl
            .step(robot, Vec2::new(4.0, 3.0), &preds, &mut rng)
            .unwrap();
        robot += plan.control * 0.1;
    }
    let after = allocs();
    assert_eq!(after - before, 0, "control steps allocated");
    // The counter works (the assertion above is not vacuous).
    let v: Vec<u8> = std::hint::black_box(vec![1u8; 10]);
    assert!(allocs() > after && v.capacity() >= 10);
}
