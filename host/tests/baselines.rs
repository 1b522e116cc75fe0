//! The baselines on small scenes whose answer is known, each checked against an independent
//! oracle written here (brute-force enumeration, direct formulas, least squares), and in the
//! closed loop.

mod common;

use drcc_host::planners::bic::{self, Bic, BicConfig, BicPlant};
use drcc_host::planners::{
    Entropic, EntropicConfig, Exhaustive, ExhaustiveConfig, Method, PedestrianForecast, Planner,
    PlannerInput, TargetTrajectory, entropic_risk,
};
use drcc_host::replay::Interpolation;
use rand_core::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;

const DT: f64 = 0.1;
const DT_PRED: f64 = 0.4;

fn d2(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)
}

fn uniform(rng: &mut Pcg64Mcg, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64
}

/// A pedestrian forecast: `samples[m][h]` at `(h+1)·0.4 s` after `made_at`.
struct Ped {
    origin: [f64; 2],
    samples: Vec<Vec<[f64; 2]>>,
}

impl Ped {
    /// Sample `m` at `tau` after the forecast, by the linear rule written out independently:
    /// node 0 = origin, node h = sample step h, held after the last.
    fn at(&self, m: usize, tau: f64) -> [f64; 2] {
        let s = &self.samples[m];
        let node = |j: usize| if j == 0 { self.origin } else { s[j - 1] };
        let x = tau / DT_PRED;
        if x >= s.len() as f64 {
            return s[s.len() - 1];
        }
        let j = x.floor() as usize;
        let w = x - j as f64;
        let (a, b) = (node(j), node(j + 1));
        [a[0] + w * (b[0] - a[0]), a[1] + w * (b[1] - a[1])]
    }

    /// A pedestrian walking at `v` from `origin`, with per-sample offsets `spread·(m − M/2)`
    /// across `v`, 10 steps.
    fn walking(origin: [f64; 2], v: [f64; 2], samples: usize, spread: f64) -> Self {
        let samples = (0..samples)
            .map(|m| {
                let off = spread * (m as f64 - samples as f64 / 2.0);
                (1..=10)
                    .map(|h| {
                        let t = h as f64 * DT_PRED;
                        [
                            origin[0] + v[0] * t - v[1] * off,
                            origin[1] + v[1] * t + v[0] * off,
                        ]
                    })
                    .collect()
            })
            .collect();
        Self { origin, samples }
    }
}

fn views(peds: &[Ped]) -> Vec<PedestrianForecast<'_>> {
    common::forecast_views(peds.iter().map(|p| (p.origin, p.samples.as_slice())))
}

fn input<'a>(
    robot: [f64; 2],
    goal: [f64; 2],
    peds: &'a [PedestrianForecast<'a>],
) -> PlannerInput<'a> {
    PlannerInput {
        time: 0.0,
        robot,
        heading: 0.0,
        goal,
        dt: DT,
        dt_pred: DT_PRED,
        measured_at: 0.0,
        interpolation: Interpolation::Linear,
        pedestrians: peds,
    }
}

/// The reference cost (reference §8.2, `cost.jl`, `integrate_costs`) of a control schedule,
/// written out directly: `(expected total, expected collision part)` over the samples
/// (`σ = 0`), target line from `start` at `speed`.
fn oracle_cost(
    sched: &[[f64; 2]],
    robot: [f64; 2],
    start: [f64; 2],
    goal: [f64; 2],
    speed: f64,
    peds: &[Ped],
) -> (f64, f64) {
    let samples = per_sample_costs(sched, robot, start, goal, speed, peds);
    let n = samples.len() as f64;
    (
        samples.iter().map(|c| c.0).sum::<f64>() / n,
        samples.iter().map(|c| c.1).sum::<f64>() / n,
    )
}

