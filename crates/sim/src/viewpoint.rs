//! Poses a simulation draws: joint vectors in a box, and camera viewpoints on a target.

use armcal_geometry::{Iso3, Unit, UnitQuaternion, Vector3, s2};
use armcal_graph::{FrameId, GraphError, Sample, Values};
use armcal_kinematics::{Chain, IkOptions};
use armcal_problem::{Robot, SpecError, System, Units, check};
use nalgebra::Translation3;
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::uniform;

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

/// The middle of each joint's range in `joint_box`: a seed for IK that stays clear of the
/// limits.
///
/// ```
/// assert_eq!(armcal_sim::viewpoint::middle(&[[-1.0, 3.0], [0.0, 0.0]]), vec![1.0, 0.0]);
/// ```
pub fn middle(joint_box: &[[f64; 2]]) -> Vec<f64> {
    joint_box.iter().map(|[lo, hi]| 0.5 * (lo + hi)).collect()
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
    Ok(reach_drawn_flange_poses(
        rng,
        &truth.chains[robot.id.0],
        search,
        |rng| viewpoint(rng, &base_from_target, &search.viewing) * flange_from_camera.inverse(),
    ))
}

/// The first of up to `search.tries` flange poses `draw` gives that the chain's IK (with
/// `search.ik_restarts` random restarts in the joint box) reaches.
fn reach_drawn_flange_poses<R: Rng + ?Sized>(
    rng: &mut R,
    chain: &Chain,
    search: &ViewSearch,
    mut draw: impl FnMut(&mut R) -> Iso3,
) -> Option<Vec<f64>> {
    let seed = middle(&search.joint_box);
    let ik = IkOptions::default();
    for _ in 0..search.tries {
        let base_from_flange = draw(rng);
        let solution =
            chain.inverse_with_restarts(&base_from_flange, &seed, &ik, search.ik_restarts, || {
                random_joints(rng, &search.joint_box)
            });
        if let Ok(solution) = solution {
            return Some(solution.q);
        }
    }
    None
}

/// Joint values of `robot` (carrying `target`: an eye-to-hand cell) on the TRUE system
/// `truth` that put the target in a random view of `camera`, the other robots' joints taken
/// from `sample`; `None` when no drawn view is reachable.
///
/// The mirror of [`camera_joints_viewing`]: the camera's pose relative to the target is drawn
/// as there ([`viewpoint`] in the target's frame: the camera on the plate's front side at a
/// distance in `viewing.distance`, looking at its origin, the ray within `viewing.max_tilt` of
/// the normal, a uniform roll), and the robot moves the target to where that puts it in front
/// of the camera, which must not depend on the robot's joints (fixed in the world or on
/// another robot).
#[allow(clippy::too_many_arguments)]
pub fn target_joints_in_view<R: Rng + ?Sized>(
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
    let base_from_camera = graph.transform(robot.base, camera, truth, sample)?;
    let flange_from_target = graph.transform(robot.flange, target, truth, sample)?;
    Ok(reach_drawn_flange_poses(
        rng,
        &truth.chains[robot.id.0],
        search,
        |rng| {
            let target_from_camera = viewpoint(rng, &Iso3::identity(), &search.viewing);
            base_from_camera * target_from_camera.inverse() * flange_from_target.inverse()
        },
    ))
}

/// The default `max_tilt` of a simulated PnP camera: 30°, a checkerboard still detected
/// reliably.
pub const DEFAULT_MAX_TILT_RAD: f64 = 30.0 * std::f64::consts::PI / 180.0;

/// The simulation keys of a camera that measures a target's pose (a PnP solve on a
/// checkerboard), as a plugin's `[constraints.simulation]` table gives them: in the scenario
/// file's units, unchecked. [`PnpViews::from_keys`] checks and converts them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PnpKeys<'a> {
    /// `distance`: `[lo, hi]`, camera origin to target origin (length unit).
    pub distance: [f64; 2],
    /// `max_tilt`: the largest angle between the viewing ray and the plate normal (angle
    /// unit); [`DEFAULT_MAX_TILT_RAD`] if absent.
    pub max_tilt: Option<f64>,
    /// `[lo, hi]` per joint of the robot that moves between views (the camera robot, or in
    /// an eye-to-hand cell the target robot), for IK restarts (angle unit, length unit for a
    /// prismatic joint); its joint limits if absent.
    pub moving_robot_joints: Option<&'a [[f64; 2]]>,
    /// The key `moving_robot_joints` was read from, under `simulation.`
    /// (`camera_robot_joints`, or `target_robot_joints` when the target robot moves).
    pub moving_robot_key: &'a str,
    /// `rotation_noise`: PnP rotation noise σ per axis (angle unit).
    pub rotation_noise: f64,
    /// `position_noise`: PnP position noise σ per axis (length unit).
    pub position_noise: f64,
    /// `tries`: viewpoints drawn per view before it is given up.
    pub tries: usize,
    /// `ik_restarts`: random IK restarts per viewpoint.
    pub ik_restarts: usize,
}

