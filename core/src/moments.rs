//! Forecast moments: sample mean and covariance, covariance hygiene, and interpolation from the
//! forecaster's grid onto the controller's grid (DESIGN §1.2).
//!
//! The forecaster gives `M` samples of each pedestrian's position at `H` future steps of
//! `Δt_pred` (paper: 30 samples, 10 steps of 0.4 s). The controller needs the mean and covariance
//! at each of its `K` steps of `Δt` (paper: 40 steps of 0.1 s). [`Predictions`] holds those,
//! for up to `P` pedestrians, in fixed storage.

use crate::error::{InputError, MAX_MAGNITUDE};
use crate::geom::{Sym2, Vec2};

/// Mean and covariance of one pedestrian's position at one time.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Moments {
    /// Mean position `μ` (m).
    pub mean: Vec2,
    /// Covariance `Σ` (m²), symmetric positive semi-definite.
    pub cov: Sym2,
}

/// Relative tolerance of the PSD check: `det(Σ) ≥ −PSD_TOLERANCE·tr(Σ)²` is accepted (rounding in
/// a sample covariance of nearly collinear samples can make an exactly singular `Σ` slightly
/// indefinite).
pub const PSD_TOLERANCE: f32 = 1.0e-5;

/// Sample mean `μ̂ = (1/M) Σ_j x_j` and unbiased sample covariance
/// `Σ̂ = 1/(M−1) Σ_j (x_j − μ̂)(x_j − μ̂)ᵀ` (DESIGN §1.2).
///
/// Accumulates in `f64` (locally, for accuracy on large `M`), rounds once to `f32`.
/// `M < 2` is [`InputError::TooFewSamples`]; a non-finite or out-of-range sample is
/// [`InputError::NonFinite`] / [`InputError::OutOfRange`] with field `"forecast.samples"`.
pub fn sample_moments(samples: &[Vec2]) -> Result<Moments, InputError> {
    let m = samples.len();
    if m < 2 {
        return Err(InputError::TooFewSamples { samples: m });
    }
    let (mut sx, mut sy) = (0.0f64, 0.0f64);
    for s in samples {
        crate::error::check_point(*s, "forecast.samples")?;
        sx += f64::from(s.x);
        sy += f64::from(s.y);
    }
    let mf = m as f64;
    let (mx, my) = (sx / mf, sy / mf);
    let (mut cxx, mut cxy, mut cyy) = (0.0f64, 0.0f64, 0.0f64);
    for s in samples {
        let dx = f64::from(s.x) - mx;
        let dy = f64::from(s.y) - my;
        cxx += dx * dx;
        cxy += dx * dy;
        cyy += dy * dy;
    }
    let n = mf - 1.0;
    Ok(Moments {
        mean: Vec2::new(mx as f32, my as f32),
        cov: Sym2::new((cxx / n) as f32, (cxy / n) as f32, (cyy / n) as f32),
    })
}

/// Covariance hygiene (DESIGN §1.2): returns the symmetrized matrix, or an error naming the
/// pedestrian and step when an entry is non-finite or out of range, a variance is negative, or
/// `det Σ < −PSD_TOLERANCE·tr(Σ)²`.
///
/// `xy` and `yx` are the two off-diagonal entries as given; the result uses their mean.
pub fn check_covariance(
    xx: f32,
    xy: f32,
    yx: f32,
    yy: f32,
    pedestrian: u32,
    step: usize,
) -> Result<Sym2, InputError> {
    let all = [xx, xy, yx, yy];
    if all.iter().any(|v| !v.is_finite()) {
        return Err(InputError::NonFiniteForecast { pedestrian, step });
    }
    if all.iter().any(|v| libm::fabsf(*v) > MAX_MAGNITUDE) {
        return Err(InputError::OutOfRange {
            field: "forecast.cov",
        });
    }
    let s = Sym2::new(xx, 0.5 * (xy + yx), yy);
    let tr = s.trace();
    if s.xx < 0.0 || s.yy < 0.0 || s.det() < -PSD_TOLERANCE * tr * tr {
        return Err(InputError::NotPositiveSemidefinite { pedestrian, step });
    }
    Ok(s)
}

