//! The `axxb` and `axyb` constraints: a camera on one robot measures the pose of a target
//! held still by the rest of the system.

use std::any::Any;

use armcal_graph::{FrameId, GraphError, Link, RobotId, UnknownId, Values};
use armcal_problem::measured_pose::{MeasuredPose, PoseWeighting};
use armcal_problem::{
    BuildContext, Column, Constraint, DataError, Dataset, Linearization, Row, SimError, SimOutput,
    SimPlan, SpecError, System, Unobservable, Weighting,
};

use super::spec::{RawSpec, SimulationSettings};

/// The fewest stops: two motions about different axes need three poses (Tsai–Lenz, Shah).
pub(crate) const MIN_STOPS: usize = 3;

/// How far (rad, or m for a prismatic joint) a joint of a robot that should hold still may
/// move between rows: two ticks of a 17-bit encoder. More is a moving target.
pub(crate) const STILL_TOLERANCE: f64 = 1e-4;

/// Two camera-robot poses closer than this (rad per joint) are the same stop.
const DISTINCT_TOLERANCE: f64 = 1e-9;

/// Which equation the data are read as; the measurement, residual and simulation are shared.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Formulation {
    /// `A_i⁻¹·A_j·X = X·B_i⁻¹·B_j`: hand-eye from relative motions; the world side is a
    /// nuisance.
    Axxb,
    /// `A_i·X = Y·B_i`: hand-eye and robot-world from absolute poses.
    Axyb,
}

impl Formulation {
    /// The registry name.
    pub(crate) fn kind(self) -> &'static str {
        match self {
            Formulation::Axxb => super::AXXB,
            Formulation::Axyb => super::AXYB,
        }
    }
}

/// A camera carried by one robot (the hand) measures `T_camera_target` (columns
/// `camera.x … camera.qz`) of a target that the rest of the system holds still.
///
/// The residual of a row is the 6-dof `Log(T_measured⁻¹·T_predicted)` of the camera → target
/// transform predicted through the frame graph (rotation rows scaled by σ_pos/σ_rot, so one
/// σ = σ_pos whitens all six; [`MeasuredPose`]): the maximum-likelihood form of both
/// `A·X = X·B` and `A·X = Y·B` under Gaussian PnP noise — (AXYB-2) of
/// `docs/constraints/axyb.md`, (AXXB-2) of `docs/constraints/axxb.md`.
#[derive(Debug, Clone)]
pub(crate) struct PoseLoop {
    /// `axxb` or `axyb`.
    pub formulation: Formulation,
    /// The camera frame.
    pub camera: FrameId,
    /// The target frame.
    pub target: FrameId,
    /// The camera frame's name.
    pub camera_name: String,
    /// The target frame's name.
    pub target_name: String,
    /// The robot carrying the camera: the one that moves.
    pub robot: RobotId,
    /// The other robots whose chains lie on the camera → target path: they hold still.
    pub still: Vec<RobotId>,
    /// The robot carrying the target, if any.
    pub target_robot: Option<RobotId>,
    /// σ of each measured rotation and position coordinate (rad, m), and the robust loss of
    /// each row's residual.
    pub weighting: PoseWeighting,
    /// How to simulate the stops, if the scenario says.
    pub simulation: Option<SimulationSettings>,
}

