//! The `lm` solver: one Levenberg–Marquardt over every unknown of a problem — the unknown
//! transforms (robot-robot, hand-eye, tool) and the kinematic parameters the scenario frees —
//! with the residuals of every constraint, through the frame graph.
//!
//! Unlike the paper's method it needs no particular structure: any constraint that implements
//! `Constraint::linearize` contributes whitened residual groups (one per row), with its robust
//! loss. Directions the data cannot determine are found from the null space of the scaled
//! Jacobian at the start, held at their initial values and reported by parameter name.
//!
//! Register it with [`LmPlugin`].

#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]

mod identification;
mod model;
mod solver;

pub use identification::{identification, identification_unchecked};
pub use model::structural_unobservables;
pub use solver::{Lm, Settings, gauge_unobservable};

use armcal_problem::{
    BuildContext, Plugin, Registry, RegistryError, Solver, SolverKind, SpecError,
};

/// The registry name of the solver.
pub const NAME: &str = "lm";

/// Registers the `lm` solver.
#[derive(Debug, Default, Clone, Copy)]
pub struct LmPlugin;

impl Plugin for LmPlugin {
    fn name(&self) -> &'static str {
        "armcal-lm"
    }

    fn build(&self, registry: &mut Registry) -> Result<(), RegistryError> {
        registry.add_solver(Box::new(LmKind))?;
        Ok(())
    }
}

struct LmKind;

impl SolverKind for LmKind {
    fn name(&self) -> &'static str {
        NAME
    }

    fn summary(&self) -> &'static str {
        "joint Levenberg–Marquardt over unknown transforms and kinematic parameters"
    }

    fn build(
        &self,
        settings: &toml::Table,
        ctx: &BuildContext<'_>,
    ) -> Result<Box<dyn Solver>, SpecError> {
        let settings: Settings = armcal_problem::parse_spec(settings)?;
        Ok(Box::new(Lm::new(settings, ctx)?))
    }
}
