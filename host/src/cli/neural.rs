//! `drcc fit-forecaster --kind neural`: trains the neural forecaster ([`crate::neural`]) on a
//! scene's leave-one-out train split, with its validation split for early stopping, and writes
//! the model, its training log and its loss curve. The model is an ensemble of `--members`
//! networks, seeds `--seed`, `--seed + 1`, …, trained side by side (one per thread, each
//! deterministic for its seed); `--join` builds one from members trained apart instead.

use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use rayon::prelude::*;

use super::CliError;
use super::args::FitArgs;
use crate::data::{DataDir, SceneName};
use crate::neural::file::Member;
use crate::neural::{self, ModelFile, train};
use crate::output::{prepare_dir, progress_bar, write_file};
use crate::plot::{self, CoverageLine};

/// Runs `drcc fit-forecaster --kind neural` ([module docs](self)).
pub fn cmd_fit_neural(a: &FitArgs, data: &DataDir, scene: SceneName) -> Result<(), CliError> {
    let n = &a.neural;
    if !(1..=neural::file::MAX_MEMBERS).contains(&n.members) {
        return Err(CliError::Usage(format!(
            "--members {}: an ensemble has 1 to {} members",
            n.members,
            neural::file::MAX_MEMBERS
        )));
    }
    let config = train::TrainConfig {
        epochs: n.epochs,
        batch: n.batch,
        samples: n.train_samples,
        learning_rate: n.learning_rate,
        patience: n.patience,
        // The budget is the whole run's: members train `threads` at a time.
        max_minutes: n.max_minutes / n.members.div_ceil(rayon::current_num_threads()) as f64,
        speed_augment: n.speed_augment,
        variety: n.variety,
        ..train::TrainConfig::default()
    };
    prepare_dir(&a.out)?;
    let name = format!("forecaster-{}", scene.as_str());
    let t0 = Instant::now();
    let (file, seconds) = if n.join.is_empty() {
        train_members(a, data, scene, &config)?
    } else {
        join_members(&n.join, scene)?
    };
    let path = a.out.join(format!("{name}.dnf"));
    file.save(&path)?;
    let json = serde_json::json!({
        "scene": scene.as_str(),
        // A joined model's members were trained apart, with settings this run does not know.
        "config": n.join.is_empty().then_some(config),
        "joined": !n.join.is_empty(),
        "training_windows": file.windows,
        "parameters_per_member": file.members[0].weights.parameter_count(),
        "seconds": t0.elapsed().as_secs_f64(),
        "threads": rayon::current_num_threads(),
        "members": file.members.iter().zip(&seconds).map(|(m, s)| serde_json::json!({
            "seed": m.seed,
            "best_epoch": m.best_epoch,
            "seconds": s,
            "log": m.log,
        })).collect::<Vec<_>>(),
    });
    write_file(
        &a.out.join(format!("{name}-training.json")),
        serde_json::to_string_pretty(&json)?.as_bytes(),
    )?;
    let series = |m: &Member, k: usize, what: &str, dashed, f: &dyn Fn(&train::EpochLog) -> f32| {
        CoverageLine {
            label: format!("seed {}: {what}", m.seed),
            points: m
                .log
                .iter()
                .map(|l| (f64::from(l.epoch), f64::from(f(l))))
                .collect(),
            dashed,
            colour: k,
        }
    };
    let mut lines = Vec::new();
    for (k, m) in file.members.iter().enumerate() {
        lines.push(series(m, k, "validation split (20 draws)", false, &|l| {
            l.val_energy
        }));
        lines.push(series(
            m,
            k,
            "training mini-batches (8 draws)",
            true,
            &|l| l.train_energy,
        ));
    }
    let best: Vec<(f64, f64)> = file
        .members
        .iter()
        .filter_map(|m| {
            m.log
                .iter()
                .find(|l| l.epoch == m.best_epoch)
                .map(|l| (f64::from(l.epoch), f64::from(l.val_energy)))
        })
        .collect();
    let svg = plot::loss_curve_svg(
        &format!(
            "Neural forecaster, {} held out: energy score by epoch",
            scene.as_str()
        ),
        &lines,
        &best,
    )?;
    write_file(&a.out.join(format!("{name}-loss.svg")), svg.as_bytes())?;
    eprintln!(
        "{} in {:.0} s ({} member(s), kept epochs {}, {} parameters each)\nwrote {}",
        if n.join.is_empty() {
            "trained"
        } else {
            "joined"
        },
        t0.elapsed().as_secs_f64(),
        file.members.len(),
        file.members
            .iter()
            .map(|m| format!("{}/{}", m.best_epoch, m.log.len()))
            .collect::<Vec<_>>()
            .join(", "),
        file.members[0].weights.parameter_count(),
        path.display()
    );
    Ok(())
}

