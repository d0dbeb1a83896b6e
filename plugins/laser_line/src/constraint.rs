//! The laser-line constraint.

use std::any::Any;

use armcal_graph::{FrameId, GraphError, Link, RobotId, Values};
use armcal_problem::{
    BuildContext, Column, Constraint, DataError, Dataset, Linearization, Quantity, Row, SimError,
    SimOutput, SimPlan, SpecError, System, Unobservable, Weighting,
};
use nalgebra::{DMatrix, Vector2};

use crate::beam::{beam_hit, beam_hit_with_jacobian};
use crate::spec::{self, SimulationSettings};

/// Independent equations one laser pose gives on the unknown transforms: its beam is one
/// line in the detector robot's base (4 dof), however many readings lie on it.
pub const EQUATIONS_PER_BEAM: usize = 4;

/// A laser on one arm, a position-sensitive detector (PSD) on the other, reading where the
/// beam hits it (Newman & Osborn 1993; the paper's section 7).
///
/// The residual of a row is the predicted hit of the beam on the detector plane minus the
/// measured one (2 rows, metres, in the detector frame): with `o` and `d` the laser origin and
/// beam direction in the detector frame (`detector_from_laser`),
///
/// ```text
/// r = (o_x − o_z·d_x/d_z − u,  o_y − o_z·d_y/d_z − v)          (LL-2)
/// ```
///
/// (see [`beam_hit`](crate::beam_hit)); its norm, the mismatch, is the distance between the
/// predicted and the measured spot on the detector.
#[derive(Debug, Clone)]
pub struct LaserLine {
    /// The laser frame: its z axis is the beam.
    pub laser: FrameId,
    /// The detector frame: its x-y plane is the sensitive surface, its origin the centre.
    pub detector: FrameId,
    /// The laser frame's name.
    pub laser_name: String,
    /// The detector frame's name.
    pub detector_name: String,
    /// Half the side of the detector's square sensitive area (m).
    pub half_size: f64,
    /// The largest angle between the beam and the detector normal `check` accepts at the
    /// nominal values (rad).
    pub max_incidence: f64,
    /// How to simulate the data collection, if the scenario says.
    pub simulation: Option<SimulationSettings>,
    /// Residual standard deviation (m) and robust loss for least-squares solvers.
    pub weighting: Weighting,
}

/// Which robots carry the laser and the detector.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Structure {
    /// The robot whose flange carries the laser; `None` for a laser fixed in the world
    /// (Newman & Osborn's set-up).
    pub laser_robot: Option<RobotId>,
    /// The robot whose flange carries the detector.
    pub detector_robot: RobotId,
}

impl LaserLine {
    /// Builds the constraint from its scenario block.
    pub fn from_spec(spec: &toml::Table, ctx: &BuildContext<'_>) -> Result<Self, SpecError> {
        let parsed = spec::parse(spec, ctx)?;
        let graph = &ctx.system.graph;
        let laser = graph
            .frame(&parsed.laser)
            .map_err(|e| SpecError::at("laser", e.to_string()))?;
        let detector = graph
            .frame(&parsed.detector)
            .map_err(|e| SpecError::at("detector", e.to_string()))?;
        if laser == detector {
            return Err(SpecError::at(
                "detector",
                "the detector must be a different frame from the laser",
            ));
        }
        let constraint = LaserLine {
            laser,
            detector,
            laser_name: parsed.laser,
            detector_name: parsed.detector,
            half_size: parsed.half_size,
            max_incidence: parsed.max_incidence,
            simulation: parsed.simulation,
            weighting: Weighting {
                sigma: parsed.sigma,
                loss: parsed.loss,
            },
        };
        // A simulation needs the robots it moves; say so when the file is read.
        if let Some(sim) = &constraint.simulation {
            let structure = constraint
                .structure(ctx.system)
                .map_err(|m| SpecError::at("simulation", m))?;
            match (structure.laser_robot, &sim.laser_robot_joints) {
                (Some(r), ranges) => {
                    armcal_sim::viewpoint::joint_box(
                        &ctx.system.nominal.chains[r.0],
                        ranges.as_deref(),
                    )
                    .map_err(|m| SpecError::at("simulation.laser_robot_joints", m))?;
                }
                (None, Some(_)) => {
                    return Err(SpecError::at(
                        "simulation.laser_robot_joints",
                        format!(
                            "laser `{}` is not carried by a robot: there are no laser-robot joints to sample",
                            constraint.laser_name
                        ),
                    ));
                }
                (None, None) => {}
            }
        }
        Ok(constraint)
    }

