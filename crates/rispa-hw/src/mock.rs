//! [`MockRig`]: a seeded simulation of a RiSPA ring on its valves and range sensors.
//!
//! It is a plant, not a stub. Per channel (SPA) it simulates:
//!
//! - **The bellows** as a mass-spring-damper, $m\ddot q + c(q)\dot q + F(q) = g\,p$,
//!   whose spring is *nonlinear*: above the knee (−10 kPa) it is the linear
//!   static map of `rispa-core`, $\varepsilon(p) = \varepsilon_{rest} + p/S$
//!   ($S$ = 250 kPa per unit occlusion); below it the bellows unfold
//!   (the paper's −80 … −10 kPa region): the spring is first softer
//!   ($S_{soft}$), then stiffens without bound as the tip nears its stop, so
//!   that −80 kPa gives about 12 % occlusion and more vacuum cannot retract it
//!   further. In pressure terms, with $\varepsilon_k$ the occlusion at the knee,
//!   $$p(\varepsilon) = p_k - S_{soft}(\varepsilon_k - \varepsilon) - c_b\left(\frac{1}{\varepsilon - \varepsilon_s} - \frac{1}{\varepsilon_k - \varepsilon_s}\right)\quad(\varepsilon < \varepsilon_k),$$
//!   and $F(q) = g\,p(q/R_0)$. The defaults put 40 % occlusion at −10.8 kPa
//!   where the linear model says −15 kPa, which only reaches 34 %: replaying
//!   the linear model's pressures open loop misses 40 % by about 6 %, as the paper saw (7 %),
//!   and 60 % / 80 % by the spread only. Damping is proportional to the
//!   local stiffness, $c(q) = \tau\,F'(q)$, so every region settles with the
//!   same time constant $\tau$ = 0.6 s: the real ring was faster than the
//!   model's 0.9 s ("the estimated viscosity is high").
//! - **Fabrication spread** (seeded): each SPA's slope $S$ within ±3 % and
//!   rest occlusion within ±0.5 %, which gives a few per cent between SPAs
//!   at full pressure (the paper: 8 % between its five SPAs over the whole
//!   staircase) and keeps the open-loop error at 60 % / 80 % under 2 %.
//! - **The valve**: a first-order lag (30 ms ± 10 %) from the set-point to
//!   the SPA pressure, with a pressure feedback that reads it with 0.3 kPa
//!   noise. A separate vent path (supply cut-off and dump) empties the SPA
//!   with a 50 ms time constant even when the proportional valve is stuck.
//! - **The range sensor**, VCNL4010-like: counts fall off with the square of
//!   the distance, $n = b + a/(d_0 + q)^2$ (q in mm), rounded to 16 bits,
//!   with noise $\sigma = 4 + 0.003\,n$ counts; each sensor's $a$ (±15 %),
//!   $b$ (±20 %) and $d_0$ (±10 %) differ, so each needs its own calibration.
//! - **Faults** on demand ([`ScheduledFault`], e.g. `leak:0@1.0`): a sensor
//!   that stops answering (counts `None`), a stuck valve (ignores its
//!   set-point, keeps the pressure it had), a leaking SPA (drains towards
//!   0 kPa with a 50 ms time constant, so it cannot hold its pressure).
//!
//! **Time.** The mock never sleeps. Its simulated time starts at 0; every
//! [`Rig::read_all`] but the first advances it by [`MockConfig::period_secs`]
//! (holding the last command, as a valve does), then measures. A loop that
//! reads, then commands, once per period therefore sees exactly the plant a
//! real rig would show at that rate, as fast as the CPU allows; a real-time
//! loop simply sleeps between the calls.
//!
//! **Integration.** The bellows are stiff (a fast pole $c/m$ of
//! $10^4$–$10^6$ 1/s, growing with the local stiffness), so the mock uses a
//! linearly implicit (Rosenbrock–Euler) step of 1 ms, which is L-stable for
//! any local stiffness; explicit RK4 would need microsecond steps near the
//! stop. The valve lag is integrated exactly over each step.

use std::fmt;
use std::str::FromStr;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rispa_core::units::{kpa_to_pa, m_to_mm, mm_to_m};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::traits::{PlantTruth, Rig, RigIdentity, RigReading, SpaTruth};

/// Largest raw count of a 16-bit sensor.
pub const COUNTS_MAX: u32 = 65_535;

/// The nominal plant of one SPA, before the spread (SI units).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MockPlant {
    /// Relaxed lumen radius $R_0$ (m).
    pub lumen_radius_m: f64,
    /// Moving mass (kg).
    pub mass_kg: f64,
    /// Effective area turning pressure into force (m²).
    pub area_m2: f64,
    /// Time constant of every region, $c(q)/F'(q)$ (s).
    pub time_constant_secs: f64,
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
    /// Occlusion of the stop the tip cannot pass, $\varepsilon_s$.
    pub stop_occlusion: f64,
    /// Below this occlusion the spring continues linearly (keeps it finite).
    pub stop_limit_occlusion: f64,
    /// Valve set-point → SPA pressure time constant (s).
    pub valve_time_constant_secs: f64,
    /// Vent path (dump) time constant (s).
    pub vent_time_constant_secs: f64,
    /// Time constant of a leak towards 0 kPa, when the leak fault is on (s).
    pub leak_time_constant_secs: f64,
    /// Standard deviation of the valve pressure feedback (Pa).
    pub feedback_noise_pa: f64,
    /// Integration step (s).
    pub step_secs: f64,
}

