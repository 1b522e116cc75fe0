//! `drcc_host::data::load_trajectron` (Trajectron++ split files, `frame ped_id x y`) on
//! arbitrary bytes, written to a scratch file (the loader takes a path only).
//!
//! Invariants: no panic; `Ok` with a consistent recording (rows finite, steps ≥ 0, tracks keep
//! every row), or an error that names the file and a line of it.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let path = drcc_fuzz::write_scratch("split", data);
    match drcc_host::data::load_trajectron(&path) {
        Ok(rec) => {
            drcc_fuzz::check_recording(&rec);
            assert_eq!(rec.frames_per_step, 10);
        }
        Err(e) => drcc_fuzz::check_data_error(&e, data, &path),
    }
});
