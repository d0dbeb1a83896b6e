//! The rigid-motion group SE(3) on [`Iso3`], with tangent order `[θ; ρ]`.
//!
//! `Exp([θ; ρ]) = (Exp_SO3(θ), J_l(θ)·ρ)`; perturbations act on the right: `T ⊞ δ = T·Exp(δ)`.

use nalgebra::{Matrix3, Matrix6, Translation3, UnitQuaternion, Vector3, Vector6};

use crate::{Iso3, skew, so3};

/// Splits a tangent vector into its rotation and translation parts.
pub fn split(xi: &Vector6<f64>) -> (Vector3<f64>, Vector3<f64>) {
    (xi.fixed_rows::<3>(0).into(), xi.fixed_rows::<3>(3).into())
}

/// Joins rotation and translation parts into a tangent vector `[θ; ρ]`.
pub fn join(theta: &Vector3<f64>, rho: &Vector3<f64>) -> Vector6<f64> {
    Vector6::new(theta.x, theta.y, theta.z, rho.x, rho.y, rho.z)
}

/// `Exp(ξ)` for `ξ = [θ; ρ]`.
pub fn exp(xi: &Vector6<f64>) -> Iso3 {
    let (theta, rho) = split(xi);
    let t = so3::left_jacobian(&theta) * rho;
    Iso3::from_parts(
        Translation3::from(t),
        UnitQuaternion::from_scaled_axis(theta),
    )
}

/// `Log(T)`, the inverse of [`exp`] for rotation angles below π.
pub fn log(t: &Iso3) -> Vector6<f64> {
    let theta = t.rotation.scaled_axis();
    let v_inv = left_jacobian_inverse(&theta);
    join(&theta, &(v_inv * t.translation.vector))
}

fn left_jacobian_inverse(theta: &Vector3<f64>) -> Matrix3<f64> {
    so3::right_jacobian_inverse(&(-theta))
}

/// `T ⊞ δ = T·Exp(δ)`.
pub fn plus(t: &Iso3, delta: &Vector6<f64>) -> Iso3 {
    t * exp(delta)
}

/// `b ⊟ a = Log(a⁻¹·b)`, so that `plus(a, minus(b, a)) == b`.
pub fn minus(b: &Iso3, a: &Iso3) -> Vector6<f64> {
    log(&(a.inverse() * b))
}

/// The adjoint `Ad(T)` in tangent order `[θ; ρ]`: `T·Exp(δ)·T⁻¹ = Exp(Ad(T)·δ)`.
pub fn adjoint(t: &Iso3) -> Matrix6<f64> {
    let r = t.rotation.to_rotation_matrix().into_inner();
    let p = skew(&t.translation.vector);
    let mut ad = Matrix6::zeros();
    ad.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
    ad.fixed_view_mut::<3, 3>(3, 3).copy_from(&r);
    ad.fixed_view_mut::<3, 3>(3, 0).copy_from(&(p * r));
    ad
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn tangent(max_rot: f64, max_t: f64) -> impl Strategy<Value = Vector6<f64>> {
        (
            -max_rot..max_rot,
            -max_rot..max_rot,
            -max_rot..max_rot,
            -max_t..max_t,
            -max_t..max_t,
            -max_t..max_t,
        )
            .prop_map(|(a, b, c, d, e, f)| Vector6::new(a, b, c, d, e, f))
    }

    fn close(a: &Iso3, b: &Iso3, tol: f64) -> bool {
        (a.to_homogeneous() - b.to_homogeneous()).norm() < tol
    }

    proptest! {
        #[test]
        fn log_inverts_exp(xi in tangent(1.7, 2.0)) {
            prop_assert!((log(&exp(&xi)) - xi).norm() < 1e-9);
        }

        #[test]
        fn manifold_invariants(x in tangent(3.0, 2.0), y in tangent(3.0, 2.0), d in tangent(1.0, 1.0)) {
            let (a, b) = (exp(&x), exp(&y));
            // Plus(x, 0) = x
            prop_assert!(close(&plus(&a, &Vector6::zeros()), &a, 1e-14));
            // Plus(a, Minus(b, a)) = b
            prop_assert!(close(&plus(&a, &minus(&b, &a)), &b, 1e-9));
            // Minus(Plus(a, d), a) = d
            prop_assert!((minus(&plus(&a, &d), &a) - d).norm() < 1e-9);
        }

        #[test]
        fn adjoint_moves_perturbation_across(x in tangent(3.0, 2.0), d in tangent(1.0, 1.0)) {
            let t = exp(&x);
            let lhs = t * exp(&d) * t.inverse();
            let rhs = exp(&(adjoint(&t) * d));
            prop_assert!(close(&lhs, &rhs, 1e-9));
        }

        #[test]
        fn inverse_composes_to_identity(x in tangent(3.0, 2.0)) {
            let t = exp(&x);
            prop_assert!(close(&(t * t.inverse()), &Iso3::identity(), 1e-12));
        }
    }

    #[test]
    fn tangent_order_is_rotation_then_translation() {
        let t = exp(&Vector6::new(0.0, 0.0, 0.0, 1.0, 2.0, 3.0));
        assert!(t.rotation.angle() == 0.0);
        assert!((t.translation.vector - Vector3::new(1.0, 2.0, 3.0)).norm() < 1e-15);
        let r = exp(&Vector6::new(0.0, 0.0, 0.5, 0.0, 0.0, 0.0));
        assert!((r.rotation.angle() - 0.5).abs() < 1e-15);
        assert!(r.translation.vector.norm() == 0.0);
    }

    #[test]
    fn right_perturbation_acts_in_child_frame() {
        // T ⊞ [0; ρ] moves the child origin by R·ρ in the parent frame.
        let t = Iso3::from_parts(
            Translation3::new(1.0, 0.0, 0.0),
            UnitQuaternion::from_scaled_axis(Vector3::new(0.0, 0.0, std::f64::consts::FRAC_PI_2)),
        );
        let moved = plus(&t, &Vector6::new(0.0, 0.0, 0.0, 1.0, 0.0, 0.0));
        assert!((moved.translation.vector - Vector3::new(1.0, 1.0, 0.0)).norm() < 1e-12);
    }
}
