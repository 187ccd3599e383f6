//! A live view of a running rispa recording, served over the Foxglove
//! WebSocket protocol.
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
//! loses its oldest messages, and the writer never waits for the network
//! (the file holds every message whatever the live view drops).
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

use std::collections::BTreeMap;
use std::net::{IpAddr, SocketAddr};
use std::sync::Arc;

use foxglove::websocket::ShutdownHandle;
use foxglove::{
    Context, FoxgloveError, PartialMetadata, RawChannel, Schema, WebSocketServerHandle,
};
use rispa_mcap::{schema_bytes, Tee, Topic, MESSAGE_ENCODING, SCHEMA_ENCODING};

/// The server name Foxglove shows for the connection.
const SERVER_NAME: &str = "rispa";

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
    /// The Foxglove SDK refused a channel or the server for another reason.
    #[error("cannot serve the live view on {addr}: {source}")]
    Foxglove {
        /// The address asked for.
        addr: SocketAddr,
        /// What the SDK said.
        #[source]
        source: FoxgloveError,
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

/// The channel of each topic, shared by the server and its tees.
type Channels = Arc<BTreeMap<Topic, Arc<RawChannel>>>;

/// A Foxglove WebSocket server that shows a recording while it is written.
///
/// It has its own Foxglove context (not the SDK's global one), so two
/// servers in one process keep their channels apart. [`LiveServer::stop`]
/// or dropping it stops the server and closes every connection; tees made
/// before then drop their messages from then on.
pub struct LiveServer {
    /// The context the channels and the server belong to, kept alive here
    /// (they hold it weakly: without it the channels close).
    _context: Arc<Context>,
    channels: Channels,
    /// `None` once stopped.
    handle: Option<WebSocketServerHandle>,
    local_addr: SocketAddr,
}

impl LiveServer {
    /// Starts serving the live view on `addr` (port 0: any free port, see
    /// [`LiveServer::local_addr`]), with one channel per topic of a rispa
    /// file.
    ///
    /// # Errors
    /// [`Error::Bind`] if `addr` cannot be bound (port in use, not this
    /// machine's address, a privileged port); [`Error::Foxglove`] if the SDK
    /// refuses a channel or the server.
    ///
    /// # Panics
    /// When called inside an async (tokio) runtime: the server starts on the
    /// SDK's own runtime and this call waits for it.
    pub fn start(addr: SocketAddr) -> Result<Self> {
        let context = Context::new();
        let refused = |source| Error::Foxglove { addr, source };
        let channels = Topic::ALL
            .into_iter()
            .map(|topic| Ok((topic, advertise(&context, topic).map_err(refused)?)))
            .collect::<Result<BTreeMap<_, _>>>()?;
        let handle = context
            .websocket_server()
            .name(SERVER_NAME)
            .bind(host(addr.ip()), addr.port())
            .start_blocking()
            .map_err(|source| match source {
                FoxgloveError::Bind(source) => Error::Bind { addr, source },
                source => refused(source),
            })?;
        let local_addr = SocketAddr::new(addr.ip(), handle.port());
        Ok(Self {
            _context: context,
            channels: Arc::new(channels),
            handle: Some(handle),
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
            channels: Arc::clone(&self.channels),
        })
    }

    /// Whether a connected client is subscribed to `topic` now.
    pub fn has_subscribers(&self, topic: Topic) -> bool {
        self.channels
            .get(&topic)
            .is_some_and(|channel| channel.has_sinks())
    }

    /// Stops the server: closes every connection and waits until each is closed.
    ///
    /// # Panics
    /// When called inside an async (tokio) runtime, as [`LiveServer::start`].
    pub fn stop(mut self) {
        if let Some(shutdown) = self.shut_down() {
            shutdown.wait_blocking();
        }
    }

    /// Stops accepting and closes the connections, once; the handle waits for them.
    fn shut_down(&mut self) -> Option<ShutdownHandle> {
        self.handle.take().map(WebSocketServerHandle::stop)
    }
}

impl Drop for LiveServer {
    /// Stops the server without waiting: connections still open are cut.
    fn drop(&mut self) {
        drop(self.shut_down());
    }
}

impl std::fmt::Debug for LiveServer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveServer")
            .field("local_addr", &self.local_addr)
            .field("running", &self.handle.is_some())
            .finish_non_exhaustive()
    }
}

/// The channel of `topic` in `context`: its name, its file's JSON schema, `json` messages.
fn advertise(
    context: &Arc<Context>,
    topic: Topic,
) -> std::result::Result<Arc<RawChannel>, FoxgloveError> {
    let schema = Schema::new(topic.schema_name(), SCHEMA_ENCODING, schema_bytes(topic));
    context
        .channel_builder(topic.name())
        .message_encoding(MESSAGE_ENCODING)
        .schema(schema)
        .build_raw()
}

/// `ip` as the SDK's `bind` takes a host (an IPv6 address in brackets).
fn host(ip: IpAddr) -> String {
    match ip {
        IpAddr::V4(ip) => ip.to_string(),
        IpAddr::V6(ip) => format!("[{ip}]"),
    }
}

/// The tee of a [`LiveServer`]: each message onto its topic's channel.
struct LiveTee {
    channels: Channels,
}

impl Tee for LiveTee {
    fn message(&mut self, topic: Topic, log_time_ns: u64, json: &[u8]) {
        if let Some(channel) = self.channels.get(&topic) {
            // Queues the message for each subscribed client, dropping the
            // oldest when a queue is full: it never blocks.
            channel.log_with_meta(json, PartialMetadata::with_log_time(log_time_ns));
        }
    }
}
