//! The valves of one channel on I2C, in either topology: set-points through
//! MCP4725s, monitors through ADS1115 inputs, a selector through a digital output.
//!
//! Typical wiring: each DAC's 0 … VDD output goes through an amplifier to its
//! valve's or regulator's 0 … 10 V set-point input, and each analog monitor
//! output comes back through a divider to one ADS1115 input. Both ends are
//! linear, so each is calibrated by two points: the pressure at DAC code 0
//! and at code 4095, and the pressure at two monitor voltages. The DAC's
//! reference is its own supply, so a supply 5 % off moves every set-point
//! by 5 % of its span: calibrate at the supply the rig runs on.
//!
//! [`I2cValve`] is one channel: [`ValveKind::Bipolar`] (one proportional
//! valve for −80 … +140 kPa) or [`ValveKind::DualRegulator`] (a vacuum and a
//! pressure regulator and a 3/2 selector valve), optionally with the SPA's
//! own pressure sensor. Each defines its safe state ([`I2cValve::vent_on_channel`]).

use embedded_hal::delay::DelayNs;
use embedded_hal::i2c::I2c;

use super::ads1115::{AdcInput, Ads1115};
use super::mcp4725::{Mcp4725, MCP4725_CODE_MAX};
use super::routed::Routed;
use crate::error::{Error, Part, Result};
use crate::gpio::DigitalOutput;
use crate::linear::LinearMap;
use crate::traits::PressureChannel;

/// An MCP4725 whose code maps linearly to a valve pressure set-point.
///
/// # Examples
/// ```
/// use embedded_hal_mock::eh1::i2c::{Mock, Transaction};
/// use rispa_hw::drivers::{Mcp4725, ValveDac};
///
/// // Code 0 = −100 kPa, code 4095 = +150 kPa: 0 Pa is code 1638 = 0x666.
/// let mut bus = Mock::new(&[Transaction::write(0x62, vec![0x06, 0x66])]);
/// let mut valve = ValveDac::new(Mcp4725::new(bus.clone(), 0x62)?, -100e3, 150e3)?;
/// assert_eq!(valve.vent()?, 0x666);
/// bus.done();
/// # Ok::<(), rispa_hw::Error>(())
/// ```
#[derive(Debug)]
pub struct ValveDac<I> {
    dac: Mcp4725<I>,
    /// DAC code → pressure (Pa).
    map: LinearMap,
}

impl<I: I2c> ValveDac<I> {
    /// `dac` with the pressure at code 0 and at code 4095 (Pa); no bus traffic.
    ///
    /// The two may be in either order (an inverting amplifier is fine).
    ///
    /// # Errors
    /// [`Error::InvalidSetting`] unless both are finite and different.
    pub fn new(
        dac: Mcp4725<I>,
        pressure_at_code_0_pa: f64,
        pressure_at_code_max_pa: f64,
    ) -> Result<Self> {
        let map = LinearMap::through(
            0.0,
            pressure_at_code_0_pa,
            f64::from(MCP4725_CODE_MAX),
            pressure_at_code_max_pa,
        )?;
        Ok(Self { dac, map })
    }

    /// The DAC.
    pub fn dac(&self) -> &Mcp4725<I> {
        &self.dac
    }

    /// The lowest and highest pressure the codes 0 … 4095 express (Pa).
    pub fn pressure_range_pa(&self) -> (f64, f64) {
        let a = self.map.apply(0.0);
        let b = self.map.apply(f64::from(MCP4725_CODE_MAX));
        (a.min(b), a.max(b))
    }

    /// The pressure that `code` commands (Pa).
    pub fn pressure_for_code_pa(&self, code: u16) -> f64 {
        self.map.apply(f64::from(code))
    }

    /// The nearest code for `pressure_pa`.
    ///
    /// # Errors
    /// [`Error::DacRange`] when the pressure lies more than half a code outside
    /// the calibration (or is not finite).
    pub fn code_for_pressure(&self, pressure_pa: f64) -> Result<u16> {
        let code = self.map.invert(pressure_pa).round();
        if !(0.0..=f64::from(MCP4725_CODE_MAX)).contains(&code) {
            let (min_pa, max_pa) = self.pressure_range_pa();
            return Err(Error::DacRange {
                pressure_pa,
                min_pa,
                max_pa,
            });
        }
        // 0 <= code <= 4095 and integral, checked just above.
        Ok(code as u16)
    }

