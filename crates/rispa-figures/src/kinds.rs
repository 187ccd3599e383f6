//! One builder per figure kind: from the sources to a [`Figure`] (see the module docs of [`super`]).

use std::f64::consts::{PI, TAU};
use std::path::Path;

use rispa_core::params::RingParams;
use rispa_core::units::{m_to_mm, mm_to_m, ratio_to_percent};
use rispa_mcap::Recording;

use crate::chart::{palette, Axis, Figure, Mark, Panel, Pattern, Rgb, Series, Shape, Stroke};
use crate::data::{repeat_stats, staircase_series, trajectory_series, RepeatStats, Samples};
use crate::error::{Error, Result};
use crate::source::{Content, Source};
use crate::{FigureKind, PlotOptions};
use rispa_analysis::calibration::Calibration;

const TIME: &str = "time (s)";
const OCCLUSION: &str = "occlusion (%)";
const PRESSURE: &str = "pressure (kPa)";

fn line(points: Vec<(f64, f64)>, stroke: Stroke) -> Shape {
    Shape::Line {
        points,
        stroke,
        closed: false,
    }
}

fn percent(points: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    points
        .into_iter()
        .map(|(t, v)| (t, ratio_to_percent(v)))
        .collect()
}

fn grey_line(dash: Pattern) -> Shape {
    line(Vec::new(), Stroke::dashed(Rgb::GREY, 1.6, dash))
}

/// The figure's title: the file names, shortened when there are many.
fn title(sources: &[&Source]) -> String {
    let names: Vec<String> = sources.iter().map(|s| s.name()).collect();
    match names.len() {
        0 => "rispa".into(),
        1..=3 => names.join(", "),
        n => format!("{}, … ({n} files)", names[..2].join(", ")),
    }
}

/// The subtitle: what the files are (one description, or the scenarios of several).
fn subtitle(sources: &[&Source]) -> Option<String> {
    match sources {
        [] => None,
        [one] => Some(one.describe()),
        many => {
            let mut parts: Vec<String> = Vec::new();
            for s in many {
                let d = s.describe();
                if !parts.contains(&d) {
                    parts.push(d);
                }
            }
            if parts.len() > 2 {
                Some(format!("{} files: {} …", many.len(), parts[0]))
            } else {
                Some(parts.join("; "))
            }
        }
    }
}

fn size(options: &PlotOptions, width_px: u32, height_px: u32) -> (u32, u32) {
    (
        options.width_px.unwrap_or(width_px),
        options.height_px.unwrap_or(height_px),
    )
}

/// Whether every SPA has the same reference all the time.
fn shared_reference(reference: &Samples) -> bool {
    reference
        .values
        .iter()
        .all(|row| row.iter().all(|v| (v - row[0]).abs() < 1e-9))
}

fn reference_series(reference: &Samples, n: usize, panel: &mut Panel) {
    if reference.times_secs.is_empty() {
        return;
    }
    if shared_reference(reference) {
        panel.push(
            Series::new(
                "reference",
                line(
                    percent(reference.spa(0)),
                    Stroke::dashed(Rgb::BLACK, 1.4, Pattern::Dashed),
                ),
            )
            .with_legend("reference"),
        );
    } else {
        for i in 0..n {
            panel.push(
                Series::new(
                    format!("reference, SPA {i}"),
                    line(
                        percent(reference.spa(i)),
                        Stroke::dashed(palette(i), 1.4, Pattern::Dashed),
                    ),
                )
                .with_swatch("reference (dashed, SPA colour)", grey_line(Pattern::Dashed)),
            );
        }
    }
}

fn valve_range_kpa(source: &Source) -> (f64, f64) {
    let params = source.parameters();
    let (low, high) = params
        .map(|p| (p.pressure_min_pa, p.pressure_max_pa))
        .unwrap_or_else(rispa_core::defaults::valve_range_pa);
    (
        rispa_core::units::pa_to_kpa(low),
        rispa_core::units::pa_to_kpa(high),
    )
}

