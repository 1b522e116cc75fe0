//! The C API of `drcc-core`: a DRCC-MPC controller built into storage the caller provides, with
//! no allocator, no panics across the boundary and a status code from every function.
//!
//! Two capacity configurations, each a `drcc_core::Controller<K, N, E, P>`:
//!
//! | init function | `Controller<K, N, E, P>` | storage (bytes, align) |
//! |---|---|---|
//! | `drcc_paper_init` | `<40, 400, 40, 16>` (`drcc_core::PaperController`) | [`DRCC_PAPER_STORAGE_SIZE`], [`DRCC_PAPER_STORAGE_ALIGN`] |
//! | `drcc_small_init` | `<20, 100, 10, 8>` (firmware/scenario's `small`) | [`DRCC_SMALL_STORAGE_SIZE`], [`DRCC_SMALL_STORAGE_ALIGN`] |
//!
//! Every other function works on both (the storage's kind word says which). The storage holds
//! the controller, its pedestrians' predictions, a xoshiro128++ generator (`drcc_seed`), the
//! status and message of the last call, and a magic word and end marker that detect storage
//! that was never initialised, was released or was overwritten. The header `include/drcc.h` is
//! generated from this crate by cbindgen (tests/header.rs checks that it is current);
//! `docs/c-api.md` is the guide.
//!
//! # Panics
//!
//! None reach C. `drcc-core` returns an error value for every invalid input and does not panic;
//! this crate checks every pointer, length and code before calling it and uses no indexing that
//! can fail. Should a panic happen anyway: on hosted targets an `extern "C"` function that
//! unwinds aborts the process (Rust ≥ 1.81), and on bare metal (`target_os = "none"`) this
//! crate's panic handler stops in an endless loop (a static library for an MCU needs one; an
//! application that links the `rlib` with its own handler builds with `--cfg drcc_ffi_no_panic_handler`).
//!
//! # Safety contract (C side)
//!
//! Pointers are checked for NULL and alignment. A non-NULL pointer must point to as many
//! readable (or, for outputs, writable) elements as its length argument says, and a controller
//! pointer to storage initialised by an `*_init` function that only this API writes to. The API
//! is not thread-safe per controller: one call at a time on each (different controllers are
//! independent).
#![no_std]
#![deny(missing_docs)]

#[cfg(not(target_os = "none"))]
extern crate std;

mod config;
#[allow(unsafe_code)]
mod ptr;
mod status;

use core::ffi::{CStr, c_char, c_void};

use drcc_core::dynamics::Pose;
use drcc_core::moments::sample_moments;
use drcc_core::rng::Xoshiro128PlusPlus;
use drcc_core::{
    Controller, ControllerConfig, InputError, Moments, Plan, Predictions, Status, Sym2, Vec2,
};
use rand_core::SeedableRng;

pub use config::*;
pub use status::*;

/// Storage size (bytes) for `drcc_paper_init`: the size of the paper configuration's storage on
/// the 64-bit targets, which is also enough on 32-bit ones (checked at compile time on every
/// target).
pub const DRCC_PAPER_STORAGE_SIZE: usize = 37_688;
/// Storage alignment (bytes) for `drcc_paper_init`.
pub const DRCC_PAPER_STORAGE_ALIGN: usize = 8;
/// Storage size (bytes) for `drcc_small_init` (see `DRCC_PAPER_STORAGE_SIZE`).
pub const DRCC_SMALL_STORAGE_SIZE: usize = 9_792;
/// Storage alignment (bytes) for `drcc_small_init`.
pub const DRCC_SMALL_STORAGE_ALIGN: usize = 8;
/// Most samples per step that `drcc_push_samples` takes (they are copied to the stack, 8 bytes
/// each).
pub const DRCC_MAX_SAMPLES: usize = 128;
/// `DrccPlanSummary::status`: the plan satisfies the risk constraint at every step for every
/// pedestrian.
pub const DRCC_PLAN_FEASIBLE: u32 = 0;
/// `DrccPlanSummary::status`: no candidate was feasible; the plan is the lowest-risk one (the
/// caller decides whether to apply it, stop or slow down).
pub const DRCC_PLAN_NO_FEASIBLE_SAMPLE: u32 = 1;

/// Alignment every storage is checked against (the largest of the configurations').
pub(crate) const STORAGE_ALIGN: usize = 8;
/// First word of an initialised storage ("DRCCMPC1").
pub(crate) const MAGIC: u64 = 0x4452_4343_4D50_4331;
/// Last word of an initialised storage.
pub(crate) const END_MARKER: u64 = !MAGIC;
/// Kind word of a storage whose initialisation failed (only its message is valid).
pub(crate) const KIND_NONE: u32 = 0;
/// Kind word of the paper configuration.
pub(crate) const KIND_PAPER: u32 = 0x5041_5052;
/// Kind word of the small configuration.
pub(crate) const KIND_SMALL: u32 = 0x534D_4C4C;

