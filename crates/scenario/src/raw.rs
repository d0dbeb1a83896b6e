//! The scenario file as written: serde structs that reject unknown keys and wrong types, in
//! the file's units. `build` validates them and converts to SI.
//!
//! The enums here are the file format's own (not the kinematics crate's serde names), so the
//! format stays what `docs/scenario-format.md` says whatever the internal types do.

use std::collections::BTreeMap;
use std::fmt;
use std::marker::PhantomData;

use armcal_problem::{AngleUnit, Units};
use serde::Deserialize;
use serde::de::{self, Deserializer, SeqAccess, Unexpected, Visitor};

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawScenario {
    pub schema_version: i64,
    pub name: String,
    pub description: Option<String>,
    pub units: Units,
    #[serde(default)]
    pub robots: Vec<RawRobot>,
    #[serde(default)]
    pub frames: Vec<RawFrame>,
    /// Plugin blocks are kept as tables: their keys belong to the plugin.
    #[serde(default)]
    pub constraints: Vec<toml::Table>,
    pub data: Option<RawData>,
    pub simulation: Option<RawSimulation>,
    #[serde(default)]
    pub solvers: Vec<toml::Table>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawRobot {
    pub name: String,
    /// The kinematic table; or else `urdf` with `base_link` and `tip_link`.
    pub links: Option<Vec<RawLink>>,
    /// A URDF file, relative to the scenario's folder.
    pub urdf: Option<String>,
    pub base_link: Option<String>,
    pub tip_link: Option<String>,
    /// `[[robots.calibrate]]`: kinematic parameters to estimate.
    #[serde(default)]
    pub calibrate: Vec<RawCalibrate>,
}

/// One `[[robots.calibrate]]` entry.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawCalibrate {
    #[serde(default)]
    pub links: Selection<LinkIndex>,
    #[serde(default)]
    pub parameters: Selection<RawParam>,
    pub prior: Option<RawKinematicPrior>,
}

/// `"all"` or an explicit list.
#[derive(Debug, Clone, PartialEq, Default)]
pub(crate) enum Selection<T> {
    #[default]
    All,
    List(Vec<T>),
}

/// What the elements of a [`Selection`] are, for error messages.
pub(crate) trait Listed {
    const WHAT: &'static str;
}

impl Listed for LinkIndex {
    const WHAT: &'static str = "1-based link indices";
}

/// A 1-based link index as written (range-checked in `build`, so that 0 and negative numbers
/// get the same message as too large ones).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct LinkIndex(pub i64);

impl<'de> Deserialize<'de> for LinkIndex {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct IndexVisitor;

        impl Visitor<'_> for IndexVisitor {
            type Value = LinkIndex;

            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a 1-based link index (an integer)")
            }

            fn visit_i64<E: de::Error>(self, v: i64) -> Result<Self::Value, E> {
                Ok(LinkIndex(v))
            }

            fn visit_u64<E: de::Error>(self, v: u64) -> Result<Self::Value, E> {
                i64::try_from(v)
                    .map(LinkIndex)
                    .map_err(|_| E::invalid_value(Unexpected::Unsigned(v), &self))
            }
        }

        deserializer.deserialize_any(IndexVisitor)
    }
}

impl Listed for RawParam {
    const WHAT: &'static str = "parameter names";
}

impl<'de, T: Deserialize<'de> + Listed> Deserialize<'de> for Selection<T> {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct SelectionVisitor<T>(PhantomData<T>);

        impl<'de, T: Deserialize<'de> + Listed> Visitor<'de> for SelectionVisitor<T> {
            type Value = Selection<T>;

            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                write!(f, "\"all\" or a list of {}", T::WHAT)
            }

            fn visit_str<E: de::Error>(self, v: &str) -> Result<Self::Value, E> {
                if v == "all" {
                    Ok(Selection::All)
                } else {
                    Err(E::invalid_value(Unexpected::Str(v), &self))
                }
            }

            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
                let mut items = Vec::new();
                while let Some(item) = seq.next_element()? {
                    items.push(item);
                }
                Ok(Selection::List(items))
            }
        }

        deserializer.deserialize_any(SelectionVisitor(PhantomData))
    }
}

