//! Chordal rotation averaging: a spectral start, then Riemannian Newton.
//!
//! The problem (Eriksson, Olsson, Kahl & Chin, *Rotation averaging and strong duality*,
//! CVPR 2018, the primal problem, written in this crate's `R_ij ≈ R_iᵀ·R_j`):
//!
//! `min over R_1..R_n ∈ SO(3) of  Σ_edges w_ij·‖R_i·R_ij − R_j‖²_F`.
//!
//! With `Y` the 3n×3 stack of the blocks `Y_i = R_iᵀ` and `R̃` the symmetric 3n×3n data matrix
//! (blocks `R̃_ij = w_ij·R_ij`, `R̃_ji = R̃_ijᵀ`, duplicates summed, zero diagonal blocks),
//! `‖R_i·R_ij − R_j‖²_F = 6 − 2·tr(R_ijᵀ·R_iᵀ·R_j)` makes the cost `6·Σw − tr(Yᵀ·R̃·Y)`: the
//! problem is `max tr(Yᵀ·R̃·Y)` subject to `Y_i·Y_iᵀ = I`, `det Y_i = 1`.

use std::collections::BTreeMap;

use faer::linalg::solvers::Solve;
use faer::{Mat, Side};
use nalgebra::{Matrix3, Rotation3, Vector3};

use super::certificate::{Certificate, certify};
use super::{
    AveragingError, add_block, check_connected, check_ends, check_graph, check_rotations,
    is_finite, slot,
};

/// One measured relative rotation `R_ij ≈ R_iᵀ·R_j` (node `j`'s frame seen from node `i`)
/// with its weight, e.g. the inverse variance of the pairwise calibration's rotation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RelativeRotation {
    pub i: usize,
    pub j: usize,
    pub r_ij: Rotation3<f64>,
    /// Finite and positive.
    pub weight: f64,
}

/// The averaged rotations and how they were reached.
#[derive(Debug, Clone, PartialEq)]
pub struct RotationAveraging {
    /// `R_i` = `root_from_i` for every node; the anchor's is the one given.
    pub rotations: Vec<Rotation3<f64>>,
    /// The chordal cost `Σ w_ij·‖R_i·R_ij − R_j‖²_F` at `rotations`.
    pub cost: f64,
    /// Accepted refinement (Newton or Gauss–Newton) steps.
    pub iterations: usize,
    /// Whether `rotations` is provably the global minimiser.
    pub certificate: Certificate,
}

/// The refinement stops after this many steps even if it has not converged (it converges in
/// a handful from the spectral start; the cap only bounds the time on adversarial input).
const MAX_ITERATIONS: usize = 100;
/// A step whose largest rotation is below this (rad) is not taken: converged.
const STEP_TOLERANCE: f64 = 1e-12;
/// Step halvings before a step that does not lower the cost is given up.
const MAX_HALVINGS: usize = 30;
/// A predicted decrease below this fraction of the cost is beneath the cost's rounding
/// (summed residuals of rotations are good to ~1e-15 relative): such a step is taken
/// without comparing costs, which lets the solution converge to ~1e-12 rad, not ~1e-9.
const RESOLVABLE_DECREASE: f64 = 1e-12;
/// Iteration cap handed to nalgebra's SVD, which otherwise iterates without bound.
const SVD_MAX_ITERATIONS: usize = 1000;

