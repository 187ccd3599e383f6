//! A simulated or planned trajectory: samples at the output rate plus events.

use serde::{Deserialize, Serialize};

use crate::geometry::RingGeometry;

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
    /// The controller fell back to the linear LQR gain for an SPA, or came back.
    Fallback,
}

impl EventKind {
    /// Every kind, in declaration order.
    pub const ALL: [EventKind; 7] = [
        EventKind::Start,
        EventKind::Stop,
        EventKind::Clamp,
        EventKind::ClampRelease,
        EventKind::Fault,
        EventKind::Vent,
        EventKind::Fallback,
    ];

    /// The kind's name in files and logs: `start`, `stop`, `clamp`,
    /// `clamp_release`, `fault`, `vent`, `fallback`.
    pub fn as_str(self) -> &'static str {
        match self {
            EventKind::Start => "start",
            EventKind::Stop => "stop",
            EventKind::Clamp => "clamp",
            EventKind::ClampRelease => "clamp_release",
            EventKind::Fault => "fault",
            EventKind::Vent => "vent",
            EventKind::Fallback => "fallback",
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

    /// The ring's geometry as far as the trajectory knows it (radius and SPA
    /// angles; the frame is not needed for occlusions).
    fn geometry(&self) -> Option<RingGeometry> {
        let n = self.n_spas();
        let first_angle_rad = *self.spa_angles_rad.first()?;
        let evenly_spaced = (0..n).all(|i| {
            let expected = first_angle_rad + 2.0 * std::f64::consts::PI * i as f64 / n as f64;
            (self.spa_angles_rad[i] - expected).abs() <= 1e-9
        });
        evenly_spaced.then_some(RingGeometry {
            n_spas: n,
            lumen_radius_m: self.lumen_radius_m,
            frame_inner_radius_m: self.lumen_radius_m,
            first_angle_rad,
        })
    }

    /// Lumen-area occlusion $1 - A/A_0$ of the polygon through the tips at
    /// each sample ([`RingGeometry::area_occlusion`]); NaN for fewer than three
    /// SPAs or SPAs that are not evenly spaced.
    pub fn area_occlusion(&self) -> Vec<f64> {
        let geometry = self.geometry();
        self.samples
            .iter()
            .map(|s| {
                geometry
                    .as_ref()
                    .and_then(|g| g.area_occlusion(&s.displacement_m))
                    .unwrap_or(f64::NAN)
            })
            .collect()
    }
}

/// The inverse of the median positive interval between `times_secs` (Hz):
/// repeats and gaps do not move it. 0 with no positive interval.
pub fn median_rate_hz(times_secs: &[f64]) -> f64 {
    let mut intervals_secs: Vec<f64> = times_secs
        .windows(2)
        .map(|w| w[1] - w[0])
        .filter(|dt| *dt > 0.0)
        .collect();
    if intervals_secs.is_empty() {
        return 0.0;
    }
    intervals_secs.sort_by(f64::total_cmp);
    1.0 / intervals_secs[intervals_secs.len() / 2]
}

/// The time derivative of `values` sampled at `times_secs` by central
/// differences (one-sided at the ends); zeros for fewer than two samples.
pub fn central_differences(times_secs: &[f64], values: &[f64]) -> Vec<f64> {
    let len = values.len().min(times_secs.len());
    if len < 2 {
        return vec![0.0; len];
    }
    (0..len)
        .map(|k| {
            let (a, b) = match k {
                0 => (0, 1),
                k if k + 1 == len => (k - 1, k),
                k => (k - 1, k + 1),
            };
            (values[b] - values[a]) / (times_secs[b] - times_secs[a])
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_median_rate_ignores_repeats_and_gaps() {
        let times = [0.0, 0.05, 0.10, 0.10, 0.15, 3.0, 3.05];
        assert!((median_rate_hz(&times) - 20.0).abs() < 1e-9);
        assert_eq!(median_rate_hz(&[1.0]), 0.0);
    }

    #[test]
    fn central_differences_are_exact_on_a_line_and_a_parabola_inside() {
        let times = [0.0, 0.5, 1.0, 2.0];
        let line: Vec<f64> = times.iter().map(|t| 3.0 * t + 1.0).collect();
        assert!(central_differences(&times, &line)
            .iter()
            .all(|d| (d - 3.0).abs() < 1e-12));
        let times = [0.0, 1.0, 2.0];
        let parabola: Vec<f64> = times.iter().map(|t| t * t).collect();
        assert!((central_differences(&times, &parabola)[1] - 2.0).abs() < 1e-12);
    }
}
