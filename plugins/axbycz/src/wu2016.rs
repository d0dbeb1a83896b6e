//! `A·X·B = Y·C·Z` from generic stops: a closed-form initialisation by a lifted (Kronecker)
//! linear system, then the least squares of Wu et al. (2016) over all stops, rotations and
//! translations together, run by the shared engine (`armcal_lsq`'s Levenberg–Marquardt on
//! [`AxbyczResiduals`]: its termination, status, robust losses, rank analysis and covariance).
//!
//! With `A_i` the active arm's `base_from_flange`, `B_i` the camera's measured
//! `camera_from_target` and `C_i` the passive arm's `base_from_flange` at stop `i`, the
//! unknowns are `X` (`active.flange_from_camera`, hand-eye), `Y` (`active.base_from_passive.base`,
//! robot-robot) and `Z` (`passive.flange_from_target`, tool-flange):
//!
//! ```text
//! A_i·X·B_i = Y·C_i·Z                                          (W1)
//! R_A·R_X·R_B = R_Y·R_C·R_Z                                    (W2, rotation)
//! R_A·R_X·t_B + R_A·t_X + t_A = R_Y·R_C·t_Z + R_Y·t_C + t_Y    (W3, translation)
//! ```
//!
//! The checks and the closed form accumulate fixed-size normal equations in one pass over the
//! data; the engine holds the stops' rows and Jacobians (O(N)). The equation labels (W1)–(W10)
//! are those of `docs/solvers/wu2016.md`, which has the derivations.
//!
//! ```
//! use armcal_axbycz::wu2016::{self, Options};
//! use armcal_geometry::{Iso3, Vector6, se3};
//!
//! let pose = |k: f64| se3::exp(&Vector6::new(0.3 * k.sin(), 0.7 * k.cos(), 1.1 * k, 0.2, -0.1 * k, 0.4));
//! let (x, y, z) = (pose(0.3), pose(1.7), pose(-0.9));
//! let a: Vec<Iso3> = (0..12).map(|i| pose(2.1 + i as f64)).collect();
//! let c: Vec<Iso3> = (0..12).map(|i| pose(-0.4 - 0.7 * i as f64)).collect();
//! let b: Vec<Iso3> = a.iter().zip(&c).map(|(a, c)| (a * x).inverse() * y * c * z).collect();
//! let solution = wu2016::solve(&a, &b, &c, &Options::default()).unwrap();
//! assert!((solution.x.to_homogeneous() - x.to_homogeneous()).norm() < 1e-9);
//! assert!((solution.y.to_homogeneous() - y.to_homogeneous()).norm() < 1e-9);
//! assert!((solution.z.to_homogeneous() - z.to_homogeneous()).norm() < 1e-9);
//! ```

use std::fmt;
use std::sync::Arc;

use armcal_geometry::{Iso3, Matrix3, Vector3, Vector6, se3, skew, so3};
use armcal_lsq::{
    Covariance, EvalError, GroupSpec, LevenbergMarquardt, LinearSolver, LmError, LmIteration,
    LmSettings, Loss, ParameterBlock, Residuals, Se3,
};
use armcal_problem::measured_pose::DEFAULT_SIGMA_ROTATION_RAD;
use armcal_problem::{Status, Termination};
use nalgebra::{
    DMatrix, Rotation3, SMatrix, SVector, SymmetricEigen, Translation3, UnitQuaternion,
};

/// Fewest stops the closed form accepts: the lifted rotation system has 90 unknowns and 9
/// equations per stop, so 10 stops (rank 89) are the least that fix its null vector.
pub const MIN_STOPS_CLOSED_FORM: usize = 10;

/// Fewest stops the iteration accepts from given initial values: 18 unknowns, 6 independent
/// equations per stop.
pub const MIN_STOPS_ITERATIVE: usize = 3;

/// Largest accepted `|‖q‖ − 1|` of an input pose's quaternion.
pub const ORTHONORMALITY_TOLERANCE: f64 = 1e-9;

/// The estimate: the three unknown transforms.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// `X`: camera in the active flange.
    pub x: Iso3,
    /// `Y`: passive base in the active base.
    pub y: Iso3,
    /// `Z`: target in the passive flange.
    pub z: Iso3,
}

/// Where the iteration starts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Start {
    /// The closed form of [`closed_form`] (needs the rotations of every data set to vary about
    /// more than one axis, and [`MIN_STOPS_CLOSED_FORM`] stops).
    ClosedForm,
    /// Given values (e.g. a scenario's nominal values), for data the closed form cannot use.
    From(Estimate),
}

/// Settings of [`solve`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Options {
    /// Iteration limit of the engine (each trial step counts).
    pub max_iterations: usize,
    /// Stop when the engine's next step would move the estimate by at most this many
    /// standard deviations (`armcal_lsq`'s `step_tolerance`; the rows are whitened, so the
    /// normal matrix is the information). 0 turns the test off; the engine's function,
    /// gradient and parameter tests stay on.
    pub step_tolerance: f64,
    /// Metres per radian: translation residuals are divided by it so that they weigh like
    /// rotation residuals (use `σ_position / σ_rotation` of the measurements).
    pub length_scale: f64,
    /// One standard deviation of the measured rotation per axis (rad): every row is divided
    /// by it (the rotation rows by `√2·σ_rot`, the translation rows, already divided by
    /// `length_scale`, then weigh as `σ_position`), so the cost is in units of the noise.
    pub sigma_rotation: f64,
    /// The robust loss of each stop's 12 whitened rows (the engine's; its scale is in
    /// standard deviations, as the `loss` of a constraint block).
    pub loss: Loss,
    /// Eigenvalues of a normal matrix below `rank_tolerance ×` its largest count as zero
    /// (a singular-value ratio of `√rank_tolerance`): the closed form's tests, and the
    /// engine's null-space tolerance `√rank_tolerance` at the solution.
    pub rank_tolerance: f64,
    /// A data set whose rotations all lie within this angle (rad) of its first one does not
    /// rotate; relative rotations smaller than this carry no axis.
    pub min_rotation: f64,
    /// A data set whose translations all lie within this distance (m) of its first one, and
    /// which does not rotate, never moves.
    pub min_translation: f64,
    /// Rotation axes whose cross product is below this (sine of their angle) are parallel.
    pub axis_tolerance: f64,
    /// Where the iteration starts.
    pub start: Start,
    /// The values at which undetermined directions of degenerate data are expressed (a
    /// tangent axis of `X` depends on `R_X`); the start if it is given, else identities.
    pub reference: Option<Estimate>,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            max_iterations: 100,
            step_tolerance: armcal_lsq::STEP_IN_SIGMAS,
            length_scale: 0.3,
            sigma_rotation: DEFAULT_SIGMA_ROTATION_RAD,
            loss: Loss::Trivial,
            rank_tolerance: 1e-10,
            min_rotation: 1e-3,
            min_translation: 1e-4,
            axis_tolerance: 1e-3,
            start: Start::ClosedForm,
            reference: None,
        }
    }
}

