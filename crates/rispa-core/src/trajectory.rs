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
    Clamp,
    Fault,
    Vent,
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
