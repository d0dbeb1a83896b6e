#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]
//! The dual-arm AXB = YCZ constraint and its solver (Wu et al. 2016).
//!
//! A camera on one arm (the active arm, `A_i = base_from_flange`) measures the pose of a
//! target on another (the passive arm, `C_i`): `B_i = camera_from_target`. With the hand-eye
//! transform `X` (camera in the active flange), the robot-robot transform `Y` (passive base in
//! the active base) and the tool-flange transform `Z` (target in the passive flange), every
//! stop satisfies
//!
//! ```text
//! A_i·X·B_i = Y·C_i·Z
//! ```
//!
//! - [`Axbycz`] is the `Constraint` (type `axbycz`): the 6-row
//!   residual of the measured pose against the graph's prediction, its data columns
//!   (`camera.x … camera.qz`) and the simulation of a data collection ([`simulate`]);
//! - [`wu2016`] is the maths: a closed form from generic stops (a lifted Kronecker-product
//!   linear system for the rotations, linear least squares for the translations) and Wu et
//!   al.'s least squares over all stops run by the shared engine (`armcal_lsq`:
//!   [`wu2016::AxbyczResiduals`]), with degenerate data detected and its undetermined
//!   directions named;
//! - [`Wu2016`] is the solver `wu2016`, which accepts problems with one `axbycz` constraint
//!   and maps `X`, `Y`, `Z` onto the unknown transforms of the scenario.
//!
//! - [`triples`] calibrates from measured pose triples `(A_i, B_i, C_i)` without a scenario
//!   (`armcal handeye --problem axbycz`): `wu2016` or `lm` (noise levels estimated), both from
//!   the closed form, judged by their loop misfit.
//!
//! Register them with [`AxbyczPlugin`]. See `docs/constraints/axbycz.md` and
//! `docs/solvers/wu2016.md`.

mod constraint;
pub mod simulate;
mod solver;
mod spec;
pub mod triples;
pub mod wu2016;

pub use constraint::{Axbycz, COLUMN_PREFIX, CONFIGURATION_TOLERANCE, MIN_CONFIGURATIONS};
pub use solver::{Layout, Segment, Settings, StartFrom, Wu2016};
pub use spec::{
    DEFAULT_MAX_FACING_RAD, DEFAULT_MAX_TILT_RAD, DEFAULT_SIGMA_POSITION_M,
    DEFAULT_SIGMA_ROTATION_RAD, SimulationSettings,
};

use armcal_problem::{
    BuildContext, Constraint, ConstraintKind, Plugin, Registry, RegistryError, Solver, SolverKind,
    SpecError, Units,
};

/// The registry name of the constraint type.
pub const KIND: &str = "axbycz";

/// The registry name of the solver.
pub const SOLVER: &str = "wu2016";

/// Registers the `axbycz` constraint type and the `wu2016` solver.
#[derive(Debug, Default, Clone, Copy)]
pub struct AxbyczPlugin;

impl Plugin for AxbyczPlugin {
    fn name(&self) -> &'static str {
        "armcal-axbycz"
    }

    fn build(&self, registry: &mut Registry) -> Result<(), RegistryError> {
        registry
            .add_constraint(Box::new(AxbyczKind))?
            .add_solver(Box::new(Wu2016Kind))?;
        Ok(())
    }
}

struct AxbyczKind;

impl ConstraintKind for AxbyczKind {
    fn name(&self) -> &'static str {
        KIND
    }

    fn summary(&self) -> &'static str {
        "AXB = YCZ: a camera on one arm measures the pose of a target on another (hand-eye, robot-robot and tool-flange)"
    }

    fn build(
        &self,
        spec: &toml::Table,
        ctx: &BuildContext<'_>,
    ) -> Result<Box<dyn Constraint>, SpecError> {
        Ok(Box::new(Axbycz::from_spec(spec, ctx)?))
    }
    /// `sigma_rotation`, `sigma_position` and the simulated PnP noise (`rotation_noise`,
    /// `position_noise`).
    fn scale_noise(
        &self,
        spec: &toml::Table,
        factor: f64,
        units: &Units,
    ) -> Result<Option<toml::Table>, SpecError> {
        let mut spec = spec.clone();
        armcal_problem::measured_pose::scale_weighting(&mut spec, factor, units)?;
        armcal_sim::viewpoint::PnpKeys::scale_noise(&mut spec, factor)?;
        Ok(Some(spec))
    }
}

struct Wu2016Kind;

impl SolverKind for Wu2016Kind {
    fn name(&self) -> &'static str {
        SOLVER
    }

    fn summary(&self) -> &'static str {
        "AXB = YCZ: closed form (lifted Kronecker system) + Wu et al. (2016) least squares on the shared LM engine"
    }

    fn accepts(&self) -> &'static [&'static str] {
        &[KIND]
    }

    fn build(
        &self,
        settings: &toml::Table,
        _ctx: &BuildContext<'_>,
    ) -> Result<Box<dyn Solver>, SpecError> {
        let settings: Settings = armcal_problem::parse_spec(settings)?;
        Ok(Box::new(Wu2016::new(settings)?))
    }
}