    /// Sends the set-point `pressure_pa` (fast-mode write); returns the code sent.
    ///
    /// # Errors
    /// [`Error::DacRange`] (nothing sent) or [`Error::I2c`].
    pub fn set_pressure_pa(&mut self, pressure_pa: f64) -> Result<u16> {
        let code = self.code_for_pressure(pressure_pa)?;
        self.dac.write_fast(code)?;
        Ok(code)
    }

    /// Sends 0 Pa; returns the code sent.
    ///
    /// # Errors
    /// [`Error::DacRange`] when the calibration does not cover 0 Pa, or [`Error::I2c`].
    pub fn vent(&mut self) -> Result<u16> {
        self.set_pressure_pa(0.0)
    }

    /// The DAC's five status bytes.
    ///
    /// # Errors
    /// [`Error::I2c`].
    pub fn read_status(&mut self) -> Result<super::mcp4725::Mcp4725Status> {
        self.dac.read_status()
    }

    /// The code of 0 Pa.
    ///
    /// # Errors
    /// [`Error::DacRange`] when the calibration does not cover 0 Pa.
    pub fn vent_code(&self) -> Result<u16> {
        self.code_for_pressure(0.0)
    }

    /// Stores the code of 0 Pa in the DAC's EEPROM, so that the valve powers up
    /// vented, waiting for the write and checking it ([`Mcp4725::program_eeprom`]).
    /// Once per setup: the EEPROM wears out.
    ///
    /// # Errors
    /// [`Error::DacRange`], [`Error::Timeout`], [`Error::EepromNotVent`] or [`Error::I2c`].
    pub fn store_vent_as_power_up(
        &mut self,
        delay: &mut impl embedded_hal::delay::DelayNs,
    ) -> Result<u16> {
        let code = self.vent_code()?;
        self.dac.program_eeprom(code, delay)?;
        Ok(code)
    }

    /// Reads the DAC's status and checks that its EEPROM holds the vent code
    /// with the output on; returns the status.
    ///
    /// # Errors
    /// [`Error::EepromNotVent`] (with the pressure the EEPROM code commands), or [`Error::I2c`].
    pub fn check_eeprom(&mut self) -> Result<super::mcp4725::Mcp4725Status> {
        let vent_code = self.vent_code()?;
        let status = self.dac.read_status()?;
        if status.eeprom_code != vent_code
            || status.eeprom_power_down != super::mcp4725::PowerDown::Normal
        {
            return Err(Error::EepromNotVent {
                address: self.dac.address(),
                found_code: status.eeprom_code,
                found_power_down: status.eeprom_power_down.bits(),
                vent_code,
                found_kpa: rispa_core::units::pa_to_kpa(
                    self.pressure_for_code_pa(status.eeprom_code),
                ),
            });
        }
        Ok(status)
    }
}

/// An ADS1115 input whose voltage maps linearly to the valve's measured pressure.
pub struct ValveFeedback<I, D> {
    adc: Ads1115<I, D>,
    input: AdcInput,
    /// Voltage (V) → pressure (Pa).
    map: LinearMap,
}

impl<I: I2c, D: DelayNs> ValveFeedback<I, D> {
    /// Input `input` of `adc`, with `map` from volts to pascals; no bus traffic.
    pub fn new(adc: Ads1115<I, D>, input: AdcInput, map: LinearMap) -> Self {
        Self { adc, input, map }
    }

    /// The ADC.
    pub fn adc(&self) -> &Ads1115<I, D> {
        &self.adc
    }

    /// The input.
    pub fn input(&self) -> AdcInput {
        self.input
    }

    /// Sets the ADC up for this input: single-shot, its config read back ([`Ads1115::init`]).
    ///
    /// # Errors
    /// As [`Ads1115::init`].
    pub fn init(&mut self) -> Result<()> {
        self.adc.init(self.input)
    }

