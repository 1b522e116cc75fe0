//! `drcc_host::data::load_obsmat` (BIWI `obsmat.txt`, 8 columns) on arbitrary bytes, written to
//! a scratch file (the loader takes a path only).
//!
//! Invariants: no panic; `Ok` with a consistent recording, or an error that names the file and a
//! line of it.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let path = drcc_fuzz::write_scratch("obsmat", data);
    match drcc_host::data::load_obsmat(&path) {
        Ok(rec) => drcc_fuzz::check_recording(&rec),
        Err(e) => drcc_fuzz::check_data_error(&e, data, &path),
    }
});
