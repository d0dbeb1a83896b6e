//! Eye-in-hand scenes for tests and benchmarks: a fixed one, random ones like
//! `benches/peers/gen_axyb.py`, and the peers' noise model.

use armcal_geometry::{Iso3, Vector3, Vector6, se3};
use armcal_sim::{noisy_pose, stream, uniform, unit_vector};
use nalgebra::{Rotation3, Translation3, UnitQuaternion};

pub use crate::ml::Sigma;

/// Robot poses `A_i` (gripper in base), camera measurements `B_i = (A_i·X)⁻¹·Y` (target in
/// camera), the camera in the gripper `X` and the target in the base `Y`, for `n` stops whose
/// motions rotate about varied axes.
///
/// ```
/// let (robot, camera, x, _) = armcal_handeye::testing::scene(10);
/// let estimate = armcal_handeye::axxb::park(&robot, &camera).unwrap();
/// assert!((estimate.rotation.inverse() * x.rotation).angle() < 1e-9);
/// ```
pub fn scene(n: usize) -> (Vec<Iso3>, Vec<Iso3>, Iso3, Iso3) {
    let pose = |xi: [f64; 6]| se3::exp(&Vector6::from_row_slice(&xi));
    let x = pose([0.1, -0.2, 0.3, 0.05, -0.02, 0.1]);
    let y = pose([0.3, 0.2, -1.0, 0.8, 0.1, -0.2]);
    let robot: Vec<Iso3> = (0..n)
        .map(|i| {
            let f = i as f64;
            pose([
                0.5 * (0.7 * f).sin(),
                0.4 * (1.3 * f).cos(),
                0.6 * (0.3 * f).sin(),
                0.5 + 0.1 * f.cos(),
                0.2 * f.sin(),
                0.6,
            ])
        })
        .collect();
    let camera = robot.iter().map(|a| (a * x).inverse() * y).collect();
    (robot, camera, x, y)
}

/// A random scene drawn like `gen_axyb.py`'s (seeded): the target 0.5–0.7 m in front of the
/// base in a random orientation, the camera 50–150 mm from the flange in a random
/// orientation, and `n` camera poses on a spherical cap above the target (0.4–0.8 m away,
/// tilted up to 60° from its normal, rolled ±90° about the optical axis), each looking at a
/// point within 50 mm of the target's origin. Returns `(robot, camera, X, Y)` as [`scene`].
pub fn random_scene(n: usize, seed: u64) -> (Vec<Iso3>, Vec<Iso3>, Iso3, Iso3) {
    random_scene_rolled(n, seed, std::f64::consts::FRAC_PI_2)
}

/// [`random_scene`] with the camera rolled about its optical axis by up to `±max_roll` (rad)
/// instead of ±90° (`gen_axyb.py --max-roll-deg`; the same draws, so `π/2` gives
/// [`random_scene`]). With `π` the relative rotations of many pose pairs come near 180°, where
/// the quaternion sign of a motion is ambiguous within the noise.
pub fn random_scene_rolled(
    n: usize,
    seed: u64,
    max_roll: f64,
) -> (Vec<Iso3>, Vec<Iso3>, Iso3, Iso3) {
    let mut rng = stream(seed, "handeye scene");
    let random_rotation = |rng: &mut _| {
        UnitQuaternion::from_scaled_axis(unit_vector(rng) * uniform(rng, 0.0, std::f64::consts::PI))
    };
    let target_position = Vector3::new(
        uniform(&mut rng, 0.5, 0.7),
        uniform(&mut rng, -0.1, 0.1),
        uniform(&mut rng, 0.0, 0.2),
    );
    let y = Iso3::from_parts(
        Translation3::from(target_position),
        random_rotation(&mut rng),
    );
    let offset = unit_vector(&mut rng) * uniform(&mut rng, 0.05, 0.15);
    let x = Iso3::from_parts(Translation3::from(offset), random_rotation(&mut rng));
    let cos_max = 60f64.to_radians().cos();
    let mut robot = Vec::with_capacity(n);
    let mut camera = Vec::with_capacity(n);
    for _ in 0..n {
        let cz = uniform(&mut rng, cos_max, 1.0);
        let phi = uniform(&mut rng, -std::f64::consts::PI, std::f64::consts::PI);
        let s = (1.0 - cz * cz).max(0.0).sqrt();
        let centre = Vector3::new(s * phi.cos(), s * phi.sin(), cz) * uniform(&mut rng, 0.4, 0.8);
        let aim = Vector3::new(
            uniform(&mut rng, -0.05, 0.05),
            uniform(&mut rng, -0.05, 0.05),
            0.0,
        );
        let roll = uniform(&mut rng, -1.0, 1.0) * max_roll;
        // The camera's z axis points from its centre to the aim point.
        let z = (aim - centre).normalize();
        let helper = if z.x.abs() < 0.9 {
            Vector3::x()
        } else {
            Vector3::y()
        };
        let cx = helper.cross(&z).normalize();
        let look = Rotation3::from_basis_unchecked(&[cx, z.cross(&cx), z])
            * Rotation3::from_axis_angle(&Vector3::z_axis(), roll);
        let target_from_camera = Iso3::from_parts(
            Translation3::from(centre),
            UnitQuaternion::from_rotation_matrix(&look),
        );
        let b = target_from_camera.inverse();
        robot.push(y * target_from_camera * x.inverse());
        camera.push(b);
    }
    (robot, camera, x, y)
}

