//! Puts the board's `memory.x` on the linker search path for cortex-m-rt's `link.x`, and links
//! with `link.x`. `memory.x` lives in `board/`, not next to Cargo.toml: the linker would find one
//! in the current directory first.
use std::{env, fs, path::PathBuf};

fn main() {
    let out = PathBuf::from(env::var_os("OUT_DIR").expect("OUT_DIR"));
    fs::copy("board/memory.x", out.join("memory.x")).expect("copy board/memory.x");
    println!("cargo:rustc-link-search={}", out.display());
    // cortex-m-rt's linker script (it INCLUDEs memory.x). Here rather than in
    // .cargo/config.toml's rustflags, which a RUSTFLAGS from the environment would replace.
    println!("cargo:rustc-link-arg-bins=-Tlink.x");
    println!("cargo:rerun-if-changed=board/memory.x");
    println!("cargo:rerun-if-changed=build.rs");
}
