//! The motion metrics through the closed loop and the `drcc` binary: every report carries them
//! (JSON records, CSV columns, the Motion table, merged files), files written before them still
//! load and show n/a, and the demo's trace and figure have the velocity profile. The values are
//! checked against what the DESIGN §4 metrics say independently (distances, the goal).

mod common;

use serde_json::Value;

fn f(v: &Value) -> Option<f64> {
    v.as_f64()
}

#[test]
fn every_report_carries_the_motion_metrics_and_old_files_show_na() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("eval");
    // Hotel run 10 starts within r_c of a pedestrian: excluded, so without motion metrics.
    common::drcc_ok(
        &[
            "eval", "--scenes", "hotel", "--eps", "0.05", "--runs", "1,2,10", "--quiet",
        ],
        Some(&out),
    );
    let json: Value =
        serde_json::from_slice(&std::fs::read(out.join("eval.json")).unwrap()).unwrap();
    let runs = json["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 3);
    for r in runs {
        let m = &r["motion"];
        if r["excluded"].as_bool().unwrap() {
            assert!(m.is_null(), "an excluded run has no motion: {m}");
            continue;
        }
        let metrics = &r["metrics"];
        // Personal space against the run's own minimum distance (DESIGN §4 metric).
        let min_d = f(&metrics["min_distance"]).unwrap();
        let (intimate, personal) = (
            f(&m["intimate_fraction"]).unwrap(),
            f(&m["personal_fraction"]).unwrap(),
        );
        assert!(intimate <= personal, "{m}");
        assert_eq!(min_d >= 1.2, personal == 0.0, "min distance {min_d}: {m}");
        assert_eq!(min_d >= 0.45, intimate == 0.0, "min distance {min_d}: {m}");
        // Path efficiency · L = |p_0 − g| − |p_n − g| with g = −start.
        let start = [f(&r["start"][0]).unwrap(), f(&r["start"][1]).unwrap()];
        let progress = 2.0 * start[0].hypot(start[1]) - f(&metrics["final_goal_distance"]).unwrap();
        let l = f(&m["path_length"]).unwrap();
        let e = f(&m["path_efficiency"]).unwrap();
        assert!((e * l - progress).abs() < 1e-9, "{e} · {l} vs {progress}");
        // The robot's speed is at most 2 m/s, so the path is at most 20 m long.
        assert!(l > 0.0 && l <= 20.0 + 1e-9, "{l}");
        if f(&metrics["final_goal_distance"]).unwrap() <= 0.3 {
            assert!(m["goal_reached"].as_bool().unwrap(), "{m}");
        }
        assert!(f(&m["accel_p95"]).unwrap() <= f(&m["accel_max"]).unwrap());
    }
    // The CSV: the motion columns after the diagnostics, with their units, then the episode
    // columns (empty in a replay), a cell per column on every row.
    let csv = std::fs::read_to_string(out.join("eval.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    assert!(
        header.contains(&format!(
            "{},episode_reached_goal,",
            drcc_host::eval::motion_report::CSV_HEADER
        )) && header.contains("held_forecasts,accel_mean_mps2,"),
        "{header}"
    );
    for line in csv.lines().skip(1) {
        // No quoted field holds a comma here (no errors).
        assert_eq!(line.split(',').count(), header.split(',').count(), "{line}");
    }
    // The Markdown: a Motion table with the group's row.
    let md = std::fs::read_to_string(out.join("eval.md")).unwrap();
    let table = &md[md.find("### Motion").expect("a Motion table")..];
    let row = table
        .lines()
        .find(|l| l.contains("| hotel | 0.05 |"))
        .expect("the hotel row");
    let cells: Vec<&str> = row.split('|').map(str::trim).collect();
    assert_eq!(cells[4], "2", "two simulated runs: {row}");
    assert!(!row.contains("n/a | n/a | n/a"), "{row}");

    // A file written before the motion metrics: its records load and show n/a.
    let mut old = json.clone();
    for r in old["runs"].as_array_mut().unwrap() {
        r.as_object_mut().unwrap().remove("motion");
    }
    let old_path = dir.path().join("old.json");
    std::fs::write(&old_path, serde_json::to_vec(&old).unwrap()).unwrap();
    let merged = dir.path().join("merged-old");
    common::drcc_ok(&["merge", &old_path.display().to_string()], Some(&merged));
    let md = std::fs::read_to_string(merged.join("merged.md")).unwrap();
    let row = md[md.find("### Motion").unwrap()..]
        .lines()
        .find(|l| l.contains("| hotel | 0.05 |"))
        .unwrap()
        .to_string();
    assert!(row.contains("| 0 | n/a |"), "{row}");
    // Merged with the new file, the old copies take the motion metrics of the new ones, and
    // the merged file carries them.
    let both = dir.path().join("merged-both");
    common::drcc_ok(
        &[
            "merge",
            &old_path.display().to_string(),
            &out.join("eval.json").display().to_string(),
        ],
        Some(&both),
    );
    let merged: Value =
        serde_json::from_slice(&std::fs::read(both.join("merged.json")).unwrap()).unwrap();
    for (a, b) in merged["runs"].as_array().unwrap().iter().zip(runs) {
        assert_eq!(a["motion"], b["motion"], "run {}", a["run"]);
    }
}

#[test]
fn a_damaged_motion_record_is_refused_by_merge() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("eval");
    common::drcc_ok(
        &[
            "eval", "--scenes", "hotel", "--eps", "0.05", "--runs", "1", "--quiet",
        ],
        Some(&out),
    );
    let mut json: Value =
        serde_json::from_slice(&std::fs::read(out.join("eval.json")).unwrap()).unwrap();
    json["runs"][0]["motion"]["personal_fraction"] = Value::from(1.5);
    let bad = dir.path().join("bad.json");
    std::fs::write(&bad, serde_json::to_vec(&json).unwrap()).unwrap();
    let o = common::drcc(
        &["merge", &bad.display().to_string()],
        Some(&dir.path().join("m")),
    );
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("motion.personal_fraction = 1.5"), "{err}");
}

