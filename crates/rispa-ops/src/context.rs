//! What every step is given besides its request: who asked, the stop flag,
//! and where progress goes; and what a step is.

use std::net::SocketAddr;

use rispa_hw::pacing::StopRequest;
use rispa_live::LiveServer;
use rispa_mcap::provenance::Invocation;
use rispa_mcap::SharedTee;
use serde::Serialize;

use crate::error;

/// How far a step is: `done` of `total` units (samples, ticks, steps).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Progress {
    /// Units done.
    pub done: u64,
    /// Units in all (0 while unknown).
    pub total: u64,
    /// The repeat under way (0-based), for steps that repeat.
    pub repeat: Option<u32>,
}

/// The context of one step: who asked (recorded in every file it writes),
/// the stop flag a signal handler sets, an optional progress callback, and
/// where a rig run is also served live.
pub struct Context<'a> {
    /// Who asked: the interface and its command line or call.
    pub invocation: Invocation,
    /// Set by a signal handler (or a caller) to stop the step at its next check.
    pub stop: StopRequest,
    /// A step that records a rig run (replay, calibrate) serves it here too,
    /// as it is recorded, over the Foxglove WebSocket protocol ([`rispa_live`]).
    pub live: Option<SocketAddr>,
    progress: Option<&'a mut (dyn FnMut(Progress) + Send)>,
}

impl<'a> Context<'a> {
    /// A context for `invocation`, with a stop flag nobody sets and no progress.
    pub fn new(invocation: Invocation) -> Self {
        Self {
            invocation,
            stop: StopRequest::new(),
            live: None,
            progress: None,
        }
    }

    /// The same context, serving rig runs live at `addr`.
    pub fn with_live(mut self, addr: SocketAddr) -> Self {
        self.live = Some(addr);
        self
    }

    /// Starts the live view if one was asked for: the server (stopped when
    /// dropped) and the tee a run's recorder writes into.
    ///
    /// # Errors
    /// [`rispa_live::Error`] when the address cannot be served.
    pub(crate) fn serve_live(&self) -> error::Result<Option<(LiveServer, SharedTee)>> {
        let Some(addr) = self.live else {
            return Ok(None);
        };
        let server = LiveServer::start(addr)?;
        let tee = SharedTee::new(server.tee());
        Ok(Some((server, tee)))
    }

    /// The same context, stopped by `stop`.
    pub fn with_stop(mut self, stop: StopRequest) -> Self {
        self.stop = stop;
        self
    }

    /// The same context, reporting progress to `progress`.
    pub fn with_progress(mut self, progress: &'a mut (dyn FnMut(Progress) + Send)) -> Self {
        self.progress = Some(progress);
        self
    }

    /// Tells the caller how far the step is.
    pub fn progress(&mut self, progress: Progress) {
        if let Some(report) = self.progress.as_mut() {
            report(progress);
        }
    }

    /// The signal that asked the step to stop, if one did.
    pub fn stopped(&self) -> Option<i32> {
        self.stop.requested()
    }
}

/// One user-level step: a request that runs in a [`Context`] and gives a report.
///
/// Every command of the CLI and every function of the Python module is one
/// `Step`: the front end builds the request from its arguments, calls
/// [`Step::run`], and shows the report (`--json` and Python's results are its
/// serialized form).
pub trait Step {
    /// What the step gives back.
    type Report: Serialize;

    /// Runs the step.
    ///
    /// # Errors
    /// Whatever the request cannot do, in one line; a step that fails leaves
    /// no half-written file looking finished.
    fn run(&self, context: &mut Context<'_>) -> error::Result<Self::Report>;
}

/// How a step that did not fail ended.
///
/// Serialized as three keys, whatever the status: `status` (`completed`,
/// `interrupted` or `faulted`), `signal` and `fault` (each null unless it applies).
#[derive(Debug, Clone, PartialEq)]
pub enum Status {
    /// It did everything it was asked.
    Completed,
    /// A signal stopped it (the rig vented, the files finished or removed).
    Interrupted {
        /// The signal's number.
        signal: i32,
    },
    /// A fault on the rig stopped it (the rig vented, the recording kept).
    Faulted {
        /// The fault.
        fault: rispa_lab::faults::FaultRecord,
    },
}

impl Status {
    /// The status's name: `completed`, `interrupted` or `faulted`.
    pub fn name(&self) -> &'static str {
        match self {
            Status::Completed => "completed",
            Status::Interrupted { .. } => "interrupted",
            Status::Faulted { .. } => "faulted",
        }
    }

    /// The process exit code a front end gives this status: 0, 128 + the
    /// signal, or 3 for a rig fault.
    pub fn exit_code(&self) -> u8 {
        match self {
            Status::Completed => 0,
            Status::Interrupted { signal } => 128u8.saturating_add(*signal as u8),
            Status::Faulted { .. } => 3,
        }
    }
}

impl Serialize for Status {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        #[derive(Serialize)]
        struct Record<'a> {
            status: &'static str,
            signal: Option<i32>,
            fault: Option<&'a rispa_lab::faults::FaultRecord>,
        }
        Record {
            status: self.name(),
            signal: match self {
                Status::Interrupted { signal } => Some(*signal),
                _ => None,
            },
            fault: match self {
                Status::Faulted { fault } => Some(fault),
                _ => None,
            },
        }
        .serialize(serializer)
    }
}
