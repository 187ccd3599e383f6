//! `rispa recover`: a cut recording's complete chunks into a finished file.

use anyhow::{Context as _, Result};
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
    let mut text = format!(
        "{}: {} messages, {} metadata records, {} attachments restored\n",
        report.path.display(),
        report.messages,
        report.metadata,
        report.attachments
    );
    if report.was_complete {
        text += "  the file was whole (it had its footer): nothing was lost\n";
    } else {
        if let Some(ns) = report.last_log_time_ns {
            text += &format!(
                "  the last message restored was logged at {ns} ns; what came after it is lost\n"
            );
        }
        if let Some(why) = &report.stopped_because {
            text += &format!("  reading stopped at: {why}\n");
        }
    }
    print(&text)
}
