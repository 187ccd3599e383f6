//! [`I2cRig`]: the real rig, built from a [`RigConfig`] over shared, retrying I2C buses.
//!
//! **Start-up, in order** ([`I2cRig::open`]): every valve of every channel is
//! put in its safe state at once (an MCP4725 powers up at whatever code its
//! EEPROM holds, and holds the last code if a host died); then every DAC's
//! EEPROM is read back and the start is refused when it does not hold the
//! vent code (`rispa rig prepare` writes it; [`StartOptions`] can override
//! the check); then every ADS1115 input is put in single-shot mode and its
//! config register read back ([`Ads1115::init`]: a chip another program
//! left converting continuously is recovered, with a warning in the
//! [`StartReport`]); then the range sensors are set up; then the self-test waits
//! `start.self_test_settle_secs` and checks that every pressure input reads
//! 0 kPa within `start.self_test_tolerance_kpa`.
//!
//! **Buses.** Each bus is opened once and shared ([`SharedBus`]); every
//! transaction goes through a [`RetryBus`] (bounded, logged retries, the
//! `[retry]` table). The notes of absorbed retries are drained by
//! [`Rig::take_notes`], so that a replay records them; so are the drivers'
//! recoveries: a range sensor found reset and set up again
//! ([`Vcnl4010::read_proximity`]), an ADC found in continuous mode.

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};

use embedded_hal::delay::DelayNs;
use embedded_hal::i2c::I2c;
use rispa_core::units::kpa_to_pa;

use crate::bus::{BusNotes, RetryBus, SharedBus};
use crate::config::{
    AdcConfig, ChannelConfig, DacConfig, MuxPortConfig, OutputLocation, RigConfig, StartConfig,
    ValvePlan,
};
use crate::drivers::{
    AdcInput, Ads1115, Expander, I2cValve, Mcp4725, MuxReset, MuxRoute, Regulator, Routed,
    SensorOnMux, Tca9548a, ValveDac, ValveFeedback, Vcnl4010,
};
use crate::error::{Error, Part, Result};
use crate::gpio::{DigitalOutput, ExpanderPin, SharedExpander, SharedOutput};
use crate::safety::SafeRig;
use crate::traits::{RangeSensor, Rig, RigReading};

/// The bus type every driver of an [`I2cRig`] talks through.
pub type RigBus<I, D> = SharedBus<RetryBus<I, D>>;
/// The rig bus of a backend.
type BackendBus<B> = RigBus<<B as Backend>::Bus, <B as Backend>::Delay>;
/// A valve feedback input on the rig bus of a backend, behind its mux route.
type RoutedFeedback<B> = Routed<BackendBus<B>, ValveFeedback<BackendBus<B>, <B as Backend>::Delay>>;

/// What a rig is built on: buses, delays, GPIO lines and a clock.
pub trait Backend {
    /// The raw bus.
    type Bus: I2c + Send + 'static;
    /// The delay provider.
    type Delay: DelayNs + Send + 'static;

    /// Opens the bus device `path`.
    ///
    /// # Errors
    /// [`Error::BusOpen`] or [`Error::BusBusy`].
    fn open_bus(&mut self, path: &str) -> Result<Self::Bus>;

    /// A new delay provider.
    fn delay(&mut self) -> Self::Delay;

    /// Opens a GPIO line as an output, released.
    ///
    /// # Errors
    /// [`Error::Device`]; by default, every line is refused.
    fn open_line(
        &mut self,
        chip: &str,
        line: u32,
        active_low: bool,
    ) -> Result<Box<dyn DigitalOutput>> {
        let _ = active_low;
        Err(Error::Device {
            what: "GPIO line",
            path: format!("{chip} line {line}"),
            message: "this backend has no GPIO lines (build with the linux feature, or use an expander pin)".into(),
        })
    }

    /// Seconds on a monotonic clock (the simulated one for a simulated bus).
    fn now_secs(&mut self) -> f64;
}

/// A [`Backend`] from two closures (buses and delays), on the wall clock; no GPIO lines.
pub struct FnBackend<F, G> {
    open: F,
    make_delay: G,
    start: std::time::Instant,
}

