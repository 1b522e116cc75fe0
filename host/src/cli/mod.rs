//! The command line: every parser of a flag's text (`--runs 1..300`, `--eps 0.05,0.1`,
//! `--method entropic`, …) in this module, each failing with a [`ValueError`] that names the
//! flag, the value and what would be valid; [`CliError`], every error a command can end with;
//! the flags as clap parses them ([`args`]) and the commands ([`commands`]). The fuzz target
//! `cli_values` drives the parsers. CLI layer: the top of the host.

pub mod args;
pub mod commands;
pub mod crowdnav;
pub mod neural;

use std::path::PathBuf;

use drcc_core::cem::PlanChoice;
use drcc_core::{RiskAllocation, RiskModel};

use crate::crowd::CrowdKind;
use crate::crowd::scenario::{Layout, MAX_HUMANS};
use crate::data::{DataError, SceneName};
use crate::demo::DemoError;
use crate::eval::merge::MergeError;
use crate::eval::report::ReportError;
use crate::eval::{EvalError, MAX_RUNS};
use crate::forecast_eval::{ForecastEvalError, Split};
use crate::forecasters::{ForecasterError, PredictorChoice};
use crate::learned::{ConfigError, LearnedError, ModelError};
use crate::output::WriteError;
use crate::planners::drcc::{ControlOptions, Robot};
use crate::planners::{
    Backend, BicConfig, BicPlant, CostateModel, EntropicConfig, ExhaustiveConfig, Method,
    RssacConfig, SarlConfig, SarlDeploy, SarlModel,
};
use crate::plot::PlotError;
use crate::replay::{Clock, Interpolation};

/// A flag's value that does not parse: `--FLAG: "VALUE" is not EXPECTED`.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("--{flag}: {value:?} is not {expected}")]
pub struct ValueError {
    /// The flag, without its dashes.
    pub flag: &'static str,
    /// The offending text (for a list, the offending item).
    pub value: String,
    /// What would be valid.
    pub expected: String,
}

impl ValueError {
    fn new(flag: &'static str, value: &str, expected: impl Into<String>) -> Self {
        Self {
            flag,
            value: value.to_string(),
            expected: expected.into(),
        }
    }
}

