//! The rig configuration file (TOML): which chip of which channel sits where,
//! on which bus segment, at which logic level.
//!
//! Units at this edge follow the project's file conventions: pressures in
//! kPa (`_kpa`), voltages in V (`_v`), currents in mA, bus speeds in Hz;
//! the rig converts to SI. Addresses may be written in hex (`0x70`). Unknown
//! keys are errors, so a typo cannot silently fall back to a default.
//!
//! # Valve topologies
//!
//! Every `[[channel]]` names its `topology`:
//!
//! - `"bipolar"`: one proportional valve covers the whole range (−80 …
//!   +140 kPa): a set-point `dac` (MCP4725) and its analog pressure output
//!   `monitor` (an ADS1115 input). Safe state: the DAC at the code of 0 kPa.
//! - `"dual-regulator"`: a vacuum regulator (e.g. SMC ITV209x, 0 … −80 kPa)
//!   and a pressure regulator (e.g. SMC ITV101x or Festo VEAA), each with
//!   its own set-point DAC (`vacuum_dac`, `pressure_dac`) and monitor input
//!   (`vacuum_monitor`, `pressure_monitor`), and a 3/2 selector valve
//!   driven by a digital output (`selector`, asserted = the SPA on the
//!   vacuum regulator). Safe state: the selector released (the SPA on the
//!   pressure regulator, which relieves to atmosphere at 0 kPa) and both
//!   set-points at their vent code.
//!
//! Either may add `spa_sensor`: the SPA's own pressure transducer on an
//! ADS1115 input, kept apart from the regulators' monitors. When it is
//! there, it is the channel's measured pressure; otherwise the monitor of
//! the valve (bipolar) or of the selected regulator (dual) is.
//!
//! ```toml
//! name = "bench-1"
//! default_bus = "/dev/i2c-1"        # every device without its own `bus`
//!
//! [[bus]]                           # optional, one per bus path
//! path = "/dev/i2c-1"
//! speed_hz = 400000                 # as set by dtparam=i2c_arm_baudrate
//! logic_v = 3.3                     # the host's I/O level
//!
//! [[mux]]                           # optional settings of a TCA9548A
//! address = 0x70
//! ports_v = 5.0                     # the downstream ports are pulled up to 5 V
//! reset = { expander = "io", pin = 7, active_low = true }
//!
//! [[expander]]                      # a GPIO expander for selectors and resets
//! name = "io"
//! part = "mcp23017"
//! address = 0x20
//! supply_v = 3.3
//!
//! [[channel]]                       # channel 0 = SPA 0
//! topology = "dual-regulator"
//! sensor = { mux = { address = 0x70, port = 0 } }
//! vacuum_dac = { address = 0x60, mux = { address = 0x70, port = 0 }, supply_v = 5.0, pressure_at_code_0_kpa = 0.0, pressure_at_code_4095_kpa = -100.0 }
//! # ... pressure_dac, vacuum_monitor, pressure_monitor, selector, spa_sensor
//! ```
//!
//! [`RigConfig::EXAMPLE_TOML`] (bipolar) and [`RigConfig::DUAL_EXAMPLE_TOML`]
//! (dual regulators) are complete five-channel examples.
//!
//! # What [`RigConfig::validate`] checks
//! Ranges and calibrations (each DAC must express the part of the valve
//! range its regulator covers, and 0 kPa); the parts each topology needs and
//! no others; address collisions (two devices with one address on one bus
//! segment, a device behind a port that collides with one on the root, two
//! parts on one ADC input, one output pin used twice); and the logic levels:
//! a device whose input-high threshold (0.7·VDD) is above its segment's
//! pull-up voltage, or whose pins do not tolerate it, is refused, e.g. a
//! 5 V ADS1115 on a Raspberry Pi's 3.3 V root bus without a declared
//! level shifter. Every message is one line naming the key.

use rispa_core::error::FileError;
use std::collections::{BTreeMap, BTreeSet};
use std::fmt;
use std::path::Path;

use rispa_core::units::{kpa_to_pa, pa_to_kpa};
use serde::{Deserialize, Serialize};

use crate::drivers::ads1115::{check_adc_address, Ads1115Settings, DataRate, FullScale};
use crate::drivers::expander::{ExpanderPart, PCF8574_POWER_UP_HIGH};
use crate::drivers::mcp4725::{check_dac_address, MCP4725_CODE_MAX};
use crate::drivers::tca9548a::{check_mux_address, TCA9548A_PORTS};
use crate::drivers::vcnl4010::{ProximityRate, Vcnl4010Settings, VCNL4010_ADDRESS};
use crate::error::{Error, Part, Result};
use crate::linear::LinearMap;
use crate::safety::ValveLimits;
use crate::traits::ValveDynamics;

/// A whole rig: its name, its buses and one [`ChannelConfig`] per SPA.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigConfig {
    /// The rig's name; recordings and calibrations carry it.
    pub name: String,
    /// The bus of every device that does not name its own (e.g. `/dev/i2c-1`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub default_bus: Option<String>,
    /// Speed, logic level, level shifter or kernel-mux port of each bus (`[[bus]]`).
    #[serde(rename = "bus", default, skip_serializing_if = "Vec::is_empty")]
    pub buses: Vec<BusConfig>,
    /// Settings of the TCA9548As (`[[mux]]`); a mux named by a device but not here gets the defaults.
    #[serde(rename = "mux", default, skip_serializing_if = "Vec::is_empty")]
    pub muxes: Vec<MuxConfig>,
    /// GPIO expanders (`[[expander]]`), named, for selectors and reset lines.
    #[serde(rename = "expander", default, skip_serializing_if = "Vec::is_empty")]
    pub expanders: Vec<ExpanderConfig>,
    /// The valve range that [`SafeRig`](crate::SafeRig) enforces.
    #[serde(default)]
    pub valve_limits: ValveLimitsConfig,
    /// How the valves follow their set-points (`[valve]`): what the fault
    /// monitor expects of the feedback.
    #[serde(default)]
    pub valve: ValveConfig,
    /// Settings shared by every VCNL4010.
    #[serde(default)]
    pub sensor_settings: SensorSettingsConfig,
    /// Retries of a failed I2C transaction.
    #[serde(default)]
    pub retry: RetryConfig,
    /// What every start checks.
    #[serde(default)]
    pub start: StartConfig,
    /// An optional hardware watchdog (Linux `/dev/watchdog`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub watchdog: Option<WatchdogConfig>,
    /// One entry per channel, in channel order (`[[channel]]` tables).
    #[serde(rename = "channel", default)]
    pub channels: Vec<ChannelConfig>,
}

/// One I2C bus (a `/dev/i2c-N`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BusConfig {
    /// The bus device, e.g. `/dev/i2c-1`.
    pub path: String,
    /// SCL frequency (Hz) the bus runs at (the kernel sets it: on a Raspberry
    /// Pi `dtparam=i2c_arm_baudrate`); used for timing estimates and by the simulator.
    #[serde(default = "default_speed_hz")]
    pub speed_hz: u32,
    /// The host's I/O level (V): 3.3 on a Raspberry Pi.
    #[serde(default = "default_logic_v")]
    pub logic_v: f64,
    /// A level shifter between the host and the root segment (e.g. `"PCA9306"`),
    /// with the devices' side at `segment_v`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub level_shifter: Option<String>,
    /// The root segment's pull-up voltage behind `level_shifter` (V).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub segment_v: Option<f64>,
    /// This bus is one port of a mux driven by the kernel (`i2c-mux-pca954x`):
    /// its parent bus, the mux address and the port.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kernel_mux: Option<KernelMuxConfig>,
}

