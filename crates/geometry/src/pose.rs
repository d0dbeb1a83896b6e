//! Building poses from the numbers users write: xyz + roll-pitch-yaw, xyz + quaternion, 4×4.

use nalgebra::{Matrix3, Matrix4, Quaternion, Rotation3, Translation3, UnitQuaternion, Vector3};

use crate::{GeometryError, Iso3};

/// Tolerance on `‖RᵀR − I‖` for a user-supplied rotation matrix.
pub const ROTATION_TOLERANCE: f64 = 1e-6;

/// `T = Trans(xyz)·Rz(yaw)·Ry(pitch)·Rx(roll)` (extrinsic X-Y-Z, the ROS/URDF `rpy`).
pub fn from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Result<Iso3, GeometryError> {
    check_finite(xyz.iter().chain(rpy.iter()))?;
    Ok(Iso3::from_parts(
        Translation3::new(xyz[0], xyz[1], xyz[2]),
        UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
    ))
}

/// `T = Trans(xyz)·q` with a Hamilton quaternion given as `[w, x, y, z]`; normalised if its
/// norm is within 1e-3 of 1.
pub fn from_xyz_quat_wxyz(xyz: [f64; 3], wxyz: [f64; 4]) -> Result<Iso3, GeometryError> {
    check_finite(xyz.iter().chain(wxyz.iter()))?;
    let q = Quaternion::new(wxyz[0], wxyz[1], wxyz[2], wxyz[3]);
    let n = q.norm();
    if (n - 1.0).abs() > 1e-3 {
        return Err(GeometryError::BadQuaternion(n));
    }
    Ok(Iso3::from_parts(
        Translation3::new(xyz[0], xyz[1], xyz[2]),
        UnitQuaternion::from_quaternion(q),
    ))
}

/// A rotation from a 3×3 matrix, checked to be orthonormal with determinant +1.
pub fn rotation_from_matrix(m: &Matrix3<f64>) -> Result<Rotation3<f64>, GeometryError> {
    check_finite(m.iter())?;
    let orthogonality_error = (m.transpose() * m - Matrix3::identity()).norm();
    let determinant = m.determinant();
    if orthogonality_error > ROTATION_TOLERANCE || determinant < 0.0 {
        return Err(GeometryError::NotARotation {
            orthogonality_error,
            determinant,
            tolerance: ROTATION_TOLERANCE,
        });
    }
    // Re-orthonormalise the tiny residual so that downstream algebra stays exact.
    Ok(crate::so3::project_to_rotation(m).unwrap_or_else(|| Rotation3::from_matrix_unchecked(*m)))
}

/// A pose from a homogeneous 4×4 matrix (row-major rows), checked.
pub fn from_matrix(m: &Matrix4<f64>) -> Result<Iso3, GeometryError> {
    check_finite(m.iter())?;
    let last = [m[(3, 0)], m[(3, 1)], m[(3, 2)], m[(3, 3)]];
    if last[0].abs() > 1e-9
        || last[1].abs() > 1e-9
        || last[2].abs() > 1e-9
        || (last[3] - 1.0).abs() > 1e-9
    {
        return Err(GeometryError::BadLastRow(last));
    }
    let r = rotation_from_matrix(&m.fixed_view::<3, 3>(0, 0).into_owned())?;
    let t = Vector3::new(m[(0, 3)], m[(1, 3)], m[(2, 3)]);
    Ok(Iso3::from_parts(
        Translation3::from(t),
        UnitQuaternion::from_rotation_matrix(&r),
    ))
}

/// A pose from 16 numbers in row-major order.
pub fn from_row_major(rows: &[f64; 16]) -> Result<Iso3, GeometryError> {
    from_matrix(&Matrix4::from_row_slice(rows))
}

/// The 4×4 homogeneous matrix of a pose as row-major rows.
pub fn to_rows(t: &Iso3) -> [[f64; 4]; 4] {
    let m = t.to_homogeneous();
    std::array::from_fn(|i| std::array::from_fn(|j| m[(i, j)]))
}

/// Roll, pitch, yaw of a pose's rotation (inverse of [`from_xyz_rpy`]).
pub fn rpy(t: &Iso3) -> [f64; 3] {
    let (r, p, y) = t.rotation.euler_angles();
    [r, p, y]
}

fn check_finite<'a>(values: impl IntoIterator<Item = &'a f64>) -> Result<(), GeometryError> {
    match values.into_iter().find(|x| !x.is_finite()) {
        Some(bad) => Err(GeometryError::NonFinite(*bad)),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn rpy_round_trips(r in -3.0..3.0f64, p in -1.5..1.5f64, y in -3.0..3.0f64) {
            let t = from_xyz_rpy([1.0, 2.0, 3.0], [r, p, y]).unwrap();
            let back = from_xyz_rpy([1.0, 2.0, 3.0], rpy(&t)).unwrap();
            prop_assert!((t.to_homogeneous() - back.to_homogeneous()).norm() < 1e-9);
        }

        #[test]
        fn matrix_round_trips(r in -3.0..3.0f64, p in -1.5..1.5f64, y in -3.0..3.0f64) {
            let t = from_xyz_rpy([0.1, -2.0, 3.0], [r, p, y]).unwrap();
            let rows: Vec<f64> = to_rows(&t).iter().flatten().copied().collect();
            let back = from_row_major(&rows.try_into().unwrap()).unwrap();
            prop_assert!((t.to_homogeneous() - back.to_homogeneous()).norm() < 1e-12);
        }
    }

    #[test]
    fn rpy_is_extrinsic_xyz() {
        let t = from_xyz_rpy([0.0; 3], [0.0, 0.0, std::f64::consts::FRAC_PI_2]).unwrap();
        assert!((t.rotation * Vector3::x() - Vector3::y()).norm() < 1e-15);
    }

    #[test]
    fn non_orthonormal_is_rejected() {
        let mut m = Matrix4::identity();
        m[(0, 1)] = 0.1;
        assert!(matches!(
            from_matrix(&m),
            Err(GeometryError::NotARotation { .. })
        ));
        let mut m = Matrix4::identity();
        m[(0, 0)] = -1.0;
        assert!(matches!(
            from_matrix(&m),
            Err(GeometryError::NotARotation { .. })
        ));
        let mut m = Matrix4::identity();
        m[(3, 0)] = 1.0;
        assert!(matches!(from_matrix(&m), Err(GeometryError::BadLastRow(_))));
    }

    #[test]
    fn quaternion_is_wxyz() {
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let t = from_xyz_quat_wxyz([0.0; 3], [h, 0.0, 0.0, h]).unwrap();
        assert!((t.rotation * Vector3::x() - Vector3::y()).norm() < 1e-12);
        assert!(from_xyz_quat_wxyz([0.0; 3], [0.5, 0.0, 0.0, 0.0]).is_err());
    }
}
