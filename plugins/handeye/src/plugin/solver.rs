//! The closed-form solvers as scenario solvers: `tsai`, `park`, `daniilidis` (accept `axxb`)
//! and `shah`, `li` (accept `axyb`).
//!
//! Each finds the hand-eye loop in the frame graph ([`Layout`]), forms `A_i` (the moving
//! robot's `base_from_flange` at each stop, on the `init` kinematics) and `M_i` (the measured
//! pose as `mounted_from_other`: `T_camera_target` when the camera rides on the moving robot,
//! `T_target_camera` when the target does), runs its closed form, and stores the composites it
//! estimates — `X = flange_from_mounted`, `Y = base_from_other` — on the single unknown link of
//! each path with `FrameGraph::solve_unknown`.

use std::time::Instant;

use armcal_geometry::{Iso3, Matrix3, Vector3, so3};
use armcal_graph::{Link, Sample, UnknownId, Values};
use armcal_problem::{
    BuildContext, DataError, Dataset, GraphError, Iteration, Problem, ResidualStatistics, Robot,
    Row, SolveError, SolveReport, Solver, SolverKind, SpecError, Status, Termination, Unobservable,
    Unsupported, estimated_coordinates,
};
use nalgebra::{Translation3, UnitQuaternion};
use serde::Deserialize;

use super::constraint::{Formulation, PoseLoop};
use super::{AXXB, AXYB};
use crate::{HandEyeError, axxb, axyb};

/// A closed-form method.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Method {
    /// Tsai & Lenz (1989), AX = XB.
    Tsai,
    /// Park & Martin (1994), AX = XB.
    Park,
    /// Daniilidis (1999), dual quaternions, AX = XB.
    Daniilidis,
    /// Shah (2013), Kronecker product, AX = YB.
    Shah,
    /// Li, Wang & Wu (2010), Kronecker product with the translations, AX = YB.
    Li,
}

impl Method {
    /// Every registered method.
    pub(crate) const ALL: [Method; 5] = [
        Method::Tsai,
        Method::Park,
        Method::Daniilidis,
        Method::Shah,
        Method::Li,
    ];

    fn name(self) -> &'static str {
        match self {
            Method::Tsai => "tsai",
            Method::Park => "park",
            Method::Daniilidis => "daniilidis",
            Method::Shah => "shah",
            Method::Li => "li",
        }
    }

    fn summary(self) -> &'static str {
        match self {
            Method::Tsai => {
                "AX = XB closed form from modified Rodrigues vectors (Tsai & Lenz 1989)"
            }
            Method::Park => "AX = XB closed form on the rotation logarithms (Park & Martin 1994)",
            Method::Daniilidis => "AX = XB closed form with dual quaternions (Daniilidis 1999)",
            Method::Shah => "AX = YB closed form by Kronecker product (Shah 2013)",
            Method::Li => {
                "AX = YB closed form, rotations and translations in one Kronecker system (Li, Wang & Wu 2010)"
            }
        }
    }

    fn formulation(self) -> Formulation {
        match self {
            Method::Tsai | Method::Park | Method::Daniilidis => Formulation::Axxb,
            Method::Shah | Method::Li => Formulation::Axyb,
        }
    }

    /// `(X, Y)` from `A_i = base_from_flange` and `M_i = mounted_from_other`
    /// ([`PoseLoop::mounted_from_other`]).
    ///
    /// AX = XB (`axxb.rs`) takes the absolute poses and forms the motions
    /// `A_{i+1}⁻¹·A_i·X = X·M_{i+1}·M_i⁻¹` itself; it does not estimate `Y`, which is then
    /// [`world_side`]. AX = YB (`axyb.rs`) takes `A_i·X = Y·B_i` with `B_i = M_i⁻¹`
    /// (`other_from_mounted`).
    fn solve(self, a: &[Iso3], m: &[Iso3]) -> Result<(Iso3, Iso3), Failure> {
        let failed = |e: HandEyeError| closed_form_error(self, e, a, m);
        let axxb = |f: fn(&[Iso3], &[Iso3]) -> Result<Iso3, HandEyeError>| {
            let x = f(a, m).map_err(failed)?;
            Ok((x, world_side(a, m, &x)?))
        };
        match self {
            Method::Tsai => axxb(axxb::tsai),
            Method::Park => axxb(axxb::park),
            Method::Daniilidis => axxb(axxb::daniilidis),
            Method::Shah | Method::Li => {
                let b: Vec<Iso3> = m.iter().map(Iso3::inverse).collect();
                let f = if self == Method::Shah {
                    axyb::shah
                } else {
                    axyb::li
                };
                f(a, &b).map_err(failed)
            }
        }
    }
}

