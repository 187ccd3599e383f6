//! Texas Instruments ADS1115 16-bit ADC, the valves' pressure feedback.
//!
//! Facts from the TI datasheet SBAS444 ("Register Map"):
//!
//! - 7-bit address `10010 xx` by the ADDR pin: 0x48 (GND), 0x49 (VDD),
//!   0x4A (SDA), 0x4B (SCL).
//! - Pointer register (the first byte of every write): 0x00 conversion,
//!   0x01 config, 0x02 Lo_thresh, 0x03 Hi_thresh. Registers are 16 bits,
//!   most significant byte first.
//! - Config register: bit 15 OS (write 1: start a single conversion; read 0:
//!   converting, 1: idle), bits 14:12 MUX (100 … 111: AIN0 … AIN3 against GND),
//!   bits 11:9 PGA (000 ±6.144 V, 001 ±4.096 V, 010 ±2.048 V, 011 ±1.024 V,
//!   100 ±0.512 V, 101 ±0.256 V), bit 8 MODE (1: single-shot), bits 7:5 DR
//!   (000 … 111: 8, 16, 32, 64, 128, 250, 475, 860 samples/s), bits 4:0 the
//!   comparator (COMP_QUE = 11: disabled).
//! - Conversion register: two's complement; one count is FSR / 32768.
//!
//! A reading: read the config register and, while OS reads 0 (a conversion
//! still running, e.g. one a timed-out call left behind), wait for it to
//! end; write `[0x01, config >> 8, config & 0xff]` with OS = 1; wait one
//! conversion time; poll the config register until OS reads 1; read two
//! bytes from pointer 0x00.
//!
//! **Fresh samples only.** "Writing a 1 to the OS bit while a conversion is
//! ongoing has no effect" (SBAS444, "Single-Shot Mode"): a trigger sent
//! while an earlier conversion runs is dropped, and the next result is that
//! earlier conversion, of the earlier input. Checking that the chip is idle
//! before every trigger (one register read) rules that out, across driver
//! instances sharing one chip and across processes; a chip that never goes
//! idle within the budget gives [`Error::Stale`].
//!
//! **Single-shot, always.** In continuous mode (MODE = 0) the chip converts
//! without pause and OS reads 0 the whole time, so a driver that waits for
//! idle would never trigger. A chip may be left there by another program,
//! or by its own earlier life: [`Ads1115::init`] (run by every rig start)
//! reads the config register, writes the single-shot config of its input
//! with OS = 0 (MODE = 1 stops continuous conversion after the one under
//! way; no new conversion starts), reads it back and requires bits 14:0 to
//! hold what was written ([`Error::ConfigNotKept`] otherwise: the chip at
//! that address does not behave as an ADS1115's config register does), and
//! waits for idle. Every later idle check that finds MODE = 0 (another
//! program switched it meanwhile) writes single-shot again before waiting;
//! either recovery leaves a note ([`Ads1115::take_notes`]) for the run's log.
//!
//! **Poll budget.** The conversion takes 1 / DR, but the internal
//! oscillator is only ±10 % accurate (TI SBAU157, the ADS1115EVM user's
//! guide; the Linux driver `ti-ads1015.c` adds the same 10 %), and the chip
//! needs about 25 µs to power up (SBAS444). The first wait is therefore
//! 1.1 / DR + 25 µs, and polling goes on up to 1.5 / DR + 25 µs in all
//! ([`Ads1115Settings::poll_budget`]): 1.8 ms at 860 SPS, 188 ms at 8 SPS.

use embedded_hal::delay::DelayNs;
use embedded_hal::i2c::I2c;

use crate::error::{i2c_error, Error, I2cOp, Result};

/// The lowest ADS1115 address (ADDR to GND).
pub const ADS1115_ADDRESS_MIN: u8 = 0x48;
/// The highest ADS1115 address (ADDR to SCL).
pub const ADS1115_ADDRESS_MAX: u8 = 0x4B;
/// Pointer of the conversion register.
pub const POINTER_CONVERSION: u8 = 0x00;
/// Pointer of the config register.
pub const POINTER_CONFIG: u8 = 0x01;
/// Config bit 15, OS: start a conversion (write) / idle (read).
pub const CONFIG_OS: u16 = 0x8000;
/// Config bit 8, MODE: single-shot.
pub const CONFIG_MODE_SINGLE_SHOT: u16 = 0x0100;
/// Config bits 1:0, COMP_QUE = 11: comparator disabled.
pub const CONFIG_COMPARATOR_DISABLED: u16 = 0x0003;
/// Config bits 14:0: what a write stores (bit 15 reads the converter's state).
pub const CONFIG_STORED_BITS: u16 = 0x7FFF;
/// The config register at power-up (SBAS444, "Config Register"): idle,
/// AIN0 − AIN1, ±2.048 V, single-shot, 128 samples/s, comparator disabled.
pub const CONFIG_POWER_UP: u16 = 0x8583;