impl Default for MockPlant {
    /// The documented defaults (see the module docs).
    fn default() -> Self {
        Self {
            lumen_radius_m: 0.025,
            mass_kg: 0.02,
            area_m2: std::f64::consts::PI * 0.005 * 0.005,
            time_constant_secs: 0.6,
            rest_occlusion: 0.46,
            slope_pa: kpa_to_pa(250.0),
            knee_pressure_pa: kpa_to_pa(-10.0),
            // These two put 12 % at −80 kPa and 34 % at −15 kPa (see the module docs).
            soft_slope_pa: kpa_to_pa(39.2),
            stop_strength_pa: kpa_to_pa(1.922),
            stop_occlusion: 0.09,
            stop_limit_occlusion: 0.105,
            valve_time_constant_secs: 0.03,
            vent_time_constant_secs: 0.05,
            leak_time_constant_secs: 0.05,
            feedback_noise_pa: 300.0,
            step_secs: 1e-3,
        }
    }
}

/// The relative (or absolute, for occlusion) spread between SPAs and sensors, each uniform in ±value.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MockSpread {
    /// Relative spread of the slope $S$ (and of the unfolding region with it).
    pub slope: f64,
    /// Absolute spread of the rest occlusion.
    pub rest_occlusion: f64,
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
            slope: 0.03,
            rest_occlusion: 0.005,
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
            slope: 0.0,
            rest_occlusion: 0.0,
            valve_time_constant: 0.0,
            sensor_gain: 0.0,
            sensor_offset: 0.0,
            sensor_distance: 0.0,
        }
    }
}

/// The nominal range sensor, $n = b + a/(d_0 + q)^2$ with q in mm.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MockSensor {
    /// Gain $a$ (counts·mm²).
    pub gain_counts_mm2: f64,
    /// Offset $b$: ambient light and cross-talk through the frame (counts).
    pub offset_counts: f64,
    /// Distance $d_0$ from the sensor to the relaxed bellows tip (mm).
    pub distance_mm: f64,
    /// Constant part of the noise's standard deviation (counts).
    pub noise_counts: f64,
    /// Part of the noise's standard deviation proportional to the reading.
    pub noise_fraction: f64,
}

impl Default for MockSensor {
    fn default() -> Self {
        Self {
            gain_counts_mm2: 3.0e6,
            offset_counts: 1500.0,
            distance_mm: 6.0,
            noise_counts: 4.0,
            noise_fraction: 0.003,
        }
    }
}

/// What can go wrong on a mock channel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FaultKind {
    /// The range sensor stops answering (counts `None`).
    SensorDropout,
    /// The proportional valve ignores its set-point and keeps its pressure.
    StuckValve,
    /// The SPA leaks: its pressure drains towards 0 kPa and cannot be held.
    Leak,
}

impl FaultKind {
    /// Every kind, in the order of this enum.
    pub const ALL: [FaultKind; 3] = [Self::SensorDropout, Self::StuckValve, Self::Leak];

    /// The name used on the command line: `sensor-dropout`, `stuck-valve`, `leak`.
    pub fn name(self) -> &'static str {
        match self {
            Self::SensorDropout => "sensor-dropout",
            Self::StuckValve => "stuck-valve",
            Self::Leak => "leak",
        }
    }
}

impl fmt::Display for FaultKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A fault that switches on at a simulated time and stays on.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ScheduledFault {
    /// What fails.
    pub kind: FaultKind,
    /// Which channel (0-based).
    pub channel: usize,
    /// When, in simulated time since the rig was created (s).
    pub at_secs: f64,
}

impl fmt::Display for ScheduledFault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}@{}", self.kind, self.channel, self.at_secs)
    }
}

impl FromStr for ScheduledFault {
    type Err = Error;

    /// Parses `KIND:CHANNEL@SECS`, e.g. `sensor-dropout:2@3.0`.
    ///
    /// # Errors
    /// [`Error::InvalidSetting`] saying what the form is.
    fn from_str(text: &str) -> Result<Self> {
        let bad = || {
            Error::InvalidSetting {
            what: "fault",
            value: text.to_string(),
            allowed: "KIND:CHANNEL@SECS with KIND one of sensor-dropout, stuck-valve, leak (e.g. leak:0@1.0)",
        }
        };
        let (kind, rest) = text.trim().split_once(':').ok_or_else(bad)?;
        let (channel, at) = rest.split_once('@').ok_or_else(bad)?;
        let kind = FaultKind::ALL
            .into_iter()
            .find(|k| k.name() == kind.trim())
            .ok_or_else(bad)?;
        let channel: usize = channel.trim().parse().map_err(|_| bad())?;
        let at_secs: f64 = at.trim().parse().map_err(|_| bad())?;
        if !(at_secs.is_finite() && at_secs >= 0.0) {
            return Err(bad());
        }
        Ok(Self {
            kind,
            channel,
            at_secs,
        })
    }
}

