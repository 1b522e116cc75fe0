//! Forecasters: calibration against hand computation, sampling moments against the model,
//! determinism, the oracle, and the file format.

use std::io::Write;

use drcc_host::data::Track;
use drcc_host::predict::{
    self, ConstantVelocity, CvNoise, FileForecasts, ForecastSpec, Predictor, Query,
};
use drcc_host::predict::{PredictError, Samples};
use drcc_host::replay::{Clock, Crowd, Interpolation};
use rand_core::SeedableRng;
use rand_pcg::Pcg64Mcg;

/// `p`'s forecast for `q` with the generator seeded by `seed`.
fn forecast(
    p: &dyn Predictor,
    q: &Query<'_>,
    spec: &ForecastSpec,
    seed: u64,
) -> Result<Samples, PredictError> {
    p.predict(q, spec, &mut Pcg64Mcg::seed_from_u64(seed))
}

#[test]
fn cv_calibration_by_hand() {
    // Track A: constant 1 m/s along +x (CV is exact when moving: zero error).
    // Track B: stands at (0, 0) for 3 rows, then jumps to (0.4, 0): slow regime.
    let a = Track {
        id: 1,
        first: 0,
        points: (0..5).map(|j| [0.4 * j as f64, 0.0]).collect(),
    };
    let b = Track {
        id: 2,
        first: 0,
        points: vec![[0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0.4, 0.0]],
    };
    let n = CvNoise::fit(&[&[a, b]], 0.4, 3, 0.2);
    // Moving: points i = 1..=3 of A, zero error.
    assert!(
        n.moving.iter().flatten().all(|v| v.abs() < 1e-20),
        "{:?}",
        n.moving
    );
    assert_eq!(n.counts[0], 3);
    // Fresh: point 0 of A (e_h = (0.4h, 0)) and of B (e_1 = e_2 = 0, e_3 = (0.4, 0)).
    assert!((n.fresh[0][0] - 0.16 / 2.0).abs() < 1e-12);
    assert!((n.fresh[1][0] - 0.64 / 2.0).abs() < 1e-12);
    assert!((n.fresh[2][0] - (1.44 + 0.16) / 2.0).abs() < 1e-12);
    // Slow: B's points 1 (errors h=1: 0, h=2: 0.4) and 2 (h=1: 0.4).
    assert!((n.slow[0][0] - 0.16 / 2.0).abs() < 1e-12);
    assert!((n.slow[1][0] - 0.16).abs() < 1e-12);
    assert_eq!(n.counts[1], 2);
}

#[test]
fn rotation_into_the_heading_frame() {
    // Along-track variance 4, across 1, heading 90°: world xx = 1, yy = 4.
    let c = predict::rotate([4.0, 0.0, 1.0], [0.0, 1.0]);
    assert!((c[0] - 1.0).abs() < 1e-12 && c[1].abs() < 1e-12 && (c[2] - 4.0).abs() < 1e-12);
    // 45°: xx = yy = 2.5, xy = 1.5.
    let s = std::f64::consts::FRAC_1_SQRT_2;
    let c = predict::rotate([4.0, 0.0, 1.0], [s, s]);
    assert!((c[0] - 2.5).abs() < 1e-12 && (c[1] - 1.5).abs() < 1e-12 && (c[2] - 2.5).abs() < 1e-12);
    let l = predict::cholesky([4.0, 2.0, 2.0]);
    assert!((l[0] - 2.0).abs() < 1e-12 && (l[1] - 1.0).abs() < 1e-12 && (l[2] - 1.0).abs() < 1e-12);
}

fn noise() -> CvNoise {
    let moving: Vec<[f64; 3]> = (1..=10)
        .map(|h| [0.04 * h as f64, 0.0, 0.01 * h as f64])
        .collect();
    CvNoise {
        moving: moving.clone(),
        slow: moving.clone(),
        fresh: moving,
        speed_threshold: 0.2,
        counts: [1; 3],
    }
}

