//! System identification: the model's parameters, per SPA, from rig recordings.
//!
//! **Input.** Any recordings made on a rig: the calibration staircase
//! (`cal.staircase.mcap`, from `rispa calibrate`) and replays (`rispa
//! replay`). What goes in is the command on `/rispa/command` (or the valve
//! feedback on `/rispa/sensors`, [`InputSignal`]); what comes out is the
//! sensors' calibrated occlusion on `/rispa/sensors` (readings flagged
//! invalid are left out). Each repeat of a recording is a segment; the
//! sensors of tick k are read before command k is sent.
//!
//! **The model** of SPA i is the one `rispa-core` simulates, seen through
//! what 20 Hz data can tell:
//!
//! - *the static map*, from every *plateau* (a command held for at least
//!   [`IdentifyOptions::plateau_secs`]; the staircase's 5 s steps): the mean
//!   occlusion over its last [`IdentifyOptions::window_secs`] against its
//!   pressure. The **linear** map $\varepsilon = \varepsilon_0 + G p$ is fitted
//!   by least squares to the plateaus at or above
//!   [`IdentifyOptions::linear_min_pressure_pa`] (−10 kPa: below it the
//!   bellows unfold); the **calibrated nonlinear** map is the monotone
//!   (isotonic) piecewise-linear map through all of them.
//! - *the valve lag* $\tau_v$, a first-order lag from command to valve
//!   pressure, fitted to the valve feedback (command input only).
//! - *the dynamics*: for a mass-spring-damper whose mass is negligible (its
//!   fast pole $c/m$ is far above the 10 Hz Nyquist frequency) the occlusion
//!   is a first-order lag of time constant $\tau = c/k$ in pressure terms,
//!   seen through the static map (a Wiener model):
//!   $\dot z = (p - z)/\tau$, $\varepsilon = \mathrm{map}(z)$. $\tau$ is
//!   fitted by simulating every estimation segment from its commands and
//!   minimising the output error on the samples whose measured occlusion lies
//!   in the linear region.
//!
//! Both fits use Levenberg–Marquardt ([`levenberg_marquardt`]). The valve
//! fit simulates the valve's slew limit when the recording says its rig has
//! one (its `fault_detection` record). Standard errors are the sandwich
//! $\mathrm{var}\,\hat\theta = S/(J^\top J)^2$ with $S$ the Newey–West
//! long-run variance of the scores $j_t r_t$: an output error is correlated
//! over each step's settling, and the white-residual formula left only
//! 13–17 % of the true time constants within 2 SE. The linear map's errors
//! are least squares' over its plateaus.
//! `tests/it/lab/coverage.rs` checks on known twins that the truth lies
//! within 2 SE in ~95 % of cases — given plateaus from both branches of the
//! hysteresis (`calibrate --direction both`); from a rising staircase alone
//! the rest occlusion is biased by the spring's friction, and the report
//! warns.
//!
//! **Fixed, and why** ([`FixedParameter`]): the mass (the data cannot see
//! it), and the area (a pressure-driven SPA shows only $g/k$: the static gain
//! gives $k = g/(G R_0)$ with $g$ the model's default), so
//! $k$, $c = \tau k$ and $q_{rest} = \varepsilon_0 R_0$ are derived.
//!
//! **Validation.** Of a recording with several repeats, the odd ones are
//! held out of every fit; the prediction fit on them is MATLAB's `compare`
//! NRMSE, $100\,(1 - \lVert y - \hat y\rVert / \lVert y - \bar y\rVert)$ %,
//! for the identified model with its nonlinear map, with its linear map, and
//! for the default model. Without held-out repeats the fit is on the
//! estimation data, and the report says so.
//!
//! **Output**: a parameter file in the `--params` shape
//! ([`ParamOverrides`], one `[[spa_override]]` per SPA) that `rispa generate
//! --params` takes.

use rispa_core::error::FileError;
use std::path::{Path, PathBuf};

use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::{DMatrix, DVector, Dyn, Owned};
use rispa_core::defaults;
use rispa_core::params::{IndexedSpaOverrides, ParamOverrides, SpaOverrides, SpaParams};
use rispa_core::static_map::PiecewiseMap;
use rispa_core::units::{kpa_to_pa, pa_to_kpa};
use rispa_core::valve::slewed_lag;
use rispa_mcap::{Recording, Sensors, Stamped};
use serde::{Deserialize, Serialize};

use crate::calibration::{isotonic_increasing, strictly_increasing};
use crate::error::{Error, Result};

/// What drives the model: the command sent, or the valve's measured pressure.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InputSignal {
    /// `/rispa/command`, through the identified valve lag.
    #[default]
    Command,
    /// The valve feedback on `/rispa/sensors`, linear between samples (no valve lag).
    Feedback,
}

impl rispa_core::choice::Choice for InputSignal {
    const WHAT: &'static str = "input";
    const VARIANTS: &'static [(Self, &'static str, &'static str)] = &[
        (
            InputSignal::Command,
            "command",
            "/rispa/command, through the identified valve lag",
        ),
        (
            InputSignal::Feedback,
            "feedback",
            "the valve feedback on /rispa/sensors",
        ),
    ];
}

rispa_core::choice_traits!(InputSignal);

/// A plateau at or above this occlusion rests on the contact at the centre
/// and is left out of the linear map (it stays in the nonlinear one).
pub const CONTACT_OCCLUSION: f64 = 0.98;

/// A linear map whose RMS residual at its plateaus exceeds this (occlusion)
/// is a poor fit, and the report warns: the twin's and the paper's sensors
/// scatter by well under 1 % once averaged over a plateau's window.
pub const POOR_LINEAR_RMS: f64 = 0.02;

/// How to identify.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IdentifyOptions {
    /// What drives the model.
    pub input: InputSignal,
    /// A command held at least this long is a plateau of the static map (s).
    pub plateau_secs: f64,
    /// The window at the end of a plateau averaged into its point (s).
    pub window_secs: f64,
    /// The linear map is fitted to plateaus at or above this pressure (Pa).
    pub linear_min_pressure_pa: f64,
    /// Fewest linear-region plateaus the linear map needs.
    pub min_linear_plateaus: usize,
}

impl Default for IdentifyOptions {
    /// Command input; 4 s plateaus averaged over their last second; the
    /// linear map above the paper's −10 kPa knee, from at least 3 plateaus.
    fn default() -> Self {
        Self {
            input: InputSignal::Command,
            plateau_secs: defaults::IDENTIFY_PLATEAU_SECS,
            window_secs: defaults::IDENTIFY_WINDOW_SECS,
            linear_min_pressure_pa: defaults::IDENTIFY_LINEAR_MIN_PA,
            min_linear_plateaus: defaults::IDENTIFY_MIN_LINEAR_PLATEAUS,
        }
    }
}

/// A value and its standard error.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Estimate {
    pub value: f64,
    pub std_error: f64,
}

/// A parameter the data do not determine, and the value used.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FixedParameter {
    /// Its name in the parameter file.
    pub name: String,
    /// The value kept (SI).
    pub value: f64,
    /// Why the data cannot give it.
    pub reason: String,
}

/// The pressure → occlusion map through the plateaus (kPa, occlusion).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MapPoints {
    pub pressure_kpa: Vec<f64>,
    pub occlusion: Vec<f64>,
}

