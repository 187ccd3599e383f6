//! Scenario generation (`rispa.generate_*`): Python arguments → the library's
//! `GenerateRequest` → a `Trajectory`.

use numpy::ndarray::Array2;
use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use pyo3::types::PyTuple;
use rispa_core::defaults;
use rispa_core::scenario::Scenario;
use rispa_mcap::Invocation;
use rispa_ops::{Context, Step};

use crate::convert::{self, float_array, optional_number};
use crate::errors::{guarded, input, Error, Result};
use crate::options::{GenerateOptions, Shared};
use crate::trajectory::{path_arg, Trajectory};

/// Simulates `scenario` with the shared `options`.
fn run_scenario(
    py: Python<'_>,
    scenario: Scenario,
    call: &str,
    options: Shared,
) -> Result<Trajectory> {
    let request = options.request(scenario);
    let mut context = Context::new(Invocation::python(call));
    let report = py.detach(|| guarded(|| Ok(request.run(&mut context)?)))?;
    let file = report
        .file
        .ok_or_else(|| Error::Internal("generate kept no trajectory in memory".into()))?;
    Ok(Trajectory { file })
}

/// Simulates every SPA stepping to one occlusion at t = 0 under the ring's LQR.
///
/// The ring starts fully retracted (at rest under the lowest valve pressure,
/// about 12 % occlusion) unless ``initial_occlusion`` says otherwise. The
/// controller runs at ``rate_hz``: it applies feed-forward plus LQR pressure,
/// clamped to the valve range (every clamp is an event), and holds it until
/// the next sample; RK4 integrates the plant between samples.
///
/// Parameters
/// ----------
/// occlusion : float or str
///     Target occlusion ratio in 0..1 (text such as ``"80%"`` works too).
/// spas : int, optional
///     Number of SPAs; default 5 (or the count ``params`` fixes).
/// duration_secs : float, optional
///     Length (s); default 10.
/// rate_hz : float, optional
///     Output and control rate (Hz); default 20.
/// params : dict, str, os.PathLike or Ring, optional
///     Parameters, as for :class:`Ring`.
/// seed : int, optional
///     Seed of the fabrication spread; default 0.
/// initial_occlusion : float or sequence of float, optional
///     Starting occlusion (at rest), one for all SPAs or one per SPA.
/// max_step_secs : float, optional
///     Largest RK4 step (s); default chosen from the stability limit.
/// integrator : {"auto", "exact", "rk4"}, optional
///     How the plant advances between samples: ``"exact"`` (its
///     zero-order-hold discretisation), ``"rk4"`` (sub-steps under
///     ``max_step_secs``), or ``"auto"`` (default: exact for the linear
///     model, RK4 with a calibration).
/// allow_overlap : bool, optional
///     Accept targets at which neighbouring tips overlap (both deeper than
///     the largest occlusion at which the ring's tips fit side by side, the
///     chord criterion of ``rispa design``); refused by default.
/// controller : {"lqr", "finite-horizon", "sdre"}, optional
///     The feedback law: the static LQR (default); finite-horizon LQR over
///     ``horizon_secs`` (default 2) with terminal cost ``terminal_weight``
///     (default 100) times Q, then the LQR; or the SDRE, a Riccati solve per
///     tick on the calibrated map (needs ``calibration``; a failed solve
///     falls back to the LQR gain and is logged as a ``fallback`` event).
/// horizon_secs, terminal_weight : float, optional
///     The finite-horizon controller's options (refused with another one).
/// calibration : str or os.PathLike, optional
///     A calibration written by :func:`calibrate`: its per-SPA pressure →
///     occlusion maps replace the linear static map in the feed-forward and
///     the simulated plant; attached to the file.
/// options : GenerateOptions or dict, optional
///     The options above in one object, to reuse across calls; a keyword
///     given as well replaces the option of that name.
///
/// Returns
/// -------
/// Trajectory
///
/// Raises
/// ------
/// InvalidInputError
///     An occlusion outside 0..1 or not a number, a target the valves cannot
///     hold, ``spas`` below 1, a bad parameter (all name the argument).
/// TypeError
///     A keyword that is not an option, ``allow_overlap`` not a bool, or
///     ``options`` neither a GenerateOptions nor a dict.
/// SolverError
///     The LQR design or the simulation failed.
///
/// Examples
/// --------
/// >>> import rispa
/// >>> run = rispa.generate_symmetric(0.8)
/// >>> bool(abs(run.occlusion[-1, 0] - 0.8) < 0.005)
/// True
#[pyfunction]
#[pyo3(
    signature = (occlusion, *, options=None, **keywords),
    text_signature = "(occlusion, *, spas=None, duration_secs=None, rate_hz=20.0, params=None, seed=0, initial_occlusion=None, max_step_secs=None, integrator='auto', allow_overlap=False, controller='lqr', horizon_secs=None, terminal_weight=None, calibration=None, options=None)"
)]
pub fn generate_symmetric(
    py: Python<'_>,
    occlusion: &Bound<'_, PyAny>,
    options: Option<&Bound<'_, PyAny>>,
    keywords: Option<&Bound<'_, PyDict>>,
) -> Result<Trajectory> {
    let occlusion = convert::occlusion("occlusion", occlusion)?;
    let options = GenerateOptions::collect(py, "generate_symmetric()", options, keywords)?;
    run_scenario(
        py,
        Scenario::Symmetric { occlusion },
        "rispa.generate_symmetric",
        options,
    )
}

