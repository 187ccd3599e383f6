//! The final error of a run, accumulated tick by tick while it is recorded.
//!
//! [`FinalErrors`] gives the number [`analyze`](crate::analysis::analyze)
//! reports as `median_abs_error` without keeping the run: per SPA it holds
//! the valid measurements of the last
//! [`final_window_secs`](crate::analysis::AnalysisOptions::final_window_secs)
//! only (a bound set by the window and the rate, not by the run's length),
//! and per repeat two numbers (the final occlusion and the target). A replay
//! feeds it the same values it writes to `/rispa/reference` and
//! `/rispa/sensors`, at the same nanosecond times, so the result is the one
//! the finished file's analysis gives, bit for bit.

use std::collections::VecDeque;

use rispa_core::units::nanos_to_secs;

use crate::analysis::{in_window, median, AnalysisOptions};

/// Per SPA: what the current repeat keeps, and the summary of the repeats done.
#[derive(Debug, Clone, Default)]
struct SpaFinals {
    /// The valid measurements inside the final window of the newest one:
    /// (time since the repeat's first reference (s), occlusion).
    window: VecDeque<(f64, f64)>,
    /// The time (ns) of the newest valid measurement of this repeat.
    last_valid_ns: Option<u64>,
    /// The reference in force at that measurement.
    target: f64,
    /// The final occlusion of each repeat that measured this SPA.
    final_occlusion: Vec<f64>,
    /// The target of each of those repeats.
    targets: Vec<f64>,
}

/// The median |final error| over SPAs of a run, accumulated as it runs.
///
/// Feed each repeat's trajectory ticks in time order:
/// [`reference`](Self::reference) then [`measured`](Self::measured) at the
/// message times the file gets (ns), and close each repeat with
/// [`end_repeat`](Self::end_repeat). Rest and settle ticks are not fed.
///
/// # Examples
/// ```
/// use rispa_analysis::analysis::AnalysisOptions;
/// use rispa_analysis::final_error::FinalErrors;
/// let mut errors = FinalErrors::new(1, &AnalysisOptions::default());
/// for k in 0..40u64 {
///     let time_ns = k * 50_000_000;
///     errors.reference(time_ns, &[0.5]);
///     errors.measured(time_ns, &[0.48], None);
/// }
/// errors.end_repeat();
/// assert!((errors.median_abs_error().unwrap() - 0.02).abs() < 1e-12);
/// ```
#[derive(Debug, Clone)]
pub struct FinalErrors {
    window_secs: f64,
    /// The time (ns) of the current repeat's first reference.
    start_ns: Option<u64>,
    /// The current repeat's newest reference.
    reference: Vec<f64>,
    spas: Vec<SpaFinals>,
}

impl FinalErrors {
    /// An empty accumulator for `n_spas` SPAs with the analysis' final window.
    pub fn new(n_spas: usize, options: &AnalysisOptions) -> Self {
        Self {
            window_secs: options.final_window_secs,
            start_ns: None,
            reference: vec![0.0; n_spas],
            spas: vec![SpaFinals::default(); n_spas],
        }
    }

    /// The reference occlusion sent at `time_ns`.
    pub fn reference(&mut self, time_ns: u64, occlusion: &[f64]) {
        self.start_ns.get_or_insert(time_ns);
        for (spa, (current, &value)) in self
            .spas
            .iter_mut()
            .zip(self.reference.iter_mut().zip(occlusion))
        {
            *current = value;
            // A measurement at the same instant pairs with the newest
            // reference of that instant, as the file's analysis pairs them.
            if spa.last_valid_ns == Some(time_ns) {
                spa.target = value;
            }
        }
    }

    /// The occlusion measured at `time_ns`; SPAs whose `valid` is false are skipped.
    pub fn measured(&mut self, time_ns: u64, occlusion: &[f64], valid: Option<&[bool]>) {
        let Some(start_ns) = self.start_ns else {
            return;
        };
        let time_secs = nanos_to_secs(time_ns.saturating_sub(start_ns));
        for (i, spa) in self.spas.iter_mut().enumerate() {
            let (Some(&value), true) = (
                occlusion.get(i),
                valid.is_none_or(|v| v.get(i).copied().unwrap_or(true)),
            ) else {
                continue;
            };
            spa.window.push_back((time_secs, value));
            spa.last_valid_ns = Some(time_ns);
            spa.target = self.reference[i];
            // What falls out of the window of the newest sample cannot be in
            // the window of a later one.
            while spa
                .window
                .front()
                .is_some_and(|&(t, _)| !in_window(t, time_secs, self.window_secs))
            {
                spa.window.pop_front();
            }
        }
    }

