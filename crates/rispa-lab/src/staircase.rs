//! The calibration staircase on a rig: the paper's pressure steps, sampled,
//! recorded, then fitted by `rispa_analysis::calibration::fit`.

use std::path::{Path, PathBuf};

use rispa_analysis::calibration::{
    fit, Calibration, ReferenceSource, StaircaseDirection, StaircasePoint, StaircaseSettings,
};
use rispa_core::defaults;
use rispa_core::trajectory::EventKind;
use rispa_core::units::{m_to_mm, pa_to_kpa};
use rispa_hw::pacing::{signal_name, JitterStats, LoopClock, OverrunPolicy, Pacing, StopRequest};
use rispa_hw::safety::{SafeRig, VentReason};
use rispa_hw::traits::{Rig, RigReading};
use rispa_mcap::provenance::{Attachment, Invocation, Provenance};
use rispa_mcap::{Command, LogLevel, Phase, Sensors, SharedTee, State, StateTopic};

use crate::error::{Error, Result};
use crate::faults::{valve_fault_message, FaultRecord, FaultSettings, ValveMonitor};
use crate::record::{jitter_message, listen, truth_state, Recorder};
use crate::release::{read_for_check, vent_failed, ReleaseTicks, VentCheck, VentWatch};

/// The staircase settings. Pressures in Pa, times in s (the JSON shows kPa).
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationOptions {
    /// First step (Pa): −80 kPa.
    pub pressure_min_pa: f64,
    /// Last step (Pa): 140 kPa.
    pub pressure_max_pa: f64,
    /// Step height (Pa): 5 kPa.
    pub step_pa: f64,
    /// Duration of each step (s): 5 s.
    pub step_secs: f64,
    /// When in each step the sample is taken (s): 4.9 s.
    pub sample_at_secs: f64,
    /// Loop and logging rate (Hz): 20 Hz.
    pub rate_hz: f64,
    /// Relaxed lumen radius $R_0$ (m), to express the sensor law in mm.
    pub lumen_radius_m: f64,
    /// Real time, or as fast as possible (mock only).
    pub pacing: Pacing,
    /// What a late tick does (real time only).
    pub overrun: OverrunPolicy,
    /// Where every message recorded also goes as it is written (a live view).
    pub live: Option<SharedTee>,
    /// Who asked (goes into the staircase recording's provenance).
    pub invocation: Invocation,
    /// When a valve counts as faulty (as in a replay).
    pub faults: FaultSettings,
    /// Up (the paper's), down, or both ways.
    pub direction: StaircaseDirection,
}

impl Default for CalibrationOptions {
    /// The paper's staircase, in real time.
    fn default() -> Self {
        Self {
            pressure_min_pa: defaults::VALVE_MIN_PA,
            pressure_max_pa: defaults::VALVE_MAX_PA,
            step_pa: defaults::STAIRCASE_STEP_PA,
            step_secs: defaults::STAIRCASE_STEP_SECS,
            sample_at_secs: defaults::STAIRCASE_SAMPLE_AT_SECS,
            rate_hz: defaults::RATE_HZ,
            lumen_radius_m: rispa_core::defaults::LUMEN_RADIUS_M,
            pacing: Pacing::RealTime,
            overrun: OverrunPolicy::Skip,
            live: None,
            invocation: Invocation::library(),
            faults: FaultSettings::default(),
            direction: StaircaseDirection::Up,
        }
    }
}

/// Longest step of the staircase (s): long enough to watch creep, short
/// enough that a typo (`--step-secs 1e9`) is refused rather than run.
pub const STEP_SECS_MAX: f64 = 600.0;
/// Most steps in one staircase.
pub const STEPS_MAX: usize = 10_000;
/// Longest staircase in all (s): 24 h.
pub const STAIRCASE_SECS_MAX: f64 = 86_400.0;
/// The loop rates a staircase may run at (Hz).
pub const RATE_HZ_RANGE: (f64, f64) = (1.0, 1000.0);

impl CalibrationOptions {
    /// The pressure of each step (Pa), lowest first.
    ///
    /// # Errors
    /// [`Error::Options`] for a range, step or timing that makes no staircase.
    pub fn levels_pa(&self) -> Result<Vec<f64>> {
        let bad = |message: String| Err(Error::Options(message));
        let finite = [
            self.pressure_min_pa,
            self.pressure_max_pa,
            self.step_pa,
            self.step_secs,
            self.sample_at_secs,
            self.rate_hz,
            self.lumen_radius_m,
        ]
        .iter()
        .all(|v| v.is_finite());
        if !finite || self.pressure_min_pa >= self.pressure_max_pa || self.step_pa <= 0.0 {
            return bad(
                "calibration staircase: give finite pressures with min < max and a positive step"
                    .into(),
            );
        }
        if !(self.rate_hz > 0.0 && self.step_secs > 0.0 && self.lumen_radius_m > 0.0) {
            return bad(
                "calibration staircase: rate, step duration and lumen radius must be positive"
                    .into(),
            );
        }
        if self.step_secs > STEP_SECS_MAX {
            return bad(format!(
                "calibration staircase: a step of {} s; give at most {STEP_SECS_MAX} s",
                self.step_secs
            ));
        }
        if !(RATE_HZ_RANGE.0..=RATE_HZ_RANGE.1).contains(&self.rate_hz) {
            return bad(format!(
                "calibration staircase: a rate of {} Hz; give {} … {} Hz",
                self.rate_hz, RATE_HZ_RANGE.0, RATE_HZ_RANGE.1
            ));
        }
        if self.step_secs * self.rate_hz < 2.0 {
            return bad(format!(
                "calibration staircase: a step of {} s is under two periods at {} Hz",
                self.step_secs, self.rate_hz
            ));
        }
        if !(self.sample_at_secs > 0.0 && self.sample_at_secs < self.step_secs) {
            return bad(format!(
                "calibration staircase: the sample time {} s must lie inside the step of {} s",
                self.sample_at_secs, self.step_secs
            ));
        }
        let levels = ((self.pressure_max_pa - self.pressure_min_pa) / self.step_pa + 1e-9).floor()
            as usize
            + 1;
        let count = match self.direction {
            StaircaseDirection::Both => 2 * levels - 1,
            StaircaseDirection::Up | StaircaseDirection::Down => levels,
        };
        if !(2..=STEPS_MAX).contains(&count) {
            return bad(format!(
                "calibration staircase: {count} steps; give between 2 and {STEPS_MAX}"
            ));
        }
        let total_secs = count as f64 * self.step_secs;
        if total_secs > STAIRCASE_SECS_MAX {
            return bad(format!(
                "calibration staircase: {count} steps of {} s last {total_secs:.0} s; give at most {STAIRCASE_SECS_MAX} s (24 h) in all",
                self.step_secs
            ));
        }
        if self.sample_at_secs < 0.5 * self.step_secs {
            return bad(format!(
                "calibration staircase: `sample_at_secs` = {} is not allowed: give a time from {} s to under {} s, the second half of the step, when the SPA has settled",
                rispa_core::error::compact(self.sample_at_secs),
                rispa_core::error::compact(0.5 * self.step_secs),
                rispa_core::error::compact(self.step_secs),
            ));
        }
        Ok((0..levels)
            .map(|k| self.pressure_min_pa + k as f64 * self.step_pa)
            .collect())
    }

