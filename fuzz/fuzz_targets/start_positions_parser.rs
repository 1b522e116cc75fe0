//! `drcc_host::data::load_start_positions` (`index,x,y` CSV of the protocol's start positions)
//! on arbitrary bytes, written to a scratch file (the loader takes a path only).
//!
//! Invariants: no panic; `Ok` with a non-empty list of finite points, or an error that names the
//! file and a line of it.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let path = drcc_fuzz::write_scratch("starts", data);
    match drcc_host::data::load_start_positions(&path) {
        Ok(v) => assert!(!v.is_empty() && v.iter().all(|p| p[0].is_finite() && p[1].is_finite())),
        Err(e) => drcc_fuzz::check_data_error(&e, data, &path),
    }
});
