//! The options the four `generate_*` functions share (`rispa.GenerateOptions`):
//! one table of keyword names, parsed once into the library's types.

use std::path::PathBuf;

use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};
use rispa_core::controller::{ControllerKind, ControllerSpec};
use rispa_core::defaults;
use rispa_core::scenario::Scenario;
use rispa_core::simulate::{Integrator, SimulationOptions};
use rispa_ops::inputs::ParamsInput;
use rispa_ops::{Destination, Generate, InitialOcclusion, ScenarioInput};

use crate::convert::{self, optional_number};
use crate::errors::{input, Error, Result};
use crate::ring::{params_input, spas_arg};
use crate::trajectory::path_arg;

/// The shared keyword arguments, in the order the signatures show them.
pub const NAMES: [&str; 13] = [
    "spas",
    "duration_secs",
    "rate_hz",
    "params",
    "seed",
    "initial_occlusion",
    "max_step_secs",
    "integrator",
    "allow_overlap",
    "controller",
    "horizon_secs",
    "terminal_weight",
    "calibration",
];

/// The `controller`, `horizon_secs` and `terminal_weight` arguments.
pub struct Controller<'a, 'py> {
    pub name: Option<&'a Bound<'py, PyAny>>,
    pub horizon_secs: Option<&'a Bound<'py, PyAny>>,
    pub terminal_weight: Option<&'a Bound<'py, PyAny>>,
}

impl Controller<'_, '_> {
    /// The controller named, or None when no argument was given.
    pub fn spec(&self) -> Result<Option<ControllerSpec>> {
        let name = match self.name.filter(|o| !o.is_none()) {
            Some(obj) => Some(obj.extract::<String>().map_err(|_| {
                input(format!(
                    "controller: expected one of {}, got {}",
                    convert::quoted_names::<ControllerKind>().replace(" or ", ", "),
                    convert::type_name(obj)
                ))
            })?),
            None => None,
        };
        let horizon_secs = optional_number("horizon_secs", self.horizon_secs)?;
        let terminal_weight = optional_number("terminal_weight", self.terminal_weight)?;
        Ok(ControllerSpec::from_options(
            name.as_deref(),
            horizon_secs,
            terminal_weight,
        )?)
    }
}

/// The shared options as the library takes them: a `Generate` request but
/// for its scenario and destination.
#[derive(Clone)]
pub struct Shared {
    spas: Option<usize>,
    params: ParamsInput,
    seed: u64,
    simulation: SimulationOptions,
    initial_occlusion: Option<InitialOcclusion>,
    calibration: Option<PathBuf>,
    allow_overlap: bool,
    controller: ControllerSpec,
}

impl Shared {
    /// Reads the keywords of `given` (every key one of [`NAMES`]; None is the default).
    fn parse(given: &Bound<'_, PyDict>) -> Result<Shared> {
        let get = |name: &str| given.get_item(name).ok().flatten().filter(|o| !o.is_none());
        let controller = Controller {
            name: get("controller").as_ref(),
            horizon_secs: get("horizon_secs").as_ref(),
            terminal_weight: get("terminal_weight").as_ref(),
        }
        .spec()?;
        Ok(Shared {
            spas: spas_arg(get("spas").as_ref())?,
            params: params_input(get("params").as_ref())?,
            seed: get("seed").map_or(Ok(defaults::SEED), |s| convert::seed(&s))?,
            simulation: SimulationOptions {
                rate_hz: optional_number("rate_hz", get("rate_hz").as_ref())?
                    .unwrap_or(defaults::RATE_HZ),
                duration_secs: optional_number("duration_secs", get("duration_secs").as_ref())?,
                initial_occlusion: None,
                max_step_secs: optional_number("max_step_secs", get("max_step_secs").as_ref())?,
                integrator: convert::choice(
                    "integrator",
                    get("integrator").as_ref(),
                    Integrator::Auto,
                )?,
            },
            initial_occlusion: get("initial_occlusion")
                .map(|o| initial_occlusion_arg(&o))
                .transpose()?,
            calibration: get("calibration")
                .map(|o| path_arg("calibration", &o))
                .transpose()?,
            allow_overlap: get("allow_overlap").map_or(Ok(false), |o| flag("allow_overlap", &o))?,
            controller: controller.unwrap_or_default(),
        })
    }

