//! Figures of trajectories, rig recordings and calibrations, the one-page HTML report, and the Foxglove layout.
//!
//! **What a file is** decides the figure when none is asked for: a trajectory
//! (`rispa generate`) gets [`FigureKind::Trajectory`], a rig recording
//! (`rispa replay`) [`FigureKind::Recording`], a calibration (`cal.json` or
//! its `cal.staircase.mcap`) [`FigureKind::Calibration`].
//!
//! | kind | shows | the paper |
//! | --- | --- | --- |
//! | trajectory | occlusion (%) and pressure (kPa) per SPA over time, the reference dashed, the valve range dotted, clamped commands marked | Fig. 6, 9 (simulation) |
//! | recording | per SPA: the median over repeats of the measured occlusion with a ±1 standard deviation band, the mock's truth, the reference and the replayed trajectory's simulation | Fig. 9, 10, 11 |
//! | calibration | the staircase over time, pressure → occlusion per SPA with the mean ± std of all SPAs and each fit, counts → occlusion per sensor with its fit | Fig. 8 |
//! | shape | the tips and lumen polygon at chosen times, the reference as a red dashed polygon, the truth dotted | Fig. 6, 10 |
//! | design | the most SPAs of a tip width that fit against occlusion, $\lfloor \pi / \arcsin(w/D_c) \rfloor$ | Fig. 2 |
//!
//! Occlusion is the radial ratio $q/R_0$ in every figure, shown in percent.
//!
//! **Drawing.** Figures are drawn with plotters on an SVG canvas of this
//! crate (`svg.rs`): each series is an SVG group `<g data-series="…">`, text
//! asks for DejaVu Sans. PNGs are that SVG rasterised by resvg with DejaVu
//! Sans bundled in the binary (the `dejavu` crate; Bitstream Vera licence),
//! so a PNG looks the same on every machine and needs no installed font.
//! Default sizes suit a screen and print at one paper column (one panel,
//! 480 px wide: 12 px text is 6.3 pt at 3.5 in) or two (grids, 960 px);
//! PNGs are rendered at twice that size by default.
//!
//! **Requests.** [`PlotRequest`] draws one figure to `.svg` or `.png`,
//! [`report::ReportRequest`] writes the HTML report, [`layout::LayoutRequest`]
//! the Foxglove layout. Each checks its output name before reading anything
//! and writes through a temporary renamed at the end, so a failure leaves no
//! file.
//!
//! **The report** is made in four steps, each a function of
//! [`report`]: *gather* reads the files and sorts them out, *analyse*
//! analyses the recordings and turns everything into the page's data (the
//! tables as text, the figures as inline SVG drawn as above), *render* fills
//! the askama template `templates/report.html` (checked when the crate
//! compiles), *write* puts the page on disk like any other output. The
//! template escapes every text it is given with the XML escaper the SVG
//! figures use (`askama.toml` names it); only the
//! figures and the style sheet are inserted as they are. The page is
//! self-contained: inline SVG and CSS, no script, nothing fetched.

mod chart;
mod data;
pub mod error;
mod kinds;
pub mod layout;
mod raster;
pub mod report;
mod source;
mod svg;

use std::io::Write as _;
use std::path::{Path, PathBuf};

use rispa_core::choice::Choice;
use rispa_core::error::FileError;
use rispa_mcap::output::{FileOutput, Output};
use serde::{Deserialize, Serialize};

pub use error::{Error, Result};
pub use raster::MAX_PNG_PIXELS;
use source::Source;

/// What a figure shows (see the [module docs](self)).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FigureKind {
    /// Occlusion and pressure per SPA over time.
    Trajectory,
    /// Median ± std over repeats per SPA, with truth, reference and simulation.
    Recording,
    /// The staircase, the pressure → occlusion maps and the sensor fits.
    Calibration,
    /// The ring's tips and lumen polygon at chosen times.
    Shape,
    /// The most SPAs that fit against occlusion.
    Design,
}

impl Choice for FigureKind {
    const WHAT: &'static str = "figure kind";
    const VARIANTS: &'static [(Self, &'static str, &'static str)] = &[
        (
            Self::Trajectory,
            "trajectory",
            "Occlusion and pressure per SPA over time, reference dashed, clamps marked",
        ),
        (
            Self::Recording,
            "recording",
            "Per SPA: median over repeats ± std, the truth, the reference, the simulation",
        ),
        (
            Self::Calibration,
            "calibration",
            "The staircase, pressure → occlusion per SPA, counts → occlusion per sensor",
        ),
        (
            Self::Shape,
            "shape",
            "The ring's tips and lumen polygon at chosen times",
        ),
        (
            Self::Design,
            "design",
            "The most SPAs that fit against occlusion, per tip width",
        ),
    ];
}

