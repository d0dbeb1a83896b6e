//! Which solver a run uses: one the scenario lists (with its settings), or any registered one
//! with its defaults.

use armcal_problem::{BuildContext, Registry, Solver};
use armcal_scenario::Scenario;

use crate::PipelineError;

/// The solvers a run compares (`armcal run`, `armcal calibrate`): with `name`, the one
/// [`solver_for`] picks; without, every `[[solvers]]` entry in the scenario's order (their
/// results side by side, the first one's at the top of the JSON: [`run_json`](crate::run_json)).
///
/// ```no_run
/// # fn main() -> Result<(), Box<dyn std::error::Error>> {
/// use armcal_problem::Solver;
/// # let registry = armcal_problem::Registry::new(); // with the plugins the scenario uses
/// let scenario = armcal_scenario::load("scenarios/axxb_dual_reinovo.toml".as_ref(), &registry)?;
/// let all = armcal_pipeline::solvers_for(&scenario, &registry, None)?;
/// let labels: Vec<String> = all.iter().map(|s| s.as_solver().label()).collect();
/// assert_eq!(labels, ["tsai", "park", "daniilidis", "lm (from park)"]);
/// let one = armcal_pipeline::solvers_for(&scenario, &registry, Some("lm (from park)"))?;
/// assert_eq!(one.len(), 1);
/// # Ok(())
/// # }
/// ```
///
/// # Errors
/// As [`solver_for`]; [`PipelineError::NoSolver`] without `name` when the scenario lists none.
pub fn solvers_for<'a>(
    scenario: &'a Scenario,
    registry: &Registry,
    name: Option<&str>,
) -> Result<Vec<SolverRef<'a>>, PipelineError> {
    if name.is_some() || scenario.solvers.is_empty() {
        return Ok(vec![solver_for(scenario, registry, name)?]);
    }
    Ok(scenario
        .solvers
        .iter()
        .map(|e| SolverRef::Listed(e.solver.as_ref()))
        .collect())
}

/// A solver the scenario lists, or one built for this run.
#[derive(Debug)]
pub enum SolverRef<'a> {
    /// A `[[solvers]]` entry of the scenario.
    Listed(&'a dyn Solver),
    /// A registered solver built with its default settings.
    Built(Box<dyn Solver>),
}

impl SolverRef<'_> {
    /// The solver.
    pub fn as_solver(&self) -> &dyn Solver {
        match self {
            SolverRef::Listed(s) => *s,
            SolverRef::Built(s) => s.as_ref(),
        }
    }
}

/// The solver named `name`: the scenario's `[[solvers]]` entry that reports under that name
/// (its `label`, e.g. `lm (kinematics free)`), else its first entry of that registry name, else
/// the registered solver with its default settings; with `None`, the scenario's first entry.
///
/// # Errors
/// [`PipelineError::NoSolver`] when `name` is `None` and the scenario lists none;
/// [`PipelineError::UnknownSolver`] for a name that is neither an entry's label nor a
/// registered solver (listing both); [`PipelineError::Solver`] for a registered solver whose
/// defaults do not build for this system.
pub fn solver_for<'a>(
    scenario: &'a Scenario,
    registry: &Registry,
    name: Option<&str>,
) -> Result<SolverRef<'a>, PipelineError> {
    let Some(name) = name else {
        return match scenario.default_solver() {
            Some(entry) => Ok(SolverRef::Listed(entry.solver.as_ref())),
            None => Err(PipelineError::NoSolver {
                path: scenario.path.clone(),
            }),
        };
    };
    if let Some(entry) = scenario.solvers.iter().find(|e| e.solver.label() == name) {
        return Ok(SolverRef::Listed(entry.solver.as_ref()));
    }
    if let Some(entry) = scenario.solver(name) {
        return Ok(SolverRef::Listed(entry.solver.as_ref()));
    }
    let failed = |reason: String| PipelineError::Solver {
        name: name.to_string(),
        reason,
    };
    let kind = registry
        .solver(name)
        .map_err(|_| PipelineError::UnknownSolver {
            path: scenario.path.clone(),
            name: name.to_string(),
            entries: scenario.solvers.iter().map(|e| e.solver.label()).collect(),
            registered: registry.solver_names().map(String::from).collect(),
        })?;
    let ctx = BuildContext {
        system: &scenario.problem.system,
        units: scenario.units,
        registry,
    };
    kind.build(&toml::Table::new(), &ctx)
        .map(SolverRef::Built)
        .map_err(|e| failed(e.to_string()))
}
