//! `info` as a typed report: what a trajectory or recording file holds, and
//! per SPA its final occlusion, settling time, pressure range and tracking error.

use std::collections::BTreeMap;
use std::path::Path;

use rispa_core::analysis::{summarize_spa, SpaSummary, SETTLING_BAND};
use rispa_core::defaults::OCCLUSION_METRIC;
use rispa_core::trajectory::EventKind;
use serde::Serialize;

use rispa_mcap::error::Result;
use rispa_mcap::messages::{Phase, Stamped};
use rispa_mcap::reader::{read, Recording};
use rispa_mcap::writer::{parse_event_log_name, RISPA_METADATA};

/// What `rispa info` reports about a file.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct InfoReport {
    /// The file.
    pub file: String,
    /// From the first to the last message (s).
    pub duration_secs: f64,
    pub n_spas: usize,
    /// Message count per topic.
    pub topics: BTreeMap<String, u64>,
    /// The scenario of the `rispa` record, if any.
    pub scenario: Option<serde_json::Value>,
    /// The controller that made the trajectory (its kind and options), if recorded.
    pub controller: Option<serde_json::Value>,
    /// Which topic the occlusion comes from (the model's state, the mock's
    /// truth, or the calibrated sensors), for repeat 0 of a recording.
    pub occlusion_source: &'static str,
    pub occlusion_metric: &'static str,
    /// The settling band (fraction of the step).
    pub settling_band: f64,
    /// How many clamps started.
    pub clamps: usize,
    /// Per SPA.
    pub spas: Vec<SpaSummary>,
}

/// The occlusion rows of repeat 0 (or of messages without a repeat) and
/// their times since `start_time_ns` (s).
fn first_repeat_occlusion<T>(
    messages: &[Stamped<T>],
    start_time_ns: u64,
    fields: impl Fn(&T) -> (Option<u32>, Option<Phase>, &Vec<f64>),
) -> (Vec<Vec<f64>>, Vec<f64>) {
    messages
        .iter()
        .filter(|m| {
            let (repeat, phase, _) = fields(&m.data);
            repeat.unwrap_or(0) == 0 && Phase::is_trajectory(phase)
        })
        .map(|m| (fields(&m.data).2.clone(), m.time_secs_since(start_time_ns)))
        .unzip()
}

/// The occlusion of the first repeat's trajectory and its times, from the
/// model state, else the mock's truth, else the calibrated sensors; and which.
fn occlusion_source(recording: &Recording) -> (&'static str, Vec<Vec<f64>>, Vec<f64>) {
    let start = recording.start_time_ns;
    if !recording.state.is_empty() {
        let (rows, times) = first_repeat_occlusion(&recording.state, start, |s| {
            (s.repeat, s.phase, &s.occlusion)
        });
        ("/rispa/state", rows, times)
    } else if !recording.truth.is_empty() {
        let (rows, times) = first_repeat_occlusion(&recording.truth, start, |s| {
            (s.repeat, s.phase, &s.occlusion)
        });
        ("/rispa/truth", rows, times)
    } else {
        let (rows, times) = first_repeat_occlusion(&recording.sensors, start, |s| {
            (s.repeat, s.phase, &s.occlusion)
        });
        ("/rispa/sensors", rows, times)
    }
}

/// Per SPA: the final occlusion, settling and pressure range of the first
/// repeat, from its occlusion rows and their times.
fn spa_summaries(
    recording: &Recording,
    n_spas: usize,
    occlusion_rows: &[Vec<f64>],
    times_secs: &[f64],
) -> Vec<SpaSummary> {
    let first_repeat = |repeat: Option<u32>, phase: Option<Phase>| {
        repeat.unwrap_or(0) == 0 && Phase::is_trajectory(phase)
    };
    let reference: Vec<&Vec<f64>> = recording
        .reference
        .iter()
        .filter(|m| first_repeat(m.data.repeat, m.data.phase))
        .map(|m| &m.data.occlusion)
        .collect();
    let pressure: Vec<&Vec<f64>> = recording
        .command
        .iter()
        .filter(|m| first_repeat(m.data.repeat, m.data.phase))
        .map(|m| &m.data.pressure_kpa)
        .collect();
    let rows = occlusion_rows
        .len()
        .min(reference.len())
        .min(pressure.len());
    let column = |table: &[&Vec<f64>], i: usize| -> Vec<f64> {
        table[..rows].iter().map(|row| row[i]).collect()
    };
    let occlusion_refs: Vec<&Vec<f64>> = occlusion_rows.iter().collect();
    (0..n_spas)
        .filter_map(|i| {
            summarize_spa(
                i,
                &times_secs[..rows],
                &column(&reference, i),
                &column(&occlusion_refs, i),
                &column(&pressure, i),
            )
        })
        .collect()
}

/// A value of the file's `rispa` metadata record, as JSON.
fn record(recording: &Recording, key: &str) -> Option<serde_json::Value> {
    recording
        .metadata
        .get(RISPA_METADATA)
        .and_then(|m| m.get(key))
        .and_then(|s| serde_json::from_str::<serde_json::Value>(s).ok())
}

/// Summarizes a recording read with [`read`].
pub fn summarize(recording: &Recording) -> InfoReport {
    // Repeat 0 stands for a multi-repeat recording.
    let n_spas = recording.n_spas.unwrap_or(0);
    let (source, occlusion_rows, times_secs) = occlusion_source(recording);
    let clamps = recording
        .log
        .iter()
        .filter(|entry| {
            parse_event_log_name(&entry.name).is_some_and(|(kind, _)| kind == EventKind::Clamp)
        })
        .count();
    // Files from before the controller choice record only `kind: lqr`.
    let controller = record(recording, "controller").map(|c| match c.get("spec") {
        Some(spec) => spec.clone(),
        None => serde_json::json!({ "kind": c.get("kind").cloned().unwrap_or_default() }),
    });
    InfoReport {
        file: recording.path.display().to_string(),
        duration_secs: recording.duration_secs(),
        n_spas,
        topics: recording.topic_counts.clone(),
        scenario: record(recording, "scenario"),
        controller,
        occlusion_source: source,
        occlusion_metric: OCCLUSION_METRIC,
        settling_band: SETTLING_BAND,
        clamps,
        spas: spa_summaries(recording, n_spas, &occlusion_rows, &times_secs),
    }
}

/// Reads `path` and summarizes it.
///
/// # Errors
/// The reader's errors.
pub fn info(path: impl AsRef<Path>) -> Result<InfoReport> {
    Ok(summarize(&read(path)?))
}

/// `info` as a front end asks for it: one file.
#[derive(Debug, Clone, PartialEq)]
pub struct Info {
    /// The trajectory or recording.
    pub path: std::path::PathBuf,
}

impl crate::Step for Info {
    type Report = InfoReport;

    fn run(&self, _context: &mut crate::Context<'_>) -> crate::Result<InfoReport> {
        Ok(info(&self.path)?)
    }
}
