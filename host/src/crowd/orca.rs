//! ORCA: optimal reciprocal collision avoidance (J. van den Berg, S. J. Guy, M. Lin,
//! D. Manocha, "Reciprocal n-body collision avoidance", Robotics Research, STAR 70, 2011), as
//! RVO2 (`snape/RVO2`, `src/Agent.cc`: `computeNeighbors`, `computeNewVelocity`,
//! `linearProgram1/2/3`) computes it.
//!
//! One human's step: the other agents whose centres are closer than
//! [`OrcaParams::neighbour_dist`], at most [`OrcaParams::max_neighbours`] of them, nearest
//! first, each give one half-plane of velocities that avoid it for
//! [`OrcaParams::time_horizon`] seconds, placed at `v + ½u` (each agent takes half the
//! avoidance: the reciprocal rule); the new velocity is the one nearest the preferred velocity
//! in all half-planes within the speed limit (the 2-D linear program), or, when they have no
//! common point, the one that minimises the largest violation (the 3-D fallback). With no
//! neighbour the program has no constraint and returns the preferred velocity clipped to the
//! speed limit, so a human who meets no one walks an exact straight line.
//!
//! Two implementations ([`OrcaSolver`]):
//! - **`Rvo2`, the default**: RVO2's agent code ported line by line in `f64` (module `rvo2`
//!   below, about 200 lines). An exception to "use the crate": `dodgy_2d`, the maintained
//!   Rust port, differs from RVO2 where it matters for a crowd. For a neighbour whose velocity
//!   obstacle does not contain the current relative velocity, RVO2 places the half-plane at
//!   `v + ½u` (`orcaLine.point = velocity_ + 0.5f * u`, always), `dodgy_2d` at `v + u` (its
//!   "responsibility" is ½ only inside the obstacle), which lets both agents of a pair take the
//!   whole margin at once. Measured on 1000 circle-crossing episodes of 5 to 20 humans
//!   (`host/tests/reactive.rs`, every agent a neighbour): with `dodgy_2d` two humans' disks
//!   overlapped (by up to 3.9 cm) in 138 episodes, with the port in none (closest gap 1.1 cm).
//! - **`Dodgy`**: `dodgy_2d` 0.5.0 (`f32`), kept as the independent cross-check of the port:
//!   on a collision course (inside the obstacle, where the two rules agree) they give the same
//!   velocity to 1e-4 m/s, outside they differ as described (a test of this module). Pinned at
//!   0.5.0: 0.5.1 and later depend on `rand` 0.9 (a second `rand_core` major version in this
//!   tree, which keeps one) and draw from the thread's OS-seeded generator when two agents
//!   stand on the same point, which would make a run depend on more than its seed.
//!
//! Exactly on the line through a walker and a standing agent ORCA's program stalls, as RVO2's
//! does (its examples perturb the preferred velocity at random; CrowdNav's perturbation is
//! commented out). Nothing here perturbs: the runs are a function of their seeds.

use std::borrow::Cow;

use dodgy_2d::{Agent, AvoidanceOptions, Vec2};

use super::{AgentState, CrowdError, clip_speed, non_negative, positive};

/// ORCA's parameters (RVO2's `neighborDist`, `maxNeighbors`, `timeHorizon`, and the margin
/// CrowdNav adds to every radius).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OrcaParams {
    /// Largest centre distance (m) of an agent taken into account (CrowdNav: 10).
    pub neighbour_dist: f64,
    /// Most agents taken into account, nearest first (CrowdNav: 10; the default: all;
    /// 0 = a crowd that cannot react).
    pub max_neighbours: usize,
    /// Time (s) for which the chosen velocity is safe against the neighbours (CrowdNav: 5).
    pub time_horizon: f64,
    /// Added to every agent's radius (m) (CrowdNav: `radius + 0.01 + safety_space`, with
    /// `safety_space = 0`).
    pub radius_margin: f64,
    /// Which implementation computes the step.
    pub solver: OrcaSolver,
}

/// Which ORCA implementation computes a step ([module docs](self)).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum OrcaSolver {
    /// RVO2's `computeNewVelocity` and linear programs, ported line by line in `f64`
    /// (the default).
    #[default]
    Rvo2,
    /// The `dodgy_2d` crate (0.5.0): `f32`, and its half-plane outside a velocity obstacle at
    /// `v + u` where RVO2 has `v + ½u`.
    Dodgy,
}

