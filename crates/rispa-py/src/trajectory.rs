//! `rispa.Trajectory`: samples as numpy arrays, events, writing to MCAP.

use std::collections::BTreeMap;
use std::path::PathBuf;

use numpy::ndarray::Array1;
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList, PyString};
use rispa_core::analysis::summarize_trajectory;
use rispa_core::trajectory::{EventKind, Sample};
use rispa_core::units::{m_to_mm, pa_to_kpa};
use rispa_mcap::provenance::now_ns;
use rispa_mcap::{Attachment, TrajectoryFile};

use crate::convert::{rows_to_numpy, type_name, vector_to_numpy};
use crate::errors::{guarded, input, Result};

/// A trajectory: one row per sample at the output rate, plus events.
///
/// Made by the ``generate_*`` functions, :meth:`from_arrays` or
/// :meth:`Recording.to_trajectory`. Every array property returns a new
/// float64 numpy array (``clamped``: bool) with one row per sample and one
/// column per SPA; the unit is in the name (occlusion is a 0..1 ratio of the
/// relaxed lumen radius, ``q / R0``).
#[pyclass(module = "rispa._rispa", name = "Trajectory", frozen)]
#[derive(Debug, Clone)]
pub struct Trajectory {
    /// The samples, their provenance and attachments, as the file will hold them.
    pub file: TrajectoryFile,
}

impl Trajectory {
    fn n(&self) -> usize {
        self.file.trajectory.n_spas()
    }

    fn rows<'py>(
        &self,
        py: Python<'py>,
        get: impl Fn(&Sample) -> &[f64],
        scale: impl Fn(f64) -> f64,
    ) -> Bound<'py, PyArray2<f64>> {
        rows_to_numpy(
            py,
            &self.file.trajectory.samples,
            self.n(),
            |s| get(s),
            scale,
        )
    }

    /// The file to write: this one with the start time (now when None), extra
    /// metadata details and extra attachments.
    pub fn to_write(
        &self,
        py: Python<'_>,
        start_time_ns: Option<&Bound<'_, PyAny>>,
        metadata: Option<&Bound<'_, PyAny>>,
        attachments: Option<&Bound<'_, PyAny>>,
    ) -> Result<TrajectoryFile> {
        let mut file = self.file.clone();
        file.provenance.start_time_ns = start_time_arg(start_time_ns)?;
        merge_metadata(py, &mut file.provenance.details, metadata)?;
        file.attachments.extend(extra_attachments(attachments)?);
        Ok(file)
    }
}

/// A metadata value as text: strings as they are, anything else as JSON.
fn metadata_text(py: Python<'_>, key: &str, value: &Bound<'_, PyAny>) -> Result<String> {
    if let Ok(text) = value.downcast::<PyString>() {
        return Ok(text.to_cow()?.into_owned());
    }
    let json = py.import("json")?;
    let text = json.call_method1("dumps", (value,)).map_err(|err| {
        input(format!(
            "metadata[{key:?}]: a {} cannot be stored; give a string or a JSON-serializable value ({})",
            type_name(value),
            err.value(py)
        ))
    })?;
    Ok(text.extract()?)
}

/// Extra metadata entries from a dict, merged into `base`; reserved keys are refused.
pub fn merge_metadata(
    py: Python<'_>,
    base: &mut BTreeMap<String, String>,
    extra: Option<&Bound<'_, PyAny>>,
) -> Result<()> {
    let Some(extra) = extra.filter(|e| !e.is_none()) else {
        return Ok(());
    };
    let dict = extra.downcast::<PyDict>().map_err(|_| {
        input(format!(
            "metadata: expected a dict of strings, got {}",
            type_name(extra)
        ))
    })?;
    for (key, value) in dict.iter() {
        let key: String = key.extract().map_err(|_| {
            input(format!(
                "metadata: keys must be strings, got {}",
                type_name(&key)
            ))
        })?;
        if rispa_mcap::provenance::RESERVED_KEYS.contains(&key.as_str()) {
            return Err(input(format!(
                "metadata[{key:?}] is reserved: rispa writes it itself"
            )));
        }
        let text = metadata_text(py, &key, &value)?;
        base.insert(key, text);
    }
    Ok(())
}

