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

/// Barfoot's `Q(θ, ρ)`, the lower-left block of the SE(3) left Jacobian in `[θ; ρ]` order.
fn q_block(theta: &Vector3<f64>, rho: &Vector3<f64>) -> Matrix3<f64> {
    let t2 = theta.norm_squared();
    let (p, r) = (skew(theta), skew(rho));
    let (pr, rp, prp) = (p * r, r * p, p * r * p);
    // Series coefficients below 1e-3 rad keep full precision where the closed forms cancel.
    let (a, b, c) = if t2 < 1e-6 {
        (
            1.0 / 6.0 - t2 / 120.0,
            1.0 / 24.0 - t2 / 720.0,
            1.0 / 120.0 - t2 / 2520.0,
        )
    } else {
        let t = t2.sqrt();
        let (s, co) = t.sin_cos();
        (
            (t - s) / (t2 * t),
            (t2 + 2.0 * co - 2.0) / (2.0 * t2 * t2),
            (2.0 * t - 3.0 * s + t * co) / (2.0 * t2 * t2 * t),
        )
    };
    // b and c enter with Barfoot's signs: −(1 − θ²/2 − cos θ)/θ⁴ = (θ² + 2cos θ − 2)/(2θ⁴).
    r * 0.5 + (pr + rp + prp) * a + (p * pr + rp * p - prp * 3.0) * b + (prp * p + p * prp) * c
}

/// The right Jacobian of SE(3) in `[θ; ρ]` order: `Exp(ξ + δ) ≈ Exp(ξ)·Exp(J_r(ξ)·δ)`.
pub fn right_jacobian(xi: &Vector6<f64>) -> Matrix6<f64> {
    let (theta, rho) = split(xi);
    // J_r(ξ) = J_l(−ξ).
    let j = so3::left_jacobian(&-theta);
    let mut out = Matrix6::zeros();
    out.fixed_view_mut::<3, 3>(0, 0).copy_from(&j);
    out.fixed_view_mut::<3, 3>(3, 3).copy_from(&j);
    out.fixed_view_mut::<3, 3>(3, 0)
        .copy_from(&q_block(&-theta, &-rho));
    out
}

/// The inverse of [`right_jacobian`]: `Log(Exp(ξ)·Exp(δ)) ≈ ξ + J_r⁻¹(ξ)·δ`, the derivative
/// of a log residual with respect to a right perturbation.
pub fn right_jacobian_inverse(xi: &Vector6<f64>) -> Matrix6<f64> {
    let (theta, rho) = split(xi);
    let j_inv = so3::right_jacobian_inverse(&theta);
    let q = q_block(&-theta, &-rho);
    let mut out = Matrix6::zeros();
    out.fixed_view_mut::<3, 3>(0, 0).copy_from(&j_inv);
    out.fixed_view_mut::<3, 3>(3, 3).copy_from(&j_inv);
    out.fixed_view_mut::<3, 3>(3, 0)
        .copy_from(&(-j_inv * q * j_inv));
    out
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

    #[test]
    fn right_jacobian_matches_finite_differences() {
        for xi in [
            Vector6::new(0.3, -0.7, 1.1, 0.2, -0.5, 0.9),
            Vector6::new(1e-5, 2e-5, -1e-5, 0.4, 0.1, -0.3),
            Vector6::new(0.0, 0.0, 0.0, 1.0, 2.0, 3.0),
            Vector6::new(2.5, 0.3, -0.2, -1.0, 0.5, 0.2),
        ] {
            let jr = right_jacobian(&xi);
            let jr_inv = right_jacobian_inverse(&xi);
            let t = exp(&xi);
            let h = 1e-6;
            for k in 0..6 {
                let mut d = Vector6::zeros();
                d[k] = h;
                let col = (log(&(t.inverse() * exp(&(xi + d))))
                    - log(&(t.inverse() * exp(&(xi - d)))))
                    / (2.0 * h);
                assert!(
                    (col - jr.column(k)).norm() < 1e-7,
                    "J_r column {k} at {xi:?}"
                );
                let col_inv = (log(&(t * exp(&d))) - log(&(t * exp(&-d)))) / (2.0 * h);
                assert!(
                    (col_inv - jr_inv.column(k)).norm() < 1e-7,
                    "J_r⁻¹ column {k} at {xi:?}"
                );
            }
            let e = (jr * jr_inv - Matrix6::identity()).norm();
            assert!(e < 1e-10, "{e}");
        }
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
