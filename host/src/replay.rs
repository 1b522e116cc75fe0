//! Scene replay: recorded pedestrians, non-reactive, between grid steps by linear interpolation
//! (default) or zero-order hold (the reference code's choice).
//!
//! Simulation time `t` (s, `0` at the run's start) maps to the file's grid coordinate
//! `s = start + t / row_dt`. With the paper's clock `row_dt = 0.4 s` for every file; the
//! physically consistent clock for `biwi_eth` is `row_dt = 0.4 · 5/3 s` (a 10-frame row step is
//! about 0.667 s there, see the data README, quirk 1), set through [`Clock::time_scale`].

use crate::data::Track;

/// How positions between grid steps are obtained.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Interpolation {
    /// Linear interpolation between the two neighbouring rows (default).
    #[default]
    Linear,
    /// Zero-order hold: the last row at or before `t` (reference code, DESIGN ref. §1.4).
    ZeroOrderHold,
}

/// The replay clock: seconds of simulation per grid step of the file.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Clock {
    /// Nominal row step (s): 0.4 for the Trajectron++ files.
    pub nominal_dt: f64,
    /// Factor on the nominal step: 1 = the paper's clock; 5/3 = the physically consistent
    /// clock of `biwi_eth` (10 frames at 15 fps effective).
    pub time_scale: f64,
}

impl Default for Clock {
    fn default() -> Self {
        Self {
            nominal_dt: 0.4,
            time_scale: 1.0,
        }
    }
}

impl Clock {
    /// The physically consistent ETH clock: `time_scale = 5/3`.
    pub const ETH_PHYSICAL_SCALE: f64 = 5.0 / 3.0;

    /// Seconds per grid step.
    pub fn row_dt(&self) -> f64 {
        self.nominal_dt * self.time_scale
    }
}

/// Tolerance (in grid steps) for deciding that a time lies on a row (about 0.4 µs).
const EPS: f64 = 1e-6;

/// A replayed crowd.
#[derive(Clone, Debug)]
pub struct Crowd {
    tracks: Vec<Track>,
    /// The grid step shown at `t = 0`.
    pub start: i64,
    /// The replay clock.
    pub clock: Clock,
    /// The interpolation rule.
    pub interpolation: Interpolation,
}

impl Crowd {
    /// A crowd from tracks; `t = 0` shows grid step `start`.
    pub fn new(tracks: Vec<Track>, start: i64, clock: Clock, interpolation: Interpolation) -> Self {
        Self {
            tracks,
            start,
            clock,
            interpolation,
        }
    }

    /// All tracks.
    pub fn tracks(&self) -> &[Track] {
        &self.tracks
    }

    /// Adds a track (a reactive crowd's record grows this way); returns its index.
    pub fn add_track(&mut self, track: Track) -> usize {
        self.tracks.push(track);
        self.tracks.len() - 1
    }

    /// Appends `point` to track `index` (its next grid step); an index out of range is
    /// ignored.
    pub fn extend_track(&mut self, index: usize, point: [f64; 2]) {
        if let Some(t) = self.tracks.get_mut(index) {
            t.points.push(point);
        }
    }

    /// Grid coordinate of simulation time `t`.
    pub fn grid(&self, t: f64) -> f64 {
        self.start as f64 + t / self.clock.row_dt()
    }

    /// Position of `track` at simulation time `t`, or `None` when its track does not cover `t`.
    pub fn track_position(&self, track: &Track, t: f64) -> Option<[f64; 2]> {
        let s = self.grid(t) - track.first as f64;
        let n = track.points.len();
        if s < -EPS || s > (n - 1) as f64 + EPS {
            // ZOH holds the last row until the next grid step.
            if self.interpolation == Interpolation::ZeroOrderHold && s >= -EPS && s < n as f64 - EPS
            {
                return Some(track.points[n - 1]);
            }
            return None;
        }
        let s = s.clamp(0.0, (n - 1) as f64);
        let j = (s + EPS).floor() as usize;
        let j = j.min(n - 1);
        match self.interpolation {
            Interpolation::ZeroOrderHold => Some(track.points[j]),
            Interpolation::Linear => {
                if j + 1 >= n {
                    return Some(track.points[n - 1]);
                }
                let w = (s - j as f64).max(0.0);
                let (a, b) = (track.points[j], track.points[j + 1]);
                Some([a[0] + w * (b[0] - a[0]), a[1] + w * (b[1] - a[1])])
            }
        }
    }

    /// Every pedestrian present at `t`, as `(id, position)`, sorted by id.
    pub fn present(&self, t: f64) -> Vec<(u32, [f64; 2])> {
        let mut out: Vec<(u32, [f64; 2])> = self
            .tracks
            .iter()
            .filter_map(|tr| self.track_position(tr, t).map(|p| (tr.id, p)))
            .collect();
        out.sort_by_key(|(id, _)| *id);
        out.dedup_by_key(|(id, _)| *id);
        out
    }

    /// The state of each pedestrian of `present` ([`Crowd::present`] at `t`), in its order:
    /// `(id, [x, y, vx, vy])`, the velocity from its displacement over the last `dt`, zero
    /// when it was not present at `t − dt`. Forecast queries take their neighbours from it
    /// ([`crate::predict::Query::neighbours`]).
    pub fn states(&self, present: &[(u32, [f64; 2])], t: f64, dt: f64) -> Vec<(u32, [f64; 4])> {
        present
            .iter()
            .map(|&(id, p)| {
                let v = self
                    .position(id, t - dt)
                    .map_or([0.0; 2], |q| [(p[0] - q[0]) / dt, (p[1] - q[1]) / dt]);
                (id, [p[0], p[1], v[0], v[1]])
            })
            .collect()
    }

    /// Position of pedestrian `id` at `t`, if present.
    pub fn position(&self, id: u32, t: f64) -> Option<[f64; 2]> {
        self.tracks
            .iter()
            .filter(|tr| tr.id == id)
            .find_map(|tr| self.track_position(tr, t))
    }

    /// What a forecaster observes of pedestrian `id` at time `t`: `now` (its position at `t`),
    /// then its positions at `t − j·dt`, `j = 1 … n − 1`, newest first, as long as it was
    /// present (the first gap ends the history).
    pub fn history(&self, id: u32, now: [f64; 2], t: f64, dt: f64, n: usize) -> Vec<[f64; 2]> {
        let mut history = Vec::with_capacity(n.max(1));
        history.push(now);
        for j in 1..n {
            match self.position(id, t - j as f64 * dt) {
                Some(p) => history.push(p),
                None => break,
            }
        }
        history
    }

    /// Tracks overlapping `[t0, t1]`, sampled every `dt` (for plotting).
    pub fn sampled_tracks(&self, t0: f64, t1: f64, dt: f64) -> Vec<(u32, Vec<[f64; 2]>)> {
        let n = ((t1 - t0) / dt).round() as usize;
        let mut out = Vec::new();
        for tr in &self.tracks {
            let pts: Vec<[f64; 2]> = (0..=n)
                .filter_map(|k| self.track_position(tr, t0 + k as f64 * dt))
                .collect();
            if !pts.is_empty() {
                out.push((tr.id, pts));
            }
        }
        out
    }
}
