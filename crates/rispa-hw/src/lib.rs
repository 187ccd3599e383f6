//! Hardware for RiSPA rings: valve, sensor and rig traits, the safety layer,
//! the I2C drivers of the real rig, its simulated bus, and the mock rig.
//!
//! # The pieces
//! - **Traits** ([`PressureChannel`], [`RangeSensor`], [`Rig`]): SI inside,
//!   gauge pressures in Pa, raw sensor counts. A rig reads as a
//!   [`RigReading`]; a sensor that does not answer reads as `None`.
//! - **Safety** ([`SafeRig`], [`ValveLimits`]): the one place where the valve
//!   range (−80 … 140 kPa by default) is enforced, by rejecting a command
//!   before anything is sent, and where every exit path — normal end,
//!   error, signal, panic, drop — vents all channels to 0 kPa and logs it.
//! - **Drivers** ([`drivers`]), on embedded-hal 1.0 I2C: TCA9548A mux,
//!   VCNL4010 proximity sensor, MCP4725 DAC (valve set-point), ADS1115 ADC
//!   (valve feedback), and [`drivers::SensorOnMux`] for five sensors with one
//!   address on one bus.
//! - **The mock rig** ([`mock::MockRig`]): a seeded simulation of the plant
//!   (nonlinear unfolding bellows, spread, valve lag, inverse-square sensors
//!   with noise, faults on demand) that runs as fast as the CPU allows.
//! - **Pacing** ([`pacing`]): absolute deadlines, jitter, and the stop flag
//!   that signal handlers set; experiments on a rig (replay, the staircase)
//!   are `rispa-lab`'s.
//! - **Configuration** ([`RigConfig`], TOML) and the real rig ([`I2cRig`]) over
//!   [`SharedBus`] handles; with the `linux` feature, `linux::open_safe_rig`
//!   opens `/dev/i2c-N` buses through `linux-embedded-hal`.
//!
//! # Examples
//! ```
//! use rispa_hw::{Rig, RigReading, SafeRig, ValveLimits, VentReason, Error};
//!
//! # struct Fake(Vec<f64>);
//! # impl Rig for Fake {
//! #     fn n_channels(&self) -> usize { self.0.len() }
//! #     fn command_all(&mut self, p: &[f64]) -> rispa_hw::Result<()> { self.0 = p.to_vec(); Ok(()) }
//! #     fn read_all(&mut self) -> rispa_hw::Result<RigReading> {
//! #         Ok(RigReading { pressure_pa: self.0.clone(), counts: vec![Some(0); self.0.len()] })
//! #     }
//! #     fn vent_all(&mut self) -> rispa_hw::Result<()> { self.0.iter_mut().for_each(|p| *p = 0.0); Ok(()) }
//! # }
//! let mut rig = SafeRig::new(Fake(vec![0.0; 5]), ValveLimits::paper());
//! rig.command_all(&[80e3, 80e3, 80e3, 80e3, 140e3])?; // the paper's full closure
//! let err = rig.command_all(&[80e3, 80e3, 80e3, 80e3, 150e3]).unwrap_err();
//! assert!(matches!(err, Error::OutOfRange { channel: 4, .. }));
//! rig.vent(VentReason::Finished)?;
//! assert_eq!(rig.read_all()?.pressure_pa, vec![0.0; 5]);
//! # Ok::<(), rispa_hw::Error>(())
//! ```

pub mod bus;
pub mod config;
pub mod drivers;
pub mod error;
pub mod gpio;
pub mod i2c_rig;
pub mod linear;
#[cfg(feature = "linux")]
pub mod linux;
pub mod mock;
pub mod pacing;
pub mod realtime;
pub mod rig;
pub mod rig_check;
pub mod safety;
pub mod sim_bus;
pub mod traits;
pub mod twin;

pub use bus::{BusNotes, RetryBus, SharedBus};
pub use config::RigConfig;
pub use error::{Error, I2cOp, Part, Result};
pub use i2c_rig::{Backend, FnBackend, I2cRig, StartOptions, StartReport};
pub use linear::LinearMap;
pub use mock::{FaultKind, MockConfig, MockRig, ScheduledFault};
pub use rig::{AnyRig, RigKind, RigSpec};
pub use safety::{SafeRig, SafetyEvent, SafetyListener, ValveLimits, VentReason};
pub use traits::{
    PlantTruth, PressureChannel, RangeSensor, Rig, RigIdentity, RigReading, SpaTruth, ValveDynamics,
};
pub use twin::TwinConfig;