/// Checks that `address` is an ADS1115 address (0x48 … 0x4B).
///
/// # Errors
/// [`Error::InvalidAddress`] otherwise.
pub fn check_adc_address(address: u8) -> Result<()> {
    super::check_address("ADS1115", address, ADS1115_ADDRESS_MIN, ADS1115_ADDRESS_MAX)
}

/// A single-ended input, AINx against GND (MUX = 100 + x).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum AdcInput {
    /// AIN0 (MUX 100).
    Ain0,
    /// AIN1 (MUX 101).
    Ain1,
    /// AIN2 (MUX 110).
    Ain2,
    /// AIN3 (MUX 111).
    Ain3,
}

impl AdcInput {
    /// Input `index` (0 … 3).
    ///
    /// # Errors
    /// [`Error::InvalidSetting`] above 3.
    pub fn from_index(index: u8) -> Result<Self> {
        match index {
            0 => Ok(Self::Ain0),
            1 => Ok(Self::Ain1),
            2 => Ok(Self::Ain2),
            3 => Ok(Self::Ain3),
            _ => Err(Error::InvalidSetting {
                what: "ADS1115 single-ended input",
                value: index.to_string(),
                allowed: "0 ..= 3 (AIN0 … AIN3)",
            }),
        }
    }

    /// The input's index (0 … 3).
    pub fn index(self) -> u8 {
        self as u8
    }

    /// The MUX field (bits 14:12) of the config register: `(0b100 + index) << 12`.
    pub fn mux_bits(self) -> u16 {
        (0b100 | u16::from(self.index())) << 12
    }
}

/// The programmable-gain amplifier's full-scale range (PGA, bits 11:9).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FullScale {
    /// ±6.144 V (PGA 000).
    V6_144,
    /// ±4.096 V (PGA 001); fits a 0 … 4 V feedback divider at 5 V supply.
    #[default]
    V4_096,
    /// ±2.048 V (PGA 010, the power-up default).
    V2_048,
    /// ±1.024 V (PGA 011).
    V1_024,
    /// ±0.512 V (PGA 100).
    V0_512,
    /// ±0.256 V (PGA 101).
    V0_256,
}

impl FullScale {
    const ALL: [Self; 6] = [
        Self::V6_144,
        Self::V4_096,
        Self::V2_048,
        Self::V1_024,
        Self::V0_512,
        Self::V0_256,
    ];

    /// The full-scale voltage (V): a conversion of +32767 counts.
    pub fn full_scale_v(self) -> f64 {
        match self {
            Self::V6_144 => 6.144,
            Self::V4_096 => 4.096,
            Self::V2_048 => 2.048,
            Self::V1_024 => 1.024,
            Self::V0_512 => 0.512,
            Self::V0_256 => 0.256,
        }
    }

    /// The PGA field (bits 11:9).
    pub fn pga_bits(self) -> u16 {
        (self as u16) << 9
    }

    /// One count (V): FSR / 32768.
    pub fn volts_per_count(self) -> f64 {
        self.full_scale_v() / 32768.0
    }

    /// The range whose full scale is `full_scale_v` (within 1 mV).
    ///
    /// # Errors
    /// [`Error::InvalidSetting`] for any other value.
    pub fn from_volts(full_scale_v: f64) -> Result<Self> {
        Self::ALL
            .into_iter()
            .find(|r| (r.full_scale_v() - full_scale_v).abs() < 1e-3)
            .ok_or_else(|| Error::InvalidSetting {
                what: "ADS1115 full scale (V)",
                value: full_scale_v.to_string(),
                allowed: "6.144, 4.096, 2.048, 1.024, 0.512 or 0.256",
            })
    }
}