/// Per sample `m`: `(J_m, collision part of J_m)`; pedestrian `i` uses its sample `m`.
fn per_sample_costs(
    sched: &[[f64; 2]],
    robot: [f64; 2],
    start: [f64; 2],
    goal: [f64; 2],
    speed: f64,
    peds: &[Ped],
) -> Vec<(f64, f64)> {
    let big_t = d2(start, goal).sqrt() / speed;
    let target = |t: f64| {
        let w = (t / big_t).clamp(0.0, 1.0);
        [
            start[0] + w * (goal[0] - start[0]),
            start[1] + w * (goal[1] - start[1]),
        ]
    };
    let m_count = peds.iter().map(|p| p.samples.len()).max().unwrap_or(1);
    let coll = |p: [f64; 2], t: f64, m: usize| -> f64 {
        peds.iter()
            .map(|q| 100.0 * (-d2(p, q.at(m % q.samples.len(), t)) / (2.0 * 0.2)).exp())
            .sum()
    };
    (0..m_count)
        .map(|m| {
            let mut p = robot;
            let (mut j, mut c) = (0.0, 0.0);
            for (k, u) in sched.iter().enumerate() {
                let t = k as f64 * DT;
                let r = target(t);
                let ck = coll(p, t, m);
                j += DT * (0.5 * 0.2 * (u[0] * u[0] + u[1] * u[1]) + 0.5 * 0.5 * d2(p, r) + ck);
                c += DT * ck;
                p = [p[0] + u[0] * DT, p[1] + u[1] * DT];
            }
            let t = sched.len() as f64 * DT;
            let ck = coll(p, t, m);
            j += 0.1 * 0.5 * 0.5 * d2(p, target(t)) + 0.1 * ck;
            c += 0.1 * ck;
            (j, c)
        })
        .collect()
}

fn primitives() -> Vec<[f64; 2]> {
    let mut v = vec![[0.0, 0.0]];
    for j in 0..8 {
        let th = (45.0 * j as f64).to_radians();
        v.push([1.2 * th.cos(), 1.2 * th.sin()]);
    }
    v
}

/// Brute force over the reference's candidates at `t = 0` (committed segment = zeros): the
/// all-zero candidate first, then every (d1, d2, d3) in lexicographic order; ties to the
/// first. Returns the best schedule and its cost.
fn brute_force(robot: [f64; 2], goal: [f64; 2], peds: &[Ped]) -> (Vec<[f64; 2]>, f64) {
    let prims = primitives();
    let mut best = (vec![[0.0, 0.0]; 16], f64::INFINITY);
    let mut consider = |s: Vec<[f64; 2]>| {
        let c = oracle_cost(&s, robot, robot, goal, 1.0, peds).0;
        if c < best.1 {
            best = (s, c);
        }
    };
    consider(vec![[0.0, 0.0]; 16]);
    for a in &prims {
        for b in &prims {
            for c in &prims {
                let mut s = vec![[0.0, 0.0]; 4];
                for u in [a, b, c] {
                    s.extend(std::iter::repeat_n(*u, 4));
                }
                consider(s);
            }
        }
    }
    best
}

fn same_schedule(a: &[[f64; 2]], b: &[[f64; 2]]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| d2(*x, *y) < 1e-20)
}

