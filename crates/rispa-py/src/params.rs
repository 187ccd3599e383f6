//! Ring parameters from Python: None, a dict, a TOML file or a `Ring`.

use std::path::PathBuf;

use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use rispa_core::params::{ParamOverrides, RingParams};
use serde::de::DeserializeOwned;

use crate::convert::type_name;
use crate::errors::{input, Error, Result};
use crate::ring::Ring;

/// The SPA count when neither the caller, the parameters nor the scenario say.
pub const DEFAULT_SPAS: usize = 5;

/// A file to attach to an MCAP output: name, media type, bytes.
pub type Attachment = (String, String, Vec<u8>);

/// Parameters and where they came from.
#[derive(Debug, Clone)]
pub struct ResolvedParams {
    pub params: RingParams,
    /// The input configuration to attach to files written later (TOML text or JSON).
    pub attachment: Option<Attachment>,
}

/// Resolves `params` for a ring.
///
/// - `spas` is the count the caller asked for (None: not given);
/// - `fallback_spas` the count another argument implies (e.g. the number of
///   asymmetric occlusions), used when neither `spas` nor the parameters fix it;
/// - `params` is None, a dict of overrides (the TOML file's shape: `ring`,
///   `spa`, `spa_override`, `valve`, `controller`, `fabrication_spread`), a
///   complete parameter dict (as `Ring.params` returns it), a path to a TOML
///   file, or a `Ring`.
pub fn resolve(
    spas: Option<usize>,
    fallback_spas: Option<usize>,
    params: Option<&Bound<'_, PyAny>>,
    seed: u64,
) -> Result<ResolvedParams> {
    let params = params.filter(|p| !p.is_none());
    let Some(params) = params else {
        let n = spas.or(fallback_spas).unwrap_or(DEFAULT_SPAS);
        return build_overrides(&ParamOverrides::default(), n, seed, None);
    };
    if let Ok(ring) = params.downcast::<Ring>() {
        let ring = ring.get();
        let full = ring.model.params().clone();
        check_count(spas, full.n_spas(), "the Ring given as params")?;
        return Ok(ResolvedParams {
            params: full,
            attachment: ring.attachment.clone(),
        });
    }
    if let Ok(dict) = params.downcast::<PyDict>() {
        let value =
            to_toml("params", dict.as_any())?.unwrap_or(toml::Value::Table(Default::default()));
        let is_full = dict.contains("geometry")? || dict.contains("spas")?;
        let json = serde_json::to_vec_pretty(&value).ok().map(|bytes| {
            (
                "params.json".to_string(),
                "application/json".to_string(),
                bytes,
            )
        });
        if is_full {
            let full: RingParams = from_toml("params", value)?;
            full.validate().map_err(|e| input(format!("params: {e}")))?;
            check_count(spas, full.n_spas(), "params")?;
            return Ok(ResolvedParams {
                params: full,
                attachment: json,
            });
        }
        let overrides: ParamOverrides = from_toml("params", value)?;
        let n = spas.or(fallback_spas).unwrap_or(DEFAULT_SPAS);
        return build_overrides(&overrides, n, seed, json).map_err(|e| match e {
            Error::Core(core) => input(format!("params: {core}")),
            other => other,
        });
    }
    if params.is_instance_of::<PyString>() || params.hasattr("__fspath__")? {
        let path: PathBuf = params.extract()?;
        let text = std::fs::read_to_string(&path).map_err(|source| Error::Io {
            path: path.clone(),
            source,
        })?;
        let overrides = ParamOverrides::from_toml_str(&text)
            .map_err(|e| input(format!("params file {}: {e}", path.display())))?;
        let n = spas.or(fallback_spas).unwrap_or(DEFAULT_SPAS);
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "params.toml".into());
        let attachment = (name, "application/toml".to_string(), text.into_bytes());
        return build_overrides(&overrides, n, seed, Some(attachment)).map_err(|e| match e {
            Error::Core(core) => input(format!("params file {}: {core}", path.display())),
            other => other,
        });
    }
    Err(input(format!(
        "params: expected None, a dict, a path to a TOML file or a Ring, got {}",
        type_name(params)
    )))
}

fn check_count(spas: Option<usize>, got: usize, what: &str) -> Result<()> {
    match spas {
        Some(n) if n != got => Err(input(format!(
            "spas = {n} does not match {what}, which has {got} SPAs"
        ))),
        _ => Ok(()),
    }
}

fn build_overrides(
    overrides: &ParamOverrides,
    n: usize,
    seed: u64,
    attachment: Option<Attachment>,
) -> Result<ResolvedParams> {
    if n == 0 {
        return Err(input("spas = 0 is not allowed: at least 1 SPA"));
    }
    let params = overrides.build(n, seed)?;
    Ok(ResolvedParams { params, attachment })
}

fn from_toml<T: DeserializeOwned>(name: &str, value: toml::Value) -> Result<T> {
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
fn to_toml(path: &str, obj: &Bound<'_, PyAny>) -> Result<Option<toml::Value>> {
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