/// Occlusion and pressure per SPA over time, reference dashed, clamps marked.
fn trajectory(sources: &[&Source], options: &PlotOptions) -> Result<Figure> {
    let mut panels = Vec::new();
    let many = sources.len() > 1;
    let mut columns = Vec::new();
    for source in sources {
        let Some(recording) = source.recording() else {
            continue;
        };
        let series = trajectory_series(recording);
        let n = recording.n_spas.unwrap_or(0);
        let caption = |what: &str| {
            if many {
                Some(format!("{}: {what}", source.name()))
            } else {
                Some(what.to_string())
            }
        };
        let measured = if series.measured_on == "/rispa/sensors" {
            "occlusion measured (repeat 0, /rispa/sensors)"
        } else {
            "occlusion (simulated, /rispa/state)"
        };
        let mut top = Panel::new(
            caption(measured),
            Axis::tight(TIME),
            Axis::auto(OCCLUSION).including(&[0.0]),
        );
        for i in 0..n {
            top.push(Series::new(
                format!("SPA {i}"),
                line(
                    percent(series.occlusion.spa(i)),
                    Stroke::solid(palette(i), 1.6),
                ),
            ));
        }
        reference_series(&series.reference, n, &mut top);
        let mut bottom = Panel::new(
            caption("pressure command"),
            Axis::tight(TIME),
            Axis::auto(PRESSURE),
        );
        for i in 0..n {
            bottom.push(
                Series::new(
                    format!("pressure, SPA {i}"),
                    line(series.pressure_kpa.spa(i), Stroke::solid(palette(i), 1.6)),
                )
                .with_legend(format!("SPA {i}")),
            );
        }
        let (low, high) = valve_range_kpa(source);
        let end = series
            .pressure_kpa
            .end_secs()
            .max(series.occlusion.end_secs());
        for (name, p) in [("valve minimum", low), ("valve maximum", high)] {
            bottom.push(
                Series::new(
                    name,
                    line(
                        vec![(0.0, p), (end, p)],
                        Stroke::dashed(Rgb::GREY, 1.2, Pattern::Dotted),
                    ),
                )
                .with_legend(format!(
                    "valve range {} … {} kPa",
                    crate::chart::tick(low),
                    crate::chart::tick(high)
                )),
            );
        }
        if !series.clamps.is_empty() {
            bottom.push(Series::new(
                "clamped to the valve range",
                Shape::Markers {
                    points: series.clamps.iter().map(|&(t, _, p)| (t, p)).collect(),
                    mark: Mark::Cross,
                    color: Rgb::RED,
                    size_px: 7.0,
                },
            ));
        }
        columns.push((top, bottom));
    }
    let k = columns.len().max(1);
    // Row-major grid: the occlusion panels on top, the pressures below.
    let (tops, bottoms): (Vec<Panel>, Vec<Panel>) = columns.into_iter().unzip();
    panels.extend(tops);
    panels.extend(bottoms);
    let (w, h) = size(options, 480 * k.min(3) as u32, 560);
    Ok(Figure {
        kind: FigureKind::Trajectory.name(),
        title: title(sources),
        subtitle: subtitle(sources),
        panels,
        columns: k,
        width_px: w,
        height_px: h,
    })
}

/// The trajectory a rig recording replayed: given among the files, or the file its metadata names.
fn simulation_for<'a>(
    recording: &Source,
    trajectories: &'a [&'a Source],
    loaded: &'a mut Vec<Source>,
    rigs: usize,
) -> Option<&'a Recording> {
    let named = recording
        .detail("source_trajectory")
        .map(std::path::PathBuf::from);
    let file_name = named
        .as_ref()
        .and_then(|p| p.file_name())
        .map(|n| n.to_string_lossy().into_owned());
    if let Some(t) = trajectories
        .iter()
        .find(|t| file_name.as_deref() == Some(t.name().as_str()))
    {
        return t.recording();
    }
    if rigs == 1 && trajectories.len() == 1 {
        return trajectories[0].recording();
    }
    if !trajectories.is_empty() {
        return None;
    }
    // Not given: the file the recording names, as written or next to the recording.
    let named = named?;
    let beside = recording
        .path
        .parent()
        .zip(named.file_name())
        .map(|(dir, name)| dir.join(name));
    let found = [Some(named), beside]
        .into_iter()
        .flatten()
        .find(|p| p.is_file())?;
    let source = Source::load(&found).ok()?;
    if !matches!(source.content, Content::Trajectory(_)) {
        return None;
    }
    loaded.push(source);
    loaded.last().and_then(|s| s.recording())
}

