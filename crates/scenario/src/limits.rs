//! Bounds on what a scenario may declare: far above any real cell of arms, low enough that
//! nothing built from a file can exhaust the stack or run for hours. A scenario past one is an
//! error at the first entry (or key) beyond it, e.g.
//! ``x.toml:412:1: key `frames[1024]`: too many frames: a scenario declares at most 1024``.
//!
//! The frame bound keeps the frame graph's recursive cycle check (`petgraph`'s
//! `is_cyclic_directed`, one stack frame per frame of a chain) far from the stack's end: a
//! chain of 20,000 `[[frames]]` overflowed it (found by fuzzing, `docs/robustness.md`).

/// `[[robots]]` entries.
pub const MAX_ROBOTS: usize = 64;

/// Links (rows of `links`) of one robot.
pub const MAX_LINKS: usize = 64;

/// `[[frames]]` entries.
pub const MAX_FRAMES: usize = 1024;

/// `[[constraints]]` blocks.
pub const MAX_BLOCKS: usize = 256;

/// `[[solvers]]` entries.
pub const MAX_SOLVERS: usize = 64;

/// Stops of one simulation plan (`constraints` × `points_per_constraint`, of
/// `[simulation]`, `[simulation.validation]` and each `[simulation.blocks.<name>]`).
pub const MAX_SIMULATED_STOPS: usize = 1_000_000;

/// `[simulation].max_attempts`: 500 times the default of 200,000.
pub const MAX_ATTEMPTS: usize = 100_000_000;

/// The distance a pose of `[[frames]]` may place a frame from its parent (m): 10 km, far beyond
/// any cell, where a length typed in the wrong unit (or `1e300`) is refused instead of sending
/// the simulation's inverse kinematics after an unreachable target.
pub const MAX_LENGTH_M: f64 = 1e4;