impl PoseLoop {
    /// Builds the constraint from its scenario block.
    pub(crate) fn from_spec(
        formulation: Formulation,
        block: &toml::Table,
        ctx: &BuildContext<'_>,
    ) -> Result<Self, SpecError> {
        let raw: RawSpec = armcal_problem::parse_spec(block)?;
        let system = ctx.system;
        let graph = &system.graph;
        let (camera, target) = raw.frames(system)?;
        if camera == target {
            return Err(SpecError::at(
                "target",
                "the target must be a different frame from the camera",
            ));
        }
        let robot = system.robot_carrying(camera).ok_or_else(|| {
            SpecError::at(
                "camera",
                format!(
                    "frame `{}` is not carried by any robot's flange; `{}` is eye-in-hand: the camera rides on the robot that moves \
                     (for a camera fixed in the world use `armcal handeye --eye-to-hand`)",
                    raw.camera,
                    formulation.kind()
                ),
            )
        })?;
        let chains: Vec<RobotId> = graph
            .path(camera, target)
            .map_err(|e| SpecError::at("target", e.to_string()))?
            .steps
            .iter()
            .filter_map(|s| match graph.edge(s.edge).2 {
                Link::Chain(r) => Some(*r),
                _ => None,
            })
            .collect();
        if !chains.contains(&robot.id) {
            return Err(SpecError::at(
                "target",
                format!(
                    "target `{}` moves with the camera (both below robot `{}`'s flange): the camera would always see it in the same pose",
                    raw.target, robot.name
                ),
            ));
        }
        // AX = XB never sees the world side; its maximum-likelihood residual needs it free, or a
        // wrong nominal world side would bias X silently.
        let world = graph
            .unknowns_on_path(robot.base, target)
            .map_err(|e| SpecError::at("target", e.to_string()))?;
        if formulation == Formulation::Axxb && world.is_empty() {
            return Err(SpecError::at(
                "target",
                format!(
                    "`axxb` estimates the world side Y = {base}_from_{t} as a nuisance, but the path {base} → {t} crosses no \
                     unknown transform: declare one unknown (e.g. `{base}`), or use `axyb` if the world side is known",
                    base = graph.name(robot.base),
                    t = raw.target
                ),
            ));
        }
        let still = chains.into_iter().filter(|r| *r != robot.id).collect();
        let target_robot = system.robot_carrying(target).map(|r| r.id);
        let weighting = raw.weighting(&ctx.units)?;
        let chain = |r: RobotId| {
            (
                system.robots[r.0].name.as_str(),
                &system.nominal.chains[r.0],
            )
        };
        let simulation = raw
            .simulation
            .as_ref()
            .map(|s| s.resolve(&ctx.units, chain(robot.id), target_robot.map(chain)))
            .transpose()?;
        Ok(PoseLoop {
            formulation,
            camera,
            target,
            camera_name: raw.camera,
            target_name: raw.target,
            robot: robot.id,
            still,
            target_robot,
            weighting,
            simulation,
        })
    }

    /// The camera → target relation the rows measure.
    pub(crate) fn pose(&self) -> MeasuredPose<'_> {
        MeasuredPose::new(
            self.camera,
            self.target,
            [&self.camera_name, &self.target_name],
            self.weighting.rotation_scale(),
        )
    }

    /// The frames at both ends of `X` (the hand's flange → camera) and of `Y` (the hand's
    /// base → target).
    pub(crate) fn ends(&self, system: &System) -> ((FrameId, FrameId), (FrameId, FrameId)) {
        let robot = &system.robots[self.robot.0];
        ((robot.flange, self.camera), (robot.base, self.target))
    }

    /// What the data can never separate, with `note` appended to each description (a
    /// solver's own consequence, e.g. "kept at their initial values").
    pub(crate) fn structural(&self, system: &System, note: &str) -> Vec<Unobservable> {
        let ((flange, camera), (base, target)) = self.ends(system);
        let mut out = Vec::new();
        for (from, to, side) in [
            (flange, camera, "the hand-eye transform X"),
            (base, target, "the world-side transform Y"),
        ] {
            let ids = system.graph.unknowns_on_path(from, to).unwrap_or_default();
            if ids.len() >= 2 {
                out.push(composite(system, &ids, from, to, side, note));
            }
        }
        for r in &self.still {
            let robot = &system.robots[r.0];
            let free: Vec<&str> = system
                .kinematic_unknowns
                .iter()
                .filter(|k| k.robot == *r)
                .map(|k| k.name.as_str())
                .collect();
            if !free.is_empty() {
                out.push(Unobservable {
                    parameter: format!("{}.kinematics ({} parameters)", robot.name, free.len()),
                    description: format!(
                        "robot `{}` holds still, so its kinematics are seen at one configuration only: at most six \
                         combinations of {} are determined, none while the world-side transform is unknown{note}",
                        robot.name,
                        free.join(", ")
                    ),
                    direction: None,
                });
            }
        }
        out
    }
}

/// The entry for several unknowns on one path of which only the product is observed.
fn composite(
    system: &System,
    ids: &[UnknownId],
    from: FrameId,
    to: FrameId,
    side: &str,
    note: &str,
) -> Unobservable {
    let names: Vec<&str> = ids
        .iter()
        .map(|id| system.unknowns[id.0].name.as_str())
        .collect();
    let composite = format!("{}_from_{}", system.graph.name(from), system.graph.name(to));
    Unobservable {
        parameter: format!(
            "{}: only their composite {composite} is seen",
            names.join(", ")
        ),
        description: format!(
            "{side} crosses the unknowns {}: the measured poses fix their product {composite}, not each one{note}",
            names.join(", ")
        ),
        direction: None,
    }
}

