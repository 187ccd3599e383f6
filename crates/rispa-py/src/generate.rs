//! Scenario generation (`rispa.generate_*`) and trajectories built from arrays.

use std::collections::BTreeMap;

use nalgebra::{DMatrix, DVector};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArrayDyn, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString, PyTuple};
use rispa_core::control::LqrDesign;
use rispa_core::integrate;
use rispa_core::model::RingModel;
use rispa_core::scenario::Scenario;
use rispa_core::simulate::{simulate, Simulation, SimulationOptions, DEFAULT_RATE_HZ};
use rispa_core::trajectory::{Event, EventKind, Sample, Trajectory as CoreTrajectory};
use rispa_core::units::{kpa_to_pa, mm_to_m, pa_to_kpa};
use serde_json::json;

use crate::convert::{self, float_array, optional_number, shape_text, type_name, FloatArray};
use crate::errors::{guarded, input, Error, Result};
use crate::params::Attachment;
use crate::ring::Ring;
use crate::trajectory::{parse_kind, path_arg, secs_fit_in_nanos, Trajectory};

/// The version written into every file's metadata.
pub const TOOL_VERSION: &str = env!("CARGO_PKG_VERSION");

/// The arguments every `generate_*` function shares.
struct Common<'a, 'py> {
    spas: Option<&'a Bound<'py, PyAny>>,
    duration_secs: Option<&'a Bound<'py, PyAny>>,
    rate_hz: Option<&'a Bound<'py, PyAny>>,
    params: Option<&'a Bound<'py, PyAny>>,
    seed: Option<&'a Bound<'py, PyAny>>,
    initial_occlusion: Option<&'a Bound<'py, PyAny>>,
    max_step_secs: Option<&'a Bound<'py, PyAny>>,
}

fn to_json_text<T: serde::Serialize>(value: &T) -> Result<String> {
    serde_json::to_string(value)
        .map_err(|e| Error::Internal(format!("cannot serialize to JSON: {e}")))
}

/// The `rispa` metadata record of a generated trajectory (the start time is added on write).
fn generated_metadata(
    model: &RingModel,
    design: &LqrDesign,
    scenario: &Scenario,
    options: &SimulationOptions,
    run: &Simulation,
    seed: u64,
) -> Result<BTreeMap<String, String>> {
    let mut map =
        rispa_mcap::metadata::generation_record(model, design, scenario, options, run, seed)
            .map_err(|e| Error::Internal(format!("cannot serialize to JSON: {e}")))?;
    map.insert("interface".into(), "python".into());
    Ok(map)
}

/// Simulates `scenario` on the ring the common arguments describe.
fn run_scenario(
    py: Python<'_>,
    scenario: Scenario,
    scenario_spas: Option<usize>,
    common: Common<'_, '_>,
) -> Result<Trajectory> {
    guarded(|| run_scenario_unguarded(py, scenario, scenario_spas, common))
}

