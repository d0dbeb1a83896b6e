//! The link model: how one row of a kinematic table turns parameters into a transform.
//!
//! A [`LinkModel`] is an open extension point. Every model is a fixed [`LinkModel::origin`]
//! followed by a product of elementary factors, each the exponential of a fixed unit generator
//! (a rotation about, or a translation along, one axis) times one of the link's parameters.
//! That one description gives the forward kinematics, both Jacobians and the identifiability
//! analysis, so a new model (a product-of-exponentials joint, a vendor's convention) is a type
//! implementing this trait, with no edit to the chain, the solvers or the scenario.
//!
//! The built-in models: [`Dh`], [`ModifiedDh`], [`Hayati`] and [`UrdfJoint`].

use std::fmt;

use armcal_geometry::Iso3;
use nalgebra::{Translation3, Unit, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::JointKind;

/// Whether a parameter is an angle (radians) or a length (metres).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ParamKind {
    /// An angle, in radians.
    Angle,
    /// A length, in metres.
    Length,
}

/// A kinematic parameter of a link model: its name in tables and reports, and its kind.
///
/// The DH family's parameters are the constants [`Param::ALPHA`], [`Param::A`], [`Param::D`],
/// [`Param::THETA`] and [`Param::BETA`]; a model of one's own declares its own with
/// [`Param::angle`] and [`Param::length`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Param {
    name: &'static str,
    kind: ParamKind,
}

impl Param {
    /// Link twist α (rad).
    pub const ALPHA: Param = Param::angle("alpha");
    /// Link length a (m).
    pub const A: Param = Param::length("a");
    /// Link offset d (m).
    pub const D: Param = Param::length("d");
    /// Joint offset θ (rad).
    pub const THETA: Param = Param::angle("theta");
    /// Hayati's rotation β about y (rad).
    pub const BETA: Param = Param::angle("beta");

    /// An angle parameter named `name`.
    pub const fn angle(name: &'static str) -> Param {
        Param {
            name,
            kind: ParamKind::Angle,
        }
    }

    /// A length parameter named `name`.
    pub const fn length(name: &'static str) -> Param {
        Param {
            name,
            kind: ParamKind::Length,
        }
    }

    /// The name used in tables, reports and parameter names (`alpha`, `dx`, …).
    pub fn name(self) -> &'static str {
        self.name
    }

    /// Angle or length.
    pub fn kind(self) -> ParamKind {
        self.kind
    }

    /// Whether the parameter is a length (metres).
    pub fn is_length(self) -> bool {
        self.kind == ParamKind::Length
    }
}

impl fmt::Display for Param {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name)
    }
}

/// What an elementary factor does along its axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Motion {
    /// A rotation about the axis by the parameter's value (rad).
    Rotation,
    /// A translation along the axis by the parameter's value (m).
    Translation,
}

/// One elementary factor `Exp(g·v)` of a link transform: the generator `g` is a unit rotation
/// about, or translation along, `axis`; `v` is the link's parameter number `parameter` (plus
/// the joint value, for the joint's own factor).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Factor {
    /// Rotation or translation.
    pub motion: Motion,
    /// The unit axis, in the frame just before the factor.
    pub axis: [f64; 3],
    /// Index into the model's [`LinkModel::parameters`].
    pub parameter: usize,
}

impl Factor {
    /// A rotation about `axis` (unit) by parameter `parameter`.
    pub const fn rotation(axis: [f64; 3], parameter: usize) -> Factor {
        Factor {
            motion: Motion::Rotation,
            axis,
            parameter,
        }
    }

    /// A translation along `axis` (unit) by parameter `parameter`.
    pub const fn translation(axis: [f64; 3], parameter: usize) -> Factor {
        Factor {
            motion: Motion::Translation,
            axis,
            parameter,
        }
    }

    /// The axis as a vector.
    pub fn axis(&self) -> Vector3<f64> {
        Vector3::from(self.axis)
    }

    /// `Exp(g·value)`.
    pub fn transform(&self, value: f64) -> Iso3 {
        let axis = self.axis();
        match self.motion {
            Motion::Rotation => Iso3::from_parts(
                Translation3::identity(),
                UnitQuaternion::from_axis_angle(&Unit::new_unchecked(axis), value),
            ),
            Motion::Translation => {
                Iso3::from_parts(Translation3::from(axis * value), UnitQuaternion::identity())
            }
        }
    }
}

