//! Scenario files (TOML) and data files (CSV, JSON): parsing, validation, building problems.
//!
//! A scenario (`docs/scenario-format.md`) declares the robots, the frames and which of their
//! transforms are unknown, the constraints relating them to the data, where the data are (or
//! how to simulate them) and the solvers to run. [`load`] turns one into a [`Scenario`]: a
//! [`Problem`] in SI units with its constraints and solvers built through a [`Registry`].
//! Constraint and solver blocks belong to their plugins; this crate only finds the plugin by
//! name and maps the plugin's [`SpecError`](armcal_problem::SpecError) back to a line of the
//! file.
//!
//! Every error names the file, line, column and key path:
//!
//! ```
//! use armcal_problem::Registry;
//! use std::path::Path;
//!
//! let text = "schema_version = 1\nname = \"x\"\n[units]\nlength = \"cm\"\nangle = \"deg\"\n";
//! let err = armcal_scenario::from_str(text, Path::new("x.toml"), &Registry::new()).unwrap_err();
//! assert_eq!(
//!     err.to_string(),
//!     "x.toml:4:10: key `units.length`: unknown variant `cm`, expected `mm` or `m`"
//! );
//! ```
//!
//! Data files (`docs/data-format.md`): [`read_dataset`] and [`write_dataset`] for the
//! measurement CSV ([`dataset_from_bytes`] and [`pose_pairs_from_bytes`] read contents already
//! in memory), [`truth_json`], [`transform_json`] and [`chain_json`] for `truth.json` and
//! the CLI's JSON.
//!
//! Layering: `raw` holds serde structs that reject unknown keys and wrong types (in the file's
//! units); `build` validates them and converts to SI; `span` locates key paths in the file.

#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]

use std::path::{Path, PathBuf};

use armcal_geometry::Iso3;
use armcal_kinematics::Param;
use armcal_problem::{Problem, Registry, RobotId, SimPlan, Solver, Units, UnknownId, Values};

mod build;
mod data;
mod error;
mod json;
pub mod limits;
mod poses;
mod raw;
mod span;

pub use data::{
    BLOCK_COLUMN, CONSTRAINT_COLUMN, DataFileError, dataset_from_bytes, expected_columns,
    measurement_columns, read_dataset, write_dataset,
};
pub use error::{Location, ScenarioError};
pub use json::{chain_json, transform_json, transforms_json, truth_json};
pub use poses::{
    POSE_COMPONENTS, POSE_PREFIXES, PosePair, PoseTriple, TRIPLE_PREFIXES, pose_columns,
    pose_pairs_from_bytes, pose_triples_from_bytes, read_pose_pairs, read_pose_triples,
    triple_columns,
};

/// A loaded, validated scenario.
#[derive(Debug)]
pub struct Scenario {
    /// The scenario file.
    pub path: PathBuf,
    /// Its `name`.
    pub name: String,
    /// Its `description`, if any.
    pub description: Option<String>,
    /// The file's units (everything in [`Scenario::problem`] is SI).
    pub units: Units,
    /// The system (frames, robots, unknowns, nominal values) and its constraints.
    pub problem: Problem,
    /// Logged data files, if the scenario has a `[data]` table.
    pub data: Option<DataFiles>,
    /// How to simulate data, if the scenario has a `[simulation]` table.
    pub simulation: Option<Simulation>,
    /// The solvers in file order; the first is the default.
    pub solvers: Vec<SolverEntry>,
    /// Kinematic parameters `[[robots.calibrate]]` selected but left at their file values,
    /// because they repeat a combination of others (a URDF robot's joint offset and the yaw
    /// about its axis, …): each named with that combination.
    pub reduced_parameters: Vec<ReducedParameter>,
    /// The TOML text it was built from (by [`from_str`] or [`load`]; for a scenario made by
    /// [`Scenario::with_noise_factor`], the edited text). A seed set by [`Scenario::reseed`]
    /// is not written into it.
    pub text: String,
}

