//! GPIO expanders for the selector valves and reset lines: Microchip MCP23017
//! (16 pins) and NXP/TI PCF8574 / PCF8574A (8 pins).
//!
//! **MCP23017** (Microchip DS20001952, "Register Map", IOCON.BANK = 0, the
//! power-up default): 7-bit address `0100 A2 A1 A0` (0x20 … 0x27); a write
//! is `[register, value, ...]` (the address pointer advances, SEQOP = 0);
//! IODIRA 0x00 / IODIRB 0x01 (1 = input, 0xFF at power-up: every pin an
//! input), GPIOA 0x12 / GPIOB 0x13 (the pin levels), OLATA 0x14 / OLATB 0x15
//! (the output latches, 0x00 at power-up). Pins 0 … 7 are GPA0 … GPA7,
//! 8 … 15 GPB0 … GPB7. An output is made by writing its latch first, then
//! clearing its IODIR bit, so that it never drives the wrong level.
//!
//! **PCF8574** (TI SCPS068, "Function Description"): 7-bit address
//! `0100 A2 A1 A0` (0x20 … 0x27; the PCF8574A answers at 0x38 … 0x3F). One
//! quasi-bidirectional port and no registers: a one-byte write sets the
//! eight pins (0 drives low, 1 is a weak current-source high, i.e. an
//! input), a one-byte read returns the pin levels. At power-up every pin is
//! high, so an output that must start released is wired active low.
//!
//! Both drivers keep a copy of what they wrote (the latches), read once at
//! start-up, so that changing one pin is one write and leaves the others.

use core::fmt;

use embedded_hal::i2c::I2c;
use serde::{Deserialize, Serialize};

use crate::error::{i2c_error, Error, I2cOp, Result};

/// MCP23017 register IODIRA (IODIRB = 0x01).
pub const MCP23017_IODIRA: u8 = 0x00;
/// MCP23017 register GPIOA (GPIOB = 0x13).
pub const MCP23017_GPIOA: u8 = 0x12;
/// MCP23017 register OLATA (OLATB = 0x15).
pub const MCP23017_OLATA: u8 = 0x14;

/// The expander parts whose pins are high at power-up (so active-low outputs only).
pub const PCF8574_POWER_UP_HIGH: [ExpanderPart; 2] =
    [ExpanderPart::Pcf8574, ExpanderPart::Pcf8574a];

/// Which expander.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ExpanderPart {
    /// Microchip MCP23017, 16 pins, 0x20 … 0x27.
    Mcp23017,
    /// NXP/TI PCF8574, 8 pins, 0x20 … 0x27.
    Pcf8574,
    /// NXP/TI PCF8574A, 8 pins, 0x38 … 0x3F.
    Pcf8574a,
}

impl ExpanderPart {
    /// The part's name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Mcp23017 => "MCP23017",
            Self::Pcf8574 => "PCF8574",
            Self::Pcf8574a => "PCF8574A",
        }
    }

    /// The number of pins.
    pub fn pins(self) -> u8 {
        match self {
            Self::Mcp23017 => 16,
            Self::Pcf8574 | Self::Pcf8574a => 8,
        }
    }

    /// The address range.
    pub fn address_range(self) -> (u8, u8) {
        match self {
            Self::Mcp23017 | Self::Pcf8574 => (0x20, 0x27),
            Self::Pcf8574a => (0x38, 0x3F),
        }
    }

    /// The supply range (V): MCP23017 1.8 … 5.5 V, PCF8574 2.5 … 6 V.
    pub fn supply_range_v(self) -> (f64, f64) {
        match self {
            Self::Mcp23017 => (1.8, 5.5),
            Self::Pcf8574 | Self::Pcf8574a => (2.5, 6.0),
        }
    }

    /// Checks an address.
    ///
    /// # Errors
    /// [`Error::InvalidAddress`] outside the part's range.
    pub fn check_address(self, address: u8) -> Result<()> {
        let (min, max) = self.address_range();
        super::check_address(self.name(), address, min, max)
    }
}

impl fmt::Display for ExpanderPart {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// An expander on bus `I`, either part.
#[derive(Debug)]
pub struct Expander<I> {
    i2c: I,
    part: ExpanderPart,
    address: u8,
    /// The latch bits written (bit n = pin n high).
    latch: u16,
    /// MCP23017: the direction bits (1 = input).
    direction: u16,
}

impl<I: I2c> Expander<I> {
    /// An expander at `address`; no bus traffic until [`Expander::init`].
    ///
    /// # Errors
    /// [`Error::InvalidAddress`] outside the part's range.
    pub fn new(i2c: I, part: ExpanderPart, address: u8) -> Result<Self> {
        part.check_address(address)?;
        Ok(Self {
            i2c,
            part,
            address,
            latch: 0,
            direction: 0xFFFF,
        })
    }