    /// Each step's pressure (Pa) in the order the staircase runs them, and
    /// whether it comes down from a higher one.
    ///
    /// # Errors
    /// As [`CalibrationOptions::levels_pa`].
    pub fn steps_pa(&self) -> Result<Vec<(f64, bool)>> {
        Ok(self.direction.order(&self.levels_pa()?))
    }

    /// The staircase as a calibration file stores it (kPa, s, Hz).
    pub fn settings(&self) -> StaircaseSettings {
        StaircaseSettings {
            pressure_min_kpa: pa_to_kpa(self.pressure_min_pa),
            pressure_max_kpa: pa_to_kpa(self.pressure_max_pa),
            step_kpa: pa_to_kpa(self.step_pa),
            step_secs: self.step_secs,
            sample_at_secs: self.sample_at_secs,
            rate_hz: self.rate_hz,
            direction: self.direction,
            recording: None,
        }
    }

    fn ticks_per_step(&self) -> (u64, u64) {
        let per_step = (self.step_secs * self.rate_hz).round().max(1.0) as u64;
        let sample = ((self.sample_at_secs * self.rate_hz).round() as u64).min(per_step - 1);
        (per_step, sample)
    }
}

/// What a calibration run produced.
#[derive(Debug, Clone)]
pub struct CalibrationRun {
    /// The fitted calibration; `None` if the run was stopped or faulted before the staircase ended.
    pub calibration: Option<Calibration>,
    /// The signal that stopped the run, if one did.
    pub stopped_by: Option<i32>,
    /// The fault that stopped the run (a valve, a sensor, the rig's hardware), if one did.
    pub fault: Option<FaultRecord>,
    /// The staircase recording, if one was written.
    pub recording: Option<PathBuf>,
    /// Loop timing (real time only).
    pub jitter: JitterStats,
    /// The check after the vent (a failed one ends the calibration with
    /// [`Error::VentFailed`] instead of this report).
    pub vent: VentCheck,
}

/// Why a staircase ended early.
enum Stop {
    Signal(i32),
    Fault(FaultRecord),
}

/// The staircase as it runs: the rig, the monitors, the recording.
struct Staircase<'a, R: Rig> {
    rig: &'a mut SafeRig<R>,
    options: &'a CalibrationOptions,
    recorder: Option<Recorder>,
    monitor: ValveMonitor,
    last_counts: Vec<u32>,
    points: Vec<StaircasePoint>,
    /// The largest |feedback| read so far (Pa): where a vent may start from.
    peak_feedback_pa: f64,
    /// Why a vent during the run failed, if one did.
    vent_error: Option<String>,
}

