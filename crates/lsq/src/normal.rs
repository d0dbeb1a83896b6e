//! The Gauss–Newton normal equations `A·h = −g` (`A = J̃ᵀJ̃`, `g = J̃ᵀr̃`, priors included),
//! assembled group by group in block-sparse form, and their reduction `BᵀAB`, `Bᵀg` to the
//! coordinates the null-space analysis leaves free.
//!
//! The dense `rows × n` Jacobian is never formed: each group adds its `J̃_kᵀJ̃_l` into the dense
//! storage of the block pair `(k, l)`, whose place is fixed once per solve ([`Pattern`]).

use std::collections::HashMap;

use nalgebra::DMatrix;

use crate::GroupSpec;
use crate::linear::{Cholesky, Symmetric};
use crate::model::Layout;
use crate::null_space::Basis;

/// The block sparsity of `A` over the free coordinates, fixed for a solve: the block pairs
/// that meet in some group, and every block's diagonal (where priors and damping go).
///
/// Each pair `(I, J)` with `I ≥ J` has a dense column-major `d_I × d_J` storage (`d` = free
/// coordinates of a block); diagonal blocks are stored whole.
#[derive(Debug, Clone)]
pub(crate) struct Pattern {
    /// Per parameter block: its first column and its free tangent indices.
    blocks: Vec<(usize, Vec<usize>)>,
    /// Per group, `(slot k, slot l, offset)` for the slot pairs with `blocks[k] ≥ blocks[l]`.
    pairs: Vec<Vec<(usize, usize, usize)>>,
    /// Length of the block storage.
    len: usize,
    /// Per free column, the position of its diagonal entry in the block storage.
    diagonal: Vec<usize>,
    /// The lower triangle of `A` in compressed sparse columns (rows ascending, the diagonal
    /// first), with each entry's position in the block storage.
    pub(crate) col_ptr: Vec<usize>,
    pub(crate) row_idx: Vec<usize>,
    pub(crate) source: Vec<usize>,
}

impl Pattern {
    pub(crate) fn new(layout: &Layout, groups: &[GroupSpec]) -> Pattern {
        let blocks: Vec<(usize, Vec<usize>)> = (0..layout.columns.len())
            .map(|b| {
                let free: Vec<(usize, usize)> = layout.free(b).collect();
                let first = free.first().map_or(0, |f| f.1);
                (first, free.into_iter().map(|f| f.0).collect())
            })
            .collect();
        let dim = |b: usize| blocks[b].1.len();
        let mut offsets: HashMap<(usize, usize), usize> = HashMap::new();
        let mut len = 0;
        let mut place = |i: usize, j: usize, len: &mut usize| {
            *offsets.entry((i, j)).or_insert_with(|| {
                *len += dim(i) * dim(j);
                *len - dim(i) * dim(j)
            })
        };
        for b in (0..blocks.len()).filter(|b| dim(*b) > 0) {
            place(b, b, &mut len);
        }
        let pairs = groups
            .iter()
            .map(|group| {
                let mut pairs = Vec::new();
                for (k, &i) in group.blocks.iter().enumerate() {
                    for (l, &j) in group.blocks.iter().enumerate() {
                        if i >= j && dim(i) > 0 && dim(j) > 0 {
                            pairs.push((k, l, place(i, j, &mut len)));
                        }
                    }
                }
                pairs
            })
            .collect();
        // Column block J holds the pairs (I, J), I ≥ J, in ascending I: the rows of a column.
        let mut below: Vec<Vec<(usize, usize)>> = vec![Vec::new(); blocks.len()];
        for (&(i, j), &offset) in &offsets {
            below[j].push((i, offset));
        }
        let (mut col_ptr, mut row_idx, mut source) = (vec![0], Vec::new(), Vec::new());
        let mut diagonal = vec![0; layout.n];
        for (j, pairs) in below.iter_mut().enumerate() {
            pairs.sort_unstable();
            let (first_j, dj) = (blocks[j].0, dim(j));
            for b in 0..dj {
                for &(i, offset) in pairs.iter() {
                    let (first_i, di) = (blocks[i].0, dim(i));
                    let start = if i == j { b } else { 0 };
                    for a in start..di {
                        row_idx.push(first_i + a);
                        source.push(offset + a + b * di);
                    }
                    if i == j {
                        diagonal[first_j + b] = offset + b + b * dj;
                    }
                }
                col_ptr.push(row_idx.len());
            }
        }
        Pattern {
            blocks,
            pairs,
            len,
            diagonal,
            col_ptr,
            row_idx,
            source,
        }
    }

