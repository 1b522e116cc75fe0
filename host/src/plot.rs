//! SVG figures (plotters, SVG backend only): the demo run, the ε sweep, the safety–cost
//! trade-off, the forecast calibration and the forecasts' spread by the proper score.

use drcc_core::{Moments, Sym2};
use plotters::prelude::*;

use crate::sim::Trace;

/// Points of the 1-σ ellipse `{μ + x : xᵀ Σ⁻¹ x = 1}` (`n` points, closed).
pub fn covariance_ellipse(mean: [f64; 2], cov: Sym2, n: usize) -> Vec<(f64, f64)> {
    let (xx, xy, yy) = (f64::from(cov.xx), f64::from(cov.xy), f64::from(cov.yy));
    let h = 0.5 * (xx - yy);
    let r = (h * h + xy * xy).sqrt();
    let l1 = (0.5 * (xx + yy) + r).max(0.0);
    let l2 = (0.5 * (xx + yy) - r).max(0.0);
    let th = 0.5 * (2.0 * xy).atan2(xx - yy);
    let (c, s) = (th.cos(), th.sin());
    (0..=n)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / n as f64;
            let (u, v) = (l1.sqrt() * a.cos(), l2.sqrt() * a.sin());
            (mean[0] + c * u - s * v, mean[1] + s * u + c * v)
        })
        .collect()
}

fn circle(c: [f64; 2], r: f64, n: usize) -> Vec<(f64, f64)> {
    (0..=n)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / n as f64;
            (c[0] + r * a.cos(), c[1] + r * a.sin())
        })
        .collect()
}

/// What the demo figure shows.
#[derive(Clone, Debug)]
pub struct DemoFigure<'a> {
    /// Title.
    pub title: String,
    /// The recorded run.
    pub trace: &'a Trace,
    /// Pedestrian tracks over the run, sampled (id, points).
    pub tracks: &'a [(u32, Vec<[f64; 2]>)],
    /// Start and goal.
    pub start: [f64; 2],
    /// Goal.
    pub goal: [f64; 2],
    /// Collision radius (m).
    pub collision_radius: f64,
    /// Snapshot indices (control steps) at which forecasts and ellipses are drawn.
    pub moments_at: Vec<usize>,
    /// Forecasts are drawn only for pedestrians within this distance (m) of the robot.
    pub forecast_radius: f64,
}

/// A figure plotters could not draw (the message is plotters' error, debug-formatted).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("plot: {0}")]
pub struct PlotError(pub String);

type PlotResult<T> = Result<T, PlotError>;

/// Line colours of the sweep, trade-off, calibration and spread figures, in order.
const PALETTE: [RGBColor; 5] = [
    BLUE,
    RED,
    RGBColor(0, 140, 0),
    RGBColor(150, 0, 180),
    RGBColor(230, 120, 0),
];

fn err<E: std::fmt::Debug>(e: E) -> PlotError {
    PlotError(format!("{e:?}"))
}

/// The legend box every line figure uses, at `pos`.
fn legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    pos: SeriesLabelPosition,
) -> PlotResult<()> {
    chart
        .configure_series_labels()
        .position(pos)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(err)
}

