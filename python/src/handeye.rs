//! `armcal.handeye`: hand-eye calibration from pose pairs given as numpy arrays, by
//! `armcal_handeye::judgement::calibrate` (what `armcal handeye` calls), misfit judged.

use armcal::geometry::{Iso3, Matrix4, pose};
use armcal::handeye::judgement::{self, HandEye};
use armcal::handeye::ml;
use armcal::problem::{LengthUnit, Units};
use numpy::ndarray::Ix3;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use serde_json::Value;

use crate::convert::{float_array, json_to_py, transforms};
use crate::error::{Error, argument};
use crate::scenario::py_str;

fn length_unit(unit: &str) -> Result<Units, Error> {
    let length = match unit {
        "mm" => LengthUnit::Mm,
        "m" => LengthUnit::M,
        other => {
            return Err(argument(format!(
                "unit: expected \"mm\" or \"m\", got {other:?}"
            )));
        }
    };
    Ok(Units {
        length,
        ..Units::default()
    })
}

/// An (n × 4 × 4) array of homogeneous transforms as checked poses in SI units.
fn poses(py: Python<'_>, obj: &Bound<'_, PyAny>, what: &str, units: &Units) -> PyResult<Vec<Iso3>> {
    let a = float_array(py, obj, what)?;
    let a = a
        .into_dimensionality::<Ix3>()
        .ok()
        .filter(|a| a.shape()[1] == 4 && a.shape()[2] == 4)
        .ok_or_else(|| argument(format!("{what}: expected an array of shape (n, 4, 4)")))?;
    a.outer_iter()
        .enumerate()
        .map(|(i, m)| {
            let mut m = Matrix4::from_fn(|r, c| m[(r, c)]);
            for r in 0..3 {
                m[(r, 3)] = units.length_to_si(m[(r, 3)]);
            }
            pose::from_matrix(&m).map_err(|e| Error::Arrays(format!("{what}[{i}]: {e}")).into())
        })
        .collect()
}

fn method(name: &str) -> Result<judgement::Method, Error> {
    use judgement::Method::*;
    Ok(match name {
        "tsai" => Tsai,
        "park" => Park,
        "daniilidis" => Daniilidis,
        "shah" => Shah,
        "li" => Li,
        "lm" => Lm,
        other => {
            return Err(argument(format!(
                "method: expected tsai, park, daniilidis (axxb), shah, li (axyb) or lm, got {other:?}"
            )));
        }
    })
}

fn loss(kind: &str, scale: f64) -> Result<ml::Loss, Error> {
    if kind != "trivial" && !(scale.is_finite() && scale > 0.0) {
        return Err(argument(format!(
            "loss_scale must be positive and finite, got {scale}"
        )));
    }
    Ok(match kind {
        "trivial" => ml::Loss::Trivial,
        "huber" => ml::Loss::Huber { scale },
        "cauchy" => ml::Loss::Cauchy { scale },
        other => {
            return Err(argument(format!(
                "loss: expected trivial, huber or cauchy, got {other:?}"
            )));
        }
    })
}

