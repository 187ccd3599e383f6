//! `rispa rig check` and `rispa rig prepare` as library calls: a typed
//! request, a typed report, on any [`Backend`] (the Linux buses or the
//! simulated ones).
//!
//! [`check_rig`] probes every device of the configuration where it should
//! be (its address, its mux port, and what its datasheet lets a probe tell
//! it by, see `rig_check/probe.rs`: a chip that answers but cannot be told from a
//! relative says so), then, when every probe passed, opens the rig (which
//! vents every channel, checks the EEPROMs, sets the ADCs to single-shot
//! and runs the self-test), reads every input and every range sensor once,
//! vents every channel again and runs whole control ticks at the
//! request's rate: each tick reads the rig ([`Rig::read_all`]: every range
//! sensor and every pressure input) and commands it ([`Rig::command_all`]
//! with 0 kPa, the vent: one write per DAC, as a control tick sends), timed
//! on the backend's clock, the next one starting a period after the last.
//! A tick longer than the period, an input or a sensor that does not read
//! (e.g. a sensor that never gets ready), a sample that turns invalid in a
//! tick: each is a problem, so the check fails. [`prepare_rig`] programs
//! every DAC's EEPROM with its vent code (polling RDY/BSY) unless it holds it.

mod probe;

use core::fmt;

use embedded_hal::delay::DelayNs;
use embedded_hal::i2c::I2c;

use crate::config::{Chip, RigConfig};
use crate::drivers::Routed;
use crate::error::{Error, Part, Result};
use crate::i2c_rig::{
    Backend, Builder, EepromCheck, I2cRig, InputReading, OpenBuses, SensorReading, StartOptions,
};
use crate::traits::Rig;

/// The lowest tick rate a check takes (Hz).
pub const RATE_HZ_MIN: f64 = 0.1;
/// The highest tick rate a check takes (Hz).
pub const RATE_HZ_MAX: f64 = 1000.0;

/// What `rig check` does.
#[derive(Debug, Clone, PartialEq)]
pub struct RigCheckRequest {
    /// The rig.
    pub config: RigConfig,
    /// What the start may skip.
    pub start: StartOptions,
    /// The control rate the ticks must fit (Hz): each tick has one period, 1 / rate.
    pub rate_hz: f64,
    /// How many ticks to time.
    pub timing_ticks: u32,
}

impl RigCheckRequest {
    /// Checks `config` with the full start and 20 ticks at the default
    /// control rate ([`rispa_core::defaults::RATE_HZ`]).
    pub fn new(config: RigConfig) -> Self {
        Self {
            config,
            start: StartOptions::default(),
            rate_hz: rispa_core::defaults::RATE_HZ,
            timing_ticks: 20,
        }
    }

    /// The period of one tick (s).
    pub fn period_secs(&self) -> f64 {
        1.0 / self.rate_hz
    }

