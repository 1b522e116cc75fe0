//! The closed loop's forecast check (`drcc_host::scoring::ForecastCheck`): exact sums on a hand-worked case,
//! Hotelling's closed form for Gaussian forecasts, and zero error for the recorded future; the
//! energy score and its spread grid against hand-worked and Gaussian closed forms.

mod common;

use drcc_host::data::SceneName;
use drcc_host::forecasters::PredictorChoice;
use drcc_host::predict::{ForecastSpec, Samples};
use drcc_host::scoring::ForecastCheck;
use drcc_host::scoring::check::SumsError;
use drcc_host::sim::{self, RunSetup};
use rand_core::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;

#[test]
fn hand_worked_sums() {
    // Four samples at step 1: mean (0, 0), unbiased covariance diag(2/3, 2/3), tr = 4/3.
    // Truth (1, 1): |e|² = 2, Mahalanobis² = 2 / (2/3) = 3 (inside 2 σ, not 1 σ).
    // Step 2: the pedestrian has left.
    let samples: Samples = [[-1.0, 0.0], [1.0, 0.0], [0.0, 1.0], [0.0, -1.0]]
        .iter()
        .map(|&p| vec![p, [9.0, 9.0]])
        .collect();
    let mut c = ForecastCheck::default();
    c.add(5, &samples, |h| (h == 0).then_some([1.0, 1.0]));
    assert_eq!(c.tracked.n, vec![1, 0]);
    assert!(c.first_seen.n.is_empty());
    let (rmse, spread, c1, c2) = c.tracked.at(1).unwrap();
    assert!((rmse - 2f64.sqrt()).abs() < 1e-12, "{rmse}");
    assert!((spread - (4.0f64 / 3.0).sqrt()).abs() < 1e-12, "{spread}");
    assert_eq!((c1, c2), (0.0, 1.0));
    // Energy score: distances to the truth √5, 1, 1, √5 (mean (1 + √5)/2); the six pairs
    // 2, √2, √2, √2, √2, 2, each counted twice over the M(M − 1) = 12 ordered pairs and halved.
    let es = (1.0 + 5f64.sqrt()) / 2.0 - (4.0 + 4.0 * 2f64.sqrt()) / 12.0;
    let got = c.tracked.energy_at(1).unwrap();
    assert!((got - es).abs() < 1e-12, "{got} vs {es}");
    assert!(c.tracked.energy_at(2).is_none());
    // With the spread scaled by s about the mean (0, 0) the samples are (±s, 0), (0, ±s):
    // ES(s) = ½(√((1 + s)² + 1) + √((1 − s)² + 1)) − s(1 + √2)/3, lowest on the grid at 2
    // (0.6788, against 0.6828 at 1.68 and 0.6991 at 2.38): the truth, √2 from the mean, is
    // farther out than every sample.
    let closed = |s: f64| {
        0.5 * (((1.0 + s).powi(2) + 1.0).sqrt() + ((1.0 - s).powi(2) + 1.0).sqrt())
            - s * (1.0 + 2f64.sqrt()) / 3.0
    };
    let grid = drcc_host::scoring::SPREAD_GRID;
    for (g, e) in grid.iter().zip(&c.tracked.energy_by_spread[0]) {
        assert!(
            (e - closed(*g)).abs() < 1e-12,
            "s = {g}: {e} vs {}",
            closed(*g)
        );
    }
    let want = grid
        .iter()
        .copied()
        .min_by(|a, b| closed(*a).total_cmp(&closed(*b)))
        .unwrap();
    assert_eq!(c.tracked.best_spread_at(1), Some((want, false)));
    assert_eq!(want, 2.0);
    assert!(c.tracked.best_spread_at(2).is_none());
    assert!(c.tracked.at(2).is_none());
    assert!(c.tracked.at(0).is_none());
    // A first sighting goes to its own group; merging adds counts and keeps the ratios.
    c.add(1, &samples, |h| (h == 0).then_some([0.1, 0.0]));
    assert_eq!(c.first_seen.n, vec![1, 0]);
    let (_, _, c1, _) = c.first_seen.at(1).unwrap();
    assert_eq!(c1, 1.0);
    let mut two = c.clone();
    two.merge(&c);
    assert_eq!(two.tracked.n, vec![2, 0]);
    assert_eq!(two.tracked.at(1), c.tracked.at(1));
    assert_eq!(two.tracked.energy_at(1), c.tracked.energy_at(1));
    // Sums from a file written before the energy score have none, and a merge with them has
    // none either (rather than a mean over part of the forecasts).
    let old = without_fields(&c, &["energy", "energy_n"]);
    assert_eq!(old.tracked.at(1), c.tracked.at(1));
    assert!(old.tracked.energy_at(1).is_none());
    let mut mixed = c.clone();
    mixed.merge(&old);
    assert!(mixed.tracked.energy_at(1).is_none());
    // The same for files written before the scores by spread factor (the previous version's).
    let older = without_fields(&c, &["energy_by_spread", "energy_by_spread_n"]);
    assert_eq!(older.tracked.energy_at(1), c.tracked.energy_at(1));
    assert!(older.tracked.best_spread_at(1).is_none());
    let mut mixed = c.clone();
    mixed.merge(&older);
    assert!(mixed.tracked.energy_at(1).is_some());
    assert!(mixed.tracked.best_spread_at(1).is_none());
    assert_eq!(two.tracked.best_spread_at(1), c.tracked.best_spread_at(1));
    // A hand-edited file whose per-step sums run past its steps merges without a panic, and
    // the extra steps report nothing.
    let mut long: serde_json::Value = serde_json::to_value(&c).unwrap();
    for key in [
        "energy",
        "energy_n",
        "energy_by_spread",
        "energy_by_spread_n",
    ] {
        let v = long["tracked"][key].as_array_mut().unwrap();
        let last = v[v.len() - 1].clone();
        v.extend([last.clone(), last]);
    }
    let long: ForecastCheck = serde_json::from_value(long).unwrap();
    let mut merged = ForecastCheck::default();
    merged.merge(&long);
    assert_eq!(merged.tracked.energy_at(1), c.tracked.energy_at(1));
    assert!(merged.tracked.at(4).is_none() && merged.tracked.best_spread_at(4).is_none());
    // What a file read back must hold (checked by `eval::merge`).
    assert_eq!(c.check(), Ok(()));
    assert_eq!(ForecastCheck::default().check(), Ok(()));
    assert_eq!(old.check(), Ok(()));
    let mut broken = c.clone();
    broken.first_seen.inside2[0] = 5;
    let e = broken.check().unwrap_err();
    assert_eq!(
        e.to_string(),
        "first_seen: step 1: inside2 = 5 is more than n = 1"
    );
    assert_eq!(
        e,
        within(
            "first_seen",
            SumsError::Count {
                step: 1,
                field: "inside2",
                count: 5,
                n: 1
            }
        )
    );
    let mut broken = c.clone();
    broken.tracked.energy[1] = f64::NAN;
    let e = broken.check().unwrap_err();
    assert_eq!(e.to_string(), "tracked: step 2: energy is not finite");
    assert_eq!(
        e,
        within(
            "tracked",
            SumsError::NotFinite {
                step: 2,
                field: "energy"
            }
        )
    );
    let mut broken = c.clone();
    broken.tracked.energy_by_spread[0].pop();
    let e = broken.check().unwrap_err();
    assert_eq!(
        e.to_string(),
        "tracked: step 1: energy_by_spread has 10 factors, not 11"
    );
    assert_eq!(
        e,
        within(
            "tracked",
            SumsError::Factors {
                step: 1,
                factors: 10,
                grid: 11
            }
        )
    );
    let mut broken = c.clone();
    broken.tracked.energy_n.pop();
    let e = broken.check().unwrap_err();
    assert_eq!(e.to_string(), "tracked: energy has 2 steps, energy_n has 1");
    assert_eq!(
        e,
        within(
            "tracked",
            SumsError::Length {
                field: "energy",
                len: 2,
                of: "energy_n",
                steps: 1
            }
        )
    );
    // Fewer than two samples have no covariance and are not counted.
    c.add(5, &samples[..1], |_| Some([0.0, 0.0]));
    assert_eq!(c.tracked.n, vec![1, 0]);
}

