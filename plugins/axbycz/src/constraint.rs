//! The `axbycz` constraint: a camera on one arm measures the pose of a target on another.

use std::any::Any;

use armcal_geometry::Iso3;
use armcal_graph::{FrameId, GraphError, RobotId, Values};
use armcal_problem::measured_pose::{self, MeasuredDirection, MeasuredPose};
use armcal_problem::{
    BuildContext, Column, Constraint, DataError, Dataset, Linearization, Robot, Row, SimError,
    SimOutput, SimPlan, SpecError, System, Unobservable, Weighting,
};

use crate::spec::{RawSpec, SimulationSettings};

/// The prefix of the measurement columns: `camera.x, camera.y, camera.z, camera.qw, camera.qx,
/// camera.qy, camera.qz` hold `camera_from_target` (metres, Hamilton quaternion).
pub const COLUMN_PREFIX: &str = measured_pose::CAMERA_PREFIX;

/// Fewest distinct configurations of each arm: for a fixed passive configuration `C`,
/// `Y' = Y·M`, `Z' = C⁻¹·M⁻¹·C·Z` leaves every equation unchanged (any `M`); a second
/// configuration restricts `M` to the screw motions commuting with `C₁·C₂⁻¹` (one rotation
/// and one translation), a third with another axis removes those. The same holds for the
/// active arm with `X` and `Y`.
pub const MIN_CONFIGURATIONS: usize = 3;

/// Two joint vectors closer than this in every joint (rad, or m for prismatic joints) are the
/// same configuration: joint noise of a still arm is far below it, a deliberate move far above.
pub const CONFIGURATION_TOLERANCE: f64 = 1e-3;

/// `A_i·X·B_i = Y·C_i·Z`: the camera measures `B_i = camera_from_target` at each stop.
///
/// The residual of a row is `Log(B_i⁻¹·camera_from_target(predicted))` (6 rows, `[θ; ρ]`), the
/// rotation rows scaled by `σ_position/σ_rotation` so that one weighting σ = `σ_position`
/// serves all six ([`MeasuredPose`]). The mismatch is the distance between the measured and
/// the predicted target origins.
#[derive(Debug, Clone)]
pub struct Axbycz {
    /// The camera frame, and its name.
    pub camera: FrameId,
    pub camera_name: String,
    /// The target frame (z axis = plate normal), and its name.
    pub target: FrameId,
    pub target_name: String,
    /// Which way round the `camera.*` columns hold the measured pose (the `measured` key).
    pub measured: MeasuredDirection,
    /// The robot whose flange carries the camera (the active arm, `A`).
    pub camera_robot: RobotId,
    /// The robot whose flange carries the target (the passive arm, `C`).
    pub target_robot: RobotId,
    /// One standard deviation of the measured rotation, per axis (rad).
    pub sigma_rotation: f64,
    /// One standard deviation of the measured position, per axis (m).
    pub sigma_position: f64,
    /// Residual σ (m) and robust loss for least-squares solvers.
    pub weighting: Weighting,
    /// How to simulate the data collection, if the scenario says.
    pub simulation: Option<SimulationSettings>,
}

impl Axbycz {
    /// Builds the constraint from its scenario block; the camera and the target must hang
    /// below the flanges of two different robots.
    pub fn from_spec(table: &toml::Table, ctx: &BuildContext<'_>) -> Result<Self, SpecError> {
        let parsed: RawSpec = armcal_problem::parse_spec(table)?;
        let weighting = parsed.weighting(&ctx.units)?;
        let system = ctx.system;
        let (camera, target) = parsed.frames(system)?;
        let carrier = |key: &str, f: FrameId, name: &str| {
            system.robot_carrying(f).map(|r| r.id).ok_or_else(|| {
                SpecError::at(
                    key,
                    format!(
                        "frame `{name}` is not carried by any robot's flange: AXB = YCZ needs the camera on one arm (A) and the target on another (C)"
                    ),
                )
            })
        };
        if let Some(name) = &parsed.moving_robot {
            return Err(SpecError::at(
                "moving_robot",
                format!(
                    "AXB = YCZ moves both arms between configurations, so no one robot `{name}` is the moving one; \
                     a camera on one robot viewing a target the other holds still is `axyb` (or `axxb`), which takes `moving_robot`"
                ),
            ));
        }
        let camera_robot = carrier("camera", camera, &parsed.camera)?;
        let target_robot = carrier("target", target, &parsed.target)?;
        if camera_robot == target_robot {
            return Err(SpecError::at(
                "target",
                format!(
                    "the camera `{}` and the target `{}` are both on robot `{}`: AXB = YCZ needs two arms",
                    parsed.camera, parsed.target, system.robots[camera_robot.0].name
                ),
            ));
        }
        let robot = |r: RobotId| {
            (
                system.robots[r.0].name.as_str(),
                &system.nominal.chains[r.0],
            )
        };
        let simulation = parsed
            .simulation
            .as_ref()
            .map(|s| s.resolve(&ctx.units, robot(camera_robot), robot(target_robot)))
            .transpose()?;
        Ok(Axbycz {
            camera,
            target,
            camera_name: parsed.camera,
            target_name: parsed.target,
            measured: parsed.measured,
            camera_robot,
            target_robot,
            sigma_rotation: weighting.sigma_rotation,
            sigma_position: weighting.sigma_position,
            weighting: weighting.into(),
            simulation,
        })
    }

