//! The client side of the Foxglove WebSocket protocol, as much as the tests
//! need: connect, read the JSON ops, subscribe, read message-data frames.

use std::net::{SocketAddr, TcpStream};
use std::time::Duration;

use serde_json::{json, Value};
use tungstenite::client::IntoClientRequest;
use tungstenite::http::HeaderValue;
use tungstenite::{Message, WebSocket};

/// The subprotocol the SDK's server accepts (it answers 400 to a client
/// offering only the older `foxglove.websocket.v1`).
pub const SUBPROTOCOL: &str = "foxglove.sdk.v1";

/// How long one read waits before the test fails instead of hanging.
const READ_TIMEOUT: Duration = Duration::from_secs(10);

/// Frames read while looking for one, before the test gives up.
const MAX_FRAMES: usize = 100;

/// The opcode of a binary message-data frame from the server.
const MESSAGE_DATA_OPCODE: u8 = 0x01;

/// One message-data frame: what the server sent on a subscription.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MessageData {
    pub subscription_id: u32,
    /// The message's log time (ns since the Unix epoch).
    pub log_time_ns: u64,
    pub payload: Vec<u8>,
}

/// A connected client.
pub struct Client {
    socket: WebSocket<TcpStream>,
}

impl Client {
    /// Connects to `addr` with the SDK's subprotocol, reads time out.
    pub fn connect(addr: SocketAddr) -> Self {
        let stream = TcpStream::connect(addr).expect("connect to the live view");
        stream.set_read_timeout(Some(READ_TIMEOUT)).unwrap();
        let mut request = format!("ws://{addr}").into_client_request().unwrap();
        request.headers_mut().insert(
            "Sec-WebSocket-Protocol",
            HeaderValue::from_static(SUBPROTOCOL),
        );
        let (socket, response) = tungstenite::client(request, stream).expect("WebSocket handshake");
        assert_eq!(
            response.headers()["Sec-WebSocket-Protocol"],
            SUBPROTOCOL,
            "the negotiated subprotocol"
        );
        Self { socket }
    }

    /// The next frame with data (a text or binary frame), whatever comes between.
    fn next_frame(&mut self) -> Message {
        loop {
            match self.socket.read().expect("a frame before the read timeout") {
                message @ (Message::Text(_) | Message::Binary(_)) => return message,
                Message::Close(frame) => panic!("the server closed the connection: {frame:?}"),
                _ => {}
            }
        }
    }

    /// The next JSON op from the server.
    pub fn next_op(&mut self) -> Value {
        for _ in 0..MAX_FRAMES {
            if let Message::Text(text) = self.next_frame() {
                return serde_json::from_str(&text).expect("a JSON op");
            }
        }
        panic!("no JSON op in {MAX_FRAMES} frames");
    }

    /// Subscribes to each `(subscription id, channel id)`.
    pub fn subscribe(&mut self, subscriptions: &[(u32, u64)]) {
        let subscriptions: Vec<Value> = subscriptions
            .iter()
            .map(|&(id, channel_id)| json!({"id": id, "channelId": channel_id}))
            .collect();
        let op = json!({"op": "subscribe", "subscriptions": subscriptions});
        self.socket
            .send(Message::text(op.to_string()))
            .expect("send subscribe");
    }

    /// The next `count` message-data frames, skipping JSON ops.
    pub fn message_data(&mut self, count: usize) -> Vec<MessageData> {
        let mut received = Vec::new();
        for _ in 0..MAX_FRAMES {
            if received.len() == count {
                return received;
            }
            if let Message::Binary(bytes) = self.next_frame() {
                received.push(parse_message_data(&bytes));
            }
        }
        panic!(
            "only {} of {count} message-data frames in {MAX_FRAMES} frames",
            received.len()
        );
    }
}

/// A binary frame: opcode 0x01, subscription id (u32 LE), log time (u64 LE), payload.
fn parse_message_data(bytes: &[u8]) -> MessageData {
    let (&opcode, rest) = bytes.split_first().expect("an empty binary frame");
    assert_eq!(
        opcode, MESSAGE_DATA_OPCODE,
        "a binary frame that is not message data"
    );
    assert!(
        rest.len() >= 12,
        "a message-data frame of {} bytes",
        bytes.len()
    );
    let (id, rest) = rest.split_at(4);
    let (time, payload) = rest.split_at(8);
    MessageData {
        subscription_id: u32::from_le_bytes(id.try_into().unwrap()),
        log_time_ns: u64::from_le_bytes(time.try_into().unwrap()),
        payload: payload.to_vec(),
    }
}
