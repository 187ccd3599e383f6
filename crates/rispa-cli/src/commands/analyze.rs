//! `rispa analyze`: the paper's tables from a rig recording.

use anyhow::{bail, Context, Result};
use rispa_hw::analysis::{analyze, AnalysisOptions, SignalStats};

use super::Outcome;
use crate::cli::AnalyzeArgs;

fn percent(value: f64) -> String {
    format!("{:.2} %", value * 100.0)
}

fn signed(value: f64) -> String {
    format!("{:+.2} %", value * 100.0)
}

fn settling(stats: &SignalStats, repeats: usize) -> String {
    match stats.settling_time_secs {
        Some(t) if stats.settled_repeats == repeats => format!("{t:.2} s"),
        Some(t) => format!("{t:.2} s ({}/{repeats})", stats.settled_repeats),
        None => "not settled".into(),
    }
}

pub fn run(args: &AnalyzeArgs) -> Result<Outcome> {
    if !(args.final_window_secs.is_finite() && args.final_window_secs > 0.0) {
        bail!(
            "--final-window-secs {} is not allowed: give a positive window (s)",
            args.final_window_secs
        );
    }
    let recording = rispa_mcap::read(&args.file)
        .with_context(|| format!("cannot read {}", args.file.display()))?;
    let options = AnalysisOptions {
        final_window_secs: args.final_window_secs,
        ..AnalysisOptions::default()
    };
    let analysis = analyze(&recording, &options)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&analysis)?);
        return Ok(Outcome::Success);
    }
    let control = match analysis.control.as_deref() {
        Some("closed_loop") => "closed loop",
        Some("open_loop") => "open loop",
        _ => "trajectory",
    };
    println!(
        "{}: {control}, {} repeat{}, {} SPAs; measured on {}; occlusion radial q/R0",
        analysis.file,
        analysis.repeats,
        if analysis.repeats == 1 { "" } else { "s" },
        analysis.n_spas,
        analysis.measurement
    );
    println!(
        "  final = mean over the last {} s of each repeat; median ± standard deviation over repeats; error = median − target; settling within {} % of the step",
        options.final_window_secs,
        options.settling_band * 100.0
    );
    let moving = analysis.rows.iter().any(|r| r.moving);
    let has_truth = analysis.rows.iter().any(|r| r.truth.is_some());
    let mut header = format!(
        "  {:>3}  {:>8}  {:>20}  {:>9}  {:>13}",
        "SPA", "target", "final (median ± std)", "error", "settling"
    );
    if moving {
        header += &format!("  {:>12}", "tracking std");
    }
    if has_truth {
        header += &format!("  {:>11}  {:>11}", "truth final", "truth error");
    }
    header += &format!("  {:>9}  region", "hold kPa");
    println!("{header}");
    for row in &analysis.rows {
        let m = &row.measured;
        let mut line = format!(
            "  {:>3}  {:>8}  {:>20}  {:>9}  {:>13}",
            row.spa,
            percent(row.target),
            format!("{} ± {}", percent(m.final_median), percent(m.final_std)),
            signed(m.error),
            if row.moving {
                "n/a (moving)".to_string()
            } else {
                settling(m, analysis.repeats)
            },
        );
        if moving {
            line += &format!(
                "  {:>12}",
                m.tracking_error_std
                    .map(percent)
                    .unwrap_or_else(|| "-".into())
            );
        }
        if has_truth {
            match &row.truth {
                Some(t) => {
                    line += &format!("  {:>11}  {:>11}", percent(t.final_median), signed(t.error))
                }
                None => line += &format!("  {:>11}  {:>11}", "-", "-"),
            }
        }
        line += &format!(
            "  {:>9.1}  {}",
            row.hold_pressure_kpa,
            if row.nonlinear {
                "NONLINEAR (bellows unfolding: < 35 % or < -10 kPa)"
            } else {
                "linear"
            }
        );
        println!("{line}");
    }
    let mut summary = format!(
        "  median |error| over SPAs {} (max {})",
        percent(analysis.median_abs_error),
        percent(analysis.max_abs_error)
    );
    if let Some(truth) = analysis.truth_median_abs_error {
        summary += &format!("; truth {}", percent(truth));
    }
    if analysis.nonlinear {
        summary += "; target in the nonlinear region: the linear model's pressures do not hold it";
    }
    println!("{summary}");
    Ok(Outcome::Success)
}
