//! The `drcc` commands. Each checks every flag and its output folder before it computes anything,
//! writes its files atomically, and ends with a [`CliError`] when anything failed — for `eval`,
//! `sweep` and `merge` also when some runs failed (after writing the reports that record them,
//! with each distinct error and the runs it hit printed on stderr).

use std::path::{Path, PathBuf};
use std::time::Instant;

use drcc_core::{Moments, Sym2, Vec2};

use super::args::{
    Cli, Command, Common, DemoArgs, EvalArgs, ExportArgs, FitArgs, ForecastEvalArgs, RiskArgs,
    RunArgs, SweepArgs,
};
use super::{CliError, ValueError};
use crate::data::DataDir;
use crate::demo;
use crate::eval::{self, CrowdOptions, EvalOptions, RunRecord};
use crate::forecast_eval::{self, ForecastEvalOptions};
use crate::forecasters::{self, PredictorChoice};
use crate::learned;
use crate::output::{prepare_dir, progress_bar, write_file};
use crate::planners::drcc::{ControlOptions, Robot, controller_config, model_name};
use crate::planners::{Backend, Method};
use crate::plot;
use crate::predict::ForecastSpec;
use crate::replay::{Clock, Interpolation};
use crate::scene;
use crate::sim;

/// Most forecast samples a command takes (`--samples`, `--best-of`).
pub const MAX_SAMPLES: usize = 1000;

/// Runs the command `cli` names.
pub fn run(cli: &Cli) -> Result<(), CliError> {
    match &cli.command {
        Command::Eval(a) => cmd_eval(a),
        Command::Merge { files, out } => cmd_merge(files, out),
        Command::Demo(a) => cmd_demo(a),
        Command::Sweep(a) => cmd_sweep(a),
        Command::Risk(a) => cmd_risk(a),
        Command::FitForecaster(a) => cmd_fit(a),
        Command::ForecastEval(a) => cmd_forecast_eval(a),
        Command::ExportForecasts(a) => cmd_export(a),
        Command::TrainCrowdnav(a) => super::crowdnav::cmd_train_crowdnav(a),
    }
}

/// The data folder: `--data` (which must hold the data), else `DRCC_DATA`, else a
/// `../shared/data` folder ([`DataDir::locate`]).
/// The paper's Table I from `data` ([`crate::paper`]): `None` (with a note on stderr) when the
/// file is not there, an error naming the line and field when it is malformed.
fn paper_table(data: &DataDir) -> Result<Option<crate::paper::PaperTable>, CliError> {
    let path = data.paper_table();
    if !path.is_file() {
        eprintln!(
            "note: {} not found: the report has no Table I comparison with the paper",
            path.display()
        );
        return Ok(None);
    }
    Ok(Some(crate::paper::load(&path)?))
}

fn locate(data: Option<&Path>) -> Result<DataDir, CliError> {
    let d = DataDir::locate(data).ok_or(CliError::NoData)?;
    if !d.root.join("eth-ucy").is_dir() {
        return Err(CliError::File {
            path: d.root.clone(),
            message: "no data folder here (it must hold eth-ucy/ and drcc-protocol/)".into(),
        });
    }
    Ok(d)
}

/// `--samples`, from 2 to [`MAX_SAMPLES`].
fn samples(n: usize) -> Result<usize, ValueError> {
    if (2..=MAX_SAMPLES).contains(&n) {
        Ok(n)
    } else {
        Err(ValueError {
            flag: "samples",
            value: n.to_string(),
            expected: format!("a sample count from 2 to {MAX_SAMPLES}"),
        })
    }
}

/// `--eps` of `demo` and `risk`: in `(0, 1)`.
fn epsilon(e: f64) -> Result<f64, ValueError> {
    if e > 0.0 && e < 1.0 {
        Ok(e)
    } else {
        Err(ValueError {
            flag: "eps",
            value: e.to_string(),
            expected: "in (0, 1)".into(),
        })
    }
}

/// What `eval` and `sweep` share before they compute: the options from the flags (`--runs`,
/// `--scenes` and `--eps` in `selection`), the data folder, and the output folder made ready.
fn prepare_eval(
    c: &Common,
    selection: [&str; 3],
    shard: Option<&str>,
    run: &RunArgs,
) -> Result<(EvalOptions, DataDir), CliError> {
    let opts = eval_options(c, selection, shard, run)?;
    let data = locate(c.data.as_deref())?;
    prepare_dir(&c.out)?;
    Ok((opts, data))
}

