//! Writing trajectory files: [`TrajectoryWriter`] and [`write_trajectory`].

use std::collections::{BTreeMap, BTreeSet};
use std::io::{Seek, Write};
use std::path::{Path, PathBuf};

use mcap::records::MessageHeader;
use mcap::write::PrivateRecordOptions;
use mcap::{Attachment, Compression, WriteOptions};
use rispa_core::trajectory::{Event, EventKind, Sample, Trajectory};
use rispa_core::units::{m_to_mm, pa_to_kpa, secs_to_nanos, NANOS_PER_SEC};
use serde::Serialize;

use crate::copies;
use crate::error::{Error, Result};
use crate::foxglove::{Log, LogLevel, SceneUpdate, Timestamp};
use crate::messages::{Body, Checker, Command, Reference, Sensors, State, StateTopic, Topic};
use crate::output::{FileOutput, Output, Stream};
use crate::provenance::{Attachment as FileAttachment, Provenance};
use crate::scene::{rig_scene, ring_scene, RingGeometry};
use crate::schema::schema_bytes;
use crate::tee::Tee;

/// Name of the metadata record that describes the run (tool version, model,
/// controller, scenario, seed, start time).
pub const RISPA_METADATA: &str = "rispa";
/// Name of the metadata record that describes the ring geometry (see [`TrajectoryWriter::set_ring`]).
pub const RING_METADATA: &str = "rispa.ring";
/// Key of the start time in the `rispa` record (ns since the Unix epoch, decimal).
pub const START_TIME_KEY: &str = "start_time_ns";
/// Key of the file format version in the `rispa` record.
pub const FORMAT_VERSION_KEY: &str = "format_version";
/// The file format version this crate writes.
pub const FORMAT_VERSION: &str = "1";

pub use crate::output::{partial_path, PARTIAL_SUFFIX};

/// zstd's fastest level: JSON of floats compresses well at any level, and
/// level 1 keeps writing a large ring's trajectory well under its simulation
/// budget (level 3, the default, doubled the time of a 1000-SPA file).
const ZSTD_LEVEL: u32 = 1;

/// The message bytes after which the writer ends a chunk (uncompressed):
/// the `mcap` crate's own default, which bounds the writer's memory.
const CHUNK_TARGET_BYTES: u64 = 1 << 20;

/// The MCAP message encoding of every rispa channel.
pub const MESSAGE_ENCODING: &str = "json";
/// The MCAP schema encoding of every rispa schema.
pub const SCHEMA_ENCODING: &str = "jsonschema";

/// Writes one rispa trajectory file (MCAP, JSON messages, chunked, zstd, all indexes).
///
/// [`TrajectoryWriter::create`] writes to a file: the bytes go to a locked
/// temporary beside the target and are renamed over it when the file is
/// finished (see [`crate::output`] for which targets are allowed).
/// [`TrajectoryWriter::to_stream`] writes to any `Write + Seek` instead. The
/// file is finished by [`TrajectoryWriter::finish`] or, if the writer is
/// dropped without it (an error path, a panic unwinding), by `Drop`: a
/// stopped writer still leaves a valid file, with its summary. Only a hard
/// kill leaves the temporary behind (see `rispa recover`).
/// [`TrajectoryWriter::discard`] removes the file instead.
///
/// Message times are seconds since `start_time_ns`; the MCAP `log_time` and
/// `publish_time` and the JSON `timestamp` are that instant in nanoseconds
/// since the Unix epoch. Messages on all topics must come in non-decreasing
/// time. Every array in the file has the same length `n` (the SPA count), set
/// by the first message or by [`TrajectoryWriter::set_ring`].
///
/// # Examples
/// ```
/// use rispa_mcap::{Command, TrajectoryWriter};
/// let dir = tempfile::tempdir()?;
/// let path = dir.path().join("run.mcap");
/// let mut writer = TrajectoryWriter::create(&path, 1_700_000_000_000_000_000)?;
/// writer.write_command(0.0, &Command { pressure_kpa: vec![10.0, 20.0], ..Command::default() })?;
/// writer.write_command(0.05, &Command { pressure_kpa: vec![12.0, 21.0], ..Command::default() })?;
/// assert_eq!(writer.finish()?, path);
/// let recording = rispa_mcap::read(&path)?;
/// assert_eq!(recording.command.len(), 2);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub struct TrajectoryWriter<O: Output = FileOutput> {
    /// `None` once finished or discarded.
    inner: Option<Inner<O>>,
}

struct Inner<O: Output> {
    mcap: mcap::Writer<O>,
    /// The output's name, for messages.
    path: PathBuf,
    /// The temporary a file output fills.
    temporary: Option<PathBuf>,
    /// A handle to push the file to the disk, and when that was last done.
    sync: Option<(std::fs::File, std::time::Instant)>,
    start_time_ns: u64,
    last_time_ns: Option<u64>,
    n_spas: Option<usize>,
    channels: [Option<u16>; Topic::ALL.len()],
    sequences: [u32; Topic::ALL.len()],
    metadata_names: BTreeSet<String>,
    /// The schema and channel records of every channel registered, as
    /// each later chunk starts with them (see [`crate::copies`]).
    copies: Vec<u8>,
    /// The schemas already in `copies`.
    copied_schemas: BTreeSet<u16>,
    /// Whether a chunk is open that already holds the copies (or is the
    /// first): `false` once anything ended the chunk.
    chunk_has_copies: bool,
    /// Message bytes in the open chunk.
    chunk_bytes: u64,
    /// Where each message written also goes (see [`TrajectoryWriter::set_tee`]).
    tee: Option<Box<dyn Tee>>,
}

/// The same instant in the two forms a message carries.
#[derive(Clone, Copy)]
struct Instant {
    log_time_ns: u64,
    timestamp: Timestamp,
}

/// A body with its timestamp beside its fields, as [`crate::Stamped`] reads it back.
#[derive(Serialize)]
struct StampedRef<'a, T: Serialize> {
    timestamp: Timestamp,
    #[serde(flatten)]
    data: &'a T,
}

impl TrajectoryWriter<FileOutput> {
    /// Starts a trajectory file that will be at `path` once finished.
    ///
    /// `start_time_ns` is the time zero of the messages (ns since the Unix
    /// epoch); it is also stored in the `rispa` metadata record. The
    /// `/rispa/command` channel is registered at once, so even a file with no
    /// message reads back as a rispa trajectory.
    ///
    /// # Errors
    /// [`Error::InvalidInput`] if `path` names no file, is a directory or a
    /// special file, or another writer is writing it; [`Error::Io`] if the
    /// temporary cannot be created (e.g. the directory does not exist);
    /// [`Error::Mcap`] if the header cannot be written.
    pub fn create(path: impl AsRef<Path>, start_time_ns: u64) -> Result<Self> {
        Self::with_output(FileOutput::create(path)?, start_time_ns)
    }
}

