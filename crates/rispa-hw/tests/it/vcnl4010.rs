//! VCNL4010: init, on-demand measurement, bounded polling, error paths.

use embedded_hal::i2c::{ErrorKind, NoAcknowledgeSource};
use embedded_hal_mock::eh1::delay::{CheckedDelay, NoopDelay, Transaction as Delay};
use embedded_hal_mock::eh1::i2c::{Mock, Transaction as T};
use rispa_hw::drivers::{ProximityRate, Vcnl4010, Vcnl4010Settings};
use rispa_hw::{Error, I2cOp, RangeSensor};

use crate::common::{vcnl_init, vcnl_measure, VCNL};

#[test]
fn init_checks_the_id_then_writes_command_led_current_and_rate() {
    let settings = Vcnl4010Settings {
        led_current_ma: 100,
        proximity_rate: ProximityRate::Hz250,
        ..Vcnl4010Settings::default()
    };
    let mut bus = Mock::new(&[
        T::write_read(0x13, vec![0x81], vec![0x21]), // product ID 2, revision 1
        T::write(0x13, vec![0x80, 0x00]),            // self-timed mode off
        T::write(0x13, vec![0x83, 0x0A]),            // 100 mA = 10 × 10 mA
        T::write(0x13, vec![0x82, 0x07]),            // 250 measurements/s
    ]);
    let sensor = Vcnl4010::new(bus.clone(), NoopDelay::new(), settings).unwrap();
    assert_eq!(sensor.revision(), 1);
    bus.done();
}

#[test]
fn default_init_is_200_ma() {
    let mut bus = Mock::new(&vcnl_init());
    Vcnl4010::new(bus.clone(), NoopDelay::new(), Vcnl4010Settings::default()).unwrap();
    bus.done();
}

#[test]
fn wrong_product_id_is_an_error_and_nothing_is_written() {
    for found in [0x00, 0xFF, 0x11, 0x31] {
        let mut bus = Mock::new(&[T::write_read(0x13, vec![0x81], vec![found])]);
        let err =
            Vcnl4010::new(bus.clone(), NoopDelay::new(), Vcnl4010Settings::default()).unwrap_err();
        assert!(
            matches!(
                err,
                Error::WrongDevice { expected_device: "VCNL4010", address: 0x13, register: 0x81, expected: 0x21, found: f } if f == found
            ),
            "{err}"
        );
        bus.done();
    }
}

#[test]
fn another_revision_of_product_2_is_accepted() {
    let mut init = vcnl_init();
    init[0] = T::write_read(0x13, vec![0x81], vec![0x22]);
    let mut bus = Mock::new(&init);
    let sensor = Vcnl4010::new(bus.clone(), NoopDelay::new(), Vcnl4010Settings::default()).unwrap();
    assert_eq!(sensor.revision(), 2);
    bus.done();
}

#[test]
fn bad_led_currents_are_rejected_before_any_traffic() {
    let mut bus = Mock::new(&[]);
    for led_current_ma in [0, 5, 15, 205, 210, 1000] {
        let settings = Vcnl4010Settings {
            led_current_ma,
            ..Vcnl4010Settings::default()
        };
        let err = Vcnl4010::new(bus.clone(), NoopDelay::new(), settings).unwrap_err();
        assert!(matches!(err, Error::InvalidSetting { .. }), "{err}");
    }
    for poll_interval_us in [0, 49, 4001] {
        let bad = Vcnl4010Settings {
            poll_interval_us,
            ..Vcnl4010Settings::default()
        };
        assert!(Vcnl4010::new(bus.clone(), NoopDelay::new(), bad).is_err());
    }
    bus.done();
}

#[test]
fn led_current_codes() {
    for (ma, code) in [(10, 1), (50, 5), (200, 20)] {
        let s = Vcnl4010Settings {
            led_current_ma: ma,
            ..Vcnl4010Settings::default()
        };
        assert_eq!(s.led_current_code().unwrap(), code);
    }
}

#[test]
fn measurement_triggers_prox_od_polls_ready_and_reads_0x87_0x88() {
    let mut expected = vcnl_init();
    expected.extend([
        T::write_read(0x13, vec![0x80], vec![0x00]), // no earlier result pending
        T::write(0x13, vec![0x80, 0x08]),            // prox_od: start one measurement
        T::write_read(0x13, vec![0x80], vec![0x08]), // busy (prox_od still set)
        T::write_read(0x13, vec![0x80], vec![0x08]), // busy
        T::write_read(0x13, vec![0x80], vec![0x28]), // prox_data_rdy (0x20)
        T::write_read(0x13, vec![0x87], vec![0xAB, 0xCD]), // high byte, then low byte (0x88)
        T::write_read(0x13, vec![0x83], vec![0xD4]), // fuse ID 11, current 20 × 10 mA: kept
    ]);
    let mut bus = Mock::new(&expected);
    // Two pauses of poll_interval_us between the three polls, none after the last.
    let mut delay = CheckedDelay::new(&[Delay::delay_us(250), Delay::delay_us(250)]);
    let mut sensor =
        Vcnl4010::new(bus.clone(), delay.clone(), Vcnl4010Settings::default()).unwrap();
    assert_eq!(sensor.read_proximity().unwrap(), 0xABCD);
    bus.done();
    delay.done();
}

