//! The evaluation report's motion part: the "Motion" table of every (method, scene, ε)
//! ([`motion_markdown`], from [`crate::motion::MotionSummary`]) and the motion columns of the
//! per-run CSV ([`CSV_HEADER`], [`csv_cells`]). Reports layer; [`super::report`] places them.

use crate::motion::{INTIMATE_DISTANCE, Motion, MotionSummary, PERSONAL_DISTANCE};

use super::Summary;

/// The motion columns of the per-run CSV, units in the names (`mps2` = m/s², `mps3` = m/s³,
/// fractions of steps or checks in `[0, 1]`); empty cells where a run has no value (excluded,
/// failed, saved before the motion metrics existed, or an undefined value such as the
/// efficiency of a run that did not move).
pub const CSV_HEADER: &str = "accel_mean_mps2,accel_p95_mps2,accel_max_mps2,jerk_mean_mps3,heading_change_rad_per_m,path_length_m,path_efficiency,goal_reached,time_to_goal_s,stalled_fraction,intimate_fraction,personal_fraction,min_ttc_s";

/// One run's cells under [`CSV_HEADER`] (joined by commas, no line end).
pub fn csv_cells(m: Option<&Motion>) -> String {
    let Some(m) = m else {
        return ",".repeat(CSV_HEADER.matches(',').count());
    };
    let f = |v: Option<f64>| v.map(|x| format!("{x}")).unwrap_or_default();
    [
        f(Some(m.accel_mean)),
        f(Some(m.accel_p95)),
        f(Some(m.accel_max)),
        f(Some(m.jerk_mean)),
        f(m.heading_change_per_m),
        f(Some(m.path_length)),
        f(m.path_efficiency),
        m.goal_reached.to_string(),
        f(m.time_to_goal),
        f(Some(m.stalled_fraction)),
        f(Some(m.intimate_fraction)),
        f(Some(m.personal_fraction)),
        f(m.min_ttc),
    ]
    .join(",")
}

fn cell(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(|| "n/a".into(), |x| format!("{x:.digits$}"))
}

fn pct(v: Option<f64>) -> String {
    cell(v.map(|x| 100.0 * x), 1)
}

/// The "Motion" section: one row per (method, scene, ε) of `summaries`, each figure the mean
/// over the group's simulated runs (largest for the maximum acceleration; time to goal over the
/// runs that reached it; minimum time to collision over the runs that had one, with their
/// count); n/a where no run has the figure (e.g. runs saved before it existed).
pub fn motion_markdown(summaries: &[Summary]) -> String {
    let mut out = format!(
        "\n### Motion\n\nPer run, then averaged over the runs (definitions: docs/evaluation.md, \"Motion metrics\"): acceleration `|u_k − u_{{k−1}}|/Δt` from rest (mean, 95th percentile by nearest rank, and the largest of any run), jerk `|u_{{k+1}} − 2u_k + u_{{k−1}}|/Δt²`, heading change of the steps over 1 cm per metre of path, path efficiency `(|p_0 − g| − |p_n − g|)/L`, goal reached within 0.3 m (time to goal over the runs that did), time stalled (below 0.1 m/s away from the goal, % of steps), % of checks with the nearest pedestrian closer than {INTIMATE_DISTANCE} m (intimate) / {PERSONAL_DISTANCE} m (personal), and the smallest constant-velocity time to collision (over the runs ever on a collision course).\n\n| Method | Scene | ε | runs | accel mean (m/s²) | accel p95 (m/s²) | accel max (m/s²) | jerk (m/s³) | heading change (rad/m) | path length (m) | path efficiency | goal reached % | time to goal (s) | stalled % | intimate % (< {INTIMATE_DISTANCE} m) | personal % (< {PERSONAL_DISTANCE} m) | min TTC (s) (runs) |\n|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n"
    );
    for s in summaries {
        let m: &MotionSummary = &s.motion;
        let ttc = match m.min_ttc {
            Some(t) => format!("{t:.2} ({})", m.ttc_runs),
            None => "n/a".into(),
        };
        out.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {ttc} |\n",
            s.method,
            s.scene,
            super::report::eps_label(s.epsilon),
            m.runs,
            cell(m.accel_mean, 2),
            cell(m.accel_p95, 2),
            cell(m.accel_max, 2),
            cell(m.jerk_mean, 1),
            cell(m.heading_change_per_m, 3),
            cell(m.path_length, 2),
            cell(m.path_efficiency, 3),
            cell(m.goal_reached_pct, 1),
            cell(m.time_to_goal, 2),
            pct(m.stalled_fraction),
            pct(m.intimate_fraction),
            pct(m.personal_fraction),
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_csv_cells_match_the_header() {
        let columns = CSV_HEADER.split(',').count();
        assert_eq!(csv_cells(None).split(',').count(), columns);
        let m = Motion {
            accel_mean: 1.0,
            accel_p95: 2.0,
            accel_max: 3.0,
            jerk_mean: 4.0,
            heading_change_per_m: None,
            path_length: 0.0,
            path_efficiency: None,
            goal_reached: false,
            time_to_goal: None,
            stalled_fraction: 1.0,
            intimate_fraction: 0.0,
            personal_fraction: 0.0,
            min_ttc: Some(1.5),
        };
        let cells = csv_cells(Some(&m));
        assert_eq!(cells.split(',').count(), columns);
        assert_eq!(cells, "1,2,3,4,,0,,false,,1,0,0,1.5");
    }
}
