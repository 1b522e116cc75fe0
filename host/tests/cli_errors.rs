//! What a user sees when something is wrong (issue 19), through the `drcc` binary: failed runs
//! make the command fail after writing its reports, inputs and the output folder are checked
//! before any computation, messages name the flag or file, line and field, files the tool writes
//! read back without loss, and the figures say what they show.

mod common;

use std::path::Path;

use common::drcc;

fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn stdout(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// A valid forecast file that forecasts one pedestrian no scene has at a timestep no run asks
/// for: every run that uses it fails with "no forecast".
fn stray_forecast_file(dir: &Path) -> String {
    let p = dir.join("stray.csv");
    let mut text = String::from("timestep,ped_id,sample,step,x,y\n");
    for m in 0..2 {
        for h in 1..=2 {
            text.push_str(&format!("7,99999,{m},{h},0.0,0.0\n"));
        }
    }
    std::fs::write(&p, text).unwrap();
    p.display().to_string()
}

#[test]
fn failed_runs_make_eval_and_sweep_fail_after_writing_their_reports() {
    let dir = tempfile::tempdir().unwrap();
    let file = format!("file:{}", stray_forecast_file(dir.path()));
    let out = dir.path().join("eval");
    let args = [
        "eval",
        "--scenes",
        "hotel",
        "--runs",
        "1..3",
        "--eps",
        "0.05",
        "--quiet",
        "--forecaster",
        &file,
    ];
    let o = drcc(&args, Some(&out));
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(e.contains("3 of 3 runs failed"), "{e}");
    assert!(e.contains("no forecast for timestep 401 pedestrian"), "{e}");
    assert!(
        e.contains("hotel, ε 0.05: runs 1, 2, 3"),
        "the runs each error hit: {e}"
    );
    // The reports are there, recording the errors.
    let json = std::fs::read_to_string(out.join("eval.json")).unwrap();
    assert!(json.contains("no forecast for timestep"), "{json}");
    let sweep_out = dir.path().join("sweep");
    let o = drcc(
        &[
            "sweep",
            "--runs",
            "1..2",
            "--eps",
            "0.05",
            "--quiet",
            "--forecaster",
            &file,
        ],
        Some(&sweep_out),
    );
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("2 of 2 runs failed"), "{}", stderr(&o));
    assert!(sweep_out.join("sweep.json").is_file());
}

#[test]
fn the_output_folder_is_checked_before_any_computation() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("a-file");
    std::fs::write(&file, "x").unwrap();
    for args in [
        &["eval", "--runs", "1", "--eps", "0.05", "--quiet"][..],
        &["forecast-eval", "--quiet"][..],
        &["demo"][..],
        &["fit-forecaster", "--scene", "hotel"][..],
    ] {
        let t0 = std::time::Instant::now();
        let o = drcc(args, Some(&file));
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {e}");
        assert!(
            e.contains(&file.display().to_string()) && e.contains("is not a folder"),
            "{args:?}: {e}"
        );
        assert!(!e.contains("wrote"), "{args:?} wrote files: {e}");
        // Nothing ran: forecast-eval alone takes tens of seconds.
        assert!(t0.elapsed().as_secs() < 20, "{args:?} computed first");
    }
    // A folder below a file cannot be created either.
    let o = drcc(&["merge", "x.json"], Some(&file.join("sub")));
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("a-file/sub"), "{}", stderr(&o));
}

