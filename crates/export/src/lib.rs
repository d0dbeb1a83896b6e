//! Calibration results for other tools: the JSON that `armcal run --json`, `armcal calibrate
//! --json` and `armcal handeye --json` write (`docs/cli.md`), as
//! - [`Format::Urdf`]: a URDF robot document with one fixed joint per calibrated transform;
//! - [`Format::Yaml`]: the layout ROS hand-eye tools publish (easy_handeye style: frames,
//!   translation, quaternion), one entry per transform under `transforms`;
//! - [`Format::Json`]: the same content as the YAML, as JSON, with the 4×4 matrix too.
//!
//! Every output is in metres and radians whatever the result's length unit, names each
//! transform `<parent>_from_<child>` (`docs/conventions.md`) and carries the standard
//! deviations where the result has them (`standard_deviations`, or `lm.standard_deviations`
//! of `armcal handeye`). What a result holds that cannot be exported (kinematic tables, the
//! other solvers of a comparison) is listed in [`CalibrationResult::notes`].
//!
//! ```
//! let json = r#"{
//!     "solver": "lm",
//!     "units": { "length": "mm" },
//!     "transforms": { "camera": { "parent": "gripper", "matrix":
//!         [[0, -1, 0, 10], [1, 0, 0, 20], [0, 0, 1, 30], [0, 0, 0, 1]] } }
//! }"#;
//! let result = armcal_export::parse("result.json", json)?;
//! let t = &result.transforms[0];
//! assert_eq!(t.name(), "gripper_from_camera");
//! assert!((t.pose.translation.vector.x - 0.010).abs() < 1e-15); // metres
//! let yaml = armcal_export::render(&result, armcal_export::Format::Yaml)?;
//! assert!(yaml.contains("name: gripper_from_camera"));
//! # Ok::<(), armcal_export::ExportError>(())
//! ```

#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]

mod document;
mod read;
mod rpy;
mod urdf;

use std::fmt;
use std::str::FromStr;

use armcal_geometry::{GeometryError, Iso3};

pub use document::{Document, Entry, JointEntry, Quaternion, Translation};
pub use read::{from_json, parse, read};
pub use rpy::rpy;
pub use urdf::to_urdf;

/// A calibration result, read from its JSON, in SI units.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationResult {
    /// Where it was read from (the file name), for messages and the outputs' headers.
    pub file: String,
    /// The solver that produced it (`solver`), when the JSON says.
    pub solver: Option<String>,
    /// Its status (`status`: `converged`, `inconsistent`, …), when the JSON says.
    pub status: Option<String>,
    /// The length unit the JSON was written in (`units.length`: `mm` or `m`).
    pub source_unit: String,
    /// The calibrated transforms, in the JSON's order.
    pub transforms: Vec<Transform>,
    /// The corrected joints of URDF robots whose kinematics were calibrated (the rows of
    /// `kinematics.<robot>.links` with a `urdf_joint`), in chain order.
    pub joints: Vec<Joint>,
    /// What the result holds that the export leaves out, and why.
    pub notes: Vec<String>,
}

/// A calibrated URDF joint: what its `<joint>` element holds, the origin corrected.
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    /// The robot (the scenario's name).
    pub robot: String,
    /// The joint's name in its URDF.
    pub name: String,
    /// `revolute`, `continuous`, `prismatic` or `fixed`.
    pub kind: String,
    /// The URDF's parent link.
    pub parent_link: String,
    /// The URDF's child link.
    pub child_link: String,
    /// The corrected `<origin>` (`parent_link_from_child_link` at joint value 0), metres.
    pub origin: Iso3,
    /// The joint's axis in the child link's frame (moving joints).
    pub axis: Option<[f64; 3]>,
    /// Joint limits (rad or m), when the URDF had them.
    pub limits: Option<[f64; 2]>,
}