    /// Adds group `g`'s `J̃_kᵀJ̃_l` and `J̃ᵀr̃` (weighted Jacobians and residuals).
    ///
    /// The group's free columns are gathered row-major into `scratch.0` (`rows × D`), their
    /// `J̃ᵀJ̃` (`D × D`) formed as a sum of outer products of rows in `scratch.1`, then
    /// scattered into the block storage: contiguous inner loops over the group's coordinates.
    pub(crate) fn add_group(
        &self,
        g: usize,
        group: &GroupSpec,
        jacobians: &[DMatrix<f64>],
        r: &[f64],
        normal: &mut BlockNormal,
        scratch: &mut (Vec<f64>, Vec<f64>),
    ) {
        let rows = group.rows;
        let free = |k: usize| &self.blocks[group.blocks[k]].1;
        let mut starts = Vec::with_capacity(group.blocks.len() + 1);
        starts.push(0);
        for k in 0..group.blocks.len() {
            starts.push(starts[k] + free(k).len());
        }
        let d = starts[group.blocks.len()];
        let (j, h) = scratch;
        j.clear();
        j.resize(rows * d, 0.0);
        for (k, jac) in jacobians.iter().enumerate() {
            for (a, &c) in free(k).iter().enumerate() {
                let column = &jac.as_slice()[c * rows..(c + 1) * rows];
                for (i, v) in column.iter().enumerate() {
                    j[i * d + starts[k] + a] = *v;
                }
            }
        }
        h.clear();
        h.resize(d * d, 0.0);
        for (row, ri) in j.chunks_exact(d).zip(r) {
            for (a, va) in row.iter().enumerate() {
                for (hb, vb) in h[a * d..(a + 1) * d].iter_mut().zip(row) {
                    *hb += va * vb;
                }
            }
            for (k, &block) in group.blocks.iter().enumerate() {
                let first = self.blocks[block].0;
                for a in 0..free(k).len() {
                    normal.g[first + a] += row[starts[k] + a] * ri;
                }
            }
        }
        for &(k, l, offset) in &self.pairs[g] {
            let (dk, dl) = (free(k).len(), free(l).len());
            let out = &mut normal.a[offset..offset + dk * dl];
            for b in 0..dl {
                for a in 0..dk {
                    out[a + b * dk] += h[(starts[k] + a) * d + starts[l] + b];
                }
            }
        }
    }

    /// Adds the prior rows `r` of block `b` with Jacobian `j` (free × free coordinates of
    /// the block): `jᵀj` into its diagonal block, `jᵀr` into the gradient.
    pub(crate) fn add_prior(
        &self,
        b: usize,
        j: &DMatrix<f64>,
        r: &[f64],
        normal: &mut BlockNormal,
    ) {
        let (first, free) = &self.blocks[b];
        let d = free.len();
        let offset = self.diagonal[*first];
        let jtj = j.transpose() * j;
        for col in 0..d {
            for row in 0..d {
                normal.a[offset + row + col * d] += jtj[(row, col)];
            }
            normal.g[first + col] += (0..d).map(|i| j[(i, col)] * r[i]).sum::<f64>();
        }
    }

    /// Free columns.
    fn n(&self) -> usize {
        self.diagonal.len()
    }
}

/// `A` in the block storage of a [`Pattern`], `g`, and the data part of `A`'s diagonal.
#[derive(Debug, Clone)]
pub(crate) struct BlockNormal {
    a: Vec<f64>,
    g: Vec<f64>,
    /// `diag(J̃ᵀJ̃)` of the data rows: the squared column norms of the data Jacobian.
    pub data_diagonal: Vec<f64>,
}

impl BlockNormal {
    pub(crate) fn zeros(pattern: &Pattern) -> BlockNormal {
        BlockNormal {
            a: vec![0.0; pattern.len],
            g: vec![0.0; pattern.n()],
            data_diagonal: Vec::new(),
        }
    }

