//! The forecast benchmark's Markdown report and the data of its figures (calibration, spread by
//! the proper score).

use crate::learned;
use crate::plot::CoverageLine;
use crate::predict::HISTORY;
use crate::scoring::{SPREAD_GRID, gaussian_coverage, spread_factor_label};

use super::{
    Accuracy, ForecastEvalOptions, PREDICTED, Published, SCENES, SOCIAL_GAN, SceneResult, Split,
    TRAJECTRON_PP, TRAJECTRON_PP_FIXED, YoungResult,
};

fn scene_index(name: &str) -> Option<usize> {
    SCENES.iter().position(|s| s.as_str() == name)
}

/// The timing cell of a subset of frames: "median / max (n frames)", or "—" for none.
fn frames_cell(c: &crate::stats::TimeStats) -> String {
    if c.n > 0 {
        format!("{:.3} / {:.3} ({} frames)", c.median, c.max, c.n)
    } else {
        "—".into()
    }
}

/// The first cells of a frame-timing row: the scene, its frames, its most pedestrians in a
/// frame, and the frame time's median / p99 / max (ms).
fn frame_row_head(scene: &str, t: &crate::stats::TimeStats, max_pedestrians: usize) -> String {
    format!(
        "| {scene} | {} | {max_pedestrians} | {:.3} / {:.3} / {:.3} |",
        t.n, t.median, t.p99, t.max
    )
}

fn pair(a: f64, b: f64) -> String {
    format!("{a:.2}/{b:.2}")
}

/// The CV and learned cells of a table row, the one that is lower on both ADE and FDE in bold
/// (neither when each wins one).
fn cv_and_learned(cv: (f64, f64), learned: (f64, f64)) -> (String, String) {
    let (c, l) = (pair(cv.0, cv.1), pair(learned.0, learned.1));
    if learned.0 < cv.0 && learned.1 < cv.1 {
        (c, format!("**{l}**"))
    } else if cv.0 < learned.0 && cv.1 < learned.1 {
        (format!("**{c}**"), l)
    } else {
        (c, l)
    }
}

/// The best spread factor of a forecaster as a table cell ([`spread_factor_label`], `—`
/// without windows).
fn spread_factor_cell(a: &Accuracy) -> String {
    if !a.best_spread.is_finite() {
        return "—".into();
    }
    spread_factor_label(a.best_spread, a.best_spread_at_edge)
}

/// The energy score at the factor 1 and at the best factor, as a table cell.
fn spread_score_cell(a: &Accuracy) -> String {
    let best = SPREAD_GRID
        .iter()
        .position(|&g| g == a.best_spread)
        .and_then(|i| a.energy10_by_spread.get(i));
    match best {
        Some(b) => format!("{:.3} / {b:.3}", a.energy10),
        None => "—".into(),
    }
}

