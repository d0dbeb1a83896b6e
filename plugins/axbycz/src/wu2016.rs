//! `A·X·B = Y·C·Z` from generic stops: a closed-form initialisation by a lifted (Kronecker)
//! linear system, then the iterative linearised least squares of Wu et al. (2016) over all
//! stops, rotations and translations together.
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
//! Memory is O(1) in the number of stops beyond the input: every stage accumulates fixed-size
//! normal equations in one pass over the data. The equation labels (W1)–(W10) are those of
//! `docs/solvers/wu2016.md`, which has the derivations.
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

use armcal_geometry::{Iso3, Matrix3, Vector3, Vector6, se3, skew, so3};
use armcal_problem::{Status, Termination};
use nalgebra::{Rotation3, SMatrix, SVector, SymmetricEigen, Translation3, UnitQuaternion};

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
    /// Iteration limit of the linearised least squares.
    pub max_iterations: usize,
    /// Stop when the update `‖ξ‖` (rotations in rad, translations in units of
    /// `length_scale`) is at most this.
    pub step_tolerance: f64,
    /// Metres per radian: translation residuals are divided by it so that they weigh like
    /// rotation residuals (use `σ_position / σ_rotation` of the measurements).
    pub length_scale: f64,
    /// Eigenvalues of a normal matrix below `rank_tolerance ×` its largest count as zero
    /// (a singular-value ratio of `√rank_tolerance`).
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
            step_tolerance: 1e-12,
            length_scale: 0.3,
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