/// A controller in caller-provided storage (opaque): the pointer an `*_init` function returns
/// through its last argument, which is the storage's address.
pub struct DrccController {
    _opaque: [u8; 0],
}

/// A point or vector in the plane (m, or m/s for inputs).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DrccVec2 {
    /// First coordinate.
    pub x: f32,
    /// Second coordinate.
    pub y: f32,
}

/// A symmetric 2×2 matrix `[[xx, xy], [xy, yy]]` (a covariance, m²).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DrccSym2 {
    /// Entry (1, 1).
    pub xx: f32,
    /// Entries (1, 2) and (2, 1).
    pub xy: f32,
    /// Entry (2, 2).
    pub yy: f32,
}

/// Mean and covariance of one pedestrian's position at one planning step.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DrccMoments {
    /// Mean position `μ` (m).
    pub mean: DrccVec2,
    /// Covariance `Σ` (m²), symmetric positive semi-definite.
    pub cov: DrccSym2,
}

/// The figures of a plan (the core's `Plan` without its arrays: read those with
/// `drcc_plan_inputs` and `drcc_plan_positions`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DrccPlanSummary {
    /// The control to apply now, `u[0]`.
    pub control: DrccVec2,
    /// `DRCC_PLAN_FEASIBLE` or `DRCC_PLAN_NO_FEASIBLE_SAMPLE`.
    pub status: u32,
    /// Cost `J` of the plan.
    pub cost: f32,
    /// Largest constraint value over steps and pedestrians (`≤ 0` iff feasible).
    pub max_risk: f32,
    /// Risk score of the plan (paper eq. 11).
    pub risk_score: f32,
    /// Candidates found feasible when checked, over all iterations.
    pub feasible_candidates: u32,
}

/// The capacities of a controller.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct DrccCapacity {
    /// Horizon `K` (steps): the length of every per-step array.
    pub horizon: usize,
    /// Samples per CEM iteration `N`.
    pub samples: usize,
    /// Elites `E`.
    pub elites: usize,
    /// Pedestrians `P`.
    pub pedestrians: usize,
}

impl From<Vec2> for DrccVec2 {
    fn from(v: Vec2) -> Self {
        Self { x: v.x, y: v.y }
    }
}

impl From<DrccVec2> for Vec2 {
    fn from(v: DrccVec2) -> Self {
        Vec2::new(v.x, v.y)
    }
}

impl From<&DrccMoments> for Moments {
    fn from(m: &DrccMoments) -> Self {
        Moments {
            mean: m.mean.into(),
            cov: Sym2::new(m.cov.xx, m.cov.xy, m.cov.yy),
        }
    }
}

impl<const K: usize> From<&Plan<K>> for DrccPlanSummary {
    fn from(p: &Plan<K>) -> Self {
        Self {
            control: p.control.into(),
            status: match p.status {
                Status::Feasible => DRCC_PLAN_FEASIBLE,
                Status::NoFeasibleSample => DRCC_PLAN_NO_FEASIBLE_SAMPLE,
            },
            cost: p.cost,
            max_risk: p.max_risk,
            risk_score: p.risk_score,
            feasible_candidates: p.feasible_candidates,
        }
    }
}

/// The first part of every storage.
#[repr(C)]
pub(crate) struct Header {
    pub(crate) magic: u64,
    pub(crate) kind: u32,
    pub(crate) status: DrccStatus,
    pub(crate) message: Message,
}

/// Everything a controller's storage holds.
#[repr(C)]
pub(crate) struct Slot<const K: usize, const N: usize, const E: usize, const P: usize> {
    pub(crate) header: Header,
    pub(crate) rng: Xoshiro128PlusPlus,
    pub(crate) controller: Controller<K, N, E, P>,
    pub(crate) predictions: Predictions<P, K>,
    pub(crate) end: u64,
}

/// The paper configuration's storage.
pub(crate) type PaperSlot = Slot<40, 400, 40, 16>;
/// The small configuration's storage.
pub(crate) type SmallSlot = Slot<20, 100, 10, 8>;

const _: () = {
    use core::mem::{align_of, size_of};
    assert!(size_of::<PaperSlot>() <= DRCC_PAPER_STORAGE_SIZE);
    assert!(size_of::<SmallSlot>() <= DRCC_SMALL_STORAGE_SIZE);
    assert!(align_of::<PaperSlot>() <= DRCC_PAPER_STORAGE_ALIGN);
    assert!(align_of::<SmallSlot>() <= DRCC_SMALL_STORAGE_ALIGN);
    assert!(DRCC_PAPER_STORAGE_ALIGN == STORAGE_ALIGN && DRCC_SMALL_STORAGE_ALIGN == STORAGE_ALIGN);
    // The published sizes are exact on 64-bit targets; 32-bit ones need a few words less
    // (their `usize` fields are half as wide).
    #[cfg(target_pointer_width = "64")]
    assert!(
        size_of::<PaperSlot>() == DRCC_PAPER_STORAGE_SIZE
            && size_of::<SmallSlot>() == DRCC_SMALL_STORAGE_SIZE
    );
    #[cfg(not(target_pointer_width = "64"))]
    assert!(
        DRCC_PAPER_STORAGE_SIZE - size_of::<PaperSlot>() <= 64
            && DRCC_SMALL_STORAGE_SIZE - size_of::<SmallSlot>() <= 64
    );
};

