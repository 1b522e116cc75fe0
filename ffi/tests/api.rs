//! The C API, called from Rust through its `extern "C"` functions.
//!
//! - A step through the API gives the same plan bits as the same step through drcc-core
//!   directly (paper and small, several seeds and pedestrian sets, moments and samples, warm
//!   starts over several steps).
//! - Every error path returns its status, and for the core's errors the message is the core's
//!   own `InputError` text for the same input (the core's validation called directly is the
//!   oracle).
//! - A malformed-input sweep (NaN, ±∞, huge values, NULL, wrong lengths, short and misaligned
//!   storage, garbage storage) returns codes and never crashes.
#![allow(unsafe_code)]

use std::ffi::CStr;
use std::ptr::{null, null_mut};

use drcc_core::dynamics::Pose;
use drcc_core::moments::sample_moments;
use drcc_core::rng::{SplitMix64, Xoshiro128PlusPlus};
use drcc_core::{Controller, ControllerConfig, InputError, Moments, Predictions, Sym2, Vec2};
use drcc_ffi::*;
use rand_core::SeedableRng;

/// 8-aligned storage for either configuration.
#[repr(C, align(8))]
struct Storage([u8; DRCC_PAPER_STORAGE_SIZE + 16]);

fn storage() -> Box<Storage> {
    Box::new(Storage([0; DRCC_PAPER_STORAGE_SIZE + 16]))
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Kind {
    Paper,
    Small,
}

const KINDS: [Kind; 2] = [Kind::Paper, Kind::Small];

fn init_raw(
    kind: Kind,
    s: *mut u8,
    size: usize,
    cfg: *const DrccConfig,
    out: *mut *mut DrccController,
) -> DrccStatus {
    // SAFETY: tests pass storage of at least `size` bytes (or NULL).
    unsafe {
        match kind {
            Kind::Paper => drcc_paper_init(s.cast(), size, cfg, out),
            Kind::Small => drcc_small_init(s.cast(), size, cfg, out),
        }
    }
}

fn size_of_kind(kind: Kind) -> usize {
    match kind {
        Kind::Paper => DRCC_PAPER_STORAGE_SIZE,
        Kind::Small => DRCC_SMALL_STORAGE_SIZE,
    }
}

fn init(kind: Kind, s: &mut Storage, cfg: Option<&DrccConfig>) -> *mut DrccController {
    let mut ctrl = null_mut();
    let st = init_raw(
        kind,
        s.0.as_mut_ptr(),
        size_of_kind(kind),
        cfg.map_or(null(), |c| c),
        &mut ctrl,
    );
    assert_eq!(st, DRCC_OK, "{}", message(ctrl));
    assert_eq!(ctrl.cast::<u8>(), s.0.as_mut_ptr());
    ctrl
}

fn message(ctrl: *mut DrccController) -> String {
    // SAFETY: ctrl is a handle or NULL; the buffer is DRCC_MESSAGE_CAPACITY + 1 bytes.
    unsafe {
        let n = drcc_last_error_message(ctrl, null_mut(), 0);
        let mut buf = vec![0 as std::ffi::c_char; DRCC_MESSAGE_CAPACITY + 1];
        assert_eq!(
            drcc_last_error_message(ctrl, buf.as_mut_ptr(), buf.len()),
            n
        );
        let s = CStr::from_ptr(buf.as_ptr()).to_str().unwrap().to_owned();
        assert_eq!(s.len(), n);
        s
    }
}

fn v(x: f32, y: f32) -> DrccVec2 {
    DrccVec2 { x, y }
}

/// The firmware scenario's crowd, shifted and scaled per `set`.
fn crowd(set: u32) -> Vec<(Vec2, Vec2)> {
    let base = [
        (Vec2::new(0.0, 0.05), Vec2::new(0.0, 0.0)),
        (Vec2::new(2.0, 2.0), Vec2::new(0.0, -0.8)),
        (Vec2::new(-1.0, -2.5), Vec2::new(0.3, 1.0)),
    ];
    match set {
        0 => base.to_vec(),
        1 => vec![],
        2 => base[..1].to_vec(),
        _ => (0..5)
            .map(|i| {
                let f = i as f32;
                (
                    Vec2::new(-2.0 + 1.1 * f, 1.5 - 0.7 * f),
                    Vec2::new(0.2 * f - 0.4, 0.3),
                )
            })
            .collect(),
    }
}

fn moments<const K: usize>(p: Vec2, vel: Vec2) -> [Moments; K] {
    let mut steps = [Moments::default(); K];
    for (k, m) in steps.iter_mut().enumerate() {
        let tau = (k + 1) as f32 * 0.1;
        *m = Moments {
            mean: p + vel * tau,
            cov: Sym2::isotropic(0.02 * tau),
        };
    }
    steps
}

fn to_c(m: &Moments) -> DrccMoments {
    DrccMoments {
        mean: v(m.mean.x, m.mean.y),
        cov: DrccSym2 {
            xx: m.cov.xx,
            xy: m.cov.xy,
            yy: m.cov.yy,
        },
    }
}

/// `[step][sample][2]` samples around each step's mean.
fn samples(p: Vec2, vel: Vec2, k_steps: usize, m: usize, seed: u64) -> Vec<f32> {
    let mut rng = SplitMix64::new(seed);
    let mut out = Vec::new();
    for k in 0..k_steps {
        let tau = (k + 1) as f32 * 0.1;
        for _ in 0..m {
            let dx = (rand_core::Rng::next_u32(&mut rng) as f32 / u32::MAX as f32 - 0.5) * tau;
            let dy = (rand_core::Rng::next_u32(&mut rng) as f32 / u32::MAX as f32 - 0.5) * tau;
            out.push(p.x + vel.x * tau + dx);
            out.push(p.y + vel.y * tau + dy);
        }
    }
    out
}

fn plan_bits(inputs: &[Vec2], positions: &[Vec2], s: &[f32]) -> Vec<u32> {
    inputs
        .iter()
        .chain(positions)
        .flat_map(|p| [p.x, p.y])
        .chain(s.iter().copied())
        .map(f32::to_bits)
        .collect()
}

/// Runs `steps` steps through the core and through the API and compares every bit.
fn compare<const K: usize, const N: usize, const E: usize, const P: usize>(
    kind: Kind,
    config: ControllerConfig,
    seed: u64,
    set: u32,
    use_samples: bool,
    steps: usize,
) {
    let mut core = Controller::<K, N, E, P>::new(config).unwrap();
    let mut preds = Predictions::<P, K>::new();
    let mut s = storage();
    let cfg = DrccConfig::from_core(&config);
    let ctrl = init(kind, &mut s, Some(&cfg));
    // SAFETY: ctrl is a valid handle; every array has the length passed.
    unsafe {
        assert_eq!(drcc_seed(ctrl, seed), DRCC_OK);
        for (i, (p, vel)) in crowd(set).into_iter().enumerate() {
            let id = 100 + i as u32;
            if use_samples {
                let m = 12 + i;
                let xy = samples(p, vel, K, m, seed ^ i as u64);
                let mut steps = [Moments::default(); K];
                for (k, st) in steps.iter_mut().enumerate() {
                    let pts: Vec<Vec2> = xy[k * 2 * m..(k + 1) * 2 * m]
                        .chunks(2)
                        .map(|c| Vec2::new(c[0], c[1]))
                        .collect();
                    *st = sample_moments(&pts).unwrap();
                }
                preds.push(id, &steps).unwrap();
                assert_eq!(
                    drcc_push_samples(ctrl, id, xy.as_ptr(), m, K),
                    DRCC_OK,
                    "{}",
                    message(ctrl)
                );
            } else {
                let steps = moments::<K>(p, vel);
                preds.push(id, &steps).unwrap();
                let c: Vec<DrccMoments> = steps.iter().map(to_c).collect();
                assert_eq!(drcc_push_moments(ctrl, id, c.as_ptr(), K), DRCC_OK);
            }
        }
        assert_eq!(drcc_pedestrian_count(ctrl), preds.len());
        let mut rng = Xoshiro128PlusPlus::seed_from_u64(seed);
        let mut robot = Vec2::new(-4.0, 0.0);
        let goal = Vec2::new(4.0, 0.0);
        for step in 0..steps {
            let plan = *core
                .step(Pose::from(robot), goal, &preds, &mut rng)
                .unwrap();
            let mut sum = DrccPlanSummary::default();
            let st = drcc_step(ctrl, v(robot.x, robot.y), 0.0, v(goal.x, goal.y), &mut sum);
            assert_eq!(st, DRCC_OK, "{}", message(ctrl));
            let mut inputs = vec![DrccVec2::default(); K];
            let mut positions = vec![DrccVec2::default(); K];
            assert_eq!(drcc_plan_inputs(ctrl, inputs.as_mut_ptr(), K), DRCC_OK);
            assert_eq!(
                drcc_plan_positions(ctrl, positions.as_mut_ptr(), K),
                DRCC_OK
            );
            let mut last = DrccPlanSummary::default();
            assert_eq!(drcc_last_plan(ctrl, &mut last), DRCC_OK);
            assert_eq!(last, sum);
            let want = plan_bits(
                &plan.inputs,
                &plan.positions,
                &[
                    plan.control.x,
                    plan.control.y,
                    plan.cost,
                    plan.max_risk,
                    plan.risk_score,
                ],
            );
            let got = plan_bits(
                &inputs
                    .iter()
                    .map(|p| Vec2::new(p.x, p.y))
                    .collect::<Vec<_>>(),
                &positions
                    .iter()
                    .map(|p| Vec2::new(p.x, p.y))
                    .collect::<Vec<_>>(),
                &[
                    sum.control.x,
                    sum.control.y,
                    sum.cost,
                    sum.max_risk,
                    sum.risk_score,
                ],
            );
            assert_eq!(
                got, want,
                "{kind:?} seed {seed} set {set} samples {use_samples} step {step}"
            );
            assert_eq!(sum.feasible_candidates, plan.feasible_candidates);
            assert_eq!(sum.status, plan.status as u32);
            robot = plan.positions[0];
        }
    }
}

#[test]
fn api_plans_are_bit_identical_to_the_core() {
    for config in [ControllerConfig::default(), ControllerConfig::PAPER] {
        for seed in [42, 1, 0xDEAD_BEEF] {
            for set in 0..4 {
                compare::<20, 100, 10, 8>(Kind::Small, config, seed, set, set == 3, 3);
            }
            compare::<40, 400, 40, 16>(Kind::Paper, config, seed, seed as u32 % 4, seed == 1, 2);
        }
    }
    compare::<40, 400, 40, 16>(Kind::Paper, ControllerConfig::default(), 42, 0, false, 1);
    compare::<40, 400, 40, 16>(Kind::Paper, ControllerConfig::default(), 7, 3, true, 1);
}

#[test]
fn config_round_trips_through_the_c_mirror() {
    let dd = ControllerConfig {
        plant: drcc_core::dynamics::Plant::DiffDrive(drcc_core::dynamics::DiffDrive::default()),
        ..ControllerConfig::default()
    };
    for c in [ControllerConfig::default(), ControllerConfig::PAPER, dd] {
        assert_eq!(DrccConfig::from_core(&c).to_core(), Ok(c));
    }
    let mut out = DrccConfig::from_core(&dd);
    // SAFETY: `out` is a valid DrccConfig.
    unsafe {
        assert_eq!(drcc_config_default(&mut out), DRCC_OK);
        assert_eq!(out.to_core(), Ok(ControllerConfig::default()));
        assert_eq!(drcc_config_paper(&mut out), DRCC_OK);
        assert_eq!(out.to_core(), Ok(ControllerConfig::PAPER));
        assert_eq!(drcc_config_validate(&out), DRCC_OK);
        assert_eq!(drcc_config_default(null_mut()), DRCC_ERR_NULL_POINTER);
        assert_eq!(drcc_config_validate(null()), DRCC_ERR_NULL_POINTER);
    }
    // Through a controller: get_config returns what set_config was given.
    let mut s = storage();
    let ctrl = init(Kind::Small, &mut s, None);
    let paper = DrccConfig::from_core(&ControllerConfig::PAPER);
    let mut got = DrccConfig::from_core(&dd);
    // SAFETY: ctrl valid, pointers to live values.
    unsafe {
        assert_eq!(drcc_get_config(ctrl, &mut got), DRCC_OK);
        assert_eq!(got.to_core(), Ok(ControllerConfig::default()));
        assert_eq!(drcc_set_config(ctrl, &paper), DRCC_OK);
        assert_eq!(drcc_get_config(ctrl, &mut got), DRCC_OK);
        assert_eq!(got, paper);
    }
}

/// Each invalid field of the C mirror gives `DRCC_ERR_INVALID_CONFIG` with the core's message.
#[test]
fn invalid_config_fields_are_named_like_the_core() {
    type Edit = fn(&mut DrccConfig);
    let cases: [(Edit, &str); 16] = [
        (|c| c.plant = 7, "plant"),
        (|c| c.input_bound = 2, "plant.bound"),
        (|c| c.has_accel_max = 2, "plant.accel_max"),
        (|c| c.risk_model = 6, "risk.model"),
        (|c| c.risk_allocation = 9, "risk.allocation"),
        (|c| c.cem_warm_start = 3, "cem.warm_start"),
        (|c| c.cem_choice = 3, "cem.choice"),
        (|c| c.dt = f32::NAN, "plant.dt"),
        (|c| c.u_max = -1.0, "plant.bound"),
        (|c| c.accel_max = f32::INFINITY, "plant.accel_max"),
        (|c| c.cost_discount = 0.0, "cost.discount"),
        (|c| c.epsilon = 1.0, "risk.epsilon"),
        (|c| c.collision_radius = f32::NAN, "risk.collision_radius"),
        (|c| c.cem_iterations = 0, "cem.iterations"),
        (|c| c.cem_smoothing = 1.0, "cem.smoothing"),
        (|c| c.cem_std_min = 5.0, "cem.std_min"),
    ];
    for kind in KINDS {
        for (edit, field) in cases {
            let mut c = DrccConfig::from_core(&ControllerConfig::default());
            edit(&mut c);
            let want = InputError::InvalidConfig { field };
            assert_eq!(c.to_core(), Err(want));
            let mut s = storage();
            let mut ctrl = null_mut();
            let st = init_raw(kind, s.0.as_mut_ptr(), size_of_kind(kind), &c, &mut ctrl);
            assert_eq!(st, DRCC_ERR_INVALID_CONFIG);
            assert!(ctrl.is_null());
            let handle = s.0.as_mut_ptr().cast::<DrccController>();
            assert_eq!(message(handle), want.to_string());
            // SAFETY: the storage holds the failed-init header.
            unsafe {
                assert_eq!(drcc_last_status(handle), DRCC_ERR_INVALID_CONFIG);
                assert_eq!(drcc_seed(handle, 1), DRCC_ERR_NOT_INITIALIZED);
                assert_eq!(drcc_horizon(handle), 0);
            }
            // set_config rejects it too and leaves the controller as it was.
            let ctrl = init(kind, &mut s, None);
            // SAFETY: ctrl valid.
            unsafe {
                assert_eq!(drcc_set_config(ctrl, &c), DRCC_ERR_INVALID_CONFIG);
                assert_eq!(message(ctrl), want.to_string());
                let mut got = c;
                assert_eq!(drcc_get_config(ctrl, &mut got), DRCC_OK);
                assert_eq!(got.to_core(), Ok(ControllerConfig::default()));
            }
        }
    }
    // Values the core's ControllerConfig can hold are checked by the core itself: the same error.
    let mut core = ControllerConfig::default();
    core.risk.epsilon = 0.0;
    assert_eq!(
        DrccConfig::from_core(&core).to_core(),
        Err(core.validate().unwrap_err())
    );
}

#[test]
fn storage_errors() {
    for kind in KINDS {
        let mut s = storage();
        let p = s.0.as_mut_ptr();
        let need = size_of_kind(kind);
        let mut ctrl = null_mut();
        assert_eq!(
            init_raw(kind, null_mut(), need, null(), &mut ctrl),
            DRCC_ERR_NULL_POINTER
        );
        assert_eq!(
            init_raw(kind, p, need, null(), null_mut()),
            DRCC_ERR_NULL_POINTER
        );
        // SAFETY: p + 4 is within the storage.
        assert_eq!(
            init_raw(kind, unsafe { p.add(4) }, need, null(), &mut ctrl),
            DRCC_ERR_MISALIGNED
        );
        assert_eq!(
            init_raw(kind, p, need - 1, null(), &mut ctrl),
            DRCC_ERR_STORAGE_TOO_SMALL
        );
        assert_eq!(
            init_raw(kind, p, 0, null(), &mut ctrl),
            DRCC_ERR_STORAGE_TOO_SMALL
        );
        assert!(ctrl.is_null());
        // Nothing was written: the zeroed storage is not a controller.
        assert!(s.0.iter().all(|&b| b == 0));
        let handle = p.cast::<DrccController>();
        assert_eq!(
            message(handle),
            "ctrl: not an initialised controller (bad magic word or end marker)"
        );
        // SAFETY: handles into live storage, or NULL / misaligned ones that are only checked.
        unsafe {
            assert_eq!(drcc_seed(handle, 1), DRCC_ERR_NOT_INITIALIZED);
            assert_eq!(drcc_seed(null_mut(), 1), DRCC_ERR_NULL_POINTER);
            assert_eq!(drcc_seed(p.add(4).cast(), 1), DRCC_ERR_MISALIGNED);
            assert_eq!(drcc_last_status(null_mut()), DRCC_ERR_NULL_POINTER);
            assert_eq!(message(null_mut()), "ctrl: null pointer");
            // Exactly the published size suffices.
            let ctrl = init(kind, &mut s, None);
            assert_eq!(drcc_reset(ctrl), DRCC_OK);
            // A corrupted end marker or kind word, and a released storage, are not controllers.
            let end = match kind {
                Kind::Paper => DRCC_PAPER_STORAGE_SIZE,
                Kind::Small => DRCC_SMALL_STORAGE_SIZE,
            } - 8;
            s.0[end] ^= 1;
            assert_eq!(drcc_reset(ctrl), DRCC_ERR_NOT_INITIALIZED);
            s.0[end] ^= 1;
            assert_eq!(drcc_reset(ctrl), DRCC_OK);
            s.0[8] ^= 1;
            assert_eq!(drcc_reset(ctrl), DRCC_ERR_NOT_INITIALIZED);
            s.0[8] ^= 1;
            assert_eq!(drcc_release(ctrl), DRCC_OK);
            assert_eq!(drcc_reset(ctrl), DRCC_ERR_NOT_INITIALIZED);
            assert_eq!(drcc_release(ctrl), DRCC_ERR_NOT_INITIALIZED);
            assert_eq!(drcc_release(null_mut()), DRCC_ERR_NULL_POINTER);
        }
    }
    // Small storage is not enough for the paper configuration.
    let mut s = storage();
    let mut ctrl = null_mut();
    let st = init_raw(
        Kind::Paper,
        s.0.as_mut_ptr(),
        DRCC_SMALL_STORAGE_SIZE,
        null(),
        &mut ctrl,
    );
    assert_eq!(st, DRCC_ERR_STORAGE_TOO_SMALL);
}

#[test]
fn pointer_and_length_errors_name_the_argument() {
    for kind in KINDS {
        let mut s = storage();
        let ctrl = init(kind, &mut s, None);
        let k = if kind == Kind::Paper { 40 } else { 20 };
        // SAFETY: ctrl valid; NULL pointers and wrong lengths are what is tested.
        unsafe {
            assert_eq!(drcc_horizon(ctrl), k);
            let mut cap = DrccCapacity::default();
            assert_eq!(drcc_capacity(ctrl, &mut cap), DRCC_OK);
            assert_eq!(cap.horizon, k);
            assert_eq!(drcc_capacity(ctrl, null_mut()), DRCC_ERR_NULL_POINTER);
            assert_eq!(message(ctrl), "out: null pointer");
            assert_eq!(drcc_get_config(ctrl, null_mut()), DRCC_ERR_NULL_POINTER);
            assert_eq!(drcc_set_config(ctrl, null()), DRCC_ERR_NULL_POINTER);
            assert_eq!(message(ctrl), "config: null pointer");
            assert_eq!(drcc_push_moments(ctrl, 1, null(), k), DRCC_ERR_NULL_POINTER);
            assert_eq!(message(ctrl), "steps: null pointer");
            let m = vec![to_c(&Moments::default()); k + 1];
            assert_eq!(
                drcc_push_moments(ctrl, 1, m.as_ptr(), k + 1),
                DRCC_ERR_WRONG_LENGTH
            );
            assert_eq!(
                message(ctrl),
                format!("n_steps: length {} given, {k} required", k + 1)
            );
            assert_eq!(
                drcc_push_moments(ctrl, 1, m.as_ptr(), k - 1),
                DRCC_ERR_WRONG_LENGTH
            );
            assert_eq!(
                drcc_push_samples(ctrl, 1, null(), 4, k),
                DRCC_ERR_NULL_POINTER
            );
            assert_eq!(message(ctrl), "xy: null pointer");
            let xy = vec![0.5f32; 2 * 4 * k];
            assert_eq!(
                drcc_push_samples(ctrl, 1, xy.as_ptr(), 4, k + 1),
                DRCC_ERR_WRONG_LENGTH
            );
            assert_eq!(
                drcc_push_samples(ctrl, 1, xy.as_ptr(), usize::MAX, k),
                DRCC_ERR_WRONG_LENGTH
            );
            assert_eq!(
                drcc_push_samples(ctrl, 1, xy.as_ptr().cast::<u8>().add(1).cast(), 4, k),
                DRCC_ERR_MISALIGNED
            );
            assert_eq!(drcc_pedestrian_count(ctrl), 0);
            // No plan yet.
            let mut sum = DrccPlanSummary::default();
            let mut buf = vec![DrccVec2::default(); k + 1];
            assert_eq!(drcc_last_plan(ctrl, &mut sum), DRCC_ERR_NO_PLAN);
            assert_eq!(
                drcc_plan_inputs(ctrl, buf.as_mut_ptr(), k),
                DRCC_ERR_NO_PLAN
            );
            assert_eq!(message(ctrl), "plan: no step has produced a plan yet");
            assert_eq!(
                drcc_step(ctrl, v(0.0, 0.0), 0.0, v(1.0, 0.0), null_mut()),
                DRCC_OK
            );
            assert_eq!(message(ctrl), "");
            assert_eq!(drcc_last_status(ctrl), DRCC_OK);
            assert_eq!(drcc_last_plan(ctrl, null_mut()), DRCC_ERR_NULL_POINTER);
            assert_eq!(drcc_plan_inputs(ctrl, null_mut(), k), DRCC_ERR_NULL_POINTER);
            assert_eq!(
                drcc_plan_positions(ctrl, null_mut(), k),
                DRCC_ERR_NULL_POINTER
            );
            assert_eq!(
                drcc_plan_inputs(ctrl, buf.as_mut_ptr(), k + 1),
                DRCC_ERR_WRONG_LENGTH
            );
            assert_eq!(
                message(ctrl),
                format!("len: length {} given, {k} required", k + 1)
            );
            assert_eq!(
                drcc_plan_positions(ctrl, buf.as_mut_ptr(), k - 1),
                DRCC_ERR_WRONG_LENGTH
            );
            assert_eq!(drcc_plan_inputs(ctrl, buf.as_mut_ptr(), k), DRCC_OK);
            assert_eq!(drcc_reset(ctrl), DRCC_OK);
            assert_eq!(drcc_last_plan(ctrl, &mut sum), DRCC_ERR_NO_PLAN);
            // Message buffers: NULL asks for the length; a short buffer is cut and terminated.
            assert_eq!(drcc_push_moments(ctrl, 1, null(), k), DRCC_ERR_NULL_POINTER);
            let mut small = [0x55 as std::ffi::c_char; 6];
            assert_eq!(
                drcc_last_error_message(ctrl, small.as_mut_ptr(), small.len()),
                "steps: null pointer".len()
            );
            assert_eq!(CStr::from_ptr(small.as_ptr()).to_str().unwrap(), "steps");
            assert_eq!(
                drcc_last_error_message(ctrl, small.as_mut_ptr(), 0),
                "steps: null pointer".len()
            );
            assert_eq!(small[0], b's' as std::ffi::c_char);
        }
    }
}

/// The core's input errors, with the core's own message as the oracle.
#[test]
fn input_errors_carry_the_core_message() {
    fn core_push<const K: usize, const P: usize>(m: &[Moments; K]) -> InputError {
        Predictions::<P, K>::new().push(9, m).unwrap_err()
    }
    for kind in KINDS {
        let k = if kind == Kind::Paper { 40 } else { 20 };
        let mut s = storage();
        let ctrl = init(kind, &mut s, None);
        let good = Moments {
            mean: Vec2::new(1.0, 0.0),
            cov: Sym2::isotropic(0.1),
        };
        let bad_entries = [
            Moments {
                mean: Vec2::new(f32::NAN, 0.0),
                ..good
            },
            Moments {
                mean: Vec2::new(2.0e6, 0.0),
                ..good
            },
            Moments {
                cov: Sym2::new(1.0, 2.0, 1.0),
                ..good
            },
            Moments {
                cov: Sym2::new(-0.1, 0.0, 1.0),
                ..good
            },
            Moments {
                cov: Sym2::new(0.1, f32::INFINITY, 0.1),
                ..good
            },
            Moments {
                cov: Sym2::new(0.1, 0.0, 3.0e6),
                ..good
            },
        ];
        let statuses = [
            DRCC_ERR_NON_FINITE_FORECAST,
            DRCC_ERR_OUT_OF_RANGE,
            DRCC_ERR_NOT_POSITIVE_SEMIDEFINITE,
            DRCC_ERR_NOT_POSITIVE_SEMIDEFINITE,
            DRCC_ERR_NON_FINITE_FORECAST,
            DRCC_ERR_OUT_OF_RANGE,
        ];
        for (bad, status) in bad_entries.iter().zip(statuses) {
            for at in [0, 7, k - 1] {
                let mut steps = vec![good; k];
                steps[at] = *bad;
                let want = if kind == Kind::Paper {
                    core_push::<40, 16>(&steps.clone().try_into().unwrap())
                } else {
                    core_push::<20, 8>(&steps.clone().try_into().unwrap())
                };
                let c: Vec<DrccMoments> = steps.iter().map(to_c).collect();
                // SAFETY: ctrl valid, `c` has k entries.
                let st = unsafe { drcc_push_moments(ctrl, 9, c.as_ptr(), k) };
                assert_eq!(st, status, "{want}");
                assert_eq!(message(ctrl), want.to_string());
                // SAFETY: ctrl valid.
                assert_eq!(unsafe { drcc_pedestrian_count(ctrl) }, 0);
            }
        }
        // Samples: too few, NaN, too many, out of range.
        let cases: [(usize, f32, DrccStatus); 4] = [
            (1, 0.5, DRCC_ERR_TOO_FEW_SAMPLES),
            (0, 0.5, DRCC_ERR_TOO_FEW_SAMPLES),
            (5, f32::NAN, DRCC_ERR_NON_FINITE),
            (5, -1.0e7, DRCC_ERR_OUT_OF_RANGE),
        ];
        for (m, val, status) in cases {
            let mut xy = vec![0.25f32; 2 * m.max(1) * k];
            if let Some(x) = xy.get_mut(3) {
                *x = val;
            }
            let pts: Vec<Vec2> = xy[..2 * m]
                .chunks(2)
                .map(|c| Vec2::new(c[0], c[1]))
                .collect();
            let want = sample_moments(&pts).unwrap_err();
            // SAFETY: ctrl valid, xy has m·k·2 floats.
            let st = unsafe { drcc_push_samples(ctrl, 3, xy.as_ptr(), m, k) };
            assert_eq!(st, status);
            assert_eq!(message(ctrl), want.to_string());
        }
        let many = vec![0.5f32; 2 * (DRCC_MAX_SAMPLES + 1) * k];
        // SAFETY: as above.
        let st = unsafe { drcc_push_samples(ctrl, 3, many.as_ptr(), DRCC_MAX_SAMPLES + 1, k) };
        assert_eq!(st, DRCC_ERR_CAPACITY_EXCEEDED);
        assert_eq!(message(ctrl), "forecast samples: capacity 128 exceeded");
        // Capacity: P pedestrians fit, the next one is the core's CapacityExceeded.
        let p = if kind == Kind::Paper { 16 } else { 8 };
        let c: Vec<DrccMoments> = vec![to_c(&good); k];
        for i in 0..p {
            // SAFETY: as above.
            assert_eq!(
                unsafe { drcc_push_moments(ctrl, i, c.as_ptr(), k) },
                DRCC_OK
            );
        }
        let want = InputError::CapacityExceeded {
            field: "pedestrians",
            capacity: p as usize,
        };
        // SAFETY: as above.
        unsafe {
            assert_eq!(
                drcc_push_moments(ctrl, 99, c.as_ptr(), k),
                DRCC_ERR_CAPACITY_EXCEEDED
            );
            assert_eq!(message(ctrl), want.to_string());
            let xy = vec![0.5f32; 2 * 3 * k];
            assert_eq!(
                drcc_push_samples(ctrl, 99, xy.as_ptr(), 3, k),
                DRCC_ERR_CAPACITY_EXCEEDED
            );
            assert_eq!(message(ctrl), want.to_string());
            assert_eq!(drcc_clear_pedestrians(ctrl), DRCC_OK);
            assert_eq!(drcc_pedestrian_count(ctrl), 0);
        }
        // Step inputs: the core's errors for robot, heading and goal.
        let mut core = Controller::<20, 100, 10, 8>::new(ControllerConfig::default()).unwrap();
        let preds = Predictions::<8, 20>::new();
        let cases = [
            (v(f32::NAN, 0.0), 0.0, v(1.0, 0.0)),
            (v(0.0, 0.0), f32::INFINITY, v(1.0, 0.0)),
            (v(0.0, 0.0), 0.0, v(0.0, -2.0e6)),
            (v(0.0, 3.0e6), 0.0, v(1.0, 0.0)),
        ];
        for (robot, heading, goal) in cases {
            let pose = Pose {
                position: Vec2::new(robot.x, robot.y),
                heading,
            };
            let want = core
                .step(
                    pose,
                    Vec2::new(goal.x, goal.y),
                    &preds,
                    &mut Xoshiro128PlusPlus::seed_from_u64(0),
                )
                .unwrap_err();
            // SAFETY: ctrl valid.
            let st = unsafe { drcc_step(ctrl, robot, heading, goal, null_mut()) };
            assert_ne!(st, DRCC_OK);
            assert_eq!(message(ctrl), want.to_string());
            assert_eq!(status_name(st), status_name(Error::Input(want).status()));
        }
        // SAFETY: ctrl valid.
        unsafe {
            assert_eq!(
                drcc_set_previous_input(ctrl, v(f32::NAN, 0.0)),
                DRCC_ERR_NON_FINITE
            );
            assert_eq!(message(ctrl), "previous_input: non-finite number");
            assert_eq!(drcc_set_previous_input(ctrl, v(0.5, 0.0)), DRCC_OK);
        }
    }
}

#[test]
fn status_names() {
    let all = [
        (DRCC_OK, "DRCC_OK"),
        (DRCC_ERR_NULL_POINTER, "DRCC_ERR_NULL_POINTER"),
        (DRCC_ERR_STORAGE_TOO_SMALL, "DRCC_ERR_STORAGE_TOO_SMALL"),
        (DRCC_ERR_MISALIGNED, "DRCC_ERR_MISALIGNED"),
        (DRCC_ERR_NOT_INITIALIZED, "DRCC_ERR_NOT_INITIALIZED"),
        (DRCC_ERR_WRONG_LENGTH, "DRCC_ERR_WRONG_LENGTH"),
        (DRCC_ERR_NO_PLAN, "DRCC_ERR_NO_PLAN"),
        (DRCC_ERR_NON_FINITE, "DRCC_ERR_NON_FINITE"),
        (DRCC_ERR_OUT_OF_RANGE, "DRCC_ERR_OUT_OF_RANGE"),
        (
            DRCC_ERR_NOT_POSITIVE_SEMIDEFINITE,
            "DRCC_ERR_NOT_POSITIVE_SEMIDEFINITE",
        ),
        (DRCC_ERR_NON_FINITE_FORECAST, "DRCC_ERR_NON_FINITE_FORECAST"),
        (DRCC_ERR_TOO_FEW_SAMPLES, "DRCC_ERR_TOO_FEW_SAMPLES"),
        (DRCC_ERR_CAPACITY_EXCEEDED, "DRCC_ERR_CAPACITY_EXCEEDED"),
        (DRCC_ERR_INVALID_CONFIG, "DRCC_ERR_INVALID_CONFIG"),
        (-1, "DRCC_UNKNOWN_STATUS"),
        (7, "DRCC_UNKNOWN_STATUS"),
        (i32::MAX, "DRCC_UNKNOWN_STATUS"),
    ];
    for (code, name) in all {
        // SAFETY: drcc_status_str returns a static NUL-terminated string.
        let s = unsafe { CStr::from_ptr(drcc_status_str(code)) };
        assert_eq!(s.to_str().unwrap(), name);
        assert_eq!(status_name(code), name);
    }
}

/// Garbage through every entry point: the result is always a known status and nothing crashes.
#[test]
fn malformed_input_sweep() {
    let specials = [
        f32::NAN,
        f32::INFINITY,
        f32::NEG_INFINITY,
        0.0,
        -0.0,
        1.0e-45,
        f32::MAX,
        1.0e6,
        1.000_001e6,
        -1.0,
        0.5,
        2.0,
    ];
    let mut rng = SplitMix64::new(5);
    let mut next = |n: usize| (rand_core::Rng::next_u64(&mut rng) % n as u64) as usize;
    let known = |st: DrccStatus| status_name(st) != "DRCC_UNKNOWN_STATUS";
    for kind in KINDS {
        let mut s = storage();
        let ctrl = init(kind, &mut s, None);
        let k = if kind == Kind::Paper { 40 } else { 20 };
        for _ in 0..400 {
            let f = |i: usize| specials[i % specials.len()];
            // SAFETY: every non-NULL pointer points to at least the length passed.
            let st = unsafe {
                match next(6) {
                    0 => {
                        let mut c = DrccConfig::from_core(&ControllerConfig::default());
                        c.dt = f(next(12));
                        c.epsilon = f(next(12));
                        c.cem_std_min = f(next(12));
                        c.cem_iterations = next(3) as u32;
                        drcc_set_config(ctrl, &c)
                    }
                    1 => {
                        let m: Vec<DrccMoments> = (0..k)
                            .map(|_| DrccMoments {
                                mean: v(f(next(12)), f(next(12))),
                                cov: DrccSym2 {
                                    xx: f(next(12)),
                                    xy: f(next(12)),
                                    yy: f(next(12)),
                                },
                            })
                            .collect();
                        let n = [k, k - 1, 0][next(3)];
                        drcc_push_moments(
                            ctrl,
                            next(100) as u32,
                            if next(8) == 0 { null() } else { m.as_ptr() },
                            n,
                        )
                    }
                    2 => {
                        let m = next(5);
                        let xy: Vec<f32> = (0..2 * m * k).map(|_| f(next(12))).collect();
                        drcc_push_samples(ctrl, 1, if m == 0 { null() } else { xy.as_ptr() }, m, k)
                    }
                    3 => drcc_step(
                        ctrl,
                        v(f(next(12)), f(next(12))),
                        f(next(12)),
                        v(f(next(12)), 0.0),
                        null_mut(),
                    ),
                    4 => {
                        let mut out = vec![DrccVec2::default(); k];
                        drcc_plan_inputs(ctrl, out.as_mut_ptr(), [k, k + 1, 0][next(3)])
                    }
                    _ => drcc_clear_pedestrians(ctrl),
                }
            };
            assert!(known(st), "unknown status {st}");
            assert!(message(ctrl).len() <= DRCC_MESSAGE_CAPACITY);
            // SAFETY: ctrl valid.
            if st == DRCC_OK
                && unsafe { drcc_last_plan(ctrl, &mut DrccPlanSummary::default()) } == DRCC_OK
            {
                let mut sum = DrccPlanSummary::default();
                // SAFETY: ctrl valid.
                unsafe { drcc_last_plan(ctrl, &mut sum) };
                assert!(sum.control.x.is_finite() && sum.control.y.is_finite());
            }
        }
        // Garbage storage: random bytes are never a controller.
        for b in s.0.iter_mut() {
            *b = next(256) as u8;
        }
        // SAFETY: the storage is live; its words are checked.
        unsafe {
            assert_eq!(drcc_seed(ctrl, 1), DRCC_ERR_NOT_INITIALIZED);
            assert_eq!(
                drcc_step(ctrl, v(0.0, 0.0), 0.0, v(1.0, 0.0), null_mut()),
                DRCC_ERR_NOT_INITIALIZED
            );
        }
    }
}
