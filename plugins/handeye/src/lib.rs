//! Hand-eye calibration from pose pairs.
//!
//! - [`axxb`]: `A·X = X·B` from relative motions (Tsai–Lenz 1989, Park–Martin 1994, Daniilidis
//!   1999), over all pairs of stops: `A` the gripper's motion, `B` the camera's, `X` the camera
//!   in the gripper.
//! - [`axyb`]: `A·X = Y·B` from absolute poses (Shah 2013, Kronecker product; Li, Wang & Wu
//!   2010, Kronecker product with the translations in the same linear system).
//! - [`ml`]: maximum likelihood over both noisy pose streams (robot and camera), for either
//!   problem, started from a closed form, on the shared least-squares engine (`armcal_lsq`),
//!   optionally with a robust loss.
//! - [`judgement`]: what `armcal handeye` does: a method's estimate from pose pairs with its
//!   misfit judged against every other method's on the same data (status and hint).
//!
//! Every method holds O(N) memory at most (its input, and for AX = XB each stop's quaternions
//! or dual quaternions): the linear systems are accumulated as fixed-size normal equations,
//! for AX = XB pair by pair or, for Tsai and the translations, from O(1) sums over the stops
//! that equal the sums over all pairs. No motion pair is stored.

#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]

pub mod axxb;
pub mod axyb;
pub mod judgement;
pub mod ml;
mod plugin;
pub mod report;
pub mod testing;

pub use plugin::HandEyePlugin;

use armcal_geometry::{Iso3, Matrix3, Matrix4, Vector3, pose};
use nalgebra::{SymmetricEigen, UnitQuaternion};

/// Why a hand-eye problem cannot be solved.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum HandEyeError {
    /// Not enough poses.
    #[error("{method} needs at least {needed} poses, got {got}")]
    TooFewPoses {
        method: &'static str,
        needed: usize,
        got: usize,
    },
    /// The two pose lists differ in length.
    #[error("{a} robot poses but {b} camera poses")]
    LengthMismatch { a: usize, b: usize },
    /// A pose has a NaN or infinite entry.
    #[error(
        "pose {index} (0-based) has a NaN or infinite entry: no estimate can use it (remove the \
         pose or fix the value)"
    )]
    NonFinite { index: usize },
    /// A translation component beyond ±[`MAX_TRANSLATION`]: a wrong unit or a corrupt value.
    /// (Such a value overflowed the squares of the normal equations: a loop misfit of `inf`.)
    #[error(
        "pose {index} (0-based): the {stream} translation component {value:e} is beyond \
         ±{MAX_TRANSLATION:e} (in the poses' length unit; no robot cell is that large: a wrong \
         unit or a corrupt value), and would swamp or overflow the translation estimates"
    )]
    TranslationOutOfRange {
        index: usize,
        /// `"robot"` or `"camera"`.
        stream: &'static str,
        value: f64,
    },
    /// A pose's rotation is not a rotation: a quaternion far from unit norm (an `Iso3` built
    /// unchecked), or a matrix that is not orthonormal with determinant +1.
    #[error("pose {index} (0-based): {reason}")]
    NotARotation { index: usize, reason: String },
    /// The rotations do not determine the solution.
    #[error("degenerate motions: {0}")]
    Degenerate(String),
    /// An option is out of its range.
    #[error("invalid option: {0}")]
    InvalidOption(String),
    /// A computation failed numerically (a residual or its Jacobian not finite).
    #[error("numerical failure: {0}")]
    Numerical(String),
}

/// Largest accepted translation component, in the poses' length unit (a million kilometres
/// in metres, a thousand in millimetres): any robot cell is far smaller, and beyond it a value
/// is a wrong unit or a corrupt file. Rounding is still far below a micrometre at this size,
/// and the sums of squares of the normal equations cannot overflow.
pub const MAX_TRANSLATION: f64 = 1e9;

/// Largest accepted `|‖q‖ − 1|` of a pose's quaternion: nalgebra keeps unit quaternions
/// normalised to rounding, so anything worse was built unchecked.
const QUATERNION_NORM_TOLERANCE: f64 = 1e-6;

/// The pose `index` of a list from a homogeneous 4×4 matrix (rows as written, any length unit),
/// checked: finite, last row `[0 0 0 1]`, the rotation block orthonormal with determinant +1
/// (to [`pose::ROTATION_TOLERANCE`]).
///
/// ```
/// use armcal_geometry::Matrix4;
/// let mut m = Matrix4::identity();
/// assert!(armcal_handeye::pose_from_matrix(&m, 0).is_ok());
/// m[(0, 1)] = 0.1; // shear: not a rotation
/// let err = armcal_handeye::pose_from_matrix(&m, 3).unwrap_err();
/// assert!(err.to_string().starts_with("pose 3 (0-based): not a rotation matrix"));
/// ```
pub fn pose_from_matrix(m: &Matrix4<f64>, index: usize) -> Result<Iso3, HandEyeError> {
    if m.iter().any(|v| !v.is_finite()) {
        return Err(HandEyeError::NonFinite { index });
    }
    pose::from_matrix(m).map_err(|e| HandEyeError::NotARotation {
        index,
        reason: e.to_string(),
    })
}