/// `c` as read back from a file that lacks `fields` in both groups (written by an older
/// version).
fn without_fields(c: &ForecastCheck, fields: &[&str]) -> ForecastCheck {
    let mut v = serde_json::to_value(c).unwrap();
    for group in ["tracked", "first_seen"] {
        let g = v[group].as_object_mut().unwrap();
        for f in fields {
            assert!(g.remove(*f).is_some(), "{group} has no {f}");
        }
    }
    serde_json::from_value(v).unwrap()
}

#[test]
fn energy_score_hand_worked_and_gaussian_closed_forms() {
    use drcc_host::scoring::energy_score;
    // Three samples at (0, 0), (3, 0), (0, 4) and the truth at the origin: mean distance 7/3,
    // pairwise 3, 4, 5, so ES = 7/3 − (2·12)/(2·3·2) = 1/3.
    let pts: Samples = vec![
        vec![[0.0, 0.0], [0.0, 0.0]],
        vec![[3.0, 0.0], [0.0, 4.0]],
        vec![[0.0, 4.0], [0.0, 0.0]],
    ];
    let es = energy_score(&pts, 0..1, |_| [0.0, 0.0]);
    assert!((es - 1.0 / 3.0).abs() < 1e-12, "{es}");
    // Both steps stacked: distances to the truth 0, 5, 4; pairs 5, 4, √(9 + 16 + 16) = √41.
    let es2 = energy_score(&pts, 0..2, |_| [0.0, 0.0]);
    let want = 9.0 / 3.0 - (9.0 + 41f64.sqrt()) / 6.0;
    assert!((es2 - want).abs() < 1e-12, "{es2} vs {want}");
    // The second step alone: distances 0, 4, 0; pairs 4, 0, 4: ES = 4/3 − 8/6 = 0. Moving the
    // truth to (0, 4) gives distances 4, 0, 4: 8/3 − 8/6 = 4/3.
    let es3 = energy_score(&pts, 1..2, |_| [0.0, 0.0]);
    assert!(es3.abs() < 1e-12, "{es3}");
    let es4 = energy_score(&pts, 1..2, |_| [0.0, 4.0]);
    assert!((es4 - 4.0 / 3.0).abs() < 1e-12, "{es4}");
    assert!(energy_score(&pts[..1], 0..1, |_| [0.0, 0.0]).is_nan());
    assert!(energy_score(&pts, 0..3, |_| [0.0, 0.0]).is_nan());
    assert!(energy_score(&pts, 1..1, |_| [0.0, 0.0]).is_nan());

    // Truth ~ N(0, I₂), forecast M draws of N(0, s² I₂). X − Y ~ N(0, (1 + s²) I) and
    // X − X' ~ N(0, 2s² I), and E|Z| = σ √(π/2) for Z ~ N(0, σ² I₂) (Rayleigh), so the fair
    // estimator's expectation is √(π/2) (√(1 + s²) − s/√2): 0.8862 at s = 1, larger at 0.5
    // (0.9579) and 2 (1.0302). Properness: the right spread scores best.
    let m = 20usize;
    let reps = 20_000;
    let mut rng = Pcg64Mcg::seed_from_u64(11);
    let mut means = Vec::new();
    for s in [0.5, 1.0, 2.0] {
        let (mut sum, mut sum2) = (0.0, 0.0);
        for _ in 0..reps {
            let samples: Samples = (0..m)
                .map(|_| {
                    let z = normal_pair(&mut rng);
                    vec![[s * z[0], s * z[1]]]
                })
                .collect();
            let y = normal_pair(&mut rng);
            let e = energy_score(&samples, 0..1, |_| y);
            sum += e;
            sum2 += e * e;
        }
        let mean = sum / reps as f64;
        let se = ((sum2 / reps as f64 - mean * mean) / reps as f64).sqrt();
        let want = (std::f64::consts::PI / 2.0).sqrt() * ((1.0 + s * s).sqrt() - s / 2f64.sqrt());
        assert!(
            (mean - want).abs() < 5.0 * se,
            "s = {s}: ES {mean} ± {se} vs {want}"
        );
        means.push(mean);
    }
    assert!(means[1] < means[0] && means[1] < means[2], "{means:?}");
}

