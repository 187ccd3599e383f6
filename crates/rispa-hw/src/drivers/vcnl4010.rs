//! Vishay VCNL4010 proximity and ambient-light sensor, used here as the range sensor.
//!
//! Register facts (Vishay datasheet 83462, "Register Functions"; the same map
//! is used by Adafruit's `Adafruit_VCNL4010` library, which was read for
//! cross-checking):
//!
//! | register | name | use here |
//! | --- | --- | --- |
//! | 0x80 | command | bit 7 `config_lock` (r/o), bit 6 `als_data_rdy` (r/o), bit 5 `prox_data_rdy` (r/o, 0x20), bit 4 `als_od`, bit 3 `prox_od` (0x08: start one on-demand proximity measurement), bit 2 `als_en`, bit 1 `prox_en`, bit 0 `selftimed_en` |
//! | 0x81 | product ID / revision | bits 7:4 product ID = 2, bits 3:0 revision = 1: reads 0x21 |
//! | 0x82 | proximity rate | bits 2:0, 1.95 … 250 measurements/s (self-timed mode only) |
//! | 0x83 | IR LED current | bits 5:0 = current / 10 mA, 0 … 20 (200 mA), 2 (20 mA) at power-up; bits 7:6 fuse ID (r/o) |
//! | 0x87, 0x88 | proximity result | high byte, low byte: 16-bit unsigned counts |
//!
//! The 7-bit address is fixed at 0x13, so several sensors need a TCA9548A
//! ([`SensorOnMux`](crate::drivers::SensorOnMux)).
//!
//! A measurement here is on demand: [`Vcnl4010::new`] stops the self-timed
//! mode (command 0x00); [`Vcnl4010::read_proximity`] writes 0x08 to 0x80,
//! polls 0x80 until bit 0x20 is set (within a budget), then reads the two
//! result bytes in one transaction starting at 0x87 (the register pointer
//! advances to 0x88, as Adafruit's 16-bit read relies on).
//!
//! **Fresh samples only.** `prox_data_rdy` is cleared only by reading the
//! result (datasheet: "reset when one of the corresponding result registers
//! is read"); writing `prox_od` does not clear it. So after a timeout the
//! flag of the late measurement stays set and a naive next call would see it
//! at once and return the old result. This driver therefore (1) after a
//! timeout waits one budget for the abandoned measurement to end, (2) before
//! every trigger reads 0x80 and, if `prox_data_rdy` is set, reads the result
//! away and checks that the flag cleared, and (3) reports
//! [`Error::Stale`] when it does not (a stuck flag): such a sample is
//! invalid, never an old value.
//!
//! **A reset mid-run.** The chip keeps its configuration only while powered:
//! a supply sag resets it to its power-up values, and its LED current falls
//! back to 20 mA. Its measurements go on, but at a tenth of the current
//! (for the default 200 mA) the counts drop about tenfold, and nothing in
//! the command register says so. So after every result the driver reads
//! the LED current register back (one more transaction); when bits 5:0 no
//! longer hold the configured code, the sensor was reset since the last
//! check, possibly before this measurement. The driver then writes the
//! whole configuration again ([`Vcnl4010::new`]'s writes), reads the
//! current back, measures again and returns that sample, leaving a note
//! ([`Vcnl4010::take_notes`]) for the run's log. When the current does not
//! read back after that, the sample is refused ([`Error::ConfigNotKept`]):
//! its counts are invalid, never low ones. A configured current of 20 mA
//! is the power-up value: a reset then changes nothing a measurement uses
//! (the rate register matters only to the self-timed mode), and it is not
//! detected.
//!
//! **Poll budget.** The datasheet gives no on-demand measurement time; its
//! fastest self-timed rate, 250 measurements/s, bounds one at 4 ms. The
//! budget is twice that, 8 ms ([`Vcnl4010Settings::poll_budget`]). (The
//! Linux driver `vcnl4000.c` polls every 20 ms, allowing 100 ms, because
//! its ambient-light measurement integrates that long.)

use embedded_hal::delay::DelayNs;
use embedded_hal::i2c::I2c;

use crate::error::{i2c_error, Error, I2cOp, Result};
use crate::traits::RangeSensor;