    /// Metres per radian between the rotation and the position rows: `σ_position/σ_rotation`.
    pub fn rotation_scale(&self) -> f64 {
        self.sigma_position / self.sigma_rotation
    }

    /// The camera → target relation the rows measure.
    pub fn pose(&self) -> MeasuredPose<'_> {
        MeasuredPose::new(
            self.camera,
            self.target,
            [&self.camera_name, &self.target_name],
            self.rotation_scale(),
        )
        .with_direction(self.measured)
    }

    /// The measured `camera_from_target` of a row.
    pub fn measured(&self, row: &Row) -> Result<Iso3, String> {
        self.pose().measured(row)
    }

    /// The active arm (carrying the camera).
    pub fn camera_robot<'s>(&self, system: &'s System) -> &'s Robot {
        &system.robots[self.camera_robot.0]
    }

    /// The passive arm (carrying the target).
    pub fn target_robot<'s>(&self, system: &'s System) -> &'s Robot {
        &system.robots[self.target_robot.0]
    }

    /// The three segments of the loop that AXB = YCZ sees as single transforms, as
    /// `(letter, from, to)`: `X` = active flange → camera, `Y` = active base → passive base,
    /// `Z` = passive flange → target.
    pub fn segments(&self, system: &System) -> [(&'static str, FrameId, FrameId); 3] {
        let (a, p) = (self.camera_robot(system), self.target_robot(system));
        [
            ("X", a.flange, self.camera),
            ("Y", a.base, p.base),
            ("Z", p.flange, self.target),
        ]
    }
}

/// How many distinct joint configurations (up to [`CONFIGURATION_TOLERANCE`]) a robot takes,
/// counting no further than `enough`.
fn distinct_configurations(data: &Dataset, robot: RobotId, enough: usize) -> usize {
    let mut seen: Vec<&[f64]> = Vec::with_capacity(enough);
    for row in &data.rows {
        let Some(q) = row.sample.joints.get(robot.0) else {
            continue;
        };
        let new = seen.iter().all(|s| {
            s.len() != q.len()
                || s.iter()
                    .zip(q.iter())
                    .any(|(x, y)| (x - y).abs() > CONFIGURATION_TOLERANCE)
        });
        if new {
            seen.push(q);
            if seen.len() >= enough {
                break;
            }
        }
    }
    seen.len()
}