/// A bus that the kernel's mux driver makes of one mux port.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KernelMuxConfig {
    /// The bus the mux sits on, e.g. `/dev/i2c-1`.
    pub parent: String,
    /// The mux address, 0x70 … 0x77.
    pub address: u8,
    /// The port, 0 … 7.
    pub port: u8,
}

fn default_speed_hz() -> u32 {
    100_000
}
fn default_logic_v() -> f64 {
    3.3
}
fn default_true() -> bool {
    true
}

/// Settings of one TCA9548A.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MuxConfig {
    /// Its address, 0x70 … 0x77.
    pub address: u8,
    /// Its bus, if not the default one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bus: Option<String>,
    /// The output wired to its RESET pin (asserted = in reset; the pin is active low,
    /// so give `active_low = true`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reset: Option<OutputConfig>,
    /// Read the control byte back after every select and retry (after a reset,
    /// if there is a reset line) when it is not the port asked for.
    #[serde(default = "default_true")]
    pub verify_select: bool,
    /// The pull-up voltage of the downstream ports (V); the bus's level by default.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ports_v: Option<f64>,
}

/// A GPIO expander.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExpanderConfig {
    /// The name outputs refer to.
    pub name: String,
    /// The part: `mcp23017`, `pcf8574` or `pcf8574a`.
    pub part: ExpanderPart,
    /// Its address (MCP23017 and PCF8574: 0x20 … 0x27; PCF8574A: 0x38 … 0x3F).
    pub address: u8,
    /// Its bus, if not the default one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bus: Option<String>,
    /// The mux port it sits behind; none if directly on the bus.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mux: Option<MuxPortConfig>,
    /// Its supply (V).
    pub supply_v: f64,
}

/// A digital output: a pin of an `[[expander]]`, or a Linux GPIO line.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputConfig {
    /// The expander's name.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub expander: Option<String>,
    /// The expander's pin (MCP23017: 0 … 15 = GPA0 … GPB7; PCF8574: 0 … 7).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pin: Option<u8>,
    /// A Linux GPIO chip, e.g. `/dev/gpiochip0` (feature `linux`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gpiochip: Option<String>,
    /// The line on that chip (on a Raspberry Pi: the BCM GPIO number).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub line: Option<u32>,
    /// The pin is low when the output is asserted.
    #[serde(default)]
    pub active_low: bool,
}

/// Where an output is.
#[derive(Debug, Clone, PartialEq)]
pub enum OutputLocation<'a> {
    /// A pin of the named expander.
    Expander {
        /// The `[[expander]]`.
        expander: &'a ExpanderConfig,
        /// The pin.
        pin: u8,
    },
    /// A Linux GPIO line.
    Gpio {
        /// The chip device.
        chip: &'a str,
        /// The line offset.
        line: u32,
    },
}

/// The valve range (kPa).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ValveLimitsConfig {
    /// The lowest pressure (kPa), below 0.
    pub min_kpa: f64,
    /// The highest pressure (kPa), above 0.
    pub max_kpa: f64,
}

impl Default for ValveLimitsConfig {
    /// The paper's −80 … 140 kPa.
    fn default() -> Self {
        Self {
            min_kpa: -80.0,
            max_kpa: 140.0,
        }
    }
}

/// How the valves follow their set-points (`[valve]`), from the valve's
/// data sheet or a step test: the fault monitor of every loop that moves
/// them compares the feedback with this model, so a slower valve than it
/// says is taken for a leak.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ValveConfig {
    /// Set-point → pressure time constant (s).
    pub time_constant_secs: f64,
    /// Fastest pressure change (kPa/s); 0 for no limit.
    pub slew_kpa_per_s: f64,
    /// A separate dump path's time constant (s), when venting does not go
    /// through the valve; absent: the valve vents (its lag and slew).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub vent_time_constant_secs: Option<f64>,
}

impl Default for ValveConfig {
    /// [`ValveDynamics::default`]: 30 ms, no slew limit.
    fn default() -> Self {
        let valve = ValveDynamics::default();
        Self {
            time_constant_secs: valve.time_constant_secs,
            slew_kpa_per_s: pa_to_kpa(valve.slew_pa_per_s),
            vent_time_constant_secs: valve.vent_time_constant_secs,
        }
    }
}

impl ValveConfig {
    /// The dynamics in SI.
    pub fn dynamics(&self) -> ValveDynamics {
        ValveDynamics {
            time_constant_secs: self.time_constant_secs,
            slew_pa_per_s: kpa_to_pa(self.slew_kpa_per_s),
            vent_time_constant_secs: self.vent_time_constant_secs,
        }
    }
}

/// VCNL4010 settings shared by every range sensor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorSettingsConfig {
    /// IR LED current (mA): 10 … 200 in steps of 10.
    pub led_current_ma: u16,
    /// Self-timed proximity rate (Hz), one of the chip's eight.
    pub proximity_rate_hz: f64,
    /// Pause between polls of the ready flag (µs); the number of polls follows
    /// from the measurement time (see [`Vcnl4010Settings::poll_budget`]).
    pub poll_interval_us: u32,
}

impl Default for SensorSettingsConfig {
    /// As [`Vcnl4010Settings::default`].
    fn default() -> Self {
        let s = Vcnl4010Settings::default();
        Self {
            led_current_ma: s.led_current_ma,
            proximity_rate_hz: s.proximity_rate.rate_hz(),
            poll_interval_us: s.poll_interval_us,
        }
    }
}

impl SensorSettingsConfig {
    /// The driver settings.
    ///
    /// # Errors
    /// [`Error::InvalidSetting`] for an unsupported current, rate or poll interval.
    pub fn to_settings(&self) -> Result<Vcnl4010Settings> {
        let settings = Vcnl4010Settings {
            led_current_ma: self.led_current_ma,
            proximity_rate: ProximityRate::from_hz(self.proximity_rate_hz)?,
            poll_interval_us: self.poll_interval_us,
        };
        settings.validate()?;
        Ok(settings)
    }
}

/// Retries of a failed transaction (a NACK, a lost arbitration, a bus error).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RetryConfig {
    /// Tries per transaction, the first included (1 = no retry), 1 … 10.
    pub attempts: u32,
    /// Pause before each retry (µs).
    pub backoff_us: u32,
}

impl Default for RetryConfig {
    /// Three tries, 200 µs apart: a glitch is absorbed, a missing device fails within a millisecond.
    fn default() -> Self {
        Self {
            attempts: 3,
            backoff_us: 200,
        }
    }
}

/// What every start of the rig checks.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StartConfig {
    /// Refuse to start when a DAC's EEPROM (its power-up output) does not hold
    /// its vent code (`rispa rig prepare` writes it).
    pub require_vent_eeprom: bool,
    /// After venting, wait this long (s) and check that every pressure input reads 0 kPa …
    pub self_test_settle_secs: f64,
    /// … within this tolerance (kPa); a negative value skips the self-test.
    pub self_test_tolerance_kpa: f64,
}

impl Default for StartConfig {
    /// EEPROM required, 1 s settle, 5 kPa.
    fn default() -> Self {
        Self {
            require_vent_eeprom: true,
            self_test_settle_secs: 1.0,
            self_test_tolerance_kpa: 5.0,
        }
    }
}

/// A hardware watchdog kicked on every read of the rig.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WatchdogConfig {
    /// The device, normally `/dev/watchdog`.
    pub device: String,
}

/// A TCA9548A port.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MuxPortConfig {
    /// The mux address, 0x70 … 0x77.
    pub address: u8,
    /// The port, 0 … 7.
    pub port: u8,
}

