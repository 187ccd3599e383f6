//! The mock rig's configuration: a *twin* of a RiSPA bench, as a TOML file.
//!
//! [`TwinConfig`] holds every plant, valve, sensor and reference property of
//! the simulated ring ([`crate::mock::MockRig`]); `--rig mock --rig-config
//! twin.toml` (CLI) and `MockRig(config=...)` (Python) read it, and
//! `rispa rig template mock` prints [`twin_template`]: every key with its
//! default, its unit and where the default comes from. Every key is optional;
//! a missing key keeps its default, an unknown key is refused.
//!
//! Each default says where it comes from: **paper** (a figure or a number of
//! the RiSPA paper, `DESIGN.md` "Facts from the paper"), **datasheet** (the
//! part the paper or the bench guide names), **model** (the same value as the
//! default model of `rispa-core`), or **chosen** (no source; a value picked
//! to be plausible, and, where it was picked to make a paper figure come
//! out, the comment says which).
//!
//! The SPA count, the seed and the faults are not in the file: they come from
//! `--spas`, `--seed` and `--fault` (or `MockRig(spas, seed, faults)`).

use rispa_core::error::FileError;
use rispa_core::params::{first_repeated_index, table_header_line};
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// The nominal SPA's dynamics, before the spread (`[plant]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MockPlant {
    /// Relaxed lumen radius $R_0$ (m).
    pub lumen_radius_m: f64,
    /// Moving mass (kg).
    pub mass_kg: f64,
    /// Effective area turning pressure into force (m²).
    pub area_m2: f64,
    /// Time constant of every region, $c(q)/F'(q)$ (s): the dominant time constant.
    pub time_constant_secs: f64,
    /// Multiplies the mass.
    pub mass_scale: f64,
    /// Multiplies the area (the spring stays: more area, more occlusion per kPa).
    pub area_scale: f64,
    /// Multiplies the whole spring, the unfolding region and the contact included.
    pub stiffness_scale: f64,
    /// Multiplies the damping, hence the time constant.
    pub damping_scale: f64,
    /// Integration step (s).
    pub step_secs: f64,
}

impl Default for MockPlant {
    fn default() -> Self {
        Self {
            lumen_radius_m: 0.025,
            mass_kg: 0.02,
            area_m2: std::f64::consts::PI * 0.005 * 0.005,
            time_constant_secs: 0.6,
            mass_scale: 1.0,
            area_scale: 1.0,
            stiffness_scale: 1.0,
            damping_scale: 1.0,
            step_secs: 1e-3,
        }
    }
}

/// The static spring of the nominal bellows, in pressure terms (`[spring]`).
///
/// Above the knee $\varepsilon(p) = \varepsilon_{rest} + p/S$; below it the
/// bellows unfold (softer, then stiffening without bound towards a stop);
/// past `contact_occlusion` the tip presses on the centre. See the
/// [`crate::mock`] documentation for the formula.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MockSpring {
    /// Occlusion at 0 kPa.
    pub rest_occlusion: f64,
    /// Pressure per unit occlusion above the knee, $S$ (Pa).
    pub slope_pa: f64,
    /// Pressure where the unfolding region begins, $p_k$ (Pa).
    pub knee_pressure_pa: f64,
    /// Pressure per unit occlusion of the unfolding bellows just below the knee, $S_{soft}$ (Pa).
    pub soft_slope_pa: f64,
    /// Strength of the stiffening towards the stop, $c_b$ (Pa).
    pub stop_strength_pa: f64,
    /// Occlusion of the stop the tip cannot pass when retracting, $\varepsilon_s$.
    pub stop_occlusion: f64,
    /// Below this occlusion the spring continues linearly (keeps it finite).
    pub stop_limit_occlusion: f64,
    /// Occlusion at which the tip touches the centre (1 = the centre).
    pub contact_occlusion: f64,
    /// Extra pressure per unit occlusion past the contact (Pa).
    pub contact_slope_pa: f64,
    /// Width of the play between rising and falling pressure (Pa): the
    /// bellows see the pressure through a dead band of this width.
    pub hysteresis_pa: f64,
    /// Creep: the fraction of the elastic deflection that the bellows add slowly.
    pub creep_fraction: f64,
    /// Time constant of the creep (s).
    pub creep_time_constant_secs: f64,
}

impl Default for MockSpring {
    fn default() -> Self {
        Self {
            rest_occlusion: 0.46,
            slope_pa: 250e3,
            knee_pressure_pa: -10e3,
            soft_slope_pa: 39.2e3,
            stop_strength_pa: 1.922e3,
            stop_occlusion: 0.09,
            stop_limit_occlusion: 0.105,
            contact_occlusion: 1.0,
            contact_slope_pa: 1e7,
            hysteresis_pa: 2e3,
            creep_fraction: 0.01,
            creep_time_constant_secs: 20.0,
        }
    }
}