impl<R: Rig> Staircase<'_, R> {
    /// Steps through `levels_pa`, `ticks` = (ticks per step, the tick that
    /// samples) on `clock`, until the end, a stop request or a fault.
    ///
    /// # Errors
    /// Rig and recording errors.
    fn run(
        &mut self,
        clock: &mut LoopClock,
        steps_pa: &[(f64, bool)],
        ticks: (u64, u64),
        stop: &StopRequest,
        mut progress: Option<&mut dyn FnMut(u64, u64)>,
    ) -> Result<Option<Stop>> {
        let (per_step, sample_tick) = ticks;
        let last_pa = steps_pa.last().map_or(0.0, |&(level, _)| level);
        let release = ReleaseTicks::new(&self.monitor, &vec![last_pa; self.rig.n_channels()]);
        let total = per_step * steps_pa.len() as u64 + release.total();
        let mut g = 0;
        let mut sampled: Option<u64> = None;
        while g < total {
            let Some(time_secs) = clock.wait(stop) else {
                return Ok(stop.requested().map(Stop::Signal));
            };
            if let Some(end) = self.late_ticks(clock, time_secs)? {
                return Ok(Some(end));
            }
            let index = g / per_step;
            let step = steps_pa.get(index as usize);
            // The sample: the step's first tick at or after its sample tick
            // (a late tick may have skipped the sample tick itself).
            let sample = g % per_step >= sample_tick && sampled != Some(index);
            // After the last step: its level held, then 0 kPa through the
            // valves ([`crate::release`]), watched and recorded, no sample.
            let (level, sample, phase) = match step {
                Some(&step) => {
                    if sample {
                        sampled = Some(index);
                    }
                    (step, sample, None)
                }
                None if g < per_step * steps_pa.len() as u64 + release.hold => {
                    ((last_pa, false), false, Some(Phase::Release))
                }
                None => ((0.0, false), false, Some(Phase::Release)),
            };
            if let Some(end) = self.tick(time_secs, level, sample, phase)? {
                return Ok(Some(end));
            }
            // The deadlines a late tick skipped are the staircase's too: its
            // steps keep their times (a sample skipped is not taken).
            g += 1 + clock.skipped();
            if let Some(progress) = progress.as_mut() {
                progress(g.min(total), total);
            }
        }
        Ok(None)
    }

    /// Logs the ticks that started late (`rispa.timing`); under
    /// [`OverrunPolicy::Stop`] the first one stops the staircase as a fault.
    fn late_ticks(&mut self, clock: &mut LoopClock, time_secs: f64) -> Result<Option<Stop>> {
        let period_secs = clock.period_secs();
        for late in clock.take_late() {
            let line = late.message(period_secs);
            if clock.overrun() == OverrunPolicy::Stop {
                let message = format!(
                    "fault: {line} of the staircase: the overrun policy is stop; venting, no calibration"
                );
                return Ok(Some(self.fault(time_secs, 0, message)?));
            }
            if let Some(recorder) = self.recorder.as_mut() {
                recorder.log(time_secs, LogLevel::Warning, "rispa.timing", &line)?;
            }
        }
        Ok(None)
    }

    /// After the vent (`vent_error`: why the vent command failed, if it
    /// did): the feedback read every tick until every channel is down or
    /// the vent's time is up ([`VentWatch`]), recorded (phase `release`)
    /// and the result logged. Returns the check and the first recording error.
    fn check_vent(
        &mut self,
        clock: &mut LoopClock,
        vent_error: Option<String>,
    ) -> (VentCheck, Result<()>) {
        let n = self.rig.n_channels();
        let mut watch = VentWatch::new(&self.monitor, n, self.peak_feedback_pa, vent_error);
        let mut recorded = Ok(());
        let check = loop {
            let time_secs = clock.wait_through_stop();
            if recorded.is_ok() {
                for late in clock.take_late() {
                    if let Some(recorder) = self.recorder.as_mut() {
                        let line = late.message(clock.period_secs());
                        recorded =
                            recorder.log(time_secs, LogLevel::Warning, "rispa.timing", &line);
                    }
                }
            }
            let reading = match read_for_check(self.rig) {
                Ok(reading) => reading,
                Err(e) => break watch.unreadable(e),
            };
            if recorded.is_ok() {
                let truth = self.rig.truth();
                recorded = self.record(
                    time_secs,
                    0.0,
                    &reading,
                    truth.as_ref(),
                    Some(Phase::Release),
                );
            }
            if let Some(check) = watch.observe(&reading.pressure_pa) {
                break check;
            }
        };
        let time_secs = clock.elapsed_secs();
        let line = check.failure().unwrap_or_else(|| {
            format!(
                "vent check: every channel within {:.1} kPa of 0 kPa {:.2} s after the vent",
                pa_to_kpa(self.monitor.tolerance_pa(0.0)),
                check.check_secs
            )
        });
        let level = if check.vented {
            LogLevel::Info
        } else {
            log::error!("{line}");
            LogLevel::Error
        };
        let logged = match self.recorder.as_mut() {
            Some(recorder) => recorder.log(time_secs, level, "rispa.safety", &line),
            None => Ok(()),
        };
        (check, recorded.and(logged))
    }

    /// A fault: logged, the rig vented; the staircase stops.
    fn fault(&mut self, time_secs: f64, channel: usize, message: String) -> Result<Stop> {
        // A vent that fails is logged by the rig and found by the vent check.
        if let Err(e) = self
            .rig
            .vent(VentReason::Error(format!("fault on SPA {channel}")))
        {
            self.vent_error = Some(e.to_string());
        }
        if let Some(recorder) = self.recorder.as_mut() {
            recorder.event(time_secs, EventKind::Fault, Some(channel), message.clone())?;
            recorder.drain(time_secs)?;
        }
        Ok(Stop::Fault(FaultRecord {
            time_secs,
            repeat: 0,
            channel,
            message,
        }))
    }

    /// One tick at the step `(level_pa, falling)`: read and check, sample
    /// if `sample`, command, record.
    fn tick(
        &mut self,
        time_secs: f64,
        (level_pa, falling): (f64, bool),
        sample: bool,
        phase: Option<Phase>,
    ) -> Result<Option<Stop>> {
        let n = self.rig.n_channels();
        let reading = match self.rig.read_all() {
            Ok(reading) => reading,
            Err(e) if e.is_rig_fault() => {
                return Ok(Some(self.rig_fault(time_secs, &e)?));
            }
            Err(e) => return Err(e.into()),
        };
        for note in self.rig.take_notes() {
            if let Some(recorder) = self.recorder.as_mut() {
                recorder.log(time_secs, LogLevel::Warning, "rispa.bus", &note)?;
            }
        }
        let peak = reading
            .pressure_pa
            .iter()
            .fold(0.0f64, |m, p| m.max(p.abs()));
        self.peak_feedback_pa = self.peak_feedback_pa.max(peak);
        if let Some(channel) = reading.counts.iter().position(Option::is_none) {
            let message = format!(
                "fault: sensor {channel} did not answer at {time_secs:.2} s of the staircase (level {:.1} kPa): a calibration needs every sensor at every step; vented, no calibration",
                pa_to_kpa(level_pa)
            );
            return Ok(Some(self.fault(time_secs, channel, message)?));
        }
        if let Some(found) = self.monitor.observe(&reading.pressure_pa) {
            let message = valve_fault_message(
                found,
                self.monitor.ticks(),
                &format!("{time_secs:.2} s of the staircase"),
            ) + "; no calibration";
            return Ok(Some(self.fault(time_secs, found.0, message)?));
        }
        let truth = self.rig.truth();
        if sample {
            let reference = self.rig.reference_occlusion().ok_or_else(|| {
                Error::Options("the rig stopped giving its reference measurement".into())
            })?;
            self.points.push(StaircasePoint {
                pressure_kpa: pa_to_kpa(level_pa),
                feedback_kpa: reading.pressure_pa.iter().map(|&p| pa_to_kpa(p)).collect(),
                counts: reading.counts.clone(),
                reference_occlusion: reference,
                falling,
            });
        }
        match self.rig.command_all(&vec![level_pa; n]) {
            Ok(()) => {}
            Err(e) if e.is_rig_fault() => return Ok(Some(self.rig_fault(time_secs, &e)?)),
            Err(e) => return Err(e.into()),
        }
        self.monitor.commanded(&vec![level_pa; n]);
        self.record(time_secs, level_pa, &reading, truth.as_ref(), phase)?;
        Ok(None)
    }

    /// A hardware error of the rig (a bus transaction that failed after its
    /// retries, reading or commanding): a fault, as in a replay.
    fn rig_fault(&mut self, time_secs: f64, e: &rispa_hw::Error) -> Result<Stop> {
        let channel = match e {
            rispa_hw::Error::Channel { channel, .. } => *channel,
            _ => 0,
        };
        let message = format!(
            "fault: rig hardware at {time_secs:.2} s of the staircase: {e}; venting, no calibration"
        );
        self.fault(time_secs, channel, message)
    }

    /// The tick's messages: the command, the sensors (occlusion by the
    /// nominal sensor law: the calibration is fitted after the staircase and
    /// attached to the file), the mock's truth.
    fn record(
        &mut self,
        time_secs: f64,
        level_pa: f64,
        reading: &RigReading,
        truth: Option<&rispa_hw::PlantTruth>,
        phase: Option<Phase>,
    ) -> Result<()> {
        let Some(recorder) = self.recorder.as_mut() else {
            return Ok(());
        };
        let n = reading.counts.len();
        for (last, c) in self.last_counts.iter_mut().zip(&reading.counts) {
            if let Some(c) = c {
                *last = *c;
            }
        }
        let t = recorder.at(time_secs);
        recorder.drain(t)?;
        let writer = recorder.writer();
        writer.write_command(
            t,
            &Command {
                pressure_kpa: vec![pa_to_kpa(level_pa); n],
                repeat: None,
                phase,
            },
        )?;
        let lumen_radius_m = self.options.lumen_radius_m;
        let occlusion: Vec<f64> = self
            .last_counts
            .iter()
            .map(|&c| rispa_hw::mock::nominal_occlusion(f64::from(c), lumen_radius_m))
            .collect();
        writer.write_sensors(
            t,
            &Sensors {
                counts: self.last_counts.clone(),
                occlusion: occlusion.clone(),
                pressure_kpa: reading.pressure_pa.iter().map(|&p| pa_to_kpa(p)).collect(),
                valid: None,
                repeat: None,
                phase,
            },
        )?;
        if let Some(truth) = truth {
            writer.write_state(
                StateTopic::Truth,
                t,
                &State {
                    phase,
                    ..truth_state(truth, m_to_mm(lumen_radius_m))
                },
            )?;
        }
        // The ring as the scene draws it: the paper's layout at this lumen.
        let geometry = rispa_core::geometry::RingGeometry {
            lumen_radius_m,
            frame_inner_radius_m: lumen_radius_m
                + rispa_core::units::mm_to_m(rispa_mcap::scene::FRAME_GAP_MM),
            ..rispa_core::geometry::RingGeometry::paper(n)
        };
        recorder.rig_scene(t, &geometry, &occlusion, truth, None)?;
        recorder.flush_if_due()
    }
}

