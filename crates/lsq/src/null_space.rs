//! The directions of the free coordinates that the data do not determine, found cluster by
//! cluster, and the step basis that keeps them at their initial values.
//!
//! Why clusters suffice: a vector `v` is in `null(J)` (the data Jacobian, priors excluded) iff
//! `J_c·v_c = 0` for every cluster `c`, where `J_c` are the rows of `c`'s groups and `v_c` the
//! coordinates those groups touch (their rows see no other). So if the columns of `J_c` that
//! are not yet known to vanish have full column rank, `v` vanishes there too: the cluster
//! *pins* them. Starting from nothing pinned, each locally full-rank cluster pins its columns,
//! which can make more clusters decisive (a chain anchored at one end is pinned link by
//! link). At the fixpoint, with `Q` the columns nobody pinned,
//! `null(J) = {v : v_pinned = 0, J_Q·v_Q = 0}`, and the dense SVD of `J_Q` (column-scaled, as
//! Ceres' and the textbook rank analyses scale it) gives its directions. When `Q` is empty —
//! the common case — there is no SVD of anything larger than a cluster.
//!
//! Cost: each cluster is examined once, and again only when another pins one of its columns,
//! so the analysis is linear in the number of clusters of bounded size, plus the SVD of `J_Q`.
//!
//! Rank is decided per (column-scaled) cluster with the tolerance of the global analysis, so a
//! direction that is weak only through many clusters together (conditioning decaying along a
//! long chain) shows in the covariance rather than as a null direction. A cluster whose SVD
//! fails counts as not full rank, which leaves its columns to the SVD of `J_Q`; if that one
//! fails, the analysis fails ([`SvdFailed`]) instead of declaring every direction unobservable.

use std::collections::{BTreeMap, VecDeque};

use nalgebra::{DMatrix, DVector};
use serde::Serialize;

use crate::linear::{SvdFailed, right_singular, singular_values};
use crate::model::{Layout, Linearization, Model};
use crate::{EvalError, GroupSpec};

/// A direction of the free coordinates that the data do not determine.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NullDirection {
    /// Scaled singular value relative to the largest (of the columns that no cluster
    /// determines on its own).
    pub relative_singular_value: f64,
    /// The coordinates involved, with weights (unit vector in scaled coordinates), largest
    /// first; weights below 0.05 are left out.
    pub weights: Vec<(String, f64)>,
}

/// The clusters of [`crate::Residuals::clusters`] and the free columns they touch.
#[derive(Debug, Clone)]
pub(crate) struct Clusters {
    /// Groups of each cluster (clusters in ascending id).
    groups: Vec<Vec<usize>>,
    /// Free columns each cluster touches, ascending.
    columns: Vec<Vec<usize>>,
    /// Clusters touching each free column.
    of_column: Vec<Vec<usize>>,
}

impl Clusters {
    pub(crate) fn new(
        ids: Option<&[usize]>,
        groups: &[GroupSpec],
        layout: &Layout,
    ) -> Result<Clusters, EvalError> {
        let members: Vec<Vec<usize>> = match ids {
            None => vec![(0..groups.len()).collect()],
            Some(ids) if ids.len() != groups.len() => {
                return Err(EvalError(format!(
                    "clusters() gives {} ids for {} groups",
                    ids.len(),
                    groups.len()
                )));
            }
            Some(ids) => {
                let mut by_id: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
                for (g, id) in ids.iter().enumerate() {
                    by_id.entry(*id).or_default().push(g);
                }
                by_id.into_values().collect()
            }
        };
        let columns: Vec<Vec<usize>> = members
            .iter()
            .map(|gs| {
                let mut cols: Vec<usize> = gs
                    .iter()
                    .flat_map(|g| &groups[*g].blocks)
                    .flat_map(|b| layout.free(*b).map(|(_, col)| col))
                    .collect();
                cols.sort_unstable();
                cols.dedup();
                cols
            })
            .collect();
        let mut of_column = vec![Vec::new(); layout.n];
        for (c, cols) in columns.iter().enumerate() {
            for &j in cols {
                of_column[j].push(c);
            }
        }
        Ok(Clusters {
            groups: members,
            columns,
            of_column,
        })
    }
}

