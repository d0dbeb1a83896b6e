//! What every figure shares: rendering one drawing into both SVG and PNG, the frame (title,
//! axes, ticks, grid, box) and the legend.

use std::error::Error;

use plotters::chart::{ChartBuilder, ChartContext, SeriesLabelPosition};
use plotters::coord::Shift;
use plotters::coord::cartesian::Cartesian2d;
use plotters::prelude::{
    BitMapBackend, DrawingArea, DrawingBackend, IntoDrawingArea, Rectangle, SVGBackend, Text, WHITE,
};
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::{BLACK, Color};

use crate::axis::Axis;
use crate::coord::PlotCoord;
use crate::legend::{self, Obstacles, Placement};
use crate::raster::Raster;
use crate::style::{self, DESC_PX, MARGIN, TICK_PX, TITLE_PX};
use crate::{Figure, HEIGHT, PlotError, WIDTH, font};

pub(crate) type DrawResult = Result<(), Box<dyn Error>>;

/// A figure's drawing, written once against any plotters backend.
pub(crate) trait Plot {
    fn draw<DB>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB: DrawingBackend,
        DB::ErrorType: 'static;
}

/// Draws `plot` into an SVG string and an RGB buffer, and encodes the buffer as PNG.
pub(crate) fn render(plot: &impl Plot) -> Result<Figure, PlotError> {
    font::register()?;
    let draw_err = |e: Box<dyn Error>| PlotError::Draw(e.to_string());
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (WIDTH, HEIGHT)).into_drawing_area();
        draw_on(plot, &root).map_err(draw_err)?;
    }
    let mut rgb = vec![0u8; WIDTH as usize * HEIGHT as usize * 3];
    {
        let bitmap = BitMapBackend::with_buffer(&mut rgb, (WIDTH, HEIGHT));
        let root = Raster::new(bitmap, font::face()?).into_drawing_area();
        draw_on(plot, &root).map_err(draw_err)?;
    }
    Ok(Figure {
        svg,
        png: encode_png(&rgb)?,
    })
}

fn draw_on<DB>(plot: &impl Plot, root: &DrawingArea<DB, Shift>) -> DrawResult
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    plot.draw(root)?;
    root.present()?;
    Ok(())
}

fn encode_png(rgb: &[u8]) -> Result<Vec<u8>, PlotError> {
    let mut out = Vec::new();
    let mut encoder = png::Encoder::new(&mut out, WIDTH, HEIGHT);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header()?;
    writer.write_image_data(rgb)?;
    writer.finish()?;
    Ok(out)
}

pub(crate) type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<PlotCoord, PlotCoord>>;

/// Title, axis names and axes of a figure. Pixel sizes are worked out before drawing, because
/// the legend's placement (and with it the y range) depends on the plot area's size.
pub(crate) struct Frame<'t> {
    pub title: &'t str,
    pub x_label: &'t str,
    pub y_label: &'t str,
    pub x: Axis,
    pub y: Axis,
    /// No data: the frame alone, unlabelled, with a "no data" note.
    pub blank: bool,
    /// Minor grid lines (log axes); off where they would only clutter, as behind bars.
    pub minor_grid: bool,
}

struct Layout {
    title_px: f64,
    title_h: u32,
    x_area: u32,
    y_area: u32,
}

impl<'t> Frame<'t> {
    pub fn new(title: &'t str, x_label: &'t str, y_label: &'t str, x: Axis, y: Axis) -> Self {
        Self {
            title,
            x_label,
            y_label,
            x,
            y,
            blank: false,
            minor_grid: true,
        }
    }

    pub fn blank(title: &'t str, x_label: &'t str, y_label: &'t str) -> Self {
        Self {
            blank: true,
            ..Self::new(title, x_label, y_label, Axis::blank(), Axis::blank())
        }
    }

    fn layout(&self) -> Layout {
        let width = f64::from(WIDTH - MARGIN.1 - MARGIN.3);
        // Shrink a long title to fit rather than clip it.
        let mut title_px = TITLE_PX;
        while title_px > style::MIN_TITLE_PX
            && f64::from(style::text_width(title_px, self.title)) > width
        {
            title_px -= 0.5;
        }
        let title_h = if self.title.is_empty() {
            0
        } else {
            style::text_height(title_px) + 10
        };
        let tick_h = style::text_height(TICK_PX);
        let desc_h = if self.x_label.is_empty() {
            0
        } else {
            style::text_height(DESC_PX) + 6
        };
        let x_area = tick_h + desc_h + 14;
        // The y area must hold the widest tick label; its ticks depend on the plot's height,
        // which depends only on the x area and the title, so there is no cycle.
        let plot_h = f64::from(HEIGHT.saturating_sub(MARGIN.0 + MARGIN.2 + title_h + x_area));
        let widest = if self.blank {
            0
        } else {
            let (ticks, _) = self.y.ticks(plot_h, false);
            ticks
                .iter()
                .map(|t| style::text_width(TICK_PX, &t.label))
                .max()
                .unwrap_or(0)
        };
        let y_desc = if self.y_label.is_empty() {
            0
        } else {
            style::text_height(DESC_PX) + 8
        };
        Layout {
            title_px,
            title_h,
            x_area,
            y_area: widest + y_desc + 16,
        }
    }

