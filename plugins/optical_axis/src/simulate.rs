//! Simulation of the paper's data collection (section 4.1, steps 1–4).
//!
//! 1. A random camera-robot (active) pose, drawn uniformly in a joint box; the camera's TRUE
//!    optical axis then fixes the line.
//! 2. Feature-point positions on the true axis at `L_i = L_min + i·L_step`, `i = 0..m−1`,
//!    `L_step = (L_max − L_min)/(m − 1)` (eq. 15, corrected per ERRATA 6), moved across the
//!    axis by the alignment error (eqs. 17–18).
//! 3. A plate orientation for each point satisfying the angle constraint C1 (eq. 13): the plate
//!    normal (the point frame's z axis) tilted from facing the camera by |α − 90°|, α uniform in
//!    `[α_min, α_max]`, in a random direction, with a random roll about the normal. The
//!    distance constraint C2 (eq. 14) holds by construction.
//! 4. Point-robot (passive) joint angles by IK on the TRUE system. A camera pose for which a
//!    point is unreachable is rejected and counted; the loop repeats until `n` lines are found.
//!
//! The logged joint angles are then the true ones plus optional joint noise.

use armcal_geometry::{Iso3, Unit, UnitQuaternion, Vector3, s2};
use armcal_graph::{RobotId, Sample, Values};
use armcal_kinematics::IkOptions;
use armcal_problem::{Row, SimError, SimOutput, SimPlan, System};
use armcal_sim::viewpoint::{joint_box, middle, random_joints, with_joint_noise};
use armcal_sim::{normal3, uniform};
use nalgebra::Translation3;
use rand::RngCore;
use rand_distr::{Distribution, StandardNormal};

use crate::{AlignmentNoise, OpticalAxis, Outliers};

/// Why a candidate line is rejected (the keys of [`SimOutput::rejections`]).
pub const BEYOND_REACH: &str = "a point of the line beyond the point robot's reach";
/// See [`BEYOND_REACH`].
pub const NO_PLATE_ORIENTATION: &str =
    "no plate orientation within C1 (eq. 13) that the point robot reaches within its joint limits";

/// Runs the simulation; see the module documentation.
pub fn simulate(
    constraint: &OpticalAxis,
    system: &System,
    truth: &Values,
    plan: &SimPlan,
    rng: &mut dyn RngCore,
) -> Result<SimOutput, SimError> {
    let settings = constraint
        .simulation
        .as_ref()
        .ok_or_else(|| SimError::no_simulation_block(constraint))?;
    collect(
        constraint,
        system,
        truth,
        plan,
        &settings.alignment,
        settings.outliers.as_ref(),
        rng,
    )
}

/// The candidate lines of a design: the simulation on `nominal` with the feature point exactly
/// on the axis (no alignment error) and no joint noise. C2 (eq. 14) holds by construction and
/// the point, on the axis, is at the image centre: always in the camera's field of view.
pub fn candidates(
    constraint: &OpticalAxis,
    system: &System,
    nominal: &Values,
    plan: &SimPlan,
    rng: &mut dyn RngCore,
) -> Result<SimOutput, SimError> {
    if constraint.simulation.is_none() {
        return Err(SimError::no_simulation_block(constraint));
    }
    let plan = plan.without_joint_noise();
    collect(
        constraint,
        system,
        nominal,
        &plan,
        &AlignmentNoise::None,
        None,
        rng,
    )
}

