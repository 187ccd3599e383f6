//! Python arguments in, numpy arrays out: conversions that name the argument when they fail.

use nalgebra::DMatrix;
use numpy::ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArrayDyn, PyArrayMethods};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyString};
use rispa_core::choice::Choice;

use crate::errors::{input, Error, Result};

/// A float64 array taken from any array-like, in row-major order.
#[derive(Debug, Clone, PartialEq)]
pub struct FloatArray {
    pub shape: Vec<usize>,
    pub data: Vec<f64>,
}

impl FloatArray {
    /// Number of dimensions.
    pub fn ndim(&self) -> usize {
        self.shape.len()
    }

    /// `(3, 4)`-style text of the shape, as numpy prints it.
    pub fn shape_text(&self) -> String {
        shape_text(&self.shape)
    }

    /// Fails naming `name` and the first element that is NaN or infinite.
    pub fn ensure_finite(&self, name: &str) -> Result<()> {
        match self.data.iter().position(|v| !v.is_finite()) {
            None => Ok(()),
            Some(flat) => Err(input(format!(
                "{name} must be finite: element {} is {}",
                index_text(&self.shape, flat),
                self.data[flat]
            ))),
        }
    }

    /// The array as a matrix: a 2-D array as it is, a 0-D one as 1×1.
    pub fn into_matrix(self, name: &str) -> Result<DMatrix<f64>> {
        let (rows, cols) = match self.shape.as_slice() {
            [] => (1, 1),
            [rows, cols] => (*rows, *cols),
            _ => {
                return Err(input(format!(
                    "{name}: expected a 2-D array (matrix), got shape {}",
                    self.shape_text()
                )))
            }
        };
        Ok(DMatrix::from_row_slice(rows, cols, &self.data))
    }

    /// Rows of a 2-D array.
    pub fn rows(&self) -> Vec<Vec<f64>> {
        match self.shape.as_slice() {
            [_, cols] if *cols > 0 => self.data.chunks(*cols).map(<[f64]>::to_vec).collect(),
            [rows, _] => vec![Vec::new(); *rows],
            _ => Vec::new(),
        }
    }
}

/// `(3, 4)`, `(5,)`, `()`.
pub fn shape_text(shape: &[usize]) -> String {
    match shape {
        [] => "()".to_string(),
        [n] => format!("({n},)"),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(usize::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// `[1, 2]` for the flat index of an element of `shape`.
fn index_text(shape: &[usize], mut flat: usize) -> String {
    let mut index = vec![0; shape.len()];
    for (axis, &len) in shape.iter().enumerate().rev() {
        if len > 0 {
            index[axis] = flat % len;
            flat /= len;
        }
    }
    format!(
        "[{}]",
        index
            .iter()
            .map(usize::to_string)
            .collect::<Vec<_>>()
            .join(", ")
    )
}

/// The name of an object's type, for messages.
pub fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type()
        .name()
        .map(|name| name.to_string())
        .unwrap_or_else(|_| "object".to_string())
}

/// The `TypeError` Python raises for a keyword argument that is not one of
/// `names`, naming the ones there are (`call` is e.g. ``"generate_symmetric()"``).
pub fn check_keywords(names: &[&str], call: &str, given: &Bound<'_, PyDict>) -> Result<()> {
    for key in given.keys() {
        let known = key
            .extract::<String>()
            .is_ok_and(|k| names.contains(&k.as_str()));
        if !known {
            return Err(Error::Python(PyTypeError::new_err(format!(
                "{call} got an unexpected keyword argument {}; known: {}",
                key.repr()?,
                names.join(", ")
            ))));
        }
    }
    Ok(())
}

/// `numpy.asarray(obj, dtype=dtype)` as an array of `T` (`dtype` is its
/// numpy name); a failure names `name` and says why.
pub fn asarray<'py, T: numpy::Element>(
    name: &str,
    obj: &Bound<'py, PyAny>,
    dtype: &str,
) -> Result<Bound<'py, PyArrayDyn<T>>> {
    let py = obj.py();
    let numpy = py.import("numpy")?;
    let kwargs = PyDict::new(py);
    kwargs.set_item("dtype", numpy.getattr(dtype)?)?;
    numpy
        .call_method("asarray", (obj,), Some(&kwargs))
        .map_err(|err| {
            input(format!(
                "{name}: expected an array of numbers, got {} ({})",
                type_name(obj),
                err.value(py)
            ))
        })?
        .downcast_into::<PyArrayDyn<T>>()
        .map_err(|_| input(format!("{name}: could not be converted to a {dtype} array")))
}

