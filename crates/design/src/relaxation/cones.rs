//! The conic programs (Sagnol–Harman D with power cones, Sagnol L with second-order cones),
//! their column-wise CSC assembly and the clarabel solve.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
    SupportedConeT::{NonnegativeConeT, PowerConeT, SecondOrderConeT, ZeroConeT},
};
use nalgebra::DMatrix;

use super::RelaxationError;
use super::scaled::Scaled;

/// Optimum of the conic program restricted to the candidates `ws`.
pub(super) struct ConicSolution {
    /// Weights of `ws`, clipped to [0, 1].
    pub(super) weights: Vec<f64>,
    /// clarabel's primal objective: −(Π J_jj)^{1/n} for D, Σ μ_b for Linear (scaled problem).
    pub(super) obj: f64,
    pub(super) iterations: u32,
}

pub(super) fn solve_conic(
    prob: &Scaled,
    ws: &[usize],
    k: f64,
    kscaled: Option<&DMatrix<f64>>,
) -> Result<ConicSolution, RelaxationError> {
    // Blocks: candidates with at least one row, then the fixed term (weight 1).
    let mut blocks: Vec<Block<'_>> = ws
        .iter()
        .enumerate()
        .filter(|(_, i)| prob.cand[**i].nrows() > 0)
        .map(|(local, &i)| Block {
            mat: &prob.cand[i],
            weight: Some(local),
        })
        .collect();
    if let Some(b0) = prob.fixed.as_ref() {
        blocks.push(Block {
            mat: b0,
            weight: None,
        });
    }
    let problem = match kscaled {
        None => build_d(&blocks, ws.len(), prob.n, k),
        Some(ks) => build_linear(&blocks, ws.len(), prob.n, k, ks),
    };

    let settings = DefaultSettings {
        verbose: false,
        ..DefaultSettings::default()
    };
    let p = CscMatrix::zeros((problem.q.len(), problem.q.len()));
    let mut solver = DefaultSolver::new(
        &p,
        &problem.q,
        &problem.a,
        &problem.b,
        &problem.cones,
        settings,
    )
    .map_err(|e| RelaxationError::Solver(format!("setup failed: {e:?}")))?;
    solver.solve();
    let sol = &solver.solution;
    if !matches!(
        sol.status,
        SolverStatus::Solved | SolverStatus::AlmostSolved
    ) {
        return Err(RelaxationError::Solver(format!("{:?}", sol.status)));
    }
    Ok(ConicSolution {
        weights: sol.x[..ws.len()]
            .iter()
            .map(|w| w.clamp(0.0, 1.0))
            .collect(),
        obj: sol.obj_val,
        iterations: sol.iterations,
    })
}

/// One term of Σ w_i A_iᵀ A_i: a scaled factor and its weight variable (None = weight 1).
struct Block<'a> {
    mat: &'a DMatrix<f64>,
    weight: Option<usize>,
}

/// A conic program min qᵀx s.t. Ax + s = b, s ∈ cones (no quadratic term).
struct Conic {
    q: Vec<f64>,
    a: CscMatrix<f64>,
    b: Vec<f64>,
    cones: Vec<SupportedConeT<f64>>,
}

/// Column-by-column CSC assembly; avoids a global triplet sort of millions of entries.
struct CscBuilder {
    colptr: Vec<usize>,
    rowval: Vec<usize>,
    nzval: Vec<f64>,
}

impl CscBuilder {
    fn new() -> Self {
        Self {
            colptr: vec![0],
            rowval: Vec::new(),
            nzval: Vec::new(),
        }
    }

    fn push(&mut self, row: usize, val: f64) {
        if val != 0.0 {
            self.rowval.push(row);
            self.nzval.push(val);
        }
    }

