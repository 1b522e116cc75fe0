//! The closed loop's forecast check: per-step sums of how the forecasts given to the controller
//! compare with what the pedestrians then did (RMSE, spread, ellipse coverage, energy score and
//! the spread it asks for). Runs, scenes and shard files add up.

use serde::{Deserialize, Serialize};

use super::{
    SPREAD_GRID, SPREAD_UNSCALED, best_spread, energy_scores_by_spread, gaussian_coverage,
    mahalanobis2_of, sample_mean_cov,
};

/// How the forecasts given to the controller during a run compare with what the pedestrians then
/// did. The replayed crowd does not react to the robot, so its recorded future is the truth.
/// The sums are per forecast step `h` (index `h − 1`). They pool every forecast made in the run,
/// over the pedestrians still recorded at `t_forecast + h·Δt_pred`. Runs and scenes add up
/// ([`ForecastCheck::merge`]).
///
/// With `μ̂, Σ̂` the sample mean and unbiased covariance
/// ([`super::sample_mean_cov`]) and `x` the recorded position:
///
/// ```text
/// RMSE_h   = √( Σ |x − μ̂|² / n_h )           error of the mean the constraint is built on
/// spread_h = √( Σ tr Σ̂ / n_h )               the spread it sees
/// cover_h(c) = #{ (x − μ̂)ᵀ Σ̂⁻¹ (x − μ̂) ≤ c² } / n_h     c-σ ellipse coverage
/// ES_h     = Σ ES(samples at h, x) / n_h     energy score, a proper score
/// ```
///
/// (`ES` of [`super::energy_score`]: lower is better, lowest in expectation for
/// the truth's own distribution, so it ranks forecasts without favouring wide or narrow ones).
///
/// A Gaussian forecast of `M` samples with the right moments has `spread = RMSE·√(M/(M+1))`.
/// It covers `1 − e^{−c²/2}` with its true covariance (39.3 % at 1 σ, 86.5 % at 2 σ), but with
/// its sample covariance only 36.8 % and 82.7 % for `M = 30`
/// ([`super::gaussian_coverage`], Hotelling's T²).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ForecastCheck {
    /// Forecasts of pedestrians observed at least twice (a velocity is known).
    pub tracked: StepSums,
    /// Forecasts of pedestrians seen for the first time (one position, no velocity).
    pub first_seen: StepSums,
}

impl ForecastCheck {
    /// Adds one forecast made from `history_len` observed positions ([`StepSums::add`]).
    pub fn add(
        &mut self,
        history_len: usize,
        samples: &[Vec<[f64; 2]>],
        truth: impl Fn(usize) -> Option<[f64; 2]>,
    ) {
        if history_len >= 2 {
            self.tracked.add(samples, truth);
        } else {
            self.first_seen.add(samples, truth);
        }
    }

    /// Adds another run's (or scene's) sums.
    pub fn merge(&mut self, other: &Self) {
        self.tracked.merge(&other.tracked);
        self.first_seen.merge(&other.first_seen);
    }

    /// [`StepSums::check`] of both groups, the error naming the group.
    pub fn check(&self) -> Result<(), SumsError> {
        let within = |group, r: Result<(), SumsError>| {
            r.map_err(|e| SumsError::In {
                group,
                source: Box::new(e),
            })
        };
        within("tracked", self.tracked.check())?;
        within("first_seen", self.first_seen.check())
    }
}

