//! `drcc_host::neural::ModelFile::from_bytes` (the neural forecaster's model file, `.dnf`) on
//! arbitrary bytes, twice: as they come, and with the trailing checksum rewritten to match the
//! body, so that mutations reach the parser behind the checksum (a fuzzer does not hit a
//! 64-bit FNV-1a by chance, and the seed is a shipped model). On success the model forecasts a
//! moving pedestrian, one seen once, and one with a neighbour.
//!
//! Invariants: no panic; an error names the file (`fuzz.dnf: …`); a model that parses, written
//! back (`to_bytes`), reads as the same model (a version 2 file: the same bytes), and forecasts
//! either the requested number of samples, each of the requested length, all finite, or an
//! error that names the pedestrian.
#![no_main]

use std::path::Path;

use drcc_fuzz::{check_forecasts, walking_history};
use drcc_host::neural::{ModelFile, Neural};
use drcc_host::predict::{ForecastSpec, Query};
use drcc_host::seeds::fnv1a;
use libfuzzer_sys::fuzz_target;

fn check(data: &[u8]) {
    let model = match ModelFile::from_bytes(data, Path::new("fuzz.dnf")) {
        Ok(m) => m,
        Err(e) => {
            assert!(e.to_string().starts_with("fuzz.dnf: "), "{e}");
            return;
        }
    };
    assert!(!model.members.is_empty());
    // Written back (as version 2, what this build writes), it reads as the same model; a version
    // 2 file is written back byte for byte.
    let bytes = model.to_bytes();
    let again =
        ModelFile::from_bytes(&bytes, Path::new("fuzz.dnf")).expect("a written model reads");
    // The reader refuses every non-finite number (weights and training record), so a model
    // that reads equals itself (CI's fuzzing once found one with a NaN in its training record
    // that did not: fuzz/regressions/neural_model/nan-in-record.dnf, refused now).
    assert!(
        again == model,
        "a model does not survive being written and read"
    );
    if data.get(8..12) == Some(&2u32.to_le_bytes()[..]) {
        assert!(bytes == data, "a version 2 file does not round-trip");
    }
    let f = Neural::new(model, "fuzz");
    let spec = ForecastSpec {
        samples: 5,
        steps: 12,
        dt: 0.4,
    };
    let moving = walking_history();
    let queries = [
        (&moving[..], &[][..]),
        (&moving[..1], &[][..]),
        (&moving[..3], &[[1.5, 2.5, -1.0, 0.0]][..]),
    ]
    .map(|(history, neighbours)| Query {
        id: 7,
        time: 0.0,
        grid: 0.0,
        history,
        neighbours,
    });
    check_forecasts(&f, &spec, &queries, true);
}

fuzz_target!(|data: &[u8]| {
    check(data);
    // The same bytes with a checksum that matches them (when theirs does not already).
    if data.len() >= 8 + 4 + 8 {
        let body = data.len() - 8;
        let sum = fnv1a(&data[..body]).to_le_bytes();
        if data[body..] != sum {
            let mut fixed = data.to_vec();
            fixed[body..].copy_from_slice(&sum);
            check(&fixed);
        }
    }
});
