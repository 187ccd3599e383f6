//! What the listener, the connections and the tees share: the connected
//! clients, what each is subscribed to, and each one's queue of messages.
//!
//! Locks are taken in one order (the hub's list, then a connection's
//! subscriptions, then its queue) and none is held while a socket is read or
//! written, so a tee waits at most for another thread's few instructions,
//! never for the network.

use std::collections::{BTreeMap, VecDeque};
use std::io::{self, Write};
use std::net::{Shutdown, SocketAddr, TcpStream};
use std::sync::{Arc, Condvar, Mutex, MutexGuard, PoisonError};
use std::time::{Duration, Instant};

use rispa_mcap::{Tee, Topic};

use crate::protocol::{self, Subscription};

/// How many messages a client's queue holds; when full, the oldest goes.
pub(crate) const MAX_QUEUED_MESSAGES: usize = 1024;

/// Locks `mutex`, also after a thread panicked holding it: every critical
/// section here leaves its data whole, so it stays usable.
pub(crate) fn lock<T>(mutex: &Mutex<T>) -> MutexGuard<'_, T> {
    mutex.lock().unwrap_or_else(PoisonError::into_inner)
}

/// The state one live view's threads and tees share.
pub(crate) struct Hub {
    state: Mutex<HubState>,
    /// The `serverInfo` and `advertise` ops, sent to each client first.
    pub(crate) greeting: [String; 2],
}

struct HubState {
    /// Set once by [`Hub::stop`]: no connection is registered after it.
    stopped: bool,
    connections: Vec<Arc<Connection>>,
}

impl Hub {
    /// A hub with no clients yet, greeting each with session `session_id`.
    pub(crate) fn new(session_id: &str) -> Self {
        Self {
            state: Mutex::new(HubState {
                stopped: false,
                connections: Vec::new(),
            }),
            greeting: [protocol::server_info(session_id), protocol::advertise()],
        }
    }

    /// Adds a connection just accepted; `false` (and not added) once stopped.
    pub(crate) fn register(&self, connection: Arc<Connection>) -> bool {
        let mut state = lock(&self.state);
        if !state.stopped {
            state.connections.push(connection);
        }
        !state.stopped
    }

    /// Forgets a connection that has ended.
    pub(crate) fn remove(&self, connection: &Arc<Connection>) {
        lock(&self.state)
            .connections
            .retain(|c| !Arc::ptr_eq(c, connection));
    }

    /// Registers no connection from now on; returns those to close.
    pub(crate) fn stop(&self) -> Vec<Arc<Connection>> {
        let mut state = lock(&self.state);
        state.stopped = true;
        state.connections.clone()
    }

    /// Whether [`Hub::stop`] was called.
    pub(crate) fn is_stopped(&self) -> bool {
        lock(&self.state).stopped
    }

    /// Whether a client is subscribed to `topic`.
    pub(crate) fn has_subscribers(&self, topic: Topic) -> bool {
        lock(&self.state)
            .connections
            .iter()
            .any(|connection| connection.is_subscribed(topic))
    }

    /// Queues `json` for every subscription to `topic`; never waits.
    fn publish(&self, topic: Topic, log_time_ns: u64, json: &[u8]) {
        let state = lock(&self.state);
        // One copy of the payload for all the clients, made only if one wants it.
        let mut payload: Option<Arc<[u8]>> = None;
        for connection in &state.connections {
            let subscriptions = lock(&connection.subscriptions);
            for (&subscription_id, _) in subscriptions.iter().filter(|(_, &t)| t == topic) {
                let payload = payload.get_or_insert_with(|| Arc::from(json));
                connection.push(Outgoing::Data {
                    subscription_id,
                    log_time_ns,
                    payload: Arc::clone(payload),
                });
            }
        }
    }
}

/// The tee of a [`LiveServer`](crate::LiveServer): each message to the
/// queues of the clients subscribed to its topic.
pub(crate) struct LiveTee {
    pub(crate) hub: Arc<Hub>,
}

impl Tee for LiveTee {
    fn message(&mut self, topic: Topic, log_time_ns: u64, json: &[u8]) {
        self.hub.publish(topic, log_time_ns, json);
    }
}

