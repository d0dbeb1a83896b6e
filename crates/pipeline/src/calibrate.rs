//! Calibrating from a dataset and validating on another.

use armcal_metrics::{MismatchComparison, TransformError, truth_errors};
use armcal_problem::{Dataset, Problem, SolveReport, Solver, Values};

use crate::PipelineError;
use crate::verdict::{Verdict, verdict};

/// A calibration with its validation.
#[derive(Debug, Clone)]
pub struct Calibration {
    /// What the solver reports.
    pub report: SolveReport,
    /// The validation mismatch before and after, when a validation set was given.
    pub mismatch: Option<MismatchComparison>,
    /// Whether the answer can be trusted ([`crate::verdict`]).
    pub verdict: Verdict,
}

impl Calibration {
    /// The errors of the estimate against `truth` (simulation), for the parts the data
    /// determine.
    pub fn truth_errors(&self, problem: &Problem, truth: &Values) -> Vec<TransformError> {
        truth_errors(
            problem,
            &self.report.values,
            truth,
            &self.report.unobservable,
        )
    }
}

/// Runs `solver` on `data` from the problem's nominal values, judges the estimate (the
/// [`Verdict`]) and compares the validation mismatch before and after. A `converged` solve
/// whose estimate a block finds implausible (`Constraint::implausible`: a mirror solution) is
/// reported `inconsistent`, with the termination `implausible_estimate`.
pub fn calibrate(
    problem: &Problem,
    solver: &dyn Solver,
    data: &Dataset,
    validation: Option<&Dataset>,
) -> Result<Calibration, PipelineError> {
    let solve_error = |error: armcal_problem::SolveError| PipelineError::Solve {
        solver: solver.name().to_string(),
        data: data
            .source
            .as_deref()
            .map_or("simulated data".into(), |p| p.display().to_string()),
        error: Box::new(error),
    };
    solver
        .supports(problem)
        .map_err(|e| solve_error(e.into()))?;
    // Every solver's estimate is checked against what the residuals cannot see.
    let report = solver
        .solve(problem, data, &problem.system.nominal)
        .map_err(solve_error)?
        .ruled_out(problem, data);
    let mismatch = validation
        .map(|v| MismatchComparison::compute(problem, &report.values, v))
        .transpose()?;
    let verdict = verdict(problem, data, &report);
    Ok(Calibration {
        report,
        mismatch,
        verdict,
    })
}
