//! Unit directions (the sphere S²): angles, minimal rotations and a tangent basis.

use nalgebra::{Matrix3x2, Unit, UnitQuaternion, Vector2, Vector3};

use crate::GeometryError;

/// A unit direction in R³.
pub type Direction = Unit<Vector3<f64>>;

/// Normalises a vector into a direction, refusing (near) zero vectors and non-finite entries.
pub fn direction(v: &Vector3<f64>) -> Result<Direction, GeometryError> {
    if let Some(bad) = v.iter().find(|x| !x.is_finite()) {
        return Err(GeometryError::NonFinite(*bad));
    }
    let n = v.norm();
    if n < 1e-12 {
        return Err(GeometryError::ZeroDirection(n));
    }
    Ok(Unit::new_unchecked(v / n))
}

/// The angle between two directions in [0, π], accurate for small and large angles.
pub fn angle(a: &Direction, b: &Direction) -> f64 {
    a.cross(b).norm().atan2(a.dot(b))
}

/// The smallest rotation taking direction `from` onto `to` (for antipodal directions, a
/// half-turn about an axis perpendicular to `from`).
pub fn minimal_rotation(from: &Direction, to: &Direction) -> UnitQuaternion<f64> {
    UnitQuaternion::rotation_between_axis(from, to).unwrap_or_else(|| {
        let perp = tangent_basis(from).column(0).into_owned();
        UnitQuaternion::from_axis_angle(&Unit::new_normalize(perp), std::f64::consts::PI)
    })
}

/// An orthonormal basis `[b1 b2]` of the plane perpendicular to `d`, continuous away from
/// `d = ±e_x`.
pub fn tangent_basis(d: &Direction) -> Matrix3x2<f64> {
    let helper = if d.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let b1 = d.cross(&helper).normalize();
    let b2 = d.cross(&b1);
    Matrix3x2::from_columns(&[b1, b2])
}

/// `d ⊞ δ`: rotates `d` by the tangent vector `B(d)·δ` (δ ∈ R²).
pub fn plus(d: &Direction, delta: &Vector2<f64>) -> Direction {
    let w = tangent_basis(d) * delta;
    // w ⟂ d, so ‖d × w‖ = ‖w‖: a rotation by ‖w‖ that tips d towards w.
    Unit::new_normalize(UnitQuaternion::from_scaled_axis(d.cross(&w)) * d.into_inner())
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn dir() -> impl Strategy<Value = Direction> {
        (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64)
            .prop_filter("nonzero", |(x, y, z)| x * x + y * y + z * z > 1e-3)
            .prop_map(|(x, y, z)| Unit::new_normalize(Vector3::new(x, y, z)))
    }

    proptest! {
        #[test]
        fn minimal_rotation_maps_from_onto_to(a in dir(), b in dir()) {
            let q = minimal_rotation(&a, &b);
            prop_assert!((q * a.into_inner() - b.into_inner()).norm() < 1e-9);
            prop_assert!((q.angle() - angle(&a, &b)).abs() < 1e-9);
        }

        #[test]
        fn tangent_basis_is_orthonormal(a in dir()) {
            let b = tangent_basis(&a);
            prop_assert!((b.transpose() * b - nalgebra::Matrix2::identity()).norm() < 1e-12);
            prop_assert!((b.transpose() * a.into_inner()).norm() < 1e-12);
        }

        #[test]
        fn plus_moves_by_the_tangent_length(a in dir(), x in -0.5..0.5f64, y in -0.5..0.5f64) {
            let delta = Vector2::new(x, y);
            let moved = plus(&a, &delta);
            prop_assert!((angle(&a, &moved) - delta.norm()).abs() < 1e-9);
        }
    }

    #[test]
    fn zero_direction_is_an_error() {
        assert!(matches!(
            direction(&Vector3::zeros()),
            Err(GeometryError::ZeroDirection(_))
        ));
        assert!(matches!(
            direction(&Vector3::new(f64::NAN, 0.0, 1.0)),
            Err(GeometryError::NonFinite(_))
        ));
    }
}