/// Any array-like (list, tuple, numpy array, scalar) as float64; complex values
/// and text are refused with a message that names `name`.
pub fn float_array(name: &str, obj: &Bound<'_, PyAny>) -> Result<FloatArray> {
    // A float64 ndarray (the common case) is read as it is: no Python calls.
    if let Ok(array) = obj.downcast::<PyArrayDyn<f64>>() {
        let readonly = array.readonly();
        let view = readonly.as_array();
        return Ok(FloatArray {
            shape: view.shape().to_vec(),
            data: view.iter().copied().collect(),
        });
    }
    let py = obj.py();
    let numpy = py.import("numpy")?;
    if obj.is_instance_of::<PyString>() {
        return Err(input(format!(
            "{name}: expected numbers, got the string {}",
            obj.repr().map(|r| r.to_string()).unwrap_or_default()
        )));
    }
    if numpy.call_method1("iscomplexobj", (obj,))?.is_truthy()? {
        return Err(input(format!(
            "{name}: complex values are not allowed, give real numbers"
        )));
    }
    let array = asarray::<f64>(name, obj, "float64")?;
    let readonly = array.readonly();
    let view = readonly.as_array();
    Ok(FloatArray {
        shape: view.shape().to_vec(),
        data: view.iter().copied().collect(),
    })
}

/// A finite number. Text, booleans and arrays are refused, naming `name`.
pub fn number(name: &str, obj: &Bound<'_, PyAny>) -> Result<f64> {
    if obj.is_instance_of::<PyString>() || obj.is_instance_of::<PyBool>() {
        return Err(input(format!(
            "{name}: expected a number, got {} {}",
            type_name(obj),
            obj.repr().map(|r| r.to_string()).unwrap_or_default()
        )));
    }
    let value: f64 = obj
        .extract()
        .map_err(|_| input(format!("{name}: expected a number, got {}", type_name(obj))))?;
    if !value.is_finite() {
        return Err(input(format!("{name} must be finite, got {value}")));
    }
    Ok(value)
}

/// An optional finite number (None stays None).
pub fn optional_number(name: &str, obj: Option<&Bound<'_, PyAny>>) -> Result<Option<f64>> {
    match obj {
        None => Ok(None),
        Some(obj) if obj.is_none() => Ok(None),
        Some(obj) => number(name, obj).map(Some),
    }
}

/// A whole number of at least `min`. Booleans and floats are refused.
pub fn count(name: &str, obj: &Bound<'_, PyAny>, min: i64, what: &str) -> Result<usize> {
    if obj.is_instance_of::<PyBool>() {
        return Err(input(format!("{name}: expected an integer, got a bool")));
    }
    let value: i64 = obj.extract().map_err(|_| {
        input(format!(
            "{name}: expected an integer, got {} {}",
            type_name(obj),
            obj.repr().map(|r| r.to_string()).unwrap_or_default()
        ))
    })?;
    if value < min {
        return Err(input(format!(
            "{name} = {value} is not allowed: at least {min} {what}"
        )));
    }
    usize::try_from(value).map_err(|_| input(format!("{name} = {value} is too large")))
}

/// A seed: a whole number in 0..2⁶⁴.
pub fn seed(obj: &Bound<'_, PyAny>) -> Result<u64> {
    if obj.is_instance_of::<PyBool>() {
        return Err(input("seed: expected an integer, got a bool"));
    }
    obj.extract::<u64>().map_err(|_| {
        input(format!(
            "seed: expected an integer in 0..2**64, got {}",
            obj.repr().map(|r| r.to_string()).unwrap_or_default()
        ))
    })
}

/// Checks that an occlusion ratio is in 0…1 (the core's rule and message).
pub fn check_occlusion(name: &str, value: f64) -> Result<f64> {
    rispa_core::scenario::check_occlusion(name, value).map_err(|e| input(e.to_string()))?;
    Ok(value)
}

