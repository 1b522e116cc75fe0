//! SARL's training as CrowdNav runs it (`crowd_nav/train.py`, `utils/trainer.py`,
//! `utils/explorer.py`, `utils/memory.py`; values from `configs/train.config` and
//! `policy.config`), and its test (`crowd_nav/test.py`: `run_k_episodes(test_size, 'test')`).
//!
//! 1. **Imitation learning.** `il_episodes` circle-crossing episodes driven by ORCA
//!    (`il_policy = orca`, every radius `+ 0.01 + safety_space`, `safety_space = 0.15` since
//!    the robot is invisible); of the episodes that end at the goal or in a collision, every
//!    state's value is its discounted return `Σ_{t≥i} γ^{(t−i)Δt·v_pref} r_t`
//!    (`explorer.py`, `update_memory`, `imitation_learning=True`). Then `il_epochs` epochs of
//!    shuffled mini-batches of `batch_size` over the memory, SGD (momentum 0.9) at
//!    `il_learning_rate` on the squared error (`trainer.py`, `optimize_epoch`).
//! 2. **Reinforcement learning.** `rl_episodes` episodes of the ε-greedy SARL policy (ε from
//!    `epsilon_start` down to `epsilon_end` linearly over `epsilon_decay` episodes), each
//!    followed by `train_batches` mini-batches at `rl_learning_rate` (a new SGD, momentum 0.9).
//!    A kept episode's states get the target `r_i + γ^{Δt·v_pref} V_target(s_{i+1})` (the last:
//!    `r_i`) from the target network, a copy of the network every `target_update_interval`
//!    episodes (`explorer.py`, `update_memory`). The memory holds the last `capacity` pairs.
//! 3. **Validation** every `evaluation_interval` episodes (`val_size` episodes, greedy), and
//!    the **test**: `test_size` greedy episodes.
//!
//! Every random choice (the placements, ε-greedy draws, the mini-batches, the initial
//! weights) comes from PCG streams seeded by the seed, so a seed fixes the model.
//! Validation and test episodes are the same for every seed (CrowdNav seeds them by case
//! number).

use burn::optim::momentum::MomentumConfig;
use burn::optim::{GradientsParams, SgdConfig};
use burn::tensor::{Device, Tensor, TensorData};
use rand_core::SeedableRng;
use rand_pcg::Pcg64Mcg;
use serde::Serialize;

use crate::crowd::orca::{self, OrcaParams};
use crate::crowd::{AgentState, CrowdError};
use crate::seeds::{combine, hash_str};

use super::env::{EnvConfig, StepInfo, TrainEnv, observe};
use super::network::{JOINT_STATE_DIM, ModelFile, RobotState, ValueNetwork, Weights, joint_state};
use super::{GAMMA, SarlModel, action_space};

/// Training settings (`train.config`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct TrainConfig {
    /// `il_episodes = 3000`.
    pub il_episodes: usize,
    /// `il_epochs = 50`.
    pub il_epochs: usize,
    /// `il_learning_rate = 0.01`.
    pub il_learning_rate: f64,
    /// `safety_space = 0.15` (m), added to every radius of the ORCA demonstrator.
    pub safety_space: f64,
    /// `rl_learning_rate = 0.001`.
    pub rl_learning_rate: f64,
    /// `train_batches = 100`.
    pub train_batches: usize,
    /// `train_episodes = 10000`.
    pub rl_episodes: usize,
    /// `target_update_interval = 50`.
    pub target_update_interval: usize,
    /// `evaluation_interval = 1000`.
    pub evaluation_interval: usize,
    /// `checkpoint_interval = 1000`: the model so far is handed out every this many RL
    /// episodes (and once after imitation learning, CrowdNav's `il_model.pth`).
    pub checkpoint_interval: usize,
    /// `capacity = 100000`.
    pub capacity: usize,
    /// `epsilon_start = 0.5`.
    pub epsilon_start: f64,
    /// `epsilon_end = 0.1`.
    pub epsilon_end: f64,
    /// `epsilon_decay = 4000`.
    pub epsilon_decay: f64,
    /// `batch_size = 100`.
    pub batch_size: usize,
    /// `env.config`, `val_size = 100`.
    pub val_size: usize,
    /// `env.config`, `test_size = 500`.
    pub test_size: usize,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            il_episodes: 3000,
            il_epochs: 50,
            il_learning_rate: 0.01,
            safety_space: 0.15,
            rl_learning_rate: 0.001,
            train_batches: 100,
            rl_episodes: 10_000,
            target_update_interval: 50,
            evaluation_interval: 1000,
            checkpoint_interval: 1000,
            capacity: 100_000,
            epsilon_start: 0.5,
            epsilon_end: 0.1,
            epsilon_decay: 4000.0,
            batch_size: 100,
            val_size: 100,
            test_size: 500,
        }
    }
}