fn run_scenario_unguarded(
    py: Python<'_>,
    scenario: Scenario,
    scenario_spas: Option<usize>,
    common: Common<'_, '_>,
) -> Result<Trajectory> {
    let ring = Ring::from_args(common.spas, scenario_spas, common.params, common.seed)?;
    let n = ring.model.n_spas();
    let rate_hz = optional_number("rate_hz", common.rate_hz)?.unwrap_or(DEFAULT_RATE_HZ);
    let duration_secs = optional_number("duration_secs", common.duration_secs)?;
    let max_step_secs = optional_number("max_step_secs", common.max_step_secs)?;
    if let Some(step) = max_step_secs {
        if step <= 0.0 {
            return Err(input(format!(
                "max_step_secs = {step} is not allowed: a positive step (s)"
            )));
        }
    }
    let initial_occlusion = match common.initial_occlusion.filter(|o| !o.is_none()) {
        Some(obj) => Some(convert::occlusion_per_spa("initial_occlusion", obj, n)?),
        None => None,
    };
    let options = SimulationOptions {
        rate_hz,
        duration_secs,
        initial_occlusion,
        max_step_secs,
    };
    let model = &ring.model;
    let (design, run) = py.detach(|| {
        guarded(|| {
            scenario.validate(n)?;
            let design = LqrDesign::new(model)?;
            let run = simulate(model, &design, &scenario, &options)?;
            Ok((design, run))
        })
    })?;
    let metadata = generated_metadata(model, &design, &scenario, &options, &run, ring.seed)?;
    let config = serde_json::to_vec_pretty(&json!({
        "scenario": scenario,
        "spas": n,
        "rate_hz": options.rate_hz,
        "duration_secs": options.duration_secs,
        "initial_occlusion": options.initial_occlusion,
        "max_step_secs": options.max_step_secs,
        "seed": ring.seed,
        "interface": "python",
    }))
    .map_err(|e| Error::Internal(format!("cannot serialize the configuration: {e}")))?;
    let mut attachments: Vec<Attachment> =
        vec![("config.json".into(), "application/json".into(), config)];
    attachments.extend(ring.attachment.clone());
    Ok(Trajectory {
        inner: run.trajectory,
        metadata,
        attachments,
    })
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
    signature = (occlusion, *, spas=None, duration_secs=None, rate_hz=None, params=None, seed=None, initial_occlusion=None, max_step_secs=None),
    text_signature = "(occlusion, *, spas=5, duration_secs=10.0, rate_hz=20.0, params=None, seed=0, initial_occlusion=None, max_step_secs=None)"
)]
#[allow(clippy::too_many_arguments)]
pub fn generate_symmetric(
    py: Python<'_>,
    occlusion: &Bound<'_, PyAny>,
    spas: Option<&Bound<'_, PyAny>>,
    duration_secs: Option<&Bound<'_, PyAny>>,
    rate_hz: Option<&Bound<'_, PyAny>>,
    params: Option<&Bound<'_, PyAny>>,
    seed: Option<&Bound<'_, PyAny>>,
    initial_occlusion: Option<&Bound<'_, PyAny>>,
    max_step_secs: Option<&Bound<'_, PyAny>>,
) -> Result<Trajectory> {
    let occlusion = convert::occlusion("occlusion", occlusion)?;
    let common = Common {
        spas,
        duration_secs,
        rate_hz,
        params,
        seed,
        initial_occlusion,
        max_step_secs,
    };
    run_scenario(py, Scenario::Symmetric { occlusion }, None, common)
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
/// duration_secs, rate_hz, params, seed, initial_occlusion, max_step_secs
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
    signature = (occlusions, *, spas=None, duration_secs=None, rate_hz=None, params=None, seed=None, initial_occlusion=None, max_step_secs=None),
    text_signature = "(occlusions, *, spas=None, duration_secs=10.0, rate_hz=20.0, params=None, seed=0, initial_occlusion=None, max_step_secs=None)"
)]
#[allow(clippy::too_many_arguments)]
pub fn generate_asymmetric(
    py: Python<'_>,
    occlusions: &Bound<'_, PyAny>,
    spas: Option<&Bound<'_, PyAny>>,
    duration_secs: Option<&Bound<'_, PyAny>>,
    rate_hz: Option<&Bound<'_, PyAny>>,
    params: Option<&Bound<'_, PyAny>>,
    seed: Option<&Bound<'_, PyAny>>,
    initial_occlusion: Option<&Bound<'_, PyAny>>,
    max_step_secs: Option<&Bound<'_, PyAny>>,
) -> Result<Trajectory> {
    let occlusions = convert::occlusion_list("occlusions", occlusions)?;
    if let Some(n) = crate::ring::spas_arg(spas)? {
        if n != occlusions.len() {
            return Err(input(format!(
                "occlusions: gives {} occlusions, the ring has {n} SPAs (spas); give one per SPA",
                occlusions.len()
            )));
        }
    }
    let count = occlusions.len();
    let common = Common {
        spas,
        duration_secs,
        rate_hz,
        params,
        seed,
        initial_occlusion,
        max_step_secs,
    };
    run_scenario(py, Scenario::Asymmetric { occlusions }, Some(count), common)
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
/// spas, duration_secs, rate_hz, params, seed, initial_occlusion, max_step_secs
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
    signature = (amplitude, *, frequency_cpm=None, cycles=None, baseline=None, spas=None, duration_secs=None, rate_hz=None, params=None, seed=None, initial_occlusion=None, max_step_secs=None),
    text_signature = "(amplitude, *, frequency_cpm=3.0, cycles=1.0, baseline=0.2, spas=5, duration_secs=None, rate_hz=20.0, params=None, seed=0, initial_occlusion=None, max_step_secs=None)"
)]
#[allow(clippy::too_many_arguments)]
pub fn generate_peristaltic(
    py: Python<'_>,
    amplitude: &Bound<'_, PyAny>,
    frequency_cpm: Option<&Bound<'_, PyAny>>,
    cycles: Option<&Bound<'_, PyAny>>,
    baseline: Option<&Bound<'_, PyAny>>,
    spas: Option<&Bound<'_, PyAny>>,
    duration_secs: Option<&Bound<'_, PyAny>>,
    rate_hz: Option<&Bound<'_, PyAny>>,
    params: Option<&Bound<'_, PyAny>>,
    seed: Option<&Bound<'_, PyAny>>,
    initial_occlusion: Option<&Bound<'_, PyAny>>,
    max_step_secs: Option<&Bound<'_, PyAny>>,
) -> Result<Trajectory> {
    let amplitude = convert::occlusion("amplitude", amplitude)?;
    let baseline = match baseline.filter(|b| !b.is_none()) {
        Some(b) => convert::occlusion("baseline", b)?,
        None => rispa_core::scenario::DEFAULT_WAVE_BASELINE,
    };
    let scenario = Scenario::Peristaltic {
        amplitude,
        frequency_cpm: optional_number("frequency_cpm", frequency_cpm)?.unwrap_or(3.0),
        cycles: optional_number("cycles", cycles)?.unwrap_or(1.0),
        baseline,
    };
    let common = Common {
        spas,
        duration_secs,
        rate_hz,
        params,
        seed,
        initial_occlusion,
        max_step_secs,
    };
    run_scenario(py, scenario, None, common)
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
    let cols = rows.shape[1];
    for (flat, &o) in rows.data.iter().enumerate() {
        convert::check_occlusion(&format!("occlusions[{}, {}]", flat / cols, flat % cols), o)?;
    }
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
/// spas, duration_secs, rate_hz, params, seed, initial_occlusion, max_step_secs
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
    signature = (times_secs, occlusions, *, spas=None, duration_secs=None, rate_hz=None, params=None, seed=None, initial_occlusion=None, max_step_secs=None),
    text_signature = "(times_secs, occlusions, *, spas=None, duration_secs=None, rate_hz=20.0, params=None, seed=0, initial_occlusion=None, max_step_secs=None)"
)]
#[allow(clippy::too_many_arguments)]
pub fn generate_custom(
    py: Python<'_>,
    times_secs: &Bound<'_, PyAny>,
    occlusions: &Bound<'_, PyAny>,
    spas: Option<&Bound<'_, PyAny>>,
    duration_secs: Option<&Bound<'_, PyAny>>,
    rate_hz: Option<&Bound<'_, PyAny>>,
    params: Option<&Bound<'_, PyAny>>,
    seed: Option<&Bound<'_, PyAny>>,
    initial_occlusion: Option<&Bound<'_, PyAny>>,
    max_step_secs: Option<&Bound<'_, PyAny>>,
) -> Result<Trajectory> {
    let (times_secs, occlusions) = custom_targets(times_secs, occlusions)?;
    let count = occlusions.first().map(Vec::len);
    let common = Common {
        spas,
        duration_secs,
        rate_hz,
        params,
        seed,
        initial_occlusion,
        max_step_secs,
    };
    run_scenario(
        py,
        Scenario::Custom {
            times_secs,
            occlusions,
        },
        count,
        common,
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
    let text = std::fs::read_to_string(&path).map_err(|source| Error::Io {
        path: path.clone(),
        source,
    })?;
    let scenario = Scenario::parse_targets_csv(&text)
        .map_err(|e| input(format!("targets file {}: {e}", path.display())))?;
    let Scenario::Custom {
        times_secs,
        occlusions,
    } = scenario
    else {
        return Err(Error::Internal(
            "parse_targets_csv returned another scenario".into(),
        ));
    };
    if times_secs.is_empty() {
        return Err(input(format!("targets file {}: no rows", path.display())));
    }
    let n = occlusions[0].len();
    if let Some((k, row)) = occlusions
        .iter()
        .enumerate()
        .find(|(_, row)| row.len() != n)
    {
        return Err(input(format!(
            "targets file {}: row {} has {} occlusions, the first row {n}",
            path.display(),
            k + 1,
            row.len()
        )));
    }
    let times = convert::vector_to_numpy(py, times_secs);
    let rows =
        Array2::from_shape_fn((occlusions.len(), n), |(k, i)| occlusions[k][i]).into_pyarray(py);
    Ok(PyTuple::new(py, [times.into_any(), rows.into_any()])?)
}

/// An (N, n) float argument, or None.
fn optional_rows(
    name: &str,
    obj: Option<&Bound<'_, PyAny>>,
    shape: [usize; 2],
) -> Result<Option<FloatArray>> {
    let Some(obj) = obj.filter(|o| !o.is_none()) else {
        return Ok(None);
    };
    let array = float_array(name, obj)?;
    check_rows(name, &array, shape)?;
    Ok(Some(array))
}

fn check_rows(name: &str, array: &FloatArray, shape: [usize; 2]) -> Result<()> {
    if array.shape != shape {
        return Err(input(format!(
            "{name}: expected shape {} (one row per sample, one column per SPA), got shape {}",
            shape_text(&shape),
            array.shape_text()
        )));
    }
    array.ensure_finite(name)
}

/// Element `(k, i)` of a row-major (N, n) array.
fn at(array: &FloatArray, k: usize, i: usize) -> f64 {
    array.data[k * array.shape[1] + i]
}

/// The plant's response to pressures held between samples, from rest at
/// `initial_displacement_m`: exact zero-order hold of dx/dt = Ax + Bu + w.
fn open_loop(
    model: &RingModel,
    times_secs: &[f64],
    pressure_pa: &[Vec<f64>],
    initial_displacement_m: &[f64],
) -> Result<Vec<(Vec<f64>, Vec<f64>)>> {
    let n = model.n_spas();
    let ss = model.state_space();
    // Treat the drift w as one more input held at 1.
    let mut b_aug = DMatrix::<f64>::zeros(2 * n, n + 1);
    b_aug.view_mut((0, 0), (2 * n, n)).copy_from(&ss.b);
    b_aug.set_column(n, model.drift());
    let mut x = DVector::<f64>::zeros(2 * n);
    x.rows_mut(0, n).copy_from_slice(initial_displacement_m);
    let mut states = Vec::with_capacity(times_secs.len());
    let mut cached: Option<(f64, DMatrix<f64>, DMatrix<f64>)> = None;
    for k in 0..times_secs.len() {
        states.push((
            x.rows(0, n).iter().copied().collect(),
            x.rows(n, n).iter().copied().collect(),
        ));
        if k + 1 == times_secs.len() {
            break;
        }
        let dt = times_secs[k + 1] - times_secs[k];
        let reuse =
            matches!(&cached, Some((cached_dt, _, _)) if (cached_dt - dt).abs() <= 1e-12 * dt);
        if !reuse {
            let (ad, bd) = integrate::zoh(&ss.a, &b_aug, dt)?;
            cached = Some((dt, ad, bd));
        }
        let Some((_, ad, bd)) = &cached else {
            return Err(Error::Internal("zero-order hold cache empty".into()));
        };
        let mut u = DVector::<f64>::from_element(n + 1, 1.0);
        u.rows_mut(0, n).copy_from_slice(&pressure_pa[k]);
        x = ad * &x + bd * u;
        if x.iter().any(|v| !v.is_finite()) {
            return Err(rispa_core::Error::Diverged {
                time_secs: times_secs[k + 1],
            }
            .into());
        }
    }
    Ok(states)
}

/// Central differences (one-sided at the ends) of `values` over `times`.
fn gradient(times: &[f64], values: &[f64]) -> Vec<f64> {
    let len = values.len();
    if len < 2 {
        return vec![0.0; len];
    }
    (0..len)
        .map(|k| {
            let (a, b) = match k {
                0 => (0, 1),
                k if k + 1 == len => (k - 1, k),
                k => (k - 1, k + 1),
            };
            (values[b] - values[a]) / (times[b] - times[a])
        })
        .collect()
}

fn events_arg(obj: &Bound<'_, PyAny>, n: usize) -> Result<Vec<Event>> {
    let mut events = Vec::new();
    let items = obj.try_iter().map_err(|_| {
        input(format!(
            "events: expected a list of dicts, got {}",
            type_name(obj)
        ))
    })?;
    for (index, item) in items.enumerate() {
        let item = item?;
        let name = format!("events[{index}]");
        let dict = item.downcast::<PyDict>().map_err(|_| {
            input(format!(
                "{name}: expected a dict with time_secs, kind, spa, message"
            ))
        })?;
        let time_secs = match dict.get_item("time_secs")? {
            Some(t) => convert::number(&format!("{name}.time_secs"), &t)?,
            None => return Err(input(format!("{name}: missing time_secs"))),
        };
        if !secs_fit_in_nanos(time_secs) {
            return Err(input(format!(
                "{name}.time_secs = {time_secs} is not allowed: a time >= 0 s"
            )));
        }
        let kind_text: String = match dict.get_item("kind")? {
            Some(kind) => kind
                .downcast::<PyString>()
                .map_err(|_| input(format!("{name}.kind: expected a string")))?
                .to_cow()?
                .into_owned(),
            None => return Err(input(format!("{name}: missing kind"))),
        };
        let kind = parse_kind(&kind_text).ok_or_else(|| {
            input(format!(
                "{name}.kind = {kind_text:?} is not allowed: one of start, stop, clamp, fault, vent"
            ))
        })?;
        let spa = match dict.get_item("spa")? {
            Some(spa) if !spa.is_none() => {
                let spa = convert::count(&format!("{name}.spa"), &spa, 0, "(an SPA index)")?;
                if spa >= n {
                    return Err(input(format!(
                        "{name}.spa = {spa} is not allowed: an SPA index in 0..{}",
                        n - 1
                    )));
                }
                Some(spa)
            }
            _ => None,
        };
        let message = match dict.get_item("message")? {
            Some(m) if !m.is_none() => m.str()?.to_cow()?.into_owned(),
            _ => kind_text.clone(),
        };
        events.push(Event {
            time_secs,
            kind,
            spa,
            message,
        });
    }
    Ok(events)
}

/// The arguments of `Trajectory.from_arrays`.
pub struct ArrayArgs<'a, 'py> {
    pub time_secs: &'a Bound<'py, PyAny>,
    pub reference_occlusion: &'a Bound<'py, PyAny>,
    pub pressure_kpa: &'a Bound<'py, PyAny>,
    pub occlusion: Option<&'a Bound<'py, PyAny>>,
    pub displacement_mm: Option<&'a Bound<'py, PyAny>>,
    pub velocity_mm_s: Option<&'a Bound<'py, PyAny>>,
    pub reference_displacement_mm: Option<&'a Bound<'py, PyAny>>,
    pub clamped: Option<&'a Bound<'py, PyAny>>,
    pub events: Option<&'a Bound<'py, PyAny>>,
    pub rate_hz: Option<&'a Bound<'py, PyAny>>,
    pub params: Option<&'a Bound<'py, PyAny>>,
    pub seed: Option<&'a Bound<'py, PyAny>>,
}

/// Builds a trajectory from arrays (see `Trajectory.from_arrays`).
pub fn from_arrays(py: Python<'_>, args: ArrayArgs<'_, '_>) -> Result<Trajectory> {
    let times = float_array("time_secs", args.time_secs)?;
    if times.ndim() != 1 || times.data.is_empty() {
        return Err(input(format!(
            "time_secs: expected a non-empty 1-D array of times (s), got shape {}",
            times.shape_text()
        )));
    }
    let times = times.data;
    for (k, &t) in times.iter().enumerate() {
        if !secs_fit_in_nanos(t) {
            return Err(input(format!(
                "time_secs[{k}] = {t} is not allowed: a finite time >= 0 s"
            )));
        }
        if k > 0 && t <= times[k - 1] {
            return Err(input(format!(
                "time_secs[{k}] = {t} is not allowed: times must increase (the previous is {})",
                times[k - 1]
            )));
        }
    }
    let big_n = times.len();
    let reference = float_array("reference_occlusion", args.reference_occlusion)?;
    let n = match reference.shape.as_slice() {
        [rows, cols] if *rows == big_n && *cols > 0 => *cols,
        _ => {
            return Err(input(format!(
                "reference_occlusion: expected shape ({big_n}, n): one row per sample in time_secs, one column per SPA, got shape {}",
                reference.shape_text()
            )))
        }
    };
    reference.ensure_finite("reference_occlusion")?;
    for (flat, &o) in reference.data.iter().enumerate() {
        convert::check_occlusion(
            &format!("reference_occlusion[{}, {}]", flat / n, flat % n),
            o,
        )?;
    }
    let shape = [big_n, n];
    let ring = Ring::from_args(None, Some(n), args.params, args.seed)?;
    if ring.model.n_spas() != n {
        return Err(input(format!(
            "params: describes {} SPAs, reference_occlusion has {n} columns",
            ring.model.n_spas()
        )));
    }
    let model = &ring.model;
    let r0 = model.params().geometry.lumen_radius_m;
    let (low_kpa, high_kpa) = (
        pa_to_kpa(model.params().pressure_min_pa),
        pa_to_kpa(model.params().pressure_max_pa),
    );
    let pressure = float_array("pressure_kpa", args.pressure_kpa)?;
    check_rows("pressure_kpa", &pressure, shape)?;
    let slack_kpa = 1e-9 * (high_kpa - low_kpa);
    for (flat, &p) in pressure.data.iter().enumerate() {
        if p < low_kpa - slack_kpa || p > high_kpa + slack_kpa {
            return Err(input(format!(
                "pressure_kpa[{}, {}] = {p} is outside the valve range {low_kpa}..{high_kpa} kPa of the ring (params valve.pressure_min_pa / pressure_max_pa)",
                flat / n,
                flat % n
            )));
        }
    }
    let pressure_pa: Vec<Vec<f64>> = pressure
        .rows()
        .into_iter()
        .map(|row| row.into_iter().map(kpa_to_pa).collect())
        .collect();
    let occlusion = optional_rows("occlusion", args.occlusion, shape)?;
    let displacement = optional_rows("displacement_mm", args.displacement_mm, shape)?;
    let velocity = optional_rows("velocity_mm_s", args.velocity_mm_s, shape)?;
    let reference_displacement = optional_rows(
        "reference_displacement_mm",
        args.reference_displacement_mm,
        shape,
    )?;
    let clamped: Vec<Vec<bool>> = match args.clamped.filter(|c| !c.is_none()) {
        None => vec![vec![false; n]; big_n],
        Some(obj) => bool_rows("clamped", obj, shape)?,
    };

    // The state: given, derived from what is given, or simulated.
    let given_state = occlusion.is_some() || displacement.is_some();
    let (displacement_m, velocity_m_per_s): (Vec<Vec<f64>>, Vec<Vec<f64>>) = if given_state {
        let displacement_m: Vec<Vec<f64>> = (0..big_n)
            .map(|k| {
                (0..n)
                    .map(|i| match (&displacement, &occlusion) {
                        (Some(d), _) => mm_to_m(at(d, k, i)),
                        (None, Some(o)) => at(o, k, i) * r0,
                        (None, None) => 0.0,
                    })
                    .collect()
            })
            .collect();
        let velocity_m_per_s = match &velocity {
            // mm/s to m/s is the same factor as mm to m.
            Some(v) => (0..big_n)
                .map(|k| (0..n).map(|i| mm_to_m(at(v, k, i))).collect())
                .collect(),
            None => {
                let columns: Vec<Vec<f64>> = (0..n)
                    .map(|i| {
                        gradient(
                            &times,
                            &displacement_m.iter().map(|row| row[i]).collect::<Vec<_>>(),
                        )
                    })
                    .collect();
                (0..big_n)
                    .map(|k| (0..n).map(|i| columns[i][k]).collect())
                    .collect()
            }
        };
        (displacement_m, velocity_m_per_s)
    } else {
        let start: Vec<f64> = (0..n).map(|i| at(&reference, 0, i) * r0).collect();
        let states = py.detach(|| guarded(|| open_loop(model, &times, &pressure_pa, &start)))?;
        let velocity_m_per_s = match &velocity {
            Some(v) => (0..big_n)
                .map(|k| (0..n).map(|i| mm_to_m(at(v, k, i))).collect())
                .collect(),
            None => states.iter().map(|(_, v)| v.clone()).collect(),
        };
        (
            states.into_iter().map(|(q, _)| q).collect(),
            velocity_m_per_s,
        )
    };
    let samples: Vec<Sample> = (0..big_n)
        .map(|k| Sample {
            time_secs: times[k],
            reference_occlusion: (0..n).map(|i| at(&reference, k, i)).collect(),
            reference_displacement_m: (0..n)
                .map(|i| match &reference_displacement {
                    Some(d) => mm_to_m(at(d, k, i)),
                    None => at(&reference, k, i) * r0,
                })
                .collect(),
            pressure_pa: pressure_pa[k].clone(),
            clamped: clamped[k].clone(),
            occlusion: (0..n)
                .map(|i| match &occlusion {
                    Some(o) => at(o, k, i),
                    None => displacement_m[k][i] / r0,
                })
                .collect(),
            displacement_m: displacement_m[k].clone(),
            velocity_m_per_s: velocity_m_per_s[k].clone(),
        })
        .collect();
    let events = match args.events.filter(|e| !e.is_none()) {
        Some(obj) => events_arg(obj, n)?,
        None => vec![
            Event {
                time_secs: times[0],
                kind: EventKind::Start,
                spa: None,
                message: format!("start: {big_n} samples written from arrays, {n} SPAs"),
            },
            Event {
                time_secs: times[big_n - 1],
                kind: EventKind::Stop,
                spa: None,
                message: format!("stop: {big_n} samples"),
            },
        ],
    };
    let rate_hz = match optional_number("rate_hz", args.rate_hz)? {
        Some(rate) if rate > 0.0 => rate,
        Some(rate) => {
            return Err(input(format!(
                "rate_hz = {rate} is not allowed: a positive rate (Hz)"
            )))
        }
        None => median_rate_hz(&times),
    };
    let state_source = if given_state {
        "given"
    } else {
        "simulated: open-loop response of the model to pressure_kpa (zero-order hold), from rest at the first reference"
    };
    let mut metadata = BTreeMap::new();
    metadata.insert("tool".into(), "rispa".into());
    metadata.insert("tool_version".into(), TOOL_VERSION.into());
    metadata.insert("interface".into(), "python".into());
    metadata.insert("n_spas".into(), n.to_string());
    metadata.insert("model_parameters".into(), to_json_text(model.params())?);
    metadata.insert(
        "controller".into(),
        to_json_text(&json!({ "kind": "external", "note": "pressures given by the caller" }))?,
    );
    metadata.insert(
        "scenario".into(),
        to_json_text(&json!({ "kind": "arrays", "state": state_source }))?,
    );
    metadata.insert("seed".into(), ring.seed.to_string());
    metadata.insert("rate_hz".into(), rate_hz.to_string());
    metadata.insert("occlusion_metric".into(), "radial: q / R0 per SPA".into());
    let inner = CoreTrajectory {
        lumen_radius_m: r0,
        spa_angles_rad: model.params().geometry.spa_angles_rad(),
        rate_hz,
        samples,
        events,
    };
    Ok(Trajectory {
        inner,
        metadata,
        attachments: ring.attachment.clone().into_iter().collect(),
    })
}

fn bool_rows(name: &str, obj: &Bound<'_, PyAny>, shape: [usize; 2]) -> Result<Vec<Vec<bool>>> {
    let py = obj.py();
    let numpy = py.import("numpy")?;
    let kwargs = PyDict::new(py);
    kwargs.set_item("dtype", numpy.getattr("bool_")?)?;
    let array = numpy
        .call_method("asarray", (obj,), Some(&kwargs))
        .map_err(|err| {
            input(format!(
                "{name}: expected an array of booleans ({})",
                err.value(py)
            ))
        })?;
    let array = array
        .downcast_into::<PyArrayDyn<bool>>()
        .map_err(|_| input(format!("{name}: expected an array of booleans")))?;
    let readonly = array.readonly();
    let view = readonly.as_array();
    if view.shape() != shape {
        return Err(input(format!(
            "{name}: expected shape {} (one row per sample, one column per SPA), got shape {}",
            shape_text(&shape),
            shape_text(view.shape())
        )));
    }
    let flat: Vec<bool> = view.iter().copied().collect();
    Ok(flat.chunks(shape[1]).map(<[bool]>::to_vec).collect())
}

/// The inverse of the median sample interval (Hz); 0 with a single sample.
fn median_rate_hz(times_secs: &[f64]) -> f64 {
    let mut intervals: Vec<f64> = times_secs.windows(2).map(|w| w[1] - w[0]).collect();
    if intervals.is_empty() {
        return 0.0;
    }
    intervals.sort_by(f64::total_cmp);
    1.0 / intervals[intervals.len() / 2]
}
