//! Dense linear algebra of the normal equations (faer).

use faer::Side;
use faer::linalg::solvers::Solve;
use faer::sparse::{SparseColMat, Triplet};
use nalgebra::{DMatrix, DVector};

/// The Gauss–Newton normal equations `A·h = −g` with `A = JᵀJ`, `g = Jᵀr`, dense or sparse.
pub(crate) enum Normal {
    Dense {
        a: faer::Mat<f64>,
        g: faer::Mat<f64>,
    },
    Sparse {
        n: usize,
        entries: Vec<(usize, usize, f64)>,
        diagonal: Vec<f64>,
        g: Vec<f64>,
    },
}

impl Normal {
    pub(crate) fn dense(j: &DMatrix<f64>, r: &DVector<f64>) -> Normal {
        let fj = faer::Mat::<f64>::from_fn(j.nrows(), j.ncols(), |i, k| j[(i, k)]);
        let fr = faer::Mat::<f64>::from_fn(r.len(), 1, |i, _| r[i]);
        let jt = fj.transpose();
        Normal::Dense {
            a: jt * &fj,
            g: jt * &fr,
        }
    }

    /// From `A`'s entries (duplicates add up) and `g`.
    pub(crate) fn sparse(n: usize, entries: &[(usize, usize, f64)], g: &[f64]) -> Normal {
        let mut diagonal = vec![0.0; n];
        for &(i, j, v) in entries {
            if i == j {
                diagonal[i] += v;
            }
        }
        Normal::Sparse {
            n,
            entries: entries.to_vec(),
            diagonal,
            g: g.to_vec(),
        }
    }

    fn n(&self) -> usize {
        match self {
            Normal::Dense { a, .. } => a.nrows(),
            Normal::Sparse { n, .. } => *n,
        }
    }

    fn diagonal(&self, i: usize) -> f64 {
        match self {
            Normal::Dense { a, .. } => a[(i, i)],
            Normal::Sparse { diagonal, .. } => diagonal[i],
        }
    }

    fn gradient(&self, i: usize) -> f64 {
        match self {
            Normal::Dense { g, .. } => g[(i, 0)],
            Normal::Sparse { g, .. } => g[i],
        }
    }

    pub(crate) fn max_diagonal(&self) -> f64 {
        (0..self.n()).map(|i| self.diagonal(i)).fold(0.0, f64::max)
    }

    pub(crate) fn gradient_inf_norm(&self) -> f64 {
        (0..self.n())
            .map(|i| self.gradient(i).abs())
            .fold(0.0, f64::max)
    }

    /// Marquardt's scaling: D = diag(A), floored so that a zero column still gets damped.
    fn damping_diagonal(&self, i: usize) -> f64 {
        self.diagonal(i)
            .max(1e-12 * self.max_diagonal())
            .max(1e-300)
    }

    /// Solves `(A + μ·D)·h = −g` by Cholesky; `None` if not positive definite.
    pub(crate) fn solve_damped(&self, mu: f64) -> Option<DVector<f64>> {
        let n = self.n();
        let h = match self {
            Normal::Dense { a, g } => {
                let mut m = a.clone();
                for i in 0..n {
                    m[(i, i)] += mu * self.damping_diagonal(i);
                }
                m.llt(Side::Lower).ok()?.solve(-g)
            }
            Normal::Sparse { entries, g, .. } => {
                let mut triplets: Vec<Triplet<usize, usize, f64>> = entries
                    .iter()
                    .map(|&(i, j, v)| Triplet::new(i, j, v))
                    .collect();
                triplets.extend((0..n).map(|i| Triplet::new(i, i, mu * self.damping_diagonal(i))));
                let a = SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &triplets).ok()?;
                let llt = a.sp_cholesky(Side::Lower).ok()?;
                let rhs = faer::Mat::<f64>::from_fn(n, 1, |i, _| -g[i]);
                llt.solve(&rhs)
            }
        };
        let h = DVector::from_fn(n, |i, _| h[(i, 0)]);
        h.iter().all(|v| v.is_finite()).then_some(h)
    }

    /// `hᵀ(μ·D·h − g)`: twice the decrease the damped model predicts.
    pub(crate) fn predicted_decrease(&self, h: &DVector<f64>, mu: f64) -> f64 {
        (0..h.len())
            .map(|i| h[i] * (mu * self.damping_diagonal(i) * h[i] - self.gradient(i)))
            .sum()
    }
}

/// Singular values (descending, padded with zeros to the column count) and right singular
/// vectors of `m`.
pub(crate) fn right_singular(m: &faer::Mat<f64>) -> (Vec<f64>, DMatrix<f64>) {
    let n = m.ncols();
    if m.nrows() == 0 || n == 0 {
        return (vec![0.0; n], DMatrix::identity(n, n));
    }
    // The thin SVD keeps U at m × n (the full one would be m × m); with fewer rows than
    // columns only the full SVD gives all of V.
    let svd = if m.nrows() >= n {
        m.thin_svd()
    } else {
        m.svd()
    };
    let Ok(svd) = svd else {
        return (vec![0.0; n], DMatrix::identity(n, n));
    };
    let s = svd.S().column_vector();
    let v = svd.V();
    let sv: Vec<f64> = (0..n)
        .map(|i| if i < s.nrows() { s[i] } else { 0.0 })
        .collect();
    (sv, DMatrix::from_fn(n, n, |i, k| v[(i, k)]))
}
