//! The social force model of D. Helbing and P. Molnár, "Social force model for pedestrian
//! dynamics", Phys. Rev. E 51, 4282 (1995), with the paper's parameter values, as the
//! reference implementation `svenkreiss/socialforce` (`socialforce/simulator.py`,
//! `potentials.py`, `fieldofview.py`) computes it. No maintained Rust crate implements it, so
//! it is this small module.
//!
//! Pedestrian `α` at `r_α` with velocity `v_α`, desired direction `e_α` (toward its goal) and
//! desired speed `v⁰_α`:
//!
//! - driving term (eq. 2): `f⁰_α = (v⁰_α e_α − v_α)/τ_α`;
//! - repulsion from pedestrian `β` (eqs. 3–4): `f_αβ = −∇_{r_αβ} V_αβ(b)`,
//!   `V_αβ(b) = V⁰ e^{−b/σ}`, `r_αβ = r_α − r_β`, with the semi-minor axis `b` of the
//!   ellipse through `α` with foci `r_β` and `r_β + s_β e_β` (where `β` is heading, one
//!   step `s_β = |v_β| Δt` ahead):
//!   `2b = √((|r_αβ| + |r_αβ − s_β e_β|)² − s_β²)`;
//! - its gradient in closed form: with `a = |r_αβ|`, `c = |r_αβ − s_β e_β|`,
//!   `∇b = (a + c)/(4b) · (r_αβ/a + (r_αβ − s_β e_β)/c)`, so
//!   `f_αβ = (V⁰/σ) e^{−b/σ} ∇b` (away from `β`);
//! - perception (eq. 7): a force from behind counts `c` times:
//!   `w = 1` if `e_α · (−f) ≥ |f| cos φ`, else `c`;
//! - motion (eqs. 5–6): `v_α ← v_α + Δt (f⁰_α + Σ_β w f_αβ)`, capped at
//!   `v_max = 1.3 v⁰_α`, then `r_α ← r_α + v_α Δt` (semi-implicit Euler, as the reference).
//!
//! Parameters (Helbing & Molnár 1995, below eq. 7): `τ = 0.5 s`, `V⁰ = 2.1 m²/s²`,
//! `σ = 0.3 m`, `2φ = 200°`, `c = 0.5`, `v_max = 1.3 v⁰`; the step `Δt` of the ellipse is
//! `svenkreiss/socialforce`'s `delta_t = 0.4 s`. Walls (`U⁰`, `R`) are not modelled: the
//! scenarios have none. The robot, when visible, repels like a pedestrian.

use super::{AgentState, CrowdError, clip_speed, positive};

/// The model's parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SocialForceParams {
    /// Relaxation time `τ` (s).
    pub tau: f64,
    /// Repulsion strength `V⁰` (m²/s²).
    pub v0: f64,
    /// Repulsion range `σ` (m).
    pub sigma: f64,
    /// Step `Δt` (s) over which the ellipse looks ahead of the other pedestrian.
    pub step_time: f64,
    /// Half the angle of view `φ` (degrees).
    pub fov_half_angle_deg: f64,
    /// Weight `c` of a force from outside the angle of view.
    pub outside_weight: f64,
    /// `v_max / v⁰`.
    pub max_speed_factor: f64,
}

impl SocialForceParams {
    /// Helbing & Molnár's values ([module docs](self)).
    pub const HELBING_MOLNAR: Self = Self {
        tau: 0.5,
        v0: 2.1,
        sigma: 0.3,
        step_time: 0.4,
        fov_half_angle_deg: 100.0,
        outside_weight: 0.5,
        max_speed_factor: 1.3,
    };

    /// Checks every parameter (named `social_force.…`).
    pub fn check(&self) -> Result<(), CrowdError> {
        positive("social_force.tau", self.tau)?;
        positive("social_force.v0", self.v0)?;
        positive("social_force.sigma", self.sigma)?;
        positive("social_force.step_time", self.step_time)?;
        positive("social_force.fov_half_angle_deg", self.fov_half_angle_deg)?;
        positive("social_force.max_speed_factor", self.max_speed_factor)?;
        if !(self.outside_weight.is_finite() && (0.0..=1.0).contains(&self.outside_weight)) {
            return Err(CrowdError::new(
                "social_force.outside_weight",
                format!("= {}: must be in [0, 1]", self.outside_weight),
            ));
        }
        Ok(())
    }
}