const X: [f64; 3] = [1.0, 0.0, 0.0];
const Y: [f64; 3] = [0.0, 1.0, 0.0];
const Z: [f64; 3] = [0.0, 0.0, 1.0];

/// A link parameterisation: a fixed origin, then elementary factors scaled by parameters.
///
/// Implementors give the parameters, the factors in product order and which parameter a joint
/// shifts; [`LinkModel::transform`] may be overridden by a closed form of the same product
/// (the forward kinematics is the inner loop of every solver). The property test
/// `factors_multiply_to_the_link_transform` holds every built-in model to its factors.
///
/// ```
/// use armcal_kinematics::{Chain, Factor, JointKind, Link, LinkModel, Param};
/// use std::sync::Arc;
///
/// /// A joint about the parent's x axis followed by a length along the new y axis.
/// #[derive(Debug)]
/// struct XThenY;
///
/// impl LinkModel for XThenY {
///     fn name(&self) -> &str { "x_then_y" }
///     fn parameters(&self) -> &[Param] {
///         const P: [Param; 2] = [Param::angle("phi"), Param::length("l")];
///         &P
///     }
///     fn factors(&self) -> &[Factor] {
///         const F: [Factor; 2] = [Factor::rotation([1.0, 0.0, 0.0], 0), Factor::translation([0.0, 1.0, 0.0], 1)];
///         &F
///     }
///     fn joint_parameter(&self, joint: JointKind) -> Option<usize> {
///         (joint == JointKind::Revolute).then_some(0)
///     }
/// }
///
/// let link = Link::new(Arc::new(XThenY), JointKind::Revolute, vec![0.0, 0.5])?;
/// let tip = Chain::new(vec![link]).forward(&[std::f64::consts::FRAC_PI_2])?;
/// assert!((tip.translation.vector.z - 0.5).abs() < 1e-12);
/// # Ok::<(), armcal_kinematics::KinematicsError>(())
/// ```
pub trait LinkModel: fmt::Debug + Send + Sync {
    /// The model's name in scenario files and reports (`dh`, `urdf`, …).
    fn name(&self) -> &str;

    /// The parameters, in the order of the link's values.
    fn parameters(&self) -> &[Param];

    /// The elementary factors, in product order, after [`LinkModel::origin`].
    fn factors(&self) -> &[Factor];

    /// The parameter a joint of kind `joint` adds its value to (`None`: the model has no such
    /// joint, or the link is fixed).
    fn joint_parameter(&self, joint: JointKind) -> Option<usize>;

    /// The fixed transform before the factors (a URDF joint's nominal `<origin>`).
    fn origin(&self) -> Iso3 {
        Iso3::identity()
    }

    /// A name of the link's own (a URDF joint's name), if it has one.
    fn label(&self) -> Option<&str> {
        None
    }

    /// The names of the description's links this one joins, `(parent, child)` (a URDF
    /// joint's `<parent link>` and `<child link>`), if it was read from one.
    fn links(&self) -> Option<(&str, &str)> {
        None
    }

    /// `parent_from_child` at these parameter values (joint value already added):
    /// `origin · Π Exp(gᵢ·vᵢ)`.
    fn transform(&self, values: &[f64]) -> Iso3 {
        self.factors().iter().fold(self.origin(), |t, f| {
            t * f.transform(values.get(f.parameter).copied().unwrap_or(f64::NAN))
        })
    }
}

/// Standard Denavit–Hartenberg: `Rz(θ + q)·Tz(d)·Tx(a)·Rx(α)`; parameters `[α, a, d, θ]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Dh;

/// Modified DH (Craig): `Rx(α)·Tx(a)·Rz(θ + q)·Tz(d)`; parameters `[α, a, d, θ]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ModifiedDh;

/// Hayati (the paper's Appendix, corrected per ERRATA 1): `Rz(θ + q)·Tx(a)·Rx(α)·Ry(β)`, for
/// a joint nearly parallel to the previous one; parameters `[α, a, θ, β]` (no `d`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Hayati;

const DH_PARAMS: [Param; 4] = [Param::ALPHA, Param::A, Param::D, Param::THETA];
const HAYATI_PARAMS: [Param; 4] = [Param::ALPHA, Param::A, Param::THETA, Param::BETA];

