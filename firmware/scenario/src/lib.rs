//! The fixed scenario that both no_std checks run (x86-64 Linux without std, and the Cortex-M4F
//! firmware under QEMU), so that their outputs can be compared bit for bit.
//!
//! One control step with the default [`ControllerConfig`] from the robot at (−4, 0) towards the
//! goal (4, 0), against three pedestrians walking at constant velocity with isotropic uncertainty
//! growing linearly in time (the first step of `core/examples/crowd.rs`), drawing randomness from
//! [`Generator`] (xoshiro128++, the C API's generator too) seeded with [`SEED`].
//!
//! Two capacity configurations, chosen at build time ([`ScenarioController`]):
//!
//! | feature | name | `Controller<K, N, E, P>` | horizon |
//! |---|---|---|---|
//! | (default) | `paper` | `Controller<40, 400, 40, 16>` ([`drcc_core::PaperController`]) | 4 s |
//! | `small` | `small` | `Controller<20, 100, 10, 8>` | 2 s |
//!
//! The small one is sized for MCUs with 64 KiB of RAM or less: half the horizon, a quarter of the
//! samples and elites, half the pedestrians. The feature `diff-drive` (name `diff-drive`) runs the
//! paper's capacity with the differential-drive plant ([`drcc_core::dynamics::DiffDrive`], the
//! robot facing the goal), so that the unicycle's rollout (`libm` `cosf`/`sinf`) is checked bit
//! for bit too. The feature `paper-cem` (name `paper-cem`) runs the paper's controller,
//! [`ControllerConfig::PAPER`] (no acceleration limit, the best sample applied), in the paper's
//! capacity.
#![no_std]
#![forbid(unsafe_code)]
#![deny(missing_docs)]

use core::fmt;
use core::mem::MaybeUninit;

pub use drcc_core::{Controller, ControllerConfig, InputError, Moments, Plan, Predictions, Status, Sym2, Vec2};

#[cfg(not(feature = "small"))]
mod capacity {
    /// Name of the configuration.
    pub const NAME: &str = if cfg!(feature = "diff-drive") {
        "diff-drive"
    } else if cfg!(feature = "paper-cem") {
        "paper-cem"
    } else {
        "paper"
    };
    /// Horizon `K` (steps of 0.1 s).
    pub const K: usize = 40;
    /// Samples per iteration `N`.
    pub const N: usize = 400;
    /// Elites `E`.
    pub const E: usize = 40;
    /// Pedestrian capacity `P`.
    pub const P: usize = 16;
}

#[cfg(feature = "small")]
mod capacity {
    /// Name of the configuration.
    pub const NAME: &str = "small";
    /// Horizon `K` (steps of 0.1 s).
    pub const K: usize = 20;
    /// Samples per iteration `N`.
    pub const N: usize = 100;
    /// Elites `E`.
    pub const E: usize = 10;
    /// Pedestrian capacity `P`.
    pub const P: usize = 8;
}

pub use capacity::{E, K, N, NAME, P};

/// The controller of the selected configuration.
pub type ScenarioController = Controller<K, N, E, P>;
/// Predictions sized for [`ScenarioController`].
pub type ScenarioPredictions = Predictions<P, K>;
/// Storage for a controller built in place: see [`init_controller`].
pub type ControllerSlot = MaybeUninit<Result<ScenarioController, InputError>>;

/// Seed of the scenario's generator.
pub const SEED: u64 = 42;
/// Robot start position.
pub const ROBOT: Vec2 = Vec2::new(-4.0, 0.0);
/// Goal.
pub const GOAL: Vec2 = Vec2::new(4.0, 0.0);
/// Pedestrians: (position at t = 0, velocity).
pub const CROWD: [(Vec2, Vec2); 3] = [
    (Vec2::new(0.0, 0.05), Vec2::new(0.0, 0.0)),
    (Vec2::new(2.0, 2.0), Vec2::new(0.0, -0.8)),
    (Vec2::new(-1.0, -2.5), Vec2::new(0.3, 1.0)),
];
/// Bound on `|control|` that the check accepts: exactly the paper's `u_max = 2 m/s` (the core's
/// projection guarantees `|u| ≤ u_max` as evaluated in `f32`, with no ulp of overshoot).
pub const CONTROL_NORM_LIMIT: f32 = 2.0;

