//! Python values as TOML and back: dicts of parameters and configurations.

use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use serde::de::DeserializeOwned;

use crate::convert::type_name;
use crate::errors::{input, Error, Result};

pub(crate) fn from_toml<T: DeserializeOwned>(name: &str, value: toml::Value) -> Result<T> {
    T::deserialize(value).map_err(|e| {
        let message = e.to_string();
        input(format!(
            "{name}: {}",
            message
                .lines()
                .next()
                .unwrap_or("invalid parameters")
                .trim()
        ))
    })
}

/// A Python value as TOML (which, unlike JSON, can hold NaN, so that the
/// parameter check reports it by name). None drops the key.
pub(crate) fn to_toml(path: &str, obj: &Bound<'_, PyAny>) -> Result<Option<toml::Value>> {
    if obj.is_none() {
        return Ok(None);
    }
    if let Ok(dict) = obj.downcast::<PyDict>() {
        let mut table = toml::Table::new();
        for (key, value) in dict.iter() {
            let key: String = key.extract().map_err(|_| {
                input(format!(
                    "{path}: keys must be strings, got {}",
                    type_name(&key)
                ))
            })?;
            if let Some(value) = to_toml(&format!("{path}.{key}"), &value)? {
                table.insert(key, value);
            }
        }
        return Ok(Some(toml::Value::Table(table)));
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        let mut array = Vec::new();
        for (i, item) in obj.try_iter()?.enumerate() {
            let item = item?;
            let value = to_toml(&format!("{path}[{i}]"), &item)?
                .ok_or_else(|| input(format!("{path}[{i}]: None is not allowed in a list")))?;
            array.push(value);
        }
        return Ok(Some(toml::Value::Array(array)));
    }
    if obj.is_instance_of::<PyBool>() {
        return Ok(Some(toml::Value::Boolean(obj.extract()?)));
    }
    if obj.is_instance_of::<PyInt>() {
        let value: i64 = obj
            .extract()
            .map_err(|_| input(format!("{path}: integer {obj} is out of range")))?;
        return Ok(Some(toml::Value::Integer(value)));
    }
    if obj.is_instance_of::<PyFloat>() {
        return Ok(Some(toml::Value::Float(obj.extract()?)));
    }
    if let Ok(text) = obj.downcast::<PyString>() {
        return Ok(Some(toml::Value::String(text.to_cow()?.into_owned())));
    }
    // numpy arrays and scalars: through their Python equivalents.
    if obj.hasattr("tolist")? {
        let plain = obj.call_method0("tolist")?;
        if !plain.is(obj) {
            return to_toml(path, &plain);
        }
    }
    if obj.hasattr("__index__")? {
        if let Ok(value) = obj.extract::<i64>() {
            return Ok(Some(toml::Value::Integer(value)));
        }
    }
    if let Ok(value) = obj.extract::<f64>() {
        return Ok(Some(toml::Value::Float(value)));
    }
    Err(input(format!(
        "{path}: unsupported value of type {}",
        type_name(obj)
    )))
}

/// A serializable value as a plain Python object (dicts, lists, floats, ...).
pub fn to_python<'py, T: serde::Serialize>(
    py: Python<'py>,
    value: &T,
) -> Result<Bound<'py, PyAny>> {
    let text = serde_json::to_string(value)
        .map_err(|e| Error::Internal(format!("cannot serialize to JSON: {e}")))?;
    Ok(py.import("json")?.call_method1("loads", (text,))?)
}
