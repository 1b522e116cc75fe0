//! Pedestrians that react: a simulated crowd, beside the replay of [`crate::replay`], whose
//! humans walk to their goals and avoid each other and (if they can see it) the robot.
//!
//! Two models of how a human chooses its velocity, behind one [`CrowdKind`]:
//! - [`orca`]: optimal reciprocal collision avoidance (van den Berg et al. 2011), RVO2's
//!   agent code ported in `f64` (the `dodgy_2d` crate as its cross-check; the module docs say
//!   why the port), with CrowdNav's parameters;
//! - [`social_force`]: Helbing & Molnár's social force model (1995), a module of this crate.
//!
//! A [`ReactiveCrowd`] advances every human synchronously by one step `Δt` (the closed loop's
//! 0.1 s): each computes its new velocity from everyone's state at `t` (the robot included
//! when it is visible), then all move `p ← p + v·Δt`. What happened is written as it happens
//! into a [`Crowd`] record on the `Δt` grid ([`ReactiveCrowd::record`]), so the forecasters,
//! the neighbour states and the metrics read the simulated past exactly as they read a replay.
//! The scenarios that place the humans are [`scenario`]. Crowd layer: imports the data and
//! replay types only.

pub mod orca;
pub mod scenario;
pub mod social_force;

use crate::data::Track;
use crate::replay::{Clock, Crowd, Interpolation};

pub use orca::OrcaParams;
pub use social_force::SocialForceParams;

/// Which crowd the closed loop runs against.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum CrowdKind {
    /// The recorded pedestrians, replayed; they never react (the paper's protocol).
    #[default]
    Replay,
    /// Simulated humans choosing their velocity by ORCA ([`orca`]).
    Orca,
    /// Simulated humans moved by social forces ([`social_force`]).
    SocialForce,
}

impl CrowdKind {
    /// The name on the command line: `replay`, `orca`, `social-force`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Replay => "replay",
            Self::Orca => "orca",
            Self::SocialForce => "social-force",
        }
    }

    /// The kind named `s`.
    pub fn parse(s: &str) -> Option<Self> {
        [Self::Replay, Self::Orca, Self::SocialForce]
            .into_iter()
            .find(|k| k.name() == s)
    }

    /// Whether its pedestrians react (everything but the replay).
    pub fn reactive(self) -> bool {
        self != Self::Replay
    }
}

/// One simulated human: where it starts, where it goes and how.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Human {
    /// Id (unique in the crowd).
    pub id: u32,
    /// Position when it enters (m).
    pub start: [f64; 2],
    /// Goal (m).
    pub goal: [f64; 2],
    /// Velocity when it enters (m/s) (CrowdNav: zero; a data-seeded human: its preferred
    /// velocity, since it is already walking).
    pub velocity: [f64; 2],
    /// Radius of its disk (m) (CrowdNav: 0.3).
    pub radius: f64,
    /// Preferred speed `v_pref` (m/s) (CrowdNav: 1); ORCA's maximum speed, and the social
    /// force model's desired speed (its maximum is [`SocialForceParams::max_speed_factor`] ×).
    pub v_pref: f64,
    /// The step at which it enters (0 = present at the start).
    pub enter_at: usize,
    /// It leaves the scene when it reaches its goal (a data-seeded walker whose recording
    /// ends there) instead of standing at it (CrowdNav's humans).
    pub leaves_at_goal: bool,
}

/// The state of an agent (a human or the robot) as the others see it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AgentState {
    /// Position (m).
    pub position: [f64; 2],
    /// Velocity (m/s).
    pub velocity: [f64; 2],
    /// Radius (m).
    pub radius: f64,
}

