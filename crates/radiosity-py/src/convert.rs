//! Conversions between library values and Python ones: vectors to numpy arrays, settings to
//! and from dicts.

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString};
use radiosity::Rgb;
use serde_json::Value;

use crate::errors::scene_error;

/// `n` 3-vectors as an `(n, 3)` float32 array.
pub fn vec3s<'py>(py: Python<'py>, values: impl ExactSizeIterator<Item = [f32; 3]>) -> Bound<'py, PyArray2<f32>> {
    let n = values.len();
    let mut flat = Vec::with_capacity(3 * n);
    for v in values {
        flat.extend_from_slice(&v);
    }
    Array2::from_shape_vec((n, 3), flat)
        .expect("3 values per row")
        .into_pyarray(py)
}

/// Colours as an `(n, 3)` float32 array.
pub fn rgbs<'py>(py: Python<'py>, values: &[Rgb]) -> Bound<'py, PyArray2<f32>> {
    vec3s(py, values.iter().map(|c| c.to_array()))
}

pub fn scalars<'py>(py: Python<'py>, values: Vec<f32>) -> Bound<'py, PyArray1<f32>> {
    values.into_pyarray(py)
}

/// A JSON value as the Python value `json.loads` would give.
pub fn json_to_py(py: Python<'_>, value: &Value) -> PyResult<Py<PyAny>> {
    Ok(match value {
        Value::Null => py.None(),
        Value::Bool(b) => PyBool::new(py, *b).to_owned().into_any().unbind(),
        Value::Number(n) => match (n.as_i64(), n.as_u64(), n.as_f64()) {
            (Some(i), _, _) => i.into_pyobject(py)?.into_any().unbind(),
            (_, Some(u), _) => u.into_pyobject(py)?.into_any().unbind(),
            (_, _, Some(f)) => PyFloat::new(py, shortest_f32(f)).into_any().unbind(),
            _ => py.None(),
        },
        Value::String(s) => PyString::new(py, s).into_any().unbind(),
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

/// The library keeps settings in f32, which serde widens to f64 (0.05 → 0.05000000074505806):
/// a value that is exactly an f32 is given as the shortest decimal of that f32 instead.
fn shortest_f32(f: f64) -> f64 {
    let narrow = f as f32;
    if narrow as f64 == f {
        narrow.to_string().parse().unwrap_or(f)
    } else {
        f
    }
}

/// A setting's value from Python: a bool, an int, a finite float or a string.
pub fn py_to_json(key: &str, value: &Bound<'_, PyAny>) -> PyResult<Value> {
    if value.is_instance_of::<PyBool>() {
        return Ok(Value::Bool(value.extract()?));
    }
    if value.is_instance_of::<PyInt>() {
        if let Ok(i) = value.extract::<i64>() {
            return Ok(Value::from(i));
        }
        return Ok(Value::from(value.extract::<u64>().map_err(|_| {
            scene_error(format!("setting `{key}`: {value} does not fit in 64 bits"))
        })?));
    }
    if let Ok(f) = value.extract::<f64>() {
        return serde_json::Number::from_f64(f)
            .map(Value::Number)
            .ok_or_else(|| scene_error(format!("setting `{key}`: {f} is not a finite number")));
    }
    if let Ok(s) = value.extract::<String>() {
        return Ok(Value::String(s));
    }
    Err(scene_error(format!(
        "setting `{key}`: a {} is not a setting value (a number, a bool or a name)",
        value.get_type().name()?
    )))
}

/// The settings as the dict of a scene file's `[settings]`.
pub fn settings_to_py(py: Python<'_>, settings: &radiosity::scene::description::Settings) -> PyResult<Py<PyAny>> {
    let value = serde_json::to_value(settings).map_err(|e| scene_error(e.to_string()))?;
    json_to_py(py, &value)
}
