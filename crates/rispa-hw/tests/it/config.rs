//! The rig configuration: parsing, defaults, validation messages.

use rispa_hw::config::SensorSettingsConfig;
use rispa_hw::{Error, RigConfig, ValveLimits};

const ADC: &str = "voltage_low_v = 0.0, pressure_low_kpa = -100.0, voltage_high_v = 4.0, pressure_high_kpa = 150.0";
const DAC: &str = "pressure_at_code_0_kpa = -100.0, pressure_at_code_4095_kpa = 150.0";

/// A configuration with `channels` `[[channel]]` tables, each given as (sensor, dac, adc) inline tables.
fn config(head: &str, channels: &[(&str, &str, &str)]) -> String {
    let mut text = format!("name = \"test\"\ndefault_bus = \"/dev/i2c-1\"\n{head}\n");
    for (sensor, dac, adc) in channels {
        text += &format!("[[channel]]\nsensor = {{ {sensor} }}\ndac = {{ {dac}, {DAC} }}\nadc = {{ {adc}, {ADC} }}\n");
    }
    text
}

fn message(text: &str) -> String {
    match RigConfig::from_toml_str(text) {
        Err(Error::Config { message }) => message,
        other => panic!("expected a configuration error, got {other:?}"),
    }
}

#[test]
fn the_example_parses_and_round_trips() {
    let config = RigConfig::from_toml_str(RigConfig::EXAMPLE_TOML).unwrap();
    assert_eq!(config.name, "example-ring");
    assert_eq!(config.n_channels(), 5);
    assert_eq!(config.buses().unwrap(), vec!["/dev/i2c-1"]);
    assert_eq!(
        config
            .muxes_on_bus("/dev/i2c-1")
            .into_iter()
            .collect::<Vec<_>>(),
        vec![0x70]
    );
    assert_eq!(config.valve_limits().unwrap(), ValveLimits::paper());
    assert_eq!(config.channels[4].adc.address, 0x49);
    let again = RigConfig::from_toml_str(&config.to_toml_string().unwrap()).unwrap();
    assert_eq!(again, config);
}

#[test]
fn defaults_fill_the_optional_tables() {
    let text = config(
        "",
        &[(
            "mux = { address = 0x70, port = 0 }",
            "address = 0x62",
            "address = 0x48, input = 0",
        )],
    );
    let config = RigConfig::from_toml_str(&text).unwrap();
    assert_eq!(config.valve_limits().unwrap(), ValveLimits::paper());
    assert_eq!(config.sensor_settings, SensorSettingsConfig::default());
    assert_eq!(config.sensor_settings.led_current_ma, 200);
    assert_eq!(config.channels[0].adc.full_scale_v, 4.096);
    assert_eq!(config.channels[0].adc.data_rate_sps, 860);
}

#[test]
fn duplicate_mux_port() {
    let text = config(
        "",
        &[
            (
                "mux = { address = 0x70, port = 2 }",
                "address = 0x60",
                "address = 0x48, input = 0",
            ),
            (
                "mux = { address = 0x70, port = 2 }",
                "address = 0x61",
                "address = 0x48, input = 1",
            ),
        ],
    );
    assert_eq!(
        message(&text),
        "duplicate mux port: channel 0 range sensor and channel 1 range sensor are both at 0x13 behind mux 0x70 port 2 on /dev/i2c-1"
    );
}

#[test]
fn two_sensors_without_a_mux() {
    let text = config(
        "",
        &[
            ("", "address = 0x60", "address = 0x48, input = 0"),
            ("", "address = 0x61", "address = 0x48, input = 1"),
        ],
    );
    assert!(
        message(&text).starts_with("two VCNL4010s share a bus segment"),
        "{}",
        message(&text)
    );
}

#[test]
fn the_same_port_number_on_another_mux_or_bus_is_fine() {
    let text = config(
        "",
        &[
            (
                "mux = { address = 0x70, port = 2 }",
                "address = 0x60",
                "address = 0x48, input = 0",
            ),
            (
                "mux = { address = 0x71, port = 2 }",
                "address = 0x61",
                "address = 0x48, input = 1",
            ),
            (
                "bus = \"/dev/i2c-0\", mux = { address = 0x70, port = 2 }",
                "address = 0x62",
                "address = 0x48, input = 2",
            ),
        ],
    );
    let config = RigConfig::from_toml_str(&text).unwrap();
    assert_eq!(config.buses().unwrap(), vec!["/dev/i2c-1", "/dev/i2c-0"]);
    assert_eq!(config.muxes_on_bus("/dev/i2c-1").len(), 2);
}