#[test]
fn range_sensor_counts_are_the_16_bit_result() {
    let mut expected = vcnl_init();
    expected.extend(vcnl_measure(65535));
    expected.extend(vcnl_measure(0));
    let mut bus = Mock::new(&expected);
    let mut sensor =
        Vcnl4010::new(bus.clone(), NoopDelay::new(), Vcnl4010Settings::default()).unwrap();
    assert_eq!(sensor.read_counts().unwrap(), 65535);
    assert_eq!(sensor.read_counts().unwrap(), 0);
    bus.done();
}

#[test]
fn never_ready_is_a_timeout_after_the_poll_budget() {
    // 8 ms budget at 4 ms intervals: 3 polls.
    let settings = Vcnl4010Settings {
        poll_interval_us: 4000,
        ..Vcnl4010Settings::default()
    };
    assert_eq!(settings.poll_budget(), 3);
    let mut expected = vcnl_init();
    expected.push(T::write_read(0x13, vec![0x80], vec![0x00]));
    expected.push(T::write(0x13, vec![0x80, 0x08]));
    for _ in 0..3 {
        expected.push(T::write_read(0x13, vec![0x80], vec![0x08]));
    }
    let mut bus = Mock::new(&expected);
    let mut sensor = Vcnl4010::new(bus.clone(), NoopDelay::new(), settings).unwrap();
    let err = sensor.read_proximity().unwrap_err();
    assert!(
        matches!(
            err,
            Error::Timeout {
                device: "VCNL4010",
                address: VCNL,
                polls: 3
            }
        ),
        "{err}"
    );
    bus.done();
}

#[test]
fn nack_is_an_i2c_error_with_the_register() {
    let nack = ErrorKind::NoAcknowledge(NoAcknowledgeSource::Address);
    let mut expected = vcnl_init();
    expected.push(T::write_read(0x13, vec![0x80], vec![0x00]));
    expected.push(T::write(0x13, vec![0x80, 0x08]).with_error(nack));
    let mut bus = Mock::new(&expected);
    let mut sensor =
        Vcnl4010::new(bus.clone(), NoopDelay::new(), Vcnl4010Settings::default()).unwrap();
    let err = sensor.read_counts().unwrap_err();
    assert!(
        matches!(err, Error::I2c { address: 0x13, op: I2cOp::WriteRegister { register: 0x80 }, kind } if kind == nack),
        "{err}"
    );
    bus.done();
}

#[test]
fn nack_on_the_product_id_read() {
    let nack = ErrorKind::NoAcknowledge(NoAcknowledgeSource::Address);
    let mut bus = Mock::new(&[T::write_read(0x13, vec![0x81], vec![0]).with_error(nack)]);
    let err =
        Vcnl4010::new(bus.clone(), NoopDelay::new(), Vcnl4010Settings::default()).unwrap_err();
    assert!(
        matches!(
            err,
            Error::I2c {
                address: 0x13,
                op: I2cOp::ReadRegister { register: 0x81 },
                ..
            }
        ),
        "{err}"
    );
    bus.done();
}

#[test]
fn proximity_rates_from_hz() {
    assert_eq!(ProximityRate::from_hz(16.625).unwrap().code(), 3);
    assert_eq!(ProximityRate::from_hz(250.0).unwrap().code(), 7);
    assert!(ProximityRate::from_hz(20.0).is_err());
    assert!(ProximityRate::from_hz(f64::NAN).is_err());
}

