//! End-to-end closed-loop runs on short real segments, determinism, shards and the CLI.

mod common;

use drcc_host::data::{self, SceneName};
use drcc_host::eval::merge::MergeError;
use drcc_host::eval::{self, EvalOptions};
use drcc_host::forecasters::PredictorChoice;
use drcc_host::predict::ForecastSpec;
use drcc_host::replay::Interpolation;
use drcc_host::sim::{self, RunSetup};

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

#[test]
fn two_seconds_of_hotel() {
    let d = common::data();
    let sc = common::paper_scene(&d, SceneName::Hotel);
    let spec = ForecastSpec::default();
    let pred =
        drcc_host::forecasters::build_predictor(&d, &PredictorChoice::Cv, &sc, &spec).unwrap();
    let starts = data::load_start_positions(&d.start_positions()).unwrap();
    // Run 2 starts at (5.42, 3.34), far from the Hotel corridor.
    let start = starts[1];
    let goal = [-start[0], -start[1]];
    let config = drcc_host::planners::drcc::controller_config(
        drcc_core::RiskModel::Paper,
        drcc_core::RiskAllocation::PerStep,
        0.05,
        &drcc_host::planners::drcc::ControlOptions::default(),
    );
    let setup = RunSetup {
        start,
        goal,
        duration: 2.0,
        config,
        spec,
        seed: drcc_host::seeds::run_seed("hotel", 2, 0.05),
        trace: true,
        backend: drcc_host::planners::Backend::Cpu,
    };
    let out = sim::run(&sc.crowd, pred.as_ref(), &setup).unwrap();
    assert_eq!(out.comp_ms.len(), 20);
    assert!(out.comp_ms.iter().all(|t| t.is_finite() && *t >= 0.0));
    let m = &out.metrics;
    assert!(m.positional_cost.is_finite());
    assert!(m.min_distance.is_some_and(f64::is_finite));
    let tr = out.trace.unwrap();
    assert_eq!(tr.robot.len(), 21);
    // The robot moves towards the goal: at most 2 m/s · 2 s = 4 m, and at least 1 m closer.
    let d0 = dist(start, goal);
    let d1 = dist(*tr.robot.last().unwrap(), goal);
    assert!(d1 < d0 - 1.0, "{d0} -> {d1}");
    assert!(d0 - d1 <= 4.0 + 1e-3);
    for w in tr.robot.windows(2) {
        assert!(dist(w[0], w[1]) <= 0.2 + 1e-5);
    }
    // Same seed, same run.
    let again = sim::run(
        &sc.crowd,
        pred.as_ref(),
        &RunSetup {
            trace: false,
            ..setup
        },
    )
    .unwrap();
    assert_eq!(again.metrics, out.metrics);
    // The GPU backend reproduces the run (bit-identical on Mesa's lavapipe, whose f32
    // arithmetic is IEEE-exact; drcc-tests' gpu_equivalence holds the numbers together).
    match drcc_gpu::GpuEvaluator::new() {
        Ok(gpu) if gpu.adapter().to_string().contains("llvmpipe") => {
            drop(gpu);
            let on_gpu = RunSetup {
                trace: false,
                backend: drcc_host::planners::Backend::Gpu,
                ..setup
            };
            let g = sim::run(&sc.crowd, pred.as_ref(), &on_gpu).unwrap();
            assert_eq!(g.metrics, out.metrics);
        }
        Ok(gpu) => eprintln!(
            "GPU closed loop: skipped bit comparison on {}",
            gpu.adapter()
        ),
        Err(e) => {
            assert!(
                std::env::var_os("DRCC_REQUIRE_GPU").is_none(),
                "no GPU adapter: {e}"
            );
            eprintln!("GPU closed loop: SKIPPED, no adapter ({e})");
        }
    }
}

fn opts(runs: Vec<usize>) -> EvalOptions {
    EvalOptions {
        runs,
        scenes: vec![SceneName::Hotel],
        epsilons: vec![0.1],
        progress: false,
        ..EvalOptions::default()
    }
}

