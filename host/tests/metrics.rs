//! Metrics against hand-computed small scenes.

use drcc_host::sim::Metrics;

#[test]
fn straight_pass_of_a_static_pedestrian() {
    // Robot x_k = −2 + 0.04k, y = 0.3, k = 0..=100 (0.4 m/s for 10 s); pedestrian at the origin.
    let robot: Vec<[f64; 2]> = (0..=100).map(|k| [-2.0 + 0.04 * k as f64, 0.3]).collect();
    let peds: Vec<Vec<[f64; 2]>> = (0..=100).map(|_| vec![[0.0, 0.0]]).collect();
    let goal = [2.0, 0.3];
    let m = Metrics::from_path(&robot, &peds, goal, 0.1, 0.4);
    // Closest approach at k = 50: distance 0.3.
    assert!((m.min_distance.unwrap() - 0.3).abs() < 1e-12);
    // d < 0.4 ⇔ x² < 0.07 ⇔ |k − 50| < 6.61 ⇒ k = 44..=56: 13 pairs.
    assert_eq!(m.collisions, 13);
    assert!(!m.success);
    // Σ_k (0.04(k − 100))²·0.1 = 0.00016 · Σ_{j=0}^{100} j² = 0.00016 · 338350.
    assert!(
        (m.positional_cost - 54.136).abs() < 1e-9,
        "{}",
        m.positional_cost
    );
    assert!(m.final_goal_distance.abs() < 1e-12);
}

#[test]
fn pedestrians_present_only_part_of_the_time() {
    // Robot still at the origin. Ped A at 0.35 m for checks 10..=14 (5 pairs), ped B at 0.5 m
    // throughout, ped C at 0.39 m only at the last check.
    let robot = vec![[0.0, 0.0]; 101];
    let mut peds: Vec<Vec<[f64; 2]>> = (0..=100).map(|_| vec![[0.0, 0.5]]).collect();
    for p in peds.iter_mut().take(15).skip(10) {
        p.push([0.35, 0.0]);
    }
    peds[100].push([0.0, -0.39]);
    let m = Metrics::from_path(&robot, &peds, [1.0, 0.0], 0.1, 0.4);
    assert_eq!(m.collisions, 6);
    assert!((m.min_distance.unwrap() - 0.35).abs() < 1e-12);
    // 101 checks · 1² · 0.1.
    assert!((m.positional_cost - 10.1).abs() < 1e-9);
}

#[test]
fn no_pedestrians() {
    let robot = vec![[0.0, 0.0]; 3];
    let m = Metrics::from_path(&robot, &[vec![], vec![], vec![]], [0.0, 0.0], 0.1, 0.4);
    assert_eq!(m.collisions, 0);
    assert!(m.min_distance.is_none());
    assert!(m.success);
    // Exactly at the boundary (distance = r_c) is not a collision.
    let m = Metrics::from_path(&[[0.0, 0.0]], &[vec![[0.4, 0.0]]], [0.0, 0.0], 0.1, 0.4);
    assert_eq!(m.collisions, 0);
}
