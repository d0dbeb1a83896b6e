//! The rotation group SO(3): exponential and logarithm maps, Rodrigues' formula and Jacobians.

use nalgebra::{Matrix3, Rotation3, Unit, UnitQuaternion, Vector3};

use crate::skew;

/// `Exp(ω)`: the rotation by angle ‖ω‖ about ω/‖ω‖.
pub fn exp(omega: &Vector3<f64>) -> Rotation3<f64> {
    Rotation3::new(*omega)
}

/// `Log(R)`: the rotation vector ω with ‖ω‖ ∈ [0, π] such that `Exp(ω) = R`.
pub fn log(r: &Rotation3<f64>) -> Vector3<f64> {
    // Through the quaternion: nalgebra's Rotation3::scaled_axis loses precision near π.
    UnitQuaternion::from_rotation_matrix(r).scaled_axis()
}

/// Rodrigues' formula, eq. (19): `δR = I + sin θ·S(v) + (1 − cos θ)·S(v)²` for a unit axis `v`.
///
/// Takes `sin θ` and `cos θ` separately because the paper's update (eq. 32) knows
/// `sin θ = ‖w‖` rather than θ.
///
/// ```
/// use armcal_geometry::{so3, Unit, Vector3};
/// let axis = Unit::new_normalize(Vector3::new(1.0, 2.0, -1.0));
/// let theta: f64 = 0.3;
/// let r = so3::rodrigues(&axis, theta.sin(), theta.cos());
/// assert!((r - so3::exp(&(axis.into_inner() * theta)).into_inner()).norm() < 1e-14);
/// ```
pub fn rodrigues(axis: &Unit<Vector3<f64>>, sin_theta: f64, cos_theta: f64) -> Matrix3<f64> {
    let s = skew(axis);
    Matrix3::identity() + s * sin_theta + s * s * (1.0 - cos_theta)
}

/// The right Jacobian `J_r(ω)`: `Exp(ω + δ) ≈ Exp(ω)·Exp(J_r(ω)·δ)`.
pub fn right_jacobian(omega: &Vector3<f64>) -> Matrix3<f64> {
    left_jacobian(&(-omega))
}

/// The left Jacobian `J_l(ω)`: `Exp(ω + δ) ≈ Exp(J_l(ω)·δ)·Exp(ω)`.
pub fn left_jacobian(omega: &Vector3<f64>) -> Matrix3<f64> {
    let theta2 = omega.norm_squared();
    let s = skew(omega);
    let (a, b) = if theta2 < 1e-10 {
        (0.5 - theta2 / 24.0, 1.0 / 6.0 - theta2 / 120.0)
    } else {
        let theta = theta2.sqrt();
        (
            (1.0 - theta.cos()) / theta2,
            (theta - theta.sin()) / (theta2 * theta),
        )
    };
    Matrix3::identity() + s * a + s * s * b
}

/// The inverse of the right Jacobian: `Log(Exp(ω)·Exp(δ)) ≈ ω + J_r⁻¹(ω)·δ`.
pub fn right_jacobian_inverse(omega: &Vector3<f64>) -> Matrix3<f64> {
    let theta2 = omega.norm_squared();
    let s = skew(omega);
    let c = if theta2 < 1e-10 {
        1.0 / 12.0 + theta2 / 720.0
    } else {
        let theta = theta2.sqrt();
        1.0 / theta2 - (1.0 + theta.cos()) / (2.0 * theta * theta.sin())
    };
    Matrix3::identity() + s * 0.5 + s * s * c
}

/// Geodesic angle between two rotations, `‖Log(aᵀ·b)‖`, in radians.
pub fn angle_between(a: &Rotation3<f64>, b: &Rotation3<f64>) -> f64 {
    log(&(a.inverse() * b)).norm()
}

