//! The `wu2016` solver: [`crate::wu2016`] on a problem with one `axbycz` constraint.

use std::time::Instant;

use armcal_geometry::{Iso3, Matrix6, Vector6, se3};
use armcal_graph::{FrameId, Link, Sample, UnknownId, Values};
use armcal_lsq::Covariance;
use armcal_problem::{
    Consistency, DataError, Dataset, DirectionKind, Iteration, Loss, Problem, ResidualStatistics,
    SolveError, SolveReport, Solver, SpecError, Unobservable, Unsupported, check,
    estimated_coordinates,
};
use serde::Deserialize;

use crate::wu2016::{self, AxbyczError, COORDINATES, Estimate, NullDirection, Options, Start};
use crate::{Axbycz, SOLVER};

/// Where the iteration starts (`start = "closed_form" | "init"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StartFrom {
    /// The closed form (at least 10 stops, rotations of every data set about several axes).
    ClosedForm,
    /// The values the solver is given (the scenario's nominal values, or an initialiser's).
    Init,
}

/// Settings of the `wu2016` solver (`[[solvers]] name = "wu2016"`).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Settings {
    /// Where the iteration starts.
    pub start: StartFrom,
    /// Iteration limit of the engine (trial steps).
    pub max_iterations: usize,
    /// Stop when the engine's next step would move the estimate by at most this many
    /// standard deviations (the rows are whitened by the constraint's σ).
    pub step_tolerance: f64,
    /// Eigenvalue ratio below which a normal matrix counts as singular (degenerate data).
    pub rank_tolerance: f64,
}

impl Default for Settings {
    fn default() -> Self {
        let o = Options::default();
        Settings {
            start: StartFrom::ClosedForm,
            max_iterations: o.max_iterations,
            step_tolerance: o.step_tolerance,
            rank_tolerance: o.rank_tolerance,
        }
    }
}

/// The closed form and least squares of Wu et al. (2016) for AXB = YCZ, the least squares run
/// by the shared engine (`armcal_lsq`) with the constraint's whitening and robust loss.
///
/// ```
/// use armcal_axbycz::{Settings, Wu2016};
/// assert!(Wu2016::new(Settings::default()).is_ok());
/// let bad = Settings { step_tolerance: 0.0, ..Settings::default() };
/// assert_eq!(Wu2016::new(bad).unwrap_err().key.as_deref(), Some("step_tolerance"));
/// ```
#[derive(Debug, Clone)]
pub struct Wu2016 {
    settings: Settings,
}

impl Wu2016 {
    /// A solver with checked settings.
    pub fn new(settings: Settings) -> Result<Self, SpecError> {
        check::positive("step_tolerance", settings.step_tolerance, "number")?;
        check::at_least_one("max_iterations", settings.max_iterations)?;
        check::fraction("rank_tolerance", settings.rank_tolerance)?;
        Ok(Wu2016 { settings })
    }

    /// The settings.
    pub fn settings(&self) -> &Settings {
        &self.settings
    }
}

/// One segment of the loop that the solver estimates as a whole: `X`, `Y` or `Z`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Segment {
    /// `X`, `Y` or `Z`.
    pub letter: &'static str,
    /// The frame the composite maps into (`from_from_to`).
    pub from: FrameId,
    /// The frame it maps from.
    pub to: FrameId,
    /// The unknown on the segment, if any (none: the segment is known and its estimate only
    /// checks the data).
    pub unknown: Option<UnknownId>,
}

/// Where AXB = YCZ lives in the graph.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layout {
    /// Index of the `axbycz` constraint in `Problem::constraints`.
    pub constraint: usize,
    /// `X` (active flange → camera), `Y` (active base → passive base), `Z` (passive flange →
    /// target).
    pub segments: [Segment; 3],
}