    /// Closes the current repeat: each SPA it measured gets its final
    /// occlusion and target.
    pub fn end_repeat(&mut self) {
        for spa in &mut self.spas {
            if let Some(&(end_secs, _)) = spa.window.back() {
                let window: Vec<f64> = spa
                    .window
                    .iter()
                    .filter(|(t, _)| in_window(*t, end_secs, self.window_secs))
                    .map(|(_, m)| *m)
                    .collect();
                spa.final_occlusion
                    .push(window.iter().sum::<f64>() / window.len().max(1) as f64);
                spa.targets.push(spa.target);
            }
            spa.window.clear();
            spa.last_valid_ns = None;
        }
        self.start_ns = None;
    }

    /// Median over SPAs of |median final occlusion − median target|; None
    /// when no repeat measured any SPA against a reference.
    pub fn median_abs_error(&self) -> Option<f64> {
        let abs_errors: Vec<f64> = self
            .spas
            .iter()
            .filter(|spa| !spa.targets.is_empty())
            .map(|spa| (median(&spa.final_occlusion) - median(&spa.targets)).abs())
            .collect();
        (!abs_errors.is_empty()).then(|| median(&abs_errors))
    }

    /// Measurements held in the final windows, all SPAs.
    pub fn retained_samples(&self) -> usize {
        self.spas.iter().map(|spa| spa.window.len()).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Feeds `repeats` repeats of `ticks` ticks at 20 Hz to 3 SPAs that read
    /// 0.01 under a reference of 0.5, every fifth tick of SPA 1 invalid;
    /// returns the accumulator and the most samples it held at once.
    fn fed(repeats: u32, ticks: u64) -> (FinalErrors, usize) {
        let mut errors = FinalErrors::new(3, &AnalysisOptions::default());
        let mut most_retained = 0;
        for repeat in 0..repeats {
            let start_ns = u64::from(repeat) * 1_000_000_000_000;
            for k in 0..ticks {
                let time_ns = start_ns + k * 50_000_000;
                errors.reference(time_ns, &[0.5; 3]);
                errors.measured(time_ns, &[0.49; 3], Some(&[true, k % 5 != 0, true]));
                most_retained = most_retained.max(errors.retained_samples());
            }
            errors.end_repeat();
        }
        (errors, most_retained)
    }

    #[test]
    fn the_windows_do_not_grow_with_the_run() {
        // A 1 s window at 20 Hz holds 21 samples (both ends count), 17 of SPA 1's.
        let (short, short_most) = fed(1, 100);
        let (long, long_most) = fed(1, 100_000);
        let (repeated, repeated_most) = fed(200, 100);
        assert_eq!(short_most, 21 + 17 + 21);
        assert_eq!(long_most, short_most);
        assert_eq!(repeated_most, short_most);
        // A closed repeat leaves its summary only: one final value and one
        // target per SPA.
        assert_eq!(repeated.retained_samples(), 0);
        assert!(repeated
            .spas
            .iter()
            .all(|spa| spa.final_occlusion.len() == 200));
        for errors in [short, long, repeated] {
            let error = errors.median_abs_error().unwrap();
            assert!((error - 0.01).abs() < 1e-12, "{error}");
        }
    }

    #[test]
    fn nothing_measured_against_a_reference_has_no_error() {
        let mut errors = FinalErrors::new(2, &AnalysisOptions::default());
        // Measurements before any reference pair with nothing.
        errors.measured(0, &[0.3, 0.3], None);
        errors.end_repeat();
        assert_eq!(errors.median_abs_error(), None);
        // An SPA never valid has no row; the other one counts.
        errors.reference(10, &[0.5, 0.4]);
        errors.measured(10, &[0.3, 0.1], Some(&[false, true]));
        errors.end_repeat();
        let error = errors.median_abs_error().unwrap();
        assert!((error - 0.3).abs() < 1e-12, "{error}");
    }

    #[test]
    fn a_measurement_pairs_with_the_newest_reference_of_its_instant() {
        let mut errors = FinalErrors::new(1, &AnalysisOptions::default());
        errors.reference(0, &[0.2]);
        errors.measured(0, &[0.3], None);
        errors.reference(0, &[0.6]);
        errors.end_repeat();
        let error = errors.median_abs_error().unwrap();
        assert!((error - 0.3).abs() < 1e-12, "{error}");
    }
}