/// Which lifted form of the rotation equation the closed form solved: the data set whose
/// rotations it needs to span all 3×3 matrices (it is the middle factor of the bilinear side).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Lifting {
    /// `R_Yᵀ·R_A·R_X = R_C·R_Z·R_Bᵀ`, unknowns `R_Xᵀ ⊗ R_Yᵀ` and `R_Z`.
    AroundA,
    /// `R_X·R_B·R_Zᵀ = R_Aᵀ·R_Y·R_C`, unknowns `R_Z ⊗ R_X` and `R_Y`.
    AroundB,
    /// `R_Y·R_C·R_Z = R_A·R_X·R_B`, unknowns `R_Zᵀ ⊗ R_Y` and `R_X`.
    AroundC,
}

/// The result of [`solve`].
#[derive(Debug, Clone, PartialEq)]
pub struct Solution {
    /// `X`: camera in the active flange.
    pub x: Iso3,
    /// `Y`: passive base in the active base.
    pub y: Iso3,
    /// `Z`: target in the passive flange.
    pub z: Iso3,
    /// Where the iteration started.
    pub start: Estimate,
    /// The lifted form the closed form used (`None` when started from given values).
    pub lifting: Option<Lifting>,
    /// How the iteration ended.
    pub status: Status,
    /// The test that ended it.
    pub termination: Termination,
    /// Iterations performed.
    pub iterations: usize,
    /// Per-iteration history.
    pub history: Vec<Step>,
    /// The cost at the start.
    pub initial_cost: f64,
    /// The cost at the end.
    pub final_cost: f64,
    /// The engine's covariance of `X`, `Y`, `Z` at the estimate: right tangents `[θ; ρ]`
    /// (rad, m) in the order `X.rot_x … Z.pos_z` ([`COORDINATES`]); `None` if the engine
    /// could not form it.
    pub covariance: Option<Covariance>,
}

impl Solution {
    /// The estimate as one value.
    pub fn estimate(&self) -> Estimate {
        Estimate {
            x: self.x,
            y: self.y,
            z: self.z,
        }
    }
}

/// One of the three measured data sets.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Data {
    /// `A`: the active arm's flange in its base.
    Active,
    /// `B`: the target in the camera (measured).
    Camera,
    /// `C`: the passive arm's flange in its base.
    Passive,
}

impl Data {
    fn letter(self) -> &'static str {
        match self {
            Data::Active => "A",
            Data::Camera => "B",
            Data::Passive => "C",
        }
    }

    /// The unknowns its motion separates, and the frame its rotation axes are given in.
    fn traded(self) -> (&'static str, &'static str) {
        match self {
            Data::Active => ("X and Y", "the active base"),
            Data::Camera => ("X and Z", "the target frame"),
            Data::Passive => ("Y and Z", "the passive base"),
        }
    }
}

impl fmt::Display for Data {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let name = match self {
            Data::Active => "the active arm's pose",
            Data::Camera => "the camera measurement",
            Data::Passive => "the passive arm's pose",
        };
        write!(f, "{name} ({})", self.letter())
    }
}

/// Why the data do not determine `X`, `Y` and `Z`.
#[derive(Debug, Clone, PartialEq)]
pub enum Degeneracy {
    /// One data set never changes: two unknowns are determined only through a composite
    /// (6 directions).
    Still(Data),
    /// One data set never rotates: a translation traded between two unknowns is undetermined
    /// in every direction (3), and the rotation equations leave a rotation traded between
    /// them (3 more, which translations of the arms may fix).
    FixedOrientation(Data),
    /// All rotations of one data set (relative to its first) are about one axis: the
    /// translation along it is traded between two unknowns, and the rotation equations leave
    /// the rotation about it (which translations of the arms may fix).
    SingleAxis {
        /// The data set.
        data: Data,
        /// The common axis (active or passive base for `A`, `C`; target frame for `B`).
        axis: [f64; 3],
    },
    /// The lifted rotation system has a null space of this dimension (1 for usable data).
    RotationsUndetermined {
        /// Its dimension.
        nullity: usize,
    },
    /// The translation equations given the rotations are rank-deficient by this much.
    TranslationsUndetermined {
        /// The rank deficiency.
        nullity: usize,
    },
    /// The linearised equations at the solution leave this many directions undetermined.
    Undetermined {
        /// The number of undetermined directions.
        nullity: usize,
    },
}

impl fmt::Display for Degeneracy {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Degeneracy::Still(d) => {
                let (pair, _) = d.traded();
                let composite = match d {
                    Data::Active => "A·X and Y",
                    Data::Camera => "X·B and Z",
                    Data::Passive => "Y and C·Z",
                };
                write!(
                    f,
                    "{d} never changes: {pair} separate only up to a composite ({composite} trade off)"
                )
            }
            Degeneracy::FixedOrientation(d) => {
                let (pair, _) = d.traded();
                write!(
                    f,
                    "{d} never rotates: the translations of {pair} trade off in every direction, \
                     and the rotation equations leave a rotation traded between them"
                )
            }
            Degeneracy::SingleAxis { data, axis } => {
                let (pair, frame) = data.traded();
                write!(
                    f,
                    "all rotations of {data} are about one axis [{:.3}, {:.3}, {:.3}] of {frame}: \
                     the translation along it (and, in the rotation equations, the rotation about it) \
                     is traded between {pair}",
                    axis[0], axis[1], axis[2]
                )
            }
            Degeneracy::RotationsUndetermined { nullity } => write!(
                f,
                "the lifted rotation equations have a {nullity}-dimensional null space (1 expected): \
                 the rotations of X, Y, Z are not determined"
            ),
            Degeneracy::TranslationsUndetermined { nullity } => write!(
                f,
                "the translation equations are rank-deficient by {nullity}: the translations of X, Y, Z are not determined"
            ),
            Degeneracy::Undetermined { nullity } => write!(
                f,
                "the linearised equations leave {nullity} direction(s) of X, Y, Z undetermined at the solution"
            ),
        }
    }
}

/// A direction of `(X, Y, Z)` along which the equations do not change: right tangents
/// `[θ; ρ]` of each (`X·Exp(x)`, …), together of unit norm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NullDirection {
    /// The tangent of `X`.
    pub x: Vector6<f64>,
    /// The tangent of `Y`.
    pub y: Vector6<f64>,
    /// The tangent of `Z`.
    pub z: Vector6<f64>,
}

impl NullDirection {
    fn normalised(x: Vector6<f64>, y: Vector6<f64>, z: Vector6<f64>) -> Self {
        let n = (x.norm_squared() + y.norm_squared() + z.norm_squared())
            .sqrt()
            .max(1e-300);
        NullDirection {
            x: x / n,
            y: y / n,
            z: z / n,
        }
    }
}

