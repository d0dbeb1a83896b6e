//! Serial-chain kinematics for armcal.
//!
//! A [`Chain`] is a list of [`Link`]s from the robot base to its flange. Each link follows one
//! [`LinkModel`], an open extension point (a fixed origin and a product of elementary factors,
//! see [`LinkModel`]); the built-in models are:
//! - standard DH: `Rz(θ + q)·Tz(d)·Tx(a)·Rx(α)`;
//! - modified DH (Craig): `Rx(α)·Tx(a)·Rz(θ + q)·Tz(d)`;
//! - Hayati (the paper's Appendix, corrected per ERRATA 1): `Rz(θ + q)·Tx(a)·Rx(α)·Ry(β)`,
//!   for a joint nearly parallel to the previous one;
//! - URDF joints ([`UrdfJoint`]): the file's origin, corrections `dx…dyaw`, then the joint
//!   about its axis with an `offset`.
//!
//! `θ` is the joint offset and `q` the logged joint angle; a [`JointKind::Fixed`] link has no
//! joint (the paper's row 7). A prismatic joint adds `q` to `d` instead.
//!
//! Jacobians follow `docs/conventions.md`: right perturbation in the flange frame, tangent order
//! `[θ; ρ]`, so that `base_from_flange(q + dq) ≈ base_from_flange(q)·Exp(J·dq)`
//! ([`Chain::joint_jacobian`], [`Chain::parameter_jacobian`]). [`Chain::inverse`] solves IK by
//! damped least squares within the joint limits. [`testing`] holds the paper's reference robot.
//!
//! ```
//! use armcal_kinematics::{Chain, Link};
//!
//! let arm = Chain::new(vec![Link::dh(0.0, 0.5, 0.0, 0.0), Link::dh(0.0, 0.3, 0.0, 0.0)]);
//! let base_from_flange = arm.forward(&[std::f64::consts::FRAC_PI_2, 0.0])?;
//! assert!((base_from_flange.translation.vector.y - 0.8).abs() < 1e-12);
//! # Ok::<(), armcal_kinematics::KinematicsError>(())
//! ```

#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]

use armcal_geometry::Iso3;
use std::sync::Arc;

use serde::{Deserialize, Serialize};

mod identifiability;
mod ik;
mod jacobian;
mod model;
pub mod reach;
pub mod testing;

pub use identifiability::{Reduction, Redundancy};
pub use model::{Dh, Factor, Hayati, LinkModel, ModifiedDh, Motion, Param, ParamKind, UrdfJoint};

pub use ik::{IkError, IkOptions, IkSolution};
pub use reach::ReachBound;

/// What drives a link.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JointKind {
    /// A revolute joint: the logged angle adds to the model's joint angle (θ).
    Revolute,
    /// A prismatic joint: the logged displacement adds to the model's joint length (d).
    Prismatic,
    /// No joint: a fixed link (e.g. the flange offset in the paper's row 7).
    Fixed,
}

/// One row of a kinematic table: a [`LinkModel`] with its parameter values (metres and
/// radians, in the order of the model's [`LinkModel::parameters`]), what drives it, and its
/// joint limits.
#[derive(Debug, Clone)]
pub struct Link {
    /// The parameterisation.
    pub model: Arc<dyn LinkModel>,
    /// What drives the link.
    pub joint: JointKind,
    /// The parameter values, ordered as `model.parameters()`.
    pub values: Vec<f64>,
    /// Joint limits `[min, max]` (rad or m), if any.
    pub limits: Option<[f64; 2]>,
}

impl PartialEq for Link {
    fn eq(&self, other: &Self) -> bool {
        self.joint == other.joint
            && self.values == other.values
            && self.limits == other.limits
            && self.model.name() == other.model.name()
            && self.model.parameters() == other.model.parameters()
            && self.model.factors() == other.model.factors()
            && self.model.origin() == other.model.origin()
            && self.model.label() == other.model.label()
    }
}

impl Link {
    /// A link of any model; `values` ordered as `model.parameters()`.
    ///
    /// # Errors
    /// [`KinematicsError::WrongParameterCount`] when `values` does not match the model.
    pub fn new(
        model: Arc<dyn LinkModel>,
        joint: JointKind,
        values: Vec<f64>,
    ) -> Result<Self, KinematicsError> {
        let expected = model.parameters().len();
        if values.len() != expected {
            return Err(KinematicsError::WrongParameterCount {
                expected,
                got: values.len(),
            });
        }
        Ok(Link {
            model,
            joint,
            values,
            limits: None,
        })
    }