/// The proportional valve (`[valve]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MockValve {
    /// Set-point → SPA pressure time constant (s).
    pub time_constant_secs: f64,
    /// Fastest change of the SPA pressure (Pa/s); 0 for no limit.
    pub slew_pa_per_s: f64,
    /// Vent path (dump) time constant (s).
    pub vent_time_constant_secs: f64,
    /// Time constant of a leak towards 0 kPa, when the leak fault is on (s).
    pub leak_time_constant_secs: f64,
    /// Standard deviation of the valve pressure feedback (Pa).
    pub feedback_noise_pa: f64,
}

impl Default for MockValve {
    fn default() -> Self {
        Self {
            time_constant_secs: 0.03,
            slew_pa_per_s: 2e6,
            vent_time_constant_secs: 0.05,
            leak_time_constant_secs: 0.05,
            feedback_noise_pa: 500.0,
        }
    }
}

/// The spread between SPAs and between sensors, each uniform in ±value, seeded (`[spread]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MockSpread {
    /// Relative spread of the spring (the stiffness).
    pub stiffness: f64,
    /// Relative spread of the effective area.
    pub area: f64,
    /// Absolute spread of the rest occlusion.
    pub rest_occlusion: f64,
    /// Relative spread of the time constant.
    pub time_constant: f64,
    /// Relative spread of the valve time constant.
    pub valve_time_constant: f64,
    /// Relative spread of the sensor gain $a$.
    pub sensor_gain: f64,
    /// Relative spread of the sensor offset $b$.
    pub sensor_offset: f64,
    /// Relative spread of the sensor distance $d_0$.
    pub sensor_distance: f64,
}

impl Default for MockSpread {
    fn default() -> Self {
        Self {
            stiffness: 0.08,
            area: 0.04,
            rest_occlusion: 0.03,
            time_constant: 0.1,
            valve_time_constant: 0.1,
            sensor_gain: 0.15,
            sensor_offset: 0.2,
            sensor_distance: 0.1,
        }
    }
}

impl MockSpread {
    /// No spread at all: every SPA and sensor nominal.
    pub fn none() -> Self {
        Self {
            stiffness: 0.0,
            area: 0.0,
            rest_occlusion: 0.0,
            time_constant: 0.0,
            valve_time_constant: 0.0,
            sensor_gain: 0.0,
            sensor_offset: 0.0,
            sensor_distance: 0.0,
        }
    }
}

/// What changes from one repeat to the next (`[repeat]`): each time the rig
/// leaves a vent the bellows refold a little differently. Normal, seeded.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MockRepeat {
    /// Standard deviation of the rest occlusion's shift.
    pub rest_occlusion_std: f64,
    /// Standard deviation of the knee's shift (Pa): where the unfolding begins.
    pub knee_pressure_std_pa: f64,
}

impl Default for MockRepeat {
    fn default() -> Self {
        Self {
            rest_occlusion_std: 0.004,
            knee_pressure_std_pa: 4e3,
        }
    }
}

/// Slow drift of each SPA's rest occlusion (`[drift]`): an Ornstein–Uhlenbeck process.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MockDrift {
    /// Its stationary standard deviation (occlusion).
    pub rest_occlusion_std: f64,
    /// Its correlation time (s).
    pub time_constant_secs: f64,
}

impl Default for MockDrift {
    fn default() -> Self {
        Self {
            rest_occlusion_std: 0.003,
            time_constant_secs: 300.0,
        }
    }
}

/// The range sensor, $n = b + a/(d_0 + q)^e$ with q and $d_0$ in mm (`[sensor]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MockSensor {
    /// The exponent $e$ of the distance law (2: inverse square).
    pub exponent: f64,
    /// Gain $a$: the counts the law gives at 1 mm (counts·mm^e).
    pub gain_counts_at_1_mm: f64,
    /// Offset $b$: ambient light and cross-talk through the frame (counts).
    pub offset_counts: f64,
    /// Distance $d_0$ from the sensor to the relaxed bellows tip (mm).
    pub distance_mm: f64,
    /// Constant part of the noise's standard deviation (counts).
    pub noise_counts: f64,
    /// Part of the noise's standard deviation proportional to the reading.
    pub noise_fraction: f64,
    /// Probability that a reading is a spike.
    pub spike_probability: f64,
    /// Size of a spike, as a fraction of the reading (up or down at random).
    pub spike_fraction: f64,
}

impl Default for MockSensor {
    fn default() -> Self {
        Self {
            exponent: 2.0,
            gain_counts_at_1_mm: 3.0e6,
            offset_counts: 1500.0,
            distance_mm: 6.0,
            noise_counts: 4.0,
            noise_fraction: 0.003,
            spike_probability: 0.0,
            spike_fraction: 0.3,
        }
    }
}

