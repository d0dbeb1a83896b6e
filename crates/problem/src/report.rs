//! The solver contract and what a solve reports.

use std::collections::BTreeMap;
use std::fmt;

use armcal_graph::{GraphError, Values};
use serde::Serialize;

use crate::{Consistency, Constraint, DataError, Dataset, Problem, System, UnknownId};

/// How a solve ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// The termination test was met.
    Converged,
    /// The iteration limit was reached first.
    MaxIterations,
    /// The iteration moved away from a solution (cost or step grew without bound).
    Diverged,
    /// A linear system was singular: some parameters are not determined by the data.
    NumericallySingular,
    /// The step criteria were met, but the misfit is far above the noise the scenario states
    /// (the χ² test of [`Consistency`](crate::Consistency)): the model or the data are wrong.
    Inconsistent,
}

impl From<armcal_lsq::LmStatus> for Status {
    /// The shared engine's status, one to one: a solve is `converged` only when one of the
    /// engine's convergence tests ended it (the χ² test may later make it `inconsistent`).
    fn from(status: armcal_lsq::LmStatus) -> Self {
        match status {
            armcal_lsq::LmStatus::Converged => Status::Converged,
            armcal_lsq::LmStatus::MaxIterations => Status::MaxIterations,
            armcal_lsq::LmStatus::Diverged => Status::Diverged,
            armcal_lsq::LmStatus::NumericallySingular => Status::NumericallySingular,
        }
    }
}

impl Status {
    /// Whether the estimate can be used.
    pub fn is_usable(self) -> bool {
        self == Status::Converged
    }
}

/// Why the solver stopped: which test, the measured value and its threshold.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Termination {
    /// The test, e.g. `rotation_step` (‖R(t+1) − R(t)‖), `max_iterations`.
    pub reason: String,
    /// The measured value.
    pub value: f64,
    /// The threshold it was compared with.
    pub threshold: f64,
}

impl Termination {
    /// The test `reason` ended the solve with `value` against `threshold`.
    ///
    /// ```
    /// let t = armcal_problem::Termination::new("rotation_step", 1e-13, 1e-12);
    /// assert_eq!(t.to_string(), "rotation_step: 1.000e-13 (threshold 1.000e-12)");
    /// ```
    pub fn new(reason: impl Into<String>, value: f64, threshold: f64) -> Self {
        Termination {
            reason: reason.into(),
            value,
            threshold,
        }
    }

    /// The termination of a direct method, which runs no test: reason `closed form`, value and
    /// threshold NaN (`null` in JSON).
    ///
    /// ```
    /// let t = armcal_problem::Termination::closed_form();
    /// assert_eq!(t.to_string(), "closed form");
    /// ```
    pub fn closed_form() -> Self {
        Termination {
            reason: "closed form".into(),
            value: f64::NAN,
            threshold: f64::NAN,
        }
    }
}

impl fmt::Display for Termination {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.value.is_nan() && self.threshold.is_nan() {
            return write!(f, "{}", self.reason);
        }
        write!(
            f,
            "{}: {:.3e} (threshold {:.3e})",
            self.reason, self.value, self.threshold
        )
    }
}

/// One iteration of an iterative solver.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Iteration {
    /// 1-based iteration number.
    pub iteration: usize,
    /// The size of the step that the termination test looks at.
    pub step: f64,
    /// The cost after the iteration, if the solver has one.
    pub cost: Option<f64>,
    /// Solver-specific quantities (e.g. `omega`, `delta_z`), by name.
    pub quantities: BTreeMap<String, Vec<f64>>,
}

/// Whether a direction is a rotation or a translation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum DirectionKind {
    /// A rotation about an axis.
    Rotation,
    /// A translation along an axis.
    Translation,
}

/// A direction of an unknown transform `parent_from_child`, in the child frame (the
/// right-perturbation tangent of `docs/conventions.md`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrameDirection {
    /// The unknown's child frame.
    pub frame: String,
    /// The unknown's parent frame.
    pub parent: String,
    /// Rotation or translation.
    pub kind: DirectionKind,
    /// A unit axis in the child frame.
    pub axis: [f64; 3],
}

/// A parameter direction the data cannot determine; it is left at its nominal value.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Unobservable {
    /// A name for the direction: `camera.rot_z` (rotation of `camera` about its own z axis),
    /// `camera.pos_z`, or with an explicit axis, `active.base.rot[0.00,0.00,1.00]`.
    pub parameter: String,
    /// What it means physically.
    pub description: String,
    /// The direction, when it is a direction of one unknown transform.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub direction: Option<FrameDirection>,
}

