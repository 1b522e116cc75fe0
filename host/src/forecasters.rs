//! The forecaster factory: which forecaster a run uses ([`PredictorChoice`]) and how it is built
//! for a scene — constant velocity fitted on the scene's leave-one-out train split, the oracle,
//! a forecast file, or the learned forecaster (fitted at start-up or read from a model file that
//! must not have seen the replayed recording) — the forecaster of the synthetic demo, and the
//! forecast export (`drcc export-forecasts`). Forecasters layer: imports data, scenes and the
//! forecasters.

use std::path::PathBuf;

use rand_core::SeedableRng;
use rand_pcg::Pcg64Mcg;

use crate::data::{DataDir, DataError, SceneName};
use crate::learned::{self, LearnedError, Model, ModelError};
use crate::predict::{
    ConstantVelocity, CrowdQuery, CvNoise, FileForecasts, ForecastSpec, Oracle, PredictError,
    Predictor,
};
use crate::scene::{LoadedScene, load_tracks};
use crate::seeds::{combine, hash_str};

/// Why a forecaster could not be built or run.
#[derive(Debug, thiserror::Error)]
pub enum ForecasterError {
    /// A data, split or forecast file could not be read.
    #[error(transparent)]
    Data(#[from] DataError),
    /// A model file could not be read or written.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// The learned forecaster could not be fitted or built.
    #[error(transparent)]
    Learned(#[from] LearnedError),
    /// A forecast failed.
    #[error(transparent)]
    Predict(#[from] PredictError),
    /// A neural model file could not be read.
    #[error(transparent)]
    NeuralModel(#[from] crate::neural::ModelFileError),
    /// A model file fitted on the recording the run replays.
    #[error(
        "{}: fitted on {}, from the {scene} recording this run replays, so it would forecast \
         futures it was fitted on; fit one without it: drcc fit-forecaster --scene {scene} --out DIR, \
         then --forecaster learned:DIR/forecaster-{scene}.dfm",
        path.display(),
        sources.join(", ")
    )]
    SeenScene {
        /// The model file.
        path: PathBuf,
        /// Its training files from the replayed scene.
        sources: Vec<String>,
        /// The replayed scene.
        scene: SceneName,
    },
    /// A neural model trained on the recording the run replays.
    #[error(
        "{}: trained on {}, from the {scene} recording this run replays, so it would forecast \
         futures it was trained on; use the shipped model (--forecaster neural) or train one \
         without it: drcc fit-forecaster --kind neural --scene {scene} --out DIR, then \
         --forecaster neural:DIR/forecaster-{scene}.dnf",
        path.display(),
        sources.join(", ")
    )]
    SeenSceneNeural {
        /// The model file.
        path: PathBuf,
        /// Its training files from the replayed scene.
        sources: Vec<String>,
        /// The replayed scene.
        scene: SceneName,
    },
    /// A forecaster that reads a recording, asked for a scenario that has none.
    #[error(
        "--forecaster {0}: CrowdNav's scenarios have no recording to read forecasts or a recorded future from; use cv, learned or neural"
    )]
    NoRecording(String),
    /// A forecast of the export failed.
    #[error("row {row}, pedestrian {id}: {source}")]
    Export {
        /// The dataset row.
        row: i64,
        /// The pedestrian.
        id: u32,
        /// Why.
        source: PredictError,
    },
}

/// A forecaster supplied by the caller of the library (e.g. a Python callback through the
/// `drcc` Python module): any [`Predictor`], shared by every scene and run of an evaluation.
/// Two are equal when they are the same object.
#[derive(Clone)]
pub struct CustomPredictor(pub std::sync::Arc<dyn Predictor>);

impl std::fmt::Debug for CustomPredictor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "CustomPredictor({})", self.0.name())
    }
}

impl PartialEq for CustomPredictor {
    fn eq(&self, other: &Self) -> bool {
        std::sync::Arc::ptr_eq(&self.0, &other.0)
    }
}

impl Eq for CustomPredictor {}

impl Predictor for CustomPredictor {
    fn name(&self) -> String {
        self.0.name()
    }

    fn predict(
        &self,
        query: &crate::predict::Query<'_>,
        spec: &ForecastSpec,
        rng: &mut Pcg64Mcg,
    ) -> Result<crate::predict::Samples, PredictError> {
        self.0.predict(query, spec, rng)
    }
}

