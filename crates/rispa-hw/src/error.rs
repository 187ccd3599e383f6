//! The crate's error type: one enum whose variants carry the numbers a caller needs.

use core::fmt;

use embedded_hal::i2c::ErrorKind;
use rispa_core::units::pa_to_kpa;

/// `Result` with the rig layer's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// What an I2C operation was doing when it failed (part of [`Error::I2c`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum I2cOp {
    /// Writing a one-byte register (register pointer, then value).
    WriteRegister {
        /// The register address.
        register: u8,
    },
    /// Reading a register (register pointer written, then read with a repeated start).
    ReadRegister {
        /// The register address.
        register: u8,
    },
    /// Writing the TCA9548A control byte (the port bitmask).
    WriteControl {
        /// The bitmask: bit n enables port n, 0 disconnects every port.
        mask: u8,
    },
    /// Reading the TCA9548A control byte.
    ReadControl,
    /// An MCP4725 fast-mode write (two bytes).
    FastWrite,
    /// An MCP4725 write-DAC-register command (0x40 + three bytes).
    WriteDacRegister,
    /// An MCP4725 write-DAC-register-and-EEPROM command (0x60 + three bytes).
    WriteDacAndEeprom,
    /// Reading the MCP4725's five status bytes.
    ReadDac,
    /// Writing a PCF8574's port byte.
    WritePort,
    /// Reading a PCF8574's port byte.
    ReadPort,
}

impl fmt::Display for I2cOp {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::WriteRegister { register } => write!(f, "writing register {register:#04x}"),
            Self::ReadRegister { register } => write!(f, "reading register {register:#04x}"),
            Self::WriteControl { mask } => write!(f, "writing the mux control byte {mask:#04x}"),
            Self::ReadControl => f.write_str("reading the mux control byte"),
            Self::FastWrite => f.write_str("a DAC fast write"),
            Self::WriteDacRegister => f.write_str("writing the DAC register"),
            Self::WriteDacAndEeprom => f.write_str("writing the DAC register and EEPROM"),
            Self::ReadDac => f.write_str("reading the DAC status"),
            Self::WritePort => f.write_str("writing the expander port"),
            Self::ReadPort => f.write_str("reading the expander port"),
        }
    }
}

/// Which part of a rig channel an error came from (part of [`Error::Channel`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize)]
pub enum Part {
    /// The valve set-point DAC (MCP4725).
    ValveDac,
    /// The valve pressure-feedback ADC (ADS1115).
    FeedbackAdc,
    /// The range sensor (VCNL4010, usually behind a TCA9548A).
    RangeSensor,
    /// The vacuum regulator's set-point DAC (dual-regulator channels).
    VacuumDac,
    /// The pressure regulator's set-point DAC (dual-regulator channels).
    PressureDac,
    /// The vacuum regulator's monitor input (dual-regulator channels).
    VacuumMonitor,
    /// The pressure regulator's monitor input (dual-regulator channels).
    PressureMonitor,
    /// The SPA's own pressure transducer.
    SpaSensor,
    /// The selector valve's digital output (dual-regulator channels).
    Selector,
}

impl fmt::Display for Part {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::ValveDac => "valve DAC",
            Self::FeedbackAdc => "feedback ADC",
            Self::RangeSensor => "range sensor",
            Self::VacuumDac => "vacuum DAC",
            Self::PressureDac => "pressure DAC",
            Self::VacuumMonitor => "vacuum monitor",
            Self::PressureMonitor => "pressure monitor",
            Self::SpaSensor => "SPA pressure sensor",
            Self::Selector => "selector",
        })
    }
}