/// Everything that defines a mock rig.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MockConfig {
    /// Number of channels (SPAs).
    pub n_spas: usize,
    /// Seed of the spread and of the noise.
    pub seed: u64,
    /// Simulated time per read (s): the loop period the rig is driven at.
    pub period_secs: f64,
    /// The nominal plant.
    #[serde(default)]
    pub plant: MockPlant,
    /// The spread between SPAs and between sensors.
    #[serde(default)]
    pub spread: MockSpread,
    /// The nominal range sensor.
    #[serde(default)]
    pub sensor: MockSensor,
    /// Faults to switch on at given times.
    #[serde(default)]
    pub faults: Vec<ScheduledFault>,
}

impl MockConfig {
    /// The paper's ring of `n_spas` SPAs, seeded, driven at 20 Hz.
    pub fn paper(n_spas: usize, seed: u64) -> Self {
        Self {
            n_spas,
            seed,
            period_secs: 0.05,
            plant: MockPlant::default(),
            spread: MockSpread::default(),
            sensor: MockSensor::default(),
            faults: Vec::new(),
        }
    }

    /// Checks every value.
    ///
    /// # Errors
    /// [`Error::InvalidSetting`] naming the first bad value.
    pub fn validate(&self) -> Result<()> {
        let bad = |what: &'static str, value: f64, allowed: &'static str| {
            Err(Error::InvalidSetting {
                what,
                value: value.to_string(),
                allowed,
            })
        };
        if self.n_spas == 0 || self.n_spas > 1000 {
            return bad("mock n_spas", self.n_spas as f64, "1 to 1000 channels");
        }
        if !(self.period_secs.is_finite() && self.period_secs > 0.0 && self.period_secs <= 10.0) {
            return bad(
                "mock period_secs",
                self.period_secs,
                "a period in (0, 10] s",
            );
        }
        let p = &self.plant;
        let positive = [
            ("mock plant lumen_radius_m", p.lumen_radius_m),
            ("mock plant mass_kg", p.mass_kg),
            ("mock plant area_m2", p.area_m2),
            ("mock plant time_constant_secs", p.time_constant_secs),
            ("mock plant slope_pa", p.slope_pa),
            ("mock plant soft_slope_pa", p.soft_slope_pa),
            (
                "mock plant valve_time_constant_secs",
                p.valve_time_constant_secs,
            ),
            (
                "mock plant vent_time_constant_secs",
                p.vent_time_constant_secs,
            ),
            (
                "mock plant leak_time_constant_secs",
                p.leak_time_constant_secs,
            ),
            ("mock plant step_secs", p.step_secs),
            ("mock sensor gain_counts_mm2", self.sensor.gain_counts_mm2),
            ("mock sensor distance_mm", self.sensor.distance_mm),
        ];
        for (what, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return bad(what, value, "a positive finite value");
            }
        }
        let non_negative = [
            ("mock plant stop_strength_pa", p.stop_strength_pa),
            ("mock plant feedback_noise_pa", p.feedback_noise_pa),
            ("mock sensor offset_counts", self.sensor.offset_counts),
            ("mock sensor noise_counts", self.sensor.noise_counts),
            ("mock sensor noise_fraction", self.sensor.noise_fraction),
        ];
        for (what, value) in non_negative {
            if !(value.is_finite() && value >= 0.0) {
                return bad(what, value, "a finite value ≥ 0");
            }
        }
        if p.step_secs > self.period_secs {
            return bad("mock plant step_secs", p.step_secs, "at most the period");
        }
        if !(p.stop_occlusion < p.stop_limit_occlusion
            && p.stop_limit_occlusion < p.rest_occlusion + p.knee_pressure_pa / p.slope_pa)
        {
            return bad(
                "mock plant stop_limit_occlusion",
                p.stop_limit_occlusion,
                "between stop_occlusion and the occlusion at the knee",
            );
        }
        let s = &self.spread;
        for (what, value, max) in [
            ("mock spread slope", s.slope, 0.5),
            ("mock spread rest_occlusion", s.rest_occlusion, 0.05),
            (
                "mock spread valve_time_constant",
                s.valve_time_constant,
                0.5,
            ),
            ("mock spread sensor_gain", s.sensor_gain, 0.5),
            ("mock spread sensor_offset", s.sensor_offset, 0.5),
            ("mock spread sensor_distance", s.sensor_distance, 0.5),
        ] {
            if !(value.is_finite() && (0.0..=max).contains(&value)) {
                return bad(
                    what,
                    value,
                    "a spread from 0 to its limit (0.5, or 0.05 for rest_occlusion)",
                );
            }
        }
        for fault in &self.faults {
            if fault.channel >= self.n_spas {
                return Err(Error::InvalidSetting {
                    what: "fault channel",
                    value: fault.to_string(),
                    allowed: "a channel of the rig (0 … n_spas − 1)",
                });
            }
        }
        Ok(())
    }
}