#[test]
fn exhaustive_without_pedestrians_heads_for_the_goal() {
    for goal in [[10.0, 0.0], [7.0, 7.0], [-3.0, 8.0]] {
        let robot = [0.0, 0.0];
        let planner = Exhaustive::new(ExhaustiveConfig::default(), robot, goal);
        let (sched, cost) = planner.search(&input(robot, goal, &[]));
        let (oracle, oracle_cost) = brute_force(robot, goal, &[]);
        assert!(
            same_schedule(&sched, &oracle),
            "goal {goal:?}: {sched:?} vs {oracle:?}"
        );
        assert!(
            (cost - oracle_cost).abs() < 1e-9 * oracle_cost.max(1.0),
            "{cost} {oracle_cost}"
        );
        // The committed first segment is zero (the robot starts at rest); the first free
        // primitive is the one pointing closest to the goal.
        assert!(sched[..4].iter().all(|u| *u == [0.0, 0.0]));
        let dir = goal[1].atan2(goal[0]);
        let u = sched[4];
        let heading = u[1].atan2(u[0]);
        let diff = (heading - dir + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
            - std::f64::consts::PI;
        assert!(
            d2(u, [0.0, 0.0]) > 1.0 && diff.abs() <= 22.5f64.to_radians() + 1e-9,
            "goal {goal:?}: first free primitive {u:?}"
        );
    }
}

#[test]
fn exhaustive_detours_around_a_forecast_on_the_straight_line() {
    let robot = [0.0, 0.0];
    let goal = [10.0, 0.0];
    // A pedestrian walking slowly towards the robot along the line, spread across it.
    let peds = vec![Ped::walking([2.2, 0.0], [-0.3, 0.0], 30, 0.02)];
    let v = views(&peds);
    let planner = Exhaustive::new(ExhaustiveConfig::default(), robot, goal);
    let (sched, cost) = planner.search(&input(robot, goal, &v));
    let (oracle, oracle_total) = brute_force(robot, goal, &peds);
    assert!(same_schedule(&sched, &oracle), "{sched:?} vs {oracle:?}");
    assert!(
        (cost - oracle_total).abs() < 1e-9 * oracle_total,
        "{cost} {oracle_total}"
    );
    // Without the pedestrian the answer runs along the line (stopping in the last segment,
    // where moving costs more control than it saves in tracking); with it, the answer differs
    // and its expected collision cost is far lower than that straight plan's.
    let (straight, _) = planner.search(&input(robot, goal, &[]));
    assert!(
        straight.iter().all(|u| u[1] == 0.0 && u[0] >= 0.0),
        "{straight:?}"
    );
    assert!(straight[4..8].iter().all(|u| d2(*u, [1.2, 0.0]) < 1e-20));
    assert!(!same_schedule(&sched, &straight));
    let (_, c_best) = oracle_cost(&sched, robot, robot, goal, 1.0, &peds);
    let (_, c_straight) = oracle_cost(&straight, robot, robot, goal, 1.0, &peds);
    assert!(
        c_best < 0.5 * c_straight,
        "collision {c_best} vs straight {c_straight}"
    );
}

#[test]
fn exhaustive_commits_every_segment_and_replans_every_0_4_s() {
    let robot = [0.0, 0.0];
    let goal = [10.0, 0.0];
    let mut planner = Exhaustive::new(ExhaustiveConfig::default(), robot, goal);
    let mut p = robot;
    let mut applied = Vec::new();
    for k in 0..12 {
        let mut inp = input(p, goal, &[]);
        inp.time = k as f64 * DT;
        let st = planner.step(&inp).unwrap();
        assert_eq!(st.updated, k % 4 == 0, "step {k}");
        applied.push(st.control);
        p = [p[0] + st.control[0] * DT, p[1] + st.control[1] * DT];
    }
    // Latency: zeros for 0.4 s, then what the first search chose for its first free segment.
    assert!(applied[..4].iter().all(|u| *u == [0.0, 0.0]));
    assert!(
        applied[4..8].iter().all(|u| d2(*u, [1.2, 0.0]) < 1e-20),
        "{applied:?}"
    );
    // Without latency the first control already moves.
    let mut free = Exhaustive::new(
        ExhaustiveConfig {
            latency: false,
            ..ExhaustiveConfig::default()
        },
        robot,
        goal,
    );
    let st = free.step(&input(robot, goal, &[])).unwrap();
    assert!(d2(st.control, [1.2, 0.0]) < 1e-20, "{:?}", st.control);
}

/// Solves `A x = b` (small, dense) by Gaussian elimination with partial pivoting.
fn solve(mut a: Vec<Vec<f64>>, mut b: Vec<f64>) -> Vec<f64> {
    let n = b.len();
    for c in 0..n {
        let piv = (c..n)
            .max_by(|&i, &j| a[i][c].abs().total_cmp(&a[j][c].abs()))
            .unwrap();
        a.swap(c, piv);
        b.swap(c, piv);
        let pivot_row = a[c].clone();
        for r in c + 1..n {
            let f = a[r][c] / pivot_row[c];
            for (e, p) in a[r].iter_mut().zip(&pivot_row).skip(c) {
                *e -= f * p;
            }
            b[r] -= f * b[c];
        }
    }
    let mut x = vec![0.0; n];
    for r in (0..n).rev() {
        let s: f64 = (r + 1..n).map(|k| a[r][k] * x[k]).sum();
        x[r] = (b[r] - s) / a[r][r];
    }
    x
}

/// The LQ tracking problem of one axis solved as least squares over `u_1 … u_N`:
/// `min ½ Σ_{i=2}^{N+1} q (p_i − r_i)² + ½ Σ_{i=1}^{N} r u_i²`, with
/// `p_{i+1} = p_i + Δ v_i + ½Δ² a·u_i`, `v_{i+1} = v_i + Δ a·u_i` (double integrator, `a = 1`)
/// or `p_{i+1} = p_i + Δ u_i` (single). Returns `u_1`.
fn lq_oracle(double: bool, p1: f64, v1: f64, refs: &[f64], q: f64, r: f64, dl: f64) -> f64 {
    let n = refs.len() - 1;
    // p_i = c_i + Σ_j m_ij u_j.
    let mut rows = Vec::new();
    let mut rhs = Vec::new();
    for i in 2..=n + 1 {
        let mut m = vec![0.0; n];
        let steps = i - 1;
        let c = if double {
            p1 + v1 * dl * steps as f64
        } else {
            p1
        };
        for (j, e) in m.iter_mut().enumerate().take(steps) {
            // u_{j+1} acts from step j+1 to i.
            let after = (steps - 1 - j) as f64;
            *e = if double {
                0.5 * dl * dl + dl * dl * after
            } else {
                dl
            };
        }
        rows.push(m.iter().map(|x| x * q.sqrt()).collect::<Vec<_>>());
        rhs.push((refs[i - 1] - c) * q.sqrt());
    }
    for j in 0..n {
        let mut m = vec![0.0; n];
        m[j] = r.sqrt();
        rows.push(m);
        rhs.push(0.0);
    }
    let mut ata = vec![vec![0.0; n]; n];
    let mut atb = vec![0.0; n];
    for (row, b) in rows.iter().zip(&rhs) {
        for i in 0..n {
            atb[i] += row[i] * b;
            for j in 0..n {
                ata[i][j] += row[i] * row[j];
            }
        }
    }
    solve(ata, atb)[0]
}

#[test]
fn lq_tracker_is_the_least_squares_optimum() {
    let mut rng = Pcg64Mcg::seed_from_u64(7);
    for _ in 0..50 {
        let refs: Vec<f64> = (0..13).map(|_| uniform(&mut rng, -5.0, 5.0)).collect();
        let p = uniform(&mut rng, -3.0, 3.0);
        let v = uniform(&mut rng, -1.0, 1.0);
        let (q, r, dl) = (0.5, 0.2, 0.4);
        let single =
            bic::lq_first_input([[1.0, 0.0], [0.0, 0.0]], [dl, 0.0], q, r, [p, 0.0], &refs);
        let want = lq_oracle(false, p, 0.0, &refs, q, r, dl);
        assert!(
            (single - want).abs() < 1e-9 * (1.0 + want.abs()),
            "{single} vs {want}"
        );
        let double = bic::lq_first_input(
            [[1.0, dl], [0.0, 1.0]],
            [0.5 * dl * dl, dl],
            q,
            r,
            [p, v],
            &refs,
        );
        let want = lq_oracle(true, p, v, &refs, q, r, dl);
        assert!(
            (double - want).abs() < 1e-8 * (1.0 + want.abs()),
            "{double} vs {want}"
        );
    }
}

fn ped_at(p: [f64; 2]) -> Ped {
    Ped {
        origin: p,
        samples: Vec::new(),
    }
}

#[test]
fn bic_equals_the_lq_input_when_the_cell_is_not_active() {
    let robot = [0.5, -0.3];
    let goal = [4.0, 1.0];
    for plant in [BicPlant::Velocity, BicPlant::ReferenceAcceleration] {
        let cfg = BicConfig {
            plant,
            target_speed: 0.5,
            ..BicConfig::default()
        };
        let planner = Bic::new(cfg.clone(), robot, goal);
        // A pedestrian far away: the cell does not bind.
        let peds = [ped_at([30.0, 30.0])];
        let v = views(&peds);
        let d = planner.decide(&input(robot, goal, &v));
        assert!(d.feasible);
        assert!(
            d2(d.control, d.lq) < 1e-24,
            "{plant:?}: {:?} vs {:?}",
            d.control,
            d.lq
        );
        // The LQ input is the least-squares optimum of the tracking problem.
        let big_t = d2(robot, goal).sqrt() / 0.5;
        for axis in 0..2 {
            let refs: Vec<f64> = (0..=12)
                .map(|i| {
                    let w = (0.4 * i as f64 / big_t).clamp(0.0, 1.0);
                    robot[axis] + w * (goal[axis] - robot[axis])
                })
                .collect();
            let v0 = (goal[axis] - robot[axis]) / d2(robot, goal).sqrt() * 0.5;
            let want = match plant {
                BicPlant::Velocity => lq_oracle(false, robot[axis], 0.0, &refs, 0.5, 0.2, 0.4),
                BicPlant::ReferenceAcceleration => {
                    lq_oracle(true, robot[axis], v0, &refs, 0.5, 0.2, 0.4)
                }
            };
            assert!(want.abs() < 2.0);
            assert!(
                (d.lq[axis] - want).abs() < 1e-8,
                "{plant:?} axis {axis}: {} vs {want}",
                d.lq[axis]
            );
        }
    }
}

/// The buffered cell, from its definition: `n_i·q ≤ n_i·(p + a_i)/2 − 0.4` for every
/// pedestrian.
fn in_buffered_cell(q: [f64; 2], p: [f64; 2], peds: &[[f64; 2]]) -> bool {
    peds.iter().all(|a| {
        let r = [a[0] - p[0], a[1] - p[1]];
        let l = (r[0] * r[0] + r[1] * r[1]).sqrt();
        let n = [r[0] / l, r[1] / l];
        n[0] * q[0] + n[1] * q[1]
            <= n[0] * 0.5 * (p[0] + a[0]) + n[1] * 0.5 * (p[1] + a[1]) - 0.4 + 1e-9
    })
}

#[test]
fn bic_next_position_stays_in_the_buffered_cell() {
    // δ = the control step (default) and δ = one LQ step.
    for cell_dt in [None, Some(0.4)] {
        let delta = cell_dt.unwrap_or(DT);
        let cfg = BicConfig {
            cell_dt,
            ..BicConfig::default()
        };
        let mut rng = Pcg64Mcg::seed_from_u64(2024);
        let (mut checked, mut active, mut lq_outside, mut inside_start) = (0, 0, 0, 0);
        for _ in 0..3000 {
            let robot = [uniform(&mut rng, -1.0, 1.0), uniform(&mut rng, -1.0, 1.0)];
            let goal = [uniform(&mut rng, -8.0, 8.0), uniform(&mut rng, -8.0, 8.0)];
            let n = (rng.next_u64() % 7) as usize;
            let pos: Vec<[f64; 2]> = (0..n)
                .map(|_| [uniform(&mut rng, -3.0, 3.0), uniform(&mut rng, -3.0, 3.0)])
                .collect();
            let peds: Vec<Ped> = pos.iter().map(|p| ped_at(*p)).collect();
            let v = views(&peds);
            let planner = Bic::new(cfg.clone(), robot, goal);
            let d = planner.decide(&input(robot, goal, &v));
            let u = d.control;
            assert!(u[0].is_finite() && u[1].is_finite());
            assert!(d2(u, [0.0, 0.0]).sqrt() <= 2.0 + 1e-9, "{u:?}");
            if !d.feasible {
                continue;
            }
            checked += 1;
            let q = [robot[0] + delta * u[0], robot[1] + delta * u[1]];
            assert!(
                in_buffered_cell(q, robot, &pos),
                "δ {delta}: robot {robot:?} peds {pos:?} u {u:?}"
            );
            // Every point of the step too, when the robot starts in its cell.
            if in_buffered_cell(robot, robot, &pos) {
                inside_start += 1;
                for f in [0.25, 0.5, 0.75] {
                    let qf = [robot[0] + f * delta * u[0], robot[1] + f * delta * u[1]];
                    assert!(in_buffered_cell(qf, robot, &pos));
                }
            }
            let lq = [robot[0] + delta * d.lq[0], robot[1] + delta * d.lq[1]];
            if !in_buffered_cell(lq, robot, &pos) {
                lq_outside += 1;
            }
            if d2(u, d.lq) > 1e-12 {
                active += 1;
            }
        }
        // Power: the constraint bound often (a wrong, unprojected BIC would fail above), and
        // scenes both inside and outside the cell were checked.
        assert!(checked > 2500, "δ {delta}: {checked}");
        assert!(
            lq_outside > 300 && active >= lq_outside,
            "δ {delta}: {lq_outside} {active}"
        );
        assert!(
            inside_start > 500 && inside_start < checked,
            "δ {delta}: {inside_start}"
        );
    }
}

#[test]
fn bic_stops_short_of_a_standing_pedestrian() {
    let goal = [4.0, 0.0];
    let ped = [2.0, 0.0];
    let peds = [ped_at(ped)];
    let v = views(&peds);
    let mut planner = Bic::new(BicConfig::default(), [0.0, 0.0], goal);
    let mut p = [0.0, 0.0];
    let mut closest = f64::INFINITY;
    for k in 0..100 {
        let mut inp = input(p, goal, &v);
        inp.time = k as f64 * DT;
        inp.measured_at = (inp.time / 0.4).floor() * 0.4;
        let st = planner.step(&inp).unwrap();
        p = [p[0] + st.control[0] * DT, p[1] + st.control[1] * DT];
        closest = closest.min(d2(p, ped).sqrt());
    }
    assert!(closest >= 0.8 - 1e-9, "{closest}");
    assert!(d2(p, ped).sqrt() < 1.0, "stopped at {p:?}");
}

#[test]
fn polygon_projection_is_the_closest_point() {
    // Unit square, counter-clockwise.
    let sq = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
    assert_eq!(bic::project([0.5, 0.5], &sq), Some([0.5, 0.5]));
    assert_eq!(bic::project([2.0, 0.5], &sq), Some([1.0, 0.5]));
    assert_eq!(bic::project([-1.0, -2.0], &sq), Some([0.0, 0.0]));
    assert_eq!(bic::project([0.5, 0.5], &[]), None);
    // Against a dense grid of the clipped polygon's points.
    let h = bic::HalfPlane {
        n: [1.0 / 2f64.sqrt(), 1.0 / 2f64.sqrt()],
        b: 0.9,
    };
    let tri = bic::clip(&sq, &h);
    let mut rng = Pcg64Mcg::seed_from_u64(3);
    for _ in 0..200 {
        let q = [uniform(&mut rng, -1.0, 2.0), uniform(&mut rng, -1.0, 2.0)];
        let got = bic::project(q, &tri).unwrap();
        let mut best = f64::INFINITY;
        for i in 0..=200 {
            for j in 0..=200 {
                let x = [i as f64 / 200.0, j as f64 / 200.0];
                if h.excess(x) <= 0.0 {
                    best = best.min(d2(q, x));
                }
            }
        }
        assert!(h.excess(got) <= 1e-12);
        assert!(d2(q, got) <= best + 1e-12, "{q:?}: {got:?}");
        assert!(d2(q, got).sqrt() >= best.sqrt() - 0.0075, "{q:?}: {got:?}");
    }
}

#[test]
fn entropic_risk_between_mean_and_max() {
    let j = [1.0, 2.0, 4.0, 8.0, 3.5];
    let mean = j.iter().sum::<f64>() / 5.0;
    let direct = |s: f64| (j.iter().map(|x| (s * x).exp()).sum::<f64>() / 5.0).ln() / s;
    assert_eq!(entropic_risk(&j, 0.0), mean);
    assert!((entropic_risk(&j, 1e-9) - mean).abs() < 1e-6);
    for s in [-2.0, -0.3, 0.1, 0.5, 1.0, 3.0] {
        let r = entropic_risk(&j, s);
        assert!((r - direct(s)).abs() < 1e-12, "σ={s}: {r} vs {}", direct(s));
    }
    // σ → ∞: the maximum (the gap is at most ln N / σ); σ → −∞: the minimum.
    for s in [1e3, 1e6] {
        let r = entropic_risk(&j, s);
        assert!(r <= 8.0 + 1e-12 && 8.0 - r <= 5f64.ln() / s + 1e-12, "{r}");
        let r = entropic_risk(&j, -s);
        assert!(r >= 1.0 - 1e-12 && r - 1.0 <= 5f64.ln() / s + 1e-12, "{r}");
    }
    // Huge costs do not overflow; monotone in σ.
    assert!(
        (entropic_risk(&[1e6, 1e6 + 1.0], 1.0) - (1e6 + (0.5 * (1.0 + 1f64.exp())).ln())).abs()
            < 1e-6
    );
    let mut last = f64::NEG_INFINITY;
    for s in [-5.0, -1.0, 0.0, 0.5, 1.0, 5.0] {
        let r = entropic_risk(&j, s);
        assert!(r >= last);
        last = r;
    }
    assert!(entropic_risk(&[], 1.0).is_nan());
}

fn variance(v: &[f64]) -> f64 {
    let m = v.iter().sum::<f64>() / v.len() as f64;
    v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len() as f64
}

#[test]
fn entropic_search_scores_like_the_oracle_and_prefers_low_variance() {
    let robot = [0.0, 0.0];
    let goal = [8.0, 0.0];
    // One pedestrian whose forecast is bimodal: 3 of 30 samples stand on the robot's line
    // 0.8 m ahead, the others walk away.
    let mut ped = Ped::walking([1.6, 0.0], [0.0, 1.5], 30, 0.0);
    for s in ped.samples.iter_mut().take(3) {
        s.iter_mut().for_each(|x| *x = [0.8, 0.0]);
    }
    let peds = vec![ped];
    let v = views(&peds);
    let inp = input(robot, goal, &v);
    let chosen = |sigma: f64| {
        let planner = Entropic::new(
            EntropicConfig {
                sigma,
                latency: false,
                ..EntropicConfig::default()
            },
            robot,
            goal,
        );
        let cands = planner.candidates(&inp);
        assert_eq!(cands.len(), 17);
        for c in &cands {
            // Sampled costs against the oracle, risk against the direct formula.
            let want = per_sample_costs(&c.schedule, robot, robot, goal, 0.7, &peds);
            for (got, w) in c.costs.iter().zip(&want) {
                assert!((got - w.0).abs() < 1e-9 * w.0.max(1.0), "{got} vs {}", w.0);
            }
            assert!((c.risk - entropic_risk(&c.costs, sigma)).abs() < 1e-12);
        }
        let best = cands
            .iter()
            .enumerate()
            .min_by(|a, b| a.1.risk.total_cmp(&b.1.risk))
            .map(|(i, _)| i)
            .unwrap();
        (best, cands)
    };
    let (i0, c0) = chosen(0.0);
    let (i1, c1) = chosen(1.0);
    assert_ne!(i0, i1, "σ should change the choice in this scene");
    let var0 = variance(&c0[i0].costs);
    let var1 = variance(&c1[i1].costs);
    assert!(var1 < var0, "variance σ=1 {var1} vs σ=0 {var0}");
    let mean = |c: &[f64]| c.iter().sum::<f64>() / c.len() as f64;
    assert!(mean(&c1[i1].costs) >= mean(&c0[i0].costs));
    // The planner applies the chosen candidate's first control.
    let mut planner = Entropic::new(
        EntropicConfig {
            latency: false,
            ..EntropicConfig::default()
        },
        robot,
        goal,
    );
    let st = planner.step(&inp).unwrap();
    assert_eq!(st.control, c1[i1].schedule[0]);
}

#[test]
fn target_trajectory_and_forecast_interpolation() {
    let mut tr = TargetTrajectory::new([0.0, 0.0], 0.0, [3.0, 4.0], 1.0);
    assert_eq!(tr.at(-1.0), [0.0, 0.0]);
    assert!(d2(tr.at(2.5), [1.5, 2.0]) < 1e-24);
    assert_eq!(tr.at(9.0), [3.0, 4.0]);
    assert!(!tr.replan_if_deviated([1.0, 1.0], 1.0, 2.0, 1.0));
    assert!(tr.replan_if_deviated([0.0, 5.0], 1.0, 2.0, 1.0));
    assert_eq!(tr.at(1.0), [0.0, 5.0]);
    let ped = Ped::walking([1.0, 2.0], [1.0, -0.5], 4, 0.1);
    let v = views(std::slice::from_ref(&ped));
    for m in 0..4 {
        for k in 0..60 {
            let tau = k as f64 * 0.1;
            let got = v[0].position_at(m, tau, DT_PRED, Interpolation::Linear);
            assert!(d2(got, ped.at(m, tau)) < 1e-20, "m {m} τ {tau}");
            let zoh = v[0].position_at(m, tau, DT_PRED, Interpolation::ZeroOrderHold);
            let j = ((tau + 1e-9) / DT_PRED).floor();
            assert!(
                d2(zoh, ped.at(m, (j * DT_PRED).min(4.0))) < 1e-20,
                "zoh m {m} τ {tau}"
            );
        }
    }
}

#[test]
fn methods_parse_and_run_in_the_closed_loop() {
    assert!(drcc_host::cli::parse_method("rssac-free").is_err());
    let spec = drcc_host::predict::ForecastSpec::default();
    let crowd = drcc_host::scene::synthetic_crowd();
    let pred = drcc_host::forecasters::synthetic_predictor(&spec);
    let config = drcc_host::planners::drcc::controller_config(
        drcc_core::RiskModel::Paper,
        drcc_core::RiskAllocation::PerStep,
        0.05,
        &drcc_host::planners::drcc::ControlOptions::default(),
    );
    let setup = drcc_host::sim::RunSetup {
        start: [-5.0, -1.0],
        goal: [5.0, 1.0],
        duration: 3.0,
        config,
        spec,
        seed: 5,
        trace: true,
        backend: drcc_host::planners::Backend::Cpu,
    };
    for (name, updates) in [
        ("exhaustive", 8),
        ("exhaustive-free", 8),
        ("bic", 30),
        ("bic-lqstep", 30),
        ("bic-reference", 30),
        ("entropic", 30),
        ("entropic-free", 30),
        ("rssac", 30),
        ("rssac-sigma0", 30),
        ("rssac-reference", 30),
        ("rssac-reference-sigma0", 30),
        ("crowdnav", 8),
        ("crowdnav-reference", 8),
    ] {
        let m = drcc_host::cli::parse_method(name).unwrap();
        assert_eq!(m.name(), name);
        let out = drcc_host::sim::run_method(&crowd, &pred, &setup, &m).unwrap();
        assert_eq!(out.comp_ms.len(), updates, "{name}");
        let tr = out.trace.as_ref().unwrap();
        assert_eq!(tr.robot.len(), 31);
        assert_eq!(tr.snapshots.len(), 30);
        for w in tr.robot.windows(2) {
            assert!(d2(w[0], w[1]).sqrt() <= 0.2 + 1e-9, "{name}: {w:?}");
        }
        let again = drcc_host::sim::run_method(&crowd, &pred, &setup, &m).unwrap();
        assert_eq!(again.metrics, out.metrics, "{name} is deterministic");
        // The forecast reached the planners that use it.
        if m.uses_forecasts() {
            assert!(
                tr.snapshots[0]
                    .pedestrians
                    .iter()
                    .all(|p| !p.moments.is_empty())
            );
        }
        // It moved towards the goal (SARL, at 0.7 m/s, may first step aside from the head-on
        // walker: it moved at least 1 m).
        let start_d = d2(setup.start, setup.goal).sqrt();
        let end_d = d2(*tr.robot.last().unwrap(), setup.goal).sqrt();
        if name.starts_with("crowdnav") {
            let walked: f64 = tr.robot.windows(2).map(|w| d2(w[0], w[1]).sqrt()).sum();
            assert!(
                walked > 1.0 && end_d < start_d,
                "{name}: walked {walked} m, {start_d} -> {end_d}"
            );
        } else {
            assert!(end_d < start_d - 0.5, "{name}: {start_d} -> {end_d}");
        }
    }
    // DRCC-MPC through run_method is run().
    let a = drcc_host::sim::run(&crowd, &pred, &setup).unwrap();
    let b = drcc_host::sim::run_method(&crowd, &pred, &setup, &Method::Drcc).unwrap();
    assert_eq!(a.metrics, b.metrics);
}

#[test]
fn eval_runs_baselines_once_per_start_with_their_label() {
    use drcc_host::eval::{self, EvalOptions};
    let d = common::data();
    let base = EvalOptions {
        runs: vec![9, 10],
        scenes: vec![drcc_host::data::SceneName::Hotel],
        epsilons: vec![0.05, 0.1],
        progress: false,
        ..EvalOptions::default()
    };
    let sarl =
        drcc_host::planners::SarlModel::load(&drcc_host::planners::sarl::default_model_path())
            .unwrap();
    let rows = eval::all_methods(&base, Some(&sarl));
    let recs = eval::evaluate_set(&d, &base, &rows).unwrap();
    // DRCC-MPC paper model (paper CEM and smooth), tight, exact, Gaussian: 2 ε × 2 runs; two
    // BIC rows, two SARL rows, the two exhaustive searches, three RSSAC rows, the entropic
    // search, mean-only: 2 runs.
    assert_eq!(recs.len(), 5 * 4 + 11 * 2);
    let s = eval::summarize(&recs);
    assert_eq!(s.len(), 5 * 2 + 11);
    for r in &recs {
        assert!(r.error.is_none(), "{r:?}");
        // Run 10 starts in collision on Hotel.
        assert_eq!(r.excluded, r.run == 10);
    }
    let free: Vec<&eval::RunRecord> = recs.iter().filter(|r| r.epsilon == 0.0).collect();
    assert_eq!(free.len(), 22);
    assert_eq!(free.iter().filter(|r| r.method == "BIC").count(), 2);
    for prefix in [
        "BIC (reference accel.-as-velocity)",
        "Exhaustive search (9 primitives × 4 segments, no latency)",
        "Exhaustive search (9 primitives × 4 segments) ",
        "RSSAC (σ = 0)",
        "RSSAC (σ = 1)",
        "RSSAC (σ = 1, reference double-integrator costates)",
        "CrowdNav (SARL)",
        "CrowdNav (SARL, reference accel.-as-velocity)",
        "Entropic-risk search",
    ] {
        assert_eq!(
            free.iter().filter(|r| r.method.starts_with(prefix)).count(),
            2,
            "{prefix}"
        );
    }
    assert!(free.iter().any(|r| r.method.contains("mean-only")));
    // The ε-free rows use the first ε's seed: the same forecasts as that DRCC-MPC row.
    let seed9 = drcc_host::seeds::run_seed("hotel", 9, 0.05);
    assert!(free.iter().filter(|r| r.run == 9).all(|r| r.seed == seed9));
    let md = eval::report::comparison_markdown(&s, "## t");
    assert!(md.contains("### Hotel"), "{md}");
    assert!(md.contains("| – |"));
}
