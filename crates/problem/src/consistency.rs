//! Is an answer consistent with the data and the noise the scenario states?
//!
//! Under the noise model of the blocks (each residual row whitened by its σ,
//! [`Constraint::weighting`](crate::Constraint::weighting)), the sum of squared whitened
//! residuals at a least-squares solution is χ²-distributed with `rows − parameters` degrees
//! of freedom, where `parameters` counts the estimated, observable coordinates (the
//! unobservable directions held at their nominal values are not estimated). A statistic above
//! the χ² quantile at `1 − CONSISTENCY_LEVEL` means the misfit is far above the stated noise:
//! a wrong model (a target elsewhere than the scenario says, kinematics off, rows assigned to
//! the wrong block) or a noise σ stated too small. The solve then ends
//! [`Status::Inconsistent`](crate::Status::Inconsistent), whatever its step criteria said.
//! The test is one-sided: a misfit below the noise (σ stated generously) is consistent.
//!
//! With a robust loss the rows the loss down-weights below half ([`OUTLIER_WEIGHT`]) are the
//! fit's outliers: the test is on the others ([`Consistency::of_inliers`]), and the outliers
//! are counted. (`Σρ(‖r‖²)` would not do: Cauchy's ρ grows without bound, and four alignment
//! failures 1,200σ off add 440 to a statistic whose bound is 137.)

use serde::Serialize;
use statrs::distribution::{ChiSquared, ContinuousCDF};

/// The significance level of the test: a misfit whose probability under the stated noise is
/// below 10⁻³ is inconsistent (about one false alarm in a thousand correct solves).
pub const CONSISTENCY_LEVEL: f64 = 1e-3;

/// The χ² test of a solution's misfit against the stated noise.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Consistency {
    /// The sum of squared whitened residuals (data rows and prior rows).
    pub statistic: f64,
    /// Degrees of freedom: residual rows − estimated observable coordinates.
    pub dof: usize,
    /// The χ²(dof) quantile at `1 − level` (NaN without redundancy, `dof` = 0).
    pub threshold: f64,
    /// The test's significance level ([`CONSISTENCY_LEVEL`]).
    pub level: f64,
    /// `statistic ≤ threshold` (true when there is no redundancy to test).
    pub consistent: bool,
    /// Data rows a robust loss down-weighted below [`OUTLIER_WEIGHT`], left out of the test.
    pub outliers: usize,
}

/// A row whose robust weight `ρ'(‖r/σ‖²)` falls below this is an outlier of the fit.
pub const OUTLIER_WEIGHT: f64 = 0.5;

/// One data row's contribution: its whitened residual `r/σ`, `‖r/σ‖²`, its residual
/// dimension and its block's loss.
#[derive(Debug, Clone, PartialEq)]
pub struct RowFit {
    /// The whitened residual `r/σ` (empty when it could not be evaluated, or when only its
    /// square is known).
    pub whitened: Vec<f64>,
    /// The squared whitened residual norm (infinite when it could not be evaluated).
    pub squared: f64,
    /// The residual dimension.
    pub dim: usize,
    /// The block's robust loss.
    pub loss: crate::Loss,
}

impl RowFit {
    /// Whether the row's loss down-weights it below [`OUTLIER_WEIGHT`].
    pub fn is_outlier(&self) -> bool {
        self.loss.evaluate(self.squared).1 < OUTLIER_WEIGHT
    }
}

