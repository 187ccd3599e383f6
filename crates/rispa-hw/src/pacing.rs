//! Loop timing on absolute deadlines, its jitter, and the stop request a signal sets.
//!
//! A real-time loop of period $T$ started at $t_0$ waits for the deadline
//! $t_0 + kT$ of tick $k$ — never "sleep $T$ after the last tick", which
//! would let the lateness accumulate — and records how late each tick
//! actually started (the jitter). On a simulated rig the loop may instead
//! run as fast as possible: time is then the nominal $kT$.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// How a rig loop is paced.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Pacing {
    /// One tick per period of wall-clock time, on absolute deadlines.
    RealTime,
    /// No waiting: for simulated rigs only (`--speed max`).
    AsFastAsPossible,
}

impl rispa_core::choice::Choice for Pacing {
    const WHAT: &'static str = "speed";
    const VARIANTS: &'static [(Self, &'static str, &'static str)] = &[
        (Pacing::RealTime, "1", "real time: deadlines every period"),
        (
            Pacing::AsFastAsPossible,
            "max",
            "as fast as possible (mock rig only)",
        ),
    ];
    const ALIASES: &'static [(&'static str, Self)] = &[
        ("1.0", Pacing::RealTime),
        ("realtime", Pacing::RealTime),
        ("real-time", Pacing::RealTime),
    ];
}

rispa_core::choice_traits!(Pacing);

impl Pacing {
    /// Parses a speed: `1` (real time) or `max`, as [`Choice::parse`](rispa_core::choice::Choice::parse) does.
    ///
    /// # Errors
    /// [`Error::Options`] naming the allowed values.
    pub fn from_speed(text: &str) -> Result<Self> {
        use rispa_core::choice::Choice;
        let text = text.trim();
        Self::parse(text).map_err(|_| Error::Options {
            message: format!(
                "`speed` = {text} is not allowed: give 1 (real time) or max (as fast as possible, mock rig only)"
            ),
        })
    }

    /// Refuses [`Pacing::AsFastAsPossible`] for a rig that is not simulated.
    ///
    /// # Errors
    /// [`Error::Options`] saying why.
    pub fn check_rig(self, simulated: bool) -> Result<()> {
        if self == Self::AsFastAsPossible && !simulated {
            return Err(Error::Options {
                message: "`speed` = max is allowed on the mock rig only: real valves and sensors run in real time (use `speed` = 1)".into(),
            });
        }
        Ok(())
    }
}

/// A request to stop a loop, set from a signal handler; shared by cloning.
///
/// It holds the signal number (0: no request). A handler such as
/// `signal_hook::flag::register_usize(SIGINT, stop.as_arc(), SIGINT as usize)`
/// sets it; the loop checks it once per tick.
#[derive(Debug, Clone, Default)]
pub struct StopRequest(Arc<AtomicUsize>);

/// Linux's SIGINT (Ctrl-C).
pub const SIGINT: i32 = 2;
/// Linux's SIGHUP: the controlling terminal went away (an SSH session dropped).
pub const SIGHUP: i32 = 1;
/// Linux's SIGQUIT (Ctrl-\\).
pub const SIGQUIT: i32 = 3;
/// Linux's SIGTERM.
pub const SIGTERM: i32 = 15;

/// The signals that stop a run the same way (vent, check, finish the file):
/// Ctrl-C, Ctrl-\\, `kill`, and a terminal that went away.
pub const STOP_SIGNALS: [i32; 4] = [SIGINT, SIGTERM, SIGHUP, SIGQUIT];

/// The conventional name of a signal number.
pub fn signal_name(signal: i32) -> String {
    match signal {
        SIGINT => "SIGINT".into(),
        SIGTERM => "SIGTERM".into(),
        SIGHUP => "SIGHUP".into(),
        SIGQUIT => "SIGQUIT".into(),
        other => format!("signal {other}"),
    }
}

impl StopRequest {
    /// A request that is not set.
    pub fn new() -> Self {
        Self::default()
    }

    /// The shared cell, for a signal handler to store the signal number in.
    pub fn as_arc(&self) -> Arc<AtomicUsize> {
        Arc::clone(&self.0)
    }

