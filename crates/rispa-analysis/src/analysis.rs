//! The paper's tables from a rig recording: final occlusion, error, settling and tracking, over repeats.
//!
//! Definitions (each SPA, each repeat; then over the repeats):
//!
//! - **Measurement**: the calibrated occlusion on `/rispa/sensors` (samples
//!   with `valid = false` are skipped); a file without sensors (one made by
//!   `rispa generate`) uses `/rispa/state`. The mock's `/rispa/truth` is
//!   analysed the same way and shown beside it.
//! - **Target**: the reference occlusion at the end of the repeat.
//! - **Final occlusion**: the mean of the measurement over the last
//!   [`AnalysisOptions::final_window_secs`] (1 s) of the repeat; its
//!   **median** and **standard deviation** (sample, n − 1) over the repeats.
//! - **Error**: median final occlusion − target (signed, in occlusion).
//! - **Settling time**: [`rispa_core::analysis::settling_time_secs`] with the
//!   2 % band (of the step size) after the last change of the reference,
//!   measured against the repeat's *final value* (the usual definition: a
//!   steady-state error does not make a response "unsettled"); median over
//!   the repeats that settle. Beside it, labelled, the same against the
//!   *target* (None while a steady-state error exceeds the band).
//! - **Tracking** (a reference still moving at the end, e.g. the peristaltic
//!   sine), of the error e = measurement − reference:
//!   - the *bias*: the mean of e over every valid sample of every repeat;
//!   - the *tracking error's standard deviation over time*: the standard
//!     deviation of e over all those samples (the bias taken out), and its
//!     RMS (the bias left in);
//!   - the *spread over repeats*: at each tick of the repeat the standard
//!     deviation of the measurement across the repeats, then the RMS of that
//!     over the ticks. The paper repeated every experiment 10 times "to
//!     realize the median and the standard deviation" and plotted the
//!     medians; its sine figures (8 / 2.5 / 1.7 % at 40 / 60 / 80 %, "similar
//!     to the symmetrical results in Figure 9b", i.e. the repeats' scatter)
//!     are read as this spread over repeats, not as a tracking error.
//! - **Nonlinear region**: flagged when the target (for a moving reference,
//!   its lowest value) is below 35 % occlusion, or the pressure holding it
//!   (median final command; for a moving reference, the lowest command) is
//!   below −10 kPa: there the bellows unfold and the linear model does not hold.

use std::path::Path;

use rispa_core::analysis::settling_time_secs;
use rispa_mcap::{Phase, Recording, Stamped};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// What the analysis counts as final, settled and nonlinear.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AnalysisOptions {
    /// Window at the end of each repeat averaged into the final occlusion (s).
    pub final_window_secs: f64,
    /// Settling band, as a fraction of the step size.
    pub settling_band: f64,
    /// Targets below this occlusion are in the nonlinear region.
    pub nonlinear_occlusion: f64,
    /// Hold pressures below this (kPa) are in the nonlinear region.
    pub nonlinear_pressure_kpa: f64,
}

impl Default for AnalysisOptions {
    fn default() -> Self {
        Self {
            final_window_secs: rispa_core::defaults::FINAL_WINDOW_SECS,
            settling_band: rispa_core::defaults::SETTLING_BAND,
            nonlinear_occlusion: rispa_core::defaults::NONLINEAR_OCCLUSION,
            nonlinear_pressure_kpa: rispa_core::units::pa_to_kpa(
                rispa_core::defaults::NONLINEAR_PRESSURE_PA,
            ),
        }
    }
}

/// Statistics of one signal (measured, or the truth) for one SPA over the repeats.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SignalStats {
    /// Final occlusion per repeat.
    pub final_occlusion: Vec<f64>,
    /// Their median.
    pub final_median: f64,
    /// Their standard deviation (0 with one repeat).
    pub final_std: f64,
    /// Median final occlusion − target.
    pub error: f64,
    /// Median settling time against the final value, over the repeats that settle (s).
    pub settling_time_secs: Option<f64>,
    /// Repeats that settled inside the band around their final value.
    pub settled_repeats: usize,
    /// Median settling time against the target, over the repeats that reach its band (s).
    pub settling_to_target_secs: Option<f64>,
    /// Repeats that settled inside the band around the target.
    pub settled_to_target_repeats: usize,
    /// Mean of measurement − reference over all samples (moving references only).
    pub tracking_bias: Option<f64>,
    /// Standard deviation over time of measurement − reference, all samples (moving references only).
    pub tracking_error_std: Option<f64>,
    /// RMS of measurement − reference over all samples.
    pub tracking_error_rms: f64,
    /// Standard deviation across repeats at each tick, RMS over the ticks
    /// (moving references with two or more repeats): what the paper's sine
    /// figures quote.
    pub repeat_spread: Option<f64>,
}

/// One row of the table: an SPA and its target.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpaRow {
    /// The SPA.
    pub spa: usize,
    /// The reference at the end of the repeats (median).
    pub target: f64,
    /// Whether the reference still moves at the end (a wave rather than a step).
    pub moving: bool,
    /// Median over repeats of the final command (kPa).
    pub hold_pressure_kpa: f64,
    /// Whether the target lies in the nonlinear region.
    pub nonlinear: bool,
    /// The measured occlusion's statistics.
    pub measured: SignalStats,
    /// The mock rig's ground truth, when the file has it.
    pub truth: Option<SignalStats>,
}