/// Which forecaster to use.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum PredictorChoice {
    /// Constant velocity with noise calibrated on the scene's train split.
    Cv,
    /// Recorded future.
    Oracle,
    /// Samples from a CSV file; `{scene}` in the path is replaced by the scene name.
    File(String),
    /// The learned forecaster ([`crate::learned`]): fitted on the scene's leave-one-out train
    /// split at start-up (`None`), or read from a model file (`{scene}` replaced).
    Learned(Option<String>),
    /// The neural forecaster ([`crate::neural`]) read from a model file (`{scene}` replaced);
    /// `None`: the shipped model of the scene ([`crate::neural::default_models`]).
    Neural(Option<String>),
    /// A forecaster supplied by the library's caller ([`CustomPredictor`]); no command-line
    /// value names it. It forecasts recordings and reactive crowds alike.
    Custom(CustomPredictor),
}

impl PredictorChoice {
    /// Short label.
    pub fn label(&self) -> String {
        match self {
            Self::Cv => "cv".into(),
            Self::Oracle => "oracle".into(),
            Self::File(p) => format!("file:{p}"),
            Self::Learned(None) => "learned".into(),
            Self::Learned(Some(p)) => format!("learned:{p}"),
            Self::Neural(None) => "neural".into(),
            Self::Neural(Some(p)) => format!("neural:{p}"),
            Self::Custom(c) => c.name(),
        }
    }
}

/// Fits the CV noise on `scene`'s leave-one-out train split (0.4 s rows, 10 steps).
pub fn fit_cv_noise(
    data: &DataDir,
    scene: SceneName,
    spec: &ForecastSpec,
) -> Result<CvNoise, ForecasterError> {
    let train = load_tracks(data, &scene.train_sequences(), true)?;
    Ok(CvNoise::fit_named(&train, spec.dt, spec.steps))
}

/// Fits the learned forecaster on `scene`'s leave-one-out train split.
pub fn fit_learned(
    data: &DataDir,
    scene: SceneName,
    config: learned::Config,
    seed: u64,
    progress: impl FnMut(usize),
) -> Result<Model, ForecasterError> {
    let sets = load_tracks(data, &scene.train_sequences(), true)?;
    Ok(Model::fit(&sets, config, seed, progress)?)
}

/// Builds the forecaster for a scene.
pub fn build_predictor(
    data: &DataDir,
    choice: &PredictorChoice,
    scene: &LoadedScene,
    spec: &ForecastSpec,
) -> Result<Box<dyn Predictor>, ForecasterError> {
    Ok(match choice {
        PredictorChoice::Cv => {
            Box::new(ConstantVelocity::new(fit_cv_noise(data, scene.name, spec)?))
        }
        PredictorChoice::Oracle => Box::new(Oracle::new(scene.crowd.clone())),
        PredictorChoice::File(p) => {
            let path = PathBuf::from(p.replace("{scene}", scene.name.as_str()));
            Box::new(FileForecasts::load(&path)?)
        }
        PredictorChoice::Learned(path) => {
            let (model, label) = match path {
                None => (
                    fit_learned(data, scene.name, learned::Config::default(), 1, |_| {})?,
                    "learned".to_string(),
                ),
                Some(p) => {
                    let path = PathBuf::from(p.replace("{scene}", scene.name.as_str()));
                    let model = Model::load(&path)?;
                    let own = model.sources_from(scene.name);
                    if !own.is_empty() {
                        return Err(ForecasterError::SeenScene {
                            sources: own.iter().map(|s| s.to_string()).collect(),
                            path,
                            scene: scene.name,
                        });
                    }
                    (model, format!("learned:{}", path.display()))
                }
            };
            Box::new(learned::Learned::new(model, label)?)
        }
        PredictorChoice::Neural(pattern) => {
            let pattern = pattern
                .clone()
                .unwrap_or_else(crate::neural::default_models);
            let path = PathBuf::from(pattern.replace("{scene}", scene.name.as_str()));
            let neural = crate::neural::Neural::load(&path)?;
            let own = neural.file.sources_from(scene.name);
            if !own.is_empty() {
                return Err(ForecasterError::SeenSceneNeural {
                    sources: own.iter().map(|s| s.to_string()).collect(),
                    path,
                    scene: scene.name,
                });
            }
            Box::new(neural.with_label(choice.label()))
        }
        PredictorChoice::Custom(c) => Box::new(c.clone()),
    })
}

