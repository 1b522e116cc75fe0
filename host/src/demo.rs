//! The demo run (real data when available, else a synthetic crowd) and the ε sweep.

use crate::data::{DataDir, Track};
use crate::predict::{ConstantVelocity, CvNoise, ForecastSpec};
use crate::replay::{Clock, Crowd, Interpolation};

/// The control steps `round(t/Δt)` at which the demo figure draws forecasts, from `--at`'s
/// comma-separated times `t` (s), each within the run, `0 ≤ t ≤ duration`.
pub fn moments(at: &str, duration: f64, dt: f64) -> Result<Vec<usize>, String> {
    at.split(',')
        .map(|x| match x.trim().parse::<f64>() {
            Ok(t) if (0.0..=duration).contains(&t) => Ok((t / dt).round() as usize),
            _ => Err(format!(
                "--at: {x:?} is not a time within the run (0 to {duration} s)"
            )),
        })
        .collect()
}

/// A synthetic crowd that needs no files: six pedestrians on straight lines at 1.0–1.4 m/s
/// crossing the square `[−6, 6]²` on a 0.4 s grid (40 rows = 16 s), some of them across the
/// robot's straight line from `(−5, −1)` to `(5, 1)`.
pub fn synthetic_crowd() -> Crowd {
    // (id, start, velocity, first row, rows)
    type Ped = (u32, [f64; 2], [f64; 2], i64, usize);
    let peds: [Ped; 6] = [
        (1, [6.0, 0.5], [-1.2, 0.0], 0, 26),
        (2, [0.0, -6.0], [0.1, 1.3], 0, 26),
        (3, [-3.0, 5.0], [0.6, -1.1], 2, 24),
        (4, [4.0, -5.0], [-0.7, 1.0], 0, 26),
        (5, [2.0, 6.0], [0.0, -1.4], 4, 22),
        (6, [-6.0, 3.0], [1.2, -0.3], 0, 26),
    ];
    let tracks = peds
        .iter()
        .map(|&(id, p, v, first, n)| Track {
            id,
            first,
            points: (0..n)
                .map(|j| [p[0] + v[0] * 0.4 * j as f64, p[1] + v[1] * 0.4 * j as f64])
                .collect(),
        })
        .collect();
    Crowd::new(tracks, 0, Clock::default(), Interpolation::Linear)
}

/// The CV noise used without data (no train split to fit on): isotropic, standard deviation
/// `0.06 m · h` at forecast step `h`, the same for every regime.
pub fn default_cv_noise(spec: &ForecastSpec) -> CvNoise {
    let c: Vec<[f64; 3]> = (1..=spec.steps)
        .map(|h| {
            let s = 0.06 * h as f64;
            [s * s, 0.0, s * s]
        })
        .collect();
    CvNoise {
        moving: c.clone(),
        slow: c.clone(),
        fresh: c,
        speed_threshold: 0.2,
        counts: [0; 3],
    }
}

/// The synthetic forecaster: CV with [`default_cv_noise`].
pub fn synthetic_predictor(spec: &ForecastSpec) -> ConstantVelocity {
    ConstantVelocity::new(default_cv_noise(spec))
}

/// Whether the shared data folder is usable.
pub fn data_available(data: Option<&DataDir>) -> bool {
    data.is_some_and(|d| d.all_data("biwi_hotel").is_file() && d.start_positions().is_file())
}

#[cfg(test)]
mod tests {
    use super::moments;

    #[test]
    fn moments_are_the_control_steps_of_times_within_the_run() {
        // The control step as the controller holds it (0.1 in f32), as the demo passes it.
        let dt = f64::from(0.1f32);
        assert_eq!(moments("0,2.4,4.8,7.2", 10.0, dt).unwrap(), [0, 24, 48, 72]);
        assert_eq!(moments(" 10 ", 10.0, dt).unwrap(), [100], "the last check");
        for bad in ["10.05", "-0.1", "20", "x", "", "1,,2", "NaN", "inf"] {
            let e = moments(bad, 10.0, dt).unwrap_err();
            assert!(
                e.starts_with("--at:") && e.contains("0 to 10 s"),
                "{bad}: {e}"
            );
        }
    }
}