impl<W: Write + Seek> TrajectoryWriter<Stream<W>> {
    /// Starts a trajectory in `stream` (a `Cursor<Vec<u8>>`, an open file);
    /// `name` stands for it in errors. [`TrajectoryWriter::finish`] hands the
    /// stream back.
    ///
    /// # Errors
    /// [`Error::Mcap`] if the header cannot be written.
    pub fn to_stream(stream: W, name: impl Into<PathBuf>, start_time_ns: u64) -> Result<Self> {
        Self::with_output(Stream::new(stream, name), start_time_ns)
    }
}

impl<O: Output> TrajectoryWriter<O> {
    /// Starts a trajectory in `output`.
    ///
    /// # Errors
    /// [`Error::Mcap`] if the header cannot be written (the output is abandoned).
    pub fn with_output(output: O, start_time_ns: u64) -> Result<Self> {
        let path = output.name().to_path_buf();
        let temporary = output.temporary().map(Path::to_path_buf);
        let sync = output
            .sync_handle()
            .map(|file| (file, std::time::Instant::now()));
        let options = WriteOptions::new()
            .compression(Some(Compression::Zstd))
            .compression_level(ZSTD_LEVEL)
            .use_chunks(true)
            // Chunks end where this writer ends them (see `CHUNK_TARGET_BYTES`),
            // so each can start with the channel copies.
            .chunk_size(None)
            .compression_threads(0)
            .library(format!(
                "rispa-mcap/{} ({})",
                env!("CARGO_PKG_VERSION"),
                mcap::LIBRARY_IDENTIFIER
            ))
            .emit_statistics(true)
            .emit_summary_offsets(true)
            .emit_message_indexes(true)
            .emit_chunk_indexes(true)
            .emit_attachment_indexes(true)
            .emit_metadata_indexes(true)
            .repeat_channels(true)
            .repeat_schemas(true);
        let mcap = options.create(output).map_err(|e| Error::mcap(&path, e))?;
        let mut writer = Self {
            inner: Some(Inner {
                mcap,
                path,
                temporary,
                sync,
                start_time_ns,
                last_time_ns: None,
                n_spas: None,
                channels: [None; Topic::ALL.len()],
                sequences: [0; Topic::ALL.len()],
                metadata_names: BTreeSet::new(),
                copies: Vec::new(),
                copied_schemas: BTreeSet::new(),
                chunk_has_copies: true,
                chunk_bytes: 0,
                tee: None,
            }),
        };
        writer.inner()?.channel(Topic::Command)?;
        Ok(writer)
    }

    fn inner(&mut self) -> Result<&mut Inner<O>> {
        // Only `finish` and `discard` take `inner`, and both consume `self`.
        self.inner.as_mut().ok_or_else(|| Error::InvalidInput {
            what: "a finished writer".into(),
            why: "it cannot be written to".into(),
        })
    }

    /// The path the finished file will have.
    pub fn path(&self) -> Option<&Path> {
        self.inner.as_ref().map(|inner| inner.path.as_path())
    }

    /// Time zero of the messages (ns since the Unix epoch).
    pub fn start_time_ns(&self) -> Option<u64> {
        self.inner.as_ref().map(|inner| inner.start_time_ns)
    }

    /// The SPA count `n` of the file, once a message or the ring has set it.
    pub fn n_spas(&self) -> Option<usize> {
        self.inner.as_ref().and_then(|inner| inner.n_spas)
    }

    /// Sends every message written from now on also to `tee` (a live view),
    /// or to none; the tee set before, if any, is dropped.
    ///
    /// The tee gets each message once it is in the file, with the same JSON
    /// bytes and log time (see [`Tee`]); it cannot make a write fail.
    pub fn set_tee(&mut self, tee: Option<Box<dyn Tee>>) {
        // `inner` is `None` only inside `finish`, `discard` and `Drop`, which
        // consume the writer: there is nothing to send then.
        if let Some(inner) = self.inner.as_mut() {
            inner.tee = tee;
        }
    }

    /// Writes the desired occlusion and displacement at `time_secs` after the start.
    ///
    /// # Errors
    /// [`Error::InvalidTime`], [`Error::TimeWentBack`],
    /// [`Error::DimensionMismatch`], [`Error::NotFinite`], or a write error
    /// ([`Error::Mcap`], [`Error::Json`]). Nothing is written on error.
    pub fn write_reference(&mut self, time_secs: f64, reference: &Reference) -> Result<()> {
        self.inner()?
            .write_body(Topic::Reference, time_secs, reference)
    }

    /// Writes the pressure command at `time_secs` after the start.
    ///
    /// # Errors
    /// As [`TrajectoryWriter::write_reference`].
    pub fn write_command(&mut self, time_secs: f64, command: &Command) -> Result<()> {
        self.inner()?.write_body(Topic::Command, time_secs, command)
    }

    /// Writes a state on `/rispa/state` or `/rispa/truth` at `time_secs` after the start.
    ///
    /// # Errors
    /// As [`TrajectoryWriter::write_reference`].
    pub fn write_state(&mut self, topic: StateTopic, time_secs: f64, state: &State) -> Result<()> {
        self.inner()?.write_body(topic.topic(), time_secs, state)
    }

    /// Writes the sensor readings at `time_secs` after the start.
    ///
    /// # Errors
    /// As [`TrajectoryWriter::write_reference`].
    pub fn write_sensors(&mut self, time_secs: f64, sensors: &Sensors) -> Result<()> {
        self.inner()?.write_body(Topic::Sensors, time_secs, sensors)
    }

    /// Writes the ring drawn with tip displacements `displacement_m` (m) at `time_secs`.
    ///
    /// See [`crate::scene`] for what is drawn.
    ///
    /// # Errors
    /// As [`TrajectoryWriter::write_reference`], and [`Error::InvalidInput`] for a bad ring.
    pub fn write_scene(
        &mut self,
        time_secs: f64,
        ring: &RingGeometry,
        displacement_m: &[f64],
    ) -> Result<()> {
        self.write_ring_scene(time_secs, ring, |timestamp| {
            ring_scene(ring, displacement_m, timestamp)
        })
    }

    /// Writes the ring of a rig run at `time_secs`: measured tips, the true ones
    /// where known, the reference as a ghost (m; see [`crate::scene::rig_scene`]).
    ///
    /// # Errors
    /// As [`TrajectoryWriter::write_scene`].
    pub fn write_rig_scene(
        &mut self,
        time_secs: f64,
        ring: &RingGeometry,
        measured_m: &[f64],
        truth_m: Option<&[f64]>,
        reference_m: Option<&[f64]>,
    ) -> Result<()> {
        self.write_ring_scene(time_secs, ring, |timestamp| {
            rig_scene(ring, measured_m, truth_m, reference_m, timestamp)
        })
    }