/// The data rate (DR, bits 7:5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DataRate {
    /// 8 samples/s (DR 000).
    Sps8,
    /// 16 samples/s (DR 001).
    Sps16,
    /// 32 samples/s (DR 010).
    Sps32,
    /// 64 samples/s (DR 011).
    Sps64,
    /// 128 samples/s (DR 100, the power-up default).
    Sps128,
    /// 250 samples/s (DR 101).
    Sps250,
    /// 475 samples/s (DR 110).
    Sps475,
    /// 860 samples/s (DR 111): 1.2 ms per conversion, so five channels fit a 20 Hz period.
    #[default]
    Sps860,
}

impl DataRate {
    const ALL: [Self; 8] = [
        Self::Sps8,
        Self::Sps16,
        Self::Sps32,
        Self::Sps64,
        Self::Sps128,
        Self::Sps250,
        Self::Sps475,
        Self::Sps860,
    ];

    /// Samples per second (Hz).
    pub fn rate_sps(self) -> u32 {
        match self {
            Self::Sps8 => 8,
            Self::Sps16 => 16,
            Self::Sps32 => 32,
            Self::Sps64 => 64,
            Self::Sps128 => 128,
            Self::Sps250 => 250,
            Self::Sps475 => 475,
            Self::Sps860 => 860,
        }
    }

    /// The DR field (bits 7:5).
    pub fn dr_bits(self) -> u16 {
        (self as u16) << 5
    }

    /// The rate a config word's DR field (bits 7:5) names.
    pub fn of_config(config: u16) -> Self {
        Self::ALL[usize::from((config >> 5) & 0x7)]
    }

    /// One conversion (µs), rounded up.
    pub fn conversion_time_us(self) -> u32 {
        1_000_000u32.div_ceil(self.rate_sps())
    }

    /// The rate of `rate_sps` samples per second.
    ///
    /// # Errors
    /// [`Error::InvalidSetting`] for a rate the chip does not have.
    pub fn from_sps(rate_sps: u32) -> Result<Self> {
        Self::ALL
            .into_iter()
            .find(|r| r.rate_sps() == rate_sps)
            .ok_or_else(|| Error::InvalidSetting {
                what: "ADS1115 data rate (samples/s)",
                value: rate_sps.to_string(),
                allowed: "8, 16, 32, 64, 128, 250, 475 or 860",
            })
    }
}

/// The power-up time of a single-shot conversion (µs), SBAS444.
pub const POWER_UP_US: u32 = 25;

/// How the ADS1115 converts and is polled.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Ads1115Settings {
    /// The PGA range.
    pub full_scale: FullScale,
    /// The data rate; the waits and the poll budget follow from it.
    pub data_rate: DataRate,
    /// The pause between two polls (µs).
    pub poll_interval_us: u32,
}

impl Default for Ads1115Settings {
    /// ±4.096 V, 860 samples/s, polls 100 µs apart.
    fn default() -> Self {
        Self {
            full_scale: FullScale::default(),
            data_rate: DataRate::default(),
            poll_interval_us: 100,
        }
    }
}

impl Ads1115Settings {
    /// The first wait after a trigger (µs): 1.1 conversion times (the
    /// oscillator's ±10 %) plus the 25 µs power-up.
    pub fn first_wait_us(&self) -> u32 {
        let t = self.data_rate.conversion_time_us();
        t + t.div_ceil(10) + POWER_UP_US
    }

    /// The whole budget of one conversion (µs): 1.5 conversion times plus the power-up.
    pub fn budget_us(&self) -> u32 {
        Self::budget_at_us(self.data_rate)
    }

    /// The whole budget of one conversion at `data_rate` (µs).
    fn budget_at_us(data_rate: DataRate) -> u32 {
        let t = data_rate.conversion_time_us();
        t + t.div_ceil(2) + POWER_UP_US
    }

    /// The config word that starts a single-shot conversion of `input`:
    /// OS | MUX | PGA | MODE | DR | COMP_QUE = 11.
    pub fn config_word(&self, input: AdcInput) -> u16 {
        CONFIG_OS
            | input.mux_bits()
            | self.full_scale.pga_bits()
            | CONFIG_MODE_SINGLE_SHOT
            | self.data_rate.dr_bits()
            | CONFIG_COMPARATOR_DISABLED
    }

    /// The polls after the first wait that fill the budget: at least 2.
    pub fn poll_budget(&self) -> u32 {
        let rest = self.budget_us() - self.first_wait_us();
        (rest.div_ceil(self.poll_interval_us.max(1)) + 1).max(2)
    }
}

