//! Robot dynamics behind a small trait (DESIGN §1.1): the paper's single integrator and a
//! differential-drive (unicycle) base, both with optional acceleration limits, and [`Plant`],
//! the choice the controller is configured with.
//!
//! Every plant takes a two-component input `u` (a velocity `(u_x, u_y)` for the single
//! integrator, `(v, ω)` for the unicycle) and produces the robot position, which is all the
//! risk constraint and the cost need. Acceleration limits are honoured *by construction*:
//! [`Dynamics::limit`] projects an input sequence so that every increment, the first one from
//! the input applied before it, is within the limit, and the result is within the input bound.

use crate::geom::{Vec2, sqrtf};

/// How the control input of the single integrator is bounded.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum InputBound {
    /// Euclidean norm bound `|u| ≤ u_max` (the paper's).
    Norm(f32),
    /// Per-axis box bound `|u_x|, |u_y| ≤ u_max` (what the reference code does; speed up to
    /// `√2·u_max`).
    Box(f32),
}

impl InputBound {
    /// The bound's `u_max` (m/s).
    pub fn u_max(self) -> f32 {
        match self {
            Self::Norm(m) | Self::Box(m) => m,
        }
    }

    /// Projects `u` onto the admissible set: radial scaling for [`InputBound::Norm`], clamping
    /// each axis for [`InputBound::Box`]. For finite `u` the result is finite and satisfies the
    /// bound exactly as evaluated in `f32` (`u.norm() <= u_max`, resp. `|u_x|, |u_y| <= u_max`).
    #[inline]
    pub fn apply(self, u: Vec2) -> Vec2 {
        match self {
            Self::Norm(m) => shrink_to_norm(u, m),
            Self::Box(m) => Vec2::new(clamp(u.x, -m, m), clamp(u.y, -m, m)),
        }
    }

    /// [`Self::apply`] to `L` inputs `(x[j], y[j])` in place, the same operations lane by lane.
    #[inline]
    pub fn apply_lanes<const L: usize>(self, x: &mut [f32; L], y: &mut [f32; L]) {
        match self {
            Self::Norm(m) => shrink_lanes(x, y, m),
            Self::Box(m) => {
                for j in 0..L {
                    x[j] = clamp(x[j], -m, m);
                    y[j] = clamp(y[j], -m, m);
                }
            }
        }
    }
}

/// `u` scaled radially onto the disc `|u| ≤ m` (the Euclidean projection onto it), with the
/// result's norm `≤ m` as evaluated in `f32`: [`shrink_lanes`] on one lane.
#[inline]
fn shrink_to_norm(u: Vec2, m: f32) -> Vec2 {
    let (mut x, mut y) = ([u.x], [u.y]);
    shrink_lanes(&mut x, &mut y, m);
    Vec2::new(x[0], y[0])
}

/// [`shrink_to_norm`] of `L` vectors `(x[j], y[j])` in place: each lane is kept if
/// `|u|² ≤ fl(m²)` (then `sqrtf(|u|²) ≤ m`, since [`sqrtf`] is correctly rounded and
/// `sqrtf(fl(m²)) = m`, so keeping it is exact), else scaled to `u·(m/√|u|²)` and, where that
/// rounds above the bound, shrunk by `1 − 2⁻²³` until `|u| ≤ m` holds in `f32` (at most four
/// rounds, so a step never loops).
///
/// When a lane lies outside, the scaled vector is computed for every lane and selected: the
/// sampled inputs lie outside the disc at random, so a branch per lane would be mispredicted
/// often, while square roots and divisions side by side pipeline and vectorise. When every lane
/// is inside (always so for a lane alone inside the disc) no square root is taken.
#[inline(always)]
fn shrink_lanes<const L: usize>(x: &mut [f32; L], y: &mut [f32; L], m: f32) {
    let mm = m * m;
    let mut n2 = [0.0f32; L];
    let mut outside = false;
    for j in 0..L {
        n2[j] = x[j] * x[j] + y[j] * y[j];
        outside |= !(n2[j] <= mm);
    }
    if !outside {
        return;
    }
    let mut again = false;
    for j in 0..L {
        // `u·1 = u` exactly, so selecting the factor is selecting the vector (in a form the
        // compiler vectorises, which it does not for a select of the two vectors).
        let f = if n2[j] <= mm { 1.0 } else { m / sqrtf(n2[j]) };
        x[j] *= f;
        y[j] *= f;
        again |= !(x[j] * x[j] + y[j] * y[j] <= mm);
    }
    if !again {
        return;
    }
    // Radial scaling often rounds up by an ulp: every lane takes up to four rounds of
    // "keep if `|u|² ≤ fl(m²)` or `√|u|² ≤ m`, else shrink by `1 − 2⁻²³`", the rounds side by
    // side (`u·1 = u`, so a lane that passed is not changed again).
    for _ in 0..4 {
        let mut any = false;
        for j in 0..L {
            let n = x[j] * x[j] + y[j] * y[j];
            let ok = (n <= mm) | (sqrtf(n) <= m);
            let f = if ok { 1.0 } else { 1.0 - f32::EPSILON };
            x[j] *= f;
            y[j] *= f;
            any |= !ok;
        }
        if !any {
            break;
        }
    }
}