/// One sensor's own values (`[[sensor_override]]`): replace the nominal, the spread still applies.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorOverride {
    /// The sensor (0-based).
    pub index: usize,
    pub exponent: Option<f64>,
    pub gain_counts_at_1_mm: Option<f64>,
    pub offset_counts: Option<f64>,
    pub distance_mm: Option<f64>,
    pub noise_counts: Option<f64>,
    pub noise_fraction: Option<f64>,
    pub spike_probability: Option<f64>,
    pub spike_fraction: Option<f64>,
}

/// One SPA's own factors (`[[spa_override]]`), on top of `[plant]` and the spread.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpaOverride {
    /// The SPA (0-based).
    pub index: usize,
    /// Multiplies its mass.
    pub mass_scale: Option<f64>,
    /// Multiplies its area.
    pub area_scale: Option<f64>,
    /// Multiplies its spring.
    pub stiffness_scale: Option<f64>,
    /// Multiplies its damping (its time constant).
    pub damping_scale: Option<f64>,
    /// Adds to its rest occlusion.
    pub rest_occlusion_shift: Option<f64>,
    /// Multiplies its valve's time constant.
    pub valve_time_constant_scale: Option<f64>,
}

/// The calibration's reference measurement of the tips (`[reference]`): a tracker, as the paper's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MockReference {
    /// Standard deviation of each tip position reading (m).
    pub noise_m: f64,
}

impl Default for MockReference {
    fn default() -> Self {
        Self { noise_m: 5e-5 }
    }
}

/// Everything that makes a mock rig resemble a bench: the twin TOML's content.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TwinConfig {
    pub plant: MockPlant,
    pub spring: MockSpring,
    pub valve: MockValve,
    pub spread: MockSpread,
    pub repeat: MockRepeat,
    pub drift: MockDrift,
    pub sensor: MockSensor,
    pub reference: MockReference,
    pub spa_override: Vec<SpaOverride>,
    pub sensor_override: Vec<SensorOverride>,
}

/// One documented key of the template: section, key, unit, where its default comes from.
struct KeyDoc {
    section: &'static str,
    key: &'static str,
    unit: &'static str,
    source: &'static str,
}

const fn doc(
    section: &'static str,
    key: &'static str,
    unit: &'static str,
    source: &'static str,
) -> KeyDoc {
    KeyDoc {
        section,
        key,
        unit,
        source,
    }
}