    /// The request to simulate `scenario` with these options, kept in memory.
    pub fn request(self, scenario: Scenario) -> Generate {
        Generate {
            scenario: ScenarioInput::Given(scenario),
            spas: self.spas,
            params: self.params,
            seed: self.seed,
            simulation: self.simulation,
            initial_occlusion: self.initial_occlusion,
            calibration: self.calibration,
            allow_overlap: self.allow_overlap,
            controller: self.controller,
            destination: Destination::Memory,
        }
    }
}

/// A bool, as Python's `bool` takes it from a bool (numbers and text are refused).
fn flag(name: &str, obj: &Bound<'_, PyAny>) -> Result<bool> {
    obj.extract::<bool>().map_err(|_| {
        Error::Python(PyTypeError::new_err(format!(
            "{name}: expected a bool, got {}",
            convert::type_name(obj)
        )))
    })
}

/// The `initial_occlusion` argument: one occlusion, or one per SPA.
fn initial_occlusion_arg(obj: &Bound<'_, PyAny>) -> Result<InitialOcclusion> {
    let is_scalar = obj.is_instance_of::<PyString>() && !obj.to_string().contains(',')
        || obj.extract::<f64>().is_ok();
    Ok(if is_scalar {
        InitialOcclusion::All(convert::occlusion("initial_occlusion", obj)?)
    } else {
        InitialOcclusion::PerSpa(convert::occlusion_list("initial_occlusion", obj)?)
    })
}

/// The options the four ``generate_*`` functions share, checked once, reusable across calls.
///
/// Holds the keyword arguments that the four ``generate_*`` functions
/// share, checked when it is made, so one set of options can be reused
/// across calls: ``generate_symmetric(0.8, options=opts)``. Keywords given
/// to the call as well replace the matching option, as
/// :meth:`GenerateOptions.replace` does.
///
/// Parameters
/// ----------
/// spas, duration_secs, rate_hz, params, seed, initial_occlusion, max_step_secs, integrator, allow_overlap, controller, horizon_secs, terminal_weight, calibration
///     As for :func:`generate_symmetric` (units in the names: s, Hz); each
///     is keyword-only and None (or left out) takes the default.
///
/// Raises
/// ------
/// InvalidInputError
///     A value out of range or of the wrong kind (the message names it).
/// TypeError
///     A keyword that is not an option, or ``allow_overlap`` not a bool.
///
/// Examples
/// --------
/// >>> import rispa
/// >>> opts = rispa.GenerateOptions(spas=4, duration_secs=1.0)
/// >>> opts
/// GenerateOptions(spas=4, duration_secs=1.0)
/// >>> rispa.generate_symmetric(0.8, options=opts).occlusion.shape
/// (21, 4)
/// >>> opts.replace(seed=3).to_dict()
/// {'spas': 4, 'duration_secs': 1.0, 'seed': 3}
#[pyclass(module = "rispa._rispa", frozen)]
pub struct GenerateOptions {
    /// The keywords as given, None values left out (for repr, replace, merging).
    given: Py<PyDict>,
    parsed: Shared,
}

impl GenerateOptions {
    /// Checks and parses the keywords of `given` (None values dropped);
    /// `call` words the error for an unknown one.
    fn from_dict(call: &str, given: &Bound<'_, PyDict>) -> Result<Self> {
        convert::check_keywords(&NAMES, call, given)?;
        let kept = PyDict::new(given.py());
        for (key, value) in given.iter() {
            if !value.is_none() {
                kept.set_item(key, value)?;
            }
        }
        let parsed = Shared::parse(&kept)?;
        Ok(GenerateOptions {
            given: kept.unbind(),
            parsed,
        })
    }

