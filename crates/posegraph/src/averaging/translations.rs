//! The translations given the rotations: linear least squares.
//!
//! With the rotations fixed, `t_ij ≈ R_iᵀ·(t_j − t_i)` is linear in the positions. Rotating
//! the residual into the root frame, `r = R_iᵀ·(t_j − t_i) − t_ij = R_iᵀ·(t_j − t_i − d)` with
//! `d = R_i·t_ij`, so with `A = R_i·W·R_iᵀ` (the information `W` in root coordinates)
//!
//! `rᵀ·W·r = (t_j − t_i − d)ᵀ·A·(t_j − t_i − d)`,
//!
//! a weighted graph Laplacian: the normal equations add `A` to the diagonal blocks `(i, i)`,
//! `(j, j)`, `−A` to `(i, j)`, `(j, i)`, and `∓A·d` to the right-hand sides of `i` and `j`;
//! the anchor's column moves to the right-hand side.

use faer::{Mat, Side};
use nalgebra::{Matrix3, Rotation3, SymmetricEigen, Vector3};

use super::{
    AveragingError, add_block, check_connected, check_graph, check_rotations, is_finite, slot,
};

/// One measured relative translation `t_ij ≈ R_iᵀ·(t_j − t_i)` (node `j`'s origin in node
/// `i`'s frame) with its information matrix.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RelativeTranslation {
    pub i: usize,
    pub j: usize,
    pub t_ij: Vector3<f64>,
    /// Symmetric positive semidefinite, in node `i`'s frame (the inverse covariance of
    /// `t_ij`); may be singular, e.g. zero along a direction the pairwise calibration does
    /// not determine.
    pub information: Matrix3<f64>,
}

/// The eigenvalues of the normal matrix below this fraction of the largest count as zero: a
/// node whose coordinates reach into their eigenvectors is undetermined. Dense
/// eigenvalues are accurate to about `3n·ε` of the largest (≈ 1e-13 at 100 nodes); well-posed
/// graphs of arms sit many orders above (a 100-ring's smallest is ≈ 1e-3 of the largest).
pub const RANK_RELATIVE_TOLERANCE: f64 = 1e-12;

/// How far (Frobenius norm of the 3×3 block) a node's coordinates must reach into the null
/// space of the normal matrix to be named undetermined; rounding leaves the others far below.
const NULL_SPACE_REACH: f64 = 1e-6;

/// Tolerance, relative to the largest entry, on the asymmetry and negative eigenvalues of an
/// information matrix.
const INFORMATION_TOLERANCE: f64 = 1e-9;

/// Iteration cap for nalgebra's 3×3 symmetric eigensolver (which has none by default).
const EIGEN_MAX_ITERATIONS: usize = 1000;

/// The positions `t_i` (root coordinates) minimising `Σ (R_iᵀ·(t_j − t_i) − t_ij)ᵀ·W_ij·(…)`
/// with `t_anchor = anchor_translation`, given the absolute `rotations` (one per node, e.g.
/// from [`average_rotations`](super::average_rotations)).
///
/// Solved densely: one symmetric eigendecomposition of the 3(n−1)×3(n−1) normal matrix both
/// solves the system and, if it is singular, names the nodes whose positions the
/// measurements do not determine. O(n³), milliseconds up to about 100 nodes; the matrix is
/// block-sparse (a block per edge), so a sparse Cholesky is the route for far larger graphs.
///
/// ```
/// use armcal_posegraph::averaging::{RelativeTranslation, average_translations};
/// use nalgebra::{Matrix3, Rotation3, Vector3};
///
/// // Node 1 is turned a quarter turn about z and sits 1 m along the root's x axis.
/// let r1 = Rotation3::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2);
/// let rotations = [Rotation3::identity(), r1];
/// let edges = [
///     RelativeTranslation { i: 0, j: 1, t_ij: Vector3::x(), information: Matrix3::identity() },
///     // Seen from node 1, the root's origin lies along node 1's y axis.
///     RelativeTranslation { i: 1, j: 0, t_ij: Vector3::y(), information: Matrix3::identity() },
/// ];
/// let t = average_translations(2, 0, Vector3::zeros(), &rotations, &edges)?;
/// assert!((t[1] - Vector3::x()).norm() < 1e-12);
/// # Ok::<(), armcal_posegraph::averaging::AveragingError>(())
/// ```
pub fn average_translations(
    nodes: usize,
    anchor: usize,
    anchor_translation: Vector3<f64>,
    rotations: &[Rotation3<f64>],
    edges: &[RelativeTranslation],
) -> Result<Vec<Vector3<f64>>, AveragingError> {
    check_graph(nodes, anchor, edges.iter().map(|e| (e.i, e.j)))?;
    if rotations.len() != nodes {
        return Err(AveragingError::RotationCount {
            nodes,
            found: rotations.len(),
        });
    }
    check_rotations(rotations)?;
    if !anchor_translation.iter().all(|v| v.is_finite()) {
        return Err(AveragingError::NonFiniteAnchorTranslation);
    }
    let informations = edges
        .iter()
        .enumerate()
        .map(|(edge, e)| {
            if !e.t_ij.iter().all(|v| v.is_finite()) {
                return Err(AveragingError::NonFiniteEdgeTranslation { edge });
            }
            symmetric_psd(&e.information).ok_or(AveragingError::InvalidInformation { edge })
        })
        .collect::<Result<Vec<_>, _>>()?;
    check_connected(nodes, anchor, edges.iter().map(|e| (e.i, e.j)))?;

    let slot = |k| slot(anchor, k);
    let size = 3 * (nodes - 1);
    let mut h = Mat::<f64>::zeros(size, size);
    let mut b = vec![Vector3::zeros(); nodes - 1];
    for (e, w) in edges.iter().zip(&informations) {
        let ri = rotations[e.i].matrix();
        let a = ri * w * ri.transpose();
        let ad = a * (ri * e.t_ij);
        // The residual t_j − t_i − d: its gradient is −A·(…) at i and +A·(…) at j.
        for (node, other, sign) in [(e.i, e.j, -1.0), (e.j, e.i, 1.0)] {
            let Some(s) = slot(node) else { continue };
            b[s] += ad * sign;
            add_block(&mut h, s, s, &a);
            match slot(other) {
                Some(o) => add_block(&mut h, s, o, &-a),
                None => b[s] += a * anchor_translation,
            }
        }
    }
    let finite = (0..size).all(|c| (0..size).all(|r| h[(r, c)].is_finite()))
        && b.iter().all(|v| v.iter().all(|x| x.is_finite()));
    if !finite {
        return Err(AveragingError::Numerical(
            "the normal equations are not finite",
        ));
    }
    let free = solve(&h, &b, |s| if s < anchor { s } else { s + 1 })?;
    let mut positions = Vec::with_capacity(nodes);
    for k in 0..nodes {
        positions.push(slot(k).map_or(anchor_translation, |s| free[s]));
    }
    Ok(positions)
}

