//! The rig configuration file (TOML): which chip of which channel sits where.
//!
//! Units at this edge follow the project's file conventions: pressures in
//! kPa (`_kpa`), voltages in V, currents in mA; the rig converts to SI.
//! Addresses may be written in hex (`0x70`). Unknown keys are errors, so a
//! typo cannot silently fall back to a default.
//!
//! ```toml
//! name = "bench-1"
//! default_bus = "/dev/i2c-1"        # used by every device without its own `bus`
//!
//! [valve_limits]                    # optional; the paper's valves by default
//! min_kpa = -80.0
//! max_kpa = 140.0
//!
//! [sensor_settings]                 # optional; shared by every VCNL4010
//! led_current_ma = 200
//!
//! [[channel]]                       # channel 0 = SPA 0; one table per channel
//! sensor = { mux = { address = 0x70, port = 0 } }
//! dac = { address = 0x62, mux = { address = 0x70, port = 0 }, pressure_at_code_0_kpa = -100.0, pressure_at_code_4095_kpa = 150.0 }
//! adc = { address = 0x48, input = 0, voltage_low_v = 0.0, pressure_low_kpa = -100.0, voltage_high_v = 4.0, pressure_high_kpa = 150.0 }
//! ```
//!
//! [`RigConfig::EXAMPLE_TOML`] is a complete five-channel example.
//! [`RigConfig::validate`] checks ranges, calibrations and address
//! collisions: two devices with one address on one bus segment (a
//! duplicate mux port), a device behind a mux port that collides with one
//! directly on the bus, two channels on one ADC input.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt;
use std::path::Path;

use rispa_core::units::{kpa_to_pa, pa_to_kpa};
use serde::{Deserialize, Serialize};

use crate::drivers::ads1115::{check_adc_address, Ads1115Settings, DataRate, FullScale};
use crate::drivers::mcp4725::check_dac_address;
use crate::drivers::tca9548a::{check_mux_address, check_mux_port};
use crate::drivers::vcnl4010::{ProximityRate, Vcnl4010Settings, VCNL4010_ADDRESS};
use crate::error::{Error, Part, Result};
use crate::linear::LinearMap;
use crate::safety::ValveLimits;

/// A whole rig: its name, its buses and one [`ChannelConfig`] per SPA.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigConfig {
    /// The rig's name; recordings and calibrations carry it.
    pub name: String,
    /// The bus of every device that does not name its own (e.g. `/dev/i2c-1`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub default_bus: Option<String>,
    /// The valve range that [`SafeRig`](crate::SafeRig) enforces.
    #[serde(default)]
    pub valve_limits: ValveLimitsConfig,
    /// Settings shared by every VCNL4010.
    #[serde(default)]
    pub sensor_settings: SensorSettingsConfig,
    /// One entry per channel, in channel order (`[[channel]]` tables).
    #[serde(rename = "channel", default)]
    pub channels: Vec<ChannelConfig>,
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

/// VCNL4010 settings shared by every range sensor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorSettingsConfig {
    /// IR LED current (mA): 10 … 200 in steps of 10.
    pub led_current_ma: u16,
    /// Self-timed proximity rate (Hz), one of the chip's eight.
    pub proximity_rate_hz: f64,
    /// Polls of `prox_data_rdy` before a sensor counts as not answering.
    pub max_polls: u32,
    /// Pause between polls (µs).
    pub poll_interval_us: u32,
}

impl Default for SensorSettingsConfig {
    /// As [`Vcnl4010Settings::default`].
    fn default() -> Self {
        let s = Vcnl4010Settings::default();
        Self {
            led_current_ma: s.led_current_ma,
            proximity_rate_hz: s.proximity_rate.rate_hz(),
            max_polls: s.max_polls,
            poll_interval_us: s.poll_interval_us,
        }
    }
}

impl SensorSettingsConfig {
    /// The driver settings.
    ///
    /// # Errors
    /// [`Error::InvalidSetting`] for an unsupported current, rate or poll count.
    pub fn to_settings(&self) -> Result<Vcnl4010Settings> {
        let settings = Vcnl4010Settings {
            led_current_ma: self.led_current_ma,
            proximity_rate: ProximityRate::from_hz(self.proximity_rate_hz)?,
            max_polls: self.max_polls,
            poll_interval_us: self.poll_interval_us,
        };
        settings.validate()?;
        Ok(settings)
    }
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

/// One channel: its range sensor, its valve DAC and its feedback ADC input.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChannelConfig {
    /// The VCNL4010.
    pub sensor: SensorConfig,
    /// The MCP4725.
    pub dac: DacConfig,
    /// The ADS1115 input.
    pub adc: AdcConfig,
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

/// The channel's MCP4725 and its calibration.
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
    /// The valve pressure commanded by code 0 (kPa).
    pub pressure_at_code_0_kpa: f64,
    /// The valve pressure commanded by code 4095 (kPa).
    pub pressure_at_code_4095_kpa: f64,
}

