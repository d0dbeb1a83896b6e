//! `A·X = X·B` from relative motions.
//!
//! From robot poses `A_i` (gripper in base) and camera measurements `B_i` (target in camera)
//! with the target fixed in the base, the motion between any two stops `i`, `j` satisfies
//! `(A_j⁻¹·A_i)·X = X·(B_j·B_i⁻¹)` with `X` the camera in the gripper.
//!
//! # All motion pairs in O(N) memory
//!
//! OpenCV's `calibrateHandEye` stacks the equations of all N(N − 1)/2 pairs `i < j` (O(N²)
//! time and memory); consecutive motions alone (N − 1 of them) lose accuracy with noise (Tsai
//! 1.44° against OpenCV's 0.88° at N = 28, 1°/1 mm). Here every method uses all pairs, and
//! none stores them:
//!
//! - [`tsai`]: the normal equations of all pairs are a fixed function of the 8×8 scatter
//!   `Z = Σ z_i·z_iᵀ` of the stops' quaternions `z_i = (q_Ai, q_Bi)` (the pair's Rodrigues
//!   vectors are bilinear in the two stops' quaternions), so they cost O(N) time, O(1) memory.
//! - [`park`], [`daniilidis`]: the rotation logarithm (Park) and the 8×8 dual-quaternion
//!   products (Daniilidis) are accumulated pair by pair over [`pairs`]: all `i < j` up to
//!   [`ALL_PAIRS_UP_TO`] stops, beyond that a fixed budget of well-separated pairs (O(N) time).
//! - the translation (Tsai, Park): the least squares over all pairs of the loop closures'
//!   translations, O(N) (`translation`).
//!
//! # Quaternion signs and 180°
//!
//! A motion's quaternion is defined up to sign, and the equations of a pair need `q_A` and
//! `q_B` of the same sign. Fixing each motion's sign by `w ≥ 0` (Tsai & Lenz, OpenCV) fails
//! when the motion turns by nearly 180°: `w` is then within the noise of 0 and one side may
//! flip. Here the signs are fixed once per *stop*: with a first estimate `(X₀, Y₀)` (Shah's
//! closed form, which works on rotation matrices and has no sign), `q_Bi` takes the sign that
//! makes `q_Ai ⊗ q_X₀ ⊗ q_Bi` agree with `q_Y₀` (all are `±q_Y` without noise; the test has a
//! margin of 90° minus twice the first estimate's error). Every pair's quaternions
//! `q_Aj* ⊗ q_Ai` and `q_Bj ⊗ q_Bi*` then have consistent signs, whatever their angle.

use armcal_geometry::{Iso3, Matrix3, Vector3, so3};
use nalgebra::{
    Matrix4, Quaternion, SMatrix, SymmetricEigen, Translation3, UnitQuaternion, Vector4,
};

use crate::{HandEyeError, axyb, check, check_axes};

/// A motion pair `(A, B)` with `A·X = X·B`.
pub type Motion = (Iso3, Iso3);

/// Consecutive motions from absolute poses (N − 1 of them), `(A_{i+1}⁻¹·A_i, B_{i+1}·B_i⁻¹)`.
/// The closed forms use all pairs ([`pairs`]); this is what `armcal handeye` measures its loop
/// misfit on, and the scenario solvers' axis diagnosis.
pub fn motions(robot: &[Iso3], camera: &[Iso3]) -> Vec<Motion> {
    robot
        .windows(2)
        .zip(camera.windows(2))
        .map(|(a, b)| (a[1].inverse() * a[0], b[1] * b[0].inverse()))
        .collect()
}

/// Up to this many stops, [`park`] and [`daniilidis`] use every pair `i < j` (32,640 pairs at
/// 256 stops, about 1 ms).
pub const ALL_PAIRS_UP_TO: usize = 256;

/// The pair budget beyond [`ALL_PAIRS_UP_TO`]: `N·K` pairs with `K = ⌈PAIR_BUDGET / N⌉`.
const PAIR_BUDGET: usize = ALL_PAIRS_UP_TO * (ALL_PAIRS_UP_TO - 1) / 2;

