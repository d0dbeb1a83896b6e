//! The `lm` solver.

use std::time::Instant;

use armcal_graph::UnknownId;
use armcal_graph::Values;
use armcal_lsq::{LevenbergMarquardt, LinearSolver, LmSettings};
use armcal_problem::{
    BuildContext, Consistency, Coverage, Dataset, DirectionKind, Gauge, Iteration, Problem,
    ResidualStatistics, SolveError, SolveReport, Solver, SpecError, Status, Termination,
    Unobservable, Unsupported,
};
use serde::Deserialize;

use crate::NAME;
use crate::model::{Model, SE3_COORDINATES, structural_unobservables};

/// Settings of the `lm` solver (`[[solvers]] name = "lm"`).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Settings {
    /// Where to start: `"nominal"`, or the name of a registered solver whose estimate seeds LM
    /// (e.g. `"zhu2019"`, run with its default settings).
    pub init: String,
    /// Estimate the kinematic parameters the scenario declares unknown (`[[robots.calibrate]]`);
    /// with `false` they stay at their nominal values.
    pub kinematics: bool,
    /// A name for reports, to tell several `lm` entries apart (default `lm`).
    pub label: Option<String>,
    /// Iteration limit.
    pub max_iterations: usize,
    /// Relative cost decrease below which LM stops.
    pub function_tolerance: f64,
    /// Gradient ∞-norm below which LM stops.
    pub gradient_tolerance: f64,
    /// Relative step below which LM stops.
    pub parameter_tolerance: f64,
    /// Step, in standard deviations of the estimate, below which LM stops (the residuals are
    /// whitened by the stated noise); 0 turns the test off.
    pub step_tolerance: f64,
    /// Relative singular value below which a direction counts as unobservable.
    pub null_space_tolerance: f64,
    /// Normal-equation solver: `auto` (dense below 300 coordinates), `dense` or `sparse`.
    pub linear_solver: LinearSolver,
    /// Log every iteration to standard error (argmin observer).
    pub verbose: bool,
}

impl Default for Settings {
    fn default() -> Self {
        let lm = LmSettings::default();
        Settings {
            init: "nominal".into(),
            kinematics: true,
            label: None,
            max_iterations: lm.max_iterations,
            function_tolerance: lm.function_tolerance,
            gradient_tolerance: lm.gradient_tolerance,
            parameter_tolerance: lm.parameter_tolerance,
            step_tolerance: armcal_lsq::STEP_IN_SIGMAS,
            null_space_tolerance: lm.null_space_tolerance,
            linear_solver: lm.linear_solver,
            verbose: lm.verbose,
        }
    }
}

/// Joint Levenberg–Marquardt over all unknowns.
#[derive(Debug)]
pub struct Lm {
    settings: Settings,
    lm: LevenbergMarquardt,
    init: Option<Box<dyn Solver>>,
}

impl Lm {
    /// Builds the solver; an `init` solver is built from the registry.
    pub fn new(settings: Settings, ctx: &BuildContext<'_>) -> Result<Self, SpecError> {
        let lm = LevenbergMarquardt::new(LmSettings {
            max_iterations: settings.max_iterations,
            function_tolerance: settings.function_tolerance,
            gradient_tolerance: settings.gradient_tolerance,
            parameter_tolerance: settings.parameter_tolerance,
            initial_damping: LmSettings::default().initial_damping,
            null_space_tolerance: settings.null_space_tolerance,
            step_tolerance: settings.step_tolerance,
            linear_solver: settings.linear_solver,
            verbose: settings.verbose,
        })
        .map_err(|e| match e {
            armcal_lsq::LmError::Settings(key, message) => SpecError::at(key, message),
            other => SpecError {
                key: None,
                message: other.to_string(),
            },
        })?;
        let init = match settings.init.as_str() {
            "nominal" => None,
            NAME => return Err(SpecError::at("init", "lm cannot seed itself")),
            name => {
                let kind = ctx
                    .registry
                    .solver(name)
                    .map_err(|e| SpecError::at("init", e.to_string()))?;
                Some(
                    kind.build(&toml::Table::new(), ctx)
                        .map_err(|e| SpecError::at("init", e.to_string()))?,
                )
            }
        };
        Ok(Lm { settings, lm, init })
    }
}

impl Solver for Lm {
    fn label(&self) -> String {
        self.settings
            .label
            .clone()
            .unwrap_or_else(|| NAME.to_string())
    }

