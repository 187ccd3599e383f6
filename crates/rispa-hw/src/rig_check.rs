//! `rispa rig check` and `rispa rig prepare` as library calls: a typed
//! request, a typed report, on any [`Backend`] (the Linux buses or the
//! simulated ones).
//!
//! [`check_rig`] probes every device of the configuration where it should
//! be (its address, its mux port, its identity: the VCNL4010's product ID,
//! the MCP4725's EEPROM, the mux's control byte read back), then, when every
//! probe passed, opens the rig (which vents every channel, checks the
//! EEPROMs and runs the self-test), reads every input, vents every channel
//! again and times `read_all` on the bus clock. [`prepare_rig`] programs
//! every DAC's EEPROM with its vent code (polling RDY/BSY) unless it holds it.

use core::fmt;

use embedded_hal::delay::DelayNs;
use embedded_hal::i2c::I2c;

use crate::config::{Chip, DeviceSpec, RigConfig};
use crate::drivers::vcnl4010::{PRODUCT_ID_REVISION, REG_PRODUCT_ID};
use crate::drivers::Routed;
use crate::error::{Part, Result};
use crate::i2c_rig::{
    Backend, Builder, EepromCheck, I2cRig, InputReading, OpenBuses, StartOptions,
};
use crate::traits::Rig;

/// What `rig check` does.
#[derive(Debug, Clone, PartialEq)]
pub struct RigCheckRequest {
    /// The rig.
    pub config: RigConfig,
    /// What the start may skip.
    pub start: StartOptions,
    /// How many `read_all` calls to time.
    pub timing_reads: u32,
}

impl RigCheckRequest {
    /// Checks `config` with the full start and 20 timed reads.
    pub fn new(config: RigConfig) -> Self {
        Self {
            config,
            start: StartOptions::default(),
            timing_reads: 20,
        }
    }
}

/// One probed device.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct DeviceCheck {
    /// The device, as the configuration places it.
    pub device: String,
    /// The chip.
    pub chip: Chip,
    /// Whether it answered as expected.
    pub ok: bool,
    /// What was found.
    pub detail: String,
}

/// How long `read_all` took on the bus's clock.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ReadTiming {
    /// Reads timed.
    pub reads: u32,
    /// Mean (s).
    pub mean_secs: f64,
    /// Longest (s).
    pub max_secs: f64,
}

/// What `rig check` found.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct RigCheckReport {
    /// The rig's name.
    pub rig: String,
    /// Each bus and its configured speed (Hz).
    pub buses: Vec<(String, u32)>,
    /// Every device probed.
    pub devices: Vec<DeviceCheck>,
    /// Every DAC's EEPROM, as the start found it.
    pub eeprom: Vec<EepromCheck>,
    /// Every input after the vent.
    pub inputs: Vec<InputReading>,
    /// Per channel: whether venting it worked.
    pub vented: Vec<std::result::Result<(), String>>,
    /// The timing of `read_all`.
    pub timing: Option<ReadTiming>,
    /// Every mismatch, one line each; empty when the rig is as configured.
    pub problems: Vec<String>,
}

impl RigCheckReport {
    /// Whether everything matched.
    pub fn ok(&self) -> bool {
        self.problems.is_empty()
    }
}

impl fmt::Display for RigCheckReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "rig {}", self.rig)?;
        for (bus, speed) in &self.buses {
            writeln!(f, "  bus {bus} at {} kHz (configured)", speed / 1000)?;
        }
        writeln!(f, "{:<4} {:<10} {:<70} detail", "ok", "chip", "device")?;
        for d in &self.devices {
            writeln!(
                f,
                "{:<4} {:<10} {:<70} {}",
                if d.ok { "ok" } else { "FAIL" },
                d.chip.to_string(),
                d.device,
                d.detail
            )?;
        }
        if !self.inputs.is_empty() {
            writeln!(f, "inputs after venting (kPa):")?;
            for r in &self.inputs {
                match &r.pressure_pa {
                    Ok(p) => writeln!(
                        f,
                        "  channel {} {:<20} {:>8.2}",
                        r.channel,
                        r.part.to_string(),
                        rispa_core::units::pa_to_kpa(*p)
                    )?,
                    Err(e) => writeln!(
                        f,
                        "  channel {} {:<20} FAIL {e}",
                        r.channel,
                        r.part.to_string()
                    )?,
                }
            }
        }
        for (i, v) in self.vented.iter().enumerate() {
            if let Err(e) = v {
                writeln!(f, "vent channel {i}: FAIL {e}")?;
            }
        }
        if let Some(t) = &self.timing {
            writeln!(
                f,
                "read_all: mean {:.2} ms, max {:.2} ms over {} reads ({})",
                t.mean_secs * 1e3,
                t.max_secs * 1e3,
                t.reads,
                if t.max_secs < 0.05 {
                    "fits a 20 Hz period"
                } else {
                    "does NOT fit a 20 Hz period"
                }
            )?;
        }
        if self.ok() {
            write!(f, "all {} devices as configured", self.devices.len())
        } else {
            write!(
                f,
                "{} problem(s): {}",
                self.problems.len(),
                self.problems.join("; ")
            )
        }
    }
}