/// Runs the staircase on `rig`, fits the calibration and (if `recording` is
/// given) writes the staircase there as MCAP, tick by tick as it runs.
///
/// Every channel goes through the same steps. The valves and sensors are
/// watched as in a replay ([`crate::faults`]): a valve that does not follow
/// its set-point (stuck) or cannot hold it (a leak), a sensor that does not
/// answer, or a hardware error stops the staircase with a fault and no
/// calibration. The rig is vented at the end, on a stop request (then no
/// calibration is fitted, the recording keeps what was measured), on a fault
/// and on every error; the vent is in the recording's log.
///
/// # Errors
/// Before any valve moves: [`Error::Options`] for bad settings, `--speed max`
/// on hardware, or a rig with no reference measurement (only the mock has
/// one); [`rispa_hw::Error::OutOfRange`] for a staircase outside the valve range; the
/// recording that cannot be created. Later: rig errors (after venting),
/// recording errors, and [`Error::Calibration`] if a fit fails its checks.
pub fn calibrate<R: Rig>(
    rig: &mut SafeRig<R>,
    options: &CalibrationOptions,
    stop: &StopRequest,
    recording: Option<&Path>,
    progress: Option<&mut dyn FnMut(u64, u64)>,
) -> Result<CalibrationRun> {
    let (steps_pa, valve) = check_calibration(rig, options)?;
    let n = rig.n_channels();
    let identity = rig.identity();
    let recorder = open_staircase(rig, recording, &identity, options, valve)?;
    let (per_step, sample_tick) = options.ticks_per_step();
    let mut clock =
        LoopClock::start(options.pacing, 1.0 / options.rate_hz).with_overrun(options.overrun);
    rig.rearm();
    let mut staircase = Staircase {
        rig,
        options,
        recorder,
        monitor: ValveMonitor::new(&options.faults, valve, 1.0 / options.rate_hz, n),
        last_counts: vec![0; n],
        points: Vec::with_capacity(steps_pa.len()),
        peak_feedback_pa: 0.0,
        vent_error: None,
    };
    let outcome = staircase.run(
        &mut clock,
        &steps_pa,
        (per_step, sample_tick),
        stop,
        progress,
    );
    let vent_error = vent_after(staircase.rig, &outcome)
        .err()
        .map(|e| e.to_string())
        .or(staircase.vent_error.take());
    let (vent, checked) = staircase.check_vent(&mut clock, vent_error);
    let end_secs = clock.elapsed_secs();
    let Staircase {
        rig,
        recorder,
        points,
        ..
    } = staircase;
    let jitter = clock.jitter();
    let calibration = fit_if_done(&outcome, &identity, points, options);
    let finished = match recorder {
        Some(recorder) => {
            let fitted = calibration.as_ref().ok().and_then(|c| c.as_ref());
            Some(finish_staircase(
                recorder, fitted, &outcome, end_secs, &jitter, checked,
            ))
        }
        None => None,
    };
    rig.set_listener(None);
    if let Some(line) = vent.failure() {
        return Err(staircase_vent_failed(
            line,
            &outcome,
            finished.as_ref(),
            vent,
        ));
    }
    let recording_path = finished.transpose()?;
    let end = outcome?;
    let mut calibration = calibration?;
    if let (Some(c), Some(path)) = (calibration.as_mut(), recording_path.as_ref()) {
        c.staircase.recording = path.file_name().map(|n| n.to_string_lossy().into_owned());
    }
    let (stopped_by, fault) = match end {
        None => (None, None),
        Some(Stop::Signal(signal)) => (Some(signal), None),
        Some(Stop::Fault(fault)) => (None, Some(fault)),
    };
    Ok(CalibrationRun {
        calibration,
        stopped_by,
        fault,
        recording: recording_path,
        jitter,
        vent,
    })
}