/// `Y = base_from_other` given `X`: the chordal-L2 mean over the stops of `Y_i = A_i·X·M_i`
/// (the rotation matrices averaged and projected onto SO(3), which minimises
/// `Σ‖R_Y − R_{Y_i}‖_F²`; the translations averaged): (AXXB-3) of `docs/constraints/axxb.md`.
fn world_side(a: &[Iso3], m: &[Iso3], x: &Iso3) -> Result<Iso3, SolveError> {
    let mut r = Matrix3::zeros();
    let mut t = Vector3::zeros();
    for (ai, mi) in a.iter().zip(m) {
        let y = ai * x * mi;
        r += y.rotation.to_rotation_matrix().into_inner();
        t += y.translation.vector;
    }
    let n = a.len().max(1) as f64;
    let rotation = so3::project_to_rotation(&(r / n)).ok_or_else(|| SolveError::Degenerate {
        reason: "the stops' world-side poses A_i·X·M_i disagree so much that their mean rotation is undefined".into(),
        unobservable: vec![],
    })?;
    Ok(Iso3::from_parts(
        Translation3::from(t / n),
        UnitQuaternion::from_rotation_matrix(&rotation),
    ))
}

/// Why a closed form gave no estimate.
enum Failure {
    /// Unusable input.
    Error(SolveError),
    /// Degenerate motions: the common rotation axis in the mounted frame (the camera's, or
    /// the target's eye-to-hand), if any motion rotates.
    Degenerate {
        reason: String,
        axis: Option<Vector3<f64>>,
    },
}

impl From<SolveError> for Failure {
    fn from(e: SolveError) -> Self {
        Failure::Error(e)
    }
}

/// A closed form's refusal. For degenerate motions the common axis is that of the motions `B`
/// of the mounted frame (`R_A = R_X·R_B·R_Xᵀ`: its axis is `R_Xᵀ` times the flange-side one).
fn closed_form_error(method: Method, e: HandEyeError, a: &[Iso3], m: &[Iso3]) -> Failure {
    match e {
        HandEyeError::TooFewPoses { needed, got, .. } => {
            Failure::Error(SolveError::Data(DataError::TooFew {
                what: format!("stops for `{}`", method.name()),
                needed,
                got,
            }))
        }
        HandEyeError::Degenerate(reason) => Failure::Degenerate {
            reason: format!("{}: {reason}", method.name()),
            axis: common_axis(a, m),
        },
        other => Failure::Error(SolveError::Degenerate {
            reason: format!("{}: {other}", method.name()),
            unobservable: vec![],
        }),
    }
}

/// The rotation axis of the largest motion of the mounted frame (in that frame), if any motion
/// rotates.
fn common_axis(a: &[Iso3], m: &[Iso3]) -> Option<Vector3<f64>> {
    axxb::motions(a, m)
        .into_iter()
        .map(|(_, b)| b.rotation)
        .max_by(|p, q| p.angle().total_cmp(&q.angle()))
        .and_then(|r| r.axis())
        .map(|axis| axis.into_inner())
}

/// Where the hand-eye loop lies in the graph.
struct Layout<'a> {
    constraint: &'a PoseLoop,
    /// The moving robot (the hand).
    robot: &'a Robot,
    /// The single unknown on `flange → mounted` (none: `X` is known).
    x: Option<UnknownId>,
    /// The unknowns on `base → other`.
    y: Vec<UnknownId>,
}

