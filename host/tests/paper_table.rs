//! The paper's Table I: every cell read from `shared/data/paper/table1.csv` (checked against
//! the file parsed here), every cell printed beside ours in the report with the mark its
//! numbers call for, the mapping of our rows to the paper's, the reference's positional cost by
//! hand, and errors for a malformed file.

mod common;

use drcc_host::eval::{self, EvalOptions, Summary};
use drcc_host::paper::{self, CostUnit, paper_key, reference_positional_cost};
use drcc_host::planners::SarlModel;
use drcc_host::planners::sarl::default_model_path;

/// The CSV as this test reads it: `(scene, method, param, nine numbers)` per row.
fn csv_rows() -> Vec<(String, String, String, Vec<f64>)> {
    let text = std::fs::read_to_string(common::data().paper_table()).unwrap();
    let mut lines = text.lines().filter(|l| !l.trim().is_empty());
    assert!(
        lines
            .next()
            .unwrap()
            .starts_with("scene,method,param,collision_mean")
    );
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            assert_eq!(f.len(), 12, "{l}");
            let nums = f[3..]
                .iter()
                .map(|x| x.trim().parse::<f64>().unwrap())
                .collect();
            (f[0].into(), f[1].into(), f[2].into(), nums)
        })
        .collect()
}

#[test]
fn every_paper_cell_is_read_from_the_file() {
    let table = paper::load(&common::data().paper_table()).unwrap();
    let rows = csv_rows();
    assert_eq!(table.rows.len(), rows.len());
    assert_eq!(rows.len(), 16, "8 rows for each of ETH and Hotel");
    for (r, (scene, method, param, n)) in table.rows.iter().zip(&rows) {
        assert_eq!((&r.scene, &r.method, &r.param), (scene, method, param));
        let ours = [
            r.collision.mean,
            r.collision.std,
            r.min_distance.mean,
            r.min_distance.std,
            r.success_pct,
            r.positional_cost.mean,
            r.positional_cost.std,
            r.comp_ms.mean,
            r.comp_ms.std,
        ];
        assert_eq!(&ours[..], &n[..], "{scene} {method} {param}");
    }
}

/// `mean ± std` or a plain number from a report cell, without its mark.
fn numbers(cell: &str) -> Vec<f64> {
    cell.trim()
        .trim_end_matches(['≈', '↑', '↓'])
        .split('±')
        .map(|x| x.trim().parse::<f64>().unwrap())
        .collect()
}

/// The mark a cell must carry: `≈` within `tol` of the paper's mean, else the direction.
fn expected_mark(ours: f64, paper: f64, tol: f64) -> Option<char> {
    let d = ours - paper;
    if (d.abs() - tol).abs() < 2e-4 {
        None // too close to the edge to decide from printed digits
    } else if d.abs() <= tol {
        Some('≈')
    } else if d > 0.0 {
        Some('↑')
    } else {
        Some('↓')
    }
}

