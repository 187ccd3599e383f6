//! A register-level simulated I2C bus: the rig's chips as simulators
//! ([`devices`]), wired to the mock rig's plant, on a simulated clock.
//!
//! [`SimWorld`] holds every simulated chip of a [`RigConfig`] on its bus
//! segment, the TCA9548As that connect the segments, and the plant: a
//! [`MockRig`] whose physics (bellows, spread, valve lag, sensor law and
//! noise, faults) it reuses through the mock's public API ([`MockRig::advance`],
//! [`MockRig::measure_pressure_pa`], [`MockRig::measure_counts`],
//! [`Rig::command_all`]). The real drivers talk to it through [`SimBus`]
//! (an embedded-hal [`I2c`]) and [`SimDelay`]: every transaction costs its
//! bits at the bus's configured speed plus a host overhead, every delay
//! advances the clock, and the plant advances with it.
//!
//! **Two clocks.** By default nothing sleeps, so a simulated run is as fast
//! as the CPU allows, and its time is the simulated clock's alone. A run
//! paced in real time (`--speed 1`; [`SimOptions::real_time`]) must see the
//! bus take the time it takes, or its loop would never be late: from the
//! first read after the start on (the start-up checks still run in
//! simulated time), the simulated clock follows the wall clock. It never
//! runs behind it (time the host spends between transactions, or sleeping
//! for a deadline, passes for the plant and the chips too), and whatever
//! puts it ahead — a delay, a transaction's bits — is slept off on the wall
//! clock (delays at once, transactions once they add up to a millisecond).
//! An ADS1115 at 8 samples/s then costs a real 140 ms per conversion, and
//! the replay's pacing counts the overruns.
//!
//! **Analog wiring.** A DAC's code drives its channel's valve set-point
//! through the configuration's calibration (code → kPa, scaled by the DAC's
//! supply error, since its reference is its supply); a bipolar channel's
//! set-point is that valve's, a dual channel's is the selected regulator's
//! output (the selector comes from an expander pin or a GPIO line). The
//! regulators are ideal: their outputs are their set-points, and their lag
//! is the mock's valve lag between the selected regulator and the SPA. An
//! ADC input reads its signal through the inverse of its calibration: a
//! bipolar monitor and an SPA sensor read the SPA's pressure with the mock's
//! feedback noise, a regulator monitor its regulator's output. A VCNL4010
//! reads its channel's counts from the mock's sensor law.
//!
//! **Faults** ([`SimFault`]) act at the bus: NACKs (a burst of N
//! transactions, or from a time on), a missing device, another part fitted
//! (`wrong-id`: a VCNL4000's product ID, a chip at an ADS1115's address
//! whose config register keeps nothing, a 4-port mux),
//! a VCNL4010 whose ready flag is stuck at 1 (`stuck-ready`) or that never
//! finishes a measurement (`never-ready`), a VCNL4010 reset to its power-up
//! registers mid-run (`sensor-reset`: its LED current back at 20 mA, so its
//! counts fall by the ratio of the currents, the simulated counts being
//! proportional to the LED current), an ADS1115 in continuous mode from
//! power-up or from a time on (`continuous`, as another program leaves it),
//! a mux stuck on a port until reset, DAC EEPROMs that hold the factory
//! mid-scale code. The mock's own faults (dropout, stuck valve, leak) act
//! on the plant. Every form is in [`FAULT_FORMS`].

pub mod devices;

use std::collections::BTreeMap;
use std::fmt;
use std::str::FromStr;
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use embedded_hal::delay::DelayNs;
use embedded_hal::i2c::{
    ErrorKind, ErrorType, I2c, NoAcknowledgeSource, Operation, SevenBitAddress,
};

use crate::config::{
    Chip, DeviceSpec, OutputConfig, OutputLocation, Owner, RigConfig, Segment, Topology,
};
use crate::drivers::ExpanderPart;
use crate::error::{Error, Part, Result};
use crate::gpio::DigitalOutput;
use crate::i2c_rig::{Backend, I2cRig, StartOptions, StartReport};
use crate::mock::{FaultKind, MockConfig, MockRig, ScheduledFault};
use crate::traits::{PlantTruth, Rig, RigIdentity, RigReading};
use devices::{Nack, Signal, SimAds1115, SimExpander, SimMcp4725, SimTca9548a, SimVcnl4010, Wire};

/// How the simulation behaves beyond the configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct SimOptions {
    /// Faults at the bus.
    pub faults: Vec<SimFault>,
    /// Host overhead per transaction (µs), on top of the bits on the wire.
    pub transaction_overhead_us: f64,
    /// A VCNL4010's on-demand measurement (µs).
    pub vcnl_measurement_us: f64,
    /// An MCP4725's EEPROM write (ms); the datasheet says 25 typical, 50 at most.
    pub eeprom_write_ms: f64,
    /// The ADS1115s' oscillator error (+0.1 = 10 % slow, the datasheet's worst case).
    pub adc_oscillator_error: f64,
    /// Every MCP4725's supply over its nominal `supply_v` (0.95 = 5 % low).
    pub dac_supply_ratio: f64,
    /// After the start, the simulated clock follows the wall clock and
    /// delays sleep (see the [module documentation](self)): for runs paced
    /// in real time.
    pub real_time: bool,
}

impl Default for SimOptions {
    /// No faults; 20 µs per transaction; 1.5 ms per proximity measurement;
    /// 25 ms EEPROM writes; exact oscillators and supplies; simulated time only.
    fn default() -> Self {
        Self {
            faults: Vec::new(),
            transaction_overhead_us: 20.0,
            vcnl_measurement_us: 1500.0,
            eeprom_write_ms: 25.0,
            adc_oscillator_error: 0.0,
            dac_supply_ratio: 1.0,
            real_time: false,
        }
    }
}

/// Which simulated device a fault hits: `ADDR` on the root segment or
/// `MUX.PORT/ADDR` behind a port (any bus), or every DAC (`all`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FaultTarget {
    /// One device.
    Device {
        /// The mux and port in front of it, if any.
        via: Option<(u8, u8)>,
        /// Its address.
        address: u8,
    },
    /// Every device the fault applies to.
    All,
}

impl fmt::Display for FaultTarget {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Device { via: None, address } => write!(f, "{address:#04x}"),
            Self::Device {
                via: Some((mux, port)),
                address,
            } => write!(f, "{mux:#04x}.{port}/{address:#04x}"),
            Self::All => f.write_str("all"),
        }
    }
}

