//! The calibration of a rig: the file, and the fits of each SPA and each
//! sensor to the points of the paper's pressure staircase.
//!
//! The staircase itself runs on a rig (`rispa-lab`'s `staircase`): it holds
//! every channel at −80, −75, …, 140 kPa for 5 s each and takes one sample
//! per step, 4.9 s into it, pairing the set-point, the valve feedback and the
//! raw counts with a *reference* occlusion from an independent measurement
//! ([`ReferenceSource`]): the paper used an electromagnetic tracker on each
//! tip; on the mock rig it is the simulated ground truth. Points measured
//! any other way are fitted by [`fit`] just the same.
//!
//! **The fits** ([`fit`]):
//! - *pressure → occlusion, per SPA*: a monotone piecewise-linear map
//!   through the points (isotonic regression first, so noise cannot make
//!   it fold back). It captures the unfolding region below −10 kPa as it is,
//!   where a straight line (the paper's `cftool` linearisation) cannot.
//!   Reported: the RMS of the isotonic adjustment and the leave-one-out
//!   interpolation error (each interior point predicted from its neighbours),
//!   which is what the map's error between the points looks like.
//! - *counts → occlusion, per sensor*: the inverse-square law of a
//!   reflective proximity sensor, $n = b + a/(d_0 + q)^2$, i.e.
//!   $q = \sqrt{a/(n - b)} - d_0$, fitted by variable projection: for a
//!   given offset $b$ the model is linear in $(\sqrt a, d_0)$, solved by least
//!   squares; the offset is found by a grid and golden-section search. The
//!   residuals are in occlusion. When the law does not fit (RMS residual
//!   over [`SENSOR_MODEL_TOLERANCE`]) a monotone piecewise-linear map
//!   through the points is used instead, and the JSON says so.
//!
//! **The file** ([`Calibration::save`]) is JSON with units in the names
//! (`_kpa`, `_mm`): the rig's identity (so that another rig refuses it), the
//! reference source, the staircase settings, the fits with their residuals,
//! and every staircase point. The staircase's own recording lies next to it
//! ([`staircase_path`]: `cal.staircase.mcap` for `cal.json`).

use rispa_core::error::FileError;
use std::path::{Path, PathBuf};

use rispa_core::defaults;
use rispa_core::static_map::{PiecewiseMap, StaticMap};
use rispa_core::units::{kpa_to_pa, m_to_mm, pa_to_kpa};
use serde::{Deserialize, Serialize};

use rispa_core::identity::RigIdentity;

use crate::error::{Error, Result};

/// The `format` key of a calibration file.
pub const CALIBRATION_FORMAT: &str = "rispa.calibration";
/// The calibration file version this crate writes and reads.
pub const CALIBRATION_VERSION: u32 = 1;
/// Occlusions a calibration may hold: a little past relaxed and past the centre,
/// as a noisy measurement can, but nothing beyond.
pub const OCCLUSION_RANGE: (f64, f64) = (-0.5, 1.5);
/// Largest plausible residual of a fit (occlusion RMS).
pub const RESIDUAL_MAX: f64 = 0.1;
/// Least occlusion an SPA's map must span over the staircase.
pub const SPAN_MIN: f64 = 0.05;
/// Largest RMS residual (occlusion) of the inverse-square sensor law before the piecewise map is used.
pub const SENSOR_MODEL_TOLERANCE: f64 = 0.01;

/// Where the reference occlusion of the staircase points came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ReferenceSource {
    /// The mock rig's simulated tracker: its ground truth with the twin's `[reference]` noise.
    MockTruth,
    /// An external measurement (e.g. an electromagnetic tracker on each tip).
    External,
}

/// One staircase sample, as the JSON holds it (kPa, counts, occlusion ratios).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StaircasePoint {
    /// The step's set-point, the same for every channel (kPa).
    pub pressure_kpa: f64,
    /// Valve feedback per channel at the sample (kPa).
    pub feedback_kpa: Vec<f64>,
    /// Raw counts per sensor; `null` where the sensor did not answer.
    pub counts: Vec<Option<u32>>,
    /// The reference occlusion per SPA at the sample.
    pub reference_occlusion: Vec<f64>,
    /// Whether the step came down from a higher one (the falling branch of
    /// a `down` or `both` staircase).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub falling: bool,
}

/// Which way the calibration staircase runs.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StaircaseDirection {
    /// From the lowest pressure up (the paper's).
    #[default]
    Up,
    /// From the highest pressure down: the branch that LQR trajectories
    /// approach their hold pressures on.
    Down,
    /// Up, then down again: both branches, the map through their middle and
    /// the width of the hysteresis between them.
    Both,
}

impl rispa_core::choice::Choice for StaircaseDirection {
    const WHAT: &'static str = "direction";
    const VARIANTS: &'static [(Self, &'static str, &'static str)] = &[
        (
            StaircaseDirection::Up,
            "up",
            "from the lowest pressure up (the paper's)",
        ),
        (
            StaircaseDirection::Down,
            "down",
            "from the highest pressure down (the branch trajectories approach their holds on)",
        ),
        (
            StaircaseDirection::Both,
            "both",
            "up, then down: the map through the middle of the hysteresis, and its width",
        ),
    ];
}

rispa_core::choice_traits!(StaircaseDirection);

impl StaircaseDirection {
    /// The staircase's levels in run order from the rising `levels` (each
    /// step is a falling one where the second value is `true`).
    pub fn order<T: Copy>(self, levels: &[T]) -> Vec<(T, bool)> {
        match self {
            Self::Up => levels.iter().map(|&l| (l, false)).collect(),
            Self::Down => levels.iter().rev().map(|&l| (l, true)).collect(),
            Self::Both => {
                let up = levels.iter().map(|&l| (l, false));
                let down = levels.iter().rev().skip(1).map(|&l| (l, true));
                up.chain(down).collect()
            }
        }
    }
}

/// How one sensor's counts become occlusion.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum SensorModel {
    /// $q = \sqrt{a/(n - b)} - d_0$ (q in mm), occlusion $q/R_0$.
    InverseSquare {
        /// $a$ (counts·mm²).
        gain_counts_mm2: f64,
        /// $b$ (counts).
        offset_counts: f64,
        /// $d_0$ (mm).
        distance_mm: f64,
    },
    /// Linear between the points; counts increase, occlusion decreases.
    Piecewise {
        /// Counts of the points, increasing.
        counts: Vec<f64>,
        /// Occlusion of the points, decreasing.
        occlusion: Vec<f64>,
    },
}

/// The fit of one sensor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SensorCalibration {
    /// The counts → occlusion map.
    pub model: SensorModel,
    /// RMS of fitted − reference occlusion over the points.
    pub rms_residual: f64,
    /// Largest |fitted − reference| occlusion.
    pub max_residual: f64,
    /// Points used (those where the sensor answered).
    pub points: usize,
}