/// The sums of [`ForecastCheck`] for one group of forecasts, per forecast step.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StepSums {
    /// Forecasts added.
    #[serde(default)]
    pub forecasts: u64,
    /// Their samples, summed (the mean sample count sets the Gaussian reference,
    /// [`super::gaussian_coverage`]).
    #[serde(default)]
    pub samples: u64,
    /// Forecasts compared at each step.
    pub n: Vec<u64>,
    /// `Σ |x − μ̂|²` (m²).
    pub err2: Vec<f64>,
    /// `Σ tr Σ̂` (m²).
    pub spread2: Vec<f64>,
    /// Forecasts with the truth inside the 1-σ ellipse.
    pub inside1: Vec<u64>,
    /// Forecasts with the truth inside the 2-σ ellipse.
    pub inside2: Vec<u64>,
    /// `Σ ES` (m): the energy score of the step's position
    /// ([`super::energy_score`], a proper score; absent in files written before
    /// it was added, then empty).
    #[serde(default)]
    pub energy: Vec<f64>,
    /// Forecasts summed in `energy` at each step (fewer than `n` once sums from such a file
    /// are merged in; then the step has no energy score).
    #[serde(default)]
    pub energy_n: Vec<u64>,
    /// Per step, `Σ ES` with the spread scaled by each factor of
    /// [`super::SPREAD_GRID`] (m, eq. ES-S of
    /// [`super::energy_scores_by_spread`]; absent in files written before it was
    /// added, then empty).
    #[serde(default)]
    pub energy_by_spread: Vec<Vec<f64>>,
    /// Forecasts summed in `energy_by_spread` at each step (as `energy_n`).
    #[serde(default)]
    pub energy_by_spread_n: Vec<u64>,
}

impl StepSums {
    fn grow(&mut self, steps: usize) {
        if self.n.len() < steps {
            self.n.resize(steps, 0);
            self.err2.resize(steps, 0.0);
            self.spread2.resize(steps, 0.0);
            self.inside1.resize(steps, 0);
            self.inside2.resize(steps, 0);
        }
        if self.energy.len() < steps {
            self.energy.resize(steps, 0.0);
            self.energy_n.resize(steps, 0);
        }
        if self.energy_by_spread.len() < steps {
            let grid = SPREAD_GRID.len();
            self.energy_by_spread.resize(steps, vec![0.0; grid]);
            self.energy_by_spread_n.resize(steps, 0);
        }
    }

    /// Adds one forecast (`samples[m][h]`, every sample of the same length) against `truth(h)`,
    /// the recorded position at step `h + 1` (`None` once the pedestrian has left).
    pub fn add(&mut self, samples: &[Vec<[f64; 2]>], truth: impl Fn(usize) -> Option<[f64; 2]>) {
        let steps = samples.first().map_or(0, Vec::len);
        if samples.len() < 2 {
            return;
        }
        self.grow(steps);
        self.forecasts += 1;
        self.samples += samples.len() as u64;
        let mut pts = Vec::with_capacity(samples.len());
        for h in 0..steps {
            let Some(x) = truth(h) else { break };
            pts.clear();
            pts.extend(samples.iter().map(|s| s[h]));
            let (mu, cov) = sample_mean_cov(&pts);
            let d2 = mahalanobis2_of(mu, cov, x);
            self.n[h] += 1;
            self.err2[h] += (x[0] - mu[0]).powi(2) + (x[1] - mu[1]).powi(2);
            self.spread2[h] += cov[0] + cov[2];
            self.inside1[h] += u64::from(d2 <= 1.0);
            self.inside2[h] += u64::from(d2 <= 4.0);
            let by_spread = energy_scores_by_spread(samples, h..h + 1, |_| x, &SPREAD_GRID);
            self.energy[h] += by_spread[SPREAD_UNSCALED];
            self.energy_n[h] += 1;
            for (a, e) in self.energy_by_spread[h].iter_mut().zip(&by_spread) {
                *a += e;
            }
            self.energy_by_spread_n[h] += 1;
        }
    }

