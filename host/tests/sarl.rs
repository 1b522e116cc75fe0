//! CrowdNav's SARL piece by piece against oracles written here: the joint state worked by
//! hand, the action space from its closed form, the value network against a plain `f64`
//! re-implementation of `sarl.py`'s forward pass (and its invariance to the humans' order), the
//! greedy action against a brute-force argmax with that oracle, CrowdNav's reward rules on
//! hand-built scenes, the segment distance against dense sampling, the model file's errors,
//! training's determinism and its imitation loss, the deployed planner's rules, and the shipped
//! model's CrowdNav test.

use std::path::Path;

use drcc_host::crowd::Human;
use drcc_host::planners::sarl::env::{EnvConfig, StepInfo, TrainEnv, point_to_segment_dist};
use drcc_host::planners::sarl::network::{
    HumanState, JOINT_STATE_DIM, ModelFile, RobotState, SELF_STATE_DIM, Weights, joint_state,
};
use drcc_host::planners::sarl::train::{self, TrainConfig};
use drcc_host::planners::sarl::{
    GAMMA, SarlConfig, SarlDeploy, SarlModel, SarlPlanner, action_space, default_model_path,
    lookahead_reward, propagate,
};
use drcc_host::planners::{PedestrianForecast, Planner, PlannerInput};
use drcc_host::replay::Interpolation;

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * (1.0 + b.abs())
}

#[test]
fn joint_state_matches_a_hand_worked_case() {
    // Robot at the origin heading for (0, 4): the goal frame is the world turned by 90°, so a
    // world vector (x, y) reads (y, −x).
    let robot = RobotState {
        position: [0.0, 0.0],
        velocity: [0.2, 0.5],
        radius: 0.3,
        goal: [0.0, 4.0],
        v_pref: 1.0,
    };
    let human = HumanState {
        position: [1.0, 2.0],
        velocity: [0.5, 0.0],
        radius: 0.25,
    };
    let s = joint_state(&robot, &human);
    let expect = [
        4.0,         // d_g
        1.0,         // v_pref
        0.0,         // θ
        0.3,         // r
        0.5,         // v_x = v_y(world)
        -0.2,        // v_y = −v_x(world)
        2.0,         // p_x1
        -1.0,        // p_y1
        0.0,         // v_x1
        -0.5,        // v_y1
        0.25,        // r_1
        5f64.sqrt(), // d_a
        0.55,        // r + r_1
    ];
    for (i, (a, b)) in s.iter().zip(expect).enumerate() {
        assert!(close(f64::from(*a), b, 1e-6), "entry {i}: {a} vs {b}");
    }
}

#[test]
fn action_space_is_crowdnavs() {
    let a = action_space(0.7);
    assert_eq!(a.len(), 81);
    assert_eq!(a[0], [0.0, 0.0]);
    // Speeds (e^{(i+1)/5} − 1)/(e − 1)·v_pref, worked out: 0.12885, 0.28623, 0.47845, 0.71325,
    // 1 (× 0.7).
    let speeds = [0.128_851, 0.286_231, 0.478_454, 0.713_244, 1.0];
    for j in 0..16 {
        let heading = 2.0 * std::f64::consts::PI * j as f64 / 16.0;
        for (i, s) in speeds.iter().enumerate() {
            let u = a[1 + 5 * j + i];
            assert!(close(u[0].hypot(u[1]), 0.7 * s, 1e-5), "{j} {i}: {u:?}");
            if i > 0 {
                let ang = u[1].atan2(u[0]).rem_euclid(2.0 * std::f64::consts::PI);
                assert!((ang - heading).abs() < 1e-9, "{j} {i}: {ang} vs {heading}");
            }
        }
    }
}

