//! ADS1115: config word, single shot, OS polling, two's complement.

use embedded_hal::i2c::{ErrorKind, NoAcknowledgeSource};
use embedded_hal_mock::eh1::delay::{CheckedDelay, NoopDelay, Transaction as Delay};
use embedded_hal_mock::eh1::i2c::{Mock, Transaction as T};
use rispa_hw::drivers::{AdcInput, Ads1115, Ads1115Settings, DataRate, FullScale};
use rispa_hw::{Error, I2cOp};

fn settings(full_scale: FullScale, data_rate: DataRate) -> Ads1115Settings {
    Ads1115Settings {
        full_scale,
        data_rate,
        ..Ads1115Settings::default()
    }
}

#[test]
#[allow(clippy::unusual_byte_groupings)] // grouped by config field: OS MUX PGA MODE DR COMP
fn config_words_for_the_four_single_ended_inputs() {
    let mut bus = Mock::new(&[]);
    let adc = Ads1115::new(
        bus.clone(),
        0x48,
        NoopDelay::new(),
        Ads1115Settings::default(),
    )
    .unwrap();
    // OS=1, MUX=100..111, PGA=001 (±4.096 V), MODE=1, DR=111 (860 SPS), COMP_QUE=11.
    assert_eq!(adc.config_word(AdcInput::Ain0), 0b1_100_001_1_111_00011);
    assert_eq!(adc.config_word(AdcInput::Ain0), 0xC3E3);
    assert_eq!(adc.config_word(AdcInput::Ain1), 0xD3E3);
    assert_eq!(adc.config_word(AdcInput::Ain2), 0xE3E3);
    assert_eq!(adc.config_word(AdcInput::Ain3), 0xF3E3);
    let adc = Ads1115::new(
        bus.clone(),
        0x48,
        NoopDelay::new(),
        settings(FullScale::V2_048, DataRate::Sps128),
    )
    .unwrap();
    // PGA=010, DR=100: the chip's power-up values, but single shot and OS set.
    assert_eq!(adc.config_word(AdcInput::Ain1), 0xD583);
    let adc = Ads1115::new(
        bus.clone(),
        0x48,
        NoopDelay::new(),
        settings(FullScale::V6_144, DataRate::Sps8),
    )
    .unwrap();
    assert_eq!(adc.config_word(AdcInput::Ain3), 0xF103);
    bus.done();
}

#[test]
fn single_shot_writes_config_waits_polls_os_and_reads_the_conversion() {
    let mut bus = Mock::new(&[
        T::write_read(0x49, vec![0x01], vec![0x85, 0x83]), // idle (OS = 1): nothing pending
        T::write(0x49, vec![0x01, 0xD3, 0xE3]),            // pointer 0x01, config MSB, LSB
        T::write_read(0x49, vec![0x01], vec![0x53, 0xE3]), // OS = 0: converting
        T::write_read(0x49, vec![0x01], vec![0xD3, 0xE3]), // OS = 1: done
        T::write_read(0x49, vec![0x00], vec![0x3E, 0x80]), // +16000 counts
    ]);
    // 1.1 conversion times (1/860 s = 1163 µs, +10 % for the oscillator) and the
    // 25 µs power-up, then one poll pause.
    let mut delay = CheckedDelay::new(&[Delay::delay_us(1305), Delay::delay_us(100)]);
    let mut adc =
        Ads1115::new(bus.clone(), 0x49, delay.clone(), Ads1115Settings::default()).unwrap();
    assert_eq!(adc.read_voltage_v(AdcInput::Ain1).unwrap(), 2.0); // 16000 × 125 µV
    bus.done();
    delay.done();
}

#[test]
fn conversions_are_twos_complement() {
    let mut expected = Vec::new();
    for raw in [0x7FFFu16, 0x0001, 0xFFFF, 0x8000] {
        expected.extend([
            T::write_read(0x48, vec![0x01], vec![0x85, 0x83]),
            T::write(0x48, vec![0x01, 0xC3, 0xE3]),
            T::write_read(0x48, vec![0x01], vec![0xC3, 0xE3]),
            T::write_read(0x48, vec![0x00], raw.to_be_bytes().to_vec()),
        ]);
    }
    let mut bus = Mock::new(&expected);
    let mut adc = Ads1115::new(
        bus.clone(),
        0x48,
        NoopDelay::new(),
        Ads1115Settings::default(),
    )
    .unwrap();
    assert_eq!(adc.read_raw(AdcInput::Ain0).unwrap(), 32767);
    assert_eq!(adc.read_raw(AdcInput::Ain0).unwrap(), 1);
    assert_eq!(adc.read_voltage_v(AdcInput::Ain0).unwrap(), -125e-6);
    assert_eq!(adc.read_voltage_v(AdcInput::Ain0).unwrap(), -4.096);
    bus.done();
}