#[test]
fn results_do_not_depend_on_threads_or_shards() {
    let d = common::data();
    let runs = vec![9, 10, 11];
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let two = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let a = one
        .install(|| eval::evaluate(&d, &opts(runs.clone())))
        .unwrap();
    let b = two
        .install(|| eval::evaluate(&d, &opts(runs.clone())))
        .unwrap();
    let key = |r: &eval::RunRecord| {
        (
            r.run,
            r.excluded,
            r.metrics.clone(),
            r.infeasible_steps,
            r.forecast_check.clone(),
        )
    };
    assert_eq!(
        a.iter().map(key).collect::<Vec<_>>(),
        b.iter().map(key).collect::<Vec<_>>()
    );
    // Run 10 is excluded on Hotel@401.
    assert!(a[1].excluded && a[1].metrics.is_none());
    assert!(a[0].metrics.is_some() && a[2].metrics.is_some());

    // Shards 0/2 and 1/2, written and merged, give the same runs.
    let dir = tempfile::tempdir().unwrap();
    let mut files = Vec::new();
    for i in 0..2 {
        let o = EvalOptions {
            shard: Some((i, 2)),
            ..opts(runs.clone())
        };
        let recs = eval::evaluate(&d, &o).unwrap();
        assert!(recs.iter().all(|r| r.run % 2 == i));
        let stem = format!("eval-shard-{i}-of-2");
        eval::report::write_reports(
            dir.path(),
            &stem,
            &recs,
            serde_json::json!({}),
            "## t",
            None,
        )
        .unwrap();
        files.push(dir.path().join(format!("{stem}.json")));
    }
    let merged = eval::merge(&files).unwrap();
    assert_eq!(
        merged.iter().map(key).collect::<Vec<_>>(),
        a.iter().map(key).collect::<Vec<_>>()
    );
    // Atomic writes leave no temporary files behind.
    let names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(names.iter().all(|n| !n.contains(".tmp.")), "{names:?}");
    // md, csv and json per shard; the forecast figure only for shard 1/2 (runs 9 and 11): shard
    // 0/2 holds run 10 alone, which is excluded, so it made no forecast.
    assert_eq!(names.len(), 7, "{names:?}");
    assert!(names.contains(&"eval-shard-1-of-2-forecasts.svg".to_string()));
    assert!(!names.contains(&"eval-shard-0-of-2-forecasts.svg".to_string()));
    let md = eval::report::markdown(&eval::summarize(&merged), "## t");
    assert!(md.contains("Hotel Collision"));
    assert!(md.contains("| 1 [10] |"), "{md}");
}

#[test]
fn risk_command_matches_closed_form() {
    // μ = 0, Σ = diag(0.1, 0.2), robot (1.4, 0): d = 1, n = (1, 0),
    // tr(ΣE) = 0.1/1² + 0.2/100² = 0.10002, DR-CVaR = −1 + 0.10002/0.05 = 1.0004.
    let pair = [
        "risk",
        "--mean",
        "0,0",
        "--cov",
        "0.1,0,0.2",
        "--robot",
        "1.4,0",
        "--eps",
        "0.05",
    ];
    let out = common::drcc_ok(&pair, None);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!((v["clearance"].as_f64().unwrap() - 1.0).abs() < 1e-6);
    assert!((v["bound"].as_f64().unwrap() - 0.10002).abs() < 1e-6);
    assert!((v["dr_cvar"].as_f64().unwrap() - 1.0004).abs() < 1e-5);
    assert_eq!(v["feasible"], serde_json::json!(false));
    // Tight: σ² = 0.1, −1 + 0.95·0.1/(0.05·1) = 0.9.
    let out = common::drcc_ok(&[&pair[..], &["--model", "tight"]].concat(), None);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!((v["dr_cvar"].as_f64().unwrap() - 0.9).abs() < 1e-5);
    // A bad covariance is an error, not a panic.
    let out = common::drcc(
        &[
            "risk", "--mean", "0,0", "--cov", "-1,0,0.2", "--robot", "1.4,0",
        ],
        None,
    );
    assert!(!out.status.success());
}