/// Every key of [`TwinConfig`] but the per-index tables, in template order.
const KEYS: &[KeyDoc] = &[
    doc("plant", "lumen_radius_m", "m", "paper: the 50 mm relaxed lumen"),
    doc("plant", "mass_kg", "kg", "model: about 20 g of silicone moves (too fast to see at 20 Hz)"),
    doc("plant", "area_m2", "m²", "paper: the 10 mm bellows"),
    doc("plant", "time_constant_secs", "s", "chosen: faster than the model's 0.9 s, as the paper saw (\"the simulation response is slower than the actuator\")"),
    doc("plant", "mass_scale", "1", "scale on mass_kg"),
    doc("plant", "area_scale", "1", "scale on area_m2 (more area: more occlusion per kPa)"),
    doc("plant", "stiffness_scale", "1", "scale on the whole [spring] (less occlusion per kPa)"),
    doc("plant", "damping_scale", "1", "scale on the damping, i.e. on time_constant_secs"),
    doc("plant", "step_secs", "s", "chosen: 1 ms linearly implicit steps (L-stable)"),
    doc("spring", "rest_occlusion", "1", "paper/model: the minimax fit through 12 % at -80, 80 % at 80 and 100 % at 140 kPa"),
    doc("spring", "slope_pa", "Pa per unit occlusion", "paper/model: 250 kPa, the same fit"),
    doc("spring", "knee_pressure_pa", "Pa", "paper: the bellows unfold between -80 and -10 kPa"),
    doc("spring", "soft_slope_pa", "Pa per unit occlusion", "chosen with stop_strength_pa to give 12 % at -80 kPa (paper) and 34 % at -15 kPa, so that the linear model's 40 % misses by about 6 % (the paper saw 7 %)"),
    doc("spring", "stop_strength_pa", "Pa", "chosen: see soft_slope_pa; more vacuum barely retracts (paper)"),
    doc("spring", "stop_occlusion", "1", "chosen: the tip cannot retract past 9 %"),
    doc("spring", "stop_limit_occlusion", "1", "chosen: keeps the spring finite below it"),
    doc("spring", "contact_occlusion", "1", "geometry: the tip touches the centre at 100 %"),
    doc("spring", "contact_slope_pa", "Pa per unit occlusion", "chosen: 40 times the spring; 140 kPa holds at most 100.2 %, not past the centre"),
    doc("spring", "hysteresis_pa", "Pa", "chosen: silicone bellows are not perfectly elastic; under half a 5 kPa calibration step"),
    doc("spring", "creep_fraction", "1", "chosen: 1 % of the deflection comes slowly"),
    doc("spring", "creep_time_constant_secs", "s", "chosen"),
    doc("valve", "time_constant_secs", "s", "chosen: a proportional valve into a few cm³"),
    doc("valve", "slew_pa_per_s", "Pa/s", "chosen: 2 MPa/s; 0 for no limit"),
    doc("valve", "vent_time_constant_secs", "s", "chosen: the dump path"),
    doc("valve", "leak_time_constant_secs", "s", "chosen: the leak fault"),
    doc("valve", "feedback_noise_pa", "Pa", "paper: \"the built-in pressure sensors have a small error of 0.5 kPa\""),
    doc("spread", "stiffness", "relative, ±", "paper: with area and rest_occlusion, the SPAs differ by about 8 % of occlusion over the staircase"),
    doc("spread", "area", "relative, ±", "paper: see stiffness"),
    doc("spread", "rest_occlusion", "absolute, ±", "paper: see stiffness"),
    doc("spread", "time_constant", "relative, ±", "chosen"),
    doc("spread", "valve_time_constant", "relative, ±", "chosen"),
    doc("spread", "sensor_gain", "relative, ±", "paper: \"each sensor requires a calibration\""),
    doc("spread", "sensor_offset", "relative, ±", "paper: see sensor_gain (the frame's clarity)"),
    doc("spread", "sensor_distance", "relative, ±", "paper: see sensor_gain"),
    doc("repeat", "rest_occlusion_std", "1", "chosen: the 60/80 % repeats scatter by about 0.5 % (paper: 2.5 / 1.7 % on the sine)"),
    doc("repeat", "knee_pressure_std_pa", "Pa", "chosen so that the 40 % repeats scatter by several per cent in the unfolding region, as the paper's 8 % (Fig. 9b, 11)"),
    doc("drift", "rest_occlusion_std", "1", "chosen: slow drift of the rest position"),
    doc("drift", "time_constant_secs", "s", "chosen: minutes"),
    doc("sensor", "exponent", "1", "datasheet: a reflective proximity sensor (VCNL4010) falls off about as the inverse square"),
    doc("sensor", "gain_counts_at_1_mm", "counts·mm^exponent", "chosen: 16-bit readings over the stroke"),
    doc("sensor", "offset_counts", "counts", "chosen: ambient light and cross-talk"),
    doc("sensor", "distance_mm", "mm", "chosen: sensor to relaxed tip"),
    doc("sensor", "noise_counts", "counts", "chosen"),
    doc("sensor", "noise_fraction", "1", "chosen: shot noise grows with the reading"),
    doc("sensor", "spike_probability", "per reading", "chosen: 0; the paper filtered spikes from its sensor data, set it to test your filtering"),
    doc("sensor", "spike_fraction", "of the reading", "chosen"),
    doc("reference", "noise_m", "m", "datasheet: a Polhemus Liberty resolves 0.00015 in per inch of range, about 0.05 mm at 30 cm"),
];

/// A finite value inside a range, or an error naming the key.
fn check(what: &str, value: f64, low: f64, high: f64, allowed: &str) -> Result<()> {
    if value.is_finite() && value >= low && value <= high {
        Ok(())
    } else {
        Err(Error::Twin {
            message: format!("{what} = {value} is not allowed: {allowed}"),
        })
    }
}

fn positive(what: &str, value: f64) -> Result<()> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(Error::Twin {
            message: format!("{what} = {value} is not allowed: give a positive finite value"),
        })
    }
}

fn scale(what: &str, value: f64) -> Result<()> {
    check(what, value, 0.05, 20.0, "a scale from 0.05 to 20")
}

impl TwinConfig {
    /// Parses a twin TOML and checks every value.
    ///
    /// # Errors
    /// [`Error::Twin`] with the line of a parse error or unknown key, or naming the first bad value.
    pub fn from_toml_str(text: &str) -> Result<Self> {
        let config: Self = toml::from_str(text).map_err(|e| Error::Twin {
            message: format!(
                "{}{}",
                e.message().lines().next().unwrap_or("invalid TOML"),
                crate::config::span_note(text, e.span())
            ),
        })?;
        config.check_unique_overrides(text)?;
        config.validate(None)?;
        Ok(config)
    }

