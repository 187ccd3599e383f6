//! The Linux backend: `/dev/i2c-N` buses through `linux-embedded-hal`
//! (feature `linux`), with the errno mapped so that retries see a NACK, a
//! lock on each bus device across processes, and an optional watchdog.
//!
//! - **Errors.** The Raspberry Pi's `i2c-bcm2835` driver reports a NACK as
//!   `EREMOTEIO`, which `linux-embedded-hal` 0.5 turns into
//!   `ErrorKind::Other`, so a glitch would never be retried. [`LinuxI2c`]
//!   maps the kernel's I2C fault codes (Documentation/i2c/fault-codes.rst):
//!   `ENXIO`, `EREMOTEIO` → NACK of the address, `ENODEV` → NACK of data,
//!   `EAGAIN` → arbitration loss, `EIO`, `ETIMEDOUT`, `EPROTO` → bus error.
//! - **Lock.** Each bus device is locked (`flock(LOCK_EX | LOCK_NB)`, through
//!   [`std::fs::File::try_lock`]) for the rig's lifetime: a second rispa
//!   refuses to start ([`Error::BusBusy`]) instead of switching the mux
//!   under the first. Tools that do not lock (`i2cdetect`) are not stopped
//!   by it: run them as `flock /dev/i2c-1 i2cdetect -y 1`, which waits.
//! - **Watchdog.** With `[watchdog] device = "/dev/watchdog"`, the device is
//!   opened at start and written on every `read_all`; if rispa hangs or dies
//!   without closing it, the kernel's watchdog resets the board after its
//!   timeout (15 s on a Raspberry Pi's `bcm2835_wdt`). A normal end writes
//!   the magic `V` before closing, which stops it. A reset does *not* reset
//!   the DACs (their supply stays up): see docs/rig.md for the power path.
//!
//! The user running rispa needs read-write access to the bus devices (on a
//! Raspberry Pi: membership of the `i2c` group).

use std::fs::File;
use std::io::Write;

use embedded_hal::i2c::{ErrorKind, ErrorType, I2c, NoAcknowledgeSource, Operation};
use linux_embedded_hal::{Delay, I2cdev};

use crate::config::RigConfig;
use crate::error::{Error, Result};
use crate::i2c_rig::{Backend, I2cRig, StartOptions};
use crate::safety::SafeRig;

const ENXIO: i32 = 6;
const EIO: i32 = 5;
const EAGAIN: i32 = 11;
const ENODEV: i32 = 19;
const EPROTO: i32 = 71;
const ETIMEDOUT: i32 = 110;
const EREMOTEIO: i32 = 121;

/// The embedded-hal kind of a kernel I2C errno.
pub fn kind_of_errno(errno: i32) -> ErrorKind {
    match errno {
        ENXIO | EREMOTEIO => ErrorKind::NoAcknowledge(NoAcknowledgeSource::Address),
        ENODEV => ErrorKind::NoAcknowledge(NoAcknowledgeSource::Data),
        EAGAIN => ErrorKind::ArbitrationLoss,
        EIO | ETIMEDOUT | EPROTO => ErrorKind::Bus,
        _ => ErrorKind::Other,
    }
}

/// A bus error with its errno mapped.
#[derive(Debug)]
pub struct LinuxI2cError {
    kind: ErrorKind,
    message: String,
}

impl embedded_hal::i2c::Error for LinuxI2cError {
    fn kind(&self) -> ErrorKind {
        self.kind
    }
}

impl core::fmt::Display for LinuxI2cError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(&self.message)
    }
}

/// A locked `/dev/i2c-N` whose errors carry the right kind.
pub struct LinuxI2c {
    dev: I2cdev,
    _lock: File,
}

impl core::fmt::Debug for LinuxI2c {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("LinuxI2c").finish_non_exhaustive()
    }
}

impl ErrorType for LinuxI2c {
    type Error = LinuxI2cError;
}