    /// Writes the scene `draw` makes of `ring` at `time_secs`, once the
    /// ring's SPA count is checked against the file's.
    fn write_ring_scene(
        &mut self,
        time_secs: f64,
        ring: &RingGeometry,
        draw: impl FnOnce(Timestamp) -> Result<SceneUpdate>,
    ) -> Result<()> {
        let inner = self.inner()?;
        let instant = inner.instant(Topic::Scene, time_secs)?;
        let mut n_spas = inner.n_spas;
        Checker {
            topic: Topic::Scene.name(),
            n_spas: &mut n_spas,
        }
        .len("ring SPAs", ring.n_spas())?;
        let scene = draw(instant.timestamp)?;
        inner.n_spas = n_spas;
        inner.write_json(Topic::Scene, instant, &scene)
    }

    /// Writes a log line at `time_secs`; `file` and `line` are the caller's.
    ///
    /// `name` is the process or logger name (e.g. `rispa.replay`).
    ///
    /// # Errors
    /// [`Error::InvalidTime`], [`Error::TimeWentBack`] or a write error.
    #[track_caller]
    pub fn write_log(
        &mut self,
        time_secs: f64,
        level: LogLevel,
        name: &str,
        message: &str,
    ) -> Result<()> {
        let caller = std::panic::Location::caller();
        self.write_log_at(
            time_secs,
            level,
            name,
            message,
            caller.file(),
            caller.line(),
        )
    }

    fn write_log_at(
        &mut self,
        time_secs: f64,
        level: LogLevel,
        name: &str,
        message: &str,
        file: &str,
        line: u32,
    ) -> Result<()> {
        let inner = self.inner()?;
        let instant = inner.instant(Topic::Log, time_secs)?;
        let log = Log {
            timestamp: instant.timestamp,
            level,
            message: message.into(),
            name: name.into(),
            file: file.into(),
            line,
        };
        inner.write_json(Topic::Log, instant, &log)
    }

    /// Writes a trajectory event as a log line: level from [`event_log_level`],
    /// name from [`event_log_name`], the event's message as the text, no file.
    ///
    /// # Errors
    /// As [`TrajectoryWriter::write_log`].
    pub fn write_event(&mut self, event: &Event) -> Result<()> {
        self.write_log_at(
            event.time_secs,
            event_log_level(event.kind),
            &event_log_name(event.kind, event.spa),
            &event.message,
            "",
            0,
        )
    }

    /// Writes a metadata record `name` holding `values`.
    ///
    /// For the `rispa` record ([`RISPA_METADATA`]) the writer adds
    /// `start_time_ns` and `format_version` when `values` lacks them. If no
    /// `rispa` record was written by the time the file is finished, one with
    /// just those two keys is written then.
    ///
    /// # Errors
    /// [`Error::DuplicateMetadata`] if a record of that name was already
    /// written, or a write error.
    pub fn set_metadata(&mut self, name: &str, values: &BTreeMap<String, String>) -> Result<()> {
        self.inner()?.write_metadata(name, values.clone())
    }

    /// Writes the ring geometry as the `rispa.ring` metadata record and fixes `n`.
    ///
    /// Keys: `n_spas`, `lumen_radius_mm`, `frame_inner_radius_mm` and
    /// `spa_angles_deg` (a JSON array).
    ///
    /// # Errors
    /// [`Error::InvalidInput`] for a bad ring, [`Error::DimensionMismatch`] if
    /// the file already has another SPA count, and those of
    /// [`TrajectoryWriter::set_metadata`].
    pub fn set_ring(&mut self, ring: &RingGeometry) -> Result<()> {
        ring.validate()?;
        let inner = self.inner()?;
        let mut n_spas = inner.n_spas;
        Checker {
            topic: RING_METADATA,
            n_spas: &mut n_spas,
        }
        .len("spa_angles", ring.n_spas())?;
        inner.write_metadata(RING_METADATA, ring_metadata(ring)?)?;
        inner.n_spas = n_spas;
        Ok(())
    }

    /// Writes `provenance` as the `rispa` metadata record (its start time is
    /// this writer's).
    ///
    /// # Errors
    /// [`Error::Serialize`] for a value that cannot be written,
    /// [`Error::InvalidInput`] for a reserved detail key, and those of
    /// [`TrajectoryWriter::set_metadata`].
    pub fn set_provenance(&mut self, provenance: &Provenance) -> Result<()> {
        let mut record = provenance.to_record()?;
        let inner = self.inner()?;
        record.insert(START_TIME_KEY.into(), inner.start_time_ns.to_string());
        inner.write_metadata(RISPA_METADATA, record)
    }

    /// Attaches every file of `attachments`.
    ///
    /// # Errors
    /// As [`TrajectoryWriter::attach`].
    pub fn attach_all(&mut self, attachments: &[FileAttachment]) -> Result<()> {
        for attachment in attachments {
            self.attach(&attachment.name, &attachment.media_type, &attachment.data)?;
        }
        Ok(())
    }

    /// Attaches a file (e.g. the input configuration) to the trajectory.
    ///
    /// # Errors
    /// A write error ([`Error::Mcap`]).
    pub fn attach(&mut self, name: &str, media_type: &str, data: &[u8]) -> Result<()> {
        let inner = self.inner()?;
        let attachment = Attachment {
            log_time: inner.start_time_ns,
            create_time: inner.start_time_ns,
            name: name.into(),
            media_type: media_type.into(),
            data: data.into(),
        };
        let path = inner.path.clone();
        // The `mcap` writer ends the chunk before an attachment.
        inner.chunk_ended();
        inner
            .mcap
            .attach(&attachment)
            .map_err(|e| Error::mcap(path, e))
    }

    /// Ends the current chunk and pushes everything written so far to the
    /// operating system, and (at most once a second of wall time) to the disk.
    ///
    /// A long recording calls this at least once a second of recording, so a
    /// hard kill or a power loss loses at most that: `rispa recover` restores
    /// every complete chunk.
    ///
    /// # Errors
    /// A write error ([`Error::Mcap`], [`Error::Io`]).
    pub fn flush(&mut self) -> Result<()> {
        let inner = self.inner()?;
        let path = inner.path.clone();
        inner.end_chunk()?;
        if let Some((file, last)) = inner.sync.as_mut() {
            if last.elapsed() >= std::time::Duration::from_secs(1) {
                file.sync_data().map_err(|e| Error::io(&path, e))?;
                *last = std::time::Instant::now();
            }
        }
        Ok(())
    }

    /// The temporary a file output is filling, if any (what a hard kill leaves behind).
    pub fn temporary_path(&self) -> Option<&Path> {
        self.inner
            .as_ref()
            .and_then(|inner| inner.temporary.as_deref())
    }