/// Why [`solve`] cannot produce an estimate.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum AxbyczError {
    /// The three lists differ in length.
    #[error(
        "{a} active poses (A), {b} camera measurements (B) and {c} passive poses (C): one of each per stop"
    )]
    LengthMismatch { a: usize, b: usize, c: usize },
    /// Not enough stops.
    #[error("{what} needs at least {needed} stops, got {got}")]
    TooFewStops {
        what: &'static str,
        needed: usize,
        got: usize,
    },
    /// A pose has a NaN or infinite entry.
    #[error("{data} at stop {index} (0-based) is not finite")]
    NonFinite { data: Data, index: usize },
    /// A pose's rotation is not orthonormal.
    #[error(
        "{data} at stop {index} (0-based) has a rotation that is not orthonormal (quaternion norm off by {deviation:.3e})"
    )]
    NotOrthonormal {
        data: Data,
        index: usize,
        deviation: f64,
    },
    /// An option out of range.
    #[error("option `{option}`: {message}")]
    InvalidOption {
        option: &'static str,
        message: String,
    },
    /// The least-squares engine could not start (residuals not finite at the start values).
    #[error("the least-squares engine could not start: {0}")]
    Engine(String),
    /// The data do not determine the unknowns.
    #[error("degenerate data: {kind}")]
    Degenerate {
        /// What is wrong.
        kind: Degeneracy,
        /// The undetermined directions, at [`Options::reference`] (or at the solution).
        directions: Vec<NullDirection>,
    },
}

/// Solves `A_i·X·B_i = Y·C_i·Z` for `X`, `Y`, `Z` from stops `(A_i, B_i, C_i)`.
///
/// 1. Checks the input and the data's motion ([`Degeneracy::Still`],
///    [`Degeneracy::FixedOrientation`], [`Degeneracy::SingleAxis`]).
/// 2. Starts from [`closed_form`] or from given values.
/// 3. Refines on the shared engine ([`refine_from`]).
/// 4. Checks that the engine's rank analysis at the solution found no undetermined
///    direction ([`Degeneracy::Undetermined`] otherwise).
///
/// Non-convergence is a [`Status`] in the solution; errors are for unusable data only.
pub fn solve(
    a: &[Iso3],
    b: &[Iso3],
    c: &[Iso3],
    options: &Options,
) -> Result<Solution, AxbyczError> {
    let needed = match options.start {
        Start::ClosedForm => MIN_STOPS_CLOSED_FORM,
        Start::From(_) => MIN_STOPS_ITERATIVE,
    };
    validate(a, b, c, needed, "AXB = YCZ")?;
    let residuals = AxbyczResiduals::new(a, b, c, options)?;
    let reference = options.reference.unwrap_or(match options.start {
        Start::From(e) => e,
        Start::ClosedForm => Estimate {
            x: Iso3::identity(),
            y: Iso3::identity(),
            z: Iso3::identity(),
        },
    });
    let motions = [
        Motion::of(Data::Active, a, options),
        Motion::of(Data::Passive, c, options),
        Motion::of(Data::Camera, b, options),
    ];
    for m in &motions {
        let kind = if m.still(options) {
            Some(Degeneracy::Still(m.data))
        } else {
            m.rotation_degeneracy(options)
        };
        if let Some(kind) = kind {
            let directions = gauge(&kind, a, b, c, &reference);
            return Err(degenerate(kind, directions));
        }
    }
    let (start, lifting) = match options.start {
        Start::From(e) => (e, None),
        Start::ClosedForm => {
            let (e, l) = closed_form_unchecked(a, b, c, options)?;
            (e, Some(l))
        }
    };
    let refined = refine(&residuals, &start, options)?;
    if !refined.null_space.is_empty() {
        let nullity = refined.null_space.len();
        let directions = residuals.weakest_directions(&refined.estimate, nullity);
        return Err(degenerate(Degeneracy::Undetermined { nullity }, directions));
    }
    let end = refined.estimate;
    Ok(Solution {
        x: end.x,
        y: end.y,
        z: end.z,
        start,
        lifting,
        status: refined.status,
        termination: refined.termination,
        iterations: refined.history.len(),
        history: refined.history,
        initial_cost: refined.initial_cost,
        final_cost: refined.final_cost,
        covariance: refined.covariance,
    })
}

/// The closed form alone: the rotations from the lifted linear system, then the translations
/// by linear least squares. Exact on noise-free data; the starting point of [`solve`].
pub fn closed_form(
    a: &[Iso3],
    b: &[Iso3],
    c: &[Iso3],
    options: &Options,
) -> Result<(Estimate, Lifting), AxbyczError> {
    validate(a, b, c, MIN_STOPS_CLOSED_FORM, "the closed form")?;
    closed_form_unchecked(a, b, c, options)
}

fn degenerate(kind: Degeneracy, directions: Vec<NullDirection>) -> AxbyczError {
    AxbyczError::Degenerate { kind, directions }
}

fn validate(
    a: &[Iso3],
    b: &[Iso3],
    c: &[Iso3],
    needed: usize,
    what: &'static str,
) -> Result<(), AxbyczError> {
    if a.len() != b.len() || a.len() != c.len() {
        return Err(AxbyczError::LengthMismatch {
            a: a.len(),
            b: b.len(),
            c: c.len(),
        });
    }
    if a.len() < needed {
        return Err(AxbyczError::TooFewStops {
            what,
            needed,
            got: a.len(),
        });
    }
    for (data, poses) in [(Data::Active, a), (Data::Camera, b), (Data::Passive, c)] {
        for (index, t) in poses.iter().enumerate() {
            let q = t.rotation.quaternion().coords;
            if !t
                .translation
                .vector
                .iter()
                .chain(q.iter())
                .all(|v| v.is_finite())
            {
                return Err(AxbyczError::NonFinite { data, index });
            }
            let deviation = (q.norm() - 1.0).abs();
            if deviation > ORTHONORMALITY_TOLERANCE {
                return Err(AxbyczError::NotOrthonormal {
                    data,
                    index,
                    deviation,
                });
            }
        }
    }
    Ok(())
}

fn rot(t: &Iso3) -> Matrix3<f64> {
    t.rotation.to_rotation_matrix().into_inner()
}

fn vec9(m: &Matrix3<f64>) -> SVector<f64, 9> {
    SVector::<f64, 9>::from_column_slice(m.as_slice())
}

fn mat3(v: &SVector<f64, 9>) -> Matrix3<f64> {
    Matrix3::from_column_slice(v.as_slice())
}

/// How one data set moves relative to its first pose (one pass, O(1) memory).
struct Motion {
    data: Data,
    /// Largest rotation from the first pose (rad).
    max_angle: f64,
    /// Largest translation from the first pose (m).
    max_distance: f64,
    /// The axis of the first relative rotation larger than `min_rotation`.
    axis: Option<Vector3<f64>>,
    /// Largest `‖axis × axis_i‖` over the other relative rotations larger than `min_rotation`.
    axis_spread: f64,
}