/// What was identified for one SPA.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpaIdentification {
    pub spa: usize,
    /// Plateaus in the linear region (those the linear map is fitted to).
    pub linear_plateaus: usize,
    /// Of those, the ones approached from a higher pressure: with none (or
    /// only those) the spring's hysteresis biases the rest occlusion.
    pub falling_plateaus: usize,
    /// Static gain $G$ of the linear map (occlusion per kPa).
    pub static_gain_per_kpa: Estimate,
    /// Occlusion of the linear map at 0 kPa.
    pub rest_occlusion: Estimate,
    /// RMS residual of the linear map at its plateaus (occlusion).
    pub linear_rms: f64,
    /// The calibrated nonlinear map through every plateau.
    pub nonlinear_map: MapPoints,
    /// Dominant time constant $\tau = c/k$ (s).
    pub time_constant_secs: Estimate,
    /// Valve lag (s); None for feedback input.
    pub valve_time_constant_secs: Option<Estimate>,
    /// Samples the dynamic fit used.
    pub dynamic_samples: usize,
    /// The model's parameters these give (SI).
    pub stiffness_n_per_m: f64,
    pub damping_n_s_per_m: f64,
    pub rest_displacement_m: f64,
    /// Prediction fit (NRMSE %) on the validation data: the identified model with its nonlinear map.
    pub fit_percent: f64,
    /// … with its linear map.
    pub fit_percent_linear: f64,
    /// … and the default model (linear, no valve lag).
    pub default_fit_percent: f64,
}

/// What [`identify`] found.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IdentifyReport {
    /// The recordings used.
    pub recordings: Vec<String>,
    pub n_spas: usize,
    pub options: IdentifyOptions,
    /// Segments (repeats) in the fits, and held out.
    pub estimation_segments: usize,
    pub validation_segments: usize,
    /// What the prediction fit was computed on.
    pub validation: String,
    pub spas: Vec<SpaIdentification>,
    pub fixed: Vec<FixedParameter>,
    /// The parameter file's content.
    pub params: ParamOverrides,
    /// What the fits leave in doubt, one line each: a linear map above
    /// [`POOR_LINEAR_RMS`], a model that predicts the held-out data worse
    /// than the default one.
    pub warnings: Vec<String>,
    /// Where it was written, if it was.
    pub path: Option<PathBuf>,
}

/// One repeat (or a whole recording without repeats), sampled at its ticks.
#[derive(Debug, Clone)]
struct Segment {
    period_secs: f64,
    /// The valve's slew limit the recording's rig reported (Pa/s; 0: none).
    slew_pa_per_s: f64,
    holdout: bool,
    /// Per tick, per SPA (Pa).
    command_pa: Vec<Vec<f64>>,
    feedback_pa: Vec<Vec<f64>>,
    occlusion: Vec<Vec<f64>>,
    valid: Vec<Vec<bool>>,
}

fn bad(message: impl Into<String>) -> Error {
    Error::Identify(message.into())
}

/// The segments of one recording, checked.
fn segments_of(recording: &Recording, n: usize) -> Result<Vec<Segment>> {
    let name = recording.path.display().to_string();
    let calibration = attached_calibration(recording, &name, n)?;
    let mut repeats = recording.repeats();
    let has_repeats = !repeats.is_empty();
    if repeats.is_empty() {
        repeats.push(0);
    }
    let holdout_possible = repeats.len() >= 2;
    let slew_pa_per_s = recorded_slew_pa_per_s(recording);
    let mut out = Vec::new();
    for (k, &repeat) in repeats.iter().enumerate() {
        let of = |r: Option<u32>| !has_repeats || r == Some(repeat);
        let commands: Vec<_> = recording
            .command
            .iter()
            .filter(|m| of(m.data.repeat))
            .collect();
        let sensors: Vec<_> = recording
            .sensors
            .iter()
            .filter(|m| of(m.data.repeat))
            .collect();
        let holdout = holdout_possible && k % 2 == 1;
        let (mut segment, times) =
            paired_ticks(&commands, &sensors, n, calibration.as_ref(), holdout, &name)?;
        if times.len() < 3 {
            continue;
        }
        let period_ns = fixed_period_ns(&times, &name, repeat)?;
        segment.period_secs = rispa_core::units::nanos_to_secs(period_ns);
        segment.slew_pa_per_s = slew_pa_per_s;
        out.push(segment);
    }
    Ok(out)
}

/// The valve slew limit of the rig `recording` was made on (Pa/s), as its
/// fault monitor modelled it (`fault_detection.valve` of its `rispa`
/// record); 0 (no limit) for a recording that does not say.
fn recorded_slew_pa_per_s(recording: &Recording) -> f64 {
    recording
        .metadata
        .get(rispa_mcap::RISPA_METADATA)
        .and_then(|m| m.get("fault_detection"))
        .and_then(|text| serde_json::from_str::<serde_json::Value>(text).ok())
        .and_then(|v| v["valve"]["slew_pa_per_s"].as_f64())
        .filter(|slew| slew.is_finite() && *slew > 0.0)
        .unwrap_or(0.0)
}

/// The calibration attached to `recording` (named `name`), if it has one for
/// `n` channels.
///
/// A staircase records the nominal sensor law while it runs and attaches the
/// calibration fitted at its end: the counts through that calibration are the
/// occlusion to learn from (for a replay they are what it wrote).
///
/// # Errors
/// [`Error::Identify`] for an attachment that does not parse.
fn attached_calibration(
    recording: &Recording,
    name: &str,
    n: usize,
) -> Result<Option<crate::calibration::Calibration>> {
    Ok(recording
        .attachments
        .iter()
        .find(|a| a.name == "calibration.json")
        .map(|a| {
            crate::calibration::Calibration::from_json_bytes(
                &a.data,
                &format!("{name}: its calibration.json"),
            )
        })
        .transpose()?
        .filter(|c| c.rig.n_channels == n))
}

/// The occlusion of `s`: its counts through `calibration` where there is one
/// (and a count per SPA), else the occlusion it recorded.
fn occlusion_of(
    s: &Sensors,
    calibration: Option<&crate::calibration::Calibration>,
    n: usize,
) -> Vec<f64> {
    match calibration {
        Some(c) if s.counts.len() == n => s
            .counts
            .iter()
            .enumerate()
            .map(|(i, &counts)| c.occlusion(i, f64::from(counts)))
            .collect(),
        _ => s.occlusion.clone(),
    }
}

/// The ticks of one repeat, `commands` paired with `sensors` by timestamp (a
/// tick writes both at the same time), and the ticks' times (ns); the
/// segment's period is left 0.
///
/// # Errors
/// [`Error::Identify`] for a tick without a value per SPA.
fn paired_ticks(
    commands: &[&Stamped<rispa_mcap::Command>],
    sensors: &[&Stamped<Sensors>],
    n: usize,
    calibration: Option<&crate::calibration::Calibration>,
    holdout: bool,
    name: &str,
) -> Result<(Segment, Vec<u64>)> {
    let mut j = 0;
    let mut segment = Segment {
        period_secs: 0.0,
        slew_pa_per_s: 0.0,
        holdout,
        command_pa: Vec::new(),
        feedback_pa: Vec::new(),
        occlusion: Vec::new(),
        valid: Vec::new(),
    };
    let mut times = Vec::new();
    for c in commands {
        let t = c.timestamp.to_nanos();
        while j < sensors.len() && sensors[j].timestamp.to_nanos() < t {
            j += 1;
        }
        let Some(s) = sensors.get(j).filter(|s| s.timestamp.to_nanos() == t) else {
            continue;
        };
        if c.data.pressure_kpa.len() != n
            || s.data.occlusion.len() != n
            || s.data.pressure_kpa.len() != n
        {
            return Err(bad(format!(
                "{name}: a tick with {} commands and {} sensor values for {n} SPAs",
                c.data.pressure_kpa.len(),
                s.data.occlusion.len()
            )));
        }
        times.push(t);
        segment
            .command_pa
            .push(c.data.pressure_kpa.iter().map(|&p| kpa_to_pa(p)).collect());
        segment
            .feedback_pa
            .push(s.data.pressure_kpa.iter().map(|&p| kpa_to_pa(p)).collect());
        segment
            .occlusion
            .push(occlusion_of(&s.data, calibration, n));
        segment.valid.push(match &s.data.valid {
            Some(v) if v.len() == n => v.clone(),
            _ => vec![true; n],
        });
    }
    Ok((segment, times))
}

