//! Fault detection shared by every loop that moves valves: replay, the
//! calibration staircase and the closed loop.
//!
//! - **Valves** (`ValveMonitor`): each channel's feedback is compared with a
//!   model of its set-points: the rig's [`ValveDynamics`] (a first-order lag
//!   and a slew limit, from the rig's own configuration), unless
//!   [`FaultSettings::valve`] overrides them; a disagreement beyond
//!   [`FaultSettings::tolerance_pa`] plus [`FaultSettings::tolerance_fraction`]
//!   of the expected pressure for [`FaultSettings::ticks`] ticks in a row is a
//!   stuck valve (the feedback does not follow) or a leak (it falls short).
//! - **Sensors**: a sensor that stops answering is a dropout (logged; the
//!   calibration refuses it, the closed loop falls back to feed-forward).
//! - **Consistency** (`ConsistencyMonitor`, closed loop): in steady state the
//!   calibrated pressure → occlusion map, fed the valve feedback, must agree
//!   with what the sensors read; when they cannot all be true the loop stops
//!   instead of driving a valve to its limit.

use serde::{Deserialize, Serialize};

use rispa_core::defaults;
use rispa_core::units::pa_to_kpa;
use rispa_hw::ValveDynamics;

use crate::error::{Error, Result};

/// When a valve counts as faulty.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FaultSettings {
    /// The valve model of the expected feedback; `None`: the rig's own
    /// ([`rispa_hw::Rig::valve_dynamics`]).
    pub valve: Option<ValveDynamics>,
    /// Allowed disagreement: this much (Pa) …
    pub tolerance_pa: f64,
    /// … plus this fraction of the expected pressure.
    pub tolerance_fraction: f64,
    /// How long (s) the feedback must stay outside the tolerance to be a
    /// fault: the same time at any loop rate (at least one tick).
    pub persist_secs: f64,
}

impl FaultSettings {
    /// The valve model a monitor uses on a rig whose valves are
    /// `rig_valve`, or why these settings are refused.
    ///
    /// # Errors
    /// [`Error::Options`] for a bad valve model, a negative tolerance or a
    /// persistence that is not a positive time.
    pub fn valve_model(&self, rig_valve: ValveDynamics) -> Result<ValveDynamics> {
        let valve = self.valve.unwrap_or(rig_valve);
        if let Some(why) = valve.refusal("the fault monitor's valve") {
            return Err(Error::Options(why));
        }
        if !(self.tolerance_pa >= 0.0
            && self.tolerance_fraction >= 0.0
            && self.persist_secs > 0.0
            && self.persist_secs.is_finite())
        {
            return Err(Error::Options(
                "fault settings: tolerances ≥ 0, a persistence > 0 s".into(),
            ));
        }
        Ok(valve)
    }

    /// Consecutive ticks outside the tolerance that make a fault at loop period `period_secs`.
    pub fn ticks(&self, period_secs: f64) -> u32 {
        let ticks = (self.persist_secs / period_secs - 1e-9).ceil();
        if ticks.is_finite() {
            ticks.clamp(1.0, f64::from(u32::MAX)) as u32
        } else {
            1
        }
    }
}

impl Default for FaultSettings {
    /// The rig's valves; 3 kPa + 5 %; for 250 ms (5 ticks at 20 Hz, 25 at 100 Hz).
    fn default() -> Self {
        Self {
            valve: None,
            tolerance_pa: defaults::FAULT_TOLERANCE_PA,
            tolerance_fraction: defaults::FAULT_TOLERANCE_FRACTION,
            persist_secs: defaults::FAULT_PERSIST_SECS,
        }
    }
}

/// Watches the valve feedback against a first-order model of the set-points.
pub(crate) struct ValveMonitor {
    settings: FaultSettings,
    ticks: u32,
    valve: ValveDynamics,
    period_secs: f64,
    expected_pa: Option<Vec<f64>>,
    outside: Vec<u32>,
}

impl ValveMonitor {
    /// A monitor of `n` valves read every `period_secs`, modelled as
    /// `valve` (see [`FaultSettings::valve_model`]).
    pub(crate) fn new(
        settings: &FaultSettings,
        valve: ValveDynamics,
        period_secs: f64,
        n: usize,
    ) -> Self {
        Self {
            valve,
            period_secs,
            ticks: settings.ticks(period_secs),
            settings: settings.clone(),
            expected_pa: None,
            outside: vec![0; n],
        }
    }

    /// Consecutive ticks outside the tolerance that make a fault.
    pub(crate) fn ticks(&self) -> u32 {
        self.ticks
    }

    /// The loop period (s).
    pub(crate) fn period_secs(&self) -> f64 {
        self.period_secs
    }