/// The motion pairs `(i, j)` (motion `A_j⁻¹·A_i`) that [`park`] and [`daniilidis`] accumulate.
///
/// For `n ≤` [`ALL_PAIRS_UP_TO`]: every pair `i < j`, as OpenCV. Beyond: each stop `i` with
/// the stops `(i + s_k) mod n` at `K = ⌈32,640 / n⌉` strides `s_k = ⌊k·n/(2K + 1)⌋`,
/// `k = 1..K` — distinct, between `n/(2K + 1)` and `n/2` apart, so no pair repeats and, for a
/// pose sequence recorded along a path, no pair is of neighbours (whose small motions carry
/// little rotation against the noise). `n·K` pairs (at most 32,640 + n), each stop in `2K`.
///
/// ```
/// use armcal_handeye::axxb::pairs;
/// assert_eq!(pairs(4).collect::<Vec<_>>(), [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)]);
/// assert_eq!(pairs(10_000).count(), 40_000); // K = 4 strides
/// ```
pub fn pairs(n: usize) -> impl Iterator<Item = (usize, usize)> {
    let all = n <= ALL_PAIRS_UP_TO;
    let k = if all { 0 } else { PAIR_BUDGET.div_ceil(n) };
    let every = (0..if all { n } else { 0 }).flat_map(move |i| (i + 1..n).map(move |j| (i, j)));
    let strided = (1..=k).flat_map(move |s| {
        let stride = s * n / (2 * k + 1);
        (0..n).map(move |i| (i, (i + stride) % n))
    });
    every.chain(strided)
}

/// A stop's robot and camera quaternions `(q_A, ±q_B)`, signs consistent over the stops.
type SignedStop = (UnitQuaternion<f64>, UnitQuaternion<f64>);

/// The checks every AX = XB method makes, then the first estimate that fixes the quaternion
/// signs: returns the stops' quaternions `(q_Ai, ±q_Bi)` with consistent signs, and `X₀`.
fn prepare(
    method: &'static str,
    robot: &[Iso3],
    camera: &[Iso3],
) -> Result<(Vec<SignedStop>, Iso3), HandEyeError> {
    check(method, robot, camera, 3)?;
    check_axes(
        "robot motions",
        robot
            .windows(2)
            .map(|a| a[1].rotation.inverse() * a[0].rotation),
    )?;
    // Shah on A_i·X = Y·B_i⁻¹: rotation matrices, no quaternion sign.
    let (x0, y0) = axyb::shah_core(robot.len(), |i| (robot[i], camera[i].inverse()))?;
    let (qx, qy) = (x0.rotation, y0.rotation);
    let signed = robot
        .iter()
        .zip(camera)
        .map(|(a, b)| {
            let closure = a.rotation * qx * b.rotation;
            let qb = if closure.coords.dot(&qy.coords) < 0.0 {
                UnitQuaternion::new_unchecked(-b.rotation.into_inner())
            } else {
                b.rotation
            };
            (a.rotation, qb)
        })
        .collect();
    Ok((signed, x0))
}

/// The translation given the rotation, from all pairs at once.
///
/// Tsai & Lenz's and Park & Martin's translation equation of a motion,
/// `(R_A − I)·t_X = R_X·t_B − t_A`, is for the pair `(i, j)` (with `R_B` written as
/// `R_Xᵀ·R_A·R_X`, which it equals without noise) `R_j⁻¹·(r_i − r_j) = 0`, where
/// `r_i = R_Ai·t_X + R_Ai·R_X·t_Bi + t_Ai` is the translation of the loop `A_i·X·B_i` (the
/// target's position, the same at every stop). The least squares over all pairs is then
/// `Σ_{i<j} |r_i − r_j|² = N·Σ_i |r_i − r̄|²`: the loop translations' spread about their mean,
/// linear in `t_X`, two passes over the stops (means, then centred sums), O(1) memory. With
/// noise it is the more accurate form (4.4 against 4.9 mm mean error with Park's rotation on
/// 40 of the peers' sets, N = 28, 1°/1 mm; 3.6 against 4.1 mm given the true rotation): it
/// does not mix the camera's rotation noise into the pair's translation.
fn translation(
    robot: &[Iso3],
    camera: &[Iso3],
    r_x: &Matrix3<f64>,
) -> Result<Vector3<f64>, HandEyeError> {
    let n = robot.len() as f64;
    let parts = |(a, b): (&Iso3, &Iso3)| {
        let r = a.rotation.to_rotation_matrix().into_inner();
        (r, r * (r_x * b.translation.vector) + a.translation.vector)
    };
    let (mut r_mean, mut c_mean) = (Matrix3::zeros(), Vector3::zeros());
    for (r, c) in robot.iter().zip(camera).map(parts) {
        r_mean += r;
        c_mean += c;
    }
    r_mean /= n;
    c_mean /= n;
    let (mut normal, mut rhs) = (Matrix3::zeros(), Vector3::zeros());
    for (r, c) in robot.iter().zip(camera).map(parts) {
        let (dr, dc) = (r - r_mean, c - c_mean);
        normal += dr.transpose() * dr;
        rhs -= dr.transpose() * dc;
    }
    normal.cholesky().map(|c| c.solve(&rhs)).ok_or_else(|| {
        HandEyeError::Degenerate(
            "the robot rotations do not determine the camera's translation t_X".into(),
        )
    })
}

