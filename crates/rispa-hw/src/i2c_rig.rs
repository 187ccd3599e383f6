//! [`I2cRig`]: the real rig, built from a [`RigConfig`] over shared I2C buses.

use std::collections::BTreeMap;

use embedded_hal::delay::DelayNs;
use embedded_hal::i2c::I2c;

use crate::bus::SharedBus;
use crate::config::{MuxPortConfig, RigConfig};
use crate::drivers::{
    AdcInput, Ads1115, I2cValve, Mcp4725, MuxRoute, Routed, SensorOnMux, Tca9548a, ValveDac,
    ValveFeedback, Vcnl4010,
};
use crate::error::{Error, Part, Result};
use crate::safety::SafeRig;
use crate::traits::{RangeSensor, Rig, RigReading};

/// One channel of an [`I2cRig`]: its valve and its range sensor.
pub struct I2cChannel<I, D> {
    valve: I2cValve<SharedBus<I>, D>,
    sensor: SensorOnMux<SharedBus<I>, D>,
    /// Whether the sensor answered last time (to log changes, not every sample).
    sensor_answering: bool,
}

impl<I: I2c, D: DelayNs> I2cChannel<I, D> {
    /// The valve (set-point and feedback).
    pub fn valve(&self) -> &I2cValve<SharedBus<I>, D> {
        &self.valve
    }

    /// The range sensor.
    pub fn sensor(&self) -> &SensorOnMux<SharedBus<I>, D> {
        &self.sensor
    }
}

/// A rig of MCP4725 valve DACs, ADS1115 feedback inputs and VCNL4010 range
/// sensors behind TCA9548A ports, as a [`RigConfig`] describes.
///
/// It does not check the valve range: wrap it in a [`SafeRig`]
/// ([`I2cRig::into_safe`]) before commanding anything. Building it vents
/// every valve as soon as its DAC is reachable, because an MCP4725 powers up
/// at whatever code its EEPROM holds.
///
/// On a bus with more than one mux, every use of a port ends by
/// disconnecting it (see [`MuxRoute::new`]); with one mux, ports stay
/// connected until the next select, which saves a write per use.
pub struct I2cRig<I, D> {
    name: String,
    channels: Vec<I2cChannel<I, D>>,
}

impl<I: I2c, D: DelayNs> I2cRig<I, D> {
    /// Opens every bus of `config` once with `open_bus`, vents every valve,
    /// then sets up every feedback input and range sensor.
    ///
    /// Bus traffic, in order: for each channel, the DAC's mux select (if any)
    /// and the fast write of the 0 Pa code; then for each channel, the
    /// sensor's mux select and the VCNL4010 init ([`Vcnl4010::new`]). The
    /// ADS1115s need no init (each conversion writes the whole config).
    ///
    /// # Errors
    /// [`Error::Config`] for an invalid configuration (nothing opened);
    /// `open_bus`'s error; the first valve that could not be vented (after
    /// trying all of them); a sensor that fails its init (e.g.
    /// [`Error::WrongDevice`]); each wrapped in [`Error::Channel`].
    pub fn from_config(
        config: &RigConfig,
        mut open_bus: impl FnMut(&str) -> Result<I>,
        mut make_delay: impl FnMut() -> D,
    ) -> Result<Self> {
        config.validate()?;
        let mut buses: BTreeMap<&str, (SharedBus<I>, bool)> = BTreeMap::new();
        for path in config.buses()? {
            let release_after = config.muxes_on_bus(path).len() > 1;
            buses.insert(path, (SharedBus::new(open_bus(path)?), release_after));
        }
        let bus_for = |own: &Option<String>, what: String| -> Result<(SharedBus<I>, bool)> {
            let path = config.bus_of(own, &what)?;
            buses
                .get(path)
                .cloned()
                .ok_or_else(|| Error::config(format!("{what}: bus {path} was not opened")))
        };
        let route = |bus: &SharedBus<I>, mux: &Option<MuxPortConfig>, release_after: bool| {
            mux.map(|m| {
                MuxRoute::new(
                    Tca9548a::new(bus.clone(), m.address)?,
                    m.port,
                    release_after,
                )
            })
            .transpose()
        };

        // The valves first, vented at once; every one is tried.
        let mut dacs = Vec::with_capacity(config.n_channels());
        let mut first_error = None;
        for (i, ch) in config.channels.iter().enumerate() {
            let on = |e: Error| e.on_channel(i, Part::ValveDac);
            let (bus, release) = bus_for(&ch.dac.bus, format!("channel {i} {}", Part::ValveDac))?;
            let (p0, p1) = ch.dac.calibration_pa();
            let valve = ValveDac::new(
                Mcp4725::new(bus.clone(), ch.dac.address).map_err(on)?,
                p0,
                p1,
            )
            .map_err(on)?;
            let mut dac = Routed::with_route(route(&bus, &ch.dac.mux, release).map_err(on)?, valve);
            if let Err(e) = dac.with(|d| d.vent()) {
                log::error!("channel {i}: cannot vent the valve at start-up: {e}");
                first_error.get_or_insert(on(e));
            }
            dacs.push(dac);
        }
        if let Some(e) = first_error {
            return Err(e);
        }

        let mut channels = Vec::with_capacity(config.n_channels());
        let sensor_settings = config.sensor_settings.to_settings()?;
        for ((i, ch), dac) in config.channels.iter().enumerate().zip(dacs) {
            let on_adc = |e: Error| e.on_channel(i, Part::FeedbackAdc);
            let (bus, release) =
                bus_for(&ch.adc.bus, format!("channel {i} {}", Part::FeedbackAdc))?;
            let adc = Ads1115::new(
                bus.clone(),
                ch.adc.address,
                make_delay(),
                ch.adc.to_settings().map_err(on_adc)?,
            )
            .map_err(on_adc)?;
            let input = AdcInput::from_index(ch.adc.input).map_err(on_adc)?;
            let feedback = ValveFeedback::new(adc, input, ch.adc.calibration().map_err(on_adc)?);
            let feedback =
                Routed::with_route(route(&bus, &ch.adc.mux, release).map_err(on_adc)?, feedback);

            let on_sensor = |e: Error| e.on_channel(i, Part::RangeSensor);
            let (bus, release) =
                bus_for(&ch.sensor.bus, format!("channel {i} {}", Part::RangeSensor))?;
            let sensor_route = route(&bus, &ch.sensor.mux, release).map_err(on_sensor)?;
            let delay = make_delay();
            let sensor = Routed::open(sensor_route, || {
                Vcnl4010::new(bus.clone(), delay, sensor_settings)
            })
            .map_err(on_sensor)?;

            channels.push(I2cChannel {
                valve: I2cValve::new(dac, feedback),
                sensor,
                sensor_answering: true,
            });
        }
        log::info!(
            "rig {}: {} channels open, all valves vented",
            config.name,
            channels.len()
        );
        Ok(Self {
            name: config.name.clone(),
            channels,
        })
    }