/// How a channel's valves are built.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Topology {
    /// One proportional valve for the whole range.
    Bipolar,
    /// A vacuum and a pressure regulator and a selector valve.
    DualRegulator,
}

impl fmt::Display for Topology {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Bipolar => "bipolar",
            Self::DualRegulator => "dual-regulator",
        })
    }
}

/// One channel (SPA): its range sensor and its valves.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChannelConfig {
    /// `"bipolar"` or `"dual-regulator"` (required).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub topology: Option<Topology>,
    /// The VCNL4010.
    pub sensor: SensorConfig,
    /// Bipolar: the valve's set-point DAC.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dac: Option<DacConfig>,
    /// Bipolar: the valve's pressure output (`adc` is accepted too).
    #[serde(default, alias = "adc", skip_serializing_if = "Option::is_none")]
    pub monitor: Option<AdcConfig>,
    /// Dual: the vacuum regulator's set-point DAC.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vacuum_dac: Option<DacConfig>,
    /// Dual: the vacuum regulator's monitor output.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vacuum_monitor: Option<AdcConfig>,
    /// Dual: the pressure regulator's set-point DAC.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pressure_dac: Option<DacConfig>,
    /// Dual: the pressure regulator's monitor output.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pressure_monitor: Option<AdcConfig>,
    /// Dual: the selector valve's output (asserted = the SPA on the vacuum regulator).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub selector: Option<OutputConfig>,
    /// Either: the SPA's own pressure transducer.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spa_sensor: Option<AdcConfig>,
}

/// A channel's valves, as its topology has them (see [`ChannelConfig::valve`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ValvePlan<'a> {
    /// One proportional valve.
    Bipolar {
        /// Its set-point.
        dac: &'a DacConfig,
        /// Its pressure output.
        monitor: &'a AdcConfig,
    },
    /// Two regulators and a selector.
    DualRegulator {
        /// The vacuum regulator's set-point.
        vacuum_dac: &'a DacConfig,
        /// Its monitor.
        vacuum_monitor: &'a AdcConfig,
        /// The pressure regulator's set-point.
        pressure_dac: &'a DacConfig,
        /// Its monitor.
        pressure_monitor: &'a AdcConfig,
        /// The selector valve.
        selector: &'a OutputConfig,
    },
}

/// Where the channel's VCNL4010 (fixed address 0x13) sits.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct SensorConfig {
    /// Its bus, if not the default one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bus: Option<String>,
    /// The mux port it sits behind; none if directly on the bus.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mux: Option<MuxPortConfig>,
}

/// An MCP4725 and its calibration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DacConfig {
    /// Its bus, if not the default one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bus: Option<String>,
    /// The mux port it sits behind; none if directly on the bus.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mux: Option<MuxPortConfig>,
    /// Its address, 0x60 … 0x67.
    pub address: u8,
    /// Its supply (V), 2.7 … 5.5; also its reference, so the output span.
    pub supply_v: f64,
    /// The pressure commanded by code 0 (kPa).
    pub pressure_at_code_0_kpa: f64,
    /// The pressure commanded by code 4095 (kPa).
    pub pressure_at_code_4095_kpa: f64,
}

/// An ADS1115 input and its calibration (two points of volts → kPa).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AdcConfig {
    /// Its bus, if not the default one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bus: Option<String>,
    /// The mux port it sits behind; none if directly on the bus.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mux: Option<MuxPortConfig>,
    /// Its address, 0x48 … 0x4B; several parts may share one ADC on different inputs.
    pub address: u8,
    /// The single-ended input, 0 … 3.
    pub input: u8,
    /// Its supply (V), 2.0 … 5.5; no input may go above it.
    pub supply_v: f64,
    /// The PGA full scale (V): 6.144, 4.096, 2.048, 1.024, 0.512 or 0.256.
    #[serde(default = "default_full_scale_v")]
    pub full_scale_v: f64,
    /// The data rate (samples/s): 8, 16, 32, 64, 128, 250, 475 or 860; the
    /// conversion wait and the poll budget follow from it.
    #[serde(default = "default_data_rate_sps")]
    pub data_rate_sps: u32,
    /// Pause between polls of the OS bit (µs).
    #[serde(default = "default_adc_poll_interval_us")]
    pub poll_interval_us: u32,
    /// First calibration point: voltage at the ADC input (V) …
    pub voltage_low_v: f64,
    /// … and the pressure it means (kPa).
    pub pressure_low_kpa: f64,
    /// Second calibration point: voltage (V) …
    pub voltage_high_v: f64,
    /// … and the pressure it means (kPa).
    pub pressure_high_kpa: f64,
}

fn default_full_scale_v() -> f64 {
    FullScale::default().full_scale_v()
}
fn default_data_rate_sps() -> u32 {
    DataRate::default().rate_sps()
}
fn default_adc_poll_interval_us() -> u32 {
    Ads1115Settings::default().poll_interval_us
}

impl DacConfig {
    /// The pressure at code 0 and at code 4095 (Pa).
    pub fn calibration_pa(&self) -> (f64, f64) {
        (
            kpa_to_pa(self.pressure_at_code_0_kpa),
            kpa_to_pa(self.pressure_at_code_4095_kpa),
        )
    }

    /// Code → pressure (Pa).
    ///
    /// # Errors
    /// [`Error::InvalidSetting`] for non-finite or equal end points.
    pub fn map(&self) -> Result<LinearMap> {
        let (p0, p1) = self.calibration_pa();
        LinearMap::through(0.0, p0, f64::from(MCP4725_CODE_MAX), p1)
    }

    /// The code of 0 Pa (the vent code), if the calibration expresses it.
    pub fn vent_code(&self) -> Option<u16> {
        let code = self.map().ok()?.invert(0.0).round();
        // In 0 ..= 4095 and integral, checked here.
        (0.0..=f64::from(MCP4725_CODE_MAX))
            .contains(&code)
            .then_some(code as u16)
    }
}

impl AdcConfig {
    /// The driver settings.
    ///
    /// # Errors
    /// [`Error::InvalidSetting`] for an unsupported full scale or rate.
    pub fn to_settings(&self) -> Result<Ads1115Settings> {
        Ok(Ads1115Settings {
            full_scale: FullScale::from_volts(self.full_scale_v)?,
            data_rate: DataRate::from_sps(self.data_rate_sps)?,
            poll_interval_us: self.poll_interval_us,
        })
    }

    /// Volts → pascals.
    ///
    /// # Errors
    /// [`Error::InvalidSetting`] for non-finite or coincident points.
    pub fn calibration(&self) -> Result<LinearMap> {
        LinearMap::through(
            self.voltage_low_v,
            kpa_to_pa(self.pressure_low_kpa),
            self.voltage_high_v,
            kpa_to_pa(self.pressure_high_kpa),
        )
    }
}

impl OutputConfig {
    /// Where the output is.
    ///
    /// # Errors
    /// [`Error::Config`] unless exactly one of `expander` + `pin` or
    /// `gpiochip` + `line` is given and the expander exists.
    pub fn location<'a>(&'a self, config: &'a RigConfig) -> Result<OutputLocation<'a>> {
        match (&self.expander, self.pin, &self.gpiochip, self.line) {
            (Some(name), Some(pin), None, None) => {
                let expander = config
                    .expanders
                    .iter()
                    .find(|e| &e.name == name)
                    .ok_or_else(|| {
                        Error::config(format!(
                            "expander = \"{name}\" is not declared: add an [[expander]] with name = \"{name}\""
                        ))
                    })?;
                Ok(OutputLocation::Expander { expander, pin })
            }
            (None, None, Some(chip), Some(line)) => Ok(OutputLocation::Gpio { chip, line }),
            _ => Err(Error::config(
                "give either expander = \"NAME\" and pin = N, or gpiochip = \"/dev/gpiochipN\" and line = N",
            )),
        }
    }
}