    /// Refuses a channel given two `[[spa_override]]` or `[[sensor_override]]`
    /// entries (the second would silently win), naming the index and the line.
    fn check_unique_overrides(&self, text: &str) -> Result<()> {
        let tables = [
            (
                "spa_override",
                self.spa_override
                    .iter()
                    .map(|o| o.index)
                    .collect::<Vec<_>>(),
            ),
            (
                "sensor_override",
                self.sensor_override.iter().map(|o| o.index).collect(),
            ),
        ];
        for (table, indices) in tables {
            let Some(repeat) = first_repeated_index(indices) else {
                continue;
            };
            let line_of = |k: usize| {
                table_header_line(text, table, k)
                    .map_or(format!("entry {k}"), |l| format!("line {l}"))
            };
            return Err(Error::Twin {
                message: format!(
                    "{}: [[{table}]] index = {} is given twice (also at {}): give each channel at most one override",
                    line_of(repeat.second_entry),
                    repeat.index,
                    line_of(repeat.first_entry)
                ),
            });
        }
        Ok(())
    }

    /// Reads a twin TOML file.
    ///
    /// # Errors
    /// [`Error::Io`], or [`Error::Twin`] as [`TwinConfig::from_toml_str`], naming the file.
    pub fn from_toml_file(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|error| FileError::new(path, error))?;
        Self::from_toml_str(&text).map_err(|e| match e {
            Error::Twin { message } => Error::Twin {
                message: format!("{}: {message}", path.display()),
            },
            other => other,
        })
    }

    /// The configuration as TOML.
    ///
    /// # Errors
    /// [`Error::Twin`] if it cannot be serialized (it always can).
    pub fn to_toml(&self) -> Result<String> {
        toml::to_string(self).map_err(|e| Error::Twin {
            message: format!("cannot write the twin as TOML: {e}"),
        })
    }

    /// A short fingerprint that tells this twin from the defaults (FNV-1a of its TOML).
    pub fn fingerprint(&self) -> String {
        let text = self.to_toml().unwrap_or_default();
        let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
        for byte in text.bytes() {
            hash ^= u64::from(byte);
            hash = hash.wrapping_mul(0x0100_0000_01b3);
        }
        format!("{:08x}", hash >> 32)
    }

    /// Whether this is the default twin.
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }

    /// Checks every value; with `n_spas`, also the override indices.
    ///
    /// # Errors
    /// [`Error::Twin`] naming the first bad value and what is allowed.
    pub fn validate(&self, n_spas: Option<usize>) -> Result<()> {
        check_plant(&self.plant)?;
        check_spring(&self.spring)?;
        check_valve(&self.valve)?;
        check_spread(&self.spread)?;
        check_repeat_and_drift(&self.repeat, &self.drift)?;
        check_sensor("sensor", &self.sensor)?;
        check_reference(&self.reference)?;
        for (k, o) in self.spa_override.iter().enumerate() {
            check_spa_override(k, o, n_spas)?;
        }
        for (k, o) in self.sensor_override.iter().enumerate() {
            check_index("sensor_override", k, o.index, n_spas)?;
            check_sensor(&format!("sensor_override[{k}]"), &self.sensor_of(o.index))?;
        }
        Ok(())
    }

    /// The nominal sensor of `index`, with its override applied.
    pub fn sensor_of(&self, index: usize) -> MockSensor {
        let mut sensor = self.sensor.clone();
        for o in self.sensor_override.iter().filter(|o| o.index == index) {
            let set = |target: &mut f64, value: Option<f64>| {
                if let Some(value) = value {
                    *target = value;
                }
            };
            set(&mut sensor.exponent, o.exponent);
            set(&mut sensor.gain_counts_at_1_mm, o.gain_counts_at_1_mm);
            set(&mut sensor.offset_counts, o.offset_counts);
            set(&mut sensor.distance_mm, o.distance_mm);
            set(&mut sensor.noise_counts, o.noise_counts);
            set(&mut sensor.noise_fraction, o.noise_fraction);
            set(&mut sensor.spike_probability, o.spike_probability);
            set(&mut sensor.spike_fraction, o.spike_fraction);
        }
        sensor
    }

    /// SPA `index`'s override factors (1 and 0 where none is given).
    pub fn spa_factors(&self, index: usize) -> SpaOverride {
        let mut out = SpaOverride {
            index,
            ..SpaOverride::default()
        };
        for o in self.spa_override.iter().filter(|o| o.index == index) {
            out.mass_scale = o.mass_scale.or(out.mass_scale);
            out.area_scale = o.area_scale.or(out.area_scale);
            out.stiffness_scale = o.stiffness_scale.or(out.stiffness_scale);
            out.damping_scale = o.damping_scale.or(out.damping_scale);
            out.rest_occlusion_shift = o.rest_occlusion_shift.or(out.rest_occlusion_shift);
            out.valve_time_constant_scale = o
                .valve_time_constant_scale
                .or(out.valve_time_constant_scale);
        }
        out
    }

    /// The twin without the slow and random effects (hysteresis, creep,
    /// drift, repeat-to-repeat variation, tracker noise): a plant that holds
    /// its static map exactly, for tests that compare against it.
    pub fn without_slow_effects(mut self) -> Self {
        self.spring.hysteresis_pa = 0.0;
        self.spring.creep_fraction = 0.0;
        self.drift.rest_occlusion_std = 0.0;
        self.repeat = MockRepeat {
            rest_occlusion_std: 0.0,
            knee_pressure_std_pa: 0.0,
        };
        self.reference.noise_m = 0.0;
        self
    }
}

