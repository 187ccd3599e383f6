//! Reference occlusions over time: symmetric and asymmetric steps, the
//! peristaltic wave and custom target tables.

use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

use crate::error::{ensure_finite, Error, Result};
use crate::units::cpm_to_hz;

use crate::defaults::STEP_DURATION_SECS as DEFAULT_STEP_DURATION_SECS;

/// The desired occlusion of every SPA and its first two time derivatives.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferencePoint {
    /// Occlusion ratio per SPA.
    pub occlusion: Vec<f64>,
    /// d(occlusion)/dt per SPA (1/s).
    pub rate_per_sec: Vec<f64>,
    /// d²(occlusion)/dt² per SPA (1/s²).
    pub acceleration_per_sec2: Vec<f64>,
}

/// What the ring should do.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Scenario {
    /// Every SPA steps to the same occlusion at t = 0.
    Symmetric { occlusion: f64 },
    /// Each SPA steps to its own occlusion at t = 0.
    Asymmetric { occlusions: Vec<f64> },
    /// Every SPA follows
    /// $\varepsilon(t) = b + (a - b)\,(1 - \cos 2\pi f t)/2$: from the trough
    /// $b$ up to the peak $a$ (the amplitude, as the paper names its waves by
    /// their peak occlusion) and back, `cycles` times.
    Peristaltic {
        /// Peak occlusion $a$.
        amplitude: f64,
        /// Wave frequency (cycles/min); the stomach's is 3.
        frequency_cpm: f64,
        /// Number of full cycles.
        cycles: f64,
        /// Trough occlusion $b$.
        baseline: f64,
    },
    /// Piecewise-linear targets: `occlusions[k][i]` for SPA i at `times_secs[k]`;
    /// held after the last row.
    Custom {
        times_secs: Vec<f64>,
        occlusions: Vec<Vec<f64>>,
    },
}

/// What an occlusion given as text may be, for the front ends' messages.
pub const OCCLUSION_TEXT_ALLOWED: &str =
    "give an occlusion ratio in 0..1 (0.8) or a percentage in 0..100 % (80%)";

/// Parses an occlusion given as a ratio (`0.8`) or a percentage (`80%`).
///
/// # Errors
/// [`Error::InvalidParameter`] unless the text is a number in 0…1 (0 %…100 %).
pub fn parse_occlusion(text: &str) -> Result<f64> {
    let trimmed = text.trim();
    let (number, scale) = match trimmed.strip_suffix('%') {
        Some(percent) => (percent.trim(), 0.01),
        None => (trimmed, 1.0),
    };
    let value = number.parse::<f64>().map_err(|_| {
        Error::InvalidScenario(format!(
            "occlusion '{}' is not a number: give a ratio in 0..1 (0.8) or a percentage (80%)",
            trimmed.escape_debug()
        ))
    })? * scale;
    check_occlusion("occlusion", value)?;
    Ok(value)
}

/// Checks that `value` (named `name` in the error) is an occlusion ratio in 0…1.
///
/// # Errors
/// [`Error::InvalidParameter`] saying what is allowed (NaN and infinities included).
pub fn check_occlusion(name: &str, value: f64) -> Result<()> {
    if !(0.0..=1.0).contains(&value) {
        return Err(Error::invalid(
            name,
            value,
            "an occlusion ratio in 0..1 (0 = relaxed, 1 = closed)",
        ));
    }
    Ok(())
}

/// Checks an asymmetric step: one occlusion ratio per SPA.
///
/// # Errors
/// [`Error::DimensionMismatch`] for the wrong count, else the first occlusion out of 0…1.
fn validate_asymmetric(occlusions: &[f64], n_spas: usize) -> Result<()> {
    if occlusions.len() != n_spas {
        return Err(Error::dimension(
            "asymmetric occlusions",
            format!("one per SPA ({n_spas})"),
            occlusions.len(),
        ));
    }
    occlusions
        .iter()
        .enumerate()
        .try_for_each(|(i, &o)| check_occlusion(&format!("occlusion[{i}]"), o))
}