/// Trains the members, side by side; returns the model and each member's training seconds.
fn train_members(
    a: &FitArgs,
    data: &DataDir,
    scene: SceneName,
    config: &train::TrainConfig,
) -> Result<(ModelFile, Vec<f64>), CliError> {
    let n = &a.neural;
    let seeds: Vec<u64> = (0..n.members as u64)
        .map(|k| a.learned.seed.wrapping_add(k))
        .collect();
    // Every member's windows (the headings of one-position windows depend on the seed).
    let sets = neural::scene_windows(data, scene, &seeds)?;
    eprintln!(
        "{}: {} training windows ({} files), {} validation windows; {} member(s), seeds {}",
        scene.as_str(),
        sets[0].train.len(),
        sets[0].sources.len(),
        sets[0].val.len(),
        seeds.len(),
        seeds
            .iter()
            .map(u64::to_string)
            .collect::<Vec<_>>()
            .join(", ")
    );
    let batches = sets[0].train.len().div_ceil(config.batch.max(1));
    let total = (seeds.len() * config.epochs * batches) as u64;
    let pb = progress_bar(!n.quiet, total, "{msg}");
    let done = AtomicUsize::new(0);
    let status = Mutex::new(vec![String::new(); seeds.len()]);
    let trained = seeds
        .par_iter()
        .zip(&sets)
        .enumerate()
        .map(|(k, (&seed, set))| {
            let t = Instant::now();
            let mut shown = 0;
            let r = train::train(&set.train, &set.val, config, seed, |epoch, _, _, last| {
                pb.set_position(done.fetch_add(1, Ordering::Relaxed) as u64 + 1);
                if let Ok(mut st) = status.lock() {
                    st[k] = format!("seed {seed} epoch {epoch}/{}", config.epochs);
                    pb.set_message(st.join(" · "));
                }
                if let Some(l) = last
                    && l.epoch as usize > shown
                {
                    shown = l.epoch as usize;
                    let line = format!(
                        "seed {seed} epoch {}: train ES {:.4} m, validation ES {:.4} m, validation best-of-20 ADE {:.4} m ({:.0} s)",
                        l.epoch, l.train_energy, l.val_energy, l.val_best_ade, l.seconds
                    );
                    if pb.is_hidden() {
                        if !n.quiet {
                            eprintln!("{line}");
                        }
                    } else {
                        pb.println(line);
                    }
                }
            });
            r.map(|t2| (t2, t.elapsed().as_secs_f64()))
        })
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| CliError::Usage(format!("neural forecaster: {e}")))?;
    pb.finish_and_clear();
    let (members, seconds) = trained
        .into_iter()
        .zip(&seeds)
        .map(|((t, s), &seed)| {
            (
                Member {
                    weights: t.weights,
                    seed,
                    best_epoch: t.best_epoch,
                    log: t.log,
                },
                s,
            )
        })
        .unzip();
    let first = sets
        .into_iter()
        .next()
        .ok_or(CliError::Usage("no member".into()))?;
    Ok((
        ModelFile {
            members,
            windows: first.train.len() as u32,
            sources: first.sources,
        },
        seconds,
    ))
}

/// The ensemble of the member files `paths` (`--join`), which must hold `scene` out.
fn join_members(
    paths: &[std::path::PathBuf],
    scene: SceneName,
) -> Result<(ModelFile, Vec<f64>), CliError> {
    let files = paths
        .iter()
        .map(|p| ModelFile::load(p))
        .collect::<Result<Vec<_>, _>>()?;
    let file = ModelFile::join(files).map_err(|e| CliError::Usage(format!("--join: {e}")))?;
    let seen = file.sources_from(scene);
    if !seen.is_empty() {
        return Err(CliError::Usage(format!(
            "--join: the models were trained on {}, which is {}'s own recording; \
             they cannot be its held-out model",
            seen.join(", "),
            scene.as_str()
        )));
    }
    let seconds = file
        .members
        .iter()
        .map(|m| m.log.last().map_or(0.0, |l| f64::from(l.seconds)))
        .collect();
    Ok((file, seconds))
}
