//! The `[[constraints]] type = "axxb"` / `"axyb"` block (both take the same keys): the keys
//! of a camera-measured pose ([`PoseSpec`]: `camera`, `target`, `measured`, `moving_robot`,
//! `sigma_rotation`, `sigma_position`, `loss`) and the simulation table below, whose
//! PnP-camera keys are [`PnpKeys`]; its two joints keys take the shape of each robot's role
//! (ranges for the robot that moves, one joint vector for one that holds still).

use armcal_kinematics::Chain;
use armcal_problem::measured_pose::PoseSpec;
use armcal_problem::{SpecError, Units};
use armcal_sim::viewpoint::{PnpKeys, PnpViews};
use serde::Deserialize;

use super::constraint::Hand;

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
    /// The camera robot's joints (angle unit): its sampling box for IK restarts (`[lo, hi]`
    /// per joint; its joint limits by default) when it moves, its joint vector held for the
    /// whole dataset when it holds still (eye-to-hand).
    #[serde(default)]
    camera_robot_joints: Option<toml::Value>,
    /// The target robot's joints (angle unit): its joint vector held for the whole dataset
    /// (the middle of its limits by default) when it holds still, its sampling box when it
    /// moves (eye-to-hand).
    #[serde(default)]
    target_robot_joints: Option<toml::Value>,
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
    /// The joints (rad or m) of the robot carrying the still end; the middle of its joint
    /// limits if `None`.
    pub still_robot_joints: Option<Vec<f64>>,
}

impl RawSimulation {
    /// Checks the block and converts it to SI. `hand` says which end rides on the moving
    /// robot; `moving` is that robot's name and nominal chain, `still_end` those of the robot
    /// carrying the other end (none for an end fixed in the world).
    pub(crate) fn resolve(
        &self,
        units: &Units,
        hand: Hand,
        moving: (&str, &Chain),
        still_end: Option<(&str, &Chain)>,
    ) -> Result<SimulationSettings, SpecError> {
        let (moving_key, moving_value, still_key, still_value) = match hand {
            Hand::Camera => (
                "camera_robot_joints",
                &self.camera_robot_joints,
                "target_robot_joints",
                &self.target_robot_joints,
            ),
            Hand::Target => (
                "target_robot_joints",
                &self.target_robot_joints,
                "camera_robot_joints",
                &self.camera_robot_joints,
            ),
        };
        let ranges: Option<Vec<[f64; 2]>> = moving_value
            .as_ref()
            .map(|v| {
                v.clone().try_into().map_err(|_| {
                    SpecError::at(
                        format!("simulation.{moving_key}"),
                        format!(
                            "robot `{}` carries the {} and moves between stops: expected one `[lo, hi]` range per joint to \
                             sample its poses from (a robot that holds still takes one joint vector)",
                            moving.0,
                            hand.end()
                        ),
                    )
                })
            })
            .transpose()?;
        let keys = PnpKeys {
            distance: self.distance,
            max_tilt: self.max_tilt,
            moving_robot_joints: ranges.as_deref(),
            moving_robot_key: moving_key,
            rotation_noise: self.rotation_noise,
            position_noise: self.position_noise,
            tries: self.tries,
            ik_restarts: self.ik_restarts,
        };
        let views = PnpViews::from_keys(&keys, units, moving)?;
        let key = format!("simulation.{still_key}");
        let still_robot_joints = match (still_value, still_end) {
            (None, _) => None,
            (Some(_), None) => {
                return Err(SpecError::at(
                    key,
                    format!(
                        "the {end} is not carried by a robot, so there are no {end}-robot joints to set",
                        end = hand.other_end()
                    ),
                ));
            }
            (Some(v), Some((name, chain))) => {
                let q: Vec<f64> = v.clone().try_into().map_err(|_| {
                    SpecError::at(
                        key.as_str(),
                        format!(
                            "robot `{name}` carries the {} and holds still: expected one joint value per joint, held for the \
                             whole dataset (the robot that moves takes `[lo, hi]` ranges)",
                            hand.other_end()
                        ),
                    )
                })?;
                Some(still_joints(&q, &key, name, chain, units)?)
            }
        };
        Ok(SimulationSettings {
            views,
            still_robot_joints,
        })
    }
}

/// A still robot's joints (read from `key`) in SI, checked against its joint count and
/// limits.
fn still_joints(
    q: &[f64],
    key: &str,
    robot: &str,
    chain: &Chain,
    units: &Units,
) -> Result<Vec<f64>, SpecError> {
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