/// The static spring of one SPA: pressure that holds each occlusion, and its slope.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpaSpring {
    rest_occlusion: f64,
    slope_pa: f64,
    knee_pressure_pa: f64,
    knee_occlusion: f64,
    soft_slope_pa: f64,
    stop_strength_pa: f64,
    stop_occlusion: f64,
    stop_limit_occlusion: f64,
}

impl SpaSpring {
    fn new(plant: &MockPlant, slope_factor: f64, rest_shift: f64) -> Self {
        let slope_pa = plant.slope_pa * slope_factor;
        let rest_occlusion = plant.rest_occlusion + rest_shift;
        Self {
            rest_occlusion,
            slope_pa,
            knee_pressure_pa: plant.knee_pressure_pa,
            knee_occlusion: rest_occlusion + plant.knee_pressure_pa / slope_pa,
            soft_slope_pa: plant.soft_slope_pa * slope_factor,
            stop_strength_pa: plant.stop_strength_pa * slope_factor,
            stop_occlusion: plant.stop_occlusion,
            stop_limit_occlusion: plant.stop_limit_occlusion,
        }
    }

    /// The unfolding region's pressure at `occlusion` (for occlusion ≥ the stop limit).
    fn soft(&self, occlusion: f64) -> f64 {
        self.knee_pressure_pa
            - self.soft_slope_pa * (self.knee_occlusion - occlusion)
            - self.stop_strength_pa
                * (1.0 / (occlusion - self.stop_occlusion)
                    - 1.0 / (self.knee_occlusion - self.stop_occlusion))
    }

    fn soft_slope(&self, occlusion: f64) -> f64 {
        self.soft_slope_pa + self.stop_strength_pa / (occlusion - self.stop_occlusion).powi(2)
    }

    /// The gauge pressure that holds `occlusion` at rest (Pa).
    pub fn pressure_pa(&self, occlusion: f64) -> f64 {
        if occlusion >= self.knee_occlusion {
            (occlusion - self.rest_occlusion) * self.slope_pa
        } else if occlusion >= self.stop_limit_occlusion {
            self.soft(occlusion)
        } else {
            let limit = self.stop_limit_occlusion;
            self.soft(limit) + self.soft_slope(limit) * (occlusion - limit)
        }
    }

    /// $dp/d\varepsilon$ at `occlusion` (Pa per unit occlusion); always positive.
    pub fn slope_pa(&self, occlusion: f64) -> f64 {
        if occlusion >= self.knee_occlusion {
            self.slope_pa
        } else {
            self.soft_slope(occlusion.max(self.stop_limit_occlusion))
        }
    }