/// What goes wrong at the bus.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SimFaultKind {
    /// The device does not acknowledge: `Some(n)` for the next n transactions, `None` from then on.
    Nack(Option<u32>),
    /// The device is not on the bus.
    Missing,
    /// Another part fitted: a VCNL4000 for a VCNL4010 (its ID register
    /// reads 0x11), a TMP102-like sensor for an ADS1115 (its config register
    /// reads 0x60A0 and keeps nothing), a 4-port mux for a TCA9548A.
    WrongId,
    /// A VCNL4010 whose `prox_data_rdy` is stuck at 1.
    StuckReady,
    /// A VCNL4010 whose measurements never end (`prox_data_rdy` stays 0).
    NeverReady,
    /// A VCNL4010 reset to its power-up registers (a supply dip), once.
    SensorReset,
    /// An ADS1115 switched to continuous mode (at 0 s: from power-up).
    Continuous,
    /// A TCA9548A stuck on this port (ignoring writes) until reset.
    MuxStuck(u8),
    /// An MCP4725 whose EEPROM holds the factory mid-scale code 2048.
    Unprepared,
}

/// A fault at the bus, switched on at a simulated time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimFault {
    /// What.
    pub kind: SimFaultKind,
    /// Where.
    pub target: FaultTarget,
    /// When (s of simulated time).
    pub at_secs: f64,
}

/// Every bus fault's form, as `--fault` takes it.
pub const FAULT_FORMS: &str = "nack:TARGET@SECS (from then on), nack:TARGET@SECS*N (a burst of N), missing:TARGET, wrong-id:TARGET (another part: at a VCNL4010, an ADS1115 or a TCA9548A), stuck-ready:TARGET@SECS, never-ready:TARGET@SECS, sensor-reset:TARGET@SECS (a VCNL4010 back at its power-up registers), continuous:TARGET[@SECS] (an ADS1115 in continuous mode, from power-up without @), mux-stuck:MUX@SECS=PORT, unprepared:TARGET|all; TARGET is ADDR or MUX.PORT/ADDR in hex (0x70.2/0x13)";

fn parse_u8(text: &str) -> Option<u8> {
    let t = text.trim();
    match t.strip_prefix("0x").or_else(|| t.strip_prefix("0X")) {
        Some(hex) => u8::from_str_radix(hex, 16).ok(),
        None => t.parse().ok(),
    }
}

impl FromStr for FaultTarget {
    type Err = ();
    fn from_str(text: &str) -> std::result::Result<Self, ()> {
        if text.trim() == "all" {
            return Ok(Self::All);
        }
        match text.split_once('/') {
            Some((via, address)) => {
                let (mux, port) = via.split_once('.').ok_or(())?;
                Ok(Self::Device {
                    via: Some((parse_u8(mux).ok_or(())?, parse_u8(port).ok_or(())?)),
                    address: parse_u8(address).ok_or(())?,
                })
            }
            None => Ok(Self::Device {
                via: None,
                address: parse_u8(text).ok_or(())?,
            }),
        }
    }
}

impl FromStr for SimFault {
    type Err = Error;

    /// Parses one of the forms in `FAULT_FORMS` (e.g. `nack:0x70.2/0x62@1.5*3`).
    ///
    /// # Errors
    /// [`Error::InvalidSetting`] listing the forms.
    fn from_str(text: &str) -> Result<Self> {
        let bad = || Error::InvalidSetting {
            what: "bus fault",
            value: text.to_string(),
            allowed: FAULT_FORMS,
        };
        let (kind, rest) = text.trim().split_once(':').ok_or_else(bad)?;
        let (target, when) = match rest.split_once('@') {
            Some((t, w)) => (t, Some(w)),
            None => (rest, None),
        };
        let time = |w: &str| -> Result<f64> {
            let secs: f64 = w.trim().parse().map_err(|_| bad())?;
            if secs.is_finite() && secs >= 0.0 {
                Ok(secs)
            } else {
                Err(bad())
            }
        };
        let target_of = |t: &str| t.parse::<FaultTarget>().map_err(|_| bad());
        let fault = match kind.trim() {
            "nack" => {
                let w = when.ok_or_else(bad)?;
                let (w, count) = match w.split_once('*') {
                    Some((w, n)) => (w, Some(n.trim().parse::<u32>().map_err(|_| bad())?)),
                    None => (w, None),
                };
                Self {
                    kind: SimFaultKind::Nack(count),
                    target: target_of(target)?,
                    at_secs: time(w)?,
                }
            }
            "missing" | "wrong-id" | "unprepared" => {
                if when.is_some() {
                    return Err(bad());
                }
                Self {
                    kind: match kind.trim() {
                        "missing" => SimFaultKind::Missing,
                        "wrong-id" => SimFaultKind::WrongId,
                        _ => SimFaultKind::Unprepared,
                    },
                    target: target_of(target)?,
                    at_secs: 0.0,
                }
            }
            "stuck-ready" | "never-ready" | "sensor-reset" => Self {
                kind: match kind.trim() {
                    "stuck-ready" => SimFaultKind::StuckReady,
                    "never-ready" => SimFaultKind::NeverReady,
                    _ => SimFaultKind::SensorReset,
                },
                target: target_of(target)?,
                at_secs: time(when.ok_or_else(bad)?)?,
            },
            "continuous" => Self {
                kind: SimFaultKind::Continuous,
                target: target_of(target)?,
                at_secs: when.map_or(Ok(0.0), time)?,
            },
            "mux-stuck" => {
                let (w, port) = when.ok_or_else(bad)?.split_once('=').ok_or_else(bad)?;
                let port = parse_u8(port).filter(|p| *p < 8).ok_or_else(bad)?;
                Self {
                    kind: SimFaultKind::MuxStuck(port),
                    target: target_of(target)?,
                    at_secs: time(w)?,
                }
            }
            _ => return Err(bad()),
        };
        Ok(fault)
    }
}

impl fmt::Display for SimFault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.kind {
            SimFaultKind::Nack(None) => write!(f, "nack:{}@{}", self.target, self.at_secs),
            SimFaultKind::Nack(Some(n)) => write!(f, "nack:{}@{}*{n}", self.target, self.at_secs),
            SimFaultKind::Missing => write!(f, "missing:{}", self.target),
            SimFaultKind::WrongId => write!(f, "wrong-id:{}", self.target),
            SimFaultKind::Unprepared => write!(f, "unprepared:{}", self.target),
            SimFaultKind::StuckReady => write!(f, "stuck-ready:{}@{}", self.target, self.at_secs),
            SimFaultKind::NeverReady => write!(f, "never-ready:{}@{}", self.target, self.at_secs),
            SimFaultKind::SensorReset => {
                write!(f, "sensor-reset:{}@{}", self.target, self.at_secs)
            }
            SimFaultKind::Continuous => write!(f, "continuous:{}@{}", self.target, self.at_secs),
            SimFaultKind::MuxStuck(port) => {
                write!(f, "mux-stuck:{}@{}={port}", self.target, self.at_secs)
            }
        }
    }
}

