//! The messages of the Foxglove WebSocket protocol v1 (subprotocol
//! `foxglove.websocket.v1`) this server sends and reads.
//!
//! Sent: `serverInfo` and `advertise` on connect, `status` for a request it
//! cannot follow (JSON text), message data (binary: opcode `0x01`, the
//! subscription id as u32 LE, the log time as u64 LE in ns, the payload).
//! Read: `subscribe` and `unsubscribe`; any other op is ignored. No optional
//! capability is declared, so a client has nothing else to ask for.

use rispa_mcap::{schema_bytes, Topic, MESSAGE_ENCODING, SCHEMA_ENCODING};
use serde::{Deserialize, Serialize};

/// The WebSocket subprotocol of the Foxglove WebSocket protocol v1, the one
/// a client must offer.
pub const SUBPROTOCOL: &str = "foxglove.websocket.v1";

/// The server name Foxglove shows for the connection.
pub const SERVER_NAME: &str = "rispa";

/// The opcode of a binary message-data frame (server to client).
pub const MESSAGE_DATA_OPCODE: u8 = 0x01;

/// The bytes of a message-data frame before the payload: opcode,
/// subscription id (u32), log time (u64).
const MESSAGE_DATA_HEADER_LEN: usize = 1 + 4 + 8;

/// The channel id of `topic`: its place in [`Topic::ALL`], from 1.
pub fn channel_id(topic: Topic) -> u64 {
    let index = Topic::ALL.iter().position(|&t| t == topic).unwrap_or(0);
    index as u64 + 1
}

/// The topic of channel `id`, if it is one this server advertised.
pub fn channel_topic(id: u64) -> Option<Topic> {
    Topic::ALL
        .into_iter()
        .find(|&topic| channel_id(topic) == id)
}

/// The `serverInfo` op: who the server is, no optional capabilities.
pub fn server_info(session_id: &str) -> String {
    #[derive(Serialize)]
    #[serde(tag = "op", rename = "serverInfo", rename_all = "camelCase")]
    struct ServerInfo<'a> {
        name: &'a str,
        capabilities: [&'a str; 0],
        supported_encodings: [&'a str; 0],
        metadata: serde_json::Map<String, serde_json::Value>,
        session_id: &'a str,
    }
    to_json(&ServerInfo {
        name: SERVER_NAME,
        capabilities: [],
        supported_encodings: [],
        metadata: serde_json::Map::new(),
        session_id,
    })
}

/// The `advertise` op: one channel per topic of a rispa file, with the
/// file's message encoding, schema name and JSON schema.
pub fn advertise() -> String {
    #[derive(Serialize)]
    #[serde(rename_all = "camelCase")]
    struct Channel {
        id: u64,
        topic: &'static str,
        encoding: &'static str,
        schema_name: &'static str,
        schema: String,
        schema_encoding: &'static str,
    }
    #[derive(Serialize)]
    #[serde(tag = "op", rename = "advertise")]
    struct Advertise {
        channels: Vec<Channel>,
    }
    let channels = Topic::ALL
        .into_iter()
        .map(|topic| Channel {
            id: channel_id(topic),
            topic: topic.name(),
            encoding: MESSAGE_ENCODING,
            schema_name: topic.schema_name(),
            // The schemas are JSON text, so UTF-8: nothing is replaced.
            schema: String::from_utf8_lossy(&schema_bytes(topic)).into_owned(),
            schema_encoding: SCHEMA_ENCODING,
        })
        .collect();
    to_json(&Advertise { channels })
}

/// The `level` of a `status` op that warns (0 informs, 2 is an error).
const WARNING_LEVEL: u8 = 1;

/// A warning `status` op: a line Foxglove shows among the connection's
/// problems (a request this server did not follow, and why).
pub fn warning(message: &str) -> String {
    #[derive(Serialize)]
    #[serde(tag = "op", rename = "status")]
    struct Status<'a> {
        level: u8,
        message: &'a str,
    }
    to_json(&Status {
        level: WARNING_LEVEL,
        message,
    })
}

/// A JSON op as text.
fn to_json(op: &impl Serialize) -> String {
    // These ops hold strings, numbers and maps with string keys only, which
    // serde_json always serialises; the fallback is never taken.
    serde_json::to_string(op).unwrap_or_default()
}

/// One subscription a client asks for: its id, chosen by the client, on a
/// channel this server advertised.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "camelCase")]
pub struct Subscription {
    /// The subscription id, in every message-data frame it receives.
    pub id: u32,
    /// The channel, as advertised.
    pub channel_id: u64,
}

