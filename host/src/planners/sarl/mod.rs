//! CrowdNav's SARL (Chen, Liu, Kreiss, Alahi, "Crowd-Robot Interaction: Crowd-aware Robot
//! Navigation with Attention-based Deep Reinforcement Learning", ICRA 2019;
//! `vita-epfl/CrowdNav`), trained here and deployed as the reference deploys it (reference
//! §8.4, `labicon/DRCC-MPC`, `src/crowd_nav_controller.jl`).
//!
//! - [`network`]: the value network (pairwise interaction, attention pooling), its input and
//!   its model file;
//! - [`mod@env`]: CrowdNav's circle-crossing environment on the project's ORCA crowd;
//! - [`train`]: imitation learning from ORCA demonstrations, then temporal-difference value
//!   learning with ε-greedy exploration (`crowd_nav/train.py`, `utils/trainer.py`,
//!   `utils/explorer.py`), and CrowdNav's test;
//! - this module: the policy (`multi_human_rl.py`, `predict`: one-step lookahead over
//!   `ActionXY` with 5 speeds × 16 headings + stop) and the closed loop's planner.
//!
//! Why burn: the issue asks for a real deep-learning crate. burn 0.23 (a pre-release, pinned)
//! is the first on rand 0.10, so the tree keeps one `rand_core` major (candle 0.11 pulls
//! rand 0.9, burn 0.22 rand 0.9 and 0.8's rand_core 0.6), and its pure-Rust CPU backend
//! `flex` needs no system library.
//!
//! The deployed planner, every 0.4 s (the reference's `dtr = dto = 0.4`): the robot's state
//! (position, velocity = the last velocity it applied, goal, `v_pref = 0.7`, radius), each
//! visible pedestrian's `ObservableState` (position, the velocity over the last 0.4 s, the
//! robot's radius, as the reference passes `robot.radius`), and the best action by
//! `r(a) + γ^{Δt·v_pref} V(s'(a))` with the humans propagated at constant velocity (the
//! reference sets `query_env = False`: `DistributionallyRobust.jl`, `configure_rl_robot`) and
//! CrowdNav's reward of the propagated state (`multi_human_rl.py`, `compute_reward`). With
//! fewer than two pedestrians it heads for the goal at `v_pref` (`crowd_nav_controller.jl`,
//! `get_action!`). The velocity is held for 0.4 s. The reference converts it into
//! `(a − v)/Δt_o`, an acceleration, and its plant applies that as a velocity:
//! [`SarlDeploy::ReferenceAcceleration`], a variant, not the default.

pub mod env;
pub mod network;
pub mod train;

use std::path::{Path, PathBuf};
use std::sync::Arc;

use burn::tensor::Device;

use super::{Planner, PlannerError, PlannerInput, PlannerStep};
use env::RewardParams;
use network::{HumanState, JOINT_STATE_DIM, ModelFile, RobotState, ValueNetwork, joint_state};

/// SARL's action space (`policy.config`, `[action_space]`: holonomic, `speed_samples = 5`,
/// `rotation_samples = 16`, `sampling = exponential`; `cadrl.py`, `build_action_space`): the
/// stop, then for each heading `2πj/16` the speeds `(e^{(i+1)/5} − 1)/(e − 1) · v_pref`,
/// `i = 0…4` (81 actions).
pub fn action_space(v_pref: f64) -> Vec<[f64; 2]> {
    const SPEEDS: usize = 5;
    const ROTATIONS: usize = 16;
    let e = std::f64::consts::E;
    let speeds: Vec<f64> = (0..SPEEDS)
        .map(|i| (((i + 1) as f64 / SPEEDS as f64).exp() - 1.0) / (e - 1.0) * v_pref)
        .collect();
    let mut out = Vec::with_capacity(1 + SPEEDS * ROTATIONS);
    out.push([0.0, 0.0]);
    for j in 0..ROTATIONS {
        let rot = 2.0 * std::f64::consts::PI * j as f64 / ROTATIONS as f64;
        for &s in &speeds {
            out.push([s * rot.cos(), s * rot.sin()]);
        }
    }
    out
}

/// CrowdNav's discount (`policy.config`, `[rl] gamma = 0.9`), applied per `Δt·v_pref`.
pub const GAMMA: f64 = 0.9;

/// A trained SARL value network and the device it runs on.
#[derive(Clone, Debug)]
pub struct SarlModel {
    network: Arc<ValueNetwork>,
    device: Device,
    /// Where it came from (for reports).
    pub source: String,
    /// The file's training record.
    pub file: Arc<ModelFile>,
}

