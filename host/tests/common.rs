//! Shared helpers for the host tests.
#![allow(dead_code, missing_docs)]

use drcc_host::data::{DataDir, SceneName};
use drcc_host::replay::{Clock, Interpolation};
use drcc_host::scene::LoadedScene;

/// The shared data folder. The tests need it (it lies beside the repository); a missing
/// folder is a test failure, not a skip.
pub fn data() -> DataDir {
    DataDir::locate(None)
        .filter(|d| d.all_data("biwi_eth").is_file())
        .expect("shared/data not found: set DRCC_DATA or place shared/data beside the repository")
}

/// `scene` as the paper's protocol loads it: its start index, the 0.4 s clock, linear
/// interpolation.
pub fn paper_scene(d: &DataDir, scene: SceneName) -> LoadedScene {
    drcc_host::scene::load_scene(d, scene, None, Clock::default(), Interpolation::Linear).unwrap()
}

/// Runs the `drcc` binary with `args` (and `--out out` when given) and returns its output.
pub fn drcc(args: &[&str], out: Option<&std::path::Path>) -> std::process::Output {
    let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_drcc"));
    c.args(args);
    if let Some(dir) = out {
        c.arg("--out").arg(dir);
    }
    c.output().expect("the drcc binary runs")
}

/// [`drcc`], failing the test with its stderr unless it succeeds.
pub fn drcc_ok(args: &[&str], out: Option<&std::path::Path>) -> std::process::Output {
    let o = drcc(args, out);
    assert!(
        o.status.success(),
        "drcc {args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

/// Forecasts made at t = 0 by pedestrians standing at `origin` with `samples[m][h]` at
/// `(h+1)·0.4 s`, as planners see them (id = index, no moments).
pub fn forecast_views<'a>(
    peds: impl IntoIterator<Item = ([f64; 2], &'a [Vec<[f64; 2]>])>,
) -> Vec<drcc_host::planners::PedestrianForecast<'a>> {
    peds.into_iter()
        .enumerate()
        .map(
            |(i, (origin, samples))| drcc_host::planners::PedestrianForecast {
                id: i as u32,
                position: origin,
                velocity: [0.0; 2],
                origin,
                made_at: 0.0,
                samples,
                moments: &[],
            },
        )
        .collect()
}