#[test]
fn addresses_and_ports_out_of_range() {
    let one = |sensor: &str, dac: &str, adc: &str| message(&config("", &[(sensor, dac, adc)]));
    let ok_s = "mux = { address = 0x70, port = 0 }";
    assert_eq!(
        one(
            "mux = { address = 0x78, port = 0 }",
            "address = 0x62",
            "address = 0x48, input = 0"
        ),
        "channel 0 range sensor: TCA9548A address 0x78 is outside 0x70..=0x77"
    );
    assert_eq!(
        one(
            "mux = { address = 0x70, port = 8 }",
            "address = 0x62",
            "address = 0x48, input = 0"
        ),
        "channel 0 range sensor: TCA9548A port = 8 is not supported: 0 ..= 7"
    );
    assert_eq!(
        one(ok_s, "address = 0x50", "address = 0x48, input = 0"),
        "channel 0 valve DAC: MCP4725 address 0x50 is outside 0x60..=0x67"
    );
    assert_eq!(
        one(ok_s, "address = 0x62", "address = 0x4C, input = 0"),
        "channel 0 feedback ADC: ADS1115 address 0x4c is outside 0x48..=0x4b"
    );
    assert!(
        one(ok_s, "address = 0x62", "address = 0x48, input = 4").contains("single-ended input = 4")
    );
    assert!(one(
        ok_s,
        "address = 0x62",
        "address = 0x48, input = 0, data_rate_sps = 100"
    )
    .contains("data rate"));
    // An address that does not fit in a byte is a parse error with its position.
    let m = one(ok_s, "address = 0x162", "address = 0x48, input = 0");
    assert!(m.contains("line 6"), "{m}");
}

#[test]
fn one_adc_serves_several_channels_but_not_twice_on_one_input() {
    let text = config(
        "",
        &[
            (
                "mux = { address = 0x70, port = 0 }",
                "address = 0x60",
                "address = 0x48, input = 3",
            ),
            (
                "mux = { address = 0x70, port = 1 }",
                "address = 0x61",
                "address = 0x48, input = 3",
            ),
        ],
    );
    assert_eq!(
        message(&text),
        "channel 0 feedback ADC and channel 1 feedback ADC both use input 3 of the ADS1115 at 0x48 directly on /dev/i2c-1"
    );
}

#[test]
fn two_dacs_at_one_address() {
    let text = config(
        "",
        &[
            (
                "mux = { address = 0x70, port = 0 }",
                "address = 0x62",
                "address = 0x48, input = 0",
            ),
            (
                "mux = { address = 0x70, port = 1 }",
                "address = 0x62",
                "address = 0x48, input = 1",
            ),
        ],
    );
    assert_eq!(
        message(&text),
        "address collision: channel 0 valve DAC and channel 1 valve DAC are both at 0x62 directly on /dev/i2c-1"
    );
}

#[test]
fn a_device_behind_a_port_collides_with_the_same_address_on_the_bus() {
    let text = config(
        "",
        &[
            (
                "mux = { address = 0x70, port = 0 }",
                "address = 0x62",
                "address = 0x48, input = 0",
            ),
            (
                "mux = { address = 0x70, port = 1 }",
                "address = 0x62, mux = { address = 0x70, port = 1 }",
                "address = 0x48, input = 1",
            ),
        ],
    );
    assert_eq!(
        message(&text),
        "address collision: channel 1 valve DAC at 0x62 behind mux 0x70 port 1 on /dev/i2c-1 and channel 0 valve DAC at the same address directly on /dev/i2c-1 (the port connects them)"
    );
}

#[test]
fn the_dac_calibration_must_cover_the_valve_range() {
    let text = config(
        "[valve_limits]\nmin_kpa = -90.0\nmax_kpa = 140.0",
        &[("", "address = 0x62", "address = 0x48, input = 0")],
    )
    .replace(
        "pressure_at_code_0_kpa = -100.0",
        "pressure_at_code_0_kpa = -85.0",
    );
    assert_eq!(
        message(&text),
        "channel 0 valve DAC: the calibration spans -85 … 150 kPa, which does not cover the valve range -90 … 140 kPa; fix the calibration or narrow valve_limits"
    );
}

#[test]
fn valve_limits_must_include_zero() {
    let text = config(
        "[valve_limits]\nmin_kpa = 10.0\nmax_kpa = 140.0",
        &[("", "address = 0x62", "address = 0x48, input = 0")],
    );
    assert!(
        message(&text).starts_with("valve_limits: "),
        "{}",
        message(&text)
    );
}

#[test]
fn unknown_keys_missing_buses_and_empty_rigs() {
    let typo = config("", &[("", "address = 0x62", "address = 0x48, input = 0")])
        .replace("default_bus", "defalt_bus");
    let m = message(&typo);
    assert!(
        m.contains("unknown field `defalt_bus`") && m.contains("line 2"),
        "{m}"
    );

    let no_bus = config("", &[("", "address = 0x62", "address = 0x48, input = 0")])
        .replace("default_bus = \"/dev/i2c-1\"\n", "");
    assert_eq!(
        message(&no_bus),
        "channel 0 range sensor: no bus given and no default_bus"
    );

    assert_eq!(
        message("name = \"empty\"\n"),
        "no [[channel]] tables: a rig needs at least one channel"
    );
    let bad_led = config(
        "[sensor_settings]\nled_current_ma = 250",
        &[("", "address = 0x62", "address = 0x48, input = 0")],
    );
    assert!(
        message(&bad_led).starts_with("sensor_settings: VCNL4010 IR LED current"),
        "{}",
        message(&bad_led)
    );
}

#[test]
fn a_missing_file_names_the_path() {
    let err = RigConfig::from_toml_file("/nonexistent/rig.toml").unwrap_err();
    assert!(matches!(err, Error::Io { .. }));
    assert!(
        err.to_string().starts_with("/nonexistent/rig.toml: "),
        "{err}"
    );
}
