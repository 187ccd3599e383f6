//! What `rig check` asks of each chip, so that another part answering at
//! its address fails the check, and what it cannot tell apart.
//!
//! Every probe uses only what the part's datasheet fixes (the register
//! facts cited in [`crate::drivers`]): a read-only value where the part has
//! one, else registers that must keep what is written, tested with two
//! complementary patterns so that bits stuck at 0 or 1 show. Every write
//! leaves the chip in a state the rig's start would put it in anyway. Where
//! the part has no such register, or a close relative shares it, the detail
//! says so.
//!
//! | chip | what is checked | what it cannot tell apart |
//! | --- | --- | --- |
//! | TCA9548A | the control byte takes each port's bit 0 … 7 alone, then 0x00 | other 8-port muxes with one control byte (PCA9548A) |
//! | VCNL4010 | product ID 2 in register 0x81 (0x21: revision 1), `config_lock` (bit 7 of 0x80, read-only 1) set | the VCNL4020, which shares the ID |
//! | MCP4725 | the five-byte read: POR set; the DAC register takes the vent code and reads it back; the EEPROM holds it | parts with the same read format (it has no ID) |
//! | ADS1115 | config bits 14:0 keep two complementary single-shot words; the power-up value 0x8583 is named when found | an ADS1015, whose config register is the same |
//! | MCP23017 | IOCON reads alike at 0x0A and 0x0B (BANK = 0), IPOLA keeps two patterns (restored) | parts with the same register map |
//! | PCF8574(A) | that it answers a read | anything: it has no register |

use embedded_hal::i2c::I2c;

use crate::config::{Chip, DeviceSpec, Owner, RigConfig};
use crate::drivers::ads1115::{
    AdcInput, CONFIG_COMPARATOR_DISABLED, CONFIG_MODE_SINGLE_SHOT, CONFIG_OS, CONFIG_POWER_UP,
    CONFIG_STORED_BITS, POINTER_CONFIG,
};
use crate::drivers::vcnl4010::{
    COMMAND_CONFIG_LOCK, PRODUCT_ID_REVISION, REG_COMMAND, REG_PRODUCT_ID,
};
use crate::drivers::ExpanderPart;

/// What a probe found: `Ok(detail)` when the device answers as its chip
/// should (the detail says how far that identifies it), `Err(detail)` otherwise.
pub(super) type Probed = std::result::Result<String, String>;

fn no_answer<E: embedded_hal::i2c::Error>(e: E) -> String {
    format!("no answer ({})", e.kind())
}

/// Probes `spec` on `bus` (its mux port connected).
pub(super) fn probe<I: I2c>(bus: &mut I, spec: &DeviceSpec, config: &RigConfig) -> Probed {
    match spec.chip {
        Chip::Tca9548a => mux(bus, spec.address),
        Chip::Vcnl4010 => vcnl4010(bus, spec.address),
        Chip::Mcp4725 => mcp4725(bus, spec, config),
        Chip::Ads1115 => ads1115(bus, spec, config),
        Chip::Expander(ExpanderPart::Mcp23017) => mcp23017(bus, spec.address),
        Chip::Expander(part) => {
            let mut b = [0u8; 1];
            bus.read(spec.address, &mut b).map_err(no_answer)?;
            Ok(format!(
                "answers (pins {:#04x}); cannot be identified as a {part}: it has no register to check",
                b[0]
            ))
        }
    }
}

/// TCA9548A: each port's bit alone, then none, must read back.
fn mux<I: I2c>(bus: &mut I, address: u8) -> Probed {
    let mut check = |mask: u8| -> Probed {
        bus.write(address, &[mask]).map_err(no_answer)?;
        let mut b = [0u8];
        bus.read(address, &mut b).map_err(no_answer)?;
        if b[0] == mask {
            Ok(String::new())
        } else {
            Err(format!(
                "control byte reads {:#04x} after writing {mask:#04x}: not an 8-port TCA9548A",
                b[0]
            ))
        }
    };
    for port in 0..8 {
        check(1 << port)?;
    }
    check(0)?;
    Ok(
        "control byte takes each of ports 0 … 7 and 0x00: an 8-port mux (a PCA9548A answers alike)"
            .into(),
    )
}