impl Motion {
    /// Relative rotations `R_i·R_0ᵀ` for the arms (their axes in the base frame, where the arm
    /// rotates its flange), `R_0ᵀ·R_i` for the camera measurement (in the target frame).
    fn of(data: Data, poses: &[Iso3], options: &Options) -> Motion {
        // (`validate` has made sure there are poses; without any nothing moves.)
        let first = poses.first().copied().unwrap_or_else(Iso3::identity);
        let mut m = Motion {
            data,
            max_angle: 0.0,
            max_distance: 0.0,
            axis: None,
            axis_spread: 0.0,
        };
        for p in poses {
            let relative = match data {
                Data::Camera => first.rotation.inverse() * p.rotation,
                Data::Active | Data::Passive => p.rotation * first.rotation.inverse(),
            };
            let angle = relative.angle();
            m.max_angle = m.max_angle.max(angle);
            m.max_distance = m
                .max_distance
                .max((p.translation.vector - first.translation.vector).norm());
            if angle <= options.min_rotation {
                continue;
            }
            let Some(axis) = relative.axis() else {
                continue;
            };
            match m.axis {
                None => m.axis = Some(axis.into_inner()),
                Some(first_axis) => {
                    m.axis_spread = m.axis_spread.max(first_axis.cross(&axis).norm());
                }
            }
        }
        m
    }

    fn still(&self, options: &Options) -> bool {
        self.max_angle <= options.min_rotation && self.max_distance <= options.min_translation
    }

    fn rotation_degeneracy(&self, options: &Options) -> Option<Degeneracy> {
        match self.axis {
            None => Some(Degeneracy::FixedOrientation(self.data)),
            Some(axis) if self.axis_spread < options.axis_tolerance => {
                Some(Degeneracy::SingleAxis {
                    data: self.data,
                    axis: [axis.x, axis.y, axis.z],
                })
            }
            Some(_) => None,
        }
    }
}

/// The gauge directions (W10) of a named degeneracy at `e` (right tangents), with the first
/// stop's poses.
fn gauge(
    kind: &Degeneracy,
    a: &[Iso3],
    b: &[Iso3],
    c: &[Iso3],
    e: &Estimate,
) -> Vec<NullDirection> {
    let (Some(&a0), Some(&b0), Some(&c0)) = (a.first(), b.first(), c.first()) else {
        return Vec::new();
    };
    let zero = Vector6::zeros();
    let rotation = |w: Vector3<f64>| se3::join(&w, &Vector3::zeros());
    let basis = |k: usize| Vector6::from_fn(|i, _| f64::from(u8::from(i == k)));
    let rbasis = |k: usize| Vector3::from_fn(|i, _| f64::from(u8::from(i == k)));
    let (rx, ry, rz) = (rot(&e.x), rot(&e.y), rot(&e.z));
    let (ra0, rb0, rc0) = (rot(&a0), rot(&b0), rot(&c0));
    match kind {
        // X' = A₀⁻¹·M·A₀·X, Y' = M·Y: δY = Ad(Y⁻¹·A₀·X)·δX.
        Degeneracy::Still(Data::Active) => (0..6)
            .map(|k| {
                let dx = basis(k);
                NullDirection::normalised(dx, se3::adjoint(&(e.y.inverse() * a0 * e.x)) * dx, zero)
            })
            .collect(),
        // Y' = Y·M, Z' = C₀⁻¹·M⁻¹·C₀·Z: δZ = −Ad(Z⁻¹·C₀⁻¹)·δY.
        Degeneracy::Still(Data::Passive) => (0..6)
            .map(|k| {
                let dy = basis(k);
                NullDirection::normalised(
                    zero,
                    dy,
                    -se3::adjoint(&(e.z.inverse() * c0.inverse())) * dy,
                )
            })
            .collect(),
        // X' = X·M, Z' = Z·B₀⁻¹·M·B₀: δZ = Ad(B₀⁻¹)·δX.
        Degeneracy::Still(Data::Camera) => (0..6)
            .map(|k| {
                let dx = basis(k);
                NullDirection::normalised(dx, zero, se3::adjoint(&b0.inverse()) * dx)
            })
            .collect(),
        Degeneracy::FixedOrientation(data) => {
            let r: Vec<NullDirection> = (0..3)
                .map(|k| {
                    rotation_gauge(
                        *data,
                        rbasis(k),
                        (&rx, &ry, &rz),
                        (&ra0, &rb0, &rc0),
                        &rotation,
                    )
                })
                .collect();
            r.iter()
                .copied()
                .chain(r.iter().map(as_translation))
                .collect()
        }
        Degeneracy::SingleAxis { data, axis } => {
            let w = Vector3::from(*axis);
            // The axis is in the data's own frame; express the gauge through the unknown it
            // rotates directly (Y for A and C, Z for B).
            let w = match data {
                Data::Active => ry.transpose() * w,
                Data::Passive => w,
                Data::Camera => rb0 * w,
            };
            let r = rotation_gauge(*data, w, (&rx, &ry, &rz), (&ra0, &rb0, &rc0), &rotation);
            vec![r, as_translation(&r)]
        }
        Degeneracy::RotationsUndetermined { .. }
        | Degeneracy::TranslationsUndetermined { .. }
        | Degeneracy::Undetermined { .. } => Vec::new(),
    }
}

/// The translation gauge that goes with a rotation gauge of [`rotation_gauge`]: the same
/// vectors as translations (`ρ = θ`). With `R_A` constant or about one axis `a`, `t_X' = t_X + u`,
/// `t_Y' = t_Y + R_A·u` leaves (W3) unchanged when `R_A·u` is the same at every stop; likewise
/// `t_Z' = t_Z + u`, `t_Y' = t_Y − R_Y·R_C·u` for `C`, and `t_Z' = t_Z + R_Z·v`,
/// `t_X' = t_X + R_X·R_B₀·v` for `B`.
fn as_translation(d: &NullDirection) -> NullDirection {
    let shift = |v: &Vector6<f64>| se3::join(&Vector3::zeros(), &v.fixed_rows::<3>(0).into());
    NullDirection {
        x: shift(&d.x),
        y: shift(&d.y),
        z: shift(&d.z),
    }
}

/// The rotation gauges of the rotation equation, parameterised by one unknown's tangent `w`:
/// - `A` constant or about one axis (`R_X' = R_A₀ᵀ·M·R_A₀·R_X`, `R_Y' = M·R_Y`): `w = δθ_Y`,
///   `δθ_X = (R_A₀·R_X)ᵀ·R_Y·w`;
/// - `C` (`R_Y' = R_Y·M`, `R_Z' = R_C₀ᵀ·Mᵀ·R_C₀·R_Z`): `w = δθ_Y`, `δθ_Z = −(R_C₀·R_Z)ᵀ·w`;
/// - `B` (`R_X' = R_X·M`, `R_Z' = R_Z·R_B₀ᵀ·M·R_B₀`): `w = δθ_X`, `δθ_Z = R_B₀ᵀ·w`.
fn rotation_gauge(
    data: Data,
    w: Vector3<f64>,
    (rx, ry, rz): (&Matrix3<f64>, &Matrix3<f64>, &Matrix3<f64>),
    (ra0, rb0, rc0): (&Matrix3<f64>, &Matrix3<f64>, &Matrix3<f64>),
    rotation: &dyn Fn(Vector3<f64>) -> Vector6<f64>,
) -> NullDirection {
    let zero = Vector6::zeros();
    match data {
        Data::Active => {
            NullDirection::normalised(rotation((ra0 * rx).transpose() * ry * w), rotation(w), zero)
        }
        Data::Passive => {
            NullDirection::normalised(zero, rotation(w), rotation(-(rc0 * rz).transpose() * w))
        }
        Data::Camera => NullDirection::normalised(rotation(w), zero, rotation(rb0.transpose() * w)),
    }
}