/// `x = Σ_k u_k·(u_kᵀ·b)/λ_k` over the eigenpairs of `h`, or the nodes (`node_of` a slot)
/// reaching into its numerical null space. `h` is divided by its largest entry first so that
/// the eigensolver's intermediate squares cannot overflow (the eigenvectors do not change;
/// the solution is scaled back).
fn solve(
    h: &Mat<f64>,
    b: &[Vector3<f64>],
    node_of: impl Fn(usize) -> usize,
) -> Result<Vec<Vector3<f64>>, AveragingError> {
    if b.is_empty() {
        return Ok(Vec::new());
    }
    let size = h.nrows();
    let largest_entry = (0..size)
        .flat_map(|c| (0..size).map(move |r| (r, c)))
        .map(|rc| h[rc].abs())
        .fold(0.0, f64::max);
    let unit = if largest_entry > 0.0 {
        1.0 / largest_entry
    } else {
        1.0
    };
    let evd = (h * faer::Scale(unit))
        .self_adjoint_eigen(Side::Lower)
        .map_err(|_| {
            AveragingError::Numerical(
                "the eigendecomposition of the normal matrix did not converge",
            )
        })?;
    let (u, s) = (evd.U(), evd.S().column_vector());
    let largest = s[size - 1];
    let null: Vec<usize> = (0..size)
        .filter(|&k| s[k] <= RANK_RELATIVE_TOLERANCE * largest)
        .collect();
    if !null.is_empty() {
        let reach = |slot: usize| {
            null.iter()
                .map(|&k| (0..3).map(|r| u[(3 * slot + r, k)].powi(2)).sum::<f64>())
                .sum::<f64>()
                .sqrt()
        };
        let nodes: Vec<usize> = (0..b.len())
            .filter(|&slot| reach(slot) > NULL_SPACE_REACH)
            .map(node_of)
            .collect();
        return Err(AveragingError::Undetermined { nodes });
    }
    let mut x = vec![Vector3::zeros(); b.len()];
    for k in 0..size {
        let coefficient = (0..size).map(|r| u[(r, k)] * b[r / 3][r % 3]).sum::<f64>() / s[k] * unit;
        for (r, xr) in x.iter_mut().flat_map(|v| v.iter_mut()).enumerate() {
            *xr += u[(r, k)] * coefficient;
        }
    }
    Ok(x)
}

/// The symmetrised information matrix if it is finite, symmetric and positive semidefinite
/// (each to [`INFORMATION_TOLERANCE`] of its largest entry).
fn symmetric_psd(w: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    if !is_finite(w) {
        return None;
    }
    // The largest entry, not the Frobenius norm: squaring huge entries would overflow.
    let scale = w.amax();
    if (w - w.transpose()).amax() > INFORMATION_TOLERANCE * scale {
        return None;
    }
    let symmetric = w * 0.5 + w.transpose() * 0.5;
    if scale == 0.0 {
        return Some(symmetric);
    }
    // Unit scale: the eigensolver's intermediate products must not overflow.
    let unit = SymmetricEigen::try_new(symmetric / scale, f64::EPSILON, EIGEN_MAX_ITERATIONS)?;
    (unit.eigenvalues.min() >= -INFORMATION_TOLERANCE).then_some(symmetric)
}
