//! SVG figures (plotters, SVG backend only): the demo run ([`demo`]), and the line figures
//! ([`lines`]): the ε sweep, the safety–cost trade-off, the forecast calibration and the
//! forecasts' spread by the proper score, and our Table I beside the paper's ([`table1`]). This module holds what they share: the error type,
//! the palette, the legend box and its line swatches. Reports layer.

pub mod demo;
pub mod lines;
pub mod table1;

use plotters::prelude::*;

pub use demo::{DemoFigure, covariance_ellipse, demo_svg};
pub use lines::{
    CoverageLine, FrontierLine, FrontierPoint, SweepLine, calibration_svg, frontier_svg,
    loss_curve_svg, spread_score_svg, sweep_svg, training_svg,
};
pub use table1::{Table1Row, table1_svg};

/// A figure plotters could not draw (the message is plotters' error, debug-formatted).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("plot: {0}")]
pub struct PlotError(pub String);

pub(crate) type PlotResult<T> = Result<T, PlotError>;

/// Line colours of the sweep, trade-off, calibration and spread figures, in order.
pub(super) const PALETTE: [RGBColor; 5] = [
    BLUE,
    RED,
    RGBColor(0, 140, 0),
    RGBColor(150, 0, 180),
    RGBColor(230, 120, 0),
];

pub(super) fn err<E: std::fmt::Debug>(e: E) -> PlotError {
    PlotError(format!("{e:?}"))
}

/// The legend box every line figure uses, at `pos`.
pub(super) fn legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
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

/// The three segments of a legend's 20 px line swatch (relative to its left end): touching for a
/// solid line, apart for a dashed one, so that the legend tells the two apart.
pub(super) fn swatch(dashed: bool) -> [Vec<(i32, i32)>; 3] {
    let gap = if dashed { 3 } else { 0 };
    [
        vec![(0, 0), (6, 0)],
        vec![(6 + gap, 0), (13, 0)],
        vec![(13 + gap, 0), (20, 0)],
    ]
}

/// Draws one [`CoverageLine`] (dashed or solid, a dot at every point, a legend entry) and
/// returns its colour.
pub(super) fn draw_line<'a, DB, X, Y>(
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
    let dashed = l.dashed;
    series
        .map_err(err)?
        .label(l.label.clone())
        .legend(move |(x, y)| {
            let [a, b, c] = swatch(dashed);
            EmptyElement::at((x, y))
                + PathElement::new(a, style)
                + PathElement::new(b, style)
                + PathElement::new(c, style)
        });
    chart
        .draw_series(l.points.iter().map(|p| Circle::new(*p, 3, col.filled())))
        .map_err(err)?;
    Ok(col)
}

#[cfg(test)]
mod tests {
    use super::swatch;

    #[test]
    fn dashed_swatches_have_gaps_and_solid_ones_none() {
        let gaps = |segs: [Vec<(i32, i32)>; 3]| {
            segs.windows(2)
                .map(|w| w[1][0].0 - w[0][1].0)
                .collect::<Vec<_>>()
        };
        assert_eq!(gaps(swatch(false)), [0, 0]);
        assert!(gaps(swatch(true)).iter().all(|&g| g >= 3));
        assert!(
            swatch(true)
                .iter()
                .chain(&swatch(false))
                .all(|s| s[1].0 <= 20)
        );
    }
}