/// The median spacing of `times` (ns), checked to be a fixed rate.
///
/// # Errors
/// [`Error::Identify`] for a zero median or a spacing more than 20 % off it.
fn fixed_period_ns(times: &[u64], name: &str, repeat: u32) -> Result<u64> {
    let mut steps: Vec<u64> = times.windows(2).map(|w| w[1] - w[0]).collect();
    steps.sort_unstable();
    let period_ns = steps[steps.len() / 2];
    if period_ns == 0
        || times
            .windows(2)
            .any(|w| (w[1] - w[0]).abs_diff(period_ns) > period_ns / 5)
    {
        return Err(bad(format!(
            "{name}: repeat {repeat} is not sampled at a fixed rate (ticks {} ms apart in the median); identify needs evenly spaced ticks",
            period_ns as f64 * 1e-6
        )));
    }
    Ok(period_ns)
}

/// One plateau's point: pressure (Pa) and mean occlusion over its window.
#[derive(Debug, Clone, Copy)]
struct Plateau {
    pressure_pa: f64,
    occlusion: f64,
    /// Whether its command came down from a higher one.
    falling: bool,
}

/// The plateaus of SPA `i` in `segment`.
fn plateaus(segment: &Segment, i: usize, options: &IdentifyOptions, out: &mut Vec<Plateau>) {
    let dt = segment.period_secs;
    let min_ticks = (options.plateau_secs / dt).round().max(2.0) as usize;
    let window_ticks = (options.window_secs / dt).round().max(1.0) as usize;
    let commands = &segment.command_pa;
    let mut start = 0;
    while start < commands.len() {
        let level = commands[start][i];
        let mut end = start + 1;
        while end < commands.len() && (commands[end][i] - level).abs() < 1.0 {
            end += 1;
        }
        // Ticks start..end hold `level`; its effect is seen on the sensors of start+1..=end.
        let last = end.min(commands.len() - 1);
        if end - start >= min_ticks {
            let first = (last + 1).saturating_sub(window_ticks).max(start + 1);
            let values: Vec<f64> = (first..=last)
                .filter(|&k| segment.valid[k][i])
                .map(|k| segment.occlusion[k][i])
                .collect();
            let pressures: Vec<f64> = (first..=last).map(|k| segment.feedback_pa[k][i]).collect();
            if !values.is_empty() {
                out.push(Plateau {
                    pressure_pa: match options.input {
                        InputSignal::Command => level,
                        InputSignal::Feedback => {
                            pressures.iter().sum::<f64>() / pressures.len() as f64
                        }
                    },
                    occlusion: values.iter().sum::<f64>() / values.len() as f64,
                    falling: start > 0 && commands[start - 1][i] > level,
                });
            }
        }
        start = end;
    }
}

/// Least squares of $y = a + b x$: (a, b, se_a, se_b, rms).
fn line_fit(x: &[f64], y: &[f64]) -> (f64, f64, f64, f64, f64) {
    let n = x.len() as f64;
    let mx = x.iter().sum::<f64>() / n;
    let my = y.iter().sum::<f64>() / n;
    let sxx: f64 = x.iter().map(|v| (v - mx).powi(2)).sum();
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let b = sxy / sxx;
    let a = my - b * mx;
    let sse: f64 = x.iter().zip(y).map(|(u, v)| (v - a - b * u).powi(2)).sum();
    let sigma2 = sse / (n - 2.0).max(1.0);
    let se_b = (sigma2 / sxx).sqrt();
    let se_a = (sigma2 * (1.0 / n + mx * mx / sxx)).sqrt();
    (a, b, se_a, se_b, (sse / n).sqrt())
}

/// The model's output map: linear or the piecewise one.
#[derive(Debug, Clone)]
enum OutputMap {
    Linear { rest: f64, gain_per_pa: f64 },
    Piecewise(PiecewiseMap),
}

impl OutputMap {
    fn occlusion(&self, pressure_pa: f64) -> f64 {
        match self {
            Self::Linear { rest, gain_per_pa } => rest + gain_per_pa * pressure_pa,
            Self::Piecewise(map) => map.occlusion(pressure_pa),
        }
    }
}

/// The first-order lag's state after `dt` from `x0` towards `target` with time constant `tau`.
fn lag(x0: f64, target: f64, tau: f64, dt: f64) -> f64 {
    if tau <= 0.0 {
        return target;
    }
    target + (x0 - target) * (-dt / tau).exp()
}

/// Simulates SPA `i` over `segment`: the valve pressure and the state $z$ per tick (Pa).
///
/// `valve_tau` None uses the feedback as the input (linear between samples).
fn simulate(segment: &Segment, i: usize, tau: f64, valve_tau: Option<f64>) -> Vec<f64> {
    let dt = segment.period_secs;
    let len = segment.command_pa.len();
    let mut z = Vec::with_capacity(len);
    let mut p = segment.feedback_pa[0][i];
    let mut state = p;
    z.push(state);
    for k in 0..len - 1 {
        match valve_tau {
            Some(tv) if segment.slew_pa_per_s > 0.0 => {
                // The slew-limited valve, and the state through a first-order
                // hold of its pressure over the tick.
                let c = segment.command_pa[k][i];
                let next = slewed_lag(p, c, tv, segment.slew_pa_per_s, dt);
                let b = (-dt / tau).exp();
                let slope = (next - p) / dt;
                state = next - slope * tau + (state - p + slope * tau) * b;
                p = next;
            }
            Some(tv) => {
                let c = segment.command_pa[k][i];
                let (a, b) = ((-dt / tv).exp(), (-dt / tau).exp());
                let coupling = if (tv - tau).abs() < 1e-9 * tau {
                    dt / tau * b
                } else {
                    (a - b) * tv / (tv - tau)
                };
                state = c + (state - c) * b + (p - c) * coupling;
                p = c + (p - c) * a;
            }
            None => {
                // First-order hold: the input ramps from u0 to u1 over the tick.
                let (u0, u1) = (segment.feedback_pa[k][i], segment.feedback_pa[k + 1][i]);
                let b = (-dt / tau).exp();
                let slope = (u1 - u0) / dt;
                state = u1 - slope * tau + (state - u0 + slope * tau) * b;
            }
        }
        z.push(state);
    }
    z
}

