//! `rispa recover`: a cut or damaged recording's intact chunks into a finished file.

use anyhow::{Context as _, Result};
use rispa_mcap::recover::{RecoveryReport, Skipped};
use rispa_mcap::Invocation;
use rispa_ops::{Context, Recover, Step};

use super::print;
use crate::cli::RecoverArgs;

pub fn run(args: &RecoverArgs) -> Result<()> {
    let report = Recover {
        broken: args.broken.clone(),
        output: args.output.clone(),
    }
    .run(&mut Context::new(Invocation::cli()))
    .with_context(|| format!("cannot recover {}", args.broken.display()))?;
    if args.json {
        return print(&(serde_json::to_string_pretty(&report)? + "\n"));
    }
    print(&text(&report))
}

/// A time from the start (s), or "the start"/"the end" where there is none.
fn at(secs: Option<f64>, otherwise: &str) -> String {
    secs.map_or_else(|| otherwise.to_string(), |s| format!("{s:.3} s"))
}

/// One line for a skipped stretch.
fn skipped_line(s: &Skipped) -> String {
    format!(
        "  skipped {} bytes at byte {} ({}): messages between {} and {} are lost\n",
        s.length_bytes,
        s.offset_bytes,
        s.why,
        at(s.after_secs, "the start"),
        at(s.before_secs, "the end"),
    )
}

/// The report as text, times in seconds from the start of the recording.
fn text(report: &RecoveryReport) -> String {
    let mut text = format!(
        "{}: {} messages in {} intact chunks, {} metadata records, {} attachments restored\n",
        report.path.display(),
        report.messages,
        report.chunks,
        report.metadata,
        report.attachments
    );
    for s in &report.skipped {
        text += &skipped_line(s);
    }
    if report.dropped_messages > 0 {
        text += &format!(
            "  {} messages of intact chunks dropped: their channel was defined only in a damaged part\n",
            report.dropped_messages
        );
    }
    if report.was_complete {
        if report.skipped.is_empty() {
            text += "  the file was whole (it had its footer): nothing was lost\n";
        }
    } else {
        if let Some(secs) = report.last_secs {
            text += &format!(
                "  the last message restored was logged at {secs:.3} s from the start; what came after it is lost\n"
            );
        }
        if let Some(why) = &report.stopped_because {
            text += &format!("  reading stopped at: {why}\n");
        }
    }
    if let Some(kept) = &report.kept_broken {
        text += &format!("  the damaged file is kept as {}\n", kept.display());
    }
    text
}
