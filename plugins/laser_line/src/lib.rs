//! The laser-line constraint (Newman & Osborn 1993; the paper's section 7): a laser on one
//! arm's flange, a position-sensitive detector (PSD) on the other arm's flange.
//!
//! The laser's beam is a line fixed to its flange (4 dof: the z axis of the `laser` frame).
//! The detector reads where the beam hits its surface, as a 2D offset `(u, v)` from its centre
//! in the detector frame's x and y: the beam need not pass through the centre, the offset is
//! measured. Each group of rows with the same `constraint` id shares one pose of the laser
//! robot, while the detector robot moves the detector to several distances along the beam.
//!
//! - [`LaserLine`] is the [`Constraint`]: its residual is the
//!   predicted hit of the beam on the detector plane minus the reading (2 rows, metres), with
//!   analytic Jacobians ([`beam_hit_with_jacobian`]);
//! - the laser's rotation about its beam and its origin along it are never observable
//!   (`Constraint::unobservable`), so least-squares solvers hold them;
//! - the simulation draws laser poses, detector poses along the true beam and a Gaussian spot
//!   noise (see [`simulate`]).
//!
//! No closed-form solver is registered: Newman & Osborn estimate by nonlinear least squares,
//! which is what `lm` does with this constraint. Register it with [`LaserLinePlugin`]; the
//! model, its keys and its limits are in `docs/constraints/laser_line.md`.

#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]

mod beam;
mod constraint;
pub mod simulate;
mod spec;

pub use beam::{Hit, MIN_COS_INCIDENCE, beam_hit, beam_hit_with_jacobian};
pub use constraint::{EQUATIONS_PER_BEAM, LaserLine, Structure};
pub use spec::{
    DEFAULT_HALF_SIZE_M, DEFAULT_MAX_INCIDENCE_RAD, DEFAULT_SIGMA_M, SimulationSettings,
};

use armcal_problem::{
    BuildContext, Constraint, ConstraintKind, Plugin, Registry, RegistryError, SpecError, Units,
};

/// The registry name of the laser-line constraint.
pub const KIND: &str = "laser_line";

/// Registers the `laser_line` constraint type.
#[derive(Debug, Default, Clone, Copy)]
pub struct LaserLinePlugin;

impl Plugin for LaserLinePlugin {
    fn name(&self) -> &'static str {
        "armcal-laser-line"
    }

    fn build(&self, registry: &mut Registry) -> Result<(), RegistryError> {
        registry.add_constraint(Box::new(LaserLineKind))?;
        Ok(())
    }
}

struct LaserLineKind;

impl ConstraintKind for LaserLineKind {
    fn name(&self) -> &'static str {
        KIND
    }

    fn summary(&self) -> &'static str {
        "a laser on one flange, a position-sensitive detector on the other reading the beam's offset (Newman & Osborn 1993)"
    }

    fn build(
        &self,
        spec: &toml::Table,
        ctx: &BuildContext<'_>,
    ) -> Result<Box<dyn Constraint>, SpecError> {
        Ok(Box::new(LaserLine::from_spec(spec, ctx)?))
    }

    /// `sigma` and the simulation's `spot_noise` (see `docs/constraints/laser_line.md`).
    fn scale_noise(
        &self,
        spec: &toml::Table,
        factor: f64,
        units: &Units,
    ) -> Result<Option<toml::Table>, SpecError> {
        spec::scale_noise(spec, factor, units).map(Some)
    }
}