/// The options `eval` and `sweep` share, from the flags.
fn eval_options(
    c: &Common,
    [runs, scenes, eps]: [&str; 3],
    shard: Option<&str>,
    run: &RunArgs,
) -> Result<EvalOptions, CliError> {
    let spread = super::parse_spread_scale("spread-scale", &c.spread_scale)?;
    let method = super::parse_method(&c.method)?;
    let backend = super::parse_backend(&c.backend)?;
    let (scenes, layouts) = super::parse_scenarios(scenes)?;
    let predictor = super::parse_forecaster(&c.forecaster)?;
    let crowd = crowd_options(c, layouts, &predictor)?;
    Ok(EvalOptions {
        runs: super::parse_runs(runs)?,
        scenes,
        crowd,
        epsilons: super::parse_eps_list(eps)?,
        predictor,
        model: super::parse_model(&c.model)?,
        allocation: super::parse_allocation(&c.allocation)?,
        interpolation: super::parse_interpolation(&c.interp)?,
        eth_time_scale: super::parse_eth_clock(&c.eth_clock)?,
        samples: samples(c.samples)?,
        shard: shard.map(super::parse_shard).transpose()?,
        progress: !run.quiet,
        start_index: run.start_index,
        spread_scale: spread.0,
        spread_scale_fresh: spread.1,
        control: control_options(c, &method, backend)?,
        backend,
        method,
    })
}

/// The crowd flags (`--crowd`, `--robot-visible`, `--humans`, `--circle-radius`) with the
/// scenarios' `layouts`, checked against the forecaster before any run.
fn crowd_options(
    c: &Common,
    layouts: Vec<crate::crowd::scenario::Layout>,
    predictor: &crate::forecasters::PredictorChoice,
) -> Result<CrowdOptions, CliError> {
    let crowd = CrowdOptions {
        kind: super::parse_crowd(&c.crowd)?,
        robot_visible: c
            .robot_visible
            .as_deref()
            .map(super::parse_visible)
            .transpose()?,
        layouts,
        humans: super::parse_humans(&c.humans)?,
        circle_radius: c.circle_radius,
    };
    crowd
        .check(predictor)
        .map_err(|e| CliError::Usage(e.to_string()))?;
    Ok(crowd)
}

/// DRCC-MPC's motion flags; the differential drive is DRCC-MPC's only, on the CPU.
fn control_options(
    c: &Common,
    method: &Method,
    backend: Backend,
) -> Result<ControlOptions, CliError> {
    let control = super::parse_control(
        c.paper_cem,
        c.accel_max.as_deref(),
        c.plan_choice.as_deref(),
        c.noise_correlation.as_deref(),
        &c.robot,
    )?;
    if control.robot == Robot::DiffDrive {
        if *method != Method::Drcc {
            return Err(CliError::Usage(format!(
                "--robot diff-drive: only DRCC-MPC (--method drcc) plans for a differential-drive base; {} drives the holonomic robot",
                method.name()
            )));
        }
        if backend == Backend::Gpu {
            return Err(CliError::Usage(
                "--robot diff-drive runs on --backend cpu: the shader rolls out the single integrator only".into(),
            ));
        }
    }
    Ok(control)
}

