//! Where a [`TrajectoryWriter`](crate::TrajectoryWriter) also sends what it
//! writes: a [`Tee`] (a live view of the recording, e.g. `rispa-live`).

use crate::messages::Topic;

/// Where a writer also sends each message it writes (a live view).
///
/// The writer calls [`Tee::message`] once for every message, right after the
/// message went into the file, with the same JSON bytes and log time; a
/// message the writer refused (a bad time, a wrong length, a failed write)
/// never reaches the tee. Set one with
/// [`TrajectoryWriter::set_tee`](crate::TrajectoryWriter::set_tee).
///
/// A tee cannot make a write fail (it returns nothing) and runs on the
/// writer's thread, inside a recording's tick: it must return at once,
/// dropping what it cannot pass on rather than waiting, and must not panic.
pub trait Tee: Send {
    /// Takes the message `json` just written on `topic`, logged at
    /// `log_time_ns` (ns since the Unix epoch, the MCAP `log_time`).
    fn message(&mut self, topic: Topic, log_time_ns: u64, json: &[u8]);
}
