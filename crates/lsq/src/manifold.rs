//! Manifolds of parameter blocks and their local parameterisations.
//!
//! Every manifold uses the right perturbation of `docs/conventions.md`: `x ⊞ δ = x·Exp(δ)`,
//! `y ⊟ x = Log(x⁻¹·y)`. The invariants (Ceres' `manifold.h`) hold for all of them and are
//! tested: `x ⊞ 0 = x`, `x ⊞ (y ⊟ x) = y`, `(x ⊞ δ) ⊟ x = δ`.

use std::fmt::Debug;

use armcal_geometry::{Iso3, Vector3, s2, se3, so3};
use nalgebra::{DMatrix, Quaternion, Translation3, Unit, UnitQuaternion, Vector2, Vector6};

/// A manifold with a local parameterisation.
///
/// ```
/// use armcal_lsq::{Manifold, Euclidean};
/// let m = Euclidean(2);
/// let mut y = [0.0; 2];
/// m.plus(&[1.0, 2.0], &[0.5, -1.0], &mut y);
/// assert_eq!(y, [1.5, 1.0]);
/// ```
pub trait Manifold: Send + Sync + Debug {
    /// A short name (`rn`, `so3`, `se3`, `s2`).
    fn kind(&self) -> &'static str;
    /// Size of the stored value.
    fn ambient_dim(&self) -> usize;
    /// Degrees of freedom.
    fn tangent_dim(&self) -> usize;
    /// `out = x ⊞ δ`.
    fn plus(&self, x: &[f64], delta: &[f64], out: &mut [f64]);
    /// `out = y ⊟ x`, so that `plus(x, minus(y, x)) == y`.
    fn minus(&self, y: &[f64], x: &[f64], out: &mut [f64]);
    /// `∂(x ⊞ δ)/∂δ` at δ = 0 (ambient × tangent), by default by central differences.
    fn plus_jacobian(&self, x: &[f64]) -> DMatrix<f64> {
        let (n, k) = (self.ambient_dim(), self.tangent_dim());
        let h = 1e-7;
        let mut out = DMatrix::zeros(n, k);
        let (mut a, mut b) = (vec![0.0; n], vec![0.0; n]);
        for j in 0..k {
            let mut d = vec![0.0; k];
            d[j] = h;
            self.plus(x, &d, &mut a);
            d[j] = -h;
            self.plus(x, &d, &mut b);
            for i in 0..n {
                out[(i, j)] = (a[i] - b[i]) / (2.0 * h);
            }
        }
        out
    }
    /// `∂((y ⊞ δ) ⊟ x)/∂δ` at δ = 0 (tangent × tangent): the Jacobian of a prior residual
    /// `y ⊟ x` with respect to a perturbation of `y`, by default by central differences.
    fn minus_jacobian(&self, y: &[f64], x: &[f64]) -> DMatrix<f64> {
        let (n, k) = (self.ambient_dim(), self.tangent_dim());
        let h = 1e-7;
        let mut out = DMatrix::zeros(k, k);
        let mut moved = vec![0.0; n];
        let (mut a, mut b) = (vec![0.0; k], vec![0.0; k]);
        for j in 0..k {
            let mut d = vec![0.0; k];
            d[j] = h;
            self.plus(y, &d, &mut moved);
            self.minus(&moved, x, &mut a);
            d[j] = -h;
            self.plus(y, &d, &mut moved);
            self.minus(&moved, x, &mut b);
            for i in 0..k {
                out[(i, j)] = (a[i] - b[i]) / (2.0 * h);
            }
        }
        out
    }
}

/// Rⁿ with `x ⊞ δ = x + δ`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Euclidean(pub usize);

impl Manifold for Euclidean {
    fn kind(&self) -> &'static str {
        "rn"
    }
    fn ambient_dim(&self) -> usize {
        self.0
    }
    fn tangent_dim(&self) -> usize {
        self.0
    }
    fn plus(&self, x: &[f64], delta: &[f64], out: &mut [f64]) {
        for ((o, a), d) in out.iter_mut().zip(x).zip(delta) {
            *o = a + d;
        }
    }
    fn minus(&self, y: &[f64], x: &[f64], out: &mut [f64]) {
        for ((o, a), b) in out.iter_mut().zip(y).zip(x) {
            *o = a - b;
        }
    }
    fn plus_jacobian(&self, _x: &[f64]) -> DMatrix<f64> {
        DMatrix::identity(self.0, self.0)
    }
    fn minus_jacobian(&self, _y: &[f64], _x: &[f64]) -> DMatrix<f64> {
        DMatrix::identity(self.0, self.0)
    }
}

/// SO(3), stored as a Hamilton unit quaternion `[w, x, y, z]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct So3;