    fn name(&self) -> &str {
        NAME
    }

    fn supports(&self, problem: &Problem) -> Result<(), Unsupported> {
        if problem.constraints.is_empty() {
            return Err(Unsupported {
                solver: NAME.into(),
                reason: "the problem has no constraints".into(),
            });
        }
        Ok(())
    }

    fn solve(
        &self,
        problem: &Problem,
        data: &Dataset,
        init: &Values,
    ) -> Result<SolveReport, SolveError> {
        let started = Instant::now();
        self.supports(problem)?;
        problem.check(data)?;
        let Some(seeder) = &self.init else {
            return self.solve_from(problem, data, init, Vec::new(), started);
        };
        let seeded = seeder.solve(problem, data, init)?;
        let from_seed = |note: &str| {
            vec![(
                "start".to_string(),
                format!("{note} `{}` ({})", seeded.solver, seeded.termination),
            )]
        };
        let first = self.solve_from(
            problem,
            data,
            &seeded.values,
            from_seed("the estimate of"),
            started,
        )?;
        if settled(&first) {
            return Ok(first);
        }
        // The seed led nowhere (a seed whose solver did not end at a solution can be anywhere;
        // one that ended far from the truth leads to another minimum or a mirror solution:
        // the convergence basin, docs/robustness.md). The given values may do better: keep
        // whichever solve settled, else the lower cost.
        let mut provenance = from_seed("the given values, after a solve from the estimate of");
        provenance.push((
            "rejected start".to_string(),
            format!("from the seed the solve ended {:?}", first.status),
        ));
        let second = self.solve_from(problem, data, init, provenance, started)?;
        let cost = |r: &SolveReport| r.residuals.map_or(f64::INFINITY, |s| s.final_cost);
        Ok(if settled(&second) || cost(&second) < cost(&first) {
            second
        } else {
            first
        })
    }
}

/// A solve that converged to an estimate no constraint rules out (`ruled_out` has made an
/// implausible one inconsistent).
fn settled(report: &SolveReport) -> bool {
    report.status == Status::Converged
}

impl Lm {
    /// One solve from `seed`.
    fn solve_from(
        &self,
        problem: &Problem,
        data: &Dataset,
        seed: &Values,
        provenance: Vec<(String, String)>,
        started: Instant,
    ) -> Result<SolveReport, SolveError> {
        // Unknowns the blocks determine only in combination: hold one of each (the gauge).
        let gauges = Coverage::of(problem)?.gauges;
        let held: Vec<UnknownId> = gauges.iter().map(|g| g.held).collect();
        let (model, blocks) = Model::new(problem, data, seed, self.settings.kinematics, &held)
            .map_err(|e| SolveError::Degenerate {
                reason: e.to_string(),
                unobservable: vec![],
            })?;
        let free: usize = blocks
            .iter()
            .map(|b| {
                (0..b.manifold.tangent_dim())
                    .filter(|i| b.is_free(*i))
                    .count()
            })
            .sum();
        let report = match self.lm.solve(&model, blocks) {
            Ok(r) => r,
            Err(armcal_lsq::LmError::NoFreeParameters) => {
                return Err(Unsupported {
                    solver: NAME.into(),
                    reason: "nothing to estimate: no unknowns".into(),
                }
                .into());
            }
            Err(e) => {
                return Err(SolveError::Degenerate {
                    reason: e.to_string(),
                    unobservable: vec![],
                });
            }
        };
        let values = model.values(&report.blocks);
        let status = Status::from(report.status);
        let (reason, value, threshold) = report.termination.clone();
        let history = report
            .history
            .iter()
            .map(|h| Iteration {
                iteration: h.iteration,
                step: h.step,
                cost: Some(h.cost),
                quantities: [
                    ("damping".to_string(), vec![h.damping]),
                    (
                        "accepted".to_string(),
                        vec![f64::from(u8::from(h.accepted))],
                    ),
                ]
                .into_iter()
                .collect(),
            })
            .collect();
        let mut unobservable = structural_unobservables(problem);
        unobservable.extend(gauges.iter().map(|g| gauge_unobservable(problem, g)));
        unobservable.extend(
            report
                .null_space
                .iter()
                .map(|d| describe(problem, &d.weights)),
        );
        let standard_deviations = report
            .covariance
            .as_ref()
            .map(|c| c.names.iter().cloned().zip(c.sigma()).collect())
            .unwrap_or_default();
        // χ² over the data and prior rows, with the estimated (free, observable) coordinates;
        // with a robust loss, over the rows it does not treat as outliers.
        let parameters = free.saturating_sub(report.null_space.len());
        let robust = problem
            .constraints
            .iter()
            .any(|c| c.weighting().loss != armcal_problem::Loss::Trivial);
        let consistency = if robust {
            let fits = armcal_problem::row_fits(problem, data, &values);
            let data_cost: f64 = fits.iter().map(|f| f.loss.evaluate(f.squared).0).sum();
            let data_rows: usize = fits.iter().map(|f| f.dim).sum();
            let priors = (
                (2.0 * report.final_cost - data_cost).max(0.0),
                report.residual_count.saturating_sub(data_rows),
            );
            Consistency::of_inliers(&fits, priors, parameters)
        } else {
            Consistency::chi_square(2.0 * report.final_cost, report.residual_count, parameters)
        };
        let solved = SolveReport {
            solver: self.label(),
            status,
            termination: Termination::new(reason, value, threshold),
            iterations: report.iterations,
            history,
            values,
            unobservable,
            residuals: Some(ResidualStatistics {
                rows: report.residual_count,
                initial_cost: report.initial_cost,
                final_cost: report.final_cost,
                rms: report.residual_rms,
            }),
            standard_deviations,
            elapsed_secs: started.elapsed().as_secs_f64(),
            consistency: None,
            provenance,
        };
        Ok(solved.assessed(consistency).ruled_out(problem, data))
    }
}