impl<'a> Layout<'a> {
    fn find(problem: &'a Problem, method: Method) -> Result<Self, Unsupported> {
        let refuse = |reason: String| Unsupported {
            solver: method.name().into(),
            reason,
        };
        let wanted = method.formulation().kind();
        let kinds: Vec<&str> = problem.constraints.iter().map(|c| c.kind()).collect();
        let [only] = problem.constraints.as_slice() else {
            return Err(refuse(format!(
                "it handles exactly one constraint block, of type `{wanted}`; the problem has {} ({})",
                kinds.len(),
                kinds.join(", ")
            )));
        };
        let constraint = only
            .as_any()
            .downcast_ref::<PoseLoop>()
            .filter(|c| c.formulation == method.formulation())
            .ok_or_else(|| {
                refuse(format!(
                    "it accepts `{wanted}` constraints; this problem's is `{}`",
                    only.kind()
                ))
            })?;
        let system = &problem.system;
        let graph = &system.graph;
        let robot = &system.robots[constraint.robot.0];
        let on_loop: Vec<_> = std::iter::once(constraint.robot)
            .chain(constraint.still.iter().copied())
            .collect();
        let freed: Vec<&str> = system
            .kinematic_unknowns
            .iter()
            .filter(|k| on_loop.contains(&k.robot))
            .map(|k| k.name.as_str())
            .collect();
        if !freed.is_empty() {
            return Err(refuse(format!(
                "the closed forms take the robots' kinematics as known, but the scenario frees {} kinematic parameters \
                 ({}{}) in [[robots.calibrate]]; use lm",
                freed.len(),
                freed.iter().take(3).copied().collect::<Vec<_>>().join(", "),
                if freed.len() > 3 { ", …" } else { "" }
            )));
        }
        let ((flange, mounted), (base, other)) = constraint.ends(system);
        let unknowns = |from, to| {
            graph
                .unknowns_on_path(from, to)
                .map_err(|e: GraphError| refuse(e.to_string()))
        };
        let x = unknowns(flange, mounted)?;
        if x.len() > 1 {
            return Err(refuse(format!(
                "the path {} → {} crosses {} unknowns ({}); the closed form estimates their product X only",
                graph.name(flange),
                graph.name(mounted),
                x.len(),
                names(problem, &x)
            )));
        }
        let y = unknowns(base, other)?;
        if x.is_empty() && y.is_empty() {
            return Err(refuse(format!(
                "no unknown transform on the loop {} → {}: nothing to estimate",
                constraint.camera_name, constraint.target_name
            )));
        }
        let measured = graph
            .path(constraint.camera, constraint.target)
            .map_err(|e| refuse(e.to_string()))?
            .steps
            .iter()
            .find(|s| matches!(graph.edge(s.edge).2, Link::Measured(_)))
            .map(|s| graph.edge(s.edge));
        if let Some((p, c, _)) = measured {
            return Err(refuse(format!(
                "the link {} → {} is measured per stop: the loop is not a fixed AX = XB / AX = YB",
                graph.name(p),
                graph.name(c)
            )));
        }
        Ok(Layout {
            constraint,
            robot,
            x: x.first().copied(),
            y,
        })
    }
}

fn names(problem: &Problem, ids: &[UnknownId]) -> String {
    ids.iter()
        .map(|id| problem.system.unknowns[id.0].name.as_str())
        .collect::<Vec<_>>()
        .join(", ")
}

/// The first row's sample with every robot that holds still at its mean logged joints: the
/// target side the closed form's `Y` belongs to.
fn still_sample(data: &Dataset, constraint: &PoseLoop) -> Sample {
    let mut sample = data.rows[0].sample.clone();
    let n = data.rows.len() as f64;
    for r in &constraint.still {
        let Some(first) = sample.joints.get_mut(r.0) else {
            continue;
        };
        for (j, q) in first.iter_mut().enumerate() {
            let logged = |row: &Row| row.sample.joints.get(r.0).and_then(|v| v.get(j)).copied();
            *q = data
                .rows
                .iter()
                .map(|row| logged(row).unwrap_or(*q))
                .sum::<f64>()
                / n;
        }
    }
    sample
}

/// One closed-form solver.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ClosedForm {
    method: Method,
}

impl Solver for ClosedForm {
    fn name(&self) -> &str {
        self.method.name()
    }

    fn supports(&self, problem: &Problem) -> Result<(), Unsupported> {
        Layout::find(problem, self.method).map(|_| ())
    }

