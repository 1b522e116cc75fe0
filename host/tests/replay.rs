//! Replay timing against hand computation on a tiny synthetic track file.

use std::io::Write;

use drcc_host::data;
use drcc_host::replay::{Clock, Crowd, Interpolation};

const FILE: &str = "0\t1.0\t0.0\t0.0\n10\t1.0\t1.0\t2.0\n10\t2.0\t5.0\t5.0\n20\t1.0\t3.0\t2.0\n20\t2.0\t5.0\t6.0\n";

fn crowd(interp: Interpolation, scale: f64) -> Crowd {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("tiny.txt");
    std::fs::File::create(&p)
        .unwrap()
        .write_all(FILE.as_bytes())
        .unwrap();
    let rec = data::load_trajectron(&p).unwrap();
    Crowd::new(
        rec.tracks([0.0, 0.0]),
        0,
        Clock {
            time_scale: scale,
            ..Clock::default()
        },
        interp,
    )
}

fn close(a: Option<[f64; 2]>, b: [f64; 2]) {
    let a = a.expect("present");
    assert!(
        (a[0] - b[0]).abs() < 1e-12 && (a[1] - b[1]).abs() < 1e-12,
        "{a:?} vs {b:?}"
    );
}

#[test]
fn linear_interpolation_between_rows() {
    let c = crowd(Interpolation::Linear, 1.0);
    // Rows of ped 1 at t = 0 (0,0), 0.4 (1,2), 0.8 (3,2).
    close(c.position(1, 0.0), [0.0, 0.0]);
    close(c.position(1, 0.1), [0.25, 0.5]);
    close(c.position(1, 0.2), [0.5, 1.0]);
    close(c.position(1, 0.4), [1.0, 2.0]);
    close(c.position(1, 0.5), [1.5, 2.0]);
    close(c.position(1, 0.8), [3.0, 2.0]);
}

#[test]
fn times_a_hair_past_the_last_row_still_see_it() {
    // k·f64::from(0.1f32) overshoots k·0.1 by ~1.5e-9·k s; the last row must stay visible.
    let c = crowd(Interpolation::Linear, 1.0);
    let t = 8.0 * f64::from(0.1f32);
    assert!(t > 0.8);
    close(c.position(1, t), [3.0, 2.0]);
    assert!(c.position(1, 0.8 + 1e-3).is_none());
}

#[test]
fn zero_order_hold() {
    let c = crowd(Interpolation::ZeroOrderHold, 1.0);
    close(c.position(1, 0.1), [0.0, 0.0]);
    close(c.position(1, 0.2), [0.0, 0.0]);
    close(c.position(1, 0.4), [1.0, 2.0]);
    close(c.position(1, 0.7), [1.0, 2.0]);
    close(c.position(1, 0.8), [3.0, 2.0]);
    // The last row is held until the next grid step.
    close(c.position(1, 1.1), [3.0, 2.0]);
    assert!(c.position(1, 1.2).is_none());
}

#[test]
fn appearance_and_leaving() {
    let lin = crowd(Interpolation::Linear, 1.0);
    // Ped 2 is recorded at 0.4 s and 0.8 s only.
    assert!(lin.position(2, 0.3).is_none());
    close(lin.position(2, 0.4), [5.0, 5.0]);
    close(lin.position(2, 0.6), [5.0, 5.5]);
    close(lin.position(2, 0.8), [5.0, 6.0]);
    assert!(lin.position(2, 0.9).is_none());
    assert!(lin.position(1, 0.9).is_none());
    assert!(lin.position(1, -0.1).is_none());
    let ids = |t: f64| lin.present(t).iter().map(|x| x.0).collect::<Vec<_>>();
    assert_eq!(ids(0.0), vec![1]);
    assert_eq!(ids(0.2), vec![1]);
    assert_eq!(ids(0.4), vec![1, 2]);
    assert_eq!(ids(1.0), Vec::<u32>::new());
}

#[test]
fn time_scale_stretches_the_clock() {
    // Physically consistent ETH clock: one row = 0.4·5/3 s = 2/3 s.
    let c = crowd(Interpolation::Linear, Clock::ETH_PHYSICAL_SCALE);
    close(c.position(1, 1.0 / 3.0), [0.5, 1.0]);
    close(c.position(1, 2.0 / 3.0), [1.0, 2.0]);
    assert!(c.position(1, 1.4).is_none());
    assert!(c.position(2, 0.5).is_none());
}

#[test]
fn start_offset() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("tiny.txt");
    std::fs::File::create(&p)
        .unwrap()
        .write_all(FILE.as_bytes())
        .unwrap();
    let rec = data::load_trajectron(&p).unwrap();
    let c = Crowd::new(
        rec.tracks([0.0, 0.0]),
        1,
        Clock::default(),
        Interpolation::Linear,
    );
    close(c.position(1, 0.0), [1.0, 2.0]);
    close(c.position(1, 0.2), [2.0, 2.0]);
}