    fn builtin(model: Arc<dyn LinkModel>, values: [f64; 4]) -> Self {
        Link {
            model,
            joint: JointKind::Revolute,
            values: values.to_vec(),
            limits: None,
        }
    }

    /// A revolute standard-DH link without limits.
    pub fn dh(alpha: f64, a: f64, d: f64, theta: f64) -> Self {
        Link::builtin(Arc::new(Dh), [alpha, a, d, theta])
    }

    /// A revolute Hayati link without limits.
    pub fn hayati(alpha: f64, a: f64, theta: f64, beta: f64) -> Self {
        Link::builtin(Arc::new(Hayati), [alpha, a, theta, beta])
    }

    /// A revolute modified-DH (Craig) link without limits.
    pub fn modified_dh(alpha: f64, a: f64, d: f64, theta: f64) -> Self {
        Link::builtin(Arc::new(ModifiedDh), [alpha, a, d, theta])
    }

    /// A URDF joint at its file's values (every correction zero), without limits.
    pub fn urdf(joint: UrdfJoint, kind: JointKind) -> Self {
        let n = joint.parameters().len();
        Link {
            model: Arc::new(joint),
            joint: kind,
            values: vec![0.0; n],
            limits: None,
        }
    }

    /// The same link with its joint removed (a fixed link).
    pub fn fixed(mut self) -> Self {
        self.joint = JointKind::Fixed;
        self
    }

    /// The same link with joint limits.
    pub fn with_limits(mut self, min: f64, max: f64) -> Self {
        self.limits = Some([min, max]);
        self
    }

    /// Whether the link has a joint.
    pub fn is_joint(&self) -> bool {
        self.joint != JointKind::Fixed
    }

    /// The parameters of the link's model.
    pub fn parameters(&self) -> &[Param] {
        self.model.parameters()
    }

    /// The value of parameter `p`, if the model has it.
    pub fn get(&self, p: Param) -> Option<f64> {
        let i = self.parameters().iter().position(|&q| q == p)?;
        self.values.get(i).copied()
    }

    /// Sets parameter `p`; `false` (and nothing set) when the model has no such parameter.
    pub fn set(&mut self, p: Param, value: f64) -> bool {
        let Some(i) = self.parameters().iter().position(|&q| q == p) else {
            return false;
        };
        match self.values.get_mut(i) {
            Some(v) => {
                *v = value;
                true
            }
            None => false,
        }
    }

    /// The index of the parameter the joint shifts, if the link has a joint its model drives.
    pub fn joint_parameter(&self) -> Option<usize> {
        self.model.joint_parameter(self.joint)
    }

    /// The values with the joint value `q` added to the joint's parameter, passed to `f`.
    pub(crate) fn with_joint_values<R>(&self, q: f64, f: impl FnOnce(&[f64]) -> R) -> R {
        const STACK: usize = 8;
        let n = self.values.len();
        let joint = self.joint_parameter();
        if n <= STACK {
            let mut buffer = [0.0; STACK];
            buffer[..n].copy_from_slice(&self.values);
            if let Some(v) = joint.and_then(|j| buffer[..n].get_mut(j)) {
                *v += q;
            }
            f(&buffer[..n])
        } else {
            let mut values = self.values.clone();
            if let Some(v) = joint.and_then(|j| values.get_mut(j)) {
                *v += q;
            }
            f(&values)
        }
    }

    /// An upper bound on how far the link moves its child's origin at a fixed joint value:
    /// the sum of its length parameters' magnitudes (`|a| + |d|` for a DH row) and its
    /// origin's offset (a URDF joint's `|xyz|`).
    pub fn length_bound(&self) -> f64 {
        let lengths: f64 = self
            .parameters()
            .iter()
            .zip(&self.values)
            .filter(|(p, _)| p.is_length())
            .map(|(_, v)| v.abs())
            .sum();
        lengths + self.model.origin().translation.vector.norm()
    }

    /// `parent_from_child` of this link at joint value `q` (ignored for fixed links).
    pub fn transform(&self, q: f64) -> Iso3 {
        self.with_joint_values(q, |values| self.model.transform(values))
    }
}

