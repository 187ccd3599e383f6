//! [`MockRig`]: a seeded simulation of a RiSPA ring on its valves and range sensors.
//!
//! It is a plant, not a stub, and a configurable *twin* of a bench: every
//! property below is a key of [`TwinConfig`] (the `--rig-config twin.toml` of
//! `--rig mock`; `rispa rig template mock` prints them all with their
//! defaults and sources). Per channel (SPA) it simulates:
//!
//! - **The bellows** as a mass-spring-damper, $m\ddot q + c(q)\dot q + F(q) = g\,p_h$,
//!   whose spring is *nonlinear* (`[spring]`): above the knee (−10 kPa) it is
//!   the linear static map of `rispa-core`, $\varepsilon(p) = \varepsilon_{rest} + p/S$
//!   ($S$ = 250 kPa per unit occlusion); below it the bellows unfold
//!   (the paper's −80 … −10 kPa region): the spring is first softer
//!   ($S_{soft}$), then stiffens without bound as the tip nears its stop, so
//!   that −80 kPa gives about 12 % occlusion and more vacuum cannot retract it
//!   further. In pressure terms, with $\varepsilon_k$ the occlusion at the knee,
//!   $$P(\varepsilon) = p_k - S_{soft}(\varepsilon_k - \varepsilon) - c_b\left(\frac{1}{\varepsilon - \varepsilon_s} - \frac{1}{\varepsilon_k - \varepsilon_s}\right)\quad(\varepsilon < \varepsilon_k).$$
//!   Past `contact_occlusion` (the centre) the tip presses on the centre: a
//!   stiff contact spring, so 140 kPa holds at most 100.2 %, not past the centre.
//!   The spring force is $F(q) = \kappa\,g_0\,P(q/R_0 - s)$ with $\kappa$ the
//!   stiffness factor, $g_0$ the nominal area and $s$ the slow shifts below;
//!   the pressure acts on the SPA's own area $g$, so the SPA holds
//!   $\varepsilon$ at $p = (\kappa g_0/g)\,P(\varepsilon)$. The defaults put 40 %
//!   occlusion at −10.8 kPa where the linear model says −15 kPa, which only
//!   reaches 34 %: replaying the linear model's pressures open loop misses
//!   40 % by about 6 % (these constants were chosen so, to resemble the paper's 7 %).
//!   Damping is proportional to the local stiffness, $c(q) = \tau\,F'(q)$, so
//!   every region settles with the same time constant $\tau$ = 0.6 s: the real
//!   ring was faster than the model's 0.9 s ("the estimated viscosity is high").
//! - **Hysteresis, creep, drift** (`[spring]`, `[drift]`): the bellows see
//!   the pressure through a play of `hysteresis_pa` ($p_h$ lags $p$ by up to
//!   half of it, so rising and falling staircases differ); a fraction
//!   `creep_fraction` of the deflection comes with a slow time constant;
//!   the rest position drifts (an Ornstein–Uhlenbeck process).
//! - **Repeat-to-repeat variation** (`[repeat]`): each time the rig leaves a
//!   vent (a new repeat, a calibration) the bellows refold differently: the
//!   rest occlusion and the knee shift by seeded normal amounts. The knee's
//!   shift matters only in the unfolding region, so low occlusions scatter
//!   far more over repeats than high ones, as the paper's (8 % at 40 %,
//!   1.7 % at 80 %).
//! - **Fabrication spread** (`[spread]`, seeded): each SPA's stiffness,
//!   area, rest occlusion and time constant differ (uniform, ±), so the SPAs
//!   differ by several per cent of occlusion over the staircase (the paper:
//!   8 %); `[[spa_override]]` sets one SPA's own factors.
//! - **The valve** (`[valve]`): a first-order lag (30 ms ± 10 %) from the
//!   set-point to the SPA pressure with a slew limit, and a pressure feedback
//!   that reads it with 0.5 kPa noise (the paper's sensors' error). A separate
//!   vent path (supply cut-off and dump) empties the SPA with a 50 ms time
//!   constant even when the proportional valve is stuck.
//! - **The range sensor** (`[sensor]`, `[[sensor_override]]`), VCNL4010-like:
//!   counts fall off with a power of the distance, $n = b + a/(d_0 + q)^e$
//!   (q in mm, $e$ = 2 by default), rounded to 16 bits, with noise
//!   $\sigma = 4 + 0.003\,n$ counts and optional spikes; each sensor's $a$
//!   (±15 %), $b$ (±20 %) and $d_0$ (±10 %) differ, so each needs its own calibration.
//! - **The reference** (`[reference]`): the calibration's independent
//!   measurement of the tips ([`Rig::reference_occlusion`]), a tracker with
//!   noise, as the paper's electromagnetic one.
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
use std::path::Path;
use std::str::FromStr;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rispa_core::units::{m_to_mm, mm_to_m};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::traits::{PlantTruth, Rig, RigIdentity, RigReading, SpaTruth};
pub use crate::twin::{
    twin_template, MockDrift, MockPlant, MockReference, MockRepeat, MockSensor, MockSpread,
    MockSpring, MockValve, SensorOverride, SpaOverride, TwinConfig,
};

/// Largest raw count of a 16-bit sensor.
pub const COUNTS_MAX: u32 = 65_535;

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
        let channel: usize = channel.trim().parse().map_err(|_| Error::InvalidSetting {
            what: "fault channel",
            value: format!("{} (in {text})", channel.trim()),
            allowed: "a channel index 0, 1, 2, … (a whole number)",
        })?;
        let at_secs = at
            .trim()
            .parse::<f64>()
            .ok()
            .filter(|t| t.is_finite() && *t >= 0.0)
            .ok_or_else(|| Error::InvalidSetting {
                what: "fault time",
                value: format!("{} s (in {text})", at.trim()),
                allowed:
                    "a finite number of seconds ≥ 0 of simulated time, rests and settling included",
            })?;
        Ok(Self {
            kind,
            channel,
            at_secs,
        })
    }
}

