//! One DRCC-MPC control step (`drcc-scenario`'s crowd; the paper configuration, or the small one
//! with feature `small`) in a `#![no_std]`,
//! `#![no_main]` x86_64 Linux binary: no std, no libc, no crt start files. Prints its report on
//! fd 1 with the `write` syscall and exits through `exit` with 0 on success, 1 when the checks
//! fail, 2 on an input error, 101 on a panic.
//!
//! `unsafe` is limited to the entry point, the two syscalls and `memcpy`/`memmove`/`memset`/
//! `memcmp`/`bcmp` (which the compiler may call and which libc would otherwise provide).
#![no_std]
#![no_main]

use core::arch::{asm, naked_asm};
use core::fmt::{self, Write};

use core::mem::MaybeUninit;

use drcc_scenario::{ControllerSlot, Outcome, ScenarioPredictions, init_controller, run};

const SYS_WRITE: usize = 1;
const SYS_EXIT: usize = 60;

fn sys_write(fd: usize, buf: &[u8]) -> isize {
    let ret: isize;
    // SAFETY: write(2) reads `buf.len()` bytes from a valid slice; rcx and r11 are clobbered by
    // `syscall`.
    unsafe {
        asm!("syscall", inlateout("rax") SYS_WRITE as isize => ret, in("rdi") fd, in("rsi") buf.as_ptr(),
             in("rdx") buf.len(), lateout("rcx") _, lateout("r11") _, options(nostack, readonly));
    }
    ret
}

fn exit(code: i32) -> ! {
    // SAFETY: exit(2) does not return.
    unsafe {
        asm!("syscall", in("rax") SYS_EXIT, in("rdi") code as isize, options(noreturn, nostack));
    }
}

/// Writes everything to fd 1 (retrying short writes, giving up on an error).
struct Stdout;

impl Write for Stdout {
    fn write_str(&mut self, s: &str) -> fmt::Result {
        let mut b = s.as_bytes();
        while !b.is_empty() {
            let n = sys_write(1, b);
            if n <= 0 {
                return Err(fmt::Error);
            }
            b = &b[n as usize..];
        }
        Ok(())
    }
}

/// The ELF entry point. The kernel enters with `rsp` 16-byte aligned and `argc` at `[rsp]`, not
/// as a call (which would leave `rsp ≡ 8 mod 16`), so a plain `extern "C" fn _start` would run
/// with a misaligned stack; this naked shim clears the frame pointer, realigns and calls [`main`].
#[unsafe(naked)]
#[unsafe(no_mangle)]
pub extern "C" fn _start() -> ! {
    naked_asm!("xor ebp, ebp", "and rsp, -16", "call {main}", "ud2", main = sym main)
}

extern "C" fn main() -> ! {
    let mut out = Stdout;
    let code = match body(&mut out) {
        Ok(o) if o.pass => 0,
        Ok(_) => 1,
        Err(e) => {
            let _ = writeln!(out, "error = {e:?}");
            2
        }
    };
    exit(code)
}

fn body(out: &mut Stdout) -> Result<Outcome, drcc_scenario::InputError> {
    // Controller (~30 KB for the paper configuration) and predictions (~13 KB) on the 8 MB
    // main-thread stack; the controller is built in place as on the Cortex-M.
    let mut slot: ControllerSlot = MaybeUninit::uninit();
    let controller = init_controller(&mut slot)?;
    let mut preds = ScenarioPredictions::new();
    let outcome = run(controller, &mut preds)?;
    let _ = outcome.write_report(out, "x86_64-unknown-linux-gnu (no_std, no libc)");
    Ok(outcome)
}

#[panic_handler]
fn panic(info: &core::panic::PanicInfo<'_>) -> ! {
    let _ = writeln!(Stdout, "panic: {info}");
    exit(101)
}

/// The precompiled `core` for this target is built with `panic = "unwind"`, so its unwind tables
/// name the personality routine; without LTO (dev profile) the link needs the symbol. With
/// `panic = "abort"` nothing unwinds, so it is never called.
#[unsafe(no_mangle)]
pub extern "C" fn rust_eh_personality() {}

// The compiler lowers copies, moves and zeroing of large values (the 30 KB controller) to calls
// to these; without libc they must be provided. `rep movsb`/`rep stosb` (fast on current x86-64
// with ERMSB) rather than loops, which LLVM would turn back into calls to the same functions.

/// # Safety
/// `dst` and `src` valid for `n` bytes and not overlapping.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn memcpy(dst: *mut u8, src: *const u8, n: usize) -> *mut u8 {
    // SAFETY: the caller's contract; direction flag is clear per the ABI.
    unsafe {
        asm!("rep movsb", inout("rcx") n => _, inout("rdi") dst => _, inout("rsi") src => _, options(nostack, preserves_flags));
    }
    dst
}

/// # Safety
/// `dst` and `src` valid for `n` bytes; they may overlap.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn memmove(dst: *mut u8, src: *const u8, n: usize) -> *mut u8 {
    if (dst as usize).wrapping_sub(src as usize) >= n {
        // Forward copy is safe: dst is below src or past its end.
        // SAFETY: as for memcpy.
        unsafe { memcpy(dst, src, n) }
    } else {
        // SAFETY: backwards copy from the last byte with the direction flag set, then cleared.
        unsafe {
            asm!("std", "rep movsb", "cld", inout("rcx") n => _, inout("rdi") dst.add(n - 1) => _,
                 inout("rsi") src.add(n - 1) => _, options(nostack));
        }
        dst
    }
}

/// # Safety
/// `dst` valid for `n` bytes.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn memset(dst: *mut u8, c: i32, n: usize) -> *mut u8 {
    // SAFETY: the caller's contract.
    unsafe {
        asm!("rep stosb", inout("rcx") n => _, inout("rdi") dst => _, in("al") c as u8, options(nostack, preserves_flags));
    }
    dst
}

/// # Safety
/// `a` and `b` valid for `n` bytes.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn memcmp(a: *const u8, b: *const u8, n: usize) -> i32 {
    let mut i = 0;
    while i < n {
        // SAFETY: i < n.
        let (x, y) = unsafe { (core::ptr::read_volatile(a.add(i)), core::ptr::read_volatile(b.add(i))) };
        if x != y {
            return i32::from(x) - i32::from(y);
        }
        i += 1;
    }
    0
}

/// # Safety
/// `a` and `b` valid for `n` bytes.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn bcmp(a: *const u8, b: *const u8, n: usize) -> i32 {
    // SAFETY: same contract.
    unsafe { memcmp(a, b, n) }
}