/// The `LeastSquaresProblem` of a fit in the one parameter `log_tau`
/// ($\ln\tau$), through the problem's `residuals_at` and central differences.
macro_rules! one_parameter_problem {
    ($problem:ident) => {
        impl LeastSquaresProblem<f64, Dyn, Dyn> for $problem<'_> {
            type ResidualStorage = Owned<f64, Dyn>;
            type JacobianStorage = Owned<f64, Dyn, Dyn>;
            type ParameterStorage = Owned<f64, Dyn>;

            fn set_params(&mut self, x: &DVector<f64>) {
                self.log_tau = x[0];
            }

            fn params(&self) -> DVector<f64> {
                DVector::from_element(1, self.log_tau)
            }

            fn residuals(&self) -> Option<DVector<f64>> {
                Some(self.residuals_at(self.log_tau))
            }

            fn jacobian(&self) -> Option<DMatrix<f64>> {
                Some(central_difference(|x| self.residuals_at(x), self.log_tau))
            }
        }
    };
}

/// One SPA's dynamic fit: the output error of its estimation segments, in $\ln\tau$.
struct DynamicProblem<'a> {
    segments: Vec<&'a Segment>,
    spa: usize,
    map: &'a OutputMap,
    valve_tau: Option<f64>,
    /// Samples counted: measured occlusion at or above this.
    min_occlusion: f64,
    log_tau: f64,
}

impl DynamicProblem<'_> {
    fn residuals_at(&self, log_tau: f64) -> DVector<f64> {
        let tau = log_tau.exp();
        let mut r = Vec::new();
        for segment in &self.segments {
            let z = simulate(segment, self.spa, tau, self.valve_tau);
            for (k, zk) in z.iter().enumerate().skip(1) {
                let y = segment.occlusion[k][self.spa];
                if segment.valid[k][self.spa] && y >= self.min_occlusion {
                    r.push(self.map.occlusion(*zk) - y);
                }
            }
        }
        DVector::from_vec(r)
    }
}

one_parameter_problem!(DynamicProblem);

/// The valve fit: command → feedback through a first-order lag, in $\ln\tau_v$.
struct ValveProblem<'a> {
    segments: Vec<&'a Segment>,
    spa: usize,
    log_tau: f64,
}

impl ValveProblem<'_> {
    fn residuals_at(&self, log_tau: f64) -> DVector<f64> {
        let tau = log_tau.exp();
        let mut r = Vec::new();
        for segment in &self.segments {
            let mut p = segment.feedback_pa[0][self.spa];
            for k in 1..segment.command_pa.len() {
                p = slewed_lag(
                    p,
                    segment.command_pa[k - 1][self.spa],
                    tau,
                    segment.slew_pa_per_s,
                    segment.period_secs,
                );
                // In kPa, so that the residuals are of order one.
                r.push(pa_to_kpa(p - segment.feedback_pa[k][self.spa]));
            }
        }
        DVector::from_vec(r)
    }
}

one_parameter_problem!(ValveProblem);

/// The one-column Jacobian of `f` at `x` by central differences.
fn central_difference(f: impl Fn(f64) -> DVector<f64>, x: f64) -> DMatrix<f64> {
    let h = 1e-5;
    let (up, down) = (f(x + h), f(x - h));
    DMatrix::from_column_slice(up.len(), 1, ((up - down) / (2.0 * h)).as_slice())
}

/// Minimises a one-parameter problem and returns (value, standard error of the parameter, residual count).
fn fit_one<P>(problem: P, what: &str) -> Result<(f64, f64, usize)>
where
    P: LeastSquaresProblem<f64, Dyn, Dyn, ParameterStorage = Owned<f64, Dyn>>,
{
    let (problem, report) = LevenbergMarquardt::new().minimize(problem);
    let x = problem.params()[0];
    let residuals = problem
        .residuals()
        .ok_or_else(|| bad(format!("{what}: no residuals")))?;
    let n = residuals.len();
    if n < 3 {
        return Err(bad(format!(
            "{what}: only {n} samples to fit; give recordings with steps (a calibration staircase or a replay)"
        )));
    }
    if !report.termination.was_successful() || !x.is_finite() {
        return Err(bad(format!(
            "{what}: the fit did not converge ({:?})",
            report.termination
        )));
    }
    let j = problem
        .jacobian()
        .ok_or_else(|| bad(format!("{what}: no Jacobian")))?;
    let jtj: f64 = j.iter().map(|v| v * v).sum();
    let se = if jtj > 0.0 {
        (long_run_score_variance(j.as_slice(), residuals.as_slice()) * n as f64 / (n - 1) as f64)
            .sqrt()
            / jtj
    } else {
        f64::INFINITY
    };
    Ok((x, se, n))
}

/// The longest lag (samples) the long-run variance sums over.
const MAX_HAC_LAG_SAMPLES: usize = 400;

/// The long-run variance of the scores $g_t = j_t r_t$ of a one-parameter
/// least-squares fit (Newey–West, Bartlett weights): the middle of the
/// sandwich $\mathrm{var}\,\hat\theta = S / (J^\top J)^2$, which holds when
/// the residuals are correlated in time — an output error always is, over
/// the settling of each step. The bandwidth is where the residuals'
/// autocorrelation first falls below 0.05 (at least the Newey–West rule
/// $4 (N/100)^{2/9}$, at most [`MAX_HAC_LAG_SAMPLES`] and a quarter of the samples);
/// with white residuals it is $\hat\sigma^2 J^\top J$, the textbook value.
fn long_run_score_variance(j: &[f64], r: &[f64]) -> f64 {
    let n = r.len();
    let g: Vec<f64> = j.iter().zip(r).map(|(j, r)| j * r).collect();
    let r0: f64 = r.iter().map(|v| v * v).sum();
    let rule = (4.0 * (n as f64 / 100.0).powf(2.0 / 9.0)).ceil() as usize;
    let cap = MAX_HAC_LAG_SAMPLES.min(n / 4).max(1);
    let mut bandwidth = cap;
    if r0 > 0.0 {
        for lag in 1..=cap {
            let rl: f64 = r[lag..].iter().zip(r).map(|(a, b)| a * b).sum();
            if rl / r0 < 0.05 {
                bandwidth = lag.max(rule).min(cap);
                break;
            }
        }
    }
    let mut s: f64 = g.iter().map(|v| v * v).sum();
    for lag in 1..=bandwidth {
        let weight = 1.0 - lag as f64 / (bandwidth + 1) as f64;
        let gl: f64 = g[lag..].iter().zip(&g).map(|(a, b)| a * b).sum();
        s += 2.0 * weight * gl;
    }
    s.max(0.0)
}

/// MATLAB `compare`'s fit: $100(1 - \lVert y - \hat y\rVert/\lVert y - \bar y\rVert)$.
fn nrmse_fit(measured: &[f64], predicted: &[f64]) -> f64 {
    let n = measured.len().max(1) as f64;
    let mean = measured.iter().sum::<f64>() / n;
    let err: f64 = measured
        .iter()
        .zip(predicted)
        .map(|(y, p)| (y - p).powi(2))
        .sum();
    let spread: f64 = measured.iter().map(|y| (y - mean).powi(2)).sum();
    if spread <= 0.0 {
        return f64::NAN;
    }
    100.0 * (1.0 - (err / spread).sqrt())
}

