//! The `[[constraints]] type = "axxb"` / `"axyb"` block (both take the same keys): the keys
//! of a camera-measured pose ([`PoseSpec`]: `camera`, `target`, `sigma_rotation`,
//! `sigma_position`, `loss`) and the simulation table below, whose PnP-camera keys are
//! [`PnpKeys`].

use armcal_kinematics::Chain;
use armcal_problem::measured_pose::PoseSpec;
use armcal_problem::{SpecError, Units};
use armcal_sim::viewpoint::{PnpKeys, PnpViews};
use serde::Deserialize;

/// The whole block.
pub(crate) type RawSpec = PoseSpec<RawSimulation>;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawSimulation {
    /// `[lo, hi]`: camera-to-target distance (length unit).
    distance: [f64; 2],
    /// Largest angle between the viewing ray and the plate normal (angle unit).
    #[serde(default)]
    max_tilt: Option<f64>,
    /// Sampling box of the camera robot's joints for IK restarts (angle unit); its joint
    /// limits by default.
    #[serde(default)]
    camera_robot_joints: Option<Vec<[f64; 2]>>,
    /// The target robot's joint vector, held for the whole dataset (angle unit).
    #[serde(default)]
    target_robot_joints: Option<Vec<f64>>,
    /// PnP rotation noise σ per axis (angle unit).
    #[serde(default)]
    rotation_noise: f64,
    /// PnP position noise σ per axis (length unit).
    #[serde(default)]
    position_noise: f64,
    /// Viewpoints tried per stop before the stop counts as rejected.
    #[serde(default = "PnpKeys::default_tries")]
    tries: usize,
    /// IK restarts per viewpoint.
    #[serde(default = "PnpKeys::default_ik_restarts")]
    ik_restarts: usize,
}

/// How to simulate the stops, in SI units.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct SimulationSettings {
    /// The camera's views of the target (distance, tilt, the camera robot's sampling box,
    /// tries, IK restarts) and the PnP noise of its measurements.
    pub views: PnpViews,
    /// The target robot's joints (rad or m); the middle of its joint limits if `None`.
    pub target_robot_joints: Option<Vec<f64>>,
}

impl RawSimulation {
    /// Checks the block and converts it to SI. `camera_robot` and `target_robot` are the
    /// names and nominal chains of the robots carrying the camera and the target (none for a
    /// target fixed in the world).
    pub(crate) fn resolve(
        &self,
        units: &Units,
        camera_robot: (&str, &Chain),
        target_robot: Option<(&str, &Chain)>,
    ) -> Result<SimulationSettings, SpecError> {
        let keys = PnpKeys {
            distance: self.distance,
            max_tilt: self.max_tilt,
            camera_robot_joints: self.camera_robot_joints.as_deref(),
            rotation_noise: self.rotation_noise,
            position_noise: self.position_noise,
            tries: self.tries,
            ik_restarts: self.ik_restarts,
        };
        let views = PnpViews::from_keys(&keys, units, camera_robot)?;
        let target_robot_joints = match (&self.target_robot_joints, target_robot) {
            (None, _) => None,
            (Some(_), None) => {
                return Err(SpecError::at(
                    "simulation.target_robot_joints",
                    "the target is not carried by a robot, so there are no target-robot joints to set",
                ));
            }
            (Some(q), Some((name, chain))) => Some(target_joints(q, name, chain, units)?),
        };
        Ok(SimulationSettings {
            views,
            target_robot_joints,
        })
    }
}

/// The target robot's joints in SI, checked against its joint count and limits.
fn target_joints(
    q: &[f64],
    robot: &str,
    chain: &Chain,
    units: &Units,
) -> Result<Vec<f64>, SpecError> {
    let key = "simulation.target_robot_joints";
    if q.len() != chain.dof() {
        return Err(SpecError::at(
            key,
            format!(
                "{} joint values given; robot `{robot}` has {} joints",
                q.len(),
                chain.dof()
            ),
        ));
    }
    let si: Vec<f64> = q
        .iter()
        .enumerate()
        .map(|(j, v)| units.joint_to_si(chain, j, *v))
        .collect();
    for (j, (v, limits)) in si.iter().zip(chain.joint_limits()).enumerate() {
        if !v.is_finite() {
            return Err(SpecError::at(
                format!("{key}[{j}]"),
                "expected a finite joint value",
            ));
        }
        if let Some([lo, hi]) = limits.filter(|[lo, hi]| *v < lo - 1e-12 || *v > hi + 1e-12) {
            // In the file's units, as the user wrote the limits.
            let unit = units.joint_to_si(chain, j, 1.0);
            return Err(SpecError::at(
                format!("{key}[{j}]"),
                format!(
                    "joint {} of robot `{robot}` is {}: outside its limits [{}, {}]",
                    j + 1,
                    q[j],
                    lo / unit,
                    hi / unit
                ),
            ));
        }
    }
    Ok(si)
}