impl Unobservable {
    /// A direction of one unknown transform, named from its axis.
    pub fn along(
        frame: &str,
        parent: &str,
        kind: DirectionKind,
        axis: [f64; 3],
        description: impl Into<String>,
    ) -> Self {
        let prefix = match kind {
            DirectionKind::Rotation => "rot",
            DirectionKind::Translation => "pos",
        };
        let named = ["x", "y", "z"]
            .iter()
            .enumerate()
            .find(|(i, _)| (axis[*i].abs() - 1.0).abs() < 1e-9)
            .map(|(_, n)| format!("{frame}.{prefix}_{n}"));
        let parameter = named.unwrap_or_else(|| {
            format!(
                "{frame}.{prefix}[{:.3},{:.3},{:.3}]",
                axis[0], axis[1], axis[2]
            )
        });
        Unobservable {
            parameter,
            description: description.into(),
            direction: Some(FrameDirection {
                frame: frame.into(),
                parent: parent.into(),
                kind,
                axis,
            }),
        }
    }

    /// The rotation about and the translation along one axis of an unknown transform (in its
    /// child frame): what a measurement of a line along that axis (an optical axis, a laser
    /// beam) or motions all about that axis never determine.
    ///
    /// ```
    /// use armcal_problem::Unobservable;
    /// let [roll, depth] = Unobservable::about_and_along(
    ///     "camera",
    ///     "active.flange",
    ///     [0.0, 0.0, 1.0],
    ///     "a line has no roll",
    ///     "the depth is not measured",
    /// );
    /// assert_eq!((roll.parameter.as_str(), depth.parameter.as_str()), ("camera.rot_z", "camera.pos_z"));
    /// ```
    pub fn about_and_along(
        frame: &str,
        parent: &str,
        axis: [f64; 3],
        rotation: impl Into<String>,
        translation: impl Into<String>,
    ) -> [Unobservable; 2] {
        [
            Unobservable::along(frame, parent, DirectionKind::Rotation, axis, rotation),
            Unobservable::along(frame, parent, DirectionKind::Translation, axis, translation),
        ]
    }
}

/// What is left of the residuals at the solution.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ResidualStatistics {
    /// Number of residual rows (data and priors).
    pub rows: usize,
    /// The cost `½Σρ(‖r‖²)` at the start.
    pub initial_cost: f64,
    /// The cost at the end.
    pub final_cost: f64,
    /// Root mean square of the whitened data residuals (≈ 1 when the noise model is right).
    pub rms: f64,
}

impl ResidualStatistics {
    /// The statistics of one constraint's whitened residuals `r/σ` over `data`, from `init`
    /// to `values`, with its [`Weighting`](crate::Weighting): the cost `½Σρ(‖r/σ‖²)` (one
    /// term per row) at both, the RMS of the whitened residuals at `values`. For solvers that
    /// minimise something else (a closed form, an algebraic cost), so that their reports
    /// compare with least-squares ones.
    ///
    /// ```
    /// use armcal_problem::*;
    /// use std::any::Any;
    ///
    /// /// The height of `point` above the plane z = 0 of `plane`, σ = 1 mm.
    /// #[derive(Debug)]
    /// struct Height { plane: FrameId, point: FrameId }
    ///
    /// impl Constraint for Height {
    ///     fn kind(&self) -> &'static str { "height" }
    ///     fn residual_dim(&self) -> usize { 1 }
    ///     fn weighting(&self) -> Weighting { Weighting { sigma: 1e-3, loss: Loss::Trivial } }
    ///     fn check(&self, _: &System, _: &Dataset) -> Result<(), DataError> { Ok(()) }
    ///     fn residual(&self, s: &System, v: &Values, row: &Row, out: &mut [f64]) -> Result<(), GraphError> {
    ///         out[0] = s.graph.transform(self.plane, self.point, v, &row.sample)?.translation.vector.z;
    ///         Ok(())
    ///     }
    ///     fn simulate(&self, _: &System, _: &Values, _: &SimPlan, _: &mut dyn rand::RngCore) -> Result<SimOutput, SimError> {
    ///         Err(SimError::Structure("not simulated".into()))
    ///     }
    ///     fn as_any(&self) -> &dyn Any { self }
    /// }
    ///
    /// let mut b = FrameGraph::builder();
    /// b.frame("plane").frame("point").link("plane", "point", Link::Unknown(UnknownId(0)));
    /// let graph = b.build().unwrap();
    /// let c = Height { plane: graph.frame("plane").unwrap(), point: graph.frame("point").unwrap() };
    /// let at = |z: f64| Values {
    ///     unknowns: vec![armcal_geometry::Iso3::translation(0.0, 0.0, z)],
    ///     chains: vec![],
    /// };
    /// let system = System {
    ///     graph,
    ///     robots: vec![],
    ///     unknowns: vec![],
    ///     nominal: at(0.0),
    ///     kinematic_unknowns: vec![],
    /// };
    /// let row = Row {
    ///     block: 0,
    ///     line: 0,
    ///     sample: Sample { joints: vec![], measured: vec![] },
    ///     measurement: vec![],
    ///     source_line: 0,
    /// };
    /// let data = Dataset { rows: vec![row.clone(), row], source: None };
    /// // Two rows 2 mm off at the start, on the plane at the estimate: ½·2·(2 mm / 1 mm)² = 4.
    /// let stats = ResidualStatistics::of_constraint(&c, &system, &data, &at(2e-3), &at(0.0)).unwrap();
    /// assert_eq!(stats.rows, 2);
    /// assert!((stats.initial_cost - 4.0).abs() < 1e-9);
    /// assert_eq!((stats.final_cost, stats.rms), (0.0, 0.0));
    /// ```
    /// The statistics of every block of `problem` on `data`, each block on its own rows
    /// ([`ResidualStatistics::of_constraint`] summed).
    pub fn of_problem(
        problem: &Problem,
        data: &Dataset,
        init: &Values,
        values: &Values,
    ) -> Result<Self, GraphError> {
        let mut total = ResidualStatistics {
            rows: 0,
            initial_cost: 0.0,
            final_cost: 0.0,
            rms: 0.0,
        };
        let mut squares = 0.0;
        for (b, block) in problem.constraints.iter().enumerate() {
            let s = ResidualStatistics::of_constraint(
                block.as_ref(),
                &problem.system,
                &data.of_block(b),
                init,
                values,
            )?;
            total.rows += s.rows;
            total.initial_cost += s.initial_cost;
            total.final_cost += s.final_cost;
            squares += s.rms * s.rms * s.rows as f64;
        }
        total.rms = (squares / total.rows.max(1) as f64).sqrt();
        Ok(total)
    }

