//! Devices reached through a TCA9548A port: [`Routed`] and [`SensorOnMux`].

use embedded_hal::delay::DelayNs;
use embedded_hal::i2c::I2c;

use super::tca9548a::{check_mux_port, Tca9548a};
use super::vcnl4010::{Vcnl4010, Vcnl4010Settings};
use crate::error::{Error, Result};
use crate::gpio::SharedOutput;
use crate::traits::RangeSensor;

/// A mux's RESET line and a delay for its pulse, shared by the routes through the mux.
pub struct MuxReset {
    line: SharedOutput,
    delay: Box<dyn DelayNs + Send>,
}

impl MuxReset {
    /// The line (asserted = in reset) and a delay.
    pub fn new(line: SharedOutput, delay: Box<dyn DelayNs + Send>) -> Self {
        Self { line, delay }
    }
}

impl core::fmt::Debug for MuxReset {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let line = self
            .line
            .lock()
            .map(|l| l.describe())
            .unwrap_or_else(|_| "poisoned".into());
        f.debug_struct("MuxReset")
            .field("line", &line)
            .finish_non_exhaustive()
    }
}

/// The way to a device behind a mux: which mux, which port.
#[derive(Debug)]
pub struct MuxRoute<I> {
    mux: Tca9548a<I>,
    port: u8,
    release_after: bool,
    verify: bool,
    reset: Option<MuxReset>,
}

impl<I: I2c> MuxRoute<I> {
    /// Port `port` of `mux`.
    ///
    /// With `release_after`, every use ends by disconnecting all ports (control
    /// byte 0x00). That is needed when a bus has more than one mux: a port left
    /// connected on one mux would put its devices beside those of another mux's
    /// port (five VCNL4010s at 0x13 on each would answer together).
    ///
    /// # Errors
    /// [`Error::InvalidSetting`] for a port above 7.
    pub fn new(mux: Tca9548a<I>, port: u8, release_after: bool) -> Result<Self> {
        check_mux_port(port)?;
        Ok(Self {
            mux,
            port,
            release_after,
            verify: false,
            reset: None,
        })
    }

    /// Reads the control byte back after every select; on a mismatch (a mux
    /// that stays on another port, or another process that switched it)
    /// resets the mux through `reset`, if given, and selects again.
    pub fn verified(mut self, reset: Option<MuxReset>) -> Self {
        self.verify = true;
        self.reset = reset;
        self
    }

    /// The mux address.
    pub fn mux_address(&self) -> u8 {
        self.mux.address()
    }

    /// The port.
    pub fn port(&self) -> u8 {
        self.port
    }

    /// Whether every use ends with disconnecting all ports.
    pub fn releases_after_use(&self) -> bool {
        self.release_after
    }

    /// Selects the port, and with verification checks it (resetting the mux
    /// once if it reads back wrong and a reset line is there).
    ///
    /// # Errors
    /// The mux's bus error, or [`Error::MuxStuck`].
    pub fn select(&mut self) -> Result<()> {
        self.mux.select(self.port)?;
        if !self.verify {
            return Ok(());
        }
        let expected = 1u8 << self.port;
        let found = self.mux.read_control()?;
        if found == expected {
            return Ok(());
        }
        let address = self.mux.address();
        let Some(reset) = self.reset.as_mut() else {
            return Err(Error::MuxStuck {
                address,
                expected,
                found,
                reset_tried: false,
            });
        };
        log::warn!(
            "TCA9548A {address:#04x}: control reads {found:#04x} after selecting port {} ({expected:#04x}); resetting it",
            self.port
        );
        {
            let mut line = reset
                .line
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner);
            self.mux.reset(&mut **line, &mut *reset.delay)?;
        }
        self.mux.select(self.port)?;
        let again = self.mux.read_control()?;
        if again == expected {
            log::warn!(
                "TCA9548A {address:#04x}: port {} selected after a reset",
                self.port
            );
            Ok(())
        } else {
            Err(Error::MuxStuck {
                address,
                expected,
                found: again,
                reset_tried: true,
            })
        }
    }

    /// Connects the port, runs `f`, and (with `release_after`) disconnects again.
    ///
    /// With verification, a bus error of `f` after which the mux reads back
    /// on another port (someone switched it in between) is retried once
    /// after selecting again.
    ///
    /// # Errors
    /// The mux's error if the select fails (then `f` is not run); else `f`'s
    /// error; else the release's error.
    pub fn run<R>(&mut self, mut f: impl FnMut() -> Result<R>) -> Result<R> {
        self.select()?;
        let mut result = f();
        if self.verify {
            if let Err(e) = &result {
                let bus_error = matches!(e.root(), Error::I2c { .. });
                if bus_error && self.mux.read_control().ok() != Some(1u8 << self.port) {
                    log::warn!(
                        "TCA9548A {:#04x}: port {} was switched away during a transaction ({e}); selecting it again",
                        self.mux.address(),
                        self.port
                    );
                    self.select()?;
                    result = f();
                }
            }
        }
        if self.release_after {
            let released = self.mux.disable_all();
            let value = result?;
            released?;
            Ok(value)
        } else {
            result
        }
    }
}

