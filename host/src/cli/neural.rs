//! `drcc fit-forecaster --kind neural`: trains the neural forecaster ([`crate::neural`]) on a
//! scene's leave-one-out train split, with its validation split for early stopping, and writes
//! the model, its training log and its loss curve.

use std::time::Instant;

use super::CliError;
use super::args::FitArgs;
use crate::data::{DataDir, SceneName};
use crate::neural::{self, ModelFile, train};
use crate::output::{prepare_dir, progress_bar, write_file};
use crate::plot::{self, CoverageLine};

/// Runs `drcc fit-forecaster --kind neural` ([module docs](self)).
pub fn cmd_fit_neural(a: &FitArgs, data: &DataDir, scene: SceneName) -> Result<(), CliError> {
    let n = &a.neural;
    let config = train::TrainConfig {
        epochs: n.epochs,
        batch: n.batch,
        samples: n.train_samples,
        learning_rate: n.learning_rate,
        patience: n.patience,
        max_minutes: n.max_minutes,
        speed_augment: n.speed_augment,
        variety: n.variety,
        ..train::TrainConfig::default()
    };
    prepare_dir(&a.out)?;
    let name = format!("forecaster-{}", scene.as_str());
    let t0 = Instant::now();
    let sets = neural::scene_windows(data, scene, a.learned.seed)?;
    eprintln!(
        "{}: {} training windows ({} files), {} validation windows",
        scene.as_str(),
        sets.train.len(),
        sets.sources.len(),
        sets.val.len()
    );
    let pb = progress_bar(!n.quiet, 1, "{msg}");
    let mut shown = 0;
    let trained = train::train(&sets.train, &sets.val, &config, a.learned.seed, |epoch, k, total, last| {
        pb.set_length(total as u64);
        pb.set_position(k as u64);
        pb.set_message(format!(
            "epoch {epoch}/{}{}",
            config.epochs,
            last.map(|l| format!(
                " (last: train ES {:.4} m, validation ES {:.4} m)",
                l.train_energy, l.val_energy
            ))
            .unwrap_or_default()
        ));
        if let Some(l) = last
            && l.epoch as usize > shown
        {
            shown = l.epoch as usize;
            let line = format!(
                "epoch {}: train ES {:.4} m, validation ES {:.4} m, validation best-of-20 ADE {:.4} m ({:.0} s)",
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
    })
    .map_err(|e| CliError::Usage(format!("neural forecaster: {e}")))?;
    pb.finish_and_clear();
    let file = ModelFile {
        weights: trained.weights,
        seed: a.learned.seed,
        best_epoch: trained.best_epoch,
        windows: sets.train.len() as u32,
        sources: sets.sources,
        log: trained.log,
    };
    let path = a.out.join(format!("{name}.dnf"));
    file.save(&path)
        .map_err(|e| CliError::Usage(e.to_string()))?;
    let json = serde_json::json!({
        "scene": scene.as_str(),
        "seed": a.learned.seed,
        "config": config,
        "best_epoch": file.best_epoch,
        "training_windows": file.windows,
        "parameters": file.weights.parameter_count(),
        "seconds": t0.elapsed().as_secs_f64(),
        "threads": rayon::current_num_threads(),
        "log": file.log,
    });
    write_file(
        &a.out.join(format!("{name}-training.json")),
        serde_json::to_string_pretty(&json)?.as_bytes(),
    )?;
    let line = |label: &str, colour, f: &dyn Fn(&train::EpochLog) -> f32| CoverageLine {
        label: label.to_string(),
        points: file
            .log
            .iter()
            .map(|l| (f64::from(l.epoch), f64::from(f(l))))
            .collect(),
        dashed: false,
        colour,
    };
    let best = file
        .log
        .iter()
        .find(|l| l.epoch == file.best_epoch)
        .map(|l| (f64::from(l.epoch), f64::from(l.val_energy)));
    let svg = plot::loss_curve_svg(
        &format!(
            "Neural forecaster, {} held out: energy score by epoch",
            scene.as_str()
        ),
        &[
            line("training mini-batches (8 draws)", 0, &|l| l.train_energy),
            line("validation split (20 draws)", 1, &|l| l.val_energy),
        ],
        best,
    )?;
    write_file(&a.out.join(format!("{name}-loss.svg")), svg.as_bytes())?;
    eprintln!(
        "trained in {:.0} s ({} epochs, kept epoch {}, {} parameters)\nwrote {}",
        t0.elapsed().as_secs_f64(),
        file.log.len(),
        file.best_epoch,
        file.weights.parameter_count(),
        path.display()
    );
    Ok(())
}