/// `sarl.py`'s `ValueNetwork.forward` for one state `[H][13]`, written out in `f64` from the
/// weights (input-major).
fn oracle_value(w: &Weights, state: &[[f32; JOINT_STATE_DIM]]) -> f64 {
    let layer = |l: usize, x: &[f64], relu: bool| -> Vec<f64> {
        let lw = &w.layers[l];
        assert_eq!(x.len(), lw.fan_in);
        (0..lw.fan_out)
            .map(|o| {
                let mut v = f64::from(lw.bias[o]);
                for (i, xi) in x.iter().enumerate() {
                    v += xi * f64::from(lw.weight[i * lw.fan_out + o]);
                }
                if relu { v.max(0.0) } else { v }
            })
            .collect()
    };
    let h = state.len();
    let e: Vec<Vec<f64>> = state
        .iter()
        .map(|s| {
            let x: Vec<f64> = s.iter().map(|v| f64::from(*v)).collect();
            let a = layer(0, &x, true);
            layer(1, &a, true)
        })
        .collect();
    let feats: Vec<Vec<f64>> = e
        .iter()
        .map(|ei| {
            let a = layer(2, ei, true);
            layer(3, &a, false)
        })
        .collect();
    let mean: Vec<f64> = (0..e[0].len())
        .map(|k| e.iter().map(|ei| ei[k]).sum::<f64>() / h as f64)
        .collect();
    let scores: Vec<f64> = e
        .iter()
        .map(|ei| {
            let x: Vec<f64> = ei.iter().chain(&mean).copied().collect();
            let a = layer(4, &x, true);
            let b = layer(5, &a, true);
            layer(6, &b, false)[0]
        })
        .collect();
    let z: f64 = scores.iter().map(|s| s.exp()).sum();
    let mut crowd = vec![0.0; feats[0].len()];
    for (f, s) in feats.iter().zip(&scores) {
        for (c, v) in crowd.iter_mut().zip(f) {
            *c += s.exp() / z * v;
        }
    }
    let x: Vec<f64> = state[0][..SELF_STATE_DIM]
        .iter()
        .map(|v| f64::from(*v))
        .chain(crowd)
        .collect();
    let a = layer(7, &x, true);
    let b = layer(8, &a, true);
    let c = layer(9, &b, true);
    layer(10, &c, false)[0]
}

fn scene(humans: usize, k: usize) -> (RobotState, Vec<HumanState>) {
    let robot = RobotState {
        position: [0.1 * k as f64, -4.0],
        velocity: [0.1, 0.6],
        radius: 0.3,
        goal: [0.0, 4.0],
        v_pref: 1.0,
    };
    let hs = (0..humans)
        .map(|i| {
            let a = 0.7 * i as f64 + 0.3 * k as f64;
            HumanState {
                position: [3.0 * a.cos(), 2.0 * a.sin() - 1.0],
                velocity: [-0.8 * a.sin(), 0.5 * a.cos()],
                radius: 0.3,
            }
        })
        .collect();
    (robot, hs)
}

/// A model with `weights` (no training record).
fn model_of(weights: Weights) -> SarlModel {
    SarlModel::new(
        ModelFile {
            weights,
            seed: 0,
            il_episodes: 0,
            rl_episodes: 0,
        },
        "test",
    )
}

fn model(seed: u64) -> SarlModel {
    model_of(Weights::init(seed))
}

/// PyTorch's initialisation with every weight ×4: a network whose attention and pooling move
/// its value far more than a fresh one's (where they hide under 1e-4), and the shipped model.
fn sharp_and_trained() -> Vec<Weights> {
    let mut sharp = Weights::init(7);
    for l in &mut sharp.layers {
        l.weight.iter_mut().for_each(|w| *w *= 4.0);
    }
    let shipped = ModelFile::load(&default_model_path()).unwrap().weights;
    vec![sharp, shipped]
}

#[test]
fn network_matches_the_f64_oracle_and_ignores_the_humans_order() {
    assert_eq!(Weights::init(7).parameter_count(), 96_502);
    for w in sharp_and_trained() {
        check_network(&w);
    }
}

fn check_network(w: &Weights) {
    let m = model_of(w.clone());
    for humans in [1usize, 2, 5, 9] {
        let batch: Vec<Vec<[f32; JOINT_STATE_DIM]>> = (0..4)
            .map(|k| {
                let (r, hs) = scene(humans, k);
                hs.iter().map(|h| joint_state(&r, h)).collect()
            })
            .collect();
        let flat: Vec<f32> = batch.iter().flatten().flatten().copied().collect();
        let v = m.values(flat, 4, humans);
        for (k, state) in batch.iter().enumerate() {
            let o = oracle_value(w, state);
            assert!(
                close(f64::from(v[k]), o, 1e-4),
                "{humans} humans, state {k}: {} vs {o}",
                v[k]
            );
            // Attention pooling and the mean are symmetric in the humans.
            let mut rev = state.clone();
            rev.reverse();
            let vr = m.values(rev.iter().flatten().copied().collect(), 1, humans);
            assert!(
                close(f64::from(vr[0]), o, 1e-4),
                "reversed: {} vs {o}",
                vr[0]
            );
        }
    }
}

