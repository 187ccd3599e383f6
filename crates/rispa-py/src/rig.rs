//! The rig from Python: the mock rig, replay, calibration and analysis.
//!
//! Thin wrappers over `rispa_hw` (the same library calls as the CLI's
//! `replay`, `calibrate` and `analyze`). Results that the library can
//! serialize (calibration, analysis, faults, jitter) are handed to Python as
//! the dicts of their JSON form. Only `speed="max"` (as fast as possible) is
//! offered: a real-time run from Python is refused with `InvalidInputError`
//! (use the `rispa` CLI, which handles Ctrl-C, for real time).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use rispa_hw::analysis::{analyze as hw_analyze, AnalysisOptions};
use rispa_hw::calibration::CalibrationOptions;
use rispa_hw::calibration::{calibrate as hw_calibrate, staircase_path, Calibration};
use rispa_hw::mock::ScheduledFault;
use rispa_hw::pacing::{Pacing, StopRequest};
use rispa_hw::replay::{replay as hw_replay, ControlMode, ReplayOptions, ReplayPlan, ReplayStatus};
use rispa_hw::{MockConfig, MockRig as HwMockRig, SafeRig, ValveLimits};

use crate::errors::{guarded, input, Result};
use crate::trajectory::path_arg;

/// The most SPAs a mock ring may have (as in the CLI).
const MAX_SPAS: i64 = 1000;

/// A simulated ring of SPAs (seeded plant, sensors with noise, faults on demand).
///
/// The object holds the configuration; every :func:`replay` or
/// :func:`calibrate` starts a fresh rig from it (vented, at rest), so runs
/// with the same rig and seed are reproducible.
///
/// Parameters
/// ----------
/// spas : int
///     Number of SPAs (1 … 1000). Default 5.
/// seed : int
///     Seed of the spread between SPAs and of the sensor noise (≥ 0).
/// faults : list of str, optional
///     Faults to switch on, each ``KIND:CHANNEL@SECS`` with KIND one of
///     ``sensor-dropout``, ``stuck-valve``, ``leak`` (simulated time).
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
    #[pyo3(signature = (spas = 5, seed = 0, faults = None))]
    fn new(spas: i64, seed: i64, faults: Option<Vec<String>>) -> Result<Self> {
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
        let mut config = MockConfig::paper(spas as usize, seed as u64);
        config.faults = faults
            .unwrap_or_default()
            .iter()
            .map(|text| {
                text.parse::<ScheduledFault>()
                    .map_err(|e| input(format!("faults: {text}: {e}")))
            })
            .collect::<Result<_>>()?;
        // Builds it once so that every bad value is reported here.
        HwMockRig::new(config.clone())?;
        Ok(Self { config })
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

    fn __repr__(&self) -> String {
        format!(
            "MockRig(spas={}, seed={}, faults={:?})",
            self.config.n_spas,
            self.config.seed,
            self.faults()
        )
    }
}

/// The mock's configuration for a run: the given rig, or the paper's ring of `n_spas`.
fn mock_config(rig: Option<&MockRig>, n_spas: usize, seed: i64) -> Result<MockConfig> {
    match rig {
        Some(rig) => Ok(rig.config.clone()),
        None => Ok(MockRig::new(n_spas as i64, seed, None)?.config),
    }
}

/// A safe mock rig driven at `period_secs`.
fn open_mock(mut config: MockConfig, period_secs: f64) -> Result<SafeRig<HwMockRig>> {
    config.period_secs = period_secs;
    Ok(SafeRig::new(HwMockRig::new(config)?, ValveLimits::paper()))
}

/// `speed`: "max" (or anything `Pacing::from_speed` takes); real time is refused.
fn pacing_arg(speed: &Bound<'_, PyAny>) -> Result<Pacing> {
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
    let text = serde_json::to_string(value)
        .map_err(|e| crate::errors::Error::Internal(format!("cannot serialize: {e}")))?;
    Ok(py.import("json")?.call_method1("loads", (text,))?)
}