impl TrainConfig {
    /// ε at RL episode `episode` (`train.py`).
    pub fn epsilon(&self, episode: usize) -> f64 {
        if (episode as f64) < self.epsilon_decay {
            self.epsilon_start
                + (self.epsilon_end - self.epsilon_start) / self.epsilon_decay * episode as f64
        } else {
            self.epsilon_end
        }
    }
}

/// Success, collisions and time of a set of greedy episodes (`explorer.py`,
/// `run_k_episodes`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct EpisodeStats {
    /// Episodes.
    pub episodes: usize,
    /// Reached the goal.
    pub success: usize,
    /// Hit a human.
    pub collision: usize,
    /// Out of time.
    pub timeout: usize,
    /// Mean time to the goal of the successes (s) (the time limit without one).
    pub nav_time: f64,
    /// Mean discounted return.
    pub total_reward: f64,
    /// Steps in danger per step (`Frequency of being in danger`).
    pub danger_frequency: f64,
    /// Mean gap (m) at the steps in danger.
    pub danger_min_dist: f64,
}

impl EpisodeStats {
    /// Success rate.
    pub fn success_rate(&self) -> f64 {
        self.success as f64 / self.episodes.max(1) as f64
    }
    /// Collision rate.
    pub fn collision_rate(&self) -> f64 {
        self.collision as f64 / self.episodes.max(1) as f64
    }
}

/// One line of the training log.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LogEntry {
    /// `"il"` (one per epoch), `"rl"` (one per episode) or `"val"`.
    pub phase: &'static str,
    /// Epoch or episode.
    pub index: usize,
    /// Mean squared error of the mini-batches.
    pub loss: f64,
    /// Validation statistics (`"val"` entries).
    pub stats: Option<EpisodeStats>,
}

/// A trained model and how training went.
#[derive(Clone, Debug)]
pub struct Trained {
    /// The model file.
    pub file: ModelFile,
    /// The log.
    pub log: Vec<LogEntry>,
    /// Pairs in the memory after imitation learning.
    pub il_memory: usize,
}

/// The memory of (joint states, value) pairs (`memory.py`, `ReplayMemory`).
struct Memory {
    states: Vec<Vec<f32>>,
    values: Vec<f32>,
    position: usize,
    capacity: usize,
}

impl Memory {
    fn push(&mut self, state: Vec<f32>, value: f32) {
        if self.states.len() < self.position + 1 {
            self.states.push(state);
            self.values.push(value);
        } else {
            self.states[self.position] = state;
            self.values[self.position] = value;
        }
        self.position = (self.position + 1) % self.capacity;
    }
}

/// The episode seeds: CrowdNav's phases use separate case streams.
fn case_seed(phase: &str, seed: u64, case: usize) -> u64 {
    combine(combine(hash_str(phase), seed), case as u64)
}

/// Seed of validation case `case` (the same for every training seed).
pub fn val_seed(case: usize) -> u64 {
    case_seed("crowdnav-val", 0, case)
}

