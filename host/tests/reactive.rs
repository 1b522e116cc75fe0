//! Reactive crowds (issue 21): ORCA among humans never lets two collide, a crowd that cannot
//! react walks straight lines exactly, a human blocked by a standing robot goes around it,
//! runs are deterministic whatever the threads or shards, and bad parameters are refused
//! before any run.

mod common;

use drcc_host::crowd::orca::OrcaSolver;
use drcc_host::crowd::scenario::{self, CrowdNavParams, Layout};
use drcc_host::crowd::{AgentState, CrowdKind, CrowdParams, GoalTolerance, Human, ReactiveCrowd};
use drcc_host::data::SceneName;
use drcc_host::eval::{self, CrowdOptions, EvalOptions};
use drcc_host::forecasters::PredictorChoice;

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

const FAR: AgentState = AgentState {
    position: [1e3, 1e3],
    velocity: [0.0, 0.0],
    radius: 0.3,
};

/// 1000 circle-crossing episodes of 5 to 20 humans (the range; CrowdNav's placement
/// rule fits 14 on its 4 m circle, so 15 to 20 walk a 6 m one), ORCA among humans only (the
/// robot far away and invisible), 25 s at 0.1 s, per episode: the smallest gap between two
/// humans' disks (0.3 m) and how many reached their goals.
fn circle_crossings(solver: OrcaSolver, max_neighbours: usize) -> Vec<(f64, usize, usize)> {
    use rayon::prelude::*;
    (0..1000u64)
        .into_par_iter()
        .map(|seed| {
            let humans = 5 + (seed % 16) as usize;
            let p = CrowdNavParams {
                humans,
                // 14 fit on CrowdNav's 4 m circle, 22 on a 6 m one.
                circle_radius: if humans <= 14 { 4.0 } else { 6.0 },
                ..CrowdNavParams::default()
            };
            let humans = scenario::crowdnav_humans(Layout::CircleCrossing, &p, seed).unwrap();
            let mut params = CrowdParams::CROWDNAV;
            params.orca.solver = solver;
            params.orca.max_neighbours = max_neighbours;
            let mut c = ReactiveCrowd::new(humans.clone(), params, 0.1).unwrap();
            let mut min_gap = f64::INFINITY;
            for _ in 0..250 {
                c.advance(&FAR);
                let s = c.present();
                for i in 0..s.len() {
                    for j in 0..i {
                        min_gap = min_gap.min(dist(s[i].1, s[j].1) - 0.6);
                    }
                }
            }
            let arrived = c
                .present()
                .iter()
                .zip(&humans)
                .filter(|((_, p), h)| dist(*p, h.goal) < 0.3)
                .count();
            (min_gap, arrived, humans.len())
        })
        .collect()
}

/// With RVO2's ORCA, every agent a neighbour, no two humans' disks ever overlap in the 1000
/// episodes, and (a check that they do walk) 90 % of the humans reach their goals. With `dodgy_2d`, whose half-plane
/// outside a velocity obstacle is RVO2's doubled (crowd::orca's docs), they do overlap
/// (measured: in 138 episodes, by up to 3.9 cm): the reason the project ports RVO2 rather than
/// use the crate. Should a `dodgy_2d` release fix it, the second assertion fails and the crate
/// can take over.
#[test]
fn orca_humans_never_collide_in_1000_circle_crossings() {
    let results = circle_crossings(OrcaSolver::Rvo2, usize::MAX);
    let worst = results.iter().map(|r| r.0).fold(f64::INFINITY, f64::min);
    assert!(worst >= 0.0, "two humans overlapped by {} m", -worst);
    let arrived: usize = results.iter().map(|r| r.1).sum();
    let total: usize = results.iter().map(|r| r.2).sum();
    assert!(
        arrived * 10 >= total * 9,
        "only {arrived} of {total} arrived"
    );
    let crate_overlaps = circle_crossings(OrcaSolver::Dodgy, usize::MAX)
        .iter()
        .filter(|r| r.0 < 0.0)
        .count();
    assert!(
        crate_overlaps > 50,
        "dodgy_2d overlapped in {crate_overlaps} episodes only"
    );
    // CrowdNav's 10 neighbours are too few beyond 11 agents (OrcaParams::DEFAULT's docs):
    // overlaps, and only in episodes of more than 11 humans.
    let overlapping: Vec<usize> = circle_crossings(OrcaSolver::Rvo2, 10)
        .iter()
        .filter(|r| r.0 < 0.0)
        .map(|r| r.2)
        .collect();
    assert!(overlapping.len() > 10, "{overlapping:?}");
    assert!(overlapping.iter().all(|&n| n > 11), "{overlapping:?}");
}

