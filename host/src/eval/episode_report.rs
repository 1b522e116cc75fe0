//! Two report tables: how the episodes against a reactive crowd ended (CrowdNav's measures:
//! success, collision, timeout, time to goal, discomfort), and every run's collisions split
//! by how long the colliding pedestrian had been visible at contact (under one forecast step
//! it appeared within the robot's reach, which no controller can avoid against a crowd that
//! does not react; the rest are the controller's).

use std::fmt::Write as _;

use crate::stats::mean_std;

use super::RunRecord;
use super::report::{eps_label, pm};
use super::summary::groups;

/// Visible for less than this (s) at contact: the pedestrian appeared within the robot's
/// reach (one forecast step, 0.4 s).
pub const APPEARED_WITHIN: f64 = 0.4;

fn pct(n: usize, d: usize) -> String {
    if d == 0 {
        "n/a".into()
    } else {
        format!("{:.1}", 100.0 * n as f64 / d as f64)
    }
}

/// The episodes table (empty when no record has an episode): per (method, scenario, ε) the
/// episodes simulated, success (goal reached before any collision) %, collision %, timeout %,
/// time to goal over the successes (mean ± std), the minimum distance (mean ± std), and the
/// discomfort time (within 0.2 m of a human's disk) as a share of the episodes' time.
pub fn episode_markdown(records: &[RunRecord]) -> String {
    let gs: Vec<Vec<&RunRecord>> = groups(records)
        .into_iter()
        .filter(|g| g.iter().any(|r| r.episode.is_some()))
        .collect();
    if gs.is_empty() {
        return String::new();
    }
    let mut md = String::from(
        "\n### Episodes (reactive crowds)\n\n\
         Success: the goal reached (CrowdNav scenarios: within the robot's radius; data-seeded: \
         within 0.3 m) before any collision. Collision: a centre distance below `r_c` (CrowdNav \
         ends the episode there). Timeout: neither by the time limit. Discomfort: time within \
         0.2 m of a human's disk (CrowdNav's `discomfort_dist`), as a share of the episodes' \
         time.\n\n\
         | Method | Scenario | ε | episodes | success % | collision % | timeout % | time to goal (s) | min dist (m) | discomfort % |\n\
         |---|---|---|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for g in gs {
        let eps: Vec<_> = g.iter().filter_map(|r| r.episode.as_ref()).collect();
        let n = eps.len();
        let success = eps.iter().filter(|e| e.reached_goal).count();
        let collided = eps.iter().filter(|e| e.collided_at.is_some()).count();
        let timeout = eps.iter().filter(|e| e.timed_out).count();
        let ttg: Vec<f64> = eps.iter().filter_map(|e| e.time_to_goal).collect();
        let md_: Vec<f64> = g
            .iter()
            .filter(|r| r.episode.is_some())
            .filter_map(|r| r.metrics.as_ref().and_then(|m| m.min_distance))
            .collect();
        let time: f64 = eps.iter().map(|e| e.duration_s).sum();
        let disc: f64 = eps.iter().map(|e| e.discomfort_s).sum();
        let ms = |v: &[f64], d: usize| pm(mean_std(v), d);
        let _ = writeln!(
            md,
            "| {} | {} | {} | {n} | {} | {} | {} | {} | {} | {} |",
            g[0].method,
            g[0].scene,
            eps_label(g[0].epsilon),
            pct(success, n),
            pct(collided, n),
            pct(timeout, n),
            ms(&ttg, 2),
            ms(&md_, 3),
            if time > 0.0 {
                format!("{:.2}", 100.0 * disc / time)
            } else {
                "n/a".into()
            },
        );
    }
    md
}

/// The collisions of every group that has any, split by how long the pedestrian had been
/// visible at contact ([`APPEARED_WITHIN`]): colliding runs, the runs whose every collision
/// was with a pedestrian that had just appeared, and the (check, pedestrian) pairs of each
/// kind. Empty when no run collided.
pub fn collision_split_markdown(records: &[RunRecord]) -> String {
    let gs: Vec<Vec<&RunRecord>> = groups(records)
        .into_iter()
        .filter(|g| g.iter().any(|r| !r.collision_events.is_empty()))
        .collect();
    if gs.is_empty() {
        return String::new();
    }
    let mut md = format!(
        "\n### Collisions by how long the pedestrian had been visible\n\n\
         A pedestrian visible for less than {APPEARED_WITHIN} s at contact appeared within the \
         robot's reach (no controller avoids it in a crowd that does not react); the rest are \
         the controller's.\n\n\
         | Method | Scenario | ε | runs | colliding runs | only just-appeared | pairs < {APPEARED_WITHIN} s | pairs ≥ {APPEARED_WITHIN} s |\n\
         |---|---|---|---:|---:|---:|---:|---:|\n"
    );
    for g in gs {
        let runs = g.iter().filter(|r| r.metrics.is_some()).count();
        let colliding: Vec<&&RunRecord> = g
            .iter()
            .filter(|r| !r.collision_events.is_empty())
            .collect();
        let only_new = colliding
            .iter()
            .filter(|r| {
                r.collision_events
                    .iter()
                    .all(|e| e.visible_for < APPEARED_WITHIN - 1e-9)
            })
            .count();
        let (new, old) = colliding
            .iter()
            .flat_map(|r| r.collision_events.iter())
            .fold((0usize, 0usize), |(n, o), e| {
                if e.visible_for < APPEARED_WITHIN - 1e-9 {
                    (n + 1, o)
                } else {
                    (n, o + 1)
                }
            });
        let _ = writeln!(
            md,
            "| {} | {} | {} | {runs} | {} | {only_new} | {new} | {old} |",
            g[0].method,
            g[0].scene,
            eps_label(g[0].epsilon),
            colliding.len(),
        );
    }
    md
}