/// Prediction fit of SPA `i` on `segments` with `map`, `tau` and the valve lag.
fn prediction_fit(
    segments: &[&Segment],
    i: usize,
    map: &OutputMap,
    tau: f64,
    valve_tau: Option<f64>,
    input: InputSignal,
) -> f64 {
    let (mut y, mut yhat) = (Vec::new(), Vec::new());
    for segment in segments {
        let valve = match input {
            InputSignal::Command => Some(valve_tau.unwrap_or(0.0)),
            InputSignal::Feedback => None,
        };
        let z = match valve {
            Some(tv) if tv <= 0.0 => {
                // No valve: the command drives the first-order lag directly.
                let mut state = segment.feedback_pa[0][i];
                let mut z = vec![state];
                for k in 0..segment.command_pa.len() - 1 {
                    state = lag(state, segment.command_pa[k][i], tau, segment.period_secs);
                    z.push(state);
                }
                z
            }
            other => simulate(segment, i, tau, other),
        };
        for (k, zk) in z.iter().enumerate().skip(1) {
            if segment.valid[k][i] {
                y.push(segment.occlusion[k][i]);
                yhat.push(map.occlusion(*zk));
            }
        }
    }
    nrmse_fit(&y, &yhat)
}

/// Identifies the model from `recordings` (see the [module docs](self)).
///
/// # Errors
/// [`Error::Identify`] (one line each) for no recordings, a recording
/// without `/rispa/command` or `/rispa/sensors`, recordings of different SPA
/// counts, too few plateaus in the linear region (a staircase too short), a
/// fit that does not converge; [`Error::Options`] for bad options.
pub fn identify(recordings: &[Recording], options: &IdentifyOptions) -> Result<IdentifyReport> {
    check_options(options)?;
    let (first, n, segments) = gather_segments(recordings)?;
    let estimation: Vec<&Segment> = segments.iter().filter(|s| !s.holdout).collect();
    let held_out: Vec<&Segment> = segments.iter().filter(|s| s.holdout).collect();
    let (validation, validation_text) = validation_set(&estimation, &held_out);
    let lumen_radius_m = first
        .ring
        .as_ref()
        .map_or(rispa_core::defaults::LUMEN_RADIUS_M, |r| r.lumen_radius_m);
    let default_spa = SpaParams::paper(lumen_radius_m);
    let mut spas = Vec::with_capacity(n);
    for i in 0..n {
        spas.push(identify_spa(
            i,
            &estimation,
            &validation,
            options,
            lumen_radius_m,
            &default_spa,
        )?);
    }
    let fixed = fixed_parameters(&default_spa, &spas, &segments);
    let warnings = spas.iter().flat_map(fit_warnings).collect();
    let params = param_overrides(&spas);
    // The file must build into a valid ring, as generate --params will.
    params.build(n, 0)?;
    Ok(IdentifyReport {
        recordings: recordings
            .iter()
            .map(|r| r.path.display().to_string())
            .collect(),
        n_spas: n,
        options: options.clone(),
        estimation_segments: estimation.len(),
        validation_segments: held_out.len(),
        validation: validation_text,
        spas,
        fixed,
        params,
        warnings,
        path: None,
    })
}

/// The warnings of one SPA's fits (see [`IdentifyReport::warnings`]).
fn fit_warnings(s: &SpaIdentification) -> Vec<String> {
    let mut out = Vec::new();
    if s.linear_rms > POOR_LINEAR_RMS {
        out.push(format!(
            "SPA {}: the linear map misses its plateaus by {:.1} % RMS (more than {:.0} %): the static map is not linear there; check the calibration or use the nonlinear map",
            s.spa,
            100.0 * s.linear_rms,
            100.0 * POOR_LINEAR_RMS
        ));
    }
    if s.falling_plateaus == 0 || s.falling_plateaus == s.linear_plateaus {
        let from = if s.falling_plateaus == 0 {
            "below"
        } else {
            "above"
        };
        out.push(format!(
            "SPA {}: every plateau of the linear map was approached from {from}: the spring's hysteresis shifts its rest occlusion beyond the standard error; add a staircase both ways (rispa calibrate --direction both)",
            s.spa
        ));
    }
    if s.fit_percent < s.default_fit_percent {
        out.push(format!(
            "SPA {}: the identified model predicts the validation data worse than the default one ({:.1} % against {:.1} %): more or longer recordings may help",
            s.spa, s.fit_percent, s.default_fit_percent
        ));
    }
    out
}

/// Checks identify's options.
///
/// # Errors
/// [`Error::Options`] unless plateau and window are positive with the window
/// inside the plateau, the linear region's bound finite and at least two
/// linear plateaus asked for.
fn check_options(options: &IdentifyOptions) -> Result<()> {
    if !(options.plateau_secs > 0.0
        && options.window_secs > 0.0
        && options.window_secs <= options.plateau_secs
        && options.linear_min_pressure_pa.is_finite()
        && options.min_linear_plateaus >= 2)
    {
        return Err(Error::Options(format!(
            "identify options: plateau_secs {} and window_secs {} must be positive with the window inside the plateau, linear_min_pressure_pa finite, min_linear_plateaus ≥ 2",
            options.plateau_secs, options.window_secs
        )));
    }
    Ok(())
}

/// The first recording, the SPA count and the segments of every recording.
///
/// # Errors
/// [`Error::Identify`] for no recordings, one without commands or sensors,
/// recordings of different SPA counts, and [`segments_of`]'s errors.
fn gather_segments(recordings: &[Recording]) -> Result<(&Recording, usize, Vec<Segment>)> {
    let first = recordings
        .first()
        .ok_or_else(|| bad("no recordings given: give a calibration staircase (cal.staircase.mcap) and/or replay recordings"))?;
    let n = first.n_spas.unwrap_or(0);
    let mut segments = Vec::new();
    for recording in recordings {
        let name = recording.path.display();
        if recording.command.is_empty() {
            return Err(bad(format!(
                "{name} has no /rispa/command messages: identify needs what was sent (a recording of rispa calibrate or rispa replay)"
            )));
        }
        if recording.sensors.is_empty() {
            return Err(bad(format!(
                "{name} has no /rispa/sensors messages: identify needs the sensors' occlusion (a recording made on a rig, not a trajectory from rispa generate)"
            )));
        }
        let m = recording.n_spas.unwrap_or(0);
        if m != n || n == 0 {
            return Err(bad(format!(
                "{name} has {m} SPAs but {} has {n}: give recordings of one rig",
                first.path.display()
            )));
        }
        segments.extend(segments_of(recording, n)?);
    }
    check_one_rig_each_once(recordings)?;
    Ok((first, n, segments))
}

/// The rig a recording was made on (its `rispa` record's `rig`), if it says.
fn recorded_rig(recording: &Recording) -> Option<rispa_core::identity::RigIdentity> {
    let text = recording
        .metadata
        .get(rispa_mcap::RISPA_METADATA)?
        .get("rig")?;
    serde_json::from_str(text).ok()
}

/// What makes two recordings the same run: the start, the rig, the span
/// and the counts of their messages.
fn run_key(recording: &Recording) -> (u64, Option<String>, Option<u64>, Option<u64>, usize, usize) {
    (
        recording.start_time_ns,
        recording
            .metadata
            .get(rispa_mcap::RISPA_METADATA)
            .and_then(|m| m.get("rig"))
            .cloned(),
        recording.message_start_time_ns,
        recording.message_end_time_ns,
        recording.command.len(),
        recording.sensors.len(),
    )
}