    /// The ADC's recoveries since the last call ([`Ads1115::take_notes`]).
    pub fn take_notes(&mut self) -> Vec<String> {
        self.adc.take_notes()
    }

    /// One conversion (V).
    ///
    /// # Errors
    /// As [`Ads1115::read_raw`].
    pub fn read_voltage_v(&mut self) -> Result<f64> {
        self.adc.read_voltage_v(self.input)
    }

    /// One conversion, as pressure (Pa).
    ///
    /// # Errors
    /// As [`Ads1115::read_raw`].
    pub fn read_pressure_pa(&mut self) -> Result<f64> {
        let voltage_v = self.read_voltage_v()?;
        Ok(self.map.apply(voltage_v))
    }
}

/// A pressure input of a channel, possibly behind a mux.
pub type RoutedFeedback<I, D> = Routed<I, ValveFeedback<I, D>>;

/// A set-point DAC and its monitor input, each possibly behind a mux.
pub struct Regulator<I, D> {
    /// The set-point.
    pub dac: Routed<I, ValveDac<I>>,
    /// The monitor.
    pub monitor: Routed<I, ValveFeedback<I, D>>,
}

/// How a channel's valves are built; see [`crate::config::Topology`].
pub enum ValveKind<I, D> {
    /// One proportional valve for the whole range.
    Bipolar(Regulator<I, D>),
    /// A vacuum and a pressure regulator and a 3/2 selector valve.
    DualRegulator {
        /// The vacuum regulator (set-points ≤ 0).
        vacuum: Regulator<I, D>,
        /// The pressure regulator (set-points ≥ 0).
        pressure: Regulator<I, D>,
        /// The selector: asserted = the SPA on the vacuum regulator.
        selector: Box<dyn DigitalOutput>,
        /// What the selector was last set to (`None` before the first set).
        on_vacuum: Option<bool>,
    },
}

/// One valve channel (either topology), with the SPA's own pressure sensor if it has one.
pub struct I2cValve<I, D> {
    kind: ValveKind<I, D>,
    spa_sensor: Option<Routed<I, ValveFeedback<I, D>>>,
}

impl<I: I2c, D: DelayNs> I2cValve<I, D> {
    /// A bipolar channel: one valve.
    pub fn bipolar(dac: Routed<I, ValveDac<I>>, monitor: Routed<I, ValveFeedback<I, D>>) -> Self {
        Self {
            kind: ValveKind::Bipolar(Regulator { dac, monitor }),
            spa_sensor: None,
        }
    }

    /// A dual-regulator channel.
    pub fn dual(
        vacuum: Regulator<I, D>,
        pressure: Regulator<I, D>,
        selector: Box<dyn DigitalOutput>,
    ) -> Self {
        Self {
            kind: ValveKind::DualRegulator {
                vacuum,
                pressure,
                selector,
                on_vacuum: None,
            },
            spa_sensor: None,
        }
    }

    /// Adds the SPA's own pressure sensor; it becomes the channel's measured pressure.
    pub fn with_spa_sensor(mut self, sensor: Routed<I, ValveFeedback<I, D>>) -> Self {
        self.spa_sensor = Some(sensor);
        self
    }

    /// The topology and its parts.
    pub fn kind(&self) -> &ValveKind<I, D> {
        &self.kind
    }

    /// The SPA's own pressure sensor.
    pub fn spa_sensor(&self) -> Option<&Routed<I, ValveFeedback<I, D>>> {
        self.spa_sensor.as_ref()
    }

    /// Every DAC, with its part.
    pub fn dacs_mut(&mut self) -> Vec<(Part, &mut Routed<I, ValveDac<I>>)> {
        match &mut self.kind {
            ValveKind::Bipolar(r) => vec![(Part::ValveDac, &mut r.dac)],
            ValveKind::DualRegulator {
                vacuum, pressure, ..
            } => vec![
                (Part::VacuumDac, &mut vacuum.dac),
                (Part::PressureDac, &mut pressure.dac),
            ],
        }
    }