impl ChannelConfig {
    /// The channel's topology.
    ///
    /// # Errors
    /// [`Error::Config`] when the `topology` key is missing.
    pub fn topology(&self, channel: usize) -> Result<Topology> {
        self.topology.ok_or_else(|| {
            Error::config(format!(
                "channel {channel}: missing key `topology`: give topology = \"bipolar\" (one proportional valve) or \"dual-regulator\" (vacuum and pressure regulators and a selector)"
            ))
        })
    }

    /// The channel's valves, as its topology has them.
    ///
    /// # Errors
    /// [`Error::Config`] naming the first key the topology needs and lacks, or has and must not.
    pub fn valve(&self, channel: usize) -> Result<ValvePlan<'_>> {
        let topology = self.topology(channel)?;
        let missing = |key: &str| {
            Error::config(format!(
                "channel {channel} ({topology}): missing key `{key}`"
            ))
        };
        let foreign = |key: &str| {
            Error::config(format!(
                "channel {channel} ({topology}): key `{key}` belongs to the other topology; remove it or change `topology`"
            ))
        };
        match topology {
            Topology::Bipolar => {
                for (key, present) in [
                    ("vacuum_dac", self.vacuum_dac.is_some()),
                    ("vacuum_monitor", self.vacuum_monitor.is_some()),
                    ("pressure_dac", self.pressure_dac.is_some()),
                    ("pressure_monitor", self.pressure_monitor.is_some()),
                    ("selector", self.selector.is_some()),
                ] {
                    if present {
                        return Err(foreign(key));
                    }
                }
                Ok(ValvePlan::Bipolar {
                    dac: self.dac.as_ref().ok_or_else(|| missing("dac"))?,
                    monitor: self.monitor.as_ref().ok_or_else(|| missing("monitor"))?,
                })
            }
            Topology::DualRegulator => {
                if self.dac.is_some() {
                    return Err(foreign("dac"));
                }
                if self.monitor.is_some() {
                    return Err(foreign("monitor"));
                }
                Ok(ValvePlan::DualRegulator {
                    vacuum_dac: self
                        .vacuum_dac
                        .as_ref()
                        .ok_or_else(|| missing("vacuum_dac"))?,
                    vacuum_monitor: self
                        .vacuum_monitor
                        .as_ref()
                        .ok_or_else(|| missing("vacuum_monitor"))?,
                    pressure_dac: self
                        .pressure_dac
                        .as_ref()
                        .ok_or_else(|| missing("pressure_dac"))?,
                    pressure_monitor: self
                        .pressure_monitor
                        .as_ref()
                        .ok_or_else(|| missing("pressure_monitor"))?,
                    selector: self.selector.as_ref().ok_or_else(|| missing("selector"))?,
                })
            }
        }
    }

    /// Every DAC of the channel with its part and its key.
    pub fn dacs(&self) -> Vec<(Part, &'static str, &DacConfig)> {
        let mut dacs = Vec::new();
        for (part, key, dac) in [
            (Part::ValveDac, "dac", &self.dac),
            (Part::VacuumDac, "vacuum_dac", &self.vacuum_dac),
            (Part::PressureDac, "pressure_dac", &self.pressure_dac),
        ] {
            if let Some(dac) = dac {
                dacs.push((part, key, dac));
            }
        }
        dacs
    }

    /// Every ADC input of the channel with its part and its key.
    pub fn inputs(&self) -> Vec<(Part, &'static str, &AdcConfig)> {
        let mut inputs = Vec::new();
        for (part, key, adc) in [
            (Part::FeedbackAdc, "monitor", &self.monitor),
            (Part::VacuumMonitor, "vacuum_monitor", &self.vacuum_monitor),
            (
                Part::PressureMonitor,
                "pressure_monitor",
                &self.pressure_monitor,
            ),
            (Part::SpaSensor, "spa_sensor", &self.spa_sensor),
        ] {
            if let Some(adc) = adc {
                inputs.push((part, key, adc));
            }
        }
        inputs
    }
}

/// The chips a rig is made of.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize)]
pub enum Chip {
    /// TI TCA9548A 8-port I2C multiplexer.
    Tca9548a,
    /// Vishay VCNL4010 proximity sensor.
    Vcnl4010,
    /// Microchip MCP4725 12-bit DAC.
    Mcp4725,
    /// TI ADS1115 16-bit ADC.
    Ads1115,
    /// A GPIO expander.
    Expander(ExpanderPart),
}

impl Chip {
    /// The highest voltage its SDA/SCL pins tolerate at supply `supply_v` (V).
    ///
    /// From the absolute maximum ratings: TCA9548A 6 V (SCPS207); VCNL4010
    /// "I2C bus H-level range 1.7 V to 5 V" (83462); MCP4725 VDD + 0.3 V
    /// (DS22039); ADS1115 5.5 V whatever VDD (SBAS444); MCP23017 VDD + 0.6 V
    /// (DS20001952); PCF8574 VDD + 0.5 V (TI SCPS068).
    pub fn pin_max_v(self, supply_v: f64) -> f64 {
        match self {
            Self::Tca9548a => 6.0,
            Self::Vcnl4010 => 5.0,
            Self::Mcp4725 => supply_v + 0.3,
            Self::Ads1115 => 5.5,
            Self::Expander(ExpanderPart::Mcp23017) => supply_v + 0.6,
            Self::Expander(_) => supply_v + 0.5,
        }
    }

    /// The lowest voltage its SDA/SCL read as high at supply `supply_v` (V): 0.7·VDD
    /// (every part here), the VCNL4010's fixed 1.7 V H-level.
    pub fn input_high_v(self, supply_v: f64) -> f64 {
        match self {
            Self::Vcnl4010 => 1.7,
            _ => 0.7 * supply_v,
        }
    }
}

impl fmt::Display for Chip {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Tca9548a => f.write_str("TCA9548A"),
            Self::Vcnl4010 => f.write_str("VCNL4010"),
            Self::Mcp4725 => f.write_str("MCP4725"),
            Self::Ads1115 => f.write_str("ADS1115"),
            Self::Expander(part) => write!(f, "{part}"),
        }
    }
}

/// Which bus segment a device sits on: the bus itself, or behind a mux port.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Segment {
    /// Directly on the bus.
    Root,
    /// Behind port `port` of the mux at `mux`.
    Port {
        /// The mux address.
        mux: u8,
        /// The port.
        port: u8,
    },
}

/// Who a device belongs to.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub enum Owner {
    /// A part of a channel.
    Channel {
        /// The channel.
        channel: usize,
        /// The part.
        part: Part,
    },
    /// A multiplexer.
    Mux,
    /// The named expander.
    Expander(String),
}

impl fmt::Display for Owner {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Channel { channel, part } => write!(f, "channel {channel} {part}"),
            Self::Mux => f.write_str("mux"),
            Self::Expander(name) => write!(f, "expander {name}"),
        }
    }
}

/// One device of the rig and where it sits; see [`RigConfig::devices`].
#[derive(Debug, Clone, PartialEq)]
pub struct DeviceSpec {
    /// The chip.
    pub chip: Chip,
    /// Who uses it.
    pub owner: Owner,
    /// The bus device the driver opens (a kernel-mux port bus for such devices).
    pub bus: String,
    /// The software mux port in front of it, on `bus`.
    pub mux: Option<MuxPortConfig>,
    /// The physical bus it sits on (the parent of a kernel-mux port bus) …
    pub root_bus: String,
    /// … and its segment there.
    pub segment: Segment,
    /// Its 7-bit address.
    pub address: u8,
    /// Its supply (V).
    pub supply_v: f64,
    /// The ADC input it uses (ADS1115 parts).
    pub input: Option<u8>,
    /// The config key that places it, for messages (`channel 2 vacuum_dac`).
    pub key: String,
}