/// Probes one device; `Ok(detail)` when it answers as its chip should.
fn probe<I: I2c>(
    bus: &mut I,
    spec: &DeviceSpec,
    config: &RigConfig,
) -> std::result::Result<String, String> {
    let a = spec.address;
    let fail = |e: I::Error| {
        use embedded_hal::i2c::Error as _;
        format!("no answer ({})", e.kind())
    };
    match spec.chip {
        Chip::Tca9548a => {
            bus.write(a, &[0x00]).map_err(fail)?;
            let mut b = [0u8];
            bus.read(a, &mut b).map_err(fail)?;
            if b[0] == 0 {
                Ok("control byte reads back".into())
            } else {
                Err(format!(
                    "control byte reads {:#04x} after writing 0x00",
                    b[0]
                ))
            }
        }
        Chip::Vcnl4010 => {
            let mut b = [0u8];
            bus.write_read(a, &[REG_PRODUCT_ID], &mut b).map_err(fail)?;
            if b[0] >> 4 == PRODUCT_ID_REVISION >> 4 {
                Ok(format!("product ID {:#04x}", b[0]))
            } else {
                Err(format!(
                    "product ID register reads {:#04x}, expected {PRODUCT_ID_REVISION:#04x}: not a VCNL4010",
                    b[0]
                ))
            }
        }
        Chip::Mcp4725 => {
            let mut b = [0u8; 5];
            bus.read(a, &mut b).map_err(fail)?;
            let eeprom = (u16::from(b[3] & 0x0F) << 8) | u16::from(b[4]);
            let code = (u16::from(b[1]) << 4) | u16::from(b[2] >> 4);
            let vent = match &spec.owner {
                crate::config::Owner::Channel { channel, part } => config.channels[*channel]
                    .dacs()
                    .into_iter()
                    .find(|(p, _, _)| p == part)
                    .and_then(|(_, _, d)| d.vent_code()),
                _ => None,
            };
            match vent {
                Some(v) if v == eeprom && (b[3] >> 5) & 3 == 0 => {
                    Ok(format!("code {code}, EEPROM {eeprom} = vent code"))
                }
                Some(v) => Err(format!(
                    "EEPROM holds {eeprom}, not the vent code {v}: run rispa rig prepare"
                )),
                None => Ok(format!("code {code}, EEPROM {eeprom}")),
            }
        }
        Chip::Ads1115 => {
            let mut b = [0u8; 2];
            bus.write_read(a, &[0x01], &mut b).map_err(fail)?;
            Ok(format!("config {:#06x}", u16::from_be_bytes(b)))
        }
        Chip::Expander(_) => {
            let mut b = [0u8; 1];
            bus.read(a, &mut b).map_err(fail)?;
            Ok("answers".into())
        }
    }
}

/// Runs `rig check` on `backend`; see the [module documentation](self).
///
/// # Errors
/// An invalid configuration or a bus that cannot be opened; every mismatch
/// on the bus is in [`RigCheckReport::problems`] instead.
pub fn check_rig<B: Backend>(request: &RigCheckRequest, backend: &mut B) -> Result<RigCheckReport> {
    let config = &request.config;
    config.validate()?;
    let mut report = RigCheckReport {
        rig: config.name.clone(),
        buses: config
            .buses()?
            .into_iter()
            .map(|b| {
                let speed = config.speed_hz(&b);
                (b, speed)
            })
            .collect(),
        devices: Vec::new(),
        eeprom: Vec::new(),
        inputs: Vec::new(),
        vented: Vec::new(),
        timing: None,
        problems: Vec::new(),
    };
    probe_devices(request, backend, &mut report)?;
    if !report.ok() {
        return Ok(report);
    }
    match I2cRig::open(config, backend, &request.start) {
        Err(e) => report.problems.push(format!("start: {e}")),
        Ok((mut rig, start)) => {
            report.eeprom = start.eeprom;
            read_and_vent(&mut rig, &mut report);
            report.timing = time_reads(&mut rig, backend, request.timing_reads, &mut report);
            let _ = rig.vent_all();
        }
    }
    Ok(report)
}

/// Probes every device of the configuration into `report`, each through its mux port.
///
/// # Errors
/// A bus that cannot be opened.
fn probe_devices<B: Backend>(
    request: &RigCheckRequest,
    backend: &mut B,
    report: &mut RigCheckReport,
) -> Result<()> {
    let config = &request.config;
    let buses = OpenBuses::open(config, backend)?;
    let mut builder = Builder::new(config, backend, &buses);
    for spec in config.devices()? {
        let (bus, _) = buses.get(&spec.bus)?;
        let outcome = builder.route(&spec.bus, spec.mux).and_then(|route| {
            let mut routed = Routed::with_route(route, bus);
            routed.with(|b| Ok(probe(b, &spec, config)))
        });
        let outcome = match outcome {
            Ok(result) => result,
            Err(e) => Err(format!("its mux port: {e}")),
        };
        let skip_eeprom = request.start.allow_unprepared_eeprom && spec.chip == Chip::Mcp4725;
        let (ok, detail) = match outcome {
            Ok(detail) => (true, detail),
            Err(detail) if skip_eeprom && detail.starts_with("EEPROM") => {
                (true, detail + " (allowed)")
            }
            Err(detail) => (false, detail),
        };
        if !ok {
            report.problems.push(format!("{spec}: {detail}"));
        }
        report.devices.push(DeviceCheck {
            device: spec.to_string(),
            chip: spec.chip,
            ok,
            detail,
        });
    }
    Ok(())
}

