//! The Table I figure: per scene (a row of panels) and metric (success, collisions, minimum
//! distance, positional cost in the reference's unit), every row of the paper's table, the
//! paper's mean ± standard deviation as a grey band with a triangle at the mean and ours as a
//! blue dot with its ± standard deviation; success has no published deviation, so its band is
//! the report's tolerance ([`crate::eval::paper_report`]). Where the dot sits on the band the two
//! agree; where it is off, they do not. Reports layer.

use plotters::prelude::*;

use super::{PlotResult, err};

/// One row of the figure: a paper row and, if we ran it, ours.
#[derive(Clone, Debug, PartialEq)]
pub struct Table1Row {
    /// Scene label (`ETH`, `Hotel`).
    pub scene: String,
    /// The paper's row label (`RSSAC (σ = 0)`).
    pub label: String,
    /// The paper's `(mean, half-width)` per metric: success %, collisions, min distance (m),
    /// positional cost.
    pub paper: [(f64, f64); 4],
    /// Ours, `(mean, std)` per metric, if we have the row.
    pub ours: Option<[(f64, f64); 4]>,
}

const METRICS: [&str; 4] = [
    "success (%)",
    "collisions per run",
    "min distance (m)",
    "positional cost (reference unit)",
];

/// The figure's SVG text.
pub fn table1_svg(title: &str, rows: &[Table1Row]) -> PlotResult<String> {
    let mut scenes: Vec<&str> = Vec::new();
    for r in rows {
        if !scenes.contains(&r.scene.as_str()) {
            scenes.push(&r.scene);
        }
    }
    let per_scene = scenes
        .iter()
        .map(|s| rows.iter().filter(|r| r.scene == *s).count())
        .max()
        .unwrap_or(1)
        .max(1);
    let panel_h = 90 + 34 * per_scene as u32;
    let mut svg = String::new();
    {
        let size = (1500, 50 + panel_h * scenes.len().max(1) as u32);
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let root = root.titled(title, ("sans-serif", 18)).map_err(err)?;
        let grid = root.split_evenly((scenes.len().max(1), 4));
        for (si, scene) in scenes.iter().enumerate() {
            let mine: Vec<&Table1Row> = rows.iter().filter(|r| r.scene == *scene).collect();
            let names: Vec<String> = mine.iter().map(|r| r.label.clone()).collect();
            let n = mine.len();
            for (mi, metric) in METRICS.iter().enumerate() {
                let panel = &grid[si * 4 + mi];
                let lo_hi = mine.iter().flat_map(|r| {
                    let p = r.paper[mi];
                    let o = r.ours.map(|o| o[mi]);
                    [
                        Some((p.0 - p.1, p.0 + p.1)),
                        o.map(|o| (o.0 - o.1, o.0 + o.1)),
                    ]
                    .into_iter()
                    .flatten()
                });
                let (mut x0, mut x1) = lo_hi
                    .filter(|(a, b)| a.is_finite() && b.is_finite())
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), (l, h)| {
                        (a.min(l), b.max(h))
                    });
                if !x0.is_finite() {
                    (x0, x1) = (0.0, 1.0);
                }
                // Collisions, distances and costs start at 0; success ends at 100.
                if mi > 0 {
                    x0 = 0.0;
                } else {
                    x0 = x0.max(0.0);
                    x1 = x1.min(100.0).max(x0 + 1.0);
                }
                let pad = 0.05 * (x1 - x0).max(1e-9);
                let left = if mi == 0 { 190 } else { 10 };
                let caption = if mi == 0 {
                    format!("{scene}: {metric}")
                } else {
                    (*metric).to_string()
                };
                let mut chart = ChartBuilder::on(panel)
                    .caption(caption, ("sans-serif", 14))
                    .margin(8)
                    .x_label_area_size(30)
                    .y_label_area_size(left)
                    .build_cartesian_2d((x0 - pad)..(x1 + pad), -0.5f64..(n as f64 - 0.5))
                    .map_err(err)?;
                let names = names.clone();
                chart
                    .configure_mesh()
                    .disable_y_mesh()
                    .y_labels(n.max(1))
                    .y_label_formatter(&move |y| {
                        let i = y.round();
                        if mi == 0 && (y - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < n {
                            names[n - 1 - i as usize].clone()
                        } else {
                            String::new()
                        }
                    })
                    .x_labels(5)
                    .draw()
                    .map_err(err)?;
                let grey = RGBColor(150, 150, 150);
                for (i, r) in mine.iter().enumerate() {
                    // Rows top-down in the paper's order.
                    let y = (n - 1 - i) as f64;
                    let (m, h) = r.paper[mi];
                    chart
                        .draw_series(std::iter::once(Rectangle::new(
                            [(m - h, y + 0.05), (m + h, y + 0.35)],
                            grey.mix(0.45).filled(),
                        )))
                        .map_err(err)?;
                    chart
                        .draw_series(std::iter::once(TriangleMarker::new(
                            (m, y + 0.2),
                            5,
                            grey.filled(),
                        )))
                        .map_err(err)?;
                    if let Some(o) = r.ours {
                        let (om, os) = o[mi];
                        if om.is_finite() {
                            chart
                                .draw_series(std::iter::once(PathElement::new(
                                    vec![(om - os, y - 0.2), (om + os, y - 0.2)],
                                    BLUE.stroke_width(2),
                                )))
                                .map_err(err)?;
                            chart
                                .draw_series(std::iter::once(Circle::new(
                                    (om, y - 0.2),
                                    4,
                                    BLUE.filled(),
                                )))
                                .map_err(err)?;
                        }
                    }
                }
            }
        }
        root.present().map_err(err)?;
    }
    Ok(svg)
}