#[test]
fn energy_scores_by_spread_equal_the_score_of_scaled_samples() {
    use drcc_host::predict::scale_spread;
    use drcc_host::scoring::{SPREAD_GRID, energy_score, energy_scores_by_spread};
    // Irregular samples over 3 steps, the score taken over steps 1..3 (the mean of step 0 is
    // moved too but not scored). The oracle scales the samples explicitly and scores them.
    let mut rng = Pcg64Mcg::seed_from_u64(5);
    let samples: Samples = (0..7)
        .map(|m| {
            (0..3)
                .map(|h| {
                    let z = normal_pair(&mut rng);
                    [
                        h as f64 + 0.3 * m as f64 + z[0],
                        -0.5 * h as f64 + z[1] * z[1],
                    ]
                })
                .collect()
        })
        .collect();
    let truth = |h: usize| [1.0 + h as f64, 0.2 * h as f64];
    let scales = [0.25, 0.5, 1.0, 1.7, 3.0];
    let got = energy_scores_by_spread(&samples, 1..3, truth, &scales);
    for (s, g) in scales.iter().zip(&got) {
        let mut moved = samples.clone();
        scale_spread(&mut moved, *s);
        let want = energy_score(&moved, 1..3, truth);
        assert!(
            (g - want).abs() < 1e-12 * want.abs().max(1.0),
            "s = {s}: {g} vs {want}"
        );
    }
    // At the factor 1 the samples are used as they are: bit-identical to the plain score.
    assert_eq!(
        got[2].to_bits(),
        energy_score(&samples, 1..3, truth).to_bits()
    );
    assert_eq!(SPREAD_GRID.iter().filter(|&&g| g == 1.0).count(), 1);
    for w in SPREAD_GRID.windows(2) {
        assert!((w[1] / w[0] - 2f64.powf(0.25)).abs() < 1e-12, "{w:?}");
    }
    // The cases where the score is undefined give NaN at every factor.
    assert!(
        energy_scores_by_spread(&samples[..1], 0..1, truth, &scales)
            .iter()
            .all(|v| v.is_nan())
    );
    assert!(
        energy_scores_by_spread(&samples, 0..4, truth, &scales)
            .iter()
            .all(|v| v.is_nan())
    );
}

