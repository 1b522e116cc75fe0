//! The `drcc` command-line tool: `eval`, `merge`, `demo`, `sweep`, `risk`, `fit-forecaster`,
//! `forecast-eval`.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use clap::{Args, Parser, Subcommand};
use drcc_core::{Moments, Sym2, Vec2};
use drcc_host::cli::{self, CliError};
use drcc_host::data::{DataDir, SceneName};
use drcc_host::eval::{self, EvalOptions};
use drcc_host::forecasters::{self, PredictorChoice};
use drcc_host::output::{progress_bar, write_file};
use drcc_host::planners::drcc::{controller_config, model_name};
use drcc_host::predict::ForecastSpec;
use drcc_host::replay::{Clock, Interpolation};
use drcc_host::{demo, forecast_eval, learned, plot, scene, sim};

#[derive(Parser)]
#[command(
    name = "drcc",
    version,
    about = "DRCC-MPC: distributionally robust chance-constrained MPC among pedestrians"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// The paper's evaluation (Table I): ETH and Hotel, 300 runs, ε ∈ {0.05, 0.1, 0.15}.
    Eval(EvalArgs),
    /// Combines shard JSON files into one table.
    Merge {
        /// Shard files written by `eval --shard`.
        #[arg(required = true)]
        files: Vec<PathBuf>,
        /// Output folder.
        #[arg(long, default_value = "out")]
        out: PathBuf,
    },
    /// One run with a picture: Hotel run 1 on real data, else a synthetic crowd.
    Demo(DemoArgs),
    /// ε sensitivity sweep (like the paper's Fig. 4): min distance and positional cost vs ε.
    Sweep(EvalArgs),
    /// Evaluates the DR-CVaR constraint for one robot position and one pedestrian's moments.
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
}

#[derive(Args, Clone)]
struct ExportArgs {
    /// Data folder (default as for `eval`).
    #[arg(long)]
    data: Option<PathBuf>,
    /// Scene.
    #[arg(long, default_value = "hotel")]
    scene: String,
    /// Forecaster: cv | learned | learned:MODEL | oracle.
    #[arg(long, default_value = "learned")]
    forecaster: String,
    /// Samples per pedestrian and row.
    #[arg(long, default_value_t = 30)]
    samples: usize,
    /// Steps of 0.4 s per forecast.
    #[arg(long, default_value_t = 10)]
    steps: usize,
    /// Rows after the start index (25 = the 10 s of a run).
    #[arg(long, default_value_t = 25)]
    rows: i64,
    /// Output file (default out/forecasts-SCENE.csv).
    #[arg(long)]
    out: Option<PathBuf>,
}

#[derive(Args, Clone)]
struct LearnedArgs {
    /// Neighbours per query.
    #[arg(long, default_value_t = drcc_host::learned::Config::default().k)]
    k: usize,
    /// Feature weight exponent γ (weight of the j-th past position = j^−γ).
    #[arg(long, default_value_t = drcc_host::learned::Config::default().gamma)]
    gamma: f32,
    /// Sample jitter (m per forecast step).
    #[arg(long, default_value_t = drcc_host::learned::Config::default().jitter)]
    jitter: f32,
    /// Weight of the current speed as a feature (per m/s).
    #[arg(long, default_value_t = drcc_host::learned::Config::default().speed_weight)]
    speed_weight: f32,
    /// Seed of the window order (ties between equally near neighbours).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Kernel bandwidth, as a multiple of the median neighbour distance.
    #[arg(long, default_value_t = drcc_host::learned::Config::default().bandwidth)]
    bandwidth: f32,
    /// Do not scale retrieved futures by the speed ratio.
    #[arg(long)]
    no_speed_correct: bool,
    /// Compare histories by absolute positions instead of their shape.
    #[arg(long)]
    no_normalize: bool,
    /// Do not add mirrored training windows.
    #[arg(long)]
    no_mirror: bool,
    /// Share ρ of the samples drawn from the constant-velocity component (0 = retrieval only).
    #[arg(long, default_value_t = drcc_host::learned::Config::default().cv_weight)]
    cv_weight: f32,
    /// Weight of the nearest neighbour's features (eq. F5; 0 = neighbours ignored).
    #[arg(long, default_value_t = drcc_host::learned::Config::default().social_weight)]
    social_weight: f32,
}

