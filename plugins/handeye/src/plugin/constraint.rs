//! The `axxb` and `axyb` constraints: a camera on one robot measures the pose of a target
//! held still by the rest of the system.

use std::any::Any;

use armcal_geometry::Iso3;
use armcal_graph::{FrameId, GraphError, Link, RobotId, UnknownId, Values};
use armcal_problem::measured_pose::{MeasuredDirection, MeasuredPose, PoseWeighting};
use armcal_problem::{
    BuildContext, Column, Constraint, DataError, Dataset, Linearization, Robot, Row, SimError,
    SimOutput, SimPlan, SpecError, System, Unobservable, Weighting,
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

/// Which end of the camera → target loop rides on the robot that moves between stops.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Hand {
    /// Eye-in-hand: the camera rides on the moving robot, the target is held still.
    Camera,
    /// Eye-to-hand: the target rides on the moving robot, the camera is fixed in the world or
    /// on a robot that holds still.
    Target,
}

impl Hand {
    /// `camera` or `target`: the end on the moving robot, in messages.
    pub(crate) fn end(self) -> &'static str {
        match self {
            Hand::Camera => "camera",
            Hand::Target => "target",
        }
    }

    /// The end held still.
    pub(crate) fn other_end(self) -> &'static str {
        match self {
            Hand::Camera => "target",
            Hand::Target => "camera",
        }
    }
}