/// A fault for `--rig i2c-sim`: the plant's (the mock's kinds) or the bus's.
#[derive(Debug, Clone, PartialEq)]
pub enum AnyFault {
    /// `sensor-dropout`, `stuck-valve` or `leak` on the plant.
    Plant(ScheduledFault),
    /// A bus fault.
    Bus(SimFault),
}

impl FromStr for AnyFault {
    type Err = Error;

    /// The mock's form (`leak:0@1.0`) or a bus fault's (`nack:0x62@1.0*3`).
    ///
    /// # Errors
    /// [`Error::InvalidSetting`] naming both forms.
    fn from_str(text: &str) -> Result<Self> {
        let plant_kind = text
            .trim()
            .split_once(':')
            .is_some_and(|(kind, _)| FaultKind::ALL.iter().any(|k| k.name() == kind.trim()));
        if plant_kind {
            // A plant fault's own error says which part is wrong.
            return text.parse::<ScheduledFault>().map(Self::Plant);
        }
        text.parse::<SimFault>().map(Self::Bus).map_err(|_| Error::InvalidSetting {
            what: "fault",
            value: text.to_string(),
            allowed: "a plant fault KIND:CHANNEL@SECS (sensor-dropout, stuck-valve, leak) or a bus fault: nack:TARGET@SECS[*N], missing:TARGET, wrong-id:TARGET, stuck-ready:TARGET@SECS, never-ready:TARGET@SECS, sensor-reset:TARGET@SECS, continuous:TARGET[@SECS], mux-stuck:MUX@SECS=PORT, unprepared:TARGET|all (TARGET = ADDR or MUX.PORT/ADDR)",
        })
    }
}

/// The plant side of the simulation: the mock rig and the valves' analog state.
pub struct Analog {
    mock: MockRig,
    time_ns: u64,
    topology: Vec<Topology>,
    bipolar_pa: Vec<f64>,
    vacuum_pa: Vec<f64>,
    pressure_pa: Vec<f64>,
    on_vacuum: Vec<bool>,
    dropped: Vec<bool>,
}

impl Analog {
    fn advance_to(&mut self, now_ns: u64) {
        if now_ns > self.time_ns {
            self.mock.advance((now_ns - self.time_ns) as f64 * 1e-9);
            self.time_ns = now_ns;
        }
    }

    fn apply(&mut self) {
        let set_points: Vec<f64> = (0..self.topology.len())
            .map(|i| match self.topology[i] {
                Topology::Bipolar => self.bipolar_pa[i],
                Topology::DualRegulator if self.on_vacuum[i] => self.vacuum_pa[i],
                Topology::DualRegulator => self.pressure_pa[i],
            })
            .collect();
        // One set-point per channel: the lengths agree by construction.
        let _ = self.mock.command_all(&set_points);
    }

    /// The counts of `channel`'s sensor now; `None` once it dropped out.
    pub fn counts(&mut self, channel: usize, now_ns: u64) -> Option<u32> {
        self.advance_to(now_ns);
        let counts = self.mock.measure_counts(channel).flatten();
        if counts.is_none() {
            self.dropped[channel] = true;
        }
        counts
    }

    /// Whether `channel`'s sensor dropped out.
    pub fn counts_dropped(&self, channel: usize) -> bool {
        self.dropped.get(channel).copied().unwrap_or(false)
    }

    /// The voltage on `wire` now (V).
    pub fn volts(&mut self, wire: Wire, now_ns: u64) -> f64 {
        let Wire::Channel {
            channel,
            signal,
            map,
        } = wire
        else {
            return 0.0;
        };
        self.advance_to(now_ns);
        let pressure_pa = match signal {
            Signal::Bipolar | Signal::Spa => self.mock.measure_pressure_pa(channel).unwrap_or(0.0),
            Signal::Vacuum => self.vacuum_pa[channel].min(0.0),
            Signal::Pressure => self.pressure_pa[channel].max(0.0),
        };
        map.invert(pressure_pa)
    }

    fn set_output(&mut self, channel: usize, signal: Signal, pressure_pa: f64, now_ns: u64) {
        self.advance_to(now_ns);
        match signal {
            Signal::Bipolar => self.bipolar_pa[channel] = pressure_pa,
            Signal::Vacuum => self.vacuum_pa[channel] = pressure_pa,
            Signal::Pressure => self.pressure_pa[channel] = pressure_pa,
            Signal::Spa => {}
        }
        self.apply();
    }

    fn set_selector(&mut self, channel: usize, on_vacuum: bool, now_ns: u64) {
        self.advance_to(now_ns);
        self.on_vacuum[channel] = on_vacuum;
        self.apply();
    }
}

enum Chipset {
    Mux(SimTca9548a),
    Vcnl(SimVcnl4010),
    Dac(SimMcp4725),
    Adc(SimAds1115),
    Expander(SimExpander),
}

struct SimDevice {
    root_bus: String,
    segment: Segment,
    address: u8,
    name: String,
    chip: Chipset,
    missing: bool,
    nack_left: Option<Option<u32>>,
}

#[derive(Debug, Clone, PartialEq)]
enum PinTarget {
    Selector(usize),
    MuxReset { root_bus: String, mux: u8 },
}

struct PinWire {
    device: usize,
    pin: u8,
    active_low: bool,
    target: PinTarget,
}

impl SimOptions {
    /// Whether a fault leaves the DAC at `address` behind `via` unprepared.
    fn unprepared(&self, via: Option<(u8, u8)>, address: u8) -> bool {
        self.faults.iter().any(|f| {
            f.kind == SimFaultKind::Unprepared
                && match f.target {
                    FaultTarget::All => true,
                    FaultTarget::Device { via: v, address: a } => v == via && a == address,
                }
        })
    }
}

/// The mux and port in front of a device on `segment`, if any.
fn via(segment: Segment) -> Option<(u8, u8)> {
    match segment {
        Segment::Root => None,
        Segment::Port { mux, port } => Some((mux, port)),
    }
}

/// The simulated chips of a configuration, built device by device.
struct Chips<'a> {
    config: &'a RigConfig,
    options: &'a SimOptions,
    analog: Analog,
    devices: Vec<SimDevice>,
    /// Each ADS1115 (root bus, segment, address) to its device, for its other inputs.
    adcs: BTreeMap<(String, Segment, u8), usize>,
    /// Each expander's name to its device.
    expanders: BTreeMap<String, usize>,
}

