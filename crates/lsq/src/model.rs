//! The engine's view of a problem: which coordinates are free, and its linearisation at a point.

use nalgebra::DMatrix;

use crate::normal::{BlockNormal, Pattern};
use crate::null_space::Clusters;
use crate::{EvalError, GroupSpec, ParameterBlock, Residuals};

/// Which tangent coordinates are optimised, and their column in the Jacobian.
#[derive(Debug, Clone)]
pub(crate) struct Layout {
    /// Per block, per tangent coordinate: its column, if free.
    pub columns: Vec<Vec<Option<usize>>>,
    /// Number of free coordinates.
    pub n: usize,
    /// Names of the free coordinates.
    pub names: Vec<String>,
}

impl Layout {
    /// Free coordinates numbered block by block, so that a block's columns are consecutive.
    pub(crate) fn new(blocks: &[ParameterBlock]) -> Layout {
        let mut n = 0;
        let mut names = Vec::new();
        let columns = blocks
            .iter()
            .map(|b| {
                (0..b.manifold.tangent_dim())
                    .map(|i| {
                        b.is_free(i).then(|| {
                            names.push(
                                b.coordinate_names
                                    .get(i)
                                    .cloned()
                                    .unwrap_or_else(|| format!("{}.{i}", b.name)),
                            );
                            n += 1;
                            n - 1
                        })
                    })
                    .collect()
            })
            .collect();
        Layout { columns, n, names }
    }

    /// `(tangent index, column)` of the free coordinates of block `b`.
    pub(crate) fn free(&self, b: usize) -> impl Iterator<Item = (usize, usize)> + '_ {
        self.columns[b]
            .iter()
            .enumerate()
            .filter_map(|(c, col)| col.map(|col| (c, col)))
    }
}

/// A linearisation at one point.
#[derive(Debug, Clone)]
pub(crate) struct Linearization {
    /// Per group and block (the layout of [`Residuals::evaluate`]): the data Jacobian,
    /// weighted by the group's `√ρ'` like its residuals. The null-space analysis reads it.
    pub jacobians: Vec<Vec<DMatrix<f64>>>,
    /// `JᵀJ` and `Jᵀr` of data and priors.
    pub normal: BlockNormal,
    /// Residual rows (data and priors).
    pub rows: usize,
    /// The cost `½Σρ + ½Σprior²`.
    pub cost: f64,
    /// RMS of the raw whitened data residuals.
    pub data_rms: f64,
}

/// The residuals with what a solve computes about their structure once.
pub(crate) struct Model<'a> {
    residuals: &'a dyn Residuals,
    pub layout: Layout,
    /// The block sparsity of `JᵀJ`.
    pub pattern: Pattern,
    /// The clusters of the null-space analysis.
    pub clusters: Clusters,
    /// Solve the normal equations by sparse Cholesky.
    pub sparse: bool,
    /// Per free column, whether a prior with a finite σ holds it.
    pub prior_held: Vec<bool>,
}

