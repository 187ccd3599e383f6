//! The numbers the figures draw, taken from recordings: time series, and the statistics over repeats.
//!
//! Occlusion stays a ratio here and pressure is in kPa (as the files hold
//! them); the figure builders turn ratios into percent.

use rispa_core::trajectory::EventKind;
use rispa_mcap::{Recording, Stamped};

use rispa_analysis::analysis::{median, std_dev};

/// Samples in time: `values[k][i]` is SPA i at `times_secs[k]`.
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct Samples {
    pub times_secs: Vec<f64>,
    pub values: Vec<Vec<f64>>,
}

impl Samples {
    /// SPA `i` as (time, value) points.
    pub(crate) fn spa(&self, i: usize) -> Vec<(f64, f64)> {
        self.times_secs
            .iter()
            .zip(&self.values)
            .map(|(&t, v)| (t, v.get(i).copied().unwrap_or(f64::NAN)))
            .collect()
    }

    /// The sample nearest to `time_secs`.
    pub(crate) fn at(&self, time_secs: f64) -> Option<(f64, &[f64])> {
        let k = self
            .times_secs
            .iter()
            .enumerate()
            .min_by(|a, b| (a.1 - time_secs).abs().total_cmp(&(b.1 - time_secs).abs()))?
            .0;
        Some((self.times_secs[k], &self.values[k]))
    }

    /// The last time (s), 0 when empty.
    pub(crate) fn end_secs(&self) -> f64 {
        self.times_secs.last().copied().unwrap_or(0.0)
    }
}

fn samples<T>(messages: &[Stamped<T>], start_ns: u64, values: impl Fn(&T) -> Vec<f64>) -> Samples {
    Samples {
        times_secs: messages
            .iter()
            .map(|m| m.time_secs_since(start_ns))
            .collect(),
        values: messages.iter().map(|m| values(&m.data)).collect(),
    }
}

/// A generated trajectory's series (times from the file's start).
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct TrajectorySeries {
    pub occlusion: Samples,
    pub reference: Samples,
    pub pressure_kpa: Samples,
    /// (time, SPA, pressure) where the command was clamped to the valve range.
    pub clamps: Vec<(f64, usize, f64)>,
    /// Where the occlusion came from (`/rispa/state`, `/rispa/sensors`).
    pub measured_on: &'static str,
}

/// The series of a trajectory file, or of a rig recording's first repeat
/// (times from that repeat's first reference; sensor dropouts are gaps).
pub(crate) fn trajectory_series(recording: &Recording) -> TrajectorySeries {
    let repeats = recording.repeats();
    if repeats.is_empty() && !recording.state.is_empty() {
        let start = recording.start_time_ns;
        let state = &recording.state;
        let mut clamps = Vec::new();
        for m in state {
            for (i, (&c, &p)) in m.data.clamped.iter().zip(&m.data.pressure_kpa).enumerate() {
                if c {
                    clamps.push((m.time_secs_since(start), i, p));
                }
            }
        }
        return TrajectorySeries {
            occlusion: samples(state, start, |s| s.occlusion.clone()),
            reference: samples(&recording.reference, start, |r| r.occlusion.clone()),
            pressure_kpa: samples(&recording.command, start, |c| c.pressure_kpa.clone()),
            clamps,
            measured_on: "/rispa/state",
        };
    }
    let first = repeats.first().copied().unwrap_or(0);
    let of_repeat = |r: Option<u32>| r.unwrap_or(0) == first;
    let reference: Vec<_> = recording
        .reference
        .iter()
        .filter(|m| of_repeat(m.data.repeat))
        .cloned()
        .collect();
    let start = reference
        .first()
        .map(|m| m.timestamp.to_nanos())
        .or_else(|| {
            recording
                .sensors
                .iter()
                .find(|m| of_repeat(m.data.repeat))
                .map(|m| m.timestamp.to_nanos())
        })
        .unwrap_or(recording.start_time_ns);
    let sensors: Vec<_> = recording
        .sensors
        .iter()
        .filter(|m| of_repeat(m.data.repeat) && m.timestamp.to_nanos() >= start)
        .cloned()
        .collect();
    let command: Vec<_> = recording
        .command
        .iter()
        .filter(|m| of_repeat(m.data.repeat) && m.timestamp.to_nanos() >= start)
        .cloned()
        .collect();
    let end = sensors
        .last()
        .map(|m| m.timestamp.to_nanos())
        .unwrap_or(start);
    let clamps = clamp_events(recording, start, end, &command);
    TrajectorySeries {
        occlusion: samples(&sensors, start, |s| {
            masked(&s.occlusion, s.valid.as_deref())
        }),
        reference: samples(&reference, start, |r| r.occlusion.clone()),
        pressure_kpa: samples(&command, start, |c| c.pressure_kpa.clone()),
        clamps,
        measured_on: "/rispa/sensors",
    }
}

