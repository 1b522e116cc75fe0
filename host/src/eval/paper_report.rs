//! Our Table I beside the paper's, cell for cell ([`crate::paper`]): per scene of the paper,
//! every row of the paper's table (read from its CSV) with ours under it, each of our cells
//! marked against the paper's, then the rows of ours the paper does not have.
//!
//! Marks: `≈` where ours is within the paper's standard deviation of the paper's mean (for
//! success, which has none published: within two binomial standard errors of the paper's rate
//! at our number of runs, plus one run), else `↑` (ours higher) or `↓` (ours lower). The
//! computation time is not marked: it ran on other machines with other forecasters.
//! Positional costs are in the reference's unit of each row ([`crate::paper::CostUnit`]).

use crate::paper::{CostUnit, PaperRow, PaperTable, Stat, paper_key};
use crate::plot::Table1Row;

use super::Summary;
use super::report::{eps_label, pm, title};

/// `≈`, `↑` or `↓`: ours against the paper's `mean ± tolerance`.
fn mark(ours: f64, paper: f64, tolerance: f64) -> &'static str {
    if !ours.is_finite() {
        ""
    } else if (ours - paper).abs() <= tolerance + 1e-12 {
        " ≈"
    } else if ours > paper {
        " ↑"
    } else {
        " ↓"
    }
}

/// The success mark's tolerance (percentage points): two binomial standard errors of the
/// paper's rate `p` at `n` runs, plus one run (`100/n`).
pub fn success_tolerance(paper_pct: f64, runs: usize) -> f64 {
    let n = runs.max(1) as f64;
    let p = (paper_pct / 100.0).clamp(0.0, 1.0);
    100.0 * (2.0 * (p * (1.0 - p) / n).sqrt() + 1.0 / n)
}

fn stat(s: Stat, digits: usize) -> String {
    pm((s.mean, s.std), digits)
}

/// Our positional cost in the unit of the reference's evaluation of this row's method.
pub fn reference_cost(s: &Summary) -> (f64, f64) {
    let c = CostUnit::of(&s.method).scale();
    (
        c * s.reference_positional_cost.0,
        c * s.reference_positional_cost.1,
    )
}

fn paper_line(p: &PaperRow) -> String {
    format!(
        "| **{}** | paper | {} | {} | {:.2} | {} | {} | |\n",
        p.label(),
        stat(p.collision, 4),
        stat(p.min_distance, 4),
        p.success_pct,
        stat(p.positional_cost, 2),
        stat(p.comp_ms, 2),
    )
}

fn ours_line(s: &Summary, p: Option<&PaperRow>) -> String {
    let cost = reference_cost(s);
    let (mc, md, ms, mp) = match p {
        Some(p) => (
            mark(s.collision.0, p.collision.mean, p.collision.std),
            mark(s.min_distance.0, p.min_distance.mean, p.min_distance.std),
            mark(
                s.success_pct,
                p.success_pct,
                success_tolerance(p.success_pct, s.runs),
            ),
            mark(cost.0, p.positional_cost.mean, p.positional_cost.std),
        ),
        None => ("", "", "", ""),
    };
    let eps = if s.epsilon == 0.0 {
        String::new()
    } else {
        format!(", ε = {}", eps_label(s.epsilon))
    };
    format!(
        "| | ours: {}{eps} ({} runs) | {}{mc} | {}{md} | {:.2}{ms} | {}{mp} | {} | {:.2} |\n",
        s.method,
        s.runs,
        pm(s.collision, 4),
        pm(s.min_distance, 4),
        s.success_pct,
        pm(cost, 2),
        pm((s.comp.mean, s.comp.std), 2),
        s.comp.p99,
    )
}

/// The line under a paper row that has no row of ours.
const MISSING: &str =
    "| | ours: not in this run set (`drcc eval --all-methods` runs it) | | | | | | |\n";

/// Whether our row `s` is the paper's row `p`'s method ([`paper_key`]; the scene aside).
fn is_paper_row(s: &Summary, p: &PaperRow) -> bool {
    paper_key(&s.method, s.epsilon).is_some_and(|(m, q)| m == p.method && q == p.param)
}

