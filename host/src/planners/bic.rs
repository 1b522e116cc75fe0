//! Buffered input cells (BIC): an LQ tracker whose input is projected onto the set of inputs
//! that keep the robot inside its buffered Voronoi cell (reference §8.1: `src/bic.jl`,
//! `d430a18:notebook/BIC_experiments.ipynb` cell 5, `min_dist = 0.8`).
//!
//! Every control step (0.1 s):
//! 1. **LQ tracker** (`bic.jl` `lq_tracking`, Lewis, *Optimal Control*, Table 4.4-1) of the
//!    target trajectory over `N = 12` steps of `Δ = 0.4 s`, references `r_1 = r(t)`,
//!    `r_{i+1} = r(t_m + 0.4 i)` (`t_m` = last measurement), `Q = diag(c_p I, 0)`, `R = c_u I`:
//!    `S_{N+1} = Q`, `v_{N+1} = Q r_{N+1}`, and for `i = N … 1`
//!    `K_i = (GᵀS_{i+1}G + R)⁻¹GᵀS_{i+1}F`, `S_i = FᵀS_{i+1}(F − GK_i) + Q`,
//!    `v_i = (F − GK_i)ᵀv_{i+1} + Q r_i`; the input is `u_1 = −K_1 x + (GᵀS_2G + R)⁻¹Gᵀ v_2`.
//! 2. **Buffered Voronoi cell** of the robot among the pedestrians (generators: robot and every
//!    visible pedestrian, bounded by the reference's box extended by `5 m + range` per axis):
//!    the robot's Voronoi cell is the intersection of the bisector half-planes
//!    `n_i·x ≤ n_i·(p + a_i)/2`, `n_i = (a_i − p)/|a_i − p|`, and of the box; buffering by
//!    `r_b = min_dist/2 = 0.4 m` (the Minkowski difference with a disk) is *exactly* the
//!    intersection of the half-planes shifted inwards, `n_i·x ≤ n_i·(p + a_i)/2 − r_b` (box edges
//!    included): `x + B(r_b) ⊂ {n·y ≤ b}` iff `n·x ≤ b − r_b`. No Voronoi diagram is needed.
//! 3. **Projection**: the input is projected onto the input cell (exact: half-plane clipping of
//!    the box polygon, then the closest point of the convex polygon), then bounded by
//!    `|u| ≤ 2 m/s`.
//!
//! The plant (see [`BicPlant`]): the reference plans a double integrator at `Δ = 0.4 s` (state
//! `x = [p; v]`, `v` = the last command; input cell `u = (q − p − Δ v)/(Δ²/2)` for cell points
//! `q`) and then applies its *acceleration* as a *velocity* to the single-integrator plant (a
//! model mismatch; [`BicPlant::ReferenceAcceleration`], `--method bic-reference`). The default,
//! [`BicPlant::Velocity`], is the consistent version for our plant: the LQ tracker plans the
//! single integrator `p_{i+1} = p_i + Δ u_i`, and the cell constrains the position the plant
//! actually reaches, `q = p + δ u ∈ cell` with `δ` = the control step (0.1 s; the buffered
//! Voronoi cell method's own rule: the next position stays in the cell), so the robot is in its
//! buffered cell at every check whenever the step is feasible. `BicConfig::cell_dt = Some(0.4)`
//! instead asks the input to keep the robot in the cell for a whole LQ step (the reference's
//! `Δ`). If the saturation `|u| ≤ 2` would leave the cell (only when the robot is already
//! outside its buffered cell, i.e. within 0.8 m of a pedestrian), the target is projected onto
//! the cell intersected with the disk `|q − p| ≤ 2δ` (approximated from inside by a regular
//! 64-gon); if that is empty the robot heads for the cell at full speed, and an empty cell
//! stops it (the reference's "cell = its generator"); both count as fallbacks.
//! BIC uses no forecast: only the pedestrians' current positions.

use super::{
    CostParams, Planner, PlannerError, PlannerInput, PlannerStep, TargetTrajectory, dist2, saturate,
};