/// `(cos, sin)` of the full angle and the half-angle quaternion pieces `(sin, cos)`.
fn half(angle: f64) -> (f64, f64) {
    (0.5 * angle).sin_cos()
}

fn dh_joint(joint: JointKind) -> Option<usize> {
    match joint {
        JointKind::Revolute => Some(3),
        JointKind::Prismatic => Some(2),
        JointKind::Fixed => None,
    }
}

// The closed forms below are the products of the factors, from half-angle quaternions: two
// half-angle sincos per link instead of three rotations and four products. Any finite angle
// gives a finite pose (a scaled axis's norm would overflow beyond 1e154).

impl LinkModel for Dh {
    fn name(&self) -> &str {
        "dh"
    }
    fn parameters(&self) -> &[Param] {
        &DH_PARAMS
    }
    fn factors(&self) -> &[Factor] {
        const F: [Factor; 4] = [
            Factor::rotation(Z, 3),
            Factor::translation(Z, 2),
            Factor::translation(X, 1),
            Factor::rotation(X, 0),
        ];
        &F
    }
    fn joint_parameter(&self, joint: JointKind) -> Option<usize> {
        dh_joint(joint)
    }
    fn transform(&self, v: &[f64]) -> Iso3 {
        let [alpha, a, d, theta] = four(v);
        let (sz, cz) = half(theta);
        let (sx, cx) = half(alpha);
        let (cos_t, sin_t) = (cz * cz - sz * sz, 2.0 * sz * cz);
        let rotation = nalgebra::Quaternion::new(cz, 0.0, 0.0, sz)
            * nalgebra::Quaternion::new(cx, sx, 0.0, 0.0);
        iso(rotation, Vector3::new(a * cos_t, a * sin_t, d))
    }
}

impl LinkModel for ModifiedDh {
    fn name(&self) -> &str {
        "modified_dh"
    }
    fn parameters(&self) -> &[Param] {
        &DH_PARAMS
    }
    fn factors(&self) -> &[Factor] {
        const F: [Factor; 4] = [
            Factor::rotation(X, 0),
            Factor::translation(X, 1),
            Factor::rotation(Z, 3),
            Factor::translation(Z, 2),
        ];
        &F
    }
    fn joint_parameter(&self, joint: JointKind) -> Option<usize> {
        dh_joint(joint)
    }
    fn transform(&self, v: &[f64]) -> Iso3 {
        let [alpha, a, d, theta] = four(v);
        let (sz, cz) = half(theta);
        let (sx, cx) = half(alpha);
        let (cos_a, sin_a) = (cx * cx - sx * sx, 2.0 * sx * cx);
        let rotation = nalgebra::Quaternion::new(cx, sx, 0.0, 0.0)
            * nalgebra::Quaternion::new(cz, 0.0, 0.0, sz);
        iso(rotation, Vector3::new(a, -d * sin_a, d * cos_a))
    }
}

impl LinkModel for Hayati {
    fn name(&self) -> &str {
        "hayati"
    }
    fn parameters(&self) -> &[Param] {
        &HAYATI_PARAMS
    }
    fn factors(&self) -> &[Factor] {
        const F: [Factor; 4] = [
            Factor::rotation(Z, 2),
            Factor::translation(X, 1),
            Factor::rotation(X, 0),
            Factor::rotation(Y, 3),
        ];
        &F
    }
    fn joint_parameter(&self, joint: JointKind) -> Option<usize> {
        // Hayati has no `d`: a prismatic joint has nothing to shift.
        (joint == JointKind::Revolute).then_some(2)
    }
    fn transform(&self, v: &[f64]) -> Iso3 {
        let [alpha, a, theta, beta] = four(v);
        let (sz, cz) = half(theta);
        let (sx, cx) = half(alpha);
        let (sy, cy) = half(beta);
        let (cos_t, sin_t) = (cz * cz - sz * sz, 2.0 * sz * cz);
        let rotation = nalgebra::Quaternion::new(cz, 0.0, 0.0, sz)
            * nalgebra::Quaternion::new(cx, sx, 0.0, 0.0)
            * nalgebra::Quaternion::new(cy, 0.0, sy, 0.0);
        iso(rotation, Vector3::new(a * cos_t, a * sin_t, 0.0))
    }
}