/// Seed of test case `case` (the same for every training seed).
pub fn test_seed(case: usize) -> u64 {
    case_seed("crowdnav-test", 0, case)
}

/// A uniform index below `n`.
fn below(rng: &mut Pcg64Mcg, n: usize) -> usize {
    ((drcc_core::rng::uniform(rng) * n as f64) as usize).min(n - 1)
}

/// ORCA's velocity for the robot (`crowd_sim/envs/policy/orca.py`, `predict`): the robot
/// and the humans with every radius `+ 0.01 + safety_space`, the robot's preferred velocity
/// toward the goal, unit length beyond 1 m.
fn orca_action(env: &TrainEnv, safety_space: f64) -> [f64; 2] {
    let r = env.robot();
    let me = AgentState {
        position: r.position,
        velocity: r.velocity,
        radius: r.radius,
    };
    let others: Vec<AgentState> = env
        .humans()
        .iter()
        .map(|h| AgentState {
            position: h.position,
            velocity: h.velocity,
            radius: h.radius,
        })
        .collect();
    let e = [r.goal[0] - r.position[0], r.goal[1] - r.position[1]];
    let n = (e[0] * e[0] + e[1] * e[1]).sqrt();
    let pref = if n > 1.0 { [e[0] / n, e[1] / n] } else { e };
    let params = OrcaParams {
        radius_margin: 0.01 + safety_space,
        ..OrcaParams::CROWDNAV
    };
    orca::velocity(
        &me,
        &others,
        pref,
        r.v_pref,
        env.config().time_step,
        &params,
    )
}

/// The joint states of the robot and every human now, `[humans][13]` flattened
/// (`multi_human_rl.py`, `transform`).
fn transform(robot: &RobotState, env: &TrainEnv) -> Vec<f32> {
    env.humans()
        .iter()
        .flat_map(|h| joint_state(robot, h))
        .collect()
}

/// Who drives an episode.
enum Driver<'a> {
    /// The ORCA demonstrator.
    Orca(f64),
    /// SARL, ε-greedy.
    Sarl(&'a SarlModel, f64),
}

/// One finished episode: the joint state and reward of every step, and how it ended.
struct Episode {
    states: Vec<Vec<f32>>,
    rewards: Vec<f64>,
    end: StepInfo,
    time: f64,
    danger: Vec<f64>,
}

fn run_episode(
    config: &EnvConfig,
    seed: u64,
    driver: &Driver<'_>,
    actions: &[[f64; 2]],
    rng: &mut Pcg64Mcg,
) -> Result<Episode, CrowdError> {
    let mut env = TrainEnv::reset(config, seed)?;
    let dt = config.time_step;
    let (mut states, mut rewards, mut danger) = (Vec::new(), Vec::new(), Vec::new());
    loop {
        let robot = env.robot();
        let next = env.next_crowd();
        let action = match *driver {
            Driver::Orca(safety) => orca_action(&env, safety),
            Driver::Sarl(model, epsilon) => {
                if robot.reached_goal() {
                    [0.0, 0.0]
                } else if epsilon > 0.0 && drcc_core::rng::uniform(rng) < epsilon {
                    actions[below(rng, actions.len())]
                } else {
                    let humans = observe(&next);
                    let (i, _) =
                        model.best_action(&robot, &humans, actions, dt, |a| env.reward(a).0);
                    actions[i]
                }
            }
        };
        states.push(transform(&robot, &env));
        let (reward, info) = env.step(action, Some(next));
        rewards.push(reward);
        if let StepInfo::Danger(d) = info {
            danger.push(d);
        }
        if info.done() {
            return Ok(Episode {
                states,
                rewards,
                end: info,
                time: env.time(),
                danger,
            });
        }
    }
}

