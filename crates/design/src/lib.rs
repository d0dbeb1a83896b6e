//! Observability analysis and optimal pose selection.
//!
//! Before a day at the robots, two questions: how well will this pose set determine each
//! parameter, and which few poses out of many would determine them best?
//!
//! - [`Observability`] answers the first for any scenario and pose set (simulated or logged,
//!   every constraint kind, several blocks, kinematics included): the observability indices
//!   O1–O5, the D, A and E criteria, the predicted standard deviation of every parameter (the
//!   Cramér–Rao bound of that pose set for the scenario's stated noise) and the directions the
//!   data cannot fix, by name. It is computed from the public identification Jacobian
//!   ([`armcal_lm::identification`]), scaled as [`Scaling`] documents.
//! - [`Pool`] generates candidate poses under each constraint kind's feasibility rules;
//!   [`design`] chooses the best few by a [`Criterion`] (D, A, E, or c: one quantity's
//!   variance): exchange (Fedorov, DETMAX) from a greedy start, random starts and the rounded
//!   optimum of the convex relaxation ([`relaxation`]: second-order and power cones with
//!   clarabel), optionally choosing the optical axis's depths too.
//!
//! See `docs/pose-selection.md` for the indices, the criteria and when to use which.
//!
//! ```no_run
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let registry = armcal_problem::Registry::new(); // with the plugins the scenario uses
//! let scenario =
//!     armcal_scenario::load("scenarios/zhu2019_dual_reinovo.toml".as_ref(), &registry)?;
//! // How well do the scenario's own (simulated) poses determine each parameter?
//! let o = armcal_design::observe(&scenario, None)?;
//! print!("{}", armcal_design::observability_text(&o));
//! // The best 7 lines of 500 candidates by D, the depths chosen too.
//! let pool = armcal_design::Pool::generate(
//!     &scenario,
//!     &armcal_design::PoolSpec { candidates: 500, stops: None, seed: 2019 },
//! )?;
//! let spec = armcal_design::DesignSpec {
//!     criterion: "D".parse()?,
//!     select: Some(7),
//!     choose_stops: true,
//!     starts: armcal_design::DEFAULT_STARTS,
//!     seed: 2019,
//! };
//! let design = armcal_design::design(&pool, &spec)?;
//! armcal_scenario::write_dataset("poses.csv".as_ref(), &scenario.problem, &pool.dataset(&design.choice))?;
//! # Ok(()) }
//! ```

#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]

mod criterion;
mod exchange;
mod observability;
mod plan;
mod pool;
pub mod relaxation;
mod scaling;
mod select;

pub use criterion::{Criterion, Objective, Part, Quantity, linear, log_det, smallest_eigenvalue};
pub use observability::{Criteria, Indices, Observability, Predicted, Unobservable};
pub use plan::{Planned, comparison_text, observability_text, observe, plan};
pub use pool::{Line, Pool, PoolSpec};
pub use scaling::{Scaling, is_angle};
pub use select::{Choice, Design, DesignSpec, MAX_RELAXATION_DIM, RelaxationReport, design};

/// Random starts of the exchange besides the greedy one and the relaxation's.
pub const DEFAULT_STARTS: usize = 4;

/// Why an analysis or a design failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum DesignError {
    /// Bad settings (a criterion, a count).
    #[error("{0}")]
    Input(String),
    /// The scenario has no `[simulation]` table to generate poses from.
    #[error("{0}: no [simulation] table: nothing says how to generate candidate poses")]
    NoSimulation(String),
    /// Generating the candidates failed.
    #[error("generating candidates: {0}")]
    Candidates(String),
    /// No choice of the asked size determines every free coordinate.
    #[error(
        "no choice of {select:?} lines per block from these candidates determines every parameter: \
         the best leaves free a combination of {}; select more lines or widen the candidates",
        free.join(", ")
    )]
    Undetermined {
        /// Lines per block asked for.
        select: Vec<usize>,
        /// The coordinates of the best choice's free direction.
        free: Vec<String>,
    },
    /// The identification analysis failed.
    #[error("observability analysis: {0}")]
    Analysis(String),
}