    /// Asks the loop to stop, as if `signal` had arrived.
    pub fn request(&self, signal: i32) {
        self.0.store(signal.max(1) as usize, Ordering::SeqCst);
    }

    /// The signal that asked for a stop, if any.
    pub fn requested(&self) -> Option<i32> {
        match self.0.load(Ordering::SeqCst) {
            0 => None,
            signal => Some(i32::try_from(signal).unwrap_or(i32::MAX)),
        }
    }
}

/// Lateness of the ticks of a real-time loop.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct JitterStats {
    /// Ticks measured.
    pub ticks: u64,
    /// Mean lateness after the deadline (s).
    pub mean_secs: f64,
    /// 99th percentile of the lateness (s).
    pub p99_secs: f64,
    /// Largest lateness (s).
    pub max_secs: f64,
    /// Ticks that started more than half a period late.
    pub overruns: u64,
}

/// The clock of a rig loop: tick k is due at k periods after the start.
#[derive(Debug)]
pub struct LoopClock {
    pacing: Pacing,
    period_secs: f64,
    start: Instant,
    tick: u64,
    lateness_secs: Vec<f64>,
}

impl LoopClock {
    /// Starts a clock now.
    pub fn start(pacing: Pacing, period_secs: f64) -> Self {
        Self {
            pacing,
            period_secs,
            start: Instant::now(),
            tick: 0,
            lateness_secs: Vec::new(),
        }
    }

    /// The period (s).
    pub fn period_secs(&self) -> f64 {
        self.period_secs
    }

    /// Ticks done so far.
    pub fn ticks(&self) -> u64 {
        self.tick
    }

    /// Waits for the next tick's deadline (real time) or not at all, and
    /// returns the tick's time since the start (s): the actual wall time in
    /// real time, the nominal time otherwise.
    ///
    /// Sleeps in slices of at most 20 ms, checking `stop`; returns `None` as
    /// soon as a stop is requested.
    pub fn wait(&mut self, stop: &StopRequest) -> Option<f64> {
        self.wait_for(Some(stop))
    }

    /// [`LoopClock::wait`] that no stop request cuts short: the ticks of a
    /// run's end (the vent and its check), which must run after a signal too.
    pub fn wait_through_stop(&mut self) -> f64 {
        self.wait_for(None).unwrap_or_else(|| self.elapsed_secs())
    }

    fn wait_for(&mut self, stop: Option<&StopRequest>) -> Option<f64> {
        let stopped = || stop.is_some_and(|s| s.requested().is_some());
        let k = self.tick;
        self.tick += 1;
        let nominal_secs = k as f64 * self.period_secs;
        if stopped() {
            return None;
        }
        if self.pacing == Pacing::AsFastAsPossible {
            return Some(nominal_secs);
        }
        let deadline = self.start + Duration::from_secs_f64(nominal_secs);
        loop {
            if stopped() {
                return None;
            }
            let now = Instant::now();
            if now >= deadline {
                break;
            }
            std::thread::sleep((deadline - now).min(Duration::from_millis(20)));
        }
        let actual_secs = self.start.elapsed().as_secs_f64();
        self.lateness_secs.push(actual_secs - nominal_secs);
        Some(actual_secs)
    }

    /// Time since the start (s): wall time in real time, the nominal time of the ticks done otherwise.
    pub fn elapsed_secs(&self) -> f64 {
        match self.pacing {
            Pacing::RealTime => self.start.elapsed().as_secs_f64(),
            Pacing::AsFastAsPossible => self.tick as f64 * self.period_secs,
        }
    }

    /// The lateness statistics so far (all zero when not in real time).
    pub fn jitter(&self) -> JitterStats {
        JitterStats::from_lateness(&self.lateness_secs, self.period_secs)
    }
}