/// Measured copies of both streams with the peers' noise (`R ← R·Exp(w)`, `t ← t + n`,
/// independent per pose, `armcal_sim::noisy_pose`), seeded.
pub fn noisy(
    robot: &[Iso3],
    camera: &[Iso3],
    seed: u64,
    robot_sigma: Sigma,
    camera_sigma: Sigma,
) -> (Vec<Iso3>, Vec<Iso3>) {
    let mut rng = stream(seed, "handeye noise");
    robot
        .iter()
        .zip(camera)
        .map(|(a, b)| {
            (
                noisy_pose(&mut rng, a, robot_sigma.rot, robot_sigma.pos),
                noisy_pose(&mut rng, b, camera_sigma.rot, camera_sigma.pos),
            )
        })
        .unzip()
}

/// Pose pairs mixed up in logging: the camera poses of `fraction` of the stops (rounded down
/// to an even count) exchanged in pairs, each chosen stop getting another chosen stop's
/// camera pose (seeded). Returns the camera poses and the swapped stops, ascending.
///
/// ```
/// let (_, camera, _, _) = armcal_handeye::testing::random_scene(40, 1);
/// let (swapped, stops) = armcal_handeye::testing::swap_pairs(&camera, 0.1, 7);
/// assert_eq!(stops.len(), 4);
/// for &i in &stops {
///     assert_ne!(swapped[i], camera[i]);
///     assert!(stops.iter().any(|&j| swapped[i] == camera[j]));
/// }
/// ```
pub fn swap_pairs(camera: &[Iso3], fraction: f64, seed: u64) -> (Vec<Iso3>, Vec<usize>) {
    let n = camera.len();
    let count = ((fraction.clamp(0.0, 1.0) * n as f64).floor() as usize) / 2 * 2;
    let mut rng = stream(seed, "handeye swaps");
    let mut order: Vec<usize> = (0..n).collect();
    // The first `count` of a partial Fisher–Yates shuffle, swapped in consecutive pairs.
    for i in 0..count {
        let j = i + ((uniform(&mut rng, 0.0, 1.0) * (n - i) as f64) as usize).min(n - i - 1);
        order.swap(i, j);
    }
    let mut out = camera.to_vec();
    for pair in order[..count].chunks_exact(2) {
        out.swap(pair[0], pair[1]);
    }
    let mut stops = order[..count].to_vec();
    stops.sort_unstable();
    (out, stops)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn random_scenes_close_the_loop() {
        let (robot, camera, x, y) = random_scene(20, 7);
        for (a, b) in robot.iter().zip(&camera) {
            let loop_error = (a * x * b).inverse() * y;
            assert!(loop_error.translation.vector.norm() < 1e-12);
            assert!(loop_error.rotation.angle() < 1e-12);
            // The target is 0.4–0.8 m in front of the camera.
            let d = b.translation.vector;
            assert!((0.39..0.81).contains(&d.norm()) && d.z > 0.0, "{d:?}");
        }
        assert_ne!(random_scene(5, 1).2, random_scene(5, 2).2);
    }
}