impl std::fmt::Display for FigureKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The image format, from the output's extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ImageFormat {
    /// Scalable vector graphics (`.svg`).
    Svg,
    /// A PNG rendered from the SVG (`.png`).
    Png,
}

impl ImageFormat {
    /// The format of `path`, by its extension.
    ///
    /// # Errors
    /// [`Error::FigureOutput`] for any extension but `.svg` and `.png`.
    pub fn of(path: &Path) -> Result<Self> {
        if kinds::has_extension(path, "svg") {
            Ok(Self::Svg)
        } else if kinds::has_extension(path, "png") {
            Ok(Self::Png)
        } else {
            Err(Error::FigureOutput {
                path: path.to_path_buf(),
                why: "give a .svg or .png file name (the extension picks the format)".into(),
            })
        }
    }
}

/// How a figure is drawn: its size and what it picks from the data.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlotOptions {
    /// Figure width (px); `None` takes the kind's default.
    pub width_px: Option<u32>,
    /// Figure height (px); `None` takes the kind's default.
    pub height_px: Option<u32>,
    /// PNG pixels per figure pixel.
    pub png_scale: f64,
    /// Times (s from the start) at which a shape figure draws the ring; empty: a spread over the run.
    pub times_secs: Vec<f64>,
    /// Tip widths (mm) of the design figure; empty: the ring's own.
    pub tip_widths_mm: Vec<f64>,
}

/// PNG pixels per figure pixel unless asked otherwise: sharp on high-density screens and in print.
pub const DEFAULT_PNG_SCALE: f64 = rispa_core::defaults::PNG_SCALE;
/// Smallest figure side (px): below it, text and axes no longer fit.
pub const MIN_SIZE_PX: u32 = 200;
/// Largest figure side (px).
pub const MAX_SIZE_PX: u32 = 6000;

impl Default for PlotOptions {
    fn default() -> Self {
        Self {
            width_px: None,
            height_px: None,
            png_scale: DEFAULT_PNG_SCALE,
            times_secs: Vec::new(),
            tip_widths_mm: Vec::new(),
        }
    }
}

impl PlotOptions {
    /// Checks every option.
    ///
    /// # Errors
    /// [`Error::Options`] naming the option and what is allowed.
    pub fn validate(&self) -> Result<()> {
        let bad = |message: String| Err(Error::Options(message));
        for (flag, value) in [
            ("--width-px", self.width_px),
            ("--height-px", self.height_px),
        ] {
            if let Some(v) = value {
                if !(MIN_SIZE_PX..=MAX_SIZE_PX).contains(&v) {
                    return bad(format!(
                        "{flag} {v} is not allowed: give {MIN_SIZE_PX} … {MAX_SIZE_PX} px"
                    ));
                }
            }
        }
        if !(self.png_scale.is_finite() && self.png_scale > 0.0 && self.png_scale <= 8.0) {
            return bad(format!(
                "--png-scale {} is not allowed: give a scale in (0, 8]",
                self.png_scale
            ));
        }
        if let Some(t) = self
            .times_secs
            .iter()
            .find(|t| !(t.is_finite() && **t >= 0.0))
        {
            return bad(format!(
                "--at-secs {t} is not allowed: give times (s) from the start, 0 or later"
            ));
        }
        if let Some(w) = self
            .tip_widths_mm
            .iter()
            .find(|w| !(w.is_finite() && **w > 0.0))
        {
            return bad(format!(
                "--tip-width-mm {w} is not allowed: give positive widths (mm)"
            ));
        }
        Ok(())
    }
}

/// One figure, as a front end asks for it.
#[derive(Debug, Clone, PartialEq)]
pub struct PlotRequest {
    /// The files: trajectories, recordings, calibrations (none for a design figure).
    pub inputs: Vec<PathBuf>,
    /// The image to write, `.svg` or `.png`.
    pub output: PathBuf,
    /// The figure; `None` picks it from the first file.
    pub kind: Option<FigureKind>,
    pub options: PlotOptions,
}

/// What a [`PlotRequest`] wrote.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PlotReport {
    /// The image written.
    pub path: PathBuf,
    pub kind: FigureKind,
    pub format: ImageFormat,
    /// The image's size (px; for a PNG, the figure's size times the scale).
    pub width_px: u32,
    pub height_px: u32,
    /// Panels and series drawn.
    pub panels: usize,
    pub series: usize,
    /// The figure's title and subtitle.
    pub title: String,
}