impl PnpKeys<'_> {
    /// The default `tries`, for `#[serde(default = "…")]`.
    pub fn default_tries() -> usize {
        20
    }

    /// The default `ik_restarts`, for `#[serde(default = "…")]`.
    pub fn default_ik_restarts() -> usize {
        4
    }

    /// The PnP noise keys of a constraint block (`simulation.rotation_noise` and
    /// `simulation.position_noise`, in the file's units) multiplied by `factor`, for
    /// [`ConstraintKind::scale_noise`](armcal_problem::ConstraintKind::scale_noise). Absent
    /// keys are 0 and stay absent; a block without `[constraints.simulation]` is unchanged.
    ///
    /// ```
    /// use armcal_sim::viewpoint::PnpKeys;
    /// let mut block: toml::Table =
    ///     toml::from_str("[simulation]\ndistance = [300, 600]\nrotation_noise = 0.05").unwrap();
    /// PnpKeys::scale_noise(&mut block, 2.0).unwrap();
    /// assert_eq!(block["simulation"]["rotation_noise"].as_float(), Some(0.1));
    /// assert!(!block["simulation"].as_table().unwrap().contains_key("position_noise"));
    /// ```
    pub fn scale_noise(block: &mut toml::Table, factor: f64) -> Result<(), SpecError> {
        for key in ["simulation.rotation_noise", "simulation.position_noise"] {
            armcal_problem::noise::scale_key(block, key, factor, None)?;
        }
        Ok(())
    }
}

/// How a simulated camera on a robot views a target and measures its pose, in SI units:
/// where it may stand, how the camera robot searches for such a pose
/// ([`PnpViews::search`]), and the PnP noise of the measurement ([`PnpViews::measure`]).
///
/// ```
/// use armcal_sim::viewpoint::{PnpKeys, PnpViews};
/// let chain = armcal_kinematics::testing::reinovo_table1();
/// let keys = PnpKeys {
///     distance: [300.0, 600.0],
///     max_tilt: None,
///     moving_robot_joints: None,
///     moving_robot_key: "camera_robot_joints",
///     rotation_noise: 0.05,
///     position_noise: 0.3,
///     tries: 20,
///     ik_restarts: 4,
/// };
/// let units = armcal_problem::Units::default(); // mm, deg
/// let views = PnpViews::from_keys(&keys, &units, ("active", &chain)).unwrap();
/// assert_eq!(views.viewing.distance, [0.3, 0.6]);
/// assert_eq!(views.search(&chain).unwrap().joint_box.len(), chain.dof());
/// let bad = PnpKeys { max_tilt: Some(90.0), ..keys };
/// let e = PnpViews::from_keys(&bad, &units, ("active", &chain)).unwrap_err();
/// assert_eq!(e.key.as_deref(), Some("simulation.max_tilt"));
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct PnpViews {
    /// Where the camera may stand (distance range in m, largest tilt in rad).
    pub viewing: Viewing,
    /// Sampling box of the moving robot's joints (rad, or m for a prismatic joint); its joint
    /// limits if `None`.
    pub moving_robot_joints: Option<Vec<[f64; 2]>>,
    /// The key the box was read from ([`PnpKeys::moving_robot_key`]), for messages.
    pub moving_robot_key: String,
    /// PnP rotation noise σ per axis (rad), applied as [`crate::noisy_pose`] does.
    pub rotation_noise: f64,
    /// PnP position noise σ per axis (m).
    pub position_noise: f64,
    /// Viewpoints tried per view.
    pub tries: usize,
    /// IK restarts per viewpoint.
    pub ik_restarts: usize,
}