impl Scenario {
    /// The default solver: the first `[[solvers]]` block.
    pub fn default_solver(&self) -> Option<&SolverEntry> {
        self.solvers.first()
    }

    /// The first solver with this registry name.
    pub fn solver(&self, name: &str) -> Option<&SolverEntry> {
        self.solvers.iter().find(|s| s.name == name)
    }

    /// Simulates from another seed: every random stream (the measurements, the validation set,
    /// the random kinematic error of the true robots, the random true errors of the unknowns)
    /// is then drawn from `seed`, exactly as if the file said `seed = <seed>`. Returns whether
    /// the scenario has a `[simulation]` to reseed.
    ///
    /// ```no_run
    /// # fn main() -> Result<(), Box<dyn std::error::Error>> {
    /// # let registry = armcal_problem::Registry::new(); // with the plugins the scenario uses
    /// let mut scenario =
    ///     armcal_scenario::load("scenarios/zhu2019_dual_reinovo.toml".as_ref(), &registry)?;
    /// assert!(scenario.reseed(7));
    /// assert_eq!(scenario.simulation.as_ref().unwrap().seed, 7);
    /// # Ok(())
    /// # }
    /// ```
    pub fn reseed(&mut self, seed: u64) -> bool {
        let Some(sim) = &mut self.simulation else {
            return false;
        };
        sim.seed = seed;
        sim.truth.chains = build::true_chains(
            &self.problem.system.nominal.chains,
            sim.kinematic_error.as_ref(),
            seed,
        );
        build::draw_random_truth(&sim.random_truth, seed, &mut sim.truth.unknowns);
        true
    }

    /// The same scenario with every measurement noise multiplied by `factor` (finite, > 0;
    /// 1 is the scenario as written): each constraint block's noise, as its kind's
    /// [`ConstraintKind::scale_noise`](armcal_problem::ConstraintKind::scale_noise) edits the
    /// block (the weighting σ its solvers use and the noise its simulation draws), and
    /// `[simulation].joint_noise`.
    ///
    /// The scenario is rebuilt from [`Scenario::text`] with the edited keys, through
    /// [`from_str`] with the same path and `registry` (which must hold the kinds of its
    /// blocks, as when it was loaded), and a seed set by [`Scenario::reseed`] is set again, so
    /// the random streams and the random truth are those of the current seed. Errors:
    /// [`ScenarioError::NoiseFactor`] for a factor that is not finite and positive,
    /// [`ScenarioError::NoiseNotScalable`] naming the first block whose kind cannot scale its
    /// noise; a scaled value the scenario then rejects (a `joint_noise` of 90° or more) is
    /// reported at its key in the original file.
    ///
    /// ```no_run
    /// # fn main() -> Result<(), Box<dyn std::error::Error>> {
    /// # let registry = armcal_problem::Registry::new(); // with the plugins the scenario uses
    /// let mut scenario =
    ///     armcal_scenario::load("scenarios/zhu2019_dual_reinovo.toml".as_ref(), &registry)?;
    /// scenario.reseed(7);
    /// let noisier = scenario.with_noise_factor(2.0, &registry)?;
    /// assert_eq!(noisier.simulation.as_ref().unwrap().seed, 7);
    /// # Ok(())
    /// # }
    /// ```
    pub fn with_noise_factor(
        &self,
        factor: f64,
        registry: &Registry,
    ) -> Result<Scenario, ScenarioError> {
        let mut scaled = build::with_noise_factor(self, factor, registry)?;
        if let Some(sim) = &self.simulation {
            scaled.reseed(sim.seed);
        }
        Ok(scaled)
    }
}

/// The `[data]` table, with paths resolved against the scenario file's directory.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DataFiles {
    /// The measurement CSV.
    pub measurements: PathBuf,
    /// The validation CSV (same format), if any.
    pub validation: Option<PathBuf>,
}

