//! Trajectory files: `rispa.read` → `Recording`, `rispa.write`, `rispa.write_trajectory`.

use std::collections::BTreeMap;
use std::path::PathBuf;

use numpy::ndarray::{Array1, Array2};
use numpy::{Element, IntoPyArray};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList};
use rispa_core::units::m_to_mm;
use rispa_mcap::{parse_event_log_name, Recording as CoreRecording, Stamped};

use crate::arrays::{from_arrays, ArrayArgs};
use crate::errors::{guarded, Error, Result};
use crate::trajectory::{path_arg, write_file, Trajectory};

/// A trajectory file read back: numpy arrays per topic, metadata, attachments.
///
/// Each topic property (:attr:`reference`, :attr:`command`, :attr:`state`,
/// :attr:`truth`, :attr:`sensors`) is a dict of numpy arrays with one row
/// per message: ``time_secs`` (s since :attr:`start_time_ns`, shape (N,)),
/// ``timestamp_ns`` (ns since the Unix epoch, uint64, shape (N,)), one
/// (N, n) array per field of the message (``occlusion``, ``displacement_mm``,
/// ``velocity_mm_s``, ``pressure_kpa``, ``clamped``, ``counts``, ``valid``)
/// and, in rig recordings, ``repeat`` (int64, shape (N,), -1 where a message
/// has none) and ``phase`` (str: ``"rest"``, ``"settle"``, ``"trajectory"`` or ``"release"``,
/// ``""`` where a message has none). A topic the file lacks gives arrays with
/// no rows.
#[pyclass(module = "rispa._rispa", name = "Recording", frozen)]
#[derive(Debug, Clone)]
pub struct Recording {
    inner: CoreRecording,
}

fn invalid_file(recording: &CoreRecording, why: String) -> Error {
    Error::Mcap(rispa_mcap::Error::NotRispa {
        path: recording.path.clone(),
        why,
    })
}

/// One topic's dict of arrays, filled a field at a time.
struct Columns<'a, 'py, M> {
    recording: &'a Recording,
    topic: &'a str,
    messages: &'a [Stamped<M>],
    dict: Bound<'py, PyDict>,
}

impl<M> Columns<'_, '_, M> {
    /// Adds `field`: its (N, n) array, one row per message.
    fn put<T: Element + Copy>(&self, field: &str, get: impl Fn(&M) -> &[T]) -> Result<()> {
        let rows = self
            .recording
            .rows(self.dict.py(), self.topic, field, self.messages, get)?;
        self.dict.set_item(field, rows)?;
        Ok(())
    }
}

impl Recording {
    fn n(&self) -> usize {
        self.inner.n_spas.unwrap_or(0)
    }

