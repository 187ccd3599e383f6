//! `rispa design`: arguments → `DesignRequest` → the report, as text or JSON.

use anyhow::Result;
use rispa_core::design::tip_width_from_mm;
use rispa_mcap::Invocation;
use rispa_ops::{Context, Design, Step};

use super::{occlusion_flag, percent, print};
use crate::cli::DesignArgs;

/// Rings up to this size get their whole gain printed.
const PRINTED_GAIN_MAX_SPAS: usize = 8;

pub fn run(args: &DesignArgs) -> Result<()> {
    let report = Design {
        occlusion: occlusion_flag("occlusion", &args.occlusion)?,
        tip_width_m: args.tip_width_mm.map(tip_width_from_mm),
        spas: args.ring.spas,
        params: args.ring.params_input(),
        seed: args.ring.seed,
    }
    .run(&mut Context::new(Invocation::cli()))?;
    if args.json {
        return print(&(serde_json::to_string_pretty(&report)? + "\n"));
    }
    let n = report.spas;
    let mut text = format!(
        "ring: {:.1} mm lumen, tip width {:.2} mm, {n} SPAs\n",
        report.lumen_diameter_mm, report.tip_width_mm
    );
    text += &format!(
        "at {} occlusion at most {} SPAs fit side by side ({})\n",
        percent(report.occlusion, 1),
        report.max_spas_that_fit,
        if report.fits {
            "this ring fits"
        } else {
            "this ring overlaps"
        }
    );
    text += "static map (SPA 0):\n";
    for point in &report.static_map {
        text += &format!(
            "  {:>7.1} kPa -> {:>8} occlusion\n",
            point.pressure_kpa,
            percent(point.occlusion, 1)
        );
    }
    text += &format!(
        "LQR gain (SPA 0): {:.4} kPa/mm on position, {:.4} kPa·s/mm on velocity\n",
        report.position_gain_kpa_per_mm, report.velocity_gain_kpa_s_per_mm
    );
    if let Some(gain) = report
        .gain_si
        .as_ref()
        .filter(|_| n <= PRINTED_GAIN_MAX_SPAS)
    {
        text += "gain K (Pa/m, Pa·s/m), rows = SPAs, columns = [q, q̇]:\n";
        // Entries below 1e-12 of the largest are rounding noise of the solve: shown as 0.
        let largest = gain.iter().flatten().fold(0.0_f64, |m, v| m.max(v.abs()));
        for row in gain {
            let cells: Vec<String> = row
                .iter()
                .map(|&v| format!("{:>11.4e}", if v.abs() < 1e-12 * largest { 0.0 } else { v }))
                .collect();
            text += &format!("  {}\n", cells.join(" "));
        }
    }
    text += "closed-loop poles (1/s):\n";
    let mut poles = report.closed_loop_poles_per_s.clone();
    poles.sort_by(|a, b| b[0].total_cmp(&a[0]));
    poles.dedup_by(|a, b| {
        let scale = a[0].abs().max(1.0);
        (a[0] - b[0]).abs() <= 1e-9 * scale && (a[1] - b[1]).abs() <= 1e-9 * scale
    });
    for [re, im] in poles {
        if im == 0.0 {
            text += &format!("  {re:.6e}\n");
        } else {
            text += &format!("  {re:.6e} {im:+.6e}i\n");
        }
    }
    text += &format!(
        "CARE relative residual: {:.2e}\n",
        report.care_relative_residual
    );
    print(&text)
}
