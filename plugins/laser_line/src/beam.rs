//! Where the beam meets the detector plane, and how that point moves with the laser pose.

use armcal_geometry::{Iso3, Matrix3, Vector3};
use nalgebra::{Matrix2x3, SMatrix, Vector2};

/// Below this `|cos|` of the incidence angle (89.94°) the hit is evaluated with the cosine
/// held at this value (keeping its sign): the residual stays finite and continuous on each
/// side of the plane, and `check` has already refused data that come anywhere near it.
pub const MIN_COS_INCIDENCE: f64 = 1e-3;

/// The beam's intersection with the detector plane `z = 0`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// `(u, v)`: the hit in the detector frame's x and y (m).
    pub uv: Vector2<f64>,
    /// `s`: the distance along the beam from the laser origin to the hit (m); negative when the
    /// detector plane is behind the laser origin.
    pub distance: f64,
    /// The angle between the beam line and the detector normal, in `[0, π/2]` (rad).
    pub incidence: f64,
    /// Whether `|cos(incidence)|` was below [`MIN_COS_INCIDENCE`] and held there.
    pub clamped: bool,
}

/// The hit of the beam of `detector_from_laser` (its origin `o` on the beam, its z axis `d`
/// the beam's direction, both in the detector frame) on the plane `z = 0`:
///
/// ```text
/// s = −o_z / d_z,   (u, v) = (o_x + s·d_x, o_y + s·d_y)          (LL-1)
/// ```
///
/// (equation labels of `docs/constraints/laser_line.md`).
///
/// The line is unoriented: a beam along `−z` of the laser frame, or a detector whose `z`
/// faces away from the laser, give the same hit.
///
/// ```
/// use armcal_geometry::{Iso3, UnitQuaternion, Vector3};
/// // A laser 0.4 m in front of the detector, its beam tilted 30° about the detector's x axis.
/// let tilt = 30f64.to_radians();
/// let detector_from_laser = Iso3::from_parts(
///     Vector3::new(0.001, 0.0, 0.4).into(),
///     UnitQuaternion::from_scaled_axis(Vector3::x() * (std::f64::consts::PI - tilt)),
/// );
/// let hit = armcal_laser_line::beam_hit(&detector_from_laser);
/// assert!((hit.uv.x - 0.001).abs() < 1e-15);
/// assert!((hit.uv.y + 0.4 * tilt.tan()).abs() < 1e-12);
/// assert!((hit.incidence - tilt).abs() < 1e-12);
/// assert!((hit.distance - 0.4 / tilt.cos()).abs() < 1e-12);
/// ```
pub fn beam_hit(detector_from_laser: &Iso3) -> Hit {
    beam_hit_with_jacobian(detector_from_laser).0
}

/// [`beam_hit`] with `∂(u, v)/∂[θ; ρ]` for the right perturbation
/// `detector_from_laser·Exp([θ; ρ])` (2 × 6, `docs/conventions.md`).
///
/// With `R` the rotation, `o' = o + R·ρ` and `d' = d − R·[e_z]×·θ` to first order, and
///
/// ```text
/// ∂(u, v)/∂o = H = [[1, 0, −d_x/d_z], [0, 1, −d_y/d_z]],   ∂(u, v)/∂d = s·H,
/// ```
///
/// so `∂(u, v)/∂[θ; ρ] = [−s·H·R·[e_z]× | H·R]`. Where the cosine is held (see
/// [`MIN_COS_INCIDENCE`]), `d_z` is a constant: `∂(u, v)/∂d = s·[I₂ | 0]`.
pub fn beam_hit_with_jacobian(detector_from_laser: &Iso3) -> (Hit, SMatrix<f64, 2, 6>) {
    let r: Matrix3<f64> = detector_from_laser
        .rotation
        .to_rotation_matrix()
        .into_inner();
    let o = detector_from_laser.translation.vector;
    let d: Vector3<f64> = r.column(2).into_owned();
    let clamped = d.z.abs() < MIN_COS_INCIDENCE;
    let dz = if !clamped {
        d.z
    } else if d.z >= 0.0 {
        MIN_COS_INCIDENCE
    } else {
        -MIN_COS_INCIDENCE
    };
    let s = -o.z / dz;
    let uv = Vector2::new(o.x + s * d.x, o.y + s * d.y);
    let h = Matrix2x3::new(1.0, 0.0, -d.x / dz, 0.0, 1.0, -d.y / dz);
    let d_uv_d_d = if clamped {
        Matrix2x3::new(s, 0.0, 0.0, 0.0, s, 0.0)
    } else {
        h * s
    };
    let d_d_d_theta = -r * Vector3::z().cross_matrix();
    let mut jacobian = SMatrix::<f64, 2, 6>::zeros();
    jacobian
        .fixed_view_mut::<2, 3>(0, 0)
        .copy_from(&(d_uv_d_d * d_d_d_theta));
    jacobian.fixed_view_mut::<2, 3>(0, 3).copy_from(&(h * r));
    let hit = Hit {
        uv,
        distance: s,
        incidence: d.z.abs().min(1.0).acos(),
        clamped,
    };
    (hit, jacobian)
}

