//! A check of the length fields inside MCAP records before the `mcap` crate
//! parses them.
//!
//! The crate bounds a record's own length, but not the lengths inside it: a
//! damaged string-map length (a `u32`) makes it reserve up to 4 GiB before it
//! finds the bytes missing. [`fields_fit`] walks a record's fields by the
//! MCAP specification's layout and says whether every length prefix fits in
//! what is left of the record; [`top_level_fits`] does so for every record of
//! a file outside the chunks (the summary is parsed from those).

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
            Prefixed32 | StringMap => match rest.get(..4) {
                Some(b) => (4, u64::from(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))),
                None => return false,
            },
            Prefixed64 => match rest.get(..8) {
                Some(b) => (8, u64::from_le_bytes(b.try_into().unwrap_or([0xFF; 8]))),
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
    true
}

/// Whether `bytes` is a run of `u32`-prefixed strings, each inside it.
fn strings_fit(mut bytes: &[u8]) -> bool {
    while !bytes.is_empty() {
        let Some(b) = bytes.get(..4) else {
            return false;
        };
        let length = u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize;
        match bytes[4..].get(length..) {
            Some(rest) => bytes = rest,
            None => return false,
        }
    }
    true
}

/// Whether the records of `bytes` (a whole MCAP file) outside chunks have
/// lengths that fit: each record in the file, each field in its record.
/// Stops quietly at a record cut by the end of the file (the reader says
/// what is missing).
pub(crate) fn top_level_fits(bytes: &[u8]) -> bool {
    let mut offset = crate::mcap::MAGIC.len();
    while let Some(head) = bytes.get(offset..offset + 9) {
        let opcode = head[0];
        let length = u64::from_le_bytes(head[1..9].try_into().unwrap_or([0xFF; 8]));
        let start = offset + 9;
        let Some(end) = usize::try_from(length)
            .ok()
            .and_then(|l| start.checked_add(l))
        else {
            return true;
        };
        let Some(data) = bytes.get(start..end) else {
            return true;
        };
        if opcode == 0x02 {
            // The footer: the end.
            return true;
        }
        if !fields_fit(opcode, data) {
            return false;
        }
        offset = end;
    }
    true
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
}