/// Renders the demo figure to an SVG string.
///
/// Shows the robot path (blue), the pedestrians' recorded tracks (grey), and, at a few
/// moments (one colour each), the robot with its collision disk, the plan, each pedestrian's
/// forecast mean with its 1-σ covariance ellipses at every second forecast step, and the
/// boundary of the nearest pedestrian's collision-free ellipsoid at plan step 10 (1 s ahead;
/// with `R_min = 100 m` it is locally the line at clearance `d` from the mean).
pub fn demo_svg(fig: &DemoFigure<'_>) -> PlotResult<String> {
    let robot = &fig.trace.robot;
    let mut xs: Vec<f64> = robot.iter().map(|p| p[0]).collect();
    let mut ys: Vec<f64> = robot.iter().map(|p| p[1]).collect();
    xs.extend([fig.start[0], fig.goal[0]]);
    ys.extend([fig.start[1], fig.goal[1]]);
    let (mut x0, mut x1) = xs
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    let (mut y0, mut y1) = ys
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &y| {
            (a.min(y), b.max(y))
        });
    x0 -= 3.0;
    x1 += 3.0;
    y0 -= 3.0;
    y1 += 3.0;
    // Square aspect.
    let (w, h) = (x1 - x0, y1 - y0);
    if w > h {
        y0 -= (w - h) / 2.0;
        y1 += (w - h) / 2.0;
    } else {
        x0 -= (h - w) / 2.0;
        x1 += (h - w) / 2.0;
    }
    let inside = |p: &(f64, f64)| p.0 >= x0 && p.0 <= x1 && p.1 >= y0 && p.1 <= y1;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (900, 900)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(&fig.title, ("sans-serif", 20))
            .margin(15)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("x (m)")
            .y_desc("y (m)")
            .light_line_style(WHITE)
            .draw()
            .map_err(err)?;
        let grey = RGBColor(170, 170, 170);
        let mut first = true;
        for (_, pts) in fig.tracks {
            let line: Vec<(f64, f64)> = pts.iter().map(|p| (p[0], p[1])).filter(inside).collect();
            if line.len() < 2 {
                continue;
            }
            let s = chart
                .draw_series(LineSeries::new(line, grey.stroke_width(1)))
                .map_err(err)?;
            if first {
                s.label("pedestrian tracks (0–10 s)")
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], grey));
                first = false;
            }
        }
        chart
            .draw_series(LineSeries::new(
                robot.iter().map(|p| (p[0], p[1])),
                BLUE.stroke_width(2),
            ))
            .map_err(err)?
            .label("robot path")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE.stroke_width(2)));
        chart
            .draw_series(std::iter::once(Circle::new(
                (fig.start[0], fig.start[1]),
                6,
                GREEN.filled(),
            )))
            .map_err(err)?
            .label("start")
            .legend(|(x, y)| Circle::new((x + 10, y), 5, GREEN.filled()));
        chart
            .draw_series(std::iter::once(Cross::new(
                (fig.goal[0], fig.goal[1]),
                7,
                RED.stroke_width(3),
            )))
            .map_err(err)?
            .label("goal")
            .legend(|(x, y)| Cross::new((x + 10, y), 5, RED.stroke_width(2)));
        let palette = [
            RGBColor(230, 120, 0),
            RGBColor(150, 0, 180),
            RGBColor(0, 150, 130),
            RGBColor(200, 0, 60),
        ];
        for (ci, &k) in fig.moments_at.iter().enumerate() {
            let Some(snap) = fig.trace.snapshots.get(k) else {
                continue;
            };
            let col = palette[ci % palette.len()];
            let r = snap.robot;
            chart
                .draw_series(std::iter::once(Polygon::new(
                    circle(r, fig.collision_radius, 40),
                    col.mix(0.25).filled(),
                )))
                .map_err(err)?
                .label(format!(
                    "t = {:.1} s: robot (r_c disk), plan, forecasts ±1σ",
                    snap.time
                ))
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 20, y + 5)], col.mix(0.5).filled())
                });
            chart
                .draw_series(LineSeries::new(
                    snap.plan.iter().map(|p| (p[0], p[1])),
                    col.stroke_width(1),
                ))
                .map_err(err)?;
            let mut nearest: Option<(f64, &crate::sim::PedSnapshot)> = None;
            for ped in &snap.pedestrians {
                let d =
                    ((ped.position[0] - r[0]).powi(2) + (ped.position[1] - r[1]).powi(2)).sqrt();
                if nearest.is_none_or(|(nd, _)| d < nd) {
                    nearest = Some((d, ped));
                }
                if d > fig.forecast_radius {
                    continue;
                }
                let pos = (ped.position[0], ped.position[1]);
                chart
                    .draw_series(std::iter::once(Circle::new(pos, 4, col.filled())))
                    .map_err(err)?;
                let mut mean_line = vec![(f64::from(ped.origin.x), f64::from(ped.origin.y))];
                mean_line.extend(
                    ped.moments
                        .iter()
                        .map(|m| (f64::from(m.mean.x), f64::from(m.mean.y))),
                );
                chart
                    .draw_series(LineSeries::new(mean_line, col.mix(0.8).stroke_width(1)))
                    .map_err(err)?;
                for m in ped.moments.iter().skip(1).step_by(2) {
                    let e =
                        covariance_ellipse([f64::from(m.mean.x), f64::from(m.mean.y)], m.cov, 48);
                    chart
                        .draw_series(LineSeries::new(e, col.mix(0.6).stroke_width(1)))
                        .map_err(err)?;
                }
            }
            // Collision-free ellipsoid boundary for the nearest pedestrian at plan step 10.
            if let (Some((_, ped)), Some(p10)) = (nearest, snap.plan.get(9)) {
                let age = snap.time - ped.forecast_time;
                let (m, _) = drcc_core::moments::interpolate(
                    ped.origin,
                    &ped.moments,
                    0.4,
                    (age + 1.0) as f32,
                );
                draw_free_ellipsoid(&mut chart, &m, *p10, fig.collision_radius, col)?;
            }
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 13))
            .draw()
            .map_err(err)?;
        root.present().map_err(err)?;
    }
    Ok(svg)
}

