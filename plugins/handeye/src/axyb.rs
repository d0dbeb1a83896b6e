//! `A·X = Y·B` from absolute poses.
//!
//! Both methods need at least three poses whose rotations relative to the first turn about at
//! least two axes; with one axis the rotation about it and the translation along it are not
//! determined, and they say so ([`HandEyeError::Degenerate`]).

use armcal_geometry::{Iso3, Matrix3, Vector3, so3};
use nalgebra::{Rotation3, SMatrix, SVector, Translation3, UnitQuaternion};

use crate::{HandEyeError, check, check_axes, relative_rotations};

type Matrix9 = SMatrix<f64, 9, 9>;

/// `Σ R_Bᵀ ⊗ R_Aᵀ` over the stops: the off-diagonal block of Shah's 18×18 normal matrix
/// `Σ Kᵀ·K`, `K = [I ⊗ R_A, −R_Bᵀ ⊗ I]` (its diagonal blocks are `N·I₉` because
/// `(I ⊗ R_A)ᵀ(I ⊗ R_A) = I₉`).
fn add_kronecker(m: &mut Matrix9, ra: &Matrix3<f64>, rb: &Matrix3<f64>) {
    // Block (j, l) of R_Bᵀ ⊗ R_Aᵀ is R_B[l, j]·R_Aᵀ.
    let ra_t = ra.transpose();
    for j in 0..3 {
        for l in 0..3 {
            let mut block = m.fixed_view_mut::<3, 3>(3 * j, 3 * l);
            block += ra_t * rb[(l, j)];
        }
    }
}

/// The common scale and sign of a null vector's two halves: `det R_X = +1`.
fn rotations_from_null_vector(
    x: &SVector<f64, 9>,
    y: &SVector<f64, 9>,
) -> Result<(Matrix3<f64>, Matrix3<f64>), HandEyeError> {
    let rx = Matrix3::from_column_slice(x.as_slice());
    let ry = Matrix3::from_column_slice(y.as_slice());
    let det = rx.determinant();
    if det.is_nan() || det.abs() <= 1e-300 {
        return Err(HandEyeError::Degenerate(
            "the rotation estimate is singular".into(),
        ));
    }
    let alpha = det.signum() / det.abs().cbrt();
    let project = |m: Matrix3<f64>| {
        so3::project_to_rotation(&(m * alpha))
            .map(|r| r.into_inner())
            .ok_or_else(|| HandEyeError::Degenerate("rotation estimate has rank < 2".into()))
    };
    Ok((project(rx)?, project(ry)?))
}

fn pose(r: &Matrix3<f64>, t: Vector3<f64>) -> Iso3 {
    // `r` is a rotation already (projected): no iterative `from_matrix`.
    Iso3::from_parts(
        Translation3::from(t),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r)),
    )
}