    /// Every pressure input (monitors, then the SPA sensor), with its part.
    pub fn inputs_mut(&mut self) -> Vec<(Part, &mut RoutedFeedback<I, D>)> {
        let mut inputs = match &mut self.kind {
            ValveKind::Bipolar(r) => vec![(Part::FeedbackAdc, &mut r.monitor)],
            ValveKind::DualRegulator {
                vacuum, pressure, ..
            } => vec![
                (Part::VacuumMonitor, &mut vacuum.monitor),
                (Part::PressureMonitor, &mut pressure.monitor),
            ],
        };
        if let Some(sensor) = self.spa_sensor.as_mut() {
            inputs.push((Part::SpaSensor, sensor));
        }
        inputs
    }

    /// Sets every input's ADC up ([`ValveFeedback::init`]), trying all of them.
    ///
    /// # Errors
    /// The first input that failed, as [`Error::Channel`] of `channel`.
    pub fn init_inputs_on_channel(&mut self, channel: usize) -> Result<()> {
        let mut first = None;
        for (part, input) in self.inputs_mut() {
            if let Err(e) = input.with(|fb| fb.init()) {
                first.get_or_insert(e.on_channel(channel, part));
            }
        }
        first.map_or(Ok(()), Err)
    }

    /// Every input's recoveries since the last call, each with its part.
    pub fn take_notes(&mut self) -> Vec<(Part, String)> {
        self.inputs_mut()
            .into_iter()
            .flat_map(|(part, input)| {
                input
                    .device_mut()
                    .take_notes()
                    .into_iter()
                    .map(move |note| (part, note))
            })
            .collect()
    }

    /// Puts the channel in its safe state, trying every part even when one fails.
    ///
    /// Bipolar: the DAC at the code of 0 kPa. Dual: the pressure DAC at its
    /// vent code, the selector released (the SPA on the pressure regulator,
    /// which relieves to atmosphere at 0 kPa), the vacuum DAC at its vent
    /// code, in that order, so that each step leaves the SPA no worse.
    ///
    /// # Errors
    /// The first part that failed, as [`Error::Channel`] of `channel`.
    pub fn vent_on_channel(&mut self, channel: usize) -> Result<()> {
        let mut first: Option<Error> = None;
        let mut note = |r: Result<()>, part: Part| {
            if let Err(e) = r {
                log::error!("channel {channel} {part}: vent failed: {e}");
                first.get_or_insert(e.on_channel(channel, part));
            }
        };
        match &mut self.kind {
            ValveKind::Bipolar(r) => note(r.dac.with(|d| d.vent().map(drop)), Part::ValveDac),
            ValveKind::DualRegulator {
                vacuum,
                pressure,
                selector,
                on_vacuum,
            } => {
                note(pressure.dac.with(|d| d.vent().map(drop)), Part::PressureDac);
                let released = selector.set_asserted(false);
                *on_vacuum = if released.is_ok() { Some(false) } else { None };
                note(released, Part::Selector);
                note(vacuum.dac.with(|d| d.vent().map(drop)), Part::VacuumDac);
            }
        }
        first.map_or(Ok(()), Err)
    }

    /// Sets the pressure (Pa) and says which part failed.
    ///
    /// Dual: a negative pressure goes to the vacuum regulator, anything else
    /// to the pressure regulator. On a change of side the new regulator is
    /// set first, then the selector switches, then the old one is vented.
    ///
    /// # Errors
    /// The failing part's error, as [`Error::Channel`] of `channel`.
    pub fn set_on_channel(&mut self, channel: usize, pressure_pa: f64) -> Result<()> {
        let on = |part: Part| move |e: Error| e.on_channel(channel, part);
        match &mut self.kind {
            ValveKind::Bipolar(r) => r
                .dac
                .with(|d| d.set_pressure_pa(pressure_pa))
                .map(drop)
                .map_err(on(Part::ValveDac)),
            ValveKind::DualRegulator {
                vacuum,
                pressure,
                selector,
                on_vacuum,
            } => {
                let want_vacuum = pressure_pa < 0.0;
                let (active, active_part, idle, idle_part) = if want_vacuum {
                    (vacuum, Part::VacuumDac, pressure, Part::PressureDac)
                } else {
                    (pressure, Part::PressureDac, vacuum, Part::VacuumDac)
                };
                active
                    .dac
                    .with(|d| d.set_pressure_pa(pressure_pa))
                    .map_err(on(active_part))?;
                if *on_vacuum != Some(want_vacuum) {
                    *on_vacuum = None;
                    selector
                        .set_asserted(want_vacuum)
                        .map_err(on(Part::Selector))?;
                    *on_vacuum = Some(want_vacuum);
                    idle.dac
                        .with(|d| d.vent().map(drop))
                        .map_err(on(idle_part))?;
                }
                Ok(())
            }
        }
    }