/// Extra attachments from a list of (name, media_type, bytes) tuples.
pub fn extra_attachments(obj: Option<&Bound<'_, PyAny>>) -> Result<Vec<Attachment>> {
    let Some(obj) = obj.filter(|o| !o.is_none()) else {
        return Ok(Vec::new());
    };
    let bad = || input("attachments: expected a list of (name, media_type, bytes) tuples");
    let mut out = Vec::new();
    for item in obj.try_iter().map_err(|_| bad())? {
        let item = item?;
        let (name, media_type, data): (String, String, Bound<'_, PyAny>) =
            item.extract().map_err(|_| bad())?;
        let data: Vec<u8> = if let Ok(bytes) = data.downcast::<PyBytes>() {
            bytes.as_bytes().to_vec()
        } else if let Ok(text) = data.downcast::<PyString>() {
            text.to_cow()?.as_bytes().to_vec()
        } else {
            data.extract().map_err(|_| bad())?
        };
        out.push(Attachment::new(name, media_type, data));
    }
    Ok(out)
}

/// The `start_time_ns` argument: None (now) or nanoseconds since the Unix epoch.
pub fn start_time_arg(obj: Option<&Bound<'_, PyAny>>) -> Result<u64> {
    match obj.filter(|o| !o.is_none()) {
        None => Ok(now_ns()),
        Some(obj) => {
            if obj.is_instance_of::<pyo3::types::PyBool>() {
                return Err(input("start_time_ns: expected an integer, got a bool"));
            }
            obj.extract::<u64>().map_err(|_| {
                input(format!(
                    "start_time_ns: expected an integer number of nanoseconds since the Unix epoch (>= 0), got {}",
                    obj.repr().map(|r| r.to_string()).unwrap_or_default()
                ))
            })
        }
    }
}

/// Writes `file` to `target`: a path (str or os.PathLike) or a binary file
/// object (anything with ``write``); returns the path, or None for a file object.
pub fn write_file(
    py: Python<'_>,
    target: &Bound<'_, PyAny>,
    file: &TrajectoryFile,
) -> Result<Option<PathBuf>> {
    if !(target.is_instance_of::<PyString>() || target.hasattr("__fspath__")?)
        && target.hasattr("write")?
    {
        let bytes = py.detach(|| guarded(|| Ok(file.to_bytes()?)))?;
        target.call_method1("write", (PyBytes::new(py, &bytes),))?;
        return Ok(None);
    }
    let path = path_arg("path", target)?;
    Ok(Some(py.detach(|| guarded(|| Ok(file.write(&path)?)))?))
}

/// A path argument (str or os.PathLike).
pub fn path_arg(name: &str, obj: &Bound<'_, PyAny>) -> Result<PathBuf> {
    obj.extract::<PathBuf>().map_err(|_| {
        input(format!(
            "{name}: expected a str or os.PathLike, got {}",
            type_name(obj)
        ))
    })
}

pub fn kind_name(kind: EventKind) -> &'static str {
    kind.as_str()
}

