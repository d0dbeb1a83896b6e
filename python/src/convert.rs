//! Conversions between the library's values (JSON reports, transforms) and Python objects.

use numpy::ndarray::{Array1, Array2, ArrayD};
use numpy::{IntoPyArray, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use serde_json::Value;

use crate::error::{Error, argument};

/// A JSON value as the Python object `json.loads` would give (dicts keep the key order).
pub fn json_to_py(py: Python<'_>, value: &Value) -> PyResult<Py<PyAny>> {
    Ok(match value {
        Value::Null => py.None(),
        Value::Bool(b) => b.into_pyobject(py)?.to_owned().into_any().unbind(),
        Value::Number(n) => match (n.as_i64(), n.as_u64()) {
            (Some(i), _) => i.into_pyobject(py)?.into_any().unbind(),
            (None, Some(u)) => u.into_pyobject(py)?.into_any().unbind(),
            _ => n
                .as_f64()
                .unwrap_or(f64::NAN)
                .into_pyobject(py)?
                .into_any()
                .unbind(),
        },
        Value::String(s) => s.into_pyobject(py)?.into_any().unbind(),
        Value::Array(items) => {
            let list = PyList::empty(py);
            for item in items {
                list.append(json_to_py(py, item)?)?;
            }
            list.into_any().unbind()
        }
        Value::Object(map) => {
            let dict = PyDict::new(py);
            for (k, v) in map {
                dict.set_item(k, json_to_py(py, v)?)?;
            }
            dict.into_any().unbind()
        }
    })
}

/// The 4×4 `matrix` of a transform's JSON (`{ "parent", "matrix" }`, as the reports write it).
pub fn json_matrix(transform: &Value) -> Result<Array2<f64>, Error> {
    let rows = transform["matrix"]
        .as_array()
        .ok_or_else(|| Error::Other("a transform without a matrix".into()))?;
    let mut out = Array2::<f64>::zeros((4, 4));
    for (i, row) in rows.iter().take(4).enumerate() {
        for (j, v) in row.as_array().into_iter().flatten().take(4).enumerate() {
            out[(i, j)] = v.as_f64().unwrap_or(f64::NAN);
        }
    }
    Ok(out)
}

/// Per unknown frame of a report's `transforms`: name → numpy 4×4 and name → parent.
pub fn transforms<'py>(
    py: Python<'py>,
    transforms: &Value,
) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyDict>)> {
    let matrices = PyDict::new(py);
    let parents = PyDict::new(py);
    for (name, t) in transforms.as_object().into_iter().flatten() {
        matrices.set_item(name, json_matrix(t)?.into_pyarray(py))?;
        parents.set_item(name, t["parent"].as_str().unwrap_or_default())?;
    }
    Ok((matrices, parents))
}

/// `obj` as a float64 numpy array (any array-like: lists, int arrays).
pub fn float_array(py: Python<'_>, obj: &Bound<'_, PyAny>, what: &str) -> PyResult<ArrayD<f64>> {
    let np = py.import("numpy")?;
    let array = np
        .call_method1("asarray", (obj, "float64"))
        .map_err(|e| argument(format!("{what}: expected an array of numbers ({e})")))?;
    let array = array
        .cast_into::<numpy::PyArrayDyn<f64>>()
        .map_err(|e| argument(format!("{what}: expected an array of numbers ({e})")))?;
    Ok(array.readonly().as_array().to_owned())
}

/// `obj` as integers (a numpy array of an integer dtype, or a list of ints).
pub fn int_array(py: Python<'_>, obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<i64>> {
    let np = py.import("numpy")?;
    let array = np.call_method1("asarray", (obj,))?;
    let kind: String = array.getattr("dtype")?.getattr("kind")?.extract()?;
    if !(kind == "i" || kind == "u") {
        return Err(argument(format!(
            "{what}: expected integers (the ids of the virtual constraints), got an array of dtype kind `{kind}`"
        ))
        .into());
    }
    let array = array.call_method1("astype", ("int64",))?;
    let array = array
        .cast_into::<numpy::PyArrayDyn<i64>>()
        .map_err(|e| argument(format!("{what}: {e}")))?;
    if array.ndim() != 1 {
        return Err(argument(format!(
            "{what}: expected a 1-D array, got shape {:?}",
            array.shape()
        ))
        .into());
    }
    Ok(array.readonly().as_array().iter().copied().collect())
}

/// A vector as a numpy array.
pub fn vector<'py>(py: Python<'py>, v: Vec<f64>) -> Bound<'py, numpy::PyArray1<f64>> {
    Array1::from(v).into_pyarray(py)
}