/// A pose from a rotation-like matrix, or an error (never a panic: the matrix comes from
/// data).
fn pose(r: &Matrix3<f64>, t: Vector3<f64>) -> Result<Iso3, HandEyeError> {
    let rotation = so3::project_to_rotation(r).ok_or_else(|| {
        HandEyeError::Degenerate("the motions do not determine the camera's rotation R_X".into())
    })?;
    if !t.iter().all(|v| v.is_finite()) {
        return Err(HandEyeError::Degenerate(
            "the camera's translation t_X is not finite".into(),
        ));
    }
    Ok(Iso3::from_parts(
        Translation3::from(t),
        UnitQuaternion::from_rotation_matrix(&rotation),
    ))
}

/// `log(q) = θ·n` for a quaternion of either sign (`θ = 2·atan2(‖v‖, w)` up to 2π: a pair
/// whose two sides have `w` of opposite sign near 180° keeps them consistent).
fn log(q: &Quaternion<f64>) -> Vector3<f64> {
    let v = q.imag();
    let s = v.norm();
    if s < 1e-12 {
        return v * (2.0 / q.w);
    }
    v * (2.0 * s.atan2(q.w) / s)
}

/// Park & Martin (1994), "Robot sensor calibration: solving AX = XB on the Euclidean group"
/// (IEEE Trans. Robotics and Automation 10(5)): with `α = log(R_A)`, `β = log(R_B)` of each
/// motion, `R_A·R_X = R_X·R_B` gives `α = R_X·β`, and their closed form for the least squares
/// is `R_X = (MᵀM)^{-1/2}·Mᵀ` with `M = Σ β·αᵀ` (the orthogonal Procrustes solution, computed
/// here from the SVD of `Mᵀ`, determinant corrected); then the translation (`translation`).
///
/// `M` is accumulated over all motion pairs ([`pairs`]), the pair's quaternions taking their
/// signs from the stops (module doc) and, when both scalar parts are negative, flipped
/// together: the two logarithms are then the same branch even when a motion turns by nearly
/// 180°, where `log` of a matrix jumps from `π·n` to `−π·n` and the stacked equations of
/// OpenCV's PARK get a wrong sign.
pub fn park(robot: &[Iso3], camera: &[Iso3]) -> Result<Iso3, HandEyeError> {
    let (q, _) = prepare("park", robot, camera)?;
    let mut m = Matrix3::zeros();
    for (i, j) in pairs(q.len()) {
        let mut qa = q[j].0.conjugate().into_inner() * q[i].0.into_inner();
        let mut qb = q[j].1.into_inner() * q[i].1.conjugate().into_inner();
        if qa.w + qb.w < 0.0 {
            qa = -qa;
            qb = -qb;
        }
        m += log(&qb) * log(&qa).transpose();
    }
    let r = so3::project_to_rotation(&m.transpose())
        .ok_or_else(|| {
            HandEyeError::Degenerate(
                "the motions' rotation axes do not span space: R_X is not determined".into(),
            )
        })?
        .into_inner();
    pose(&r, translation(robot, camera, &r)?)
}

