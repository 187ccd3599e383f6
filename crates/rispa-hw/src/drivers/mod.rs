//! Drivers for the rig's I2C chips, generic over embedded-hal 1.0's [`I2c`](embedded_hal::i2c::I2c).
//!
//! Each driver owns a bus handle `I`; to put several chips on one bus, give
//! each a clone of a [`SharedBus`](crate::SharedBus) (or any other sharing
//! `I2c`, e.g. from `embedded-hal-bus`). Every register fact used is cited in
//! the driver's module documentation, with the datasheet it comes from, and
//! the tests in `tests/it/` show the exact bytes of every operation.
//!
//! | chip | role | addresses |
//! | --- | --- | --- |
//! | [`Tca9548a`] | 8-port I2C multiplexer | 0x70 … 0x77 |
//! | [`Vcnl4010`] | proximity (range) sensor | 0x13, fixed |
//! | [`Mcp4725`] | 12-bit DAC, valve set-point | 0x60 … 0x67 |
//! | [`Ads1115`] | 16-bit ADC, valve feedback | 0x48 … 0x4B |
//! | [`Expander`] | GPIO expander (MCP23017, PCF8574), selectors and resets | 0x20 … 0x27, 0x38 … 0x3F |

pub mod ads1115;
pub mod expander;
pub mod mcp4725;
pub mod routed;
pub mod tca9548a;
pub mod valve;
pub mod vcnl4010;

use crate::error::{Error, Result};

/// Checks that `address` is one of `device`'s, `min` … `max`.
///
/// # Errors
/// [`Error::InvalidAddress`] otherwise.
pub(crate) fn check_address(device: &'static str, address: u8, min: u8, max: u8) -> Result<()> {
    if (min..=max).contains(&address) {
        Ok(())
    } else {
        Err(Error::InvalidAddress {
            device,
            address,
            min,
            max,
        })
    }
}

pub use ads1115::{AdcInput, Ads1115, Ads1115Settings, DataRate, FullScale};
pub use expander::{Expander, ExpanderPart};
pub use mcp4725::{Mcp4725, Mcp4725Status, PowerDown};
pub use routed::{MuxReset, MuxRoute, Routed, SensorOnMux};
pub use tca9548a::Tca9548a;
pub use valve::{I2cValve, Regulator, ValveDac, ValveFeedback, ValveKind};
pub use vcnl4010::{ProximityRate, Vcnl4010, Vcnl4010Settings, VCNL4010_ADDRESS};