impl Constraint for Axbycz {
    fn kind(&self) -> &'static str {
        crate::KIND
    }

    fn label(&self) -> String {
        format!("axbycz({} → {})", self.camera_name, self.target_name)
    }

    fn residual_dim(&self) -> usize {
        6
    }

    fn frames(&self) -> Vec<(&'static str, FrameId)> {
        vec![("camera", self.camera), ("target", self.target)]
    }

    fn columns(&self) -> Vec<Column> {
        MeasuredPose::columns()
    }

    /// Every row's pose decodes, and each arm takes at least [`MIN_CONFIGURATIONS`] distinct
    /// configurations (so that `Y` and `Z`, and `X` and `Y`, separate).
    fn check(&self, system: &System, data: &Dataset) -> Result<(), DataError> {
        if data.rows.len() < MIN_CONFIGURATIONS {
            return Err(DataError::TooFew {
                what: "stops (rows) of an axbycz constraint".into(),
                needed: MIN_CONFIGURATIONS,
                got: data.rows.len(),
            });
        }
        for (i, row) in data.rows.iter().enumerate() {
            self.pose().measured_at(data, i)?;
            for robot in [self.camera_robot, self.target_robot] {
                let dof = system.nominal.chains[robot.0].dof();
                let got = row.sample.joints.get(robot.0).map_or(0, Vec::len);
                if got != dof {
                    return Err(DataError::BadRow {
                        location: data.locate(i),
                        message: format!(
                            "robot `{}` has {dof} joints, the row gives {got} values",
                            system.robots[robot.0].name
                        ),
                    });
                }
            }
        }
        for (robot, separates) in [
            (self.target_robot, "Y and Z separate"),
            (self.camera_robot, "X and Y separate"),
        ] {
            let got = distinct_configurations(data, robot, MIN_CONFIGURATIONS);
            if got < MIN_CONFIGURATIONS {
                return Err(DataError::TooFew {
                    what: format!(
                        "distinct configurations of robot `{}` (joints differing by more than {CONFIGURATION_TOLERANCE} rad), so that {separates}",
                        system.robots[robot.0].name
                    ),
                    needed: MIN_CONFIGURATIONS,
                    got,
                });
            }
        }
        Ok(())
    }

    fn residual(
        &self,
        system: &System,
        values: &Values,
        row: &Row,
        out: &mut [f64],
    ) -> Result<(), GraphError> {
        self.pose().residual(system, values, row, out)
    }

    /// The distance (m) between the measured and the predicted target origin in the camera.
    fn mismatch(&self, system: &System, values: &Values, row: &Row) -> Result<f64, GraphError> {
        self.pose().mismatch(system, values, row)
    }

    fn mismatch_meaning(&self) -> String {
        MeasuredPose::MISMATCH_MEANING.into()
    }

    fn weighting(&self) -> Weighting {
        self.weighting
    }

    /// Analytic, through [`MeasuredPose::linearize`]: `∂r/∂ε = S·J_r⁻¹(r)·M` with `M` the
    /// graph's path Jacobian of `camera_from_target`.
    fn linearize(
        &self,
        system: &System,
        values: &Values,
        row: &Row,
        kinematics: bool,
    ) -> Result<Linearization, GraphError> {
        self.pose().linearize(system, values, row, kinematics)
    }

    /// With generic motions AXB = YCZ determines `X`, `Y` and `Z` fully: nothing is structurally
    /// unobservable. What it can never separate is two unknowns on the same segment of the
    /// loop (e.g. a tool and a camera both unknown below the flange): only their product.
    fn unobservable(&self, system: &System) -> Vec<Unobservable> {
        let mut out = Vec::new();
        for (letter, from, to) in self.segments(system) {
            let Ok(ids) = system.graph.unknowns_on_path(from, to) else {
                continue;
            };
            if ids.len() < 2 {
                continue;
            }
            let names: Vec<&str> = ids
                .iter()
                .map(|id| system.unknowns[id.0].name.as_str())
                .collect();
            out.push(Unobservable {
                parameter: names.join(" · "),
                description: format!(
                    "AXB = YCZ sees the path `{}` → `{}` ({letter}) as one transform: only the product of {} is determined",
                    system.graph.name(from),
                    system.graph.name(to),
                    names.join(", ")
                ),
                direction: None,
            });
        }
        out
    }

    fn simulate(
        &self,
        system: &System,
        truth: &Values,
        plan: &SimPlan,
        rng: &mut dyn rand::RngCore,
    ) -> Result<SimOutput, SimError> {
        crate::simulate::simulate(self, system, truth, plan, rng)
    }

    /// The simulation on the nominal system without PnP or joint noise.
    fn candidates(
        &self,
        system: &System,
        nominal: &Values,
        plan: &SimPlan,
        rng: &mut dyn rand::RngCore,
    ) -> Result<SimOutput, SimError> {
        let mut exact = self.clone();
        if let Some(s) = &mut exact.simulation {
            s.views.rotation_noise = 0.0;
            s.views.position_noise = 0.0;
        }
        let plan = plan.without_joint_noise();
        crate::simulate::simulate(&exact, system, nominal, &plan, rng)
    }

    fn as_any(&self) -> &dyn Any {
        self
    }
}
