//! Social-navigation and motion metrics of one closed-loop run (issue 20): how smoothly the
//! robot moved (acceleration, jerk, heading change), how directly it went (path length, path
//! efficiency, goal reached, time stalled), and how it treated the people around it
//! (personal-space intrusions, time to collision). [`Motion::from_run`] computes them from the
//! applied controls, the robot's path at the checks and the pedestrians present at each check
//! with their velocities; [`MotionSummary::of`] aggregates them over runs. Utilities: no import
//! from the crate (the closed loop hands it plain numbers).
//!
//! Notation: a run has `n` control steps `k = 0 … n − 1` of `Δt` (0.1 s) and `n + 1` checks
//! `k = 0 … n` at `t_k = k·Δt`; `u_k` is the world-frame velocity applied over step `k` (m/s),
//! `p_k` the robot's position at check `k` (m), `g` the goal, `r_c` the collision radius. The
//! velocity quantities come from the controls and the geometric ones from the path, so that a
//! plant other than the single integrator (`p_{k+1} = p_k + u_k·Δt`) is measured by what it did.
//! The robot starts at rest: `u_{−1} = 0`.
//!
//! | quantity | formula |
//! |---|---|
//! | acceleration (m/s²) | `a_k = ‖u_k − u_{k−1}‖ / Δt`, `k = 0 … n − 1`: mean, 95th percentile (nearest rank), max |
//! | jerk (m/s³) | `j_k = ‖u_{k+1} − 2u_k + u_{k−1}‖ / Δt²`, `k = 0 … n − 2`: mean |
//! | heading change (rad/m) | `Σ_i abs(wrap(θ_{i+1} − θ_i)) / L` over the steps that move more than [`MOVING_STEP`] |
//! | path length (m) | `L = Σ_k ‖p_{k+1} − p_k‖` |
//! | path efficiency | `(‖p_0 − g‖ − ‖p_n − g‖) / L` |
//! | goal reached, time to goal (s) | first check with `‖p_k − g‖ ≤` [`GOAL_RADIUS`], its `t_k` |
//! | time stalled | fraction of steps with `‖u_k‖ <` [`STALL_SPEED`] while `‖p_k − g‖ >` [`GOAL_RADIUS`] |
//! | intimate / personal space | fraction of checks whose nearest pedestrian is closer than [`INTIMATE_DISTANCE`] / [`PERSONAL_DISTANCE`] |
//! | min time to collision (s) | `min_{k<n, i} min{t ≥ 0 : ‖(q_i − p_k) + (v_i − u_k) t‖ ≤ r_c}` |

use serde::{Deserialize, Serialize};

/// A check within this distance (m) of the goal has reached it (`|p_k − g| ≤ 0.3 m`).
pub const GOAL_RADIUS: f64 = 0.3;
/// A step that moves more than this (m, 1 cm) has a heading; shorter steps (jitter while
/// standing) are skipped by the heading change.
pub const MOVING_STEP: f64 = 0.01;
/// Below this speed (m/s) a step away from the goal counts as stalled.
pub const STALL_SPEED: f64 = 0.1;
/// Intimate space (m, centre to centre; Hall's proxemics): a nearest pedestrian closer than
/// this intrudes on it.
pub const INTIMATE_DISTANCE: f64 = 0.45;
/// Personal space (m, centre to centre; Hall's proxemics): a nearest pedestrian closer than
/// this intrudes on it (intimate intrusions included).
pub const PERSONAL_DISTANCE: f64 = 1.2;

