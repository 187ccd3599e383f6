//! Reading trajectory files: [`read`] and [`Recording`].

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::{Path, PathBuf};

use mcap::records::Record;
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use mcap::{parse_record, McapError, Summary, MAGIC};
use rispa_core::trajectory::{median_rate_hz, Event, Sample, Trajectory};
use rispa_core::units::{kpa_to_pa, mm_to_m};
use serde::de::DeserializeOwned;

use crate::error::{chain, Error, Result};
use crate::foxglove::Log;
use crate::messages::{Body, Checker, Command, Reference, Sensors, Stamped, State, Topic};
use crate::scene::RingGeometry;
use crate::writer::{parse_event_log_name, RING_METADATA, RISPA_METADATA, START_TIME_KEY};

/// Longest record the reader accepts (bytes), unless the file itself is longer.
///
/// rispa's messages are a few kB; this only stops a damaged length field
/// from asking for terabytes.
const RECORD_LENGTH_LIMIT_BYTES: usize = 256 * 1024 * 1024;

/// An attachment of a trajectory file (e.g. the input configuration).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RecordedAttachment {
    /// File name.
    pub name: String,
    /// Media type, e.g. `application/toml`.
    pub media_type: String,
    /// When it was attached (ns since the Unix epoch).
    pub log_time_ns: u64,
    /// The bytes.
    pub data: Vec<u8>,
}

/// Everything in a rispa trajectory file, parsed.
///
/// Messages are in file order, which for files this crate writes is
/// non-decreasing log time.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Recording {
    /// The file read.
    pub path: PathBuf,
    /// All metadata records by name (`rispa`, `rispa.ring`, ...).
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// All attachments, in file order.
    pub attachments: Vec<RecordedAttachment>,
    /// `/rispa/reference` messages.
    pub reference: Vec<Stamped<Reference>>,
    /// `/rispa/command` messages.
    pub command: Vec<Stamped<Command>>,
    /// `/rispa/state` messages.
    pub state: Vec<Stamped<State>>,
    /// `/rispa/truth` messages (mock rig ground truth).
    pub truth: Vec<Stamped<State>>,
    /// `/rispa/sensors` messages.
    pub sensors: Vec<Stamped<Sensors>>,
    /// `/rispa/log` messages.
    pub log: Vec<Log>,
    /// Number of `/rispa/scene` messages (they are not decoded).
    pub scene_count: u64,
    /// Message count per topic, every channel of the file included (foreign ones too).
    pub topic_counts: BTreeMap<String, u64>,
    /// Time zero of the file (ns since the Unix epoch): the `start_time_ns` of
    /// the `rispa` metadata, else the first message's log time, else 0.
    pub start_time_ns: u64,
    /// Log time of the earliest message (ns since the Unix epoch).
    pub message_start_time_ns: Option<u64>,
    /// Log time of the latest message (ns since the Unix epoch).
    pub message_end_time_ns: Option<u64>,
    /// SPA count `n` shared by all arrays of the file, if any message or the ring sets it.
    pub n_spas: Option<usize>,
    /// The ring geometry from the `rispa.ring` record, if the file has one.
    pub ring: Option<RingGeometry>,
    /// Whether the file had a summary section (else it was read by a linear scan only).
    pub has_summary: bool,
}

/// Reads a rispa trajectory file.
///
/// The summary, when the file has one, is read first so that a foreign file
/// is rejected before any message is decoded; then one linear pass over the
/// data section (chunk CRCs checked) collects the messages, metadata and
/// attachments. A file without a summary is read by the linear pass alone.
///
/// # Errors
/// - [`Error::Io`] if the file cannot be read;
/// - [`Error::Truncated`] if it starts like an MCAP file but is cut short or damaged;
/// - [`Error::NotRispa`] if it is not MCAP at all, has no `/rispa/command`
///   channel, or a rispa topic carries another schema or encoding, or arrays
///   of different lengths;
/// - [`Error::Json`] if a rispa message does not decode.
pub fn read(path: impl AsRef<Path>) -> Result<Recording> {
    let path = path.as_ref();
    let bytes = crate::input::read(path).map_err(|e| Error::io(path, e))?;
    read_bytes(path, &bytes)
}

/// Reads a rispa trajectory file already in memory; `path` only names it in errors.
///
/// # Errors
/// As [`read`].
pub fn read_bytes(path: impl AsRef<Path>, bytes: &[u8]) -> Result<Recording> {
    let path = path.as_ref();
    check_start(path, bytes)?;
    let summary = Summary::read(bytes).map_err(|e| truncated(path, describe(&e)))?;
    let mut reader = Reader {
        path,
        recording: Recording {
            path: path.to_path_buf(),
            has_summary: summary.is_some(),
            ..Recording::default()
        },
        schemas: HashMap::new(),
        channels: HashMap::new(),
        topics: BTreeSet::new(),
    };
    if let Some(summary) = &summary {
        reader.summary_channels(summary)?;
    }
    reader.scan(bytes)?;
    reader.require_command()?;
    if let Some(stats) = summary.as_ref().and_then(|s| s.stats.as_ref()) {
        let found: u64 = reader.recording.topic_counts.values().sum();
        if found != stats.message_count {
            return Err(truncated(
                path,
                format!(
                    "the summary counts {} messages but the data section holds {found}",
                    stats.message_count
                ),
            ));
        }
    }
    reader.finish()
}