/// What every configuration offers (the functions dispatch on the storage's kind word).
pub(crate) trait Api {
    fn header_mut(&mut self) -> &mut Header;
    fn seed(&mut self, seed: u64);
    fn reset(&mut self);
    fn config(&self) -> ControllerConfig;
    fn set_config(&mut self, config: ControllerConfig) -> Result<(), Error>;
    fn capacity(&self) -> DrccCapacity;
    fn clear_pedestrians(&mut self);
    fn pedestrians(&self) -> usize;
    fn push_moments(&mut self, id: u32, steps: &[DrccMoments]) -> Result<(), Error>;
    fn push_samples(&mut self, id: u32, xy: &[f32], n_samples: usize) -> Result<(), Error>;
    fn step(&mut self, robot: Pose, goal: Vec2) -> Result<DrccPlanSummary, Error>;
    fn last_plan(&self) -> Result<DrccPlanSummary, Error>;
    fn plan_inputs(&self, out: &mut [DrccVec2]) -> Result<(), Error>;
    fn plan_positions(&self, out: &mut [DrccVec2]) -> Result<(), Error>;
    fn set_previous_input(&mut self, u: Vec2) -> Result<(), Error>;
}

fn check_len(field: &'static str, given: usize, expected: usize) -> Result<(), Error> {
    if given == expected {
        Ok(())
    } else {
        Err(Error::WrongLength {
            field,
            expected,
            given,
        })
    }
}

fn copy_out(out: &mut [DrccVec2], src: &[Vec2], field: &'static str) -> Result<(), Error> {
    check_len(field, out.len(), src.len())?;
    for (o, v) in out.iter_mut().zip(src) {
        *o = (*v).into();
    }
    Ok(())
}

impl<const K: usize, const N: usize, const E: usize, const P: usize> Api for Slot<K, N, E, P> {
    fn header_mut(&mut self) -> &mut Header {
        &mut self.header
    }

    fn seed(&mut self, seed: u64) {
        self.rng = Xoshiro128PlusPlus::seed_from_u64(seed);
    }

    fn reset(&mut self) {
        self.controller.reset();
    }

    fn config(&self) -> ControllerConfig {
        *self.controller.config()
    }

    fn set_config(&mut self, config: ControllerConfig) -> Result<(), Error> {
        self.controller = Controller::new(config)?;
        Ok(())
    }

    fn capacity(&self) -> DrccCapacity {
        DrccCapacity {
            horizon: K,
            samples: N,
            elites: E,
            pedestrians: P,
        }
    }

    fn clear_pedestrians(&mut self) {
        self.predictions.clear();
    }

    fn pedestrians(&self) -> usize {
        self.predictions.len()
    }

    fn push_moments(&mut self, id: u32, steps: &[DrccMoments]) -> Result<(), Error> {
        check_len("n_steps", steps.len(), K)?;
        let mut moments = [Moments::default(); K];
        for (m, s) in moments.iter_mut().zip(steps) {
            *m = s.into();
        }
        Ok(self.predictions.push(id, &moments)?)
    }

    fn push_samples(&mut self, id: u32, xy: &[f32], n_samples: usize) -> Result<(), Error> {
        if self.predictions.len() >= P {
            return Err(InputError::CapacityExceeded {
                field: "pedestrians",
                capacity: P,
            }
            .into());
        }
        if n_samples > DRCC_MAX_SAMPLES {
            return Err(InputError::CapacityExceeded {
                field: "forecast samples",
                capacity: DRCC_MAX_SAMPLES,
            }
            .into());
        }
        let mut moments = [Moments::default(); K];
        let mut buf = [Vec2::ZERO; DRCC_MAX_SAMPLES];
        let samples = buf.get_mut(..n_samples).unwrap_or(&mut []);
        let per_step = 2 * n_samples;
        for (k, m) in moments.iter_mut().enumerate() {
            let step = xy.get(k * per_step..(k + 1) * per_step).unwrap_or(&[]);
            for (s, p) in samples.iter_mut().zip(step.chunks_exact(2)) {
                if let [x, y] = *p {
                    *s = Vec2::new(x, y);
                }
            }
            *m = sample_moments(samples)?;
        }
        Ok(self.predictions.push(id, &moments)?)
    }

