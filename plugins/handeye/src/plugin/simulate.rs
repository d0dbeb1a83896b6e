//! Simulation of a hand-eye data collection on the true system.
//!
//! The robot carrying the still end takes its joint vector (`target_robot_joints`, or
//! `camera_robot_joints` eye-to-hand) and holds still; every stop is a random pose of the
//! moving robot that puts the camera in view of the target (on the TRUE values: the camera
//! at a distance in `distance` from the target, the ray tilted from the plate normal by at
//! most `max_tilt`, a random roll; IK with restarts): `armcal_sim::viewpoint::
//! camera_joints_viewing` when the camera moves, `target_joints_in_view` when the target
//! does. The measurement is the true `T_camera_target` with PnP noise (`PnpViews::measure`),
//! written the way round the block's `measured` key says. The logged joints are the true ones
//! plus the plan's joint noise: drawn per stop for the moving robot, once for the whole
//! dataset for the robots that hold still (an arm at rest logs one reading).

use armcal_graph::{Sample, Values};
use armcal_problem::{Dataset, Row, SimError, SimOutput, SimPlan, System};
use armcal_sim::viewpoint::{camera_joints_viewing, target_joints_in_view, with_joint_noise};
use rand::RngCore;

use super::constraint::{Hand, PoseLoop};

/// The middle of each joint's limits (0 where a joint has none): the still robot's pose when
/// its joints are not given.
fn mid_range(chain: &armcal_kinematics::Chain) -> Vec<f64> {
    chain
        .joint_limits()
        .into_iter()
        .map(|l| l.map_or(0.0, |[lo, hi]| 0.5 * (lo + hi)))
        .collect()
}

/// Runs the simulation; see the module documentation. With `exact`, the measurements are the
/// true poses (no PnP noise): the candidate stops of a pose design.
pub(crate) fn simulate(
    c: &PoseLoop,
    system: &System,
    truth: &Values,
    plan: &SimPlan,
    exact: bool,
    rng: &mut dyn RngCore,
) -> Result<SimOutput, SimError> {
    let settings = c
        .simulation
        .as_ref()
        .ok_or_else(|| SimError::no_simulation_block(c))?;
    let robot = &system.robots[c.robot.0];
    let search = settings
        .views
        .search(&truth.chains[c.robot.0])
        .map_err(SimError::Structure)?;
    // The true joints of every robot but the moving one: fixed for the whole dataset.
    let mut still = Sample {
        joints: truth.chains.iter().map(|ch| vec![0.0; ch.dof()]).collect(),
        measured: Vec::new(),
    };
    if let Some(r) = c.still_end_robot() {
        still.joints[r.0] = settings
            .still_robot_joints
            .clone()
            .unwrap_or_else(|| mid_range(&truth.chains[r.0]));
    }
    // One reading of the arms at rest.
    let logged_still: Vec<Vec<f64>> = still
        .joints
        .iter()
        .map(|q| with_joint_noise(rng, q, plan.joint_noise_rad))
        .collect();

    let stops = plan.constraints * plan.points_per_constraint;
    let mut rows = Vec::with_capacity(stops);
    let mut attempts = 0usize;
    let mut rejections = std::collections::BTreeMap::<String, usize>::new();
    while rows.len() < stops {
        if plan.hopeless(rows.len(), attempts) {
            return Err(SimError::Infeasible {
                found: rows.len() / plan.points_per_constraint.max(1),
                wanted: plan.constraints,
                attempts,
                reason: format!(
                    "the {} rarely reaches a view of the target from {:.0}–{:.0} mm within {:.0}° of its normal; \
                     widen distance or max_tilt, or move the {}",
                    c.moving_role(),
                    search.viewing.distance[0] * 1e3,
                    search.viewing.distance[1] * 1e3,
                    search.viewing.max_tilt.to_degrees(),
                    match c.hand {
                        Hand::Camera => "target robot (target_robot_joints)",
                        Hand::Target => "camera",
                    }
                ),
            });
        }
        attempts += 1;
        let viewing = match c.hand {
            Hand::Camera => camera_joints_viewing,
            Hand::Target => target_joints_in_view,
        };
        let Some(q) = viewing(
            rng, system, truth, &still, robot, c.camera, c.target, &search,
        )?
        else {
            *rejections
                .entry(format!(
                    "no view of the target the {} reaches (distance, tilt, joint limits)",
                    c.moving_role()
                ))
                .or_default() += 1;
            continue;
        };
        let mut at = still.clone();
        at.joints[c.robot.0] = q;
        let camera_from_target = system.graph.transform(c.camera, c.target, truth, &at)?;
        let measured = if exact {
            camera_from_target
        } else {
            settings.views.measure(rng, &camera_from_target)
        };
        let mut joints = logged_still.clone();
        joints[c.robot.0] = with_joint_noise(rng, &at.joints[c.robot.0], plan.joint_noise_rad);
        let group = rows.len() / plan.points_per_constraint.max(1);
        rows.push(Row {
            block: plan.block,
            line: plan.first_id + group as u32,
            sample: Sample {
                joints,
                measured: Vec::new(),
            },
            measurement: c.pose().record(&measured),
            source_line: 0,
        });
    }
    Ok(SimOutput {
        dataset: Dataset { rows, source: None },
        rejected: rejections.values().sum(),
        rejections,
    })
}

/// Replays designed stops on `truth`: every robot at the stop's joints, the measurement the
/// true `T_camera_target` with PnP noise, the logged joints with the plan's joint noise.
pub(crate) fn replay(
    c: &PoseLoop,
    system: &System,
    truth: &Values,
    design: &[Row],
    plan: &SimPlan,
    rng: &mut dyn RngCore,
) -> Result<SimOutput, SimError> {
    let settings = c
        .simulation
        .as_ref()
        .ok_or_else(|| SimError::no_simulation_block(c))?;
    let mut rows = Vec::with_capacity(design.len());
    for row in design {
        let at = Sample {
            joints: row.sample.joints.clone(),
            measured: Vec::new(),
        };
        let camera_from_target = system.graph.transform(c.camera, c.target, truth, &at)?;
        let measured = settings.views.measure(rng, &camera_from_target);
        let joints = at
            .joints
            .iter()
            .map(|q| with_joint_noise(rng, q, plan.joint_noise_rad))
            .collect();
        rows.push(Row {
            block: plan.block,
            line: row.line,
            sample: Sample {
                joints,
                measured: Vec::new(),
            },
            measurement: c.pose().record(&measured),
            source_line: 0,
        });
    }
    let mut out = SimOutput::with_capacity(0);
    out.dataset.rows = rows;
    Ok(out)
}
