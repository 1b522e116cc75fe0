//! Puts a `memory.x` on the linker search path for cortex-m-rt's `link.x`, and links with
//! `link.x`. The file is the MCU-class budget of the configuration: `board/mcu-128k.x` for the
//! paper configuration, `board/mcu-64k.x` with feature `small`; `DRCC_FW_MEMORY=path` (relative
//! to this crate) overrides it, e.g. `board/memory.x` for QEMU's whole 4 MiB. The files live in
//! `board/`, not next to Cargo.toml: the linker would find a `memory.x` in the current directory
//! first.
use std::{env, fs, path::PathBuf};

fn main() {
    let out = PathBuf::from(env::var_os("OUT_DIR").expect("OUT_DIR"));
    let default = if env::var_os("CARGO_FEATURE_SMALL").is_some() { "board/mcu-64k.x" } else { "board/mcu-128k.x" };
    let memory = env::var("DRCC_FW_MEMORY").unwrap_or_else(|_| default.to_string());
    fs::copy(&memory, out.join("memory.x")).unwrap_or_else(|e| panic!("copy {memory}: {e}"));
    println!("cargo:rustc-link-search={}", out.display());
    // cortex-m-rt's linker script (it INCLUDEs memory.x). Here rather than in
    // .cargo/config.toml's rustflags, which a RUSTFLAGS from the environment would replace.
    println!("cargo:rustc-link-arg-bins=-Tlink.x");
    println!("cargo:rerun-if-changed={memory}");
    println!("cargo:rerun-if-changed=board");
    println!("cargo:rerun-if-env-changed=DRCC_FW_MEMORY");
    println!("cargo:rerun-if-changed=build.rs");
}
