//! One or two controller steps (`Controller<8, 16, 4, 4>`) on arbitrary configuration, robot,
//! goal and pedestrians (NaN, ±∞, subnormals, huge values, degenerate and indefinite
//! covariances, duplicated / coincident pedestrians, pushes beyond capacity).
//!
//! Invariants: nothing panics; construction and each step return an error value or a plan whose
//! control (and every planned input) is finite, within the input bound and (for a plant with
//! acceleration limits) within `a_max·Δt` of the input before it, whose positions,
//! cost, max_risk and risk score are finite, whose status agrees with max_risk; a push beyond
//! capacity is `CapacityExceeded`; and `step_batched` with a backend that evaluates like the
//! core (`Problem::evaluate`) gives a bit-identical plan, as its documentation promises.
#![no_main]

use drcc_core::cem::{CemConfig, Evaluation, PlanChoice};
use drcc_core::cost::CostWeights;
use drcc_core::dynamics::{DiffDrive, InputBound, Plant, SingleIntegrator};
use drcc_core::{
    BatchEvaluator, Controller, ControllerConfig, InputError, Moments, Plan, Predictions, Problem,
    RiskAllocation, RiskConfig, RiskModel, Status, Sym2, Vec2,
};
use drcc_fuzz::{SplitMix64, Src};
use libfuzzer_sys::fuzz_target;

const K: usize = 8;
const N: usize = 16;
const E: usize = 4;
const P: usize = 4;
type Ctl = Controller<K, N, E, P>;
type Preds = Predictions<P, K>;

fn vec2(s: &mut Src) -> Vec2 {
    Vec2::new(s.f32(), s.f32())
}

fn cov(s: &mut Src) -> Sym2 {
    match s.u8() % 4 {
        0 => Sym2::isotropic(s.f32_pos()),
        1 => Sym2::ZERO,
        // Rank one (exactly singular) along a direction.
        2 => {
            let (a, b) = (s.f32(), s.f32());
            Sym2::new(a * a, a * b, b * b)
        }
        _ => Sym2::new(s.f32(), s.f32(), s.f32()),
    }
}

fn config(s: &mut Src) -> ControllerConfig {
    let mut c = ControllerConfig::default();
    let flags = s.u8();
    if flags & 1 != 0 {
        let accel = |s: &mut Src| if s.bool() { Some(s.f32_pos()) } else { None };
        c.plant = if s.bool() {
            Plant::SingleIntegrator(SingleIntegrator {
                dt: s.f32_pos(),
                bound: if s.bool() {
                    InputBound::Box(s.f32_pos())
                } else {
                    InputBound::Norm(s.f32_pos())
                },
                accel_max: accel(s),
            })
        } else {
            Plant::DiffDrive(DiffDrive {
                dt: s.f32_pos(),
                v_max: s.f32_pos(),
                v_min: -s.f32_pos(),
                omega_max: s.f32_pos(),
                accel_max: accel(s),
                alpha_max: accel(s),
            })
        };
    }
    if flags & 2 != 0 {
        c.cost = CostWeights {
            position: s.f32_pos(),
            terminal: s.f32_pos(),
            input: s.f32_pos(),
            discount: s.f32_pos(),
        };
    }
    c.risk = RiskConfig {
        model: match s.u8() % 4 {
            0 => RiskModel::Paper,
            1 => RiskModel::Tight,
            2 => RiskModel::Exact,
            _ => RiskModel::ReferenceCompat,
        },
        allocation: if s.bool() {
            RiskAllocation::Joint
        } else {
            RiskAllocation::PerStep
        },
        epsilon: if flags & 4 != 0 { s.f32_pos() } else { 0.05 },
        collision_radius: if flags & 8 != 0 { s.f32_pos() } else { 0.4 },
    };
    c.cem = CemConfig {
        iterations: 1 + usize::from(s.u8() % 3),
        smoothing: if flags & 16 != 0 { s.f32_pos() } else { 0.8 },
        std_min: if flags & 32 != 0 { s.f32_pos() } else { 0.05 },
        warm_start: s.bool(),
        choice: match s.u8() % 3 {
            0 => PlanChoice::BestSample,
            1 => PlanChoice::Mean,
            _ => PlanChoice::EliteMean,
        },
        noise_correlation: if flags & 64 != 0 { s.f32_pos() } else { 0.9 },
    };
    c
}