/// The motion and social-navigation metrics of one run (see the module docs for the notation).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Motion {
    /// Mean acceleration `(1/n) Σ_{k=0}^{n−1} |u_k − u_{k−1}|/Δt` (m/s², `u_{−1} = 0`); 0 for a
    /// run without control steps.
    pub accel_mean: f64,
    /// 95th percentile of the `a_k` (m/s²), nearest rank: the `⌈0.95·n⌉`-th smallest.
    pub accel_p95: f64,
    /// Largest `a_k` (m/s²).
    pub accel_max: f64,
    /// Mean jerk `(1/(n−1)) Σ_{k=0}^{n−2} |u_{k+1} − 2u_k + u_{k−1}|/Δt²` (m/s³, `u_{−1} = 0`); 0
    /// with fewer than two control steps.
    pub jerk_mean: f64,
    /// Heading change per metre (rad/m): with `θ_i = atan2` of the `i`-th step displacement
    /// `p_{j+1} − p_j` longer than [`MOVING_STEP`], `Σ_i |wrap(θ_{i+1} − θ_i)| / L`, `wrap` to
    /// `(−π, π]`; consecutive moving steps are compared across the short ones between them (a
    /// turn on the spot counts). `None` when `L = 0`.
    pub heading_change_per_m: Option<f64>,
    /// Path length `L = Σ_{k=0}^{n−1} |p_{k+1} − p_k|` (m).
    pub path_length: f64,
    /// Path efficiency `(|p_0 − g| − |p_n − g|) / L`: 1 for a straight run towards the goal, 0 or
    /// less for no progress (at most 1 by the triangle inequality). `None` when `L = 0`.
    pub path_efficiency: Option<f64>,
    /// Some check `k = 0 … n` with `|p_k − g| ≤` [`GOAL_RADIUS`].
    pub goal_reached: bool,
    /// `t_k = k·Δt` of the first such check (s).
    pub time_to_goal: Option<f64>,
    /// Fraction of the control steps `k = 0 … n − 1` with `|u_k| <` [`STALL_SPEED`] while
    /// `|p_k − g| >` [`GOAL_RADIUS`] (0 without control steps).
    pub stalled_fraction: f64,
    /// Fraction of the checks `k = 0 … n` whose nearest pedestrian (centre to centre) is closer
    /// than [`INTIMATE_DISTANCE`]; a check with nobody present is no intrusion.
    pub intimate_fraction: f64,
    /// The same for [`PERSONAL_DISTANCE`].
    pub personal_fraction: f64,
    /// Smallest time to collision under constant velocities (s): at each check `k < n`, for each
    /// pedestrian present at position `q` with velocity `v`, the least `t ≥ 0` with
    /// `|(q − p_k) + (v − u_k) t| ≤ r_c` (0 when already within `r_c`), minimised over checks
    /// and pedestrians ([`time_to_collision`]). `None` when never on a collision course.
    pub min_ttc: Option<f64>,
}

fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

fn norm(a: [f64; 2]) -> f64 {
    a[0].hypot(a[1])
}

/// `x` wrapped to `(−π, π]`.
pub fn wrap_angle(x: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    let y = (x + PI).rem_euclid(TAU) - PI;
    if y <= -PI { y + TAU } else { y }
}

/// The speeds `|u_k|` (m/s).
pub fn speeds(controls: &[[f64; 2]]) -> Vec<f64> {
    controls.iter().map(|u| norm(*u)).collect()
}

/// The accelerations `a_k = |u_k − u_{k−1}| / Δt` (m/s²), `k = 0 … n − 1`, `u_{−1} = 0` (the
/// robot starts at rest).
pub fn accelerations(controls: &[[f64; 2]], dt: f64) -> Vec<f64> {
    let mut previous = [0.0; 2];
    controls
        .iter()
        .map(|u| {
            let a = norm(sub(*u, previous)) / dt;
            previous = *u;
            a
        })
        .collect()
}

/// The jerks `|u_{k+1} − 2u_k + u_{k−1}| / Δt²` (m/s³), `k = 0 … n − 2`, `u_{−1} = 0`.
pub fn jerks(controls: &[[f64; 2]], dt: f64) -> Vec<f64> {
    (0..controls.len().saturating_sub(1))
        .map(|k| {
            let before = if k == 0 { [0.0; 2] } else { controls[k - 1] };
            let (u, next) = (controls[k], controls[k + 1]);
            norm([
                next[0] - 2.0 * u[0] + before[0],
                next[1] - 2.0 * u[1] + before[1],
            ]) / (dt * dt)
        })
        .collect()
}

/// The 95th percentile of `values` by nearest rank: the `⌈0.95·n⌉`-th smallest, the rank
/// computed in integers (`⌈95·n/100⌉`, so that no rounding moves it); 0 for no values.
fn nearest_rank_95(values: &[f64]) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    let mut s = values.to_vec();
    s.sort_by(f64::total_cmp);
    let rank = (95 * s.len()).div_ceil(100).clamp(1, s.len());
    s[rank - 1]
}

