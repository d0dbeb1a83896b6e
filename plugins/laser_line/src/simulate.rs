//! Simulation of laser-line data collection on the TRUE system.
//!
//! For each virtual constraint (one laser pose):
//! 1. The laser robot's joints are drawn uniformly in `laser_robot_joints` (its joint limits
//!    by default); the TRUE beam (true transforms and kinematics) is expressed in the detector
//!    robot's base. A laser fixed in the world has one beam for every pose.
//! 2. For the `i`-th of the `m` readings, a distance `L` along the beam is drawn uniformly in
//!    the `i`-th of `m` equal parts of `[L_min, L_max]` (stratified, so the readings span the
//!    range as eq. 15 spaces the optical axis's points), giving the beam point `p`.
//! 3. A detector pose: its normal (the detector frame's z axis) faces the laser, tilted from
//!    the beam by `τ` in `[τ_min, τ_max]` (uniform on that zone of the sphere) in a random
//!    direction, with a random roll about the normal; the true offset `(u, v)` is drawn
//!    uniformly in `[−offset, offset]²` and the detector centre put at
//!    `p − R_detector·(u, v, 0)`, so the beam hits the detector at `(u, v)`.
//! 4. The detector robot's joints by IK on the TRUE system (`Chain::inverse_with_restarts`,
//!    restarts from random joints in its limits). The reading is then the TRUE hit computed
//!    from those joints (the IK tolerance does not enter the data) plus Gaussian spot noise
//!    of `spot_noise` per axis; a reading beyond `half_size` is off the detector and the pose
//!    is redrawn. Up to `orientation_tries` detector poses are tried per beam point; if none
//!    is reachable the laser pose is rejected and counted, and sampling goes on until `n`
//!    poses are found or `max_attempts` is reached (an error).
//!
//! The logged joint values are the true ones plus `SimPlan::joint_noise_rad` per joint.

use armcal_geometry::{Iso3, Unit, UnitQuaternion, Vector3, s2};
use armcal_graph::{RobotId, Sample, Values};
use armcal_kinematics::{Chain, IkOptions, JointKind};
use armcal_problem::{Dataset, Row, SimError, SimOutput, SimPlan, System};
use armcal_sim::uniform;
use armcal_sim::viewpoint::{joint_box, middle, random_joints, with_joint_noise};
use nalgebra::{Translation3, Vector2};
use rand::RngCore;
use rand_distr::{Distribution, StandardNormal};

use crate::{LaserLine, SimulationSettings, beam_hit};

