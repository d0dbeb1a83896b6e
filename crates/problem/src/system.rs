//! The system to calibrate: frames, robots and unknown transforms.

use std::ops::Deref;
use std::sync::Arc;

use armcal_graph::{FrameGraph, FrameId, RobotId, UnknownId, Values};

use crate::{Constraint, DataError, Dataset, Row};

/// A robot: a kinematic chain from frame `<name>.base` to frame `<name>.flange`.
#[derive(Debug, Clone, PartialEq)]
pub struct Robot {
    /// The robot's name (`active`, `passive`, …); its joints are the CSV columns `<name>.q<j>`.
    pub name: String,
    /// Its index in [`Values::chains`] and in each sample's joints.
    pub id: RobotId,
    /// Frame `<name>.base`.
    pub base: FrameId,
    /// Frame `<name>.flange`.
    pub flange: FrameId,
}

/// A fixed but unknown transform `parent_from_child`, to be calibrated.
#[derive(Debug, Clone, PartialEq)]
pub struct Unknown {
    /// Its index in [`Values::unknowns`].
    pub id: UnknownId,
    /// The child frame; an unknown is named by it (`camera`, `active.base`).
    pub frame: FrameId,
    /// The parent frame.
    pub parent: FrameId,
    /// The child frame's name.
    pub name: String,
    /// The parent frame's name.
    pub parent_name: String,
    /// A prior on the transform for least-squares solvers: one standard deviation per
    /// right-tangent coordinate `[θx, θy, θz, ρx, ρy, ρz]` (rad, m), around the nominal value.
    pub prior_sigma: Option<[f64; 6]>,
}

/// A kinematic parameter declared unknown: solvers that can may estimate it.
#[derive(Debug, Clone, PartialEq)]
pub struct KinematicUnknown {
    /// The robot.
    pub robot: RobotId,
    /// The parameter's index in `Chain::parameters()` of the robot's chain.
    pub index: usize,
    /// Its name, `<robot>.link<i>.<param>` (`active.link2.beta`).
    pub name: String,
    /// A prior standard deviation around the nominal value (rad or m), if any.
    pub prior_sigma: Option<f64>,
}

/// The frame graph with its robots, unknowns and nominal values.
#[derive(Debug, Clone)]
pub struct System {
    /// Frames and links.
    pub graph: FrameGraph,
    /// The robots, indexed by [`RobotId`].
    pub robots: Vec<Robot>,
    /// The unknown transforms, indexed by [`UnknownId`].
    pub unknowns: Vec<Unknown>,
    /// Nominal values: the starting point of calibration.
    pub nominal: Values,
    /// Kinematic parameters declared unknown (empty: the kinematics are known).
    pub kinematic_unknowns: Vec<KinematicUnknown>,
}

impl System {
    /// The robot with this name.
    pub fn robot(&self, name: &str) -> Option<&Robot> {
        self.robots.iter().find(|r| r.name == name)
    }

