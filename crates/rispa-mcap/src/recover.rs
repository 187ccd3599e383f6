//! Recovering a recording cut short by a hard kill or a power loss, or damaged.
//!
//! A writer flushes its chunks at least once a second of recording
//! ([`crate::TrajectoryWriter::flush`]), so a file that lost its end still
//! holds every chunk written before. [`recover`] streams such a file record
//! by record — schemas, channels, messages, metadata and attachments — and
//! writes what it found as a new, finished file (with summary and indexes).
//! It works on any MCAP file, not only rispa's: records are copied as they
//! are, topics and schemas included.
//!
//! **Every intact chunk is kept.** Each chunk is checked whole before any of
//! its records is used: its header's lengths agree with each other and with
//! the file, it decompresses to exactly the size it claims (at most
//! [`MAX_INFLATION`] times its compressed size or [`MIN_CHUNK_CAP_BYTES`]),
//! its CRC matches and its records fill it exactly. After a damaged record
//! the file is scanned for the next chunk (or attachment) that passes the
//! same checks, and reading resynchronises there; each skipped stretch is
//! reported with the log times (s from the start) between which messages
//! were lost. Nothing from a damaged stretch is used, so nothing is invented;
//! a message whose channel was defined only in a damaged stretch cannot be
//! placed and is counted as dropped. When the file still has its footer,
//! the channels of its summary are read first (CRC checked), so messages
//! after a damaged first chunk keep their channels.
//!
//! **Memory** is bounded by a chunk or two: the file is read by positioned
//! reads, one record at a time, and written through the `mcap` writer as it
//! goes.
//!
//! **Output.** The new file is written through [`crate::output::FileOutput`]
//! — or, when the cut file is the output's own temporary (`rispa recover
//! run.mcap.partial -o run.mcap`, what a killed writer leaves), beside it as
//! `run.mcap.recovering`, renamed to `run.mcap` when finished; the cut file
//! is then removed when nothing but its cut end was lost, else kept as
//! `run.mcap.damaged`.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::os::unix::fs::FileExt;
use std::path::{Path, PathBuf};

use mcap::records::{MessageHeader, Record};
use mcap::{parse_record, Attachment, WriteOptions, MAGIC};

use crate::copies::CHANNEL_COPIES_OPCODE;
use crate::error::{Error, Result};
use crate::lengths::{chunk_sizes, fields_fit, oversized_chunk, size_text};
use crate::output::{FileOutput, Output};

pub use crate::lengths::{MAX_INFLATION, MIN_CHUNK_CAP_BYTES, MIN_TOTAL_CAP_BYTES};

/// A stretch of the cut file that was skipped as damaged.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Skipped {
    /// Where it starts in the file (bytes).
    pub offset_bytes: u64,
    /// How long it is (bytes).
    pub length_bytes: u64,
    /// What was wrong with the record at its start.
    pub why: String,
    /// Log time of the last message kept before it (s from the start), if any.
    pub after_secs: Option<f64>,
    /// Log time of the first message kept after it (s from the start), if any.
    pub before_secs: Option<f64>,
}

/// What [`recover`] found and wrote.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct RecoveryReport {
    /// The recovered file.
    pub path: PathBuf,
    /// Messages restored.
    pub messages: u64,
    /// Intact chunks restored.
    pub chunks: u64,
    /// Metadata records restored.
    pub metadata: usize,
    /// Attachments restored.
    pub attachments: usize,
    /// Messages of intact chunks dropped because their channel was defined
    /// only in a damaged stretch.
    pub dropped_messages: u64,
    /// Time zero of the file (ns since the Unix epoch): the `rispa`
    /// metadata's `start_time_ns`, else the first message's log time.
    pub start_time_ns: Option<u64>,
    /// Time of the last message restored (ns since the Unix epoch): what
    /// came after it was lost.
    pub last_log_time_ns: Option<u64>,
    /// Time of the last message restored (s from the start).
    pub last_secs: Option<f64>,
    /// Whether the broken file was in fact whole (it had its footer).
    pub was_complete: bool,
    /// Why reading stopped, when it stopped before the footer.
    pub stopped_because: Option<String>,
    /// The damaged stretches skipped, in file order.
    pub skipped: Vec<Skipped>,
    /// What became of the cut file when it was the output's own temporary:
    /// `None` if it was removed (nothing but its cut end was lost) or was
    /// another file; else where it was kept.
    pub kept_broken: Option<PathBuf>,
}