impl JitterStats {
    /// The statistics of the ticks' lateness after their deadlines
    /// (`lateness_secs`, s) in a loop of period `period_secs`; all zero
    /// without ticks. The 99th percentile is the nearest-rank one.
    pub fn from_lateness(lateness_secs: &[f64], period_secs: f64) -> Self {
        let mut sorted = lateness_secs.to_vec();
        sorted.sort_by(f64::total_cmp);
        let n = sorted.len();
        if n == 0 {
            return Self::default();
        }
        let p99 = sorted[((n as f64 * 0.99).ceil() as usize).clamp(1, n) - 1];
        Self {
            ticks: n as u64,
            mean_secs: sorted.iter().sum::<f64>() / n as f64,
            p99_secs: p99,
            max_secs: sorted[n - 1],
            overruns: sorted.iter().filter(|&&l| l > 0.5 * period_secs).count() as u64,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_speed_choice_has_a_sound_table() {
        rispa_core::choice::check_table::<Pacing>().unwrap();
        assert_eq!(Pacing::from_speed(" real-time ").unwrap(), Pacing::RealTime);
    }

    #[test]
    fn speed_parses_and_max_is_mock_only() {
        assert_eq!(Pacing::from_speed("1").unwrap(), Pacing::RealTime);
        assert_eq!(Pacing::from_speed("max").unwrap(), Pacing::AsFastAsPossible);
        let err = Pacing::from_speed("2").unwrap_err().to_string();
        assert!(err.contains("give 1") && err.contains("max"), "{err}");
        assert!(Pacing::AsFastAsPossible.check_rig(false).is_err());
        assert!(Pacing::AsFastAsPossible.check_rig(true).is_ok());
        assert!(Pacing::RealTime.check_rig(false).is_ok());
    }

    #[test]
    fn fast_clock_gives_nominal_times_and_stops_on_request() {
        let stop = StopRequest::new();
        let mut clock = LoopClock::start(Pacing::AsFastAsPossible, 0.05);
        assert_eq!(clock.wait(&stop), Some(0.0));
        assert_eq!(clock.wait(&stop), Some(0.05));
        stop.request(SIGTERM);
        assert_eq!(clock.wait(&stop), None);
        assert_eq!(stop.requested(), Some(SIGTERM));
        assert_eq!(signal_name(SIGINT), "SIGINT");
        assert_eq!(clock.jitter(), JitterStats::default());
    }

    #[test]
    fn real_time_clock_records_lateness() {
        let stop = StopRequest::new();
        let mut clock = LoopClock::start(Pacing::RealTime, 0.002);
        for _ in 0..5 {
            assert!(clock.wait(&stop).is_some());
        }
        // How late each tick was depends on the machine; that each one was
        // measured, and summarised as from_lateness does, does not.
        let jitter = clock.jitter();
        assert_eq!(jitter.ticks, 5);
        assert_eq!(clock.lateness_secs.len(), 5);
        assert_eq!(
            jitter,
            JitterStats::from_lateness(&clock.lateness_secs, 0.002)
        );
    }

    #[test]
    fn jitter_statistics_of_known_lateness() {
        // 5 ms period: overruns are ticks more than 2.5 ms late.
        let lateness_secs = [0.001, 0.0, 0.004, 0.002, 0.03];
        let jitter = JitterStats::from_lateness(&lateness_secs, 0.005);
        assert_eq!(jitter.ticks, 5);
        assert!((jitter.mean_secs - 0.0074).abs() < 1e-15, "{jitter:?}");
        // With 5 ticks the nearest-rank 99th percentile is the largest.
        assert_eq!((jitter.p99_secs, jitter.max_secs), (0.03, 0.03));
        assert_eq!(jitter.overruns, 2);
        // 200 ticks late by 0, 1, …, 199 ms, shuffled: the 99th percentile is
        // the 198th value, 197 ms; 50 ms period, so 174 ticks overran.
        let lateness_secs: Vec<f64> = (0..200).map(|k| ((k * 37) % 200) as f64 * 1e-3).collect();
        let jitter = JitterStats::from_lateness(&lateness_secs, 0.05);
        assert_eq!(jitter.ticks, 200);
        assert!((jitter.mean_secs - 0.0995).abs() < 1e-12, "{jitter:?}");
        assert!((jitter.p99_secs - 0.197).abs() < 1e-12, "{jitter:?}");
        assert!((jitter.max_secs - 0.199).abs() < 1e-12, "{jitter:?}");
        assert_eq!(jitter.overruns, 174);
        assert_eq!(
            JitterStats::from_lateness(&[], 0.05),
            JitterStats::default()
        );
    }
}