/// The fit of one SPA's pressure → occlusion map.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpaCalibration {
    /// Pressures of the map's points (kPa), increasing.
    pub pressure_kpa: Vec<f64>,
    /// Occlusion of the map's points, increasing.
    pub occlusion: Vec<f64>,
    /// RMS of map − reference occlusion at the staircase points (the isotonic adjustment).
    pub rms_residual: f64,
    /// RMS leave-one-out error: each interior point predicted from its neighbours.
    pub interpolation_rms: f64,
    /// Occlusion at the lowest and highest step (what the valve range can hold).
    pub occlusion_range: (f64, f64),
    /// Of a staircase run both ways: the widest gap between its falling and
    /// its rising branch at one pressure (occlusion); the map runs through
    /// their middle.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hysteresis_occlusion: Option<f64>,
}

/// The staircase settings as stored (kPa, s, Hz).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StaircaseSettings {
    /// First step (kPa).
    pub pressure_min_kpa: f64,
    /// Last step (kPa).
    pub pressure_max_kpa: f64,
    /// Step height (kPa).
    pub step_kpa: f64,
    /// Duration of each step (s).
    pub step_secs: f64,
    /// Sample time in each step (s).
    pub sample_at_secs: f64,
    /// Loop rate (Hz).
    pub rate_hz: f64,
    /// Which way it ran (absent in files before it could run down: up).
    #[serde(default)]
    pub direction: StaircaseDirection,
    /// The 20 Hz recording of the staircase, if one was written (file name, next to the JSON).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub recording: Option<String>,
}

impl StaircaseSettings {
    /// The paper's staircase: −80 → 140 kPa in 5 kPa steps of 5 s, sampled
    /// at 4.9 s, at 20 Hz, not recorded.
    pub fn paper() -> Self {
        Self {
            pressure_min_kpa: pa_to_kpa(defaults::VALVE_MIN_PA),
            pressure_max_kpa: pa_to_kpa(defaults::VALVE_MAX_PA),
            step_kpa: pa_to_kpa(defaults::STAIRCASE_STEP_PA),
            step_secs: defaults::STAIRCASE_STEP_SECS,
            sample_at_secs: defaults::STAIRCASE_SAMPLE_AT_SECS,
            rate_hz: defaults::RATE_HZ,
            direction: StaircaseDirection::Up,
            recording: None,
        }
    }
}

/// A rig's calibration: who it is for, how it was made, the fits and the points.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Calibration {
    /// Always [`CALIBRATION_FORMAT`].
    pub format: String,
    /// [`CALIBRATION_VERSION`].
    pub format_version: u32,
    /// The rispa version that made it.
    pub tool_version: String,
    /// The rig it belongs to.
    pub rig: RigIdentity,
    /// Where the reference occlusion came from.
    pub reference_source: ReferenceSource,
    /// Relaxed lumen radius $R_0$ (mm).
    pub lumen_radius_mm: f64,
    /// The staircase.
    pub staircase: StaircaseSettings,
    /// One per SPA.
    pub spas: Vec<SpaCalibration>,
    /// One per sensor.
    pub sensors: Vec<SensorCalibration>,
    /// Every staircase sample.
    pub points: Vec<StaircasePoint>,
}

/// Pool-adjacent-violators: the non-decreasing sequence closest to `y` in least squares.
pub(crate) fn isotonic_increasing(y: &[f64]) -> Vec<f64> {
    let mut blocks: Vec<(f64, usize)> = Vec::with_capacity(y.len()); // (mean, count)
    for &v in y {
        blocks.push((v, 1));
        while blocks.len() > 1 {
            let (m2, n2) = blocks[blocks.len() - 1];
            let (m1, n1) = blocks[blocks.len() - 2];
            if m1 <= m2 {
                break;
            }
            blocks.pop();
            let n = n1 + n2;
            // `len() > 1` before the pop, so there is a last block.
            let last = blocks.len() - 1;
            blocks[last] = ((m1 * n1 as f64 + m2 * n2 as f64) / n as f64, n);
        }
    }
    blocks
        .into_iter()
        .flat_map(|(m, n)| std::iter::repeat_n(m, n))
        .collect()
}

/// Strictly increasing points from (x increasing, y non-decreasing): runs of equal y become one point at their mean x.
pub(crate) fn strictly_increasing(x: &[f64], y: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let (mut xs, mut ys) = (Vec::new(), Vec::new());
    let mut k = 0;
    while k < x.len() {
        let mut j = k;
        while j + 1 < x.len() && y[j + 1] <= y[k] {
            j += 1;
        }
        xs.push(x[k..=j].iter().sum::<f64>() / (j - k + 1) as f64);
        ys.push(y[k]);
        k = j + 1;
    }
    (xs, ys)
}

fn rms(values: impl Iterator<Item = f64>) -> f64 {
    let (sum, n) = values.fold((0.0, 0usize), |(s, n), v| (s + v * v, n + 1));
    if n == 0 {
        0.0
    } else {
        (sum / n as f64).sqrt()
    }
}

/// Fits SPA `i`'s pressure → occlusion map.
fn fit_spa(i: usize, levels_kpa: &[f64], occlusion: &[f64]) -> Result<SpaCalibration> {
    let iso = isotonic_increasing(occlusion);
    let (x, y) = strictly_increasing(levels_kpa, &iso);
    let map = PiecewiseMap::new(x.iter().map(|&p| kpa_to_pa(p)).collect(), y.clone()).map_err(
        |e| Error::Calibration(format!(
            "SPA {i}: the staircase gives no usable pressure → occlusion map ({e}); did the SPA move?"
        )),
    )?;
    let rms_residual = rms(levels_kpa
        .iter()
        .zip(occlusion)
        .map(|(&p, &o)| map.occlusion(kpa_to_pa(p)) - o));
    let interpolation_rms = rms((1..levels_kpa.len().saturating_sub(1)).map(|k| {
        let (p0, p1, p) = (levels_kpa[k - 1], levels_kpa[k + 1], levels_kpa[k]);
        let predicted = iso[k - 1] + (p - p0) * (iso[k + 1] - iso[k - 1]) / (p1 - p0);
        predicted - occlusion[k]
    }));
    Ok(SpaCalibration {
        pressure_kpa: x,
        occlusion: y,
        rms_residual,
        interpolation_rms,
        occlusion_range: (
            map.occlusion(kpa_to_pa(levels_kpa[0])),
            map.occlusion(kpa_to_pa(levels_kpa[levels_kpa.len() - 1])),
        ),
        hysteresis_occlusion: None,
    })
}