    /// Finishes the file (summary, indexes, footer) and completes the output:
    /// a file is synced and renamed to its path (returned), a stream handed back.
    ///
    /// # Errors
    /// A write error ([`Error::Mcap`], [`Error::Io`]); a file's data then
    /// stays in its temporary.
    pub fn finish(mut self) -> Result<O::Done> {
        match self.inner.take() {
            Some(inner) => inner.finish(),
            None => Err(Error::InvalidInput {
                what: "a finished writer".into(),
                why: "it was finished already".into(),
            }),
        }
    }

    /// Abandons the file: nothing is left at its path or in a temporary.
    ///
    /// For callers that find out, after creating the writer, that no output
    /// must be produced (e.g. the input was invalid, or the run failed).
    ///
    /// # Errors
    /// [`Error::Io`] if the temporary cannot be removed.
    pub fn discard(mut self) -> Result<()> {
        match self.inner.take() {
            Some(inner) => inner.mcap.into_inner().abandon(),
            None => Ok(()),
        }
    }
}

impl<O: Output> Drop for TrajectoryWriter<O> {
    /// Finishes the file if the caller did not, so that an early stop still leaves a valid file.
    fn drop(&mut self) {
        if let Some(inner) = self.inner.take() {
            // A drop has nowhere to report an error: the bytes then stay in the
            // temporary, which `rispa recover` restores. Callers that can
            // report finish the writer themselves.
            let _ = inner.finish();
        }
    }
}

impl<O: Output> Inner<O> {
    /// The instant `time_secs` after the start, checked against the last message.
    fn instant(&self, topic: Topic, time_secs: f64) -> Result<Instant> {
        let invalid = Error::InvalidTime { time_secs };
        // Below 2⁶⁴ ns, so the conversion to u64 nanoseconds is exact enough and does not saturate.
        if !time_secs.is_finite() || time_secs < 0.0 || time_secs * NANOS_PER_SEC >= u64::MAX as f64
        {
            return Err(invalid);
        }
        let log_time_ns = self
            .start_time_ns
            .checked_add(secs_to_nanos(time_secs))
            .ok_or(invalid)?;
        if let Some(last_ns) = self.last_time_ns {
            if log_time_ns < last_ns {
                return Err(Error::TimeWentBack {
                    topic: topic.name().into(),
                    time_ns: log_time_ns,
                    last_ns,
                });
            }
        }
        Ok(Instant {
            log_time_ns,
            timestamp: Timestamp::from_nanos(log_time_ns),
        })
    }

    /// The channel of `topic`, registering its schema and channel on first use.
    fn channel(&mut self, topic: Topic) -> Result<u16> {
        if let Some(id) = self.channels[topic.index()] {
            return Ok(id);
        }
        let path = self.path.clone();
        let schema = schema_bytes(topic);
        let schema_id = self
            .mcap
            .add_schema(topic.schema_name(), SCHEMA_ENCODING, &schema)
            .map_err(|e| Error::mcap(&path, e))?;
        let no_metadata = BTreeMap::new();
        let id = self
            .mcap
            .add_channel(schema_id, topic.name(), MESSAGE_ENCODING, &no_metadata)
            .map_err(|e| Error::mcap(&path, e))?;
        if self.copied_schemas.insert(schema_id) {
            copies::put_schema(
                &mut self.copies,
                schema_id,
                topic.schema_name(),
                SCHEMA_ENCODING,
                &schema,
            );
        }
        copies::put_channel(
            &mut self.copies,
            id,
            schema_id,
            topic.name(),
            MESSAGE_ENCODING,
            &no_metadata,
        );
        self.channels[topic.index()] = Some(id);
        Ok(id)
    }

    /// Ends the open chunk (the next message starts one with the copies)
    /// and pushes the bytes to the output.
    fn end_chunk(&mut self) -> Result<()> {
        self.chunk_ended();
        let path = self.path.clone();
        self.mcap.flush().map_err(|e| Error::mcap(path, e))
    }

    /// Notes that the open chunk was ended.
    fn chunk_ended(&mut self) {
        self.chunk_has_copies = false;
        self.chunk_bytes = 0;
    }

    /// Starts a chunk with the copies of every channel registered so far,
    /// when the open chunk (if any) does not hold them.
    fn open_chunk_with_copies(&mut self) -> Result<()> {
        if self.chunk_has_copies {
            return Ok(());
        }
        if !self.copies.is_empty() {
            let path = self.path.clone();
            self.mcap
                .write_private_record(
                    copies::CHANNEL_COPIES_OPCODE,
                    &self.copies,
                    PrivateRecordOptions::IncludeInChunks.into(),
                )
                .map_err(|e| Error::mcap(path, e))?;
        }
        self.chunk_has_copies = true;
        Ok(())
    }

    fn write_body<T: Body>(&mut self, topic: Topic, time_secs: f64, body: &T) -> Result<()> {
        let instant = self.instant(topic, time_secs)?;
        let mut n_spas = self.n_spas;
        body.check(&mut Checker {
            topic: topic.name(),
            n_spas: &mut n_spas,
        })?;
        let stamped = StampedRef {
            timestamp: instant.timestamp,
            data: body,
        };
        self.write_json(topic, instant, &stamped)?;
        self.n_spas = n_spas;
        Ok(())
    }

    fn write_json<T: Serialize>(
        &mut self,
        topic: Topic,
        instant: Instant,
        message: &T,
    ) -> Result<()> {
        let data = serde_json::to_vec(message).map_err(|source| Error::Json {
            path: self.path.clone(),
            topic: topic.name().into(),
            source,
        })?;
        self.open_chunk_with_copies()?;
        let channel_id = self.channel(topic)?;
        let sequence = self.sequences[topic.index()];
        let header = MessageHeader {
            channel_id,
            sequence,
            log_time: instant.log_time_ns,
            publish_time: instant.log_time_ns,
        };
        let path = self.path.clone();
        self.mcap
            .write_to_known_channel(&header, &data)
            .map_err(|e| Error::mcap(path, e))?;
        if let Some(tee) = self.tee.as_mut() {
            tee.message(topic, instant.log_time_ns, &data);
        }
        self.sequences[topic.index()] = sequence.wrapping_add(1);
        self.last_time_ns = Some(instant.log_time_ns);
        self.chunk_bytes += data.len() as u64;
        if self.chunk_bytes >= CHUNK_TARGET_BYTES {
            self.end_chunk()?;
        }
        Ok(())
    }

    fn write_metadata(&mut self, name: &str, mut values: BTreeMap<String, String>) -> Result<()> {
        if self.metadata_names.contains(name) {
            return Err(Error::DuplicateMetadata { name: name.into() });
        }
        if name == RISPA_METADATA {
            values
                .entry(START_TIME_KEY.into())
                .or_insert_with(|| self.start_time_ns.to_string());
            values
                .entry(FORMAT_VERSION_KEY.into())
                .or_insert_with(|| FORMAT_VERSION.into());
        }
        let metadata = mcap::records::Metadata {
            name: name.into(),
            metadata: values,
        };
        let path = self.path.clone();
        // The `mcap` writer ends the chunk before a metadata record.
        self.chunk_ended();
        self.mcap
            .write_metadata(&metadata)
            .map_err(|e| Error::mcap(path, e))?;
        self.metadata_names.insert(name.into());
        Ok(())
    }