/// Simulates each SPA stepping to its own occlusion at t = 0.
///
/// The paper's full closure is ``generate_asymmetric([1.0, 0.8, 0.8, 0.8, 0.8])``:
/// SPA 0 reaches the centre while the others hold 80 %.
///
/// Parameters
/// ----------
/// occlusions : sequence of float or str
///     One target occlusion ratio (0..1) per SPA, or one comma-separated
///     text such as ``"1.0,0.8,0.8,0.8,0.8"`` (percentages work too).
/// spas : int, optional
///     Number of SPAs; default ``len(occlusions)``.
/// duration_secs, rate_hz, params, seed, initial_occlusion, max_step_secs, integrator, allow_overlap, controller, horizon_secs, terminal_weight, calibration, options
///     As for :func:`generate_symmetric`.
///
/// Returns
/// -------
/// Trajectory
///
/// Raises
/// ------
/// InvalidInputError
///     An occlusion outside 0..1, a count that does not match ``spas``, a
///     target the valves cannot hold.
/// SolverError
///     The LQR design or the simulation failed.
#[pyfunction]
#[pyo3(
    signature = (occlusions, *, options=None, **keywords),
    text_signature = "(occlusions, *, spas=None, duration_secs=None, rate_hz=20.0, params=None, seed=0, initial_occlusion=None, max_step_secs=None, integrator='auto', allow_overlap=False, controller='lqr', horizon_secs=None, terminal_weight=None, calibration=None, options=None)"
)]
pub fn generate_asymmetric(
    py: Python<'_>,
    occlusions: &Bound<'_, PyAny>,
    options: Option<&Bound<'_, PyAny>>,
    keywords: Option<&Bound<'_, PyDict>>,
) -> Result<Trajectory> {
    let occlusions = convert::occlusion_list("occlusions", occlusions)?;
    let options = GenerateOptions::collect(py, "generate_asymmetric()", options, keywords)?;
    run_scenario(
        py,
        Scenario::Asymmetric { occlusions },
        "rispa.generate_asymmetric",
        options,
    )
}