/// A JSON op from a client.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(tag = "op", rename_all = "camelCase")]
pub enum ClientOp {
    /// Start sending these channels, each under its subscription id.
    Subscribe {
        /// The new subscriptions.
        subscriptions: Vec<Subscription>,
    },
    /// Stop sending these subscriptions.
    #[serde(rename_all = "camelCase")]
    Unsubscribe {
        /// The ids given in earlier subscribes.
        subscription_ids: Vec<u32>,
    },
    /// An op of a capability this server does not declare.
    #[serde(other)]
    Unknown,
}

impl ClientOp {
    /// Parses a text message from a client.
    ///
    /// # Errors
    /// If `text` is not a JSON object with a string `op`, or a subscribe or
    /// unsubscribe lacks its fields.
    pub fn parse(text: &str) -> serde_json::Result<Self> {
        serde_json::from_str(text)
    }
}

/// The message-data frame of `payload` on `subscription_id`, logged at
/// `log_time_ns` (ns since the Unix epoch).
pub fn message_data(subscription_id: u32, log_time_ns: u64, payload: &[u8]) -> Vec<u8> {
    let mut frame = Vec::with_capacity(MESSAGE_DATA_HEADER_LEN + payload.len());
    frame.push(MESSAGE_DATA_OPCODE);
    frame.extend_from_slice(&subscription_id.to_le_bytes());
    frame.extend_from_slice(&log_time_ns.to_le_bytes());
    frame.extend_from_slice(payload);
    frame
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::Value;

    #[test]
    fn channel_ids_are_distinct_and_map_back() {
        for topic in Topic::ALL {
            assert_eq!(channel_topic(channel_id(topic)), Some(topic));
        }
        assert_eq!(channel_topic(0), None);
        assert_eq!(channel_topic(Topic::ALL.len() as u64 + 1), None);
    }

    #[test]
    fn server_info_has_the_fields_of_the_spec() {
        let info: Value = serde_json::from_str(&server_info("42")).unwrap();
        assert_eq!(
            info,
            serde_json::json!({
                "op": "serverInfo",
                "name": "rispa",
                "capabilities": [],
                "supportedEncodings": [],
                "metadata": {},
                "sessionId": "42",
            })
        );
    }

    #[test]
    fn advertise_has_one_channel_per_topic() {
        let op: Value = serde_json::from_str(&advertise()).unwrap();
        assert_eq!(op["op"], "advertise");
        let channels = op["channels"].as_array().unwrap();
        assert_eq!(channels.len(), Topic::ALL.len());
        for (channel, topic) in channels.iter().zip(Topic::ALL) {
            assert_eq!(channel["id"], channel_id(topic));
            assert_eq!(channel["topic"], topic.name());
            assert_eq!(channel["encoding"], "json");
            assert_eq!(channel["schemaName"], topic.schema_name());
            assert_eq!(channel["schemaEncoding"], "jsonschema");
            assert_eq!(
                channel["schema"].as_str().unwrap().as_bytes(),
                schema_bytes(topic)
            );
        }
    }

    #[test]
    fn a_warning_is_a_status_of_level_1() {
        let op: Value = serde_json::from_str(&warning("no")).unwrap();
        assert_eq!(
            op,
            serde_json::json!({"op": "status", "level": 1, "message": "no"})
        );
    }

    #[test]
    fn client_ops_parse() {
        let subscribe =
            r#"{"op":"subscribe","subscriptions":[{"id":0,"channelId":3},{"id":7,"channelId":5}]}"#;
        assert_eq!(
            ClientOp::parse(subscribe).unwrap(),
            ClientOp::Subscribe {
                subscriptions: vec![
                    Subscription {
                        id: 0,
                        channel_id: 3
                    },
                    Subscription {
                        id: 7,
                        channel_id: 5
                    },
                ]
            }
        );
        assert_eq!(
            ClientOp::parse(r#"{"op":"unsubscribe","subscriptionIds":[0,7]}"#).unwrap(),
            ClientOp::Unsubscribe {
                subscription_ids: vec![0, 7]
            }
        );
        assert_eq!(
            ClientOp::parse(r#"{"op":"getParameters","parameterNames":[]}"#).unwrap(),
            ClientOp::Unknown
        );
    }

    #[test]
    fn malformed_client_ops_are_errors() {
        for text in [
            "not json",
            "[1, 2]",
            r#"{"subscriptions": []}"#,
            r#"{"op": 5}"#,
            r#"{"op": "subscribe"}"#,
            r#"{"op": "subscribe", "subscriptions": [{"id": -1, "channelId": 1}]}"#,
            r#"{"op": "unsubscribe", "subscriptionIds": "all"}"#,
        ] {
            assert!(ClientOp::parse(text).is_err(), "{text}");
        }
    }

    #[test]
    fn message_data_is_opcode_id_time_payload() {
        let frame = message_data(0x0403_0201, 0x0c0b_0a09_0807_0605, b"{}");
        assert_eq!(
            frame,
            [1, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, b'{', b'}']
        );
    }
}
