//! `rispa identify`: arguments → `rispa_ops::Identify` → the report, as a table or JSON.

use anyhow::Result;
use rispa_analysis::identify::{IdentifyOptions, IdentifyReport};
use rispa_core::units::kpa_to_pa;
use rispa_mcap::Invocation;
use rispa_ops::{Context, Identify, Step};

use super::print;
use crate::cli::IdentifyArgs;

pub fn run(args: &IdentifyArgs) -> Result<()> {
    let request = Identify {
        recordings: args.recordings.clone(),
        output: args.output.clone(),
        options: IdentifyOptions {
            input: args.input,
            plateau_secs: args.plateau_secs,
            linear_min_pressure_pa: kpa_to_pa(args.linear_min_kpa),
            ..IdentifyOptions::default()
        },
    };
    let report = request.run(&mut Context::new(Invocation::cli()))?;
    if args.json {
        return print(&(serde_json::to_string_pretty(&report)? + "\n"));
    }
    print(&table(&report))
}

/// The report as a table, one row per SPA.
fn table(report: &IdentifyReport) -> String {
    let mut text = format!(
        "identify: {} SPAs from {}; {} segments in the fits, prediction fit (NRMSE, as MATLAB's compare) on {}\n",
        report.n_spas,
        report.recordings.join(", "),
        report.estimation_segments,
        report.validation
    );
    text += &format!(
        "  {:>3}  {:>22}  {:>17}  {:>16}  {:>14}  {:>6}  {:>8}  {:>9}\n",
        "SPA",
        "static gain (/kPa)",
        "rest occlusion",
        "time constant s",
        "valve lag ms",
        "fit %",
        "linear %",
        "default %"
    );
    for s in &report.spas {
        let valve = s
            .valve_time_constant_secs
            .map(|v| format!("{:.1} ± {:.1}", v.value * 1e3, v.std_error * 1e3))
            .unwrap_or_else(|| "- (feedback)".into());
        text += &format!(
            "  {:>3}  {:>22}  {:>17}  {:>16}  {valve:>14}  {:>6.1}  {:>8.1}  {:>9.1}\n",
            s.spa,
            format!(
                "{:.5} ± {:.5}",
                s.static_gain_per_kpa.value, s.static_gain_per_kpa.std_error
            ),
            format!(
                "{:.4} ± {:.4}",
                s.rest_occlusion.value, s.rest_occlusion.std_error
            ),
            format!(
                "{:.3} ± {:.3}",
                s.time_constant_secs.value, s.time_constant_secs.std_error
            ),
            s.fit_percent,
            s.fit_percent_linear,
            s.default_fit_percent
        );
    }
    text += "  fit % = identified model with its nonlinear (calibrated) map; linear % = with its linear map (what generate uses); default % = the default model\n";
    for f in &report.fixed {
        text += &format!("  fixed: {} = {} ({})\n", f.name, f.value, f.reason);
    }
    for warning in &report.warnings {
        text += &format!("  warning: {warning}\n");
    }
    if let Some(path) = &report.path {
        text += &format!(
            "wrote {} (rispa generate ... --params {})\n",
            path.display(),
            path.display()
        );
    }
    text
}
