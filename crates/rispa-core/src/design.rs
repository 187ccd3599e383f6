//! `design` as a typed request: how many SPAs fit at an occlusion, the static
//! map, the LQR gain and the closed-loop poles of a ring.

use nalgebra::DVector;
use serde::{Deserialize, Serialize};

use crate::control::{GainRecord, LqrDesign};
use crate::error::{ensure_finite, Error, Result};
use crate::generate::RingSpec;
use crate::geometry::max_spas_that_fit;
use crate::model::RingModel;
use crate::scenario::check_occlusion;
use crate::units::{kpa_to_pa, m_to_mm, mm_to_m, pa_to_kpa};

/// What `design` is asked.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DesignRequest {
    /// The symmetric occlusion to check the fit at.
    pub occlusion: f64,
    /// Effective tip width (m); None uses the ring's own.
    pub tip_width_m: Option<f64>,
    /// The ring.
    pub ring: RingSpec,
}

/// One point of the static map.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StaticPoint {
    pub pressure_kpa: f64,
    pub occlusion: f64,
}

/// What `design` answers (edge units: mm, kPa; SI for the gain matrix).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DesignReport {
    pub occlusion: f64,
    pub tip_width_mm: f64,
    pub lumen_diameter_mm: f64,
    /// The most SPAs of this tip width that fit side by side at `occlusion`.
    pub max_spas_that_fit: usize,
    /// The ring's SPA count.
    pub spas: usize,
    /// Whether the ring's SPAs fit.
    pub fits: bool,
    /// The static map of SPA 0 at the valve's ends, 0 kPa and 80 kPa.
    pub static_map: Vec<StaticPoint>,
    /// The whole gain K, row by row (Pa/m on positions, Pa·s/m on velocities),
    /// for rings of up to [`crate::control::DENSE_GAIN_MAX_SPAS`] SPAs.
    pub gain_si: Option<Vec<Vec<f64>>>,
    /// The gain in its structure (per SPA, circulant kernels or dense).
    pub gain_structured: GainRecord,
    /// SPA 0's gain on its own position (kPa/mm).
    pub position_gain_kpa_per_mm: f64,
    /// SPA 0's gain on its own velocity (kPa·s/mm).
    pub velocity_gain_kpa_s_per_mm: f64,
    /// Every closed-loop pole as [re, im] (1/s).
    pub closed_loop_poles_per_s: Vec<[f64; 2]>,
    /// The largest relative CARE residual of the design.
    pub care_relative_residual: f64,
}

impl DesignRequest {
    /// Answers the request.
    ///
    /// # Errors
    /// An occlusion outside 0…1 or a non-positive tip width (by name), the
    /// ring's and the Riccati solver's errors.
    pub fn run(&self) -> Result<DesignReport> {
        check_occlusion("occlusion", self.occlusion)?;
        let params = self.ring.build(None)?;
        let tip_width_m = match self.tip_width_m {
            Some(width_m) => {
                ensure_finite("tip_width_mm", m_to_mm(width_m))?;
                if width_m <= 0.0 {
                    return Err(Error::invalid(
                        "tip_width_mm",
                        m_to_mm(width_m),
                        "a positive width (mm)",
                    ));
                }
                width_m
            }
            None => params.tip_width_m,
        };
        let lumen_radius_m = params.geometry.lumen_radius_m;
        let fit = max_spas_that_fit(lumen_radius_m, self.occlusion, tip_width_m)?;
        let model = RingModel::new(params)?;
        let design = LqrDesign::new(&model)?;
        let n = model.n_spas();
        let (low_pa, high_pa) = (
            model.params().pressure_min_pa,
            model.params().pressure_max_pa,
        );
        // The valve's ends, zero gauge, and the paper's 80 kPa point when inside the range.
        let mut points_pa = vec![low_pa, 0.0, kpa_to_pa(80.0), high_pa];
        points_pa.retain(|p| (low_pa..=high_pa).contains(p));
        points_pa.sort_by(f64::total_cmp);
        points_pa.dedup();
        let static_map = points_pa
            .iter()
            .map(|&pressure_pa| {
                let q = model.static_displacement_m(&DVector::from_element(n, pressure_pa))?;
                Ok(StaticPoint {
                    pressure_kpa: pa_to_kpa(pressure_pa),
                    occlusion: model.params().geometry.occlusion(q[0]),
                })
            })
            .collect::<Result<Vec<_>>>()?;
        let own = design.gain.own(0);
        // Pa/m → kPa/mm: one kPa per mm is 10⁶ Pa/m.
        let per_mm = |pa_per_m: f64| pa_to_kpa(pa_per_m) / m_to_mm(1.0);
        Ok(DesignReport {
            occlusion: self.occlusion,
            tip_width_mm: m_to_mm(tip_width_m),
            lumen_diameter_mm: m_to_mm(2.0 * lumen_radius_m),
            max_spas_that_fit: fit,
            spas: n,
            fits: n <= fit,
            static_map,
            gain_si: design.dense_gain_record(),
            gain_structured: design.gain.describe(),
            position_gain_kpa_per_mm: per_mm(own[0]),
            velocity_gain_kpa_s_per_mm: per_mm(own[1]),
            closed_loop_poles_per_s: design.closed_loop_poles_re_im(),
            care_relative_residual: design.relative_residual,
        })
    }
}

/// The tip width in metres from a width in millimetres (for the front ends).
pub fn tip_width_from_mm(width_mm: f64) -> f64 {
    mm_to_m(width_mm)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn five_spas_fit_at_eighty_percent_and_the_report_is_consistent() {
        let report = DesignRequest {
            occlusion: 0.8,
            tip_width_m: Some(0.0058),
            ring: RingSpec::default(),
        }
        .run()
        .unwrap();
        assert_eq!(report.max_spas_that_fit, 5);
        assert!(report.fits);
        assert_eq!(report.closed_loop_poles_per_s.len(), 10);
        let gain = report.gain_si.as_ref().unwrap();
        // kPa/mm is Pa/m divided by 10⁶.
        assert!((gain[0][0] / 1e6 - report.position_gain_kpa_per_mm).abs() < 1e-12);
        assert!(report.closed_loop_poles_per_s.iter().all(|p| p[0] < 0.0));
        // The static map: -80 kPa near 14 %, 140 kPa near 102 %.
        assert!((report.static_map[0].occlusion - 0.14).abs() < 0.01);
    }

    #[test]
    fn bad_widths_and_occlusions_are_refused_by_name() {
        let request = |occlusion, width_m| DesignRequest {
            occlusion,
            tip_width_m: width_m,
            ring: RingSpec::default(),
        };
        let err = request(0.8, Some(-1e-3)).run().unwrap_err().to_string();
        assert!(err.contains("tip_width_mm = -1"), "{err}");
        let err = request(1.5, None).run().unwrap_err().to_string();
        assert!(err.contains("occlusion = 1.5"), "{err}");
    }
}
