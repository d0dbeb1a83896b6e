//! The `[[constraints]] type = "axbycz"` block: the keys of a camera-measured pose
//! ([`PoseSpec`]: `camera`, `target`, `sigma_rotation`, `sigma_position`, `loss`) and the
//! simulation table below, whose PnP-camera keys are [`PnpKeys`].

use armcal_kinematics::Chain;
use armcal_problem::measured_pose::PoseSpec;
use armcal_problem::{SpecError, Units};
use armcal_sim::viewpoint::{PnpKeys, PnpViews};
use serde::Deserialize;

pub use armcal_problem::measured_pose::{DEFAULT_SIGMA_POSITION_M, DEFAULT_SIGMA_ROTATION_RAD};
pub use armcal_sim::viewpoint::DEFAULT_MAX_TILT_RAD;

/// The default `simulation.max_facing_angle`: 60° between the target's normal and the direction
/// from the target to the camera robot's shoulder.
pub const DEFAULT_MAX_FACING_RAD: f64 = 60.0 * std::f64::consts::PI / 180.0;

/// The whole block.
pub(crate) type RawSpec = PoseSpec<RawSimulation>;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawSimulation {
    /// Viewing distance range `[lo, hi]`, camera origin to target origin (length unit).
    distance: [f64; 2],
    /// Cone of viewing rays about the plate normal, half-angle (angle unit).
    #[serde(default)]
    max_tilt: Option<f64>,
    /// Cone about the direction to the camera robot that the target's normal must lie in for
    /// a target-robot configuration to be used, half-angle (angle unit).
    #[serde(default)]
    max_facing_angle: Option<f64>,
    /// `[lo, hi]` per joint of the camera robot, for IK restarts (angle unit).
    #[serde(default)]
    camera_robot_joints: Option<Vec<[f64; 2]>>,
    /// `[lo, hi]` per joint of the target robot, where its configurations are drawn (angle unit).
    #[serde(default)]
    target_robot_joints: Option<Vec<[f64; 2]>>,
    /// Measurement noise of the simulated PnP: rotation σ per axis (angle unit) …
    #[serde(default)]
    rotation_noise: f64,
    /// … and position σ per axis (length unit).
    #[serde(default)]
    position_noise: f64,
    /// Drawn viewpoints per camera view before the view is given up.
    #[serde(default = "PnpKeys::default_tries")]
    tries: usize,
    /// Random IK restarts for each viewpoint.
    #[serde(default = "PnpKeys::default_ik_restarts")]
    ik_restarts: usize,
}

/// How to simulate the stops, in SI units.
#[derive(Debug, Clone, PartialEq)]
pub struct SimulationSettings {
    /// The camera's views of the target (distance, tilt, the camera robot's sampling box,
    /// tries, IK restarts) and the PnP noise of its measurements.
    pub views: PnpViews,
    /// Largest angle between the target's normal and the direction to the camera robot's
    /// shoulder (rad).
    pub max_facing_angle: f64,
    /// Sampling box of the target robot's joints (rad); its joint limits if `None`.
    pub target_robot_joints: Option<Vec<[f64; 2]>>,
}

impl RawSimulation {
    /// Checks the table and converts it to SI; `camera_robot` and `target_robot` are the
    /// names and nominal chains of the robots carrying the camera and the target.
    pub(crate) fn resolve(
        &self,
        units: &Units,
        camera_robot: (&str, &Chain),
        (target_name, target_chain): (&str, &Chain),
    ) -> Result<SimulationSettings, SpecError> {
        let keys = PnpKeys {
            distance: self.distance,
            max_tilt: self.max_tilt,
            moving_robot_joints: self.camera_robot_joints.as_deref(),
            moving_robot_key: "camera_robot_joints",
            rotation_noise: self.rotation_noise,
            position_noise: self.position_noise,
            tries: self.tries,
            ik_restarts: self.ik_restarts,
        };
        let views = PnpViews::from_keys(&keys, units, camera_robot)?;
        let max_facing_angle = match self.max_facing_angle {
            None => DEFAULT_MAX_FACING_RAD,
            Some(v) => {
                let rad = units.angle_to_si(v);
                if !(rad.is_finite() && rad > 0.0 && rad < std::f64::consts::PI) {
                    return Err(SpecError::at(
                        "simulation.max_facing_angle",
                        format!("expected an angle in (0, 180°), got {v}"),
                    ));
                }
                rad
            }
        };
        let target_robot_joints = self.target_robot_joints.as_ref().map(|r| {
            r.iter()
                .map(|[lo, hi]| [units.angle_to_si(*lo), units.angle_to_si(*hi)])
                .collect::<Vec<_>>()
        });
        armcal_sim::viewpoint::joint_box(target_chain, target_robot_joints.as_deref()).map_err(
            |e| {
                SpecError::at(
                    "simulation.target_robot_joints",
                    format!("robot `{target_name}`: {e}"),
                )
            },
        )?;
        Ok(SimulationSettings {
            views,
            max_facing_angle,
            target_robot_joints,
        })
    }
}