/// That `bytes` start as an MCAP file whose top-level records fit in it.
///
/// # Errors
/// [`Error::Truncated`] for an empty, cut or damaged start, [`Error::NotRispa`] without the magic.
fn check_start(path: &Path, bytes: &[u8]) -> Result<()> {
    if bytes.is_empty() {
        return Err(truncated(path, "the file is empty".into()));
    }
    if !bytes.starts_with(MAGIC) {
        if MAGIC.starts_with(bytes) {
            return Err(truncated(
                path,
                format!("it ends after {} bytes", bytes.len()),
            ));
        }
        return Err(Error::NotRispa {
            path: path.to_path_buf(),
            why: "it is not an MCAP file (no MCAP magic at the start)".into(),
        });
    }
    if !crate::lengths::top_level_fits(bytes) {
        return Err(truncated(path, crate::lengths::DAMAGED.into()));
    }
    if let Some(why) = crate::lengths::oversized(bytes) {
        return Err(Error::Oversized {
            path: path.to_path_buf(),
            why,
        });
    }
    Ok(())
}

/// [`Error::Truncated`] of the file at `path`.
fn truncated(path: &Path, why: String) -> Error {
    Error::Truncated {
        path: path.to_path_buf(),
        why,
    }
}

/// The text of an MCAP read error, with a plain word for the common cases.
fn describe(error: &McapError) -> String {
    match error {
        McapError::BadMagic | McapError::BadFooter => {
            "it has no MCAP footer (cut short, e.g. the writer was killed)".into()
        }
        McapError::UnexpectedEof => "it ends in the middle of a record".into(),
        McapError::UnsupportedCompression(kind) => format!(
            "a chunk is compressed with {kind}, which this rispa does not read (it reads zstd and uncompressed chunks; convert the file, e.g. with the mcap CLI's `mcap compress --compression zstd`)"
        ),
        other => chain(other),
    }
}

struct Reader<'a> {
    path: &'a Path,
    recording: Recording,
    /// Schema id to (name, encoding).
    schemas: HashMap<u16, (String, String)>,
    /// Channel id to its topic (`None` for a foreign topic).
    channels: HashMap<u16, (String, Option<Topic>)>,
    /// Topics of all channels seen.
    topics: BTreeSet<String>,
}

/// Whether to read on after a record.
#[derive(PartialEq, Eq)]
enum Flow {
    Continue,
    Stop,
}