/// Checks one pedestrian's moments: finite, in range, PSD (see [`check_covariance`]).
pub fn check_moments(m: &Moments, pedestrian: u32, step: usize) -> Result<Moments, InputError> {
    if !m.mean.is_finite() {
        return Err(InputError::NonFiniteForecast { pedestrian, step });
    }
    if m.mean.max_abs() > MAX_MAGNITUDE {
        return Err(InputError::OutOfRange {
            field: "forecast.mean",
        });
    }
    let cov = check_covariance(m.cov.xx, m.cov.xy, m.cov.xy, m.cov.yy, pedestrian, step)?;
    Ok(Moments { mean: m.mean, cov })
}

/// Moments at time `τ` after the forecast was made, by linear interpolation in time on the
/// forecast grid (DESIGN §1.2):
///
/// node 0 is `(origin, 0)` at `τ = 0` (the observed position, no uncertainty), node `j ≥ 1` is
/// `forecast[j−1]` at `τ = j·Δt_pred`; for `τ_j ≤ τ ≤ τ_{j+1}` with `w = (τ − τ_j)/Δt_pred`,
/// `μ(τ) = (1−w) μ_j + w μ_{j+1}` and `Σ(τ) = (1−w) Σ_j + w Σ_{j+1}` (entry by entry: a convex
/// combination of PSD matrices is PSD). Past the last node the last step is held; the second
/// return value is `true` then, so the caller can report a forecast shorter than the horizon.
pub fn interpolate(origin: Vec2, forecast: &[Moments], dt_pred: f32, tau: f32) -> (Moments, bool) {
    let start = Moments {
        mean: origin,
        cov: Sym2::ZERO,
    };
    let h = forecast.len();
    let node = |j: usize| {
        if j == 0 {
            start
        } else {
            forecast.get(j - 1).copied().unwrap_or(start)
        }
    };
    let s = if tau > 0.0 { tau / dt_pred } else { 0.0 };
    if h == 0 || !(s < h as f32) {
        return (node(h), tau > 0.0 && (h == 0 || s > h as f32));
    }
    let j = libm::floorf(s) as usize;
    let w = s - j as f32;
    let (a, b) = (node(j), node(j + 1));
    (
        Moments {
            mean: Vec2::lerp(a.mean, b.mean, w),
            cov: Sym2::lerp(a.cov, b.cov, w),
        },
        false,
    )
}

/// Moments of up to `P` pedestrians at each of the controller's `K` planning steps, in fixed
/// storage (`P·K` entries, no allocation).
///
/// Entry `[i][k]` is pedestrian `i` at time `(k+1)·Δt` after now, i.e. at the planned robot
/// position `p[k+1]`. Every entry is validated when pushed, so the controller never sees an
/// invalid forecast.
#[derive(Clone, Debug)]
pub struct Predictions<const P: usize, const K: usize> {
    len: usize,
    ids: [u32; P],
    steps: [[Moments; K]; P],
    held: usize,
}

impl<const P: usize, const K: usize> Default for Predictions<P, K> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const P: usize, const K: usize> Predictions<P, K> {
    /// An empty set.
    pub const fn new() -> Self {
        Self {
            len: 0,
            ids: [0; P],
            steps: [[Moments {
                mean: Vec2::ZERO,
                cov: Sym2::ZERO,
            }; K]; P],
            held: 0,
        }
    }

    /// Removes all pedestrians.
    pub fn clear(&mut self) {
        self.len = 0;
        self.held = 0;
    }

    /// Number of pedestrians held.
    pub fn len(&self) -> usize {
        self.len
    }

    /// `true` when no pedestrian is held.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Pedestrian `i`'s identifier and its `K` moments, if `i < len()`.
    pub fn get(&self, i: usize) -> Option<(u32, &[Moments; K])> {
        if i < self.len {
            Some((self.ids[i], &self.steps[i]))
        } else {
            None
        }
    }

    /// The held moments, one array of `K` steps per pedestrian.
    pub fn steps(&self) -> &[[Moments; K]] {
        &self.steps[..self.len]
    }

    /// How many pushed forecasts ended before the horizon and were held at their last step.
    pub fn held_forecasts(&self) -> usize {
        self.held
    }