/// One iteration of the linearised least squares.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    /// `‖ξ‖` of the applied update (rad; translations in units of `length_scale`).
    pub step: f64,
    /// Largest rotation change of `X`, `Y`, `Z` (rad).
    pub rotation_step: f64,
    /// Largest translation change (m).
    pub translation_step: f64,
    /// The cost `½Σ(‖R_A·R_X·R_B − R_Y·R_C·R_Z‖²_F + ‖e_t‖²/ℓ²)` after the update.
    pub cost: f64,
    /// The fraction of the Gauss–Newton step taken (1, or less after step halving).
    pub fraction: f64,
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
/// 3. Iterates the linearised least squares ([`refine_from`]).
/// 4. Checks that the normal matrix at the solution has full rank
///    ([`Degeneracy::Undetermined`] otherwise).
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
    let refined = refine(a, b, c, &start, options);
    let nulls = State::of(&refined.estimate).null_directions(a, b, c, options);
    if !nulls.is_empty() {
        return Err(degenerate(
            Degeneracy::Undetermined {
                nullity: nulls.len(),
            },
            nulls,
        ));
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
        let first = poses[0];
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
    let (a0, b0, c0) = (a[0], b[0], c[0]);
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
        let top = (0..9)
            .max_by(|i, j| gram.eigenvalues[*i].total_cmp(&gram.eigenvalues[*j]))
            .expect("nine eigenvalues");
        let q: SVector<f64, 9> = gram.eigenvectors.column(top).into_owned();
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

/// The iterate: rotations updated on the right (`R·Exp(δθ)`), translations additively.
#[derive(Debug, Clone, Copy)]
struct State {
    rx: Rotation3<f64>,
    ry: Rotation3<f64>,
    rz: Rotation3<f64>,
    tx: Vector3<f64>,
    ty: Vector3<f64>,
    tz: Vector3<f64>,
}

/// Residual rows per stop: 9 of the rotation matrix difference, 3 of the translation.
const ROWS: usize = 12;
/// Unknowns of one linearised step: `ξ = [δθ_X, δθ_Y, δθ_Z, τ_X, τ_Y, τ_Z]`, `t ← t + ℓ·τ`.
const UNKNOWNS: usize = 18;

type Jacobian = SMatrix<f64, ROWS, UNKNOWNS>;
type Normal = SMatrix<f64, UNKNOWNS, UNKNOWNS>;
type Update = SVector<f64, UNKNOWNS>;

impl State {
    fn of(e: &Estimate) -> State {
        State {
            rx: e.x.rotation.to_rotation_matrix(),
            ry: e.y.rotation.to_rotation_matrix(),
            rz: e.z.rotation.to_rotation_matrix(),
            tx: e.x.translation.vector,
            ty: e.y.translation.vector,
            tz: e.z.translation.vector,
        }
    }

    fn estimate(&self) -> Estimate {
        let pose = |r: &Rotation3<f64>, t: &Vector3<f64>| {
            Iso3::from_parts(
                Translation3::from(*t),
                UnitQuaternion::from_rotation_matrix(r),
            )
        };
        Estimate {
            x: pose(&self.rx, &self.tx),
            y: pose(&self.ry, &self.ty),
            z: pose(&self.rz, &self.tz),
        }
    }

    /// The residual of one stop ((W2)–(W3) as differences, the translation rows divided by
    /// `ℓ`) and, if asked, its Jacobian with respect to `ξ`:
    ///
    /// ```text
    /// ∂F/∂δθ_X = vec(R_A·R_X·[e_k]×·R_B)      ∂e/∂δθ_X = −R_A·R_X·[t_B]× / ℓ
    /// ∂F/∂δθ_Y = −vec(R_Y·[e_k]×·R_C·R_Z)     ∂e/∂δθ_Y = R_Y·[R_C·t_Z + t_C]× / ℓ
    /// ∂F/∂δθ_Z = −vec(R_Y·R_C·R_Z·[e_k]×)     ∂e/∂τ = [R_A, −I, −R_Y·R_C]
    /// ```
    fn stop(
        &self,
        a: &Iso3,
        b: &Iso3,
        c: &Iso3,
        ell: f64,
        jacobian: Option<&mut Jacobian>,
    ) -> SVector<f64, ROWS> {
        let (ra, rb, rc) = (rot(a), rot(b), rot(c));
        let (rx, ry, rz) = (self.rx.matrix(), self.ry.matrix(), self.rz.matrix());
        let (ta, tb, tc) = (
            a.translation.vector,
            b.translation.vector,
            c.translation.vector,
        );
        let rarx = ra * rx;
        let ryrc = ry * rc;
        let ryrcrz = ryrc * rz;
        let f = rarx * rb - ryrcrz;
        let w = rc * self.tz + tc;
        let e = (rarx * tb + ra * self.tx + ta - ry * w - self.ty) / ell;
        let mut r = SVector::<f64, ROWS>::zeros();
        r.fixed_rows_mut::<9>(0).copy_from(&vec9(&f));
        r.fixed_rows_mut::<3>(9).copy_from(&e);
        if let Some(j) = jacobian {
            j.fill(0.0);
            for k in 0..3 {
                let ek = skew(&Vector3::from_fn(|i, _| f64::from(u8::from(i == k))));
                j.fixed_view_mut::<9, 1>(0, k)
                    .copy_from(&vec9(&(rarx * ek * rb)));
                j.fixed_view_mut::<9, 1>(0, 3 + k)
                    .copy_from(&vec9(&(-(ry * ek * rc * rz))));
                j.fixed_view_mut::<9, 1>(0, 6 + k)
                    .copy_from(&vec9(&(-(ryrcrz * ek))));
            }
            j.fixed_view_mut::<3, 3>(9, 0)
                .copy_from(&(-(rarx * skew(&tb)) / ell));
            j.fixed_view_mut::<3, 3>(9, 3)
                .copy_from(&(ry * skew(&w) / ell));
            j.fixed_view_mut::<3, 3>(9, 9).copy_from(&ra);
            j.fixed_view_mut::<3, 3>(9, 12)
                .copy_from(&(-Matrix3::identity()));
            j.fixed_view_mut::<3, 3>(9, 15).copy_from(&(-ryrc));
        }
        r
    }

    fn cost(&self, a: &[Iso3], b: &[Iso3], c: &[Iso3], ell: f64) -> f64 {
        a.iter()
            .zip(b)
            .zip(c)
            .map(|((pa, pb), pc)| 0.5 * self.stop(pa, pb, pc, ell, None).norm_squared())
            .sum()
    }

    /// `(JᵀJ, Jᵀr, cost)` accumulated over the stops.
    fn normal(&self, a: &[Iso3], b: &[Iso3], c: &[Iso3], ell: f64) -> (Normal, Update, f64) {
        let mut h = Normal::zeros();
        let mut g = Update::zeros();
        let mut cost = 0.0;
        let mut j = Jacobian::zeros();
        for ((pa, pb), pc) in a.iter().zip(b).zip(c) {
            let r = self.stop(pa, pb, pc, ell, Some(&mut j));
            h += j.transpose() * j;
            g += j.transpose() * r;
            cost += 0.5 * r.norm_squared();
        }
        (h, g, cost)
    }

    fn plus(&self, xi: &Update, ell: f64) -> State {
        let part = |k: usize| -> Vector3<f64> { xi.fixed_rows::<3>(3 * k).into() };
        State {
            rx: self.rx * so3::exp(&part(0)),
            ry: self.ry * so3::exp(&part(1)),
            rz: self.rz * so3::exp(&part(2)),
            tx: self.tx + part(3) * ell,
            ty: self.ty + part(4) * ell,
            tz: self.tz + part(5) * ell,
        }
    }

    /// Eigenvectors of `JᵀJ` whose eigenvalue is below `rank_tolerance × λ_max`, as right
    /// tangents of `X`, `Y`, `Z` (`ρ = Rᵀ·ℓ·τ`: an additive translation change in the parent
    /// frame is `R·ρ`).
    fn null_directions(
        &self,
        a: &[Iso3],
        b: &[Iso3],
        c: &[Iso3],
        options: &Options,
    ) -> Vec<NullDirection> {
        let ell = options.length_scale;
        let (h, _, _) = self.normal(a, b, c, ell);
        if !h.iter().all(|v| v.is_finite()) {
            return Vec::new();
        }
        let eig = SymmetricEigen::new(h);
        let top = eig.eigenvalues.max().max(1e-300);
        (0..UNKNOWNS)
            .filter(|&i| eig.eigenvalues[i] <= options.rank_tolerance * top)
            .map(|i| {
                let xi = eig.eigenvectors.column(i);
                let part = |k: usize| -> Vector3<f64> { xi.fixed_rows::<3>(3 * k).into() };
                let tangent = |k: usize, r: &Rotation3<f64>| {
                    se3::join(&part(k), &(r.inverse() * part(3 + k) * ell))
                };
                NullDirection::normalised(
                    tangent(0, &self.rx),
                    tangent(1, &self.ry),
                    tangent(2, &self.rz),
                )
            })
            .collect()
    }
}

/// The outcome of [`refine_from`].
#[derive(Debug, Clone, PartialEq)]
pub struct Refined {
    /// The final estimate.
    pub estimate: Estimate,
    /// How the iteration ended.
    pub status: Status,
    /// The test that ended it.
    pub termination: Termination,
    /// Per-iteration history.
    pub history: Vec<Step>,
    /// The cost at the start.
    pub initial_cost: f64,
    /// The cost at the end.
    pub final_cost: f64,
}

/// Wu's iterative method from `start` ((W8)–(W9)): linearise `R ≈ R·(I + [δθ]×)` in both equations about the current
/// estimate, solve the stacked linear least squares for `ξ` (18 unknowns, 12 rows per stop,
/// accumulated as 18×18 normal equations), update, repeat (a Gauss–Newton iteration).
/// The update uses the exponential map so the rotations stay orthonormal, and a step that
/// would raise the cost is halved until it does not.
pub fn refine_from(
    a: &[Iso3],
    b: &[Iso3],
    c: &[Iso3],
    start: &Estimate,
    options: &Options,
) -> Result<Refined, AxbyczError> {
    validate(a, b, c, MIN_STOPS_ITERATIVE, "the iteration")?;
    Ok(refine(a, b, c, start, options))
}

/// Whether a trial cost is acceptable (false for NaN).
fn lowers(next: f64, cost: f64) -> bool {
    next <= cost
}

fn refine(a: &[Iso3], b: &[Iso3], c: &[Iso3], start: &Estimate, options: &Options) -> Refined {
    let ell = options.length_scale;
    let mut state = State::of(start);
    let initial_cost = state.cost(a, b, c, ell);
    let mut history = Vec::new();
    let end = |state: State, status, reason: &str, value, threshold, history, cost| Refined {
        estimate: state.estimate(),
        status,
        termination: Termination::new(reason, value, threshold),
        history,
        initial_cost,
        final_cost: cost,
    };
    let tol = options.step_tolerance;
    let mut cost = initial_cost;
    for _ in 0..options.max_iterations {
        let (h, g, _) = state.normal(a, b, c, ell);
        let Some(cholesky) = h.cholesky() else {
            let e = h.symmetric_eigenvalues();
            return end(
                state,
                Status::NumericallySingular,
                "normal_matrix_eigenvalue_ratio",
                e.min() / e.max(),
                options.rank_tolerance,
                history,
                cost,
            );
        };
        let xi = -cholesky.solve(&g);
        let step = xi.norm();
        if !step.is_finite() {
            return end(state, Status::Diverged, "step", step, tol, history, cost);
        }
        let mut fraction = 1.0;
        let mut next = state.plus(&xi, ell);
        let mut next_cost = next.cost(a, b, c, ell);
        while !lowers(next_cost, cost) && fraction > 1e-9 {
            fraction *= 0.5;
            next = state.plus(&(xi * fraction), ell);
            next_cost = next.cost(a, b, c, ell);
        }
        if !lowers(next_cost, cost) {
            // No fraction of a descent direction lowers the cost: a stationary point to
            // rounding (noise-free data end here or at the step test).
            return end(
                state,
                Status::Converged,
                "no_descent",
                step,
                tol,
                history,
                cost,
            );
        }
        let rotation_step = (0..3)
            .map(|k| xi.fixed_rows::<3>(3 * k).norm())
            .fold(0.0, f64::max)
            * fraction;
        let translation_step = (3..6)
            .map(|k| xi.fixed_rows::<3>(3 * k).norm())
            .fold(0.0, f64::max)
            * fraction
            * ell;
        state = next;
        cost = next_cost;
        history.push(Step {
            step: step * fraction,
            rotation_step,
            translation_step,
            cost,
            fraction,
        });
        if step * fraction <= tol {
            return end(
                state,
                Status::Converged,
                "step",
                step * fraction,
                tol,
                history,
                cost,
            );
        }
    }
    let last = history.last().map_or(f64::NAN, |s| s.step);
    end(
        state,
        Status::MaxIterations,
        "max_iterations",
        last,
        tol,
        history,
        cost,
    )
}