impl<F, G> FnBackend<F, G> {
    /// `open` opens a bus by path, `make_delay` makes a delay.
    pub fn new(open: F, make_delay: G) -> Self {
        Self {
            open,
            make_delay,
            start: std::time::Instant::now(),
        }
    }
}

impl<I, D, F, G> Backend for FnBackend<F, G>
where
    I: I2c + Send + 'static,
    D: DelayNs + Send + 'static,
    F: FnMut(&str) -> Result<I>,
    G: FnMut() -> D,
{
    type Bus = I;
    type Delay = D;
    fn open_bus(&mut self, path: &str) -> Result<I> {
        (self.open)(path)
    }
    fn delay(&mut self) -> D {
        (self.make_delay)()
    }
    fn now_secs(&mut self) -> f64 {
        self.start.elapsed().as_secs_f64()
    }
}

/// What a start may skip.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StartOptions {
    /// Start even when a DAC's EEPROM does not hold its vent code (logged as a warning).
    pub allow_unprepared_eeprom: bool,
    /// Skip the self-test (the inputs reading 0 kPa after the vent).
    pub skip_self_test: bool,
}

/// One DAC's EEPROM as the start found it.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct EepromCheck {
    /// The channel.
    pub channel: usize,
    /// The DAC's part.
    pub part: Part,
    /// Its address.
    pub address: u8,
    /// The code the EEPROM holds.
    pub eeprom_code: u16,
    /// The vent code.
    pub vent_code: u16,
    /// Whether they agree (and the output powers up on).
    pub ok: bool,
}

/// One pressure input read by the self-test or a check.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct InputReading {
    /// The channel.
    pub channel: usize,
    /// The input's part (a monitor or the SPA sensor).
    pub part: Part,
    /// What it read (Pa), or why it could not.
    pub pressure_pa: std::result::Result<f64, String>,
}

/// What a start did.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct StartReport {
    /// Every DAC's EEPROM.
    pub eeprom: Vec<EepromCheck>,
    /// Every input after the vent (empty when the self-test was skipped).
    pub self_test: Vec<InputReading>,
    /// Warnings (an override used).
    pub warnings: Vec<String>,
}

/// One channel of an [`I2cRig`]: its valves and its range sensor.
pub struct I2cChannel<I, D> {
    valve: I2cValve<RigBus<I, D>, D>,
    sensor: SensorOnMux<RigBus<I, D>, D>,
    /// Whether the sensor answered last time (to log changes, not every sample).
    sensor_answering: bool,
}

impl<I: I2c, D: DelayNs> I2cChannel<I, D> {
    /// The valves.
    pub fn valve(&self) -> &I2cValve<RigBus<I, D>, D> {
        &self.valve
    }

    /// The range sensor.
    pub fn sensor(&self) -> &SensorOnMux<RigBus<I, D>, D> {
        &self.sensor
    }
}

/// A rig of valve channels (either topology) and VCNL4010 range sensors, as
/// a [`RigConfig`] describes; see the [module documentation](self).
///
/// It does not check the valve range: wrap it in a [`SafeRig`]
/// ([`I2cRig::into_safe`]) before commanding anything.
///
/// On a bus with more than one mux, every use of a port ends by
/// disconnecting it (see [`MuxRoute::new`]); with one mux, ports stay
/// connected until the next select, which saves a write per use.
pub struct I2cRig<I, D> {
    name: String,
    valve: crate::traits::ValveDynamics,
    channels: Vec<I2cChannel<I, D>>,
    notes: BusNotes,
    tick: Option<Box<dyn FnMut() -> Result<()> + Send>>,
    /// The last vent failed on some channel: the watchdog must stay armed.
    vent_failed: bool,
}

impl<I, D> Drop for I2cRig<I, D> {
    /// A rig whose last vent failed leaves its watchdog running: the tick
    /// (which owns the watchdog, whose own drop would send the magic close)
    /// is leaked, so the kernel resets the board after its timeout and the
    /// relay rail it drops cuts the valves (see docs/rig.md). Every other
    /// end closes the watchdog cleanly.
    fn drop(&mut self) {
        if self.vent_failed {
            if let Some(tick) = self.tick.take() {
                log::error!(
                    "the last vent failed: the watchdog is left armed, the board resets after its timeout"
                );
                std::mem::forget(tick);
            }
        }
    }
}