/// The whole analysis of a recording.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Analysis {
    /// The file.
    pub file: String,
    /// The SPA count.
    pub n_spas: usize,
    /// The complete repeats, the ones the statistics are over.
    pub repeats: usize,
    /// Repeats with every trajectory tick recorded (the same as `repeats`).
    pub complete_repeats: usize,
    /// Repeats that were cut short (a signal, a fault): left out of the statistics.
    pub incomplete_repeats: usize,
    /// Where the measurement came from.
    pub measurement: String,
    /// What the occlusion means.
    pub occlusion_metric: String,
    /// The settings.
    pub options: AnalysisOptions,
    /// One per SPA with a measurement (dropped-out SPAs are in [`Analysis::dropped_out_spas`]).
    pub rows: Vec<SpaRow>,
    /// SPAs with a reference but no valid measurement in any complete repeat
    /// (a sensor that dropped out): listed, marked, and left out of the summary.
    pub dropped_out_spas: Vec<usize>,
    /// How many SPAs the summary (medians and maxima over SPAs) is taken over: the rows'.
    pub summary_spas: usize,
    /// Median over SPAs of |error| (measured).
    pub median_abs_error: f64,
    /// Largest |error| over SPAs (measured).
    pub max_abs_error: f64,
    /// Median over SPAs of |error| of the truth, when present.
    pub truth_median_abs_error: Option<f64>,
    /// Median over SPAs of the spread over repeats (moving references).
    pub median_repeat_spread: Option<f64>,
    /// Median over SPAs of the tracking error's standard deviation over time (moving references).
    pub median_tracking_std: Option<f64>,
    /// Median over SPAs of the tracking bias (moving references).
    pub median_tracking_bias: Option<f64>,
    /// Whether any row is in the nonlinear region.
    pub nonlinear: bool,
    /// The control mode of the replay (from the metadata), if known.
    pub control: Option<String>,
}

pub fn median(values: &[f64]) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let n = sorted.len();
    if n % 2 == 1 {
        sorted[n / 2]
    } else {
        0.5 * (sorted[n / 2 - 1] + sorted[n / 2])
    }
}

pub fn std_dev(values: &[f64]) -> f64 {
    let n = values.len();
    if n < 2 {
        return 0.0;
    }
    let mean = values.iter().sum::<f64>() / n as f64;
    (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
}

/// One repeat's series for one SPA: times from the repeat's start (s), reference, measurement.
struct Series {
    times_secs: Vec<f64>,
    reference: Vec<f64>,
    measured: Vec<f64>,
}

/// (time ns, values, valid) of a topic, for one repeat.
type Rows<'a> = Vec<(u64, &'a [f64], Option<&'a [bool]>)>;

/// The trajectory-phase messages of repeat `wanted` (messages without a
/// repeat count as repeat 0; rest and settle are left out).
fn by_repeat<'a, T>(
    messages: &'a [Stamped<T>],
    tag: impl Fn(&T) -> (Option<u32>, Option<Phase>),
    values: impl Fn(&'a T) -> (&'a [f64], Option<&'a [bool]>),
    wanted: u32,
) -> Rows<'a> {
    messages
        .iter()
        .filter(|m| {
            let (repeat, phase) = tag(&m.data);
            Phase::is_trajectory(phase) && repeat.unwrap_or(0) == wanted
        })
        .map(|m| {
            let (v, valid) = values(&m.data);
            (m.timestamp.to_nanos(), v, valid)
        })
        .collect()
}

/// Pairs measurements with the reference in force at their time.
fn series(reference: &Rows<'_>, measured: &Rows<'_>, spa: usize, start_ns: u64) -> Series {
    let mut out = Series {
        times_secs: Vec::new(),
        reference: Vec::new(),
        measured: Vec::new(),
    };
    for &(time_ns, values, valid) in measured {
        if valid.is_some_and(|v| !v.get(spa).copied().unwrap_or(true)) {
            continue;
        }
        let k = reference.partition_point(|r| r.0 <= time_ns);
        if k == 0 {
            continue;
        }
        out.times_secs.push(rispa_core::units::nanos_to_secs(
            time_ns.saturating_sub(start_ns),
        ));
        out.reference.push(reference[k - 1].1[spa]);
        out.measured.push(values[spa]);
    }
    out
}

/// The statistics of one signal over `per_repeat` against `target`; a
/// `moving` reference is tracked, a step's settling is timed.
fn stats(
    per_repeat: &[Series],
    target: f64,
    moving: bool,
    options: &AnalysisOptions,
) -> SignalStats {
    let mut finals = Vec::new();
    let mut settling = Vec::new();
    let mut to_target = Vec::new();
    let mut errors = Vec::new();
    // Measurements by tick (time since the repeat's start, in ms) across repeats.
    let mut by_tick: std::collections::BTreeMap<i64, Vec<f64>> = Default::default();
    for s in per_repeat {
        let Some(&end) = s.times_secs.last() else {
            continue;
        };
        let final_value = final_value(s, end, options.final_window_secs);
        finals.push(final_value);
        errors.extend(s.measured.iter().zip(&s.reference).map(|(m, r)| m - r));
        for (t, m) in s.times_secs.iter().zip(&s.measured) {
            by_tick
                .entry((t * 1e3).round() as i64)
                .or_default()
                .push(*m);
        }
        if !moving {
            let (to_final, to_last_reference) = settling_times(s, target, final_value, options);
            settling.extend(to_final);
            to_target.extend(to_last_reference);
        }
    }
    let repeat_spread = repeat_spread(&by_tick, moving);
    let optional_median = |v: &[f64]| (!v.is_empty()).then(|| median(v));
    let final_median = median(&finals);
    let tracking_error_rms =
        (errors.iter().map(|e| e * e).sum::<f64>() / errors.len().max(1) as f64).sqrt();
    SignalStats {
        final_std: std_dev(&finals),
        final_median,
        error: final_median - target,
        settled_repeats: settling.len(),
        settling_time_secs: optional_median(&settling),
        settled_to_target_repeats: to_target.len(),
        settling_to_target_secs: optional_median(&to_target),
        tracking_bias: moving.then(|| errors.iter().sum::<f64>() / errors.len().max(1) as f64),
        tracking_error_std: moving.then(|| std_dev(&errors)),
        tracking_error_rms,
        repeat_spread,
        final_occlusion: finals,
    }
}

/// The mean measurement of `s` over the last `window_secs` before `end_secs`.
fn final_value(s: &Series, end_secs: f64, window_secs: f64) -> f64 {
    let window: Vec<f64> = s
        .times_secs
        .iter()
        .zip(&s.measured)
        .filter(|(t, _)| in_window(**t, end_secs, window_secs))
        .map(|(_, m)| *m)
        .collect();
    window.iter().sum::<f64>() / window.len().max(1) as f64
}