/// Averages the edges' relative rotations into absolute ones, node `anchor` held at
/// `anchor_rotation`, and certifies the result.
///
/// The spectral start needs no initial guess: without noise the 3×3 blocks of the top-3
/// eigenvectors of `R̃` are positive multiples of `R_iᵀ` up to one common rotation (fixed by
/// the anchor), so projecting them onto SO(3) recovers the rotations exactly. Newton's
/// method ([`refine_rotations`]) then minimises the chordal cost from there. Dense: O(n³) in
/// the node count.
///
/// ```
/// use armcal_posegraph::averaging::{RelativeRotation, average_rotations};
/// use nalgebra::{Rotation3, Vector3};
///
/// // A ring of three arms about z, the loop closing exactly.
/// let r = Rotation3::from_axis_angle(&Vector3::z_axis(), 2.0 * std::f64::consts::PI / 3.0);
/// let edge = |i, j| RelativeRotation { i, j, r_ij: r, weight: 1.0 };
/// let edges = [edge(0, 1), edge(1, 2), edge(2, 0)];
/// let result = average_rotations(3, 0, Rotation3::identity(), &edges)?;
/// assert!(result.certificate.optimal);
/// assert!((result.rotations[2].matrix() - (r * r).matrix()).norm() < 1e-12);
/// # Ok::<(), armcal_posegraph::averaging::AveragingError>(())
/// ```
pub fn average_rotations(
    nodes: usize,
    anchor: usize,
    anchor_rotation: Rotation3<f64>,
    edges: &[RelativeRotation],
) -> Result<RotationAveraging, AveragingError> {
    check_problem(nodes, anchor, edges)?;
    check_rotations(&[anchor_rotation])
        .map_err(|_| AveragingError::NonFiniteRotation { node: anchor })?;
    let data = DataMatrix::new(nodes, edges)?;
    let start = spectral_start(&data, anchor, anchor_rotation)?;
    refine(anchor, edges, &data, start)
}

/// Minimises the chordal cost from `initial` (one rotation per node; the anchor's stays) by
/// Riemannian Newton iterations, and certifies the result.
///
/// Each step takes the exact gradient and Hessian of the cost in right perturbations
/// `R_i·Exp(δ_i)` (`docs/conventions.md`) with `δ_anchor = 0`, falls back to the
/// Gauss–Newton matrix where the Hessian is not positive definite, and halves the step until
/// the cost does not rise (steps whose predicted decrease is below the cost's rounding are
/// taken whole). It stops when the step is below 1e-12 rad, when no halving lowers the
/// cost, or after 100 steps. Gauss–Newton alone converges only linearly, at a rate set by
/// the residuals (32 steps to 1e-12 rad for 100 nodes, 200 edges, 3° noise); Newton
/// converges quadratically near a minimum.
/// A local method: from a poor start it can end in a local minimum, which the certificate
/// then fails to certify.
///
/// ```
/// use armcal_posegraph::averaging::{RelativeRotation, refine_rotations};
/// use nalgebra::{Rotation3, Vector3};
///
/// let r = Rotation3::from_axis_angle(&Vector3::x_axis(), 0.3);
/// let edges = [RelativeRotation { i: 0, j: 1, r_ij: r, weight: 2.0 }];
/// let start = [Rotation3::identity(), Rotation3::identity()];
/// let result = refine_rotations(0, &edges, &start)?;
/// assert!((result.rotations[1].matrix() - r.matrix()).norm() < 1e-12);
/// assert!(result.cost < 1e-20);
/// # Ok::<(), armcal_posegraph::averaging::AveragingError>(())
/// ```
pub fn refine_rotations(
    anchor: usize,
    edges: &[RelativeRotation],
    initial: &[Rotation3<f64>],
) -> Result<RotationAveraging, AveragingError> {
    check_problem(initial.len(), anchor, edges)?;
    check_rotations(initial)?;
    let data = DataMatrix::new(initial.len(), edges)?;
    refine(anchor, edges, &data, initial.to_vec())
}

fn check_problem(
    nodes: usize,
    anchor: usize,
    edges: &[RelativeRotation],
) -> Result<(), AveragingError> {
    check_graph(nodes, anchor, edges.iter().map(|e| (e.i, e.j)))?;
    check_edges(edges)?;
    check_connected(nodes, anchor, edges.iter().map(|e| (e.i, e.j)))
}

/// Finite, positive weights and finite rotations.
fn check_edges(edges: &[RelativeRotation]) -> Result<(), AveragingError> {
    for (edge, e) in edges.iter().enumerate() {
        if !(e.weight.is_finite() && e.weight > 0.0) {
            return Err(AveragingError::InvalidWeight {
                edge,
                weight: e.weight,
            });
        }
        if !is_finite(e.r_ij.matrix()) {
            return Err(AveragingError::NonFiniteEdgeRotation { edge });
        }
    }
    Ok(())
}