/// The step basis `δ = B·y`. A pinned column `j` moves along itself in its column-scaled
/// coordinate (`δ_j = y_j / c_j`, `c_j` the norm of its data column); the columns `Q` move
/// by `δ_Q = B_Q·y_Q`, `B_Q` spanning the observable directions of `Q`, after the pinned
/// reduced coordinates.
///
/// A diagonal scaling does not change the Levenberg–Marquardt steps under Marquardt's damping
/// `D = diag(BᵀAB)`; it keeps the initial damping `τ·max D` and the scaled-step test
/// independent of the units of the coordinates.
#[derive(Debug, Clone)]
pub(crate) struct Basis {
    /// `c_j` per free column (1 where the data column vanishes).
    pub scale: Vec<f64>,
    /// The reduced coordinate of each pinned column.
    pub reduced: Vec<Option<usize>>,
    /// The columns not pinned, ascending.
    pub q: Vec<usize>,
    /// `|Q| × r_Q`.
    pub b_q: DMatrix<f64>,
}

impl Basis {
    fn new(scale: Vec<f64>, q: Vec<usize>, b_q: DMatrix<f64>) -> Basis {
        let mut in_q = vec![false; scale.len()];
        q.iter().for_each(|j| in_q[*j] = true);
        let mut next = 0;
        let reduced = in_q
            .iter()
            .map(|q| {
                (!q).then(|| {
                    next += 1;
                    next - 1
                })
            })
            .collect();
        Basis {
            scale,
            reduced,
            q,
            b_q,
        }
    }

    /// Every column pinned.
    fn diagonal(scale: Vec<f64>) -> Basis {
        Basis::new(scale, Vec::new(), DMatrix::zeros(0, 0))
    }

    pub(crate) fn pinned_count(&self) -> usize {
        self.scale.len() - self.q.len()
    }

    /// `δ = B·y`.
    pub(crate) fn step(&self, y: &[f64]) -> Vec<f64> {
        let mut delta: Vec<f64> = (0..self.scale.len())
            .map(|j| self.reduced[j].map_or(0.0, |r| y[r] / self.scale[j]))
            .collect();
        if !self.q.is_empty() {
            let dq = &self.b_q * DVector::from_column_slice(&y[self.pinned_count()..]);
            for (k, &j) in self.q.iter().enumerate() {
                delta[j] = dq[k];
            }
        }
        delta
    }

    /// `Bᵀ·g`.
    pub(crate) fn reduce(&self, g: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; self.pinned_count()];
        for (j, r) in self.reduced.iter().enumerate() {
            if let Some(r) = r {
                out[*r] = g[j] / self.scale[j];
            }
        }
        let gq = DVector::from_iterator(self.q.len(), self.q.iter().map(|j| g[*j]));
        out.extend((self.b_q.transpose() * gq).iter());
        out
    }

    /// `B·X·Bᵀ` for a reduced `X`, by the structure of `B`: `O(n²)` plus products with `B_Q`.
    pub(crate) fn congruence(&self, x: &DMatrix<f64>) -> DMatrix<f64> {
        let (n, p, r_q) = (self.scale.len(), self.pinned_count(), self.b_q.ncols());
        let mut out = DMatrix::zeros(n, n);
        for (j, rj) in self.reduced.iter().enumerate() {
            let Some(rj) = rj else { continue };
            for (i, ri) in self.reduced.iter().enumerate() {
                if let Some(ri) = ri {
                    out[(i, j)] = x[(*ri, *rj)] / (self.scale[i] * self.scale[j]);
                }
            }
        }
        if self.q.is_empty() {
            return out;
        }
        // Q rows against pinned columns (and, by symmetry, the transpose), then Q against Q.
        let xq = &self.b_q * x.rows(p, r_q);
        let qq = xq.columns(p, r_q) * self.b_q.transpose();
        for (k, &i) in self.q.iter().enumerate() {
            for (j, rj) in self.reduced.iter().enumerate() {
                if let Some(rj) = rj {
                    let v = xq[(k, *rj)] / self.scale[j];
                    out[(i, j)] = v;
                    out[(j, i)] = v;
                }
            }
            for (l, &j) in self.q.iter().enumerate() {
                out[(i, j)] = qq[(k, l)];
            }
        }
        out
    }
}