/// One lifted form `U₁·M_i·U₂ = P_i·V·Q_i` (W4) of the rotation equation, accumulated as the
/// blocks of its normal matrix. With `W = U₂ᵀ ⊗ U₁`, `m_i = vec(M_i)`, `v = vec(V)` and
/// `L_i = Q_iᵀ ⊗ P_i` (orthogonal), each stop gives `W·m_i = L_i·v` (`vec(P·V·Q) = (Qᵀ ⊗ P)·vec(V)`),
/// 9 equations in the 90 unknowns `(vec(W), v)`.
struct LiftedSystem {
    lifting: Lifting,
    /// `S_mm = Σ m_i·m_iᵀ`.
    smm: SMatrix<f64, 9, 9>,
    /// Block `k` of `S_ml = Σ (m_i ⊗ I₉)·L_i`, i.e. `Σ m_i[k]·L_i`.
    sml: [SMatrix<f64, 9, 9>; 9],
    /// The number of stops (`Σ L_iᵀ·L_i = n·I₉`).
    n: usize,
}

impl LiftedSystem {
    fn new(lifting: Lifting) -> Self {
        LiftedSystem {
            lifting,
            smm: SMatrix::zeros(),
            sml: [SMatrix::zeros(); 9],
            n: 0,
        }
    }

    fn add(&mut self, m: &Matrix3<f64>, p: &Matrix3<f64>, q: &Matrix3<f64>) {
        let mv = vec9(m);
        let l: SMatrix<f64, 9, 9> = q.transpose().kronecker(p);
        self.smm += mv * mv.transpose();
        for (k, block) in self.sml.iter_mut().enumerate() {
            *block += l * mv[k];
        }
        self.n += 1;
    }

    /// `λ_min/λ_max` of `S_mm`: how fully the `M_i` span the 3×3 matrices (0 when they do not).
    fn spread(&self) -> f64 {
        let e = self.smm.symmetric_eigenvalues();
        e.min() / e.max().max(1e-300)
    }

    /// `(U₁, U₂, V)`, or the dimension of the null space when it is not 1 (reported as 2 when
    /// a null vector exists but does not scale to rotations: a second solution is mixed in).
    ///
    /// Eliminating `W` (`W·S_mm = Σ L_i·v·m_iᵀ`) leaves the 9×9 Schur complement (W5)
    /// `S = n·I₉ − S_mlᵀ·(S_mm⁻¹ ⊗ I₉)·S_ml`, whose null vector is `v` up to scale; then
    /// `vec(W) = (S_mm⁻¹ ⊗ I₉)·S_ml·v`. The scale is fixed by `det V = 1`, and `U₁`, `U₂` come
    /// from the rank-one rearrangement `R(W) = vec(U₂ᵀ)·vec(U₁)ᵀ` (W6, its leading singular pair).
    fn solve(&self, rank_tolerance: f64) -> Result<[Matrix3<f64>; 3], usize> {
        let e = self.smm.symmetric_eigenvalues();
        let scale = e.max().max(1e-300);
        let spanned = e.iter().filter(|l| **l > rank_tolerance * scale).count();
        let inv = self
            .smm
            .try_inverse()
            .filter(|_| spanned == 9)
            .ok_or(9 * (9 - spanned))?;
        let mut schur = SMatrix::<f64, 9, 9>::identity() * self.n as f64;
        for k in 0..9 {
            for l in 0..9 {
                schur -= self.sml[k].transpose() * self.sml[l] * inv[(k, l)];
            }
        }
        let eig = SymmetricEigen::new(schur);
        let mut order: Vec<usize> = (0..9).collect();
        order.sort_by(|i, j| eig.eigenvalues[*i].total_cmp(&eig.eigenvalues[*j]));
        let n = self.n as f64;
        let nullity = (0..9)
            .filter(|&i| eig.eigenvalues[i] <= rank_tolerance * n)
            .count()
            .max(1);
        if nullity > 1 {
            return Err(nullity);
        }
        let v: SVector<f64, 9> = eig.eigenvectors.column(order[0]).into_owned();
        let v_hat = mat3(&v);
        let det = v_hat.determinant();
        if det.is_nan() || det.abs() <= 1e-12 {
            return Err(2);
        }
        let s = det.cbrt();
        let v_rot = so3::project_to_rotation(&(v_hat / s)).ok_or(2usize)?;
        // Column k of W is Σ_l S_mm⁻¹[k, l]·(S_ml block l)·v, divided by the same scale.
        let mut w = SMatrix::<f64, 9, 9>::zeros();
        for k in 0..9 {
            let mut col = SVector::<f64, 9>::zeros();
            for l in 0..9 {
                col += self.sml[l] * v * inv[(k, l)];
            }
            w.set_column(k, &(col / s));
        }
        // R(W)[3l + k, 3j + i] = W[3k + i, 3l + j] = (U₂ᵀ)[k, l]·U₁[i, j].
        let rearranged = SMatrix::<f64, 9, 9>::from_fn(|r, col| {
            let (l, k) = (r / 3, r % 3);
            let (j, i) = (col / 3, col % 3);
            w[(3 * k + i, 3 * l + j)]
        });
        // The leading right singular vector from the eigenvectors of R(W)ᵀ·R(W): nalgebra's
        // SVD of an exactly rank-one 9×9 matrix can return a wrong singular pair.
        let gram = SymmetricEigen::new(rearranged.transpose() * rearranged);
        let q: SVector<f64, 9> = gram
            .eigenvectors
            .column(gram.eigenvalues.imax())
            .into_owned();
        // R(W)·q̂ = ±√3·vec(U₂ᵀ) for q̂ = ±vec(U₁)/√3; the sign makes det U₁ = +1.
        let sign = if mat3(&q).determinant() < 0.0 {
            -1.0
        } else {
            1.0
        };
        let u1 = mat3(&q) * (sign * 3f64.sqrt());
        let u2t = mat3(&(rearranged * q)) * (sign / 3f64.sqrt());
        let u1 = so3::project_to_rotation(&u1).ok_or(2usize)?;
        let u2 = so3::project_to_rotation(&u2t.transpose()).ok_or(2usize)?;
        Ok([u1.into_inner(), u2.into_inner(), v_rot.into_inner()])
    }
}