impl Reader<'_> {
    /// Takes in one record of the data section.
    fn record(&mut self, record: Record<'_>) -> Result<Flow> {
        match record {
            Record::Schema { header, .. } => {
                self.schemas
                    .insert(header.id, (header.name, header.encoding));
            }
            Record::Channel(channel) => {
                let schema = match channel.schema_id {
                    0 => None,
                    id => Some(self.schemas.get(&id).cloned().ok_or_else(|| {
                        truncated(
                            self.path,
                            format!(
                                "channel {} refers to schema {id}, which is not defined",
                                channel.topic
                            ),
                        )
                    })?),
                };
                self.add_channel(
                    channel.id,
                    &channel.topic,
                    &channel.message_encoding,
                    schema,
                )?;
            }
            Record::Message { header, data } => {
                self.message(header.channel_id, header.log_time, &data)?;
            }
            Record::Metadata(metadata) => {
                self.recording
                    .metadata
                    .insert(metadata.name, metadata.metadata);
            }
            Record::Attachment { header, data, .. } => {
                self.recording.attachments.push(RecordedAttachment {
                    name: header.name,
                    media_type: header.media_type,
                    log_time_ns: header.log_time,
                    data: data.into_owned(),
                });
            }
            // The summary repeats what the data section said.
            Record::DataEnd(_) => return Ok(Flow::Stop),
            _ => {}
        }
        Ok(Flow::Continue)
    }

    /// Takes in the channels of the summary; a summary with channels must have the command's.
    fn summary_channels(&mut self, summary: &Summary) -> Result<()> {
        for channel in summary.channels.values() {
            let schema = channel
                .schema
                .as_ref()
                .map(|s| (s.name.clone(), s.encoding.clone()));
            self.add_channel(
                channel.id,
                &channel.topic,
                &channel.message_encoding,
                schema,
            )?;
        }
        if !summary.channels.is_empty() {
            self.require_command()?;
        }
        Ok(())
    }

    /// One pass over the records of `bytes`, chunks decompressed and their
    /// CRCs checked before any of their records is used, up to the data end.
    fn scan(&mut self, bytes: &[u8]) -> Result<()> {
        let path = self.path;
        // The length limit keeps a corrupt length field from allocating absurd
        // amounts of memory before the damage is noticed.
        let record_length_limit = RECORD_LENGTH_LIMIT_BYTES.max(bytes.len());
        let mut linear = LinearReader::new_with_options(
            LinearReaderOptions::default()
                .with_validate_chunk_crcs(true)
                .with_prevalidate_chunk_crcs(true)
                .with_record_length_limit(record_length_limit),
        );
        let mut remaining = bytes;
        while let Some(event) = linear.next_event() {
            match event.map_err(|e| truncated(path, describe(&e)))? {
                LinearReadEvent::ReadRequest(wanted) => {
                    let length = wanted.min(remaining.len());
                    linear.insert(length).copy_from_slice(&remaining[..length]);
                    linear.notify_read(length);
                    remaining = &remaining[length..];
                }
                LinearReadEvent::Record { data, opcode } => {
                    if !crate::lengths::fields_fit(opcode, data) {
                        return Err(truncated(path, crate::lengths::DAMAGED.into()));
                    }
                    let record =
                        parse_record(opcode, data).map_err(|e| truncated(path, describe(&e)))?;
                    if self.record(record)? == Flow::Stop {
                        break;
                    }
                }
            }
        }
        Ok(())
    }

    fn not_rispa(&self, why: String) -> Error {
        Error::NotRispa {
            path: self.path.to_path_buf(),
            why,
        }
    }

    /// Records a channel, checking that a rispa topic has its schema and JSON encoding.
    fn add_channel(
        &mut self,
        id: u16,
        topic_name: &str,
        message_encoding: &str,
        schema: Option<(String, String)>,
    ) -> Result<()> {
        let topic = Topic::from_name(topic_name);
        if let Some(topic) = topic {
            let expected = topic.schema_name();
            match &schema {
                None => {
                    return Err(self.not_rispa(format!(
                        "channel {topic_name} has no schema, expected {expected}"
                    )))
                }
                Some((name, _)) if name != expected => {
                    return Err(self.not_rispa(format!(
                        "channel {topic_name} has schema {name}, expected {expected}"
                    )))
                }
                Some((_, encoding)) if encoding != "jsonschema" => {
                    return Err(self.not_rispa(format!(
                        "channel {topic_name} has a {encoding:?} schema, expected jsonschema"
                    )))
                }
                Some(_) => {}
            }
            if message_encoding != "json" {
                return Err(self.not_rispa(format!(
                    "channel {topic_name} is encoded as {message_encoding:?}, expected json"
                )));
            }
        }
        self.topics.insert(topic_name.to_string());
        self.channels.insert(id, (topic_name.to_string(), topic));
        Ok(())
    }

    fn require_command(&self) -> Result<()> {
        if self.topics.contains(Topic::Command.name()) {
            Ok(())
        } else {
            Err(self.not_rispa(format!("no {} channel", Topic::Command.name())))
        }
    }

    fn message(&mut self, channel_id: u16, log_time_ns: u64, data: &[u8]) -> Result<()> {
        let Some((topic_name, topic)) = self.channels.get(&channel_id).cloned() else {
            return Err(truncated(
                self.path,
                format!("a message refers to channel {channel_id}, which is not defined"),
            ));
        };
        *self
            .recording
            .topic_counts
            .entry(topic_name.clone())
            .or_insert(0) += 1;
        let start = self
            .recording
            .message_start_time_ns
            .get_or_insert(log_time_ns);
        *start = (*start).min(log_time_ns);
        let end = self
            .recording
            .message_end_time_ns
            .get_or_insert(log_time_ns);
        *end = (*end).max(log_time_ns);
        match topic {
            None => Ok(()),
            Some(Topic::Reference) => self.store(Topic::Reference, data, |r| &mut r.reference),
            Some(Topic::Command) => self.store(Topic::Command, data, |r| &mut r.command),
            Some(Topic::State) => self.store(Topic::State, data, |r| &mut r.state),
            Some(Topic::Truth) => self.store(Topic::Truth, data, |r| &mut r.truth),
            Some(Topic::Sensors) => self.store(Topic::Sensors, data, |r| &mut r.sensors),
            Some(Topic::Scene) => {
                self.recording.scene_count += 1;
                Ok(())
            }
            Some(Topic::Log) => {
                let log = serde_json::from_slice(data).map_err(|source| Error::Json {
                    path: self.path.to_path_buf(),
                    topic: topic_name,
                    source,
                })?;
                self.recording.log.push(log);
                Ok(())
            }
        }
    }

    /// Decodes a rispa message of `topic` into the list `into` picks of the recording.
    fn store<T: Body + DeserializeOwned>(
        &mut self,
        topic: Topic,
        data: &[u8],
        into: impl FnOnce(&mut Recording) -> &mut Vec<Stamped<T>>,
    ) -> Result<()> {
        let message = self.decode(topic, data)?;
        into(&mut self.recording).push(message);
        Ok(())
    }

    /// Decodes a rispa message and checks its arrays against the file's SPA count.
    fn decode<T: Body + DeserializeOwned>(
        &mut self,
        topic: Topic,
        data: &[u8],
    ) -> Result<Stamped<T>> {
        let message: Stamped<T> = serde_json::from_slice(data).map_err(|source| Error::Json {
            path: self.path.to_path_buf(),
            topic: topic.name().into(),
            source,
        })?;
        message
            .data
            .check(&mut Checker {
                topic: topic.name(),
                n_spas: &mut self.recording.n_spas,
            })
            .map_err(|e| Error::NotRispa {
                path: self.path.to_path_buf(),
                why: e.to_string(),
            })?;
        Ok(message)
    }

    fn finish(mut self) -> Result<Recording> {
        let rispa = self.recording.metadata.get(RISPA_METADATA);
        self.recording.start_time_ns = match rispa.and_then(|m| m.get(START_TIME_KEY)) {
            Some(text) => text.parse().map_err(|_| {
                self.not_rispa(format!(
                    "metadata {RISPA_METADATA}.{START_TIME_KEY} = {text:?} is not a whole number of ns"
                ))
            })?,
            None => self.recording.message_start_time_ns.unwrap_or(0),
        };
        if let Some(values) = self.recording.metadata.get(RING_METADATA) {
            let ring = parse_ring(values).map_err(|why| {
                self.not_rispa(format!("metadata {RING_METADATA} is malformed: {why}"))
            })?;
            let mut n_spas = self.recording.n_spas;
            Checker {
                topic: RING_METADATA,
                n_spas: &mut n_spas,
            }
            .len("spa_angles_deg", ring.n_spas())
            .map_err(|e| self.not_rispa(e.to_string()))?;
            self.recording.n_spas = n_spas;
            self.recording.ring = Some(ring);
        }
        Ok(self.recording)
    }
}