/// The 8×8 matrices `U` with `u(z_j, z_i) = z_jᵀ·U·z_i` for the components of a bilinear map
/// `f(z_j, z_i) → ℝ³` of the stops' 8-vectors `z = (q_A, q_B)` (evaluated on the basis).
fn bilinear(
    f: impl Fn(&Vector4<f64>, &Vector4<f64>, &Vector4<f64>, &Vector4<f64>) -> Vector3<f64>,
) -> [SMatrix<f64, 8, 8>; 3] {
    let mut out = [SMatrix::<f64, 8, 8>::zeros(); 3];
    let e = |k: usize| {
        let mut a = Vector4::zeros();
        let mut b = Vector4::zeros();
        if k < 4 {
            a[k] = 1.0;
        } else {
            b[k - 4] = 1.0;
        }
        (a, b)
    };
    for r in 0..8 {
        for c in 0..8 {
            let ((aj, bj), (ai, bi)) = (e(r), e(c));
            let v = f(&aj, &bj, &ai, &bi);
            for k in 0..3 {
                out[k][(r, c)] = v[k];
            }
        }
    }
    out
}

/// Quaternion product of `[w, x, y, z]` 4-vectors.
fn mul(p: &Vector4<f64>, q: &Vector4<f64>) -> Vector4<f64> {
    left(p) * q
}

fn conj(q: &Vector4<f64>) -> Vector4<f64> {
    Vector4::new(q[0], -q[1], -q[2], -q[3])
}

fn imag(q: &Vector4<f64>) -> Vector3<f64> {
    Vector3::new(q[1], q[2], q[3])
}

fn wxyz(q: &UnitQuaternion<f64>) -> Vector4<f64> {
    Vector4::new(q.w, q.i, q.j, q.k)
}

/// Tsai & Lenz (1989), "A new technique for fully autonomous and efficient 3D robotics
/// hand/eye calibration" (IEEE Trans. Robotics and Automation 5(3)): with the modified
/// Rodrigues vectors `P = 2·sin(θ/2)·n` of each motion's rotations, their rotation equation
/// `[P_A + P_B]×·P′_X = P_B − P_A` is linear in `P′_X = P_X / (2·cos(θ_X/2)) = tan(θ_X/2)·n_X`
/// (the Cayley vector), solved by least squares; then `P_X = 2P′/√(1 + ‖P′‖²)`, here in
/// quaternion form `q_X = (1, P′_X)/√(1 + ‖P′_X‖²)`, and their translation equation
/// (`translation`, over all pairs).
///
/// Two departures from the paper, both exact without noise:
///
/// 1. **All pairs, O(N).** The least squares runs over all N(N − 1)/2 motion pairs, as
///    OpenCV's TSAI does, without forming them: with `P/2 = v` the quaternion's vector part,
///    a pair's `u = v_A + v_B` and `d = v_B − v_A` are bilinear in the two stops' quaternions,
///    `u_k = z_jᵀ·U_k·z_i`, and a pair's equations change sign together when `i` and `j` swap
///    (and vanish for `i = j`), so `Σ_{i<j} u_k·u_l = ½·tr(U_k·Z·U_lᵀ·Z)` with the scatter
///    `Z = Σ z_i·z_iᵀ`. The normal matrix `Σ [u]×ᵀ[u]× = tr(G)·I − G` and right-hand side
///    `Σ [u]×ᵀ·d = Σ d × u` follow from these 6×6 traces.
/// 2. **Conditioning.** `P′_X` is unbounded as X turns towards 180° (`cos(θ_X/2) → 0`), and
///    the least squares degrades well before: X near 180° gave errors of 140–170° with noise
///    (one of 20 of the peers' sets, `benches/peers/gen_axyb.py --max-roll-deg 180`; OpenCV
///    fails the same way). The camera side is therefore rotated by the first estimate `X₀`
///    (Shah's, module doc): `A·X′ = X′·B′` with `B′ = R₀·B·R₀ᵀ`, `X = X′·R₀`, so the unknown
///    `X′` is within the first estimate's error of the identity and `P′` is small. The signs
///    come from the stops (module doc), so motions near 180° are no longer ambiguous either.
pub fn tsai(robot: &[Iso3], camera: &[Iso3]) -> Result<Iso3, HandEyeError> {
    let (q, x0) = prepare("tsai", robot, camera)?;
    let q0 = wxyz(&x0.rotation);
    // z_i = (q_Ai, q0 ⊗ q_Bi): the pair's camera motion q0 ⊗ q_Bj ⊗ q_Bi* ⊗ q0* is B′.
    let mut scatter = SMatrix::<f64, 8, 8>::zeros();
    for (a, b) in &q {
        let mut z = SMatrix::<f64, 8, 1>::zeros();
        z.fixed_rows_mut::<4>(0).copy_from(&wxyz(a));
        z.fixed_rows_mut::<4>(4).copy_from(&mul(&q0, &wxyz(b)));
        scatter += z * z.transpose();
    }
    let (normal, rhs) = tsai_normal_equations(&scatter);
    let p_prime = normal.cholesky().map(|c| c.solve(&rhs)).ok_or_else(|| {
        HandEyeError::Degenerate(
            "the motions' rotation axes do not span space: R_X is not determined".into(),
        )
    })?;
    let q_prime =
        UnitQuaternion::from_quaternion(Quaternion::new(1.0, p_prime.x, p_prime.y, p_prime.z));
    let r = (q_prime * x0.rotation).to_rotation_matrix().into_inner();
    pose(&r, translation(robot, camera, &r)?)
}