/// Checks a peristaltic wave: peak and trough in 0…1 (trough at most the
/// peak), a frequency in (0, 600] cycles/min and up to 1e4 cycles.
///
/// # Errors
/// The first invalid value, by name, in that order.
fn validate_peristaltic(
    amplitude: f64,
    frequency_cpm: f64,
    cycles: f64,
    baseline: f64,
) -> Result<()> {
    check_occlusion("amplitude", amplitude)?;
    check_occlusion("baseline", baseline)?;
    if baseline > amplitude {
        return Err(Error::invalid(
            "baseline",
            baseline,
            format!("a trough at most the amplitude {amplitude}"),
        ));
    }
    ensure_finite("frequency_cpm", frequency_cpm)?;
    if frequency_cpm <= 0.0 || frequency_cpm > 600.0 {
        return Err(Error::invalid(
            "frequency_cpm",
            frequency_cpm,
            "a frequency in (0, 600] cycles/min",
        ));
    }
    ensure_finite("cycles", cycles)?;
    if cycles <= 0.0 || cycles > 1e4 {
        return Err(Error::invalid(
            "cycles",
            cycles,
            "a positive number of cycles up to 1e4",
        ));
    }
    Ok(())
}

/// Checks a targets table: at least one row, one time per row, rows in
/// rising time from 0 s, one occlusion per SPA in each.
///
/// # Errors
/// The first invalid value, by name and row, rows in order.
fn validate_custom(times_secs: &[f64], occlusions: &[Vec<f64>], n_spas: usize) -> Result<()> {
    if times_secs.is_empty() {
        return Err(Error::InvalidScenario(
            "the targets table has no rows: give 'time_secs, occlusion per SPA' rows".into(),
        ));
    }
    if occlusions.len() != times_secs.len() {
        return Err(Error::dimension(
            "target rows",
            times_secs.len(),
            occlusions.len(),
        ));
    }
    for (k, (&t, row)) in times_secs.iter().zip(occlusions).enumerate() {
        let previous_secs = k.checked_sub(1).map(|j| times_secs[j]);
        validate_custom_row(k + 1, t, previous_secs, row, n_spas)?;
    }
    Ok(())
}

/// Checks row `number` (from 1) of a targets table: its time `t_secs` is
/// finite, ≥ 0 s and after `previous_secs`; one occlusion per SPA in 0…1.
///
/// # Errors
/// The first invalid value, by name.
fn validate_custom_row(
    number: usize,
    t_secs: f64,
    previous_secs: Option<f64>,
    row: &[f64],
    n_spas: usize,
) -> Result<()> {
    ensure_finite(&format!("time_secs of row {number}"), t_secs)?;
    if t_secs < 0.0 {
        return Err(Error::invalid(
            format!("time_secs of row {number}"),
            t_secs,
            "a time ≥ 0 s",
        ));
    }
    if let Some(previous_secs) = previous_secs.filter(|&p| t_secs <= p) {
        return Err(Error::invalid(
            format!("time_secs of row {number}"),
            t_secs,
            format!("a time after the previous row's {previous_secs} s"),
        ));
    }
    if row.len() != n_spas {
        return Err(Error::dimension(
            format!("occlusion columns of row {number}"),
            format!("one per SPA ({n_spas})"),
            row.len(),
        ));
    }
    for (i, &o) in row.iter().enumerate() {
        check_occlusion(&format!("occlusion of SPA {i} in row {number}"), o)?;
    }
    Ok(())
}

impl Scenario {
    /// Checks the scenario against a ring of `n_spas` SPAs.
    ///
    /// # Errors
    /// The first invalid value, by name.
    pub fn validate(&self, n_spas: usize) -> Result<()> {
        match self {
            Scenario::Symmetric { occlusion } => check_occlusion("occlusion", *occlusion),
            Scenario::Asymmetric { occlusions } => validate_asymmetric(occlusions, n_spas),
            Scenario::Peristaltic {
                amplitude,
                frequency_cpm,
                cycles,
                baseline,
            } => validate_peristaltic(*amplitude, *frequency_cpm, *cycles, *baseline),
            Scenario::Custom {
                times_secs,
                occlusions,
            } => validate_custom(times_secs, occlusions, n_spas),
        }
    }

