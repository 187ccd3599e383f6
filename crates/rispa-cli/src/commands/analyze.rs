//! `rispa analyze`: the recording's `Analysis`, as the paper's table or JSON.

use anyhow::Result;
use rispa_analysis::analysis::{Analysis, AnalysisOptions, SpaRow};
use rispa_mcap::Invocation;
use rispa_ops::{Analyze, Context, Step};

use super::{percent, print};
use crate::cli::AnalyzeArgs;

fn signed(value: f64) -> String {
    format!("{:+.2} %", value * 100.0)
}

fn settling(time_secs: Option<f64>, settled: usize, repeats: usize) -> String {
    match time_secs {
        Some(t) if settled == repeats => format!("{t:.2} s"),
        Some(t) => format!("{t:.2} s ({settled}/{repeats})"),
        None => "not settled".into(),
    }
}

fn optional_percent(value: Option<f64>) -> String {
    value.map(|v| percent(v, 2)).unwrap_or_else(|| "-".into())
}

pub fn run(args: &AnalyzeArgs) -> Result<()> {
    let options = AnalysisOptions {
        final_window_secs: args.final_window_secs,
        ..AnalysisOptions::default()
    };
    let analysis = Analyze {
        path: args.file.clone(),
        options,
    }
    .run(&mut Context::new(Invocation::cli()))?;
    if args.json {
        return print(&(serde_json::to_string_pretty(&analysis)? + "\n"));
    }
    print(&table(&analysis))
}

/// The paper's table of `analysis`: the heading, the column heads, a row per
/// SPA, the summary line.
fn table(analysis: &Analysis) -> String {
    let moving = analysis.rows.iter().any(|r| r.moving);
    let has_truth = analysis.rows.iter().any(|r| r.truth.is_some());
    let mut text = heading(analysis, moving);
    text += &column_heads(moving, has_truth);
    let mut rows = analysis.rows.iter().peekable();
    for spa in 0..analysis.n_spas {
        match rows.next_if(|row| row.spa == spa) {
            Some(row) => text += &spa_line(row, analysis.repeats, moving, has_truth),
            None if analysis.dropped_out_spas.contains(&spa) => text += &dropped_out_line(spa),
            None => {}
        }
    }
    text + &summary(analysis) + "\n"
}

/// The line of an SPA whose sensor dropped out: in the table, marked, without numbers.
fn dropped_out_line(spa: usize) -> String {
    format!("  {spa:>3}  DROPPED OUT: no valid measurement in any complete repeat; left out of the summary\n")
}

/// Over how many SPAs the summary is, and which were left out.
fn summary_spas(analysis: &Analysis) -> String {
    if analysis.dropped_out_spas.is_empty() {
        return format!("over {} SPAs", analysis.summary_spas);
    }
    let left_out: Vec<String> = analysis
        .dropped_out_spas
        .iter()
        .map(ToString::to_string)
        .collect();
    format!(
        "over {} of {} SPAs (SPA {} dropped out)",
        analysis.summary_spas,
        analysis.n_spas,
        left_out.join(", ")
    )
}

/// What the file is and what the columns mean.
fn heading(analysis: &Analysis, moving: bool) -> String {
    let options = &analysis.options;
    let control = match analysis.control.as_deref() {
        Some("closed_loop") => "closed loop",
        Some("open_loop") => "open loop",
        _ => "trajectory",
    };
    let incomplete = match analysis.incomplete_repeats {
        0 => String::new(),
        k => format!(
            " ({k} incomplete repeat{} left out)",
            if k == 1 { "" } else { "s" }
        ),
    };
    let mut text = format!(
        "{}: {control}, {} repeat{}{incomplete}, {} SPAs; measured on {}; occlusion radial q/R0\n",
        analysis.file,
        analysis.repeats,
        if analysis.repeats == 1 { "" } else { "s" },
        analysis.n_spas,
        analysis.measurement
    );
    text += &format!(
        "  final = mean over the last {} s of each repeat; median ± standard deviation over repeats; error = median − target (the paper's Table 2); settling within {} of the step, to the final value and to the target\n",
        options.final_window_secs,
        percent(options.settling_band, 0)
    );
    if moving {
        text += "  tracking: e = measured − reference; bias = mean e; std = standard deviation of e over time; spread = standard deviation across repeats at each tick, RMS over the wave (what the paper's sine figures quote: 8 / 2.5 / 1.7 % at 40 / 60 / 80 %)\n";
    }
    text
}

/// The column heads, with the tracking and truth columns when there are any.
fn column_heads(moving: bool, has_truth: bool) -> String {
    let mut text = format!(
        "  {:>3}  {:>8}  {:>20}  {:>9}  {:>13}  {:>13}",
        "SPA", "target", "final (median ± std)", "error", "settling", "to target"
    );
    if moving {
        text += &format!("  {:>8}  {:>8}  {:>8}", "bias", "std", "spread");
    }
    if has_truth {
        text += &format!("  {:>11}  {:>11}", "truth final", "truth error");
    }
    text + &format!("  {:>9}  region\n", "hold kPa")
}

/// One SPA's line.
fn spa_line(row: &SpaRow, repeats: usize, moving: bool, has_truth: bool) -> String {
    let m = &row.measured;
    let (settle, to_target) = if row.moving {
        ("n/a (moving)".to_string(), "n/a".to_string())
    } else {
        (
            settling(m.settling_time_secs, m.settled_repeats, repeats),
            settling(
                m.settling_to_target_secs,
                m.settled_to_target_repeats,
                repeats,
            ),
        )
    };
    let mut text = format!(
        "  {:>3}  {:>8}  {:>20}  {:>9}  {settle:>13}  {to_target:>13}",
        row.spa,
        percent(row.target, 2),
        format!(
            "{} ± {}",
            percent(m.final_median, 2),
            percent(m.final_std, 2)
        ),
        signed(m.error),
    );
    if moving {
        text += &format!(
            "  {:>8}  {:>8}  {:>8}",
            m.tracking_bias.map(signed).unwrap_or_else(|| "-".into()),
            optional_percent(m.tracking_error_std),
            optional_percent(m.repeat_spread)
        );
    }
    if has_truth {
        text += &match &row.truth {
            Some(t) => format!(
                "  {:>11}  {:>11}",
                percent(t.final_median, 2),
                signed(t.error)
            ),
            None => format!("  {:>11}  {:>11}", "-", "-"),
        };
    }
    text + &format!(
        "  {:>9.1}  {}\n",
        row.hold_pressure_kpa,
        if row.nonlinear {
            "NONLINEAR (bellows unfolding: < 35 % or < -10 kPa)"
        } else {
            "linear"
        }
    )
}

/// The summary over SPAs (without the line's end).
fn summary(analysis: &Analysis) -> String {
    let mut text = format!(
        "  median |error| {} {} (max {})",
        summary_spas(analysis),
        percent(analysis.median_abs_error, 2),
        percent(analysis.max_abs_error, 2)
    );
    if let Some(truth) = analysis.truth_median_abs_error {
        text += &format!("; truth {}", percent(truth, 2));
    }
    if let (Some(spread), Some(std), Some(bias)) = (
        analysis.median_repeat_spread,
        analysis.median_tracking_std,
        analysis.median_tracking_bias,
    ) {
        text += &format!(
            "; tracking (median over SPAs): spread over repeats {}, std over time {}, bias {}",
            percent(spread, 2),
            percent(std, 2),
            signed(bias)
        );
    }
    if analysis.nonlinear {
        text += "; target in the nonlinear region: the linear model's pressures do not hold it";
    }
    text
}