fn parse_ring(values: &BTreeMap<String, String>) -> std::result::Result<RingGeometry, String> {
    let get = |key: &str| values.get(key).ok_or_else(|| format!("no {key}"));
    let number = |key: &str| -> std::result::Result<f64, String> {
        get(key)?
            .parse::<f64>()
            .map_err(|_| format!("{key} is not a number"))
    };
    let angles_deg: Vec<f64> = serde_json::from_str(get("spa_angles_deg")?)
        .map_err(|_| "spa_angles_deg is not a JSON array of numbers".to_string())?;
    RingGeometry::new(
        mm_to_m(number("lumen_radius_mm")?),
        mm_to_m(number("frame_inner_radius_mm")?),
        angles_deg.iter().map(|a| a.to_radians()).collect(),
    )
    .map_err(|e| e.to_string())
}

impl Recording {
    /// Duration from the first to the last message (s); 0 for an empty file.
    pub fn duration_secs(&self) -> f64 {
        match (self.message_start_time_ns, self.message_end_time_ns) {
            (Some(start), Some(end)) => rispa_core::units::nanos_to_secs(end.saturating_sub(start)),
            _ => 0.0,
        }
    }

    /// Seconds since [`Recording::start_time_ns`] of each message (s).
    pub fn times_secs<T>(&self, messages: &[Stamped<T>]) -> Vec<f64> {
        messages
            .iter()
            .map(|m| m.time_secs_since(self.start_time_ns))
            .collect()
    }

    /// The command pressures as rows, one per message, one column per SPA (kPa).
    pub fn command_matrix_kpa(&self) -> Vec<Vec<f64>> {
        self.command
            .iter()
            .map(|m| m.data.pressure_kpa.clone())
            .collect()
    }

    /// The occlusion of each `/rispa/state` message as rows (ratio 0 … 1).
    pub fn state_occlusion_matrix(&self) -> Vec<Vec<f64>> {
        self.state
            .iter()
            .map(|m| m.data.occlusion.clone())
            .collect()
    }

    /// The distinct `repeat` indices found on any rispa topic, sorted.
    pub fn repeats(&self) -> Vec<u32> {
        let mut repeats = BTreeSet::new();
        repeats.extend(self.reference.iter().filter_map(|m| m.data.repeat));
        repeats.extend(self.command.iter().filter_map(|m| m.data.repeat));
        repeats.extend(self.state.iter().filter_map(|m| m.data.repeat));
        repeats.extend(self.truth.iter().filter_map(|m| m.data.repeat));
        repeats.extend(self.sensors.iter().filter_map(|m| m.data.repeat));
        repeats.into_iter().collect()
    }

    /// Rebuilds the [`Trajectory`] of a file written by [`crate::write_trajectory`] (SI units).
    ///
    /// Samples pair the k-th reference, command and state messages; events
    /// come from the log lines whose name [`parse_event_log_name`] knows. The
    /// rate is the `rate_hz` key of the `rispa` metadata if present, else the
    /// inverse of the median command interval (0 with fewer than two).
    ///
    /// # Errors
    /// [`Error::NotRispa`] if the file has no `rispa.ring` record, or its
    /// reference, command and state messages do not pair up (counts or
    /// timestamps differ).
    pub fn to_trajectory(&self) -> Result<Trajectory> {
        let not_rispa = |why: String| Error::NotRispa {
            path: self.path.clone(),
            why,
        };
        let ring = self.ring.as_ref().ok_or_else(|| {
            not_rispa(format!(
                "no {RING_METADATA} metadata, so no trajectory geometry"
            ))
        })?;
        let (n_ref, n_cmd, n_state) = (self.reference.len(), self.command.len(), self.state.len());
        if n_ref != n_cmd || n_cmd != n_state {
            return Err(not_rispa(format!(
                "{n_ref} reference, {n_cmd} command and {n_state} state messages do not pair up into samples"
            )));
        }
        let to_m = |values: &[f64]| values.iter().map(|&v| mm_to_m(v)).collect::<Vec<f64>>();
        let mut samples = Vec::with_capacity(n_cmd);
        for (k, ((reference, command), state)) in self
            .reference
            .iter()
            .zip(&self.command)
            .zip(&self.state)
            .enumerate()
        {
            if reference.timestamp != command.timestamp || command.timestamp != state.timestamp {
                return Err(not_rispa(format!(
                    "sample {k}: reference, command and state timestamps differ"
                )));
            }
            samples.push(Sample {
                time_secs: command.time_secs_since(self.start_time_ns),
                reference_occlusion: reference.data.occlusion.clone(),
                reference_displacement_m: to_m(&reference.data.displacement_mm),
                pressure_pa: command
                    .data
                    .pressure_kpa
                    .iter()
                    .map(|&p| kpa_to_pa(p))
                    .collect(),
                clamped: state.data.clamped.clone(),
                displacement_m: to_m(&state.data.displacement_mm),
                // mm/s to m/s is the same factor as mm to m.
                velocity_m_per_s: to_m(&state.data.velocity_mm_s),
                occlusion: state.data.occlusion.clone(),
            });
        }
        let events = self
            .log
            .iter()
            .filter_map(|log| {
                parse_event_log_name(&log.name).map(|(kind, spa)| Event {
                    time_secs: Stamped {
                        timestamp: log.timestamp,
                        data: (),
                    }
                    .time_secs_since(self.start_time_ns),
                    kind,
                    spa,
                    message: log.message.clone(),
                })
            })
            .collect();
        let rate_hz = self
            .metadata
            .get(RISPA_METADATA)
            .and_then(|m| m.get("rate_hz"))
            .and_then(|text| text.parse::<f64>().ok())
            .unwrap_or_else(|| median_rate_hz(&self.times_secs(&self.command)));
        Ok(Trajectory {
            lumen_radius_m: ring.lumen_radius_m,
            spa_angles_rad: ring.spa_angles_rad.clone(),
            rate_hz,
            samples,
            events,
        })
    }

