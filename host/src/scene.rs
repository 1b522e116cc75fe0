//! The scenes of the evaluation, loaded and ready for replay: a test recording centred on its
//! mean and started at the paper's index ([`load_scene`]), the training files of a
//! leave-one-scene-out split ([`load_tracks`]), and a synthetic crowd that needs no files
//! ([`synthetic_crowd`]). Data and replay layer: imports [`crate::data`] and [`crate::replay`].

use crate::data::{self, DataDir, DataError, SceneName, Track};
use crate::replay::{Clock, Crowd, Interpolation};

/// A loaded scene: the crowd, ready for replay.
#[derive(Clone, Debug)]
pub struct LoadedScene {
    /// Which scene.
    pub name: SceneName,
    /// The crowd (t = 0 at the start index).
    pub crowd: Crowd,
    /// Mean of the file, subtracted from every position.
    pub origin: [f64; 2],
}

/// The replay clock of `scene`: the ETH file's rows are `eth_time_scale` × 0.4 s apart (1 = the
/// paper's clock, [`Clock::ETH_PHYSICAL_SCALE`] = its physical one), every other scene's 0.4 s.
pub fn scene_clock(scene: SceneName, eth_time_scale: f64) -> Clock {
    Clock {
        time_scale: if scene == SceneName::Eth {
            eth_time_scale
        } else {
            1.0
        },
        ..Clock::default()
    }
}

/// Loads a scene's (first) test file, centred on its mean, starting at `start` (default: the
/// paper's start index, else 0).
pub fn load_scene(
    data: &DataDir,
    scene: SceneName,
    start: Option<i64>,
    clock: Clock,
    interpolation: Interpolation,
) -> Result<LoadedScene, DataError> {
    let path = data.all_data(scene.test_sequences()[0]);
    let rec = data::load_trajectron(&path)?;
    let origin = rec.mean();
    let start = start.or(scene.paper_start_index()).unwrap_or(0);
    Ok(LoadedScene {
        name: scene,
        crowd: Crowd::new(rec.tracks(origin), start, clock, interpolation),
        origin,
    })
}

/// The `_train` (`train`) or `_val` parts of `seqs`: each file's name and its tracks, centred on
/// the file's mean (as the forecasters are fitted).
pub fn load_tracks(
    data: &DataDir,
    seqs: &[&str],
    train: bool,
) -> Result<Vec<(String, Vec<Track>)>, DataError> {
    let mut out = Vec::new();
    for seq in seqs {
        let path = if train {
            data.train(seq)
        } else {
            data.val(seq)
        };
        let rec = data::load_trajectron(&path)?;
        out.push((
            path.file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default(),
            rec.tracks(rec.mean()),
        ));
    }
    Ok(out)
}

/// A synthetic crowd that needs no files: six pedestrians on straight lines at 1.0–1.4 m/s
/// crossing the square `[−6, 6]²` on a 0.4 s grid (40 rows = 16 s), some of them across the
/// robot's straight line from `(−5, −1)` to `(5, 1)`.
pub fn synthetic_crowd() -> Crowd {
    // (id, start, velocity, first row, rows)
    type Ped = (u32, [f64; 2], [f64; 2], i64, usize);
    let peds: [Ped; 6] = [
        (1, [6.0, 0.5], [-1.2, 0.0], 0, 26),
        (2, [0.0, -6.0], [0.1, 1.3], 0, 26),
        (3, [-3.0, 5.0], [0.6, -1.1], 2, 24),
        (4, [4.0, -5.0], [-0.7, 1.0], 0, 26),
        (5, [2.0, 6.0], [0.0, -1.4], 4, 22),
        (6, [-6.0, 3.0], [1.2, -0.3], 0, 26),
    ];
    let tracks = peds
        .iter()
        .map(|&(id, p, v, first, n)| Track {
            id,
            first,
            points: (0..n)
                .map(|j| [p[0] + v[0] * 0.4 * j as f64, p[1] + v[1] * 0.4 * j as f64])
                .collect(),
        })
        .collect();
    Crowd::new(tracks, 0, Clock::default(), Interpolation::Linear)
}