/// An ADS1115 on bus `I`, with a delay `D` for the conversion wait.
///
/// # Examples
/// ```
/// use embedded_hal_mock::eh1::{delay::NoopDelay, i2c::{Mock, Transaction as T}};
/// use rispa_hw::drivers::{AdcInput, Ads1115, Ads1115Settings};
///
/// // AIN0, ±4.096 V, single shot, 860 SPS, comparator off: config 0xC3E3.
/// let mut bus = Mock::new(&[
///     T::write_read(0x48, vec![0x01], vec![0x85, 0x83]), // OS = 1: idle
///     T::write(0x48, vec![0x01, 0xC3, 0xE3]),
///     T::write_read(0x48, vec![0x01], vec![0xC3, 0xE3]), // OS = 1: done
///     T::write_read(0x48, vec![0x00], vec![0x3E, 0x80]), // 16000 counts
/// ]);
/// let mut adc = Ads1115::new(bus.clone(), 0x48, NoopDelay::new(), Ads1115Settings::default())?;
/// assert_eq!(adc.read_voltage_v(AdcInput::Ain0)?, 2.0);
/// bus.done();
/// # Ok::<(), rispa_hw::Error>(())
/// ```
pub struct Ads1115<I, D> {
    i2c: I,
    address: u8,
    delay: D,
    settings: Ads1115Settings,
    /// Recoveries since the last [`Ads1115::take_notes`].
    notes: Vec<String>,
}

impl<I: I2c, D: DelayNs> Ads1115<I, D> {
    /// An ADC at `address`; no bus traffic (every conversion writes the whole config).
    ///
    /// # Errors
    /// [`Error::InvalidAddress`] unless `address` is 0x48 … 0x4B.
    pub fn new(i2c: I, address: u8, delay: D, settings: Ads1115Settings) -> Result<Self> {
        check_adc_address(address)?;
        Ok(Self {
            i2c,
            address,
            delay,
            settings,
            notes: Vec::new(),
        })
    }

    /// Puts the chip in single-shot mode, idle, set up for `input`, and checks
    /// that its config register keeps what was written.
    ///
    /// Bus traffic: read the config; write `[0x01, word]` with the
    /// single-shot config of `input` and OS = 0 (no conversion starts); read
    /// the config back; poll it until OS reads 1 (a conversion the chip was
    /// doing in continuous mode ends), within one conversion budget at the
    /// slower of its configured rate and the rate it was found at.
    ///
    /// # Errors
    /// [`Error::ConfigNotKept`] when bits 14:0 do not read back as written;
    /// [`Error::Stale`] when the chip does not go idle; [`Error::I2c`].
    pub fn init(&mut self, input: AdcInput) -> Result<()> {
        let found = self.read_register(POINTER_CONFIG)?;
        let word = self.config_word(input) & !CONFIG_OS;
        // A conversion under way runs at the rate of the config found.
        let budget_us = self
            .settings
            .budget_us()
            .max(Ads1115Settings::budget_at_us(DataRate::of_config(found)));
        if found & CONFIG_MODE_SINGLE_SHOT == 0 {
            self.note(format!(
                "config {found:#06x} at start-up: continuous mode (left by another program?); set to single-shot"
            ));
        }
        self.write_config(word)?;
        let back = self.read_register(POINTER_CONFIG)?;
        if back & CONFIG_STORED_BITS != word & CONFIG_STORED_BITS {
            return Err(Error::ConfigNotKept {
                device: "ADS1115",
                address: self.address,
                register: POINTER_CONFIG,
                wrote: word,
                found: back,
                mask: CONFIG_STORED_BITS,
            });
        }
        self.wait_idle(input, budget_us)
    }

    /// The recoveries (a chip found in continuous mode) since the last call, for the run's log.
    pub fn take_notes(&mut self) -> Vec<String> {
        std::mem::take(&mut self.notes)
    }

    fn note(&mut self, what: String) {
        let note = format!("ADS1115 at {:#04x}: {what}", self.address);
        log::warn!("{note}");
        self.notes.push(note);
    }

    fn write_config(&mut self, word: u16) -> Result<()> {
        let [high, low] = word.to_be_bytes();
        self.i2c
            .write(self.address, &[POINTER_CONFIG, high, low])
            .map_err(i2c_error(
                self.address,
                I2cOp::WriteRegister {
                    register: POINTER_CONFIG,
                },
            ))
    }

