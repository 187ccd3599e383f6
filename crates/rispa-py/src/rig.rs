//! The rig from Python: the mock rig, replay, calibration and analysis.
//!
//! Thin wrappers over `rispa_hw` (the same library calls as the CLI's
//! `replay`, `calibrate` and `analyze`). Results that the library can
//! serialize (calibration, analysis, faults, jitter) are handed to Python as
//! the dicts of their JSON form. Only `speed="max"` (as fast as possible) is
//! offered: a real-time run from Python is refused with `InvalidInputError`
//! (use the `rispa` CLI, which handles Ctrl-C, for real time).

use std::path::PathBuf;

use pyo3::prelude::*;
use pyo3::types::PyDict;
use rispa_analysis::analysis::AnalysisOptions;
use rispa_analysis::identify::{IdentifyOptions, InputSignal};
use rispa_hw::mock::ScheduledFault;
use rispa_hw::pacing::Pacing;
use rispa_hw::{MockConfig, MockRig as HwMockRig, RigSpec, TwinConfig};
use rispa_lab::replay::{ControlMode, Passes};
use rispa_lab::staircase::CalibrationOptions;
use rispa_mcap::Invocation;
use rispa_ops::{Analyze, Calibrate, Context, Identify, Replay, Status, Step};

use crate::errors::{guarded, input, Result};
use crate::trajectory::path_arg;

/// The most SPAs a mock ring may have (as in the CLI).
const MAX_SPAS: i64 = rispa_core::defaults::MAX_SPAS as i64;
const SPAS: usize = rispa_core::defaults::SPAS;

/// A simulated ring of SPAs (seeded plant, sensors with noise, faults on demand).
///
/// The object holds the configuration; every :func:`replay` or
/// :func:`calibrate` starts a fresh rig from it (vented, at rest), so runs
/// with the same rig and seed are reproducible.
///
/// Parameters
/// ----------
/// spas : int
///     Number of SPAs (1 … 10000). Default 5.
/// seed : int
///     Seed of the spread between SPAs and of the sensor noise (≥ 0).
/// faults : list of str, optional
///     Faults to switch on, each ``KIND:CHANNEL@SECS`` with KIND one of
///     ``sensor-dropout``, ``stuck-valve``, ``leak`` (simulated time).
/// config : str, os.PathLike or dict, optional
///     The twin: a TOML file (``rispa rig template mock`` prints every key
///     with its default, unit and source) or a dict of the same shape, e.g.
///     ``{"plant": {"stiffness_scale": 1.3}}``. Default: the documented twin.
///
/// Raises
/// ------
/// InvalidInputError
///     For a bad count, seed or fault.
#[pyclass(module = "rispa", frozen)]
pub struct MockRig {
    config: MockConfig,
}

#[pymethods]
impl MockRig {
    #[new]
    #[pyo3(signature = (spas = 5, seed = 0, faults = None, config = None))]
    fn new(
        spas: i64,
        seed: i64,
        faults: Option<Vec<String>>,
        config: Option<&Bound<'_, PyAny>>,
    ) -> Result<Self> {
        if !(1..=MAX_SPAS).contains(&spas) {
            return Err(input(format!(
                "spas = {spas} is not allowed: a ring has 1 to {MAX_SPAS} SPAs"
            )));
        }
        if seed < 0 {
            return Err(input(format!(
                "seed = {seed} is not allowed: give an integer ≥ 0"
            )));
        }
        let mut mock = MockConfig::paper(spas as usize, seed as u64);
        mock.faults = faults
            .unwrap_or_default()
            .iter()
            .map(|text| {
                text.parse::<ScheduledFault>()
                    .map_err(|e| input(format!("faults: {text}: {e}")))
            })
            .collect::<Result<_>>()?;
        if let Some(twin) = config.filter(|c| !c.is_none()) {
            mock.twin = twin_arg(twin)?;
            mock.twin.validate(Some(mock.n_spas))?;
        }
        // Builds it once so that every bad value is reported here.
        HwMockRig::new(mock.clone())?;
        Ok(Self { config: mock })
    }

