//! `rispa layout`: a `rispa_ops::Layout` from the flags; prints the file written.

use anyhow::Result;
use rispa_mcap::Invocation;
use rispa_ops::{Context, Layout, Step};

use super::print;
use crate::cli::LayoutArgs;

pub fn run(args: &LayoutArgs) -> Result<()> {
    let report = Layout {
        output: args.output.clone(),
        n_spas: args.spas,
    }
    .run(&mut Context::new(Invocation::cli()))?;
    print(&format!(
        "wrote {} (Foxglove layout: 3D panel on /rispa/scene, {} plot series for {} SPAs, the log); import it with Layouts → Import from file\n",
        report.path.display(),
        report.series,
        report.n_spas
    ))
}