    fn step(&mut self, robot: Pose, goal: Vec2) -> Result<DrccPlanSummary, Error> {
        let plan = self
            .controller
            .step(robot, goal, &self.predictions, &mut self.rng)?;
        Ok(plan.into())
    }

    fn last_plan(&self) -> Result<DrccPlanSummary, Error> {
        self.controller
            .last_plan()
            .map(DrccPlanSummary::from)
            .ok_or(Error::NoPlan)
    }

    fn plan_inputs(&self, out: &mut [DrccVec2]) -> Result<(), Error> {
        let plan = self.controller.last_plan().ok_or(Error::NoPlan)?;
        copy_out(out, &plan.inputs, "len")
    }

    fn plan_positions(&self, out: &mut [DrccVec2]) -> Result<(), Error> {
        let plan = self.controller.last_plan().ok_or(Error::NoPlan)?;
        copy_out(out, &plan.positions, "len")
    }

    fn set_previous_input(&mut self, u: Vec2) -> Result<(), Error> {
        Ok(self.controller.set_previous_input(u)?)
    }
}

/// Runs `f` on the controller behind `ctrl` and records its status and message there.
///
/// # Safety
/// The C-side contract of the crate docs for `ctrl`.
#[allow(unsafe_code)]
unsafe fn with(
    ctrl: *mut DrccController,
    f: impl FnOnce(&mut dyn Api) -> Result<(), Error>,
) -> DrccStatus {
    // SAFETY: forwarded contract.
    match unsafe { ptr::controller(ctrl) } {
        Err(e) => e.status(),
        Ok(api) => {
            let result = f(&mut *api);
            let header = api.header_mut();
            match result {
                Ok(()) => {
                    header.status = DRCC_OK;
                    header.message = Message::EMPTY;
                    DRCC_OK
                }
                Err(e) => {
                    header.status = e.status();
                    header.message = Message::of(&e);
                    header.status
                }
            }
        }
    }
}

fn status_of(r: Result<(), Error>) -> DrccStatus {
    match r {
        Ok(()) => DRCC_OK,
        Err(e) => e.status(),
    }
}

/// The static name of a status code (`"DRCC_OK"`, `"DRCC_ERR_NULL_POINTER"`, ...;
/// `"DRCC_UNKNOWN_STATUS"` for any other value). Never NULL; the string is static.
#[allow(unsafe_code)]
#[unsafe(no_mangle)]
pub extern "C" fn drcc_status_str(status: DrccStatus) -> *const c_char {
    name(status).as_ptr()
}

/// Writes the core's default configuration (`ControllerConfig::default()`: the smooth
/// controller, acceleration limit 2 m/s², CEM mean applied, correlated noise) to `out`.
///
/// # Safety
/// `out` NULL or pointing to a writable `DrccConfig`.
#[allow(unsafe_code)]
#[unsafe(no_mangle)]
pub unsafe extern "C" fn drcc_config_default(out: *mut DrccConfig) -> DrccStatus {
    // SAFETY: the caller's contract for `out`.
    status_of(
        unsafe { ptr::reference_mut(out, "out") }
            .map(|o| *o = DrccConfig::from_core(&ControllerConfig::default())),
    )
}

/// Writes the paper's configuration (`ControllerConfig::PAPER`: no acceleration limit, best
/// sample applied, white noise) to `out`.
///
/// # Safety
/// `out` NULL or pointing to a writable `DrccConfig`.
#[allow(unsafe_code)]
#[unsafe(no_mangle)]
pub unsafe extern "C" fn drcc_config_paper(out: *mut DrccConfig) -> DrccStatus {
    // SAFETY: the caller's contract for `out`.
    status_of(
        unsafe { ptr::reference_mut(out, "out") }
            .map(|o| *o = DrccConfig::from_core(&ControllerConfig::PAPER)),
    )
}

/// Validates `config` as the core would (`DRCC_OK` or `DRCC_ERR_INVALID_CONFIG`, ...) without a
/// controller. Its message is not kept anywhere: use an `*_init` function to read it.
///
/// # Safety
/// `config` NULL or pointing to a readable `DrccConfig`.
#[allow(unsafe_code)]
#[unsafe(no_mangle)]
pub unsafe extern "C" fn drcc_config_validate(config: *const DrccConfig) -> DrccStatus {
    // SAFETY: the caller's contract for `config`.
    let c = unsafe { ptr::reference(config, "config") };
    status_of(c.and_then(|c| c.to_core().map(drop).map_err(Error::from)))
}

/// `config` (NULL: the default) converted and validated.
///
/// # Safety
/// `config` NULL or pointing to a readable `DrccConfig`.
#[allow(unsafe_code)]
unsafe fn config_or_default(config: *const DrccConfig) -> Result<ControllerConfig, Error> {
    if config.is_null() {
        return Ok(ControllerConfig::default());
    }
    // SAFETY: the caller's contract for `config`.
    let c = unsafe { ptr::reference(config, "config") }?;
    Ok(c.to_core()?)
}