/// With zero neighbours (a crowd that cannot react), a data-seeded Hotel crowd walks exact
/// straight lines: every human at every step is where `start + min(v t, L)·e` puts it
/// (closed form in `f64`), and leaves when it lands on its goal.
#[test]
fn a_crowd_that_cannot_react_walks_straight_lines_exactly() {
    let d = common::data();
    let sc = common::paper_scene(&d, SceneName::Hotel);
    let humans = scenario::data_seeded(&sc.crowd, 10.0, 0.1, 0.2);
    assert!(humans.len() >= 6, "{}", humans.len());
    let mut params = CrowdParams::CROWDNAV;
    params.orca.max_neighbours = 0;
    params.robot_visible = true;
    params.arrival_time = 0.1;
    params.goal_tolerance = GoalTolerance::Distance(1e-6);
    let mut c = ReactiveCrowd::new(humans.clone(), params, 0.1).unwrap();
    let robot = AgentState {
        position: [0.0, 0.0],
        velocity: [0.0; 2],
        radius: 0.2,
    };
    let mut left = 0;
    for k in 1..=100usize {
        c.advance(&robot);
        let present = c.present();
        for h in &humans {
            if k < h.enter_at {
                continue;
            }
            let t = (k - h.enter_at) as f64 * 0.1;
            let l = dist(h.start, h.goal);
            let walked = (h.v_pref * t).min(l);
            let want = if l == 0.0 {
                h.start
            } else {
                [
                    h.start[0] + (h.goal[0] - h.start[0]) / l * walked,
                    h.start[1] + (h.goal[1] - h.start[1]) / l * walked,
                ]
            };
            match present.iter().find(|(id, _)| *id == h.id) {
                Some((_, p)) => assert!(
                    dist(*p, want) < 1e-9,
                    "human {} step {k}: {p:?} vs {want:?}",
                    h.id
                ),
                None => {
                    // Gone: it must have reached its goal.
                    assert!(
                        h.leaves_at_goal && walked >= l - 1e-9,
                        "human {} left early",
                        h.id
                    );
                }
            }
        }
        left = humans.len() - present.len();
    }
    assert!(
        left > 0,
        "no human reached its goal in 10 s: the leave rule is untested"
    );
}

fn walker() -> Human {
    Human {
        id: 1,
        start: [-3.0, 0.05],
        goal: [3.0, 0.05],
        velocity: [0.0; 2],
        radius: 0.3,
        v_pref: 1.0,
        enter_at: 0,
        leaves_at_goal: false,
    }
}

/// The closest approach of a human walking past a standing robot at the origin, and where it
/// ends, after 15 s.
fn past_a_standing_robot(kind: CrowdKind, visible: bool) -> (f64, [f64; 2]) {
    let mut p = CrowdParams::CROWDNAV;
    p.kind = kind;
    p.robot_visible = visible;
    let mut c = ReactiveCrowd::new(vec![walker()], p, 0.1).unwrap();
    let robot = AgentState {
        position: [0.0, 0.0],
        velocity: [0.0; 2],
        radius: 0.3,
    };
    let mut min_d = f64::INFINITY;
    for _ in 0..150 {
        c.advance(&robot);
        min_d = min_d.min(dist(c.present()[0].1, robot.position));
    }
    (min_d, c.present()[0].1)
}