/// The unobservable directions and the basis that holds them.
#[derive(Debug, Clone)]
pub(crate) struct NullSpace {
    pub directions: Vec<NullDirection>,
    pub basis: Basis,
}

const NONE: usize = usize::MAX;

/// Whether the priors take part in the analysis.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Priors {
    /// The null space of the data and the priors together: the directions a solve must hold.
    Included,
    /// The null space of the data alone: what the data cannot determine without the priors.
    Excluded,
}

/// The null space of the data Jacobian of `lin` (see the module documentation), with or
/// without the priors' rows.
///
/// A prior row `(x ⊟ μ)_j/σ_j` has the Jacobian `J_r⁻¹(x ⊟ μ)_j/σ_j`, the unit row `e_j/σ_j` at
/// the prior mean: so with [`Priors::Included`] a coordinate with a finite prior σ is
/// determined (pinned before any cluster is examined), and a combination that only a prior
/// fixes (a link offset against a camera position) is free to move, as the prior wants.
pub(crate) fn null_space(
    model: &Model<'_>,
    lin: &Linearization,
    tolerance: f64,
    priors: Priors,
) -> Result<NullSpace, SvdFailed> {
    let layout = &model.layout;
    let n = layout.n;
    let norms: Vec<f64> = lin
        .normal
        .data_diagonal
        .iter()
        .map(|d| d.max(0.0).sqrt())
        .collect();
    let scale = floor_zero_norms(norms);
    let mut pinned = match priors {
        Priors::Included => model.prior_held.clone(),
        Priors::Excluded => vec![false; n],
    };
    // With one cluster its SVD would be the one of J_Q below: go there directly.
    if model.clusters.groups.len() > 1 {
        pin(model, lin, tolerance, &mut pinned);
    }
    let q: Vec<usize> = (0..n).filter(|j| !pinned[*j]).collect();
    if q.is_empty() {
        return Ok(NullSpace {
            directions: Vec::new(),
            basis: Basis::diagonal(scale),
        });
    }
    let mut position = vec![NONE; n];
    for (k, &j) in q.iter().enumerate() {
        position[j] = k;
    }
    let groups: Vec<usize> = (0..model.groups().len())
        .filter(|g| touches(model, *g, &position))
        .collect();
    let mut jq = restricted(model, lin, &groups, &position, q.len());
    for (k, &j) in q.iter().enumerate() {
        jq.col_mut(k).iter_mut().for_each(|v| *v /= scale[j]);
    }
    let (sv, v) = right_singular(&jq)?;
    let smax = sv.first().copied().unwrap_or(0.0);
    let mut observable = Vec::new();
    let mut directions = Vec::new();
    for (k, s) in sv.iter().enumerate() {
        let col = v.column(k);
        if *s > tolerance * smax {
            observable.push(k);
            continue;
        }
        let mut weights: Vec<(String, f64)> = col
            .iter()
            .enumerate()
            .filter(|(_, w)| w.abs() >= 0.05)
            .map(|(i, w)| (layout.names[q[i]].clone(), *w))
            .collect();
        weights.sort_by(|a, b| b.1.abs().total_cmp(&a.1.abs()));
        // A sign convention so that reports are reproducible: largest weight positive.
        if weights.first().is_some_and(|w| w.1 < 0.0) {
            weights.iter_mut().for_each(|w| w.1 = -w.1);
        }
        directions.push(NullDirection {
            relative_singular_value: if smax > 0.0 { s / smax } else { 0.0 },
            weights,
        });
    }
    if directions.is_empty() {
        return Ok(NullSpace {
            directions,
            basis: Basis::diagonal(scale),
        });
    }
    // δ_Q = C_Q⁻¹·V_obs·y keeps every step away from the null directions.
    let b_q = DMatrix::from_fn(q.len(), observable.len(), |i, k| {
        v[(i, observable[k])] / scale[q[i]]
    });
    Ok(NullSpace {
        directions,
        basis: Basis::new(scale, q, b_q),
    })
}