    /// The plot area's size in pixels.
    pub fn plot_size(&self) -> (f64, f64) {
        let l = self.layout();
        (
            f64::from(WIDTH.saturating_sub(MARGIN.1 + MARGIN.3 + l.y_area)),
            f64::from(HEIGHT.saturating_sub(MARGIN.0 + MARGIN.2 + l.title_h + l.x_area)),
        )
    }

    /// Picks the legend's corner for `labels`, stretching the y axis when no corner is free.
    pub fn place_legend(&mut self, obstacles: &Obstacles, labels: &[String]) -> Placement {
        let plot = self.plot_size();
        let placement = legend::place(obstacles, legend::box_size(labels), plot);
        if placement.headroom > 0.0 {
            self.y = self.y.clone().with_headroom(placement.headroom);
        }
        placement
    }

    /// Draws title, grid, ticks and axis names, and returns the chart to draw data into.
    pub fn draw<'a, DB>(
        &self,
        root: &'a DrawingArea<DB, Shift>,
    ) -> Result<Chart<'a, DB>, Box<dyn Error>>
    where
        DB: DrawingBackend,
        DB::ErrorType: 'static,
    {
        let layout = self.layout();
        let (plot_w, plot_h) = self.plot_size();
        let (x_ticks, mut x_minor) = if self.blank {
            (vec![], vec![])
        } else {
            self.x.ticks(plot_w, true)
        };
        let (y_ticks, mut y_minor) = if self.blank {
            (vec![], vec![])
        } else {
            self.y.ticks(plot_h, false)
        };
        if !self.minor_grid {
            x_minor.clear();
            y_minor.clear();
        }

        let mut builder = ChartBuilder::on(root);
        builder
            .margin_top(MARGIN.0)
            .margin_right(MARGIN.1)
            .margin_bottom(MARGIN.2)
            .margin_left(MARGIN.3)
            .x_label_area_size(layout.x_area)
            .y_label_area_size(layout.y_area);
        if !self.title.is_empty() {
            builder.caption(self.title, style::font(layout.title_px));
        }
        let mut chart = builder.build_cartesian_2d(
            PlotCoord::new(self.x.lo, self.x.hi, x_ticks, x_minor),
            PlotCoord::new(self.y.lo, self.y.hi, y_ticks, y_minor),
        )?;

        let mut mesh = chart.configure_mesh();
        mesh.x_desc(self.x_label)
            .y_desc(self.y_label)
            .label_style(style::font(TICK_PX))
            .axis_desc_style(style::font(DESC_PX))
            .axis_style(BLACK)
            .bold_line_style(style::GRID_MAJOR)
            .light_line_style(style::GRID_MINOR);
        if matches!(self.x.scale, crate::axis::Scale::Categories(_)) {
            mesh.disable_x_mesh();
        }
        mesh.draw()?;

        if self.blank {
            let (w, h) = chart.plotting_area().dim_in_pixel();
            let note = style::font(style::NOTE_PX)
                .color(&style::NOTE)
                .pos(Pos::new(HPos::Center, VPos::Center));
            chart.plotting_area().strip_coord_spec().draw(&Text::new(
                "no data",
                (w as i32 / 2, h as i32 / 2),
                note,
            ))?;
        }
        Ok(chart)
    }
}

/// The figure for data with nothing drawable: title, axis names, an empty frame, "no data".
pub(crate) fn draw_blank<DB>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    x_label: &str,
    y_label: &str,
) -> DrawResult
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    let frame = Frame::blank(title, x_label, y_label);
    let chart = frame.draw(root)?;
    close_frame(&chart, &frame)
}

/// A thin black box around the plot area, drawn last so that data does not cover the axes.
pub(crate) fn close_frame<DB>(chart: &Chart<'_, DB>, frame: &Frame<'_>) -> DrawResult
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    chart.plotting_area().draw(&Rectangle::new(
        [(frame.x.lo, frame.y.lo), (frame.x.hi, frame.y.hi)],
        BLACK.stroke_width(1),
    ))?;
    Ok(())
}

pub(crate) fn draw_legend<'a, DB>(
    chart: &mut Chart<'a, DB>,
    position: SeriesLabelPosition,
) -> DrawResult
where
    DB: DrawingBackend + 'a,
    DB::ErrorType: 'static,
{
    chart
        .configure_series_labels()
        .position(position)
        .label_font(style::font(style::LEGEND_PX))
        .legend_area_size(legend::SAMPLE_PX)
        .margin(legend::MARGIN_PX)
        .background_style(WHITE.mix(0.92))
        .border_style(style::LEGEND_BORDER)
        .draw()?;
    Ok(())
}