/// Builds a paper-configuration controller (`Controller<40, 400, 40, 16>`) in `storage` of
/// `size` bytes (at least `DRCC_PAPER_STORAGE_SIZE`, aligned to `DRCC_PAPER_STORAGE_ALIGN`)
/// with `config` (NULL: `drcc_config_default`'s), and writes the controller's handle (the
/// storage's address) to `*out`. The generator is seeded with 0 (see `drcc_seed`); no
/// pedestrians are held.
///
/// Errors: `DRCC_ERR_NULL_POINTER` (`storage`, `out`), `DRCC_ERR_MISALIGNED`,
/// `DRCC_ERR_STORAGE_TOO_SMALL` (nothing written), `DRCC_ERR_INVALID_CONFIG` (the storage then
/// holds only the message, readable with `drcc_last_error_message`; every other function
/// reports `DRCC_ERR_NOT_INITIALIZED`). Initialising storage again replaces its controller.
///
/// # Safety
/// `storage` NULL or pointing to `size` writable bytes; `config` NULL or pointing to a readable
/// `DrccConfig`; `out` NULL or pointing to a writable pointer.
#[allow(unsafe_code)]
#[unsafe(no_mangle)]
pub unsafe extern "C" fn drcc_paper_init(
    storage: *mut c_void,
    size: usize,
    config: *const DrccConfig,
    out: *mut *mut DrccController,
) -> DrccStatus {
    // SAFETY: the caller's contract for each pointer.
    unsafe {
        init::<40, 400, 40, 16>(
            storage,
            size,
            DRCC_PAPER_STORAGE_SIZE,
            KIND_PAPER,
            config,
            out,
        )
    }
}

/// Builds a small-configuration controller (`Controller<20, 100, 10, 8>`) in `storage` of at
/// least `DRCC_SMALL_STORAGE_SIZE` bytes aligned to `DRCC_SMALL_STORAGE_ALIGN`; otherwise as
/// `drcc_paper_init`.
///
/// # Safety
/// As `drcc_paper_init`.
#[allow(unsafe_code)]
#[unsafe(no_mangle)]
pub unsafe extern "C" fn drcc_small_init(
    storage: *mut c_void,
    size: usize,
    config: *const DrccConfig,
    out: *mut *mut DrccController,
) -> DrccStatus {
    // SAFETY: the caller's contract for each pointer.
    unsafe {
        init::<20, 100, 10, 8>(
            storage,
            size,
            DRCC_SMALL_STORAGE_SIZE,
            KIND_SMALL,
            config,
            out,
        )
    }
}

/// Both init functions.
///
/// # Safety
/// As `drcc_paper_init`.
#[allow(unsafe_code)]
unsafe fn init<const K: usize, const N: usize, const E: usize, const P: usize>(
    storage: *mut c_void,
    size: usize,
    needed: usize,
    kind: u32,
    config: *const DrccConfig,
    out: *mut *mut DrccController,
) -> DrccStatus {
    // SAFETY: the caller's contract for `out`.
    let out = match unsafe { ptr::reference_mut(out, "out") } {
        Ok(o) => o,
        Err(e) => return e.status(),
    };
    // SAFETY: the caller's contract for `config`.
    let config = unsafe { config_or_default(config) };
    // SAFETY: the caller's contract for `storage`.
    match unsafe { ptr::init::<K, N, E, P>(storage, size, needed, kind, config) } {
        Ok(slot) => {
            *out = (slot as *mut Slot<K, N, E, P>).cast();
            DRCC_OK
        }
        Err(e) => e.status(),
    }
}

/// Marks the storage as no longer holding a controller (clears its magic word): every later
/// call on it reports `DRCC_ERR_NOT_INITIALIZED` until it is initialised again. The storage is
/// the caller's; nothing is freed.
///
/// # Safety
/// `ctrl` NULL or a handle from an `*_init` function.
#[allow(unsafe_code)]
#[unsafe(no_mangle)]
pub unsafe extern "C" fn drcc_release(ctrl: *mut DrccController) -> DrccStatus {
    // SAFETY: the caller's contract for `ctrl`.
    status_of(unsafe { ptr::release(ctrl) })
}

/// Replaces the configuration: validates `config` (NULL is an error here) and builds a fresh
/// controller with it, which forgets the last plan (as `drcc_reset`). Pedestrians and the
/// generator are kept. On error the controller is unchanged.
///
/// # Safety
/// `ctrl` NULL or a handle from an `*_init` function; `config` NULL or pointing to a readable
/// `DrccConfig`.
#[allow(unsafe_code)]
#[unsafe(no_mangle)]
pub unsafe extern "C" fn drcc_set_config(
    ctrl: *mut DrccController,
    config: *const DrccConfig,
) -> DrccStatus {
    // SAFETY: the caller's contract for `ctrl` and `config`.
    unsafe {
        with(ctrl, |c| {
            let config = ptr::reference(config, "config")?.to_core()?;
            c.set_config(config)
        })
    }
}