/// A kinematic parameter as named in the file (`alpha`, `theta`, `dx`, …): checked against
/// the selected links' models in `build`, since a model of any kind may declare its own.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(transparent)]
pub(crate) struct RawParam(pub String);

/// Prior standard deviations of kinematic parameters, in the file's units.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawKinematicPrior {
    pub angle: Option<f64>,
    pub length: Option<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub(crate) enum RawModel {
    Dh,
    ModifiedDh,
    Hayati,
}

impl RawModel {
    pub fn name(self) -> &'static str {
        match self {
            RawModel::Dh => "dh",
            RawModel::ModifiedDh => "modified_dh",
            RawModel::Hayati => "hayati",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub(crate) enum RawJoint {
    #[default]
    Revolute,
    Prismatic,
    Fixed,
}

/// One row of a kinematic table. Which parameters are required depends on the model, so all
/// are optional here and checked in `build`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawLink {
    pub model: RawModel,
    #[serde(default)]
    pub joint: RawJoint,
    pub alpha: Option<f64>,
    pub a: Option<f64>,
    pub d: Option<f64>,
    pub theta: Option<f64>,
    pub beta: Option<f64>,
    pub limits: Option<[f64; 2]>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawFrame {
    pub name: String,
    pub parent: Option<String>,
    pub pose: Option<RawPose>,
    #[serde(default)]
    pub unknown: bool,
    pub prior: Option<RawFramePrior>,
}

/// Prior standard deviations of an unknown transform, in the file's units.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawFramePrior {
    pub rotation: Option<f64>,
    pub translation: Option<f64>,
}

/// One of three forms; which combination is allowed is checked in `build` (an untagged enum
/// would only say "did not match any variant").
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawPose {
    pub xyz: Option<[f64; 3]>,
    pub rpy: Option<[f64; 3]>,
    pub quat_wxyz: Option<[f64; 4]>,
    pub matrix: Option<[[f64; 4]; 4]>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawData {
    pub measurements: String,
    pub validation: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawSimulation {
    pub seed: u64,
    pub constraints: usize,
    pub points_per_constraint: usize,
    pub joint_noise: Option<f64>,
    pub max_attempts: Option<usize>,
    pub validation: Option<RawSimValidation>,
    /// By frame name.
    #[serde(default)]
    pub truth: BTreeMap<String, RawTruth>,
    pub kinematic_error: Option<RawKinematicError>,
    /// Per-block sizes, by block name.
    #[serde(default)]
    pub blocks: BTreeMap<String, RawBlockSizes>,
}

/// `[simulation.blocks.<name>]`: one block's sizes instead of the global ones.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawBlockSizes {
    pub constraints: Option<usize>,
    pub points_per_constraint: Option<usize>,
    pub validation: Option<RawSimValidation>,
}

/// `[simulation.kinematic_error]`: standard deviations in the file's units.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawKinematicError {
    pub angle: Option<f64>,
    pub length: Option<f64>,
    pub robots: Option<Vec<String>>,
    pub alpha: Option<f64>,
    pub a: Option<f64>,
    pub d: Option<f64>,
    pub theta: Option<f64>,
    pub beta: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawSimValidation {
    pub constraints: usize,
    pub points_per_constraint: usize,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawTruth {
    pub angle_unit: Option<AngleUnit>,
    pub rotation: Option<[f64; 3]>,
    pub child_from_parent_rotation: Option<[f64; 3]>,
    pub z_axis: Option<[f64; 3]>,
    pub translation: Option<[f64; 3]>,
    /// σ per axis of a random right perturbation, drawn per seed (angle unit of the table).
    pub random_rotation: Option<f64>,
    /// σ per axis of a random translation in the parent frame, drawn per seed (length unit).
    pub random_translation: Option<f64>,
}
