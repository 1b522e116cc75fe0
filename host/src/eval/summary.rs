//! Summaries of an evaluation's runs: per (method, scene, ε) the DESIGN §4 means and standard
//! deviations with the diagnostics and the motion metrics ([`summarize`]), and every method paired run by run against
//! the first ([`paired`], with the exact McNemar test).

use serde::Serialize;

use crate::motion::{Motion, MotionSummary};
use crate::scoring::ForecastCheck;
use crate::sim::Metrics;
use crate::stats::{TimeStats, mcnemar_exact, mean_std};

use super::RunRecord;

/// Aggregate of one (method, scene, ε) group.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Summary {
    /// Method label.
    pub method: String,
    /// Scene.
    pub scene: String,
    /// ε.
    pub epsilon: f64,
    /// Runs simulated (not excluded, not failed).
    pub runs: usize,
    /// Runs excluded (start within `r_c`), with their indices.
    pub excluded: Vec<usize>,
    /// Failed runs, with their indices.
    pub failed: Vec<usize>,
    /// Collisions (mean, std).
    pub collision: (f64, f64),
    /// Minimum distance (mean, std) over runs that saw a pedestrian.
    pub min_distance: (f64, f64),
    /// Success rate (%).
    pub success_pct: f64,
    /// Positional cost (mean, std).
    pub positional_cost: (f64, f64),
    /// The reference's positional cost with `Cep = I` (mean, std) over the runs that have it
    /// ([`crate::sim::Metrics::reference_positional_cost`]).
    pub reference_positional_cost: (f64, f64),
    /// Control-update timing over every update of every run.
    pub comp: TimeStats,
    /// Fraction of control steps without a feasible sample.
    pub infeasible_fraction: f64,
    /// Runs with at least one step where more than `CAPACITY` pedestrians were visible.
    pub capped_runs: usize,
    /// Runs with a collision, with their indices.
    pub colliding_runs: Vec<usize>,
    /// The pedestrians the robot came within `r_c` of, with the number of runs in which it did,
    /// most often hit first (then by id).
    pub pedestrians_hit: Vec<(u32, usize)>,
    /// The forecasts of every run pooled ([`ForecastCheck`]).
    pub forecast_check: ForecastCheck,
    /// The motion metrics over the simulated runs that have them ([`MotionSummary::of`]).
    pub motion: MotionSummary,
}

/// The records grouped by (method, scene, ε), groups in first-seen order, records in theirs.
pub fn groups(records: &[RunRecord]) -> Vec<Vec<&RunRecord>> {
    let mut keys: Vec<(&str, &str, f64)> = Vec::new();
    for r in records {
        let k = (r.method.as_str(), r.scene.as_str(), r.epsilon);
        if !keys.contains(&k) {
            keys.push(k);
        }
    }
    keys.iter()
        .map(|(m, s, e)| {
            records
                .iter()
                .filter(|r| r.method == *m && r.scene == *s && r.epsilon == *e)
                .collect()
        })
        .collect()
}