/// The edges of a certificate request: ends in range, then [`check_edges`].
pub(super) fn check_certificate_edges(
    nodes: usize,
    edges: &[RelativeRotation],
) -> Result<(), AveragingError> {
    check_ends(nodes, edges.iter().map(|e| (e.i, e.j)))?;
    check_edges(edges)
}

/// The data matrix `R̃`, stored as the non-zero 3×3 blocks of each block row.
pub(super) struct DataMatrix {
    /// `blocks[i]`: `(j, R̃_ij)` for every neighbour `j` of `i`, duplicates summed.
    pub(super) blocks: Vec<Vec<(usize, Matrix3<f64>)>>,
    /// `‖R̃‖_F`: the scale of the certificate's tolerance, and the eigensolvers' input is
    /// divided by it so that their intermediate squares cannot overflow.
    pub(super) norm: f64,
}

impl DataMatrix {
    /// Errors if the weights are so large (≳ 1e150) that `‖R̃‖_F` overflows.
    pub(super) fn new(nodes: usize, edges: &[RelativeRotation]) -> Result<Self, AveragingError> {
        let mut rows = vec![BTreeMap::<usize, Matrix3<f64>>::new(); nodes];
        for e in edges {
            let block = e.r_ij.matrix() * e.weight;
            *rows[e.i].entry(e.j).or_insert_with(Matrix3::zeros) += block;
            *rows[e.j].entry(e.i).or_insert_with(Matrix3::zeros) += block.transpose();
        }
        let blocks: Vec<Vec<_>> = rows.into_iter().map(|r| r.into_iter().collect()).collect();
        let norm = blocks
            .iter()
            .flatten()
            .map(|(_, b)| b.norm_squared())
            .sum::<f64>()
            .sqrt();
        if !norm.is_finite() {
            return Err(AveragingError::Numerical("the weights overflow"));
        }
        Ok(Self { blocks, norm })
    }

    pub(super) fn nodes(&self) -> usize {
        self.blocks.len()
    }

    /// `R̃·scale` as a dense matrix.
    pub(super) fn dense(&self, scale: f64) -> Mat<f64> {
        let n = 3 * self.nodes();
        let mut m = Mat::<f64>::zeros(n, n);
        for (i, row) in self.blocks.iter().enumerate() {
            for (j, b) in row {
                add_block(&mut m, i, *j, &(b * scale));
            }
        }
        m
    }

    /// `1/‖R̃‖_F`, or 1 without edges.
    pub(super) fn unit_scale(&self) -> f64 {
        if self.norm > 0.0 {
            1.0 / self.norm
        } else {
            1.0
        }
    }
}

/// The spectral relaxation (drop `Y_i·Y_iᵀ = I` for `Yᵀ·Y = n·I`): the top-3 eigenvectors
/// `V` of `R̃`. Without noise `R̃_ij = w_ij·Y_i·Y_jᵀ`, so `R̃ = 𝒴·(A ⊗ I₃)·𝒴ᵀ` with
/// `𝒴 = blockdiag(Y_i)` orthogonal and A the weighted adjacency matrix; the top eigenvalue
/// of A is simple with a positive (Perron) eigenvector `v` on a connected graph, so
/// `V_i = v_i·Y_i·Q` for one orthogonal Q: each block is a positive multiple of `Y_i·Q`.
/// With noise V is close to that. The blocks' determinants share the sign of `det Q`, made
/// positive by majority; each block projected onto SO(3) is `Y_i·Q`, whose transpose
/// `Qᵀ·R_i` carries the common gauge `Qᵀ`, replaced by the anchor's.
fn spectral_start(
    data: &DataMatrix,
    anchor: usize,
    anchor_rotation: Rotation3<f64>,
) -> Result<Vec<Rotation3<f64>>, AveragingError> {
    let n = data.nodes();
    let evd = data
        .dense(data.unit_scale())
        .self_adjoint_eigen(Side::Lower)
        .map_err(|_| AveragingError::Numerical("the eigendecomposition of R̃ did not converge"))?;
    // Eigenvalues come in nondecreasing order: the top three are the last columns.
    let u = evd.U();
    let top = 3 * n - 3;
    let block = |k: usize| Matrix3::from_fn(|r, c| u[(3 * k + r, top + c)]);
    let positive = (0..n).filter(|&k| block(k).determinant() > 0.0).count();
    let sign = if 2 * positive >= n { 1.0 } else { -1.0 };
    let estimates = (0..n)
        .map(|k| project_to_so3(&(block(k) * sign)).map(|y| y.inverse()))
        .collect::<Option<Vec<_>>>()
        .ok_or(AveragingError::Numerical(
            "projecting the spectral estimate onto SO(3) failed",
        ))?;
    let gauge = anchor_rotation * estimates[anchor].inverse();
    let mut rotations: Vec<_> = estimates.iter().map(|r| gauge * r).collect();
    rotations[anchor] = anchor_rotation;
    Ok(rotations)
}

