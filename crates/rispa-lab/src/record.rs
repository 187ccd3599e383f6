//! Writing a rig run: the MCAP writer plus the safety events of the rig, as `/rispa/log` lines.

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use rispa_core::trajectory::{Event, EventKind};
use rispa_core::units::{m_to_mm, pa_to_kpa};
use rispa_hw::pacing::JitterStats;
use rispa_hw::safety::{SafeRig, SafetyEvent};
use rispa_hw::traits::{PlantTruth, Rig};
use rispa_mcap::{LogLevel, State, TrajectoryWriter};

use crate::error::{Error, Result};
use crate::logging::{Keeping, MAX_WAITING_RECORDS};

/// Safety events collected by the rig's listener until the recorder writes them.
pub(crate) type SafetyQueue = Arc<Mutex<Vec<SafetyEvent>>>;

/// Points the rig's safety listener at a new queue (replacing any listener).
pub(crate) fn listen<R: Rig>(rig: &mut SafeRig<R>) -> SafetyQueue {
    let queue: SafetyQueue = Arc::new(Mutex::new(Vec::new()));
    let sink = Arc::clone(&queue);
    rig.set_listener(Some(Box::new(move |event: &SafetyEvent| {
        // A poisoned lock still holds the events; keep them.
        sink.lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
            .push(event.clone());
    })));
    queue
}

fn log_level(level: log::Level) -> LogLevel {
    match level {
        log::Level::Error => LogLevel::Error,
        log::Level::Warn => LogLevel::Warning,
        log::Level::Info => LogLevel::Info,
        log::Level::Debug | log::Level::Trace => LogLevel::Debug,
    }
}

/// An MCAP writer that keeps its times non-decreasing and turns safety events into log lines.
pub(crate) struct Recorder {
    writer: TrajectoryWriter,
    queue: SafetyQueue,
    now_secs: f64,
    /// Recording time of the last flush (s).
    flushed_secs: f64,
    /// The drivers' log records kept while this run records ([`crate::logging`]).
    keeping: Keeping,
}

/// Most recording time between two flushes of the file (s): what a hard kill can lose.
pub(crate) const FLUSH_SECS: f64 = 1.0;

impl Recorder {
    /// Starts the file at `path` (written as `<path>.partial` until finished).
    pub(crate) fn create(path: &Path, start_time_ns: u64, queue: SafetyQueue) -> Result<Self> {
        Ok(Self {
            writer: TrajectoryWriter::create(path, start_time_ns)?,
            queue,
            now_secs: 0.0,
            flushed_secs: 0.0,
            keeping: Keeping::start(),
        })
    }

    /// `time_secs`, or the latest time written if that is later (the file's times never go back).
    pub(crate) fn at(&mut self, time_secs: f64) -> f64 {
        if time_secs > self.now_secs {
            self.now_secs = time_secs;
        }
        self.now_secs
    }

    /// Flushes the file when [`FLUSH_SECS`] of recording have passed since the
    /// last flush: every complete chunk is then on its way to the disk.
    pub(crate) fn flush_if_due(&mut self) -> Result<()> {
        self.write_kept()?;
        if self.now_secs - self.flushed_secs >= FLUSH_SECS {
            self.writer.flush()?;
            self.flushed_secs = self.now_secs;
        }
        Ok(())
    }

    /// The temporary the recording is written to (what a hard kill leaves).
    pub(crate) fn temporary_path(&self) -> Option<PathBuf> {
        self.writer.temporary_path().map(Path::to_path_buf)
    }

    /// The writer, for the topic messages.
    pub(crate) fn writer(&mut self) -> &mut TrajectoryWriter {
        &mut self.writer
    }

    /// Writes a `/rispa/log` line for an event.
    pub(crate) fn event(
        &mut self,
        time_secs: f64,
        kind: EventKind,
        spa: Option<usize>,
        message: impl Into<String>,
    ) -> Result<()> {
        let time_secs = self.at(time_secs);
        self.writer.write_event(&Event {
            time_secs,
            kind,
            spa,
            message: message.into(),
        })?;
        Ok(())
    }

    /// Writes a free log line named `name`.
    pub(crate) fn log(
        &mut self,
        time_secs: f64,
        level: LogLevel,
        name: &str,
        message: &str,
    ) -> Result<()> {
        let time_secs = self.at(time_secs);
        self.writer.write_log(time_secs, level, name, message)?;
        Ok(())
    }

    /// Writes the drivers' log records kept since the last call as
    /// `rispa.driver` lines (and how many were dropped, if any were).
    fn write_kept(&mut self) -> Result<()> {
        let (kept, dropped) = self.keeping.take();
        let time_secs = self.now_secs;
        for record in kept {
            let level = log_level(record.level);
            let message = format!("{} ({})", record.message, record.target);
            self.writer
                .write_log(time_secs, level, "rispa.driver", &message)?;
        }
        if dropped > 0 {
            self.writer.write_log(
                time_secs,
                LogLevel::Warning,
                "rispa.driver",
                &format!("{dropped} driver log records were dropped (more than {MAX_WAITING_RECORDS} waiting)"),
            )?;
        }
        Ok(())
    }

