//! The one-page HTML report of a run: the paper's results section, for your files.
//!
//! One self-contained page (inline SVG figures and CSS, no script, nothing
//! fetched): the calibration (Fig. 8), the rig recordings grouped by
//! scenario — symmetric steps (Fig. 9, Table 2), asymmetric shapes
//! (Fig. 10), sine tracking (Fig. 11) — each group with a Table 2 style
//! table (target, median ± std, error, settling or tracking) beside the
//! paper's numbers where the experiment is one of the paper's, the figures,
//! and per recording the table of every SPA; then the trajectories with
//! their ring shapes (Fig. 6), the design figure, and the provenance of
//! every file.
//!
//! [`ReportRequest::run`] goes in four steps: *gather* reads and classifies
//! the files, *analyse* turns them into a `Page` (the tables as text, the
//! figures as inline SVG), *render* fills the askama template
//! `templates/report.html` with it, and *write* puts the page on disk
//! through the temporary-then-rename output of the other requests. The
//! template escapes every text with the crate's XML escaper
//! (`askama.toml`); only the SVG figures, which this crate wrote and
//! escaped itself, go in unescaped.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use askama::Template;
use rispa_core::error::FileError;
use rispa_core::scenario::Scenario;
use rispa_core::units::ratio_to_percent;
use serde::Serialize;

use crate::error::{Error, Result};
use crate::source::{pct, Content, Source};
use crate::{check_output, kinds::has_extension, render, write_output, FigureKind, PlotOptions};
use rispa_analysis::analysis::{analyze, median, Analysis, AnalysisOptions};
use rispa_analysis::calibration::{Calibration, SensorModel};

/// The paper's reported numbers (Hashem et al.; DESIGN.md, "Facts from the paper").
pub mod paper {
    /// Final occlusion error of the symmetric steps, (target, |error|) as ratios: 40 %: 7 %, 60 %: 1.5 %, 80 %: 1 %.
    pub const SYMMETRIC_ERRORS: [(f64, f64); 3] = [(0.4, 0.07), (0.6, 0.015), (0.8, 0.01)];
    /// Standard deviation of the sine tracking, (amplitude, std) as ratios: 40 %: 8 %, 60 %: 2.5 %, 80 %: 1.7 %.
    pub const SINE_TRACKING_STD: [(f64, f64); 3] = [(0.4, 0.08), (0.6, 0.025), (0.8, 0.017)];
    /// Settling time of the closed-loop steps (s): "about 3 s".
    pub const SETTLING_SECS: f64 = 3.0;

    /// The paper's number for `target` in `table`, if the paper ran that target.
    pub fn lookup(table: &[(f64, f64)], target: f64) -> Option<f64> {
        table
            .iter()
            .find(|(t, _)| (t - target).abs() < 0.005)
            .map(|&(_, value)| value)
    }
}

/// A report as a front end asks for it.
#[derive(Debug, Clone, PartialEq)]
pub struct ReportRequest {
    /// Directories (their `.mcap` and `.json` files) and files.
    pub inputs: Vec<PathBuf>,
    /// The `.html` page to write.
    pub output: PathBuf,
    /// How the figures are drawn.
    pub options: PlotOptions,
}

/// What a [`ReportRequest`] wrote.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReportSummary {
    /// The page written.
    pub path: PathBuf,
    /// Files in the report.
    pub files: usize,
    /// Figures drawn.
    pub figures: usize,
    /// Tables written.
    pub tables: usize,
    /// Files of the directories left out, with the reason.
    pub skipped: Vec<String>,
}

