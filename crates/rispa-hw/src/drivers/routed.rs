//! Devices reached through a TCA9548A port: [`Routed`] and [`SensorOnMux`].

use embedded_hal::delay::DelayNs;
use embedded_hal::i2c::I2c;

use super::tca9548a::{check_mux_port, Tca9548a};
use super::vcnl4010::{Vcnl4010, Vcnl4010Settings};
use crate::error::Result;
use crate::traits::RangeSensor;

/// The way to a device behind a mux: which mux, which port.
#[derive(Debug)]
pub struct MuxRoute<I> {
    mux: Tca9548a<I>,
    port: u8,
    release_after: bool,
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
    /// [`Error::InvalidSetting`](crate::Error::InvalidSetting) for a port above 7.
    pub fn new(mux: Tca9548a<I>, port: u8, release_after: bool) -> Result<Self> {
        check_mux_port(port)?;
        Ok(Self {
            mux,
            port,
            release_after,
        })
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

    /// Connects the port, runs `f`, and (with `release_after`) disconnects again.
    ///
    /// # Errors
    /// The mux's error if the select fails (then `f` is not run); else `f`'s
    /// error; else the release's error.
    pub fn run<R>(&mut self, f: impl FnOnce() -> Result<R>) -> Result<R> {
        self.mux.select(self.port)?;
        let result = f();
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
        let device = match route.as_mut() {
            Some(route) => route.run(build)?,
            None => build()?,
        };
        Ok(Self { route, device })
    }

    /// Runs `f` on the device with its route connected.
    ///
    /// # Errors
    /// The route's or `f`'s error.
    pub fn with<R>(&mut self, f: impl FnOnce(&mut T) -> Result<R>) -> Result<R> {
        let device = &mut self.device;
        match self.route.as_mut() {
            Some(route) => route.run(|| f(device)),
            None => f(device),
        }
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
///     T::write(0x13, vec![0x80, 0x08]),
///     T::write_read(0x13, vec![0x80], vec![0x20]),
///     T::write_read(0x13, vec![0x87], vec![0x01, 0x00]),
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