/// SPA `i`'s map from the points of a staircase run `direction`: the
/// rising branch, the falling one, or (both) the middle of the two with the
/// widest gap between them.
fn fit_spa_branches(
    i: usize,
    points: &[StaircasePoint],
    direction: StaircaseDirection,
) -> Result<SpaCalibration> {
    // Each branch in rising pressure: (kPa, occlusion).
    let branch = |falling: bool| -> Vec<(f64, f64)> {
        let mut out: Vec<(f64, f64)> = points
            .iter()
            .filter(|p| p.falling == falling)
            .map(|p| (p.pressure_kpa, p.reference_occlusion[i]))
            .collect();
        out.sort_by(|a, b| a.0.total_cmp(&b.0));
        out
    };
    let (rising, falling) = (branch(false), branch(true));
    let (middle, hysteresis) = match direction {
        StaircaseDirection::Up => (rising, None),
        StaircaseDirection::Down => (falling, None),
        StaircaseDirection::Both => {
            let mut widest: f64 = 0.0;
            let middle = rising
                .iter()
                .map(
                    |&(p, up)| match falling.iter().find(|(q, _)| (q - p).abs() < 1e-6) {
                        Some(&(_, down)) => {
                            widest = widest.max((down - up).abs());
                            (p, 0.5 * (up + down))
                        }
                        None => (p, up),
                    },
                )
                .collect();
            (middle, Some(widest))
        }
    };
    let (levels_kpa, occlusion): (Vec<f64>, Vec<f64>) = middle.into_iter().unzip();
    if levels_kpa.len() < 2 {
        return Err(Error::Calibration(format!(
            "SPA {i}: {} staircase points on its branch; at least 2 are needed",
            levels_kpa.len()
        )));
    }
    let mut spa = fit_spa(i, &levels_kpa, &occlusion)?;
    spa.hysteresis_occlusion = hysteresis;
    Ok(spa)
}

/// For a fixed offset, least squares of q = s·u − d0 with u = 1/√(n − b); returns (s, d0, sse).
fn inverse_square_for_offset(counts: &[f64], q_mm: &[f64], offset: f64) -> Option<(f64, f64, f64)> {
    let u: Vec<f64> = counts.iter().map(|&c| 1.0 / (c - offset).sqrt()).collect();
    let n = u.len() as f64;
    let (mu, mq) = (u.iter().sum::<f64>() / n, q_mm.iter().sum::<f64>() / n);
    let (mut suu, mut suq) = (0.0, 0.0);
    for (ui, qi) in u.iter().zip(q_mm) {
        suu += (ui - mu) * (ui - mu);
        suq += (ui - mu) * (qi - mq);
    }
    if suu <= 0.0 {
        return None;
    }
    let s = suq / suu;
    if !(s > 0.0) {
        return None;
    }
    let d0 = s * mu - mq;
    let sse = u
        .iter()
        .zip(q_mm)
        .map(|(ui, qi)| (s * ui - d0 - qi).powi(2))
        .sum();
    Some((s, d0, sse))
}

impl SensorModel {
    /// Checks the law's coefficients (sensor `i` in messages).
    ///
    /// # Errors
    /// [`Error::Calibration`] for a non-finite or unphysical coefficient.
    pub fn validate(&self, i: usize) -> Result<()> {
        let bad = |message: String| Err(Error::Calibration(message));
        match self {
            SensorModel::InverseSquare {
                gain_counts_mm2,
                offset_counts,
                distance_mm,
            } => {
                let physical = gain_counts_mm2.is_finite()
                    && *gain_counts_mm2 > 0.0
                    && offset_counts.is_finite()
                    && distance_mm.is_finite();
                if !physical {
                    return bad(format!(
                        "sensor {i}'s inverse-square law needs a positive gain and finite offset and distance"
                    ));
                }
            }
            SensorModel::Piecewise { counts, occlusion } => {
                let (low, high) = OCCLUSION_RANGE;
                if counts.len() != occlusion.len()
                    || counts.len() < 2
                    || counts.iter().any(|c| !c.is_finite())
                    || counts.windows(2).any(|w| w[1] <= w[0])
                    || occlusion
                        .iter()
                        .any(|o| !(o.is_finite() && (low..=high).contains(o)))
                {
                    return bad(format!(
                        "sensor {i}'s piecewise map needs matching lists of increasing counts and occlusions in {low} … {high}"
                    ));
                }
            }
        }
        Ok(())
    }

    /// The occlusion for `counts`, with $R_0$ = `lumen_radius_mm`.
    pub fn occlusion(&self, counts: f64, lumen_radius_mm: f64) -> f64 {
        let value = match self {
            Self::InverseSquare {
                gain_counts_mm2,
                offset_counts,
                distance_mm,
            } => {
                let over = (counts - offset_counts).max(0.5);
                ((gain_counts_mm2 / over).sqrt() - distance_mm) / lumen_radius_mm
            }
            Self::Piecewise {
                counts: xs,
                occlusion: ys,
            } => {
                let k = xs
                    .partition_point(|&v| v <= counts)
                    .saturating_sub(1)
                    .min(xs.len().saturating_sub(2));
                if xs.len() < 2 {
                    return ys.first().copied().unwrap_or(0.0);
                }
                ys[k] + (counts - xs[k]) * (ys[k + 1] - ys[k]) / (xs[k + 1] - xs[k])
            }
        };
        value.clamp(-0.5, 1.5)
    }
}

/// Fits sensor `i`'s counts → occlusion map from (counts, reference occlusion) pairs.
///
/// # Errors
/// [`Error::Calibration`] for fewer than 4 points, or counts that do not
/// change with occlusion where the inverse-square law does not fit.
fn fit_sensor(
    i: usize,
    counts: &[f64],
    occlusion: &[f64],
    lumen_radius_mm: f64,
) -> Result<SensorCalibration> {
    if counts.len() < 4 {
        return Err(Error::Calibration(format!(
            "sensor {i}: only {} staircase points with a reading; at least 4 are needed",
            counts.len()
        )));
    }
    let q_mm: Vec<f64> = occlusion.iter().map(|&o| o * lumen_radius_mm).collect();
    if let Some((offset, s, d0, _)) = best_inverse_square(counts, &q_mm) {
        let model = SensorModel::InverseSquare {
            gain_counts_mm2: s * s,
            offset_counts: offset,
            distance_mm: d0,
        };
        let calibration = scored(model, counts, occlusion, lumen_radius_mm);
        if calibration.rms_residual <= SENSOR_MODEL_TOLERANCE {
            return Ok(calibration);
        }
    }
    // The law does not fit: a monotone piecewise map (occlusion falls as counts rise).
    let model = piecewise_sensor(i, counts, occlusion)?;
    Ok(scored(model, counts, occlusion, lumen_radius_mm))
}

