// DRCC-MPC candidate evaluation on the GPU.
//
// ONE SOURCE OF TRUTH: every formula below is a transcription of the documented equations of
// drcc-core (DESIGN §1.3, §1.4, §1.6, §1.7), written in the same order of floating-point
// operations as the core function named in the comment above it, so that an IEEE-exact device
// reproduces the core bit for bit. The equivalence tests (tests/tests/gpu_equivalence.rs) hold
// the two together; change both or neither.
//
// The exception is the exact model (DESIGN §1.4b, drcc_core::exact): the core solves its secular
// equation in f64, which WGSL does not portably have. `exact_delta2` is the same algorithm in
// f32 (same eigen-decomposition, eigenvalue floor, bracket, guarded Newton iteration and
// lower-end result; det Σ comes from the host in f64), with the same screening order
// (`step_max_risk`), and it lowers its δ² by a bound on its rounding, so its results agree
// with the core's to a tolerance, not bit for bit, and err towards infeasible; the equivalence
// tests state and check that tolerance, and that the GPU's constraint value is never below the
// core's by more than the rounding of the final division, so the f32 solve never declares
// feasible what the core finds infeasible.
//
// Entry points:
//   evaluate         one invocation per candidate: rollout, cost, max risk, risk score
//   select_histogram one round of the radix select of the elite threshold (large batches)
//   select_scan      single invocation: picks the digit of the threshold for this round
//   select_compact   appends the candidates that can be elite to a list

// Mirrors drcc_core::risk::R_MIN.
const R_MIN: f32 = 100.0;
// Mirrors drcc_core::risk::RISK_CAP (cap of the value when d > 0).
const RISK_CAP: f32 = 1000.0;
// Mirrors drcc_core::risk::PENETRATION_RISK (base value when d ≤ 0).
const PENETRATION_RISK: f32 = 1000000.0;

// Risk models: the switch in `risk_value`. Codes are assigned in drcc_gpu::model_code.
const MODEL_PAPER: u32 = 0u;
const MODEL_TIGHT: u32 = 1u;
const MODEL_REFERENCE_COMPAT: u32 = 2u;
const MODEL_EXACT: u32 = 3u;
const MODEL_GAUSSIAN: u32 = 4u;
const MODEL_MEAN_ONLY: u32 = 5u;

// Mirrors drcc_core::exact::MAX_ITERATIONS (the iteration cap of the secular-equation solve).
const EXACT_MAX_ITERATIONS: u32 = 60u;
// The f32 counterpart of drcc_core::exact::TOLERANCE (1e-12 in f64): 2^-20, 8 ulp.
const EXACT_TOLERANCE: f32 = 9.5367431640625e-7;
// Relative lowering of the clearance for the exact solve: 2^-22, two ulp (see exact_delta2).
const EXACT_CLEARANCE_ROUNDING: f32 = 2.384185791015625e-7;
// Unit of the lowering of δ² for the rounding of the f32 solve: 2^-21, four ulp (see
// exact_delta2).
const EXACT_ROUNDING: f32 = 4.76837158203125e-7;
// Relative raise of nᵀΣn for the exact model's ceiling: 2^-20, sixteen ulp (see exact_ceiling).
const CEILING_ROUNDING: f32 = 9.5367431640625e-7;
// No pedestrian (the `None` of drcc_core::cem::step_max_risk's `first`).
const NO_PEDESTRIAN: u32 = 0xffffffffu;

// Layout of `state` (atomic counters, cleared before every batch).
const FEASIBLE_COUNT: u32 = 0u;
const SELECT_PREFIX: u32 = 1u;
const SELECT_REMAINING: u32 = 2u;
const SELECT_ROUND: u32 = 3u;
const COMPACT_COUNT: u32 = 4u;
const HISTOGRAM: u32 = 16u;