/// A device `T` reached either directly or through a [`MuxRoute`].
///
/// Every use selects the port first, so devices behind different ports of the
/// same mux can be used in any order, and a mux reset between uses is harmless.
#[derive(Debug)]
pub struct Routed<I, T> {
    route: Option<MuxRoute<I>>,
    device: T,
}

impl<I: I2c, T> Routed<I, T> {
    /// A device on the bus itself, no mux.
    pub fn direct(device: T) -> Self {
        Self {
            route: None,
            device,
        }
    }

    /// A device behind `route` (or directly on the bus for `None`); no bus traffic.
    pub fn with_route(route: Option<MuxRoute<I>>, device: T) -> Self {
        Self { route, device }
    }

    /// Builds the device with `build` while its route is connected (for drivers
    /// whose constructor talks to the chip), then keeps both.
    ///
    /// # Errors
    /// The route's or `build`'s error.
    pub fn open(mut route: Option<MuxRoute<I>>, build: impl FnOnce() -> Result<T>) -> Result<Self> {
        let mut build = Some(build);
        let mut once = || match build.take() {
            Some(build) => build(),
            None => Err(Error::Options {
                message: "a device's set-up cannot be repeated after a bus error".into(),
            }),
        };
        let device = match route.as_mut() {
            Some(route) => route.run(&mut once)?,
            None => once()?,
        };
        Ok(Self { route, device })
    }

    /// Runs `f` on the device with its route connected.
    ///
    /// # Errors
    /// The route's or `f`'s error.
    pub fn with<R>(&mut self, mut f: impl FnMut(&mut T) -> Result<R>) -> Result<R> {
        let device = &mut self.device;
        match self.route.as_mut() {
            Some(route) => route.run(|| f(device)),
            None => f(device),
        }
    }

    /// The device, mutably, without connecting its route (for state that needs no bus).
    pub fn device_mut(&mut self) -> &mut T {
        &mut self.device
    }

    /// The device (no bus traffic).
    pub fn device(&self) -> &T {
        &self.device
    }

    /// The route, if the device sits behind a mux.
    pub fn route(&self) -> Option<&MuxRoute<I>> {
        self.route.as_ref()
    }
}

/// A VCNL4010 behind a TCA9548A port: five sensors at 0x13 on one bus.
///
/// # Examples
/// ```
/// use embedded_hal_mock::eh1::{delay::NoopDelay, i2c::{Mock, Transaction as T}};
/// use rispa_hw::drivers::{SensorOnMux, Tca9548a, Vcnl4010Settings};
/// use rispa_hw::RangeSensor;
///
/// let init = [
///     T::write(0x70, vec![0x04]),                  // mux 0x70: port 2 only
///     T::write_read(0x13, vec![0x81], vec![0x21]),
///     T::write(0x13, vec![0x80, 0x00]),
///     T::write(0x13, vec![0x83, 20]),
///     T::write(0x13, vec![0x82, 0x00]),
/// ];
/// let read = [
///     T::write(0x70, vec![0x04]),                  // selected again before every use
///     T::write_read(0x13, vec![0x80], vec![0x00]),
///     T::write(0x13, vec![0x80, 0x08]),
///     T::write_read(0x13, vec![0x80], vec![0x20]),
///     T::write_read(0x13, vec![0x87], vec![0x01, 0x00]),
///     T::write_read(0x13, vec![0x83], vec![20]),   // the LED current is kept
/// ];
/// let mut bus = Mock::new(&[&init[..], &read[..]].concat());
/// let mux = Tca9548a::new(bus.clone(), 0x70)?;
/// let mut sensor = SensorOnMux::new(mux, 2, false, bus.clone(), NoopDelay::new(), Vcnl4010Settings::default())?;
/// assert_eq!(sensor.read_counts()?, 256);
/// bus.done();
/// # Ok::<(), rispa_hw::Error>(())
/// ```
pub type SensorOnMux<I, D> = Routed<I, Vcnl4010<I, D>>;

impl<I: I2c, D: DelayNs> Routed<I, Vcnl4010<I, D>> {
    /// A VCNL4010 on port `port` of `mux`, reached through `sensor_i2c` (a
    /// second handle on the same bus), initialised while the port is connected.
    ///
    /// # Errors
    /// A bad port, the mux's error, or [`Vcnl4010::new`]'s.
    pub fn new(
        mux: Tca9548a<I>,
        port: u8,
        release_after: bool,
        sensor_i2c: I,
        delay: D,
        settings: Vcnl4010Settings,
    ) -> Result<Self> {
        let route = MuxRoute::new(mux, port, release_after)?;
        Self::open(Some(route), || Vcnl4010::new(sensor_i2c, delay, settings))
    }
}

impl<I: I2c, T: RangeSensor> RangeSensor for Routed<I, T> {
    fn read_counts(&mut self) -> Result<u32> {
        self.with(|sensor| sensor.read_counts())
    }
}