/// `drcc eval` as a library call, for bindings (the Python module's `evaluate`): the runs that
/// `drcc eval FLAGS…` would run, with the same defaults and the same errors, returned as records
/// instead of written to files (no output folder is made; no progress bar unless `--quiet` is
/// left out and stderr is a terminal). `flags` are `eval`'s flags without the program and
/// subcommand names, e.g. `["--scenes", "eth", "--runs", "1..3", "--eps", "0.05"]`.
///
/// `forecaster`, when given, is the forecaster of every scene and run in place of
/// `--forecaster` ([`PredictorChoice::Custom`]; naming both is an error). Records come in
/// `drcc eval`'s order (row, scene, ε, run); a run that failed has its `error` set.
pub fn evaluate_with_flags(
    flags: &[String],
    forecaster: Option<std::sync::Arc<dyn crate::predict::Predictor>>,
) -> Result<Vec<RunRecord>, CliError> {
    use clap::parser::ValueSource;
    use clap::{CommandFactory, FromArgMatches};
    let argv = ["drcc".to_string(), "eval".to_string()]
        .into_iter()
        .chain(flags.iter().cloned());
    let usage = |e: clap::Error| CliError::Usage(e.render().to_string());
    let matches = Cli::command().try_get_matches_from(argv).map_err(usage)?;
    // Given on the command line (under its name or its alias), not the default.
    let forecaster_given = matches
        .subcommand_matches("eval")
        .and_then(|m| m.value_source("forecaster"))
        == Some(ValueSource::CommandLine);
    let cli = Cli::from_arg_matches(&matches).map_err(usage)?;
    let Command::Eval(a) = cli.command else {
        return Err(CliError::Usage("expected the flags of drcc eval".into()));
    };
    let mut opts = eval_options(
        &a.common,
        [&a.runs, &a.scenes, &a.eps],
        a.shard.as_deref(),
        &a.run,
    )?;
    if let Some(f) = forecaster {
        if forecaster_given {
            return Err(CliError::Usage(
                "--forecaster: a forecaster is given by the caller already; pass one, not both"
                    .into(),
            ));
        }
        // Checked with the crowd by `evaluate_set`, as every forecaster is.
        opts.predictor = PredictorChoice::Custom(forecasters::CustomPredictor(f));
    }
    let data = locate(a.common.data.as_deref())?;
    let rows = eval_rows(&opts, a.all_methods)?;
    with_threads(a.run.threads, || eval::evaluate_set(&data, &opts, &rows))?.map_err(CliError::from)
}

/// The rows `drcc eval` runs: every method of the comparison (with the shipped SARL model) for
/// `--all-methods`, else `opts` alone.
fn eval_rows(opts: &EvalOptions, all_methods: bool) -> Result<Vec<EvalOptions>, CliError> {
    Ok(if all_methods {
        let path = crate::planners::sarl::default_model_path();
        let sarl = crate::planners::SarlModel::load(&path)?;
        eval::all_methods(opts, Some(&sarl))
    } else {
        vec![opts.clone()]
    })
}

fn with_threads<T: Send>(
    threads: Option<usize>,
    f: impl FnOnce() -> T + Send,
) -> Result<T, CliError> {
    match threads {
        Some(n) => {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(n).build()?;
            Ok(pool.install(f))
        }
        None => Ok(f()),
    }
}

/// Prints the report and the files written.
fn announce(md: &str, paths: &[PathBuf]) {
    println!("{md}");
    for p in paths {
        eprintln!("wrote {}", p.display());
    }
}

/// After the reports are written: each distinct error of the failed runs on stderr with the runs
/// it hit, and an error when there is any.
fn check_runs(records: &[RunRecord]) -> Result<(), CliError> {
    let failures = eval::summary::failures(records);
    if failures.is_empty() {
        return Ok(());
    }
    let failed: usize = failures.iter().map(|f| f.runs.len()).sum();
    for f in &failures {
        eprintln!("drcc: {} run(s) failed: {}", f.runs.len(), f.error);
        eprintln!("      in {}", f.runs_text());
    }
    Err(CliError::RunsFailed {
        failed,
        total: records.len(),
    })
}

fn cmd_eval(a: &EvalArgs) -> Result<(), CliError> {
    let (opts, data) = prepare_eval(
        &a.common,
        [&a.runs, &a.scenes, &a.eps],
        a.shard.as_deref(),
        &a.run,
    )?;
    let rows = eval_rows(&opts, a.all_methods)?;
    // Read (and so checked) before the runs: a malformed table fails at once, not after them.
    let paper = paper_table(&data)?;
    let t0 = Instant::now();
    let (records, threads) = with_threads(a.run.threads, || {
        (
            eval::evaluate_set(&data, &opts, &rows),
            rayon::current_num_threads(),
        )
    })?;
    let records = records?;
    let wall = t0.elapsed().as_secs_f64();
    let prefix = if a.all_methods { "all-methods" } else { "eval" };
    let stem = shard_stem(prefix, opts.shard);
    let mut m = opts.meta(&data, wall);
    m["threads"] = serde_json::json!(threads);
    m["methods"] = serde_json::json!(rows.iter().map(EvalOptions::method).collect::<Vec<_>>());
    let header =
        eval::report::eval_header(&opts, &rows, a.all_methods, records.len(), threads, wall);
    let (md, mut paths) =
        eval::report::write_reports(&a.common.out, &stem, &records, m, &header, paper.as_ref())?;
    paths.extend(scenario_figures(&data, &rows[0], &a.common.out, &stem)?);
    announce(&md, &paths);
    check_runs(&records)
}