#[test]
fn the_spread_grid_finds_the_spread_of_a_too_narrow_gaussian_forecast() {
    use drcc_host::scoring::{SPREAD_GRID, best_spread, energy_scores_by_spread};
    // Forecast: M draws of N(0, I₂); truth ~ N(0, σ² I₂), so the forecast is too narrow by σ.
    // Scaled about the sample mean x̄ (variance 1/M per axis), x'ₘ = (1 − s)x̄ + s xₘ has
    // variance s² + (1 − s²)/M per axis, x'ₘ − y adds σ², and x'ₘ − x'ₘ' = s(xₘ − xₘ') has
    // 2s². With E|Z| = τ√(π/2) for Z ~ N(0, τ² I₂), eq. ES-S has the expectation
    //   ES(s) = √(π/2) (√(s² + (1 − s²)/M + σ²) − s/√2),
    // lowest at s* = √(b / (a(2a − 1))), a = 1 − 1/M, b = 1/M + σ². σ is chosen so that s* = √2,
    // a grid point, with the grid's neighbours 19 % either side.
    let m = 30usize;
    let a = 1.0 - 1.0 / m as f64;
    let sigma = (2.0 * a * (2.0 * a - 1.0) - 1.0 / m as f64).sqrt();
    let closed = |s: f64| {
        (std::f64::consts::PI / 2.0).sqrt()
            * ((s * s + (1.0 - s * s) / m as f64 + sigma * sigma).sqrt() - s / 2f64.sqrt())
    };
    let reps = 20_000;
    let mut rng = Pcg64Mcg::seed_from_u64(23);
    let n = SPREAD_GRID.len();
    let (mut sum, mut sum2) = (vec![0.0; n], vec![0.0; n]);
    for _ in 0..reps {
        let samples: Samples = (0..m).map(|_| vec![normal_pair(&mut rng)]).collect();
        let z = normal_pair(&mut rng);
        let y = [sigma * z[0], sigma * z[1]];
        let e = energy_scores_by_spread(&samples, 0..1, |_| y, &SPREAD_GRID);
        for i in 0..n {
            sum[i] += e[i];
            sum2[i] += e[i] * e[i];
        }
    }
    let mean: Vec<f64> = sum.iter().map(|v| v / reps as f64).collect();
    for i in 0..n {
        let se = ((sum2[i] / reps as f64 - mean[i] * mean[i]) / reps as f64).sqrt();
        let want = closed(SPREAD_GRID[i]);
        assert!(
            (mean[i] - want).abs() < 5.0 * se,
            "s = {}: ES {} ± {se} vs {want}",
            SPREAD_GRID[i],
            mean[i]
        );
    }
    let (best, edge) = best_spread(&SPREAD_GRID, &mean).unwrap();
    assert!(
        (best - 2f64.sqrt()).abs() < 1e-12 && !edge,
        "{best} {edge} {mean:?}"
    );
}

