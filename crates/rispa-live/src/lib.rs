//! A live view of a running rispa recording, served over the Foxglove
//! WebSocket protocol v1.
//!
//! A [`LiveServer`] advertises one channel per topic of a rispa trajectory
//! file ([`Topic::ALL`]: the same names, the same JSON schemas, encoding
//! `json`), and its [`LiveServer::tee`] passes on every message a
//! [`TrajectoryWriter`](rispa_mcap::TrajectoryWriter) writes, with the same
//! bytes and log time: Foxglove shows a run while it is recorded exactly as
//! it will show the file afterwards (the same layout works for both).
//!
//! **Connecting.** In Foxglove: *Open connection* → *Foxglove WebSocket* →
//! `ws://HOST:PORT`, with the address the server was started on (for a rig
//! on another machine, start the server on `0.0.0.0:PORT` and give that
//! machine's name or address as `HOST`). Foxglove lists the topics and
//! subscribes to those its panels show; only they are sent.
//!
//! **Never in the way of the recording.** The tee hands each message to a
//! queue per connected client and returns: a client that reads too slowly
//! loses its oldest messages (each queue holds 1024), and the writer never
//! waits for the network (the file holds every message whatever the live
//! view drops).
//!
//! **The protocol.** The server speaks the subprotocol
//! `foxglove.websocket.v1` of the public Foxglove WebSocket spec and refuses
//! a client that does not offer it with `400 Bad Request` (a line of text
//! says what to offer). On connect a client gets `serverInfo` (name `rispa`,
//! no optional capabilities) and one `advertise` of every channel; it may
//! `subscribe` and `unsubscribe`, and each message on a subscription comes as
//! a binary message-data frame (opcode `0x01`, the subscription id as a u32,
//! the log time in ns as a u64, both little-endian, then the JSON). Other ops
//! are ignored; a malformed request or a refused subscription is logged and
//! answered with a warning `status`, and the connection goes on; a client
//! that breaks the WebSocket framing is closed.
//!
//! **Threads.** One accepts connections; each client has a writer (the
//! handshake, the greeting, its queue) and a reader (its requests). Plain
//! std threads and tungstenite's blocking WebSocket: no async runtime.
//!
//! # Examples
//! ```
//! use rispa_live::LiveServer;
//! use rispa_mcap::{Command, TrajectoryWriter};
//!
//! let server = LiveServer::start("127.0.0.1:0".parse()?)?;
//! println!("Foxglove: ws://{}", server.local_addr());
//! let dir = tempfile::tempdir()?;
//! let mut writer = TrajectoryWriter::create(dir.path().join("run.mcap"), 0)?;
//! writer.set_tee(Some(server.tee()));
//! writer.write_command(0.0, &Command { pressure_kpa: vec![10.0], ..Command::default() })?;
//! writer.finish()?;
//! server.stop();
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use std::net::{Shutdown, SocketAddr, TcpListener, TcpStream};
use std::sync::Arc;
use std::thread::{self, JoinHandle};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use rispa_mcap::{Tee, Topic};

mod connection;
mod hub;
mod protocol;

use hub::{Connection, Hub, LiveTee};

/// The WebSocket subprotocol a client must offer: the Foxglove WebSocket
/// protocol v1.
pub const SUBPROTOCOL: &str = protocol::SUBPROTOCOL;

/// How often the listener looks for a new connection, and for a stop.
const ACCEPT_POLL: Duration = Duration::from_millis(50);

/// How long [`LiveServer::stop`] lets the clients take their goodbye
/// before it cuts the connections still open (a client that does not read).
const GOODBYE_TIMEOUT: Duration = Duration::from_secs(2);

/// Everything that can go wrong while starting a live view.
///
/// The `Display` text is one line that names the address and the cause.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The address could not be bound: the port is taken, the address is not
    /// this machine's, or the port needs privileges.
    #[error("cannot serve the live view on {addr}: {}", bind_reason(source))]
    Bind {
        /// The address asked for.
        addr: SocketAddr,
        /// What the operating system said.
        #[source]
        source: std::io::Error,
    },
    /// The address was bound but the server could not start listening on it
    /// (the socket refused a setting, or no thread could be started).
    #[error("cannot serve the live view on {addr}: {source}")]
    Listen {
        /// The address asked for.
        addr: SocketAddr,
        /// What the operating system said.
        #[source]
        source: std::io::Error,
    },
}

/// `Result` with this crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// The few words that say why a bind failed.
fn bind_reason(source: &std::io::Error) -> String {
    match source.kind() {
        std::io::ErrorKind::AddrInUse => "address in use".into(),
        std::io::ErrorKind::AddrNotAvailable => "not an address of this machine".into(),
        std::io::ErrorKind::PermissionDenied => "permission denied".into(),
        _ => source.to_string(),
    }
}

/// A Foxglove WebSocket server that shows a recording while it is written.
///
/// Each server has its own clients and threads, so two in one process keep
/// apart. [`LiveServer::stop`] or dropping it stops the server: it closes
/// every connection and joins every thread; tees made before then drop
/// their messages from then on.
pub struct LiveServer {
    hub: Arc<Hub>,
    /// The listener thread, which hands back the clients' threads when it
    /// ends; `None` once stopped.
    listener: Option<JoinHandle<Vec<JoinHandle<()>>>>,
    local_addr: SocketAddr,
}

