//! Dense linear algebra of the normal equations (faer).

use faer::Side;
use faer::linalg::solvers::Solve;
use nalgebra::{DMatrix, DVector};

/// The Gauss–Newton normal equations `A·h = −g` with `A = JᵀJ`, `g = Jᵀr`.
pub(crate) struct Normal {
    a: faer::Mat<f64>,
    g: faer::Mat<f64>,
}

impl Normal {
    pub(crate) fn dense(j: &DMatrix<f64>, r: &DVector<f64>) -> Normal {
        let fj = faer::Mat::<f64>::from_fn(j.nrows(), j.ncols(), |i, k| j[(i, k)]);
        let fr = faer::Mat::<f64>::from_fn(r.len(), 1, |i, _| r[i]);
        let jt = fj.transpose();
        Normal {
            a: jt * &fj,
            g: jt * &fr,
        }
    }

    pub(crate) fn max_diagonal(&self) -> f64 {
        (0..self.a.nrows())
            .map(|i| self.a[(i, i)])
            .fold(0.0, f64::max)
    }

    pub(crate) fn gradient_inf_norm(&self) -> f64 {
        (0..self.g.nrows())
            .map(|i| self.g[(i, 0)].abs())
            .fold(0.0, f64::max)
    }

    /// Marquardt's scaling: D = diag(A), floored so that a zero column still gets damped.
    fn damping_diagonal(&self, i: usize) -> f64 {
        self.a[(i, i)].max(1e-12 * self.max_diagonal()).max(1e-300)
    }

    /// Solves `(A + μ·D)·h = −g` by Cholesky; `None` if not positive definite.
    pub(crate) fn solve_damped(&self, mu: f64) -> Option<DVector<f64>> {
        let n = self.a.nrows();
        let mut m = self.a.clone();
        for i in 0..n {
            m[(i, i)] += mu * self.damping_diagonal(i);
        }
        let llt = m.llt(Side::Lower).ok()?;
        let h = llt.solve(-&self.g);
        let h = DVector::from_fn(n, |i, _| h[(i, 0)]);
        h.iter().all(|v| v.is_finite()).then_some(h)
    }

    /// `hᵀ(μ·D·h − g)`: twice the decrease the damped model predicts.
    pub(crate) fn predicted_decrease(&self, h: &DVector<f64>, mu: f64) -> f64 {
        (0..h.len())
            .map(|i| h[i] * (mu * self.damping_diagonal(i) * h[i] - self.g[(i, 0)]))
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