fn draw_free_ellipsoid<DB: DrawingBackend>(
    chart: &mut ChartContext<
        '_,
        DB,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    m: &Moments,
    p: [f64; 2],
    r_c: f64,
    col: RGBColor,
) -> PlotResult<()> {
    let mu = [f64::from(m.mean.x), f64::from(m.mean.y)];
    let r = [p[0] - mu[0], p[1] - mu[1]];
    let rho = (r[0] * r[0] + r[1] * r[1]).sqrt();
    let d = rho - r_c;
    if d <= 0.0 || rho <= 0.0 {
        return Ok(());
    }
    let n = [r[0] / rho, r[1] / rho];
    let t = [-n[1], n[0]];
    let big = f64::from(drcc_core::risk::R_MIN).max(d);
    // The ellipse {μ + a n + b t : a²/d² + b²/R² ≤ 1}, drawn for |b| ≤ 1.5 m.
    let pts: Vec<(f64, f64)> = (-30..=30)
        .map(|i| {
            let b = 1.5 * f64::from(i) / 30.0;
            let a = d * (1.0 - (b / big).powi(2)).max(0.0).sqrt();
            (mu[0] + a * n[0] + b * t[0], mu[1] + a * n[1] + b * t[1])
        })
        .collect();
    chart
        .draw_series(LineSeries::new(pts, col.stroke_width(3)))
        .map_err(err)?;
    chart
        .draw_series(std::iter::once(PathElement::new(
            vec![(mu[0], mu[1]), (p[0], p[1])],
            col.mix(0.4).stroke_width(1),
        )))
        .map_err(err)?;
    Ok(())
}

/// One line of the sweep figure: `(ε, mean, std)` per point.
#[derive(Clone, Debug)]
pub struct SweepLine {
    /// Legend label (scene / method).
    pub label: String,
    /// Minimum distance points.
    pub min_distance: Vec<(f64, f64, f64)>,
    /// Positional cost points.
    pub positional_cost: Vec<(f64, f64, f64)>,
}

/// The ε-sensitivity figure (like the paper's Fig. 4): minimum distance and positional cost
/// against ε, mean with ±1 std error bars.
pub fn sweep_svg(title: &str, lines: &[SweepLine]) -> PlotResult<String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (1100, 460)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let root = root.titled(title, ("sans-serif", 20)).map_err(err)?;
        let panels = root.split_evenly((1, 2));
        let eps: Vec<f64> = lines
            .iter()
            .flat_map(|l| l.min_distance.iter().map(|p| p.0))
            .collect();
        let (e0, e1) = eps
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                (a.min(x), b.max(x))
            });
        let pad = ((e1 - e0) * 0.08).max(0.005);
        for (pi, (panel, name)) in panels
            .iter()
            .zip(["Minimum distance (m)", "Positional cost"])
            .enumerate()
        {
            let get = |l: &SweepLine| {
                if pi == 0 {
                    l.min_distance.clone()
                } else {
                    l.positional_cost.clone()
                }
            };
            let vals: Vec<f64> = lines
                .iter()
                .flat_map(|l| get(l).into_iter().flat_map(|p| [p.1 - p.2, p.1 + p.2]))
                .filter(|v| v.is_finite())
                .collect();
            let (v0, v1) = vals
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                    (a.min(x), b.max(x))
                });
            let (v0, v1) = if v0.is_finite() {
                (v0 - 0.05 * (v1 - v0 + 1e-9), v1 + 0.05 * (v1 - v0 + 1e-9))
            } else {
                (0.0, 1.0)
            };
            let mut chart = ChartBuilder::on(panel)
                .margin(15)
                .x_label_area_size(40)
                .y_label_area_size(60)
                .build_cartesian_2d((e0 - pad)..(e1 + pad), v0..v1)
                .map_err(err)?;
            chart
                .configure_mesh()
                .x_desc("ε")
                .y_desc(name)
                .draw()
                .map_err(err)?;
            for (li, l) in lines.iter().enumerate() {
                let col = PALETTE[li % PALETTE.len()];
                let pts = get(l);
                chart
                    .draw_series(LineSeries::new(
                        pts.iter().map(|p| (p.0, p.1)),
                        col.stroke_width(2),
                    ))
                    .map_err(err)?
                    .label(l.label.clone())
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(2))
                    });
                chart
                    .draw_series(pts.iter().map(|p| {
                        ErrorBar::new_vertical(p.0, p.1 - p.2, p.1, p.1 + p.2, col.filled(), 8)
                    }))
                    .map_err(err)?;
                chart
                    .draw_series(pts.iter().map(|p| Circle::new((p.0, p.1), 4, col.filled())))
                    .map_err(err)?;
            }
            legend(&mut chart, SeriesLabelPosition::MiddleRight)?;
        }
        root.present().map_err(err)?;
    }
    Ok(svg)
}