/// Everything that defines a mock rig: its size, seed and rate, the twin, the faults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MockConfig {
    /// Number of channels (SPAs).
    pub n_spas: usize,
    /// Seed of the spread, the repeat variation, the drift and the noise.
    pub seed: u64,
    /// Simulated time per read (s): the loop period the rig is driven at.
    pub period_secs: f64,
    /// The plant, valves, sensors and reference (the twin TOML).
    #[serde(default)]
    pub twin: TwinConfig,
    /// Faults to switch on at given times.
    #[serde(default)]
    pub faults: Vec<ScheduledFault>,
}

/// Least vented rest (s) after which the bellows refold (a new draw of [`MockRepeat`]).
pub const REFOLD_REST_SECS: f64 = 0.5;

impl MockConfig {
    /// The paper's ring of `n_spas` SPAs with the default twin, seeded, driven at 20 Hz.
    pub fn paper(n_spas: usize, seed: u64) -> Self {
        Self {
            n_spas,
            seed,
            period_secs: 0.05,
            twin: TwinConfig::default(),
            faults: Vec::new(),
        }
    }

    /// This configuration with `twin` in place of its twin.
    pub fn with_twin(mut self, twin: TwinConfig) -> Self {
        self.twin = twin;
        self
    }

    /// This configuration with the twin read from a TOML file.
    ///
    /// # Errors
    /// As [`TwinConfig::from_toml_file`], and an override index the rig does not have.
    pub fn load_twin(self, path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let twin = TwinConfig::from_toml_file(path)?;
        twin.validate(Some(self.n_spas)).map_err(|e| match e {
            Error::Twin { message } => Error::Twin {
                message: format!("{}: {message}", path.display()),
            },
            other => other,
        })?;
        Ok(self.with_twin(twin))
    }

    /// Checks every value.
    ///
    /// # Errors
    /// [`Error::InvalidSetting`] for the count, period or a fault channel,
    /// [`Error::Twin`] for the twin, each naming the first bad value.
    pub fn validate(&self) -> Result<()> {
        let bad = |what: &'static str, value: f64, allowed: &'static str| {
            Err(Error::InvalidSetting {
                what,
                value: value.to_string(),
                allowed,
            })
        };
        if self.n_spas == 0 || self.n_spas > 1000 {
            return bad(
                "`spas`",
                self.n_spas as f64,
                "1 to 1000 channels on the mock rig",
            );
        }
        if !(self.period_secs.is_finite() && self.period_secs > 0.0 && self.period_secs <= 10.0) {
            return bad(
                "mock period_secs",
                self.period_secs,
                "a period in (0, 10] s",
            );
        }
        self.twin.validate(Some(self.n_spas))?;
        if self.twin.plant.step_secs > self.period_secs {
            return bad(
                "mock plant step_secs",
                self.twin.plant.step_secs,
                "at most the period",
            );
        }
        for fault in &self.faults {
            if fault.channel >= self.n_spas {
                return Err(Error::InvalidSetting {
                    what: "fault channel",
                    value: fault.to_string(),
                    allowed: "a channel of the rig, below `spas`",
                });
            }
        }
        Ok(())
    }
}

/// The static spring of one SPA in pressure terms: the pressure that holds each occlusion, and its slope.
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
    contact_occlusion: f64,
    contact_slope_pa: f64,
}

