//! DRCC-MPC on the host: datasets, forecasters, planners, the closed loop and the evaluation.
//!
//! The modules form layers; a module imports only from its own layer or the ones before it
//! (`host/tests/architecture.rs` fails on a cycle or an upward import):
//!
//! 1. **Utilities** — [`output`] (atomic files, progress bar), [`seeds`] (run seeds, hashes),
//!    [`stats`] (means, timing summaries, clustered SE, McNemar), [`scoring`] (the forecast
//!    scoring rules and the closed loop's forecast-check sums), [`kdtree`], [`motion`] (a
//!    run's motion and social-navigation metrics), [`nn`] (the deep-learning toolkit on
//!    `burn` that SARL and the neural forecaster share).
//! 2. **Data and replay** — [`data`] (the Trajectron++ split files and BIWI `obsmat.txt`, with
//!    located errors), [`replay`] (non-reactive replay of recorded pedestrians), [`scene`] (the
//!    evaluation's scenes loaded and centred, the synthetic crowd), [`crowd`] (reactive
//!    crowds: ORCA and social-force humans, CrowdNav's scenarios, data-seeded crowds),
//!    [`paper`] (the paper's Table I, read from its CSV).
//! 3. **Forecasters** — [`predict`] (the [`predict::Predictor`] trait: calibrated constant
//!    velocity, oracle, file), [`learned`] (the learned multimodal forecaster and its model
//!    file), [`neural`] (the neural forecaster, its training and model file), [`forecasters`]
//!    (which forecaster a run uses, built for a scene).
//! 4. **Planners** — [`planners`]: DRCC-MPC and the comparison's baselines (exhaustive search,
//!    BIC, RSSAC, entropic-risk search) behind one [`planners::Planner`] interface.
//! 5. **Closed loop** — [`sim`]: crowd, forecaster, planner, robot, and the DESIGN §4 metrics.
//! 6. **Evaluation** — [`eval`] (the paper's protocol: runs, summaries, shards and merging),
//!    [`forecast_eval`] (the ETH/UCY forecast benchmark), [`demo`] (one traced run).
//! 7. **Reports and figures** — [`eval::report`], [`eval::paper_report`] (our Table I beside
//!    the paper's), [`forecast_eval::report`], [`plot`].
//! 8. **CLI** — [`cli`]: every command-line value parser and the commands' error type; the
//!    binary `drcc` (`src/main.rs`).
#![forbid(unsafe_code)]
#![deny(missing_docs)]

pub mod cli;
pub mod crowd;
pub mod data;
pub mod demo;
pub mod eval;
pub mod forecast_eval;
pub mod forecasters;
pub mod kdtree;
pub mod learned;
pub mod motion;
pub mod neural;
pub mod nn;
pub mod output;
pub mod paper;
pub mod planners;
pub mod plot;
pub mod predict;
pub mod replay;
pub mod scene;
pub mod scoring;
pub mod seeds;
pub mod sim;
pub mod stats;
