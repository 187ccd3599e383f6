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

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use rispa_core::scenario::Scenario;
use rispa_core::units::ratio_to_percent;
use serde::Serialize;

use crate::error::{Error, Result};
use crate::source::{pct, Content, Source};
use crate::svg::escape;
use crate::{check_output, kinds::has_extension, render, write_output, FigureKind, PlotOptions};
use rispa_analysis::analysis::{analyze, median, Analysis, AnalysisOptions};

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
                .map_err(|e| Error::io(input, e))?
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
        return Err(Error::Options {
            message: format!(
                "no rispa file to report on in {}: give directories or files holding trajectories, recordings or calibrations",
                inputs
                    .iter()
                    .map(|p| p.display().to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        });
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

/// The page being written, with its counts.
struct Page {
    html: String,
    figures: usize,
    tables: usize,
    options: PlotOptions,
}

impl Page {
    fn figure(&mut self, kind: FigureKind, sources: &[&Source], caption: &str) {
        match render(kind, sources, &self.options) {
            Ok((svg, _)) => {
                let _ = writeln!(
                    self.html,
                    "<figure class=\"{kind}\">{svg}<figcaption>{}</figcaption></figure>",
                    escape(caption)
                );
                self.figures += 1;
            }
            Err(e) => {
                let _ = writeln!(
                    self.html,
                    "<p class=\"note\">No {kind} figure: {}</p>",
                    escape(&e.to_string())
                );
            }
        }
    }

    fn table(&mut self, head: &[&str], rows: &[Vec<String>], class: &str) {
        self.html
            .push_str(&format!("<table class=\"{class}\"><thead><tr>"));
        for h in head {
            let _ = write!(self.html, "<th>{}</th>", escape(h));
        }
        self.html.push_str("</tr></thead><tbody>\n");
        for row in rows {
            self.html.push_str("<tr>");
            for cell in row {
                let _ = write!(self.html, "<td>{}</td>", escape(cell));
            }
            self.html.push_str("</tr>\n");
        }
        self.html.push_str("</tbody></table>\n");
        self.tables += 1;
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

impl ReportRequest {
    /// Reads every file, analyses the recordings, draws the figures and writes the page.
    ///
    /// # Errors
    /// [`Error::FigureOutput`] for an output that is not an `.html` name in
    /// an existing directory, [`Error::Options`] for bad options or no rispa
    /// file at all, a file given by name that cannot be read; write errors.
    /// Files of a directory that cannot be read are listed, not fatal.
    pub fn run(&self) -> Result<ReportSummary> {
        if !(has_extension(&self.output, "html") || has_extension(&self.output, "htm")) {
            return Err(Error::FigureOutput {
                path: self.output.clone(),
                why: "give a .html file name".into(),
            });
        }
        check_output(&self.output)?;
        self.options.validate()?;
        let (mut sources, skipped) = expand(&self.inputs, &self.output)?;
        // A staircase whose calibration is one of the JSONs is shown with it.
        let jsons: Vec<rispa_analysis::calibration::Calibration> = sources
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
        let mut page = Page {
            html: String::new(),
            figures: 0,
            tables: 0,
            options: self.options.clone(),
        };
        let _ = write!(
            page.html,
            "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>rispa report</title><style>{STYLE}</style></head><body>\n\
             <h1>rispa report</h1>\n<p>{} files from {}, written {} by rispa {}. Occlusion is the radial ratio q/R0 of each SPA, in percent; \
             final = mean over the last {} s of a repeat; median ± standard deviation over repeats; error = median − target.</p>\n",
            sources.len(),
            escape(
                &self
                    .inputs
                    .iter()
                    .map(|p| p.display().to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
            utc(rispa_mcap::provenance::now_ns()),
            env!("CARGO_PKG_VERSION"),
            AnalysisOptions::default().final_window_secs
        );

        // Calibration.
        let calibrations: Vec<&Source> = sources
            .iter()
            .filter(|s| s.calibration().is_some())
            .collect();
        if !calibrations.is_empty() {
            page.html.push_str("<h2>Calibration (Fig. 8)</h2>\n");
            for source in &calibrations {
                let _ = writeln!(page.html, "<h3>{}</h3>", escape(&source.name()));
                page.figure(
                    FigureKind::Calibration,
                    &[source],
                    &format!(
                        "{}: (a) the staircase, (b) the reference occlusion of each SPA, (c) pressure → occlusion per SPA with the mean ± std of all SPAs, (d) counts → occlusion per sensor.",
                        source.describe()
                    ),
                );
                if let Some(c) = source.calibration() {
                    let rows: Vec<Vec<String>> = c
                        .spas
                        .iter()
                        .zip(&c.sensors)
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
                                    rispa_analysis::calibration::SensorModel::InverseSquare {
                                        ..
                                    } => "inverse square".to_string(),
                                    rispa_analysis::calibration::SensorModel::Piecewise {
                                        ..
                                    } => "piecewise linear".to_string(),
                                },
                                percent2(sensor.rms_residual),
                                percent2(sensor.max_residual),
                                sensor.points.to_string(),
                            ]
                        })
                        .collect();
                    page.table(
                        &[
                            "SPA",
                            "occlusion over the valve range",
                            "map interpolation RMS",
                            "sensor law",
                            "sensor RMS",
                            "sensor max",
                            "points",
                        ],
                        &rows,
                        "calibration",
                    );
                }
            }
        }

        // Rig recordings, by experiment, then by control and the replayed trajectory's map.
        let mut groups: BTreeMap<(Experiment, String), Vec<(&Source, Analysis)>> = BTreeMap::new();
        for source in sources
            .iter()
            .filter(|s| matches!(s.content, Content::Rig(_)))
        {
            let Some(recording) = source.recording() else {
                continue;
            };
            let analysis = match analyze(recording, &AnalysisOptions::default()) {
                Ok(a) => a,
                Err(e) => {
                    let _ = writeln!(
                        page.html,
                        "<p class=\"note\">{}: not analysed: {}</p>",
                        escape(&source.name()),
                        escape(&e.to_string())
                    );
                    continue;
                }
            };
            let control = match source.control().as_deref() {
                Some("closed_loop") => {
                    "Closed loop (online LQR on the calibrated sensors)".to_string()
                }
                _ => match replayed_map(source, &sources) {
                    Some(m) if m.starts_with("calibrated") => {
                        "Open loop, trajectories with the calibrated feed-forward".to_string()
                    }
                    Some(_) => "Open loop, the linear model's trajectories (the paper's method)"
                        .to_string(),
                    None => "Open loop".to_string(),
                },
            };
            let experiment = Experiment::of(source.scenario().as_ref());
            groups
                .entry((experiment, control))
                .or_default()
                .push((source, analysis));
        }
        let mut last_experiment = None;
        for ((experiment, control), members) in &groups {
            if last_experiment != Some(*experiment) {
                let _ = writeln!(page.html, "<h2>{}</h2>", experiment.heading());
                last_experiment = Some(*experiment);
            }
            let _ = writeln!(page.html, "<h3>{}</h3>", escape(control));
            let rows: Vec<Vec<String>> = members
                .iter()
                .map(|(s, a)| summary_row(s, a, *experiment))
                .collect();
            let ours = if *experiment == Experiment::Sine {
                "tracking std (median over SPAs)"
            } else {
                "|error| (median over SPAs)"
            };
            page.table(
                &[
                    "recording",
                    "target",
                    "final (median ± std)",
                    "error",
                    ours,
                    if *experiment == Experiment::Sine {
                        "tracking std"
                    } else {
                        "settling (2 %)"
                    },
                    "truth |error|",
                    "the paper",
                ],
                &rows,
                "results",
            );
            let refs: Vec<&Source> = members.iter().map(|(s, _)| *s).collect();
            page.figure(
                FigureKind::Recording,
                &refs,
                "Per SPA: the median over repeats of the calibrated sensor occlusion with a ±1 standard deviation band, the mock rig's truth (dotted), the reference (red dashed) and the simulation of the replayed trajectory (dash-dot).",
            );
            if *experiment == Experiment::Asymmetric {
                page.figure(
                    FigureKind::Shape,
                    &refs,
                    "The ring at chosen times (median over repeats), the reference dashed in red, the truth dotted.",
                );
            }
            for (source, analysis) in members {
                let _ = writeln!(
                    page.html,
                    "<details><summary>{}: every SPA ({} repeats, measured on {})</summary>",
                    escape(&source.name()),
                    analysis.repeats,
                    escape(&analysis.measurement)
                );
                page.table(
                    &[
                        "SPA",
                        "target",
                        "final (median ± std)",
                        "error",
                        "settling / tracking",
                        "truth error",
                        "hold kPa",
                        "region",
                    ],
                    &spa_rows(analysis),
                    "spas",
                );
                page.html.push_str("</details>\n");
            }
        }
        if groups.keys().any(|(e, _)| *e == Experiment::Symmetric) {
            let _ = writeln!(
page.html,
"<p class=\"note\">The paper (Table 2): errors of {} at 40, 60 and 80 % after about {} s; its simulation was slower than its rig.</p>",
                paper::SYMMETRIC_ERRORS
                    .iter()
                    .map(|(_, e)| percent2(*e))
                    .collect::<Vec<_>>()
                    .join(", "),
                paper::SETTLING_SECS
            );
        }

        // Trajectories.
        let trajectories: Vec<&Source> = sources
            .iter()
            .filter(|s| matches!(s.content, Content::Trajectory(_)))
            .collect();
        if !trajectories.is_empty() {
            page.html
                .push_str("<h2>Trajectories: the simulation (Fig. 6)</h2>\n");
            for source in &trajectories {
                let _ = writeln!(page.html, "<h3>{}</h3>", escape(&source.name()));
                page.figure(
                    FigureKind::Trajectory,
                    &[source],
                    &format!("{}: occlusion and pressure per SPA, the reference dashed, the valve range dotted.", source.describe()),
                );
                page.figure(
                    FigureKind::Shape,
                    &[source],
                    "The ring at chosen times: the lumen polygon through the tips, the reference dashed in red.",
                );
            }
        }

        // Design.
        page.html
            .push_str("<h2>Design: how many SPAs fit (Fig. 2)</h2>\n");
        let with_params: Vec<&Source> = sources
            .iter()
            .filter(|s| s.parameters().is_some())
            .take(1)
            .collect();
        page.figure(
            FigureKind::Design,
            &with_params,
            "The most SPAs of the tip width that fit side by side at each symmetric occlusion.",
        );

        // Provenance.
        page.html.push_str("<h2>Provenance</h2>\n");
        page.table(
            &[
                "file",
                "what",
                "made by",
                "command line",
                "rispa",
                "started",
                "seed",
                "inputs",
                "contents",
            ],
            &provenance_rows(&sources),
            "provenance",
        );
        if !skipped.is_empty() {
            page.html.push_str("<h3>Files left out</h3><ul>\n");
            for s in &skipped {
                let _ = writeln!(page.html, "<li>{}</li>", escape(s));
            }
            page.html.push_str("</ul>\n");
        }
        page.html.push_str("</body></html>\n");
        write_output(&self.output, page.html.as_bytes())?;
        Ok(ReportSummary {
            path: self.output.clone(),
            files: sources.len(),
            figures: page.figures,
            tables: page.tables,
            skipped,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dates_are_civil_utc() {
        assert_eq!(utc(0), "1970-01-01 00:00:00 UTC");
        // 2000-02-29 12:34:56 UTC, a leap day.
        assert_eq!(utc(951_827_696 * 1_000_000_000), "2000-02-29 12:34:56 UTC");
    }

    #[test]
    fn the_papers_numbers_are_found_by_target() {
        assert_eq!(paper::lookup(&paper::SYMMETRIC_ERRORS, 0.6), Some(0.015));
        assert_eq!(paper::lookup(&paper::SINE_TRACKING_STD, 0.8), Some(0.017));
        assert_eq!(paper::lookup(&paper::SYMMETRIC_ERRORS, 0.5), None);
    }
}
