//! `rispa layout`: a `LayoutRequest` from the flags; prints the file written.

use anyhow::Result;
use rispa_figures::layout::LayoutRequest;

use super::print;
use crate::cli::LayoutArgs;

pub fn run(args: &LayoutArgs) -> Result<()> {
    let series = LayoutRequest {
        output: args.output.clone(),
        n_spas: args.spas,
    }
    .run()?;
    print(&format!(
        "wrote {} (Foxglove layout: 3D panel on /rispa/scene, {series} plot series for {} SPAs, the log); import it with Layouts → Import from file\n",
        args.output.display(),
        args.spas
    ))
}