    /// Adds another group's sums. Never panics on sums that do not fit together (a damaged
    /// file; [`Self::check`] finds them): a step that one of `other`'s vectors lacks adds
    /// nothing there, and steps beyond `n` have no forecasts, so they report nothing.
    pub fn merge(&mut self, other: &Self) {
        self.grow(
            other
                .n
                .len()
                .max(other.energy.len())
                .max(other.energy_by_spread.len()),
        );
        self.forecasts += other.forecasts;
        self.samples += other.samples;
        let f = |v: &[f64], h: usize| v.get(h).copied().unwrap_or(0.0);
        let c = |v: &[u64], h: usize| v.get(h).copied().unwrap_or(0);
        for h in 0..other.n.len() {
            self.n[h] += other.n[h];
            self.err2[h] += f(&other.err2, h);
            self.spread2[h] += f(&other.spread2, h);
            self.inside1[h] += c(&other.inside1, h);
            self.inside2[h] += c(&other.inside2, h);
        }
        for (h, (e, n)) in other.energy.iter().zip(&other.energy_n).enumerate() {
            self.energy[h] += e;
            self.energy_n[h] += n;
        }
        for (h, (e, n)) in other
            .energy_by_spread
            .iter()
            .zip(&other.energy_by_spread_n)
            .enumerate()
        {
            for (a, b) in self.energy_by_spread[h].iter_mut().zip(e) {
                *a += b;
            }
            self.energy_by_spread_n[h] += n;
        }
    }

    /// Checks what a file read back must hold for [`Self::merge`] and the reports: the per-step
    /// vectors of each kind equally long (`n`, `err2`, `spread2`, `inside1`, `inside2`; `energy`
    /// and `energy_n`; `energy_by_spread` and `energy_by_spread_n`), one score per factor of
    /// [`super::SPREAD_GRID`] at every step, counts no larger than `n`, and every
    /// sum finite. The error names the field and the step.
    pub fn check(&self) -> Result<(), SumsError> {
        let steps = self.n.len();
        for (name, len) in [
            ("err2", self.err2.len()),
            ("spread2", self.spread2.len()),
            ("inside1", self.inside1.len()),
            ("inside2", self.inside2.len()),
        ] {
            if len != steps {
                return Err(SumsError::Length {
                    field: name,
                    len,
                    of: "n",
                    steps,
                });
            }
        }
        if self.energy.len() != self.energy_n.len() {
            return Err(SumsError::Length {
                field: "energy",
                len: self.energy.len(),
                of: "energy_n",
                steps: self.energy_n.len(),
            });
        }
        if self.energy_by_spread.len() != self.energy_by_spread_n.len() {
            return Err(SumsError::Length {
                field: "energy_by_spread",
                len: self.energy_by_spread.len(),
                of: "energy_by_spread_n",
                steps: self.energy_by_spread_n.len(),
            });
        }
        let grid = SPREAD_GRID.len();
        for h in 0..steps
            .max(self.energy.len())
            .max(self.energy_by_spread.len())
        {
            let n = self.n.get(h).copied().unwrap_or(0);
            let counts = [
                ("inside1", self.inside1.get(h)),
                ("inside2", self.inside2.get(h)),
                ("energy_n", self.energy_n.get(h)),
                ("energy_by_spread_n", self.energy_by_spread_n.get(h)),
            ];
            if let Some((name, c)) = counts.iter().find(|(_, c)| c.is_some_and(|&c| c > n)) {
                return Err(SumsError::Count {
                    step: h + 1,
                    field: name,
                    count: c.copied().unwrap_or(0),
                    n,
                });
            }
            let sums = [
                ("err2", self.err2.get(h)),
                ("spread2", self.spread2.get(h)),
                ("energy", self.energy.get(h)),
            ];
            if let Some((name, _)) = sums.iter().find(|(_, v)| v.is_some_and(|v| !v.is_finite())) {
                return Err(SumsError::NotFinite {
                    step: h + 1,
                    field: name,
                });
            }
            if let Some(v) = self.energy_by_spread.get(h) {
                if v.len() != grid {
                    return Err(SumsError::Factors {
                        step: h + 1,
                        factors: v.len(),
                        grid,
                    });
                }
                if v.iter().any(|x| !x.is_finite()) {
                    return Err(SumsError::NotFinite {
                        step: h + 1,
                        field: "energy_by_spread",
                    });
                }
            }
        }
        Ok(())
    }

