//! `rispa info`: a human (or JSON) summary of a trajectory file.

use anyhow::{Context, Result};
use rispa_core::analysis::{summarize_spa, SpaSummary, SETTLING_BAND};
use rispa_mcap::Stamped;
use serde_json::json;

use crate::cli::InfoArgs;

/// The occlusion rows of repeat 0 (or of messages without a repeat) and
/// their times since `start_time_ns` (s).
fn first_repeat_occlusion<T>(
    messages: &[Stamped<T>],
    start_time_ns: u64,
    fields: impl Fn(&T) -> (Option<u32>, &Vec<f64>),
) -> (Vec<Vec<f64>>, Vec<f64>) {
    messages
        .iter()
        .filter(|m| fields(&m.data).0.unwrap_or(0) == 0)
        .map(|m| (fields(&m.data).1.clone(), m.time_secs_since(start_time_ns)))
        .unzip()
}

pub fn run(args: &InfoArgs) -> Result<()> {
    let recording = rispa_mcap::read(&args.file)
        .with_context(|| format!("cannot read {}", args.file.display()))?;
    // Repeat 0 stands for a multi-repeat recording; the model state, else the
    // mock's truth, else the calibrated sensors give the occlusion.
    let first_repeat = |repeat: Option<u32>| repeat.unwrap_or(0) == 0;
    let (source, occlusion_rows, occlusion_times_secs) = if !recording.state.is_empty() {
        let (rows, times) =
            first_repeat_occlusion(&recording.state, recording.start_time_ns, |s| {
                (s.repeat, &s.occlusion)
            });
        ("/rispa/state", rows, times)
    } else if !recording.truth.is_empty() {
        let (rows, times) =
            first_repeat_occlusion(&recording.truth, recording.start_time_ns, |s| {
                (s.repeat, &s.occlusion)
            });
        ("/rispa/truth", rows, times)
    } else {
        let (rows, times) =
            first_repeat_occlusion(&recording.sensors, recording.start_time_ns, |s| {
                (s.repeat, &s.occlusion)
            });
        ("/rispa/sensors", rows, times)
    };
    let reference: Vec<&Vec<f64>> = recording
        .reference
        .iter()
        .filter(|m| first_repeat(m.data.repeat))
        .map(|m| &m.data.occlusion)
        .collect();
    let pressure: Vec<&Vec<f64>> = recording
        .command
        .iter()
        .filter(|m| first_repeat(m.data.repeat))
        .map(|m| &m.data.pressure_kpa)
        .collect();
    let n_spas = recording.n_spas.unwrap_or(0);
    let rows = occlusion_rows
        .len()
        .min(reference.len())
        .min(pressure.len());
    let column = |table: &[&Vec<f64>], i: usize| -> Vec<f64> {
        table[..rows].iter().map(|row| row[i]).collect()
    };
    let occlusion_refs: Vec<&Vec<f64>> = occlusion_rows.iter().collect();
    let summaries: Vec<SpaSummary> = (0..n_spas)
        .filter_map(|i| {
            summarize_spa(
                i,
                &occlusion_times_secs[..rows],
                &column(&reference, i),
                &column(&occlusion_refs, i),
                &column(&pressure, i),
            )
        })
        .collect();
    let clamp_count = recording
        .log
        .iter()
        .filter(|entry| {
            rispa_mcap::parse_event_log_name(&entry.name)
                .is_some_and(|(kind, _)| kind == rispa_core::trajectory::EventKind::Clamp)
        })
        .count();
    let scenario = recording
        .metadata
        .get("rispa")
        .and_then(|m| m.get("scenario"))
        .and_then(|s| serde_json::from_str::<serde_json::Value>(s).ok());

    if args.json {
        let report = json!({
            "file": args.file.display().to_string(),
            "duration_secs": recording.duration_secs(),
            "n_spas": n_spas,
            "topics": recording.topic_counts,
            "scenario": scenario,
            "occlusion_source": source,
            "occlusion_metric": "radial: q / R0 per SPA",
            "settling_band": SETTLING_BAND,
            "clamps": clamp_count,
            "spas": summaries,
        });
        println!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
    println!("{}", args.file.display());
    if let Some(scenario) = &scenario {
        println!("  scenario: {scenario}");
    }
    println!(
        "  duration: {:.2} s, {n_spas} SPAs, {clamp_count} clamps",
        recording.duration_secs()
    );
    println!("  topics:");
    for (topic, count) in &recording.topic_counts {
        println!("    {topic:<20} {count:>8} messages");
    }
    println!(
        "  per SPA (occlusion from {source}, radial q/R0; settling within 2 % of the last step):"
    );
    println!("    SPA   final   target   settling    pressure range (kPa)   rms error");
    for s in &summaries {
        let settling = match s.settling_time_secs {
            Some(t) => format!("{t:>6.2} s"),
            None => "     n/a".into(),
        };
        println!(
            "    {:>3}  {:>5.1} %  {:>5.1} %  {settling}   {:>8.1} … {:>6.1}        {:>5.2} %",
            s.spa,
            s.final_occlusion * 100.0,
            s.final_reference * 100.0,
            s.pressure_min_kpa,
            s.pressure_max_kpa,
            s.tracking_rms * 100.0,
        );
    }
    Ok(())
}