/// The closest rotation (Frobenius norm) to an arbitrary 3×3 matrix, by SVD.
///
/// Returns `None` if the matrix has rank below 2 or an entry that is not finite.
///
/// ```
/// use armcal_geometry::{Matrix3, so3};
/// assert!(so3::project_to_rotation(&(Matrix3::identity() * 2.0)).is_some());
/// assert!(so3::project_to_rotation(&Matrix3::from_element(f64::NAN)).is_none());
/// ```
pub fn project_to_rotation(m: &Matrix3<f64>) -> Option<Rotation3<f64>> {
    // nalgebra's SVD iterates without bound on NaN or infinite entries.
    if !m.iter().all(|x| x.is_finite()) {
        return None;
    }
    let svd = m.svd(true, true);
    let (u, v_t) = (svd.u?, svd.v_t?);
    if svd.singular_values[1] <= 1e-12 * svd.singular_values[0].max(1e-300) {
        return None;
    }
    let mut d = Matrix3::identity();
    if (u * v_t).determinant() < 0.0 {
        d[(2, 2)] = -1.0;
    }
    Some(Rotation3::from_matrix_unchecked(u * d * v_t))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn vec3(max: f64) -> impl Strategy<Value = Vector3<f64>> {
        (-max..max, -max..max, -max..max).prop_map(|(x, y, z)| Vector3::new(x, y, z))
    }

    proptest! {
        #[test]
        fn log_inverts_exp(w in vec3(1.8)) {
            prop_assume!(w.norm() < 3.1);
            prop_assert!((log(&exp(&w)) - w).norm() < 1e-10);
        }

        #[test]
        fn exp_inverts_log(w in vec3(3.0)) {
            let r = exp(&w);
            prop_assert!((exp(&log(&r)).into_inner() - r.into_inner()).norm() < 1e-10);
        }

        #[test]
        fn rodrigues_matches_exp(w in vec3(3.0)) {
            prop_assume!(w.norm() > 1e-6);
            let axis = Unit::new_normalize(w);
            let t = w.norm();
            prop_assert!((rodrigues(&axis, t.sin(), t.cos()) - exp(&w).into_inner()).norm() < 1e-12);
        }

        #[test]
        fn right_jacobian_is_first_order(w in vec3(2.5), d in vec3(1.0)) {
            let d = d * 1e-6;
            let lhs = exp(&(w + d));
            let rhs = exp(&w) * exp(&(right_jacobian(&w) * d));
            prop_assert!(angle_between(&lhs, &rhs) < 1e-10);
        }

        #[test]
        fn right_jacobian_inverse_inverts(w in vec3(2.5)) {
            let p = right_jacobian(&w) * right_jacobian_inverse(&w);
            prop_assert!((p - Matrix3::identity()).norm() < 1e-9);
        }

        #[test]
        fn projection_recovers_rotation(w in vec3(3.0), noise in vec3(1e-3)) {
            let r = exp(&w);
            let m = r.into_inner() + Matrix3::from_diagonal(&noise);
            let p = project_to_rotation(&m).unwrap();
            prop_assert!(angle_between(&p, &r) < 1e-2);
            prop_assert!((p.matrix().transpose() * p.matrix() - Matrix3::identity()).norm() < 1e-12);
        }
    }

    proptest! {
        // Repeated singular values (a scaled rotation) and a zero one (rank 2) are where an
        // SVD's vectors are not unique; the product U·Vᵀ must still be the rotation.
        #[test]
        fn projection_of_scaled_and_rank_two_matrices(w in vec3(3.0), scale in 0.01f64..100.0) {
            let r = exp(&w);
            let p = project_to_rotation(&(r.into_inner() * scale)).unwrap();
            prop_assert!(angle_between(&p, &r) < 1e-12);
            let rank_two = r.into_inner() * Matrix3::from_diagonal(&Vector3::new(scale, 1.0, 0.0));
            let p = project_to_rotation(&rank_two).unwrap();
            prop_assert!(angle_between(&p, &r) < 1e-9);
        }
    }

    #[test]
    fn log_near_pi_is_accurate() {
        let w = Vector3::new(0.0, 0.0, std::f64::consts::PI - 1e-9);
        assert!((log(&exp(&w)) - w).norm() < 1e-8);
    }
}
