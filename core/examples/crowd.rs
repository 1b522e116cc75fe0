//! Runs the paper-configuration controller on a small built-in crowd and prints its plan.
//!
//! `cargo run --release -p drcc-core --example crowd`
use drcc_core::{ControllerConfig, Moments, PaperController, PaperPredictions, Sym2, Vec2};
use rand_core::SeedableRng;

fn main() {
    let mut controller = PaperController::new(ControllerConfig::default()).expect("valid config");
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(42);
    // Pedestrians walking at constant velocity, uncertainty growing linearly in time.
    let crowd = [
        (Vec2::new(0.0, 0.05), Vec2::new(0.0, 0.0)),
        (Vec2::new(2.0, 2.0), Vec2::new(0.0, -0.8)),
        (Vec2::new(-1.0, -2.5), Vec2::new(0.3, 1.0)),
    ];
    let mut robot = Vec2::new(-4.0, 0.0);
    let goal = Vec2::new(4.0, 0.0);
    for step in 0..60 {
        let t0 = step as f32 * 0.1;
        let mut preds = PaperPredictions::new();
        for (i, (p, v)) in crowd.iter().enumerate() {
            let mut steps = [Moments::default(); 40];
            for (k, m) in steps.iter_mut().enumerate() {
                let t = t0 + (k + 1) as f32 * 0.1;
                let tau = (k + 1) as f32 * 0.1;
                *m = Moments {
                    mean: *p + *v * t,
                    cov: Sym2::isotropic(0.02 * tau),
                };
            }
            preds.push(i as u32, &steps).expect("valid forecast");
        }
        let plan = controller
            .step(robot, goal, &preds, &mut rng)
            .expect("valid input");
        if step % 10 == 0 {
            println!(
                "t={t0:4.1}s robot=({:6.2},{:6.2}) u=({:5.2},{:5.2}) {:?} cost={:.2} max_risk={:.3} feasible={}",
                robot.x,
                robot.y,
                plan.control.x,
                plan.control.y,
                plan.status,
                plan.cost,
                plan.max_risk,
                plan.feasible_candidates
            );
        }
        robot += plan.control * 0.1;
    }
    println!("final robot=({:.2},{:.2})", robot.x, robot.y);
}
