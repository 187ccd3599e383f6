//! A simulated or planned trajectory: samples at the output rate plus events.

use serde::{Deserialize, Serialize};

/// One output sample of a closed-loop simulation (SI units).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    /// Time since the start of the trajectory (s).
    pub time_secs: f64,
    /// Desired occlusion ratio per SPA (0 = relaxed, 1 = tip at the centre).
    pub reference_occlusion: Vec<f64>,
    /// Desired radial inward displacement per SPA (m).
    pub reference_displacement_m: Vec<f64>,
    /// Pressure command per SPA, after the clamp to the valve range (Pa).
    pub pressure_pa: Vec<f64>,
    /// Whether the command of each SPA was clamped at this sample.
    pub clamped: Vec<bool>,
    /// Radial inward displacement per SPA (m).
    pub displacement_m: Vec<f64>,
    /// Radial inward velocity per SPA (m/s).
    pub velocity_m_per_s: Vec<f64>,
    /// Occlusion ratio per SPA.
    pub occlusion: Vec<f64>,
}

/// What happened at an [`Event`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EventKind {
    Start,
    Stop,
    /// A command hit the valve range and was limited.
    Clamp,
    /// A clamped command came back inside the valve range.
    ClampRelease,
    Fault,
    Vent,
}

impl EventKind {
    /// Every kind, in declaration order.
    pub const ALL: [EventKind; 6] = [
        EventKind::Start,
        EventKind::Stop,
        EventKind::Clamp,
        EventKind::ClampRelease,
        EventKind::Fault,
        EventKind::Vent,
    ];

    /// The kind's name in files and logs: `start`, `stop`, `clamp`,
    /// `clamp_release`, `fault`, `vent`.
    pub fn as_str(self) -> &'static str {
        match self {
            EventKind::Start => "start",
            EventKind::Stop => "stop",
            EventKind::Clamp => "clamp",
            EventKind::ClampRelease => "clamp_release",
            EventKind::Fault => "fault",
            EventKind::Vent => "vent",
        }
    }

    /// The kind named `name` (see [`EventKind::as_str`]).
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|kind| kind.as_str() == name)
    }
}

/// Something worth a line in the log: start, stop, a clamp, a fault, a vent.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Event {
    /// Time since the start of the trajectory (s).
    pub time_secs: f64,
    pub kind: EventKind,
    /// The SPA concerned, if one.
    pub spa: Option<usize>,
    /// One human-readable line.
    pub message: String,
}

/// A trajectory: the ring it was made for, its samples and its events.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trajectory {
    /// Relaxed lumen radius R0 (m).
    pub lumen_radius_m: f64,
    /// Angle of each SPA in the fixed frame (rad).
    pub spa_angles_rad: Vec<f64>,
    /// Output rate (Hz).
    pub rate_hz: f64,
    pub samples: Vec<Sample>,
    pub events: Vec<Event>,
}

impl Trajectory {
    /// How many times a command was clamped (clamp onsets, not samples).
    pub fn clamp_count(&self) -> usize {
        self.events
            .iter()
            .filter(|e| e.kind == EventKind::Clamp)
            .count()
    }

    /// Number of SPAs in the ring.
    pub fn n_spas(&self) -> usize {
        self.spa_angles_rad.len()
    }

    /// Duration from the first to the last sample (s).
    pub fn duration_secs(&self) -> f64 {
        match (self.samples.first(), self.samples.last()) {
            (Some(first), Some(last)) => last.time_secs - first.time_secs,
            _ => 0.0,
        }
    }
}
