//! The `log` records of the drivers, shown and kept with the run.
//!
//! The drivers say what they notice through the [`log`] crate: a mux reset,
//! a sensor that was re-initialised, a DAC that cannot vent at start-up. A
//! front end installs [`install`] once (the CLI does, before anything else);
//! every such record then goes to stderr as one `warning:` line (each text
//! once: a bus that gives up every tick is one line, and the run's own
//! `error:` line stays the only one) and, while
//! a run records, into its `/rispa/log` as `rispa.driver` lines (the
//! recorder takes them at each tick). Without it (the library used on its
//! own, or under Python) the records go wherever the host's logger sends
//! them, and nothing is kept.
//!
//! Records of the safety layer (`rispa_hw::safety`) and of this crate are
//! left out: the rig's listener records the vents already, and a run
//! reports its own end.

use std::sync::atomic::{AtomicUsize, Ordering};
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

/// Records waiting for a recorder, and how many were dropped.
static WAITING: Mutex<(Vec<Kept>, u64)> = Mutex::new((Vec::new(), 0));
/// Recorders running now: records are kept only while one is.
static RECORDING: AtomicUsize = AtomicUsize::new(0);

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
        if RECORDING.load(Ordering::SeqCst) > 0 {
            keep(Kept {
                level: record.level(),
                target: record.target().to_string(),
                message,
            });
        }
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

fn keep(kept: Kept) {
    let mut waiting = WAITING.lock().unwrap_or_else(PoisonError::into_inner);
    if waiting.0.len() >= MAX_WAITING_RECORDS {
        waiting.0.remove(0);
        waiting.1 += 1;
    }
    waiting.0.push(kept);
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

/// Held by a recorder while it runs: records are kept only then.
pub(crate) struct Keeping(());

impl Keeping {
    pub(crate) fn start() -> Self {
        RECORDING.fetch_add(1, Ordering::SeqCst);
        Self(())
    }

    /// The records kept since the last call, and how many were dropped.
    pub(crate) fn take(&self) -> (Vec<Kept>, u64) {
        let mut waiting = WAITING.lock().unwrap_or_else(PoisonError::into_inner);
        let dropped = std::mem::take(&mut waiting.1);
        (std::mem::take(&mut waiting.0), dropped)
    }
}

impl Drop for Keeping {
    fn drop(&mut self) {
        RECORDING.fetch_sub(1, Ordering::SeqCst);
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
        drop(keeping);
        log::warn!(target: "rispa_hw::bus", "after the run");
        assert!(WAITING.lock().unwrap().0.is_empty());
    }
}