    /// The ADC's 7-bit address.
    pub fn address(&self) -> u8 {
        self.address
    }

    /// The settings in use.
    pub fn settings(&self) -> &Ads1115Settings {
        &self.settings
    }

    /// The config word that starts a single-shot conversion of `input`
    /// ([`Ads1115Settings::config_word`]).
    pub fn config_word(&self, input: AdcInput) -> u16 {
        self.settings.config_word(input)
    }

    /// One single-shot conversion of `input`, in raw two's-complement counts.
    ///
    /// # Errors
    /// [`Error::Stale`] when a conversion still runs after a whole budget
    /// before the trigger; [`Error::Timeout`] when OS does not read 1 within
    /// the budget after it; [`Error::I2c`].
    pub fn read_raw(&mut self, input: AdcInput) -> Result<i16> {
        self.wait_idle(input, self.settings.budget_us())?;
        self.write_config(self.config_word(input))?;
        self.delay.delay_us(self.settings.first_wait_us());
        let budget = self.settings.poll_budget();
        let mut polls = 0;
        loop {
            let config = self.read_register(POINTER_CONFIG)?;
            polls += 1;
            if config & CONFIG_OS != 0 {
                break;
            }
            if polls >= budget {
                return Err(Error::Timeout {
                    device: "ADS1115",
                    address: self.address,
                    polls,
                });
            }
            self.delay.delay_us(self.settings.poll_interval_us);
        }
        // Two's complement, MSB first.
        Ok(self.read_register(POINTER_CONVERSION)? as i16)
    }

    /// Reads the config register until OS reads 1 (idle), waiting at most
    /// `budget_us`. A chip found in continuous mode is set to single-shot
    /// (`input`'s config, OS = 0) first, and the budget grows to one
    /// conversion at the rate it was converting at.
    ///
    /// # Errors
    /// [`Error::Stale`] when it is still converting after the budget; [`Error::I2c`].
    fn wait_idle(&mut self, input: AdcInput, budget_us: u32) -> Result<()> {
        let mut budget_us = budget_us;
        let mut waited_us = 0;
        loop {
            let config = self.read_register(POINTER_CONFIG)?;
            if config & CONFIG_OS != 0 {
                return Ok(());
            }
            if config & CONFIG_MODE_SINGLE_SHOT == 0 {
                self.note(format!(
                    "config {config:#06x}: continuous mode (switched by another program?); set to single-shot"
                ));
                self.write_config(self.config_word(input) & !CONFIG_OS)?;
                budget_us = budget_us
                    .max(waited_us + Ads1115Settings::budget_at_us(DataRate::of_config(config)));
            }
            if waited_us >= budget_us {
                return Err(Error::Stale {
                    device: "ADS1115",
                    address: self.address,
                    reason: format!(
                        "a conversion is still running {waited_us} µs later, so a trigger would be ignored"
                    ),
                });
            }
            let step = self.settings.poll_interval_us.max(1);
            self.delay.delay_us(step);
            waited_us += step;
        }
    }

    /// One single-shot conversion of `input` (V).
    ///
    /// # Errors
    /// As [`Ads1115::read_raw`].
    pub fn read_voltage_v(&mut self, input: AdcInput) -> Result<f64> {
        let raw = self.read_raw(input)?;
        Ok(f64::from(raw) * self.settings.full_scale.volts_per_count())
    }

    /// Reads a 16-bit register (pointer write, then two bytes, MSB first).
    ///
    /// # Errors
    /// [`Error::I2c`].
    pub fn read_register(&mut self, pointer: u8) -> Result<u16> {
        let mut buf = [0u8; 2];
        self.i2c
            .write_read(self.address, &[pointer], &mut buf)
            .map_err(i2c_error(
                self.address,
                I2cOp::ReadRegister { register: pointer },
            ))?;
        Ok(u16::from_be_bytes(buf))
    }

    /// Gives the bus and the delay back.
    pub fn release(self) -> (I, D) {
        (self.i2c, self.delay)
    }
}

/// Debug without the delay (delay providers rarely implement `Debug`).
impl<I: core::fmt::Debug, D> core::fmt::Debug for Ads1115<I, D> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Ads1115")
            .field("i2c", &self.i2c)
            .field("address", &self.address)
            .field("settings", &self.settings)
            .finish_non_exhaustive()
    }
}
