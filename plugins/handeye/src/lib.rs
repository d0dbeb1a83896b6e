//! Closed-form hand-eye calibration from pose pairs.
//!
//! - [`axxb`]: `A·X = X·B` from relative motions (Tsai–Lenz 1989, Park–Martin 1994, Daniilidis
//!   1999): `A` the gripper's motion, `B` the camera's, `X` the camera in the gripper.
//! - [`axyb`]: `A·X = Y·B` from absolute poses (Shah 2013, Kronecker product).
//!
//! Every method holds O(1) memory beyond its input: motions are consecutive pairs and the
//! linear systems are accumulated as normal equations.

pub mod axxb;
pub mod axyb;
mod plugin;
pub mod testing;

pub use plugin::HandEyePlugin;

use armcal_geometry::Iso3;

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
    #[error("pose {index} (0-based) is not finite")]
    NonFinite { index: usize },
    /// The rotations do not determine the solution.
    #[error("degenerate motions: {0}")]
    Degenerate(String),
}

/// Checks lengths and finiteness.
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
    Ok(())
}