    /// The scenario's natural length (s): 10 s for steps, the cycles of a wave,
    /// the last row of a table (or 10 s for a one-row table).
    pub fn default_duration_secs(&self) -> f64 {
        match self {
            Scenario::Symmetric { .. } | Scenario::Asymmetric { .. } => DEFAULT_STEP_DURATION_SECS,
            Scenario::Peristaltic {
                frequency_cpm,
                cycles,
                ..
            } => cycles / cpm_to_hz(*frequency_cpm),
            Scenario::Custom { times_secs, .. } => match times_secs.last() {
                Some(&last) if last > 0.0 => last,
                _ => DEFAULT_STEP_DURATION_SECS,
            },
        }
    }

    /// Where the ring should start: None means "fully retracted" (steps),
    /// otherwise the reference at t = 0, so a wave or table starts at rest on it.
    pub fn initial_occlusion(&self, n_spas: usize) -> Option<Vec<f64>> {
        match self {
            Scenario::Symmetric { .. } | Scenario::Asymmetric { .. } => None,
            _ => Some(self.reference(0.0, n_spas).occlusion),
        }
    }

    /// A short name: `symmetric`, `asymmetric`, `peristaltic`, `custom`.
    pub fn name(&self) -> &'static str {
        match self {
            Scenario::Symmetric { .. } => "symmetric",
            Scenario::Asymmetric { .. } => "asymmetric",
            Scenario::Peristaltic { .. } => "peristaltic",
            Scenario::Custom { .. } => "custom",
        }
    }

    /// Every distinct set-point the scenario holds (steps and table rows), for reachability checks.
    pub fn setpoints(&self, n_spas: usize) -> Vec<Vec<f64>> {
        match self {
            Scenario::Symmetric { occlusion } => vec![vec![*occlusion; n_spas]],
            Scenario::Asymmetric { occlusions } => vec![occlusions.clone()],
            Scenario::Peristaltic {
                amplitude,
                baseline,
                ..
            } => vec![vec![*baseline; n_spas], vec![*amplitude; n_spas]],
            Scenario::Custom { occlusions, .. } => occlusions.clone(),
        }
    }

    /// The reference at time `t_secs` for `n_spas` SPAs (the scenario must be valid).
    pub fn reference(&self, t_secs: f64, n_spas: usize) -> ReferencePoint {
        let still = |occlusion: Vec<f64>| ReferencePoint {
            rate_per_sec: vec![0.0; occlusion.len()],
            acceleration_per_sec2: vec![0.0; occlusion.len()],
            occlusion,
        };
        match self {
            Scenario::Symmetric { occlusion } => still(vec![*occlusion; n_spas]),
            Scenario::Asymmetric { occlusions } => still(occlusions.clone()),
            Scenario::Peristaltic {
                amplitude,
                frequency_cpm,
                baseline,
                ..
            } => {
                let omega_rad_per_sec = 2.0 * PI * cpm_to_hz(*frequency_cpm);
                let half_swing = 0.5 * (amplitude - baseline);
                let phase_rad = omega_rad_per_sec * t_secs;
                ReferencePoint {
                    occlusion: vec![baseline + half_swing * (1.0 - phase_rad.cos()); n_spas],
                    rate_per_sec: vec![half_swing * omega_rad_per_sec * phase_rad.sin(); n_spas],
                    acceleration_per_sec2: vec![
                        half_swing
                            * omega_rad_per_sec.powi(2)
                            * phase_rad.cos();
                        n_spas
                    ],
                }
            }
            Scenario::Custom {
                times_secs,
                occlusions,
            } => {
                let after = times_secs.partition_point(|&t| t <= t_secs);
                if after == 0 {
                    return still(occlusions[0].clone());
                }
                if after == times_secs.len() {
                    return still(occlusions[after - 1].clone());
                }
                let (t0, t1) = (times_secs[after - 1], times_secs[after]);
                let (row0, row1) = (&occlusions[after - 1], &occlusions[after]);
                let fraction = (t_secs - t0) / (t1 - t0);
                ReferencePoint {
                    occlusion: row0
                        .iter()
                        .zip(row1)
                        .map(|(a, b)| a + (b - a) * fraction)
                        .collect(),
                    rate_per_sec: row0
                        .iter()
                        .zip(row1)
                        .map(|(a, b)| (b - a) / (t1 - t0))
                        .collect(),
                    acceleration_per_sec2: vec![0.0; row0.len()],
                }
            }
        }
    }

    /// Parses a custom target table: comma-separated rows of `time_secs`
    /// then one occlusion per SPA (ratio or percentage). A first row that is
    /// not numeric is taken as a header; blank lines and `#` comments are skipped.
    ///
    /// # Errors
    /// [`Error::InvalidScenario`] naming the row and column that is wrong.
    pub fn parse_targets_csv(text: &str) -> Result<Scenario> {
        let mut times_secs = Vec::new();
        let mut occlusions = Vec::new();
        let mut first_data = true;
        for (line_index, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let fields: Vec<&str> = line.split(',').map(str::trim).collect();
            let numeric_time = fields[0].parse::<f64>();
            if first_data && numeric_time.is_err() {
                first_data = false;
                continue; // header
            }
            first_data = false;
            let row_number = line_index + 1;
            let time_secs = numeric_time.map_err(|_| {
                Error::InvalidScenario(format!(
                    "targets line {row_number}: time '{}' is not a number of seconds",
                    fields[0].escape_debug()
                ))
            })?;
            if fields.len() < 2 {
                return Err(Error::InvalidScenario(format!(
                    "targets line {row_number}: expected 'time_secs, occlusion per SPA', got one column"
                )));
            }
            let row = fields[1..]
                .iter()
                .enumerate()
                .map(|(column, field)| {
                    parse_occlusion(field).map_err(|e| {
                        Error::InvalidScenario(format!(
                            "targets line {row_number}, SPA {column}: {e}"
                        ))
                    })
                })
                .collect::<Result<Vec<f64>>>()?;
            times_secs.push(time_secs);
            occlusions.push(row);
        }
        Ok(Scenario::Custom {
            times_secs,
            occlusions,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn occlusion_parses_ratios_and_percentages() {
        assert_eq!(parse_occlusion("0.8").unwrap(), 0.8);
        assert!((parse_occlusion("80%").unwrap() - 0.8).abs() < 1e-15);
        assert!(parse_occlusion("1.5").is_err());
        assert!(parse_occlusion("-0.1").is_err());
        assert!(parse_occlusion("abc").is_err());
        assert!(parse_occlusion("NaN").is_err());
    }

    #[test]
    fn wave_has_the_commanded_period_and_peak() {
        let wave = Scenario::Peristaltic {
            amplitude: 0.6,
            frequency_cpm: 3.0,
            cycles: 2.0,
            baseline: 0.2,
        };
        wave.validate(5).unwrap();
        assert_eq!(wave.default_duration_secs(), 40.0);
        assert!((wave.reference(0.0, 5).occlusion[0] - 0.2).abs() < 1e-12);
        assert!((wave.reference(10.0, 5).occlusion[0] - 0.6).abs() < 1e-12);
        assert!((wave.reference(20.0, 5).occlusion[0] - 0.2).abs() < 1e-12);
        // The rate is the derivative of the occlusion.
        let h = 1e-5;
        let numeric = (wave.reference(3.0 + h, 1).occlusion[0]
            - wave.reference(3.0 - h, 1).occlusion[0])
            / (2.0 * h);
        assert!((numeric - wave.reference(3.0, 1).rate_per_sec[0]).abs() < 1e-8);
    }

    #[test]
    fn csv_with_header_interpolates() {
        let table = Scenario::parse_targets_csv("time_secs,a,b\n0,0.2,0.3\n2,0.6,50%\n").unwrap();
        table.validate(2).unwrap();
        let mid = table.reference(1.0, 2);
        assert!((mid.occlusion[0] - 0.4).abs() < 1e-12);
        assert!((mid.occlusion[1] - 0.4).abs() < 1e-12);
        assert!((mid.rate_per_sec[0] - 0.2).abs() < 1e-12);
        assert_eq!(table.reference(5.0, 2).occlusion, vec![0.6, 0.5]);
    }

    #[test]
    fn csv_errors_name_the_line() {
        let err = Scenario::parse_targets_csv("0,0.2\n1,abc\n")
            .unwrap_err()
            .to_string();
        assert!(err.contains("line 2"), "{err}");
        let table = Scenario::parse_targets_csv("0,0.2\n0,0.3\n").unwrap();
        assert!(table.validate(1).unwrap_err().to_string().contains("row 2"));
        let table = Scenario::parse_targets_csv("0,0.2,0.3\n").unwrap();
        assert!(table.validate(5).is_err());
    }
}
