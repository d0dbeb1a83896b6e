//! Convex relaxation of optimal experimental design, solved as a conic program with clarabel.
//!
//! Candidate `i` contributes the information `M_i = A_iᵀ A_i`; an optional fixed part
//! `M_0 = A_0ᵀ A_0` (a prior, or measurements already taken) always has weight 1. The exact
//! problem "choose `k` of the `N` candidates" is relaxed to weights `w_i ∈ [0, 1]` with
//! `Σ w_i = k` and `M(w) = M_0 + Σ w_i M_i`. The relaxed optimum bounds every exact design of
//! size `k` and its large weights are a good start for an exchange algorithm.
//!
//! Both supported criteria are written with second-order cones (plus 3-D power cones for D)
//! only, so no semidefinite cone (and no system BLAS) is needed:
//!
//! * **D** — Sagnol & Harman (2015), "Computing exact D-optimal designs by mixed integer
//!   second-order cone programming", Ann. Statist. 43(5): maximise `(Π_j J_jj)^{1/n}` over a
//!   lower-triangular `J` with `Σ_i A_iᵀ Z_i = J`, `‖Z_i e_j‖² ≤ t_ij w_i`, `Σ_i t_ij ≤ J_jj`.
//!   For fixed `w` the optimum is `Π_j J_jj = det M(w)` (attained at `J = L·diag(L)`, `L` the
//!   Cholesky factor of `M(w)`).
//! * **Linear / A / c** — Sagnol (2011), "Computing optimal designs of multiresponse
//!   experiments reduces to second-order cone programming", JSPI 141(5): minimise `Σ_i μ_i`
//!   with `Σ_i A_iᵀ Z_i = K`, `‖Z_i‖_F² ≤ μ_i w_i`; the optimum is
//!   `min_w trace(Kᵀ M(w)⁻¹ K)`.
//!
//! E-optimality would need a semidefinite cone and is deliberately not offered.

mod cones;
mod scaled;
#[cfg(test)]
mod tests;
mod working_set;

use nalgebra::DMatrix;

use cones::solve_conic;
use scaled::{Scaled, validate};
use working_set::{initial_working_set, solve_in_range, violators};

/// What the relaxed design optimises.
#[derive(Debug, Clone, PartialEq)]
pub enum Objective {
    /// Maximise log det M(w) (D-optimality).
    D,
    /// Minimise trace(Kᵀ M(w)⁻¹ K) for an n×q matrix K; K = I is the A criterion, a single
    /// column is the c criterion (L-optimality in general).
    Linear(DMatrix<f64>),
}

/// The optimum of the relaxation.
#[derive(Debug, Clone, PartialEq)]
pub struct Relaxation {
    /// w_i in `[0, 1]`, Σ w_i = k (clipped to `[0, 1]` after the solve).
    pub weights: Vec<f64>,
    /// The criterion at `weights`, computed directly from M(w) (log det M for D;
    /// trace KᵀM⁻¹K for Linear), for the caller's unscaled problem.
    pub value: f64,
    /// The conic program's own optimal value converted to the same criterion (should agree
    /// with `value` to ~1e-6 relative).
    pub solver_value: f64,
    /// Interior-point iterations, summed over all conic solves of the working-set loop.
    pub iterations: u32,
}

/// Why [`relax`] failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RelaxationError {
    /// Invalid input, e.g. k out of range, inconsistent column counts, K's row count ≠ n,
    /// no candidates, non-finite entries, or a criterion that is infinite for every design.
    #[error("invalid relaxation input: {0}")]
    Input(String),
    /// clarabel did not solve the conic program (status as text).
    #[error("conic solver failed: {0}")]
    Solver(String),
}

/// Solves the relaxation for candidates `factors` (A_i, each r_i × n), optional fixed factor
/// `fixed` (A_0, weight 1) and design size `k` (real, 0 < k ≤ N).
///
/// Internally each factor with more rows than columns is replaced by the R of its QR
/// decomposition (same `M_i`, smaller cones) and the parameters are column-scaled so that the
/// average candidate information has unit diagonal: whitened factors may have entries of 1e6,
/// which the interior-point method would not tolerate. All returned values refer to the
/// caller's unscaled problem.
///
/// Large candidate sets are handled with a working set, because the conic program grows with
/// N·r·n and clarabel's sparse LDLᵀ would take tens of seconds at N = 2000: a cheap projected
/// gradient pass on the whole set picks a few dozen promising candidates, the conic program is
/// solved on those, and excluded candidates that violate the optimality conditions are added
/// before solving again. Those conditions (the box-constrained Kiefer–Wolfowitz theorem): with
/// sensitivities d_i = trace(M⁻¹ M_i) for D, trace(Kᵀ M⁻¹ M_i M⁻¹ K) for Linear, there is a λ
/// with d_i ≤ λ wherever w_i < 1 and d_i ≥ λ wherever w_i > 0; an excluded candidate (w_i = 0)
/// with d_i > λ would improve the design. The result is therefore the optimum over all
/// candidates, not just the working set.
///
/// # Example
///
/// Straight-line regression `y = a + b x` on `x ∈ {-1, -0.5, 0, 0.5, 1}`, two points: the
/// D-optimal design takes the two ends.
///
/// ```
/// use armcal_design::relaxation::{relax, round, Objective};
/// use nalgebra::DMatrix;
///
/// let xs = [-1.0, -0.5, 0.0, 0.5, 1.0];
/// let factors: Vec<DMatrix<f64>> =
///     xs.iter().map(|&x| DMatrix::from_row_slice(1, 2, &[1.0, x])).collect();
/// let r = relax(&factors, None, 2.0, &Objective::D).unwrap();
/// assert_eq!(round(&r.weights, 2), vec![0, 4]);
/// assert!((r.value - 4.0_f64.ln()).abs() < 1e-6); // det [[2, 0], [0, 2]] = 4
/// ```
pub fn relax(
    factors: &[DMatrix<f64>],
    fixed: Option<&DMatrix<f64>>,
    k: f64,
    objective: &Objective,
) -> Result<Relaxation, RelaxationError> {
    relax_impl(factors, fixed, k, objective, None)
}

