//! The paper's Table I, cell for cell, and how our rows compare with it.
//!
//! Source: Ryu & Mehr, "Integrating Predictive Motion Uncertainties with Distributionally
//! Robust Risk-Aware Control for Safe Robot Navigation in Crowds", Table I ("Simulation result
//! from 300 experiments with different initial and goal states"; Trajectron++ forecasts, an AMD
//! Ryzen 5 5600 CPU with an NVIDIA GeForce RTX 3060 GPU), transcribed in
//! `shared/data/paper/table1.csv` ([`crate::data::DataDir::paper_table`]) and read from there
//! by [`load`]; nothing of it is copied into the code.
//!
//! Units, as the reference code computes the paper's columns (reference §6.2), and ours:
//! - **Collision**: (check, pedestrian) pairs closer than 0.4 m. The paper normalises each
//!   method's count to checks every 0.1 s over the 10 s (its BIC, Exhaustive and RSSAC ran at
//!   `dtc = 0.02 s` and were divided by 5, its CrowdNav at 0.4 s and multiplied by 4, DRCC-MPC
//!   at 0.1 s unchanged). Every method of ours runs on the same 0.1 s plant and is checked
//!   every 0.1 s (101 checks), so ours is in that unit already, for every method, unscaled.
//! - **Positional cost**: the reference's metric is
//!   `½ c Σ_{k<K} |p_k − g|² Δt + β_pos ½ c |p_K − g|²` with `β_pos = 0.1` and `c = 1` for
//!   DRCC-MPC (`Cep = I`) but `c = 0.5` for every baseline (`Cep = 0.5 I`, `params_cost.jl`): the
//!   same path scores twice as much in a DRCC-MPC row as in a baseline row. Ours (DESIGN §4) is
//!   `Σ_{k≤K} |p_k − g|² Δt`; [`reference_positional_cost`] recomputes the reference's metric
//!   with `c = 1` from the path, and [`CostUnit::scale`] gives the baselines' `c`.
//! - **Minimum distance** (centre to centre) and **success** (no collision) are the same
//!   definitions; **computation time** is one control update on different machines (ours:
//!   this CPU, one thread, our forecaster; the paper's: the RTX 3060 with Trajectron++).

use std::path::{Path, PathBuf};

use crate::data::{DataError, DataErrorKind, parse_f64, read};

/// The CSV's header.
pub const HEADER: &str = "scene,method,param,collision_mean,collision_std,min_dist_mean,min_dist_std,success_pct,pos_cost_mean,pos_cost_std,comp_ms_mean,comp_ms_std";

/// The reference metric's terminal position factor `β_pos` (`drc_evaluation.jl` 174–176,
/// `drc_cost.jl` 70–71).
pub const BETA_POS: f64 = 0.1;

/// A published mean and standard deviation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stat {
    /// Mean over the experiments.
    pub mean: f64,
    /// Standard deviation over the experiments.
    pub std: f64,
}

/// One row of the paper's Table I.
#[derive(Clone, Debug, PartialEq)]
pub struct PaperRow {
    /// Scene (`eth`, `hotel`).
    pub scene: String,
    /// Method (`BIC`, `CrowdNav`, `Exhaustive`, `RSSAC`, `DRCC-MPC`).
    pub method: String,
    /// Its parameter (`sigma=0`, `eps=0.05`, …; empty for none).
    pub param: String,
    /// Collisions per experiment, normalised to 0.1 s checks.
    pub collision: Stat,
    /// Minimum human–robot distance (m).
    pub min_distance: Stat,
    /// Experiments without a collision (%).
    pub success_pct: f64,
    /// Positional cost, in the reference's unit for this method ([`CostUnit`]).
    pub positional_cost: Stat,
    /// Computation time of a control and prediction update (ms).
    pub comp_ms: Stat,
    /// Line in the CSV.
    pub line: usize,
}

impl PaperRow {
    /// `Method (param)`, e.g. `RSSAC (σ = 0)`, `DRCC-MPC (ε = 0.05)`, `BIC`.
    pub fn label(&self) -> String {
        let param = self.param.replace("sigma=", "σ = ").replace("eps=", "ε = ");
        if param.is_empty() {
            self.method.clone()
        } else {
            format!("{} ({param})", self.method)
        }
    }
}

/// The whole table.
#[derive(Clone, Debug, PartialEq)]
pub struct PaperTable {
    /// Where it was read.
    pub path: PathBuf,
    /// Rows in file order.
    pub rows: Vec<PaperRow>,
}

impl PaperTable {
    /// The rows of `scene`, in file order.
    pub fn scene_rows<'a>(&'a self, scene: &'a str) -> impl Iterator<Item = &'a PaperRow> + 'a {
        self.rows.iter().filter(move |r| r.scene == scene)
    }
}