/// Per SPA: the median over repeats with a ±std band, the truth, the reference and the simulation.
fn recording(sources: &[&Source], options: &PlotOptions) -> Result<Figure> {
    let rigs: Vec<&Source> = sources
        .iter()
        .copied()
        .filter(|s| matches!(s.content, Content::Rig(_)))
        .collect();
    let trajectories: Vec<&Source> = sources
        .iter()
        .copied()
        .filter(|s| matches!(s.content, Content::Trajectory(_)))
        .collect();
    let n = rigs
        .first()
        .and_then(|s| s.recording())
        .and_then(|r| r.n_spas)
        .unwrap_or(0);
    if let Some(other) = rigs
        .iter()
        .find(|s| s.recording().and_then(|r| r.n_spas) != Some(n))
    {
        return Err(Error::Figure {
            message: format!(
                "{} has another SPA count than {} ({n}): plot recordings of one ring together",
                other.name(),
                rigs[0].name()
            ),
        });
    }
    let single = rigs.len() == 1;
    let mut panels: Vec<Panel> = (0..n)
        .map(|i| {
            Panel::new(
                Some(format!("SPA {i}")),
                Axis::tight(TIME),
                Axis::auto(OCCLUSION).including(&[0.0]),
            )
        })
        .collect();
    let mut loaded = Vec::new();
    let mut references: Vec<Samples> = Vec::new();
    for (j, source) in rigs.iter().enumerate() {
        let Some(rec) = source.recording() else {
            continue;
        };
        let stats: RepeatStats = repeat_stats(rec);
        let color = palette(j);
        let name = source.name();
        let simulation = simulation_for(source, &trajectories, &mut loaded, rigs.len())
            .map(|r| trajectory_series(r).occlusion);
        for (i, panel) in panels.iter_mut().enumerate() {
            let band: Vec<(f64, f64, f64)> = stats
                .median
                .times_secs
                .iter()
                .zip(&stats.median.values)
                .zip(&stats.std.values)
                .map(|((&t, m), s)| {
                    let (m, s) = (ratio_to_percent(m[i]), ratio_to_percent(s[i]));
                    (t, m - s, m + s)
                })
                .collect();
            let band = Series::new(
                format!("{name}: ± std, SPA {i}"),
                Shape::Band {
                    points: band,
                    color,
                    opacity: 0.22,
                },
            );
            let median = Series::new(
                format!("{name}: median, SPA {i}"),
                line(percent(stats.median.spa(i)), Stroke::solid(color, 1.8)),
            );
            if single {
                panel.push(band.with_legend(format!(
                    "± standard deviation over {} repeats",
                    stats.repeats
                )));
                panel.push(median.with_legend(format!(
                    "median over {} repeats (/rispa/sensors)",
                    stats.repeats
                )));
            } else {
                panel.push(band.unlisted());
                panel.push(median.with_legend(format!("{name}: median ± std")));
            }
            if let Some(truth) = &stats.truth {
                let truth_color = if single { Rgb(0, 120, 60) } else { color };
                panel.push(
                    Series::new(
                        format!("{name}: truth, SPA {i}"),
                        line(
                            percent(truth.spa(i)),
                            Stroke::dashed(truth_color, 1.4, Pattern::Dotted),
                        ),
                    )
                    .with_swatch(
                        "truth (mock rig), median",
                        line(
                            Vec::new(),
                            Stroke::dashed(
                                if single { truth_color } else { Rgb::GREY },
                                1.4,
                                Pattern::Dotted,
                            ),
                        ),
                    ),
                );
            }
            if let Some(sim) = &simulation {
                let sim_color = if single { Rgb::BLACK } else { color };
                panel.push(
                    Series::new(
                        format!("{name}: simulation, SPA {i}"),
                        line(
                            percent(sim.spa(i)),
                            Stroke::dashed(sim_color, 1.4, Pattern::DashDot),
                        ),
                    )
                    .with_swatch(
                        "simulation (the replayed trajectory)",
                        line(
                            Vec::new(),
                            Stroke::dashed(
                                if single { Rgb::BLACK } else { Rgb::GREY },
                                1.4,
                                Pattern::DashDot,
                            ),
                        ),
                    ),
                );
            }
        }
        if !references.contains(&stats.reference) {
            references.push(stats.reference);
        }
    }
    for reference in &references {
        for (i, panel) in panels.iter_mut().enumerate() {
            panel.push(
                Series::new(
                    format!("reference, SPA {i}"),
                    line(
                        percent(reference.spa(i)),
                        Stroke::dashed(Rgb::RED, 1.2, Pattern::Dashed),
                    ),
                )
                .with_legend("reference"),
            );
        }
    }
    let columns = if n <= 2 { n.max(1) } else { 3 };
    let rows = (n + usize::from(n.is_multiple_of(columns) && n > 2))
        .div_ceil(columns)
        .max(1);
    let (w, h) = size(
        options,
        if columns == 1 { 480 } else { 960 },
        110 + 250 * rows as u32,
    );
    Ok(Figure {
        kind: FigureKind::Recording.name(),
        title: title(&rigs),
        subtitle: subtitle(&rigs),
        panels,
        columns,
        width_px: w,
        height_px: h,
    })
}