/// Values with NaN where `valid` says the sensor gave nothing.
fn masked(values: &[f64], valid: Option<&[bool]>) -> Vec<f64> {
    values
        .iter()
        .enumerate()
        .map(|(i, &v)| match valid {
            Some(valid) if !valid.get(i).copied().unwrap_or(true) => f64::NAN,
            _ => v,
        })
        .collect()
}

/// Clamp events of the log between `start` and `end` (ns), at the command then in force.
fn clamp_events(
    recording: &Recording,
    start_ns: u64,
    end_ns: u64,
    command: &[Stamped<rispa_mcap::Command>],
) -> Vec<(f64, usize, f64)> {
    recording
        .log
        .iter()
        .filter_map(|line| {
            let (kind, spa) = rispa_mcap::parse_event_log_name(&line.name)?;
            let time_ns = line.timestamp.to_nanos();
            let inside = (start_ns..=end_ns).contains(&time_ns);
            (kind == EventKind::Clamp && inside && line.message.starts_with("clamp:"))
                .then_some((time_ns, spa?))
        })
        .map(|(time_ns, spa)| {
            let k = command.partition_point(|m| m.timestamp.to_nanos() <= time_ns);
            let pressure = command
                .get(k.saturating_sub(1))
                .and_then(|m| m.data.pressure_kpa.get(spa).copied())
                .unwrap_or(f64::NAN);
            (
                rispa_core::units::nanos_to_secs(time_ns.saturating_sub(start_ns)),
                spa,
                pressure,
            )
        })
        .collect()
}

/// A rig recording over its repeats, tick by tick (tick k of every repeat at the same time).
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct RepeatStats {
    /// Repeats found.
    pub repeats: usize,
    /// The reference of the first repeat.
    pub reference: Samples,
    /// Median over repeats of the measured occlusion (valid samples only).
    pub median: Samples,
    /// Standard deviation over repeats (0 with one repeat).
    pub std: Samples,
    /// Median over repeats of the mock's truth, when the file has it.
    pub truth: Option<Samples>,
}

/// Per repeat, the messages from its first reference on, as (time from there, values).
fn per_repeat<T>(
    messages: &[Stamped<T>],
    repeat: impl Fn(&T) -> Option<u32>,
    values: impl Fn(&T) -> Vec<f64>,
    starts: &[(u32, u64)],
) -> Vec<Vec<(f64, Vec<f64>)>> {
    starts
        .iter()
        .map(|&(r, start_ns)| {
            messages
                .iter()
                .filter(|m| repeat(&m.data).unwrap_or(0) == r && m.timestamp.to_nanos() >= start_ns)
                .map(|m| (m.time_secs_since(start_ns), values(&m.data)))
                .collect()
        })
        .collect()
}

/// Median and standard deviation across repeats at each tick (NaN samples left out).
fn across(runs: &[Vec<(f64, Vec<f64>)>], n: usize) -> (Samples, Samples) {
    let ticks = runs.iter().map(Vec::len).max().unwrap_or(0);
    let (mut med, mut sd) = (Samples::default(), Samples::default());
    for k in 0..ticks {
        let times: Vec<f64> = runs.iter().filter_map(|r| r.get(k).map(|s| s.0)).collect();
        let time = median(&times);
        let mut m = Vec::with_capacity(n);
        let mut s = Vec::with_capacity(n);
        for i in 0..n {
            let values: Vec<f64> = runs
                .iter()
                .filter_map(|r| r.get(k).and_then(|s| s.1.get(i).copied()))
                .filter(|v| v.is_finite())
                .collect();
            m.push(median(&values));
            s.push(if values.is_empty() {
                f64::NAN
            } else {
                std_dev(&values)
            });
        }
        med.times_secs.push(time);
        med.values.push(m);
        sd.times_secs.push(time);
        sd.values.push(s);
    }
    (med, sd)
}