impl OrcaParams {
    /// The crowd's: CrowdNav's with every agent a neighbour, which is what CrowdNav's own
    /// comment asks of its values ("set them to be large enough so that all agents will be
    /// considered as neighbors") and what its 10 are for up to 11 agents. With more, 10 is not
    /// enough: over 1000 circle-crossing episodes of 5 to 20 humans two humans' disks overlapped
    /// in 50 episodes (all of 16 to 20 humans, by up to 2.9 cm) with 10 neighbours, in none with
    /// all (`host/tests/reactive.rs`). The measured tables of `docs/reactive-crowds.md` ran
    /// with 10; there the two give the same records.
    pub const DEFAULT: Self = Self {
        max_neighbours: usize::MAX,
        ..Self::CROWDNAV
    };

    /// CrowdNav's values (`crowd_sim/envs/policy/orca.py`, `ORCA.__init__` and `predict`).
    pub const CROWDNAV: Self = Self {
        neighbour_dist: 10.0,
        max_neighbours: 10,
        time_horizon: 5.0,
        radius_margin: 0.01,
        solver: OrcaSolver::Rvo2,
    };

    /// Checks every parameter (named `orca.…`).
    pub fn check(&self) -> Result<(), CrowdError> {
        non_negative("orca.neighbour_dist", self.neighbour_dist)?;
        positive("orca.time_horizon", self.time_horizon)?;
        non_negative("orca.radius_margin", self.radius_margin)
    }
}

impl Default for OrcaParams {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// The neighbours RVO2's `computeNeighbors` keeps: centre distance below `neighbour_dist`,
/// the `max_neighbours` nearest (ties by index).
fn neighbours(me: &AgentState, others: &[AgentState], params: &OrcaParams) -> Vec<usize> {
    let range2 = params.neighbour_dist * params.neighbour_dist;
    let mut near: Vec<(f64, usize)> = others
        .iter()
        .enumerate()
        .map(|(j, o)| {
            let d2 =
                (o.position[0] - me.position[0]).powi(2) + (o.position[1] - me.position[1]).powi(2);
            (d2, j)
        })
        .filter(|(d2, _)| *d2 < range2)
        .collect();
    near.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    near.truncate(params.max_neighbours);
    near.into_iter().map(|(_, j)| j).collect()
}

/// The new velocity of the agent `me` among `others` ([module docs](self)): the velocity
/// nearest `preferred` that avoids its neighbours for the time horizon, with speed at most
/// `max_speed`, for a simulation step `dt` (which sets how fast an existing overlap is
/// resolved). Never `NaN`.
pub fn velocity(
    me: &AgentState,
    others: &[AgentState],
    preferred: [f64; 2],
    max_speed: f64,
    dt: f64,
    params: &OrcaParams,
) -> [f64; 2] {
    let near = neighbours(me, others, params);
    if near.is_empty() {
        return clip_speed(preferred, max_speed);
    }
    match params.solver {
        OrcaSolver::Rvo2 => rvo2::new_velocity(me, others, &near, preferred, max_speed, dt, params),
        OrcaSolver::Dodgy => dodgy(me, others, &near, preferred, max_speed, dt, params),
    }
}

fn dodgy_agent(s: &AgentState, margin: f64) -> Agent {
    Agent {
        position: Vec2::new(s.position[0] as f32, s.position[1] as f32),
        velocity: Vec2::new(s.velocity[0] as f32, s.velocity[1] as f32),
        radius: (s.radius + margin) as f32,
        avoidance_responsibility: 1.0,
    }
}

/// The same step through `dodgy_2d` ([`OrcaSolver::Dodgy`]).
fn dodgy(
    me: &AgentState,
    others: &[AgentState],
    near: &[usize],
    preferred: [f64; 2],
    max_speed: f64,
    dt: f64,
    params: &OrcaParams,
) -> [f64; 2] {
    let mine = dodgy_agent(me, params.radius_margin);
    let neighbours: Vec<Cow<'_, Agent>> = near
        .iter()
        .map(|&j| {
            let mut a = dodgy_agent(&others[j], params.radius_margin);
            if a.position == mine.position {
                // On the same point the obstacle has no direction (0.5.5 draws a random one):
                // a fixed one instead, so the run stays a function of its seed.
                a.position.x += 1e-4;
            }
            Cow::Owned(a)
        })
        .collect();
    let opts = AvoidanceOptions {
        obstacle_margin: 0.0,
        time_horizon: params.time_horizon as f32,
        obstacle_time_horizon: params.time_horizon as f32,
    };
    let v = mine.compute_avoiding_velocity(
        &neighbours,
        &[],
        Vec2::new(preferred[0] as f32, preferred[1] as f32),
        max_speed as f32,
        dt as f32,
        &opts,
    );
    if v.x.is_finite() && v.y.is_finite() {
        [f64::from(v.x), f64::from(v.y)]
    } else {
        [0.0, 0.0]
    }
}

/// RVO2's `Agent::computeNewVelocity` for agents (no obstacles) and its linear programs
/// `linearProgram1/2/3`, line by line in `f64` (`snape/RVO2`, `src/Agent.cc`).
mod rvo2 {
    use super::{AgentState, OrcaParams};

