//! One DRCC-MPC control step (`drcc-scenario`'s crowd; the paper configuration, or the small one
//! with feature `small`) as Cortex-M4F firmware for QEMU's `mps2-an386` board. Prints the report
//! via semihosting and exits with success when the checks pass, failure otherwise (panics and
//! HardFaults exit with failure too, so QEMU never hangs).
//!
//! The controller is placed in a `static` (`cortex_m::singleton!` of a
//! [`drcc_scenario::ControllerSlot`], filled by [`drcc_scenario::init_controller`]), and the
//! predictions live in one too, so both are in `.bss` and the step runs on a small stack (about
//! 2 KB). `Controller::new` still builds its value in a stack temporary of about its own size,
//! which is then copied into the static (the compiler does not construct it in place), so the
//! stack peaks once, at start-up. With feature `on-stack` the controller and predictions are
//! locals of `main` and the controller is returned by value, as before (for comparison).
//!
//! The link uses a RAM (and flash) budget of an MCU class (`board/`, chosen by `build.rs`): the
//! paper configuration 128 KiB RAM / 1 MiB flash (STM32F405 / netduinoplus2 class), the small one
//! 64 KiB / 256 KiB (STM32F401RC class). QEMU's board has more memory, so the firmware checks the
//! budget itself: the stack's low-water mark must stay at least `STACK_MARGIN` bytes above the end
//! of `.bss`, else the run fails.
//!
//! Also reports SysTick ticks for construction and for the step (exact and reproducible only
//! under `qemu -icount shift=0`, where they convert to executed instructions through a
//! calibration loop of known length), per-call instruction costs of a few `libm` functions, and
//! the program's peak stack (painted-stack high-water mark), overall and during the step.
#![no_std]
#![no_main]

use core::borrow::BorrowMut;
use core::fmt::Write;
use core::hint::black_box;
use core::sync::atomic::{AtomicU32, Ordering};

#[cfg(not(feature = "on-stack"))]
use core::mem::MaybeUninit;
use cortex_m as _; // critical-section implementation (single core)
use cortex_m::peripheral::syst::SystClkSource;
use cortex_m::peripheral::{SCB, SYST};
use cortex_m_rt::{ExceptionFrame, entry, exception};
use cortex_m_semihosting::{debug, hio, hprintln};

#[cfg(not(feature = "on-stack"))]
use drcc_scenario::ControllerSlot;
use drcc_scenario::{ScenarioPredictions, fill_predictions, step};

const RELOAD: u32 = 0x00FF_FFFF;
static WRAPS: AtomicU32 = AtomicU32::new(0);
const PAINT: u32 = 0xDEAD_BEEF;
/// Iterations of the calibration loop (2 instructions each: `subs` + `bne`).
const CAL_LOOPS: u32 = 1_000_000;
/// Calls per libm micro-measurement.
const MICRO_CALLS: u32 = 1000;
/// Free RAM that must remain between the end of `.bss` and the stack's low-water mark.
const STACK_MARGIN: usize = 1024;

#[exception]
fn SysTick() {
    WRAPS.fetch_add(1, Ordering::Relaxed);
}

/// SysTick ticks since it was started (24-bit down-counter extended by the wrap count).
fn ticks() -> u64 {
    cortex_m::interrupt::free(|_| {
        let mut wraps = WRAPS.load(Ordering::Relaxed);
        let cvr = SYST::get_current();
        // A wrap whose interrupt is still pending has reloaded the counter (high value).
        if SCB::is_pendst_pending() && cvr > RELOAD / 2 {
            wraps += 1;
        }
        u64::from(wraps) * (u64::from(RELOAD) + 1) + u64::from(RELOAD - cvr)
    })
}

/// Ticks that `f` takes.
fn time<T>(f: impl FnOnce() -> T) -> (T, u64) {
    let t0 = ticks();
    let r = f();
    (r, ticks() - t0)
}

fn calibration_loop(n: u32) {
    // SAFETY: a pure register countdown loop.
    unsafe {
        core::arch::asm!("1:", "subs {0}, {0}, #1", "bne 1b", inout(reg) n => _, options(nomem, nostack));
    }
}