/// A pose from a 3×3 rotation matrix and a translation, checked like [`pose_from_matrix`].
pub fn pose_from_parts(
    rotation: &Matrix3<f64>,
    translation: &Vector3<f64>,
    index: usize,
) -> Result<Iso3, HandEyeError> {
    let mut m = Matrix4::identity();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(rotation);
    m.fixed_view_mut::<3, 1>(0, 3).copy_from(translation);
    pose_from_matrix(&m, index)
}

/// Checks lengths, finiteness, the translations' range ([`MAX_TRANSLATION`]) and unit
/// quaternions.
pub(crate) fn check(
    method: &'static str,
    a: &[Iso3],
    b: &[Iso3],
    needed: usize,
) -> Result<(), HandEyeError> {
    if a.len() != b.len() {
        return Err(HandEyeError::LengthMismatch {
            a: a.len(),
            b: b.len(),
        });
    }
    if a.len() < needed {
        return Err(HandEyeError::TooFewPoses {
            method,
            needed,
            got: a.len(),
        });
    }
    let finite = |t: &Iso3| {
        t.translation
            .vector
            .iter()
            .chain(t.rotation.coords.iter())
            .all(|v| v.is_finite())
    };
    if let Some(index) = a.iter().zip(b).position(|(x, y)| !finite(x) || !finite(y)) {
        return Err(HandEyeError::NonFinite { index });
    }
    for (index, (x, y)) in a.iter().zip(b).enumerate() {
        for (stream, t) in [("robot", x), ("camera", y)] {
            if let Some(&value) = t
                .translation
                .vector
                .iter()
                .find(|v| v.abs() > MAX_TRANSLATION)
            {
                return Err(HandEyeError::TranslationOutOfRange {
                    index,
                    stream,
                    value,
                });
            }
        }
    }
    let off_unit = |t: &Iso3| (t.rotation.coords.norm() - 1.0).abs() > QUATERNION_NORM_TOLERANCE;
    if let Some(index) = a
        .iter()
        .zip(b)
        .position(|(x, y)| off_unit(x) || off_unit(y))
    {
        let norm = |t: &Iso3| t.rotation.coords.norm();
        return Err(HandEyeError::NotARotation {
            index,
            reason: format!(
                "the rotation quaternions have norms {:.9} (robot) and {:.9} (camera); expected 1 \
                 to {QUATERNION_NORM_TOLERANCE:.0e}",
                norm(&a[index]),
                norm(&b[index])
            ),
        });
    }
    Ok(())
}

/// The smallest accepted spread of the rotation axes (degrees): the RMS angle of the axes from
/// their principal direction, weighted by `sin²(θ/2)`. Below it the rotation about the common
/// axis and the translation along it are determined only through noise (an error of
/// `σ / sin(spread)`, 570× the noise at 0.1°), which is not an estimate.
pub const MIN_AXIS_SPREAD_DEG: f64 = 0.1;

/// Rotations all smaller than this (rad) carry no axis.
const MIN_ROTATION: f64 = 1e-6;

/// The rotations (of motions, or of poses relative to the first) must turn about at least two
/// axes: from the scatter `S = Σ v·vᵀ` of `v = sin(θ/2)·n` (the quaternions' vector parts,
/// sign-free in `v·vᵀ`) with eigenvalues `λ₁ ≥ λ₂ ≥ λ₃`, the spread is `atan(√(λ₂/λ₁))`.
/// O(1) memory.
pub(crate) fn check_axes(
    what: &str,
    rotations: impl Iterator<Item = UnitQuaternion<f64>>,
) -> Result<(), HandEyeError> {
    let mut scatter = Matrix3::zeros();
    let mut largest: f64 = 0.0;
    for q in rotations {
        let v = q.imag();
        scatter += v * v.transpose();
        largest = largest.max(q.angle());
    }
    if largest < MIN_ROTATION {
        return Err(HandEyeError::Degenerate(format!(
            "the {what} do not rotate (largest rotation {:.2e}°): the hand-eye rotation and \
             translation (X's, and Y's for AX = YB) are not determined; rotate the gripper about \
             at least two different axes",
            largest.to_degrees()
        )));
    }
    let eig = SymmetricEigen::new(scatter);
    let mut order = [0usize, 1, 2];
    order.sort_by(|i, j| eig.eigenvalues[*j].total_cmp(&eig.eigenvalues[*i]));
    let (l0, l1) = (eig.eigenvalues[order[0]], eig.eigenvalues[order[1]]);
    let spread = (l1.max(0.0) / l0).sqrt().atan().to_degrees();
    if spread < MIN_AXIS_SPREAD_DEG {
        let mut n = eig.eigenvectors.column(order[0]).into_owned();
        // A readable sign: the largest component positive.
        if n.iter()
            .fold(0.0f64, |m, v| if v.abs() > m.abs() { *v } else { m })
            < 0.0
        {
            n = -n;
        }
        return Err(HandEyeError::Degenerate(format!(
            "all {what} rotate about one axis, [{:.3}, {:.3}, {:.3}] in the robot poses' moving \
             frame (the gripper; the base for inverted, eye-to-hand poses), within {spread:.3}° \
             (need {MIN_AXIS_SPREAD_DEG}°): the rotation about it and the translation along it \
             are not determined, for X (the camera) and, in AX = YB, for Y about the same axis \
             as the first pose carries it; rotate the gripper about a second axis",
            n.x, n.y, n.z
        )));
    }
    Ok(())
}