/// Simulates the peristaltic wave: every SPA follows a raised cosine.
///
/// The reference is ``baseline + (amplitude - baseline) (1 - cos(2 pi f t)) / 2``
/// with ``f = frequency_cpm / 60``: from the trough ``baseline`` up to the
/// peak ``amplitude`` and back, ``cycles`` times. The ring starts at rest on
/// the trough.
///
/// Parameters
/// ----------
/// amplitude : float or str
///     Peak occlusion ratio (0..1), as the paper names its waves.
/// frequency_cpm : float, optional
///     Wave frequency (cycles/min); default 3, the stomach's.
/// cycles : float, optional
///     Number of cycles; default 1.
/// baseline : float or str, optional
///     Trough occlusion ratio; default 0.2 (just above what the vacuum holds).
/// spas, duration_secs, rate_hz, params, seed, initial_occlusion, max_step_secs, integrator, allow_overlap, controller, horizon_secs, terminal_weight, calibration, options
///     As for :func:`generate_symmetric`; the default duration is
///     ``cycles * 60 / frequency_cpm`` seconds.
///
/// Returns
/// -------
/// Trajectory
///
/// Raises
/// ------
/// InvalidInputError
///     An amplitude or baseline outside 0..1, a baseline above the
///     amplitude, a frequency outside (0, 600] cycles/min, cycles not positive.
/// SolverError
///     The LQR design or the simulation failed.
#[pyfunction]
#[pyo3(
    signature = (amplitude, *, frequency_cpm=None, cycles=None, baseline=None, options=None, **keywords),
    text_signature = "(amplitude, *, frequency_cpm=3.0, cycles=1.0, baseline=0.2, spas=None, duration_secs=None, rate_hz=20.0, params=None, seed=0, initial_occlusion=None, max_step_secs=None, integrator='auto', allow_overlap=False, controller='lqr', horizon_secs=None, terminal_weight=None, calibration=None, options=None)"
)]
pub fn generate_peristaltic(
    py: Python<'_>,
    amplitude: &Bound<'_, PyAny>,
    frequency_cpm: Option<&Bound<'_, PyAny>>,
    cycles: Option<&Bound<'_, PyAny>>,
    baseline: Option<&Bound<'_, PyAny>>,
    options: Option<&Bound<'_, PyAny>>,
    keywords: Option<&Bound<'_, PyDict>>,
) -> Result<Trajectory> {
    let amplitude = convert::occlusion("amplitude", amplitude)?;
    let baseline = match baseline.filter(|b| !b.is_none()) {
        Some(b) => convert::occlusion("baseline", b)?,
        None => defaults::WAVE_BASELINE,
    };
    let scenario = Scenario::Peristaltic {
        amplitude,
        frequency_cpm: optional_number("frequency_cpm", frequency_cpm)?
            .unwrap_or(defaults::WAVE_FREQUENCY_CPM),
        cycles: optional_number("cycles", cycles)?.unwrap_or(defaults::WAVE_CYCLES),
        baseline,
    };
    let options = GenerateOptions::collect(py, "generate_peristaltic()", options, keywords)?;
    run_scenario(py, scenario, "rispa.generate_peristaltic", options)
}

/// Custom targets as (times, rows): checks shapes and values.
fn custom_targets(
    times_secs: &Bound<'_, PyAny>,
    occlusions: &Bound<'_, PyAny>,
) -> Result<(Vec<f64>, Vec<Vec<f64>>)> {
    let times = float_array("times_secs", times_secs)?;
    times.ensure_finite("times_secs")?;
    if times.ndim() != 1 || times.data.is_empty() {
        return Err(input(format!(
            "times_secs: expected a non-empty 1-D array of times (s), got shape {}",
            times.shape_text()
        )));
    }
    let rows = float_array("occlusions", occlusions)?;
    let n_rows = times.data.len();
    match rows.shape.as_slice() {
        [r, c] if *r == n_rows && *c > 0 => {}
        _ => {
            return Err(input(format!(
                "occlusions: expected shape ({n_rows}, n): one row per time in times_secs, one column per SPA, got shape {}",
                rows.shape_text()
            )))
        }
    }
    rows.ensure_finite("occlusions")?;
    Ok((times.data, rows.rows()))
}