/// Writes the controller's configuration to `out`.
///
/// # Safety
/// `ctrl` NULL or a handle from an `*_init` function; `out` NULL or pointing to a writable
/// `DrccConfig`.
#[allow(unsafe_code)]
#[unsafe(no_mangle)]
pub unsafe extern "C" fn drcc_get_config(
    ctrl: *mut DrccController,
    out: *mut DrccConfig,
) -> DrccStatus {
    // SAFETY: the caller's contract for `ctrl` and `out`.
    unsafe {
        with(ctrl, |c| {
            *ptr::reference_mut(out, "out")? = DrccConfig::from_core(&c.config());
            Ok(())
        })
    }
}

/// Writes the controller's capacities (horizon, samples, elites, pedestrians) to `out`.
///
/// # Safety
/// `ctrl` NULL or a handle from an `*_init` function; `out` NULL or pointing to a writable
/// `DrccCapacity`.
#[allow(unsafe_code)]
#[unsafe(no_mangle)]
pub unsafe extern "C" fn drcc_capacity(
    ctrl: *mut DrccController,
    out: *mut DrccCapacity,
) -> DrccStatus {
    // SAFETY: the caller's contract for `ctrl` and `out`.
    unsafe {
        with(ctrl, |c| {
            *ptr::reference_mut(out, "out")? = c.capacity();
            Ok(())
        })
    }
}

/// The horizon `K` of the controller (the length of every per-step array), or 0 if `ctrl` is
/// not an initialised controller.
///
/// # Safety
/// `ctrl` NULL or a handle from an `*_init` function.
#[allow(unsafe_code)]
#[unsafe(no_mangle)]
pub unsafe extern "C" fn drcc_horizon(ctrl: *mut DrccController) -> usize {
    // SAFETY: the caller's contract for `ctrl`.
    match unsafe { ptr::controller(ctrl) } {
        Ok(c) => c.capacity().horizon,
        Err(_) => 0,
    }
}

/// Seeds the controller's xoshiro128++ generator
/// (`drcc_core::rng::Xoshiro128PlusPlus::seed_from_u64(seed)`: its state is the first two
/// outputs of SplitMix64 seeded with `seed`), from which every step draws its randomness.
///
/// # Safety
/// `ctrl` NULL or a handle from an `*_init` function.
#[allow(unsafe_code)]
#[unsafe(no_mangle)]
pub unsafe extern "C" fn drcc_seed(ctrl: *mut DrccController, seed: u64) -> DrccStatus {
    // SAFETY: the caller's contract for `ctrl`.
    unsafe {
        with(ctrl, |c| {
            c.seed(seed);
            Ok(())
        })
    }
}

/// Forgets the last plan, so the next step starts from zero with the robot at rest (a new
/// episode; `Controller::reset`).
///
/// # Safety
/// `ctrl` NULL or a handle from an `*_init` function.
#[allow(unsafe_code)]
#[unsafe(no_mangle)]
pub unsafe extern "C" fn drcc_reset(ctrl: *mut DrccController) -> DrccStatus {
    // SAFETY: the caller's contract for `ctrl`.
    unsafe {
        with(ctrl, |c| {
            c.reset();
            Ok(())
        })
    }
}

/// Tells the controller the input actually applied last (e.g. after an emergency stop), so the
/// next step's acceleration limit counts from it (`Controller::set_previous_input`; projected
/// onto the input bound).
///
/// # Safety
/// `ctrl` NULL or a handle from an `*_init` function.
#[allow(unsafe_code)]
#[unsafe(no_mangle)]
pub unsafe extern "C" fn drcc_set_previous_input(
    ctrl: *mut DrccController,
    u: DrccVec2,
) -> DrccStatus {
    // SAFETY: the caller's contract for `ctrl`.
    unsafe { with(ctrl, |c| c.set_previous_input(u.into())) }
}

/// Removes every pedestrian.
///
/// # Safety
/// `ctrl` NULL or a handle from an `*_init` function.
#[allow(unsafe_code)]
#[unsafe(no_mangle)]
pub unsafe extern "C" fn drcc_clear_pedestrians(ctrl: *mut DrccController) -> DrccStatus {
    // SAFETY: the caller's contract for `ctrl`.
    unsafe {
        with(ctrl, |c| {
            c.clear_pedestrians();
            Ok(())
        })
    }
}

/// The number of pedestrians held, or 0 if `ctrl` is not an initialised controller.
///
/// # Safety
/// `ctrl` NULL or a handle from an `*_init` function.
#[allow(unsafe_code)]
#[unsafe(no_mangle)]
pub unsafe extern "C" fn drcc_pedestrian_count(ctrl: *mut DrccController) -> usize {
    // SAFETY: the caller's contract for `ctrl`.
    match unsafe { ptr::controller(ctrl) } {
        Ok(c) => c.pedestrians(),
        Err(_) => 0,
    }
}