/// A human whose straight path a standing robot blocks goes around it when it sees it (ORCA
/// and social force), and walks into it when it does not (CrowdNav's invisible robot).
#[test]
fn a_human_blocked_by_a_standing_robot_goes_around_it() {
    for (kind, keeps) in [(CrowdKind::Orca, 0.5), (CrowdKind::SocialForce, 0.25)] {
        let (min_d, end) = past_a_standing_robot(kind, true);
        // ORCA takes half the avoidance and the robot none, so it may close in a little below
        // the 0.6 m of the two disks. Helbing & Molnár's repulsion is a soft potential of the
        // centre distance with no body force: the walker squeezes past (measured 0.28 m).
        assert!(
            min_d > keeps,
            "{kind:?}: came within {min_d} m of the robot"
        );
        assert!(
            dist(end, walker().goal) < 0.35,
            "{kind:?}: stuck at {end:?}"
        );
        let (blind, _) = past_a_standing_robot(kind, false);
        assert!(
            blind < 0.1,
            "{kind:?}: avoided a robot it cannot see ({blind} m)"
        );
    }
}

fn reactive_opts(runs: Vec<usize>) -> EvalOptions {
    EvalOptions {
        runs,
        scenes: vec![SceneName::Hotel],
        epsilons: vec![0.1],
        progress: false,
        crowd: CrowdOptions {
            kind: CrowdKind::Orca,
            robot_visible: None,
            layouts: vec![Layout::CircleCrossing],
            humans: vec![5],
            ..CrowdOptions::default()
        },
        ..EvalOptions::default()
    }
}

/// A data-seeded Hotel crowd and circle crossing with ORCA: the same records with one thread
/// or two, and from two shards merged (timings aside); every episode has an outcome.
#[test]
fn reactive_runs_do_not_depend_on_threads_or_shards() {
    let d = common::data();
    let runs = vec![1, 2, 3];
    let pool = |n| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .unwrap()
    };
    let a = pool(1)
        .install(|| eval::evaluate(&d, &reactive_opts(runs.clone())))
        .unwrap();
    let b = pool(2)
        .install(|| eval::evaluate(&d, &reactive_opts(runs.clone())))
        .unwrap();
    let key = |r: &eval::RunRecord| {
        (
            r.scene.clone(),
            r.run,
            r.metrics.clone(),
            r.motion.clone(),
            r.episode.clone(),
            r.forecast_check.clone(),
            r.collision_events.clone(),
        )
    };
    let ka: Vec<_> = a.iter().map(key).collect();
    assert_eq!(ka, b.iter().map(key).collect::<Vec<_>>());
    assert_eq!(a.len(), 6);
    assert!(a.iter().all(|r| r.error.is_none()), "{a:?}");
    assert!(a.iter().all(|r| r.excluded || r.episode.is_some()));
    assert!(a.iter().any(|r| r.scene == "hotel/orca/visible"));
    assert!(
        a.iter()
            .any(|r| r.scene == "circle-crossing-5/orca/invisible")
    );
    let mut merged = Vec::new();
    for i in 0..2 {
        let o = EvalOptions {
            shard: Some((i, 2)),
            ..reactive_opts(runs.clone())
        };
        merged.extend(eval::evaluate(&d, &o).unwrap());
    }
    merged.sort_by_key(|x| (x.scene.clone(), x.run));
    let mut sorted = ka.clone();
    sorted.sort_by_key(|x| (x.0.clone(), x.1));
    assert_eq!(merged.iter().map(key).collect::<Vec<_>>(), sorted);
}

/// The oracle (recorded future) and forecast files are refused for a reactive crowd, CrowdNav's
/// scenarios for a replay, and too many humans, before any run.
#[test]
fn what_a_reactive_crowd_cannot_do_is_refused_before_any_run() {
    let d = common::data();
    let mut o = reactive_opts(vec![1]);
    o.predictor = PredictorChoice::Oracle;
    let e = eval::evaluate(&d, &o).unwrap_err().to_string();
    assert!(
        e.contains("oracle: the recorded future does not exist"),
        "{e}"
    );
    let mut o = reactive_opts(vec![1]);
    o.crowd.kind = CrowdKind::Replay;
    let e = eval::evaluate(&d, &o).unwrap_err().to_string();
    assert!(e.contains("need humans that move themselves"), "{e}");
    let mut o = reactive_opts(vec![1]);
    o.crowd.humans = vec![5, 30];
    let e = eval::evaluate(&d, &o).unwrap_err().to_string();
    assert!(e.contains("--humans = 30: at most 14 fit"), "{e}");
}