    /// Reads the channel's measured pressure (Pa): the SPA sensor if there is
    /// one, else the monitor of the valve (bipolar) or of the selected
    /// regulator (dual; the pressure regulator before the first command).
    ///
    /// # Errors
    /// The input's error, as [`Error::Channel`] of `channel`.
    pub fn read_on_channel(&mut self, channel: usize) -> Result<f64> {
        if let Some(sensor) = self.spa_sensor.as_mut() {
            return sensor
                .with(|fb| fb.read_pressure_pa())
                .map_err(|e| e.on_channel(channel, Part::SpaSensor));
        }
        let (monitor, part) = match &mut self.kind {
            ValveKind::Bipolar(r) => (&mut r.monitor, Part::FeedbackAdc),
            ValveKind::DualRegulator {
                vacuum,
                on_vacuum: Some(true),
                ..
            } => (&mut vacuum.monitor, Part::VacuumMonitor),
            ValveKind::DualRegulator { pressure, .. } => {
                (&mut pressure.monitor, Part::PressureMonitor)
            }
        };
        monitor
            .with(|fb| fb.read_pressure_pa())
            .map_err(|e| e.on_channel(channel, part))
    }

    /// Reads every pressure input of the channel (monitors and SPA sensor), each with its part.
    pub fn read_inputs(&mut self) -> Vec<(Part, Result<f64>)> {
        let mut readings = Vec::new();
        match &mut self.kind {
            ValveKind::Bipolar(r) => {
                readings.push((
                    Part::FeedbackAdc,
                    r.monitor.with(|fb| fb.read_pressure_pa()),
                ));
            }
            ValveKind::DualRegulator {
                vacuum, pressure, ..
            } => {
                readings.push((
                    Part::VacuumMonitor,
                    vacuum.monitor.with(|fb| fb.read_pressure_pa()),
                ));
                readings.push((
                    Part::PressureMonitor,
                    pressure.monitor.with(|fb| fb.read_pressure_pa()),
                ));
            }
        }
        if let Some(sensor) = self.spa_sensor.as_mut() {
            readings.push((Part::SpaSensor, sensor.with(|fb| fb.read_pressure_pa())));
        }
        readings
    }
}

impl<I: I2c, D: DelayNs> PressureChannel for I2cValve<I, D> {
    fn set_pressure_pa(&mut self, pressure_pa: f64) -> Result<()> {
        self.set_on_channel(0, pressure_pa).map_err(|e| match e {
            Error::Channel { cause, .. } => *cause,
            other => other,
        })
    }

    fn read_pressure_pa(&mut self) -> Result<f64> {
        self.read_on_channel(0).map_err(|e| match e {
            Error::Channel { cause, .. } => *cause,
            other => other,
        })
    }
}

impl<I: core::fmt::Debug, D> core::fmt::Debug for ValveFeedback<I, D> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("ValveFeedback")
            .field("adc", &self.adc)
            .field("input", &self.input)
            .field("map", &self.map)
            .finish()
    }
}

impl<I: core::fmt::Debug, D> core::fmt::Debug for I2cValve<I, D> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let kind = match &self.kind {
            ValveKind::Bipolar(_) => "bipolar",
            ValveKind::DualRegulator { .. } => "dual-regulator",
        };
        f.debug_struct("I2cValve")
            .field("kind", &kind)
            .field("spa_sensor", &self.spa_sensor.is_some())
            .finish_non_exhaustive()
    }
}
