//! One builder per figure kind: from the sources to a [`Figure`] (see the module docs of [`super`]).

use rispa_core::choice::Choice;
use std::f64::consts::{PI, TAU};
use std::path::Path;

use rispa_core::params::RingParams;
use rispa_core::units::{m_to_mm, mm_to_m, ratio_to_percent};
use rispa_mcap::Recording;

use crate::chart::{palette, Axis, Figure, Mark, Panel, Pattern, Rgb, Series, Shape, Stroke};
use crate::data::{
    repeat_stats, staircase_series, trajectory_series, RepeatStats, Samples, StaircaseSeries,
    TrajectorySeries,
};
use crate::error::{Error, Result};
use crate::source::{Content, Source};
use crate::{FigureKind, PlotOptions};
use rispa_analysis::calibration::{Calibration, SensorCalibration, StaircasePoint};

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
    let many = sources.len() > 1;
    let columns: Vec<(Panel, Panel)> = sources
        .iter()
        .filter_map(|source| Some(trajectory_column(source, source.recording()?, many)))
        .collect();
    let k = columns.len().max(1);
    // Row-major grid: the occlusion panels on top, the pressures below.
    let (tops, bottoms): (Vec<Panel>, Vec<Panel>) = columns.into_iter().unzip();
    let panels = tops.into_iter().chain(bottoms).collect();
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

/// One file's column of a trajectory figure: its occlusion panel over its pressure panel.
fn trajectory_column(source: &Source, recording: &Recording, many: bool) -> (Panel, Panel) {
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
    let top = occlusion_panel(&series, n, caption(measured));
    let bottom = pressure_panel(source, &series, n, caption("pressure command"));
    (top, bottom)
}

/// The occlusion of every SPA over time, with the reference.
fn occlusion_panel(series: &TrajectorySeries, n: usize, caption: Option<String>) -> Panel {
    let mut top = Panel::new(
        caption,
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
    top
}

/// The pressure command of every SPA over time, the valve range and the commands clamped to it.
fn pressure_panel(
    source: &Source,
    series: &TrajectorySeries,
    n: usize,
    caption: Option<String>,
) -> Panel {
    let mut bottom = Panel::new(caption, Axis::tight(TIME), Axis::auto(PRESSURE));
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
    bottom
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
    let rigs = of_content(sources, |c| matches!(c, Content::Rig(_)));
    let trajectories = of_content(sources, |c| matches!(c, Content::Trajectory(_)));
    let n = one_spa_count(&rigs)?;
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
        let simulation = simulation_for(source, &trajectories, &mut loaded, rigs.len())
            .map(|r| trajectory_series(r).occlusion);
        let look = RigLook {
            name: source.name(),
            color: palette(j),
            single: rigs.len() == 1,
        };
        for (i, panel) in panels.iter_mut().enumerate() {
            push_rig_series(panel, i, &look, &stats, simulation.as_ref());
        }
        if !references.contains(&stats.reference) {
            references.push(stats.reference);
        }
    }
    push_references(&mut panels, &references);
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

/// The sources whose content is of one kind.
fn of_content<'a>(sources: &[&'a Source], kind: fn(&Content) -> bool) -> Vec<&'a Source> {
    sources
        .iter()
        .copied()
        .filter(|s| kind(&s.content))
        .collect()
}

/// The SPA count of the rig recordings, which must all have the same.
fn one_spa_count(rigs: &[&Source]) -> Result<usize> {
    let n = rigs
        .first()
        .and_then(|s| s.recording())
        .and_then(|r| r.n_spas)
        .unwrap_or(0);
    match rigs
        .iter()
        .find(|s| s.recording().and_then(|r| r.n_spas) != Some(n))
    {
        Some(other) => Err(Error::Figure(format!(
            "{} has another SPA count than {} ({n}): plot recordings of one ring together",
            other.name(),
            rigs[0].name()
        ))),
        None => Ok(n),
    }
}

/// How one rig recording is drawn in a recording figure.
struct RigLook {
    name: String,
    color: Rgb,
    /// The only recording of the figure: its truth and simulation get colours of their own.
    single: bool,
}

