//! The demo figure: a run's path among the recorded pedestrians, and at chosen moments the
//! robot's collision disk, its plan, the forecasts with their 1-σ ellipses and the nearest
//! pedestrian's collision-free boundary; collisions marked. Beneath the map, in the same SVG,
//! the robot's velocity profile: speed `|u_k|` and acceleration `|u_k − u_{k−1}|/Δt` against
//! time ([`crate::motion`]).

use drcc_core::{Moments, Sym2};
use plotters::prelude::*;

use crate::motion;
use crate::sim::{CollisionEvent, Trace};

use super::{PlotResult, err};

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
    /// The run's collisions: the robot is marked where it came within `r_c` of a pedestrian.
    pub collisions: &'a [CollisionEvent],
}

/// The control step of a trace (s): the time between its first two snapshots (0.1 s when it
/// has fewer).
fn control_dt(trace: &Trace) -> f64 {
    match trace.snapshots.as_slice() {
        [a, b, ..] => b.time - a.time,
        _ => 0.1,
    }
}

/// Width and height (px) of the map; the velocity profile's two panels take
/// [`PROFILE_HEIGHT`] beneath it.
pub const MAP_SIZE: u32 = 900;
/// Height (px) of the velocity profile beneath the map (speed above, acceleration below).
pub const PROFILE_HEIGHT: u32 = 440;

/// The colours of the moments (`moments_at`), in order, on the map and the velocity profile.
const MOMENT_COLOURS: [RGBColor; 4] = [
    RGBColor(230, 120, 0),
    RGBColor(150, 0, 180),
    RGBColor(0, 150, 130),
    RGBColor(200, 0, 60),
];

/// Renders the demo figure to an SVG string: the map ([`MAP_SIZE`] square) and beneath it the
/// velocity profile ([`PROFILE_HEIGHT`] high).
///
/// Shows the robot path (blue), the pedestrians' recorded tracks (grey), and, at a few
/// moments (one colour each), the robot with its collision disk, the plan, each pedestrian's
/// forecast mean with its 1-σ covariance ellipses at every second forecast step, and the
/// boundary of the nearest pedestrian's collision-free ellipsoid at plan step 10 (1 s ahead;
/// with `R_min = 100 m` it is locally the line at clearance `d` from the mean; the thick line).
/// Every collision (a check with a pedestrian within `r_c`) is a red ring on the path, and the
/// legend says which lines are which.
///
/// The velocity profile has two panels against time `t` (s): the speed `|u_k|` (m/s) applied
/// over each control step `[t_k, t_k + Δt)`, drawn as steps, and the acceleration
/// `a_k = |u_k − u_{k−1}|/Δt` (m/s², from rest at `k = 0`; [`motion::accelerations`]) at `t_k`,
/// dots joined by a thin line. In both, a dotted vertical line in each moment's colour marks the
/// moments the map shows, and a red ring on the speed marks each collision check.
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
        let root = SVGBackend::with_string(&mut svg, (MAP_SIZE, MAP_SIZE + PROFILE_HEIGHT))
            .into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let (map, profile) = root.split_vertically(MAP_SIZE);
        let mut chart = ChartBuilder::on(&map)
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
                let end = (fig.trace.robot.len().max(1) - 1) as f64 * control_dt(fig.trace);
                s.label(format!("pedestrian tracks (0–{end:.0} s)"))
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
        if !fig.collisions.is_empty() {
            // The path holds the robot at every check, Δt apart.
            let dt = match fig.trace.snapshots.as_slice() {
                [a, b, ..] => b.time - a.time,
                _ => 0.1,
            };
            let at: Vec<(f64, f64)> = fig
                .collisions
                .iter()
                .filter_map(|e| robot.get((e.time / dt).round() as usize))
                .map(|p| (p[0], p[1]))
                .collect();
            let mut ids: Vec<u32> = fig.collisions.iter().map(|e| e.id).collect();
            ids.sort_unstable();
            ids.dedup();
            let ids: Vec<String> = ids.iter().map(u32::to_string).collect();
            chart
                .draw_series(
                    at.into_iter()
                        .map(|p| Circle::new(p, 9, RED.stroke_width(2))),
                )
                .map_err(err)?
                .label(format!(
                    "collision: within r_c of pedestrian {} ({} check{})",
                    ids.join(", "),
                    fig.collisions.len(),
                    if fig.collisions.len() == 1 { "" } else { "s" }
                ))
                .legend(|(x, y)| Circle::new((x + 10, y), 6, RED.stroke_width(2)));
        }
        let dark = RGBColor(60, 60, 60);
        chart
            .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
            .map_err(err)?
            .label("thin: the plan, and each forecast's mean path with its 1-σ ellipses")
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], dark.stroke_width(1))
            });
        chart
            .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
            .map_err(err)?
            .label("thick: nearest pedestrian's collision-free boundary 1 s ahead")
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], dark.stroke_width(3))
            });
        chart
            .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
            .map_err(err)?
            .label("faint: from that pedestrian's forecast mean to the plan, 1 s ahead")
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], dark.mix(0.4).stroke_width(1))
            });
        chart
            .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
            .map_err(err)?
            .label(format!(
                "dot: a pedestrian within {} m of the robot then (its forecast drawn)",
                fig.forecast_radius
            ))
            .legend(move |(x, y)| Circle::new((x + 10, y), 4, dark.filled()));
        let palette = MOMENT_COLOURS;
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
        velocity_profile(&profile, fig)?;
        root.present().map_err(err)?;
    }
    Ok(svg)
}

