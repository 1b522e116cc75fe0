//! Robot dynamics behind a small trait (DESIGN §1.1).

use crate::geom::Vec2;

/// How the control input is bounded.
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
    pub fn apply(self, u: Vec2) -> Vec2 {
        match self {
            Self::Norm(m) => {
                // `n2 ≤ fl(m²)` implies `sqrtf(n2) ≤ m` (sqrtf is correctly rounded and
                // `sqrtf(fl(m²)) = m`), so this fast path is exact.
                let n2 = u.norm_squared();
                if n2 <= m * m {
                    return u;
                }
                // Radial scaling can round up by an ulp; shrink until `|u| ≤ u_max` holds in
                // `f32` (at most a few rounds; bounded so a step never loops).
                let mut s = u * (m / libm::sqrtf(n2));
                for _ in 0..4 {
                    if s.norm() <= m {
                        break;
                    }
                    s = s * (1.0 - f32::EPSILON);
                }
                s
            }
            Self::Box(m) => Vec2::new(
                libm::fmaxf(-m, libm::fminf(m, u.x)),
                libm::fmaxf(-m, libm::fminf(m, u.y)),
            ),
        }
    }
}

/// A discrete-time planar plant whose planning state is the robot position.
pub trait Dynamics {
    /// Time step `Δt` (s).
    fn dt(&self) -> f32;
    /// The input bound.
    fn bound(&self) -> InputBound;
    /// Next position `p[k+1]` from position `p[k]` and an admissible input `u[k]`.
    fn step(&self, p: Vec2, u: Vec2) -> Vec2;
}

/// Single integrator `p[k+1] = p[k] + u[k]·Δt`, `u` a velocity (DESIGN §1.1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SingleIntegrator {
    /// Time step `Δt` (s); the paper's is 0.1 s.
    pub dt: f32,
    /// Input bound; the paper's is `|u| ≤ 2 m/s`.
    pub bound: InputBound,
}

impl Default for SingleIntegrator {
    /// The paper's plant: `Δt = 0.1 s`, `|u| ≤ 2 m/s`.
    fn default() -> Self {
        Self {
            dt: 0.1,
            bound: InputBound::Norm(2.0),
        }
    }
}

impl Dynamics for SingleIntegrator {
    fn dt(&self) -> f32 {
        self.dt
    }
    fn bound(&self) -> InputBound {
        self.bound
    }
    /// `p[k+1] = p[k] + u[k]·Δt`.
    fn step(&self, p: Vec2, u: Vec2) -> Vec2 {
        p + u * self.dt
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
        let plant = SingleIntegrator::default();
        assert_eq!(
            plant.step(Vec2::new(1.0, 1.0), Vec2::new(2.0, -1.0)),
            Vec2::new(1.2, 0.9)
        );
    }
}
