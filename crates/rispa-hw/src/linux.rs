//! The Linux backend: opens `/dev/i2c-N` buses with `linux-embedded-hal` (feature `linux`).
//!
//! The user running rispa needs read-write access to the bus devices (on a
//! Raspberry Pi: membership of the `i2c` group).

use linux_embedded_hal::{Delay, I2cdev};

use crate::config::RigConfig;
use crate::error::{Error, Result};
use crate::i2c_rig::I2cRig;
use crate::safety::SafeRig;

/// A rig on Linux I2C character devices.
pub type LinuxRig = I2cRig<I2cdev, Delay>;

/// Opens one bus device.
///
/// # Errors
/// [`Error::BusOpen`] with the operating system's reason.
pub fn open_bus(path: &str) -> Result<I2cdev> {
    I2cdev::new(path).map_err(|e| Error::BusOpen {
        path: path.to_owned(),
        message: e.to_string(),
    })
}

/// Opens the buses of `config` and builds the rig ([`I2cRig::from_config`]); every valve is vented.
///
/// # Errors
/// As [`I2cRig::from_config`], with [`Error::BusOpen`] for a bus that cannot be opened.
pub fn open_rig(config: &RigConfig) -> Result<LinuxRig> {
    I2cRig::from_config(config, open_bus, || Delay)
}

/// [`open_rig`], wrapped in a [`SafeRig`] with the configuration's valve limits.
///
/// # Errors
/// As [`open_rig`].
pub fn open_safe_rig(config: &RigConfig) -> Result<SafeRig<LinuxRig>> {
    let limits = config.valve_limits()?;
    Ok(open_rig(config)?.into_safe(limits))
}

/// The Linux rig can move to another thread (and into a Python object).
const _: () = {
    const fn assert_send<T: Send>() {}
    assert_send::<SafeRig<LinuxRig>>();
};
