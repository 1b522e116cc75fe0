//! Dataset loading against the facts stated in shared/data/eth-ucy/README.md and the
//! reference notes' Appendix B, and located errors for malformed files.

mod common;

use std::io::Write;

use drcc_host::data::{self, DataErrorKind};

fn assert_close(a: f64, b: f64, tol: f64, what: &str) {
    assert!((a - b).abs() <= tol, "{what}: {a} vs {b} (tol {tol})");
}

#[test]
fn trajectron_files_match_readme_facts() {
    let d = common::data();
    // (file, rows, pedestrians, last grid step) from the README's statistics table / reference §7.
    for (seq, rows, peds, last) in [
        ("biwi_eth", 5492, 360, 1160),
        ("biwi_hotel", 6543, 389, 1806),
    ] {
        let r = data::load_trajectron(&d.all_data(seq)).unwrap();
        assert_eq!(r.rows.len(), rows, "{seq} rows");
        assert_eq!(r.pedestrian_count(), peds, "{seq} peds");
        assert_eq!(r.last_step(), last, "{seq} last step");
    }
    // Means quoted in the README (DRCC-MPC's scene offsets).
    let eth = data::load_trajectron(&d.all_data("biwi_eth")).unwrap();
    let m = eth.mean();
    assert_close(m[0], 5.263534, 1e-6, "eth mean x");
    assert_close(m[1], 5.314636, 1e-6, "eth mean y");
    let hotel = data::load_trajectron(&d.all_data("biwi_hotel")).unwrap();
    let m = hotel.mean();
    assert_close(m[0], 1.393743, 1e-6, "hotel mean x");
    assert_close(m[1], -2.978962, 1e-6, "hotel mean y");
    // ETH frames start at 780: step 905 is raw frame 9830.
    assert_eq!(eth.first_frame, 780);
    assert!(eth.rows.iter().any(|r| r.step == 905 && r.frame == 9830));
    // Train files use float tokens (`0.0`, `1.0`).
    for (seq, rows, peds) in [
        ("biwi_eth", 3666, 250),
        ("biwi_hotel", 4946, 311),
        ("students001", 18353, 375),
    ] {
        let r = data::load_trajectron(&d.train(seq)).unwrap();
        assert_eq!(r.rows.len(), rows, "{seq}_train rows");
        assert_eq!(r.pedestrian_count(), peds, "{seq}_train peds");
    }
}

#[test]
fn eth_frame_905_matches_appendix_b() {
    let d = common::data();
    let rec = data::load_trajectron(&d.all_data("biwi_eth")).unwrap();
    let tracks = rec.tracks(rec.mean());
    let at = |step: i64| -> Vec<(u32, [f64; 2])> {
        let mut v: Vec<(u32, [f64; 2])> = tracks
            .iter()
            .filter(|t| t.first <= step && step <= t.last())
            .map(|t| (t.id, t.points[(step - t.first) as usize]))
            .collect();
        v.sort_by_key(|x| x.0);
        v
    };
    let expected = [
        (216, [-11.1235, 2.7354]),
        (230, [5.4765, -0.5646]),
        (231, [4.4965, -1.1046]),
        (232, [-1.3735, -0.0446]),
        (233, [0.5665, 2.2854]),
        (234, [-7.8835, -5.6346]),
        (235, [-8.4135, -5.2046]),
    ];
    let got = at(905);
    assert_eq!(got.len(), expected.len());
    for ((id, p), (eid, ep)) in got.iter().zip(expected.iter()) {
        assert_eq!(id, eid);
        assert_close(p[0], ep[0], 1e-4, "x");
        assert_close(p[1], ep[1], 1e-4, "y");
    }
    let counts: Vec<usize> = (905..=930).map(|s| at(s).len()).collect();
    assert_eq!(
        counts,
        vec![
            7, 7, 7, 7, 8, 8, 8, 7, 4, 9, 10, 10, 10, 10, 11, 11, 9, 9, 9, 9, 8, 8, 6, 6, 6, 5
        ]
    );
}

#[test]
fn obsmat_files_load() {
    let d = common::data();
    let eth = data::load_obsmat(&d.obsmat("seq_eth")).unwrap();
    assert_eq!(eth.rows.len(), 8908);
    assert_eq!(eth.pedestrian_count(), 360);
    assert_eq!(eth.frames_per_step, 6);
    assert_eq!(eth.first_frame, 780);
    let hotel = data::load_obsmat(&d.obsmat("seq_hotel")).unwrap();
    assert_eq!(hotel.rows.len(), 6544);
    assert_eq!(hotel.pedestrian_count(), 390);
    assert_eq!(hotel.frames_per_step, 10);
    // First row of seq_eth: frame 780, id 1, x 8.4568443, y 3.5880664 (pos_y is column 5).
    let r = eth.rows[0];
    assert_eq!((r.frame, r.id, r.step), (780, 1, 0));
    assert_close(r.pos[0], 8.4568443, 1e-9, "x");
    assert_close(r.pos[1], 3.5880664, 1e-9, "y");
}

