//! Runs many paper-configuration control steps with 16 pedestrians, for profilers and for a
//! quick side-by-side timing of the risk models:
//! `cargo run --release -p drcc-core --example profile_step -- paper|tight|exact`
use drcc_core::{
    ControllerConfig, Moments, PaperController, PaperPredictions, RiskModel, Sym2, Vec2,
};
use rand_core::SeedableRng;

fn main() {
    let mut preds = PaperPredictions::new();
    for i in 0..16usize {
        let (col, row) = ((i % 8) as f32, (i / 8) as f32);
        let start = Vec2::new(-3.5 + col, if i % 2 == 0 { -2.5 - row } else { 2.5 + row });
        let vel = Vec2::new(0.1, if i % 2 == 0 { 1.0 } else { -1.0 });
        let mut steps = [Moments::default(); 40];
        for (k, m) in steps.iter_mut().enumerate() {
            let t = (k + 1) as f32 * 0.1;
            *m = Moments {
                mean: start + vel * t,
                cov: Sym2::new(0.05 * t, 0.01 * t, 0.05 * t),
            };
        }
        preds.push(i as u32, &steps).expect("valid crowd");
    }
    let model = match std::env::args().nth(1).as_deref() {
        Some("exact") => RiskModel::Exact,
        Some("tight") => RiskModel::Tight,
        _ => RiskModel::Paper,
    };
    let mut config = ControllerConfig::default();
    config.risk.model = model;
    let mut ctl = PaperController::new(config).expect("valid config");
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(1);
    let n = 300;
    let t = std::time::Instant::now();
    let mut acc = 0.0f32;
    for _ in 0..n {
        ctl.reset();
        let plan = ctl.step(Vec2::new(-5.0, 0.0), Vec2::new(5.0, 0.0), &preds, &mut rng);
        acc += plan.expect("valid input").control.x;
    }
    let ms = t.elapsed().as_secs_f64() * 1e3 / n as f64;
    println!("{model:?}: {ms:.3} ms/step (checksum {acc})");
}