impl DeviceSpec {
    /// Where it is, in words: `0x62 behind mux 0x70 port 3 on /dev/i2c-1`.
    pub fn location(&self) -> String {
        format!(
            "{:#04x} {}",
            self.address,
            describe_segment(&self.root_bus, self.segment)
        )
    }
}

impl fmt::Display for DeviceSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} ({} at {})", self.owner, self.chip, self.location())
    }
}

fn describe_segment(bus: &str, segment: Segment) -> String {
    match segment {
        Segment::Root => format!("directly on {bus}"),
        Segment::Port { mux, port } => format!("behind mux {mux:#04x} port {port} on {bus}"),
    }
}

/// The supply of a VCNL4010 (V): its VDD range is 2.5 … 3.6 V (83462).
pub const VCNL4010_SUPPLY_V: f64 = 3.3;
/// The supply assumed for a TCA9548A (V), whose pass gates let each port run at its own pull-up.
pub const TCA9548A_SUPPLY_V: f64 = 3.3;

impl RigConfig {
    /// A complete five-channel bipolar example: five VCNL4010s and five
    /// MCP4725s behind ports 0 … 4 of one TCA9548A, two ADS1115s behind port 5.
    pub const EXAMPLE_TOML: &'static str = include_str!("../rig.example.toml");

    /// A complete five-channel dual-regulator example: per SPA a VCNL4010, a
    /// vacuum and a pressure MCP4725 behind its own port, four ADS1115s behind
    /// port 5 (15 inputs), an MCP23017 with the selectors and the mux reset.
    pub const DUAL_EXAMPLE_TOML: &'static str = include_str!("../rig.dual.example.toml");

    /// Parses and validates a TOML configuration.
    ///
    /// # Errors
    /// [`Error::Config`] with the parser's or the validation's message.
    ///
    /// # Examples
    /// ```
    /// use rispa_hw::RigConfig;
    /// let config = RigConfig::from_toml_str(RigConfig::EXAMPLE_TOML)?;
    /// assert_eq!(config.channels.len(), 5);
    /// # Ok::<(), rispa_hw::Error>(())
    /// ```
    pub fn from_toml_str(text: &str) -> Result<Self> {
        let config: Self = toml::from_str(text)
            .map_err(|e| Error::config(e.message().to_string() + &span_note(text, e.span())))?;
        config.validate()?;
        Ok(config)
    }