#[test]
fn greedy_action_is_the_brute_force_argmax() {
    let m = model(3);
    let w = Weights::init(3);
    let actions = action_space(1.0);
    let dt = 0.25;
    for k in 0..3 {
        let (robot, humans) = scene(5, k);
        let reward = |a: [f64; 2]| lookahead_reward(&propagate(&robot, a, dt), &humans, dt);
        let (i, q) = m.best_action(&robot, &humans, &actions, dt, reward);
        let disc = GAMMA.powf(dt * robot.v_pref);
        let oracle: Vec<f64> = actions
            .iter()
            .map(|a| {
                let moved = propagate(&robot, *a, dt);
                let st: Vec<[f32; JOINT_STATE_DIM]> =
                    humans.iter().map(|h| joint_state(&moved, h)).collect();
                reward(*a) + disc * oracle_value(&w, &st)
            })
            .collect();
        let best = oracle.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        assert!(close(q, oracle[i], 1e-4), "{q} vs {}", oracle[i]);
        assert!(
            oracle[i] >= best - 1e-4,
            "chose {i} ({}) over {best}",
            oracle[i]
        );
    }
}

#[test]
fn segment_distance_matches_dense_sampling() {
    let cases = [
        ([0.0, 0.0], [1.0, 0.0], [0.5, 1.0]),
        ([1.0, 1.0], [2.0, 3.0], [0.0, 0.0]),
        ([1.0, 1.0], [1.0, 1.0], [0.0, 2.0]),
        ([-2.0, 0.5], [2.0, -0.5], [3.0, 0.0]),
    ];
    for (a, b, q) in cases {
        let brute = (0..=100_000)
            .map(|i| {
                let u = i as f64 / 100_000.0;
                let p = [a[0] + u * (b[0] - a[0]), a[1] + u * (b[1] - a[1])];
                (p[0] - q[0]).hypot(p[1] - q[1])
            })
            .fold(f64::INFINITY, f64::min);
        let d = point_to_segment_dist(a, b, q);
        assert!(
            (d - brute).abs() < 1e-4 && d <= brute + 1e-12,
            "{d} vs {brute}"
        );
    }
}

fn human(id: u32, p: [f64; 2], goal: [f64; 2]) -> Human {
    Human {
        id,
        start: p,
        goal,
        velocity: [0.0; 2],
        radius: 0.3,
        v_pref: 1.0,
        enter_at: 0,
        leaves_at_goal: false,
    }
}

fn robot_at(p: [f64; 2], goal: [f64; 2]) -> RobotState {
    RobotState {
        position: p,
        velocity: [0.0; 2],
        radius: 0.3,
        goal,
        v_pref: 1.0,
    }
}

