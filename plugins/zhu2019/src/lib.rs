//! The paper's solver (Zhu, Xie & Li 2019, section 5): iterative estimation of the rotations
//! (section 5.1, eqs. 24–33), then SVD estimation of the translations (section 5.2, eqs.
//! 34–36), with the printed equations corrected per `docs/paper/ERRATA.md` (see
//! `docs/deviations.md`).
//!
//! The solver accepts a problem with one `optical_axis` constraint whose path from the feature
//! point to the camera crosses exactly two unknown transforms: the hand-eye transform `T_E^H`
//! (the camera's own parent link, `X`) and a robot-robot transform `T_A^P` (`Y`) between the
//! point robot's side (`P`) and the camera robot's side (`A`). Everything else on the path
//! must be known (fixed links and robot chains).
//!
//! Register it with [`Zhu2019Plugin`].

#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]

mod layout;
mod solver;

pub use layout::Layout;
pub use solver::{MIN_DEPTH_SPREAD, Settings, Zhu2019};

use armcal_problem::{
    BuildContext, Plugin, Registry, RegistryError, Solver, SolverKind, SpecError,
};

/// The registry name of the solver.
pub const NAME: &str = "zhu2019";

/// Registers the `zhu2019` solver.
#[derive(Debug, Default, Clone, Copy)]
pub struct Zhu2019Plugin;

impl Plugin for Zhu2019Plugin {
    fn name(&self) -> &'static str {
        "armcal-zhu2019"
    }

    fn build(&self, registry: &mut Registry) -> Result<(), RegistryError> {
        registry.add_solver(Box::new(Zhu2019Kind))?;
        Ok(())
    }
}

struct Zhu2019Kind;

impl SolverKind for Zhu2019Kind {
    fn name(&self) -> &'static str {
        NAME
    }

    fn summary(&self) -> &'static str {
        "iterative rotation estimation + SVD translation estimation (Zhu, Xie & Li 2019)"
    }

    fn accepts(&self) -> &'static [&'static str] {
        &["optical_axis"]
    }

    fn build(
        &self,
        settings: &toml::Table,
        _ctx: &BuildContext<'_>,
    ) -> Result<Box<dyn Solver>, SpecError> {
        let settings: Settings = armcal_problem::parse_spec(settings)?;
        Ok(Box::new(Zhu2019::new(settings)?))
    }
}