    /// Reads, parses and validates a TOML file.
    ///
    /// # Errors
    /// [`Error::Io`] or as [`RigConfig::from_toml_str`] (the message names the file).
    pub fn from_toml_file(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|error| FileError::new(path, error))?;
        Self::from_toml_str(&text).map_err(|e| match e {
            Error::Config { message } => Error::config(format!("{}: {message}", path.display())),
            other => other,
        })
    }

    /// The configuration as TOML (e.g. to attach it to a recording).
    ///
    /// # Errors
    /// [`Error::Config`] if serialization fails (it does not for a parsed config).
    pub fn to_toml_string(&self) -> Result<String> {
        toml::to_string(self).map_err(|e| Error::config(e.to_string()))
    }

    /// The number of channels.
    pub fn n_channels(&self) -> usize {
        self.channels.len()
    }

    /// The enforced valve range.
    ///
    /// # Errors
    /// [`Error::Config`] unless finite with min < 0 < max.
    pub fn valve_limits(&self) -> Result<ValveLimits> {
        ValveLimits::new(
            kpa_to_pa(self.valve_limits.min_kpa),
            kpa_to_pa(self.valve_limits.max_kpa),
        )
        .map_err(|e| Error::config(format!("valve_limits: {e}")))
    }

    /// The bus a device uses: its own, else the default one.
    ///
    /// # Errors
    /// [`Error::Config`] when neither is given or the path is empty.
    pub fn bus_of<'a>(&'a self, own: &'a Option<String>, what: &str) -> Result<&'a str> {
        match own.as_deref().or(self.default_bus.as_deref()) {
            Some(bus) if !bus.trim().is_empty() => Ok(bus),
            Some(_) => Err(Error::config(format!("{what}: empty bus path"))),
            None => Err(Error::config(format!(
                "{what}: no bus given and no default_bus"
            ))),
        }
    }

    /// The `[[bus]]` table of `path`, if there is one.
    pub fn bus_config(&self, path: &str) -> Option<&BusConfig> {
        self.buses.iter().find(|b| b.path == path)
    }

    /// The SCL frequency of `path` (Hz): its `[[bus]]` table's, else 100 kHz.
    pub fn speed_hz(&self, path: &str) -> u32 {
        self.bus_config(path)
            .map_or_else(default_speed_hz, |b| b.speed_hz)
    }

    /// One warning per DAC behind a mux that has no reset line: a mux that
    /// sticks then takes the vent of that DAC with it (the DAC keeps its
    /// set-point). A configuration whose buses do not resolve gives none
    /// (its own check says why).
    pub fn unventable_behind_a_stuck_mux(&self) -> Vec<String> {
        let mut warnings = Vec::new();
        for (i, channel) in self.channels.iter().enumerate() {
            for (_, key, dac) in channel.dacs() {
                let Some(port) = &dac.mux else { continue };
                let Ok(bus) = self.bus_of(&dac.bus, key) else {
                    continue;
                };
                let reset = self
                    .mux_config(bus, port.address)
                    .is_some_and(|m| m.reset.is_some());
                if !reset {
                    warnings.push(format!(
                        "channel {i} {key} sits behind mux {:#04x} port {}, which has no reset line: if the mux sticks, the vent cannot reach this DAC (give the [[mux]] a reset = {{ gpiochip = ..., line = ..., active_low = true }} or an expander pin; see docs/rig.md)",
                        port.address, port.port
                    ));
                }
            }
        }
        warnings
    }

    /// The `[[mux]]` settings of the mux at `address` on `bus`, if given.
    pub fn mux_config(&self, bus: &str, address: u8) -> Option<&MuxConfig> {
        self.muxes.iter().find(|m| {
            m.address == address && self.bus_of(&m.bus, "mux").ok().is_some_and(|b| b == bus)
        })
    }

    /// Every bus path a device opens, each once, in order of first use.
    ///
    /// # Errors
    /// As [`RigConfig::bus_of`].
    pub fn buses(&self) -> Result<Vec<String>> {
        let mut buses: Vec<String> = Vec::new();
        for device in self.devices()? {
            if !buses.contains(&device.bus) {
                buses.push(device.bus);
            }
        }
        Ok(buses)
    }

    /// The addresses of the software muxes used on `bus`.
    pub fn muxes_on_bus(&self, bus: &str) -> BTreeSet<u8> {
        self.devices()
            .unwrap_or_default()
            .into_iter()
            .filter(|d| d.bus == bus && d.chip == Chip::Tca9548a)
            .map(|d| d.address)
            .collect()
    }

    /// Where the physical segment of a device on `bus` behind `mux` is:
    /// (root bus, segment), looking through kernel-mux port buses.
    fn place(&self, bus: &str, mux: Option<MuxPortConfig>) -> (String, Segment) {
        if let Some(kernel) = self.bus_config(bus).and_then(|b| b.kernel_mux.as_ref()) {
            return (
                kernel.parent.clone(),
                Segment::Port {
                    mux: kernel.address,
                    port: kernel.port,
                },
            );
        }
        let segment = mux.map_or(Segment::Root, |m| Segment::Port {
            mux: m.address,
            port: m.port,
        });
        (bus.to_string(), segment)
    }

    /// Every device the rig talks to, with its bus, segment and owner: the
    /// muxes (once per bus), the expanders, and every channel's parts.
    ///
    /// # Errors
    /// [`Error::Config`] for a device without a bus.
    pub fn devices(&self) -> Result<Vec<DeviceSpec>> {
        let mut list = DeviceList {
            config: self,
            devices: Vec::new(),
            muxes: BTreeSet::new(),
        };
        for m in &self.muxes {
            let key = format!("[[mux]] {:#04x}", m.address);
            let bus = self.bus_of(&m.bus, &key)?;
            list.mux(bus, m.address, key);
        }
        for e in &self.expanders {
            list.expander(e)?;
        }
        for (i, ch) in self.channels.iter().enumerate() {
            list.channel(i, ch)?;
        }
        Ok(list.devices)
    }

    /// The pull-up voltage of a segment (V): behind a mux port, the mux's
    /// `ports_v` (else the bus level); on the root, the shifter's `segment_v`
    /// if one is declared, else the host's `logic_v`.
    fn segment_v(&self, root_bus: &str, segment: Segment) -> f64 {
        let bus = self.bus_config(root_bus);
        let root_v = bus.map_or_else(default_logic_v, |b| {
            if b.level_shifter.is_some() {
                b.segment_v.unwrap_or(b.logic_v)
            } else {
                b.logic_v
            }
        });
        match segment {
            Segment::Root => root_v,
            Segment::Port { mux, .. } => self
                .mux_config(root_bus, mux)
                .and_then(|m| m.ports_v)
                .unwrap_or(root_v),
        }
    }

    /// Checks everything that can be checked without hardware.
    ///
    /// # Errors
    /// [`Error::Config`] with a one-line message naming the key.
    pub fn validate(&self) -> Result<()> {
        let limits = self.validate_settings()?;
        self.validate_buses()?;
        self.validate_muxes_and_expanders()?;
        let mut pins: BTreeMap<String, String> = BTreeMap::new();
        for (i, ch) in self.channels.iter().enumerate() {
            self.validate_channel(i, ch, limits, &mut pins)?;
        }
        for m in &self.muxes {
            if let Some(reset) = &m.reset {
                self.validate_output(
                    reset,
                    &format!("[[mux]] {:#04x} reset", m.address),
                    &mut pins,
                )?;
            }
        }
        let devices = self.devices()?;
        self.validate_occupancy(&devices)?;
        self.validate_levels(&devices)?;
        Ok(())
    }

    /// The name, the channel count and the top-level tables; the valve range it found.
    fn validate_settings(&self) -> Result<ValveLimits> {
        if self.name.trim().is_empty() {
            return Err(Error::config("name is empty"));
        }
        if self.channels.is_empty() {
            return Err(Error::config(
                "no [[channel]] tables: a rig needs at least one channel",
            ));
        }
        let limits = self.valve_limits()?;
        if let Some(why) = self.valve.dynamics().refusal("valve") {
            return Err(Error::config(why));
        }
        self.sensor_settings
            .to_settings()
            .map_err(|e| Error::config(format!("sensor_settings: {e}")))?;
        if !(1..=10).contains(&self.retry.attempts) {
            return Err(Error::config(format!(
                "retry.attempts = {} is not allowed: give 1 … 10 tries per transaction",
                self.retry.attempts
            )));
        }
        let s = &self.start;
        if !(s.self_test_settle_secs.is_finite() && (0.0..=60.0).contains(&s.self_test_settle_secs))
        {
            return Err(Error::config(format!(
                "start.self_test_settle_secs = {} is not allowed: give 0 … 60 s",
                s.self_test_settle_secs
            )));
        }
        if !s.self_test_tolerance_kpa.is_finite() {
            return Err(Error::config(
                "start.self_test_tolerance_kpa must be finite (negative skips the self-test)",
            ));
        }
        Ok(limits)
    }

    /// Channel `i`: its valve plan, its DACs and inputs, each DAC's share of
    /// the valve range, its selector (whose pin joins `pins`).
    fn validate_channel(
        &self,
        i: usize,
        ch: &ChannelConfig,
        limits: ValveLimits,
        pins: &mut BTreeMap<String, String>,
    ) -> Result<()> {
        let plan = ch.valve(i)?;
        for (_, key, dac) in ch.dacs() {
            validate_dac(&format!("channel {i} {key}"), dac)?;
        }
        for (_, key, adc) in ch.inputs() {
            validate_adc(&format!("channel {i} {key}"), adc)?;
        }
        let covers = |key: &str, dac: &DacConfig, lo_pa: f64, hi_pa: f64| {
            check_covers(&format!("channel {i} {key}"), dac, lo_pa, hi_pa)
        };
        match plan {
            ValvePlan::Bipolar { dac, .. } => {
                covers("dac", dac, limits.min_pa(), limits.max_pa())?;
            }
            ValvePlan::DualRegulator {
                vacuum_dac,
                pressure_dac,
                selector,
                ..
            } => {
                covers("vacuum_dac", vacuum_dac, limits.min_pa(), 0.0)?;
                covers("pressure_dac", pressure_dac, 0.0, limits.max_pa())?;
                self.validate_output(selector, &format!("channel {i} selector"), pins)?;
            }
        }
        Ok(())
    }

    fn validate_buses(&self) -> Result<()> {
        let mut seen = BTreeSet::new();
        for b in &self.buses {
            let at = format!("[[bus]] {}", b.path);
            if b.path.trim().is_empty() {
                return Err(Error::config("[[bus]]: empty path"));
            }
            if !seen.insert(b.path.as_str()) {
                return Err(Error::config(format!("{at}: declared twice")));
            }
            if !(10_000..=1_000_000).contains(&b.speed_hz) {
                return Err(Error::config(format!(
                    "{at}: speed_hz = {} is not allowed: give 10000 … 1000000 (standard 100 kHz, fast 400 kHz, fast-mode plus 1 MHz)",
                    b.speed_hz
                )));
            }
            if !(b.logic_v.is_finite() && (1.6..=5.5).contains(&b.logic_v)) {
                return Err(Error::config(format!(
                    "{at}: logic_v = {} is not allowed: give 1.6 … 5.5 V",
                    b.logic_v
                )));
            }
            match (&b.level_shifter, b.segment_v) {
                (Some(_), Some(v)) if v.is_finite() && (1.6..=5.5).contains(&v) => {}
                (Some(_), Some(v)) => {
                    return Err(Error::config(format!(
                        "{at}: segment_v = {v} is not allowed: give 1.6 … 5.5 V"
                    )))
                }
                (Some(_), None) => {
                    return Err(Error::config(format!(
                        "{at}: level_shifter needs segment_v, the voltage of the devices' side"
                    )))
                }
                (None, Some(_)) => {
                    return Err(Error::config(format!(
                        "{at}: segment_v needs level_shifter, the part that shifts the levels (e.g. \"PCA9306\")"
                    )))
                }
                (None, None) => {}
            }
            if let Some(k) = &b.kernel_mux {
                check_mux_address(k.address)
                    .map_err(|e| Error::config(format!("{at} kernel_mux: {e}")))?;
                if k.port >= TCA9548A_PORTS {
                    return Err(Error::config(format!(
                        "{at}: kernel_mux.port = {} is out of range: give 0 … 7",
                        k.port
                    )));
                }
                if self
                    .bus_config(&k.parent)
                    .is_some_and(|p| p.kernel_mux.is_some())
                {
                    return Err(Error::config(format!(
                        "{at}: kernel_mux.parent {} is itself a mux port; nested muxes are not supported",
                        k.parent
                    )));
                }
            }
        }
        Ok(())
    }

    fn validate_muxes_and_expanders(&self) -> Result<()> {
        let mut seen = BTreeSet::new();
        for m in &self.muxes {
            let at = format!("[[mux]] {:#04x}", m.address);
            check_mux_address(m.address).map_err(|e| Error::config(format!("{at}: {e}")))?;
            let bus = self.bus_of(&m.bus, &at)?;
            if !seen.insert((bus, m.address)) {
                return Err(Error::config(format!("{at}: declared twice on {bus}")));
            }
            if let Some(v) = m.ports_v {
                if !(v.is_finite() && (1.6..=5.5).contains(&v)) {
                    return Err(Error::config(format!(
                        "{at}: ports_v = {v} is not allowed: give 1.6 … 5.5 V"
                    )));
                }
            }
        }
        let mut names = BTreeSet::new();
        for e in &self.expanders {
            let at = format!("[[expander]] {}", e.name);
            if e.name.trim().is_empty() {
                return Err(Error::config("[[expander]]: empty name"));
            }
            if !names.insert(e.name.as_str()) {
                return Err(Error::config(format!("{at}: name used twice")));
            }
            e.part
                .check_address(e.address)
                .map_err(|err| Error::config(format!("{at}: {}", strip_config(err))))?;
            let (lo, hi) = e.part.supply_range_v();
            supply(e.part.name(), e.supply_v, lo, hi)
                .map_err(|err| Error::config(format!("{at}: {}", strip_config(err))))?;
        }
        // A port's devices, the mux's own routes: every software mux on a
        // kernel-mux bus is refused, and so is a software mux that the kernel drives.
        for d in self.devices()? {
            if let Some(m) = d.mux {
                if m.port >= TCA9548A_PORTS {
                    return Err(Error::config(format!(
                        "{}: mux.port = {} is out of range: give 0 … 7",
                        d.key, m.port
                    )));
                }
                check_mux_address(m.address)
                    .map_err(|e| Error::config(format!("{}: {e}", d.key)))?;
                if self
                    .bus_config(&d.bus)
                    .is_some_and(|b| b.kernel_mux.is_some())
                {
                    return Err(Error::config(format!(
                        "{}: a software mux on {}, which is a kernel mux port; nested muxes are not supported",
                        d.key, d.bus
                    )));
                }
                let kernel_driven = self.buses.iter().any(|b| {
                    b.kernel_mux
                        .as_ref()
                        .is_some_and(|k| k.parent == d.bus && k.address == m.address)
                });
                if kernel_driven {
                    return Err(Error::config(format!(
                        "{}: mux {:#04x} on {} is driven by the kernel (a [[bus]] names it in kernel_mux): use that port's bus instead of `mux`",
                        d.key, m.address, d.bus
                    )));
                }
            }
        }
        Ok(())
    }

    fn validate_output(
        &self,
        output: &OutputConfig,
        at: &str,
        pins: &mut BTreeMap<String, String>,
    ) -> Result<()> {
        let location = output
            .location(self)
            .map_err(|e| Error::config(format!("{at}: {}", strip_config(e))))?;
        let id = match location {
            OutputLocation::Expander { expander, pin } => {
                let n = expander.part.pins();
                if pin >= n {
                    return Err(Error::config(format!(
                        "{at}: pin = {pin} is out of range: the {} has pins 0 … {}",
                        expander.part,
                        n - 1
                    )));
                }
                if PCF8574_POWER_UP_HIGH.contains(&expander.part) && !output.active_low {
                    return Err(Error::config(format!(
                        "{at}: a {} pin is high at power-up, so an output on it must be active_low = true (asserted = low) to start released",
                        expander.part
                    )));
                }
                format!("expander {} pin {pin}", expander.name)
            }
            OutputLocation::Gpio { chip, line } => format!("{chip} line {line}"),
        };
        if let Some(first) = pins.insert(id.clone(), at.to_string()) {
            return Err(Error::config(format!("{first} and {at} both use {id}")));
        }
        Ok(())
    }

    fn validate_occupancy(&self, devices: &[DeviceSpec]) -> Result<()> {
        let mut occupants: BTreeMap<(&str, Segment, u8), Vec<&DeviceSpec>> = BTreeMap::new();
        for d in devices {
            occupants
                .entry((d.root_bus.as_str(), d.segment, d.address))
                .or_default()
                .push(d);
        }
        for (&(bus, segment, address), list) in &occupants {
            let where_ = describe_segment(bus, segment);
            if list.iter().all(|d| d.chip == Chip::Ads1115) {
                // One ADS1115 may serve several parts, on different inputs.
                let mut inputs: BTreeMap<u8, &DeviceSpec> = BTreeMap::new();
                for d in list {
                    let input = d.input.unwrap_or_default();
                    if let Some(first) = inputs.insert(input, d) {
                        return Err(Error::config(format!(
                            "{} and {} both use input {input} of the ADS1115 at {address:#04x} {where_}",
                            first.owner, d.owner
                        )));
                    }
                }
            } else if list.len() > 1 {
                let (a, b) = (list[0], list[1]);
                let what = if a.chip == Chip::Vcnl4010 && b.chip == Chip::Vcnl4010 {
                    match segment {
                        Segment::Port { .. } => "duplicate mux port: ",
                        Segment::Root => "two VCNL4010s share a bus segment (they need a mux): ",
                    }
                } else {
                    "address collision: "
                };
                return Err(Error::config(format!(
                    "{what}{} and {} are both at {address:#04x} {where_}",
                    a.owner, b.owner
                )));
            }
        }
        // A device behind a port is on the bus whenever the port is connected,
        // so it must not share an address with a device directly on that bus.
        for (&(bus, segment, address), list) in &occupants {
            if segment == Segment::Root {
                continue;
            }
            if let Some(root) = occupants.get(&(bus, Segment::Root, address)) {
                return Err(Error::config(format!(
                    "address collision: {} at {address:#04x} {} and {} at the same address {} (the port connects them)",
                    list[0].owner,
                    describe_segment(bus, segment),
                    root[0].owner,
                    describe_segment(bus, Segment::Root),
                )));
            }
        }
        Ok(())
    }

    fn validate_levels(&self, devices: &[DeviceSpec]) -> Result<()> {
        for d in devices {
            let segment_v = self.segment_v(&d.root_bus, d.segment);
            let high_v = d.chip.input_high_v(d.supply_v);
            let max_v = d.chip.pin_max_v(d.supply_v);
            let fix = match d.segment {
                Segment::Root => format!(
                    "put it behind a mux port pulled up to its supply ([[mux]] ports_v), or declare a shifter: [[bus]] path = \"{}\", level_shifter = \"PCA9306\", segment_v = {}",
                    d.root_bus, d.supply_v
                ),
                Segment::Port { mux, .. } => {
                    format!("set [[mux]] address = {mux:#04x} ports_v to a level it reads and tolerates")
                }
            };
            if high_v > segment_v + 1e-9 {
                return Err(Error::config(format!(
                    "{d}: supply_v = {} V needs SDA/SCL high at {high_v:.2} V or more, but its segment is pulled up to {segment_v} V; {fix}",
                    d.supply_v
                )));
            }
            if segment_v > max_v + 1e-9 {
                return Err(Error::config(format!(
                    "{d}: its segment is pulled up to {segment_v} V, above the {max_v:.1} V its pins tolerate at supply_v = {} V; {fix}",
                    d.supply_v
                )));
            }
        }
        Ok(())
    }
}

