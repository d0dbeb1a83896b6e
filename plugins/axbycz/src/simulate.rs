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
//!    ([`PnpViews::measure`](armcal_sim::viewpoint::PnpViews::measure): `R·Exp(w)`, `t + n`,
//!    σ = `rotation_noise`, `position_noise`).
//!    The logged joints of both arms get the plan's joint noise.
//!
//! `rejected` counts the rejected configurations and views. Configurations drawn count
//! against the plan's `max_attempts`.

use armcal_geometry::Vector3;
use armcal_graph::{Sample, Values};
use armcal_problem::{Dataset, Row, SimError, SimOutput, SimPlan, System};
use armcal_sim::viewpoint::{
    camera_joints_viewing, joint_box, random_joints, shoulder_and_reach, with_joint_noise,
};
use rand::RngCore;

use crate::Axbycz;

/// Runs the simulation; see the module documentation.
pub fn simulate(
    constraint: &Axbycz,
    system: &System,
    truth: &Values,
    plan: &SimPlan,
    rng: &mut dyn RngCore,
) -> Result<SimOutput, SimError> {
    let settings = constraint
        .simulation
        .as_ref()
        .ok_or_else(|| SimError::no_simulation_block(constraint))?;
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
    let search = settings
        .views
        .search(active_chain)
        .map_err(SimError::Structure)?;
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
    let reach = reach + flange_from_camera.translation.vector.norm() + search.viewing.distance[1];
    let cos_facing = settings.max_facing_angle.cos();

    let mut rows = Vec::with_capacity(plan.constraints * m);
    let (mut found, mut attempts) = (0usize, 0usize);
    let mut rejections = std::collections::BTreeMap::<String, usize>::new();
    let mut reject = |reason: &str| *rejections.entry(reason.to_string()).or_default() += 1;
    while found < plan.constraints {
        if plan.hopeless(found, attempts) {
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
            reject("target beyond the camera robot's reach or not facing it");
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
                    reject("a view of the target the camera robot cannot reach");
                }
            }
        }
        if views.len() < m {
            reject("a configuration with too few reachable views");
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
            let measured = settings.views.measure(rng, &camera_from_target);
            let logged = true_sample
                .joints
                .iter()
                .map(|q| with_joint_noise(rng, q, plan.joint_noise_rad))
                .collect();
            rows.push(Row {
                block: plan.block,
                line: id,
                sample: at(logged),
                measurement: constraint.pose().record(&measured),
                source_line: 0,
            });
        }
        found += 1;
    }
    Ok(SimOutput {
        dataset: Dataset { rows, source: None },
        rejected: rejections.values().sum(),
        rejections,
    })
}