/// Runs the simulation; see the module documentation.
pub fn simulate(
    constraint: &LaserLine,
    system: &System,
    truth: &Values,
    plan: &SimPlan,
    rng: &mut dyn RngCore,
) -> Result<SimOutput, SimError> {
    let settings = constraint
        .simulation
        .as_ref()
        .ok_or_else(|| SimError::no_simulation_block(constraint))?;
    let structure = constraint.structure(system).map_err(SimError::Structure)?;
    let detector_robot = &system.robots[structure.detector_robot.0];
    let detector_chain = &truth.chains[detector_robot.id.0];
    let detector_box = joint_box(detector_chain, None).map_err(SimError::Structure)?;
    let laser_box = structure
        .laser_robot
        .map(|r| joint_box(&truth.chains[r.0], settings.laser_robot_joints.as_deref()))
        .transpose()
        .map_err(|m| SimError::Structure(format!("laser_robot_joints: {m}")))?;
    let m = plan.points_per_constraint;
    if m == 0 {
        return Err(SimError::Structure(
            "points_per_constraint must be at least 1".into(),
        ));
    }

    let zeros: Vec<Vec<f64>> = truth.chains.iter().map(|c| vec![0.0; c.dof()]).collect();
    let mut sample = Sample {
        joints: zeros,
        measured: Vec::new(),
    };
    let detector_from_flange =
        system
            .graph
            .transform(constraint.detector, detector_robot.flange, truth, &sample)?;
    let collector = Collector {
        constraint,
        system,
        truth,
        settings,
        robot: detector_robot.id,
        chain: detector_chain,
        detector_box: &detector_box,
        detector_from_flange,
        reach: reach(detector_chain),
        ik: IkOptions::default(),
    };

    let mut rows = Vec::with_capacity(plan.constraints * m);
    let (mut found, mut attempts) = (0usize, 0usize);
    let mut rejections = std::collections::BTreeMap::<String, usize>::new();
    while found < plan.constraints {
        if plan.hopeless(found, attempts) {
            return Err(SimError::Infeasible {
                found,
                wanted: plan.constraints,
                attempts,
                reason: "the laser robot's sampled poses rarely aim the beam into the detector \
                         robot's workspace; narrow laser_robot_joints or the distance range"
                    .into(),
            });
        }
        attempts += 1;
        let q_laser = laser_box.as_deref().map(|b| random_joints(rng, b));
        if let (Some(r), Some(q)) = (structure.laser_robot, &q_laser) {
            sample.joints[r.0].clone_from(q);
        }
        // Step 1: the true beam in the detector robot's base.
        let base_from_laser =
            system
                .graph
                .transform(detector_robot.base, constraint.laser, truth, &sample)?;
        let mut readings = Vec::with_capacity(m);
        let mut seed = middle(&detector_box);
        for i in 0..m {
            let Some((q, reading)) =
                collector.reading(&base_from_laser, &sample, (i, m), &seed, rng)?
            else {
                break;
            };
            seed.clone_from(&q);
            readings.push((q, reading));
        }
        if readings.len() < m {
            *rejections
                .entry("a reading point of the beam the detector robot cannot reach".into())
                .or_default() += 1;
            continue;
        }
        let id = plan.first_id + found as u32;
        for (q_detector, reading) in readings {
            let mut joints = sample.joints.clone();
            if let (Some(r), Some(q)) = (structure.laser_robot, &q_laser) {
                joints[r.0] = with_joint_noise(rng, q, plan.joint_noise_rad);
            }
            joints[detector_robot.id.0] = with_joint_noise(rng, &q_detector, plan.joint_noise_rad);
            rows.push(Row {
                block: plan.block,
                line: id,
                sample: Sample {
                    joints,
                    measured: Vec::new(),
                },
                measurement: vec![reading.x, reading.y],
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

/// The detector robot's true joints for one reading, and the (noisy) reading `(u, v)` (m).
type Reading = (Vec<f64>, Vector2<f64>);

/// What one reading needs besides the beam.
struct Collector<'a> {
    constraint: &'a LaserLine,
    system: &'a System,
    truth: &'a Values,
    settings: &'a SimulationSettings,
    /// The detector robot.
    robot: RobotId,
    /// Its true chain.
    chain: &'a Chain,
    detector_box: &'a [[f64; 2]],
    detector_from_flange: Iso3,
    /// No flange pose farther than this from the detector robot's base is reachable (m).
    reach: f64,
    ik: IkOptions,
}

impl Collector<'_> {
    /// Steps 2–4 for reading `i` of `m` on the beam `base_from_laser` (the laser robot at its
    /// joints in `sample`): the detector robot's true joints and the noisy reading, or `None`
    /// if no tried pose is reachable.
    fn reading(
        &self,
        base_from_laser: &Iso3,
        sample: &Sample,
        (i, m): (usize, usize),
        seed: &[f64],
        rng: &mut dyn RngCore,
    ) -> Result<Option<Reading>, SimError> {
        let s = self.settings;
        let beam = base_from_laser.rotation * Vector3::z_axis();
        let part = (s.distance[1] - s.distance[0]) / m as f64;
        let lo = s.distance[0] + part * i as f64;
        let point =
            base_from_laser.translation.vector + beam.into_inner() * uniform(rng, lo, lo + part);
        for _ in 0..s.orientation_tries {
            let rotation = detector_orientation(&beam, s.tilt, rng);
            let offset = Vector3::new(
                uniform(rng, -s.offset, s.offset),
                uniform(rng, -s.offset, s.offset),
                0.0,
            );
            let base_from_detector =
                Iso3::from_parts(Translation3::from(point - rotation * offset), rotation);
            let target = base_from_detector * self.detector_from_flange;
            if target.translation.vector.norm() > self.reach {
                continue;
            }
            let mut restart = || random_joints(rng, self.detector_box);
            let Ok(solution) = self.chain.inverse_with_restarts(
                &target,
                seed,
                &self.ik,
                s.ik_restarts,
                &mut restart,
            ) else {
                continue;
            };
            // The true hit from the solved joints, not the designed offset.
            let mut at = sample.clone();
            at.joints[self.robot.0].clone_from(&solution.q);
            let detector_from_laser = self.system.graph.transform(
                self.constraint.detector,
                self.constraint.laser,
                self.truth,
                &at,
            )?;
            let noise = Vector2::new(gaussian(rng), gaussian(rng)) * s.spot_noise;
            let reading = beam_hit(&detector_from_laser).uv + noise;
            if reading.amax() > self.constraint.half_size {
                continue;
            }
            return Ok(Some((solution.q, reading)));
        }
        Ok(None)
    }
}

/// The detector's rotation in the detector robot's base: its z axis (the normal) faces back
/// along the beam, tilted by `τ` (uniform on the spherical zone `[τ_min, τ_max]`) in a random
/// direction, with a random roll.
fn detector_orientation(
    beam: &Unit<Vector3<f64>>,
    tilt: [f64; 2],
    rng: &mut dyn RngCore,
) -> UnitQuaternion<f64> {
    let facing = Unit::new_unchecked(-beam.into_inner());
    let cos_tilt = uniform(rng, tilt[1].cos(), tilt[0].cos());
    let tau = cos_tilt.clamp(-1.0, 1.0).acos();
    let basis = s2::tangent_basis(&facing);
    let azimuth = uniform(rng, -std::f64::consts::PI, std::f64::consts::PI);
    let tilt_axis = basis.column(0) * azimuth.cos() + basis.column(1) * azimuth.sin();
    let normal = UnitQuaternion::from_scaled_axis(tilt_axis * tau) * facing;
    let roll = uniform(rng, -std::f64::consts::PI, std::f64::consts::PI);
    s2::minimal_rotation(&Vector3::z_axis(), &normal)
        * UnitQuaternion::from_scaled_axis(Vector3::z() * roll)
}

/// An upper bound on the flange's distance from the base origin: each link moves it by at
/// most `√(a² + d²)` (unbounded with a prismatic joint, whose `d` moves).
fn reach(chain: &Chain) -> f64 {
    if chain.links.iter().any(|l| l.joint == JointKind::Prismatic) {
        return f64::INFINITY;
    }
    chain
        .links
        .iter()
        // √(a² + d²) for a DH row: its translation's length, whatever θ.
        .map(|l| l.transform(0.0).translation.vector.norm())
        .sum()
}

fn gaussian(rng: &mut dyn RngCore) -> f64 {
    StandardNormal.sample(rng)
}