/// The buses of a configuration, opened once, with their notes.
pub struct OpenBuses<I, D> {
    buses: BTreeMap<String, (RigBus<I, D>, bool)>,
    notes: BusNotes,
}

impl<I: I2c, D: DelayNs> OpenBuses<I, D> {
    /// Opens every bus of `config` with `backend`, each behind a [`RetryBus`].
    ///
    /// # Errors
    /// The backend's error.
    pub fn open<B: Backend<Bus = I, Delay = D>>(
        config: &RigConfig,
        backend: &mut B,
    ) -> Result<Self> {
        let notes = BusNotes::default();
        let mut buses = BTreeMap::new();
        for path in config.buses()? {
            let release_after = config.muxes_on_bus(&path).len() > 1;
            let raw = backend.open_bus(&path)?;
            let retry = RetryBus::new(
                raw,
                backend.delay(),
                config.retry.attempts,
                config.retry.backoff_us,
                notes.clone(),
            );
            buses.insert(path, (SharedBus::new(retry), release_after));
        }
        Ok(Self { buses, notes })
    }

    /// The bus at `path` and whether its routes release their port after use.
    ///
    /// # Errors
    /// [`Error::Config`] for a bus that was not opened.
    pub fn get(&self, path: &str) -> Result<(RigBus<I, D>, bool)> {
        self.buses
            .get(path)
            .cloned()
            .ok_or_else(|| Error::config(format!("bus {path} was not opened")))
    }

    /// The notes of absorbed retries.
    pub fn notes(&self) -> &BusNotes {
        &self.notes
    }
}

/// Builds routes, outputs and drivers of a configuration over open buses.
pub struct Builder<'a, B: Backend> {
    config: &'a RigConfig,
    backend: &'a mut B,
    buses: &'a OpenBuses<B::Bus, B::Delay>,
    expanders: BTreeMap<String, SharedExpander<BackendBus<B>>>,
    resets: BTreeMap<(String, u8), SharedOutput>,
}

impl<'a, B: Backend> Builder<'a, B> {
    /// A builder over `buses`.
    pub fn new(
        config: &'a RigConfig,
        backend: &'a mut B,
        buses: &'a OpenBuses<B::Bus, B::Delay>,
    ) -> Self {
        Self {
            config,
            backend,
            buses,
            expanders: BTreeMap::new(),
            resets: BTreeMap::new(),
        }
    }

    /// The backend.
    pub fn backend(&mut self) -> &mut B {
        self.backend
    }

    /// The route to `mux` on `bus_path` (none without a mux), verified as its `[[mux]]` says.
    ///
    /// # Errors
    /// A bad address or port, or a reset line that cannot be opened.
    pub fn route(
        &mut self,
        bus_path: &str,
        mux: Option<MuxPortConfig>,
    ) -> Result<Option<MuxRoute<BackendBus<B>>>> {
        let Some(m) = mux else { return Ok(None) };
        let (bus, release_after) = self.buses.get(bus_path)?;
        let route = MuxRoute::new(Tca9548a::new(bus, m.address)?, m.port, release_after)?;
        let settings = self.config.mux_config(bus_path, m.address);
        let verify = settings.is_none_or(|s| s.verify_select);
        if !verify {
            return Ok(Some(route));
        }
        let reset = match settings.and_then(|s| s.reset.clone()) {
            Some(output) => {
                let key = (bus_path.to_string(), m.address);
                let line = match self.resets.get(&key) {
                    Some(line) => Arc::clone(line),
                    None => {
                        let line: SharedOutput = Arc::new(Mutex::new(self.output(&output)?));
                        self.resets.insert(key, Arc::clone(&line));
                        line
                    }
                };
                Some(MuxReset::new(line, Box::new(self.backend.delay())))
            }
            None => None,
        };
        Ok(Some(route.verified(reset)))
    }