/// The settling times (s) of a step's series `s` after its last reference
/// change: towards `final_value`, and towards the last reference (`target`
/// where it has none); None where it does not settle.
fn settling_times(
    s: &Series,
    target: f64,
    final_value: f64,
    options: &AnalysisOptions,
) -> (Option<f64>, Option<f64>) {
    let last_reference = *s.reference.last().unwrap_or(&target);
    let step = s
        .reference
        .iter()
        .rposition(|&r| (r - last_reference).abs() > 1e-12)
        .map_or(0, |k| k + 1);
    // step ≤ len − 1: the last reference never differs from itself.
    let step_time = s.times_secs[step];
    let settle = |towards: f64| {
        settling_time_secs(
            &s.times_secs,
            &s.measured,
            towards,
            step_time,
            options.settling_band,
        )
    };
    (settle(final_value), settle(last_reference))
}

/// The RMS over ticks of the spread across repeats (ticks seen in two or more
/// repeats), for a moving reference.
fn repeat_spread(by_tick: &std::collections::BTreeMap<i64, Vec<f64>>, moving: bool) -> Option<f64> {
    let variances: Vec<f64> = by_tick
        .values()
        .filter(|v| v.len() >= 2)
        .map(|v| std_dev(v).powi(2))
        .collect();
    (moving && !variances.is_empty())
        .then(|| (variances.iter().sum::<f64>() / variances.len() as f64).sqrt())
}

/// Where the measurement comes from, and whether it is the sensors.
fn measurement_source(
    recording: &Recording,
    bad: impl Fn(&str) -> Error,
) -> Result<(String, bool)> {
    if !recording.sensors.is_empty() {
        let calibrated = recording
            .metadata
            .get(rispa_mcap::RISPA_METADATA)
            .and_then(|m| m.get("occlusion_source"))
            .is_none_or(|s| !s.contains("UNCALIBRATED"));
        let text = if calibrated {
            "/rispa/sensors (calibrated occlusion)"
        } else {
            "/rispa/sensors (UNCALIBRATED: nominal sensor law)"
        };
        Ok((text.to_string(), true))
    } else if !recording.state.is_empty() {
        Ok(("/rispa/state (model)".to_string(), false))
    } else {
        Err(bad(
            "no /rispa/sensors or /rispa/state messages: nothing measured",
        ))
    }
}

/// One SPA's row over `repeats`, None when no repeat has a reference for it.
fn spa_row(
    recording: &Recording,
    spa: usize,
    repeats: &[u32],
    use_sensors: bool,
    options: &AnalysisOptions,
) -> Option<SpaRow> {
    let has_truth = !recording.truth.is_empty();
    let mut gathered = SpaSeries::default();
    for &repeat in repeats {
        gathered.add_repeat(recording, spa, repeat, use_sensors, options);
    }
    let SpaSeries {
        measured_series,
        truth_series,
        hold,
        lowest_command,
        targets,
        lowest_reference,
        moving,
    } = gathered;
    if targets.is_empty() {
        return None;
    }
    let target = median(&targets);
    let hold_pressure_kpa = median(&hold);
    let nonlinear = if moving {
        lowest_reference < options.nonlinear_occlusion
            || lowest_command < options.nonlinear_pressure_kpa
    } else {
        target < options.nonlinear_occlusion || hold_pressure_kpa < options.nonlinear_pressure_kpa
    };
    Some(SpaRow {
        spa,
        target,
        moving,
        hold_pressure_kpa,
        nonlinear,
        measured: stats(&measured_series, target, moving, options),
        truth: has_truth.then(|| stats(&truth_series, target, moving, options)),
    })
}

/// One SPA's series and what its row needs of them, gathered repeat by repeat.
struct SpaSeries {
    /// The measurement against the reference, per repeat with a reference.
    measured_series: Vec<Series>,
    /// The mock rig's truth against the reference, likewise (when recorded).
    truth_series: Vec<Series>,
    /// The last command of each repeat (kPa).
    hold: Vec<f64>,
    /// The lowest command of any repeat (kPa).
    lowest_command: f64,
    /// The last reference of each repeat.
    targets: Vec<f64>,
    /// The lowest reference of any repeat.
    lowest_reference: f64,
    /// Whether the reference still moves in some repeat's final window.
    moving: bool,
}

impl Default for SpaSeries {
    fn default() -> Self {
        SpaSeries {
            measured_series: Vec::new(),
            truth_series: Vec::new(),
            hold: Vec::new(),
            lowest_command: f64::INFINITY,
            targets: Vec::new(),
            lowest_reference: f64::INFINITY,
            moving: false,
        }
    }
}

impl SpaSeries {
    /// Adds SPA `spa`'s series of `repeat` (nothing when it has no reference).
    fn add_repeat(
        &mut self,
        recording: &Recording,
        spa: usize,
        repeat: u32,
        use_sensors: bool,
        options: &AnalysisOptions,
    ) {
        let reference = by_repeat(
            &recording.reference,
            |d| (d.repeat, d.phase),
            |d| (&d.occlusion[..], None),
            repeat,
        );
        let Some(&(start_ns, _, _)) = reference.first() else {
            return;
        };
        let measured = measured_rows(recording, repeat, use_sensors);
        let s = series(&reference, &measured, spa, start_ns);
        if let (Some(&end), Some(&last)) = (s.times_secs.last(), s.reference.last()) {
            self.moving |= s
                .times_secs
                .iter()
                .zip(&s.reference)
                .any(|(t, r)| *t >= end - options.final_window_secs && (r - last).abs() > 1e-9);
            self.targets.push(last);
            self.lowest_reference = s
                .reference
                .iter()
                .copied()
                .fold(self.lowest_reference, f64::min);
        }
        self.measured_series.push(s);
        if !recording.truth.is_empty() {
            let truth = by_repeat(
                &recording.truth,
                |d| (d.repeat, d.phase),
                |d| (&d.occlusion[..], None),
                repeat,
            );
            self.truth_series
                .push(series(&reference, &truth, spa, start_ns));
        }
        let commands: Vec<f64> = recording
            .command
            .iter()
            .filter(|m| Phase::is_trajectory(m.data.phase) && m.data.repeat.unwrap_or(0) == repeat)
            .map(|m| m.data.pressure_kpa[spa])
            .collect();
        if let Some(&last) = commands.last() {
            self.hold.push(last);
        }
        self.lowest_command = commands.iter().copied().fold(self.lowest_command, f64::min);
    }
}

