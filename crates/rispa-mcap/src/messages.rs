//! The rispa message types, one per topic, as they appear in the JSON of a file.
//!
//! Arrays hold one value per SPA (length `n`, the same in every message of a
//! file). Field names carry their units: `_mm`, `_mm_s`, `_kpa`; occlusion is a
//! ratio from 0 (relaxed) to 1 (tip at the centre).

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Nanoseconds in one second, as an integer (the twin of [`rispa_core::units::NANOS_PER_SEC`]).
pub(crate) const NANOS_PER_SEC_U64: u64 = rispa_core::units::NANOS_PER_SEC as u64;

/// A point in time as Foxglove writes it: seconds and nanoseconds since the Unix epoch.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize,
)]
pub struct Timestamp {
    /// Whole seconds since the Unix epoch (s).
    pub sec: u64,
    /// Nanoseconds past `sec`, 0 … 999 999 999 (ns).
    pub nsec: u32,
}

impl Timestamp {
    /// The timestamp of `time_ns` nanoseconds since the Unix epoch.
    pub fn from_nanos(time_ns: u64) -> Self {
        Self {
            sec: time_ns / NANOS_PER_SEC_U64,
            // The remainder is below 10⁹, so it fits in u32.
            nsec: (time_ns % NANOS_PER_SEC_U64) as u32,
        }
    }

    /// Nanoseconds since the Unix epoch, saturating at `u64::MAX` (ns).
    pub fn to_nanos(self) -> u64 {
        self.sec
            .saturating_mul(NANOS_PER_SEC_U64)
            .saturating_add(u64::from(self.nsec))
    }
}

/// A message body with the time it refers to, as stored on a rispa topic.
///
/// In the JSON the `timestamp` sits beside the body's own fields (the body is
/// flattened). It is the same instant as the MCAP `log_time` of the message.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Stamped<T> {
    /// When (ns precision, since the Unix epoch).
    pub timestamp: Timestamp,
    /// The message fields.
    #[serde(flatten)]
    pub data: T,
}

impl<T> Stamped<T> {
    /// Seconds from `start_time_ns` to this message (s); negative if earlier.
    pub fn time_secs_since(&self, start_time_ns: u64) -> f64 {
        let time_ns = self.timestamp.to_nanos();
        if time_ns >= start_time_ns {
            rispa_core::units::nanos_to_secs(time_ns - start_time_ns)
        } else {
            -rispa_core::units::nanos_to_secs(start_time_ns - time_ns)
        }
    }
}

/// The part of a rig recording's repeat a message belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    /// Vented, the ring relaxing before a repeat.
    Rest,
    /// Held at the trajectory's start pressure before a repeat.
    Settle,
    /// The trajectory itself (what the analysis measures).
    Trajectory,
    /// After the run: the last set-points held, the valves driven to 0 kPa
    /// through themselves, then the vent and its check (the feedback read
    /// until every channel is down).
    Release,
}

impl Phase {
    /// `rest`, `settle`, `trajectory` or `release`.
    pub fn name(self) -> &'static str {
        match self {
            Phase::Rest => "rest",
            Phase::Settle => "settle",
            Phase::Trajectory => "trajectory",
            Phase::Release => "release",
        }
    }

    /// Whether a message of `phase` belongs to the trajectory (a message
    /// without a phase does: files before phases, and generated trajectories).
    pub fn is_trajectory(phase: Option<Phase>) -> bool {
        matches!(phase, None | Some(Phase::Trajectory))
    }
}

/// `/rispa/reference` (`rispa.Reference`): the desired occlusion and displacement per SPA.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Reference {
    /// Desired occlusion ratio per SPA (0 … 1).
    pub occlusion: Vec<f64>,
    /// Desired radial inward displacement of each tip (mm).
    pub displacement_mm: Vec<f64>,
    /// The repeat this message belongs to (0-based), in rig recordings only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub repeat: Option<u32>,
    /// The part of the repeat, in rig recordings only: the vented rest, the
    /// settle at the start pressure, or the trajectory.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub phase: Option<Phase>,
}

/// `/rispa/command` (`rispa.Command`): the pressure command per SPA, what replay sends.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Command {
    /// Gauge pressure command per SPA (kPa).
    pub pressure_kpa: Vec<f64>,
    /// The repeat this message belongs to (0-based), in rig recordings only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub repeat: Option<u32>,
    /// The part of the repeat, in rig recordings only: the vented rest, the
    /// settle at the start pressure, or the trajectory.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub phase: Option<Phase>,
}