impl SarlModel {
    /// The model in `file`, on the CPU.
    pub fn new(file: ModelFile, source: impl Into<String>) -> Self {
        let device = Device::flex();
        let network = ValueNetwork::from_weights(&file.weights, &device);
        Self {
            network: Arc::new(network),
            device,
            source: source.into(),
            file: Arc::new(file),
        }
    }

    /// Reads the model file at `path`.
    pub fn load(path: &Path) -> Result<Self, network::ModelFileError> {
        let file = ModelFile::load(path)?;
        Ok(Self::new(file, path.display().to_string()))
    }

    /// Values of the joint states `states` (`[batch][humans][13]`).
    pub fn values(&self, states: Vec<f32>, batch: usize, humans: usize) -> Vec<f32> {
        self.network.values(states, batch, humans, &self.device)
    }

    /// The best of `actions` for `robot` (`multi_human_rl.py`, `predict`, greedy): the index
    /// and value of the largest `reward(a) + γ^{Δt·v_pref} V(joint(robot + aΔt, next))`, the
    /// first of equal values. `next` are the humans after the step.
    pub fn best_action(
        &self,
        robot: &RobotState,
        next: &[HumanState],
        actions: &[[f64; 2]],
        dt: f64,
        reward: impl Fn([f64; 2]) -> f64,
    ) -> (usize, f64) {
        let h = next.len();
        let mut states = Vec::with_capacity(actions.len() * h * JOINT_STATE_DIM);
        for a in actions {
            let moved = propagate(robot, *a, dt);
            for hu in next {
                states.extend_from_slice(&joint_state(&moved, hu));
            }
        }
        let values = self.values(states, actions.len(), h);
        let discount = GAMMA.powf(dt * robot.v_pref);
        let mut best = (0usize, f64::NEG_INFINITY);
        for (i, (a, v)) in actions.iter().zip(&values).enumerate() {
            let q = reward(*a) + discount * f64::from(*v);
            if q > best.1 {
                best = (i, q);
            }
        }
        best
    }
}

/// The robot after `a` for `dt` (`cadrl.py`, `propagate`, holonomic): `p + aΔt`, velocity `a`.
pub fn propagate(robot: &RobotState, a: [f64; 2], dt: f64) -> RobotState {
    RobotState {
        position: [robot.position[0] + a[0] * dt, robot.position[1] + a[1] * dt],
        velocity: a,
        ..*robot
    }
}

/// CrowdNav's reward of a propagated state (`multi_human_rl.py`, `compute_reward`, the
/// deployed path, with [`RewardParams::CROWDNAV`]): −0.25 if some human's disk overlaps the
/// robot's, 1 if the robot is within its radius of the goal, `(d_min − 0.2)·0.5·Δt` below
/// 0.2 m of gap, else 0.
pub fn lookahead_reward(robot: &RobotState, humans: &[HumanState], dt: f64) -> f64 {
    let r = RewardParams::CROWDNAV;
    let mut dmin = f64::INFINITY;
    for h in humans {
        let d = ((robot.position[0] - h.position[0]).powi(2)
            + (robot.position[1] - h.position[1]).powi(2))
        .sqrt()
            - robot.radius
            - h.radius;
        if d < 0.0 {
            return r.collision;
        }
        dmin = dmin.min(d);
    }
    if robot.reached_goal() {
        r.success
    } else if dmin < r.discomfort_dist {
        (dmin - r.discomfort_dist) * r.discomfort_factor * dt
    } else {
        0.0
    }
}

/// How the deployed planner turns SARL's velocity into the plant's control.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum SarlDeploy {
    /// The velocity, held for the update period (the consistent deployment, the default).
    #[default]
    Velocity,
    /// The reference's: `u = (a − v)/Δt_o` with `v` the last applied control, applied as a
    /// velocity by the single-integrator plant (`crowd_nav_controller.jl`,
    /// `crowdnav_control_update!`; reference §8.4), clipped to the plant's speed limit.
    ReferenceAcceleration,
}

/// The deployed SARL's settings.
#[derive(Clone, Debug)]
pub struct SarlConfig {
    /// The trained network.
    pub model: SarlModel,
    /// Preferred speed (m/s) (the reference's `target_speed = 0.7`).
    pub v_pref: f64,
    /// Robot radius SARL assumes for itself and the pedestrians (m) (CrowdNav's 0.3).
    pub radius: f64,
    /// Update period (s) (the reference's `dtr = dto = 0.4`); also SARL's `time_step`.
    pub period: f64,
    /// The plant's speed limit (m/s) (2).
    pub u_max: f64,
    /// How the action becomes a control.
    pub deploy: SarlDeploy,
}