/// Which plant the BIC plans for.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum BicPlant {
    /// Velocity input, consistent with the single-integrator plant (default).
    #[default]
    Velocity,
    /// The reference: a double-integrator plan whose acceleration is applied as a velocity.
    ReferenceAcceleration,
}

/// Configuration of the BIC baseline.
#[derive(Clone, Debug, PartialEq)]
pub struct BicConfig {
    /// Minimum allowed centre distance (m) (0.8); the cell is buffered by half of it.
    pub min_dist: f64,
    /// LQ step `Δ` (s) (0.4), also the reference model's input-cell step.
    pub lq_dt: f64,
    /// Velocity plant only: the step `δ` over which the input must keep the robot in its cell,
    /// `p + δ u ∈ cell`; `None` (default) = the control step actually applied (0.1 s), so the
    /// robot is in its buffered cell at every check; `Some(0.4)` holds the input for a whole LQ
    /// step (more cautious near the boundary, slower to back away).
    pub cell_dt: Option<f64>,
    /// LQ horizon `N` (12).
    pub lq_steps: usize,
    /// Input bound (2.0).
    pub u_max: f64,
    /// Cost weights (`c_p`, `c_u` are the LQ's `Q`, `R`).
    pub cost: CostParams,
    /// Target trajectory speed (m/s) (1.0, the BIC notebook's).
    pub target_speed: f64,
    /// Deviation (m) from the target trajectory that re-plans it (2.0).
    pub max_deviation: f64,
    /// Plant model.
    pub plant: BicPlant,
    /// Extra margin of the bounding box (m) (5.0, the reference's).
    pub box_margin: f64,
}

impl Default for BicConfig {
    fn default() -> Self {
        Self {
            min_dist: 0.8,
            lq_dt: 0.4,
            cell_dt: None,
            lq_steps: 12,
            u_max: 2.0,
            cost: CostParams::default(),
            target_speed: 1.0,
            max_deviation: 2.0,
            plant: BicPlant::Velocity,
            box_margin: 5.0,
        }
    }
}

/// The half-plane `n·x ≤ b`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HalfPlane {
    /// Outward normal (unit for the cells built here).
    pub n: [f64; 2],
    /// Offset.
    pub b: f64,
}

impl HalfPlane {
    /// `n·x − b` (≤ 0 inside).
    pub fn excess(&self, x: [f64; 2]) -> f64 {
        self.n[0] * x[0] + self.n[1] * x[1] - self.b
    }
}

/// Clips a convex polygon (vertices in order) by a half-plane (one Sutherland–Hodgman pass).
pub fn clip(poly: &[[f64; 2]], h: &HalfPlane) -> Vec<[f64; 2]> {
    let mut out = Vec::with_capacity(poly.len() + 1);
    let n = poly.len();
    for i in 0..n {
        let a = poly[i];
        let b = poly[(i + 1) % n];
        let (ea, eb) = (h.excess(a), h.excess(b));
        if ea <= 0.0 {
            out.push(a);
        }
        if (ea <= 0.0) != (eb <= 0.0) {
            let t = ea / (ea - eb);
            out.push([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]);
        }
    }
    out.dedup_by(|a, b| dist2(*a, *b) < 1e-24);
    if out.len() > 1 && dist2(out[0], out[out.len() - 1]) < 1e-24 {
        out.pop();
    }
    out
}

/// The point of segment `[a, b]` closest to `q`.
pub fn closest_on_segment(q: [f64; 2], a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    let d = [b[0] - a[0], b[1] - a[1]];
    let l2 = d[0] * d[0] + d[1] * d[1];
    if l2 == 0.0 {
        return a;
    }
    let t = (((q[0] - a[0]) * d[0] + (q[1] - a[1]) * d[1]) / l2).clamp(0.0, 1.0);
    [a[0] + t * d[0], a[1] + t * d[1]]
}

