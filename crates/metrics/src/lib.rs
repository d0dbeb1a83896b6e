//! Accuracy metrics.
//!
//! - The validation mismatch of eqs. (39)–(42): for every validation row, the size of each
//!   constraint's residual as a physical distance (for the optical axis, the distance of the
//!   feature point from the camera's axis), before calibration (nominal values) and after.
//! - Errors of every estimated transform against the truth, when the truth is known
//!   (simulation). For a partly observable transform only its observable parts are compared:
//!   the direction of an axis it cannot rotate about, the position across an axis it cannot
//!   move along.

#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]

use armcal_geometry::{Iso3, Vector3, so3};
use armcal_graph::{FrameId, GraphError, Sample, Values};
use armcal_problem::{Coverage, Dataset, DirectionKind, Problem, Unobservable};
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

/// A validation set that the metrics cannot evaluate.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum MetricsError {
    /// Evaluating a row failed.
    #[error(transparent)]
    Graph(#[from] GraphError),
    /// A row of a block the problem does not have.
    #[error("{location}: the row belongs to block #{block}, but the problem has {blocks}")]
    NoSuchBlock {
        /// Where the row came from.
        location: String,
        /// Its block index.
        block: usize,
        /// The number of blocks.
        blocks: usize,
    },
}

/// The mismatch of every row under its own block's constraint (m), in row order.
pub fn mismatches(
    problem: &Problem,
    values: &Values,
    data: &Dataset,
) -> Result<Vec<f64>, MetricsError> {
    data.rows
        .iter()
        .enumerate()
        .map(|(i, row)| {
            let block =
                problem
                    .constraints
                    .get(row.block)
                    .ok_or_else(|| MetricsError::NoSuchBlock {
                        location: data.locate(i),
                        block: row.block,
                        blocks: problem.constraints.len(),
                    })?;
            Ok(block.mismatch(&problem.system, values, row)?)
        })
        .collect()
}

/// One block's mismatch before and after calibration.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BlockMismatch {
    /// The block's name.
    pub block: String,
    /// What its mismatch measures ([`Constraint::mismatch_meaning`](armcal_problem::Constraint::mismatch_meaning)).
    pub meaning: String,
    /// With the nominal values.
    pub before: Summary,
    /// With the estimate.
    pub after: Summary,
}

/// Mismatch before (nominal values) and after (estimate) calibration, on a validation set.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MismatchComparison {
    /// With the nominal values (`e_b`, eq. 39), over every row.
    pub before: Summary,
    /// With the estimate (`e_a`, eq. 42), over every row.
    pub after: Summary,
    /// Per block, in the problem's order (blocks without validation rows are left out).
    pub blocks: Vec<BlockMismatch>,
}

impl MismatchComparison {
    /// Computes both, over all rows and per block.
    pub fn compute(
        problem: &Problem,
        estimate: &Values,
        validation: &Dataset,
    ) -> Result<Self, MetricsError> {
        let before = mismatches(problem, &problem.system.nominal, validation)?;
        let after = mismatches(problem, estimate, validation)?;
        let blocks = problem
            .constraints
            .iter()
            .enumerate()
            .filter_map(|(b, block)| {
                let of = |all: &[f64]| -> Vec<f64> {
                    validation
                        .rows
                        .iter()
                        .zip(all)
                        .filter(|(r, _)| r.block == b)
                        .map(|(_, m)| *m)
                        .collect()
                };
                let (b_before, b_after) = (of(&before), of(&after));
                (!b_before.is_empty()).then(|| BlockMismatch {
                    block: block.name.clone(),
                    meaning: block.mismatch_meaning(),
                    before: Summary::of(&b_before),
                    after: Summary::of(&b_after),
                })
            })
            .collect();
        Ok(MismatchComparison {
            before: Summary::of(&before),
            after: Summary::of(&after),
            blocks,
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
    /// What the entry is the error of.
    pub subject: Subject,
}

/// What a [`TransformError`] is the error of.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Subject {
    /// An unknown transform's estimate.
    Estimate,
    /// An unknown held at its initial value for the gauge: not an estimate, every error field
    /// is `None`.
    HeldForGauge,
    /// A combination the data fix in place of a gauge's held unknown, `parent_from_frame`
    /// (e.g. `r0.base_from_r1.base` when `r0.base` is held).
    Combination,
}

impl TransformError {
    /// How reports name the entry: the unknown's frame, or `<parent>_from_<frame>` for a
    /// combination (so that it does not clash with the unknown of the same frame).
    pub fn name(&self) -> String {
        match self.subject {
            Subject::Combination => format!("{}_from_{}", self.parent, self.frame),
            Subject::Estimate | Subject::HeldForGauge => self.frame.clone(),
        }
    }

    /// The whole rotation and position error of `estimate` against `truth`.
    fn between(
        frame: &str,
        parent: &str,
        estimate: &Iso3,
        truth: &Iso3,
        subject: Subject,
    ) -> TransformError {
        TransformError {
            frame: frame.to_string(),
            parent: parent.to_string(),
            rot_rad: Some(so3::angle_between(
                &estimate.rotation.to_rotation_matrix(),
                &truth.rotation.to_rotation_matrix(),
            )),
            pos_m: Some((estimate.translation.vector - truth.translation.vector).norm()),
            axis_rad: None,
            perp_m: None,
            subject,
        }
    }
}

/// Errors of every unknown transform of `estimate` against `truth`. An unknown held for the
/// gauge ([`armcal_problem::Gauge`]) is not an estimate: its fields are `None`, and the
/// composites the blocks determine instead get an entry each (`frame` the composite's end,
/// `parent` its start).
pub fn truth_errors(
    problem: &Problem,
    estimate: &Values,
    truth: &Values,
    unobservable: &[Unobservable],
) -> Vec<TransformError> {
    let gauges = Coverage::of(problem).map(|c| c.gauges).unwrap_or_default();
    let held: Vec<_> = gauges.iter().map(|g| g.held).collect();
    let mut out: Vec<TransformError> = problem
        .system
        .unknowns
        .iter()
        .map(|u| {
            if held.contains(&u.id) {
                return TransformError {
                    frame: u.name.clone(),
                    parent: u.parent_name.clone(),
                    rot_rad: None,
                    pos_m: None,
                    axis_rad: None,
                    perp_m: None,
                    subject: Subject::HeldForGauge,
                };
            }
            let (est, tru) = (estimate.unknowns[u.id.0], truth.unknowns[u.id.0]);
            let mut e =
                TransformError::between(&u.name, &u.parent_name, &est, &tru, Subject::Estimate);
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
        .collect();
    let graph = &problem.system.graph;
    let mut composites: Vec<(FrameId, FrameId)> = gauges
        .iter()
        .flat_map(|g| g.determined.iter().copied())
        .collect();
    composites.dedup();
    for (from, to) in composites {
        let at = |v: &Values| graph.transform(from, to, v, &Sample::default()).ok();
        if let (Some(est), Some(tru)) = (at(estimate), at(truth)) {
            out.push(TransformError::between(
                graph.name(to),
                graph.name(from),
                &est,
                &tru,
                Subject::Combination,
            ));
        }
    }
    out
}