    /// The trajectory with its provenance and attachments, so that writing
    /// it copies the file (see [`Recording::to_trajectory`]).
    ///
    /// # Errors
    /// As [`Recording::to_trajectory`].
    pub fn to_trajectory_file(&self) -> Result<crate::file::TrajectoryFile> {
        let trajectory = self.to_trajectory()?;
        let provenance = crate::provenance::Provenance::from_record(
            &self
                .metadata
                .get(RISPA_METADATA)
                .cloned()
                .unwrap_or_default(),
        );
        let attachments = self
            .attachments
            .iter()
            .map(|a| crate::provenance::Attachment::new(&a.name, &a.media_type, a.data.clone()))
            .collect();
        Ok(crate::file::TrajectoryFile {
            trajectory,
            provenance,
            attachments,
        })
    }
}

#[cfg(test)]
#[allow(clippy::too_many_lines)] // a test spells out its cases in full
mod tests {
    use super::*;

    #[test]
    fn non_mcap_bytes_are_rejected_in_one_line() {
        let err = read_bytes("x.mcap", b"hello, this is not mcap").unwrap_err();
        assert!(matches!(err, Error::NotRispa { .. }));
        assert_eq!(
            err.to_string(),
            "x.mcap is not a rispa trajectory: it is not an MCAP file (no MCAP magic at the start)"
        );
        let err = read_bytes("x.mcap", &MAGIC[..3]).unwrap_err();
        assert!(matches!(err, Error::Truncated { .. }), "{err}");
        let err = read_bytes("x.mcap", b"").unwrap_err();
        assert!(matches!(err, Error::Truncated { .. }), "{err}");
        let err = read_bytes("x.mcap", MAGIC).unwrap_err();
        assert!(matches!(err, Error::Truncated { .. }), "{err}");
    }

    /// A small valid file: two channels, metadata, an attachment, a few chunks.
    fn small_file() -> Vec<u8> {
        use crate::{Command, LogLevel, State, StateTopic, TrajectoryWriter};
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("small.mcap");
        let mut writer = TrajectoryWriter::create(&path, 1_000_000_000).unwrap();
        writer
            .attach("config.toml", "application/toml", b"a = 1")
            .unwrap();
        for k in 0..30 {
            let t = f64::from(k) * 0.05;
            let command = Command {
                pressure_kpa: vec![f64::from(k), 1.0, 2.0],
                repeat: Some(0),
                phase: None,
            };
            writer.write_command(t, &command).unwrap();
            let state = State {
                occlusion: vec![0.1; 3],
                displacement_mm: vec![2.5; 3],
                velocity_mm_s: vec![0.0; 3],
                pressure_kpa: vec![1.0; 3],
                clamped: vec![false; 3],
                repeat: Some(0),
                phase: None,
            };
            writer.write_state(StateTopic::Truth, t, &state).unwrap();
            if k % 10 == 0 {
                writer.flush().unwrap();
            }
        }
        writer
            .write_log(2.0, LogLevel::Info, "rispa.vent", "vent")
            .unwrap();
        writer.finish().unwrap();
        std::fs::read(&path).unwrap()
    }

    #[test]
    fn damaged_files_give_one_line_errors_and_never_panic() {
        let bytes = small_file();
        assert_eq!(read_bytes("ok.mcap", &bytes).unwrap().truth.len(), 30);
        // xorshift64: deterministic, no dependency.
        let mut state = 0x9e37_79b9_7f4a_7c15_u64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        let mut rejected = 0;
        for round in 0..400 {
            let mut damaged = bytes.clone();
            if round % 2 == 0 {
                let length = (next() as usize) % damaged.len();
                damaged.truncate(length);
            } else {
                for _ in 0..1 + next() % 4 {
                    let at = (next() as usize) % damaged.len();
                    damaged[at] ^= 1 << (next() % 8);
                }
            }
            let outcome = std::panic::catch_unwind(|| read_bytes("damaged.mcap", &damaged));
            match outcome {
                Err(_) => panic!("read_bytes panicked in round {round}"),
                Ok(Ok(_)) => {}
                Ok(Err(err)) => {
                    rejected += 1;
                    let text = err.to_string();
                    assert!(!text.contains('\n'), "round {round}: {text}");
                    assert!(text.contains("damaged.mcap"), "round {round}: {text}");
                }
            }
        }
        // Every truncation is refused; most bit flips are caught by a CRC.
        assert!(
            rejected >= 300,
            "only {rejected} of 400 damaged files were refused"
        );
    }