impl SarlConfig {
    /// The reference's deployment of `model`.
    pub fn new(model: SarlModel) -> Self {
        Self {
            model,
            v_pref: 0.7,
            radius: 0.3,
            period: 0.4,
            u_max: 2.0,
            deploy: SarlDeploy::Velocity,
        }
    }
}

impl PartialEq for SarlConfig {
    fn eq(&self, other: &Self) -> bool {
        (Arc::ptr_eq(&self.model.file, &other.model.file) || self.model.file == other.model.file)
            && self.v_pref == other.v_pref
            && self.radius == other.radius
            && self.period == other.period
            && self.u_max == other.u_max
            && self.deploy == other.deploy
    }
}

/// The shipped model (`host/models/sarl.bin`), found beside the sources or by
/// `DRCC_SARL_MODEL`.
pub fn default_model_path() -> PathBuf {
    std::env::var_os("DRCC_SARL_MODEL")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("models/sarl.bin"))
}

/// SARL in the closed loop ([module docs](self)).
pub struct SarlPlanner {
    config: SarlConfig,
    actions: Vec<[f64; 2]>,
    last_u: [f64; 2],
    hold: [f64; 2],
    next_update: f64,
}

impl SarlPlanner {
    /// A planner for one run.
    pub fn new(config: SarlConfig) -> Result<Self, PlannerError> {
        for (name, v) in [
            ("v_pref", config.v_pref),
            ("radius", config.radius),
            ("period", config.period),
            ("u_max", config.u_max),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(PlannerError::Config(format!(
                    "SARL {name} = {v}: must be finite and > 0"
                )));
            }
        }
        Ok(Self {
            actions: action_space(config.v_pref),
            config,
            last_u: [0.0; 2],
            hold: [0.0; 2],
            next_update: 0.0,
        })
    }

    /// SARL's velocity for the robot at `input` ([module docs](self)).
    fn act(&self, input: &PlannerInput<'_>) -> [f64; 2] {
        let c = &self.config;
        let robot = RobotState {
            position: input.robot,
            velocity: self.last_u,
            radius: c.radius,
            goal: input.goal,
            v_pref: c.v_pref,
        };
        let to_goal = [
            input.goal[0] - input.robot[0],
            input.goal[1] - input.robot[1],
        ];
        if robot.reached_goal() {
            // `multi_human_rl.py`, `predict`: at the goal, stop.
            return [0.0, 0.0];
        }
        let d = (to_goal[0].powi(2) + to_goal[1].powi(2)).sqrt();
        if input.pedestrians.len() < 2 {
            return [to_goal[0] / d * c.v_pref, to_goal[1] / d * c.v_pref];
        }
        let dt = c.period;
        let next: Vec<HumanState> = input
            .pedestrians
            .iter()
            .map(|p| HumanState {
                position: [
                    p.position[0] + p.velocity[0] * dt,
                    p.position[1] + p.velocity[1] * dt,
                ],
                velocity: p.velocity,
                radius: c.radius,
            })
            .collect();
        let (i, _) = c.model.best_action(&robot, &next, &self.actions, dt, |a| {
            lookahead_reward(&propagate(&robot, a, dt), &next, dt)
        });
        self.actions[i]
    }
}

impl Planner for SarlPlanner {
    fn uses_forecasts(&self) -> bool {
        false
    }

    fn step(&mut self, input: &PlannerInput<'_>) -> Result<PlannerStep, PlannerError> {
        let updated = input.time + 1e-9 >= self.next_update;
        if updated {
            let a = self.act(input);
            self.hold = match self.config.deploy {
                SarlDeploy::Velocity => a,
                SarlDeploy::ReferenceAcceleration => super::cost::saturate(
                    [
                        (a[0] - self.last_u[0]) / self.config.period,
                        (a[1] - self.last_u[1]) / self.config.period,
                    ],
                    self.config.u_max,
                ),
            };
            self.next_update += self.config.period;
        }
        let u = super::cost::saturate(self.hold, self.config.u_max);
        self.last_u = u;
        let plan = (1..=4)
            .map(|k| {
                let t = k as f64 * input.dt;
                [input.robot[0] + u[0] * t, input.robot[1] + u[1] * t]
            })
            .collect();
        Ok(PlannerStep::holonomic(input, u, updated, plan, 0.0))
    }
}