/// Fills `preds` with up to `P + 2` push attempts of various kinds.
fn predictions(s: &mut Src, preds: &mut Preds) {
    let attempts = usize::from(s.u8()) % (P + 3);
    let mut last: Option<[Moments; K]> = None;
    for id in 0..attempts as u32 {
        let full = preds.len() >= P;
        let before = preds.len();
        let r: Result<(), InputError> = match s.u8() % 5 {
            // Explicit moments at every step.
            0 => {
                let mut steps = [Moments::default(); K];
                for m in steps.iter_mut() {
                    *m = Moments {
                        mean: vec2(s),
                        cov: cov(s),
                    };
                }
                last = Some(steps);
                preds.push(id, &steps)
            }
            // Constant velocity, covariance growing linearly.
            1 => {
                let (p, v, c) = (vec2(s), vec2(s), cov(s));
                let mut steps = [Moments::default(); K];
                for (k, m) in steps.iter_mut().enumerate() {
                    let t = (k + 1) as f32 * 0.1;
                    *m = Moments {
                        mean: p + v * t,
                        cov: Sym2::new(c.xx * t, c.xy * t, c.yy * t),
                    };
                }
                last = Some(steps);
                preds.push(id, &steps)
            }
            // A duplicate of the previous pedestrian (or a pedestrian on the robot).
            2 => {
                let steps = last.unwrap_or([Moments::default(); K]);
                preds.push(id, &steps)
            }
            // A forecast on its own grid, interpolated.
            3 => {
                let h = usize::from(s.u8() % 5);
                let mut f = [Moments::default(); 4];
                for m in f.iter_mut().take(h) {
                    *m = Moments {
                        mean: vec2(s),
                        cov: cov(s),
                    };
                }
                let origin = vec2(s);
                let (dt_pred, age, dt) = (s.f32_pos(), s.f32_pos(), s.f32_pos());
                preds
                    .push_forecast(id, origin, &f[..h], dt_pred, age, dt)
                    .map(|_| ())
            }
            // From samples.
            _ => {
                let n = usize::from(s.u8() % 5);
                let mut pts = [Vec2::ZERO; 4];
                for p in pts.iter_mut().take(n) {
                    *p = vec2(s);
                }
                match drcc_core::moments::sample_moments(&pts[..n]) {
                    Ok(m) => preds.push(id, &[m; K]),
                    // Bad samples: no push was attempted.
                    Err(_) => continue,
                }
            }
        };
        if full {
            assert!(
                matches!(r, Err(InputError::CapacityExceeded { .. })),
                "push beyond capacity gave {r:?}"
            );
        }
        match r {
            Ok(()) => assert_eq!(preds.len(), before + 1),
            Err(_) => assert_eq!(preds.len(), before, "a failed push changed the set"),
        }
    }
}

/// `|x − y| ≤ limit·Δt`, allowing `f32` rounding of the projection (relative 1e-5 of the
/// increment bound, or of the operands' size where that is larger).
fn rate_ok(x: f32, y: f32, limit: Option<f32>, dt: f32) -> bool {
    limit.is_none_or(|a| {
        let slack = 1e-5 * (a * dt).max(x.abs().max(y.abs()));
        (x - y).abs() <= a * dt + slack
    })
}

fn check_plan(plan: &Plan<K>, cfg: &ControllerConfig, prev: Vec2) {
    let dt = cfg.plant.dt();
    let within = |u: Vec2, last: Vec2| {
        u.is_finite()
            && match cfg.plant {
                Plant::SingleIntegrator(p) => {
                    let ok = match p.bound {
                        InputBound::Norm(m) => u.norm() <= m,
                        InputBound::Box(m) => u.max_abs() <= m,
                    };
                    let (d, size) = ((u - last).norm(), u.norm().max(last.norm()));
                    ok && p
                        .accel_max
                        .is_none_or(|a| d <= a * dt + 1e-5 * (a * dt).max(size))
                }
                Plant::DiffDrive(p) => {
                    u.x >= p.v_min
                        && u.x <= p.v_max
                        && u.y.abs() <= p.omega_max
                        && rate_ok(u.x, last.x, p.accel_max, dt)
                        && rate_ok(u.y, last.y, p.alpha_max, dt)
                }
            }
    };
    assert!(
        within(plan.control, prev),
        "control {:?} outside {:?} from {prev:?}",
        plan.control,
        cfg.plant
    );
    assert_eq!(plan.control.to_bits_pair(), plan.inputs[0].to_bits_pair());
    let mut last = prev;
    for (k, u) in plan.inputs.iter().enumerate() {
        assert!(
            within(*u, last),
            "input {k} {u:?} outside {:?} from {last:?}",
            cfg.plant
        );
        last = *u;
    }
    for (k, p) in plan.positions.iter().enumerate() {
        assert!(p.is_finite(), "position {k} not finite: {p:?}");
    }
    assert!(plan.cost.is_finite(), "cost {}", plan.cost);
    assert!(plan.max_risk.is_finite(), "max_risk {}", plan.max_risk);
    assert!(
        plan.risk_score.is_finite(),
        "risk_score {}",
        plan.risk_score
    );
    if plan.status == Status::Feasible {
        assert!(
            plan.max_risk <= 0.0,
            "Feasible plan with max_risk {}",
            plan.max_risk
        );
    }
}