    /// The statistics of one constraint's rows: every row of `data` is taken as its.
    pub fn of_constraint<C: Constraint + ?Sized>(
        constraint: &C,
        system: &System,
        data: &Dataset,
        init: &Values,
        values: &Values,
    ) -> Result<Self, GraphError> {
        let w = constraint.weighting();
        let dim = constraint.residual_dim();
        let mut r = vec![0.0; dim];
        let mut cost = |v: &Values| -> Result<(f64, f64), GraphError> {
            let (mut cost, mut squares) = (0.0, 0.0);
            for row in &data.rows {
                constraint.residual(system, v, row, &mut r)?;
                let s: f64 = r.iter().map(|x| (x / w.sigma).powi(2)).sum();
                cost += 0.5 * w.loss.evaluate(s).0;
                squares += s;
            }
            Ok((cost, squares))
        };
        let (initial_cost, _) = cost(init)?;
        let (final_cost, squares) = cost(values)?;
        let rows = dim * data.rows.len();
        Ok(ResidualStatistics {
            rows,
            initial_cost,
            final_cost,
            rms: (squares / rows.max(1) as f64).sqrt(),
        })
    }
}

/// The outcome of a solve. Non-convergence is a [`Status`], not an error.
#[derive(Debug, Clone, PartialEq)]
pub struct SolveReport {
    /// The solver's registry name.
    pub solver: String,
    /// How the solve ended.
    pub status: Status,
    /// The termination test that ended it.
    pub termination: Termination,
    /// Iterations performed.
    pub iterations: usize,
    /// Per-iteration history.
    pub history: Vec<Iteration>,
    /// The estimate (unknowns and kinematics).
    pub values: Values,
    /// Directions the data cannot determine (kept at their nominal values).
    pub unobservable: Vec<Unobservable>,
    /// The final cost and the RMS of the whitened residuals, for solvers that minimise one.
    pub residuals: Option<ResidualStatistics>,
    /// One standard deviation per estimated coordinate (SI units), by name, when the solver
    /// computes a covariance: `active.base.rot_x`, `camera.pos_y`, `passive.link2.beta`.
    pub standard_deviations: Vec<(String, f64)>,
    /// Wall-clock time of the solve (s).
    pub elapsed_secs: f64,
    /// The χ² test of the misfit against the stated noise, for solvers that assess it.
    pub consistency: Option<Consistency>,
    /// For solvers that combine others' estimates: where each unknown's value came from,
    /// `(unknown, source)` (e.g. `("r2.base", "block r2_r0 (zhu2019 → lm)")`).
    pub provenance: Vec<(String, String)>,
}

impl SolveReport {
    /// Records the consistency test: a converged solve whose misfit is inconsistent with the
    /// stated noise becomes [`Status::Inconsistent`].
    pub fn assessed(mut self, consistency: Consistency) -> Self {
        if self.status == Status::Converged && !consistency.consistent {
            self.status = Status::Inconsistent;
        }
        self.consistency = Some(consistency);
        self
    }