/// The measured rows of `repeat`: the sensors' (with their validity), or the
/// model state's.
fn measured_rows(recording: &Recording, repeat: u32, use_sensors: bool) -> Rows<'_> {
    if use_sensors {
        by_repeat(
            &recording.sensors,
            |d| (d.repeat, d.phase),
            |d| (&d.occlusion[..], d.valid.as_deref()),
            repeat,
        )
    } else {
        by_repeat(
            &recording.state,
            |d| (d.repeat, d.phase),
            |d| (&d.occlusion[..], None),
            repeat,
        )
    }
}

/// The repeats whose trajectory was recorded to its last tick, and how many
/// were not. The tick count per repeat is the recording's `ticks_per_repeat`
/// (older files: the longest repeat's). A file without repeats (a generated
/// trajectory) is one complete repeat 0.
fn complete_repeats(recording: &Recording) -> (Vec<u32>, usize) {
    let mut repeats = recording.repeats();
    if repeats.is_empty() {
        return (vec![0], 0);
    }
    let ticks = |repeat: u32| {
        recording
            .command
            .iter()
            .filter(|m| m.data.repeat == Some(repeat) && Phase::is_trajectory(m.data.phase))
            .count()
    };
    let expected = recording
        .metadata
        .get(rispa_mcap::RISPA_METADATA)
        .and_then(|m| m.get("ticks_per_repeat"))
        .and_then(|t| t.parse::<usize>().ok())
        .unwrap_or_else(|| repeats.iter().map(|&r| ticks(r)).max().unwrap_or(0));
    let before = repeats.len();
    repeats.retain(|&r| expected > 0 && ticks(r) >= expected);
    let incomplete = before - repeats.len();
    (repeats, incomplete)
}

/// Analyses a recording (see the [module docs](self) for the definitions).
///
/// # Errors
/// [`Error::Trajectory`] when the file has no reference or no measurement to compare.
pub fn analyze(recording: &Recording, options: &AnalysisOptions) -> Result<Analysis> {
    let file = recording.path.display().to_string();
    let bad = |why: &str| Error::Trajectory(format!("{file}: {why}"));
    if recording.reference.is_empty() && !recording.sensors.is_empty() {
        return Err(bad(
            "no complete repeat: the run stopped before its first trajectory tick, in a rest or settle (the recording's /rispa/log says why)",
        ));
    }
    if recording.reference.is_empty() {
        return Err(bad(
            "no /rispa/reference messages: nothing to compare the occlusion with",
        ));
    }
    let n = recording.n_spas.unwrap_or(0);
    let (measurement, use_sensors) = measurement_source(recording, bad)?;
    let (repeats, incomplete) = complete_repeats(recording);
    if repeats.is_empty() {
        return Err(bad(&format!(
            "no complete repeat: {incomplete} repeat(s) were cut short before their last trajectory tick (the recording's /rispa/log says why)"
        )));
    }
    check_final_window(recording, &repeats, options)?;
    let mut rows = Vec::new();
    let mut dropped_out_spas = Vec::new();
    for spa in 0..n {
        match spa_row(recording, spa, &repeats, use_sensors, options) {
            Some(row) => rows.push(row),
            None => dropped_out_spas.push(spa),
        }
    }
    if rows.is_empty() {
        return Err(bad("no SPA has both a reference and a measurement"));
    }
    let abs_errors: Vec<f64> = rows.iter().map(|r| r.measured.error.abs()).collect();
    let truth_errors: Vec<f64> = rows
        .iter()
        .filter_map(|r| r.truth.as_ref())
        .map(|t| t.error.abs())
        .collect();
    let control = recording
        .metadata
        .get(rispa_mcap::RISPA_METADATA)
        .and_then(|m| m.get("control"))
        .and_then(|c| serde_json::from_str::<serde_json::Value>(c).ok())
        .and_then(|v| v.get("kind").and_then(|k| k.as_str()).map(str::to_string));
    let median_of = |pick: &dyn Fn(&SignalStats) -> Option<f64>| {
        let values: Vec<f64> = rows.iter().filter_map(|r| pick(&r.measured)).collect();
        (!values.is_empty()).then(|| median(&values))
    };
    let median_repeat_spread = median_of(&|m| m.repeat_spread);
    let median_tracking_std = median_of(&|m| m.tracking_error_std);
    let median_tracking_bias = median_of(&|m| m.tracking_bias);
    Ok(Analysis {
        file,
        median_repeat_spread,
        median_tracking_std,
        median_tracking_bias,
        n_spas: n,
        repeats: repeats.len(),
        complete_repeats: repeats.len(),
        incomplete_repeats: incomplete,
        measurement,
        occlusion_metric: rispa_core::defaults::OCCLUSION_METRIC.into(),
        options: options.clone(),
        median_abs_error: median(&abs_errors),
        max_abs_error: abs_errors.iter().copied().fold(0.0, f64::max),
        truth_median_abs_error: (!truth_errors.is_empty()).then(|| median(&truth_errors)),
        nonlinear: rows.iter().any(|r| r.nonlinear),
        summary_spas: rows.len(),
        rows,
        dropped_out_spas,
        control,
    })
}

/// The trajectory's length of one complete repeat (s) and its tick period
/// (s), from the commands of the first one; None without two commands.
fn repeat_span_secs(recording: &Recording, repeats: &[u32]) -> Option<(f64, f64)> {
    let first = *repeats.first()?;
    let times: Vec<u64> = recording
        .command
        .iter()
        .filter(|m| Phase::is_trajectory(m.data.phase) && m.data.repeat.unwrap_or(0) == first)
        .map(|m| m.timestamp.to_nanos())
        .collect();
    let (&start, &end) = (times.first()?, times.last()?);
    (times.len() >= 2 && end > start).then(|| {
        let span_secs = rispa_core::units::nanos_to_secs(end - start);
        (span_secs, span_secs / (times.len() - 1) as f64)
    })
}