fn closed_form_unchecked(
    a: &[Iso3],
    b: &[Iso3],
    c: &[Iso3],
    options: &Options,
) -> Result<(Estimate, Lifting), AxbyczError> {
    let mut systems = [
        LiftedSystem::new(Lifting::AroundA),
        LiftedSystem::new(Lifting::AroundB),
        LiftedSystem::new(Lifting::AroundC),
    ];
    for ((pa, pb), pc) in a.iter().zip(b).zip(c) {
        let (ra, rb, rc) = (rot(pa), rot(pb), rot(pc));
        // R_Yᵀ·R_A·R_X = R_C·R_Z·R_Bᵀ
        systems[0].add(&ra, &rc, &rb.transpose());
        // R_X·R_B·R_Zᵀ = R_Aᵀ·R_Y·R_C
        systems[1].add(&rb, &ra.transpose(), &rc);
        // R_Y·R_C·R_Z = R_A·R_X·R_B
        systems[2].add(&rc, &ra, &rb);
    }
    // The data set whose rotations are spread most evenly over the 3×3 matrices first.
    systems.sort_by(|s, t| t.spread().total_cmp(&s.spread()));
    let mut nullity = usize::MAX;
    for s in &systems {
        let [u1, u2, v] = match s.solve(options.rank_tolerance) {
            Ok(r) => r,
            Err(k) => {
                nullity = nullity.min(k);
                continue;
            }
        };
        let (rx, ry, rz) = match s.lifting {
            Lifting::AroundA => (u2, u1.transpose(), v),
            Lifting::AroundB => (u1, v, u2.transpose()),
            Lifting::AroundC => (v, u1, u2),
        };
        let [tx, ty, tz] = translations(a, b, c, &rx, &ry, options.rank_tolerance)?;
        let pose = |r: &Matrix3<f64>, t: Vector3<f64>| {
            Iso3::from_parts(
                Translation3::from(t),
                UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r)),
            )
        };
        let estimate = Estimate {
            x: pose(&rx, tx),
            y: pose(&ry, ty),
            z: pose(&rz, tz),
        };
        return Ok((estimate, s.lifting));
    }
    Err(degenerate(
        Degeneracy::RotationsUndetermined { nullity },
        Vec::new(),
    ))
}

/// The translations given the rotations: `R_A·t_X − t_Y − R_Y·R_C·t_Z = R_Y·t_C − t_A −
/// R_A·R_X·t_B` ((W3) rearranged, (W7)), linear least squares by 9×9 normal equations.
fn translations(
    a: &[Iso3],
    b: &[Iso3],
    c: &[Iso3],
    rx: &Matrix3<f64>,
    ry: &Matrix3<f64>,
    rank_tolerance: f64,
) -> Result<[Vector3<f64>; 3], AxbyczError> {
    let mut n = SMatrix::<f64, 9, 9>::zeros();
    let mut rhs = SVector::<f64, 9>::zeros();
    for ((pa, pb), pc) in a.iter().zip(b).zip(c) {
        let (ra, rc) = (rot(pa), rot(pc));
        let mut g = SMatrix::<f64, 3, 9>::zeros();
        g.fixed_view_mut::<3, 3>(0, 0).copy_from(&ra);
        g.fixed_view_mut::<3, 3>(0, 3)
            .copy_from(&(-Matrix3::identity()));
        g.fixed_view_mut::<3, 3>(0, 6).copy_from(&(-ry * rc));
        let h =
            ry * pc.translation.vector - pa.translation.vector - ra * rx * pb.translation.vector;
        n += g.transpose() * g;
        rhs += g.transpose() * h;
    }
    let e = n.symmetric_eigenvalues();
    let nullity = e.iter().filter(|l| **l <= rank_tolerance * e.max()).count();
    let t = n
        .cholesky()
        .filter(|_| nullity == 0)
        .map(|ch| ch.solve(&rhs))
        .ok_or_else(|| {
            degenerate(
                Degeneracy::TranslationsUndetermined {
                    nullity: nullity.max(1),
                },
                Vec::new(),
            )
        })?;
    Ok([
        t.fixed_rows::<3>(0).into(),
        t.fixed_rows::<3>(3).into(),
        t.fixed_rows::<3>(6).into(),
    ])
}

/// Residual rows per stop: 9 of the rotation matrix difference, 3 of the translation.
pub const ROWS_PER_STOP: usize = 12;

/// The names of the parameter blocks of [`AxbyczResiduals`], in order.
pub const BLOCK_NAMES: [&str; 3] = ["X", "Y", "Z"];

/// The names of a block's tangent coordinates `[θ; ρ]` (right perturbation `T·Exp([θ; ρ])`,
/// `docs/conventions.md`): the covariance of [`Solution::covariance`] is named
/// `X.rot_x … Z.pos_z`.
pub const COORDINATES: [&str; 6] = ["rot_x", "rot_y", "rot_z", "pos_x", "pos_y", "pos_z"];

/// One stop's poses, decoded once.
#[derive(Debug, Clone, Copy)]
struct StopPoses {
    ra: Matrix3<f64>,
    ta: Vector3<f64>,
    rb: Matrix3<f64>,
    tb: Vector3<f64>,
    rc: Matrix3<f64>,
    tc: Vector3<f64>,
}

/// (W8) as residuals of the shared least-squares engine (`armcal_lsq`): three SE(3) blocks
/// `X`, `Y`, `Z` ([`BLOCK_NAMES`], right tangents [`COORDINATES`]) and one residual group
/// of [`ROWS_PER_STOP`] whitened rows per stop, so that a robust loss acts on whole stops:
///
/// ```text
/// r_F = vec(R_A·R_X·R_B − R_Y·R_C·R_Z) / (√2·σ_rot)                          (9 rows)
/// r_e = (R_A·R_X·t_B + R_A·t_X + t_A − R_Y·R_C·t_Z − R_Y·t_C − t_Y) / (ℓ·σ_rot)  (3 rows)
/// ```
///
/// with `ℓ` = [`Options::length_scale`] (`σ_pos/σ_rot`) and `σ_rot` =
/// [`Options::sigma_rotation`]. A rotation error `Exp(n)` of `B` moves the 9 rows by
/// `vec(R·[n]×)`, of norm `√2·‖n‖`, so both parts are in units of the measurement's standard
/// deviations and `JᵀJ` is the information of the estimate.
#[derive(Debug, Clone)]
pub struct AxbyczResiduals {
    stops: Vec<StopPoses>,
    groups: Vec<GroupSpec>,
    /// `1/(√2·σ_rot)`.
    rotation_weight: f64,
    /// `1/σ_pos = 1/(ℓ·σ_rot)`.
    position_weight: f64,
}

impl AxbyczResiduals {
    /// The residuals of stops `(A_i, B_i, C_i)` with the whitening and loss of `options`.
    pub fn new(a: &[Iso3], b: &[Iso3], c: &[Iso3], options: &Options) -> Result<Self, AxbyczError> {
        if a.len() != b.len() || a.len() != c.len() {
            return Err(AxbyczError::LengthMismatch {
                a: a.len(),
                b: b.len(),
                c: c.len(),
            });
        }
        check_weighting(options)?;
        let stops = a
            .iter()
            .zip(b)
            .zip(c)
            .map(|((pa, pb), pc)| StopPoses {
                ra: rot(pa),
                ta: pa.translation.vector,
                rb: rot(pb),
                tb: pb.translation.vector,
                rc: rot(pc),
                tc: pc.translation.vector,
            })
            .collect::<Vec<_>>();
        let groups = stops
            .iter()
            .map(|_| GroupSpec {
                rows: ROWS_PER_STOP,
                blocks: vec![0, 1, 2],
                loss: options.loss,
            })
            .collect();
        Ok(AxbyczResiduals {
            stops,
            groups,
            rotation_weight: 1.0 / (std::f64::consts::SQRT_2 * options.sigma_rotation),
            position_weight: 1.0 / (options.length_scale * options.sigma_rotation),
        })
    }

