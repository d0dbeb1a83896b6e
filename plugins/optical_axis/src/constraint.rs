//! The optical-axis constraint.

use std::any::Any;

use armcal_graph::{FrameId, GraphError, RobotId, Values};
use armcal_problem::{
    BuildContext, Constraint, DataError, Dataset, DirectionKind, Linearization, Row, SimError,
    SimOutput, SimPlan, SpecError, System, Unobservable, Weighting, check,
};
use nalgebra::DMatrix;

use crate::spec::{self, SimulationSettings};

/// At least three virtual lines are needed to determine the base-base rotation and the
/// hand-eye axis (section 4.1, step 4).
pub const MIN_LINES: usize = 3;

/// A feature point held on a camera's optical axis (the camera frame's z axis).
///
/// The residual of a row is `(x, y)` of `camera_from_point · 0`: the point's offset across the
/// axis, in metres. Its norm is the mismatch of eqs. (39) and (42),
/// `e = ‖(^P p_T^P − ^P p_E^P) × ^P z_E‖ / ‖^P z_E‖`.
#[derive(Debug, Clone)]
pub struct OpticalAxis {
    /// The camera frame.
    pub camera: FrameId,
    /// The feature-point frame.
    pub point: FrameId,
    /// The camera frame's name.
    pub camera_name: String,
    /// The feature-point frame's name.
    pub point_name: String,
    /// How to simulate the data collection, if the scenario says.
    pub simulation: Option<SimulationSettings>,
    /// Residual standard deviation (m) and robust loss for least-squares solvers.
    pub weighting: Weighting,
}

/// Which robots carry the camera and the feature point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Structure {
    /// The robot whose flange carries the camera (the paper's active robot).
    pub camera_robot: RobotId,
    /// The robot whose flange carries the feature point (the passive robot).
    pub point_robot: RobotId,
}

impl OpticalAxis {
    /// Builds the constraint from its scenario block.
    pub fn from_spec(spec: &toml::Table, ctx: &BuildContext<'_>) -> Result<Self, SpecError> {
        let (raw, simulation) = spec::parse(spec, ctx)?;
        let graph = &ctx.system.graph;
        let camera = graph
            .frame(&raw.camera)
            .map_err(|e| SpecError::at("camera", e.to_string()))?;
        let point = graph
            .frame(&raw.point)
            .map_err(|e| SpecError::at("point", e.to_string()))?;
        if camera == point {
            return Err(SpecError::at(
                "point",
                "the feature point must be a different frame from the camera",
            ));
        }
        let sigma = match raw.sigma {
            None => spec::DEFAULT_SIGMA_M,
            Some(s) => ctx
                .units
                .length_to_si(check::positive("sigma", s, "length")?),
        };
        check::loss(raw.loss)?;
        Ok(OpticalAxis {
            camera,
            point,
            camera_name: raw.camera,
            point_name: raw.point,
            simulation,
            weighting: Weighting {
                sigma,
                loss: raw.loss,
            },
        })
    }

    /// The robots carrying the camera and the point; an error if either is not on a robot or
    /// both are on the same one.
    pub fn structure(&self, system: &System) -> Result<Structure, String> {
        let camera_robot = system.robot_carrying(self.camera).ok_or_else(|| {
            format!(
                "camera frame `{}` is not carried by any robot's flange",
                self.camera_name
            )
        })?;
        let point_robot = system.robot_carrying(self.point).ok_or_else(|| {
            format!(
                "feature point `{}` is not carried by any robot's flange",
                self.point_name
            )
        })?;
        if camera_robot.id == point_robot.id {
            return Err(format!(
                "camera `{}` and point `{}` are both on robot `{}`; the optical-axis method needs two robots",
                self.camera_name, self.point_name, camera_robot.name
            ));
        }
        Ok(Structure {
            camera_robot: camera_robot.id,
            point_robot: point_robot.id,
        })
    }
}