/// Refuses recordings of different rigs (as replay refuses another rig's
/// calibration) and one run given twice, e.g. as a copy under another name
/// (`rispa_ops` also refuses the same file twice by its identity): the fits
/// would count its samples twice and shrink every standard error.
///
/// # Errors
/// [`Error::Identify`] naming the two recordings.
fn check_one_rig_each_once(recordings: &[Recording]) -> Result<()> {
    let mut first_rig: Option<(&Recording, rispa_core::identity::RigIdentity)> = None;
    for (k, recording) in recordings.iter().enumerate() {
        let name = recording.path.display();
        if let Some(rig) = recorded_rig(recording) {
            match &first_rig {
                Some((other, other_rig)) if *other_rig != rig => {
                    return Err(bad(format!(
                        "{name} was recorded on the {rig} but {} on the {other_rig}: give recordings of one rig",
                        other.path.display()
                    )));
                }
                Some(_) => {}
                None => first_rig = Some((recording, rig)),
            }
        }
        if let Some(other) = recordings[..k]
            .iter()
            .find(|other| run_key(other) == run_key(recording))
        {
            return Err(bad(format!(
                "{name} is the same run as {}: give each recording once, or its samples count twice and every standard error shrinks by √2",
                other.path.display()
            )));
        }
    }
    Ok(())
}