fn same_file(a: &Path, b: &Path) -> bool {
    a == b || matches!((a.canonicalize(), b.canonicalize()), (Ok(x), Ok(y)) if x == y)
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
///
/// Returns
/// -------
/// dict
///     ``status`` ("completed", "interrupted" or "faulted"), ``fault`` (the
///     fault that stopped it, or None), ``repeats_completed``, ``ticks``,
///     ``jitter`` (ticks, mean_secs, p99_secs, max_secs, overruns),
///     ``faults`` (every fault or dropout logged), ``clamped_ticks`` and
///     ``path``.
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
#[pyo3(signature = (trajectory_path, output_path, *, rig = None, repeats = 1, closed_loop = false, calibration = None, speed = None, seed = 0))]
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
) -> Result<Bound<'py, PyDict>> {
    let trajectory = path_arg("trajectory_path", trajectory_path)?;
    let output = path_arg("output_path", output_path)?;
    let calibration_path = calibration
        .map(|c| path_arg("calibration", c))
        .transpose()?;
    let pacing = match speed {
        Some(speed) => pacing_arg(speed)?,
        None => Pacing::AsFastAsPossible,
    };
    if !(1..=i64::from(u32::MAX)).contains(&repeats) {
        return Err(input(format!(
            "repeats = {repeats} is not allowed: give at least 1"
        )));
    }
    if same_file(&trajectory, &output) {
        return Err(input(format!(
            "output_path {} is the trajectory itself: give another output file",
            output.display()
        )));
    }
    let rig_config = rig.as_deref().map(|r| r.config.clone());
    let report = py.detach(|| {
        guarded(|| {
            let plan = ReplayPlan::load(&trajectory)?;
            let calibration = calibration_path
                .as_ref()
                .map(Calibration::load)
                .transpose()?;
            let config = match rig_config {
                Some(config) => config,
                None => mock_config(None, plan.n_spas, seed)?,
            };
            let mut rig = open_mock(config, 1.0 / plan.rate_hz)?;
            let mut metadata = BTreeMap::new();
            metadata.insert(
                "command_line".to_string(),
                "rispa.replay (Python)".to_string(),
            );
            metadata.insert("seed".to_string(), rig.inner().config().seed.to_string());
            metadata.insert("rig_kind".to_string(), "mock".to_string());
            if let Some(path) = &calibration_path {
                metadata.insert("calibration_file".to_string(), path.display().to_string());
            }
            let faults: Vec<String> = rig
                .inner()
                .config()
                .faults
                .iter()
                .map(|f| f.to_string())
                .collect();
            if !faults.is_empty() {
                metadata.insert("injected_faults".to_string(), faults.join(","));
            }
            let options = ReplayOptions {
                repeats: repeats as u32,
                pacing,
                control: if closed_loop {
                    ControlMode::ClosedLoop(Default::default())
                } else {
                    ControlMode::OpenLoop
                },
                metadata,
                ..ReplayOptions::default()
            };
            let stop = StopRequest::new();
            Ok(hw_replay(
                &mut rig,
                &plan,
                calibration.as_ref(),
                &output,
                &options,
                &stop,
                None,
            )?)
        })
    })?;
    let dict = PyDict::new(py);
    let (status, fault) = match &report.status {
        ReplayStatus::Completed => ("completed", None),
        ReplayStatus::Interrupted { .. } => ("interrupted", None),
        ReplayStatus::Faulted(fault) => ("faulted", Some(to_python(py, fault)?)),
    };
    dict.set_item("status", status)?;
    dict.set_item("fault", fault)?;
    dict.set_item("repeats_completed", report.repeats_completed)?;
    dict.set_item("ticks", report.ticks)?;
    dict.set_item("jitter", to_python(py, &report.jitter)?)?;
    let faults = PyList::empty(py);
    for fault in &report.faults {
        faults.append(to_python(py, fault)?)?;
    }
    dict.set_item("faults", faults)?;
    dict.set_item("clamped_ticks", report.clamped_ticks)?;
    dict.set_item("path", report.path.display().to_string())?;
    Ok(dict)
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
///
/// Returns
/// -------
/// dict
///     The calibration's JSON form: ``spas`` (per SPA the pressure → occlusion
///     map points ``pressure_kpa``/``occlusion``, ``rms_residual``,
///     ``interpolation_rms``, ``occlusion_range``), ``sensors`` (per sensor
///     the model and its residuals), ``points``, ``rig`` …; plus ``path`` and
///     ``staircase_path``.
#[pyfunction]
#[pyo3(signature = (output_path, *, rig = None, seed = 0, speed = None))]
pub fn calibrate<'py>(
    py: Python<'py>,
    output_path: &Bound<'py, PyAny>,
    rig: Option<PyRef<'py, MockRig>>,
    seed: i64,
    speed: Option<&Bound<'py, PyAny>>,
) -> Result<Bound<'py, PyAny>> {
    let output: PathBuf = path_arg("output_path", output_path)?;
    let pacing = match speed {
        Some(speed) => pacing_arg(speed)?,
        None => Pacing::AsFastAsPossible,
    };
    let recording = staircase_path(&output);
    if recording == output {
        return Err(input(format!(
            "output_path {}: give the calibration a .json name; the staircase goes next to it",
            output.display()
        )));
    }
    let config = mock_config(rig.as_deref(), 5, seed)?;
    let calibration = py.detach(|| {
        guarded(|| {
            let options = CalibrationOptions {
                pacing,
                ..CalibrationOptions::default()
            };
            options.levels_pa()?;
            let mut rig = open_mock(config, 1.0 / options.rate_hz)?;
            let stop = StopRequest::new();
            let run = hw_calibrate(&mut rig, &options, &stop, Some(&recording), None)?;
            let calibration = run
                .calibration
                .ok_or_else(|| input("the staircase ended without a calibration"))?;
            calibration.save(&output)?;
            Ok(calibration)
        })
    })?;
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
/// dict
///     ``rows`` (one dict per SPA: ``spa``, ``target``, ``measured`` and
///     ``truth`` with ``final_median``, ``final_std``, ``error``,
///     ``settling_time_secs`` …, ``hold_pressure_kpa``, ``nonlinear``),
///     ``repeats``, ``n_spas``, ``median_abs_error``, ``max_abs_error`` …
#[pyfunction]
pub fn analyze<'py>(
    py: Python<'py>,
    recording_path: &Bound<'py, PyAny>,
) -> Result<Bound<'py, PyAny>> {
    let path = path_arg("recording_path", recording_path)?;
    let analysis = py.detach(|| {
        guarded(|| {
            let recording = rispa_mcap::read(&path)?;
            Ok(hw_analyze(&recording, &AnalysisOptions::default())?)
        })
    })?;
    to_python(py, &analysis)
}