    /// An (N, n) array of one field of every message.
    fn rows<'py, M, T: Element + Copy>(
        &self,
        py: Python<'py>,
        topic: &str,
        field: &str,
        messages: &[Stamped<M>],
        get: impl Fn(&M) -> &[T],
    ) -> Result<Bound<'py, PyAny>> {
        let n = messages
            .first()
            .map(|m| get(&m.data).len())
            .unwrap_or(self.n());
        if let Some(k) = messages.iter().position(|m| get(&m.data).len() != n) {
            return Err(invalid_file(
                &self.inner,
                format!(
                    "{topic} message {k}: {field} has {} values, the first message {n}",
                    get(&messages[k].data).len()
                ),
            ));
        }
        Ok(
            Array2::from_shape_fn((messages.len(), n), |(k, i)| get(&messages[k].data)[i])
                .into_pyarray(py)
                .into_any(),
        )
    }

    /// The dict of `topic` with the columns every topic shares (time_secs,
    /// timestamp_ns and, if any message has them, repeat and phase); each
    /// field is added with [`Columns::put`].
    fn columns<'a, 'py, M>(
        &'a self,
        py: Python<'py>,
        topic: &'a str,
        messages: &'a [Stamped<M>],
        tag: impl Fn(&M) -> (Option<u32>, Option<rispa_mcap::Phase>),
    ) -> Result<Columns<'a, 'py, M>> {
        Ok(Columns {
            recording: self,
            topic,
            messages,
            dict: self.base(py, messages, tag)?,
        })
    }

    /// The columns every topic dict shares: time_secs, timestamp_ns and (if any) repeat.
    fn base<'py, M>(
        &self,
        py: Python<'py>,
        messages: &[Stamped<M>],
        tag: impl Fn(&M) -> (Option<u32>, Option<rispa_mcap::Phase>),
    ) -> Result<Bound<'py, PyDict>> {
        let dict = PyDict::new(py);
        let times: Vec<f64> = self.inner.times_secs(messages);
        dict.set_item("time_secs", Array1::from_vec(times).into_pyarray(py))?;
        let stamps: Vec<u64> = messages.iter().map(|m| m.timestamp.to_nanos()).collect();
        dict.set_item("timestamp_ns", Array1::from_vec(stamps).into_pyarray(py))?;
        if messages.iter().any(|m| tag(&m.data).0.is_some()) {
            let repeats: Vec<i64> = messages
                .iter()
                .map(|m| tag(&m.data).0.map_or(-1, i64::from))
                .collect();
            dict.set_item("repeat", Array1::from_vec(repeats).into_pyarray(py))?;
        }
        if messages.iter().any(|m| tag(&m.data).1.is_some()) {
            let phases: Vec<&str> = messages
                .iter()
                .map(|m| tag(&m.data).1.map_or("", |p| p.name()))
                .collect();
            let numpy = py.import("numpy")?;
            dict.set_item("phase", numpy.call_method1("array", (phases,))?)?;
        }
        Ok(dict)
    }

    fn state_dict<'py>(
        &self,
        py: Python<'py>,
        topic: &str,
        messages: &[Stamped<rispa_mcap::State>],
    ) -> Result<Bound<'py, PyDict>> {
        let columns = self.columns(py, topic, messages, |m| (m.repeat, m.phase))?;
        columns.put("occlusion", |m| &m.occlusion)?;
        columns.put("displacement_mm", |m| &m.displacement_mm)?;
        columns.put("velocity_mm_s", |m| &m.velocity_mm_s)?;
        columns.put("pressure_kpa", |m| &m.pressure_kpa)?;
        columns.put("clamped", |m| &m.clamped)?;
        Ok(columns.dict)
    }
}

impl Recording {
    /// A dict holding `time_secs`, the seconds from the recording's start to `timestamp`.
    fn stamped_dict<'py>(
        &self,
        py: Python<'py>,
        timestamp: rispa_mcap::Timestamp,
    ) -> Result<Bound<'py, PyDict>> {
        let stamped = Stamped {
            timestamp,
            data: (),
        };
        let dict = PyDict::new(py);
        dict.set_item(
            "time_secs",
            stamped.time_secs_since(self.inner.start_time_ns),
        )?;
        Ok(dict)
    }
}

#[pymethods]
impl Recording {
    /// The file read.
    #[getter]
    fn path(&self) -> PathBuf {
        self.inner.path.clone()
    }

    /// Every metadata record: record name (``rispa``, ``rispa.ring``, ...) → dict of strings.
    #[getter]
    fn metadata(&self) -> BTreeMap<String, BTreeMap<String, String>> {
        self.inner.metadata.clone()
    }

    /// Attachments as dicts with ``name``, ``media_type``, ``log_time_ns`` and ``data`` (bytes).
    #[getter]
    fn attachments<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyList>> {
        let list = PyList::empty(py);
        for attachment in &self.inner.attachments {
            let dict = PyDict::new(py);
            dict.set_item("name", &attachment.name)?;
            dict.set_item("media_type", &attachment.media_type)?;
            dict.set_item("log_time_ns", attachment.log_time_ns)?;
            dict.set_item("data", PyBytes::new(py, &attachment.data))?;
            list.append(dict)?;
        }
        Ok(list)
    }