/// The files of `inputs`: each directory's `.mcap` and `.json` files in name order, then the files given.
fn expand(inputs: &[PathBuf], output: &Path) -> Result<(Vec<Source>, Vec<String>)> {
    let mut sources = Vec::new();
    let mut skipped = Vec::new();
    for input in inputs {
        if input.is_dir() {
            let mut entries: Vec<PathBuf> = std::fs::read_dir(input)
                .map_err(|e| FileError::new(input, e))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.is_file() && (has_extension(p, "mcap") || has_extension(p, "json")))
                .filter(|p| !rispa_mcap::output::same_file(p, output))
                .collect();
            entries.sort();
            for path in entries {
                match Source::load(&path) {
                    Ok(source) => sources.push(source),
                    Err(e) => skipped.push(format!("{}: {e}", path.display())),
                }
            }
        } else {
            sources.push(Source::load(input)?);
        }
    }
    if sources.is_empty() {
        return Err(Error::Options(format!(
            "no rispa file to report on in {}: give directories or files holding trajectories, recordings or calibrations",
            inputs
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        )));
    }
    Ok((sources, skipped))
}

/// A UTC date and time from nanoseconds since the Unix epoch (`2024-05-01 12:00:00 UTC`).
fn utc(time_ns: u64) -> String {
    let secs = time_ns / 1_000_000_000;
    let (days, rem) = ((secs / 86_400) as i64, secs % 86_400);
    // Civil date from days since 1970-01-01 (the proleptic Gregorian calendar).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1_460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02} {:02}:{:02}:{:02} UTC",
        rem / 3600,
        (rem / 60) % 60,
        rem % 60
    )
}

/// A signed percentage: `+1.23 %`.
fn signed(ratio: f64) -> String {
    if ratio.is_finite() {
        format!("{:+.2} %", ratio_to_percent(ratio))
    } else {
        "–".into()
    }
}

fn percent2(ratio: f64) -> String {
    if ratio.is_finite() {
        format!("{:.2} %", ratio_to_percent(ratio))
    } else {
        "–".into()
    }
}

/// What group of the results section a recording belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Experiment {
    Symmetric,
    Asymmetric,
    Sine,
    Other,
}

impl Experiment {
    fn of(scenario: Option<&Scenario>) -> Self {
        match scenario {
            Some(Scenario::Symmetric { .. }) => Self::Symmetric,
            Some(Scenario::Asymmetric { .. }) => Self::Asymmetric,
            Some(Scenario::Peristaltic { .. }) => Self::Sine,
            _ => Self::Other,
        }
    }

    fn heading(self) -> &'static str {
        match self {
            Self::Symmetric => "Symmetric occlusion (Fig. 9, Table 2)",
            Self::Asymmetric => "Asymmetric occlusion (Fig. 10)",
            Self::Sine => "Sine tracking (Fig. 11)",
            Self::Other => "Other recordings",
        }
    }
}

/// A table of the page: its class, its head and its rows, as text.
struct Table {
    class: &'static str,
    head: Vec<&'static str>,
    rows: Vec<Vec<String>>,
}

/// A figure of the page: the SVG drawn with its caption, or why none could be drawn.
enum PageFigure {
    Drawn {
        kind: FigureKind,
        svg: String,
        caption: String,
    },
    Missing {
        kind: FigureKind,
        why: String,
    },
}

impl PageFigure {
    /// Draws the figure of `kind` for `sources`.
    fn draw(kind: FigureKind, sources: &[&Source], caption: &str, options: &PlotOptions) -> Self {
        match render(kind, sources, options) {
            Ok((svg, _)) => Self::Drawn {
                kind,
                svg,
                caption: caption.to_string(),
            },
            Err(e) => Self::Missing {
                kind,
                why: e.to_string(),
            },
        }
    }
}

/// One calibration: its figure and the table of its SPAs and sensors.
struct CalibrationSection {
    name: String,
    figure: PageFigure,
    table: Table,
}

/// A rig recording that could not be analysed, and why.
struct NotAnalysed {
    name: String,
    why: String,
}

/// The groups of one experiment, under its heading.
struct ExperimentSection {
    experiment: Experiment,
    groups: Vec<GroupSection>,
}

/// The recordings of one experiment and one control: the summary table, the figures, the per-SPA tables.
struct GroupSection {
    control: String,
    table: Table,
    figures: Vec<PageFigure>,
    members: Vec<MemberSection>,
}