    /// The rig's name, from the configuration.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Channel `index`, if there is one.
    pub fn channel(&self, index: usize) -> Option<&I2cChannel<I, D>> {
        self.channels.get(index)
    }

    /// Wraps the rig in a [`SafeRig`] enforcing `limits`.
    pub fn into_safe(self, limits: crate::ValveLimits) -> SafeRig<Self> {
        SafeRig::new(self, limits)
    }
}

impl<I: I2c, D: DelayNs> Rig for I2cRig<I, D> {
    fn n_channels(&self) -> usize {
        self.channels.len()
    }

    /// Sends the set-points channel by channel (mux select, then a DAC fast write).
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] (nothing sent), or the first channel that
    /// fails (the channels before it were updated).
    fn command_all(&mut self, pressures_pa: &[f64]) -> Result<()> {
        if pressures_pa.len() != self.channels.len() {
            return Err(Error::DimensionMismatch {
                what: "pressure command (one per channel)",
                expected: self.channels.len(),
                got: pressures_pa.len(),
            });
        }
        for (i, (ch, &p)) in self.channels.iter_mut().zip(pressures_pa).enumerate() {
            ch.valve.set_on_channel(i, p)?;
        }
        Ok(())
    }

    /// Per channel: one proximity measurement, then one feedback conversion.
    ///
    /// A sensor that fails gives `None`; the change is logged once, not at every sample.
    ///
    /// # Errors
    /// The first feedback input that cannot be read.
    fn read_all(&mut self) -> Result<RigReading> {
        let n = self.channels.len();
        let mut reading = RigReading {
            pressure_pa: Vec::with_capacity(n),
            counts: Vec::with_capacity(n),
        };
        for (i, ch) in self.channels.iter_mut().enumerate() {
            let counts = match ch.sensor.read_counts() {
                Ok(counts) => {
                    if !ch.sensor_answering {
                        log::info!("channel {i}: range sensor answers again");
                        ch.sensor_answering = true;
                    }
                    Some(counts)
                }
                Err(e) => {
                    if ch.sensor_answering {
                        log::warn!("channel {i}: range sensor stopped answering: {e}");
                        ch.sensor_answering = false;
                    }
                    None
                }
            };
            reading.counts.push(counts);
            reading.pressure_pa.push(ch.valve.read_on_channel(i)?);
        }
        Ok(reading)
    }

    /// Kind `i2c`, the configuration's name.
    fn identity(&self) -> crate::traits::RigIdentity {
        crate::traits::RigIdentity {
            kind: "i2c".into(),
            name: self.name.clone(),
            n_channels: self.channels.len(),
            instance: String::new(),
        }
    }

    /// Sends the 0 Pa code to every DAC, trying all of them.
    ///
    /// # Errors
    /// The first channel that could not be vented.
    fn vent_all(&mut self) -> Result<()> {
        let mut first_error = None;
        for (i, ch) in self.channels.iter_mut().enumerate() {
            if let Err(e) = ch.valve.vent() {
                log::error!("channel {i}: vent failed: {e}");
                first_error.get_or_insert(e.on_channel(i, Part::ValveDac));
            }
        }
        first_error.map_or(Ok(()), Err)
    }
}

impl<I: core::fmt::Debug, D> core::fmt::Debug for I2cChannel<I, D> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("I2cChannel")
            .field("valve", &self.valve)
            .field("sensor", &self.sensor)
            .field("sensor_answering", &self.sensor_answering)
            .finish()
    }
}

impl<I: core::fmt::Debug, D> core::fmt::Debug for I2cRig<I, D> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("I2cRig")
            .field("name", &self.name)
            .field("channels", &self.channels)
            .finish()
    }
}