    fn solve(
        &self,
        problem: &Problem,
        data: &Dataset,
        init: &Values,
    ) -> Result<SolveReport, SolveError> {
        let started = Instant::now();
        let layout = Layout::find(problem, self.method)?;
        let c = layout.constraint;
        let system = &problem.system;
        let graph = &system.graph;
        // One block (the layout refuses more): every row is its.
        problem.check(data)?;
        let robot = layout.robot;
        let a: Vec<Iso3> = data
            .rows
            .iter()
            .map(|row| graph.transform(robot.base, robot.flange, init, &row.sample))
            .collect::<Result<_, _>>()?;
        let m: Vec<Iso3> = (0..data.rows.len())
            .map(|i| c.mounted_from_other(data, i))
            .collect::<Result<_, _>>()?;
        let (x, y) = self
            .method
            .solve(&a, &m)
            .map_err(|e| solve_error(e, problem, &layout, data, init))?;

        let ((flange, mounted), (base, other)) = c.ends(system);
        let mut values = init.clone();
        if layout.x.is_some() {
            if let Some((id, v)) =
                graph.solve_unknown(flange, mounted, init, &data.rows[0].sample, &x)?
            {
                values.unknowns[id.0] = v;
            }
        }
        if layout.y.len() == 1 {
            if let Some((id, v)) =
                graph.solve_unknown(base, other, init, &still_sample(data, c), &y)?
            {
                values.unknowns[id.0] = v;
            }
        }

        let mut unobservable = c.structural(
            system,
            "; the closed form keeps them at their initial values (lm estimates the composite)",
        );
        let on_loop: Vec<UnknownId> = layout
            .x
            .iter()
            .copied()
            .chain(layout.y.iter().copied())
            .collect();
        for u in system.unknowns.iter().filter(|u| !on_loop.contains(&u.id)) {
            unobservable.push(Unobservable {
                parameter: format!("{} (kept at its initial value)", u.name),
                description: format!(
                    "the transform {} → {} is not on the loop {} → {}: these data do not see it",
                    u.parent_name, u.name, c.camera_name, c.target_name
                ),
                direction: None,
            });
        }
        let residuals = ResidualStatistics::of_constraint(c, system, data, init, &values)?;
        let report = SolveReport {
            solver: self.method.name().into(),
            status: Status::Converged,
            termination: Termination::closed_form(),
            iterations: 1,
            history: vec![Iteration {
                iteration: 1,
                step: 0.0,
                cost: Some(residuals.final_cost),
                quantities: Default::default(),
            }],
            values,
            unobservable,
            residuals: Some(residuals),
            standard_deviations: Vec::new(),
            elapsed_secs: started.elapsed().as_secs_f64(),
            consistency: None,
            provenance: Vec::new(),
        };
        let parameters = estimated_coordinates(system, &on_loop, &report.unobservable);
        Ok(report.assessed_with(parameters))
    }
}

/// A closed form's failure as a solve error; degenerate directions are named after the
/// scenario's hand-eye unknown, in its child frame (which may sit above the mounted end).
fn solve_error(
    failure: Failure,
    problem: &Problem,
    layout: &Layout<'_>,
    data: &Dataset,
    init: &Values,
) -> SolveError {
    let (reason, axis) = match failure {
        Failure::Error(e) => return e,
        Failure::Degenerate { reason, axis } => (reason, axis),
    };
    let unobservable = match (layout.x, axis) {
        (Some(id), Some(axis)) => {
            let u = &problem.system.unknowns[id.0];
            let (mounted, _) = layout.constraint.mounted_and_other();
            let end = layout.constraint.hand.end();
            let child_from_mounted = problem
                .system
                .graph
                .transform(u.frame, mounted, init, &data.rows[0].sample)
                .map(|t| t.rotation)
                .unwrap_or_else(|_| UnitQuaternion::identity());
            let axis = child_from_mounted * axis;
            let axis = [axis.x, axis.y, axis.z];
            Unobservable::about_and_along(
                &u.name,
                &u.parent_name,
                axis,
                format!("rotation of the {end} about the common rotation axis of the motions"),
                format!("{end} position along the common rotation axis of the motions"),
            )
            .to_vec()
        }
        _ => Vec::new(),
    };
    SolveError::Degenerate {
        reason,
        unobservable,
    }
}

/// The (empty) settings block of a closed-form solver.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Settings {}

/// Registers one closed form as a solver.
pub(crate) struct ClosedFormKind(pub Method);

const ACCEPTS_AXXB: &[&str] = &[AXXB];
const ACCEPTS_AXYB: &[&str] = &[AXYB];

impl SolverKind for ClosedFormKind {
    fn name(&self) -> &'static str {
        self.0.name()
    }

    fn summary(&self) -> &'static str {
        self.0.summary()
    }

    fn accepts(&self) -> &'static [&'static str] {
        match self.0.formulation() {
            Formulation::Axxb => ACCEPTS_AXXB,
            Formulation::Axyb => ACCEPTS_AXYB,
        }
    }

    fn build(
        &self,
        settings: &toml::Table,
        _ctx: &BuildContext<'_>,
    ) -> Result<Box<dyn Solver>, SpecError> {
        let Settings {} = armcal_problem::parse_spec(settings)?;
        Ok(Box::new(ClosedForm { method: self.0 }))
    }
}