    fn finish(mut self) -> Result<O::Done> {
        if !self.metadata_names.contains(RISPA_METADATA) {
            self.write_metadata(RISPA_METADATA, BTreeMap::new())?;
        }
        let path = self.path.clone();
        self.mcap.finish().map_err(|e| Error::mcap(&path, e))?;
        self.mcap.into_inner().complete()
    }
}

/// The `rispa.ring` metadata of a ring.
fn ring_metadata(ring: &RingGeometry) -> Result<BTreeMap<String, String>> {
    let angles_deg: Vec<f64> = ring.spa_angles_rad.iter().map(|a| a.to_degrees()).collect();
    Ok(BTreeMap::from([
        ("n_spas".to_string(), ring.n_spas().to_string()),
        (
            "lumen_radius_mm".to_string(),
            m_to_mm(ring.lumen_radius_m).to_string(),
        ),
        (
            "frame_inner_radius_mm".to_string(),
            m_to_mm(ring.frame_inner_radius_m).to_string(),
        ),
        (
            "spa_angles_deg".to_string(),
            crate::provenance::json_text("spa_angles_deg", &angles_deg)?,
        ),
    ]))
}

/// The Foxglove log level of a trajectory event.
///
/// Start, stop and vent are `INFO` (normal operation; a vent is the safe
/// state), a clamp is a `WARNING` (the controller asked for more than the
/// valves give), and so is a controller's fallback; a fault is an `ERROR`.
pub fn event_log_level(kind: EventKind) -> LogLevel {
    match kind {
        EventKind::Start | EventKind::Stop | EventKind::ClampRelease | EventKind::Vent => {
            LogLevel::Info
        }
        EventKind::Clamp | EventKind::Fallback => LogLevel::Warning,
        EventKind::Fault => LogLevel::Error,
    }
}

/// The `name` of the log line of an event: `rispa.<kind>`, or `rispa.<kind>.spa<i>`
/// for an event about SPA i (e.g. `rispa.clamp.spa2`).
pub fn event_log_name(kind: EventKind, spa: Option<usize>) -> String {
    match spa {
        Some(i) => format!("rispa.{}.spa{i}", kind.as_str()),
        None => format!("rispa.{}", kind.as_str()),
    }
}

/// The event kind and SPA of a log `name` made by [`event_log_name`], if it is one.
pub fn parse_event_log_name(name: &str) -> Option<(EventKind, Option<usize>)> {
    let rest = name.strip_prefix("rispa.")?;
    let (kind, spa) = match rest.split_once('.') {
        Some((kind, spa)) => (kind, Some(spa.strip_prefix("spa")?.parse().ok()?)),
        None => (rest, None),
    };
    let kind = EventKind::from_name(kind)?;
    Some((kind, spa))
}

/// Checks a whole trajectory before anything is written, so that bad input leaves no file.
fn validate_trajectory(trajectory: &Trajectory, start_time_ns: u64) -> Result<RingGeometry> {
    let ring = RingGeometry::from_trajectory(trajectory)?;
    let mut n_spas = Some(ring.n_spas());
    let mut last_secs = 0.0_f64;
    let check_time = |time_secs: f64| -> Result<()> {
        let ok = time_secs.is_finite()
            && time_secs >= 0.0
            && start_time_ns
                .checked_add(secs_to_nanos(time_secs))
                .is_some()
            && time_secs * NANOS_PER_SEC < u64::MAX as f64;
        if ok {
            Ok(())
        } else {
            Err(Error::InvalidTime { time_secs })
        }
    };
    for (k, sample) in trajectory.samples.iter().enumerate() {
        check_time(sample.time_secs)?;
        if sample.time_secs < last_secs {
            return Err(Error::TimeWentBack {
                topic: format!("sample {k}"),
                time_ns: start_time_ns.saturating_add(secs_to_nanos(sample.time_secs)),
                last_ns: start_time_ns.saturating_add(secs_to_nanos(last_secs)),
            });
        }
        last_secs = sample.time_secs;
        let mut checker = Checker {
            topic: "trajectory sample",
            n_spas: &mut n_spas,
        };
        checker.finite("reference_occlusion", &sample.reference_occlusion)?;
        checker.finite("reference_displacement_m", &sample.reference_displacement_m)?;
        checker.finite("pressure_pa", &sample.pressure_pa)?;
        checker.len("clamped", sample.clamped.len())?;
        checker.finite("displacement_m", &sample.displacement_m)?;
        checker.finite("velocity_m_per_s", &sample.velocity_m_per_s)?;
        checker.finite("occlusion", &sample.occlusion)?;
    }
    for event in &trajectory.events {
        check_time(event.time_secs)?;
    }
    Ok(ring)
}

/// Writes one sample as its `/rispa/reference`, `/rispa/command`,
/// `/rispa/state` and `/rispa/scene` messages (edge units: mm, kPa).
///
/// # Errors
/// The errors of [`TrajectoryWriter::write_reference`] and its siblings.
pub fn write_sample<O: Output>(
    writer: &mut TrajectoryWriter<O>,
    ring: &RingGeometry,
    sample: &Sample,
) -> Result<()> {
    let to_mm = |values: &[f64]| values.iter().map(|&v| m_to_mm(v)).collect::<Vec<f64>>();
    let to_kpa = |values: &[f64]| values.iter().map(|&v| pa_to_kpa(v)).collect::<Vec<f64>>();
    let t = sample.time_secs;
    writer.write_reference(
        t,
        &Reference {
            occlusion: sample.reference_occlusion.clone(),
            displacement_mm: to_mm(&sample.reference_displacement_m),
            repeat: None,
            phase: None,
        },
    )?;
    let pressure_kpa = to_kpa(&sample.pressure_pa);
    writer.write_command(
        t,
        &Command {
            pressure_kpa: pressure_kpa.clone(),
            repeat: None,
            phase: None,
        },
    )?;
    writer.write_state(
        StateTopic::State,
        t,
        &State {
            occlusion: sample.occlusion.clone(),
            displacement_mm: to_mm(&sample.displacement_m),
            // m/s to mm/s is the same factor as m to mm.
            velocity_mm_s: to_mm(&sample.velocity_m_per_s),
            pressure_kpa,
            clamped: sample.clamped.clone(),
            repeat: None,
            phase: None,
        },
    )?;
    writer.write_scene(t, ring, &sample.displacement_m)
}