/// SPA `i` of one rig recording: the ±std band, the median, the truth and the simulation.
fn push_rig_series(
    panel: &mut Panel,
    i: usize,
    look: &RigLook,
    stats: &RepeatStats,
    simulation: Option<&Samples>,
) {
    let (name, color) = (&look.name, look.color);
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
    if look.single {
        let repeats = stats.repeats;
        panel.push(band.with_legend(format!("± standard deviation over {repeats} repeats")));
        panel.push(median.with_legend(format!("median over {repeats} repeats (/rispa/sensors)")));
    } else {
        panel.push(band.unlisted());
        panel.push(median.with_legend(format!("{name}: median ± std")));
    }
    if let Some(truth) = &stats.truth {
        let own = Companion {
            what: "truth",
            color: Rgb(0, 120, 60),
            dash: Pattern::Dotted,
            legend: "truth (mock rig), median",
        };
        panel.push(companion_series(look, &own, truth, i));
    }
    if let Some(sim) = simulation {
        let own = Companion {
            what: "simulation",
            color: Rgb::BLACK,
            dash: Pattern::DashDot,
            legend: "simulation (the replayed trajectory)",
        };
        panel.push(companion_series(look, &own, sim, i));
    }
}

/// A line drawn with each recording (its truth, its simulation): in its own colour for one recording, in the recording's for several.
struct Companion {
    what: &'static str,
    color: Rgb,
    dash: Pattern,
    legend: &'static str,
}

fn companion_series(look: &RigLook, companion: &Companion, samples: &Samples, i: usize) -> Series {
    let (color, swatch) = if look.single {
        (companion.color, companion.color)
    } else {
        (look.color, Rgb::GREY)
    };
    Series::new(
        format!("{}: {}, SPA {i}", look.name, companion.what),
        line(
            percent(samples.spa(i)),
            Stroke::dashed(color, 1.4, companion.dash),
        ),
    )
    .with_swatch(
        companion.legend,
        line(Vec::new(), Stroke::dashed(swatch, 1.4, companion.dash)),
    )
}