/// The calibration of a staircase that ran to its end (`outcome` `Ok(None)`), fitted to `points`.
fn fit_if_done(
    outcome: &Result<Option<Stop>>,
    identity: &rispa_core::identity::RigIdentity,
    points: Vec<StaircasePoint>,
    options: &CalibrationOptions,
) -> std::result::Result<Option<Calibration>, rispa_analysis::Error> {
    match outcome {
        Ok(None) => fit(
            identity.clone(),
            points,
            ReferenceSource::MockTruth,
            options.settings(),
            options.lumen_radius_m,
        )
        .map(Some),
        _ => Ok(None),
    }
}

/// The error of a failed vent ([`VentCheck::failure`] is `line`): what
/// ended the staircase and where its recording is, after the line.
fn staircase_vent_failed(
    line: String,
    outcome: &Result<Option<Stop>>,
    finished: Option<&Result<PathBuf>>,
    check: VentCheck,
) -> Error {
    let end = match outcome {
        Ok(None) => "after the staircase".to_string(),
        Ok(Some(Stop::Signal(signal))) => format!("after {}", signal_name(*signal)),
        Ok(Some(Stop::Fault(fault))) => format!("after {}", fault.message),
        Err(e) => format!("after the error: {e}"),
    };
    let file = finished.map(|f| f.as_deref().map_err(ToString::to_string));
    vent_failed(line, &end, file, check)
}

/// Checks the staircase before any valve moves: its steps (Pa, in run
/// order), the pacing on this rig, the fault monitor's valve model (returned
/// with the steps), a reference measurement, and every level in the valve
/// range.
///
/// # Errors
/// As [`calibrate`]'s, before any valve moves.
fn check_calibration<R: Rig>(
    rig: &SafeRig<R>,
    options: &CalibrationOptions,
) -> Result<(Vec<(f64, bool)>, rispa_hw::ValveDynamics)> {
    let steps_pa = options.steps_pa()?;
    options.pacing.check_rig(rig.simulated())?;
    let valve = options.faults.valve_model(rig.valve_dynamics())?;
    if rig.truth().is_none() {
        return Err(Error::Options(format!(
            "the {} has no reference measurement of the tips (the paper used an electromagnetic tracker); rispa calibrate runs on the mock rig, or fit points measured with a tracker via rispa_analysis::calibration::fit",
            rig.identity()
        )));
    }
    let n = rig.n_channels();
    for &(level, _) in &steps_pa {
        rig.check(&vec![level; n]).or_else(|e| match e {
            rispa_hw::Error::Vented { .. } => Ok(()),
            other => Err(other),
        })?;
    }
    Ok((steps_pa, valve))
}

/// Listens to `rig`'s safety events and, if `recording` is given, creates the
/// staircase recording there (the listener is removed again if it fails).
///
/// # Errors
/// The recording that cannot be created.
fn open_staircase<R: Rig>(
    rig: &mut SafeRig<R>,
    recording: Option<&Path>,
    identity: &rispa_core::identity::RigIdentity,
    options: &CalibrationOptions,
    valve: rispa_hw::ValveDynamics,
) -> Result<Option<Recorder>> {
    let queue = listen(rig);
    match recording {
        Some(path) => match start_staircase(path, identity, options, valve, queue) {
            Ok(recorder) => Ok(Some(recorder)),
            Err(e) => {
                rig.set_listener(None);
                Err(e)
            }
        },
        None => Ok(None),
    }
}

/// Vents `rig` after the staircase, saying why (unless an error already
/// vented it).
///
/// # Errors
/// The vent's.
fn vent_after<R: Rig>(rig: &mut SafeRig<R>, outcome: &Result<Option<Stop>>) -> Result<()> {
    let vent_reason = match outcome {
        Ok(None) => VentReason::Finished,
        Ok(Some(Stop::Signal(signal))) => VentReason::Signal(signal_name(*signal)),
        Ok(Some(Stop::Fault(f))) => VentReason::Error(format!("fault on SPA {}", f.channel)),
        Err(e) => VentReason::Error(e.to_string()),
    };
    if rig.is_vented() && matches!(vent_reason, VentReason::Error(_)) {
        Ok(())
    } else {
        Ok(rig.vent(vent_reason)?)
    }
}

/// Creates the staircase recording and writes its header.
fn start_staircase(
    path: &Path,
    identity: &rispa_core::identity::RigIdentity,
    options: &CalibrationOptions,
    valve: rispa_hw::ValveDynamics,
    queue: crate::record::SafetyQueue,
) -> Result<Recorder> {
    let mut provenance =
        Provenance::new("calibrate", options.invocation.clone(), identity.n_channels);
    provenance.rate_hz = Some(options.rate_hz);
    provenance.detail_json("rig", identity)?;
    let faults = FaultSettings {
        valve: Some(valve),
        ..options.faults.clone()
    };
    provenance.detail_json("fault_detection", &faults)?;
    provenance.detail(
        "occlusion_source",
        "/rispa/sensors occlusion: the nominal sensor law (the calibration is fitted after the staircase: apply the attached calibration.json)",
    );
    let mut recorder = Recorder::create(path, provenance.start_time_ns, queue)?;
    if let Some(live) = &options.live {
        recorder.writer().set_tee(Some(Box::new(live.clone())));
    }
    let header: Result<()> = (|| {
        recorder.writer().set_provenance(&provenance)?;
        recorder.event(
            0.0,
            EventKind::Start,
            None,
            format!(
                "start: calibration staircase on the {identity}, {} … {} kPa in {} kPa steps of {} s, sampled at {} s",
                pa_to_kpa(options.pressure_min_pa),
                pa_to_kpa(options.pressure_max_pa),
                pa_to_kpa(options.step_pa),
                options.step_secs,
                options.sample_at_secs
            ),
        )
    })();
    match header {
        Ok(()) => Ok(recorder),
        Err(e) => {
            recorder.discard()?;
            Err(e)
        }
    }
}

