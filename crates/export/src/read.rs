//! Reading the result JSON of `armcal run`, `calibrate` and `handeye` (`docs/cli.md`).

use std::path::Path;

use armcal_geometry::{Iso3, Matrix4, Translation3, pose};
use serde_json::{Map, Value};

use crate::{CalibrationResult, ExportError, Joint, Sigma, Transform};

/// Reads a result file ([`from_json`]).
///
/// # Errors
/// As [`parse`], and [`ExportError::Read`] when the file cannot be read.
pub fn read(path: &Path) -> Result<CalibrationResult, ExportError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|error| ExportError::Read {
        file: file.clone(),
        error,
    })?;
    parse(&file, &text)
}

/// Parses a result's text; `file` names it in messages and headers.
///
/// # Errors
/// [`ExportError::NotJson`] for text that is not JSON, else as [`from_json`].
pub fn parse(file: &str, text: &str) -> Result<CalibrationResult, ExportError> {
    let value: Value = serde_json::from_str(text).map_err(|error| ExportError::NotJson {
        file: file.to_string(),
        error,
    })?;
    from_json(file, &value)
}

/// The transforms of a result's JSON: `units.length` (`mm` or `m`), `transforms` (per child
/// frame `{ "parent", "matrix" }`, 4×4 row-major in that unit), and the standard deviations of
/// `standard_deviations` (`armcal calibrate`) or `lm.standard_deviations` (`armcal handeye`),
/// per frame `{ "rot_deg": [3], "pos_mm": [3] }` with `null` for a coordinate not estimated.
///
/// ```
/// let value = serde_json::json!({
///     "units": { "length": "m" },
///     "transforms": { "active.base": { "parent": "passive.base", "matrix":
///         [[1, 0, 0, 1.2], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]] } },
///     "standard_deviations": { "active.base": {
///         "rot_deg": [0.01, 0.01, null], "pos_mm": [0.1, 0.1, 0.2] } },
/// });
/// let result = armcal_export::from_json("run.json", &value)?;
/// let sigma = result.transforms[0].sigma.unwrap();
/// assert_eq!(sigma.rotation_rad[2], None);
/// assert!((sigma.translation_m[2].unwrap() - 2e-4).abs() < 1e-18);
/// # Ok::<(), armcal_export::ExportError>(())
/// ```
///
/// # Errors
/// [`ExportError::Missing`] without `units.length` or `transforms`, [`ExportError::Invalid`]
/// for a value of the wrong kind (naming its key), [`ExportError::UnknownUnit`] and
/// [`ExportError::NotRigid`] for a matrix whose rotation block is not a rotation or whose last
/// row is not `[0, 0, 0, 1]`.
pub fn from_json(file: &str, value: &Value) -> Result<CalibrationResult, ExportError> {
    let reader = Reader { file };
    let top = value
        .as_object()
        .ok_or_else(|| reader.invalid("(top level)", "a JSON object"))?;
    let unit = match top.get("units").and_then(|u| u.get("length")) {
        None => {
            return Err(reader.missing(
                "units.length",
                "the length unit of the matrices' translations (`mm` or `m`)",
            ));
        }
        Some(u) => u
            .as_str()
            .ok_or_else(|| reader.invalid("units.length", "a string (`mm` or `m`)"))?,
    };
    // Division (correctly rounded) keeps 100 mm at exactly the double nearest 0.1 m.
    let units_per_metre = match unit {
        "mm" => 1e3,
        "m" => 1.0,
        other => {
            return Err(ExportError::UnknownUnit {
                file: file.to_string(),
                key: "units.length".into(),
                unit: other.to_string(),
            });
        }
    };
    let transforms = top.get("transforms").ok_or_else(|| {
        reader.missing(
            "transforms",
            "per calibrated frame `{ \"parent\", \"matrix\" }`",
        )
    })?;
    let transforms = transforms.as_object().ok_or_else(|| {
        reader.invalid(
            "transforms",
            "an object: per calibrated frame `{ \"parent\", \"matrix\" }`",
        )
    })?;
    if transforms.is_empty() {
        return Err(reader.invalid("transforms", "at least one calibrated frame"));
    }
    // `armcal calibrate` writes them at the top, `armcal handeye --method lm` under `lm`.
    let (sigma_key, sigmas) = match (
        top.get("standard_deviations"),
        top.get("lm").and_then(|lm| lm.get("standard_deviations")),
    ) {
        (Some(s), _) => ("standard_deviations", Some(s)),
        (None, Some(s)) => ("lm.standard_deviations", Some(s)),
        (None, None) => ("standard_deviations", None),
    };
    let sigmas = match sigmas {
        None | Some(Value::Null) => None,
        Some(Value::Object(map)) => Some(map),
        Some(_) => {
            return Err(reader.invalid(
                sigma_key,
                "an object: per frame `{ \"rot_deg\", \"pos_mm\" }`",
            ));
        }
    };
    let mut out = Vec::with_capacity(transforms.len());
    for (child, entry) in transforms {
        let key = format!("transforms.{child}");
        let parent = entry
            .get("parent")
            .ok_or_else(|| reader.missing(&format!("{key}.parent"), "the parent frame's name"))?
            .as_str()
            .ok_or_else(|| reader.invalid(&format!("{key}.parent"), "a frame name (string)"))?;
        let matrix_key = format!("{key}.matrix");
        let matrix = entry
            .get("matrix")
            .ok_or_else(|| reader.missing(&matrix_key, "a 4×4 row-major matrix T_parent_child"))?;
        let pose = reader.pose(&matrix_key, matrix, units_per_metre)?;
        let sigma = sigmas
            .and_then(|s| s.get(child))
            .map(|s| reader.sigma(&format!("{sigma_key}.{child}"), s))
            .transpose()?;
        out.push(Transform {
            parent: parent.to_string(),
            child: child.clone(),
            pose,
            sigma,
        });
    }
    Ok(CalibrationResult {
        file: file.to_string(),
        solver: top.get("solver").and_then(Value::as_str).map(String::from),
        status: top.get("status").and_then(Value::as_str).map(String::from),
        source_unit: unit.to_string(),
        transforms: out,
        joints: reader.joints(top)?,
        notes: notes(top),
    })
}