/// The final window must hold at least one tick and leave out the start of
/// the repeat: in [period, length of a repeat's trajectory).
fn check_final_window(
    recording: &Recording,
    repeats: &[u32],
    options: &AnalysisOptions,
) -> Result<()> {
    let Some((span_secs, period_secs)) = repeat_span_secs(recording, repeats) else {
        return Ok(());
    };
    let window = options.final_window_secs;
    if window >= period_secs - 1e-9 && window < span_secs {
        return Ok(());
    }
    Err(Error::Options(format!(
        "`final_window_secs` = {} is not allowed: give a window of at least one tick ({} s) and shorter than a repeat's trajectory ({} s), so the final value is not the mean of the whole repeat",
        rispa_core::error::compact(window),
        rispa_core::error::compact(period_secs),
        rispa_core::error::compact(span_secs),
    )))
}

/// Reads the recording at `path` and analyses it.
///
/// # Errors
/// The reader's and [`analyze`]'s errors; [`Error::Options`] for a
/// non-positive final window.
pub fn analyze_file(path: impl AsRef<Path>, options: &AnalysisOptions) -> Result<Analysis> {
    if !(options.final_window_secs.is_finite() && options.final_window_secs > 0.0) {
        return Err(Error::Options(format!(
            "`final_window_secs` = {} is not allowed: give a positive window (s)",
            rispa_core::error::compact(options.final_window_secs)
        )));
    }
    let recording = rispa_mcap::read(path.as_ref())?;
    analyze(&recording, options)
}

/// Whether a sample at `time_secs` lies in the final window of one at
/// `end_secs` (shared with the running [`crate::final_error::FinalErrors`]).
pub(crate) fn in_window(time_secs: f64, end_secs: f64, window_secs: f64) -> bool {
    time_secs >= end_secs - window_secs - 1e-9
}

#[cfg(test)]
#[allow(clippy::too_many_lines)] // a test spells out its cases in full
mod tests {
    use super::*;
    use crate::final_error::FinalErrors;

    /// A two-repeat rig recording of six SPAs, built by hand at 10 Hz with
    /// 2 s of trajectory per repeat, a rest and a settle before each, and a
    /// third repeat cut after 5 of its 20 ticks. Per SPA:
    /// 0. a step 0.2 → 0.5 at tick 5, measured at 0.2, 0.3, 0.4 on ticks
    ///    5–7 and from tick 8 at 0.51 (repeat 0) or 0.52 (repeat 1), with a
    ///    dropout on tick 15 whose stale value reads 0.99; commands 50 + k kPa;
    /// 1. a ramp 0.30 + 0.01 k, measured 0.02 above; commands k kPa;
    /// 2. a ramp 0.40 + 0.01 k, measured on it; commands 20 + k kPa;
    /// 3. held at exactly the nonlinear thresholds: 0.35 at −10 kPa;
    /// 4. a ramp from exactly those thresholds: 0.35 + 0.01 k at −10 + k kPa;
    /// 5. held at 0.30 (below the nonlinear occlusion) at 50 kPa.
    ///
    /// The rest (0.9 referenced, 0.0 measured, −80 kPa) and settle phases
    /// must not count.
    fn hand_built_recording() -> Recording {
        use rispa_mcap::messages::{Command, Reference, Sensors, Timestamp};
        let n = 6;
        let mut recording = Recording {
            n_spas: Some(n),
            ..Recording::default()
        };
        recording.metadata.insert(
            rispa_mcap::RISPA_METADATA.to_string(),
            [
                ("ticks_per_repeat", "20"),
                ("occlusion_source", "nominal sensor law (UNCALIBRATED)"),
            ]
            .into_iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect(),
        );
        let mut tick = |time_ns: u64,
                        repeat: u32,
                        phase: Phase,
                        reference: [f64; 6],
                        measured: [f64; 6],
                        valid: [bool; 6],
                        kpa: [f64; 6]| {
            let timestamp = Timestamp::from_nanos(time_ns);
            recording.reference.push(Stamped {
                timestamp,
                data: Reference {
                    occlusion: reference.to_vec(),
                    displacement_mm: vec![0.0; n],
                    repeat: Some(repeat),
                    phase: Some(phase),
                },
            });
            recording.command.push(Stamped {
                timestamp,
                data: Command {
                    pressure_kpa: kpa.to_vec(),
                    repeat: Some(repeat),
                    phase: Some(phase),
                },
            });
            recording.sensors.push(Stamped {
                timestamp,
                data: Sensors {
                    counts: vec![0; n],
                    occlusion: measured.to_vec(),
                    pressure_kpa: kpa.to_vec(),
                    valid: Some(valid.to_vec()),
                    repeat: Some(repeat),
                    phase: Some(phase),
                },
            });
        };
        for repeat in 0..3u32 {
            let repeat_ns = 1_000_000_000_000 + u64::from(repeat) * 10_000_000_000;
            for k in 0..5u64 {
                let phase = if k < 4 { Phase::Rest } else { Phase::Settle };
                tick(
                    repeat_ns + k * 500_000_000,
                    repeat,
                    phase,
                    [0.9; 6],
                    [0.0; 6],
                    [true; 6],
                    [-80.0; 6],
                );
            }
            let ticks = if repeat == 2 { 5 } else { 20 };
            for k in 0..ticks {
                let time_ns = repeat_ns + 3_000_000_000 + k * 100_000_000;
                let kf = k as f64;
                let step = if k < 5 { 0.2 } else { 0.5 };
                let spa0 = match k {
                    0..=5 => 0.2,
                    6 => 0.3,
                    7 => 0.4,
                    15 => 0.99,
                    _ => 0.51 + 0.01 * f64::from(repeat),
                };
                let ramp1 = 0.30 + 0.01 * kf;
                let ramp2 = 0.40 + 0.01 * kf;
                let ramp4 = 0.35 + 0.01 * kf;
                tick(
                    time_ns,
                    repeat,
                    Phase::Trajectory,
                    [step, ramp1, ramp2, 0.35, ramp4, 0.30],
                    [spa0, ramp1 + 0.02, ramp2, 0.35, ramp4, 0.30],
                    [k != 15, true, true, true, true, true],
                    [50.0 + kf, kf, 20.0 + kf, -10.0, -10.0 + kf, 50.0],
                );
            }
        }
        recording
    }

