//! The system to calibrate: frames, robots and unknown transforms.

use armcal_graph::{FrameGraph, FrameId, RobotId, UnknownId, Values};

use crate::Constraint;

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

/// A system with the constraints that relate its frames to the data.
#[derive(Debug)]
pub struct Problem {
    /// The system.
    pub system: System,
    /// The constraints (one per constraint block of the scenario).
    pub constraints: Vec<Box<dyn Constraint>>,
}