    /// The number of stops (residual groups).
    pub fn stops(&self) -> usize {
        self.stops.len()
    }

    /// `X`, `Y`, `Z` as the engine's parameter blocks (SE(3), free, no prior).
    pub fn blocks(e: &Estimate) -> Vec<ParameterBlock> {
        [e.x, e.y, e.z]
            .iter()
            .zip(BLOCK_NAMES)
            .map(|(t, name)| {
                let mut block = ParameterBlock::new(name, Arc::new(Se3), Se3::store(t));
                block.coordinate_names =
                    COORDINATES.iter().map(|c| format!("{name}.{c}")).collect();
                block
            })
            .collect()
    }

    /// The estimate held by blocks of [`AxbyczResiduals::blocks`].
    pub fn estimate(blocks: &[ParameterBlock]) -> Result<Estimate, EvalError> {
        let pose = |k: usize, name: &str| match blocks.get(k) {
            Some(b) if b.value.len() == 7 => Ok(Se3::load(&b.value)),
            _ => Err(EvalError(format!(
                "block {k} ({name}) is missing or not an SE(3) pose"
            ))),
        };
        Ok(Estimate {
            x: pose(0, "X")?,
            y: pose(1, "Y")?,
            z: pose(2, "Z")?,
        })
    }

    /// The `count` least determined directions at `e`: the eigenvectors of the column-scaled,
    /// loss-weighted `JᵀJ` (the scaling of the engine's rank analysis) of smallest eigenvalue,
    /// unscaled, as right tangents of `X`, `Y`, `Z`.
    fn weakest_directions(&self, e: &Estimate, count: usize) -> Vec<NullDirection> {
        let n = self.stops.len();
        let mut r = vec![0.0; ROWS_PER_STOP * n];
        let mut jacobians: Vec<Vec<DMatrix<f64>>> = (0..n)
            .map(|_| vec![DMatrix::zeros(ROWS_PER_STOP, 6); 3])
            .collect();
        if self
            .evaluate(&Self::blocks(e), &mut r, Some(&mut jacobians))
            .is_err()
        {
            return Vec::new();
        }
        let mut h = Normal::zeros();
        for ((blocks, rows), group) in jacobians
            .iter()
            .zip(r.chunks_exact(ROWS_PER_STOP))
            .zip(&self.groups)
        {
            let s: f64 = rows.iter().map(|v| v * v).sum();
            let weight = group.loss.evaluate(s).1.max(0.0);
            let mut j = Jacobian::zeros();
            for (k, m) in blocks.iter().enumerate() {
                for (col, c) in m.column_iter().enumerate() {
                    j.column_mut(6 * k + col).copy_from(&c);
                }
            }
            h += j.transpose() * j * weight;
        }
        let top = h.diagonal().max().max(0.0).sqrt();
        let scale = SVector::<f64, UNKNOWNS>::from_fn(|i, _| {
            let d = h[(i, i)].max(0.0).sqrt();
            if d > 1e-12 * top.max(1e-300) { d } else { 1.0 }
        });
        let scaled = Normal::from_fn(|i, j| h[(i, j)] / (scale[i] * scale[j]));
        if !scaled.iter().all(|v| v.is_finite()) {
            return Vec::new();
        }
        let eig = SymmetricEigen::new(scaled);
        let mut order: Vec<usize> = (0..UNKNOWNS).collect();
        order.sort_by(|i, j| eig.eigenvalues[*i].total_cmp(&eig.eigenvalues[*j]));
        order
            .iter()
            .take(count)
            .map(|&i| {
                let v = eig.eigenvectors.column(i);
                let part = |k: usize| Vector6::from_fn(|m, _| v[6 * k + m] / scale[6 * k + m]);
                NullDirection::normalised(part(0), part(1), part(2))
            })
            .collect()
    }
}

/// Unknowns of the three blocks together.
const UNKNOWNS: usize = 18;

type Jacobian = SMatrix<f64, ROWS_PER_STOP, UNKNOWNS>;
type Normal = SMatrix<f64, UNKNOWNS, UNKNOWNS>;

/// `m` is `rows × cols`.
fn has_shape(m: &DMatrix<f64>, rows: usize, cols: usize) -> bool {
    m.nrows() == rows && m.ncols() == cols
}

impl Residuals for AxbyczResiduals {
    fn groups(&self) -> &[GroupSpec] {
        &self.groups
    }