    #[test]
    fn a_recording_is_analysed_over_its_complete_repeats_and_trajectory_ticks() {
        let a = analyze(&hand_built_recording(), &AnalysisOptions::default()).unwrap();
        assert_eq!(
            (a.repeats, a.complete_repeats, a.incomplete_repeats),
            (2, 2, 1)
        );
        assert!(
            a.measurement.contains("/rispa/sensors") && a.measurement.contains("UNCALIBRATED"),
            "{}",
            a.measurement
        );
        assert_eq!(a.rows.len(), 6);
        let close = |got: f64, want: f64| (got - want).abs() < 1e-12;

        // The step: the dropout's stale 0.99 and the rest's 0.0 left out.
        let step = &a.rows[0];
        assert!(!step.moving && close(step.target, 0.5), "{step:?}");
        let m = &step.measured;
        assert!(
            close(m.final_occlusion[0], 0.51) && close(m.final_occlusion[1], 0.52),
            "{m:?}"
        );
        assert_eq!(m.final_occlusion.len(), 2);
        assert!(
            close(m.final_median, 0.515) && close(m.error, 0.015),
            "{m:?}"
        );
        // Enters the 2 % band for good at tick 8, three ticks after the step at tick 5.
        assert_eq!(m.settled_repeats, 2);
        assert!(close(m.settling_time_secs.unwrap(), 0.3), "{m:?}");
        assert!(close(step.hold_pressure_kpa, 69.0), "{step:?}");
        assert!(!step.nonlinear, "{step:?}");

        // The ramps move in the final window; one dips below the nonlinear occlusion.
        let (low, high) = (&a.rows[1], &a.rows[2]);
        assert!(low.moving && high.moving, "{low:?} {high:?}");
        assert!(low.nonlinear, "{low:?}");
        assert!(!high.nonlinear, "{high:?}");
        assert!(close(low.measured.tracking_bias.unwrap(), 0.02), "{low:?}");
        assert!(close(high.measured.tracking_error_rms, 0.0), "{high:?}");
        assert_eq!(low.measured.settling_time_secs, None);

        // Exactly at the thresholds is not below them.
        let held = &a.rows[3];
        assert!(!held.moving && close(held.target, 0.35) && close(held.hold_pressure_kpa, -10.0));
        assert!(!held.nonlinear, "{held:?}");
        let (from_thresholds, below) = (&a.rows[4], &a.rows[5]);
        assert!(
            from_thresholds.moving && !from_thresholds.nonlinear,
            "{from_thresholds:?}"
        );
        // Below one threshold is enough.
        assert!(!below.moving && below.nonlinear, "{below:?}");
        assert!(a.nonlinear);
        // The summary lines: medians over the rows that have the figure.
        // A ramp's final value is the mean over the 1 s window, its midpoint:
        // 0.05 below its end, so |error| is 0.015, 0.03, 0.05, 0, 0.05 and 0;
        // the three ramps' tracking biases are 0.02, 0 and 0.
        assert!(close(a.median_tracking_bias.unwrap(), 0.0), "{a:?}");
        assert!(close(a.median_repeat_spread.unwrap(), 0.0), "{a:?}");
        assert!(
            close(a.median_abs_error, 0.0225) && close(a.max_abs_error, 0.05),
            "{a:?}"
        );
    }

    #[test]
    fn the_final_errors_accumulated_tick_by_tick_are_the_analysis_ones() {
        let recording = hand_built_recording();
        let a = analyze(&recording, &AnalysisOptions::default()).unwrap();
        let mut errors = FinalErrors::new(6, &AnalysisOptions::default());
        let mut current = 0;
        // The complete repeats' trajectory ticks, as a replay would feed them.
        for (reference, sensors) in recording.reference.iter().zip(&recording.sensors) {
            let repeat = reference.data.repeat.unwrap_or(0);
            if repeat >= 2 || !Phase::is_trajectory(reference.data.phase) {
                continue;
            }
            if repeat != current {
                errors.end_repeat();
                current = repeat;
            }
            errors.reference(reference.timestamp.to_nanos(), &reference.data.occlusion);
            errors.measured(
                sensors.timestamp.to_nanos(),
                &sensors.data.occlusion,
                sensors.data.valid.as_deref(),
            );
        }
        errors.end_repeat();
        assert_eq!(errors.median_abs_error(), Some(a.median_abs_error));
        assert!(a.median_abs_error > 0.0, "{a:?}");
    }

    #[test]
    fn the_measurement_is_the_sensors_else_the_model_state_and_the_truth_when_recorded() {
        use rispa_mcap::messages::State;
        let options = AnalysisOptions::default();
        let with_sensors = hand_built_recording();
        assert!(analyze(&with_sensors, &options)
            .unwrap()
            .rows
            .iter()
            .all(|r| r.truth.is_none()));

        // The mock's truth, where it was recorded, gets its own statistics.
        let state_of = |m: &Stamped<rispa_mcap::messages::Sensors>, occlusion: Vec<f64>| Stamped {
            timestamp: m.timestamp,
            data: State {
                occlusion,
                repeat: m.data.repeat,
                phase: m.data.phase,
                ..State::default()
            },
        };
        let mut with_truth = with_sensors.clone();
        with_truth.truth = with_sensors
            .sensors
            .iter()
            .zip(&with_sensors.reference)
            .map(|(m, r)| state_of(m, r.data.occlusion.clone()))
            .collect();
        let a = analyze(&with_truth, &options).unwrap();
        let truth = a.rows[0].truth.as_ref().expect("the truth's statistics");
        assert!((truth.final_median - 0.5).abs() < 1e-12, "{truth:?}");
        // |final − target| of the truth: 0 (step), 0.05 (the three ramps, as above), 0 (held).
        assert!(
            (a.truth_median_abs_error.unwrap() - 0.025).abs() < 1e-12,
            "{a:?}"
        );

        // Without sensors: the model's state (a generated trajectory).
        let mut model = with_sensors.clone();
        model.state = with_sensors
            .sensors
            .iter()
            .map(|m| state_of(m, m.data.occlusion.clone()))
            .collect();
        model.sensors.clear();
        let a = analyze(&model, &options).unwrap();
        assert_eq!(a.measurement, "/rispa/state (model)");
        // A state has no dropout mask: the stale 0.99 of tick 15 counts now.
        assert!(a.rows[0].measured.final_occlusion[0] > 0.51 + 1e-3, "{a:?}");

        // Calibrated sensors say so; nothing measured is refused.
        let mut calibrated = with_sensors.clone();
        calibrated.metadata.clear();
        let a = analyze(&calibrated, &options).unwrap();
        assert_eq!(a.measurement, "/rispa/sensors (calibrated occlusion)");
        model.state.clear();
        let error = analyze(&model, &options).unwrap_err();
        assert!(error.to_string().contains("nothing measured"), "{error}");
    }