    /// RVO2's `RVO_EPSILON`.
    const EPSILON: f64 = 0.00001;

    type V = [f64; 2];

    fn sub(a: V, b: V) -> V {
        [a[0] - b[0], a[1] - b[1]]
    }
    fn add(a: V, b: V) -> V {
        [a[0] + b[0], a[1] + b[1]]
    }
    fn mul(a: V, k: f64) -> V {
        [a[0] * k, a[1] * k]
    }
    fn dot(a: V, b: V) -> f64 {
        a[0] * b[0] + a[1] * b[1]
    }
    fn det(a: V, b: V) -> f64 {
        a[0] * b[1] - a[1] * b[0]
    }
    fn abs_sq(a: V) -> f64 {
        dot(a, a)
    }
    fn normalize(a: V) -> V {
        let n = abs_sq(a).sqrt();
        if n > 0.0 { mul(a, 1.0 / n) } else { [1.0, 0.0] }
    }

    /// A half-plane: the velocities left of `direction` through `point`.
    #[derive(Clone, Copy, Debug)]
    struct Line {
        point: V,
        direction: V,
    }

    /// The ORCA half-plane of `me` against `other` (`computeNewVelocity`'s agent loop).
    fn orca_line(me: &AgentState, other: &AgentState, tau: f64, dt: f64, margin: f64) -> Line {
        let rel_pos = sub(other.position, me.position);
        let rel_vel = sub(me.velocity, other.velocity);
        let dist_sq = abs_sq(rel_pos);
        let r = me.radius + other.radius + 2.0 * margin;
        let r_sq = r * r;
        let (direction, u);
        if dist_sq > r_sq {
            let inv_tau = 1.0 / tau;
            let w = sub(rel_vel, mul(rel_pos, inv_tau));
            let w_len_sq = abs_sq(w);
            let dot1 = dot(w, rel_pos);
            if dot1 < 0.0 && dot1 * dot1 > r_sq * w_len_sq {
                // Project on the cut-off circle.
                let w_len = w_len_sq.sqrt();
                let unit_w = mul(w, 1.0 / w_len);
                direction = [unit_w[1], -unit_w[0]];
                u = mul(unit_w, r * inv_tau - w_len);
            } else {
                // Project on the legs.
                let leg = (dist_sq - r_sq).sqrt();
                direction = if det(rel_pos, w) > 0.0 {
                    mul(
                        [
                            rel_pos[0] * leg - rel_pos[1] * r,
                            rel_pos[0] * r + rel_pos[1] * leg,
                        ],
                        1.0 / dist_sq,
                    )
                } else {
                    mul(
                        [
                            rel_pos[0] * leg + rel_pos[1] * r,
                            -rel_pos[0] * r + rel_pos[1] * leg,
                        ],
                        -1.0 / dist_sq,
                    )
                };
                let dot2 = dot(rel_vel, direction);
                u = sub(mul(direction, dot2), rel_vel);
            }
        } else {
            // Collision: project on the cut-off circle of the time step.
            let inv_dt = 1.0 / dt;
            let w = sub(rel_vel, mul(rel_pos, inv_dt));
            let w_len = abs_sq(w).sqrt();
            let unit_w = normalize(w);
            direction = [unit_w[1], -unit_w[0]];
            u = mul(unit_w, r * inv_dt - w_len);
        }
        Line {
            point: add(me.velocity, mul(u, 0.5)),
            direction,
        }
    }

