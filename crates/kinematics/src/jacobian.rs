//! Jacobians of the flange pose with respect to the joints and to the kinematic parameters.
//!
//! Every link is its model's fixed origin times a product of elementary factors, each the
//! exponential of a fixed unit generator times one scalar ([`crate::Factor`]). Write the flange
//! pose as `T = F·Exp(g·v)·P`, with `F·Exp(g·v)` the base-from-frame just after the factor and
//! `P` the rest of the chain. Then
//!
//! `T(v + dv) = F·Exp(g·v)·Exp(g·dv)·P = T·Exp(Ad(P⁻¹)·g·dv)`,
//!
//! so the body-frame (flange-frame) column for `v` is `Ad(T⁻¹·F·Exp(g·v))·g`: the generator
//! transported to the flange. A joint is just the factor whose value it shifts (`θ` for a
//! revolute DH joint, `d` for a prismatic one, `offset` for a URDF joint), so one routine
//! serves both Jacobians, for every link model.

use armcal_geometry::{Iso3, Vector6};
use nalgebra::Matrix6xX;

use crate::{Chain, Factor, Link, Motion};

/// `Ad(flange_from_frame)·g`, built directly rather than through the 6×6 adjoint:
/// `[R·ω; p × R·ω]` for a rotation generator `ω`, `[0; R·v]` for a translation generator `v`.
fn transported_generator(flange_from_frame: &Iso3, factor: &Factor) -> Vector6<f64> {
    let axis = flange_from_frame.rotation * factor.axis();
    let mut column = Vector6::zeros();
    match factor.motion {
        Motion::Rotation => {
            column.fixed_rows_mut::<3>(0).copy_from(&axis);
            column
                .fixed_rows_mut::<3>(3)
                .copy_from(&flange_from_frame.translation.vector.cross(&axis));
        }
        Motion::Translation => column.fixed_rows_mut::<3>(3).copy_from(&axis),
    }
    column
}

impl Link {
    /// The value of each factor at joint value `q`, in product order.
    fn factor_values(&self, q: f64) -> Vec<(Factor, f64)> {
        self.with_joint_values(q, |values| {
            self.model
                .factors()
                .iter()
                .map(|f| (*f, values.get(f.parameter).copied().unwrap_or(f64::NAN)))
                .collect()
        })
    }
}

impl Chain {
    fn assert_joint_count(&self, q: &[f64]) {
        assert_eq!(
            q.len(),
            self.dof(),
            "joint vector has {} values, the chain has {} joints",
            q.len(),
            self.dof()
        );
    }

    /// Per link, the flange-frame column of every factor with the parameter it scales.
    fn factor_columns(&self, q: &[f64]) -> Vec<Vec<(usize, Vector6<f64>)>> {
        self.assert_joint_count(q);
        let flange_from_base = self.forward_unchecked(q).inverse();
        let mut base_from_parent = Iso3::identity();
        self.links_with_joints(q)
            .map(|(link, qi)| {
                let mut base_from_frame = base_from_parent * link.model.origin();
                let columns = link
                    .factor_values(qi)
                    .into_iter()
                    .map(|(factor, value)| {
                        base_from_frame *= factor.transform(value);
                        (
                            factor.parameter,
                            transported_generator(&(flange_from_base * base_from_frame), &factor),
                        )
                    })
                    .collect();
                base_from_parent *= link.transform(qi);
                columns
            })
            .collect()
    }

