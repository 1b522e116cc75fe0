//! Where the simulated humans start and go: CrowdNav's circle and square crossing
//! (`vita-epfl/CrowdNav`, `crowd_sim/envs/crowd_sim.py`, `generate_circle_crossing_human`,
//! `generate_square_crossing_human`; parameters from `crowd_nav/configs/env.config`), and a
//! crowd seeded from a recording (the pedestrians of an ETH/UCY window start where the
//! recording has them and head for where it ends them).

use rand_core::SeedableRng;
use rand_pcg::Pcg64Mcg;

use crate::replay::Crowd;

use super::{CrowdError, Human, positive};

/// CrowdNav's episode parameters (`env.config`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CrowdNavParams {
    /// Humans (`human_num`, 5; the issue asks 5–20).
    pub humans: usize,
    /// Circle radius (m) (`circle_radius = 4`); the robot goes from `(0, −R)` to `(0, R)`.
    pub circle_radius: f64,
    /// Side of the square crossing's square (m) (`square_width = 10`).
    pub square_width: f64,
    /// Human radius (m) (`[humans] radius = 0.3`).
    pub human_radius: f64,
    /// Human preferred speed (m/s) (`[humans] v_pref = 1`).
    pub human_v_pref: f64,
    /// Robot radius (m) (`[robot] radius = 0.3`).
    pub robot_radius: f64,
    /// Robot preferred (and here, largest) speed (m/s) (`[robot] v_pref = 1`).
    pub robot_v_pref: f64,
    /// Discomfort distance (m) (`discomfort_dist = 0.2`): the gap between disks below which
    /// CrowdNav counts "danger", and the extra spacing of the placement.
    pub discomfort_dist: f64,
    /// Time limit (s) (`time_limit = 25`).
    pub time_limit: f64,
}

impl Default for CrowdNavParams {
    fn default() -> Self {
        Self {
            humans: 5,
            circle_radius: 4.0,
            square_width: 10.0,
            human_radius: 0.3,
            human_v_pref: 1.0,
            robot_radius: 0.3,
            robot_v_pref: 1.0,
            discomfort_dist: 0.2,
            time_limit: 25.0,
        }
    }
}

/// Most humans one scenario takes.
pub const MAX_HUMANS: usize = 64;

/// Placement attempts per human before the scenario is declared too crowded.
const ATTEMPTS: usize = 10_000;

impl CrowdNavParams {
    /// Checks every parameter, and that `humans` fit on the circle: each needs an arc of
    /// `2 r_h + d_disc` (their disks and the discomfort gap) on a circle of circumference
    /// `2πR`, less the two arcs the robot's start and goal take.
    pub fn check(&self) -> Result<(), CrowdError> {
        positive("--circle-radius", self.circle_radius)?;
        positive("square width", self.square_width)?;
        positive("human radius", self.human_radius)?;
        positive("human preferred speed", self.human_v_pref)?;
        positive("robot radius", self.robot_radius)?;
        positive("robot speed", self.robot_v_pref)?;
        super::non_negative("discomfort distance", self.discomfort_dist)?;
        positive("time limit", self.time_limit)?;
        if self.humans == 0 || self.humans > MAX_HUMANS {
            return Err(CrowdError::new(
                "--humans",
                format!("= {}: must be in 1..={MAX_HUMANS}", self.humans),
            ));
        }
        let fit = self.circle_capacity();
        if self.humans > fit {
            return Err(CrowdError::new(
                "--humans",
                format!(
                    "= {}: at most {fit} fit on a circle of radius {} m ({} m disks {} m apart, \
                     the robot's start and goal kept clear); a larger --circle-radius takes more",
                    self.humans,
                    self.circle_radius,
                    2.0 * self.human_radius,
                    self.discomfort_dist
                ),
            ));
        }
        Ok(())
    }

    /// How many humans fit on the circle: each takes two arcs of `2 r_h + d` (its start and
    /// its goal, diametrically opposite, which CrowdNav's rule keeps clear of the others'
    /// starts and goals), the robot's start and goal take `2 (r_h + r_r + d)`:
    /// `⌊(2πR − 2 (r_h + r_r + d))/(2 (2 r_h + d))⌋`, 14 for CrowdNav's sizes. (The placement
    /// noise of ±v_pref/2 off the circle leaves a little more room: measured, CrowdNav's rule
    /// fails to place 17 and more in 10 000 draws now and then.)
    pub fn circle_capacity(&self) -> usize {
        let arc = 2.0 * self.human_radius + self.discomfort_dist;
        let robot = 2.0 * (self.human_radius + self.robot_radius + self.discomfort_dist);
        let free = 2.0 * std::f64::consts::PI * self.circle_radius - robot;
        if free <= 0.0 {
            0
        } else {
            (free / (2.0 * arc)).floor() as usize
        }
    }