    /// `linearProgram1`: the optimum on line `no` within the disk of `radius` and the lines
    /// before it.
    fn lp1(lines: &[Line], no: usize, radius: f64, opt: V, direction_opt: bool) -> Option<V> {
        let l = lines[no];
        let dot_p = dot(l.point, l.direction);
        let disc = dot_p * dot_p + radius * radius - abs_sq(l.point);
        if disc < 0.0 {
            return None;
        }
        let sq = disc.sqrt();
        let (mut t_left, mut t_right) = (-dot_p - sq, -dot_p + sq);
        for li in &lines[..no] {
            let denominator = det(l.direction, li.direction);
            let numerator = det(li.direction, sub(l.point, li.point));
            if denominator.abs() <= EPSILON {
                if numerator < 0.0 {
                    return None;
                }
                continue;
            }
            let t = numerator / denominator;
            if denominator >= 0.0 {
                t_right = t_right.min(t);
            } else {
                t_left = t_left.max(t);
            }
            if t_left > t_right {
                return None;
            }
        }
        let at = |t: f64| add(l.point, mul(l.direction, t));
        Some(if direction_opt {
            if dot(opt, l.direction) > 0.0 {
                at(t_right)
            } else {
                at(t_left)
            }
        } else {
            let t = dot(l.direction, sub(opt, l.point));
            if t < t_left {
                at(t_left)
            } else if t > t_right {
                at(t_right)
            } else {
                at(t)
            }
        })
    }

    /// `linearProgram2`: the velocity nearest `opt` in every half-plane and the disk; the
    /// index of the first line it failed on (`lines.len()` if none) and the result so far.
    fn lp2(lines: &[Line], radius: f64, opt: V, direction_opt: bool, result: &mut V) -> usize {
        *result = if direction_opt {
            mul(opt, radius)
        } else if abs_sq(opt) > radius * radius {
            mul(normalize(opt), radius)
        } else {
            opt
        };
        for i in 0..lines.len() {
            if det(lines[i].direction, sub(lines[i].point, *result)) > 0.0 {
                match lp1(lines, i, radius, opt, direction_opt) {
                    Some(r) => *result = r,
                    None => return i,
                }
            }
        }
        lines.len()
    }

    /// `linearProgram3`: when the half-planes have no common point, the velocity that
    /// minimises the largest violation, from line `begin` on.
    fn lp3(lines: &[Line], begin: usize, radius: f64, result: &mut V) {
        let mut distance = 0.0;
        for i in begin..lines.len() {
            if det(lines[i].direction, sub(lines[i].point, *result)) > distance {
                let mut proj: Vec<Line> = Vec::with_capacity(i);
                for j in 0..i {
                    let d = det(lines[i].direction, lines[j].direction);
                    let point = if d.abs() <= EPSILON {
                        if dot(lines[i].direction, lines[j].direction) > 0.0 {
                            continue;
                        }
                        mul(add(lines[i].point, lines[j].point), 0.5)
                    } else {
                        add(
                            lines[i].point,
                            mul(
                                lines[i].direction,
                                det(lines[j].direction, sub(lines[i].point, lines[j].point)) / d,
                            ),
                        )
                    };
                    proj.push(Line {
                        point,
                        direction: normalize(sub(lines[j].direction, lines[i].direction)),
                    });
                }
                let temp = *result;
                let opt = [-lines[i].direction[1], lines[i].direction[0]];
                if lp2(&proj, radius, opt, true, result) < proj.len() {
                    *result = temp;
                }
                distance = det(lines[i].direction, sub(lines[i].point, *result));
            }
        }
    }