#[test]
fn after_a_timeout_the_late_result_is_read_away_not_returned() {
    // The first measurement times out (3 polls at 4 ms); its result arrives
    // late and sets prox_data_rdy. The next call waits one budget, finds the
    // flag, reads the old result away, checks the flag cleared, and only then
    // triggers: it returns the new counts.
    let settings = Vcnl4010Settings {
        poll_interval_us: 4000,
        ..Vcnl4010Settings::default()
    };
    let mut expected = vcnl_init();
    expected.push(T::write_read(0x13, vec![0x80], vec![0x00]));
    expected.push(T::write(0x13, vec![0x80, 0x08]));
    for _ in 0..3 {
        expected.push(T::write_read(0x13, vec![0x80], vec![0x08]));
    }
    expected.extend([
        T::write_read(0x13, vec![0x80], vec![0x20]), // the late result is ready
        T::write_read(0x13, vec![0x87], vec![0x11, 0x11]), // read away
        T::write_read(0x13, vec![0x80], vec![0x00]), // flag cleared
        T::write(0x13, vec![0x80, 0x08]),
        T::write_read(0x13, vec![0x80], vec![0x20]),
        T::write_read(0x13, vec![0x87], vec![0x22, 0x22]),
        T::write_read(0x13, vec![0x83], vec![20]),
    ]);
    let mut bus = Mock::new(&expected);
    let mut delay = CheckedDelay::new(&[
        Delay::delay_us(4000),
        Delay::delay_us(4000),
        Delay::delay_us(8000), // the wait for the abandoned measurement
    ]);
    let mut sensor = Vcnl4010::new(bus.clone(), delay.clone(), settings).unwrap();
    assert!(matches!(
        sensor.read_proximity().unwrap_err(),
        Error::Timeout { polls: 3, .. }
    ));
    assert_eq!(sensor.read_proximity().unwrap(), 0x2222);
    bus.done();
    delay.done();
}

#[test]
fn a_stuck_ready_flag_is_a_stale_sample() {
    let mut expected = vcnl_init();
    expected.extend([
        T::write_read(0x13, vec![0x80], vec![0x20]),
        T::write_read(0x13, vec![0x87], vec![0x11, 0x11]),
        T::write_read(0x13, vec![0x80], vec![0x20]), // still set after the read
    ]);
    let mut bus = Mock::new(&expected);
    let mut sensor =
        Vcnl4010::new(bus.clone(), NoopDelay::new(), Vcnl4010Settings::default()).unwrap();
    let err = sensor.read_proximity().unwrap_err();
    assert!(
        matches!(
            err,
            Error::Stale {
                device: "VCNL4010",
                ..
            }
        ),
        "{err}"
    );
    bus.done();
}

#[test]
fn a_reset_mid_run_is_found_by_the_led_current_and_the_sensor_set_up_again() {
    // The supply dipped: the chip is back at its power-up 20 mA, its result
    // (a tenth of the counts) still flagged ready. The driver finds 0x83 at
    // code 2, writes the configuration again, checks it, and measures again.
    let mut expected = vcnl_init();
    expected.extend([
        T::write_read(0x13, vec![0x80], vec![0x80]), // config_lock only: no result pending
        T::write(0x13, vec![0x80, 0x08]),
        T::write_read(0x13, vec![0x80], vec![0xA0]),
        T::write_read(0x13, vec![0x87], vec![0x01, 0x00]), // 256 counts at 20 mA
        T::write_read(0x13, vec![0x83], vec![0x02]),       // power-up current: a reset
        T::write(0x13, vec![0x80, 0x00]),
        T::write(0x13, vec![0x83, 20]),
        T::write(0x13, vec![0x82, 0x00]),
        T::write_read(0x13, vec![0x83], vec![20]), // set up again
    ]);
    expected.extend(vcnl_measure(2560));
    expected.extend(vcnl_measure(2570));
    let mut bus = Mock::new(&expected);
    let mut sensor =
        Vcnl4010::new(bus.clone(), NoopDelay::new(), Vcnl4010Settings::default()).unwrap();
    assert_eq!(sensor.read_proximity().unwrap(), 2560);
    assert_eq!(sensor.resets(), 1);
    let notes = sensor.take_notes();
    assert_eq!(notes.len(), 1, "{notes:?}");
    assert!(
        notes[0].contains("reads 20 mA, not 200 mA") && notes[0].contains("256 counts discarded"),
        "{notes:?}"
    );
    // Once: the next measurement finds the current kept, and says nothing.
    assert_eq!(sensor.read_proximity().unwrap(), 2570);
    assert!(sensor.take_notes().is_empty());
    bus.done();
}

#[test]
fn a_sensor_that_does_not_keep_its_led_current_gives_no_counts() {
    let mut expected = vcnl_init();
    expected.extend(vcnl_measure(300));
    expected.pop();
    expected.extend([
        T::write_read(0x13, vec![0x83], vec![0x02]),
        T::write(0x13, vec![0x80, 0x00]),
        T::write(0x13, vec![0x83, 20]),
        T::write(0x13, vec![0x82, 0x00]),
        T::write_read(0x13, vec![0x83], vec![0x02]), // lost again at once
    ]);
    let mut bus = Mock::new(&expected);
    let mut sensor =
        Vcnl4010::new(bus.clone(), NoopDelay::new(), Vcnl4010Settings::default()).unwrap();
    let err = sensor.read_counts().unwrap_err();
    assert!(
        matches!(
            err,
            Error::ConfigNotKept {
                device: "VCNL4010",
                register: 0x83,
                wrote: 20,
                found: 2,
                ..
            }
        ),
        "{err}"
    );
    assert!(err.is_rig_fault());
    bus.done();
}
