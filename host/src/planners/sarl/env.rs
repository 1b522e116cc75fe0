//! CrowdNav's training and test environment (`vita-epfl/CrowdNav`,
//! `crowd_sim/envs/crowd_sim.py`, `CrowdSim.reset` and `step`), on the project's reactive crowd:
//! a holonomic robot from `(0, −R)` to `(0, R)`, invisible to the ORCA humans of a circle
//! crossing, one action (a velocity) every `time_step = 0.25 s`.
//!
//! [`TrainEnv::reward`] is `step`'s reward rule for an action from the current state, without
//! moving anyone (CrowdNav's `onestep_lookahead`), in CrowdNav's order:
//! 1. `t ≥ time_limit − 1`: reward 0, the episode ends (timeout);
//! 2. the robot's disk meets a human's during the step: `collision_penalty` (−0.25), ends.
//!    The distance is from the robot to the segment the human sweeps *relative to it* over
//!    the step, with the human's current velocity and the action
//!    (`point_to_segment_dist(p_h − p, p_h − p + (v_h − a)Δt, 0)`), minus both radii;
//! 3. the robot's position after the step is within its radius of the goal:
//!    `success_reward` (1), ends;
//! 4. the smallest such gap `d_min` is below `discomfort_dist` (0.2 m):
//!    `(d_min − 0.2) · 0.5 · Δt`;
//! 5. otherwise 0.

use crate::crowd::scenario::{CrowdNavParams, Layout, crowdnav_humans};
use crate::crowd::{AgentState, CrowdError, CrowdParams, Human, ReactiveCrowd};

use super::network::{HumanState, RobotState};

/// CrowdNav's reward (`env.config`, `[reward]`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RewardParams {
    /// `success_reward = 1`.
    pub success: f64,
    /// `collision_penalty = -0.25`.
    pub collision: f64,
    /// `discomfort_dist = 0.2` (m).
    pub discomfort_dist: f64,
    /// `discomfort_penalty_factor = 0.5`.
    pub discomfort_factor: f64,
}

impl RewardParams {
    /// `env.config`'s values.
    pub const CROWDNAV: Self = Self {
        success: 1.0,
        collision: -0.25,
        discomfort_dist: 0.2,
        discomfort_factor: 0.5,
    };
}

/// An environment's settings (`env.config`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EnvConfig {
    /// Humans, radii, speeds, circle and time limit (`[sim]`, `[humans]`, `[robot]`,
    /// `time_limit = 25`).
    pub scenario: CrowdNavParams,
    /// `time_step = 0.25` (s).
    pub time_step: f64,
    /// The reward.
    pub reward: RewardParams,
}

impl Default for EnvConfig {
    fn default() -> Self {
        Self {
            scenario: CrowdNavParams::default(),
            time_step: 0.25,
            reward: RewardParams::CROWDNAV,
        }
    }
}

/// How a step ended (`crowd_sim/envs/utils/info.py`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum StepInfo {
    /// Nothing happened.
    Nothing,
    /// Closer than the discomfort distance (the gap, m).
    Danger(f64),
    /// Reached the goal.
    ReachGoal,
    /// Hit a human.
    Collision,
    /// Out of time.
    Timeout,
}

impl StepInfo {
    /// Whether the episode ends.
    pub fn done(self) -> bool {
        matches!(self, Self::ReachGoal | Self::Collision | Self::Timeout)
    }
}

/// Distance from `q` to the segment `a`–`b` (`crowd_sim/envs/utils/utils.py`,
/// `point_to_segment_dist`).
pub fn point_to_segment_dist(a: [f64; 2], b: [f64; 2], q: [f64; 2]) -> f64 {
    let (px, py) = (b[0] - a[0], b[1] - a[1]);
    let len2 = px * px + py * py;
    if len2 == 0.0 {
        return ((q[0] - a[0]).powi(2) + (q[1] - a[1]).powi(2)).sqrt();
    }
    let u = (((q[0] - a[0]) * px + (q[1] - a[1]) * py) / len2).clamp(0.0, 1.0);
    let (x, y) = (a[0] + u * px, a[1] + u * py);
    ((x - q[0]).powi(2) + (y - q[1]).powi(2)).sqrt()
}

/// One CrowdNav episode ([module docs](self)).
#[derive(Clone, Debug)]
pub struct TrainEnv {
    crowd: ReactiveCrowd,
    robot: RobotState,
    time: f64,
    config: EnvConfig,
}

