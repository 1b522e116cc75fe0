//! `drcc train-crowdnav`: trains CrowdNav's SARL ([`crate::planners::sarl::train`]) or tests a
//! model, and writes the model, its report, its log and its training curves.

use std::time::Instant;

use super::CliError;
use super::args::TrainCrowdnavArgs;
use crate::output::{prepare_dir, progress_bar, write_file};

/// Runs `drcc train-crowdnav` ([module docs](self)).
pub fn cmd_train_crowdnav(a: &TrainCrowdnavArgs) -> Result<(), CliError> {
    use crate::planners::sarl::{self, env::EnvConfig, train};
    let env = EnvConfig::default();
    let config = train::TrainConfig {
        il_episodes: a.il_episodes,
        il_epochs: a.il_epochs,
        rl_episodes: a.rl_episodes,
        evaluation_interval: a.evaluation_interval,
        test_size: a.test_episodes,
        ..train::TrainConfig::default()
    };
    prepare_dir(&a.out)?;
    let t0 = Instant::now();
    let (model, log, il_memory) = match &a.test_only {
        Some(path) => (sarl::SarlModel::load(path)?, Vec::new(), None),
        None => {
            let pb = progress_bar(!a.quiet, 1, "{msg}");
            let trained = train::train(
                &config,
                &env,
                a.seed,
                |phase, done, total| {
                    pb.set_length(total as u64);
                    pb.set_position(done as u64);
                    pb.set_message(phase.to_string());
                    if !a.quiet && (done == total || done % 250 == 0) {
                        let line = format!(
                            "{phase}: {done}/{total} ({:.0} s)",
                            t0.elapsed().as_secs_f64()
                        );
                        if pb.is_hidden() {
                            eprintln!("{line}");
                        } else {
                            pb.println(line);
                        }
                    }
                },
                |m, log| {
                    // CrowdNav's checkpoints: il_model.pth, then rl_model.pth every 1000 episodes;
                    // with them the log and the curves so far, so that a stopped run keeps both.
                    let name = if m.rl_episodes == 0 {
                        "sarl-il.bin"
                    } else {
                        "sarl-checkpoint.bin"
                    };
                    let log_json = serde_json::to_vec(log).unwrap_or_default();
                    let written = write_file(&a.out.join(name), &m.to_bytes()).and_then(|()| {
                        write_file(&a.out.join("sarl-checkpoint-log.json"), &log_json)
                    });
                    if let Err(e) = written {
                        eprintln!("warning: checkpoint not written: {e}");
                    }
                    match sarl_training_figure(log) {
                        Ok(svg) => {
                            if let Err(e) =
                                write_file(&a.out.join("sarl-checkpoint.svg"), svg.as_bytes())
                            {
                                eprintln!("warning: checkpoint figure not written: {e}");
                            }
                        }
                        Err(e) => eprintln!("warning: checkpoint figure not drawn: {e}"),
                    }
                },
            )?;
            pb.finish_and_clear();
            let path = a.out.join("sarl.bin");
            write_file(&path, &trained.file.to_bytes())?;
            eprintln!(
                "trained in {:.0} s ({} imitation pairs); wrote {}",
                t0.elapsed().as_secs_f64(),
                trained.il_memory,
                path.display()
            );
            (
                sarl::SarlModel::new(trained.file, path.display().to_string()),
                trained.log,
                Some(trained.il_memory),
            )
        }
    };
    let t1 = Instant::now();
    let test = train::evaluate(&model, &env, (0..config.test_size).map(train::test_seed))?;
    let test_s = t1.elapsed().as_secs_f64();
    let md = sarl::train::report_markdown(&model, &test, test_s, &log);
    print!("{md}");
    let stem = if a.test_only.is_some() {
        "sarl-test"
    } else {
        "sarl-train"
    };
    if !log.is_empty() {
        write_file(
            &a.out.join("sarl-train.svg"),
            sarl_training_figure(&log)?.as_bytes(),
        )?;
    }
    write_file(&a.out.join(format!("{stem}.md")), md.as_bytes())?;
    let json = serde_json::json!({
        "model": model.source,
        "seed": model.file.seed,
        "il_episodes": model.file.il_episodes,
        "rl_episodes": model.file.rl_episodes,
        "il_memory": il_memory,
        "config": config,
        "test": test,
        "test_seconds": test_s,
        "log": log,
    });
    write_file(
        &a.out.join(format!("{stem}.json")),
        serde_json::to_string_pretty(&json)?.as_bytes(),
    )?;
    Ok(())
}

/// The training curves of `log` ([`crate::plot::training_svg`]): the imitation epochs' loss,
/// the reinforcement episodes' loss in means over 50 episodes, and the validation rates.
fn sarl_training_figure(
    log: &[crate::planners::sarl::train::LogEntry],
) -> Result<String, crate::plot::PlotError> {
    use crate::planners::sarl::train::EpisodeStats;
    use crate::plot::CoverageLine;
    let il: Vec<(f64, f64)> = log
        .iter()
        .filter(|e| e.phase == "il")
        .enumerate()
        .map(|(i, e)| (i as f64, e.loss))
        .collect();
    let offset = il.len() as f64;
    let rl: Vec<f64> = log
        .iter()
        .filter(|e| e.phase == "rl")
        .map(|e| e.loss)
        .collect();
    let rl_points: Vec<(f64, f64)> = rl
        .chunks(50)
        .enumerate()
        .map(|(i, c)| {
            (
                offset + (i * 50 + c.len() / 2) as f64,
                c.iter().sum::<f64>() / c.len() as f64,
            )
        })
        .collect();
    let val = |f: fn(&EpisodeStats) -> f64| -> Vec<(f64, f64)> {
        log.iter()
            .filter_map(|e| e.stats.as_ref().map(|s| (e.index as f64, f(s))))
            .collect()
    };
    let line = |label: &str, points, colour| CoverageLine {
        label: label.into(),
        points,
        dashed: false,
        colour,
    };
    crate::plot::training_svg(
        "SARL training (drcc train-crowdnav)",
        &[
            line("imitation learning (per epoch)", il, 0),
            line("reinforcement learning (mean of 50 episodes)", rl_points, 1),
        ],
        &[
            line("success", val(EpisodeStats::success_rate), 2),
            line("collision", val(EpisodeStats::collision_rate), 1),
        ],
    )
}