impl I2c for LinuxI2c {
    fn transaction(
        &mut self,
        address: u8,
        operations: &mut [Operation<'_>],
    ) -> std::result::Result<(), Self::Error> {
        self.dev.transaction(address, operations).map_err(|e| {
            let errno = match e.inner() {
                i2cdev::linux::LinuxI2CError::Errno(n) => Some(*n),
                i2cdev::linux::LinuxI2CError::Io(io) => io.raw_os_error(),
            };
            LinuxI2cError {
                kind: errno.map_or(ErrorKind::Other, kind_of_errno),
                message: e.to_string(),
            }
        })
    }
}

/// Opens and locks one bus device.
///
/// # Errors
/// [`Error::BusOpen`] with the operating system's reason, [`Error::BusBusy`]
/// when another process holds the lock.
pub fn open_bus(path: &str) -> Result<LinuxI2c> {
    let lock = File::open(path).map_err(|e| Error::BusOpen {
        path: path.to_owned(),
        message: e.to_string(),
    })?;
    match lock.try_lock() {
        Ok(()) => {}
        Err(std::fs::TryLockError::WouldBlock) => {
            return Err(Error::BusBusy {
                path: path.to_owned(),
            })
        }
        Err(std::fs::TryLockError::Error(e)) => {
            return Err(Error::BusOpen {
                path: path.to_owned(),
                message: format!("cannot lock it: {e}"),
            })
        }
    }
    let dev = I2cdev::new(path).map_err(|e| Error::BusOpen {
        path: path.to_owned(),
        message: e.to_string(),
    })?;
    Ok(LinuxI2c { dev, _lock: lock })
}

/// The Linux [`Backend`]: locked buses, `std` delays, the monotonic clock,
/// and GPIO lines of the character devices (`gpiochip = "/dev/gpiochip0"`,
/// `line = N`: a mux reset, a selector, through the kernel's GPIO uAPI).
/// A line is held for the rig's lifetime (the kernel refuses a second user)
/// and goes back to the kernel, as an input, when the rig is dropped.
#[derive(Debug)]
pub struct LinuxBackend {
    start: std::time::Instant,
}

impl LinuxBackend {
    /// A backend.
    pub fn new() -> Self {
        Self {
            start: std::time::Instant::now(),
        }
    }
}

impl Default for LinuxBackend {
    fn default() -> Self {
        Self::new()
    }
}

impl Backend for LinuxBackend {
    type Bus = LinuxI2c;
    type Delay = Delay;
    fn open_bus(&mut self, path: &str) -> Result<LinuxI2c> {
        open_bus(path)
    }
    fn delay(&mut self) -> Delay {
        Delay
    }
    fn now_secs(&mut self) -> f64 {
        self.start.elapsed().as_secs_f64()
    }

    /// Requests `line` of `chip` as an output, released (inactive) at once.
    fn open_line(
        &mut self,
        chip: &str,
        line: u32,
        active_low: bool,
    ) -> Result<Box<dyn crate::gpio::DigitalOutput>> {
        let name = format!("{chip} line {line}");
        let refused = |e: gpio_cdev::Error| Error::Device {
            what: "GPIO line",
            path: name.clone(),
            message: e.to_string(),
        };
        let mut device = gpio_cdev::Chip::new(chip).map_err(refused)?;
        // Released: low for an active-high output, high for an active-low one.
        let handle = device
            .get_line(line)
            .and_then(|l| {
                l.request(
                    gpio_cdev::LineRequestFlags::OUTPUT,
                    u8::from(active_low),
                    "rispa",
                )
            })
            .map_err(refused)?;
        Ok(Box::new(CdevLine {
            handle,
            name,
            active_low,
        }))
    }
}

/// One GPIO line of a Linux character device, as a [`crate::gpio::DigitalOutput`].
struct CdevLine {
    handle: gpio_cdev::LineHandle,
    name: String,
    active_low: bool,
}

impl crate::gpio::DigitalOutput for CdevLine {
    fn set_asserted(&mut self, asserted: bool) -> Result<()> {
        let high = asserted != self.active_low;
        self.handle
            .set_value(u8::from(high))
            .map_err(|e| Error::Device {
                what: "GPIO line",
                path: self.name.clone(),
                message: e.to_string(),
            })
    }

