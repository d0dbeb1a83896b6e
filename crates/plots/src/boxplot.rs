//! Box plots: the distribution of an error per solver, side by side.

use plotters::coord::Shift;
use plotters::element::{Circle, DashedPathElement, PathElement, Rectangle};
use plotters::prelude::{DashedLineSeries, DrawingArea, DrawingBackend};
use plotters::style::{BLACK, Color};

use crate::axis::Axis;
use crate::legend::{Area, Obstacles};
use crate::render::{self, DrawResult, Frame, Plot};
use crate::style::{self, DASH, LINE_WIDTH, MARKER_PX};
use crate::{Figure, PlotError};

/// Distribution of an error per solver: one box plot per group, side by side, on a linear y
/// axis from 0. A box spans the quartiles with a line at the median; the whiskers reach the
/// farthest values within 1.5 interquartile ranges of the box (so the min and max when nothing
/// lies beyond), and the values beyond are drawn as points. `reference`, when given, is a
/// horizontal dashed line (e.g. the bound's RMS) with its label in the legend.
///
/// Values that are not finite are left out; a group without values keeps its slot and label.
///
/// ```
/// use armcal_plots::distribution;
///
/// let groups = vec![
///     ("zhu2019".to_string(), vec![1.1, 1.3, 0.9, 1.6, 1.2, 3.4]),
///     ("lm".to_string(), vec![0.02, 0.03, 0.025, 0.04]),
/// ];
/// let figure = distribution("Validation error", "error (mm)", &groups, Some(("bound RMS", 0.02)))?;
/// assert!(figure.svg.contains("bound RMS"));
/// # Ok::<(), armcal_plots::PlotError>(())
/// ```
pub fn distribution(
    title: &str,
    y_label: &str,
    groups: &[(String, Vec<f64>)],
    reference: Option<(&str, f64)>,
) -> Result<Figure, PlotError> {
    let reference = reference.filter(|(_, v)| v.is_finite());
    render::render(&Boxes {
        title,
        y_label,
        groups,
        reference,
    })
}

struct Boxes<'a> {
    title: &'a str,
    y_label: &'a str,
    groups: &'a [(String, Vec<f64>)],
    reference: Option<(&'a str, f64)>,
}

const X_LABEL: &str = "solver";
/// Half the width of a box, in slots.
const HALF_BOX: f64 = 0.28;
const HALF_CAP: f64 = 0.12;

/// The parts of one box plot.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Summary {
    pub q1: f64,
    pub median: f64,
    pub q3: f64,
    pub low: f64,
    pub high: f64,
    pub outliers: Vec<f64>,
}

impl Summary {
    /// Tukey's box plot of the finite values; `None` when there are none.
    pub fn of(values: &[f64]) -> Option<Self> {
        let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
        if v.is_empty() {
            return None;
        }
        v.sort_by(f64::total_cmp);
        let (q1, median, q3) = (quantile(&v, 0.25), quantile(&v, 0.5), quantile(&v, 0.75));
        let reach = 1.5 * (q3 - q1);
        let (fence_lo, fence_hi) = (q1 - reach, q3 + reach);
        let inside = || {
            v.iter()
                .copied()
                .filter(|x| *x >= fence_lo && *x <= fence_hi)
        };
        let low = inside().fold(q1, f64::min);
        let high = inside().fold(q3, f64::max);
        let outliers = v
            .iter()
            .copied()
            .filter(|x| *x < fence_lo || *x > fence_hi)
            .collect();
        Some(Self {
            q1,
            median,
            q3,
            low,
            high,
            outliers,
        })
    }
}

/// Linear interpolation between order statistics (numpy's default), on sorted values.
fn quantile(sorted: &[f64], p: f64) -> f64 {
    let h = p * (sorted.len() - 1) as f64;
    let (i, frac) = (h.floor() as usize, h.fract());
    match sorted.get(i + 1) {
        Some(next) => sorted[i] + frac * (next - sorted[i]),
        None => sorted[i],
    }
}