/// A quaternion from its storage `[w, x, y, z]`.
pub fn quaternion(x: &[f64]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(x[0], x[1], x[2], x[3]))
}

fn store_quaternion(q: &UnitQuaternion<f64>, out: &mut [f64]) {
    out.copy_from_slice(&[q.w, q.i, q.j, q.k]);
}

impl Manifold for So3 {
    fn kind(&self) -> &'static str {
        "so3"
    }
    fn ambient_dim(&self) -> usize {
        4
    }
    fn tangent_dim(&self) -> usize {
        3
    }
    fn plus(&self, x: &[f64], delta: &[f64], out: &mut [f64]) {
        let q = quaternion(x) * UnitQuaternion::from_scaled_axis(Vector3::from_column_slice(delta));
        store_quaternion(&q, out);
    }
    fn minus(&self, y: &[f64], x: &[f64], out: &mut [f64]) {
        out.copy_from_slice(
            (quaternion(x).inverse() * quaternion(y))
                .scaled_axis()
                .as_slice(),
        );
    }
    fn plus_jacobian(&self, x: &[f64]) -> DMatrix<f64> {
        quaternion_plus_jacobian(x)
    }
    /// `J_r⁻¹(y ⊟ x)`.
    fn minus_jacobian(&self, y: &[f64], x: &[f64]) -> DMatrix<f64> {
        let mut d = [0.0; 3];
        self.minus(y, x, &mut d);
        let j = so3::right_jacobian_inverse(&Vector3::from_column_slice(&d));
        DMatrix::from_column_slice(3, 3, j.as_slice())
    }
}

/// `∂(q ⊗ Exp(δ))/∂δ` at δ = 0 for `q = [w, x, y, z]`: `½·q ⊗ (0, δ)`.
fn quaternion_plus_jacobian(q: &[f64]) -> DMatrix<f64> {
    let (w, x, y, z) = (q[0], q[1], q[2], q[3]);
    DMatrix::from_row_slice(4, 3, &[-x, -y, -z, w, -z, y, z, w, -x, -y, x, w]) * 0.5
}

/// SE(3), stored as `[tx, ty, tz, qw, qx, qy, qz]` (`parent_from_child`), tangent `[θ; ρ]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Se3;

impl Se3 {
    /// The stored form of a pose.
    pub fn store(t: &Iso3) -> Vec<f64> {
        let q = t.rotation;
        let p = t.translation.vector;
        vec![p.x, p.y, p.z, q.w, q.i, q.j, q.k]
    }

    /// The pose of a stored value.
    pub fn load(x: &[f64]) -> Iso3 {
        Iso3::from_parts(Translation3::new(x[0], x[1], x[2]), quaternion(&x[3..7]))
    }
}

impl Manifold for Se3 {
    fn kind(&self) -> &'static str {
        "se3"
    }
    fn ambient_dim(&self) -> usize {
        7
    }
    fn tangent_dim(&self) -> usize {
        6
    }
    fn plus(&self, x: &[f64], delta: &[f64], out: &mut [f64]) {
        let t = se3::plus(&Se3::load(x), &Vector6::from_column_slice(delta));
        out.copy_from_slice(&Se3::store(&t));
    }
    fn minus(&self, y: &[f64], x: &[f64], out: &mut [f64]) {
        out.copy_from_slice(se3::minus(&Se3::load(y), &Se3::load(x)).as_slice());
    }
    /// The translation moves by `R·ρ`, the quaternion as in [`So3`].
    fn plus_jacobian(&self, x: &[f64]) -> DMatrix<f64> {
        let r = quaternion(&x[3..7]).to_rotation_matrix().into_inner();
        let mut j = DMatrix::zeros(7, 6);
        j.view_mut((0, 3), (3, 3)).copy_from(&r);
        j.view_mut((3, 0), (4, 3))
            .copy_from(&quaternion_plus_jacobian(&x[3..7]));
        j
    }
    /// `J_r⁻¹(y ⊟ x)` of SE(3).
    fn minus_jacobian(&self, y: &[f64], x: &[f64]) -> DMatrix<f64> {
        let xi = se3::minus(&Se3::load(y), &Se3::load(x));
        let j = se3::right_jacobian_inverse(&xi);
        DMatrix::from_column_slice(6, 6, j.as_slice())
    }
}

/// The unit sphere S² (directions), stored as a unit 3-vector; the tangent at `x` is spanned by
/// `armcal_geometry::s2::tangent_basis(x)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct S2;