#[test]
fn best_spread_takes_the_lowest_finite_score_and_flags_the_edges() {
    use drcc_host::scoring::best_spread;
    let g = [0.5, 1.0, 2.0, 4.0];
    assert_eq!(best_spread(&g, &[3.0, 1.0, 2.0, 5.0]), Some((1.0, false)));
    assert_eq!(
        best_spread(&g, &[f64::NAN, 3.0, 2.0, 1.0]),
        Some((4.0, true))
    );
    assert_eq!(
        best_spread(&g, &[0.5, f64::NAN, 2.0, 1.0]),
        Some((0.5, true))
    );
    // A tie goes to the first factor.
    assert_eq!(best_spread(&g, &[2.0, 1.0, 1.0, 3.0]), Some((1.0, false)));
    assert_eq!(best_spread(&g, &[f64::NAN; 4]), None);
    assert_eq!(best_spread(&g, &[1.0, 2.0]), None);
}

fn normal_pair(rng: &mut Pcg64Mcg) -> [f64; 2] {
    // Box–Muller, f64, independent of the crate's ziggurat.
    let u1 = ((rng.next_u64() >> 11) as f64 + 0.5) / 9_007_199_254_740_992.0;
    let u2 = ((rng.next_u64() >> 11) as f64 + 0.5) / 9_007_199_254_740_992.0;
    let r = (-2.0 * u1.ln()).sqrt();
    let a = std::f64::consts::TAU * u2;
    [r * a.cos(), r * a.sin()]
}

/// `P(F(2, n) ≤ f) = 1 − (1 + 2f/n)^(−n/2)`.
fn f2_cdf(f: f64, n: f64) -> f64 {
    1.0 - (1.0 + 2.0 * f / n).powf(-n / 2.0)
}

#[test]
fn gaussian_forecasts_match_hotellings_closed_form() {
    // M samples and the truth drawn from the same N(μ, Σ). Then E|x − μ̂|² = tr Σ (1 + 1/M),
    // E tr Σ̂ = tr Σ, and (Hotelling) M/(M+1) · d² ~ 2(M−1)/(M−2) · F(2, M−2), so
    // P(d² ≤ c²) = F_{2,M−2}( c² · M/(M+1) · (M−2)/(2(M−1)) ): 36.84 % at 1 σ and 82.69 % at
    // 2 σ for M = 30 (not the 39.3 % / 86.5 % of known moments).
    let m = 30usize;
    let trials = 20_000;
    // Σ = L Lᵀ with L = [[1.4, 0], [0.5, 0.6]]: Σ = [[1.96, 0.7], [0.7, 0.61]], tr 2.57. Step 2
    // doubles L (tr 10.28).
    let l = [1.4, 0.5, 0.6];
    let mu = [3.0, -2.0];
    let draw = |rng: &mut Pcg64Mcg, s: f64| {
        let z = normal_pair(rng);
        [
            mu[0] + s * l[0] * z[0],
            mu[1] + s * (l[1] * z[0] + l[2] * z[1]),
        ]
    };
    let mut rng = Pcg64Mcg::seed_from_u64(7);
    let mut c = ForecastCheck::default();
    for _ in 0..trials {
        let samples: Samples = (0..m)
            .map(|_| vec![draw(&mut rng, 1.0), draw(&mut rng, 2.0)])
            .collect();
        let truth = [draw(&mut rng, 1.0), draw(&mut rng, 2.0)];
        c.add(8, &samples, |h| Some(truth[h]));
    }
    let mf = m as f64;
    let cover = |k: f64| {
        f2_cdf(
            k * k * mf / (mf + 1.0) * (mf - 2.0) / (2.0 * (mf - 1.0)),
            mf - 2.0,
        )
    };
    let (e1, e2) = (cover(1.0), cover(2.0));
    assert!(
        (e1 - 0.3684).abs() < 1e-3 && (e2 - 0.8269).abs() < 1e-3,
        "{e1} {e2}"
    );
    // The reports' reference is the same closed form, written differently.
    for (k, e) in [(1.0, e1), (2.0, e2)] {
        let lib = drcc_host::scoring::gaussian_coverage(k, mf);
        assert!((lib - e).abs() < 1e-12, "{lib} vs {e}");
    }
    assert!(drcc_host::scoring::gaussian_coverage(1.0, 2.0).is_nan());
    let big = drcc_host::scoring::gaussian_coverage(2.0, 1e7);
    assert!((big - (1.0 - (-2f64).exp())).abs() < 1e-5, "{big}");
    for (h, tr) in [(1, 2.57), (2, 4.0 * 2.57)] {
        let (rmse, spread, c1, c2) = c.tracked.at(h).unwrap();
        // Relative tolerances: ≈ 5 standard errors of the Monte Carlo means.
        let want_rmse2 = tr * (1.0 + 1.0 / mf);
        assert!(
            (rmse * rmse / want_rmse2 - 1.0).abs() < 0.04,
            "step {h}: RMSE² {} vs {want_rmse2}",
            rmse * rmse
        );
        assert!(
            (spread * spread / tr - 1.0).abs() < 0.01,
            "step {h}: spread² {} vs {tr}",
            spread * spread
        );
        // Binomial standard error ≤ 0.0035; tolerance 0.015.
        assert!(
            (c1 - e1).abs() < 0.015,
            "step {h}: 1-σ coverage {c1} vs {e1}"
        );
        assert!(
            (c2 - e2).abs() < 0.015,
            "step {h}: 2-σ coverage {c2} vs {e2}"
        );
    }
    // A forecast twice too narrow is caught: scale every sample's deviation by 1/2.
    let mut narrow = ForecastCheck::default();
    let mut rng = Pcg64Mcg::seed_from_u64(8);
    for _ in 0..2_000 {
        let samples: Samples = (0..m)
            .map(|_| {
                let p = draw(&mut rng, 1.0);
                vec![[mu[0] + 0.5 * (p[0] - mu[0]), mu[1] + 0.5 * (p[1] - mu[1])]]
            })
            .collect();
        let truth = draw(&mut rng, 1.0);
        narrow.add(8, &samples, |_| Some(truth));
    }
    let (rmse, spread, _, c2) = narrow.tracked.at(1).unwrap();
    assert!(spread < 0.6 * rmse, "{spread} vs {rmse}");
    assert!(c2 < 0.55, "{c2}");
}