/// The opcodes of the records this module reads.
mod op {
    pub const FOOTER: u8 = 0x02;
    pub const SCHEMA: u8 = 0x03;
    pub const CHANNEL: u8 = 0x04;
    pub const MESSAGE: u8 = 0x05;
    pub const CHUNK: u8 = 0x06;
    pub const ATTACHMENT: u8 = 0x09;
    pub const METADATA: u8 = 0x0C;
    pub const DATA_END: u8 = 0x0F;
    /// The largest opcode the specification defines.
    pub const LAST: u8 = 0x0F;
    /// The first opcode the specification leaves to private records.
    pub const FIRST_PRIVATE: u8 = 0x80;
}

/// Opcode and length of a record head (bytes).
const HEAD_BYTES: u64 = 9;
/// A chunk body's fixed fields before the compression string (bytes).
const CHUNK_FIXED_BYTES: u64 = 8 + 8 + 8 + 4 + 4;
/// The longest compression name a chunk may carry (bytes).
const COMPRESSION_NAME_LIMIT_BYTES: u32 = 16;
/// How much the resynchronising scan reads at a time (bytes).
const SCAN_BLOCK_BYTES: usize = 1 << 20;

/// One record restored, ready for the writer.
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

/// What a record at an offset turned out to be.
enum Read {
    /// Intact records, and where the next record starts.
    Records {
        kept: Vec<Kept>,
        chunk: bool,
        next: u64,
    },
    /// A record used only by readers of the summary or indexes (skipped).
    Other { next: u64 },
    /// The footer: the file was whole.
    Footer,
    /// The data end: the summary follows.
    DataEnd,
    /// Damaged, with the reason.
    Damaged(String),
    /// The file ends inside this record's head or body.
    Cut,
}

/// The cut file, read by positioned reads.
struct Broken {
    file: File,
    size_bytes: u64,
}

impl Broken {
    /// `length` bytes at `offset`, or `None` past the end of the file.
    fn bytes_at(&self, offset: u64, length: u64) -> std::io::Result<Option<Vec<u8>>> {
        if offset
            .checked_add(length)
            .is_none_or(|end| end > self.size_bytes)
        {
            return Ok(None);
        }
        let mut buffer = vec![0u8; usize::try_from(length).map_err(std::io::Error::other)?];
        self.file.read_exact_at(&mut buffer, offset)?;
        Ok(Some(buffer))
    }

    /// The record head at `offset`: opcode and body length.
    fn head_at(&self, offset: u64) -> std::io::Result<Option<(u8, u64)>> {
        Ok(self.bytes_at(offset, HEAD_BYTES)?.map(|head| {
            let mut length = [0u8; 8];
            length.copy_from_slice(&head[1..9]);
            (head[0], u64::from_le_bytes(length))
        }))
    }

    /// Reads and checks the record at `offset` (see the [module docs](self)).
    fn read_at(&self, offset: u64) -> std::io::Result<Read> {
        let Some((opcode, length)) = self.head_at(offset)? else {
            return Ok(Read::Cut);
        };
        if opcode == 0 || opcode > op::LAST {
            return Ok(Read::Damaged(format!("no record has opcode {opcode:#04x}")));
        }
        let body_at = offset + HEAD_BYTES;
        let Some(next) = body_at
            .checked_add(length)
            .filter(|end| *end <= self.size_bytes)
        else {
            return Ok(Read::Cut);
        };
        if opcode == op::CHUNK {
            return self.chunk_at(body_at, length, next);
        }
        let Some(body) = self.bytes_at(body_at, length)? else {
            return Ok(Read::Cut);
        };
        Ok(top_level(opcode, &body, next))
    }

    /// Reads and checks the chunk whose body of `length` bytes starts at `body_at`.
    fn chunk_at(&self, body_at: u64, length: u64, next: u64) -> std::io::Result<Read> {
        let Some(fixed) = self.bytes_at(body_at, CHUNK_FIXED_BYTES.min(length))? else {
            return Ok(Read::Cut);
        };
        let compression_length = match fixed.get(28..32) {
            Some(b) => u32::from_le_bytes([b[0], b[1], b[2], b[3]]),
            None => return Ok(Read::Damaged("a chunk too short for its header".into())),
        };
        if compression_length > COMPRESSION_NAME_LIMIT_BYTES {
            return Ok(Read::Damaged(
                "a chunk's compression name is too long".into(),
            ));
        }
        let Some(body) = self.bytes_at(body_at, length)? else {
            return Ok(Read::Cut);
        };
        Ok(match chunk_records(&body) {
            Ok(kept) => Read::Records {
                kept,
                chunk: true,
                next,
            },
            Err(why) => Read::Damaged(why),
        })
    }

