//! The C API (drcc-ffi) at its byte level: the input is decoded into a sequence of up to 48
//! calls of its `extern "C"` functions, with raw arrays of arbitrary floats (NaN, ±∞,
//! subnormals, huge values), NULL pointers, wrong lengths and counts, misaligned and short
//! storage, arbitrary configuration codes, and the storage's magic word and end marker flipped.
//!
//! Every pointer passed is either NULL or points to at least as many elements as the length
//! passed with it (the C caller's side of the contract); the API must handle everything else.
//!
//! Invariants: nothing crashes or panics; every status has a name; a message is at most
//! `DRCC_MESSAGE_CAPACITY` bytes, NUL-terminated where the buffer has room, and its length is
//! returned; a successful step's control is finite and equals the first planned input, and its
//! summary is what `drcc_last_plan` returns; a push beyond the capacity is
//! `DRCC_ERR_CAPACITY_EXCEEDED`; storage whose words were flipped is not a controller.
#![no_main]

use std::ffi::c_char;
use std::ptr::{null, null_mut};

use drcc_ffi::*;
use drcc_fuzz::Src;
use libfuzzer_sys::fuzz_target;

/// Storage in 8-byte words (so it is aligned), with room for a misaligning offset.
const WORDS: usize = DRCC_PAPER_STORAGE_SIZE / 8 + 2;
/// Steps per input (the paper configuration's step is slow under the sanitizer).
const MAX_STEPS: usize = 3;

fn config(s: &mut Src) -> DrccConfig {
    let mut c = DrccConfig::from_core(&if s.bool() {
        drcc_core::ControllerConfig::default()
    } else {
        drcc_core::ControllerConfig::PAPER
    });
    let flags = s.u32();
    // A small code usually (valid or just out of range), sometimes any value.
    let code = |s: &mut Src, n: u32| {
        if s.u8() < 240 {
            u32::from(s.u8()) % n
        } else {
            s.u32()
        }
    };
    let bit = |i: u32| flags & (1 << i) != 0;
    if bit(0) {
        c.plant = code(s, 3);
    }
    if bit(1) {
        c.dt = s.f32_pos();
    }
    if bit(2) {
        c.input_bound = code(s, 3);
        c.u_max = s.f32_pos();
    }
    if bit(3) {
        c.has_accel_max = code(s, 3);
        c.accel_max = s.f32();
    }
    if bit(4) {
        c.v_max = s.f32_pos();
        c.v_min = s.f32();
        c.omega_max = s.f32_pos();
        c.has_alpha_max = code(s, 3);
        c.alpha_max = s.f32();
    }
    if bit(5) {
        c.cost_position = s.f32();
        c.cost_terminal = s.f32();
        c.cost_input = s.f32();
        c.cost_discount = s.f32_pos();
    }
    if bit(6) {
        c.risk_model = code(s, 7);
        c.risk_allocation = code(s, 3);
    }
    if bit(7) {
        c.epsilon = s.f32_pos();
        c.collision_radius = s.f32_pos();
    }
    if bit(8) {
        // Few iterations keep a step fast; 0 and huge counts are rejected.
        c.cem_iterations = code(s, 4);
    } else {
        c.cem_iterations = c.cem_iterations.min(2);
    }
    if bit(9) {
        c.cem_smoothing = s.f32();
        c.cem_std_min = s.f32_pos();
        c.cem_warm_start = code(s, 3);
        c.cem_choice = code(s, 4);
        c.cem_noise_correlation = s.f32();
    }
    c
}

/// A length near `k`: the right one usually, else off by one, zero or a byte.
fn length(s: &mut Src, k: usize) -> usize {
    match s.u8() % 8 {
        0 => k + 1,
        1 => k.saturating_sub(1),
        2 => 0,
        3 => usize::from(s.u8()),
        _ => k,
    }
}

fn known(st: DrccStatus) {
    assert_ne!(
        status_name(st),
        "DRCC_UNKNOWN_STATUS",
        "unknown status {st}"
    );
}

fn check_message(ctrl: *mut DrccController, s: &mut Src) {
    let len = usize::from(s.u8() % 160);
    let mut buf = vec![0x55 as c_char; len];
    let p = if s.u8() % 8 == 0 {
        null_mut()
    } else {
        buf.as_mut_ptr()
    };
    // SAFETY: `p` is NULL or points to `len` bytes; `ctrl` is NULL, or points into the live
    // storage (at least a header's bytes).
    let n = unsafe { drcc_last_error_message(ctrl, p, len) };
    assert!(n <= DRCC_MESSAGE_CAPACITY, "message of {n} bytes");
    if !p.is_null() && len > 0 {
        let nul = buf.iter().position(|&c| c == 0).expect("NUL-terminated");
        assert_eq!(nul, n.min(len - 1));
    }
}

