//! `drcc_host::predict::FileForecasts::load` (forecast samples, CSV
//! `timestep,ped_id,sample,step,x,y`) on arbitrary bytes, written to a scratch file (the loader
//! takes a path only); on success, one `Predictor::predict` for the first data row's
//! (timestep, pedestrian).
//!
//! Invariants: no panic; `Ok` (non-empty) or an error that names the file and a line of it; a
//! successful `predict` returns ≥ 2 samples of equal length ≤ the requested steps, all finite.
#![no_main]

use drcc_host::predict::{FileForecasts, ForecastSpec, Predictor, Query};
use libfuzzer_sys::fuzz_target;
use rand_core::SeedableRng;
use rand_pcg::Pcg64Mcg;

fuzz_target!(|data: &[u8]| {
    let path = drcc_fuzz::write_scratch("forecast", data);
    let f = match FileForecasts::load(&path) {
        Ok(f) => f,
        Err(e) => return drcc_fuzz::check_data_error(&e, data, &path),
    };
    assert!(!f.is_empty() && f.len() >= 1);
    let _ = f.name();
    // The first data row's key, if it reads as one.
    let text = std::str::from_utf8(data).expect("Ok implies UTF-8");
    let key = text
        .lines()
        .map(|l| l.trim_end_matches('\r'))
        .find(|l| !l.trim().is_empty() && !l.starts_with("timestep"))
        .and_then(|l| {
            let mut t = l.split(',').map(str::trim);
            let ts = t.next()?.parse::<f64>().ok()?;
            let id = t.next()?.parse::<f64>().ok()?;
            Some((ts, id as u32))
        });
    let Some((ts, id)) = key else { return };
    let spec = ForecastSpec::default();
    let history = [[0.0, 0.0]];
    let q = Query {
        id,
        time: ts * spec.dt,
        grid: ts,
        history: &history,
        neighbours: &[],
    };
    let mut rng = Pcg64Mcg::seed_from_u64(7);
    if let Ok(samples) = f.predict(&q, &spec, &mut rng) {
        assert!(samples.len() >= 2, "{} samples", samples.len());
        let h = samples[0].len();
        assert!(h <= spec.steps, "{h} steps");
        for s in &samples {
            assert_eq!(s.len(), h, "ragged samples");
            assert!(
                s.iter().all(|p| p[0].is_finite() && p[1].is_finite()),
                "non-finite sample"
            );
        }
    }
});
