//! A noise-free eye-in-hand scene for tests and benchmarks.

use armcal_geometry::{Iso3, Vector6, se3};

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
