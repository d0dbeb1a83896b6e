//! Poses a simulation draws: joint vectors in a box, and camera viewpoints on a target.

use armcal_geometry::{Iso3, Unit, UnitQuaternion, Vector3, s2};
use armcal_graph::{FrameId, GraphError, Sample, Values};
use armcal_kinematics::{Chain, IkOptions};
use armcal_problem::{Robot, System};
use nalgebra::Translation3;
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::{uniform, unit_vector};

/// The joint box to sample: `ranges` if given (one `[lo, hi]` per joint), else the joint
/// limits, else ±π per joint.
///
/// ```
/// let chain = armcal_kinematics::testing::reinovo_table1();
/// let b = armcal_sim::viewpoint::joint_box(&chain, None).unwrap();
/// assert_eq!(b.len(), chain.dof());
/// assert!(armcal_sim::viewpoint::joint_box(&chain, Some(&[[0.0, 1.0]])).is_err());
/// ```
pub fn joint_box(chain: &Chain, ranges: Option<&[[f64; 2]]>) -> Result<Vec<[f64; 2]>, String> {
    match ranges {
        Some(r) if r.len() != chain.dof() => Err(format!(
            "{} joint ranges given; the robot has {} joints",
            r.len(),
            chain.dof()
        )),
        Some(r) => match r
            .iter()
            .position(|[lo, hi]| !lo.is_finite() || !hi.is_finite() || lo > hi)
        {
            Some(i) => Err(format!(
                "joint range {} is [{}, {}]: expected finite lo ≤ hi",
                i + 1,
                r[i][0],
                r[i][1]
            )),
            None => Ok(r.to_vec()),
        },
        None => Ok(chain
            .joint_limits()
            .into_iter()
            .map(|l| l.unwrap_or([-std::f64::consts::PI, std::f64::consts::PI]))
            .collect()),
    }
}

/// A joint vector drawn uniformly in `joint_box`.
pub fn random_joints<R: Rng + ?Sized>(rng: &mut R, joint_box: &[[f64; 2]]) -> Vec<f64> {
    joint_box
        .iter()
        .map(|[lo, hi]| uniform(rng, *lo, *hi))
        .collect()
}

/// Logged joint values: `q` plus Gaussian noise of standard deviation `sigma` per joint
/// (nothing drawn when `sigma` is 0).
pub fn with_joint_noise<R: Rng + ?Sized>(rng: &mut R, q: &[f64], sigma: f64) -> Vec<f64> {
    if sigma == 0.0 {
        return q.to_vec();
    }
    q.iter()
        .map(|v| {
            let n: f64 = StandardNormal.sample(rng);
            v + sigma * n
        })
        .collect()
}

/// Where a camera may stand to see a planar target (its z axis the plate normal).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Viewing {
    /// Camera-to-target distance range (m).
    pub distance: [f64; 2],
    /// Largest angle between the viewing ray and the plate normal (rad).
    pub max_tilt: f64,
}

/// A camera pose (in the frame `frame_from_target` is given in) looking at the target's
/// origin along its optical axis (its z axis) from the plate's front side (the target's +z
/// half-space), at a distance drawn in `viewing.distance`, the ray tilted from the normal by
/// up to `viewing.max_tilt` (uniform on that spherical cap), with a uniform roll.
///
/// ```
/// use armcal_sim::viewpoint::{Viewing, viewpoint};
/// let mut rng = armcal_sim::stream(1, "doc");
/// let target = armcal_geometry::Iso3::translation(1.0, 0.0, 0.0);
/// let v = Viewing { distance: [0.3, 0.5], max_tilt: 0.5 };
/// let camera = viewpoint(&mut rng, &target, &v);
/// let target_in_camera = camera.inverse() * target;
/// let p = target_in_camera.translation.vector;
/// assert!(p.x.abs() < 1e-12 && p.y.abs() < 1e-12 && p.z >= 0.3 && p.z <= 0.5);
/// ```
pub fn viewpoint<R: Rng + ?Sized>(
    rng: &mut R,
    frame_from_target: &Iso3,
    viewing: &Viewing,
) -> Iso3 {
    let normal = frame_from_target.rotation * Vector3::z_axis();
    // Uniform on the cap: cos(tilt) uniform in [cos(max_tilt), 1].
    let cos_tilt = uniform(rng, viewing.max_tilt.min(std::f64::consts::PI).cos(), 1.0);
    let tilt = cos_tilt.clamp(-1.0, 1.0).acos();
    let basis = s2::tangent_basis(&normal);
    let azimuth = uniform(rng, -std::f64::consts::PI, std::f64::consts::PI);
    let tilt_axis = basis.column(0) * azimuth.cos() + basis.column(1) * azimuth.sin();
    let ray = UnitQuaternion::from_scaled_axis(tilt_axis * tilt) * normal;
    let distance = uniform(rng, viewing.distance[0], viewing.distance[1]);
    let position = frame_from_target.translation.vector + ray.into_inner() * distance;
    let looking = Unit::new_unchecked(-ray.into_inner());
    let roll = uniform(rng, -std::f64::consts::PI, std::f64::consts::PI);
    let rotation = s2::minimal_rotation(&Vector3::z_axis(), &looking)
        * UnitQuaternion::from_scaled_axis(Vector3::z() * roll);
    Iso3::from_parts(Translation3::from(position), rotation)
}

/// How [`camera_joints_viewing`] searches for a camera-robot pose.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewSearch {
    /// Where the camera may stand.
    pub viewing: Viewing,
    /// The camera robot's joint box (for IK restarts; see [`joint_box`]).
    pub joint_box: Vec<[f64; 2]>,
    /// Viewpoints tried before giving up.
    pub tries: usize,
    /// IK restarts per viewpoint.
    pub ik_restarts: usize,
}