/// The staircase, the pressure → occlusion maps and the sensor fits (Fig. 8).
fn calibration(source: &Source, options: &PlotOptions) -> Result<Figure> {
    let calibration: &Calibration = source.calibration().ok_or_else(|| Error::NoFigureData {
        path: source.path.clone(),
        kind: FigureKind::Calibration.name(),
        why: "it holds no calibration".into(),
    })?;
    let n = calibration.spas.len();
    let settings = &calibration.staircase;
    let sample_time = |k: usize| k as f64 * settings.step_secs + settings.sample_at_secs;
    let staircase = source.recording().map(staircase_series);

    // (a) the set-point over time, and the sample instants.
    let mut a = Panel::new(
        Some("staircase: applied pressure".into()),
        Axis::tight(TIME),
        Axis::auto(PRESSURE),
    );
    let setpoint: Vec<(f64, f64)> = match &staircase {
        Some(s) if !s.setpoint_kpa.is_empty() => s.setpoint_kpa.clone(),
        _ => calibration
            .points
            .iter()
            .enumerate()
            .flat_map(|(k, p)| {
                let t0 = k as f64 * settings.step_secs;
                [
                    (t0, p.pressure_kpa),
                    (t0 + settings.step_secs, p.pressure_kpa),
                ]
            })
            .collect(),
    };
    a.push(Series::new(
        "set-point (every channel)",
        line(setpoint, Stroke::solid(Rgb::BLACK, 1.4)),
    ));
    let sample_label = format!(
        "sample, {} s into each step",
        crate::chart::tick(settings.sample_at_secs)
    );
    a.push(
        Series::new(
            "samples",
            Shape::Markers {
                points: calibration
                    .points
                    .iter()
                    .enumerate()
                    .map(|(k, p)| (sample_time(k), p.pressure_kpa))
                    .collect(),
                mark: Mark::Ring,
                color: Rgb::GREY,
                size_px: 5.0,
            },
        )
        .with_legend(sample_label.clone()),
    );

    // (b) the occlusion of each SPA over time.
    let mut b = Panel::new(
        Some("staircase: occlusion per SPA (reference)".into()),
        Axis::tight(TIME),
        Axis::auto(OCCLUSION).including(&[0.0]),
    );
    if let Some(truth) = staircase.as_ref().and_then(|s| s.truth.as_ref()) {
        for i in 0..n {
            b.push(
                Series::new(
                    format!("truth, SPA {i}"),
                    line(percent(truth.spa(i)), Stroke::solid(palette(i), 1.1)),
                )
                .with_legend(format!("SPA {i}")),
            );
        }
    }
    for i in 0..n {
        b.push(
            Series::new(
                format!("samples, SPA {i}"),
                Shape::Markers {
                    points: calibration
                        .points
                        .iter()
                        .enumerate()
                        .map(|(k, p)| {
                            (
                                sample_time(k),
                                ratio_to_percent(
                                    p.reference_occlusion.get(i).copied().unwrap_or(f64::NAN),
                                ),
                            )
                        })
                        .collect(),
                    mark: Mark::Ring,
                    color: palette(i),
                    size_px: 4.0,
                },
            )
            .with_swatch(
                sample_label.clone(),
                Shape::Markers {
                    points: Vec::new(),
                    mark: Mark::Ring,
                    color: Rgb::GREY,
                    size_px: 5.0,
                },
            ),
        );
    }

    // (c) pressure → occlusion: points, fits, mean ± std of all SPAs.
    let mut c = Panel::new(
        Some("pressure → occlusion per SPA (Fig. 8b)".into()),
        Axis::auto("applied pressure (kPa)"),
        Axis::auto(OCCLUSION).including(&[0.0]),
    );
    let nonlinear_kpa = rispa_analysis::analysis::AnalysisOptions::default().nonlinear_pressure_kpa;
    c.push(Series::new(
        format!(
            "nonlinear region (bellows unfolding, below {} kPa)",
            crate::chart::tick(nonlinear_kpa)
        ),
        Shape::Span {
            x0: settings.pressure_min_kpa,
            x1: nonlinear_kpa,
            color: Rgb::LIGHT_GREY,
            opacity: 0.35,
        },
    ));
    let stats: Vec<(f64, f64, f64)> = calibration
        .points
        .iter()
        .map(|p| {
            let values: Vec<f64> = p
                .reference_occlusion
                .iter()
                .map(|&o| ratio_to_percent(o))
                .collect();
            let mean = values.iter().sum::<f64>() / values.len().max(1) as f64;
            let sd = rispa_analysis::analysis::std_dev(&values);
            (p.pressure_kpa, mean, sd)
        })
        .collect();
    c.push(Series::new(
        "± standard deviation of all SPAs",
        Shape::Band {
            points: stats.iter().map(|&(p, m, s)| (p, m - s, m + s)).collect(),
            color: Rgb::GREY,
            opacity: 0.3,
        },
    ));
    for (i, spa) in calibration.spas.iter().enumerate() {
        c.push(
            Series::new(
                format!("points, SPA {i}"),
                Shape::Markers {
                    points: calibration
                        .points
                        .iter()
                        .map(|p| {
                            (
                                p.pressure_kpa,
                                ratio_to_percent(
                                    p.reference_occlusion.get(i).copied().unwrap_or(f64::NAN),
                                ),
                            )
                        })
                        .collect(),
                    mark: Mark::Ring,
                    color: palette(i),
                    size_px: 4.0,
                },
            )
            .with_swatch(
                sample_label.clone(),
                Shape::Markers {
                    points: Vec::new(),
                    mark: Mark::Ring,
                    color: Rgb::GREY,
                    size_px: 5.0,
                },
            ),
        );
        c.push(
            Series::new(
                format!("fit, SPA {i}"),
                line(
                    spa.pressure_kpa
                        .iter()
                        .zip(&spa.occlusion)
                        .map(|(&p, &o)| (p, ratio_to_percent(o)))
                        .collect(),
                    Stroke::solid(palette(i), 1.2),
                ),
            )
            .with_swatch("fit per SPA / per sensor", grey_line(Pattern::Solid)),
        );
    }
    c.push(Series::new(
        "mean of all SPAs",
        line(
            stats.iter().map(|&(p, m, _)| (p, m)).collect(),
            Stroke::solid(Rgb::BLACK, 1.8),
        ),
    ));

    // (d) counts → occlusion per sensor.
    let mut d = Panel::new(
        Some("counts → occlusion per sensor (Fig. 8c)".into()),
        Axis::auto("sensor reading (counts)"),
        Axis::auto(OCCLUSION).including(&[0.0]),
    );
    for (i, sensor) in calibration.sensors.iter().enumerate() {
        let points: Vec<(f64, f64)> = calibration
            .points
            .iter()
            .filter_map(|p| {
                let counts = p.counts.get(i).copied().flatten()?;
                let occlusion = p.reference_occlusion.get(i).copied()?;
                Some((f64::from(counts), ratio_to_percent(occlusion)))
            })
            .collect();
        let (low, high) = points
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                (lo.min(p.0), hi.max(p.0))
            });
        d.push(
            Series::new(
                format!("points, sensor {i}"),
                Shape::Markers {
                    points,
                    mark: Mark::Ring,
                    color: palette(i),
                    size_px: 4.0,
                },
            )
            .with_swatch(
                sample_label.clone(),
                Shape::Markers {
                    points: Vec::new(),
                    mark: Mark::Ring,
                    color: Rgb::GREY,
                    size_px: 5.0,
                },
            ),
        );
        if low.is_finite() && high > low {
            let fit: Vec<(f64, f64)> = (0..=120)
                .map(|k| {
                    let counts = low + (high - low) * k as f64 / 120.0;
                    (
                        counts,
                        ratio_to_percent(
                            sensor.model.occlusion(counts, calibration.lumen_radius_mm),
                        ),
                    )
                })
                .collect();
            d.push(
                Series::new(
                    format!("fit, sensor {i}"),
                    line(fit, Stroke::solid(palette(i), 1.2)),
                )
                .with_swatch("fit per SPA / per sensor", grey_line(Pattern::Solid)),
            );
        }
    }
    // SPA colours in the legend even without the 20 Hz recording.
    if staircase.as_ref().and_then(|s| s.truth.as_ref()).is_none() {
        for i in 0..n {
            d.push(Series::new(
                format!("SPA {i}"),
                line(Vec::new(), Stroke::solid(palette(i), 1.6)),
            ));
        }
    }
    let (w, h) = size(options, 960, 720);
    Ok(Figure {
        kind: FigureKind::Calibration.name(),
        title: source.name(),
        subtitle: Some(source.describe()),
        panels: vec![a, b, c, d],
        columns: 2,
        width_px: w,
        height_px: h,
    })
}