/// The `[plant]` table.
fn check_plant(p: &MockPlant) -> Result<()> {
    positive("plant.lumen_radius_m", p.lumen_radius_m)?;
    positive("plant.mass_kg", p.mass_kg)?;
    positive("plant.area_m2", p.area_m2)?;
    check(
        "plant.time_constant_secs",
        p.time_constant_secs,
        1e-3,
        100.0,
        "a time constant from 1 ms to 100 s",
    )?;
    for (what, value) in [
        ("plant.mass_scale", p.mass_scale),
        ("plant.area_scale", p.area_scale),
        ("plant.stiffness_scale", p.stiffness_scale),
        ("plant.damping_scale", p.damping_scale),
    ] {
        scale(what, value)?;
    }
    check(
        "plant.step_secs",
        p.step_secs,
        1e-6,
        0.01,
        "an integration step from 1 µs to 10 ms",
    )?;
    Ok(())
}

/// The `[spring]` table: its values, then the stop and the contact on either side of the knee.
fn check_spring(s: &MockSpring) -> Result<()> {
    check(
        "spring.rest_occlusion",
        s.rest_occlusion,
        0.0,
        1.0,
        "an occlusion ratio in 0..1",
    )?;
    for (what, value) in [
        ("spring.slope_pa", s.slope_pa),
        ("spring.soft_slope_pa", s.soft_slope_pa),
        ("spring.contact_slope_pa", s.contact_slope_pa),
        (
            "spring.creep_time_constant_secs",
            s.creep_time_constant_secs,
        ),
    ] {
        positive(what, value)?;
    }
    check(
        "spring.knee_pressure_pa",
        s.knee_pressure_pa,
        -1e6,
        1e6,
        "a pressure within ±1000 kPa",
    )?;
    check(
        "spring.stop_strength_pa",
        s.stop_strength_pa,
        0.0,
        1e7,
        "a finite value ≥ 0",
    )?;
    let knee_occlusion = s.rest_occlusion + s.knee_pressure_pa / s.slope_pa;
    if !(s.stop_occlusion < s.stop_limit_occlusion && s.stop_limit_occlusion < knee_occlusion) {
        return Err(Error::Twin {
            message: format!(
                "spring.stop_limit_occlusion = {} is not allowed: between spring.stop_occlusion ({}) and the occlusion at the knee ({knee_occlusion:.4})",
                s.stop_limit_occlusion, s.stop_occlusion
            ),
        });
    }
    if !(s.contact_occlusion > knee_occlusion && s.contact_occlusion <= 1.5) {
        return Err(Error::Twin {
            message: format!(
                "spring.contact_occlusion = {} is not allowed: above the occlusion at the knee ({knee_occlusion:.4}) and at most 1.5",
                s.contact_occlusion
            ),
        });
    }
    check(
        "spring.hysteresis_pa",
        s.hysteresis_pa,
        0.0,
        100e3,
        "a play from 0 to 100 kPa",
    )?;
    check(
        "spring.creep_fraction",
        s.creep_fraction,
        0.0,
        0.5,
        "a fraction from 0 to 0.5",
    )?;
    Ok(())
}

/// The `[valve]` table.
fn check_valve(v: &MockValve) -> Result<()> {
    for (what, value) in [
        ("valve.time_constant_secs", v.time_constant_secs),
        ("valve.vent_time_constant_secs", v.vent_time_constant_secs),
        ("valve.leak_time_constant_secs", v.leak_time_constant_secs),
    ] {
        check(
            what,
            value,
            1e-4,
            100.0,
            "a time constant from 0.1 ms to 100 s",
        )?;
    }
    check(
        "valve.slew_pa_per_s",
        v.slew_pa_per_s,
        0.0,
        1e12,
        "0 (no limit) or a positive rate (Pa/s)",
    )?;
    check(
        "valve.feedback_noise_pa",
        v.feedback_noise_pa,
        0.0,
        1e5,
        "a standard deviation from 0 to 100 kPa",
    )?;
    Ok(())
}