/// The robot's pose: position and heading. The single integrator ignores the heading.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Pose {
    /// Position (m).
    pub position: Vec2,
    /// Heading `θ` (rad, counter-clockwise from the first axis).
    pub heading: f32,
}

impl From<Vec2> for Pose {
    /// The position with heading 0 (all the single integrator needs).
    fn from(position: Vec2) -> Self {
        Self {
            position,
            heading: 0.0,
        }
    }
}

/// A discrete-time planar plant: its state, its input bound, its acceleration limits and its
/// step. The risk constraint and the cost see only [`Dynamics::position`].
pub trait Dynamics {
    /// The plant's state.
    type State: Copy;
    /// Time step `Δt` (s).
    fn dt(&self) -> f32;
    /// The state of a robot at `pose`.
    fn state(&self, pose: Pose) -> Self::State;
    /// The position of a state.
    fn position(&self, s: Self::State) -> Vec2;
    /// Next state `x[k+1] = f(x[k], u[k])` for an admissible input `u[k]`.
    fn step(&self, s: Self::State, u: Vec2) -> Self::State;
    /// Projects `u` onto the input bound.
    fn project(&self, u: Vec2) -> Vec2;
    /// Projects `u` onto the inputs reachable from the previous input `prev` under the
    /// acceleration limit, then onto the input bound (no-op without a limit beyond the bound).
    fn limit_step(&self, prev: Vec2, u: Vec2) -> Vec2;
    /// The sampling standard deviation a CEM starts from, per input axis.
    fn initial_std(&self) -> Vec2;
    /// The world-frame velocity `ṗ` (m/s) that input `u` gives at `pose`.
    fn velocity(&self, pose: Pose, u: Vec2) -> Vec2;

    /// [`Self::limit_step`] of `L` inputs at once, in place: lane `j` is the input
    /// `(x[j], y[j])` limited from the previous input `(px[j], py[j])`. The default calls
    /// [`Self::limit_step`] lane by lane; an override gives the same bits in a form the compiler
    /// vectorises.
    #[inline]
    fn limit_lanes<const L: usize>(
        &self,
        px: &[f32; L],
        py: &[f32; L],
        x: &mut [f32; L],
        y: &mut [f32; L],
    ) {
        for j in 0..L {
            let u = self.limit_step(Vec2::new(px[j], py[j]), Vec2::new(x[j], y[j]));
            x[j] = u.x;
            y[j] = u.y;
        }
    }

    /// Makes `inputs` admissible in place: `u[0]` from `prev`, each `u[k]` from the projected
    /// `u[k−1]` ([`Self::limit_step`]), so every increment respects the acceleration limit.
    fn limit(&self, prev: Vec2, inputs: &mut [Vec2]) {
        let mut last = prev;
        for u in inputs.iter_mut() {
            *u = self.limit_step(last, *u);
            last = *u;
        }
    }
}

/// Single integrator `p[k+1] = p[k] + u[k]·Δt`, `u` a velocity (DESIGN §1.1), with an optional
/// acceleration limit `|u[k] − u[k−1]| ≤ a_max·Δt`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SingleIntegrator {
    /// Time step `Δt` (s); the paper's is 0.1 s.
    pub dt: f32,
    /// Input bound; the paper's is `|u| ≤ 2 m/s`.
    pub bound: InputBound,
    /// Acceleration limit `a_max` (m/s²): `|u[k] − u[k−1]| ≤ a_max·Δt`, `u[−1]` the input
    /// applied at the previous control step. `None` (the paper's plant): unlimited.
    pub accel_max: Option<f32>,
}