    /// The part.
    pub fn part(&self) -> ExpanderPart {
        self.part
    }

    /// The address.
    pub fn address(&self) -> u8 {
        self.address
    }

    /// Reads the latches and directions, so that later pin changes keep the other pins.
    ///
    /// MCP23017: reads IODIRA/B and OLATA/B. PCF8574: reads the port (a pin
    /// read high may be an input or a released output; it stays released).
    ///
    /// # Errors
    /// [`Error::I2c`].
    pub fn init(&mut self) -> Result<()> {
        match self.part {
            ExpanderPart::Mcp23017 => {
                let mut dir = [0u8; 2];
                self.i2c
                    .write_read(self.address, &[MCP23017_IODIRA], &mut dir)
                    .map_err(i2c_error(
                        self.address,
                        I2cOp::ReadRegister {
                            register: MCP23017_IODIRA,
                        },
                    ))?;
                let mut lat = [0u8; 2];
                self.i2c
                    .write_read(self.address, &[MCP23017_OLATA], &mut lat)
                    .map_err(i2c_error(
                        self.address,
                        I2cOp::ReadRegister {
                            register: MCP23017_OLATA,
                        },
                    ))?;
                self.direction = u16::from_le_bytes(dir);
                self.latch = u16::from_le_bytes(lat);
            }
            ExpanderPart::Pcf8574 | ExpanderPart::Pcf8574a => {
                self.latch = u16::from(self.read_port()?);
            }
        }
        Ok(())
    }

    /// Drives `pin` high (`true`) or low, making it an output.
    ///
    /// # Errors
    /// [`Error::InvalidSetting`] for a pin the part lacks, or [`Error::I2c`].
    pub fn set_pin(&mut self, pin: u8, high: bool) -> Result<()> {
        if pin >= self.part.pins() {
            return Err(Error::InvalidSetting {
                what: "expander pin",
                value: pin.to_string(),
                allowed: "0 ..= 15 on an MCP23017, 0 ..= 7 on a PCF8574",
            });
        }
        let bit = 1u16 << pin;
        let latch = if high {
            self.latch | bit
        } else {
            self.latch & !bit
        };
        match self.part {
            ExpanderPart::Mcp23017 => {
                // The latch first, then the direction: the pin never drives the old level.
                let [a, b] = latch.to_le_bytes();
                self.i2c
                    .write(self.address, &[MCP23017_OLATA, a, b])
                    .map_err(i2c_error(
                        self.address,
                        I2cOp::WriteRegister {
                            register: MCP23017_OLATA,
                        },
                    ))?;
                self.latch = latch;
                if self.direction & bit != 0 {
                    let direction = self.direction & !bit;
                    let [a, b] = direction.to_le_bytes();
                    self.i2c
                        .write(self.address, &[MCP23017_IODIRA, a, b])
                        .map_err(i2c_error(
                            self.address,
                            I2cOp::WriteRegister {
                                register: MCP23017_IODIRA,
                            },
                        ))?;
                    self.direction = direction;
                }
            }
            ExpanderPart::Pcf8574 | ExpanderPart::Pcf8574a => {
                // 8 pins: the latch fits in a byte.
                let byte = (latch & 0xFF) as u8;
                self.i2c
                    .write(self.address, &[byte])
                    .map_err(i2c_error(self.address, I2cOp::WritePort))?;
                self.latch = latch;
            }
        }
        Ok(())
    }

    /// The pin levels (bit n = pin n): MCP23017 GPIOA/B, PCF8574 its port.
    ///
    /// # Errors
    /// [`Error::I2c`].
    pub fn read_pins(&mut self) -> Result<u16> {
        match self.part {
            ExpanderPart::Mcp23017 => {
                let mut buf = [0u8; 2];
                self.i2c
                    .write_read(self.address, &[MCP23017_GPIOA], &mut buf)
                    .map_err(i2c_error(
                        self.address,
                        I2cOp::ReadRegister {
                            register: MCP23017_GPIOA,
                        },
                    ))?;
                Ok(u16::from_le_bytes(buf))
            }
            ExpanderPart::Pcf8574 | ExpanderPart::Pcf8574a => Ok(u16::from(self.read_port()?)),
        }
    }

    fn read_port(&mut self) -> Result<u8> {
        let mut buf = [0u8; 1];
        self.i2c
            .read(self.address, &mut buf)
            .map_err(i2c_error(self.address, I2cOp::ReadPort))?;
        Ok(buf[0])
    }
}