impl TrainEnv {
    /// A circle-crossing episode whose humans are drawn from `seed` (CrowdNav's placement,
    /// [`crowdnav_humans`]), the robot at `(0, −R)` at rest, heading for `(0, R)`.
    pub fn reset(config: &EnvConfig, seed: u64) -> Result<Self, CrowdError> {
        let humans = crowdnav_humans(Layout::CircleCrossing, &config.scenario, seed)?;
        let crowd = ReactiveCrowd::new(humans, CrowdParams::CROWDNAV, config.time_step)?;
        let (start, goal) = config.scenario.robot();
        Ok(Self {
            crowd,
            robot: RobotState {
                position: start,
                velocity: [0.0; 2],
                radius: config.scenario.robot_radius,
                goal,
                v_pref: config.scenario.robot_v_pref,
            },
            time: 0.0,
            config: *config,
        })
    }

    /// An episode with these `humans` (ORCA, CrowdNav's crowd) and `robot`.
    pub fn with_humans(
        config: &EnvConfig,
        humans: Vec<Human>,
        robot: RobotState,
    ) -> Result<Self, CrowdError> {
        let crowd = ReactiveCrowd::new(humans, CrowdParams::CROWDNAV, config.time_step)?;
        Ok(Self {
            crowd,
            robot,
            time: 0.0,
            config: *config,
        })
    }

    /// The robot now.
    pub fn robot(&self) -> RobotState {
        self.robot
    }

    /// Time (s) since the start.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// The settings.
    pub fn config(&self) -> &EnvConfig {
        &self.config
    }

    /// The humans as the robot observes them now.
    pub fn humans(&self) -> Vec<HumanState> {
        observe(&self.crowd)
    }

    /// The humans' states after the next step. The robot is invisible to them, so they do not
    /// depend on its action: CrowdNav's `onestep_lookahead` observation.
    pub fn next_crowd(&self) -> ReactiveCrowd {
        let mut next = self.crowd.clone();
        next.advance(&self.robot_agent());
        next
    }

    fn robot_agent(&self) -> AgentState {
        AgentState {
            position: self.robot.position,
            velocity: self.robot.velocity,
            radius: self.robot.radius,
        }
    }

    /// The reward and outcome of `action` from now, nothing moved ([module docs](self)).
    pub fn reward(&self, action: [f64; 2]) -> (f64, StepInfo) {
        let dt = self.config.time_step;
        let r = &self.config.reward;
        let p = self.robot.position;
        let mut dmin = f64::INFINITY;
        let mut collision = false;
        for h in self.crowd.states() {
            let s = h.1;
            let rel = [s.position[0] - p[0], s.position[1] - p[1]];
            let end = [
                rel[0] + (s.velocity[0] - action[0]) * dt,
                rel[1] + (s.velocity[1] - action[1]) * dt,
            ];
            let d = point_to_segment_dist(rel, end, [0.0, 0.0]) - s.radius - self.robot.radius;
            if d < 0.0 {
                collision = true;
                break;
            } else if d < dmin {
                dmin = d;
            }
        }
        let reaching = super::propagate(&self.robot, action, dt).reached_goal();
        if self.time >= self.config.scenario.time_limit - 1.0 {
            (0.0, StepInfo::Timeout)
        } else if collision {
            (r.collision, StepInfo::Collision)
        } else if reaching {
            (r.success, StepInfo::ReachGoal)
        } else if dmin < r.discomfort_dist {
            (
                (dmin - r.discomfort_dist) * r.discomfort_factor * dt,
                StepInfo::Danger(dmin),
            )
        } else {
            (0.0, StepInfo::Nothing)
        }
    }

    /// Applies `action` for one step: the reward and outcome ([`TrainEnv::reward`]), then the
    /// robot moves (`p += a Δt`, `v = a`) and the crowd takes `next` (from
    /// [`TrainEnv::next_crowd`], or computed here).
    pub fn step(&mut self, action: [f64; 2], next: Option<ReactiveCrowd>) -> (f64, StepInfo) {
        let out = self.reward(action);
        let dt = self.config.time_step;
        self.crowd = next.unwrap_or_else(|| self.next_crowd());
        self.robot.position = [
            self.robot.position[0] + action[0] * dt,
            self.robot.position[1] + action[1] * dt,
        ];
        self.robot.velocity = action;
        self.time += dt;
        out
    }
}

/// The humans of `crowd` as observations.
pub fn observe(crowd: &ReactiveCrowd) -> Vec<HumanState> {
    crowd
        .states()
        .into_iter()
        .map(|(_, s)| HumanState {
            position: s.position,
            velocity: s.velocity,
            radius: s.radius,
        })
        .collect()
}