    /// The joint Jacobian (6 × [`Chain::dof`]) of `base_from_flange` in the flange frame.
    ///
    /// Column `j` is the body-frame twist `[θ; ρ]` of joint `j`, so that
    /// `forward(q + dq) ≈ forward(q)·Exp(J·dq)`. Revolute columns are in rad/rad and m/rad,
    /// prismatic ones in rad/m and m/m. Computed analytically from the link frames.
    ///
    /// # Panics
    /// If `q.len() != self.dof()` (check with [`Chain::check_joints`] first).
    ///
    /// ```
    /// use armcal_geometry::se3;
    /// use armcal_kinematics::{Chain, Link};
    /// use nalgebra::DVector;
    ///
    /// let chain = Chain::new(vec![Link::dh(0.3, 0.5, 0.1, 0.0), Link::dh(-0.2, 0.4, 0.0, 0.1)]);
    /// let q = [0.4, -0.7];
    /// let dq = [1e-7, -2e-7];
    /// let j = chain.joint_jacobian(&q);
    /// let predicted = chain.forward(&q)? * se3::exp(&(j * DVector::from_column_slice(&dq)));
    /// let moved = chain.forward(&[q[0] + dq[0], q[1] + dq[1]])?;
    /// assert!(se3::minus(&moved, &predicted).norm() < 1e-12);
    /// # Ok::<(), armcal_kinematics::KinematicsError>(())
    /// ```
    pub fn joint_jacobian(&self, q: &[f64]) -> Matrix6xX<f64> {
        self.assert_joint_count(q);
        // Only the joints' own factors: the inner loop of IK, so the frames between joints
        // come from the links' closed forms, and only the factors up to a joint's are
        // multiplied out (none for DH and Hayati, whose joint factor comes first).
        let flange_from_base = self.forward_unchecked(q).inverse();
        let mut jacobian = Matrix6xX::zeros(self.dof());
        let mut base_from_parent = Iso3::identity();
        let mut j = 0;
        for (link, qi) in self.links_with_joints(q) {
            if link.is_joint() {
                if let Some(p) = link.joint_parameter() {
                    let factors = link.model.factors();
                    if let Some(at) = factors.iter().position(|f| f.parameter == p) {
                        let joint_frame = link.with_joint_values(qi, |values| {
                            factors[..at].iter().fold(
                                base_from_parent * link.model.origin(),
                                |t, f| {
                                    t * f.transform(
                                        values.get(f.parameter).copied().unwrap_or(f64::NAN),
                                    )
                                },
                            )
                        });
                        jacobian.set_column(
                            j,
                            &transported_generator(&(flange_from_base * joint_frame), &factors[at]),
                        );
                    }
                }
                j += 1;
            }
            base_from_parent *= link.transform(qi);
        }
        jacobian
    }

