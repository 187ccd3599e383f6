//! Step-response and tracking metrics over sampled signals.

use serde::{Deserialize, Serialize};

pub use crate::defaults::SETTLING_BAND;

/// Settling time (s) of `values` towards `target` after a step at `step_time_secs`.
///
/// The band is `band_fraction` times the step size $|target - y(t_{step})|$;
/// the settling time is measured from the step to the first sample after
/// which every sample stays inside it. None when the signal ends outside the
/// band, or when there was no step.
pub fn settling_time_secs(
    times_secs: &[f64],
    values: &[f64],
    target: f64,
    step_time_secs: f64,
    band_fraction: f64,
) -> Option<f64> {
    // Only the aligned part of the two slices counts.
    let len = times_secs.len().min(values.len());
    let (times_secs, values) = (&times_secs[..len], &values[..len]);
    let start = times_secs.partition_point(|&t| t < step_time_secs);
    let initial = *values.get(start)?;
    let band = band_fraction * (target - initial).abs();
    if band == 0.0 {
        return None;
    }
    let last_outside = (start..values.len())
        .rev()
        .find(|&k| (values[k] - target).abs() > band);
    match last_outside {
        None => Some(0.0),
        Some(k) if k + 1 < values.len() => Some(times_secs[k + 1] - times_secs[start]),
        Some(_) => None,
    }
}

/// Per-SPA summary of one signal set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpaSummary {
    pub spa: usize,
    /// Occlusion at the last sample.
    pub final_occlusion: f64,
    /// Reference occlusion at the last sample.
    pub final_reference: f64,
    /// Time of the last change of the reference (s), from the first sample.
    pub last_step_secs: f64,
    /// 2 % settling time after the last reference change (s); None for a
    /// moving reference or a signal that never settles.
    pub settling_time_secs: Option<f64>,
    /// Root-mean-square of occlusion − reference over the whole run.
    pub tracking_rms: f64,
    /// Lowest and highest commanded pressure (kPa).
    pub pressure_min_kpa: f64,
    pub pressure_max_kpa: f64,
}

/// Summarises one SPA from time-aligned columns (times in s, occlusions as ratios, pressures in kPa).
pub fn summarize_spa(
    spa: usize,
    times_secs: &[f64],
    reference: &[f64],
    occlusion: &[f64],
    pressure_kpa: &[f64],
) -> Option<SpaSummary> {
    let len = times_secs
        .len()
        .min(reference.len())
        .min(occlusion.len())
        .min(pressure_kpa.len());
    let (times_secs, reference, occlusion, pressure_kpa) = (
        &times_secs[..len],
        &reference[..len],
        &occlusion[..len],
        &pressure_kpa[..len],
    );
    let last = *occlusion.last()?;
    let final_reference = *reference.last()?;
    let t0 = *times_secs.first()?;
    // The last sample at which the reference differs from its final value.
    let last_step = reference
        .iter()
        .rposition(|&r| (r - final_reference).abs() > 1e-12)
        .map(|k| k + 1)
        .unwrap_or(0);
    let moving = last_step + 1 >= reference.len() && reference.len() > 1 && last_step != 0;
    let step_time_secs = times_secs[last_step.min(times_secs.len() - 1)];
    let settling = if moving {
        None
    } else {
        settling_time_secs(
            times_secs,
            occlusion,
            final_reference,
            step_time_secs,
            SETTLING_BAND,
        )
    };
    let n = occlusion.len().min(reference.len()).max(1);
    let tracking_rms = (occlusion
        .iter()
        .zip(reference)
        .map(|(o, r)| (o - r).powi(2))
        .sum::<f64>()
        / n as f64)
        .sqrt();
    Some(SpaSummary {
        spa,
        final_occlusion: last,
        final_reference,
        last_step_secs: step_time_secs - t0,
        settling_time_secs: settling,
        tracking_rms,
        pressure_min_kpa: pressure_kpa.iter().copied().fold(f64::INFINITY, f64::min),
        pressure_max_kpa: pressure_kpa
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max),
    })
}

/// The per-SPA summaries of a trajectory's own samples (its state against its reference).
pub fn summarize_trajectory(trajectory: &crate::trajectory::Trajectory) -> Vec<SpaSummary> {
    let samples = &trajectory.samples;
    let times: Vec<f64> = samples.iter().map(|s| s.time_secs).collect();
    (0..trajectory.n_spas())
        .filter_map(|i| {
            let column = |f: &dyn Fn(&crate::trajectory::Sample) -> f64| {
                samples.iter().map(f).collect::<Vec<f64>>()
            };
            summarize_spa(
                i,
                &times,
                &column(&|s| s.reference_occlusion[i]),
                &column(&|s| s.occlusion[i]),
                &column(&|s| crate::units::pa_to_kpa(s.pressure_pa[i])),
            )
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_order_step_settles_at_ln50_tau() {
        let tau = 0.75;
        let times: Vec<f64> = (0..=400).map(|k| k as f64 * 0.01).collect();
        let values: Vec<f64> = times.iter().map(|t| 1.0 - (-t / tau).exp()).collect();
        let settle = settling_time_secs(&times, &values, 1.0, 0.0, 0.02).unwrap();
        assert!((settle - tau * 50f64.ln()).abs() < 0.011, "{settle}");
    }

    #[test]
    fn never_settling_is_none() {
        let times = [0.0, 1.0, 2.0];
        assert_eq!(
            settling_time_secs(&times, &[0.0, 0.5, 0.6], 1.0, 0.0, 0.02),
            None
        );
    }
}
