//! The learned forecaster: the k-d tree against brute force, the model file (round trip and
//! every kind of damage), forecasts on synthetic worlds whose answer is known in closed form
//! (straight walkers, speed ratio, a junction with two exits, mirroring, a fresh pedestrian),
//! determinism, the benchmark's metric helpers, and the benchmark on real data.

mod common;

use drcc_host::data::{SceneName, Track};
use drcc_host::forecast_eval::{self, ForecastEvalOptions};
use drcc_host::kdtree::KdTree;
use drcc_host::learned::{Config, HORIZON, Learned, Model};
use drcc_host::predict::{ConstantVelocity, CvNoise, ForecastSpec, Predictor, Query};
use rand_core::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;

fn uniform(rng: &mut Pcg64Mcg) -> f64 {
    (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64
}

#[test]
fn kdtree_agrees_with_brute_force() {
    let mut rng = Pcg64Mcg::seed_from_u64(1);
    for &(n, dim, k) in &[
        (1usize, 1usize, 1usize),
        (50, 2, 5),
        (3000, 4, 16),
        (5000, 8, 64),
        (700, 14, 100),
        // The dimensions the learned forecaster uses (3 … 13, odd), which have unrolled sums.
        (400, 3, 8),
        (900, 7, 20),
        (3000, 13, 64),
    ] {
        // Clustered and duplicated points (ties) to exercise the tie-break.
        let mut pts = Vec::with_capacity(n * dim);
        for i in 0..n {
            for d in 0..dim {
                let v = if i % 7 == 0 {
                    (d as f64 * 0.5).round()
                } else {
                    (uniform(&mut rng) * 10.0).round() / 4.0
                };
                pts.push(v as f32);
            }
        }
        let tree = KdTree::build(&pts, dim).unwrap();
        let mut out = Vec::new();
        for _ in 0..200 {
            let q: Vec<f32> = (0..dim)
                .map(|_| (uniform(&mut rng) * 12.0 - 1.0) as f32)
                .collect();
            tree.nearest(&q, k, &mut out);
            let mut brute: Vec<(f32, u32)> = (0..n)
                .map(|i| {
                    let d2: f32 = (0..dim).map(|d| (pts[i * dim + d] - q[d]).powi(2)).sum();
                    (d2, i as u32)
                })
                .collect();
            brute.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            brute.truncate(k);
            let got: Vec<(f32, u32)> = out.iter().map(|nb| (nb.dist2, nb.index)).collect();
            assert_eq!(got, brute, "n={n} dim={dim} k={k} q={q:?}");
        }
    }
    assert!(KdTree::build(&[1.0, 2.0, 3.0], 2).is_err());
    assert!(KdTree::build(&[1.0], 0).is_err());
}

/// Tracks of `n` pedestrians walking straight at `speed` (m/s) in random directions, 40 rows
/// of 0.4 s each.
fn straight_walkers(n: usize, speed: f64, seed: u64) -> Vec<Track> {
    let mut rng = Pcg64Mcg::seed_from_u64(seed);
    (0..n)
        .map(|i| {
            let a = uniform(&mut rng) * std::f64::consts::TAU;
            let p = [uniform(&mut rng) * 10.0, uniform(&mut rng) * 10.0];
            Track {
                id: i as u32,
                first: 0,
                points: (0..40)
                    .map(|j| {
                        let s = speed * 0.4 * j as f64;
                        [p[0] + s * a.cos(), p[1] + s * a.sin()]
                    })
                    .collect(),
            }
        })
        .collect()
}

fn exact() -> Config {
    Config {
        jitter: 0.0,
        cv_weight: 0.0,
        ..Config::default()
    }
}

fn history(p0: [f64; 2], v: [f64; 2], n: usize) -> Vec<[f64; 2]> {
    (0..n)
        .map(|j| [p0[0] - v[0] * 0.4 * j as f64, p0[1] - v[1] * 0.4 * j as f64])
        .collect()
}

fn forecast(f: &Learned, h: &[[f64; 2]], samples: usize, seed: u64) -> Vec<Vec<[f64; 2]>> {
    let q = Query {
        id: 1,
        time: 0.0,
        grid: 0.0,
        history: h,
        neighbours: &[],
    };
    let spec = ForecastSpec {
        samples,
        steps: HORIZON,
        dt: 0.4,
    };
    f.predict(&q, &spec, &mut Pcg64Mcg::seed_from_u64(seed))
        .unwrap()
}

#[test]
fn the_cv_share_of_the_mixture_is_round_rho_m_and_is_the_cv_forecaster() {
    // Straight walkers at 1 m/s (retrieval reproduces their line exactly, jitter 0) and
    // wobbling walkers at 0.3 m/s (they give the CV component a non-zero error spread).
    let mut rng = Pcg64Mcg::seed_from_u64(5);
    let wobbly: Vec<Track> = (0..40)
        .map(|i| Track {
            id: 1000 + i,
            first: 0,
            points: (0..30)
                .map(|j| {
                    let side = if (j / 2) % 2 == 0 { 0.08 } else { -0.08 };
                    [0.12 * j as f64, side + 0.02 * uniform(&mut rng)]
                })
                .collect(),
        })
        .collect();
    let sets = vec![
        ("walk".to_string(), straight_walkers(60, 1.0, 4)),
        ("wobble".to_string(), wobbly),
    ];
    let rho = 0.35;
    let model = Model::fit(
        &sets,
        Config {
            cv_weight: rho,
            mirror: false,
            ..exact()
        },
        1,
        |_| {},
    )
    .unwrap();
    let noise = CvNoise::fit(
        &sets.iter().map(|(_, t)| t.as_slice()).collect::<Vec<_>>(),
        0.4,
        HORIZON,
        0.2,
    );
    assert_eq!(model.cv.as_ref(), Some(&noise));
    let f = Learned::new(model.clone(), "t").unwrap();
    let u = [0.8, 0.6];
    let p0 = [1.0, 2.0];
    let h = history(p0, u, 8);
    for (m, n_cv) in [(20, 7), (30, 11), (3, 1), (1, 0)] {
        let s = forecast(&f, &h, m, 9);
        assert_eq!(s.len(), m);
        let on_line = s
            .iter()
            .filter(|x| {
                x.iter().enumerate().all(|(k, p)| {
                    let t = 0.4 * (k + 1) as f64;
                    (p[0] - p0[0] - u[0] * t).abs() < 1e-5 && (p[1] - p0[1] - u[1] * t).abs() < 1e-5
                })
            })
            .count();
        assert_eq!(on_line, m - n_cv, "M = {m}");
    }
    // Eq. F4': the CV component serves no query faster than the 0.95 quantile of the
    // training speeds (here the straight walkers' 1 m/s): at 1.5 m/s every sample is retrieval,
    // the straight walkers' line scaled to the query's speed (F3).
    let s95 = drcc_host::learned::speed_quantile(&model, drcc_host::learned::CV_SPEED_QUANTILE);
    assert!((s95 - 1.0).abs() < 1e-6, "{s95}");
    assert_eq!(f.cv_max_speed(), s95);
    let fast = [1.2, 0.9];
    let s = forecast(&f, &history(p0, fast, 8), 30, 9);
    for x in &s {
        for (k, p) in x.iter().enumerate() {
            let t = 0.4 * (k + 1) as f64;
            assert!(
                (p[0] - p0[0] - fast[0] * t).abs() < 1e-5
                    && (p[1] - p0[1] - fast[1] * t).abs() < 1e-5,
                "step {k}: {p:?}"
            );
        }
    }
    // The quantile by hand: the moving speeds sorted are 1, 2, 3, 4 (zeros have no velocity);
    // rank ⌊q·4⌋, at most the last.
    let mut m = model.clone();
    m.speed = vec![0.0, 3.0, 1.0, 2.0, 0.0, 4.0];
    for (q, want) in [(0.95, 4.0), (0.5, 3.0), (0.0, 1.0), (1.0, 4.0), (0.3, 2.0)] {
        assert_eq!(drcc_host::learned::speed_quantile(&m, q), want, "q = {q}");
    }
    m.speed = vec![0.0; 3];
    assert_eq!(drcc_host::learned::speed_quantile(&m, 0.95), f64::INFINITY);
    // ρ = 1: exactly the coherent CV forecaster with the same seed.
    let all_cv = Learned::new(
        Model {
            config: Config {
                cv_weight: 1.0,
                ..model.config
            },
            ..model
        },
        "t",
    )
    .unwrap();
    let cv = ConstantVelocity::coherent(noise);
    let q = Query {
        id: 1,
        time: 0.0,
        grid: 0.0,
        history: &h,
        neighbours: &[],
    };
    let spec = ForecastSpec {
        samples: 12,
        steps: HORIZON,
        dt: 0.4,
    };
    assert_eq!(
        all_cv
            .predict(&q, &spec, &mut Pcg64Mcg::seed_from_u64(3))
            .unwrap(),
        cv.predict(&q, &spec, &mut Pcg64Mcg::seed_from_u64(3))
            .unwrap()
    );
}

#[test]
fn a_model_of_short_tracks_forecasts_a_long_history() {
    // 14-row tracks give windows with at most 2 observed positions; a query with 8 is compared
    // on its last 2 and still gets every sample (found by fuzzing).
    let tracks: Vec<Track> = straight_walkers(5, 1.0, 6)
        .into_iter()
        .map(|mut t| {
            t.points.truncate(14);
            t
        })
        .collect();
    let model = Model::fit(&[("short".into(), tracks)], exact(), 1, |_| {}).unwrap();
    assert!(model.hist_len.iter().all(|&h| h <= 2));
    let f = Learned::new(model, "t").unwrap();
    let u = [0.0, 1.0];
    let s = forecast(&f, &history([0.0, 0.0], u, 8), 9, 2);
    assert_eq!(s.len(), 9);
    // Straight at 1 m/s along u: the oracle p0 + u·t.
    for x in &s {
        for (k, p) in x.iter().enumerate() {
            let t = 0.4 * (k + 1) as f64;
            assert!(p[0].abs() < 1e-5 && (p[1] - t).abs() < 1e-5, "{p:?} at {t}");
        }
    }
}

#[test]
fn straight_walkers_continue_straight_at_their_own_speed() {
    let model = Model::fit(
        &[("walk".into(), straight_walkers(60, 1.2, 2))],
        exact(),
        1,
        |_| {},
    )
    .unwrap();
    let f = Learned::new(model, "t").unwrap();
    // A query at 1.5 m/s (ratio 1.25), at 3 m/s (ratio clamped to 2) and at 1.2 m/s (ratio 1):
    // oracle p0 + r·1.2·t·u.
    for &(speed, expect) in &[(1.5, 1.5), (3.0, 2.4), (1.2, 1.2)] {
        let u = [0.6, -0.8];
        let h = history([3.0, 4.0], [speed * u[0], speed * u[1]], 8);
        for s in forecast(&f, &h, 30, 5) {
            for (k, p) in s.iter().enumerate() {
                let t = 0.4 * (k + 1) as f64;
                let want = [3.0 + expect * t * u[0], 4.0 + expect * t * u[1]];
                let e = ((p[0] - want[0]).powi(2) + (p[1] - want[1]).powi(2)).sqrt();
                assert!(
                    e < 1e-4 * (1.0 + t),
                    "speed {speed} step {k}: {p:?} vs {want:?}"
                );
            }
        }
    }
    // Shorter histories use their own trees and give the same answer.
    for n in 2..8 {
        let h = history([0.0, 0.0], [1.2, 0.0], n);
        let s = forecast(&f, &h, 10, 1);
        let last = s[0][HORIZON - 1];
        assert!(
            (last[0] - 1.2 * 4.8).abs() < 1e-3 && last[1].abs() < 1e-3,
            "n={n}: {last:?}"
        );
    }
}

/// Pedestrians walk 8 rows along +x at 1 m/s, then turn left (+y) or right (−y) at 1 m/s for
/// 12 rows; one in four turns right unless `left_only`. Only the window at the turn has a full
/// 8-row history.
fn junction(n: usize, left_only: bool) -> Vec<Track> {
    (0..n)
        .map(|i| {
            let side = if left_only || i % 4 != 0 { 1.0 } else { -1.0 };
            let y0 = i as f64 * 7.0;
            Track {
                id: i as u32,
                first: 0,
                points: (0..20)
                    .map(|j| {
                        if j <= 7 {
                            [0.4 * j as f64, y0]
                        } else {
                            [2.8, y0 + side * 0.4 * (j - 7) as f64]
                        }
                    })
                    .collect(),
            }
        })
        .collect()
}

#[test]
fn a_junction_gives_two_modes_with_their_frequencies() {
    let model = Model::fit(
        &[("junction".into(), junction(200, false))],
        Config {
            mirror: false,
            k: 256,
            ..exact()
        },
        1,
        |_| {},
    )
    .unwrap();
    let f = Learned::new(model, "t").unwrap();
    // At a junction after 8 rows of straight approach: the futures go ±y, 3 : 1.
    let h = history([4.8, 0.0], [1.0, 0.0], 8);
    let s = forecast(&f, &h, 400, 3);
    let ends: Vec<f64> = s.iter().map(|x| x[HORIZON - 1][1]).collect();
    let left = ends.iter().filter(|&&y| (y - 4.8).abs() < 1e-3).count();
    let right = ends.iter().filter(|&&y| (y + 4.8).abs() < 1e-3).count();
    assert_eq!(
        left + right,
        400,
        "every sample is one of the two exits: {ends:?}"
    );
    // Binomial(400, 3/4): 5σ ≈ 43.
    assert!((left as i64 - 300).abs() <= 43, "left {left} of 400");
    // The sample mean (what a unimodal forecaster would predict) is on neither exit.
    let mean: f64 = ends.iter().sum::<f64>() / ends.len() as f64;
    assert!((mean - 2.4).abs() < 1.0, "{mean}");
}

#[test]
fn mirroring_adds_the_opposite_turn() {
    for mirror in [false, true] {
        let model = Model::fit(
            &[("left".into(), junction(50, true))],
            Config {
                mirror,
                k: 256,
                ..exact()
            },
            1,
            |_| {},
        )
        .unwrap();
        assert_eq!(model.windows(), 50 * (20 - 12) * if mirror { 2 } else { 1 });
        let f = Learned::new(model, "t").unwrap();
        let h = history([4.8, 0.0], [1.0, 0.0], 8);
        let right = forecast(&f, &h, 200, 4)
            .iter()
            .filter(|x| x[HORIZON - 1][1] < -1.0)
            .count();
        if mirror {
            assert!(
                (right as i64 - 100).abs() <= 36,
                "mirrored: right {right} of 200"
            );
        } else {
            assert_eq!(right, 0);
        }
    }
}

#[test]
fn a_fresh_pedestrian_keeps_the_training_distances_in_every_direction() {
    let model = Model::fit(
        &[("walk".into(), straight_walkers(40, 1.0, 9))],
        exact(),
        1,
        |_| {},
    )
    .unwrap();
    let f = Learned::new(model, "t").unwrap();
    let p0 = [2.0, -1.0];
    let s = forecast(&f, &[p0], 2000, 11);
    let mut quadrants = [0usize; 4];
    for x in &s {
        for (k, p) in x.iter().enumerate() {
            let r = ((p[0] - p0[0]).powi(2) + (p[1] - p0[1]).powi(2)).sqrt();
            // Every training future is 1 m/s straight: distance 0.4·(k+1) exactly.
            assert!((r - 0.4 * (k + 1) as f64).abs() < 1e-4, "{r}");
        }
        let e = x[0];
        quadrants[usize::from(e[0] > p0[0]) + 2 * usize::from(e[1] > p0[1])] += 1;
    }
    // Uniform heading: 500 per quadrant, 5σ ≈ 97.
    assert!(
        quadrants.iter().all(|&q| (q as i64 - 500).abs() < 100),
        "{quadrants:?}"
    );
}

#[test]
fn the_neighbour_feature_by_hand() {
    use drcc_host::learned::social_feature;
    // Walking +x at 1 m/s from (−0.4, 0) to the origin. Neighbours at 2.24, 3.5 and 1.5 m: the
    // nearest, at (0, −1.5) moving at (2, 0.5), is 0.75 m to the right (local y = −1.5 / 2)
    // and moves at (1, 0.5) relative, over the query's 1 m/s.
    let h = [[0.0, 0.0], [-0.4, 0.0]];
    let nb = [
        [1.0, 2.0, 0.0, -1.0],
        [3.5, 0.0, 0.0, 0.0],
        [0.0, -1.5, 2.0, 0.5],
    ];
    let f = social_feature([1.0, 0.0], &h, &nb);
    let want = [0.0, -0.75, 1.0, 0.5];
    for (a, b) in f.iter().zip(want) {
        assert!((a - b).abs() < 1e-12, "{f:?}");
    }
    // Walking north instead (u = (0, 1), u⊥ = (−1, 0)): the same neighbour is 0.75 m behind,
    // and the relative velocity (2, −0.5) is 0.5 m/s backwards and 2 m/s to the right.
    let h = [[0.0, 0.0], [0.0, -0.4]];
    let f = social_feature([0.0, 1.0], &h, &nb);
    let want = [-0.75, 0.0, -0.5, -2.0];
    for (a, b) in f.iter().zip(want) {
        assert!((a - b).abs() < 1e-12, "{f:?}");
    }
    // Nobody within 4 m: someone 4 m ahead walking alongside.
    assert_eq!(
        social_feature([1.0, 0.0], &h, &[[4.1, 0.0, 0.0, 0.0]]),
        [2.0, 0.0, 0.0, 0.0]
    );
    // A slow query (0.1 m/s): the velocity scale is floored at 0.3 m/s.
    let slow = [[0.0, 0.0], [-0.04, 0.0]];
    let f = social_feature([1.0, 0.0], &slow, &[[1.0, 0.0, 0.7, 0.0]]);
    assert!((f[2] - 2.0).abs() < 1e-12 && f[0] == 0.5, "{f:?}");
}

/// Episodes of a walker crossing +x at 1 m/s, at the origin at row 9, each in its own time
/// slot. In even episodes a pedestrian stands at (2.4, 0.5), ahead and to the left, and the
/// walker veers right after row 9 (0.15 m per row); in odd ones nobody is there and it walks
/// straight on.
fn blocked_walkers(episodes: u32) -> Vec<Track> {
    let mut out = Vec::new();
    for e in 0..episodes {
        let first = 100 * i64::from(e);
        let blocked = e % 2 == 0;
        let points = (0..25)
            .map(|r| {
                let y = if blocked && r > 9 {
                    -0.15 * (r - 9) as f64
                } else {
                    0.0
                };
                [0.4 * r as f64 - 3.6, y]
            })
            .collect();
        out.push(Track {
            id: 2 * e,
            first,
            points,
        });
        if blocked {
            out.push(Track {
                id: 2 * e + 1,
                first,
                points: vec![[2.4, 0.5]; 25],
            });
        }
    }
    out
}

#[test]
fn neighbours_select_the_situation() {
    // The query has the history of every episode at row 9 (at the origin, 8 positions
    // straight along +x). With the standing pedestrian ahead-left it is an even episode: the
    // futures veer right. Without anyone, an odd one: straight on. Without eq. F5 the two are
    // the same query and get a mix.
    let cfg = |social_weight| Config {
        k: 8,
        social_weight,
        ..exact()
    };
    let tracks = blocked_walkers(40);
    let h = history([0.0, 0.0], [1.0, 0.0], 8);
    let blocker = [[2.4, 0.5, 0.0, 0.0]];
    let lateral = |f: &Learned, nb: &[[f64; 4]]| -> Vec<f64> {
        let q = Query {
            id: 0,
            time: 0.0,
            grid: 0.0,
            history: &h,
            neighbours: nb,
        };
        let spec = ForecastSpec {
            samples: 16,
            steps: 10,
            dt: 0.4,
        };
        f.predict(&q, &spec, &mut Pcg64Mcg::seed_from_u64(5))
            .unwrap()
            .iter()
            .map(|s| s[9][1])
            .collect()
    };
    let with = Learned::new(
        Model::fit(&[("b".into(), tracks.clone())], cfg(0.5), 1, |_| {}).unwrap(),
        "with",
    )
    .unwrap();
    let veer = lateral(&with, &blocker);
    // Row 19 of an even episode: 10 rows of 0.15 m to the right.
    assert!(veer.iter().all(|&y| (y + 1.5).abs() < 1e-6), "{veer:?}");
    let alone = lateral(&with, &[]);
    assert!(alone.iter().all(|&y| y.abs() < 1e-6), "{alone:?}");
    // A pedestrian out of range (6.6 m ahead) counts as nobody.
    let far = lateral(&with, &[[9.0, 0.5, 0.0, 0.0]]);
    assert!(far.iter().all(|&y| y.abs() < 1e-6), "{far:?}");
    let without = Learned::new(
        Model::fit(&[("b".into(), tracks)], cfg(0.0), 1, |_| {}).unwrap(),
        "without",
    )
    .unwrap();
    let mixed = lateral(&without, &blocker);
    let straight = mixed.iter().filter(|y| y.abs() < 1e-6).count();
    assert!(
        straight > 0 && straight < mixed.len(),
        "without F5 the blocker makes no difference: {mixed:?}"
    );
}

#[test]
fn forecasts_are_deterministic_for_a_seed() {
    let model = Model::fit(
        &[
            ("walk".into(), straight_walkers(40, 1.0, 9)),
            ("j".into(), junction(20, false)),
        ],
        Config::default(),
        1,
        |_| {},
    )
    .unwrap();
    let f = Learned::new(model, "t").unwrap();
    let h = history([4.8, 0.0], [1.0, 0.0], 5);
    assert_eq!(forecast(&f, &h, 30, 7), forecast(&f, &h, 30, 7));
    assert_ne!(forecast(&f, &h, 30, 7), forecast(&f, &h, 30, 8));
    // Fitting is deterministic too.
    let again = Model::fit(
        &[
            ("walk".into(), straight_walkers(40, 1.0, 9)),
            ("j".into(), junction(20, false)),
        ],
        Config::default(),
        1,
        |_| {},
    )
    .unwrap();
    assert_eq!(f.model(), &again);
}

#[test]
fn model_file_round_trip_and_every_kind_of_damage() {
    let model = Model::fit(
        &[("walk.txt".into(), straight_walkers(10, 1.0, 3))],
        Config::default(),
        1,
        |_| {},
    )
    .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m.dfm");
    model.save(&path).unwrap();
    assert_eq!(Model::load(&path).unwrap(), model);
    let bytes = std::fs::read(&path).unwrap();
    let msg = |b: &[u8]| Model::from_bytes(b, "m.dfm").unwrap_err().to_string();
    // Missing file: names the path.
    let missing = Model::load(&dir.path().join("nope.dfm"))
        .unwrap_err()
        .to_string();
    assert!(missing.contains("nope.dfm"), "{missing}");
    // Not a model.
    assert!(msg(b"hello world, not a model").contains("bad magic"));
    assert!(msg(b"").contains("bad magic"));
    // Every single-byte corruption past the magic is caught (checksum or a bound).
    for at in (8..bytes.len()).step_by(97) {
        let mut b = bytes.clone();
        b[at] ^= 0x20;
        let e = msg(&b);
        assert!(e.starts_with("m.dfm: "), "{e}");
    }
    let mut b = bytes.clone();
    b[100] ^= 1;
    assert!(msg(&b).contains("checksum"), "{}", msg(&b));
    // Truncation anywhere.
    for cut in [9, 20, bytes.len() / 2, bytes.len() - 1] {
        let e = msg(&bytes[..cut]);
        assert!(
            e.contains("truncated") || e.contains("checksum"),
            "cut {cut}: {e}"
        );
    }
    // A future version is refused by name.
    let mut b = bytes.clone();
    b[8] = 4;
    assert!(msg(&b).contains("version 4"), "{}", msg(&b));
    // The default model stores the neighbour features (eq. F5) and reads them back; a weight
    // without them is refused, and without both the file is valid.
    assert!(model.uses_neighbours());
    assert_eq!(model.social.len(), 4 * model.windows());
    let without_social = |social_weight| Model {
        social: Vec::new(),
        config: Config {
            social_weight,
            ..model.config
        },
        ..model.clone()
    };
    let e = msg(&without_social(0.5).to_bytes());
    assert!(e.contains("without the neighbour features"), "{e}");
    let ok = without_social(0.0);
    assert_eq!(Model::from_bytes(&ok.to_bytes(), "x").unwrap(), ok);
    assert!(!ok.uses_neighbours());
    // A damaged CV block with a valid checksum: a negative variance is named.
    let reseal = |mut b: Vec<u8>| {
        let n = b.len() - 8;
        let sum = drcc_host::seeds::fnv1a(&b[..n]);
        b[n..].copy_from_slice(&sum.to_le_bytes());
        b
    };
    let cv_block = 8 + 4 + 3 * HORIZON * 3 * 8 + 3 * 8;
    let mut b = bytes.clone();
    let first_cov = b.len() - 8 - cv_block + 12;
    b[first_cov..first_cov + 8].copy_from_slice(&(-1.0f64).to_le_bytes());
    let e = msg(&reseal(b));
    assert!(e.contains("not a covariance"), "{e}");
    // A CV weight without the CV component is refused; without both, the file is valid.
    let without_cv = |cv_weight| Model {
        cv: None,
        config: Config {
            cv_weight,
            ..model.config
        },
        ..model.clone()
    };
    let e = msg(&without_cv(0.5).to_bytes());
    assert!(e.contains("without the constant-velocity block"), "{e}");
    let ok = without_cv(0.0);
    assert_eq!(Model::from_bytes(&ok.to_bytes(), "x").unwrap(), ok);
    // Bad hyperparameters are refused before fitting.
    assert!(
        Model::fit(
            &[],
            Config {
                k: 0,
                ..Config::default()
            },
            1,
            |_| {}
        )
        .is_err()
    );
    // No usable window.
    let short = Track {
        id: 1,
        first: 0,
        points: vec![[0.0, 0.0]; 12],
    };
    let e = Model::fit(&[("s".into(), vec![short])], Config::default(), 1, |_| {}).unwrap_err();
    assert!(
        matches!(e, drcc_host::learned::LearnedError::NoWindow),
        "{e}"
    );
    assert!(e.to_string().contains("13 rows"), "{e}");
}

#[test]
fn metric_helpers_match_hand_computation() {
    // best_of: two samples against a truth; ADE and FDE minimised separately.
    let truth = [[1.0, 0.0], [2.0, 0.0]];
    let a = vec![[1.0, 0.0], [3.0, 0.0]]; // ADE 0.5, FDE 1
    let b = vec![[1.5, 0.0], [2.2, 0.0]]; // ADE 0.35, FDE 0.2
    let c = vec![[1.0, 0.0], [2.1, 0.0]]; // ADE 0.05, FDE 0.1
    let (ade, fde) = drcc_host::scoring::best_of(&[a.clone(), b.clone()], &truth, 2);
    assert!((ade - 0.35).abs() < 1e-12 && (fde - 0.2).abs() < 1e-12);
    let (ade, fde) = drcc_host::scoring::best_of(&[a, b, c], &truth, 1);
    assert!(ade.abs() < 1e-12 && fde.abs() < 1e-12);
    // Mahalanobis: the four points (±1, 0), (0, ±2) have mean 0 and unbiased covariance
    // diag(2/3, 8/3); x = (1, 1) gives 1.5 + 0.375.
    let pts = [[1.0, 0.0], [-1.0, 0.0], [0.0, 2.0], [0.0, -2.0]];
    assert!((drcc_host::scoring::mahalanobis2(&pts, [1.0, 1.0]) - 1.875).abs() < 1e-12);
    // Degenerate covariance: on the mean 0, off it infinite.
    let same = [[1.0, 1.0]; 3];
    assert_eq!(drcc_host::scoring::mahalanobis2(&same, [1.0, 1.0]), 0.0);
    assert!(drcc_host::scoring::mahalanobis2(&same, [1.0, 1.5]).is_infinite());
    // Windows: a 25-row track has 25 − 19 = 6 windows, newest first.
    let tr = Track {
        id: 1,
        first: 0,
        points: (0..25).map(|j| [j as f64, 0.0]).collect(),
    };
    let w = forecast_eval::windows(&[tr]);
    assert_eq!(w.len(), 6);
    assert_eq!(w[0].history[0], [7.0, 0.0]);
    assert_eq!(w[0].history[7], [0.0, 0.0]);
    assert_eq!(w[0].future[0], [8.0, 0.0]);
    assert_eq!(w[5].future[11], [24.0, 0.0]);
}

#[test]
fn on_real_data_the_learned_forecaster_beats_constant_velocity() {
    // Hotel and Zara2, leave-one-scene-out: best-of-20 ADE and FDE lower than CV's, and the
    // 2-σ coverage at 4 s not more than 0.1 below what a right Gaussian forecast of as many
    // samples covers (0.827 for 30), nor above 0.97 (measured: Hotel 0.943, wider than its
    // errors; Zara2 0.893).
    let opts = ForecastEvalOptions {
        scenes: vec![SceneName::Hotel, SceneName::Zara2],
        progress: false,
        ..ForecastEvalOptions::default()
    };
    let r = forecast_eval::run(&common::data(), &opts).unwrap();
    for s in &r {
        assert!(s.windows > 1000, "{}: {}", s.scene, s.windows);
        // The paired difference is the difference of the two means (summed another way), and
        // the learned forecaster's lead is more than two clustered standard errors: in
        // best-of-20, and in the energy score, a proper score that does not reward spread
        // (measured: Hotel −0.128 ± 0.015, Zara2 −0.141 ± 0.013).
        let d = &s.learned_minus_cv;
        for (diff, l, c) in [
            (d.ade12, s.learned.ade12, s.cv.ade12),
            (d.fde12, s.learned.fde12, s.cv.fde12),
            (d.energy10, s.learned.energy10, s.cv.energy10),
        ] {
            assert!((diff.0 - (l - c)).abs() < 1e-12, "{}: {diff:?}", s.scene);
            assert!(
                diff.1 > 0.0 && diff.0 + 2.0 * diff.1 < 0.0,
                "{}: {diff:?}",
                s.scene
            );
        }
        assert!(d.pedestrians > 100 && d.pedestrians < s.windows, "{d:?}");
        assert!(
            s.learned.ade12 < s.cv.ade12,
            "{}: {} vs {}",
            s.scene,
            s.learned.ade12,
            s.cv.ade12
        );
        assert!(
            s.learned.fde12 < s.cv.fde12,
            "{}: {} vs {}",
            s.scene,
            s.learned.fde12,
            s.cv.fde12
        );
        let c = s.learned.inside_2sigma[9];
        let right = drcc_host::scoring::gaussian_coverage(2.0, opts.samples as f64);
        assert!(c > right - 0.1 && c < 0.97, "{}: 2-σ coverage {c}", s.scene);
        // The spread the energy score asks for is within one grid step (19 %) of the learned
        // forecaster's own (measured: Hotel 1.00, Zara2 0.84); the grid's factor 1 is the
        // unscaled score, and no factor scores below the best.
        let grid = &drcc_host::scoring::SPREAD_GRID;
        for a in [&s.cv, &s.learned] {
            assert_eq!(a.energy10_by_spread.len(), grid.len());
            assert_eq!(a.energy10_by_spread[4].to_bits(), a.energy10.to_bits());
            let i = grid.iter().position(|&g| g == a.best_spread).unwrap();
            assert!(
                a.energy10_by_spread
                    .iter()
                    .all(|&e| e >= a.energy10_by_spread[i])
            );
        }
        let i = grid
            .iter()
            .position(|&g| g == s.learned.best_spread)
            .unwrap();
        assert!(
            (3..=5).contains(&i),
            "{}: {}",
            s.scene,
            s.learned.best_spread
        );
    }
}

#[test]
fn an_exported_forecast_file_drives_the_closed_loop() {
    use drcc_host::eval::{self, EvalOptions};
    use drcc_host::forecasters::PredictorChoice;
    let data = common::data();
    let spec = ForecastSpec::default();
    let sc = common::paper_scene(&data, SceneName::Hotel);
    let pr =
        drcc_host::forecasters::build_predictor(&data, &PredictorChoice::Learned(None), &sc, &spec)
            .unwrap();
    let csv = drcc_host::forecasters::export_forecasts(&sc, pr.as_ref(), &spec, 25).unwrap();
    // One line per (row, pedestrian present, sample, step): count the pedestrians directly.
    let pairs: usize = (0..=25)
        .map(|r| sc.crowd.present(r as f64 * 0.4).len())
        .sum();
    assert_eq!(csv.lines().count(), 1 + pairs * spec.samples * spec.steps);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("hotel.csv");
    std::fs::write(&path, &csv).unwrap();
    let opts = EvalOptions {
        runs: vec![1, 2, 3, 4],
        scenes: vec![SceneName::Hotel],
        epsilons: vec![0.05],
        predictor: PredictorChoice::File(path.display().to_string()),
        progress: false,
        ..EvalOptions::default()
    };
    let recs = eval::evaluate(&data, &opts).unwrap();
    assert_eq!(recs.len(), 4);
    for r in &recs {
        assert!(r.error.is_none(), "run {}: {:?}", r.run, r.error);
        assert!(r.metrics.is_some());
    }
    // A file cut off inside a forecast is refused on loading, naming the file and line.
    let per_forecast = spec.samples * spec.steps;
    let cut: String = csv
        .lines()
        .take(1 + per_forecast + 7)
        .collect::<Vec<_>>()
        .join("\n");
    std::fs::write(&path, cut).unwrap();
    let e = eval::evaluate(&data, &opts).unwrap_err().to_string();
    assert!(
        e.contains(&format!("hotel.csv:{}:1:", 2 + per_forecast)) && e.contains("cut off"),
        "{e}"
    );
    // A whole file without one of the needed forecasts makes the run fail with a located error.
    let cut: String = csv
        .lines()
        .take(1 + 3 * per_forecast)
        .collect::<Vec<_>>()
        .join("\n");
    std::fs::write(&path, cut).unwrap();
    let recs = eval::evaluate(&data, &opts).unwrap();
    assert!(
        recs.iter()
            .all(|r| r.error.as_deref().is_some_and(|e| e.contains("hotel.csv"))),
        "{:?}",
        recs[0].error
    );
}

#[test]
fn a_model_file_written_from_the_documented_format_reads_back() {
    // fuzz/seeds/forecaster_model/tiny.dfm was written by a separate Python script from the
    // format in `drcc_host::learned`'s docs (3 windows, k = 4, all flags set).
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../fuzz/seeds/forecaster_model/tiny.dfm");
    let m = Model::load(&path).unwrap();
    assert_eq!(m.windows(), 3);
    assert_eq!(m.hist_len, vec![8, 2, 1]);
    assert_eq!(m.sources, vec!["seed".to_string()]);
    let c = m.config;
    assert_eq!(
        (c.k, c.gamma, c.jitter, c.bandwidth, c.speed_weight),
        (4, 0.5, 0.01, 2.0, 1.0)
    );
    assert!(c.mirror && c.speed_correct && c.normalize);
    // Version 1 had no CV component and no neighbour features.
    assert!(c.cv_weight == 0.0 && m.cv.is_none());
    assert!(c.social_weight == 0.0 && m.social.is_empty() && !m.uses_neighbours());
    // Window 1, step 12: (0.4·12·2, 0.05·12·1); its speed 2.0.
    let at = (HORIZON + 11) * 2;
    assert!((m.future[at] - 9.6).abs() < 1e-6 && (m.future[at + 1] - 0.6).abs() < 1e-6);
    assert_eq!(m.speed, vec![1.0, 2.0, 0.0]);
    assert_eq!(Model::from_bytes(&m.to_bytes(), "x").unwrap(), m);
}

#[test]
fn a_model_fitted_on_the_replayed_recording_is_refused() {
    // A closed loop replays a scene's whole recording (`all_data`), so a model whose training
    // sources include that recording's train part would forecast futures it holds.
    use drcc_host::forecasters::{ForecasterError, PredictorChoice};
    let tracks = straight_walkers(20, 1.0, 3);
    let fit = |sources: &[&str]| {
        let sets: Vec<(String, Vec<Track>)> = sources
            .iter()
            .map(|s| (s.to_string(), tracks.clone()))
            .collect();
        Model::fit(&sets, exact(), 1, |_| {}).unwrap()
    };
    let m = fit(&["crowds_zara01_train.txt", "biwi_hotel_train.txt"]);
    assert_eq!(m.sources_from(SceneName::Hotel), ["biwi_hotel_train.txt"]);
    assert!(m.sources_from(SceneName::Eth).is_empty());
    assert_eq!(
        m.sources_from(SceneName::Zara1),
        ["crowds_zara01_train.txt"]
    );
    // A sequence name is matched whole: students0010 is not students001, and a folder is no
    // part of the name.
    let m2 = fit(&[
        "students0010_train.txt",
        "data/students003.txt",
        "x/biwi_eth",
    ]);
    assert_eq!(m2.sources_from(SceneName::Univ), ["data/students003.txt"]);
    assert_eq!(m2.sources_from(SceneName::Eth), ["x/biwi_eth"]);
    assert!(m2.sources_from(SceneName::Hotel).is_empty());

    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m.dfm");
    m.save(&path).unwrap();
    let data = common::data();
    let spec = ForecastSpec::default();
    let choice = PredictorChoice::Learned(Some(path.display().to_string()));
    let hotel = common::paper_scene(&data, SceneName::Hotel);
    let err = drcc_host::forecasters::build_predictor(&data, &choice, &hotel, &spec)
        .err()
        .expect("refused on Hotel");
    match &err {
        ForecasterError::SeenScene {
            path: p,
            sources,
            scene,
        } => {
            assert_eq!(
                (p, sources.as_slice(), *scene),
                (
                    &path,
                    &["biwi_hotel_train.txt".to_string()][..],
                    SceneName::Hotel
                )
            );
        }
        other => panic!("not a SeenScene error: {other}"),
    }
    let msg = err.to_string();
    assert!(
        msg.contains("biwi_hotel_train.txt") && msg.contains("--scene hotel"),
        "{msg}"
    );
    let eth = common::paper_scene(&data, SceneName::Eth);
    assert!(drcc_host::forecasters::build_predictor(&data, &choice, &eth, &spec).is_ok());
}