impl SpaSpring {
    /// `spring` scaled by `factor` (pressure per occlusion), its rest moved by
    /// `rest_shift` and its knee by `knee_shift_pa` (nominal Pa).
    fn new(spring: &MockSpring, factor: f64, rest_shift: f64, knee_shift_pa: f64) -> Self {
        let slope_pa = spring.slope_pa * factor;
        let rest_occlusion = spring.rest_occlusion + rest_shift;
        let knee_pressure_pa = (spring.knee_pressure_pa + knee_shift_pa) * factor;
        Self {
            rest_occlusion,
            slope_pa,
            knee_pressure_pa,
            knee_occlusion: rest_occlusion + knee_pressure_pa / slope_pa,
            soft_slope_pa: spring.soft_slope_pa * factor,
            stop_strength_pa: spring.stop_strength_pa * factor,
            stop_occlusion: spring.stop_occlusion,
            stop_limit_occlusion: spring.stop_limit_occlusion,
            contact_occlusion: spring.contact_occlusion,
            contact_slope_pa: spring.contact_slope_pa * factor,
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

    /// The bellows' own pressure at `occlusion`, without the contact at the centre (Pa).
    fn elastic_pa(&self, occlusion: f64) -> f64 {
        if occlusion >= self.knee_occlusion {
            (occlusion - self.rest_occlusion) * self.slope_pa
        } else if occlusion >= self.stop_limit_occlusion {
            self.soft(occlusion)
        } else {
            let limit = self.stop_limit_occlusion;
            self.soft(limit) + self.soft_slope(limit) * (occlusion - limit)
        }
    }

    fn elastic_slope_pa(&self, occlusion: f64) -> f64 {
        if occlusion >= self.knee_occlusion {
            self.slope_pa
        } else {
            self.soft_slope(occlusion.max(self.stop_limit_occlusion))
        }
    }

    /// The contact at the centre: the pressure it takes past `contact_occlusion` (Pa).
    fn contact_pa(&self, occlusion: f64) -> f64 {
        self.contact_slope_pa * (occlusion - self.contact_occlusion).max(0.0)
    }

    fn contact_slope(&self, occlusion: f64) -> f64 {
        if occlusion > self.contact_occlusion {
            self.contact_slope_pa
        } else {
            0.0
        }
    }

    /// The gauge pressure that holds `occlusion` at rest (Pa).
    pub fn pressure_pa(&self, occlusion: f64) -> f64 {
        self.elastic_pa(occlusion) + self.contact_pa(occlusion)
    }

    /// $dp/d\varepsilon$ at `occlusion` (Pa per unit occlusion); always positive.
    pub fn slope_pa(&self, occlusion: f64) -> f64 {
        self.elastic_slope_pa(occlusion) + self.contact_slope(occlusion)
    }

    /// Occlusion per pascal above the knee and below the contact (1/Pa): the SPA's static gain.
    pub fn static_gain_per_pa(&self) -> f64 {
        1.0 / self.slope_pa
    }

    /// The occlusion at 0 kPa of the linear part (above the knee).
    pub fn rest_occlusion(&self) -> f64 {
        self.rest_occlusion
    }

    /// The occlusion held at rest by `pressure_pa` (the inverse of [`SpaSpring::pressure_pa`]).
    pub fn occlusion(&self, pressure_pa: f64) -> f64 {
        if pressure_pa >= self.knee_pressure_pa {
            let linear = self.rest_occlusion + pressure_pa / self.slope_pa;
            if linear <= self.contact_occlusion {
                return linear;
            }
            let at_contact = self.elastic_pa(self.contact_occlusion);
            return self.contact_occlusion
                + (pressure_pa - at_contact) / (self.slope_pa + self.contact_slope_pa);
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

/// One sensor's response, $n = b + a/(d_0 + q)^e$ (q, $d_0$ in mm), and its noise.
#[derive(Debug, Clone, Copy, PartialEq)]
struct SensorResponse {
    exponent: f64,
    gain_counts_at_1_mm: f64,
    offset_counts: f64,
    distance_mm: f64,
    noise_counts: f64,
    noise_fraction: f64,
    spike_probability: f64,
    spike_fraction: f64,
}

impl SensorResponse {
    fn counts(&self, displacement_m: f64) -> f64 {
        let d_mm = (self.distance_mm + m_to_mm(displacement_m)).max(0.1);
        self.offset_counts + self.gain_counts_at_1_mm / d_mm.powf(self.exponent)
    }
}

/// What one SPA is made of: its drawn factors (the spread and its overrides).
#[derive(Debug, Clone, Copy, PartialEq)]
struct SpaMake {
    /// Pressure-per-occlusion factor of its spring, $\kappa g_0 / g$.
    spring_factor: f64,
    /// Its rest occlusion's fixed shift (spread and override).
    rest_shift: f64,
    mass_kg: f64,
    area_m2: f64,
    time_constant_secs: f64,
}

/// The state of one simulated channel.
#[derive(Debug, Clone)]
struct Channel {
    make: SpaMake,
    /// The spring of the current repeat (the make, refolded).
    spring: SpaSpring,
    sensor: SensorResponse,
    valve_time_constant_secs: f64,
    displacement_m: f64,
    velocity_m_per_s: f64,
    pressure_pa: f64,
    /// The pressure the bellows feel, through the hysteresis play (Pa).
    felt_pa: f64,
    /// Creep: occlusion added slowly.
    creep: f64,
    /// Drift of the rest occlusion.
    drift: f64,
    set_point_pa: f64,
    stuck_at_pa: Option<f64>,
    leaking: bool,
    dropout: bool,
}

/// One SPA's true parameters, as the twin made it (for tests of an identification).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SpaTwin {
    /// Occlusion per pascal above the knee (1/Pa).
    pub static_gain_per_pa: f64,
    /// The linear part's occlusion at 0 kPa (this repeat's).
    pub rest_occlusion: f64,
    /// Dominant time constant $c/F'$ (s).
    pub time_constant_secs: f64,
    /// The valve's time constant (s).
    pub valve_time_constant_secs: f64,
    /// Moving mass (kg).
    pub mass_kg: f64,
    /// Effective area (m²).
    pub area_m2: f64,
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
/// assert!((truth.spas[0].occlusion - 0.78).abs() < 0.06);
/// # Ok::<(), rispa_hw::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct MockRig {
    config: MockConfig,
    channels: Vec<Channel>,
    time_secs: f64,
    reads: u64,
    venting: bool,
    /// When the current vent began (simulated s), while venting.
    vent_since_secs: Option<f64>,
    /// Which scheduled faults are already on.
    fired: Vec<bool>,
    /// Sensor and feedback noise.
    noise: ChaCha8Rng,
    /// Refolding and drift.
    process: ChaCha8Rng,
    /// The reference tracker's noise.
    tracker: ChaCha8Rng,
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

/// A normal number of standard deviation `std`, cut at three of them (0 without drawing for std 0).
fn bounded_normal(rng: &mut ChaCha8Rng, std: f64) -> f64 {
    if std == 0.0 {
        return 0.0;
    }
    std * normal(rng).clamp(-3.0, 3.0)
}

/// SPA `i` of `twin` at rest (0 kPa): its make and sensor drawn from
/// `spread_rng`, in that order, its drift from `process`.
fn draw_channel(
    twin: &TwinConfig,
    i: usize,
    spread_rng: &mut ChaCha8Rng,
    process: &mut ChaCha8Rng,
) -> Channel {
    let (make, valve_time_constant_secs) = draw_make(twin, i, spread_rng);
    let sensor = draw_sensor(&twin.sensor_of(i), &twin.spread, spread_rng);
    let spring = SpaSpring::new(&twin.spring, make.spring_factor, make.rest_shift, 0.0);
    let occlusion = spring.occlusion(0.0);
    Channel {
        make,
        spring,
        sensor,
        valve_time_constant_secs,
        displacement_m: occlusion * twin.plant.lumen_radius_m,
        velocity_m_per_s: 0.0,
        pressure_pa: 0.0,
        felt_pa: 0.0,
        creep: 0.0,
        drift: bounded_normal(process, twin.drift.rest_occlusion_std),
        set_point_pa: 0.0,
        stuck_at_pa: None,
        leaking: false,
        dropout: false,
    }
}

/// SPA `i`'s make and its valve's time constant (s): `[plant]`, its
/// override and the spread, drawn stiffness, area, rest, time constant, valve.
fn draw_make(twin: &TwinConfig, i: usize, spread_rng: &mut ChaCha8Rng) -> (SpaMake, f64) {
    let (p, s) = (&twin.plant, &twin.spread);
    let o = twin.spa_factors(i);
    let stiffness = p.stiffness_scale
        * o.stiffness_scale.unwrap_or(1.0)
        * (1.0 + s.stiffness * unit(spread_rng));
    let area_m2 =
        p.area_m2 * p.area_scale * o.area_scale.unwrap_or(1.0) * (1.0 + s.area * unit(spread_rng));
    let rest_shift = s.rest_occlusion * unit(spread_rng) + o.rest_occlusion_shift.unwrap_or(0.0);
    let time_constant_secs = p.time_constant_secs
        * p.damping_scale
        * o.damping_scale.unwrap_or(1.0)
        * (1.0 + s.time_constant * unit(spread_rng));
    let valve_time_constant_secs = twin.valve.time_constant_secs
        * o.valve_time_constant_scale.unwrap_or(1.0)
        * (1.0 + s.valve_time_constant * unit(spread_rng));
    let make = SpaMake {
        spring_factor: stiffness * p.area_m2 / area_m2,
        rest_shift,
        mass_kg: p.mass_kg * p.mass_scale * o.mass_scale.unwrap_or(1.0),
        area_m2,
        time_constant_secs,
    };
    (make, valve_time_constant_secs)
}

/// A sensor of the `nominal` law, its gain, offset and distance spread (drawn in that order).
fn draw_sensor(
    nominal: &MockSensor,
    s: &MockSpread,
    spread_rng: &mut ChaCha8Rng,
) -> SensorResponse {
    SensorResponse {
        exponent: nominal.exponent,
        gain_counts_at_1_mm: nominal.gain_counts_at_1_mm * (1.0 + s.sensor_gain * unit(spread_rng)),
        offset_counts: nominal.offset_counts * (1.0 + s.sensor_offset * unit(spread_rng)),
        distance_mm: nominal.distance_mm * (1.0 + s.sensor_distance * unit(spread_rng)),
        noise_counts: nominal.noise_counts,
        noise_fraction: nominal.noise_fraction,
        spike_probability: nominal.spike_probability,
        spike_fraction: nominal.spike_fraction,
    }
}

impl MockRig {
    /// Builds the rig: draws the spread from the seed, starts vented and at rest (0 kPa).
    ///
    /// # Errors
    /// [`Error::InvalidSetting`] or [`Error::Twin`] for an invalid configuration.
    pub fn new(config: MockConfig) -> Result<Self> {
        config.validate()?;
        let mut spread_rng = ChaCha8Rng::seed_from_u64(config.seed);
        let mut process = ChaCha8Rng::seed_from_u64(config.seed ^ 0x5851_F42D_4C95_7F2D);
        let channels = (0..config.n_spas)
            .map(|i| draw_channel(&config.twin, i, &mut spread_rng, &mut process))
            .collect();
        let noise = ChaCha8Rng::seed_from_u64(config.seed ^ 0x9E37_79B9_7F4A_7C15);
        let tracker = ChaCha8Rng::seed_from_u64(config.seed ^ 0x2545_F491_4F6C_DD1D);
        let fired = vec![false; config.faults.len()];
        let mut rig = Self {
            config,
            channels,
            time_secs: 0.0,
            reads: 0,
            venting: true,
            vent_since_secs: Some(0.0),
            fired,
            noise,
            process,
            tracker,
        };
        rig.refold();
        rig.settle_at_rest();
        Ok(rig)
    }

    /// Puts every channel at its rest position for the current spring (0 kPa, creep settled).
    fn settle_at_rest(&mut self) {
        let r0 = self.config.twin.plant.lumen_radius_m;
        for c in &mut self.channels {
            let occlusion = c.spring.occlusion(0.0) + c.drift;
            c.displacement_m = occlusion * r0;
            c.creep = 0.0;
        }
    }

    /// A new draw of the repeat-to-repeat variation: the bellows refold.
    fn refold(&mut self) {
        let repeat = &self.config.twin.repeat;
        let spring = &self.config.twin.spring;
        for c in &mut self.channels {
            let rest = bounded_normal(&mut self.process, repeat.rest_occlusion_std);
            let knee = bounded_normal(&mut self.process, repeat.knee_pressure_std_pa);
            c.spring = SpaSpring::new(spring, c.make.spring_factor, c.make.rest_shift + rest, knee);
        }
    }

    /// The configuration.
    pub fn config(&self) -> &MockConfig {
        &self.config
    }

    /// Simulated time since the rig was created (s).
    pub fn time_secs(&self) -> f64 {
        self.time_secs
    }

    /// The static spring of `channel` (its true pressure ↔ occlusion map this repeat), if there is one.
    pub fn spring(&self, channel: usize) -> Option<&SpaSpring> {
        self.channels.get(channel).map(|c| &c.spring)
    }

    /// The occlusion `channel` settles at under a constant `pressure_pa`
    /// (its true static map this repeat, without hysteresis, creep and drift).
    pub fn static_occlusion(&self, channel: usize, pressure_pa: f64) -> Option<f64> {
        self.spring(channel).map(|s| s.occlusion(pressure_pa))
    }

    /// The true parameters of SPA `channel`, as drawn.
    pub fn spa_twin(&self, channel: usize) -> Option<SpaTwin> {
        self.channels.get(channel).map(|c| SpaTwin {
            static_gain_per_pa: c.spring.static_gain_per_pa(),
            rest_occlusion: c.spring.rest_occlusion(),
            time_constant_secs: c.make.time_constant_secs,
            valve_time_constant_secs: c.valve_time_constant_secs,
            mass_kg: c.make.mass_kg,
            area_m2: c.make.area_m2,
        })
    }

    /// The noise-free counts of `channel`'s sensor at `occlusion`.
    pub fn ideal_counts(&self, channel: usize, occlusion: f64) -> Option<f64> {
        self.channels.get(channel).map(|c| {
            c.sensor
                .counts(occlusion * self.config.twin.plant.lumen_radius_m)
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
        let step = self.config.twin.plant.step_secs;
        let steps = (dt_secs / step).ceil().max(1.0) as usize;
        let h = dt_secs / steps as f64;
        for _ in 0..steps {
            self.fire_faults();
            let twin = &self.config.twin;
            for channel in &mut self.channels {
                step_valve(channel, &twin.valve, self.venting, h);
                let half = 0.5 * twin.spring.hysteresis_pa;
                channel.felt_pa = channel
                    .felt_pa
                    .clamp(channel.pressure_pa - half, channel.pressure_pa + half);
                step_plant(channel, twin, h);
            }
            self.time_secs += h;
        }
        let drift = &self.config.twin.drift;
        if drift.rest_occlusion_std > 0.0 {
            let decay = (-dt_secs / drift.time_constant_secs).exp();
            let kick = drift.rest_occlusion_std * (1.0 - decay * decay).sqrt();
            for channel in &mut self.channels {
                channel.drift = channel.drift * decay + kick * normal(&mut self.process);
            }
        }
    }

    /// One noisy reading of `channel`'s valve pressure feedback (Pa), as
    /// [`Rig::read_all`] gives it, without advancing time; `None` for a
    /// channel the rig does not have. The register-level simulator
    /// ([`crate::sim_bus`]) reads its analog inputs through this.
    pub fn measure_pressure_pa(&mut self, channel: usize) -> Option<f64> {
        let noise_pa = self.config.twin.valve.feedback_noise_pa;
        let pressure_pa = self.channels.get(channel)?.pressure_pa;
        Some(pressure_pa + noise_pa * normal(&mut self.noise))
    }

    /// One noisy reading of `channel`'s range sensor (raw counts), as
    /// [`Rig::read_all`] gives it, without advancing time: `Some(None)` while
    /// the sensor has dropped out, `None` for a channel the rig does not have.
    pub fn measure_counts(&mut self, channel: usize) -> Option<Option<u32>> {
        let c = self.channels.get(channel)?;
        let sensor = c.sensor;
        let ideal = sensor.counts(c.displacement_m.max(0.0));
        let dropout = c.dropout;
        let sigma = sensor.noise_counts + sensor.noise_fraction * ideal;
        let mut noisy = ideal + sigma * normal(&mut self.noise);
        if sensor.spike_probability > 0.0
            && self.noise.random_range(0.0..1.0) < sensor.spike_probability
        {
            let sign = if self.noise.random_bool(0.5) {
                1.0
            } else {
                -1.0
            };
            noisy *= 1.0 + sign * sensor.spike_fraction;
        }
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

/// The valve over one step: exact first-order lag to its target with the
/// slew limit, the leak and the vent path.
fn step_valve(channel: &mut Channel, valve: &MockValve, venting: bool, h: f64) {
    let mut rate = 0.0; // 1/s
    let mut drive = 0.0; // Pa/s
    if venting {
        rate += 1.0 / valve.vent_time_constant_secs;
    } else {
        let target = channel.stuck_at_pa.unwrap_or(channel.set_point_pa);
        rate += 1.0 / channel.valve_time_constant_secs;
        drive += target / channel.valve_time_constant_secs;
    }
    if channel.leaking {
        rate += 1.0 / valve.leak_time_constant_secs;
    }
    let equilibrium = drive / rate;
    let before = channel.pressure_pa;
    let mut after = equilibrium + (before - equilibrium) * (-rate * h).exp();
    if !venting && valve.slew_pa_per_s > 0.0 {
        let most = valve.slew_pa_per_s * h;
        after = before + (after - before).clamp(-most, most);
    }
    channel.pressure_pa = after;
}

/// The bellows over one linearly implicit Euler step, then the creep over it exactly.
fn step_plant(channel: &mut Channel, twin: &TwinConfig, h: f64) {
    let r0 = twin.plant.lumen_radius_m;
    let (m, g) = (channel.make.mass_kg, channel.make.area_m2);
    let occlusion = channel.displacement_m / r0;
    let shift = channel.drift + channel.creep;
    let spring = &channel.spring;
    let stiffness_n_per_m =
        g * (spring.elastic_slope_pa(occlusion - shift) + spring.contact_slope(occlusion)) / r0;
    let damping_n_s_per_m = channel.make.time_constant_secs * stiffness_n_per_m;
    let spring_n = g * (spring.elastic_pa(occlusion - shift) + spring.contact_pa(occlusion));
    let (q, v) = (channel.displacement_m, channel.velocity_m_per_s);
    let f1 = v;
    let f2 = (g * channel.felt_pa - spring_n - damping_n_s_per_m * v) / m;
    // (I − hJ)⁻¹ f with J = [[0, 1], [−k/m, −c/m]].
    let (a, b) = (stiffness_n_per_m / m, damping_n_s_per_m / m);
    let det = 1.0 + h * b + h * h * a;
    let dq = h * ((1.0 + h * b) * f1 + h * f2) / det;
    let dv = h * (-h * a * f1 + f2) / det;
    channel.displacement_m = q + dq;
    channel.velocity_m_per_s = v + dv;
    let spring_cfg = &twin.spring;
    if spring_cfg.creep_fraction > 0.0 {
        let deflection = channel.displacement_m / r0 - channel.drift - spring.rest_occlusion;
        let target = spring_cfg.creep_fraction * deflection;
        let decay = (-h / spring_cfg.creep_time_constant_secs).exp();
        channel.creep = target + (channel.creep - target) * decay;
    }
}

impl Rig for MockRig {
    fn n_channels(&self) -> usize {
        self.channels.len()
    }

    /// Sets the set-points; they act from now until the next command. The
    /// first command after a vent of at least [`REFOLD_REST_SECS`] refolds
    /// the bellows (a new draw of the repeat variation).
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] for a vector of another length (nothing changes).
    fn command_all(&mut self, pressures_pa: &[f64]) -> Result<()> {
        crate::traits::check_one_per_channel(self.channels.len(), pressures_pa)?;
        if self.venting
            && self
                .vent_since_secs
                .is_some_and(|t| self.time_secs - t >= REFOLD_REST_SECS)
        {
            self.refold();
        }
        for (channel, &p) in self.channels.iter_mut().zip(pressures_pa) {
            channel.set_point_pa = p;
        }
        self.venting = false;
        self.vent_since_secs = None;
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
        if !self.venting {
            self.vent_since_secs = Some(self.time_secs);
        }
        self.venting = true;
        Ok(())
    }

    /// Kind `mock`, name `mock`, instance `seed=S` (and the twin's
    /// fingerprint when it is not the default: `seed=S twin=1a2b3c4d`).
    fn identity(&self) -> RigIdentity {
        let twin = &self.config.twin;
        RigIdentity {
            kind: "mock".into(),
            name: "mock".into(),
            n_channels: self.channels.len(),
            instance: if twin.is_default() {
                format!("seed={}", self.config.seed)
            } else {
                format!("seed={} twin={}", self.config.seed, twin.fingerprint())
            },
        }
    }

    fn simulated(&self) -> bool {
        true
    }

    /// The twin's `[valve]` (its nominal lag, slew and dump path; each
    /// SPA's own lag differs by the `[spread]` and any
    /// `valve_time_constant_scale`).
    fn valve_dynamics(&self) -> crate::traits::ValveDynamics {
        let valve = &self.config.twin.valve;
        crate::traits::ValveDynamics {
            time_constant_secs: valve.time_constant_secs,
            slew_pa_per_s: valve.slew_pa_per_s,
            vent_time_constant_secs: Some(valve.vent_time_constant_secs),
        }
    }

    fn truth(&self) -> Option<PlantTruth> {
        let r0 = self.config.twin.plant.lumen_radius_m;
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

    /// The simulated tracker: the truth with `[reference] noise_m` of noise per tip.
    fn reference_occlusion(&mut self) -> Option<Vec<f64>> {
        let plant = &self.config.twin.plant;
        let sigma = self.config.twin.reference.noise_m / plant.lumen_radius_m;
        let r0 = plant.lumen_radius_m;
        let mut out = Vec::with_capacity(self.channels.len());
        for k in 0..self.channels.len() {
            let truth = self.channels[k].displacement_m / r0;
            let noise = if sigma > 0.0 {
                sigma * normal(&mut self.tracker)
            } else {
                0.0
            };
            out.push(truth + noise);
        }
        Some(out)
    }
}

/// The nominal sensor's occlusion for `counts` (no per-sensor calibration): the
/// inverse of [`MockSensor`]'s default response. A stand-in for uncalibrated runs.
pub fn nominal_occlusion(counts: f64, lumen_radius_m: f64) -> f64 {
    let s = MockSensor::default();
    let over = (counts - s.offset_counts).max(1.0);
    mm_to_m((s.gain_counts_at_1_mm / over).powf(1.0 / s.exponent) - s.distance_mm) / lumen_radius_m
}

#[cfg(test)]
mod tests {
    use super::*;
    use rispa_core::units::kpa_to_pa;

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

    /// The default twin without hysteresis, creep, drift, refolding and tracker noise.
    fn exact(n: usize, seed: u64) -> MockConfig {
        MockConfig::paper(n, seed).with_twin(TwinConfig::default().without_slow_effects())
    }

    #[test]
    fn nominal_static_map_has_the_papers_points() {
        let spring = SpaSpring::new(&MockSpring::default(), 1.0, 0.0, 0.0);
        let eps = |kpa_value: f64| spring.occlusion(kpa_to_pa(kpa_value));
        assert!((eps(-80.0) - 0.12).abs() < 0.005, "{}", eps(-80.0));
        assert!((eps(80.0) - 0.78).abs() < 1e-9);
        // The contact at the centre: 140 kPa (102 % without it) holds 100.1 %.
        assert!(eps(140.0) > 1.0 && eps(140.0) < 1.002, "{}", eps(140.0));
        // The linear model holds 40 % at −15 kPa; the unfolding bellows only reach ~34 %.
        assert!((eps(-15.0) - 0.34).abs() < 0.005, "{}", eps(-15.0));
        assert!((eps(-10.0) - 0.42).abs() < 1e-9);
        // More vacuum barely retracts further.
        assert!(eps(-80.0) - eps(-120.0) < 0.015);
        // Monotone and continuous across the knee, the stop limit and the contact.
        let mut last = f64::NEG_INFINITY;
        for k in 0..=400 {
            let p = kpa_to_pa(-120.0 + 0.7 * k as f64);
            let e = spring.occlusion(p);
            assert!(e > last, "not increasing at {p}");
            assert!((spring.pressure_pa(e) - p).abs() < 1e-3, "inverse at {p}");
            last = e;
        }
    }

    #[test]
    fn the_plant_settles_on_its_static_map_within_the_time_constant() {
        let mut rig = MockRig::new(exact(5, 3)).unwrap();
        let truth = settle(&mut rig, 60e3, 6.0);
        for (i, spa) in truth.spas.iter().enumerate() {
            let expected = rig.static_occlusion(i, 60e3).unwrap();
            assert!((spa.occlusion - expected).abs() < 1e-3, "SPA {i}");
            assert!((spa.pressure_pa - 60e3).abs() < 1.0);
        }
        let truth = settle(&mut rig, -80e3, 6.0);
        for (i, spa) in truth.spas.iter().enumerate() {
            assert!(
                (spa.occlusion - 0.12).abs() < 0.03,
                "SPA {i}: {}",
                spa.occlusion
            );
        }
        // The stop at the centre holds against the full 140 kPa.
        let truth = settle(&mut rig, 140e3, 6.0);
        for spa in &truth.spas {
            assert!(spa.occlusion < 1.003, "{}", spa.occlusion);
        }
    }

    #[test]
    fn the_spas_differ_by_several_percent_as_the_papers_eight() {
        let mut spreads = Vec::new();
        for seed in 0..10 {
            let rig = MockRig::new(exact(5, seed)).unwrap();
            let mut worst: f64 = 0.0;
            for k in 0..=44 {
                let p = kpa_to_pa(-80.0 + 5.0 * k as f64);
                let e: Vec<f64> = (0..5)
                    .map(|i| rig.static_occlusion(i, p).unwrap())
                    .collect();
                let hi = e.iter().cloned().fold(f64::MIN, f64::max);
                let lo = e.iter().cloned().fold(f64::MAX, f64::min);
                worst = worst.max(hi - lo);
            }
            spreads.push(worst);
        }
        spreads.sort_by(f64::total_cmp);
        let median = 0.5 * (spreads[4] + spreads[5]);
        assert!((0.05..0.11).contains(&median), "{spreads:?}");
        let a = MockRig::new(MockConfig::paper(5, 11)).unwrap();
        let b = MockRig::new(MockConfig::paper(5, 11)).unwrap();
        let c = MockRig::new(MockConfig::paper(5, 12)).unwrap();
        let at = |rig: &MockRig| rig.static_occlusion(0, 80e3).unwrap();
        assert_eq!(at(&a), at(&b));
        assert_ne!(at(&a), at(&c));
    }

    #[test]
    fn scales_set_the_static_gain_and_the_time_constant() {
        let mut twin = TwinConfig::default().without_slow_effects();
        twin.spread = MockSpread::none();
        twin.valve.slew_pa_per_s = 0.0;
        twin.plant.stiffness_scale = 1.5;
        twin.plant.area_scale = 1.2;
        twin.plant.damping_scale = 2.0;
        twin.spa_override.push(SpaOverride {
            index: 1,
            damping_scale: Some(0.5),
            ..SpaOverride::default()
        });
        let mut rig = MockRig::new(MockConfig::paper(2, 0).with_twin(twin)).unwrap();
        let nominal = 1.0 / 250e3;
        for i in 0..2 {
            let spa = rig.spa_twin(i).unwrap();
            assert!((spa.static_gain_per_pa / (nominal * 1.2 / 1.5) - 1.0).abs() < 1e-12);
        }
        assert!((rig.spa_twin(0).unwrap().time_constant_secs - 1.2).abs() < 1e-12);
        assert!((rig.spa_twin(1).unwrap().time_constant_secs - 0.6).abs() < 1e-12);
        // A step from 20 to 60 kPa reaches 63 % after about one time constant.
        settle(&mut rig, 20e3, 12.0);
        let start: Vec<f64> = (0..2)
            .map(|i| rig.static_occlusion(i, 20e3).unwrap())
            .collect();
        let end: Vec<f64> = (0..2)
            .map(|i| rig.static_occlusion(i, 60e3).unwrap())
            .collect();
        let mut crossed = [None; 2];
        for k in 1..=200 {
            rig.command_all(&[60e3; 2]).unwrap();
            rig.read_all().unwrap();
            let truth = rig.truth().unwrap();
            for i in 0..2 {
                let fraction = (truth.spas[i].occlusion - start[i]) / (end[i] - start[i]);
                if crossed[i].is_none() && fraction >= 1.0 - (-1.0f64).exp() {
                    crossed[i] = Some(k as f64 * 0.05);
                }
            }
        }
        for (i, tau) in [(0, 1.2), (1, 0.6)] {
            let t = crossed[i].unwrap();
            assert!((t - tau).abs() < 0.1, "SPA {i}: {t} s for τ = {tau} s");
        }
    }

    #[test]
    fn rising_and_falling_pressure_differ_by_the_hysteresis() {
        let mut twin = TwinConfig::default().without_slow_effects();
        twin.spring.hysteresis_pa = 10e3;
        let mut rig = MockRig::new(MockConfig::paper(1, 0).with_twin(twin)).unwrap();
        settle(&mut rig, 0.0, 5.0);
        let rising = settle(&mut rig, 40e3, 6.0).spas[0].occlusion;
        settle(&mut rig, 100e3, 6.0);
        let falling = settle(&mut rig, 40e3, 6.0).spas[0].occlusion;
        let slope = rig.spring(0).unwrap().static_gain_per_pa();
        let expected = 10e3 * slope;
        assert!(
            ((falling - rising) / expected - 1.0).abs() < 0.05,
            "{rising} vs {falling}, expected a gap of {expected}"
        );
    }

    #[test]
    fn repeats_scatter_most_in_the_unfolding_region() {
        let mut rig = MockRig::new(MockConfig::paper(1, 4)).unwrap();
        let (mut low, mut high) = (Vec::new(), Vec::new());
        for _ in 0..12 {
            rig.vent_all().unwrap();
            for _ in 0..20 {
                rig.read_all().unwrap();
            }
            low.push(settle(&mut rig, -20e3, 5.0).spas[0].occlusion);
            high.push(settle(&mut rig, 80e3, 5.0).spas[0].occlusion);
        }
        let std = |v: &[f64]| {
            let m = v.iter().sum::<f64>() / v.len() as f64;
            (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
        };
        assert!(std(&low) > 3.0 * std(&high), "{low:?} {high:?}");
        assert!(std(&high) > 1e-4, "the repeats must differ: {high:?}");
    }

    #[test]
    fn the_tracker_reads_the_truth_with_its_noise() {
        let mut rig = MockRig::new(MockConfig::paper(5, 2)).unwrap();
        let truth = rig.truth().unwrap();
        let mut errors = Vec::new();
        for _ in 0..400 {
            let reference = rig.reference_occlusion().unwrap();
            errors.extend(
                reference
                    .iter()
                    .zip(&truth.spas)
                    .map(|(r, t)| r - t.occlusion),
            );
        }
        let rms = (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt();
        let sigma = MockReference::default().noise_m / 0.025;
        assert!((rms / sigma - 1.0).abs() < 0.1, "{rms} vs {sigma}");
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
    fn sensor_laws_and_spikes_follow_the_twin() {
        let mut twin = TwinConfig {
            spread: MockSpread::none(),
            ..TwinConfig::default()
        };
        twin.sensor_override.push(SensorOverride {
            index: 1,
            exponent: Some(1.5),
            ..SensorOverride::default()
        });
        twin.sensor.spike_probability = 1.0;
        twin.sensor.noise_counts = 0.0;
        twin.sensor.noise_fraction = 0.0;
        let mut rig = MockRig::new(MockConfig::paper(2, 0).with_twin(twin)).unwrap();
        let s = MockSensor::default();
        let q_mm = 10.0;
        let law = |e: f64| s.offset_counts + s.gain_counts_at_1_mm / (s.distance_mm + q_mm).powf(e);
        assert!((rig.ideal_counts(0, q_mm / 25.0).unwrap() - law(2.0)).abs() < 1e-6);
        assert!((rig.ideal_counts(1, q_mm / 25.0).unwrap() - law(1.5)).abs() < 1e-6);
        let ideal = rig
            .ideal_counts(0, rig.truth().unwrap().spas[0].occlusion)
            .unwrap();
        for _ in 0..20 {
            let counts = f64::from(rig.measure_counts(0).unwrap().unwrap());
            let off = (counts / ideal - 1.0).abs();
            assert!((off - s.spike_fraction).abs() < 1e-3, "{counts} vs {ideal}");
        }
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
    fn valve_lags_by_its_time_constant_and_slews() {
        let mut config = exact(1, 0);
        config.twin.spread = MockSpread::none();
        config.twin.valve.feedback_noise_pa = 0.0;
        config.twin.valve.slew_pa_per_s = 0.0;
        let mut rig = MockRig::new(config.clone()).unwrap();
        rig.read_all().unwrap();
        rig.command_all(&[100e3]).unwrap();
        rig.advance(0.03);
        let p = rig.truth().unwrap().spas[0].pressure_pa;
        assert!((p - 100e3 * (1.0 - (-1.0f64).exp())).abs() < 50.0, "{p}");
        config.twin.valve.slew_pa_per_s = 1e6;
        let mut rig = MockRig::new(config).unwrap();
        rig.read_all().unwrap();
        rig.command_all(&[100e3]).unwrap();
        rig.advance(0.03);
        let p = rig.truth().unwrap().spas[0].pressure_pa;
        assert!((p - 30e3).abs() < 50.0, "slew-limited: {p}");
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
        for bad in ["", "leak", "leak:1", "melt:1@2"] {
            let err = bad.parse::<ScheduledFault>().unwrap_err();
            assert!(err.to_string().contains("KIND:CHANNEL@SECS"), "{err}");
        }
        // A known kind with a bad part names the part.
        for (bad, part) in [
            ("leak:x@1", "fault channel"),
            ("leak:1@-1", "fault time"),
            ("leak:1@nan", "fault time"),
            ("leak:1@inf", "fault time"),
        ] {
            let err = bad.parse::<ScheduledFault>().unwrap_err().to_string();
            assert!(err.contains(part) && err.contains(bad), "{err}");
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
        let mut twin = TwinConfig::default();
        twin.plant.stiffness_scale = 1.3;
        let other = MockRig::new(MockConfig::paper(2, 0).with_twin(twin.clone())).unwrap();
        assert_eq!(
            other.identity().instance,
            format!("seed=0 twin={}", twin.fingerprint())
        );
    }

    #[test]
    fn a_twin_file_with_an_index_past_the_ring_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("twin.toml");
        std::fs::write(
            &path,
            "[[spa_override]]\nindex = 5\nstiffness_scale = 1.2\n",
        )
        .unwrap();
        let err = MockConfig::paper(5, 0)
            .load_twin(&path)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("twin.toml") && err.contains("spa_override[0].index = 5"),
            "{err}"
        );
        MockConfig::paper(6, 0).load_twin(&path).unwrap();
    }
}