/// A camera measures `T_camera_target` (columns `camera.x … camera.qz`, or their inverse:
/// the `measured` key) of a target; one of the two rides on a robot that moves between stops
/// (the hand: the camera for eye-in-hand, the target for eye-to-hand) and the rest of the
/// system holds still.
///
/// With `mounted` the end on the hand and `other` the still one, per stop
/// `A_i·X·(mounted_from_other)_i = Y`: `A_i = base_from_flange(q_i)` of the hand,
/// `X = flange_from_mounted`, `Y = base_from_other`.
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
    /// Which way round the `camera.*` columns hold the measured pose.
    pub measured: MeasuredDirection,
    /// Which end rides on the moving robot.
    pub hand: Hand,
    /// The robot that moves: it carries the camera (eye-in-hand) or the target (eye-to-hand).
    pub robot: RobotId,
    /// The other robots whose chains lie on the camera → target path: they hold still.
    pub still: Vec<RobotId>,
    /// The robot carrying the camera, if any.
    pub camera_robot: Option<RobotId>,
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
        let camera_robot = system.robot_carrying(camera).map(|r| r.id);
        let target_robot = system.robot_carrying(target).map(|r| r.id);
        let (robot, hand) = moving_robot(&raw, system, [camera_robot, target_robot], formulation)?;
        let (other, other_name) = match hand {
            Hand::Camera => (target, &raw.target),
            Hand::Target => (camera, &raw.camera),
        };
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
            .unknowns_on_path(robot.base, other)
            .map_err(|e| SpecError::at("target", e.to_string()))?;
        if formulation == Formulation::Axxb && world.is_empty() {
            return Err(SpecError::at(
                hand.other_end(),
                format!(
                    "`axxb` estimates the world side Y = {base}_from_{o} as a nuisance, but the path {base} → {o} crosses no \
                     unknown transform: declare one unknown (e.g. `{base}`), or use `axyb` if the world side is known",
                    base = graph.name(robot.base),
                    o = other_name
                ),
            ));
        }
        let still = chains.into_iter().filter(|r| *r != robot.id).collect();
        let weighting = raw.weighting(&ctx.units)?;
        let chain = |r: RobotId| {
            (
                system.robots[r.0].name.as_str(),
                &system.nominal.chains[r.0],
            )
        };
        let still_end_robot = match hand {
            Hand::Camera => target_robot,
            Hand::Target => camera_robot,
        };
        let simulation = raw
            .simulation
            .as_ref()
            .map(|s| {
                s.resolve(
                    &ctx.units,
                    hand,
                    chain(robot.id),
                    still_end_robot.map(chain),
                )
            })
            .transpose()?;
        Ok(PoseLoop {
            formulation,
            camera,
            target,
            camera_name: raw.camera,
            target_name: raw.target,
            measured: raw.measured,
            hand,
            robot: robot.id,
            still,
            camera_robot,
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
        .with_direction(self.measured)
    }

    /// The end on the moving robot (`mounted`) and the still one (`other`).
    pub(crate) fn mounted_and_other(&self) -> (FrameId, FrameId) {
        match self.hand {
            Hand::Camera => (self.camera, self.target),
            Hand::Target => (self.target, self.camera),
        }
    }

    /// The robot carrying the still end, if any: it holds still with its joints set by the
    /// simulation.
    pub(crate) fn still_end_robot(&self) -> Option<RobotId> {
        match self.hand {
            Hand::Camera => self.target_robot,
            Hand::Target => self.camera_robot,
        }
    }

    /// Row `i`'s measurement as `mounted_from_other`: the measured `camera_from_target` for
    /// eye-in-hand, its inverse for eye-to-hand: the `M_i` of `A_i·X·M_i = Y`.
    pub(crate) fn mounted_from_other(&self, data: &Dataset, i: usize) -> Result<Iso3, DataError> {
        let camera_from_target = self.pose().measured_at(data, i)?;
        Ok(match self.hand {
            Hand::Camera => camera_from_target,
            Hand::Target => camera_from_target.inverse(),
        })
    }

    /// The frames at both ends of `X` (the hand's flange → the end it carries) and of `Y` (the
    /// hand's base → the still end).
    pub(crate) fn ends(&self, system: &System) -> ((FrameId, FrameId), (FrameId, FrameId)) {
        let robot = &system.robots[self.robot.0];
        let (mounted, other) = self.mounted_and_other();
        ((robot.flange, mounted), (robot.base, other))
    }

    /// `camera robot` or `target robot`: the moving robot's role, in messages.
    pub(crate) fn moving_role(&self) -> String {
        format!("{} robot", self.hand.end())
    }

    /// What the data can never separate, with `note` appended to each description (a
    /// solver's own consequence, e.g. "kept at their initial values").
    pub(crate) fn structural(&self, system: &System, note: &str) -> Vec<Unobservable> {
        let ((flange, mounted), (base, other)) = self.ends(system);
        let mut out = Vec::new();
        for (from, to, side) in [
            (flange, mounted, "the hand-eye transform X"),
            (base, other, "the world-side transform Y"),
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

/// The robot that moves between stops and the end it carries: the one `moving_robot` names,
/// else the camera's robot (eye-in-hand), else the target's (eye-to-hand), given the robots
/// carrying the camera and the target.
fn moving_robot<'s>(
    raw: &RawSpec,
    system: &'s System,
    [camera_robot, target_robot]: [Option<RobotId>; 2],
    formulation: Formulation,
) -> Result<(&'s Robot, Hand), SpecError> {
    let robot = match &raw.moving_robot {
        Some(name) => {
            let r = system
                .robots
                .iter()
                .find(|r| r.name == *name)
                .ok_or_else(|| {
                    let names: Vec<&str> =
                        system.robots.iter().map(|r| r.name.as_str()).collect();
                    SpecError::at(
                        "moving_robot",
                        format!("no robot `{name}`; the robots are {}", names.join(", ")),
                    )
                })?;
            if Some(r.id) != camera_robot && Some(r.id) != target_robot {
                return Err(SpecError::at(
                    "moving_robot",
                    format!(
                        "robot `{name}` carries neither the camera `{}` nor the target `{}`: the moving robot is the one \
                         whose flange carries one of them",
                        raw.camera, raw.target
                    ),
                ));
            }
            r
        }
        None => camera_robot.or(target_robot).map(|r| &system.robots[r.0]).ok_or_else(|| {
            SpecError::at(
                "camera",
                format!(
                    "neither the camera `{}` nor the target `{}` is carried by a robot's flange: `{}` needs one of them on \
                     the robot that moves between stops (the camera for eye-in-hand, the target for eye-to-hand)",
                    raw.camera,
                    raw.target,
                    formulation.kind()
                ),
            )
        })?,
    };
    let hand = if camera_robot == Some(robot.id) {
        Hand::Camera
    } else {
        Hand::Target
    };
    Ok((robot, hand))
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
                    // The other end's robot moving is either AXB = YCZ or the roles swapped.
                    let swap = if Some(*r) == self.still_end_robot() {
                        format!(
                            "; if `{}` is the robot that moves and `{}` holds still, say `moving_robot = \"{}\"`",
                            robot.name, system.robots[self.robot.0].name, robot.name
                        )
                    } else {
                        String::new()
                    };
                    return Err(DataError::BadRow {
                        location: data.locate(i),
                        message: format!(
                            "robot `{}` moved: joint {} ({}.q{}) is {b} here but {a} in the first row ({}), more than {STILL_TOLERANCE} rad; \
                             `{}` needs the {} side held still for the whole dataset. A {} that moves as well is AXB = YCZ: \
                             use the `axbycz` constraint{swap}",
                            robot.name,
                            j + 1,
                            robot.name,
                            j + 1,
                            data.locate(0),
                            self.kind(),
                            self.hand.other_end(),
                            self.hand.other_end(),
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
                "distinct poses of the {} `{}` (repeated stops add no motion)",
                self.moving_role(),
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
