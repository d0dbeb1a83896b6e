//! Linear algebra (faer): Cholesky of a symmetric matrix given by its lower triangle in
//! compressed sparse columns, dense or sparse; singular values and vectors.

use faer::Side;
use faer::linalg::solvers::{DenseSolveCore, ShapeCore, Solve};
use faer::sparse::linalg::solvers::{Llt as SparseLlt, SymbolicLlt};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMat};
use nalgebra::DMatrix;

/// A symmetric matrix in the form its [`Cholesky`] solver factors.
pub(crate) enum Symmetric {
    Dense(faer::Mat<f64>),
    /// The values of the solver's lower-triangle structure.
    Sparse(Vec<f64>),
}

/// A Cholesky solver for symmetric matrices of one lower-triangle structure (rows ascending,
/// the diagonal first in each column).
pub(crate) struct Cholesky {
    structure: SymbolicSparseColMat<usize>,
    /// With the sparse solver: the symbolic factorisation (AMD ordering, elimination tree),
    /// computed once for every matrix of the structure; `None` if it failed (out of memory).
    sparse: Option<Option<SymbolicLlt<usize>>>,
}

impl Cholesky {
    /// A solver of `n × n` matrices with this lower-triangle structure.
    pub(crate) fn new(n: usize, col_ptr: Vec<usize>, row_idx: Vec<usize>, sparse: bool) -> Self {
        let structure = SymbolicSparseColMat::new_checked(n, n, col_ptr, None, row_idx);
        let sparse = sparse.then(|| SymbolicLlt::try_new(structure.as_ref(), Side::Lower).ok());
        Cholesky { structure, sparse }
    }

    fn n(&self) -> usize {
        self.structure.nrows()
    }

    /// The matrix with these values of the structure.
    pub(crate) fn matrix(&self, values: Vec<f64>) -> Symmetric {
        if self.sparse.is_some() {
            return Symmetric::Sparse(values);
        }
        let mut a = faer::Mat::<f64>::zeros(self.n(), self.n());
        let (col_ptr, row_idx) = (self.structure.col_ptr(), self.structure.row_idx());
        for j in 0..self.n() {
            for e in col_ptr[j]..col_ptr[j + 1] {
                a[(row_idx[e], j)] = values[e];
                a[(j, row_idx[e])] = values[e];
            }
        }
        Symmetric::Dense(a)
    }

    /// The Cholesky factor of `a + diag(shift)`; `None` if it is not positive definite.
    pub(crate) fn factor(&self, a: &Symmetric, shift: &[f64]) -> Option<Factor> {
        match (a, &self.sparse) {
            (Symmetric::Dense(a), None) => {
                let mut a = a.clone();
                for (i, s) in shift.iter().enumerate() {
                    a[(i, i)] += s;
                }
                a.llt(Side::Lower).ok().map(Factor::Dense)
            }
            (Symmetric::Sparse(values), Some(symbolic)) => {
                let mut values = values.clone();
                for (j, s) in shift.iter().enumerate() {
                    values[self.structure.col_ptr()[j]] += s;
                }
                let a = SparseColMatRef::new(self.structure.as_ref(), &values);
                SparseLlt::try_new_with_symbolic(symbolic.clone()?, a, Side::Lower)
                    .ok()
                    .map(Factor::Sparse)
            }
            _ => None,
        }
    }
}

/// A Cholesky factorisation.
pub(crate) enum Factor {
    Dense(faer::linalg::solvers::Llt<f64>),
    Sparse(SparseLlt<usize, f64>),
}

impl Factor {
    pub(crate) fn solve(&self, rhs: &[f64]) -> Vec<f64> {
        let mut x = faer::Mat::<f64>::from_fn(rhs.len(), 1, |i, _| rhs[i]);
        match self {
            Factor::Dense(llt) => llt.solve_in_place(&mut x),
            Factor::Sparse(llt) => llt.solve_in_place(&mut x),
        }
        (0..rhs.len()).map(|i| x[(i, 0)]).collect()
    }

    /// The inverse of the factored matrix (the sparse one by solving against the identity).
    pub(crate) fn inverse(&self) -> DMatrix<f64> {
        let x = match self {
            Factor::Dense(llt) => llt.inverse(),
            Factor::Sparse(llt) => {
                let n = llt.nrows();
                let mut x = faer::Mat::<f64>::identity(n, n);
                llt.solve_in_place(&mut x);
                x
            }
        };
        DMatrix::from_fn(x.nrows(), x.ncols(), |i, j| x[(i, j)])
    }
}

/// The SVD did not converge.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("the singular value decomposition of a {rows} × {cols} Jacobian did not converge")]
pub(crate) struct SvdFailed {
    pub rows: usize,
    pub cols: usize,
}

/// Singular values of `m`, descending, padded with zeros to its column count.
pub(crate) fn singular_values(m: &faer::Mat<f64>) -> Result<Vec<f64>, SvdFailed> {
    let n = m.ncols();
    if m.nrows() == 0 || n == 0 {
        return Ok(vec![0.0; n]);
    }
    let mut s = m.singular_values().map_err(|_| failed(m))?;
    s.resize(n, 0.0);
    Ok(s)
}

/// Singular values (as [`singular_values`]) and right singular vectors of `m`.
pub(crate) fn right_singular(m: &faer::Mat<f64>) -> Result<(Vec<f64>, DMatrix<f64>), SvdFailed> {
    let n = m.ncols();
    if m.nrows() == 0 || n == 0 {
        return Ok((vec![0.0; n], DMatrix::identity(n, n)));
    }
    // The thin SVD keeps U at m × n (the full one would be m × m); with fewer rows than
    // columns only the full SVD gives all of V.
    let svd = if m.nrows() >= n {
        m.thin_svd()
    } else {
        m.svd()
    }
    .map_err(|_| failed(m))?;
    let s = svd.S().column_vector();
    let v = svd.V();
    let sv: Vec<f64> = (0..n)
        .map(|i| if i < s.nrows() { s[i] } else { 0.0 })
        .collect();
    Ok((sv, DMatrix::from_fn(n, n, |i, k| v[(i, k)])))
}

fn failed(m: &faer::Mat<f64>) -> SvdFailed {
    SvdFailed {
        rows: m.nrows(),
        cols: m.ncols(),
    }
}