/// `/rispa/state` and `/rispa/truth` (`rispa.State`): the state of each SPA.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct State {
    /// Occlusion ratio per SPA (0 … 1).
    pub occlusion: Vec<f64>,
    /// Radial inward displacement of each tip (mm).
    pub displacement_mm: Vec<f64>,
    /// Radial inward velocity of each tip (mm/s).
    pub velocity_mm_s: Vec<f64>,
    /// Applied gauge pressure per SPA, after the clamp to the valve range (kPa).
    pub pressure_kpa: Vec<f64>,
    /// Whether the command of each SPA was clamped to the valve range.
    pub clamped: Vec<bool>,
    /// The repeat this message belongs to (0-based), in rig recordings only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub repeat: Option<u32>,
    /// The part of the repeat, in rig recordings only: the vented rest, the
    /// settle at the start pressure, or the trajectory.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub phase: Option<Phase>,
}

/// `/rispa/sensors` (`rispa.Sensors`): what the rig measured, per sensor.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Sensors {
    /// Raw range-sensor reading per SPA (counts).
    pub counts: Vec<u32>,
    /// Calibrated occlusion estimate per SPA (0 … 1).
    pub occlusion: Vec<f64>,
    /// Valve pressure feedback per SPA (kPa).
    pub pressure_kpa: Vec<f64>,
    /// Per sensor, `false` where no reading came (dropout): `counts` and
    /// `occlusion` then repeat the last good value. Absent means all valid.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub valid: Option<Vec<bool>>,
    /// The repeat this message belongs to (0-based), in rig recordings only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub repeat: Option<u32>,
    /// The part of the repeat, in rig recordings only: the vented rest, the
    /// settle at the start pressure, or the trajectory.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub phase: Option<Phase>,
}

/// Where a [`State`] goes: the model or estimate (`/rispa/state`) or the mock rig's ground truth (`/rispa/truth`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum StateTopic {
    /// `/rispa/state`.
    State,
    /// `/rispa/truth` (mock rig only).
    Truth,
}

impl StateTopic {
    /// The topic this stands for.
    pub fn topic(self) -> Topic {
        match self {
            Self::State => Topic::State,
            Self::Truth => Topic::Truth,
        }
    }
}

/// The topics of a rispa trajectory file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Topic {
    /// `/rispa/reference`, schema `rispa.Reference`.
    Reference,
    /// `/rispa/command`, schema `rispa.Command`.
    Command,
    /// `/rispa/state`, schema `rispa.State`.
    State,
    /// `/rispa/truth`, schema `rispa.State` (mock rig ground truth).
    Truth,
    /// `/rispa/sensors`, schema `rispa.Sensors`.
    Sensors,
    /// `/rispa/scene`, schema `foxglove.SceneUpdate`.
    Scene,
    /// `/rispa/log`, schema `foxglove.Log`.
    Log,
}

impl Topic {
    /// Every topic, in the order of this enum.
    pub const ALL: [Topic; 7] = [
        Topic::Reference,
        Topic::Command,
        Topic::State,
        Topic::Truth,
        Topic::Sensors,
        Topic::Scene,
        Topic::Log,
    ];

    /// The MCAP topic name, e.g. `/rispa/command`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Reference => "/rispa/reference",
            Self::Command => "/rispa/command",
            Self::State => "/rispa/state",
            Self::Truth => "/rispa/truth",
            Self::Sensors => "/rispa/sensors",
            Self::Scene => "/rispa/scene",
            Self::Log => "/rispa/log",
        }
    }

    /// The schema name registered for the topic, e.g. `rispa.Command`.
    pub fn schema_name(self) -> &'static str {
        match self {
            Self::Reference => "rispa.Reference",
            Self::Command => "rispa.Command",
            Self::State | Self::Truth => "rispa.State",
            Self::Sensors => "rispa.Sensors",
            Self::Scene => "foxglove.SceneUpdate",
            Self::Log => "foxglove.Log",
        }
    }

    /// The topic of an MCAP topic name, if it is one of ours.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|topic| topic.name() == name)
    }

    /// Index into arrays of per-topic data.
    pub(crate) fn index(self) -> usize {
        self as usize
    }
}

/// Checks array lengths against the file's SPA count and values for finiteness.
///
/// The first array seen fixes `n` for the whole file.
pub(crate) struct Checker<'a> {
    pub(crate) topic: &'static str,
    pub(crate) n_spas: &'a mut Option<usize>,
}

impl Checker<'_> {
    /// Fails unless `len` matches the SPA count (which the first call sets).
    pub(crate) fn len(&mut self, field: &str, len: usize) -> Result<()> {
        match *self.n_spas {
            None if len == 0 => Err(Error::InvalidInput {
                what: format!("{} {field}", self.topic),
                why: "a ring has at least one SPA".into(),
            }),
            None => {
                *self.n_spas = Some(len);
                Ok(())
            }
            Some(n) if n == len => Ok(()),
            Some(n) => Err(Error::DimensionMismatch {
                what: format!("{} {field}", self.topic),
                expected: n,
                got: len,
            }),
        }
    }

    /// Fails unless `values` has the SPA count and holds only finite numbers.
    pub(crate) fn finite(&mut self, field: &str, values: &[f64]) -> Result<()> {
        self.len(field, values.len())?;
        match values.iter().position(|value| !value.is_finite()) {
            None => Ok(()),
            Some(index) => Err(Error::NotFinite {
                what: format!("{} {field}", self.topic),
                index,
                value: values[index],
            }),
        }
    }
}

