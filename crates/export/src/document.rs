//! The YAML and JSON outputs: one document shape, written by serde.

use armcal_geometry::{GeometryError, Iso3, pose};
use serde::{Deserialize, Serialize};

use crate::{CalibrationResult, ExportError, Format, Sigma};

/// What `--format yaml` and `--format json` write (and read back): the transforms in metres
/// and radians, easy_handeye style, each under the name `<parent>_from_<child>`.
///
/// ```
/// let value = serde_json::json!({
///     "solver": "park",
///     "units": { "length": "mm" },
///     "transforms": { "camera": { "parent": "gripper", "matrix":
///         [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 50], [0, 0, 0, 1]] } },
/// });
/// let result = armcal_export::from_json("handeye.json", &value)?;
/// let yaml = armcal_export::Document::new(&result, false).to_yaml()?;
/// let back: armcal_export::Document = serde_yaml_ng::from_str(&yaml).unwrap();
/// assert_eq!(back.transforms[0].parent_frame, "gripper");
/// assert_eq!(back.transforms[0].translation.z, 0.05);
/// assert_eq!(back.transforms[0].unit, "m");
/// # Ok::<(), armcal_export::ExportError>(())
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Document {
    /// The result file it was exported from.
    pub source: String,
    /// The solver that produced it, when known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub solver: Option<String>,
    /// Its status (`converged`, `inconsistent`, …), when known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub status: Option<String>,
    /// The length unit of the source file (the transforms here are in metres).
    pub source_unit: String,
    /// One entry per calibrated transform, in the result's order.
    pub transforms: Vec<Entry>,
    /// The calibrated joints of URDF robots ([`crate::Joint`]), in chain order.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub joints: Vec<JointEntry>,
    /// What the result holds that is not exported ([`CalibrationResult::notes`]).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub notes: Vec<String>,
}

/// One transform `parent_from_child`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Entry {
    /// `<parent_frame>_from_<child_frame>`.
    pub name: String,
    /// The frame the transform maps into.
    pub parent_frame: String,
    /// The calibrated frame.
    pub child_frame: String,
    /// The translation's unit: always `m`.
    pub unit: String,
    /// The child's origin in the parent frame (m).
    pub translation: Translation,
    /// The rotation, a unit Hamilton quaternion with `w ≥ 0`.
    pub rotation: Quaternion,
    /// `T_parent_child`, 4×4 row-major, translation in metres (JSON only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub matrix: Option<[[f64; 4]; 4]>,
    /// Standard deviations (rad, m) in the child frame's axes, when the solver computed them.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sigma: Option<Sigma>,
}

/// A calibrated URDF joint: its corrected origin (m, rad) and what else its `<joint>` holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JointEntry {
    /// The robot (the scenario's name).
    pub robot: String,
    /// The joint's name in its URDF.
    pub name: String,
    /// `revolute`, `continuous`, `prismatic` or `fixed`.
    #[serde(rename = "type")]
    pub kind: String,
    /// The URDF's parent link.
    pub parent_link: String,
    /// The URDF's child link.
    pub child_link: String,
    /// The corrected origin's position (m).
    pub xyz: Translation,
    /// The corrected origin's rotation, URDF rpy (rad).
    pub rpy: [f64; 3],
    /// The joint's axis (moving joints).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub axis: Option<[f64; 3]>,
}

/// A translation (m).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Translation {
    /// x (m).
    pub x: f64,
    /// y (m).
    pub y: f64,
    /// z (m).
    pub z: f64,
}

/// A unit quaternion in ROS's field order `x, y, z, w`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

impl Document {
    /// The document of `result`; with `matrix`, each entry carries its 4×4 matrix too.
    pub fn new(result: &CalibrationResult, matrix: bool) -> Document {
        let transforms = result
            .transforms
            .iter()
            .map(|t| {
                let v = t.pose.translation.vector;
                // q and −q are one rotation: w ≥ 0 makes the output deterministic.
                let q = t.pose.rotation.quaternion();
                let q = if q.w < 0.0 { -*q } else { *q };
                Entry {
                    name: t.name(),
                    parent_frame: t.parent.clone(),
                    child_frame: t.child.clone(),
                    unit: "m".into(),
                    translation: Translation {
                        x: v.x,
                        y: v.y,
                        z: v.z,
                    },
                    rotation: Quaternion {
                        x: q.i,
                        y: q.j,
                        z: q.k,
                        w: q.w,
                    },
                    matrix: matrix.then(|| pose::to_rows(&t.pose)),
                    sigma: t.sigma,
                }
            })
            .collect();
        let joints = result
            .joints
            .iter()
            .map(|j| {
                let v = j.origin.translation.vector;
                JointEntry {
                    robot: j.robot.clone(),
                    name: j.name.clone(),
                    kind: j.kind.clone(),
                    parent_link: j.parent_link.clone(),
                    child_link: j.child_link.clone(),
                    xyz: Translation {
                        x: v.x,
                        y: v.y,
                        z: v.z,
                    },
                    rpy: crate::rpy(&j.origin.rotation),
                    axis: j.axis,
                }
            })
            .collect();
        Document {
            source: result.file.clone(),
            solver: result.solver.clone(),
            status: result.status.clone(),
            source_unit: result.source_unit.clone(),
            transforms,
            joints,
            notes: result.notes.clone(),
        }
    }

    /// YAML, with a header comment on the units and axes.
    ///
    /// # Errors
    /// [`ExportError::Write`] if serialization fails.
    pub fn to_yaml(&self) -> Result<String, ExportError> {
        let body = serde_yaml_ng::to_string(self).map_err(|e| ExportError::Write {
            format: Format::Yaml,
            reason: e.to_string(),
        })?;
        Ok(format!(
            "# armcal export: transforms parent_from_child (maps child coordinates to parent coordinates).\n\
             # translation in metres, rotation a unit quaternion (x, y, z, w); sigma in the child frame's\n\
             # axes: rotation_rad about x, y, z, translation_m along them (null: not estimated).\n{body}"
        ))
    }

    /// Pretty JSON, ending in a newline.
    ///
    /// # Errors
    /// [`ExportError::Write`] if serialization fails.
    pub fn to_json(&self) -> Result<String, ExportError> {
        serde_json::to_string_pretty(self)
            .map(|s| s + "\n")
            .map_err(|e| ExportError::Write {
                format: Format::Json,
                reason: e.to_string(),
            })
    }
}

impl Entry {
    /// `T_parent_child` (m) from the translation and quaternion (normalised when within 1e-3).
    ///
    /// # Errors
    /// A quaternion far from unit norm, or non-finite numbers.
    pub fn pose(&self) -> Result<Iso3, GeometryError> {
        let (t, q) = (&self.translation, &self.rotation);
        pose::from_xyz_quat_wxyz([t.x, t.y, t.z], [q.w, q.x, q.y, q.z])
    }
}