/// A DAC table at `at` (`channel 2 vacuum_dac`): address, supply, calibration, vent code.
fn validate_dac(at: &str, dac: &DacConfig) -> Result<()> {
    prefixed(at, check_dac_address(dac.address))?;
    prefixed(at, supply("MCP4725", dac.supply_v, 2.7, 5.5))?;
    prefixed(at, dac.map().map(drop))?;
    if dac.vent_code().is_none() {
        return Err(Error::config(format!(
            "{at}: the calibration {} … {} kPa does not express 0 kPa, so the DAC has no vent code",
            dac.pressure_at_code_0_kpa, dac.pressure_at_code_4095_kpa
        )));
    }
    Ok(())
}

/// An input table at `at`: address, input, supply, settings, calibration, voltages.
fn validate_adc(at: &str, adc: &AdcConfig) -> Result<()> {
    prefixed(at, check_adc_address(adc.address))?;
    prefixed(
        at,
        crate::drivers::AdcInput::from_index(adc.input).map(drop),
    )?;
    prefixed(at, supply("ADS1115", adc.supply_v, 2.0, 5.5))?;
    prefixed(at, adc.to_settings().map(drop))?;
    prefixed(at, adc.calibration().map(drop))?;
    let top = adc.voltage_low_v.max(adc.voltage_high_v);
    let bottom = adc.voltage_low_v.min(adc.voltage_high_v);
    if bottom < 0.0 || top > adc.full_scale_v || top > adc.supply_v + 0.3 {
        return Err(Error::config(format!(
            "{at}: calibration voltages {bottom} … {top} V must lie within 0 V and both the full scale ({} V) and the supply + 0.3 V ({} V): add a divider or change full_scale_v",
            adc.full_scale_v,
            adc.supply_v + 0.3
        )));
    }
    Ok(())
}