/// Adds pedestrian `id` with its moments on the controller's grid: `steps[k]` is its mean and
/// covariance at `(k+1)·Δt` from now, `n_steps` must be the horizon. Each entry is checked
/// (finite, magnitude ≤ 1e6, covariance PSD); on error nothing is added.
///
/// Errors: `DRCC_ERR_NULL_POINTER` (`steps`), `DRCC_ERR_WRONG_LENGTH` (`n_steps`),
/// `DRCC_ERR_CAPACITY_EXCEEDED` (pedestrians), `DRCC_ERR_NON_FINITE_FORECAST`,
/// `DRCC_ERR_OUT_OF_RANGE`, `DRCC_ERR_NOT_POSITIVE_SEMIDEFINITE` (the core's
/// `Predictions::push`).
///
/// # Safety
/// `ctrl` NULL or a handle from an `*_init` function; `steps` NULL or pointing to `n_steps`
/// readable `DrccMoments`.
#[allow(unsafe_code)]
#[unsafe(no_mangle)]
pub unsafe extern "C" fn drcc_push_moments(
    ctrl: *mut DrccController,
    id: u32,
    steps: *const DrccMoments,
    n_steps: usize,
) -> DrccStatus {
    // SAFETY: the caller's contract for `ctrl` and `steps`.
    unsafe {
        with(ctrl, |c| {
            let steps = ptr::slice(steps, n_steps, "steps")?;
            c.push_moments(id, steps)
        })
    }
}

/// Adds pedestrian `id` from position samples on the controller's grid: `xy` holds
/// `n_steps × n_samples × 2` floats, laid out `[step][sample][x, y]`, `n_steps` the horizon.
/// Each step's moments are the core's `sample_moments` (mean and unbiased covariance, in f64),
/// then checked as in `drcc_push_moments`.
///
/// Errors: as `drcc_push_moments`, plus `DRCC_ERR_TOO_FEW_SAMPLES` (`n_samples < 2`),
/// `DRCC_ERR_NON_FINITE` / `DRCC_ERR_OUT_OF_RANGE` (field `forecast.samples`) and
/// `DRCC_ERR_CAPACITY_EXCEEDED` for more than `DRCC_MAX_SAMPLES` samples.
///
/// # Safety
/// `ctrl` NULL or a handle from an `*_init` function; `xy` NULL or pointing to
/// `n_steps·n_samples·2` readable floats.
#[allow(unsafe_code)]
#[unsafe(no_mangle)]
pub unsafe extern "C" fn drcc_push_samples(
    ctrl: *mut DrccController,
    id: u32,
    xy: *const f32,
    n_samples: usize,
    n_steps: usize,
) -> DrccStatus {
    // SAFETY: the caller's contract for `ctrl` and `xy`.
    unsafe {
        with(ctrl, |c| {
            check_len("n_steps", n_steps, c.capacity().horizon)?;
            let len = n_steps
                .checked_mul(n_samples)
                .and_then(|n| n.checked_mul(2))
                .ok_or(Error::WrongLength {
                    field: "n_samples",
                    expected: DRCC_MAX_SAMPLES,
                    given: n_samples,
                })?;
            let xy = ptr::slice(xy, len, "xy")?;
            c.push_samples(id, xy, n_samples)
        })
    }
}

/// One control step from the robot at `robot` with heading `heading` (rad; only a
/// differential-drive plant reads it) towards `goal`, against the pedestrians held, drawing
/// from the controller's generator. Writes the plan's figures to `*out` (`out` may be NULL);
/// read the arrays with `drcc_plan_inputs` / `drcc_plan_positions`. Allocation-free; the work
/// is bounded by the capacities.
///
/// Errors: `DRCC_ERR_NON_FINITE` / `DRCC_ERR_OUT_OF_RANGE` for `robot`, `robot.heading`,
/// `goal` (the core's `Controller::step`).
///
/// # Safety
/// `ctrl` NULL or a handle from an `*_init` function; `out` NULL or pointing to a writable
/// `DrccPlanSummary`.
#[allow(unsafe_code)]
#[unsafe(no_mangle)]
pub unsafe extern "C" fn drcc_step(
    ctrl: *mut DrccController,
    robot: DrccVec2,
    heading: f32,
    goal: DrccVec2,
    out: *mut DrccPlanSummary,
) -> DrccStatus {
    // SAFETY: the caller's contract for `ctrl` and `out`.
    unsafe {
        with(ctrl, |c| {
            let out = if out.is_null() {
                None
            } else {
                Some(ptr::reference_mut(out, "out")?)
            };
            let pose = Pose {
                position: robot.into(),
                heading,
            };
            let plan = c.step(pose, goal.into())?;
            if let Some(o) = out {
                *o = plan;
            }
            Ok(())
        })
    }
}

