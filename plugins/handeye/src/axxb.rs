//! `A·X = X·B` from relative motions.
//!
//! From robot poses `A_i` (gripper in base) and camera measurements `B_i` (target in camera)
//! with the target fixed in the base, consecutive motions satisfy
//! `(A_{i+1}⁻¹·A_i)·X = X·(B_{i+1}·B_i⁻¹)` with `X` the camera in the gripper.

use armcal_geometry::{Iso3, Matrix3, Vector3, skew, so3};
use nalgebra::{Matrix4, SMatrix, SymmetricEigen, Translation3, UnitQuaternion, Vector4};

use crate::{HandEyeError, check, check_axes};

/// A motion pair `(A, B)` with `A·X = X·B`.
pub type Motion = (Iso3, Iso3);

/// Consecutive motions from absolute poses (N − 1 of them: O(N), not OpenCV's N(N−1)/2).
pub fn motions(robot: &[Iso3], camera: &[Iso3]) -> Vec<Motion> {
    robot
        .windows(2)
        .zip(camera.windows(2))
        .map(|(a, b)| (a[1].inverse() * a[0], b[1] * b[0].inverse()))
        .collect()
}

fn prepare(
    method: &'static str,
    robot: &[Iso3],
    camera: &[Iso3],
) -> Result<Vec<Motion>, HandEyeError> {
    check(method, robot, camera, 3)?;
    let m = motions(robot, camera);
    check_axes("robot motions", m.iter().map(|(a, _)| a.rotation))?;
    Ok(m)
}

/// The translation given the rotation: `(R_A − I)·t_X = R_X·t_B − t_A`, least squares.
fn translation(motions: &[Motion], r_x: &Matrix3<f64>) -> Result<Vector3<f64>, HandEyeError> {
    let mut n = Matrix3::zeros();
    let mut rhs = Vector3::zeros();
    for (a, b) in motions {
        let c = a.rotation.to_rotation_matrix().into_inner() - Matrix3::identity();
        let d = r_x * b.translation.vector - a.translation.vector;
        n += c.transpose() * c;
        rhs += c.transpose() * d;
    }
    n.cholesky()
        .map(|c| c.solve(&rhs))
        .ok_or_else(|| HandEyeError::Degenerate("the translation is not determined".into()))
}

fn pose(r: &Matrix3<f64>, t: Vector3<f64>) -> Iso3 {
    let rotation = so3::project_to_rotation(r).expect("a rotation-like matrix");
    Iso3::from_parts(
        Translation3::from(t),
        UnitQuaternion::from_rotation_matrix(&rotation),
    )
}

/// Park & Martin (1994): `R_X` maximises `Σ α_iᵀ·R_X·β_i` for the rotation vectors
/// `α = Log(R_A)`, `β = Log(R_B)` (orthogonal Procrustes on `M = Σ β·αᵀ`).
pub fn park(robot: &[Iso3], camera: &[Iso3]) -> Result<Iso3, HandEyeError> {
    let motions = prepare("park", robot, camera)?;
    let mut m = Matrix3::zeros();
    for (a, b) in &motions {
        m += b.rotation.scaled_axis() * a.rotation.scaled_axis().transpose();
    }
    let r = so3::project_to_rotation(&m.transpose())
        .ok_or_else(|| HandEyeError::Degenerate("the rotation axes do not span space".into()))?
        .into_inner();
    Ok(pose(&r, translation(&motions, &r)?))
}

