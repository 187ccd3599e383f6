//! I2cRig from a configuration: start-up vent, sensor init, read/command/vent
//! cycles, sensor dropouts, and SafeRig on top, all as exact I2C traffic.

use std::sync::{Arc, Mutex};

use embedded_hal::i2c::{ErrorKind, NoAcknowledgeSource};
use embedded_hal_mock::eh1::delay::NoopDelay;
use embedded_hal_mock::eh1::i2c::{Mock, Transaction as T};
use rispa_hw::{
    Error, I2cOp, I2cRig, Part, Rig, RigConfig, SafeRig, SafetyEvent, ValveLimits, VentReason,
};

use crate::common::{ads_convert, select, vcnl_init, vcnl_measure, VCNL};

const NACK: ErrorKind = ErrorKind::NoAcknowledge(NoAcknowledgeSource::Address);

/// Two channels: sensors behind ports 0 and 1 of a mux at 0x70, DACs at 0x60
/// and 0x61 and one ADS1115 at 0x48 (inputs 0 and 1) directly on the bus.
const TWO: &str = r#"
name = "two"
default_bus = "/dev/i2c-1"

[[channel]]
sensor = { mux = { address = 0x70, port = 0 } }
dac = { address = 0x60, pressure_at_code_0_kpa = -100.0, pressure_at_code_4095_kpa = 150.0 }
adc = { address = 0x48, input = 0, voltage_low_v = 0.0, pressure_low_kpa = -100.0, voltage_high_v = 4.0, pressure_high_kpa = 150.0 }

[[channel]]
sensor = { mux = { address = 0x70, port = 1 } }
dac = { address = 0x61, pressure_at_code_0_kpa = -100.0, pressure_at_code_4095_kpa = 150.0 }
adc = { address = 0x48, input = 1, voltage_low_v = 0.0, pressure_low_kpa = -100.0, voltage_high_v = 4.0, pressure_high_kpa = 150.0 }
"#;

/// The fast write of the 0 Pa code (1638 = 0x666) to the DAC at `address`.
fn vent(address: u8) -> T {
    T::write(address, vec![0x06, 0x66])
}

/// Opening TWO: both valves vented first, then both sensors set up behind their ports.
fn startup() -> Vec<T> {
    let mut t = vec![vent(0x60), vent(0x61), select(0x70, 0)];
    t.extend(vcnl_init());
    t.push(select(0x70, 1));
    t.extend(vcnl_init());
    t
}

fn open(text: &str, mock: &Mock) -> rispa_hw::Result<I2cRig<Mock, NoopDelay>> {
    let config = RigConfig::from_toml_str(text)?;
    I2cRig::from_config(&config, |_path| Ok(mock.clone()), NoopDelay::new)
}

#[test]
fn startup_read_command_and_vent_send_exactly_these_bytes() {
    let mut expected = startup();
    // read_all: per channel, the sensor behind its port, then its feedback input.
    expected.push(select(0x70, 0));
    expected.extend(vcnl_measure(1200));
    expected.extend(ads_convert(0x48, 0xC3E3, 16000)); // AIN0: 2.0 V → +25 kPa
    expected.push(select(0x70, 1));
    expected.extend(vcnl_measure(3400));
    expected.extend(ads_convert(0x48, 0xD3E3, 0)); // AIN1: 0 V → −100 kPa
                                                   // command_all(+80 kPa, −80 kPa): codes 2948 = 0xB84 and 328 = 0x148.
    expected.push(T::write(0x60, vec![0x0B, 0x84]));
    expected.push(T::write(0x61, vec![0x01, 0x48]));
    // vent_all: the 0 Pa code to both.
    expected.extend([vent(0x60), vent(0x61)]);

    let mut mock = Mock::new(&expected);
    let mut rig = open(TWO, &mock).unwrap();
    assert_eq!(rig.n_channels(), 2);
    assert_eq!(rig.name(), "two");
    let reading = rig.read_all().unwrap();
    assert_eq!(reading.counts, vec![Some(1200), Some(3400)]);
    assert_eq!(reading.pressure_pa, vec![25e3, -100e3]);
    rig.command_all(&[80e3, -80e3]).unwrap();
    rig.vent_all().unwrap();
    mock.done();
}

