//! The scenario side: the `axxb` and `axyb` constraint types and the closed-form solvers
//! that accept them.
//!
//! - constraint `axxb` (hand-eye from motions, `A_i⁻¹·A_j·X = X·B_i⁻¹·B_j`) and `axyb`
//!   (robot-world / hand-eye, `A_i·X = Y·B_i`): a camera measures `T_camera_target` (columns
//!   `camera.x … camera.qz`, or its inverse: the `measured` key) of a target; one of the two
//!   rides on the robot that moves (eye-in-hand: the camera; eye-to-hand: the target), the
//!   rest of the system holds still. Both use the 6-dof pose residual between the camera and the target through
//!   the frame graph (the maximum-likelihood form of either equation), so `lm` solves them;
//!   they differ in which closed forms accept them (`docs/constraints/axxb.md`, `axyb.md`).
//! - solvers `tsai`, `park`, `daniilidis` (accept `axxb`) and `shah`, `li` (accept `axyb`): the
//!   closed forms of [`crate::axxb`] and [`crate::axyb`] on the scenario's graph.

mod constraint;
mod simulate;
mod solver;
mod spec;

use armcal_problem::{
    BuildContext, Constraint, ConstraintKind, Plugin, Registry, RegistryError, SpecError, Units,
};

use constraint::{Formulation, PoseLoop};
use solver::{ClosedFormKind, Method};

/// The registry name of the AX = XB constraint.
const AXXB: &str = "axxb";
/// The registry name of the AX = YB constraint.
const AXYB: &str = "axyb";

/// Registers the `axxb` and `axyb` constraint types and their closed-form solvers
/// (`tsai`, `park`, `daniilidis`, `shah`, `li`).
///
/// ```
/// let mut registry = armcal_problem::Registry::new();
/// registry.add_plugin(&armcal_handeye::HandEyePlugin).unwrap();
/// assert_eq!(registry.solver("shah").unwrap().accepts(), &["axyb"]);
/// assert_eq!(registry.solver("li").unwrap().accepts(), &["axyb"]);
/// assert_eq!(registry.solver("park").unwrap().accepts(), &["axxb"]);
/// assert!(registry.constraint("axxb").is_ok());
/// ```
#[derive(Debug, Default, Clone, Copy)]
pub struct HandEyePlugin;

impl Plugin for HandEyePlugin {
    fn name(&self) -> &'static str {
        "armcal-handeye"
    }

    fn build(&self, registry: &mut Registry) -> Result<(), RegistryError> {
        registry
            .add_constraint(Box::new(PoseLoopKind(Formulation::Axxb)))?
            .add_constraint(Box::new(PoseLoopKind(Formulation::Axyb)))?;
        for method in Method::ALL {
            registry.add_solver(Box::new(ClosedFormKind(method)))?;
        }
        Ok(())
    }
}

struct PoseLoopKind(Formulation);

impl ConstraintKind for PoseLoopKind {
    fn name(&self) -> &'static str {
        self.0.kind()
    }

    fn summary(&self) -> &'static str {
        match self.0 {
            Formulation::Axxb => {
                "hand-eye AX = XB: a camera measures the pose of a target, one of them on the arm that moves, the rest held still (X; the world side is a nuisance)"
            }
            Formulation::Axyb => {
                "robot-world/hand-eye AX = YB: a camera measures the pose of a target, one of them on the arm that moves, the rest held still (X and Y)"
            }
        }
    }

    fn build(
        &self,
        spec: &toml::Table,
        ctx: &BuildContext<'_>,
    ) -> Result<Box<dyn Constraint>, SpecError> {
        Ok(Box::new(PoseLoop::from_spec(self.0, spec, ctx)?))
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