/// Each distinct reference of the recordings, red dashed in every SPA's panel.
fn push_references(panels: &mut [Panel], references: &[Samples]) {
    for reference in references {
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
}

/// The staircase, the pressure → occlusion maps and the sensor fits (Fig. 8).
fn calibration(source: &Source, options: &PlotOptions) -> Result<Figure> {
    let calibration: &Calibration = source.calibration().ok_or_else(|| Error::NoFigureData {
        path: source.path.clone(),
        kind: FigureKind::Calibration.name(),
        why: "it holds no calibration".into(),
    })?;
    let staircase = source.recording().map(staircase_series);
    let sample_label = format!(
        "sample, {} s into each step",
        crate::chart::tick(calibration.staircase.sample_at_secs)
    );
    let panels = vec![
        setpoint_panel(calibration, staircase.as_ref(), &sample_label),
        staircase_occlusion_panel(calibration, staircase.as_ref(), &sample_label),
        pressure_map_panel(calibration, &sample_label),
        sensor_panel(calibration, staircase.as_ref(), &sample_label),
    ];
    let (w, h) = size(options, 960, 720);
    Ok(Figure {
        kind: FigureKind::Calibration.name(),
        title: source.name(),
        subtitle: Some(source.describe()),
        panels,
        columns: 2,
        width_px: w,
        height_px: h,
    })
}

/// When the `k`-th staircase point was sampled (s from the start).
fn sample_time_secs(calibration: &Calibration, k: usize) -> f64 {
    let settings = &calibration.staircase;
    k as f64 * settings.step_secs + settings.sample_at_secs
}

/// The reference occlusion (%) of SPA `i` at a staircase point; NaN where it has none.
fn reference_percent(point: &StaircasePoint, i: usize) -> f64 {
    ratio_to_percent(
        point
            .reference_occlusion
            .get(i)
            .copied()
            .unwrap_or(f64::NAN),
    )
}

/// One SPA's or sensor's calibration points as rings of its colour, in the legend as the one grey sample ring.
fn sample_rings(name: String, points: Vec<(f64, f64)>, color: Rgb, sample_label: &str) -> Series {
    Series::new(
        name,
        Shape::Markers {
            points,
            mark: Mark::Ring,
            color,
            size_px: 4.0,
        },
    )
    .with_swatch(
        sample_label,
        Shape::Markers {
            points: Vec::new(),
            mark: Mark::Ring,
            color: Rgb::GREY,
            size_px: 5.0,
        },
    )
}

/// (a) The set-point over time, and the sample instants.
fn setpoint_panel(
    calibration: &Calibration,
    staircase: Option<&StaircaseSeries>,
    sample_label: &str,
) -> Panel {
    let step_secs = calibration.staircase.step_secs;
    let mut a = Panel::new(
        Some("staircase: applied pressure".into()),
        Axis::tight(TIME),
        Axis::auto(PRESSURE),
    );
    let setpoint: Vec<(f64, f64)> = match staircase {
        Some(s) if !s.setpoint_kpa.is_empty() => s.setpoint_kpa.clone(),
        _ => calibration
            .points
            .iter()
            .enumerate()
            .flat_map(|(k, p)| {
                let t0 = k as f64 * step_secs;
                [(t0, p.pressure_kpa), (t0 + step_secs, p.pressure_kpa)]
            })
            .collect(),
    };
    a.push(Series::new(
        "set-point (every channel)",
        line(setpoint, Stroke::solid(Rgb::BLACK, 1.4)),
    ));
    a.push(
        Series::new(
            "samples",
            Shape::Markers {
                points: calibration
                    .points
                    .iter()
                    .enumerate()
                    .map(|(k, p)| (sample_time_secs(calibration, k), p.pressure_kpa))
                    .collect(),
                mark: Mark::Ring,
                color: Rgb::GREY,
                size_px: 5.0,
            },
        )
        .with_legend(sample_label),
    );
    a
}

/// (b) The occlusion of each SPA over time: the 20 Hz truth, if recorded, and the samples.
fn staircase_occlusion_panel(
    calibration: &Calibration,
    staircase: Option<&StaircaseSeries>,
    sample_label: &str,
) -> Panel {
    let n = calibration.spas.len();
    let mut b = Panel::new(
        Some("staircase: occlusion per SPA (reference)".into()),
        Axis::tight(TIME),
        Axis::auto(OCCLUSION).including(&[0.0]),
    );
    if let Some(truth) = staircase.and_then(|s| s.truth.as_ref()) {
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
        let points = calibration
            .points
            .iter()
            .enumerate()
            .map(|(k, p)| (sample_time_secs(calibration, k), reference_percent(p, i)))
            .collect();
        b.push(sample_rings(
            format!("samples, SPA {i}"),
            points,
            palette(i),
            sample_label,
        ));
    }
    b
}

/// Per staircase point: the pressure (kPa), and the mean and standard deviation of the SPAs' occlusions (%).
fn occlusion_spread(calibration: &Calibration) -> Vec<(f64, f64, f64)> {
    calibration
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
        .collect()
}

/// (c) Pressure → occlusion: the nonlinear region, the points and fit of each SPA, the mean ± std of all.
fn pressure_map_panel(calibration: &Calibration, sample_label: &str) -> Panel {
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
            x0: calibration.staircase.pressure_min_kpa,
            x1: nonlinear_kpa,
            color: Rgb::LIGHT_GREY,
            opacity: 0.35,
        },
    ));
    let spread = occlusion_spread(calibration);
    c.push(Series::new(
        "± standard deviation of all SPAs",
        Shape::Band {
            points: spread.iter().map(|&(p, m, s)| (p, m - s, m + s)).collect(),
            color: Rgb::GREY,
            opacity: 0.3,
        },
    ));
    for (i, spa) in calibration.spas.iter().enumerate() {
        let points = calibration
            .points
            .iter()
            .map(|p| (p.pressure_kpa, reference_percent(p, i)))
            .collect();
        c.push(sample_rings(
            format!("points, SPA {i}"),
            points,
            palette(i),
            sample_label,
        ));
        let fit = spa
            .pressure_kpa
            .iter()
            .zip(&spa.occlusion)
            .map(|(&p, &o)| (p, ratio_to_percent(o)))
            .collect();
        c.push(fit_line(format!("fit, SPA {i}"), fit, palette(i)));
    }
    c.push(Series::new(
        "mean of all SPAs",
        line(
            spread.iter().map(|&(p, m, _)| (p, m)).collect(),
            Stroke::solid(Rgb::BLACK, 1.8),
        ),
    ));
    c
}