    /// The digital output `output` describes, released.
    ///
    /// # Errors
    /// The expander's or the line's error.
    pub fn output(
        &mut self,
        output: &crate::config::OutputConfig,
    ) -> Result<Box<dyn DigitalOutput>> {
        let mut line: Box<dyn DigitalOutput> = match output.location(self.config)? {
            OutputLocation::Expander { expander, pin } => {
                let shared = match self.expanders.get(&expander.name) {
                    Some(shared) => Arc::clone(shared),
                    None => {
                        let bus_path = self
                            .config
                            .bus_of(&expander.bus, &expander.name)?
                            .to_string();
                        let (bus, _) = self.buses.get(&bus_path)?;
                        let route = self.route(&bus_path, expander.mux)?;
                        let mut routed = Routed::with_route(
                            route,
                            Expander::new(bus, expander.part, expander.address)?,
                        );
                        routed.with(|e| e.init())?;
                        let shared = Arc::new(Mutex::new(routed));
                        self.expanders
                            .insert(expander.name.clone(), Arc::clone(&shared));
                        shared
                    }
                };
                Box::new(ExpanderPin::new(
                    shared,
                    expander.name.clone(),
                    pin,
                    output.active_low,
                ))
            }
            OutputLocation::Gpio { chip, line } => {
                self.backend.open_line(chip, line, output.active_low)?
            }
        };
        line.set_asserted(false)?;
        Ok(line)
    }

    /// Channel `i`'s valves, as its topology says (no bus traffic).
    ///
    /// # Errors
    /// A channel whose tables do not make a valve; a bad address,
    /// setting, calibration or route, wrapped in [`Error::Channel`].
    pub fn valve(&mut self, i: usize, ch: &ChannelConfig) -> Result<BackendValve<B>> {
        let at = |part: Part| move |e: Error| e.on_channel(i, part);
        let valve = match ch.valve(i)? {
            ValvePlan::Bipolar { dac, monitor } => I2cValve::bipolar(
                self.dac(dac, "dac").map_err(at(Part::ValveDac))?,
                self.input(monitor, "monitor")
                    .map_err(at(Part::FeedbackAdc))?,
            ),
            ValvePlan::DualRegulator {
                vacuum_dac,
                vacuum_monitor,
                pressure_dac,
                pressure_monitor,
                selector,
            } => I2cValve::dual(
                Regulator {
                    dac: self
                        .dac(vacuum_dac, "vacuum_dac")
                        .map_err(at(Part::VacuumDac))?,
                    monitor: self
                        .input(vacuum_monitor, "vacuum_monitor")
                        .map_err(at(Part::VacuumMonitor))?,
                },
                Regulator {
                    dac: self
                        .dac(pressure_dac, "pressure_dac")
                        .map_err(at(Part::PressureDac))?,
                    monitor: self
                        .input(pressure_monitor, "pressure_monitor")
                        .map_err(at(Part::PressureMonitor))?,
                },
                self.output(selector).map_err(at(Part::Selector))?,
            ),
        };
        match &ch.spa_sensor {
            Some(sensor) => Ok(valve.with_spa_sensor(
                self.input(sensor, "spa_sensor")
                    .map_err(at(Part::SpaSensor))?,
            )),
            None => Ok(valve),
        }
    }

    /// The valve DAC of `dac` (no bus traffic).
    ///
    /// # Errors
    /// A bad address, calibration or route.
    pub fn dac(
        &mut self,
        dac: &DacConfig,
        key: &str,
    ) -> Result<Routed<BackendBus<B>, ValveDac<BackendBus<B>>>> {
        let path = self.config.bus_of(&dac.bus, key)?.to_string();
        let (bus, _) = self.buses.get(&path)?;
        let (p0, p1) = dac.calibration_pa();
        let valve = ValveDac::new(Mcp4725::new(bus, dac.address)?, p0, p1)?;
        Ok(Routed::with_route(self.route(&path, dac.mux)?, valve))
    }

    /// The pressure input of `adc` (no bus traffic).
    ///
    /// # Errors
    /// A bad address, setting, calibration or route.
    pub fn input(&mut self, adc: &AdcConfig, key: &str) -> Result<RoutedFeedback<B>> {
        let path = self.config.bus_of(&adc.bus, key)?.to_string();
        let (bus, _) = self.buses.get(&path)?;
        let chip = Ads1115::new(bus, adc.address, self.backend.delay(), adc.to_settings()?)?;
        let feedback =
            ValveFeedback::new(chip, AdcInput::from_index(adc.input)?, adc.calibration()?);
        Ok(Routed::with_route(self.route(&path, adc.mux)?, feedback))
    }
}

