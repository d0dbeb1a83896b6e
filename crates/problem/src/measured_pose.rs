//! A measured rigid transform as a residual: the building block of the pose-loop constraints
//! (AX = XB, AX = YB, AXB = YCZ), which differ in what the data fix and which closed forms
//! apply, not in how a camera-measured pose is compared with the graph's prediction.

use armcal_geometry::{Iso3, Vector6, pose, se3};
use armcal_graph::{FrameId, GraphError, Sample, Values};
use nalgebra::DMatrix;

use crate::{Column, Linearization, Quantity, System};

/// The components of a measured pose's columns, in order: position (m), then a Hamilton
/// quaternion `w, x, y, z`.
pub const POSE_COMPONENTS: [&str; 7] = ["x", "y", "z", "qw", "qx", "qy", "qz"];

/// Largest accepted `|‖q‖ − 1|` of a measured quaternion: a logged pose is normalised to far
/// better than this, so anything worse is a wrong column, not rounding.
pub const QUATERNION_NORM_TOLERANCE: f64 = 1e-3;

/// The seven columns `<prefix>.x … <prefix>.qz` of a measured pose.
pub fn pose_columns(prefix: &str) -> Vec<Column> {
    POSE_COMPONENTS
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let quantity = if i < 3 {
                Quantity::Length
            } else {
                Quantity::Unitless
            };
            Column::new(format!("{prefix}.{c}"), quantity)
        })
        .collect()
}

/// A pose from its seven column values (`x, y, z` in metres, `qw, qx, qy, qz`), normalising
/// the quaternion; a quaternion whose norm is off by more than
/// [`QUATERNION_NORM_TOLERANCE`] is an error naming it.
///
/// ```
/// let t = armcal_problem::measured_pose::decode(&[0.1, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]).unwrap();
/// assert_eq!(t.translation.vector.x, 0.1);
/// assert!(armcal_problem::measured_pose::decode(&[0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0]).is_err());
/// ```
pub fn decode(values: &[f64]) -> Result<Iso3, String> {
    let [x, y, z, w, qx, qy, qz] = <[f64; 7]>::try_from(values)
        .map_err(|_| format!("expected 7 pose values, got {}", values.len()))?;
    let norm = (w * w + qx * qx + qy * qy + qz * qz).sqrt();
    if !norm.is_finite() || (norm - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
        return Err(format!(
            "the quaternion (qw, qx, qy, qz) = ({w}, {qx}, {qy}, {qz}) has norm {norm}, expected 1 \
             (Hamilton order, w first)"
        ));
    }
    pose::from_xyz_quat_wxyz([x, y, z], [w, qx, qy, qz]).map_err(|e| e.to_string())
}

/// The seven column values of a pose (the quaternion with `qw ≥ 0`).
pub fn encode(t: &Iso3) -> [f64; 7] {
    let p = t.translation.vector;
    let mut q = t.rotation.into_inner().coords; // (x, y, z, w)
    if q.w < 0.0 {
        q = -q;
    }
    [p.x, p.y, p.z, q.w, q.x, q.y, q.z]
}

/// `r = Log(measured⁻¹ · from_from_to)` in tangent order `[θ; ρ]`, with the rotation rows
/// scaled by `rotation_scale` (metres per radian: `σ_position / σ_rotation`, so that one
/// weighting σ serves all six rows), and its Jacobians through the graph.
///
/// With right perturbations the predicted transform moves as `T·Exp(M·ε)`, so
/// `∂r/∂ε = S·J_r⁻¹(r)·M` with `S = diag(rotation_scale·I₃, I₃)`.
#[allow(clippy::too_many_arguments)]
pub fn linearize(
    system: &System,
    values: &Values,
    sample: &Sample,
    from: FrameId,
    to: FrameId,
    measured: &Iso3,
    rotation_scale: f64,
    kinematics: bool,
) -> Result<Linearization, GraphError> {
    let path = system
        .graph
        .transform_jacobian(from, to, values, sample, kinematics)?;
    let r = se3::log(&(measured.inverse() * path.transform));
    let mut d = se3::right_jacobian_inverse(&r);
    for i in 0..3 {
        for j in 0..6 {
            d[(i, j)] *= rotation_scale;
        }
    }
    let d = DMatrix::from_column_slice(6, 6, d.as_slice());
    Ok(Linearization {
        residual: scaled(&r, rotation_scale).as_slice().to_vec(),
        unknowns: path
            .unknowns
            .iter()
            .map(|(id, m)| (*id, &d * DMatrix::from_column_slice(6, 6, m.as_slice())))
            .collect(),
        chains: path.chains.iter().map(|(id, m)| (*id, &d * m)).collect(),
    })
}

/// The residual of [`linearize`] alone, written to `out` (6 entries).
#[allow(clippy::too_many_arguments)]
pub fn residual(
    system: &System,
    values: &Values,
    sample: &Sample,
    from: FrameId,
    to: FrameId,
    measured: &Iso3,
    rotation_scale: f64,
    out: &mut [f64],
) -> Result<(), GraphError> {
    let predicted = system.graph.transform(from, to, values, sample)?;
    let r = scaled(&se3::log(&(measured.inverse() * predicted)), rotation_scale);
    out[..6].copy_from_slice(r.as_slice());
    Ok(())
}

fn scaled(r: &Vector6<f64>, rotation_scale: f64) -> Vector6<f64> {
    let mut r = *r;
    for i in 0..3 {
        r[i] *= rotation_scale;
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn encode_decode_round_trip() {
        let t = se3::exp(&Vector6::new(0.3, -2.9, 0.4, 0.1, -0.2, 0.3));
        let back = decode(&encode(&t)).unwrap();
        assert!((back.to_homogeneous() - t.to_homogeneous()).norm() < 1e-15);
        assert!(encode(&t)[3] >= 0.0);
    }

    #[test]
    fn bad_quaternions_are_named() {
        let e = decode(&[0.0, 0.0, 0.0, 0.9, 0.0, 0.0, 0.0]).unwrap_err();
        assert!(e.contains("norm 0.9"), "{e}");
        assert!(decode(&[0.0; 7]).is_err());
        assert!(decode(&[0.0; 6]).unwrap_err().contains("7 pose values"));
    }
}
