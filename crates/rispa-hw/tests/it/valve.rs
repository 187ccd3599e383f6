//! ValveDac (pressure → DAC code) and ValveFeedback (volts → pressure).

use embedded_hal_mock::eh1::delay::NoopDelay;
use embedded_hal_mock::eh1::i2c::{Mock, Transaction as T};
use rispa_hw::drivers::{AdcInput, Ads1115, Ads1115Settings, Mcp4725, ValveDac, ValveFeedback};
use rispa_hw::{Error, LinearMap};

use crate::common::ads_convert;

/// Code 0 = −100 kPa, code 4095 = +150 kPa.
fn valve(bus: &Mock) -> ValveDac<Mock> {
    ValveDac::new(Mcp4725::new(bus.clone(), 0x62).unwrap(), -100e3, 150e3).unwrap()
}

#[test]
fn pressures_map_linearly_to_the_nearest_code() {
    let mut bus = Mock::new(&[
        T::write(0x62, vec![0x06, 0x66]), // 0 Pa → 1638 = 0x666
        T::write(0x62, vec![0x0F, 0x5B]), // +140 kPa → 3931.2 → 3931 = 0xF5B
        T::write(0x62, vec![0x01, 0x48]), // −80 kPa → 327.6 → 328 = 0x148
        T::write(0x62, vec![0x00, 0x00]), // −100 kPa → 0
        T::write(0x62, vec![0x0F, 0xFF]), // +150 kPa → 4095
    ]);
    let mut v = valve(&bus);
    assert_eq!(v.vent().unwrap(), 1638);
    assert_eq!(v.set_pressure_pa(140e3).unwrap(), 3931);
    assert_eq!(v.set_pressure_pa(-80e3).unwrap(), 328);
    assert_eq!(v.set_pressure_pa(-100e3).unwrap(), 0);
    assert_eq!(v.set_pressure_pa(150e3).unwrap(), 4095);
    assert_eq!(v.pressure_for_code_pa(1638), 0.0);
    assert_eq!(v.pressure_range_pa(), (-100e3, 150e3));
    bus.done();
}

#[test]
fn pressures_the_calibration_cannot_express_are_rejected_before_any_traffic() {
    let mut bus = Mock::new(&[]);
    let mut v = valve(&bus);
    for p in [160e3, -101e3, f64::NAN, f64::INFINITY] {
        let err = v.set_pressure_pa(p).unwrap_err();
        assert!(
            matches!(err, Error::DacRange { min_pa, max_pa, .. } if min_pa == -100e3 && max_pa == 150e3),
            "{err}"
        );
    }
    bus.done();
}

#[test]
fn an_inverting_amplifier_calibration_works() {
    let mut bus = Mock::new(&[T::write(0x62, vec![0x09, 0x99])]);
    let mut v = ValveDac::new(Mcp4725::new(bus.clone(), 0x62).unwrap(), 150e3, -100e3).unwrap();
    assert_eq!(v.vent().unwrap(), 0x999); // 4095 − 1638 = 2457
    bus.done();
}

#[test]
fn the_vent_code_can_be_stored_as_the_power_up_output() {
    // Write DAC and EEPROM, then the status read until RDY/BSY = 1 (busy once).
    let mut bus = Mock::new(&[
        T::write(0x62, vec![0x60, 0x66, 0x60]),
        T::read(0x62, vec![0x40, 0x66, 0x60, 0x08, 0x00]),
        T::read(0x62, vec![0xC0, 0x66, 0x60, 0x06, 0x66]),
    ]);
    let mut v = valve(&bus);
    assert_eq!(
        v.store_vent_as_power_up(&mut NoopDelay::new()).unwrap(),
        0x666
    );
    bus.done();
}

#[test]
fn degenerate_calibrations_are_rejected() {
    let bus = Mock::new(&[]);
    assert!(ValveDac::new(Mcp4725::new(bus.clone(), 0x62).unwrap(), 1e3, 1e3).is_err());
    assert!(ValveDac::new(Mcp4725::new(bus.clone(), 0x62).unwrap(), f64::NAN, 1e3).is_err());
    assert!(LinearMap::through(1.0, 0.0, 1.0, 5.0).is_err());
    bus.clone().done();
}

#[test]
fn feedback_volts_map_linearly_to_pressure() {
    // 0 V → −100 kPa, 4 V → +150 kPa; 16000 counts at ±4.096 V = 2.0 V → +25 kPa.
    let mut bus = Mock::new(&ads_convert(0x48, 0xE3E3, 16000));
    let adc = Ads1115::new(
        bus.clone(),
        0x48,
        NoopDelay::new(),
        Ads1115Settings::default(),
    )
    .unwrap();
    let map = LinearMap::through(0.0, -100e3, 4.0, 150e3).unwrap();
    let mut fb = ValveFeedback::new(adc, AdcInput::Ain2, map);
    assert_eq!(fb.read_pressure_pa().unwrap(), 25e3);
    bus.done();
}