    /// Whether a record that passes every check starts at `offset`: a
    /// chunk, or an attachment with a CRC (the records a scan can trust).
    fn resynchronises_at(&self, offset: u64) -> std::io::Result<Option<Read>> {
        let Some((opcode, length)) = self.head_at(offset)? else {
            return Ok(None);
        };
        let plausible = offset
            .checked_add(HEAD_BYTES)
            .and_then(|at| at.checked_add(length))
            .is_some_and(|end| end <= self.size_bytes);
        if !plausible {
            return Ok(None);
        }
        if opcode == op::CHUNK {
            // The header's own lengths must agree before the body is read.
            let Some(fixed) = self.bytes_at(offset + HEAD_BYTES, CHUNK_FIXED_BYTES.min(length))?
            else {
                return Ok(None);
            };
            if !chunk_head_agrees(&fixed, length) {
                return Ok(None);
            }
        } else if opcode != op::ATTACHMENT {
            return Ok(None);
        }
        let read = self.read_at(offset)?;
        Ok(match read {
            Read::Records { ref kept, .. }
                if opcode == op::CHUNK
                    || matches!(kept.as_slice(), [Kept::Attachment(_)])
                        && self.has_crc(offset)? =>
            {
                Some(read)
            }
            _ => None,
        })
    }

    /// Whether the attachment at `offset` carries a CRC (its last 4 bytes are not zero).
    fn has_crc(&self, offset: u64) -> std::io::Result<bool> {
        let Some((_, length)) = self.head_at(offset)? else {
            return Ok(false);
        };
        let end = offset + HEAD_BYTES + length;
        Ok(end >= 4 && self.bytes_at(end - 4, 4)?.is_some_and(|crc| crc != [0; 4]))
    }

    /// The next offset after `from` where reading resynchronises, with what is there.
    fn scan_from(&self, from: u64) -> std::io::Result<Option<(u64, Read)>> {
        let mut block_at = from;
        while block_at < self.size_bytes {
            let length = (self.size_bytes - block_at).min(SCAN_BLOCK_BYTES as u64);
            let Some(block) = self.bytes_at(block_at, length)? else {
                return Ok(None);
            };
            for (i, byte) in block.iter().enumerate() {
                if *byte == op::CHUNK || *byte == op::ATTACHMENT {
                    let at = block_at + i as u64;
                    if let Some(read) = self.resynchronises_at(at)? {
                        return Ok(Some((at, read)));
                    }
                }
            }
            block_at += length;
        }
        Ok(None)
    }

    /// The summary section's records, when the file ends in a footer whose
    /// summary CRC matches (`None` otherwise).
    fn summary(&self) -> std::io::Result<Option<Vec<u8>>> {
        let footer_bytes = HEAD_BYTES + 8 + 8 + 4 + MAGIC.len() as u64;
        let Some(footer_at) = self.size_bytes.checked_sub(footer_bytes) else {
            return Ok(None);
        };
        let Some(tail) = self.bytes_at(footer_at, footer_bytes)? else {
            return Ok(None);
        };
        let start = u64::from_le_bytes(tail[9..17].try_into().unwrap_or_default());
        let crc = u32::from_le_bytes(tail[25..29].try_into().unwrap_or_default());
        if tail[0] != op::FOOTER || !tail.ends_with(MAGIC) || start < 8 || start >= footer_at {
            return Ok(None);
        }
        let Some(mut summary) = self.bytes_at(start, footer_at + HEAD_BYTES + 16 - start)? else {
            return Ok(None);
        };
        if crc == 0 || crc32fast::hash(&summary) != crc {
            return Ok(None);
        }
        summary.truncate(usize::try_from(footer_at - start).unwrap_or(0));
        Ok(Some(summary))
    }

    /// The schemas and channels of the summary, when the file has a footer
    /// whose summary CRC matches (empty otherwise).
    fn summary_channels(&self) -> std::io::Result<Vec<Kept>> {
        Ok(self
            .summary()?
            .and_then(|records| inner_records(&records, &[op::SCHEMA, op::CHANNEL]))
            .unwrap_or_default())
    }
}

/// Whether a chunk header's fields (the first bytes of its body) agree with
/// the record's `length`: the records' length closes the record exactly.
fn chunk_head_agrees(fixed: &[u8], length: u64) -> bool {
    let Some(b) = fixed.get(28..32) else {
        return false;
    };
    let compression_length = u32::from_le_bytes([b[0], b[1], b[2], b[3]]);
    compression_length <= COMPRESSION_NAME_LIMIT_BYTES
        && length >= CHUNK_FIXED_BYTES + u64::from(compression_length) + 8
}