/// Joint values of `robot` (the camera robot) on the TRUE system `truth` that put `camera`
/// at a random [`viewpoint`] on `target`, the other robots' joints taken from `sample`; `None`
/// when no drawn viewpoint is reachable (the caller counts a rejected pose).
///
/// The target's pose must not depend on the camera robot's joints (it sits on another robot
/// or in the world), and the camera must hang below the robot's flange.
#[allow(clippy::too_many_arguments)]
pub fn camera_joints_viewing<R: Rng + ?Sized>(
    rng: &mut R,
    system: &System,
    truth: &Values,
    sample: &Sample,
    robot: &Robot,
    camera: FrameId,
    target: FrameId,
    search: &ViewSearch,
) -> Result<Option<Vec<f64>>, GraphError> {
    let graph = &system.graph;
    let base_from_target = graph.transform(robot.base, target, truth, sample)?;
    let flange_from_camera = graph.transform(robot.flange, camera, truth, sample)?;
    let chain = &truth.chains[robot.id.0];
    let seed: Vec<f64> = search
        .joint_box
        .iter()
        .map(|[lo, hi]| 0.5 * (lo + hi))
        .collect();
    let ik = IkOptions::default();
    for _ in 0..search.tries {
        let base_from_camera = viewpoint(rng, &base_from_target, &search.viewing);
        let base_from_flange = base_from_camera * flange_from_camera.inverse();
        let solution =
            chain.inverse_with_restarts(&base_from_flange, &seed, &ik, search.ik_restarts, || {
                random_joints(rng, &search.joint_box)
            });
        if let Ok(solution) = solution {
            return Ok(Some(solution.q));
        }
    }
    Ok(None)
}

/// A random direction, re-exported for simulations that need one.
pub fn direction<R: Rng + ?Sized>(rng: &mut R) -> Vector3<f64> {
    unit_vector(rng)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn viewpoints_respect_distance_and_tilt() {
        let mut rng = crate::stream(7, "viewpoint");
        let target =
            armcal_geometry::se3::exp(&nalgebra::Vector6::new(0.3, -1.2, 2.0, 0.5, 0.1, 0.2));
        let v = Viewing {
            distance: [0.3, 0.8],
            max_tilt: 0.6,
        };
        for _ in 0..200 {
            let camera = viewpoint(&mut rng, &target, &v);
            let t = camera.inverse() * target;
            let p = t.translation.vector;
            assert!(p.x.hypot(p.y) < 1e-9, "the target is on the optical axis");
            assert!((0.3 - 1e-12..=0.8 + 1e-12).contains(&p.z));
            // The plate faces the camera within the tilt: its normal points back at it.
            let normal_in_camera = t.rotation * Vector3::z();
            let tilt = (-normal_in_camera.z).clamp(-1.0, 1.0).acos();
            assert!(tilt <= 0.6 + 1e-9, "{tilt}");
        }
    }
    #[test]
    fn camera_robot_reaches_a_view_of_the_target() {
        use armcal_graph::{FrameGraph, Link, RobotId};
        let chain = armcal_kinematics::testing::reinovo_table1();
        let mut b = FrameGraph::builder();
        b.frame("a.base")
            .frame("a.flange")
            .frame("camera")
            .frame("target");
        // The target 0.6 m in front of the robot, its plate normal facing back at the robot.
        let target = Iso3::from_parts(
            Translation3::new(0.6, 0.0, 0.3),
            UnitQuaternion::from_scaled_axis(Vector3::y() * -std::f64::consts::FRAC_PI_2),
        );
        b.link("a.base", "a.flange", Link::Chain(RobotId(0)))
            .link(
                "a.flange",
                "camera",
                Link::Fixed(Iso3::translation(0.0, 0.05, 0.03)),
            )
            .link("a.base", "target", Link::Fixed(target));
        let graph = b.build().unwrap();
        let robot = Robot {
            name: "a".into(),
            id: RobotId(0),
            base: graph.frame("a.base").unwrap(),
            flange: graph.frame("a.flange").unwrap(),
        };
        let values = Values {
            unknowns: vec![],
            chains: vec![chain.clone()],
        };
        let system = System {
            graph,
            robots: vec![robot.clone()],
            unknowns: vec![],
            nominal: values.clone(),
            kinematic_unknowns: vec![],
        };
        let search = ViewSearch {
            viewing: Viewing {
                distance: [0.25, 0.35],
                max_tilt: 0.4,
            },
            joint_box: joint_box(&chain, None).unwrap(),
            tries: 20,
            ik_restarts: 5,
        };
        let (camera, tgt) = (
            system.graph.frame("camera").unwrap(),
            system.graph.frame("target").unwrap(),
        );
        let mut rng = crate::stream(3, "view");
        let sample = Sample {
            joints: vec![vec![]],
            measured: vec![],
        };
        let q = camera_joints_viewing(
            &mut rng, &system, &values, &sample, &robot, camera, tgt, &search,
        )
        .unwrap()
        .expect("a reachable view");
        let at = Sample {
            joints: vec![q],
            measured: vec![],
        };
        let p = system
            .graph
            .transform(camera, tgt, &values, &at)
            .unwrap()
            .translation
            .vector;
        assert!(
            p.x.hypot(p.y) < 1e-6 && (0.25 - 1e-6..=0.35 + 1e-6).contains(&p.z),
            "{p:?}"
        );
    }
}