fn write(dir: &tempfile::TempDir, name: &str, text: &str) -> std::path::PathBuf {
    let p = dir.path().join(name);
    std::fs::File::create(&p)
        .unwrap()
        .write_all(text.as_bytes())
        .unwrap();
    p
}

#[test]
fn malformed_trajectron_files_name_file_line_column() {
    let dir = tempfile::tempdir().unwrap();
    let p = write(
        &dir,
        "bad_number.txt",
        "0\t1.0\t1.0\t2.0\n10\t1.0\t1.5\t2.0\n20\t1.0\tabc\t2.0\n",
    );
    let e = data::load_trajectron(&p).unwrap_err();
    assert_eq!((e.line, e.column), (3, 3));
    assert_eq!(
        e.kind,
        DataErrorKind::BadNumber {
            token: "abc".into()
        }
    );
    let msg = e.to_string();
    assert!(msg.contains("bad_number.txt:3:3"), "{msg}");

    let p = write(&dir, "columns.txt", "0 1 1.0 2.0\n10 1 1.5\n");
    let e = data::load_trajectron(&p).unwrap_err();
    assert_eq!(e.line, 2);
    assert_eq!(
        e.kind,
        DataErrorKind::ColumnCount {
            found: 3,
            expected: 4
        }
    );
    assert!(e.to_string().contains("columns.txt:2:"), "{e}");

    let p = write(&dir, "empty.txt", "");
    let e = data::load_trajectron(&p).unwrap_err();
    assert_eq!(e.kind, DataErrorKind::Empty);
    assert!(e.to_string().contains("empty.txt:1:1"), "{e}");

    let p = write(&dir, "blank.txt", "\n  \n");
    assert_eq!(
        data::load_trajectron(&p).unwrap_err().kind,
        DataErrorKind::Empty
    );

    let p = write(&dir, "nonint.txt", "0 1.5 1.0 2.0\n");
    let e = data::load_trajectron(&p).unwrap_err();
    assert_eq!((e.line, e.column), (1, 2));

    let p = write(&dir, "nan.txt", "0 1 NaN 2.0\n");
    let e = data::load_trajectron(&p).unwrap_err();
    assert_eq!((e.line, e.column), (1, 3));

    let p = write(&dir, "dup.txt", "0 1 1 2\n0 2 1 2\n0 1 3 4\n");
    let e = data::load_trajectron(&p).unwrap_err();
    assert_eq!(e.line, 3);
    assert_eq!(e.kind, DataErrorKind::Duplicate { id: 1 });

    let e = data::load_trajectron(&dir.path().join("missing.txt")).unwrap_err();
    assert!(matches!(e.kind, DataErrorKind::Io(_)));
    // A whole-file error names the file alone, with no made-up line or column.
    let missing = dir.path().join("missing.txt");
    assert_eq!(
        e.to_string(),
        format!(
            "{}: cannot read file: {}",
            missing.display(),
            std::fs::read(&missing).unwrap_err()
        )
    );
}

#[test]
fn malformed_obsmat_and_crlf() {
    let dir = tempfile::tempdir().unwrap();
    let good = "   7.8000000e+02   1.0000000e+00   8.4568443e+00   0.0000000e+00   3.5880664e+00   1.6717144e+00   0.0000000e+00   1.7629183e-01\r\n   7.8600000e+02   1.0000000e+00   9.1255301e+00   0.0000000e+00   3.6585832e+00   1.6628772e+00   0.0000000e+00   3.2672255e-01\r\n";
    let p = write(&dir, "obsmat.txt", good);
    let r = data::load_obsmat(&p).unwrap();
    assert_eq!(r.rows.len(), 2);
    assert_eq!(r.rows[1].step, 1);
    assert_eq!(r.frames_per_step, 6);
    let bad = good.replace("3.6585832e+00", "3.65x5832e+00");
    let p = write(&dir, "obsmat_bad.txt", &bad);
    let e = data::load_obsmat(&p).unwrap_err();
    assert_eq!((e.line, e.column), (2, 5));
    assert!(e.to_string().contains("obsmat_bad.txt:2:5"), "{e}");
    let p = write(
        &dir,
        "obsmat_cols.txt",
        "7.8e+02 1.0e+00 8.4e+00 0.0 3.5e+00 1.6e+00 0.0\r\n",
    );
    let e = data::load_obsmat(&p).unwrap_err();
    assert_eq!(
        e.kind,
        DataErrorKind::ColumnCount {
            found: 7,
            expected: 8
        }
    );
}

#[test]
fn start_positions_load() {
    let d = common::data();
    let s = data::load_start_positions(&d.start_positions()).unwrap();
    assert_eq!(s.len(), 1000);
    // Reference Appendix A, row 1 and row 34.
    assert_close(s[0][0], 1.1480619846621014, 1e-15, "run 1 x");
    assert_close(s[0][1], 0.6785986609178565, 1e-15, "run 1 y");
    assert_close(s[33][0], -1.48869, 1e-5, "run 34 x");
    assert_close(s[33][1], -0.36166, 1e-5, "run 34 y");
}