#[test]
fn synthetic_demo_runs_without_files() {
    let spec = ForecastSpec::default();
    let crowd = drcc_host::scene::synthetic_crowd();
    let pred = drcc_host::forecasters::synthetic_predictor(&spec);
    let config = drcc_host::planners::drcc::controller_config(
        drcc_core::RiskModel::Paper,
        drcc_core::RiskAllocation::PerStep,
        0.05,
        &drcc_host::planners::drcc::ControlOptions::default(),
    );
    let setup = RunSetup {
        start: [-5.0, -1.0],
        goal: [5.0, 1.0],
        duration: 3.0,
        config,
        spec,
        seed: 1,
        trace: true,
        backend: drcc_host::planners::Backend::Cpu,
    };
    let out = sim::run(&crowd, &pred, &setup).unwrap();
    let tr = out.trace.clone().unwrap();
    let tracks = crowd.sampled_tracks(0.0, 3.0, 0.1);
    let fig = drcc_host::plot::DemoFigure {
        title: "t".into(),
        trace: &tr,
        tracks: &tracks,
        start: setup.start,
        goal: setup.goal,
        collision_radius: 0.4,
        moments_at: vec![0, 10],
        forecast_radius: 4.0,
        collisions: &out.collision_events,
    };
    let svg = drcc_host::plot::demo_svg(&fig).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("</svg>"));
}

#[test]
fn oracle_collides_only_with_pedestrians_it_could_not_see() {
    // With the recorded future, a feasible plan keeps every pedestrian the controller knows
    // about outside r_c at the next check. ETH run 162 once collided because k·0.1f32 drifted
    // past the 0.4 s rows, so the oracle missed the last row of a track and froze it (now
    // prevented twice: Δt is rounded in f64 and the replay tolerates 1e-6 rows).
    let d = common::data();
    let opts = EvalOptions {
        runs: vec![96, 162, 199],
        scenes: vec![SceneName::Eth],
        epsilons: vec![0.05],
        predictor: PredictorChoice::Oracle,
        progress: false,
        ..EvalOptions::default()
    };
    let recs = eval::evaluate(&d, &opts).unwrap();
    for r in &recs {
        for e in &r.collision_events {
            assert!(
                e.visible_for < 0.4 || e.after_infeasible,
                "run {}: {e:?}",
                r.run
            );
        }
    }
    assert!(
        recs[1].metrics.as_ref().unwrap().success,
        "{:?}",
        recs[1].collision_events
    );
    // The same holds in a zero-order-hold world, where the planner gets held moments too.
    let zoh = EvalOptions {
        interpolation: Interpolation::ZeroOrderHold,
        ..opts
    };
    for r in &eval::evaluate(&d, &zoh).unwrap() {
        for e in &r.collision_events {
            assert!(
                e.visible_for < 0.4 || e.after_infeasible,
                "zoh run {}: {e:?}",
                r.run
            );
        }
    }
}