/// A fitted curve, in the legend as the one grey fit line.
fn fit_line(name: String, points: Vec<(f64, f64)>, color: Rgb) -> Series {
    Series::new(name, line(points, Stroke::solid(color, 1.2)))
        .with_swatch("fit per SPA / per sensor", grey_line(Pattern::Solid))
}

/// The law of `sensor` over the counts it read, as (counts, occlusion %), when it read more than one value.
fn sensor_fit(
    calibration: &Calibration,
    sensor: &SensorCalibration,
    points: &[(f64, f64)],
) -> Option<Vec<(f64, f64)>> {
    let (low, high) = points
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(p.0), hi.max(p.0))
        });
    if !(low.is_finite() && high > low) {
        return None;
    }
    let fit = (0..=120)
        .map(|k| {
            let counts = low + (high - low) * k as f64 / 120.0;
            let occlusion = sensor.model.occlusion(counts, calibration.lumen_radius_mm);
            (counts, ratio_to_percent(occlusion))
        })
        .collect();
    Some(fit)
}

/// (d) Counts → occlusion per sensor: its points and its fit; the SPA colours in the legend even without the 20 Hz recording.
fn sensor_panel(
    calibration: &Calibration,
    staircase: Option<&StaircaseSeries>,
    sample_label: &str,
) -> Panel {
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
        let fit = sensor_fit(calibration, sensor, &points);
        d.push(sample_rings(
            format!("points, sensor {i}"),
            points,
            palette(i),
            sample_label,
        ));
        if let Some(fit) = fit {
            d.push(fit_line(format!("fit, sensor {i}"), fit, palette(i)));
        }
    }
    if staircase.and_then(|s| s.truth.as_ref()).is_none() {
        for i in 0..calibration.spas.len() {
            d.push(Series::new(
                format!("SPA {i}"),
                line(Vec::new(), Stroke::solid(palette(i), 1.6)),
            ));
        }
    }
    d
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
        panels.push(shape_panel(source, recording, sources.len() > 1, options)?);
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

/// What a shape figure draws of one file: the occlusions (measured or simulated), the reference and the truth.
struct RingSamples {
    measured: Samples,
    reference: Samples,
    truth: Option<Samples>,
    /// What the measured occlusions are, for the legend.
    what: String,
}

fn ring_samples(source: &Source, recording: &Recording) -> RingSamples {
    match &source.content {
        Content::Rig(r) => {
            let stats = repeat_stats(r);
            RingSamples {
                what: format!("median over {} repeats", stats.repeats),
                measured: stats.median,
                reference: stats.reference,
                truth: stats.truth,
            }
        }
        _ => {
            let series = trajectory_series(recording);
            RingSamples {
                measured: series.occlusion,
                reference: series.reference,
                truth: None,
                what: "simulated".to_string(),
            }
        }
    }
}

/// The ring's geometry in a shape panel (mm): the frame, the relaxed lumen, the SPAs' angles.
struct RingGeometry {
    r0_mm: f64,
    frame_mm: f64,
    angles_rad: Vec<f64>,
}

/// One file's panel of a shape figure.
fn shape_panel(
    source: &Source,
    recording: &Recording,
    captioned: bool,
    options: &PlotOptions,
) -> Result<Panel> {
    let ring = recording.ring.clone().ok_or_else(|| Error::NoFigureData {
        path: source.path.clone(),
        kind: FigureKind::Shape.name(),
        why: "it has no rispa.ring record (the ring geometry)".into(),
    })?;
    let ring = RingGeometry {
        r0_mm: m_to_mm(ring.lumen_radius_m),
        frame_mm: m_to_mm(ring.frame_inner_radius_m),
        angles_rad: ring.spa_angles_rad,
    };
    let samples = ring_samples(source, recording);
    // Room for the SPA labels outside the frame.
    let extent = ring.frame_mm + 9.0;
    let mut panel = Panel::new(
        captioned.then(|| source.name()),
        Axis::auto("x (mm)").fixed(-extent, extent),
        Axis::auto("y (mm)").fixed(-extent, extent),
    );
    panel.equal_aspect = true;
    push_ring_frame(&mut panel, &ring);
    let times = shape_times(&options.times_secs, samples.measured.end_secs());
    push_ring_at_times(&mut panel, &ring, &samples, &times);
    if let Some(&t) = times.last() {
        push_ring_targets(&mut panel, &ring, &samples, t);
    }
    Ok(panel)
}