/// The channel's ADS1115 input and its calibration (two points of volts → kPa).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AdcConfig {
    /// Its bus, if not the default one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bus: Option<String>,
    /// The mux port it sits behind; none if directly on the bus.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mux: Option<MuxPortConfig>,
    /// Its address, 0x48 … 0x4B; several channels may share one ADC on different inputs.
    pub address: u8,
    /// The single-ended input, 0 … 3.
    pub input: u8,
    /// The PGA full scale (V): 6.144, 4.096, 2.048, 1.024, 0.512 or 0.256.
    #[serde(default = "default_full_scale_v")]
    pub full_scale_v: f64,
    /// The data rate (samples/s): 8, 16, 32, 64, 128, 250, 475 or 860.
    #[serde(default = "default_data_rate_sps")]
    pub data_rate_sps: u32,
    /// Polls of the OS bit after the conversion wait.
    #[serde(default = "default_adc_max_polls")]
    pub max_polls: u32,
    /// Pause between polls (µs).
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
fn default_adc_max_polls() -> u32 {
    Ads1115Settings::default().max_polls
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
}

impl AdcConfig {
    /// The driver settings.
    ///
    /// # Errors
    /// [`Error::InvalidSetting`] for an unsupported full scale, rate or poll count.
    pub fn to_settings(&self) -> Result<Ads1115Settings> {
        if self.max_polls == 0 {
            return Err(Error::InvalidSetting {
                what: "ADS1115 max_polls",
                value: "0".into(),
                allowed: "at least 1",
            });
        }
        Ok(Ads1115Settings {
            full_scale: FullScale::from_volts(self.full_scale_v)?,
            data_rate: DataRate::from_sps(self.data_rate_sps)?,
            max_polls: self.max_polls,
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

/// Which bus segment a device sits on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Segment {
    Root,
    Port { mux: u8, port: u8 },
}

#[derive(Debug, Clone, Copy)]
struct Occupant {
    channel: usize,
    part: Part,
    input: Option<u8>,
}

impl fmt::Display for Occupant {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "channel {} {}", self.channel, self.part)
    }
}

fn describe_segment(bus: &str, segment: Segment) -> String {
    match segment {
        Segment::Root => format!("directly on {bus}"),
        Segment::Port { mux, port } => format!("behind mux {mux:#04x} port {port} on {bus}"),
    }
}

impl RigConfig {
    /// A complete five-channel example: five VCNL4010s and five MCP4725s (0x62)
    /// behind ports 0 … 4 of one TCA9548A, two ADS1115s directly on the bus.
    pub const EXAMPLE_TOML: &'static str = include_str!("../rig.example.toml");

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
        let text = std::fs::read_to_string(path).map_err(|error| Error::io(path, error))?;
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

    /// Every bus path used, each once, in order of first use.
    ///
    /// # Errors
    /// As [`RigConfig::bus_of`].
    pub fn buses(&self) -> Result<Vec<&str>> {
        let mut buses: Vec<&str> = Vec::new();
        for (i, ch) in self.channels.iter().enumerate() {
            for (own, part) in [
                (&ch.sensor.bus, Part::RangeSensor),
                (&ch.dac.bus, Part::ValveDac),
                (&ch.adc.bus, Part::FeedbackAdc),
            ] {
                let bus = self.bus_of(own, &format!("channel {i} {part}"))?;
                if !buses.contains(&bus) {
                    buses.push(bus);
                }
            }
        }
        Ok(buses)
    }

    /// The addresses of the muxes used on `bus`.
    pub fn muxes_on_bus(&self, bus: &str) -> BTreeSet<u8> {
        let mut muxes = BTreeSet::new();
        for ch in &self.channels {
            for (own, mux) in [
                (&ch.sensor.bus, &ch.sensor.mux),
                (&ch.dac.bus, &ch.dac.mux),
                (&ch.adc.bus, &ch.adc.mux),
            ] {
                if let Some(mux) = mux {
                    if own.as_deref().or(self.default_bus.as_deref()) == Some(bus) {
                        muxes.insert(mux.address);
                    }
                }
            }
        }
        muxes
    }

