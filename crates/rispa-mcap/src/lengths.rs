//! A check of the length fields inside MCAP records before the `mcap` crate
//! parses them.
//!
//! The crate bounds a record's own length, but not the lengths inside it: a
//! damaged string-map length (a `u32`) makes it reserve up to 4 GiB before it
//! finds the bytes missing. [`fields_fit`] walks a record's fields by the
//! MCAP specification's layout and says whether every length prefix fits in
//! what is left of the record; [`top_level_fits`] does so for every record of
//! a file outside the chunks, walked from the start as the linear reader
//! reads them and from the footer's summary offset as the summary reader
//! does (a damaged offset can land the latter on bytes the former never saw
//! as a record).

/// One field of a record's layout.
#[derive(Clone, Copy)]
enum Field {
    /// A fixed number of bytes.
    Fixed(usize),
    /// A `u32` byte length and that many bytes (strings, maps, arrays, schema data).
    Prefixed32,
    /// A `u64` byte length and that many bytes (attachment data, chunk records).
    Prefixed64,
    /// A `u32` byte length and that many bytes of `u32`-prefixed strings (a
    /// map of strings to strings: each key and value is checked too).
    StringMap,
}

use Field::{Fixed, Prefixed32, Prefixed64, StringMap};

/// The layout of the records whose fields carry lengths; `None` for the rest.
fn layout(opcode: u8) -> Option<&'static [Field]> {
    Some(match opcode {
        // Header: profile, library.
        0x01 => &[Prefixed32, Prefixed32],
        // Schema: id, name, encoding, data.
        0x03 => &[Fixed(2), Prefixed32, Prefixed32, Prefixed32],
        // Channel: id, schema id, topic, message encoding, metadata.
        0x04 => &[Fixed(4), Prefixed32, Prefixed32, StringMap],
        // Chunk: start, end, uncompressed size, CRC, compression, records.
        0x06 => &[Fixed(28), Prefixed32, Prefixed64],
        // Message index: channel id, records.
        0x07 => &[Fixed(2), Prefixed32],
        // Chunk index: times, offset, length, index offsets, index length,
        // compression, sizes.
        0x08 => &[Fixed(32), Prefixed32, Fixed(8), Prefixed32, Fixed(16)],
        // Attachment: times, name, media type, data, CRC.
        0x09 => &[Fixed(16), Prefixed32, Prefixed32, Prefixed64, Fixed(4)],
        // Attachment index: offset, length, times, size, name, media type.
        0x0A => &[Fixed(40), Prefixed32, Prefixed32],
        // Statistics: counts and times, then the per-channel counts.
        0x0B => &[Fixed(42), Prefixed32],
        // Metadata: name, metadata.
        0x0C => &[Prefixed32, StringMap],
        // Metadata index: offset, length, name.
        0x0D => &[Fixed(16), Prefixed32],
        _ => return None,
    })
}

/// Whether every length inside the record `data` of `opcode` fits in it.
pub(crate) fn fields_fit(opcode: u8, data: &[u8]) -> bool {
    let Some(fields) = layout(opcode) else {
        return true;
    };
    let mut rest = data;
    for field in fields {
        let (prefix, length) = match *field {
            Fixed(n) => (0, n as u64),
            Prefixed32 | StringMap => match u32_at(rest, 0) {
                Some(length) => (4, u64::from(length)),
                None => return false,
            },
            Prefixed64 => match u64_at(rest, 0) {
                Some(length) => (8, length),
                None => return false,
            },
        };
        let after_prefix = &rest[prefix..];
        if length > after_prefix.len() as u64 {
            return false;
        }
        let (inside, after) = after_prefix.split_at(length as usize);
        if matches!(field, StringMap) && !strings_fit(inside) {
            return false;
        }
        rest = after;
    }
    opcode != 0x06 || chunk_records_fit(data)
}

/// What a reader says of a record whose lengths do not fit.
pub(crate) const DAMAGED: &str = "a record holds a length that runs past its end (damaged)";

/// Whether an uncompressed chunk's records are whole records (opcode, `u64`
/// length, that many bytes) that end exactly where its records section
/// says it ends. The `mcap` crate subtracts each inner record's length from
/// what is left of the chunk without a check: one that runs past the end
/// wraps the count (a panic with overflow checks) and the records after the
/// chunk are read as if inside it. `data` is the chunk's body, or the part
/// of it a cut file holds: the records the file holds are checked, the rest
/// is the reader's to report as missing. A compressed chunk's records are
/// bounded by the decompressor.
fn chunk_records_fit(data: &[u8]) -> bool {
    let Some(compression_length) = u32_at(data, 28) else {
        return true;
    };
    if compression_length != 0 {
        return true;
    }
    // After the fixed fields and the empty compression: the records' u64
    // length, then the records.
    let Some(mut left) = u64_at(data, 32) else {
        return true;
    };
    let mut present = &data[40..];
    while left > 0 {
        if left < 9 {
            // A record head cut by the chunk's own end.
            return false;
        }
        // The record's opcode, then its length.
        let Some(length) = u64_at(present, 1) else {
            return true;
        };
        match length.checked_add(9) {
            Some(size) if size <= left => {
                left -= size;
                present = usize::try_from(size)
                    .ok()
                    .and_then(|size| present.get(size..))
                    .unwrap_or(&[]);
            }
            _ => return false,
        }
    }
    true
}