/// A channel's valves on the rig bus of a backend.
type BackendValve<B> = I2cValve<BackendBus<B>, <B as Backend>::Delay>;
/// A channel on the rig bus of a backend.
type BackendChannel<B> = I2cChannel<<B as Backend>::Bus, <B as Backend>::Delay>;

/// Vents every valve at once, trying all of them.
///
/// # Errors
/// The first valve that could not be vented.
fn vent_valves<I: I2c, D: DelayNs>(valves: &mut [I2cValve<RigBus<I, D>, D>]) -> Result<()> {
    let mut first_error = None;
    for (i, valve) in valves.iter_mut().enumerate() {
        if let Err(e) = valve.vent_on_channel(i) {
            log::error!("cannot vent at start-up: {e}");
            first_error.get_or_insert(e);
        }
    }
    first_error.map_or(Ok(()), Err)
}

/// Reads back every DAC's EEPROM into `report`; one that does not hold its
/// vent code is a warning unless `require`, else the error returned (the
/// first of them) so that the start goes on to set up the sensors.
///
/// # Errors
/// A DAC without a vent code.
fn check_eeproms<I: I2c, D: DelayNs>(
    valves: &mut [I2cValve<RigBus<I, D>, D>],
    require: bool,
    report: &mut StartReport,
) -> Result<Option<Error>> {
    let mut eeprom_error = None;
    for (i, valve) in valves.iter_mut().enumerate() {
        for (part, dac) in valve.dacs_mut() {
            let vent_code = dac
                .device()
                .vent_code()
                .map_err(|e| e.on_channel(i, part))?;
            let address = dac.device().dac().address();
            let check = |eeprom_code: u16, ok: bool| EepromCheck {
                channel: i,
                part,
                address,
                eeprom_code,
                vent_code,
                ok,
            };
            match dac.with(|d| d.check_eeprom()) {
                Ok(status) => report.eeprom.push(check(status.eeprom_code, true)),
                Err(Error::EepromNotVent { found_code, .. }) if !require => {
                    let warning = format!(
                        "channel {i} {part}: the EEPROM holds code {found_code}, not the vent code {vent_code} (allowed by override; run rispa rig prepare)"
                    );
                    log::warn!("{warning}");
                    report.warnings.push(warning);
                    report.eeprom.push(check(found_code, false));
                }
                Err(e) => {
                    eeprom_error.get_or_insert(e.on_channel(i, part));
                }
            }
        }
    }
    Ok(eeprom_error)
}

/// Sets up every input's ADC ([`I2cValve::init_inputs_on_channel`]) and
/// moves the drivers' notes into `report`'s warnings; the first failure is
/// returned (every input is tried), so that the start vents and stops.
fn init_inputs<I: I2c, D: DelayNs>(
    valves: &mut [I2cValve<RigBus<I, D>, D>],
    report: &mut StartReport,
) -> Option<Error> {
    let mut first_error = None;
    for (i, valve) in valves.iter_mut().enumerate() {
        if let Err(e) = valve.init_inputs_on_channel(i) {
            log::error!("cannot set up an input at start-up: {e}");
            first_error.get_or_insert(e);
        }
        for (part, note) in valve.take_notes() {
            report.warnings.push(format!("channel {i} {part}: {note}"));
        }
    }
    first_error
}

/// One range sensor read by a check.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SensorReading {
    /// The channel.
    pub channel: usize,
    /// Its counts, or why there are none.
    pub counts: std::result::Result<u32, String>,
}