    /// Checks everything that can be checked without hardware.
    ///
    /// # Errors
    /// [`Error::Config`] with a one-line message naming the channel and part.
    pub fn validate(&self) -> Result<()> {
        if self.name.trim().is_empty() {
            return Err(Error::config("name is empty"));
        }
        if self.channels.is_empty() {
            return Err(Error::config(
                "no [[channel]] tables: a rig needs at least one channel",
            ));
        }
        let limits = self.valve_limits()?;
        self.sensor_settings
            .to_settings()
            .map_err(|e| Error::config(format!("sensor_settings: {e}")))?;

        let mut occupants: BTreeMap<(&str, Segment, u8), Vec<Occupant>> = BTreeMap::new();
        for (i, ch) in self.channels.iter().enumerate() {
            let at = |part: Part| format!("channel {i} {part}");
            let check = |part: Part, r: Result<()>| {
                r.map_err(|e| Error::config(format!("{}: {e}", at(part))))
            };

            // Addresses, ports and settings.
            for (part, mux) in [
                (Part::RangeSensor, &ch.sensor.mux),
                (Part::ValveDac, &ch.dac.mux),
                (Part::FeedbackAdc, &ch.adc.mux),
            ] {
                if let Some(mux) = mux {
                    check(part, check_mux_address(mux.address))?;
                    check(part, check_mux_port(mux.port))?;
                }
            }
            check(Part::ValveDac, check_dac_address(ch.dac.address))?;
            check(Part::FeedbackAdc, check_adc_address(ch.adc.address))?;
            check(
                Part::FeedbackAdc,
                crate::drivers::AdcInput::from_index(ch.adc.input).map(drop),
            )?;
            check(Part::FeedbackAdc, ch.adc.to_settings().map(drop))?;
            check(Part::FeedbackAdc, ch.adc.calibration().map(drop))?;

            // The DAC calibration must express the whole valve range (so 0 Pa too).
            let (p0, p1) = ch.dac.calibration_pa();
            check(
                Part::ValveDac,
                LinearMap::through(0.0, p0, 4095.0, p1).map(drop),
            )?;
            let (lo, hi) = (p0.min(p1), p0.max(p1));
            if limits.min_pa() < lo || limits.max_pa() > hi {
                return Err(Error::config(format!(
                    "{}: the calibration spans {} … {} kPa, which does not cover the valve range {} … {} kPa; fix the calibration or narrow valve_limits",
                    at(Part::ValveDac),
                    pa_to_kpa(lo),
                    pa_to_kpa(hi),
                    self.valve_limits.min_kpa,
                    self.valve_limits.max_kpa
                )));
            }

            // Record who sits where.
            for (part, own, mux, address, input) in [
                (
                    Part::RangeSensor,
                    &ch.sensor.bus,
                    &ch.sensor.mux,
                    VCNL4010_ADDRESS,
                    None,
                ),
                (
                    Part::ValveDac,
                    &ch.dac.bus,
                    &ch.dac.mux,
                    ch.dac.address,
                    None,
                ),
                (
                    Part::FeedbackAdc,
                    &ch.adc.bus,
                    &ch.adc.mux,
                    ch.adc.address,
                    Some(ch.adc.input),
                ),
            ] {
                let bus = self.bus_of(own, &at(part))?;
                let segment = mux.map_or(Segment::Root, |m| Segment::Port {
                    mux: m.address,
                    port: m.port,
                });
                occupants
                    .entry((bus, segment, address))
                    .or_default()
                    .push(Occupant {
                        channel: i,
                        part,
                        input,
                    });
            }
        }

        // Two devices at one address on one segment.
        for (&(bus, segment, address), list) in &occupants {
            let where_ = describe_segment(bus, segment);
            if list.iter().all(|o| o.part == Part::FeedbackAdc) {
                // One ADS1115 may serve several channels, on different inputs.
                let mut inputs: BTreeMap<u8, Occupant> = BTreeMap::new();
                for o in list {
                    let input = o.input.unwrap_or_default();
                    if let Some(first) = inputs.insert(input, *o) {
                        return Err(Error::config(format!(
                            "{first} and {o} both use input {input} of the ADS1115 at {address:#04x} {where_}"
                        )));
                    }
                }
            } else if list.len() > 1 {
                let (a, b) = (list[0], list[1]);
                let what = if a.part == Part::RangeSensor && b.part == Part::RangeSensor {
                    match segment {
                        Segment::Port { .. } => "duplicate mux port: ",
                        Segment::Root => "two VCNL4010s share a bus segment (they need a mux): ",
                    }
                } else {
                    "address collision: "
                };
                return Err(Error::config(format!(
                    "{what}{a} and {b} are both at {address:#04x} {where_}"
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
                    list[0],
                    describe_segment(bus, segment),
                    root[0],
                    describe_segment(bus, Segment::Root),
                )));
            }
        }
        Ok(())
    }
}

/// " (line L, column C)" for a parser error's span.
fn span_note(text: &str, span: Option<std::ops::Range<usize>>) -> String {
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
