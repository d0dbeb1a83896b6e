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
//! With a robust loss the statistic is `Σρ(‖r‖²)` (twice the robust cost), so that the rows a
//! loss discounts as outliers do not by themselves make a solve inconsistent.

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
        }
    }

    /// The statistic per degree of freedom (≈ 1 when the stated noise is the actual one).
    pub fn reduced(&self) -> f64 {
        self.statistic / self.dof.max(1) as f64
    }
}