#[test]
fn the_recorded_future_has_no_error_in_the_closed_loop() {
    // The oracle forecasts the crowd's own positions at t + h·Δt_pred: the check must find
    // zero error at every step (its truth is taken at the same times); CV must not.
    let d = common::data();
    let sc = common::paper_scene(&d, SceneName::Hotel);
    let spec = ForecastSpec::default();
    let starts = drcc_host::data::load_start_positions(&d.start_positions()).unwrap();
    let setup = RunSetup {
        start: starts[1],
        goal: [-starts[1][0], -starts[1][1]],
        duration: 2.0,
        config: drcc_host::planners::drcc::controller_config(
            drcc_core::RiskModel::Paper,
            drcc_core::RiskAllocation::PerStep,
            0.05,
            &drcc_host::planners::drcc::ControlOptions::default(),
        ),
        spec,
        seed: 11,
        trace: false,
        backend: drcc_host::planners::Backend::Cpu,
    };
    let mut rmse_of = Vec::new();
    for choice in [PredictorChoice::Oracle, PredictorChoice::Cv] {
        let pred = drcc_host::forecasters::build_predictor(&d, &choice, &sc, &spec).unwrap();
        let out = sim::run(&sc.crowd, pred.as_ref(), &setup).unwrap();
        let t = &out.forecast_check.tracked;
        assert_eq!(t.n.len(), spec.steps);
        assert!(t.n[0] > 0 && t.n[9] > 0, "{:?}", t.n);
        // Counts fall with the step: a pedestrian gone at step h is gone after it.
        assert!(t.n.windows(2).all(|w| w[0] >= w[1]), "{:?}", t.n);
        rmse_of.push((1..=10).map(|h| t.at(h).unwrap().0).collect::<Vec<_>>());
    }
    assert!(
        rmse_of[0].iter().all(|&e| e < 1e-9),
        "oracle {:?}",
        rmse_of[0]
    );
    assert!(rmse_of[1].iter().all(|&e| e > 0.01), "cv {:?}", rmse_of[1]);
}

