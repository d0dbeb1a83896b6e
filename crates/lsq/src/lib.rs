//! Nonlinear least squares on manifolds for armcal.
//!
//! - [`Manifold`]s ([`Euclidean`], [`So3`], [`Se3`], [`S2`]) with right perturbations;
//! - [`ParameterBlock`]s that can be fixed, partly frozen or given a [`Prior`];
//! - [`Residuals`]: groups of whitened residual rows with analytic tangent Jacobians and a
//!   robust [`Loss`] per group;
//! - [`LevenbergMarquardt`]: Nielsen's damping update, step/gradient/cost-change termination,
//!   run by argmin's `Executor`; block-sparse normal equations assembled group by group,
//!   solved by dense or sparse Cholesky (faer). Directions the data cannot determine (the null
//!   space of the column-scaled Jacobian, found cluster by cluster with faer's SVD) are held at
//!   their initial value and reported by coordinate name; the covariance of the rest comes
//!   with the report.
//! - [`information`]: the same rank analysis and covariance at any point without solving (the
//!   Cramér–Rao bound of a design at its true parameters).

#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]

mod information;
mod linear;
mod lm;
mod manifold;
mod model;
mod normal;
mod null_space;
mod problem;

pub use information::{Information, information};
pub use lm::{
    Covariance, LevenbergMarquardt, LinearSolver, LmError, LmIteration, LmReport, LmSettings,
    LmStatus, SPARSE_THRESHOLD, STEP_IN_SIGMAS,
};
pub use manifold::{Euclidean, Manifold, S2, Se3, So3, quaternion};
pub use null_space::NullDirection;
pub use problem::{EvalError, GroupSpec, Loss, ParameterBlock, Prior, Residuals};