/// A message waiting in a client's queue.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) enum Outgoing {
    /// A JSON op.
    Text(String),
    /// A message on one of the client's subscriptions.
    Data {
        subscription_id: u32,
        /// Its log time (ns since the Unix epoch).
        log_time_ns: u64,
        payload: Arc<[u8]>,
    },
}

/// Where a connection is in its life.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Phase {
    /// Accepted; the WebSocket handshake is under way.
    Handshake,
    /// Serving: messages are queued and sent.
    Open,
    /// The server is stopping: the writer says goodbye (a Close frame).
    Stopping,
    /// The client has gone or failed: nothing more is sent.
    Ended,
}

/// What the writer of a connection does next.
#[derive(Debug, PartialEq, Eq)]
pub(crate) enum Next {
    /// Sends these messages; `dropped` were lost to a full queue before them.
    Send {
        messages: Vec<Outgoing>,
        dropped: u64,
    },
    /// Ends the connection, in this phase ([`Phase::Stopping`] or [`Phase::Ended`]).
    Close(Phase),
}

/// A client's queue and how far the connection has got.
struct Outbox {
    phase: Phase,
    queue: VecDeque<Outgoing>,
    /// Messages dropped from a full queue since the writer last looked.
    dropped: u64,
    /// The reader has returned (the client closed, went away or broke the protocol).
    reader_done: bool,
    /// The connection's thread is done with the socket.
    finished: bool,
}

/// One client's socket and shared state.
pub(crate) struct Connection {
    pub(crate) stream: TcpStream,
    pub(crate) peer: SocketAddr,
    /// Held while a whole frame is written, so the reader's replies (pong,
    /// close) and the writer's frames never interleave.
    write_lock: Mutex<()>,
    outbox: Mutex<Outbox>,
    /// Signalled when the outbox changes.
    changed: Condvar,
    /// Subscription id → its topic (a client has at most one per topic).
    subscriptions: Mutex<BTreeMap<u32, Topic>>,
}

impl Connection {
    /// A connection just accepted from `peer`.
    pub(crate) fn new(stream: TcpStream, peer: SocketAddr) -> Self {
        Self {
            stream,
            peer,
            write_lock: Mutex::new(()),
            outbox: Mutex::new(Outbox {
                phase: Phase::Handshake,
                queue: VecDeque::new(),
                dropped: 0,
                reader_done: false,
                finished: false,
            }),
            changed: Condvar::new(),
            subscriptions: Mutex::new(BTreeMap::new()),
        }
    }

    /// Writes `bytes` whole to the socket (one or more whole frames).
    pub(crate) fn write_all(&self, bytes: &[u8]) -> io::Result<()> {
        let _frame = lock(&self.write_lock);
        (&self.stream).write_all(bytes)
    }

    /// Queues `message`, dropping the oldest when the queue is full, and
    /// nothing once the connection is no longer open. Never waits.
    pub(crate) fn push(&self, message: Outgoing) {
        let mut outbox = lock(&self.outbox);
        if matches!(outbox.phase, Phase::Stopping | Phase::Ended) {
            return;
        }
        if outbox.queue.len() >= MAX_QUEUED_MESSAGES {
            outbox.queue.pop_front();
            outbox.dropped += 1;
        }
        outbox.queue.push_back(message);
        self.changed.notify_all();
    }

    /// After the handshake: serving from now on, unless the server stopped
    /// first (`false`).
    pub(crate) fn open(&self) -> bool {
        let mut outbox = lock(&self.outbox);
        if outbox.phase == Phase::Handshake {
            outbox.phase = Phase::Open;
        }
        outbox.phase == Phase::Open
    }

    /// The server stops: an open connection says goodbye, one still in its
    /// handshake is cut (its read returns at once).
    pub(crate) fn stop(&self) {
        let mut outbox = lock(&self.outbox);
        match outbox.phase {
            Phase::Handshake => {
                outbox.phase = Phase::Ended;
                // A socket already closed has nothing left to interrupt.
                let _ = self.stream.shutdown(Shutdown::Both);
            }
            Phase::Open => outbox.phase = Phase::Stopping,
            Phase::Stopping | Phase::Ended => {}
        }
        outbox.queue.clear();
        self.changed.notify_all();
    }