/// The rows of the Table I figure ([`crate::plot::table1_svg`]): every paper row of the scenes
/// of `summaries`, with the first row of ours [`paper_key`] maps to it. Success's band is the
/// report's tolerance at our run count.
pub fn table1_rows(summaries: &[Summary], paper: &PaperTable) -> Vec<Table1Row> {
    let mut out = Vec::new();
    for sc in scenes_of(summaries, paper) {
        for p in paper.scene_rows(sc) {
            let ours = summaries
                .iter()
                .find(|s| s.scene == sc && is_paper_row(s, p));
            let runs = ours.map_or(0, |s| s.runs);
            out.push(Table1Row {
                scene: title(sc),
                label: p.label(),
                paper: [
                    (p.success_pct, success_tolerance(p.success_pct, runs)),
                    (p.collision.mean, p.collision.std),
                    (p.min_distance.mean, p.min_distance.std),
                    (p.positional_cost.mean, p.positional_cost.std),
                ],
                ours: ours.map(|s| {
                    [
                        (s.success_pct, 0.0),
                        s.collision,
                        s.min_distance,
                        reference_cost(s),
                    ]
                }),
            });
        }
    }
    out
}

/// The scenes of `summaries` that the paper has, in first-seen order.
fn scenes_of<'a>(summaries: &'a [Summary], paper: &PaperTable) -> Vec<&'a str> {
    let mut scenes: Vec<&str> = Vec::new();
    for s in summaries {
        if !scenes.contains(&s.scene.as_str()) && paper.scene_rows(&s.scene).next().is_some() {
            scenes.push(&s.scene);
        }
    }
    scenes
}

/// The Table I section: for each scene of `summaries` that the paper has, the paper's rows in
/// its order, each with the summaries of ours that [`paper_key`] maps to it, then our other
/// rows; empty when no scene matches.
pub fn table1_markdown(summaries: &[Summary], paper: &PaperTable) -> String {
    let mut out = String::new();
    for sc in scenes_of(summaries, paper) {
        out.push_str(&format!(
            "\n### Table I, {}: ours beside the paper\n\n| Row | | Collision | Min dist (m) | Success % | Pos. cost (reference unit) | Comp (ms) | Comp p99 (ms) |\n|---|---|---:|---:|---:|---:|---:|---:|\n",
            title(sc)
        ));
        let here: Vec<&Summary> = summaries.iter().filter(|s| s.scene == sc).collect();
        let mut matched = vec![false; here.len()];
        for p in paper.scene_rows(sc) {
            out.push_str(&paper_line(p));
            let mut any = false;
            for (i, s) in here.iter().enumerate() {
                if is_paper_row(s, p) {
                    out.push_str(&ours_line(s, Some(p)));
                    matched[i] = true;
                    any = true;
                }
            }
            if !any {
                out.push_str(MISSING);
            }
        }
        let others: Vec<&&Summary> = here
            .iter()
            .zip(&matched)
            .filter(|(_, m)| !**m)
            .map(|(s, _)| s)
            .collect();
        if !others.is_empty() {
            out.push_str("| **Rows the paper does not have** | | | | | | | |\n");
            for s in others {
                out.push_str(&ours_line(s, None));
            }
        }
    }
    if !out.is_empty() {
        out.push_str(&format!(
            "\nPaper: {} (Trajectron++ forecasts; an AMD Ryzen 5 5600 CPU with an NVIDIA GeForce RTX 3060 GPU). Ours: this machine's CPU, one thread per run, the forecaster in the row's label. \
Marks: ≈ within the paper's standard deviation (success: two binomial standard errors at our run count, plus one run), ↑ / ↓ ours higher / lower; computation time is not marked. \
Collision: (check, pedestrian) pairs closer than 0.4 m, checked every 0.1 s over 10 s; every method of ours runs on the 0.1 s plant, so no method's count is rescaled (the paper rescaled its 0.02 s methods by 1/5 and CrowdNav's 0.4 s by 4 to this unit). \
Pos. cost: the reference's metric ½ c Σ_{{k<K}} |p_k − g|² Δt + 0.1 · ½ c |p_K − g|², c = 1 for DRCC-MPC rows and c = 0.5 for the baselines (their evaluation's Cep = 0.5 I), as in the paper's column.\n",
            paper.path.display()
        ));
    }
    out
}
