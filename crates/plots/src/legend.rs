//! Where the legend goes: the first plot corner whose legend box covers no data, or, when every
//! corner is taken, the upper right corner with the y axis stretched so that the data stays
//! below the box.

use plotters::chart::SeriesLabelPosition;

use crate::style::{self, LEGEND_PX};

/// A rectangle in normalised plot coordinates: x from left to right, y from bottom to top, the
/// plot area being 0 to 1 in both.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Area {
    pub x0: f64,
    pub y0: f64,
    pub x1: f64,
    pub y1: f64,
}

impl Area {
    fn overlaps(&self, other: &Area) -> bool {
        self.x0 < other.x1 && other.x0 < self.x1 && self.y0 < other.y1 && other.y0 < self.y1
    }
}

/// What the figure draws, as areas the legend should not cover.
#[derive(Debug, Default)]
pub(crate) struct Obstacles {
    areas: Vec<Area>,
    /// Half a marker, in normalised units of each axis.
    rx: f64,
    ry: f64,
}

impl Obstacles {
    /// `plot` is the plot area's size in pixels, which sets how large a marker is.
    pub fn new(plot: (f64, f64)) -> Self {
        let r = f64::from(style::MARKER_PX) + 2.0;
        Self {
            areas: vec![],
            rx: r / plot.0.max(1.0),
            ry: r / plot.1.max(1.0),
        }
    }

    pub fn point(&mut self, (x, y): (f64, f64)) {
        self.areas.push(Area {
            x0: x - self.rx,
            y0: y - self.ry,
            x1: x + self.rx,
            y1: y + self.ry,
        });
    }

    /// A polyline, sampled densely enough that no box slips between two samples.
    pub fn line(&mut self, points: &[(f64, f64)]) {
        for pair in points.windows(2) {
            let ((x0, y0), (x1, y1)) = (pair[0], pair[1]);
            let steps = ((x1 - x0).hypot(y1 - y0) / 0.01).ceil().clamp(1.0, 1000.0) as usize;
            for k in 0..=steps {
                let s = k as f64 / steps as f64;
                self.point((x0 + s * (x1 - x0), y0 + s * (y1 - y0)));
            }
        }
        if let [only] = points {
            self.point(*only);
        }
    }

    pub fn area(&mut self, area: Area) {
        self.areas.push(area);
    }
}

/// The legend's corner, and the fraction of the y axis to keep free at the top for it.
#[derive(Debug, Clone)]
pub(crate) struct Placement {
    pub position: SeriesLabelPosition,
    pub headroom: f64,
}

/// Size of the legend box in pixels, as plotters lays it out (text block, sample area, margins).
pub(crate) fn box_size(labels: &[String]) -> (f64, f64) {
    let widest = labels
        .iter()
        .map(|l| style::text_width(LEGEND_PX, l))
        .max()
        .unwrap_or(0);
    let line = f64::from(style::text_height(LEGEND_PX));
    let n = labels.len() as f64;
    let w = f64::from(widest) + f64::from(SAMPLE_PX) + 2.0 * f64::from(MARGIN_PX);
    let h = (n - 1.0).max(0.0) * 1.25 * LEGEND_PX * 1.24 + line + 2.0 * f64::from(MARGIN_PX);
    (w, h)
}

/// The width given to each entry's line or swatch, and the padding inside the box.
pub(crate) const SAMPLE_PX: u32 = 36;
pub(crate) const MARGIN_PX: u32 = 8;
/// plotters keeps the box this far from the plot's edges.
const INSET_PX: f64 = 5.0;

/// Chooses a corner for a legend of `size` pixels on a plot of `plot` pixels.
pub(crate) fn place(obstacles: &Obstacles, size: (f64, f64), plot: (f64, f64)) -> Placement {
    let (w, h) = (
        (size.0 + INSET_PX + 4.0) / plot.0,
        (size.1 + INSET_PX + 4.0) / plot.1,
    );
    let corners = [
        (
            SeriesLabelPosition::UpperRight,
            Area {
                x0: 1.0 - w,
                y0: 1.0 - h,
                x1: 1.0,
                y1: 1.0,
            },
        ),
        (
            SeriesLabelPosition::UpperLeft,
            Area {
                x0: 0.0,
                y0: 1.0 - h,
                x1: w,
                y1: 1.0,
            },
        ),
        (
            SeriesLabelPosition::LowerRight,
            Area {
                x0: 1.0 - w,
                y0: 0.0,
                x1: 1.0,
                y1: h,
            },
        ),
        (
            SeriesLabelPosition::LowerLeft,
            Area {
                x0: 0.0,
                y0: 0.0,
                x1: w,
                y1: h,
            },
        ),
    ];
    for (position, corner) in corners {
        if !obstacles.areas.iter().any(|a| a.overlaps(&corner)) {
            return Placement {
                position,
                headroom: 0.0,
            };
        }
    }
    // A small gap below the box, so the tallest data does not touch it.
    Placement {
        position: SeriesLabelPosition::UpperRight,
        headroom: h + 0.03,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const PLOT: (f64, f64) = (700.0, 400.0);
    const BOX: (f64, f64) = (160.0, 60.0);

    fn corner(o: &Obstacles) -> (String, f64) {
        let p = place(o, BOX, PLOT);
        (format!("{:?}", p.position), p.headroom)
    }

    #[test]
    fn the_legend_goes_to_the_first_free_corner() {
        assert_eq!(corner(&Obstacles::new(PLOT)), ("UpperRight".into(), 0.0));
        let mut falling = Obstacles::new(PLOT);
        falling.line(&[(0.0, 0.95), (1.0, 0.05)]);
        assert_eq!(corner(&falling).0, "UpperRight");
        let mut rising = Obstacles::new(PLOT);
        rising.line(&[(0.0, 0.05), (1.0, 0.95)]);
        assert_eq!(corner(&rising).0, "UpperLeft");
        let mut top = Obstacles::new(PLOT);
        top.line(&[(0.0, 0.95), (1.0, 0.95)]);
        assert_eq!(corner(&top).0, "LowerRight");
    }

    #[test]
    fn with_every_corner_taken_the_axis_makes_room_at_the_top() {
        let mut bars = Obstacles::new(PLOT);
        bars.area(Area {
            x0: 0.0,
            y0: 0.0,
            x1: 1.0,
            y1: 0.95,
        });
        let (position, headroom) = corner(&bars);
        assert_eq!(position, "UpperRight");
        assert!(headroom > BOX.1 / PLOT.1 && headroom < 0.3, "{headroom}");
    }
}