/// A record outside chunks, checked and parsed.
fn top_level(opcode: u8, body: &[u8], next: u64) -> Read {
    if !fields_fit(opcode, body) {
        return Read::Damaged(crate::lengths::DAMAGED.into());
    }
    if opcode == op::ATTACHMENT {
        // The CRC of everything before it (0: none written).
        let (covered, crc) = body.split_at(body.len().saturating_sub(4));
        let crc = u32::from_le_bytes(crc.try_into().unwrap_or_default());
        if crc != 0 && crc32fast::hash(covered) != crc {
            return Read::Damaged("an attachment whose CRC does not match its data".into());
        }
    }
    match opcode {
        op::FOOTER => return Read::Footer,
        op::DATA_END => return Read::DataEnd,
        op::SCHEMA | op::CHANNEL | op::MESSAGE | op::METADATA | op::ATTACHMENT => {}
        _ => return Read::Other { next },
    }
    match parse_record(opcode, body) {
        Ok(record) => Read::Records {
            kept: kept(record).into_iter().collect(),
            chunk: false,
            next,
        },
        Err(e) => Read::Damaged(crate::error::chain(&e)),
    }
}

/// The records of a chunk's `body`, each check passed, or why not.
fn chunk_records(body: &[u8]) -> std::result::Result<Vec<Kept>, String> {
    let damaged = |what: &str| format!("a chunk whose {what}");
    let (uncompressed_bytes, compressed_bytes) =
        chunk_sizes(body).ok_or_else(|| damaged("header is cut"))?;
    let compression_length = u32::from_le_bytes(body[28..32].try_into().unwrap_or_default());
    let records_at = CHUNK_FIXED_BYTES as usize + compression_length as usize + 8;
    if (body.len() as u64).checked_sub(records_at as u64) != Some(compressed_bytes) {
        return Err(damaged("lengths do not agree with each other"));
    }
    if let Some(why) = oversized_chunk(uncompressed_bytes, compressed_bytes) {
        return Err(why);
    }
    let compression = &body[CHUNK_FIXED_BYTES as usize..records_at - 8];
    let compressed = &body[records_at..];
    let records = match compression {
        b"" => std::borrow::Cow::Borrowed(compressed),
        b"zstd" => std::borrow::Cow::Owned(
            zstd::bulk::decompress(compressed, uncompressed_bytes as usize)
                .map_err(|e| damaged(&format!("zstd data does not decompress ({e})")))?,
        ),
        _ => return Err(damaged("compression is not zstd or none")),
    };
    if records.len() as u64 != uncompressed_bytes {
        return Err(format!(
            "a chunk that decompresses to {} where it claims {}",
            size_text(records.len() as u64),
            size_text(uncompressed_bytes)
        ));
    }
    let crc = u32::from_le_bytes(body[24..28].try_into().unwrap_or_default());
    if crc != 0 && crc32fast::hash(&records) != crc {
        return Err(damaged("CRC does not match its records"));
    }
    inner_records(&records, &[op::SCHEMA, op::CHANNEL, op::MESSAGE])
        .ok_or_else(|| damaged("records do not fill it exactly"))
}

/// The records of `bytes` (a chunk's or the summary's): each whole, of one
/// of `wanted` or skipped, parsed; `None` if any does not fit or parse.
fn inner_records(mut bytes: &[u8], wanted: &[u8]) -> Option<Vec<Kept>> {
    let mut out = Vec::new();
    while !bytes.is_empty() {
        let head = bytes.get(..HEAD_BYTES as usize)?;
        let length = usize::try_from(u64::from_le_bytes(head[1..9].try_into().ok()?)).ok()?;
        let body = bytes.get(HEAD_BYTES as usize..)?.get(..length)?;
        let opcode = head[0];
        let private = opcode >= op::FIRST_PRIVATE;
        if opcode == 0 || (opcode > op::LAST && !private) || !fields_fit(opcode, body) {
            return None;
        }
        if opcode == CHANNEL_COPIES_OPCODE && wanted.contains(&op::CHANNEL) {
            // Inside a checked chunk: the channel copies a rispa writer puts there.
            out.extend(inner_records(body, &[op::SCHEMA, op::CHANNEL])?);
        } else if wanted.contains(&opcode) {
            out.extend(kept(parse_record(opcode, body).ok()?));
        }
        bytes = &bytes[HEAD_BYTES as usize + length..];
    }
    Some(out)
}

/// The record as [`recover`] keeps it, for those it keeps.
fn kept(record: Record<'_>) -> Option<Kept> {
    Some(match record {
        Record::Schema { header, data } => Kept::Schema {
            id: header.id,
            name: header.name,
            encoding: header.encoding,
            data: data.into_owned(),
        },
        Record::Channel(c) => Kept::Channel {
            id: c.id,
            schema_id: c.schema_id,
            topic: c.topic,
            message_encoding: c.message_encoding,
            metadata: c.metadata,
        },
        Record::Message { header, data } => Kept::Message {
            header,
            data: data.into_owned(),
        },
        Record::Metadata(m) => Kept::Metadata(m),
        Record::Attachment { header, data, .. } => Kept::Attachment(Attachment {
            log_time: header.log_time,
            create_time: header.create_time,
            name: header.name,
            media_type: header.media_type,
            data: std::borrow::Cow::Owned(data.into_owned()),
        }),
        _ => return None,
    })
}

