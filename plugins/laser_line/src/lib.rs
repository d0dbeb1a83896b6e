//! The laser-line constraint (Newman & Osborn 1993): a laser on one flange, a position-sensitive detector on the other.

use armcal_problem::{Plugin, Registry, RegistryError};

/// Registers this plugin's constraint types and solvers.
#[derive(Debug, Default, Clone, Copy)]
pub struct LaserLinePlugin;

impl Plugin for LaserLinePlugin {
    fn name(&self) -> &'static str {
        "armcal-laser-line"
    }

    fn build(&self, _registry: &mut Registry) -> Result<(), RegistryError> {
        Ok(())
    }
}