    /// `computeNewVelocity` against the neighbours `near` of `others`.
    pub(super) fn new_velocity(
        me: &AgentState,
        others: &[AgentState],
        near: &[usize],
        preferred: V,
        max_speed: f64,
        dt: f64,
        params: &OrcaParams,
    ) -> V {
        let lines: Vec<Line> = near
            .iter()
            .map(|&j| {
                orca_line(
                    me,
                    &others[j],
                    params.time_horizon,
                    dt,
                    params.radius_margin,
                )
            })
            .collect();
        let mut result = [0.0, 0.0];
        let fail = lp2(&lines, max_speed, preferred, false, &mut result);
        if fail < lines.len() {
            lp3(&lines, fail, max_speed, &mut result);
        }
        if result[0].is_finite() && result[1].is_finite() {
            result
        } else {
            [0.0, 0.0]
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(p: [f64; 2], v: [f64; 2]) -> AgentState {
        AgentState {
            position: p,
            velocity: v,
            radius: 0.3,
        }
    }

    fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
    }

    /// Alone, the preferred velocity clipped to the speed limit (RVO2's linear program with no
    /// constraint), exactly.
    #[test]
    fn alone_the_preferred_velocity_clipped() {
        let me = at([0.0, 0.0], [0.0, 0.0]);
        let p = OrcaParams::CROWDNAV;
        assert_eq!(velocity(&me, &[], [0.3, 0.4], 1.0, 0.1, &p), [0.3, 0.4]);
        assert_eq!(velocity(&me, &[], [3.0, 4.0], 1.0, 0.1, &p), [0.6, 0.8]);
        // A neighbour beyond neighbour_dist is not one.
        let far = at([10.5, 0.0], [0.0, 0.0]);
        assert_eq!(velocity(&me, &[far], [1.0, 0.0], 1.0, 0.1, &p), [1.0, 0.0]);
    }

    /// A velocity that stays clear of every neighbour for the horizon is kept (ORCA only
    /// changes a velocity that would collide within τ).
    #[test]
    fn a_safe_velocity_is_kept() {
        let me = at([0.0, 0.0], [1.0, 0.0]);
        let beside = at([0.0, 2.0], [1.0, 0.0]);
        let v = velocity(&me, &[beside], [1.0, 0.0], 1.0, 0.1, &OrcaParams::CROWDNAV);
        assert!(dist(v, [1.0, 0.0]) < 1e-6, "{v:?}");
    }

    /// Two agents head on, each running ORCA: they pass each other without touching, both at
    /// most at their speed limit, mirror images of each other (the reciprocal rule: each takes
    /// half), and both arrive.
    #[test]
    fn head_on_pair_pass_symmetrically() {
        let p = OrcaParams::CROWDNAV;
        let (mut a, mut b) = (at([-4.0, 0.01], [0.0; 2]), at([4.0, -0.01], [0.0; 2]));
        let (ga, gb) = ([4.0, 0.01], [-4.0, -0.01]);
        let mut min_d = f64::INFINITY;
        for _ in 0..200 {
            let pref = |s: &AgentState, g: [f64; 2]| {
                let e = [g[0] - s.position[0], g[1] - s.position[1]];
                clip_speed(e, 1.0)
            };
            let va = velocity(&a, &[b], pref(&a, ga), 1.0, 0.1, &p);
            let vb = velocity(&b, &[a], pref(&b, gb), 1.0, 0.1, &p);
            assert!(dist(va, [0.0; 2]) <= 1.0 + 1e-5 && dist(vb, [0.0; 2]) <= 1.0 + 1e-5);
            // Point symmetry about the origin.
            assert!((va[0] + vb[0]).abs() < 1e-4 && (va[1] + vb[1]).abs() < 1e-4);
            a = at(
                [a.position[0] + va[0] * 0.1, a.position[1] + va[1] * 0.1],
                va,
            );
            b = at(
                [b.position[0] + vb[0] * 0.1, b.position[1] + vb[1] * 0.1],
                vb,
            );
            min_d = min_d.min(dist(a.position, b.position));
        }
        assert!(min_d >= 0.6, "closest approach {min_d} < 2 r");
        assert!(dist(a.position, ga) < 0.05 && dist(b.position, gb) < 0.05);
    }

    /// A standing agent that does not move (the robot) forces the walker, which takes only
    /// half the avoidance per step, around it: no overlap beyond the half-share, and arrival.
    /// (Exactly on the line through both, ORCA's linear program stalls, as RVO2's does: its
    /// examples break the symmetry with a random perturbation of the preferred velocity, and
    /// CrowdNav's is commented out. 5 cm off the line it goes round.)
    #[test]
    fn goes_around_a_standing_agent() {
        let p = OrcaParams::CROWDNAV;
        let wall = at([0.0, 0.0], [0.0; 2]);
        let mut me = at([-3.0, 0.05], [0.0; 2]);
        let goal = [3.0, 0.05];
        let mut min_d = f64::INFINITY;
        for _ in 0..200 {
            let e = [goal[0] - me.position[0], goal[1] - me.position[1]];
            let v = velocity(&me, &[wall], clip_speed(e, 1.0), 1.0, 0.1, &p);
            me = at(
                [me.position[0] + v[0] * 0.1, me.position[1] + v[1] * 0.1],
                v,
            );
            min_d = min_d.min(dist(me.position, wall.position));
        }
        assert!(min_d > 0.6 * 0.5, "went through: closest {min_d}");
        assert!(dist(me.position, goal) < 0.05, "stuck at {:?}", me.position);
    }

    /// On the same point the velocity is finite and does not depend on anything but the input.
    #[test]
    fn coincident_agents_are_deterministic() {
        let p = OrcaParams::CROWDNAV;
        let a = at([1.0, 1.0], [0.0; 2]);
        let v = velocity(&a, &[a], [1.0, 0.0], 1.0, 0.1, &p);
        assert!(v[0].is_finite() && v[1].is_finite());
        assert_eq!(v, velocity(&a, &[a], [1.0, 0.0], 1.0, 0.1, &p));
    }

    /// The port against an independent implementation of the same paper: on a collision
    /// course (the current relative velocity inside the velocity obstacle, where `dodgy_2d`
    /// and RVO2 both place the half-plane at `v + ½u`), with one neighbour, the two give the
    /// same velocity up to `dodgy_2d`'s `f32` (1e-4 m/s), in 500 random configurations.
    #[test]
    fn the_rvo2_port_agrees_with_dodgy_2d_on_a_collision_course() {
        use rand_core::SeedableRng;
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(21);
        let mut u = || drcc_core::rng::uniform(&mut rng);
        let (mut compared, mut worst) = (0, 0.0f64);
        let (mut outside, mut outside_differ) = (0, 0);
        while compared < 500 || outside < 100 {
            // Neighbour 1–4 m ahead along a random bearing, both walking at each other.
            let bearing = u() * std::f64::consts::TAU;
            let d = 1.0 + 3.0 * u();
            let e = [bearing.cos(), bearing.sin()];
            let speed = 0.1 + 0.9 * u();
            let me = at([0.0, 0.0], [e[0] * speed, e[1] * speed]);
            let off = 0.2 * (u() - 0.5);
            let other = at(
                [e[0] * d - e[1] * off, e[1] * d + e[0] * off],
                [-e[0] * speed, -e[1] * speed],
            );
            let mut p = OrcaParams::CROWDNAV;
            let pref = [e[0], e[1]];
            let ours = velocity(&me, &[other], pref, 1.0, 0.1, &p);
            p.solver = OrcaSolver::Dodgy;
            let theirs = velocity(&me, &[other], pref, 1.0, 0.1, &p);
            // Head on at closing speed 2v, the disks (0.62 m) touch after (d − 0.62)/2v: inside
            // the obstacle of horizon 5 s when that is clearly less than 5 s.
            let contact = (d - 0.62) / (2.0 * speed);
            if contact < 4.5 {
                worst = worst.max(dist(ours, theirs));
                compared += 1;
            } else if contact > 5.5 {
                // Outside: the documented difference (v + u against v + ½u).
                outside += 1;
                outside_differ += usize::from(dist(ours, theirs) > 1e-3);
            }
        }
        assert!(worst < 1e-4, "the two differ by {worst} m/s");
        assert!(
            outside > 20 && outside_differ * 2 > outside,
            "{outside_differ} of {outside}"
        );
    }

    /// max_neighbours keeps the nearest: with one neighbour allowed, the far agent is ignored.
    #[test]
    fn nearest_neighbours_are_kept() {
        let mut p = OrcaParams::CROWDNAV;
        p.max_neighbours = 1;
        let me = at([0.0, 0.0], [1.0, 0.0]);
        let near = at([0.0, 3.0], [0.0, 0.0]);
        let blocking = at([2.0, 0.0], [0.0, 0.0]);
        assert!(
            dist(
                velocity(&me, &[blocking, near], [1.0, 0.0], 1.0, 0.1, &p),
                [1.0, 0.0]
            ) > 0.01
        );
        let v = velocity(
            &me,
            &[near, at([9.0, 0.0], [0.0; 2])],
            [1.0, 0.0],
            1.0,
            0.1,
            &p,
        );
        assert!(dist(v, [1.0, 0.0]) < 1e-6, "{v:?}");
        p.max_neighbours = 0;
        assert_eq!(
            velocity(&me, &[blocking], [1.0, 0.0], 1.0, 0.1, &p),
            [1.0, 0.0]
        );
    }
}
