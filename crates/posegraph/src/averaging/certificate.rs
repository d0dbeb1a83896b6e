//! The global-optimality certificate of chordal rotation averaging (Eriksson, Olsson, Kahl &
//! Chin, *Rotation averaging and strong duality*, CVPR 2018: the Lagrangian dual over
//! block-diagonal multipliers Λ and the zero-duality-gap condition `Λ* − R̃ ⪰ 0`). The
//! derivation below is self-contained, in this crate's `R_ij ≈ R_iᵀ·R_j` convention.
//!
//! # Derivation
//! In the notation of [`rotations`](super::rotations) the problem is
//! `max tr(Yᵀ·R̃·Y)` over `Y = [Y_1; …; Y_n]` (3n×3) with `Y_i·Y_iᵀ = I` and `det Y_i = 1`,
//! where `Y_i = R_iᵀ`. Drop the determinants (a relaxation to O(3)ⁿ) and attach a symmetric
//! multiplier `Λ_i` to each `Y_i·Y_iᵀ = I`; with `Λ = blockdiag(Λ_i)` the Lagrangian of the
//! minimisation of `−tr(Yᵀ·R̃·Y)` is
//!
//! `L(Y, Λ) = −tr(Yᵀ·R̃·Y) + Σ_i tr(Λ_i·(Y_i·Y_iᵀ − I)) = tr(Yᵀ·(Λ − R̃)·Y) − tr Λ`.
//!
//! Its infimum over Y is `−tr Λ` if `Λ − R̃ ⪰ 0` and −∞ otherwise, so the dual is
//! `max −tr Λ` subject to `Λ − R̃ ⪰ 0`, and every such Λ bounds the primal:
//! for feasible Y, `tr(Yᵀ·ΛY) = Σ tr(Λ_i·Y_i·Y_iᵀ) = tr Λ`, hence
//! `tr(Yᵀ·R̃·Y) = tr Λ − tr(Yᵀ·(Λ − R̃)·Y) ≤ tr Λ`.
//!
//! For a candidate `Y*` take `S_i = Σ_j R̃_ij·Y*_j·Y*_iᵀ` and `Λ_i = (S_i + S_iᵀ)/2`. First,
//! `tr Λ_i = tr S_i = Σ_j tr(Y*_iᵀ·R̃_ij·Y*_j)`, so `tr Λ = tr(Y*ᵀ·R̃·Y*)`: the dual value of
//! this Λ equals the candidate's primal value. Second, at a stationary point `S_i` is
//! symmetric already (its skew part is the Riemannian gradient at node i), so
//! `(Λ − R̃)·Y* = 0`: the three columns of `Y*` span a null space of `Λ − R̃`. Hence if
//! `Λ − R̃ ⪰ 0` the candidate attains the dual bound and is a global maximiser, over O(3)ⁿ and
//! so over SO(3)ⁿ. The argument needs neither stationarity nor a unique optimum, only the
//! sign of the smallest eigenvalue; and with `λ_min ≥ −τ`, `Λ + τI − R̃ ⪰ 0` is dual-feasible
//! and the candidate's chordal cost is within `3n·τ` of the global minimum.
//!
//! When it fails the candidate may still be optimal (strong duality can fail under severe
//! noise), but a candidate whose cost exceeds the global minimum by more than `3n·τ` never
//! passes.

use faer::Side;
use nalgebra::{Matrix3, Rotation3};

use super::rotations::{DataMatrix, RelativeRotation, check_certificate_edges};
use super::{AveragingError, add_block, check_rotations};

/// The certificate's tolerance on `λ_min(Λ − R̃)` relative to `‖R̃‖_F`. The dense
/// eigensolver's error is about `3n·ε·‖R̃‖` (≈ 1e-13 relative at 100 nodes), and a candidate
/// off stationarity by a gradient `γ` moves `λ_min` by about `−γ²/gap`, so converged
/// solutions sit far above −1e-9 and the accepted suboptimality, `3n·1e-9·‖R̃‖_F`, is
/// negligible against any cost that matters.
pub const CERTIFICATE_RELATIVE_TOLERANCE: f64 = 1e-9;

/// The outcome of the duality check for one set of rotations.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Certificate {
    /// The smallest eigenvalue of `Λ − R̃` (about zero at a stationary point: the columns of
    /// `Y*` are null vectors).
    pub min_eigenvalue: f64,
    /// `CERTIFICATE_RELATIVE_TOLERANCE·‖R̃‖_F`.
    pub tolerance: f64,
    /// `min_eigenvalue ≥ −tolerance`: the rotations are the global minimiser of the chordal
    /// cost (to within `3n·tolerance`).
    pub optimal: bool,
}

/// Checks whether `rotations` (one per node, e.g. from another solver) globally minimise the
/// chordal cost of `edges`: one dense symmetric eigenvalue computation of the 3n×3n matrix
/// `Λ − R̃`, O(n³).
///
/// ```
/// use armcal_posegraph::averaging::{RelativeRotation, certify_rotations};
/// use nalgebra::{Rotation3, Vector3};
///
/// let r = Rotation3::from_axis_angle(&Vector3::y_axis(), 0.5);
/// let edges = [RelativeRotation { i: 0, j: 1, r_ij: r, weight: 1.0 }];
/// assert!(certify_rotations(&edges, &[Rotation3::identity(), r])?.optimal);
/// // Any other rotation of node 1 is not the minimiser, and is not certified.
/// assert!(!certify_rotations(&edges, &[Rotation3::identity(), r.inverse()])?.optimal);
/// # Ok::<(), armcal_posegraph::averaging::AveragingError>(())
/// ```
pub fn certify_rotations(
    edges: &[RelativeRotation],
    rotations: &[Rotation3<f64>],
) -> Result<Certificate, AveragingError> {
    if rotations.is_empty() {
        return Err(AveragingError::NoNodes);
    }
    check_certificate_edges(rotations.len(), edges)?;
    check_rotations(rotations)?;
    certify(&DataMatrix::new(rotations.len(), edges)?, rotations)
}

/// Builds `(Λ − R̃)/‖R̃‖_F` densely (`Λ_i` the symmetrised `S_i = Σ_j R̃_ij·R_jᵀ·R_i`, as
/// `Y_j·Y_iᵀ = R_jᵀ·R_i`) and takes its smallest eigenvalue.
pub(super) fn certify(
    data: &DataMatrix,
    rotations: &[Rotation3<f64>],
) -> Result<Certificate, AveragingError> {
    let scale = data.unit_scale();
    let mut m = data.dense(-scale);
    for (i, row) in data.blocks.iter().enumerate() {
        let s: Matrix3<f64> = row
            .iter()
            .map(|(j, b)| b * rotations[*j].matrix().transpose() * rotations[i].matrix())
            .sum();
        add_block(&mut m, i, i, &((s + s.transpose()) * (0.5 * scale)));
    }
    let finite = (0..m.ncols()).all(|c| (0..m.nrows()).all(|r| m[(r, c)].is_finite()));
    if !finite {
        return Err(AveragingError::Numerical("Λ − R̃ is not finite"));
    }
    let eigenvalues = m
        .self_adjoint_eigenvalues(Side::Lower)
        .map_err(|_| AveragingError::Numerical("the eigenvalues of Λ − R̃ did not converge"))?;
    let min_eigenvalue = eigenvalues.iter().copied().fold(f64::INFINITY, f64::min) / scale;
    let tolerance = CERTIFICATE_RELATIVE_TOLERANCE * data.norm;
    Ok(Certificate {
        min_eigenvalue,
        tolerance,
        optimal: min_eigenvalue >= -tolerance,
    })
}