/// Greedy episodes of `model` on the cases `seeds` (validation or test).
pub fn evaluate(
    model: &SarlModel,
    config: &EnvConfig,
    seeds: impl Iterator<Item = u64>,
) -> Result<EpisodeStats, CrowdError> {
    let actions = action_space(config.scenario.robot_v_pref);
    let mut rng = Pcg64Mcg::seed_from_u64(0);
    let mut s = EpisodeStats::default();
    let (mut times, mut steps, mut danger, mut danger_sum, mut ret) = (0.0, 0usize, 0, 0.0, 0.0);
    let discount = GAMMA.powf(config.time_step * config.scenario.robot_v_pref);
    for seed in seeds {
        let ep = run_episode(config, seed, &Driver::Sarl(model, 0.0), &actions, &mut rng)?;
        s.episodes += 1;
        match ep.end {
            StepInfo::ReachGoal => {
                s.success += 1;
                times += ep.time;
            }
            StepInfo::Collision => s.collision += 1,
            _ => s.timeout += 1,
        }
        steps += ep.rewards.len();
        danger += ep.danger.len();
        danger_sum += ep.danger.iter().sum::<f64>();
        ret += ep
            .rewards
            .iter()
            .enumerate()
            .map(|(t, r)| discount.powi(t as i32) * r)
            .sum::<f64>();
    }
    s.nav_time = if s.success > 0 {
        times / s.success as f64
    } else {
        config.scenario.time_limit
    };
    s.total_reward = ret / s.episodes.max(1) as f64;
    s.danger_frequency = danger as f64 / steps.max(1) as f64;
    s.danger_min_dist = if danger > 0 {
        danger_sum / danger as f64
    } else {
        0.0
    };
    Ok(s)
}

/// One SGD step on the pairs `idx` of `memory`: the mean squared error before the step.
fn sgd_step(
    network: ValueNetwork,
    optim: &mut burn::optim::ModuleOptimizer,
    memory: &Memory,
    idx: &[usize],
    humans: usize,
    lr: f64,
    device: &Device,
) -> (ValueNetwork, f64) {
    let b = idx.len();
    let mut x = Vec::with_capacity(b * humans * JOINT_STATE_DIM);
    let mut y = Vec::with_capacity(b);
    for &i in idx {
        x.extend_from_slice(&memory.states[i]);
        y.push(memory.values[i]);
    }
    let x = Tensor::<3>::from_data(TensorData::new(x, [b, humans, JOINT_STATE_DIM]), device);
    let y = Tensor::<2>::from_data(TensorData::new(y, [b, 1]), device);
    let loss = (network.forward(x) - y).powf_scalar(2.0).mean();
    let value = f64::from(loss.clone().into_scalar::<f32>());
    let grads = GradientsParams::from_grads(loss.backward(), &network);
    (optim.step(lr, network, grads), value)
}

fn sgd() -> burn::optim::ModuleOptimizer {
    // PyTorch's `optim.SGD(lr, momentum=0.9)`: no dampening (burn's default is 0.1).
    SgdConfig::new()
        .with_momentum(Some(
            MomentumConfig::new().with_momentum(0.9).with_dampening(0.0),
        ))
        .init()
}