    /// The reader has returned: nothing more is sent but a goodbye already due.
    pub(crate) fn reader_done(&self) {
        let mut outbox = lock(&self.outbox);
        outbox.reader_done = true;
        if outbox.phase != Phase::Stopping {
            outbox.phase = Phase::Ended;
        }
        outbox.queue.clear();
        self.changed.notify_all();
    }

    /// Sending failed: nothing more is sent.
    pub(crate) fn end(&self) {
        let mut outbox = lock(&self.outbox);
        outbox.phase = Phase::Ended;
        outbox.queue.clear();
        self.changed.notify_all();
    }

    /// Waits until there is something to send or the connection closes.
    pub(crate) fn next(&self) -> Next {
        let outbox = lock(&self.outbox);
        let mut outbox = self
            .changed
            .wait_while(outbox, |o| o.phase == Phase::Open && o.queue.is_empty())
            .unwrap_or_else(PoisonError::into_inner);
        if outbox.phase != Phase::Open {
            return Next::Close(outbox.phase);
        }
        Next::Send {
            messages: outbox.queue.drain(..).collect(),
            dropped: std::mem::take(&mut outbox.dropped),
        }
    }

    /// After the goodbye: waits up to `timeout` for the reader to see the
    /// client's reply (or the socket end).
    pub(crate) fn wait_for_reader(&self, timeout: Duration) {
        let outbox = lock(&self.outbox);
        let _outbox = self
            .changed
            .wait_timeout_while(outbox, timeout, |o| !o.reader_done)
            .unwrap_or_else(PoisonError::into_inner);
    }

    /// The connection's thread is done: the socket is shut down, the reader joined.
    pub(crate) fn finish(&self) {
        let mut outbox = lock(&self.outbox);
        outbox.phase = Phase::Ended;
        outbox.finished = true;
        self.changed.notify_all();
    }

    /// Waits until [`Connection::finish`] or `deadline`, whichever is first;
    /// whether it finished.
    pub(crate) fn wait_until_finished(&self, deadline: Instant) -> bool {
        let timeout = deadline.saturating_duration_since(Instant::now());
        let outbox = lock(&self.outbox);
        let (outbox, _) = self
            .changed
            .wait_timeout_while(outbox, timeout, |o| !o.finished)
            .unwrap_or_else(PoisonError::into_inner);
        outbox.finished
    }

    /// Whether the client is subscribed to `topic`.
    fn is_subscribed(&self, topic: Topic) -> bool {
        lock(&self.subscriptions).values().any(|&t| t == topic)
    }

    /// Adds the client's `subscriptions`; returns why each refused one was
    /// (an unknown channel, an id in use, a channel already subscribed).
    pub(crate) fn subscribe(&self, subscriptions: &[Subscription]) -> Vec<String> {
        let mut active = lock(&self.subscriptions);
        let mut refused = Vec::new();
        for &Subscription { id, channel_id } in subscriptions {
            let Some(topic) = protocol::channel_topic(channel_id) else {
                refused.push(format!(
                    "subscription {id}: no channel {channel_id} (the channels are those advertised)"
                ));
                continue;
            };
            if let Some(other) = active.get(&id) {
                refused.push(format!(
                    "subscription {id}: the id is in use (on {})",
                    other.name()
                ));
            } else if let Some((other, _)) = active.iter().find(|(_, &t)| t == topic) {
                refused.push(format!(
                    "subscription {id}: {} is already subscribed as {other}",
                    topic.name()
                ));
            } else {
                active.insert(id, topic);
            }
        }
        refused
    }

