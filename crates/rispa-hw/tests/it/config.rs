//! The rig configuration: topologies, defaults, validation messages (one line naming the key).

use rispa_hw::config::{SensorSettingsConfig, Topology, ValvePlan};
use rispa_hw::{Error, RigConfig, ValveLimits};

const ADC: &str = "supply_v = 5.0, voltage_low_v = 0.0, pressure_low_kpa = -100.0, voltage_high_v = 4.0, pressure_high_kpa = 150.0";
const DAC: &str =
    "supply_v = 5.0, pressure_at_code_0_kpa = -100.0, pressure_at_code_4095_kpa = 150.0";
/// The root bus at 3.3 V and mux 0x70's ports pulled up to 5 V.
const LEVELS: &str = "[[mux]]\naddress = 0x70\nports_v = 5.0\n";

/// A bipolar configuration: one `[[channel]]` per (sensor, dac, monitor), 5 V parts behind mux ports.
fn config(head: &str, channels: &[(&str, &str, &str)]) -> String {
    let mut text = format!("name = \"test\"\ndefault_bus = \"/dev/i2c-1\"\n{LEVELS}{head}\n");
    for (sensor, dac, adc) in channels {
        text += &format!("[[channel]]\ntopology = \"bipolar\"\nsensor = {{ {sensor} }}\ndac = {{ {dac}, {DAC} }}\nmonitor = {{ {adc}, {ADC} }}\n");
    }
    text
}

/// Channel `port` of a one-channel rig with its DAC and ADC behind port `port`.
fn behind(port: u8, dac: u8, adc_input: u8) -> (String, String, String) {
    let mux = format!("mux = {{ address = 0x70, port = {port} }}");
    (
        mux.clone(),
        format!("address = {dac:#04x}, {mux}"),
        format!("address = 0x48, input = {adc_input}, mux = {{ address = 0x70, port = 7 }}"),
    )
}

fn message(text: &str) -> String {
    match RigConfig::from_toml_str(text) {
        Err(Error::Config { message }) => message,
        other => panic!("expected a configuration error, got {other:?}"),
    }
}

fn one(port: u8) -> String {
    let (s, d, a) = behind(port, 0x62, 0);
    config("", &[(&s, &d, &a)])
}

#[test]
fn both_examples_parse_and_round_trip() {
    for (text, topology, inputs) in [
        (RigConfig::EXAMPLE_TOML, Topology::Bipolar, 5),
        (RigConfig::DUAL_EXAMPLE_TOML, Topology::DualRegulator, 15),
    ] {
        let config = RigConfig::from_toml_str(text).unwrap();
        assert_eq!(config.n_channels(), 5);
        assert_eq!(config.buses().unwrap(), vec!["/dev/i2c-1"]);
        assert_eq!(config.valve_limits().unwrap(), ValveLimits::paper());
        assert_eq!(config.speed_hz("/dev/i2c-1"), 400_000);
        for (i, ch) in config.channels.iter().enumerate() {
            assert_eq!(ch.topology(i).unwrap(), topology);
        }
        let n_inputs: usize = config.channels.iter().map(|c| c.inputs().len()).sum();
        assert_eq!(n_inputs, inputs);
        let again = RigConfig::from_toml_str(&config.to_toml_string().unwrap()).unwrap();
        assert_eq!(again, config);
    }
    let dual = RigConfig::from_toml_str(RigConfig::DUAL_EXAMPLE_TOML).unwrap();
    let ValvePlan::DualRegulator {
        vacuum_dac,
        pressure_dac,
        ..
    } = dual.channels[0].valve(0).unwrap()
    else {
        panic!("dual example is not dual");
    };
    assert_eq!(
        (vacuum_dac.vent_code(), pressure_dac.vent_code()),
        (Some(0), Some(0))
    );
    let bipolar = RigConfig::from_toml_str(RigConfig::EXAMPLE_TOML).unwrap();
    assert_eq!(
        bipolar.channels[0].dac.as_ref().unwrap().vent_code(),
        Some(1638)
    );
}

#[test]
fn the_valve_table_gives_the_rig_its_dynamics_and_refuses_bad_ones() {
    use rispa_hw::{Rig, ValveDynamics};
    let config = RigConfig::from_toml_str(&one(0)).unwrap();
    assert_eq!(config.valve.dynamics(), ValveDynamics::default());
    let slow = format!(
        "{}\n[valve]\ntime_constant_secs = 0.2\nslew_kpa_per_s = 100.0\n",
        one(0)
    );
    let config = RigConfig::from_toml_str(&slow).unwrap();
    let dynamics = ValveDynamics {
        time_constant_secs: 0.2,
        slew_pa_per_s: 1e5,
        vent_time_constant_secs: None,
    };
    assert_eq!(config.valve.dynamics(), dynamics);
    let (rig, _) = rispa_hw::sim_bus::SimRig::open(
        &config,
        rispa_hw::MockConfig::paper(1, 0),
        &Default::default(),
        &Default::default(),
    )
    .unwrap();
    assert_eq!(rig.valve_dynamics(), dynamics);
    for (table, word) in [
        ("time_constant_secs = 0.0", "time constant"),
        ("slew_kpa_per_s = -5.0", "slew"),
        ("vent_time_constant_secs = 100.0", "vent time constant"),
    ] {
        let text = format!("{}\n[valve]\n{table}\n", one(0));
        let err = RigConfig::from_toml_str(&text).unwrap_err().to_string();
        assert!(
            err.contains(word) && err.contains("not allowed") && !err.contains('\n'),
            "{err}"
        );
    }
}

