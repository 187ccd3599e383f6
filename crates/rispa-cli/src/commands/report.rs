//! `rispa report`: a `ReportRequest` from the flags; prints the page's path.

use anyhow::Result;
use rispa_mcap::Invocation;
use rispa_ops::{Context, Report, Step};

use super::print;
use crate::cli::ReportArgs;

pub fn run(args: &ReportArgs) -> Result<()> {
    let summary = Report {
        inputs: args.inputs.clone(),
        output: args.output.clone(),
        options: super::plot::options(&args.size),
    }
    .run(&mut Context::new(Invocation::cli()))?;
    for skipped in &summary.skipped {
        eprintln!("warning: left out {skipped}");
    }
    print(&format!(
        "wrote {} ({} files, {} figures, {} tables; open it in a browser, it needs no network)\n",
        summary.path.display(),
        summary.files,
        summary.figures,
        summary.tables
    ))
}
