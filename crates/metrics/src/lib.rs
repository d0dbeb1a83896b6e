//! Accuracy metrics.
//!
//! - The validation mismatch of eqs. (39)–(42): for every validation row, the size of each
//!   constraint's residual as a physical distance (for the optical axis, the distance of the
//!   feature point from the camera's axis), before calibration (nominal values) and after.
//! - Errors of every estimated transform against the truth, when the truth is known
//!   (simulation). For a partly observable transform only its observable parts are compared:
//!   the direction of an axis it cannot rotate about, the position across an axis it cannot
//!   move along.

use armcal_geometry::{Vector3, so3};
use armcal_graph::{GraphError, Values};
use armcal_problem::{Dataset, DirectionKind, Problem, Unobservable};
use serde::Serialize;

/// Statistics of a set of mismatches (m).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Summary {
    /// Number of values.
    pub count: usize,
    /// Mean.
    pub mean: f64,
    /// Maximum.
    pub max: f64,
    /// Root mean square.
    pub rms: f64,
}

impl Summary {
    /// Summarises values; all zero for an empty slice.
    ///
    /// ```
    /// let s = armcal_metrics::Summary::of(&[1.0, 2.0, 3.0]);
    /// assert_eq!((s.mean, s.max, s.count), (2.0, 3.0, 3));
    /// ```
    pub fn of(values: &[f64]) -> Summary {
        if values.is_empty() {
            return Summary {
                count: 0,
                mean: 0.0,
                max: 0.0,
                rms: 0.0,
            };
        }
        let n = values.len() as f64;
        Summary {
            count: values.len(),
            mean: values.iter().sum::<f64>() / n,
            max: values.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            rms: (values.iter().map(|v| v * v).sum::<f64>() / n).sqrt(),
        }
    }
}

/// The mismatch of every row under every constraint (m), in row order.
pub fn mismatches(
    problem: &Problem,
    values: &Values,
    data: &Dataset,
) -> Result<Vec<f64>, GraphError> {
    let mut out = Vec::with_capacity(data.rows.len() * problem.constraints.len());
    for c in &problem.constraints {
        for row in &data.rows {
            out.push(c.mismatch(&problem.system, values, row)?);
        }
    }
    Ok(out)
}

/// Mismatch before (nominal values) and after (estimate) calibration, on a validation set.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MismatchComparison {
    /// With the nominal values (`e_b`, eq. 39).
    pub before: Summary,
    /// With the estimate (`e_a`, eq. 42).
    pub after: Summary,
}

impl MismatchComparison {
    /// Computes both.
    pub fn compute(
        problem: &Problem,
        estimate: &Values,
        validation: &Dataset,
    ) -> Result<Self, GraphError> {
        Ok(MismatchComparison {
            before: Summary::of(&mismatches(problem, &problem.system.nominal, validation)?),
            after: Summary::of(&mismatches(problem, estimate, validation)?),
        })
    }

    /// The reduction of the mean, in percent.
    pub fn mean_reduction_percent(&self) -> f64 {
        100.0 * (1.0 - self.after.mean / self.before.mean)
    }
}

/// The error of one estimated transform against the truth (SI units). Fields that the data
/// cannot determine are `None`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TransformError {
    /// The unknown's child frame.
    pub frame: String,
    /// Its parent frame.
    pub parent: String,
    /// Geodesic rotation error (rad), when the whole rotation is observable.
    pub rot_rad: Option<f64>,
    /// Position error (m), when the whole position is observable.
    pub pos_m: Option<f64>,
    /// Angle between the estimated and true direction of the axis the rotation cannot turn
    /// about (rad).
    pub axis_rad: Option<f64>,
    /// Position error across the axis the position cannot move along (m).
    pub perp_m: Option<f64>,
}

/// Errors of every unknown transform of `estimate` against `truth`.
pub fn truth_errors(
    problem: &Problem,
    estimate: &Values,
    truth: &Values,
    unobservable: &[Unobservable],
) -> Vec<TransformError> {
    problem
        .system
        .unknowns
        .iter()
        .map(|u| {
            let (est, tru) = (estimate.unknowns[u.id.0], truth.unknowns[u.id.0]);
            let mut e = TransformError {
                frame: u.name.clone(),
                parent: u.parent_name.clone(),
                rot_rad: Some(so3::angle_between(
                    &est.rotation.to_rotation_matrix(),
                    &tru.rotation.to_rotation_matrix(),
                )),
                pos_m: Some((est.translation.vector - tru.translation.vector).norm()),
                axis_rad: None,
                perp_m: None,
            };
            let dirs: Vec<_> = unobservable
                .iter()
                .filter_map(|x| x.direction.as_ref())
                .filter(|d| d.frame == u.name)
                .collect();
            let rotations = dirs
                .iter()
                .filter(|d| d.kind == DirectionKind::Rotation)
                .count();
            for d in dirs {
                let axis = Vector3::from(d.axis);
                match d.kind {
                    // A point frame (no observable rotation at all) has no rotation to compare.
                    DirectionKind::Rotation if rotations > 1 => e.rot_rad = None,
                    DirectionKind::Rotation => {
                        let (a, b) = (est.rotation * axis, tru.rotation * axis);
                        e.rot_rad = None;
                        e.axis_rad = Some(a.cross(&b).norm().atan2(a.dot(&b)));
                    }
                    DirectionKind::Translation => {
                        let along = (tru.rotation * axis).normalize();
                        let diff = est.translation.vector - tru.translation.vector;
                        e.pos_m = None;
                        e.perp_m = Some((diff - along * diff.dot(&along)).norm());
                    }
                }
            }
            e
        })
        .collect()
}
