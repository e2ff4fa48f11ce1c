//! Python objects as the engine's setting [`Value`]s: JSON's types, read generically, so no
//! setting is spelled out here.

use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use voxray_core::settings::{FromValue, Value};

use crate::errors::to_py;

/// `obj` (None, a bool, an int, a float, a str, a list or tuple, a dict with str keys, or a
/// numpy scalar or array) as a [`Value`]; `what` names it in errors.
pub fn to_value(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Value> {
    if obj.is_none() {
        return Ok(Value::None);
    }
    if obj.is_instance_of::<PyBool>() {
        return Ok(Value::Bool(obj.extract()?));
    }
    if obj.is_instance_of::<PyInt>() {
        return Ok(Value::Int(obj.extract()?));
    }
    if obj.is_instance_of::<PyFloat>() {
        return Ok(Value::Float(obj.extract()?));
    }
    if obj.is_instance_of::<PyString>() {
        return Ok(Value::Str(obj.extract()?));
    }
    if let Ok(d) = obj.cast::<PyDict>() {
        let mut m = Vec::with_capacity(d.len());
        for (k, v) in d.iter() {
            let k: String =
                k.extract().map_err(|_| PyTypeError::new_err(format!("{what}: keys must be strings")))?;
            let v = to_value(&v, &k)?;
            m.push((k, v));
        }
        return Ok(Value::Map(m));
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        let items = obj.try_iter()?.map(|x| to_value(&x?, what)).collect::<PyResult<Vec<_>>>()?;
        return Ok(Value::List(items));
    }
    // numpy scalars and arrays: their Python form (`tolist` gives plain numbers and lists)
    if obj.hasattr("tolist")? {
        return to_value(&obj.call_method0("tolist")?, what);
    }
    Err(PyTypeError::new_err(format!("{what}: cannot pass a {} to the engine", obj.get_type().name()?)))
}

/// `obj` read as a `T` the way the engine reads a setting `key`.
pub fn extract<T: FromValue>(obj: &Bound<'_, PyAny>, key: &str) -> PyResult<T> {
    let v = to_value(obj, key)?;
    T::from_value(key, &v).map_err(|m| to_py(voxray_core::Error::InvalidArgument(m)))
}