/// The point of a convex polygon (vertices counter-clockwise) closest to `q`: `q` itself if
/// inside, else the closest point of its boundary. `None` for an empty polygon.
pub fn project(q: [f64; 2], poly: &[[f64; 2]]) -> Option<[f64; 2]> {
    let n = poly.len();
    if n == 0 {
        return None;
    }
    if n >= 3 {
        let inside = (0..n).all(|i| {
            let a = poly[i];
            let b = poly[(i + 1) % n];
            (b[0] - a[0]) * (q[1] - a[1]) - (b[1] - a[1]) * (q[0] - a[0]) >= 0.0
        });
        if inside {
            return Some(q);
        }
    }
    let mut best = poly[0];
    let mut bd = dist2(q, best);
    for i in 0..n {
        let c = closest_on_segment(q, poly[i], poly[(i + 1) % n]);
        let d = dist2(q, c);
        if d < bd {
            bd = d;
            best = c;
        }
    }
    Some(best)
}

/// The robot's buffered Voronoi cell among `others` (see the module docs): its half-planes and
/// its polygon (counter-clockwise; empty if the cell is empty, or if a pedestrian stands exactly
/// on the robot).
pub fn buffered_cell(
    robot: [f64; 2],
    others: &[[f64; 2]],
    buffer: f64,
    box_margin: f64,
) -> (Vec<HalfPlane>, Vec<[f64; 2]>) {
    let mut lo = robot;
    let mut hi = robot;
    for a in others {
        for d in 0..2 {
            lo[d] = lo[d].min(a[d]);
            hi[d] = hi[d].max(a[d]);
        }
    }
    let mut hps = Vec::with_capacity(others.len() + 4);
    for d in 0..2 {
        let ext = box_margin + (hi[d] - lo[d]);
        let mut n = [0.0; 2];
        n[d] = 1.0;
        hps.push(HalfPlane {
            n,
            b: hi[d] + ext - buffer,
        });
        n[d] = -1.0;
        hps.push(HalfPlane {
            n,
            b: -(lo[d] - ext) - buffer,
        });
    }
    let mut degenerate = false;
    for a in others {
        let r = [a[0] - robot[0], a[1] - robot[1]];
        let l = (r[0] * r[0] + r[1] * r[1]).sqrt();
        if l == 0.0 {
            degenerate = true;
            continue;
        }
        let n = [r[0] / l, r[1] / l];
        let mid = [0.5 * (robot[0] + a[0]), 0.5 * (robot[1] + a[1])];
        hps.push(HalfPlane {
            n,
            b: n[0] * mid[0] + n[1] * mid[1] - buffer,
        });
    }
    // Box polygon (counter-clockwise), then every half-plane.
    let (x0, x1) = (-hps[1].b, hps[0].b);
    let (y0, y1) = (-hps[3].b, hps[2].b);
    let mut poly = if x0 <= x1 && y0 <= y1 {
        vec![[x0, y0], [x1, y0], [x1, y1], [x0, y1]]
    } else {
        Vec::new()
    };
    for h in &hps[4..] {
        if poly.is_empty() {
            break;
        }
        poly = clip(&poly, h);
    }
    if degenerate {
        poly.clear();
    }
    (hps, poly)
}