#[test]
fn a_sensor_that_does_not_answer_reads_as_none() {
    let mut expected = startup();
    expected.push(select(0x70, 0));
    expected.push(T::write(VCNL, vec![0x80, 0x08]).with_error(NACK)); // sensor 0 gone
    expected.extend(ads_convert(0x48, 0xC3E3, 16000));
    expected.push(select(0x70, 1));
    expected.push(T::write(VCNL, vec![0x80, 0x08]));
    expected.extend((0..20).map(|_| T::write_read(VCNL, vec![0x80], vec![0x08]))); // never ready
    expected.extend(ads_convert(0x48, 0xD3E3, 16000));
    let mut mock = Mock::new(&expected);
    let mut rig = open(TWO, &mock).unwrap();
    let reading = rig.read_all().unwrap();
    assert_eq!(reading.counts, vec![None, None]);
    assert_eq!(reading.pressure_pa, vec![25e3, 25e3]);
    mock.done();
}

#[test]
fn a_wrong_product_id_fails_the_start_up_with_the_channel() {
    let mut expected = vec![vent(0x60), vent(0x61), select(0x70, 0)];
    expected.extend(vcnl_init());
    expected.push(select(0x70, 1));
    expected.push(T::write_read(VCNL, vec![0x81], vec![0x00]));
    let mut mock = Mock::new(&expected);
    let err = open(TWO, &mock).unwrap_err();
    assert!(
        matches!(&err, Error::Channel { channel: 1, part: Part::RangeSensor, cause }
            if matches!(**cause, Error::WrongDevice { found: 0x00, .. })),
        "{err}"
    );
    assert_eq!(
        err.to_string(),
        "channel 1 range sensor: device at 0x13 is not a VCNL4010: register 0x81 reads 0x00, expected 0x21"
    );
    mock.done();
}

#[test]
fn start_up_tries_to_vent_every_valve_even_if_one_fails() {
    let mut mock = Mock::new(&[vent(0x60).with_error(NACK), vent(0x61)]);
    let err = open(TWO, &mock).unwrap_err();
    assert!(
        matches!(
            err.root(),
            Error::I2c {
                address: 0x60,
                op: I2cOp::FastWrite,
                ..
            }
        ),
        "{err}"
    );
    assert!(matches!(
        err,
        Error::Channel {
            channel: 0,
            part: Part::ValveDac,
            ..
        }
    ));
    mock.done();
}

#[test]
fn wrong_length_commands_send_nothing() {
    let mut mock = Mock::new(&startup());
    let mut rig = open(TWO, &mock).unwrap();
    let err = rig.command_all(&[0.0; 3]).unwrap_err();
    assert!(
        matches!(
            err,
            Error::DimensionMismatch {
                expected: 2,
                got: 3,
                ..
            }
        ),
        "{err}"
    );
    mock.done();
}

#[test]
fn safe_rig_rejects_out_of_range_before_any_i2c_and_vents_on_drop() {
    // Only the start-up and the drop's vent: the rejected commands send nothing.
    let mut expected = startup();
    expected.extend([vent(0x60), vent(0x61)]);
    let mut mock = Mock::new(&expected);
    let events = Arc::new(Mutex::new(Vec::new()));
    {
        let sink = Arc::clone(&events);
        let rig = open(TWO, &mock).unwrap();
        let mut rig = rig
            .into_safe(ValveLimits::paper())
            .with_listener(move |e: &SafetyEvent| sink.lock().unwrap().push(e.clone()));
        let err = rig.command_all(&[0.0, 150e3]).unwrap_err();
        assert!(matches!(err, Error::OutOfRange { channel: 1, .. }), "{err}");
        assert_eq!(
            err.to_string(),
            "channel 1: pressure 150.000 kPa is outside the valve range -80.000 … 140.000 kPa; nothing was sent"
        );
        assert!(rig.command_all(&[f64::NAN, 0.0]).is_err());
        assert!(rig.command_all(&[-81e3, 0.0]).is_err());
    }
    mock.done();
    let events = events.lock().unwrap();
    assert_eq!(events.len(), 4);
    assert!(matches!(
        events[3],
        SafetyEvent::Vented {
            reason: VentReason::Drop,
            n_channels: 2,
            error: None
        }
    ));
}

