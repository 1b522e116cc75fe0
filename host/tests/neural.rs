//! The neural forecaster (host/src/neural): its inputs against the positions they come from, the
//! speed augmentation against the inputs of scaled positions, the energy-score loss against the
//! f64 scoring rule, the network's constant-velocity start, its indifference to the order and
//! to out-of-range neighbours, the model file's errors, the training's determinism and that it
//! learns a two-way fork, and the shipped models.

use std::path::Path;

use burn::tensor::{Device, Tensor, TensorData};
use drcc_host::data::SceneName;
use drcc_host::neural::features::{self, MASKED, Windows, input, rescale};
use drcc_host::neural::file::Member;
use drcc_host::neural::network::{Weights, energy_loss, layer_shapes};
use drcc_host::neural::train::{self, TrainConfig};
use drcc_host::neural::{
    EGO, HORIZON, ModelFile, NB_FEAT, Neural, PAST, SCALE_FLOOR, SLOTS, default_models,
};
use drcc_host::predict::{ForecastSpec, Predictor, Query};
use drcc_host::scoring::energy_score;
use rand_core::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;

fn unif(rng: &mut Pcg64Mcg, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * drcc_core::rng::uniform(rng)
}

/// A walker's history (newest first) along a gentle curve at `speed`, and neighbours around it.
fn situation(rng: &mut Pcg64Mcg, speed: f64, len: usize) -> (Vec<[f64; 2]>, Vec<[f64; 4]>) {
    let (x0, y0) = (unif(rng, -5.0, 5.0), unif(rng, -5.0, 5.0));
    let h0 = unif(rng, -3.0, 3.0);
    let turn = unif(rng, -0.1, 0.1);
    let mut hist = vec![[x0, y0]];
    let mut heading = h0;
    for _ in 1..len {
        let p = hist[hist.len() - 1];
        hist.push([
            p[0] - speed * 0.4 * heading.cos(),
            p[1] - speed * 0.4 * heading.sin(),
        ]);
        heading += turn;
    }
    let nbs = (0..rng.next_u32() % 12)
        .map(|_| {
            [
                x0 + unif(rng, -3.0, 3.0),
                y0 + unif(rng, -3.0, 3.0),
                unif(rng, -1.5, 1.5),
                unif(rng, -1.5, 1.5),
            ]
        })
        .collect();
    (hist, nbs)
}