    /// Number of SPAs.
    #[getter]
    fn spas(&self) -> usize {
        self.config.n_spas
    }

    /// The seed.
    #[getter]
    fn seed(&self) -> u64 {
        self.config.seed
    }

    /// The scheduled faults, as ``KIND:CHANNEL@SECS`` strings.
    #[getter]
    fn faults(&self) -> Vec<String> {
        self.config.faults.iter().map(|f| f.to_string()).collect()
    }

    /// The twin's configuration as a dict (the TOML's shape, SI units).
    #[getter]
    fn config<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyAny>> {
        to_python(py, &self.config.twin)
    }

    fn __repr__(&self) -> String {
        format!(
            "MockRig(spas={}, seed={}, faults={:?}{})",
            self.config.n_spas,
            self.config.seed,
            self.faults(),
            if self.config.twin.is_default() {
                String::new()
            } else {
                format!(", config=<twin {}>", self.config.twin.fingerprint())
            }
        )
    }
}

/// The `config` argument of `MockRig`: a TOML path or a dict of the TOML's shape.
fn twin_arg(config: &Bound<'_, PyAny>) -> Result<TwinConfig> {
    if let Ok(dict) = config.downcast::<PyDict>() {
        let value = crate::params::to_toml("config", dict.as_any())?
            .unwrap_or(toml::Value::Table(Default::default()));
        let text = toml::to_string(&value)
            .map_err(|e| input(format!("config: cannot be written as TOML: {e}")))?;
        return Ok(TwinConfig::from_toml_str(&text)?);
    }
    if config.is_instance_of::<pyo3::types::PyString>() || config.hasattr("__fspath__")? {
        let path: PathBuf = config.extract()?;
        return Ok(TwinConfig::from_toml_file(&path)?);
    }
    Err(input(format!(
        "config: expected None, a dict or a path to a twin TOML file, got {}",
        crate::convert::type_name(config)
    )))
}

/// `speed`: "max" (or anything `Pacing::from_speed` takes); real time is refused.
fn pacing_arg(speed: Option<&Bound<'_, PyAny>>) -> Result<Pacing> {
    let Some(speed) = speed.filter(|s| !s.is_none()) else {
        return Ok(Pacing::AsFastAsPossible);
    };
    let text = if let Ok(text) = speed.extract::<String>() {
        text
    } else if let Ok(value) = speed.extract::<f64>() {
        value.to_string()
    } else {
        return Err(input("speed: expected \"max\" or 1"));
    };
    let pacing = Pacing::from_speed(&text)
        .map_err(|_| input(format!("speed = {text} is not allowed: give \"max\"")))?;
    if pacing == Pacing::RealTime {
        return Err(input(
            "speed = 1 (real time) is not available from Python: give speed=\"max\" for the mock rig, or use the rispa CLI for real-time runs",
        ));
    }
    Ok(pacing)
}

/// A serializable value as the Python object of its JSON form.
fn to_python<'py>(py: Python<'py>, value: &impl serde::Serialize) -> Result<Bound<'py, PyAny>> {
    crate::params::to_python(py, value)
}

/// The rig to run on: the given one, or the paper's ring of `n_spas` with `seed`.
fn rig_spec(rig: Option<&MockRig>, n_spas: usize, seed: i64, pacing: Pacing) -> Result<RigSpec> {
    let config = match rig {
        Some(rig) => rig.config.clone(),
        None => MockRig::new(n_spas as i64, seed, None, None)?.config,
    };
    Ok(RigSpec {
        pacing,
        ..RigSpec::mock(config)
    })
}