#[test]
fn the_trade_off_figure_has_one_point_per_epsilon_from_the_runs() {
    // ETH runs 91 and 96 collide with the paper's controller and the CV forecaster at
    // ε = 0.05 (docs/evaluation.md), so the success rates are not all 100 %.
    let d = common::data();
    let opts = EvalOptions {
        runs: vec![91, 96, 97, 98],
        scenes: vec![SceneName::Eth],
        epsilons: vec![0.3, 0.05],
        progress: false,
        control: drcc_host::planners::drcc::ControlOptions::PAPER,
        ..EvalOptions::default()
    };
    let recs = eval::evaluate(&d, &opts).unwrap();
    let lines = eval::report::frontier_lines(&eval::summarize(&recs));
    assert_eq!(lines.len(), 1, "{lines:?}");
    let l = &lines[0];
    assert_eq!(
        (l.scene.as_str(), l.label.as_str()),
        ("ETH", "DRCC-MPC cv/paper/per-step/paper-cem")
    );
    let eps: Vec<f64> = l.points.iter().map(|p| p.epsilon).collect();
    assert_eq!(eps, [0.05, 0.3], "sorted by ε");
    for p in &l.points {
        // Recomputed from the per-run records: mean and population std of the cost, the
        // success fraction and its binomial standard error.
        let m: Vec<&sim::Metrics> = recs
            .iter()
            .filter(|r| r.epsilon == p.epsilon)
            .filter_map(|r| r.metrics.as_ref())
            .collect();
        let n = m.len() as f64;
        assert_eq!(n, 4.0);
        let mean = m.iter().map(|x| x.positional_cost).sum::<f64>() / n;
        let sd = (m
            .iter()
            .map(|x| (x.positional_cost - mean).powi(2))
            .sum::<f64>()
            / n)
            .sqrt();
        let ok = m.iter().filter(|x| x.success).count() as f64 / n;
        assert!((p.cost - mean).abs() < 1e-9 * mean, "{p:?} vs {mean}");
        assert!((p.cost_se - sd / 2.0).abs() < 1e-9 * mean, "{p:?} vs {sd}");
        assert!((p.success_pct - 100.0 * ok).abs() < 1e-9, "{p:?} vs {ok}");
        let se = 100.0 * (ok * (1.0 - ok) / n).sqrt();
        assert!((p.success_se - se).abs() < 1e-9, "{p:?} vs {se}");
    }
    // Lower ε, more caution: a higher positional cost.
    assert!(l.points[0].cost > l.points[1].cost, "{:?}", l.points);
    let svg = drcc_host::plot::frontier_svg("trade-off", &lines).unwrap();
    for want in ["ε 0.05", "ε 0.3", "DRCC-MPC cv/paper/per-step", "ETH"] {
        assert!(svg.contains(want), "{want}");
    }
    // One ε per method and scene: no line, so no figure.
    let one: Vec<_> = recs.iter().filter(|r| r.epsilon == 0.05).cloned().collect();
    let sums = eval::summarize(&one);
    assert!(eval::report::frontier_lines(&sums).is_empty());
    // The diagnostics name the pedestrians hit, with the number of runs: recounted from the
    // collision events of the colliding runs (docs/evaluation.md: ETH's ε = 0.05 contacts are with 241/242).
    let mut want: Vec<(u32, usize)> = Vec::new();
    for r in &one {
        let mut ids: Vec<u32> = r.collision_events.iter().map(|e| e.id).collect();
        ids.sort_unstable();
        ids.dedup();
        for id in ids {
            match want.iter().position(|w| w.0 == id) {
                Some(i) => want[i].1 += 1,
                None => want.push((id, 1)),
            }
        }
    }
    want.sort_by_key(|&(id, n)| (std::cmp::Reverse(n), id));
    assert!(!want.is_empty(), "runs 91 and 96 collide at ε = 0.05");
    assert!(want.iter().all(|w| w.0 == 241 || w.0 == 242), "{want:?}");
    assert_eq!(sums[0].pedestrians_hit, want);
    let md = eval::report::markdown(&sums, "## t");
    let cell = want
        .iter()
        .map(|(id, n)| format!("{id} ({n})"))
        .collect::<Vec<_>>()
        .join(", ");
    assert!(md.contains(&format!("| {cell} |")), "{md}");
}

/// `C(n, k)` in integers (n ≤ 120 fits in u128).
fn choose(n: u128, k: u128) -> u128 {
    (0..k).fold(1u128, |acc, i| acc * (n - i) / (i + 1))
}

#[test]
fn the_exact_mcnemar_p_value_matches_integer_binomials() {
    // Oracle: 2·Σ_{i ≤ min(b,c)} C(b+c, i) / 2^(b+c), capped at 1, in exact integers.
    let oracle = |b: u128, c: u128| {
        let n = b + c;
        let tail: u128 = (0..=b.min(c)).map(|i| choose(n, i)).sum();
        (2.0 * tail as f64 / 2f64.powi(n as i32)).min(1.0)
    };
    assert_eq!(drcc_host::stats::mcnemar_exact(0, 0), 1.0);
    assert!((drcc_host::stats::mcnemar_exact(10, 3) - 756.0 / 8192.0).abs() < 1e-15);
    assert!((drcc_host::stats::mcnemar_exact(0, 7) - 1.0 / 64.0).abs() < 1e-15);
    for (b, c) in [
        (3, 3),
        (4, 5),
        (1, 12),
        (40, 60),
        (55, 45),
        (0, 100),
        (17, 30),
    ] {
        let p = drcc_host::stats::mcnemar_exact(b, c);
        let want = oracle(b as u128, c as u128);
        assert!(
            (p - want).abs() <= 1e-12 * want.max(1e-300),
            "{b}/{c}: {p} vs {want}"
        );
        assert_eq!(p, drcc_host::stats::mcnemar_exact(c, b), "symmetric");
    }
}