#[test]
fn forecast_files_that_are_cut_off_repeat_a_row_or_start_at_step_zero_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let mut full = String::from("timestep,ped_id,sample,step,x,y\n");
    for m in 0..3 {
        for h in 1..=2 {
            full.push_str(&format!("401,7,{m},{h},1.5,3.25\n"));
        }
    }
    let write = |name: &str, text: &str| {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    let load = |p: &Path| {
        drcc_host::predict::FileForecasts::load(p)
            .map(|_| ())
            .unwrap_err()
    };
    // Cut off inside its last line (`…,3.`): the last sample lacks a step.
    let cut = full.trim_end().rsplit_once('\n').unwrap().0;
    let cut = cut[..cut.len() - 2].to_string();
    assert!(cut.ends_with(",3."), "{cut:?}");
    let e = load(&write("cut.csv", &cut));
    assert_eq!(e.line, 2, "the forecast's first row");
    let msg = e.to_string();
    assert!(
        msg.contains("cut.csv:2:1:")
            && msg.contains("5 of its 3 samples × 2 steps")
            && msg.contains("sample 2, step 2 is missing"),
        "{msg}"
    );
    // A repeated row.
    let dup = format!("{full}401,7,1,2,9.0,9.0\n");
    let e = load(&write("dup.csv", &dup)).to_string();
    assert!(
        e.contains("dup.csv:8:1:") && e.contains("sample 1, step 2 is already on line 5"),
        "{e}"
    );
    // Step 0.
    let zero = full.replace("401,7,0,1,", "401,7,0,0,");
    let e = load(&write("zero.csv", &zero)).to_string();
    assert!(
        e.contains("zero.csv:2:4:") && e.contains("steps count from 1"),
        "{e}"
    );
    // And the CLI says so before running anything.
    let path = dir.path().join("cut.csv").display().to_string();
    let o = drcc(
        &[
            "eval",
            "--scenes",
            "hotel",
            "--runs",
            "1",
            "--eps",
            "0.05",
            "--quiet",
            "--forecaster",
            &format!("file:{path}"),
        ],
        Some(&dir.path().join("out")),
    );
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("is the file cut off?"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn a_data_folder_that_holds_no_data_is_an_error_not_the_synthetic_crowd() {
    let dir = tempfile::tempdir().unwrap();
    let o = drcc(
        &["demo", "--data", "/nonexistent/data"],
        Some(&dir.path().join("out")),
    );
    assert_eq!(o.status.code(), Some(1), "{}", stdout(&o));
    assert!(stderr(&o).contains("/nonexistent/data"), "{}", stderr(&o));
    assert!(!stdout(&o).contains("synthetic"), "{}", stdout(&o));
    // The same through DRCC_DATA.
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_drcc"))
        .args(["demo", "--out"])
        .arg(dir.path().join("out"))
        .env("DRCC_DATA", "/nonexistent/env-data")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", stdout(&o));
    assert!(
        stderr(&o).contains("/nonexistent/env-data"),
        "{}",
        stderr(&o)
    );
    // Asked for, the synthetic crowd still runs.
    let o = drcc(&["demo", "--synthetic"], Some(&dir.path().join("out")));
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn shards_count_from_zero_and_sweep_shards_have_their_own_files() {
    let dir = tempfile::tempdir().unwrap();
    let o = drcc(&["eval", "--shard", "2/2"], Some(dir.path()));
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("shards count from 0"), "{}", stderr(&o));
    let o = drcc(
        &[
            "sweep", "--runs", "1..2", "--eps", "0.05", "--shard", "0/2", "--quiet",
        ],
        Some(dir.path()),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    for f in ["sweep-shard-0-of-2.json", "sweep-shard-0-of-2.svg"] {
        assert!(dir.path().join(f).is_file(), "{f}");
    }
    assert!(!dir.path().join("sweep.json").exists());
    // sweep has no --all-methods (it was silently ignored).
    let o = drcc(&["sweep", "--all-methods"], Some(dir.path()));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let help = stdout(&drcc(&["sweep", "--help"], None));
    assert!(
        !help.contains("eval-shard") && help.contains("sweep-shard-I-of-N"),
        "{help}"
    );
}

#[test]
fn repeated_runs_scenes_or_risk_levels_are_refused() {
    for (flag, value) in [
        ("--eps", "0.05,0.1,0.05"),
        ("--scenes", "hotel,hotel"),
        ("--runs", "3,4,3"),
    ] {
        let o = drcc(&["eval", flag, value], None);
        assert_eq!(o.status.code(), Some(1), "{flag}");
        let e = stderr(&o);
        assert!(
            e.contains(&format!("{flag}: \"{value}\"")) && e.contains("given twice"),
            "{e}"
        );
    }
}

#[test]
fn risk_names_the_flags_echoes_its_input_and_bounds_a_probability() {
    let o = drcc(
        &["risk", "--mean", "0,0", "--cov", "1,2,1", "--robot", "2,0"],
        None,
    );
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(
        e.contains("--cov: \"1,2,1\"") && e.contains("positive semi-definite"),
        "{e}"
    );
    assert!(!e.contains("pedestrian 0"), "an internal name: {e}");
    let o = drcc(
        &[
            "risk", "--mean", "0,0", "--cov", "1,0,1", "--robot", "2,0", "--eps", "-1",
        ],
        None,
    );
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("--eps: \"-1\" is not in (0, 1)"),
        "{}",
        stderr(&o)
    );
    // ε and the radius as given; the paper's bound 1.92 (> 1) printed as a probability, 1.
    let o = drcc(
        &[
            "risk", "--mean", "0,0", "--cov", "1,0,1", "--robot", "1.2,0", "--eps", "0.05",
        ],
        None,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(v["epsilon"].to_string(), "0.05", "{text}");
    assert_eq!(v["radius"].to_string(), "0.4", "{text}");
    // d = 0.8 m: tr(ΣE) = 1/0.64 + 1/100² = 1.5626 > 1.
    assert_eq!(v["bound"], 1.0, "{text}");
    let clearance = &v["clearance"];
    assert!((clearance.as_f64().unwrap() - 0.8).abs() < 1e-6, "{text}");
    assert!(
        clearance.to_string().len() <= 10,
        "the f32's shortest decimal: {text}"
    );
    assert_eq!(v["feasible"], false);
    let help = stdout(&drcc(&["risk", "--help"], None));
    assert!(
        help.contains("JSON") && help.contains("mean-only") && help.contains("gaussian"),
        "{help}"
    );
}

/// An `eval` JSON file of a few Hotel runs (ε 0.05), written once per test.
fn eval_json(dir: &Path) -> serde_json::Value {
    let out = dir.join("src");
    let o = drcc(
        &[
            "eval", "--scenes", "hotel", "--runs", "1..3", "--eps", "0.05", "--quiet",
        ],
        Some(&out),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    serde_json::from_str(&std::fs::read_to_string(out.join("eval.json")).unwrap()).unwrap()
}

fn merge_one(dir: &Path, name: &str, v: &serde_json::Value) -> std::process::Output {
    let p = dir.join(name);
    std::fs::write(&p, serde_json::to_string(v).unwrap()).unwrap();
    drcc(
        &["merge", &p.display().to_string()],
        Some(&dir.join("merged")),
    )
}

#[test]
fn seeds_survive_json_tools_and_merge_refuses_records_that_cannot_be_right() {
    let dir = tempfile::tempdir().unwrap();
    let v = eval_json(dir.path());
    let seed = &v["runs"][0]["seed"];
    let want = drcc_host::seeds::run_seed("hotel", 1, 0.05);
    assert!(
        want > 1 << 53,
        "the seed needs more than a double's 53 bits"
    );
    assert_eq!(
        seed,
        &serde_json::Value::String(want.to_string()),
        "a string, exactly"
    );
    // A file from before (seeds as integers) still merges.
    let mut old = v.clone();
    for r in old["runs"].as_array_mut().unwrap() {
        let s: u64 = r["seed"].as_str().unwrap().parse().unwrap();
        r["seed"] = serde_json::json!(s);
    }
    let o = merge_one(dir.path(), "old.json", &old);
    assert!(o.status.success(), "{}", stderr(&o));
    // A seed a JSON tool rounded to a double is refused, saying so.
    let mut rounded = v.clone();
    rounded["runs"][0]["seed"] = serde_json::json!(want as f64);
    let o = merge_one(dir.path(), "rounded.json", &rounded);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("not an exact integer"),
        "{}",
        stderr(&o)
    );
    // ε = 7, a negative distance, no runs.
    let mut eps = v.clone();
    eps["runs"][1]["epsilon"] = serde_json::json!(7.0);
    let o = merge_one(dir.path(), "eps.json", &eps);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("eps.json: hotel run 2") && stderr(&o).contains("epsilon = 7"),
        "{}",
        stderr(&o)
    );
    let mut neg = v.clone();
    let r = neg["runs"]
        .as_array_mut()
        .unwrap()
        .iter_mut()
        .find(|r| !r["metrics"].is_null())
        .unwrap();
    r["metrics"]["positional_cost"] = serde_json::json!(-3.0);
    let o = merge_one(dir.path(), "neg.json", &neg);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("metrics.positional_cost = -3"),
        "{}",
        stderr(&o)
    );
    let mut none = v.clone();
    none["runs"] = serde_json::json!([]);
    let o = merge_one(dir.path(), "none.json", &none);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("none.json: holds no runs"),
        "{}",
        stderr(&o)
    );
    // Two copies of a run that differ say in which field.
    let mut other = v.clone();
    other["runs"][0]["seed"] = serde_json::json!("5");
    std::fs::write(
        dir.path().join("a.json"),
        serde_json::to_string(&v).unwrap(),
    )
    .unwrap();
    std::fs::write(
        dir.path().join("b.json"),
        serde_json::to_string(&other).unwrap(),
    )
    .unwrap();
    let o = drcc(
        &[
            "merge",
            &dir.path().join("a.json").display().to_string(),
            &dir.path().join("b.json").display().to_string(),
        ],
        Some(&dir.path().join("m2")),
    );
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("differs in its seed"), "{}", stderr(&o));
}