impl Layout {
    /// Finds the layout, or says why the problem does not have the shape `wu2016` solves.
    pub fn find(problem: &Problem) -> Result<Layout, Unsupported> {
        let refuse = |reason: String| Unsupported {
            solver: SOLVER.into(),
            reason,
        };
        let system = &problem.system;
        let graph = &system.graph;
        let [(constraint, axbycz)] = problem
            .constraints
            .iter()
            .enumerate()
            .filter_map(|(i, c)| c.as_any().downcast_ref::<Axbycz>().map(|a| (i, a)))
            .collect::<Vec<_>>()[..]
        else {
            return Err(refuse(
                "it needs exactly one constraint, of type `axbycz`".into(),
            ));
        };
        if problem.constraints.len() > 1 {
            return Err(refuse(format!(
                "it handles exactly one constraint block, of type `axbycz`; the problem has {} (use lm to combine them)",
                problem.constraints.len()
            )));
        }
        if !system.kinematic_unknowns.is_empty() {
            return Err(refuse(format!(
                "the scenario frees {} kinematic parameters ([[robots.calibrate]]); wu2016 estimates X, Y and Z only: use lm",
                system.kinematic_unknowns.len()
            )));
        }
        let mut segments: Vec<Segment> = Vec::with_capacity(3);
        for (letter, from, to) in axbycz.segments(system) {
            let path = graph.path(from, to).map_err(|e| refuse(e.to_string()))?;
            let mut unknowns = Vec::new();
            for step in &path.steps {
                match graph.edge(step.edge).2 {
                    Link::Unknown(id) => unknowns.push(*id),
                    Link::Fixed(_) => {}
                    Link::Chain(_) | Link::Measured(_) => {
                        return Err(refuse(format!(
                            "the path `{}` → `{}` ({letter}) must hold fixed transforms only, not a robot chain or a measured link",
                            graph.name(from),
                            graph.name(to)
                        )));
                    }
                }
            }
            if unknowns.len() > 1 {
                let names: Vec<&str> = unknowns
                    .iter()
                    .map(|id| system.unknowns[id.0].name.as_str())
                    .collect();
                return Err(refuse(format!(
                    "the path `{}` → `{}` ({letter}) crosses {} unknowns ({}): AXB = YCZ determines only their product",
                    graph.name(from),
                    graph.name(to),
                    names.len(),
                    names.join(", ")
                )));
            }
            segments.push(Segment {
                letter,
                from,
                to,
                unknown: unknowns.first().copied(),
            });
        }
        if segments.iter().all(|s| s.unknown.is_none()) {
            return Err(refuse(
                "none of X (active flange → camera), Y (active base → passive base), Z (passive flange → target) is unknown: nothing to estimate".into(),
            ));
        }
        let segments = <[Segment; 3]>::try_from(segments)
            .map_err(|s| refuse(format!("{} segments of the loop, 3 expected", s.len())))?;
        Ok(Layout {
            constraint,
            segments,
        })
    }
}

impl Solver for Wu2016 {
    fn name(&self) -> &str {
        SOLVER
    }

    fn supports(&self, problem: &Problem) -> Result<(), Unsupported> {
        Layout::find(problem).map(|_| ())
    }