/// The per-SPA table of one recording.
struct MemberSection {
    name: String,
    repeats: usize,
    measurement: String,
    table: Table,
}

/// The paper's symmetric results, said under the groups.
struct SymmetricNote {
    errors: String,
    settling_secs: f64,
}

/// One trajectory and its figures.
struct TrajectorySection {
    name: String,
    figures: Vec<PageFigure>,
}

/// The whole page, ready for its template (`templates/report.html`).
#[derive(Template)]
#[template(path = "report.html")]
struct Page {
    style: &'static str,
    files: usize,
    inputs: String,
    written: String,
    version: &'static str,
    final_window_secs: f64,
    calibrations: Vec<CalibrationSection>,
    not_analysed: Vec<NotAnalysed>,
    experiments: Vec<ExperimentSection>,
    symmetric_note: Option<SymmetricNote>,
    trajectories: Vec<TrajectorySection>,
    design: PageFigure,
    provenance: Table,
    skipped: Vec<String>,
}

impl Page {
    /// Every figure of the page, drawn or not.
    fn figures(&self) -> impl Iterator<Item = &PageFigure> {
        let calibrations = self.calibrations.iter().map(|c| &c.figure);
        let groups = self.groups().flat_map(|g| &g.figures);
        let trajectories = self.trajectories.iter().flat_map(|t| &t.figures);
        calibrations
            .chain(groups)
            .chain(trajectories)
            .chain(std::iter::once(&self.design))
    }

    /// Every table of the page.
    fn tables(&self) -> impl Iterator<Item = &Table> {
        let calibrations = self.calibrations.iter().map(|c| &c.table);
        let groups = self
            .groups()
            .flat_map(|g| std::iter::once(&g.table).chain(g.members.iter().map(|m| &m.table)));
        calibrations
            .chain(groups)
            .chain(std::iter::once(&self.provenance))
    }

    fn groups(&self) -> impl Iterator<Item = &GroupSection> {
        self.experiments.iter().flat_map(|e| &e.groups)
    }

    /// Figures drawn (the ones that could not be are a note on the page).
    fn drawn_figures(&self) -> usize {
        self.figures()
            .filter(|f| matches!(f, PageFigure::Drawn { .. }))
            .count()
    }
}

/// The files of a report, read and sorted out.
struct Gathered {
    sources: Vec<Source>,
    /// Files of the directories left out, with the reason.
    skipped: Vec<String>,
}

/// Reads the files of `inputs`; a staircase whose calibration is one of the JSONs is shown with it, not again.
fn gather(inputs: &[PathBuf], output: &Path) -> Result<Gathered> {
    let (mut sources, skipped) = expand(inputs, output)?;
    let jsons: Vec<Calibration> = sources
        .iter()
        .filter(|s| matches!(s.content, Content::Calibration { .. }))
        .filter_map(|s| s.calibration().cloned())
        .collect();
    sources.retain(|s| match &s.content {
        Content::Staircase {
            calibration: Some(c),
            ..
        } => !jsons.iter().any(|j| crate::source::same_calibration(j, c)),
        _ => true,
    });
    Ok(Gathered { sources, skipped })
}

/// Analyses the recordings, draws the figures and fills the tables of the page.
fn analyse(gathered: &Gathered, inputs: &[PathBuf], options: &PlotOptions) -> Page {
    let sources = &gathered.sources;
    let (groups, not_analysed) = rig_groups(sources);
    Page {
        style: STYLE,
        files: sources.len(),
        inputs: inputs
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", "),
        written: utc(rispa_mcap::provenance::now_ns()),
        version: env!("CARGO_PKG_VERSION"),
        final_window_secs: AnalysisOptions::default().final_window_secs,
        calibrations: calibration_sections(sources, options),
        not_analysed,
        symmetric_note: symmetric_note(&groups),
        experiments: experiment_sections(&groups, options),
        trajectories: trajectory_sections(sources, options),
        design: design_figure(sources, options),
        provenance: Table {
            class: "provenance",
            head: PROVENANCE_HEAD.to_vec(),
            rows: provenance_rows(sources),
        },
        skipped: gathered.skipped.clone(),
    }
}