impl Consistency {
    /// The test of `statistic` over `rows` residual rows with `parameters` estimated
    /// coordinates, at [`CONSISTENCY_LEVEL`].
    ///
    /// ```
    /// use armcal_problem::Consistency;
    /// // 100 rows, 10 parameters: the 99.9% quantile of χ²(90) is about 137.2.
    /// let fit = Consistency::chi_square(95.0, 100, 10);
    /// assert!(fit.consistent && (fit.threshold - 137.2).abs() < 0.1, "{}", fit.threshold);
    /// assert!(!Consistency::chi_square(400.0, 100, 10).consistent);
    /// // An exactly determined problem has nothing to test.
    /// assert!(Consistency::chi_square(0.0, 6, 6).consistent);
    /// ```
    pub fn chi_square(statistic: f64, rows: usize, parameters: usize) -> Consistency {
        let dof = rows.saturating_sub(parameters);
        let threshold = if dof == 0 {
            f64::NAN
        } else {
            ChiSquared::new(dof as f64)
                .map(|d| d.inverse_cdf(1.0 - CONSISTENCY_LEVEL))
                .unwrap_or(f64::NAN)
        };
        let consistent = if dof == 0 {
            statistic.is_finite()
        } else {
            statistic <= threshold
        };
        Consistency {
            statistic,
            dof,
            threshold,
            level: CONSISTENCY_LEVEL,
            consistent,
            outliers: 0,
        }
    }

    /// The test over the inliers of a robust fit: the data rows `rows` less those their loss
    /// down-weights below [`OUTLIER_WEIGHT`], plus `extra` (statistic, rows: the priors'),
    /// against `parameters` estimated coordinates. Without robust losses it is
    /// [`Consistency::chi_square`] of all rows.
    ///
    /// ```
    /// use armcal_problem::{Consistency, Loss, RowFit};
    /// let cauchy = Loss::Cauchy { scale: 3.0 };
    /// let fit = |squared: f64| RowFit { whitened: vec![squared.sqrt(), 0.0], squared, dim: 2, loss: cauchy };
    /// let mut rows: Vec<RowFit> = (0..50).map(|_| fit(2.0)).collect();
    /// rows[7] = fit(1200.0f64.powi(2));
    /// let fit = Consistency::of_inliers(&rows, (0.0, 0), 10);
    /// assert!(fit.consistent && fit.outliers == 1 && fit.dof == 98 - 10);
    /// ```
    pub fn of_inliers(rows: &[RowFit], extra: (f64, usize), parameters: usize) -> Consistency {
        let inliers = rows.iter().filter(|r| !r.is_outlier());
        let statistic = extra.0 + inliers.clone().map(|r| r.squared).sum::<f64>();
        let count = extra.1 + inliers.map(|r| r.dim).sum::<usize>();
        let mut fit = Consistency::chi_square(statistic, count, parameters);
        fit.outliers = rows.iter().filter(|r| r.is_outlier()).count();
        fit
    }

    /// The statistic per degree of freedom (≈ 1 when the stated noise is the actual one).
    pub fn reduced(&self) -> f64 {
        self.statistic / self.dof.max(1) as f64
    }
}

/// Each data row's [`RowFit`] at `values`, in data order (a row whose residual cannot be
/// evaluated counts as infinitely far).
pub fn row_fits(
    problem: &crate::Problem,
    data: &crate::Dataset,
    values: &crate::Values,
) -> Vec<RowFit> {
    data.rows
        .iter()
        .map(|row| match problem.constraints.get(row.block) {
            Some(c) => {
                let w = c.weighting();
                let mut r = vec![0.0; c.residual_dim()];
                let squared = match c.residual(&problem.system, values, row, &mut r) {
                    Ok(()) => {
                        r.iter_mut().for_each(|x| *x /= w.sigma);
                        r.iter().map(|x| x * x).sum::<f64>()
                    }
                    Err(_) => {
                        r.clear();
                        f64::INFINITY
                    }
                };
                RowFit {
                    whitened: r,
                    squared: if squared.is_nan() {
                        f64::INFINITY
                    } else {
                        squared
                    },
                    dim: c.residual_dim(),
                    loss: w.loss,
                }
            }
            None => RowFit {
                whitened: Vec::new(),
                squared: f64::INFINITY,
                dim: 0,
                loss: crate::Loss::Trivial,
            },
        })
        .collect()
}