/// Errors from kinematic evaluation.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum KinematicsError {
    /// The number of joint values does not match the chain.
    #[error("expected {expected} joint values, got {got}")]
    WrongJointCount {
        /// The chain's number of joints.
        expected: usize,
        /// The number of values given.
        got: usize,
    },
    /// A joint value is NaN or infinite.
    #[error("joint {joint} (1-based) is not finite: {value}")]
    NonFiniteJoint {
        /// The joint, 1-based.
        joint: usize,
        /// The offending value.
        value: f64,
    },
    /// A parameter vector of the wrong length.
    #[error("expected {expected} kinematic parameters, got {got}")]
    WrongParameterCount {
        /// The chain's number of kinematic parameters.
        expected: usize,
        /// The number of values given.
        got: usize,
    },
}

/// A serial chain `base → flange`.
#[derive(Debug, Clone, PartialEq)]
pub struct Chain {
    /// The links from the base to the flange.
    pub links: Vec<Link>,
}

impl Chain {
    /// A chain from its links.
    pub fn new(links: Vec<Link>) -> Self {
        Chain { links }
    }

    /// The number of joints (links that are not fixed).
    pub fn dof(&self) -> usize {
        self.links.iter().filter(|l| l.is_joint()).count()
    }

    /// Joint limits per joint (`None` where a joint has none).
    pub fn joint_limits(&self) -> Vec<Option<[f64; 2]>> {
        self.links
            .iter()
            .filter(|l| l.is_joint())
            .map(|l| l.limits)
            .collect()
    }

    /// `base_from_flange` at joint values `q`, checked.
    pub fn forward(&self, q: &[f64]) -> Result<Iso3, KinematicsError> {
        self.check_joints(q)?;
        Ok(self.forward_unchecked(q))
    }

    /// `base_from_flange` at joint values `q`; `q.len()` must equal [`Chain::dof`].
    pub fn forward_unchecked(&self, q: &[f64]) -> Iso3 {
        self.links_with_joints(q)
            .fold(Iso3::identity(), |acc, (link, qi)| acc * link.transform(qi))
    }

    /// `base_from_link_i` for i = 1..=n (the frame after each link).
    pub fn link_frames(&self, q: &[f64]) -> Vec<Iso3> {
        self.links_with_joints(q)
            .scan(Iso3::identity(), |acc, (link, qi)| {
                *acc *= link.transform(qi);
                Some(*acc)
            })
            .collect()
    }

