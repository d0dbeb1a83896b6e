//! The house style: sizes, fonts, the palette and the markers, shared by every figure so that
//! figures placed side by side in a report match.

use plotters::prelude::{BLACK, RGBColor, ShapeStyle, TextStyle};
use plotters::style::{Color, IntoFont};

/// The family the vendored font is registered under; the SVG names it too, so viewers use their
/// own sans-serif.
pub(crate) const FAMILY: &str = "sans-serif";

/// Font sizes in CSS pixels (the em of the SVG text). Each survives plotters' × 1.24 / 1.24
/// exactly (15 does not), so the SVG says `font-size="15.5"`, not `"15.000000000000002"`.
pub(crate) const TITLE_PX: f64 = 19.0;
pub(crate) const DESC_PX: f64 = 17.0;
pub(crate) const TICK_PX: f64 = 15.5;
pub(crate) const LEGEND_PX: f64 = 15.5;
pub(crate) const NOTE_PX: f64 = 17.0;
/// No title is shrunk below this to fit the width.
pub(crate) const MIN_TITLE_PX: f64 = 14.0;

/// Outer margins (top, right, bottom, left) in pixels; the right one leaves room for the half of
/// the last x tick label that overhangs the plot.
pub(crate) const MARGIN: (u32, u32, u32, u32) = (8, 28, 10, 12);

pub(crate) const LINE_WIDTH: u32 = 2;
pub(crate) const MARKER_PX: i32 = 4;
pub(crate) const DASH: (u32, u32) = (9, 5);

pub(crate) const GRID_MAJOR: RGBColor = RGBColor(218, 218, 218);
pub(crate) const GRID_MINOR: RGBColor = RGBColor(238, 238, 238);
pub(crate) const LEGEND_BORDER: RGBColor = RGBColor(170, 170, 170);
pub(crate) const NOTE: RGBColor = RGBColor(110, 110, 110);

/// Tableau 10 (matplotlib's default cycle): distinct in print and for most colour-blind readers.
/// A series' colour depends only on its index, so a solver keeps its colour across figures.
const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

pub(crate) fn colour(index: usize) -> RGBColor {
    PALETTE[index % PALETTE.len()]
}

/// plotters' SVG backend writes `font-size` as the size divided by 1.24, so sizes given in CSS
/// pixels are scaled up by that factor.
pub(crate) fn font(px: f64) -> TextStyle<'static> {
    (FAMILY, px * 1.24).into_font().into()
}

pub(crate) fn text_width(px: f64, text: &str) -> u32 {
    font(px).font.box_size(text).map_or(0, |(w, _)| w)
}

pub(crate) fn text_height(px: f64) -> u32 {
    font(px).font.box_size("Mg").map_or(px as u32, |(_, h)| h)
}

/// Marker shapes cycle with the series index (after the colour), so series stay apart in
/// grey-scale print.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Marker {
    Circle,
    Square,
    Triangle,
    Diamond,
}

pub(crate) fn marker(index: usize) -> Marker {
    [
        Marker::Circle,
        Marker::Square,
        Marker::Triangle,
        Marker::Diamond,
    ][index % 4]
}

pub(crate) fn line_style(colour: RGBColor) -> ShapeStyle {
    colour.stroke_width(LINE_WIDTH)
}

pub(crate) fn bound_style() -> ShapeStyle {
    BLACK.stroke_width(LINE_WIDTH)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn font_sizes_survive_the_svg_backends_division() {
        for px in [TITLE_PX, DESC_PX, TICK_PX, LEGEND_PX, NOTE_PX] {
            assert_eq!(px * 1.24 / 1.24, px);
        }
    }
}