#[test]
fn rewards_follow_crowdnavs_rules() {
    let cfg = EnvConfig::default();
    // A human standing 0.65 m ahead (a gap of 0.05 m): moving toward it for 0.25 s at 1 m/s
    // sweeps through it (collision); standing still is "danger" with the hand-worked penalty
    // (0.05 − 0.2)·0.5·0.25 = −0.01875; moving away at 1 m/s ends 0.30 m of gap: nothing.
    let env = TrainEnv::with_humans(
        &cfg,
        vec![human(1, [0.0, 0.65], [0.0, 0.65])],
        robot_at([0.0, 0.0], [0.0, 8.0]),
    )
    .unwrap();
    assert_eq!(env.reward([0.0, 1.0]), (-0.25, StepInfo::Collision));
    let (r, info) = env.reward([0.0, 0.0]);
    assert!(close(r, -0.01875, 1e-9), "{r}");
    assert!(matches!(info, StepInfo::Danger(d) if close(d, 0.05, 1e-9)));
    // CrowdNav's segment starts at the current gap: moving away is still in danger.
    assert_eq!(env.reward([0.0, -1.0]), env.reward([0.0, 0.0]));
    let far = TrainEnv::with_humans(
        &cfg,
        vec![human(1, [0.0, 1.2], [0.0, 1.2])],
        robot_at([0.0, 0.0], [0.0, 8.0]),
    )
    .unwrap();
    assert_eq!(far.reward([0.0, -1.0]), (0.0, StepInfo::Nothing));
    // Within the radius of the goal after the step: success.
    let env = TrainEnv::with_humans(
        &cfg,
        vec![human(1, [5.0, 5.0], [5.0, 5.0])],
        robot_at([0.0, 0.0], [0.0, 0.4]),
    )
    .unwrap();
    assert_eq!(env.reward([0.0, 1.0]), (1.0, StepInfo::ReachGoal));
    assert_eq!(env.reward([0.0, 0.0]), (0.0, StepInfo::Nothing));
    // Time is up at t ≥ time_limit − 1 (checked first, even where it would collide).
    let mut short = cfg;
    short.scenario.time_limit = 1.5;
    let mut env = TrainEnv::with_humans(
        &short,
        vec![human(1, [0.0, 0.65], [0.0, 0.65])],
        robot_at([0.0, 0.0], [0.0, 8.0]),
    )
    .unwrap();
    assert_eq!(env.reward([0.0, 1.0]).1, StepInfo::Collision);
    env.step([0.0, 0.0], None);
    assert_eq!(env.reward([0.0, 1.0]).1, StepInfo::Collision);
    env.step([0.0, 0.0], None);
    assert!(close(env.time(), 0.5, 1e-12));
    assert_eq!(env.reward([0.0, 1.0]), (0.0, StepInfo::Timeout));
}