impl Constraint for PoseLoop {
    fn kind(&self) -> &'static str {
        self.formulation.kind()
    }

    fn label(&self) -> String {
        format!(
            "{}({} → {})",
            self.kind(),
            self.camera_name,
            self.target_name
        )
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

    fn check(&self, system: &System, data: &Dataset) -> Result<(), DataError> {
        if data.rows.len() < MIN_STOPS {
            return Err(DataError::TooFew {
                what: format!(
                    "stops (rows) for `{}`: two motions about different axes need three poses",
                    self.kind()
                ),
                needed: MIN_STOPS,
                got: data.rows.len(),
            });
        }
        for i in 0..data.rows.len() {
            self.pose().measured_at(data, i)?;
        }
        let joints = |row: &'_ Row, r: RobotId| -> Vec<f64> {
            row.sample.joints.get(r.0).cloned().unwrap_or_default()
        };
        for r in &self.still {
            let robot = &system.robots[r.0];
            let q0 = joints(&data.rows[0], *r);
            for (i, row) in data.rows.iter().enumerate().skip(1) {
                let q = joints(row, *r);
                let moved = q0
                    .iter()
                    .zip(&q)
                    .enumerate()
                    .find(|(_, (a, b))| (*a - *b).abs() > STILL_TOLERANCE);
                if let Some((j, (a, b))) = moved {
                    return Err(DataError::BadRow {
                        location: data.locate(i),
                        message: format!(
                            "robot `{}` moved: joint {} ({}.q{}) is {b} here but {a} in the first row ({}), more than {STILL_TOLERANCE} rad; \
                             `{}` needs the target side held still for the whole dataset. A target that moves as well is AXB = YCZ: \
                             use the `axbycz` constraint",
                            robot.name,
                            j + 1,
                            robot.name,
                            j + 1,
                            data.locate(0),
                            self.kind()
                        ),
                    });
                }
            }
        }
        let mut distinct: Vec<Vec<f64>> = Vec::with_capacity(MIN_STOPS);
        for row in &data.rows {
            let q = joints(row, self.robot);
            let seen = distinct.iter().any(|d| {
                d.iter()
                    .zip(&q)
                    .all(|(a, b)| (a - b).abs() <= DISTINCT_TOLERANCE)
            });
            if !seen {
                distinct.push(q);
                if distinct.len() == MIN_STOPS {
                    return Ok(());
                }
            }
        }
        Err(DataError::TooFew {
            what: format!(
                "distinct poses of the camera robot `{}` (repeated stops add no motion)",
                system.robots[self.robot.0].name
            ),
            needed: MIN_STOPS,
            got: distinct.len(),
        })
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

    /// The distance between the measured and the predicted target origin in the camera (m):
    /// a rotation error of `X` at the target's distance shows up here too.
    fn mismatch(&self, system: &System, values: &Values, row: &Row) -> Result<f64, GraphError> {
        self.pose().mismatch(system, values, row)
    }

    fn mismatch_meaning(&self) -> String {
        MeasuredPose::MISMATCH_MEANING.into()
    }

    fn weighting(&self) -> Weighting {
        self.weighting.into()
    }

    /// Analytic: `∂r/∂ε = S·J_r⁻¹(r)·M` through the graph's path Jacobian
    /// ([`MeasuredPose::linearize`]).
    fn linearize(
        &self,
        system: &System,
        values: &Values,
        row: &Row,
        kinematics: bool,
    ) -> Result<Linearization, GraphError> {
        self.pose().linearize(system, values, row, kinematics)
    }

    fn unobservable(&self, system: &System) -> Vec<Unobservable> {
        self.structural(system, "")
    }

    fn simulate(
        &self,
        system: &System,
        truth: &Values,
        plan: &SimPlan,
        rng: &mut dyn rand::RngCore,
    ) -> Result<SimOutput, SimError> {
        super::simulate::simulate(self, system, truth, plan, false, rng)
    }

    fn candidates(
        &self,
        system: &System,
        nominal: &Values,
        plan: &SimPlan,
        rng: &mut dyn rand::RngCore,
    ) -> Result<SimOutput, SimError> {
        let plan = plan.without_joint_noise();
        super::simulate::simulate(self, system, nominal, &plan, true, rng)
    }

    fn replay(
        &self,
        system: &System,
        _designed_on: &Values,
        truth: &Values,
        design: &[Row],
        plan: &SimPlan,
        rng: &mut dyn rand::RngCore,
    ) -> Result<SimOutput, SimError> {
        super::simulate::replay(self, system, truth, design, plan, rng)
    }

    fn as_any(&self) -> &dyn Any {
        self
    }
}