/// The little-endian `u32` at `at`, if `bytes` holds it.
fn u32_at(bytes: &[u8], at: usize) -> Option<u32> {
    let b = bytes.get(at..at.checked_add(4)?)?;
    Some(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
}

/// The little-endian `u64` at `at`, if `bytes` holds it.
fn u64_at(bytes: &[u8], at: usize) -> Option<u64> {
    Some(u64::from_le_bytes(
        bytes.get(at..at.checked_add(8)?)?.try_into().ok()?,
    ))
}

/// Whether `bytes` is a run of `u32`-prefixed strings, each inside it.
fn strings_fit(mut bytes: &[u8]) -> bool {
    while !bytes.is_empty() {
        let Some(length) = u32_at(bytes, 0) else {
            return false;
        };
        let length = length as usize;
        match bytes[4..].get(length..) {
            Some(rest) => bytes = rest,
            None => return false,
        }
    }
    true
}

/// Whether the records of `bytes` (a whole MCAP file) outside chunks have
/// lengths that fit: each record, each field in its record, both from the
/// start of the file and from where the footer says the summary starts.
/// Stops quietly at a record cut by the end of the file or at a footer the
/// summary reader will refuse (the readers say what is wrong).
pub(crate) fn top_level_fits(bytes: &[u8]) -> bool {
    first_misfit(bytes, crate::mcap::MAGIC.len()).is_none()
        && summary_start(bytes).is_none_or(|start| first_misfit(bytes, start).is_none())
}

/// The bytes of a footer record with its end magic: opcode, length, summary
/// start, summary offset start, CRC, magic.
const FOOTER_AND_MAGIC_BYTES: usize = 1 + 8 + 8 + 8 + 4 + 8;

/// Where the footer says the summary starts, when it names an offset inside
/// the file (the `mcap` crate's summary reader goes there and reads records
/// until the end).
fn summary_start(bytes: &[u8]) -> Option<usize> {
    let footer = bytes.get(bytes.len().checked_sub(FOOTER_AND_MAGIC_BYTES)?..)?;
    if footer[0] != 0x02 {
        return None;
    }
    let start = usize::try_from(u64_at(footer, 9)?).ok()?;
    (start != 0 && start < bytes.len()).then_some(start)
}

/// Where the first record whose fields do not fit starts, among the records
/// that start at `offset` and follow one another up to the footer or the end.
fn first_misfit(bytes: &[u8], mut offset: usize) -> Option<usize> {
    while let Some(head) = bytes.get(offset..offset.saturating_add(9)) {
        let opcode = head[0];
        let length = u64_at(head, 1)?;
        let start = offset + 9;
        let end = usize::try_from(length)
            .ok()
            .and_then(|l| start.checked_add(l))?;
        let Some(data) = bytes.get(start..end) else {
            // Cut by the end of the file: a chunk's records are read up
            // to there, so what is present of them must fit.
            let cut = bytes.get(start..).unwrap_or(&[]);
            return (opcode == 0x06 && !chunk_records_fit(cut)).then_some(offset);
        };
        if opcode == 0x02 {
            // The footer: the end.
            return None;
        }
        if !fields_fit(opcode, data) {
            return Some(offset);
        }
        offset = end;
    }
    None
}

/// A chunk may decompress to at most this many times its compressed size
/// (or [`MIN_CHUNK_CAP_BYTES`], whichever is more); all chunks of a file
/// together to this many times the file's size (or [`MIN_TOTAL_CAP_BYTES`]).
///
/// rispa's JSON chunks inflate about 5–20 times; zstd at its best (runs of
/// zeros) about 30 000 times, which is what a decompression bomb uses.
pub const MAX_INFLATION: u64 = 1024;
/// The least a chunk may decompress to, whatever its compressed size (64 MiB).
pub const MIN_CHUNK_CAP_BYTES: u64 = 64 * 1024 * 1024;
/// The least all chunks of a file may decompress to together (256 MiB).
pub const MIN_TOTAL_CAP_BYTES: u64 = 256 * 1024 * 1024;

/// The most a chunk of `compressed_bytes` may decompress to (bytes).
pub(crate) fn chunk_cap_bytes(compressed_bytes: u64) -> u64 {
    compressed_bytes
        .saturating_mul(MAX_INFLATION)
        .max(MIN_CHUNK_CAP_BYTES)
}

/// The most all chunks of a file of `file_bytes` may decompress to (bytes).
pub(crate) fn total_cap_bytes(file_bytes: u64) -> u64 {
    file_bytes
        .saturating_mul(MAX_INFLATION)
        .max(MIN_TOTAL_CAP_BYTES)
}

/// `bytes` in words: "812 B", "33.2 KiB", "1024.0 MiB".
pub(crate) fn size_text(bytes: u64) -> String {
    const KIB: f64 = 1024.0;
    let b = bytes as f64;
    if b < KIB {
        format!("{bytes} B")
    } else if b < KIB * KIB {
        format!("{:.1} KiB", b / KIB)
    } else if b < KIB * KIB * KIB {
        format!("{:.1} MiB", b / (KIB * KIB))
    } else {
        format!("{:.1} GiB", b / (KIB * KIB * KIB))
    }
}

/// Why a chunk that claims `uncompressed_bytes` from `compressed_bytes` is
/// refused, or `None` when it is within [`chunk_cap_bytes`].
pub(crate) fn oversized_chunk(uncompressed_bytes: u64, compressed_bytes: u64) -> Option<String> {
    (uncompressed_bytes > chunk_cap_bytes(compressed_bytes)).then(|| {
        format!(
            "a chunk claims to decompress to {} from {}, and rispa decompresses a chunk to at most \
             {MAX_INFLATION} times its compressed size or {}, whichever is more \
             (the file is damaged, or built to exhaust memory)",
            size_text(uncompressed_bytes),
            size_text(compressed_bytes),
            size_text(MIN_CHUNK_CAP_BYTES)
        )
    })
}

/// The claimed uncompressed and compressed sizes of a chunk record's body
/// (`None` when the body is too short to say).
pub(crate) fn chunk_sizes(data: &[u8]) -> Option<(u64, u64)> {
    let uncompressed = u64_at(data, 16)?;
    let compression_length = usize::try_from(u32_at(data, 28)?).ok()?;
    let compressed = u64_at(data, 32usize.checked_add(compression_length)?)?;
    Some((uncompressed, compressed))
}

/// The claimed compressed and uncompressed sizes at the end of a chunk index record's body.
fn chunk_index_sizes(data: &[u8]) -> Option<(u64, u64)> {
    let at = data.len().checked_sub(16)?;
    Some((u64_at(data, at + 8)?, u64_at(data, at)?))
}

/// Why the chunks of `bytes` (a whole MCAP file) may not be decompressed,
/// or `None`: each chunk and each chunk index of the summary within
/// [`chunk_cap_bytes`], and all chunks together within [`total_cap_bytes`].
/// Checked before anything is decompressed, so a bomb is refused at once.
pub(crate) fn oversized(bytes: &[u8]) -> Option<String> {
    let mut total_bytes = 0u64;
    let mut offset = crate::mcap::MAGIC.len();
    while let Some(head) = bytes.get(offset..offset.saturating_add(9)) {
        let length = usize::try_from(u64_at(head, 1)?).ok()?;
        let start = offset + 9;
        let end = start.checked_add(length)?.min(bytes.len());
        let data = &bytes[start..end];
        let sizes = match head[0] {
            0x06 => chunk_sizes(data),
            0x08 => chunk_index_sizes(data),
            _ => None,
        };
        if let Some((uncompressed, compressed)) = sizes {
            if let Some(why) = oversized_chunk(uncompressed, compressed) {
                return Some(why);
            }
            if head[0] == 0x06 {
                total_bytes = total_bytes.saturating_add(uncompressed);
            }
        }
        offset = end;
    }
    let cap_bytes = total_cap_bytes(bytes.len() as u64);
    (total_bytes > cap_bytes).then(|| {
        format!(
            "its chunks claim to decompress to {} in all from a file of {}, and rispa decompresses \
             a file to at most {MAX_INFLATION} times its size or {}, whichever is more \
             (the file is damaged, or built to exhaust memory)",
            size_text(total_bytes),
            size_text(bytes.len() as u64),
            size_text(MIN_TOTAL_CAP_BYTES)
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn string(text: &str) -> Vec<u8> {
        let mut out = (text.len() as u32).to_le_bytes().to_vec();
        out.extend_from_slice(text.as_bytes());
        out
    }

    #[test]
    fn a_length_past_the_record_is_caught_and_a_fitting_one_passes() {
        let mut metadata = string("rispa");
        metadata.extend(string(""));
        assert!(fields_fit(0x0C, &metadata));
        let mut damaged = string("rispa");
        damaged.extend_from_slice(&0xFFFF_FF00u32.to_le_bytes());
        assert!(!fields_fit(0x0C, &damaged));
        // A map whose own length fits but whose key claims 4 GiB.
        let mut inner = 0xFFFF_FFF0u32.to_le_bytes().to_vec();
        inner.extend_from_slice(b"key");
        let mut map_damaged = string("rispa");
        map_damaged.extend((inner.len() as u32).to_le_bytes());
        map_damaged.extend(inner);
        assert!(!fields_fit(0x0C, &map_damaged));
        assert!(!fields_fit(0x0C, &[1, 0]));
        // Records without length fields (messages) are not looked into.
        assert!(fields_fit(0x05, &[]));
    }

    /// A chunk record's body holding `records`, compressed by `compression` (not really).
    fn chunk(compression: &str, records: &[u8]) -> Vec<u8> {
        let mut out = vec![0u8; 28];
        out.extend(string(compression));
        out.extend((records.len() as u64).to_le_bytes());
        out.extend_from_slice(records);
        out
    }

    #[test]
    fn an_uncompressed_chunk_must_hold_whole_records() {
        let message = record(0x05, &[0u8; 22]);
        let mut two = message.clone();
        two.extend(&message);
        assert!(fields_fit(0x06, &chunk("", &two)));
        assert!(fields_fit(0x06, &chunk("", &[])));
        // The second record claims a byte more than the chunk has left.
        let mut long = message.clone();
        long.extend(record(0x05, &[0u8; 22]));
        let at = message.len() + 1;
        long[at..at + 8].copy_from_slice(&23u64.to_le_bytes());
        assert!(!fields_fit(0x06, &chunk("", &long)));
        // A record head cut by the chunk's end.
        assert!(!fields_fit(0x06, &chunk("", &message[..5])));
        // Compressed records are the decompressor's to bound.
        assert!(fields_fit(0x06, &chunk("zstd", &long)));
        // The same chunk cut by the end of the file: the damage is in what
        // is there; a cut that leaves whole records is only cut.
        let mut cut = crate::mcap::MAGIC.to_vec();
        cut.extend(record(0x06, &chunk("", &long)));
        assert!(!top_level_fits(&cut[..cut.len() - 3]));
        let mut cut = crate::mcap::MAGIC.to_vec();
        cut.extend(record(0x06, &chunk("", &two)));
        assert!(top_level_fits(&cut[..cut.len() - 3]));
        let mut file = crate::mcap::MAGIC.to_vec();
        file.extend(record(0x06, &chunk("", &two)));
        file.extend(record(0x06, &chunk("", &long)));
        file.extend(record(0x06, &chunk("", &two)));
        assert!(!top_level_fits(&file));
    }

    /// A record header: opcode and `u64` length.
    fn record(opcode: u8, body: &[u8]) -> Vec<u8> {
        let mut out = vec![opcode];
        out.extend((body.len() as u64).to_le_bytes());
        out.extend_from_slice(body);
        out
    }

    /// MAGIC, `records`, and a footer whose summary starts at `summary_start`.
    fn file(records: &[u8], summary_start: u64) -> Vec<u8> {
        let mut out = crate::mcap::MAGIC.to_vec();
        out.extend_from_slice(records);
        let mut footer = summary_start.to_le_bytes().to_vec();
        footer.extend(0u64.to_le_bytes());
        footer.extend(0u32.to_le_bytes());
        out.extend(record(0x02, &footer));
        out.extend_from_slice(crate::mcap::MAGIC);
        out
    }

    #[test]
    fn the_summary_is_checked_where_the_footer_says_it_starts() {
        // A chunk index whose compression string claims 3.8 GB, hidden
        // inside a header's library string: the walk from the start sees a
        // well-formed header; the summary reader, sent there by the footer,
        // would see the chunk index.
        let mut index = vec![0u8; 32];
        index.extend(0u32.to_le_bytes());
        index.extend(0u64.to_le_bytes());
        index.extend(3_803_230_733u32.to_le_bytes());
        let hidden = record(0x08, &index);
        let mut header = string("");
        header.extend((hidden.len() as u32).to_le_bytes());
        header.extend_from_slice(&hidden);
        let records = record(0x01, &header);
        let hidden_at = crate::mcap::MAGIC.len() + 9 + 4 + 4;
        assert!(top_level_fits(&file(&records, 0)));
        assert!(!top_level_fits(&file(&records, hidden_at as u64)));
        // A summary offset past the end, or a file without a footer, is left
        // to the summary reader's own refusal.
        assert!(top_level_fits(&file(&records, u64::MAX)));
        let mut no_footer = crate::mcap::MAGIC.to_vec();
        no_footer.extend(&records);
        assert!(top_level_fits(&no_footer));
    }
}
