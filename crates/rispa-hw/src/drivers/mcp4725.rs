//! Microchip MCP4725 12-bit DAC, the valve set-point.
//!
//! Facts from the Microchip datasheet DS22039 ("Device Addressing", "Write
//! Commands", "Read Command"):
//!
//! - 7-bit address `1100 A2 A1 A0`: A2, A1 are set at the factory by part
//!   variant, A0 is a pin, so 0x60 … 0x67 are valid; common breakout boards
//!   answer at 0x62/0x63 (Adafruit) or 0x60/0x61 (SparkFun).
//! - **Fast mode** (command bits C2 C1 = 00), two bytes:
//!   `[0 0 PD1 PD0 D11 D10 D9 D8] [D7 … D0]`.
//! - **Write DAC register** (C2 C1 C0 = 010), three bytes:
//!   `[0 1 0 x x PD1 PD0 x] [D11 … D4] [D3 D2 D1 D0 x x x x]`, i.e. 0x40 in
//!   normal mode. With C2 C1 C0 = 011 (0x60) the code and power-down bits are
//!   also stored in EEPROM and become the power-up output.
//! - **Read**: five bytes, `[RDY/BSY POR x x x PD1 PD0 x] [D11 … D4]
//!   [D3 … D0 x x x x] [x PD1 PD0 x D11 … D8] [D7 … D0]` — status and DAC
//!   register, then the EEPROM copy. RDY/BSY = 1 when no EEPROM write is in
//!   progress.
//! - Power-down bits: 00 normal, 01 1 kΩ, 10 100 kΩ, 11 500 kΩ to ground.
//!
//! **Choice.** Set-points use the fast mode: two bytes instead of four, the
//! lowest latency for 20 Hz updates of five valves. The write-DAC-register
//! command is there for power-down modes, and its EEPROM variant for storing
//! a safe power-up output ([`ValveDac::store_vent_as_power_up`](crate::drivers::ValveDac::store_vent_as_power_up)).
//! Note that power-down grounds the output through a resistor, which is
//! *not* a vent for a valve whose 0 V means vacuum: venting writes the code
//! of 0 Pa instead.

use embedded_hal::i2c::I2c;

use crate::error::{i2c_error, Error, I2cOp, Result};

/// The lowest MCP4725 address.
pub const MCP4725_ADDRESS_MIN: u8 = 0x60;
/// The highest MCP4725 address.
pub const MCP4725_ADDRESS_MAX: u8 = 0x67;
/// The highest 12-bit code.
pub const MCP4725_CODE_MAX: u16 = 4095;
/// Command byte of the write-DAC-register command (normal power mode).
pub const COMMAND_WRITE_DAC: u8 = 0x40;
/// Command byte of the write-DAC-register-and-EEPROM command (normal power mode).
pub const COMMAND_WRITE_DAC_EEPROM: u8 = 0x60;

/// The longest EEPROM write (µs): 50 ms (DS22039, "EEPROM Write Time", max).
pub const EEPROM_WRITE_MAX_US: u32 = 50_000;
/// The pause between two polls of RDY/BSY during an EEPROM write (µs).
pub const EEPROM_POLL_INTERVAL_US: u32 = 1_000;

/// Checks that `address` is an MCP4725 address (0x60 … 0x67).
///
/// # Errors
/// [`Error::InvalidAddress`] otherwise.
pub fn check_dac_address(address: u8) -> Result<()> {
    super::check_address("MCP4725", address, MCP4725_ADDRESS_MIN, MCP4725_ADDRESS_MAX)
}

fn check_code(code: u16) -> Result<()> {
    if code <= MCP4725_CODE_MAX {
        Ok(())
    } else {
        Err(Error::InvalidSetting {
            what: "MCP4725 code",
            value: code.to_string(),
            allowed: "0 ..= 4095",
        })
    }
}