/// The `[spread]` table.
fn check_spread(d: &MockSpread) -> Result<()> {
    for (what, value, max) in [
        ("spread.stiffness", d.stiffness, 0.5),
        ("spread.area", d.area, 0.5),
        ("spread.rest_occlusion", d.rest_occlusion, 0.1),
        ("spread.time_constant", d.time_constant, 0.5),
        ("spread.valve_time_constant", d.valve_time_constant, 0.5),
        ("spread.sensor_gain", d.sensor_gain, 0.5),
        ("spread.sensor_offset", d.sensor_offset, 0.5),
        ("spread.sensor_distance", d.sensor_distance, 0.5),
    ] {
        check(
            what,
            value,
            0.0,
            max,
            if max < 0.5 {
                "a spread from 0 to 0.1"
            } else {
                "a spread from 0 to 0.5"
            },
        )?;
    }
    Ok(())
}

/// The `[repeat]` and `[drift]` tables.
fn check_repeat_and_drift(repeat: &MockRepeat, drift: &MockDrift) -> Result<()> {
    check(
        "repeat.rest_occlusion_std",
        repeat.rest_occlusion_std,
        0.0,
        0.05,
        "a standard deviation from 0 to 0.05",
    )?;
    check(
        "repeat.knee_pressure_std_pa",
        repeat.knee_pressure_std_pa,
        0.0,
        20e3,
        "a standard deviation from 0 to 20 kPa",
    )?;
    check(
        "drift.rest_occlusion_std",
        drift.rest_occlusion_std,
        0.0,
        0.05,
        "a standard deviation from 0 to 0.05",
    )?;
    positive("drift.time_constant_secs", drift.time_constant_secs)?;
    Ok(())
}

/// The `[reference]` table.
fn check_reference(reference: &MockReference) -> Result<()> {
    check(
        "reference.noise_m",
        reference.noise_m,
        0.0,
        0.005,
        "a standard deviation from 0 to 5 mm",
    )
}

/// One `[[spa_override]]` (the `k`-th): its index, its scales and its shift.
fn check_spa_override(k: usize, o: &SpaOverride, n_spas: Option<usize>) -> Result<()> {
    check_index("spa_override", k, o.index, n_spas)?;
    for (name, value) in [
        ("mass_scale", o.mass_scale),
        ("area_scale", o.area_scale),
        ("stiffness_scale", o.stiffness_scale),
        ("damping_scale", o.damping_scale),
        ("valve_time_constant_scale", o.valve_time_constant_scale),
    ] {
        if let Some(value) = value {
            scale(&format!("spa_override[{k}].{name}"), value)?;
        }
    }
    if let Some(shift) = o.rest_occlusion_shift {
        check(
            &format!("spa_override[{k}].rest_occlusion_shift"),
            shift,
            -0.2,
            0.2,
            "a shift within ±0.2",
        )?;
    }
    Ok(())
}

fn check_index(table: &str, k: usize, index: usize, n_spas: Option<usize>) -> Result<()> {
    match n_spas {
        Some(n) if index >= n => Err(Error::Twin {
            message: format!(
                "{table}[{k}].index = {index} is not allowed: the rig has channels 0 … {}",
                n.saturating_sub(1)
            ),
        }),
        _ => Ok(()),
    }
}

fn check_sensor(what: &str, s: &MockSensor) -> Result<()> {
    check(
        &format!("{what}.exponent"),
        s.exponent,
        0.5,
        6.0,
        "an exponent from 0.5 to 6",
    )?;
    positive(
        &format!("{what}.gain_counts_at_1_mm"),
        s.gain_counts_at_1_mm,
    )?;
    positive(&format!("{what}.distance_mm"), s.distance_mm)?;
    for (name, value, max) in [
        ("offset_counts", s.offset_counts, 65_535.0),
        ("noise_counts", s.noise_counts, 65_535.0),
        ("noise_fraction", s.noise_fraction, 1.0),
        ("spike_probability", s.spike_probability, 1.0),
        ("spike_fraction", s.spike_fraction, 10.0),
    ] {
        check(
            &format!("{what}.{name}"),
            value,
            0.0,
            max,
            "a finite value ≥ 0 (counts at most 65535, fractions and probabilities at most 1, spikes at most 10)",
        )?;
    }
    Ok(())
}