/// Simulates piecewise-linear targets: row k of ``occlusions`` at ``times_secs[k]``.
///
/// Between rows the reference moves linearly; after the last row it holds.
/// The ring starts at rest on the first row.
///
/// Parameters
/// ----------
/// times_secs : array_like
///     Strictly increasing times (s) from 0, shape (k,).
/// occlusions : array_like
///     Target occlusion ratio per SPA at each time, shape (k, n).
/// spas, duration_secs, rate_hz, params, seed, initial_occlusion, max_step_secs, integrator, allow_overlap, controller, horizon_secs, terminal_weight, calibration, options
///     As for :func:`generate_symmetric`; the default ``spas`` is n and the
///     default duration the last time (10 s for a single row).
///
/// Returns
/// -------
/// Trajectory
///
/// Raises
/// ------
/// InvalidInputError
///     Shapes that do not match, times that do not increase, an occlusion
///     outside 0..1 or one the valves cannot hold.
/// SolverError
///     The LQR design or the simulation failed.
///
/// See Also
/// --------
/// read_targets : reads such a table from a CSV file.
#[pyfunction]
#[pyo3(
    signature = (times_secs, occlusions, *, options=None, **keywords),
    text_signature = "(times_secs, occlusions, *, spas=None, duration_secs=None, rate_hz=20.0, params=None, seed=0, initial_occlusion=None, max_step_secs=None, integrator='auto', allow_overlap=False, controller='lqr', horizon_secs=None, terminal_weight=None, calibration=None, options=None)"
)]
pub fn generate_custom(
    py: Python<'_>,
    times_secs: &Bound<'_, PyAny>,
    occlusions: &Bound<'_, PyAny>,
    options: Option<&Bound<'_, PyAny>>,
    keywords: Option<&Bound<'_, PyDict>>,
) -> Result<Trajectory> {
    let (times_secs, occlusions) = custom_targets(times_secs, occlusions)?;
    let options = GenerateOptions::collect(py, "generate_custom()", options, keywords)?;
    run_scenario(
        py,
        Scenario::Custom {
            times_secs,
            occlusions,
        },
        "rispa.generate_custom",
        options,
    )
}

/// Reads a custom target table from a CSV file.
///
/// Rows are ``time_secs, occlusion of SPA 0, SPA 1, ...`` (ratios or
/// percentages such as ``80%``); a first row that is not numeric is a
/// header; blank lines and ``#`` comments are skipped.
///
/// Parameters
/// ----------
/// path : str or os.PathLike
///     The CSV file.
///
/// Returns
/// -------
/// times_secs : numpy.ndarray
///     Shape (k,) (s).
/// occlusions : numpy.ndarray
///     Shape (k, n), occlusion ratios.
///
/// Raises
/// ------
/// MissingFileError
///     The file does not exist.
/// InvalidInputError
///     A malformed row (the message names the line and column).
#[pyfunction]
pub fn read_targets<'py>(py: Python<'py>, path: &Bound<'py, PyAny>) -> Result<Bound<'py, PyTuple>> {
    let path = path_arg("path", path)?;
    let (scenario, _) = rispa_ops::inputs::load_targets(&path)?;
    let Scenario::Custom {
        times_secs,
        occlusions,
    } = scenario
    else {
        return Err(Error::Internal(
            "load_targets returned another scenario".into(),
        ));
    };
    let n = occlusions.first().map_or(0, Vec::len);
    let times = convert::vector_to_numpy(py, times_secs);
    let rows =
        Array2::from_shape_fn((occlusions.len(), n), |(k, i)| occlusions[k][i]).into_pyarray(py);
    Ok(PyTuple::new(py, [times.into_any(), rows.into_any()])?)
}