impl Default for SocialForceParams {
    fn default() -> Self {
        Self::HELBING_MOLNAR
    }
}

fn norm(v: [f64; 2]) -> f64 {
    (v[0] * v[0] + v[1] * v[1]).sqrt()
}

/// The semi-minor axis `b` (eq. 4) for `r = r_α − r_β` and `β`'s step `y = v_β Δt`.
pub fn semi_minor_axis(r: [f64; 2], y: [f64; 2]) -> f64 {
    let a = norm(r);
    let c = norm([r[0] - y[0], r[1] - y[1]]);
    let s = norm(y);
    0.5 * ((a + c).powi(2) - s * s).max(0.0).sqrt()
}

/// The potential `V_αβ = V⁰ e^{−b/σ}` (eq. 3).
pub fn potential(r: [f64; 2], v_beta: [f64; 2], p: &SocialForceParams) -> f64 {
    let y = [v_beta[0] * p.step_time, v_beta[1] * p.step_time];
    p.v0 * (-semi_minor_axis(r, y) / p.sigma).exp()
}

/// The repulsion `f_αβ = −∇_r V_αβ` on `α` from `β` ([module docs](self)), `r = r_α − r_β`,
/// `v_β` β's velocity. Zero where the gradient is undefined (`α` on β's ellipse segment).
pub fn repulsion(r: [f64; 2], v_beta: [f64; 2], p: &SocialForceParams) -> [f64; 2] {
    let y = [v_beta[0] * p.step_time, v_beta[1] * p.step_time];
    let r2 = [r[0] - y[0], r[1] - y[1]];
    let (a, c) = (norm(r), norm(r2));
    let b = semi_minor_axis(r, y);
    if a <= 1e-12 || c <= 1e-12 || b <= 1e-12 {
        return [0.0, 0.0];
    }
    let k = p.v0 / p.sigma * (-b / p.sigma).exp() * (a + c) / (4.0 * b);
    [k * (r[0] / a + r2[0] / c), k * (r[1] / a + r2[1] / c)]
}

/// The perception weight (eq. 7) of a force `f` on a pedestrian heading `e` (unit, or zero
/// for one standing at its goal, who sees all around).
pub fn weight(e: [f64; 2], f: [f64; 2], p: &SocialForceParams) -> f64 {
    let cos_phi = p.fov_half_angle_deg.to_radians().cos();
    if -(e[0] * f[0] + e[1] * f[1]) >= norm(f) * cos_phi {
        1.0
    } else {
        p.outside_weight
    }
}

/// The acceleration of `me` (m/s²): the driving term toward `preferred` (`v⁰ e`, the
/// preferred velocity) and every other agent's weighted repulsion.
pub fn acceleration(
    me: &AgentState,
    others: &[AgentState],
    preferred: [f64; 2],
    p: &SocialForceParams,
) -> [f64; 2] {
    let mut acc = [
        (preferred[0] - me.velocity[0]) / p.tau,
        (preferred[1] - me.velocity[1]) / p.tau,
    ];
    let speed = norm(preferred);
    let e = if speed > 0.0 {
        [preferred[0] / speed, preferred[1] / speed]
    } else {
        [0.0, 0.0]
    };
    for o in others {
        let r = [
            me.position[0] - o.position[0],
            me.position[1] - o.position[1],
        ];
        let f = repulsion(r, o.velocity, p);
        let w = weight(e, f, p);
        acc[0] += w * f[0];
        acc[1] += w * f[1];
    }
    acc
}

/// The new velocity of `me` after a step `dt` ([module docs](self)), capped at
/// `max_speed_factor · v_pref`.
pub fn velocity(
    me: &AgentState,
    others: &[AgentState],
    preferred: [f64; 2],
    v_pref: f64,
    dt: f64,
    p: &SocialForceParams,
) -> [f64; 2] {
    let a = acceleration(me, others, preferred, p);
    let v = [me.velocity[0] + a[0] * dt, me.velocity[1] + a[1] * dt];
    clip_speed(v, p.max_speed_factor * v_pref)
}

#[cfg(test)]
mod tests {
    use super::*;

    const P: SocialForceParams = SocialForceParams::HELBING_MOLNAR;