/// Replays a trajectory on the mock rig, repeated, and records it as MCAP.
///
/// Parameters
/// ----------
/// trajectory_path : str or os.PathLike
///     A trajectory made by ``rispa.generate_*(...).write(path)``.
/// output_path : str or os.PathLike
///     The recording to write (its directory must exist).
/// rig : MockRig, optional
///     The rig; default ``MockRig(spas=<the trajectory's>, seed=seed)``.
/// repeats : int
///     Passes through the trajectory (≥ 1).
/// closed_loop : bool
///     Track the reference from the sensors (needs ``calibration``).
/// calibration : str or os.PathLike, optional
///     A calibration written by :func:`calibrate`.
/// speed : "max"
///     As fast as possible; real time (1) is refused from Python.
/// seed : int
///     Seed of the default rig (ignored when ``rig`` is given).
/// controller : {"lqr", "finite-horizon", "sdre"}, optional
///     Closed loop only: the discrete LQR with integral action (default),
///     finite-horizon LQR from each repeat's start over ``horizon_secs``
///     (default 2) with terminal cost ``terminal_weight`` (default 100) times
///     Q, or the SDRE on the calibration's maps (a DARE per SPA and tick; a
///     failed solve uses the LQR gain and is logged as a ``fallback`` event).
/// horizon_secs, terminal_weight : float, optional
///     The finite-horizon controller's options.
///
/// Returns
/// -------
/// ReplayResult
///     ``status`` ("completed", "interrupted" or "faulted"), ``signal`` (the
///     signal that stopped it, or None), ``fault`` (the fault that stopped
///     it, or None), ``path``, ``repeats_completed``, ``ticks``,
///     ``plan_ticks`` (ticks per pass), ``rate_hz``, ``jitter`` (ticks,
///     mean_secs, p99_secs, max_secs, overruns), ``faults`` (every fault or
///     dropout logged), ``clamped_ticks`` and ``median_abs_error``;
///     ``to_dict()`` gives the JSON form.
///
/// Raises
/// ------
/// InvalidInputError
///     Before anything is written: a trajectory for another number of SPAs, a
///     bad option, closed loop without calibration, a calibration of another rig.
/// MissingFileError
///     A trajectory or calibration that does not exist.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
#[pyo3(signature = (trajectory_path, output_path, *, rig = None, repeats = 1, closed_loop = false, calibration = None, speed = None, seed = 0, controller = None, horizon_secs = None, terminal_weight = None))]
pub fn replay<'py>(
    py: Python<'py>,
    trajectory_path: &Bound<'py, PyAny>,
    output_path: &Bound<'py, PyAny>,
    rig: Option<PyRef<'py, MockRig>>,
    repeats: i64,
    closed_loop: bool,
    calibration: Option<&Bound<'py, PyAny>>,
    speed: Option<&Bound<'py, PyAny>>,
    seed: i64,
    controller: Option<&Bound<'py, PyAny>>,
    horizon_secs: Option<&Bound<'py, PyAny>>,
    terminal_weight: Option<&Bound<'py, PyAny>>,
) -> Result<Bound<'py, PyAny>> {
    let control = ControlMode::from_flags(
        closed_loop,
        crate::options::Controller {
            name: controller,
            horizon_secs,
            terminal_weight,
        }
        .spec()?,
    )?;
    let trajectory = path_arg("trajectory_path", trajectory_path)?;
    let output = path_arg("output_path", output_path)?;
    let calibration_path = calibration
        .map(|c| path_arg("calibration", c))
        .transpose()?;
    let pacing = pacing_arg(speed)?;
    let repeats =
        u32::try_from(repeats).map_err(|_| rispa_lab::replay::repeats_refused(repeats))?;
    let rig = rig.as_deref();
    let report = py.detach(|| {
        guarded(|| {
            let request = Replay {
                calibration: calibration_path,
                passes: Passes {
                    repeats,
                    control,
                    ..Passes::default()
                },
                // The default rig has the trajectory's SPA count.
                spas_from_trajectory: rig.is_none(),
                ..Replay::new(trajectory, output, rig_spec(rig, SPAS, seed, pacing)?)
            };
            Ok(request.run(&mut Context::new(Invocation::python("rispa.replay")))?)
        })
    })?;
    to_python(py, &report)
}