    /// Removes the client's subscriptions `ids` (unknown ones are ignored),
    /// with their messages still queued.
    pub(crate) fn unsubscribe(&self, ids: &[u32]) {
        let mut active = lock(&self.subscriptions);
        active.retain(|id, _| !ids.contains(id));
        // Still holding the subscriptions: no tee can queue for them meanwhile.
        lock(&self.outbox).queue.retain(|message| {
            !matches!(message, Outgoing::Data { subscription_id, .. } if ids.contains(subscription_id))
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::net::TcpListener;

    /// A connection over a real loopback socket (never written to here).
    fn connection() -> (Connection, TcpStream) {
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let client = TcpStream::connect(listener.local_addr().unwrap()).unwrap();
        let (stream, peer) = listener.accept().unwrap();
        (Connection::new(stream, peer), client)
    }

    fn data(subscription_id: u32, log_time_ns: u64) -> Outgoing {
        Outgoing::Data {
            subscription_id,
            log_time_ns,
            payload: Arc::from(&b"{}"[..]),
        }
    }

    fn channel(topic: Topic) -> u64 {
        protocol::channel_id(topic)
    }

    #[test]
    fn a_full_queue_drops_its_oldest_messages() {
        let (connection, _client) = connection();
        assert!(connection.open());
        for k in 0..MAX_QUEUED_MESSAGES as u64 + 3 {
            connection.push(data(1, k));
        }
        let Next::Send { messages, dropped } = connection.next() else {
            panic!("an open connection with messages sends them");
        };
        assert_eq!(dropped, 3);
        assert_eq!(messages.len(), MAX_QUEUED_MESSAGES);
        assert_eq!(messages[0], data(1, 3));
    }

    #[test]
    fn subscriptions_are_checked() {
        let (connection, _client) = connection();
        let sensors = channel(Topic::Sensors);
        let refused = connection.subscribe(&[
            Subscription {
                id: 1,
                channel_id: sensors,
            },
            Subscription {
                id: 1,
                channel_id: channel(Topic::Scene),
            },
            Subscription {
                id: 2,
                channel_id: sensors,
            },
            Subscription {
                id: 3,
                channel_id: 999,
            },
        ]);
        assert_eq!(refused.len(), 3, "{refused:?}");
        assert!(connection.is_subscribed(Topic::Sensors));
        assert!(!connection.is_subscribed(Topic::Scene));
    }

    #[test]
    fn unsubscribing_drops_what_is_queued_for_it() {
        let (connection, _client) = connection();
        assert!(connection.open());
        let subscriptions = [
            Subscription {
                id: 1,
                channel_id: channel(Topic::Sensors),
            },
            Subscription {
                id: 2,
                channel_id: channel(Topic::Scene),
            },
        ];
        assert!(connection.subscribe(&subscriptions).is_empty());
        connection.push(data(1, 0));
        connection.push(data(2, 0));
        connection.unsubscribe(&[1, 7]);
        assert!(!connection.is_subscribed(Topic::Sensors));
        assert!(connection.is_subscribed(Topic::Scene));
        assert_eq!(
            connection.next(),
            Next::Send {
                messages: vec![data(2, 0)],
                dropped: 0
            }
        );
    }

    #[test]
    fn a_stopped_connection_closes_and_queues_nothing() {
        let (connection, _client) = connection();
        assert!(connection.open());
        connection.push(data(1, 0));
        connection.stop();
        connection.push(data(1, 1));
        assert_eq!(connection.next(), Next::Close(Phase::Stopping));
        connection.reader_done();
        assert_eq!(connection.next(), Next::Close(Phase::Stopping));
    }

    #[test]
    fn a_connection_stopped_in_its_handshake_never_opens() {
        let (connection, _client) = connection();
        connection.stop();
        assert!(!connection.open());
        assert_eq!(connection.next(), Next::Close(Phase::Ended));
    }

    #[test]
    fn the_tee_queues_for_subscribers_only() {
        let hub = Arc::new(Hub::new("1"));
        let (connection, _client) = connection();
        let connection = Arc::new(connection);
        assert!(hub.register(Arc::clone(&connection)));
        assert!(connection.open());
        let subscription = Subscription {
            id: 5,
            channel_id: channel(Topic::Command),
        };
        assert!(connection.subscribe(&[subscription]).is_empty());
        assert!(hub.has_subscribers(Topic::Command));
        assert!(!hub.has_subscribers(Topic::Sensors));
        let mut tee = LiveTee { hub };
        tee.message(Topic::Sensors, 1, b"{}");
        tee.message(Topic::Command, 2, b"{}");
        assert_eq!(
            connection.next(),
            Next::Send {
                messages: vec![data(5, 2)],
                dropped: 0
            }
        );
    }
}