/// Sets up every channel's range sensor and pairs it with the channel's
/// valve; the first sensor that fails its init is returned beside the
/// channels (its valve vented and dropped), so that the start vents the rest.
///
/// # Errors
/// A sensor without a bus or a route.
fn open_sensors<B: Backend>(
    builder: &mut Builder<'_, B>,
    valves: Vec<BackendValve<B>>,
) -> Result<(Vec<BackendChannel<B>>, Option<Error>)> {
    let config = builder.config;
    let settings = config.sensor_settings.to_settings()?;
    let mut channels = Vec::with_capacity(config.n_channels());
    let mut sensor_error = None;
    for ((i, ch), valve) in config.channels.iter().enumerate().zip(valves) {
        let at = |e: Error| e.on_channel(i, Part::RangeSensor);
        let path = config
            .bus_of(&ch.sensor.bus, "sensor")
            .map_err(at)?
            .to_string();
        let (bus, _) = builder.buses.get(&path).map_err(at)?;
        let route = builder.route(&path, ch.sensor.mux).map_err(at)?;
        let delay = builder.backend().delay();
        match Routed::open(route, || Vcnl4010::new(bus.clone(), delay, settings)) {
            Ok(sensor) => channels.push(I2cChannel {
                valve,
                sensor,
                sensor_answering: true,
            }),
            Err(e) => {
                sensor_error.get_or_insert(at(e));
                // Keep the valve so that dropping the rig vents it.
                let mut valve = valve;
                let _ = valve.vent_on_channel(i);
            }
        }
    }
    Ok((channels, sensor_error))
}

/// Why an input's self-test `reading` fails, if it does.
fn self_test_failure(reading: &InputReading, tolerance_pa: f64, settle_secs: f64) -> Option<Error> {
    match &reading.pressure_pa {
        Ok(p) if p.abs() <= tolerance_pa => None,
        Ok(p) => Some(Error::SelfTest {
            input: format!("channel {} {}", reading.channel, reading.part),
            pressure_pa: *p,
            tolerance_pa,
            settle_secs,
        }),
        Err(message) => Some(Error::Config {
            message: format!(
                "self-test: channel {} {} cannot be read: {message}",
                reading.channel, reading.part
            ),
        }),
    }
}

impl<I: I2c + Send + 'static, D: DelayNs + Send + 'static> I2cRig<I, D> {
    /// Opens every bus of `config` once with `open_bus` and builds the rig
    /// with the configuration's start checks ([`I2cRig::open`] with default options).
    ///
    /// # Errors
    /// As [`I2cRig::open`].
    pub fn from_config(
        config: &RigConfig,
        open_bus: impl FnMut(&str) -> Result<I>,
        make_delay: impl FnMut() -> D,
    ) -> Result<Self> {
        let mut backend = FnBackend::new(open_bus, make_delay);
        Ok(Self::open(config, &mut backend, &StartOptions::default())?.0)
    }

    /// Builds the rig over `backend`: vents every valve, checks every DAC's
    /// EEPROM, sets up the range sensors, runs the self-test (see the
    /// [module documentation](self)).
    ///
    /// # Errors
    /// [`Error::Config`] for an invalid configuration (nothing opened); the
    /// backend's error; the first valve that could not be vented (after
    /// trying all of them); [`Error::EepromNotVent`] for a DAC whose EEPROM
    /// does not hold its vent code (unless allowed); an ADC whose config
    /// register does not read back ([`Error::ConfigNotKept`]) or that does
    /// not go idle; a sensor that fails its init (e.g.
    /// [`Error::WrongDevice`]); [`Error::SelfTest`]; each wrapped
    /// in [`Error::Channel`]. Every error after the first vent leaves every
    /// valve vented (the rig is dropped, which vents it again).
    pub fn open<B: Backend<Bus = I, Delay = D>>(
        config: &RigConfig,
        backend: &mut B,
        options: &StartOptions,
    ) -> Result<(Self, StartReport)> {
        config.validate()?;
        let buses = OpenBuses::open(config, backend)?;
        let mut builder = Builder::new(config, backend, &buses);
        let mut report = StartReport::default();
        for warning in config.unventable_behind_a_stuck_mux() {
            log::warn!("{warning}");
            report.warnings.push(warning);
        }

        // The valves first, vented at once; every one is tried.
        let mut valves = config
            .channels
            .iter()
            .enumerate()
            .map(|(i, ch)| builder.valve(i, ch))
            .collect::<Result<Vec<_>>>()?;
        vent_valves(&mut valves)?;

        // The EEPROMs: the power-up output must be the vent.
        let require = config.start.require_vent_eeprom && !options.allow_unprepared_eeprom;
        let eeprom_error = check_eeproms(&mut valves, require, &mut report)?;
        let input_error = init_inputs(&mut valves, &mut report);

        let (channels, sensor_error) = open_sensors(&mut builder, valves)?;
        let mut rig = Self {
            name: config.name.clone(),
            valve: config.valve.dynamics(),
            channels,
            notes: buses.notes().clone(),
            tick: None,
            vent_failed: false,
        };
        if let Some(e) = eeprom_error.or(input_error).or(sensor_error) {
            let _ = rig.vent_all();
            return Err(e);
        }

        if !options.skip_self_test && config.start.self_test_tolerance_kpa >= 0.0 {
            let delay = builder.backend().delay();
            rig.self_test(&config.start, delay, &mut report)?;
        }
        log::info!(
            "rig {}: {} channels open, all valves vented",
            config.name,
            rig.channels.len()
        );
        Ok((rig, report))
    }

