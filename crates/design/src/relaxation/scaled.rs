//! Input validation and the problem in scaled coordinates.

use nalgebra::DMatrix;

use super::{Objective, RelaxationError};

/// Checks the inputs of [`super::relax`]; every failure is a [`RelaxationError::Input`].
pub(super) fn validate(
    factors: &[DMatrix<f64>],
    fixed: Option<&DMatrix<f64>>,
    k: f64,
    objective: &Objective,
) -> Result<(), RelaxationError> {
    let input = |s: String| Err(RelaxationError::Input(s));
    let Some(first) = factors.first() else {
        return input("no candidates".into());
    };
    let n = first.ncols();
    if n == 0 {
        return input("factors have no columns".into());
    }
    for (i, a) in factors.iter().enumerate() {
        if a.ncols() != n {
            return input(format!(
                "candidate {i} has {} columns, candidate 0 has {n}",
                a.ncols()
            ));
        }
        if a.iter().any(|v| !v.is_finite()) {
            return input(format!("candidate {i} has non-finite entries"));
        }
    }
    if let Some(a0) = fixed {
        if a0.ncols() != n {
            return input(format!(
                "fixed factor has {} columns, candidates have {n}",
                a0.ncols()
            ));
        }
        if a0.iter().any(|v| !v.is_finite()) {
            return input("fixed factor has non-finite entries".into());
        }
    }
    if !k.is_finite() || k <= 0.0 || k > factors.len() as f64 {
        return input(format!(
            "design size k = {k} must satisfy 0 < k <= N = {}",
            factors.len()
        ));
    }
    if let Objective::Linear(kmat) = objective {
        if kmat.nrows() != n || kmat.ncols() == 0 {
            return input(format!(
                "K is {}x{}, expected {n} rows and at least one column",
                kmat.nrows(),
                kmat.ncols()
            ));
        }
        if kmat.iter().any(|v| !v.is_finite()) || kmat.norm() == 0.0 {
            return input("K must be finite and nonzero".into());
        }
    }
    Ok(())
}

/// The problem in scaled coordinates: B_i = R_i D where A_i = Q_i R_i (only when r_i > n) and
/// D = diag(d_j), d_j = sqrt(N / Σ_i ‖A_i e_j‖²), so the mean candidate information has unit
/// diagonal and M'(w) = D M(w) D is O(k) whatever the parameters' units.
pub(super) struct Scaled {
    pub(super) n: usize,
    pub(super) d: Vec<f64>,
    pub(super) log_d_sum: f64,
    pub(super) cand: Vec<DMatrix<f64>>,
    pub(super) fixed: Option<DMatrix<f64>>,
    /// B_iᵀ B_i, row-major n×n per candidate, for the O(N n²) first-order passes.
    gram: Vec<f64>,
    gram0: DMatrix<f64>,
}

impl Scaled {
    pub(super) fn new(factors: &[DMatrix<f64>], fixed: Option<&DMatrix<f64>>) -> Self {
        let n = factors[0].ncols();
        let n_cand = factors.len();
        let mut colsq = vec![0.0; n];
        for a in factors.iter().chain(fixed) {
            for (j, c) in colsq.iter_mut().enumerate() {
                *c += a.column(j).norm_squared();
            }
        }
        let d: Vec<f64> = colsq
            .iter()
            .map(|&s| {
                if s > 0.0 {
                    (n_cand as f64 / s).sqrt()
                } else {
                    1.0
                }
            })
            .collect();
        let scale = |a: &DMatrix<f64>| -> DMatrix<f64> {
            // R of a QR has the same Gram matrix and at most n rows.
            let mut b = if a.nrows() > n {
                a.clone().qr().r()
            } else {
                a.clone()
            };
            for (j, &dj) in d.iter().enumerate() {
                b.column_mut(j).scale_mut(dj);
            }
            b
        };
        let cand: Vec<DMatrix<f64>> = factors.iter().map(scale).collect();
        let fixed = fixed.map(scale).filter(|b| b.nrows() > 0);
        let mut gram = Vec::with_capacity(n_cand * n * n);
        for b in &cand {
            gram.extend(b.tr_mul(b).transpose().iter());
        }
        let gram0 = fixed
            .as_ref()
            .map_or_else(|| DMatrix::zeros(n, n), |b| b.tr_mul(b));
        let log_d_sum = d.iter().map(|v| v.ln()).sum();
        Self {
            n,
            d,
            log_d_sum,
            cand,
            fixed,
            gram,
            gram0,
        }
    }

    /// M'(w) = G_0 + Σ w_i G_i.
    pub(super) fn info(&self, w: &[f64]) -> DMatrix<f64> {
        let nn = self.n * self.n;
        let mut acc = vec![0.0; nn];
        for (g, &wi) in self.gram.chunks_exact(nn).zip(w) {
            if wi != 0.0 {
                acc.iter_mut().zip(g).for_each(|(a, &gv)| *a += wi * gv);
            }
        }
        DMatrix::from_row_slice(self.n, self.n, &acc) + &self.gram0
    }

    /// ⟨S, G_i⟩ for every candidate (S symmetric).
    pub(super) fn inner(&self, s: &DMatrix<f64>) -> Vec<f64> {
        let nn = self.n * self.n;
        let st: Vec<f64> = s.transpose().iter().copied().collect();
        self.gram
            .chunks_exact(nn)
            .map(|g| g.iter().zip(&st).map(|(a, b)| a * b).sum())
            .collect()
    }
}
