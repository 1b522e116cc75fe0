//! Combining the JSON files of several shards (or runs of the same configuration) into one set
//! of runs, refusing damaged files and copies of a run that disagree.

use std::path::PathBuf;

use crate::data::SceneName;
use crate::scoring::check::SumsError;

use super::{EvalFile, RunRecord};

/// Why shard files could not be merged; each names the file (and the run) it is about.
#[derive(Debug, thiserror::Error)]
pub enum MergeError {
    /// The file could not be read.
    #[error("{}: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The file is not an `eval` JSON file.
    #[error("{}: {source}", path.display())]
    Json {
        /// The file.
        path: PathBuf,
        /// Why (line and column of the JSON text).
        source: serde_json::Error,
    },
    /// A run's forecast sums do not fit together.
    #[error("{}: {scene} run {run} at ε {epsilon} of {method:?}: forecast_check.{source}", path.display())]
    Damaged {
        /// The file.
        path: PathBuf,
        /// The run's scene.
        scene: String,
        /// The run.
        run: usize,
        /// Its ε.
        epsilon: f64,
        /// Its method label.
        method: String,
        /// What is wrong.
        source: Box<SumsError>,
    },
    /// Two copies of one run disagree.
    #[error(
        "{}: {scene} run {run} at ε {epsilon} of {method:?} differs from the same run in {} \
         (another code version or options under one method label); merge only files of one \
         configuration",
        path.display(),
        first.display()
    )]
    Disagree {
        /// The file with the second copy.
        path: PathBuf,
        /// The run's scene.
        scene: String,
        /// The run.
        run: usize,
        /// Its ε.
        epsilon: f64,
        /// Its method label.
        method: String,
        /// The file with the first copy.
        first: PathBuf,
    },
}

/// Reads shard JSON files and combines their runs (a run present in several files — same
/// method, scene, ε and run — is kept once, the first seen). Each run's forecast sums must pass
/// [`sim::ForecastCheck::check`]. Runs are deterministic, so two
/// copies of a run must agree on start, seed, outcome and metrics (timings may differ). Copies
/// that disagree come from different code or options under one method label: an error.
/// Runs are sorted by method order of appearance, scene, ε and run.
pub fn merge(files: &[PathBuf]) -> Result<Vec<RunRecord>, MergeError> {
    let mut all: Vec<RunRecord> = Vec::new();
    let mut seen: std::collections::HashMap<(String, String, u64, usize), (usize, usize)> =
        std::collections::HashMap::new();
    for (fi, f) in files.iter().enumerate() {
        let text = std::fs::read_to_string(f).map_err(|source| MergeError::Read {
            path: f.clone(),
            source,
        })?;
        let ef: EvalFile = serde_json::from_str(&text).map_err(|source| MergeError::Json {
            path: f.clone(),
            source,
        })?;
        for r in ef.runs {
            if let Err(source) = r.forecast_check.check() {
                return Err(MergeError::Damaged {
                    path: f.clone(),
                    scene: r.scene,
                    run: r.run,
                    epsilon: r.epsilon,
                    method: r.method,
                    source: Box::new(source),
                });
            }
            let key = (
                r.method.clone(),
                r.scene.clone(),
                r.epsilon.to_bits(),
                r.run,
            );
            match seen.entry(key) {
                std::collections::hash_map::Entry::Vacant(v) => {
                    v.insert((fi, all.len()));
                    all.push(r);
                }
                std::collections::hash_map::Entry::Occupied(o) => {
                    let (first, i) = *o.get();
                    let q = &all[i];
                    let same = (q.start, q.seed, q.excluded, &q.error, &q.metrics)
                        == (r.start, r.seed, r.excluded, &r.error, &r.metrics);
                    if !same {
                        return Err(MergeError::Disagree {
                            path: f.clone(),
                            scene: r.scene,
                            run: r.run,
                            epsilon: r.epsilon,
                            method: r.method,
                            first: files[first].clone(),
                        });
                    }
                }
            }
        }
    }
    let mut methods: Vec<String> = Vec::new();
    for r in &all {
        if !methods.contains(&r.method) {
            methods.push(r.method.clone());
        }
    }
    all.sort_by(|a, b| {
        let ma = methods.iter().position(|m| m == &a.method);
        let mb = methods.iter().position(|m| m == &b.method);
        ma.cmp(&mb)
            .then(scene_order(&a.scene).cmp(&scene_order(&b.scene)))
            .then(a.epsilon.total_cmp(&b.epsilon))
            .then(a.run.cmp(&b.run))
    });
    Ok(all)
}

fn scene_order(s: &str) -> usize {
    SceneName::ALL
        .iter()
        .position(|n| n.as_str() == s)
        .unwrap_or(usize::MAX)
}