    fn describe(&self) -> String {
        format!(
            "{}{}",
            self.name,
            if self.active_low { " (active low)" } else { "" }
        )
    }
}

/// The hardware watchdog: kicked by every write, stopped by the magic `V` on drop.
pub struct Watchdog {
    file: File,
    path: String,
}

impl Watchdog {
    /// Opens (and so starts) the watchdog.
    ///
    /// # Errors
    /// [`Error::Device`].
    pub fn open(path: &str) -> Result<Self> {
        let file = std::fs::OpenOptions::new()
            .write(true)
            .open(path)
            .map_err(|e| Error::Device {
                what: "watchdog",
                path: path.to_owned(),
                message: e.to_string(),
            })?;
        Ok(Self {
            file,
            path: path.to_owned(),
        })
    }

    /// Kicks it.
    ///
    /// # Errors
    /// [`Error::Device`].
    pub fn kick(&mut self) -> Result<()> {
        self.file.write_all(b"k").map_err(|e| Error::Device {
            what: "watchdog",
            path: self.path.clone(),
            message: e.to_string(),
        })
    }
}

impl Drop for Watchdog {
    fn drop(&mut self) {
        // The magic close: a clean exit stops the watchdog.
        let _ = self.file.write_all(b"V");
    }
}

/// A rig on Linux I2C character devices.
pub type LinuxRig = I2cRig<LinuxI2c, Delay>;

/// Opens the buses of `config` and builds the rig ([`I2cRig::open`]), with
/// the watchdog if the configuration has one.
///
/// # Errors
/// As [`I2cRig::open`], [`Error::BusOpen`], [`Error::BusBusy`], or the watchdog's [`Error::Device`].
pub fn open_rig(config: &RigConfig, start: &StartOptions) -> Result<LinuxRig> {
    let (mut rig, report) = I2cRig::open(config, &mut LinuxBackend::new(), start)?;
    for warning in report.warnings {
        log::warn!("{warning}");
    }
    if let Some(w) = &config.watchdog {
        let mut dog = Watchdog::open(&w.device)?;
        rig.set_tick(Box::new(move || dog.kick()));
    }
    Ok(rig)
}

/// [`open_rig`], wrapped in a [`SafeRig`] with the configuration's valve limits.
///
/// # Errors
/// As [`open_rig`].
pub fn open_safe_rig(config: &RigConfig, start: &StartOptions) -> Result<SafeRig<LinuxRig>> {
    let limits = config.valve_limits()?;
    Ok(open_rig(config, start)?.into_safe(limits))
}

/// The Linux rig can move to another thread (and into a Python object).
const _: () = {
    const fn assert_send<T: Send>() {}
    assert_send::<SafeRig<LinuxRig>>();
};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_pi_nack_is_retryable() {
        assert!(crate::bus::is_retryable(kind_of_errno(EREMOTEIO)));
        assert!(crate::bus::is_retryable(kind_of_errno(ENXIO)));
        assert!(crate::bus::is_retryable(kind_of_errno(EAGAIN)));
        assert!(!crate::bus::is_retryable(kind_of_errno(13)));
    }

    #[test]
    fn a_missing_gpio_chip_is_one_line_naming_it() {
        let err = LinuxBackend::new()
            .open_line("/nonexistent/gpiochip9", 17, true)
            .err()
            .expect("no such chip");
        let text = err.to_string();
        assert!(text.contains("/nonexistent/gpiochip9 line 17"), "{text}");
        assert!(!text.contains('\n'), "{text}");
    }

    #[test]
    fn a_missing_bus_names_its_path() {
        let err = open_bus("/nonexistent/i2c-9").unwrap_err();
        assert!(err.to_string().contains("/nonexistent/i2c-9"), "{err}");
    }

    #[test]
    fn a_locked_bus_is_refused() {
        let dir = std::env::temp_dir().join(format!("rispa-lock-{}", std::process::id()));
        std::fs::write(&dir, b"").unwrap();
        let held = File::open(&dir).unwrap();
        held.try_lock().unwrap();
        let err = open_bus(dir.to_str().unwrap()).unwrap_err();
        assert!(matches!(err, Error::BusBusy { .. }), "{err}");
        drop(held);
        let _ = std::fs::remove_file(&dir);
    }
}