/// Writes the last plan's figures to `*out`. Errors: `DRCC_ERR_NO_PLAN` before the first
/// successful step (or after `drcc_reset` / `drcc_set_config`).
///
/// # Safety
/// `ctrl` NULL or a handle from an `*_init` function; `out` NULL or pointing to a writable
/// `DrccPlanSummary`.
#[allow(unsafe_code)]
#[unsafe(no_mangle)]
pub unsafe extern "C" fn drcc_last_plan(
    ctrl: *mut DrccController,
    out: *mut DrccPlanSummary,
) -> DrccStatus {
    // SAFETY: the caller's contract for `ctrl` and `out`.
    unsafe {
        with(ctrl, |c| {
            let out = ptr::reference_mut(out, "out")?;
            *out = c.last_plan()?;
            Ok(())
        })
    }
}

/// Writes the last plan's inputs `u[0..K]` to `out`; `len` must be the horizon.
///
/// # Safety
/// `ctrl` NULL or a handle from an `*_init` function; `out` NULL or pointing to `len` writable
/// `DrccVec2`.
#[allow(unsafe_code)]
#[unsafe(no_mangle)]
pub unsafe extern "C" fn drcc_plan_inputs(
    ctrl: *mut DrccController,
    out: *mut DrccVec2,
    len: usize,
) -> DrccStatus {
    // SAFETY: the caller's contract for `ctrl` and `out`.
    unsafe { with(ctrl, |c| c.plan_inputs(ptr::slice_mut(out, len, "out")?)) }
}

/// Writes the last plan's positions `p[1..=K]` to `out`; `len` must be the horizon.
///
/// # Safety
/// `ctrl` NULL or a handle from an `*_init` function; `out` NULL or pointing to `len` writable
/// `DrccVec2`.
#[allow(unsafe_code)]
#[unsafe(no_mangle)]
pub unsafe extern "C" fn drcc_plan_positions(
    ctrl: *mut DrccController,
    out: *mut DrccVec2,
    len: usize,
) -> DrccStatus {
    // SAFETY: the caller's contract for `ctrl` and `out`.
    unsafe { with(ctrl, |c| c.plan_positions(ptr::slice_mut(out, len, "out")?)) }
}

/// The status of the most recent call on `ctrl` (of the failed `*_init` call, for storage whose
/// configuration was rejected). For a NULL, misaligned or uninitialised `ctrl`: that error's
/// code.
///
/// # Safety
/// `ctrl` NULL or a handle from an `*_init` function.
#[allow(unsafe_code)]
#[unsafe(no_mangle)]
pub unsafe extern "C" fn drcc_last_status(ctrl: *mut DrccController) -> DrccStatus {
    // SAFETY: the caller's contract for `ctrl`.
    match unsafe { ptr::header(ctrl) } {
        Ok(h) => h.status,
        Err(e) => e.status(),
    }
}

/// Writes the message of the most recent call on `ctrl` (empty after a success) to `buf` as a
/// NUL-terminated string of at most `len − 1` bytes, and returns the message's length (without
/// the NUL; a result `≥ len` means it was cut). `buf` may be NULL (with any `len`) to ask for
/// the length. The messages of the core's errors are its `InputError` texts, naming the field,
/// e.g. `config.risk.epsilon: out of range`. For a NULL, misaligned or uninitialised `ctrl` the
/// message says so.
///
/// # Safety
/// `ctrl` NULL or a handle from an `*_init` function; `buf` NULL or pointing to `len` writable
/// bytes.
#[allow(unsafe_code)]
#[unsafe(no_mangle)]
pub unsafe extern "C" fn drcc_last_error_message(
    ctrl: *mut DrccController,
    buf: *mut c_char,
    len: usize,
) -> usize {
    // SAFETY: the caller's contract for `buf`; bytes have no alignment.
    let buf = unsafe { ptr::slice_mut(buf.cast::<u8>(), len, "buf") }.ok();
    // SAFETY: the caller's contract for `ctrl`.
    match unsafe { ptr::header(ctrl) } {
        Ok(h) => copy_c_string(h.message.as_bytes(), buf),
        Err(e) => copy_c_string(Message::of(&e).as_bytes(), buf),
    }
}

/// The static name of a status code as a Rust string (what `drcc_status_str` returns).
pub fn status_name(status: DrccStatus) -> &'static str {
    let s: &CStr = name(status);
    s.to_str().unwrap_or("DRCC_UNKNOWN_STATUS")
}

#[cfg(all(target_os = "none", not(test), not(drcc_ffi_no_panic_handler)))]
#[panic_handler]
fn panic(_: &core::panic::PanicInfo<'_>) -> ! {
    // drcc-core and this crate return errors for every input and do not panic; if one did, stop
    // here rather than return into C with a broken state.
    loop {
        core::hint::spin_loop();
    }
}
