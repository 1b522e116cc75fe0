//! Combining the JSON files of several shards (or runs of the same configuration) into one set
//! of runs, refusing damaged files and copies of a run that disagree.

use std::path::{Path, PathBuf};

use crate::data::SceneName;
use crate::scoring::check::SumsError;

use super::run::RecordError;
use super::{EvalFile, RunRecord};

/// The run a merge error is about: the file and the run's scene, number, ε and method.
#[derive(Clone, Debug, PartialEq)]
pub struct RunAt {
    /// The file.
    pub path: PathBuf,
    /// The run's scene.
    pub scene: String,
    /// The run.
    pub run: usize,
    /// Its ε.
    pub epsilon: f64,
    /// Its method label.
    pub method: String,
}

impl RunAt {
    fn of(path: &Path, r: &RunRecord) -> Box<Self> {
        Box::new(Self {
            path: path.to_path_buf(),
            scene: r.scene.clone(),
            run: r.run,
            epsilon: r.epsilon,
            method: r.method.clone(),
        })
    }
}

impl std::fmt::Display for RunAt {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}: {} run {} at ε {} of {:?}",
            self.path.display(),
            self.scene,
            self.run,
            self.epsilon,
            self.method
        )
    }
}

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
    #[error("{at}: forecast_check.{source}")]
    Damaged {
        /// The run.
        at: Box<RunAt>,
        /// What is wrong.
        source: SumsError,
    },
    /// A run that cannot be right (a hand-edited or damaged file).
    #[error("{at}: {source}")]
    Invalid {
        /// The run.
        at: Box<RunAt>,
        /// What is wrong.
        source: RecordError,
    },
    /// A file without runs.
    #[error("{}: holds no runs", path.display())]
    NoRuns {
        /// The file.
        path: PathBuf,
    },
    /// Two copies of one run disagree.
    #[error(
        "{at} differs in its {field} from the same run in {} (another code version or options \
         under one method label); merge only files of one configuration",
        first.display()
    )]
    Disagree {
        /// The run, in the file with the second copy.
        at: Box<RunAt>,
        /// The file with the first copy.
        first: PathBuf,
        /// The first field that differs: `start`, `seed`, `excluded`, `error`, `metrics` or
        /// `motion` (compared only when both copies have it).
        field: &'static str,
    },
}

/// Reads shard JSON files and combines their runs (a run present in several files — same
/// method, scene, ε and run — is kept once, the first seen). Each run's forecast sums must pass
/// [`crate::scoring::ForecastCheck::check`]. Runs are deterministic, so two
/// copies of a run must agree on start, seed, outcome and metrics (timings may differ), and on
/// the motion metrics when both have them; a first copy saved before the motion metrics existed
/// takes them from a later copy that has them. Copies that disagree come from different code or
/// options under one method label: an error. Every record keeps its motion metrics.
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
        if ef.runs.is_empty() {
            return Err(MergeError::NoRuns { path: f.clone() });
        }
        for r in ef.runs {
            if let Err(source) = r.check() {
                return Err(MergeError::Invalid {
                    at: RunAt::of(f, &r),
                    source,
                });
            }
            if let Err(source) = r.forecast_check.check() {
                return Err(MergeError::Damaged {
                    at: RunAt::of(f, &r),
                    source,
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
                    let q = &mut all[i];
                    let motion_differs = matches!(
                        (&q.motion, &r.motion),
                        (Some(a), Some(b)) if a != b
                    );
                    let differs = [
                        ("start", q.start != r.start),
                        ("seed", q.seed != r.seed),
                        ("excluded", q.excluded != r.excluded),
                        ("error", q.error != r.error),
                        ("metrics", q.metrics != r.metrics),
                        ("motion", motion_differs),
                    ]
                    .into_iter()
                    .find(|(_, d)| *d);
                    if let Some((field, _)) = differs {
                        return Err(MergeError::Disagree {
                            at: RunAt::of(f, &r),
                            first: files[first].clone(),
                            field,
                        });
                    }
                    if q.motion.is_none() {
                        q.motion = r.motion;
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