    /// Waits `start.self_test_settle_secs`, then reads every input into
    /// `report`: each must read 0 kPa within `start.self_test_tolerance_kpa`.
    ///
    /// # Errors
    /// The first input out of tolerance ([`Error::SelfTest`]) or unreadable;
    /// every valve is vented again first.
    fn self_test(
        &mut self,
        start: &StartConfig,
        mut delay: D,
        report: &mut StartReport,
    ) -> Result<()> {
        let settle_secs = start.self_test_settle_secs;
        // At most 60 s (validated), so the product fits in u32 microseconds.
        delay.delay_us((settle_secs * 1e6).round() as u32);
        let tolerance_pa = kpa_to_pa(start.self_test_tolerance_kpa);
        let mut failure = None;
        for reading in self.read_inputs() {
            if let Some(e) = self_test_failure(&reading, tolerance_pa, settle_secs) {
                failure.get_or_insert(e);
            }
            report.self_test.push(reading);
        }
        if let Some(e) = failure {
            let _ = self.vent_all();
            return Err(e);
        }
        Ok(())
    }

    /// The rig's name, from the configuration.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Channel `index`, if there is one.
    pub fn channel(&self, index: usize) -> Option<&I2cChannel<I, D>> {
        self.channels.get(index)
    }

    /// Runs `tick` on every [`Rig::read_all`] (e.g. kicking a watchdog); its error fails the read.
    pub fn set_tick(&mut self, tick: Box<dyn FnMut() -> Result<()> + Send>) {
        self.tick = Some(tick);
    }

    /// Reads every pressure input of every channel (monitors and SPA sensors).
    pub fn read_inputs(&mut self) -> Vec<InputReading> {
        let mut readings = Vec::new();
        for (i, ch) in self.channels.iter_mut().enumerate() {
            for (part, result) in ch.valve.read_inputs() {
                readings.push(InputReading {
                    channel: i,
                    part,
                    pressure_pa: result.map_err(|e| e.to_string()),
                });
            }
        }
        readings
    }

    /// Takes one measurement of every range sensor, each with its error as text.
    pub fn read_sensors(&mut self) -> Vec<SensorReading> {
        let mut readings = Vec::with_capacity(self.channels.len());
        for (i, ch) in self.channels.iter_mut().enumerate() {
            let counts = ch.sensor.read_counts().map_err(|e| e.to_string());
            for note in ch.sensor.device_mut().take_notes() {
                self.notes.push(format!("channel {i}: {note}"));
            }
            readings.push(SensorReading { channel: i, counts });
        }
        readings
    }

    /// Wraps the rig in a [`SafeRig`] enforcing `limits`.
    pub fn into_safe(self, limits: crate::ValveLimits) -> SafeRig<Self> {
        SafeRig::new(self, limits)
    }
}

impl<I: I2c + Send + 'static, D: DelayNs + Send + 'static> Rig for I2cRig<I, D> {
    fn n_channels(&self) -> usize {
        self.channels.len()
    }