/// With a reactive crowd, one figure per scenario like `demo`'s: the first run (episode) of
/// the scenario at the first ε, with the first row's method, written to
/// `STEM-SCENARIO.svg` (`eval-circle-crossing-5-orca-invisible.svg`). None for a replay.
fn scenario_figures(
    data: &DataDir,
    opts: &EvalOptions,
    out: &Path,
    stem: &str,
) -> Result<Vec<PathBuf>, CliError> {
    let Some(&run) = opts.runs.first().filter(|_| opts.crowd.kind.reactive()) else {
        return Ok(Vec::new());
    };
    let mut settings: Vec<(
        crate::data::SceneName,
        Option<crate::crowd::scenario::Layout>,
        usize,
    )> = opts.scenes.iter().map(|&s| (s, None, 0)).collect();
    for &l in &opts.crowd.layouts {
        for &h in &opts.crowd.humans {
            settings.push((crate::data::SceneName::Hotel, Some(l), h));
        }
    }
    let mut paths = Vec::new();
    for (scene, layout, humans) in settings {
        let demo_opts = demo::DemoOptions {
            scene,
            run,
            epsilon: opts.epsilons[0],
            synthetic: false,
            forecaster: opts.predictor.clone(),
            model: opts.model,
            allocation: opts.allocation,
            interpolation: opts.interpolation,
            eth_time_scale: opts.eth_time_scale,
            samples: opts.samples,
            spread: (opts.spread_scale, opts.spread_scale_fresh),
            backend: opts.backend,
            method: opts.method.clone(),
            control: opts.control,
            crowd: eval::CrowdOptions {
                humans: vec![humans.max(1)],
                ..opts.crowd.clone()
            },
            layout,
        };
        let d = demo::run(Some(data), &demo_opts)?;
        let label = match layout {
            Some(l) => opts.crowd.layout_label(l, humans),
            None => opts.crowd.scene_label(scene),
        };
        let svg = demo_figure(
            &d,
            &format!("{}: {}", opts.method.label(), d.label),
            vec![0, 24, 48, 72],
        )?;
        let path = out.join(format!("{stem}-{}.svg", label.replace('/', "-")));
        write_file(&path, svg.as_bytes())?;
        paths.push(path);
    }
    Ok(paths)
}

/// `PREFIX`, or `PREFIX-shard-I-of-N` for a shard.
fn shard_stem(prefix: &str, shard: Option<(usize, usize)>) -> String {
    match shard {
        Some((i, n)) => format!("{prefix}-shard-{i}-of-{n}"),
        None => prefix.to_string(),
    }
}

fn cmd_merge(files: &[PathBuf], out: &Path) -> Result<(), CliError> {
    prepare_dir(out)?;
    let records = eval::merge(files)?;
    let header = format!("## DRCC-MPC evaluation (merged from {} files)", files.len());
    let paper = match DataDir::locate(None) {
        Some(d) => paper_table(&d)?,
        None => None,
    };
    let (md, paths) = eval::report::write_reports(
        out,
        "merged",
        &records,
        serde_json::json!({"merged_from": files}),
        &header,
        paper.as_ref(),
    )?;
    announce(&md, &paths);
    check_runs(&records)
}