/// The `mcap` writer of the new file, with the ids it gave the kept schemas
/// and channels, and the counts for the report.
struct Restorer<W: Write + Seek> {
    writer: mcap::Writer<W>,
    schemas: BTreeMap<u16, u16>,
    channels: BTreeMap<u16, u16>,
    report: RecoveryReport,
    /// Log times (ns) of the first and last message restored.
    first_ns: Option<u64>,
    /// Skipped stretches still waiting for the first message after them.
    open_gaps: Vec<usize>,
    /// Log times (ns) after and before each skipped stretch, to turn into seconds at the end.
    gap_times_ns: Vec<(Option<u64>, Option<u64>)>,
}

impl<W: Write + Seek> Restorer<W> {
    /// Writes one kept record.
    fn put(&mut self, record: &Kept) -> std::result::Result<(), mcap::McapError> {
        match record {
            Kept::Schema {
                id,
                name,
                encoding,
                data,
            } => {
                if !self.schemas.contains_key(id) {
                    let new = self.writer.add_schema(name, encoding, data)?;
                    self.schemas.insert(*id, new);
                }
            }
            Kept::Channel {
                id,
                schema_id,
                topic,
                message_encoding,
                metadata,
            } => {
                if !self.channels.contains_key(id) {
                    let schema = self.schemas.get(schema_id).copied().unwrap_or(0);
                    let new = self
                        .writer
                        .add_channel(schema, topic, message_encoding, metadata)?;
                    self.channels.insert(*id, new);
                }
            }
            Kept::Message { header, data } => self.message(header, data)?,
            Kept::Metadata(metadata) => {
                if metadata.name == crate::writer::RISPA_METADATA {
                    if let Some(ns) = metadata.metadata.get(crate::writer::START_TIME_KEY) {
                        self.report.start_time_ns = ns.parse().ok();
                    }
                }
                self.writer.write_metadata(metadata)?;
                self.report.metadata += 1;
            }
            Kept::Attachment(attachment) => {
                self.writer.attach(attachment)?;
                self.report.attachments += 1;
            }
        }
        Ok(())
    }

    /// Writes a message, or counts it as dropped when its channel was lost.
    fn message(
        &mut self,
        header: &MessageHeader,
        data: &[u8],
    ) -> std::result::Result<(), mcap::McapError> {
        let Some(&channel_id) = self.channels.get(&header.channel_id) else {
            self.report.dropped_messages += 1;
            return Ok(());
        };
        self.writer.write_to_known_channel(
            &MessageHeader {
                channel_id,
                ..*header
            },
            data,
        )?;
        self.report.messages += 1;
        self.first_ns.get_or_insert(header.log_time);
        self.report.last_log_time_ns = Some(header.log_time);
        for gap in self.open_gaps.drain(..) {
            self.gap_times_ns[gap].1 = Some(header.log_time);
        }
        Ok(())
    }

    /// Notes a skipped stretch.
    fn skip(&mut self, offset_bytes: u64, length_bytes: u64, why: String) {
        self.open_gaps.push(self.report.skipped.len());
        self.gap_times_ns.push((self.report.last_log_time_ns, None));
        self.report.skipped.push(Skipped {
            offset_bytes,
            length_bytes,
            why,
            after_secs: None,
            before_secs: None,
        });
    }

    /// The report, its times turned into seconds from the start.
    fn finish_report(mut self) -> (mcap::Writer<W>, RecoveryReport) {
        let start = self.report.start_time_ns.or(self.first_ns);
        self.report.start_time_ns = start;
        let secs = |ns: Option<u64>| {
            let (ns, start) = (ns?, start?);
            // The difference first: epoch nanoseconds as f64 are ~256 ns coarse.
            Some((i128::from(ns) - i128::from(start)) as f64 / rispa_core::units::NANOS_PER_SEC)
        };
        self.report.last_secs = secs(self.report.last_log_time_ns);
        for (gap, (after, before)) in self.report.skipped.iter_mut().zip(&self.gap_times_ns) {
            gap.after_secs = secs(*after);
            gap.before_secs = secs(*before);
        }
        (self.writer, self.report)
    }
}