    /// Message count per topic (every channel of the file, foreign ones too).
    #[getter]
    fn topic_counts(&self) -> BTreeMap<String, u64> {
        self.inner.topic_counts.clone()
    }

    /// Time zero of the file (ns since the Unix epoch).
    #[getter]
    fn start_time_ns(&self) -> u64 {
        self.inner.start_time_ns
    }

    /// Log time of the earliest message (ns since the Unix epoch), None for an empty file.
    #[getter]
    fn message_start_time_ns(&self) -> Option<u64> {
        self.inner.message_start_time_ns
    }

    /// Log time of the latest message (ns since the Unix epoch), None for an empty file.
    #[getter]
    fn message_end_time_ns(&self) -> Option<u64> {
        self.inner.message_end_time_ns
    }

    /// Time from the first to the last message (s).
    #[getter]
    fn duration_secs(&self) -> f64 {
        self.inner.duration_secs()
    }

    /// SPA count n shared by every array of the file (None if no message says).
    #[getter]
    fn n_spas(&self) -> Option<usize> {
        self.inner.n_spas
    }

    /// Relaxed lumen radius R0 from the ``rispa.ring`` record (mm), or None.
    #[getter]
    fn lumen_radius_mm(&self) -> Option<f64> {
        self.inner.ring.as_ref().map(|r| m_to_mm(r.lumen_radius_m))
    }

    /// SPA angles from the ``rispa.ring`` record (rad), or None.
    #[getter]
    fn spa_angles_rad<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyAny>> {
        self.inner.ring.as_ref().map(|r| {
            Array1::from_vec(r.spa_angles_rad.clone())
                .into_pyarray(py)
                .into_any()
        })
    }

    /// Number of ``/rispa/scene`` messages (they are not decoded).
    #[getter]
    fn scene_count(&self) -> u64 {
        self.inner.scene_count
    }

    /// Whether the file had a summary section (indexes).
    #[getter]
    fn has_summary(&self) -> bool {
        self.inner.has_summary
    }

    /// The distinct ``repeat`` indices in the file, sorted (empty for generated files).
    #[getter]
    fn repeats(&self) -> Vec<u32> {
        self.inner.repeats()
    }

    /// ``/rispa/reference``: ``time_secs``, ``timestamp_ns``, ``occlusion``, ``displacement_mm``.
    #[getter]
    fn reference<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyDict>> {
        let messages = &self.inner.reference;
        let topic = "/rispa/reference";
        let columns = self.columns(py, topic, messages, |m| (m.repeat, m.phase))?;
        columns.put("occlusion", |m| &m.occlusion)?;
        columns.put("displacement_mm", |m| &m.displacement_mm)?;
        Ok(columns.dict)
    }

    /// ``/rispa/command``: ``time_secs``, ``timestamp_ns``, ``pressure_kpa``.
    #[getter]
    fn command<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyDict>> {
        let messages = &self.inner.command;
        let columns = self.columns(py, "/rispa/command", messages, |m| (m.repeat, m.phase))?;
        columns.put("pressure_kpa", |m| &m.pressure_kpa)?;
        Ok(columns.dict)
    }

    /// ``/rispa/state``: ``time_secs``, ``timestamp_ns``, ``occlusion``,
    /// ``displacement_mm``, ``velocity_mm_s``, ``pressure_kpa`` (applied), ``clamped``.
    #[getter]
    fn state<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyDict>> {
        self.state_dict(py, "/rispa/state", &self.inner.state)
    }

    /// ``/rispa/truth`` (mock-rig ground truth): the fields of :attr:`state`.
    #[getter]
    fn truth<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyDict>> {
        self.state_dict(py, "/rispa/truth", &self.inner.truth)
    }