/// The Markdown report.
pub fn markdown(results: &[SceneResult], opts: &ForecastEvalOptions, machine: &str) -> String {
    let mut s = String::new();
    let split = match opts.split {
        Split::Test => "test (leave-one-scene-out)",
        Split::Val => "validation parts of the training sequences",
    };
    s.push_str(&format!(
        "# Forecast benchmark — ETH/UCY, 8 observed / 12 predicted frames (0.4 s), {split}\n\n"
    ));
    s.push_str(&format!(
        "Learned forecaster: {}.\nConstant velocity: last displacement / 0.4 s, Gaussian noise \
         fitted on the same train split (moving / slow / fresh regimes), coherent sample paths.\n\n",
        learned::describe_config(&opts.config)
    ));
    s.push_str(&format!(
        "## Best-of-{} ADE/FDE (m), 12 steps (4.8 s)\n\n",
        opts.best_of
    ));
    s.push_str("| scene | windows | CV (mean only) | CV | learned | Trajectron++ (published) | Trajectron++ (fixed, #53) | Social-GAN (published) |\n|---|---:|---|---|---|---|---|---|\n");
    let mut avg = [[0.0f64; 2]; 6];
    let mut n_pub = 0usize;
    for r in results {
        let idx = scene_index(&r.scene);
        let pubcell = |p: &Published| {
            idx.map(|i| pair(p.scores[i].0, p.scores[i].1))
                .unwrap_or_else(|| "n/a".into())
        };
        let (cv, learned) =
            cv_and_learned((r.cv.ade12, r.cv.fde12), (r.learned.ade12, r.learned.fde12));
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} |\n",
            r.scene,
            r.windows,
            pair(r.cv.mean_ade12, r.cv.mean_fde12),
            cv,
            learned,
            pubcell(&TRAJECTRON_PP),
            pubcell(&TRAJECTRON_PP_FIXED),
            pubcell(&SOCIAL_GAN),
        ));
        for (k, v) in [
            (r.cv.mean_ade12, r.cv.mean_fde12),
            (r.cv.ade12, r.cv.fde12),
            (r.learned.ade12, r.learned.fde12),
        ]
        .iter()
        .enumerate()
        {
            avg[k][0] += v.0;
            avg[k][1] += v.1;
        }
        if let Some(i) = idx {
            n_pub += 1;
            for (k, p) in [TRAJECTRON_PP, TRAJECTRON_PP_FIXED, SOCIAL_GAN]
                .iter()
                .enumerate()
            {
                avg[3 + k][0] += p.scores[i].0;
                avg[3 + k][1] += p.scores[i].1;
            }
        }
    }
    let n = results.len().max(1) as f64;
    let np = n_pub.max(1) as f64;
    let (cv, learned) = cv_and_learned(
        (avg[1][0] / n, avg[1][1] / n),
        (avg[2][0] / n, avg[2][1] / n),
    );
    s.push_str(&format!(
        "| **average** | | {} | {} | {} | {} | {} | {} |\n\n",
        pair(avg[0][0] / n, avg[0][1] / n),
        cv,
        learned,
        pair(avg[3][0] / np, avg[3][1] / np),
        pair(avg[4][0] / np, avg[4][1] / np),
        pair(avg[5][0] / np, avg[5][1] / np),
    ));
    s.push_str(
        "Published numbers: Trajectron++ — Salzmann et al., ECCV 2020 (arXiv:2001.03093), Table 1, \
         best-of-20; its preprocessing used future positions in the last observed acceleration, \
         and the rerun with the fix posted in StanfordASL/Trajectron-plus-plus issue #53 is the \
         'fixed' column. Social-GAN — Gupta et al., CVPR 2018 (arXiv:1803.10892), Table 1, \
         SGAN-20VP-20. 'CV (mean only)' is the mean of the CV samples, a single forecast. Bold: the lower of CV and learned on both ADE and FDE (neither when each wins one).\n\n",
    );
    neural_section(&mut s, results, opts);
    s.push_str(&format!(
        "## Learned − CV on the same windows, best-of-{} (m), 12 steps\n\nMean difference ± standard error, clustered by pedestrian (a pedestrian's windows overlap, so they are not independent); negative: learned better. Two standard errors either way is a difference unlikely to be chance. The energy score (of the {}-sample forecasts' 10-step paths, Gneiting & Raftery 2007) is a proper score: unlike best-of-N, it does not reward spread for its own sake.\n\n| scene | windows | pedestrians | ADE, learned − CV | FDE, learned − CV | energy score (10 steps), learned − CV |\n|---|---:|---:|---:|---:|---:|\n",
        opts.best_of,
        opts.samples
    ));
    for r in results {
        let d = &r.learned_minus_cv;
        s.push_str(&format!(
            "| {} | {} | {} | {:+.4} ± {:.4} | {:+.4} ± {:.4} | {:+.4} ± {:.4} |\n",
            r.scene,
            r.windows,
            d.pedestrians,
            d.ade12.0,
            d.ade12.1,
            d.fde12.0,
            d.fde12.1,
            d.energy10.0,
            d.energy10.1
        ));
    }
    s.push('\n');
    s.push_str(&format!(
        "## The controller's horizon: best-of-{} ADE/FDE and energy score ({} samples) (m), 10 steps (4.0 s)\n\n| scene | CV | learned | CV energy score | learned energy score |\n|---|---|---|---:|---:|\n",
        opts.best_of, opts.samples
    ));
    for r in results {
        let (cv, learned) =
            cv_and_learned((r.cv.ade10, r.cv.fde10), (r.learned.ade10, r.learned.fde10));
        s.push_str(&format!(
            "| {} | {cv} | {learned} | {:.3} | {:.3} |\n",
            r.scene, r.cv.energy10, r.learned.energy10
        ));
    }
    s.push_str(&format!(
        "\n## Calibration ({} samples): fraction of truths inside the predicted ellipse\n\n\
         Gaussian reference with the covariance of {} samples: 1-σ {:.3}, 2-σ {:.3} (with the true covariance 0.393, 0.865). Sample mean and unbiased covariance per step.\n\n\
         | scene | forecaster | 1-σ @0.4 s | 1-σ @2.0 s | 1-σ @4.0 s | 2-σ @0.4 s | 2-σ @2.0 s | 2-σ @4.0 s | spread √(mean tr Σ̂) @2.0 s / @4.0 s (m) |\n|---|---|---:|---:|---:|---:|---:|---:|---|\n",
        opts.samples,
        opts.samples,
        gaussian_coverage(1.0, opts.samples as f64),
        gaussian_coverage(2.0, opts.samples as f64),
    ));
    for r in results {
        for (name, a) in [("CV", &r.cv), ("learned", &r.learned)] {
            let g = |v: &Vec<f64>, h: usize| v.get(h).copied().unwrap_or(f64::NAN);
            s.push_str(&format!(
                "| {} | {} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.2} / {:.2} |\n",
                r.scene,
                name,
                g(&a.inside_1sigma, 0),
                g(&a.inside_1sigma, 4),
                g(&a.inside_1sigma, 9),
                g(&a.inside_2sigma, 0),
                g(&a.inside_2sigma, 4),
                g(&a.inside_2sigma, 9),
                g(&a.spread, 4),
                g(&a.spread, 9),
            ));
        }
    }
    s.push_str(&format!(
        "\n## Spread by the proper score ({} samples, 10 steps)\n\n\
         The factor on each forecast's spread (about its per-step mean, as `drcc eval --spread-scale S` applies it) with the lowest mean energy score, over the factors {:.2} … {:.2} in steps of 2^(1/4): above 1 the forecast is too narrow for its errors, below 1 too wide. The paper's bound is linear in Σ, so a factor S at level ε gives the controller the constraints of the unscaled forecast at ε/S². ≥ or ≤: the best factor is at the grid's edge and may lie beyond it.\n\n\
         | scene | CV best factor | CV energy score at 1 / at best | learned best factor | learned energy score at 1 / at best |\n|---|---:|---|---:|---|\n",
        opts.samples,
        SPREAD_GRID[0],
        SPREAD_GRID[SPREAD_GRID.len() - 1],
    ));
    for r in results {
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} |\n",
            r.scene,
            spread_factor_cell(&r.cv),
            spread_score_cell(&r.cv),
            spread_factor_cell(&r.learned),
            spread_score_cell(&r.learned),
        ));
    }
    s.push_str(
        "\n## Pedestrians just seen (the closed loop's new arrivals), pooled over scenes\n\n\
         | observations | windows | CV best-of-N ADE/FDE | learned best-of-N ADE/FDE | CV 2-σ @4.0 s | learned 2-σ @4.0 s | CV spread @4.0 s (m) | learned spread @4.0 s (m) | CV energy score | learned energy score |\n|---:|---:|---|---|---:|---:|---:|---:|---:|---:|\n",
    );
    for len in 1..HISTORY {
        let rows: Vec<&YoungResult> = results
            .iter()
            .flat_map(|r| r.young.iter().filter(move |y| y.observations == len))
            .collect();
        let n: usize = rows.iter().map(|y| y.windows).sum();
        if n == 0 {
            continue;
        }
        let avg = |f: &dyn Fn(&YoungResult) -> f64| {
            rows.iter().map(|y| f(y) * y.windows as f64).sum::<f64>() / n as f64
        };
        s.push_str(&format!(
            "| {len} | {n} | {} | {} | {:.3} | {:.3} | {:.2} | {:.2} | {:.3} | {:.3} |\n",
            pair(avg(&|y| y.cv.ade12), avg(&|y| y.cv.fde12)),
            pair(avg(&|y| y.learned.ade12), avg(&|y| y.learned.fde12)),
            avg(&|y| y.cv.inside_2sigma[9]),
            avg(&|y| y.learned.inside_2sigma[9]),
            avg(&|y| y.cv.spread[9]),
            avg(&|y| y.learned.spread[9]),
            avg(&|y| y.cv.energy10),
            avg(&|y| y.learned.energy10),
        ));
    }
    s.push_str(&format!(
        "\n## Time to forecast every pedestrian of a frame ({} samples × 10 steps, one thread, median of 3 repetitions, {machine})\n\n\
         | scene | frames | max pedestrians | learned median / p99 / max (ms) | learned, frames ≥ 20 pedestrians: median / max (ms) | CV median / p99 (ms) |\n|---|---:|---:|---|---|---|\n",
        opts.samples,
    ));
    for r in results {
        s.push_str(&format!(
            "{} {} | {:.3} / {:.3} |\n",
            frame_row_head(&r.scene, &r.frame_ms_learned, r.max_frame_pedestrians),
            frames_cell(&r.crowded_frame_ms_learned),
            r.frame_ms_cv.median,
            r.frame_ms_cv.p99,
        ));
    }
    s
}