/// The best inverse-square law through (`counts`, `q_mm`) over the offsets
/// below the fewest counts: `(offset, s, d0, sse)`, from a grid refined by
/// golden section in the best cell; None where no offset fits.
fn best_inverse_square(counts: &[f64], q_mm: &[f64]) -> Option<(f64, f64, f64, f64)> {
    let min_counts = counts.iter().copied().fold(f64::INFINITY, f64::min);
    let upper = min_counts - 1.0;
    let mut best: Option<(f64, f64, f64, f64)> = None; // (offset, s, d0, sse)
    let consider = |offset: f64, best: &mut Option<(f64, f64, f64, f64)>| {
        if let Some((s, d0, sse)) = inverse_square_for_offset(counts, q_mm, offset) {
            if best.is_none_or(|b| sse < b.3) {
                *best = Some((offset, s, d0, sse));
            }
        }
    };
    if upper > 0.0 {
        let grid = 200;
        for k in 0..=grid {
            consider(upper * k as f64 / grid as f64, &mut best);
        }
        if let Some((offset, ..)) = best {
            // Golden-section refinement in the grid cell around the best offset.
            let cell = upper / grid as f64;
            let (mut lo, mut hi) = ((offset - cell).max(0.0), (offset + cell).min(upper));
            let ratio = 0.5 * (5f64.sqrt() - 1.0);
            let sse =
                |b: f64| inverse_square_for_offset(counts, q_mm, b).map_or(f64::INFINITY, |r| r.2);
            for _ in 0..60 {
                let (a, b) = (hi - ratio * (hi - lo), lo + ratio * (hi - lo));
                if sse(a) < sse(b) {
                    hi = b;
                } else {
                    lo = a;
                }
            }
            consider(0.5 * (lo + hi), &mut best);
        }
    }
    best
}

/// The monotone piecewise map of sensor `i` (occlusion falls as counts rise).
///
/// # Errors
/// [`Error::Calibration`] for counts that do not change with occlusion.
fn piecewise_sensor(i: usize, counts: &[f64], occlusion: &[f64]) -> Result<SensorModel> {
    let mut pairs: Vec<(f64, f64)> = counts
        .iter()
        .copied()
        .zip(occlusion.iter().copied())
        .collect();
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
    let xs: Vec<f64> = pairs.iter().map(|p| p.0).collect();
    let negated: Vec<f64> = pairs.iter().map(|p| -p.1).collect();
    let iso = isotonic_increasing(&negated);
    let (xs, ys) = strictly_increasing(&xs, &iso);
    if xs.len() < 2 {
        return Err(Error::Calibration(format!(
            "sensor {i}: its counts do not change with occlusion; is it watching its SPA?"
        )));
    }
    Ok(SensorModel::Piecewise {
        counts: xs,
        occlusion: ys.iter().map(|v| -v).collect(),
    })
}

/// `model` with its residuals on (`counts`, `occlusion`).
fn scored(
    model: SensorModel,
    counts: &[f64],
    occlusion: &[f64],
    lumen_radius_mm: f64,
) -> SensorCalibration {
    let r: Vec<f64> = counts
        .iter()
        .zip(occlusion)
        .map(|(&c, &o)| model.occlusion(c, lumen_radius_mm) - o)
        .collect();
    SensorCalibration {
        rms_residual: rms(r.iter().copied()),
        max_residual: r.iter().fold(0.0, |m: f64, v| m.max(v.abs())),
        model,
        points: counts.len(),
    }
}

/// Fits a calibration to staircase points measured on `rig`.
///
/// # Errors
/// [`Error::Calibration`] when the points are inconsistent (lengths, fewer
/// than two steps, unsorted pressures) or a map cannot be fitted.
pub fn fit(
    rig: RigIdentity,
    points: Vec<StaircasePoint>,
    reference_source: ReferenceSource,
    staircase: StaircaseSettings,
    lumen_radius_m: f64,
) -> Result<Calibration> {
    let n = rig.n_channels;
    let bad = |message: String| Error::Calibration(message);
    if points.len() < 2 {
        return Err(bad(format!(
            "{} staircase points; at least 2 are needed",
            points.len()
        )));
    }
    for (k, point) in points.iter().enumerate() {
        if point.feedback_kpa.len() != n
            || point.counts.len() != n
            || point.reference_occlusion.len() != n
        {
            return Err(bad(format!(
                "staircase point {k}: expected {n} values per list (one per channel)"
            )));
        }
        if k > 0 {
            let previous = &points[k - 1];
            let in_order = if point.falling {
                point.pressure_kpa < previous.pressure_kpa
            } else {
                point.pressure_kpa > previous.pressure_kpa
            };
            if !in_order || (previous.falling && !point.falling) {
                return Err(bad(format!(
                    "staircase point {k}: pressures must rise (then, marked falling, fall)"
                )));
            }
        }
        if point.reference_occlusion.iter().any(|o| !o.is_finite())
            || !point.pressure_kpa.is_finite()
        {
            return Err(bad(format!("staircase point {k}: values must be finite")));
        }
    }
    let lumen_radius_mm = m_to_mm(lumen_radius_m);
    let mut spas = Vec::with_capacity(n);
    let mut sensors = Vec::with_capacity(n);
    for i in 0..n {
        spas.push(fit_spa_branches(i, &points, staircase.direction)?);
        let (counts, reference): (Vec<f64>, Vec<f64>) = points
            .iter()
            .filter_map(|p| p.counts[i].map(|c| (f64::from(c), p.reference_occlusion[i])))
            .unzip();
        sensors.push(fit_sensor(i, &counts, &reference, lumen_radius_mm)?);
    }
    let calibration = Calibration {
        format: CALIBRATION_FORMAT.into(),
        format_version: CALIBRATION_VERSION,
        tool_version: env!("CARGO_PKG_VERSION").into(),
        rig,
        reference_source,
        lumen_radius_mm,
        staircase,
        spas,
        sensors,
        points,
    };
    calibration.validate()?;
    Ok(calibration)
}

impl Calibration {
    /// The largest leave-one-out interpolation RMS of the pressure maps (occlusion).
    pub fn worst_map_rms(&self) -> f64 {
        self.spas
            .iter()
            .map(|s| s.interpolation_rms)
            .fold(0.0, f64::max)
    }

    /// The largest RMS residual of the sensor fits (occlusion).
    pub fn worst_sensor_rms(&self) -> f64 {
        self.sensors
            .iter()
            .map(|s| s.rms_residual)
            .fold(0.0, f64::max)
    }

    /// Reads a calibration file.
    ///
    /// # Errors
    /// [`Error::Io`] if it cannot be read; [`Error::Calibration`] if it is not
    /// a rispa calibration of this version or is inconsistent.
    pub fn load(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let bytes = rispa_mcap::input::read(path).map_err(|error| FileError::new(path, error))?;
        Self::from_json_bytes(&bytes, &format!("calibration file {}", path.display()))
    }