    /// Whether the identification coordinate `name` is an angle (rad) or a length (m): an
    /// unknown transform's `<unknown>.rot_*` or `<unknown>.pos_*`, or a free kinematic
    /// parameter, by the kind its link model declares (a prismatic URDF joint's `offset` is a
    /// length, a model of one's own may name its angles anything). `None` for any other name.
    ///
    /// ```
    /// use armcal_geometry::Iso3;
    /// use armcal_graph::{FrameGraph, Link, RobotId, UnknownId, Values};
    /// use armcal_kinematics::{Chain, JointKind, ParamKind, UrdfJoint};
    /// use armcal_problem::{KinematicUnknown, Robot, System, Unknown};
    ///
    /// // A one-joint prismatic URDF arm with a camera on an unknown mount.
    /// let mut b = FrameGraph::builder();
    /// b.frame("arm.base").frame("arm.flange").frame("camera");
    /// b.link("arm.base", "arm.flange", Link::Chain(RobotId(0)))
    ///     .link("arm.flange", "camera", Link::Unknown(UnknownId(0)));
    /// let graph = b.build().unwrap();
    /// let f = |n: &str| graph.frame(n).unwrap();
    /// let slide = UrdfJoint::new("slide", Iso3::identity(), nalgebra::Vector3::z(), JointKind::Prismatic);
    /// let chain = Chain::new(vec![armcal_kinematics::Link::urdf(slide, JointKind::Prismatic)]);
    /// let names = chain.parameter_names(); // link1.offset, link1.dx, …
    /// let system = System {
    ///     robots: vec![Robot { name: "arm".into(), id: RobotId(0), base: f("arm.base"), flange: f("arm.flange") }],
    ///     unknowns: vec![Unknown {
    ///         id: UnknownId(0), frame: f("camera"), parent: f("arm.flange"),
    ///         name: "camera".into(), parent_name: "arm.flange".into(), prior_sigma: None,
    ///     }],
    ///     kinematic_unknowns: (0..names.len())
    ///         .map(|index| KinematicUnknown {
    ///             robot: RobotId(0), index, name: format!("arm.{}", names[index]), prior_sigma: None,
    ///         })
    ///         .collect(),
    ///     nominal: Values { unknowns: vec![Iso3::identity()], chains: vec![chain] },
    ///     graph,
    /// };
    /// assert_eq!(system.coordinate_kind("camera.rot_z"), Some(ParamKind::Angle));
    /// assert_eq!(system.coordinate_kind("camera.pos_x"), Some(ParamKind::Length));
    /// // The offset of a prismatic joint is a length, its origin's roll an angle.
    /// assert_eq!(system.coordinate_kind("arm.link1.offset"), Some(ParamKind::Length));
    /// assert_eq!(system.coordinate_kind("arm.link1.droll"), Some(ParamKind::Angle));
    /// assert_eq!(system.coordinate_kind("nowhere.rot_x"), None);
    /// ```
    pub fn coordinate_kind(&self, name: &str) -> Option<armcal_kinematics::ParamKind> {
        use armcal_kinematics::ParamKind;
        if let Some(k) = self.kinematic_unknowns.iter().find(|k| k.name == name) {
            let chain = self.nominal.chains.get(k.robot.0)?;
            return chain.parameters().get(k.index).map(|(_, p)| p.kind());
        }
        let (unknown, coordinate) = name.rsplit_once('.')?;
        self.unknowns.iter().find(|u| u.name == unknown)?;
        match coordinate {
            "rot_x" | "rot_y" | "rot_z" => Some(ParamKind::Angle),
            "pos_x" | "pos_y" | "pos_z" => Some(ParamKind::Length),
            _ => None,
        }
    }

    /// The unknown whose child frame is `frame`.
    pub fn unknown_at(&self, frame: FrameId) -> Option<&Unknown> {
        self.unknowns.iter().find(|u| u.frame == frame)
    }

    /// The unknown named by its child frame.
    pub fn unknown_named(&self, name: &str) -> Option<&Unknown> {
        self.unknowns.iter().find(|u| u.name == name)
    }

    /// The robot whose chain ends at (or above) `frame`, if any: the closest robot flange among
    /// the frame's ancestors.
    pub fn robot_carrying(&self, frame: FrameId) -> Option<&Robot> {
        self.graph
            .ancestors(frame)
            .into_iter()
            .find_map(|f| self.robots.iter().find(|r| r.flange == f))
    }
}

/// One `[[constraints]]` block of a scenario: a named constraint. Its rows in a dataset are
/// those with [`Row::block`](crate::Row::block) equal to its index in [`Problem::constraints`].
///
/// A block dereferences to its constraint, so `block.kind()` and `block.check(..)` read as
/// the constraint's.
#[derive(Debug, Clone)]
pub struct Block {
    /// The block's name (`name = "..."`, the kind by default): unique in the problem, the
    /// value of the CSV column `block`.
    pub name: String,
    /// The constraint.
    pub constraint: Arc<dyn Constraint>,
}

impl Block {
    /// A block named `name`: `Block::new("axis", Arc::new(constraint))`.
    pub fn new(name: impl Into<String>, constraint: Arc<dyn Constraint>) -> Self {
        Block {
            name: name.into(),
            constraint,
        }
    }
}

impl Deref for Block {
    type Target = dyn Constraint;

    fn deref(&self) -> &Self::Target {
        self.constraint.as_ref()
    }
}