    fn solve(
        &self,
        problem: &Problem,
        data: &Dataset,
        init: &Values,
    ) -> Result<SolveReport, SolveError> {
        let started = Instant::now();
        let layout = Layout::find(problem)?;
        let system = &problem.system;
        let constraint = &problem.constraints[layout.constraint];
        problem.check(data)?;
        let data: &Dataset = &data.of_block(layout.constraint);
        let Some(axbycz) = constraint.as_any().downcast_ref::<Axbycz>() else {
            return Err(Unsupported {
                solver: SOLVER.into(),
                reason: "it needs exactly one constraint, of type `axbycz`".into(),
            }
            .into());
        };
        let (active, passive) = (axbycz.camera_robot(system), axbycz.target_robot(system));
        let graph = &system.graph;

        // A_i, B_i, C_i on the init kinematics, in one pass.
        let n = data.rows.len();
        let (mut a, mut b, mut c) = (
            Vec::with_capacity(n),
            Vec::with_capacity(n),
            Vec::with_capacity(n),
        );
        for (i, row) in data.rows.iter().enumerate() {
            a.push(graph.transform(active.base, active.flange, init, &row.sample)?);
            c.push(graph.transform(passive.base, passive.flange, init, &row.sample)?);
            b.push(axbycz.pose().measured_at(data, i)?);
        }
        // The segments hold fixed links only: any sample evaluates them.
        let Some(sample) = data.rows.first().map(|r| &r.sample) else {
            return Err(SolveError::Data(DataError::TooFew {
                what: format!("stops (rows) for {SOLVER}"),
                needed: wu2016::MIN_STOPS_ITERATIVE,
                got: 0,
            }));
        };
        let composite = |s: &Segment| graph.transform(s.from, s.to, init, sample);
        let [sx, sy, sz] = &layout.segments;
        let initial = Estimate {
            x: composite(sx)?,
            y: composite(sy)?,
            z: composite(sz)?,
        };
        let options = Options {
            max_iterations: self.settings.max_iterations,
            step_tolerance: self.settings.step_tolerance,
            rank_tolerance: self.settings.rank_tolerance,
            length_scale: axbycz.rotation_scale(),
            sigma_rotation: axbycz.sigma_rotation,
            loss: axbycz.weighting.loss,
            start: match self.settings.start {
                StartFrom::ClosedForm => Start::ClosedForm,
                StartFrom::Init => Start::From(initial),
            },
            reference: Some(initial),
            ..Options::default()
        };
        let solution = wu2016::solve(&a, &b, &c, &options)
            .map_err(|e| solve_error(e, problem, &layout, data, init))?;

        // Each estimated composite onto its segment's unknown; known segments are checks.
        let mut values = init.clone();
        let mut checks = Vec::new();
        for (segment, estimate, known) in [
            (sx, solution.x, initial.x),
            (sy, solution.y, initial.y),
            (sz, solution.z, initial.z),
        ] {
            match graph.solve_unknown(segment.from, segment.to, init, sample, &estimate)? {
                Some((id, value)) => values.unknowns[id.0] = value,
                None => {
                    let d = known.inverse() * estimate;
                    checks.push((
                        format!("known_{}_mismatch", segment.letter.to_lowercase()),
                        vec![d.rotation.angle(), d.translation.vector.norm()],
                    ));
                }
            }
        }
        let mut history: Vec<Iteration> = solution
            .history
            .iter()
            .map(|s| Iteration {
                iteration: s.iteration,
                step: s.step,
                cost: Some(s.cost),
                quantities: [
                    ("damping".to_string(), vec![s.damping]),
                    (
                        "accepted".to_string(),
                        vec![f64::from(u8::from(s.accepted))],
                    ),
                ]
                .into_iter()
                .collect(),
            })
            .collect();
        match history.last_mut() {
            Some(last) => last.quantities.extend(checks),
            // The engine stopped before its first step (the start met a test): the checks
            // still need a place.
            None if !checks.is_empty() => history.push(Iteration {
                iteration: 0,
                step: 0.0,
                cost: Some(solution.final_cost),
                quantities: checks.into_iter().collect(),
            }),
            None => {}
        }
        let standard_deviations = standard_deviations(
            problem,
            &layout,
            &values,
            sample,
            solution.covariance.as_ref(),
        );
        // The whitened residuals at the start and at the estimate, not the algebraic cost the
        // engine minimises (which is in the history).
        let residuals = ResidualStatistics::of_constraint(axbycz, system, data, init, &values)?;
        let robust = axbycz.weighting.loss != Loss::Trivial;
        let fits = robust.then(|| armcal_problem::row_fits(problem, data, &values));
        let report = SolveReport {
            solver: SOLVER.into(),
            status: solution.status,
            termination: solution.termination,
            iterations: solution.iterations,
            history,
            values,
            unobservable: constraint.unobservable(system),
            residuals: Some(residuals),
            standard_deviations,
            elapsed_secs: started.elapsed().as_secs_f64(),
            consistency: None,
            provenance: Vec::new(),
        };
        let estimated: Vec<UnknownId> = system.unknowns.iter().map(|u| u.id).collect();
        let parameters = estimated_coordinates(system, &estimated, &report.unobservable);
        // The χ² test on the constraint's own rows (6 per stop); with a robust loss, on the
        // rows it does not treat as outliers (as `lm` does).
        Ok(match fits {
            Some(fits) => report.assessed(Consistency::of_inliers(&fits, (0.0, 0), parameters)),
            None => report.assessed_with(parameters),
        })
    }
}

/// One standard deviation per coordinate of each estimated unknown (`<unknown>.rot_x …
/// .pos_z`, right tangents as `lm` names them), from the engine's covariance of the
/// composites: `Σ_U = M·Σ_seg·Mᵀ` with `M` of [`tangent_map`].
fn standard_deviations(
    problem: &Problem,
    layout: &Layout,
    values: &Values,
    sample: &Sample,
    covariance: Option<&Covariance>,
) -> Vec<(String, f64)> {
    let Some(cov) = covariance.filter(|c| c.matrix.nrows() == 18 && c.matrix.ncols() == 18) else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for (k, segment) in layout.segments.iter().enumerate() {
        let Some((id, m)) = tangent_map(problem, segment, values, sample) else {
            continue;
        };
        let Some(unknown) = problem.system.unknowns.get(id.0) else {
            continue;
        };
        let block = Matrix6::from_fn(|i, j| cov.matrix[(6 * k + i, 6 * k + j)]);
        let sigma = m * block * m.transpose();
        for (i, coordinate) in COORDINATES.iter().enumerate() {
            out.push((
                format!("{}.{coordinate}", unknown.name),
                sigma[(i, i)].max(0.0).sqrt(),
            ));
        }
    }
    out
}

/// A composite's right tangent `δ` as the right tangent `ε` of the segment's unknown `U`.
fn onto_unknown(
    problem: &Problem,
    segment: &Segment,
    values: &Values,
    sample: &Sample,
    delta: &Vector6<f64>,
) -> Option<(UnknownId, Vector6<f64>)> {
    tangent_map(problem, segment, values, sample).map(|(id, m)| (id, m * delta))
}