impl Constraint for OpticalAxis {
    fn kind(&self) -> &'static str {
        crate::KIND
    }

    fn label(&self) -> String {
        format!("optical_axis({} → {})", self.camera_name, self.point_name)
    }

    fn residual_dim(&self) -> usize {
        2
    }

    fn frames(&self) -> Vec<(&'static str, FrameId)> {
        vec![("camera", self.camera), ("point", self.point)]
    }

    fn check(&self, _system: &System, data: &Dataset) -> Result<(), DataError> {
        let groups = data.groups();
        if groups.len() < MIN_LINES {
            return Err(DataError::TooFew {
                what: "virtual constraints (distinct values of column `constraint`)".into(),
                needed: MIN_LINES,
                got: groups.len(),
            });
        }
        for (id, rows) in &groups {
            if rows.len() < 2 {
                return Err(DataError::TooFew {
                    what: format!(
                        "feature-point positions on virtual constraint {id} ({})",
                        data.locate(rows[0])
                    ),
                    needed: 2,
                    got: rows.len(),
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
        let camera_from_point =
            system
                .graph
                .transform(self.camera, self.point, values, &row.sample)?;
        let point_in_camera = camera_from_point.translation.vector;
        out[0] = point_in_camera.x;
        out[1] = point_in_camera.y;
        Ok(())
    }

    /// The residual sees the optical axis as an unoriented line, and the camera's position
    /// along it is not determined: the same line with the camera turned half a turn (its axis
    /// reversed) fits equally well. Only what is known besides the data tells them apart: a
    /// camera sees what is in front of it, and its mounting is known to better than a
    /// quarter turn. An estimate that puts most stops behind the camera, or whose optical axis
    /// points more than 90° away from the nominal one (in the frame the camera is mounted on),
    /// is the mirror solution.
    fn implausible(&self, system: &System, values: &Values, rows: &[&Row]) -> Option<String> {
        let depths: Vec<f64> = rows
            .iter()
            .filter_map(|row| {
                let t = system
                    .graph
                    .transform(self.camera, self.point, values, &row.sample)
                    .ok()?;
                Some(t.translation.vector.z)
            })
            .collect();
        let behind = depths.iter().filter(|z| **z <= 0.0).count();
        if 2 * behind > depths.len() {
            return Some(format!(
                "the feature point lies behind the camera at {behind} of {} stops (depth ≤ 0 \
                 along the optical axis): the camera's axis is reversed, a mirror solution the \
                 line fit cannot tell apart; start from a camera orientation closer to the true one",
                depths.len()
            ));
        }
        let (mount, _) = system.graph.parent(self.camera)?;
        let sample = &rows.first()?.sample;
        let axis = |v: &Values| {
            system
                .graph
                .transform(mount, self.camera, v, sample)
                .ok()
                .map(|t| t.rotation * nalgebra::Vector3::z())
        };
        let (estimate, nominal) = (axis(values)?, axis(&system.nominal)?);
        let angle = estimate.angle(&nominal).to_degrees();
        (angle > 90.0).then(|| {
            format!(
                "the camera's optical axis points {angle:.1}° away from the nominal one (more \
                 than a quarter turn): the axis is reversed, a mirror solution the line fit \
                 cannot tell apart; start from a camera orientation closer to the true one"
            )
        })
    }

    fn mismatch_meaning(&self) -> String {
        "distance of the feature point from the camera's axis, eqs. 39–42".into()
    }

    fn weighting(&self) -> Weighting {
        self.weighting
    }

    /// Analytic: with `T = camera_from_point` and a body perturbation `T·Exp([θ; ρ])`, the
    /// point's position `t` moves by `R·ρ`, so `∂(x, y)/∂[θ; ρ] = [0 | R_{xy}]`; the graph gives
    /// `∂T` with respect to every unknown and chain on the path.
    fn linearize(
        &self,
        system: &System,
        values: &Values,
        row: &Row,
        kinematics: bool,
    ) -> Result<Linearization, GraphError> {
        let path = system.graph.transform_jacobian(
            self.camera,
            self.point,
            values,
            &row.sample,
            kinematics,
        )?;
        let r = path.transform.rotation.to_rotation_matrix().into_inner();
        let mut d_r_d_t = DMatrix::zeros(2, 6);
        for i in 0..2 {
            for j in 0..3 {
                d_r_d_t[(i, 3 + j)] = r[(i, j)];
            }
        }
        let t = path.transform.translation.vector;
        Ok(Linearization::through(vec![t.x, t.y], &d_r_d_t, &path))
    }

    fn unobservable(&self, system: &System) -> Vec<Unobservable> {
        let mut out = Vec::new();
        if let Some(x) = system.unknown_at(self.camera) {
            out.extend(Unobservable::about_and_along(
                &x.name,
                &x.parent_name,
                [0.0, 0.0, 1.0],
                "rotation of the camera about its own optical axis: a line has no roll",
                "camera position along its own optical axis: the point's depth is not measured",
            ));
        }
        if let Some(p) = system.unknown_at(self.point) {
            for (i, axis) in [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
                .into_iter()
                .enumerate()
            {
                out.push(Unobservable::along(
                    &p.name,
                    &p.parent_name,
                    DirectionKind::Rotation,
                    axis,
                    format!(
                        "rotation of the feature-point frame about its {} axis: only the point's position is seen",
                        ["x", "y", "z"][i]
                    ),
                ));
            }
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

    fn candidates(
        &self,
        system: &System,
        nominal: &Values,
        plan: &SimPlan,
        rng: &mut dyn rand::RngCore,
    ) -> Result<SimOutput, SimError> {
        crate::simulate::candidates(self, system, nominal, plan, rng)
    }

    fn replay(
        &self,
        system: &System,
        designed_on: &Values,
        truth: &Values,
        design: &[Row],
        plan: &SimPlan,
        rng: &mut dyn rand::RngCore,
    ) -> Result<SimOutput, SimError> {
        crate::simulate::replay(self, system, designed_on, truth, design, plan, rng)
    }

    fn as_any(&self) -> &dyn Any {
        self
    }
}