#[test]
fn flags_are_bounded_documented_and_out_is_always_a_folder() {
    let o = drcc(&["eval", "--samples", "100000"], None);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("--samples: \"100000\" is not a sample count from 2 to 1000"),
        "{}",
        stderr(&o)
    );
    let help = stdout(&drcc(&["eval", "--help"], None));
    for d in [
        "[default: 1..300]",
        "[default: eth,hotel]",
        "[default: 0.05,0.1,0.15]",
        "the first N runs",
    ] {
        assert!(help.contains(d), "{d}: {help}");
    }
    let dir = tempfile::tempdir().unwrap();
    let o = drcc(&["fit-forecaster", "--scene", "hotel"], Some(dir.path()));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(dir.path().join("forecaster-hotel.dfm").is_file());
    let o = drcc(
        &[
            "export-forecasts",
            "--scene",
            "hotel",
            "--forecaster",
            "cv",
            "--rows",
            "1",
        ],
        Some(dir.path()),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(dir.path().join("forecasts-hotel.csv").is_file());
}

#[test]
fn figures_say_what_they_show() {
    let dir = tempfile::tempdir().unwrap();
    // ETH run 96 collides with the paper's controller (docs/evaluation.md): the demo marks it
    // and explains its lines.
    let o = drcc(
        &["demo", "--scene", "eth", "--run", "96", "--paper-cem"],
        Some(dir.path()),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let svg = std::fs::read_to_string(dir.path().join("demo.svg")).unwrap();
    for t in [
        "collision: within r_c of pedestrian 242",
        "thin: the plan",
        "thick: nearest pedestrian",
    ] {
        assert!(svg.contains(t), "{t}");
    }
    let o = drcc(
        &["sweep", "--runs", "1..3", "--eps", "0.05,0.1", "--quiet"],
        Some(dir.path()),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let svg = std::fs::read_to_string(dir.path().join("sweep.svg")).unwrap();
    assert!(svg.contains("collision radius r_c = 0.4 m") && svg.contains("± 1 std over runs"));
}

/// The trade-off figure's ε labels sit above and below their points in turn (two points at the
/// same height do not print their labels over each other), and the spread figure's factor axis
/// is labelled below 1.
#[test]
fn trade_off_labels_alternate_and_spread_factors_are_labelled() {
    use drcc_host::plot::{
        CoverageLine, FrontierLine, FrontierPoint, frontier_svg, spread_score_svg,
    };
    let point = |epsilon, cost| FrontierPoint {
        epsilon,
        cost,
        cost_se: 1.0,
        success_pct: 100.0,
        success_se: 0.0,
    };
    let svg = frontier_svg(
        "t",
        &[FrontierLine {
            label: "m".into(),
            scene: "Hotel".into(),
            points: vec![point(0.05, 300.0), point(0.1, 301.0)],
        }],
    )
    .unwrap();
    let y_of = |label: &str| -> f64 {
        // plotters writes `<text x=".." y="..">`, then the text on a line of its own.
        let at = svg
            .find(&format!("\n{label}\n</text>"))
            .unwrap_or_else(|| panic!("{label}"));
        let tag = &svg[svg[..at].rfind("<text").unwrap()..at];
        tag.split(" y=\"")
            .nth(1)
            .unwrap()
            .split('"')
            .next()
            .unwrap()
            .parse()
            .unwrap()
    };
    assert_eq!(y_of("ε 0.1") - y_of("ε 0.05"), 20.0, "{svg}");
    let grid = [0.5, 0.707, 1.0, 1.414, 2.0];
    let line = CoverageLine {
        label: "hotel".into(),
        points: grid
            .iter()
            .map(|&f: &f64| (f, 1.0 + (f.ln()).powi(2)))
            .collect(),
        dashed: false,
        colour: 0,
    };
    let svg = spread_score_svg("t", &[("cv".into(), vec![line])]).unwrap();
    assert!(
        svg.contains("\n0.50\n") || svg.contains("\n0.71\n"),
        "no factor label below 1: {svg}"
    );
    assert!(svg.contains("\n1.00\n"));
}

/// A negative value is the flag's value, refused by the flag's own check (clap would take it
/// for another flag and say only "unexpected argument").
#[test]
fn negative_values_reach_the_flags_own_checks() {
    for (args, want) in [
        (
            &["eval", "--eps", "-0.1"][..],
            "--eps: \"-0.1\" is not in (0, 1)",
        ),
        (
            &["eval", "--spread-scale", "-1"][..],
            "--spread-scale: \"-1\" is not",
        ),
        (
            &["forecast-eval", "--neural-spread", "-1", "--quiet"][..],
            "--neural-spread: \"-1\" is not",
        ),
        (
            &["forecast-eval", "--neural-spread", "1.2,0", "--quiet"][..],
            "--neural-spread: \"1.2,0\" is not",
        ),
        (
            &["eval", "--runs", "-3"][..],
            "--runs: \"-3\" is not a run list",
        ),
        (
            &["demo", "--at", "-1"][..],
            "--at: \"-1\" is not a time within the run",
        ),
        (
            &["demo", "--eps", "-1"][..],
            "--eps: \"-1\" is not in (0, 1)",
        ),
    ] {
        let o = drcc(args, None);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(want), "{args:?}: {}", stderr(&o));
    }
}

/// DRCC-MPC's motion flags name the flag, the value and what would be valid; the differential
/// drive is refused for a baseline and for the GPU backend before anything runs.
#[test]
fn motion_flags_are_checked() {
    let dir = tempfile::tempdir().unwrap();
    for (args, want) in [
        (
            &["--accel-max", "-2"][..],
            "--accel-max: \"-2\" is not an acceleration",
        ),
        (&["--accel-max", "fast"][..], "--accel-max: \"fast\""),
        (
            &["--plan-choice", "median"][..],
            "--plan-choice: \"median\" is not a plan choice",
        ),
        (
            &["--noise-correlation", "1"][..],
            "--noise-correlation: \"1\" is not in [0, 1)",
        ),
        (&["--robot", "tank"][..], "--robot: \"tank\" is not a robot"),
        (
            &["--robot", "diff-drive", "--method", "bic"][..],
            "only DRCC-MPC (--method drcc) plans for a differential-drive base",
        ),
        (
            &["--robot", "diff-drive", "--backend", "gpu"][..],
            "--robot diff-drive runs on --backend cpu",
        ),
    ] {
        for cmd in ["eval", "demo"] {
            let mut all = vec![cmd];
            all.extend_from_slice(args);
            let o = drcc(&all, Some(&dir.path().join(cmd)));
            assert!(!o.status.success(), "{all:?} succeeded");
            let e = stderr(&o);
            assert!(e.contains(want), "{all:?}: {e}");
        }
    }
}

/// SARL's model file through the CLI: missing, damaged and not a model are errors that name
/// the file (and say how to make one); `train-crowdnav --test-only` runs CrowdNav's test on a
/// model and writes its report.
#[test]
fn crowdnav_model_files_are_checked_and_tested() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("none.bin");
    let m = format!("crowdnav:{}", missing.display());
    let o = drcc(
        &["eval", "--method", &m, "--runs", "1", "--quiet"],
        Some(dir.path()),
    );
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(
        e.contains("none.bin") && e.contains("drcc train-crowdnav"),
        "{e}"
    );
    let shipped = std::fs::read(drcc_host::planners::sarl::default_model_path()).unwrap();
    let damaged = dir.path().join("damaged.bin");
    let mut bytes = shipped.clone();
    bytes[1000] ^= 0x40;
    std::fs::write(&damaged, &bytes).unwrap();
    let m = format!("crowdnav-reference:{}", damaged.display());
    let o = drcc(
        &["eval", "--method", &m, "--runs", "1", "--quiet"],
        Some(dir.path()),
    );
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("damaged.bin: checksum mismatch"),
        "{}",
        stderr(&o)
    );
    let other = dir.path().join("table.bin");
    std::fs::write(&other, b"scene,method\n").unwrap();
    let o = drcc(
        &[
            "train-crowdnav",
            "--test-only",
            other.to_str().unwrap(),
            "--quiet",
        ],
        Some(dir.path()),
    );
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("not a SARL model file"),
        "{}",
        stderr(&o)
    );
    // The test on the shipped model, 20 episodes.
    let good = dir.path().join("good.bin");
    std::fs::write(&good, &shipped).unwrap();
    let out = dir.path().join("test");
    let o = drcc(
        &[
            "train-crowdnav",
            "--test-only",
            good.to_str().unwrap(),
            "--test-episodes",
            "20",
            "--quiet",
        ],
        Some(&out),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let md = std::fs::read_to_string(out.join("sarl-test.md")).unwrap();
    assert!(md.contains("20 circle-crossing episodes"), "{md}");
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("sarl-test.json")).unwrap()).unwrap();
    assert_eq!(json["test"]["episodes"], 20);
    assert_eq!(stdout(&o), md);
}