    /// Checks the rate.
    ///
    /// # Errors
    /// [`Error::Options`] unless [`RATE_HZ_MIN`] ≤ `rate_hz` ≤ [`RATE_HZ_MAX`].
    pub fn validate(&self) -> Result<()> {
        if (RATE_HZ_MIN..=RATE_HZ_MAX).contains(&self.rate_hz) {
            Ok(())
        } else {
            Err(Error::Options {
                message: format!(
                    "`rate_hz` = {} is not allowed: give a control rate from {RATE_HZ_MIN} to {RATE_HZ_MAX} Hz",
                    self.rate_hz
                ),
            })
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
    /// What was found, and how far it identifies the chip.
    pub detail: String,
}

/// How long whole control ticks took on the backend's clock.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct TickTiming {
    /// Ticks timed.
    pub ticks: u32,
    /// The rate they ran at (Hz).
    pub rate_hz: f64,
    /// The budget of one tick, its period (s).
    pub period_secs: f64,
    /// Mean tick (s).
    pub mean_secs: f64,
    /// Longest tick (s).
    pub max_secs: f64,
}

impl TickTiming {
    /// Whether every tick fits its period.
    pub fn fits(&self) -> bool {
        self.max_secs <= self.period_secs
    }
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
    /// What the start warned about (an override used, an ADC recovered).
    pub warnings: Vec<String>,
    /// Every input after the vent.
    pub inputs: Vec<InputReading>,
    /// Every range sensor, read once after the vent.
    pub sensors: Vec<SensorReading>,
    /// Per channel: whether venting it worked.
    pub vented: Vec<std::result::Result<(), String>>,
    /// The timing of whole control ticks.
    pub timing: Option<TickTiming>,
    /// What the rig noted while it ran (retries absorbed, a sensor set up again).
    pub notes: Vec<String>,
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
        for w in &self.warnings {
            writeln!(f, "start: warning: {w}")?;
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
        if !self.sensors.is_empty() {
            writeln!(f, "range sensors (counts):")?;
            for r in &self.sensors {
                match &r.counts {
                    Ok(c) => writeln!(f, "  channel {} {c:>8}", r.channel)?,
                    Err(e) => writeln!(f, "  channel {} FAIL {e}", r.channel)?,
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
                "tick (read every sensor and input, write every DAC): mean {:.2} ms, max {:.2} ms over {} ticks at {} Hz, budget {:.2} ms: {}",
                t.mean_secs * 1e3,
                t.max_secs * 1e3,
                t.ticks,
                t.rate_hz,
                t.period_secs * 1e3,
                if t.fits() { "fits" } else { "does NOT fit" }
            )?;
        }
        for n in &self.notes {
            writeln!(f, "note: {n}")?;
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

/// Runs `rig check` on `backend`; see the [module documentation](self).
///
/// # Errors
/// An invalid request (the rate) or configuration, or a bus that cannot be
/// opened; every mismatch on the bus is in [`RigCheckReport::problems`] instead.
pub fn check_rig<B: Backend>(request: &RigCheckRequest, backend: &mut B) -> Result<RigCheckReport> {
    request.validate()?;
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
        warnings: Vec::new(),
        inputs: Vec::new(),
        sensors: Vec::new(),
        vented: Vec::new(),
        timing: None,
        notes: Vec::new(),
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
            report.warnings = start.warnings;
            read_and_vent(&mut rig, &mut report);
            read_sensors(&mut rig, &mut report);
            report.timing = time_ticks(&mut rig, backend, request, &mut report);
            report.notes.extend(rig.take_notes());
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
            routed.with(|b| Ok(probe::probe(b, &spec, config)))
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
    report.notes.extend(buses.notes().take());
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

/// Reads every range sensor of the open `rig` once, into `report`.
fn read_sensors<I: I2c + Send + 'static, D: DelayNs + Send + 'static>(
    rig: &mut I2cRig<I, D>,
    report: &mut RigCheckReport,
) {
    report.sensors = rig.read_sensors();
    for r in &report.sensors {
        if let Err(e) = &r.counts {
            report
                .problems
                .push(format!("channel {} {}: {e}", r.channel, Part::RangeSensor));
        }
    }
}

/// Runs `request.timing_ticks` control ticks at `request.rate_hz` on the
/// backend's clock (see the [module documentation](self)); a tick that
/// fails ends the timing, and it, a sample invalid in a tick and a tick
/// longer than the period join the problems of `report`.
fn time_ticks<B: Backend>(
    rig: &mut I2cRig<B::Bus, B::Delay>,
    backend: &mut B,
    request: &RigCheckRequest,
    report: &mut RigCheckReport,
) -> Option<TickTiming> {
    let period_secs = request.period_secs();
    let vent_pa = vec![0.0; rig.n_channels()];
    let mut invalid_ticks = vec![0u32; rig.n_channels()];
    let mut delay = backend.delay();
    let mut ticks_secs = Vec::new();
    for k in 0..request.timing_ticks {
        let t0_secs = backend.now_secs();
        let reading = match rig.read_all() {
            Ok(reading) => reading,
            Err(e) => {
                report.problems.push(format!("tick {k}: read_all: {e}"));
                break;
            }
        };
        for (i, counts) in reading.counts.iter().enumerate() {
            if counts.is_none() {
                invalid_ticks[i] += 1;
            }
        }
        if let Err(e) = rig.command_all(&vent_pa) {
            report.problems.push(format!("tick {k}: command_all: {e}"));
            break;
        }
        let tick_secs = backend.now_secs() - t0_secs;
        ticks_secs.push(tick_secs);
        if tick_secs < period_secs {
            // Below the period, at most 10 s (the rate is at least 0.1 Hz): fits in u32 µs.
            delay.delay_us(((period_secs - tick_secs) * 1e6).round() as u32);
        }
    }
    for (i, &n) in invalid_ticks.iter().enumerate() {
        if n > 0 {
            report.problems.push(format!(
                "channel {i} {}: no valid sample in {n} of {} ticks (see the notes)",
                Part::RangeSensor,
                ticks_secs.len()
            ));
        }
    }
    if ticks_secs.is_empty() {
        return None;
    }
    let timing = TickTiming {
        ticks: ticks_secs.len() as u32,
        rate_hz: request.rate_hz,
        period_secs,
        mean_secs: ticks_secs.iter().sum::<f64>() / ticks_secs.len() as f64,
        max_secs: ticks_secs.iter().copied().fold(0.0, f64::max),
    };
    if !timing.fits() {
        report.problems.push(format!(
            "a tick (every read and write of the rig) takes up to {:.1} ms (mean {:.1} ms), more than its {:.1} ms budget at {} Hz: it does not fit; lower the rate, or raise the ADCs' data_rate_sps or the bus speed",
            timing.max_secs * 1e3,
            timing.mean_secs * 1e3,
            period_secs * 1e3,
            request.rate_hz
        ));
    }
    Some(timing)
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim_bus::{SimBackend, SimOptions, SimWorld};
    use crate::MockConfig;

    /// `rig check` on the simulated bus of `toml` with `faults`, at `rate_hz`.
    fn check(toml: &str, faults: &[&str], rate_hz: f64) -> Result<RigCheckReport> {
        let config = RigConfig::from_toml_str(toml)?;
        let options = SimOptions {
            faults: faults.iter().map(|f| f.parse()).collect::<Result<_>>()?,
            ..SimOptions::default()
        };
        let mock = MockConfig::paper(config.n_channels(), 3);
        let mut backend = SimBackend::new(SimWorld::new(&config, mock, &options)?);
        let request = RigCheckRequest {
            rate_hz,
            ..RigCheckRequest::new(config)
        };
        check_rig(&request, &mut backend)
    }

    fn slow_adcs() -> String {
        RigConfig::EXAMPLE_TOML.replace("data_rate_sps = 860", "data_rate_sps = 8")
    }

    #[test]
    fn both_examples_pass_and_every_device_says_how_far_it_is_identified() {
        for toml in [RigConfig::EXAMPLE_TOML, RigConfig::DUAL_EXAMPLE_TOML] {
            let report = check(toml, &[], 20.0).unwrap();
            assert!(report.ok(), "{report}");
            let timing = report.timing.unwrap();
            assert_eq!((timing.ticks, timing.rate_hz), (20, 20.0));
            assert!(timing.fits(), "{timing:?}");
            assert_eq!(report.sensors.len(), 5);
            assert!(report.sensors.iter().all(|s| s.counts.is_ok()));
            for d in &report.devices {
                let expected = match d.chip {
                    Chip::Ads1115 => {
                        "cannot be identified as an ADS1115 beyond its config register"
                    }
                    Chip::Vcnl4010 => "product ID 0x21, config_lock set",
                    Chip::Mcp4725 => "DAC register takes the vent code",
                    Chip::Tca9548a => "each of ports 0 … 7",
                    Chip::Expander(_) => "IOCON alike",
                };
                assert!(d.detail.contains(expected), "{}: {}", d.device, d.detail);
            }
        }
    }

    #[test]
    fn a_tick_of_8_sps_adcs_does_not_fit_20_hz_and_fails_the_check() {
        // Five inputs at 8 samples/s: each conversion alone is 125 ms, so one
        // tick takes more than 625 ms against a 50 ms period.
        let report = check(&slow_adcs(), &[], 20.0).unwrap();
        assert!(!report.ok());
        let timing = report.timing.unwrap();
        assert!(!timing.fits());
        assert!(timing.max_secs > 5.0 * 0.125, "{timing:?}");
        assert_eq!(timing.period_secs, 0.05);
        assert_eq!(report.problems.len(), 1, "{:?}", report.problems);
        assert!(
            report.problems[0].contains("does not fit")
                && report.problems[0].contains("50.0 ms budget at 20 Hz"),
            "{:?}",
            report.problems
        );
        assert!(report.to_string().contains("does NOT fit"), "{report}");
        // At 1 Hz the same tick (5 × 1.1 × 125 ms and the bus) fits its second.
        let report = check(&slow_adcs(), &[], 1.0).unwrap();
        assert!(report.ok(), "{report}");
    }

    #[test]
    fn a_sensor_stuck_not_ready_fails_the_check_naming_it() {
        let report = check(
            RigConfig::EXAMPLE_TOML,
            &["never-ready:0x70.2/0x13@0"],
            20.0,
        )
        .unwrap();
        assert!(!report.ok());
        assert!(report.sensors[2].counts.is_err());
        assert!(
            report
                .problems
                .iter()
                .any(|p| p.starts_with("channel 2 range sensor: ") && p.contains("no result")),
            "{:?}",
            report.problems
        );
    }

    #[test]
    fn another_part_at_an_adc_or_mux_address_fails_its_probe() {
        let report = check(RigConfig::EXAMPLE_TOML, &["wrong-id:0x70.5/0x48"], 20.0).unwrap();
        let bad: Vec<&DeviceCheck> = report.devices.iter().filter(|d| !d.ok).collect();
        assert_eq!(bad.len(), 4, "the four inputs of 0x48: {report}");
        assert!(bad
            .iter()
            .all(|d| d.chip == Chip::Ads1115 && d.detail.contains("not an ADS1115")));
        assert!(report.timing.is_none(), "the rig is not opened");
        let report = check(RigConfig::EXAMPLE_TOML, &["wrong-id:0x70"], 20.0).unwrap();
        assert!(
            report.devices[0].detail.contains("not an 8-port TCA9548A"),
            "{report}"
        );
    }

    #[test]
    fn an_adc_in_continuous_mode_and_a_sensor_reset_are_recovered_and_noted() {
        let report = check(
            RigConfig::EXAMPLE_TOML,
            &["continuous:0x70.5/0x49", "sensor-reset:0x70.1/0x13@2.0"],
            20.0,
        )
        .unwrap();
        assert!(report.ok(), "{report}");
        let adc = report
            .devices
            .iter()
            .find(|d| d.device.contains("channel 4 feedback ADC"))
            .unwrap();
        assert!(
            adc.detail.contains("continuous mode, now single-shot"),
            "{}",
            adc.detail
        );
        assert!(
            report
                .notes
                .iter()
                .any(|n| n.starts_with("channel 1: ") && n.contains("the sensor was reset")),
            "{:?}",
            report.notes
        );
    }

    #[test]
    fn a_rate_out_of_range_is_refused_before_the_bus() {
        for rate_hz in [0.0, -20.0, 0.05, 1001.0, f64::NAN, f64::INFINITY] {
            let err = check(RigConfig::EXAMPLE_TOML, &[], rate_hz).unwrap_err();
            assert!(
                matches!(&err, Error::Options { message } if message.starts_with("`rate_hz` = ")),
                "{err}"
            );
        }
    }
}
