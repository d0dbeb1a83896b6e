//! `A·X = Y·B` from absolute poses.

use armcal_geometry::{Iso3, Matrix3, Vector3, so3};
use nalgebra::{SMatrix, SVector, SymmetricEigen, Translation3, UnitQuaternion};

use crate::{HandEyeError, check};

/// Shah (2013): the rotations satisfy `(I ⊗ R_A)·vec(R_X) = (R_Bᵀ ⊗ I)·vec(R_Y)` (Kronecker
/// product); the null vector of the stacked system gives both (up to a common scale), then the
/// translations solve `R_A·t_X − t_Y = R_Y·t_B − t_A` by least squares.
///
/// Returns `(X, Y)`.
pub fn shah(a: &[Iso3], b: &[Iso3]) -> Result<(Iso3, Iso3), HandEyeError> {
    check("shah", a, b, 3)?;
    let mut n = SMatrix::<f64, 18, 18>::zeros();
    for (pa, pb) in a.iter().zip(b) {
        let ra = pa.rotation.to_rotation_matrix().into_inner();
        let rb = pb.rotation.to_rotation_matrix().into_inner();
        let mut k = SMatrix::<f64, 9, 18>::zeros();
        // vec(R_A·R_X) = (I ⊗ R_A)·vec(R_X); vec(R_Y·R_B) = (R_Bᵀ ⊗ I)·vec(R_Y) (column-major vec).
        k.fixed_view_mut::<9, 9>(0, 0)
            .copy_from(&Matrix3::identity().kronecker(&ra));
        k.fixed_view_mut::<9, 9>(0, 9)
            .copy_from(&(-rb.transpose().kronecker(&Matrix3::identity())));
        n += k.transpose() * k;
    }
    let eig = SymmetricEigen::new(n);
    let mut order: Vec<usize> = (0..18).collect();
    order.sort_by(|i, j| eig.eigenvalues[*i].total_cmp(&eig.eigenvalues[*j]));
    let scale = eig.eigenvalues[order[17]].max(1e-300);
    if eig.eigenvalues[order[1]] < 1e-9 * scale {
        return Err(HandEyeError::Degenerate(
            "the rotations do not determine X and Y (all about one axis, or too few distinct poses)".into(),
        ));
    }
    let v: SVector<f64, 18> = eig.eigenvectors.column(order[0]).into_owned();
    let rx = Matrix3::from_column_slice(&v.as_slice()[0..9]);
    let ry = Matrix3::from_column_slice(&v.as_slice()[9..18]);
    // Common scale and sign: a rotation has determinant +1.
    let alpha = rx.determinant().signum() / rx.determinant().abs().cbrt();
    let project = |m: Matrix3<f64>| {
        so3::project_to_rotation(&(m * alpha))
            .ok_or_else(|| HandEyeError::Degenerate("rotation estimate has rank < 2".into()))
    };
    let (rx, ry) = (project(rx)?.into_inner(), project(ry)?.into_inner());
    let mut m = SMatrix::<f64, 6, 6>::zeros();
    let mut rhs = SVector::<f64, 6>::zeros();
    for (pa, pb) in a.iter().zip(b) {
        let ra = pa.rotation.to_rotation_matrix().into_inner();
        let mut c = SMatrix::<f64, 3, 6>::zeros();
        c.fixed_view_mut::<3, 3>(0, 0).copy_from(&ra);
        c.fixed_view_mut::<3, 3>(0, 3)
            .copy_from(&(-Matrix3::identity()));
        let d = ry * pb.translation.vector - pa.translation.vector;
        m += c.transpose() * c;
        rhs += c.transpose() * d;
    }
    let t = m
        .cholesky()
        .map(|c| c.solve(&rhs))
        .ok_or_else(|| HandEyeError::Degenerate("the translations are not determined".into()))?;
    let pose = |r: &Matrix3<f64>, t: Vector3<f64>| {
        Iso3::from_parts(Translation3::from(t), UnitQuaternion::from_matrix(r))
    };
    Ok((
        pose(&rx, t.fixed_rows::<3>(0).into()),
        pose(&ry, t.fixed_rows::<3>(3).into()),
    ))
}