/// The robot's rotations relative to its first pose, for [`check_axes`] on absolute poses.
pub(crate) fn relative_rotations(a: &[Iso3]) -> impl Iterator<Item = UnitQuaternion<f64>> + '_ {
    let first = a[0].rotation.inverse();
    a[1..].iter().map(move |t| first * t.rotation)
}

#[cfg(test)]
mod tests {
    use super::*;
    use armcal_geometry::Vector3;

    fn about(axis: Vector3<f64>, angle: f64) -> UnitQuaternion<f64> {
        UnitQuaternion::from_scaled_axis(axis.normalize() * angle)
    }

    #[test]
    fn axis_spread_separates_one_axis_from_two() {
        let z = Vector3::z();
        let one: Vec<_> = (1..10).map(|i| about(z, 0.2 * i as f64)).collect();
        let err = check_axes("motions", one.iter().copied()).unwrap_err();
        assert!(err.to_string().contains("one axis"), "{err}");
        // Tilted by 0.05°: still one axis for the purpose of calibration.
        let tilt = Vector3::new(0.05f64.to_radians().tan(), 0.0, 1.0);
        let mut nearly = one.clone();
        nearly.push(about(tilt, 0.5));
        assert!(check_axes("motions", nearly.iter().copied()).is_err());
        // One motion about x among nine about z determines everything.
        let mut two = one;
        two.push(about(Vector3::x(), 0.5));
        assert!(check_axes("motions", two.into_iter()).is_ok());
        let none = [UnitQuaternion::identity(); 4];
        let err = check_axes("motions", none.into_iter()).unwrap_err();
        assert!(err.to_string().contains("do not rotate"), "{err}");
    }

    #[test]
    fn one_axis_names_the_axis_and_what_it_leaves_free() {
        let axis = Vector3::new(0.0, 0.6, 0.8);
        let one: Vec<_> = (1..6).map(|i| about(-axis, 0.3 * i as f64)).collect();
        let err = check_axes("robot motions", one.into_iter()).unwrap_err();
        let text = err.to_string();
        for needle in [
            "all robot motions rotate about one axis, [0.000, 0.600, 0.800]",
            "the rotation about it and the translation along it are not determined",
            "for X (the camera)",
        ] {
            assert!(text.contains(needle), "{needle}: {text}");
        }
    }

    #[test]
    fn translations_beyond_the_range_are_rejected() {
        let (robot, mut camera, _, _) = testing::scene(5);
        camera[3].translation.vector.y = 1e297;
        let err = check("test", &robot, &camera, 3).unwrap_err();
        assert_eq!(
            err,
            HandEyeError::TranslationOutOfRange {
                index: 3,
                stream: "camera",
                value: 1e297
            }
        );
        let text = err.to_string();
        assert!(
            text.starts_with(
                "pose 3 (0-based): the camera translation component 1e297 is beyond ±1e9"
            ) && text.contains("a wrong unit or a corrupt value"),
            "{text}"
        );
        camera[3].translation.vector.y = 0.9e9;
        assert!(check("test", &robot, &camera, 3).is_ok());
    }

    #[test]
    fn unnormalised_quaternions_are_rejected() {
        let (robot, camera, _, _) = testing::scene(5);
        let mut bad = robot.clone();
        bad[2].rotation = UnitQuaternion::new_unchecked(bad[2].rotation.into_inner() * 1.1);
        let err = check("test", &bad, &camera, 3).unwrap_err();
        assert!(
            matches!(err, HandEyeError::NotARotation { index: 2, .. }),
            "{err}"
        );
    }

    #[test]
    fn matrices_must_be_rigid() {
        let mut m = Matrix4::identity();
        m[(0, 3)] = 0.5;
        assert!(pose_from_matrix(&m, 0).is_ok());
        m[(0, 0)] = -1.0; // a reflection
        assert!(matches!(
            pose_from_matrix(&m, 1),
            Err(HandEyeError::NotARotation { index: 1, .. })
        ));
        m[(0, 0)] = f64::NAN;
        assert_eq!(
            pose_from_matrix(&m, 2),
            Err(HandEyeError::NonFinite { index: 2 })
        );
        let r = Matrix3::identity() * 1.01; // scaled
        assert!(pose_from_parts(&r, &Vector3::zeros(), 0).is_err());
    }
}
