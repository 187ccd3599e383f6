//! Recovering a recording cut short by a hard kill or a power loss.
//!
//! A writer flushes its chunks at least once a second of recording
//! ([`crate::TrajectoryWriter::flush`]), so a file that lost its end still
//! holds every chunk written before. [`recover`] reads such a file record by
//! record — schemas, channels, messages (chunk CRCs checked), metadata and
//! attachments — until the first record that is cut or damaged, and writes
//! what it found as a new, finished file (with summary and indexes) through
//! [`crate::output::FileOutput`]. It works on any MCAP file, not only rispa's:
//! records are copied as they are, topics and schemas included.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use mcap::records::{MessageHeader, Record};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use mcap::{parse_record, Attachment, WriteOptions, MAGIC};

use crate::error::{Error, Result};
use crate::output::{FileOutput, Output};

/// What [`recover`] found and wrote.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct RecoveryReport {
    /// The recovered file.
    pub path: PathBuf,
    /// Messages restored.
    pub messages: u64,
    /// Metadata records restored.
    pub metadata: usize,
    /// Attachments restored.
    pub attachments: usize,
    /// Time of the last message restored (ns since the Unix epoch): what
    /// came after it was lost.
    pub last_log_time_ns: Option<u64>,
    /// Whether the broken file was in fact whole (it had its footer).
    pub was_complete: bool,
    /// Why reading stopped, when it stopped before the end.
    pub stopped_because: Option<String>,
}

/// One record kept for the new file.
enum Kept {
    Schema {
        id: u16,
        name: String,
        encoding: String,
        data: Vec<u8>,
    },
    Channel {
        id: u16,
        schema_id: u16,
        topic: String,
        message_encoding: String,
        metadata: BTreeMap<String, String>,
    },
    Message {
        header: MessageHeader,
        data: Vec<u8>,
    },
    Metadata(mcap::records::Metadata),
    Attachment(Attachment<'static>),
}

/// Reads `bytes` record by record until the end or the first bad record.
fn salvage(bytes: &[u8]) -> (Vec<Kept>, bool, Option<String>) {
    let mut kept = Vec::new();
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_validate_chunk_crcs(true)
            .with_record_length_limit(bytes.len().max(1)),
    );
    // The `mcap` crate trusts the lengths inside a chunk: it reads only up
    // to the first record whose lengths do not fit.
    let intact = crate::lengths::intact_prefix(bytes);
    let mut remaining = intact;
    let mut complete = false;
    let mut why = (intact.len() < bytes.len()).then(|| crate::lengths::DAMAGED.to_string());
    while let Some(event) = reader.next_event() {
        match event {
            Err(e) => {
                why = Some(crate::error::chain(&e));
                break;
            }
            Ok(LinearReadEvent::ReadRequest(wanted)) => {
                let length = wanted.min(remaining.len());
                if length == 0 {
                    break;
                }
                reader.insert(length).copy_from_slice(&remaining[..length]);
                reader.notify_read(length);
                remaining = &remaining[length..];
            }
            Ok(LinearReadEvent::Record { data, opcode }) => {
                if !crate::lengths::fields_fit(opcode, data) {
                    why = Some(crate::lengths::DAMAGED.into());
                    break;
                }
                let record = match parse_record(opcode, data) {
                    Ok(record) => record,
                    Err(e) => {
                        why = Some(crate::error::chain(&e));
                        break;
                    }
                };
                match record {
                    Record::Schema { header, data } => kept.push(Kept::Schema {
                        id: header.id,
                        name: header.name,
                        encoding: header.encoding,
                        data: data.into_owned(),
                    }),
                    Record::Channel(c) => kept.push(Kept::Channel {
                        id: c.id,
                        schema_id: c.schema_id,
                        topic: c.topic,
                        message_encoding: c.message_encoding,
                        metadata: c.metadata,
                    }),
                    Record::Message { header, data } => kept.push(Kept::Message {
                        header,
                        data: data.into_owned(),
                    }),
                    Record::Metadata(m) => kept.push(Kept::Metadata(m)),
                    Record::Attachment { header, data, .. } => {
                        kept.push(Kept::Attachment(Attachment {
                            log_time: header.log_time,
                            create_time: header.create_time,
                            name: header.name,
                            media_type: header.media_type,
                            data: std::borrow::Cow::Owned(data.into_owned()),
                        }))
                    }
                    Record::Footer(_) => complete = true,
                    _ => {}
                }
            }
        }
    }
    (kept, complete, why)
}

/// Recovers what `broken` holds into a new file at `output` (see the [module docs](self)).
///
/// # Errors
/// [`Error::Io`] when `broken` cannot be read; [`Error::Unrecoverable`] when
/// it holds not even the MCAP start or no message; the output's and the
/// writer's errors (a failed write leaves no file).
pub fn recover(broken: &Path, output: &Path) -> Result<RecoveryReport> {
    let (kept, was_complete, stopped_because) = read_broken(broken)?;
    let out = FileOutput::create(output)?;
    let mut writer = WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .compression_level(1)
        .use_chunks(true)
        .library(format!("rispa-mcap/{} recover", env!("CARGO_PKG_VERSION")))
        .create(out)
        .map_err(|e| Error::mcap(output, e))?;
    let mut report = RecoveryReport {
        path: output.to_path_buf(),
        messages: 0,
        metadata: 0,
        attachments: 0,
        last_log_time_ns: None,
        was_complete,
        stopped_because,
    };
    match write_kept(&mut writer, &kept, &mut report) {
        Ok(()) => {
            writer.into_inner().complete()?;
            Ok(report)
        }
        Err(e) => {
            writer.into_inner().abandon()?;
            Err(Error::mcap(output, e))
        }
    }
}