const CALIBRATION_HEAD: [&str; 7] = [
    "SPA",
    "occlusion over the valve range",
    "map interpolation RMS",
    "sensor law",
    "sensor RMS",
    "sensor max",
    "points",
];

const SPA_HEAD: [&str; 8] = [
    "SPA",
    "target",
    "final (median ± std)",
    "error",
    "settling / tracking",
    "truth error",
    "hold kPa",
    "region",
];

const PROVENANCE_HEAD: [&str; 9] = [
    "file",
    "what",
    "made by",
    "command line",
    "rispa",
    "started",
    "seed",
    "inputs",
    "contents",
];

/// The head of an experiment's summary table: sine tracking shows its tracking, steps their settling.
fn results_head(experiment: Experiment) -> Vec<&'static str> {
    let sine = experiment == Experiment::Sine;
    vec![
        "recording",
        "target",
        "final (median ± std)",
        "error",
        if sine {
            "tracking std (median over SPAs)"
        } else {
            "|error| (median over SPAs)"
        },
        if sine {
            "tracking std"
        } else {
            "settling (2 %)"
        },
        "truth |error|",
        "the paper",
    ]
}

/// Each calibration with its figure and table.
fn calibration_sections(sources: &[Source], options: &PlotOptions) -> Vec<CalibrationSection> {
    sources
        .iter()
        .filter_map(|source| Some((source, source.calibration()?)))
        .map(|(source, calibration)| CalibrationSection {
            name: source.name(),
            figure: PageFigure::draw(
                FigureKind::Calibration,
                &[source],
                &format!(
                    "{}: (a) the staircase, (b) the reference occlusion of each SPA, (c) pressure → occlusion per SPA with the mean ± std of all SPAs, (d) counts → occlusion per sensor.",
                    source.describe()
                ),
                options,
            ),
            table: Table {
                class: "calibration",
                head: CALIBRATION_HEAD.to_vec(),
                rows: calibration_rows(calibration),
            },
        })
        .collect()
}

/// One row per SPA and its sensor: the map's range and fit, the sensor's law and residuals.
fn calibration_rows(calibration: &Calibration) -> Vec<Vec<String>> {
    calibration
        .spas
        .iter()
        .zip(&calibration.sensors)
        .enumerate()
        .map(|(i, (spa, sensor))| {
            vec![
                i.to_string(),
                format!(
                    "{} … {}",
                    percent2(spa.occlusion_range.0),
                    percent2(spa.occlusion_range.1)
                ),
                percent2(spa.interpolation_rms),
                match sensor.model {
                    SensorModel::InverseSquare { .. } => "inverse square".to_string(),
                    SensorModel::Piecewise { .. } => "piecewise linear".to_string(),
                },
                percent2(sensor.rms_residual),
                percent2(sensor.max_residual),
                sensor.points.to_string(),
            ]
        })
        .collect()
}

/// The rig recordings with their analyses, by experiment and then by control.
type Groups<'a> = BTreeMap<(Experiment, String), Vec<(&'a Source, Analysis)>>;

/// Analyses every rig recording and groups it; the ones that cannot be analysed are noted.
fn rig_groups(sources: &[Source]) -> (Groups<'_>, Vec<NotAnalysed>) {
    let mut groups = Groups::new();
    let mut not_analysed = Vec::new();
    for source in sources
        .iter()
        .filter(|s| matches!(s.content, Content::Rig(_)))
    {
        let Some(recording) = source.recording() else {
            continue;
        };
        match analyze(recording, &AnalysisOptions::default()) {
            Ok(analysis) => {
                let experiment = Experiment::of(source.scenario().as_ref());
                groups
                    .entry((experiment, control(source, sources)))
                    .or_default()
                    .push((source, analysis));
            }
            Err(e) => not_analysed.push(NotAnalysed {
                name: source.name(),
                why: e.to_string(),
            }),
        }
    }
    (groups, not_analysed)
}