/// Time to collision under constant velocities: the least `t ≥ 0` with `|r + w t| ≤ r_c`, for
/// the relative position `r = q − p` and relative velocity `w = v − u` of a pedestrian (at `q`,
/// moving with `v`) seen from the robot (at `p`, moving with `u`). `Some(0)` when already within
/// `r_c`; `None` when the two never come that close (moving apart, or passing wide).
///
/// With `b = r·w`, `c = |r|² − r_c² > 0` and `D = b² − |w|² c`, the first root of
/// `|w|² t² + 2 b t + c = 0` is `t = c / (−b + √D)` (the cancellation-free form of
/// `(−b − √D)/|w|²`), valid when `b < 0` (closing) and `D ≥ 0`.
pub fn time_to_collision(r: [f64; 2], w: [f64; 2], collision_radius: f64) -> Option<f64> {
    let c = r[0] * r[0] + r[1] * r[1] - collision_radius * collision_radius;
    if c <= 0.0 {
        return Some(0.0);
    }
    let b = r[0] * w[0] + r[1] * w[1];
    let ww = w[0] * w[0] + w[1] * w[1];
    let d = b * b - ww * c;
    if b >= 0.0 || d < 0.0 {
        return None;
    }
    Some(c / (-b + d.sqrt()))
}

impl Motion {
    /// The metrics of one run: `controls[k] = u_k` (`k = 0 … n − 1`, world frame, m/s), `path[k]
    /// = p_k` (`k = 0 … n`), `pedestrians[k]` the pedestrians present at check `k` as `[x, y,
    /// vx, vy]` (the layout of [`crate::replay::Crowd::states`]), the goal, the control step `dt`
    /// (s) and the collision radius (m). Definitions in the module docs and on each field.
    pub fn from_run(
        controls: &[[f64; 2]],
        path: &[[f64; 2]],
        pedestrians: &[Vec<[f64; 4]>],
        goal: [f64; 2],
        dt: f64,
        collision_radius: f64,
    ) -> Self {
        let n = controls.len();
        let accel = accelerations(controls, dt);
        let jerk = jerks(controls, dt);
        let mean = |v: &[f64]| {
            if v.is_empty() {
                0.0
            } else {
                v.iter().sum::<f64>() / v.len() as f64
            }
        };
        let fraction = |count: usize, of: usize| {
            if of == 0 {
                0.0
            } else {
                count as f64 / of as f64
            }
        };
        // Geometry from the path.
        let mut length = 0.0;
        let mut turn = 0.0;
        let mut heading: Option<f64> = None;
        for w in path.windows(2) {
            let d = sub(w[1], w[0]);
            let step = norm(d);
            length += step;
            if step > MOVING_STEP {
                let theta = d[1].atan2(d[0]);
                if let Some(previous) = heading {
                    turn += wrap_angle(theta - previous).abs();
                }
                heading = Some(theta);
            }
        }
        let to_goal = |p: [f64; 2]| norm(sub(p, goal));
        let (first, last) = (path.first().copied(), path.last().copied());
        let efficiency = match (first, last) {
            (Some(a), Some(b)) if length > 0.0 => Some((to_goal(a) - to_goal(b)) / length),
            _ => None,
        };
        let reached = path.iter().position(|p| to_goal(*p) <= GOAL_RADIUS);
        let stalled = controls
            .iter()
            .zip(path)
            .filter(|(u, p)| norm(**u) < STALL_SPEED && to_goal(**p) > GOAL_RADIUS)
            .count();
        // The people around.
        let (mut intimate, mut personal) = (0usize, 0usize);
        let mut min_ttc: Option<f64> = None;
        for (k, p) in path.iter().enumerate() {
            let present = pedestrians.get(k).map_or(&[][..], Vec::as_slice);
            let nearest = present
                .iter()
                .map(|q| norm(sub([q[0], q[1]], *p)))
                .min_by(f64::total_cmp);
            if let Some(d) = nearest {
                intimate += usize::from(d < INTIMATE_DISTANCE);
                personal += usize::from(d < PERSONAL_DISTANCE);
            }
            let Some(u) = controls.get(k) else { continue };
            for q in present {
                let r = sub([q[0], q[1]], *p);
                let w = sub([q[2], q[3]], *u);
                if let Some(t) = time_to_collision(r, w, collision_radius) {
                    min_ttc = Some(min_ttc.map_or(t, |m| m.min(t)));
                }
            }
        }
        Self {
            accel_mean: mean(&accel),
            accel_p95: nearest_rank_95(&accel),
            accel_max: accel.iter().copied().fold(0.0, f64::max),
            jerk_mean: mean(&jerk),
            heading_change_per_m: (length > 0.0).then(|| turn / length),
            path_length: length,
            path_efficiency: efficiency,
            goal_reached: reached.is_some(),
            time_to_goal: reached.map(|k| k as f64 * dt),
            stalled_fraction: fraction(stalled, n),
            intimate_fraction: fraction(intimate, path.len()),
            personal_fraction: fraction(personal, path.len()),
            min_ttc,
        }
    }