    /// Records the data diagonal, before priors are added.
    pub(crate) fn end_data(&mut self, pattern: &Pattern) {
        self.data_diagonal = pattern.diagonal.iter().map(|&p| self.a[p]).collect();
    }
}

/// Where an entry of `BᵀAB` comes from (`c` = column scales, `P` pinned, `Q` the rest).
#[derive(Debug, Clone, Copy)]
enum Source {
    /// Pinned–pinned: `A[i, j]/(c_i·c_j)`, from the block storage.
    Pinned { at: usize, factor: f64 },
    /// Pinned row `p` (index among the pinned columns coupled to `Q`) of `A_PQ·B_Q`, over `c_p`,
    /// column `k`.
    Coupling { p: usize, k: usize, factor: f64 },
    /// `B_Qᵀ·A_QQ·B_Q` at `(k, l)`.
    Inner { k: usize, l: usize },
}

/// The structure of the reduced normal equations `BᵀAB·y = −Bᵀg` for one basis (fixed for an
/// LM run), and their Cholesky solver with its symbolic factorisation done once.
///
/// Reduced coordinates: the pinned columns first, in order, then the `r_Q` coordinates of `Q`.
/// Pinned–pinned entries pass through (scaled); only entries touching `Q` are transformed, by
/// small dense products, so nothing costs `n²` unless `Q` is large.
pub(crate) struct Reduction {
    basis: Basis,
    col_ptr: Vec<usize>,
    sources: Vec<Source>,
    /// `(k, l, position)` of `A_QQ`, both triangles.
    qq: Vec<(usize, usize, usize)>,
    /// `(p, k, position)` of `A_PQ` (`p` indexes `coupled`).
    pq: Vec<(usize, usize, usize)>,
    /// The pinned columns with an entry in a column of `Q`.
    coupled: usize,
    cholesky: Cholesky,
}

impl Reduction {
    pub(crate) fn new(pattern: &Pattern, basis: Basis, sparse: bool) -> Reduction {
        let n = pattern.n();
        let pinned = basis.pinned_count();
        let mut q_index = vec![None; n];
        for (k, &j) in basis.q.iter().enumerate() {
            q_index[j] = Some(k);
        }
        // Scan A's lower triangle once for the entries that touch Q.
        let (mut qq, mut pq) = (Vec::new(), Vec::new());
        let mut coupled_index = vec![None; n];
        let mut coupled = 0;
        let mut couple = |p: usize, k: usize, at: usize, pq: &mut Vec<_>| {
            let c = *coupled_index[p].get_or_insert_with(|| {
                coupled += 1;
                coupled - 1
            });
            pq.push((c, k, at));
        };
        for j in 0..n {
            for e in pattern.col_ptr[j]..pattern.col_ptr[j + 1] {
                let (i, at) = (pattern.row_idx[e], pattern.source[e]);
                match (q_index[i], q_index[j]) {
                    (Some(k), Some(l)) => {
                        qq.push((k, l, at));
                        if k != l {
                            qq.push((l, k, at));
                        }
                    }
                    (Some(k), None) => couple(j, k, at, &mut pq),
                    (None, Some(l)) => couple(i, l, at, &mut pq),
                    (None, None) => {}
                }
            }
        }
        let r_q = basis.b_q.ncols();
        let m = pinned + r_q;
        let (mut col_ptr, mut row_idx, mut sources) = (vec![0], Vec::new(), Vec::new());
        for j in (0..n).filter(|j| basis.reduced[*j].is_some()) {
            let cj = basis.scale[j];
            for e in pattern.col_ptr[j]..pattern.col_ptr[j + 1] {
                let i = pattern.row_idx[e];
                if let Some(ri) = basis.reduced[i] {
                    row_idx.push(ri);
                    sources.push(Source::Pinned {
                        at: pattern.source[e],
                        factor: 1.0 / (basis.scale[i] * cj),
                    });
                }
            }
            if let Some(p) = coupled_index[j] {
                for k in 0..r_q {
                    row_idx.push(pinned + k);
                    sources.push(Source::Coupling {
                        p,
                        k,
                        factor: 1.0 / cj,
                    });
                }
            }
            col_ptr.push(row_idx.len());
        }
        for l in 0..r_q {
            for k in l..r_q {
                row_idx.push(pinned + k);
                sources.push(Source::Inner { k, l });
            }
            col_ptr.push(row_idx.len());
        }
        let cholesky = Cholesky::new(m, col_ptr.clone(), row_idx, sparse);
        Reduction {
            basis,
            col_ptr,
            sources,
            qq,
            pq,
            coupled,
            cholesky,
        }
    }

