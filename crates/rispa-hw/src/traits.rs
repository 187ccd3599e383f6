//! The hardware traits: a pressure channel, a range sensor and a rig of n channels.
//!
//! Everything is SI: pressures are gauge pressures in pascals (`pressure_pa`),
//! sensor readings are raw, unitless counts. The valve range is *not* checked
//! here: it is enforced in one place, [`SafeRig`](crate::SafeRig), which every
//! caller that moves valves should go through.

use crate::error::{Error, Result};

pub use rispa_core::identity::RigIdentity;

/// The simulated ground truth of one SPA of a simulated rig (SI units).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SpaTruth {
    /// Radial inward displacement of the tip (m).
    pub displacement_m: f64,
    /// Radial inward velocity of the tip (m/s).
    pub velocity_m_per_s: f64,
    /// Occlusion ratio $q / R_0$.
    pub occlusion: f64,
    /// Gauge pressure inside the SPA (Pa).
    pub pressure_pa: f64,
}

/// The ground truth of a simulated rig at one instant.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PlantTruth {
    /// Simulated time since the rig was created (s).
    pub time_secs: f64,
    /// One entry per channel.
    pub spas: Vec<SpaTruth>,
}

/// How a rig's valves follow their set-points, as the fault monitor expects
/// them to: a first-order lag, never faster than a slew rate.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ValveDynamics {
    /// Set-point → pressure time constant (s).
    pub time_constant_secs: f64,
    /// Fastest pressure change (Pa/s); 0 for no limit.
    pub slew_pa_per_s: f64,
    /// Venting: `None` through the valve itself (its set-point at 0 Pa, its
    /// lag and slew); `Some(τ)` through a separate dump path that reaches
    /// 0 Pa with this time constant (s) and no slew limit.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vent_time_constant_secs: Option<f64>,
}

impl Default for ValveDynamics {
    /// [`rispa_core::defaults::VALVE_TIME_CONSTANT_SECS`], no slew limit,
    /// venting through the valve.
    fn default() -> Self {
        Self {
            time_constant_secs: rispa_core::defaults::VALVE_TIME_CONSTANT_SECS,
            slew_pa_per_s: 0.0,
            vent_time_constant_secs: None,
        }
    }
}

impl ValveDynamics {
    /// The pressure one step of `period_secs` after `pressure_pa` towards `set_point_pa`.
    /// (The lag and the slew limit solved exactly: [`rispa_core::valve::slewed_lag`].)
    pub fn step_pa(&self, pressure_pa: f64, set_point_pa: f64, period_secs: f64) -> f64 {
        rispa_core::valve::slewed_lag(
            pressure_pa,
            set_point_pa,
            self.time_constant_secs,
            self.slew_pa_per_s,
            period_secs,
        )
    }

    /// The pressure one step of `period_secs` after `pressure_pa` while venting.
    pub fn vent_step_pa(&self, pressure_pa: f64, period_secs: f64) -> f64 {
        match self.vent_time_constant_secs {
            Some(tau) => pressure_pa * (-period_secs / tau).exp(),
            None => self.step_pa(pressure_pa, 0.0, period_secs),
        }
    }

    /// Why a time constant outside (0, 60] s or a slew rate that is negative
    /// or not finite is refused, naming `what` (e.g. `valve`); `None` if
    /// neither is.
    pub fn refusal(&self, what: &str) -> Option<String> {
        if !(self.time_constant_secs > 0.0 && self.time_constant_secs <= 60.0) {
            return Some(format!(
                "{what} time constant = {} s is not allowed: give 0 < τ ≤ 60 s",
                self.time_constant_secs
            ));
        }
        if let Some(tau) = self.vent_time_constant_secs {
            if !(tau > 0.0 && tau <= 60.0) {
                return Some(format!(
                    "{what} vent time constant = {tau} s is not allowed: give 0 < τ ≤ 60 s"
                ));
            }
        }
        if !(self.slew_pa_per_s >= 0.0 && self.slew_pa_per_s.is_finite()) {
            return Some(format!(
                "{what} slew = {} Pa/s is not allowed: give ≥ 0 (0 for no limit)",
                self.slew_pa_per_s
            ));
        }
        None
    }
}

/// One proportional valve: a gauge-pressure set-point and its measured feedback.
pub trait PressureChannel {
    /// Sets the gauge-pressure set-point (Pa).
    ///
    /// # Errors
    /// When the set-point cannot be sent (bus error, a value the actuator
    /// cannot express, ...).
    fn set_pressure_pa(&mut self, pressure_pa: f64) -> Result<()>;