/// The first input of the finite-horizon LQ tracker for one axis (module docs, step 1), for the
/// two-state model `x_{i+1} = F x_i + G u_i`, `Q = diag(q, 0)`, scalar `R = r`, references
/// `refs[i]` for the first state (`refs.len() = N + 1`).
pub fn lq_first_input(
    f: [[f64; 2]; 2],
    g: [f64; 2],
    q: f64,
    r: f64,
    x: [f64; 2],
    refs: &[f64],
) -> f64 {
    let n = refs.len().saturating_sub(1);
    if n == 0 {
        return 0.0;
    }
    let qm = [[q, 0.0], [0.0, 0.0]];
    let mut s = qm;
    let mut v = [q * refs[n], 0.0];
    let mut u1 = 0.0;
    for i in (1..=n).rev() {
        // Gᵀ S and the scalar GᵀSG + R.
        let gs = [
            g[0] * s[0][0] + g[1] * s[1][0],
            g[0] * s[0][1] + g[1] * s[1][1],
        ];
        let den = gs[0] * g[0] + gs[1] * g[1] + r;
        // K = (GᵀSF)/den (a row), H = Gᵀ/den.
        let k = [
            (gs[0] * f[0][0] + gs[1] * f[1][0]) / den,
            (gs[0] * f[0][1] + gs[1] * f[1][1]) / den,
        ];
        if i == 1 {
            let hv = (g[0] * v[0] + g[1] * v[1]) / den;
            u1 = -(k[0] * x[0] + k[1] * x[1]) + hv;
        }
        // A = F − G K.
        let a = [
            [f[0][0] - g[0] * k[0], f[0][1] - g[0] * k[1]],
            [f[1][0] - g[1] * k[0], f[1][1] - g[1] * k[1]],
        ];
        // S ← Fᵀ S A + Q.
        let mut sa = [[0.0; 2]; 2];
        for (row, sr) in sa.iter_mut().zip(s.iter()) {
            for (c, e) in row.iter_mut().enumerate() {
                *e = sr[0] * a[0][c] + sr[1] * a[1][c];
            }
        }
        let mut ns = qm;
        for (rr, nr) in ns.iter_mut().enumerate() {
            for (c, e) in nr.iter_mut().enumerate() {
                *e += f[0][rr] * sa[0][c] + f[1][rr] * sa[1][c];
            }
        }
        s = ns;
        // v ← Aᵀ v + Q r_i.
        v = [
            a[0][0] * v[0] + a[1][0] * v[1] + q * refs[i - 1],
            a[0][1] * v[0] + a[1][1] * v[1],
        ];
    }
    u1
}

/// The BIC planner of one run.
#[derive(Clone, Debug)]
pub struct Bic {
    cfg: BicConfig,
    target: TargetTrajectory,
    /// The last applied command (the reference model's velocity state).
    velocity: [f64; 2],
}

/// The outcome of one BIC step, with its pieces (for tests and plots).
#[derive(Clone, Debug, PartialEq)]
pub struct BicDecision {
    /// The LQ tracker's input.
    pub lq: [f64; 2],
    /// The applied control.
    pub control: [f64; 2],
    /// The buffered cell's half-planes.
    pub cell: Vec<HalfPlane>,
    /// The buffered cell's polygon.
    pub polygon: Vec<[f64; 2]>,
    /// `false` on a fallback (empty or unreachable cell).
    pub feasible: bool,
}

impl Bic {
    /// The planner for a run from `start` (at `t = 0`) to `goal`. The reference model's initial
    /// velocity is `target_speed` towards the goal (`utils.jl` `init_condition_setup`).
    pub fn new(cfg: BicConfig, start: [f64; 2], goal: [f64; 2]) -> Self {
        let target = TargetTrajectory::new(start, 0.0, goal, cfg.target_speed);
        let d = dist2(start, goal).sqrt();
        let velocity = if d > 0.0 {
            [
                (goal[0] - start[0]) / d * cfg.target_speed,
                (goal[1] - start[1]) / d * cfg.target_speed,
            ]
        } else {
            [0.0, 0.0]
        };
        Self {
            cfg,
            target,
            velocity,
        }
    }

    /// The target trajectory in use.
    pub fn target(&self) -> &TargetTrajectory {
        &self.target
    }

