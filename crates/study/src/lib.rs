//! Comparison studies: many trials of a scenario at several noise levels, every solver on the
//! same data of each trial, the Cramér–Rao bound of each trial's pose set beside them, and the
//! tables, figures and reports a reviewer reads (`docs/studies.md`).
//!
//! - [`StudySpec`] / [`Shard`]: what to run; trial `t` simulates from seed `seed + t`;
//! - [`run`]: the trials in parallel (rayon), identical whatever the thread count;
//! - [`write_outputs`]: `results.csv` ([`ResultRow`]), `summary.json` ([`summarise`]),
//!   `study.json`, the figures (SVG and PNG), `report.md` and a self-contained `report.html`;
//! - [`merge`]: shard outputs into exactly what one unsharded run writes;
//! - [`basin`] / [`write_basin`]: the convergence basin of the solvers (initial errors of
//!   one unknown against the success rate).
//!
//! The bound comes from `armcal_lm::identification` at each trial's truth: the same Jacobian,
//! null space and covariance as an `lm` solve, whitened by the noise the scenario states.

#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]

mod basin;
mod example;
mod figures;
mod merge;
mod poses;
mod report;
mod results;
mod run;
mod spec;
mod summary;
mod trial;

use std::path::PathBuf;

pub use basin::{
    BASIN_COLUMNS, BasinRow, BasinRun, BasinSolver, BasinSpec, DEFAULT_TOLERANCE_SIGMA, basin,
    basin_summary, write_basin,
};
pub use example::Example;
pub use figures::run_figures;
pub use merge::merge;
pub use results::{COLUMNS, ResultRow};
pub use run::{Progress, StudyRun, run, write_outputs};
pub use spec::{Shard, StudyDesign, StudySpec};
pub use summary::summarise;

/// The `solver` of the bound's rows in `results.csv`.
pub const BOUND: &str = "crlb";

/// Why a study could not run or its outputs could not be written or merged.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum StudyError {
    /// Bad settings.
    #[error("{0}")]
    Spec(String),
    /// The scenario cannot simulate.
    #[error("{}: a study needs a [simulation] table", path.display())]
    NoSimulation {
        /// The scenario file.
        path: PathBuf,
    },
    /// The scenario at one noise factor could not be built.
    #[error("noise factor {factor}: {message}")]
    Noise {
        /// The factor.
        factor: f64,
        /// Why.
        message: String,
    },
    /// A trial's simulation failed.
    #[error("trial {trial} (noise factor {noise}): {message}")]
    Trial {
        /// The trial.
        trial: usize,
        /// Its noise factor.
        noise: f64,
        /// Why.
        message: String,
    },
    /// A file could not be read or written.
    #[error("{}: {message}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// A CSV file is malformed.
    #[error("{}: {message}", path.display())]
    Csv {
        /// The file.
        path: PathBuf,
        /// What went wrong, with the line.
        message: String,
    },
    /// Shard outputs that do not make one study.
    #[error("merging: {0}")]
    Merge(String),
    /// A figure could not be drawn.
    #[error("figure {name}: {message}")]
    Figure {
        /// The figure's file stem.
        name: String,
        /// Why.
        message: String,
    },
}

impl StudyError {
    pub(crate) fn io(path: &std::path::Path, e: impl std::fmt::Display) -> StudyError {
        StudyError::Io {
            path: path.to_path_buf(),
            message: e.to_string(),
        }
    }
}