impl Chips<'_> {
    /// The chip of `spec`: a new device, or another input of an ADC already built.
    ///
    /// # Errors
    /// [`Error::Config`] for a part without its table or a bad calibration.
    fn add(&mut self, spec: &DeviceSpec) -> Result<()> {
        let chip = match (spec.chip, &spec.owner) {
            (Chip::Tca9548a, _) => Chipset::Mux(SimTca9548a::default()),
            (Chip::Vcnl4010, Owner::Channel { channel, .. }) => {
                let measurement_ns = (self.options.vcnl_measurement_us * 1e3).round() as u64;
                let nominal_led_code = self
                    .config
                    .sensor_settings
                    .to_settings()?
                    .led_current_code()?;
                Chipset::Vcnl(SimVcnl4010::new(*channel, measurement_ns, nominal_led_code))
            }
            (Chip::Mcp4725, Owner::Channel { channel, part }) => {
                Chipset::Dac(self.dac(spec, *channel, *part)?)
            }
            (Chip::Ads1115, Owner::Channel { channel, part }) => {
                match self.adc(spec, *channel, *part)? {
                    Some(sim) => Chipset::Adc(sim),
                    None => return Ok(()),
                }
            }
            (Chip::Expander(part), Owner::Expander(name)) => {
                self.expanders.insert(name.clone(), self.devices.len());
                Chipset::Expander(SimExpander::new(part == ExpanderPart::Mcp23017))
            }
            _ => return Ok(()),
        };
        if self.devices.iter().any(|d| {
            d.root_bus == spec.root_bus
                && d.segment == spec.segment
                && d.address == spec.address
                && matches!((&d.chip, &chip), (Chipset::Mux(_), Chipset::Mux(_)))
        }) {
            return Ok(());
        }
        self.devices.push(SimDevice {
            root_bus: spec.root_bus.clone(),
            segment: spec.segment,
            address: spec.address,
            name: spec.to_string(),
            chip,
            missing: false,
            nack_left: None,
        });
        Ok(())
    }

    /// The MCP4725 of `channel`'s `part`, its output already driving the plant.
    fn dac(&mut self, spec: &DeviceSpec, channel: usize, part: Part) -> Result<SimMcp4725> {
        let ch = &self.config.channels[channel];
        let (signal, dac) = match part {
            Part::VacuumDac => (Signal::Vacuum, ch.vacuum_dac.as_ref()),
            Part::PressureDac => (Signal::Pressure, ch.pressure_dac.as_ref()),
            _ => (Signal::Bipolar, ch.dac.as_ref()),
        };
        let dac = dac.ok_or_else(|| Error::config("simulator: a DAC without its table"))?;
        let eeprom = if self.options.unprepared(via(spec.segment), spec.address) {
            0x800
        } else {
            dac.vent_code().unwrap_or(0x800)
        };
        let wire = Wire::Channel {
            channel,
            signal,
            map: dac.map()?,
        };
        let eeprom_write_ns = (self.options.eeprom_write_ms * 1e6).round() as u64;
        let mut sim = SimMcp4725::new(wire, eeprom, eeprom_write_ns);
        sim.supply_ratio = self.options.dac_supply_ratio;
        if let Some((channel, signal, p)) = sim.output_pa() {
            self.analog.set_output(channel, signal, p, 0);
        }
        Ok(sim)
    }

    /// A new ADS1115 with `channel`'s `part` on its input, or `None` when
    /// that input went to the ADS1115 already built at its place.
    fn adc(&mut self, spec: &DeviceSpec, channel: usize, part: Part) -> Result<Option<SimAds1115>> {
        let ch = &self.config.channels[channel];
        let (signal, adc) = match part {
            Part::VacuumMonitor => (Signal::Vacuum, ch.vacuum_monitor.as_ref()),
            Part::PressureMonitor => (Signal::Pressure, ch.pressure_monitor.as_ref()),
            Part::SpaSensor => (Signal::Spa, ch.spa_sensor.as_ref()),
            _ => (Signal::Bipolar, ch.monitor.as_ref()),
        };
        let adc = adc.ok_or_else(|| Error::config("simulator: an input without its table"))?;
        let wire = Wire::Channel {
            channel,
            signal,
            map: adc.calibration()?,
        };
        let key = (spec.root_bus.clone(), spec.segment, spec.address);
        let input = usize::from(spec.input.unwrap_or(0) & 3);
        if let Some(&k) = self.adcs.get(&key) {
            if let Chipset::Adc(a) = &mut self.devices[k].chip {
                a.inputs[input] = wire;
            }
            return Ok(None);
        }
        let mut sim = SimAds1115::new(spec.supply_v);
        sim.oscillator_error = self.options.adc_oscillator_error;
        sim.inputs[input] = wire;
        self.adcs.insert(key, self.devices.len());
        Ok(Some(sim))
    }
}

impl Analog {
    /// The plant of `mock` under `config`'s channels, every valve at 0 Pa.
    ///
    /// # Errors
    /// A channel without a topology, or as [`MockRig::new`].
    fn new(config: &RigConfig, mock: MockConfig) -> Result<Self> {
        let topology: Vec<Topology> = config
            .channels
            .iter()
            .enumerate()
            .map(|(i, ch)| ch.topology(i))
            .collect::<Result<_>>()?;
        let n = topology.len();
        Ok(Self {
            mock: MockRig::new(mock)?,
            time_ns: 0,
            topology,
            bipolar_pa: vec![0.0; n],
            vacuum_pa: vec![0.0; n],
            pressure_pa: vec![0.0; n],
            on_vacuum: vec![false; n],
            dropped: vec![false; n],
        })
    }
}

/// The selectors' and the mux resets' pins: on an expander (by device) or a GPIO line.
type Outputs = (Vec<PinWire>, BTreeMap<(String, u32), (bool, PinTarget)>);