/// Tsai & Lenz (1989): with the modified Rodrigues vectors `P = 2·sin(θ/2)·axis`,
/// `[P_A + P_B]×·P'_X = P_B − P_A`, then `P_X = 2·P'_X/√(1 + ‖P'_X‖²)`.
pub fn tsai(robot: &[Iso3], camera: &[Iso3]) -> Result<Iso3, HandEyeError> {
    let motions = prepare("tsai", robot, camera)?;
    let rodrigues = |q: &UnitQuaternion<f64>| {
        let q = if q.w < 0.0 {
            -q.into_inner()
        } else {
            q.into_inner()
        };
        q.imag() * 2.0
    };
    let mut n = Matrix3::zeros();
    let mut rhs = Vector3::zeros();
    for (a, b) in &motions {
        let (pa, pb) = (rodrigues(&a.rotation), rodrigues(&b.rotation));
        let s = skew(&(pa + pb));
        n += s.transpose() * s;
        rhs += s.transpose() * (pb - pa);
    }
    let p_prime = n
        .cholesky()
        .map(|c| c.solve(&rhs))
        .ok_or_else(|| HandEyeError::Degenerate("rotation not determined".into()))?;
    let p = p_prime * (2.0 / (1.0 + p_prime.norm_squared()).sqrt());
    let p2 = p.norm_squared();
    let r = Matrix3::identity() * (1.0 - p2 / 2.0)
        + (p * p.transpose() + skew(&p) * (4.0 - p2).sqrt()) * 0.5;
    Ok(pose(&r, translation(&motions, &r)?))
}

/// The matrix `L(q)` with `L(q)·p = q ⊗ p` for quaternions stored `[w, x, y, z]`.
fn left(q: &Vector4<f64>) -> Matrix4<f64> {
    let (w, x, y, z) = (q[0], q[1], q[2], q[3]);
    Matrix4::new(w, -x, -y, -z, x, w, -z, y, y, z, w, -x, z, -y, x, w)
}

/// The matrix `R(q)` with `R(q)·p = p ⊗ q`.
fn right(q: &Vector4<f64>) -> Matrix4<f64> {
    let (w, x, y, z) = (q[0], q[1], q[2], q[3]);
    Matrix4::new(w, -x, -y, -z, x, w, z, -y, y, -z, w, x, z, y, -x, w)
}

/// A pose as a unit dual quaternion `(q, q')` with `q' = ½·t ⊗ q`.
fn dual(t: &Iso3) -> (Vector4<f64>, Vector4<f64>) {
    let q = t.rotation.into_inner();
    let q = Vector4::new(q.w, q.i, q.j, q.k);
    let tq = Vector4::new(
        0.0,
        t.translation.vector.x,
        t.translation.vector.y,
        t.translation.vector.z,
    );
    (q, left(&tq) * q * 0.5)
}

/// Daniilidis (1999): the dual-quaternion equation `a ⊗ x = x ⊗ b` is linear in `x`; its null
/// space is two-dimensional and the unit-dual-quaternion constraint fixes the combination.
///
/// The two sides of each motion must use the same quaternion sign. The paper's test (equal
/// rotation angles, so scalar parts of the same sign) is unreliable when a motion turns by
/// nearly 180° (scalar parts within the noise of 0; one wrong sign turned X by 180° on 2 of
/// the peers' 100 noisy scenes): such motions take their sign from a first estimate made
/// without them, `q_A·(q_X ⊗ q_B ⊗ q_X*) > 0`.
pub fn daniilidis(robot: &[Iso3], camera: &[Iso3]) -> Result<Iso3, HandEyeError> {
    let motions = prepare("daniilidis", robot, camera)?;
    // |w| = |cos(θ/2)| below this (θ beyond 168.5°) is an ambiguous sign.
    const AMBIGUOUS: f64 = 0.1;
    let ambiguous = |(a, b): &&Motion| a.rotation.w.abs().min(b.rotation.w.abs()) < AMBIGUOUS;
    let scalar_test = |(a, b): &Motion| a.rotation.w * b.rotation.w >= 0.0;
    if !motions.iter().any(|m| ambiguous(&m)) {
        return daniilidis_with_signs(motions.iter(), scalar_test);
    }
    let clear = motions.iter().filter(|m| !ambiguous(m));
    let first = if clear.clone().count() >= 2 {
        daniilidis_with_signs(clear, scalar_test)
            .or_else(|_| daniilidis_with_signs(motions.iter(), scalar_test))?
    } else {
        daniilidis_with_signs(motions.iter(), scalar_test)?
    };
    let q_x = first.rotation;
    daniilidis_with_signs(motions.iter(), |(a, b)| {
        a.rotation
            .coords
            .dot(&(q_x * b.rotation * q_x.inverse()).coords)
            >= 0.0
    })
}