/// The frame, the relaxed lumen and each SPA's axis and label.
fn push_ring_frame(panel: &mut Panel, ring: &RingGeometry) {
    let (r0_mm, frame_mm) = (ring.r0_mm, ring.frame_mm);
    panel.push(Series::new(
        format!("frame ({} mm)", crate::chart::tick(2.0 * frame_mm)),
        line(circle(frame_mm), Stroke::solid(Rgb::GREY, 2.0)),
    ));
    panel.push(Series::new(
        format!("relaxed lumen ({} mm)", crate::chart::tick(2.0 * r0_mm)),
        line(
            circle(r0_mm),
            Stroke::dashed(Rgb(90, 150, 230), 1.2, Pattern::Dashed),
        ),
    ));
    // The SPAs' axes, from the frame to the centre.
    for (i, &a) in ring.angles_rad.iter().enumerate() {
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
}

/// A closed polygon through `points`.
fn polygon(points: Vec<(f64, f64)>, stroke: Stroke) -> Shape {
    Shape::Line {
        points,
        stroke,
        closed: true,
    }
}

/// The lumen polygon and tips at each time, light to dark blue, and each tip's motion from the first to the last.
fn push_ring_at_times(
    panel: &mut Panel,
    ring: &RingGeometry,
    samples: &RingSamples,
    times: &[f64],
) {
    let count = times.len().max(1);
    let mut first_tips: Option<Vec<(f64, f64)>> = None;
    let mut last_tips = Vec::new();
    for (j, &t) in times.iter().enumerate() {
        let Some((at, occlusion)) = samples.measured.at(t) else {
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
        let points = tips(&ring.angles_rad, ring.r0_mm, occlusion);
        let at = crate::chart::tick(at);
        panel.push(Series::new(
            format!("{}, t = {at} s", samples.what),
            polygon(points.clone(), Stroke::solid(color, 1.6)),
        ));
        panel.push(
            Series::new(
                format!("tips, t = {at} s"),
                Shape::Markers {
                    points: points.clone(),
                    mark: Mark::Dot,
                    color,
                    size_px: 5.0,
                },
            )
            .unlisted(),
        );
        first_tips.get_or_insert_with(|| points.clone());
        last_tips = points;
    }
    for (i, (from, to)) in first_tips.iter().flatten().zip(&last_tips).enumerate() {
        panel.push(
            Series::new(
                format!("motion, SPA {i}"),
                line(vec![*from, *to], Stroke::solid(Rgb::BLACK, 0.9)),
            )
            .unlisted(),
        );
    }
}

/// The reference (red dashed) and the truth (dotted) at the last time `t_secs`.
fn push_ring_targets(panel: &mut Panel, ring: &RingGeometry, samples: &RingSamples, t_secs: f64) {
    if let Some((at, occlusion)) = samples.reference.at(t_secs) {
        panel.push(Series::new(
            format!("reference at t = {} s", crate::chart::tick(at)),
            polygon(
                tips(&ring.angles_rad, ring.r0_mm, occlusion),
                Stroke::dashed(Rgb::RED, 1.4, Pattern::Dashed),
            ),
        ));
    }
    if let Some((at, occlusion)) = samples.truth.as_ref().and_then(|truth| truth.at(t_secs)) {
        panel.push(Series::new(
            format!("truth (mock) at t = {} s", crate::chart::tick(at)),
            polygon(
                tips(&ring.angles_rad, ring.r0_mm, occlusion),
                Stroke::dashed(Rgb(0, 120, 60), 1.4, Pattern::Dotted),
            ),
        ));
    }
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
    let mut most = 0usize;
    for (j, &w_mm) in widths_mm.iter().enumerate() {
        most = most.max(push_fit_curves(&mut panel, r0_m, w_mm, palette(j))?);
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

/// For tips `w_mm` wide: the most SPAs that fit as a staircase, and its bound π / asin(w / Dc); returns the most.
fn push_fit_curves(panel: &mut Panel, r0_m: f64, w_mm: f64, color: Rgb) -> Result<usize> {
    const STEPS: usize = 500;
    let w_m = mm_to_m(w_mm);
    let mut most = 0usize;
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
    Ok(most)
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
            _ => Err(Error::Figure(format!(
                "a calibration figure shows one calibration; {} were given",
                sources.len()
            ))),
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