    /// Sends the set-points channel by channel.
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] (nothing sent), or the first channel that
    /// fails (the channels before it were updated).
    fn command_all(&mut self, pressures_pa: &[f64]) -> Result<()> {
        crate::traits::check_one_per_channel(self.channels.len(), pressures_pa)?;
        for (i, (ch, &p)) in self.channels.iter_mut().zip(pressures_pa).enumerate() {
            ch.valve.set_on_channel(i, p)?;
        }
        Ok(())
    }

    /// Per channel: one proximity measurement, then its measured pressure.
    ///
    /// A sensor that fails, or whose sample cannot be fresh, gives `None`
    /// (recorded as invalid); the change is logged once, not at every sample.
    /// A sensor found reset and set up again, an ADC found in continuous
    /// mode, leave a note for [`Rig::take_notes`].
    ///
    /// # Errors
    /// The first pressure input that cannot be read, or the tick hook's error.
    fn read_all(&mut self) -> Result<RigReading> {
        if let Some(tick) = self.tick.as_mut() {
            tick()?;
        }
        let n = self.channels.len();
        let mut reading = RigReading {
            pressure_pa: Vec::with_capacity(n),
            counts: Vec::with_capacity(n),
        };
        for (i, ch) in self.channels.iter_mut().enumerate() {
            let counts = match ch.sensor.read_counts() {
                Ok(counts) => {
                    if !ch.sensor_answering {
                        let note = format!("channel {i}: range sensor answers again");
                        log::info!("{note}");
                        self.notes.push(note);
                        ch.sensor_answering = true;
                    }
                    Some(counts)
                }
                Err(e) => {
                    if ch.sensor_answering {
                        let note = format!("channel {i}: range sensor sample invalid: {e}");
                        log::warn!("{note}");
                        self.notes.push(note);
                        ch.sensor_answering = false;
                    }
                    None
                }
            };
            for note in ch.sensor.device_mut().take_notes() {
                self.notes.push(format!("channel {i}: {note}"));
            }
            reading.counts.push(counts);
            let pressure_pa = ch.valve.read_on_channel(i);
            for (part, note) in ch.valve.take_notes() {
                self.notes.push(format!("channel {i} {part}: {note}"));
            }
            reading.pressure_pa.push(pressure_pa?);
        }
        Ok(reading)
    }

    /// Puts every channel in its safe state, trying all of them.
    ///
    /// # Errors
    /// The first channel that could not be vented.
    fn vent_all(&mut self) -> Result<()> {
        let mut first_error = None;
        for (i, ch) in self.channels.iter_mut().enumerate() {
            if let Err(e) = ch.valve.vent_on_channel(i) {
                first_error.get_or_insert(e);
            }
        }
        self.vent_failed = first_error.is_some();
        first_error.map_or(Ok(()), Err)
    }

    /// The valve feedback alone, the range sensors left out (the vent
    /// check reads it when a full reading fails).
    ///
    /// # Errors
    /// The first channel whose feedback could not be read.
    fn read_feedback(&mut self) -> Result<Vec<f64>> {
        if let Some(tick) = self.tick.as_mut() {
            tick()?;
        }
        let mut pressure_pa = Vec::with_capacity(self.channels.len());
        for (i, ch) in self.channels.iter_mut().enumerate() {
            let read = ch.valve.read_on_channel(i);
            for (part, note) in ch.valve.take_notes() {
                self.notes.push(format!("channel {i} {part}: {note}"));
            }
            pressure_pa.push(read?);
        }
        Ok(pressure_pa)
    }

    /// The configuration's `[valve]`.
    fn valve_dynamics(&self) -> crate::traits::ValveDynamics {
        self.valve
    }

    /// Kind `i2c`, the configuration's name.
    fn identity(&self) -> crate::traits::RigIdentity {
        crate::traits::RigIdentity {
            kind: "i2c".into(),
            name: self.name.clone(),
            n_channels: self.channels.len(),
            instance: String::new(),
        }
    }

    fn take_notes(&mut self) -> Vec<String> {
        self.notes.take()
    }
}

impl<I: core::fmt::Debug, D> core::fmt::Debug for I2cChannel<I, D> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("I2cChannel")
            .field("valve", &self.valve)
            .field("sensor_answering", &self.sensor_answering)
            .finish_non_exhaustive()
    }
}

impl<I: core::fmt::Debug, D> core::fmt::Debug for I2cRig<I, D> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("I2cRig")
            .field("name", &self.name)
            .field("channels", &self.channels)
            .finish_non_exhaustive()
    }
}