#[test]
fn os_never_set_is_a_timeout_after_the_poll_budget() {
    // 860 SPS: a 1305 µs first wait, 1770 µs in all; polls 1 ms apart: 2.
    let s = Ads1115Settings {
        poll_interval_us: 1000,
        ..Ads1115Settings::default()
    };
    assert_eq!(
        (s.first_wait_us(), s.budget_us(), s.poll_budget()),
        (1305, 1770, 2)
    );
    let mut bus = Mock::new(&[
        T::write_read(0x4B, vec![0x01], vec![0x85, 0x83]),
        T::write(0x4B, vec![0x01, 0xF3, 0xE3]),
        T::write_read(0x4B, vec![0x01], vec![0x73, 0xE3]),
        T::write_read(0x4B, vec![0x01], vec![0x73, 0xE3]),
    ]);
    let mut adc = Ads1115::new(bus.clone(), 0x4B, NoopDelay::new(), s).unwrap();
    let err = adc.read_raw(AdcInput::Ain3).unwrap_err();
    assert!(
        matches!(
            err,
            Error::Timeout {
                device: "ADS1115",
                address: 0x4B,
                polls: 2
            }
        ),
        "{err}"
    );
    bus.done();
}

#[test]
fn nack_on_the_conversion_read() {
    let nack = ErrorKind::NoAcknowledge(NoAcknowledgeSource::Data);
    let mut bus = Mock::new(&[
        T::write_read(0x48, vec![0x01], vec![0x85, 0x83]),
        T::write(0x48, vec![0x01, 0xC3, 0xE3]),
        T::write_read(0x48, vec![0x01], vec![0xC3, 0xE3]),
        T::write_read(0x48, vec![0x00], vec![0, 0]).with_error(nack),
    ]);
    let mut adc = Ads1115::new(
        bus.clone(),
        0x48,
        NoopDelay::new(),
        Ads1115Settings::default(),
    )
    .unwrap();
    let err = adc.read_raw(AdcInput::Ain0).unwrap_err();
    assert!(
        matches!(err, Error::I2c { address: 0x48, op: I2cOp::ReadRegister { register: 0x00 }, kind } if kind == nack),
        "{err}"
    );
    bus.done();
}

#[test]
fn addresses_rates_ranges_and_inputs_are_validated() {
    let mut bus = Mock::new(&[]);
    for address in [0x47, 0x4C, 0x60] {
        assert!(matches!(
            Ads1115::new(
                bus.clone(),
                address,
                NoopDelay::new(),
                Ads1115Settings::default()
            ),
            Err(Error::InvalidAddress {
                device: "ADS1115",
                min: 0x48,
                max: 0x4B,
                ..
            })
        ));
    }
    assert!(AdcInput::from_index(4).is_err());
    assert_eq!(AdcInput::from_index(3).unwrap(), AdcInput::Ain3);
    assert!(DataRate::from_sps(100).is_err());
    assert_eq!(DataRate::from_sps(475).unwrap(), DataRate::Sps475);
    assert!(FullScale::from_volts(5.0).is_err());
    assert_eq!(FullScale::from_volts(0.256).unwrap(), FullScale::V0_256);
    assert_eq!(DataRate::Sps8.conversion_time_us(), 125_000);
    bus.done();
}

#[test]
fn a_conversion_left_running_is_waited_for_before_the_next_trigger() {
    // A timed-out call left AIN0 converting (OS = 0): the next read of AIN1
    // waits for it to end instead of sending a trigger the chip would ignore.
    let mut bus = Mock::new(&[
        T::write_read(0x48, vec![0x01], vec![0x43, 0xE3]), // converting
        T::write_read(0x48, vec![0x01], vec![0xC3, 0xE3]), // idle
        T::write(0x48, vec![0x01, 0xD3, 0xE3]),
        T::write_read(0x48, vec![0x01], vec![0xD3, 0xE3]),
        T::write_read(0x48, vec![0x00], vec![0x00, 0x10]),
    ]);
    let mut adc = Ads1115::new(
        bus.clone(),
        0x48,
        NoopDelay::new(),
        Ads1115Settings::default(),
    )
    .unwrap();
    assert_eq!(adc.read_raw(AdcInput::Ain1).unwrap(), 16);
    bus.done();
}

#[test]
fn a_chip_that_never_goes_idle_gives_a_stale_error_not_a_value() {
    let s = Ads1115Settings {
        poll_interval_us: 1000,
        ..Ads1115Settings::default()
    };
    // Budget 1770 µs at 1 ms steps: reads at 0, 1, 2 ms.
    let mut bus = Mock::new(&[
        T::write_read(0x48, vec![0x01], vec![0x43, 0xE3]),
        T::write_read(0x48, vec![0x01], vec![0x43, 0xE3]),
        T::write_read(0x48, vec![0x01], vec![0x43, 0xE3]),
    ]);
    let mut adc = Ads1115::new(bus.clone(), 0x48, NoopDelay::new(), s).unwrap();
    let err = adc.read_raw(AdcInput::Ain0).unwrap_err();
    assert!(
        matches!(
            err,
            Error::Stale {
                device: "ADS1115",
                address: 0x48,
                ..
            }
        ),
        "{err}"
    );
    bus.done();
}