#[test]
fn input_matches_the_positions_it_describes() {
    let mut rng = Pcg64Mcg::seed_from_u64(3);
    for _ in 0..200 {
        let len = 2 + (rng.next_u32() % 7) as usize;
        let speed = unif(&mut rng, 0.1, 2.0);
        let (h, n) = situation(&mut rng, speed, len);
        let x = input(&h, &n, None);
        let f = x.frame;
        // The frame: p0 at the origin, p₋₁ straight behind, σ from the speed.
        let back = f.to_local(h[1]);
        assert!(
            (back[0] + speed * 0.4).abs() < 1e-9 && back[1].abs() < 1e-9,
            "{back:?}"
        );
        assert!((f.sigma - (speed * 0.4).max(SCALE_FLOOR)).abs() < 1e-12);
        for (j, q) in h.iter().enumerate().skip(1) {
            let l = [
                f64::from(x.ego[2 * (j - 1)]) * f.sigma,
                f64::from(x.ego[2 * (j - 1) + 1]) * f.sigma,
            ];
            let w = f.to_world(l);
            assert!(
                (w[0] - q[0]).abs() < 1e-5 && (w[1] - q[1]).abs() < 1e-5,
                "{w:?} {q:?}"
            );
            assert_eq!(x.ego[2 * PAST + j - 1], 1.0);
        }
        for j in len..=PAST {
            assert_eq!(x.ego[2 * PAST + j - 1], 0.0);
            assert_eq!(x.ego[2 * (j - 1)], 0.0);
        }
        // Neighbours: every one within 4 m up to 8, nearest first, the rest masked.
        let mut d: Vec<f64> = n
            .iter()
            .map(|m| ((m[0] - h[0][0]).powi(2) + (m[1] - h[0][1]).powi(2)).sqrt())
            .filter(|d| *d <= 4.0)
            .collect();
        d.sort_by(f64::total_cmp);
        let used = d.len().min(8);
        assert_eq!(x.mask[0], 0.0);
        assert_eq!(x.nb[0], [0.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
        for s in 1..SLOTS {
            if s <= used {
                assert_eq!(x.mask[s], 0.0);
                assert!((f64::from(x.nb[s][4]) * 4.0 - d[s - 1]).abs() < 1e-5);
            } else {
                assert_eq!(x.mask[s], MASKED);
            }
        }
    }
}

#[test]
fn speed_augmentation_equals_the_input_of_scaled_positions() {
    let mut rng = Pcg64Mcg::seed_from_u64(5);
    let mut checked = 0;
    for _ in 0..400 {
        let len = 2 + (rng.next_u32() % 7) as usize;
        let c = unif(&mut rng, 0.6, 1.7);
        let speed = unif(&mut rng, 0.05, 2.5);
        let (h, n) = situation(&mut rng, speed, len);
        // The function's stated domain: σ on the same side of its floor, nobody crossing 4 m.
        let stride = speed * 0.4;
        if (stride > SCALE_FLOOR) != (c * stride > SCALE_FLOOR) {
            continue;
        }
        let p0 = h[0];
        let near = |m: &[f64; 4], k: f64| {
            ((m[0] - p0[0]).powi(2) + (m[1] - p0[1]).powi(2)).sqrt() * k <= 4.0
        };
        if n.iter().any(|m| near(m, 1.0) != near(m, c)) {
            continue;
        }
        let future: Vec<[f64; 2]> = (1..=HORIZON)
            .map(|k| [p0[0] + 0.3 * k as f64, p0[1] - 0.1 * k as f64])
            .collect();
        let scale = |q: [f64; 2]| [p0[0] + c * (q[0] - p0[0]), p0[1] + c * (q[1] - p0[1])];
        let hs: Vec<[f64; 2]> = h.iter().map(|q| scale(*q)).collect();
        let ns: Vec<[f64; 4]> = n
            .iter()
            .map(|m| {
                // Velocities scale with the positions.
                let p = scale([m[0], m[1]]);
                [p[0], p[1], c * m[2], c * m[3]]
            })
            .collect();
        let fs: Vec<[f64; 2]> = future.iter().map(|q| scale(*q)).collect();
        let (a, b) = (input(&h, &n, None), input(&hs, &ns, None));
        let mut ego = a.ego;
        let mut nb: Vec<f32> = a.nb.iter().flatten().copied().collect();
        let (mut sigma, mut stride32) = (a.frame.sigma as f32, a.frame.stride as f32);
        let mut fut: Vec<f32> = future
            .iter()
            .flat_map(|q| a.frame.to_local(*q).map(|v| v as f32))
            .collect();
        rescale(
            &mut ego,
            &mut nb,
            &a.mask,
            &mut sigma,
            &mut stride32,
            &mut fut,
            c as f32,
        );
        let tol = 2e-4;
        for (u, v) in ego.iter().zip(&b.ego) {
            assert!((u - v).abs() < tol * (1.0 + v.abs()), "ego {u} vs {v}");
        }
        for (u, v) in nb.iter().zip(b.nb.iter().flatten()) {
            assert!((u - v).abs() < tol * (1.0 + v.abs()), "nb {u} vs {v}");
        }
        assert!((f64::from(sigma) - b.frame.sigma).abs() < 1e-5);
        assert!((f64::from(stride32) - b.frame.stride).abs() < 1e-5);
        let fb: Vec<f32> = fs
            .iter()
            .flat_map(|q| b.frame.to_local(*q).map(|v| v as f32))
            .collect();
        for (u, v) in fut.iter().zip(&fb) {
            assert!((u - v).abs() < 1e-4, "future {u} vs {v}");
        }
        checked += 1;
    }
    assert!(checked > 100, "only {checked} cases in the domain");
}

#[test]
fn energy_loss_matches_the_f64_energy_score() {
    let mut rng = Pcg64Mcg::seed_from_u64(9);
    let (b, m, d) = (5, 8, 2 * HORIZON);
    let x: Vec<f32> = (0..b * m * d)
        .map(|_| unif(&mut rng, -3.0, 3.0) as f32)
        .collect();
    let y: Vec<f32> = (0..b * d)
        .map(|_| unif(&mut rng, -3.0, 3.0) as f32)
        .collect();
    let device = Device::flex();
    let xt = Tensor::<3>::from_data(TensorData::new(x.clone(), [b, m, d]), &device);
    let yt = Tensor::<2>::from_data(TensorData::new(y.clone(), [b, d]), &device);
    let (es, ade) = energy_loss(xt, yt);
    let (es, ade) = (
        f64::from(es.into_scalar::<f32>()),
        f64::from(ade.into_scalar::<f32>()),
    );
    let (mut want, mut want_ade) = (0.0, 0.0);
    for i in 0..b {
        let samples: Vec<Vec<[f64; 2]>> = (0..m)
            .map(|j| {
                (0..HORIZON)
                    .map(|k| {
                        let at = (i * m + j) * d + 2 * k;
                        [f64::from(x[at]), f64::from(x[at + 1])]
                    })
                    .collect()
            })
            .collect();
        let truth = |k: usize| [f64::from(y[i * d + 2 * k]), f64::from(y[i * d + 2 * k + 1])];
        want += energy_score(&samples, 0..HORIZON, truth) / b as f64;
        let truth_path: Vec<[f64; 2]> = (0..HORIZON).map(truth).collect();
        want_ade += drcc_host::scoring::best_of(&samples, &truth_path, HORIZON).0 / b as f64;
    }
    // f32 sums, and the 10⁻⁸ under each root (at most 10⁻⁴/(2(M−1)) on the pair term).
    assert!(
        (es - want).abs() < 1e-4 * (1.0 + want.abs()),
        "{es} vs {want}"
    );
    assert!((ade - want_ade).abs() < 1e-4, "{ade} vs {want_ade}");
}

fn member(weights: Weights, seed: u64) -> Member {
    Member {
        weights,
        seed,
        best_epoch: 1,
        log: vec![train::EpochLog {
            epoch: 1,
            train_energy: 1.5,
            val_energy: 1.25,
            val_best_ade: 0.5,
            seconds: 2.0,
        }],
    }
}

fn model(weights: Weights) -> ModelFile {
    ensemble(vec![member(weights, 1)])
}

fn ensemble(members: Vec<Member>) -> ModelFile {
    ModelFile {
        members,
        windows: 0,
        sources: vec!["biwi_hotel_train".into()],
    }
}

fn spec(samples: usize) -> ForecastSpec {
    ForecastSpec {
        samples,
        steps: HORIZON,
        dt: 0.4,
    }
}

#[test]
fn an_untrained_decoder_of_zeros_forecasts_constant_velocity() {
    let mut w = Weights::init(4);
    let last = w.layers.len() - 1;
    w.layers[last].weight.fill(0.0);
    w.layers[last].bias.fill(0.0);
    let nf = Neural::new(model(w), "zero");
    let mut rng = Pcg64Mcg::seed_from_u64(1);
    let (h, n) = situation(&mut rng, 1.3, 8);
    let v = [(h[0][0] - h[1][0]) / 0.4, (h[0][1] - h[1][1]) / 0.4];
    let s = nf
        .predict(&Query::untimed(1, &h, &n), &spec(5), &mut rng)
        .unwrap();
    assert_eq!(s.len(), 5);
    // Only the 0.4 s grid.
    let other = ForecastSpec { dt: 0.1, ..spec(5) };
    let e = nf
        .predict(&Query::untimed(1, &h, &n), &other, &mut rng)
        .unwrap_err();
    assert_eq!(
        e.to_string(),
        "the neural forecaster works on a 0.4 s grid, not 0.1 s"
    );
    for path in &s {
        for (k, p) in path.iter().enumerate() {
            let t = 0.4 * (k + 1) as f64;
            let cv = [h[0][0] + v[0] * t, h[0][1] + v[1] * t];
            assert!(
                (p[0] - cv[0]).abs() < 1e-4 && (p[1] - cv[1]).abs() < 1e-4,
                "{p:?} {cv:?}"
            );
        }
    }
}

#[test]
fn forecasts_ignore_the_neighbours_order_and_those_out_of_range() {
    let nf = Neural::new(model(Weights::init(8)), "random");
    let mut rng = Pcg64Mcg::seed_from_u64(2);
    for _ in 0..20 {
        let (h, mut n) = situation(&mut rng, 1.0, 8);
        let run = |n: &[[f64; 4]]| {
            let mut r = Pcg64Mcg::seed_from_u64(77);
            nf.predict(&Query::untimed(1, &h, n), &spec(6), &mut r)
                .unwrap()
        };
        let a = run(&n);
        n.reverse();
        n.push([h[0][0] + 4.5, h[0][1], 0.0, 0.0]);
        let b = run(&n);
        assert_eq!(a, b);
        // A neighbour in range changes the forecast (the attention is not dead).
        n.push([h[0][0] + 0.5, h[0][1] + 0.2, -1.0, 0.0]);
        assert_ne!(run(&n), a);
    }
}

#[test]
fn the_model_file_round_trips_and_names_what_is_wrong() {
    let dir = tempfile::tempdir().unwrap();
    let f = model(Weights::init(3));
    let path = dir.path().join("m.dnf");
    f.save(&path).unwrap();
    assert_eq!(ModelFile::load(&path).unwrap(), f);
    let bytes = std::fs::read(&path).unwrap();
    let try_bytes = |b: &[u8]| {
        ModelFile::from_bytes(b, Path::new("x.dnf"))
            .unwrap_err()
            .to_string()
    };
    let mut damaged = bytes.clone();
    damaged[bytes.len() / 2] ^= 1;
    assert!(
        try_bytes(&damaged).contains("checksum mismatch"),
        "{}",
        try_bytes(&damaged)
    );
    let mut v3 = bytes.clone();
    v3[8] = 3;
    assert!(
        try_bytes(&v3).contains("format version 3"),
        "{}",
        try_bytes(&v3)
    );
    assert!(try_bytes(&bytes[..bytes.len() - 100]).contains("checksum"));
    assert!(try_bytes(b"DRCCSARL\x01\0\0\0").contains("not a neural forecaster model"));
    let missing = ModelFile::load(&dir.path().join("none.dnf"))
        .unwrap_err()
        .to_string();
    assert!(
        missing.contains("none.dnf") && missing.contains("fit-forecaster --kind neural"),
        "{missing}"
    );
    // A model of another shape (re-checksummed, so only the shape is wrong).
    let mut other = f.clone();
    other.members[0].weights.layers[0].fan_out += 1;
    let mut b = other.to_bytes();
    let n = b.len() - 8;
    let sum = drcc_host::seeds::fnv1a(&b[..n]);
    b[n..].copy_from_slice(&sum.to_le_bytes());
    let e = try_bytes(&b);
    assert!(e.contains("layer 0 is"), "{e}");
    assert_eq!(layer_shapes().len(), f.members[0].weights.layers.len());
}

/// Version 1 bytes of a one-network model, written here from the layout in
/// host/src/neural/file.rs's docs (not by the code under test).
fn version1_bytes(m: &Member, windows: u32, sources: &[&str]) -> Vec<u8> {
    let mut b = b"DRCCNFM1".to_vec();
    let u = |b: &mut Vec<u8>, v: u32| b.extend_from_slice(&v.to_le_bytes());
    u(&mut b, 1);
    b.extend_from_slice(&m.seed.to_le_bytes());
    u(&mut b, m.best_epoch);
    u(&mut b, windows);
    u(&mut b, sources.len() as u32);
    for s in sources {
        u(&mut b, s.len() as u32);
        b.extend_from_slice(s.as_bytes());
    }
    u(&mut b, m.log.len() as u32);
    for e in &m.log {
        u(&mut b, e.epoch);
        for v in [e.train_energy, e.val_energy, e.val_best_ade, e.seconds] {
            b.extend_from_slice(&v.to_le_bytes());
        }
    }
    for v in [EGO, NB_FEAT, SLOTS, 128, 64, 32, 16, HORIZON] {
        u(&mut b, v as u32);
    }
    for v in [0.16f32, 4.0, 2.0, 0.3] {
        b.extend_from_slice(&v.to_le_bytes());
    }
    u(&mut b, m.weights.layers.len() as u32);
    for l in &m.weights.layers {
        u(&mut b, l.fan_in as u32);
        u(&mut b, l.fan_out as u32);
    }
    for l in &m.weights.layers {
        for v in l.weight.iter().chain(&l.bias) {
            b.extend_from_slice(&v.to_le_bytes());
        }
    }
    let sum = drcc_host::seeds::fnv1a(&b);
    b.extend_from_slice(&sum.to_le_bytes());
    b
}

#[test]
fn ensembles_round_trip_join_and_read_version_1() {
    let (a, b, c) = (
        member(Weights::init(1), 1),
        member(Weights::init(2), 2),
        member(Weights::init(3), 3),
    );
    // Two members round-trip, in order.
    let two = ensemble(vec![a.clone(), b.clone()]);
    let got = ModelFile::from_bytes(&two.to_bytes(), Path::new("two.dnf")).unwrap();
    assert_eq!(got, two);
    // A version-1 file is one member.
    let v1 = version1_bytes(&c, 17, &["biwi_hotel_train", "crowds_zara01_train"]);
    let got = ModelFile::from_bytes(&v1, Path::new("v1.dnf")).unwrap();
    assert_eq!(got.members, vec![c.clone()]);
    assert_eq!(got.windows, 17);
    assert_eq!(got.sources, ["biwi_hotel_train", "crowds_zara01_train"]);
    // A flipped weight in the second member is caught by the checksum.
    let mut bytes = two.to_bytes();
    let at = bytes.len() - 100;
    bytes[at] ^= 0x10;
    let e = ModelFile::from_bytes(&bytes, Path::new("two.dnf")).unwrap_err();
    assert!(e.to_string().contains("checksum mismatch"), "{e}");
    // Joining: the members in order; other training files, or a repeated seed, are refused.
    let joined = ModelFile::join(vec![two.clone(), model(c.weights.clone())]);
    assert!(joined.is_err(), "seed 1 twice");
    let mut third = ensemble(vec![c.clone()]);
    let joined = ModelFile::join(vec![two.clone(), third.clone()]).unwrap();
    assert_eq!(joined.members, vec![a, b, c]);
    third.sources = vec!["crowds_zara01_train".into()];
    let e = ModelFile::join(vec![two, third]).unwrap_err();
    assert!(e.contains("model 2 was trained on other files"), "{e}");
}

#[test]
fn non_finite_numbers_behind_a_good_checksum_are_refused() {
    // Written from the documented layout with a correct checksum, so only the number is wrong.
    let read =
        |m: &Member| ModelFile::from_bytes(&version1_bytes(m, 5, &["a"]), Path::new("n.dnf"));
    let good = member(Weights::init(4), 4);
    assert_eq!(read(&good).unwrap().members, vec![good.clone()]);
    for (field, value) in [
        (0, f32::NAN),
        (1, f32::NAN),
        (2, f32::INFINITY),
        (3, f32::NEG_INFINITY),
    ] {
        let mut m = good.clone();
        m.log.push(train::EpochLog {
            epoch: 2,
            ..m.log[0]
        });
        let e = &mut m.log[1];
        *[
            &mut e.train_energy,
            &mut e.val_energy,
            &mut e.val_best_ade,
            &mut e.seconds,
        ][field] = value;
        let e = read(&m).unwrap_err().to_string();
        assert!(
            e.starts_with("n.dnf: ") && e.contains("epoch 2") && e.contains("non-finite"),
            "{e}"
        );
    }
    let mut m = good.clone();
    m.weights.layers[3].bias[5] = f32::NAN;
    let e = read(&m).unwrap_err().to_string();
    assert!(e.contains("layer 3 holds a non-finite weight"), "{e}");
}

/// The weights of a network that forecasts constant velocity shifted sideways by `dy` metres
/// times σ at every step (a zero last layer but for the bias of the y outputs).
fn shifted(seed: u64, dy: f32) -> Weights {
    let mut w = Weights::init(seed);
    let last = w.layers.len() - 1;
    w.layers[last].weight.fill(0.0);
    for (k, b) in w.layers[last].bias.iter_mut().enumerate() {
        *b = if k % 2 == 1 { dy } else { 0.0 };
    }
    w
}

#[test]
fn an_ensemble_mixes_its_members_samples_in_equal_shares() {
    // Member 1 forecasts to the left of constant velocity, member 2 to the right: each
    // sample's side says which member drew it.
    let nf = Neural::new(
        ensemble(vec![
            member(shifted(1, 1.0), 1),
            member(shifted(2, -1.0), 2),
            member(shifted(3, -1.0), 3),
        ]),
        "three",
    );
    let hist: Vec<[f64; 2]> = (0..8).rev().map(|k| [0.5 * k as f64, 0.0]).collect();
    let mut rng = Pcg64Mcg::seed_from_u64(5);
    let left = |s: &Vec<Vec<[f64; 2]>>| s.iter().filter(|p| p[0][1] > 0.0).count();
    // 30 samples of 3 members: exactly 10 from each, every time, and every sample lies on one
    // of the two paths (σ = 0.5 m here: 0.5 m strides).
    for _ in 0..20 {
        let s = nf
            .predict(&Query::untimed(0, &hist, &[]), &spec(30), &mut rng)
            .unwrap();
        assert_eq!(left(&s), 10);
        for p in &s {
            assert!((p[0][1].abs() - 0.5).abs() < 1e-4, "{:?}", p[0]);
        }
    }
    // One sample at a time: from member 1 a third of the time (binomial, n = 3000: 4.3
    // standard errors of 0.0086 either way).
    let n = 3000;
    let ones: usize = (0..n)
        .map(|_| {
            let s = nf
                .predict(&Query::untimed(0, &hist, &[]), &spec(1), &mut rng)
                .unwrap();
            left(&s)
        })
        .sum();
    let share = ones as f64 / n as f64;
    assert!(
        (share - 1.0 / 3.0).abs() < 0.037,
        "member 1's share {share}"
    );
}

/// Walkers along x at 1.2 m/s who, after the forecast time, veer 45° left or right with equal
/// odds: a two-mode future that constant velocity cannot forecast.
fn fork_windows(n: usize, seed: u64) -> Windows {
    let mut rng = Pcg64Mcg::seed_from_u64(seed);
    let mut sets = Vec::new();
    let mut tracks = Vec::new();
    for i in 0..n {
        let y0 = 10.0 * i as f64;
        let side = if rng.next_u32() & 1 == 0 { 1.0 } else { -1.0 };
        let mut pts = Vec::new();
        for k in 0..8 {
            pts.push([0.48 * k as f64 + 0.01 * unif(&mut rng, -1.0, 1.0), y0]);
        }
        let p = pts[7];
        for k in 1..=HORIZON {
            let d = 0.48 * k as f64 * std::f64::consts::FRAC_1_SQRT_2;
            pts.push([p[0] + d, p[1] + side * d]);
        }
        tracks.push(drcc_host::data::Track {
            id: i as u32,
            first: 100 * i as i64,
            points: pts,
        });
    }
    sets.push(("fork".to_string(), tracks));
    let mut w = features::windows(&sets, || 0.0);
    // Keep only the forecasts at the fork (8 observed positions).
    let keep: Vec<usize> = (0..w.len()).filter(|&i| w.hist_len[i] == 8).collect();
    let pick = |v: &Vec<f32>, k: usize| -> Vec<f32> {
        keep.iter()
            .flat_map(|&i| v[i * k..][..k].to_vec())
            .collect()
    };
    w = Windows {
        ego: pick(&w.ego, EGO),
        nb: pick(&w.nb, SLOTS * NB_FEAT),
        mask: pick(&w.mask, SLOTS),
        sigma: pick(&w.sigma, 1),
        stride: pick(&w.stride, 1),
        future: pick(&w.future, 2 * HORIZON),
        hist_len: keep.iter().map(|&i| w.hist_len[i]).collect(),
    };
    w
}

/// A validation score that is not finite stops training (the model file would refuse its
/// record), as a non-finite loss does.
#[test]
fn a_non_finite_validation_score_stops_training() {
    let (tr, mut va) = (fork_windows(64, 1), fork_windows(16, 2));
    let cfg = TrainConfig {
        epochs: 3,
        ..small_config()
    };
    assert!(train::train(&tr, &va, &cfg, 7, |_, _, _, _| {}).is_ok());
    va.future[5] = f32::INFINITY;
    let e = train::train(&tr, &va, &cfg, 7, |_, _, _, _| {}).unwrap_err();
    assert_eq!(e, train::TrainError::Diverged(1), "{e}");
    assert!(
        e.to_string().contains("validation score is not finite"),
        "{e}"
    );
}

fn small_config() -> TrainConfig {
    TrainConfig {
        epochs: 150,
        batch: 64,
        samples: 8,
        learning_rate: 3e-3,
        patience: 150,
        val_windows: 200,
        max_minutes: 5.0,
        speed_augment: 1.0,
        variety: 0.0,
    }
}

#[test]
fn training_is_deterministic_and_learns_a_fork() {
    let (tr, va) = (fork_windows(600, 1), fork_windows(100, 2));
    assert_eq!(tr.len(), 600);
    let cfg = TrainConfig {
        epochs: 2,
        ..small_config()
    };
    let a = train::train(&tr, &va, &cfg, 7, |_, _, _, _| {}).unwrap();
    let b = train::train(&tr, &va, &cfg, 7, |_, _, _, _| {}).unwrap();
    assert_eq!(a.weights, b.weights, "same seed, same model");
    let c = train::train(&tr, &va, &cfg, 8, |_, _, _, _| {}).unwrap();
    assert_ne!(a.weights, c.weights);

    let t = train::train(&tr, &va, &small_config(), 7, |_, _, _, _| {}).unwrap();
    let first = t.log[0].val_energy;
    let best = t
        .log
        .iter()
        .map(|l| l.val_energy)
        .fold(f32::INFINITY, f32::min);
    assert!(best < 0.6 * first, "validation energy {first} → {best}");
    // The trained forecaster splits its samples between the two branches, each near its path.
    let nf = Neural::new(model(t.weights), "fork");
    let hist: Vec<[f64; 2]> = (0..8).rev().map(|k| [0.48 * k as f64, 0.0]).collect();
    let mut rng = Pcg64Mcg::seed_from_u64(3);
    let s = nf
        .predict(&Query::untimed(0, &hist, &[]), &spec(200), &mut rng)
        .unwrap();
    let end = 0.48 * HORIZON as f64 * std::f64::consts::FRAC_1_SQRT_2;
    let left = s.iter().filter(|p| p[HORIZON - 1][1] > 0.0).count() as f64 / 200.0;
    assert!((0.3..=0.7).contains(&left), "share turning left {left}");
    let near = s
        .iter()
        .filter(|p| {
            let q = p[HORIZON - 1];
            ((q[0] - hist[0][0] - end).powi(2) + (q[1].abs() - end).powi(2)).sqrt() < 0.6
        })
        .count();
    let ends: Vec<[f64; 2]> = s.iter().take(20).map(|p| p[HORIZON - 1]).collect();
    assert!(
        near >= 150,
        "{near} of 200 samples end within 0.6 m of a branch ({end}: {ends:?}), val {first} → {best}"
    );
}

#[test]
fn shipped_models_are_valid_and_held_out() {
    for scene in [
        SceneName::Eth,
        SceneName::Hotel,
        SceneName::Univ,
        SceneName::Zara1,
        SceneName::Zara2,
    ] {
        let path = default_models().replace("{scene}", scene.as_str());
        let m = ModelFile::load(Path::new(&path)).unwrap_or_else(|e| panic!("{e}"));
        assert!(m.sources_from(scene).is_empty(), "{path} saw {scene:?}");
        assert!(!m.sources.is_empty() && !m.members.is_empty());
        for mb in &m.members {
            assert!(mb.log.len() >= mb.best_epoch as usize && mb.best_epoch >= 1);
        }
        // A straight walker: the sample mean stays within 1 m of constant velocity at 4.8 s.
        let nf = Neural::new(m, "shipped");
        let hist: Vec<[f64; 2]> = (0..8).rev().map(|k| [0.5 * k as f64, 1.0]).collect();
        let mut rng = Pcg64Mcg::seed_from_u64(11);
        let s = nf
            .predict(&Query::untimed(0, &hist, &[]), &spec(100), &mut rng)
            .unwrap();
        let mean = s.iter().fold([0.0; 2], |a, p| {
            [
                a[0] + p[HORIZON - 1][0] / 100.0,
                a[1] + p[HORIZON - 1][1] / 100.0,
            ]
        });
        let cv = [3.5 + 0.5 * HORIZON as f64, 1.0];
        let err = ((mean[0] - cv[0]).powi(2) + (mean[1] - cv[1]).powi(2)).sqrt();
        assert!(err < 1.0, "{path}: mean end {mean:?} vs {cv:?}");
    }
}

mod common;

#[test]
fn the_commands_train_run_and_refuse_wrong_models() {
    let dir = tempfile::tempdir().unwrap();
    // One epoch of Univ's fold with `members` networks from `seed` on, into `out`.
    let fit = |members: &str, seed: &str, out: &Path| {
        let args = [
            "fit-forecaster",
            "--kind",
            "neural",
            "--scene",
            "univ",
            "--epochs",
            "1",
            "--members",
            members,
            "--seed",
            seed,
            "--quiet",
        ];
        common::drcc_ok(&args, Some(out))
    };
    // One epoch end to end: the model, its log and its loss curve, and the model loads.
    let out = dir.path().join("fit");
    let o = fit("2", "1", &out);
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("training windows") && e.contains("wrote"), "{e}");
    let model = out.join("forecaster-univ.dnf");
    let m = ModelFile::load(&model).unwrap();
    assert_eq!(m.members.len(), 2);
    assert!(m.members.iter().all(|mb| mb.log.len() == 1));
    assert_eq!([m.members[0].seed, m.members[1].seed], [1, 2]);
    // The members trained side by side are those trained alone (seed 2 on its own).
    let alone = dir.path().join("alone");
    fit("1", "2", &alone);
    let two = ModelFile::load(&alone.join("forecaster-univ.dnf")).unwrap();
    let (a, b) = (&two.members[0], &m.members[1]);
    assert!(
        a.weights == b.weights && a.seed == b.seed && a.best_epoch == b.best_epoch,
        "seed 2 trained beside seed 1 differs from seed 2 trained alone"
    );
    let energies = |m: &Member| -> Vec<[f32; 3]> {
        m.log
            .iter()
            .map(|l| [l.train_energy, l.val_energy, l.val_best_ade])
            .collect()
    };
    assert_eq!(energies(a), energies(b));
    // --join: seed 2 twice is refused; the univ model as eth's held-out model too.
    let join = |scene: &str, files: &str| {
        let args = [
            "fit-forecaster",
            "--kind",
            "neural",
            "--scene",
            scene,
            "--join",
            files,
            "--quiet",
        ];
        let o = common::drcc(&args, Some(&dir.path().join("joined")));
        assert!(!o.status.success());
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    let alone_file = alone.join("forecaster-univ.dnf");
    let e = join(
        "univ",
        &format!("{},{}", model.display(), alone_file.display()),
    );
    assert!(e.contains("seed 2"), "{e}");
    let e = join("eth", &alone_file.display().to_string());
    assert!(e.contains("biwi_eth"), "{e}");
    assert!(m.sources_from(SceneName::Univ).is_empty() && !m.sources.is_empty());
    let svg = std::fs::read_to_string(out.join("forecaster-univ-loss.svg")).unwrap();
    assert!(svg.contains("energy score by epoch"));
    let log: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("forecaster-univ-training.json")).unwrap())
            .unwrap();
    assert_eq!(log["members"][1]["seed"], 2);
    assert_eq!(log["members"][1]["log"].as_array().map(Vec::len), Some(1));

    let bad = common::drcc(&["fit-forecaster", "--kind", "deep", "--quiet"], Some(&out));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("learned or neural"));

    // The shipped models in the closed loop.
    let o = common::drcc_ok(
        &[
            "eval",
            "--scenes",
            "hotel",
            "--runs",
            "1..2",
            "--eps",
            "0.05",
            "--forecaster",
            "neural",
            "--quiet",
        ],
        Some(&dir.path().join("eval")),
    );
    assert!(o.status.success());
    let md = std::fs::read_to_string(dir.path().join("eval/eval.md")).unwrap();
    assert!(md.contains("neural"), "{md}");

    // A missing model, and a model trained on the replayed recording.
    let missing = format!("neural:{}/none-{{scene}}.dnf", dir.path().display());
    let o = common::drcc(
        &[
            "eval",
            "--scenes",
            "hotel",
            "--runs",
            "1..1",
            "--forecaster",
            &missing,
            "--quiet",
        ],
        Some(&dir.path().join("e2")),
    );
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success()
            && e.contains("none-hotel.dnf")
            && e.contains("fit-forecaster --kind neural"),
        "{e}"
    );
    let seen = format!("neural:{}", model.display());
    let o = common::drcc(
        &[
            "eval",
            "--scenes",
            "univ",
            "--runs",
            "1..1",
            "--forecaster",
            &seen,
            "--quiet",
        ],
        Some(&dir.path().join("e3")),
    );
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{e}");
    let hotel_model = default_models().replace("{scene}", "hotel");
    let o = common::drcc(
        &[
            "eval",
            "--scenes",
            "eth",
            "--runs",
            "1..1",
            "--forecaster",
            &format!("neural:{hotel_model}"),
            "--quiet",
        ],
        Some(&dir.path().join("e4")),
    );
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && e.contains("biwi_eth") && e.contains("eth recording"),
        "{e}"
    );
}