/// Summarises each group of [`groups`] (by (method, scene, ε), in first-seen order of methods,
/// then scene, then ε).
pub fn summarize(records: &[RunRecord]) -> Vec<Summary> {
    groups(records)
        .into_iter()
        .map(|g| {
            let (m, s, e) = (&g[0].method, &g[0].scene, g[0].epsilon);
            let ok: Vec<&RunRecord> = g.iter().copied().filter(|r| r.metrics.is_some()).collect();
            let mets: Vec<&Metrics> = ok.iter().filter_map(|r| r.metrics.as_ref()).collect();
            let col: Vec<f64> = mets.iter().map(|m| f64::from(m.collisions)).collect();
            let md: Vec<f64> = mets.iter().filter_map(|m| m.min_distance).collect();
            let pc: Vec<f64> = mets.iter().map(|m| m.positional_cost).collect();
            let rpc: Vec<f64> = mets
                .iter()
                .filter_map(|m| m.reference_positional_cost)
                .collect();
            let all_ms: Vec<f64> = ok.iter().flat_map(|r| r.comp_ms.iter().copied()).collect();
            let steps: usize = ok.iter().map(|r| r.comp_ms.len()).sum();
            let inf: u64 = ok.iter().map(|r| u64::from(r.infeasible_steps)).sum();
            let motions: Vec<&Motion> = ok.iter().filter_map(|r| r.motion.as_ref()).collect();
            Summary {
                method: m.clone(),
                scene: s.clone(),
                epsilon: e,
                runs: ok.len(),
                excluded: g.iter().filter(|r| r.excluded).map(|r| r.run).collect(),
                failed: g
                    .iter()
                    .filter(|r| r.error.is_some())
                    .map(|r| r.run)
                    .collect(),
                collision: mean_std(&col),
                min_distance: mean_std(&md),
                success_pct: if mets.is_empty() {
                    f64::NAN
                } else {
                    100.0 * mets.iter().filter(|m| m.success).count() as f64 / mets.len() as f64
                },
                positional_cost: mean_std(&pc),
                reference_positional_cost: mean_std(&rpc),
                comp: TimeStats::of(&all_ms),
                infeasible_fraction: if steps == 0 {
                    0.0
                } else {
                    inf as f64 / steps as f64
                },
                capped_runs: ok.iter().filter(|r| r.capped_steps > 0).count(),
                colliding_runs: ok
                    .iter()
                    .filter(|r| r.metrics.as_ref().is_some_and(|m| !m.success))
                    .map(|r| r.run)
                    .collect(),
                pedestrians_hit: pedestrians_hit(&ok),
                forecast_check: ok.iter().fold(ForecastCheck::default(), |mut a, r| {
                    a.merge(&r.forecast_check);
                    a
                }),
                motion: MotionSummary::of(&motions),
            }
        })
        .collect()
}

/// Each pedestrian id in the runs' collision events with the number of runs it appears in,
/// sorted by that number (descending), then id.
fn pedestrians_hit(runs: &[&RunRecord]) -> Vec<(u32, usize)> {
    let mut counts: Vec<(u32, usize)> = Vec::new();
    for r in runs {
        let mut ids: Vec<u32> = r.collision_events.iter().map(|e| e.id).collect();
        ids.sort_unstable();
        ids.dedup();
        for id in ids {
            match counts.iter_mut().find(|c| c.0 == id) {
                Some(c) => c.1 += 1,
                None => counts.push((id, 1)),
            }
        }
    }
    counts.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
    counts
}

/// One method against a reference method on the same runs of one scene and ε (same start, and
/// the same seed: run seeds depend on scene, run and ε only): what the two rows of means do not
/// show, whether the difference holds run by run.
#[derive(Clone, Debug, PartialEq)]
pub struct Paired {
    /// The method.
    pub method: String,
    /// The reference method (the report's first).
    pub reference: String,
    /// Scene.
    pub scene: String,
    /// ε.
    pub epsilon: f64,
    /// Runs that both completed from the same start.
    pub runs: usize,
    /// Positional cost, method − reference: mean over the runs and its standard error
    /// (population std / √n, as in the trade-off figure).
    pub cost_diff: (f64, f64),
    /// Runs in which the method's positional cost is the lower.
    pub cost_lower: usize,
    /// Runs in which only the method collides (`b`).
    pub only_method_collides: usize,
    /// Runs in which only the reference collides (`c`).
    pub only_reference_collides: usize,
    /// Exact two-sided McNemar p-value of the success difference ([`mcnemar_exact`]).
    pub p_success: f64,
}