/// The `[simulation]` table, in SI units.
#[derive(Debug, Clone, PartialEq)]
pub struct Simulation {
    /// The seed of every random stream (see `armcal_sim::stream`).
    pub seed: u64,
    /// The measurements to simulate (`first_id` = 1).
    pub plan: SimPlan,
    /// A separate validation set, if `[simulation.validation]` is given (`first_id` = 1, same
    /// joint noise and attempt limit as the measurements).
    pub validation: Option<SimPlan>,
    /// The true system: the nominal values with each `[simulation.truth.<frame>]`
    /// perturbation applied (its fixed parts, then the random part of
    /// [`Simulation::random_truth`] drawn from [`Simulation::seed`]), and the nominal chains
    /// with [`Simulation::kinematic_error`] applied (the nominal chains if there is none).
    pub truth: Values,
    /// The random kinematic error of `[simulation.kinematic_error]`, if given.
    pub kinematic_error: Option<KinematicError>,
    /// The random true errors of the unknowns whose `[simulation.truth."<frame>"]` table has
    /// `random_rotation` or `random_translation`, by frame name.
    pub random_truth: Vec<RandomTruth>,
    /// Per block (by index in the problem's blocks): its measurement and validation plans,
    /// [`Simulation::plan`] and [`Simulation::validation`] with the sizes of
    /// `[simulation.blocks.<name>]` where given.
    pub blocks: Vec<BlockPlans>,
}

/// The random part of one `[simulation.truth."<frame>"]` table, in SI units: the true value
/// of the unknown is `fixed` perturbed as
///
/// `R_pc(true) = R_pc(fixed)·Exp(σ_r·n_r)`, `t(true) = t(fixed) + σ_t·n_t`,
///
/// with `n_r`, then `n_t`, standard-normal 3-vectors drawn from the stream
/// `armcal_sim::stream(seed, "truth:<frame>")` ([`armcal_sim::normal3`]; both are drawn even
/// where a σ is 0), so every seed draws its own truth and one seed always the same, whatever
/// the other frames, kinematic errors or streams do.
#[derive(Debug, Clone, PartialEq)]
pub struct RandomTruth {
    /// The unknown.
    pub unknown: UnknownId,
    /// Its child frame's name (the table's name).
    pub frame: String,
    /// The nominal value with the table's fixed parts (`rotation`,
    /// `child_from_parent_rotation`, `z_axis`, `translation`) applied.
    pub fixed: Iso3,
    /// `random_rotation`: σ_r per axis (rad), in the child frame.
    pub rotation: f64,
    /// `random_translation`: σ_t per axis (m), in the parent frame.
    pub translation: f64,
}

/// One block's simulation plans.
#[derive(Debug, Clone, PartialEq)]
pub struct BlockPlans {
    /// Its measurements.
    pub measurements: SimPlan,
    /// Its validation set, when the scenario asks for one.
    pub validation: Option<SimPlan>,
}

/// A selected kinematic parameter left out of the solve because it moves the flange exactly
/// as a combination of kept ones does ([`armcal_kinematics::Chain::reduce_parameters`]).
#[derive(Debug, Clone, PartialEq)]
pub struct ReducedParameter {
    /// `<robot>.link<i>.<param>`.
    pub name: String,
    /// The combination of kept parameters it repeats: `+1.0000·active.link3.offset`.
    pub same_as: String,
}

/// `[simulation.kinematic_error]` in SI units: the true robots differ from their nominal
/// tables by Gaussian errors.
///
/// Every kinematic parameter (`Chain::parameters()`, fixed links included) of each robot in
/// [`KinematicError::robots`] got `true = nominal + sigma(param)·N(0, 1)`, drawn from
/// `armcal_sim::stream(seed, "kinematic_error")`: robots in id order, each robot's parameters
/// in `Chain::parameters()` order, one draw per parameter (also where the sigma is 0).
#[derive(Debug, Clone, PartialEq)]
pub struct KinematicError {
    /// Standard deviation of the angle parameters without a key of their own (rad).
    pub angle: f64,
    /// Standard deviation of the length parameters without a key of their own (m).
    pub length: f64,
    /// Standard deviation of the link twists α (rad).
    pub alpha: f64,
    /// Standard deviation of the link lengths a (m).
    pub a: f64,
    /// Standard deviation of the link offsets d (m).
    pub d: f64,
    /// Standard deviation of the joint offsets θ (rad).
    pub theta: f64,
    /// Standard deviation of Hayati's β (rad).
    pub beta: f64,
    /// The perturbed robots, in id order.
    pub robots: Vec<RobotId>,
}