/// What `broken` still holds: the records kept, whether it had its footer,
/// and why reading stopped (see [`salvage`]).
///
/// # Errors
/// As [`recover`], before anything is written.
fn read_broken(broken: &Path) -> Result<(Vec<Kept>, bool, Option<String>)> {
    let bytes = std::fs::read(broken).map_err(|e| Error::io(broken, e))?;
    if !bytes.starts_with(MAGIC) {
        return Err(Error::Unrecoverable {
            path: broken.to_path_buf(),
            why: "it does not start as an MCAP file (no magic)".into(),
        });
    }
    let (kept, was_complete, stopped_because) = salvage(&bytes);
    if !kept.iter().any(|k| matches!(k, Kept::Message { .. })) {
        return Err(Error::Unrecoverable {
            path: broken.to_path_buf(),
            why: format!(
                "no complete message{}",
                stopped_because
                    .as_ref()
                    .map(|w| format!(" ({w})"))
                    .unwrap_or_default()
            ),
        });
    }
    Ok((kept, was_complete, stopped_because))
}

/// Writes the `kept` records through `writer` and finishes it, counting
/// into `report`; schemas and channels get the writer's ids, and a message
/// whose channel was lost is dropped.
fn write_kept<W: std::io::Write + std::io::Seek>(
    writer: &mut mcap::Writer<W>,
    kept: &[Kept],
    report: &mut RecoveryReport,
) -> std::result::Result<(), mcap::McapError> {
    let mut schemas: BTreeMap<u16, u16> = BTreeMap::new();
    let mut channels: BTreeMap<u16, u16> = BTreeMap::new();
    for record in kept {
        match record {
            Kept::Schema {
                id,
                name,
                encoding,
                data,
            } => {
                if !schemas.contains_key(id) {
                    schemas.insert(*id, writer.add_schema(name, encoding, data)?);
                }
            }
            Kept::Channel {
                id,
                schema_id,
                topic,
                message_encoding,
                metadata,
            } => {
                if !channels.contains_key(id) {
                    let schema = schemas.get(schema_id).copied().unwrap_or(0);
                    channels.insert(
                        *id,
                        writer.add_channel(schema, topic, message_encoding, metadata)?,
                    );
                }
            }
            Kept::Message { header, data } => {
                // A message whose channel was lost cannot be placed: it is dropped.
                if let Some(&channel_id) = channels.get(&header.channel_id) {
                    writer.write_to_known_channel(
                        &MessageHeader {
                            channel_id,
                            ..*header
                        },
                        data,
                    )?;
                    report.messages += 1;
                    report.last_log_time_ns = Some(header.log_time);
                }
            }
            Kept::Metadata(metadata) => {
                writer.write_metadata(metadata)?;
                report.metadata += 1;
            }
            Kept::Attachment(attachment) => {
                writer.attach(attachment)?;
                report.attachments += 1;
            }
        }
    }
    writer.finish()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Command, TrajectoryWriter};

    #[test]
    fn a_killed_writer_leaves_its_flushed_chunks_and_they_come_back() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.mcap");
        let mut writer = TrajectoryWriter::create(&path, 1_000).unwrap();
        let mut metadata = BTreeMap::new();
        metadata.insert("tool".to_string(), "rispa".to_string());
        writer.set_metadata("rispa", &metadata).unwrap();
        let command = |k: usize| Command {
            pressure_kpa: vec![k as f64; 3],
            repeat: None,
            phase: None,
        };
        for k in 0..100 {
            writer.write_command(k as f64 * 0.05, &command(k)).unwrap();
            if k == 59 {
                writer.flush().unwrap();
            }
        }
        // A hard kill: the writer never finishes, its last chunk never leaves memory.
        let partial = writer.temporary_path().unwrap().to_path_buf();
        std::mem::forget(writer);
        assert!(!path.exists());
        let err = crate::read(&partial).unwrap_err().to_string();
        assert!(err.contains("rispa recover"), "{err}");
        let fixed = dir.path().join("fixed.mcap");
        let report = recover(&partial, &fixed).unwrap();
        assert!(!report.was_complete);
        assert_eq!(report.messages, 60);
        let recording = crate::read(&fixed).unwrap();
        assert_eq!(recording.command.len(), 60);
        assert_eq!(recording.metadata["rispa"]["tool"], "rispa");
        for (k, m) in recording.command.iter().enumerate() {
            assert_eq!(m.data, command(k));
        }
        // A whole file comes back whole.
        let whole = dir.path().join("whole.mcap");
        let mut writer = TrajectoryWriter::create(&whole, 1_000).unwrap();
        for k in 0..10 {
            writer.write_command(k as f64, &command(k)).unwrap();
        }
        writer.finish().unwrap();
        let again = dir.path().join("again.mcap");
        let report = recover(&whole, &again).unwrap();
        assert!(report.was_complete);
        assert_eq!(report.messages, 10);
        // Nothing to recover: one line, no output.
        let junk = dir.path().join("junk.mcap");
        std::fs::write(&junk, b"not mcap").unwrap();
        let none = dir.path().join("none.mcap");
        let err = recover(&junk, &none).unwrap_err().to_string();
        assert!(
            err.contains("nothing to recover") && !err.contains('\n'),
            "{err}"
        );
        assert!(!none.exists());
    }
}
