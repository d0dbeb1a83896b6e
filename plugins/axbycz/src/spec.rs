//! The `[[constraints]] type = "axbycz"` block.

use armcal_problem::{Loss, SpecError, Units};
use serde::Deserialize;

/// The default `sigma_rotation`: 0.05°, the rotation error of a PnP pose of a checkerboard at
/// 0.3–0.6 m (corner noise of about 0.1 px).
pub const DEFAULT_SIGMA_ROTATION_RAD: f64 = 0.05 * std::f64::consts::PI / 180.0;
/// The default `sigma_position`: 0.3 mm, the same pose's position error (depth-dominated).
pub const DEFAULT_SIGMA_POSITION_M: f64 = 3e-4;
/// The default `simulation.max_tilt`: 30°, a checkerboard still detected reliably.
pub const DEFAULT_MAX_TILT_RAD: f64 = 30.0 * std::f64::consts::PI / 180.0;
/// The default `simulation.max_facing_angle`: 60° between the target's normal and the direction
/// from the target to the camera robot's shoulder.
pub const DEFAULT_MAX_FACING_RAD: f64 = 60.0 * std::f64::consts::PI / 180.0;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawSpec {
    /// Name of the frame that measures (below the active arm's flange).
    pub camera: String,
    /// Name of the frame it measures (below the passive arm's flange).
    pub target: String,
    /// PnP accuracy of `camera_from_target`: σ of each rotation coordinate (angle unit) …
    #[serde(default)]
    pub sigma_rotation: Option<f64>,
    /// … and of each position coordinate (length unit).
    #[serde(default)]
    pub sigma_position: Option<f64>,
    /// `lm`'s robust loss on each stop's whitened 6-vector.
    #[serde(default)]
    pub loss: Loss,
    /// `[constraints.simulation]`.
    #[serde(default)]
    pub simulation: Option<RawSimulation>,
}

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
    #[serde(default = "twenty")]
    tries: usize,
    /// Random IK restarts for each viewpoint.
    #[serde(default = "four")]
    ik_restarts: usize,
}

fn twenty() -> usize {
    20
}

fn four() -> usize {
    4
}

/// How to simulate the stops, in SI units.
#[derive(Debug, Clone, PartialEq)]
pub struct SimulationSettings {
    /// Camera-to-target distance range (m).
    pub distance: [f64; 2],
    /// Largest tilt of the viewing ray from the plate normal (rad).
    pub max_tilt: f64,
    /// Largest angle between the target's normal and the direction to the camera robot's
    /// shoulder (rad).
    pub max_facing_angle: f64,
    /// Sampling box of the camera robot's joints (rad); its joint limits if `None`.
    pub camera_robot_joints: Option<Vec<[f64; 2]>>,
    /// Sampling box of the target robot's joints (rad); its joint limits if `None`.
    pub target_robot_joints: Option<Vec<[f64; 2]>>,
    /// PnP rotation noise σ per axis (rad), applied as `armcal_sim::noisy_pose` does.
    pub rotation_noise: f64,
    /// PnP position noise σ per axis (m).
    pub position_noise: f64,
    /// Viewpoints tried per camera pose.
    pub tries: usize,
    /// IK restarts per viewpoint.
    pub ik_restarts: usize,
}

/// A positive finite number, or an error at `key` saying what it is.
fn positive(key: &str, value: f64, what: &str) -> Result<f64, SpecError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(SpecError::at(
            key,
            format!("expected a positive {what}, got {value}"),
        ))
    }
}

fn non_negative(key: &str, value: f64, what: &str) -> Result<f64, SpecError> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(SpecError::at(
            key,
            format!("expected a {what} ≥ 0, got {value}"),
        ))
    }
}

fn angle_box(units: &Units, ranges: &Option<Vec<[f64; 2]>>) -> Option<Vec<[f64; 2]>> {
    ranges.as_ref().map(|r| {
        r.iter()
            .map(|[lo, hi]| [units.angle_to_si(*lo), units.angle_to_si(*hi)])
            .collect()
    })
}

impl RawSimulation {
    fn resolve(&self, units: &Units) -> Result<SimulationSettings, SpecError> {
        let [lo, hi] = self.distance;
        if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && hi >= lo) {
            return Err(SpecError::at(
                "simulation.distance",
                format!("expected [lo, hi] with 0 < lo ≤ hi, got [{lo}, {hi}]"),
            ));
        }
        let half_turn = std::f64::consts::PI;
        let angle = |key: &str, v: Option<f64>, default: f64| -> Result<f64, SpecError> {
            let Some(v) = v else { return Ok(default) };
            let rad = units.angle_to_si(v);
            if rad.is_finite() && rad > 0.0 && rad < half_turn {
                Ok(rad)
            } else {
                Err(SpecError::at(
                    key,
                    format!("expected an angle in (0, 180°), got {v}"),
                ))
            }
        };
        if self.tries == 0 {
            return Err(SpecError::at("simulation.tries", "expected at least 1"));
        }
        Ok(SimulationSettings {
            distance: [units.length_to_si(lo), units.length_to_si(hi)],
            max_tilt: angle("simulation.max_tilt", self.max_tilt, DEFAULT_MAX_TILT_RAD)?,
            max_facing_angle: angle(
                "simulation.max_facing_angle",
                self.max_facing_angle,
                DEFAULT_MAX_FACING_RAD,
            )?,
            camera_robot_joints: angle_box(units, &self.camera_robot_joints),
            target_robot_joints: angle_box(units, &self.target_robot_joints),
            rotation_noise: units.angle_to_si(non_negative(
                "simulation.rotation_noise",
                self.rotation_noise,
                "angle",
            )?),
            position_noise: units.length_to_si(non_negative(
                "simulation.position_noise",
                self.position_noise,
                "length",
            )?),
            tries: self.tries,
            ik_restarts: self.ik_restarts,
        })
    }
}

/// The block in SI units.
pub(crate) struct Parsed {
    pub camera: String,
    pub target: String,
    pub sigma_rotation: f64,
    pub sigma_position: f64,
    pub loss: Loss,
    pub simulation: Option<SimulationSettings>,
}

pub(crate) fn parse(table: &toml::Table, units: &Units) -> Result<Parsed, SpecError> {
    let raw: RawSpec = armcal_problem::parse_spec(table)?;
    let sigma_rotation = match raw.sigma_rotation {
        None => DEFAULT_SIGMA_ROTATION_RAD,
        Some(v) => units.angle_to_si(positive("sigma_rotation", v, "angle")?),
    };
    let sigma_position = match raw.sigma_position {
        None => DEFAULT_SIGMA_POSITION_M,
        Some(v) => units.length_to_si(positive("sigma_position", v, "length")?),
    };
    if let Loss::Huber { scale } | Loss::Cauchy { scale } = raw.loss {
        positive("loss.scale", scale, "scale (in units of sigma)")?;
    }
    let simulation = raw
        .simulation
        .as_ref()
        .map(|s| s.resolve(units))
        .transpose()?;
    Ok(Parsed {
        camera: raw.camera,
        target: raw.target,
        sigma_rotation,
        sigma_position,
        loss: raw.loss,
        simulation,
    })
}