fn circle(radius_mm: f64) -> Vec<(f64, f64)> {
    (0..=120)
        .map(|k| {
            let a = TAU * k as f64 / 120.0;
            (radius_mm * a.cos(), radius_mm * a.sin())
        })
        .collect()
}

/// Tips (mm) of SPAs at `angles` with occlusions `occlusion` (ratios).
fn tips(angles_rad: &[f64], lumen_radius_mm: f64, occlusion: &[f64]) -> Vec<(f64, f64)> {
    angles_rad
        .iter()
        .zip(occlusion)
        .map(|(&a, &o)| {
            let r = lumen_radius_mm * (1.0 - o);
            (r * a.cos(), r * a.sin())
        })
        .collect()
}

/// Times to draw the ring at: the ones asked for, else a spread over the run.
fn shape_times(asked: &[f64], end_secs: f64) -> Vec<f64> {
    if !asked.is_empty() {
        return asked.iter().map(|t| t.min(end_secs)).collect();
    }
    let mut times: Vec<f64> = [0.0, 0.1, 0.25, 0.5, 1.0]
        .iter()
        .map(|f| f * end_secs)
        .collect();
    times.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
    times
}

/// The ring's tips and lumen polygon at chosen times (Fig. 6).
fn shape(sources: &[&Source], options: &PlotOptions) -> Result<Figure> {
    let mut panels = Vec::new();
    for source in sources {
        let Some(recording) = source.recording() else {
            continue;
        };
        let ring = recording.ring.clone().ok_or_else(|| Error::NoFigureData {
            path: source.path.clone(),
            kind: FigureKind::Shape.name(),
            why: "it has no rispa.ring record (the ring geometry)".into(),
        })?;
        let r0_mm = m_to_mm(ring.lumen_radius_m);
        let frame_mm = m_to_mm(ring.frame_inner_radius_m);
        let angles = &ring.spa_angles_rad;
        let (measured, reference, truth, what) = match &source.content {
            Content::Rig(r) => {
                let stats = repeat_stats(r);
                let label = format!("median over {} repeats", stats.repeats);
                (stats.median, stats.reference, stats.truth, label)
            }
            _ => {
                let series = trajectory_series(recording);
                (
                    series.occlusion,
                    series.reference,
                    None,
                    "simulated".to_string(),
                )
            }
        };
        let caption = (sources.len() > 1).then(|| source.name());
        // Room for the SPA labels outside the frame.
        let extent = frame_mm + 9.0;
        let mut panel = Panel::new(
            caption,
            Axis::auto("x (mm)").fixed(-extent, extent),
            Axis::auto("y (mm)").fixed(-extent, extent),
        );
        panel.equal_aspect = true;
        panel.push(Series::new(
            format!("frame ({} mm)", crate::chart::tick(2.0 * frame_mm)),
            Shape::Line {
                points: circle(frame_mm),
                stroke: Stroke::solid(Rgb::GREY, 2.0),
                closed: false,
            },
        ));
        panel.push(Series::new(
            format!("relaxed lumen ({} mm)", crate::chart::tick(2.0 * r0_mm)),
            Shape::Line {
                points: circle(r0_mm),
                stroke: Stroke::dashed(Rgb(90, 150, 230), 1.2, Pattern::Dashed),
                closed: false,
            },
        ));
        // The SPAs' axes, from the frame to the centre.
        for (i, &a) in angles.iter().enumerate() {
            panel.push(
                Series::new(
                    format!("axis, SPA {i}"),
                    line(
                        vec![(frame_mm * a.cos(), frame_mm * a.sin()), (0.0, 0.0)],
                        Stroke::dashed(Rgb::LIGHT_GREY, 0.8, Pattern::Dotted),
                    ),
                )
                .unlisted(),
            );
            let label_r = frame_mm + 1.0;
            panel.push(
                Series::new(
                    format!("label, SPA {i}"),
                    Shape::Label {
                        x: label_r * a.cos() + if a.cos() < -0.3 { -7.0 } else { 0.5 },
                        y: label_r * a.sin(),
                        text: format!("SPA {i}"),
                        color: Rgb::GREY,
                    },
                )
                .unlisted(),
            );
        }
        let times = shape_times(&options.times_secs, measured.end_secs());
        let count = times.len().max(1);
        let mut first_tips: Option<Vec<(f64, f64)>> = None;
        let mut last_tips = Vec::new();
        for (j, &t) in times.iter().enumerate() {
            let Some((at, occlusion)) = measured.at(t) else {
                continue;
            };
            // From light to dark blue as time goes on.
            let s = if count == 1 {
                1.0
            } else {
                j as f64 / (count - 1) as f64
            };
            let color = Rgb(
                (170.0 - 160.0 * s) as u8,
                (200.0 - 150.0 * s) as u8,
                (240.0 - 110.0 * s) as u8,
            );
            let points = tips(angles, r0_mm, occlusion);
            panel.push(Series::new(
                format!("{what}, t = {} s", crate::chart::tick(at)),
                Shape::Line {
                    points: points.clone(),
                    stroke: Stroke::solid(color, 1.6),
                    closed: true,
                },
            ));
            panel.push(
                Series::new(
                    format!("tips, t = {} s", crate::chart::tick(at)),
                    Shape::Markers {
                        points: points.clone(),
                        mark: Mark::Dot,
                        color,
                        size_px: 5.0,
                    },
                )
                .unlisted(),
            );
            if first_tips.is_none() {
                first_tips = Some(points.clone());
            }
            last_tips = points;
        }
        if let Some(first) = first_tips {
            for (i, (from, to)) in first.iter().zip(&last_tips).enumerate() {
                panel.push(
                    Series::new(
                        format!("motion, SPA {i}"),
                        line(vec![*from, *to], Stroke::solid(Rgb::BLACK, 0.9)),
                    )
                    .unlisted(),
                );
            }
        }
        if let Some(t) = times.last() {
            if let Some((at, occlusion)) = reference.at(*t) {
                panel.push(Series::new(
                    format!("reference at t = {} s", crate::chart::tick(at)),
                    Shape::Line {
                        points: tips(angles, r0_mm, occlusion),
                        stroke: Stroke::dashed(Rgb::RED, 1.4, Pattern::Dashed),
                        closed: true,
                    },
                ));
            }
            if let Some((at, occlusion)) = truth.as_ref().and_then(|truth| truth.at(*t)) {
                panel.push(Series::new(
                    format!("truth (mock) at t = {} s", crate::chart::tick(at)),
                    Shape::Line {
                        points: tips(angles, r0_mm, occlusion),
                        stroke: Stroke::dashed(Rgb(0, 120, 60), 1.4, Pattern::Dotted),
                        closed: true,
                    },
                ));
            }
        }
        panels.push(panel);
    }
    let k = panels.len().max(1);
    let columns = k.min(3);
    let rows = k.div_ceil(columns);
    let (w, h) = size(options, 460 * columns as u32, 110 + 440 * rows as u32 + 60);
    Ok(Figure {
        kind: FigureKind::Shape.name(),
        title: title(sources),
        subtitle: subtitle(sources).map(|s| format!("{s}; ring shapes (occlusion radial q/R0)")),
        panels,
        columns,
        width_px: w,
        height_px: h,
    })
}

