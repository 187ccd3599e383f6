//! One client, on two threads: this one does the WebSocket handshake and
//! then writes (the greeting, then the queue), a second one reads the
//! client's requests.
//!
//! Both go through one [`Socket`]: reads from the TCP stream, writes of
//! whole frames under the connection's write lock, so a pong or close reply
//! from the reader never lands inside one of the writer's frames.

use std::io::{self, Read, Write};
use std::net::Shutdown;
use std::sync::Arc;
use std::thread;
use std::time::Duration;

use tungstenite::handshake::server::{ErrorResponse, Request, Response};
use tungstenite::handshake::HandshakeError;
use tungstenite::http::{header, HeaderValue, StatusCode};
use tungstenite::protocol::{Role, WebSocketConfig};
use tungstenite::{Message, WebSocket};

use crate::hub::{Connection, Hub, Next, Outgoing, Phase};
use crate::protocol::{self, ClientOp, SUBPROTOCOL};

/// How long a client has to send its handshake.
const HANDSHAKE_TIMEOUT: Duration = Duration::from_secs(10);

/// How long one write may wait for a client that does not read; past it
/// the client is dropped (its queue lost messages long before).
const WRITE_TIMEOUT: Duration = Duration::from_secs(5);

/// How long, after the server's Close frame, the client has to answer.
const CLOSE_TIMEOUT: Duration = Duration::from_secs(1);

/// The largest message a client may send (its requests are a few hundred bytes).
const MAX_CLIENT_MESSAGE_BYTES: usize = 1 << 20;

/// A connection's TCP stream as tungstenite reads and writes it.
struct Socket(Arc<Connection>);

impl Read for Socket {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        (&self.0.stream).read(buf)
    }
}

impl Write for Socket {
    /// Writes all of `buf`: tungstenite hands over whole frames, and each
    /// goes out whole under the write lock.
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.0.write_all(buf)?;
        Ok(buf.len())
    }

    fn flush(&mut self) -> io::Result<()> {
        (&self.0.stream).flush()
    }
}

/// Serves `connection` until the client or the server ends it, then
/// forgets it.
pub(crate) fn serve(hub: &Hub, connection: &Arc<Connection>) {
    let peer = connection.peer;
    match handshake(connection) {
        Ok(socket) if connection.open() => run(hub, connection, socket),
        Ok(_) => {}
        Err(reason) => log::info!("live view: no WebSocket with {peer}: {reason}"),
    }
    hub.remove(connection);
    // The socket may already be shut down; nothing is lost either way.
    let _ = connection.stream.shutdown(Shutdown::Both);
    connection.finish();
}

/// The server side of the WebSocket handshake, with the subprotocol.
fn handshake(connection: &Arc<Connection>) -> Result<WebSocket<Socket>, String> {
    let timeouts = connection
        .stream
        .set_read_timeout(Some(HANDSHAKE_TIMEOUT))
        .and_then(|()| connection.stream.set_write_timeout(Some(WRITE_TIMEOUT)));
    timeouts.map_err(|err| err.to_string())?;
    let config = WebSocketConfig::default()
        .max_message_size(Some(MAX_CLIENT_MESSAGE_BYTES))
        .max_frame_size(Some(MAX_CLIENT_MESSAGE_BYTES));
    let socket = Socket(Arc::clone(connection));
    let socket =
        tungstenite::accept_hdr_with_config(socket, negotiate, Some(config)).map_err(|err| {
            match err {
                HandshakeError::Failure(err) => err.to_string(),
                HandshakeError::Interrupted(_) => "the handshake timed out".to_string(),
            }
        })?;
    // From now on the reader waits for the client as long as it takes.
    connection
        .stream
        .set_read_timeout(None)
        .map_err(|err| err.to_string())?;
    Ok(socket)
}

/// Answers with the subprotocol if the client offers it; else refuses with
/// 400 Bad Request and a line that says what to offer.
fn negotiate(request: &Request, mut response: Response) -> Result<Response, ErrorResponse> {
    let offered = request
        .headers()
        .get_all(header::SEC_WEBSOCKET_PROTOCOL)
        .iter()
        .filter_map(|value| value.to_str().ok())
        .flat_map(|value| value.split(','))
        .any(|protocol| protocol.trim() == SUBPROTOCOL);
    if offered {
        response.headers_mut().insert(
            header::SEC_WEBSOCKET_PROTOCOL,
            HeaderValue::from_static(SUBPROTOCOL),
        );
        return Ok(response);
    }
    let body = format!("a Foxglove WebSocket server: offer the subprotocol {SUBPROTOCOL}\n");
    let mut refusal = ErrorResponse::new(None);
    *refusal.status_mut() = StatusCode::BAD_REQUEST;
    let headers = refusal.headers_mut();
    headers.insert(
        header::CONTENT_TYPE,
        HeaderValue::from_static("text/plain; charset=utf-8"),
    );
    headers.insert(header::CONTENT_LENGTH, HeaderValue::from(body.len()));
    headers.insert(header::CONNECTION, HeaderValue::from_static("close"));
    *refusal.body_mut() = Some(body);
    Err(refusal)
}