    /// ``/rispa/sensors``: ``time_secs``, ``timestamp_ns``, ``counts`` (uint32),
    /// ``occlusion`` (calibrated), ``pressure_kpa`` (valve feedback), ``valid`` (bool).
    #[getter]
    fn sensors<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyDict>> {
        let messages = &self.inner.sensors;
        let topic = "/rispa/sensors";
        let columns = self.columns(py, topic, messages, |m| (m.repeat, m.phase))?;
        columns.put("counts", |m| &m.counts)?;
        columns.put("occlusion", |m| &m.occlusion)?;
        columns.put("pressure_kpa", |m| &m.pressure_kpa)?;
        // Absent `valid` means every reading was valid.
        let n = messages
            .first()
            .map(|m| m.data.counts.len())
            .unwrap_or(self.n());
        let valid = Array2::from_shape_fn((messages.len(), n), |(k, i)| {
            messages[k]
                .data
                .valid
                .as_ref()
                .and_then(|v| v.get(i).copied())
                .unwrap_or(true)
        });
        columns.dict.set_item("valid", valid.into_pyarray(py))?;
        Ok(columns.dict)
    }

    /// ``/rispa/log`` lines as dicts: ``time_secs``, ``timestamp_ns``,
    /// ``level`` (0 unknown, 1 debug, 2 info, 3 warning, 4 error, 5 fatal),
    /// ``name``, ``message``, ``file``, ``line``.
    #[getter]
    fn log<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyList>> {
        let list = PyList::empty(py);
        for line in &self.inner.log {
            let dict = self.stamped_dict(py, line.timestamp)?;
            dict.set_item("timestamp_ns", line.timestamp.to_nanos())?;
            dict.set_item("level", u8::from(line.level))?;
            dict.set_item("name", &line.name)?;
            dict.set_item("message", &line.message)?;
            dict.set_item("file", &line.file)?;
            dict.set_item("line", line.line)?;
            list.append(dict)?;
        }
        Ok(list)
    }

    /// The log lines that are rispa events, as :attr:`Trajectory.events` gives them.
    #[getter]
    fn events<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyList>> {
        let list = PyList::empty(py);
        for line in &self.inner.log {
            if let Some((kind, spa)) = parse_event_log_name(&line.name) {
                let dict = self.stamped_dict(py, line.timestamp)?;
                dict.set_item("kind", crate::trajectory::kind_name(kind))?;
                dict.set_item("spa", spa)?;
                dict.set_item("message", &line.message)?;
                list.append(dict)?;
            }
        }
        Ok(list)
    }

    /// Rebuilds the :class:`Trajectory` of a file written by rispa.
    ///
    /// Returns
    /// -------
    /// Trajectory
    ///     With the file's ``rispa`` metadata and attachments, so that
    ///     :meth:`Trajectory.write` copies the file.
    ///
    /// Raises
    /// ------
    /// InvalidFileError
    ///     A file whose reference, command and state messages do not pair
    ///     up into samples (e.g. a rig recording), or without ring geometry.
    fn to_trajectory(&self) -> Result<Trajectory> {
        let file = guarded(|| Ok(self.inner.to_trajectory_file()?))?;
        Ok(Trajectory { file })
    }

    fn __repr__(&self) -> String {
        format!(
            "Recording(path={:?}, n_spas={:?}, duration_secs={}, topics={:?})",
            self.inner.path.display().to_string(),
            self.inner.n_spas,
            self.inner.duration_secs(),
            self.inner.topic_counts
        )
    }
}