/// Streams `broken` into `restorer` (see the [module docs](self)).
fn salvage<W: Write + Seek>(
    broken: &Broken,
    restorer: &mut Restorer<W>,
) -> std::result::Result<(), SalvageError> {
    for record in broken.summary_channels()? {
        restorer.put(&record)?;
    }
    let mut offset = MAGIC.len() as u64;
    loop {
        let read = match broken.read_at(offset)? {
            // Reading goes on after the record found (each carries its `next`).
            Read::Damaged(why) => match resynchronise(broken, restorer, offset, why)? {
                Some((_, read)) => read,
                None => return Ok(()),
            },
            Read::Cut => {
                let why = cut_text(broken.size_bytes - offset);
                match broken.scan_from(offset + 1)? {
                    // A length that runs past the end, with intact records after it: damage.
                    Some((at, read)) => {
                        restorer.skip(offset, at - offset, why);
                        read
                    }
                    None => {
                        restorer.report.stopped_because = Some(why);
                        return Ok(());
                    }
                }
            }
            read => read,
        };
        match read {
            Read::Records { kept, chunk, next } => {
                for record in &kept {
                    restorer.put(record)?;
                }
                restorer.report.chunks += u64::from(chunk);
                offset = next;
            }
            Read::Other { next } => offset = next,
            Read::Footer => {
                restorer.report.was_complete = true;
                return Ok(());
            }
            // The data end of a file whose summary and footer are intact.
            Read::DataEnd => {
                restorer.report.was_complete = broken.summary()?.is_some();
                return Ok(());
            }
            // A scan returns only records that passed their checks.
            Read::Cut | Read::Damaged(_) => return Ok(()),
        }
    }
}

/// Skips the damaged record at `offset` up to where reading resynchronises
/// (returned with what is there), or to the end of the file (`None`).
fn resynchronise<W: Write + Seek>(
    broken: &Broken,
    restorer: &mut Restorer<W>,
    offset: u64,
    why: String,
) -> std::io::Result<Option<(u64, Read)>> {
    let found = broken.scan_from(offset + 1)?;
    let end = found.as_ref().map_or(broken.size_bytes, |(at, _)| *at);
    restorer.skip(offset, end - offset, why.clone());
    if found.is_none() {
        restorer.report.stopped_because = Some(why);
    }
    Ok(found)
}

/// Why reading stopped at a record cut `left_bytes` before the end of the file.
fn cut_text(left_bytes: u64) -> String {
    if left_bytes == 0 {
        "the file ends after its last complete record (cut)".into()
    } else {
        format!(
            "the file ends inside a record, {} before its end (cut)",
            size_text(left_bytes)
        )
    }
}

/// What can stop a salvage: reading the cut file, or writing the new one.
enum SalvageError {
    Read(std::io::Error),
    Write(mcap::McapError),
}

impl From<std::io::Error> for SalvageError {
    fn from(e: std::io::Error) -> Self {
        SalvageError::Read(e)
    }
}

impl From<mcap::McapError> for SalvageError {
    fn from(e: mcap::McapError) -> Self {
        SalvageError::Write(e)
    }
}

/// Recovers what `broken` holds into a new file at `output` (see the [module docs](self)).
///
/// # Errors
/// [`Error::Io`] when `broken` cannot be read; [`Error::InvalidInput`] when
/// `output` is `broken` itself, or `broken` is a temporary another writer is
/// filling; [`Error::Unrecoverable`] when it holds not even the MCAP start
/// or no message; the output's and the writer's errors (a failed write
/// leaves no file).
pub fn recover(broken: &Path, output: &Path) -> Result<RecoveryReport> {
    let source = open_broken(broken, output)?;
    let own_temporary = is_own_temporary(broken, output);
    let out = if own_temporary {
        Target::Beside(Beside::create(output)?)
    } else {
        Target::File(FileOutput::create(output)?)
    };
    let writer = WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .compression_level(1)
        .use_chunks(true)
        .library(format!("rispa-mcap/{} recover", env!("CARGO_PKG_VERSION")))
        .create(out)
        .map_err(|e| Error::mcap(output, e))?;
    let mut restorer = Restorer {
        writer,
        schemas: BTreeMap::new(),
        channels: BTreeMap::new(),
        report: empty_report(output),
        first_ns: None,
        open_gaps: Vec::new(),
        gap_times_ns: Vec::new(),
    };
    let salvaged = salvage(&source, &mut restorer);
    let (mut writer, mut report) = restorer.finish_report();
    let failure = match salvaged {
        Err(SalvageError::Read(e)) => Some(Error::io(broken, e)),
        Err(SalvageError::Write(e)) => Some(Error::mcap(output, e)),
        Ok(()) if report.messages == 0 => Some(nothing_to_recover(broken, &report)),
        Ok(()) => writer.finish().err().map(|e| Error::mcap(output, e)),
    };
    let out = writer.into_inner();
    if let Some(error) = failure {
        out.abandon()?;
        return Err(error);
    }
    out.complete()?;
    if own_temporary {
        report.kept_broken = put_broken_aside(broken, output, &report)?;
    }
    Ok(report)
}