/// How a recording was controlled, as its group's heading says it.
fn control(source: &Source, sources: &[Source]) -> String {
    match source.control().as_deref() {
        Some("closed_loop") => "Closed loop (online LQR on the calibrated sensors)".to_string(),
        _ => match replayed_map(source, sources) {
            Some(m) if m.starts_with("calibrated") => {
                "Open loop, trajectories with the calibrated feed-forward".to_string()
            }
            Some(_) => {
                "Open loop, the linear model's trajectories (the paper's method)".to_string()
            }
            None => "Open loop".to_string(),
        },
    }
}

/// The groups under their experiments' headings, in the order of the experiments.
fn experiment_sections(groups: &Groups<'_>, options: &PlotOptions) -> Vec<ExperimentSection> {
    let mut sections: Vec<ExperimentSection> = Vec::new();
    for ((experiment, control), members) in groups {
        let group = group_section(*experiment, control, members, options);
        match sections.last_mut() {
            Some(section) if section.experiment == *experiment => section.groups.push(group),
            _ => sections.push(ExperimentSection {
                experiment: *experiment,
                groups: vec![group],
            }),
        }
    }
    sections
}

const RECORDING_CAPTION: &str = "Per SPA: the median over repeats of the calibrated sensor occlusion with a ±1 standard deviation band, the mock rig's truth (dotted), the reference (red dashed) and the simulation of the replayed trajectory (dash-dot).";
const RECORDING_SHAPE_CAPTION: &str = "The ring at chosen times (median over repeats), the reference dashed in red, the truth dotted.";

/// One group: its summary table, its figures and the per-SPA table of each recording.
fn group_section(
    experiment: Experiment,
    control: &str,
    members: &[(&Source, Analysis)],
    options: &PlotOptions,
) -> GroupSection {
    let refs: Vec<&Source> = members.iter().map(|(s, _)| *s).collect();
    let mut figures = vec![PageFigure::draw(
        FigureKind::Recording,
        &refs,
        RECORDING_CAPTION,
        options,
    )];
    if experiment == Experiment::Asymmetric {
        figures.push(PageFigure::draw(
            FigureKind::Shape,
            &refs,
            RECORDING_SHAPE_CAPTION,
            options,
        ));
    }
    GroupSection {
        control: control.to_string(),
        table: Table {
            class: "results",
            head: results_head(experiment),
            rows: members
                .iter()
                .map(|(s, a)| summary_row(s, a, experiment))
                .collect(),
        },
        figures,
        members: members
            .iter()
            .map(|(source, analysis)| MemberSection {
                name: source.name(),
                repeats: analysis.repeats,
                measurement: analysis.measurement.clone(),
                table: Table {
                    class: "spas",
                    head: SPA_HEAD.to_vec(),
                    rows: spa_rows(analysis),
                },
            })
            .collect(),
    }
}

/// The paper's symmetric errors, when the page shows symmetric steps.
fn symmetric_note(groups: &Groups<'_>) -> Option<SymmetricNote> {
    groups
        .keys()
        .any(|(e, _)| *e == Experiment::Symmetric)
        .then(|| SymmetricNote {
            errors: paper::SYMMETRIC_ERRORS
                .iter()
                .map(|(_, e)| percent2(*e))
                .collect::<Vec<_>>()
                .join(", "),
            settling_secs: paper::SETTLING_SECS,
        })
}

/// Each trajectory with its figure and its ring shapes.
fn trajectory_sections(sources: &[Source], options: &PlotOptions) -> Vec<TrajectorySection> {
    sources
        .iter()
        .filter(|s| matches!(s.content, Content::Trajectory(_)))
        .map(|source| TrajectorySection {
            name: source.name(),
            figures: vec![
                PageFigure::draw(
                    FigureKind::Trajectory,
                    &[source],
                    &format!("{}: occlusion and pressure per SPA, the reference dashed, the valve range dotted.", source.describe()),
                    options,
                ),
                PageFigure::draw(
                    FigureKind::Shape,
                    &[source],
                    "The ring at chosen times: the lumen polygon through the tips, the reference dashed in red.",
                    options,
                ),
            ],
        })
        .collect()
}