/// What the export leaves out: the other solvers of a comparison, calibrated kinematics.
fn notes(top: &Map<String, Value>) -> Vec<String> {
    let mut notes = Vec::new();
    if let Some(Value::Array(results)) = top.get("comparison") {
        if results.len() > 1 {
            let names: Vec<&str> = results
                .iter()
                .filter_map(|r| r.get("solver").and_then(Value::as_str))
                .collect();
            notes.push(format!(
                "the result compares {} solvers ({}); exported are the first one's transforms, the top-level `transforms`",
                results.len(),
                names.join(", ")
            ));
        }
    }
    if let Some(Value::Object(robots)) = top.get("kinematics") {
        // URDF joints are exported; tables of other models are not.
        let names: Vec<&str> = robots
            .iter()
            .filter(|(_, k)| {
                let rows = k.get("links").and_then(Value::as_array);
                rows.is_none_or(|rows| {
                    rows.is_empty() || rows.iter().any(|r| r.get("urdf_joint").is_none())
                })
            })
            .map(|(name, _)| name.as_str())
            .collect();
        if !names.is_empty() {
            notes.push(format!(
                "calibrated kinematics of {} not exported: the result holds DH/Hayati tables (`kinematics.<robot>.links`, file units), not joint origins",
                names.join(", ")
            ));
        }
    }
    notes
}

/// Names the file in every error.
struct Reader<'a> {
    file: &'a str,
}