/// The neural forecaster's section (when it was evaluated): best-of-N ADE/FDE beside the
/// others with the targets, its paired differences to the learned forecaster, its
/// calibration by the proper score, the pedestrians just seen and its frame times.
fn neural_section(s: &mut String, results: &[SceneResult], opts: &ForecastEvalOptions) {
    let rows: Vec<(&SceneResult, &super::NeuralResult)> = results
        .iter()
        .filter_map(|r| r.neural.as_ref().map(|n| (r, n)))
        .collect();
    if rows.is_empty() {
        return;
    }
    let scaled = match opts.neural_spread {
        (1.0, 1.0) => String::new(),
        (t, f) => format!(
            " Its samples are moved about their per-step mean by the factor {t}{} (`--neural-spread`), for best-of-N, the energy score, the spread factor and the calibration alike.",
            if t == f {
                String::new()
            } else {
                format!(", {f} for first sightings")
            }
        ),
    };
    s.push_str(&format!(
        "## Neural forecaster: best-of-{} ADE/FDE (m), 12 steps\n\nThe network of `drcc fit-forecaster --kind neural` (host/src/neural), one model per held-out scene, trained on the other scenes' train parts (model files below). Bold: lower than the learned (retrieval) forecaster on both ADE and FDE.{scaled}\n\n| scene | neural | learned | CV | Trajectron++ (published) | Trajectron++ (fixed, #53) | neural energy score (10 steps) | learned energy score | neural best spread factor |\n|---|---|---|---|---|---|---:|---:|---:|\n",
        opts.best_of
    ));
    let mut avg = [0.0f64; 6];
    for (r, n) in &rows {
        let a = &n.accuracy;
        let (_, cell) = cv_and_learned((r.learned.ade12, r.learned.fde12), (a.ade12, a.fde12));
        let idx = scene_index(&r.scene);
        let pubcell = |p: &Published| {
            idx.map(|i| pair(p.scores[i].0, p.scores[i].1))
                .unwrap_or_else(|| "n/a".into())
        };
        s.push_str(&format!(
            "| {} | {cell} | {} | {} | {} | {} | {:.3} | {:.3} | {} |\n",
            r.scene,
            pair(r.learned.ade12, r.learned.fde12),
            pair(r.cv.ade12, r.cv.fde12),
            pubcell(&TRAJECTRON_PP),
            pubcell(&TRAJECTRON_PP_FIXED),
            a.energy10,
            r.learned.energy10,
            spread_factor_cell(a),
        ));
        for (k, v) in [
            a.ade12,
            a.fde12,
            r.learned.ade12,
            r.learned.fde12,
            r.cv.ade12,
            r.cv.fde12,
        ]
        .iter()
        .enumerate()
        {
            avg[k] += v;
        }
    }
    let n = rows.len() as f64;
    s.push_str(&format!(
        "| **average** | {} | {} | {} | | | | | |\n\nTo four places, neural average ADE/FDE {:.4}/{:.4} (target ≤ 0.22/0.42, issue 24).\n\n",
        pair(avg[0] / n, avg[1] / n),
        pair(avg[2] / n, avg[3] / n),
        pair(avg[4] / n, avg[5] / n),
        avg[0] / n,
        avg[1] / n,
    ));
    s.push_str("Neural − learned on the same windows (mean ± standard error clustered by pedestrian; negative: neural better):\n\n| scene | ADE | FDE | energy score (10 steps) | model | epochs per member (kept / run) |\n|---|---:|---:|---:|---|---|\n");
    for (r, n) in &rows {
        let d = &n.minus_learned;
        s.push_str(&format!(
            "| {} | {:+.4} ± {:.4} | {:+.4} ± {:.4} | {:+.4} ± {:.4} | `{}` | {} |\n",
            r.scene,
            d.ade12.0,
            d.ade12.1,
            d.fde12.0,
            d.fde12.1,
            d.energy10.0,
            d.energy10.1,
            n.model.rsplit(['/', '\\']).next().unwrap_or(&n.model),
            n.epochs
                .iter()
                .map(|(k, r)| format!("{k} / {r}"))
                .collect::<Vec<_>>()
                .join(", "),
        ));
    }
    s.push_str("\nPedestrians just seen, pooled over the scenes (best-of-N ADE/FDE; energy score):\n\n| observations | windows | neural | learned | neural energy score | learned energy score |\n|---:|---:|---|---|---:|---:|\n");
    for len in 1..HISTORY {
        let (mut w, mut na, mut nf, mut ne, mut la, mut lf, mut le) =
            (0usize, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        for (r, n) in &rows {
            let (Some(y), Some(l)) = (
                n.young.iter().find(|y| y.0 == len),
                r.young.iter().find(|y| y.observations == len),
            ) else {
                continue;
            };
            let k = y.1 as f64;
            w += y.1;
            na += y.2.ade12 * k;
            nf += y.2.fde12 * k;
            ne += y.2.energy10 * k;
            la += l.learned.ade12 * k;
            lf += l.learned.fde12 * k;
            le += l.learned.energy10 * k;
        }
        if w > 0 {
            let k = w as f64;
            s.push_str(&format!(
                "| {len} | {w} | {} | {} | {:.3} | {:.3} |\n",
                pair(na / k, nf / k),
                pair(la / k, lf / k),
                ne / k,
                le / k
            ));
        }
    }
    s.push_str(&format!(
        "\nTime to forecast every pedestrian of a frame, neural ({} samples × 10 steps, one thread, median of 3 repetitions; target ≤ 5 ms for 30 pedestrians):\n\n| scene | frames | max pedestrians | median / p99 / max (ms) | frames ≥ 20 pedestrians: median / max (ms) | frames of 20–30 pedestrians: median / max (ms) |\n|---|---:|---:|---|---|---|\n",
        opts.samples
    ));
    for (r, n) in &rows {
        s.push_str(&format!(
            "{} {} | {} |\n",
            frame_row_head(&r.scene, &n.frame_ms, r.max_frame_pedestrians),
            frames_cell(&n.crowded_frame_ms),
            frames_cell(&n.frame_ms_20_to_30),
        ));
    }
    s.push('\n');
}

/// The calibration figure lines: the mean over scenes (each scene weighted equally, like the
/// benchmark's average).
pub fn coverage_lines(results: &[SceneResult]) -> Vec<CoverageLine> {
    let n = results.len().max(1) as f64;
    let pooled = |f: &dyn Fn(&SceneResult) -> &Vec<f64>| -> Vec<(f64, f64)> {
        (0..PREDICTED)
            .map(|h| {
                let v: f64 = results
                    .iter()
                    .map(|r| f(r).get(h).copied().unwrap_or(0.0))
                    .sum();
                (0.4 * (h + 1) as f64, v / n)
            })
            .collect()
    };
    vec![
        CoverageLine {
            label: "learned, 1-σ".into(),
            points: pooled(&|r| &r.learned.inside_1sigma),
            dashed: false,
            colour: 0,
        },
        CoverageLine {
            label: "learned, 2-σ".into(),
            points: pooled(&|r| &r.learned.inside_2sigma),
            dashed: true,
            colour: 0,
        },
        CoverageLine {
            label: "constant velocity, 1-σ".into(),
            points: pooled(&|r| &r.cv.inside_1sigma),
            dashed: false,
            colour: 1,
        },
        CoverageLine {
            label: "constant velocity, 2-σ".into(),
            points: pooled(&|r| &r.cv.inside_2sigma),
            dashed: true,
            colour: 1,
        },
    ]
}

/// The lines of the spread figure ([`crate::plot::spread_score_svg`]): one panel per
/// forecaster (CV, learned), one line per scene, each `(factor, energy score at the factor /
/// at 1)` over [`SPREAD_GRID`].
pub fn spread_panels(results: &[SceneResult]) -> Vec<(String, Vec<CoverageLine>)> {
    let lines = |pick: fn(&SceneResult) -> &Accuracy| -> Vec<CoverageLine> {
        results
            .iter()
            .enumerate()
            .map(|(i, r)| {
                let a = pick(r);
                CoverageLine {
                    label: format!("{} (best {})", r.scene, spread_factor_cell(a)),
                    points: SPREAD_GRID
                        .iter()
                        .zip(&a.energy10_by_spread)
                        .map(|(&g, &e)| (g, e / a.energy10))
                        .collect(),
                    dashed: false,
                    colour: i,
                }
            })
            .collect()
    };
    let mut panels = vec![
        ("constant velocity".into(), lines(|r| &r.cv)),
        ("learned".into(), lines(|r| &r.learned)),
    ];
    if results.iter().all(|r| r.neural.is_some()) && !results.is_empty() {
        panels.push((
            "neural".into(),
            lines(|r| r.neural.as_ref().map_or(&r.learned, |n| &n.accuracy)),
        ));
    }
    panels
}

#[cfg(test)]
mod tests {
    use super::cv_and_learned;

    #[test]
    fn bold_marks_the_forecaster_lower_on_both_ade_and_fde() {
        // Univ on the test split: CV 0.2726/0.5183, learned 0.2828/0.5283 — CV is the better.
        assert_eq!(
            cv_and_learned((0.2726, 0.5183), (0.2828, 0.5283)),
            ("**0.27/0.52**".to_string(), "0.28/0.53".to_string())
        );
        assert_eq!(
            cv_and_learned((0.6118, 1.1571), (0.5418, 0.8799)),
            ("0.61/1.16".to_string(), "**0.54/0.88**".to_string())
        );
        // Each wins one: neither is bold.
        assert_eq!(
            cv_and_learned((0.22, 0.40), (0.21, 0.41)),
            ("0.22/0.40".to_string(), "0.21/0.41".to_string())
        );
    }
}