/// The first four values (NaN for missing ones: a visible wrong pose, never a panic).
fn four(v: &[f64]) -> [f64; 4] {
    std::array::from_fn(|i| v.get(i).copied().unwrap_or(f64::NAN))
}

fn iso(rotation: nalgebra::Quaternion<f64>, t: Vector3<f64>) -> Iso3 {
    Iso3::from_parts(
        Translation3::from(t),
        UnitQuaternion::new_unchecked(rotation),
    )
}

/// A URDF joint: `origin · Tx(dx)·Ty(dy)·Tz(dz) · Rz(dyaw)·Ry(dpitch)·Rx(droll) · J(offset + q)`,
/// with `origin` the file's `<origin xyz rpy>` and `J` the rotation about (revolute) or the
/// translation along (prismatic) the joint's `<axis>`.
///
/// The parameters are URDF-native corrections, all zero at the file's values: `offset` (the
/// joint's zero, rad or m; moving joints only) first, then the origin's position `dx, dy, dz`
/// (m) and rotation `droll, dpitch, dyaw` (rad, URDF's fixed-axis order, applied in the
/// origin's frame). The corrected `<origin>` a URDF can hold is the link at joint value 0: the
/// offset folds in, since a turn about (or a shift along) the axis leaves the axis in place.
#[derive(Debug, Clone, PartialEq)]
pub struct UrdfJoint {
    name: String,
    links: Option<(String, String)>,
    origin: Iso3,
    parameters: Vec<Param>,
    factors: Vec<Factor>,
    joint: JointKind,
}

const URDF_CORRECTIONS: [Param; 6] = [
    Param::length("dx"),
    Param::length("dy"),
    Param::length("dz"),
    Param::angle("droll"),
    Param::angle("dpitch"),
    Param::angle("dyaw"),
];

impl UrdfJoint {
    /// A joint named `name` with its `<origin>` as `parent_from_child`, the unit `axis` of a
    /// moving joint (ignored for a fixed one), and its kind.
    pub fn new(
        name: impl Into<String>,
        origin: Iso3,
        axis: Vector3<f64>,
        joint: JointKind,
    ) -> Self {
        let moving = joint != JointKind::Fixed;
        let mut parameters = Vec::with_capacity(7);
        if moving {
            parameters.push(match joint {
                JointKind::Prismatic => Param::length("offset"),
                _ => Param::angle("offset"),
            });
        }
        parameters.extend(URDF_CORRECTIONS);
        let k = usize::from(moving);
        let mut factors = vec![
            Factor::translation(X, k),
            Factor::translation(Y, k + 1),
            Factor::translation(Z, k + 2),
            Factor::rotation(Z, k + 5),
            Factor::rotation(Y, k + 4),
            Factor::rotation(X, k + 3),
        ];
        let axis = axis.try_normalize(0.0).unwrap_or_else(Vector3::z).into();
        match joint {
            JointKind::Revolute => factors.push(Factor::rotation(axis, 0)),
            JointKind::Prismatic => factors.push(Factor::translation(axis, 0)),
            JointKind::Fixed => {}
        }
        UrdfJoint {
            name: name.into(),
            links: None,
            origin,
            parameters,
            factors,
            joint,
        }
    }

    /// The same joint between the description's links `parent` and `child`.
    pub fn with_links(mut self, parent: impl Into<String>, child: impl Into<String>) -> Self {
        self.links = Some((parent.into(), child.into()));
        self
    }

    /// The joint's unit axis in its child frame (`None` for a fixed joint).
    pub fn axis(&self) -> Option<Vector3<f64>> {
        (self.joint != JointKind::Fixed)
            .then(|| self.factors.last().map(Factor::axis))
            .flatten()
    }
}

impl LinkModel for UrdfJoint {
    fn name(&self) -> &str {
        "urdf"
    }
    fn parameters(&self) -> &[Param] {
        &self.parameters
    }
    fn factors(&self) -> &[Factor] {
        &self.factors
    }
    fn joint_parameter(&self, joint: JointKind) -> Option<usize> {
        (joint != JointKind::Fixed && joint == self.joint).then_some(0)
    }
    fn origin(&self) -> Iso3 {
        self.origin
    }
    fn label(&self) -> Option<&str> {
        Some(&self.name)
    }
    fn links(&self) -> Option<(&str, &str)> {
        self.links.as_ref().map(|(p, c)| (p.as_str(), c.as_str()))
    }
}
