//! Texas Instruments TCA9548A 8-port I2C multiplexer.
//!
//! Register facts (TI datasheet SCPS207, "Device Functional Modes" and
//! "Control Register"):
//!
//! - 7-bit address `1110 A2 A1 A0`: 0x70 … 0x77 (A2..A0 strapped on the board).
//! - One control register, reached without a register pointer: a one-byte
//!   write sets it, a one-byte read returns it.
//! - Bit *n* of the control byte connects downstream port *n* (SDn/SCn) to
//!   the upstream bus; several bits may be set; 0x00 disconnects every port,
//!   which is also the power-up and reset state.
//!
//! A selected port stays connected until the next control write, so two
//! devices with the same address (five VCNL4010s at 0x13) can share a bus,
//! one per port.

use embedded_hal::i2c::I2c;

use crate::error::{i2c_error, Error, I2cOp, Result};

/// The lowest TCA9548A address (A2 = A1 = A0 = 0).
pub const TCA9548A_ADDRESS_MIN: u8 = 0x70;
/// The highest TCA9548A address (A2 = A1 = A0 = 1).
pub const TCA9548A_ADDRESS_MAX: u8 = 0x77;
/// The number of downstream ports (0 … 7).
pub const TCA9548A_PORTS: u8 = 8;
/// How long a reset pulse is held (µs); the datasheet asks for at least 6 ns
/// low and 0 ns recovery (SCPS207, "tW(L)", "tREC"): 10 µs leaves margin for
/// an I2C expander's slow edges.
pub const RESET_PULSE_US: u32 = 10;

/// Checks that `address` is a TCA9548A address (0x70 … 0x77).
///
/// # Errors
/// [`Error::InvalidAddress`] otherwise.
pub fn check_mux_address(address: u8) -> Result<()> {
    super::check_address(
        "TCA9548A",
        address,
        TCA9548A_ADDRESS_MIN,
        TCA9548A_ADDRESS_MAX,
    )
}

/// Checks that `port` is a TCA9548A port (0 … 7).
///
/// # Errors
/// [`Error::InvalidSetting`] otherwise.
pub fn check_mux_port(port: u8) -> Result<()> {
    if port < TCA9548A_PORTS {
        Ok(())
    } else {
        Err(Error::InvalidSetting {
            what: "TCA9548A port",
            value: port.to_string(),
            allowed: "0 ..= 7",
        })
    }
}

/// A TCA9548A on bus `I`.
///
/// # Examples
/// ```
/// use embedded_hal_mock::eh1::i2c::{Mock, Transaction};
/// use rispa_hw::drivers::Tca9548a;
///
/// // Selecting port 3 writes the bitmask 1 << 3 to the mux.
/// let mut bus = Mock::new(&[Transaction::write(0x70, vec![0x08])]);
/// let mut mux = Tca9548a::new(bus.clone(), 0x70)?;
/// mux.select(3)?;
/// bus.done();
/// # Ok::<(), rispa_hw::Error>(())
/// ```
#[derive(Debug)]
pub struct Tca9548a<I> {
    i2c: I,
    address: u8,
}

impl<I: I2c> Tca9548a<I> {
    /// A mux at `address`; no bus traffic.
    ///
    /// # Errors
    /// [`Error::InvalidAddress`] unless `address` is 0x70 … 0x77.
    pub fn new(i2c: I, address: u8) -> Result<Self> {
        check_mux_address(address)?;
        Ok(Self { i2c, address })
    }

    /// The mux's 7-bit address.
    pub fn address(&self) -> u8 {
        self.address
    }

    /// Connects port `port` alone: writes the byte `1 << port`.
    ///
    /// # Errors
    /// [`Error::InvalidSetting`] for a port above 7 (nothing sent), or
    /// [`Error::I2c`] when the mux does not acknowledge.
    pub fn select(&mut self, port: u8) -> Result<()> {
        check_mux_port(port)?;
        self.write_control(1 << port)
    }

    /// Disconnects every port: writes 0x00.
    ///
    /// # Errors
    /// [`Error::I2c`] when the mux does not acknowledge.
    pub fn disable_all(&mut self) -> Result<()> {
        self.write_control(0x00)
    }

    /// Writes the raw control byte (bit n connects port n).
    ///
    /// # Errors
    /// [`Error::I2c`] when the mux does not acknowledge.
    pub fn write_control(&mut self, mask: u8) -> Result<()> {
        self.i2c
            .write(self.address, &[mask])
            .map_err(i2c_error(self.address, I2cOp::WriteControl { mask }))
    }

    /// Reads the control byte back (one-byte read).
    ///
    /// # Errors
    /// [`Error::I2c`] when the mux does not acknowledge.
    pub fn read_control(&mut self) -> Result<u8> {
        let mut buf = [0u8; 1];
        self.i2c
            .read(self.address, &mut buf)
            .map_err(i2c_error(self.address, I2cOp::ReadControl))?;
        Ok(buf[0])
    }

    /// Pulses the RESET line through `reset` (asserted = RESET low): the control
    /// register returns to 0x00 (every port disconnected).
    ///
    /// # Errors
    /// The output's error.
    pub fn reset(
        &mut self,
        reset: &mut dyn crate::gpio::DigitalOutput,
        delay: &mut (impl embedded_hal::delay::DelayNs + ?Sized),
    ) -> Result<()> {
        reset.set_asserted(true)?;
        delay.delay_us(RESET_PULSE_US);
        reset.set_asserted(false)?;
        delay.delay_us(RESET_PULSE_US);
        Ok(())
    }

    /// Gives the bus back.
    pub fn release(self) -> I {
        self.i2c
    }
}
