//! `rispa design`: how many SPAs fit, and the LQR of the current parameters.

use anyhow::{bail, Result};
use nalgebra::DVector;
use rispa_core::control::LqrDesign;
use rispa_core::geometry::max_spas_that_fit;
use rispa_core::model::RingModel;
use rispa_core::units::{kpa_to_pa, m_to_mm, mm_to_m, pa_to_kpa};
use serde_json::json;

use super::{check_spas, occlusion_flag};
use crate::cli::DesignArgs;
use crate::params_file;

pub fn run(args: &DesignArgs) -> Result<()> {
    check_spas(args.spas)?;
    let occlusion = occlusion_flag("occlusion", &args.occlusion)?;
    let (params, _) = params_file::load(args.params.as_deref(), args.spas, args.seed)?;
    let tip_width_m = match args.tip_width_mm {
        Some(width_mm) if !(width_mm.is_finite() && width_mm > 0.0) => {
            bail!("--tip-width-mm {width_mm} is not allowed: a positive width (mm)")
        }
        Some(width_mm) => mm_to_m(width_mm),
        None => params.tip_width_m,
    };
    let lumen_radius_m = params.geometry.lumen_radius_m;
    let fit = max_spas_that_fit(lumen_radius_m, occlusion, tip_width_m)?;
    let model = RingModel::new(params)?;
    let design = LqrDesign::new(&model)?;
    let n = model.n_spas();
    let gain = design.gain();
    // The valve's ends, zero gauge, and the paper's 80 kPa point when inside the range.
    let (low_pa, high_pa) = (
        model.params().pressure_min_pa,
        model.params().pressure_max_pa,
    );
    let mut points_pa = vec![low_pa, 0.0, kpa_to_pa(80.0), high_pa];
    points_pa.retain(|p| (low_pa..=high_pa).contains(p));
    points_pa.sort_by(f64::total_cmp);
    points_pa.dedup();
    let static_points: Vec<(f64, f64)> = points_pa
        .iter()
        .map(|&pressure_pa| {
            let q = model
                .static_displacement_m(&DVector::from_element(n, pressure_pa))
                .map(|q| q[0])
                .unwrap_or(f64::NAN);
            (pa_to_kpa(pressure_pa), model.params().geometry.occlusion(q))
        })
        .collect();
    let poles: Vec<(f64, f64)> = design
        .closed_loop_poles()
        .iter()
        .map(|p| (p.re, p.im))
        .collect();
    // Gain of SPA 0 on its own position (kPa/mm) and velocity (kPa·s/mm).
    let position_gain_kpa_per_mm = gain[(0, 0)] / kpa_to_pa(1.0) / m_to_mm(1.0);
    let velocity_gain_kpa_s_per_mm = gain[(0, n)] / kpa_to_pa(1.0) / m_to_mm(1.0);
    if args.json {
        let report = json!({
            "occlusion": occlusion,
            "tip_width_mm": m_to_mm(tip_width_m),
            "lumen_diameter_mm": m_to_mm(2.0 * lumen_radius_m),
            "max_spas_that_fit": fit,
            "spas": n,
            "fits": n <= fit,
            "gain_pa_per_m": gain.row_iter().map(|row| row.iter().copied().collect::<Vec<f64>>()).collect::<Vec<_>>(),
            "position_gain_kpa_per_mm": position_gain_kpa_per_mm,
            "velocity_gain_kpa_s_per_mm": velocity_gain_kpa_s_per_mm,
            "closed_loop_poles_per_s": poles,
            "care_relative_residual": design.solution.relative_residual,
            "static_map": static_points.iter().map(|(p, o)| json!({"pressure_kpa": p, "occlusion": o})).collect::<Vec<_>>(),
        });
        println!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
    println!(
        "ring: {:.1} mm lumen, tip width {:.2} mm, {n} SPAs",
        m_to_mm(2.0 * lumen_radius_m),
        m_to_mm(tip_width_m)
    );
    println!(
        "at {:.1} % occlusion at most {fit} SPAs fit side by side ({})",
        occlusion * 100.0,
        if n <= fit {
            "this ring fits"
        } else {
            "this ring overlaps"
        }
    );
    println!("static map (SPA 0):");
    for (pressure_kpa, occ) in &static_points {
        println!(
            "  {pressure_kpa:>7.1} kPa -> {:>6.1} % occlusion",
            occ * 100.0
        );
    }
    println!(
        "LQR gain (SPA 0): {position_gain_kpa_per_mm:.4} kPa/mm on position, {velocity_gain_kpa_s_per_mm:.4} kPa·s/mm on velocity"
    );
    if n <= 8 {
        println!("gain K (Pa/m, Pa·s/m), rows = SPAs, columns = [q, q̇]:");
        // Entries below 1e-12 of the largest are rounding noise of the solve: shown as 0.
        let tiny = 1e-12 * gain.amax();
        for row in gain.row_iter() {
            let cells: Vec<String> = row
                .iter()
                .map(|&v| format!("{:>11.4e}", if v.abs() < tiny { 0.0 } else { v }))
                .collect();
            println!("  {}", cells.join(" "));
        }
    }
    println!("closed-loop poles (1/s):");
    let mut sorted = poles.clone();
    sorted.sort_by(|a, b| b.0.total_cmp(&a.0));
    sorted.dedup_by(|a, b| {
        (a.0 - b.0).abs() <= 1e-9 * a.0.abs().max(1.0)
            && (a.1 - b.1).abs() <= 1e-9 * a.0.abs().max(1.0)
    });
    for (re, im) in sorted {
        if im == 0.0 {
            println!("  {re:.6e}");
        } else {
            println!("  {re:.6e} {im:+.6e}i");
        }
    }
    println!(
        "CARE relative residual: {:.2e}",
        design.solution.relative_residual
    );
    Ok(())
}