/// The VCNL4010's fixed 7-bit address.
pub const VCNL4010_ADDRESS: u8 = 0x13;
/// Command register.
pub const REG_COMMAND: u8 = 0x80;
/// Product ID / revision register.
pub const REG_PRODUCT_ID: u8 = 0x81;
/// Proximity rate register (self-timed mode).
pub const REG_PROXIMITY_RATE: u8 = 0x82;
/// IR LED current register.
pub const REG_LED_CURRENT: u8 = 0x83;
/// Proximity result, high byte (the low byte follows at 0x88).
pub const REG_PROXIMITY_RESULT_HIGH: u8 = 0x87;
/// Proximity result, low byte.
pub const REG_PROXIMITY_RESULT_LOW: u8 = 0x88;
/// Command bit: start one on-demand proximity measurement.
pub const COMMAND_PROX_OD: u8 = 0x08;
/// Command bit (read only): a proximity result is ready.
pub const COMMAND_PROX_DATA_RDY: u8 = 0x20;
/// What register 0x81 reads on a VCNL4010: product ID 2, revision 1.
pub const PRODUCT_ID_REVISION: u8 = 0x21;
/// The highest IR LED current (mA).
pub const LED_CURRENT_MAX_MA: u16 = 200;
/// The IR LED current step (mA).
pub const LED_CURRENT_STEP_MA: u16 = 10;
/// Register 0x83's current bits (5:0); bits 7:6 are the read-only fuse ID.
pub const LED_CURRENT_MASK: u8 = 0x3F;
/// Register 0x83's current code at power-up: 2 (20 mA).
pub const LED_CURRENT_POWER_UP_CODE: u8 = 2;
/// Command bit 7 (read only): `config_lock`, which always reads 1.
pub const COMMAND_CONFIG_LOCK: u8 = 0x80;

/// The proximity measurement rate of the self-timed mode (register 0x82, bits 2:0).
///
/// On-demand measurements, which this driver takes, do not depend on it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ProximityRate {
    /// 1.95 measurements/s (code 0, the power-up default).
    #[default]
    Hz1_95,
    /// 3.90625 measurements/s (code 1).
    Hz3_90625,
    /// 7.8125 measurements/s (code 2).
    Hz7_8125,
    /// 16.625 measurements/s (code 3).
    Hz16_625,
    /// 31.25 measurements/s (code 4).
    Hz31_25,
    /// 62.5 measurements/s (code 5).
    Hz62_5,
    /// 125 measurements/s (code 6).
    Hz125,
    /// 250 measurements/s (code 7).
    Hz250,
}

impl ProximityRate {
    const ALL: [Self; 8] = [
        Self::Hz1_95,
        Self::Hz3_90625,
        Self::Hz7_8125,
        Self::Hz16_625,
        Self::Hz31_25,
        Self::Hz62_5,
        Self::Hz125,
        Self::Hz250,
    ];

    /// The register code (0 … 7).
    pub fn code(self) -> u8 {
        self as u8
    }

    /// Measurements per second (Hz).
    pub fn rate_hz(self) -> f64 {
        match self {
            Self::Hz1_95 => 1.95,
            Self::Hz3_90625 => 3.90625,
            Self::Hz7_8125 => 7.8125,
            Self::Hz16_625 => 16.625,
            Self::Hz31_25 => 31.25,
            Self::Hz62_5 => 62.5,
            Self::Hz125 => 125.0,
            Self::Hz250 => 250.0,
        }
    }

    /// The rate whose value is `rate_hz` (within 0.001 Hz).
    ///
    /// # Errors
    /// [`Error::InvalidSetting`] for any other value.
    pub fn from_hz(rate_hz: f64) -> Result<Self> {
        Self::ALL
            .into_iter()
            .find(|r| (r.rate_hz() - rate_hz).abs() < 1e-3)
            .ok_or_else(|| Error::InvalidSetting {
                what: "VCNL4010 proximity rate (Hz)",
                value: rate_hz.to_string(),
                allowed: "1.95, 3.90625, 7.8125, 16.625, 31.25, 62.5, 125 or 250",
            })
    }
}

/// The longest on-demand proximity measurement (µs): one period of the
/// fastest self-timed rate, 250 measurements/s.
pub const MEASUREMENT_MAX_US: u32 = 4_000;

/// How the VCNL4010 is set up and polled.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Vcnl4010Settings {
    /// IR LED current (mA): 10 … 200 in steps of 10.
    pub led_current_ma: u16,
    /// Self-timed proximity rate (written at init; unused by on-demand reads).
    pub proximity_rate: ProximityRate,
    /// The pause between two polls (µs), 50 … 4000.
    pub poll_interval_us: u32,
}

