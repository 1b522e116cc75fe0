//! SARL's value network (Chen, Liu, Kreiss, Alahi, "Crowd-Robot Interaction: Crowd-aware Robot
//! Navigation with Attention-based Deep Reinforcement Learning", ICRA 2019;
//! `vita-epfl/CrowdNav`, `crowd_nav/policy/sarl.py`, `ValueNetwork`), the joint state it reads
//! (`crowd_nav/policy/cadrl.py`, `rotate`), and its model file.
//!
//! For a robot and `H` humans the input is one 13-vector per human, the robot-centric joint
//! state `s_i` (x axis toward the goal). Then (dimensions from `policy.config`, `[sarl]`):
//! ```text
//! e_i = mlp1(s_i)                         13 → 150 → 100, ReLU after each layer
//! h_i = mlp2(e_i)                         100 → 100 → 50, ReLU between
//! e_m = (1/H) Σ_i e_i                     the crowd's mean embedding (with_global_state)
//! α_i = attention([e_i, e_m])             200 → 100 → 100 → 1, ReLU between
//! w_i = exp(α_i) / Σ_j exp(α_j)           softmax over the humans
//! c   = Σ_i w_i h_i                       the crowd feature
//! V   = mlp3([s_robot, c])                6 + 50 → 150 → 100 → 100 → 1, ReLU between
//! ```
//! with `s_robot` the first 6 entries of the joint state (the same for every human).
//! CrowdNav's softmax multiplies `exp(α_i)` by `[α_i ≠ 0]` (a mask for zero-padded humans,
//! which CrowdNav never pads); it is left out, and the softmax subtracts the largest score
//! first (the same value, without CrowdNav's overflow for scores above 88).
//!
//! Weights start as PyTorch's `nn.Linear` does (`U(−k, k)`, `k = 1/√fan_in`, weights and
//! biases), drawn from the project's PCG stream so that a seed fixes them.

use std::path::Path;

use burn::module::Module;
use burn::nn::Linear;
use burn::tensor::activation::softmax;
use burn::tensor::{Device, Tensor, TensorData};

pub use crate::nn::{LayerWeights, ModelFileError};
use crate::nn::{Reader, linear, mlp, read_linear};

/// Length of the robot part of the joint state (`cadrl.py`, `self_state_dim = 6`).
pub const SELF_STATE_DIM: usize = 6;

/// Length of the robot-centric joint state of one human (`joint_state_dim = 6 + 7`).
pub const JOINT_STATE_DIM: usize = 13;

/// Layer widths (`policy.config`, `[sarl]`): `mlp1_dims = 150, 100`.
pub const MLP1: [usize; 2] = [150, 100];
/// `mlp2_dims = 100, 50`.
pub const MLP2: [usize; 2] = [100, 50];
/// `attention_dims = 100, 100, 1` (input `2 × mlp1[-1]`: `with_global_state = true`).
pub const ATTENTION: [usize; 3] = [100, 100, 1];
/// `mlp3_dims = 150, 100, 100, 1` (input `SELF_STATE_DIM + mlp2[-1]`).
pub const MLP3: [usize; 4] = [150, 100, 100, 1];

/// The robot as SARL sees it (`FullState`; holonomic, so no heading).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobotState {
    /// Position (m).
    pub position: [f64; 2],
    /// Velocity (m/s): the last action.
    pub velocity: [f64; 2],
    /// Radius (m).
    pub radius: f64,
    /// Goal (m).
    pub goal: [f64; 2],
    /// Preferred speed (m/s).
    pub v_pref: f64,
}

impl RobotState {
    /// Whether the robot is within its radius of its goal (`agent.py`, `reached_destination`;
    /// `policy.py`, `reach_destination`).
    pub fn reached_goal(&self) -> bool {
        let (dx, dy) = (
            self.goal[0] - self.position[0],
            self.goal[1] - self.position[1],
        );
        (dx * dx + dy * dy).sqrt() < self.radius
    }
}

/// A human as SARL sees it (`ObservableState`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HumanState {
    /// Position (m).
    pub position: [f64; 2],
    /// Velocity (m/s).
    pub velocity: [f64; 2],
    /// Radius (m).
    pub radius: f64,
}