/// Trains SARL ([module docs](self)); `progress(phase, done, total)` reports each episode and
/// epoch, `checkpoint(model, log)` receives the model and the log so far after imitation
/// learning and every `checkpoint_interval` RL episodes.
pub fn train(
    config: &TrainConfig,
    env: &EnvConfig,
    seed: u64,
    mut progress: impl FnMut(&str, usize, usize),
    mut checkpoint: impl FnMut(&ModelFile, &[LogEntry]),
) -> Result<Trained, CrowdError> {
    let device = Device::flex().autodiff();
    let humans = env.scenario.humans;
    let mut rng = Pcg64Mcg::seed_from_u64(combine(seed, hash_str("crowdnav-train-rng")));
    let mut network = ValueNetwork::from_weights(&Weights::init(seed), &device);
    let mut memory = Memory {
        states: Vec::new(),
        values: Vec::new(),
        position: 0,
        capacity: config.capacity.max(1),
    };
    let dt = env.time_step;
    let discount = GAMMA.powf(dt * env.scenario.robot_v_pref);
    let actions = action_space(env.scenario.robot_v_pref);
    let mut log = Vec::new();
    let mut case = 0usize;

    // Imitation learning.
    for e in 0..config.il_episodes {
        let ep = run_episode(
            env,
            case_seed("crowdnav-train", seed, case),
            &Driver::Orca(config.safety_space),
            &actions,
            &mut rng,
        )?;
        case += 1;
        if matches!(ep.end, StepInfo::ReachGoal | StepInfo::Collision) {
            // Σ_{t≥i} γ̄^{t−i} r_t, from the end backwards.
            let mut value = 0.0;
            let mut values = vec![0.0; ep.rewards.len()];
            for i in (0..ep.rewards.len()).rev() {
                value = ep.rewards[i] + discount * value;
                values[i] = value;
            }
            for (s, v) in ep.states.into_iter().zip(values) {
                memory.push(s, v as f32);
            }
        }
        progress("imitation episodes", e + 1, config.il_episodes);
    }
    let il_memory = memory.states.len();
    if il_memory > 0 {
        let mut optim = sgd();
        let mut order: Vec<usize> = (0..il_memory).collect();
        for epoch in 0..config.il_epochs {
            shuffle(&mut order, &mut rng);
            let mut sum = 0.0;
            let mut batches = 0;
            for chunk in order.chunks(config.batch_size.max(1)) {
                let (n, l) = sgd_step(
                    network,
                    &mut optim,
                    &memory,
                    chunk,
                    humans,
                    config.il_learning_rate,
                    &device,
                );
                network = n;
                sum += l;
                batches += 1;
            }
            log.push(LogEntry {
                phase: "il",
                index: epoch,
                loss: sum / f64::from(batches.max(1)),
                stats: None,
            });
            progress("imitation epochs", epoch + 1, config.il_epochs);
        }
    }

    let file = |n: &ValueNetwork, rl: usize| ModelFile {
        weights: n.weights(),
        seed,
        il_episodes: config.il_episodes as u32,
        rl_episodes: rl as u32,
    };
    checkpoint(&file(&network, 0), &log);

    // Reinforcement learning.
    let snapshot = |n: &ValueNetwork| {
        SarlModel::new(
            ModelFile {
                weights: n.weights(),
                seed,
                il_episodes: 0,
                rl_episodes: 0,
            },
            "training",
        )
    };
    let mut target = snapshot(&network);
    let mut optim = sgd();
    for episode in 0..config.rl_episodes {
        if config.evaluation_interval > 0 && episode % config.evaluation_interval == 0 {
            let stats = evaluate(&snapshot(&network), env, (0..config.val_size).map(val_seed))?;
            log.push(LogEntry {
                phase: "val",
                index: episode,
                loss: f64::NAN,
                stats: Some(stats),
            });
        }
        let policy = snapshot(&network);
        let ep = run_episode(
            env,
            case_seed("crowdnav-train", seed, case),
            &Driver::Sarl(&policy, config.epsilon(episode)),
            &actions,
            &mut rng,
        )?;
        case += 1;
        if matches!(ep.end, StepInfo::ReachGoal | StepInfo::Collision) {
            let n = ep.states.len();
            let next_values = if n > 1 {
                let flat: Vec<f32> = ep.states[1..].iter().flatten().copied().collect();
                target.values(flat, n - 1, humans)
            } else {
                Vec::new()
            };
            for (i, s) in ep.states.into_iter().enumerate() {
                let v = if i + 1 == n {
                    ep.rewards[i]
                } else {
                    ep.rewards[i] + discount * f64::from(next_values[i])
                };
                memory.push(s, v as f32);
            }
        }
        let mut sum = 0.0;
        let len = memory.states.len();
        if len > 0 {
            for _ in 0..config.train_batches {
                let idx = sample(len, config.batch_size.max(1), &mut rng);
                let (n, l) = sgd_step(
                    network,
                    &mut optim,
                    &memory,
                    &idx,
                    humans,
                    config.rl_learning_rate,
                    &device,
                );
                network = n;
                sum += l;
            }
        }
        log.push(LogEntry {
            phase: "rl",
            index: episode,
            loss: sum / config.train_batches.max(1) as f64,
            stats: None,
        });
        if (episode + 1) % config.target_update_interval.max(1) == 0 {
            target = snapshot(&network);
        }
        progress("reinforcement episodes", episode + 1, config.rl_episodes);
        if config.checkpoint_interval > 0 && (episode + 1) % config.checkpoint_interval == 0 {
            checkpoint(&file(&network, episode + 1), &log);
        }
    }
    Ok(Trained {
        file: file(&network, config.rl_episodes),
        log,
        il_memory,
    })
}