    pub(crate) fn basis(&self) -> &Basis {
        &self.basis
    }

    /// `BᵀAB` and `Bᵀg` of a linearisation.
    pub(crate) fn assemble(&self, full: &BlockNormal) -> Normal {
        let basis = &self.basis;
        let (t, s) = if basis.q.is_empty() {
            (DMatrix::zeros(0, 0), DMatrix::zeros(0, 0))
        } else {
            let q = basis.q.len();
            let mut a_qq = DMatrix::zeros(q, q);
            for &(k, l, at) in &self.qq {
                a_qq[(k, l)] = full.a[at];
            }
            let mut a_pq = DMatrix::zeros(self.coupled, q);
            for &(p, k, at) in &self.pq {
                a_pq[(p, k)] = full.a[at];
            }
            let b = &basis.b_q;
            (a_pq * b, b.transpose() * a_qq * b)
        };
        let values: Vec<f64> = self
            .sources
            .iter()
            .map(|source| match *source {
                Source::Pinned { at, factor } => full.a[at] * factor,
                Source::Coupling { p, k, factor } => t[(p, k)] * factor,
                Source::Inner { k, l } => s[(k, l)],
            })
            .collect();
        let diagonal: Vec<f64> = self.col_ptr[..self.col_ptr.len() - 1]
            .iter()
            .map(|&e| values[e])
            .collect();
        Normal {
            a: self.cholesky.matrix(values),
            max_diagonal: diagonal.iter().copied().fold(0.0, f64::max),
            diagonal,
            g: basis.reduce(&full.g),
        }
    }

    /// Solves `(BᵀAB + μ·D)·h = −Bᵀg` by Cholesky; `None` if not positive definite.
    pub(crate) fn solve_damped(&self, normal: &Normal, mu: f64) -> Option<Vec<f64>> {
        let shift: Vec<f64> = (0..normal.diagonal.len())
            .map(|i| mu * normal.damping_diagonal(i))
            .collect();
        let factor = self.cholesky.factor(&normal.a, &shift)?;
        let rhs: Vec<f64> = normal.g.iter().map(|v| -v).collect();
        let h = factor.solve(&rhs);
        h.iter().all(|v| v.is_finite()).then_some(h)
    }

    /// `B·(BᵀAB)⁻¹·Bᵀ`: the covariance of the free coordinates; `None` if `BᵀAB` is singular.
    pub(crate) fn covariance(&self, normal: &Normal) -> Option<DMatrix<f64>> {
        let no_shift = vec![0.0; normal.diagonal.len()];
        let inverse = self.cholesky.factor(&normal.a, &no_shift)?.inverse();
        inverse
            .iter()
            .all(|v| v.is_finite())
            .then(|| self.basis.congruence(&inverse))
    }
}

/// The reduced normal equations of one linearisation.
pub(crate) struct Normal {
    a: Symmetric,
    diagonal: Vec<f64>,
    max_diagonal: f64,
    g: Vec<f64>,
}

impl Normal {
    pub(crate) fn max_diagonal(&self) -> f64 {
        self.max_diagonal
    }

    pub(crate) fn gradient_inf_norm(&self) -> f64 {
        self.g.iter().map(|v| v.abs()).fold(0.0, f64::max)
    }

    /// Marquardt's scaling: D = diag(A), floored so that a zero column still gets damped.
    fn damping_diagonal(&self, i: usize) -> f64 {
        self.diagonal[i].max(1e-12 * self.max_diagonal).max(1e-300)
    }

    /// `hᵀ(μ·D·h − g)`: twice the decrease the damped model predicts.
    pub(crate) fn predicted_decrease(&self, h: &[f64], mu: f64) -> f64 {
        h.iter()
            .enumerate()
            .map(|(i, hi)| hi * (mu * self.damping_diagonal(i) * hi - self.g[i]))
            .sum()
    }
}