/// Steps 1–4 on `truth` with the alignment error `alignment`.
fn collect(
    constraint: &OpticalAxis,
    system: &System,
    truth: &Values,
    plan: &SimPlan,
    alignment: &AlignmentNoise,
    outliers: Option<&Outliers>,
    rng: &mut dyn RngCore,
) -> Result<SimOutput, SimError> {
    let settings = constraint
        .simulation
        .as_ref()
        .ok_or_else(|| SimError::no_simulation_block(constraint))?;
    let structure = constraint.structure(system).map_err(SimError::Structure)?;
    let mut gross = gross_stream(outliers, plan);
    let (active, passive) = (structure.camera_robot, structure.point_robot);
    let passive_robot = &system.robots[passive.0];
    let active_chain = &truth.chains[active.0];
    let passive_chain = &truth.chains[passive.0];
    let box_active = joint_box(active_chain, settings.camera_robot_joints.as_deref())
        .map_err(|e| SimError::Structure(format!("camera_robot_joints: {e}")))?;
    let box_passive = joint_box(passive_chain, None).map_err(SimError::Structure)?;
    let m = plan.points_per_constraint;
    if m < 2 {
        return Err(SimError::Structure(format!(
            "points_per_constraint must be at least 2, got {m}"
        )));
    }

    let zeros: Vec<Vec<f64>> = truth.chains.iter().map(|c| vec![0.0; c.dof()]).collect();
    let fixed = Sample {
        joints: zeros.clone(),
        measured: Vec::new(),
    };
    let point_from_flange =
        system
            .graph
            .transform(constraint.point, passive_robot.flange, truth, &fixed)?;
    // Candidates the point robot provably cannot reach are rejected before any IK.
    let reach = passive_chain.reach_bound();
    let point_to_wrist = (point_from_flange * nalgebra::Point3::from(reach.wrist_in_flange()))
        .coords
        .norm();
    let ik = IkOptions::default();

    let mut out = SimOutput::with_capacity(plan.constraints * m);
    let (mut found, mut attempts) = (0usize, 0usize);
    while found < plan.constraints {
        if plan.hopeless(found, attempts) {
            return Err(SimError::Infeasible {
                found,
                wanted: plan.constraints,
                attempts,
                reason: "the camera robot's sampled poses rarely aim the axis into the point robot's workspace; \
                         narrow camera_robot_joints or the distance range"
                    .into(),
            });
        }
        attempts += 1;
        let q_active = random_joints(rng, &box_active);
        let mut sample = Sample {
            joints: zeros.clone(),
            measured: Vec::new(),
        };
        sample.joints[active.0] = q_active.clone();
        // Step 1: the true axis in the point robot's base frame.
        let base_from_camera =
            system
                .graph
                .transform(passive_robot.base, constraint.camera, truth, &sample)?;
        let origin = base_from_camera.translation.vector;
        let axis = base_from_camera.rotation * Vector3::z_axis();
        let across = [
            base_from_camera.rotation * Vector3::x(),
            base_from_camera.rotation * Vector3::y(),
        ];

        // Step 2 (eq. 15) with the alignment error across the axis; a line with a point
        // beyond the point robot's reach is rejected before any IK.
        let step = (settings.distance[1] - settings.distance[0]) / (m - 1) as f64;
        let points: Vec<Vector3<f64>> = (0..m)
            .map(|i| {
                let depth = settings.distance[0] + step * i as f64;
                let (ex, ey) = alignment_error(alignment, depth, rng);
                let (ex, ey) = gross_error(&mut gross).unwrap_or((ex, ey));
                origin + axis.into_inner() * depth + across[0] * ex + across[1] * ey
            })
            .collect();
        if !points
            .iter()
            .all(|p| reach.may_reach_point(p, point_to_wrist))
        {
            out.reject(BEYOND_REACH);
            continue;
        }
        let mut line_rows = Vec::with_capacity(m);
        // Successive points of a line are close: each IK starts from the previous solution.
        let mut seed = middle(&box_passive);
        for &point in &points {
            // Steps 3–4: an orientation satisfying C1 that the point robot can reach.
            let solution = (0..settings.orientation_tries).find_map(|_| {
                let rotation = plate_orientation(&axis, settings.plate_angle, rng);
                let base_from_point = Iso3::from_parts(Translation3::from(point), rotation);
                let target = base_from_point * point_from_flange;
                if !reach.may_reach(&target) {
                    return None;
                }
                let mut restart = || random_joints(rng, &box_passive);
                passive_chain
                    .inverse_with_restarts(&target, &seed, &ik, settings.ik_restarts, &mut restart)
                    .ok()
            });
            let Some(solution) = solution else { break };
            seed.clone_from(&solution.q);
            line_rows.push(solution.q);
        }
        if line_rows.len() < m {
            out.reject(NO_PLATE_ORIENTATION);
            continue;
        }
        let id = plan.first_id + found as u32;
        for q_passive in line_rows {
            let mut joints = zeros.clone();
            joints[active.0] = with_joint_noise(rng, &q_active, plan.joint_noise_rad);
            joints[passive.0] = with_joint_noise(rng, &q_passive, plan.joint_noise_rad);
            out.dataset.rows.push(Row {
                block: plan.block,
                line: id,
                sample: Sample {
                    joints,
                    measured: Vec::new(),
                },
                measurement: Vec::new(),
                source_line: 0,
            });
        }
        found += 1;
    }
    Ok(out)
}