/// Reads a rispa trajectory file (MCAP).
///
/// Parameters
/// ----------
/// source : str, os.PathLike, bytes or binary file object
///     The file: its path, its bytes, or an open binary file (anything with ``read``).
///
/// Returns
/// -------
/// Recording
///     Numpy arrays per topic, one row per message, plus metadata,
///     attachments and message counts.
///
/// Raises
/// ------
/// MissingFileError
///     The file does not exist (also ``FileNotFoundError`` and ``ValueError``).
/// FileError
///     The file cannot be read.
/// InvalidFileError
///     Not an MCAP file, not a rispa trajectory, truncated or corrupt (also
///     ``ValueError``).
///
/// Examples
/// --------
/// >>> import rispa, tempfile, os
/// >>> path = os.path.join(tempfile.mkdtemp(), "sym80.mcap")
/// >>> _ = rispa.generate_symmetric(0.8, duration_secs=1).write(path)
/// >>> rispa.read(path).state["occlusion"].shape
/// (21, 5)
/// >>> rispa.read(open(path, "rb").read()).state["occlusion"].shape
/// (21, 5)
#[pyfunction]
#[pyo3(signature = (source))]
pub fn read(py: Python<'_>, source: &Bound<'_, PyAny>) -> Result<Recording> {
    let bytes: Option<Vec<u8>> = if let Ok(bytes) = source.downcast::<PyBytes>() {
        Some(bytes.as_bytes().to_vec())
    } else if source.is_instance_of::<pyo3::types::PyByteArray>()
        || source.is_instance_of::<pyo3::types::PyMemoryView>()
    {
        Some(
            source
                .call_method0("__bytes__")
                .or_else(|_| py.get_type::<PyBytes>().call1((source,)))?
                .extract()?,
        )
    } else if !(source.is_instance_of::<pyo3::types::PyString>() || source.hasattr("__fspath__")?)
        && source.hasattr("read")?
    {
        let data = source.call_method0("read")?;
        Some(data.extract().map_err(|_| {
            crate::errors::input(
                "source: its read() returned text; open the file in binary mode (\"rb\")",
            )
        })?)
    } else {
        None
    };
    let inner = match bytes {
        Some(bytes) => py.detach(|| guarded(|| Ok(rispa_mcap::read_bytes("<bytes>", &bytes)?)))?,
        None => {
            let path = path_arg("source", source)?;
            py.detach(|| guarded(|| Ok(rispa_mcap::read(&path)?)))?
        }
    };
    Ok(Recording { inner })
}

/// Writes a :class:`Trajectory` to an MCAP file (same as ``trajectory.write(path, ...)``).
///
/// Parameters
/// ----------
/// path : str, os.PathLike or binary file object
///     Output file; its directory must exist.
/// trajectory : Trajectory
///     What to write.
/// start_time_ns : int, optional
///     Time of the first sample (ns since the Unix epoch). Default: now.
/// metadata : dict, optional
///     Extra entries of the ``rispa`` metadata record.
/// attachments : list of (str, str, bytes), optional
///     Extra files to attach: name, media type, content.
///
/// Returns
/// -------
/// pathlib.Path or None
///     The file written (None for a file object).
#[pyfunction]
#[pyo3(signature = (path, trajectory, *, start_time_ns=None, metadata=None, attachments=None))]
pub fn write(
    py: Python<'_>,
    path: &Bound<'_, PyAny>,
    trajectory: &Bound<'_, PyAny>,
    start_time_ns: Option<&Bound<'_, PyAny>>,
    metadata: Option<&Bound<'_, PyAny>>,
    attachments: Option<&Bound<'_, PyAny>>,
) -> Result<Option<PathBuf>> {
    let trajectory = trajectory.downcast::<Trajectory>().map_err(|_| {
        crate::errors::input(format!(
            "trajectory: expected a rispa.Trajectory, got {}; use rispa.write_trajectory for arrays",
            crate::convert::type_name(trajectory)
        ))
    })?;
    let file = trajectory
        .get()
        .to_write(py, start_time_ns, metadata, attachments)?;
    write_file(py, path, &file)
}