/// Sample mean and sample covariance (`1/(M−1)`) of step `h`, in plain `f64` loops.
fn moments_at(s: &predict::Samples, h: usize) -> ([f64; 2], [f64; 3]) {
    let n = s.len() as f64;
    let m = [
        s.iter().map(|x| x[h][0]).sum::<f64>() / n,
        s.iter().map(|x| x[h][1]).sum::<f64>() / n,
    ];
    let mut c = [0.0; 3];
    for x in s {
        let d = [x[h][0] - m[0], x[h][1] - m[1]];
        c[0] += d[0] * d[0] / (n - 1.0);
        c[1] += d[0] * d[1] / (n - 1.0);
        c[2] += d[1] * d[1] / (n - 1.0);
    }
    (m, c)
}

#[test]
fn spread_scaling_keeps_the_mean_and_scales_the_covariance() {
    // Eq. S1: mean kept, sample covariance × s², with s = 2 for a tracked pedestrian and s = 3
    // for a first sighting; a factor of 1 is bit-identical; bad factors are refused.
    let spec = ForecastSpec {
        samples: 40,
        steps: 10,
        dt: 0.4,
    };
    let wrapped =
        predict::SpreadScaled::new(Box::new(ConstantVelocity::new(noise())), 2.0, 3.0).unwrap();
    let plain = ConstantVelocity::new(noise());
    for (hist, s) in [(vec![[1.0, 2.0], [1.0, 1.6]], 2.0), (vec![[1.0, 2.0]], 3.0)] {
        let q = Query::untimed(3, &hist, &[]);
        let a = forecast(&plain, &q, &spec, 5).unwrap();
        let b = forecast(&wrapped, &q, &spec, 5).unwrap();
        for h in 0..10 {
            let (ma, ca) = moments_at(&a, h);
            let (mb, cb) = moments_at(&b, h);
            for k in 0..2 {
                assert!(
                    (ma[k] - mb[k]).abs() < 1e-12,
                    "step {h}: mean {ma:?} vs {mb:?}"
                );
            }
            for k in 0..3 {
                let want = s * s * ca[k];
                assert!(
                    (cb[k] - want).abs() <= 1e-10 * (1.0 + want.abs()),
                    "step {h}, s = {s}: cov {cb:?} vs {want}"
                );
            }
            // Not a no-op: the samples moved.
            assert!((cb[0] - ca[0]).abs() > 0.5 * ca[0], "step {h}");
        }
        let mut same = a.clone();
        predict::scale_spread(&mut same, 1.0);
        assert_eq!(same, a);
    }
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert!(
            predict::SpreadScaled::new(Box::new(ConstantVelocity::new(noise())), 1.0, bad).is_err()
        );
    }
}

#[test]
fn cv_samples_have_the_model_moments() {
    let cv = ConstantVelocity::new(noise());
    let spec = ForecastSpec {
        samples: 20000,
        steps: 10,
        dt: 0.4,
    };
    // Moving along +y at 1 m/s.
    let hist = [[1.0, 2.0], [1.0, 1.6]];
    let q = Query::untimed(3, &hist, &[]);
    let mut rng = Pcg64Mcg::seed_from_u64(7);
    let s = cv.predict(&q, &spec, &mut rng).unwrap();
    assert_eq!(s.len(), 20000);
    for h in [0usize, 4, 9] {
        let n = s.len() as f64;
        let mx = s.iter().map(|x| x[h][0]).sum::<f64>() / n;
        let my = s.iter().map(|x| x[h][1]).sum::<f64>() / n;
        let vxx = s.iter().map(|x| (x[h][0] - mx).powi(2)).sum::<f64>() / n;
        let vyy = s.iter().map(|x| (x[h][1] - my).powi(2)).sum::<f64>() / n;
        let t = 0.4 * (h + 1) as f64;
        // Mean: p0 + v·t; heading +y ⇒ along-track variance on y, across on x.
        assert!((mx - 1.0).abs() < 0.02, "h={h} mx={mx}");
        assert!((my - (2.0 + t)).abs() < 0.03, "h={h} my={my}");
        let (along, across) = (0.04 * (h + 1) as f64, 0.01 * (h + 1) as f64);
        assert!(
            (vyy / along - 1.0).abs() < 0.05,
            "h={h} vyy={vyy} vs {along}"
        );
        assert!(
            (vxx / across - 1.0).abs() < 0.05,
            "h={h} vxx={vxx} vs {across}"
        );
    }
}