    #[test]
    fn ring_metadata_parses_or_says_why() {
        let mut values = BTreeMap::from([
            ("n_spas".to_string(), "2".to_string()),
            ("lumen_radius_mm".to_string(), "25".to_string()),
            ("frame_inner_radius_mm".to_string(), "26".to_string()),
            ("spa_angles_deg".to_string(), "[0.0, 180.0]".to_string()),
        ]);
        let ring = parse_ring(&values).unwrap();
        assert_eq!(ring.n_spas(), 2);
        assert!((ring.lumen_radius_m - 0.025).abs() < 1e-15);
        assert!((ring.spa_angles_rad[1] - std::f64::consts::PI).abs() < 1e-12);
        values.insert("lumen_radius_mm".into(), "wide".into());
        assert_eq!(
            parse_ring(&values).unwrap_err(),
            "lumen_radius_mm is not a number"
        );
    }

    /// A file written with the mcap crate itself: one channel per
    /// (topic, schema name, schema encoding, message encoding), each with the
    /// one message `payload` (a schema name of "" gives the channel no schema).
    fn raw_file(channels: &[(&str, &str, &str, &str)], payload: &[u8], summary: bool) -> Vec<u8> {
        let options = mcap::WriteOptions::new()
            .emit_summary_records(summary)
            .emit_summary_offsets(summary)
            .emit_statistics(summary)
            .emit_chunk_indexes(summary)
            .emit_message_indexes(summary)
            .emit_attachment_indexes(summary)
            .emit_metadata_indexes(summary)
            .repeat_channels(summary)
            .repeat_schemas(summary);
        let mut writer = options.create(std::io::Cursor::new(Vec::new())).unwrap();
        for (k, (topic, schema, schema_encoding, encoding)) in channels.iter().enumerate() {
            let schema_id = if schema.is_empty() {
                0
            } else {
                writer.add_schema(schema, schema_encoding, b"{}").unwrap()
            };
            let channel = writer
                .add_channel(schema_id, topic, encoding, &BTreeMap::new())
                .unwrap();
            let header = mcap::records::MessageHeader {
                channel_id: channel,
                sequence: k as u32,
                log_time: 1_000_000_000,
                publish_time: 1_000_000_000,
            };
            writer.write_to_known_channel(&header, payload).unwrap();
        }
        writer.finish().unwrap();
        writer.into_inner().into_inner()
    }

    fn command_payload() -> Vec<u8> {
        serde_json::to_vec(&Stamped {
            timestamp: crate::Timestamp { sec: 1, nsec: 0 },
            data: Command {
                pressure_kpa: vec![1.0, 2.0],
                repeat: None,
                phase: None,
            },
        })
        .unwrap()
    }

    fn why_not(bytes: &[u8]) -> String {
        match read_bytes("raw.mcap", bytes).unwrap_err() {
            Error::NotRispa { why, .. } => why,
            other => panic!("not a NotRispa error: {other}"),
        }
    }

    /// A rispa topic must carry its own schema, as JSON Schema, in JSON; a
    /// foreign topic may carry anything; there must be a command channel.
    #[test]
    fn each_rispa_channel_is_checked_for_its_schema_and_encoding() {
        let command = Topic::Command.name();
        let schema = Topic::Command.schema_name();
        let payload = command_payload();
        for summary in [true, false] {
            let good = raw_file(
                &[(command, schema, "jsonschema", "json")],
                &payload,
                summary,
            );
            let recording = read_bytes("raw.mcap", &good).unwrap();
            assert_eq!(recording.has_summary, summary);
            assert_eq!(recording.command.len(), 1, "summary: {summary}");
            assert_eq!(recording.command[0].data.pressure_kpa, vec![1.0, 2.0]);
            assert_eq!(recording.path, PathBuf::from("raw.mcap"));
            let cases = [
                (
                    (command, "rispa.Other", "jsonschema", "json"),
                    format!("channel {command} has schema rispa.Other, expected {schema}"),
                ),
                (
                    (command, schema, "protobuf", "json"),
                    format!("channel {command} has a \"protobuf\" schema, expected jsonschema"),
                ),
                (
                    (command, schema, "jsonschema", "cbor"),
                    format!("channel {command} is encoded as \"cbor\", expected json"),
                ),
                (
                    (command, "", "", "json"),
                    format!("channel {command} has no schema, expected {schema}"),
                ),
            ];
            for (channel, want) in cases {
                assert_eq!(why_not(&raw_file(&[channel], &payload, summary)), want);
            }
            // A foreign topic beside the command channel is counted, not decoded.
            let mixed = raw_file(
                &[
                    (command, schema, "jsonschema", "json"),
                    ("/camera", "Image", "ros2msg", "cdr"),
                ],
                &payload,
                summary,
            );
            let recording = read_bytes("raw.mcap", &mixed).unwrap();
            assert_eq!(
                recording.topic_counts,
                BTreeMap::from([(command.to_string(), 1), ("/camera".to_string(), 1)])
            );
        }
        // Without a command channel the file is refused, and (with a summary)
        // before any message is decoded: this state message is not JSON.
        let state = Topic::State.name();
        let foreign = raw_file(
            &[(state, Topic::State.schema_name(), "jsonschema", "json")],
            b"not json",
            true,
        );
        assert_eq!(why_not(&foreign), format!("no {command} channel"));
        let foreign = raw_file(&[("/camera", "Image", "ros2msg", "cdr")], b"", false);
        assert_eq!(why_not(&foreign), format!("no {command} channel"));
    }

