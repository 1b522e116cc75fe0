//! The learned forecaster's features: the pedestrian frame of eq. F1, the lags and scales of
//! the history feature (eqs. F2, F2', F3) and the nearest neighbour's feature (eq. F5), and the
//! crowd states the neighbours come from.

use crate::data::Track;

use super::{Config, DT, STILL};

/// The pedestrian frame of eq. F1 for a history (newest first): the unit heading `u`.
pub fn heading(history: &[[f64; 2]]) -> [f64; 2] {
    let p0 = history[0];
    for q in history.iter().skip(1) {
        let d = [p0[0] - q[0], p0[1] - q[1]];
        let n = (d[0] * d[0] + d[1] * d[1]).sqrt();
        if n > STILL {
            return [d[0] / n, d[1] / n];
        }
    }
    [1.0, 0.0]
}

pub(super) fn to_local(u: [f64; 2], p0: [f64; 2], q: [f64; 2]) -> [f64; 2] {
    let d = [q[0] - p0[0], q[1] - p0[1]];
    [u[0] * d[0] + u[1] * d[1], -u[1] * d[0] + u[0] * d[1]]
}

pub(super) fn to_world(u: [f64; 2], p0: [f64; 2], l: [f64; 2]) -> [f64; 2] {
    [
        p0[0] + u[0] * l[0] - u[1] * l[1],
        p0[1] + u[1] * l[0] + u[0] * l[1],
    ]
}

/// The current velocity of a history (newest first), `(p₀ − p₋₁)/Δt`; zero for a history of
/// one position.
pub fn velocity_of(history: &[[f64; 2]]) -> [f64; 2] {
    match history {
        [a, b, ..] => [(a[0] - b[0]) / DT, (a[1] - b[1]) / DT],
        _ => [0.0; 2],
    }
}

pub(super) fn speed_of(history: &[[f64; 2]]) -> f64 {
    match history {
        [a, b, ..] => ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt() / DT,
        _ => 0.0,
    }
}

/// Features of the nearest neighbour per window (eq. F5).
pub const SOCIAL: usize = 4;
/// Eq. F5: only a neighbour within this distance (m) counts.
pub const SOCIAL_RADIUS: f64 = 4.0;
/// Eq. F5: the position scale (m).
pub const SOCIAL_POSITION_SCALE: f64 = 2.0;
/// Eq. F5: the floor of the velocity scale (m/s).
pub const SOCIAL_SPEED_FLOOR: f64 = 0.3;

/// Eq. F5, the nearest other pedestrian within [`SOCIAL_RADIUS`] of the query, in the query's
/// frame (F1, heading `u`), with `Δv = v_n − v` its velocity relative to the query's
/// (`v = (p₀ − p₋₁)/Δt`, zero for a history of one):
///
/// ```text
/// n = ( local(p_n)/2 m,  (u·Δv, u⊥·Δv) / max(|v|, 0.3 m/s) )
/// ```
///
/// The velocity is relative to the query's own speed, as the shape features of F2' are, so it
/// transfers between scenes whose clocks differ. With no one in range, `n = (R/2 m, 0, 0, 0)`:
/// a neighbour at the edge of the range, straight ahead, walking alongside, the least
/// constraining one there is. `neighbours` are `[x, y, vx, vy]` (the query itself excluded).
pub fn social_feature(u: [f64; 2], history: &[[f64; 2]], neighbours: &[[f64; 4]]) -> [f64; SOCIAL] {
    let p0 = history[0];
    let v = velocity_of(history);
    let mut best: Option<(f64, &[f64; 4])> = None;
    for n in neighbours {
        let d2 = (n[0] - p0[0]).powi(2) + (n[1] - p0[1]).powi(2);
        if d2 <= SOCIAL_RADIUS * SOCIAL_RADIUS && best.is_none_or(|(b, _)| d2 < b) {
            best = Some((d2, n));
        }
    }
    match best {
        None => [SOCIAL_RADIUS / SOCIAL_POSITION_SCALE, 0.0, 0.0, 0.0],
        Some((_, n)) => {
            let l = to_local(u, p0, [n[0], n[1]]);
            let scale = (v[0] * v[0] + v[1] * v[1]).sqrt().max(SOCIAL_SPEED_FLOOR);
            let dv = [(n[2] - v[0]) / scale, (n[3] - v[1]) / scale];
            [
                l[0] / SOCIAL_POSITION_SCALE,
                l[1] / SOCIAL_POSITION_SCALE,
                u[0] * dv[0] + u[1] * dv[1],
                -u[1] * dv[0] + u[0] * dv[1],
            ]
        }
    }
}

/// The pedestrians of one recording at each grid step: `step → [(id, [x, y, vx, vy])]`.
pub type FrameStates = std::collections::BTreeMap<i64, Vec<(u32, [f64; 4])>>;

/// The [`FrameStates`] of one recording, the velocity from the previous row of the track (zero
/// at its first row): the neighbours that training windows and benchmark queries see
/// ([`neighbours_at`]).
pub fn frame_states(tracks: &[Track]) -> FrameStates {
    let mut m = FrameStates::new();
    for tr in tracks {
        for (i, p) in tr.points.iter().enumerate() {
            let v = match i.checked_sub(1) {
                Some(j) => velocity_of(&[*p, tr.points[j]]),
                None => [0.0; 2],
            };
            m.entry(tr.first + i as i64)
                .or_default()
                .push((tr.id, [p[0], p[1], v[0], v[1]]));
        }
    }
    m
}

/// The neighbours of pedestrian `id` at grid step `step`: everyone else in [`frame_states`].
pub fn neighbours_at(states: &FrameStates, step: i64, id: u32) -> Vec<[f64; 4]> {
    states
        .get(&step)
        .map_or_else(Vec::new, |v| crate::predict::neighbours_of(v, id))
}

/// Past positions compared (`j` of eq. F2): a subset of `1 … 7`, which keeps the k-d trees at
/// ≤ 8 dimensions (fast) while still seeing the whole 2.8 s history.
pub const LAGS: [usize; 4] = [1, 2, 4, 7];

/// The lags available with `len` observed positions (`j < len`).
pub(super) fn lags_for(len: usize) -> &'static [usize] {
    let n = LAGS.iter().take_while(|&&j| j < len).count();
    &LAGS[..n]
}

/// Slowest speed (m/s) for which a speed ratio is applied (eq. F3).
pub const RATIO_MIN_SPEED: f64 = 0.1;
/// Floor of the normalising displacement `s·Δt` (m) of eq. F2'.
pub const NORM_FLOOR: f64 = 0.04;

/// Eq. F3: the factor on a neighbour's future, `clamp(s_query / s_window, 1/2, 2)` when both
/// move faster than [`RATIO_MIN_SPEED`], else 1.
pub fn speed_ratio(c: &Config, s_query: f64, s_window: f64) -> f64 {
    if c.speed_correct && s_query > RATIO_MIN_SPEED && s_window > RATIO_MIN_SPEED {
        (s_query / s_window).clamp(0.5, 2.0)
    } else {
        1.0
    }
}

/// Eq. F2': the factor on a window's features, `1 / max(s·Δt, 4 cm)` when normalising (the
/// history's shape, not its size, is compared), else 1.
pub fn feature_scale(c: &Config, speed: f64) -> f32 {
    if c.normalize {
        (1.0 / (speed * DT).max(NORM_FLOOR)) as f32
    } else {
        1.0
    }
}
