//! Five VCNL4010s at 0x13 on one bus, one per TCA9548A port.

use embedded_hal::i2c::{ErrorKind, NoAcknowledgeSource};
use embedded_hal_mock::eh1::delay::NoopDelay;
use embedded_hal_mock::eh1::i2c::{Mock, Transaction as T};
use rispa_hw::drivers::{SensorOnMux, Tca9548a, Vcnl4010Settings};
use rispa_hw::{Error, I2cOp, RangeSensor, SharedBus};

use crate::common::{select, vcnl_init, vcnl_measure};

#[test]
fn five_sensors_share_one_bus_through_the_mux() {
    let mut expected = Vec::new();
    for port in 0..5 {
        expected.push(select(0x70, port)); // 0x01, 0x02, 0x04, 0x08, 0x10
        expected.extend(vcnl_init());
    }
    // Read in an arbitrary order: every read selects its own port first.
    for port in [3u8, 0, 4, 1, 2] {
        expected.push(select(0x70, port));
        expected.extend(vcnl_measure(1000 + u16::from(port)));
    }
    let mut mock = Mock::new(&expected);
    let bus = SharedBus::new(mock.clone());
    let mut sensors: Vec<_> = (0..5)
        .map(|port| {
            let mux = Tca9548a::new(bus.clone(), 0x70).unwrap();
            SensorOnMux::new(
                mux,
                port,
                false,
                bus.clone(),
                NoopDelay::new(),
                Vcnl4010Settings::default(),
            )
            .unwrap()
        })
        .collect();
    for port in [3usize, 0, 4, 1, 2] {
        assert_eq!(sensors[port].read_counts().unwrap(), 1000 + port as u32);
    }
    assert_eq!(sensors[4].route().unwrap().port(), 4);
    mock.done();
}

#[test]
fn release_after_disconnects_every_port_after_each_use() {
    let mut expected = vec![select(0x71, 6)];
    expected.extend(vcnl_init());
    expected.push(T::write(0x71, vec![0x00]));
    expected.push(select(0x71, 6));
    expected.extend(vcnl_measure(42));
    expected.push(T::write(0x71, vec![0x00]));
    let mut bus = Mock::new(&expected);
    let mux = Tca9548a::new(bus.clone(), 0x71).unwrap();
    let mut sensor = SensorOnMux::new(
        mux,
        6,
        true,
        bus.clone(),
        NoopDelay::new(),
        Vcnl4010Settings::default(),
    )
    .unwrap();
    assert_eq!(sensor.read_counts().unwrap(), 42);
    bus.done();
}

#[test]
fn a_mux_that_does_not_answer_is_reported_as_the_mux_and_the_sensor_is_not_touched() {
    let nack = ErrorKind::NoAcknowledge(NoAcknowledgeSource::Address);
    let mut expected = vec![select(0x70, 1)];
    expected.extend(vcnl_init());
    expected.push(T::write(0x70, vec![0x02]).with_error(nack));
    let mut bus = Mock::new(&expected);
    let mux = Tca9548a::new(bus.clone(), 0x70).unwrap();
    let mut sensor = SensorOnMux::new(
        mux,
        1,
        false,
        bus.clone(),
        NoopDelay::new(),
        Vcnl4010Settings::default(),
    )
    .unwrap();
    let err = sensor.read_counts().unwrap_err();
    assert!(
        matches!(
            err,
            Error::I2c {
                address: 0x70,
                op: I2cOp::WriteControl { mask: 0x02 },
                ..
            }
        ),
        "{err}"
    );
    bus.done();
}

#[test]
fn a_bad_port_is_rejected_before_any_traffic() {
    let mut bus = Mock::new(&[]);
    let mux = Tca9548a::new(bus.clone(), 0x70).unwrap();
    let err = SensorOnMux::new(
        mux,
        9,
        false,
        bus.clone(),
        NoopDelay::new(),
        Vcnl4010Settings::default(),
    )
    .unwrap_err();
    assert!(matches!(err, Error::InvalidSetting { .. }), "{err}");
    bus.done();
}