/// A gauge freedom as an unobservable direction: the held unknown, named with those it moves
/// with and the composites that are determined instead.
pub fn gauge_unobservable(problem: &Problem, gauge: &Gauge) -> Unobservable {
    let system = &problem.system;
    let name = |id: UnknownId| system.unknowns[id.0].name.clone();
    let with: Vec<String> = gauge.with.iter().map(|u| name(*u)).collect();
    let determined: Vec<String> = gauge
        .determined
        .iter()
        .map(|(from, to)| {
            format!(
                "{}_from_{}",
                system.graph.name(*from),
                system.graph.name(*to)
            )
        })
        .collect();
    Unobservable {
        parameter: format!("{} (gauge: with {})", name(gauge.held), with.join(", ")),
        description: format!(
            "the blocks determine only {}: moving {} together with {} changes no residual, so {} is held at its initial value",
            determined.join(", "),
            name(gauge.held),
            with.join(", "),
            name(gauge.held)
        ),
        direction: None,
    }
}

/// An unobservable direction by parameter name: one coordinate of an unknown transform is a
/// [`FrameDirection`](armcal_problem::FrameDirection); a combination lists its weights.
fn describe(problem: &Problem, weights: &[(String, f64)]) -> Unobservable {
    let dominant = weights.first().filter(|(_, w)| w.abs() > 0.99);
    if let Some((name, _)) = dominant {
        for u in &problem.system.unknowns {
            for (k, coordinate) in SE3_COORDINATES.iter().enumerate() {
                if *name == format!("{}.{coordinate}", u.name) {
                    let mut axis = [0.0; 3];
                    axis[k % 3] = 1.0;
                    let kind = if k < 3 {
                        DirectionKind::Rotation
                    } else {
                        DirectionKind::Translation
                    };
                    let what = if k < 3 {
                        "rotation about"
                    } else {
                        "translation along"
                    };
                    return Unobservable::along(
                        &u.name,
                        &u.parent_name,
                        kind,
                        axis,
                        format!(
                            "{what} its own {} axis is not determined by the data",
                            ["x", "y", "z"][k % 3]
                        ),
                    );
                }
            }
        }
        return Unobservable {
            parameter: name.clone(),
            description: "not determined by the data".into(),
            direction: None,
        };
    }
    // The largest weights name the combination; the description lists them all.
    let shown: Vec<String> = weights
        .iter()
        .take(4)
        .map(|(n, w)| format!("{w:+.2}·{n}"))
        .collect();
    let parameter = if weights.len() > 4 {
        format!("{} …", shown.join(" "))
    } else {
        shown.join(" ")
    };
    let all = weights
        .iter()
        .map(|(n, w)| format!("{w:+.3}·{n}"))
        .collect::<Vec<_>>()
        .join(" ");
    Unobservable {
        parameter,
        description: format!(
            "a combination the data do not determine (the parameters trade off): {all}"
        ),
        direction: None,
    }
}