impl LearnedArgs {
    fn config(&self) -> Result<drcc_host::learned::Config, CliError> {
        let c = drcc_host::learned::Config {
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

#[derive(Args, Clone)]
struct FitArgs {
    /// Data folder (default as for `eval`).
    #[arg(long)]
    data: Option<PathBuf>,
    /// Held-out scene: the model is fitted on the other scenes' train parts.
    #[arg(long, default_value = "eth")]
    scene: String,
    /// Model file to write.
    #[arg(long)]
    out: Option<PathBuf>,
    #[command(flatten)]
    learned: LearnedArgs,
}

#[derive(Args, Clone)]
struct ForecastEvalArgs {
    /// Data folder (default as for `eval`).
    #[arg(long)]
    data: Option<PathBuf>,
    /// Scenes (default: eth,hotel,univ,zara1,zara2).
    #[arg(long)]
    scenes: Option<String>,
    /// test (the benchmark) | val (the training sequences' validation parts).
    #[arg(long, default_value = "test")]
    split: String,
    /// Samples for best-of-N.
    #[arg(long, default_value_t = 20)]
    best_of: usize,
    /// Samples for calibration and timing (the controller's M).
    #[arg(long, default_value_t = 30)]
    samples: usize,
    #[command(flatten)]
    learned: LearnedArgs,
    /// Worker threads for the accuracy part (timing is always one thread).
    #[arg(long)]
    threads: Option<usize>,
    /// Output folder.
    #[arg(long, default_value = "out/forecast")]
    out: PathBuf,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

#[derive(Args, Clone)]
struct Common {
    /// Data folder (holding eth-ucy/ and drcc-protocol/). Default: env DRCC_DATA, else
    /// ../shared/data, else the workspace's ../shared/data.
    #[arg(long)]
    data: Option<PathBuf>,
    /// Risk model: paper | tight | exact | reference.
    #[arg(long, default_value = "paper")]
    model: String,
    /// Risk allocation: per-step | joint.
    #[arg(long, default_value = "per-step")]
    allocation: String,
    /// Forecaster: cv | learned | learned:MODEL | oracle | file:PATH (`{scene}` in MODEL and
    /// PATH is replaced by the scene name). `learned` fits the learned forecaster on the
    /// scene's leave-one-out train split at start-up (about a second).
    #[arg(long, alias = "predictor", default_value = "cv")]
    forecaster: String,
    /// Pedestrians between 0.4 s rows: linear | zoh.
    #[arg(long, default_value = "linear")]
    interp: String,
    /// ETH clock: paper (0.4 s per row, time-compressed) | physical (0.667 s per row), or a
    /// time-scale factor.
    #[arg(long, default_value = "paper")]
    eth_clock: String,
    /// Forecast samples M.
    #[arg(long, default_value_t = 30)]
    samples: usize,
    /// Scale every forecast's spread about its mean (covariance × S²): `S`, or `S,F` for
    /// factor F on first sightings (one observed position) and S on the rest. For the paper's
    /// bound, spread × S at ε is the same as ε/S² (docs/forecasters.md).
    #[arg(long, default_value = "1")]
    spread_scale: String,
    /// Output folder.
    #[arg(long, default_value = "out")]
    out: PathBuf,
    /// Candidate evaluation: cpu | gpu (wgpu; an error, not a crash, without an adapter).
    #[arg(long, default_value = "cpu")]
    backend: String,
    /// Controller: drcc | exhaustive | exhaustive-free | bic | bic-lqstep | bic-reference | entropic |
    /// entropic-free (the baselines ignore --model, --allocation and --eps).
    #[arg(long, default_value = "drcc")]
    method: String,
}

#[derive(Args, Clone)]
struct EvalArgs {
    #[command(flatten)]
    common: Common,
    /// Runs: A..B (inclusive), N (= 1..N) or a list 3,7,9.
    #[arg(long)]
    runs: Option<String>,
    /// Scenes (eth, hotel, univ, zara1, zara2).
    #[arg(long)]
    scenes: Option<String>,
    /// Risk levels.
    #[arg(long)]
    eps: Option<String>,
    /// Only the runs with index ≡ I (mod N); writes eval-shard-I-of-N.{json,csv,md}.
    #[arg(long)]
    shard: Option<String>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Start index on the 0.4 s grid for every scene (default: the paper's, ETH 905 / Hotel 401).
    #[arg(long)]
    start_index: Option<i64>,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
    /// The full comparison (the paper's Table I): DRCC-MPC paper and tight models and the
    /// Gaussian constraint at every ε, mean-only, exhaustive search, BIC, entropic-risk search;
    /// writes all-methods.{md,csv,json} (ignores --method, --model, --allocation).
    #[arg(long)]
    all_methods: bool,
}

#[derive(Args, Clone)]
struct DemoArgs {
    #[command(flatten)]
    common: Common,
    /// Scene for the real-data demo.
    #[arg(long, default_value = "hotel")]
    scene: String,
    /// Run index (row of start_positions.csv).
    #[arg(long, default_value_t = 1)]
    run: usize,
    /// Risk level.
    #[arg(long, default_value_t = 0.05)]
    eps: f64,
    /// Use the synthetic crowd even when data is available.
    #[arg(long)]
    synthetic: bool,
    /// Times (s) at which forecasts and ellipses are drawn.
    #[arg(long, default_value = "0,2.4,4.8,7.2")]
    at: String,
}

#[derive(Args, Clone)]
struct RiskArgs {
    /// Pedestrian mean `x,y`.
    #[arg(long, allow_hyphen_values = true)]
    mean: String,
    /// Covariance `xx,xy,yy`.
    #[arg(long, allow_hyphen_values = true)]
    cov: String,
    /// Robot position `x,y`.
    #[arg(long, allow_hyphen_values = true)]
    robot: String,
    /// Risk level ε.
    #[arg(long, default_value_t = 0.05)]
    eps: f32,
    /// paper | tight | exact | reference.
    #[arg(long, default_value = "paper")]
    model: String,
    /// Collision radius (m).
    #[arg(long, default_value_t = 0.4)]
    radius: f32,
}

fn data_dir(c: &Common) -> Result<DataDir, CliError> {
    locate(c.data.as_deref())
}

fn locate(data: Option<&Path>) -> Result<DataDir, CliError> {
    DataDir::locate(data).ok_or(CliError::NoData)
}

fn eval_options(a: &EvalArgs, defaults: EvalOptions) -> Result<EvalOptions, CliError> {
    let c = &a.common;
    let spread = cli::parse_spread_scale(&c.spread_scale)?;
    Ok(EvalOptions {
        runs: match &a.runs {
            Some(r) => cli::parse_runs(r)?,
            None => defaults.runs,
        },
        scenes: match &a.scenes {
            Some(s) => cli::parse_scenes(s)?,
            None => defaults.scenes,
        },
        epsilons: match &a.eps {
            Some(e) => cli::parse_eps_list(e)?,
            None => defaults.epsilons,
        },
        predictor: cli::parse_forecaster(&c.forecaster)?,
        model: cli::parse_model(&c.model)?,
        allocation: cli::parse_allocation(&c.allocation)?,
        interpolation: cli::parse_interpolation(&c.interp)?,
        eth_time_scale: cli::parse_eth_clock(&c.eth_clock)?,
        samples: c.samples,
        shard: a.shard.as_deref().map(cli::parse_shard).transpose()?,
        progress: !a.quiet,
        start_index: a.start_index,
        spread_scale: spread.0,
        spread_scale_fresh: spread.1,
        backend: cli::parse_backend(&c.backend)?,
        method: cli::parse_method(&c.method)?,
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

fn cmd_eval(a: &EvalArgs) -> Result<(), CliError> {
    if a.common.samples < 2 {
        return Err(CliError::Usage("--samples must be at least 2".into()));
    }
    let opts = eval_options(a, EvalOptions::default())?;
    let rows = if a.all_methods {
        eval::all_methods(&opts)
    } else {
        vec![opts.clone()]
    };
    let data = data_dir(&a.common)?;
    let t0 = Instant::now();
    let (records, threads) = with_threads(a.threads, || {
        (
            eval::evaluate_set(&data, &opts, &rows),
            rayon::current_num_threads(),
        )
    })?;
    let records = records?;
    let wall = t0.elapsed().as_secs_f64();
    let prefix = if a.all_methods { "all-methods" } else { "eval" };
    let stem = match opts.shard {
        Some((i, n)) => format!("{prefix}-shard-{i}-of-{n}"),
        None => prefix.to_string(),
    };
    let mut m = opts.meta(&data, wall);
    m["threads"] = serde_json::json!(threads);
    m["methods"] = serde_json::json!(rows.iter().map(EvalOptions::method).collect::<Vec<_>>());
    let header =
        eval::report::eval_header(&opts, &rows, a.all_methods, records.len(), threads, wall);
    let (md, paths) = eval::report::write_reports(&a.common.out, &stem, &records, m, &header)?;
    announce(&md, &paths);
    Ok(())
}

fn cmd_merge(files: &[PathBuf], out: &Path) -> Result<(), CliError> {
    let records = eval::merge(files)?;
    let header = format!("## DRCC-MPC evaluation (merged from {} files)", files.len());
    let (md, paths) = eval::report::write_reports(
        out,
        "merged",
        &records,
        serde_json::json!({"merged_from": files}),
        &header,
    )?;
    announce(&md, &paths);
    Ok(())
}

fn cmd_demo(a: &DemoArgs) -> Result<(), CliError> {
    let c = &a.common;
    if !(a.eps > 0.0 && a.eps < 1.0) {
        return Err(CliError::Usage("--eps must be in (0, 1)".into()));
    }
    let scene = cli::parse_scene("scene", &a.scene)?;
    let opts = demo::DemoOptions {
        scene,
        run: a.run,
        epsilon: a.eps,
        synthetic: a.synthetic,
        forecaster: cli::parse_forecaster(&c.forecaster)?,
        model: cli::parse_model(&c.model)?,
        allocation: cli::parse_allocation(&c.allocation)?,
        interpolation: cli::parse_interpolation(&c.interp)?,
        eth_time_scale: cli::parse_eth_clock(&c.eth_clock)?,
        samples: c.samples,
        spread: cli::parse_spread_scale(&c.spread_scale)?,
        backend: cli::parse_backend(&c.backend)?,
        method: cli::parse_method(&c.method)?,
    };
    let dt = f64::from(
        controller_config(opts.model, opts.allocation, opts.epsilon)
            .plant
            .dt,
    );
    let moments_at = cli::parse_times(&a.at, sim::RUN_DURATION, dt)?;
    let data = DataDir::locate(c.data.as_deref());
    if a.synthetic || !demo::data_available(data.as_ref()) {
        eprintln!("demo: using the synthetic crowd (no data folder found, or --synthetic)");
    }
    let d = demo::run(data.as_ref(), &opts)?;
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
    let dt = f64::from(d.config.plant.dt);
    let tracks = d.crowd.sampled_tracks(0.0, sim::RUN_DURATION, dt);
    Ok(plot::demo_svg(&plot::DemoFigure {
        title: title.to_string(),
        trace,
        tracks: &tracks,
        start: d.start,
        goal: d.goal,
        collision_radius: f64::from(d.config.risk.collision_radius),
        moments_at,
        forecast_radius: 4.0,
    })?)
}

fn cmd_sweep(a: &EvalArgs) -> Result<(), CliError> {
    let defaults = EvalOptions {
        runs: (1..=50).collect(),
        scenes: vec![SceneName::Hotel],
        epsilons: vec![0.01, 0.05, 0.1, 0.15, 0.2, 0.3],
        ..EvalOptions::default()
    };
    let opts = eval_options(a, defaults)?;
    let data = data_dir(&a.common)?;
    let t0 = Instant::now();
    let records = with_threads(a.threads, || eval::evaluate(&data, &opts))??;
    let wall = t0.elapsed().as_secs_f64();
    let summaries = eval::summarize(&records);
    let lines = eval::report::sweep_lines(&summaries, &opts.scenes);
    let svg = plot::sweep_svg(&format!("ε sensitivity: {}", opts.method()), &lines)?;
    let path = a.common.out.join("sweep.svg");
    write_file(&path, svg.as_bytes())?;
    let header = format!("## ε sweep ({:.1} s wall)", wall);
    let (md, paths) = eval::report::write_reports(
        &a.common.out,
        "sweep",
        &records,
        opts.meta(&data, wall),
        &header,
    )?;
    println!("{md}");
    eprintln!("wrote {}", path.display());
    for p in paths {
        eprintln!("wrote {}", p.display());
    }
    Ok(())
}

fn cmd_risk(a: &RiskArgs) -> Result<(), CliError> {
    let mean = cli::parse_floats("mean", &a.mean, 2)?;
    let cov = cli::parse_floats("cov", &a.cov, 3)?;
    let robot = cli::parse_floats("robot", &a.robot, 2)?;
    let model = cli::parse_model(&a.model)?;
    if !(a.eps > 0.0 && a.eps < 1.0) {
        return Err(CliError::Usage("--eps must be in (0, 1)".into()));
    }
    if !(a.radius > 0.0 && a.radius.is_finite()) {
        return Err(CliError::Usage("--radius must be positive".into()));
    }
    let m = Moments {
        mean: Vec2::new(mean[0], mean[1]),
        cov: Sym2::new(cov[0], cov[1], cov[2]),
    };
    let m =
        drcc_core::moments::check_moments(&m, 0, 0).map_err(|e| CliError::Usage(e.to_string()))?;
    let r = drcc_core::risk::evaluate(model, Vec2::new(robot[0], robot[1]), &m, a.radius, a.eps);
    let out = serde_json::json!({
        "model": model_name(model),
        "epsilon": a.eps,
        "radius": a.radius,
        "clearance": r.clearance,
        "dr_cvar": r.value,
        "bound": r.bound,
        "feasible": r.value <= 0.0,
    });
    println!("{}", serde_json::to_string_pretty(&out)?);
    Ok(())
}

fn cmd_fit(a: &FitArgs) -> Result<(), CliError> {
    let data = locate(a.data.as_deref())?;
    let scene = cli::parse_scene("scene", &a.scene)?;
    let config = a.learned.config()?;
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("out/forecaster-{}.dfm", scene.as_str())));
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
    use drcc_host::forecast_eval::ForecastEvalOptions;
    let data = locate(a.data.as_deref())?;
    let opts = ForecastEvalOptions {
        scenes: match &a.scenes {
            Some(s) => cli::parse_scenes(s)?,
            None => forecast_eval::SCENES.to_vec(),
        },
        best_of: match a.best_of {
            1..=1000 => a.best_of,
            n => return Err(CliError::Usage(format!("--best-of {n} outside 1..=1000"))),
        },
        samples: match a.samples {
            2..=1000 => a.samples,
            n => return Err(CliError::Usage(format!("--samples {n} outside 2..=1000"))),
        },
        config: a.learned.config()?,
        seed: a.learned.seed,
        split: cli::parse_split(&a.split)?,
        progress: !a.quiet,
    };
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
    let scene = cli::parse_scene("scene", &a.scene)?;
    let choice = cli::parse_forecaster(&a.forecaster)?;
    if matches!(choice, PredictorChoice::File(_)) {
        return Err(CliError::Usage(
            "--forecaster file:… cannot be exported (it is the output format)".into(),
        ));
    }
    if !(2..=1000).contains(&a.samples)
        || !(1..=100).contains(&a.steps)
        || !(0..=10_000).contains(&a.rows)
    {
        return Err(CliError::Usage(
            "--samples 2..=1000, --steps 1..=100, --rows 0..=10000".into(),
        ));
    }
    let spec = ForecastSpec {
        samples: a.samples,
        steps: a.steps,
        dt: 0.4,
    };
    let sc = scene::load_scene(&data, scene, None, Clock::default(), Interpolation::Linear)?;
    let pr = forecasters::build_predictor(&data, &choice, &sc, &spec)?;
    let csv = forecasters::export_forecasts(&sc, pr.as_ref(), &spec, a.rows)?;
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("out/forecasts-{}.csv", scene.as_str())));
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

fn main() -> ExitCode {
    let cli = Cli::parse();
    let r = match &cli.command {
        Command::Eval(a) => cmd_eval(a),
        Command::Merge { files, out } => cmd_merge(files, out),
        Command::Demo(a) => cmd_demo(a),
        Command::Sweep(a) => cmd_sweep(a),
        Command::Risk(a) => cmd_risk(a),
        Command::FitForecaster(a) => cmd_fit(a),
        Command::ForecastEval(a) => cmd_forecast_eval(a),
        Command::ExportForecasts(a) => cmd_export(a),
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("drcc: error: {e}");
            ExitCode::FAILURE
        }
    }
}