    /// The robots carrying the laser and the detector; an error if the detector is not on a
    /// robot or both are on the same one.
    pub fn structure(&self, system: &System) -> Result<Structure, String> {
        let detector_robot = system.robot_carrying(self.detector).ok_or_else(|| {
            format!(
                "detector `{}` is not carried by any robot's flange: nothing moves it along the beam",
                self.detector_name
            )
        })?;
        let laser_robot = system.robot_carrying(self.laser);
        if let Some(r) = laser_robot.filter(|r| r.id == detector_robot.id) {
            return Err(format!(
                "laser `{}` and detector `{}` are both on robot `{}`; the laser line needs them on different robots",
                self.laser_name, self.detector_name, r.name
            ));
        }
        Ok(Structure {
            laser_robot: laser_robot.map(|r| r.id),
            detector_robot: detector_robot.id,
        })
    }

    /// The measured `(u, v)` of a row, if it has both as finite numbers.
    fn reading(row: &Row) -> Option<Vector2<f64>> {
        match row.measurement[..] {
            [u, v] if u.is_finite() && v.is_finite() => Some(Vector2::new(u, v)),
            _ => None,
        }
    }

    fn missing_reading(&self) -> GraphError {
        let [u, v] = self.column_names();
        GraphError::MissingValue {
            parent: self.detector_name.clone(),
            child: self.laser_name.clone(),
            what: format!("the row's finite detector reading (columns `{u}`, `{v}`)"),
        }
    }

    fn column_names(&self) -> [String; 2] {
        ["u", "v"].map(|c| format!("{}.{c}", self.detector_name))
    }

