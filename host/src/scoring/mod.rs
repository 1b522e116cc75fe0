//! Scoring rules for probabilistic forecasts, one home for each: best-of-N ADE/FDE, the energy
//! score and its spread-scaled variant (a proper score), the sample moments, the Mahalanobis
//! distance and the coverage a right Gaussian forecast has (Hotelling's T²). [`check`] holds the
//! per-step accumulators of the closed loop's forecast check. Utilities: no import from the
//! crate.

pub mod check;

pub use check::{ForecastCheck, StepSums};

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

/// Best-of-N `(ADE, FDE)` over the first `h` steps of `samples` against `truth`.
pub fn best_of(samples: &[Vec<[f64; 2]>], truth: &[[f64; 2]], h: usize) -> (f64, f64) {
    let mut best = (f64::INFINITY, f64::INFINITY);
    for s in samples {
        let ade = (0..h).map(|k| dist(s[k], truth[k])).sum::<f64>() / h as f64;
        best.0 = best.0.min(ade);
        best.1 = best.1.min(dist(s[h - 1], truth[h - 1]));
    }
    best
}

/// The energy score of an `M`-sample path forecast against the truth, the paths' positions at
/// the steps `steps` (0-based indices into each sample; `truth(h)` the true position at step
/// `h`) stacked into vectors of `2·|steps|` coordinates (Gneiting & Raftery 2007, JASA 102(477), eq. 22 with
/// β = 1; the "fair" ensemble estimator, unbiased for the score of the distribution the
/// samples come from):
///
/// ```text
/// ES = (1/M) Σₘ ‖xₘ − y‖ − 1/(2M(M−1)) Σ_{m≠m'} ‖xₘ − xₘ'‖      (m)
/// ```
///
/// Strictly proper: its expectation over the truth is lowest when the forecast distribution is
/// the truth's. Lower is better; over one step it is the 2-D analogue of the CRPS (and in 1-D,
/// the CRPS). `NaN` for fewer than 2 samples, an empty range, or a sample shorter than the
/// range. The same as [`energy_scores_by_spread`] at the factor 1.
pub fn energy_score(
    samples: &[Vec<[f64; 2]>],
    steps: std::ops::Range<usize>,
    truth: impl Fn(usize) -> [f64; 2],
) -> f64 {
    energy_scores_by_spread(samples, steps, truth, &[1.0])[0]
}

/// Spread factors of the proper-score calibration ([`energy_scores_by_spread`],
/// [`crate::forecast_eval::Accuracy::energy10_by_spread`]): `2^(i/4)`, `i = −4 … 6`, that is 0.5 … 2.83 in steps of
/// about 19 %.
pub const SPREAD_GRID: [f64; 11] = [
    0.5,
    0.594_603_557_501_360_6,
    std::f64::consts::FRAC_1_SQRT_2,
    0.840_896_415_253_714_5,
    1.0,
    1.189_207_115_002_721,
    std::f64::consts::SQRT_2,
    1.681_792_830_507_429,
    2.0,
    2.378_414_230_005_442,
    2.0 * std::f64::consts::SQRT_2,
];

/// The index of the factor 1 in [`SPREAD_GRID`].
pub const SPREAD_UNSCALED: usize = 4;

const _: () = assert!(SPREAD_GRID[SPREAD_UNSCALED] == 1.0);

/// [`energy_score`] of the forecast with its spread scaled by each factor `s` of `scales`, the
/// samples moved about their per-step mean as `drcc eval --spread-scale` does
/// ([`crate::predict::scale_spread`], eq. S1: `x'ₘ = x̄ + s·(xₘ − x̄)`). Since
/// `‖x'ₘ − x'ₘ'‖ = s‖xₘ − xₘ'‖`, the pairwise sum is computed once:
///
/// ```text
/// ES(s) = (1/M) Σₘ ‖x̄ + s(xₘ − x̄) − y‖ − s/(2M(M−1)) Σ_{m≠m'} ‖xₘ − xₘ'‖          (ES-S)
/// ```
///
/// The factor with the lowest mean score over many forecasts is the spread a proper score asks
/// for: above 1, the forecast is too narrow; below 1, too wide. At a factor of exactly 1 the
/// samples are used as they are (no rounding through the mean). Every entry is `NaN` in the
/// cases [`energy_score`] is.
pub fn energy_scores_by_spread(
    samples: &[Vec<[f64; 2]>],
    steps: std::ops::Range<usize>,
    truth: impl Fn(usize) -> [f64; 2],
    scales: &[f64],
) -> Vec<f64> {
    let m = samples.len();
    if m < 2 || steps.is_empty() || samples.iter().any(|x| x.len() < steps.end) {
        return vec![f64::NAN; scales.len()];
    }
    let norm = |a: &dyn Fn(usize) -> [f64; 2], b: &dyn Fn(usize) -> [f64; 2]| -> f64 {
        steps
            .clone()
            .map(|h| {
                let (p, q) = (a(h), b(h));
                (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)
            })
            .sum::<f64>()
            .sqrt()
    };
    let mut between = 0.0;
    for (i, a) in samples.iter().enumerate() {
        for b in &samples[i + 1..] {
            between += norm(&|h| a[h], &|h| b[h]);
        }
    }
    // Σ over ordered pairs m ≠ m' is twice the sum over i < j.
    let between = between / (m * (m - 1)) as f64;
    // The per-step means of the scored steps (`mean[h − steps.start]`).
    let mean: Vec<[f64; 2]> = steps
        .clone()
        .map(|h| {
            let sum = samples
                .iter()
                .fold([0.0; 2], |a, x| [a[0] + x[h][0], a[1] + x[h][1]]);
            [sum[0] / m as f64, sum[1] / m as f64]
        })
        .collect();
    scales
        .iter()
        .map(|&s| {
            let to_truth: f64 = if s == 1.0 {
                samples.iter().map(|x| norm(&|h| x[h], &truth)).sum::<f64>()
            } else {
                let moved = |x: &[[f64; 2]], h: usize| {
                    let c = mean[h - steps.start];
                    [c[0] + s * (x[h][0] - c[0]), c[1] + s * (x[h][1] - c[1])]
                };
                samples
                    .iter()
                    .map(|x| norm(&|h| moved(x, h), &truth))
                    .sum::<f64>()
            };
            to_truth / m as f64 - s * between
        })
        .collect()
}