/// How the humans of a [`ReactiveCrowd`] behave.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CrowdParams {
    /// The model ([`CrowdKind::Orca`] or [`CrowdKind::SocialForce`]).
    pub kind: CrowdKind,
    /// Whether the humans see (and so avoid) the robot. CrowdNav's default is an invisible
    /// robot (`env.config`, `[robot] visible = false`), its harder setting.
    pub robot_visible: bool,
    /// ORCA's parameters.
    pub orca: OrcaParams,
    /// The social force model's parameters.
    pub social_force: SocialForceParams,
    /// Arrival time `τ_a` (s) of the preferred velocity: toward the goal at speed
    /// `min(v_pref, d/τ_a)`, `d` the distance left. CrowdNav's is 1 s (its preferred velocity
    /// is `g − p` within 1 m of the goal: `orca.py`, `predict`); a data-seeded crowd uses one
    /// step, so that a human who meets no one walks a straight line at `v_pref` and lands on
    /// its goal.
    pub arrival_time: f64,
    /// Distance (m) to the goal within which a human counts as arrived (and leaves, if it
    /// [`Human::leaves_at_goal`]); CrowdNav's is the human's radius
    /// (`agent.reached_destination`).
    pub goal_tolerance: GoalTolerance,
}

/// When a human has reached its goal.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum GoalTolerance {
    /// Within its own radius (CrowdNav's `reached_destination`).
    Radius,
    /// Within this distance (m).
    Distance(f64),
}

impl CrowdParams {
    /// CrowdNav's crowd: ORCA with `orca.py`'s parameters (every agent a neighbour,
    /// [`OrcaParams::DEFAULT`]), the robot invisible, arrival time 1 s, arrived within the
    /// radius, humans stay at their goals.
    pub const CROWDNAV: Self = Self {
        kind: CrowdKind::Orca,
        robot_visible: false,
        orca: OrcaParams::DEFAULT,
        social_force: SocialForceParams::HELBING_MOLNAR,
        arrival_time: 1.0,
        goal_tolerance: GoalTolerance::Radius,
    };
}

/// A crowd that cannot be simulated: the field and what is wrong with it.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{field} {problem}")]
pub struct CrowdError {
    /// The parameter (`human 3 radius`, `orca.time_horizon`, `--humans`, …).
    pub field: String,
    /// What is wrong with it.
    pub problem: String,
}

impl CrowdError {
    /// An error for `field`.
    pub fn new(field: impl Into<String>, problem: impl Into<String>) -> Self {
        Self {
            field: field.into(),
            problem: problem.into(),
        }
    }
}

/// `u` scaled down to length `max` if longer (a speed limit).
pub(crate) fn clip_speed(u: [f64; 2], max: f64) -> [f64; 2] {
    let n = (u[0] * u[0] + u[1] * u[1]).sqrt();
    if n > max && n > 0.0 {
        [u[0] * max / n, u[1] * max / n]
    } else {
        u
    }
}

/// `Err` naming `field` unless `v` is finite and positive.
pub(crate) fn positive(field: &str, v: f64) -> Result<(), CrowdError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(CrowdError::new(
            field,
            format!("= {v}: must be finite and > 0"),
        ))
    }
}

/// `Err` naming `field` unless `v` is finite and not negative.
pub(crate) fn non_negative(field: &str, v: f64) -> Result<(), CrowdError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(CrowdError::new(
            field,
            format!("= {v}: must be finite and ≥ 0"),
        ))
    }
}

impl CrowdParams {
    /// Checks every parameter.
    pub fn check(&self) -> Result<(), CrowdError> {
        if !self.kind.reactive() {
            return Err(CrowdError::new(
                "crowd",
                "= replay: a reactive crowd needs orca or social-force",
            ));
        }
        positive("arrival time", self.arrival_time)?;
        if let GoalTolerance::Distance(d) = self.goal_tolerance {
            non_negative("goal tolerance", d)?;
        }
        self.orca.check()?;
        self.social_force.check()
    }
}

/// Where one human is in its life.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Phase {
    /// Not entered yet.
    Waiting,
    /// In the scene: its state and its track in the record.
    Active(AgentState, usize),
    /// Left (reached its goal).
    Gone,
}

/// `Δt` rounded to the microsecond, as the closed loop rounds it.
fn clean_dt(dt: f64) -> f64 {
    (dt * 1e6).round() / 1e6
}