#[test]
fn model_file_round_trips_and_names_what_is_wrong() {
    let file = ModelFile {
        weights: Weights::init(11),
        seed: 11,
        il_episodes: 3,
        rl_episodes: 4,
    };
    let bytes = file.to_bytes();
    assert_eq!(bytes.len(), 8 + 4 + 8 + 4 + 4 + 4 + 11 * 8 + 4 * 96_502 + 8);
    let p = Path::new("m.bin");
    assert_eq!(ModelFile::from_bytes(&bytes, p).unwrap(), file);
    let msg = |b: &[u8]| ModelFile::from_bytes(b, p).unwrap_err().to_string();
    let mut flipped = bytes.clone();
    flipped[5000] ^= 1;
    assert!(msg(&flipped).contains("checksum"), "{}", msg(&flipped));
    assert!(msg(&bytes[..bytes.len() - 100]).contains("checksum"));
    assert!(msg(b"GARBAGE!....").contains("not a SARL model"));
    assert!(msg(b"DRCCSARL").contains("truncated"));
    // A later version, with a valid checksum.
    let mut v2 = bytes[..bytes.len() - 8].to_vec();
    v2[8..12].copy_from_slice(&2u32.to_le_bytes());
    let sum = drcc_host::seeds::fnv1a(&v2);
    v2.extend_from_slice(&sum.to_le_bytes());
    assert!(msg(&v2).contains("format version 2"), "{}", msg(&v2));
    // A NaN weight, with a valid checksum.
    let mut bad = file.clone();
    bad.weights.layers[3].weight[7] = f32::NAN;
    assert!(msg(&bad.to_bytes()).contains("layer 3 holds a non-finite weight"));
    // A directory or a device is not read.
    let e = ModelFile::load(Path::new("/dev/zero"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("not a regular file"), "{e}");
    // Missing: the path and how to make one.
    let e = ModelFile::load(Path::new("/nonexistent/sarl.bin"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("/nonexistent/sarl.bin") && e.contains("train-crowdnav"),
        "{e}"
    );
}

fn tiny() -> TrainConfig {
    TrainConfig {
        il_episodes: 12,
        il_epochs: 6,
        rl_episodes: 2,
        train_batches: 5,
        evaluation_interval: 0,
        ..TrainConfig::default()
    }
}

#[test]
fn training_is_deterministic_for_a_seed_and_imitation_lowers_the_loss() {
    let env = EnvConfig::default();
    let a = train::train(&tiny(), &env, 5, |_, _, _| {}, |_, _| {}).unwrap();
    let b = train::train(&tiny(), &env, 5, |_, _, _| {}, |_, _| {}).unwrap();
    let c = train::train(&tiny(), &env, 6, |_, _, _| {}, |_, _| {}).unwrap();
    assert_eq!(a.file.to_bytes(), b.file.to_bytes());
    assert_ne!(a.file.to_bytes(), c.file.to_bytes());
    assert!(a.il_memory > 12 * 10, "{}", a.il_memory);
    let il: Vec<f64> = a
        .log
        .iter()
        .filter(|e| e.phase == "il")
        .map(|e| e.loss)
        .collect();
    assert_eq!(il.len(), 6);
    assert!(il[5] < 0.5 * il[0], "imitation loss {il:?}");
    assert_eq!(a.log.iter().filter(|e| e.phase == "rl").count(), 2);
}

fn input<'a>(t: f64, robot: [f64; 2], peds: &'a [PedestrianForecast<'a>]) -> PlannerInput<'a> {
    PlannerInput {
        time: t,
        robot,
        heading: 0.0,
        goal: [3.0, 0.0],
        dt: 0.1,
        dt_pred: 0.4,
        measured_at: 0.0,
        interpolation: Interpolation::Linear,
        pedestrians: peds,
    }
}

fn ped(id: u32, p: [f64; 2], v: [f64; 2]) -> PedestrianForecast<'static> {
    PedestrianForecast {
        id,
        position: p,
        velocity: v,
        origin: p,
        made_at: 0.0,
        samples: &[],
        moments: &[],
    }
}

#[test]
fn planner_updates_every_0_4_s_and_follows_the_references_rules() {
    let cfg = SarlConfig::new(model(2));
    // One pedestrian: straight to the goal at v_pref (the reference's rule below two).
    let mut p = SarlPlanner::new(cfg.clone()).unwrap();
    let one = [ped(1, [1.0, 1.0], [0.0, 0.0])];
    let s = p.step(&input(0.0, [-3.0, 0.0], &one)).unwrap();
    assert!(s.updated);
    assert!(close(s.control[0], 0.7, 1e-12) && s.control[1].abs() < 1e-12);
    // Two or more: one of the 81 actions, held for four 0.1 s steps.
    let two = [
        ped(1, [1.0, 1.0], [0.0, -0.5]),
        ped(2, [0.0, -1.5], [0.3, 0.0]),
    ];
    let mut p = SarlPlanner::new(cfg.clone()).unwrap();
    let actions = action_space(0.7);
    let first = p.step(&input(0.0, [-3.0, 0.0], &two)).unwrap();
    assert!(actions.contains(&first.control));
    for k in 1..4 {
        let s = p.step(&input(0.1 * k as f64, [-3.0, 0.0], &two)).unwrap();
        assert!(!s.updated);
        assert_eq!(s.control, first.control);
    }
    assert!(p.step(&input(0.4, [-3.0, 0.0], &two)).unwrap().updated);
    // The reference's variant applies (a − v)/0.4 with v its last control: from rest, 2.5 a
    // (within the 2 m/s limit for these actions, else scaled to it).
    let mut r = SarlPlanner::new(SarlConfig {
        deploy: SarlDeploy::ReferenceAcceleration,
        ..cfg.clone()
    })
    .unwrap();
    let u = r.step(&input(0.0, [-3.0, 0.0], &two)).unwrap().control;
    let a = first.control;
    let want = [2.5 * a[0], 2.5 * a[1]];
    let n = want[0].hypot(want[1]);
    let want = if n > 2.0 {
        [want[0] * 2.0 / n, want[1] * 2.0 / n]
    } else {
        want
    };
    assert!(
        close(u[0], want[0], 1e-9) && close(u[1], want[1], 1e-9),
        "{u:?} vs {want:?}"
    );
    // Bad settings are named.
    let bad = SarlPlanner::new(SarlConfig {
        v_pref: f64::NAN,
        ..cfg
    });
    assert!(bad.err().unwrap().to_string().contains("v_pref"));
}

/// The shipped model (host/models/sarl.bin) on the first 100 of CrowdNav's 500 test cases:
/// the bar is well below what it measured on all 500 (docs/crowdnav.md), so that a damaged or
/// untrained model fails here.
#[test]
fn shipped_model_passes_crowdnavs_test() {
    let m = SarlModel::load(&default_model_path()).unwrap();
    let s = train::evaluate(&m, &EnvConfig::default(), (0..100).map(train::test_seed)).unwrap();
    assert_eq!(s.episodes, 100);
    assert!(s.success_rate() >= 0.85, "{s:?}");
    assert!(s.collision_rate() <= 0.10, "{s:?}");
}