impl PnpViews {
    /// Checks the keys and converts them to SI; errors name their key under `simulation.`.
    /// `moving_robot` is the name and nominal chain of the robot that moves between views,
    /// whose joint count and joint kinds the joint box must match.
    ///
    /// `distance` needs `0 < lo ≤ hi`; `max_tilt` is in `[0°, 90°)`, since from 90° on the
    /// camera would see the plate edge-on or from behind; the noises are `≥ 0`; `tries ≥ 1`.
    pub fn from_keys(
        keys: &PnpKeys<'_>,
        units: &Units,
        (robot, chain): (&str, &Chain),
    ) -> Result<Self, SpecError> {
        let [lo, hi] =
            check::positive_interval("simulation.distance", keys.distance, ["lo", "hi"])?;
        let max_tilt = match keys.max_tilt {
            None => DEFAULT_MAX_TILT_RAD,
            Some(t) => {
                let t_si = units.angle_to_si(t);
                if !(t_si.is_finite() && (0.0..std::f64::consts::FRAC_PI_2).contains(&t_si)) {
                    return Err(SpecError::at(
                        "simulation.max_tilt",
                        format!(
                            "expected an angle in [0°, 90°) between the viewing ray and the plate normal, got {t}"
                        ),
                    ));
                }
                t_si
            }
        };
        let noise = |key: &str, v: f64| check::non_negative(key, v, "standard deviation");
        let rotation_noise = noise("simulation.rotation_noise", keys.rotation_noise)?;
        let position_noise = noise("simulation.position_noise", keys.position_noise)?;
        let moving_robot_joints = keys
            .moving_robot_joints
            .map(|ranges| {
                let si: Vec<[f64; 2]> = ranges
                    .iter()
                    .enumerate()
                    .map(|(j, r)| r.map(|v| units.joint_to_si(chain, j, v)))
                    .collect();
                joint_box(chain, Some(&si)).map_err(|e| {
                    SpecError::at(
                        format!("simulation.{}", keys.moving_robot_key),
                        format!("robot `{robot}`: {e}"),
                    )
                })?;
                Ok(si)
            })
            .transpose()?;
        Ok(PnpViews {
            viewing: Viewing {
                distance: [units.length_to_si(lo), units.length_to_si(hi)],
                max_tilt,
            },
            moving_robot_joints,
            moving_robot_key: keys.moving_robot_key.to_string(),
            rotation_noise: units.angle_to_si(rotation_noise),
            position_noise: units.length_to_si(position_noise),
            tries: check::at_least_one("simulation.tries", keys.tries)?,
            ik_restarts: keys.ik_restarts,
        })
    }

    /// The search for poses of the moving robot ([`camera_joints_viewing`],
    /// [`target_joints_in_view`]) on `moving_chain`, its TRUE chain.
    pub fn search(&self, moving_chain: &Chain) -> Result<ViewSearch, String> {
        Ok(ViewSearch {
            viewing: self.viewing,
            joint_box: joint_box(moving_chain, self.moving_robot_joints.as_deref())
                .map_err(|e| format!("{}: {e}", self.moving_robot_key))?,
            tries: self.tries,
            ik_restarts: self.ik_restarts,
        })
    }

    /// The pose a PnP solve reports for the true `camera_from_target`: [`crate::noisy_pose`]
    /// with `rotation_noise` and `position_noise`.
    pub fn measure<R: Rng + ?Sized>(&self, rng: &mut R, camera_from_target: &Iso3) -> Iso3 {
        crate::noisy_pose(
            rng,
            camera_from_target,
            self.rotation_noise,
            self.position_noise,
        )
    }
}