impl LiveServer {
    /// Starts serving the live view on `addr` (port 0: any free port, see
    /// [`LiveServer::local_addr`]), with one channel per topic of a rispa
    /// file.
    ///
    /// # Errors
    /// [`Error::Bind`] if `addr` cannot be bound (port in use, not this
    /// machine's address, a privileged port); [`Error::Listen`] if the bound
    /// socket or the listener thread cannot be set up.
    pub fn start(addr: SocketAddr) -> Result<Self> {
        let listener = TcpListener::bind(addr).map_err(|source| Error::Bind { addr, source })?;
        let failed = |source| Error::Listen { addr, source };
        let local_addr = listener.local_addr().map_err(failed)?;
        // Polled, so that the thread sees a stop without a connection.
        listener.set_nonblocking(true).map_err(failed)?;
        let hub = Arc::new(Hub::new(&session_id()));
        let listener = {
            let hub = Arc::clone(&hub);
            thread::Builder::new()
                .name("rispa-live".into())
                .spawn(move || listen(&listener, &hub))
                .map_err(failed)?
        };
        Ok(Self {
            hub,
            listener: Some(listener),
            local_addr,
        })
    }

    /// The address the server listens on, with the port it was given.
    pub fn local_addr(&self) -> SocketAddr {
        self.local_addr
    }

    /// A tee for [`TrajectoryWriter::set_tee`](rispa_mcap::TrajectoryWriter::set_tee)
    /// that sends each message to the clients subscribed to its topic, at its
    /// log time (ns since the Unix epoch). It never waits: see the crate docs.
    pub fn tee(&self) -> Box<dyn Tee> {
        Box::new(LiveTee {
            hub: Arc::clone(&self.hub),
        })
    }

    /// Whether a connected client is subscribed to `topic` now.
    pub fn has_subscribers(&self, topic: Topic) -> bool {
        self.hub.has_subscribers(topic)
    }

    /// Stops the server: says goodbye to every client (a WebSocket Close),
    /// closes every connection and joins every thread.
    ///
    /// A client that does not take its goodbye is cut after 2 s.
    pub fn stop(mut self) {
        self.shut_down();
    }

    /// Stops, once: no new connection, every open one closed, every thread joined.
    fn shut_down(&mut self) {
        let Some(listener) = self.listener.take() else {
            return;
        };
        let connections = self.hub.stop();
        for connection in &connections {
            connection.stop();
        }
        let deadline = Instant::now() + GOODBYE_TIMEOUT;
        for connection in &connections {
            if !connection.wait_until_finished(deadline) {
                // Ends a write the client does not read, and with it the thread.
                let _ = connection.stream.shutdown(Shutdown::Both);
            }
        }
        // The listener sees the stop within one poll and hands over the
        // clients' threads; one that panicked has none left to join.
        let clients = listener.join().unwrap_or_default();
        for client in clients {
            // A client thread that panicked is over all the same.
            let _ = client.join();
        }
    }
}

impl Drop for LiveServer {
    /// Stops the server as [`LiveServer::stop`] does.
    fn drop(&mut self) {
        self.shut_down();
    }
}

impl std::fmt::Debug for LiveServer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveServer")
            .field("local_addr", &self.local_addr)
            .field("running", &self.listener.is_some())
            .finish_non_exhaustive()
    }
}

/// The session id of a server started now: the time (ns since the Unix
/// epoch), so that a client sees a restarted server as a new one.
fn session_id() -> String {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |since| since.as_nanos())
        .to_string()
}

/// Accepts connections until the hub stops; returns the clients' threads
/// still running.
fn listen(listener: &TcpListener, hub: &Arc<Hub>) -> Vec<JoinHandle<()>> {
    let mut clients: Vec<JoinHandle<()>> = Vec::new();
    while !hub.is_stopped() {
        match listener.accept() {
            Ok((stream, peer)) => clients.extend(accept(hub, stream, peer)),
            Err(err) if err.kind() == std::io::ErrorKind::WouldBlock => thread::sleep(ACCEPT_POLL),
            Err(err) => {
                log::warn!("live view: cannot accept a connection: {err}");
                thread::sleep(ACCEPT_POLL);
            }
        }
        clients.retain(|client| !client.is_finished());
    }
    clients
}

/// Registers a connection just accepted and starts its thread.
fn accept(hub: &Arc<Hub>, stream: TcpStream, peer: SocketAddr) -> Option<JoinHandle<()>> {
    // The listener polls, but each client's threads block (some platforms
    // pass the listener's mode on).
    if let Err(err) = stream.set_nonblocking(false) {
        log::warn!("live view: cannot serve {peer}: {err}");
        return None;
    }
    // Small frames go out at once; a failure only delays them.
    let _ = stream.set_nodelay(true);
    let connection = Arc::new(Connection::new(stream, peer));
    if !hub.register(Arc::clone(&connection)) {
        return None;
    }
    let thread = {
        let (hub, connection) = (Arc::clone(hub), Arc::clone(&connection));
        thread::Builder::new()
            .name("rispa-live-client".into())
            .spawn(move || connection::serve(&hub, &connection))
    };
    match thread {
        Ok(thread) => Some(thread),
        Err(err) => {
            log::warn!("live view: cannot serve {peer}: {err}");
            hub.remove(&connection);
            None
        }
    }
}