/// The rotation nearest `m` in the Frobenius norm, `U·diag(1, 1, det(U·Vᵀ))·Vᵀ` from the SVD
/// `m = U·Σ·Vᵀ`. `None` for non-finite `m` (nalgebra's SVD does not return on NaN) or if the
/// SVD does not converge.
pub(super) fn project_to_so3(m: &Matrix3<f64>) -> Option<Rotation3<f64>> {
    if !is_finite(m) {
        return None;
    }
    let svd = m.try_svd(true, true, f64::EPSILON, SVD_MAX_ITERATIONS)?;
    let (mut u, v_t) = (svd.u?, svd.v_t?);
    // Singular values are sorted descending: flip the direction of the smallest.
    if (u * v_t).determinant() < 0.0 {
        u.column_mut(2).neg_mut();
    }
    Some(Rotation3::from_matrix_unchecked(u * v_t))
}

/// `Σ w_ij·‖R_i·R_ij − R_j‖²_F`, summed edge by edge (not as `6·Σw − tr(Yᵀ·R̃·Y)`, which
/// cancels catastrophically near a consistent solution).
pub(super) fn chordal_cost(edges: &[RelativeRotation], rotations: &[Rotation3<f64>]) -> f64 {
    edges
        .iter()
        .map(|e| e.weight * residual(e, rotations).norm_squared())
        .sum()
}

fn residual(e: &RelativeRotation, rotations: &[Rotation3<f64>]) -> Matrix3<f64> {
    rotations[e.i].matrix() * e.r_ij.matrix() - rotations[e.j].matrix()
}

fn refine(
    anchor: usize,
    edges: &[RelativeRotation],
    data: &DataMatrix,
    mut rotations: Vec<Rotation3<f64>>,
) -> Result<RotationAveraging, AveragingError> {
    let mut cost = chordal_cost(edges, &rotations);
    let mut iterations = 0;
    while iterations < MAX_ITERATIONS {
        let Some(Step { delta, decrease }) = newton_step(anchor, edges, &rotations) else {
            break;
        };
        // Below the cost's rounding the comparison says nothing: the (tiny) full step is
        // taken on the model's word. Otherwise halve until the cost does not rise.
        let trusted = decrease <= RESOLVABLE_DECREASE * cost;
        let mut scale = 1.0;
        let mut accepted = None;
        for _ in 0..MAX_HALVINGS {
            let largest = delta.iter().map(|d| d.norm()).fold(0.0, f64::max) * scale;
            if largest < STEP_TOLERANCE {
                break;
            }
            let candidate: Vec<_> = rotations
                .iter()
                .zip(&delta)
                .map(|(r, d)| r * Rotation3::from_scaled_axis(d * scale))
                .collect();
            let candidate_cost = chordal_cost(edges, &candidate);
            if trusted || candidate_cost <= cost {
                accepted = Some((candidate, candidate_cost));
                break;
            }
            scale *= 0.5;
        }
        let Some((candidate, candidate_cost)) = accepted else {
            break;
        };
        rotations = candidate;
        cost = candidate_cost;
        iterations += 1;
    }
    let certificate = certify(data, &rotations)?;
    Ok(RotationAveraging {
        rotations,
        cost,
        iterations,
        certificate,
    })
}

/// A step of the quadratic model `f + gᵀ·δ + ½·δᵀ·H·δ` and the decrease it predicts.
struct Step {
    /// One 3-vector per node, zero at the anchor.
    delta: Vec<Vector3<f64>>,
    /// `½·gᵀ·H⁻¹·g = −½·gᵀ·δ`.
    decrease: f64,
}