    /// The shared options of a `generate_*` call: `options` (a
    /// GenerateOptions, a dict of keywords or None) with `keywords` on top.
    pub fn collect(
        py: Python<'_>,
        call: &str,
        options: Option<&Bound<'_, PyAny>>,
        keywords: Option<&Bound<'_, PyDict>>,
    ) -> Result<Shared> {
        let keywords = keywords.filter(|k| !k.is_empty());
        let options = options.filter(|o| !o.is_none());
        let base = match options {
            None => {
                let keywords = keywords.cloned().unwrap_or_else(|| PyDict::new(py));
                return Self::from_dict(call, &keywords).map(|o| o.parsed);
            }
            Some(obj) => match obj.downcast::<GenerateOptions>() {
                Ok(options) if keywords.is_none() => return Ok(options.get().parsed.clone()),
                Ok(options) => options.get().given.bind(py).copy()?,
                Err(_) => Self::options_dict(call, obj)?,
            },
        };
        if let Some(keywords) = keywords {
            convert::check_keywords(&NAMES, call, keywords)?;
            base.update(keywords.as_mapping())?;
        }
        Self::from_dict(call, &base).map(|o| o.parsed)
    }

    /// The keywords of an `options=` dict, each key checked.
    fn options_dict<'py>(call: &str, obj: &Bound<'py, PyAny>) -> Result<Bound<'py, PyDict>> {
        let dict = obj.downcast::<PyDict>().map_err(|_| {
            Error::Python(PyTypeError::new_err(format!(
                "options: expected a GenerateOptions or a dict, got {}",
                convert::type_name(obj)
            )))
        })?;
        convert::check_keywords(&NAMES, &format!("{call} (in options)"), dict)?;
        Ok(dict.copy()?)
    }
}

#[pymethods]
impl GenerateOptions {
    #[new]
    #[pyo3(
        signature = (**options),
        text_signature = "(*, spas=None, duration_secs=None, rate_hz=20.0, params=None, seed=0, initial_occlusion=None, max_step_secs=None, integrator='auto', allow_overlap=False, controller='lqr', horizon_secs=None, terminal_weight=None, calibration=None)"
    )]
    fn py_new(py: Python<'_>, options: Option<&Bound<'_, PyDict>>) -> Result<Self> {
        let given = options.cloned().unwrap_or_else(|| PyDict::new(py));
        Self::from_dict("GenerateOptions()", &given)
    }

    /// A copy with the options given here replaced (None restores a default).
    ///
    /// Returns
    /// -------
    /// GenerateOptions
    ///
    /// Raises
    /// ------
    /// InvalidInputError, TypeError
    ///     As :class:`GenerateOptions` does.
    #[pyo3(signature = (**changes))]
    fn replace(&self, py: Python<'_>, changes: Option<&Bound<'_, PyDict>>) -> Result<Self> {
        let merged = self.given.bind(py).copy()?;
        if let Some(changes) = changes {
            convert::check_keywords(&NAMES, "replace()", changes)?;
            merged.update(changes.as_mapping())?;
        }
        Self::from_dict("replace()", &merged)
    }

    /// The options given, as keyword arguments (defaults left out).
    ///
    /// Returns
    /// -------
    /// dict
    fn to_dict<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyDict>> {
        Ok(self.given.bind(py).copy()?)
    }

    fn __repr__(&self, py: Python<'_>) -> Result<String> {
        let given = self.given.bind(py);
        let mut parts = Vec::new();
        for name in NAMES {
            if let Some(value) = given.get_item(name)? {
                parts.push(format!("{name}={}", value.repr()?));
            }
        }
        Ok(format!("GenerateOptions({})", parts.join(", ")))
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> Result<bool> {
        let Ok(other) = other.downcast::<GenerateOptions>() else {
            return Ok(false);
        };
        let py = other.py();
        Ok(self.given.bind(py).eq(other.get().given.bind(py))?)
    }
}