    /// Adds a pedestrian whose moments are already on the controller grid (`K` steps).
    ///
    /// Errors: [`InputError::CapacityExceeded`] when `P` pedestrians are held, or the first
    /// invalid entry (see [`check_moments`]); nothing is added on error.
    pub fn push(&mut self, id: u32, steps: &[Moments; K]) -> Result<(), InputError> {
        if self.len >= P {
            return Err(InputError::CapacityExceeded {
                field: "pedestrians",
                capacity: P,
            });
        }
        let slot = &mut self.steps[self.len];
        for (k, (dst, src)) in slot.iter_mut().zip(steps.iter()).enumerate() {
            *dst = check_moments(src, id, k)?;
        }
        self.ids[self.len] = id;
        self.len += 1;
        Ok(())
    }

    /// Adds a pedestrian from a forecast on its own grid, interpolated onto the controller grid
    /// with [`interpolate`]: entry `k` is at `τ = age + (k+1)·dt` after the forecast was made.
    ///
    /// `origin` is the position observed when the forecast was made, `forecast[j]` the moments
    /// at `(j+1)·dt_pred`, `age ≥ 0` the time since the forecast was made. Returns whether the
    /// forecast had to be held past its end (also counted in [`Self::held_forecasts`]).
    pub fn push_forecast(
        &mut self,
        id: u32,
        origin: Vec2,
        forecast: &[Moments],
        dt_pred: f32,
        age: f32,
        dt: f32,
    ) -> Result<bool, InputError> {
        if self.len >= P {
            return Err(InputError::CapacityExceeded {
                field: "pedestrians",
                capacity: P,
            });
        }
        crate::error::check_point(origin, "forecast.origin")?;
        if !(dt_pred > 0.0 && dt_pred.is_finite()) {
            return Err(InputError::InvalidConfig { field: "dt_pred" });
        }
        if !(dt > 0.0 && dt.is_finite()) {
            return Err(InputError::InvalidConfig { field: "dt" });
        }
        if !(age >= 0.0 && age.is_finite()) {
            return Err(InputError::InvalidConfig { field: "age" });
        }
        for (j, m) in forecast.iter().enumerate() {
            check_moments(m, id, j)?;
        }
        let mut held = false;
        let slot = &mut self.steps[self.len];
        for (k, dst) in slot.iter_mut().enumerate() {
            let tau = age + (k + 1) as f32 * dt;
            let (m, h) = interpolate(origin, forecast, dt_pred, tau);
            held |= h;
            // Re-symmetrize and re-check: interpolation of valid matrices is valid, but the
            // check is cheap and keeps the invariant local.
            *dst = check_moments(&m, id, k)?;
        }
        self.ids[self.len] = id;
        self.len += 1;
        if held {
            self.held += 1;
        }
        Ok(held)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sample_moments_match_two_pass_f64() {
        let pts = [
            (1.0, 2.0),
            (2.0, 0.5),
            (-0.5, 1.5),
            (3.0, 3.0),
            (0.25, -1.0),
        ];
        let s: [Vec2; 5] = pts.map(|(x, y)| Vec2::new(x as f32, y as f32));
        let m = sample_moments(&s).unwrap();
        let n = pts.len() as f64;
        let mx = pts.iter().map(|p| p.0).sum::<f64>() / n;
        let my = pts.iter().map(|p| p.1).sum::<f64>() / n;
        let cxx = pts.iter().map(|p| (p.0 - mx) * (p.0 - mx)).sum::<f64>() / (n - 1.0);
        let cxy = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f64>() / (n - 1.0);
        let cyy = pts.iter().map(|p| (p.1 - my) * (p.1 - my)).sum::<f64>() / (n - 1.0);
        for (got, want) in [
            (m.mean.x, mx),
            (m.mean.y, my),
            (m.cov.xx, cxx),
            (m.cov.xy, cxy),
            (m.cov.yy, cyy),
        ] {
            assert!((f64::from(got) - want).abs() < 1e-6, "{got} vs {want}");
        }
        // Hand value: two samples (0,0), (2,0): mean (1,0), unbiased var 2.
        let two = sample_moments(&[Vec2::ZERO, Vec2::new(2.0, 0.0)]).unwrap();
        assert_eq!(two.cov, Sym2::new(2.0, 0.0, 0.0));
    }

    #[test]
    fn sample_moments_reject_bad_input() {
        assert_eq!(
            sample_moments(&[Vec2::ZERO]),
            Err(InputError::TooFewSamples { samples: 1 })
        );
        assert_eq!(
            sample_moments(&[]),
            Err(InputError::TooFewSamples { samples: 0 })
        );
        assert_eq!(
            sample_moments(&[Vec2::ZERO, Vec2::new(f32::NAN, 0.0)]),
            Err(InputError::NonFinite {
                field: "forecast.samples"
            })
        );
    }

    #[test]
    fn covariance_hygiene() {
        assert_eq!(
            check_covariance(1.0, 0.2, 0.4, 2.0, 3, 4),
            Ok(Sym2::new(1.0, 0.3, 2.0))
        );
        assert_eq!(
            check_covariance(-0.1, 0.0, 0.0, 1.0, 3, 4),
            Err(InputError::NotPositiveSemidefinite {
                pedestrian: 3,
                step: 4
            })
        );
        // det = 1 − 4 < 0.
        assert_eq!(
            check_covariance(1.0, 2.0, 2.0, 1.0, 9, 0),
            Err(InputError::NotPositiveSemidefinite {
                pedestrian: 9,
                step: 0
            })
        );
        assert_eq!(
            check_covariance(1.0, f32::INFINITY, 0.0, 1.0, 1, 2),
            Err(InputError::NonFiniteForecast {
                pedestrian: 1,
                step: 2
            })
        );
        // Exactly singular (rank one) is accepted.
        assert!(check_covariance(1.0, 1.0, 1.0, 1.0, 0, 0).is_ok());
    }

    #[test]
    fn interpolation_on_the_control_grid() {
        let f = [
            Moments {
                mean: Vec2::new(0.4, 0.0),
                cov: Sym2::isotropic(0.04),
            },
            Moments {
                mean: Vec2::new(0.8, 0.4),
                cov: Sym2::new(0.08, 0.02, 0.08),
            },
        ];
        let o = Vec2::new(0.0, 0.0);
        // τ = 0.1: a quarter of the way from the origin (zero covariance) to step 1.
        let (m, held) = interpolate(o, &f, 0.4, 0.1);
        assert!(!held);
        assert!((m.mean.x - 0.1).abs() < 1e-6 && m.mean.y.abs() < 1e-6);
        assert!((m.cov.xx - 0.01).abs() < 1e-6 && m.cov.xy.abs() < 1e-7);
        // τ = 0.6: half way between steps 1 and 2.
        let (m, _) = interpolate(o, &f, 0.4, 0.6);
        assert!((m.mean.x - 0.6).abs() < 1e-6 && (m.mean.y - 0.2).abs() < 1e-6);
        assert!((m.cov.xx - 0.06).abs() < 1e-6 && (m.cov.xy - 0.01).abs() < 1e-6);
        // τ = 1.0 is past the last step (0.8 s): held, and reported.
        let (m, held) = interpolate(o, &f, 0.4, 1.0);
        assert!(held && m == f[1]);
        // Exactly at the last node is not "held".
        assert!(!interpolate(o, &f, 0.4, 0.8).1);
    }

    #[test]
    fn predictions_push_forecast_and_capacity() {
        let mut p = Predictions::<1, 8>::new();
        let f = [Moments {
            mean: Vec2::new(0.4, 0.0),
            cov: Sym2::isotropic(0.04),
        }];
        // Age 0.2 s: entry k is at τ = 0.2 + 0.1(k+1); forecast ends at 0.4 s → held.
        assert_eq!(p.push_forecast(5, Vec2::ZERO, &f, 0.4, 0.2, 0.1), Ok(true));
        let (id, steps) = p.get(0).unwrap();
        assert_eq!(id, 5);
        assert!((steps[0].mean.x - 0.3).abs() < 1e-6);
        assert!((steps[0].cov.xx - 0.03).abs() < 1e-6);
        assert_eq!(steps[7].mean, f[0].mean);
        assert_eq!(p.held_forecasts(), 1);
        assert_eq!(
            p.push_forecast(6, Vec2::ZERO, &f, 0.4, 0.0, 0.1),
            Err(InputError::CapacityExceeded {
                field: "pedestrians",
                capacity: 1
            })
        );
        let mut q = Predictions::<2, 2>::new();
        let bad = [Moments {
            mean: Vec2::ZERO,
            cov: Sym2::new(1.0, 2.0, 1.0),
        }; 2];
        assert_eq!(
            q.push(8, &bad),
            Err(InputError::NotPositiveSemidefinite {
                pedestrian: 8,
                step: 0
            })
        );
        assert!(q.is_empty());
    }
}