#[test]
fn budgets_follow_the_data_rate() {
    for (sps, first, total) in [
        (8, 137_525, 187_525),
        (128, 8_620, 11_745),
        (860, 1305, 1770),
    ] {
        let s = Ads1115Settings {
            data_rate: rispa_hw::drivers::DataRate::from_sps(sps).unwrap(),
            ..Ads1115Settings::default()
        };
        assert_eq!(
            (s.first_wait_us(), s.budget_us()),
            (first, total),
            "{sps} SPS"
        );
        assert!(s.poll_budget() >= 2);
    }
}

#[test]
fn init_takes_a_chip_out_of_continuous_mode_and_checks_the_config_read_back() {
    // Left converting continuously by another program: MODE = 0, OS reads 0.
    let mut bus = Mock::new(&[
        T::write_read(0x48, vec![0x01], vec![0x04, 0x83]),
        T::write(0x48, vec![0x01, 0x43, 0xE3]), // AIN0, single-shot, OS = 0: nothing starts
        T::write_read(0x48, vec![0x01], vec![0x43, 0xE3]), // kept; the last conversion runs
        T::write_read(0x48, vec![0x01], vec![0x43, 0xE3]),
        T::write_read(0x48, vec![0x01], vec![0xC3, 0xE3]), // idle
    ]);
    let mut adc = Ads1115::new(
        bus.clone(),
        0x48,
        NoopDelay::new(),
        Ads1115Settings::default(),
    )
    .unwrap();
    adc.init(AdcInput::Ain0).unwrap();
    let notes = adc.take_notes();
    assert_eq!(notes.len(), 1, "{notes:?}");
    assert!(
        notes[0].contains("0x48") && notes[0].contains("continuous mode"),
        "{notes:?}"
    );
    bus.done();

    // At its power-up config an ADS1115 is idle: no note.
    let mut bus = Mock::new(&[
        T::write_read(0x49, vec![0x01], vec![0x85, 0x83]),
        T::write(0x49, vec![0x01, 0x53, 0xE3]),
        T::write_read(0x49, vec![0x01], vec![0xD3, 0xE3]),
        T::write_read(0x49, vec![0x01], vec![0xD3, 0xE3]),
    ]);
    let mut adc = Ads1115::new(
        bus.clone(),
        0x49,
        NoopDelay::new(),
        Ads1115Settings::default(),
    )
    .unwrap();
    adc.init(AdcInput::Ain1).unwrap();
    assert!(adc.take_notes().is_empty());
    bus.done();
}

#[test]
fn a_config_register_that_does_not_read_back_is_not_an_ads1115() {
    // A TMP102 at 0x48 has a config register at pointer 0x01 too; it does
    // not keep an ADS1115's word.
    let mut bus = Mock::new(&[
        T::write_read(0x48, vec![0x01], vec![0x60, 0xA0]),
        T::write(0x48, vec![0x01, 0x43, 0xE3]),
        T::write_read(0x48, vec![0x01], vec![0x60, 0xA0]),
    ]);
    let mut adc = Ads1115::new(
        bus.clone(),
        0x48,
        NoopDelay::new(),
        Ads1115Settings::default(),
    )
    .unwrap();
    let err = adc.init(AdcInput::Ain0).unwrap_err();
    assert!(
        matches!(
            err,
            Error::ConfigNotKept {
                device: "ADS1115",
                address: 0x48,
                register: 0x01,
                wrote: 0x43E3,
                found: 0x60A0,
                mask: 0x7FFF
            }
        ),
        "{err}"
    );
    assert!(err.is_rig_fault());
    bus.done();
}

#[test]
fn a_chip_switched_to_continuous_mid_run_is_set_back_before_the_trigger() {
    let mut bus = Mock::new(&[
        T::write_read(0x48, vec![0x01], vec![0x04, 0x83]), // continuous, converting
        T::write(0x48, vec![0x01, 0x53, 0xE3]),            // single-shot again, OS = 0
        T::write_read(0x48, vec![0x01], vec![0xD3, 0xE3]), // idle
        T::write(0x48, vec![0x01, 0xD3, 0xE3]),            // the trigger
        T::write_read(0x48, vec![0x01], vec![0xD3, 0xE3]),
        T::write_read(0x48, vec![0x00], vec![0x00, 0x20]),
    ]);
    let mut adc = Ads1115::new(
        bus.clone(),
        0x48,
        NoopDelay::new(),
        Ads1115Settings::default(),
    )
    .unwrap();
    assert_eq!(adc.read_raw(AdcInput::Ain1).unwrap(), 32);
    assert_eq!(adc.take_notes().len(), 1);
    bus.done();
}