/// One point of the trade-off figure: a method on a scene at one ε.
#[derive(Clone, Debug, PartialEq)]
pub struct FrontierPoint {
    /// ε.
    pub epsilon: f64,
    /// Mean positional cost over the runs.
    pub cost: f64,
    /// Its standard error `std/√n`.
    pub cost_se: f64,
    /// Success rate (%).
    pub success_pct: f64,
    /// Its binomial standard error `100·√(p(1−p)/n)` (%).
    pub success_se: f64,
}

/// One line of the trade-off figure: one method on one scene, points in increasing ε.
#[derive(Clone, Debug, PartialEq)]
pub struct FrontierLine {
    /// Legend label (the method).
    pub label: String,
    /// Scene (one panel per scene).
    pub scene: String,
    /// The points, in increasing ε.
    pub points: Vec<FrontierPoint>,
}

/// The safety–efficiency trade-off: success rate against mean positional cost, one point per
/// ε (labelled), ±1 standard error both ways, one line per method and one panel per scene. A
/// line above and left of another is better at every level of caution, whatever ε each needs
/// to get there.
pub fn frontier_svg(title: &str, lines: &[FrontierLine]) -> PlotResult<String> {
    let mut scenes: Vec<&str> = Vec::new();
    for l in lines {
        if !scenes.contains(&l.scene.as_str()) {
            scenes.push(&l.scene);
        }
    }
    let mut svg = String::new();
    {
        let width = 120 + 560 * scenes.len().max(1) as u32;
        let root = SVGBackend::with_string(&mut svg, (width, 500)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let root = root.titled(title, ("sans-serif", 18)).map_err(err)?;
        let panels = root.split_evenly((1, scenes.len().max(1)));
        // One colour per method, the same in every panel.
        let mut methods: Vec<&str> = Vec::new();
        for l in lines {
            if !methods.contains(&l.label.as_str()) {
                methods.push(&l.label);
            }
        }
        for (panel, scene) in panels.iter().zip(&scenes) {
            let mine: Vec<(usize, &FrontierLine)> = lines
                .iter()
                .filter(|l| l.scene == *scene)
                .map(|l| (methods.iter().position(|m| *m == l.label).unwrap_or(0), l))
                .collect();
            let pts = || mine.iter().flat_map(|(_, l)| l.points.iter());
            let span = |lo: f64, hi: f64| {
                let pad = 0.08 * (hi - lo).max(1e-9);
                (lo - pad, hi + pad)
            };
            let (x0, x1) = span(
                pts()
                    .map(|p| p.cost - p.cost_se)
                    .fold(f64::INFINITY, f64::min),
                pts()
                    .map(|p| p.cost + p.cost_se)
                    .fold(f64::NEG_INFINITY, f64::max),
            );
            // At least two percentage points tall, so that a scene where every run succeeds
            // still has a readable axis.
            let y_hi = pts()
                .map(|p| p.success_pct + p.success_se)
                .fold(100.0, f64::max);
            let y_lo = pts()
                .map(|p| p.success_pct - p.success_se)
                .fold(f64::INFINITY, f64::min)
                .min(y_hi - 2.0);
            let (y0, y1) = span(y_lo, y_hi);
            let mut chart = ChartBuilder::on(panel)
                .caption(*scene, ("sans-serif", 16))
                .margin(15)
                .x_label_area_size(40)
                .y_label_area_size(55)
                .build_cartesian_2d(x0..x1, y0..y1)
                .map_err(err)?;
            chart
                .configure_mesh()
                .x_desc("positional cost (mean over runs)")
                .y_desc("success (% of runs without collision)")
                .draw()
                .map_err(err)?;
            for (li, l) in mine {
                let col = PALETTE[li % PALETTE.len()];
                let xy: Vec<(f64, f64)> =
                    l.points.iter().map(|p| (p.cost, p.success_pct)).collect();
                chart
                    .draw_series(LineSeries::new(xy.iter().copied(), col.stroke_width(2)))
                    .map_err(err)?
                    .label(l.label.clone())
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(2))
                    });
                chart
                    .draw_series(l.points.iter().map(|p| {
                        ErrorBar::new_vertical(
                            p.cost,
                            p.success_pct - p.success_se,
                            p.success_pct,
                            p.success_pct + p.success_se,
                            col.stroke_width(1),
                            6,
                        )
                    }))
                    .map_err(err)?;
                chart
                    .draw_series(l.points.iter().map(|p| {
                        ErrorBar::new_horizontal(
                            p.success_pct,
                            p.cost - p.cost_se,
                            p.cost,
                            p.cost + p.cost_se,
                            col.stroke_width(1),
                            6,
                        )
                    }))
                    .map_err(err)?;
                chart
                    .draw_series(xy.iter().map(|&p| Circle::new(p, 4, col.filled())))
                    .map_err(err)?;
                chart
                    .draw_series(l.points.iter().map(|p| {
                        Text::new(
                            format!("ε {}", p.epsilon),
                            (p.cost, p.success_pct),
                            ("sans-serif", 12).into_font().color(&col),
                        )
                    }))
                    .map_err(err)?;
            }
            legend(&mut chart, SeriesLabelPosition::LowerRight)?;
        }
        root.present().map_err(err)?;
    }
    Ok(svg)
}