impl Default for Vcnl4010Settings {
    /// 200 mA (the longest range), polls 250 µs apart.
    fn default() -> Self {
        Self {
            led_current_ma: LED_CURRENT_MAX_MA,
            proximity_rate: ProximityRate::default(),
            poll_interval_us: 250,
        }
    }
}

impl Vcnl4010Settings {
    /// The value of register 0x83 for [`Self::led_current_ma`].
    ///
    /// # Errors
    /// [`Error::InvalidSetting`] unless the current is 10 … 200 mA in 10 mA steps.
    pub fn led_current_code(&self) -> Result<u8> {
        let ma = self.led_current_ma;
        if (LED_CURRENT_STEP_MA..=LED_CURRENT_MAX_MA).contains(&ma)
            && ma.is_multiple_of(LED_CURRENT_STEP_MA)
        {
            // At most 200 / 10 = 20, fits in the register's 6 bits.
            Ok((ma / LED_CURRENT_STEP_MA) as u8)
        } else {
            Err(Error::InvalidSetting {
                what: "VCNL4010 IR LED current (mA)",
                value: ma.to_string(),
                allowed: "10 ..= 200 in steps of 10",
            })
        }
    }

    /// How long a measurement may take before it counts as not answering
    /// (µs): twice [`MEASUREMENT_MAX_US`].
    pub fn poll_budget_us(&self) -> u32 {
        2 * MEASUREMENT_MAX_US
    }

    /// The polls of `prox_data_rdy` that fit the budget: at least 2.
    pub fn poll_budget(&self) -> u32 {
        (self.poll_budget_us().div_ceil(self.poll_interval_us.max(1)) + 1).max(2)
    }

    /// Checks every field.
    ///
    /// # Errors
    /// [`Error::InvalidSetting`] for the first bad field.
    pub fn validate(&self) -> Result<()> {
        self.led_current_code()?;
        if !(50..=MEASUREMENT_MAX_US).contains(&self.poll_interval_us) {
            return Err(Error::InvalidSetting {
                what: "VCNL4010 poll_interval_us",
                value: self.poll_interval_us.to_string(),
                allowed: "50 ..= 4000 µs",
            });
        }
        Ok(())
    }
}

/// A VCNL4010 on bus `I`, with a delay `D` for the pauses between polls.
///
/// # Examples
/// ```
/// use embedded_hal_mock::eh1::{delay::NoopDelay, i2c::{Mock, Transaction as T}};
/// use rispa_hw::drivers::{Vcnl4010, Vcnl4010Settings};
///
/// let mut bus = Mock::new(&[
///     T::write_read(0x13, vec![0x81], vec![0x21]), // product ID
///     T::write(0x13, vec![0x80, 0x00]),            // on-demand mode
///     T::write(0x13, vec![0x83, 20]),              // 200 mA
///     T::write(0x13, vec![0x82, 0x00]),            // rate code 0
///     T::write_read(0x13, vec![0x80], vec![0x00]), // no earlier result pending
///     T::write(0x13, vec![0x80, 0x08]),            // prox_od
///     T::write_read(0x13, vec![0x80], vec![0x20]), // prox_data_rdy
///     T::write_read(0x13, vec![0x87], vec![0x12, 0x34]),
///     T::write_read(0x13, vec![0x83], vec![20]),   // still 200 mA: no reset
/// ]);
/// let mut sensor = Vcnl4010::new(bus.clone(), NoopDelay::new(), Vcnl4010Settings::default())?;
/// assert_eq!(sensor.read_proximity()?, 0x1234);
/// bus.done();
/// # Ok::<(), rispa_hw::Error>(())
/// ```
pub struct Vcnl4010<I, D> {
    i2c: I,
    delay: D,
    settings: Vcnl4010Settings,
    revision: u8,
    /// Register 0x83's code for the configured current.
    led_code: u8,
    /// The last measurement timed out: it may still be running.
    abandoned: bool,
    /// Resets found since the start.
    resets: u32,
    /// Recoveries since the last [`Vcnl4010::take_notes`].
    notes: Vec<String>,
}

