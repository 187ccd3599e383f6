//! `rispa info`: the file's `InfoReport`, as text or JSON.

use anyhow::{Context as _, Result};
use rispa_mcap::Invocation;
use rispa_ops::{Context, Info, Step};

use super::{percent, print};
use crate::cli::InfoArgs;

pub fn run(args: &InfoArgs) -> Result<()> {
    let report = Info {
        path: args.file.clone(),
    }
    .run(&mut Context::new(Invocation::cli()))
    .with_context(|| format!("cannot read {}", args.file.display()))?;
    if args.json {
        return print(&(serde_json::to_string_pretty(&report)? + "\n"));
    }
    let mut text = format!("{}\n", args.file.display());
    if let Some(scenario) = &report.scenario {
        text += &format!("  scenario: {scenario}\n");
    }
    if let Some(controller) = &report.controller {
        text += &format!("  controller: {controller}\n");
    }
    text += &format!(
        "  duration: {:.2} s, {} SPAs, {} clamps\n  topics:\n",
        report.duration_secs, report.n_spas, report.clamps
    );
    for (topic, count) in &report.topics {
        text += &format!("    {topic:<20} {count:>8} messages\n");
    }
    text += &format!(
        "  per SPA (occlusion from {}, radial q/R0; settling within {} of the last step):\n",
        report.occlusion_source,
        percent(report.settling_band, 0)
    );
    text += "    SPA   final   target   settling    pressure range (kPa)   rms error\n";
    for s in &report.spas {
        let settling = match s.settling_time_secs {
            Some(t) => format!("{t:>6.2} s"),
            None => "     n/a".into(),
        };
        text += &format!(
            "    {:>3}  {:>7}  {:>7}  {settling}   {:>8.1} … {:>6.1}        {:>7}\n",
            s.spa,
            percent(s.final_occlusion, 1),
            percent(s.final_reference, 1),
            s.pressure_min_kpa,
            s.pressure_max_kpa,
            percent(s.tracking_rms, 2),
        );
    }
    print(&text)
}
