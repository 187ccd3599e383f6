//! Transactions shared by several tests.

use embedded_hal_mock::eh1::i2c::Transaction as T;

/// The VCNL4010's address.
pub const VCNL: u8 = 0x13;

/// A VCNL4010 init with default settings: product ID, on-demand mode, 200 mA, rate code 0.
pub fn vcnl_init() -> Vec<T> {
    vec![
        T::write_read(VCNL, vec![0x81], vec![0x21]),
        T::write(VCNL, vec![0x80, 0x00]),
        T::write(VCNL, vec![0x83, 20]),
        T::write(VCNL, vec![0x82, 0x00]),
    ]
}

/// One on-demand proximity measurement: no earlier result pending, ready at
/// the first poll, answering `counts`.
pub fn vcnl_measure(counts: u16) -> Vec<T> {
    vec![
        T::write_read(VCNL, vec![0x80], vec![0x00]),
        T::write(VCNL, vec![0x80, 0x08]),
        T::write_read(VCNL, vec![0x80], vec![0x20]),
        T::write_read(VCNL, vec![0x87], counts.to_be_bytes().to_vec()),
        T::write_read(VCNL, vec![0x83], vec![20]),
    ]
}

/// Selecting `port` on the mux at `mux`.
pub fn select(mux: u8, port: u8) -> T {
    T::write(mux, vec![1 << port])
}

/// One ADS1115 single-shot conversion with `config`: idle before (OS = 1),
/// ready at the first poll, answering `raw`.
pub fn ads_convert(address: u8, config: u16, raw: i16) -> Vec<T> {
    let [hi, lo] = config.to_be_bytes();
    vec![
        T::write_read(address, vec![0x01], vec![0x85, 0x83]),
        T::write(address, vec![0x01, hi, lo]),
        T::write_read(address, vec![0x01], vec![hi, lo]),
        T::write_read(address, vec![0x00], raw.to_be_bytes().to_vec()),
    ]
}