fn relax_impl(
    factors: &[DMatrix<f64>],
    fixed: Option<&DMatrix<f64>>,
    k: f64,
    objective: &Objective,
    start: Option<Vec<usize>>,
) -> Result<Relaxation, RelaxationError> {
    validate(factors, fixed, k, objective)?;
    let prob = Scaled::new(factors, fixed);
    let n_cand = factors.len();
    let n = prob.n;
    // Linear: K' = D K / c, so that trace(K'ᵀ M'⁻¹ K') = trace(Kᵀ M⁻¹ K) / c² is O(1/k).
    let (kscaled, c2) = match objective {
        Objective::D => (None, 1.0),
        Objective::Linear(kmat) => {
            let mut ks = kmat.clone();
            for (j, &dj) in prob.d.iter().enumerate() {
                ks.row_mut(j).scale_mut(dj);
            }
            let c = ks.norm();
            ks /= c;
            (Some(ks), c * c)
        }
    };

    let kc = k.ceil() as usize;
    let target = 2 * kc + n + 10;
    // `start` (tests only) overrides the choice of the first working set.
    let mut ws: Vec<usize> = match start {
        Some(ws) => ws,
        None if n_cand > 2 * target => initial_working_set(&prob, k, kscaled.as_ref(), target),
        None => (0..n_cand).collect(),
    };
    let batch = target.max(10);

    let mut iterations = 0;
    loop {
        let sol = match solve_conic(&prob, &ws, k, kscaled.as_ref()) {
            Ok(sol) => sol,
            // A working set may be too poor to be feasible (Linear: K ∉ range); use everything.
            Err(_) if ws.len() < n_cand => {
                ws = (0..n_cand).collect();
                continue;
            }
            Err(e) => return Err(e),
        };
        iterations += sol.iterations;
        let mut weights = vec![0.0; n_cand];
        for (&i, &w) in ws.iter().zip(&sol.weights) {
            weights[i] = w;
        }
        let m = prob.info(&weights);
        let chol = m.clone().cholesky();

        if ws.len() < n_cand {
            match violators(&prob, &ws, &m, chol.as_ref(), kscaled.as_ref(), kc) {
                // Singular on the working set only, or no multiplier: the full problem decides.
                None => {
                    ws = (0..n_cand).collect();
                    continue;
                }
                Some(viol) if !viol.is_empty() => {
                    ws.extend(viol.into_iter().take(batch));
                    ws.sort_unstable();
                    continue;
                }
                Some(_) => {}
            }
        }

        let (value, solver_value) = match kscaled.as_ref() {
            None => {
                let chol = chol.ok_or_else(|| {
                    RelaxationError::Input(
                        "M(w) is singular at the relaxed optimum: the candidates cannot identify all parameters".into(),
                    )
                })?;
                let logdet: f64 = chol.l_dirty().diagonal().iter().map(|v| 2.0 * v.ln()).sum();
                // The conic optimum is (Π J_jj)^{1/n} = det(M')^{1/n}; det M = det M' / Π d_j².
                let geo = -sol.obj;
                let solver = if geo > 0.0 {
                    n as f64 * geo.ln()
                } else {
                    f64::NEG_INFINITY
                };
                (logdet - 2.0 * prob.log_d_sum, solver - 2.0 * prob.log_d_sum)
            }
            Some(ks) => {
                let v = solve_in_range(&m, chol.as_ref(), ks).map_or(f64::INFINITY, |x| ks.dot(&x));
                (v * c2, sol.obj * c2)
            }
        };
        return Ok(Relaxation {
            weights,
            value,
            solver_value,
            iterations,
        });
    }
}

/// Rounds relaxed weights to an exact design of `k` distinct candidates: the indices of the
/// `k` largest weights (ties broken by lower index, NaN counts as smallest), sorted ascending.
/// If `k` exceeds the number of weights, all indices are returned.
///
/// Apportionment-type efficient rounding (Pukelsheim–Rieder) is unnecessary because each
/// candidate can be taken at most once; the result is meant as the starting design of an
/// exchange algorithm, which the caller runs to refine it.
pub fn round(weights: &[f64], k: usize) -> Vec<usize> {
    let key = |w: f64| if w.is_nan() { f64::NEG_INFINITY } else { w };
    let mut idx: Vec<usize> = (0..weights.len()).collect();
    idx.sort_by(|&a, &b| key(weights[b]).total_cmp(&key(weights[a])).then(a.cmp(&b)));
    idx.truncate(k);
    idx.sort_unstable();
    idx
}