#[test]
fn the_demo_prints_motion_and_traces_speed_and_acceleration() {
    let dir = tempfile::tempdir().unwrap();
    let o = common::drcc_ok(&["demo", "--synthetic"], Some(dir.path()));
    let stdout = String::from_utf8_lossy(&o.stdout);
    for want in [
        "acceleration: mean",
        "heading change",
        "min time to collision",
    ] {
        assert!(stdout.contains(want), "{want}: {stdout}");
    }
    let csv = std::fs::read_to_string(dir.path().join("demo.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (ux, uy, speed, accel) = (col("u_x"), col("u_y"), col("speed_mps"), col("accel_mps2"));
    // Recomputed from the control columns (4 decimals: 1e-4 m/s, so 1e-3 m/s² over 0.1 s).
    let mut previous = [0.0, 0.0];
    let mut rows = 0;
    for line in lines {
        let c: Vec<f64> = line
            .split(',')
            .map(|x| x.parse().unwrap_or(f64::NAN))
            .collect();
        let u = [c[ux], c[uy]];
        assert!((c[speed] - u[0].hypot(u[1])).abs() < 2e-4, "{line}");
        let a = (u[0] - previous[0]).hypot(u[1] - previous[1]) / 0.1;
        assert!((c[accel] - a).abs() < 2.5e-3, "{line}: {a}");
        previous = u;
        rows += 1;
    }
    assert_eq!(rows, 100);
    let svg = std::fs::read_to_string(dir.path().join("demo.svg")).unwrap();
    for want in [
        "time t (s)",
        "speed |u| (m/s)",
        "acceleration (m/s²)",
        "speed |u_k| of each 0.1 s control step (m/s)",
        "a moment the map shows",
    ] {
        assert!(svg.contains(want), "{want}");
    }
}