#[pymethods]
impl Trajectory {
    /// Time of each sample since the start (s), shape (N,).
    #[getter]
    fn time_secs<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vector_to_numpy(
            py,
            self.file
                .trajectory
                .samples
                .iter()
                .map(|s| s.time_secs)
                .collect(),
        )
    }

    /// Desired occlusion ratio per SPA, shape (N, n).
    #[getter]
    fn reference_occlusion<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.rows(py, |s| &s.reference_occlusion, |v| v)
    }

    /// Desired radial inward displacement per SPA (mm), shape (N, n).
    #[getter]
    fn reference_displacement_mm<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.rows(py, |s| &s.reference_displacement_m, m_to_mm)
    }

    /// Pressure command per SPA after the clamp to the valve range (kPa), shape (N, n).
    #[getter]
    fn pressure_kpa<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.rows(py, |s| &s.pressure_pa, pa_to_kpa)
    }

    /// Whether each SPA's command was clamped at each sample, bool, shape (N, n).
    #[getter]
    fn clamped<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<bool>> {
        rows_to_numpy(
            py,
            &self.file.trajectory.samples,
            self.n(),
            |s| &s.clamped,
            |v| v,
        )
    }

    /// Radial inward displacement per SPA (mm), shape (N, n).
    #[getter]
    fn displacement_mm<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.rows(py, |s| &s.displacement_m, m_to_mm)
    }

    /// Radial inward velocity per SPA (mm/s), shape (N, n).
    #[getter]
    fn velocity_mm_s<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        // m/s to mm/s is the same factor as m to mm.
        self.rows(py, |s| &s.velocity_m_per_s, m_to_mm)
    }

    /// Occlusion ratio per SPA (q / R0), shape (N, n).
    #[getter]
    fn occlusion<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.rows(py, |s| &s.occlusion, |v| v)
    }

    /// Lumen-area occlusion 1 - A/A0 of the polygon through the tips, shape (N,);
    /// NaN for fewer than 3 SPAs.
    #[getter]
    fn area_occlusion<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        Array1::from_vec(self.file.trajectory.area_occlusion()).into_pyarray(py)
    }

    /// Events (start, stop, clamp, fault, vent) as dicts with ``time_secs``,
    /// ``kind``, ``spa`` (int or None) and ``message``.
    #[getter]
    fn events<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyList>> {
        let list = PyList::empty(py);
        for event in &self.file.trajectory.events {
            let dict = PyDict::new(py);
            dict.set_item("time_secs", event.time_secs)?;
            dict.set_item("kind", kind_name(event.kind))?;
            dict.set_item("spa", event.spa)?;
            dict.set_item("message", &event.message)?;
            list.append(dict)?;
        }
        Ok(list)
    }

    /// Number of SPAs n.
    #[getter]
    fn n_spas(&self) -> usize {
        self.n()
    }

    /// Output rate (Hz).
    #[getter]
    fn rate_hz(&self) -> f64 {
        self.file.trajectory.rate_hz
    }

    /// Time from the first to the last sample (s).
    #[getter]
    fn duration_secs(&self) -> f64 {
        self.file.trajectory.duration_secs()
    }

    /// Relaxed lumen radius R0 (mm).
    #[getter]
    fn lumen_radius_mm(&self) -> f64 {
        m_to_mm(self.file.trajectory.lumen_radius_m)
    }

    /// Angle of each SPA in the fixed frame (rad), shape (n,).
    #[getter]
    fn spa_angles_rad<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vector_to_numpy(py, self.file.trajectory.spa_angles_rad.clone())
    }

    /// The ``rispa`` metadata record written with the file (without the start time).
    #[getter]
    fn metadata(&self) -> Result<BTreeMap<String, String>> {
        let mut record = self.file.provenance.to_record()?;
        record.remove("start_time_ns");
        Ok(record)
    }

    /// Per-SPA summary: final occlusion and reference, settling time (2 % band,
    /// s, None if it never settles or the reference keeps moving), RMS
    /// tracking error and pressure range (kPa).
    ///
    /// Returns
    /// -------
    /// list of dict
    ///     One dict per SPA with ``spa``, ``final_occlusion``,
    ///     ``final_reference``, ``last_step_secs``, ``settling_time_secs``,
    ///     ``tracking_rms``, ``pressure_min_kpa``, ``pressure_max_kpa``.
    fn summary<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyAny>> {
        let summaries = guarded(|| Ok(summarize_trajectory(&self.file.trajectory)))?;
        crate::params::to_python(py, &summaries)
    }

    /// Writes the trajectory to an MCAP file.
    ///
    /// The file holds ``/rispa/reference``, ``/rispa/command``,
    /// ``/rispa/state``, ``/rispa/scene`` (Foxglove ``SceneUpdate``) and
    /// ``/rispa/log``, the ``rispa`` metadata record (tool version, model
    /// parameters, controller, scenario, seed, start time) and the input
    /// configuration as attachments. A write that fails midway still leaves
    /// a finished (shorter) file; bad input leaves none.
    ///
    /// Parameters
    /// ----------
    /// path : str, os.PathLike or binary file object
    ///     Output file (its directory must exist), or an open binary file to
    ///     write the bytes to.
    /// start_time_ns : int, optional
    ///     Time of the first sample (ns since the Unix epoch). Default: now.
    /// metadata : dict, optional
    ///     Extra entries of the ``rispa`` metadata record (values that are
    ///     not strings are stored as JSON).
    /// attachments : list of (str, str, bytes), optional
    ///     Extra files to attach: name, media type, content.
    ///
    /// Returns
    /// -------
    /// pathlib.Path or None
    ///     The file written (None for a file object).
    ///
    /// Raises
    /// ------
    /// MissingFileError
    ///     The directory does not exist.
    /// FileError
    ///     The file cannot be written.
    /// InvalidInputError
    ///     Bad metadata or attachments, or a path that is a directory, a
    ///     device or another writer's file.
    #[pyo3(signature = (path, *, start_time_ns=None, metadata=None, attachments=None))]
    fn write(
        &self,
        py: Python<'_>,
        path: &Bound<'_, PyAny>,
        start_time_ns: Option<&Bound<'_, PyAny>>,
        metadata: Option<&Bound<'_, PyAny>>,
        attachments: Option<&Bound<'_, PyAny>>,
    ) -> Result<Option<PathBuf>> {
        let file = self.to_write(py, start_time_ns, metadata, attachments)?;
        write_file(py, path, &file)
    }

    /// The MCAP file's bytes (what :meth:`write` would write, started now).
    ///
    /// Returns
    /// -------
    /// bytes
    fn to_bytes<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyBytes>> {
        let file = self.to_write(py, None, None, None)?;
        let bytes = py.detach(|| guarded(|| Ok(file.to_bytes()?)))?;
        Ok(PyBytes::new(py, &bytes))
    }

    /// Builds a trajectory from arrays, one row per sample.
    ///
    /// Parameters
    /// ----------
    /// time_secs : array_like
    ///     Strictly increasing sample times since the start (s), shape (N,).
    /// reference_occlusion : array_like
    ///     Desired occlusion ratio per SPA (0..1), shape (N, n).
    /// pressure_kpa : array_like
    ///     Pressure command per SPA (kPa), shape (N, n), inside the ring's
    ///     valve range (default -80..140 kPa).
    /// occlusion : array_like, optional
    ///     Occlusion ratio per SPA, shape (N, n). With neither ``occlusion``
    ///     nor ``displacement_mm`` the state is simulated: the model's
    ///     open-loop response to ``pressure_kpa`` held between samples (exact
    ///     zero-order hold), from rest at the first reference.
    /// displacement_mm : array_like, optional
    ///     Radial inward displacement per SPA (mm), shape (N, n); default
    ///     ``occlusion * R0``.
    /// velocity_mm_s : array_like, optional
    ///     Radial inward velocity (mm/s), shape (N, n); default the
    ///     simulated velocity, or central differences of the displacement.
    /// reference_displacement_mm : array_like, optional
    ///     Desired displacement (mm), shape (N, n); default
    ///     ``reference_occlusion * R0``.
    /// clamped : array_like of bool, optional
    ///     Clamp flags, shape (N, n); default all False.
    /// events : list of dict, optional
    ///     Each with ``time_secs``, ``kind`` (start, stop, clamp, fault,
    ///     vent), optional ``spa`` and ``message``. Default: a start and a
    ///     stop event.
    /// rate_hz : float, optional
    ///     Nominal output rate (Hz); default the inverse median interval.
    /// params : dict, str, os.PathLike or Ring, optional
    ///     The ring (radius, SPA angles, valve range, model), as for
    ///     :class:`Ring`; it must have n SPAs.
    /// seed : int, optional
    ///     Seed of the fabrication spread; default 0.
    ///
    /// Returns
    /// -------
    /// Trajectory
    ///
    /// Raises
    /// ------
    /// InvalidInputError
    ///     A shape that does not match (the message names the argument and
    ///     the expected shape), a non-finite value, a time that does not
    ///     increase, an occlusion outside 0..1 or a pressure outside the
    ///     valve range.
    #[staticmethod]
    #[pyo3(
        signature = (time_secs, reference_occlusion, pressure_kpa, **keywords),
        text_signature = "(time_secs, reference_occlusion, pressure_kpa, *, occlusion=None, displacement_mm=None, velocity_mm_s=None, reference_displacement_mm=None, clamped=None, events=None, rate_hz=None, params=None, seed=0)"
    )]
    fn from_arrays(
        py: Python<'_>,
        time_secs: &Bound<'_, PyAny>,
        reference_occlusion: &Bound<'_, PyAny>,
        pressure_kpa: &Bound<'_, PyAny>,
        keywords: Option<&Bound<'_, PyDict>>,
    ) -> Result<Trajectory> {
        guarded(|| {
            crate::arrays::from_arrays(
                py,
                crate::arrays::ArrayArgs {
                    time_secs,
                    reference_occlusion,
                    pressure_kpa,
                    keywords,
                },
                "rispa.Trajectory.from_arrays",
            )
            .map(|file| Trajectory { file })
        })
    }

    fn __len__(&self) -> usize {
        self.file.trajectory.samples.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "Trajectory(samples={}, n_spas={}, rate_hz={}, duration_secs={})",
            self.file.trajectory.samples.len(),
            self.n(),
            self.file.trajectory.rate_hz,
            self.file.trajectory.duration_secs()
        )
    }
}