/// The factor of `grid` with the lowest finite `score` (the first on a tie), and whether it lies
/// on the grid's edge (the best factor may then be beyond it). `None` when no score is finite
/// or the lengths differ.
pub fn best_spread(grid: &[f64], score: &[f64]) -> Option<(f64, bool)> {
    if grid.len() != score.len() {
        return None;
    }
    let (i, _) = score
        .iter()
        .enumerate()
        .filter(|(_, v)| v.is_finite())
        .fold(None, |best: Option<(usize, f64)>, (i, &v)| match best {
            Some((_, b)) if b <= v => best,
            _ => Some((i, v)),
        })?;
    Some((grid[i], i == 0 || i + 1 == grid.len()))
}

/// Sample mean `μ̂ = (1/M) Σ xₘ` and unbiased sample covariance
/// `Σ̂ = 1/(M−1) Σ (xₘ − μ̂)(xₘ − μ̂)ᵀ` as `[xx, xy, yy]` (`1/max(M−1, 1)`).
pub fn sample_mean_cov(pts: &[[f64; 2]]) -> ([f64; 2], [f64; 3]) {
    let m = pts.len() as f64;
    let mu = pts
        .iter()
        .fold([0.0; 2], |a, p| [a[0] + p[0] / m, a[1] + p[1] / m]);
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for p in pts {
        let d = [p[0] - mu[0], p[1] - mu[1]];
        sxx += d[0] * d[0];
        sxy += d[0] * d[1];
        syy += d[1] * d[1];
    }
    let k = 1.0 / (m - 1.0).max(1.0);
    (mu, [sxx * k, sxy * k, syy * k])
}

/// How often the truth falls inside the `c`-σ ellipse of `m` samples' mean and unbiased
/// covariance when forecast and truth are draws of the same 2-D Gaussian. By Hotelling's T²,
/// `m/(m+1) · d² ~ 2(m−1)/(m−2) · F(2, m−2)`, and `P(F(2, n) ≤ f) = 1 − (1 + 2f/n)^{−n/2}`:
///
/// ```text
/// P(d² ≤ c²) = 1 − (1 + c²·m/((m+1)(m−1)))^{−(m−2)/2}     → 1 − e^{−c²/2} as m → ∞
/// ```
///
/// (0.368 and 0.827 at 1 σ and 2 σ for `m = 30`). `NaN` for `m < 3`, where the sample
/// covariance is singular.
pub fn gaussian_coverage(c: f64, m: f64) -> f64 {
    if m.is_nan() || m < 3.0 {
        return f64::NAN;
    }
    if m.is_infinite() {
        return 1.0 - (-c * c / 2.0).exp();
    }
    1.0 - (1.0 + c * c * m / ((m + 1.0) * (m - 1.0))).powf(-(m - 2.0) / 2.0)
}

/// Squared Mahalanobis distance `(x − μ)ᵀ Σ⁻¹ (x − μ)` (`∞` when `Σ` is singular and `x` is off
/// the mean, 0 on it).
pub fn mahalanobis2_of(mu: [f64; 2], cov: [f64; 3], x: [f64; 2]) -> f64 {
    let [sxx, sxy, syy] = cov;
    let det = sxx * syy - sxy * sxy;
    let e = [x[0] - mu[0], x[1] - mu[1]];
    if det <= 1e-18 * (sxx + syy).powi(2).max(1e-300) {
        return if e[0].abs() + e[1].abs() < 1e-12 {
            0.0
        } else {
            f64::INFINITY
        };
    }
    (syy * e[0] * e[0] - 2.0 * sxy * e[0] * e[1] + sxx * e[1] * e[1]) / det
}

/// Squared Mahalanobis distance of `x` from the sample mean of `pts` under their unbiased
/// sample covariance ([`sample_mean_cov`], [`mahalanobis2_of`]).
pub fn mahalanobis2(pts: &[[f64; 2]], x: [f64; 2]) -> f64 {
    let (mu, cov) = sample_mean_cov(pts);
    mahalanobis2_of(mu, cov, x)
}

/// A best spread factor ([`best_spread`]) in reports: `1.68`, or `≥ 2.83` / `≤ 0.50` when it is
/// at the grid's edge and the best may lie beyond.
pub fn spread_factor_label(factor: f64, at_edge: bool) -> String {
    let edge = match (at_edge, factor > 1.0) {
        (false, _) => "",
        (true, true) => "≥ ",
        (true, false) => "≤ ",
    };
    format!("{edge}{factor:.2}")
}
