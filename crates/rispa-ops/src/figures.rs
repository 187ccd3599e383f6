//! `plot`, `report` and `layout`: figures of rispa files, the HTML page, the
//! Foxglove layout (behind the `figures` feature).

use std::path::{Path, PathBuf};

use rispa_figures::layout::LayoutRequest;
use rispa_figures::report::{ReportRequest, ReportSummary};
use rispa_figures::{FigureKind, PlotOptions, PlotReport, PlotRequest};
use serde::Serialize;

use crate::context::{Context, Step};
use crate::error::Result;
use crate::inputs::{refuse_outputs_over_inputs, InputFile, OutputFile};

/// Refuses an `output` that is one of `inputs` (or whose temporary is).
fn refuse_output_over(output: &Path, inputs: &[PathBuf]) -> Result<()> {
    let inputs: Vec<InputFile<'_>> = inputs
        .iter()
        .map(|path| InputFile {
            what: "one of the inputs",
            path,
        })
        .collect();
    refuse_outputs_over_inputs(output, &[OutputFile::output(output)], &inputs)
}

/// `plot` as a front end asks for it: the files, the output, the kind and options.
#[derive(Debug, Clone, PartialEq)]
pub struct Plot {
    /// Trajectories, recordings, a calibration.
    pub inputs: Vec<PathBuf>,
    /// The image (`.svg` or `.png`).
    pub output: PathBuf,
    /// The figure; None: from the first file.
    pub kind: Option<FigureKind>,
    /// Size, scale, times, tip widths.
    pub options: PlotOptions,
}

impl Step for Plot {
    type Report = PlotReport;

    fn run(&self, _context: &mut Context<'_>) -> Result<PlotReport> {
        refuse_output_over(&self.output, &self.inputs)?;
        Ok(PlotRequest {
            inputs: self.inputs.clone(),
            output: self.output.clone(),
            kind: self.kind,
            options: self.options.clone(),
        }
        .run()?)
    }
}

/// `report` as a front end asks for it: directories and files, the page, the figure options.
#[derive(Debug, Clone, PartialEq)]
pub struct Report {
    /// Directories (their `.mcap` and `.json` files) and files.
    pub inputs: Vec<PathBuf>,
    /// The page (`.html`).
    pub output: PathBuf,
    /// Size and scale of every figure.
    pub options: PlotOptions,
}

impl Step for Report {
    type Report = ReportSummary;

    fn run(&self, _context: &mut Context<'_>) -> Result<ReportSummary> {
        refuse_output_over(&self.output, &self.inputs)?;
        Ok(ReportRequest {
            inputs: self.inputs.clone(),
            output: self.output.clone(),
            options: self.options.clone(),
        }
        .run()?)
    }
}

/// `layout` as a front end asks for it: the file and the SPAs to plot.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    /// The layout (`.json`).
    pub output: PathBuf,
    /// SPAs to plot.
    pub n_spas: usize,
}

/// What a [`Layout`] wrote.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LayoutReport {
    /// The layout file.
    pub path: PathBuf,
    /// SPAs plotted.
    pub n_spas: usize,
    /// Plot series in the layout.
    pub series: usize,
}

impl Step for Layout {
    type Report = LayoutReport;

    fn run(&self, _context: &mut Context<'_>) -> Result<LayoutReport> {
        let series = LayoutRequest {
            output: self.output.clone(),
            n_spas: self.n_spas,
        }
        .run()?;
        Ok(LayoutReport {
            path: self.output.clone(),
            n_spas: self.n_spas,
            series,
        })
    }
}