/// VCNL4010: product ID 2 and the read-only `config_lock` bit.
fn vcnl4010<I: I2c>(bus: &mut I, address: u8) -> Probed {
    let mut read = |register: u8| -> std::result::Result<u8, String> {
        let mut b = [0u8];
        bus.write_read(address, &[register], &mut b)
            .map_err(no_answer)?;
        Ok(b[0])
    };
    let id = read(REG_PRODUCT_ID)?;
    if id >> 4 != PRODUCT_ID_REVISION >> 4 {
        return Err(format!(
            "product ID register 0x81 reads {id:#04x}, expected {PRODUCT_ID_REVISION:#04x}: not a VCNL4010{}",
            if id >> 4 == 1 { " (product 1 is a VCNL4000)" } else { "" }
        ));
    }
    let command = read(REG_COMMAND)?;
    if command & COMMAND_CONFIG_LOCK == 0 {
        return Err(format!(
            "command register 0x80 reads {command:#04x}: its config_lock bit 7, always 1 on a VCNL4010, is 0"
        ));
    }
    let revision = if id == PRODUCT_ID_REVISION {
        String::new()
    } else {
        format!(
            " (revision {}; the driver was written for revision 1)",
            id & 0x0f
        )
    };
    Ok(format!(
        "product ID {id:#04x}{revision}, config_lock set: a VCNL4010 (the VCNL4020 shares the ID)"
    ))
}

/// The vent code of the DAC `spec` places, if its calibration has one.
fn vent_code(spec: &DeviceSpec, config: &RigConfig) -> Option<u16> {
    match &spec.owner {
        Owner::Channel { channel, part } => config
            .channels
            .get(*channel)?
            .dacs()
            .into_iter()
            .find(|(p, _, _)| p == part)
            .and_then(|(_, _, d)| d.vent_code()),
        _ => None,
    }
}

/// The five status bytes of an MCP4725: (status, DAC code, EEPROM byte, EEPROM code).
fn mcp4725_status<I: I2c>(
    bus: &mut I,
    address: u8,
) -> std::result::Result<(u8, u16, u8, u16), String> {
    let mut b = [0u8; 5];
    bus.read(address, &mut b).map_err(no_answer)?;
    let code = (u16::from(b[1]) << 4) | u16::from(b[2] >> 4);
    let eeprom = (u16::from(b[3] & 0x0F) << 8) | u16::from(b[4]);
    Ok((b[0], code, b[3], eeprom))
}

/// MCP4725: its read format (POR set), the DAC register taking the vent
/// code (the safe output, which the start writes anyway), the EEPROM.
fn mcp4725<I: I2c>(bus: &mut I, spec: &DeviceSpec, config: &RigConfig) -> Probed {
    let a = spec.address;
    let (status, _, _, _) = mcp4725_status(bus, a)?;
    if status & 0x40 == 0 {
        return Err(format!(
            "status byte {status:#04x}: the POR bit, set on a powered MCP4725, is 0"
        ));
    }
    let Some(vent) = vent_code(spec, config) else {
        let (_, code, _, eeprom) = mcp4725_status(bus, a)?;
        return Ok(format!(
            "POR set, code {code}, EEPROM {eeprom}; no vent code to write, so identified by its status byte only"
        ));
    };
    // Fast mode, power-down bits 00: the vent code.
    let [high, low] = vent.to_be_bytes();
    bus.write(a, &[high & 0x0F, low]).map_err(no_answer)?;
    let (status, code, eeprom_byte, eeprom) = mcp4725_status(bus, a)?;
    if code != vent || (status >> 1) & 3 != 0 {
        return Err(format!(
            "DAC register reads code {code} (power-down bits {}) after writing the vent code {vent}: not an MCP4725",
            (status >> 1) & 3
        ));
    }
    let ready = if status & 0x80 == 0 {
        " (an EEPROM write is under way)"
    } else {
        ""
    };
    if eeprom != vent || (eeprom_byte >> 5) & 3 != 0 {
        return Err(format!(
            "EEPROM holds {eeprom}, not the vent code {vent}: run rispa rig prepare"
        ));
    }
    Ok(format!(
        "POR set{ready}, DAC register takes the vent code {vent}, EEPROM {eeprom} = vent code; identified by its read format only (it has no ID)"
    ))
}