/// The Newton step `δ = −H⁻¹·g` of [`derivatives`], with the Gauss–Newton matrix where the
/// Hessian is not positive definite (away from a minimum). `None` if there is no unknown,
/// if neither is positive definite (Gauss–Newton's is whenever the graph is connected) or
/// if the step is not finite.
fn newton_step(
    anchor: usize,
    edges: &[RelativeRotation],
    rotations: &[Rotation3<f64>],
) -> Option<Step> {
    let (hessian, gauss_newton, g) = derivatives(anchor, edges, rotations)?;
    let llt = hessian
        .llt(Side::Lower)
        .or_else(|_| gauss_newton.llt(Side::Lower))
        .ok()?;
    let solution = llt.solve(-&g);
    let decrease = -0.5
        * (0..g.nrows())
            .map(|r| g[(r, 0)] * solution[(r, 0)])
            .sum::<f64>();
    let delta: Vec<_> = (0..rotations.len())
        .map(|k| {
            slot(anchor, k).map_or_else(Vector3::zeros, |s| {
                Vector3::from_fn(|r, _| solution[(3 * s + r, 0)])
            })
        })
        .collect();
    let finite = decrease.is_finite() && delta.iter().all(|d| d.iter().all(|v| v.is_finite()));
    finite.then_some(Step { delta, decrease })
}

