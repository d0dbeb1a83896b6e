//! Simulation of an AXB = YCZ data collection on the true system.
//!
//! Each group of rows (`constraint` id) is one configuration of the target (passive) robot,
//! held while the camera (active) robot takes `points_per_constraint` views of the target:
//!
//! 1. The passive joints are drawn uniformly in `target_robot_joints` (its joint limits by
//!    default). The configuration is kept if the target faces the camera robot: its normal
//!    (z axis) within `max_facing_angle` of the direction from the target to the camera
//!    robot's shoulder (the origin of its first link frame), and the target within reach (the
//!    camera robot's link lengths, plus the camera offset, plus the largest viewing distance).
//! 2. For each view, [`armcal_sim::viewpoint::camera_joints_viewing`] draws a camera pose at a
//!    distance in `distance`, its ray tilted up to `max_tilt` from the normal, and solves IK
//!    on the TRUE system. A view that no drawn viewpoint reaches is rejected; a configuration
//!    with `points_per_constraint` rejected views is rejected.
//! 3. The camera measures `B = camera_from_target` on the true system, with PnP noise
//!    ([`armcal_sim::noisy_pose`]: `R·Exp(w)`, `t + n`, σ = `rotation_noise`, `position_noise`).
//!    The logged joints of both arms get the plan's joint noise.
//!
//! `rejected` counts the rejected configurations and views. Configurations drawn count
//! against the plan's `max_attempts`.

use armcal_geometry::Vector3;
use armcal_graph::{Sample, Values};
use armcal_kinematics::Chain;
use armcal_problem::measured_pose::encode;
use armcal_problem::{Dataset, Row, SimError, SimOutput, SimPlan, System};
use armcal_sim::noisy_pose;
use armcal_sim::viewpoint::{
    ViewSearch, Viewing, camera_joints_viewing, joint_box, random_joints, with_joint_noise,
};
use rand::RngCore;

use crate::Axbycz;

/// The origin of the first link's frame at zero joint angle (it does not move with joint 1),
/// and an upper bound on the flange's distance from it.
fn shoulder_and_reach(chain: &Chain) -> (Vector3<f64>, f64) {
    let shoulder = chain
        .links
        .first()
        .map_or_else(Vector3::zeros, |l| l.transform(0.0).translation.vector);
    let reach = chain
        .links
        .iter()
        .skip(1)
        .map(|l| l.a.abs() + l.d.abs())
        .sum();
    (shoulder, reach)
}

/// Runs the simulation; see the module documentation.
pub fn simulate(
    constraint: &Axbycz,
    system: &System,
    truth: &Values,
    plan: &SimPlan,
    rng: &mut dyn RngCore,
) -> Result<SimOutput, SimError> {
    let settings = constraint.simulation.as_ref().ok_or_else(|| {
        SimError::Structure(format!(
            "constraint {} has no [constraints.simulation] block: nothing says how to simulate it",
            armcal_problem::Constraint::label(constraint)
        ))
    })?;
    let m = plan.points_per_constraint;
    if m == 0 {
        return Err(SimError::Structure(
            "points_per_constraint must be at least 1 (views per target configuration)".into(),
        ));
    }
    let active = constraint.camera_robot(system);
    let passive = constraint.target_robot(system);
    let active_chain = &truth.chains[active.id.0];
    let box_passive = joint_box(
        &truth.chains[passive.id.0],
        settings.target_robot_joints.as_deref(),
    )
    .map_err(|e| SimError::Structure(format!("target_robot_joints: {e}")))?;
    let search = ViewSearch {
        viewing: Viewing {
            distance: settings.distance,
            max_tilt: settings.max_tilt,
        },
        joint_box: joint_box(active_chain, settings.camera_robot_joints.as_deref())
            .map_err(|e| SimError::Structure(format!("camera_robot_joints: {e}")))?,
        tries: settings.tries,
        ik_restarts: settings.ik_restarts,
    };
    let zeros: Vec<Vec<f64>> = truth.chains.iter().map(|c| vec![0.0; c.dof()]).collect();
    let at = |joints: Vec<Vec<f64>>| Sample {
        joints,
        measured: Vec::new(),
    };
    let flange_from_camera =
        system
            .graph
            .transform(active.flange, constraint.camera, truth, &at(zeros.clone()))?;
    let (shoulder, reach) = shoulder_and_reach(active_chain);
    let reach = reach + flange_from_camera.translation.vector.norm() + settings.distance[1];
    let cos_facing = settings.max_facing_angle.cos();

    let mut rows = Vec::with_capacity(plan.constraints * m);
    let (mut found, mut attempts, mut rejected) = (0usize, 0usize, 0usize);
    while found < plan.constraints {
        if attempts >= plan.max_attempts {
            return Err(SimError::Infeasible {
                found,
                wanted: plan.constraints,
                attempts,
                reason: "few target-robot configurations face the camera robot within its reach; \
                         narrow target_robot_joints or widen distance and max_facing_angle"
                    .into(),
            });
        }
        attempts += 1;
        let q_passive = random_joints(rng, &box_passive);
        let mut joints = zeros.clone();
        joints[passive.id.0] = q_passive.clone();
        let sample = at(joints);
        // Step 1: the target must face the camera robot and be within its reach.
        let base_from_target =
            system
                .graph
                .transform(passive.base, constraint.target, truth, &sample)?;
        let base_from_active = system
            .graph
            .transform(passive.base, active.base, truth, &sample)?;
        let to_shoulder = base_from_active * nalgebra::Point3::from(shoulder)
            - nalgebra::Point3::from(base_from_target.translation.vector);
        let normal = base_from_target.rotation * Vector3::z();
        let distance = to_shoulder.norm();
        if distance > reach || normal.dot(&to_shoulder) < cos_facing * distance {
            rejected += 1;
            continue;
        }
        // Step 2: the views.
        let mut views = Vec::with_capacity(m);
        let mut failures = 0;
        while views.len() < m && failures < m {
            match camera_joints_viewing(
                rng,
                system,
                truth,
                &sample,
                active,
                constraint.camera,
                constraint.target,
                &search,
            )? {
                Some(q) => views.push(q),
                None => {
                    failures += 1;
                    rejected += 1;
                }
            }
        }
        if views.len() < m {
            rejected += 1;
            continue;
        }
        // Step 3: the measurements and the logged joints.
        let id = plan.first_id + found as u32;
        for q_active in views {
            let mut joints = zeros.clone();
            joints[active.id.0] = q_active;
            joints[passive.id.0] = q_passive.clone();
            let true_sample = at(joints);
            let camera_from_target = system.graph.transform(
                constraint.camera,
                constraint.target,
                truth,
                &true_sample,
            )?;
            let measured = noisy_pose(
                rng,
                &camera_from_target,
                settings.rotation_noise,
                settings.position_noise,
            );
            let logged = true_sample
                .joints
                .iter()
                .map(|q| with_joint_noise(rng, q, plan.joint_noise_rad))
                .collect();
            rows.push(Row {
                line: id,
                sample: at(logged),
                measurement: encode(&measured).to_vec(),
                source_line: 0,
            });
        }
        found += 1;
    }
    Ok(SimOutput {
        dataset: Dataset { rows, source: None },
        rejected,
    })
}