    /// The robot's start `(0, −R)` and goal `(0, R)`.
    pub fn robot(&self) -> ([f64; 2], [f64; 2]) {
        ([0.0, -self.circle_radius], [0.0, self.circle_radius])
    }
}

/// CrowdNav's two scenarios.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Layout {
    /// Humans on a circle of radius `R` (plus uniform noise of ±v_pref/2 per axis), goals
    /// diametrically opposite.
    CircleCrossing,
    /// Humans on one side of the y axis in the square `[−w/2, w/2]²`, goals on the other.
    SquareCrossing,
}

impl Layout {
    /// The name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Self::CircleCrossing => "circle-crossing",
            Self::SquareCrossing => "square-crossing",
        }
    }
}

/// A uniform draw in `[0, 1)` (53 bits), as numpy's `random()`.
fn uniform(rng: &mut Pcg64Mcg) -> f64 {
    drcc_core::rng::uniform(rng)
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

/// The humans of one episode of `layout`, drawn from a generator seeded by `seed`, by
/// CrowdNav's rejection rule: a candidate start is redrawn while it is closer than
/// `r_h + r_other + d_disc` to an agent placed before (the robot first) or to that agent's
/// goal (circle crossing; square crossing checks the start against positions and the goal
/// against goals). Humans stand at their goals when they arrive.
pub fn crowdnav_humans(
    layout: Layout,
    params: &CrowdNavParams,
    seed: u64,
) -> Result<Vec<Human>, CrowdError> {
    params.check()?;
    let mut rng = Pcg64Mcg::seed_from_u64(seed);
    let (robot, robot_goal) = params.robot();
    // (position, goal, radius) of everyone placed.
    let mut placed: Vec<([f64; 2], [f64; 2], f64)> = vec![(robot, robot_goal, params.robot_radius)];
    let r = params.human_radius;
    let mut humans = Vec::with_capacity(params.humans);
    for i in 0..params.humans {
        let mut found = None;
        for _ in 0..ATTEMPTS {
            let (start, goal) = match layout {
                Layout::CircleCrossing => {
                    let angle = uniform(&mut rng) * 2.0 * std::f64::consts::PI;
                    let nx = (uniform(&mut rng) - 0.5) * params.human_v_pref;
                    let ny = (uniform(&mut rng) - 0.5) * params.human_v_pref;
                    let p = [
                        params.circle_radius * angle.cos() + nx,
                        params.circle_radius * angle.sin() + ny,
                    ];
                    let clear = placed.iter().all(|&(q, g, rq)| {
                        let min = r + rq + params.discomfort_dist;
                        dist(p, q) >= min && dist(p, g) >= min
                    });
                    if !clear {
                        continue;
                    }
                    (p, [-p[0], -p[1]])
                }
                Layout::SquareCrossing => {
                    let sign = if uniform(&mut rng) > 0.5 { -1.0 } else { 1.0 };
                    let w = params.square_width;
                    let p = [
                        uniform(&mut rng) * w * 0.5 * sign,
                        (uniform(&mut rng) - 0.5) * w,
                    ];
                    let g = [
                        uniform(&mut rng) * w * 0.5 * -sign,
                        (uniform(&mut rng) - 0.5) * w,
                    ];
                    let clear = placed.iter().all(|&(q, qg, rq)| {
                        let min = r + rq + params.discomfort_dist;
                        dist(p, q) >= min && dist(g, qg) >= min
                    });
                    if !clear {
                        continue;
                    }
                    (p, g)
                }
            };
            found = Some((start, goal));
            break;
        }
        let Some((start, goal)) = found else {
            return Err(CrowdError::new(
                "--humans",
                format!(
                    "= {}: human {} could not be placed in {ATTEMPTS} draws ({})",
                    params.humans,
                    i + 1,
                    layout.name()
                ),
            ));
        };
        placed.push((start, goal, r));
        humans.push(Human {
            id: i as u32 + 1,
            start,
            goal,
            velocity: [0.0, 0.0],
            radius: r,
            v_pref: params.human_v_pref,
            enter_at: 0,
            leaves_at_goal: false,
        });
    }
    Ok(humans)
}

/// Speed (m/s) below which a recorded pedestrian counts as standing.
pub const STANDING_SPEED: f64 = 0.05;

/// The preferred speed (m/s) given to a standing pedestrian: it can step aside and return.
pub const STANDING_V_PREF: f64 = 0.5;

/// The humans of a data-seeded crowd: every pedestrian of `crowd` present at some check
/// `k·dt ≤ duration` enters at its first such check where the recording has it, heads for
/// the last point of its recorded track at its recorded mean speed (path length over
/// duration), and leaves when it arrives. A pedestrian whose recorded mean speed is below
/// [`STANDING_SPEED`] stands: its goal is its start, its preferred speed
/// [`STANDING_V_PREF`], and it stays. Every human has radius `radius`.
pub fn data_seeded(crowd: &Crowd, duration: f64, dt: f64, radius: f64) -> Vec<Human> {
    let steps = (duration / dt).round() as usize;
    let row_dt = crowd.clock.row_dt();
    let mut humans: Vec<Human> = Vec::new();
    for track in crowd.tracks() {
        if humans.iter().any(|h| h.id == track.id) {
            continue;
        }
        let Some((k, start)) =
            (0..=steps).find_map(|k| crowd.track_position(track, k as f64 * dt).map(|p| (k, p)))
        else {
            continue;
        };
        let n = track.points.len();
        let length: f64 = track.points.windows(2).map(|w| dist(w[0], w[1])).sum();
        let speed = if n > 1 {
            length / ((n - 1) as f64 * row_dt)
        } else {
            0.0
        };
        let end = track.points[n - 1];
        let (goal, v_pref, leaves) = if speed < STANDING_SPEED || dist(start, end) < 1e-9 {
            (start, STANDING_V_PREF, false)
        } else {
            (end, speed, true)
        };
        let d = dist(start, goal);
        let velocity = if leaves {
            [
                (goal[0] - start[0]) / d * v_pref,
                (goal[1] - start[1]) / d * v_pref,
            ]
        } else {
            [0.0, 0.0]
        };
        humans.push(Human {
            id: track.id,
            start,
            goal,
            velocity,
            radius,
            v_pref,
            enter_at: k,
            leaves_at_goal: leaves,
        });
    }
    humans.sort_by_key(|h| h.id);
    humans
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn circle_crossing_places_humans_as_crowdnav() {
        let p = CrowdNavParams {
            humans: 10,
            ..CrowdNavParams::default()
        };
        for seed in 0..50 {
            let hs = crowdnav_humans(Layout::CircleCrossing, &p, seed).unwrap();
            assert_eq!(hs.len(), 10);
            let (robot, goal) = p.robot();
            for (i, h) in hs.iter().enumerate() {
                // On the circle up to the ±0.5 m noise per axis, goal opposite.
                let r = dist(h.start, [0.0, 0.0]);
                assert!((r - 4.0).abs() <= 0.5 * 2f64.sqrt() + 1e-12, "{r}");
                assert_eq!(h.goal, [-h.start[0], -h.start[1]]);
                assert!(dist(h.start, robot) >= 0.8 && dist(h.start, goal) >= 0.8);
                for o in &hs[..i] {
                    assert!(dist(h.start, o.start) >= 0.8 && dist(h.start, o.goal) >= 0.8);
                }
            }
            assert_eq!(
                hs,
                crowdnav_humans(Layout::CircleCrossing, &p, seed).unwrap()
            );
        }
    }

    #[test]
    fn square_crossing_goes_across() {
        let p = CrowdNavParams::default();
        for seed in 0..50 {
            for h in crowdnav_humans(Layout::SquareCrossing, &p, seed).unwrap() {
                assert!(h.start[0] * h.goal[0] <= 0.0, "{h:?}");
                for v in [h.start, h.goal] {
                    assert!(v[0].abs() <= 5.0 && v[1].abs() <= 5.0);
                }
            }
        }
    }

    #[test]
    fn too_many_humans_or_bad_sizes_are_refused() {
        let p = CrowdNavParams {
            humans: 40,
            ..CrowdNavParams::default()
        };
        // 2π·4 = 25.13 m, less 2·0.8 for the robot, over 2 × 0.8 m a human: 14.
        assert_eq!(p.circle_capacity(), 14);
        let e = crowdnav_humans(Layout::CircleCrossing, &p, 1).unwrap_err();
        assert!(e.to_string().contains("at most 14 fit"), "{e}");
        // The capacity is placeable.
        let full = CrowdNavParams {
            humans: 14,
            ..CrowdNavParams::default()
        };
        for seed in 0..200 {
            crowdnav_humans(Layout::CircleCrossing, &full, seed).unwrap();
        }
        let e = crowdnav_humans(
            Layout::CircleCrossing,
            &CrowdNavParams {
                human_radius: -0.3,
                ..CrowdNavParams::default()
            },
            1,
        )
        .unwrap_err();
        assert_eq!(e.field, "human radius");
        let e = crowdnav_humans(
            Layout::CircleCrossing,
            &CrowdNavParams {
                human_v_pref: 0.0,
                ..CrowdNavParams::default()
            },
            1,
        )
        .unwrap_err();
        assert_eq!(e.field, "human preferred speed");
    }
}
