//! The scenario side: the `axxb` and `axyb` constraint types and the closed-form solvers
//! that accept them.

use armcal_problem::{Plugin, Registry, RegistryError};

/// Registers the `axxb` and `axyb` constraint types and their closed-form solvers.
#[derive(Debug, Default, Clone, Copy)]
pub struct HandEyePlugin;

impl Plugin for HandEyePlugin {
    fn name(&self) -> &'static str {
        "armcal-handeye"
    }

    fn build(&self, _registry: &mut Registry) -> Result<(), RegistryError> {
        Ok(())
    }
}