/// The scenario's generator: xoshiro128++ ([`drcc_core::rng::Xoshiro128PlusPlus`], the C API's
/// too). Integer arithmetic only, so identical on every target, and no multiplication, so cheap
/// on a 32-bit MCU (SplitMix64, the scenario's generator before, took about 45 of the 98
/// instructions of a pair of normals on the Cortex-M4F). Not for cryptography.
pub type Generator = drcc_core::rng::Xoshiro128PlusPlus;

/// The scenario's [`Generator`], seeded with [`SEED`]
/// ([`seed_from_u64`](rand_core::SeedableRng::seed_from_u64)).
pub fn generator() -> Generator {
    <Generator as rand_core::SeedableRng>::seed_from_u64(SEED)
}

/// Fills `preds` with the scenario's forecasts on the controller grid (`K` steps of 0.1 s).
pub fn fill_predictions(preds: &mut ScenarioPredictions) -> Result<(), InputError> {
    preds.clear();
    for (i, (p, v)) in CROWD.iter().enumerate() {
        let mut steps = [Moments::default(); K];
        for (k, m) in steps.iter_mut().enumerate() {
            let tau = (k + 1) as f32 * 0.1;
            *m = Moments { mean: *p + *v * tau, cov: Sym2::isotropic(0.02 * tau) };
        }
        preds.push(i as u32, &steps)?;
    }
    Ok(())
}

/// What one scenario step produced, and whether it passes.
#[derive(Clone, Copy, Debug)]
pub struct Outcome {
    /// The plan's first input.
    pub control: Vec2,
    /// Feasible or not.
    pub status: Status,
    /// Plan cost.
    pub cost: f32,
    /// Largest constraint value (≤ 0 iff feasible).
    pub max_risk: f32,
    /// Risk score.
    pub risk_score: f32,
    /// Feasible candidates seen.
    pub feasible_candidates: u32,
    /// FNV-1a (64-bit) over the bits of every planned input and position, in order.
    pub plan_hash: u64,
    /// `|control|`.
    pub control_norm: f32,
    /// Status Feasible, `|control| ≤ CONTROL_NORM_LIMIT`, `max_risk ≤ 0`, all finite.
    pub pass: bool,
}

fn fnv1a(hash: u64, word: u32) -> u64 {
    let mut h = hash;
    for b in word.to_le_bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01B3);
    }
    h
}

impl Outcome {
    /// Summarizes and checks a plan.
    pub fn from_plan(plan: &Plan<K>) -> Self {
        let mut h = 0xCBF2_9CE4_8422_2325u64;
        for (u, p) in plan.inputs.iter().zip(plan.positions.iter()) {
            for v in [u.x, u.y, p.x, p.y] {
                h = fnv1a(h, v.to_bits());
            }
        }
        let control_norm = plan.control.norm();
        let pass = plan.status == Status::Feasible
            && plan.control.is_finite()
            && control_norm <= CONTROL_NORM_LIMIT
            && plan.max_risk <= 0.0
            && plan.cost.is_finite();
        Self {
            control: plan.control,
            status: plan.status,
            cost: plan.cost,
            max_risk: plan.max_risk,
            risk_score: plan.risk_score,
            feasible_candidates: plan.feasible_candidates,
            plan_hash: h,
            control_norm,
            pass,
        }
    }