/// One line of the calibration figure (coverage per forecast step) or of the spread figure
/// ([`spread_score_svg`]: relative energy score per spread factor).
#[derive(Clone, Debug)]
pub struct CoverageLine {
    /// Legend label.
    pub label: String,
    /// `(horizon in s, fraction of truths inside the ellipse)`, or `(spread factor, energy
    /// score / energy score at the factor 1)`.
    pub points: Vec<(f64, f64)>,
    /// Dashed (the 2-σ lines) or solid.
    pub dashed: bool,
    /// Palette index.
    pub colour: usize,
}

/// The forecast calibration figure: how often the truth falls inside the predicted 1-σ and
/// 2-σ ellipses, per horizon, against what a right Gaussian forecast of `samples` samples
/// covers ([`crate::scoring::gaussian_coverage`]).
pub fn calibration_svg(title: &str, samples: usize, lines: &[CoverageLine]) -> PlotResult<String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (820, 520)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let root = root.titled(title, ("sans-serif", 18)).map_err(err)?;
        let t1 = lines
            .iter()
            .flat_map(|l| l.points.iter().map(|p| p.0))
            .fold(0.4f64, f64::max);
        let mut chart = ChartBuilder::on(&root)
            .margin(15)
            .x_label_area_size(40)
            .y_label_area_size(55)
            .build_cartesian_2d(0.0..(t1 + 0.2), 0.0..1.0)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("forecast horizon (s)")
            .y_desc("truth inside the predicted ellipse")
            .draw()
            .map_err(err)?;
        let grey = RGBColor(120, 120, 120);
        let m = samples as f64;
        let reference = [1.0, 2.0].map(|c| {
            let level = crate::scoring::gaussian_coverage(c, m);
            (
                level,
                format!("right Gaussian, {samples} samples, {c}-σ ({level:.3})"),
            )
        });
        for (level, name) in reference.into_iter().filter(|r| r.0.is_finite()) {
            chart
                .draw_series(DashedLineSeries::new(
                    [(0.0, level), (t1 + 0.2, level)],
                    4,
                    4,
                    grey.stroke_width(1),
                ))
                .map_err(err)?
                .label(name)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], grey));
        }
        for l in lines {
            draw_line(&mut chart, l)?;
        }
        legend(&mut chart, SeriesLabelPosition::LowerRight)?;
        root.present().map_err(err)?;
    }
    Ok(svg)
}