    /// The parameter Jacobian (6 × `parameters().len()`) of `base_from_flange` in the flange
    /// frame, columns ordered as [`Chain::parameters`], fixed links included.
    ///
    /// Column `k` is the body-frame twist `[θ; ρ]` per unit of parameter `k`, so that with `p`
    /// the [`Chain::parameter_values`], `forward_p(p + dp) ≈ forward_p(p)·Exp(J·dp)`.
    /// Computed analytically: each parameter scales one or more elementary factors (the
    /// columns add).
    ///
    /// # Panics
    /// If `q.len() != self.dof()`.
    ///
    /// ```
    /// use armcal_kinematics::testing::reinovo_table1;
    ///
    /// let robot = reinovo_table1();
    /// let j = robot.parameter_jacobian(&[0.1, -0.2, 0.3, 0.4, -0.5, 0.6]);
    /// assert_eq!(j.ncols(), robot.parameters().len());
    /// // A change of the last link's `d` moves the flange along its own z axis.
    /// let last_d = robot.parameter_names().iter().position(|n| n == "link7.d").unwrap();
    /// assert!((j.column(last_d) - nalgebra::Vector6::new(0.0, 0.0, 0.0, 0.0, 0.0, 1.0)).norm() < 1e-12);
    /// ```
    pub fn parameter_jacobian(&self, q: &[f64]) -> Matrix6xX<f64> {
        let columns = self.factor_columns(q);
        let mut jacobian = Matrix6xX::zeros(self.parameters().len());
        let mut first = 0;
        for (link, link_columns) in self.links.iter().zip(columns) {
            for (p, column) in link_columns {
                let mut target = jacobian.column_mut(first + p);
                target += column;
            }
            first += link.values.len();
        }
        jacobian
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::JointKind;
    use crate::testing::reinovo_table1;
    use armcal_geometry::Vector3;
    use armcal_geometry::se3;
    use proptest::prelude::*;

    /// Central differences of `x ↦ T(x)` in the body frame: `Log(T(x)⁻¹·T(x ± h·e_i)) / 2h`.
    fn numeric_jacobian(f: impl Fn(&[f64]) -> Iso3, x: &[f64]) -> Matrix6xX<f64> {
        const H: f64 = 1e-6;
        let t_inv = f(x).inverse();
        let mut jacobian = Matrix6xX::zeros(x.len());
        let mut xs = x.to_vec();
        for i in 0..x.len() {
            xs[i] = x[i] + H;
            let plus = se3::log(&(t_inv * f(&xs)));
            xs[i] = x[i] - H;
            let minus = se3::log(&(t_inv * f(&xs)));
            xs[i] = x[i];
            jacobian.set_column(i, &((plus - minus) / (2.0 * H)));
        }
        jacobian
    }

    /// Column-wise relative agreement; every non-zero column has norm ≥ 1 (a unit generator).
    fn assert_columns_close(analytic: &Matrix6xX<f64>, numeric: &Matrix6xX<f64>) {
        assert_eq!(analytic.shape(), numeric.shape());
        for (k, (a, n)) in analytic
            .column_iter()
            .zip(numeric.column_iter())
            .enumerate()
        {
            let tolerance = 1e-6 * n.norm().max(1.0);
            assert!(
                (a - n).norm() < tolerance,
                "column {k}: analytic {a:?} vs numeric {n:?}"
            );
        }
    }

    fn check_both(chain: &Chain, q: &[f64]) {
        let numeric = numeric_jacobian(|q| chain.forward_unchecked(q), q);
        assert_columns_close(&chain.joint_jacobian(q), &numeric);

        let p0 = chain.parameter_values();
        let numeric = numeric_jacobian(
            |p| {
                let mut c = chain.clone();
                c.set_parameter_values(p).expect("same parameter count");
                c.forward_unchecked(q)
            },
            &p0,
        );
        assert_columns_close(&chain.parameter_jacobian(q), &numeric);
    }

    /// A link of a model picked by `which` (DH, modified DH, Hayati, URDF), from raw draws.
    fn any_link(
        which: usize,
        joint: JointKind,
        [alpha, a, d, theta, beta]: [f64; 5],
        axis: Vector3<f64>,
    ) -> Link {
        let with_joint = |mut l: Link| {
            l.joint = joint;
            l
        };
        match which {
            0 => with_joint(Link::dh(alpha, a, d, theta)),
            1 => with_joint(Link::modified_dh(alpha, a, d, theta)),
            2 => with_joint(Link::hayati(alpha, a, theta, beta)),
            _ => {
                let origin = Iso3::from_parts(
                    nalgebra::Translation3::new(a, d, 0.5 * a),
                    nalgebra::UnitQuaternion::from_euler_angles(alpha, beta, theta),
                );
                let mut l = Link::urdf(crate::UrdfJoint::new("j", origin, axis, joint), joint);
                // Corrections away from zero, so that every factor is exercised.
                for (i, v) in l.values.iter_mut().enumerate() {
                    *v = 0.05 * (i as f64 + 1.0) * if i % 2 == 0 { 1.0 } else { -1.0 };
                }
                l
            }
        }
    }

    fn link() -> impl Strategy<Value = Link> {
        let joint = prop_oneof![
            Just(JointKind::Revolute),
            Just(JointKind::Prismatic),
            Just(JointKind::Fixed)
        ];
        let angle = -3.0..3.0f64;
        let length = -0.5..0.5f64;
        (
            0..4usize,
            joint,
            [angle.clone(), length.clone(), length, angle.clone(), angle],
            [-1.0..1.0f64, -1.0..1.0f64, 0.1..1.0f64],
        )
            .prop_map(|(which, joint, values, axis)| {
                any_link(which, joint, values, Vector3::from(axis))
            })
    }

    fn chain_and_joints() -> impl Strategy<Value = (Chain, Vec<f64>)> {
        prop::collection::vec(link(), 1..7).prop_flat_map(|links| {
            let chain = Chain::new(links);
            let dof = chain.dof();
            (Just(chain), prop::collection::vec(-3.0..3.0f64, dof))
        })
    }

    fn joints(n: usize) -> impl Strategy<Value = Vec<f64>> {
        prop::collection::vec(-3.0..3.0f64, n)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(128))]

        #[test]
        fn jacobians_match_central_differences((chain, q) in chain_and_joints()) {
            check_both(&chain, &q);
        }

        #[test]
        fn reference_robot_jacobians_match_central_differences(q in joints(6)) {
            check_both(&reinovo_table1(), &q);
        }

        #[test]
        fn factors_multiply_to_the_link_transform(l in link(), q in -3.0..3.0f64) {
            // Holds each model's closed form to its factor description.
            let product = l.factor_values(q).iter().fold(l.model.origin(), |acc, (f, v)| acc * f.transform(*v));
            prop_assert!((product.to_homogeneous() - l.transform(q).to_homogeneous()).norm() < 1e-12);
        }

        #[test]
        fn jacobian_predicts_a_joint_step((chain, q) in chain_and_joints(), scale in -1.0..1.0f64) {
            // The convention, on a whole step rather than column by column.
            let dq: Vec<f64> = (0..q.len()).map(|i| scale * 1e-6 * (i as f64 + 1.0)).collect();
            let j = chain.joint_jacobian(&q);
            let predicted = chain.forward_unchecked(&q) * se3::exp(&(j * nalgebra::DVector::from_column_slice(&dq)));
            let stepped: Vec<f64> = q.iter().zip(&dq).map(|(a, b)| a + b).collect();
            prop_assert!(se3::minus(&chain.forward_unchecked(&stepped), &predicted).norm() < 1e-10);
        }