/// Writes a whole trajectory to `path` and returns the path of the finished file.
///
/// The file holds the `rispa` metadata record (`metadata`, plus the start time
/// and format version), the `rispa.ring` record, the `attachments` as
/// (name, media type, bytes), and per sample one message on each of
/// `/rispa/reference`, `/rispa/command`, `/rispa/state` and `/rispa/scene`, in
/// that order, at `start_time_ns + time_secs`. Each event becomes a
/// `/rispa/log` line (see [`TrajectoryWriter::write_event`]) in time order: a
/// `Start` event comes before the samples of its instant, any other event
/// after them.
///
/// The trajectory is checked before the file is created, so bad input leaves
/// no file. If writing fails midway, the file written so far is still finished.
///
/// # Errors
/// [`Error::InvalidInput`] (bad ring), [`Error::DimensionMismatch`],
/// [`Error::NotFinite`], [`Error::InvalidTime`], [`Error::TimeWentBack`]
/// (samples out of order), and the errors of [`TrajectoryWriter`].
pub fn write_trajectory(
    path: impl AsRef<Path>,
    trajectory: &Trajectory,
    start_time_ns: u64,
    metadata: &BTreeMap<String, String>,
    attachments: &[(&str, &str, &[u8])],
) -> Result<PathBuf> {
    let ring = validate_trajectory(trajectory, start_time_ns)?;
    let mut writer = TrajectoryWriter::create(path, start_time_ns)?;
    writer.set_metadata(RISPA_METADATA, metadata)?;
    for (name, media_type, data) in attachments {
        writer.attach(name, media_type, data)?;
    }
    write_body_of(writer, &ring, trajectory)
}

/// Writes a trajectory with its provenance and attachments into `writer`
/// (which must be fresh) and finishes it.
///
/// # Errors
/// As [`write_trajectory`], and [`Error::Serialize`] for a provenance that
/// cannot be written.
pub fn write_trajectory_into<O: Output>(
    mut writer: TrajectoryWriter<O>,
    trajectory: &Trajectory,
    provenance: &Provenance,
    attachments: &[FileAttachment],
) -> Result<O::Done> {
    let start_time_ns = writer.start_time_ns().unwrap_or(provenance.start_time_ns);
    let ring = match validate_trajectory(trajectory, start_time_ns) {
        Ok(ring) => ring,
        Err(e) => {
            writer.discard()?;
            return Err(e);
        }
    };
    writer.set_provenance(provenance)?;
    writer.attach_all(attachments)?;
    write_body_of(writer, &ring, trajectory)
}