/// A simulated crowd ([module docs](self)).
#[derive(Clone, Debug)]
pub struct ReactiveCrowd {
    humans: Vec<Human>,
    phase: Vec<Phase>,
    record: Crowd,
    params: CrowdParams,
    dt: f64,
    step: usize,
}

impl ReactiveCrowd {
    /// A crowd of `humans` moved every `dt` by `params`; the humans with `enter_at = 0` are in
    /// the scene at once. Checks every parameter and every human (finite positions, positive
    /// radius and preferred speed, unique ids).
    pub fn new(humans: Vec<Human>, params: CrowdParams, dt: f64) -> Result<Self, CrowdError> {
        params.check()?;
        positive("time step", dt)?;
        let mut ids: Vec<u32> = humans.iter().map(|h| h.id).collect();
        ids.sort_unstable();
        if let Some(w) = ids.windows(2).find(|w| w[0] == w[1]) {
            return Err(CrowdError::new(
                format!("human {}", w[0]),
                "appears twice: ids must be unique",
            ));
        }
        for h in &humans {
            let name = |f: &str| format!("human {} {f}", h.id);
            positive(&name("radius"), h.radius)?;
            positive(&name("preferred speed"), h.v_pref)?;
            for (f, p) in [
                ("start", h.start),
                ("goal", h.goal),
                ("velocity", h.velocity),
            ] {
                if !(p[0].is_finite() && p[1].is_finite()) {
                    return Err(CrowdError::new(name(f), format!("= {p:?}: not finite")));
                }
            }
        }
        let dt = clean_dt(dt);
        let clock = Clock {
            nominal_dt: dt,
            time_scale: 1.0,
        };
        let mut crowd = Self {
            phase: vec![Phase::Waiting; humans.len()],
            humans,
            record: Crowd::new(Vec::new(), 0, clock, Interpolation::Linear),
            params,
            dt,
            step: 0,
        };
        crowd.enter();
        Ok(crowd)
    }

    /// The humans, as placed.
    pub fn humans(&self) -> &[Human] {
        &self.humans
    }

    /// The parameters.
    pub fn params(&self) -> &CrowdParams {
        &self.params
    }

    /// What has happened so far: one track per human (a point every `Δt` from its entry to
    /// now or to its leaving), `t = 0` at step 0, linear interpolation.
    pub fn record(&self) -> &Crowd {
        &self.record
    }

    /// The current step (`t = step·Δt`).
    pub fn step_index(&self) -> usize {
        self.step
    }

    /// The humans in the scene now, `(id, position)`, sorted by id.
    pub fn present(&self) -> Vec<(u32, [f64; 2])> {
        let mut out: Vec<(u32, [f64; 2])> = self
            .humans
            .iter()
            .zip(&self.phase)
            .filter_map(|(h, ph)| match ph {
                Phase::Active(s, _) => Some((h.id, s.position)),
                _ => None,
            })
            .collect();
        out.sort_by_key(|(id, _)| *id);
        out
    }

    /// The states of the humans in the scene now, in the order of [`ReactiveCrowd::humans`].
    pub fn states(&self) -> Vec<(u32, AgentState)> {
        self.humans
            .iter()
            .zip(&self.phase)
            .filter_map(|(h, ph)| match ph {
                Phase::Active(s, _) => Some((h.id, *s)),
                _ => None,
            })
            .collect()
    }

    /// Admits the humans whose entry step is now.
    fn enter(&mut self) {
        for (i, h) in self.humans.iter().enumerate() {
            if self.phase[i] == Phase::Waiting && h.enter_at == self.step {
                let track = self.record.add_track(Track {
                    id: h.id,
                    first: self.step as i64,
                    points: vec![h.start],
                });
                let s = AgentState {
                    position: h.start,
                    velocity: h.velocity,
                    radius: h.radius,
                };
                self.phase[i] = Phase::Active(s, track);
            }
        }
    }