/// The design figure, with the ring parameters of the first file that has them.
fn design_figure(sources: &[Source], options: &PlotOptions) -> PageFigure {
    let with_params: Vec<&Source> = sources
        .iter()
        .filter(|s| s.parameters().is_some())
        .take(1)
        .collect();
    PageFigure::draw(
        FigureKind::Design,
        &with_params,
        "The most SPAs of the tip width that fit side by side at each symmetric occlusion.",
        options,
    )
}

impl ReportRequest {
    /// Reads every file, analyses the recordings, draws the figures and writes the page.
    ///
    /// # Errors
    /// [`Error::FigureOutput`] for an output that is not an `.html` name in
    /// an existing directory, [`Error::Options`] for bad options or no rispa
    /// file at all, a file given by name that cannot be read; write errors.
    /// Files of a directory that cannot be read are listed, not fatal.
    pub fn run(&self) -> Result<ReportSummary> {
        self.check()?;
        let gathered = gather(&self.inputs, &self.output)?;
        let page = analyse(&gathered, &self.inputs, &self.options);
        let html = page
            .render()
            .map_err(|e| Error::Figure(format!("the report page cannot be rendered: {e}")))?;
        write_output(&self.output, html.as_bytes())?;
        Ok(ReportSummary {
            path: self.output.clone(),
            files: gathered.sources.len(),
            figures: page.drawn_figures(),
            tables: page.tables().count(),
            skipped: gathered.skipped,
        })
    }

    /// Checks the output name and the options before anything is read.
    fn check(&self) -> Result<()> {
        if !(has_extension(&self.output, "html") || has_extension(&self.output, "htm")) {
            return Err(Error::FigureOutput {
                path: self.output.clone(),
                why: "give a .html file name".into(),
            });
        }
        check_output(&self.output)?;
        self.options.validate()
    }
}

/// The summary row of a recording in its group's table.
fn summary_row(source: &Source, analysis: &Analysis, experiment: Experiment) -> Vec<String> {
    let rows = &analysis.rows;
    let of = |f: &dyn Fn(&rispa_analysis::analysis::SpaRow) -> f64| -> f64 {
        median(
            &rows
                .iter()
                .map(f)
                .filter(|v| v.is_finite())
                .collect::<Vec<_>>(),
        )
    };
    let target = of(&|r| r.target);
    let final_median = of(&|r| r.measured.final_median);
    let final_std = of(&|r| r.measured.final_std);
    let settled: Vec<f64> = rows
        .iter()
        .filter_map(|r| r.measured.settling_time_secs)
        .collect();
    let settling = if settled.is_empty() {
        "not settled".to_string()
    } else {
        format!(
            "{:.2} s ({}/{} SPAs)",
            median(&settled),
            settled.len(),
            rows.len()
        )
    };
    let tracking = of(&|r| r.measured.tracking_error_std.unwrap_or(f64::NAN));
    let truth = analysis
        .truth_median_abs_error
        .map(percent2)
        .unwrap_or_else(|| "–".into());
    let scenario = source.scenario();
    let (paper, ours) = match (experiment, &scenario) {
        (Experiment::Symmetric, Some(Scenario::Symmetric { occlusion })) => (
            paper::lookup(&paper::SYMMETRIC_ERRORS, *occlusion)
                .map(|e| format!("error {}", percent2(e))),
            percent2(analysis.median_abs_error),
        ),
        (Experiment::Sine, Some(Scenario::Peristaltic { amplitude, .. })) => (
            paper::lookup(&paper::SINE_TRACKING_STD, *amplitude)
                .map(|e| format!("tracking std {}", percent2(e))),
            percent2(tracking),
        ),
        _ => (None, percent2(analysis.median_abs_error)),
    };
    let shown_target = match (&scenario, experiment) {
        (Some(Scenario::Peristaltic { amplitude, .. }), Experiment::Sine) => {
            format!("wave to {}", pct(*amplitude))
        }
        (Some(Scenario::Asymmetric { occlusions }), _) => {
            occlusions
                .iter()
                .map(|o| crate::chart::tick(ratio_to_percent(*o)))
                .collect::<Vec<_>>()
                .join("/")
                + " %"
        }
        _ => percent2(target),
    };
    vec![
        source.name(),
        shown_target,
        format!("{} ± {}", percent2(final_median), percent2(final_std)),
        signed(of(&|r| r.measured.error)),
        ours,
        if experiment == Experiment::Sine {
            percent2(tracking)
        } else {
            settling
        },
        truth,
        paper.unwrap_or_else(|| "–".into()),
    ]
}