    /// The first field that cannot be right, as `(field, problem)` with the field named
    /// `motion.…`: not finite, negative where it cannot be, a fraction outside `[0, 1]`, an
    /// efficiency outside `[−1, 1]` (the triangle inequality bounds it), or a time to goal that
    /// disagrees with `goal_reached`. For records read back from a file.
    pub fn invalid(&self) -> Option<(&'static str, String)> {
        let tolerance = 1e-9;
        let non_negative = [
            ("motion.accel_mean", Some(self.accel_mean)),
            ("motion.accel_p95", Some(self.accel_p95)),
            ("motion.accel_max", Some(self.accel_max)),
            ("motion.jerk_mean", Some(self.jerk_mean)),
            ("motion.heading_change_per_m", self.heading_change_per_m),
            ("motion.path_length", Some(self.path_length)),
            ("motion.time_to_goal", self.time_to_goal),
            ("motion.min_ttc", self.min_ttc),
        ];
        for (field, v) in non_negative {
            if let Some(v) = v.filter(|v| !(v.is_finite() && *v >= 0.0)) {
                return Some((field, format!("= {v}: negative or not finite")));
            }
        }
        for (field, v) in [
            ("motion.stalled_fraction", self.stalled_fraction),
            ("motion.intimate_fraction", self.intimate_fraction),
            ("motion.personal_fraction", self.personal_fraction),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return Some((field, format!("= {v}: not a fraction in [0, 1]")));
            }
        }
        if let Some(e) = self
            .path_efficiency
            .filter(|e| !(e.is_finite() && e.abs() <= 1.0 + tolerance))
        {
            return Some(("motion.path_efficiency", format!("= {e}: not in [-1, 1]")));
        }
        if self.goal_reached != self.time_to_goal.is_some() {
            return Some((
                "motion.time_to_goal",
                format!(
                    "= {:?} with goal_reached = {}",
                    self.time_to_goal, self.goal_reached
                ),
            ));
        }
        None
    }
}

/// The motion metrics of a group of runs: the mean over runs of each per-run quantity, the
/// largest acceleration of any run, the goal-reached rate, the mean time to goal over the runs
/// that reached it and the mean minimum time to collision over the runs that had one. Every
/// figure is `None` (printed n/a) when no run of the group has it (e.g. runs saved before the
/// motion metrics existed); nothing is NaN.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MotionSummary {
    /// Runs with motion metrics.
    pub runs: usize,
    /// Mean over runs of [`Motion::accel_mean`] (m/s²).
    pub accel_mean: Option<f64>,
    /// Mean over runs of [`Motion::accel_p95`] (m/s²).
    pub accel_p95: Option<f64>,
    /// Largest [`Motion::accel_max`] of any run (m/s²).
    pub accel_max: Option<f64>,
    /// Mean over runs of [`Motion::jerk_mean`] (m/s³).
    pub jerk_mean: Option<f64>,
    /// Mean over the runs that moved of [`Motion::heading_change_per_m`] (rad/m).
    pub heading_change_per_m: Option<f64>,
    /// Mean path length (m).
    pub path_length: Option<f64>,
    /// Mean over the runs that moved of [`Motion::path_efficiency`].
    pub path_efficiency: Option<f64>,
    /// Runs that reached the goal, % of [`MotionSummary::runs`].
    pub goal_reached_pct: Option<f64>,
    /// Mean time to goal over the runs that reached it (s).
    pub time_to_goal: Option<f64>,
    /// Mean [`Motion::stalled_fraction`].
    pub stalled_fraction: Option<f64>,
    /// Mean [`Motion::intimate_fraction`].
    pub intimate_fraction: Option<f64>,
    /// Mean [`Motion::personal_fraction`].
    pub personal_fraction: Option<f64>,
    /// Mean [`Motion::min_ttc`] over the runs that had one (s).
    pub min_ttc: Option<f64>,
    /// Runs with a minimum time to collision (ever on a collision course).
    pub ttc_runs: usize,
}