/// Column norms, with those negligible against the largest replaced by 1 (a zero column stays
/// zero after scaling and shows as a null direction).
fn floor_zero_norms(norms: Vec<f64>) -> Vec<f64> {
    let max = norms.iter().copied().fold(0.0, f64::max);
    norms
        .into_iter()
        .map(|s| if s > 1e-12 * max.max(1e-300) { s } else { 1.0 })
        .collect()
}

/// Marks the columns that the clusters determine, to the fixpoint.
fn pin(model: &Model<'_>, lin: &Linearization, tolerance: f64, pinned: &mut [bool]) {
    let clusters = &model.clusters;
    let mut position = vec![NONE; pinned.len()];
    let mut queue: VecDeque<usize> = (0..clusters.groups.len()).collect();
    let mut queued = vec![true; clusters.groups.len()];
    while let Some(c) = queue.pop_front() {
        queued[c] = false;
        let open: Vec<usize> = clusters.columns[c]
            .iter()
            .copied()
            .filter(|j| !pinned[*j])
            .collect();
        if open.is_empty() {
            continue;
        }
        for (k, &j) in open.iter().enumerate() {
            position[j] = k;
        }
        let groups: Vec<usize> = clusters.groups[c]
            .iter()
            .copied()
            .filter(|g| touches(model, *g, &position))
            .collect();
        let determined = full_column_rank(
            restricted(model, lin, &groups, &position, open.len()),
            tolerance,
        );
        for &j in &open {
            position[j] = NONE;
        }
        if determined {
            for &j in &open {
                pinned[j] = true;
                for &d in &clusters.of_column[j] {
                    if !queued[d] && d != c {
                        queued[d] = true;
                        queue.push_back(d);
                    }
                }
            }
        }
    }
}

/// Whether the column-scaled `m` has `σ_min > tolerance·σ_max`; a failed SVD answers no.
fn full_column_rank(mut m: faer::Mat<f64>, tolerance: f64) -> bool {
    if m.nrows() < m.ncols() {
        return false;
    }
    let norms: Vec<f64> = (0..m.ncols()).map(|j| m.col(j).norm_l2()).collect();
    let max = norms.iter().copied().fold(0.0, f64::max);
    // (The Jacobian is finite: linearize rejects it otherwise.)
    if norms.iter().any(|s| *s <= 1e-12 * max) {
        return false;
    }
    for (j, s) in norms.iter().enumerate() {
        m.col_mut(j).iter_mut().for_each(|v| *v /= s);
    }
    match singular_values(&m) {
        Ok(s) => s.last().is_some_and(|min| *min > tolerance * s[0]),
        Err(_) => false,
    }
}

/// Whether group `g` touches a column with a position.
fn touches(model: &Model<'_>, g: usize, position: &[usize]) -> bool {
    model.groups()[g]
        .blocks
        .iter()
        .any(|b| model.layout.free(*b).any(|(_, col)| position[col] != NONE))
}

/// The weighted data Jacobian restricted to `groups`' rows and the columns with a position.
fn restricted(
    model: &Model<'_>,
    lin: &Linearization,
    groups: &[usize],
    position: &[usize],
    cols: usize,
) -> faer::Mat<f64> {
    let specs = model.groups();
    let rows = groups.iter().map(|g| specs[*g].rows).sum();
    let mut m = faer::Mat::<f64>::zeros(rows, cols);
    let mut row0 = 0;
    for &g in groups {
        for (k, &b) in specs[g].blocks.iter().enumerate() {
            let jac = &lin.jacobians[g][k];
            for (c, col) in model.layout.free(b) {
                if position[col] != NONE {
                    for i in 0..specs[g].rows {
                        m[(row0 + i, position[col])] += jac[(i, c)];
                    }
                }
            }
        }
        row0 += specs[g].rows;
    }
    m
}