/// The template `rispa rig template mock` prints: every key with its default, unit and source.
///
/// Parsing it gives [`TwinConfig::default`].
pub fn twin_template() -> String {
    let defaults = toml::Value::try_from(TwinConfig::default()).unwrap_or(toml::Value::Integer(0));
    let mut text = String::from(
        "# rispa mock twin: every key with its default, unit and source (`rispa rig template mock`).\n\
         # Use it with `--rig mock --rig-config twin.toml` or `rispa.MockRig(config=\"twin.toml\")`.\n\
         # Every key is optional; delete what you keep at its default. SI units, as each comment says.\n\
         # Sources: paper = the RiSPA paper; datasheet = the named part; model = rispa's default model;\n\
         # chosen = no source (a plausible value; where it was chosen to resemble a paper figure, it says so).\n\
         # The SPA count, the seed and faults come from --spas, --seed and --fault.\n",
    );
    let mut section = "";
    for key in KEYS {
        if key.section != section {
            section = key.section;
            text += &format!("\n[{section}]\n");
        }
        let value = defaults
            .get(key.section)
            .and_then(|s| s.get(key.key))
            .map(|v| match v {
                toml::Value::Float(f) => format_float(*f),
                other => other.to_string(),
            })
            .unwrap_or_default();
        let line = format!("{} = {value}", key.key);
        text += &format!("{line:<44} # {}; {}\n", key.unit, key.source);
    }
    text += "\n# One SPA's own factors, on top of [plant] and the spread (repeat the table per SPA):\n\
             # [[spa_override]]\n\
             # index = 0                    # the SPA, 0-based\n\
             # stiffness_scale = 1.3        # also mass_scale, area_scale, damping_scale, valve_time_constant_scale\n\
             # rest_occlusion_shift = 0.02  # added to its rest occlusion\n\
             \n# One sensor's own values (replace [sensor]; the spread still applies):\n\
             # [[sensor_override]]\n\
             # index = 2\n\
             # exponent = 1.7               # any [sensor] key\n";
    text
}

/// A float as TOML writes it, without a trailing `.0` lost or a needless exponent.
fn format_float(value: f64) -> String {
    let plain = format!("{value}");
    if plain.contains('.') || plain.contains('e') || plain.contains("inf") || plain.contains("nan")
    {
        plain
    } else {
        format!("{plain}.0")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_template_parses_to_the_defaults_and_documents_every_key() {
        let template = twin_template();
        assert_eq!(
            TwinConfig::from_toml_str(&template).unwrap(),
            TwinConfig::default()
        );
        let defaults = toml::Value::try_from(TwinConfig::default()).unwrap();
        for (section, table) in defaults.as_table().unwrap() {
            let Some(table) = table.as_table() else {
                continue;
            };
            for key in table.keys() {
                assert!(
                    KEYS.iter().any(|k| k.section == section && k.key == key),
                    "[{section}] {key} is not in the template"
                );
            }
        }
    }

    #[test]
    fn bad_keys_and_values_get_one_line_each() {
        let err = TwinConfig::from_toml_str("[plant]\nmas_kg = 1\n")
            .unwrap_err()
            .to_string();
        assert!(err.contains("mas_kg") && err.contains("line 2"), "{err}");
        let err = TwinConfig::from_toml_str("[spread]\nstiffness = 0.9\n")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("spread.stiffness = 0.9") && err.contains("0 to 0.5"),
            "{err}"
        );
        let err = TwinConfig::from_toml_str("[[spa_override]]\nindex = 1\nstiffness_scale = -2\n")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("spa_override[0].stiffness_scale = -2"),
            "{err}"
        );
        let twin =
            TwinConfig::from_toml_str("[[sensor_override]]\nindex = 7\nexponent = 1.5\n").unwrap();
        let err = twin.validate(Some(5)).unwrap_err().to_string();
        assert!(
            err.contains("sensor_override[0].index = 7") && err.contains("0 … 4"),
            "{err}"
        );
        for err in [
            TwinConfig::from_toml_str("[sensor]\nexponent = 9\n").unwrap_err(),
            TwinConfig::from_toml_str("[spring]\ncontact_occlusion = 0.3\n").unwrap_err(),
            TwinConfig::from_toml_str("[plant]\ntime_constant_secs = nan\n").unwrap_err(),
        ] {
            assert_eq!(err.to_string().lines().count(), 1, "{err}");
        }
    }

    #[test]
    fn overrides_apply_by_index_and_fingerprints_differ() {
        let twin = TwinConfig::from_toml_str(
            "[[sensor_override]]\nindex = 1\nexponent = 1.5\n[[spa_override]]\nindex = 0\ndamping_scale = 2.0\n",
        )
        .unwrap();
        assert_eq!(twin.sensor_of(1).exponent, 1.5);
        assert_eq!(twin.sensor_of(0).exponent, 2.0);
        assert_eq!(twin.spa_factors(0).damping_scale, Some(2.0));
        assert_eq!(twin.spa_factors(1).damping_scale, None);
        assert_ne!(twin.fingerprint(), TwinConfig::default().fingerprint());
        assert!(!twin.is_default() && TwinConfig::default().is_default());
    }
}