    /// A file cut short or compressed in a way rispa does not read says so in words.
    #[test]
    fn read_errors_are_described_in_words() {
        let bytes = small_file();
        let cut = &bytes[..bytes.len() - 40];
        let text = read_bytes("cut.mcap", cut).unwrap_err().to_string();
        assert!(
            text.contains("cut short") || text.contains("ends in the middle of a record"),
            "{text}"
        );
        assert_eq!(
            describe(&McapError::UnexpectedEof),
            "it ends in the middle of a record"
        );
        assert!(describe(&McapError::BadFooter).contains("no MCAP footer"));
        let lz4 = describe(&McapError::UnsupportedCompression("lz4".into()));
        assert!(
            lz4.contains("compressed with lz4") && lz4.contains("zstd"),
            "{lz4}"
        );
    }

    /// Everything a writer puts in a file comes back from the reader, and the
    /// recording's views of it are what was written.
    #[test]
    fn a_recording_holds_what_the_writer_wrote() {
        use crate::{LogLevel, StateTopic, TrajectoryWriter};
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("all.mcap");
        let start_ns = 1_700_000_000_123_456_789;
        let mut writer = TrajectoryWriter::create(&path, start_ns).unwrap();
        assert_eq!(writer.path(), Some(path.as_path()));
        assert_eq!(writer.start_time_ns(), Some(start_ns));
        assert_eq!(writer.n_spas(), None);
        writer
            .attach("config.toml", "application/toml", b"n = 2")
            .unwrap();
        let ring = RingGeometry::new(0.02, 0.021, vec![0.0, std::f64::consts::PI]).unwrap();
        writer.set_ring(&ring).unwrap();
        assert_eq!(writer.n_spas(), Some(2));
        let state = |k: u32, repeat: u32| State {
            occlusion: vec![0.1 * f64::from(k), 0.2],
            displacement_mm: vec![1.0, 2.0],
            velocity_mm_s: vec![0.5, -0.5],
            pressure_kpa: vec![3.0, 4.0],
            clamped: vec![false, k == 2],
            repeat: Some(repeat),
            phase: None,
        };
        for k in 0..4_u32 {
            let t = f64::from(k) * 0.1;
            let reference = Reference {
                occlusion: vec![0.3, 0.4],
                displacement_mm: vec![6.0, 8.0],
                repeat: Some(7),
                phase: None,
            };
            writer.write_reference(t, &reference).unwrap();
            let command = Command {
                pressure_kpa: vec![10.0 * f64::from(k), -1.0],
                repeat: Some(k % 3),
                phase: None,
            };
            writer.write_command(t, &command).unwrap();
            writer
                .write_state(StateTopic::State, t, &state(k, 5))
                .unwrap();
            writer
                .write_state(StateTopic::Truth, t, &state(k, 6))
                .unwrap();
            let sensors = Sensors {
                counts: vec![100, 200],
                occlusion: vec![0.1, 0.2],
                pressure_kpa: vec![3.0, 4.0],
                valid: None,
                repeat: Some(8),
                phase: None,
            };
            writer.write_sensors(t, &sensors).unwrap();
            writer.write_scene(t, &ring, &[0.001, 0.002]).unwrap();
        }
        writer
            .write_log(0.5, LogLevel::Warning, "rispa.note", "late")
            .unwrap();
        writer.finish().unwrap();

        let recording = read(&path).unwrap();
        assert_eq!(recording.path, path);
        assert!(recording.has_summary);
        assert_eq!(recording.start_time_ns, start_ns);
        assert_eq!(recording.n_spas, Some(2));
        assert_eq!(recording.ring.as_ref().unwrap().n_spas(), 2);
        assert_eq!(
            recording.attachments,
            vec![RecordedAttachment {
                name: "config.toml".into(),
                media_type: "application/toml".into(),
                log_time_ns: start_ns,
                data: b"n = 2".to_vec(),
            }]
        );
        let counts: Vec<(&str, u64)> = recording
            .topic_counts
            .iter()
            .map(|(topic, count)| (topic.as_str(), *count))
            .collect();
        assert_eq!(
            counts,
            vec![
                ("/rispa/command", 4),
                ("/rispa/log", 1),
                ("/rispa/reference", 4),
                ("/rispa/scene", 4),
                ("/rispa/sensors", 4),
                ("/rispa/state", 4),
                ("/rispa/truth", 4),
            ]
        );
        assert_eq!(recording.scene_count, 4);
        assert_eq!(recording.log.len(), 1);
        assert_eq!(recording.log[0].message, "late");
        assert_eq!((recording.truth.len(), recording.sensors.len()), (4, 4));
        assert!((recording.duration_secs() - 0.5).abs() < 1e-12);
        let times = recording.times_secs(&recording.command);
        for (k, t) in times.iter().enumerate() {
            assert!((t - 0.1 * k as f64).abs() < 1e-9, "{times:?}");
        }
        assert_eq!(times.len(), 4);
        assert_eq!(
            recording.command_matrix_kpa(),
            vec![
                vec![0.0, -1.0],
                vec![10.0, -1.0],
                vec![20.0, -1.0],
                vec![30.0, -1.0]
            ]
        );
        let occlusion = recording.state_occlusion_matrix();
        assert_eq!(occlusion.len(), 4);
        for (k, row) in occlusion.iter().enumerate() {
            assert_eq!(row, &state(k as u32, 5).occlusion);
        }
        // Each topic's repeat indices: command 0..=2, state 5, truth 6,
        // reference 7, sensors 8.
        assert_eq!(recording.repeats(), vec![0, 1, 2, 5, 6, 7, 8]);
        // An empty file lasts no time.
        assert_eq!(Recording::default().duration_secs(), 0.0);
    }

