//! `drcc_host::learned::Model::from_bytes` (the learned forecaster's model file) on arbitrary
//! bytes; on success, the search trees are built and one forecast is made for a fixed moving
//! pedestrian and for a fresh one.
//!
//! Invariants: no panic; an error names the source (`fuzz: …`); a successful forecast returns
//! the requested number of samples, each of the requested length, all finite.
#![no_main]

use drcc_host::learned::{Learned, Model};
use drcc_host::predict::{ForecastSpec, Predictor, Query};
use libfuzzer_sys::fuzz_target;
use rand_core::SeedableRng;
use rand_pcg::Pcg64Mcg;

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
    let moving: Vec<[f64; 2]> = (0..8).map(|j| [1.0 - 0.5 * j as f64, 2.0]).collect();
    for history in [&moving[..], &moving[..1], &moving[..3]] {
        let q = Query {
            id: 1,
            time: 0.0,
            grid: 0.0,
            history,
            neighbours: &[[1.5, 2.5, -1.0, 0.0]],
        };
        let s = f
            .predict(&q, &spec, &mut Pcg64Mcg::seed_from_u64(3))
            .expect("a valid model forecasts");
        assert_eq!(s.len(), spec.samples);
        for x in &s {
            assert_eq!(x.len(), spec.steps);
            assert!(x.iter().all(|p| p[0].is_finite() && p[1].is_finite()));
        }
    }
});
