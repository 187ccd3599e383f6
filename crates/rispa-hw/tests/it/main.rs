//! rispa-hw's integration tests, one binary.
//!
//! The driver tests spell out every I2C transaction byte by byte with
//! embedded-hal-mock: `Transaction::write(address, bytes)` is a write the
//! driver must send, `Transaction::write_read(address, sent, answered)` a
//! register read (pointer written, then the answer read after a repeated
//! start). A mock fails the test on any other traffic, and `done()` fails it
//! if an expected transaction was not sent.

mod ads1115;
mod common;
mod config;
mod i2c_rig;
mod mcp4725;
mod safe_rig;
mod sensor_on_mux;
mod tca9548a;
mod valve;
mod vcnl4010;
