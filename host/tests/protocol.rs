//! The paper's protocol: the exclusion lists stated in shared/data/drcc-protocol/README.md are
//! an independent oracle for loader + centring + start index + replay.

mod common;

use drcc_host::data::{self, SceneName};
use drcc_host::replay::{Clock, Interpolation};
use drcc_host::sim;

fn excluded(scene: SceneName, interp: Interpolation) -> Vec<usize> {
    let d = common::data();
    let sc = drcc_host::scene::load_scene(&d, scene, None, Clock::default(), interp).unwrap();
    let starts = data::load_start_positions(&d.start_positions()).unwrap();
    (1..=300)
        .filter(|&i| sim::starts_in_collision(&sc.crowd, starts[i - 1], 0.4))
        .collect()
}

#[test]
fn eth_905_excludes_34_169_230() {
    assert_eq!(
        excluded(SceneName::Eth, Interpolation::Linear),
        vec![34, 169, 230]
    );
    assert_eq!(
        excluded(SceneName::Eth, Interpolation::ZeroOrderHold),
        vec![34, 169, 230]
    );
}

#[test]
fn hotel_401_excludes_seven_runs() {
    assert_eq!(
        excluded(SceneName::Hotel, Interpolation::Linear),
        vec![10, 13, 60, 187, 202, 224, 262]
    );
}

#[test]
fn hotel_401_pedestrians_match_appendix_b() {
    let d = common::data();
    let sc = common::paper_scene(&d, SceneName::Hotel);
    let p = sc.crowd.present(0.0);
    let expected = [
        (96, [0.5663, 6.419]),
        (97, [-0.1337, 5.899]),
        (98, [2.1363, 4.589]),
        (99, [2.1763, -1.161]),
        (100, [1.5563, -5.271]),
        (101, [-0.1337, -5.171]),
        (102, [-0.0237, -6.221]),
    ];
    assert_eq!(p.len(), 7);
    for ((id, q), (eid, e)) in p.iter().zip(expected.iter()) {
        assert_eq!(id, eid);
        assert!(
            (q[0] - e[0]).abs() < 1e-4 && (q[1] - e[1]).abs() < 1e-4,
            "{id}: {q:?} vs {e:?}"
        );
    }
    // Counts over 401..426 lie between 4 and 7, 8 distinct pedestrians.
    let mut ids = Vec::new();
    for k in 0..=25 {
        let now = sc.crowd.present(0.4 * k as f64);
        assert!((4..=7).contains(&now.len()), "step {k}: {}", now.len());
        ids.extend(now.iter().map(|x| x.0));
    }
    ids.sort_unstable();
    ids.dedup();
    assert_eq!(ids.len(), 8);
}

#[test]
fn scene_splits_follow_the_readme_table() {
    assert_eq!(
        SceneName::Eth.train_sequences(),
        vec![
            "biwi_hotel",
            "crowds_zara01",
            "crowds_zara02",
            "crowds_zara03",
            "students001",
            "students003",
            "uni_examples"
        ]
    );
    assert_eq!(
        SceneName::Univ.train_sequences(),
        vec![
            "biwi_eth",
            "biwi_hotel",
            "crowds_zara01",
            "crowds_zara02",
            "crowds_zara03",
            "uni_examples"
        ]
    );
    assert!(
        !SceneName::Zara1
            .train_sequences()
            .contains(&"crowds_zara01")
    );
    assert!(
        SceneName::Zara1
            .train_sequences()
            .contains(&"crowds_zara02")
    );
}

#[test]
fn run_argument_parsing() {
    assert_eq!(drcc_host::cli::parse_runs("1..300").unwrap().len(), 300);
    assert_eq!(
        drcc_host::cli::parse_runs("5").unwrap(),
        vec![1, 2, 3, 4, 5]
    );
    assert_eq!(drcc_host::cli::parse_runs("3,7").unwrap(), vec![3, 7]);
    assert!(drcc_host::cli::parse_runs("0..3").is_err());
    assert!(drcc_host::cli::parse_runs("x").is_err());
    assert_eq!(drcc_host::cli::parse_shard("1/3").unwrap(), (1, 3));
    assert!(drcc_host::cli::parse_shard("3/3").is_err());
}