impl Plot for Boxes<'_> {
    fn draw<DB>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB: DrawingBackend,
        DB::ErrorType: 'static,
    {
        let summaries: Vec<Option<Summary>> =
            self.groups.iter().map(|(_, v)| Summary::of(v)).collect();
        let values = summaries.iter().flatten().flat_map(|s| {
            [s.low, s.high]
                .into_iter()
                .chain(s.outliers.iter().copied())
        });
        let y = summaries
            .iter()
            .any(Option::is_some)
            .then(|| Axis::linear_from_zero(values.chain(self.reference.map(|r| r.1))))
            .flatten();
        let Some(y) = y else {
            return render::draw_blank(root, self.title, X_LABEL, self.y_label);
        };
        let names: Vec<String> = self.groups.iter().map(|(n, _)| n.clone()).collect();
        let mut frame = Frame::new(
            self.title,
            X_LABEL,
            self.y_label,
            Axis::categories(&names),
            y,
        );

        let mut obstacles = Obstacles::new(frame.plot_size());
        for (i, s) in summaries.iter().enumerate() {
            let Some(s) = s else { continue };
            let (x, y) = (&frame.x, &frame.y);
            let c = i as f64;
            obstacles.area(Area {
                x0: x.norm(c - HALF_BOX),
                y0: y.norm(s.low),
                x1: x.norm(c + HALF_BOX),
                y1: y.norm(s.high),
            });
            for o in &s.outliers {
                obstacles.point((x.norm(c), y.norm(*o)));
            }
        }
        if let Some((_, v)) = self.reference {
            obstacles.line(&[(0.0, frame.y.norm(v)), (1.0, frame.y.norm(v))]);
        }
        let legend: Vec<String> = self.reference.iter().map(|r| r.0.to_string()).collect();
        let placement = frame.place_legend(&obstacles, &legend);

        let mut chart = frame.draw(root)?;
        if let Some((label, v)) = self.reference {
            // Beneath the boxes: the reference is context, the boxes are the result.
            let anno = chart.draw_series(DashedLineSeries::new(
                [(frame.x.lo, v), (frame.x.hi, v)],
                DASH.0,
                DASH.1,
                style::bound_style(),
            ))?;
            if !label.is_empty() {
                anno.label(label).legend(|(lx, ly)| {
                    DashedPathElement::new(
                        vec![(lx, ly), (lx + crate::legend::SAMPLE_PX as i32 - 8, ly)],
                        DASH.0,
                        DASH.1,
                        style::bound_style(),
                    )
                });
            }
        }
        for (i, s) in summaries.iter().enumerate() {
            let Some(s) = s else { continue };
            draw_box(&mut chart, i, s)?;
        }
        render::close_frame(&chart, &frame)?;
        if !legend.is_empty() && !legend[0].is_empty() {
            render::draw_legend(&mut chart, placement.position)?;
        }
        Ok(())
    }
}

fn draw_box<DB>(chart: &mut render::Chart<'_, DB>, index: usize, s: &Summary) -> DrawResult
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    let colour = style::colour(index);
    let stroke = colour.stroke_width(LINE_WIDTH);
    let c = index as f64;
    let area = chart.plotting_area();
    area.draw(&Rectangle::new(
        [(c - HALF_BOX, s.q1), (c + HALF_BOX, s.q3)],
        colour.mix(0.25).filled(),
    ))?;
    area.draw(&Rectangle::new(
        [(c - HALF_BOX, s.q1), (c + HALF_BOX, s.q3)],
        stroke,
    ))?;
    for (from, to) in [(s.q3, s.high), (s.q1, s.low)] {
        area.draw(&PathElement::new(vec![(c, from), (c, to)], stroke))?;
        area.draw(&PathElement::new(
            vec![(c - HALF_CAP, to), (c + HALF_CAP, to)],
            stroke,
        ))?;
    }
    area.draw(&PathElement::new(
        vec![(c - HALF_BOX, s.median), (c + HALF_BOX, s.median)],
        BLACK.stroke_width(LINE_WIDTH + 1),
    ))?;
    for o in &s.outliers {
        area.draw(&Circle::new((c, *o), MARKER_PX, stroke))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tukey_summary_separates_outliers() {
        let s = Summary::of(&[1.0, 2.0, 3.0, 4.0, 5.0, 100.0, f64::NAN]).unwrap();
        assert_eq!(s.median, 3.5);
        assert_eq!((s.q1, s.q3), (2.25, 4.75));
        assert_eq!((s.low, s.high), (1.0, 5.0));
        assert_eq!(s.outliers, vec![100.0]);
    }

    #[test]
    fn one_value_is_a_flat_box() {
        let s = Summary::of(&[2.0]).unwrap();
        assert_eq!(
            (s.low, s.q1, s.median, s.q3, s.high),
            (2.0, 2.0, 2.0, 2.0, 2.0)
        );
        assert!(Summary::of(&[f64::INFINITY]).is_none());
    }
}