#[cfg(test)]
mod tests {
    use super::*;
    use armcal_geometry::{Vector6, se3};

    fn numeric(t: &Iso3) -> SMatrix<f64, 2, 6> {
        let h = 1e-7;
        let mut j = SMatrix::<f64, 2, 6>::zeros();
        for k in 0..6 {
            let mut e = Vector6::zeros();
            e[k] = h;
            let plus = beam_hit(&se3::plus(t, &e)).uv;
            let minus = beam_hit(&se3::plus(t, &(-e))).uv;
            j.set_column(k, &((plus - minus) / (2.0 * h)));
        }
        j
    }

    #[test]
    fn jacobian_matches_central_differences_on_both_sides_and_when_held() {
        let poses = [
            // In front of the detector, beam towards it, tilted.
            se3::exp(&Vector6::new(2.9, 0.3, -0.4, 0.01, -0.02, 0.45)),
            // The beam along the laser's −z (an unoriented line): same formulas.
            se3::exp(&Vector6::new(0.2, -0.5, 1.0, -0.03, 0.01, 0.3)),
            // Behind the plane (s < 0).
            se3::exp(&Vector6::new(0.4, 0.1, 0.2, 0.0, 0.01, -0.2)),
            // Nearly grazing: |d_z| = cos(89.99°) < MIN_COS_INCIDENCE, held.
            Iso3::from_parts(
                Vector3::new(0.01, 0.02, 0.3).into(),
                nalgebra::UnitQuaternion::from_scaled_axis(
                    Vector3::x() * (std::f64::consts::FRAC_PI_2 - 1.7e-4),
                ),
            ),
        ];
        for (i, t) in poses.iter().enumerate() {
            let (hit, analytic) = beam_hit_with_jacobian(t);
            assert_eq!(hit.clamped, i == 3, "pose {i}");
            let numeric = numeric(t);
            let scale = numeric.abs().max().max(1.0);
            let err = (analytic - numeric).abs().max() / scale;
            assert!(err < 1e-6, "pose {i}: {err:e}\n{analytic}\n{numeric}");
        }
    }

    #[test]
    fn hit_lies_on_the_beam_and_in_the_plane() {
        let t = se3::exp(&Vector6::new(2.5, -0.7, 0.3, 0.02, 0.01, 0.5));
        let hit = beam_hit(&t);
        let d = t.rotation * Vector3::z();
        let p = t.translation.vector + d * hit.distance;
        assert!(p.z.abs() < 1e-15);
        assert!((p.xy() - hit.uv).norm() < 1e-15);
        assert!((hit.incidence - d.z.abs().acos()).abs() < 1e-15);
    }

    #[test]
    fn parallel_beam_gives_finite_values() {
        let t = Iso3::from_parts(
            Vector3::new(0.0, 0.0, 0.3).into(),
            nalgebra::UnitQuaternion::from_scaled_axis(Vector3::x() * std::f64::consts::FRAC_PI_2),
        );
        let (hit, j) = beam_hit_with_jacobian(&t);
        assert!(hit.clamped);
        assert!(hit.uv.iter().chain(j.iter()).all(|v| v.is_finite()));
        assert!((hit.incidence - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    }
}