trait Bits {
    fn to_bits_pair(self) -> (u32, u32);
}
impl Bits for Vec2 {
    fn to_bits_pair(self) -> (u32, u32) {
        (self.x.to_bits(), self.y.to_bits())
    }
}

fn same_plan(a: &Plan<K>, b: &Plan<K>) -> bool {
    let v = |x: &[Vec2; K]| x.map(|u| u.to_bits_pair());
    a.control.to_bits_pair() == b.control.to_bits_pair()
        && v(&a.inputs) == v(&b.inputs)
        && v(&a.positions) == v(&b.positions)
        && a.status == b.status
        && a.cost.to_bits() == b.cost.to_bits()
        && a.max_risk.to_bits() == b.max_risk.to_bits()
        && a.risk_score.to_bits() == b.risk_score.to_bits()
}

/// A batch backend that evaluates exactly like the core.
struct Reference {
    problem: Option<(
        Vec2,
        f32,
        Vec2,
        Preds,
        drcc_core::cem::RiskContext,
        Plant,
        CostWeights,
        usize,
    )>,
    pushed: Vec<(u32, [Vec2; K])>,
}

impl BatchEvaluator<K, P> for Reference {
    type Error = ();
    fn begin(&mut self, p: &Problem<'_, K, P>) -> Result<(), ()> {
        self.problem = Some((
            p.robot,
            p.heading,
            p.goal,
            p.predictions.clone(),
            p.risk,
            p.plant,
            p.cost,
            p.candidates,
        ));
        Ok(())
    }
    fn push(&mut self, index: u32, inputs: &[Vec2; K]) {
        self.pushed.push((index, *inputs));
    }
    fn evaluate(&mut self, visit: &mut dyn FnMut(u32, &[Vec2; K], Evaluation)) -> Result<(), ()> {
        let (robot, heading, goal, preds, risk, plant, cost, candidates) =
            self.problem.as_ref().ok_or(())?;
        let problem = Problem {
            robot: *robot,
            heading: *heading,
            goal: *goal,
            predictions: preds,
            risk: *risk,
            plant: *plant,
            cost: *cost,
            candidates: *candidates,
        };
        let mut positions = [Vec2::ZERO; K];
        for (index, inputs) in self.pushed.drain(..) {
            let ev = problem.evaluate(&inputs, &mut positions);
            visit(index, &inputs, ev);
        }
        Ok(())
    }
}

fuzz_target!(|data: &[u8]| {
    let mut s = Src::new(data);
    let cfg = config(&mut s);
    let valid = cfg.validate().is_ok();
    let ctl = Ctl::new(cfg);
    assert_eq!(ctl.is_ok(), valid, "new() disagrees with validate()");
    let Ok(mut ctl) = ctl else { return };
    let mut preds = Preds::new();
    predictions(&mut s, &mut preds);
    let mut rng = SplitMix64::new(s.u64());
    let steps = 1 + usize::from(s.u8() % 2);
    for _ in 0..steps {
        let (robot, goal) = (vec2(&mut s), vec2(&mut s));
        let mut twin = ctl.clone();
        let prev = ctl.previous_input();
        let mut twin_rng = rng.clone();
        let streamed = ctl.step(robot, goal, &preds, &mut rng).map(|p| *p);
        let mut backend = Reference {
            problem: None,
            pushed: Vec::new(),
        };
        let batched = twin
            .step_batched(robot, goal, &preds, &mut twin_rng, &mut backend)
            .map(|p| *p);
        match (&streamed, &batched) {
            (Ok(a), Ok(b)) => {
                check_plan(a, &cfg, prev);
                assert!(
                    same_plan(a, b),
                    "step and step_batched differ:\n{a:?}\n{b:?}"
                );
            }
            (Err(e), Err(drcc_core::StepError::Input(f))) => assert_eq!(e, f),
            _ => panic!("step {streamed:?} vs step_batched {batched:?}"),
        }
        if let Err(e) = streamed {
            // Only the robot and goal are checked at step time.
            assert!(
                matches!(
                    e,
                    InputError::NonFinite { .. } | InputError::OutOfRange { .. }
                ),
                "unexpected step error {e:?}"
            );
        }
    }
});