/// Reads every input of the open `rig`, then vents every channel, into `report`.
fn read_and_vent<I: I2c + Send + 'static, D: DelayNs + Send + 'static>(
    rig: &mut I2cRig<I, D>,
    report: &mut RigCheckReport,
) {
    report.inputs = rig.read_inputs();
    for r in &report.inputs {
        if let Err(e) = &r.pressure_pa {
            report
                .problems
                .push(format!("channel {} {}: {e}", r.channel, r.part));
        }
    }
    report.vented = vec![Ok(()); rig.n_channels()];
    if let Err(e) = rig.vent_all() {
        report.problems.push(format!("vent: {e}"));
        if let crate::Error::Channel { channel, .. } = &e {
            report.vented[*channel] = Err(e.to_string());
        }
    }
}

/// Times `reads` calls of `read_all` on the backend's clock; the first that
/// fails ends the timing and joins the problems of `report`.
fn time_reads<B: Backend>(
    rig: &mut I2cRig<B::Bus, B::Delay>,
    backend: &mut B,
    reads: u32,
    report: &mut RigCheckReport,
) -> Option<ReadTiming> {
    let mut times_secs = Vec::new();
    for _ in 0..reads {
        let t0_secs = backend.now_secs();
        if let Err(e) = rig.read_all() {
            report.problems.push(format!("read_all: {e}"));
            break;
        }
        times_secs.push(backend.now_secs() - t0_secs);
    }
    if times_secs.is_empty() {
        return None;
    }
    Some(ReadTiming {
        reads: times_secs.len() as u32,
        mean_secs: times_secs.iter().sum::<f64>() / times_secs.len() as f64,
        max_secs: times_secs.iter().copied().fold(0.0, f64::max),
    })
}

/// One DAC that `rig prepare` looked at.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct DacPrepared {
    /// The channel.
    pub channel: usize,
    /// The DAC's part.
    pub part: Part,
    /// Its address.
    pub address: u8,
    /// The EEPROM code before.
    pub before_code: u16,
    /// The vent code, now in the EEPROM.
    pub vent_code: u16,
    /// Whether it had to be written (an EEPROM already right is left alone: it wears).
    pub written: bool,
}

/// What `rig prepare` did.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PrepareReport {
    /// The rig's name.
    pub rig: String,
    /// Every DAC.
    pub dacs: Vec<DacPrepared>,
}

impl fmt::Display for PrepareReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "rig {}: DAC EEPROMs (power-up output)", self.rig)?;
        for d in &self.dacs {
            writeln!(
                f,
                "  channel {} {:<13} {:#04x}: EEPROM {} -> {} ({})",
                d.channel,
                d.part.to_string(),
                d.address,
                d.before_code,
                d.vent_code,
                if d.written {
                    "written, RDY polled, read back"
                } else {
                    "already the vent code"
                }
            )?;
        }
        let written = self.dacs.iter().filter(|d| d.written).count();
        write!(f, "{written} of {} DACs written", self.dacs.len())
    }
}

/// Programs every DAC's EEPROM with its vent code ([`crate::drivers::Mcp4725::program_eeprom`]),
/// first setting each DAC register to it (so that nothing moves).
///
/// # Errors
/// An invalid configuration, a bus that cannot be opened, or the first DAC
/// that fails (named by channel and part); the DACs before it are done.
pub fn prepare_rig<B: Backend>(config: &RigConfig, backend: &mut B) -> Result<PrepareReport> {
    config.validate()?;
    let buses = OpenBuses::open(config, backend)?;
    let mut builder = Builder::new(config, backend, &buses);
    let mut dacs = Vec::new();
    for (i, ch) in config.channels.iter().enumerate() {
        for (part, key, dac) in ch.dacs() {
            let on = |e: crate::Error| e.on_channel(i, part);
            let mut routed = builder.dac(dac, key).map_err(on)?;
            let mut delay = builder.backend().delay();
            let vent_code = routed.device().vent_code().map_err(on)?;
            let before_code = routed
                .with(|d| {
                    d.vent()?;
                    d.read_status().map(|s| s.eeprom_code)
                })
                .map_err(on)?;
            let written = before_code != vent_code;
            if written {
                routed
                    .with(|d| d.store_vent_as_power_up(&mut delay))
                    .map_err(on)?;
            }
            dacs.push(DacPrepared {
                channel: i,
                part,
                address: dac.address,
                before_code,
                vent_code,
                written,
            });
        }
    }
    Ok(PrepareReport {
        rig: config.name.clone(),
        dacs,
    })
}