    /// The occlusion held at rest by `pressure_pa` (the inverse of [`SpaSpring::pressure_pa`]).
    pub fn occlusion(&self, pressure_pa: f64) -> f64 {
        if pressure_pa >= self.knee_pressure_pa {
            return self.rest_occlusion + pressure_pa / self.slope_pa;
        }
        // Bisection: the map is continuous and strictly increasing.
        let (mut lo, mut hi) = (-1.0, self.knee_occlusion);
        while self.pressure_pa(lo) > pressure_pa {
            lo -= 1.0;
        }
        for _ in 0..100 {
            let mid = 0.5 * (lo + hi);
            if self.pressure_pa(mid) < pressure_pa {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    }
}

/// One sensor's response, $n = b + a/(d_0 + q)^2$.
#[derive(Debug, Clone, Copy, PartialEq)]
struct SensorResponse {
    gain_counts_mm2: f64,
    offset_counts: f64,
    distance_mm: f64,
}

impl SensorResponse {
    fn counts(&self, displacement_m: f64) -> f64 {
        let d_mm = (self.distance_mm + m_to_mm(displacement_m)).max(0.1);
        self.offset_counts + self.gain_counts_mm2 / (d_mm * d_mm)
    }
}

/// The state of one simulated channel.
#[derive(Debug, Clone)]
struct Channel {
    spring: SpaSpring,
    sensor: SensorResponse,
    valve_time_constant_secs: f64,
    displacement_m: f64,
    velocity_m_per_s: f64,
    pressure_pa: f64,
    set_point_pa: f64,
    stuck_at_pa: Option<f64>,
    leaking: bool,
    dropout: bool,
}

/// A simulated rig; see the [module documentation](self).
///
/// # Examples
/// ```
/// use rispa_hw::mock::{MockConfig, MockRig};
/// use rispa_hw::Rig;
///
/// let mut rig = MockRig::new(MockConfig::paper(5, 7))?;
/// rig.command_all(&[80e3; 5])?;
/// for _ in 0..100 {
///     rig.read_all()?; // 5 simulated seconds at 20 Hz, in microseconds of CPU
/// }
/// let truth = rig.truth().unwrap();
/// assert!((truth.spas[0].occlusion - 0.78).abs() < 0.03);
/// # Ok::<(), rispa_hw::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct MockRig {
    config: MockConfig,
    channels: Vec<Channel>,
    time_secs: f64,
    reads: u64,
    venting: bool,
    /// Which scheduled faults are already on.
    fired: Vec<bool>,
    noise: ChaCha8Rng,
}

/// A uniform number in ±1.
fn unit(rng: &mut ChaCha8Rng) -> f64 {
    rng.random_range(-1.0..=1.0)
}

/// A standard normal number (Box–Muller).
fn normal(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = rng.random_range(f64::EPSILON..1.0);
    let u2: f64 = rng.random_range(0.0..1.0);
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

impl MockRig {
    /// Builds the rig: draws the spread from the seed, starts vented and at rest (0 kPa).
    ///
    /// # Errors
    /// [`Error::InvalidSetting`] for an invalid configuration.
    pub fn new(config: MockConfig) -> Result<Self> {
        config.validate()?;
        let mut spread_rng = ChaCha8Rng::seed_from_u64(config.seed);
        let s = &config.spread;
        let channels = (0..config.n_spas)
            .map(|_| {
                let spring = SpaSpring::new(
                    &config.plant,
                    1.0 + s.slope * unit(&mut spread_rng),
                    s.rest_occlusion * unit(&mut spread_rng),
                );
                let valve_time_constant_secs = config.plant.valve_time_constant_secs
                    * (1.0 + s.valve_time_constant * unit(&mut spread_rng));
                let sensor = SensorResponse {
                    gain_counts_mm2: config.sensor.gain_counts_mm2
                        * (1.0 + s.sensor_gain * unit(&mut spread_rng)),
                    offset_counts: config.sensor.offset_counts
                        * (1.0 + s.sensor_offset * unit(&mut spread_rng)),
                    distance_mm: config.sensor.distance_mm
                        * (1.0 + s.sensor_distance * unit(&mut spread_rng)),
                };
                let occlusion = spring.occlusion(0.0);
                Channel {
                    spring,
                    sensor,
                    valve_time_constant_secs,
                    displacement_m: occlusion * config.plant.lumen_radius_m,
                    velocity_m_per_s: 0.0,
                    pressure_pa: 0.0,
                    set_point_pa: 0.0,
                    stuck_at_pa: None,
                    leaking: false,
                    dropout: false,
                }
            })
            .collect();
        let noise = ChaCha8Rng::seed_from_u64(config.seed ^ 0x9E37_79B9_7F4A_7C15);
        let fired = vec![false; config.faults.len()];
        Ok(Self {
            config,
            channels,
            time_secs: 0.0,
            reads: 0,
            venting: true,
            fired,
            noise,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &MockConfig {
        &self.config
    }

    /// Simulated time since the rig was created (s).
    pub fn time_secs(&self) -> f64 {
        self.time_secs
    }

    /// The static spring of `channel` (its true pressure ↔ occlusion map), if there is one.
    pub fn spring(&self, channel: usize) -> Option<&SpaSpring> {
        self.channels.get(channel).map(|c| &c.spring)
    }

    /// The occlusion `channel` settles at under a constant `pressure_pa` (its true static map).
    pub fn static_occlusion(&self, channel: usize, pressure_pa: f64) -> Option<f64> {
        self.spring(channel).map(|s| s.occlusion(pressure_pa))
    }

    /// The noise-free counts of `channel`'s sensor at `occlusion`.
    pub fn ideal_counts(&self, channel: usize, occlusion: f64) -> Option<f64> {
        self.channels.get(channel).map(|c| {
            c.sensor
                .counts(occlusion * self.config.plant.lumen_radius_m)
        })
    }

    /// Schedules a fault (at once if its time has passed).
    ///
    /// # Errors
    /// [`Error::InvalidSetting`] for a channel the rig does not have or a bad time.
    pub fn schedule_fault(&mut self, fault: ScheduledFault) -> Result<()> {
        if fault.channel >= self.channels.len() || !(fault.at_secs >= 0.0) {
            return Err(Error::InvalidSetting {
                what: "fault",
                value: fault.to_string(),
                allowed: "a channel of the rig and a time ≥ 0 s",
            });
        }
        self.config.faults.push(fault);
        self.fired.push(false);
        self.fire_faults();
        Ok(())
    }

    /// Switches on every scheduled fault whose time has come.
    fn fire_faults(&mut self) {
        for (k, fault) in self.config.faults.iter().enumerate() {
            if self.fired[k] || self.time_secs + 1e-12 < fault.at_secs {
                continue;
            }
            self.fired[k] = true;
            let channel = &mut self.channels[fault.channel];
            match fault.kind {
                FaultKind::SensorDropout => channel.dropout = true,
                FaultKind::StuckValve => channel.stuck_at_pa = Some(channel.pressure_pa),
                FaultKind::Leak => channel.leaking = true,
            }
            log::warn!(
                "mock rig: fault {} on channel {} at {:.3} s",
                fault.kind,
                fault.channel,
                self.time_secs
            );
        }
    }

    /// Advances the simulation by `dt_secs` with the current set-points held.
    pub fn advance(&mut self, dt_secs: f64) {
        if !(dt_secs > 0.0) {
            return;
        }
        let step = self.config.plant.step_secs;
        let steps = (dt_secs / step).ceil().max(1.0) as usize;
        let h = dt_secs / steps as f64;
        for _ in 0..steps {
            self.fire_faults();
            let plant = &self.config.plant;
            for channel in &mut self.channels {
                step_valve(channel, plant, self.venting, h);
                step_plant(channel, plant, h);
            }
            self.time_secs += h;
        }
    }

    /// One noisy reading of `channel`'s valve pressure feedback (Pa), as
    /// [`Rig::read_all`] gives it, without advancing time; `None` for a
    /// channel the rig does not have. The register-level simulator
    /// ([`crate::sim_bus`]) reads its analog inputs through this.
    pub fn measure_pressure_pa(&mut self, channel: usize) -> Option<f64> {
        let noise_pa = self.config.plant.feedback_noise_pa;
        let pressure_pa = self.channels.get(channel)?.pressure_pa;
        Some(pressure_pa + noise_pa * normal(&mut self.noise))
    }

    /// One noisy reading of `channel`'s range sensor (raw counts), as
    /// [`Rig::read_all`] gives it, without advancing time: `Some(None)` while
    /// the sensor has dropped out, `None` for a channel the rig does not have.
    pub fn measure_counts(&mut self, channel: usize) -> Option<Option<u32>> {
        let (noise_counts, noise_fraction) = (
            self.config.sensor.noise_counts,
            self.config.sensor.noise_fraction,
        );
        let c = self.channels.get(channel)?;
        let ideal = c.sensor.counts(c.displacement_m.max(0.0));
        let dropout = c.dropout;
        let sigma = noise_counts + noise_fraction * ideal;
        let noisy = ideal + sigma * normal(&mut self.noise);
        Some(if dropout {
            None
        } else {
            Some(noisy.round().clamp(0.0, f64::from(COUNTS_MAX)) as u32)
        })
    }

    fn measure(&mut self) -> RigReading {
        let n = self.channels.len();
        let mut reading = RigReading {
            pressure_pa: Vec::with_capacity(n),
            counts: Vec::with_capacity(n),
        };
        for k in 0..n {
            // k < n: both are Some.
            reading
                .pressure_pa
                .push(self.measure_pressure_pa(k).unwrap_or_default());
            reading.counts.push(self.measure_counts(k).flatten());
        }
        reading
    }
}

/// The valve over one step: exact first-order lag to its target, with the leak and the vent path.
fn step_valve(channel: &mut Channel, plant: &MockPlant, venting: bool, h: f64) {
    let mut rate = 0.0; // 1/s
    let mut drive = 0.0; // Pa/s
    if venting {
        rate += 1.0 / plant.vent_time_constant_secs;
    } else {
        let target = channel.stuck_at_pa.unwrap_or(channel.set_point_pa);
        rate += 1.0 / channel.valve_time_constant_secs;
        drive += target / channel.valve_time_constant_secs;
    }
    if channel.leaking {
        rate += 1.0 / plant.leak_time_constant_secs;
    }
    let equilibrium = drive / rate;
    channel.pressure_pa = equilibrium + (channel.pressure_pa - equilibrium) * (-rate * h).exp();
}

/// The bellows over one linearly implicit Euler step.
fn step_plant(channel: &mut Channel, plant: &MockPlant, h: f64) {
    let r0 = plant.lumen_radius_m;
    let (m, g) = (plant.mass_kg, plant.area_m2);
    let occlusion = channel.displacement_m / r0;
    let stiffness_n_per_m = g * channel.spring.slope_pa(occlusion) / r0;
    let damping_n_s_per_m = plant.time_constant_secs * stiffness_n_per_m;
    let spring_n = g * channel.spring.pressure_pa(occlusion);
    let (q, v) = (channel.displacement_m, channel.velocity_m_per_s);
    let f1 = v;
    let f2 = (g * channel.pressure_pa - spring_n - damping_n_s_per_m * v) / m;
    // (I − hJ)⁻¹ f with J = [[0, 1], [−k/m, −c/m]].
    let (a, b) = (stiffness_n_per_m / m, damping_n_s_per_m / m);
    let det = 1.0 + h * b + h * h * a;
    let dq = h * ((1.0 + h * b) * f1 + h * f2) / det;
    let dv = h * (-h * a * f1 + f2) / det;
    channel.displacement_m = q + dq;
    channel.velocity_m_per_s = v + dv;
}

impl Rig for MockRig {
    fn n_channels(&self) -> usize {
        self.channels.len()
    }

    /// Sets the set-points; they act from now until the next command.
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] for a vector of another length (nothing changes).
    fn command_all(&mut self, pressures_pa: &[f64]) -> Result<()> {
        if pressures_pa.len() != self.channels.len() {
            return Err(Error::DimensionMismatch {
                what: "pressure command (one per channel)",
                expected: self.channels.len(),
                got: pressures_pa.len(),
            });
        }
        for (channel, &p) in self.channels.iter_mut().zip(pressures_pa) {
            channel.set_point_pa = p;
        }
        self.venting = false;
        Ok(())
    }

    /// Advances one period (except on the first read), then measures.
    fn read_all(&mut self) -> Result<RigReading> {
        if self.reads > 0 {
            self.advance(self.config.period_secs);
        }
        self.reads += 1;
        Ok(self.measure())
    }

    /// Opens the vent path of every channel (works on a stuck valve too) and zeroes the set-points.
    fn vent_all(&mut self) -> Result<()> {
        for channel in &mut self.channels {
            channel.set_point_pa = 0.0;
        }
        self.venting = true;
        Ok(())
    }

    /// Kind `mock`, name `mock`, instance `seed=S`.
    fn identity(&self) -> RigIdentity {
        RigIdentity {
            kind: "mock".into(),
            name: "mock".into(),
            n_channels: self.channels.len(),
            instance: format!("seed={}", self.config.seed),
        }
    }

    fn simulated(&self) -> bool {
        true
    }

    fn truth(&self) -> Option<PlantTruth> {
        let r0 = self.config.plant.lumen_radius_m;
        Some(PlantTruth {
            time_secs: self.time_secs,
            spas: self
                .channels
                .iter()
                .map(|c| SpaTruth {
                    displacement_m: c.displacement_m,
                    velocity_m_per_s: c.velocity_m_per_s,
                    occlusion: c.displacement_m / r0,
                    pressure_pa: c.pressure_pa,
                })
                .collect(),
        })
    }
}

/// The nominal sensor's occlusion for `counts` (no per-sensor calibration): the
/// inverse of [`MockSensor`]'s default response. A stand-in for uncalibrated runs.
pub fn nominal_occlusion(counts: f64, lumen_radius_m: f64) -> f64 {
    let s = MockSensor::default();
    let over = (counts - s.offset_counts).max(1.0);
    mm_to_m((s.gain_counts_mm2 / over).sqrt() - s.distance_mm) / lumen_radius_m
}

#[cfg(test)]
mod tests {
    use super::*;

    fn settle(rig: &mut MockRig, pressure_pa: f64, secs: f64) -> PlantTruth {
        let n = rig.n_channels();
        let ticks = (secs / rig.config.period_secs).round() as usize;
        for _ in 0..ticks {
            rig.read_all().unwrap();
            rig.command_all(&vec![pressure_pa; n]).unwrap();
        }
        rig.read_all().unwrap();
        rig.truth().unwrap()
    }

    #[test]
    fn nominal_static_map_has_the_papers_points() {
        let spring = SpaSpring::new(&MockPlant::default(), 1.0, 0.0);
        let eps = |kpa_value: f64| spring.occlusion(kpa_to_pa(kpa_value));
        assert!((eps(-80.0) - 0.12).abs() < 0.005, "{}", eps(-80.0));
        assert!((eps(80.0) - 0.78).abs() < 1e-9);
        assert!((eps(140.0) - 1.02).abs() < 1e-9);
        // The linear model holds 40 % at −15 kPa; the unfolding bellows only reach ~34 %.
        assert!((eps(-15.0) - 0.34).abs() < 0.005, "{}", eps(-15.0));
        assert!((eps(-10.0) - 0.42).abs() < 1e-9);
        // More vacuum barely retracts further.
        assert!(eps(-80.0) - eps(-120.0) < 0.015);
        // Monotone and continuous across the knee and the stop limit.
        let mut last = f64::NEG_INFINITY;
        for k in 0..=400 {
            let p = kpa_to_pa(-120.0 + k as f64);
            let e = spring.occlusion(p);
            assert!(e > last, "not increasing at {p}");
            assert!((spring.pressure_pa(e) - p).abs() < 1e-3, "inverse at {p}");
            last = e;
        }
    }

    #[test]
    fn the_plant_settles_on_its_static_map_within_the_time_constant() {
        let mut rig = MockRig::new(MockConfig::paper(5, 3)).unwrap();
        let truth = settle(&mut rig, 60e3, 6.0);
        for (i, spa) in truth.spas.iter().enumerate() {
            let expected = rig.static_occlusion(i, 60e3).unwrap();
            assert!((spa.occlusion - expected).abs() < 1e-3, "SPA {i}");
            assert!((spa.pressure_pa - 60e3).abs() < 1.0);
        }
        let truth = settle(&mut rig, -80e3, 6.0);
        for (i, spa) in truth.spas.iter().enumerate() {
            assert!(
                (spa.occlusion - 0.12).abs() < 0.015,
                "SPA {i}: {}",
                spa.occlusion
            );
        }
    }

    #[test]
    fn spread_is_seeded_and_a_few_percent() {
        let a = MockRig::new(MockConfig::paper(5, 11)).unwrap();
        let b = MockRig::new(MockConfig::paper(5, 11)).unwrap();
        let c = MockRig::new(MockConfig::paper(5, 12)).unwrap();
        let at = |rig: &MockRig, p: f64| -> Vec<f64> {
            (0..5)
                .map(|i| rig.static_occlusion(i, p).unwrap())
                .collect()
        };
        assert_eq!(at(&a, 140e3), at(&b, 140e3));
        assert_ne!(at(&a, 140e3), at(&c, 140e3));
        for rig in [&a, &c] {
            let full = at(rig, 140e3);
            let spread = full.iter().cloned().fold(f64::MIN, f64::max)
                - full.iter().cloned().fold(f64::MAX, f64::min);
            assert!(spread > 0.003 && spread < 0.08, "{spread}");
            for (i, e) in at(rig, 80e3).iter().enumerate() {
                assert!((e - 0.78).abs() < 0.02, "SPA {i} at 80 kPa: {e}");
            }
        }
    }

    #[test]
    fn counts_fall_monotonically_with_occlusion_and_differ_between_sensors() {
        let rig = MockRig::new(MockConfig::paper(5, 5)).unwrap();
        for i in 0..5 {
            let mut last = f64::INFINITY;
            for k in 0..=100 {
                let counts = rig.ideal_counts(i, 0.1 + 0.009 * k as f64).unwrap();
                assert!(counts < last);
                assert!(counts < f64::from(COUNTS_MAX));
                last = counts;
            }
            // Nonlinear: the first tenth of occlusion spans far more counts than the last.
            let low = rig.ideal_counts(i, 0.1).unwrap() - rig.ideal_counts(i, 0.2).unwrap();
            let high = rig.ideal_counts(i, 0.9).unwrap() - rig.ideal_counts(i, 1.0).unwrap();
            assert!(low > 5.0 * high, "{low} vs {high}");
        }
        assert_ne!(rig.ideal_counts(0, 0.5), rig.ideal_counts(1, 0.5));
    }

    #[test]
    fn noise_is_seeded() {
        let read = |seed| {
            let mut rig = MockRig::new(MockConfig::paper(5, seed)).unwrap();
            rig.read_all().unwrap()
        };
        assert_eq!(read(1), read(1));
        assert_ne!(read(1), read(2));
    }

    #[test]
    fn valve_lags_by_its_time_constant() {
        let mut config = MockConfig::paper(1, 0);
        config.spread = MockSpread::none();
        config.plant.feedback_noise_pa = 0.0;
        let mut rig = MockRig::new(config).unwrap();
        rig.read_all().unwrap();
        rig.command_all(&[100e3]).unwrap();
        rig.advance(0.03);
        let p = rig.truth().unwrap().spas[0].pressure_pa;
        assert!((p - 100e3 * (1.0 - (-1.0f64).exp())).abs() < 50.0, "{p}");
    }

    #[test]
    fn faults_act_on_schedule() {
        let mut config = MockConfig::paper(3, 0);
        config.faults = vec![
            "sensor-dropout:0@1.0".parse().unwrap(),
            "stuck-valve:1@1.0".parse().unwrap(),
            "leak:2@1.0".parse().unwrap(),
        ];
        let mut rig = MockRig::new(config).unwrap();
        let first = rig.read_all().unwrap();
        assert!(first.counts[0].is_some());
        rig.command_all(&[50e3; 3]).unwrap();
        for _ in 0..30 {
            rig.read_all().unwrap();
        }
        rig.command_all(&[100e3; 3]).unwrap();
        for _ in 0..20 {
            rig.read_all().unwrap();
        }
        let reading = rig.read_all().unwrap();
        assert_eq!(reading.counts[0], None);
        assert!(reading.counts[1].is_some());
        let truth = rig.truth().unwrap();
        assert!(
            (truth.spas[1].pressure_pa - 50e3).abs() < 1e3,
            "stuck valve follows"
        );
        // Leak: 100 kPa · τ_leak / (τ_valve + τ_leak) at most.
        assert!(
            truth.spas[2].pressure_pa < 70e3,
            "{}",
            truth.spas[2].pressure_pa
        );
        // The vent path empties even the stuck valve.
        rig.vent_all().unwrap();
        for _ in 0..10 {
            rig.read_all().unwrap();
        }
        for spa in rig.truth().unwrap().spas {
            assert!(spa.pressure_pa.abs() < 1e3);
        }
    }

    #[test]
    fn fault_specs_parse_and_reject() {
        let f: ScheduledFault = "stuck-valve:1@2.5".parse().unwrap();
        assert_eq!(
            f,
            ScheduledFault {
                kind: FaultKind::StuckValve,
                channel: 1,
                at_secs: 2.5
            }
        );
        for bad in [
            "",
            "leak",
            "leak:1",
            "melt:1@2",
            "leak:x@1",
            "leak:1@-1",
            "leak:1@nan",
        ] {
            let err = bad.parse::<ScheduledFault>().unwrap_err();
            assert!(err.to_string().contains("KIND:CHANNEL@SECS"), "{err}");
        }
        let mut config = MockConfig::paper(2, 0);
        config.faults = vec!["leak:5@1".parse().unwrap()];
        assert!(MockRig::new(config).is_err());
    }

    #[test]
    fn reads_advance_one_period_except_the_first() {
        let mut rig = MockRig::new(MockConfig::paper(2, 0)).unwrap();
        rig.read_all().unwrap();
        assert_eq!(rig.time_secs(), 0.0);
        rig.read_all().unwrap();
        rig.read_all().unwrap();
        assert!((rig.time_secs() - 0.1).abs() < 1e-12);
        assert!(rig.simulated());
        assert_eq!(rig.identity().instance, "seed=0");
    }
}