    /// Reads the measured gauge pressure (Pa).
    ///
    /// # Errors
    /// When the feedback cannot be read.
    fn read_pressure_pa(&mut self) -> Result<f64>;
}

/// One range sensor that reports raw counts (e.g. a VCNL4010's 16-bit proximity value).
///
/// Counts are unitless and grow as the target comes closer; the map from
/// counts to occlusion is the calibration's business.
pub trait RangeSensor {
    /// Takes one measurement and returns its raw counts.
    ///
    /// # Errors
    /// When the sensor does not answer or the measurement does not finish.
    fn read_counts(&mut self) -> Result<u32>;
}

/// One sample of a whole rig: valve feedback and raw sensor counts, per channel.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RigReading {
    /// Measured gauge pressure per channel (Pa).
    pub pressure_pa: Vec<f64>,
    /// Raw range-sensor counts per channel; `None` where the sensor did not answer.
    pub counts: Vec<Option<u32>>,
}

/// A rig of `n` channels, each a valve driving one SPA and a range sensor watching it.
///
/// Implementations: [`I2cRig`](crate::I2cRig) on real hardware, a mock rig
/// simulating the plant, and [`SafeRig`](crate::SafeRig), the wrapper that
/// enforces the valve range and vents on every exit path.
pub trait Rig {
    /// The number of channels (SPAs).
    fn n_channels(&self) -> usize;

    /// Sends one pressure set-point per channel (Pa).
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] when
    /// `pressures_pa.len() != n_channels()`, else whatever the hardware reports.
    fn command_all(&mut self, pressures_pa: &[f64]) -> Result<()>;

    /// Reads every channel's valve feedback and range sensor.
    ///
    /// A sensor that does not answer gives `None` in
    /// [`RigReading::counts`], not an error.
    ///
    /// # Errors
    /// When the valve feedback cannot be read.
    fn read_all(&mut self) -> Result<RigReading>;

    /// Reads every channel's valve feedback alone (Pa): what the check after
    /// a vent falls back to when [`Rig::read_all`] fails, so that a range
    /// sensor that fails does not hide whether the valves came down. The
    /// default reads everything; a rig that can read its feedback alone
    /// should.
    ///
    /// # Errors
    /// When the valve feedback cannot be read.
    fn read_feedback(&mut self) -> Result<Vec<f64>> {
        self.read_all().map(|reading| reading.pressure_pa)
    }

    /// Sets every channel to 0 Pa gauge (vent).
    ///
    /// Implementations must try every channel even when one fails, and then
    /// report the first failure.
    ///
    /// # Errors
    /// When at least one channel could not be vented.
    fn vent_all(&mut self) -> Result<()>;

    /// Who this rig is; calibrations and recordings carry it.
    fn identity(&self) -> RigIdentity {
        RigIdentity::unknown(self.n_channels())
    }

    /// Whether the rig is a simulation whose time advances with each read
    /// (so that it may run faster than real time); `false` for hardware.
    fn simulated(&self) -> bool {
        false
    }

    /// How its valves follow their set-points: what the fault monitor of
    /// every loop that moves them expects of the feedback. A rig that does
    /// not know says [`ValveDynamics::default`].
    fn valve_dynamics(&self) -> ValveDynamics {
        ValveDynamics::default()
    }

    /// The simulated ground truth after the last read, for a simulated rig; `None` for hardware.
    fn truth(&self) -> Option<PlantTruth> {
        None
    }

    /// Notable hardware events since the last call, for the run's log: e.g.
    /// bus glitches that retries absorbed, a sensor whose samples turned invalid.
    fn take_notes(&mut self) -> Vec<String> {
        Vec::new()
    }

    /// An independent measurement of each tip's occlusion (a tracker, as the
    /// paper's electromagnetic one), for calibration; by default the
    /// simulated truth, `None` for hardware without one.
    fn reference_occlusion(&mut self) -> Option<Vec<f64>> {
        self.truth()
            .map(|t| t.spas.iter().map(|s| s.occlusion).collect())
    }
}

impl<T: PressureChannel + ?Sized> PressureChannel for &mut T {
    fn set_pressure_pa(&mut self, pressure_pa: f64) -> Result<()> {
        (**self).set_pressure_pa(pressure_pa)
    }
    fn read_pressure_pa(&mut self) -> Result<f64> {
        (**self).read_pressure_pa()
    }
}

impl<T: PressureChannel + ?Sized> PressureChannel for Box<T> {
    fn set_pressure_pa(&mut self, pressure_pa: f64) -> Result<()> {
        (**self).set_pressure_pa(pressure_pa)
    }
    fn read_pressure_pa(&mut self) -> Result<f64> {
        (**self).read_pressure_pa()
    }
}

