//! The quadratic tracking cost (DESIGN §1.6).
//!
//! ```text
//! J = Σ_{k=0}^{K−1} γ^k [ (p_k − g)ᵀQ(p_k − g) + u_kᵀ R u_k ] + (p_K − g)ᵀ Q_K (p_K − g)
//! ```
//! with isotropic weights `Q = q I`, `Q_K = q_K I`, `R = r I`; the paper's values are
//! `q = q_K = 0.5`, `r = 0.05`, `γ = 0.99`. (The paper prints `x_Kᵀ Q_K x_K`; the goal offset is
//! meant. The reference code uses `γ = 0.9` and no terminal term.)

use crate::geom::Vec2;

/// Weights of the quadratic cost.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CostWeights {
    /// Position weight `q` of `Q = q I` (1/m²·s⁰).
    pub position: f32,
    /// Terminal position weight `q_K` of `Q_K = q_K I`.
    pub terminal: f32,
    /// Input weight `r` of `R = r I`.
    pub input: f32,
    /// Discount `γ ∈ (0, 1]`, also used by the risk score of the CEM (paper eq. 11).
    pub discount: f32,
}

impl Default for CostWeights {
    /// [`CostWeights::PAPER`].
    fn default() -> Self {
        Self::PAPER
    }
}

impl CostWeights {
    /// The paper's weights: `Q = Q_K = 0.5 I`, `R = 0.05 I`, `γ = 0.99`.
    pub const PAPER: Self = Self {
        position: 0.5,
        terminal: 0.5,
        input: 0.05,
        discount: 0.99,
    };

    /// Stage cost `q|p − g|² + r|u|²` (undiscounted).
    pub fn stage(&self, p: Vec2, u: Vec2, goal: Vec2) -> f32 {
        self.position * (p - goal).norm_squared() + self.input * u.norm_squared()
    }

    /// Terminal cost `q_K |p_K − g|²`.
    pub fn terminal(&self, p: Vec2, goal: Vec2) -> f32 {
        self.terminal * (p - goal).norm_squared()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cem::{rollout, trajectory_cost};
    use crate::dynamics::SingleIntegrator;

    #[test]
    fn trajectory_cost_matches_f64_formula() {
        let w = CostWeights::default();
        let plant = SingleIntegrator::default();
        let inputs = [
            Vec2::new(1.0, 0.5),
            Vec2::new(-0.5, 2.0),
            Vec2::new(0.3, -0.1),
        ];
        let p0 = Vec2::new(0.2, -0.4);
        let g = Vec2::new(3.0, 1.0);
        let mut pos = [Vec2::ZERO; 3];
        rollout(&plant, p0, &inputs, &mut pos);
        let got = trajectory_cost(&w, p0, g, &inputs, &pos);
        // f64 oracle: J = Σ_k γ^k [0.5|p_k−g|² + 0.05|u_k|²] + 0.5|p_K−g|².
        let mut p = (0.2f64, -0.4f64);
        let mut j = 0.0;
        for (k, u) in inputs.iter().enumerate() {
            let (ux, uy) = (f64::from(u.x), f64::from(u.y));
            let e = (p.0 - 3.0, p.1 - 1.0);
            j += 0.99f64.powi(k as i32)
                * (0.5 * (e.0 * e.0 + e.1 * e.1) + 0.05 * (ux * ux + uy * uy));
            p = (p.0 + 0.1 * ux, p.1 + 0.1 * uy);
        }
        let e = (p.0 - 3.0, p.1 - 1.0);
        j += 0.5 * (e.0 * e.0 + e.1 * e.1);
        assert!((f64::from(got) - j).abs() < 1e-5 * j, "{got} vs {j}");
    }
}