/// Daniilidis on motions with `same_sign(motion)` saying whether `q_B` keeps its sign.
fn daniilidis_with_signs<'a>(
    motions: impl Iterator<Item = &'a Motion>,
    same_sign: impl Fn(&Motion) -> bool,
) -> Result<Iso3, HandEyeError> {
    let mut n = SMatrix::<f64, 8, 8>::zeros();
    for m in motions {
        let (a, b) = m;
        let (qa, qa2) = dual(a);
        let (mut qb, mut qb2) = dual(b);
        if !same_sign(m) {
            qb = -qb;
            qb2 = -qb2;
        }
        let mut t = SMatrix::<f64, 8, 8>::zeros();
        let d = left(&qa) - right(&qb);
        t.fixed_view_mut::<4, 4>(0, 0).copy_from(&d);
        t.fixed_view_mut::<4, 4>(4, 0)
            .copy_from(&(left(&qa2) - right(&qb2)));
        t.fixed_view_mut::<4, 4>(4, 4).copy_from(&d);
        n += t.transpose() * t;
    }
    let eig = SymmetricEigen::new(n);
    let mut order: Vec<usize> = (0..8).collect();
    order.sort_by(|i, j| eig.eigenvalues[*i].total_cmp(&eig.eigenvalues[*j]));
    let (v1, v2) = (
        eig.eigenvectors.column(order[0]).into_owned(),
        eig.eigenvectors.column(order[1]).into_owned(),
    );
    let (u1, w1) = (
        v1.fixed_rows::<4>(0).into_owned(),
        v1.fixed_rows::<4>(4).into_owned(),
    );
    let (u2, w2) = (
        v2.fixed_rows::<4>(0).into_owned(),
        v2.fixed_rows::<4>(4).into_owned(),
    );
    // λ₁·v1 + λ₂·v2 with ‖q‖ = 1 and q·q' = 0: a quadratic in s = λ₁/λ₂.
    let (a, b, c) = (u1.dot(&w1), u1.dot(&w2) + u2.dot(&w1), u2.dot(&w2));
    let roots: Vec<f64> = if a.abs() < 1e-14 {
        vec![-c / b]
    } else {
        let disc = (b * b - 4.0 * a * c).max(0.0).sqrt();
        vec![(-b + disc) / (2.0 * a), (-b - disc) / (2.0 * a)]
    };
    let norm = |s: f64| s * s * u1.dot(&u1) + 2.0 * s * u1.dot(&u2) + u2.dot(&u2);
    // Of the two unit dual quaternions, the one that fits the data: the residual
    // λ₁²·e₁ + λ₂²·e₂ of the normal matrix (eigenvalues e). The paper takes the larger
    // `norm(s)`, which is the same without noise (the other root's rotation part vanishes)
    // but with noise, when v1 is nearly (0, q), can pick the spurious root (X off by 180°);
    // a tiny multiple of λ₁² + λ₂² (i.e. the paper's rule) breaks ties at zero noise.
    let (e1, e2) = (
        eig.eigenvalues[order[0]].max(0.0),
        eig.eigenvalues[order[1]].max(0.0),
    );
    let tie = 1e-12 * eig.eigenvalues[order[7]].abs().max(1e-300);
    let misfit = |s: f64| {
        let l2 = 1.0 / norm(s).sqrt();
        let l1 = s * l2;
        l1 * l1 * (e1 + tie) + l2 * l2 * (e2 + tie)
    };
    let s = roots
        .into_iter()
        .filter(|s| s.is_finite() && norm(*s) > 0.0)
        .min_by(|x, y| misfit(*x).total_cmp(&misfit(*y)))
        .ok_or_else(|| {
            HandEyeError::Degenerate("no unit dual quaternion in the null space".into())
        })?;
    let l2 = 1.0 / norm(s).sqrt();
    let l1 = s * l2;
    let q = u1 * l1 + u2 * l2;
    let q2 = w1 * l1 + w2 * l2;
    // t = 2·q' ⊗ q*.
    let conj = Vector4::new(q[0], -q[1], -q[2], -q[3]);
    let t = left(&q2) * conj * 2.0;
    let rotation =
        UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]));
    Ok(Iso3::from_parts(
        Translation3::new(t[1], t[2], t[3]),
        rotation,
    ))
}
