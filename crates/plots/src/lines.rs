//! Line figures: convergence per iteration (log y), error against noise (log-log) and a
//! rate against a setting (linear, y from zero).

use plotters::chart::SeriesAnno;
use plotters::coord::Shift;
use plotters::element::{
    Circle, ComposedElement, DashedPathElement, EmptyElement, PathElement, Polygon, Rectangle,
};
use plotters::prelude::{
    DashedLineSeries, DrawingArea, DrawingAreaErrorKind, DrawingBackend, LineSeries,
};
use plotters::style::{BLACK, Color, ShapeStyle};

use crate::axis::Axis;
use crate::legend::Obstacles;
use crate::render::{self, Chart, DrawResult, Frame, Plot};
use crate::style::{self, DASH, Marker};
use crate::{Figure, PlotError, Series};

/// The paper's Fig. 7: a quantity per iteration (e.g. the rotation step ‖Δω‖ of the iterative
/// rotation estimate), log y axis, one line with markers per series.
///
/// The x axis is named "iteration" and has whole-number ticks when every x is whole. Points
/// with a non-finite coordinate or a y ≤ 0 (no place on a log axis) are left out; a figure
/// with nothing to draw is an empty frame saying "no data".
///
/// ```
/// use armcal_plots::{Series, convergence};
///
/// let step = Series::new("‖Δω‖", (1..=6).map(|i| (f64::from(i), 10f64.powi(-i))));
/// let figure = convergence("Rotation estimate", "rotation step (rad)", &[step])?;
/// assert!(figure.svg.contains("Rotation estimate"));
/// # Ok::<(), armcal_plots::PlotError>(())
/// ```
pub fn convergence(title: &str, y_label: &str, series: &[Series]) -> Result<Figure, PlotError> {
    let integer = series
        .iter()
        .flat_map(|s| &s.points)
        .filter(|(x, _)| x.is_finite())
        .all(|(x, _)| x.fract() == 0.0);
    render::render(&Lines {
        title,
        x_label: "iteration",
        y_label,
        x_log: false,
        y_log: true,
        integer_x: integer,
        series,
        bound: None,
    })
}

/// A rate or fraction against a setting, both axes linear and the y axis from zero (e.g. the
/// success rate of a solver against its initial error): one line with markers per series.
///
/// Points with a coordinate that is not finite are left out.
///
/// ```
/// use armcal_plots::{Series, rate_vs};
///
/// let lm = Series::new("lm", [(5.0, 1.0), (45.0, 0.8), (90.0, 0.1)]);
/// let figure = rate_vs("Convergence basin", "initial rotation error (°)", "success rate", &[lm])?;
/// assert!(figure.svg.contains("Convergence basin"));
/// # Ok::<(), armcal_plots::PlotError>(())
/// ```
pub fn rate_vs(
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
) -> Result<Figure, PlotError> {
    render::render(&Lines {
        title,
        x_label,
        y_label,
        x_log: false,
        y_log: false,
        integer_x: false,
        series,
        bound: None,
    })
}

/// Error against noise level, log-log: one line with markers per solver series (x = noise
/// factor, y = RMS error), and the bound (Cramér–Rao) drawn as a dashed black line labelled
/// by `bound.label`.
///
/// Points with a coordinate that is not finite and positive are left out.
///
/// ```
/// use armcal_plots::{Series, error_vs_noise};
///
/// let noise = [0.5, 1.0, 2.0, 4.0];
/// let lm = Series::new("lm", noise.map(|k| (k, 0.021 * k)));
/// let crlb = Series::new("Cramér–Rao bound", noise.map(|k| (k, 0.019 * k)));
/// let figure = error_vs_noise("RMS error", "noise factor", "RMS error (mm)", &[lm], Some(&crlb))?;
/// assert!(figure.svg.contains("Cramér–Rao bound"));
/// # Ok::<(), armcal_plots::PlotError>(())
/// ```
pub fn error_vs_noise(
    title: &str,
    x_label: &str,
    y_label: &str,
    solvers: &[Series],
    bound: Option<&Series>,
) -> Result<Figure, PlotError> {
    render::render(&Lines {
        title,
        x_label,
        y_label,
        x_log: true,
        y_log: true,
        integer_x: false,
        series: solvers,
        bound,
    })
}

struct Lines<'a> {
    title: &'a str,
    x_label: &'a str,
    y_label: &'a str,
    x_log: bool,
    y_log: bool,
    integer_x: bool,
    series: &'a [Series],
    bound: Option<&'a Series>,
}

impl Lines<'_> {
    fn x_axis(&self, values: impl IntoIterator<Item = f64>) -> Option<Axis> {
        if self.x_log {
            Axis::log(values)
        } else {
            Axis::linear(values, self.integer_x)
        }
    }

    /// The series (the bound last), each as its drawable points in plot space.
    fn drawable(&self, x: &Axis, y: &Axis) -> Vec<Vec<(f64, f64)>> {
        self.series
            .iter()
            .chain(self.bound)
            .map(|s| {
                s.points
                    .iter()
                    .filter_map(|&(px, py)| Some((x.map(px)?, y.map(py)?)))
                    .collect()
            })
            .collect()
    }
}

