//! Finding the paper's frames in a general frame graph.

use armcal_graph::{FrameId, Link, UnknownId};
use armcal_optical_axis::OpticalAxis;
use armcal_problem::{Problem, Unsupported};

/// Where the paper's quantities live in the graph.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layout {
    /// Index of the optical-axis constraint in `Problem::constraints`.
    pub constraint: usize,
    /// The robot-robot unknown, `Y`.
    pub y: UnknownId,
    /// Whether `Y` is stored as `A_from_P` (the inverse of the paper's `T_A^P`).
    pub y_reversed: bool,
    /// The frame on the point side of `Y` (the paper's `P`, the passive base).
    pub p: FrameId,
    /// The frame on the camera side of `Y` (the paper's `A`, the active base).
    pub a: FrameId,
    /// The hand-eye unknown, `X` = `T_E^H`, whose child is the camera.
    pub x: UnknownId,
    /// The parent of the camera (the paper's `H`, the active flange).
    pub h: FrameId,
}

impl Layout {
    /// Finds the layout, or says why the problem does not have the paper's shape.
    pub fn find(problem: &Problem, solver: &str) -> Result<Layout, Unsupported> {
        let refuse = |reason: String| Unsupported {
            solver: solver.to_string(),
            reason,
        };
        let system = &problem.system;
        let graph = &system.graph;
        let mut axes = problem
            .constraints
            .iter()
            .enumerate()
            .filter_map(|(i, c)| c.as_any().downcast_ref::<OpticalAxis>().map(|o| (i, o)));
        let (constraint, axis) = axes
            .next()
            .ok_or_else(|| refuse("it needs an `optical_axis` constraint".into()))?;
        if axes.next().is_some() || problem.constraints.len() > 1 {
            return Err(refuse(
                "it handles exactly one constraint block, of type `optical_axis`".into(),
            ));
        }
        let x = system.unknown_at(axis.camera).ok_or_else(|| {
            refuse(format!(
                "the camera frame `{}` must be an unknown transform (the hand-eye T_E^H)",
                axis.camera_name
            ))
        })?;
        let path = graph
            .path(axis.camera, axis.point)
            .map_err(|e| refuse(e.to_string()))?;
        let structure = axis.structure(system).map_err(refuse)?;
        // Walking camera → point: the camera robot's chain, then T_A^P, then the point robot's
        // chain. Unknowns elsewhere on the path (a tool transform) stay at their initial values.
        let chain_step = |robot: armcal_graph::RobotId| {
            path.steps
                .iter()
                .position(|s| *graph.edge(s.edge).2 == Link::Chain(robot))
        };
        let (Some(first), Some(last)) = (
            chain_step(structure.camera_robot),
            chain_step(structure.point_robot),
        ) else {
            return Err(refuse(
                "the path from the camera to the point must cross both robots' chains".into(),
            ));
        };
        let between: Vec<_> = path.steps[first.min(last) + 1..first.max(last)]
            .iter()
            .filter_map(|s| match graph.edge(s.edge) {
                (p, c, Link::Unknown(id)) if *id != x.id => Some((*id, p, c, s.forward)),
                _ => None,
            })
            .collect();
        let [(y, yp, yc, forward)] = between.as_slice() else {
            return Err(refuse(format!(
                "between the robots' chains, the path from `{}` to `{}` must cross exactly one unknown (the robot-robot T_A^P); it crosses {}",
                axis.camera_name,
                axis.point_name,
                between.len()
            )));
        };
        // Walking camera → point, an edge walked backwards (child → parent) has the camera on
        // its child side: then it is stored as P_from_A, the paper's T_A^P.
        let (p, a, y_reversed) = if *forward {
            (*yc, *yp, true)
        } else {
            (*yp, *yc, false)
        };
        let camera_robot = &system.robots[structure.camera_robot.0];
        let point_robot = &system.robots[structure.point_robot.0];
        let on_path = |from: FrameId,
                       to: FrameId,
                       robot: &armcal_problem::Robot|
         -> Result<(), Unsupported> {
            let sub = graph.path(from, to).map_err(|e| refuse(e.to_string()))?;
            if !sub
                .steps
                .iter()
                .any(|s| *graph.edge(s.edge).2 == Link::Chain(robot.id))
            {
                return Err(refuse(format!(
                    "robot `{}`'s chain must lie between `{}` and `{}`",
                    robot.name,
                    graph.name(from),
                    graph.name(to)
                )));
            }
            Ok(())
        };
        on_path(a, x.parent, camera_robot)?;
        on_path(p, axis.point, point_robot)?;
        Ok(Layout {
            constraint,
            y: *y,
            y_reversed,
            p,
            a,
            x: x.id,
            h: x.parent,
        })
    }
}