impl<I: I2c, D: DelayNs> Vcnl4010<I, D> {
    /// Checks the product ID and sets the sensor up for on-demand measurements.
    ///
    /// Bus traffic, in order: read 0x81 (must be product ID 2); write 0x80 ← 0x00
    /// (self-timed mode off); write 0x83 ← LED current / 10 mA; write 0x82 ← rate code.
    ///
    /// # Errors
    /// [`Error::InvalidSetting`] for bad settings (nothing sent),
    /// [`Error::WrongDevice`] when 0x81 does not read product ID 2, or
    /// [`Error::I2c`].
    pub fn new(i2c: I, delay: D, settings: Vcnl4010Settings) -> Result<Self> {
        settings.validate()?;
        let mut sensor = Self {
            i2c,
            delay,
            settings,
            revision: 0,
            led_code: settings.led_current_code()?,
            abandoned: false,
            resets: 0,
            notes: Vec::new(),
        };
        let id = sensor.read_register(REG_PRODUCT_ID)?;
        if id >> 4 != PRODUCT_ID_REVISION >> 4 {
            return Err(Error::WrongDevice {
                expected_device: "VCNL4010",
                address: VCNL4010_ADDRESS,
                register: REG_PRODUCT_ID,
                expected: PRODUCT_ID_REVISION,
                found: id,
            });
        }
        if id != PRODUCT_ID_REVISION {
            log::warn!(
                "VCNL4010: product ID {:#04x}, revision {} (the driver was written for revision 1)",
                id,
                id & 0x0f
            );
        }
        sensor.revision = id & 0x0f;
        sensor.configure()?;
        if sensor.led_code == LED_CURRENT_POWER_UP_CODE {
            log::debug!(
                "VCNL4010: 20 mA is the power-up LED current, so a reset changes nothing measured and is not detected"
            );
        }
        Ok(sensor)
    }

    /// Writes the configuration: self-timed mode off, the LED current, the rate.
    fn configure(&mut self) -> Result<()> {
        self.write_register(REG_COMMAND, 0x00)?;
        self.write_register(REG_LED_CURRENT, self.led_code)?;
        self.write_register(REG_PROXIMITY_RATE, self.settings.proximity_rate.code())
    }

    /// Whether register 0x83 still holds the configured current, and what it reads.
    fn led_current_kept(&mut self) -> Result<(bool, u8)> {
        let found = self.read_register(REG_LED_CURRENT)? & LED_CURRENT_MASK;
        Ok((found == self.led_code, found))
    }

    /// How many resets the driver found (and recovered from) since the start.
    pub fn resets(&self) -> u32 {
        self.resets
    }

    /// The recoveries since the last call (a reset found, the sensor set up
    /// again), for the run's log.
    pub fn take_notes(&mut self) -> Vec<String> {
        std::mem::take(&mut self.notes)
    }

    /// The settings in use.
    pub fn settings(&self) -> &Vcnl4010Settings {
        &self.settings
    }

    /// The revision read from register 0x81 at init (bits 3:0).
    pub fn revision(&self) -> u8 {
        self.revision
    }

    /// Takes one on-demand proximity measurement and returns its 16-bit counts.
    ///
    /// Bus traffic: read 0x80 (no earlier result pending; if `prox_data_rdy`
    /// is set, read 0x87 away and read 0x80 again); write 0x80 ← 0x08; read
    /// 0x80 until bit 0x20 is set, within [`Vcnl4010Settings::poll_budget`]
    /// polls `poll_interval_us` apart; read two bytes from 0x87 (high, then
    /// low); read 0x83, which must still hold the LED current. When it does
    /// not (a reset, see the [module documentation](self)): write the
    /// configuration again, read 0x83 back, and measure once more.
    ///
    /// # Errors
    /// [`Error::Timeout`] when the result is not ready within the budget (the
    /// next call first lets that measurement end); [`Error::Stale`] when
    /// `prox_data_rdy` stays set after its result was read;
    /// [`Error::ConfigNotKept`] when the LED current does not hold after a
    /// re-initialisation; [`Error::I2c`].
    pub fn read_proximity(&mut self) -> Result<u16> {
        let counts = self.measure()?;
        let (kept, found) = self.led_current_kept()?;
        if kept {
            return Ok(counts);
        }
        self.resets += 1;
        self.configure()?;
        let (kept, after) = self.led_current_kept()?;
        if !kept {
            return Err(self.not_kept(after));
        }
        let note = format!(
            "VCNL4010 at {VCNL4010_ADDRESS:#04x}: LED current register reads {} mA, not {} mA: the sensor was reset (a supply dip?); set up again and measured again (its {counts} counts discarded)",
            u16::from(found) * LED_CURRENT_STEP_MA,
            self.settings.led_current_ma
        );
        log::warn!("{note}");
        self.notes.push(note);
        let counts = self.measure()?;
        match self.led_current_kept()? {
            (true, _) => Ok(counts),
            (false, found) => Err(self.not_kept(found)),
        }
    }

