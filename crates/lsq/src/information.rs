//! What a set of residuals can tell about the parameters at one point: the whitened
//! identification Jacobian, the directions it cannot determine, and the covariance of the rest.
//!
//! At the true parameters of a simulation this is the Cramér–Rao bound of the design: for
//! residuals whitened by the true noise, no unbiased estimator has a smaller covariance than
//! `B·(BᵀJ̃ᵀJ̃B)⁻¹·Bᵀ` (priors in `J̃` make it the Bayesian bound). It is the same analysis a
//! [`crate::LevenbergMarquardt`] solve ends with, so a solver's reported covariance and a study's
//! bound agree by construction; pose selection asks the same question of candidate designs.

use nalgebra::DMatrix;

use crate::lm::{Covariance, LmError, SPARSE_THRESHOLD};
use crate::model::{Layout, Model};
use crate::normal::Reduction;
use crate::null_space::{Priors, null_space};
use crate::{NullDirection, ParameterBlock, Residuals};

/// See the module documentation (its source file).
#[derive(Debug, Clone)]
pub struct Information {
    /// Names of the free coordinates: the columns of [`Information::jacobian`].
    pub names: Vec<String>,
    /// The whitened data Jacobian (rows of every group, robust weights applied; priors
    /// excluded), `rows × names.len()`.
    pub jacobian: DMatrix<f64>,
    /// The priors' information per free coordinate, `1/σ²` (0 without a prior): the
    /// diagonal that `JᵀJ` gains from the priors (a design adds it to every pose set's).
    pub prior_precision: Vec<f64>,
    /// Directions neither the data nor the priors determine (held, as a solve holds them).
    pub null_space: Vec<NullDirection>,
    /// Directions the data alone do not determine; those not in [`Information::null_space`]
    /// only the priors fix. Equal to it without priors.
    pub data_null_space: Vec<NullDirection>,
    /// Covariance of the free coordinates with the null directions held; `None` when the
    /// reduced normal matrix is singular.
    pub covariance: Option<Covariance>,
}

impl Information {
    /// The standard deviation of the named coordinate, if it is free and the covariance exists.
    pub fn sigma(&self, name: &str) -> Option<f64> {
        let i = self.names.iter().position(|n| n == name)?;
        let c = self.covariance.as_ref()?;
        Some(c.matrix[(i, i)].max(0.0).sqrt())
    }

    /// Whether some null direction (of the data and the priors) moves the named coordinate
    /// (weight ≥ 0.05): such a coordinate is held, whatever its variance says.
    pub fn in_null_space(&self, name: &str) -> bool {
        moves(&self.null_space, name)
    }

    /// Whether some direction the data alone do not determine moves the named coordinate:
    /// without the priors it would be held.
    pub fn in_data_null_space(&self, name: &str) -> bool {
        moves(&self.data_null_space, name)
    }
}

fn moves(directions: &[NullDirection], name: &str) -> bool {
    directions
        .iter()
        .any(|d| d.weights.iter().any(|(n, _)| n == name))
}

/// The [`Information`] of `residuals` at `blocks`; `null_space_tolerance` as in
/// [`crate::LmSettings::null_space_tolerance`].
///
/// # Errors
/// [`LmError::Eval`] when the residuals cannot be evaluated, [`LmError::NoFreeParameters`],
/// [`LmError::Settings`] for a tolerance outside (0, 1), and [`LmError::NullSpace`] when the
/// rank analysis's SVD fails.
///
/// ```
/// use std::sync::Arc;
/// use armcal_lsq::*;
/// use nalgebra::DMatrix;
///
/// /// r = ((x − 3)/0.1, (x + y)/0.2): σ_x = 0.1, and y is known only through x + y.
/// struct Line(Vec<GroupSpec>);
/// impl Residuals for Line {
///     fn groups(&self) -> &[GroupSpec] { &self.0 }
///     fn evaluate(&self, b: &[ParameterBlock], r: &mut [f64], j: Option<&mut [Vec<DMatrix<f64>>]>) -> Result<(), EvalError> {
///         let (x, y) = (b[0].value[0], b[0].value[1]);
///         r[0] = (x - 3.0) / 0.1;
///         r[1] = (x + y) / 0.2;
///         if let Some(j) = j { j[0][0] = DMatrix::from_row_slice(2, 2, &[10.0, 0.0, 5.0, 5.0]); }
///         Ok(())
///     }
/// }
/// let residuals = Line(vec![GroupSpec { rows: 2, blocks: vec![0], loss: Loss::Trivial }]);
/// let blocks = vec![ParameterBlock::new("p", Arc::new(Euclidean(2)), vec![3.0, -3.0])];
/// let info = information(&residuals, &blocks, 1e-10)?;
/// assert_eq!(info.jacobian.shape(), (2, 2));
/// assert!(info.null_space.is_empty());
/// assert!((info.sigma("p.0").unwrap() - 0.1).abs() < 1e-12);
/// // σ_y² = σ_x² + (0.2)² : y = (x + y) − x.
/// assert!((info.sigma("p.1").unwrap() - (0.01f64 + 0.04).sqrt()).abs() < 1e-12);
/// # Ok::<(), LmError>(())
/// ```
pub fn information(
    residuals: &dyn Residuals,
    blocks: &[ParameterBlock],
    null_space_tolerance: f64,
) -> Result<Information, LmError> {
    if !(null_space_tolerance > 0.0 && null_space_tolerance < 1.0) {
        return Err(LmError::Settings(
            "null_space_tolerance",
            "expected a number in (0, 1)".into(),
        ));
    }
    let layout = Layout::new(blocks);
    if layout.n == 0 {
        return Err(LmError::NoFreeParameters);
    }
    // As `LinearSolver::Auto` chooses.
    let sparse = layout.n >= SPARSE_THRESHOLD;
    let model = Model::new(residuals, blocks, layout, sparse)?;
    let lin = model.linearize(blocks)?;
    let null = null_space(&model, &lin, null_space_tolerance, Priors::Included)
        .map_err(|e| LmError::NullSpace(e.to_string()))?;
    let data_null_space = if model.prior_held.iter().any(|p| *p) {
        null_space(&model, &lin, null_space_tolerance, Priors::Excluded)
            .map_err(|e| LmError::NullSpace(e.to_string()))?
            .directions
    } else {
        null.directions.clone()
    };
    let reduction = Reduction::new(&model.pattern, null.basis, sparse);
    let covariance = reduction
        .covariance(&reduction.assemble(&lin.normal))
        .map(|matrix| Covariance {
            names: model.layout.names.clone(),
            matrix,
        });

    // The dense Jacobian: each group's block matrices scattered into its rows.
    let rows: usize = model.groups().iter().map(|g| g.rows).sum();
    let mut jacobian = DMatrix::zeros(rows, model.layout.n);
    let mut row0 = 0;
    for (group, matrices) in model.groups().iter().zip(&lin.jacobians) {
        for (b, m) in group.blocks.iter().zip(matrices) {
            for (c, col) in model.layout.free(*b) {
                for r in 0..group.rows {
                    jacobian[(row0 + r, col)] += m[(r, c)];
                }
            }
        }
        row0 += group.rows;
    }
    let mut prior_precision = vec![0.0; model.layout.n];
    for (b, block) in blocks.iter().enumerate() {
        let Some(prior) = &block.prior else { continue };
        for (c, col) in model.layout.free(b) {
            prior_precision[col] = prior.sigma[c].powi(-2);
        }
    }
    Ok(Information {
        names: model.layout.names.clone(),
        jacobian,
        prior_precision,
        null_space: null.directions,
        data_null_space,
        covariance,
    })
}
