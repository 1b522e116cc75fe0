//! The neural forecaster's inputs (eqs. N1, N2): a pedestrian's observed past and the people
//! around it in its own frame, computed the same way for training windows and for queries; and
//! the training windows of a set of recordings.

use crate::data::Track;
use crate::learned::{FrameStates, frame_states, heading, neighbours_at, velocity_of};

use super::{
    EGO, FLOOR_SPEED, HORIZON, NB_FEAT, NEIGHBOURS, PAST, POSITION_SCALE, RADIUS, SCALE_FLOOR,
    SLOTS,
};
use crate::learned::DT;

/// The pedestrian frame of a query: origin `p0`, unit heading `u` (eq. F1 of the learned
/// forecaster), and the length scale `σ` and the stride of eq. N1.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frame {
    /// The current position (m).
    pub p0: [f64; 2],
    /// The unit heading: the local x axis.
    pub u: [f64; 2],
    /// `σ = max(s·Δt, SCALE_FLOOR)` (m): the unit of the network's history input and output.
    pub sigma: f64,
    /// `s·Δt` (m): the constant-velocity step along the heading.
    pub stride: f64,
}

impl Frame {
    /// World position `q` in the local frame.
    pub fn to_local(&self, q: [f64; 2]) -> [f64; 2] {
        let d = [q[0] - self.p0[0], q[1] - self.p0[1]];
        [
            self.u[0] * d[0] + self.u[1] * d[1],
            -self.u[1] * d[0] + self.u[0] * d[1],
        ]
    }

    /// Local position `l` in the world frame.
    pub fn to_world(&self, l: [f64; 2]) -> [f64; 2] {
        [
            self.p0[0] + self.u[0] * l[0] - self.u[1] * l[1],
            self.p0[1] + self.u[1] * l[0] + self.u[0] * l[1],
        ]
    }
}

/// One pedestrian's network input: `ego` (eq. N1), the neighbour slots `nb` (eq. N2; slot 0 is
/// the "nobody" slot) and the attention mask (`0` for a slot in use, `MASKED` for an empty one).
#[derive(Clone, Debug, PartialEq)]
pub struct Input {
    /// Eq. N1.
    pub ego: [f32; EGO],
    /// Eq. N2, `SLOTS × NB_FEAT`.
    pub nb: [[f32; NB_FEAT]; SLOTS],
    /// Additive attention mask per slot.
    pub mask: [f32; SLOTS],
    /// The frame the input is expressed in.
    pub frame: Frame,
}

/// The additive attention mask of an empty neighbour slot: its softmax weight is 0.
pub const MASKED: f32 = -1e9;

/// The input for `history` (newest first, non-empty; at most [`PAST`] + 1 positions are used)
/// with `neighbours` (`[x, y, vx, vy]`, the pedestrian itself excluded). `u` is the heading;
/// `None` takes it from the history ([`heading`]), and a history of one position (no heading)
/// must be given one (a random direction: the network learns such windows in random frames).
///
/// Eq. N1, with `s = |p₀ − p₋₁|/Δt` (0 for one position), `L` the observed positions:
/// ```text
/// σ = max(s·Δt, σ_min),  ego = ( (local(p₋ⱼ)/σ · [j < L])_{j=1…7},  ([j < L])_{j=1…7} )
/// ```
/// There is no speed feature: above `σ_min/Δt` the input is the same for a walk and the same
/// walk `c` times as fast, and the output (eq. N6) scales with it, so a scene whose clock
/// runs fast (ETH) is forecast as its walks' shapes say (module docs of [`super`]).
/// Eq. N2, for the [`NEIGHBOURS`] nearest others within [`RADIUS`], nearest first, with
/// `Δv = v_n − v` and `d` the distance:
/// ```text
/// nb = ( local(p_n)/2 m,  (u·Δv, u⊥·Δv)/max(s, 0.3 m/s),  d/R,  0 ),   slot 0 = (0, 0, 0, 0, 0, 1)
/// ```
pub fn input(history: &[[f64; 2]], neighbours: &[[f64; 4]], u: Option<[f64; 2]>) -> Input {
    let p0 = history[0];
    let len = history.len().min(PAST + 1);
    let u = u.unwrap_or_else(|| heading(&history[..len]));
    let v = velocity_of(history);
    let s = (v[0] * v[0] + v[1] * v[1]).sqrt();
    let stride = s * DT;
    let frame = Frame {
        p0,
        u,
        sigma: stride.max(SCALE_FLOOR),
        stride,
    };
    let mut ego = [0f32; EGO];
    for j in 1..len {
        let l = frame.to_local(history[j]);
        ego[2 * (j - 1)] = (l[0] / frame.sigma) as f32;
        ego[2 * (j - 1) + 1] = (l[1] / frame.sigma) as f32;
        ego[2 * PAST + j - 1] = 1.0;
    }
    let mut near: Vec<(f64, &[f64; 4])> = neighbours
        .iter()
        .filter_map(|n| {
            let d2 = (n[0] - p0[0]).powi(2) + (n[1] - p0[1]).powi(2);
            (d2 <= RADIUS * RADIUS).then_some((d2, n))
        })
        .collect();
    near.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut nb = [[0f32; NB_FEAT]; SLOTS];
    let mut mask = [MASKED; SLOTS];
    nb[0][NB_FEAT - 1] = 1.0;
    mask[0] = 0.0;
    let vs = s.max(FLOOR_SPEED);
    for (slot, (d2, n)) in near.iter().take(NEIGHBOURS).enumerate() {
        let l = frame.to_local([n[0], n[1]]);
        let dv = [(n[2] - v[0]) / vs, (n[3] - v[1]) / vs];
        nb[slot + 1] = [
            (l[0] / POSITION_SCALE) as f32,
            (l[1] / POSITION_SCALE) as f32,
            (u[0] * dv[0] + u[1] * dv[1]) as f32,
            (-u[1] * dv[0] + u[0] * dv[1]) as f32,
            (d2.sqrt() / RADIUS) as f32,
            0.0,
        ];
        mask[slot + 1] = 0.0;
    }
    Input {
        ego,
        nb,
        mask,
        frame,
    }
}