/// Checks that `path` can take an output: a file name in an existing directory.
pub(crate) fn check_output(path: &Path) -> Result<()> {
    let bad = |why: String| Error::FigureOutput {
        path: path.to_path_buf(),
        why,
    };
    if path.file_name().is_none() || path.is_dir() {
        return Err(bad("it is a directory; give a file name".into()));
    }
    let directory = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    if !directory.is_dir() {
        return Err(bad(format!(
            "the directory {} does not exist",
            directory.display()
        )));
    }
    Ok(())
}

/// Writes `bytes` to `path` through a temporary renamed at the end.
pub(crate) fn write_output(path: &Path, bytes: &[u8]) -> Result<()> {
    let mut output = FileOutput::create(path)?;
    if let Err(e) = output.write_all(bytes) {
        let _ = output.abandon();
        return Err(FileError::new(path, e).into());
    }
    output.complete()?;
    Ok(())
}

/// The loaded inputs, and the kind to draw.
fn sources_for(inputs: &[PathBuf], kind: Option<FigureKind>) -> Result<(Vec<Source>, FigureKind)> {
    let sources = inputs
        .iter()
        .map(|p| Source::load(p))
        .collect::<Result<Vec<_>>>()?;
    let Some(kind) = kind.or_else(|| sources.first().map(Source::default_kind)) else {
        return Err(Error::Options(
            "give at least one file (a trajectory, recording or calibration), or --kind design"
                .into(),
        ));
    };
    if sources.is_empty() && kind != FigureKind::Design {
        return Err(Error::Options(format!(
            "a {kind} figure needs a file: give a trajectory, recording or calibration"
        )));
    }
    if kind == FigureKind::Recording {
        // Trajectories may come along as the simulation to overlay.
        let rigs = sources
            .iter()
            .filter(|s| matches!(s.content, source::Content::Rig(_)))
            .count();
        for s in &sources {
            if rigs == 0 || !matches!(s.content, source::Content::Trajectory(_)) {
                s.check(kind)?;
            }
        }
    } else {
        for s in &sources {
            s.check(kind)?;
        }
    }
    Ok((sources, kind))
}

/// An image of a figure, in memory.
pub(crate) struct Rendered {
    pub bytes: Vec<u8>,
    pub width_px: u32,
    pub height_px: u32,
    pub panels: usize,
    pub series: usize,
    pub title: String,
}

/// Draws the figure of `kind` for `sources` as SVG text, with its counts.
pub(crate) fn render(
    kind: FigureKind,
    sources: &[&Source],
    options: &PlotOptions,
) -> Result<(String, Rendered)> {
    let figure = kinds::build(kind, sources, options)?;
    let svg = chart::render_svg(&figure)?;
    let rendered = Rendered {
        bytes: Vec::new(),
        width_px: figure.width_px,
        height_px: figure.height_px,
        panels: figure.panels.len(),
        series: figure.series_count(),
        title: match &figure.subtitle {
            Some(s) => format!("{} — {s}", figure.title),
            None => figure.title.clone(),
        },
    };
    Ok((svg, rendered))
}

impl PlotRequest {
    /// Reads the files, draws the figure and writes it.
    ///
    /// # Errors
    /// Before reading: [`Error::FigureOutput`] for an output that is not a
    /// `.svg`/`.png` name in an existing directory, [`Error::Options`] for
    /// bad options. Then the readers' errors, [`Error::NoFigureData`] for a
    /// file with nothing to show in this kind of figure, and drawing or
    /// writing errors. No file is left on any error.
    pub fn run(&self) -> Result<PlotReport> {
        let format = ImageFormat::of(&self.output)?;
        check_output(&self.output)?;
        self.options.validate()?;
        if let (ImageFormat::Png, Some(w), Some(h)) =
            (format, self.options.width_px, self.options.height_px)
        {
            // Before any file is read: the PNG's size is known already.
            let scale = self.options.png_scale;
            raster::check_png_size(f64::from(w) * scale, f64::from(h) * scale)?;
        }
        let (sources, kind) = sources_for(&self.inputs, self.kind)?;
        let refs: Vec<&Source> = sources.iter().collect();
        let (svg, mut rendered) = render(kind, &refs, &self.options)?;
        let (bytes, width_px, height_px) = match format {
            ImageFormat::Svg => (svg.into_bytes(), rendered.width_px, rendered.height_px),
            ImageFormat::Png => raster::png_from_svg(&svg, self.options.png_scale)?,
        };
        rendered.bytes = bytes;
        write_output(&self.output, &rendered.bytes)?;
        Ok(PlotReport {
            path: self.output.clone(),
            kind,
            format,
            width_px,
            height_px,
            panels: rendered.panels,
            series: rendered.series,
            title: rendered.title,
        })
    }
}