/// Runs the paper's calibration staircase on the mock rig and writes the fits.
///
/// Parameters
/// ----------
/// output_path : str or os.PathLike
///     The calibration JSON to write; the staircase recording goes next to it
///     (see ``staircase_path`` in the result).
/// rig : MockRig, optional
///     The rig; default ``MockRig(seed=seed)`` (5 SPAs).
/// seed : int
///     Seed of the default rig (ignored when ``rig`` is given).
/// speed : "max"
///     As fast as possible; real time (1) is refused from Python.
/// direction : "up", "down" or "both"
///     Which way the staircase runs: up from −80 kPa (the paper's), down
///     from 140 kPa (the branch trajectories approach their holds on), or up
///     and down again (the map through the middle of the hysteresis, its
///     width as each SPA's ``hysteresis_occlusion``).
///
/// Returns
/// -------
/// CalibrationResult
///     The calibration: ``spas`` (per SPA the pressure → occlusion map points
///     ``pressure_kpa``/``occlusion``, ``rms_residual``, ``interpolation_rms``,
///     ``occlusion_range``), ``sensors`` (per sensor the model and its
///     residuals), ``points``, ``rig`` …; plus ``path`` and ``staircase_path``.
///     ``to_dict()`` gives the file's JSON form with those two keys.
#[pyfunction]
#[pyo3(
    signature = (output_path, *, rig = None, seed = 0, speed = None, direction = None),
    text_signature = "(output_path, *, rig=None, seed=0, speed=None, direction='up')"
)]
pub fn calibrate<'py>(
    py: Python<'py>,
    output_path: &Bound<'py, PyAny>,
    rig: Option<PyRef<'py, MockRig>>,
    seed: i64,
    speed: Option<&Bound<'py, PyAny>>,
    direction: Option<&Bound<'py, PyAny>>,
) -> Result<Bound<'py, PyAny>> {
    let output: PathBuf = path_arg("output_path", output_path)?;
    let direction = crate::convert::choice(
        "direction",
        direction,
        rispa_analysis::calibration::StaircaseDirection::Up,
    )?;
    let request = Calibrate {
        output,
        rig: rig_spec(
            rig.as_deref(),
            rispa_core::defaults::SPAS,
            seed,
            pacing_arg(speed)?,
        )?,
        options: CalibrationOptions {
            direction,
            ..CalibrationOptions::default()
        },
    };
    let mut context = Context::new(Invocation::python("rispa.calibrate"));
    let report = py.detach(|| guarded(|| Ok(request.run(&mut context)?)))?;
    if let Status::Faulted { fault } = report.status {
        return Err(rispa_lab::Error::RigFault {
            message: format!(
                "calibration stopped: {} (no calibration written; the staircase so far is in {})",
                fault.message,
                report.staircase_path.display()
            ),
        }
        .into());
    }
    let calibration = report
        .calibration
        .ok_or_else(|| input("the staircase ended without a calibration"))?;
    let output = request.output.clone();
    let recording = report.staircase_path;
    let result = to_python(py, &calibration)?;
    result.set_item("path", output.display().to_string())?;
    result.set_item("staircase_path", recording.display().to_string())?;
    Ok(result)
}

/// The paper's table of a rig recording (as ``rispa analyze --json``).
///
/// Parameters
/// ----------
/// recording_path : str or os.PathLike
///     A recording written by :func:`replay`.
///
/// Returns
/// -------
/// AnalysisResult
///     ``rows`` (one :class:`SpaRow` per measured SPA: ``spa``, ``target``,
///     ``measured`` and ``truth`` with ``final_median``, ``final_std``,
///     ``error``, ``settling_time_secs`` …, ``hold_pressure_kpa``,
///     ``nonlinear``), ``dropped_out_spas`` (SPAs without a valid
///     measurement, left out of the summary), ``summary_spas`` (how many
///     SPAs the medians over SPAs are taken over), ``repeats``, ``n_spas``,
///     ``median_abs_error``, ``max_abs_error`` …; ``to_dict()`` is what
///     ``rispa analyze --json`` prints.
#[pyfunction]
pub fn analyze<'py>(
    py: Python<'py>,
    recording_path: &Bound<'py, PyAny>,
) -> Result<Bound<'py, PyAny>> {
    let path = path_arg("recording_path", recording_path)?;
    let request = Analyze {
        path,
        options: AnalysisOptions::default(),
    };
    let mut context = Context::new(Invocation::python("rispa.analyze"));
    let analysis = py.detach(|| guarded(|| Ok(request.run(&mut context)?)))?;
    to_python(py, &analysis)
}