/// The Hessian, the Gauss–Newton matrix and the gradient of `δ ↦ f(R·Exp(δ))` at `δ = 0`
/// over the free nodes (`None` without any).
///
/// With `M = R_iᵀ·R_j`, `N = R_ijᵀ`, `P = M·N`, `Q = N·M` and `G_k = [e_k]×`, an edge's
/// cost perturbed at both ends is `w·‖R_i·Exp(a)·R_ij − R_j·Exp(b)‖²_F =
/// 6w − 2w·tr(Exp(−a)·M·Exp(b)·N)`; expanding `Exp(x) = I + [x]× + [x]×²/2 + …` and using
/// `tr([x]×²·P) = xᵀ·P·x − |x|²·tr P`:
///
/// - gradient `∂/∂a_k = 2w·tr(G_k·P)`, `∂/∂b_k = −2w·tr(G_k·Q)`;
/// - Hessian `H_aa = 2w·(tr P·I − sym P)`, `H_bb = 2w·(tr Q·I − sym Q)`,
///   `H_ab[k][l] = 2w·tr(G_k·M·G_l·N)`;
/// - Gauss–Newton (the residual's curvature dropped) keeps `H_ab` and replaces `H_aa`,
///   `H_bb` by `4w·I`, their value on a consistent edge (`P = Q = I`).
fn derivatives(
    anchor: usize,
    edges: &[RelativeRotation],
    rotations: &[Rotation3<f64>],
) -> Option<(Mat<f64>, Mat<f64>, Mat<f64>)> {
    let size = 3 * (rotations.len() - 1);
    if size == 0 {
        return None;
    }
    let generators = [Vector3::<f64>::x(), Vector3::y(), Vector3::z()].map(|e| e.cross_matrix());
    let curvature = |p: Matrix3<f64>| Matrix3::identity() * p.trace() - (p + p.transpose()) * 0.5;
    let mut hessian = Mat::<f64>::zeros(size, size);
    let mut gauss_newton = Mat::<f64>::zeros(size, size);
    let mut g = Mat::<f64>::zeros(size, 1);
    for e in edges {
        let w2 = 2.0 * e.weight;
        let m = rotations[e.i].matrix().transpose() * rotations[e.j].matrix();
        let n = e.r_ij.matrix().transpose();
        let (p, q) = (m * n, n * m);
        let ends = [(slot(anchor, e.i), p, 1.0), (slot(anchor, e.j), q, -1.0)];
        for (a, pq, sign) in ends {
            let Some(a) = a else { continue };
            for k in 0..3 {
                g[(3 * a + k, 0)] += sign * w2 * (generators[k] * pq).trace();
            }
            add_block(&mut hessian, a, a, &(curvature(pq) * w2));
            add_block(&mut gauss_newton, a, a, &(Matrix3::identity() * (2.0 * w2)));
        }
        if let (Some(a), Some(b)) = (slot(anchor, e.i), slot(anchor, e.j)) {
            let cross =
                Matrix3::from_fn(|k, l| w2 * (generators[k] * m * generators[l] * n).trace());
            for h in [&mut hessian, &mut gauss_newton] {
                add_block(h, a, b, &cross);
                add_block(h, b, a, &cross.transpose());
            }
        }
    }
    Some((hessian, gauss_newton, g))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn projection_is_the_nearest_rotation_and_refuses_nan() {
        let r = Rotation3::from_scaled_axis(Vector3::new(0.3, -1.2, 2.0));
        let noisy = r.matrix() * 2.5 + Matrix3::from_fn(|i, j| 1e-3 * (i as f64 - j as f64));
        let p = project_to_so3(&noisy).expect("finite input projects");
        assert!(p.angle_to(&r) < 1e-3);
        assert!((p.matrix().determinant() - 1.0).abs() < 1e-12);
        // A reflection projects to a rotation, not to itself.
        let reflection = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0));
        let p = project_to_so3(&reflection).expect("finite input projects");
        assert!((p.matrix().determinant() - 1.0).abs() < 1e-12);
        assert!(project_to_so3(&Matrix3::from_element(f64::NAN)).is_none());
        assert!(project_to_so3(&Matrix3::from_element(f64::INFINITY)).is_none());
    }

    /// Gradient and Hessian against central differences of `δ ↦ f(R·Exp(δ))` (one `Exp` of
    /// the summed perturbation per node, not a product of two).
    #[test]
    fn derivatives_match_finite_differences() {
        let rot = |x: f64, y: f64, z: f64| Rotation3::from_scaled_axis(Vector3::new(x, y, z));
        let edge = |i, j, r_ij, weight| RelativeRotation { i, j, r_ij, weight };
        let edges = [
            edge(0, 1, rot(0.1, 0.2, 0.3), 1.5),
            edge(1, 2, rot(-0.4, 0.1, 0.2), 0.5),
            edge(2, 0, rot(0.3, -0.2, 0.9), 2.0),
            edge(2, 1, rot(0.3, -0.1, -0.1), 1.0),
            edge(3, 2, rot(1.3, 0.4, -0.5), 0.7),
        ];
        let rotations = [
            rot(0.0, 0.0, 0.0),
            rot(0.5, 0.1, 0.0),
            rot(-0.2, 0.7, 0.3),
            rot(2.0, 0.1, 0.1),
        ];
        let anchor = 1;
        let (hessian, _, g) = derivatives(anchor, &edges, &rotations).expect("free nodes");
        let free: Vec<(usize, usize)> = [0, 2, 3]
            .into_iter()
            .flat_map(|node| (0..3).map(move |k| (node, k)))
            .collect();
        let cost_at = |steps: &[((usize, usize), f64)]| {
            let mut delta = [Vector3::zeros(); 4];
            for &((node, k), h) in steps {
                delta[node][k] += h;
            }
            let moved: Vec<_> = rotations
                .iter()
                .zip(&delta)
                .map(|(r, d)| r * Rotation3::from_scaled_axis(*d))
                .collect();
            chordal_cost(&edges, &moved)
        };
        let h = 1e-4;
        for (row, &x) in free.iter().enumerate() {
            let numeric = (cost_at(&[(x, h)]) - cost_at(&[(x, -h)])) / (2.0 * h);
            assert!((g[(row, 0)] - numeric).abs() < 1e-6, "gradient {x:?}");
            for (col, &y) in free.iter().enumerate() {
                let numeric = (cost_at(&[(x, h), (y, h)])
                    - cost_at(&[(x, h), (y, -h)])
                    - cost_at(&[(x, -h), (y, h)])
                    + cost_at(&[(x, -h), (y, -h)]))
                    / (4.0 * h * h);
                assert!(
                    (hessian[(row, col)] - numeric).abs() < 1e-5,
                    "Hessian {x:?} {y:?}"
                );
            }
        }
    }
}