struct Params {
    robot: vec2<f32>,
    goal: vec2<f32>,
    dt: f32,
    position_weight: f32,
    terminal_weight: f32,
    input_weight: f32,
    discount: f32,
    collision_radius: f32,
    epsilon: f32,
    model: u32,
    candidates: u32,
    pedestrians: u32,
    horizon: u32,
    // Elite count `E` of the reduction (0: no reduction).
    top: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
// Candidate inputs, step-major: u_k of candidate c at [k * candidates + c].
@group(0) @binding(1) var<storage, read> inputs: array<vec2<f32>>;
// Pedestrian moments, step-major: pedestrian i at step k at [2 (k * pedestrians + i)] =
// (μ_x, μ_y, Σ_xx, Σ_xy) and [2 (k * pedestrians + i) + 1] = (Σ_yy, det Σ, z, 0), det Σ =
// Σ_xx Σ_yy − Σ_xy² computed by the host in f64 (drcc_gpu::determinant; the exact model's
// smaller eigenvalue, which cancels in f32), z the Gaussian baseline's quantile.
@group(0) @binding(2) var<storage, read> moments: array<vec4<f32>>;
// Per candidate: (cost J, max risk, risk score, 0).
@group(0) @binding(3) var<storage, read_write> results: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read_write> state: array<atomic<u32>>;
// Compacted candidates that can be elite: (index, bits of cost, max risk, score).
@group(0) @binding(5) var<storage, read_write> compacted: array<vec4<u32>>;

// Mirrors drcc_core::geom::Sym2::quad: aᵀ S a = S₁₁a_x² + 2S₁₂a_x a_y + S₂₂a_y².
fn quad(xx: f32, xy: f32, yy: f32, a: vec2<f32>) -> f32 {
    return xx * a.x * a.x + 2.0 * xy * a.x * a.y + yy * a.y * a.y;
}

// Mirrors drcc_core::geom::Vec2::norm_squared.
fn norm_squared(a: vec2<f32>) -> f32 {
    return a.x * a.x + a.y * a.y;
}

// Mirrors drcc_core::cost::CostWeights::stage: q|p − g|² + r|u|².
fn stage_cost(p: vec2<f32>, u: vec2<f32>) -> f32 {
    let e = vec2<f32>(p.x - params.goal.x, p.y - params.goal.y);
    return params.position_weight * norm_squared(e) + params.input_weight * norm_squared(u);
}

// Mirrors drcc_core::cost::CostWeights::terminal: q_K |p_K − g|².
fn terminal_cost(p: vec2<f32>) -> f32 {
    let e = vec2<f32>(p.x - params.goal.x, p.y - params.goal.y);
    return params.terminal_weight * norm_squared(e);
}

// Mirrors drcc_core::exact::mahalanobis_to_disk (with drcc_core::exact::eigen and the methods
// of drcc_core::exact::Secular inlined), in f32: δ², the squared Mahalanobis distance from the
// mean to the disk of radius r_c around the robot, for a = p − μ with |a| − r_c = d > 0, and
// det Σ as the host computed it in f64 (the `moments` binding).
//
// Same algorithm, rewritten where f32 would lose what the core's f64 keeps:
//   - w2 = det Σ / w1 instead of m − r (which cancels for a nearly singular Σ);
//   - the eigenvector (w1 − c, b) as (h + r, b) and (b, w1 − a) as (b, r − h), pre-scaled;
//   - the secular equation f(λ) ≥ r_c² as F(λ) = (ρ² − r_c²) − Σ_i ā_i² q_i (2 − q_i) ≥ 0,
//     q_i = λw_i/(1 + λw_i), with ρ² − r_c² = d (d + 2 r_c): the same inequality (Σ ā_i² = ρ²)
//     without the cancellation of f − r_c² near the disk; the Newton step −φ/φ' on the same
//     φ = f^{-1/2} − 1/r_c as f F / (r_c (r_c + √f) (−f'/2)), f' = −2 Σ_i t_i w_i/(1 + λw_i),
//     t_i = ā_i²/(1 + λw_i)²; g(λ) = Σ_i ā_i² q_i²/w_i (no cubes, no λ²: nothing overflows).
// Safety. Like the core, the result is g(lo) at the lower end of the final bracket, so a short
// or inexact iteration can only underestimate δ². Two f32 errors are made conservative as well:
//   - the clearance d is f32 here (the core has ρ in f64): the solve uses d − 2^-22 ρ, below
//     the true clearance, and δ² increases with ρ along a ray from the mean (scale a disk
//     point towards μ), so this only lowers δ²;
//   - the rest is rounding of the f32 solve, chiefly the eigenvector's angle: rotating the
//     eigenbasis by θ moves δ² by 2 ȳ1 ȳ2 (1/w2 − 1/w1) θ (envelope theorem, ȳ the minimizer),
//     and θ is off by a few ulp of w1/(w1 − w2). The result is lowered by
//     EXACT_ROUNDING·(2 δ² + 8 |ȳ1 ȳ2|/w2) (≤ 4 EXACT_ROUNDING·(1 + √(w1/w2)) δ²): over 3·10⁶
//     random pairs (anisotropy to 10⁹, clearance 10⁻⁵ to 5 m) never above the core's f64 δ²,
//     by a margin of at least 2·10⁻⁷ relative; the equivalence tests check that the GPU's
//     constraint value is never below the core's beyond the rounding of the last division.
fn exact_delta2(sxx: f32, sxy: f32, syy: f32, det: f32, a: vec2<f32>, d_f32: f32) -> f32 {
    let rc = params.collision_radius;
    // drcc_core::exact::eigen: eigenvalues w1 ≥ w2 and the unit eigenvector (c, s) of w1.
    let h = 0.5 * (sxx - syy);
    let r = sqrt(h * h + sxy * sxy);
    let m = 0.5 * (sxx + syy);
    var w1 = m + r;
    var w2 = m - r;
    if w1 > 0.0 {
        w2 = det / w1;
    }
    var vx = sxy;
    var vy = r - h;
    if h >= 0.0 {
        vx = h + r;
        vy = sxy;
    }
    var c = 1.0;
    var s = 0.0;
    let scale = max(abs(vx), abs(vy));
    if scale > 0.0 {
        let ux = vx / scale;
        let uy = vy / scale;
        let nv = sqrt(ux * ux + uy * uy);
        c = ux / nv;
        s = uy / nv;
    }
    // drcc_core::exact::Secular::new: the eigenvalue floor, ā = Vᵀa and the root bracket
    // [ratio/w1, ratio/w2], ratio = ρ/r_c − 1 = d/r_c (with the lowered d, see above).
    let floor = 1.0e-9 * max(w1, 0.0) + 1.0e-12;
    w1 = max(w1, floor);
    w2 = max(w2, floor);
    let d = d_f32 - EXACT_CLEARANCE_ROUNDING * (d_f32 + rc);
    if !(d > 0.0) {
        return 0.0;
    }
    let b1 = c * a.x + s * a.y;
    let b2 = -s * a.x + c * a.y;
    let b1s = b1 * b1;
    let b2s = b2 * b2;
    let outside = d * (d + 2.0 * rc);
    let ratio = d / rc;
    var lo = ratio / w1;
    var hi = ratio / w2;
    var l = lo;
    // drcc_core::exact::Secular::step, at most EXACT_MAX_ITERATIONS times.
    for (var it = 0u; it < EXACT_MAX_ITERATIONS; it = it + 1u) {
        let d1 = 1.0 + l * w1;
        let d2 = 1.0 + l * w2;
        let q1 = l * w1 / d1;
        let q2 = l * w2 / d2;
        let t1 = b1s / (d1 * d1);
        let t2 = b2s / (d2 * d2);
        let fl = t1 + t2;
        let big_f = outside - (b1s * q1 * (2.0 - q1) + b2s * q2 * (2.0 - q2));
        if big_f >= 0.0 {
            lo = l;
        } else {
            hi = l;
        }
        if hi - lo <= EXACT_TOLERANCE * hi {
            break;
        }
        // −f'(λ)/2 = Σ t_i w_i/(1 + λw_i); φ' > 0 ⇔ it is > 0 (else: bisection, like the
        // core's NaN step).
        let half_fp = t1 * (w1 / d1) + t2 * (w2 / d2);
        var next = 0.5 * (lo + hi);
        var newton = false;
        if half_fp > 0.0 && fl > 0.0 {
            newton = true;
            next = l + fl * big_f / (rc * (rc + sqrt(fl)) * half_fp);
        }
        // Converged when the Newton step is negligible at a point outside the disk (`lo`).
        if newton && l == lo && abs(next - l) <= EXACT_TOLERANCE * l {
            break;
        }
        if newton && next > lo && next < hi {
            l = next;
        } else {
            l = 0.5 * (lo + hi);
        }
    }
    // drcc_core::exact::Secular::g(lo) = |ȳ|² in the metric of Σ⁻¹, ȳ_i = q_i ā_i, lowered by
    // the rounding bound (see above).
    let q1 = lo * w1 / (1.0 + lo * w1);
    let q2 = lo * w2 / (1.0 + lo * w2);
    let y1 = q1 * b1;
    let y2 = q2 * b2;
    let g = y1 * y1 / w1 + y2 * y2 / w2;
    let angle = abs(y1 * y2) / w2;
    return max(0.0, g - EXACT_ROUNDING * (2.0 * g + 8.0 * angle));
}

// Mirrors drcc_core::risk::exact_ceiling(..).value for robot position p and pedestrian i at
// step k: Cantelli's value −1 + (1−ε)·nᵀΣn/(ε d²) (DESIGN §1.4), an upper bound of the exact
// model's value, which is taken no larger than it and whose root solve `step_max_risk` skips
// where it cannot exceed the running maximum. The core computes nᵀΣn and d in f64; here, in f32,
// both are made to err upwards: f32 nᵀΣn cancels for a nearly singular Σ with n along its minor
// axis, and its error (the rounding of n = r/ρ, about 2 ulp of common scale and 1 per
// component, and of the quadratic form, 4 ulp) is at most 10 ulp of
// M = |Σ₁₁|n_x² + 2|Σ₁₂||n_x n_y| + |Σ₂₂|n_y², so nᵀΣn + CEILING_ROUNDING·M is never below the
// true value; the clearance is lowered as in exact_delta2. What remains is the rounding of the
// last division, within the equivalence tests' optimism tolerance.
fn exact_ceiling(p: vec2<f32>, k: u32, i: u32) -> f32 {
    let at = 2u * (k * params.pedestrians + i);
    let m0 = moments[at];
    let m1 = moments[at + 1u];
    let syy = m1.x;
    let sxx = m0.z;
    let sxy = m0.w;
    let rc = params.collision_radius;
    let r = vec2<f32>(p.x - m0.x, p.y - m0.y);
    let rho = sqrt(norm_squared(r));
    let d_f32 = rho - rc;
    if !(d_f32 > 0.0) {
        return PENETRATION_RISK * (1.0 - d_f32 / rc);
    }
    let inv_rho = 1.0 / rho;
    let n = vec2<f32>(r.x * inv_rho, r.y * inv_rho);
    let magnitude = abs(sxx) * n.x * n.x + 2.0 * abs(sxy * n.x * n.y) + abs(syy) * n.y * n.y;
    let s2 = quad(sxx, sxy, syy, n) + CEILING_ROUNDING * magnitude;
    let d = d_f32 - EXACT_CLEARANCE_ROUNDING * (d_f32 + rc);
    if !(d > 0.0) {
        return RISK_CAP;
    }
    let eps = params.epsilon;
    return min(-1.0 + (1.0 - eps) * s2 / (eps * (d * d)), RISK_CAP);
}

// Mirrors drcc_core::risk::evaluate(model, ..).value for robot position p and pedestrian i at
// step k (DESIGN §1.3 paper, §1.4 tight, §1.4b exact, reference-compatible). A new model is one
// more case.
fn risk_value(model: u32, p: vec2<f32>, k: u32, i: u32) -> f32 {
    let at = 2u * (k * params.pedestrians + i);
    let m0 = moments[at];
    let m1 = moments[at + 1u];
    let syy = m1.x;
    let sxx = m0.z;
    let sxy = m0.w;
    let r = vec2<f32>(p.x - m0.x, p.y - m0.y);
    let rho = sqrt(norm_squared(r));
    let d = rho - params.collision_radius;
    if !(d > 0.0) {
        return PENETRATION_RISK * (1.0 - d / params.collision_radius);
    }
    let inv_rho = 1.0 / rho;
    let n = vec2<f32>(r.x * inv_rho, r.y * inv_rho);
    let eps = params.epsilon;
    var value: f32;
    switch model {
        case MODEL_PAPER: {
            // drcc_core::risk::trace_sigma_e: tr(ΣE) = nᵀΣn/d² + tᵀΣt/R², R = max(R_MIN, d).
            let rr = max(R_MIN, d);
            let t = vec2<f32>(-n.y, n.x);
            let tr = quad(sxx, sxy, syy, n) / (d * d) + quad(sxx, sxy, syy, t) / (rr * rr);
            value = -1.0 + tr / eps;
        }
        case MODEL_TIGHT: {
            // Cantelli: −1 + (1−ε)·nᵀΣn/(ε d²).
            let s2 = quad(sxx, sxy, syy, n);
            let d2 = d * d;
            value = -1.0 + (1.0 - eps) * s2 / (eps * d2);
        }
        case MODEL_EXACT: {
            // drcc_core::exact::constraint_value: −1 + (1−ε)/(ε δ²), RISK_CAP where that is
            // at least RISK_CAP (including δ² = 0; no division by 0 here).
            let delta2 = exact_delta2(sxx, sxy, syy, m1.y, r, d);
            let num = 1.0 - eps;
            let den = eps * delta2;
            if den * (RISK_CAP + 1.0) <= num {
                value = RISK_CAP;
            } else {
                value = -1.0 + num / den;
            }
            // drcc_core::risk::evaluate: the exact value is taken no larger than its ceiling,
            // Cantelli's value made to err upwards (exact_ceiling).
            value = min(value, exact_ceiling(p, k, i));
        }
        case MODEL_REFERENCE_COMPAT: {
            // Reflected, over-scaled ellipse: −1 + quad([Σ₁₁, −Σ₁₂, Σ₂₂], r)/(ε d⁴).
            let reflected = quad(sxx, -sxy, syy, r);
            let d2 = d * d;
            let tr = reflected / (d2 * d2);
            value = -1.0 + tr / eps;
        }
        case MODEL_GAUSSIAN: {
            // Non-robust baseline: −1 + z²·nᵀΣn/d², z = max(Φ⁻¹(1−ε), 0) computed by the host
            // with drcc_core::risk::normal_quantile (moments slot m1.z).
            let s2 = quad(sxx, sxy, syy, n);
            let z = m1.z;
            value = -1.0 + z * z * s2 / (d * d);
        }
        case MODEL_MEAN_ONLY: {
            // Means only: feasible whenever d > 0.
            value = -1.0;
        }
        default: {
            // Unknown model: infeasible (the host never sends one).
            value = RISK_CAP;
        }
    }
    return min(value, RISK_CAP);
}

// Mirrors drcc_core::cem::step_max_risk: max_i of the constraint value at step k (−1 without
// pedestrians). For the exact model the root solve is paid only where it can matter, in the
// core's order: the ceiling of every pedestrian (exact_ceiling), the exact value of the first
// with the largest ceiling, then the exact value of each other whose ceiling exceeds the
// running maximum (the exact value never exceeds its ceiling).
fn step_max_risk(p: vec2<f32>, k: u32) -> f32 {
    var step_max = -1.0;
    if params.model != MODEL_EXACT {
        for (var i = 0u; i < params.pedestrians; i = i + 1u) {
            step_max = max(step_max, risk_value(params.model, p, k, i));
        }
        return step_max;
    }
    var first = NO_PEDESTRIAN;
    var t_first = 0.0;
    for (var i = 0u; i < params.pedestrians; i = i + 1u) {
        let t = exact_ceiling(p, k, i);
        if first == NO_PEDESTRIAN || t > t_first {
            first = i;
            t_first = t;
        }
    }
    if first == NO_PEDESTRIAN {
        return step_max;
    }
    step_max = max(step_max, risk_value(MODEL_EXACT, p, k, first));
    for (var i = 0u; i < params.pedestrians; i = i + 1u) {
        if i != first && exact_ceiling(p, k, i) > step_max {
            step_max = max(step_max, risk_value(MODEL_EXACT, p, k, i));
        }
    }
    return step_max;
}

// Mirrors drcc_core::controller::Problem::evaluate, i.e. drcc_core::cem::rollout,
// drcc_core::cem::trajectory_cost and drcc_core::cem::risk_summary fused into one loop over k.
@compute @workgroup_size(64)
fn evaluate(@builtin(global_invocation_id) gid: vec3<u32>) {
    let c = gid.x;
    let n = params.candidates;
    if c >= n {
        return;
    }
    var p = params.robot;
    var j = 0.0;
    // γ^k of the cost (used, then multiplied) and of the risk score (multiplied, then used).
    var g_cost = 1.0;
    var g_risk = 1.0;
    var max_risk = -1.0;
    var score = 0.0;
    for (var k = 0u; k < params.horizon; k = k + 1u) {
        let u = inputs[k * n + c];
        // trajectory_cost: j += γ^k · stage(p_k, u_k).
        j = j + g_cost * stage_cost(p, u);
        g_cost = g_cost * params.discount;
        // rollout / SingleIntegrator::step: p[k+1] = p[k] + u[k]·Δt.
        p = vec2<f32>(p.x + u.x * params.dt, p.y + u.y * params.dt);
        // risk_summary at p[k+1] against every pedestrian's moments at step k.
        g_risk = g_risk * params.discount;
        let step_max = step_max_risk(p, k);
        max_risk = max(max_risk, step_max);
        score = score + g_risk * step_max;
    }
    j = j + terminal_cost(p);
    results[c] = vec4<f32>(j, max_risk, score, 0.0);
    if max_risk <= 0.0 {
        atomicAdd(&state[FEASIBLE_COUNT], 1u);
    }
}

// ---- Reduction for large batches (drcc_core::controller's selection rule, DESIGN §1.7 step 3):
// if any candidate is feasible (max risk ≤ 0) the elites are the E lowest-cost feasible ones,
// else the E lowest risk scores. A radix select finds the E-th smallest key; every eligible
// candidate whose key is ≤ it is kept (ties included), so the kept set contains every elite.

// Total order of f32 keys as u32, with NaN ranked as +∞ and −0 as +0, like
// drcc_core::cem::EliteSet (which treats NaN as +∞ and compares floats).
fn sortable(x: f32) -> u32 {
    var b = bitcast<u32>(x);
    if (b & 0x7fffffffu) > 0x7f800000u {
        b = 0x7f800000u;
    }
    if b == 0x80000000u {
        b = 0u;
    }
    if (b & 0x80000000u) != 0u {
        return ~b;
    }
    return b | 0x80000000u;
}

// Whether candidate c competes, and its key (feasible mode: cost of feasible ones; else score).
fn eligible(c: u32, feasible_mode: bool) -> bool {
    return !feasible_mode || results[c].y <= 0.0;
}

fn key_of(c: u32, feasible_mode: bool) -> u32 {
    let r = results[c];
    if feasible_mode {
        return sortable(r.x);
    }
    return sortable(r.z);
}

@compute @workgroup_size(64)
fn select_histogram(@builtin(global_invocation_id) gid: vec3<u32>) {
    let c = gid.x;
    if c >= params.candidates {
        return;
    }
    let feasible_mode = atomicLoad(&state[FEASIBLE_COUNT]) > 0u;
    if !eligible(c, feasible_mode) {
        return;
    }
    let round = atomicLoad(&state[SELECT_ROUND]);
    let shift = 24u - 8u * round;
    let u = key_of(c, feasible_mode);
    if round > 0u {
        let high = 0xffffffffu << (shift + 8u);
        if (u & high) != (atomicLoad(&state[SELECT_PREFIX]) & high) {
            return;
        }
    }
    atomicAdd(&state[HISTOGRAM + ((u >> shift) & 0xffu)], 1u);
}

@compute @workgroup_size(1)
fn select_scan() {
    let round = atomicLoad(&state[SELECT_ROUND]);
    var remaining = atomicLoad(&state[SELECT_REMAINING]);
    if round == 0u {
        let feasible = atomicLoad(&state[FEASIBLE_COUNT]);
        var pool = params.candidates;
        if feasible > 0u {
            pool = feasible;
        }
        remaining = max(1u, min(params.top, pool));
    }
    let shift = 24u - 8u * round;
    var digit = 255u;
    for (var b = 0u; b < 256u; b = b + 1u) {
        let h = atomicLoad(&state[HISTOGRAM + b]);
        if h >= remaining {
            digit = b;
            break;
        }
        remaining = remaining - h;
    }
    for (var b = 0u; b < 256u; b = b + 1u) {
        atomicStore(&state[HISTOGRAM + b], 0u);
    }
    let prefix = atomicLoad(&state[SELECT_PREFIX]) | (digit << shift);
    atomicStore(&state[SELECT_PREFIX], prefix);
    atomicStore(&state[SELECT_REMAINING], remaining);
    atomicStore(&state[SELECT_ROUND], round + 1u);
}

@compute @workgroup_size(64)
fn select_compact(@builtin(global_invocation_id) gid: vec3<u32>) {
    let c = gid.x;
    if c >= params.candidates {
        return;
    }
    let feasible_mode = atomicLoad(&state[FEASIBLE_COUNT]) > 0u;
    if !eligible(c, feasible_mode) || key_of(c, feasible_mode) > atomicLoad(&state[SELECT_PREFIX]) {
        return;
    }
    let slot = atomicAdd(&state[COMPACT_COUNT], 1u);
    let r = results[c];
    compacted[slot] = vec4<u32>(c, bitcast<u32>(r.x), bitcast<u32>(r.y), bitcast<u32>(r.z));
}
