//! The axis as plotters sees it: a linear f64 range in plot space whose grid and labels are
//! the ticks chosen in `axis`, so plotters' own key-point search is never used.

use std::ops::Range;

use plotters::coord::ranged1d::{
    KeyPointHint, KeyPointWeight, NoDefaultFormatting, Ranged, ValueFormatter,
};

use crate::axis::Tick;

#[derive(Debug, Clone)]
pub(crate) struct PlotCoord {
    lo: f64,
    hi: f64,
    ticks: Vec<Tick>,
    minor: Vec<f64>,
}

impl PlotCoord {
    pub fn new(lo: f64, hi: f64, ticks: Vec<Tick>, minor: Vec<f64>) -> Self {
        Self {
            lo,
            hi,
            ticks,
            minor,
        }
    }
}

impl Ranged for PlotCoord {
    type FormatOption = NoDefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        let fraction = (value - self.lo) / (self.hi - self.lo);
        let pixels = f64::from(limit.1 - limit.0) * fraction;
        // Clamped so that a stray value cannot overflow the pixel type.
        limit.0 + pixels.round().clamp(-1e6, 1e6) as i32
    }

    fn key_points<Hint: KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        match hint.weight() {
            KeyPointWeight::Bold => self.ticks.iter().map(|t| t.at).collect(),
            KeyPointWeight::Any => self.minor.clone(),
        }
    }

    fn range(&self) -> Range<f64> {
        self.lo..self.hi
    }
}

impl ValueFormatter<f64> for PlotCoord {
    fn format_ext(&self, value: &f64) -> String {
        self.ticks
            .iter()
            .find(|t| (t.at - value).abs() <= 1e-9 * (1.0 + value.abs()))
            .map(|t| t.label.clone())
            .unwrap_or_default()
    }
}