    /// Each link with its joint value (0 for fixed links); `q` holds the joints in order.
    pub(crate) fn links_with_joints<'a>(
        &'a self,
        q: &'a [f64],
    ) -> impl Iterator<Item = (&'a Link, f64)> + 'a {
        let mut joints = q.iter();
        self.links.iter().map(move |link| {
            let qi = if link.is_joint() {
                // A missing joint value makes the pose NaN (visible), not a panic.
                joints.next().copied().unwrap_or(f64::NAN)
            } else {
                0.0
            };
            (link, qi)
        })
    }

    /// Checks the length and finiteness of a joint vector.
    pub fn check_joints(&self, q: &[f64]) -> Result<(), KinematicsError> {
        if q.len() != self.dof() {
            return Err(KinematicsError::WrongJointCount {
                expected: self.dof(),
                got: q.len(),
            });
        }
        if let Some((j, v)) = q.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(KinematicsError::NonFiniteJoint {
                joint: j + 1,
                value: *v,
            });
        }
        Ok(())
    }

    /// The kinematic parameters `(link index 0-based, parameter)` in the order of
    /// [`Chain::parameter_values`] and of the columns of [`Chain::parameter_jacobian`].
    pub fn parameters(&self) -> Vec<(usize, Param)> {
        self.links
            .iter()
            .enumerate()
            .flat_map(|(i, l)| l.parameters().iter().map(move |p| (i, *p)))
            .collect()
    }

    /// Human-readable parameter names, `link<i>.<param>` with i 1-based (`link2.beta`).
    pub fn parameter_names(&self) -> Vec<String> {
        self.parameters()
            .into_iter()
            .map(|(i, p)| format!("link{}.{}", i + 1, p.name()))
            .collect()
    }

    /// The current values of all kinematic parameters.
    pub fn parameter_values(&self) -> Vec<f64> {
        self.links
            .iter()
            .flat_map(|l| l.values.iter().copied())
            .collect()
    }

    /// Sets all kinematic parameters from a vector ordered as [`Chain::parameters`].
    pub fn set_parameter_values(&mut self, values: &[f64]) -> Result<(), KinematicsError> {
        let params = self.parameters();
        if values.len() != params.len() {
            return Err(KinematicsError::WrongParameterCount {
                expected: params.len(),
                got: values.len(),
            });
        }
        let mut values = values.iter();
        for link in &mut self.links {
            for (v, new) in link.values.iter_mut().zip(values.by_ref()) {
                *v = *new;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix4;
    use proptest::prelude::*;

    fn close(t: &Iso3, m: &Matrix4<f64>) -> bool {
        (t.to_homogeneous() - m).norm() < 1e-12
    }

    /// Standard DH, `Rz(θ)·Tz(d)·Tx(a)·Rx(α)`, in closed form.
    fn dh_closed_form(alpha: f64, a: f64, d: f64, theta: f64) -> Matrix4<f64> {
        let (sa, ca, st, ct) = (alpha.sin(), alpha.cos(), theta.sin(), theta.cos());
        #[rustfmt::skip]
        let m = Matrix4::new(
            ct, -st * ca,  st * sa, a * ct,
            st,  ct * ca, -ct * sa, a * st,
            0.0,      sa,       ca,      d,
            0.0,     0.0,      0.0,    1.0,
        );
        m
    }

    /// Modified DH (Craig), `Rx(α)·Tx(a)·Rz(θ)·Tz(d)`, in closed form.
    fn modified_dh_closed_form(alpha: f64, a: f64, d: f64, theta: f64) -> Matrix4<f64> {
        let (sa, ca, st, ct) = (alpha.sin(), alpha.cos(), theta.sin(), theta.cos());
        #[rustfmt::skip]
        let m = Matrix4::new(
                 ct,     -st, 0.0,       a,
            st * ca, ct * ca, -sa, -sa * d,
            st * sa, ct * sa,  ca,  ca * d,
                0.0,     0.0, 0.0,     1.0,
        );
        m
    }

    /// Hayati, `Rz(θ)·Tx(a)·Rx(α)·Ry(β)`: the paper's Appendix matrix with the three entries
    /// corrected by ERRATA item 1, (1,1), (2,1) and (3,3).
    fn hayati_corrected(alpha: f64, a: f64, theta: f64, beta: f64) -> Matrix4<f64> {
        let (sa, ca, st, ct) = (alpha.sin(), alpha.cos(), theta.sin(), theta.cos());
        let (sb, cb) = (beta.sin(), beta.cos());
        #[rustfmt::skip]
        let m = Matrix4::new(
            ct * cb - st * sa * sb, -st * ca, ct * sb + st * sa * cb, a * ct,
            st * cb + ct * sa * sb,  ct * ca, st * sb - ct * sa * cb, a * st,
                         -ca * sb,       sa,                ca * cb,    0.0,
                              0.0,      0.0,                    0.0,    1.0,
        );
        m
    }

    /// The Hayati matrix exactly as printed in the paper's Appendix.
    fn hayati_printed(alpha: f64, a: f64, theta: f64, beta: f64) -> Matrix4<f64> {
        let (sa, ca, st, ct) = (alpha.sin(), alpha.cos(), theta.sin(), theta.cos());
        let (sb, cb) = (beta.sin(), beta.cos());
        #[rustfmt::skip]
        let m = Matrix4::new(
            ct * sb - st * sa * cb, -st * ca, ct * sb + st * sa * cb, a * ct,
            st * sb - ct * sa * sb,  ct * ca, st * sb - ct * sa * cb, a * st,
                         -ca * sb,       sa,                sa * cb,    0.0,
                              0.0,      0.0,                    0.0,    1.0,
        );
        m
    }

    fn angle() -> impl Strategy<Value = f64> {
        -3.2..3.2f64
    }

    fn length() -> impl Strategy<Value = f64> {
        -1.0..1.0f64
    }

    proptest! {
        #[test]
        fn dh_matches_closed_form(alpha in angle(), a in length(), d in length(), theta in angle(), q in angle()) {
            let link = Link::dh(alpha, a, d, theta);
            prop_assert!(close(&link.transform(q), &dh_closed_form(alpha, a, d, theta + q)));
            let mut slider = link.clone();
            slider.joint = JointKind::Prismatic;
            prop_assert!(close(&slider.transform(q), &dh_closed_form(alpha, a, d + q, theta)));
            prop_assert!(close(&link.fixed().transform(q), &dh_closed_form(alpha, a, d, theta)));
        }

        #[test]
        fn modified_dh_matches_closed_form(alpha in angle(), a in length(), d in length(), theta in angle(), q in angle()) {
            let link = Link::modified_dh(alpha, a, d, theta);
            prop_assert!(close(&link.transform(q), &modified_dh_closed_form(alpha, a, d, theta + q)));
            let mut slider = link.clone();
            slider.joint = JointKind::Prismatic;
            prop_assert!(close(&slider.transform(q), &modified_dh_closed_form(alpha, a, d + q, theta)));
            prop_assert!(close(&link.fixed().transform(q), &modified_dh_closed_form(alpha, a, d, theta)));
        }

        #[test]
        fn hayati_matches_corrected_closed_form(alpha in angle(), a in length(), theta in angle(), beta in angle(), q in angle()) {
            let link = Link::hayati(alpha, a, theta, beta);
            prop_assert!(close(&link.transform(q), &hayati_corrected(alpha, a, theta + q, beta)));
            prop_assert!(close(&link.fixed().transform(q), &hayati_corrected(alpha, a, theta, beta)));
        }
    }

    #[test]
    fn printed_hayati_matrix_is_wrong() {
        // ERRATA 1: the Appendix's (1,1), (2,1) and (3,3) entries do not give a rotation, so
        // the implementation follows the product Rz(θ)·Tx(a)·Rx(α)·Ry(β) instead.
        let (alpha, a, theta, beta) = (0.4, 0.29, 1.1, 0.3);
        let printed = hayati_printed(alpha, a, theta, beta);
        let r = printed.fixed_view::<3, 3>(0, 0).into_owned();
        assert!((r.transpose() * r - nalgebra::Matrix3::identity()).norm() > 0.1);
        assert!(
            (printed
                - Link::hayati(alpha, a, theta, beta)
                    .transform(0.0)
                    .to_homogeneous())
            .norm()
                > 0.1
        );
        // Even at β = 0, where Hayati reduces to DH with d = 0, the first column is wrong.
        let printed = hayati_printed(alpha, a, theta, 0.0);
        assert!((printed - dh_closed_form(alpha, a, 0.0, theta)).norm() > 0.1);
        // Only the three entries named in the errata differ.
        let diff = printed - hayati_corrected(alpha, a, theta, 0.0);
        let wrong: Vec<(usize, usize)> = (0..4)
            .flat_map(|i| (0..4).map(move |j| (i, j)))
            .filter(|&(i, j)| diff[(i, j)].abs() > 1e-12)
            .collect();
        assert_eq!(wrong, vec![(0, 0), (1, 0), (2, 2)]);
    }

    #[test]
    fn hayati_with_zero_beta_is_dh_without_d() {
        let (alpha, a, theta) = (0.7, 0.3, -0.4);
        assert!(close(
            &Link::hayati(alpha, a, theta, 0.0).transform(0.2),
            &dh_closed_form(alpha, a, 0.0, theta + 0.2)
        ));
    }

    #[test]
    fn parameters_round_trip() {
        let mut robot = testing::reinovo_table1();
        let mut values = robot.parameter_values();
        assert_eq!(values.len(), robot.parameter_names().len());
        values[5] += 0.01;
        robot.set_parameter_values(&values).unwrap();
        assert_eq!(robot.parameter_values(), values);
        assert_eq!(
            robot.set_parameter_values(&values[1..]),
            Err(KinematicsError::WrongParameterCount {
                expected: 28,
                got: 27
            })
        );
    }

    /// Regression: a huge but finite joint value (±1e300 in a data cell) made the pose NaN,
    /// through the overflowing norm of a scaled rotation axis, and a NaN pose hung later SVDs.
    #[test]
    fn forward_kinematics_stays_finite_for_huge_joint_values() {
        let robot = testing::reinovo_table1();
        for q1 in [1e300, -1e300, 1e200, f64::MAX] {
            let t = robot.forward(&[q1, 0.1, 0.2, 0.3, 0.4, 0.5]).unwrap();
            assert!(
                t.to_homogeneous().iter().all(|x| x.is_finite()),
                "q1 = {q1:e}: {t:?}"
            );
        }
    }
}
