//! The `log` records of the drivers, shown and kept with the run.
//!
//! The drivers say what they notice through the [`log`] crate: a mux reset,
//! a sensor that was re-initialised, a DAC that cannot vent at start-up. A
//! front end installs [`install`] once (the CLI does, before anything else);
//! every such record then goes to stderr as one `warning:` line (each text
//! once: a bus that gives up every tick is one line, and the run's own
//! `error:` line stays the only one) and, while a run records on the
//! thread that logs it (a run's loop calls its rig on its own thread), into
//! its `/rispa/log` as `rispa.driver` lines (the recorder takes them at
//! each tick). Two runs on two threads keep their own records. Without it (the library used on its
//! own, or under Python) the records go wherever the host's logger sends
//! them, and nothing is kept.
//!
//! Records of the safety layer (`rispa_hw::safety`) and of this crate are
//! left out: the rig's listener records the vents already, and a run
//! reports its own end.

use std::cell::RefCell;
use std::sync::{Mutex, PoisonError};

use log::{Level, LevelFilter, Log, Metadata, Record};

/// At most this many records wait for a recorder; older ones are dropped
/// (and counted) so a driver that logs every tick cannot fill the memory.
pub const MAX_WAITING_RECORDS: usize = 10_000;

/// One record kept for the recording.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct Kept {
    pub level: Level,
    pub target: String,
    pub message: String,
}

/// What this thread keeps for its recorder.
#[derive(Default)]
struct Waiting {
    /// Recorders running on this thread: records are kept only while one is.
    recorders: usize,
    kept: Vec<Kept>,
    dropped: u64,
}

thread_local! {
    static WAITING: RefCell<Waiting> = RefCell::new(Waiting::default());
}

/// The logger [`install`] sets.
struct RunLogger;

/// Targets whose records are recorded by other means.
fn recorded_elsewhere(target: &str) -> bool {
    target.starts_with("rispa_hw::safety") || target.starts_with("rispa_lab")
}

impl Log for RunLogger {
    fn enabled(&self, metadata: &Metadata<'_>) -> bool {
        metadata.level() <= Level::Warn && !recorded_elsewhere(metadata.target())
    }

    fn log(&self, record: &Record<'_>) {
        if !self.enabled(record.metadata()) {
            return;
        }
        let message = record.args().to_string();
        if first_time(&message) {
            eprintln!("warning: {message}");
        }
        keep(Kept {
            level: record.level(),
            target: record.target().to_string(),
            message,
        });
    }

    fn flush(&self) {}
}

/// Texts already printed, at most [`MAX_WAITING_RECORDS`] of them.
static PRINTED: Mutex<Vec<String>> = Mutex::new(Vec::new());

/// Whether `message` has not been printed yet (and now counts as printed).
fn first_time(message: &str) -> bool {
    let mut printed = PRINTED.lock().unwrap_or_else(PoisonError::into_inner);
    if printed.iter().any(|p| p == message) {
        return false;
    }
    if printed.len() < MAX_WAITING_RECORDS {
        printed.push(message.to_string());
    }
    true
}

/// Keeps `kept` for this thread's recorder, if one is running.
fn keep(kept: Kept) {
    WAITING.with(|waiting| {
        let mut waiting = waiting.borrow_mut();
        if waiting.recorders == 0 {
            return;
        }
        if waiting.kept.len() >= MAX_WAITING_RECORDS {
            waiting.kept.remove(0);
            waiting.dropped += 1;
        }
        waiting.kept.push(kept);
    });
}

/// Sets the process's logger to one that prints the drivers' warnings and
/// errors to stderr and keeps them for the recording of the run in progress.
///
/// # Errors
/// When a logger is already set (only one can be, for the whole process).
pub fn install() -> Result<(), log::SetLoggerError> {
    log::set_logger(&RunLogger)?;
    log::set_max_level(LevelFilter::Warn);
    Ok(())
}

/// Held by a recorder while it runs: this thread's records are kept only then.
pub(crate) struct Keeping(());

impl Keeping {
    pub(crate) fn start() -> Self {
        WAITING.with(|w| w.borrow_mut().recorders += 1);
        Self(())
    }

    /// The records this thread kept since the last call, and how many were dropped.
    pub(crate) fn take(&self) -> (Vec<Kept>, u64) {
        WAITING.with(|w| {
            let mut w = w.borrow_mut();
            let dropped = std::mem::take(&mut w.dropped);
            (std::mem::take(&mut w.kept), dropped)
        })
    }
}

impl Drop for Keeping {
    fn drop(&mut self) {
        WAITING.with(|w| {
            let mut w = w.borrow_mut();
            w.recorders = w.recorders.saturating_sub(1);
            if w.recorders == 0 {
                w.kept.clear();
                w.dropped = 0;
            }
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_logger_keeps_driver_warnings_only_while_a_run_records() {
        // The only test in this crate that sets the process's logger.
        install().unwrap();
        assert!(install().is_err(), "a second logger replaced the first");
        log::warn!(target: "rispa_hw::drivers::routed", "before any run");
        let keeping = Keeping::start();
        log::warn!(target: "rispa_hw::drivers::routed", "mux 0x70 reset");
        log::info!(target: "rispa_hw::drivers::routed", "too fine to keep");
        log::error!(target: "rispa_hw::safety", "vent FAILED (the listener has it)");
        let (kept, dropped) = keeping.take();
        assert_eq!(dropped, 0);
        assert_eq!(kept.len(), 1, "{kept:?}");
        assert_eq!(kept[0].message, "mux 0x70 reset");
        assert_eq!(kept[0].level, Level::Warn);
        assert!(keeping.take().0.is_empty(), "taken twice");
        for k in 0..MAX_WAITING_RECORDS + 5 {
            log::warn!(target: "rispa_hw::bus", "glitch {k}");
        }
        let (kept, dropped) = keeping.take();
        assert_eq!((kept.len(), dropped), (MAX_WAITING_RECORDS, 5));
        assert_eq!(kept[0].message, "glitch 5");
        // Another thread's records are its own.
        std::thread::spawn(|| log::warn!(target: "rispa_hw::bus", "elsewhere"))
            .join()
            .unwrap();
        assert!(keeping.take().0.is_empty());
        drop(keeping);
        log::warn!(target: "rispa_hw::bus", "after the run");
        let again = Keeping::start();
        assert!(again.take().0.is_empty(), "kept while no run recorded");
    }
}
