//! How every loop that moves valves ends: the release and the vent check.
//!
//! - **Release** (each repeat of a replay, and the staircase, that reached
//!   its end): the last set-points are held
//!   for the fault monitor's persistence, so that a leak or a stuck valve in
//!   the last ticks is still seen (twice over), then every valve is driven to 0 kPa
//!   through itself until the valve model is there and for the persistence
//!   again: a valve stuck at its last pressure shows here, where the vent's
//!   dump path would hide it. `ReleaseTicks` counts the ticks.
//! - **Vent check** (every end: finished, a signal, a fault, an error): once
//!   the rig has vented, the feedback is read every tick until every channel
//!   has stayed within the monitor's tolerance of 0 kPa for the persistence,
//!   or the vent's time is up (`VentWatch`). A channel still holding
//!   pressure then is a failed vent: [`VentCheck`] names it, and the run
//!   ends with [`crate::Error::VentFailed`] (exit 3 in the CLI), never with
//!   "vented".

use rispa_hw::safety::SafeRig;
use rispa_hw::traits::{Rig, RigReading};

use crate::faults::ValveMonitor;
pub use crate::vent::VentCheck;

/// Longest vent check (s), whatever the valve model says: a vent that has
/// not brought the feedback down by then has failed.
pub const MAX_VENT_CHECK_SECS: f64 = 30.0;

/// The valve model's time to vent is multiplied by this to give the check's
/// window: a real vent somewhat slower than its model is not a failure.
const VENT_TIME_MARGIN: f64 = 2.0;

/// The error of a failed vent ([`VentCheck::failure`] is `line`): what
/// ended the run (`end`, e.g. `after SIGINT`) and what became of its
/// recording (`finished`: its path, or why it could not be finished), after
/// the line.
pub(crate) fn vent_failed(
    line: String,
    end: &str,
    finished: Option<Result<&std::path::Path, String>>,
    check: VentCheck,
) -> crate::Error {
    let (file, recording) = match finished {
        Some(Ok(path)) => (String::new(), Some(path.to_path_buf())),
        Some(Err(e)) => (format!("; {e}"), None),
        None => (String::new(), None),
    };
    crate::Error::VentFailed {
        message: format!("{line} ({end}{file})"),
        check: Box::new(check),
        recording,
    }
}

/// One reading for the vent check: everything, or when that fails the
/// valve feedback alone (the counts then `None`), or why neither could be read.
pub(crate) fn read_for_check<R: Rig>(rig: &mut SafeRig<R>) -> Result<RigReading, String> {
    match rig.read_all() {
        Ok(reading) => Ok(reading),
        Err(all) => match rig.read_feedback() {
            Ok(pressure_pa) => Ok(RigReading {
                counts: vec![None; pressure_pa.len()],
                pressure_pa,
            }),
            Err(feedback) => Err(format!("{all}; the feedback alone: {feedback}")),
        },
    }
}

/// The ticks of the release at the end of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct ReleaseTicks {
    /// Ticks at the last set-points.
    pub hold: u64,
    /// Ticks at 0 kPa through the valves.
    pub zero: u64,
}

impl ReleaseTicks {
    /// The release for `monitor`'s valve model and persistence from the
    /// set-points `last_pa`.
    pub(crate) fn new(monitor: &ValveMonitor, last_pa: &[f64]) -> Self {
        let persist = u64::from(monitor.ticks());
        let mut zero = 0;
        let mut expected: Vec<f64> = last_pa.to_vec();
        let most = max_ticks(monitor.period_secs());
        while zero < most
            && expected
                .iter()
                .any(|&e| e.abs() > monitor.tolerance_pa(0.0))
        {
            for e in &mut expected {
                *e = monitor.valve().step_pa(*e, 0.0, monitor.period_secs());
            }
            zero += 1;
        }
        // Twice the persistence: a fault that began in the last tick
        // still has its persistence once its feedback has moved away.
        Self {
            hold: 2 * persist,
            zero: zero + persist,
        }
    }

    /// Both parts.
    pub(crate) fn total(self) -> u64 {
        self.hold + self.zero
    }
}

/// Ticks in [`MAX_VENT_CHECK_SECS`] at `period_secs`.
fn max_ticks(period_secs: f64) -> u64 {
    (MAX_VENT_CHECK_SECS / period_secs).ceil().max(1.0) as u64
}

/// Reads of the feedback after a vent, until it is down or the time is up.
pub(crate) struct VentWatch {
    tolerance_pa: f64,
    period_secs: f64,
    persist_ticks: u32,
    window_ticks: u64,
    ticks: u64,
    calm: Vec<u32>,
    last_pa: Vec<f64>,
    vent_error: Option<String>,
}