    /// Reads a calibration from JSON bytes (a file's, or a recording's
    /// `calibration.json` attachment); `what` names them in errors.
    ///
    /// # Errors
    /// [`Error::Calibration`] as [`Calibration::load`].
    pub fn from_json_bytes(bytes: &[u8], what: &str) -> Result<Self> {
        let bad = |why: String| Error::Calibration(format!("{what}: {why}"));
        let value: serde_json::Value =
            serde_json::from_slice(bytes).map_err(|e| bad(format!("not JSON ({e})")))?;
        if value.get("format").and_then(|f| f.as_str()) != Some(CALIBRATION_FORMAT) {
            return Err(bad(format!(
                "not a rispa calibration (no \"format\": \"{CALIBRATION_FORMAT}\")"
            )));
        }
        let version = value.get("format_version").and_then(|v| v.as_u64());
        if version != Some(u64::from(CALIBRATION_VERSION)) {
            return Err(bad(format!(
                "format version {version:?}; this rispa reads version {CALIBRATION_VERSION}"
            )));
        }
        let calibration: Calibration =
            serde_json::from_value(value).map_err(|e| bad(e.to_string()))?;
        calibration.validate().map_err(|e| bad(e.to_string()))?;
        Ok(calibration)
    }

    /// Checks the lists against the rig's channel count, every value against
    /// what a real calibration can hold, and the maps for monotonicity.
    ///
    /// Occlusions lie in [`OCCLUSION_RANGE`]; residuals are finite, not
    /// negative and at most [`RESIDUAL_MAX`]; each SPA's map spans at least
    /// [`SPAN_MIN`] of occlusion (an SPA that does not move over the whole
    /// valve range is a stuck valve or a dead SPA, not a calibration); the
    /// sensor laws have finite, physical coefficients.
    ///
    /// # Errors
    /// [`Error::Calibration`] saying what is wrong, where, and what is allowed.
    pub fn validate(&self) -> Result<()> {
        let n = self.rig.n_channels;
        let bad = |message: String| Err(Error::Calibration(message));
        if self.spas.len() != n || self.sensors.len() != n {
            return bad(format!(
                "{} SPA and {} sensor fits for a rig of {n} channels",
                self.spas.len(),
                self.sensors.len()
            ));
        }
        if !(self.lumen_radius_mm > 0.0 && self.lumen_radius_mm.is_finite()) {
            return bad("lumen_radius_mm must be positive".into());
        }
        let (low, high) = OCCLUSION_RANGE;
        let occlusion_ok = |o: f64| o.is_finite() && (low..=high).contains(&o);
        let residual_ok = |r: f64| r.is_finite() && (0.0..=RESIDUAL_MAX).contains(&r);
        for (i, spa) in self.spas.iter().enumerate() {
            if let Some(o) = spa.occlusion.iter().find(|o| !occlusion_ok(**o)) {
                return bad(format!(
                    "SPA {i}'s map holds occlusion {o}; allowed are {low} … {high}"
                ));
            }
            for (name, value) in [
                ("rms_residual", spa.rms_residual),
                ("interpolation_rms", spa.interpolation_rms),
            ] {
                if !residual_ok(value) {
                    return bad(format!(
                        "SPA {i}'s {name} = {value}; allowed are 0 … {RESIDUAL_MAX} (occlusion)"
                    ));
                }
            }
            let span = spa.occlusion.last().copied().unwrap_or(0.0)
                - spa.occlusion.first().copied().unwrap_or(0.0);
            if !(span >= SPAN_MIN) {
                return bad(format!(
                    "SPA {i}'s map spans only {:.1} … {:.1} % occlusion over {:.0} … {:.0} kPa (at least {:.0} % expected): its valve or SPA did not move; calibration refused",
                    spa.occlusion.first().copied().unwrap_or(0.0) * 100.0,
                    spa.occlusion.last().copied().unwrap_or(0.0) * 100.0,
                    spa.pressure_kpa.first().copied().unwrap_or(0.0),
                    spa.pressure_kpa.last().copied().unwrap_or(0.0),
                    SPAN_MIN * 100.0
                ));
            }
        }
        for (i, sensor) in self.sensors.iter().enumerate() {
            if !residual_ok(sensor.rms_residual) || !sensor.max_residual.is_finite() {
                return bad(format!(
                    "sensor {i}'s residual {} is not plausible; allowed are 0 … {RESIDUAL_MAX} (occlusion)",
                    sensor.rms_residual
                ));
            }
            sensor.model.validate(i)?;
        }
        for (k, point) in self.points.iter().enumerate() {
            if point.reference_occlusion.iter().any(|o| !occlusion_ok(*o))
                || point.feedback_kpa.iter().any(|p| !p.is_finite())
                || !point.pressure_kpa.is_finite()
            {
                return bad(format!(
                    "staircase point {k} holds a value outside {low} … {high} occlusion or a non-finite pressure"
                ));
            }
        }
        self.static_map().map(|_| ())
    }