/// The most SPAs that fit against occlusion, for the tip widths given.
fn design(sources: &[&Source], options: &PlotOptions) -> Result<Figure> {
    let params = sources
        .iter()
        .find_map(|s| s.parameters())
        .map(Ok)
        .unwrap_or_else(|| RingParams::paper(rispa_core::defaults::SPAS))?;
    let r0_m = params.geometry.lumen_radius_m;
    let widths_mm: Vec<f64> = if options.tip_widths_mm.is_empty() {
        vec![m_to_mm(params.tip_width_m)]
    } else {
        options.tip_widths_mm.clone()
    };
    let mut panel = Panel::new(
        None,
        Axis::auto("symmetric occlusion (%)").fixed(0.0, 100.0),
        Axis::auto("SPAs that fit (count)").including(&[0.0]),
    );
    const STEPS: usize = 500;
    let mut most = 0usize;
    for (j, &w_mm) in widths_mm.iter().enumerate() {
        let w_m = mm_to_m(w_mm);
        let color = palette(j);
        let mut steps = Vec::new();
        let mut bound = Vec::new();
        for k in 0..=STEPS {
            let e = k as f64 / STEPS as f64;
            let n = rispa_core::geometry::max_spas_that_fit(r0_m, e, w_m)?;
            most = most.max(n);
            if let Some(&(_, last)) = steps.last() {
                if last != n as f64 {
                    steps.push((ratio_to_percent(e), last));
                }
            }
            steps.push((ratio_to_percent(e), n as f64));
            let dc = 2.0 * r0_m * (1.0 - e);
            if w_m < dc {
                bound.push((ratio_to_percent(e), PI / (w_m / dc).asin()));
            }
        }
        let label = format!("tip width {} mm", crate::chart::tick(w_mm));
        panel.push(
            Series::new(
                format!("n_max, {label}"),
                line(steps, Stroke::solid(color, 2.0)),
            )
            .with_legend(format!("most SPAs that fit, {label}")),
        );
        panel.push(
            Series::new(
                format!("bound, {label}"),
                line(bound, Stroke::dashed(color, 1.2, Pattern::Dashed)),
            )
            .with_legend(format!("π / asin(w / Dc), {label}")),
        );
    }
    let n = params.spas.len() as f64;
    panel.push(Series::new(
        format!("this ring: {n} SPAs"),
        line(
            vec![(0.0, n), (100.0, n)],
            Stroke::dashed(Rgb::GREY, 1.2, Pattern::Dotted),
        ),
    ));
    panel.push(Series::new(
        "the paper: 5 SPAs at 80 %",
        Shape::Markers {
            points: vec![(80.0, 5.0)],
            mark: Mark::Dot,
            color: Rgb::RED,
            size_px: 8.0,
        },
    ));
    panel.y = panel.y.clone().fixed(0.0, (most as f64 * 1.08).max(6.0));
    let (w, h) = size(options, 520, 420);
    Ok(Figure {
        kind: FigureKind::Design.name(),
        title: "design: how many SPAs fit".into(),
        subtitle: Some(format!(
            "relaxed lumen {} mm; n_max = ⌊π / asin(w / Dc)⌋, Dc = 2 R0 (1 − ε){}",
            crate::chart::tick(m_to_mm(2.0 * r0_m)),
            match sources.first() {
                Some(s) => format!("; parameters of {}", s.name()),
                None => String::new(),
            }
        )),
        panels: vec![panel],
        columns: 1,
        width_px: w,
        height_px: h,
    })
}