    /// Closes the current column, sorting its rows if they were not pushed in order.
    fn end_col(&mut self) {
        let start = self.colptr[self.colptr.len() - 1];
        let rows = &self.rowval[start..];
        if !rows.is_sorted() {
            let mut pairs: Vec<(usize, f64)> = self.rowval[start..]
                .iter()
                .copied()
                .zip(self.nzval[start..].iter().copied())
                .collect();
            pairs.sort_by_key(|p| p.0);
            for (o, (r, v)) in pairs.into_iter().enumerate() {
                self.rowval[start + o] = r;
                self.nzval[start + o] = v;
            }
        }
        self.colptr.push(self.rowval.len());
    }

    fn finish(self, m: usize) -> CscMatrix<f64> {
        let n = self.colptr.len() - 1;
        CscMatrix::new(m, n, self.colptr, self.rowval, self.nzval)
    }
}

/// Sagnol–Harman D formulation. Variables, in column order: w (N); per block t_bj (n) and
/// Z_b (r_b × n, column-major); lower-triangular J (column-major); power-cone chain y_1..y_{n-1}.
/// Rows: n² equalities Σ B_bᵀ Z_b = J and Σ w = k (zero cone); w ≤ 1, w ≥ 0, Σ_b t_bj ≤ J_jj
/// (nonnegative); rotated cones ‖Z_b e_j‖² ≤ t_bj w_b as SOC (t+w, t−w, 2 Z_b e_j); power
/// cones (y_{m-1}, J_mm, y_m) with α = m/(m+1) so that y_{n-1} ≤ (Π J_jj)^{1/n}.
fn build_d(blocks: &[Block<'_>], n_cand: usize, n: usize, k: f64) -> Conic {
    let row_sum = n * n;
    let row_hi = row_sum + 1;
    let row_lo = row_hi + n_cand;
    let row_col = row_lo + n_cand;
    let mut soc_off = Vec::with_capacity(blocks.len());
    let mut off = row_col + n;
    for bl in blocks {
        soc_off.push(off);
        off += n * (bl.mat.nrows() + 2);
    }
    let pow_base = off;
    let n_rows = pow_base + 3 * (n - 1);
    // Row of the first slot of the power cone combining J_mm (m ≥ 1).
    let pow = |m: usize| pow_base + 3 * (m - 1);

    // Candidate index → block index (for the w columns).
    let mut block_of = vec![None; n_cand];
    for (bi, bl) in blocks.iter().enumerate() {
        if let Some(i) = bl.weight {
            block_of[i] = Some(bi);
        }
    }

    let mut a = CscBuilder::new();
    let mut q = Vec::new();
    let mut b = vec![0.0; n_rows];
    b[row_sum] = k;
    b[row_hi..row_hi + n_cand].fill(1.0);

    for (i, bi) in block_of.iter().enumerate() {
        a.push(row_sum, 1.0);
        a.push(row_hi + i, 1.0);
        a.push(row_lo + i, -1.0);
        if let Some(bi) = *bi {
            let r = blocks[bi].mat.nrows();
            for j in 0..n {
                let s = soc_off[bi] + j * (r + 2);
                a.push(s, -1.0);
                a.push(s + 1, 1.0);
            }
        }
        a.end_col();
        q.push(0.0);
    }
    for (bi, bl) in blocks.iter().enumerate() {
        let r = bl.mat.nrows();
        for j in 0..n {
            let s = soc_off[bi] + j * (r + 2);
            a.push(row_col + j, 1.0);
            a.push(s, -1.0);
            a.push(s + 1, -1.0);
            a.end_col();
            q.push(0.0);
            if bl.weight.is_none() {
                // Weight fixed at 1: (t + 1, t − 1, 2z).
                b[s] = 1.0;
                b[s + 1] = -1.0;
            }
        }
        for j in 0..n {
            let s = soc_off[bi] + j * (r + 2);
            for l in 0..r {
                for aa in 0..n {
                    a.push(j * n + aa, bl.mat[(l, aa)]);
                }
                a.push(s + 2 + l, -2.0);
                a.end_col();
                q.push(0.0);
            }
        }
    }
    let j00 = q.len();
    for j in 0..n {
        for aa in j..n {
            a.push(j * n + aa, -1.0);
            if aa == j {
                a.push(row_col + j, -1.0);
                if j == 0 && n > 1 {
                    a.push(pow(1), -1.0);
                } else if j >= 1 {
                    a.push(pow(j) + 1, -1.0);
                }
            }
            a.end_col();
            q.push(0.0);
        }
    }
    for m in 1..n {
        a.push(pow(m) + 2, -1.0);
        if m + 1 < n {
            a.push(pow(m + 1), -1.0);
        }
        a.end_col();
        q.push(0.0);
    }
    // Maximise the geometric mean: y_{n-1}, or J_00 itself when n = 1.
    let last = q.len() - 1;
    q[if n == 1 { j00 } else { last }] = -1.0;

    let mut cones = vec![ZeroConeT(n * n + 1), NonnegativeConeT(2 * n_cand + n)];
    for bl in blocks {
        for _ in 0..n {
            cones.push(SecondOrderConeT(bl.mat.nrows() + 2));
        }
    }
    for m in 1..n {
        cones.push(PowerConeT(m as f64 / (m + 1) as f64));
    }
    Conic {
        q,
        a: a.finish(n_rows),
        b,
        cones,
    }
}

/// Sagnol's L-optimal SOCP. Variables: w (N); per block μ_b and Z_b (r_b × q, column-major).
/// Rows: n·q equalities Σ B_bᵀ Z_b = K and Σ w = k (zero cone); w ≤ 1, w ≥ 0 (nonnegative);
/// rotated cones ‖Z_b‖_F² ≤ μ_b w_b as SOC (μ+w, μ−w, 2 vec Z_b). Objective Σ μ_b.
fn build_linear(
    blocks: &[Block<'_>],
    n_cand: usize,
    n: usize,
    k: f64,
    kmat: &DMatrix<f64>,
) -> Conic {
    let nq = kmat.ncols();
    let row_sum = n * nq;
    let row_hi = row_sum + 1;
    let row_lo = row_hi + n_cand;
    let mut soc_off = Vec::with_capacity(blocks.len());
    let mut off = row_lo + n_cand;
    for bl in blocks {
        soc_off.push(off);
        off += bl.mat.nrows() * nq + 2;
    }
    let n_rows = off;

    let mut block_of = vec![None; n_cand];
    for (bi, bl) in blocks.iter().enumerate() {
        if let Some(i) = bl.weight {
            block_of[i] = Some(bi);
        }
    }

    let mut a = CscBuilder::new();
    let mut q = Vec::new();
    let mut b = vec![0.0; n_rows];
    for c in 0..nq {
        for aa in 0..n {
            b[c * n + aa] = kmat[(aa, c)];
        }
    }
    b[row_sum] = k;
    b[row_hi..row_hi + n_cand].fill(1.0);

    for (i, bi) in block_of.iter().enumerate() {
        a.push(row_sum, 1.0);
        a.push(row_hi + i, 1.0);
        a.push(row_lo + i, -1.0);
        if let Some(bi) = *bi {
            a.push(soc_off[bi], -1.0);
            a.push(soc_off[bi] + 1, 1.0);
        }
        a.end_col();
        q.push(0.0);
    }
    for (bi, bl) in blocks.iter().enumerate() {
        let r = bl.mat.nrows();
        let s = soc_off[bi];
        a.push(s, -1.0);
        a.push(s + 1, -1.0);
        a.end_col();
        q.push(1.0);
        if bl.weight.is_none() {
            b[s] = 1.0;
            b[s + 1] = -1.0;
        }
        for c in 0..nq {
            for l in 0..r {
                for aa in 0..n {
                    a.push(c * n + aa, bl.mat[(l, aa)]);
                }
                a.push(s + 2 + c * r + l, -2.0);
                a.end_col();
                q.push(0.0);
            }
        }
    }

    let mut cones = vec![ZeroConeT(n * nq + 1), NonnegativeConeT(2 * n_cand)];
    for bl in blocks {
        cones.push(SecondOrderConeT(bl.mat.nrows() * nq + 2));
    }
    Conic {
        q,
        a: a.finish(n_rows),
        b,
        cones,
    }
}