impl<T: RangeSensor + ?Sized> RangeSensor for &mut T {
    fn read_counts(&mut self) -> Result<u32> {
        (**self).read_counts()
    }
}

impl<T: RangeSensor + ?Sized> RangeSensor for Box<T> {
    fn read_counts(&mut self) -> Result<u32> {
        (**self).read_counts()
    }
}

/// Implements [`Rig`] for a pointer to a rig, every method forwarded (the defaulted ones too).
macro_rules! forward_rig {
    ($(#[$attr:meta])* $pointer:ty) => {
        $(#[$attr])*
        impl<R: Rig + ?Sized> Rig for $pointer {
            fn n_channels(&self) -> usize {
                (**self).n_channels()
            }
            fn command_all(&mut self, pressures_pa: &[f64]) -> Result<()> {
                (**self).command_all(pressures_pa)
            }
            fn read_all(&mut self) -> Result<RigReading> {
                (**self).read_all()
            }
            fn vent_all(&mut self) -> Result<()> {
                (**self).vent_all()
            }
            fn identity(&self) -> RigIdentity {
                (**self).identity()
            }
            fn simulated(&self) -> bool {
                (**self).simulated()
            }
            fn valve_dynamics(&self) -> ValveDynamics {
                (**self).valve_dynamics()
            }
            fn truth(&self) -> Option<PlantTruth> {
                (**self).truth()
            }
            fn take_notes(&mut self) -> Vec<String> {
                (**self).take_notes()
            }
            fn reference_occlusion(&mut self) -> Option<Vec<f64>> {
                (**self).reference_occlusion()
            }
        }
    };
}

forward_rig!(&mut R);
forward_rig!(
    /// So that a CLI can pick the rig at run time: `SafeRig<Box<dyn Rig + Send>>`.
    Box<R>
);

/// That a command holds one set-point per channel of a rig of `n_channels`.
///
/// # Errors
/// [`Error::DimensionMismatch`] otherwise.
pub(crate) fn check_one_per_channel(n_channels: usize, pressures_pa: &[f64]) -> Result<()> {
    if pressures_pa.len() == n_channels {
        Ok(())
    } else {
        Err(Error::DimensionMismatch {
            what: "pressure command (one per channel)",
            expected: n_channels,
            got: pressures_pa.len(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::ValveDynamics;

    #[test]
    fn a_valve_lags_slews_and_vents_as_its_dynamics_say() {
        let valve = ValveDynamics {
            time_constant_secs: 0.2,
            slew_pa_per_s: 1e5,
            vent_time_constant_secs: Some(0.05),
        };
        // Far from the set-point the slew binds: 5 kPa per 50 ms.
        assert!((valve.step_pa(0.0, 140e3, 0.05) - 5e3).abs() < 1e-9);
        assert!((valve.step_pa(0.0, -80e3, 0.05) + 5e3).abs() < 1e-9);
        // Near it the lag does: e^(-1/4) of the gap is left.
        let near = valve.step_pa(99e3, 100e3, 0.05);
        assert!(
            (near - (100e3 - 1e3 * (-0.25f64).exp())).abs() < 1e-6,
            "{near}"
        );
        // Without a slew limit a big step is the lag alone.
        let free = ValveDynamics {
            slew_pa_per_s: 0.0,
            ..valve
        };
        assert!((free.step_pa(0.0, 100e3, 0.2) - 100e3 * (1.0 - (-1.0f64).exp())).abs() < 1e-6);
        // A dump path vents without the slew; without one the valve vents.
        assert!((valve.vent_step_pa(100e3, 0.05) - 100e3 * (-1.0f64).exp()).abs() < 1e-6);
        let through_valve = ValveDynamics {
            vent_time_constant_secs: None,
            ..valve
        };
        assert!((through_valve.vent_step_pa(100e3, 0.05) - 95e3).abs() < 1e-9);
        assert!(valve.refusal("valve").is_none());
        for bad in [
            ValveDynamics {
                time_constant_secs: 0.0,
                ..valve
            },
            ValveDynamics {
                time_constant_secs: f64::NAN,
                ..valve
            },
            ValveDynamics {
                slew_pa_per_s: -1.0,
                ..valve
            },
            ValveDynamics {
                slew_pa_per_s: f64::INFINITY,
                ..valve
            },
            ValveDynamics {
                vent_time_constant_secs: Some(0.0),
                ..valve
            },
        ] {
            let why = bad.refusal("valve").unwrap();
            assert!(
                why.starts_with("valve ") && why.contains("not allowed"),
                "{why}"
            );
        }
    }
}
