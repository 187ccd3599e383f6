//! A proportional valve on I2C: set-point through an MCP4725, feedback through an ADS1115.
//!
//! Typical wiring: the DAC's 0 … 5 V output goes through an amplifier to the
//! valve's 0 … 10 V set-point input, and the valve's analog pressure output
//! comes back through a divider to one ADS1115 input. Both ends are linear,
//! so each is calibrated by two points: the pressure at DAC code 0 and at
//! code 4095, and the pressure at two feedback voltages.

use embedded_hal::delay::DelayNs;
use embedded_hal::i2c::I2c;

use super::ads1115::{AdcInput, Ads1115};
use super::mcp4725::{Mcp4725, MCP4725_CODE_MAX};
use super::routed::Routed;
use crate::error::{Error, Part, Result};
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

    /// Stores the code of 0 Pa in the DAC's EEPROM, so that the valve powers up
    /// vented (write-DAC-register-and-EEPROM command). Once per setup: the
    /// EEPROM wears out.
    ///
    /// # Errors
    /// [`Error::DacRange`] or [`Error::I2c`].
    pub fn store_vent_as_power_up(&mut self) -> Result<u16> {
        let code = self.code_for_pressure(0.0)?;
        self.dac
            .write_dac_and_eeprom(code, super::mcp4725::PowerDown::Normal)?;
        Ok(code)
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

/// One valve channel: a [`ValveDac`] and a [`ValveFeedback`], each possibly behind a mux.
pub struct I2cValve<I, D> {
    dac: Routed<I, ValveDac<I>>,
    feedback: Routed<I, ValveFeedback<I, D>>,
}

impl<I: I2c, D: DelayNs> I2cValve<I, D> {
    /// Combines the set-point and the feedback.
    pub fn new(dac: Routed<I, ValveDac<I>>, feedback: Routed<I, ValveFeedback<I, D>>) -> Self {
        Self { dac, feedback }
    }

    /// The set-point side.
    pub fn dac(&self) -> &Routed<I, ValveDac<I>> {
        &self.dac
    }

    /// The feedback side.
    pub fn feedback(&self) -> &Routed<I, ValveFeedback<I, D>> {
        &self.feedback
    }

    /// Sends 0 Pa.
    ///
    /// # Errors
    /// As [`ValveDac::vent`], or the mux's error.
    pub fn vent(&mut self) -> Result<()> {
        self.dac.with(|dac| dac.vent()).map(drop)
    }

    /// Sets the pressure and says which part failed.
    pub(crate) fn set_on_channel(&mut self, channel: usize, pressure_pa: f64) -> Result<()> {
        self.set_pressure_pa(pressure_pa)
            .map_err(|e| e.on_channel(channel, Part::ValveDac))
    }

    /// Reads the pressure and says which part failed.
    pub(crate) fn read_on_channel(&mut self, channel: usize) -> Result<f64> {
        self.read_pressure_pa()
            .map_err(|e| e.on_channel(channel, Part::FeedbackAdc))
    }
}

impl<I: I2c, D: DelayNs> PressureChannel for I2cValve<I, D> {
    fn set_pressure_pa(&mut self, pressure_pa: f64) -> Result<()> {
        self.dac
            .with(|dac| dac.set_pressure_pa(pressure_pa))
            .map(drop)
    }

    fn read_pressure_pa(&mut self) -> Result<f64> {
        self.feedback.with(|fb| fb.read_pressure_pa())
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
        f.debug_struct("I2cValve")
            .field("dac", &self.dac)
            .field("feedback", &self.feedback)
            .finish()
    }
}