/// Writes the staircase recording's end: the stop line, the timing, the calibration.
fn finish_staircase(
    mut recorder: Recorder,
    calibration: Option<&Calibration>,
    outcome: &Result<Option<Stop>>,
    end_secs: f64,
    jitter: &JitterStats,
    checked: Result<()>,
) -> Result<PathBuf> {
    let message = match outcome {
        Ok(None) => "stop: staircase done".to_string(),
        Ok(Some(Stop::Signal(signal))) => format!(
            "stop: interrupted by {}; no calibration fitted",
            signal_name(*signal),
        ),
        Ok(Some(Stop::Fault(fault))) => {
            format!(
                "stop: fault on channel {} — {}",
                fault.channel, fault.message
            )
        }
        Err(e) => format!("stop: error: {e}"),
    };
    let footer = (|| -> Result<()> {
        checked?;
        recorder.drain(end_secs)?;
        recorder.event(end_secs, EventKind::Stop, None, message)?;
        if jitter.ticks > 0 {
            recorder.log(
                end_secs,
                LogLevel::Info,
                "rispa.timing",
                &jitter_message(jitter),
            )?;
        }
        if let Some(c) = calibration {
            recorder
                .writer()
                .attach_all(&[Attachment::json("calibration.json", c)?])?;
        }
        Ok(())
    })();
    let first_error = outcome.as_ref().err().map(ToString::to_string);
    recorder.finish_or_keep(footer, first_error)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rispa_analysis::calibration::{staircase_path, SensorModel};
    use rispa_core::units::kpa_to_pa;
    use rispa_hw::mock::{MockConfig, MockRig};
    use rispa_hw::{PlantTruth, ValveLimits};

    /// The staircase settings' message, or the levels.
    fn staircase(
        change: impl FnOnce(&mut CalibrationOptions),
    ) -> std::result::Result<Vec<f64>, String> {
        let mut options = CalibrationOptions::default();
        change(&mut options);
        options.levels_pa().map_err(|e| e.to_string())
    }

    fn refused(change: impl FnOnce(&mut CalibrationOptions), says: &str) {
        match staircase(change) {
            Ok(levels) => panic!("accepted ({} levels), expected '{says}'", levels.len()),
            Err(message) => assert!(message.contains(says), "'{says}' not in: {message}"),
        }
    }

    fn accepted(change: impl FnOnce(&mut CalibrationOptions)) -> Vec<f64> {
        staircase(change).unwrap_or_else(|message| panic!("{message}"))
    }

    /// The sample is taken on the last tick of its step at the latest, even
    /// when its time rounds to the next step's first tick.
    #[test]
    fn the_sample_tick_stays_inside_its_step() {
        let ticks = |step_secs: f64, sample_at_secs: f64| {
            CalibrationOptions {
                step_secs,
                sample_at_secs,
                rate_hz: 10.0,
                ..CalibrationOptions::default()
            }
            .ticks_per_step()
        };
        assert_eq!(ticks(1.0, 0.5), (10, 5));
        assert_eq!(ticks(1.0, 0.97), (10, 9));
        assert_eq!(ticks(0.01, 0.0), (1, 0));
    }

    #[test]
    fn the_default_staircase_is_the_papers() {
        let levels = accepted(|_| {});
        assert_eq!(levels.len(), 45);
        assert_eq!(levels[0], -80e3);
        assert!((levels[44] - 140e3).abs() < 1e-6);
        assert!(levels.windows(2).all(|w| (w[1] - w[0] - 5e3).abs() < 1e-6));
        // A step that does not divide the range stops below the maximum;
        // one that divides it up to rounding (0.3 / 0.1 = 2.999…) reaches it.
        let uneven = accepted(|o| (o.pressure_min_pa, o.pressure_max_pa) = (0.0, 12e3));
        assert_eq!(uneven, [0.0, 5e3, 10e3]);
        let rounded = accepted(|o| {
            (o.pressure_min_pa, o.pressure_max_pa, o.step_pa) = (0.0, 0.3, 0.1);
        });
        assert_eq!(rounded.len(), 4);
    }

    #[test]
    fn staircase_settings_are_checked_at_every_bound() {
        let finite = "finite pressures with min < max and a positive step";
        let setters: [fn(&mut CalibrationOptions, f64); 7] = [
            |o, v| o.pressure_min_pa = v,
            |o, v| o.pressure_max_pa = v,
            |o, v| o.step_pa = v,
            |o, v| o.step_secs = v,
            |o, v| o.sample_at_secs = v,
            |o, v| o.rate_hz = v,
            |o, v| o.lumen_radius_m = v,
        ];
        for set in setters {
            for bad in [f64::NAN, f64::INFINITY] {
                refused(|o| set(o, bad), finite);
            }
        }
        refused(|o| o.pressure_max_pa = o.pressure_min_pa, finite);
        refused(|o| o.pressure_max_pa = o.pressure_min_pa - 1.0, finite);
        refused(|o| o.step_pa = 0.0, finite);
        refused(|o| o.step_pa = -5e3, finite);
        let positive = "rate, step duration and lumen radius must be positive";
        for set in [setters[3], setters[5], setters[6]] {
            refused(|o| set(o, 0.0), positive);
            refused(|o| set(o, -1.0), positive);
        }
        // Step duration: at most STEP_SECS_MAX, and two loop periods.
        accepted(|o| {
            (o.step_secs, o.sample_at_secs, o.pressure_max_pa) = (STEP_SECS_MAX, 590.0, -50e3)
        });
        refused(|o| o.step_secs = STEP_SECS_MAX + 0.5, "give at most 600 s");
        accepted(|o| (o.step_secs, o.sample_at_secs) = (0.1, 0.05));
        refused(
            |o| (o.step_secs, o.sample_at_secs) = (0.09, 0.05),
            "a step of 0.09 s is under two periods at 20 Hz",
        );
        // Rate: the ends of RATE_HZ_RANGE.
        accepted(|o| o.rate_hz = RATE_HZ_RANGE.0);
        accepted(|o| o.rate_hz = RATE_HZ_RANGE.1);
        refused(|o| o.rate_hz = 0.5, "a rate of 0.5 Hz; give 1 … 1000 Hz");
        refused(|o| o.rate_hz = 1000.5, "a rate of 1000.5 Hz");
        // The sample lies strictly inside the step.
        let inside = "must lie inside the step of 5 s";
        refused(|o| o.sample_at_secs = 0.0, inside);
        refused(|o| o.sample_at_secs = -1.0, inside);
        refused(|o| o.sample_at_secs = 5.0, inside);
        accepted(|o| o.sample_at_secs = 4.999);
        accepted(|o| o.sample_at_secs = 2.5);
        // ... and in its second half, once the SPA has settled.
        let settled = "give a time from 2.5 s to under 5 s, the second half of the step";
        refused(|o| o.sample_at_secs = 2.499, settled);
        refused(
            |o| o.sample_at_secs = 1e-308,
            "`sample_at_secs` = 1e-308 is not allowed",
        );
        // Between 2 and STEPS_MAX steps.
        let range = |o: &mut CalibrationOptions, max_pa: f64| {
            (o.pressure_min_pa, o.pressure_max_pa, o.step_pa, o.step_secs) =
                (0.0, max_pa, 1.0, 5.0);
            o.sample_at_secs = 4.9;
        };
        assert_eq!(accepted(|o| range(o, 1.0)).len(), 2);
        refused(|o| range(o, 0.5), "1 steps; give between 2 and 10000");
        assert_eq!(accepted(|o| range(o, 9_999.0)).len(), STEPS_MAX);
        refused(|o| range(o, 10_000.0), "10001 steps");
        // At most 24 h in all: 144 steps of 600 s are exactly 86 400 s.
        let long = |o: &mut CalibrationOptions, steps: f64| {
            range(o, steps - 1.0);
            (o.step_secs, o.sample_at_secs) = (600.0, 590.0);
        };
        assert_eq!(accepted(|o| long(o, 144.0)).len(), 144);
        refused(|o| long(o, 145.0), "145 steps of 600 s last 87000 s");
    }

    #[test]
    fn staircase_on_the_mock_recovers_its_maps() {
        // Without hysteresis, creep, drift and refolding: the map the fit must recover is then exact.
        let twin = rispa_hw::TwinConfig::default().without_slow_effects();
        let mut rig = SafeRig::new(
            MockRig::new(MockConfig::paper(5, 4).with_twin(twin)).unwrap(),
            ValveLimits::paper(),
        );
        let options = CalibrationOptions {
            pacing: Pacing::AsFastAsPossible,
            ..CalibrationOptions::default()
        };
        let mut calls: Vec<(u64, u64)> = Vec::new();
        let mut progress = |done: u64, total: u64| calls.push((done, total));
        let run = calibrate(
            &mut rig,
            &options,
            &StopRequest::new(),
            None,
            Some(&mut progress),
        )
        .unwrap();
        // Progress counts every tick of every step and of the release after
        // them, from 1 to the total.
        let steps = options.ticks_per_step().0 * 45;
        let total = calls.last().unwrap().1;
        assert!(total > steps && total < steps + 40, "{total} vs {steps}");
        assert_eq!(calls.len() as u64, total);
        assert_eq!(
            (calls[0], calls[calls.len() - 1]),
            ((1, total), (total, total))
        );
        assert!(calls.windows(2).all(|w| w[1].0 == w[0].0 + 1));
        let cal = run.calibration.unwrap();
        assert_eq!(cal.points.len(), 45);
        assert!(
            cal.rig.instance.starts_with("seed=4"),
            "{}",
            cal.rig.instance
        );
        assert!(rig.is_vented());
        for i in 0..5 {
            // The fitted pressure map matches the mock's true static map between the steps.
            for p_kpa in [-72.5, -37.5, -12.5, 2.5, 47.5, 102.5] {
                let truth = rig.inner().static_occlusion(i, kpa_to_pa(p_kpa)).unwrap();
                let map = cal.static_map().unwrap();
                let fitted = map.calibrated(i).unwrap().occlusion(kpa_to_pa(p_kpa));
                assert!(
                    (fitted - truth).abs() < 0.005,
                    "SPA {i} at {p_kpa} kPa: {fitted} vs {truth}"
                );
            }
            // The sensor law is recovered to well under 1 % occlusion.
            let sensor = &cal.sensors[i];
            assert!(matches!(sensor.model, SensorModel::InverseSquare { .. }));
            assert!(
                sensor.rms_residual < 0.005,
                "sensor {i}: {}",
                sensor.rms_residual
            );
            for occlusion in [0.15, 0.4, 0.6, 0.8, 0.95] {
                let counts = rig.inner().ideal_counts(i, occlusion).unwrap();
                assert!(
                    (cal.occlusion(i, counts) - occlusion).abs() < 0.006,
                    "sensor {i} at {occlusion}"
                );
            }
        }
    }

    #[test]
    fn a_file_round_trips_and_refuses_other_rigs() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("cal.json");
        let mut rig = SafeRig::new(
            MockRig::new(MockConfig::paper(2, 9)).unwrap(),
            ValveLimits::paper(),
        );
        let options = CalibrationOptions {
            pacing: Pacing::AsFastAsPossible,
            pressure_min_pa: -80e3,
            pressure_max_pa: 140e3,
            step_pa: 20e3,
            ..CalibrationOptions::default()
        };
        let staircase = staircase_path(&path);
        let run = calibrate(
            &mut rig,
            &options,
            &StopRequest::new(),
            Some(&staircase),
            None,
        )
        .unwrap();
        let cal = run.calibration.unwrap();
        assert_eq!(
            cal.staircase.recording.as_deref(),
            Some("cal.staircase.mcap")
        );
        cal.save(&path).unwrap();
        let back = Calibration::load(&path).unwrap();
        assert_eq!(back, cal);
        back.check_rig(&rig.identity()).unwrap();
        let other = MockRig::new(MockConfig::paper(2, 10)).unwrap();
        let err = back.check_rig(&other.identity()).unwrap_err().to_string();
        assert!(err.contains("seed=9") && err.contains("seed=10"), "{err}");
        let recording = rispa_mcap::read(&staircase).unwrap();
        let in_phase = |phase| {
            recording
                .sensors
                .iter()
                .filter(|s| s.data.phase == phase)
                .count()
        };
        assert_eq!(in_phase(None), 12 * 100);
        // The release: the last step held, 0 kPa, the vent check.
        assert!(in_phase(Some(rispa_mcap::Phase::Release)) > 5);
        assert_eq!(
            recording.sensors.len(),
            in_phase(None) + in_phase(Some(rispa_mcap::Phase::Release))
        );
        assert!(recording.log.iter().any(|l| l.name == "rispa.vent"));
        std::fs::write(&path, "{\"format\": \"other\"}").unwrap();
        let err = Calibration::load(&path).unwrap_err().to_string();
        assert!(err.contains("not a rispa calibration"), "{err}");
    }

    #[test]
    fn a_real_rig_without_reference_is_refused_before_moving() {
        struct Hardware(Vec<f64>);
        impl Rig for Hardware {
            fn n_channels(&self) -> usize {
                self.0.len()
            }
            fn command_all(&mut self, _: &[f64]) -> rispa_hw::Result<()> {
                panic!("no valve may move");
            }
            fn read_all(&mut self) -> rispa_hw::Result<RigReading> {
                Ok(RigReading::default())
            }
            fn vent_all(&mut self) -> rispa_hw::Result<()> {
                Ok(())
            }
        }
        let mut rig = SafeRig::new(Hardware(vec![0.0; 5]), ValveLimits::paper());
        let err = calibrate(
            &mut rig,
            &CalibrationOptions::default(),
            &StopRequest::new(),
            None,
            None,
        )
        .unwrap_err()
        .to_string();
        assert!(err.contains("reference measurement"), "{err}");
        let options = CalibrationOptions {
            pacing: Pacing::AsFastAsPossible,
            ..CalibrationOptions::default()
        };
        let err = calibrate(&mut rig, &options, &StopRequest::new(), None, None)
            .unwrap_err()
            .to_string();
        assert!(err.contains("`speed` = max"), "{err}");
        rig.vent(VentReason::Finished).unwrap();
    }

    /// A rig whose reads fail with a timeout of a sensor chip after `reads_ok` reads.
    struct FailingReads {
        inner: MockRig,
        reads_ok: usize,
    }

    impl Rig for FailingReads {
        fn n_channels(&self) -> usize {
            self.inner.n_channels()
        }
        fn command_all(&mut self, pressures_pa: &[f64]) -> rispa_hw::Result<()> {
            self.inner.command_all(pressures_pa)
        }
        fn read_all(&mut self) -> rispa_hw::Result<RigReading> {
            if self.reads_ok == 0 {
                return Err(rispa_hw::Error::Timeout {
                    device: "VCNL4010",
                    address: 0x13,
                    polls: 50,
                });
            }
            self.reads_ok -= 1;
            self.inner.read_all()
        }
        // The valve feedback still answers (the sensor failed).
        fn read_feedback(&mut self) -> rispa_hw::Result<Vec<f64>> {
            self.inner.read_all().map(|r| r.pressure_pa)
        }
        fn vent_all(&mut self) -> rispa_hw::Result<()> {
            self.inner.vent_all()
        }
        fn identity(&self) -> rispa_core::identity::RigIdentity {
            self.inner.identity()
        }
        fn simulated(&self) -> bool {
            true
        }
        fn truth(&self) -> Option<PlantTruth> {
            self.inner.truth()
        }
        fn reference_occlusion(&mut self) -> Option<Vec<f64>> {
            self.inner.reference_occlusion()
        }
    }

    /// The rig's hardware failing mid-staircase is a fault, not an error that
    /// loses the run: the valves are vented, the recording says so and is
    /// finished, and no calibration comes out of half a staircase.
    #[test]
    fn a_rig_fault_while_reading_vents_and_is_recorded() {
        let dir = tempfile::tempdir().unwrap();
        let staircase = dir.path().join("cal.staircase.mcap");
        let inner = MockRig::new(MockConfig::paper(2, 9)).unwrap();
        let mut rig = SafeRig::new(
            FailingReads {
                inner,
                reads_ok: 100,
            },
            ValveLimits::paper(),
        );
        let options = CalibrationOptions {
            pacing: Pacing::AsFastAsPossible,
            ..CalibrationOptions::default()
        };
        let run = calibrate(
            &mut rig,
            &options,
            &StopRequest::new(),
            Some(&staircase),
            None,
        )
        .unwrap();
        assert!(run.calibration.is_none());
        let fault = run.fault.expect("a fault stops the staircase");
        assert!(
            fault.message.contains("rig hardware") && fault.message.contains("VCNL4010"),
            "{}",
            fault.message
        );
        assert!(rig.is_vented());
        let recording = rispa_mcap::read(&staircase).unwrap();
        let names: Vec<&str> = recording.log.iter().map(|l| l.name.as_str()).collect();
        assert!(names.contains(&"rispa.fault.spa0"), "{names:?}");
        assert!(names.contains(&"rispa.vent"), "{names:?}");
        assert!(names.contains(&"rispa.stop"), "{names:?}");
        // Every tick before the failed read was recorded.
        assert!(recording.sensors.len() >= 99, "{}", recording.sensors.len());
    }
}