/// Every method after the first against the first (the reference), per scene and ε, on the
/// runs both completed from the same start. Empty with one method.
pub fn paired(records: &[RunRecord]) -> Vec<Paired> {
    let mut methods: Vec<&str> = Vec::new();
    for r in records {
        if !methods.contains(&r.method.as_str()) {
            methods.push(&r.method);
        }
    }
    let Some((&reference, others)) = methods.split_first() else {
        return Vec::new();
    };
    let done = |r: &&RunRecord| r.metrics.is_some();
    let refs: std::collections::HashMap<(&str, u64, usize), &RunRecord> = records
        .iter()
        .filter(|r| r.method == reference)
        .filter(done)
        .map(|r| ((r.scene.as_str(), r.epsilon.to_bits(), r.run), r))
        .collect();
    let mut out = Vec::new();
    for &m in others {
        let mut keys: Vec<(&str, f64)> = Vec::new();
        for r in records.iter().filter(|r| r.method == m) {
            if !keys.contains(&(r.scene.as_str(), r.epsilon)) {
                keys.push((&r.scene, r.epsilon));
            }
        }
        for (scene, epsilon) in keys {
            let pairs: Vec<(&Metrics, &Metrics)> = records
                .iter()
                .filter(|r| r.method == m && r.scene == scene && r.epsilon == epsilon)
                .filter(done)
                .filter_map(|r| {
                    let q = refs.get(&(scene, epsilon.to_bits(), r.run))?;
                    (q.start == r.start).then_some((r.metrics.as_ref()?, q.metrics.as_ref()?))
                })
                .collect();
            if pairs.is_empty() {
                continue;
            }
            let d: Vec<f64> = pairs
                .iter()
                .map(|(a, b)| a.positional_cost - b.positional_cost)
                .collect();
            let (mean, sd) = mean_std(&d);
            let b = pairs
                .iter()
                .filter(|(a, q)| !a.success && q.success)
                .count();
            let c = pairs
                .iter()
                .filter(|(a, q)| a.success && !q.success)
                .count();
            out.push(Paired {
                method: m.to_string(),
                reference: reference.to_string(),
                scene: scene.to_string(),
                epsilon,
                runs: pairs.len(),
                cost_diff: (mean, sd / (pairs.len() as f64).sqrt()),
                cost_lower: d.iter().filter(|&&x| x < 0.0).count(),
                only_method_collides: b,
                only_reference_collides: c,
                p_success: mcnemar_exact(b, c),
            });
        }
    }
    out
}

/// One distinct error of an evaluation's failed runs and the runs it hit.
#[derive(Clone, Debug, PartialEq)]
pub struct Failure {
    /// The error, as recorded in the runs' `error` field.
    pub error: String,
    /// The runs: `(method, scene, ε, run)`, in record order.
    pub runs: Vec<(String, String, f64, usize)>,
}

impl Failure {
    /// The runs grouped by method, scene and ε: `DRCC-MPC cv/paper/per-step, hotel, ε 0.05: runs
    /// 1, 2, 3` (groups joined by `; `).
    pub fn runs_text(&self) -> String {
        // (method, scene, ε) and its runs.
        type Group<'a> = ((&'a str, &'a str, f64), Vec<usize>);
        let mut groups: Vec<Group<'_>> = Vec::new();
        for (m, s, e, r) in &self.runs {
            let key = (m.as_str(), s.as_str(), *e);
            match groups.iter_mut().find(|(k, _)| *k == key) {
                Some((_, v)) => v.push(*r),
                None => groups.push((key, vec![*r])),
            }
        }
        groups
            .iter()
            .map(|((m, s, e), runs)| {
                let eps = if *e == 0.0 {
                    String::new()
                } else {
                    format!(", ε {e}")
                };
                let list: Vec<String> = runs.iter().map(usize::to_string).collect();
                format!(
                    "{m}, {s}{eps}: run{} {}",
                    if runs.len() == 1 { "" } else { "s" },
                    list.join(", ")
                )
            })
            .collect::<Vec<_>>()
            .join("; ")
    }
}

/// The distinct errors of the failed runs in `records` (first-seen order), each with its runs.
pub fn failures(records: &[RunRecord]) -> Vec<Failure> {
    let mut out: Vec<Failure> = Vec::new();
    for r in records {
        let Some(e) = &r.error else { continue };
        let run = (r.method.clone(), r.scene.clone(), r.epsilon, r.run);
        match out.iter_mut().find(|f| &f.error == e) {
            Some(f) => f.runs.push(run),
            None => out.push(Failure {
                error: e.clone(),
                runs: vec![run],
            }),
        }
    }
    out
}