/// A report with nothing restored yet.
fn empty_report(output: &Path) -> RecoveryReport {
    RecoveryReport {
        path: output.to_path_buf(),
        messages: 0,
        chunks: 0,
        metadata: 0,
        attachments: 0,
        dropped_messages: 0,
        start_time_ns: None,
        last_log_time_ns: None,
        last_secs: None,
        was_complete: false,
        stopped_because: None,
        skipped: Vec::new(),
        kept_broken: None,
    }
}

/// The error for a file that gave no message.
fn nothing_to_recover(broken: &Path, report: &RecoveryReport) -> Error {
    let why = report
        .skipped
        .first()
        .map(|s| s.why.clone())
        .or_else(|| report.stopped_because.clone());
    let dropped = match report.dropped_messages {
        0 => String::new(),
        n => format!("; {n} messages of intact chunks lost their channel"),
    };
    Error::Unrecoverable {
        path: broken.to_path_buf(),
        why: format!(
            "no complete message{}{dropped}",
            why.map(|w| format!(" ({w})")).unwrap_or_default()
        ),
    }
}

/// Opens `broken` for reading, checks its magic, and refuses an `output`
/// that is `broken` itself.
///
/// # Errors
/// As [`recover`], before anything is written.
fn open_broken(broken: &Path, output: &Path) -> Result<Broken> {
    let metadata = std::fs::metadata(broken).map_err(|e| Error::io(broken, e))?;
    if !metadata.is_file() {
        return Err(Error::InvalidInput {
            what: format!("recovering {}", broken.display()),
            why: "it is not a regular file; give the cut recording (a .partial or .mcap file)"
                .into(),
        });
    }
    if same_inode(broken, output) {
        return Err(Error::InvalidInput {
            what: format!("-o {}", output.display()),
            why: "it is the file being recovered; give a new name (the cut file is kept as it is)"
                .into(),
        });
    }
    let file = File::open(broken).map_err(|e| Error::io(broken, e))?;
    let source = Broken {
        size_bytes: metadata.len(),
        file,
    };
    let magic = source
        .bytes_at(0, MAGIC.len() as u64)
        .map_err(|e| Error::io(broken, e))?;
    if magic.as_deref() != Some(MAGIC) {
        return Err(Error::Unrecoverable {
            path: broken.to_path_buf(),
            why: "it does not start as an MCAP file (no magic)".into(),
        });
    }
    Ok(source)
}

/// Whether `a` and `b` are one file (device and inode; a missing one is not).
fn same_inode(a: &Path, b: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (std::fs::metadata(a), std::fs::metadata(b)) {
        (Ok(x), Ok(y)) => x.dev() == y.dev() && x.ino() == y.ino(),
        _ => false,
    }
}

/// Whether `broken` is the temporary a writer to `output` fills.
fn is_own_temporary(broken: &Path, output: &Path) -> bool {
    crate::output::partial_path(output).is_ok_and(|partial| same_inode(broken, &partial))
}

/// Where the output goes: the usual temporary, or beside the output's own
/// temporary when that is the file being recovered.
enum Target {
    File(FileOutput),
    Beside(Beside),
}

impl Write for Target {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        match self {
            Target::File(f) => f.write(buf),
            Target::Beside(b) => b.file.write(buf),
        }
    }
    fn flush(&mut self) -> std::io::Result<()> {
        match self {
            Target::File(f) => f.flush(),
            Target::Beside(b) => b.file.flush(),
        }
    }
}

impl Seek for Target {
    fn seek(&mut self, pos: SeekFrom) -> std::io::Result<u64> {
        match self {
            Target::File(f) => f.seek(pos),
            Target::Beside(b) => b.file.seek(pos),
        }
    }
}

impl Target {
    fn complete(self) -> Result<()> {
        match self {
            Target::File(f) => f.complete().map(drop),
            Target::Beside(b) => b.complete(),
        }
    }
    fn abandon(self) -> Result<()> {
        match self {
            Target::File(f) => f.abandon(),
            Target::Beside(b) => {
                drop(b.file);
                std::fs::remove_file(&b.temporary).map_err(|e| Error::io(&b.temporary, e))
            }
        }
    }
}

/// Suffix of the file `recover` fills when the output's own temporary is its input.
const RECOVERING_SUFFIX: &str = ".recovering";
/// Suffix under which a cut file that lost more than its end is kept.
const DAMAGED_SUFFIX: &str = ".damaged";

/// `output` with `suffix` added to its file name.
fn with_suffix(output: &Path, suffix: &str) -> PathBuf {
    let mut name = output.file_name().unwrap_or_default().to_os_string();
    name.push(suffix);
    output.with_file_name(name)
}

/// A new file `NAME.recovering` beside `output`, renamed to it when finished.
struct Beside {
    file: BufWriter<File>,
    temporary: PathBuf,
    target: PathBuf,
}

