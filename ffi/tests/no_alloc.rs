//! The C API allocates nothing: init, configuration, pushes, steps, plan reads and error paths
//! make zero heap allocations, counted by `allocation-counter`'s global allocator (this thread's
//! only, as in tests/tests/no_alloc.rs). The library has no allocator of its own; on hosted
//! targets it links std for its panic runtime only.
#![allow(unsafe_code)] // the API is `extern "C"`.

use std::ptr::{null, null_mut};

use drcc_ffi::*;

#[repr(C, align(8))]
struct Storage([u8; DRCC_PAPER_STORAGE_SIZE]);

#[test]
fn the_c_api_allocates_nothing() {
    let mut storage = Box::new(Storage([0; DRCC_PAPER_STORAGE_SIZE]));
    let moments = vec![
        DrccMoments {
            mean: DrccVec2 { x: 0.0, y: 0.1 },
            cov: DrccSym2 {
                xx: 0.05,
                xy: 0.0,
                yy: 0.05
            },
        };
        40
    ];
    let samples: Vec<f32> = (0..40 * 6 * 2).map(|i| (i % 11) as f32 * 0.1).collect();
    let mut out = vec![DrccVec2::default(); 40];
    let mut msg = vec![0 as std::ffi::c_char; 200];
    for paper in [true, false] {
        let k = if paper { 40 } else { 20 };
        // SAFETY: every pointer points to at least the elements its length says.
        let api = allocation_counter::measure(|| unsafe {
            let mut ctrl = null_mut();
            let mut cfg = DrccConfig::from_core(&drcc_core::ControllerConfig::default());
            assert_eq!(drcc_config_paper(&mut cfg), DRCC_OK);
            let s = storage.0.as_mut_ptr().cast();
            let st = if paper {
                drcc_paper_init(s, DRCC_PAPER_STORAGE_SIZE, null(), &mut ctrl)
            } else {
                drcc_small_init(s, DRCC_PAPER_STORAGE_SIZE, null(), &mut ctrl)
            };
            assert_eq!(st, DRCC_OK);
            assert_eq!(drcc_seed(ctrl, 3), DRCC_OK);
            assert_eq!(drcc_push_moments(ctrl, 1, moments.as_ptr(), k), DRCC_OK);
            assert_eq!(drcc_push_samples(ctrl, 2, samples.as_ptr(), 6, k), DRCC_OK);
            for goal in [3.0, 2.5] {
                let mut sum = DrccPlanSummary::default();
                let robot = DrccVec2 { x: -3.0, y: 0.0 };
                let goal = DrccVec2 { x: goal, y: 0.0 };
                assert_eq!(drcc_step(ctrl, robot, 0.0, goal, &mut sum), DRCC_OK);
                assert_eq!(drcc_plan_inputs(ctrl, out.as_mut_ptr(), k), DRCC_OK);
                assert_eq!(drcc_plan_positions(ctrl, out.as_mut_ptr(), k), DRCC_OK);
            }
            assert_eq!(drcc_set_config(ctrl, &cfg), DRCC_OK);
            // Error paths format their message into the storage, not the heap.
            let nan = DrccVec2 {
                x: f32::NAN,
                y: 0.0,
            };
            assert_eq!(
                drcc_step(ctrl, nan, 0.0, nan, null_mut()),
                DRCC_ERR_NON_FINITE
            );
            assert_eq!(
                drcc_push_moments(ctrl, 1, moments.as_ptr(), k + 1),
                DRCC_ERR_WRONG_LENGTH
            );
            cfg.epsilon = 2.0;
            assert_eq!(drcc_set_config(ctrl, &cfg), DRCC_ERR_INVALID_CONFIG);
            assert!(drcc_last_error_message(ctrl, msg.as_mut_ptr(), msg.len()) > 0);
            assert_eq!(drcc_release(ctrl), DRCC_OK);
        });
        assert_eq!(api.count_total, 0, "paper = {paper}: {api:?}");
    }
    // The counter works (the assertions above are not vacuous).
    let probe = allocation_counter::measure(|| drop(std::hint::black_box(vec![0u8; 8])));
    assert_eq!(probe.count_total, 1);
}
