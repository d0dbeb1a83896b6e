//! Geometry for armcal: rotations (SO(3)), rigid transforms (SE(3)) and unit directions (S²).
//!
//! Conventions (written once, in `docs/conventions.md`, and tested here):
//! - transforms are named `a_from_b` and map b-coordinates to a-coordinates;
//! - perturbations are on the **right**: `x ⊞ δ = x · Exp(δ)`, so δ is expressed in the child frame;
//! - the SE(3) tangent order is `[θ (rotation, rad); ρ (translation, m)]`.
//!
//! ```
//! use armcal_geometry::{se3, Vector6};
//! let xi = Vector6::new(0.1, -0.2, 0.3, 1.0, 2.0, 3.0);
//! let t = se3::exp(&xi);
//! assert!((se3::log(&t) - xi).norm() < 1e-12);
//! ```

#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]

pub mod pose;
pub mod s2;
pub mod se3;
pub mod so3;

pub use nalgebra::{
    Isometry3, Matrix3, Matrix4, Matrix6, Point3, Rotation3, Translation3, Unit, UnitQuaternion,
    Vector3, Vector6,
};

/// A rigid transform `a_from_b` (rotation then translation), in metres.
pub type Iso3 = Isometry3<f64>;

/// The cross-product matrix `S(v)` of eq. (20): `S(v)·n = v × n`.
///
/// ```
/// use armcal_geometry::{skew, Vector3};
/// let v = Vector3::new(1.0, 2.0, 3.0);
/// let n = Vector3::new(-0.5, 0.25, 2.0);
/// assert!((skew(&v) * n - v.cross(&n)).norm() < 1e-15);
/// ```
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    v.cross_matrix()
}

/// Errors from converting user-supplied numbers into geometric objects.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum GeometryError {
    /// A 3×3 block that should be a rotation is not orthonormal with determinant +1.
    #[error(
        "not a rotation matrix: ‖RᵀR − I‖ = {orthogonality_error:.3e}, det = {determinant:.6} (expected ‖RᵀR − I‖ < {tolerance:.0e} and det = +1)"
    )]
    NotARotation {
        orthogonality_error: f64,
        determinant: f64,
        tolerance: f64,
    },
    /// The last row of a homogeneous matrix is not `[0 0 0 1]`.
    #[error("the last row of a 4×4 transform must be [0, 0, 0, 1], got {0:?}")]
    BadLastRow([f64; 4]),
    /// A quaternion with (nearly) zero norm.
    #[error("quaternion norm is {0:.3e}; expected a unit quaternion (norm 1)")]
    BadQuaternion(f64),
    /// A vector that must be a direction has (nearly) zero length.
    #[error("direction vector has length {0:.3e}; expected a nonzero vector")]
    ZeroDirection(f64),
    /// A number is NaN or infinite.
    #[error("non-finite value {0}")]
    NonFinite(f64),
}
