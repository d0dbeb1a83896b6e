//! The dual-arm AXB = YCZ constraint and its solver (Wu et al. 2016).

use armcal_problem::{Plugin, Registry, RegistryError};

/// Registers this plugin's constraint types and solvers.
#[derive(Debug, Default, Clone, Copy)]
pub struct AxbyczPlugin;

impl Plugin for AxbyczPlugin {
    fn name(&self) -> &'static str {
        "armcal-axbycz"
    }

    fn build(&self, _registry: &mut Registry) -> Result<(), RegistryError> {
        Ok(())
    }
}
