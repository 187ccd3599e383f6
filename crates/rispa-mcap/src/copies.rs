//! Copies of the schema and channel records at the start of every chunk.
//!
//! The `mcap` writer puts a channel's schema and channel records once, in
//! the chunk where the channel is first used. A recording whose first chunk
//! is damaged would then lose every message: nothing else says which topic
//! a channel id is. So [`crate::TrajectoryWriter`] starts every later chunk
//! with one private record (opcode [`CHANNEL_COPIES_OPCODE`], allowed by the
//! MCAP specification and skipped by readers that do not know it) whose
//! body is the schema and channel records of every channel registered so
//! far, byte for byte as the specification lays them out. [`crate::recover`]
//! reads them back from any intact chunk, so the messages after a damaged
//! first chunk keep their channels.

use std::collections::BTreeMap;

/// The private opcode of the record that holds the copies.
pub(crate) const CHANNEL_COPIES_OPCODE: u8 = 0x80;

/// The opcodes of the specification's schema and channel records.
const SCHEMA_OPCODE: u8 = 0x03;
const CHANNEL_OPCODE: u8 = 0x04;

/// Appends one record (opcode, `u64` length, body) to `out`.
fn put_record(out: &mut Vec<u8>, opcode: u8, body: &[u8]) {
    out.push(opcode);
    out.extend_from_slice(&(body.len() as u64).to_le_bytes());
    out.extend_from_slice(body);
}

/// Appends a `u32`-prefixed byte string.
fn put_prefixed(out: &mut Vec<u8>, bytes: &[u8]) {
    let length = u32::try_from(bytes.len()).unwrap_or(u32::MAX);
    out.extend_from_slice(&length.to_le_bytes());
    out.extend_from_slice(&bytes[..length as usize]);
}

/// Appends a schema record.
pub(crate) fn put_schema(out: &mut Vec<u8>, id: u16, name: &str, encoding: &str, data: &[u8]) {
    let mut body = id.to_le_bytes().to_vec();
    put_prefixed(&mut body, name.as_bytes());
    put_prefixed(&mut body, encoding.as_bytes());
    put_prefixed(&mut body, data);
    put_record(out, SCHEMA_OPCODE, &body);
}

/// Appends a channel record.
pub(crate) fn put_channel(
    out: &mut Vec<u8>,
    id: u16,
    schema_id: u16,
    topic: &str,
    message_encoding: &str,
    metadata: &BTreeMap<String, String>,
) {
    let mut body = id.to_le_bytes().to_vec();
    body.extend_from_slice(&schema_id.to_le_bytes());
    put_prefixed(&mut body, topic.as_bytes());
    put_prefixed(&mut body, message_encoding.as_bytes());
    let mut map = Vec::new();
    for (key, value) in metadata {
        put_prefixed(&mut map, key.as_bytes());
        put_prefixed(&mut map, value.as_bytes());
    }
    put_prefixed(&mut body, &map);
    put_record(out, CHANNEL_OPCODE, &body);
}

#[cfg(test)]
mod tests {
    use super::*;
    use mcap::records::Record;

    /// Splits `bytes` into (opcode, body) records.
    fn records(mut bytes: &[u8]) -> Vec<(u8, &[u8])> {
        let mut out = Vec::new();
        while !bytes.is_empty() {
            let length = u64::from_le_bytes(bytes[1..9].try_into().unwrap()) as usize;
            out.push((bytes[0], &bytes[9..9 + length]));
            bytes = &bytes[9 + length..];
        }
        out
    }

    #[test]
    fn the_copies_parse_as_the_specification_s_records() {
        let mut out = Vec::new();
        put_schema(&mut out, 3, "rispa.Command", "jsonschema", b"{\"type\":1}");
        let metadata = BTreeMap::from([("k".to_string(), "v".to_string())]);
        put_channel(&mut out, 7, 3, "/rispa/command", "json", &metadata);
        let parsed: Vec<Record> = records(&out)
            .into_iter()
            .map(|(opcode, body)| mcap::parse_record(opcode, body).unwrap())
            .collect();
        let Record::Schema { header, data } = &parsed[0] else {
            panic!("not a schema: {:?}", parsed[0]);
        };
        assert_eq!(
            (header.id, header.name.as_str(), header.encoding.as_str()),
            (3, "rispa.Command", "jsonschema")
        );
        assert_eq!(&data[..], b"{\"type\":1}");
        let Record::Channel(channel) = &parsed[1] else {
            panic!("not a channel: {:?}", parsed[1]);
        };
        assert_eq!(
            (channel.id, channel.schema_id, channel.topic.as_str()),
            (7, 3, "/rispa/command")
        );
        assert_eq!(channel.message_encoding, "json");
        assert_eq!(channel.metadata, metadata);
    }
}