    fn not_kept(&self, found: u8) -> Error {
        Error::ConfigNotKept {
            device: "VCNL4010",
            address: VCNL4010_ADDRESS,
            register: REG_LED_CURRENT,
            wrote: u16::from(self.led_code),
            found: u16::from(found),
            mask: u16::from(LED_CURRENT_MASK),
        }
    }

    /// One measurement without the reset check.
    fn measure(&mut self) -> Result<u16> {
        if self.abandoned {
            // Let the measurement that timed out end, so its flag is set now and cleared below.
            self.delay.delay_us(self.settings.poll_budget_us());
            self.abandoned = false;
        }
        if self.read_register(REG_COMMAND)? & COMMAND_PROX_DATA_RDY != 0 {
            let old = self.read_result()?;
            if self.read_register(REG_COMMAND)? & COMMAND_PROX_DATA_RDY != 0 {
                return Err(Error::Stale {
                    device: "VCNL4010",
                    address: VCNL4010_ADDRESS,
                    reason: format!(
                        "prox_data_rdy stays set after its result ({old} counts) was read"
                    ),
                });
            }
            log::debug!("VCNL4010: discarded an earlier result of {old} counts");
        }
        self.write_register(REG_COMMAND, COMMAND_PROX_OD)?;
        let budget = self.settings.poll_budget();
        let mut polls = 0;
        loop {
            let command = self.read_register(REG_COMMAND)?;
            polls += 1;
            if command & COMMAND_PROX_DATA_RDY != 0 {
                break;
            }
            if polls >= budget {
                self.abandoned = true;
                return Err(Error::Timeout {
                    device: "VCNL4010",
                    address: VCNL4010_ADDRESS,
                    polls,
                });
            }
            self.delay.delay_us(self.settings.poll_interval_us);
        }
        self.read_result()
    }

    fn read_result(&mut self) -> Result<u16> {
        let mut buf = [0u8; 2];
        self.i2c
            .write_read(VCNL4010_ADDRESS, &[REG_PROXIMITY_RESULT_HIGH], &mut buf)
            .map_err(i2c_error(
                VCNL4010_ADDRESS,
                I2cOp::ReadRegister {
                    register: REG_PROXIMITY_RESULT_HIGH,
                },
            ))?;
        Ok(u16::from_be_bytes(buf))
    }

    /// Reads one register.
    ///
    /// # Errors
    /// [`Error::I2c`].
    pub fn read_register(&mut self, register: u8) -> Result<u8> {
        let mut buf = [0u8; 1];
        self.i2c
            .write_read(VCNL4010_ADDRESS, &[register], &mut buf)
            .map_err(i2c_error(
                VCNL4010_ADDRESS,
                I2cOp::ReadRegister { register },
            ))?;
        Ok(buf[0])
    }

    /// Writes one register.
    ///
    /// # Errors
    /// [`Error::I2c`].
    pub fn write_register(&mut self, register: u8, value: u8) -> Result<()> {
        self.i2c
            .write(VCNL4010_ADDRESS, &[register, value])
            .map_err(i2c_error(
                VCNL4010_ADDRESS,
                I2cOp::WriteRegister { register },
            ))
    }

    /// Gives the bus and the delay back.
    pub fn release(self) -> (I, D) {
        (self.i2c, self.delay)
    }
}

/// Debug without the delay (delay providers rarely implement `Debug`).
impl<I: core::fmt::Debug, D> core::fmt::Debug for Vcnl4010<I, D> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Vcnl4010")
            .field("i2c", &self.i2c)
            .field("settings", &self.settings)
            .field("revision", &self.revision)
            .finish_non_exhaustive()
    }
}

impl<I: I2c, D: DelayNs> RangeSensor for Vcnl4010<I, D> {
    fn read_counts(&mut self) -> Result<u32> {
        self.read_proximity().map(u32::from)
    }
}