/// Wires every channel's selector, then every mux's reset, to its pin or line.
///
/// # Errors
/// [`Error::Config`] for an output without a place, or a mux without a bus.
fn wire_outputs(config: &RigConfig, expanders: &BTreeMap<String, usize>) -> Result<Outputs> {
    let mut pins = Vec::new();
    let mut lines = BTreeMap::new();
    let mut wire_output = |output: &OutputConfig, target: PinTarget| -> Result<()> {
        match output.location(config)? {
            OutputLocation::Expander { expander, pin } => {
                if let Some(&device) = expanders.get(&expander.name) {
                    pins.push(PinWire {
                        device,
                        pin,
                        active_low: output.active_low,
                        target,
                    });
                }
            }
            OutputLocation::Gpio { chip, line } => {
                lines.insert((chip.to_string(), line), (output.active_low, target));
            }
        }
        Ok(())
    };
    for (i, ch) in config.channels.iter().enumerate() {
        if let Some(selector) = &ch.selector {
            wire_output(selector, PinTarget::Selector(i))?;
        }
    }
    for m in &config.muxes {
        if let Some(reset) = &m.reset {
            let bus = config.bus_of(&m.bus, "mux")?;
            let root_bus = config
                .bus_config(bus)
                .and_then(|b| b.kernel_mux.as_ref().map(|k| k.parent.clone()))
                .unwrap_or_else(|| bus.to_string());
            let target = PinTarget::MuxReset {
                root_bus,
                mux: m.address,
            };
            wire_output(reset, target)?;
        }
    }
    Ok((pins, lines))
}

/// Each kernel-mux port bus to its (parent, mux, port), and each bus's speed (Hz).
type BusSpeeds = (BTreeMap<String, (String, u8, u8)>, BTreeMap<String, u32>);

/// The kernel-mux ports and the SCL speeds of every bus of `config`.
///
/// # Errors
/// As [`RigConfig::buses`].
fn bus_speeds(config: &RigConfig) -> Result<BusSpeeds> {
    let mut kernel_ports = BTreeMap::new();
    let mut speeds = BTreeMap::new();
    for path in config.buses()? {
        speeds.insert(path.clone(), config.speed_hz(&path));
        if let Some(k) = config.bus_config(&path).and_then(|b| b.kernel_mux.as_ref()) {
            kernel_ports.insert(path.clone(), (k.parent.clone(), k.address, k.port));
            speeds.insert(k.parent.clone(), config.speed_hz(&k.parent));
        }
    }
    Ok((kernel_ports, speeds))
}

/// What a transaction's operations changed beyond the chip.
struct Effects {
    /// The DAC output it changed: channel, signal, pressure (Pa).
    output: Option<(usize, Signal, f64)>,
    /// Whether it changed an expander's pins.
    pins_changed: bool,
}

/// The wall clock the simulated one follows in real time: its reading when
/// the simulated clock read `start_ns`.
struct WallClock {
    start: Instant,
    start_ns: u64,
}

impl WallClock {
    /// The wall clock now, on the simulated clock's scale (ns).
    fn now_ns(&self) -> u64 {
        let elapsed_ns = u64::try_from(self.start.elapsed().as_nanos()).unwrap_or(u64::MAX);
        self.start_ns.saturating_add(elapsed_ns)
    }
}

/// How far ahead of the wall clock a transaction may leave the simulated
/// one before the bus sleeps it off (ns): short sleeps cost more than they wait.
const SLEEP_AFTER_AHEAD_NS: u64 = 1_000_000;

/// Everything simulated: the clock, the chips, the plant.
pub struct SimWorld {
    clock_ns: u64,
    /// In real time, the wall clock that `clock_ns` follows.
    wall: Option<WallClock>,
    analog: Analog,
    devices: Vec<SimDevice>,
    kernel_ports: BTreeMap<String, (String, u8, u8)>,
    speeds: BTreeMap<String, u32>,
    pins: Vec<PinWire>,
    lines: BTreeMap<(String, u32), (bool, PinTarget)>,
    pending: Vec<SimFault>,
    overhead_ns: u64,
    transactions: u64,
    injected_nacks: u64,
}

/// A shared handle on a [`SimWorld`].
pub type SharedWorld = Arc<Mutex<SimWorld>>;

fn lock(world: &SharedWorld) -> MutexGuard<'_, SimWorld> {
    world
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

impl SimWorld {
    /// Builds the simulated chips of `config`, wired to a mock plant of
    /// `mock` (its `n_spas` must be the configuration's channel count).
    ///
    /// # Errors
    /// [`Error::Config`] for an invalid configuration or a channel-count mismatch.
    pub fn new(
        config: &RigConfig,
        mut mock: MockConfig,
        options: &SimOptions,
    ) -> Result<SharedWorld> {
        config.validate()?;
        mock.n_spas = config.n_channels();
        let mut chips = Chips {
            config,
            options,
            analog: Analog::new(config, mock)?,
            devices: Vec::new(),
            adcs: BTreeMap::new(),
            expanders: BTreeMap::new(),
        };
        for spec in config.devices()? {
            chips.add(&spec)?;
        }
        let (pins, lines) = wire_outputs(config, &chips.expanders)?;
        let (kernel_ports, speeds) = bus_speeds(config)?;
        let mut world = Self {
            clock_ns: 0,
            wall: None,
            analog: chips.analog,
            devices: chips.devices,
            kernel_ports,
            speeds,
            pins,
            lines,
            pending: options
                .faults
                .iter()
                .filter(|f| f.kind != SimFaultKind::Unprepared)
                .copied()
                .collect(),
            overhead_ns: (options.transaction_overhead_us * 1e3).round() as u64,
            transactions: 0,
            injected_nacks: 0,
        };
        world.check_fault_targets()?;
        world.fire_faults();
        Ok(Arc::new(Mutex::new(world)))
    }

    /// That every pending fault hits a device.
    ///
    /// # Errors
    /// [`Error::InvalidSetting`] for the first that hits none.
    fn check_fault_targets(&self) -> Result<()> {
        for fault in &self.pending {
            if self.matching(fault.target, &fault.kind).is_empty() {
                return Err(Error::InvalidSetting {
                    what: "bus fault target",
                    value: fault.to_string(),
                    allowed: "a device of the rig configuration (ADDR on the root segment, MUX.PORT/ADDR behind a port)",
                });
            }
        }
        Ok(())
    }

    fn matching(&self, target: FaultTarget, kind: &SimFaultKind) -> Vec<usize> {
        self.devices
            .iter()
            .enumerate()
            .filter(|(_, d)| {
                let fits = match kind {
                    SimFaultKind::StuckReady
                    | SimFaultKind::NeverReady
                    | SimFaultKind::SensorReset => matches!(d.chip, Chipset::Vcnl(_)),
                    SimFaultKind::Continuous => matches!(d.chip, Chipset::Adc(_)),
                    SimFaultKind::WrongId => {
                        matches!(d.chip, Chipset::Vcnl(_) | Chipset::Adc(_) | Chipset::Mux(_))
                    }
                    SimFaultKind::MuxStuck(_) => matches!(d.chip, Chipset::Mux(_)),
                    SimFaultKind::Nack(_) | SimFaultKind::Missing | SimFaultKind::Unprepared => {
                        true
                    }
                };
                let at = match target {
                    FaultTarget::All => true,
                    FaultTarget::Device { via: v, address } => {
                        d.address == address && via(d.segment) == v
                    }
                };
                fits && at
            })
            .map(|(k, _)| k)
            .collect()
    }