/// The report's Table I section for the paper's rows of ours on Hotel run 9 (and the same
/// summaries relabelled ETH): every paper cell of both scenes printed to its precision, every
/// paper row with our row under it, and every mark the one its numbers call for.
#[test]
fn the_report_prints_every_paper_cell_beside_ours() {
    let d = common::data();
    let base = EvalOptions {
        runs: vec![9],
        scenes: vec![drcc_host::data::SceneName::Hotel],
        progress: false,
        ..EvalOptions::default()
    };
    let sarl = SarlModel::load(&default_model_path()).unwrap();
    let rows: Vec<EvalOptions> = eval::all_methods(&base, Some(&sarl))
        .into_iter()
        .filter(|r| paper_key(&r.method(), 0.05).is_some())
        .collect();
    assert_eq!(
        rows.len(),
        6,
        "BIC, CrowdNav, exhaustive, RSSAC ×2, DRCC-MPC"
    );
    let recs = eval::evaluate_set(&d, &base, &rows).unwrap();
    let mut sums = eval::summarize(&recs);
    let eth: Vec<Summary> = sums
        .iter()
        .map(|s| Summary {
            scene: "eth".into(),
            ..s.clone()
        })
        .collect();
    sums.extend(eth);
    let table = paper::load(&d.paper_table()).unwrap();
    let md = eval::paper_report::table1_markdown(&sums, &table);
    let lines: Vec<&str> = md.lines().collect();
    let mut checked_marks = 0;
    for (scene, method, param, n) in csv_rows() {
        let head = if scene == "eth" { "ETH" } else { "Hotel" };
        let start = lines
            .iter()
            .position(|l| l.starts_with(&format!("### Table I, {head}")))
            .unwrap();
        let label = match param.as_str() {
            "" => method.clone(),
            p => format!(
                "{method} ({})",
                p.replace("sigma=", "σ = ").replace("eps=", "ε = ")
            ),
        };
        let i = start
            + lines[start..]
                .iter()
                .position(|l| l.starts_with(&format!("| **{label}** | paper |")))
                .unwrap_or_else(|| panic!("{scene} {label}: no paper line\n{md}"));
        let cells: Vec<&str> = lines[i].split('|').collect();
        // | label | paper | collision | min dist | success | cost | comp | p99 |
        let printed = [
            numbers(cells[3]),
            numbers(cells[4]),
            numbers(cells[5]),
            numbers(cells[6]),
            numbers(cells[7]),
        ];
        let want = [&n[0..2], &n[2..4], &n[4..5], &n[5..7], &n[7..9]];
        let digits = [4, 4, 2, 2, 2];
        for ((p, w), dg) in printed.iter().zip(want).zip(digits) {
            assert_eq!(p.len(), w.len());
            for (a, b) in p.iter().zip(w) {
                assert!(
                    (a - b).abs() <= 0.5 * 10f64.powi(-dg) + 1e-12,
                    "{scene} {label}: printed {a}, file {b}"
                );
            }
        }
        let ours = lines[i + 1];
        assert!(ours.starts_with("| | ours: "), "{scene} {label}: {ours}");
        let c: Vec<&str> = ours.split('|').collect();
        let runs: usize = 1;
        let checks = [
            (numbers(c[3])[0], n[0], n[1], c[3]),
            (numbers(c[4])[0], n[2], n[3], c[4]),
            (
                numbers(c[5])[0],
                n[4],
                drcc_host::eval::paper_report::success_tolerance(n[4], runs),
                c[5],
            ),
            (numbers(c[6])[0], n[5], n[6], c[6]),
        ];
        for (o, p, tol, cell) in checks {
            if let Some(m) = expected_mark(o, p, tol) {
                assert!(
                    cell.trim().ends_with(m),
                    "{scene} {label}: {cell} should be {m}"
                );
                checked_marks += 1;
            }
        }
    }
    assert!(checked_marks >= 56, "{checked_marks}");
    // The figure: every paper row, our dot in every panel of every row.
    let rows = eval::paper_report::table1_rows(&sums, &table);
    assert_eq!(rows.len(), 16);
    assert!(rows.iter().all(|r| r.ours.is_some()));
    let svg = drcc_host::plot::table1_svg("t", &rows).unwrap();
    for r in &rows {
        assert!(svg.contains(&r.label), "{}", r.label);
    }
    assert_eq!(svg.matches("<circle").count(), 16 * 4);
}

/// The success tolerance: `100·(2·√(p(1−p)/n) + 1/n)`.
#[test]
fn success_tolerance_is_two_standard_errors_and_a_run() {
    let t = drcc_host::eval::paper_report::success_tolerance(90.0, 100);
    assert!((t - (2.0 * 3.0 + 1.0)).abs() < 1e-12, "{t}");
    let t = drcc_host::eval::paper_report::success_tolerance(100.0, 300);
    assert!((t - 100.0 / 300.0).abs() < 1e-12);
}

/// A robot walking from (−5, 0) to the goal (5, 0) at 1 m/s, checked every 0.1 s:
/// `½ Σ_{k<100} (5 − 0.1k)² · 0.1 + 0.1 · ½ · 5² = ½ · 833.5 · 0.1 + 1.25 = 42.925`.
#[test]
fn reference_positional_cost_by_hand() {
    let path: Vec<[f64; 2]> = (0..=100).map(|k| [-5.0 + 0.1 * k as f64, 0.0]).collect();
    let c = reference_positional_cost(&path, [0.0, 0.0], 0.1);
    assert!((c - 42.925).abs() < 1e-9, "{c}");
    assert_eq!(reference_positional_cost(&[], [0.0, 0.0], 0.1), 0.0);
    assert_eq!(CostUnit::of("DRCC-MPC cv/paper/per-step").scale(), 1.0);
    assert_eq!(CostUnit::of("RSSAC (σ = 1) cv").scale(), 0.5);
}