unsafe extern "C" {
    static mut __sheap: u32;
    static mut _stack_start: u32;
    static mut _ram_start: u32;
}

/// Fills the free RAM between the heap start and (current SP − 256) with `PAINT`; returns the
/// painted range.
fn paint_stack() -> (usize, usize) {
    let lo = (&raw mut __sheap) as usize;
    let sp = cortex_m::register::msp::read() as usize;
    let hi = (sp - 256) & !3;
    let mut p = lo;
    while p < hi {
        // SAFETY: [lo, hi) is unused RAM below the live stack.
        unsafe { core::ptr::write_volatile(p as *mut u32, PAINT) };
        p += 4;
    }
    (lo, hi)
}

/// Lowest address in the painted range that was overwritten.
fn stack_low_water((lo, hi): (usize, usize)) -> usize {
    let mut p = lo;
    // SAFETY: reads of the range painted above.
    while p < hi && unsafe { core::ptr::read_volatile(p as *const u32) } == PAINT {
        p += 4;
    }
    p
}

/// Ticks per call of `f` over `MICRO_CALLS` varied inputs in [0.5, 2.5), loop overhead included.
fn micro(f: fn(f32) -> f32) -> u64 {
    let (_, t) = time(|| {
        let mut acc = 0.0f32;
        for i in 0..MICRO_CALLS {
            acc += f(black_box(0.5 + i as f32 * (2.0 / MICRO_CALLS as f32)));
        }
        black_box(acc)
    });
    t
}

/// Values the square-root check compares: `SQRT_CHECKS` bit patterns spread over every
/// exponent and sign, plus the special values.
const SQRT_CHECKS: u32 = 65_536;

/// The core's square root (`vsqrt.f32` on this target, `drcc_core::geom::vsqrt`) against
/// `libm::sqrtf` (software, correctly rounded) bit for bit (NaN as NaN): the number of values
/// that differ. Not inlined, so its frame is not part of `main`'s.
#[inline(never)]
fn sqrt_mismatches() -> u32 {
    let mut bad = 0;
    let mut seed = 0x9E37_79B9u32;
    let mut check = |x: f32| {
        let (a, b) = (drcc_core::geom::sqrtf(black_box(x)), libm::sqrtf(x));
        if a.to_bits() != b.to_bits() && !(a.is_nan() && b.is_nan()) {
            bad += 1;
        }
    };
    for high in 0..SQRT_CHECKS {
        seed ^= seed << 13;
        seed ^= seed >> 17;
        seed ^= seed << 5;
        check(f32::from_bits(high << 16 | (seed & 0xFFFF)));
    }
    for x in [0.0, -0.0, f32::from_bits(1), f32::MIN_POSITIVE, f32::MAX, f32::INFINITY, -1.0, f32::NAN, 4.0] {
        check(x);
    }
    bad
}

/// Instructions of the step's parts, each run on its own with the step's counts (`I`
/// iterations of `N` candidates of `K` steps): the sampler (`I·(N−1)·K` pairs of normals from
/// the scenario's generator) and the rollout with its cost (`I·N` times: the inputs made
/// admissible, rolled out and costed, through the scalar reference path that the step's
/// one-lane blocks run). What the step takes beyond them is risk evaluation, selection and
/// refit. Returns ticks `(sampler, rollout_and_cost)`. Only with feature `phases` (its arrays
/// would otherwise enlarge the stack figures of the deployable build).
#[cfg(feature = "phases")]
#[inline(never)]
fn phase_ticks() -> (u64, u64) {
    use drcc_core::Vec2;
    use drcc_core::cem::trajectory_cost;
    use drcc_core::rng::Normal;
    const K: usize = drcc_scenario::K;
    let config = drcc_scenario::config();
    let iterations = config.cem.iterations;
    let normal = Normal::new();
    let mut rng = drcc_scenario::generator();
    let ((), sampler) = time(|| {
        let mut acc = 0.0f32;
        for _ in 0..iterations * (drcc_scenario::N - 1) {
            normal.sample_pairs(&mut rng, K, |_, a, b| acc += a + b);
        }
        black_box(acc);
    });
    // Inputs as the first iteration draws them: zero mean, standard deviation u_max.
    let s0 = config.plant.initial_std();
    let mut drawn = [[Vec2::ZERO; K]; 8];
    for seq in drawn.iter_mut() {
        for u in seq.iter_mut() {
            let (a, b) = normal.sample_pair(&mut rng);
            *u = Vec2::new(a * s0.x, b * s0.y);
        }
    }
    let start = drcc_scenario::ROBOT;
    let ((), rollout) = time(|| {
        let mut acc = 0.0f32;
        let mut positions = [Vec2::ZERO; K];
        for c in 0..iterations * drcc_scenario::N {
            let mut inputs = drawn[c % 8];
            config.plant.limit(Vec2::ZERO, &mut inputs);
            config.plant.rollout(start.into(), &inputs, &mut positions);
            acc += trajectory_cost(&config.cost, start, drcc_scenario::GOAL, &inputs, &positions);
        }
        black_box(acc);
    });
    (sampler, rollout)
}

