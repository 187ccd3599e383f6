//! The native module `rispa._rispa` behind the Python package `rispa`.
//!
//! The typed front is `python/rispa/__init__.py` with `_rispa.pyi`; this
//! crate holds the bindings: the model (`ring`), the Riccati solvers
//! (`riccati`, `lyap`), scenario generation (`generate`), trajectories
//! (`trajectory`), files (`file`) and the mock rig (`rig`). Every Rust error becomes a Python
//! exception of the hierarchy in `errors`; no panic reaches Python.
//!
//! Units follow the edges of the project: SI inside, mm/kPa/ratio in the
//! names of the Python arguments and array properties.
//!
//! Signals: the module installs no signal handler and changes none of the
//! interpreter's (the CLI alone catches SIGINT, SIGTERM and SIGXFSZ). CPython
//! already ignores SIGXFSZ at start-up, so under a file-size limit
//! (`ulimit -f`) a write past it fails with EFBIG and the normal error path
//! runs, as on a full disk: valves vented, what was recorded kept, a
//! `FileError`. An embedding program that restores SIGXFSZ's default action
//! has its process killed there instead.

mod arrays;
mod convert;
mod errors;
mod file;
mod generate;
mod lyap;
mod options;
mod params;
mod riccati;
mod rig;
mod ring;
mod trajectory;

use pyo3::prelude::*;

/// `rispa.DEFAULTS`: the library's table of defaults, keyed `step.parameter`.
fn defaults_dict(py: Python<'_>) -> PyResult<Bound<'_, pyo3::types::PyDict>> {
    use rispa_core::defaults::{Value, TABLE};
    let dict = pyo3::types::PyDict::new(py);
    for entry in TABLE {
        let key = format!("{}.{}", entry.step, entry.parameter);
        match entry.value {
            Value::Count(count) => dict.set_item(key, count)?,
            Value::Real(real) => dict.set_item(key, real)?,
        }
    }
    Ok(dict)
}

#[pymodule]
#[pyo3(name = "_rispa")]
fn rispa_module(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("DEFAULTS", defaults_dict(m.py())?)?;
    errors::register(m)?;
    m.add_class::<ring::Ring>()?;
    m.add_class::<trajectory::Trajectory>()?;
    m.add_class::<file::Recording>()?;
    m.add_function(wrap_pyfunction!(ring::max_spas_that_fit, m)?)?;
    m.add_function(wrap_pyfunction!(riccati::py_care, m)?)?;
    m.add_function(wrap_pyfunction!(riccati::py_lqr, m)?)?;
    m.add_function(wrap_pyfunction!(riccati::py_dare, m)?)?;
    m.add_function(wrap_pyfunction!(riccati::py_dlqr, m)?)?;
    m.add_function(wrap_pyfunction!(lyap::py_lyap, m)?)?;
    m.add_function(wrap_pyfunction!(lyap::py_dlyap, m)?)?;
    m.add_class::<options::GenerateOptions>()?;
    m.add_function(wrap_pyfunction!(generate::generate_symmetric, m)?)?;
    m.add_function(wrap_pyfunction!(generate::generate_asymmetric, m)?)?;
    m.add_function(wrap_pyfunction!(generate::generate_peristaltic, m)?)?;
    m.add_function(wrap_pyfunction!(generate::generate_custom, m)?)?;
    m.add_function(wrap_pyfunction!(generate::read_targets, m)?)?;
    m.add_class::<rig::MockRig>()?;
    m.add_function(wrap_pyfunction!(rig::replay, m)?)?;
    m.add_function(wrap_pyfunction!(rig::calibrate, m)?)?;
    m.add_function(wrap_pyfunction!(rig::analyze, m)?)?;
    m.add_function(wrap_pyfunction!(rig::identify, m)?)?;
    m.add_function(wrap_pyfunction!(file::read, m)?)?;
    m.add_function(wrap_pyfunction!(file::write, m)?)?;
    m.add_function(wrap_pyfunction!(file::write_trajectory, m)?)?;
    m.add_function(wrap_pyfunction!(file::recover, m)?)?;
    Ok(())
}
