//! The evaluation's reports: the paper's Table I layout ([`markdown`]), the comparison of several
//! methods ([`comparison_markdown`], [`paired_markdown`]), the forecast check
//! ([`forecast_markdown`]), the motion table ([`super::motion_report`]), the per-run CSV, and
//! the files and figures [`write_reports`] writes.
//! Reports layer: the only part of the evaluation that draws ([`crate::plot`]).

use std::path::{Path, PathBuf};

use crate::output::{WriteError, write_file};
use crate::paper::PaperTable;
use crate::plot::{self, PlotError};
use crate::predict::ForecastSpec;
use crate::scoring::spread_factor_label;

use crate::data::SceneName;

use super::motion_report;
use super::{EvalFile, EvalOptions, Paired, RunRecord, Summary, paired, summarize};

/// Why the reports could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// A file could not be written.
    #[error(transparent)]
    Write(#[from] WriteError),
    /// The runs could not be serialised.
    #[error("eval JSON: {0}")]
    Json(#[from] serde_json::Error),
    /// A figure could not be drawn.
    #[error("{figure} figure: {source}")]
    Plot {
        /// Which figure.
        figure: &'static str,
        /// Why.
        source: PlotError,
    },
}

/// `96 (11), 97 (1)`: pedestrian ids with their run counts; `–` for none.
fn hit_list(hits: &[(u32, usize)]) -> String {
    if hits.is_empty() {
        return "–".into();
    }
    hits.iter()
        .map(|(id, n)| format!("{id} ({n})"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// `mean ± std` to `digits` decimals, `n/a` for the NaN mean of no values.
pub(super) fn pm(v: (f64, f64), digits: usize) -> String {
    if v.0.is_nan() {
        "n/a".into()
    } else {
        format!("{:.d$} ± {:.d$}", v.0, v.1, d = digits)
    }
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map(|x| format!("{x:.digits$}"))
        .unwrap_or_else(|| "n/a".into())
}

/// The Markdown report: the paper's layout (rows: method/ε; per scene: Collision, Min dist,
/// Success %, Positional cost, Comp time ms — mean ± std), then a diagnostics table, the motion table ([`motion_report::motion_markdown`]) and the
/// forecast check.
pub fn markdown(summaries: &[Summary], header: &str) -> String {
    let mut scenes: Vec<String> = Vec::new();
    let mut rows: Vec<(String, f64)> = Vec::new();
    for s in summaries {
        if !scenes.contains(&s.scene) {
            scenes.push(s.scene.clone());
        }
        if !rows.iter().any(|(m, e)| m == &s.method && *e == s.epsilon) {
            rows.push((s.method.clone(), s.epsilon));
        }
    }
    let mut out = String::new();
    out.push_str(header);
    out.push_str("\n\n| Method | ε |");
    for sc in &scenes {
        for c in [
            "Collision",
            "Min dist (m)",
            "Success %",
            "Pos. cost",
            "Comp (ms)",
        ] {
            out.push_str(&format!(" {} {c} |", title(sc)));
        }
    }
    out.push_str("\n|---|---|");
    for _ in &scenes {
        out.push_str("---:|---:|---:|---:|---:|");
    }
    out.push('\n');
    for (m, e) in &rows {
        out.push_str(&format!("| {m} | {} |", eps_label(*e)));
        for sc in &scenes {
            match summaries
                .iter()
                .find(|s| &s.method == m && s.epsilon == *e && &s.scene == sc)
            {
                Some(s) => out.push_str(&format!(
                    " {} | {} | {} | {} | {} |",
                    pm(s.collision, 4),
                    pm(s.min_distance, 4),
                    opt(Some(s.success_pct).filter(|v| v.is_finite()), 1),
                    pm(s.positional_cost, 2),
                    pm((s.comp.mean, s.comp.std), 2)
                )),
                None => out.push_str(" | | | | |"),
            }
        }
        out.push('\n');
    }
    out.push_str("\nPositional cost: `Σ_k |p_k − g|² Δt` (DESIGN §4); the Table I section gives it in the paper's unit.\n");
    out.push_str("\n### Diagnostics\n\n| Method | Scene | ε | runs | excluded | failed | colliding runs | pedestrians hit (runs) | infeasible steps | comp p99 / max (ms) | runs over capacity |\n|---|---|---|---:|---|---|---|---|---:|---:|---:|\n");
    for s in summaries {
        out.push_str(&format!(
            "| {} | {} | {} | {} | {} {:?} | {} | {} {:?} | {} | {:.2} % | {:.2} / {:.2} | {} |\n",
            s.method,
            s.scene,
            eps_label(s.epsilon),
            s.runs,
            s.excluded.len(),
            s.excluded,
            s.failed.len(),
            s.colliding_runs.len(),
            s.colliding_runs,
            hit_list(&s.pedestrians_hit),
            100.0 * s.infeasible_fraction,
            s.comp.p99,
            s.comp.max,
            s.capped_runs
        ));
    }
    out.push_str(&motion_report::motion_markdown(summaries));
    out.push_str(&forecast_markdown(summaries));
    out
}

/// Most lines the forecast and trade-off figures draw; a report with more (method, scene)
/// groups (e.g. `--all-methods`) has the tables only.
pub const MAX_FIGURE_LINES: usize = 8;

/// The lines of the forecast figure: for each (method, scene) that forecast (its first ε; every
/// ε sees the same pedestrians), the 2-σ coverage of the tracked pedestrians' forecasts per
/// step. Empty when there are none or more than [`MAX_FIGURE_LINES`].
pub fn forecast_lines(summaries: &[Summary]) -> Vec<plot::CoverageLine> {
    let dt = ForecastSpec::default().dt;
    let mut seen: Vec<(&str, &str)> = Vec::new();
    let mut lines = Vec::new();
    for s in summaries {
        let t = &s.forecast_check.tracked;
        if t.at(1).is_none() || seen.contains(&(s.method.as_str(), s.scene.as_str())) {
            continue;
        }
        seen.push((s.method.as_str(), s.scene.as_str()));
        lines.push(plot::CoverageLine {
            label: format!("{}, {}", s.method, title(&s.scene)),
            points: (1..=t.n.len())
                .filter_map(|h| t.at(h).map(|(_, _, _, c2)| (h as f64 * dt, c2)))
                .collect(),
            dashed: lines.len() >= 4,
            colour: lines.len(),
        });
    }
    if lines.len() > MAX_FIGURE_LINES {
        lines.clear();
    }
    lines
}

/// The lines of the trade-off figure ([`plot::frontier_svg`]): every (method, scene) run
/// at two or more ε, its points in increasing ε. Empty when there is none, or more than
/// [`MAX_FIGURE_LINES`] lines.
pub fn frontier_lines(summaries: &[Summary]) -> Vec<plot::FrontierLine> {
    let mut lines: Vec<plot::FrontierLine> = Vec::new();
    for s in summaries.iter().filter(|s| s.runs > 0) {
        let n = s.runs as f64;
        let p = s.success_pct / 100.0;
        let point = plot::FrontierPoint {
            epsilon: s.epsilon,
            cost: s.positional_cost.0,
            cost_se: s.positional_cost.1 / n.sqrt(),
            success_pct: s.success_pct,
            success_se: 100.0 * (p * (1.0 - p) / n).sqrt(),
        };
        let scene = title(&s.scene);
        match lines
            .iter_mut()
            .find(|l| l.label == s.method && l.scene == scene)
        {
            Some(l) => l.points.push(point),
            None => lines.push(plot::FrontierLine {
                label: s.method.clone(),
                scene,
                points: vec![point],
            }),
        }
    }
    lines.retain(|l| l.points.len() >= 2);
    for l in &mut lines {
        l.points.sort_by(|a, b| a.epsilon.total_cmp(&b.epsilon));
    }
    if lines.len() > MAX_FIGURE_LINES {
        lines.clear();
    }
    lines
}

/// Forecast steps (of 0.4 s) the forecast table reports: 2 s and 4 s.
pub const CHECK_STEPS: [usize; 2] = [5, 10];

/// The "Forecasts given to the controller" section ([`crate::scoring::ForecastCheck`]); empty when no row
/// forecast.
pub fn forecast_markdown(summaries: &[Summary]) -> String {
    let rows: Vec<&Summary> = summaries
        .iter()
        .filter(|s| {
            s.forecast_check.tracked.at(1).is_some() || s.forecast_check.first_seen.at(1).is_some()
        })
        .collect();
    if rows.is_empty() {
        return String::new();
    }
    let dt = ForecastSpec::default().dt;
    let mut out = String::from(
        "\n### Forecasts given to the controller\n\nEvery forecast made in the runs against the recorded future (the replay does not react to the robot), split into pedestrians observed at least twice and first sightings (one position, no velocity): error of the sample mean (RMSE), spread √(mean tr Σ̂), and how often the truth fell inside the 1-σ / 2-σ ellipse of the sample covariance (reference: what a right Gaussian forecast with as many samples covers, 36.8 % / 82.7 % for 30; 39.3 % / 86.5 % with the true covariance). Spread below RMSE and coverage below the reference mean an overconfident forecast. The energy score (ES, m) of the position at that step is a proper score: lower is better, it rewards neither spread nor narrowness for its own sake. 'ES asks ×' is the factor on the spread (about the mean, as `--spread-scale`; 0.5 … 2.83 in steps of 2^(1/4), ≤/≥ at the edges) with the lowest mean ES at that step: above 1 the forecasts are too narrow for their errors, below 1 too wide.\n\n| Method | Scene | ε | history | reference 1σ / 2σ |",
    );
    for h in CHECK_STEPS {
        let t = h as f64 * dt;
        out.push_str(&format!(
            " forecasts {t} s | RMSE {t} s (m) | spread {t} s (m) | 1σ / 2σ {t} s | ES {t} s (m) | ES asks × {t} s |"
        ));
    }
    out.push_str("\n|---|---|---|---|---:|");
    for _ in CHECK_STEPS {
        out.push_str("---:|---:|---:|---:|---:|---:|");
    }
    out.push('\n');
    for s in rows {
        let c = &s.forecast_check;
        for (label, sums) in [
            ("≥ 2 positions", &c.tracked),
            ("first sighting", &c.first_seen),
        ] {
            let (r1, r2) = sums.reference();
            let reference = if r1.is_finite() && r2.is_finite() {
                format!("{:.1} % / {:.1} %", 100.0 * r1, 100.0 * r2)
            } else {
                "n/a".into()
            };
            out.push_str(&format!(
                "| {} | {} | {} | {label} | {reference} |",
                s.method,
                s.scene,
                eps_label(s.epsilon)
            ));
            for h in CHECK_STEPS {
                match sums.at(h) {
                    Some((rmse, spread, c1, c2)) => out.push_str(&format!(
                        " {} | {rmse:.3} | {spread:.3} | {:.1} % / {:.1} % | {} | {} |",
                        sums.n[h - 1],
                        100.0 * c1,
                        100.0 * c2,
                        sums.energy_at(h)
                            .map_or_else(|| "n/a".into(), |e| format!("{e:.3}")),
                        sums.best_spread_at(h)
                            .map_or_else(|| "n/a".into(), |(f, edge)| spread_factor_label(f, edge))
                    )),
                    None => out.push_str(" 0 | n/a | n/a | n/a | n/a | n/a |"),
                }
            }
            out.push('\n');
        }
    }
    out
}

/// The comparison report (`drcc eval --all-methods`, or any report with several methods): one
/// table per scene with a row per (method, ε) — mean ± std of collisions, minimum distance,
/// success, positional cost and computation time per control update, its p99 — then the
/// diagnostics table (the paper's numbers are in the Table I section,
/// [`super::paper_report::table1_markdown`]).
pub fn comparison_markdown(summaries: &[Summary], header: &str) -> String {
    let mut scenes: Vec<String> = Vec::new();
    for s in summaries {
        if !scenes.contains(&s.scene) {
            scenes.push(s.scene.clone());
        }
    }
    let mut out = String::new();
    out.push_str(header);
    out.push('\n');
    for sc in &scenes {
        out.push_str(&format!(
            "\n### {}\n\n| Method | ε | Collision | Min dist (m) | Success % | Pos. cost | Comp (ms) | Comp p99 (ms) |\n|---|---|---:|---:|---:|---:|---:|---:|\n",
            title(sc)
        ));
        for s in summaries.iter().filter(|s| &s.scene == sc) {
            out.push_str(&format!(
                "| {} | {} | {} | {} | {} | {} | {} | {:.3} |\n",
                s.method,
                eps_label(s.epsilon),
                pm(s.collision, 4),
                pm(s.min_distance, 4),
                opt(Some(s.success_pct).filter(|v| v.is_finite()), 1),
                pm(s.positional_cost, 2),
                pm((s.comp.mean, s.comp.std), 3),
                s.comp.p99,
            ));
        }
    }
    out.push_str("\nε `–`: the method does not use ε (one run per start). Pos. cost: `Σ_k |p_k − g|² Δt` (DESIGN §4; the Table I section gives the paper's unit). Comp: wall time of one control update (forecast + optimization); the exhaustive search updates every 0.4 s, the others every 0.1 s.\n");
    let md = markdown(summaries, "");
    if let Some(i) = md.find("\n### Diagnostics") {
        out.push_str(&md[i..]);
    }
    out
}

/// The table of [`paired`] (empty string when there is nothing to pair).
pub fn paired_markdown(pairs: &[Paired]) -> String {
    let Some(first) = pairs.first() else {
        return String::new();
    };
    let mut out = format!(
        "\n### Paired against {}\n\nThe same runs (same start and seed), method minus reference. McNemar p: exact two-sided test of the success difference from the runs where only one of the two collides; below 0.05 the split is unlikely to be chance.\n\n| Method | Scene | ε | paired runs | pos. cost, method − reference | lower cost in | collide: method only / reference only | McNemar p |\n|---|---|---|---:|---:|---:|---:|---:|\n",
        first.reference
    );
    for p in pairs {
        out.push_str(&format!(
            "| {} | {} | {} | {} | {:+.2} ± {:.2} | {} of {} | {} / {} | {:.3} |\n",
            p.method,
            title(&p.scene),
            eps_label(p.epsilon),
            p.runs,
            p.cost_diff.0,
            p.cost_diff.1,
            p.cost_lower,
            p.runs,
            p.only_method_collides,
            p.only_reference_collides,
            p.p_success
        ));
    }
    out
}

/// `ε` for a table: `–` for the ε-free methods' `0`.
pub(super) fn eps_label(e: f64) -> String {
    if e == 0.0 {
        "–".into()
    } else {
        format!("{e}")
    }
}

pub(super) fn title(s: &str) -> String {
    match s {
        "eth" => "ETH".into(),
        "hotel" => "Hotel".into(),
        other => {
            let mut c = other.chars();
            c.next()
                .map(|f| f.to_uppercase().collect::<String>() + c.as_str())
                .unwrap_or_default()
        }
    }
}

/// Per-run CSV (no per-step timings); the motion columns ([`motion_report::CSV_HEADER`]) last.
pub fn csv(records: &[RunRecord]) -> String {
    let mut out = String::from(
        "method,scene,epsilon,run,seed,start_x,start_y,excluded,error,collisions,min_distance,success,positional_cost,final_goal_distance,comp_mean_ms,comp_std_ms,comp_p99_ms,comp_max_ms,infeasible_steps,capped_steps,max_visible,held_forecasts",
    );
    out.push(',');
    out.push_str(motion_report::CSV_HEADER);
    out.push_str(",episode_reached_goal,episode_time_to_goal_s,episode_collided_at_s,episode_timed_out,episode_discomfort_s,episode_duration_s");
    out.push('\n');
    for r in records {
        let m = r.metrics.as_ref();
        let f = |v: Option<f64>| v.map(|x| format!("{x}")).unwrap_or_default();
        out.push_str(&format!(
            "\"{}\",{},{},{},{},{},{},{},\"{}\",{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
            r.method.replace('"', "'"),
            r.scene,
            r.epsilon,
            r.run,
            r.seed,
            r.start[0],
            r.start[1],
            r.excluded,
            r.error.as_deref().unwrap_or("").replace('"', "'"),
            m.map(|m| m.collisions.to_string()).unwrap_or_default(),
            f(m.and_then(|m| m.min_distance)),
            m.map(|m| m.success.to_string()).unwrap_or_default(),
            f(m.map(|m| m.positional_cost)),
            f(m.map(|m| m.final_goal_distance)),
            r.comp.mean,
            r.comp.std,
            r.comp.p99,
            r.comp.max,
            r.infeasible_steps,
            r.capped_steps,
            r.max_visible,
            r.held_forecasts,
            motion_report::csv_cells(r.motion.as_ref()),
            match &r.episode {
                Some(e) => format!(
                    "{},{},{},{},{},{}",
                    e.reached_goal,
                    f(e.time_to_goal),
                    f(e.collided_at),
                    e.timed_out,
                    e.discomfort_s,
                    e.duration_s
                ),
                None => ",,,,,".to_string(),
            }
        ));
    }
    out
}

/// Writes `<dir>/<stem>.{md,csv,json}`; returns the paths written. With the paper's table,
/// the report has the Table I section ([`super::paper_report::table1_markdown`]).
pub fn write_reports(
    dir: &Path,
    stem: &str,
    records: &[RunRecord],
    meta: serde_json::Value,
    header: &str,
    paper: Option<&PaperTable>,
) -> Result<(String, Vec<PathBuf>), ReportError> {
    let summaries = summarize(records);
    let mut methods: Vec<&str> = summaries.iter().map(|s| s.method.as_str()).collect();
    methods.dedup();
    let md = if methods.len() > 1 {
        comparison_markdown(&summaries, header) + &paired_markdown(&paired(records))
    } else {
        markdown(&summaries, header)
    } + &paper
        .map(|p| super::paper_report::table1_markdown(&summaries, p))
        .unwrap_or_default()
        + &super::episode_report::episode_markdown(records)
        + &super::episode_report::collision_split_markdown(records);
    let file = EvalFile {
        meta,
        runs: records.to_vec(),
    };
    let json = serde_json::to_vec(&file)?;
    let paths = [
        dir.join(format!("{stem}.md")),
        dir.join(format!("{stem}.csv")),
        dir.join(format!("{stem}.json")),
    ];
    write_file(&paths[0], md.as_bytes())?;
    write_file(&paths[1], csv(records).as_bytes())?;
    write_file(&paths[2], &json)?;
    let mut paths = paths.to_vec();
    let lines = forecast_lines(&summaries);
    if !lines.is_empty() {
        let samples = summaries
            .iter()
            .find(|s| s.forecast_check.tracked.forecasts > 0)
            .map_or(0, |s| {
                s.forecast_check.tracked.mean_samples().round() as usize
            });
        let svg = plot::calibration_svg(
            "Closed loop: truth inside the 2-σ ellipse of the forecasts the controller got (pedestrians seen ≥ 2 times)",
            samples,
            &lines,
        );
        paths.push(write_figure(dir, stem, "forecasts", "forecast", svg)?);
    }
    if let Some(p) = paper {
        let rows = super::paper_report::table1_rows(&summaries, p);
        if !rows.is_empty() {
            let svg = plot::table1_svg(
                "Table I: the paper (grey: mean ± std) and ours (blue: mean ± std)",
                &rows,
            );
            paths.push(write_figure(dir, stem, "table1", "Table I", svg)?);
        }
    }
    let lines = frontier_lines(&summaries);
    if !lines.is_empty() {
        let svg = plot::frontier_svg(
            "Safety against positional cost, one point per ε (±1 standard error)",
            &lines,
        );
        paths.push(write_figure(dir, stem, "frontier", "trade-off", svg)?);
    }
    Ok((md, paths))
}

/// Writes the drawn figure `svg` to `<dir>/<stem>-<suffix>.svg` and returns its path; a figure
/// plotters could not draw is a [`ReportError::Plot`] naming `figure`.
fn write_figure(
    dir: &Path,
    stem: &str,
    suffix: &str,
    figure: &'static str,
    svg: Result<String, PlotError>,
) -> Result<PathBuf, ReportError> {
    let svg = svg.map_err(|source| ReportError::Plot { figure, source })?;
    let path = dir.join(format!("{stem}-{suffix}.svg"));
    write_file(&path, svg.as_bytes())?;
    Ok(path)
}

/// The heading of `drcc eval`'s report: the comparison's (`all_methods`) or one method's, with
/// the run, scene and ε counts of `records` records made by `rows`, the threads and the wall
/// time (s).
pub fn eval_header(
    opts: &EvalOptions,
    rows: &[EvalOptions],
    all_methods: bool,
    records: usize,
    threads: usize,
    wall: f64,
) -> String {
    let per_run: usize = rows
        .iter()
        .map(|r| r.run_epsilons().len() * opts.scenes.len())
        .sum();
    if all_methods {
        format!(
            "## Comparison (the paper's Table I): {} runs × {} scenes, {} method rows, forecaster {}, {} threads, wall {:.1} s",
            records / per_run.max(1),
            opts.scenes.len(),
            rows.iter().map(|r| r.run_epsilons().len()).sum::<usize>(),
            opts.predictor.label(),
            threads,
            wall
        )
    } else {
        format!(
            "## {} evaluation ({} runs × {} scenes × {} ε, {} threads, wall {:.1} s)",
            opts.method(),
            records / per_run.max(1),
            opts.scenes.len(),
            opts.run_epsilons().len(),
            threads,
            wall
        )
    }
}

/// The lines of the ε sweep figure ([`plot::sweep_svg`]): per scene, the minimum distance and
/// the positional cost (mean, std) at each ε.
pub fn sweep_lines(summaries: &[Summary], scenes: &[SceneName]) -> Vec<plot::SweepLine> {
    scenes
        .iter()
        .map(|sc| {
            let s: Vec<&Summary> = summaries
                .iter()
                .filter(|s| s.scene == sc.as_str())
                .collect();
            plot::SweepLine {
                label: format!("{} ({} runs)", sc, s.first().map(|x| x.runs).unwrap_or(0)),
                min_distance: s
                    .iter()
                    .map(|x| (x.epsilon, x.min_distance.0, x.min_distance.1))
                    .collect(),
                positional_cost: s
                    .iter()
                    .map(|x| (x.epsilon, x.positional_cost.0, x.positional_cost.1))
                    .collect(),
            }
        })
        .collect()
}