/// Where a robot's reach is measured from and how far it goes: the origin of the first
/// link's frame at zero joint angle (the first joint turns about the base z axis, so it does
/// not move), and an upper bound on the flange's distance from it, the sum of the links'
/// [`length_bound`](armcal_kinematics::Link::length_bound)s after the first.
///
/// ```
/// let chain = armcal_kinematics::testing::reinovo_table1();
/// let (shoulder, reach) = armcal_sim::viewpoint::shoulder_and_reach(&chain);
/// assert!(reach > 0.0 && shoulder.norm() < reach);
/// ```
pub fn shoulder_and_reach(chain: &Chain) -> (Vector3<f64>, f64) {
    let shoulder = chain
        .links
        .first()
        .map_or_else(Vector3::zeros, |l| l.transform(0.0).translation.vector);
    let reach = chain.links.iter().skip(1).map(|l| l.length_bound()).sum();
    (shoulder, reach)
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
    fn pnp_keys() -> PnpKeys<'static> {
        PnpKeys {
            distance: [300.0, 600.0],
            max_tilt: Some(35.0),
            moving_robot_joints: None,
            moving_robot_key: "camera_robot_joints",
            rotation_noise: 0.05,
            position_noise: 0.3,
            tries: 20,
            ik_restarts: 4,
        }
    }

    #[test]
    fn pnp_keys_convert_to_si_and_bad_ones_are_named() {
        let chain = armcal_kinematics::testing::reinovo_table1();
        let units = Units::default();
        let robot = ("active", &chain);
        let views = PnpViews::from_keys(&pnp_keys(), &units, robot).unwrap();
        assert_eq!(views.viewing.distance, [0.3, 0.6]);
        assert!((views.viewing.max_tilt - 35f64.to_radians()).abs() < 1e-15);
        assert!((views.rotation_noise - 0.05f64.to_radians()).abs() < 1e-15);
        assert!((views.position_noise - 3e-4).abs() < 1e-15);
        assert_eq!((views.tries, views.ik_restarts), (20, 4));
        let default_tilt = PnpKeys {
            max_tilt: None,
            ..pnp_keys()
        };
        assert_eq!(
            PnpViews::from_keys(&default_tilt, &units, robot)
                .unwrap()
                .viewing
                .max_tilt,
            DEFAULT_MAX_TILT_RAD
        );
        let ranges = vec![[-90.0, 90.0]; chain.dof()];
        let boxed = PnpKeys {
            moving_robot_joints: Some(&ranges),
            ..pnp_keys()
        };
        let views = PnpViews::from_keys(&boxed, &units, robot).unwrap();
        let b = views.search(&chain).unwrap().joint_box;
        assert!(
            b.iter()
                .all(|[lo, hi]| (hi - std::f64::consts::FRAC_PI_2).abs() < 1e-15 && *lo == -hi)
        );

        let error = |keys: PnpKeys<'_>| PnpViews::from_keys(&keys, &units, robot).unwrap_err();
        let e = error(PnpKeys {
            distance: [600.0, 300.0],
            ..pnp_keys()
        });
        assert_eq!(e.key.as_deref(), Some("simulation.distance"));
        for tilt in [-1.0, 90.0, f64::NAN] {
            let e = error(PnpKeys {
                max_tilt: Some(tilt),
                ..pnp_keys()
            });
            assert_eq!(e.key.as_deref(), Some("simulation.max_tilt"), "{tilt}");
        }
        let e = error(PnpKeys {
            position_noise: -0.1,
            ..pnp_keys()
        });
        assert_eq!(e.key.as_deref(), Some("simulation.position_noise"));
        let e = error(PnpKeys {
            tries: 0,
            ..pnp_keys()
        });
        assert_eq!(e.to_string(), "key `simulation.tries`: expected at least 1");
        let short = [[0.0, 1.0]];
        let e = error(PnpKeys {
            moving_robot_joints: Some(&short),
            ..pnp_keys()
        });
        assert_eq!(
            e.to_string(),
            "key `simulation.camera_robot_joints`: robot `active`: 1 joint ranges given; the robot has 6 joints"
        );
        let e = error(PnpKeys {
            moving_robot_joints: Some(&short),
            moving_robot_key: "target_robot_joints",
            ..pnp_keys()
        });
        assert_eq!(e.key.as_deref(), Some("simulation.target_robot_joints"));
    }

    #[test]
    fn measurements_carry_the_pnp_noise_and_none_without_it() {
        let chain = armcal_kinematics::testing::reinovo_table1();
        let units = Units::default();
        let t = armcal_geometry::se3::exp(&nalgebra::Vector6::new(0.3, -0.2, 0.1, 0.0, 0.05, 0.4));
        let quiet = PnpKeys {
            rotation_noise: 0.0,
            position_noise: 0.0,
            ..pnp_keys()
        };
        let views = PnpViews::from_keys(&quiet, &units, ("a", &chain)).unwrap();
        let mut rng = crate::stream(5, "pnp");
        assert_eq!(views.measure(&mut rng, &t), t);
        let views = PnpViews::from_keys(&pnp_keys(), &units, ("a", &chain)).unwrap();
        let n = 400;
        let mean_square: f64 = (0..n)
            .map(|_| {
                (views.measure(&mut rng, &t).translation.vector - t.translation.vector)
                    .norm_squared()
            })
            .sum::<f64>()
            / n as f64;
        // Three axes of σ = 0.3 mm: E‖n‖² = 3σ²; 400 draws put the estimate within ±15 %.
        let expected = 3.0 * 3e-4 * 3e-4;
        assert!(
            (mean_square / expected - 1.0).abs() < 0.15,
            "{mean_square} vs {expected}"
        );
    }

    /// One Reinovo arm `a` and the frames `camera` and `target`, each hung from `a.base` or
    /// `a.flange` by a fixed link: `(system, robot, camera, target)`.
    fn one_arm_cell(
        camera: (&str, Iso3),
        target: (&str, Iso3),
    ) -> (System, Robot, FrameId, FrameId) {
        use armcal_graph::{FrameGraph, Link, RobotId};
        let chain = armcal_kinematics::testing::reinovo_table1();
        let mut b = FrameGraph::builder();
        b.frame("a.base")
            .frame("a.flange")
            .frame("camera")
            .frame("target");
        b.link("a.base", "a.flange", Link::Chain(RobotId(0)))
            .link(camera.0, "camera", Link::Fixed(camera.1))
            .link(target.0, "target", Link::Fixed(target.1));
        let graph = b.build().unwrap();
        let robot = Robot {
            name: "a".into(),
            id: RobotId(0),
            base: graph.frame("a.base").unwrap(),
            flange: graph.frame("a.flange").unwrap(),
        };
        let (camera, target) = (
            graph.frame("camera").unwrap(),
            graph.frame("target").unwrap(),
        );
        let values = Values {
            unknowns: vec![],
            chains: vec![chain],
        };
        let system = System {
            graph,
            robots: vec![robot.clone()],
            unknowns: vec![],
            nominal: values,
            kinematic_unknowns: vec![],
        };
        (system, robot, camera, target)
    }

    fn search(system: &System, distance: [f64; 2], max_tilt: f64) -> ViewSearch {
        ViewSearch {
            viewing: Viewing { distance, max_tilt },
            joint_box: joint_box(&system.nominal.chains[0], None).unwrap(),
            tries: 20,
            ik_restarts: 5,
        }
    }

    /// `camera_from_target` at the arm's joints `q`.
    fn seen(system: &System, camera: FrameId, target: FrameId, q: Vec<f64>) -> Iso3 {
        let at = Sample {
            joints: vec![q],
            measured: vec![],
        };
        system
            .graph
            .transform(camera, target, &system.nominal, &at)
            .unwrap()
    }

    /// The other robots' joints: there are none.
    fn no_joints() -> Sample {
        Sample {
            joints: vec![vec![]],
            measured: vec![],
        }
    }

    #[test]
    fn camera_robot_reaches_a_view_of_the_target() {
        // The target 0.6 m in front of the robot, its plate normal facing back at the robot.
        let target = Iso3::from_parts(
            Translation3::new(0.6, 0.0, 0.3),
            UnitQuaternion::from_scaled_axis(Vector3::y() * -std::f64::consts::FRAC_PI_2),
        );
        let (system, robot, camera, tgt) = one_arm_cell(
            ("a.flange", Iso3::translation(0.0, 0.05, 0.03)),
            ("a.base", target),
        );
        let search = search(&system, [0.25, 0.35], 0.4);
        let mut rng = crate::stream(3, "view");
        let q = camera_joints_viewing(
            &mut rng,
            &system,
            &system.nominal,
            &no_joints(),
            &robot,
            camera,
            tgt,
            &search,
        )
        .unwrap()
        .expect("a reachable view");
        let p = seen(&system, camera, tgt, q).translation.vector;
        assert!(
            p.x.hypot(p.y) < 1e-6 && (0.25 - 1e-6..=0.35 + 1e-6).contains(&p.z),
            "{p:?}"
        );
    }

    #[test]
    fn target_robot_brings_the_target_into_a_fixed_cameras_view() {
        // A camera on a tripod 1 m in front of the robot, 0.4 m up, looking back at it (its
        // optical axis, z, along −x of the base).
        let tripod = Iso3::from_parts(
            Translation3::new(1.0, 0.0, 0.4),
            UnitQuaternion::from_scaled_axis(Vector3::y() * -std::f64::consts::FRAC_PI_2),
        );
        let (system, robot, camera, tgt) = one_arm_cell(
            ("a.base", tripod),
            ("a.flange", Iso3::translation(0.0, 0.0, 0.05)),
        );
        let search = search(&system, [0.4, 0.6], 0.5);
        let mut rng = crate::stream(4, "view");
        for _ in 0..5 {
            let q = target_joints_in_view(
                &mut rng,
                &system,
                &system.nominal,
                &no_joints(),
                &robot,
                camera,
                tgt,
                &search,
            )
            .unwrap()
            .expect("a reachable view");
            let t = seen(&system, camera, tgt, q);
            let p = t.translation.vector;
            assert!(
                p.x.hypot(p.y) < 1e-6 && (0.4 - 1e-6..=0.6 + 1e-6).contains(&p.z),
                "{p:?}"
            );
            // The plate faces the camera within the tilt.
            let tilt = (-(t.rotation * Vector3::z()).z).clamp(-1.0, 1.0).acos();
            assert!(tilt <= 0.5 + 1e-6, "{tilt}");
        }
    }
}
