//! Parameter blocks, residual groups and robust losses.

use std::sync::Arc;

use nalgebra::DMatrix;

use crate::Manifold;

/// A Gaussian prior on a parameter block: `(x ⊟ mean)_i / sigma_i` for each tangent coordinate.
#[derive(Debug, Clone, PartialEq)]
pub struct Prior {
    /// The prior mean (ambient storage).
    pub mean: Vec<f64>,
    /// One standard deviation per tangent coordinate.
    pub sigma: Vec<f64>,
}

/// One block of parameters on a manifold.
#[derive(Debug, Clone)]
pub struct ParameterBlock {
    /// The block's name (`active.base`, `passive.kinematics`).
    pub name: String,
    /// Its manifold.
    pub manifold: Arc<dyn Manifold>,
    /// The current value (ambient storage).
    pub value: Vec<f64>,
    /// Whether the whole block is held constant.
    pub fixed: bool,
    /// Tangent coordinates held constant (as Ceres' `SubsetManifold`); empty means none.
    pub frozen: Vec<bool>,
    /// An optional prior.
    pub prior: Option<Prior>,
    /// A name per tangent coordinate (`active.base.rot_x`, `passive.link2.beta`).
    pub coordinate_names: Vec<String>,
}

impl ParameterBlock {
    /// A free block without prior, its coordinates named `<name>.<i>`.
    pub fn new(name: impl Into<String>, manifold: Arc<dyn Manifold>, value: Vec<f64>) -> Self {
        let name = name.into();
        let coordinate_names = (0..manifold.tangent_dim())
            .map(|i| format!("{name}.{i}"))
            .collect();
        ParameterBlock {
            name,
            manifold,
            value,
            fixed: false,
            frozen: Vec::new(),
            prior: None,
            coordinate_names,
        }
    }

    /// Whether tangent coordinate `i` is optimised.
    pub fn is_free(&self, i: usize) -> bool {
        !self.fixed && !self.frozen.get(i).copied().unwrap_or(false)
    }
}

/// A robust loss `ρ(s)` of the squared norm `s = ‖r‖²` of a residual group.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Deserialize, serde::Serialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum Loss {
    /// `ρ(s) = s`.
    #[default]
    Trivial,
    /// `ρ(s) = s` for `s ≤ c²`, `2c√s − c²` beyond (c = `scale`, in units of the whitened residual).
    Huber {
        /// The threshold c.
        scale: f64,
    },
    /// `ρ(s) = c²·ln(1 + s/c²)`.
    Cauchy {
        /// The scale c.
        scale: f64,
    },
}

impl Loss {
    /// `(ρ(s), ρ'(s))`.
    ///
    /// ```
    /// use armcal_lsq::Loss;
    /// assert_eq!(Loss::Trivial.evaluate(4.0), (4.0, 1.0));
    /// assert_eq!(Loss::Huber { scale: 1.0 }.evaluate(4.0), (3.0, 0.5));
    /// ```
    pub fn evaluate(&self, s: f64) -> (f64, f64) {
        match *self {
            Loss::Trivial => (s, 1.0),
            Loss::Huber { scale } => {
                let c2 = scale * scale;
                if s <= c2 {
                    (s, 1.0)
                } else {
                    let r = s.sqrt();
                    (2.0 * scale * r - c2, scale / r)
                }
            }
            Loss::Cauchy { scale } => {
                let c2 = scale * scale;
                (c2 * (1.0 + s / c2).ln(), 1.0 / (1.0 + s / c2))
            }
        }
    }
}

/// A group of residual rows that share a loss and touch the same parameter blocks (a Ceres
/// residual block).
#[derive(Debug, Clone, PartialEq)]
pub struct GroupSpec {
    /// Residual rows.
    pub rows: usize,
    /// The parameter blocks the rows depend on.
    pub blocks: Vec<usize>,
    /// The robust loss of the group.
    pub loss: Loss,
}

/// An evaluation failure (a residual could not be computed at these parameters).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("residual evaluation failed: {0}")]
pub struct EvalError(pub String);

/// The residuals of a least-squares problem, evaluated all at once so that a model can decode
/// its parameters once per evaluation.
///
/// Residuals are whitened (divided by their standard deviations) by the implementation.
/// Jacobians are with respect to the TANGENT of each block (`x ⊞ δ`), one matrix of
/// `rows × tangent_dim` per (group, block) in the order of [`GroupSpec::blocks`].
pub trait Residuals: Send + Sync {
    /// The groups, in the order their rows are stacked.
    fn groups(&self) -> &[GroupSpec];

    /// Evaluates every group at `blocks`.
    fn evaluate(
        &self,
        blocks: &[ParameterBlock],
        residuals: &mut [f64],
        jacobians: Option<&mut [Vec<DMatrix<f64>>]>,
    ) -> Result<(), EvalError>;

    /// A cluster id per group (in the order of [`Residuals::groups`]), e.g. one per
    /// constraint block: groups whose rows may determine the blocks they touch by themselves.
    ///
    /// Only the null-space analysis uses it, to examine small clusters instead of the whole
    /// Jacobian; the answer does not depend on how groups are clustered, only its cost does.
    /// `None` (the default) is one cluster holding every group.
    fn clusters(&self) -> Option<&[usize]> {
        None
    }
}