/// The velocity profile beneath the map (see [`demo_svg`]): speed above, acceleration below.
fn velocity_profile<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    fig: &DemoFigure<'_>,
) -> PlotResult<()> {
    let snaps = &fig.trace.snapshots;
    // The control step: the time between two snapshots (the path's check spacing).
    let dt = match snaps.as_slice() {
        [a, b, ..] => b.time - a.time,
        _ => 0.1,
    };
    let controls: Vec<[f64; 2]> = snaps.iter().map(|s| s.control).collect();
    let speed = motion::speeds(&controls);
    let accel = motion::accelerations(&controls, dt);
    let t_end = snaps.last().map_or(dt, |s| s.time + dt);
    let top = |v: &[f64]| 1.45 * v.iter().copied().fold(0.1, f64::max);
    let moments: Vec<(f64, RGBColor)> = fig
        .moments_at
        .iter()
        .enumerate()
        .filter_map(|(ci, &k)| {
            snaps
                .get(k)
                .map(|s| (s.time, MOMENT_COLOURS[ci % MOMENT_COLOURS.len()]))
        })
        .collect();
    let panels = area.split_evenly((2, 1));
    let speed_colour = BLUE;
    let accel_colour = RGBColor(200, 90, 0);
    for (i, panel) in panels.iter().enumerate() {
        let (values, y_desc) = if i == 0 {
            (&speed, "speed |u| (m/s)")
        } else {
            (&accel, "acceleration (m/s²)")
        };
        let y1 = top(values);
        let mut chart = ChartBuilder::on(panel)
            .margin_left(15)
            .margin_right(25)
            .margin_top(if i == 0 { 10 } else { 5 })
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(0.0..t_end, 0.0..y1)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("time t (s)")
            .y_desc(y_desc)
            .light_line_style(WHITE)
            .draw()
            .map_err(err)?;
        if i == 0 {
            let steps: Vec<(f64, f64)> = snaps
                .iter()
                .zip(&speed)
                .flat_map(|(s, v)| [(s.time, *v), (s.time + dt, *v)])
                .collect();
            chart
                .draw_series(LineSeries::new(steps, speed_colour.stroke_width(2)))
                .map_err(err)?
                .label("speed |u_k| of each 0.1 s control step (m/s)")
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], speed_colour.stroke_width(2))
                });
            if !fig.collisions.is_empty() {
                let at: Vec<(f64, f64)> = fig
                    .collisions
                    .iter()
                    .map(|e| {
                        let k = ((e.time / dt).round() as usize).min(speed.len().saturating_sub(1));
                        (e.time, speed.get(k).copied().unwrap_or(0.0))
                    })
                    .collect();
                chart
                    .draw_series(
                        at.into_iter()
                            .map(|p| Circle::new(p, 6, RED.stroke_width(2))),
                    )
                    .map_err(err)?
                    .label("collision check (a pedestrian within r_c, as on the map)")
                    .legend(|(x, y)| Circle::new((x + 10, y), 5, RED.stroke_width(2)));
            }
        } else {
            let points: Vec<(f64, f64)> = snaps
                .iter()
                .map(|s| s.time)
                .zip(accel.iter().copied())
                .collect();
            chart
                .draw_series(LineSeries::new(
                    points.iter().copied(),
                    accel_colour.mix(0.6).stroke_width(1),
                ))
                .map_err(err)?;
            chart
                .draw_series(
                    points
                        .iter()
                        .map(|p| Circle::new(*p, 2, accel_colour.filled())),
                )
                .map_err(err)?
                .label("acceleration |u_k − u_(k−1)| / Δt at t_k, from rest (m/s²)")
                .legend(move |(x, y)| {
                    EmptyElement::at((x, y))
                        + PathElement::new(vec![(0, 0), (20, 0)], accel_colour.mix(0.6))
                        + Circle::new((10, 0), 3, accel_colour.filled())
                });
        }
        for (n, &(t, col)) in moments.iter().enumerate() {
            let s = chart
                .draw_series(DashedLineSeries::new(
                    [(t, 0.0), (t, y1)],
                    3,
                    3,
                    col.stroke_width(1),
                ))
                .map_err(err)?;
            if n == 0 {
                s.label("a moment the map shows (dotted, in its colour)")
                    .legend(move |(x, y)| {
                        EmptyElement::at((x, y))
                            + PathElement::new(vec![(0, -6), (0, -1)], col)
                            + PathElement::new(vec![(0, 2), (0, 7)], col)
                    });
            }
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 13))
            .draw()
            .map_err(err)?;
    }
    Ok(())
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::Snapshot;

    /// A run of 20 steps along x: 1 m/s for 10 steps, then 0.5 m/s, with a collision at 1.2 s.
    fn figure_parts() -> (Trace, Vec<CollisionEvent>) {
        let mut trace = Trace::default();
        let mut p = [0.0, 0.0];
        for k in 0..20 {
            let u = if k < 10 { [1.0, 0.0] } else { [0.5, 0.0] };
            trace.robot.push(p);
            trace.snapshots.push(Snapshot {
                time: k as f64 * 0.1,
                robot: p,
                plan: vec![p],
                control: u,
                feasible: true,
                max_risk: 0.0,
                pedestrians: Vec::new(),
            });
            p = [p[0] + 0.1 * u[0], p[1]];
        }
        trace.robot.push(p);
        let hit = CollisionEvent {
            time: 1.2,
            id: 7,
            distance: 0.3,
            visible_for: 1.0,
            after_infeasible: false,
        };
        (trace, vec![hit])
    }

    #[test]
    fn the_velocity_profile_lies_beneath_the_map_and_explains_its_marks() {
        let (trace, hits) = figure_parts();
        let fig = DemoFigure {
            title: "t".into(),
            trace: &trace,
            tracks: &[],
            start: [0.0, 0.0],
            goal: [3.0, 0.0],
            collision_radius: 0.4,
            moments_at: vec![5],
            forecast_radius: 4.0,
            collisions: &hits,
        };
        let svg = demo_svg(&fig).unwrap();
        let height = MAP_SIZE + PROFILE_HEIGHT;
        assert!(
            svg.contains(&format!("height=\"{height}\"")),
            "one SVG, map and profile"
        );
        for label in [
            "speed |u| (m/s)",
            "acceleration (m/s²)",
            "time t (s)",
            "speed |u_k| of each 0.1 s control step (m/s)",
            "acceleration |u_k − u_(k−1)| / Δt at t_k, from rest (m/s²)",
            "a moment the map shows (dotted, in its colour)",
            "collision check (a pedestrian within r_c, as on the map)",
            // The map's own marks.
            "robot path",
            "start",
            "goal",
            "collision: within r_c of pedestrian 7 (1 check)",
            "dot: a pedestrian within 4 m of the robot then",
            "faint: from that pedestrian",
            "t = 0.5 s: robot (r_c disk), plan, forecasts ±1σ",
        ] {
            assert!(svg.contains(label), "{label}");
        }
    }
}
