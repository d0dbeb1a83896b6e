//! Figures of calibration studies, each rendered as SVG and PNG (800×500 px).
//!
//! - [`convergence`]: a quantity per iteration on a log axis (the paper's Fig. 7).
//! - [`before_after`]: the validation mismatch per point before and after calibration (Fig. 8).
//! - [`error_vs_noise`]: the RMS error of each solver against the noise level, with the
//!   Cramér–Rao bound, log-log.
//! - [`distribution`]: box plots of an error per solver, with an optional reference line.
//!
//! Odd data never fails a figure: points that cannot be drawn (not finite, or ≤ 0 on a log
//! axis) are left out, one point or equal values get a padded range, and a figure without any
//! drawable data is an empty frame with its title and a "no data" note, so a report never lacks
//! a figure. The `i`-th series always gets the `i`-th colour of one fixed palette: pass the
//! solvers in the same order and each keeps its colour across figures.
//!
//! Text in the PNG is drawn with the vendored DejaVu Sans (`fonts/`), so no system font or font
//! library is needed; the SVG names the generic family `sans-serif`.
//!
//! ```
//! use armcal_plots::{Series, convergence};
//!
//! let steps = Series::new("dual arm", [(1.0, 0.3), (2.0, 4e-3), (3.0, 6e-5)]);
//! let figure = convergence("Rotation estimate", "‖Δω‖ (rad)", &[steps])?;
//! figure.write(&std::env::temp_dir(), "armcal_plots_doc_convergence")?;
//! # Ok::<(), armcal_plots::PlotError>(())
//! ```

#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]

use std::path::{Path, PathBuf};

mod axis;
mod bars;
mod boxplot;
mod coord;
mod font;
mod legend;
mod lines;
mod raster;
mod render;
mod style;

pub use bars::before_after;
pub use boxplot::distribution;
pub use lines::{convergence, error_vs_noise, rate_vs};

/// Width of every figure, in pixels.
pub const WIDTH: u32 = 800;
/// Height of every figure, in pixels.
pub const HEIGHT: u32 = 500;

/// Why a figure could not be made or written.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The vendored font did not load (a corrupt build, not bad data).
    #[error("the vendored font could not be loaded")]
    Font,
    /// plotters failed while drawing.
    #[error("drawing failed: {0}")]
    Draw(String),
    /// The PNG encoder failed.
    #[error("PNG encoding failed: {0}")]
    Png(#[from] png::EncodingError),
    /// [`before_after`] was given a different number of labels, before and after values.
    #[error(
        "one label, one before and one after value per point expected: {labels} labels, {before} before, {after} after"
    )]
    LengthMismatch {
        /// Number of labels.
        labels: usize,
        /// Number of before values.
        before: usize,
        /// Number of after values.
        after: usize,
    },
    /// A file or folder could not be written.
    #[error("cannot write {}: {source}", path.display())]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
}

/// Both renderings of one figure.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Figure {
    /// The SVG document, text as `<text>` elements in the family `sans-serif`.
    pub svg: String,
    /// The PNG file's bytes, RGB, [`WIDTH`] × [`HEIGHT`].
    pub png: Vec<u8>,
}

impl Figure {
    /// Writes `stem.svg` and `stem.png` into `dir`, creating `dir` if it is missing.
    ///
    /// ```
    /// use armcal_plots::{Series, error_vs_noise};
    ///
    /// let dir = std::env::temp_dir().join("armcal_plots_doc_write");
    /// let lm = Series::new("lm", [(1.0, 0.02), (2.0, 0.04)]);
    /// error_vs_noise("RMS error", "noise factor", "RMS error (mm)", &[lm], None)?
    ///     .write(&dir, "noise")?;
    /// assert!(dir.join("noise.svg").is_file() && dir.join("noise.png").is_file());
    /// # Ok::<(), armcal_plots::PlotError>(())
    /// ```
    pub fn write(&self, dir: &Path, stem: &str) -> Result<(), PlotError> {
        let io = |path: &Path| {
            let path = path.to_path_buf();
            move |source| PlotError::Io { path, source }
        };
        std::fs::create_dir_all(dir).map_err(io(dir))?;
        let svg = dir.join(format!("{stem}.svg"));
        std::fs::write(&svg, &self.svg).map_err(io(&svg))?;
        let png = dir.join(format!("{stem}.png"));
        std::fs::write(&png, &self.png).map_err(io(&png))?;
        Ok(())
    }
}

/// One labelled line of points `(x, y)`.
///
/// ```
/// use armcal_plots::Series;
///
/// let s = Series::new("zhu2019", [(1.0, 0.5), (2.0, 0.01)]);
/// assert_eq!(s.points.len(), 2);
/// ```
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Series {
    /// The legend entry; an empty label gives the series no entry.
    pub label: String,
    /// The points, in drawing order.
    pub points: Vec<(f64, f64)>,
}

impl Series {
    /// A series from a label and points.
    pub fn new(label: impl Into<String>, points: impl IntoIterator<Item = (f64, f64)>) -> Self {
        Self {
            label: label.into(),
            points: points.into_iter().collect(),
        }
    }
}