/// The forecaster for CrowdNav's synthetic scenarios, which hold no scene out: the CV noise
/// (or the learned model) fitted on the train files of every ETH/UCY sequence; a model file
/// is read as given. The oracle and forecast files are refused (they forecast a recording).
pub fn build_layout_predictor(
    data: &DataDir,
    choice: &PredictorChoice,
    spec: &ForecastSpec,
) -> Result<Box<dyn Predictor>, ForecasterError> {
    Ok(match choice {
        PredictorChoice::Cv => {
            let train = load_tracks(data, &crate::data::SEQUENCES, true)?;
            Box::new(ConstantVelocity::new(CvNoise::fit_named(
                &train, spec.dt, spec.steps,
            )))
        }
        PredictorChoice::Learned(None) => {
            let sets = load_tracks(data, &crate::data::SEQUENCES, true)?;
            let model = Model::fit(&sets, learned::Config::default(), 1, |_| {})?;
            Box::new(learned::Learned::new(model, "learned".to_string())?)
        }
        PredictorChoice::Learned(Some(p)) => {
            let path = PathBuf::from(p);
            let model = Model::load(&path)?;
            Box::new(learned::Learned::new(
                model,
                format!("learned:{}", path.display()),
            )?)
        }
        PredictorChoice::Neural(p) => {
            // No scene is held out: the model trained without ETH (the largest training set
            // of the five) unless a file is named.
            let path = PathBuf::from(
                p.clone()
                    .unwrap_or_else(crate::neural::default_models)
                    .replace("{scene}", "eth"),
            );
            Box::new(crate::neural::Neural::load(&path)?)
        }
        PredictorChoice::Custom(c) => Box::new(c.clone()),
        PredictorChoice::Oracle | PredictorChoice::File(_) => {
            return Err(ForecasterError::NoRecording(choice.label()));
        }
    })
}

/// The CV noise used without data (no train split to fit on): isotropic, standard deviation
/// `0.06 m · h` at forecast step `h`, the same for every regime.
pub fn default_cv_noise(spec: &ForecastSpec) -> CvNoise {
    let c: Vec<[f64; 3]> = (1..=spec.steps)
        .map(|h| {
            let s = 0.06 * h as f64;
            [s * s, 0.0, s * s]
        })
        .collect();
    CvNoise {
        moving: c.clone(),
        slow: c.clone(),
        fresh: c,
        speed_threshold: 0.2,
        counts: [0; 3],
    }
}

/// The synthetic forecaster: CV with [`default_cv_noise`].
pub fn synthetic_predictor(spec: &ForecastSpec) -> ConstantVelocity {
    ConstantVelocity::new(default_cv_noise(spec))
}

/// The forecast file of `drcc export-forecasts` (the `file:` forecaster's format,
/// `crate::predict::FileForecasts`): every pedestrian present at each 0.4 s row
/// `start … start + rows` of the scene's test file, with its history as the closed loop sees it
/// (up to 8 positions while present), `spec.samples` × `spec.steps` positions. Deterministic:
/// the sample stream of (row, pedestrian) is seeded by both.
pub fn export_forecasts(
    scene: &LoadedScene,
    predictor: &dyn Predictor,
    spec: &ForecastSpec,
    rows: i64,
) -> Result<String, ForecasterError> {
    use std::fmt::Write as _;
    let crowd = &scene.crowd;
    let mut out = String::from("timestep,ped_id,sample,step,x,y\n");
    for r in 0..=rows {
        let t = r as f64 * spec.dt;
        let timestep = crowd.start + r;
        let present = crowd.present(t);
        let states = crowd.states(&present, t, spec.dt);
        for &(id, p) in &present {
            let q = CrowdQuery::new(crowd, id, p, t, spec.dt, &states);
            let seed = combine(combine(hash_str("export"), timestep as u64), u64::from(id));
            let mut rng = Pcg64Mcg::seed_from_u64(seed);
            let samples = predictor
                .predict(&q.query(), spec, &mut rng)
                .map_err(|source| ForecasterError::Export {
                    row: timestep,
                    id,
                    source,
                })?;
            for (m, s) in samples.iter().enumerate() {
                for (h, x) in s.iter().enumerate() {
                    // `{:?}` prints the shortest text that reads back to the same f64.
                    let _ = writeln!(out, "{timestep},{id},{m},{},{:?},{:?}", h + 1, x[0], x[1]);
                }
            }
        }
    }
    Ok(out)
}
