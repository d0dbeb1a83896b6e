//! The identification Jacobian of a problem on a dataset, its null space and covariance, at
//! any values: at the truth of a simulation, the Cramér–Rao bound of that pose set.

use armcal_graph::{UnknownId, Values};
use armcal_lsq::Information;
use armcal_problem::{Coverage, Dataset, Problem, SolveError};

use crate::model::Model;

/// The [`Information`] that `data` carry about the problem's unknowns at `values`: the same
/// parameter blocks, residual groups (whitened by each constraint's stated σ), gauge and held
/// directions as an `lm` solve, so that the coordinates are named as its covariance names
/// them (`active.base.rot_x`, …, `passive.kinematics` entries by parameter name). With
/// `kinematics` false, the kinematic unknowns count as known.
///
/// # Errors
/// [`SolveError::Data`] for data the problem rejects; [`SolveError::Degenerate`] when the
/// residuals cannot be evaluated or the rank analysis fails.
///
/// ```
/// use armcal_graph::Values;
/// use armcal_problem::{Dataset, Problem, SolveError};
///
/// /// The bound on the base-base position of a simulated pose set, per axis (m).
/// fn base_position_bound(problem: &Problem, data: &Dataset, truth: &Values) -> Result<Vec<Option<f64>>, SolveError> {
///     let info = armcal_lm::identification(problem, data, truth, true)?;
///     Ok(["pos_x", "pos_y", "pos_z"].iter().map(|c| info.sigma(&format!("active.base.{c}"))).collect())
/// }
/// ```
pub fn identification(
    problem: &Problem,
    data: &Dataset,
    values: &Values,
    kinematics: bool,
) -> Result<Information, SolveError> {
    problem.check(data)?;
    identification_unchecked(problem, data, values, kinematics)
}

/// [`identification`] without the data-sufficiency check ([`Problem::check`]): for pose sets
/// too small to calibrate from (two optical-axis lines), whose analysis then names the
/// directions they leave free. The rows must still fit the scenario (blocks, joints).
pub fn identification_unchecked(
    problem: &Problem,
    data: &Dataset,
    values: &Values,
    kinematics: bool,
) -> Result<Information, SolveError> {
    let gauges = Coverage::of(problem)?.gauges;
    let held: Vec<UnknownId> = gauges.iter().map(|g| g.held).collect();
    let degenerate = |reason: String| SolveError::Degenerate {
        reason,
        unobservable: vec![],
    };
    let (model, blocks) = Model::new(problem, data, values, kinematics, &held)
        .map_err(|e| degenerate(e.to_string()))?;
    armcal_lsq::information(
        &model,
        &blocks,
        armcal_lsq::LmSettings::default().null_space_tolerance,
    )
    .map_err(|e| degenerate(e.to_string()))
}