fn cmd_demo(a: &DemoArgs) -> Result<(), CliError> {
    let c = &a.common;
    let (scenes, layouts) = super::parse_scenarios(&a.scene)?;
    let scene = scenes
        .first()
        .copied()
        .unwrap_or(crate::data::SceneName::Hotel);
    let method = super::parse_method(&c.method)?;
    let backend = super::parse_backend(&c.backend)?;
    let forecaster = super::parse_forecaster(&c.forecaster)?;
    let crowd = crowd_options(c, layouts.clone(), &forecaster)?;
    let opts = demo::DemoOptions {
        crowd,
        layout: layouts.first().copied(),
        scene,
        run: a.run,
        epsilon: epsilon(a.eps)?,
        synthetic: a.synthetic,
        forecaster,
        model: super::parse_model(&c.model)?,
        allocation: super::parse_allocation(&c.allocation)?,
        interpolation: super::parse_interpolation(&c.interp)?,
        eth_time_scale: super::parse_eth_clock(&c.eth_clock)?,
        samples: samples(c.samples)?,
        spread: super::parse_spread_scale("spread-scale", &c.spread_scale)?,
        control: control_options(c, &method, backend)?,
        backend,
        method,
    };
    let dt = f64::from(
        controller_config(opts.model, opts.allocation, opts.epsilon, &opts.control)
            .plant
            .dt(),
    );
    let moments_at = super::parse_times(&a.at, sim::RUN_DURATION, dt)?;
    // A folder named with --data or DRCC_DATA must hold the data; only the absence of any data
    // folder falls back to the synthetic crowd.
    let named = c.data.is_some() || std::env::var_os("DRCC_DATA").is_some();
    let data = match (named, a.synthetic) {
        (true, false) => Some(locate(c.data.as_deref())?),
        _ => DataDir::locate(None),
    };
    prepare_dir(&c.out)?;
    let d = demo::run(data.as_ref(), &opts)?;
    if !d.real {
        eprintln!("demo: using the synthetic crowd (no data folder found, or --synthetic)");
    }
    println!("{}", demo::summary(&d, &opts.method));
    let csv_path = c.out.join("demo.csv");
    write_file(&csv_path, demo::trace_csv(&d).as_bytes())?;
    println!("  per-step trace: {}", csv_path.display());
    let svg = demo_figure(
        &d,
        &format!("{}: {}", opts.method.label(), d.label),
        moments_at,
    )?;
    let path = c.out.join("demo.svg");
    write_file(&path, svg.as_bytes())?;
    println!("  figure: {}", path.display());
    Ok(())
}

/// The demo figure: the run's path, the pedestrians' tracks, and the forecasts and their
/// ellipses at the control steps `moments_at`.
fn demo_figure(d: &demo::Demo, title: &str, moments_at: Vec<usize>) -> Result<String, CliError> {
    let trace = d
        .outcome
        .trace
        .as_ref()
        .ok_or(CliError::Usage("the run has no trace".into()))?;
    let dt = f64::from(d.config.plant.dt());
    let length = (trace.robot.len().max(1) - 1) as f64 * dt;
    let tracks = d
        .crowd
        .sampled_tracks(0.0, length.max(sim::RUN_DURATION), dt);
    Ok(plot::demo_svg(&plot::DemoFigure {
        title: title.to_string(),
        trace,
        tracks: &tracks,
        start: d.start,
        goal: d.goal,
        collision_radius: f64::from(d.config.risk.collision_radius),
        moments_at,
        forecast_radius: 4.0,
        collisions: &d.outcome.collision_events,
    })?)
}

fn cmd_sweep(a: &SweepArgs) -> Result<(), CliError> {
    let (opts, data) = prepare_eval(
        &a.common,
        [&a.runs, &a.scenes, &a.eps],
        a.shard.as_deref(),
        &a.run,
    )?;
    let paper = paper_table(&data)?;
    let t0 = Instant::now();
    let records = with_threads(a.run.threads, || eval::evaluate(&data, &opts))??;
    let wall = t0.elapsed().as_secs_f64();
    let stem = shard_stem("sweep", opts.shard);
    let summaries = eval::summarize(&records);
    let lines = eval::report::sweep_lines(&summaries, &opts.scenes);
    let r_c = controller_config(opts.model, opts.allocation, opts.epsilons[0], &opts.control)
        .risk
        .collision_radius;
    let svg = plot::sweep_svg(
        &format!("ε sensitivity: {}", opts.method()),
        &lines,
        f64::from(r_c),
    )?;
    let path = a.common.out.join(format!("{stem}.svg"));
    write_file(&path, svg.as_bytes())?;
    let header = format!("## ε sweep ({:.1} s wall)", wall);
    let (md, mut paths) = eval::report::write_reports(
        &a.common.out,
        &stem,
        &records,
        opts.meta(&data, wall),
        &header,
        paper.as_ref(),
    )?;
    paths.insert(0, path);
    announce(&md, &paths);
    check_runs(&records)
}

/// One number of `drcc risk`'s JSON, as the `f32` the core computed with and prints shortest
/// (`0.05`, not `0.05000000074505806`).
fn f32_json(x: f32) -> serde_json::Value {
    x.to_string()
        .parse::<f64>()
        .ok()
        .and_then(serde_json::Number::from_f64)
        .map_or(serde_json::Value::Null, serde_json::Value::Number)
}