/// The per-SPA table of one recording (as `rispa analyze` prints it).
fn spa_rows(analysis: &Analysis) -> Vec<Vec<String>> {
    analysis
        .rows
        .iter()
        .map(|r| {
            let m = &r.measured;
            vec![
                r.spa.to_string(),
                percent2(r.target),
                format!("{} ± {}", percent2(m.final_median), percent2(m.final_std)),
                signed(m.error),
                if r.moving {
                    m.tracking_error_std
                        .map(|s| format!("tracking std {}", percent2(s)))
                        .unwrap_or_else(|| "–".into())
                } else {
                    match m.settling_time_secs {
                        Some(t) => format!("{t:.2} s ({}/{})", m.settled_repeats, analysis.repeats),
                        None => "not settled".into(),
                    }
                },
                r.truth
                    .as_ref()
                    .map(|t| signed(t.error))
                    .unwrap_or_else(|| "–".into()),
                format!("{:.1}", r.hold_pressure_kpa),
                if r.nonlinear {
                    "nonlinear (< 35 % or < −10 kPa)".into()
                } else {
                    "linear".into()
                },
            ]
        })
        .collect()
}

/// The static map of the trajectory a recording replayed, if it can be found.
fn replayed_map(source: &Source, sources: &[Source]) -> Option<String> {
    let named = PathBuf::from(source.detail("source_trajectory")?);
    let name = named.file_name()?.to_string_lossy().into_owned();
    let from_list = sources
        .iter()
        .find(|s| matches!(s.content, Content::Trajectory(_)) && s.name() == name);
    let loaded;
    let trajectory = match from_list {
        Some(t) => t,
        None => {
            let beside = source.path.parent()?.join(&name);
            let path = [named, beside].into_iter().find(|p| p.is_file())?;
            loaded = Source::load(&path).ok()?;
            &loaded
        }
    };
    trajectory.detail("static_map")
}

fn provenance_rows(sources: &[Source]) -> Vec<Vec<String>> {
    sources
        .iter()
        .map(|s| {
            let p = s.provenance();
            let (made, line, version, when, seed) = match &p {
                Some(p) => (
                    p.command.clone(),
                    p.invocation
                        .command_line
                        .clone()
                        .unwrap_or_else(|| format!("({} call)", p.invocation.interface.name())),
                    s.detail("tool_version").unwrap_or_else(|| "?".into()),
                    utc(p.start_time_ns),
                    p.seed.map(|s| s.to_string()).unwrap_or_else(|| "–".into()),
                ),
                None => match s.calibration() {
                    Some(c) => (
                        "calibrate".into(),
                        "–".into(),
                        c.tool_version.clone(),
                        "–".into(),
                        c.rig.instance.clone(),
                    ),
                    None => ("?".into(), "–".into(), "?".into(), "–".into(), "–".into()),
                },
            };
            let inputs = [
                s.detail("source_trajectory")
                    .map(|t| format!("trajectory {t}")),
                s.detail("calibration_file")
                    .map(|c| format!("calibration {c}")),
                s.detail("rig").map(|_| s.rig_name()),
            ]
            .into_iter()
            .flatten()
            .collect::<Vec<_>>()
            .join("; ");
            let messages = s
                .recording()
                .map(|r| {
                    format!(
                        "{} messages, {:.1} s",
                        r.topic_counts.values().sum::<u64>(),
                        r.duration_secs()
                    )
                })
                .unwrap_or_else(|| "–".into());
            vec![
                s.path.display().to_string(),
                s.describe(),
                made,
                line,
                version,
                when,
                seed,
                if inputs.is_empty() {
                    "–".into()
                } else {
                    inputs
                },
                messages,
            ]
        })
        .collect()
}