#[test]
fn sampling_is_deterministic_per_seed() {
    let cv = ConstantVelocity::new(noise());
    let spec = ForecastSpec::default();
    let hist = [[0.0, 0.0]];
    let q = Query::untimed(1, &hist, &[]);
    let a = forecast(&cv, &q, &spec, 1).unwrap();
    let b = forecast(&cv, &q, &spec, 1).unwrap();
    let c = forecast(&cv, &q, &spec, 2).unwrap();
    assert_eq!(a, b);
    assert_ne!(a, c);
    assert_eq!(a.len(), 30);
    assert_eq!(a[0].len(), 10);
}

#[test]
fn oracle_returns_the_recorded_future_and_stops_at_the_track_end() {
    let tr = Track {
        id: 5,
        first: 0,
        points: (0..4).map(|j| [j as f64, 0.0]).collect(),
    };
    let crowd = Crowd::new(vec![tr], 0, Clock::default(), Interpolation::Linear);
    let o = predict::Oracle::new(crowd);
    let hist = [[0.25, 0.0]];
    let q = Query {
        id: 5,
        time: 0.1,
        grid: 0.25,
        history: &hist,
        neighbours: &[],
    };
    let s = forecast(&o, &q, &ForecastSpec::default(), 0).unwrap();
    // Track covers t ≤ 1.2 s: steps at 0.5, 0.9 s are inside, 1.3 s is not.
    assert_eq!(s[0].len(), 2);
    assert!((s[0][0][0] - 1.25).abs() < 1e-12 && (s[0][1][0] - 2.25).abs() < 1e-12);
    assert!(s.iter().all(|x| x == &s[0]));
}

#[test]
fn file_forecasts_roundtrip_and_errors() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("f.csv");
    let mut text = String::from("timestep,ped_id,sample,step,x,y\n");
    for m in 0..3 {
        for h in 1..=2 {
            text.push_str(&format!(
                "905,7,{m},{h},{},{}\n",
                h as f64 + 0.1 * m as f64,
                -1.0
            ));
        }
    }
    std::fs::File::create(&p)
        .unwrap()
        .write_all(text.as_bytes())
        .unwrap();
    let f = FileForecasts::load(&p).unwrap();
    assert_eq!(f.len(), 1);
    let hist = [[0.0, 0.0]];
    let q = Query {
        id: 7,
        time: 0.0,
        grid: 905.0,
        history: &hist,
        neighbours: &[],
    };
    let s = forecast(&f, &q, &ForecastSpec::default(), 0).unwrap();
    assert_eq!(s.len(), 3);
    assert_eq!(s[2], vec![[1.2, -1.0], [2.2, -1.0]]);
    // Missing forecast, off-grid time.
    let q2 = Query { id: 8, ..q };
    assert!(forecast(&f, &q2, &ForecastSpec::default(), 0).is_err());
    let q3 = Query { grid: 905.5, ..q };
    assert!(forecast(&f, &q3, &ForecastSpec::default(), 0).is_err());
    // Malformed.
    let bad = dir.path().join("bad.csv");
    std::fs::File::create(&bad)
        .unwrap()
        .write_all(b"timestep,ped_id,sample,step,x,y\n905,7,0,1,1.0,zz\n")
        .unwrap();
    let e = FileForecasts::load(&bad).unwrap_err();
    assert_eq!((e.line, e.column), (2, 6));
    assert!(e.to_string().contains("bad.csv:2:6"));
    // Fuzz regressions: huge sample or step indices are errors, not panics or huge allocations.
    for (row, column) in [
        ("0,0,1e300,1,0,0", 3),
        ("0,0,100000000,1,0,0", 3),
        ("0,0,0,1000000000000,0,0", 4),
    ] {
        let big = dir.path().join("big.csv");
        std::fs::write(&big, format!("{row}\n")).unwrap();
        let e = FileForecasts::load(&big).unwrap_err();
        assert_eq!((e.line, e.column), (1, column), "{row}: {e}");
        assert!(e.to_string().contains("exceeds the maximum"), "{e}");
    }
}

/// Fuzz regression: `--runs` with an enormous count is an error, not an allocation failure.
#[test]
fn parse_runs_rejects_enormous_ranges() {
    use drcc_host::cli::parse_runs;
    assert!(parse_runs("18446744073709551615").is_err());
    assert!(parse_runs("1..4000000000").is_err());
    assert_eq!(parse_runs("2..4").unwrap(), vec![2, 3, 4]);
}
