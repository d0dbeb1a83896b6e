//! The optical-axis virtual constraint of Zhu, Xie & Li (2019).
//!
//! A camera on one arm defines its optical axis (the camera frame's z axis) as a line; the
//! other arm places a target's feature point on that line at several depths, and only joint
//! angles are logged. Each group of rows with the same `constraint` id is one virtual line.
//!
//! - [`OpticalAxis`] is the [`armcal_problem::Constraint`]: its residual is the
//!   position of the feature point across the camera's predicted axis (2 rows, metres), whose
//!   norm is the mismatch of eqs. (39) and (42);
//! - [`fit_line`] reconstructs a virtual line from its feature points (SVD), as section 5 does
//!   to estimate `μ_k`;
//! - the simulation reproduces the data collection of section 4.1 (see [`simulate`]).
//!
//! Register it with [`OpticalAxisPlugin`].

#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]

mod constraint;
mod line;
pub mod simulate;
mod spec;

pub use constraint::{OpticalAxis, Structure};
pub use line::{Line, fit_line};
pub use spec::{AlignmentNoise, DEFAULT_SIGMA_M, Outliers, SimulationSettings};

use armcal_problem::{
    BuildContext, Constraint, ConstraintKind, Plugin, Registry, RegistryError, SpecError, Units,
};

/// The registry name of the optical-axis constraint.
pub const KIND: &str = "optical_axis";

/// Registers the `optical_axis` constraint type.
#[derive(Debug, Default, Clone, Copy)]
pub struct OpticalAxisPlugin;

impl Plugin for OpticalAxisPlugin {
    fn name(&self) -> &'static str {
        "armcal-optical-axis"
    }

    fn build(&self, registry: &mut Registry) -> Result<(), RegistryError> {
        registry.add_constraint(Box::new(OpticalAxisKind))?;
        Ok(())
    }
}

struct OpticalAxisKind;

impl ConstraintKind for OpticalAxisKind {
    fn name(&self) -> &'static str {
        KIND
    }

    fn summary(&self) -> &'static str {
        "a feature point held on a camera's optical axis at several depths (Zhu, Xie & Li 2019)"
    }

    fn build(
        &self,
        spec: &toml::Table,
        ctx: &BuildContext<'_>,
    ) -> Result<Box<dyn Constraint>, SpecError> {
        Ok(Box::new(OpticalAxis::from_spec(spec, ctx)?))
    }

    /// `sigma` and the alignment error of the simulation (see `docs/constraints/optical_axis.md`).
    fn scale_noise(
        &self,
        spec: &toml::Table,
        factor: f64,
        units: &Units,
    ) -> Result<Option<toml::Table>, SpecError> {
        spec::scale_noise(spec, factor, units).map(Some)
    }
}