impl VentWatch {
    /// A watch of `n` channels with `monitor`'s model and tolerance, after
    /// a vent from at most `from_pa` (the largest |pressure| the channels may
    /// hold); `vent_error` is why the vent command failed, if it did.
    pub(crate) fn new(
        monitor: &ValveMonitor,
        n: usize,
        from_pa: f64,
        vent_error: Option<String>,
    ) -> Self {
        let period_secs = monitor.period_secs();
        let tolerance_pa = monitor.tolerance_pa(0.0);
        let most = max_ticks(period_secs);
        let mut expected = from_pa.abs();
        let mut vent_ticks = 0u64;
        while vent_ticks < most && expected > tolerance_pa {
            expected = monitor.valve().vent_step_pa(expected, period_secs).abs();
            vent_ticks += 1;
        }
        let window_ticks =
            ((vent_ticks as f64 * VENT_TIME_MARGIN).ceil() as u64 + u64::from(monitor.ticks()) + 1)
                .min(most);
        Self {
            tolerance_pa,
            period_secs,
            persist_ticks: monitor.ticks(),
            window_ticks,
            ticks: 0,
            calm: vec![0; n],
            last_pa: Vec::new(),
            vent_error,
        }
    }

    /// The most ticks the check can take.
    #[cfg(test)]
    pub(crate) fn window_ticks(&self) -> u64 {
        self.window_ticks
    }

    /// One reading of the feedback (Pa); the check's result once it is
    /// decided: every channel down for the persistence, or the window over.
    pub(crate) fn observe(&mut self, feedback_pa: &[f64]) -> Option<VentCheck> {
        self.ticks += 1;
        self.last_pa = feedback_pa.to_vec();
        for (calm, &p) in self.calm.iter_mut().zip(feedback_pa) {
            if p.abs() <= self.tolerance_pa {
                *calm += 1;
            } else {
                *calm = 0;
            }
        }
        let down = self.calm.iter().all(|&c| c >= self.persist_ticks);
        if down || self.ticks >= self.window_ticks {
            return Some(self.result(None));
        }
        None
    }

    /// The check when the feedback could not be read (`error`).
    pub(crate) fn unreadable(&self, error: String) -> VentCheck {
        self.result(Some(error))
    }

    fn result(&self, read_error: Option<String>) -> VentCheck {
        let not_vented: Vec<usize> = if read_error.is_some() {
            Vec::new()
        } else {
            self.calm
                .iter()
                .enumerate()
                .filter(|(_, &c)| c < self.persist_ticks)
                .map(|(i, _)| i)
                .collect()
        };
        VentCheck {
            vented: read_error.is_none() && not_vented.is_empty(),
            not_vented,
            last_pressure_pa: self.last_pa.clone(),
            check_secs: self.ticks as f64 * self.period_secs,
            vent_error: self.vent_error.clone(),
            read_error,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::faults::FaultSettings;
    use rispa_hw::ValveDynamics;

    fn monitor(valve: ValveDynamics) -> ValveMonitor {
        ValveMonitor::new(&FaultSettings::default(), valve, 0.05, 2)
    }

    #[test]
    fn a_vent_that_brings_every_channel_down_passes_after_the_persistence() {
        let m = monitor(ValveDynamics::default());
        let mut watch = VentWatch::new(&m, 2, 140e3, None);
        let mut p = [140e3, -80e3];
        let mut result = None;
        for _ in 0..watch.window_ticks() {
            p.iter_mut().for_each(|x| *x *= 0.3);
            if let Some(r) = watch.observe(&p) {
                result = Some(r);
                break;
            }
        }
        let check = result.unwrap();
        assert!(check.vented, "{check:?}");
        assert!(check.failure().is_none());
        // Down after a few ticks, then the persistence: not the whole window.
        assert!(check.check_secs < watch.window_ticks() as f64 * 0.05);
    }

    #[test]
    fn a_channel_that_keeps_its_pressure_is_named() {
        let m = monitor(ValveDynamics::default());
        let mut watch = VentWatch::new(&m, 3, 140e3, Some("NACK".into()));
        let found = (0..watch.window_ticks() + 1)
            .find_map(|_| watch.observe(&[0.0, 87.5e3, 0.5e3]))
            .unwrap();
        assert!(!found.vented);
        assert_eq!(found.not_vented, vec![1]);
        let line = found.failure().unwrap();
        assert!(line.starts_with("vent FAILED: SPA 1 at 87.5 kPa"), "{line}");
        assert!(line.contains("NACK") && !line.contains("SPA 0"), "{line}");
        let unread = watch.unreadable("bus error".into());
        assert!(!unread.vented && unread.not_vented.is_empty());
        assert!(unread.failure().unwrap().contains("NOT VERIFIED"));
    }

    #[test]
    fn a_slower_valve_gets_a_longer_window_and_release() {
        let fast = monitor(ValveDynamics::default());
        let slow = monitor(ValveDynamics {
            time_constant_secs: 0.2,
            slew_pa_per_s: 100e3,
            vent_time_constant_secs: None,
        });
        let w_fast = VentWatch::new(&fast, 1, 140e3, None).window_ticks();
        let w_slow = VentWatch::new(&slow, 1, 140e3, None).window_ticks();
        assert!(w_slow > w_fast, "{w_slow} vs {w_fast}");
        // 140 kPa at 100 kPa/s takes at least 1.4 s, 28 ticks at 20 Hz.
        let release = ReleaseTicks::new(&slow, &[140e3]);
        assert!(release.zero >= 28, "{release:?}");
        assert_eq!(release.hold, 2 * u64::from(slow.ticks()));
        // From 0 kPa there is nothing to drive down: the persistence only.
        assert_eq!(
            ReleaseTicks::new(&slow, &[0.0]).zero,
            u64::from(slow.ticks())
        );
    }
}