impl Reader<'_> {
    fn missing(&self, key: &str, expected: &str) -> ExportError {
        ExportError::Missing {
            file: self.file.to_string(),
            key: key.to_string(),
            expected: expected.to_string(),
        }
    }

    fn invalid(&self, key: &str, expected: &str) -> ExportError {
        ExportError::Invalid {
            file: self.file.to_string(),
            key: key.to_string(),
            expected: expected.to_string(),
        }
    }

    /// The URDF joints of `kinematics.<robot>.links[i].urdf_joint` (SI).
    fn joints(&self, top: &Map<String, Value>) -> Result<Vec<Joint>, ExportError> {
        let Some(Value::Object(robots)) = top.get("kinematics") else {
            return Ok(vec![]);
        };
        let mut out = Vec::new();
        for (robot, k) in robots {
            let Some(rows) = k.get("links").and_then(Value::as_array) else {
                continue;
            };
            for (i, row) in rows.iter().enumerate() {
                let Some(j) = row.get("urdf_joint") else {
                    continue;
                };
                let key = format!("kinematics.{robot}.links[{i}].urdf_joint");
                let text = |field: &str| -> Result<String, ExportError> {
                    j.get(field)
                        .and_then(Value::as_str)
                        .map(String::from)
                        .ok_or_else(|| self.invalid(&format!("{key}.{field}"), "a string"))
                };
                let numbers = |field: &str, n: usize| -> Result<Option<Vec<f64>>, ExportError> {
                    match j.get(field) {
                        None | Some(Value::Null) => Ok(None),
                        Some(v) => v
                            .as_array()
                            .filter(|a| a.len() == n)
                            .and_then(|a| a.iter().map(Value::as_f64).collect::<Option<Vec<f64>>>())
                            .filter(|a| a.iter().all(|x| x.is_finite()))
                            .map(Some)
                            .ok_or_else(|| {
                                self.invalid(
                                    &format!("{key}.{field}"),
                                    &format!("{n} finite numbers"),
                                )
                            }),
                    }
                };
                let xyz = numbers("xyz_m", 3)?
                    .ok_or_else(|| self.missing(&format!("{key}.xyz_m"), "the origin's xyz (m)"))?;
                let rpy = numbers("rpy_rad", 3)?.ok_or_else(|| {
                    self.missing(&format!("{key}.rpy_rad"), "the origin's rpy (rad)")
                })?;
                let rotation =
                    armcal_geometry::UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]);
                out.push(Joint {
                    robot: robot.clone(),
                    name: row
                        .get("name")
                        .and_then(Value::as_str)
                        .map(String::from)
                        .ok_or_else(|| {
                            self.invalid(
                                &format!("kinematics.{robot}.links[{i}].name"),
                                "the joint's name",
                            )
                        })?,
                    kind: text("type")?,
                    parent_link: text("parent_link")?,
                    child_link: text("child_link")?,
                    origin: Iso3::from_parts(Translation3::new(xyz[0], xyz[1], xyz[2]), rotation),
                    axis: numbers("axis", 3)?.map(|a| [a[0], a[1], a[2]]),
                    limits: numbers("limits", 2)?.map(|a| [a[0], a[1]]),
                });
            }
        }
        Ok(out)
    }

    /// A 4×4 row-major matrix in the file's unit, checked rigid, translation to metres.
    fn pose(&self, key: &str, value: &Value, units_per_metre: f64) -> Result<Iso3, ExportError> {
        let shape = || self.invalid(key, "a 4×4 array of numbers (row-major rows)");
        let rows = value
            .as_array()
            .filter(|r| r.len() == 4)
            .ok_or_else(shape)?;
        let mut m = Matrix4::zeros();
        for (i, row) in rows.iter().enumerate() {
            let row = row.as_array().filter(|r| r.len() == 4).ok_or_else(shape)?;
            for (j, x) in row.iter().enumerate() {
                m[(i, j)] = x.as_f64().ok_or_else(shape)?;
            }
        }
        let t = pose::from_matrix(&m).map_err(|error| ExportError::NotRigid {
            file: self.file.to_string(),
            key: key.to_string(),
            error,
        })?;
        Ok(Iso3::from_parts(
            Translation3::from(t.translation.vector / units_per_metre),
            t.rotation,
        ))
    }

    /// `{ "rot_deg": [3], "pos_mm": [3] }`, entries numbers or `null`, to rad and m.
    fn sigma(&self, key: &str, value: &Value) -> Result<Sigma, ExportError> {
        let triple = |name: &str, to_si: fn(f64) -> f64| -> Result<[Option<f64>; 3], ExportError> {
            let key = format!("{key}.{name}");
            let expected = "3 standard deviations (numbers ≥ 0, or null for one not estimated)";
            let items = value
                .get(name)
                .ok_or_else(|| self.missing(&key, expected))?
                .as_array()
                .filter(|a| a.len() == 3)
                .ok_or_else(|| self.invalid(&key, expected))?;
            let mut out = [None; 3];
            for (o, item) in out.iter_mut().zip(items) {
                *o = match item {
                    Value::Null => None,
                    v => Some(
                        v.as_f64()
                            .filter(|s| s.is_finite() && *s >= 0.0)
                            .map(to_si)
                            .ok_or_else(|| self.invalid(&key, expected))?,
                    ),
                };
            }
            Ok(out)
        };
        Ok(Sigma {
            rotation_rad: triple("rot_deg", f64::to_radians)?,
            translation_m: triple("pos_mm", |mm| mm / 1e3)?,
        })
    }
}