/// Fisher–Yates.
fn shuffle(v: &mut [usize], rng: &mut Pcg64Mcg) {
    for i in (1..v.len()).rev() {
        let j = below(rng, i + 1);
        v.swap(i, j);
    }
}

/// `k` distinct indices below `n` (all of them if `n ≤ k`): the first batch of a shuffled
/// `DataLoader` (`trainer.py`, `optimize_batch`).
fn sample(n: usize, k: usize, rng: &mut Pcg64Mcg) -> Vec<usize> {
    let mut v: Vec<usize> = (0..n).collect();
    let k = k.min(n);
    for i in 0..k {
        let j = i + below(rng, n - i);
        v.swap(i, j);
    }
    v.truncate(k);
    v
}

/// The training and test report: CrowdNav's test (circle crossing, 5 ORCA humans, the robot
/// invisible) and the validation runs during training.
pub fn report_markdown(
    model: &SarlModel,
    test: &EpisodeStats,
    test_seconds: f64,
    log: &[LogEntry],
) -> String {
    let mut s = String::new();
    s.push_str("# CrowdNav (SARL): CrowdNav's test\n\n");
    s.push_str(&format!(
        "Model `{}`: seed {}, {} imitation episodes, {} reinforcement episodes \
         (CrowdNav: 3000 and 10000).\n\n",
        model.source, model.file.seed, model.file.il_episodes, model.file.rl_episodes
    ));
    s.push_str(&format!(
        "{} circle-crossing episodes, 5 ORCA humans, the robot invisible, greedy policy \
         ({:.0} s on one thread).\n\n",
        test.episodes, test_seconds
    ));
    s.push_str("| | success | collision | timeout | time to goal (s) | discounted return | danger frequency | gap in danger (m) |\n");
    s.push_str("|---|---|---|---|---|---|---|---|\n");
    s.push_str(&format!(
        "| ours | {:.2} | {:.2} | {:.2} | {:.2} | {:.4} | {:.2} | {:.2} |\n",
        test.success_rate(),
        test.collision_rate(),
        test.timeout as f64 / test.episodes.max(1) as f64,
        test.nav_time,
        test.total_reward,
        test.danger_frequency,
        test.danger_min_dist
    ));
    s.push_str(
        "\nCrowdNav's README publishes no SARL test figures (a learning-curve image only); the \
         paper's Table I (invisible robot, 5 humans, 500 cases) is not reproduced here because no \
         copy of it could be checked from this machine. See docs/crowdnav.md.\n\n",
    );
    let val: Vec<&LogEntry> = log.iter().filter(|e| e.phase == "val").collect();
    if !val.is_empty() {
        s.push_str("Validation (100 episodes) during reinforcement learning:\n\n| episode | success | collision | time to goal (s) |\n|---|---|---|---|\n");
        for e in val {
            if let Some(v) = e.stats {
                s.push_str(&format!(
                    "| {} | {:.2} | {:.2} | {:.2} |\n",
                    e.index,
                    v.success_rate(),
                    v.collision_rate(),
                    v.nav_time
                ));
            }
        }
        s.push('\n');
    }
    s
}