/// Reads `table1.csv`: the [`HEADER`], then 12 comma-separated fields a row (three names, nine
/// finite numbers). Errors name the file, the line and the field.
pub fn load(path: &Path) -> Result<PaperTable, DataError> {
    let text = read(path)?;
    let err = |line, column, kind| DataError {
        path: path.to_path_buf(),
        line,
        column,
        kind,
    };
    let mut rows = Vec::new();
    let mut header = false;
    for (i, l) in text.lines().enumerate() {
        let line = i + 1;
        let l = l.trim_end_matches('\r');
        if l.trim().is_empty() {
            continue;
        }
        if !header {
            if l.trim() != HEADER {
                return Err(err(
                    line,
                    1,
                    DataErrorKind::Header {
                        expected: HEADER.into(),
                    },
                ));
            }
            header = true;
            continue;
        }
        let f: Vec<&str> = l.split(',').map(str::trim).collect();
        if f.len() != 12 {
            return Err(err(
                line,
                f.len().min(12) + 1,
                DataErrorKind::ColumnCount {
                    found: f.len(),
                    expected: 12,
                },
            ));
        }
        let num = |c: usize| parse_f64(f[c - 1], path, line, c);
        let stat = |c: usize| -> Result<Stat, DataError> {
            Ok(Stat {
                mean: num(c)?,
                std: num(c + 1)?,
            })
        };
        rows.push(PaperRow {
            scene: f[0].to_ascii_lowercase(),
            method: f[1].to_string(),
            param: f[2].to_string(),
            collision: stat(4)?,
            min_distance: stat(6)?,
            success_pct: num(8)?,
            positional_cost: stat(9)?,
            comp_ms: stat(11)?,
            line,
        });
    }
    if rows.is_empty() {
        return Err(err(1, 1, DataErrorKind::Empty));
    }
    Ok(PaperTable {
        path: path.to_path_buf(),
        rows,
    })
}

/// The paper's row one of our report rows is compared with, as `(method, param)`, or `None`
/// where the paper has no such row. Ours are the methods as the paper ran them: DRCC-MPC with
/// the paper's risk model, per-step allocation and the paper's CEM (`--paper-cem`), with any
/// forecaster; BIC; the exhaustive search over all 9⁴ = 6561 sequences (`exhaustive-free`; the
/// reference's 0.4 s-latency search, 729 distinct sequences, is a variant); RSSAC with the
/// consistent costates at σ = 0 and σ = 1. CrowdNav has no row of ours yet.
pub fn paper_key(label: &str, epsilon: f64) -> Option<(&'static str, String)> {
    if label.starts_with("DRCC-MPC ")
        && label.contains("/paper/per-step/paper-cem")
        && !label.contains("/spread×")
    {
        return Some(("DRCC-MPC", format!("eps={epsilon}")));
    }
    if label == "BIC" {
        return Some(("BIC", String::new()));
    }
    if label == "CrowdNav (SARL)" {
        return Some(("CrowdNav", String::new()));
    }
    if label.starts_with("Exhaustive search (9 primitives × 4 segments, no latency)") {
        return Some(("Exhaustive", String::new()));
    }
    for (prefix, param) in [("RSSAC (σ = 0)", "sigma=0"), ("RSSAC (σ = 1)", "sigma=1")] {
        if label.starts_with(prefix) {
            return Some(("RSSAC", param.into()));
        }
    }
    None
}

/// Whose positional-cost unit a row's is in the reference ([`CostUnit::scale`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CostUnit {
    /// DRCC-MPC's evaluation: `Cep = I`.
    Drcc,
    /// The baselines' evaluation: `Cep = 0.5 I`.
    Baseline,
}

impl CostUnit {
    /// The unit of a report row by its label: DRCC-MPC (any risk model) or a baseline.
    pub fn of(label: &str) -> Self {
        if label.starts_with("DRCC-MPC") {
            Self::Drcc
        } else {
            Self::Baseline
        }
    }

    /// The factor `c` on [`reference_positional_cost`] (1 or 0.5).
    pub fn scale(self) -> f64 {
        match self {
            Self::Drcc => 1.0,
            Self::Baseline => 0.5,
        }
    }
}

/// The reference's positional cost of a path with `Cep = I` (reference §6.2):
/// `½ Σ_{k<K} |p_k − g|² Δt + β_pos ½ |p_K − g|²` over the checks `p_0 … p_K`.
pub fn reference_positional_cost(path: &[[f64; 2]], goal: [f64; 2], dt: f64) -> f64 {
    let d2 = |p: &[f64; 2]| (p[0] - goal[0]).powi(2) + (p[1] - goal[1]).powi(2);
    match path.split_last() {
        None => 0.0,
        Some((last, run)) => 0.5 * run.iter().map(d2).sum::<f64>() * dt + BETA_POS * 0.5 * d2(last),
    }
}
