//! Which solver a run uses: one the scenario lists (with its settings), or any registered one
//! with its defaults.

use armcal_problem::{BuildContext, Registry, Solver};
use armcal_scenario::Scenario;

use crate::PipelineError;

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
/// [`PipelineError::Solver`] for a name the registry does not know or whose defaults do not
/// build for this system.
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
    let kind = registry.solver(name).map_err(|e| failed(e.to_string()))?;
    let ctx = BuildContext {
        system: &scenario.problem.system,
        units: scenario.units,
        registry,
    };
    kind.build(&toml::Table::new(), &ctx)
        .map(SolverRef::Built)
        .map_err(|e| failed(e.to_string()))
}