/// Executed just before and just after the step, so that an execution trace
/// (`qemu -d exec,nochain`) can attribute instructions to the step alone.
#[inline(never)]
#[unsafe(no_mangle)]
pub extern "C" fn trace_marker() {
    cortex_m::asm::nop();
}

#[entry]
fn main() -> ! {
    let mut cp = cortex_m::Peripherals::take().unwrap();
    let syst = &mut cp.SYST;
    syst.set_clock_source(SystClkSource::Core);
    syst.set_reload(RELOAD);
    syst.clear_current();
    syst.enable_interrupt();
    syst.enable_counter();
    // The counter reads 0 until its first reload.
    while SYST::get_current() == 0 {}

    let ((), cal_ticks) = time(|| calibration_loop(CAL_LOOPS));
    let ((), empty_ticks) = time(|| calibration_loop(1));
    let cal_instr = 2 * u64::from(CAL_LOOPS);
    // Instructions per tick (40 on mps2-an386 with -icount shift=0: 25 MHz SysTick, 1 ns/insn).
    let per_tick = cal_instr as f64 / (cal_ticks - empty_ticks).max(1) as f64;
    let instr = |t: u64| libm::round(t as f64 * per_tick) as u64;

    // Phase 1: construction and predictions; phase 2 (repainted): the step alone.
    let painted = paint_stack();
    #[cfg(feature = "on-stack")]
    let mut preds_local = ScenarioPredictions::new();
    #[cfg(feature = "on-stack")]
    let (preds, (controller, new_ticks)) = (&mut preds_local, time(drcc_scenario::new_controller));
    #[cfg(not(feature = "on-stack"))]
    let (preds, (controller, new_ticks)) = {
        let slot = cortex_m::singleton!(CONTROLLER: ControllerSlot = MaybeUninit::uninit()).unwrap();
        let preds = cortex_m::singleton!(PREDICTIONS: ScenarioPredictions = ScenarioPredictions::new()).unwrap();
        (preds, time(|| drcc_scenario::init_controller(slot)))
    };
    let (filled, fill_ticks) = time(|| fill_predictions(&mut *preds));
    let low_setup = stack_low_water(painted);
    let painted = paint_stack();
    let (result, step_ticks) = match (controller, filled) {
        // `mut` for the owned controller of `on-stack`; a `&mut` needs none.
        #[allow(unused_mut)]
        (Ok(mut c), Ok(())) => time(|| {
            trace_marker();
            let r = step(c.borrow_mut(), preds);
            trace_marker();
            r
        }),
        (Err(e), _) | (_, Err(e)) => (Err(e), 0),
    };
    let low_step = stack_low_water(painted);
    let low = low_setup.min(low_step);
    let stack_top = (&raw mut _stack_start) as usize;
    let ram_start = (&raw mut _ram_start) as usize;
    let heap_start = (&raw mut __sheap) as usize;
    let headroom = low - heap_start;
    let ram_ok = headroom >= STACK_MARGIN;

    let sqrt_bad = sqrt_mismatches();
    #[cfg(feature = "phases")]
    let (sampler_ticks, rollout_ticks) = phase_ticks();
    let core_sqrt_t = micro(drcc_core::geom::sqrtf);
    let sqrt_t = micro(libm::sqrtf);
    let exp_t = micro(|x| libm::expf(-x));
    let ln_t = micro(libm::logf);
    let base_t = micro(|x| x);

    let pass = match result {
        Ok(outcome) => {
            if let Ok(mut out) = hio::hstdout() {
                let _ = outcome.write_report(&mut out, "thumbv7em-none-eabihf (Cortex-M4F, QEMU mps2-an386)");
                let _ = writeln!(
                    out,
                    "systick_per_instruction_calibration = {} ticks for {} instructions",
                    cal_ticks, cal_instr
                );
                let _ = writeln!(out, "ticks construct = {new_ticks} predictions = {fill_ticks} step = {step_ticks}");
                let _ = writeln!(
                    out,
                    "instructions (valid under -icount shift=0): construct = {} predictions = {} step = {}",
                    instr(new_ticks),
                    instr(fill_ticks),
                    instr(step_ticks)
                );
                let per_call = |t: u64| (t.saturating_sub(base_t)) as f64 * per_tick / f64::from(MICRO_CALLS);
                let _ = writeln!(
                    out,
                    "libm instructions per call (-icount): sqrtf = {:.1} expf = {:.1} logf = {:.1}",
                    per_call(sqrt_t),
                    per_call(exp_t),
                    per_call(ln_t)
                );
                let _ = writeln!(
                    out,
                    "core sqrtf instructions per call (-icount): {:.1}; equal to libm::sqrtf on {} values: {}",
                    per_call(core_sqrt_t),
                    SQRT_CHECKS + 9,
                    if sqrt_bad == 0 { "yes" } else { "NO" }
                );
                #[cfg(feature = "phases")]
                {
                    let (sampler, rollout) = (instr(sampler_ticks), instr(rollout_ticks));
                    let _ = writeln!(
                        out,
                        "phases (instructions, -icount): sampler = {} rollout_and_cost = {} risk_selection_refit = {}",
                        sampler,
                        rollout,
                        instr(step_ticks).saturating_sub(sampler + rollout)
                    );
                }
                let _ = writeln!(
                    out,
                    "peak_stack = {} bytes (construction and predictions {}, step {})",
                    stack_top - low,
                    stack_top - low_setup,
                    stack_top - low_step
                );
                let _ = writeln!(
                    out,
                    "ram = {} bytes static (.data + .bss) + {} bytes peak stack = {} of {} bytes budget, headroom {} bytes ({})",
                    heap_start - ram_start,
                    stack_top - low,
                    heap_start - ram_start + stack_top - low,
                    stack_top - ram_start,
                    headroom,
                    if ram_ok { "ok" } else { "OVERFLOW" }
                );
            }
            outcome.pass && ram_ok && sqrt_bad == 0
        }
        Err(e) => {
            hprintln!("error = {:?}", e);
            false
        }
    };
    // The report's formatting (core::fmt, floats) runs on the stack painted for the step too.
    let low_end = stack_low_water(painted).min(low);
    let end_ok = low_end - heap_start >= STACK_MARGIN;
    hprintln!(
        "peak_stack_with_report = {} bytes, headroom {} bytes ({})",
        stack_top - low_end,
        low_end - heap_start,
        if end_ok { "ok" } else { "OVERFLOW" }
    );
    debug::exit(if pass && end_ok { debug::EXIT_SUCCESS } else { debug::EXIT_FAILURE });
    loop {
        cortex_m::asm::wfi();
    }
}

#[exception]
unsafe fn HardFault(ef: &ExceptionFrame) -> ! {
    hprintln!("HardFault: {:?}", ef);
    debug::exit(debug::EXIT_FAILURE);
    loop {
        cortex_m::asm::wfi();
    }
}

#[panic_handler]
fn panic(info: &core::panic::PanicInfo<'_>) -> ! {
    hprintln!("panic: {}", info);
    debug::exit(debug::EXIT_FAILURE);
    loop {
        cortex_m::asm::wfi();
    }
}