/// One calibrated transform `parent_from_child`.
#[derive(Debug, Clone, PartialEq)]
pub struct Transform {
    /// The parent frame.
    pub parent: String,
    /// The child frame (the unknown's name).
    pub child: String,
    /// `T_parent_child`, translation in metres.
    pub pose: Iso3,
    /// Its standard deviations, when the solver computed a covariance.
    pub sigma: Option<Sigma>,
}

impl Transform {
    /// `<parent>_from_<child>`, the name every output gives it.
    pub fn name(&self) -> String {
        format!("{}_from_{}", self.parent, self.child)
    }
}

/// One standard deviation per axis of the right perturbation `T·Exp([θ; ρ])`, i.e. in the child
/// frame's own axes; `None` for a coordinate the solver did not estimate (held, unobservable).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Sigma {
    /// About x, y, z (rad).
    pub rotation_rad: [Option<f64>; 3],
    /// Along x, y, z (m).
    pub translation_m: [Option<f64>; 3],
}

/// An output format of [`render`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// A URDF robot document ([`to_urdf`]).
    Urdf,
    /// ROS hand-eye YAML ([`Document`]).
    Yaml,
    /// Normalized JSON ([`Document`] with the matrices).
    Json,
}

impl Format {
    /// Every format, in the order `--help` lists them.
    pub const ALL: [Format; 3] = [Format::Urdf, Format::Yaml, Format::Json];

    /// `urdf`, `yaml` or `json`.
    pub fn name(self) -> &'static str {
        match self {
            Format::Urdf => "urdf",
            Format::Yaml => "yaml",
            Format::Json => "json",
        }
    }
}

impl fmt::Display for Format {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Format {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Format::ALL
            .into_iter()
            .find(|f| f.name() == s)
            .ok_or_else(|| format!("unknown format `{s}` (expected urdf, yaml or json)"))
    }
}

/// The result in `format`, as the text to write.
///
/// # Errors
/// [`ExportError::Write`] if the serializer fails (it does not for finite numbers).
pub fn render(result: &CalibrationResult, format: Format) -> Result<String, ExportError> {
    match format {
        Format::Urdf => Ok(to_urdf(result)),
        Format::Yaml => Document::new(result, false).to_yaml(),
        Format::Json => Document::new(result, true).to_json(),
    }
}

/// Why a result could not be read or written. Messages name the file and the JSON key.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ExportError {
    /// The file could not be read.
    #[error("{file}: {error}")]
    Read {
        /// The file.
        file: String,
        /// What the system said.
        error: std::io::Error,
    },
    /// The file is not JSON.
    #[error("{file}: not JSON: {error}")]
    NotJson {
        /// The file.
        file: String,
        /// Where and why parsing stopped.
        error: serde_json::Error,
    },
    /// A key the export needs is absent.
    #[error("{file}: key `{key}` is missing: expected {expected}")]
    Missing {
        /// The file.
        file: String,
        /// The key, dotted from the top (`units.length`).
        key: String,
        /// What it should hold.
        expected: String,
    },
    /// A key holds the wrong kind of value.
    #[error("{file}: key `{key}`: expected {expected}")]
    Invalid {
        /// The file.
        file: String,
        /// The key, dotted from the top (`transforms.camera.matrix`).
        key: String,
        /// What it should hold.
        expected: String,
    },
    /// A matrix that is not a rigid transform (rotation block not orthonormal, last row).
    #[error("{file}: key `{key}`: not a rigid transform: {error}")]
    NotRigid {
        /// The file.
        file: String,
        /// The matrix's key.
        key: String,
        /// What is wrong with it.
        error: GeometryError,
    },
    /// A length unit the export does not know.
    #[error("{file}: key `{key}`: unknown length unit `{unit}` (expected `mm` or `m`)")]
    UnknownUnit {
        /// The file.
        file: String,
        /// The key (`units.length`).
        key: String,
        /// The unit found.
        unit: String,
    },
    /// The serializer failed.
    #[error("writing {format}: {reason}")]
    Write {
        /// The format being written.
        format: Format,
        /// The serializer's message.
        reason: String,
    },
}