/// Writes a trajectory given as arrays to an MCAP file.
///
/// Equivalent to ``Trajectory.from_arrays(...).write(path, ...)``; see
/// :meth:`Trajectory.from_arrays` for the arrays and their defaults (with
/// neither ``occlusion`` nor ``displacement_mm`` the state is the model's
/// open-loop response to ``pressure_kpa``).
///
/// Parameters
/// ----------
/// path : str or os.PathLike
///     Output file; its directory must exist.
/// time_secs : array_like
///     Sample times (s), shape (N,), strictly increasing, from 0 or later.
/// reference_occlusion : array_like
///     Desired occlusion ratio per SPA, shape (N, n).
/// pressure_kpa : array_like
///     Pressure command per SPA (kPa), shape (N, n), inside the valve range.
/// occlusion, displacement_mm, velocity_mm_s, reference_displacement_mm, clamped, events, rate_hz, params, seed
///     As for :meth:`Trajectory.from_arrays`.
/// start_time_ns, metadata, attachments
///     As for :meth:`Trajectory.write`.
///
/// Returns
/// -------
/// pathlib.Path
///     The file written.
///
/// Raises
/// ------
/// InvalidInputError
///     A shape that does not match or a value out of range (named); no file is written.
/// MissingFileError
///     The directory does not exist.
#[pyfunction]
#[pyo3(
    signature = (path, time_secs, reference_occlusion, pressure_kpa, *, start_time_ns=None, metadata=None, attachments=None, **keywords),
    text_signature = "(path, time_secs, reference_occlusion, pressure_kpa, *, occlusion=None, displacement_mm=None, velocity_mm_s=None, reference_displacement_mm=None, clamped=None, events=None, rate_hz=None, params=None, seed=0, start_time_ns=None, metadata=None, attachments=None)"
)]
#[allow(clippy::too_many_arguments)]
pub fn write_trajectory(
    py: Python<'_>,
    path: &Bound<'_, PyAny>,
    time_secs: &Bound<'_, PyAny>,
    reference_occlusion: &Bound<'_, PyAny>,
    pressure_kpa: &Bound<'_, PyAny>,
    start_time_ns: Option<&Bound<'_, PyAny>>,
    metadata: Option<&Bound<'_, PyAny>>,
    attachments: Option<&Bound<'_, PyAny>>,
    keywords: Option<&Bound<'_, PyDict>>,
) -> Result<Option<PathBuf>> {
    let trajectory = guarded(|| {
        from_arrays(
            py,
            ArrayArgs {
                time_secs,
                reference_occlusion,
                pressure_kpa,
                keywords,
            },
            "rispa.write_trajectory",
        )
        .map(|file| Trajectory { file })
    })?;
    let file = trajectory.to_write(py, start_time_ns, metadata, attachments)?;
    write_file(py, path, &file)
}

/// Restores a recording cut short (as ``rispa recover``).
///
/// A run killed by SIGKILL or a power loss leaves ``NAME.mcap.partial``
/// (or a file without its end); every chunk it flushed (at least one per
/// second of recording) is still there. This reads it record by record up
/// to the first cut or damaged one and writes what it found as a new,
/// finished file that :func:`read` opens.
///
/// Parameters
/// ----------
/// broken_path : str or os.PathLike
///     The cut recording.
/// output_path : str or os.PathLike
///     The file to write (refused if it is a directory, a device or locked
///     by another writer; nothing is left behind on failure).
///
/// Returns
/// -------
/// dict
///     ``path``, ``messages``, ``metadata`` and ``attachments`` restored,
///     ``last_log_time_ns`` (what came after it is lost), ``was_complete``
///     (the file had its footer), ``stopped_because`` (why reading stopped,
///     or None); what ``rispa recover --json`` prints.
///
/// Raises
/// ------
/// MissingFileError
///     ``broken_path`` does not exist.
/// InvalidFileError
///     It holds not even the MCAP start, or no message.
#[pyfunction]
#[pyo3(signature = (broken_path, output_path))]
pub fn recover<'py>(
    py: Python<'py>,
    broken_path: &Bound<'py, PyAny>,
    output_path: &Bound<'py, PyAny>,
) -> Result<Bound<'py, PyAny>> {
    let broken = path_arg("broken_path", broken_path)?;
    let output = path_arg("output_path", output_path)?;
    let request = rispa_ops::Recover { broken, output };
    let mut context = rispa_ops::Context::new(rispa_mcap::Invocation::python("rispa.recover"));
    let report = py.detach(|| guarded(|| Ok(rispa_ops::Step::run(&request, &mut context)?)))?;
    crate::params::to_python(py, &report)
}