impl SingleIntegrator {
    /// The paper's plant: `Δt = 0.1 s`, `|u| ≤ 2 m/s`, no acceleration limit.
    pub const PAPER: Self = Self {
        dt: 0.1,
        bound: InputBound::Norm(2.0),
        accel_max: None,
    };
}

impl Default for SingleIntegrator {
    /// The paper's plant with an acceleration limit of 2 m/s² ([`Self::PAPER`] has none).
    fn default() -> Self {
        Self {
            accel_max: Some(2.0),
            ..Self::PAPER
        }
    }
}

impl Dynamics for SingleIntegrator {
    type State = Vec2;
    fn dt(&self) -> f32 {
        self.dt
    }
    fn state(&self, pose: Pose) -> Vec2 {
        pose.position
    }
    fn position(&self, s: Vec2) -> Vec2 {
        s
    }
    /// `p[k+1] = p[k] + u[k]·Δt`.
    #[inline]
    fn step(&self, p: Vec2, u: Vec2) -> Vec2 {
        p + u * self.dt
    }
    fn project(&self, u: Vec2) -> Vec2 {
        self.bound.apply(u)
    }
    /// `bound(prev + clip(u − prev, a_max·Δt))`, `clip` the radial projection onto the disc.
    /// Both projections are Euclidean projections onto convex sets, so for an admissible `prev`
    /// the result stays within `a_max·Δt` of it (up to `f32` rounding). [`Self::limit_lanes`]
    /// on one lane.
    #[inline]
    fn limit_step(&self, prev: Vec2, u: Vec2) -> Vec2 {
        let (mut x, mut y) = ([u.x], [u.y]);
        self.limit_lanes(&[prev.x], &[prev.y], &mut x, &mut y);
        Vec2::new(x[0], y[0])
    }
    /// [`Self::limit_step`] lane by lane: `bound(prev + clip(u − prev, a_max·Δt))`.
    #[inline]
    fn limit_lanes<const L: usize>(
        &self,
        px: &[f32; L],
        py: &[f32; L],
        x: &mut [f32; L],
        y: &mut [f32; L],
    ) {
        if let Some(a) = self.accel_max {
            let (mut dx, mut dy) = ([0.0f32; L], [0.0f32; L]);
            for j in 0..L {
                dx[j] = x[j] - px[j];
                dy[j] = y[j] - py[j];
            }
            shrink_lanes(&mut dx, &mut dy, a * self.dt);
            for j in 0..L {
                x[j] = px[j] + dx[j];
                y[j] = py[j] + dy[j];
            }
        }
        self.bound.apply_lanes(x, y);
    }
    /// `u_max` on both axes.
    fn initial_std(&self) -> Vec2 {
        let m = self.bound.u_max();
        Vec2::new(m, m)
    }
    fn velocity(&self, _pose: Pose, u: Vec2) -> Vec2 {
        u
    }
}

/// A differential-drive (unicycle) base: state `(x, y, θ)`, input `u = (v, ω)`, forward Euler
/// on the control grid:
///
/// ```text
/// x[k+1] = x[k] + v[k] cos θ[k] Δt,  y[k+1] = y[k] + v[k] sin θ[k] Δt,  θ[k+1] = θ[k] + ω[k] Δt
/// ```
///
/// with `v_min ≤ v ≤ v_max`, `|ω| ≤ ω_max`, and optional limits `|v[k] − v[k−1]| ≤ a_max Δt`,
/// `|ω[k] − ω[k−1]| ≤ α_max Δt` (the bounds of Nav2's `DiffDrive` motion model).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DiffDrive {
    /// Time step `Δt` (s).
    pub dt: f32,
    /// Largest forward speed `v_max > 0` (m/s).
    pub v_max: f32,
    /// Smallest speed `v_min ≤ 0` (m/s; negative: reversing allowed).
    pub v_min: f32,
    /// Largest turn rate `ω_max > 0` (rad/s).
    pub omega_max: f32,
    /// Linear acceleration limit `a_max` (m/s²); `None`: unlimited.
    pub accel_max: Option<f32>,
    /// Angular acceleration limit `α_max` (rad/s²); `None`: unlimited.
    pub alpha_max: Option<f32>,
}