    #[test]
    fn a_step_on_the_last_sample_has_not_settled() {
        // With a final window shorter than a tick, a set-point change on the
        // very last sample still counts as a step (not as motion): measured
        // from there (the last index the step time can take), nothing has
        // settled yet.
        let times_secs: Vec<f64> = (0..11).map(|k| f64::from(k) * 0.1).collect();
        let mut reference = vec![0.2; 11];
        reference[10] = 0.5;
        let options = AnalysisOptions {
            final_window_secs: 0.05,
            ..AnalysisOptions::default()
        };
        let s = stats(
            &[series_of(&times_secs, &reference, &[0.2; 11])],
            0.5,
            false,
            &options,
        );
        assert_eq!(
            (s.settled_repeats, s.settled_to_target_repeats),
            (0, 0),
            "{s:?}"
        );
        assert_eq!(s.final_occlusion, vec![0.2]);
    }

    #[test]
    fn a_run_stopped_before_its_first_trajectory_tick_has_no_complete_repeat() {
        // Only the rests and settles were recorded, and no tick count is known.
        let mut recording = hand_built_recording();
        recording.metadata.clear();
        recording
            .reference
            .retain(|m| m.data.phase != Some(Phase::Trajectory));
        recording
            .command
            .retain(|m| m.data.phase != Some(Phase::Trajectory));
        recording
            .sensors
            .retain(|m| m.data.phase != Some(Phase::Trajectory));
        let error = analyze(&recording, &AnalysisOptions::default()).unwrap_err();
        assert!(
            error
                .to_string()
                .contains("no complete repeat: 3 repeat(s) were cut short"),
            "{error}"
        );
        // Stopped before any reference: the sensors of the rest alone.
        recording.reference.clear();
        let error = analyze(&recording, &AnalysisOptions::default()).unwrap_err();
        assert!(
            error
                .to_string()
                .contains("before its first trajectory tick"),
            "{error}"
        );
        // Nothing at all: not a run that stopped, a file without a reference.
        recording.sensors.clear();
        let error = analyze(&recording, &AnalysisOptions::default()).unwrap_err();
        assert!(
            error.to_string().contains("no /rispa/reference messages"),
            "{error}"
        );
    }