    /// Rules out an estimate no system could have measured `data` with
    /// ([`Problem::implausible`](crate::Problem::implausible): a mirrored camera): a converged
    /// solve whose values a block finds implausible becomes [`Status::Inconsistent`], with the
    /// termination `implausible_estimate` (value: how many blocks object).
    pub fn ruled_out(mut self, problem: &crate::Problem, data: &crate::Dataset) -> Self {
        if self.status != Status::Converged {
            return self;
        }
        let reasons = problem.implausible(data, &self.values);
        if !reasons.is_empty() {
            self.status = Status::Inconsistent;
            self.termination = Termination::new("implausible_estimate", reasons.len() as f64, 0.0);
        }
        self
    }

    /// Tests the misfit in [`SolveReport::residuals`] — `Σρ(‖r/σ‖²)`, twice its final cost,
    /// over its rows — against `parameters` estimated coordinates. For solvers that minimise
    /// something else (closed forms, algebraic costs); a report without residual statistics
    /// is returned as it is.
    pub fn assessed_with(self, parameters: usize) -> Self {
        match self.residuals {
            Some(r) => {
                let test = Consistency::chi_square(2.0 * r.final_cost, r.rows, parameters);
                self.assessed(test)
            }
            None => self,
        }
    }
}

/// The coordinates a solver estimates for `unknowns`: six each, less the single directions of
/// them that `unobservable` names (held at their nominal values).
///
/// ```
/// use armcal_problem::*;
/// let mut b = FrameGraph::builder();
/// b.frame("flange").frame("camera").link("flange", "camera", Link::Unknown(UnknownId(0)));
/// let graph = b.build().unwrap();
/// let unknown = Unknown {
///     id: UnknownId(0),
///     frame: graph.frame("camera").unwrap(),
///     parent: graph.frame("flange").unwrap(),
///     name: "camera".into(),
///     parent_name: "flange".into(),
///     prior_sigma: None,
/// };
/// let system = System { graph, robots: vec![], unknowns: vec![unknown], nominal: Values::default(), kinematic_unknowns: vec![] };
/// let held = Unobservable::about_and_along("camera", "flange", [0.0, 0.0, 1.0], "roll", "depth");
/// assert_eq!(estimated_coordinates(&system, &[UnknownId(0)], &held), 4);
/// ```
pub fn estimated_coordinates(
    system: &System,
    unknowns: &[UnknownId],
    unobservable: &[Unobservable],
) -> usize {
    let held = unobservable
        .iter()
        .filter_map(|u| u.direction.as_ref())
        .filter(|d| {
            unknowns
                .iter()
                .any(|id| system.unknowns.get(id.0).is_some_and(|x| x.name == d.frame))
        })
        .count();
    (6 * unknowns.len()).saturating_sub(held)
}

/// A solver cannot handle a problem of this shape.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("solver `{solver}` cannot solve this problem: {reason}")]
pub struct Unsupported {
    /// The solver.
    pub solver: String,
    /// Why.
    pub reason: String,
}

/// A solve that could not start: malformed or insufficient input. Numerical trouble during
/// the solve is a [`Status`] instead.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SolveError {
    /// The problem has a shape the solver does not handle.
    #[error(transparent)]
    Unsupported(#[from] Unsupported),
    /// The data cannot support a calibration.
    #[error(transparent)]
    Data(#[from] DataError),
    /// The data are degenerate: these parameters cannot be determined.
    #[error("degenerate data ({reason}); unobservable: {}", unobservable.iter().map(|u| u.parameter.as_str()).collect::<Vec<_>>().join(", "))]
    Degenerate {
        /// What is wrong with the data.
        reason: String,
        /// The undetermined directions, by name.
        unobservable: Vec<Unobservable>,
    },
    /// Evaluating the graph failed.
    #[error(transparent)]
    Graph(#[from] GraphError),
}

/// A calibration method.
pub trait Solver: Send + Sync + fmt::Debug {
    /// The registry name.
    fn name(&self) -> &str;

    /// The name its reports carry ([`SolveReport::solver`]): the registry name, or a label
    /// that tells several entries of one solver apart (`lm (kinematics free)`).
    fn label(&self) -> String {
        self.name().to_string()
    }

    /// Whether the solver can handle this problem (specialised methods refuse others).
    fn supports(&self, problem: &Problem) -> Result<(), Unsupported>;

    /// Solves from `init`.
    fn solve(
        &self,
        problem: &Problem,
        data: &Dataset,
        init: &Values,
    ) -> Result<SolveReport, SolveError>;
}