        #[test]
        fn geometric_construction_matches_adjoint((chain, q) in chain_and_joints()) {
            // Ad(T⁻¹·F)·g through armcal_geometry's 6×6 adjoint, as an independent check.
            let flange_from_base = chain.forward_unchecked(&q).inverse();
            let mut joints = q.iter();
            let mut frame = Iso3::identity();
            for (link, columns) in chain.links.iter().zip(chain.factor_columns(&q)) {
                let qi = if link.is_joint() { *joints.next().unwrap() } else { 0.0 };
                frame *= link.model.origin();
                for ((f, v), (_, column)) in link.factor_values(qi).into_iter().zip(columns) {
                    frame *= f.transform(v);
                    let axis = f.axis();
                    let g = match f.motion {
                        Motion::Rotation => se3::join(&axis, &Vector3::zeros()),
                        Motion::Translation => se3::join(&Vector3::zeros(), &axis),
                    };
                    let expected = se3::adjoint(&(flange_from_base * frame)) * g;
                    prop_assert!((expected - column).norm() < 1e-12);
                }
            }
        }
    }

    #[test]
    fn every_model_and_joint_kind_matches_central_differences() {
        // Explicit coverage of each combination, on top of the random chains above.
        let kinds = [JointKind::Revolute, JointKind::Prismatic, JointKind::Fixed];
        for which in 0..4 {
            for joint in kinds {
                let link = any_link(
                    which,
                    joint,
                    [0.7, 0.3, -0.2, 0.4, 0.1],
                    Vector3::new(0.3, -0.5, 0.8),
                );
                // The link between two DH joints, so that it is neither first nor last.
                let chain = Chain::new(vec![
                    Link::dh(1.1, 0.2, 0.3, -0.5),
                    link,
                    Link::dh(-0.6, 0.1, 0.25, 0.2),
                ]);
                for q in [-2.0, 0.0, 0.9] {
                    let q: Vec<f64> = (0..chain.dof()).map(|i| q + 0.3 * i as f64).collect();
                    check_both(&chain, &q);
                }
            }
        }
    }

    #[test]
    fn columns_are_rotation_then_translation() {
        // One DH joint with α = 0: rotating about the base z axis spins the flange about its own
        // z axis and moves its origin, at distance a, along its own y axis.
        let a = 0.7;
        let chain = Chain::new(vec![Link::dh(0.0, a, 0.2, 0.0)]);
        let j = chain.joint_jacobian(&[0.3]);
        assert!((j.column(0) - Vector6::new(0.0, 0.0, 1.0, 0.0, a, 0.0)).norm() < 1e-12);

        let mut slider = Link::dh(0.0, 0.0, 0.0, 0.0);
        slider.joint = JointKind::Prismatic;
        let j = Chain::new(vec![slider]).joint_jacobian(&[0.5]);
        assert!((j.column(0) - Vector6::new(0.0, 0.0, 0.0, 0.0, 0.0, 1.0)).norm() < 1e-15);
    }

    #[test]
    fn shapes_follow_dof_and_parameters() {
        let robot = reinovo_table1();
        let q = [0.0; 6];
        assert_eq!(robot.joint_jacobian(&q).shape(), (6, 6));
        assert_eq!(robot.parameter_jacobian(&q).shape(), (6, 28));
    }

    #[test]
    fn revolute_joint_column_equals_its_theta_column() {
        let robot = reinovo_table1();
        let q = [0.3, -0.2, 0.5, 1.0, -0.4, 0.9];
        let (jq, jp) = (robot.joint_jacobian(&q), robot.parameter_jacobian(&q));
        let params = robot.parameters();
        let thetas: Vec<usize> = (0..params.len())
            .filter(|&k| params[k].1 == crate::Param::THETA && robot.links[params[k].0].is_joint())
            .collect();
        assert_eq!(thetas.len(), 6);
        for (j, k) in thetas.into_iter().enumerate() {
            assert!((jq.column(j) - jp.column(k)).norm() < 1e-14);
        }
    }

    #[test]
    #[should_panic(expected = "joint vector has 2 values")]
    fn wrong_joint_count_panics() {
        reinovo_table1().joint_jacobian(&[0.0, 0.0]);
    }
}