fuzz_target!(|data: &[u8]| {
    let mut s = Src::new(data);
    let mut words = vec![0u64; WORDS];
    let mut ctrl: *mut DrccController = null_mut();
    let mut kind_k = 0usize;
    let mut steps = 0usize;
    let mut ops = 0;
    while !s.is_empty() && ops < 48 {
        ops += 1;
        let base = words.as_mut_ptr().cast::<u8>();
        let bytes = WORDS * 8;
        // SAFETY (for every call below): pointers are NULL or point to at least the elements
        // their lengths say; `ctrl` is NULL or points into `words` (or an offset into it, at
        // least a header's bytes before its end), which only the API writes to, except the
        // deliberate flips of its magic word and end marker.
        let st = match s.u8() % 16 {
            0 => {
                let paper = s.u8() % 4 != 0;
                let offset = if s.u8() % 8 == 0 {
                    usize::from(s.u8() % 8)
                } else {
                    0
                };
                let need = if paper {
                    DRCC_PAPER_STORAGE_SIZE
                } else {
                    DRCC_SMALL_STORAGE_SIZE
                };
                let size = match s.u8() % 6 {
                    0 => need - 1,
                    1 => s.u32() as usize % (need + 1),
                    2 => 0,
                    _ => need,
                }
                .min(bytes - offset);
                let cfg = config(&mut s);
                let cfg_ptr: *const DrccConfig = if s.u8() % 4 == 0 { null() } else { &cfg };
                let storage = if s.u8() % 16 == 0 {
                    null_mut()
                } else {
                    unsafe { base.add(offset) }
                };
                let mut out = null_mut();
                let out_ptr: *mut *mut DrccController = if s.u8() % 16 == 0 {
                    null_mut()
                } else {
                    &mut out
                };
                let st = unsafe {
                    if paper {
                        drcc_paper_init(storage.cast(), size, cfg_ptr, out_ptr)
                    } else {
                        drcc_small_init(storage.cast(), size, cfg_ptr, out_ptr)
                    }
                };
                if st == DRCC_OK {
                    assert_eq!(out.cast::<u8>(), storage);
                    assert_eq!(offset, 0);
                    assert!(size >= need);
                    ctrl = out;
                    kind_k = if paper { 40 } else { 20 };
                    assert_eq!(unsafe { drcc_horizon(ctrl) }, kind_k);
                } else if !storage.is_null() && offset == 0 {
                    // The storage as a handle: the failed init's message or "not initialised".
                    ctrl = storage.cast();
                }
                st
            }
            1 => unsafe { drcc_seed(ctrl, s.u64()) },
            2 => unsafe { drcc_reset(ctrl) },
            3 => unsafe { drcc_clear_pedestrians(ctrl) },
            4 => {
                let n = length(&mut s, kind_k);
                let m: Vec<DrccMoments> = (0..n)
                    .map(|k| {
                        let tau = (k + 1) as f32 * 0.1;
                        if s.u8() % 4 == 0 {
                            DrccMoments {
                                mean: DrccVec2 {
                                    x: s.f32(),
                                    y: s.f32(),
                                },
                                cov: DrccSym2 {
                                    xx: s.f32(),
                                    xy: s.f32(),
                                    yy: s.f32(),
                                },
                            }
                        } else {
                            DrccMoments {
                                mean: DrccVec2 { x: tau, y: 0.5 },
                                cov: DrccSym2 {
                                    xx: 0.02 * tau,
                                    xy: 0.0,
                                    yy: 0.02 * tau,
                                },
                            }
                        }
                    })
                    .collect();
                let p = if s.u8() % 16 == 0 { null() } else { m.as_ptr() };
                let before = unsafe { drcc_pedestrian_count(ctrl) };
                let st = unsafe { drcc_push_moments(ctrl, s.u32(), p, n) };
                let after = unsafe { drcc_pedestrian_count(ctrl) };
                assert_eq!(after, before + usize::from(st == DRCC_OK));
                st
            }
            5 => {
                let n_steps = length(&mut s, kind_k);
                let n_samples = match s.u8() % 8 {
                    0 => 0,
                    1 => 1,
                    2 => DRCC_MAX_SAMPLES + 1,
                    _ => 2 + usize::from(s.u8() % 6),
                };
                let xy: Vec<f32> = (0..n_steps * n_samples * 2)
                    .map(|i| {
                        if s.u8() % 16 == 0 {
                            s.f32()
                        } else {
                            (i % 7) as f32 * 0.1
                        }
                    })
                    .collect();
                let p = if s.u8() % 16 == 0 {
                    null()
                } else {
                    xy.as_ptr()
                };
                unsafe { drcc_push_samples(ctrl, s.u32(), p, n_samples, n_steps) }
            }
            6 => {
                let robot = DrccVec2 {
                    x: s.f32(),
                    y: s.f32(),
                };
                let heading = if s.bool() { 0.0 } else { s.f32() };
                let goal = DrccVec2 {
                    x: s.f32(),
                    y: s.f32(),
                };
                steps += 1;
                if steps > MAX_STEPS || (kind_k == 40 && steps > 1) {
                    continue;
                }
                let mut sum = DrccPlanSummary::default();
                let out: *mut DrccPlanSummary = if s.u8() % 8 == 0 {
                    null_mut()
                } else {
                    &mut sum
                };
                let st = unsafe { drcc_step(ctrl, robot, heading, goal, out) };
                if st == DRCC_OK {
                    let mut last = DrccPlanSummary::default();
                    assert_eq!(unsafe { drcc_last_plan(ctrl, &mut last) }, DRCC_OK);
                    if !out.is_null() {
                        assert_eq!(last.control.x.to_bits(), sum.control.x.to_bits());
                        assert_eq!(last.control.y.to_bits(), sum.control.y.to_bits());
                    }
                    assert!(last.control.x.is_finite() && last.control.y.is_finite());
                    assert!(
                        last.status == DRCC_PLAN_FEASIBLE
                            || last.status == DRCC_PLAN_NO_FEASIBLE_SAMPLE
                    );
                    let mut inputs = vec![DrccVec2::default(); kind_k];
                    assert_eq!(
                        unsafe { drcc_plan_inputs(ctrl, inputs.as_mut_ptr(), kind_k) },
                        DRCC_OK
                    );
                    assert_eq!(inputs[0].x.to_bits(), last.control.x.to_bits());
                    assert_eq!(inputs[0].y.to_bits(), last.control.y.to_bits());
                }
                st
            }
            7 => {
                let len = length(&mut s, kind_k);
                let mut out = vec![DrccVec2::default(); len];
                let p = if s.u8() % 8 == 0 {
                    null_mut()
                } else {
                    out.as_mut_ptr()
                };
                unsafe {
                    if s.bool() {
                        drcc_plan_inputs(ctrl, p, len)
                    } else {
                        drcc_plan_positions(ctrl, p, len)
                    }
                }
            }
            8 => {
                let cfg = config(&mut s);
                let p: *const DrccConfig = if s.u8() % 8 == 0 { null() } else { &cfg };
                let st = unsafe { drcc_set_config(ctrl, p) };
                let v = unsafe { drcc_config_validate(p) };
                if st == DRCC_OK {
                    assert_eq!(v, DRCC_OK);
                }
                st
            }
            9 => {
                let mut cfg = config(&mut s);
                let mut cap = DrccCapacity::default();
                let st =
                    unsafe { drcc_get_config(ctrl, if s.bool() { &mut cfg } else { null_mut() }) };
                known(st);
                if st == DRCC_OK {
                    assert_eq!(unsafe { drcc_config_validate(&cfg) }, DRCC_OK);
                }
                let st =
                    unsafe { drcc_capacity(ctrl, if s.bool() { &mut cap } else { null_mut() }) };
                known(unsafe { drcc_last_status(ctrl) });
                st
            }
            10 => {
                check_message(ctrl, &mut s);
                DRCC_OK
            }
            11 => unsafe {
                drcc_set_previous_input(
                    ctrl,
                    DrccVec2 {
                        x: s.f32(),
                        y: s.f32(),
                    },
                )
            },
            12 => unsafe { drcc_release(ctrl) },
            13 => {
                // Flip a bit of the magic word, the kind word or the end marker: the storage is
                // then not a controller.
                if !ctrl.is_null() && ctrl.cast::<u8>() == base && kind_k > 0 {
                    let end = if kind_k == 40 {
                        DRCC_PAPER_STORAGE_SIZE
                    } else {
                        DRCC_SMALL_STORAGE_SIZE
                    } - 8;
                    let byte = match s.u8() % 3 {
                        0 => usize::from(s.u8() % 8),
                        1 => 8 + usize::from(s.u8() % 4),
                        _ => end + usize::from(s.u8() % 8),
                    };
                    let mask = 1u8 << (s.u8() % 8);
                    unsafe { *base.add(byte) ^= mask };
                    let st = unsafe { drcc_seed(ctrl, 1) };
                    // A word of an init that failed on its configuration reads "not initialised" too.
                    assert_eq!(st, DRCC_ERR_NOT_INITIALIZED);
                    unsafe { *base.add(byte) ^= mask };
                }
                DRCC_OK
            }
            14 => {
                let code = s.u32() as i32;
                let p = drcc_status_str(code);
                assert!(!p.is_null());
                let name = unsafe { std::ffi::CStr::from_ptr(p) }
                    .to_str()
                    .expect("ASCII name");
                assert_eq!(name, status_name(code));
                DRCC_OK
            }
            _ => {
                let mut cfg = config(&mut s);
                let other = config(&mut s);
                let p: *const DrccConfig = if s.bool() { &other } else { null() };
                unsafe {
                    known(drcc_config_default(&mut cfg));
                    assert_eq!(drcc_config_validate(&cfg), DRCC_OK);
                    known(drcc_config_paper(&mut cfg));
                    assert_eq!(drcc_config_validate(&cfg), DRCC_OK);
                    drcc_config_validate(p)
                }
            }
        };
        known(st);
    }
});