    /// Writes the report. The lines from `control_bits` to `plan_hash` must be identical on every
    /// target; `scripts/check-nostd.sh` compares them.
    pub fn write_report<W: fmt::Write>(&self, w: &mut W, target: &str) -> fmt::Result {
        writeln!(w, "target = {target}")?;
        writeln!(w, "config = {NAME} Controller<{K}, {N}, {E}, {P}>")?;
        writeln!(w, "size_of::<Controller>() = {}", core::mem::size_of::<ScenarioController>())?;
        writeln!(w, "size_of::<Predictions>() = {}", core::mem::size_of::<ScenarioPredictions>())?;
        writeln!(
            w,
            "control = ({:.6}, {:.6}) |control| = {:.6} ({:#010x})",
            self.control.x,
            self.control.y,
            self.control_norm,
            self.control_norm.to_bits()
        )?;
        // The core's radial projection can round one ulp above u_max; the check tolerates
        // CONTROL_NORM_LIMIT, this line says whether the strict bound held.
        writeln!(w, "control_norm_strictly_within_u_max = {}", self.control_norm <= 2.0)?;
        writeln!(w, "status = {:?}", self.status)?;
        writeln!(
            w,
            "cost = {:.6} max_risk = {:.6} risk_score = {:.6} feasible_candidates = {}",
            self.cost, self.max_risk, self.risk_score, self.feasible_candidates
        )?;
        writeln!(w, "control_bits = {:#010x} {:#010x}", self.control.x.to_bits(), self.control.y.to_bits())?;
        writeln!(
            w,
            "scalar_bits = {:#010x} {:#010x} {:#010x}",
            self.cost.to_bits(),
            self.max_risk.to_bits(),
            self.risk_score.to_bits()
        )?;
        writeln!(w, "plan_hash = {:#018x}", self.plan_hash)?;
        writeln!(w, "result = {}", if self.pass { "PASS" } else { "FAIL" })
    }
}

/// The scenario's control step on `controller` against `preds` (filled by
/// [`fill_predictions`]): resets the controller (no warm start) and draws from a fresh
/// [`generator`]. Not inlined, so that the step's working storage is on
/// the stack only while it runs, not in the caller's frame for the whole program.
#[inline(never)]
pub fn step(controller: &mut ScenarioController, preds: &ScenarioPredictions) -> Result<Outcome, InputError> {
    let mut rng = generator();
    controller.reset();
    let plan = controller.step(ROBOT, GOAL, preds, &mut rng)?;
    Ok(Outcome::from_plan(plan))
}

/// [`fill_predictions`], then [`step`].
pub fn run(controller: &mut ScenarioController, preds: &mut ScenarioPredictions) -> Result<Outcome, InputError> {
    fill_predictions(preds)?;
    step(controller, preds)
}

/// The scenario's configuration: the default, with the differential-drive plant under the
/// feature `diff-drive`, [`ControllerConfig::PAPER`] under the feature `paper-cem`.
pub fn config() -> ControllerConfig {
    #[cfg(feature = "diff-drive")]
    {
        ControllerConfig {
            plant: drcc_core::dynamics::Plant::DiffDrive(drcc_core::dynamics::DiffDrive::default()),
            ..ControllerConfig::default()
        }
    }
    #[cfg(all(feature = "paper-cem", not(feature = "diff-drive")))]
    {
        ControllerConfig::PAPER
    }
    #[cfg(not(any(feature = "diff-drive", feature = "paper-cem")))]
    {
        ControllerConfig::default()
    }
}

/// A controller with the scenario's configuration ([`config`]), returned by value (the caller's
/// frame holds it, and every move of it is a `size_of::<ScenarioController>()` copy).
pub fn new_controller() -> Result<ScenarioController, InputError> {
    ScenarioController::new(config())
}

/// Builds the controller with the default configuration into `slot` (for example a `static`, so
/// that it lives in `.bss` rather than on the stack) and returns it. Safe code:
/// [`MaybeUninit::write`] returns the initialized reference.
///
/// Not inlined, so that the controller-sized temporary in which `Controller::new` builds its
/// value (rustc/LLVM do not construct it in place) lives in this function's frame, which is gone
/// before the step runs, rather than in the caller's.
#[inline(never)]
pub fn init_controller(slot: &mut ControllerSlot) -> Result<&mut ScenarioController, InputError> {
    slot.write(new_controller()).as_mut().map_err(|e| *e)
}
