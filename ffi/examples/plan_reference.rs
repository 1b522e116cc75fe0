//! The reference for `plan.c`: the same scenario through drcc-core's Rust API directly (not the
//! C API), printing the same lines. scripts/check-ffi.sh compares the C example's output, on the
//! host and on the Cortex-M4F, with this one's (and with the Rust firmware's, firmware/scenario).
//!
//! `cargo run -p drcc-ffi --example plan_reference`

use drcc_core::rng::Xoshiro128PlusPlus;
use drcc_core::{Controller, ControllerConfig, Moments, Predictions, Status, Sym2, Vec2};
use rand_core::SeedableRng;

const CROWD: [(Vec2, Vec2); 3] = [
    (Vec2::new(0.0, 0.05), Vec2::new(0.0, 0.0)),
    (Vec2::new(2.0, 2.0), Vec2::new(0.0, -0.8)),
    (Vec2::new(-1.0, -2.5), Vec2::new(0.3, 1.0)),
];

fn fnv1a(mut h: u64, word: u32) -> u64 {
    for b in word.to_le_bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01B3);
    }
    h
}

fn run<const K: usize, const N: usize, const E: usize, const P: usize>(name: &str) {
    let mut controller =
        Controller::<K, N, E, P>::new(ControllerConfig::default()).expect("config");
    let mut preds = Predictions::<P, K>::new();
    for (i, (p, v)) in CROWD.iter().enumerate() {
        let mut steps = [Moments::default(); K];
        for (k, m) in steps.iter_mut().enumerate() {
            let tau = (k + 1) as f32 * 0.1;
            *m = Moments {
                mean: *p + *v * tau,
                cov: Sym2::isotropic(0.02 * tau),
            };
        }
        preds.push(i as u32, &steps).expect("moments");
    }
    let mut rng = Xoshiro128PlusPlus::seed_from_u64(42);
    controller.reset();
    let plan = controller
        .step(Vec2::new(-4.0, 0.0), Vec2::new(4.0, 0.0), &preds, &mut rng)
        .expect("step");
    let mut h = 0xCBF2_9CE4_8422_2325u64;
    for (u, p) in plan.inputs.iter().zip(plan.positions.iter()) {
        for x in [u.x, u.y, p.x, p.y] {
            h = fnv1a(h, x.to_bits());
        }
    }
    println!("config = {name}");
    println!("status = {:?}", plan.status);
    println!(
        "control_bits = {:#010x} {:#010x}",
        plan.control.x.to_bits(),
        plan.control.y.to_bits()
    );
    println!(
        "scalar_bits = {:#010x} {:#010x} {:#010x}",
        plan.cost.to_bits(),
        plan.max_risk.to_bits(),
        plan.risk_score.to_bits()
    );
    println!("plan_hash = {h:#018x}");
    assert_eq!(plan.status, Status::Feasible);
}

fn main() {
    run::<40, 400, 40, 16>("paper");
    run::<20, 100, 10, 8>("small");
}