#[test]
fn defaults_fill_the_optional_tables() {
    let config = RigConfig::from_toml_str(&one(0)).unwrap();
    assert_eq!(config.sensor_settings, SensorSettingsConfig::default());
    let monitor = config.channels[0].monitor.as_ref().unwrap();
    assert_eq!((monitor.full_scale_v, monitor.data_rate_sps), (4.096, 860));
    assert_eq!(config.speed_hz("/dev/i2c-1"), 100_000);
    assert_eq!(config.retry.attempts, 3);
    assert!(config.start.require_vent_eeprom);
}

#[test]
fn a_missing_topology_names_the_key() {
    let text = one(0).replace("topology = \"bipolar\"\n", "");
    assert_eq!(
        message(&text),
        "channel 0: missing key `topology`: give topology = \"bipolar\" (one proportional valve) or \"dual-regulator\" (vacuum and pressure regulators and a selector)"
    );
    let text = one(0).replace("\"bipolar\"", "\"tripolar\"");
    assert!(
        message(&text).contains("unknown variant `tripolar`"),
        "{}",
        message(&text)
    );
}

#[test]
fn each_topology_needs_its_own_keys() {
    let text = one(0).replace("\"bipolar\"", "\"dual-regulator\"");
    assert_eq!(
        message(&text),
        "channel 0 (dual-regulator): key `dac` belongs to the other topology; remove it or change `topology`"
    );
    let dual =
        RigConfig::DUAL_EXAMPLE_TOML.replacen("selector = { expander = \"io\", pin = 0 }\n", "", 1);
    assert_eq!(
        message(&dual),
        "channel 0 (dual-regulator): missing key `selector`"
    );
}

#[test]
fn a_duplicated_address_on_a_segment() {
    let (s0, d0, a0) = behind(0, 0x62, 0);
    let (s1, _, a1) = behind(0, 0x63, 1);
    let text = config(
        "",
        &[
            (&s0, &d0, &a0),
            (&s1.replace("port = 0", "port = 1"), &d0, &a1),
        ],
    );
    assert_eq!(
        message(&text),
        "address collision: channel 0 valve DAC and channel 1 valve DAC are both at 0x62 behind mux 0x70 port 0 on /dev/i2c-1"
    );
    let text = config(
        "",
        &[(&s0, &d0, &a0), (&s1, &d0.replace("0x62", "0x63"), &a1)],
    );
    assert_eq!(
        message(&text),
        "duplicate mux port: channel 0 range sensor and channel 1 range sensor are both at 0x13 behind mux 0x70 port 0 on /dev/i2c-1"
    );
    let (s1, d1, _) = behind(1, 0x62, 0);
    let text = config("", &[(&s0, &d0, &a0), (&s1, &d1, &a0)]);
    assert_eq!(
        message(&text),
        "channel 0 feedback ADC and channel 1 feedback ADC both use input 0 of the ADS1115 at 0x48 behind mux 0x70 port 7 on /dev/i2c-1"
    );
}

#[test]
fn a_mux_port_out_of_range() {
    let text = one(0).replacen("port = 0", "port = 8", 1);
    assert_eq!(
        message(&text),
        "channel 0 sensor: mux.port = 8 is out of range: give 0 … 7"
    );
    let text = one(0).replacen("address = 0x70, port = 0", "address = 0x78, port = 0", 1);
    assert_eq!(
        message(&text),
        "channel 0 sensor: TCA9548A address 0x78 is outside 0x70..=0x77"
    );
}

#[test]
fn a_5_v_part_on_the_root_bus_needs_a_level_shifter() {
    // The ADC moved to the root segment of the 3.3 V bus.
    let text = one(0).replace(", mux = { address = 0x70, port = 7 }", "");
    assert_eq!(
        message(&text),
        "channel 0 feedback ADC (ADS1115 at 0x48 directly on /dev/i2c-1): supply_v = 5 V needs SDA/SCL high at 3.50 V or more, but its segment is pulled up to 3.3 V; put it behind a mux port pulled up to its supply ([[mux]] ports_v), or declare a shifter: [[bus]] path = \"/dev/i2c-1\", level_shifter = \"PCA9306\", segment_v = 5"
    );
    // Declared: accepted.
    let shifted = text.replace(
        "[[mux]]",
        "[[bus]]\npath = \"/dev/i2c-1\"\nlevel_shifter = \"PCA9306\"\nsegment_v = 5.0\n\n[[mux]]",
    );
    RigConfig::from_toml_str(&shifted).unwrap();
    // A 3.3 V MCP4725 behind a 5 V port: its pins tolerate 3.6 V only.
    let text = one(0).replacen(
        "supply_v = 5.0, pressure_at",
        "supply_v = 3.3, pressure_at",
        1,
    );
    assert!(
        message(&text).contains("above the 3.6 V its pins tolerate"),
        "{}",
        message(&text)
    );
}

