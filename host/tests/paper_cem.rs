//! `--paper-cem` is the controller of the release before the smooth default, bit for bit: its
//! eval JSON on a fixed run set equals the one that release wrote
//! (`tests/data/paper-cem-0862d9b.json`, made by `drcc eval --runs 1..3 --scenes eth,hotel
//! --eps 0.05,0.1 --quiet` at commit 0862d9b, wall times removed). And the default is the
//! smooth controller: on the same runs it honours the 2 m/s² limit that the paper's exceeds.

mod common;

use serde_json::Value;

/// The fields a run record had in the old release, wall times aside (`metrics` without the
/// later `reference_positional_cost`).
const COMPARED: [&str; 14] = [
    "scene",
    "run",
    "epsilon",
    "seed",
    "start",
    "excluded",
    "error",
    "metrics",
    "infeasible_steps",
    "capped_steps",
    "max_visible",
    "held_forecasts",
    "collision_events",
    "forecast_check",
];

fn runs(args: &[&str]) -> Vec<Value> {
    let dir = tempfile::tempdir().unwrap();
    let data = common::data().root.display().to_string();
    let mut all = vec![
        "eval",
        "--data",
        &data,
        "--runs",
        "1..3",
        "--scenes",
        "eth,hotel",
        "--eps",
        "0.05,0.1",
        "--quiet",
    ];
    all.extend_from_slice(args);
    common::drcc_ok(&all, Some(dir.path()));
    let text = std::fs::read_to_string(dir.path().join("eval.json")).unwrap();
    let v: Value = serde_json::from_str(&text).unwrap();
    v["runs"].as_array().unwrap().clone()
}

#[test]
fn paper_cem_reproduces_the_previous_release() {
    let want: Value = serde_json::from_str(include_str!("data/paper-cem-0862d9b.json")).unwrap();
    let want = want["runs"].as_array().unwrap();
    let got = runs(&["--paper-cem"]);
    assert_eq!(got.len(), want.len());
    assert_eq!(got.len(), 12);
    for (g, w) in got.iter().zip(want) {
        for key in COMPARED {
            let mut g = g.clone();
            // Recorded since (the paper's unit of the positional cost); not in the old file.
            if let Some(m) = g["metrics"].as_object_mut() {
                assert!(m.remove("reference_positional_cost").is_some());
            }
            assert_eq!(
                g[key], w[key],
                "{} run {} ε {}: {key} differs",
                w["scene"], w["run"], w["epsilon"]
            );
        }
        assert!(
            g["method"].as_str().unwrap().ends_with("/paper-cem"),
            "{}",
            g["method"]
        );
    }
}

#[test]
fn the_default_is_smooth_and_the_paper_is_not() {
    let accel_max = |runs: &[Value]| {
        runs.iter()
            .filter_map(|r| r["motion"]["accel_max"].as_f64())
            .fold(0.0f64, f64::max)
    };
    let smooth = runs(&[]);
    let paper = runs(&["--paper-cem"]);
    // a_max·(1 + f32 rounding): the applied inputs are f32.
    assert!(
        accel_max(&smooth) <= 2.0 * (1.0 + 1e-5),
        "{}",
        accel_max(&smooth)
    );
    assert!(accel_max(&paper) > 10.0, "{}", accel_max(&paper));
    assert!(
        smooth
            .iter()
            .all(|r| !r["method"].as_str().unwrap().contains("paper-cem")),
        "the default's label"
    );
}
