//! The line figures: the ε sweep, the safety–cost trade-off, the forecast calibration and the
//! forecasts' spread by the proper score.

use plotters::prelude::*;

use super::{PALETTE, PlotResult, draw_line, err, legend, swatch};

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
/// against ε, the mean over runs with bars of ±1 standard deviation over runs (the spread of the
/// runs, as the paper's table gives it, not the standard error of the mean), and the collision
/// radius `r_c` as a dashed line on the minimum-distance panel.
pub fn sweep_svg(title: &str, lines: &[SweepLine], collision_radius: f64) -> PlotResult<String> {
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
            .zip([
                "minimum distance (m), mean ± 1 std over runs",
                "positional cost, mean ± 1 std over runs",
            ])
            .enumerate()
        {
            let get = |l: &SweepLine| {
                if pi == 0 {
                    l.min_distance.clone()
                } else {
                    l.positional_cost.clone()
                }
            };
            let mut vals: Vec<f64> = lines
                .iter()
                .flat_map(|l| get(l).into_iter().flat_map(|p| [p.1 - p.2, p.1 + p.2]))
                .filter(|v| v.is_finite())
                .collect();
            if pi == 0 {
                vals.push(collision_radius);
            }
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
            if pi == 0 {
                let red = RGBColor(200, 0, 0);
                chart
                    .draw_series(DashedLineSeries::new(
                        [(e0 - pad, collision_radius), (e1 + pad, collision_radius)],
                        6,
                        4,
                        red.stroke_width(1),
                    ))
                    .map_err(err)?
                    .label(format!(
                        "collision radius r_c = {} m",
                        collision_radius as f32
                    ))
                    .legend(move |(x, y)| {
                        let [a, b, c] = swatch(true);
                        EmptyElement::at((x, y))
                            + PathElement::new(a, red)
                            + PathElement::new(b, red)
                            + PathElement::new(c, red)
                    });
            }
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
            // Room above 100 % for the points there and their labels.
            let y1 = y1.max(y_hi + 0.12 * (y_hi - y0));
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
                // Labels beside their points, above and below in turn, so that neighbouring
                // points' labels do not print over each other.
                chart
                    .draw_series(l.points.iter().enumerate().map(|(i, p)| {
                        let dy = if i % 2 == 0 { -16 } else { 4 };
                        EmptyElement::at((p.cost, p.success_pct))
                            + Text::new(
                                format!("ε {}", p.epsilon),
                                (6, dy),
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
                .legend(move |(x, y)| {
                    let [a, b, c] = swatch(true);
                    EmptyElement::at((x, y))
                        + PathElement::new(a, grey)
                        + PathElement::new(b, grey)
                        + PathElement::new(c, grey)
                });
        }
        for l in lines {
            draw_line(&mut chart, l)?;
        }
        legend(&mut chart, SeriesLabelPosition::LowerRight)?;
        root.present().map_err(err)?;
    }
    Ok(svg)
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
    // The factor axis is log₂(factor), labelled with the factors themselves (0.50, 0.71, 1.00,
    // 1.41, …): plotters' log axis labels only its decades, none below 1 here.
    let (x0, x1) = ((x0 / 1.1).log2(), (x1 * 1.1).log2());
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
                .build_cartesian_2d(x0..x1, y0..y1)
                .map_err(err)?;
            chart
                .configure_mesh()
                .x_desc("spread factor (log scale)")
                .y_desc("energy score / unscaled")
                .x_labels(((x1 - x0) * 2.0).ceil() as usize + 1)
                .x_label_formatter(&|v| format!("{:.2}", 2f64.powf(*v)))
                .draw()
                .map_err(err)?;
            for seg in [[(0.0, y0), (0.0, y1)], [(x0, 1.0), (x1, 1.0)]] {
                chart
                    .draw_series(DashedLineSeries::new(seg, 4, 4, grey.stroke_width(1)))
                    .map_err(err)?;
            }
            for l in lines {
                let l = CoverageLine {
                    points: l.points.iter().map(|&(f, y)| (f.log2(), y)).collect(),
                    ..l.clone()
                };
                let col = draw_line(&mut chart, &l)?;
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

/// The training curves of a learned policy (`drcc train-crowdnav`): on the left the
/// mini-batch loss against the training step (each imitation epoch, then each reinforcement
/// episode, log scale); on the right the validation success and collision rates against the
/// reinforcement episode.
pub fn training_svg(
    title: &str,
    loss: &[CoverageLine],
    validation: &[CoverageLine],
) -> PlotResult<String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (1100, 460)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let root = root.titled(title, ("sans-serif", 18)).map_err(err)?;
        let (left, right) = root.split_horizontally(560);
        let pts = |ls: &[CoverageLine]| -> Vec<(f64, f64)> {
            ls.iter().flat_map(|l| l.points.iter().copied()).collect()
        };
        let lp: Vec<(f64, f64)> = pts(loss).into_iter().filter(|p| p.1 > 0.0).collect();
        let x1 = lp.iter().map(|p| p.0).fold(1.0f64, f64::max);
        let (lo, hi) = lp.iter().fold((f64::INFINITY, 0.0f64), |(a, b), p| {
            (a.min(p.1), b.max(p.1))
        });
        let (lo, hi) = if lo.is_finite() && hi > lo {
            (lo * 0.8, hi * 1.25)
        } else {
            (1e-4, 1.0)
        };
        let mut chart = ChartBuilder::on(&left)
            .margin(15)
            .x_label_area_size(40)
            .y_label_area_size(65)
            .build_cartesian_2d(0.0..x1, (lo..hi).log_scale())
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("training step (imitation epochs, then reinforcement episodes)")
            .y_desc("mean squared error")
            .draw()
            .map_err(err)?;
        for l in loss {
            let l = CoverageLine {
                points: l.points.iter().copied().filter(|p| p.1 > 0.0).collect(),
                ..l.clone()
            };
            draw_line(&mut chart, &l)?;
        }
        legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        let x1 = pts(validation).iter().map(|p| p.0).fold(1.0f64, f64::max);
        let mut chart = ChartBuilder::on(&right)
            .margin(15)
            .x_label_area_size(40)
            .y_label_area_size(55)
            .build_cartesian_2d(0.0..x1 * 1.05, 0.0..1.0)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("reinforcement episode")
            .y_desc("validation rate (100 episodes)")
            .draw()
            .map_err(err)?;
        for l in validation {
            draw_line(&mut chart, l)?;
        }
        legend(&mut chart, SeriesLabelPosition::MiddleRight)?;
        root.present().map_err(err)?;
    }
    Ok(svg)
}

/// The training curves of the neural forecaster (`drcc fit-forecaster --kind neural`): the
/// energy score (m) of the training mini-batches and of the validation windows against the
/// epoch, with the epochs whose weights were kept marked (one per member of an ensemble).
pub fn loss_curve_svg(
    title: &str,
    lines: &[CoverageLine],
    best: &[(f64, f64)],
) -> PlotResult<String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (760, 460)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let pts: Vec<(f64, f64)> = lines
            .iter()
            .flat_map(|l| l.points.iter().copied())
            .collect();
        let x1 = pts.iter().map(|p| p.0).fold(1.0f64, f64::max);
        let (lo, hi) = pts
            .iter()
            .filter(|p| p.1.is_finite())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
                (a.min(p.1), b.max(p.1))
            });
        let (lo, hi) = if lo.is_finite() && hi > lo {
            (lo - 0.05 * (hi - lo), hi + 0.05 * (hi - lo))
        } else {
            (0.0, 1.0)
        };
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 16))
            .margin(15)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(0.5..x1 + 0.5, lo..hi)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("epoch")
            .y_desc("energy score (m), lower is better")
            .draw()
            .map_err(err)?;
        for l in lines {
            draw_line(&mut chart, l)?;
        }
        if !best.is_empty() {
            chart
                .draw_series(
                    best.iter()
                        .map(|&b| Circle::new(b, 6, BLACK.stroke_width(2))),
                )
                .map_err(err)?
                .label("kept (best validation score)")
                .legend(|(x, y)| Circle::new((x + 10, y), 5, BLACK.stroke_width(2)));
        }
        legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        root.present().map_err(err)?;
    }
    Ok(svg)
}