/// The MCP4725 power-down bits PD1 PD0.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PowerDown {
    /// 00: output on.
    #[default]
    Normal,
    /// 01: output off, 1 kΩ to ground.
    Pulldown1k,
    /// 10: output off, 100 kΩ to ground.
    Pulldown100k,
    /// 11: output off, 500 kΩ to ground.
    Pulldown500k,
}

impl PowerDown {
    /// The two bits PD1 PD0 (0 … 3).
    pub fn bits(self) -> u8 {
        self as u8
    }

    /// From the two bits PD1 PD0 (only the lowest two bits are used).
    pub fn from_bits(bits: u8) -> Self {
        match bits & 0b11 {
            0 => Self::Normal,
            1 => Self::Pulldown1k,
            2 => Self::Pulldown100k,
            _ => Self::Pulldown500k,
        }
    }
}

/// What the MCP4725's five read bytes say.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Mcp4725Status {
    /// RDY/BSY: no EEPROM write in progress.
    pub eeprom_ready: bool,
    /// POR: the power-on reset is complete.
    pub power_on_reset: bool,
    /// The DAC register's power-down bits.
    pub power_down: PowerDown,
    /// The DAC register's 12-bit code.
    pub code: u16,
    /// The EEPROM's power-down bits (the power-up state).
    pub eeprom_power_down: PowerDown,
    /// The EEPROM's code (the power-up output).
    pub eeprom_code: u16,
}

/// An MCP4725 on bus `I`.
///
/// # Examples
/// ```
/// use embedded_hal_mock::eh1::i2c::{Mock, Transaction};
/// use rispa_hw::drivers::Mcp4725;
///
/// // Fast mode, code 0x666: [0000 0110] [0110 0110].
/// let mut bus = Mock::new(&[Transaction::write(0x62, vec![0x06, 0x66])]);
/// let mut dac = Mcp4725::new(bus.clone(), 0x62)?;
/// dac.write_fast(0x666)?;
/// bus.done();
/// # Ok::<(), rispa_hw::Error>(())
/// ```
#[derive(Debug)]
pub struct Mcp4725<I> {
    i2c: I,
    address: u8,
}

impl<I: I2c> Mcp4725<I> {
    /// A DAC at `address`; no bus traffic.
    ///
    /// # Errors
    /// [`Error::InvalidAddress`] unless `address` is 0x60 … 0x67.
    pub fn new(i2c: I, address: u8) -> Result<Self> {
        check_dac_address(address)?;
        Ok(Self { i2c, address })
    }

    /// The DAC's 7-bit address.
    pub fn address(&self) -> u8 {
        self.address
    }

    /// Sets the output to `code` in fast mode, output on: `[code >> 8, code & 0xff]`.
    ///
    /// # Errors
    /// [`Error::InvalidSetting`] for a code above 4095 (nothing sent), or [`Error::I2c`].
    pub fn write_fast(&mut self, code: u16) -> Result<()> {
        self.write_fast_with(code, PowerDown::Normal)
    }

    /// Fast mode with power-down bits `power_down`:
    /// `[(pd << 4) | (code >> 8), code & 0xff]`.
    ///
    /// # Errors
    /// [`Error::InvalidSetting`] for a code above 4095 (nothing sent), or [`Error::I2c`].
    pub fn write_fast_with(&mut self, code: u16, power_down: PowerDown) -> Result<()> {
        check_code(code)?;
        let [high, low] = code.to_be_bytes();
        let bytes = [(power_down.bits() << 4) | high, low];
        self.i2c
            .write(self.address, &bytes)
            .map_err(i2c_error(self.address, I2cOp::FastWrite))
    }

    /// The write-DAC-register command: `[0x40 | pd << 1, code >> 4, (code & 0xf) << 4]`.
    ///
    /// # Errors
    /// [`Error::InvalidSetting`] for a code above 4095 (nothing sent), or [`Error::I2c`].
    pub fn write_dac_register(&mut self, code: u16, power_down: PowerDown) -> Result<()> {
        self.write_command(COMMAND_WRITE_DAC, code, power_down, I2cOp::WriteDacRegister)
    }