    /// Writes every safety event collected so far: vents as `rispa.vent`,
    /// the rest as `rispa.safety`; and the drivers' kept log records.
    pub(crate) fn drain(&mut self, time_secs: f64) -> Result<()> {
        let _ = self.at(time_secs);
        self.write_kept()?;
        let events: Vec<SafetyEvent> = std::mem::take(
            &mut *self
                .queue
                .lock()
                .unwrap_or_else(|poisoned| poisoned.into_inner()),
        );
        for event in events {
            let time_secs = self.at(time_secs);
            let name = match event {
                SafetyEvent::Vented { .. } => rispa_mcap::event_log_name(EventKind::Vent, None),
                _ => "rispa.safety".to_string(),
            };
            self.writer.write_log(
                time_secs,
                log_level(event.level()),
                &name,
                &event.to_string(),
            )?;
        }
        Ok(())
    }

    /// Writes `/rispa/scene` for a tick of a rig run: the measured ring
    /// (`occlusion`, ratios), the true ring when the rig knows it, the
    /// `reference` (ratios) as a ghost.
    pub(crate) fn rig_scene(
        &mut self,
        time_secs: f64,
        geometry: &rispa_core::geometry::RingGeometry,
        occlusion: &[f64],
        truth: Option<&PlantTruth>,
        reference: Option<&[f64]>,
    ) -> Result<()> {
        let r0_m = geometry.lumen_radius_m;
        let ring = rispa_mcap::RingGeometry::new(
            r0_m,
            geometry.frame_inner_radius_m,
            geometry.spa_angles_rad(),
        )?;
        let to_m = |ratios: &[f64]| ratios.iter().map(|o| o * r0_m).collect::<Vec<f64>>();
        let truth_m: Option<Vec<f64>> =
            truth.map(|t| t.spas.iter().map(|s| s.displacement_m).collect());
        let time_secs = self.at(time_secs);
        self.writer.write_rig_scene(
            time_secs,
            &ring,
            &to_m(occlusion),
            truth_m.as_deref(),
            reference.map(to_m).as_deref(),
        )?;
        Ok(())
    }

    /// Finishes the file and returns its path.
    pub(crate) fn finish(self) -> Result<PathBuf> {
        Ok(self.writer.finish()?)
    }

    /// Finishes the file after its footer was written (`footer`); `first_error`
    /// is what ended the run, if an error did. When the file cannot be
    /// finished (a full disk, a failed write before) and its temporary holds
    /// what was recorded, the error is [`Error::Unfinished`] naming it, with
    /// the first cause rather than the writer's later complaints.
    pub(crate) fn finish_or_keep(
        self,
        footer: Result<()>,
        first_error: Option<String>,
    ) -> Result<PathBuf> {
        let temporary = self.temporary_path();
        let finished = self.finish();
        let failure = match (finished, footer) {
            (Ok(path), Ok(())) => return Ok(path),
            (Ok(_), Err(e)) | (Err(e), _) => e,
        };
        match temporary {
            Some(partial) if partial.exists() => Err(Error::Unfinished {
                cause: first_error.unwrap_or_else(|| failure.to_string()),
                partial,
            }),
            _ => Err(failure),
        }
    }

    /// Removes the file: for a run that failed before anything was recorded.
    pub(crate) fn discard(self) -> Result<()> {
        Ok(self.writer.discard()?)
    }
}
/// A `rispa.State` of the simulated truth (mm, mm/s, kPa).
pub(crate) fn truth_state(truth: &PlantTruth, _radius_mm: f64) -> State {
    State {
        occlusion: truth.spas.iter().map(|s| s.occlusion).collect(),
        displacement_mm: truth
            .spas
            .iter()
            .map(|s| m_to_mm(s.displacement_m))
            .collect(),
        // m/s to mm/s is the same factor as m to mm.
        velocity_mm_s: truth
            .spas
            .iter()
            .map(|s| m_to_mm(s.velocity_m_per_s))
            .collect(),
        pressure_kpa: truth
            .spas
            .iter()
            .map(|s| pa_to_kpa(s.pressure_pa))
            .collect(),
        clamped: vec![false; truth.spas.len()],
        repeat: None,
        phase: None,
    }
}

/// The one-line timing summary of a real-time loop.
pub(crate) fn jitter_message(jitter: &JitterStats) -> String {
    format!(
        "timing: {} ticks on absolute deadlines, lateness mean {:.3} ms, p99 {:.3} ms, max {:.3} ms, {} overruns (> half a period)",
        jitter.ticks,
        jitter.mean_secs * 1e3,
        jitter.p99_secs * 1e3,
        jitter.max_secs * 1e3,
        jitter.overruns
    )
}