    /// A standing `β`: the ellipse is a circle, `b = |r|`, and the force is radial with
    /// magnitude `(V⁰/σ) e^{−|r|/σ}`: at 1 m, `7 e^{−10/3}` = 0.249 72… m/s² (worked by hand).
    #[test]
    fn standing_neighbour_repels_radially() {
        let f = repulsion([1.0, 0.0], [0.0, 0.0], &P);
        let expected = 7.0 * (-10.0f64 / 3.0).exp();
        assert!((f[0] - expected).abs() < 1e-12 && f[1] == 0.0, "{f:?}");
        assert!((expected - 0.249_72).abs() < 1e-5);
        let g = repulsion([0.0, -2.0], [0.0, 0.0], &P);
        assert!(g[0] == 0.0 && (g[1] + 7.0 * (-20.0f64 / 3.0).exp()).abs() < 1e-12);
    }

    /// The closed-form gradient against central finite differences of the potential, for a
    /// moving `β` at several relative positions.
    #[test]
    fn repulsion_is_minus_the_gradient_of_the_potential() {
        for (r, v) in [
            ([1.0, 0.5], [1.0, 0.0]),
            ([-0.7, 0.9], [0.3, -1.2]),
            ([2.0, -1.0], [-1.0, -1.0]),
            ([0.4, 0.0], [0.0, 1.3]),
        ] {
            let f = repulsion(r, v, &P);
            let h = 1e-6;
            let d = |i: usize| {
                let (mut a, mut b) = (r, r);
                a[i] += h;
                b[i] -= h;
                -(potential(a, v, &P) - potential(b, v, &P)) / (2.0 * h)
            };
            for i in 0..2 {
                assert!(
                    (f[i] - d(i)).abs() < 1e-6 * (1.0 + f[i].abs()),
                    "{r:?} {v:?}: {f:?}"
                );
            }
        }
    }

    /// The ellipse: `b` for a `β` walking toward `α` is smaller than for one walking away at
    /// the same distance (the one ahead on its path is felt more).
    #[test]
    fn the_ellipse_points_along_the_other_walker() {
        let toward = semi_minor_axis([2.0, 0.0], [0.4, 0.0]);
        let away = semi_minor_axis([2.0, 0.0], [-0.4, 0.0]);
        // Hand-worked: 2b = √((2 + 1.6)² − 0.16) = √12.8 and √((2 + 2.4)² − 0.16) = √19.2.
        assert!((toward - 0.5 * 12.8f64.sqrt()).abs() < 1e-12);
        assert!((away - 0.5 * 19.2f64.sqrt()).abs() < 1e-12);
    }

    /// A force from behind (outside the 200° view) counts half; from ahead, fully.
    #[test]
    fn forces_from_behind_count_half() {
        let e = [1.0, 0.0];
        // β ahead pushes α back: f along −x, −f along +x = e.
        assert_eq!(weight(e, [-1.0, 0.0], &P), 1.0);
        // β behind pushes α forward.
        assert_eq!(weight(e, [1.0, 0.0], &P), 0.5);
        // β beside (90° < 100°) is in view.
        assert_eq!(weight(e, [0.0, 1.0], &P), 1.0);
    }

    /// Alone, the velocity relaxes to the preferred one: `v(t) = v⁰(1 − e^{−t/τ})` for the
    /// exact flow; the Euler steps of 0.1 s track it within the step's error.
    #[test]
    fn alone_the_velocity_relaxes_to_the_preferred() {
        let mut me = AgentState {
            position: [0.0, 0.0],
            velocity: [0.0, 0.0],
            radius: 0.3,
        };
        for _ in 0..5 {
            let v = velocity(&me, &[], [1.0, 0.0], 1.0, 0.1, &P);
            me.velocity = v;
        }
        // Discrete: 1 − (1 − 0.2)^5 = 0.67232; continuous 1 − e^{−1} = 0.632.
        assert!((me.velocity[0] - (1.0 - 0.8f64.powi(5))).abs() < 1e-12);
        assert_eq!(me.velocity[1], 0.0);
        // Capped at 1.3 v⁰ under a strong push.
        let pushed = velocity(&me, &[], [50.0, 0.0], 1.0, 0.1, &P);
        assert!((pushed[0] - 1.3).abs() < 1e-12);
    }
}
