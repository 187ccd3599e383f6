//! The client side of the Foxglove WebSocket protocol, as much as the tests
//! need: connect, read the JSON ops, subscribe, read message-data frames.

use std::net::{SocketAddr, TcpStream};
use std::time::Duration;

use serde_json::{json, Value};
use tungstenite::client::IntoClientRequest;
use tungstenite::http::HeaderValue;
use tungstenite::{Message, WebSocket};

/// What a connection attempt got back: a WebSocket, or the HTTP refusal.
pub type Handshake = Result<Client, tungstenite::Error>;

/// The subprotocol of the Foxglove WebSocket protocol v1, as the spec names it.
pub const SUBPROTOCOL: &str = "foxglove.websocket.v1";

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
    /// The subprotocol the server answered with.
    subprotocol: Option<String>,
}

impl Client {
    /// Connects to `addr` offering the protocol's subprotocol; reads time out.
    pub fn connect(addr: SocketAddr) -> Self {
        let client = Self::offering(addr, Some(SUBPROTOCOL)).expect("WebSocket handshake");
        assert_eq!(
            client.subprotocol.as_deref(),
            Some(SUBPROTOCOL),
            "the negotiated subprotocol"
        );
        client
    }

    /// Connects to `addr` offering `subprotocols` (a header value, if any).
    pub fn offering(addr: SocketAddr, subprotocols: Option<&'static str>) -> Handshake {
        let stream = TcpStream::connect(addr).expect("connect to the live view");
        stream.set_read_timeout(Some(READ_TIMEOUT)).unwrap();
        let mut request = format!("ws://{addr}").into_client_request().unwrap();
        if let Some(subprotocols) = subprotocols {
            request.headers_mut().insert(
                "Sec-WebSocket-Protocol",
                HeaderValue::from_static(subprotocols),
            );
        }
        let (socket, response) = tungstenite::client(request, stream).map_err(|err| match err {
            tungstenite::HandshakeError::Failure(err) => err,
            tungstenite::HandshakeError::Interrupted(_) => panic!("the handshake timed out"),
        })?;
        let subprotocol = response
            .headers()
            .get("Sec-WebSocket-Protocol")
            .map(|value| value.to_str().unwrap().to_owned());
        Ok(Self {
            socket,
            subprotocol,
        })
    }

    /// Sends a text message as it is (JSON or not).
    pub fn send_text(&mut self, text: &str) {
        self.socket
            .send(Message::text(text))
            .expect("send a text message");
    }

    /// Reads (skipping what was sent before) until the server closes the
    /// connection; panics on a read timeout.
    pub fn expect_close(&mut self) {
        for _ in 0..MAX_FRAMES {
            match self.socket.read() {
                Ok(_) => {}
                Err(tungstenite::Error::ConnectionClosed) => return,
                Err(tungstenite::Error::Io(err))
                    if err.kind() == std::io::ErrorKind::WouldBlock
                        || err.kind() == std::io::ErrorKind::TimedOut =>
                {
                    panic!("the server did not close the connection: {err}")
                }
                // A reset or a closed socket is a close too.
                Err(_) => return,
            }
        }
        panic!("no close in {MAX_FRAMES} frames");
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

    /// Counts the message-data frames until the connection ends (a close, a
    /// reset); panics on a read timeout.
    pub fn count_until_closed(&mut self) -> usize {
        let mut count = 0;
        loop {
            match self.socket.read() {
                Ok(Message::Binary(bytes)) => {
                    parse_message_data(&bytes);
                    count += 1;
                }
                Ok(_) => {}
                Err(tungstenite::Error::Io(err))
                    if err.kind() == std::io::ErrorKind::WouldBlock
                        || err.kind() == std::io::ErrorKind::TimedOut =>
                {
                    panic!("the server did not close the connection: {err}")
                }
                Err(_) => return count,
            }
        }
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

    /// Ends the subscriptions `ids`.
    pub fn unsubscribe(&mut self, ids: &[u32]) {
        let op = json!({"op": "unsubscribe", "subscriptionIds": ids});
        self.socket
            .send(Message::text(op.to_string()))
            .expect("send unsubscribe");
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