/// The robot-centric joint state of `robot` and one `human` (`cadrl.py`, `rotate`): with
/// `φ = atan2(g_y − p_y, g_x − p_x)` and `R(φ)ᵀ` the rotation into the frame whose x axis
/// points at the goal,
/// `[d_g, v_pref, θ = 0, r, R(φ)ᵀv, R(φ)ᵀ(p_h − p), R(φ)ᵀv_h, r_h, |p − p_h|, r + r_h]`.
pub fn joint_state(robot: &RobotState, human: &HumanState) -> [f32; JOINT_STATE_DIM] {
    let [px, py] = robot.position;
    let (dx, dy) = (robot.goal[0] - px, robot.goal[1] - py);
    let rot = dy.atan2(dx);
    let (s, c) = rot.sin_cos();
    let dg = (dx * dx + dy * dy).sqrt();
    let [vx, vy] = robot.velocity;
    let [hx, hy] = human.position;
    let [hvx, hvy] = human.velocity;
    let (rx, ry) = (hx - px, hy - py);
    [
        dg,
        robot.v_pref,
        0.0,
        robot.radius,
        vx * c + vy * s,
        vy * c - vx * s,
        rx * c + ry * s,
        ry * c - rx * s,
        hvx * c + hvy * s,
        hvy * c - hvx * s,
        human.radius,
        (rx * rx + ry * ry).sqrt(),
        robot.radius + human.radius,
    ]
    .map(|v| v as f32)
}

/// SARL's value network ([module docs](self)).
#[derive(Module, Debug)]
pub struct ValueNetwork {
    mlp1: Vec<Linear>,
    mlp2: Vec<Linear>,
    attention: Vec<Linear>,
    mlp3: Vec<Linear>,
}

/// `(fan_in, fan_out)` of every layer, in the order of the model file: mlp1, mlp2, attention,
/// mlp3.
pub fn layer_shapes() -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut chain = |input: usize, dims: &[usize]| {
        let mut i = input;
        for &o in dims {
            out.push((i, o));
            i = o;
        }
    };
    chain(JOINT_STATE_DIM, &MLP1);
    chain(MLP1[1], &MLP2);
    chain(2 * MLP1[1], &ATTENTION);
    chain(SELF_STATE_DIM + MLP2[1], &MLP3);
    out
}

/// Number of layers in each of mlp1, mlp2, attention, mlp3.
const GROUPS: [usize; 4] = [MLP1.len(), MLP2.len(), ATTENTION.len(), MLP3.len()];

/// Every layer's parameters, in [`layer_shapes`] order: what the model file holds.
#[derive(Clone, Debug, PartialEq)]
pub struct Weights {
    /// The layers.
    pub layers: Vec<LayerWeights>,
}

impl Weights {
    /// PyTorch's initialisation (`U(−k, k)`, `k = 1/√fan_in`) from a PCG stream seeded by
    /// `seed`: each layer's weights (input-major), then its biases.
    pub fn init(seed: u64) -> Self {
        Self {
            layers: crate::nn::init_layers(&layer_shapes(), seed),
        }
    }

    /// Number of parameters.
    pub fn parameter_count(&self) -> usize {
        self.layers.iter().map(LayerWeights::parameter_count).sum()
    }
}

impl ValueNetwork {
    /// The network with `weights` on `device`.
    pub fn from_weights(weights: &Weights, device: &Device) -> Self {
        let mut layers = weights.layers.iter().map(|l| linear(l, device));
        let mut take = |n: usize| (&mut layers).take(n).collect::<Vec<_>>();
        let mlp1 = take(GROUPS[0]);
        let mlp2 = take(GROUPS[1]);
        let attention = take(GROUPS[2]);
        let mlp3 = take(GROUPS[3]);
        Self {
            mlp1,
            mlp2,
            attention,
            mlp3,
        }
    }

    /// The network's parameters.
    pub fn weights(&self) -> Weights {
        Weights {
            layers: self
                .mlp1
                .iter()
                .chain(&self.mlp2)
                .chain(&self.attention)
                .chain(&self.mlp3)
                .map(read_linear)
                .collect(),
        }
    }

    /// Values `[B, 1]` of a batch of joint states `[B, H, 13]` ([module docs](self)).
    pub fn forward(&self, state: Tensor<3>) -> Tensor<2> {
        let [b, h, d] = state.dims();
        let self_state = state
            .clone()
            .slice([0..b, 0..1, 0..SELF_STATE_DIM])
            .reshape([b, SELF_STATE_DIM]);
        let e = mlp(&self.mlp1, state.reshape([b * h, d]), true);
        let width = MLP1[1];
        let features = mlp(&self.mlp2, e.clone(), false).reshape([b, h, MLP2[1]]);
        let global = e
            .clone()
            .reshape([b, h, width])
            .mean_dim(1)
            .expand([b, h, width])
            .reshape([b * h, width]);
        let scores = mlp(&self.attention, Tensor::cat(vec![e, global], 1), false).reshape([b, h]);
        let weights = softmax(scores, 1).reshape([b, h, 1]);
        let crowd = (features * weights).sum_dim(1).reshape([b, MLP2[1]]);
        mlp(&self.mlp3, Tensor::cat(vec![self_state, crowd], 1), false)
    }