/// Every error a `drcc` command can end with (printed as `drcc: error: …`).
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    /// A flag's value.
    #[error(transparent)]
    Value(#[from] ValueError),
    /// A combination of flags, or a bound a flag's value is outside of.
    #[error("{0}")]
    Usage(String),
    /// No data folder.
    #[error(
        "no data folder: pass --data DIR or set DRCC_DATA (the folder holding eth-ucy/ and drcc-protocol/)"
    )]
    NoData,
    /// A data file.
    #[error(transparent)]
    Data(#[from] DataError),
    /// An evaluation.
    #[error(transparent)]
    Eval(#[from] EvalError),
    /// Merging shard files.
    #[error(transparent)]
    Merge(#[from] MergeError),
    /// Writing the reports.
    #[error(transparent)]
    Report(#[from] ReportError),
    /// Building a forecaster.
    #[error(transparent)]
    Forecaster(#[from] ForecasterError),
    /// The forecast benchmark.
    #[error(transparent)]
    ForecastEval(#[from] ForecastEvalError),
    /// The demo.
    #[error(transparent)]
    Demo(#[from] DemoError),
    /// The learned forecaster's hyperparameters.
    #[error("learned forecaster: {0}")]
    LearnedConfig(#[from] ConfigError),
    /// Fitting the learned forecaster.
    #[error(transparent)]
    Learned(#[from] LearnedError),
    /// A model file.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// A network's model file (SARL's, the neural forecaster's).
    #[error(transparent)]
    NetworkModel(#[from] crate::nn::ModelFileError),
    /// CrowdNav's environment (a scenario that cannot be placed).
    #[error("CrowdNav environment: {0}")]
    Crowd(#[from] crate::crowd::CrowdError),
    /// A figure.
    #[error(transparent)]
    Plot(#[from] PlotError),
    /// An output file.
    #[error(transparent)]
    Write(#[from] WriteError),
    /// A JSON output.
    #[error("JSON: {0}")]
    Json(#[from] serde_json::Error),
    /// The worker threads.
    #[error("--threads: {0}")]
    Threads(#[from] rayon::ThreadPoolBuildError),
    /// Some runs of an evaluation failed (each error was printed with its runs; the reports,
    /// which record them, were written).
    #[error("{failed} of {total} runs failed (see above; the reports record each error)")]
    RunsFailed {
        /// Runs that failed.
        failed: usize,
        /// Runs in all.
        total: usize,
    },
    /// A file named on the command line that cannot be used.
    #[error("{}: {message}", path.display())]
    File {
        /// The file.
        path: PathBuf,
        /// Why.
        message: String,
    },
}

/// `--forecaster`: `cv`, `oracle`, `learned`, `learned:MODEL`, `neural`, `neural:MODEL` or
/// `file:PATH`.
pub fn parse_forecaster(s: &str) -> Result<PredictorChoice, ValueError> {
    match s {
        "cv" => Ok(PredictorChoice::Cv),
        "oracle" => Ok(PredictorChoice::Oracle),
        "learned" => Ok(PredictorChoice::Learned(None)),
        "neural" => Ok(PredictorChoice::Neural(None)),
        _ => {
            if let Some(p) = s.strip_prefix("learned:").filter(|p| !p.is_empty()) {
                return Ok(PredictorChoice::Learned(Some(p.to_string())));
            }
            if let Some(p) = s.strip_prefix("neural:").filter(|p| !p.is_empty()) {
                return Ok(PredictorChoice::Neural(Some(p.to_string())));
            }
            s.strip_prefix("file:")
                .filter(|p| !p.is_empty())
                .map(|p| PredictorChoice::File(p.to_string()))
                .ok_or_else(|| {
                    ValueError::new(
                        "forecaster",
                        s,
                        "a forecaster (cv, oracle, learned, learned:MODEL, neural, neural:MODEL, file:PATH)",
                    )
                })
        }
    }
}

/// `--model`: `paper`, `tight`, `exact`, `reference`, or the baselines `gaussian` and
/// `mean-only` (names as [`crate::planners::drcc::model_name`] writes them).
pub fn parse_model(s: &str) -> Result<RiskModel, ValueError> {
    match s {
        "paper" => Ok(RiskModel::Paper),
        "tight" => Ok(RiskModel::Tight),
        "exact" => Ok(RiskModel::Exact),
        "reference" => Ok(RiskModel::ReferenceCompat),
        "gaussian" => Ok(RiskModel::Gaussian),
        "mean-only" => Ok(RiskModel::MeanOnly),
        _ => Err(ValueError::new(
            "model",
            s,
            "a risk model (paper, tight, exact, reference, gaussian, mean-only)",
        )),
    }
}

/// `--allocation`: `per-step` (or `perstep`) or `joint`.
pub fn parse_allocation(s: &str) -> Result<RiskAllocation, ValueError> {
    match s {
        "per-step" | "perstep" => Ok(RiskAllocation::PerStep),
        "joint" => Ok(RiskAllocation::Joint),
        _ => Err(ValueError::new(
            "allocation",
            s,
            "a risk allocation (per-step, joint)",
        )),
    }
}

/// `--runs`: `A..B` (inclusive, 1-based), `N` (= `1..N`) or a comma list without repeats; at
/// most [`MAX_RUNS`] runs (fuzz/regressions/cli_values).
pub fn parse_runs(s: &str) -> Result<Vec<usize>, ValueError> {
    let bad = || {
        ValueError::new(
            "runs",
            s,
            format!("a run list (e.g. 1..300, 50, or 3,7,9; at most {MAX_RUNS} runs)"),
        )
    };
    if let Some((a, b)) = s.split_once("..") {
        let a: usize = a.trim().parse().map_err(|_| bad())?;
        let b: usize = b
            .trim()
            .trim_start_matches('=')
            .parse()
            .map_err(|_| bad())?;
        if a == 0 || b < a || b - a >= MAX_RUNS {
            return Err(bad());
        }
        return Ok((a..=b).collect());
    }
    if s.contains(',') {
        let v: Result<Vec<usize>, _> = s.split(',').map(|x| x.trim().parse::<usize>()).collect();
        let v = v.map_err(|_| bad())?;
        if v.contains(&0) {
            return Err(bad());
        }
        return no_repeats("runs", s, v);
    }
    let n: usize = s.trim().parse().map_err(|_| bad())?;
    if n == 0 || n > MAX_RUNS {
        return Err(bad());
    }
    Ok((1..=n).collect())
}

/// `--shard I/N` (`0 ≤ I < N`).
pub fn parse_shard(s: &str) -> Result<(usize, usize), ValueError> {
    let bad = || {
        ValueError::new(
            "shard",
            s,
            "a shard I/N with 0 <= I < N (shards count from 0: 0/2 and 1/2)",
        )
    };
    let (i, n) = s.split_once('/').ok_or_else(bad)?;
    let (i, n): (usize, usize) = (
        i.trim().parse().map_err(|_| bad())?,
        n.trim().parse().map_err(|_| bad())?,
    );
    if n == 0 || i >= n {
        return Err(bad());
    }
    Ok((i, n))
}

/// `--spread-scale S` or `S,F` (pedestrians observed at least twice, first sightings):
/// positive, finite factors; `flag` names the flag in the error (`spread-scale`,
/// `neural-spread`).
pub fn parse_spread_scale(flag: &'static str, s: &str) -> Result<(f64, f64), ValueError> {
    let parse = |t: &str| {
        t.trim()
            .parse::<f64>()
            .ok()
            .filter(|v| *v > 0.0 && v.is_finite())
            .ok_or_else(|| ValueError::new(flag, s, "S or S,F with positive, finite factors"))
    };
    match s.split_once(',') {
        Some((a, b)) => Ok((parse(a)?, parse(b)?)),
        None => parse(s).map(|v| (v, v)),
    }
}

/// `--method`: `drcc`, `exhaustive`, `exhaustive-free` (no latency, 4 free segments), `bic`,
/// `bic-lqstep` (the cell holds for a 0.4 s LQ step), `bic-reference` (the reference's
/// acceleration/velocity mix), `entropic`, `entropic-free` (no latency), `rssac` (σ = 1),
/// `rssac-sigma0`, `rssac-reference` and `rssac-reference-sigma0` (the reference's
/// double-integrator costates); the names
/// [`Method::name`] writes; `crowdnav[:MODEL]` and `crowdnav-reference[:MODEL]` (SARL, the
/// velocity held or the reference's acceleration applied as a velocity) with the shipped
/// model or `MODEL` (a file `drcc train-crowdnav` wrote).
pub fn parse_method(s: &str) -> Result<Method, CliError> {
    let (name, file) = match s.split_once(':') {
        Some((n, f)) => (n, Some(f)),
        None => (s, None),
    };
    if let Some(deploy) = match name {
        "crowdnav" => Some(SarlDeploy::Velocity),
        "crowdnav-reference" => Some(SarlDeploy::ReferenceAcceleration),
        _ => None,
    } {
        let path = file.map_or_else(crate::planners::sarl::default_model_path, PathBuf::from);
        let model = SarlModel::load(&path)?;
        return Ok(Method::Sarl(SarlConfig {
            deploy,
            ..SarlConfig::new(model)
        }));
    }
    Ok(match s {
        "drcc" => Method::Drcc,
        "exhaustive" => Method::Exhaustive(ExhaustiveConfig::default()),
        "exhaustive-free" => Method::Exhaustive(ExhaustiveConfig {
            latency: false,
            ..ExhaustiveConfig::default()
        }),
        "bic" => Method::Bic(BicConfig::default()),
        "bic-lqstep" => Method::Bic(BicConfig {
            cell_dt: Some(0.4),
            ..BicConfig::default()
        }),
        "bic-reference" => Method::Bic(BicConfig {
            plant: BicPlant::ReferenceAcceleration,
            ..BicConfig::default()
        }),
        "entropic" => Method::Entropic(EntropicConfig::default()),
        "entropic-free" => Method::Entropic(EntropicConfig {
            latency: false,
            ..EntropicConfig::default()
        }),
        "rssac" => Method::Rssac(RssacConfig::default()),
        "rssac-sigma0" => Method::Rssac(RssacConfig {
            sigma: 0.0,
            ..RssacConfig::default()
        }),
        "rssac-reference" => Method::Rssac(RssacConfig {
            model: CostateModel::Reference,
            ..RssacConfig::default()
        }),
        "rssac-reference-sigma0" => Method::Rssac(RssacConfig {
            sigma: 0.0,
            model: CostateModel::Reference,
            ..RssacConfig::default()
        }),
        _ => {
            return Err(ValueError::new(
                "method",
                s,
                "a method (drcc, exhaustive, exhaustive-free, bic, bic-lqstep, bic-reference, entropic, entropic-free, rssac, rssac-sigma0, rssac-reference, rssac-reference-sigma0, crowdnav[:MODEL], crowdnav-reference[:MODEL])",
            )
            .into());
        }
    })
}

/// `--paper-cem`, `--accel-max`, `--plan-choice` and `--robot`: DRCC-MPC's motion options
/// (the paper's with `paper_cem`, else the smooth default, then the overrides).
pub fn parse_control(
    paper_cem: bool,
    accel_max: Option<&str>,
    plan_choice: Option<&str>,
    noise_correlation: Option<&str>,
    robot: &str,
) -> Result<ControlOptions, ValueError> {
    let mut c = if paper_cem {
        ControlOptions::PAPER
    } else {
        ControlOptions::default()
    };
    c.robot = match robot {
        "single-integrator" => Robot::SingleIntegrator,
        "diff-drive" => Robot::DiffDrive,
        _ => {
            return Err(ValueError::new(
                "robot",
                robot,
                "a robot (single-integrator, diff-drive)",
            ));
        }
    };
    if let Some(a) = accel_max {
        c.accel_max = match a {
            "none" => None,
            _ => match a.parse::<f64>() {
                // 1e-5 m/s² keeps a_max·Δt a normal f32 (the core's bound on increments).
                Ok(v) if v.is_finite() && (1e-5..=1e6).contains(&v) => Some(v),
                _ => {
                    return Err(ValueError::new(
                        "accel-max",
                        a,
                        "an acceleration in [1e-5, 1e6] m/s² or none",
                    ));
                }
            },
        };
    }
    if let Some(b) = noise_correlation {
        c.noise_correlation = match b.parse::<f64>() {
            Ok(v) if (0.0..1.0).contains(&v) => v,
            _ => return Err(ValueError::new("noise-correlation", b, "in [0, 1)")),
        };
    }
    if let Some(p) = plan_choice {
        c.choice = match p {
            "mean" => PlanChoice::Mean,
            "elite-mean" => PlanChoice::EliteMean,
            "best-sample" => PlanChoice::BestSample,
            _ => {
                return Err(ValueError::new(
                    "plan-choice",
                    p,
                    "a plan choice (mean, elite-mean, best-sample)",
                ));
            }
        };
    }
    Ok(c)
}

/// `--backend`: `cpu` or `gpu`.
pub fn parse_backend(s: &str) -> Result<Backend, ValueError> {
    match s {
        "cpu" => Ok(Backend::Cpu),
        "gpu" => Ok(Backend::Gpu),
        _ => Err(ValueError::new("backend", s, "a backend (cpu, gpu)")),
    }
}

/// `--eps`: a comma list of risk levels, each in `(0, 1)`, none twice.
pub fn parse_eps_list(s: &str) -> Result<Vec<f64>, ValueError> {
    let v = s
        .split(',')
        .map(|x| match x.trim().parse::<f64>() {
            Ok(e) if e > 0.0 && e < 1.0 => Ok(e),
            _ => Err(ValueError::new("eps", x, "in (0, 1)")),
        })
        .collect::<Result<Vec<f64>, _>>()?;
    no_repeats("eps", s, v)
}

/// `v` (parsed from `s`) if no value repeats: a repeated run, scene or ε would be counted twice
/// in the means and shrink the reported standard deviations.
fn no_repeats<T: PartialEq + std::fmt::Debug>(
    flag: &'static str,
    s: &str,
    v: Vec<T>,
) -> Result<Vec<T>, ValueError> {
    match v.iter().enumerate().find(|(i, x)| v[..*i].contains(x)) {
        Some((_, x)) => Err(ValueError::new(
            flag,
            s,
            format!("a list without repeats ({x:?} is given twice)"),
        )),
        None => Ok(v),
    }
}

/// One scene name for `flag` (`eth`, `hotel`, `univ`, `zara1`, `zara2`).
pub fn parse_scene(flag: &'static str, s: &str) -> Result<SceneName, ValueError> {
    SceneName::parse(s)
        .ok_or_else(|| ValueError::new(flag, s, "a scene (eth, hotel, univ, zara1, zara2)"))
}

/// `--scenes`: a comma list of scene names, none twice.
pub fn parse_scenes(s: &str) -> Result<Vec<SceneName>, ValueError> {
    let v = s
        .split(',')
        .map(|x| parse_scene("scenes", x.trim()))
        .collect::<Result<Vec<_>, _>>()?;
    no_repeats("scenes", s, v)
}

/// `--scenes` / `--scenario`: a comma list of scene names and CrowdNav scenarios
/// (`circle-crossing`, `square-crossing`), none twice.
pub fn parse_scenarios(s: &str) -> Result<(Vec<SceneName>, Vec<Layout>), ValueError> {
    let mut scenes = Vec::new();
    let mut layouts = Vec::new();
    for x in s.split(',').map(str::trim) {
        match x {
            "circle-crossing" => layouts.push(Layout::CircleCrossing),
            "square-crossing" => layouts.push(Layout::SquareCrossing),
            _ => scenes.push(SceneName::parse(x).ok_or_else(|| {
                ValueError::new(
                    "scenes",
                    x,
                    "a scene (eth, hotel, univ, zara1, zara2) or a CrowdNav scenario (circle-crossing, square-crossing)",
                )
            })?),
        }
    }
    Ok((
        no_repeats("scenes", s, scenes)?,
        no_repeats("scenes", s, layouts)?,
    ))
}

/// `--crowd`: `replay`, `orca` or `social-force`.
pub fn parse_crowd(s: &str) -> Result<CrowdKind, ValueError> {
    CrowdKind::parse(s).ok_or_else(|| ValueError::new("crowd", s, "replay, orca or social-force"))
}

/// `--robot-visible`: `true` or `false`.
pub fn parse_visible(s: &str) -> Result<bool, ValueError> {
    match s {
        "true" => Ok(true),
        "false" => Ok(false),
        _ => Err(ValueError::new("robot-visible", s, "true or false")),
    }
}

/// `--humans`: a comma list of human counts from 1 to [`MAX_HUMANS`], none twice.
pub fn parse_humans(s: &str) -> Result<Vec<usize>, ValueError> {
    let v = s
        .split(',')
        .map(|x| {
            x.trim()
                .parse::<usize>()
                .ok()
                .filter(|n| (1..=MAX_HUMANS).contains(n))
                .ok_or_else(|| {
                    ValueError::new("humans", x, format!("a human count from 1 to {MAX_HUMANS}"))
                })
        })
        .collect::<Result<Vec<_>, _>>()?;
    no_repeats("humans", s, v)
}

/// `--eth-clock`: `paper` (0.4 s per row), `physical` (0.667 s per row) or a positive,
/// finite time-scale factor.
pub fn parse_eth_clock(s: &str) -> Result<f64, ValueError> {
    match s {
        "paper" => Ok(1.0),
        "physical" => Ok(Clock::ETH_PHYSICAL_SCALE),
        x => x
            .parse::<f64>()
            .ok()
            .filter(|v| *v > 0.0 && v.is_finite())
            .ok_or_else(|| {
                ValueError::new(
                    "eth-clock",
                    x,
                    "an ETH clock (paper, physical, or a positive time-scale factor)",
                )
            }),
    }
}

/// `--interp`: `linear` or `zoh`.
pub fn parse_interpolation(s: &str) -> Result<Interpolation, ValueError> {
    match s {
        "linear" => Ok(Interpolation::Linear),
        "zoh" => Ok(Interpolation::ZeroOrderHold),
        x => Err(ValueError::new(
            "interp",
            x,
            "an interpolation (linear, zoh)",
        )),
    }
}

/// `--split`: `test` (the benchmark) or `val` (the training sequences' validation parts).
pub fn parse_split(s: &str) -> Result<Split, ValueError> {
    match s {
        "test" => Ok(Split::Test),
        "val" => Ok(Split::Val),
        x => Err(ValueError::new("split", x, "a split (test, val)")),
    }
}

/// `n` comma-separated finite numbers for `flag` (`drcc risk --mean 0,0`).
pub fn parse_floats(flag: &'static str, s: &str, n: usize) -> Result<Vec<f32>, ValueError> {
    let v: Result<Vec<f32>, _> = s.split(',').map(|x| x.trim().parse::<f32>()).collect();
    match v {
        Ok(v) if v.len() == n && v.iter().all(|x| x.is_finite()) => Ok(v),
        _ => Err(ValueError::new(
            flag,
            s,
            format!("{n} comma-separated finite numbers"),
        )),
    }
}

/// `--at`: the control steps `round(t/Δt)` at which the demo figure draws forecasts, from
/// comma-separated times `t` (s), each within the run, `0 ≤ t ≤ duration`.
pub fn parse_times(at: &str, duration: f64, dt: f64) -> Result<Vec<usize>, ValueError> {
    at.split(',')
        .map(|x| match x.trim().parse::<f64>() {
            Ok(t) if (0.0..=duration).contains(&t) => Ok((t / dt).round() as usize),
            _ => Err(ValueError::new(
                "at",
                x,
                format!("a time within the run (0 to {duration} s)"),
            )),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::parse_times;

    #[test]
    fn times_are_the_control_steps_of_times_within_the_run() {
        // The control step as the controller holds it (0.1 in f32), as the demo passes it.
        let dt = f64::from(0.1f32);
        assert_eq!(
            parse_times("0,2.4,4.8,7.2", 10.0, dt).unwrap(),
            [0, 24, 48, 72]
        );
        assert_eq!(
            parse_times(" 10 ", 10.0, dt).unwrap(),
            [100],
            "the last check"
        );
        for bad in ["10.05", "-0.1", "20", "x", "", "1,,2", "NaN", "inf"] {
            let e = parse_times(bad, 10.0, dt).unwrap_err().to_string();
            assert!(
                e.starts_with("--at:") && e.contains("0 to 10 s"),
                "{bad}: {e}"
            );
        }
    }
}