impl Plot for Lines<'_> {
    fn draw<DB>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB: DrawingBackend,
        DB::ErrorType: 'static,
    {
        // A point counts only if both its coordinates fit their axes, so the ranges come from
        // such points alone.
        let all = self.series.iter().chain(self.bound).flat_map(|s| &s.points);
        let usable: Vec<(f64, f64)> = all
            .filter(|(px, py)| {
                px.is_finite()
                    && py.is_finite()
                    && (!self.y_log || *py > 0.0)
                    && (!self.x_log || *px > 0.0)
            })
            .copied()
            .collect();
        let ys = usable.iter().map(|p| p.1);
        let y_axis = if self.y_log {
            Axis::log(ys)
        } else {
            Axis::linear_from_zero(ys)
        };
        let axes = self.x_axis(usable.iter().map(|p| p.0)).zip(y_axis);
        let Some((x, y)) = axes else {
            return render::draw_blank(root, self.title, self.x_label, self.y_label);
        };
        let mut frame = Frame::new(self.title, self.x_label, self.y_label, x, y);

        let drawable = self.drawable(&frame.x, &frame.y);
        let mut obstacles = Obstacles::new(frame.plot_size());
        for points in &drawable {
            let normalised: Vec<_> = points
                .iter()
                .map(|&(px, py)| (frame.x.norm(px), frame.y.norm(py)))
                .collect();
            obstacles.line(&normalised);
        }
        let labels: Vec<String> = self
            .series
            .iter()
            .chain(self.bound)
            .map(|s| s.label.clone())
            .filter(|l| !l.is_empty())
            .collect();
        let placement = frame.place_legend(&obstacles, &labels);

        let mut chart = frame.draw(root)?;
        for (i, (series, points)) in self.series.iter().zip(&drawable).enumerate() {
            let colour = style::colour(i);
            let line = style::line_style(colour);
            let marker = style::marker(i);
            chart.draw_series(LineSeries::new(points.iter().copied(), line))?;
            let anno = draw_markers(&mut chart, marker, points, colour.filled())?;
            if !series.label.is_empty() {
                anno.label(series.label.as_str())
                    .legend(move |at| legend_sample(at, marker, line));
            }
        }
        if let (Some(bound), Some(points)) = (self.bound, drawable.last()) {
            if let [_] = points.as_slice() {
                // A dashed line through one point draws nothing.
                draw_markers(&mut chart, Marker::Diamond, points, BLACK.filled())?;
            }
            let anno = chart.draw_series(DashedLineSeries::new(
                points.iter().copied(),
                DASH.0,
                DASH.1,
                style::bound_style(),
            ))?;
            if !bound.label.is_empty() {
                anno.label(bound.label.as_str()).legend(|(lx, ly)| {
                    DashedPathElement::new(
                        vec![(lx, ly), (lx + legend_line_px(), ly)],
                        DASH.0,
                        DASH.1,
                        style::bound_style(),
                    )
                });
            }
        }
        render::close_frame(&chart, &frame)?;
        if !labels.is_empty() {
            render::draw_legend(&mut chart, placement.position)?;
        }
        Ok(())
    }
}

/// One marker per point, as a series so that it can carry the legend entry.
fn draw_markers<'a, 'c, DB>(
    chart: &'c mut Chart<'a, DB>,
    kind: Marker,
    points: &[(f64, f64)],
    style: ShapeStyle,
) -> Result<&'c mut SeriesAnno<'a, DB>, DrawingAreaErrorKind<DB::ErrorType>>
where
    DB: DrawingBackend + 'a,
{
    let r = style::MARKER_PX;
    let h = r + 1;
    let at = points.iter().map(|&p| EmptyElement::at(p));
    match kind {
        Marker::Circle => chart.draw_series(at.map(|e| e + Circle::new((0, 0), r, style))),
        Marker::Square => {
            chart.draw_series(at.map(|e| e + Rectangle::new([(-r, -r), (r, r)], style)))
        }
        Marker::Triangle => chart.draw_series(
            at.map(|e| e + Polygon::new(vec![(0, -h), (h, h - 1), (-h, h - 1)], style)),
        ),
        Marker::Diamond => chart.draw_series(
            at.map(|e| e + Polygon::new(vec![(0, -h), (h, 0), (0, h), (-h, 0)], style)),
        ),
    }
}

type LegendSample<DB> =
    ComposedElement<(i32, i32), DB, PathElement<(i32, i32)>, Polygon<(i32, i32)>>;

/// A legend entry's sample: the series' line with its marker in the middle. One element type
/// for every marker (a circle is a 16-gon here), since plotters needs a concrete type.
fn legend_sample<DB: DrawingBackend>(
    at: (i32, i32),
    kind: Marker,
    line: ShapeStyle,
) -> LegendSample<DB> {
    let w = legend_line_px();
    let (c, h) = (w / 2, style::MARKER_PX + 1);
    let outline: Vec<(i32, i32)> = match kind {
        Marker::Circle => (0..16)
            .map(|k| {
                let a = f64::from(k) * std::f64::consts::PI / 8.0;
                let r = f64::from(style::MARKER_PX) + 0.5;
                (
                    c + (r * a.cos()).round() as i32,
                    (r * a.sin()).round() as i32,
                )
            })
            .collect(),
        Marker::Square => {
            let r = style::MARKER_PX;
            vec![(c - r, -r), (c + r, -r), (c + r, r), (c - r, r)]
        }
        Marker::Triangle => vec![(c, -h), (c + h, h - 1), (c - h, h - 1)],
        Marker::Diamond => vec![(c, -h), (c + h, 0), (c, h), (c - h, 0)],
    };
    EmptyElement::at(at)
        + PathElement::new(vec![(0, 0), (w, 0)], line)
        + Polygon::new(
            outline,
            ShapeStyle {
                filled: true,
                ..line
            },
        )
}

/// The length of a line sample in the legend: the sample area less a gap before the text.
fn legend_line_px() -> i32 {
    crate::legend::SAMPLE_PX as i32 - 8
}