    /// Writes the calibration as pretty JSON to `path`: through a locked
    /// temporary beside it, renamed over it when complete (see
    /// [`rispa_mcap::output::FileOutput`]); a failed write leaves nothing.
    ///
    /// # Errors
    /// [`Error::Calibration`] if it cannot be serialized, the output's
    /// errors if the file cannot be written.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<()> {
        use rispa_mcap::output::Output;
        self.save_pending(path)?.complete()?;
        Ok(())
    }

    /// Writes the calibration to the temporary beside `path` and pushes it
    /// to the disk, without renaming it: [`Output::complete`] does that (or
    /// [`Output::abandon`] removes it), so that a caller can put the
    /// calibration and its staircase in place together.
    ///
    /// [`Output::complete`]: rispa_mcap::output::Output::complete
    /// [`Output::abandon`]: rispa_mcap::output::Output::abandon
    ///
    /// # Errors
    /// As [`Calibration::save`]; nothing is left then.
    pub fn save_pending(&self, path: impl AsRef<Path>) -> Result<rispa_mcap::output::FileOutput> {
        use rispa_mcap::output::{FileOutput, Output};
        use std::io::Write;
        let text = serde_json::to_string_pretty(self)
            .map_err(|e| Error::Calibration(format!("cannot serialise the calibration: {e}")))?;
        let mut output = FileOutput::create(path.as_ref())?;
        let written = output
            .write_all(text.as_bytes())
            .and_then(|()| output.write_all(b"\n"));
        let partial = output.partial_path().to_path_buf();
        match written.map_err(|error| FileError::new(&partial, error).into()) {
            Ok(()) => match output.sync() {
                Ok(()) => Ok(output),
                Err(error) => {
                    output.abandon()?;
                    Err(error.into())
                }
            },
            Err(error) => {
                output.abandon()?;
                Err(error)
            }
        }
    }

    /// Refuses a rig other than the one this calibration was made on.
    ///
    /// # Errors
    /// [`Error::Calibration`] naming both rigs.
    pub fn check_rig(&self, rig: &RigIdentity) -> Result<()> {
        if &self.rig != rig {
            return Err(Error::Calibration(format!(
                "the calibration is for the {}, not for the {}; calibrate this rig (rispa calibrate) or give its own file",
                self.rig, rig
            )));
        }
        Ok(())
    }

    /// The calibrated occlusion of sensor `channel` reading `counts`.
    pub fn occlusion(&self, channel: usize, counts: f64) -> f64 {
        self.sensors.get(channel).map_or(f64::NAN, |s| {
            s.model.occlusion(counts, self.lumen_radius_mm)
        })
    }

    /// The per-SPA pressure → occlusion maps, for the model's feed-forward
    /// ([`rispa_core::model::RingModel::with_static_map`]).
    ///
    /// # Errors
    /// [`Error::Calibration`] if a map is not strictly increasing.
    pub fn static_map(&self) -> Result<StaticMap> {
        let maps = self
            .spas
            .iter()
            .enumerate()
            .map(|(i, spa)| {
                PiecewiseMap::new(
                    spa.pressure_kpa.iter().map(|&p| kpa_to_pa(p)).collect(),
                    spa.occlusion.clone(),
                )
                .map_err(|e| Error::Calibration(format!("SPA {i}'s pressure map: {e}")))
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(StaticMap::Calibrated { maps })
    }

    /// [`Calibration::static_map`] for a ring of `n_spas`, refused for another SPA count.
    ///
    /// # Errors
    /// [`Error::Calibration`] naming the rig it is for and the ring's count.
    pub fn static_map_for(&self, n_spas: usize) -> Result<StaticMap> {
        if self.rig.n_channels != n_spas {
            return Err(Error::Calibration(format!(
                "the calibration is for the {}, but the ring has {n_spas} SPAs (`spas`)",
                self.rig
            )));
        }
        self.static_map()
    }

    /// The pressure (Pa) that holds `occlusion` on SPA `channel`, by its calibrated map.
    pub fn hold_pressure_pa(&self, channel: usize, occlusion: f64) -> Option<f64> {
        let spa = self.spas.get(channel)?;
        let map = PiecewiseMap::new(
            spa.pressure_kpa.iter().map(|&p| kpa_to_pa(p)).collect(),
            spa.occlusion.clone(),
        )
        .ok()?;
        Some(map.pressure_pa(occlusion))
    }
}

/// The staircase recording path next to a calibration file: `cal.json` → `cal.staircase.mcap`.
pub fn staircase_path(calibration_path: &Path) -> PathBuf {
    with_stem_suffix(calibration_path, "staircase.mcap")
}

/// Where the staircase of a calibration that did not end in a calibration
/// (interrupted, faulted, its fit refused) is kept: `cal.json` →
/// `cal.failed.staircase.mcap`, so that `cal.json` and `cal.staircase.mcap`
/// stay the last good pair.
pub fn failed_staircase_path(calibration_path: &Path) -> PathBuf {
    with_stem_suffix(calibration_path, "failed.staircase.mcap")
}

/// Where a calibration's staircase is written while it runs: `cal.json` →
/// `cal.running.staircase.mcap` (as `….partial` until the staircase ends),
/// renamed to [`staircase_path`] together with the calibration, or to
/// [`failed_staircase_path`].
pub fn running_staircase_path(calibration_path: &Path) -> PathBuf {
    with_stem_suffix(calibration_path, "running.staircase.mcap")
}

/// `cal.json` → `cal.<suffix>`.
fn with_stem_suffix(calibration_path: &Path, suffix: &str) -> PathBuf {
    let stem = calibration_path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "calibration".into());
    calibration_path.with_file_name(format!("{stem}.{suffix}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn isotonic_regression_pools_violators() {
        assert_eq!(
            isotonic_increasing(&[1.0, 3.0, 2.0, 4.0]),
            vec![1.0, 2.5, 2.5, 4.0]
        );
        // Pooled blocks are averaged with their sizes as weights: 3, 1 pools
        // to 2 (two values), which then pools with the next 1 to 5/3.
        let third = 5.0 / 3.0;
        let pooled = isotonic_increasing(&[3.0, 1.0, 1.0]);
        assert!(
            pooled.iter().all(|v| (v - third).abs() < 1e-15),
            "{pooled:?}"
        );
        let pooled = isotonic_increasing(&[1.0, 3.0, 2.0, 0.0]);
        let want = [1.0, third, third, third];
        assert!(
            pooled.iter().zip(want).all(|(v, w)| (v - w).abs() < 1e-15),
            "{pooled:?}"
        );
        // A pooled block (4, 1 → 2.5 twice) pooled again with the one before
        // it (3): (3 + 2 · 2.5) / 3 = 8/3, then with the last 1: 9/4.
        let pooled = isotonic_increasing(&[3.0, 4.0, 1.0, 1.0]);
        assert!(
            pooled.iter().all(|v| (v - 2.25).abs() < 1e-15),
            "{pooled:?}"
        );
        let (x, y) = strictly_increasing(&[0.0, 1.0, 2.0, 3.0], &[1.0, 2.5, 2.5, 4.0]);
        assert_eq!(x, vec![0.0, 1.5, 3.0]);
        assert_eq!(y, vec![1.0, 2.5, 4.0]);
    }

    #[test]
    fn inverse_square_fit_recovers_a_known_law() {
        let (a, b, d0, r0) = (2.5e6, 1800.0, 5.5, 25.0);
        let occlusion: Vec<f64> = (0..40).map(|k| 0.1 + 0.022 * k as f64).collect();
        let counts: Vec<f64> = occlusion
            .iter()
            .map(|o| b + a / (d0 + o * r0).powi(2))
            .collect();
        let fit = fit_sensor(0, &counts, &occlusion, r0).unwrap();
        let SensorModel::InverseSquare {
            gain_counts_mm2,
            offset_counts,
            distance_mm,
        } = fit.model
        else {
            panic!("expected the inverse-square law");
        };
        assert!(
            (gain_counts_mm2 / a - 1.0).abs() < 1e-3,
            "{gain_counts_mm2}"
        );
        assert!((offset_counts - b).abs() < 2.0, "{offset_counts}");
        assert!((distance_mm - d0).abs() < 1e-2, "{distance_mm}");
        assert!(fit.rms_residual < 1e-4);
        // Four points are enough to fit the three coefficients; three are not.
        let four = [0, 13, 26, 39].map(|k| (counts[k], occlusion[k]));
        let (c4, o4): (Vec<f64>, Vec<f64>) = four.iter().copied().unzip();
        let fit = fit_sensor(2, &c4, &o4, r0).unwrap();
        assert!(fit.rms_residual < 1e-3, "{}", fit.rms_residual);
        let err = fit_sensor(2, &c4[..3], &o4[..3], r0)
            .unwrap_err()
            .to_string();
        assert!(err.contains("sensor 2: only 3 staircase points"), "{err}");
    }

    #[test]
    fn a_sensor_off_the_law_gets_a_monotone_piecewise_map() {
        // Linear counts: not an inverse-square law at all.
        let occlusion: Vec<f64> = (0..30).map(|k| 0.1 + 0.03 * k as f64).collect();
        let counts: Vec<f64> = occlusion
            .iter()
            .map(|o| 40_000.0 - 30_000.0 * o.powi(3))
            .collect();
        let fit = fit_sensor(0, &counts, &occlusion, 25.0).unwrap();
        assert!(
            matches!(fit.model, SensorModel::Piecewise { .. }),
            "{:?}",
            fit.model
        );
        assert!(fit.rms_residual < 1e-9);
        assert!(
            (fit.model
                .occlusion(40_000.0 - 30_000.0 * 0.5f64.powi(3), 25.0)
                - 0.5)
                .abs()
                < 0.01
        );
    }

    /// Two channels on a staircase of `n` steps from −40 kPa by 10 kPa:
    /// occlusion linear in pressure, counts on an inverse-square law.
    fn staircase_points(n: usize) -> Vec<StaircasePoint> {
        (0..n)
            .map(|k| {
                let occlusion = [0.3 + 0.05 * k as f64, 0.25 + 0.05 * k as f64];
                StaircasePoint {
                    pressure_kpa: -40.0 + 10.0 * k as f64,
                    feedback_kpa: vec![-40.0 + 10.0 * k as f64; 2],
                    counts: occlusion
                        .iter()
                        .map(|o| Some((1800.0 + 2.5e6 / (5.5 + o * 25.0).powi(2)).round() as u32))
                        .collect(),
                    reference_occlusion: occlusion.to_vec(),
                    falling: false,
                }
            })
            .collect()
    }

    fn fit_two(points: Vec<StaircasePoint>) -> Result<Calibration> {
        let rig = RigIdentity {
            kind: "mock".into(),
            name: "mock".into(),
            n_channels: 2,
            instance: "seed=1".into(),
        };
        fit(
            rig,
            points,
            ReferenceSource::MockTruth,
            StaircaseSettings::paper(),
            defaults::LUMEN_RADIUS_M,
        )
    }

    /// The message of a refused fit.
    fn refusal(points: Vec<StaircasePoint>) -> String {
        match fit_two(points) {
            Err(Error::Calibration(message)) => message,
            other => panic!("expected a calibration error, got {other:?}"),
        }
    }

    /// A calibration (from a file, say) is checked field by field: each
    /// corruption below is refused with its own reason, and the fitted one
    /// passes.
    #[test]
    fn a_calibration_is_checked_field_by_field() {
        let good = fit_two(staircase_points(9)).unwrap();
        good.validate().unwrap();
        let refused = |change: &dyn Fn(&mut Calibration), says: &str| {
            let mut cal = good.clone();
            change(&mut cal);
            match cal.validate() {
                Err(Error::Calibration(message)) => {
                    assert!(message.contains(says), "'{says}' not in: {message}")
                }
                other => panic!("expected '{says}', got {other:?}"),
            }
        };
        refused(
            &|c| {
                c.spas.pop();
            },
            "1 SPA and 2 sensor fits for a rig of 2 channels",
        );
        refused(
            &|c| {
                c.sensors.pop();
            },
            "2 SPA and 1 sensor fits",
        );
        refused(
            &|c| c.lumen_radius_mm = 0.0,
            "lumen_radius_mm must be positive",
        );
        refused(
            &|c| c.lumen_radius_mm = f64::INFINITY,
            "lumen_radius_mm must be positive",
        );
        refused(
            &|c| c.spas[1].occlusion[0] = f64::NAN,
            "SPA 1's map holds occlusion NaN",
        );
        refused(
            &|c| c.spas[0].occlusion[0] = -0.6,
            "SPA 0's map holds occlusion -0.6",
        );
        refused(&|c| c.spas[0].rms_residual = -1e-3, "SPA 0's rms_residual");
        refused(&|c| c.spas[0].rms_residual = 0.2, "SPA 0's rms_residual");
        refused(
            &|c| c.spas[1].interpolation_rms = f64::NAN,
            "SPA 1's interpolation_rms",
        );
        // A map that spans less than 5 % of occlusion: its SPA did not move.
        refused(
            &|c| {
                let first = c.spas[0].occlusion[0];
                let last = c.spas[0].occlusion.len() - 1;
                c.spas[0].occlusion[last] = first + 0.04;
            },
            "SPA 0's map spans only",
        );
        refused(
            &|c| c.sensors[1].rms_residual = 0.5,
            "sensor 1's residual 0.5 is not plausible",
        );
        refused(
            &|c| c.sensors[0].max_residual = f64::NAN,
            "sensor 0's residual",
        );
        refused(
            &|c| c.points[3].reference_occlusion[1] = 2.0,
            "staircase point 3 holds a value outside",
        );
        refused(
            &|c| c.points[4].feedback_kpa[0] = f64::NAN,
            "staircase point 4 holds",
        );
        refused(
            &|c| c.points[5].pressure_kpa = f64::INFINITY,
            "staircase point 5 holds",
        );
        // Just at the span limit and at the residual limit: accepted.
        let mut edge = good.clone();
        edge.spas[0].rms_residual = RESIDUAL_MAX;
        edge.sensors[0].rms_residual = 0.0;
        edge.validate().unwrap();
    }

    /// Two points pass the count check (the sensors then want four).
    #[test]
    fn two_points_pass_the_count_check_and_meet_the_sensors() {
        let message = refusal(staircase_points(2));
        assert!(
            message.contains("sensor 0: only 2 staircase points with a reading; at least 4"),
            "{message}"
        );
    }

    /// The worst figures are the largest over the SPAs and sensors.
    #[test]
    fn the_worst_map_and_sensor_are_the_largest() {
        let mut cal = fit_two(staircase_points(9)).unwrap();
        cal.spas[0].interpolation_rms = 0.01;
        cal.spas[1].interpolation_rms = 0.03;
        cal.sensors[0].rms_residual = 0.02;
        cal.sensors[1].rms_residual = 0.005;
        assert_eq!(cal.worst_map_rms(), 0.03);
        assert_eq!(cal.worst_sensor_rms(), 0.02);
    }

    /// The hold pressure inverts the calibrated map of the channel asked for.
    #[test]
    fn the_hold_pressure_inverts_the_channels_map() {
        let cal = fit_two(staircase_points(9)).unwrap();
        // SPA 1's occlusion is 0.25 + 0.05 k at −40 + 10 k kPa.
        let pressure_pa = cal.hold_pressure_pa(1, 0.375).unwrap();
        assert!(
            (pressure_pa - kpa_to_pa(-15.0)).abs() < 1e-6,
            "{pressure_pa}"
        );
        let pressure_pa = cal.hold_pressure_pa(0, 0.375).unwrap();
        assert!(
            (pressure_pa - kpa_to_pa(-25.0)).abs() < 1e-6,
            "{pressure_pa}"
        );
        assert_eq!(cal.hold_pressure_pa(2, 0.375), None);
    }

    #[test]
    fn fit_accepts_a_well_formed_staircase() {
        let cal = fit_two(staircase_points(9)).unwrap();
        assert_eq!(
            (cal.spas.len(), cal.sensors.len(), cal.points.len()),
            (2, 2, 9)
        );
        let map = cal.static_map().unwrap();
        let occlusion = map.calibrated(1).unwrap().occlusion(kpa_to_pa(-15.0));
        assert!((occlusion - 0.375).abs() < 1e-9, "{occlusion}");
    }

    #[test]
    fn fit_refuses_too_few_points() {
        for n in [0, 1] {
            let message = refusal(staircase_points(n));
            assert!(
                message.contains(&format!("{n} staircase points; at least 2")),
                "{message}"
            );
        }
    }

    #[test]
    fn fit_refuses_lists_of_the_wrong_length() {
        let shorten: [fn(&mut StaircasePoint); 3] = [
            |p| {
                p.feedback_kpa.pop();
            },
            |p| {
                p.counts.pop();
            },
            |p| {
                p.reference_occlusion.pop();
            },
        ];
        for cut in shorten {
            let mut points = staircase_points(5);
            cut(&mut points[3]);
            let message = refusal(points);
            assert!(
                message.contains("staircase point 3: expected 2 values per list"),
                "{message}"
            );
        }
    }

    #[test]
    fn fit_refuses_pressures_that_do_not_increase() {
        for repeated_kpa in [-20.0, -25.0] {
            // Point 3 is at −10 kPa after −20 kPa: the same or a lower pressure is refused.
            let mut points = staircase_points(5);
            points[3].pressure_kpa = repeated_kpa;
            let message = refusal(points);
            assert!(
                message.contains("staircase point 3: pressures must rise"),
                "{message}"
            );
        }
        // A falling branch must fall, and nothing rises after it.
        let mut points = staircase_points(5);
        points[3].falling = true;
        points[3].pressure_kpa = -25.0;
        points[4].falling = true;
        points[4].pressure_kpa = -15.0;
        assert!(refusal(points)
            .contains("staircase point 4: pressures must rise (then, marked falling, fall)"));
        let mut points = staircase_points(5);
        points[3].falling = true;
        points[3].pressure_kpa = -25.0;
        assert!(refusal(points).contains("staircase point 4"));
    }

    #[test]
    fn fit_refuses_values_that_are_not_finite() {
        let mut points = staircase_points(5);
        points[2].reference_occlusion[1] = f64::NAN;
        assert!(refusal(points).contains("staircase point 2: values must be finite"));
        // The last point: no later pressure to be "not increasing" against.
        let mut points = staircase_points(5);
        points[4].pressure_kpa = f64::INFINITY;
        assert!(refusal(points).contains("staircase point 4: values must be finite"));
    }

    /// The fit's interpolation error leaves each inner point out and
    /// interpolates it linearly from its neighbours: here at 10 kPa
    /// 0 + 10 · 0.3 / 40 = 0.075 against 0.2, at 40 kPa 0.2 + 30 · 0.4 / 40
    /// = 0.5 against 0.3.
    #[test]
    fn the_interpolation_error_leaves_each_inner_point_out() {
        let fit = fit_spa(0, &[0.0, 10.0, 40.0, 50.0], &[0.0, 0.2, 0.3, 0.6]).unwrap();
        let want = ((0.125f64.powi(2) + 0.2f64.powi(2)) / 2.0).sqrt();
        assert!(
            (fit.interpolation_rms - want).abs() < 1e-12,
            "{} vs {want}",
            fit.interpolation_rms
        );
        assert!(fit.rms_residual < 1e-12);
        assert_eq!(fit.occlusion_range, (0.0, 0.6));
    }

    /// Each coefficient of a sensor law is checked on its own, and the error
    /// names the sensor.
    #[test]
    fn every_coefficient_of_a_sensor_law_is_checked() {
        let inverse = |gain_counts_mm2: f64, offset_counts: f64, distance_mm: f64| {
            SensorModel::InverseSquare {
                gain_counts_mm2,
                offset_counts,
                distance_mm,
            }
            .validate(3)
        };
        assert!(inverse(2.5e6, 1800.0, 5.5).is_ok());
        assert!(inverse(2.5e6, -10.0, -1.0).is_ok());
        for (gain, offset, distance) in [
            (f64::NAN, 1800.0, 5.5),
            (0.0, 1800.0, 5.5),
            (-1.0, 1800.0, 5.5),
            (f64::INFINITY, 1800.0, 5.5),
            (2.5e6, f64::NAN, 5.5),
            (2.5e6, 1800.0, f64::INFINITY),
        ] {
            let err = inverse(gain, offset, distance).unwrap_err().to_string();
            assert!(
                err.contains("sensor 3's inverse-square law"),
                "{gain} {offset} {distance}: {err}"
            );
        }
        let (low, high) = OCCLUSION_RANGE;
        let piecewise = |counts: Vec<f64>, occlusion: Vec<f64>| {
            SensorModel::Piecewise { counts, occlusion }.validate(1)
        };
        assert!(piecewise(vec![100.0, 200.0], vec![low, high]).is_ok());
        assert!(piecewise(vec![100.0, 200.0, 300.0], vec![0.1, 0.5, 0.2]).is_ok());
        for (counts, occlusion) in [
            (vec![100.0, 200.0], vec![0.1]),
            (vec![], vec![]),
            (vec![100.0], vec![0.1]),
            (vec![100.0, f64::NAN], vec![0.1, 0.2]),
            (vec![100.0, 100.0], vec![0.1, 0.2]),
            (vec![200.0, 100.0], vec![0.1, 0.2]),
            (vec![100.0, 200.0], vec![0.1, f64::NAN]),
            (vec![100.0, 200.0], vec![low - 0.01, 0.2]),
            (vec![100.0, 200.0], vec![0.1, high + 0.01]),
        ] {
            let err = piecewise(counts.clone(), occlusion.clone())
                .unwrap_err()
                .to_string();
            assert!(
                err.contains("sensor 1's piecewise map"),
                "{counts:?} {occlusion:?}: {err}"
            );
        }
    }
}