impl Default for DiffDrive {
    /// `Δt = 0.1 s`, `v ∈ [−0.35, 2] m/s` (the single integrator's 2 m/s forward; Nav2 MPPI's
    /// default `vx_min`), `|ω| ≤ 1.9 rad/s`, `a_max = 2 m/s²`, `α_max = 3.5 rad/s²` (Nav2
    /// MPPI's `wz_max`, `az_max`).
    fn default() -> Self {
        Self {
            dt: 0.1,
            v_max: 2.0,
            v_min: -0.35,
            omega_max: 1.9,
            accel_max: Some(2.0),
            alpha_max: Some(3.5),
        }
    }
}

/// `x` clamped to `[lo, hi]` (NaN-free for finite bounds: `fmaxf`/`fminf` drop a NaN `x`).
fn clamp(x: f32, lo: f32, hi: f32) -> f32 {
    libm::fmaxf(lo, libm::fminf(hi, x))
}

/// `prev + clamp(x − prev, ±limit)`, or `x` without a limit.
fn rate_clamp(prev: f32, x: f32, limit: Option<f32>) -> f32 {
    match limit {
        None => x,
        Some(l) => prev + clamp(x - prev, -l, l),
    }
}

impl Dynamics for DiffDrive {
    type State = Pose;
    fn dt(&self) -> f32 {
        self.dt
    }
    fn state(&self, pose: Pose) -> Pose {
        pose
    }
    fn position(&self, s: Pose) -> Vec2 {
        s.position
    }
    /// The forward Euler step of the struct's docs (`libm` `cosf`, `sinf`).
    fn step(&self, s: Pose, u: Vec2) -> Pose {
        let (v, w) = (u.x, u.y);
        Pose {
            position: Vec2::new(
                s.position.x + v * libm::cosf(s.heading) * self.dt,
                s.position.y + v * libm::sinf(s.heading) * self.dt,
            ),
            heading: s.heading + w * self.dt,
        }
    }
    /// `(clamp(v, v_min, v_max), clamp(ω, −ω_max, ω_max))`.
    fn project(&self, u: Vec2) -> Vec2 {
        Vec2::new(
            clamp(u.x, self.v_min, self.v_max),
            clamp(u.y, -self.omega_max, self.omega_max),
        )
    }
    /// Each axis clamped to its rate limit around `prev`, then to its bound; for an admissible
    /// `prev` both clamps keep it within the limit (an interval containing `prev`).
    fn limit_step(&self, prev: Vec2, u: Vec2) -> Vec2 {
        self.project(Vec2::new(
            rate_clamp(prev.x, u.x, self.accel_max.map(|a| a * self.dt)),
            rate_clamp(prev.y, u.y, self.alpha_max.map(|a| a * self.dt)),
        ))
    }
    /// `(v_max, ω_max)`.
    fn initial_std(&self) -> Vec2 {
        Vec2::new(self.v_max, self.omega_max)
    }
    /// `v (cos θ, sin θ)`.
    fn velocity(&self, pose: Pose, u: Vec2) -> Vec2 {
        Vec2::new(
            u.x * libm::cosf(pose.heading),
            u.x * libm::sinf(pose.heading),
        )
    }
}

/// The plant a controller plans for.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Plant {
    /// Holonomic single integrator (the paper's robot).
    SingleIntegrator(SingleIntegrator),
    /// Differential-drive base.
    DiffDrive(DiffDrive),
}

impl Default for Plant {
    /// [`SingleIntegrator::default`] (acceleration-limited).
    fn default() -> Self {
        Self::SingleIntegrator(SingleIntegrator::default())
    }
}

impl Plant {
    /// The paper's plant, [`SingleIntegrator::PAPER`].
    pub const PAPER: Self = Self::SingleIntegrator(SingleIntegrator::PAPER);

    /// Time step `Δt` (s).
    pub fn dt(&self) -> f32 {
        match self {
            Self::SingleIntegrator(p) => p.dt,
            Self::DiffDrive(p) => p.dt,
        }
    }

    /// The single integrator, if that is the plant.
    pub fn single_integrator(&self) -> Option<&SingleIntegrator> {
        match self {
            Self::SingleIntegrator(p) => Some(p),
            Self::DiffDrive(_) => None,
        }
    }

