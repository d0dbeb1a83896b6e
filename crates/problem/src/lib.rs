//! Calibration problems and the contracts that plugins implement.
//!
//! - [`System`]: the frame graph with its robots and unknown transforms, and their nominal
//!   values;
//! - [`Dataset`]: what was logged, one [`Row`] per stop (a sample of joint angles and the id
//!   of the virtual constraint it belongs to);
//! - [`Constraint`]: a residual-producing model of one kind of measurement (the optical-axis
//!   line, a laser line, AX = XB, …), which also knows how to simulate its measurements;
//! - [`Solver`]: built fallibly from settings, run on a [`Problem`]; non-convergence is a
//!   [`Status`] in its [`SolveReport`], never an error;
//! - [`Registry`] and [`Plugin`]: how constraint kinds and solvers are found by name. The
//!   program registers plugins explicitly; nothing is discovered by linker tricks.

#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]

pub mod check;
mod consistency;
mod constraint;
mod data;
pub mod measured_pose;
pub mod noise;
mod registry;
mod report;
pub mod structure;
mod system;
mod units;

pub use armcal_lsq::Loss;
pub use consistency::{CONSISTENCY_LEVEL, Consistency, OUTLIER_WEIGHT, RowFit, row_fits};
pub use constraint::{
    Constraint, FIRST_FEASIBLE_WITHIN, Linearization, SimError, SimOutput, SimPlan, Weighting,
    finite_differences,
};
pub use data::{Column, DataError, Dataset, Quantity, Row};
pub use registry::{
    BuildContext, ConstraintKind, Plugin, Registry, RegistryError, SolverKind, SpecError,
    parse_spec,
};
pub use report::{
    DirectionKind, FrameDirection, Iteration, ResidualStatistics, SolveError, SolveReport, Solver,
    Status, Termination, Unobservable, Unsupported, estimated_coordinates,
};
pub use structure::{BlockReach, Coverage, CoverageError, Gauge};
pub use system::{Block, KinematicUnknown, Problem, Robot, System, Unknown};
pub use units::{AngleUnit, LengthUnit, Units};

pub use armcal_graph::{
    FrameGraph, FrameId, GraphError, Link, RobotId, Sample, SeriesId, UnknownId, Values,
};