    /// One BIC decision for `input`, without changing the planner's state.
    pub fn decide(&self, input: &PlannerInput<'_>) -> BicDecision {
        let c = &self.cfg;
        let p = input.robot;
        let dl = c.lq_dt;
        let mut refs = vec![self.target.at(input.time)];
        for i in 1..=c.lq_steps {
            refs.push(self.target.at(input.measured_at + dl * i as f64));
        }
        let (f, g, x_of): ([[f64; 2]; 2], [f64; 2], [[f64; 2]; 2]) = match c.plant {
            BicPlant::Velocity => (
                [[1.0, 0.0], [0.0, 0.0]],
                [dl, 0.0],
                [[p[0], 0.0], [p[1], 0.0]],
            ),
            BicPlant::ReferenceAcceleration => (
                [[1.0, dl], [0.0, 1.0]],
                [0.5 * dl * dl, dl],
                [[p[0], self.velocity[0]], [p[1], self.velocity[1]]],
            ),
        };
        let mut lq = [0.0; 2];
        for (d, u) in lq.iter_mut().enumerate() {
            let r: Vec<f64> = refs.iter().map(|q| q[d]).collect();
            *u = lq_first_input(f, g, c.cost.position, c.cost.control, x_of[d], &r);
        }
        let others: Vec<[f64; 2]> = input.pedestrians.iter().map(|q| q.position).collect();
        let (cell, polygon) = buffered_cell(p, &others, 0.5 * c.min_dist, c.box_margin);
        let (control, feasible) = match c.plant {
            BicPlant::Velocity => {
                let dc = c.cell_dt.unwrap_or(input.dt);
                self.velocity_input(p, lq, dc, &cell, &polygon)
            }
            BicPlant::ReferenceAcceleration => {
                // Input cell of the double integrator: q = p + Δ v + ½Δ² u.
                let v = self.velocity;
                let h = 0.5 * dl * dl;
                let q = [p[0] + dl * v[0] + h * lq[0], p[1] + dl * v[1] + h * lq[1]];
                let (qs, ok) = match project(q, &polygon) {
                    Some(qs) => (qs, true),
                    None => (p, false),
                };
                let u = [
                    (qs[0] - p[0] - dl * v[0]) / h,
                    (qs[1] - p[1] - dl * v[1]) / h,
                ];
                (saturate(u, c.u_max), ok)
            }
        };
        BicDecision {
            lq,
            control,
            cell,
            polygon,
            feasible,
        }
    }

    fn velocity_input(
        &self,
        p: [f64; 2],
        lq: [f64; 2],
        dl: f64,
        cell: &[HalfPlane],
        polygon: &[[f64; 2]],
    ) -> ([f64; 2], bool) {
        let c = &self.cfg;
        let to_u = |q: [f64; 2]| [(q[0] - p[0]) / dl, (q[1] - p[1]) / dl];
        let q = [p[0] + dl * lq[0], p[1] + dl * lq[1]];
        let Some(qs) = project(q, polygon) else {
            return ([0.0, 0.0], false);
        };
        let u = to_u(qs);
        if dist2(u, [0.0, 0.0]) <= c.u_max * c.u_max {
            return (u, true);
        }
        if cell.iter().all(|h| h.excess(p) <= 0.0) {
            // p and p + Δu are in the (convex) cell, so is every point between.
            return (saturate(u, c.u_max), true);
        }
        let reach = c.u_max * dl;
        let mut disk = polygon.to_vec();
        const SIDES: usize = 64;
        for k in 0..SIDES {
            let a0 = k as f64 * std::f64::consts::TAU / SIDES as f64;
            let a1 = (k + 1) as f64 * std::f64::consts::TAU / SIDES as f64;
            let v0 = [p[0] + reach * a0.cos(), p[1] + reach * a0.sin()];
            let v1 = [p[0] + reach * a1.cos(), p[1] + reach * a1.sin()];
            let n = [v1[1] - v0[1], v0[0] - v1[0]];
            disk = clip(
                &disk,
                &HalfPlane {
                    n,
                    b: n[0] * v0[0] + n[1] * v0[1],
                },
            );
            if disk.is_empty() {
                break;
            }
        }
        match project(q, &disk) {
            Some(qs) => (saturate(to_u(qs), c.u_max), true),
            None => {
                let qc = project(p, polygon).unwrap_or(p);
                (saturate(to_u(qc), c.u_max), false)
            }
        }
    }
}

impl Planner for Bic {
    fn uses_forecasts(&self) -> bool {
        false
    }

    fn step(&mut self, input: &PlannerInput<'_>) -> Result<PlannerStep, PlannerError> {
        self.target.replan_if_deviated(
            input.robot,
            input.time,
            self.cfg.max_deviation,
            self.cfg.target_speed,
        );
        let d = self.decide(input);
        self.velocity = d.control;
        let p = input.robot;
        let u = d.control;
        Ok(PlannerStep {
            control: u,
            turn_rate: 0.0,
            updated: true,
            feasible: d.feasible,
            plan: vec![[p[0] + u[0] * input.dt, p[1] + u[1] * input.dt]],
            objective: dist2(d.lq, u).sqrt(),
            considered: input.pedestrians.len(),
            held_forecasts: 0,
        })
    }
}