impl KinematicError {
    /// The standard deviation of one kind of parameter (rad or m).
    pub fn sigma(&self, param: Param) -> f64 {
        match param {
            Param::ALPHA => self.alpha,
            Param::A => self.a,
            Param::D => self.d,
            Param::THETA => self.theta,
            Param::BETA => self.beta,
            p if p.is_length() => self.length,
            _ => self.angle,
        }
    }
}

/// A solver built from a `[[solvers]]` block.
#[derive(Debug)]
pub struct SolverEntry {
    /// The registry name (`name = "..."`).
    pub name: String,
    /// The solver with the block's settings.
    pub solver: Box<dyn Solver>,
}

/// Reads and builds a scenario file. Relative data paths are resolved against the file's
/// directory.
pub fn load(path: &Path, registry: &Registry) -> Result<Scenario, ScenarioError> {
    let text = std::fs::read_to_string(path).map_err(|error| ScenarioError::Read {
        path: path.to_path_buf(),
        error,
    })?;
    from_str(&text, path, registry)
}

/// Builds a scenario from its text. `path` is used in error messages and to resolve relative
/// data paths; the file itself is not read.
///
/// ```
/// # use armcal_problem::*;
/// # use std::path::Path;
/// # #[derive(Debug)]
/// # struct Noop;
/// # impl Solver for Noop {
/// #     fn name(&self) -> &str { "noop" }
/// #     fn supports(&self, _: &Problem) -> Result<(), Unsupported> { Ok(()) }
/// #     fn solve(&self, _: &Problem, _: &Dataset, _: &Values) -> Result<SolveReport, SolveError> {
/// #         Err(Unsupported { solver: "noop".into(), reason: "example".into() }.into())
/// #     }
/// # }
/// # struct NoopKind;
/// # impl SolverKind for NoopKind {
/// #     fn name(&self) -> &'static str { "noop" }
/// #     fn summary(&self) -> &'static str { "does nothing" }
/// #     fn build(&self, _: &toml::Table, _: &BuildContext<'_>) -> Result<Box<dyn Solver>, SpecError> {
/// #         Ok(Box::new(Noop))
/// #     }
/// # }
/// let mut registry = Registry::new();
/// registry.add_solver(Box::new(NoopKind))?;
/// let text = r#"
/// schema_version = 1
/// name = "one arm"
/// [units]
/// length = "mm"
/// angle = "deg"
/// [[robots]]
/// name = "arm"
/// links = [{ model = "dh", alpha = 90, a = 100, d = 0, theta = 0 }]
/// [[frames]]
/// name = "camera"
/// parent = "arm.flange"
/// pose = { xyz = [0, 0, 50] }
/// unknown = true
/// [[solvers]]
/// name = "noop"
/// "#;
/// let scenario = armcal_scenario::from_str(text, Path::new("scenarios/arm.toml"), &registry)?;
/// let system = &scenario.problem.system;
/// assert_eq!(system.robots[0].name, "arm");
/// assert_eq!(system.nominal.chains[0].links[0].get(armcal_kinematics::Param::A), Some(0.1)); // mm → m
/// assert_eq!(system.unknowns[0].parent_name, "arm.flange");
/// assert_eq!(system.nominal.unknowns[0].translation.vector.z, 0.05);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn from_str(text: &str, path: &Path, registry: &Registry) -> Result<Scenario, ScenarioError> {
    build::scenario(text, path, registry)
}
