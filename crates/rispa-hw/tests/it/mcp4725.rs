//! MCP4725: fast mode, write-DAC-register command, read-back.

use embedded_hal::i2c::{ErrorKind, NoAcknowledgeSource};
use embedded_hal_mock::eh1::i2c::{Mock, Transaction as T};
use rispa_hw::drivers::{Mcp4725, PowerDown};
use rispa_hw::{Error, I2cOp};

#[test]
fn fast_mode_is_two_bytes_upper_nibble_then_lower_byte() {
    let mut bus = Mock::new(&[
        T::write(0x62, vec![0x00, 0x00]), // code 0
        T::write(0x62, vec![0x01, 0x23]), // code 0x123: [00 00 0001] [0010 0011]
        T::write(0x62, vec![0x08, 0x00]), // mid-scale 2048
        T::write(0x62, vec![0x0F, 0xFF]), // code 4095
    ]);
    let mut dac = Mcp4725::new(bus.clone(), 0x62).unwrap();
    for code in [0, 0x123, 2048, 4095] {
        dac.write_fast(code).unwrap();
    }
    bus.done();
}

#[test]
fn fast_mode_power_down_bits_are_bits_5_4() {
    let mut bus = Mock::new(&[
        T::write(0x63, vec![0x10, 0x00]), // PD 01: 1 kΩ
        T::write(0x63, vec![0x20, 0x00]), // PD 10: 100 kΩ
        T::write(0x63, vec![0x3F, 0xFF]), // PD 11: 500 kΩ, code 4095
    ]);
    let mut dac = Mcp4725::new(bus.clone(), 0x63).unwrap();
    dac.write_fast_with(0, PowerDown::Pulldown1k).unwrap();
    dac.write_fast_with(0, PowerDown::Pulldown100k).unwrap();
    dac.write_fast_with(4095, PowerDown::Pulldown500k).unwrap();
    bus.done();
}

#[test]
fn write_dac_register_is_0x40_then_code_left_aligned() {
    let mut bus = Mock::new(&[
        T::write(0x60, vec![0x40, 0x12, 0x30]), // code 0x123: D11..D4 = 0x12, D3..D0 = 0x3 in the upper nibble
        T::write(0x60, vec![0x40, 0xFF, 0xF0]), // code 4095
        T::write(0x60, vec![0x46, 0x00, 0x00]), // PD 11 in bits 2:1
        T::write(0x60, vec![0x60, 0x66, 0x60]), // DAC + EEPROM, code 0x666
    ]);
    let mut dac = Mcp4725::new(bus.clone(), 0x60).unwrap();
    dac.write_dac_register(0x123, PowerDown::Normal).unwrap();
    dac.write_dac_register(4095, PowerDown::Normal).unwrap();
    dac.write_dac_register(0, PowerDown::Pulldown500k).unwrap();
    dac.write_dac_and_eeprom(0x666, PowerDown::Normal).unwrap();
    bus.done();
}

#[test]
fn read_status_decodes_the_five_bytes() {
    // Ready, POR set, DAC PD 00 code 0x666; EEPROM PD 01, code 0x800.
    let mut bus = Mock::new(&[T::read(0x62, vec![0xC0, 0x66, 0x60, 0x28, 0x00])]);
    let mut dac = Mcp4725::new(bus.clone(), 0x62).unwrap();
    let s = dac.read_status().unwrap();
    assert!(s.eeprom_ready && s.power_on_reset);
    assert_eq!(s.power_down, PowerDown::Normal);
    assert_eq!(s.code, 0x666);
    assert_eq!(s.eeprom_power_down, PowerDown::Pulldown1k);
    assert_eq!(s.eeprom_code, 0x800);
    bus.done();
}

#[test]
fn codes_above_4095_are_rejected_before_any_traffic() {
    let mut bus = Mock::new(&[]);
    let mut dac = Mcp4725::new(bus.clone(), 0x62).unwrap();
    for code in [4096, 0xFFFF] {
        assert!(matches!(
            dac.write_fast(code),
            Err(Error::InvalidSetting { .. })
        ));
        assert!(dac.write_dac_register(code, PowerDown::Normal).is_err());
    }
    bus.done();
}

#[test]
fn addresses_outside_0x60_0x67_are_rejected() {
    let mut bus = Mock::new(&[]);
    for address in [0x5F, 0x68, 0x48, 0x13] {
        assert!(matches!(
            Mcp4725::new(bus.clone(), address),
            Err(Error::InvalidAddress {
                device: "MCP4725",
                min: 0x60,
                max: 0x67,
                ..
            })
        ));
    }
    for address in 0x60..=0x67 {
        assert!(Mcp4725::new(bus.clone(), address).is_ok());
    }
    bus.done();
}

#[test]
fn nack_is_an_i2c_error() {
    let nack = ErrorKind::NoAcknowledge(NoAcknowledgeSource::Address);
    let mut bus = Mock::new(&[T::write(0x62, vec![0x06, 0x66]).with_error(nack)]);
    let mut dac = Mcp4725::new(bus.clone(), 0x62).unwrap();
    let err = dac.write_fast(0x666).unwrap_err();
    assert!(
        matches!(err, Error::I2c { address: 0x62, op: I2cOp::FastWrite, kind } if kind == nack),
        "{err}"
    );
    bus.done();
}