impl Manifold for S2 {
    fn kind(&self) -> &'static str {
        "s2"
    }
    fn ambient_dim(&self) -> usize {
        3
    }
    fn tangent_dim(&self) -> usize {
        2
    }
    fn plus(&self, x: &[f64], delta: &[f64], out: &mut [f64]) {
        let d = Unit::new_normalize(Vector3::from_column_slice(x));
        out.copy_from_slice(s2::plus(&d, &Vector2::new(delta[0], delta[1])).as_slice());
    }
    fn minus(&self, y: &[f64], x: &[f64], out: &mut [f64]) {
        // The tangent vector whose geodesic from x reaches y: angle along the great circle.
        let (a, b) = (
            Unit::new_normalize(Vector3::from_column_slice(x)),
            Vector3::from_column_slice(y),
        );
        let angle = s2::angle(&a, &Unit::new_normalize(b));
        let basis = s2::tangent_basis(&a);
        let along = b - a.into_inner() * a.dot(&b);
        let w = if along.norm() < 1e-300 {
            Vector3::zeros()
        } else {
            along.normalize() * angle
        };
        out.copy_from_slice((basis.transpose() * w).as_slice());
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn check_invariants(
        m: &dyn Manifold,
        x: &[f64],
        y: &[f64],
        d: &[f64],
    ) -> Result<(), TestCaseError> {
        let n = m.ambient_dim();
        let k = m.tangent_dim();
        let same = |a: &[f64], b: &[f64]| -> f64 {
            let mut t = vec![0.0; k];
            m.minus(a, b, &mut t);
            t.iter().map(|v| v * v).sum::<f64>().sqrt()
        };
        let mut out = vec![0.0; n];
        m.plus(x, &vec![0.0; k], &mut out);
        prop_assert!(same(&out, x) < 1e-12, "x ⊞ 0 = x");
        let mut t = vec![0.0; k];
        m.minus(y, x, &mut t);
        m.plus(x, &t, &mut out);
        prop_assert!(same(&out, y) < 1e-9, "x ⊞ (y ⊟ x) = y");
        m.plus(x, d, &mut out);
        m.minus(&out, x, &mut t);
        let err: f64 = t
            .iter()
            .zip(d)
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>()
            .sqrt();
        prop_assert!(err < 1e-9, "(x ⊞ δ) ⊟ x = δ, error {err:e}");
        // plus_jacobian against central differences of plus.
        let j = m.plus_jacobian(x);
        prop_assert_eq!((j.nrows(), j.ncols()), (n, k));
        let h = 1e-6;
        let (mut a, mut b) = (vec![0.0; n], vec![0.0; n]);
        for c in 0..k {
            let mut d = vec![0.0; k];
            d[c] = h;
            m.plus(x, &d, &mut a);
            d[c] = -h;
            m.plus(x, &d, &mut b);
            for i in 0..n {
                let fd = (a[i] - b[i]) / (2.0 * h);
                prop_assert!(
                    (fd - j[(i, c)]).abs() < 1e-6 * (1.0 + fd.abs()),
                    "∂plus[{i}]/∂δ[{c}]: {fd} vs {}",
                    j[(i, c)]
                );
            }
        }
        Ok(())
    }

    fn v(n: usize, r: f64) -> impl Strategy<Value = Vec<f64>> {
        proptest::collection::vec(-r..r, n)
    }

    proptest! {
        #[test]
        fn euclidean(x in v(3, 10.0), y in v(3, 10.0), d in v(3, 1.0)) {
            check_invariants(&Euclidean(3), &x, &y, &d)?;
        }

        #[test]
        fn so3(a in v(3, 3.0), b in v(3, 3.0), d in v(3, 1.0)) {
            let store = |w: &[f64]| {
                let mut o = vec![0.0; 4];
                store_quaternion(&UnitQuaternion::from_scaled_axis(Vector3::from_column_slice(w)), &mut o);
                o
            };
            check_invariants(&So3, &store(&a), &store(&b), &d)?;
        }

        #[test]
        fn se3(a in v(6, 2.0), b in v(6, 2.0), d in v(6, 1.0)) {
            let store = |w: &[f64]| Se3::store(&se3::exp(&Vector6::from_column_slice(w)));
            check_invariants(&Se3, &store(&a), &store(&b), &d)?;
        }

        #[test]
        fn s2(a in v(3, 1.0), b in v(3, 1.0), d in v(2, 1.0)) {
            prop_assume!(Vector3::from_column_slice(&a).norm() > 0.1 && Vector3::from_column_slice(&b).norm() > 0.1);
            let x = Vector3::from_column_slice(&a).normalize();
            let y = Vector3::from_column_slice(&b).normalize();
            prop_assume!(x.dot(&y) > -0.99);
            check_invariants(&S2, x.as_slice(), y.as_slice(), &d)?;
        }
    }
}