    /// [`Dynamics::project`] of the plant.
    pub fn project(&self, u: Vec2) -> Vec2 {
        match self {
            Self::SingleIntegrator(p) => p.project(u),
            Self::DiffDrive(p) => p.project(u),
        }
    }

    /// [`Dynamics::limit`] of the plant.
    pub fn limit(&self, prev: Vec2, inputs: &mut [Vec2]) {
        match self {
            Self::SingleIntegrator(p) => p.limit(prev, inputs),
            Self::DiffDrive(p) => p.limit(prev, inputs),
        }
    }

    /// A bound on the robot's speed for admissible inputs (m/s), so that
    /// `|p[k+1] − p[k]| ≤ speed_bound·Δt` up to `f32` rounding: `u_max` for the single
    /// integrator's norm bound, `√2·u_max` for its box bound, `max(v_max, −v_min)` for the
    /// unicycle (its step moves `|v|·Δt` along the heading).
    pub fn speed_bound(&self) -> f32 {
        match self {
            Self::SingleIntegrator(p) => match p.bound {
                InputBound::Norm(m) => m,
                InputBound::Box(m) => m * core::f32::consts::SQRT_2,
            },
            Self::DiffDrive(p) => libm::fmaxf(p.v_max, -p.v_min),
        }
    }

    /// [`Dynamics::initial_std`] of the plant.
    pub fn initial_std(&self) -> Vec2 {
        match self {
            Self::SingleIntegrator(p) => p.initial_std(),
            Self::DiffDrive(p) => p.initial_std(),
        }
    }

    /// [`Dynamics::velocity`] of the plant.
    pub fn velocity(&self, pose: Pose, u: Vec2) -> Vec2 {
        match self {
            Self::SingleIntegrator(p) => p.velocity(pose, u),
            Self::DiffDrive(p) => p.velocity(pose, u),
        }
    }