fn cmd_risk(a: &RiskArgs) -> Result<(), CliError> {
    let mean = super::parse_floats("mean", &a.mean, 2)?;
    let cov = super::parse_floats("cov", &a.cov, 3)?;
    let robot = super::parse_floats("robot", &a.robot, 2)?;
    let model = super::parse_model(&a.model)?;
    let eps = epsilon(a.eps)?;
    if !(a.radius > 0.0 && a.radius.is_finite()) {
        return Err(ValueError {
            flag: "radius",
            value: a.radius.to_string(),
            expected: "a positive radius (m)".into(),
        }
        .into());
    }
    let m = Moments {
        mean: Vec2::new(mean[0], mean[1]),
        cov: Sym2::new(cov[0], cov[1], cov[2]),
    };
    // The core names its own fields (`forecast.cov of pedestrian 0 at step 0`): say the flag.
    let m = drcc_core::moments::check_moments(&m, 0, 0).map_err(|e| {
        let (flag, value, expected) = match e {
            drcc_core::InputError::NotPositiveSemidefinite { .. } => (
                "cov",
                &a.cov,
                "a positive semi-definite covariance xx,xy,yy (xx ≥ 0, yy ≥ 0, xy² ≤ xx·yy)",
            ),
            drcc_core::InputError::OutOfRange { field } if field.ends_with("cov") => {
                ("cov", &a.cov, "a covariance with entries of at most 1e6")
            }
            _ => ("mean", &a.mean, "a mean x,y of at most 1e6 m"),
        };
        ValueError {
            flag,
            value: value.clone(),
            expected: expected.into(),
        }
    })?;
    let (eps32, radius32) = (eps as f32, a.radius as f32);
    let r = drcc_core::risk::evaluate(model, Vec2::new(robot[0], robot[1]), &m, radius32, eps32);
    let out = serde_json::json!({
        "model": model_name(model),
        "epsilon": eps,
        "radius": a.radius,
        "clearance": f32_json(r.clearance),
        "dr_cvar": f32_json(r.value),
        "bound": f32_json(r.bound.min(1.0)),
        "feasible": r.value <= 0.0,
    });
    println!("{}", serde_json::to_string_pretty(&out)?);
    Ok(())
}

fn cmd_fit(a: &FitArgs) -> Result<(), CliError> {
    let data = locate(a.data.as_deref())?;
    let scene = super::parse_scene("scene", &a.scene)?;
    match a.kind.as_str() {
        "learned" => {}
        "neural" => return super::neural::cmd_fit_neural(a, &data, scene),
        k => {
            return Err(ValueError {
                flag: "kind",
                value: k.to_string(),
                expected: "learned or neural".into(),
            }
            .into());
        }
    }
    let config = a.learned.config()?;
    prepare_dir(&a.out)?;
    let out = a.out.join(format!("forecaster-{}.dfm", scene.as_str()));
    let seqs = scene.train_sequences();
    let pb = progress_bar(true, seqs.len() as u64, "training files");
    let t0 = Instant::now();
    let model = forecasters::fit_learned(&data, scene, config, a.learned.seed, |_| pb.inc(1))?;
    pb.finish_and_clear();
    // Build the search trees once, so that a model that cannot be used is not written.
    let f = learned::Learned::new(model, "learned")?;
    f.model().save(&out)?;
    eprintln!(
        "fitted in {:.2} s: {}\nwrote {}",
        t0.elapsed().as_secs_f64(),
        learned::describe(f.model(), None),
        out.display()
    );
    Ok(())
}

