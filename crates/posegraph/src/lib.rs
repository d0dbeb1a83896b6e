//! Many arms in one frame graph: each constraint block on its own, then combined.
//!
//! - [`BlockProblem`]: one block seen on its own, the rigid runs it crosses collapsed into
//!   one unknown each (the composites it determines);
//! - [`estimate_blocks`]: each block's estimate (its specialised method, then its own maximum
//!   likelihood) with the information of its composites;
//! - [`averaging`]: chordal rotation averaging (spectral initialisation, Newton refinement,
//!   the strong-duality certificate of Eriksson et al., CVPR 2018) and the translations by
//!   linear least squares, with one node (the root) fixed;
//! - the solvers `pairwise` (the block estimates chained along a spanning tree: the
//!   baseline) and `posegraph` (averaged over the loops, then fused with their information),
//!   registered by [`PoseGraphPlugin`]. `lm` with `init = "posegraph"` starts the joint solve
//!   over every block from there.

#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]

pub mod averaging;
mod block;
mod classes;
mod estimate;
mod fusion;
mod initial;
mod solvers;

pub use averaging::{
    AveragingError, Certificate, RelativeRotation, RelativeTranslation, RotationAveraging,
    average_rotations, average_translations, certify_rotations, refine_rotations,
};
pub use block::BlockProblem;
pub use estimate::{BlockEstimate, BlockSolvers, estimate_blocks};
pub use fusion::{Composites, fusion_problem};
pub use solvers::{MultiArm, PAIRWISE, POSEGRAPH, Settings};

use armcal_problem::{Plugin, Registry, RegistryError};

/// Registers the `pairwise` and `posegraph` solvers.
///
/// ```
/// let mut registry = armcal_problem::Registry::new();
/// registry.add_plugin(&armcal_posegraph::PoseGraphPlugin).unwrap();
/// assert!(registry.solver("pairwise").is_ok() && registry.solver("posegraph").is_ok());
/// ```
#[derive(Debug, Default, Clone, Copy)]
pub struct PoseGraphPlugin;

impl Plugin for PoseGraphPlugin {
    fn name(&self) -> &'static str {
        "armcal-posegraph"
    }

    fn build(&self, registry: &mut Registry) -> Result<(), RegistryError> {
        registry
            .add_solver(Box::new(solvers::MultiArmKind::pairwise()))?
            .add_solver(Box::new(solvers::MultiArmKind::posegraph()))?;
        Ok(())
    }
}
