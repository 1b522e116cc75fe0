//! `drcc_host::learned::Model::from_bytes` (the learned forecaster's model file) on arbitrary
//! bytes; on success, the search trees are built and one forecast is made for a fixed moving
//! pedestrian and for a fresh one.
//!
//! Invariants: no panic; an error names the source (`fuzz: …`); a successful forecast returns
//! the requested number of samples, each of the requested length, all finite.
#![no_main]

use drcc_fuzz::{check_forecasts, walking_history};
use drcc_host::learned::{Learned, Model};
use drcc_host::predict::{ForecastSpec, Query};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let model = match Model::from_bytes(data, "fuzz") {
        Ok(m) => m,
        Err(e) => {
            assert!(e.to_string().starts_with("fuzz: "), "{e}");
            return;
        }
    };
    assert!(model.windows() >= 1);
    let f = Learned::new(model, "fuzz").expect("a parsed model builds its trees");
    let spec = ForecastSpec {
        samples: 8,
        steps: 10,
        dt: 0.4,
    };
    let moving = walking_history();
    let queries = [&moving[..], &moving[..1], &moving[..3]].map(|history| Query {
        id: 1,
        time: 0.0,
        grid: 0.0,
        history,
        neighbours: &[[1.5, 2.5, -1.0, 0.0]],
    });
    check_forecasts(&f, &spec, &queries, false);
});