/// The same refusals through the command line, naming the flag.
#[test]
fn crowd_flags_are_checked() {
    let dir = tempfile::tempdir().unwrap();
    for (args, want) in [
        (&["--crowd", "zombies"][..], "--crowd: \"zombies\""),
        (
            &["--crowd", "orca", "--robot-visible", "maybe"][..],
            "--robot-visible: \"maybe\"",
        ),
        (
            &[
                "--crowd",
                "orca",
                "--scenes",
                "circle-crossing",
                "--humans",
                "0",
            ][..],
            "--humans: \"0\"",
        ),
        (
            &[
                "--crowd",
                "orca",
                "--scenes",
                "circle-crossing",
                "--humans",
                "20",
            ][..],
            "at most 14 fit on a circle of radius 4 m",
        ),
        (
            &[
                "--crowd",
                "orca",
                "--scenes",
                "circle-crossing",
                "--circle-radius",
                "-1",
            ][..],
            "--circle-radius = -1: must be finite and > 0",
        ),
        (
            &["--scenes", "circle-crossing"][..],
            "add --crowd orca or --crowd social-force",
        ),
        (
            &["--crowd", "orca", "--forecaster", "oracle"][..],
            "the recorded future does not exist",
        ),
        (&["--scenes", "mall"][..], "a CrowdNav scenario"),
    ] {
        let mut all = vec!["eval"];
        all.extend_from_slice(args);
        let o = common::drcc(&all, Some(&dir.path().join("o")));
        assert!(!o.status.success(), "{all:?} succeeded");
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(e.contains(want), "{all:?}: {e}");
    }
}

/// `drcc eval` with a reactive crowd: the Episodes table, the episode CSV columns (a cell per
/// column on every row), and one figure per scenario.
#[test]
fn eval_with_a_reactive_crowd_writes_episodes_and_a_figure_per_scenario() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    common::drcc_ok(
        &[
            "eval",
            "--crowd",
            "orca",
            "--scenes",
            "hotel,circle-crossing",
            "--runs",
            "1..2",
            "--eps",
            "0.1",
            "--quiet",
        ],
        Some(&out),
    );
    let md = std::fs::read_to_string(out.join("eval.md")).unwrap();
    let table = &md[md.find("### Episodes").expect("an Episodes table")..];
    for scenario in ["hotel/orca/visible", "circle-crossing-5/orca/invisible"] {
        let row = table
            .lines()
            .find(|l| l.contains(scenario))
            .unwrap_or_else(|| panic!("no {scenario} row: {table}"));
        assert!(row.contains("| 2 |"), "two episodes: {row}");
    }
    let csv = std::fs::read_to_string(out.join("eval.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    assert!(
        header.ends_with("episode_discomfort_s,episode_duration_s"),
        "{header}"
    );
    for line in csv.lines().skip(1) {
        assert_eq!(line.split(',').count(), header.split(',').count(), "{line}");
    }
    for (name, title) in [
        ("eval-hotel-orca-visible.svg", "hotel run 1"),
        (
            "eval-circle-crossing-5-orca-invisible.svg",
            "circle-crossing-5/orca/invisible episode 1",
        ),
    ] {
        let svg = std::fs::read_to_string(out.join(name)).unwrap();
        assert!(svg.contains("<svg") && svg.contains(title), "{name}");
    }
}

/// Twenty humans fit on a 6 m circle (`--circle-radius 6`): the robot starts at (0, −6), and
/// the scenario's name says the radius.
#[test]
fn twenty_humans_walk_a_larger_circle() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    common::drcc_ok(
        &[
            "eval",
            "--crowd",
            "orca",
            "--scenes",
            "circle-crossing",
            "--humans",
            "20",
            "--circle-radius",
            "6",
            "--runs",
            "1",
            "--eps",
            "0.1",
            "--quiet",
        ],
        Some(&out),
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("eval.json")).unwrap()).unwrap();
    let run = &json["runs"][0];
    assert_eq!(run["scene"], "circle-crossing-20-r6/orca/invisible");
    assert_eq!(run["start"], serde_json::json!([0.0, -6.0]));
    assert!(run["error"].is_null(), "{run}");
    assert_eq!(run["max_visible"].as_u64(), Some(20), "{run}");
}