/// Shah on `n` pairs given by index (no checks), for [`shah`] and the ML start. One pass over
/// the data: the translation system's right-hand side needs `Σ R_Aᵀ·R_Y·t_B`, which is
/// `(Σ t_Bᵀ ⊗ R_Aᵀ)·vec(R_Y)`, so it is accumulated before `R_Y` is known.
pub(crate) fn shah_core(
    n: usize,
    pair: impl Fn(usize) -> (Iso3, Iso3),
) -> Result<(Iso3, Iso3), HandEyeError> {
    let mut kron = Matrix9::zeros();
    let mut tb_ra = SMatrix::<f64, 3, 9>::zeros(); // Σ t_Bᵀ ⊗ R_Aᵀ
    let mut sum_ra = Matrix3::zeros();
    let mut ra_ta = Vector3::zeros(); // Σ R_Aᵀ·t_A
    let mut sum_ta = Vector3::zeros();
    let mut sum_tb = Vector3::zeros();
    for i in 0..n {
        let (pa, pb) = pair(i);
        let ra = pa.rotation.to_rotation_matrix().into_inner();
        let rb = pb.rotation.to_rotation_matrix().into_inner();
        add_kronecker(&mut kron, &ra, &rb);
        let (ta, tb) = (pa.translation.vector, pb.translation.vector);
        let ra_t = ra.transpose();
        for j in 0..3 {
            let mut block = tb_ra.fixed_view_mut::<3, 3>(0, 3 * j);
            block += ra_t * tb[j];
        }
        sum_ra += ra;
        ra_ta += ra_t * ta;
        sum_ta += ta;
        sum_tb += tb;
    }
    // The 18×18 matrix [[N·I, −M], [−Mᵀ, N·I]] has the null vector [x; y] iff M·y = N·x and
    // Mᵀ·x = N·y: x, y are the top singular vectors of the 9×9 M (σ₁ = N without noise).
    let m = kron;
    let svd = m.svd(true, true);
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Err(HandEyeError::Numerical(
            "the SVD of Shah's Kronecker sum returned no singular vectors".into(),
        ));
    };
    let s = &svd.singular_values;
    let mut order = [0usize, 1, 2, 3, 4, 5, 6, 7, 8];
    order.sort_by(|i, j| s[*j].total_cmp(&s[*i]));
    // The second eigenvalue of the 18×18 matrix, N − σ₂, against its largest, N + σ₁.
    let nf = n as f64;
    if nf - s[order[1]] < 1e-9 * (nf + s[order[0]]) {
        return Err(HandEyeError::Degenerate(
            "the rotations do not determine X and Y (all about one axis, or too few distinct poses)".into(),
        ));
    }
    let x: SVector<f64, 9> = u.column(order[0]).into_owned();
    let y: SVector<f64, 9> = v_t.row(order[0]).transpose();
    let (rx, ry) = rotations_from_null_vector(&x, &y)?;
    // The translations: [R_A, −I]·[t_X; t_Y] = R_Y·t_B − t_A by least squares; the normal
    // matrix is [[N·I, −Σ R_Aᵀ], [−Σ R_A, N·I]], the right-hand side
    // [Σ R_Aᵀ(R_Y·t_B − t_A); −Σ (R_Y·t_B − t_A)].
    let vec_ry = SVector::<f64, 9>::from_column_slice(ry.as_slice());
    let mut normal = SMatrix::<f64, 6, 6>::identity() * nf;
    normal
        .fixed_view_mut::<3, 3>(0, 3)
        .copy_from(&-sum_ra.transpose());
    normal.fixed_view_mut::<3, 3>(3, 0).copy_from(&-sum_ra);
    let mut rhs = SVector::<f64, 6>::zeros();
    rhs.fixed_rows_mut::<3>(0)
        .copy_from(&(tb_ra * vec_ry - ra_ta));
    rhs.fixed_rows_mut::<3>(3)
        .copy_from(&(sum_ta - ry * sum_tb));
    let t = normal
        .cholesky()
        .map(|c| c.solve(&rhs))
        .ok_or_else(|| HandEyeError::Degenerate("the translations are not determined".into()))?;
    Ok((
        pose(&rx, t.fixed_rows::<3>(0).into()),
        pose(&ry, t.fixed_rows::<3>(3).into()),
    ))
}

/// Shah (2013), "Solving the robot-world/hand-eye calibration problem using the Kronecker
/// product": the rotations satisfy `(I ⊗ R_A)·vec(R_X) = (R_Bᵀ ⊗ I)·vec(R_Y)` (eq. 12,
/// column-major vec); the null vector of the stacked system gives both up to a common scale,
/// fixed by `det R_X = 1`, then each is projected onto SO(3) and the translations solve
/// `R_A·t_X − t_Y = R_Y·t_B − t_A` (eq. 14) by least squares.
///
/// The 18×18 normal matrix `Σ Kᵀ·K` is `[[N·I, −M], [−Mᵀ, N·I]]` with `M = Σ R_Bᵀ ⊗ R_Aᵀ`, so
/// the null vector is the top singular-vector pair of the 9×9 `M`: O(N) time, O(1) memory.
///
/// Returns `(X, Y)`.
///
/// ```
/// use armcal_handeye::{axyb, testing};
/// let (robot, camera, x, y) = testing::scene(10);
/// // A·X·B = Y, i.e. A·X = Y·B⁻¹.
/// let b: Vec<_> = camera.iter().map(|b| b.inverse()).collect();
/// let (ex, ey) = axyb::shah(&robot, &b).unwrap();
/// assert!((ex.rotation.inverse() * x.rotation).angle() < 1e-9);
/// assert!((ey.translation.vector - y.translation.vector).norm() < 1e-9);
/// ```
pub fn shah(a: &[Iso3], b: &[Iso3]) -> Result<(Iso3, Iso3), HandEyeError> {
    check("shah", a, b, 3)?;
    check_axes(
        "robot rotations relative to the first pose",
        relative_rotations(a),
    )?;
    shah_core(a.len(), |i| (a[i], b[i]))
}