/// Runs an open connection: starts the reader, writes until the end, then
/// closes (with a goodbye when the server stops) and joins the reader.
fn run(hub: &Hub, connection: &Arc<Connection>, socket: WebSocket<Socket>) {
    let peer = connection.peer;
    let reader = {
        let connection = Arc::clone(connection);
        thread::Builder::new()
            .name("rispa-live-read".into())
            .spawn(move || read(&connection, socket))
    };
    let reader = match reader {
        Ok(reader) => reader,
        Err(err) => {
            log::warn!("live view: cannot serve {peer}: {err}");
            return;
        }
    };
    let mut out = WebSocket::from_raw_socket(Socket(Arc::clone(connection)), Role::Server, None);
    match write(hub, connection, &mut out) {
        Ok(Phase::Stopping) => {
            // Best effort: a client that cannot take the Close frame is cut below.
            if out.close(None).is_ok() {
                let _ = connection.stream.shutdown(Shutdown::Write);
                connection.wait_for_reader(CLOSE_TIMEOUT);
            }
        }
        Ok(_) => {}
        Err(err) => {
            connection.end();
            log::info!("live view: lost {peer}: {err}");
        }
    }
    // Ends the reader's wait, if it still waits.
    let _ = connection.stream.shutdown(Shutdown::Both);
    if reader.join().is_err() {
        log::warn!("live view: the reader of {peer} panicked");
    }
}

/// Sends the greeting, then each batch of the queue as it comes; returns
/// the phase that ended it.
fn write(
    hub: &Hub,
    connection: &Connection,
    out: &mut WebSocket<Socket>,
) -> tungstenite::Result<Phase> {
    for op in &hub.greeting {
        out.write(Message::text(op.as_str()))?;
    }
    out.flush()?;
    loop {
        let (messages, dropped) = match connection.next() {
            Next::Send { messages, dropped } => (messages, dropped),
            Next::Close(phase) => return Ok(phase),
        };
        if dropped > 0 {
            log::debug!(
                "live view: {} reads too slowly, {dropped} messages dropped",
                connection.peer
            );
        }
        for message in messages {
            out.write(frame(message))?;
        }
        out.flush()?;
    }
}

/// The WebSocket message of a queued message.
fn frame(message: Outgoing) -> Message {
    match message {
        Outgoing::Text(op) => Message::text(op),
        Outgoing::Data {
            subscription_id,
            log_time_ns,
            payload,
        } => Message::binary(protocol::message_data(
            subscription_id,
            log_time_ns,
            &payload,
        )),
    }
}

/// Reads the client's requests until it closes, goes away or breaks the
/// WebSocket protocol. Pings and close frames are answered by tungstenite.
fn read(connection: &Connection, mut socket: WebSocket<Socket>) {
    let peer = connection.peer;
    loop {
        match socket.read() {
            Ok(Message::Text(text)) => handle(connection, &text),
            Ok(Message::Binary(_)) => {
                log::debug!(
                    "live view: ignored a binary message from {peer} (no client publishing)"
                );
            }
            Ok(_) => {}
            Err(tungstenite::Error::ConnectionClosed | tungstenite::Error::AlreadyClosed) => break,
            Err(err) => {
                log::debug!("live view: {peer} ends: {err}");
                break;
            }
        }
    }
    connection.reader_done();
}

/// Follows one JSON request; a malformed one or a refused subscription is
/// logged and answered with a warning status, and the connection goes on.
fn handle(connection: &Connection, text: &str) {
    let peer = connection.peer;
    let warn = |problem: &str| connection.push(Outgoing::Text(protocol::warning(problem)));
    match ClientOp::parse(text) {
        Ok(ClientOp::Subscribe { subscriptions }) => {
            for problem in connection.subscribe(&subscriptions) {
                log::info!("live view: {peer}: {problem}");
                warn(&problem);
            }
        }
        Ok(ClientOp::Unsubscribe { subscription_ids }) => {
            connection.unsubscribe(&subscription_ids);
        }
        Ok(ClientOp::Unknown) => {
            log::debug!("live view: ignored a request from {peer}: {text:.80}")
        }
        Err(err) => {
            log::warn!("live view: a malformed request from {peer}: {err}");
            warn(&format!("a malformed request: {err}"));
        }
    }
}