const STYLE: &str = "body{font-family:'DejaVu Sans',Verdana,sans-serif;max-width:1000px;margin:2em auto;padding:0 1em;color:#222;line-height:1.4}\
h1{font-size:1.6em}h2{font-size:1.3em;border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:2em}h3{font-size:1.05em}\
table{border-collapse:collapse;margin:.8em 0;font-size:.85em}th,td{border:1px solid #ccc;padding:.25em .5em;text-align:right}\
th{background:#f2f2f2}td:first-child,th:first-child{text-align:left}table.provenance td{text-align:left;word-break:break-word}\
figure{margin:1em 0}figure svg{max-width:100%;height:auto;display:block}figcaption{font-size:.85em;color:#555}\
.note{color:#666;font-size:.9em}details{margin:.5em 0}summary{cursor:pointer}";

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dates_are_civil_utc() {
        assert_eq!(utc(0), "1970-01-01 00:00:00 UTC");
        // 2000-02-29 12:34:56 UTC, a leap day.
        assert_eq!(utc(951_827_696 * 1_000_000_000), "2000-02-29 12:34:56 UTC");
    }

    /// A page with none of the sections that need files, a figure that could not be drawn and a note.
    fn bare_page() -> Page {
        Page {
            style: "",
            files: 0,
            inputs: "in & <out>".into(),
            written: utc(0),
            version: "0",
            final_window_secs: 1.0,
            calibrations: Vec::new(),
            not_analysed: vec![NotAnalysed {
                name: "a's.mcap".into(),
                why: "no \"repeats\"".into(),
            }],
            experiments: Vec::new(),
            symmetric_note: None,
            trajectories: Vec::new(),
            design: PageFigure::Missing {
                kind: FigureKind::Design,
                why: "a < b".into(),
            },
            provenance: Table {
                class: "provenance",
                head: vec!["file"],
                rows: vec![vec!["x&y".into()]],
            },
            skipped: vec!["b.json: <bad>".into()],
        }
    }

    #[test]
    fn the_template_escapes_text_once_and_keeps_the_lines() {
        let html = bare_page().render().unwrap();
        assert!(html.contains("<p>0 files from in &amp; &lt;out&gt;, written 1970-01-01"));
        assert!(html.contains(
            "</p>\n<p class=\"note\">a&apos;s.mcap: not analysed: no &quot;repeats&quot;</p>\n<h2>Design"
        ));
        assert!(html.contains(
            "</h2>\n<p class=\"note\">No design figure: a &lt; b</p>\n<h2>Provenance</h2>\n"
        ));
        assert!(html.contains(
            "<table class=\"provenance\"><thead><tr><th>file</th></tr></thead><tbody>\n<tr><td>x&amp;y</td></tr>\n</tbody></table>\n"
        ));
        assert!(html.ends_with(
            "<h3>Files left out</h3><ul>\n<li>b.json: &lt;bad&gt;</li>\n</ul>\n</body></html>\n"
        ));
        assert_eq!(bare_page().drawn_figures(), 0);
        assert_eq!(bare_page().tables().count(), 1);
    }

    #[test]
    fn the_papers_numbers_are_found_by_target() {
        assert_eq!(paper::lookup(&paper::SYMMETRIC_ERRORS, 0.6), Some(0.015));
        assert_eq!(paper::lookup(&paper::SINE_TRACKING_STD, 0.8), Some(0.017));
        assert_eq!(paper::lookup(&paper::SYMMETRIC_ERRORS, 0.5), None);
    }
}