/// Replays a design (rows of [`candidates`] on `designed_on`, the nominal system for a user)
/// on `truth`: the camera robot takes each designed stop's joints; the feature point is
/// re-aligned on the TRUE axis at the designed depth (the designed point's distance along the
/// designed axis), with the
/// designed plate attitude relative to the camera (so C1 still holds; where the true axis puts
/// that attitude out of reach, another orientation within C1) and the alignment error of the
/// simulation settings; the point robot's joints by IK on the true system from the designed
/// ones. The logged joints carry the plan's joint noise.
pub fn replay(
    constraint: &OpticalAxis,
    system: &System,
    designed_on: &Values,
    truth: &Values,
    design: &[Row],
    plan: &SimPlan,
    rng: &mut dyn RngCore,
) -> Result<SimOutput, SimError> {
    let settings = constraint
        .simulation
        .as_ref()
        .ok_or_else(|| SimError::no_simulation_block(constraint))?;
    let structure = constraint.structure(system).map_err(SimError::Structure)?;
    let (active, passive) = (structure.camera_robot, structure.point_robot);
    let passive_robot = &system.robots[passive.0];
    let passive_chain = &truth.chains[passive.0];
    let box_passive = joint_box(passive_chain, None).map_err(SimError::Structure)?;
    let nominal = designed_on;
    let ik = IkOptions::default();
    let mut out = SimOutput::with_capacity(design.len());
    for row in design {
        let at = Sample {
            joints: row.sample.joints.clone(),
            measured: Vec::new(),
        };
        let base = passive_robot.base;
        let camera_nominal = system
            .graph
            .transform(base, constraint.camera, nominal, &at)?;
        let point_nominal = system
            .graph
            .transform(base, constraint.point, nominal, &at)?;
        let axis_nominal = camera_nominal.rotation * Vector3::z();
        let depth = (point_nominal.translation.vector - camera_nominal.translation.vector)
            .dot(&axis_nominal);
        let camera_from_point = camera_nominal.rotation.inverse() * point_nominal.rotation;

        let camera_true = system
            .graph
            .transform(base, constraint.camera, truth, &at)?;
        let (ex, ey) = alignment_error(&settings.alignment, depth, rng);
        let point = camera_true * nalgebra::Point3::new(ex, ey, depth);
        let point_from_flange =
            system
                .graph
                .transform(constraint.point, passive_robot.flange, truth, &at)?;
        let axis_true = Unit::new_unchecked(camera_true.rotation * Vector3::z());
        // The designed attitude first; where the true axis puts it out of reach, another
        // plate orientation within C1, as the operator would turn the plate.
        let designed = camera_true.rotation * camera_from_point;
        let mut last_error = String::new();
        let solution = (0..=settings.orientation_tries).find_map(|k| {
            let rotation = if k == 0 {
                designed
            } else {
                plate_orientation(&axis_true, settings.plate_angle, rng)
            };
            let target =
                Iso3::from_parts(Translation3::from(point.coords), rotation) * point_from_flange;
            let mut restart = || random_joints(rng, &box_passive);
            passive_chain
                .inverse_with_restarts(
                    &target,
                    &row.sample.joints[passive.0],
                    &ik,
                    settings.ik_restarts,
                    &mut restart,
                )
                .map_err(|e| last_error = e.to_string())
                .ok()
        });
        let solution = solution.ok_or_else(|| {
            SimError::Structure(format!(
                "designed stop of line {} at depth {:.1} mm: the point robot cannot re-align the point on the true axis ({last_error})",
                row.line,
                depth * 1e3
            ))
        })?;
        let mut joints = row.sample.joints.clone();
        joints[active.0] =
            with_joint_noise(rng, &row.sample.joints[active.0], plan.joint_noise_rad);
        joints[passive.0] = with_joint_noise(rng, &solution.q, plan.joint_noise_rad);
        out.dataset.rows.push(Row {
            block: plan.block,
            line: row.line,
            sample: Sample {
                joints,
                measured: Vec::new(),
            },
            measurement: Vec::new(),
            source_line: 0,
        });
    }
    Ok(out)
}