    fn fire_faults(&mut self) {
        let now = self.clock_ns;
        let (due, later): (Vec<SimFault>, Vec<SimFault>) = self
            .pending
            .drain(..)
            .partition(|f| (f.at_secs * 1e9).round() as u64 <= now);
        self.pending = later;
        for fault in due {
            for k in self.matching(fault.target, &fault.kind) {
                let d = &mut self.devices[k];
                log::warn!(
                    "simulated bus: fault {fault} on {} at {:.3} s",
                    d.name,
                    now as f64 * 1e-9
                );
                match (fault.kind, &mut d.chip) {
                    (SimFaultKind::Nack(count), _) => d.nack_left = Some(count),
                    (SimFaultKind::Missing, _) => d.missing = true,
                    (SimFaultKind::WrongId, Chipset::Vcnl(v)) => v.product_id = 0x11,
                    (SimFaultKind::WrongId, Chipset::Adc(a)) => a.impostor = true,
                    (SimFaultKind::WrongId, Chipset::Mux(m)) => m.four_ports = true,
                    (SimFaultKind::StuckReady, Chipset::Vcnl(v)) => v.stuck_ready = true,
                    (SimFaultKind::NeverReady, Chipset::Vcnl(v)) => v.never_ready = true,
                    (SimFaultKind::SensorReset, Chipset::Vcnl(v)) => v.power_on_reset(),
                    (SimFaultKind::Continuous, Chipset::Adc(a)) => a.set_continuous(now),
                    (SimFaultKind::MuxStuck(port), Chipset::Mux(m)) => {
                        m.stuck = Some(1 << port);
                        m.control = 1 << port;
                    }
                    _ => {}
                }
            }
        }
    }

    /// Simulated time (s); in real time never behind the wall clock.
    pub fn now_secs(&self) -> f64 {
        let wall_ns = self.wall.as_ref().map_or(0, WallClock::now_ns);
        self.clock_ns.max(wall_ns) as f64 * 1e-9
    }

    /// From now on the simulated clock follows the wall clock (see the
    /// [module documentation](self)); the time so far stays as it is.
    pub fn follow_wall_clock(&mut self) {
        self.wall = Some(WallClock {
            start: Instant::now(),
            start_ns: self.clock_ns,
        });
    }

    /// Whether the simulated clock follows the wall clock.
    pub fn follows_wall_clock(&self) -> bool {
        self.wall.is_some()
    }

    /// In real time, brings the simulated clock up to the wall clock.
    fn catch_up(&mut self) {
        if let Some(wall) = &self.wall {
            self.clock_ns = self.clock_ns.max(wall.now_ns());
        }
    }

    /// How far the simulated clock is ahead of the wall clock: what the
    /// caller must sleep for the bus to take real time (zero when not in real time).
    pub fn ahead(&self) -> Duration {
        match &self.wall {
            Some(wall) => Duration::from_nanos(self.clock_ns.saturating_sub(wall.now_ns())),
            None => Duration::ZERO,
        }
    }

    /// Advances the clock by `ns` (a delay); in real time the caller then
    /// sleeps [`SimWorld::ahead`].
    pub fn sleep_ns(&mut self, ns: u64) {
        self.catch_up();
        self.clock_ns += ns;
    }

    /// Advances the clock to `secs` if it is behind (a loop waiting for its deadline).
    pub fn wait_until_secs(&mut self, secs: f64) {
        self.catch_up();
        let target = (secs * 1e9).round() as u64;
        self.clock_ns = self.clock_ns.max(target);
        self.analog.advance_to(self.clock_ns);
    }

    /// The transactions so far and the NACKs the faults injected.
    pub fn counters(&self) -> (u64, u64) {
        (self.transactions, self.injected_nacks)
    }

    /// The plant's ground truth now.
    pub fn truth(&mut self) -> Option<PlantTruth> {
        self.catch_up();
        let now = self.clock_ns;
        self.analog.advance_to(now);
        self.analog.mock.truth()
    }

    /// The mock plant (e.g. its seed, its springs).
    pub fn plant(&self) -> &MockRig {
        &self.analog.mock
    }

    /// Schedules a plant fault (the mock's kinds).
    ///
    /// # Errors
    /// As [`MockRig::schedule_fault`].
    pub fn schedule_plant_fault(&mut self, fault: ScheduledFault) -> Result<()> {
        self.analog.mock.schedule_fault(fault)
    }

    /// The code in each simulated MCP4725's DAC register and EEPROM, by name.
    pub fn dac_codes(&self) -> Vec<(String, u16, u16)> {
        self.devices
            .iter()
            .filter_map(|d| match &d.chip {
                Chipset::Dac(dac) => Some((d.name.clone(), dac.code, dac.eeprom_code)),
                _ => None,
            })
            .collect()
    }

