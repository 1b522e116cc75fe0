//! The `drcc` command line as clap parses it: the subcommands and their flags, with their help
//! texts and defaults. The flags' values are parsed by [`super`]'s parsers; [`super::commands`]
//! runs them.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

use super::CliError;

/// The `drcc` command line.
#[derive(Parser)]
#[command(
    name = "drcc",
    version,
    about = "DRCC-MPC: distributionally robust chance-constrained MPC among pedestrians"
)]
pub struct Cli {
    /// The subcommand.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Subcommand)]
pub enum Command {
    /// The paper's evaluation (Table I): ETH and Hotel, 300 runs, ε ∈ {0.05, 0.1, 0.15}.
    Eval(EvalArgs),
    /// Combines shard JSON files into one table.
    Merge {
        /// JSON files written by `eval` (e.g. `eval --shard`) or `sweep`.
        #[arg(required = true)]
        files: Vec<PathBuf>,
        /// Output folder.
        #[arg(long, default_value = "out")]
        out: PathBuf,
    },
    /// One run with a picture: Hotel run 1 on real data, else a synthetic crowd.
    Demo(DemoArgs),
    /// ε sensitivity sweep (like the paper's Fig. 4): min distance and positional cost vs ε.
    Sweep(SweepArgs),
    /// Evaluates the DR-CVaR constraint for one robot position and one pedestrian's moments;
    /// prints JSON.
    ///
    /// The output is one JSON object: `model`, `epsilon` and `radius` as given; `clearance`
    /// (m), the distance from the robot to the disk of radius `radius` about the mean
    /// (negative inside it); `dr_cvar`, the constraint value (DESIGN §1.3: `−1 + tr(ΣE)/ε` for
    /// the paper's model; feasible when ≤ 0); `bound`, the model's bound on the collision
    /// probability, at most 1 (1 when the robot is inside the disk); `feasible`, whether
    /// `dr_cvar ≤ 0`.
    Risk(RiskArgs),
    /// Fits the learned forecaster on a scene's leave-one-out train split; writes a model file.
    FitForecaster(FitArgs),
    /// The ETH/UCY forecast benchmark: leave-one-scene-out best-of-20 ADE/FDE, calibration,
    /// time per frame; CV vs learned vs published Trajectron++ / Social-GAN.
    ForecastEval(ForecastEvalArgs),
    /// Writes a forecast file (the `--forecaster file:PATH` format) for a scene's evaluation
    /// window from a built-in forecaster: an example of the format, and a template for
    /// forecasts made offline (e.g. by Trajectron++).
    ExportForecasts(ExportArgs),
    /// Trains CrowdNav's SARL policy (imitation learning from ORCA, then temporal-difference
    /// learning in circle crossing with ORCA humans) and runs CrowdNav's test; writes
    /// sarl.bin, sarl-train.json and sarl-train.md.
    TrainCrowdnav(TrainCrowdnavArgs),
}

/// `drcc train-crowdnav`.
#[derive(Args, Clone)]
pub struct TrainCrowdnavArgs {
    /// Seed: fixes the initial weights, the training episodes, the exploration and the
    /// mini-batches.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Imitation-learning episodes (CrowdNav: 3000).
    #[arg(long, default_value_t = 3000)]
    pub il_episodes: usize,
    /// Imitation-learning epochs (CrowdNav: 50).
    #[arg(long, default_value_t = 50)]
    pub il_epochs: usize,
    /// Reinforcement-learning episodes (CrowdNav: 10000).
    #[arg(long, default_value_t = 10_000)]
    pub rl_episodes: usize,
    /// Validation every this many RL episodes, 100 episodes each (CrowdNav: 1000; 0 = none).
    #[arg(long, default_value_t = 1000)]
    pub evaluation_interval: usize,
    /// Test episodes at the end (CrowdNav: 500).
    #[arg(long, default_value_t = 500)]
    pub test_episodes: usize,
    /// Skip training: run CrowdNav's test on this model file.
    #[arg(long)]
    pub test_only: Option<PathBuf>,
    /// Output folder.
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// `drcc export-forecasts`.
#[derive(Args, Clone)]
pub struct ExportArgs {
    /// Data folder (default as for `eval`).
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// Scene.
    #[arg(long, default_value = "hotel")]
    pub scene: String,
    /// Forecaster: cv | learned | learned:MODEL | oracle.
    #[arg(long, default_value = "learned")]
    pub forecaster: String,
    /// Samples per pedestrian and row.
    #[arg(long, default_value_t = 30)]
    pub samples: usize,
    /// Steps of 0.4 s per forecast.
    #[arg(long, default_value_t = 10)]
    pub steps: usize,
    /// Rows after the start index (25 = the 10 s of a run).
    #[arg(long, default_value_t = 25)]
    pub rows: i64,
    /// Output folder: writes forecasts-SCENE.csv there.
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
}

/// The learned forecaster's hyperparameters (`fit-forecaster`, `forecast-eval`).
#[derive(Args, Clone)]
pub struct LearnedArgs {
    /// Neighbours per query.
    #[arg(long, default_value_t = crate::learned::Config::default().k)]
    pub k: usize,
    /// Feature weight exponent γ (weight of the j-th past position = j^−γ).
    #[arg(long, default_value_t = crate::learned::Config::default().gamma)]
    pub gamma: f32,
    /// Sample jitter (m per forecast step).
    #[arg(long, default_value_t = crate::learned::Config::default().jitter)]
    pub jitter: f32,
    /// Weight of the current speed as a feature (per m/s).
    #[arg(long, default_value_t = crate::learned::Config::default().speed_weight)]
    pub speed_weight: f32,
    /// Seed of the window order (ties between equally near neighbours).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Kernel bandwidth, as a multiple of the median neighbour distance.
    #[arg(long, default_value_t = crate::learned::Config::default().bandwidth)]
    pub bandwidth: f32,
    /// Do not scale retrieved futures by the speed ratio.
    #[arg(long)]
    pub no_speed_correct: bool,
    /// Compare histories by absolute positions instead of their shape.
    #[arg(long)]
    pub no_normalize: bool,
    /// Do not add mirrored training windows.
    #[arg(long)]
    pub no_mirror: bool,
    /// Share ρ of the samples drawn from the constant-velocity component (0 = retrieval only).
    #[arg(long, default_value_t = crate::learned::Config::default().cv_weight)]
    pub cv_weight: f32,
    /// Weight of the nearest neighbour's features (eq. F5; 0 = neighbours ignored).
    #[arg(long, default_value_t = crate::learned::Config::default().social_weight)]
    pub social_weight: f32,
}

impl LearnedArgs {
    /// The hyperparameters, checked ([`crate::learned::Config::validate`]).
    pub fn config(&self) -> Result<crate::learned::Config, CliError> {
        let c = crate::learned::Config {
            k: self.k,
            gamma: self.gamma,
            jitter: self.jitter,
            bandwidth: self.bandwidth,
            speed_weight: self.speed_weight,
            speed_correct: !self.no_speed_correct,
            normalize: !self.no_normalize,
            mirror: !self.no_mirror,
            cv_weight: self.cv_weight,
            social_weight: self.social_weight,
        };
        c.validate()?;
        Ok(c)
    }
}

/// `drcc fit-forecaster`.
#[derive(Args, Clone)]
pub struct FitArgs {
    /// Data folder (default as for `eval`).
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// Held-out scene: the model is fitted on the other scenes' train parts.
    #[arg(long, default_value = "eth")]
    pub scene: String,
    /// Output folder: writes the model file forecaster-SCENE.dfm there (neural:
    /// forecaster-SCENE.dnf, with its training log and loss curve).
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    /// learned (motion retrieval, fitted in a second) | neural (the network, trained for up to
    /// --max-minutes).
    #[arg(long, default_value = "learned")]
    pub kind: String,
    /// The learned forecaster's hyperparameters.
    #[command(flatten)]
    pub learned: LearnedArgs,
    /// The neural forecaster's training settings.
    #[command(flatten)]
    pub neural: NeuralArgs,
}

/// The neural forecaster's training settings (`fit-forecaster --kind neural`; the seed is
/// `--seed`, the first member's).
#[derive(Args, Clone)]
pub struct NeuralArgs {
    /// Largest number of epochs.
    #[arg(long, default_value_t = crate::neural::train::TrainConfig::default().epochs)]
    pub epochs: usize,
    /// Windows per mini-batch.
    #[arg(long, default_value_t = crate::neural::train::TrainConfig::default().batch)]
    pub batch: usize,
    /// Latent draws per window in the energy-score loss.
    #[arg(long, default_value_t = crate::neural::train::TrainConfig::default().samples)]
    pub train_samples: usize,
    /// Adam's initial learning rate.
    #[arg(long, default_value_t = crate::neural::train::TrainConfig::default().learning_rate)]
    pub learning_rate: f64,
    /// Epochs without a better validation score before stopping.
    #[arg(long, default_value_t = crate::neural::train::TrainConfig::default().patience)]
    pub patience: usize,
    /// Wall-clock budget (minutes): no epoch starts after it.
    #[arg(long, default_value_t = crate::neural::train::TrainConfig::default().max_minutes)]
    pub max_minutes: f64,
    /// Speed augmentation: windows rescaled by a factor in [1/A, A] (1: off).
    #[arg(long, default_value_t = crate::neural::train::TrainConfig::default().speed_augment)]
    pub speed_augment: f64,
    /// Weight of the variety term (best-of-M ADE) added to the energy score (0: off).
    #[arg(long, default_value_t = crate::neural::train::TrainConfig::default().variety)]
    pub variety: f64,
    /// Networks in the ensemble, seeds --seed, --seed + 1, …, trained side by side.
    #[arg(long, default_value_t = crate::neural::MEMBERS)]
    pub members: usize,
    /// Instead of training, join these model files (members trained apart, e.g. one --seed
    /// each, on the same scene's split) into one ensemble.
    #[arg(long, value_delimiter = ',', num_args = 1..)]
    pub join: Vec<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// `drcc forecast-eval`.
#[derive(Args, Clone)]
pub struct ForecastEvalArgs {
    /// Data folder (default as for `eval`).
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// Scenes, none twice.
    #[arg(long, default_value = "eth,hotel,univ,zara1,zara2")]
    pub scenes: String,
    /// test (the benchmark) | val (the training sequences' validation parts).
    #[arg(long, default_value = "test")]
    pub split: String,
    /// Samples for best-of-N.
    #[arg(long, default_value_t = 20)]
    pub best_of: usize,
    /// Samples for calibration and timing (the controller's M).
    #[arg(long, default_value_t = 30)]
    pub samples: usize,
    /// The learned forecaster's hyperparameters.
    #[command(flatten)]
    pub learned: LearnedArgs,
    /// Worker threads for the accuracy part (timing is always one thread).
    #[arg(long)]
    pub threads: Option<usize>,
    /// The neural forecaster's model files, `{scene}` replaced by the scene (default: the
    /// shipped models, host/models/neural/forecaster-{scene}.dnf); `none` leaves it out.
    #[arg(long)]
    pub neural: Option<String>,
    /// Factor on the neural forecaster's spread about its per-step mean, S or S,F (F for first
    /// sightings), as `eval --spread-scale` applies it (1: as forecast).
    #[arg(long, default_value = "1", allow_hyphen_values = true)]
    pub neural_spread: String,
    /// Output folder.
    #[arg(long, default_value = "out/forecast")]
    pub out: PathBuf,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// What `eval`, `sweep` and `demo` share: data, forecaster, risk model, planner, output.
#[derive(Args, Clone)]
pub struct Common {
    /// Data folder (holding eth-ucy/ and drcc-protocol/). Default: env DRCC_DATA, else
    /// ../shared/data, else the workspace's ../shared/data.
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// Risk model: paper | tight | exact | reference, or the baselines gaussian | mean-only.
    #[arg(long, default_value = "paper")]
    pub model: String,
    /// Risk allocation: per-step | joint.
    #[arg(long, default_value = "per-step")]
    pub allocation: String,
    /// Forecaster: cv | learned | learned:MODEL | oracle | file:PATH (`{scene}` in MODEL and
    /// PATH is replaced by the scene name). `learned` fits the learned forecaster on the
    /// scene's leave-one-out train split at start-up (about a second).
    #[arg(long, alias = "predictor", default_value = "cv")]
    pub forecaster: String,
    /// Pedestrians between 0.4 s rows: linear | zoh.
    #[arg(long, default_value = "linear")]
    pub interp: String,
    /// ETH clock: paper (0.4 s per row, time-compressed) | physical (0.667 s per row), or a
    /// time-scale factor.
    #[arg(long, default_value = "paper", allow_hyphen_values = true)]
    pub eth_clock: String,
    /// Forecast samples M (2 to 1000).
    #[arg(long, default_value_t = 30)]
    pub samples: usize,
    /// Scale every forecast's spread about its mean (covariance × S²): `S`, or `S,F` for
    /// factor F on first sightings (one observed position) and S on the rest. For the paper's
    /// bound, spread × S at ε is the same as ε/S² (docs/forecasters.md).
    #[arg(long, default_value = "1", allow_hyphen_values = true)]
    pub spread_scale: String,
    /// Output folder.
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    /// Candidate evaluation: cpu | gpu (wgpu; an error, not a crash, without an adapter).
    #[arg(long, default_value = "cpu")]
    pub backend: String,
    /// Controller: drcc | exhaustive | exhaustive-free | bic | bic-lqstep | bic-reference | entropic |
    /// entropic-free | rssac | rssac-sigma0 | rssac-reference | rssac-reference-sigma0 |
    /// crowdnav | crowdnav:MODEL | crowdnav-reference | crowdnav-reference:MODEL (CrowdNav's
    /// SARL, the shipped model or MODEL) (the baselines ignore --model, --allocation and --eps).
    #[arg(long, default_value = "drcc")]
    pub method: String,
    /// DRCC-MPC as the paper runs it, bit for bit as this tool did before the smooth default:
    /// no acceleration limit, the best sample applied (--accel-max and --plan-choice still
    /// override it).
    #[arg(long)]
    pub paper_cem: bool,
    /// DRCC-MPC's acceleration limit a_max (m/s², > 0; the linear one for the diff-drive
    /// robot), or `none`. Every planned and applied input change is within a_max·Δt.
    /// Default 2, none with --paper-cem.
    #[arg(long, allow_hyphen_values = true)]
    pub accel_max: Option<String>,
    /// Which plan DRCC-MPC applies: mean (the CEM's mean when feasible, else the best
    /// sample; default) | elite-mean (the last elites' mean when feasible) | best-sample (the
    /// paper's; default with --paper-cem).
    #[arg(long)]
    pub plan_choice: Option<String>,
    /// Time correlation β ∈ [0, 1) of DRCC-MPC's sampling noise (0: white, the paper's;
    /// default 0.9, 0 with --paper-cem).
    #[arg(long, allow_hyphen_values = true)]
    pub noise_correlation: Option<String>,
    /// DRCC-MPC's robot: single-integrator (the paper's, |u| ≤ 2 m/s) | diff-drive (unicycle,
    /// v ∈ [−0.35, 2] m/s, |ω| ≤ 1.9 rad/s, angular acceleration ≤ 3.5 rad/s²; CPU only).
    #[arg(long, default_value = "single-integrator")]
    pub robot: String,
    /// The pedestrians: replay (the recording, which never reacts; the paper's protocol),
    /// orca or social-force (simulated humans that react; the recorded scenes become
    /// data-seeded crowds).
    #[arg(long, default_value = "replay")]
    pub crowd: String,
    /// Whether the simulated humans see (and avoid) the robot: true or false. Default: true in
    /// a data-seeded crowd, false in CrowdNav's scenarios (CrowdNav's default).
    #[arg(long)]
    pub robot_visible: Option<String>,
    /// Humans per CrowdNav episode (circle-crossing, square-crossing), a list: each count is a
    /// scenario (up to 14 fit on the 4 m circle, 22 on a 6 m one).
    #[arg(long, default_value = "5")]
    pub humans: String,
    /// Radius (m) of CrowdNav's circle, the robot going from (0, −R) to (0, R) (4 m fits 14
    /// humans, 6 m 22).
    #[arg(long, default_value_t = 4.0, allow_hyphen_values = true)]
    pub circle_radius: f64,
}

/// `drcc eval`.
#[derive(Args, Clone)]
pub struct EvalArgs {
    /// The flags shared with the other run commands.
    #[command(flatten)]
    pub common: Common,
    /// Runs: A..B (inclusive), N (the first N runs, 1..N) or a list 3,7,9, each a row of
    /// start_positions.csv counted from 1; no run twice.
    #[arg(long, default_value = "1..300", allow_hyphen_values = true)]
    pub runs: String,
    /// Scenes (eth, hotel, univ, zara1, zara2) and CrowdNav's scenarios (circle-crossing,
    /// square-crossing; with --crowd orca or social-force), none twice.
    #[arg(long, alias = "scenario", default_value = "eth,hotel")]
    pub scenes: String,
    /// Risk levels ε, each in (0, 1), none twice.
    #[arg(long, default_value = "0.05,0.1,0.15", allow_hyphen_values = true)]
    pub eps: String,
    /// Only the runs with index ≡ I (mod N), shards counted from 0 (0/4, 1/4, 2/4, 3/4);
    /// writes eval-shard-I-of-N.{md,csv,json} (all-methods-shard-I-of-N with --all-methods),
    /// for `drcc merge`.
    #[arg(long)]
    pub shard: Option<String>,
    /// The threads, start index and progress.
    #[command(flatten)]
    pub run: RunArgs,
    /// The full comparison (the paper's Table I): DRCC-MPC paper and tight models and the
    /// Gaussian constraint at every ε, mean-only, exhaustive search, BIC, entropic-risk search;
    /// writes all-methods.{md,csv,json} (ignores --method, --model, --allocation).
    #[arg(long)]
    pub all_methods: bool,
}

/// `drcc sweep`.
#[derive(Args, Clone)]
pub struct SweepArgs {
    /// The flags shared with the other run commands.
    #[command(flatten)]
    pub common: Common,
    /// Runs: A..B (inclusive), N (the first N runs, 1..N) or a list 3,7,9, each a row of
    /// start_positions.csv counted from 1; no run twice.
    #[arg(long, default_value = "1..50", allow_hyphen_values = true)]
    pub runs: String,
    /// Scenes (eth, hotel, univ, zara1, zara2), none twice.
    #[arg(long, default_value = "hotel")]
    pub scenes: String,
    /// The risk levels ε of the sweep, each in (0, 1), none twice.
    #[arg(
        long,
        default_value = "0.01,0.05,0.1,0.15,0.2,0.3",
        allow_hyphen_values = true
    )]
    pub eps: String,
    /// Only the runs with index ≡ I (mod N), shards counted from 0 (0/4, 1/4, 2/4, 3/4);
    /// writes sweep-shard-I-of-N.{md,csv,json,svg}, for `drcc merge`.
    #[arg(long)]
    pub shard: Option<String>,
    /// The threads, start index and progress.
    #[command(flatten)]
    pub run: RunArgs,
}

/// How `eval` and `sweep` run: threads, start index, progress.
#[derive(Args, Clone)]
pub struct RunArgs {
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Start index on the 0.4 s grid for every scene (default: the paper's, ETH 905 / Hotel 401).
    #[arg(long)]
    pub start_index: Option<i64>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// `drcc demo`.
#[derive(Args, Clone)]
pub struct DemoArgs {
    /// The flags shared with the other run commands.
    #[command(flatten)]
    pub common: Common,
    /// Scene for the real-data demo, or a CrowdNav scenario (circle-crossing,
    /// square-crossing; with --crowd orca or social-force, --run the episode).
    #[arg(long, default_value = "hotel")]
    pub scene: String,
    /// Run index (row of start_positions.csv).
    #[arg(long, default_value_t = 1)]
    pub run: usize,
    /// Risk level ε, in (0, 1).
    #[arg(long, default_value_t = 0.05, allow_hyphen_values = true)]
    pub eps: f64,
    /// Use the synthetic crowd even when data is available (without --data, DRCC_DATA or a
    /// ../shared/data folder the demo uses it too; a --data that holds no data is an error).
    #[arg(long)]
    pub synthetic: bool,
    /// Times (s) at which forecasts and ellipses are drawn.
    #[arg(long, default_value = "0,2.4,4.8,7.2", allow_hyphen_values = true)]
    pub at: String,
}

/// `drcc risk`.
#[derive(Args, Clone)]
pub struct RiskArgs {
    /// Pedestrian mean `x,y`.
    #[arg(long, allow_hyphen_values = true)]
    pub mean: String,
    /// Covariance `xx,xy,yy`.
    #[arg(long, allow_hyphen_values = true)]
    pub cov: String,
    /// Robot position `x,y`.
    #[arg(long, allow_hyphen_values = true)]
    pub robot: String,
    /// Risk level ε, in (0, 1).
    #[arg(long, default_value_t = 0.05, allow_hyphen_values = true)]
    pub eps: f64,
    /// Risk model: paper | tight | exact | reference, or the baselines gaussian | mean-only.
    #[arg(long, default_value = "paper")]
    pub model: String,
    /// Collision radius (m), positive.
    #[arg(long, default_value_t = 0.4, allow_hyphen_values = true)]
    pub radius: f64,
}