impl Beside {
    /// Creates `NAME.recovering` (new, locked).
    ///
    /// # Errors
    /// [`Error::InvalidInput`] when `output` is not a regular file or
    /// missing, or another recover fills the same name; [`Error::Io`].
    fn create(output: &Path) -> Result<Self> {
        let target = match std::fs::symlink_metadata(output) {
            Ok(m) if m.file_type().is_symlink() => {
                output.canonicalize().map_err(|e| Error::io(output, e))?
            }
            _ => output.to_path_buf(),
        };
        if std::fs::metadata(&target).is_ok_and(|m| !m.is_file()) {
            return Err(Error::InvalidInput {
                what: format!("output {}", output.display()),
                why: "it is not a regular file; rispa writes regular files only".into(),
            });
        }
        let temporary = with_suffix(&target, RECOVERING_SUFFIX);
        let busy = || {
            Error::InvalidInput {
            what: format!("output {}", output.display()),
            why: format!(
                "{} exists: another rispa recover is writing it, or one was killed (then delete it)",
                temporary.display()
            ),
        }
        };
        let file = match File::options()
            .write(true)
            .read(true)
            .create_new(true)
            .open(&temporary)
        {
            Ok(file) => file,
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => return Err(busy()),
            Err(e) => return Err(Error::io(output, e)),
        };
        if file.try_lock().is_err() {
            return Err(busy());
        }
        Ok(Beside {
            file: BufWriter::new(file),
            temporary,
            target,
        })
    }

    /// Syncs the file and renames it over the target.
    fn complete(mut self) -> Result<()> {
        self.file
            .flush()
            .and_then(|()| self.file.get_ref().sync_data())
            .map_err(|e| Error::io(&self.temporary, e))?;
        std::fs::rename(&self.temporary, &self.target).map_err(|e| Error::io(&self.target, e))
    }
}

/// Removes the cut file that was the output's own temporary when nothing
/// but its cut end was lost; else keeps it as `NAME.damaged` (returned),
/// unless that name is taken (then it stays where it is).
///
/// # Errors
/// [`Error::Io`] when it cannot be removed or renamed.
fn put_broken_aside(
    broken: &Path,
    output: &Path,
    report: &RecoveryReport,
) -> Result<Option<PathBuf>> {
    if report.skipped.is_empty() && report.dropped_messages == 0 {
        std::fs::remove_file(broken).map_err(|e| Error::io(broken, e))?;
        return Ok(None);
    }
    let aside = with_suffix(output, DAMAGED_SUFFIX);
    // A hard link does not replace an existing file, as a rename would.
    match std::fs::hard_link(broken, &aside) {
        Ok(()) => {
            std::fs::remove_file(broken).map_err(|e| Error::io(broken, e))?;
            Ok(Some(aside))
        }
        Err(_) => Ok(Some(broken.to_path_buf())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Command, TrajectoryWriter};

    fn command(k: usize) -> Command {
        Command {
            pressure_kpa: vec![k as f64; 3],
            repeat: None,
            phase: None,
        }
    }

    #[test]
    fn a_killed_writer_leaves_its_flushed_chunks_and_they_come_back() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.mcap");
        let mut writer = TrajectoryWriter::create(&path, 1_000).unwrap();
        let mut metadata = BTreeMap::new();
        metadata.insert("tool".to_string(), "rispa".to_string());
        writer.set_metadata("rispa", &metadata).unwrap();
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
        assert!(report.skipped.is_empty(), "{:?}", report.skipped);
        let recording = crate::read(&fixed).unwrap();
        assert_eq!(recording.command.len(), 60);
        assert_eq!(recording.metadata["rispa"]["tool"], "rispa");
        for (k, m) in recording.command.iter().enumerate() {
            assert_eq!(m.data, command(k));
        }
        // The README's form: the leftover into the file it was meant to become.
        let report = recover(&partial, &path).unwrap();
        assert_eq!(report.messages, 60);
        assert_eq!(report.kept_broken, None);
        assert!(!partial.exists());
        assert_eq!(crate::read(&path).unwrap().command.len(), 60);
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 2);
    }

    #[test]
    fn whole_files_come_back_whole_and_junk_is_refused() {
        let dir = tempfile::tempdir().unwrap();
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
        // Its own input as output is refused.
        let err = recover(&whole, &whole).unwrap_err().to_string();
        assert!(
            err.contains("being recovered") && !err.contains('\n'),
            "{err}"
        );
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
        let mut magic_only = MAGIC.to_vec();
        magic_only.extend([0x06, 1, 2]);
        std::fs::write(&junk, &magic_only).unwrap();
        let err = recover(&junk, &none).unwrap_err().to_string();
        assert!(err.contains("nothing to recover"), "{err}");
        assert!(!none.exists() && !dir.path().join("none.mcap.partial").exists());
    }
}