/// Identifies the model's parameters from rig recordings (as ``rispa identify``).
///
/// From a calibration staircase and any replay recordings (commands in,
/// the sensors' calibrated occlusion out) it fits per SPA the static map
/// (linear, and the calibrated nonlinear one), the time constant and the
/// valve lag, each with its standard error, and the prediction fit (NRMSE,
/// as MATLAB's ``compare``) on the repeats held out of the fit.
///
/// Parameters
/// ----------
/// recordings : sequence of str or os.PathLike
///     Recordings of one rig (``rispa.calibrate``'s staircase, ``rispa.replay``'s output).
/// output_path : str or os.PathLike, optional
///     Where to write the parameter file (the ``params`` TOML that
///     ``generate_*(params=...)`` and ``rispa generate --params`` take).
/// input : "command" or "feedback"
///     What drives the model: the command (through the identified valve
///     lag) or the valve's measured pressure.
/// plateau_secs : float
///     A command held at least this long is a point of the static map (s).
/// linear_min_kpa : float
///     The linear map is fitted to plateaus at or above this pressure (kPa).
///
/// Returns
/// -------
/// IdentifyResult
///     ``spas`` (per SPA ``static_gain_per_kpa``, ``rest_occlusion``,
///     ``time_constant_secs``, ``valve_time_constant_secs`` as value and
///     standard error, ``nonlinear_map``, ``fit_percent`` …), ``fixed``
///     (what the data cannot give, and why), ``params`` (the file's content),
///     ``warnings`` (a poor linear map, a model that predicts worse than the
///     default) and ``path``.
///
/// Raises
/// ------
/// InvalidInputError
///     Recordings without sensors or commands, of different SPA counts or
///     rigs, one run given twice, a staircase too short to fit, bad options.
/// MissingFileError
///     A recording that does not exist.
#[pyfunction]
#[pyo3(
    signature = (recordings, output_path = None, *, input = None, plateau_secs = 4.0, linear_min_kpa = -10.0),
    text_signature = "(recordings, output_path=None, *, input='command', plateau_secs=4.0, linear_min_kpa=-10.0)"
)]
pub fn identify<'py>(
    py: Python<'py>,
    recordings: &Bound<'py, PyAny>,
    output_path: Option<&Bound<'py, PyAny>>,
    input: Option<&Bound<'py, PyAny>>,
    plateau_secs: f64,
    linear_min_kpa: f64,
) -> Result<Bound<'py, PyAny>> {
    if recordings.is_instance_of::<pyo3::types::PyString>() || recordings.hasattr("__fspath__")? {
        return Err(crate::errors::input(
            "recordings: give a list of paths (a single path is not a list)",
        ));
    }
    let mut paths = Vec::new();
    for (i, item) in recordings.try_iter()?.enumerate() {
        paths.push(path_arg(&format!("recordings[{i}]"), &item?)?);
    }
    let output = output_path
        .filter(|o| !o.is_none())
        .map(|o| path_arg("output_path", o))
        .transpose()?;
    let input = crate::convert::choice("input", input, InputSignal::Command)?;
    let request = Identify {
        recordings: paths,
        output,
        options: IdentifyOptions {
            input,
            plateau_secs,
            linear_min_pressure_pa: rispa_core::units::kpa_to_pa(linear_min_kpa),
            ..IdentifyOptions::default()
        },
    };
    let mut context = Context::new(Invocation::python("rispa.identify"));
    let report = py.detach(|| guarded(|| Ok(request.run(&mut context)?)))?;
    to_python(py, &report)
}