/// The linear map `ε = M·δ` from a composite's right tangent to the right tangent of the
/// segment's unknown `U`: with the composite `T = P·F·S`, `F = U` gives `M = Ad(S)` and
/// `F = U⁻¹` gives `M = −Ad(U⁻¹·S)`.
fn tangent_map(
    problem: &Problem,
    segment: &Segment,
    values: &Values,
    sample: &Sample,
) -> Option<(UnknownId, Matrix6<f64>)> {
    let graph = &problem.system.graph;
    let path = graph.path(segment.from, segment.to).ok()?;
    let (k, step, id) =
        path.steps
            .iter()
            .enumerate()
            .find_map(|(k, s)| match graph.edge(s.edge).2 {
                Link::Unknown(id) => Some((k, s, id)),
                _ => None,
            })?;
    let mut suffix = Iso3::identity();
    for s in path.steps.iter().skip(k + 1) {
        let t = graph.evaluate_edge(s.edge, values, sample).ok()?;
        suffix *= if s.forward { t } else { t.inverse() };
    }
    let u = graph.evaluate_edge(step.edge, values, sample).ok()?;
    Some(if step.forward {
        (*id, se3::adjoint(&suffix))
    } else {
        (*id, -se3::adjoint(&(u.inverse() * suffix)))
    })
}

/// Each undetermined direction as a direction of the first unknown it moves (in the order X,
/// Y, Z), naming the unknowns it is traded with.
fn unobservables(
    directions: &[NullDirection],
    problem: &Problem,
    layout: &Layout,
    values: &Values,
    sample: &Sample,
) -> Vec<Unobservable> {
    let system = &problem.system;
    let mut out = Vec::new();
    for d in directions {
        let moved: Vec<(UnknownId, Vector6<f64>)> = layout
            .segments
            .iter()
            .zip([d.x, d.y, d.z])
            .filter(|(_, t)| t.norm() > 1e-6)
            .filter_map(|(s, t)| onto_unknown(problem, s, values, sample, &t))
            .collect();
        let Some((id, e)) = moved.first() else {
            continue;
        };
        let u = &system.unknowns[id.0];
        let partners: Vec<&str> = moved[1..]
            .iter()
            .map(|(p, _)| system.unknowns[p.0].name.as_str())
            .collect();
        let traded = if partners.is_empty() {
            String::new()
        } else {
            format!(", traded with {}", partners.join(" and "))
        };
        let (theta, rho) = se3::split(e);
        let (kind, axis, what) = if theta.norm() > 1e-9 {
            (DirectionKind::Rotation, theta.normalize(), "rotation")
        } else {
            (DirectionKind::Translation, rho.normalize(), "translation")
        };
        out.push(Unobservable::along(
            &u.name,
            &u.parent_name,
            kind,
            [axis.x, axis.y, axis.z],
            format!("{what} of `{}` in its own frame{traded}", u.name),
        ));
    }
    out
}

fn solve_error(
    e: AxbyczError,
    problem: &Problem,
    layout: &Layout,
    data: &Dataset,
    init: &Values,
) -> SolveError {
    let bad_row = |index: usize, message: String| {
        SolveError::Data(DataError::BadRow {
            location: data.locate(index),
            message,
        })
    };
    match e {
        AxbyczError::TooFewStops { what, needed, got } => SolveError::Data(DataError::TooFew {
            what: format!("stops (rows) for {what} ({SOLVER})"),
            needed,
            got,
        }),
        AxbyczError::NonFinite { data: which, index } => {
            bad_row(index, format!("{which} is not finite"))
        }
        AxbyczError::NotOrthonormal {
            data: which,
            index,
            deviation,
        } => bad_row(
            index,
            format!("{which} has a rotation that is not orthonormal (off by {deviation:.3e})"),
        ),
        AxbyczError::Degenerate { kind, directions } => {
            let names: Vec<String> = layout
                .segments
                .iter()
                .map(|s| match s.unknown {
                    Some(id) => format!("{} = `{}`", s.letter, problem.system.unknowns[id.0].name),
                    None => format!("{} known", s.letter),
                })
                .collect();
            let unobservable = match data.rows.first() {
                Some(row) => unobservables(&directions, problem, layout, init, &row.sample),
                None => Vec::new(),
            };
            SolveError::Degenerate {
                reason: format!("{kind} ({})", names.join(", ")),
                unobservable,
            }
        }
        AxbyczError::InvalidOption { .. } => SolveError::Unsupported(Unsupported {
            solver: SOLVER.into(),
            reason: e.to_string(),
        }),
        AxbyczError::Engine(reason) => SolveError::Degenerate {
            reason,
            unobservable: Vec::new(),
        },
        other => bad_row(0, other.to_string()),
    }
}