    /// The preferred velocity of human `h` at `p`: toward its goal at
    /// `min(v_pref, d/τ_a)` ([`CrowdParams::arrival_time`]).
    pub fn preferred_velocity(&self, h: &Human, p: [f64; 2]) -> [f64; 2] {
        let e = [h.goal[0] - p[0], h.goal[1] - p[1]];
        let d = (e[0] * e[0] + e[1] * e[1]).sqrt();
        if d == 0.0 {
            return [0.0, 0.0];
        }
        let speed = h.v_pref.min(d / self.params.arrival_time);
        [e[0] / d * speed, e[1] / d * speed]
    }

    fn arrived(&self, h: &Human, p: [f64; 2]) -> bool {
        let tol = match self.params.goal_tolerance {
            GoalTolerance::Radius => h.radius,
            GoalTolerance::Distance(d) => d,
        };
        let d2 = (h.goal[0] - p[0]).powi(2) + (h.goal[1] - p[1]).powi(2);
        if tol == 0.0 {
            d2 == 0.0
        } else {
            d2 < tol * tol
        }
    }

    /// Advances the crowd by one step: every human in the scene computes its velocity from the
    /// states at `t` (and `robot`'s, if the humans can see it), then all move, the record grows
    /// by one point each, humans who arrived and leave at their goal leave, and those whose
    /// entry step has come enter.
    pub fn advance(&mut self, robot: &AgentState) {
        let states: Vec<(usize, AgentState)> = self
            .phase
            .iter()
            .enumerate()
            .filter_map(|(i, ph)| match ph {
                Phase::Active(s, _) => Some((i, *s)),
                _ => None,
            })
            .collect();
        let mut others: Vec<AgentState> = Vec::with_capacity(states.len() + 1);
        let mut moved = Vec::with_capacity(states.len());
        for &(i, me) in &states {
            others.clear();
            others.extend(states.iter().filter(|(j, _)| *j != i).map(|(_, s)| *s));
            if self.params.robot_visible {
                others.push(*robot);
            }
            let h = &self.humans[i];
            let pref = self.preferred_velocity(h, me.position);
            let v = match self.params.kind {
                CrowdKind::SocialForce => social_force::velocity(
                    &me,
                    &others,
                    pref,
                    h.v_pref,
                    self.dt,
                    &self.params.social_force,
                ),
                _ => orca::velocity(&me, &others, pref, h.v_pref, self.dt, &self.params.orca),
            };
            moved.push((i, v));
        }
        self.step += 1;
        for (i, v) in moved {
            let Phase::Active(mut s, track) = self.phase[i] else {
                continue;
            };
            s.velocity = v;
            s.position = [
                s.position[0] + v[0] * self.dt,
                s.position[1] + v[1] * self.dt,
            ];
            let h = self.humans[i];
            if h.leaves_at_goal && self.arrived(&h, s.position) {
                // It leaves: its track ends at its last point in the scene.
                self.phase[i] = Phase::Gone;
            } else {
                self.record.extend_track(track, s.position);
                self.phase[i] = Phase::Active(s, track);
            }
        }
        self.enter();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn walker(id: u32, start: [f64; 2], goal: [f64; 2]) -> Human {
        Human {
            id,
            start,
            goal,
            velocity: [0.0; 2],
            radius: 0.3,
            v_pref: 1.0,
            enter_at: 0,
            leaves_at_goal: false,
        }
    }

    #[test]
    fn bad_humans_and_parameters_are_named() {
        let p = CrowdParams::CROWDNAV;
        let mut h = walker(1, [0.0, 0.0], [1.0, 0.0]);
        h.radius = -0.3;
        let e = ReactiveCrowd::new(vec![h], p, 0.1).unwrap_err();
        assert_eq!(e.field, "human 1 radius", "{e}");
        h.radius = 0.3;
        h.v_pref = 0.0;
        let e = ReactiveCrowd::new(vec![h], p, 0.1).unwrap_err();
        assert_eq!(e.field, "human 1 preferred speed", "{e}");
        let a = walker(2, [0.0, 0.0], [1.0, 0.0]);
        let e = ReactiveCrowd::new(vec![a, a], p, 0.1).unwrap_err();
        assert!(e.to_string().contains("human 2 appears twice"), "{e}");
        let mut q = p;
        q.orca.time_horizon = 0.0;
        let e = ReactiveCrowd::new(vec![a], q, 0.1).unwrap_err();
        assert_eq!(e.field, "orca.time_horizon");
        q = p;
        q.kind = CrowdKind::Replay;
        assert!(ReactiveCrowd::new(vec![a], q, 0.1).is_err());
    }

    /// The record holds what the humans did, on the step grid, read back through the replay's
    /// own interface (position, present, history).
    #[test]
    fn the_record_is_the_simulated_past() {
        let mut c = ReactiveCrowd::new(
            vec![walker(7, [0.0, 0.0], [10.0, 0.0])],
            CrowdParams::CROWDNAV,
            0.1,
        )
        .unwrap();
        let robot = AgentState {
            position: [50.0, 50.0],
            velocity: [0.0; 2],
            radius: 0.3,
        };
        let mut truth = vec![[0.0, 0.0]];
        for _ in 0..20 {
            let before = c.present()[0].1;
            c.advance(&robot);
            let after = c.present()[0].1;
            truth.push(after);
            // ORCA alone with v_pref 1 toward a goal 10 m away: 1 m/s along x.
            assert!((after[0] - before[0] - 0.1).abs() < 1e-12 && after[1] == 0.0);
        }
        let rec = c.record();
        for (k, p) in truth.iter().enumerate() {
            let q = rec.position(7, k as f64 * 0.1).unwrap();
            assert!(
                (q[0] - p[0]).abs() < 1e-12 && q[1] == p[1],
                "step {k}: {q:?} {p:?}"
            );
        }
        let hist = rec.history(7, truth[20], 2.0, 0.4, 8);
        assert_eq!(hist.len(), 6, "t = 2.0, 1.6, …, 0.0");
        assert_eq!(hist[5], [0.0, 0.0]);
    }

    /// A human who leaves at its goal is gone after arriving; one who stays stands there.
    #[test]
    fn humans_leave_or_stay_at_their_goals() {
        let mut p = CrowdParams::CROWDNAV;
        p.arrival_time = 0.1;
        p.goal_tolerance = GoalTolerance::Distance(0.0);
        let mut a = walker(1, [0.0, 0.0], [0.55, 0.0]);
        a.leaves_at_goal = true;
        let b = walker(2, [0.0, 5.0], [0.55, 5.0]);
        let mut c = ReactiveCrowd::new(vec![a, b], p, 0.1).unwrap();
        let robot = AgentState {
            position: [50.0, 50.0],
            velocity: [0.0; 2],
            radius: 0.3,
        };
        for _ in 0..10 {
            c.advance(&robot);
        }
        let present = c.present();
        assert_eq!(present.len(), 1, "{present:?}");
        assert_eq!(present[0].0, 2);
        assert!((present[0].1[0] - 0.55).abs() < 1e-12);
        // Human 1 walked 0.1 m a step and landed on 0.55 at step 6: its track ends at 0.5.
        let last = c.record().position(1, 0.5).unwrap();
        assert!((last[0] - 0.5).abs() < 1e-12, "{last:?}");
        assert_eq!(c.record().position(1, 0.6), None);
    }

    #[test]
    fn late_humans_enter_at_their_step() {
        let mut h = walker(3, [1.0, 1.0], [1.0, 9.0]);
        h.enter_at = 5;
        let mut c = ReactiveCrowd::new(vec![h], CrowdParams::CROWDNAV, 0.1).unwrap();
        let robot = AgentState {
            position: [50.0, 50.0],
            velocity: [0.0; 2],
            radius: 0.3,
        };
        for k in 0..5 {
            assert!(c.present().is_empty(), "step {k}");
            c.advance(&robot);
        }
        assert_eq!(c.present(), vec![(3, [1.0, 1.0])]);
        let p = c.record().position(3, 0.5).unwrap();
        assert!((p[0] - 1.0).abs() < 1e-12 && (p[1] - 1.0).abs() < 1e-12);
        assert_eq!(c.record().position(3, 0.4), None);
    }
}