/// The statistics of a rig recording over its repeats.
pub(crate) fn repeat_stats(recording: &Recording) -> RepeatStats {
    let n = recording.n_spas.unwrap_or(0);
    let mut repeats = recording.repeats();
    if repeats.is_empty() {
        repeats.push(0);
    }
    let starts: Vec<(u32, u64)> = repeats
        .iter()
        .filter_map(|&r| {
            recording
                .reference
                .iter()
                .find(|m| m.data.repeat.unwrap_or(0) == r)
                .map(|m| (r, m.timestamp.to_nanos()))
        })
        .collect();
    let reference_runs = per_repeat(
        &recording.reference,
        |d| d.repeat,
        |d| d.occlusion.clone(),
        &starts,
    );
    let reference = reference_runs
        .first()
        .map(|run| Samples {
            times_secs: run.iter().map(|s| s.0).collect(),
            values: run.iter().map(|s| s.1.clone()).collect(),
        })
        .unwrap_or_default();
    let measured = per_repeat(
        &recording.sensors,
        |d| d.repeat,
        |d| masked(&d.occlusion, d.valid.as_deref()),
        &starts,
    );
    let (median, std) = across(&measured, n);
    let truth = (!recording.truth.is_empty()).then(|| {
        let runs = per_repeat(
            &recording.truth,
            |d| d.repeat,
            |d| d.occlusion.clone(),
            &starts,
        );
        across(&runs, n).0
    });
    RepeatStats {
        repeats: starts.len(),
        reference,
        median,
        std,
        truth,
    }
}

/// The staircase of a calibration recording: set-point, valve feedback, truth and sensor estimate per SPA.
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct StaircaseSeries {
    pub setpoint_kpa: Vec<(f64, f64)>,
    pub feedback_kpa: Samples,
    pub truth: Option<Samples>,
    pub sensors: Samples,
}

pub(crate) fn staircase_series(recording: &Recording) -> StaircaseSeries {
    let start = recording.start_time_ns;
    StaircaseSeries {
        setpoint_kpa: recording
            .command
            .iter()
            .map(|m| {
                (
                    m.time_secs_since(start),
                    m.data.pressure_kpa.first().copied().unwrap_or(f64::NAN),
                )
            })
            .collect(),
        feedback_kpa: samples(&recording.sensors, start, |s| s.pressure_kpa.clone()),
        truth: (!recording.truth.is_empty())
            .then(|| samples(&recording.truth, start, |s| s.occlusion.clone())),
        sensors: samples(&recording.sensors, start, |s| {
            masked(&s.occlusion, s.valid.as_deref())
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn statistics_across_repeats_skip_gaps() {
        let runs = vec![
            vec![(0.0, vec![1.0]), (0.05, vec![2.0])],
            vec![(0.0, vec![3.0]), (0.05, vec![f64::NAN])],
            vec![(0.0, vec![2.0])],
        ];
        let (m, s) = across(&runs, 1);
        assert_eq!(m.times_secs, vec![0.0, 0.05]);
        assert_eq!(m.values, vec![vec![2.0], vec![2.0]]);
        assert!((s.values[0][0] - 1.0).abs() < 1e-12);
        assert_eq!(s.values[1][0], 0.0);
    }

    #[test]
    fn the_nearest_sample_is_found() {
        let samples = Samples {
            times_secs: vec![0.0, 1.0, 2.0],
            values: vec![vec![0.1], vec![0.2], vec![0.3]],
        };
        assert_eq!(samples.at(1.4).map(|s| s.0), Some(1.0));
        assert_eq!(samples.at(9.0).map(|s| s.1[0]), Some(0.3));
        assert!(Samples::default().at(0.0).is_none());
    }
}