    /// The valve model.
    pub(crate) fn valve(&self) -> ValveDynamics {
        self.valve
    }

    /// The allowed disagreement (Pa) around an expected pressure `expected_pa`.
    pub(crate) fn tolerance_pa(&self, expected_pa: f64) -> f64 {
        self.settings.tolerance_pa + self.settings.tolerance_fraction * expected_pa.abs()
    }

    pub(crate) fn reset(&mut self) {
        self.expected_pa = None;
        self.outside.iter_mut().for_each(|c| *c = 0);
    }

    /// Compares a reading; returns (channel, expected, measured) after enough ticks outside.
    pub(crate) fn observe(&mut self, feedback_pa: &[f64]) -> Option<(usize, f64, f64)> {
        let expected = self.expected_pa.get_or_insert_with(|| feedback_pa.to_vec());
        let (tolerance_pa, fraction) =
            (self.settings.tolerance_pa, self.settings.tolerance_fraction);
        for (i, (&e, &m)) in expected.iter().zip(feedback_pa).enumerate() {
            let tolerance = tolerance_pa + fraction * e.abs();
            if (m - e).abs() > tolerance {
                self.outside[i] += 1;
                if self.outside[i] >= self.ticks {
                    return Some((i, e, m));
                }
            } else {
                self.outside[i] = 0;
            }
        }
        None
    }

    /// The rig vented now, and stays vented until the next reading.
    pub(crate) fn vented(&mut self) {
        if let Some(expected) = self.expected_pa.as_mut() {
            for e in expected.iter_mut() {
                *e = self.valve.vent_step_pa(*e, self.period_secs);
            }
        }
    }

    /// The set-points sent now, held until the next reading.
    pub(crate) fn commanded(&mut self, pressure_pa: &[f64]) {
        if let Some(expected) = self.expected_pa.as_mut() {
            for (e, &c) in expected.iter_mut().zip(pressure_pa) {
                *e = self.valve.step_pa(*e, c, self.period_secs);
            }
        }
    }
}

/// What a [`ValveMonitor`] found: the channel, what it expected and what it measured (Pa).
pub(crate) type ValveDisagreement = (usize, f64, f64);

/// The log line of a valve fault.
pub(crate) fn valve_fault_message(
    (channel, expected_pa, measured_pa): ValveDisagreement,
    ticks: u32,
    when: &str,
) -> String {
    let what = if measured_pa.abs() < expected_pa.abs() && measured_pa * expected_pa >= 0.0 {
        "the SPA cannot hold its pressure (leak?)"
    } else {
        "the valve does not follow its set-point (stuck?)"
    };
    format!(
        "fault: SPA {channel} valve feedback {:.1} kPa disagrees with the expected {:.1} kPa for {ticks} ticks at {when}: {what}; venting and stopping",
        pa_to_kpa(measured_pa),
        pa_to_kpa(expected_pa),
    )
}

/// When the closed loop's sensors, valve feedback and calibrated maps are
/// taken to contradict each other.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ConsistencySettings {
    /// Largest |map(feedback) − sensors| occlusion in steady state.
    pub tolerance: f64,
    /// How long the disagreement must last (s).
    pub hold_secs: f64,
    /// Steady state: the feedback moved less than this over the last `hold_secs` (Pa).
    pub steady_pa: f64,
}

impl Default for ConsistencySettings {
    /// 10 % occlusion for 2 s with the feedback steady within 3 kPa: a
    /// healthy calibrated rig agrees within a few per cent once its SPA has
    /// settled (its time constant is well under a second).
    fn default() -> Self {
        Self {
            tolerance: defaults::CONSISTENCY_TOLERANCE,
            hold_secs: defaults::CONSISTENCY_HOLD_SECS,
            steady_pa: defaults::CONSISTENCY_STEADY_PA,
        }
    }
}

/// Watches, per SPA, that the calibrated static map fed the valve feedback
/// agrees with the sensors once the pressure is steady.
pub(crate) struct ConsistencyMonitor {
    settings: ConsistencySettings,
    hold_ticks: usize,
    /// Recent feedback per SPA (Pa), the last `hold_ticks`.
    history_pa: Vec<std::collections::VecDeque<f64>>,
    outside: Vec<usize>,
}

/// A contradiction the [`ConsistencyMonitor`] found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Contradiction {
    pub spa: usize,
    pub feedback_pa: f64,
    pub map_occlusion: f64,
    pub sensor_occlusion: f64,
}

