//! URDF's roll-pitch-yaw, stable at gimbal lock.

use armcal_geometry::UnitQuaternion;

/// `[roll, pitch, yaw]` with `R = Rz(yaw)·Ry(pitch)·Rx(roll)` (fixed axes X, Y, Z: URDF's
/// `rpy`, `docs/conventions.md`); pitch in `[−π/2, π/2]`, roll and yaw in `[−π, π]`.
///
/// Unlike `asin(−R₂₀)` for the pitch, which loses half the digits near `±π/2`, the angles come
/// from `R' = Rz(−yaw)·R = Ry(pitch)·Rx(roll)`, whose second row is `[0, cos roll, −sin roll]`
/// whatever the pitch: at or near gimbal lock, where yaw and roll are not separately defined,
/// the three still rebuild `R` to rounding.
///
/// ```
/// use armcal_geometry::UnitQuaternion;
/// let q = UnitQuaternion::from_euler_angles(0.3, std::f64::consts::FRAC_PI_2, -1.0);
/// let [r, p, y] = armcal_export::rpy(&q);
/// let back = UnitQuaternion::from_euler_angles(r, p, y);
/// assert!((back.to_rotation_matrix().matrix() - q.to_rotation_matrix().matrix()).norm() < 1e-14);
/// ```
pub fn rpy(rotation: &UnitQuaternion<f64>) -> [f64; 3] {
    let m = rotation.to_rotation_matrix().into_inner();
    let yaw = m[(1, 0)].atan2(m[(0, 0)]);
    let (s, c) = yaw.sin_cos();
    // The entries of R' = Rz(−yaw)·R that the angles need; row 2 is R's.
    let r00 = c * m[(0, 0)] + s * m[(1, 0)];
    let r11 = c * m[(1, 1)] - s * m[(0, 1)];
    let r12 = c * m[(1, 2)] - s * m[(0, 2)];
    let pitch = (-m[(2, 0)]).atan2(r00);
    let roll = (-r12).atan2(r11);
    [roll, pitch, yaw]
}

#[cfg(test)]
mod tests {
    use super::*;
    use armcal_geometry::{Matrix3, Unit, Vector3};
    use proptest::prelude::*;
    use std::f64::consts::{FRAC_PI_2, PI};

    fn matrix(q: &UnitQuaternion<f64>) -> Matrix3<f64> {
        q.to_rotation_matrix().into_inner()
    }

    fn rebuilt(q: &UnitQuaternion<f64>) -> Matrix3<f64> {
        let [r, p, y] = rpy(q);
        matrix(&UnitQuaternion::from_euler_angles(r, p, y))
    }

    fn in_range([r, p, y]: [f64; 3]) -> bool {
        (-PI..=PI).contains(&r) && (-FRAC_PI_2..=FRAC_PI_2).contains(&p) && (-PI..=PI).contains(&y)
    }

    proptest! {
        /// Any rotation: an axis and an angle up to π.
        #[test]
        fn any_rotation_rebuilds(x in -1.0..1.0f64, y in -1.0..1.0f64, z in -1.0..1.0f64, angle in 0.0..=PI) {
            let axis = Vector3::new(x, y, z);
            prop_assume!(axis.norm() > 1e-3);
            let q = UnitQuaternion::from_axis_angle(&Unit::new_normalize(axis), angle);
            prop_assert!((rebuilt(&q) - matrix(&q)).norm() < 1e-14);
            prop_assert!(in_range(rpy(&q)));
        }

        /// Angles inside the principal ranges come back as they were.
        #[test]
        fn principal_angles_come_back(r in -3.1..3.1f64, p in -1.5..1.5f64, y in -3.1..3.1f64) {
            let back = rpy(&UnitQuaternion::from_euler_angles(r, p, y));
            prop_assert!((back[0] - r).abs() < 1e-12, "{back:?}");
            prop_assert!((back[1] - p).abs() < 1e-12, "{back:?}");
            prop_assert!((back[2] - y).abs() < 1e-12, "{back:?}");
        }

        /// At and within 1e-4 of pitch ±π/2, exactly or nearly degenerate: the matrix still
        /// rebuilds to rounding (nalgebra's `euler_angles`, through `asin`, does not near it).
        #[test]
        fn gimbal_lock_rebuilds(
            r in -PI..PI,
            y in -PI..PI,
            sign in prop::bool::ANY,
            exponent in -16.0..-4.0f64,
            exact in prop::bool::ANY,
        ) {
            let delta = if exact { 0.0 } else { 10f64.powf(exponent) };
            let p = if sign { FRAC_PI_2 - delta } else { -FRAC_PI_2 + delta };
            let q = UnitQuaternion::from_euler_angles(r, p, y);
            prop_assert!((rebuilt(&q) - matrix(&q)).norm() < 1e-14, "{:?}", rpy(&q));
            prop_assert!(in_range(rpy(&q)));
        }
    }

    #[test]
    fn axes_are_fixed_x_y_z() {
        // yaw π/2 maps x to y; pitch π/2 maps z to x; roll π/2 maps y to z.
        let yaw = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), FRAC_PI_2);
        assert!((rpy(&yaw)[2] - FRAC_PI_2).abs() < 1e-15);
        let pitch = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 1.0);
        assert!((rpy(&pitch)[1] - 1.0).abs() < 1e-15);
        let roll = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), -2.0);
        assert!((rpy(&roll)[0] + 2.0).abs() < 1e-15);
        // R = Rz·Ry·Rx, not the reverse.
        let q = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.4)
            * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 0.3)
            * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.2);
        let [r, p, y] = rpy(&q);
        assert!((r - 0.2).abs() < 1e-15 && (p - 0.3).abs() < 1e-15 && (y - 0.4).abs() < 1e-15);
    }
}