    /// The write-DAC-register-and-EEPROM command (0x60): also makes `code` the
    /// power-up output. The EEPROM write takes up to 50 ms (datasheet); poll
    /// [`Mcp4725Status::eeprom_ready`]. EEPROM endurance is about a million cycles:
    /// call it once at setup, never in a loop.
    ///
    /// # Errors
    /// [`Error::InvalidSetting`] for a code above 4095 (nothing sent), or [`Error::I2c`].
    pub fn write_dac_and_eeprom(&mut self, code: u16, power_down: PowerDown) -> Result<()> {
        self.write_command(
            COMMAND_WRITE_DAC_EEPROM,
            code,
            power_down,
            I2cOp::WriteDacAndEeprom,
        )
    }

    fn write_command(
        &mut self,
        command: u8,
        code: u16,
        power_down: PowerDown,
        op: I2cOp,
    ) -> Result<()> {
        check_code(code)?;
        // code <= 4095, so code >> 4 fits in a byte and (code & 0xf) << 4 too.
        let bytes = [
            command | (power_down.bits() << 1),
            (code >> 4) as u8,
            ((code & 0x0f) << 4) as u8,
        ];
        self.i2c
            .write(self.address, &bytes)
            .map_err(i2c_error(self.address, op))
    }

    /// Reads the five status bytes: DAC register and EEPROM.
    ///
    /// # Errors
    /// [`Error::I2c`].
    pub fn read_status(&mut self) -> Result<Mcp4725Status> {
        let mut b = [0u8; 5];
        self.i2c
            .read(self.address, &mut b)
            .map_err(i2c_error(self.address, I2cOp::ReadDac))?;
        Ok(Mcp4725Status {
            eeprom_ready: b[0] & 0x80 != 0,
            power_on_reset: b[0] & 0x40 != 0,
            power_down: PowerDown::from_bits(b[0] >> 1),
            code: (u16::from(b[1]) << 4) | (u16::from(b[2]) >> 4),
            eeprom_power_down: PowerDown::from_bits(b[3] >> 5),
            eeprom_code: (u16::from(b[3] & 0x0f) << 8) | u16::from(b[4]),
        })
    }

    /// Stores `code` (output on) in the EEPROM, so that the DAC powers up at
    /// it, and waits for the write to end: write-DAC-and-EEPROM, then the
    /// status read until RDY/BSY reads 1 ("any new write command during the
    /// EEPROM write mode is ignored", DS22039), every 1 ms for at most twice
    /// the 50 ms maximum; then checks what the EEPROM holds.
    ///
    /// # Errors
    /// [`Error::Timeout`] when RDY/BSY stays 0; [`Error::EepromNotVent`] when
    /// the EEPROM reads back another code (named `vent_code` there: the code
    /// asked for); [`Error::I2c`].
    pub fn program_eeprom(
        &mut self,
        code: u16,
        delay: &mut impl embedded_hal::delay::DelayNs,
    ) -> Result<Mcp4725Status> {
        self.write_dac_and_eeprom(code, PowerDown::Normal)?;
        let budget = 2 * EEPROM_WRITE_MAX_US / EEPROM_POLL_INTERVAL_US;
        let mut polls = 0;
        let status = loop {
            delay.delay_us(EEPROM_POLL_INTERVAL_US);
            let status = self.read_status()?;
            polls += 1;
            if status.eeprom_ready {
                break status;
            }
            if polls >= budget {
                return Err(Error::Timeout {
                    device: "MCP4725 EEPROM write",
                    address: self.address,
                    polls,
                });
            }
        };
        if status.eeprom_code != code || status.eeprom_power_down != PowerDown::Normal {
            return Err(Error::EepromNotVent {
                address: self.address,
                found_code: status.eeprom_code,
                found_power_down: status.eeprom_power_down.bits(),
                vent_code: code,
                found_kpa: f64::NAN,
            });
        }
        Ok(status)
    }

    /// Gives the bus back.
    pub fn release(self) -> I {
        self.i2c
    }
}