fn cmd_forecast_eval(a: &ForecastEvalArgs) -> Result<(), CliError> {
    let data = locate(a.data.as_deref())?;
    let opts = ForecastEvalOptions {
        scenes: super::parse_scenes(&a.scenes)?,
        best_of: match a.best_of {
            1..=MAX_SAMPLES => a.best_of,
            n => {
                return Err(ValueError {
                    flag: "best-of",
                    value: n.to_string(),
                    expected: format!("a sample count from 1 to {MAX_SAMPLES}"),
                }
                .into());
            }
        },
        samples: samples(a.samples)?,
        config: a.learned.config()?,
        seed: a.learned.seed,
        split: super::parse_split(&a.split)?,
        progress: !a.quiet,
        neural: match a.neural.as_deref() {
            Some("none") => None,
            Some(p) => Some(p.to_string()),
            None => Some(crate::neural::default_models()),
        },
        neural_spread: super::parse_spread_scale("neural-spread", &a.neural_spread)?,
    };
    prepare_dir(&a.out)?;
    let t0 = Instant::now();
    let results = with_threads(a.threads, || forecast_eval::run(&data, &opts))??;
    let machine = format!(
        "{} logical CPUs",
        std::thread::available_parallelism().map_or(0, |n| n.get())
    );
    let md = forecast_eval::report::markdown(&results, &opts, &machine);
    let svg = plot::calibration_svg(
        "Forecast calibration, ETH/UCY leave-one-scene-out (mean over the scenes)",
        opts.samples,
        &forecast_eval::report::coverage_lines(&results),
    )?;
    let spread_svg = plot::spread_score_svg(
        "Forecast spread by the energy score, ETH/UCY leave-one-scene-out (lowest: the spread it asks for)",
        &forecast_eval::report::spread_panels(&results),
    )?;
    let json = serde_json::to_string_pretty(&serde_json::json!({
        "tool": concat!("drcc ", env!("CARGO_PKG_VERSION")),
        "split": a.split,
        "config": learned::describe_config(&opts.config),
        "neural_spread": [opts.neural_spread.0, opts.neural_spread.1],
        "wall_s": t0.elapsed().as_secs_f64(),
        "scenes": results,
    }))?;
    let write = |name: &str, bytes: &[u8]| -> Result<PathBuf, CliError> {
        let p = a.out.join(name);
        write_file(&p, bytes)?;
        Ok(p)
    };
    let paths = [
        write("forecast.md", md.as_bytes())?,
        write("forecast.json", json.as_bytes())?,
        write("calibration.svg", svg.as_bytes())?,
        write("spread.svg", spread_svg.as_bytes())?,
    ];
    announce(&md, &paths);
    eprintln!("wall {:.1} s", t0.elapsed().as_secs_f64());
    Ok(())
}

fn cmd_export(a: &ExportArgs) -> Result<(), CliError> {
    let data = locate(a.data.as_deref())?;
    let scene = super::parse_scene("scene", &a.scene)?;
    let choice = super::parse_forecaster(&a.forecaster)?;
    if matches!(choice, PredictorChoice::File(_)) {
        return Err(CliError::Usage(
            "--forecaster file:… cannot be exported (it is the output format)".into(),
        ));
    }
    let bad = |flag, value: String, expected: &str| -> CliError {
        ValueError {
            flag,
            value,
            expected: expected.into(),
        }
        .into()
    };
    let samples = samples(a.samples)?;
    if !(1..=100).contains(&a.steps) {
        return Err(bad(
            "steps",
            a.steps.to_string(),
            "a step count from 1 to 100",
        ));
    }
    if !(0..=10_000).contains(&a.rows) {
        return Err(bad(
            "rows",
            a.rows.to_string(),
            "a row count from 0 to 10000",
        ));
    }
    let spec = ForecastSpec {
        samples,
        steps: a.steps,
        dt: 0.4,
    };
    prepare_dir(&a.out)?;
    let out = a.out.join(format!("forecasts-{}.csv", scene.as_str()));
    let sc = scene::load_scene(&data, scene, None, Clock::default(), Interpolation::Linear)?;
    let pr = forecasters::build_predictor(&data, &choice, &sc, &spec)?;
    let csv = forecasters::export_forecasts(&sc, pr.as_ref(), &spec, a.rows)?;
    write_file(&out, csv.as_bytes())?;
    eprintln!(
        "wrote {} ({} forecast positions, rows {}..={} of {}); use it with `drcc eval --scenes {} --forecaster file:{}`",
        out.display(),
        csv.lines().count().saturating_sub(1),
        sc.crowd.start,
        sc.crowd.start + a.rows,
        scene.as_str(),
        scene.as_str(),
        out.display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::f32_json;

    #[test]
    fn f32_numbers_print_as_their_shortest_decimal() {
        assert_eq!(f32_json(0.05).to_string(), "0.05");
        assert_eq!(f32_json(0.4).to_string(), "0.4");
        assert_eq!(f32_json(-1.25).to_string(), "-1.25");
        assert!(f32_json(f32::NAN).is_null());
    }
}