impl<'a> Model<'a> {
    /// Checks the groups and clusters against the blocks.
    pub(crate) fn new(
        residuals: &'a dyn Residuals,
        blocks: &[ParameterBlock],
        layout: Layout,
        sparse: bool,
    ) -> Result<Model<'a>, EvalError> {
        let groups = residuals.groups();
        if let Some((g, b)) = groups.iter().enumerate().find_map(|(g, group)| {
            group
                .blocks
                .iter()
                .find(|b| **b >= blocks.len())
                .map(|b| (g, *b))
        }) {
            return Err(EvalError(format!(
                "group {g} names block {b} of {}",
                blocks.len()
            )));
        }
        let clusters = Clusters::new(residuals.clusters(), groups, &layout)?;
        let pattern = Pattern::new(&layout, groups);
        let mut prior_held = vec![false; layout.n];
        for (b, block) in blocks.iter().enumerate() {
            let Some(prior) = &block.prior else { continue };
            for (c, col) in layout.free(b) {
                prior_held[col] = prior.sigma.get(c).is_some_and(|s| s.is_finite());
            }
        }
        Ok(Model {
            prior_held,
            residuals,
            layout,
            pattern,
            clusters,
            sparse,
        })
    }

    pub(crate) fn groups(&self) -> &[GroupSpec] {
        self.residuals.groups()
    }

    /// Residuals, Jacobians and normal equations at `blocks`.
    pub(crate) fn linearize(&self, blocks: &[ParameterBlock]) -> Result<Linearization, EvalError> {
        let groups = self.groups();
        let data_rows: usize = groups.iter().map(|g| g.rows).sum();
        let mut raw = vec![0.0; data_rows];
        let mut jacobians: Vec<Vec<DMatrix<f64>>> = groups
            .iter()
            .map(|g| {
                g.blocks
                    .iter()
                    .map(|b| DMatrix::zeros(g.rows, blocks[*b].manifold.tangent_dim()))
                    .collect()
            })
            .collect();
        self.residuals
            .evaluate(blocks, &mut raw, Some(&mut jacobians))?;
        let mut normal = BlockNormal::zeros(&self.pattern);
        let mut scratch = (Vec::new(), Vec::new());
        let mut cost = 0.0;
        let mut sum_sq = 0.0;
        let mut row0 = 0;
        for (g, (group, jac)) in groups.iter().zip(&mut jacobians).enumerate() {
            if jac.iter().flat_map(|m| m.iter()).any(|v| !v.is_finite()) {
                return Err(EvalError(format!(
                    "the Jacobian of group {g} is not finite"
                )));
            }
            let rows = &mut raw[row0..row0 + group.rows];
            let s: f64 = rows.iter().map(|x| x * x).sum();
            sum_sq += s;
            let (rho, d_rho) = group.loss.evaluate(s);
            cost += 0.5 * rho;
            // Triggs' first-order correction: scale rows and Jacobian by √ρ'.
            let w = d_rho.max(0.0).sqrt();
            if w != 1.0 {
                rows.iter_mut().for_each(|v| *v *= w);
                jac.iter_mut().for_each(|m| *m *= w);
            }
            self.pattern
                .add_group(g, group, jac, rows, &mut normal, &mut scratch);
            row0 += group.rows;
        }
        normal.end_data(&self.pattern);
        let mut rows = data_rows;
        for (b, block) in blocks.iter().enumerate() {
            let Some(prior) = &block.prior else { continue };
            let mut d = vec![0.0; block.manifold.tangent_dim()];
            block.manifold.minus(&block.value, &prior.mean, &mut d);
            // ∂((x ⊞ δ) ⊟ μ)/∂δ: the identity only at the prior mean (on SO(3) and SE(3) the
            // right Jacobian inverse of x ⊟ μ), restricted to the free coordinates.
            let m = block.manifold.minus_jacobian(&block.value, &prior.mean);
            let free: Vec<(usize, usize)> = self.layout.free(b).collect();
            let mut jacobian = DMatrix::zeros(free.len(), free.len());
            let mut residual = vec![0.0; free.len()];
            for (i, &(c, _)) in free.iter().enumerate() {
                let r = d[c] / prior.sigma[c];
                residual[i] = r;
                for (k, &(c2, _)) in free.iter().enumerate() {
                    jacobian[(i, k)] = m[(c, c2)] / prior.sigma[c];
                }
                cost += 0.5 * r * r;
                rows += 1;
            }
            if !free.is_empty() {
                self.pattern.add_prior(b, &jacobian, &residual, &mut normal);
            }
        }
        let data_rms = if data_rows > 0 {
            (sum_sq / data_rows as f64).sqrt()
        } else {
            0.0
        };
        if !cost.is_finite() {
            return Err(EvalError(format!("the cost is not finite ({cost})")));
        }
        Ok(Linearization {
            jacobians,
            normal,
            rows,
            cost,
            data_rms,
        })
    }
}