/// The figure of `kind` for `sources` (already checked to have the data).
pub(crate) fn build(
    kind: FigureKind,
    sources: &[&Source],
    options: &PlotOptions,
) -> Result<Figure> {
    match kind {
        FigureKind::Trajectory => trajectory(sources, options),
        FigureKind::Recording => recording(sources, options),
        FigureKind::Calibration => match sources {
            [one] => calibration(one, options),
            [a, b] if same_calibration(a, b) => {
                // A cal.json and its staircase: the JSON, with the staircase beside it.
                let json = if matches!(a.content, Content::Calibration { .. }) {
                    a
                } else {
                    b
                };
                calibration(json, options)
            }
            _ => Err(Error::Figure {
                message: format!(
                    "a calibration figure shows one calibration; {} were given",
                    sources.len()
                ),
            }),
        },
        FigureKind::Shape => shape(sources, options),
        FigureKind::Design => design(sources, options),
    }
}

fn same_calibration(a: &Source, b: &Source) -> bool {
    match (a.calibration(), b.calibration()) {
        (Some(x), Some(y)) => crate::source::same_calibration(x, y),
        _ => false,
    }
}

/// Whether `path`'s extension is `ext` (ASCII case-insensitive).
pub(crate) fn has_extension(path: &Path, ext: &str) -> bool {
    path.extension()
        .is_some_and(|e| e.to_string_lossy().eq_ignore_ascii_case(ext))
}
