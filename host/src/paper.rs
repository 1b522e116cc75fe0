//! The paper's published DRCC-MPC numbers, printed next to ours.
//!
//! Source: Ryu & Mehr, "Integrating Predictive Motion Uncertainties with Distributionally
//! Robust Risk-Aware Control for Safe Robot Navigation in Crowds", Table I (Trajectron++
//! forecaster, RTX 3060), as quoted in the project's `shared/design/DESIGN.md` §4. Only the
//! entries quoted there are included; every other cell of the paper's table is not available
//! to this project and is printed as `n/a`. The paper reports means; its standard deviations are
//! not available here either.

/// One published row (means only; `None` = not available here).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PaperRow {
    /// Scene (`eth` or `hotel`).
    pub scene: &'static str,
    /// Risk level ε.
    pub epsilon: f64,
    /// Collisions per run (the (step, pedestrian) pair count, mean).
    pub collision: Option<f64>,
    /// Minimum distance (m, mean).
    pub min_distance: Option<f64>,
    /// Success rate (%).
    pub success_pct: Option<f64>,
    /// Positional cost (mean).
    pub positional_cost: Option<f64>,
    /// Computation time per control update (ms, mean).
    pub comp_ms: Option<f64>,
}

/// DRCC-MPC rows of the paper's Table I that this project has (DESIGN §4): Hotel, ε = 0.05.
pub const DRCC_MPC: &[PaperRow] = &[PaperRow {
    scene: "hotel",
    epsilon: 0.05,
    collision: Some(0.0),
    min_distance: Some(0.7166),
    success_pct: Some(100.0),
    positional_cost: Some(239.68),
    comp_ms: Some(39.58),
}];

/// The published row for `scene` and `epsilon`, if this project has it.
pub fn lookup(scene: &str, epsilon: f64) -> Option<&'static PaperRow> {
    DRCC_MPC
        .iter()
        .find(|r| r.scene == scene && (r.epsilon - epsilon).abs() < 1e-9)
}