/// Hand-eye calibration from pose pairs, as `armcal handeye` (its misfit judged against every
/// other method of the problem on the same data).
///
/// `robot`: (n × 4 × 4) `T_base_gripper`; `camera`: (n × 4 × 4) `T_camera_target`;
/// translations in `unit` (`"mm"` as the CLI's pose-pair files, or `"m"`). `problem`:
/// `"axxb"` (the camera in the gripper) or `"axyb"` (and the target in the base); `method`:
/// `tsai`, `park`, `daniilidis` (axxb), `shah`, `li` (axyb), `lm` (both); default park /
/// shah. With `eye_to_hand`, the camera is fixed in the base and the target on the gripper.
#[pyfunction]
#[pyo3(signature = (robot, camera, problem="axxb", method=None, eye_to_hand=false, loss="trivial", loss_scale=5.0, unit="mm"))]
#[allow(clippy::too_many_arguments)]
pub fn handeye(
    py: Python<'_>,
    robot: &Bound<'_, PyAny>,
    camera: &Bound<'_, PyAny>,
    problem: &str,
    method: Option<&str>,
    eye_to_hand: bool,
    loss: &str,
    loss_scale: f64,
    unit: &str,
) -> PyResult<HandEyeResult> {
    let units = length_unit(unit)?;
    let problem = match problem {
        "axxb" => judgement::Problem::Axxb,
        "axyb" => judgement::Problem::Axyb,
        other => {
            return Err(argument(format!(
                "problem: expected \"axxb\" or \"axyb\", got {other:?}"
            ))
            .into());
        }
    };
    let settings = judgement::Settings {
        problem,
        method: method.map(self::method).transpose()?,
        eye_to_hand,
        ml: ml::Options {
            loss: self::loss(loss, loss_scale)?,
            ..ml::Options::default()
        },
    };
    let a = poses(py, robot, "robot", &units)?;
    let b = poses(py, camera, "camera", &units)?;
    let result = py
        .detach(|| judgement::calibrate(&a, &b, &settings))
        .map_err(Error::from)?;
    let json = report(&result, &units);
    Ok(HandEyeResult { json })
}

/// The outcome of `armcal.handeye`.
#[pyclass(module = "armcal", frozen)]
pub struct HandEyeResult {
    /// The report, in the shape of `armcal handeye --json` (lengths in the chosen unit).
    json: Value,
}

#[pymethods]
impl HandEyeResult {
    /// Estimated frame (`camera`, and `target` for axyb) → 4×4 `parent_from_child`.
    #[getter]
    fn transforms<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        Ok(transforms(py, &self.json["transforms"])?.0)
    }

    /// Estimated frame → parent (`gripper`/`base`, swapped with `eye_to_hand`).
    #[getter]
    fn parents<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        Ok(transforms(py, &self.json["transforms"])?.1)
    }

    /// The method used.
    #[getter]
    fn method(&self) -> String {
        self.json["solver"].as_str().unwrap_or_default().into()
    }

    /// `converged`, `inconsistent` (the misfit test) or, for `lm`, its status otherwise.
    #[getter]
    fn status(&self) -> String {
        self.json["status"].as_str().unwrap_or_default().into()
    }

    /// `True` when the status is `converged`.
    #[getter]
    fn converged(&self) -> bool {
        self.json["converged"].as_bool().unwrap_or(false)
    }

    /// `{"kind", "summary"}`: `trustworthy`, `suboptimal`, `inconsistent_data` or `failed`.
    #[getter]
    fn verdict(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        json_to_py(py, &self.json["verdict"])
    }

    /// The loop misfit: `rot_deg_rms`, `pos_mm_rms`, the lowest any method reaches, the
    /// ratios, `consistent` and every method's misfit.
    #[getter]
    fn misfit(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        json_to_py(py, &self.json["misfit"])
    }

    /// The methods that fit better, when the estimate is inconsistent; else `None`.
    #[getter]
    fn hint(&self) -> Option<String> {
        self.json["hint"].as_str().map(str::to_string)
    }

    /// `lm` only: per frame `{"rot_deg": [3], "pos_mm": [3]}` standard deviations (own frame).
    #[getter]
    fn sigma(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        json_to_py(py, &self.json["lm"]["standard_deviations"])
    }

    /// The whole report as a dict.
    fn report(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        json_to_py(py, &self.json)
    }

    fn __repr__(&self) -> String {
        format!(
            "HandEyeResult(problem={}, method={}, status={})",
            py_str(self.json["problem"].as_str().unwrap_or_default()),
            py_str(&self.method()),
            py_str(&self.status())
        )
    }
}

/// The keys of `armcal handeye --json`, from the library's report (no file lines here).
fn report(r: &HandEye, units: &Units) -> Value {
    armcal::handeye::report::json(r, units, &[])
}