/// That the DAC at `at` expresses its share of the valve range, `lo_pa` … `hi_pa`.
fn check_covers(at: &str, dac: &DacConfig, lo_pa: f64, hi_pa: f64) -> Result<()> {
    let (p0, p1) = dac.calibration_pa();
    let (a, b) = (p0.min(p1), p0.max(p1));
    if lo_pa < a || hi_pa > b {
        return Err(Error::config(format!(
            "{at}: the calibration spans {} … {} kPa, which does not cover {} … {} kPa of the valve range; fix the calibration or narrow valve_limits",
            pa_to_kpa(a),
            pa_to_kpa(b),
            pa_to_kpa(lo_pa),
            pa_to_kpa(hi_pa)
        )));
    }
    Ok(())
}

/// `result`, its error as a config error prefixed with `at`.
fn prefixed(at: &str, result: Result<()>) -> Result<()> {
    result.map_err(|e| Error::config(format!("{at}: {}", strip_config(e))))
}

/// Where a table puts a device: its bus, mux port, address, supply (V) and ADC input.
struct Seat<'a> {
    bus: &'a str,
    mux: Option<MuxPortConfig>,
    address: u8,
    supply_v: f64,
    input: Option<u8>,
}

/// The devices of a configuration as [`RigConfig::devices`] lists them, each mux once per bus.
struct DeviceList<'a> {
    config: &'a RigConfig,
    devices: Vec<DeviceSpec>,
    muxes: BTreeSet<(String, u8)>,
}

impl DeviceList<'_> {
    /// The mux at `address` on `bus`, unless it is listed already.
    fn mux(&mut self, bus: &str, address: u8, key: String) {
        if self.muxes.insert((bus.to_string(), address)) {
            let (root_bus, segment) = self.config.place(bus, None);
            self.devices.push(DeviceSpec {
                chip: Chip::Tca9548a,
                owner: Owner::Mux,
                bus: bus.to_string(),
                mux: None,
                root_bus,
                segment,
                address,
                supply_v: TCA9548A_SUPPLY_V,
                input: None,
                key,
            });
        }
    }

    /// A device, after the mux in front of it (if it is new).
    fn push(&mut self, chip: Chip, owner: Owner, seat: Seat<'_>, key: String) {
        if let Some(m) = seat.mux {
            self.mux(seat.bus, m.address, format!("{key}.mux"));
        }
        let (root_bus, segment) = self.config.place(seat.bus, seat.mux);
        self.devices.push(DeviceSpec {
            chip,
            owner,
            bus: seat.bus.to_string(),
            mux: seat.mux,
            root_bus,
            segment,
            address: seat.address,
            supply_v: seat.supply_v,
            input: seat.input,
            key,
        });
    }

    /// An `[[expander]]`.
    fn expander(&mut self, e: &ExpanderConfig) -> Result<()> {
        let key = format!("[[expander]] {}", e.name);
        let bus = self.config.bus_of(&e.bus, &key)?;
        let seat = Seat {
            bus,
            mux: e.mux,
            address: e.address,
            supply_v: e.supply_v,
            input: None,
        };
        self.push(
            Chip::Expander(e.part),
            Owner::Expander(e.name.clone()),
            seat,
            key,
        );
        Ok(())
    }

    /// Channel `i`'s parts: its range sensor, its DACs, its inputs.
    fn channel(&mut self, i: usize, ch: &ChannelConfig) -> Result<()> {
        let config = self.config;
        let key = format!("channel {i} sensor");
        let seat = Seat {
            bus: config.bus_of(&ch.sensor.bus, &key)?,
            mux: ch.sensor.mux,
            address: VCNL4010_ADDRESS,
            supply_v: VCNL4010_SUPPLY_V,
            input: None,
        };
        let part = Part::RangeSensor;
        self.push(
            Chip::Vcnl4010,
            Owner::Channel { channel: i, part },
            seat,
            key,
        );
        for (part, name, dac) in ch.dacs() {
            let key = format!("channel {i} {name}");
            let seat = Seat {
                bus: config.bus_of(&dac.bus, &key)?,
                mux: dac.mux,
                address: dac.address,
                supply_v: dac.supply_v,
                input: None,
            };
            self.push(
                Chip::Mcp4725,
                Owner::Channel { channel: i, part },
                seat,
                key,
            );
        }
        for (part, name, adc) in ch.inputs() {
            let key = format!("channel {i} {name}");
            let seat = Seat {
                bus: config.bus_of(&adc.bus, &key)?,
                mux: adc.mux,
                address: adc.address,
                supply_v: adc.supply_v,
                input: Some(adc.input),
            };
            self.push(
                Chip::Ads1115,
                Owner::Channel { channel: i, part },
                seat,
                key,
            );
        }
        Ok(())
    }
}

/// The message of a config error without its "rig configuration: " prefix.
fn strip_config(e: Error) -> String {
    match e {
        Error::Config { message } => message,
        other => other.to_string(),
    }
}

fn supply(part: &'static str, supply_v: f64, lo: f64, hi: f64) -> Result<()> {
    if supply_v.is_finite() && (lo..=hi).contains(&supply_v) {
        Ok(())
    } else {
        Err(Error::config(format!(
            "supply_v = {supply_v} V is outside the {part}'s {lo} … {hi} V"
        )))
    }
}

/// " (line L, column C)" for a parser error's span.
pub(crate) fn span_note(text: &str, span: Option<std::ops::Range<usize>>) -> String {
    let Some(span) = span else {
        return String::new();
    };
    let Some(before) = text.get(..span.start) else {
        return String::new();
    };
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    format!(" (line {line}, column {column})")
}