/// The point frame's rotation in the point robot's base: its z axis (the plate normal) faces
/// back along the axis, tilted by |α − 90°| in a random direction, with a random roll.
fn plate_orientation(
    axis: &Unit<Vector3<f64>>,
    angle: [f64; 2],
    rng: &mut dyn RngCore,
) -> UnitQuaternion<f64> {
    let facing = Unit::new_unchecked(-axis.into_inner());
    let alpha = uniform(rng, angle[0], angle[1]);
    let tilt = alpha - std::f64::consts::FRAC_PI_2;
    let basis = s2::tangent_basis(&facing);
    let azimuth = uniform(rng, 0.0, std::f64::consts::PI);
    let tilt_axis = basis.column(0) * azimuth.cos() + basis.column(1) * azimuth.sin();
    let normal = UnitQuaternion::from_scaled_axis(tilt_axis * tilt) * facing;
    let roll = uniform(rng, -std::f64::consts::PI, std::f64::consts::PI);
    s2::minimal_rotation(&Vector3::z_axis(), &normal)
        * UnitQuaternion::from_scaled_axis(Vector3::z() * roll)
}

/// The alignment error `(x, y)` across the axis at depth `z1` (m).
fn alignment_error(noise: &AlignmentNoise, z1: f64, rng: &mut dyn RngCore) -> (f64, f64) {
    match *noise {
        AlignmentNoise::None => (0.0, 0.0),
        AlignmentNoise::Gaussian { sigma_m, max_m } => loop {
            let v = normal3(rng) * sigma_m;
            if max_m.is_none_or(|m| v.x.hypot(v.y) <= m) {
                return (v.x, v.y);
            }
        },
        AlignmentNoise::Pixel {
            du_max,
            dv_max,
            kx,
            ky,
        } => {
            // Eq. (17): the pixel threshold at depth z1, in the camera's x and y.
            let (x_max, y_max) = (du_max * z1 / kx, dv_max * z1 / ky);
            (truncated_normal(x_max, rng), truncated_normal(y_max, rng))
        }
    }
}

/// The outliers' own random stream (see [`Outliers`]).
type GrossStream = Option<(Outliers, rand_chacha::ChaCha8Rng)>;

fn gross_stream(outliers: Option<&Outliers>, plan: &SimPlan) -> GrossStream {
    use rand::SeedableRng;
    outliers.map(|o| {
        let seed = o.seed ^ ((plan.block as u64) << 32) ^ u64::from(plan.first_id);
        (*o, rand_chacha::ChaCha8Rng::seed_from_u64(seed))
    })
}

/// An alignment failure in place of the alignment error, with the outliers' probability,
/// drawn from their own stream: a scenario with outliers shares every draw of the main stream
/// with the same scenario without them, and differs only at the outlying stops.
fn gross_error(gross: &mut GrossStream) -> Option<(f64, f64)> {
    let (o, rng) = gross.as_mut()?;
    let u = uniform(rng, 0.0, 1.0);
    let phi = uniform(rng, -std::f64::consts::PI, std::f64::consts::PI);
    (u < o.fraction).then(|| (o.offset_m * phi.cos(), o.offset_m * phi.sin()))
}

/// A Gaussian with σ = bound/3, truncated to ±bound.
fn truncated_normal(bound: f64, rng: &mut dyn RngCore) -> f64 {
    if bound <= 0.0 {
        return 0.0;
    }
    loop {
        let x: f64 = StandardNormal.sample(rng);
        if x.abs() <= 3.0 {
            return x * bound / 3.0;
        }
    }
}

/// The robot whose chain a row's joints belong to, for callers that want to inspect rows.
pub fn joints_of(row: &Row, robot: RobotId) -> &[f64] {
    &row.sample.joints[robot.0]
}
