//! Grouped bars: the validation mismatch per point before and after calibration.

use plotters::coord::Shift;
use plotters::element::{EmptyElement, Rectangle};
use plotters::prelude::{DrawingArea, DrawingBackend};
use plotters::style::Color;

use crate::axis::Axis;
use crate::legend::{Area, Obstacles};
use crate::render::{self, DrawResult, Frame, Plot};
use crate::style;
use crate::{Figure, PlotError};

/// The paper's Fig. 8: per validation point, the mismatch before and after calibration as
/// grouped bars (legend "before"/"after") on a log y axis, since the after values are about
/// 1000× smaller; the x labels are the point labels.
///
/// `labels`, `before` and `after` must have one entry per point, else
/// [`PlotError::LengthMismatch`]. A value that is not finite and positive has no bar.
///
/// ```
/// use armcal_plots::before_after;
///
/// let labels: Vec<String> = (1..=5).map(|i| format!("P{i}")).collect();
/// let before = [52.1, 60.3, 48.7, 65.8, 55.0];
/// let after = [0.071, 0.113, 0.064, 0.082, 0.059];
/// let figure = before_after("Validation mismatch", "mismatch (mm)", &labels, &before, &after)?;
/// assert!(figure.svg.contains("after"));
/// # Ok::<(), armcal_plots::PlotError>(())
/// ```
pub fn before_after(
    title: &str,
    y_label: &str,
    labels: &[String],
    before: &[f64],
    after: &[f64],
) -> Result<Figure, PlotError> {
    if before.len() != labels.len() || after.len() != labels.len() {
        return Err(PlotError::LengthMismatch {
            labels: labels.len(),
            before: before.len(),
            after: after.len(),
        });
    }
    render::render(&Bars {
        title,
        y_label,
        labels,
        before,
        after,
    })
}

struct Bars<'a> {
    title: &'a str,
    y_label: &'a str,
    labels: &'a [String],
    before: &'a [f64],
    after: &'a [f64],
}

const X_LABEL: &str = "validation point";

/// A bar's width, in slots: the pair fills 76% of a point's slot, with a small gap between.
const BAR_WIDTH: f64 = 0.36;
const GAP: f64 = 0.02;

impl Plot for Bars<'_> {
    fn draw<DB>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB: DrawingBackend,
        DB::ErrorType: 'static,
    {
        let values = self.before.iter().chain(self.after).copied();
        let Some(y) = Axis::log(values).map(Axis::with_decade_floor) else {
            return render::draw_blank(root, self.title, X_LABEL, self.y_label);
        };
        let mut frame = Frame::new(
            self.title,
            X_LABEL,
            self.y_label,
            Axis::categories(self.labels),
            y,
        );
        frame.minor_grid = false;

        // Bars as (colour index, x from, x to, top in plot space).
        let sides = [(self.before, -GAP - BAR_WIDTH), (self.after, GAP)];
        let bars: Vec<(usize, f64, f64, f64)> = sides
            .iter()
            .enumerate()
            .flat_map(|(side, (values, offset))| {
                let y = &frame.y;
                values.iter().enumerate().filter_map(move |(i, v)| {
                    let x0 = i as f64 + offset;
                    Some((side, x0, x0 + BAR_WIDTH, y.map(*v)?))
                })
            })
            .collect();

        let mut obstacles = Obstacles::new(frame.plot_size());
        for &(_, x0, x1, top) in &bars {
            let (x, y) = (&frame.x, &frame.y);
            obstacles.area(Area {
                x0: x.norm(x0),
                y0: 0.0,
                x1: x.norm(x1),
                y1: y.norm(top),
            });
        }
        let names = ["before".to_string(), "after".to_string()];
        let placement = frame.place_legend(&obstacles, &names);

        let mut chart = frame.draw(root)?;
        let floor = frame.y.lo;
        for (side, name) in names.iter().enumerate() {
            let fill = style::colour(side).filled();
            let rects = bars
                .iter()
                .filter(|b| b.0 == side)
                .map(|&(_, x0, x1, top)| Rectangle::new([(x0, floor), (x1, top)], fill));
            chart
                .draw_series(rects)?
                .label(name.as_str())
                .legend(move |(lx, ly)| {
                    EmptyElement::at((lx, ly)) + Rectangle::new([(0, -6), (24, 6)], fill)
                });
        }
        render::close_frame(&chart, &frame)?;
        render::draw_legend(&mut chart, placement.position)?;
        Ok(())
    }
}
