//! The calibration pipeline as a library: what `armcal run`, `simulate` and `calibrate` do,
//! for the CLI, the tests and study runners alike.
//!
//! - [`simulate`] / [`simulate_blocks`]: a scenario's data collection, every block from a
//!   random stream of its own ([`block_stream`]);
//! - [`calibrate`]: a solver on a dataset, validated on another ([`Calibration`]);
//! - [`solver_for`]: a solver the scenario lists, or a registered one with its defaults;
//!   [`solvers_for`]: every one it lists, or the one named (what `run` and `calibrate` compare);
//! - [`verdict`]: whether an answer can be trusted (the χ² test, the conditioning, the
//!   weakly determined parameters, the worst rows), first in every report;
//! - [`changes`]: each unknown's change from nominal in the paper's parameterisation (the
//!   ω/Δz of Tables 3–4);
//! - [`calibrate_json`] / [`run_json`]: the JSON report (`docs/cli.md`); [`without_timings`]
//!   makes it comparable byte for byte.
//!
//! The pipeline names no plugin: it takes a loaded [`Scenario`](armcal_scenario::Scenario)
//! built through whatever registry the caller has.

#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]

mod calibrate;
mod change;
mod report;
mod simulate;
mod solvers;
mod verdict;

use std::path::PathBuf;

pub use calibrate::{Calibration, calibrate};
pub use change::{Change, UnknownChange, changes};
pub use report::{calibrate_json, run_json, truth_errors_json, without_timings};
pub use simulate::{
    Simulated, block_stream, candidates, replay, simulate, simulate_blocks, simulate_design,
    simulate_plans,
};
pub use solvers::{SolverRef, solver_for, solvers_for};
pub use verdict::{
    DOWNWEIGHTED, Verdict, VerdictKind, WEAK_CONDITION, WORST_ROWS, WeakParameter, WorstRow,
    verdict,
};

/// Why a pipeline step failed. Messages name the scenario file, the block or the solver.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PipelineError {
    /// Simulation was asked of a scenario without a `[simulation]` table.
    #[error(
        "{}: the scenario has neither [data] nor [simulation]; use `armcal calibrate --data FILE`",
        path.display()
    )]
    NoSimulation {
        /// The scenario file.
        path: PathBuf,
    },
    /// A block's simulation failed.
    #[error("simulating block `{block}`, {label} ({purpose}): {error}")]
    Simulation {
        /// The block's name.
        block: String,
        /// Its constraint's label.
        label: String,
        /// `measurements` or `validation`.
        purpose: String,
        /// What went wrong.
        error: Box<armcal_problem::SimError>,
    },
    /// A solver refused the problem or its data.
    #[error("solver `{solver}` on {data}: {error}")]
    Solve {
        /// The solver.
        solver: String,
        /// The data file, or `simulated data`.
        data: String,
        /// What went wrong.
        error: Box<armcal_problem::SolveError>,
    },
    /// No solver was named and the scenario lists none.
    #[error("{}: the scenario lists no [[solvers]]", path.display())]
    NoSolver {
        /// The scenario file.
        path: PathBuf,
    },
    /// A name that is neither a `[[solvers]]` entry's name or label nor a registered solver.
    #[error(
        "{}: no solver `{name}`: the scenario's [[solvers]] entries are {} (by name or label), the registered solvers {}",
        path.display(),
        quoted(entries),
        quoted(registered)
    )]
    UnknownSolver {
        /// The scenario file.
        path: PathBuf,
        /// The name asked for.
        name: String,
        /// The labels of the scenario's entries (a label is the name unless set).
        entries: Vec<String>,
        /// The registered solvers.
        registered: Vec<String>,
    },
    /// A registered solver does not build with its defaults.
    #[error("solver `{name}`: {reason}")]
    Solver {
        /// The name asked for.
        name: String,
        /// Why it is not available.
        reason: String,
    },
    /// The validation set could not be evaluated.
    #[error("validation: {0}")]
    Metrics(#[from] armcal_metrics::MetricsError),
}

/// `` `a`, `b` `` (or `none`), for messages.
fn quoted(names: &[String]) -> String {
    if names.is_empty() {
        return "none".into();
    }
    names
        .iter()
        .map(|n| format!("`{n}`"))
        .collect::<Vec<_>>()
        .join(", ")
}