/// Li, Wang & Wu (2010), "Simultaneous robot-world and hand-eye calibration using
/// dual-quaternions and Kronecker product", the Kronecker-product method (the one OpenCV's
/// `CALIB_ROBOT_WORLD_HAND_EYE_LI` implements): rotations and translations in one linear
/// system of 12 equations per pose in the 24 unknowns `u = [vec R_X; vec R_Y; t_X; t_Y]`,
///
/// ```text
/// [ I ⊗ R_A   −R_Bᵀ ⊗ I    0     0 ] u = [  0   ]
/// [    0      −t_Bᵀ ⊗ I   R_A   −I ]     [ −t_A ]
/// ```
///
/// (`R_A·R_X = R_Y·R_B` and `R_A·t_X + t_A = R_Y·t_B + t_Y`), solved by least squares: the
/// translation rows make it inhomogeneous, so the scale of the rotations is fixed by the data.
/// `R_X`, `R_Y` are then projected onto SO(3) and the translations kept as solved, as in the
/// paper. The normal equations are accumulated as a 24×24 matrix from O(1) block sums per
/// pose: O(N) time, O(1) memory.
///
/// The least squares weighs a translation row against a rotation row by the length unit: the
/// method is not invariant to it. `li` measures translations in units of the data's RMS
/// translation, so that its result does not depend on the unit the poses were written in;
/// [`li_scaled`] takes the unit explicitly (OpenCV's implementation uses its input's unit).
///
/// Less accurate with noise than [`shah`]: the unconstrained rotation entries absorb noise
/// and bias the translations, which therefore do not improve with more poses (the peers' table
/// in `docs/performance.md`).
///
/// Returns `(X, Y)` with `A·X = Y·B`.
///
/// ```
/// use armcal_handeye::{axyb, testing};
/// let (robot, camera, x, y) = testing::scene(10);
/// let b: Vec<_> = camera.iter().map(|b| b.inverse()).collect();
/// let (ex, ey) = axyb::li(&robot, &b).unwrap();
/// assert!((ex.rotation.inverse() * x.rotation).angle() < 1e-9);
/// assert!((ey.translation.vector - y.translation.vector).norm() < 1e-9);
/// ```
pub fn li(a: &[Iso3], b: &[Iso3]) -> Result<(Iso3, Iso3), HandEyeError> {
    check("li", a, b, 3)?;
    let mean_square = a
        .iter()
        .chain(b)
        .map(|t| t.translation.vector.norm_squared())
        .sum::<f64>()
        / (2 * a.len()) as f64;
    li_scaled(
        a,
        b,
        if mean_square > 0.0 {
            mean_square.sqrt()
        } else {
            1.0
        },
    )
}

