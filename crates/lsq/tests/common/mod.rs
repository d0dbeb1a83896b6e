//! What the engine's tests share: residuals from closures, and a solve with default settings.

use armcal_lsq::*;
use nalgebra::DMatrix;

/// Residuals given by a closure over the blocks, with analytic Jacobians from another.
pub struct Closure<F, J> {
    pub groups: Vec<GroupSpec>,
    pub residual: F,
    pub jacobian: J,
}

impl<F, J> Residuals for Closure<F, J>
where
    F: Fn(&[ParameterBlock], &mut [f64]) + Send + Sync,
    J: Fn(&[ParameterBlock], &mut [Vec<DMatrix<f64>>]) + Send + Sync,
{
    fn groups(&self) -> &[GroupSpec] {
        &self.groups
    }
    fn evaluate(
        &self,
        b: &[ParameterBlock],
        r: &mut [f64],
        j: Option<&mut [Vec<DMatrix<f64>>]>,
    ) -> Result<(), EvalError> {
        (self.residual)(b, r);
        if let Some(j) = j {
            (self.jacobian)(b, j);
        }
        Ok(())
    }
}

/// A solve with the default settings.
pub fn solve(r: &dyn Residuals, blocks: Vec<ParameterBlock>) -> LmReport {
    LevenbergMarquardt::new(LmSettings::default())
        .unwrap()
        .solve(r, blocks)
        .unwrap()
}