#[test]
fn paired_differences_are_recomputed_from_the_runs_and_merge_refuses_disagreeing_copies() {
    // CV and CV with its spread doubled (the paper's bound at ε/4) on the same ETH runs; 91 and
    // 96 collide with CV at ε = 0.05 (docs/evaluation.md).
    let d = common::data();
    let base = EvalOptions {
        runs: vec![91, 96, 97, 98, 99],
        scenes: vec![SceneName::Eth],
        epsilons: vec![0.05],
        progress: false,
        ..EvalOptions::default()
    };
    let wide = EvalOptions {
        spread_scale: 2.0,
        spread_scale_fresh: 2.0,
        ..base.clone()
    };
    let mut recs = eval::evaluate(&d, &base).unwrap();
    let wide_recs = eval::evaluate(&d, &wide).unwrap();
    recs.extend(wide_recs.iter().cloned());
    let pairs = eval::paired(&recs);
    assert_eq!(pairs.len(), 1, "{pairs:?}");
    let p = &pairs[0];
    assert_eq!(
        (p.method.as_str(), p.reference.as_str()),
        (wide.method().as_str(), base.method().as_str())
    );
    // Recomputed run by run.
    let mut diffs = Vec::new();
    let (mut b, mut c) = (0, 0);
    for w in &wide_recs {
        let r = recs
            .iter()
            .find(|r| r.method == base.method() && r.run == w.run)
            .unwrap();
        let (mw, mr) = (w.metrics.as_ref().unwrap(), r.metrics.as_ref().unwrap());
        diffs.push(mw.positional_cost - mr.positional_cost);
        b += usize::from(!mw.success && mr.success);
        c += usize::from(mw.success && !mr.success);
    }
    let n = diffs.len() as f64;
    let mean = diffs.iter().sum::<f64>() / n;
    let sd = (diffs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt();
    assert_eq!(p.runs, 5);
    assert!(
        (p.cost_diff.0 - mean).abs() < 1e-9 * mean.abs().max(1.0),
        "{p:?}"
    );
    assert!(
        (p.cost_diff.1 - sd / n.sqrt()).abs() < 1e-9 * sd.max(1.0),
        "{p:?}"
    );
    assert_eq!(p.cost_lower, diffs.iter().filter(|&&x| x < 0.0).count());
    assert_eq!((p.only_method_collides, p.only_reference_collides), (b, c));
    assert_eq!(p.p_success, drcc_host::stats::mcnemar_exact(b, c));
    // Twice the spread is four times the caution: the detour costs more in every run here.
    assert!(mean > 0.0, "{diffs:?}");
    // The table is in the multi-method report.
    let md = eval::report::paired_markdown(&pairs);
    assert!(
        md.contains("### Paired against DRCC-MPC cv/paper/per-step"),
        "{md}"
    );
    assert!(
        md.contains(&format!("{:+.2} ± {:.2}", mean, sd / n.sqrt())),
        "{md}"
    );
    assert!(
        eval::paired(&wide_recs).is_empty(),
        "one method: nothing to pair"
    );

    // merge: a copy of a run that agrees is kept once; one that disagrees is refused.
    let dir = tempfile::tempdir().unwrap();
    let write = |stem: &str, recs: &[eval::RunRecord]| {
        eval::report::write_reports(dir.path(), stem, recs, serde_json::json!({}), "## t", None)
            .unwrap();
        dir.path().join(format!("{stem}.json"))
    };
    let a = write("a", &recs[..5]);
    let same = write("same", &recs[..5]);
    assert_eq!(eval::merge(&[a.clone(), same]).unwrap(), recs[..5].to_vec());
    let mut other = recs[..5].to_vec();
    other[2].metrics.as_mut().unwrap().positional_cost += 1.0;
    let other = write("other", &other);
    let err = eval::merge(&[a.clone(), other.clone()]).unwrap_err();
    match &err {
        MergeError::Disagree { at, first, .. } => {
            assert_eq!((&at.path, at.run, first), (&other, 97, &a))
        }
        e => panic!("not a disagreement: {e}"),
    }
    let err = err.to_string();
    assert!(
        err.contains("other.json") && err.contains("run 97") && err.contains("a.json"),
        "{err}"
    );
    // A run whose forecast sums do not fit together is refused, naming file, run and field.
    let mut bad = recs[..5].to_vec();
    bad[3].forecast_check.tracked = drcc_host::scoring::StepSums {
        n: vec![2, 1],
        err2: vec![0.5],
        ..Default::default()
    };
    let run = bad[3].run;
    let bad = write("bad", &bad);
    let err = eval::merge(&[a, bad.clone()]).unwrap_err();
    assert!(
        matches!(&err, MergeError::Damaged { at, .. } if at.path == bad && at.run == run),
        "{err}"
    );
    let err = err.to_string();
    assert!(
        err.contains("bad.json")
            && err.contains(&format!("run {run} "))
            && err.contains("forecast_check.tracked: err2 has 1 steps, n has 2"),
        "{err}"
    );
}
