//! Links the binary without crt start files or libc (`_start`, `memcpy`/`memset`/... are in
//! main.rs), as a static, non-PIE executable: with no crt1/ld.so start-up code nothing would
//! apply dynamic relocations. `-no-pie` overrides the `-pie` rustc passes (the objects stay
//! PIC, which links fine into a non-PIE executable). These are link args of the bin only, so
//! build scripts still link normally, and a `RUSTFLAGS` from the environment cannot drop them.
fn main() {
    for arg in ["-nostartfiles", "-nostdlib", "-static", "-no-pie"] {
        println!("cargo:rustc-link-arg-bins={arg}");
    }
    println!("cargo:rerun-if-changed=build.rs");
}