#[test]
fn dac_calibrations_must_cover_their_share_of_the_range() {
    let text = one(0).replace(
        "pressure_at_code_0_kpa = -100.0",
        "pressure_at_code_0_kpa = -75.0",
    );
    assert_eq!(
        message(&text),
        "channel 0 dac: the calibration spans -75 … 150 kPa, which does not cover -80 … 140 kPa of the valve range; fix the calibration or narrow valve_limits"
    );
    let dual = RigConfig::DUAL_EXAMPLE_TOML.replacen(
        "pressure_at_code_4095_kpa = -100.0",
        "pressure_at_code_4095_kpa = -60.0",
        1,
    );
    assert_eq!(
        message(&dual),
        "channel 0 vacuum_dac: the calibration spans -60 … 0 kPa, which does not cover -80 … 0 kPa of the valve range; fix the calibration or narrow valve_limits"
    );
}

#[test]
fn outputs_and_expanders() {
    let pcf = RigConfig::DUAL_EXAMPLE_TOML.replace("part = \"mcp23017\"", "part = \"pcf8574\"");
    assert_eq!(
        message(&pcf),
        "channel 0 selector: a PCF8574 pin is high at power-up, so an output on it must be active_low = true (asserted = low) to start released"
    );
    let twice = RigConfig::DUAL_EXAMPLE_TOML.replacen("pin = 1 }", "pin = 0 }", 1);
    assert_eq!(
        message(&twice),
        "channel 0 selector and channel 1 selector both use expander io pin 0"
    );
    let unknown = RigConfig::DUAL_EXAMPLE_TOML.replacen(
        "expander = \"io\", pin = 0",
        "expander = \"oi\", pin = 0",
        1,
    );
    assert!(
        message(&unknown).starts_with("channel 0 selector: expander = \"oi\" is not declared"),
        "{}",
        message(&unknown)
    );
}

#[test]
fn kernel_mux_buses_are_ports_of_their_parent() {
    // Channel 0's DAC on the kernel's bus for port 0 of mux 0x70: it collides
    // with a DAC at the same address on that port through the software mux.
    let text = one(0)
        .replace("[[mux]]", "[[bus]]\npath = \"/dev/i2c-20\"\nkernel_mux = { parent = \"/dev/i2c-9\", address = 0x71, port = 0 }\n\n[[mux]]");
    RigConfig::from_toml_str(&text).unwrap();
    let clash = text
        .replacen(
            "address = 0x70, port = 0 }",
            "address = 0x71, port = 0 }",
            1,
        )
        .replace(
            "default_bus = \"/dev/i2c-1\"",
            "default_bus = \"/dev/i2c-9\"",
        );
    assert!(
        message(&clash).contains("driven by the kernel"),
        "{}",
        message(&clash)
    );
}

#[test]
fn unknown_keys_missing_buses_and_empty_rigs() {
    let typo = one(0).replace("default_bus", "defalt_bus");
    let m = message(&typo);
    assert!(
        m.contains("unknown field `defalt_bus`") && m.contains("line 2"),
        "{m}"
    );
    let no_bus = one(0).replace("default_bus = \"/dev/i2c-1\"\n", "");
    assert_eq!(
        message(&no_bus),
        "[[mux]] 0x70: no bus given and no default_bus"
    );
    assert_eq!(
        message("name = \"empty\"\n"),
        "no [[channel]] tables: a rig needs at least one channel"
    );
    let bad_led = one(0).replace(
        "[[mux]]",
        "[sensor_settings]\nled_current_ma = 250\n\n[[mux]]",
    );
    assert!(
        message(&bad_led).starts_with("sensor_settings: VCNL4010 IR LED current"),
        "{}",
        message(&bad_led)
    );
    let bad_retry = one(0).replace("[[mux]]", "[retry]\nattempts = 0\n\n[[mux]]");
    assert!(
        message(&bad_retry).starts_with("retry.attempts = 0"),
        "{}",
        message(&bad_retry)
    );
}

#[test]
fn a_missing_file_names_the_path() {
    let err = RigConfig::from_toml_file("/nonexistent/rig.toml").unwrap_err();
    assert!(matches!(err, Error::Io(_)));
    assert!(
        err.to_string().starts_with("/nonexistent/rig.toml: "),
        "{err}"
    );
}
