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

/// What a real-time loop does with a tick that starts late.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OverrunPolicy {
    /// Run the late tick at once, then skip the deadlines already past, so
    /// the ticks after it are on time again (a replay skips the
    /// trajectory's samples of the deadlines it missed); every late tick is
    /// recorded with the deadlines it skipped.
    #[default]
    Skip,
    /// Stop the run (vented, as on a fault) at the first tick more than
    /// half a period late.
    Stop,
}

impl rispa_core::choice::Choice for OverrunPolicy {
    const WHAT: &'static str = "overrun";
    const VARIANTS: &'static [(Self, &'static str, &'static str)] = &[
        (
            OverrunPolicy::Skip,
            "skip",
            "run a late tick, skip the deadlines already past, record the gap",
        ),
        (
            OverrunPolicy::Stop,
            "stop",
            "stop the run at the first tick more than half a period late",
        ),
    ];
    const ALIASES: &'static [(&'static str, Self)] = &[];
}

rispa_core::choice_traits!(OverrunPolicy);

/// A tick of a real-time loop that started more than half a period late.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LateTick {
    /// The tick's index (0 the first), counting skipped deadlines.
    pub tick: u64,
    /// How late it started after its deadline (s).
    pub lateness_secs: f64,
    /// Deadlines after it that had already passed and were skipped
    /// ([`OverrunPolicy::Skip`]).
    pub skipped: u64,
}

impl LateTick {
    /// The log line of a late tick in a loop of period `period_secs`.
    pub fn message(&self, period_secs: f64) -> String {
        let mut line = format!(
            "late tick {}: started {:.1} ms after its deadline (period {:.1} ms)",
            self.tick,
            self.lateness_secs * 1e3,
            period_secs * 1e3
        );
        if self.skipped > 0 {
            line.push_str(&format!(
                "; {} deadline{} skipped ({:.1} ms without a tick)",
                self.skipped,
                if self.skipped == 1 { "" } else { "s" },
                (self.skipped as f64 + 1.0) * period_secs * 1e3
            ));
        }
        line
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
    overrun: OverrunPolicy,
    /// Late ticks not yet taken by the loop.
    late: Vec<LateTick>,
    /// Deadlines skipped at the last wait.
    skipped: u64,
}

impl LoopClock {
    /// Starts a clock now, skipping missed deadlines ([`OverrunPolicy::Skip`]).
    pub fn start(pacing: Pacing, period_secs: f64) -> Self {
        Self {
            pacing,
            period_secs,
            start: Instant::now(),
            tick: 0,
            lateness_secs: Vec::new(),
            overrun: OverrunPolicy::Skip,
            late: Vec::new(),
            skipped: 0,
        }
    }

    /// The clock with `overrun` as its policy for late ticks.
    #[must_use]
    pub fn with_overrun(mut self, overrun: OverrunPolicy) -> Self {
        self.overrun = overrun;
        self
    }

    /// Its policy for late ticks.
    pub fn overrun(&self) -> OverrunPolicy {
        self.overrun
    }

    /// The ticks that started more than half a period late since the last
    /// call, for the loop to record (and, under [`OverrunPolicy::Stop`], to stop on).
    pub fn take_late(&mut self) -> Vec<LateTick> {
        std::mem::take(&mut self.late)
    }

    /// The deadlines the last wait skipped ([`OverrunPolicy::Skip`]): a
    /// loop that walks a trajectory moves on by as many samples.
    pub fn skipped(&self) -> u64 {
        self.skipped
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
        self.skipped = 0;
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
        let lateness_secs = actual_secs - nominal_secs;
        self.lateness_secs.push(lateness_secs);
        if lateness_secs > 0.5 * self.period_secs {
            // Deadlines after this one that have passed already.
            let skipped = match self.overrun {
                OverrunPolicy::Skip => (lateness_secs / self.period_secs).floor() as u64,
                OverrunPolicy::Stop => 0,
            };
            self.tick += skipped;
            self.skipped = skipped;
            self.late.push(LateTick {
                tick: k,
                lateness_secs,
                skipped,
            });
        }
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
    fn a_late_tick_is_recorded_and_skips_the_deadlines_already_past() {
        for overrun in [OverrunPolicy::Skip, OverrunPolicy::Stop] {
            let period_secs = 0.01;
            let mut clock = LoopClock::start(Pacing::RealTime, period_secs).with_overrun(overrun);
            let stop = StopRequest::new();
            clock.wait(&stop).unwrap();
            // The loop's work takes 3.5 periods: tick 1 starts late.
            std::thread::sleep(Duration::from_secs_f64(3.5 * period_secs));
            clock.wait(&stop).unwrap();
            let late = clock.take_late();
            assert_eq!(late.len(), 1, "{late:?}");
            assert_eq!(late[0].tick, 1);
            let missed = (late[0].lateness_secs / period_secs).floor() as u64;
            assert!(missed >= 2, "{late:?}");
            match overrun {
                OverrunPolicy::Skip => {
                    assert_eq!((late[0].skipped, clock.skipped()), (missed, missed));
                    assert!(late[0].message(period_secs).contains("deadlines skipped"));
                    // The next tick is the next deadline still ahead.
                    assert_eq!(clock.ticks(), 2 + missed);
                }
                OverrunPolicy::Stop => {
                    assert_eq!((late[0].skipped, clock.skipped()), (0, 0));
                    assert_eq!(clock.ticks(), 2);
                }
            }
            assert!(clock.take_late().is_empty(), "taken twice");
            assert_eq!(clock.jitter().overruns, 1);
        }
        rispa_core::choice::check_table::<OverrunPolicy>().unwrap();
    }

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