/// Text occlusion: a ratio (`"0.8"`) or a percentage (`"80%"`), parsed by the core.
fn occlusion_text(name: &str, text: &str) -> Result<f64> {
    rispa_core::scenario::parse_occlusion(text).map_err(|_| {
        input(format!(
            "{name} = {text:?} is not allowed: {}",
            rispa_core::scenario::OCCLUSION_TEXT_ALLOWED
        ))
    })
}

/// An occlusion ratio: a number in 0…1 or text (`"0.8"`, `"80%"`).
pub fn occlusion(name: &str, obj: &Bound<'_, PyAny>) -> Result<f64> {
    if let Ok(text) = obj.downcast::<PyString>() {
        return occlusion_text(name, &text.to_cow()?);
    }
    if obj.is_instance_of::<PyBool>() {
        return Err(input(format!(
            "{name}: expected an occlusion ratio in 0..1, got a bool"
        )));
    }
    let value: f64 = obj.extract().map_err(|_| {
        input(format!(
            "{name}: expected an occlusion ratio in 0..1, got {}",
            type_name(obj)
        ))
    })?;
    check_occlusion(name, value)
}

/// One occlusion per SPA: a sequence of numbers or texts, or one comma-separated text.
pub fn occlusion_list(name: &str, obj: &Bound<'_, PyAny>) -> Result<Vec<f64>> {
    if let Ok(text) = obj.downcast::<PyString>() {
        return text
            .to_cow()?
            .split(',')
            .enumerate()
            .map(|(i, part)| occlusion_text(&format!("{name}[{i}]"), part))
            .collect();
    }
    if let Ok(items) = obj.try_iter() {
        let items: Vec<Bound<'_, PyAny>> = items.collect::<PyResult<_>>()?;
        if items.is_empty() {
            return Err(input(format!(
                "{name}: expected one occlusion per SPA, got none"
            )));
        }
        return items
            .iter()
            .enumerate()
            .map(|(i, item)| occlusion(&format!("{name}[{i}]"), item))
            .collect();
    }
    Err(input(format!(
        "{name}: expected a sequence of occlusion ratios, got {}",
        type_name(obj)
    )))
}

/// `"a"`, `"a" or "b"`, `"a", "b" or "c"`: a choice's names as a message lists them.
pub fn quoted_names<T: Choice>() -> String {
    let names: Vec<String> = T::names().iter().map(|n| format!("{n:?}")).collect();
    match names.split_last() {
        Some((last, [])) => last.clone(),
        Some((last, rest)) => format!("{} or {last}", rest.join(", ")),
        None => String::new(),
    }
}

/// A closed choice argument: None gives `default`, else one of the choice's
/// names (its one table, as the CLI's flag takes them).
pub fn choice<T: Choice>(name: &str, obj: Option<&Bound<'_, PyAny>>, default: T) -> Result<T> {
    let Some(obj) = obj.filter(|o| !o.is_none()) else {
        return Ok(default);
    };
    let text: String = obj.extract().map_err(|_| {
        input(format!(
            "{name}: expected {}, got {}",
            quoted_names::<T>(),
            type_name(obj)
        ))
    })?;
    T::parse(&text).map_err(|_| {
        input(format!(
            "{name} = {text:?} is not allowed: give {}",
            quoted_names::<T>()
        ))
    })
}

/// A matrix as a 2-D float64 numpy array.
pub fn matrix_to_numpy<'py>(py: Python<'py>, m: &DMatrix<f64>) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_fn((m.nrows(), m.ncols()), |(i, j)| m[(i, j)]).into_pyarray(py)
}

/// A 1-D float64 numpy array.
pub fn vector_to_numpy<'py>(py: Python<'py>, v: Vec<f64>) -> Bound<'py, PyArray1<f64>> {
    Array1::from_vec(v).into_pyarray(py)
}

/// Rows of equal length `n` as an (N, n) numpy array, each value through `scale`.
pub fn rows_to_numpy<'py, T, R>(
    py: Python<'py>,
    rows: &[R],
    n: usize,
    get: impl Fn(&R) -> &[T],
    scale: impl Fn(T) -> T,
) -> Bound<'py, PyArray2<T>>
where
    T: numpy::Element + Copy,
{
    Array2::from_shape_fn((rows.len(), n), |(k, i)| scale(get(&rows[k])[i])).into_pyarray(py)
}