#[test]
fn the_eval_report_has_the_forecast_table_and_refuses_a_bad_scale() {
    // Two Hotel runs of 10 s through the CLI, CV with its spread × 2 on tracked pedestrians only.
    let dir = std::env::temp_dir().join(format!("drcc-fcheck-{}", std::process::id()));
    common::drcc_ok(
        &[
            "eval",
            "--scenes",
            "hotel",
            "--eps",
            "0.05",
            "--runs",
            "1,2",
            "--quiet",
            "--spread-scale",
            "2,1",
        ],
        Some(&dir),
    );
    let md = std::fs::read_to_string(dir.join("eval.md")).unwrap();
    assert!(md.contains("spread×2,first×1"), "{md}");
    let table = &md[md
        .find("### Forecasts given to the controller")
        .expect("table")..];
    let row = table
        .lines()
        .find(|l| l.contains("| hotel | 0.05 | ≥ 2 positions |"))
        .expect("tracked row");
    // Columns: 4 labels, the reference, then forecasts, RMSE, spread, coverage, energy score and
    // the spread it asks for, at 2 s and 4 s.
    let cells: Vec<&str> = row.split('|').map(str::trim).collect();
    assert_eq!(cells[5], "36.8 % / 82.7 %", "{row}");
    let n2: u64 = cells[6].parse().unwrap();
    let rmse2: f64 = cells[7].parse().unwrap();
    let spread2: f64 = cells[8].parse().unwrap();
    assert!(n2 > 0 && rmse2 > 0.0 && spread2 > 0.0, "{row}");
    // The JSON holds the same sums per run; pooled, they give the table's spread.
    let v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("eval.json")).unwrap()).unwrap();
    let mut pooled = ForecastCheck::default();
    for r in v["runs"].as_array().unwrap() {
        let c: ForecastCheck = serde_json::from_value(r["forecast_check"].clone()).unwrap();
        pooled.merge(&c);
    }
    let (_, spread, _, _) = pooled.tracked.at(5).unwrap();
    assert!((spread - spread2).abs() < 5e-4, "{spread} vs {spread2}");
    // The spread the energy score asks for at 2 s, from the same sums: below 1, since CV's
    // spread was doubled (unscaled, CV asks for 0.71 on Hotel's 293 runs).
    let (best, edge) = pooled.tracked.best_spread_at(5).unwrap();
    assert_eq!(
        cells[11],
        drcc_host::scoring::spread_factor_label(best, edge),
        "{row}"
    );
    assert!(best < 1.0, "{row}");
    // The figure: one coverage line for Hotel and the 30-sample Gaussian reference.
    let svg = std::fs::read_to_string(dir.join("eval-forecasts.svg")).unwrap();
    assert!(
        svg.contains("right Gaussian, 30 samples, 2-σ (0.827)"),
        "reference line"
    );
    assert!(svg.contains("spread×2,first×1, Hotel"), "data line");
    std::fs::remove_dir_all(&dir).ok();
    // A zero factor is refused before anything runs.
    let bad = common::drcc(
        &["eval", "--runs", "1", "--spread-scale", "1,0", "--quiet"],
        None,
    );
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--spread-scale"));
}

#[test]
fn the_demo_applies_the_spread_scale_too() {
    // `--spread-scale` is a common flag: the demo must use it (its title names the forecaster)
    // and refuse a bad factor, not ignore it.
    let dir = std::env::temp_dir().join(format!("drcc-demo-spread-{}", std::process::id()));
    common::drcc_ok(
        &[
            "demo",
            "--scene",
            "hotel",
            "--run",
            "2",
            "--at",
            "0",
            "--spread-scale",
            "2,1",
        ],
        Some(&dir),
    );
    let svg = std::fs::read_to_string(dir.join("demo.svg")).unwrap();
    assert!(svg.contains("cv, spread ×2, first sightings ×1"), "title");
    std::fs::remove_dir_all(&dir).ok();
    let bad = common::drcc(
        &["demo", "--synthetic", "--spread-scale", "0"],
        Some(&std::env::temp_dir().join("drcc-demo-spread-bad")),
    );
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--spread-scale"));
    // A moment after the end of the run is refused before the run, and nothing is written.
    let late = std::env::temp_dir().join(format!("drcc-demo-late-{}", std::process::id()));
    let bad = common::drcc(&["demo", "--synthetic", "--at", "2,11"], Some(&late));
    assert!(!bad.status.success());
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(err.contains("--at: \"11\""), "{err}");
    assert!(!late.join("demo.svg").exists() && !late.join("demo.csv").exists());
}

/// `e` as the error of one group of a [`ForecastCheck`].
fn within(group: &'static str, e: SumsError) -> SumsError {
    SumsError::In {
        group,
        source: Box::new(e),
    }
}