    /// Values of `batch` joint states of `humans` humans each, `states` laid out
    /// `[batch][humans][13]`.
    pub fn values(
        &self,
        states: Vec<f32>,
        batch: usize,
        humans: usize,
        device: &Device,
    ) -> Vec<f32> {
        let x = Tensor::<3>::from_data(
            TensorData::new(states, [batch, humans, JOINT_STATE_DIM]),
            device,
        );
        self.forward(x)
            .into_data()
            .try_into_vec::<f32>()
            .unwrap_or_default()
    }
}

/// The model file's first bytes.
pub const MAGIC: &[u8; 8] = b"DRCCSARL";

/// The largest model file read (bytes): SARL's is 386 136, so anything far larger is not one
/// (and a device file is never read).
pub const MAX_FILE_BYTES: u64 = 16 << 20;

/// The model file's format version.
pub const FORMAT_VERSION: u32 = 1;

/// A trained model: its weights and how it was trained.
#[derive(Clone, Debug, PartialEq)]
pub struct ModelFile {
    /// The network's parameters.
    pub weights: Weights,
    /// The training seed.
    pub seed: u64,
    /// Imitation-learning episodes.
    pub il_episodes: u32,
    /// Reinforcement-learning episodes.
    pub rl_episodes: u32,
}

impl ModelFile {
    /// The file's bytes (docs/crowdnav.md, "Model file"): all integers and floats little
    /// endian,
    /// ```text
    /// "DRCCSARL"  u32 version (1)  u64 seed  u32 il_episodes  u32 rl_episodes  u32 layers
    /// per layer: u32 fan_in  u32 fan_out
    /// per layer: f32 weight[fan_in·fan_out] (input-major)  f32 bias[fan_out]
    /// u64 FNV-1a-64 (crate::seeds::fnv1a) of every byte before it
    /// ```
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(32 + 4 * self.weights.parameter_count());
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        out.extend_from_slice(&self.seed.to_le_bytes());
        out.extend_from_slice(&self.il_episodes.to_le_bytes());
        out.extend_from_slice(&self.rl_episodes.to_le_bytes());
        crate::nn::write_layers_and_checksum(&mut out, &self.weights.layers);
        out
    }

    /// Reads a model file's bytes ([`ModelFile::to_bytes`]); `path` names it in errors.
    pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<Self, ModelFileError> {
        let err = |problem: String| ModelFileError::new(path, problem);
        if bytes.len() < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
            return Err(err(
                "not a SARL model file (it does not start with \"DRCCSARL\")".into(),
            ));
        }
        if bytes.len() < 8 + 4 + 8 + 12 + 8 {
            return Err(err(format!("truncated: {} bytes", bytes.len())));
        }
        let (body, tail) = bytes.split_at(bytes.len() - 8);
        let stored = u64::from_le_bytes(tail.try_into().unwrap_or_default());
        let mut r = Reader::new(body, 8);
        let version = r.u32();
        if version != FORMAT_VERSION {
            return Err(err(format!(
                "format version {version}; this build reads version {FORMAT_VERSION} \
                 (retrain with `drcc train-crowdnav`)"
            )));
        }
        if crate::seeds::fnv1a(body) != stored {
            return Err(err(
                "checksum mismatch: the file is damaged or truncated (retrain with \
                 `drcc train-crowdnav`, or restore it from the repository)"
                    .into(),
            ));
        }
        let seed = r.u64();
        let il_episodes = r.u32();
        let rl_episodes = r.u32();
        let layers =
            crate::nn::read_layers(&mut r, &layer_shapes(), "SARL's network (policy.config)")
                .map_err(err)?;
        Ok(Self {
            weights: Weights { layers },
            seed,
            il_episodes,
            rl_episodes,
        })
    }

    /// Reads the model file at `path` (a regular file of at most [`MAX_FILE_BYTES`]).
    pub fn load(path: &Path) -> Result<Self, ModelFileError> {
        let bytes = crate::nn::read_model_file(
            path,
            "SARL model file",
            "train one with `drcc train-crowdnav`",
            MAX_FILE_BYTES,
        )?;
        Self::from_bytes(&bytes, path)
    }
}