/// Training windows in the arrays the network reads: per window its [`Input`] (without the
/// frame), `σ`, the stride and the recorded future in the local frame (m).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Windows {
    /// `n × EGO`.
    pub ego: Vec<f32>,
    /// `n × SLOTS × NB_FEAT`.
    pub nb: Vec<f32>,
    /// `n × SLOTS`.
    pub mask: Vec<f32>,
    /// `n`: `σ` (m).
    pub sigma: Vec<f32>,
    /// `n`: the stride `s·Δt` (m).
    pub stride: Vec<f32>,
    /// `n × HORIZON × 2`: the future in the local frame (m).
    pub future: Vec<f32>,
    /// `n`: observed positions `L` (1 … 8).
    pub hist_len: Vec<u8>,
}

impl Windows {
    /// Number of windows.
    pub fn len(&self) -> usize {
        self.sigma.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.sigma.is_empty()
    }

    fn push(&mut self, x: &Input, future: &[[f64; 2]], len: usize) {
        self.ego.extend_from_slice(&x.ego);
        for s in &x.nb {
            self.nb.extend_from_slice(s);
        }
        self.mask.extend_from_slice(&x.mask);
        self.sigma.push(x.frame.sigma as f32);
        self.stride.push(x.frame.stride as f32);
        for p in future {
            let l = x.frame.to_local(*p);
            self.future.extend([l[0] as f32, l[1] as f32]);
        }
        self.hist_len.push(len as u8);
    }
}

/// Every window of `sets` (recordings, each a list of tracks): each position of a track with
/// [`HORIZON`] recorded positions after it, its history the up to 8 positions before it
/// (newest first, every length from 1), its neighbours the others in the same recording at
/// that row ([`frame_states`]). A window of one position gets a random heading from `angle`
/// (called once per such window, in order: the angle in radians).
pub fn windows(sets: &[(String, Vec<Track>)], mut angle: impl FnMut() -> f64) -> Windows {
    let mut out = Windows::default();
    for (_, tracks) in sets {
        let states: FrameStates = frame_states(tracks);
        for tr in tracks {
            let p = &tr.points;
            if p.len() <= HORIZON {
                continue;
            }
            for i in 0..p.len() - HORIZON {
                let len = (i + 1).min(PAST + 1);
                let history: Vec<[f64; 2]> = (0..len).map(|j| p[i - j]).collect();
                let nbs = neighbours_at(&states, tr.first + i as i64, tr.id);
                let u = (len == 1).then(|| {
                    let a = angle();
                    [a.cos(), a.sin()]
                });
                let x = input(&history, &nbs, u);
                out.push(&x, &p[i + 1..=i + HORIZON], len);
            }
        }
    }
    out
}

/// One window's inputs and future as [`Windows`] stores them, rescaled in place as if every
/// position had been scaled by `c` about the pedestrian's (the training's speed augmentation:
/// the same walk `c` times as fast per 0.4 s step). Equal, up to rounding, to [`input`] of the
/// scaled positions while no neighbour crosses [`RADIUS`] and the stride stays above or below
/// the floor of `σ` together; neighbours are kept as they are ranked.
pub fn rescale(
    ego: &mut [f32],
    nb: &mut [f32],
    mask: &[f32],
    sigma: &mut f32,
    stride: &mut f32,
    future: &mut [f32],
    c: f32,
) {
    let new_stride = *stride * c;
    let new_sigma = new_stride.max(SCALE_FLOOR as f32);
    let k = *sigma * c / new_sigma;
    for v in &mut ego[..2 * PAST] {
        *v *= k;
    }
    let s = f64::from(*stride) / DT;
    let old_vs = s.max(FLOOR_SPEED);
    let new_vs = (s * f64::from(c)).max(FLOOR_SPEED);
    let kv = (f64::from(c) * old_vs / new_vs) as f32;
    for (slot, f) in nb.chunks_exact_mut(NB_FEAT).enumerate() {
        if slot == 0 || mask[slot] != 0.0 {
            continue;
        }
        f[0] *= c;
        f[1] *= c;
        f[2] *= kv;
        f[3] *= kv;
        f[4] *= c;
    }
    for v in future.iter_mut() {
        *v *= c;
    }
    *sigma = new_sigma;
    *stride = new_stride;
}