impl AsRef<dyn Constraint> for Block {
    fn as_ref(&self) -> &(dyn Constraint + 'static) {
        self.constraint.as_ref()
    }
}

/// A system with the constraint blocks that relate its frames to the data.
#[derive(Debug, Clone)]
pub struct Problem {
    /// The system.
    pub system: System,
    /// The constraint blocks, in scenario order.
    pub constraints: Vec<Block>,
}

impl Problem {
    /// The index of the block with this name.
    pub fn block_named(&self, name: &str) -> Option<usize> {
        self.constraints.iter().position(|b| b.name == name)
    }

    /// The block names, in order.
    pub fn block_names(&self) -> Vec<&str> {
        self.constraints.iter().map(|b| b.name.as_str()).collect()
    }

    /// Each block's [`Constraint::implausible`] reason for `values` on its rows of `data`,
    /// prefixed by the block's name (`block camera: …`); empty when nothing rules the values
    /// out.
    pub fn implausible(&self, data: &Dataset, values: &Values) -> Vec<String> {
        self.constraints
            .iter()
            .enumerate()
            .filter_map(|(b, block)| {
                let rows: Vec<&Row> = data.rows.iter().filter(|r| r.block == b).collect();
                let reason = block.implausible(&self.system, values, &rows)?;
                Some(format!("block {}: {reason}", block.name))
            })
            .collect()
    }

    /// Checks that `data` can support a calibration: every row belongs to one of the blocks,
    /// every block has rows, and each block's constraint accepts its own rows
    /// ([`Constraint::check`]). With several blocks, an error names its block.
    pub fn check(&self, data: &Dataset) -> Result<(), DataError> {
        if let Some(i) = data
            .rows
            .iter()
            .position(|r| r.block >= self.constraints.len())
        {
            return Err(DataError::BadRow {
                location: data.locate(i),
                message: format!(
                    "the row belongs to block #{}, but the problem has {} ({})",
                    data.rows[i].block,
                    self.constraints.len(),
                    self.block_names().join(", ")
                ),
            });
        }
        if let Some((first, second)) = duplicate_stop(data) {
            let row = &data.rows[second];
            return Err(DataError::BadRow {
                location: data.locate(second),
                message: format!(
                    "the same stop as {} (block `{}`, constraint {}: identical joint values and measurements): a stop logged twice would count twice; remove one",
                    data.locate(first),
                    self.constraints
                        .get(row.block)
                        .map_or("?", |b| b.name.as_str()),
                    row.line
                ),
            });
        }
        let several = self.constraints.len() > 1;
        let counts = data.rows_per_block(self.constraints.len());
        for (b, block) in self.constraints.iter().enumerate() {
            let result = if counts[b] == 0 {
                Err(DataError::TooFew {
                    what: format!("rows of block `{}` ({})", block.name, block.kind()),
                    needed: 1,
                    got: 0,
                })
            } else {
                block.check(&self.system, &data.of_block(b))
            };
            result.map_err(|error| match error {
                e @ DataError::TooFew { .. } if counts[b] == 0 => e,
                error if several => DataError::InBlock {
                    block: block.name.clone(),
                    error: Box::new(error),
                },
                error => error,
            })?;
        }
        Ok(())
    }
}

/// The first pair of rows that are the same stop: the same block and constraint, and joint
/// values and measurements equal to the last bit. Two readings of one stop always differ in
/// some digit (encoder and measurement noise); equal ones are a row logged twice.
fn duplicate_stop(data: &Dataset) -> Option<(usize, usize)> {
    let key = |i: usize| {
        let r = &data.rows[i];
        let bits = |v: &f64| v.to_bits();
        (
            r.block,
            r.line,
            r.sample
                .joints
                .iter()
                .map(|q| q.iter().map(bits).collect::<Vec<_>>())
                .collect::<Vec<_>>(),
            r.measurement.iter().map(bits).collect::<Vec<_>>(),
        )
    };
    let mut seen = std::collections::HashMap::with_capacity(data.rows.len());
    for i in 0..data.rows.len() {
        if data.rows[i].sample.joints.iter().all(|q| q.is_empty()) {
            continue;
        }
        if let Some(&first) = seen.get(&key(i)) {
            return Some((first, i));
        }
        seen.insert(key(i), i);
    }
    None
}