/// Mean of the values; `None` for none.
fn mean_of(values: impl Iterator<Item = f64>) -> Option<f64> {
    let (sum, n) = values.fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    (n > 0).then(|| sum / n as f64)
}

impl MotionSummary {
    /// The summary of `runs` (those without motion metrics are left out by the caller).
    pub fn of(runs: &[&Motion]) -> Self {
        let each = |f: fn(&Motion) -> Option<f64>| mean_of(runs.iter().filter_map(|m| f(m)));
        let reached = runs.iter().filter(|m| m.goal_reached).count();
        Self {
            runs: runs.len(),
            accel_mean: each(|m| Some(m.accel_mean)),
            accel_p95: each(|m| Some(m.accel_p95)),
            accel_max: runs.iter().map(|m| m.accel_max).reduce(f64::max),
            jerk_mean: each(|m| Some(m.jerk_mean)),
            heading_change_per_m: each(|m| m.heading_change_per_m),
            path_length: each(|m| Some(m.path_length)),
            path_efficiency: each(|m| m.path_efficiency),
            goal_reached_pct: (!runs.is_empty())
                .then(|| 100.0 * reached as f64 / runs.len() as f64),
            time_to_goal: each(|m| m.time_to_goal),
            stalled_fraction: each(|m| Some(m.stalled_fraction)),
            intimate_fraction: each(|m| Some(m.intimate_fraction)),
            personal_fraction: each(|m| Some(m.personal_fraction)),
            min_ttc: each(|m| m.min_ttc),
            ttc_runs: runs.iter().filter(|m| m.min_ttc.is_some()).count(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 0.1;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-9 * b.abs().max(1.0)
    }

    /// The path of a single integrator from `start` under `controls`.
    fn integrate(start: [f64; 2], controls: &[[f64; 2]]) -> Vec<[f64; 2]> {
        let mut path = vec![start];
        for u in controls {
            let p = *path.last().unwrap();
            path.push([p[0] + u[0] * DT, p[1] + u[1] * DT]);
        }
        path
    }

    #[test]
    fn a_straight_run_at_constant_speed() {
        // 10 steps at 1 m/s along x from the origin, goal at (5, 0), nobody around.
        // a_0 = |1 − 0|/0.1 = 10, a_1..9 = 0: mean 10/10 = 1, p95 = the ⌈9.5⌉ = 10th smallest
        // = 10, max 10. Jerk k = 0: |u_1 − 2u_0 + 0| = 1 → 1/0.01 = 100, k = 1..8: 0; mean
        // 100/9. One heading (0): no turn. L = 1 m; efficiency (5 − 4)/1 = 1.
        let u = vec![[1.0, 0.0]; 10];
        let path = integrate([0.0, 0.0], &u);
        let m = Motion::from_run(&u, &path, &[], [5.0, 0.0], DT, 0.4);
        assert!(close(m.accel_mean, 1.0), "{m:?}");
        assert!(
            close(m.accel_p95, 10.0) && close(m.accel_max, 10.0),
            "{m:?}"
        );
        assert!(close(m.jerk_mean, 100.0 / 9.0), "{m:?}");
        assert_eq!(m.heading_change_per_m, Some(0.0));
        assert!(close(m.path_length, 1.0));
        assert!(close(m.path_efficiency.unwrap(), 1.0), "{m:?}");
        assert!(!m.goal_reached && m.time_to_goal.is_none());
        assert_eq!(m.stalled_fraction, 0.0);
        assert_eq!((m.intimate_fraction, m.personal_fraction), (0.0, 0.0));
        assert_eq!(m.min_ttc, None);
        assert_eq!(m.invalid(), None);
    }

    #[test]
    fn an_l_shaped_path_turns_a_quarter_over_its_length() {
        // (0,0) → (1,0) → (2,0) → (2,1) → (2,2): headings 0, 0, π/2, π/2, one quarter turn,
        // L = 4 m: π/2 / 4 = π/8 rad/m. Goal (2,2): efficiency (√8 − 0)/4 = √2/2; reached at
        // check 4, t = 0.4 s.
        let u = [[10.0, 0.0], [10.0, 0.0], [0.0, 10.0], [0.0, 10.0]];
        let path = [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [2.0, 1.0], [2.0, 2.0]];
        let m = Motion::from_run(&u, &path, &[], [2.0, 2.0], DT, 0.4);
        let pi = std::f64::consts::PI;
        assert!(close(m.heading_change_per_m.unwrap(), pi / 8.0), "{m:?}");
        assert!(close(m.path_length, 4.0));
        assert!(
            close(m.path_efficiency.unwrap(), 2f64.sqrt() / 2.0),
            "{m:?}"
        );
        assert!(
            m.goal_reached && close(m.time_to_goal.unwrap(), 0.4),
            "{m:?}"
        );
    }

    #[test]
    fn a_turn_across_the_negative_x_axis_is_small() {
        // Two steps west, the first 0.01 m up, the second 0.01 m down: θ_1 = π − atan 0.01,
        // θ_2 = −π + atan 0.01; θ_2 − θ_1 = −2π + 2 atan 0.01 wraps to 2 atan 0.01 (a 1.1°
        // zig, not a 358° one). L = 2√1.0001: atan(0.01)/√1.0001 ≈ 0.0099992 rad/m.
        let path = [[0.0, 0.0], [-1.0, 0.01], [-2.0, 0.0]];
        let u = [[-10.0, 0.1], [-10.0, -0.1]];
        let m = Motion::from_run(&u, &path, &[], [-10.0, 0.0], DT, 0.4);
        let want = 0.01f64.atan() / 1.0001f64.sqrt();
        assert!(close(m.heading_change_per_m.unwrap(), want), "{m:?}");
    }

    #[test]
    fn jitter_below_a_centimetre_is_not_a_turn() {
        // +1 m east, 5 mm back west (no heading: shorter than 1 cm), +1 m east: headings 0, 0,
        // no turn; the jitter still counts in L = 2.005 m. Counting it would add 2π.
        let path = [[0.0, 0.0], [1.0, 0.0], [0.995, 0.0], [1.995, 0.0]];
        let u = [[10.0, 0.0], [-0.05, 0.0], [10.0, 0.0]];
        let m = Motion::from_run(&u, &path, &[], [10.0, 0.0], DT, 0.4);
        assert_eq!(m.heading_change_per_m, Some(0.0), "{m:?}");
        assert!(close(m.path_length, 2.005));
    }

    #[test]
    fn stop_and_go_accelerations_percentile_jerk_and_stall() {
        // 20 steps: 0.4 m/s for 7 (k = 0..6), stop for 7 (k = 7..13), 1 m/s for 6 (k = 14..19),
        // goal 100 m ahead. a_0 = 0.4/0.1 = 4, a_7 = 4, a_14 = 10, the other 17 zero: mean
        // 18/20 = 0.9; p95 = the ⌈19⌉ = 19th smallest of (0 ×17, 4, 4, 10) = 4; max 10.
        // Jerk (k = 0..18, 19 terms, /0.01): k = 0: |0.4 − 0.8 + 0| = 0.4 → 40; k = 6:
        // |0 − 0.8 + 0.4| → 40; k = 7: |0 − 0 + 0.4| → 40; k = 13: |1 − 0 + 0| → 100; k = 14:
        // |1 − 2 + 0| → 100: mean 320/19. Stalled: the 7 stopped steps of 20, 0.35.
        let mut u = vec![[0.4, 0.0]; 7];
        u.extend(vec![[0.0, 0.0]; 7]);
        u.extend(vec![[1.0, 0.0]; 6]);
        let path = integrate([0.0, 0.0], &u);
        let m = Motion::from_run(&u, &path, &[], [100.0, 0.0], DT, 0.4);
        assert!(close(m.accel_mean, 0.9), "{m:?}");
        assert!(close(m.accel_p95, 4.0), "{m:?}");
        assert!(close(m.accel_max, 10.0), "{m:?}");
        assert!(close(m.jerk_mean, 320.0 / 19.0), "{m:?}");
        assert!(close(m.stalled_fraction, 0.35), "{m:?}");
        // 0.7·0.4 + 0.6·1 = 0.88 m straight ahead.
        assert!(close(m.path_length, 0.88) && close(m.path_efficiency.unwrap(), 1.0));
    }

    #[test]
    fn a_robot_that_never_moves() {
        // At rest for 5 steps 3 m from the goal: every step stalled, no acceleration, no
        // length (so no heading change and no efficiency). At rest on the goal: not stalled,
        // reached at t = 0.
        let u = vec![[0.0, 0.0]; 5];
        let path = vec![[0.0, 0.0]; 6];
        let m = Motion::from_run(&u, &path, &[], [3.0, 0.0], DT, 0.4);
        assert_eq!(m.stalled_fraction, 1.0);
        assert_eq!((m.accel_mean, m.accel_max, m.jerk_mean), (0.0, 0.0, 0.0));
        assert_eq!((m.heading_change_per_m, m.path_efficiency), (None, None));
        assert!(!m.goal_reached);
        let at_goal = Motion::from_run(&u, &path, &[], [0.2, 0.0], DT, 0.4);
        assert_eq!(at_goal.stalled_fraction, 0.0);
        assert_eq!(at_goal.time_to_goal, Some(0.0));
        assert_eq!(at_goal.invalid(), None);
    }

    #[test]
    fn personal_space_intrusions_by_the_nearest_pedestrian() {
        // Robot at rest at the origin, 5 checks. Nearest: 0.3 m (intimate and personal),
        // 1.0 m (personal), nobody, 0.44 m of two (intimate), exactly 1.2 m (neither: not
        // closer): intimate 2/5, personal 3/5. Everyone stands: no collision course at
        // r_c = 0.2 m.
        let u = vec![[0.0, 0.0]; 4];
        let path = vec![[0.0, 0.0]; 5];
        let still = |x: f64, y: f64| [x, y, 0.0, 0.0];
        let peds = vec![
            vec![still(0.3, 0.0)],
            vec![still(1.0, 0.0)],
            vec![],
            vec![still(2.0, 0.0), still(0.0, 0.44)],
            vec![still(1.2, 0.0)],
        ];
        let m = Motion::from_run(&u, &path, &peds, [9.0, 0.0], DT, 0.2);
        assert!(close(m.intimate_fraction, 0.4), "{m:?}");
        assert!(close(m.personal_fraction, 0.6), "{m:?}");
        assert_eq!(m.min_ttc, None);
    }

    #[test]
    fn time_to_collision_of_a_head_on_pedestrian() {
        // Robot at the origin at 1 m/s east, pedestrian 5 m ahead at 1 m/s west: the gap
        // 5 − 2t reaches r_c = 0.4 at t = 4.6/2 = 2.3 s.
        let u = [[1.0, 0.0]];
        let path = integrate([0.0, 0.0], &u);
        let head_on = vec![vec![[5.0, 0.0, -1.0, 0.0]], vec![]];
        let m = Motion::from_run(&u, &path, &head_on, [9.0, 0.0], DT, 0.4);
        assert!(close(m.min_ttc.unwrap(), 2.3), "{m:?}");
        // 0.3 m to the side: (5 − 2t)² + 0.09 = 0.16, t = (5 − √0.07)/2.
        let t = time_to_collision([5.0, 0.3], [-2.0, 0.0], 0.4).unwrap();
        assert!(close(t, (5.0 - 0.07f64.sqrt()) / 2.0), "{t}");
        // 0.5 m to the side passes wide; walking away never meets; inside r_c is 0.
        assert_eq!(time_to_collision([5.0, 0.5], [-2.0, 0.0], 0.4), None);
        assert_eq!(time_to_collision([5.0, 0.0], [1.0, 0.0], 0.4), None);
        assert_eq!(time_to_collision([0.3, 0.0], [1.0, 0.0], 0.4), Some(0.0));
        // The smallest over checks and pedestrians: a second, nearer head-on pedestrian
        // (3 m: (3 − 0.4)/2 = 1.3 s) wins; the last check (no control) is not counted.
        let two = vec![
            vec![[5.0, 0.0, -1.0, 0.0], [3.0, 0.0, -1.0, 0.0]],
            vec![[0.1, 0.0, -1.0, 0.0]],
        ];
        let m = Motion::from_run(&u, &path, &two, [9.0, 0.0], DT, 0.4);
        assert!(close(m.min_ttc.unwrap(), 1.3), "{m:?}");
    }

    #[test]
    fn angles_wrap_into_the_half_open_interval() {
        let pi = std::f64::consts::PI;
        assert!(close(wrap_angle(1.5 * pi), -0.5 * pi));
        assert!(close(wrap_angle(-1.5 * pi), 0.5 * pi));
        assert!(close(wrap_angle(-pi), pi));
        assert!(close(wrap_angle(0.25), 0.25));
    }

    #[test]
    fn records_that_cannot_be_right_are_named() {
        let u = vec![[1.0, 0.0]; 10];
        let path = integrate([0.0, 0.0], &u);
        let good = Motion::from_run(&u, &path, &[], [5.0, 0.0], DT, 0.4);
        assert_eq!(good.invalid(), None);
        let field = |m: Motion| m.invalid().map(|(f, _)| f);
        let bad = Motion {
            accel_max: f64::NAN,
            ..good.clone()
        };
        assert_eq!(field(bad), Some("motion.accel_max"));
        let bad = Motion {
            path_efficiency: Some(1.2),
            ..good.clone()
        };
        assert_eq!(field(bad), Some("motion.path_efficiency"));
        let bad = Motion {
            intimate_fraction: -0.1,
            ..good.clone()
        };
        assert_eq!(field(bad), Some("motion.intimate_fraction"));
        let bad = Motion {
            time_to_goal: Some(3.0),
            ..good
        };
        assert_eq!(
            field(bad),
            Some("motion.time_to_goal"),
            "a time without the goal"
        );
    }

    #[test]
    fn the_summary_averages_what_each_run_has() {
        // Two runs by hand: one reaches the goal at 4 s with a TTC of 2 s, one does neither.
        let a = Motion {
            accel_mean: 1.0,
            accel_p95: 3.0,
            accel_max: 5.0,
            jerk_mean: 10.0,
            heading_change_per_m: Some(0.2),
            path_length: 8.0,
            path_efficiency: Some(0.9),
            goal_reached: true,
            time_to_goal: Some(4.0),
            stalled_fraction: 0.1,
            intimate_fraction: 0.0,
            personal_fraction: 0.2,
            min_ttc: Some(2.0),
        };
        let b = Motion {
            accel_mean: 3.0,
            accel_max: 7.0,
            heading_change_per_m: None,
            path_length: 0.0,
            path_efficiency: None,
            goal_reached: false,
            time_to_goal: None,
            min_ttc: None,
            personal_fraction: 0.4,
            ..a.clone()
        };
        let s = MotionSummary::of(&[&a, &b]);
        assert_eq!(s.runs, 2);
        assert_eq!(s.accel_mean, Some(2.0));
        assert_eq!(s.accel_max, Some(7.0), "the largest, not the mean");
        assert_eq!(
            s.heading_change_per_m,
            Some(0.2),
            "over the runs that moved"
        );
        assert_eq!(s.path_length, Some(4.0));
        assert_eq!(s.goal_reached_pct, Some(50.0));
        assert_eq!(s.time_to_goal, Some(4.0), "over the runs that reached it");
        assert!(close(s.personal_fraction.unwrap(), 0.3));
        assert_eq!((s.min_ttc, s.ttc_runs), (Some(2.0), 1));
        let none = MotionSummary::of(&[]);
        assert_eq!(none, MotionSummary::default());
        assert!(none.accel_mean.is_none() && none.goal_reached_pct.is_none());
    }
}