#[test]
fn safe_rig_vents_when_the_feedback_fails() {
    let mut expected = startup();
    expected.push(select(0x70, 0));
    expected.extend(vcnl_measure(1));
    expected.push(T::write(0x48, vec![0x01, 0xC3, 0xE3]).with_error(NACK));
    expected.extend([vent(0x60), vent(0x61)]); // the vent after the error; none at drop
    let mut mock = Mock::new(&expected);
    {
        let mut rig = SafeRig::new(open(TWO, &mock).unwrap(), ValveLimits::paper());
        let err = rig.read_all().unwrap_err();
        assert!(
            matches!(
                err,
                Error::Channel {
                    channel: 0,
                    part: Part::FeedbackAdc,
                    ..
                }
            ),
            "{err}"
        );
        assert!(rig.is_vented());
        assert!(matches!(
            rig.command_all(&[0.0, 0.0]),
            Err(Error::Vented { .. })
        ));
    }
    mock.done();
}

#[test]
fn two_muxes_on_one_bus_release_their_ports_after_each_use() {
    let text = TWO.replacen("address = 0x70, port = 1", "address = 0x71, port = 1", 1);
    let mut expected = vec![vent(0x60), vent(0x61), select(0x70, 0)];
    expected.extend(vcnl_init());
    expected.push(T::write(0x70, vec![0x00]));
    expected.push(select(0x71, 1));
    expected.extend(vcnl_init());
    expected.push(T::write(0x71, vec![0x00]));
    let mut mock = Mock::new(&expected);
    open(&text, &mock).unwrap();
    mock.done();
}

#[test]
fn each_bus_is_opened_once_and_devices_go_to_their_own_bus() {
    // Channel 1's sensor on a second bus, with a mux of its own at 0x70.
    let text = TWO.replacen(
        "sensor = { mux = { address = 0x70, port = 1 } }",
        "sensor = { bus = \"/dev/i2c-0\", mux = { address = 0x70, port = 1 } }",
        1,
    );
    let mut main = vec![vent(0x60), vent(0x61), select(0x70, 0)];
    main.extend(vcnl_init());
    let mut other = vec![select(0x70, 1)];
    other.extend(vcnl_init());
    let (mut bus1, mut bus0) = (Mock::new(&main), Mock::new(&other));
    let opened = Arc::new(Mutex::new(Vec::new()));
    let config = RigConfig::from_toml_str(&text).unwrap();
    let log = Arc::clone(&opened);
    let rig = I2cRig::from_config(
        &config,
        |path| {
            log.lock().unwrap().push(path.to_owned());
            Ok(if path == "/dev/i2c-0" {
                bus0.clone()
            } else {
                bus1.clone()
            })
        },
        NoopDelay::new,
    )
    .unwrap();
    assert_eq!(*opened.lock().unwrap(), vec!["/dev/i2c-1", "/dev/i2c-0"]);
    drop(rig);
    bus1.done();
    bus0.done();
}

#[test]
fn the_example_rig_starts_up_with_dacs_behind_the_mux_ports() {
    fn assert_send<T: Send>(_: &T) {}
    let mut expected = Vec::new();
    for port in 0..5 {
        expected.push(select(0x70, port)); // each MCP4725 at 0x62 sits behind its own port
        expected.push(vent(0x62));
    }
    for port in 0..5 {
        expected.push(select(0x70, port));
        expected.extend(vcnl_init());
    }
    // One reading of channel 4: sensor behind port 4, feedback on the second ADS1115 (0x49, AIN0).
    let mut reading = vec![];
    for port in 0..5u8 {
        reading.push(select(0x70, port));
        reading.extend(vcnl_measure(u16::from(port)));
        let (address, config) = if port < 4 {
            (0x48, 0xC3E3 | (u16::from(port) << 12))
        } else {
            (0x49, 0xC3E3)
        };
        reading.extend(ads_convert(address, config, 16000));
    }
    expected.extend(reading);
    // SafeRig's drop: the 0 Pa code behind every port.
    for port in 0..5 {
        expected.push(select(0x70, port));
        expected.push(vent(0x62));
    }
    let mut mock = Mock::new(&expected);
    {
        let config = RigConfig::from_toml_str(RigConfig::EXAMPLE_TOML).unwrap();
        let rig = I2cRig::from_config(&config, |_| Ok(mock.clone()), NoopDelay::new).unwrap();
        let mut rig = rig.into_safe(config.valve_limits().unwrap());
        assert_send(&rig);
        let reading = rig.read_all().unwrap();
        assert_eq!(reading.counts, (0..5).map(Some).collect::<Vec<_>>());
        assert_eq!(reading.pressure_pa, vec![25e3; 5]);
    }
    mock.done();
}