/// Tsai's all-pairs normal equations `(Σ [u]×ᵀ[u]×, Σ [u]×ᵀ·d)` from the scatter of the stops'
/// `z = (q_A, q_B′)`: `u = Im(q_Aj* ⊗ q_Ai) + Im(q_Bj′ ⊗ q_Bi′*)`, `d` the second minus the
/// first, `Σ_{i<j} f_k·g_l = ½·tr(F_k·Z·G_lᵀ·Z)`.
fn tsai_normal_equations(scatter: &SMatrix<f64, 8, 8>) -> (Matrix3<f64>, Vector3<f64>) {
    let va = |aj: &Vector4<f64>, ai: &Vector4<f64>| imag(&mul(&conj(aj), ai));
    let vb = |bj: &Vector4<f64>, bi: &Vector4<f64>| imag(&mul(bj, &conj(bi)));
    let u = bilinear(|aj, bj, ai, bi| va(aj, ai) + vb(bj, bi));
    let d = bilinear(|aj, bj, ai, bi| vb(bj, bi) - va(aj, ai));
    let uz: Vec<_> = u.iter().map(|m| m * scatter).collect();
    let utz: Vec<_> = u.iter().map(|m| m.transpose() * scatter).collect();
    let dz: Vec<_> = d.iter().map(|m| m * scatter).collect();
    // ½·tr(F·Z·Gᵀ·Z) = ½·Σ (F·Z) ∘ (Gᵀ·Z)ᵀ.
    let trace = |fz: &SMatrix<f64, 8, 8>, gtz: &SMatrix<f64, 8, 8>| {
        0.5 * fz.component_mul(&gtz.transpose()).sum()
    };
    let g = Matrix3::from_fn(|k, l| trace(&uz[k], &utz[l]));
    let g = (g + g.transpose()) * 0.5;
    // Σ d_k·u_l.
    let du = Matrix3::from_fn(|k, l| trace(&dz[k], &utz[l]));
    let normal = Matrix3::identity() * g.trace() - g;
    // [u]×ᵀ·d = d × u: (d × u)_x = d_y·u_z − d_z·u_y, …
    let rhs = Vector3::new(
        du[(1, 2)] - du[(2, 1)],
        du[(2, 0)] - du[(0, 2)],
        du[(0, 1)] - du[(1, 0)],
    );
    (normal, rhs)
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

/// A pose as a unit dual quaternion `(q, q')` with `q' = ½·t ⊗ q`, `q` with the given sign.
fn dual(t: &Iso3, q: &UnitQuaternion<f64>) -> (Vector4<f64>, Vector4<f64>) {
    let q = wxyz(q);
    let tq = Vector4::new(
        0.0,
        t.translation.vector.x,
        t.translation.vector.y,
        t.translation.vector.z,
    );
    (q, left(&tq) * q * 0.5)
}

/// Dual-quaternion product `(p, p′)·(q, q′) = (p ⊗ q, p ⊗ q′ + p′ ⊗ q)`.
fn dual_mul(
    (p, p2): &(Vector4<f64>, Vector4<f64>),
    (q, q2): &(Vector4<f64>, Vector4<f64>),
) -> (Vector4<f64>, Vector4<f64>) {
    (mul(p, q), mul(p, q2) + mul(p2, q))
}

/// The inverse of a unit dual quaternion: both parts conjugated.
fn dual_inverse((q, q2): &(Vector4<f64>, Vector4<f64>)) -> (Vector4<f64>, Vector4<f64>) {
    (conj(q), conj(q2))
}

/// Daniilidis (1999), "Hand-eye calibration using dual quaternions" (Int. J. Robotics
/// Research 18(3)): the dual-quaternion equation `a ⊗ x = x ⊗ b` of each motion is linear in
/// `x = (q, q′)`, `[[L(q_A) − R(q_B), 0], [L(q′_A) − R(q′_B), L(q_A) − R(q_B)]]·x = 0` (the
/// paper writes the same rows with the vector parts); the two smallest eigenvectors of the
/// accumulated 8×8 normal matrix span the solutions (the paper's SVD of the stacked 6n×8
/// matrix), and `‖q‖ = 1`, `q·q′ = 0` fix the combination (a quadratic in their ratio).
///
/// Accumulated over all motion pairs ([`pairs`]), each pair's dual quaternions the products
/// `a_j⁻¹·a_i`, `b_j·b_i⁻¹` of the stops', whose signs come from the first estimate (module
/// doc): the paper's test (equal scalar parts) fails for motions near 180° (OpenCV's
/// DANIILIDIS: 3.9° mean error on the peers' sets), this one does not depend on the motions'
/// angles. Of the two roots armcal takes the one that fits the data, the smaller residual
/// `λ₁²·e₁ + λ₂²·e₂` (the paper takes the larger rotation part: the same without noise, but
/// with noise it turned X by 180° on about 1% of random scenes).
pub fn daniilidis(robot: &[Iso3], camera: &[Iso3]) -> Result<Iso3, HandEyeError> {
    let (q, _) = prepare("daniilidis", robot, camera)?;
    let duals: Vec<_> = robot
        .iter()
        .zip(camera)
        .zip(&q)
        .map(|((a, b), (qa, qb))| (dual(a, qa), dual(b, qb)))
        .collect();
    let mut rot = Matrix4::zeros(); // Σ DᵀD
    let mut dual_part = Matrix4::zeros(); // Σ EᵀE
    let mut cross = Matrix4::zeros(); // Σ EᵀD
    for (i, j) in pairs(duals.len()) {
        let (a, b) = (
            dual_mul(&dual_inverse(&duals[j].0), &duals[i].0),
            dual_mul(&duals[j].1, &dual_inverse(&duals[i].1)),
        );
        let d = left(&a.0) - right(&b.0);
        let e = left(&a.1) - right(&b.1);
        rot += d.transpose() * d;
        dual_part += e.transpose() * e;
        cross += e.transpose() * d;
    }
    // TᵀT for T = [[D, 0], [E, D]]: [[DᵀD + EᵀE, EᵀD], [DᵀE, DᵀD]].
    let mut n = SMatrix::<f64, 8, 8>::zeros();
    n.fixed_view_mut::<4, 4>(0, 0).copy_from(&(rot + dual_part));
    n.fixed_view_mut::<4, 4>(0, 4).copy_from(&cross);
    n.fixed_view_mut::<4, 4>(4, 0).copy_from(&cross.transpose());
    n.fixed_view_mut::<4, 4>(4, 4).copy_from(&rot);
    daniilidis_solve(&n)
}

/// The unit dual quaternion in the two-dimensional near-null space of the normal matrix.
fn daniilidis_solve(n: &SMatrix<f64, 8, 8>) -> Result<Iso3, HandEyeError> {
    if !n.iter().all(|v| v.is_finite()) {
        return Err(HandEyeError::Degenerate(
            "the dual-quaternion normal matrix is not finite".into(),
        ));
    }
    let eig = SymmetricEigen::new(*n);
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
            HandEyeError::Degenerate(
                "no unit dual quaternion in the null space: X is not determined".into(),
            )
        })?;
    let l2 = 1.0 / norm(s).sqrt();
    let l1 = s * l2;
    let q = u1 * l1 + u2 * l2;
    let q2 = w1 * l1 + w2 * l2;
    // t = 2·q' ⊗ q*.
    let t = mul(&q2, &conj(&q)) * 2.0;
    if !t.iter().all(|v| v.is_finite()) {
        return Err(HandEyeError::Degenerate(
            "the camera's translation t_X is not finite".into(),
        ));
    }
    let rotation = UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3]));
    Ok(Iso3::from_parts(
        Translation3::new(t[1], t[2], t[3]),
        rotation,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::{Sigma, noisy, random_scene};
    use armcal_geometry::skew;

    /// The O(N) scatter form equals the normal equations stacked pair by pair (OpenCV's
    /// formulation) on noisy data, to rounding.
    #[test]
    fn tsai_scatter_equals_the_sum_over_pairs() {
        let (robot, camera, _, _) = random_scene(9, 3);
        let s = Sigma {
            rot: 2f64.to_radians(),
            pos: 1e-3,
        };
        let (r, c) = noisy(&robot, &camera, 3, s, s);
        let (q, x0) = prepare("tsai", &r, &c).unwrap();
        let q0 = wxyz(&x0.rotation);
        let z: Vec<(Vector4<f64>, Vector4<f64>)> = q
            .iter()
            .map(|(a, b)| (wxyz(a), mul(&q0, &wxyz(b))))
            .collect();
        let mut scatter = SMatrix::<f64, 8, 8>::zeros();
        let (mut normal, mut rhs) = (Matrix3::zeros(), Vector3::zeros());
        for (a, b) in &z {
            let mut v = SMatrix::<f64, 8, 1>::zeros();
            v.fixed_rows_mut::<4>(0).copy_from(a);
            v.fixed_rows_mut::<4>(4).copy_from(b);
            scatter += v * v.transpose();
        }
        for i in 0..z.len() {
            for j in i + 1..z.len() {
                let pa = imag(&mul(&conj(&z[j].0), &z[i].0)) * 2.0;
                let pb = imag(&mul(&z[j].1, &conj(&z[i].1))) * 2.0;
                let s = skew(&(pa + pb));
                normal += s.transpose() * s;
                rhs += s.transpose() * (pb - pa);
            }
        }
        // The per-pair equations in P = 2v are twice those in v: normal 4×, rhs 4×.
        let (n_fast, r_fast) = tsai_normal_equations(&scatter);
        assert!(
            (n_fast * 4.0 - normal).norm() < 1e-12 * normal.norm(),
            "{n_fast} {normal}"
        );
        assert!(
            (r_fast * 4.0 - rhs).norm() < 1e-12 * normal.norm(),
            "{r_fast} {rhs}"
        );
    }

    /// The centred form of the translation equals Tsai's equation stacked over all pairs with
    /// `R_B = R_Xᵀ·R_A·R_X`.
    #[test]
    fn translation_is_the_all_pairs_least_squares() {
        let (robot, camera, x, _) = random_scene(8, 4);
        let s = Sigma {
            rot: 1f64.to_radians(),
            pos: 2e-3,
        };
        let (r, c) = noisy(&robot, &camera, 4, s, s);
        let r_x = x.rotation.to_rotation_matrix().into_inner();
        let (mut normal, mut rhs) = (Matrix3::zeros(), Vector3::zeros());
        for i in 0..r.len() {
            for j in i + 1..r.len() {
                let a = r[j].inverse() * r[i];
                let ra = a.rotation.to_rotation_matrix().into_inner();
                let t_b =
                    c[j].translation.vector - r_x.transpose() * ra * r_x * c[i].translation.vector;
                let cm = ra - Matrix3::identity();
                normal += cm.transpose() * cm;
                rhs += cm.transpose() * (r_x * t_b - a.translation.vector);
            }
        }
        let pairwise = normal.cholesky().unwrap().solve(&rhs);
        let centred = translation(&r, &c, &r_x).unwrap();
        assert!((pairwise - centred).norm() < 1e-12, "{pairwise} {centred}");
    }

    #[test]
    fn pairs_beyond_the_budget_are_distinct_and_unordered() {
        for n in [257, 1000, 4097] {
            let mut seen = std::collections::HashSet::new();
            for (i, j) in pairs(n) {
                assert!(i != j && i < n && j < n);
                assert!(seen.insert((i.min(j), i.max(j))), "{n}: ({i}, {j}) twice");
            }
            assert_eq!(seen.len(), n * PAIR_BUDGET.div_ceil(n));
        }
        assert_eq!(pairs(256).count(), PAIR_BUDGET);
    }
}