    /// Samples per forecast, on average (`NaN` without forecasts).
    pub fn mean_samples(&self) -> f64 {
        self.samples as f64 / self.forecasts as f64
    }

    /// The 1-σ and 2-σ coverage of a right Gaussian forecast with the mean sample count
    /// (`NaN` without forecasts).
    pub fn reference(&self) -> (f64, f64) {
        let m = self.mean_samples();
        (gaussian_coverage(1.0, m), gaussian_coverage(2.0, m))
    }

    /// The mean energy score at step `h` (1-based, m): `None` without data, or when some of the
    /// step's forecasts come from a file written before the score was added.
    pub fn energy_at(&self, h: usize) -> Option<f64> {
        let i = h.checked_sub(1)?;
        let n = *self.n.get(i).filter(|&&n| n > 0)?;
        (self.energy_n.get(i) == Some(&n)).then(|| self.energy[i] / n as f64)
    }

    /// The spread factor of [`super::SPREAD_GRID`] whose mean energy score at step
    /// `h` (1-based) is lowest, and whether it is at the grid's edge
    /// ([`super::best_spread`]): above 1 the step's forecasts are too narrow for
    /// their errors. `None` as for [`Self::energy_at`].
    pub fn best_spread_at(&self, h: usize) -> Option<(f64, bool)> {
        let i = h.checked_sub(1)?;
        let n = *self.n.get(i).filter(|&&n| n > 0)?;
        if self.energy_by_spread_n.get(i) != Some(&n) {
            return None;
        }
        best_spread(&SPREAD_GRID, self.energy_by_spread.get(i)?)
    }

    /// `(RMSE, spread, 1-σ coverage, 2-σ coverage)` at step `h` (1-based), `None` without data.
    pub fn at(&self, h: usize) -> Option<(f64, f64, f64, f64)> {
        let i = h.checked_sub(1)?;
        let n = *self.n.get(i).filter(|&&n| n > 0)? as f64;
        Some((
            (self.err2[i] / n).sqrt(),
            (self.spread2[i] / n).sqrt(),
            self.inside1[i] as f64 / n,
            self.inside2[i] as f64 / n,
        ))
    }
}

/// Sums read back from a file that do not fit together ([`StepSums::check`]); the field and the
/// (1-based) forecast step it is about.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum SumsError {
    /// Two per-step vectors that must be equally long are not.
    #[error("{field} has {len} steps, {of} has {steps}")]
    Length {
        /// The vector.
        field: &'static str,
        /// Its length.
        len: usize,
        /// The vector it must match.
        of: &'static str,
        /// That one's length.
        steps: usize,
    },
    /// A count larger than the forecasts compared at its step.
    #[error("step {step}: {field} = {count} is more than n = {n}")]
    Count {
        /// Forecast step.
        step: usize,
        /// The count.
        field: &'static str,
        /// Its value.
        count: u64,
        /// Forecasts compared.
        n: u64,
    },
    /// A sum that is not a finite number.
    #[error("step {step}: {field} is not finite")]
    NotFinite {
        /// Forecast step.
        step: usize,
        /// The sum.
        field: &'static str,
    },
    /// A step's spread-scaled scores do not match the grid of factors.
    #[error("step {step}: energy_by_spread has {factors} factors, not {grid}")]
    Factors {
        /// Forecast step.
        step: usize,
        /// Scores found.
        factors: usize,
        /// Factors of the grid.
        grid: usize,
    },
    /// The error of one group of a [`ForecastCheck`].
    #[error("{group}: {source}")]
    In {
        /// `tracked` or `first_seen`.
        group: &'static str,
        /// The group's error.
        source: Box<SumsError>,
    },
}