/// ADS1115: the config register keeps two complementary single-shot words.
fn ads1115<I: I2c>(bus: &mut I, spec: &DeviceSpec, config: &RigConfig) -> Probed {
    let a = spec.address;
    let adc = match &spec.owner {
        Owner::Channel { channel, part } => config.channels.get(*channel).and_then(|ch| {
            ch.inputs()
                .into_iter()
                .find(|(p, _, _)| p == part)
                .map(|(_, _, adc)| adc.clone())
        }),
        _ => None,
    };
    let settings = adc
        .as_ref()
        .and_then(|adc| adc.to_settings().ok())
        .unwrap_or_default();
    let input = AdcInput::from_index(spec.input.unwrap_or(0)).unwrap_or(AdcInput::Ain0);
    // The driver's word for this input, without OS: single-shot, nothing starts.
    let word = settings.config_word(input) & !CONFIG_OS;
    // Every bit but MODE (1: single-shot) and COMP_QUE (11: comparator off) flipped.
    let keep = CONFIG_MODE_SINGLE_SHOT | CONFIG_COMPARATOR_DISABLED;
    let other = (!word & CONFIG_STORED_BITS & !keep) | keep;
    let read = |bus: &mut I| -> std::result::Result<u16, String> {
        let mut b = [0u8; 2];
        bus.write_read(a, &[POINTER_CONFIG], &mut b)
            .map_err(no_answer)?;
        Ok(u16::from_be_bytes(b))
    };
    let found = read(bus)?;
    for pattern in [other, word] {
        let [high, low] = pattern.to_be_bytes();
        bus.write(a, &[POINTER_CONFIG, high, low])
            .map_err(no_answer)?;
        let back = read(bus)?;
        if back & CONFIG_STORED_BITS != pattern {
            return Err(format!(
                "config register reads {back:#06x} after writing {pattern:#06x} (found {found:#06x}): not an ADS1115"
            ));
        }
    }
    let state = if found == CONFIG_POWER_UP {
        "the power-up value".to_string()
    } else if found & CONFIG_MODE_SINGLE_SHOT == 0 {
        "continuous mode, now single-shot".to_string()
    } else {
        "configured before".to_string()
    };
    Ok(format!(
        "config {found:#06x} ({state}), bits 14:0 keep {other:#06x} and {word:#06x}; answers, cannot be identified as an ADS1115 beyond its config register (an ADS1015 has the same)"
    ))
}

/// MCP23017 (IOCON.BANK = 0): IOCON at 0x0A and 0x0B, IPOLA writable.
fn mcp23017<I: I2c>(bus: &mut I, address: u8) -> Probed {
    let read = |bus: &mut I, register: u8| -> std::result::Result<u8, String> {
        let mut b = [0u8];
        bus.write_read(address, &[register], &mut b)
            .map_err(no_answer)?;
        Ok(b[0])
    };
    let (iocon_a, iocon_b) = (read(bus, 0x0A)?, read(bus, 0x0B)?);
    if iocon_a != iocon_b || iocon_a & 0x80 != 0 {
        return Err(format!(
            "IOCON reads {iocon_a:#04x} at 0x0A and {iocon_b:#04x} at 0x0B: not an MCP23017 in BANK = 0"
        ));
    }
    // IPOLA only inverts what GPIOA reads; it drives nothing.
    let ipol = read(bus, 0x02)?;
    for pattern in [0x5A, 0xA5, ipol] {
        bus.write(address, &[0x02, pattern]).map_err(no_answer)?;
        let back = read(bus, 0x02)?;
        if back != pattern {
            return Err(format!(
                "IPOLA reads {back:#04x} after writing {pattern:#04x}: not an MCP23017"
            ));
        }
    }
    Ok("IOCON alike at 0x0A and 0x0B (BANK = 0), IPOLA keeps 0x5a and 0xa5 (restored): an MCP23017's register map".into())
}