impl ConsistencyMonitor {
    pub(crate) fn new(settings: &ConsistencySettings, period_secs: f64, n: usize) -> Self {
        let hold_ticks = (settings.hold_secs / period_secs).round().max(1.0) as usize;
        Self {
            settings: settings.clone(),
            hold_ticks,
            history_pa: vec![std::collections::VecDeque::with_capacity(hold_ticks + 1); n],
            outside: vec![0; n],
        }
    }

    pub(crate) fn reset(&mut self) {
        self.history_pa.iter_mut().for_each(|h| h.clear());
        self.outside.iter_mut().for_each(|c| *c = 0);
    }

    /// One tick: the feedback (Pa), what the map makes of it, and what the
    /// sensors say (None where a sensor did not answer).
    pub(crate) fn observe(
        &mut self,
        feedback_pa: &[f64],
        map_occlusion: &[f64],
        sensor_occlusion: &[Option<f64>],
    ) -> Option<Contradiction> {
        for i in 0..feedback_pa.len() {
            let history = &mut self.history_pa[i];
            history.push_back(feedback_pa[i]);
            if history.len() > self.hold_ticks {
                history.pop_front();
            }
            let (low, high) = history
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &p| {
                    (l.min(p), h.max(p))
                });
            let steady = history.len() == self.hold_ticks && high - low <= self.settings.steady_pa;
            match sensor_occlusion[i] {
                Some(sensor)
                    if steady && (map_occlusion[i] - sensor).abs() > self.settings.tolerance =>
                {
                    self.outside[i] += 1;
                    if self.outside[i] >= self.hold_ticks {
                        return Some(Contradiction {
                            spa: i,
                            feedback_pa: feedback_pa[i],
                            map_occlusion: map_occlusion[i],
                            sensor_occlusion: sensor,
                        });
                    }
                }
                _ => self.outside[i] = 0,
            }
        }
        None
    }
}

/// A fault a replay or a staircase detected.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FaultRecord {
    /// Time in the recording (s).
    pub time_secs: f64,
    /// The repeat (0-based).
    pub repeat: u32,
    /// The channel.
    pub channel: usize,
    /// What was seen.
    pub message: String,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_valve_that_does_not_follow_is_found_after_its_ticks() {
        let settings = FaultSettings::default();
        let valve = ValveDynamics::default();
        let mut monitor = ValveMonitor::new(&settings, valve, 0.05, 2);
        assert_eq!(monitor.ticks(), 5);
        assert_eq!(ValveMonitor::new(&settings, valve, 0.01, 2).ticks(), 25);
        assert_eq!(ValveMonitor::new(&settings, valve, 1.0, 2).ticks(), 1);
        assert!(monitor.observe(&[-20e3, -20e3]).is_none());
        for tick in 0..monitor.ticks() {
            monitor.commanded(&[50e3, 50e3]);
            // Channel 1 stays at -20 kPa: stuck.
            let found = monitor.observe(&[50e3, -20e3]);
            if tick + 1 < 5 {
                assert!(found.is_none(), "tick {tick}");
            } else {
                let (channel, expected, measured) = found.unwrap();
                assert_eq!(channel, 1);
                assert!(expected > 45e3 && measured == -20e3);
                let text = valve_fault_message((channel, expected, measured), 5, "t");
                assert!(text.contains("stuck?"), "{text}");
            }
        }
        let leak = valve_fault_message((0, 50e3, 20e3), 5, "t");
        assert!(leak.contains("leak?"), "{leak}");
    }

    #[test]
    fn consistency_needs_a_steady_disagreement_that_lasts() {
        let settings = ConsistencySettings::default();
        let mut monitor = ConsistencyMonitor::new(&settings, 0.05, 1);
        let hold = (settings.hold_secs / 0.05).round() as usize;
        // A moving pressure never counts, however far apart.
        for k in 0..3 * hold {
            let p = 1e3 * k as f64;
            assert!(monitor.observe(&[p], &[0.9], &[Some(0.3)]).is_none());
        }
        monitor.reset();
        // Steady and agreeing: nothing.
        for _ in 0..3 * hold {
            assert!(monitor.observe(&[60e3], &[0.70], &[Some(0.68)]).is_none());
        }
        // Steady and contradicting: found once it has lasted hold_secs.
        monitor.reset();
        let found = (0..3 * hold).find_map(|_| monitor.observe(&[140e3], &[1.0], &[Some(0.33)]));
        let c = found.unwrap();
        assert_eq!(c.spa, 0);
        assert!((c.map_occlusion - 1.0).abs() < 1e-12 && (c.sensor_occlusion - 0.33).abs() < 1e-12);
        // A dropout is not a contradiction.
        monitor.reset();
        assert!((0..3 * hold).all(|_| monitor.observe(&[140e3], &[1.0], &[None]).is_none()));
    }
}