/// Draws one [`CoverageLine`] (dashed or solid, a dot at every point, a legend entry) and
/// returns its colour.
fn draw_line<'a, DB, X, Y>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<X, Y>>,
    l: &CoverageLine,
) -> PlotResult<RGBColor>
where
    DB: DrawingBackend + 'a,
    X: Ranged<ValueType = f64>,
    Y: Ranged<ValueType = f64>,
{
    let col = PALETTE[l.colour % PALETTE.len()];
    let style = col.stroke_width(2);
    let series = if l.dashed {
        chart.draw_series(DashedLineSeries::new(l.points.iter().copied(), 6, 3, style))
    } else {
        chart.draw_series(LineSeries::new(l.points.iter().copied(), style))
    };
    series
        .map_err(err)?
        .label(l.label.clone())
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
    chart
        .draw_series(l.points.iter().map(|p| Circle::new(*p, 3, col.filled())))
        .map_err(err)?;
    Ok(col)
}

/// The forecasts' spread by the proper score: for each panel (a forecaster) and line (a scene),
/// the mean energy score with the spread scaled by each factor, relative to the unscaled
/// forecast's (`crate::forecast_eval::energy_scores_by_spread`), on a log factor axis. A line's
/// lowest point is the spread the score asks for; left of 1 the forecast is too wide, right of 1
/// too narrow. The panels share the vertical axis.
pub fn spread_score_svg(title: &str, panels: &[(String, Vec<CoverageLine>)]) -> PlotResult<String> {
    let pts = || {
        panels
            .iter()
            .flat_map(|p| p.1.iter().flat_map(|l| l.points.iter().copied()))
            .filter(|p| p.0 > 0.0 && p.0.is_finite() && p.1.is_finite())
    };
    let (x0, x1, y0, y1) = pts().fold((1.0f64, 1.0f64, 1.0f64, 1.0f64), |(a, b, c, d), (x, y)| {
        (a.min(x), b.max(x), c.min(y), d.max(y))
    });
    let (x0, x1) = (x0 / 1.1, x1 * 1.1);
    let pad = 0.05 * (y1 - y0).max(1e-3);
    let (y0, y1) = (y0 - pad, y1 + pad);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (1100, 480)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let root = root.titled(title, ("sans-serif", 18)).map_err(err)?;
        let areas = root.split_evenly((1, panels.len().max(1)));
        let grey = RGBColor(120, 120, 120);
        for (area, (name, lines)) in areas.iter().zip(panels) {
            let mut chart = ChartBuilder::on(area)
                .caption(name, ("sans-serif", 16))
                .margin(15)
                .x_label_area_size(40)
                .y_label_area_size(60)
                .build_cartesian_2d((x0..x1).log_scale(), y0..y1)
                .map_err(err)?;
            chart
                .configure_mesh()
                .x_desc("spread factor (log scale)")
                .y_desc("energy score / unscaled")
                .draw()
                .map_err(err)?;
            for seg in [[(1.0, y0), (1.0, y1)], [(x0, 1.0), (x1, 1.0)]] {
                chart
                    .draw_series(DashedLineSeries::new(seg, 4, 4, grey.stroke_width(1)))
                    .map_err(err)?;
            }
            for l in lines {
                let col = draw_line(&mut chart, l)?;
                let best = l
                    .points
                    .iter()
                    .copied()
                    .filter(|p| p.1.is_finite())
                    .min_by(|a, b| a.1.total_cmp(&b.1));
                if let Some(b) = best {
                    chart
                        .draw_series(std::iter::once(Circle::new(b, 7, col.stroke_width(2))))
                        .map_err(err)?;
                }
            }
            legend(&mut chart, SeriesLabelPosition::UpperMiddle)?;
        }
        root.present().map_err(err)?;
    }
    Ok(svg)
}