/// Everything that can go wrong in `rispa-hw`.
///
/// Messages are one line; pressures are shown in kPa, the fields hold Pa.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// An I2C transaction failed (NACK, arbitration loss, bus error, ...).
    #[error("I2C error at address {address:#04x} while {op}: {kind}")]
    I2c {
        /// The 7-bit address the transaction went to.
        address: u8,
        /// What the driver was doing.
        op: I2cOp,
        /// The embedded-hal error kind reported by the bus.
        kind: ErrorKind,
    },
    /// An identification register read back something else than the expected chip.
    #[error(
        "device at {address:#04x} is not a {expected_device}: register {register:#04x} reads {found:#04x}, expected {expected:#04x}"
    )]
    WrongDevice {
        /// The chip the driver expected.
        expected_device: &'static str,
        /// The 7-bit address.
        address: u8,
        /// The identification register.
        register: u8,
        /// The expected value.
        expected: u8,
        /// The value read.
        found: u8,
    },
    /// A configuration register that does not keep what was written: the
    /// chip at the address is not the expected one, or it lost its
    /// configuration again right after it was written (a supply fault).
    #[error(
        "{device} at {address:#04x}: register {register:#04x} reads {found:#06x} after writing {wrote:#06x} (bits {mask:#06x} compared); it does not keep its configuration"
    )]
    ConfigNotKept {
        /// The chip.
        device: &'static str,
        /// The 7-bit address.
        address: u8,
        /// The register.
        register: u8,
        /// The value written.
        wrote: u16,
        /// The value read back.
        found: u16,
        /// The bits that must read back as written.
        mask: u16,
    },
    /// A conversion or measurement did not finish within the bounded number of polls.
    #[error("{device} at {address:#04x}: no result after {polls} polls")]
    Timeout {
        /// The chip that did not finish.
        device: &'static str,
        /// The 7-bit address.
        address: u8,
        /// How many times the ready flag was polled.
        polls: u32,
    },
    /// A sample that cannot be fresh: the chip still holds (or keeps
    /// reporting) an earlier result, so the reading is flagged invalid.
    #[error("{device} at {address:#04x}: {reason}; the sample is not fresh")]
    Stale {
        /// The chip.
        device: &'static str,
        /// The 7-bit address.
        address: u8,
        /// What was seen.
        reason: String,
    },
    /// A DAC whose EEPROM (its power-up output) does not hold its vent code.
    #[error(
        "MCP4725 at {address:#04x}: its EEPROM holds code {found_code} (power-down bits {found_power_down}), not the vent code {vent_code}, so it would power up at {found_kpa:.1} kPa; run `rispa rig prepare --rig-config FILE` (or override the check)"
    )]
    EepromNotVent {
        /// The 7-bit address.
        address: u8,
        /// The code in the EEPROM.
        found_code: u16,
        /// The EEPROM's power-down bits.
        found_power_down: u8,
        /// The code of 0 kPa.
        vent_code: u16,
        /// The pressure the EEPROM code commands (kPa).
        found_kpa: f64,
    },
    /// The start-up self-test: after venting, an input does not read 0 kPa.
    #[error(
        "self-test: {input} reads {:.2} kPa {settle_secs} s after venting; expected 0 ± {:.2} kPa (a valve that does not vent, a wiring or calibration fault)",
        pa_to_kpa(*.pressure_pa), pa_to_kpa(*.tolerance_pa)
    )]
    SelfTest {
        /// Which input, e.g. `channel 2 vacuum monitor`.
        input: String,
        /// What it read (Pa).
        pressure_pa: f64,
        /// The tolerance (Pa).
        tolerance_pa: f64,
        /// How long after the vent (s).
        settle_secs: f64,
    },
    /// A TCA9548A whose control byte does not read back as written.
    #[error("TCA9548A at {address:#04x}: control byte reads {found:#04x} after writing {expected:#04x}{}", if *.reset_tried { " (also after a reset)" } else { " (no reset line configured)" })]
    MuxStuck {
        /// The mux address.
        address: u8,
        /// The byte written.
        expected: u8,
        /// The byte read back.
        found: u8,
        /// Whether a reset through its RESET line was tried.
        reset_tried: bool,
    },
    /// Another process holds the bus (`flock` on the bus device).
    #[error("I2C bus {path} is in use by another process (it holds a lock on the device); stop it, or wait")]
    BusBusy {
        /// The bus device.
        path: String,
    },
    /// A GPIO line or the watchdog could not be used.
    #[error("{what} {path}: {message}")]
    Device {
        /// What it is (`GPIO line`, `watchdog`).
        what: &'static str,
        /// The device path.
        path: String,
        /// The operating system's reason.
        message: String,
    },
    /// The range sensor of a channel did not answer (for rigs without I2C detail, e.g. a mock).
    #[error("the range sensor of channel {channel} did not answer")]
    SensorTimeout {
        /// The channel (0-based).
        channel: usize,
    },
    /// A pressure command outside the valve range; nothing was sent to any valve.
    #[error(
        "channel {channel}: pressure {} kPa is outside the valve range {:.3} … {:.3} kPa; nothing was sent",
        pa_to_kpa(*.pressure_pa), pa_to_kpa(*.min_pa), pa_to_kpa(*.max_pa)
    )]
    OutOfRange {
        /// The channel (0-based).
        channel: usize,
        /// The rejected command (Pa); may be NaN or infinite.
        pressure_pa: f64,
        /// The lowest allowed pressure (Pa).
        min_pa: f64,
        /// The highest allowed pressure (Pa).
        max_pa: f64,
    },
    /// A pressure the valve DAC's calibration cannot express with a 12-bit code.
    #[error(
        "pressure {:.3} kPa is outside what the DAC calibration can express ({:.3} … {:.3} kPa)",
        pa_to_kpa(*.pressure_pa), pa_to_kpa(*.min_pa), pa_to_kpa(*.max_pa)
    )]
    DacRange {
        /// The requested pressure (Pa).
        pressure_pa: f64,
        /// The pressure at the lower end of the code range (Pa).
        min_pa: f64,
        /// The pressure at the upper end of the code range (Pa).
        max_pa: f64,
    },
    /// A vector with the wrong length (e.g. pressures for another number of channels).
    #[error("{what}: expected {expected} values, got {got}")]
    DimensionMismatch {
        /// What the vector is.
        what: &'static str,
        /// The length the rig needs.
        expected: usize,
        /// The length given.
        got: usize,
    },
    /// A 7-bit address outside a chip's address range.
    #[error("{device} address {address:#04x} is outside {min:#04x}..={max:#04x}")]
    InvalidAddress {
        /// The chip.
        device: &'static str,
        /// The address given.
        address: u8,
        /// The lowest valid address.
        min: u8,
        /// The highest valid address.
        max: u8,
    },
    /// A driver setting outside what the chip supports.
    #[error("{what} = {value} is not supported: {allowed}")]
    InvalidSetting {
        /// The setting.
        what: &'static str,
        /// The value given, formatted.
        value: String,
        /// What is allowed.
        allowed: &'static str,
    },
    /// A rig configuration that cannot be parsed or is inconsistent.
    #[error("rig configuration: {message}")]
    Config {
        /// What is wrong, and where.
        message: String,
    },
    /// An I2C bus that could not be opened.
    #[error("cannot open I2C bus {path}: {message}")]
    BusOpen {
        /// The device path, e.g. `/dev/i2c-1`.
        path: String,
        /// The operating system's reason.
        message: String,
    },
    /// A file that could not be read or written.
    #[error(transparent)]
    Io(#[from] rispa_core::error::FileError),
    /// The rig was vented and refuses commands until [`SafeRig::rearm`](crate::SafeRig::rearm).
    #[error("the rig was vented ({reason}) and refuses commands until it is re-armed")]
    Vented {
        /// Why it was vented.
        reason: String,
    },
    /// A run option that is not allowed (e.g. `--speed max` on hardware).
    #[error("{message}")]
    Options {
        /// What is wrong, and what is allowed.
        message: String,
    },
    /// The kernel refused a real-time setting ([`crate::realtime`]): which,
    /// why, and the privilege it needs.
    #[error("{message}")]
    Realtime {
        /// What was refused, and how to allow it.
        message: String,
    },
    /// A mock twin configuration that cannot be parsed or has a bad value.
    #[error("mock twin: {message}")]
    Twin {
        /// What is wrong, where, and what is allowed.
        message: String,
    },
    /// The model or the controller design failed.
    #[error(transparent)]
    Core(#[from] rispa_core::Error),
    /// An error from one part of one channel of a rig.
    #[error("channel {channel} {part}: {cause}")]
    Channel {
        /// The channel (0-based).
        channel: usize,
        /// The part of the channel.
        part: Part,
        /// The underlying error (its message is part of this one).
        cause: Box<Error>,
    },
}

impl Error {
    /// Wraps `self` with the channel and part it came from.
    pub fn on_channel(self, channel: usize, part: Part) -> Self {
        Self::Channel {
            channel,
            part,
            cause: Box::new(self),
        }
    }

    /// The innermost error, looking through [`Error::Channel`] wrappers.
    pub fn root(&self) -> &Error {
        match self {
            Self::Channel { cause, .. } => cause.root(),
            other => other,
        }
    }

    /// Whether the error is the rig's hardware failing (a bus transaction that
    /// failed after its retries, a chip that does not finish or answers
    /// wrongly): a rig fault, as opposed to bad input or a file problem.
    pub fn is_rig_fault(&self) -> bool {
        matches!(
            self.root(),
            Self::I2c { .. }
                | Self::Timeout { .. }
                | Self::Stale { .. }
                | Self::WrongDevice { .. }
                | Self::ConfigNotKept { .. }
                | Self::MuxStuck { .. }
                | Self::SensorTimeout { .. }
                | Self::SelfTest { .. }
        )
    }

    /// A configuration error with `message`.
    pub(crate) fn config(message: impl Into<String>) -> Self {
        Self::Config {
            message: message.into(),
        }
    }
}

/// Turns a bus error into [`Error::I2c`] for `address` and `op`.
pub(crate) fn i2c_error<E: embedded_hal::i2c::Error>(
    address: u8,
    op: I2cOp,
) -> impl FnOnce(E) -> Error {
    move |e| Error::I2c {
        address,
        op,
        kind: e.kind(),
    }
}