/// Which of the comparison's rows carry the paper's name.
#[test]
fn paper_rows_are_the_methods_as_the_paper_ran_them() {
    let base = EvalOptions::default();
    let sarl = SarlModel::load(&default_model_path()).unwrap();
    let keyed: Vec<(String, Option<(&str, String)>)> = eval::all_methods(&base, Some(&sarl))
        .iter()
        .map(|r| (r.method(), paper_key(&r.method(), 0.1)))
        .collect();
    let names: Vec<(&str, &str)> = keyed
        .iter()
        .filter_map(|(_, k)| k.as_ref().map(|(m, p)| (*m, p.as_str())))
        .collect();
    assert_eq!(
        names,
        [
            ("BIC", ""),
            ("CrowdNav", ""),
            ("Exhaustive", ""),
            ("RSSAC", "sigma=0"),
            ("RSSAC", "sigma=1"),
            ("DRCC-MPC", "eps=0.1")
        ]
    );
    for (label, key) in &keyed {
        if label.contains("reference double-integrator")
            || label.contains("reference accel.-as-velocity")
            || label.starts_with("Entropic")
            || label.starts_with("Exhaustive search (9 primitives × 4 segments) ")
            || label.contains("/tight/")
            || label.contains("/exact/")
            || label.contains("/gaussian/")
            || label.contains("/mean-only/")
            || (label.starts_with("DRCC-MPC") && !label.contains("/paper-cem"))
        {
            assert!(key.is_none(), "{label} is not a paper row");
        }
    }
}

#[test]
fn malformed_tables_are_located_errors() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("table1.csv");
    let good = std::fs::read_to_string(common::data().paper_table()).unwrap();
    let mut lines: Vec<String> = good.lines().map(String::from).collect();
    let e = paper::load(&dir.path().join("none.csv"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("none.csv: cannot read file"), "{e}");
    std::fs::write(&p, good.replacen("scene,method", "scene;method", 1)).unwrap();
    let e = paper::load(&p).unwrap_err().to_string();
    assert!(e.contains("table1.csv:1:1: expected the header"), "{e}");
    let mut f: Vec<String> = lines[2].split(',').map(String::from).collect();
    f[4] = "0.1x".into();
    lines[2] = f.join(",");
    std::fs::write(&p, lines.join("\n")).unwrap();
    let e = paper::load(&p).unwrap_err().to_string();
    assert!(
        e.contains("table1.csv:3:5: field 5: not a finite number: \"0.1x\""),
        "{e}"
    );
    lines[2] = "hotel,BIC,,1,2".into();
    std::fs::write(&p, lines.join("\n")).unwrap();
    let e = paper::load(&p).unwrap_err().to_string();
    assert!(
        e.contains("table1.csv:3:6: expected 12 fields, found 5"),
        "{e}"
    );
    std::fs::write(&p, format!("{}\n", paper::HEADER)).unwrap();
    let e = paper::load(&p).unwrap_err().to_string();
    assert!(e.contains("no data rows"), "{e}");
}

/// `drcc eval` with a malformed paper table fails with the table's location and writes no
/// report (the table is read before the runs).
#[test]
fn a_malformed_table_stops_eval_before_any_run() {
    let d = common::data();
    let dir = tempfile::tempdir().unwrap();
    for sub in ["eth-ucy", "drcc-protocol"] {
        std::os::unix::fs::symlink(d.root.join(sub), dir.path().join(sub)).unwrap();
    }
    std::fs::create_dir(dir.path().join("paper")).unwrap();
    std::fs::write(dir.path().join("paper/table1.csv"), "scene,x\n").unwrap();
    let out = dir.path().join("o");
    let data = dir.path().display().to_string();
    let o = common::drcc(
        &[
            "eval", "--data", &data, "--runs", "1..300", "--scenes", "hotel", "--quiet",
        ],
        Some(&out),
    );
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("table1.csv:1:1: expected the header"), "{e}");
    assert!(!out.join("eval.json").exists());
}