/// The ring record, the samples and the events of `trajectory`, then finish.
fn write_body_of<O: Output>(
    mut writer: TrajectoryWriter<O>,
    ring: &RingGeometry,
    trajectory: &Trajectory,
) -> Result<O::Done> {
    writer.set_ring(ring)?;
    let mut events: Vec<&Event> = trajectory.events.iter().collect();
    events.sort_by(|a, b| a.time_secs.total_cmp(&b.time_secs));
    let mut pending = events.into_iter().peekable();
    for sample in &trajectory.samples {
        while let Some(event) = pending.next_if(|e| {
            e.time_secs < sample.time_secs
                || (e.time_secs == sample.time_secs && e.kind == EventKind::Start)
        }) {
            writer.write_event(event)?;
        }
        write_sample(&mut writer, ring, sample)?;
    }
    for event in pending {
        writer.write_event(event)?;
    }
    writer.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writers_and_recordings_can_move_between_threads() {
        fn assert_send<T: Send>() {}
        assert_send::<TrajectoryWriter>();
        assert_send::<crate::Recording>();
        fn assert_sync<T: Sync>() {}
        assert_send::<Error>();
        assert_sync::<Error>();
    }

    #[test]
    fn partial_path_appends_the_suffix() {
        assert_eq!(
            partial_path(Path::new("out/run.mcap")).unwrap(),
            PathBuf::from("out/run.mcap.partial")
        );
        assert!(partial_path(Path::new("/")).is_err());
    }

    #[test]
    fn event_names_round_trip() {
        for kind in EventKind::ALL {
            for spa in [None, Some(0), Some(4)] {
                let name = event_log_name(kind, spa);
                assert_eq!(parse_event_log_name(&name), Some((kind, spa)), "{name}");
            }
        }
        assert_eq!(
            event_log_name(EventKind::Clamp, Some(2)),
            "rispa.clamp.spa2"
        );
        assert_eq!(parse_event_log_name("rispa.replay"), None);
        assert_eq!(parse_event_log_name("rispa.clamp.x"), None);
        assert_eq!(parse_event_log_name("other"), None);
    }

    #[test]
    fn event_levels_follow_severity() {
        assert_eq!(event_log_level(EventKind::Start), LogLevel::Info);
        assert_eq!(event_log_level(EventKind::Stop), LogLevel::Info);
        assert_eq!(event_log_level(EventKind::Vent), LogLevel::Info);
        assert_eq!(event_log_level(EventKind::Clamp), LogLevel::Warning);
        assert_eq!(event_log_level(EventKind::Fallback), LogLevel::Warning);
        assert_eq!(event_log_level(EventKind::Fault), LogLevel::Error);
    }

    /// A time is refused when its nanoseconds would not fit in 64 bits, with
    /// the start at zero too (where adding the start cannot overflow).
    #[test]
    fn times_beyond_64_bit_nanoseconds_are_refused_from_a_zero_start() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("zero.mcap");
        let mut writer = TrajectoryWriter::create(&path, 0).unwrap();
        let command = command_kpa(&[1.0]);
        for bad in [1e11, 2e10, f64::NAN, -1.0] {
            let err = writer.write_command(bad, &command).unwrap_err();
            assert!(matches!(err, Error::InvalidTime { .. }), "{bad}: {err}");
        }
        writer.write_command(1.8e10, &command).unwrap();
        writer.finish().unwrap();
    }

    /// What a [`RecordingTee`] saw: topic, log time (ns), JSON bytes.
    type Seen = std::sync::Arc<std::sync::Mutex<Vec<(Topic, u64, Vec<u8>)>>>;

    /// A tee that keeps every message it is given.
    struct RecordingTee(Seen);

    impl Tee for RecordingTee {
        fn message(&mut self, topic: Topic, log_time_ns: u64, json: &[u8]) {
            self.0
                .lock()
                .unwrap()
                .push((topic, log_time_ns, json.to_vec()));
        }
    }

    /// The tee sees exactly the messages in the file, in order, with the same
    /// bytes and log times: none of those written before it was set, none
    /// the writer refused, none after it was removed.
    #[test]
    fn a_tee_sees_exactly_the_messages_written() {
        let seen = Seen::default();
        let stream = std::io::Cursor::new(Vec::new());
        let mut writer = TrajectoryWriter::to_stream(stream, "tee.mcap", 1_000).unwrap();
        let ring = RingGeometry::new(0.02, 0.025, vec![0.0, std::f64::consts::PI]).unwrap();
        let sensors = Sensors {
            counts: vec![10, 20],
            occlusion: vec![0.1, 0.2],
            pressure_kpa: vec![5.0, 6.0],
            ..Sensors::default()
        };
        writer
            .write_command(0.0, &command_kpa(&[1.0, 2.0]))
            .unwrap();
        writer.set_tee(Some(Box::new(RecordingTee(seen.clone()))));
        writer
            .write_command(0.1, &command_kpa(&[3.0, 4.0]))
            .unwrap();
        writer.write_sensors(0.1, &sensors).unwrap();
        writer.write_scene(0.2, &ring, &[0.001, 0.002]).unwrap();
        writer
            .write_log(0.2, LogLevel::Info, "rispa.test", "hello")
            .unwrap();
        let too_early = writer.write_command(0.05, &command_kpa(&[1.0, 1.0]));
        assert!(matches!(too_early, Err(Error::TimeWentBack { .. })));
        let too_short = writer.write_command(0.3, &command_kpa(&[1.0]));
        assert!(matches!(too_short, Err(Error::DimensionMismatch { .. })));
        writer
            .write_command(0.3, &command_kpa(&[5.0, 6.0]))
            .unwrap();
        writer.set_tee(None);
        writer
            .write_command(0.4, &command_kpa(&[7.0, 8.0]))
            .unwrap();
        let bytes = writer.finish().unwrap().into_inner();

        let in_file: Vec<(Topic, u64, Vec<u8>)> = mcap::MessageStream::new(&bytes)
            .unwrap()
            .map(|m| {
                let m = m.unwrap();
                let topic = Topic::from_name(&m.channel.topic).unwrap();
                (topic, m.log_time, m.data.into_owned())
            })
            .collect();
        assert_eq!(in_file.len(), 7);
        // The first and the last command were written without the tee.
        assert_eq!(*seen.lock().unwrap(), in_file[1..6]);
    }

    /// A command of these pressures, with no repeat or phase.
    fn command_kpa(pressure_kpa: &[f64]) -> Command {
        Command {
            pressure_kpa: pressure_kpa.to_vec(),
            ..Command::default()
        }
    }

    /// A one-SPA trajectory at 10 Hz holding half occlusion, sampled at `times_secs`.
    fn one_spa(times_secs: &[f64], events: Vec<Event>) -> Trajectory {
        let sample = |time_secs: f64| rispa_core::trajectory::Sample {
            time_secs,
            reference_occlusion: vec![0.5],
            reference_displacement_m: vec![0.01],
            pressure_pa: vec![1000.0],
            clamped: vec![false],
            displacement_m: vec![0.01],
            velocity_m_per_s: vec![0.0],
            occlusion: vec![0.5],
        };
        Trajectory {
            lumen_radius_m: 0.02,
            spa_angles_rad: vec![0.0],
            rate_hz: 10.0,
            samples: times_secs.iter().map(|&t| sample(t)).collect(),
            events,
        }
    }

    /// A trajectory with a time that cannot be stored is refused before the
    /// file is created.
    #[test]
    fn a_trajectory_with_a_bad_time_leaves_no_file() {
        let dir = tempfile::tempdir().unwrap();
        let trajectory = |last_secs: f64| one_spa(&[0.0, last_secs], Vec::new());
        let write = |last_secs: f64, start_ns: u64| {
            let path = dir.path().join(format!("t{last_secs}-{start_ns}.mcap"));
            let outcome = write_trajectory(
                &path,
                &trajectory(last_secs),
                start_ns,
                &BTreeMap::new(),
                &[],
            );
            (outcome, path.exists())
        };
        for (last_secs, start_ns) in [(f64::NAN, 0), (-1.0, 0), (1e11, 0), (1.0, u64::MAX - 10)] {
            let (outcome, exists) = write(last_secs, start_ns);
            assert!(
                matches!(outcome, Err(Error::InvalidTime { .. })),
                "{last_secs} from {start_ns}: {outcome:?}"
            );
            assert!(!exists, "{last_secs} from {start_ns}");
        }
        let (outcome, exists) = write(0.1, 0);
        assert!(outcome.is_ok() && exists);
    }

    /// The `rispa` record gets the start time and the format version; other
    /// records are written as given.
    #[test]
    fn the_rispa_metadata_record_carries_the_start_and_the_format() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("m.mcap");
        let mut writer = TrajectoryWriter::create(&path, 42).unwrap();
        let values = BTreeMap::from([("rate_hz".to_string(), "10".to_string())]);
        writer.set_metadata(RISPA_METADATA, &values).unwrap();
        writer.set_metadata("lab", &values).unwrap();
        let err = writer.set_metadata("lab", &values).unwrap_err();
        assert!(matches!(err, Error::DuplicateMetadata { .. }), "{err}");
        writer.finish().unwrap();
        let recording = crate::read(&path).unwrap();
        let rispa = &recording.metadata[RISPA_METADATA];
        assert_eq!(rispa["rate_hz"], "10");
        assert_eq!(rispa[START_TIME_KEY], "42");
        assert_eq!(rispa[FORMAT_VERSION_KEY], FORMAT_VERSION);
        assert_eq!(recording.metadata["lab"], values);
    }

    /// A writer dropped without `finish` still leaves a finished, readable file.
    #[test]
    fn a_dropped_writer_leaves_a_finished_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("dropped.mcap");
        let mut writer = TrajectoryWriter::create(&path, 0).unwrap();
        let command = command_kpa(&[1.0, 2.0]);
        for k in 0..3 {
            writer.write_command(f64::from(k) * 0.1, &command).unwrap();
        }
        drop(writer);
        let recording = crate::read(&path).unwrap();
        assert_eq!(recording.command.len(), 3);
        assert!(recording.has_summary);
    }

    /// The provenance, a list of attachments and the rig's scene all reach the file.
    #[test]
    fn provenance_attachments_and_the_rig_scene_reach_the_file() {
        use crate::provenance::{Attachment as FileAttachment, Interface, Invocation};
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("rig.mcap");
        let mut writer = TrajectoryWriter::create(&path, 7).unwrap();
        let invocation = Invocation {
            interface: Interface::Library,
            command_line: None,
        };
        let mut provenance = Provenance::new("replay", invocation, 2);
        provenance.detail("valves", "mock");
        writer.set_provenance(&provenance).unwrap();
        writer
            .attach_all(&[
                FileAttachment::new("a.toml", "application/toml", b"a".to_vec()),
                FileAttachment::new("b.json", "application/json", b"{}".to_vec()),
            ])
            .unwrap();
        let ring = RingGeometry::new(0.02, 0.021, vec![0.0, std::f64::consts::PI]).unwrap();
        writer
            .write_rig_scene(0.0, &ring, &[0.001, 0.002], Some(&[0.001, 0.0015]), None)
            .unwrap();
        assert_eq!(writer.n_spas(), Some(2));
        writer.finish().unwrap();
        let recording = crate::read(&path).unwrap();
        let rispa = &recording.metadata[RISPA_METADATA];
        assert_eq!(rispa[START_TIME_KEY], "7");
        let back = Provenance::from_record(rispa);
        assert_eq!(back.command, "replay");
        assert_eq!(back.details.get("valves").map(String::as_str), Some("mock"));
        let names: Vec<&str> = recording
            .attachments
            .iter()
            .map(|a| a.name.as_str())
            .collect();
        assert_eq!(names, ["a.toml", "b.json"]);
        assert_eq!(recording.scene_count, 1);
    }

    /// In the file a run's start event comes before its first sample, an
    /// event between samples between them, and an event at a sample's time
    /// (other than the start) after that sample's messages.
    #[test]
    fn events_are_written_in_their_place_among_the_samples() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("order.mcap");
        let event = |time_secs: f64, kind: EventKind| Event {
            time_secs,
            kind,
            spa: None,
            message: kind.as_str().to_string(),
        };
        let trajectory = one_spa(
            &[0.0, 0.1, 0.2],
            vec![
                event(0.2, EventKind::Stop),
                event(0.1, EventKind::Clamp),
                event(0.05, EventKind::ClampRelease),
                event(0.0, EventKind::Start),
            ],
        );
        write_trajectory(&path, &trajectory, 0, &BTreeMap::new(), &[]).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let order: Vec<String> = mcap::MessageStream::new(&bytes)
            .unwrap()
            .map(|m| {
                let m = m.unwrap();
                match m.channel.topic.as_str() {
                    "/rispa/log" => {
                        let log: crate::Log = serde_json::from_slice(&m.data).unwrap();
                        log.message
                    }
                    "/rispa/command" => format!("sample {}", m.log_time / 100_000_000),
                    _ => String::new(),
                }
            })
            .filter(|s| !s.is_empty())
            .collect();
        assert_eq!(
            order,
            [
                "start",
                "sample 0",
                "clamp_release",
                "sample 1",
                "clamp",
                "sample 2",
                "stop"
            ],
            "{order:?}"
        );
    }

    #[test]
    fn a_writer_rejects_bad_times_and_keeps_going() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.mcap");
        let mut writer = TrajectoryWriter::create(&path, 1_000).unwrap();
        let command = command_kpa(&[1.0, 2.0]);
        writer.write_command(1.0, &command).unwrap();
        for bad in [f64::NAN, -0.5, f64::INFINITY, 1e12] {
            assert!(
                matches!(
                    writer.write_command(bad, &command),
                    Err(Error::InvalidTime { .. })
                ),
                "{bad}"
            );
        }
        let err = writer.write_command(0.5, &command).unwrap_err();
        assert!(matches!(err, Error::TimeWentBack { .. }), "{err}");
        assert!(err.to_string().contains("/rispa/command"), "{err}");
        let short = command_kpa(&[1.0]);
        assert!(matches!(
            writer.write_command(2.0, &short),
            Err(Error::DimensionMismatch {
                expected: 2,
                got: 1,
                ..
            })
        ));
        // The rejected messages left no trace: the next good one still goes in.
        writer.write_command(1.0, &command).unwrap();
        assert_eq!(writer.n_spas(), Some(2));
        writer.finish().unwrap();
        assert!(path.exists());
    }

    #[test]
    fn metadata_names_are_unique() {
        let dir = tempfile::tempdir().unwrap();
        let mut writer = TrajectoryWriter::create(dir.path().join("m.mcap"), 0).unwrap();
        writer.set_metadata("rispa", &BTreeMap::new()).unwrap();
        assert!(matches!(
            writer.set_metadata("rispa", &BTreeMap::new()),
            Err(Error::DuplicateMetadata { .. })
        ));
    }

    /// The inner records' opcodes of each chunk of `bytes`.
    fn chunk_opcodes(bytes: &[u8]) -> Vec<Vec<u8>> {
        let mut out = Vec::new();
        for record in mcap::read::LinearReader::new(bytes).unwrap() {
            if let mcap::records::Record::Chunk { header, data } = record.unwrap() {
                let inner = mcap::read::ChunkReader::new(header, &data).unwrap();
                out.push(inner.map(|r| r.unwrap().opcode()).collect());
            }
        }
        out
    }

    #[test]
    fn every_chunk_after_the_first_starts_with_the_channel_copies() {
        let mut writer =
            TrajectoryWriter::to_stream(std::io::Cursor::new(Vec::new()), "c.mcap", 0).unwrap();
        // A flush, metadata and an attachment each end a chunk; so do ~1 MiB of messages.
        writer
            .write_command(0.0, &command_kpa(&[1.0, 2.0]))
            .unwrap();
        writer.flush().unwrap();
        let sensors = Sensors {
            counts: vec![1, 2],
            occlusion: vec![0.1, 0.2],
            pressure_kpa: vec![1.0, 2.0],
            ..Sensors::default()
        };
        writer.write_sensors(0.01, &sensors).unwrap();
        writer.set_metadata("extra", &BTreeMap::new()).unwrap();
        writer
            .write_command(0.02, &command_kpa(&[1.0, 2.0]))
            .unwrap();
        writer.attach("a.txt", "text/plain", b"a").unwrap();
        let pressure_kpa = vec![12.345_678_9; 2];
        for k in 0..40_000 {
            writer
                .write_command(0.03 + f64::from(k) * 1e-3, &command_kpa(&pressure_kpa))
                .unwrap();
        }
        let bytes = writer.finish().unwrap().into_inner();
        let recording = crate::read_bytes("c.mcap", &bytes).unwrap();
        let chunks = chunk_opcodes(&bytes);
        assert!(chunks.len() >= 5, "{} chunks", chunks.len());
        // The first defines the command channel; the one after the flush the sensors channel too.
        assert_eq!(&chunks[0][..2], &[0x03, 0x04]);
        assert_eq!(
            &chunks[1][..4],
            &[copies::CHANNEL_COPIES_OPCODE, 0x03, 0x04, 0x05]
        );
        for chunk in &chunks[1..] {
            assert_eq!(chunk[0], copies::CHANNEL_COPIES_OPCODE, "{chunk:?}");
            assert_eq!(
                chunk
                    .iter()
                    .filter(|op| **op == copies::CHANNEL_COPIES_OPCODE)
                    .count(),
                1
            );
        }
        assert_eq!(recording.command.len(), 40_002);
    }

    #[test]
    fn discard_leaves_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("d.mcap");
        let writer = TrajectoryWriter::create(&path, 0).unwrap();
        writer.discard().unwrap();
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }

    #[test]
    fn create_in_a_missing_directory_names_the_path() {
        let err = TrajectoryWriter::create("/nonexistent-rispa-dir/x.mcap", 0)
            .err()
            .unwrap();
        assert!(matches!(err, Error::Io { .. }));
        let text = err.to_string();
        assert!(text.contains("/nonexistent-rispa-dir/x.mcap"), "{text}");
        assert!(!text.contains('\n'));
    }
}