/// [`li`] with the translation rows in units of `length` (m): `li_scaled(a, b, 1e-3)` is
/// OpenCV's `calibrateRobotWorldHandEye(…, CALIB_ROBOT_WORLD_HAND_EYE_LI)` on data in
/// millimetres (the same numbers to rounding, with noise too: `benches/peers/compare.py`).
pub fn li_scaled(a: &[Iso3], b: &[Iso3], length: f64) -> Result<(Iso3, Iso3), HandEyeError> {
    check("li", a, b, 3)?;
    if !(length.is_finite() && length > 0.0) {
        return Err(HandEyeError::InvalidOption(format!(
            "the length unit of Li's translation rows must be positive and finite, got {length}"
        )));
    }
    check_axes(
        "robot rotations relative to the first pose",
        relative_rotations(a),
    )?;
    let n = a.len();
    let nf = n as f64;
    let scale = length;
    let mut kron = Matrix9::zeros();
    let mut tbb = Matrix3::zeros(); // Σ t_B·t_Bᵀ
    let mut tb_ra = SMatrix::<f64, 9, 3>::zeros(); // Σ t_B ⊗ R_A
    let mut sum_tb = Vector3::zeros();
    let mut sum_ra = Matrix3::zeros();
    let mut rhs = SVector::<f64, 24>::zeros();
    for (pa, pb) in a.iter().zip(b) {
        let ra = pa.rotation.to_rotation_matrix().into_inner();
        add_kronecker(
            &mut kron,
            &ra,
            &pb.rotation.to_rotation_matrix().into_inner(),
        );
        let ta = pa.translation.vector / scale;
        let tb = pb.translation.vector / scale;
        tbb += tb * tb.transpose();
        for j in 0..3 {
            let mut block = tb_ra.fixed_view_mut::<3, 3>(3 * j, 0);
            block += ra * tb[j];
            let mut r = rhs.fixed_rows_mut::<3>(9 + 3 * j);
            r += ta * tb[j]; // vec(t_A·t_Bᵀ) = t_B ⊗ t_A
        }
        sum_tb += tb;
        sum_ra += ra;
        let mut r = rhs.fixed_rows_mut::<3>(18);
        r -= ra.transpose() * ta;
        let mut r = rhs.fixed_rows_mut::<3>(21);
        r += ta;
    }
    // Σ Kᵀ·K block by block (x = 0..9, y = 9..18, t_X = 18..21, t_Y = 21..24).
    let m = kron;
    let mut normal = SMatrix::<f64, 24, 24>::identity() * nf;
    normal.fixed_view_mut::<9, 9>(0, 9).copy_from(&-m);
    normal
        .fixed_view_mut::<9, 9>(9, 0)
        .copy_from(&-m.transpose());
    for j in 0..3 {
        for k in 0..3 {
            let mut block = normal.fixed_view_mut::<3, 3>(9 + 3 * j, 9 + 3 * k);
            block += Matrix3::identity() * tbb[(j, k)];
        }
        let e = Matrix3::identity() * sum_tb[j];
        normal.fixed_view_mut::<3, 3>(9 + 3 * j, 21).copy_from(&e);
        normal.fixed_view_mut::<3, 3>(21, 9 + 3 * j).copy_from(&e);
    }
    normal.fixed_view_mut::<9, 3>(9, 18).copy_from(&-tb_ra);
    normal
        .fixed_view_mut::<3, 9>(18, 9)
        .copy_from(&-tb_ra.transpose());
    normal
        .fixed_view_mut::<3, 3>(18, 21)
        .copy_from(&-sum_ra.transpose());
    normal.fixed_view_mut::<3, 3>(21, 18).copy_from(&-sum_ra);
    let chol = normal.cholesky().ok_or_else(|| {
        HandEyeError::Degenerate(
            "Li's linear system is singular: X and Y are not determined".into(),
        )
    })?;
    // The Cholesky factor's diagonal bounds the conditioning: a tiny pivot is a direction
    // the data do not constrain.
    let l = chol.l_dirty();
    let (lo, hi) = (0..24).fold((f64::INFINITY, 0.0f64), |(lo, hi), k| {
        (lo.min(l[(k, k)]), hi.max(l[(k, k)]))
    });
    if lo < 1e-7 * hi {
        return Err(HandEyeError::Degenerate(format!(
            "Li's linear system is near-singular (pivot ratio {:.1e}): X and Y are not determined",
            lo / hi
        )));
    }
    let u = chol.solve(&rhs);
    let (rx, ry) = rotations_from_null_vector(
        &u.fixed_rows::<9>(0).into_owned(),
        &u.fixed_rows::<9>(9).into_owned(),
    )?;
    Ok((
        pose(&rx, u.fixed_rows::<3>(18) * scale),
        pose(&ry, u.fixed_rows::<3>(21) * scale),
    ))
}
