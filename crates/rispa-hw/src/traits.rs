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