    /// Rolls out `inputs` from `start`; `positions[k]` receives `p[k+1]`
    /// ([`crate::cem::rollout`] on the plant).
    pub fn rollout(&self, start: Pose, inputs: &[Vec2], positions: &mut [Vec2]) {
        match self {
            Self::SingleIntegrator(p) => crate::cem::rollout(p, p.state(start), inputs, positions),
            Self::DiffDrive(p) => crate::cem::rollout(p, p.state(start), inputs, positions),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bounds_project_correctly() {
        let n = InputBound::Norm(2.0);
        let u = n.apply(Vec2::new(3.0, 4.0));
        assert!((u.x - 1.2).abs() < 1e-6 && (u.y - 1.6).abs() < 1e-6);
        assert_eq!(n.apply(Vec2::new(1.0, 1.0)), Vec2::new(1.0, 1.0));
        let b = InputBound::Box(2.0);
        assert_eq!(b.apply(Vec2::new(3.0, -4.0)), Vec2::new(2.0, -2.0));
        assert_eq!(b.apply(Vec2::new(1.5, -0.5)), Vec2::new(1.5, -0.5));
        // Exhaustive-ish sweep: the projected norm never exceeds the bound, even by an ulp.
        let mut seed = 0x1234_5678u32;
        for _ in 0..200_000 {
            seed ^= seed << 13;
            seed ^= seed >> 17;
            seed ^= seed << 5;
            let a = (seed as f32 / u32::MAX as f32) * core::f32::consts::TAU;
            let r = 2.0 + (seed >> 8) as f32 * 1e-5;
            let v = n.apply(Vec2::new(r * libm::cosf(a), r * libm::sinf(a)));
            assert!(v.norm() <= 2.0, "{v:?} has norm {}", v.norm());
        }
        let plant = SingleIntegrator::PAPER;
        assert_eq!(
            plant.step(Vec2::new(1.0, 1.0), Vec2::new(2.0, -1.0)),
            Vec2::new(1.2, 0.9)
        );
    }

    /// Hand-worked: from rest, a request of (2, 0) under a_max·Δt = 0.2 ramps 0.2, 0.4, 0.6;
    /// a reversal from (0.6, 0) to (−2, 0) moves 0.2 back; a sideways request from (0.4, 0)
    /// to (0.4, 1) moves 0.2 along y.
    #[test]
    fn acceleration_limit_ramps_by_a_max_dt() {
        let p = SingleIntegrator::default();
        let mut u = [Vec2::new(2.0, 0.0); 3];
        p.limit(Vec2::ZERO, &mut u);
        for (k, want) in [0.2f32, 0.4, 0.6].iter().enumerate() {
            assert!(
                (u[k].x - want).abs() < 1e-6 && u[k].y == 0.0,
                "{k}: {:?}",
                u[k]
            );
        }
        let back = p.limit_step(Vec2::new(0.6, 0.0), Vec2::new(-2.0, 0.0));
        assert!((back.x - 0.4).abs() < 1e-6 && back.y == 0.0);
        let side = p.limit_step(Vec2::new(0.4, 0.0), Vec2::new(0.4, 1.0));
        assert!((side.x - 0.4).abs() < 1e-6 && (side.y - 0.2).abs() < 1e-6);
        // Without a limit only the bound applies.
        let free = SingleIntegrator::PAPER.limit_step(Vec2::ZERO, Vec2::new(3.0, 4.0));
        assert!((free.x - 1.2).abs() < 1e-6 && (free.y - 1.6).abs() < 1e-6);
    }

    /// Random sequences: every increment of a limited sequence is within `a_max Δt` (+ rounding)
    /// and every input within the bound, for both plants.
    #[test]
    fn limited_sequences_respect_both_limits() {
        let si = SingleIntegrator::default();
        let dd = DiffDrive::default();
        let mut seed = 0x9e37_79b9u32;
        let mut uni = || {
            seed ^= seed << 13;
            seed ^= seed >> 17;
            seed ^= seed << 5;
            (seed as f32 / u32::MAX as f32) * 8.0 - 4.0
        };
        for _ in 0..2000 {
            let mut a = [Vec2::ZERO; 20];
            for u in a.iter_mut() {
                *u = Vec2::new(uni(), uni());
            }
            let mut b = a;
            let prev = si.project(Vec2::new(uni(), uni()));
            si.limit(prev, &mut a);
            let mut last = prev;
            for u in a {
                assert!(u.norm() <= 2.0);
                assert!(
                    (u - last).norm() <= 0.2 * (1.0 + 1e-5),
                    "{u:?} from {last:?}"
                );
                last = u;
            }
            let prev = dd.project(Vec2::new(uni(), uni()));
            dd.limit(prev, &mut b);
            let mut last = prev;
            for u in b {
                assert!(u.x >= -0.35 && u.x <= 2.0 && u.y.abs() <= 1.9);
                assert!((u.x - last.x).abs() <= 0.2 * (1.0 + 1e-5));
                assert!((u.y - last.y).abs() <= 0.35 * (1.0 + 1e-5));
                last = u;
            }
        }
    }

    /// Unicycle steps against the closed form: heading 0 at v = 1 moves 0.1 along x; heading
    /// π/2 moves along y; ω = 1 for ten steps turns by 1 rad.
    #[test]
    fn unicycle_steps_match_the_closed_form() {
        let dd = DiffDrive::default();
        let s = dd.step(Pose::default(), Vec2::new(1.0, 0.0));
        assert!((s.position.x - 0.1).abs() < 1e-7 && s.position.y == 0.0);
        let up = Pose {
            position: Vec2::ZERO,
            heading: core::f32::consts::FRAC_PI_2,
        };
        let s = dd.step(up, Vec2::new(2.0, 0.0));
        assert!(s.position.x.abs() < 1e-7 && (s.position.y - 0.2).abs() < 1e-7);
        let mut s = Pose::default();
        for _ in 0..10 {
            s = dd.step(s, Vec2::new(0.0, 1.0));
        }
        assert!((s.heading - 1.0).abs() < 1e-6 && s.position == Vec2::ZERO);
        // f64 oracle of a curved rollout.
        let (mut x, mut y, mut th) = (0.0f64, 0.0f64, 0.3f64);
        let mut s = Pose {
            position: Vec2::ZERO,
            heading: 0.3,
        };
        for k in 0..30 {
            let (v, w) = (1.5 - 0.03 * k as f64, 0.8 - 0.05 * k as f64);
            x += v * th.cos() * 0.1;
            y += v * th.sin() * 0.1;
            th += w * 0.1;
            s = dd.step(s, Vec2::new(v as f32, w as f32));
        }
        assert!((f64::from(s.position.x) - x).abs() < 1e-5);
        assert!((f64::from(s.position.y) - y).abs() < 1e-5);
        assert!((f64::from(s.heading) - th).abs() < 1e-5);
    }
}