/// A message body that can be checked before it is written.
pub(crate) trait Body: Serialize {
    /// Checks lengths and values (see [`Checker`]).
    fn check(&self, checker: &mut Checker<'_>) -> Result<()>;
}

impl Body for Reference {
    fn check(&self, checker: &mut Checker<'_>) -> Result<()> {
        checker.finite("occlusion", &self.occlusion)?;
        checker.finite("displacement_mm", &self.displacement_mm)
    }
}

impl Body for Command {
    fn check(&self, checker: &mut Checker<'_>) -> Result<()> {
        checker.finite("pressure_kpa", &self.pressure_kpa)
    }
}

impl Body for State {
    fn check(&self, checker: &mut Checker<'_>) -> Result<()> {
        checker.finite("occlusion", &self.occlusion)?;
        checker.finite("displacement_mm", &self.displacement_mm)?;
        checker.finite("velocity_mm_s", &self.velocity_mm_s)?;
        checker.finite("pressure_kpa", &self.pressure_kpa)?;
        checker.len("clamped", self.clamped.len())
    }
}

impl Body for Sensors {
    fn check(&self, checker: &mut Checker<'_>) -> Result<()> {
        checker.len("counts", self.counts.len())?;
        checker.finite("occlusion", &self.occlusion)?;
        checker.finite("pressure_kpa", &self.pressure_kpa)?;
        match &self.valid {
            Some(valid) => checker.len("valid", valid.len()),
            None => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timestamp_splits_and_joins_nanoseconds() {
        let stamp = Timestamp::from_nanos(1_700_000_000_123_456_789);
        assert_eq!(stamp.sec, 1_700_000_000);
        assert_eq!(stamp.nsec, 123_456_789);
        assert_eq!(stamp.to_nanos(), 1_700_000_000_123_456_789);
        let huge = Timestamp {
            sec: u64::MAX,
            nsec: 1,
        };
        assert_eq!(huge.to_nanos(), u64::MAX);
    }

    #[test]
    fn stamped_json_is_flat_and_repeat_is_optional() {
        let message = Stamped {
            timestamp: Timestamp { sec: 3, nsec: 5 },
            data: Command {
                pressure_kpa: vec![1.5, -80.0],
                repeat: None,
                phase: None,
            },
        };
        let json = serde_json::to_value(&message).unwrap();
        assert_eq!(
            json,
            serde_json::json!({"timestamp": {"sec": 3, "nsec": 5}, "pressure_kpa": [1.5, -80.0]})
        );
        let with_repeat = Stamped {
            data: Command {
                repeat: Some(7),
                phase: None,
                ..message.data.clone()
            },
            ..message.clone()
        };
        let json = serde_json::to_string(&with_repeat).unwrap();
        assert!(json.contains("\"repeat\":7"), "{json}");
        let back: Stamped<Command> = serde_json::from_str(&json).unwrap();
        assert_eq!(back, with_repeat);
    }

    #[test]
    fn checker_fixes_n_then_rejects_other_lengths_and_nan() {
        let mut n = None;
        let mut checker = Checker {
            topic: "/rispa/command",
            n_spas: &mut n,
        };
        checker.finite("pressure_kpa", &[1.0, 2.0]).unwrap();
        let err = checker.finite("pressure_kpa", &[1.0]).unwrap_err();
        assert!(matches!(
            err,
            Error::DimensionMismatch {
                expected: 2,
                got: 1,
                ..
            }
        ));
        let err = checker
            .finite("pressure_kpa", &[1.0, f64::NAN])
            .unwrap_err();
        assert!(matches!(err, Error::NotFinite { index: 1, .. }), "{err}");
        assert_eq!(n, Some(2));
        let mut empty = None;
        let mut checker = Checker {
            topic: "/rispa/command",
            n_spas: &mut empty,
        };
        assert!(checker.len("pressure_kpa", 0).is_err());
    }

    #[test]
    fn topics_round_trip_their_names() {
        for topic in Topic::ALL {
            assert_eq!(Topic::from_name(topic.name()), Some(topic));
            assert_eq!(Topic::ALL[topic.index()], topic);
        }
        assert_eq!(Topic::from_name("/camera"), None);
        assert_eq!(StateTopic::Truth.topic().schema_name(), "rispa.State");
    }
}