/// The segments to validate on and what they are: the held-out repeats, or
/// the estimation data where none was held out.
fn validation_set<'a>(
    estimation: &[&'a Segment],
    held_out: &[&'a Segment],
) -> (Vec<&'a Segment>, String) {
    if held_out.is_empty() {
        (
            estimation.to_vec(),
            "the estimation data (no recording had two or more repeats to hold out)".to_string(),
        )
    } else {
        (
            held_out.to_vec(),
            format!(
                "{} held-out repeats (the odd repeats of each recording)",
                held_out.len()
            ),
        )
    }
}

/// The parameters identify keeps at the model's defaults, and why.
fn fixed_parameters(
    default_spa: &SpaParams,
    spas: &[SpaIdentification],
    segments: &[Segment],
) -> Vec<FixedParameter> {
    vec![
        FixedParameter {
            name: "mass_kg".into(),
            value: default_spa.mass_kg,
            reason: format!(
                "the fast pole c/m (about {:.0} 1/s) lies far above the Nyquist frequency of the {:.0} Hz data: the mass does not show",
                spas.first().map_or(0.0, |s| s.damping_n_s_per_m / default_spa.mass_kg),
                1.0 / segments.first().map_or(0.05, |s| s.period_secs)
            ),
        },
        FixedParameter {
            name: "area_m2".into(),
            value: default_spa.area_m2,
            reason: "pressure drives both the force g·p and, through it, the spring: the data show only g/k (the static gain), so g keeps the model's default and k = g/(G·R0) follows".into(),
        },
    ]
}

/// The identified SPAs as parameter overrides.
fn param_overrides(spas: &[SpaIdentification]) -> ParamOverrides {
    ParamOverrides {
        spa_override: spas
            .iter()
            .map(|s| IndexedSpaOverrides {
                index: s.spa,
                values: SpaOverrides {
                    stiffness_n_per_m: Some(s.stiffness_n_per_m),
                    damping_n_s_per_m: Some(s.damping_n_s_per_m),
                    rest_displacement_m: Some(s.rest_displacement_m),
                    ..SpaOverrides::default()
                },
            })
            .collect(),
        ..ParamOverrides::default()
    }
}

/// Identifies SPA `i`: its static map from the plateaus of `estimation`, its
/// valve lag and time constant from the steps, each scored on `validation`.
///
/// # Errors
/// [`Error::Identify`] for too few linear plateaus, an occlusion that does not
/// rise with pressure, or a fit that does not converge.
fn identify_spa(
    i: usize,
    estimation: &[&Segment],
    validation: &[&Segment],
    options: &IdentifyOptions,
    lumen_radius_m: f64,
    default_spa: &SpaParams,
) -> Result<SpaIdentification> {
    let mut points = Vec::new();
    for segment in estimation {
        plateaus(segment, i, options, &mut points);
    }
    let mut linear = linear_plateaus(&points, i, options)?;
    let (rest, gain_per_kpa, se_rest, se_gain, linear_rms) = linear_fit(&mut linear, options);
    if !(gain_per_kpa > 0.0) {
        return Err(bad(format!(
            "SPA {i}: the occlusion does not rise with pressure on the plateaus (gain {gain_per_kpa:.5} per kPa); is the sensor watching its SPA?"
        )));
    }
    let (px, py, piecewise) = nonlinear_map(points);
    let linear_map = OutputMap::Linear {
        rest,
        gain_per_pa: gain_per_kpa / kpa_to_pa(1.0),
    };
    let map = piecewise
        .clone()
        .map_or(linear_map.clone(), OutputMap::Piecewise);
    let valve = fit_valve(estimation, i, options.input)?;
    let valve_tau = valve.map(|v| v.value);
    // Samples at or above the lowest plateau the linear fit kept: the linear region.
    let min_occlusion = linear_map.occlusion(
        linear
            .first()
            .map_or(options.linear_min_pressure_pa, |p| p.pressure_pa),
    );
    let (tau, se, samples) = fit_time_constant(estimation, i, &map, valve_tau, min_occlusion)?;
    let gain_per_pa = gain_per_kpa / kpa_to_pa(1.0);
    let stiffness_n_per_m = default_spa.area_m2 / (gain_per_pa * lumen_radius_m);
    let (default_map, default_tau) = default_model(default_spa, lumen_radius_m);
    let fit = |map: &OutputMap, tau: f64, valve_tau: Option<f64>, input: InputSignal| {
        prediction_fit(validation, i, map, tau, valve_tau, input)
    };
    Ok(SpaIdentification {
        spa: i,
        linear_plateaus: linear.len(),
        falling_plateaus: linear.iter().filter(|p| p.falling).count(),
        static_gain_per_kpa: Estimate {
            value: gain_per_kpa,
            std_error: se_gain,
        },
        rest_occlusion: Estimate {
            value: rest,
            std_error: se_rest,
        },
        linear_rms,
        nonlinear_map: MapPoints {
            pressure_kpa: px.iter().map(|&p| pa_to_kpa(p)).collect(),
            occlusion: py,
        },
        time_constant_secs: Estimate {
            value: tau,
            std_error: tau * se,
        },
        valve_time_constant_secs: valve,
        dynamic_samples: samples,
        stiffness_n_per_m,
        damping_n_s_per_m: tau * stiffness_n_per_m,
        rest_displacement_m: rest * lumen_radius_m,
        fit_percent: fit(&map, tau, valve_tau, options.input),
        fit_percent_linear: fit(&linear_map, tau, valve_tau, options.input),
        default_fit_percent: fit(&default_map, default_tau, None, InputSignal::Command),
    })
}

/// SPA `i`'s time constant (s) through `map` and the valve lag, fitted in
/// $\ln\tau$ on the samples at or above `min_occlusion`: (τ, the standard
/// error of ln τ, the samples fitted).
///
/// # Errors
/// [`fit_one`]'s.
fn fit_time_constant(
    estimation: &[&Segment],
    i: usize,
    map: &OutputMap,
    valve_tau: Option<f64>,
    min_occlusion: f64,
) -> Result<(f64, f64, usize)> {
    let (log_tau, se, samples) = fit_one(
        DynamicProblem {
            segments: estimation.to_vec(),
            spa: i,
            map,
            valve_tau,
            min_occlusion,
            log_tau: 0.5f64.ln(),
        },
        &format!("SPA {i} time constant"),
    )?;
    Ok((log_tau.exp(), se, samples))
}

/// The model's default static map and time constant (s), to score the fit
/// against.
fn default_model(default_spa: &SpaParams, lumen_radius_m: f64) -> (OutputMap, f64) {
    let default_map = OutputMap::Linear {
        rest: default_spa.rest_displacement_m / lumen_radius_m,
        gain_per_pa: default_spa.area_m2 / (default_spa.stiffness_n_per_m * lumen_radius_m),
    };
    let default_tau = default_spa.damping_n_s_per_m / default_spa.stiffness_n_per_m;
    (default_map, default_tau)
}

/// SPA `i`'s plateaus in the linear region, in rising pressure.
///
/// # Errors
/// [`Error::Identify`] for fewer distinct pressures (100 Pa apart) than
/// `options.min_linear_plateaus`.
fn linear_plateaus(
    points: &[Plateau],
    i: usize,
    options: &IdentifyOptions,
) -> Result<Vec<Plateau>> {
    let above: Vec<Plateau> = points
        .iter()
        .copied()
        .filter(|p| p.pressure_pa >= options.linear_min_pressure_pa - 1.0)
        .collect();
    // A plateau pressed against the centre sits on the contact, not on the
    // spring: it would pull the gain down (a weaker SPA's by ~9 %).
    let at_contact = above
        .iter()
        .filter(|p| p.occlusion >= CONTACT_OCCLUSION)
        .count();
    let mut linear: Vec<Plateau> = above
        .into_iter()
        .filter(|p| p.occlusion < CONTACT_OCCLUSION)
        .collect();
    let distinct = {
        let mut levels: Vec<f64> = linear.iter().map(|p| p.pressure_pa).collect();
        levels.sort_by(f64::total_cmp);
        levels.dedup_by(|a, b| (*a - *b).abs() < 100.0);
        levels.len()
    };
    if distinct < options.min_linear_plateaus {
        let contact = match at_contact {
            0 => String::new(),
            n => format!(" ({n} more at the contact, occlusion ≥ {CONTACT_OCCLUSION}, left out)"),
        };
        return Err(bad(format!(
            "SPA {i}: {distinct} distinct plateaus (commands held ≥ {} s) at or above {:.0} kPa{contact}; the linear static map needs at least {} (a calibration staircase from rispa calibrate, e.g. --step-kpa 20, gives 8)",
            options.plateau_secs,
            pa_to_kpa(options.linear_min_pressure_pa),
            options.min_linear_plateaus
        )));
    }
    linear.sort_by(|a, b| a.pressure_pa.total_cmp(&b.pressure_pa));
    Ok(linear)
}

/// The line through `linear` (occlusion on kPa): `line_fit`'s (rest, gain per
/// kPa, their standard errors, RMS), after dropping low plateaus that have
/// begun to unfold.
fn linear_fit(linear: &mut Vec<Plateau>, options: &IdentifyOptions) -> (f64, f64, f64, f64, f64) {
    loop {
        let x: Vec<f64> = linear.iter().map(|p| pa_to_kpa(p.pressure_pa)).collect();
        let y: Vec<f64> = linear.iter().map(|p| p.occlusion).collect();
        let fit = line_fit(&x, &y);
        // The knee scatters from repeat to repeat: a lowest plateau that sits
        // well below the line has begun to unfold, and leaves the linear fit.
        let low = fit.0 + fit.1 * x[0] - y[0];
        if linear.len() > options.min_linear_plateaus && low > 4.0 * fit.4.max(1e-4) {
            linear.remove(0);
            continue;
        }
        break fit;
    }
}

/// The nonlinear map through every plateau: monotone, equal pressures pooled;
/// its pressures (Pa), occlusions and the map (where it has two points).
fn nonlinear_map(mut points: Vec<Plateau>) -> (Vec<f64>, Vec<f64>, Option<PiecewiseMap>) {
    points.sort_by(|a, b| a.pressure_pa.total_cmp(&b.pressure_pa));
    let xs: Vec<f64> = points.iter().map(|p| p.pressure_pa).collect();
    let iso = isotonic_increasing(&points.iter().map(|p| p.occlusion).collect::<Vec<_>>());
    let (px, py) = strictly_increasing(&xs, &iso);
    let (px, py) = dedup_pressures(px, py);
    let piecewise = if px.len() >= 2 {
        PiecewiseMap::new(px.clone(), py.clone()).ok()
    } else {
        None
    };
    (px, py, piecewise)
}

/// SPA `i`'s valve lag, fitted where the command drives the model.
///
/// # Errors
/// [`fit_one`]'s.
fn fit_valve(estimation: &[&Segment], i: usize, input: InputSignal) -> Result<Option<Estimate>> {
    Ok(match input {
        InputSignal::Command => {
            let (log_tau, se, _) = fit_one(
                ValveProblem {
                    segments: estimation.to_vec(),
                    spa: i,
                    log_tau: 0.03f64.ln(),
                },
                &format!("SPA {i} valve lag"),
            )?;
            Some(Estimate {
                value: log_tau.exp(),
                std_error: log_tau.exp() * se,
            })
        }
        InputSignal::Feedback => None,
    })
}

/// Points with pressures closer than 1 Pa merged (equal plateaus of several recordings).
fn dedup_pressures(x: Vec<f64>, y: Vec<f64>) -> (Vec<f64>, Vec<f64>) {
    let (mut xs, mut ys): (Vec<f64>, Vec<f64>) = (Vec::new(), Vec::new());
    for (a, b) in x.into_iter().zip(y) {
        match xs.last() {
            Some(&last) if a - last < 1.0 => {}
            _ => {
                xs.push(a);
                ys.push(b);
            }
        }
    }
    (xs, ys)
}

impl IdentifyReport {
    /// The parameter file: the `--params` TOML, with what was fixed and the
    /// fits as comments.
    pub fn params_toml(&self) -> String {
        let mut text = format!(
            "# rispa identify: the model of {} SPAs from {}\n# (rispa generate --params this-file; SI units)\n",
            self.n_spas,
            self.recordings.join(", ")
        );
        for f in &self.fixed {
            text += &format!("# fixed: {} = {} ({})\n", f.name, f.value, f.reason);
        }
        text += &format!("# prediction fit (NRMSE) on {}\n", self.validation);
        for s in &self.spas {
            text += &format!(
                "\n[[spa_override]]   # SPA {}: fit {:.1} % (linear map {:.1} %, default model {:.1} %){}\nindex = {}\n",
                s.spa,
                s.fit_percent,
                s.fit_percent_linear,
                s.default_fit_percent,
                s.valve_time_constant_secs
                    .map(|v| format!("; valve lag {:.1} ± {:.1} ms (not in the model)", v.value * 1e3, v.std_error * 1e3))
                    .unwrap_or_default(),
                s.spa
            );
            text += &format!(
                "stiffness_n_per_m = {:?}    # static gain {:.6} ± {:.6} per kPa\n",
                s.stiffness_n_per_m, s.static_gain_per_kpa.value, s.static_gain_per_kpa.std_error
            );
            text += &format!(
                "damping_n_s_per_m = {:?}    # time constant {:.4} ± {:.4} s\n",
                s.damping_n_s_per_m, s.time_constant_secs.value, s.time_constant_secs.std_error
            );
            text += &format!(
                "rest_displacement_m = {:?}    # rest occlusion {:.4} ± {:.4}\n",
                s.rest_displacement_m, s.rest_occlusion.value, s.rest_occlusion.std_error
            );
        }
        text
    }

    /// Writes [`IdentifyReport::params_toml`] to `path` (through a locked
    /// temporary beside it, renamed when complete) and remembers the path.
    ///
    /// # Errors
    /// The output's errors.
    pub fn save(&mut self, path: &Path) -> Result<()> {
        use rispa_mcap::output::{FileOutput, Output};
        use std::io::Write;
        let text = self.params_toml();
        let mut output = FileOutput::create(path)?;
        match output.write_all(text.as_bytes()) {
            Ok(()) => {
                output.complete()?;
                self.path = Some(path.to_path_buf());
                Ok(())
            }
            Err(error) => {
                let partial = output.partial_path().to_path_buf();
                output.abandon()?;
                Err(FileError::new(partial, error).into())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_poor_linear_map_and_a_worse_prediction_are_warned_of() {
        let estimate = |value| Estimate {
            value,
            std_error: 0.0,
        };
        let good = SpaIdentification {
            spa: 2,
            linear_plateaus: 8,
            falling_plateaus: 4,
            static_gain_per_kpa: estimate(0.005),
            rest_occlusion: estimate(0.3),
            linear_rms: POOR_LINEAR_RMS * 0.5,
            nonlinear_map: MapPoints {
                pressure_kpa: Vec::new(),
                occlusion: Vec::new(),
            },
            time_constant_secs: estimate(0.9),
            valve_time_constant_secs: None,
            dynamic_samples: 100,
            stiffness_n_per_m: 785.0,
            damping_n_s_per_m: 707.0,
            rest_displacement_m: 0.01,
            fit_percent: 90.0,
            fit_percent_linear: 85.0,
            default_fit_percent: 80.0,
        };
        assert!(fit_warnings(&good).is_empty());
        let poor = SpaIdentification {
            linear_rms: POOR_LINEAR_RMS * 1.5,
            ..good.clone()
        };
        let warned = fit_warnings(&poor);
        assert_eq!(warned.len(), 1);
        assert!(
            warned[0].starts_with("SPA 2: the linear map misses its plateaus by 3.0 % RMS"),
            "{}",
            warned[0]
        );
        let worse = SpaIdentification {
            fit_percent: 70.0,
            ..good.clone()
        };
        let warned = fit_warnings(&worse);
        assert_eq!(warned.len(), 1);
        assert!(warned[0].contains("70.0 % against 80.0 %"), "{}", warned[0]);
        for falling_plateaus in [0, 8] {
            let one_sided = SpaIdentification {
                falling_plateaus,
                ..good.clone()
            };
            let warned = fit_warnings(&one_sided);
            assert_eq!(warned.len(), 1);
            assert!(warned[0].contains("--direction both"), "{}", warned[0]);
        }
    }

    #[test]
    fn the_input_choice_has_a_sound_table() {
        rispa_core::choice::check_table::<InputSignal>().unwrap();
    }

    fn segment(commands: &[f64], occlusion: &[f64]) -> Segment {
        Segment {
            period_secs: 0.05,
            slew_pa_per_s: 0.0,
            holdout: false,
            command_pa: commands.iter().map(|&c| vec![c]).collect(),
            feedback_pa: commands.iter().map(|&c| vec![c]).collect(),
            occlusion: occlusion.iter().map(|&o| vec![o]).collect(),
            valid: vec![vec![true]; commands.len()],
        }
    }

    #[test]
    fn the_cascade_of_two_lags_matches_a_fine_simulation() {
        let commands: Vec<f64> = (0..60).map(|k| if k < 10 { 0.0 } else { 50e3 }).collect();
        let mut s = segment(&commands, &vec![0.0; 60]);
        s.feedback_pa[0][0] = 0.0;
        let (tau, tv) = (0.6, 0.03);
        let z = simulate(&s, 0, tau, Some(tv));
        // Euler at 10 µs.
        let (mut p, mut x) = (0.0, 0.0);
        for (k, &zk) in z.iter().enumerate().skip(1) {
            for _ in 0..5000 {
                let c = commands[k - 1];
                let h = 1e-5;
                let dp = (c - p) / tv;
                let dx = (p - x) / tau;
                p += h * dp;
                x += h * dx;
            }
            assert!((zk - x).abs() < 5.0, "tick {k}: {zk} vs {x}");
        }
    }

    #[test]
    fn a_known_first_order_plant_is_recovered_with_its_error() {
        // Staircase 0 → 100 kPa in 20 kPa steps of 5 s, occlusion 0.46 + p/250 kPa, τ = 0.7 s, valve 40 ms.
        let (tau, tv) = (0.7, 0.04);
        let commands: Vec<f64> = (0..600).map(|k| 20e3 * (k / 100) as f64).collect();
        let mut s = segment(&commands, &vec![0.0; 600]);
        let z = simulate(&s, 0, tau, Some(tv));
        let mut p = 0.0;
        let mut rng = 12345u64;
        for k in 0..600 {
            // A tiny deterministic wobble as noise.
            rng = rng.wrapping_mul(6364136223846793005).wrapping_add(1);
            let noise = ((rng >> 33) as f64 / (1u64 << 31) as f64 - 0.5) * 2e-3;
            s.occlusion[k][0] = 0.46 + z[k] / 250e3 + noise;
            if k > 0 {
                p = lag(p, commands[k - 1], tv, 0.05);
            }
            s.feedback_pa[k][0] = p;
        }
        let id = identify_spa(
            0,
            &[&s],
            &[&s],
            &IdentifyOptions::default(),
            0.025,
            &SpaParams::paper(0.025),
        )
        .unwrap();
        assert!(
            (id.static_gain_per_kpa.value - 0.004).abs()
                < 3.0 * id.static_gain_per_kpa.std_error + 1e-6
        );
        assert!(
            (id.time_constant_secs.value / tau - 1.0).abs() < 0.02,
            "{:?}",
            id.time_constant_secs
        );
        let valve = id.valve_time_constant_secs.unwrap();
        assert!((valve.value / tv - 1.0).abs() < 0.02, "{valve:?}");
        assert!(id.time_constant_secs.std_error > 0.0);
        assert!(id.fit_percent > 90.0, "{}", id.fit_percent);
    }

    #[test]
    fn too_few_plateaus_are_refused_in_one_line() {
        let commands: Vec<f64> = (0..200).map(|k| 20e3 * (k / 100) as f64).collect();
        let s = segment(&commands, &vec![0.5; 200]);
        let err = identify_spa(
            0,
            &[&s],
            &[&s],
            &IdentifyOptions::default(),
            0.025,
            &SpaParams::paper(0.025),
        )
        .unwrap_err()
        .to_string();
        assert!(
            err.contains("2 distinct plateaus") && err.contains("at least 3"),
            "{err}"
        );
        assert_eq!(err.lines().count(), 1);
    }

    #[test]
    fn compare_fit_is_100_for_a_perfect_model_and_0_for_the_mean() {
        let y = [1.0, 2.0, 3.0, 4.0];
        assert!((nrmse_fit(&y, &y) - 100.0).abs() < 1e-12);
        assert!(nrmse_fit(&y, &[2.5; 4]).abs() < 1e-12);
    }
}
