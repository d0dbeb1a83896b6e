//! armcal: calibration of systems of two or more robot arms.
//!
//! This facade re-exports the workspace's crates under short names; the `armcal` program
//! lives in `crates/cli`. See `docs/architecture.md` for the layout:
//!
//! | module | crate | responsibility |
//! |---|---|---|
//! | [`geometry`] | armcal-geometry | SO(3), SE(3), S², poses |
//! | [`kinematics`] | armcal-kinematics | serial chains, FK, Jacobians, IK |
//! | [`graph`] | armcal-graph | frames and links, path composition |
//! | [`problem`] | armcal-problem | systems, data, the Constraint and Solver traits, registry |
//! | [`sim`] | armcal-sim | truth from nominal ∘ perturbation, seeded streams |
//! | [`metrics`] | armcal-metrics | validation mismatch, errors against the truth |
//! | [`scenario`] | armcal-scenario | TOML scenarios, CSV and JSON data |
//! | [`pipeline`] | armcal-pipeline | simulate a scenario, calibrate, validate, the JSON report |
//! | [`optical_axis`] | armcal-optical-axis (plugin) | the optical-axis virtual constraint |
//! | [`zhu2019`] | armcal-zhu2019 (plugin) | the paper's rotation + SVD solver |
//! | [`lsq`] | armcal-lsq | nonlinear least squares on manifolds (LM on argmin + faer) |
//! | [`lm`] | armcal-lm | the `lm` solver: joint LM over transforms and kinematics |
//! | [`posegraph`] | armcal-posegraph | many arms: blocks on their own, `pairwise` and `posegraph` |
//! | [`handeye`] | armcal-handeye (plugin) | AX = XB and AX = YB: constraints, closed forms, ML |
//! | [`laser_line`] | armcal-laser-line (plugin) | the laser-line constraint |
//! | [`axbycz`] | armcal-axbycz (plugin) | the dual-arm AXB = YCZ constraint and solver |
//! | [`export`] | armcal-export | results as URDF joints, ROS hand-eye YAML, normalized JSON |
//! | [`urdf`] | armcal-urdf | serial chains from URDF files |
//! | [`design`] | armcal-design | observability, candidate poses, pose selection |
//! | [`study`] | armcal-study | Monte Carlo studies against the Cramér–Rao bound, basins |
//!
//! The `examples/` folder has three programs: hand-eye calibration from poses computed in
//! code (no scenario file), a constraint type of one's own, and a study.
//!
//! ```
//! let registry = armcal::default_registry().unwrap();
//! assert!(registry.solver("zhu2019").is_ok());
//! assert!(registry.constraint("optical_axis").is_ok());
//! ```

#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]

pub use armcal_axbycz as axbycz;
pub use armcal_design as design;
pub use armcal_export as export;
pub use armcal_geometry as geometry;
pub use armcal_graph as graph;
pub use armcal_handeye as handeye;
pub use armcal_kinematics as kinematics;
pub use armcal_laser_line as laser_line;
pub use armcal_lm as lm;
pub use armcal_lsq as lsq;
pub use armcal_metrics as metrics;
pub use armcal_optical_axis as optical_axis;
pub use armcal_pipeline as pipeline;
pub use armcal_posegraph as posegraph;
pub use armcal_problem as problem;
pub use armcal_scenario as scenario;
pub use armcal_sim as sim;
pub use armcal_study as study;
pub use armcal_urdf as urdf;
pub use armcal_zhu2019 as zhu2019;

/// The registry of the plugins this workspace ships, registered explicitly in this order: the
/// one list of them (the `armcal` program uses it too).
pub fn default_registry() -> Result<problem::Registry, problem::RegistryError> {
    let mut registry = problem::Registry::new();
    registry
        .add_plugin(&optical_axis::OpticalAxisPlugin)?
        .add_plugin(&zhu2019::Zhu2019Plugin)?
        .add_plugin(&handeye::HandEyePlugin)?
        .add_plugin(&laser_line::LaserLinePlugin)?
        .add_plugin(&axbycz::AxbyczPlugin)?
        .add_plugin(&lm::LmPlugin)?
        .add_plugin(&posegraph::PoseGraphPlugin)?;
    Ok(registry)
}