    /// The rows of (W8), whitened, and their Jacobians with respect to the right tangents
    /// (`T ← T·Exp([θ; ρ])`: `R ← R·(I + [θ]×)`, `t ← t + R·ρ` to first order):
    ///
    /// ```text
    /// ∂F/∂θ_X = vec(R_A·R_X·[e_k]×·R_B)      ∂e/∂θ_X = −R_A·R_X·[t_B]×      ∂e/∂ρ_X = R_A·R_X
    /// ∂F/∂θ_Y = −vec(R_Y·[e_k]×·R_C·R_Z)     ∂e/∂θ_Y = R_Y·[R_C·t_Z + t_C]×  ∂e/∂ρ_Y = −R_Y
    /// ∂F/∂θ_Z = −vec(R_Y·R_C·R_Z·[e_k]×)     ∂e/∂θ_Z = 0                    ∂e/∂ρ_Z = −R_Y·R_C·R_Z
    /// ```
    ///
    /// (`F` does not depend on `ρ`), each part scaled like its rows.
    fn evaluate(
        &self,
        blocks: &[ParameterBlock],
        residuals: &mut [f64],
        jacobians: Option<&mut [Vec<DMatrix<f64>>]>,
    ) -> Result<(), EvalError> {
        let e = Self::estimate(blocks)?;
        let n = self.stops.len();
        if residuals.len() != ROWS_PER_STOP * n {
            return Err(EvalError(format!(
                "{} residual rows for {n} stops ({ROWS_PER_STOP} each)",
                residuals.len()
            )));
        }
        let mut jacobians = jacobians;
        if let Some(j) = jacobians.as_deref() {
            let fits = j.len() == n
                && j.iter()
                    .all(|g| g.len() == 3 && g.iter().all(|m| has_shape(m, ROWS_PER_STOP, 6)));
            if !fits {
                return Err(EvalError(format!(
                    "the Jacobians must be {n} groups of three {ROWS_PER_STOP}×6 matrices"
                )));
            }
        }
        let (rx, ry, rz) = (rot(&e.x), rot(&e.y), rot(&e.z));
        let (tx, ty, tz) = (
            e.x.translation.vector,
            e.y.translation.vector,
            e.z.translation.vector,
        );
        let (wr, wp) = (self.rotation_weight, self.position_weight);
        for (i, (s, r)) in self
            .stops
            .iter()
            .zip(residuals.chunks_exact_mut(ROWS_PER_STOP))
            .enumerate()
        {
            let rarx = s.ra * rx;
            let ryrc = ry * s.rc;
            let ryrcrz = ryrc * rz;
            let f = rarx * s.rb - ryrcrz;
            let w = s.rc * tz + s.tc;
            let t = rarx * s.tb + s.ra * tx + s.ta - ry * w - ty;
            for (out, v) in r.iter_mut().zip(f.iter()) {
                *out = v * wr;
            }
            for (out, v) in r.iter_mut().skip(9).zip(t.iter()) {
                *out = v * wp;
            }
            let Some(groups) = jacobians.as_deref_mut() else {
                continue;
            };
            let Some([jx, jy, jz]) = groups.get_mut(i).map(Vec::as_mut_slice) else {
                return Err(EvalError(format!("no Jacobians for stop {i}")));
            };
            for m in [&mut *jx, &mut *jy, &mut *jz] {
                m.fill(0.0);
            }
            for k in 0..3 {
                let ek = skew(&Vector3::from_fn(|row, _| f64::from(u8::from(row == k))));
                jx.fixed_view_mut::<9, 1>(0, k)
                    .copy_from(&(vec9(&(rarx * ek * s.rb)) * wr));
                jy.fixed_view_mut::<9, 1>(0, k)
                    .copy_from(&(vec9(&(ry * ek * s.rc * rz)) * -wr));
                jz.fixed_view_mut::<9, 1>(0, k)
                    .copy_from(&(vec9(&(ryrcrz * ek)) * -wr));
            }
            jx.fixed_view_mut::<3, 3>(9, 0)
                .copy_from(&(rarx * skew(&s.tb) * -wp));
            jx.fixed_view_mut::<3, 3>(9, 3).copy_from(&(rarx * wp));
            jy.fixed_view_mut::<3, 3>(9, 0)
                .copy_from(&(ry * skew(&w) * wp));
            jy.fixed_view_mut::<3, 3>(9, 3).copy_from(&(ry * -wp));
            jz.fixed_view_mut::<3, 3>(9, 3).copy_from(&(ryrcrz * -wp));
        }
        Ok(())
    }
}

/// The whitening and the loss: `ℓ`, `σ_rot` and a robust loss's scale positive and finite.
fn check_weighting(options: &Options) -> Result<(), AxbyczError> {
    let positive = |option: &'static str, v: f64| {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(AxbyczError::InvalidOption {
                option,
                message: format!("expected a positive number, got {v}"),
            })
        }
    };
    positive("length_scale", options.length_scale)?;
    positive("sigma_rotation", options.sigma_rotation)?;
    match options.loss {
        Loss::Trivial => Ok(()),
        Loss::Huber { scale } | Loss::Cauchy { scale } => positive("loss", scale),
    }
}

/// One iteration of the engine (a trial step, accepted or not).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    /// 1-based.
    pub iteration: usize,
    /// The engine's step length, in its column-scaled coordinates (each coordinate over the
    /// norm of its Jacobian column).
    pub step: f64,
    /// The cost `½Σρ(‖r_i‖²)` of the whitened rows of (W8) after the iteration.
    pub cost: f64,
    /// The Levenberg–Marquardt damping μ used.
    pub damping: f64,
    /// Whether the step was accepted (a rejected step raises the damping; the test that ends
    /// the solve is recorded as a step not taken).
    pub accepted: bool,
}

impl From<&LmIteration> for Step {
    fn from(h: &LmIteration) -> Self {
        Step {
            iteration: h.iteration,
            step: h.step,
            cost: h.cost,
            damping: h.damping,
            accepted: h.accepted,
        }
    }
}

/// The outcome of [`refine_from`].
#[derive(Debug, Clone, PartialEq)]
pub struct Refined {
    /// The final estimate.
    pub estimate: Estimate,
    /// How the engine ended (its status, one to one).
    pub status: Status,
    /// The engine's test that ended it.
    pub termination: Termination,
    /// Per-iteration history.
    pub history: Vec<Step>,
    /// The cost at the start.
    pub initial_cost: f64,
    /// The cost at the end.
    pub final_cost: f64,
    /// The engine's covariance of the observable coordinates of `X`, `Y`, `Z` (right
    /// tangents, rad and m, named `X.rot_x … Z.pos_z`), `None` if it could not be formed.
    pub covariance: Option<Covariance>,
    /// The directions the engine found undetermined (held at their start values).
    pub null_space: Vec<armcal_lsq::NullDirection>,
}

/// Wu's least squares from `start` ((W8)–(W9)) on the shared engine: Levenberg–Marquardt
/// (`armcal_lsq`) over the three poses, the stops' whitened rows of [`AxbyczResiduals`], the
/// engine's termination tests, status, robust loss, rank analysis and covariance.
pub fn refine_from(
    a: &[Iso3],
    b: &[Iso3],
    c: &[Iso3],
    start: &Estimate,
    options: &Options,
) -> Result<Refined, AxbyczError> {
    validate(a, b, c, MIN_STOPS_ITERATIVE, "the iteration")?;
    let residuals = AxbyczResiduals::new(a, b, c, options)?;
    refine(&residuals, start, options)
}

/// The engine's settings for `options`: its default function, gradient and parameter
/// tolerances, `step_tolerance` in standard deviations, and the null-space tolerance
/// `√rank_tolerance` (a singular-value ratio).
fn engine_settings(options: &Options) -> LmSettings {
    LmSettings {
        max_iterations: options.max_iterations,
        step_tolerance: options.step_tolerance,
        null_space_tolerance: options.rank_tolerance.sqrt(),
        linear_solver: LinearSolver::Dense,
        ..LmSettings::default()
    }
}

fn engine_error(e: LmError) -> AxbyczError {
    match e {
        LmError::Settings(setting, message) => AxbyczError::InvalidOption {
            option: match setting {
                "null_space_tolerance" => "rank_tolerance",
                other => other,
            },
            message,
        },
        other => AxbyczError::Engine(other.to_string()),
    }
}

fn refine(
    residuals: &AxbyczResiduals,
    start: &Estimate,
    options: &Options,
) -> Result<Refined, AxbyczError> {
    let engine = LevenbergMarquardt::new(engine_settings(options)).map_err(engine_error)?;
    let report = engine
        .solve(residuals, AxbyczResiduals::blocks(start))
        .map_err(engine_error)?;
    let estimate = AxbyczResiduals::estimate(&report.blocks)
        .map_err(|e| AxbyczError::Engine(e.to_string()))?;
    let (reason, value, threshold) = report.termination;
    Ok(Refined {
        estimate,
        status: Status::from(report.status),
        termination: Termination::new(reason, value, threshold),
        history: report.history.iter().map(Step::from).collect(),
        initial_cost: report.initial_cost,
        final_cost: report.final_cost,
        covariance: report.covariance,
        null_space: report.null_space,
    })
}