    /// A trajectory comes back sample for sample; messages that do not pair
    /// up into samples are refused, saying how.
    #[test]
    fn a_trajectory_comes_back_or_the_reason_it_cannot() {
        use rispa_core::trajectory::EventKind;
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("trajectory.mcap");
        let n = 2;
        let samples: Vec<Sample> = (0..5)
            .map(|k| {
                let x = f64::from(k);
                Sample {
                    time_secs: 0.05 * x,
                    reference_occlusion: vec![0.5; n],
                    reference_displacement_m: vec![0.01; n],
                    pressure_pa: vec![1000.0 * x, 2500.0],
                    clamped: vec![k == 3, false],
                    displacement_m: vec![0.001 * x, 0.002],
                    velocity_m_per_s: vec![0.01, -0.01 * x],
                    occlusion: vec![0.05 * x, 0.1],
                }
            })
            .collect();
        let trajectory = Trajectory {
            lumen_radius_m: 0.02,
            spa_angles_rad: vec![0.0, std::f64::consts::PI],
            rate_hz: 20.0,
            samples,
            events: vec![
                Event {
                    time_secs: 0.1,
                    kind: EventKind::Clamp,
                    spa: Some(1),
                    message: "clamped".into(),
                },
                // Between two samples: written between them.
                Event {
                    time_secs: 0.07,
                    kind: EventKind::ClampRelease,
                    spa: Some(0),
                    message: "released".into(),
                },
            ],
        };
        crate::write_trajectory(&path, &trajectory, 5_000_000_000, &BTreeMap::new(), &[]).unwrap();
        let recording = read(&path).unwrap();
        let back = recording.to_trajectory().unwrap();
        assert_eq!(back.samples.len(), 5);
        assert_eq!(back.events.len(), 2);
        assert_eq!(back.events[0].kind, EventKind::ClampRelease);
        assert_eq!(back.events[1].kind, EventKind::Clamp);
        assert_eq!(back.events[1].spa, Some(1));
        assert_eq!(back.events[1].message, "clamped");
        assert!((back.events[0].time_secs - 0.07).abs() < 1e-9);
        assert!((back.events[1].time_secs - 0.1).abs() < 1e-9);
        assert!((back.rate_hz - 20.0).abs() < 1e-9, "{}", back.rate_hz);
        let close = |a: &[f64], b: &[f64]| {
            a.iter()
                .zip(b)
                .all(|(x, y)| (x - y).abs() <= 1e-12 * y.abs().max(1.0))
        };
        for (got, want) in back.samples.iter().zip(&trajectory.samples) {
            assert!((got.time_secs - want.time_secs).abs() < 1e-9);
            assert!(close(&got.pressure_pa, &want.pressure_pa), "{got:?}");
            assert!(close(&got.displacement_m, &want.displacement_m), "{got:?}");
            assert!(
                close(&got.velocity_m_per_s, &want.velocity_m_per_s),
                "{got:?}"
            );
            assert!(close(&got.occlusion, &want.occlusion), "{got:?}");
            assert!(
                close(&got.reference_occlusion, &want.reference_occlusion),
                "{got:?}"
            );
            assert!(
                close(
                    &got.reference_displacement_m,
                    &want.reference_displacement_m
                ),
                "{got:?}"
            );
            assert_eq!(got.clamped, want.clamped);
        }
        let refused = |recording: &Recording| match recording.to_trajectory().unwrap_err() {
            Error::NotRispa { why, .. } => why,
            other => panic!("{other}"),
        };
        let mut short = recording.clone();
        short.state.pop();
        assert_eq!(
            refused(&short),
            "5 reference, 5 command and 4 state messages do not pair up into samples"
        );
        let mut short = recording.clone();
        short.reference.pop();
        assert_eq!(
            refused(&short),
            "4 reference, 5 command and 5 state messages do not pair up into samples"
        );
        let late = |mut t: crate::Timestamp| {
            t.nsec += 1;
            t
        };
        let mut skewed = recording.clone();
        skewed.state[2].timestamp = late(skewed.state[2].timestamp);
        assert_eq!(
            refused(&skewed),
            "sample 2: reference, command and state timestamps differ"
        );
        let mut skewed = recording.clone();
        skewed.reference[3].timestamp = late(skewed.reference[3].timestamp);
        assert_eq!(
            refused(&skewed),
            "sample 3: reference, command and state timestamps differ"
        );
        let mut flat = recording.clone();
        flat.ring = None;
        assert!(refused(&flat).contains("no rispa.ring metadata"));
        // Without the rate in the metadata it is the median command rate.
        let mut unrated = recording.clone();
        unrated.metadata.remove(RISPA_METADATA);
        assert!((unrated.to_trajectory().unwrap().rate_hz - 20.0).abs() < 1e-6);
    }
}
