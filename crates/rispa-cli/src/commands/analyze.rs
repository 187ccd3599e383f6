//! `rispa analyze`: the recording's `Analysis`, as the paper's table or JSON.

use anyhow::Result;
use rispa_hw::analysis::{analyze_file, Analysis, AnalysisOptions, SignalStats};

use super::{percent, print};
use crate::cli::AnalyzeArgs;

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

pub fn run(args: &AnalyzeArgs) -> Result<()> {
    let options = AnalysisOptions {
        final_window_secs: args.final_window_secs,
        ..AnalysisOptions::default()
    };
    let analysis = analyze_file(&args.file, &options)?;
    if args.json {
        return print(&(serde_json::to_string_pretty(&analysis)? + "\n"));
    }
    print(&table(&analysis))
}

/// The paper's table of `analysis`.
fn table(analysis: &Analysis) -> String {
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
        "  final = mean over the last {} s of each repeat; median ± standard deviation over repeats; error = median − target; settling within {} of the step\n",
        options.final_window_secs,
        percent(options.settling_band, 0)
    );
    let moving = analysis.rows.iter().any(|r| r.moving);
    let has_truth = analysis.rows.iter().any(|r| r.truth.is_some());
    text += &format!(
        "  {:>3}  {:>8}  {:>20}  {:>9}  {:>13}",
        "SPA", "target", "final (median ± std)", "error", "settling"
    );
    if moving {
        text += &format!("  {:>12}", "tracking std");
    }
    if has_truth {
        text += &format!("  {:>11}  {:>11}", "truth final", "truth error");
    }
    text += &format!("  {:>9}  region\n", "hold kPa");
    for row in &analysis.rows {
        let m = &row.measured;
        text += &format!(
            "  {:>3}  {:>8}  {:>20}  {:>9}  {:>13}",
            row.spa,
            percent(row.target, 2),
            format!(
                "{} ± {}",
                percent(m.final_median, 2),
                percent(m.final_std, 2)
            ),
            signed(m.error),
            if row.moving {
                "n/a (moving)".to_string()
            } else {
                settling(m, analysis.repeats)
            },
        );
        if moving {
            let tracking = m
                .tracking_error_std
                .map(|v| percent(v, 2))
                .unwrap_or_else(|| "-".into());
            text += &format!("  {tracking:>12}");
        }
        if has_truth {
            match &row.truth {
                Some(t) => {
                    text += &format!(
                        "  {:>11}  {:>11}",
                        percent(t.final_median, 2),
                        signed(t.error)
                    )
                }
                None => text += &format!("  {:>11}  {:>11}", "-", "-"),
            }
        }
        text += &format!(
            "  {:>9.1}  {}\n",
            row.hold_pressure_kpa,
            if row.nonlinear {
                "NONLINEAR (bellows unfolding: < 35 % or < -10 kPa)"
            } else {
                "linear"
            }
        );
    }
    text += &format!(
        "  median |error| over SPAs {} (max {})",
        percent(analysis.median_abs_error, 2),
        percent(analysis.max_abs_error, 2)
    );
    if let Some(truth) = analysis.truth_median_abs_error {
        text += &format!("; truth {}", percent(truth, 2));
    }
    if analysis.nonlinear {
        text += "; target in the nonlinear region: the linear model's pressures do not hold it";
    }
    text + "\n"
}