    /// The readings, one row at a time: two finite values within the detector, and a beam
    /// that meets the detector plane at the nominal values.
    fn check_rows(&self, system: &System, data: &Dataset) -> Result<(), DataError> {
        let names = self.column_names();
        let bad = |i: usize, message: String| DataError::BadRow {
            location: data.locate(i),
            message,
        };
        for (i, row) in data.rows.iter().enumerate() {
            if row.measurement.len() != 2 {
                return Err(bad(
                    i,
                    format!(
                        "{} measurement values, expected 2 (columns `{}`, `{}`)",
                        row.measurement.len(),
                        names[0],
                        names[1]
                    ),
                ));
            }
            for (name, v) in names.iter().zip(&row.measurement) {
                if !v.is_finite() {
                    return Err(bad(
                        i,
                        format!("column `{name}` is {v}: expected a finite number in metres"),
                    ));
                }
                if v.abs() > self.half_size {
                    return Err(bad(
                        i,
                        format!(
                            "column `{name}` = {v} m is beyond the detector's half-size {} m: \
                             a spot off the sensitive area gives no reading",
                            self.half_size
                        ),
                    ));
                }
            }
            let detector_from_laser = system
                .graph
                .transform(self.detector, self.laser, &system.nominal, &row.sample)
                .map_err(|e| bad(i, e.to_string()))?;
            let hit = beam_hit(&detector_from_laser);
            if hit.incidence > self.max_incidence {
                return Err(bad(
                    i,
                    format!(
                        "at the nominal values the beam meets detector `{}` at {:.2}° from its normal, \
                         beyond max_incidence = {:.2}°: (nearly) parallel to the detector plane, \
                         its hit cannot be evaluated",
                        self.detector_name,
                        hit.incidence.to_degrees(),
                        self.max_incidence.to_degrees()
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Enough readings for the free coordinates on the path detector → laser.
    fn check_counts(&self, system: &System, data: &Dataset) -> Result<(), DataError> {
        let graph = &system.graph;
        let structural = |e: GraphError| DataError::BadRow {
            location: format!("constraint {}", self.label()),
            message: e.to_string(),
        };
        let path = graph.path(self.detector, self.laser).map_err(structural)?;
        let mut unknowns = Vec::new();
        let mut chains: Vec<RobotId> = Vec::new();
        for step in &path.steps {
            match graph.edge(step.edge).2 {
                Link::Unknown(id) => unknowns.push(*id),
                Link::Chain(r) => chains.push(*r),
                Link::Fixed(_) | Link::Measured(_) => {}
            }
        }
        let frozen = self
            .unobservable(system)
            .iter()
            .filter_map(|u| u.direction.as_ref())
            .filter(|d| {
                unknowns
                    .iter()
                    .any(|id| system.unknowns[id.0].name == d.frame)
            })
            .count();
        let transform_dofs = 6 * unknowns.len() - frozen;
        let kinematic = system
            .kinematic_unknowns
            .iter()
            .filter(|k| chains.contains(&k.robot))
            .count();
        let names: Vec<&str> = unknowns
            .iter()
            .map(|id| system.unknowns[id.0].name.as_str())
            .collect();
        let rows = data.rows.len();
        if rows == 0 || 2 * rows < transform_dofs + kinematic {
            return Err(DataError::TooFew {
                what: format!(
                    "detector readings (rows; 2 equations each) for the {transform_dofs} free \
                     coordinates of the unknown transforms [{}] and {kinematic} kinematic parameters",
                    names.join(", ")
                ),
                needed: (transform_dofs + kinematic).div_ceil(2).max(1),
                got: rows,
            });
        }
        // When nothing unknown lies between the detector and its robot's flange, the readings
        // of one laser pose are known points on one line in that robot's base: 4 equations at
        // most, whatever their number.
        let Ok(structure) = self.structure(system) else {
            return Ok(());
        };
        let flange = system.robots[structure.detector_robot.0].flange;
        let detector_side = graph
            .unknowns_on_path(self.detector, flange)
            .map_err(structural)?;
        if !detector_side.is_empty() {
            return Ok(());
        }
        let sizes: Vec<usize> = match structure.laser_robot {
            Some(_) => data.groups().values().map(Vec::len).collect(),
            // A beam fixed in the world is one line for every row.
            None => vec![rows],
        };
        let equations: usize = sizes.iter().map(|m| (2 * m).min(EQUATIONS_PER_BEAM)).sum();
        if equations < transform_dofs {
            return Err(DataError::TooFew {
                what: format!(
                    "independent equations for the {transform_dofs} free coordinates of [{}] \
                     from {} laser pose(s) (distinct values of column `constraint`, with {} \
                     readings): each reading gives 2, each pose at most {EQUATIONS_PER_BEAM} \
                     (its beam is one line)",
                    names.join(", "),
                    sizes.len(),
                    sizes
                        .iter()
                        .map(ToString::to_string)
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
                needed: transform_dofs,
                got: equations,
            });
        }
        Ok(())
    }
}

impl Constraint for LaserLine {
    fn kind(&self) -> &'static str {
        crate::KIND
    }

    fn label(&self) -> String {
        format!("laser_line({} → {})", self.laser_name, self.detector_name)
    }

    fn residual_dim(&self) -> usize {
        2
    }

    fn frames(&self) -> Vec<(&'static str, FrameId)> {
        vec![("laser", self.laser), ("detector", self.detector)]
    }

    fn columns(&self) -> Vec<Column> {
        self.column_names()
            .into_iter()
            .map(|n| Column::new(n, Quantity::Length))
            .collect()
    }

    /// Every row: two finite readings within `half_size`, and at the nominal values a beam at
    /// most `max_incidence` from the detector normal. Then enough equations: 2 per row for
    /// the free coordinates (6 per unknown transform on the path, minus the laser's roll and
    /// depth) and the kinematic unknowns of the chains on the path; and, when the detector's
    /// mount is known, at most 4 per laser pose.
    fn check(&self, system: &System, data: &Dataset) -> Result<(), DataError> {
        self.check_rows(system, data)?;
        self.check_counts(system, data)
    }

    fn residual(
        &self,
        system: &System,
        values: &Values,
        row: &Row,
        out: &mut [f64],
    ) -> Result<(), GraphError> {
        let measured = Self::reading(row).ok_or_else(|| self.missing_reading())?;
        let detector_from_laser =
            system
                .graph
                .transform(self.detector, self.laser, values, &row.sample)?;
        let r = beam_hit(&detector_from_laser).uv - measured;
        out[..2].copy_from_slice(r.as_slice());
        Ok(())
    }

    fn mismatch_meaning(&self) -> String {
        "distance between the predicted and the measured spot on the detector".into()
    }

    fn weighting(&self) -> Weighting {
        self.weighting
    }

    /// Analytic: `∂r/∂[θ; ρ]` of `detector_from_laser` from
    /// [`beam_hit_with_jacobian`](crate::beam_hit_with_jacobian), carried to every unknown and
    /// chain on the path by the graph's path Jacobian.
    fn linearize(
        &self,
        system: &System,
        values: &Values,
        row: &Row,
        kinematics: bool,
    ) -> Result<Linearization, GraphError> {
        let measured = Self::reading(row).ok_or_else(|| self.missing_reading())?;
        let path = system.graph.transform_jacobian(
            self.detector,
            self.laser,
            values,
            &row.sample,
            kinematics,
        )?;
        let (hit, d_uv) = beam_hit_with_jacobian(&path.transform);
        let r = hit.uv - measured;
        let d_uv = DMatrix::from_column_slice(2, 6, d_uv.as_slice());
        Ok(Linearization::through(vec![r.x, r.y], &d_uv, &path))
    }

    fn unobservable(&self, system: &System) -> Vec<Unobservable> {
        let Some(x) = system.unknown_at(self.laser) else {
            return Vec::new();
        };
        Unobservable::about_and_along(
            &x.name,
            &x.parent_name,
            [0.0, 0.0, 1.0],
            "rotation of the laser about its own beam: a line has no roll",
            "laser origin along its own beam: any point of the line emits the same beam",
        )
        .to_vec()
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

    /// The simulation on the nominal system without spot or joint noise.
    fn candidates(
        &self,
        system: &System,
        nominal: &Values,
        plan: &SimPlan,
        rng: &mut dyn rand::RngCore,
    ) -> Result<SimOutput, SimError> {
        let mut exact = self.clone();
        if let Some(s) = &mut exact.simulation {
            s.spot_noise = 0.0;
        }
        let plan = plan.without_joint_noise();
        crate::simulate::simulate(&exact, system, nominal, &plan, rng)
    }

    fn as_any(&self) -> &dyn Any {
        self
    }
}
