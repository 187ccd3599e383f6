//! `rispa plot`: a `PlotRequest` from the flags; prints what was written.

use anyhow::Result;
use rispa_figures::PlotOptions;
use rispa_mcap::Invocation;
use rispa_ops::{Context, Plot, Step};

use super::print;
use crate::cli::{FigureSizeArgs, PlotArgs};

/// The drawing options of the size flags.
pub fn options(size: &FigureSizeArgs) -> PlotOptions {
    PlotOptions {
        width_px: size.width_px,
        height_px: size.height_px,
        png_scale: size.png_scale,
        ..PlotOptions::default()
    }
}

pub fn run(args: &PlotArgs) -> Result<()> {
    let request = Plot {
        inputs: args.files.clone(),
        output: args.output.clone(),
        kind: args.kind,
        options: PlotOptions {
            times_secs: args.at_secs.clone(),
            tip_widths_mm: args.tip_width_mm.clone(),
            ..options(&args.size)
        },
    };
    let report = request.run(&mut Context::new(Invocation::cli()))?;
    print(&format!(
        "wrote {} ({} figure, {}x{} px, {} panels, {} series): {}\n",
        report.path.display(),
        report.kind,
        report.width_px,
        report.height_px,
        report.panels,
        report.series,
        report.title
    ))
}
