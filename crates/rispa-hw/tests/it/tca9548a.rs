//! TCA9548A: one control byte, bit n = port n.

use embedded_hal::i2c::{ErrorKind, NoAcknowledgeSource};
use embedded_hal_mock::eh1::i2c::{Mock, Transaction as T};
use rispa_hw::drivers::Tca9548a;
use rispa_hw::{Error, I2cOp};

#[test]
fn select_writes_one_bit_per_port() {
    let expected: Vec<T> = (0..8)
        .map(|port| T::write(0x70, vec![1u8 << port]))
        .collect();
    assert_eq!(expected[0], T::write(0x70, vec![0x01]));
    assert_eq!(expected[7], T::write(0x70, vec![0x80]));
    let mut bus = Mock::new(&expected);
    let mut mux = Tca9548a::new(bus.clone(), 0x70).unwrap();
    for port in 0..8 {
        mux.select(port).unwrap();
    }
    bus.done();
}

#[test]
fn disable_all_and_read_back() {
    let mut bus = Mock::new(&[
        T::write(0x77, vec![0x00]),
        T::write(0x77, vec![0x05]),
        T::read(0x77, vec![0x05]),
    ]);
    let mut mux = Tca9548a::new(bus.clone(), 0x77).unwrap();
    mux.disable_all().unwrap();
    mux.write_control(0x05).unwrap();
    assert_eq!(mux.read_control().unwrap(), 0x05);
    bus.done();
}

#[test]
fn addresses_outside_0x70_0x77_are_rejected() {
    let mut bus = Mock::new(&[]);
    for address in [0x00, 0x13, 0x6F, 0x78, 0x7F] {
        let err = Tca9548a::new(bus.clone(), address).unwrap_err();
        assert!(
            matches!(err, Error::InvalidAddress { device: "TCA9548A", address: a, min: 0x70, max: 0x77 } if a == address),
            "{err}"
        );
    }
    for address in 0x70..=0x77 {
        assert!(Tca9548a::new(bus.clone(), address).is_ok());
    }
    bus.done();
}

#[test]
fn port_8_is_rejected_before_any_traffic() {
    let mut bus = Mock::new(&[]);
    let mut mux = Tca9548a::new(bus.clone(), 0x70).unwrap();
    let err = mux.select(8).unwrap_err();
    assert!(
        matches!(
            err,
            Error::InvalidSetting {
                what: "TCA9548A port",
                ..
            }
        ),
        "{err}"
    );
    bus.done();
}

#[test]
fn nack_is_an_i2c_error_naming_the_mux() {
    let nack = ErrorKind::NoAcknowledge(NoAcknowledgeSource::Address);
    let mut bus = Mock::new(&[T::write(0x71, vec![0x04]).with_error(nack)]);
    let mut mux = Tca9548a::new(bus.clone(), 0x71).unwrap();
    let err = mux.select(2).unwrap_err();
    assert!(
        matches!(
            err,
            Error::I2c { address: 0x71, op: I2cOp::WriteControl { mask: 0x04 }, kind } if kind == nack
        ),
        "{err}"
    );
    assert!(err
        .to_string()
        .starts_with("I2C error at address 0x71 while writing the mux control byte 0x04"));
    bus.done();
}
