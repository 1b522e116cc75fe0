//! Summary statistics of the evaluation: means and population standard deviations, timing
//! summaries (median, p99, max), cluster-robust standard errors and the exact McNemar test.
//! Utilities: no import from the crate.

use serde::{Deserialize, Serialize};

/// Summary of a set of timings (ms).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TimeStats {
    /// Number of control updates.
    pub n: usize,
    /// Mean.
    pub mean: f64,
    /// Standard deviation (population).
    pub std: f64,
    /// Median (nearest rank, the lower of the two middle values).
    #[serde(default)]
    pub median: f64,
    /// 99th percentile (nearest rank).
    pub p99: f64,
    /// Maximum.
    pub max: f64,
}

impl TimeStats {
    /// Stats of `v`.
    pub fn of(v: &[f64]) -> Self {
        if v.is_empty() {
            return Self::default();
        }
        let (mean, std) = mean_std(v);
        let mut s = v.to_vec();
        s.sort_by(f64::total_cmp);
        let rank = ((0.99 * s.len() as f64).ceil() as usize).clamp(1, s.len());
        Self {
            n: v.len(),
            mean,
            std,
            median: s[(s.len() - 1) / 2],
            p99: s[rank - 1],
            max: s[s.len() - 1],
        }
    }
}

/// Mean and population standard deviation.
pub fn mean_std(v: &[f64]) -> (f64, f64) {
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / n;
    (m, var.sqrt())
}

/// Mean of `values` and its standard error when the values come in correlated clusters
/// (`cluster[i]` is value `i`'s): the cluster-robust ("sandwich") variance
///
/// ```text
/// d̄ = Σᵢ dᵢ / N,   Var(d̄) = C/(C − 1) · Σ_c (Σ_{i∈c} (dᵢ − d̄))² / N²
/// ```
///
/// with `C` clusters; for one value per cluster it is the usual `s²/N`. Returns `(d̄, SE, C)`;
/// the SE is NaN with fewer than two clusters.
pub fn clustered_mean_se(values: &[f64], cluster: &[usize]) -> (f64, f64, usize) {
    let n = values.len().min(cluster.len());
    if n == 0 {
        return (f64::NAN, f64::NAN, 0);
    }
    let mean = values[..n].iter().sum::<f64>() / n as f64;
    // Per cluster, the sum of deviations from the mean (in cluster order: deterministic).
    let mut sums: std::collections::BTreeMap<usize, f64> = std::collections::BTreeMap::new();
    for (&v, &c) in values[..n].iter().zip(&cluster[..n]) {
        *sums.entry(c).or_insert(0.0) += v - mean;
    }
    let k = sums.len();
    if k < 2 {
        return (mean, f64::NAN, k);
    }
    let ss: f64 = sums.values().map(|s| s * s).sum();
    let var = k as f64 / (k - 1) as f64 * ss / (n as f64 * n as f64);
    (mean, var.sqrt(), k)
}

/// Exact two-sided McNemar test: with `b` and `c` the runs where only one of two methods
/// collides, `p = min(1, 2·P(X ≤ min(b, c)))`, `X ~ Bin(b + c, ½)`; 1 when `b + c = 0`. Below
/// 0.05, a split as uneven as this one is unlikely if both methods were equally safe.
pub fn mcnemar_exact(b: usize, c: usize) -> f64 {
    let n = b + c;
    let ln_half_n = -(n as f64) * std::f64::consts::LN_2;
    // ln C(n, i), accumulated: C(n, i) = C(n, i − 1)·(n − i + 1)/i.
    let mut ln_choose = 0.0;
    let mut tail = 0.0;
    for i in 0..=b.min(c) {
        if i > 0 {
            ln_choose += ((n - i + 1) as f64).ln() - (i as f64).ln();
        }
        tail += (ln_choose + ln_half_n).exp();
    }
    (2.0 * tail).min(1.0)
}

#[cfg(test)]
mod tests {
    use super::clustered_mean_se;

    #[test]
    fn the_clustered_standard_error_matches_hand_computation() {
        // Two pedestrians with two windows each: mean 4, cluster sums of deviations −5 and +5,
        // Var = 2/(2 − 1) · 50 / 4² = 6.25, SE = 2.5; the order of the windows does not matter.
        let (m, se, k) = clustered_mean_se(&[1.0, 2.0, 3.0, 10.0], &[0, 0, 1, 1]);
        assert_eq!((m, se, k), (4.0, 2.5, 2));
        let (m, se, k) = clustered_mean_se(&[1.0, 3.0, 2.0, 10.0], &[7, 9, 7, 9]);
        assert_eq!((m, se, k), (4.0, 2.5, 2));
        // One window per pedestrian: the usual s/√n, with s the (n − 1) sample deviation.
        let v = [0.3, -1.2, 2.5, 0.7, 0.1];
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        let s2 = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
        let (m, se, k) = clustered_mean_se(&v, &[0, 1, 2, 3, 4]);
        assert!((m - mean).abs() < 1e-15 && (se - (s2 / n).sqrt()).abs() < 1e-15 && k == 5);
        // A single pedestrian gives no error estimate; no window, no mean.
        assert!(clustered_mean_se(&v, &[3; 5]).1.is_nan());
        assert!(clustered_mean_se(&[], &[]).0.is_nan());
    }
}
