//! The neural forecaster's part of the benchmark ([`super::run`]): its model file per held-out
//! scene, scored on the same windows as the others (with `--neural-spread` applied), paired
//! against the learned forecaster and CV, on the pedestrians just seen, and timed per frame.

use serde::Serialize;

use crate::data::{SceneName, Track};
use crate::learned::FrameStates;
use crate::predict::HISTORY;
use crate::seeds::combine;
use crate::stats::TimeStats;

use super::{
    Accuracy, ForecastEvalError, ForecastEvalOptions, PairedDiff, Split, Window, frames_where,
    score, score_windows, test_frame_times, young_windows,
};

/// The neural forecaster's results on one scene.
#[derive(Clone, Debug, Serialize)]
pub struct NeuralResult {
    /// The model file.
    pub model: String,
    /// Its training windows.
    pub train_windows: usize,
    /// Per member: the epoch whose weights it holds, and the epochs run.
    pub epochs: Vec<(u32, usize)>,
    /// Accuracy on the scene's windows.
    pub accuracy: Accuracy,
    /// Neural − learned on the same windows.
    pub minus_learned: PairedDiff,
    /// Neural − CV on the same windows.
    pub minus_cv: PairedDiff,
    /// Time to forecast all pedestrians of a frame (ms).
    pub frame_ms: TimeStats,
    /// The same, frames with ≥ 20 pedestrians.
    pub crowded_frame_ms: TimeStats,
    /// The same, frames with 20 to 30 pedestrians (the budget is for 30).
    pub frame_ms_20_to_30: TimeStats,
    /// Pedestrians just seen: `(L, windows, accuracy)`, `L = 1 … 7`.
    pub young: Vec<(usize, usize, Accuracy)>,
}

/// The neural forecaster of `pattern` (`{scene}` replaced) scored on `wins` as [`super::run`] scores
/// the others, against the learned forecaster's and CV's per-window scores `each`, with its
/// frame timings and its scores on the young windows of `test`.
#[allow(clippy::too_many_arguments)]
pub(super) fn evaluate(
    pattern: &str,
    scene: SceneName,
    opts: &ForecastEvalOptions,
    wins: &[Window],
    seed: u64,
    each: (&[[f64; 3]], &[[f64; 3]]),
    test: &[(String, Vec<Track>)],
    test_states: &[FrameStates],
) -> Result<NeuralResult, ForecastEvalError> {
    let path = std::path::PathBuf::from(pattern.replace("{scene}", scene.as_str()));
    let neural = crate::neural::Neural::load(&path)?;
    let own = neural.file.sources_from(scene);
    if opts.split == Split::Test && !own.is_empty() {
        return Err(ForecastEvalError::NeuralSeen {
            path: path.display().to_string(),
            sources: own.join(", "),
            scene,
        });
    }
    let (train_windows, epochs) = (
        neural.file.windows as usize,
        neural
            .file
            .members
            .iter()
            .map(|m| (m.best_epoch, m.log.len()))
            .collect(),
    );
    let (tracked, fresh) = opts.neural_spread;
    let neural = crate::predict::SpreadScaled::wrap(Box::new(neural), tracked, fresh)?;
    let neural = neural.as_ref();
    let (accuracy, mine) = score_windows(neural, wins, seed, opts)?;
    let mut young = Vec::new();
    for len in 1..HISTORY {
        let yw: Vec<Window> = test
            .iter()
            .zip(test_states)
            .flat_map(|((_, t), st)| young_windows(t, st, len))
            .collect();
        if !yw.is_empty() {
            let s = combine(seed, len as u64);
            young.push((len, yw.len(), score(neural, &yw, s, opts)?));
        }
    }
    let (times, counts) = test_frame_times(neural, test, opts.samples)?;
    let crowded = frames_where(&times, &counts, |c| c >= 20);
    let upto30 = frames_where(&times, &counts, |c| (20..=30).contains(&c));
    Ok(NeuralResult {
        model: path.display().to_string(),
        frame_ms_20_to_30: TimeStats::of(&upto30),
        train_windows,
        epochs,
        accuracy,
        minus_learned: PairedDiff::of(&mine, each.0, wins),
        minus_cv: PairedDiff::of(&mine, each.1, wins),
        frame_ms: TimeStats::of(&times),
        crowded_frame_ms: TimeStats::of(&crowded),
        young,
    })
}