    fn bits_ns(&self, bus: &str, operations: &[Operation<'_>]) -> u64 {
        let speed = f64::from(self.speeds.get(bus).copied().unwrap_or(100_000));
        // Per operation a (repeated) start and the address byte, then 9 bits per byte; one stop.
        let bits: usize = operations
            .iter()
            .map(|op| {
                1 + 9
                    + 9 * match op {
                        Operation::Read(b) => b.len(),
                        Operation::Write(b) => b.len(),
                    }
            })
            .sum::<usize>()
            + 1;
        (bits as f64 / speed * 1e9).round() as u64 + self.overhead_ns
    }

    fn connected(&self, root_bus: &str, segment: Segment) -> bool {
        match segment {
            Segment::Root => true,
            Segment::Port { mux, port } => self.devices.iter().any(|d| {
                d.root_bus == root_bus
                    && d.segment == Segment::Root
                    && d.address == mux
                    && !d.missing
                    && matches!(&d.chip, Chipset::Mux(m) if !m.in_reset && m.control & (1 << port) != 0)
            }),
        }
    }

    fn transaction(
        &mut self,
        bus: &str,
        address: u8,
        operations: &mut [Operation<'_>],
    ) -> std::result::Result<(), ErrorKind> {
        self.catch_up();
        self.fire_faults();
        let root_bus = self.select_kernel_port(bus)?;
        self.transactions += 1;
        self.clock_ns += self.bits_ns(&root_bus, operations);
        let k = self.answering(&root_bus, address)?;
        if self.inject_nack(k) {
            return Err(ErrorKind::NoAcknowledge(NoAcknowledgeSource::Address));
        }
        let effects = self.operate(k, operations)?;
        if let Some((channel, signal, pressure_pa)) = effects.output {
            self.analog
                .set_output(channel, signal, pressure_pa, self.clock_ns);
        }
        if effects.pins_changed {
            self.update_pins(k);
        }
        Ok(())
    }

    /// The root bus of `bus`; on a kernel-mux port bus, the kernel's mux
    /// driver first selects the port (a one-byte write) unless it is selected.
    fn select_kernel_port(&mut self, bus: &str) -> std::result::Result<String, ErrorKind> {
        let Some((parent, mux, port)) = self.kernel_ports.get(bus).cloned() else {
            return Ok(bus.to_string());
        };
        let mask = 1u8 << port;
        let k = self
            .devices
            .iter()
            .position(|d| d.root_bus == parent && d.segment == Segment::Root && d.address == mux);
        if let Some(k) = k {
            let selected = matches!(&self.devices[k].chip, Chipset::Mux(m) if m.control == mask);
            if !selected {
                self.clock_ns += self.bits_ns(&parent, &[Operation::Write(&[mask])]);
                if let Chipset::Mux(m) = &mut self.devices[k].chip {
                    m.write(&[mask])
                        .map_err(|_| ErrorKind::NoAcknowledge(NoAcknowledgeSource::Address))?;
                }
            }
        }
        Ok(parent)
    }

    /// The one device that answers at `address` on `root_bus`: a NACK when
    /// none does, a bus error when several do.
    fn answering(&self, root_bus: &str, address: u8) -> std::result::Result<usize, ErrorKind> {
        let candidates: Vec<usize> = (0..self.devices.len())
            .filter(|&k| {
                let d = &self.devices[k];
                d.root_bus == root_bus
                    && d.address == address
                    && !d.missing
                    && self.connected(root_bus, d.segment)
            })
            .collect();
        match candidates.as_slice() {
            [] => Err(ErrorKind::NoAcknowledge(NoAcknowledgeSource::Address)),
            [k] => Ok(*k),
            _ => {
                log::warn!(
                    "simulated bus {root_bus}: {} devices answer at {address:#04x} at once",
                    candidates.len()
                );
                Err(ErrorKind::Bus)
            }
        }
    }

    /// Whether a NACK fault on device `k` refuses this transaction (counting it down).
    fn inject_nack(&mut self, k: usize) -> bool {
        let injected = match self.devices[k].nack_left {
            None => false,
            Some(None) => true,
            Some(Some(0)) => {
                self.devices[k].nack_left = None;
                false
            }
            Some(Some(n)) => {
                self.devices[k].nack_left = if n > 1 { Some(Some(n - 1)) } else { None };
                true
            }
        };
        if injected {
            self.injected_nacks += 1;
        }
        injected
    }

    /// Runs `operations` on device `k`.
    fn operate(
        &mut self,
        k: usize,
        operations: &mut [Operation<'_>],
    ) -> std::result::Result<Effects, ErrorKind> {
        let now = self.clock_ns;
        let analog = &mut self.analog;
        let device = &mut self.devices[k];
        let mut pins_changed = false;
        let mut output = None;
        for op in operations.iter_mut() {
            let result: std::result::Result<(), Nack> = match (&mut device.chip, op) {
                (Chipset::Mux(m), Operation::Write(b)) => m.write(b),
                (Chipset::Mux(m), Operation::Read(b)) => m.read(b),
                (Chipset::Vcnl(v), Operation::Write(b)) => v.write(now, b, analog),
                (Chipset::Vcnl(v), Operation::Read(b)) => v.read(now, b, analog),
                (Chipset::Dac(d), Operation::Write(b)) => d.write(now, b).map(|changed| {
                    if changed {
                        output = d.output_pa();
                    }
                }),
                (Chipset::Dac(d), Operation::Read(b)) => d.read(now, b),
                (Chipset::Adc(a), Operation::Write(b)) => a.write(now, b, analog),
                (Chipset::Adc(a), Operation::Read(b)) => a.read(now, b, analog),
                (Chipset::Expander(e), Operation::Write(b)) => {
                    e.write(b).map(|c| pins_changed |= c)
                }
                (Chipset::Expander(e), Operation::Read(b)) => e.read(b),
            };
            result.map_err(|_| ErrorKind::NoAcknowledge(NoAcknowledgeSource::Data))?;
        }
        Ok(Effects {
            output,
            pins_changed,
        })
    }

    fn update_pins(&mut self, device: usize) {
        let states: Vec<(bool, PinTarget)> = self
            .pins
            .iter()
            .filter(|w| w.device == device)
            .filter_map(|w| match &self.devices[device].chip {
                Chipset::Expander(e) => {
                    // An undriven pin is held released by the driver's pull resistor.
                    let asserted = e.pin(w.pin).is_some_and(|high| high != w.active_low);
                    Some((asserted, w.target.clone()))
                }
                _ => None,
            })
            .collect();
        for (asserted, target) in states {
            self.apply_target(&target, asserted);
        }
    }

    fn apply_target(&mut self, target: &PinTarget, asserted: bool) {
        let now = self.clock_ns;
        match target {
            PinTarget::Selector(channel) => {
                if self.analog.on_vacuum[*channel] != asserted {
                    self.analog.set_selector(*channel, asserted, now);
                }
            }
            PinTarget::MuxReset { root_bus, mux } => {
                for d in &mut self.devices {
                    if &d.root_bus == root_bus && d.address == *mux && d.segment == Segment::Root {
                        if let Chipset::Mux(m) = &mut d.chip {
                            m.set_reset(asserted);
                        }
                    }
                }
            }
        }
    }

    fn set_line(&mut self, chip: &str, line: u32, asserted_level_high: bool) -> bool {
        let Some((active_low, target)) = self.lines.get(&(chip.to_string(), line)).cloned() else {
            return false;
        };
        self.apply_target(&target, asserted_level_high != active_low);
        true
    }
}

/// The error of a simulated transaction.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SimI2cError(pub ErrorKind);

impl embedded_hal::i2c::Error for SimI2cError {
    fn kind(&self) -> ErrorKind {
        self.0
    }
}

/// One simulated bus device (`/dev/i2c-N`), an embedded-hal [`I2c`].
#[derive(Clone)]
pub struct SimBus {
    world: SharedWorld,
    path: String,
}

impl fmt::Debug for SimBus {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("SimBus")
            .field("path", &self.path)
            .finish_non_exhaustive()
    }
}

impl ErrorType for SimBus {
    type Error = SimI2cError;
}

impl I2c for SimBus {
    fn transaction(
        &mut self,
        address: SevenBitAddress,
        operations: &mut [Operation<'_>],
    ) -> std::result::Result<(), Self::Error> {
        let (result, ahead) = {
            let mut world = lock(&self.world);
            let result = world.transaction(&self.path, address, operations);
            (result, world.ahead())
        };
        // In real time the bits take their time (outside the lock).
        if ahead.as_nanos() >= u128::from(SLEEP_AFTER_AHEAD_NS) {
            std::thread::sleep(ahead);
        }
        result.map_err(SimI2cError)
    }
}

/// A delay that advances the simulated clock.
#[derive(Clone)]
pub struct SimDelay {
    world: SharedWorld,
}

impl DelayNs for SimDelay {
    fn delay_ns(&mut self, ns: u32) {
        let ahead = {
            let mut world = lock(&self.world);
            world.sleep_ns(u64::from(ns));
            world.ahead()
        };
        // In real time a delay waits on the wall clock too (outside the lock).
        if !ahead.is_zero() {
            std::thread::sleep(ahead);
        }
    }
}

/// A simulated GPIO line (a `gpiochip` line of the configuration).
struct SimLine {
    world: SharedWorld,
    chip: String,
    line: u32,
    active_low: bool,
}

impl DigitalOutput for SimLine {
    fn set_asserted(&mut self, asserted: bool) -> Result<()> {
        let high = asserted != self.active_low;
        lock(&self.world).set_line(&self.chip, self.line, high);
        Ok(())
    }
    fn describe(&self) -> String {
        format!("{} line {} (simulated)", self.chip, self.line)
    }
}

/// The [`Backend`] of the simulated buses.
#[derive(Clone)]
pub struct SimBackend {
    world: SharedWorld,
}

impl SimBackend {
    /// The backend of `world`.
    pub fn new(world: SharedWorld) -> Self {
        Self { world }
    }

    /// The world.
    pub fn world(&self) -> &SharedWorld {
        &self.world
    }
}

impl Backend for SimBackend {
    type Bus = SimBus;
    type Delay = SimDelay;

    fn open_bus(&mut self, path: &str) -> Result<SimBus> {
        Ok(SimBus {
            world: Arc::clone(&self.world),
            path: path.to_string(),
        })
    }

    fn delay(&mut self) -> SimDelay {
        SimDelay {
            world: Arc::clone(&self.world),
        }
    }

    fn open_line(
        &mut self,
        chip: &str,
        line: u32,
        active_low: bool,
    ) -> Result<Box<dyn DigitalOutput>> {
        Ok(Box::new(SimLine {
            world: Arc::clone(&self.world),
            chip: chip.to_string(),
            line,
            active_low,
        }))
    }

    fn now_secs(&mut self) -> f64 {
        lock(&self.world).now_secs()
    }
}

/// The real [`I2cRig`] drivers on the simulated bus, paced like a real loop.
///
/// In simulated time, every [`Rig::read_all`] but the first first waits
/// (in simulated time) for its deadline, one period after the previous one,
/// as a real-time loop sleeps; the bus traffic of the read and of the
/// commands then takes its simulated time inside the period, or beyond it.
/// In real time ([`SimOptions::real_time`]) the caller's loop waits on the
/// wall clock, which the simulated one follows, and the bus traffic takes
/// real time.
pub struct SimRig {
    rig: I2cRig<SimBus, SimDelay>,
    world: SharedWorld,
    period_secs: f64,
    reads: u64,
    first_read_secs: f64,
    seed: u64,
}

impl SimRig {
    /// Runs `tick` at every read, as the Linux backend kicks its watchdog
    /// ([`I2cRig::set_tick`]); what it owns is dropped with the rig, unless
    /// the rig's last vent failed.
    pub fn set_tick(&mut self, tick: Box<dyn FnMut() -> Result<()> + Send>) {
        self.rig.set_tick(tick);
    }

    /// Builds the world and opens the rig on it (the start-up checks run in simulated time).
    ///
    /// # Errors
    /// As [`SimWorld::new`] and [`I2cRig::open`].
    pub fn open(
        config: &RigConfig,
        mock: MockConfig,
        sim: &SimOptions,
        start: &StartOptions,
    ) -> Result<(Self, StartReport)> {
        let period_secs = mock.period_secs;
        let seed = mock.seed;
        let world = SimWorld::new(config, mock, sim)?;
        let mut backend = SimBackend::new(Arc::clone(&world));
        let (rig, report) = I2cRig::open(config, &mut backend, start)?;
        if sim.real_time {
            lock(&world).follow_wall_clock();
        }
        Ok((
            Self {
                rig,
                world,
                period_secs,
                reads: 0,
                first_read_secs: 0.0,
                seed,
            },
            report,
        ))
    }

    /// The world.
    pub fn world(&self) -> &SharedWorld {
        &self.world
    }

    /// The rig's drivers.
    pub fn rig(&mut self) -> &mut I2cRig<SimBus, SimDelay> {
        &mut self.rig
    }
}

impl Rig for SimRig {
    fn n_channels(&self) -> usize {
        self.rig.n_channels()
    }

    fn command_all(&mut self, pressures_pa: &[f64]) -> Result<()> {
        self.rig.command_all(pressures_pa)
    }

    fn read_all(&mut self) -> Result<RigReading> {
        {
            let mut world = lock(&self.world);
            if world.follows_wall_clock() {
                // The caller's loop has waited for the deadline on the wall clock.
            } else if self.reads == 0 {
                self.first_read_secs = world.now_secs();
            } else {
                world.wait_until_secs(self.first_read_secs + self.reads as f64 * self.period_secs);
            }
        }
        self.reads += 1;
        self.rig.read_all()
    }

    fn vent_all(&mut self) -> Result<()> {
        self.rig.vent_all()
    }

    /// Kind `i2c-sim`, the configuration's name, instance `seed=S` (the plant's).
    fn identity(&self) -> RigIdentity {
        RigIdentity {
            kind: "i2c-sim".into(),
            name: self.rig.name().to_string(),
            n_channels: self.rig.n_channels(),
            instance: format!("seed={}", self.seed),
        }
    }

    fn simulated(&self) -> bool {
        true
    }

    /// The configuration's `[valve]`, as on the real rig.
    fn valve_dynamics(&self) -> crate::traits::ValveDynamics {
        self.rig.valve_dynamics()
    }

    fn truth(&self) -> Option<PlantTruth> {
        lock(&self.world).truth()
    }

    fn take_notes(&mut self) -> Vec<String> {
        self.rig.take_notes()
    }
}

impl fmt::Debug for SimRig {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("SimRig")
            .field("rig", &self.rig)
            .field("period_secs", &self.period_secs)
            .finish_non_exhaustive()
    }
}