    #[test]
    fn the_final_window_must_be_positive_before_the_file_is_read() {
        let missing = std::env::temp_dir().join("rispa-analysis-no-such-file.mcap");
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let options = AnalysisOptions {
                final_window_secs: bad,
                ..AnalysisOptions::default()
            };
            let error = analyze_file(&missing, &options).unwrap_err();
            assert!(matches!(error, Error::Options { .. }), "{bad}: {error}");
        }
        // A positive window goes on to read the file.
        let error = analyze_file(&missing, &AnalysisOptions::default()).unwrap_err();
        assert!(!matches!(error, Error::Options { .. }), "{error}");
    }

    fn series_of(times: &[f64], reference: &[f64], measured: &[f64]) -> Series {
        Series {
            times_secs: times.to_vec(),
            reference: reference.to_vec(),
            measured: measured.to_vec(),
        }
    }

    #[test]
    fn settling_is_measured_against_the_final_value_and_the_target() {
        // A first-order step to 0.58 of a 0.6 target: a 2 % steady-state error.
        let times: Vec<f64> = (0..200).map(|k| k as f64 * 0.05).collect();
        let reference = vec![0.6; 200];
        let measured: Vec<f64> = times
            .iter()
            .map(|t| 0.2 + 0.38 * (1.0 - (-t / 0.7f64).exp()))
            .collect();
        let stats = stats(
            &[series_of(&times, &reference, &measured)],
            0.6,
            false,
            &AnalysisOptions::default(),
        );
        let settle = stats.settling_time_secs.unwrap();
        assert!((settle - 0.7 * 50f64.ln()).abs() < 0.1, "{settle}");
        // The 2 % band around the target is ±0.008: 0.58 never enters it.
        assert_eq!(stats.settling_to_target_secs, None);
        assert_eq!(
            (stats.settled_repeats, stats.settled_to_target_repeats),
            (1, 0)
        );
    }

    #[test]
    fn tracking_gives_bias_std_over_time_and_spread_over_repeats() {
        let times: Vec<f64> = (0..400).map(|k| k as f64 * 0.05).collect();
        let reference: Vec<f64> = times.iter().map(|t| 0.4 + 0.2 * (0.3 * t).sin()).collect();
        // Repeat r lags by nothing but sits r·1 % above the reference plus a fixed wobble.
        let repeats: Vec<Series> = (0..3)
            .map(|r| {
                let measured: Vec<f64> = reference
                    .iter()
                    .zip(&times)
                    .map(|(x, t)| x + 0.01 * r as f64 + 0.02 * (2.0 * t).sin())
                    .collect();
                series_of(&times, &reference, &measured)
            })
            .collect();
        let s = stats(&repeats, 0.4, true, &AnalysisOptions::default());
        // Bias: the mean offset, 1 %; spread: the 0, 1, 2 % offsets have a standard deviation of 1 %.
        assert!((s.tracking_bias.unwrap() - 0.01).abs() < 1e-3, "{s:?}");
        assert!((s.repeat_spread.unwrap() - 0.01).abs() < 1e-9, "{s:?}");
        // Over time: the wobble (0.02/√2) and the offsets.
        let expected = (0.02f64.powi(2) / 2.0 + 2.0 / 3.0 * 1e-4).sqrt();
        assert!(
            (s.tracking_error_std.unwrap() - expected).abs() < 1e-3,
            "{s:?}"
        );
    }

    /// A step from 0.2 to 0.6 at 1 s, sampled every 10 ms for 15 s.
    fn step_times_and_reference() -> (Vec<f64>, Vec<f64>) {
        let times_secs: Vec<f64> = (0..1500).map(|k| k as f64 * 0.01).collect();
        let reference = times_secs
            .iter()
            .map(|&t| if t < 1.0 - 1e-9 { 0.2 } else { 0.6 })
            .collect();
        (times_secs, reference)
    }

    /// A first-order response to the step with time constant `tau_secs`.
    fn first_order(times_secs: &[f64], tau_secs: f64) -> Vec<f64> {
        times_secs
            .iter()
            .map(|&t| {
                if t < 1.0 - 1e-9 {
                    0.2
                } else {
                    0.6 - 0.4 * (-(t - 1.0) / tau_secs).exp()
                }
            })
            .collect()
    }

    #[test]
    fn settling_time_is_the_median_over_the_repeats_that_settle() {
        let (times_secs, reference) = step_times_and_reference();
        // Settles in τ·ln 50 (the 2 % band of the 0.4 step): 1.56 s, 3.91 s, 0.78 s;
        // the third repeat still swings ±0.1 at its end and never settles.
        let taus_secs = [0.4, 1.0, 0.2];
        let swinging: Vec<f64> = times_secs
            .iter()
            .map(|&t| 0.6 + 0.1 * (2.0 * std::f64::consts::PI * t).cos())
            .collect();
        let repeats = vec![
            series_of(&times_secs, &reference, &first_order(&times_secs, 0.4)),
            series_of(&times_secs, &reference, &first_order(&times_secs, 1.0)),
            series_of(&times_secs, &reference, &swinging),
            series_of(&times_secs, &reference, &first_order(&times_secs, 0.2)),
        ];
        let s = stats(&repeats, 0.6, false, &AnalysisOptions::default());
        assert_eq!((s.settled_repeats, s.settled_to_target_repeats), (3, 3));
        // The median of the three, not their mean (2.09 s) nor the last one's.
        let expected_secs = taus_secs[0] * 50f64.ln();
        let settle_secs = s.settling_time_secs.unwrap();
        assert!((settle_secs - expected_secs).abs() < 0.02, "{s:?}");
        let to_target_secs = s.settling_to_target_secs.unwrap();
        assert!((to_target_secs - expected_secs).abs() < 0.02, "{s:?}");
        // A step is not tracking: no bias, deviation or spread.
        assert_eq!(
            (s.tracking_bias, s.tracking_error_std, s.repeat_spread),
            (None, None, None)
        );
    }

    #[test]
    fn final_occlusion_statistics_are_over_the_repeats() {
        // Each repeat ends on a constant final window; the samples before it do not count.
        let times_secs: Vec<f64> = (0..100).map(|k| k as f64 * 0.05).collect();
        let reference = vec![0.5; 100];
        let repeats: Vec<Series> = [0.50, 0.56, 0.53]
            .iter()
            .map(|&end| {
                let measured: Vec<f64> = times_secs
                    .iter()
                    .map(|&t| if t < 3.5 { 0.1 } else { end })
                    .collect();
                series_of(&times_secs, &reference, &measured)
            })
            .collect();
        let s = stats(&repeats, 0.5, false, &AnalysisOptions::default());
        for (got, want) in s.final_occlusion.iter().zip([0.50, 0.56, 0.53]) {
            assert!((got - want).abs() < 1e-12, "{s:?}");
        }
        assert!((s.final_median - 0.53).abs() < 1e-12, "{s:?}");
        assert!((s.error - 0.03).abs() < 1e-12, "{s:?}");
        // Sample standard deviation of 0.50, 0.56, 0.53: √((0.03² + 0.03²)/2) = 0.03.
        assert!((s.final_std - 0.03).abs() < 1e-12, "{s:?}");
    }

    #[test]
    fn tracking_statistics_match_a_hand_computation() {
        // Two repeats of two samples on a moving reference; the errors are
        // 0.01, −0.03 (repeat 0) and 0.02, 0.04 (repeat 1).
        let times_secs = [0.0, 0.05];
        let reference = [0.40, 0.45];
        let errors = [[0.01, -0.03], [0.02, 0.04]];
        let repeats: Vec<Series> = errors
            .iter()
            .map(|e| {
                let measured = [reference[0] + e[0], reference[1] + e[1]];
                series_of(&times_secs, &reference, &measured)
            })
            .collect();
        let s = stats(&repeats, 0.45, true, &AnalysisOptions::default());
        // Mean 0.01; deviations 0, −0.04, 0.01, 0.03: sample variance 0.0026/3.
        assert!((s.tracking_bias.unwrap() - 0.01).abs() < 1e-12, "{s:?}");
        let std_expected = (0.0026f64 / 3.0).sqrt();
        assert!(
            (s.tracking_error_std.unwrap() - std_expected).abs() < 1e-12,
            "{s:?}"
        );
        // RMS with the bias left in: √((1 + 9 + 4 + 16)·10⁻⁴ / 4).
        assert!(
            (s.tracking_error_rms - (30e-4f64 / 4.0).sqrt()).abs() < 1e-12,
            "{s:?}"
        );
        // Per tick, two repeats differ by 0.01 and 0.07: variances d²/2,
        // their mean, its root.
        let spread_expected = ((0.01f64.powi(2) / 2.0 + 0.07f64.powi(2) / 2.0) / 2.0).sqrt();
        assert!(
            (s.repeat_spread.unwrap() - spread_expected).abs() < 1e-12,
            "{s:?}"
        );
    }

    #[test]
    fn one_repeat_has_no_spread_over_repeats() {
        let times_secs = [0.0, 0.05, 0.10];
        let reference = [0.40, 0.45, 0.50];
        let s = stats(
            &[series_of(&times_secs, &reference, &[0.41, 0.44, 0.52])],
            0.5,
            true,
            &AnalysisOptions::default(),
        );
        assert_eq!(s.repeat_spread, None);
        assert_eq!(s.final_std, 0.0);
        assert!(s.tracking_error_std.unwrap() > 0.0);
    }

    #[test]
    fn median_and_std_are_the_usual_ones() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 2.0, 3.0]), 2.5);
        assert!((std_dev(&[1.0, 2.0, 3.0]) - 1.0).abs() < 1e-15);
        assert_eq!(std_dev(&[5.0]), 0.0);
    }
}
