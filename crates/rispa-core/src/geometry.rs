//! Ring geometry: SPA angles, tip positions, occlusion and how many SPAs fit.
//!
//! The frame has its origin at the ring centre. SPA $i$ sits at
//! $\theta_i = \theta_0 + 2\pi i / n$; its coordinate $q_i$ is the radial inward
//! displacement of its tip from the relaxed soft layer, so the tip is at
//! $(R_0 - q_i)(\cos\theta_i, \sin\theta_i)$.

use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

use crate::error::{ensure_finite, Error, Result};

/// Where the SPAs sit and how large the lumen is.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RingGeometry {
    /// Number of SPAs around the ring.
    pub n_spas: usize,
    /// Relaxed lumen radius $R_0$ (m).
    pub lumen_radius_m: f64,
    /// Inner radius of the rigid frame (m), used for drawing.
    pub frame_inner_radius_m: f64,
    /// Angle of SPA 0 (rad); 0 puts it on +X.
    pub first_angle_rad: f64,
}

impl RingGeometry {
    /// The paper's ring with `n_spas` SPAs: 50 mm relaxed lumen, 52 mm frame, SPA 0 on +X.
    pub fn paper(n_spas: usize) -> Self {
        RingGeometry {
            n_spas,
            lumen_radius_m: crate::defaults::LUMEN_RADIUS_M,
            frame_inner_radius_m: crate::defaults::FRAME_INNER_RADIUS_M,
            first_angle_rad: 0.0,
        }
    }

    /// Checks that the geometry is physical.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] or [`Error::NotFinite`] naming the field.
    pub fn validate(&self) -> Result<()> {
        if self.n_spas == 0 {
            return Err(Error::invalid("n_spas", 0.0, "at least 1 SPA"));
        }
        ensure_finite("lumen_radius_m", self.lumen_radius_m)?;
        ensure_finite("frame_inner_radius_m", self.frame_inner_radius_m)?;
        ensure_finite("first_angle_rad", self.first_angle_rad)?;
        if self.lumen_radius_m <= 0.0 {
            return Err(Error::invalid(
                "lumen_radius_m",
                self.lumen_radius_m,
                "a positive radius (m)",
            ));
        }
        if self.frame_inner_radius_m < self.lumen_radius_m {
            return Err(Error::invalid(
                "frame_inner_radius_m",
                self.frame_inner_radius_m,
                format!("at least the lumen radius {} m", self.lumen_radius_m),
            ));
        }
        Ok(())
    }

    /// Angle of SPA `i` in the fixed frame (rad).
    pub fn spa_angle_rad(&self, i: usize) -> f64 {
        self.first_angle_rad + 2.0 * PI * i as f64 / self.n_spas as f64
    }

    /// Angles of all SPAs (rad).
    pub fn spa_angles_rad(&self) -> Vec<f64> {
        (0..self.n_spas).map(|i| self.spa_angle_rad(i)).collect()
    }

    /// Tip position of SPA `i` at displacement `displacement_m`, in the fixed frame (m).
    pub fn tip_position_m(&self, i: usize, displacement_m: f64) -> [f64; 2] {
        let radius_m = self.lumen_radius_m - displacement_m;
        let angle_rad = self.spa_angle_rad(i);
        [radius_m * angle_rad.cos(), radius_m * angle_rad.sin()]
    }

    /// Occlusion ratio $\varepsilon = q / R_0$ of a displacement (m).
    pub fn occlusion(&self, displacement_m: f64) -> f64 {
        displacement_m / self.lumen_radius_m
    }

    /// Displacement (m) that gives occlusion ratio `occlusion`.
    pub fn displacement_m(&self, occlusion: f64) -> f64 {
        occlusion * self.lumen_radius_m
    }

    /// The lumen polygon through the tips, in SPA order (m).
    pub fn lumen_polygon_m(&self, displacements_m: &[f64]) -> Vec<[f64; 2]> {
        displacements_m
            .iter()
            .enumerate()
            .map(|(i, &q)| self.tip_position_m(i, q))
            .collect()
    }

    /// Area occlusion $1 - A/A_0$ of the polygon through the tips.
    ///
    /// $A_0$ is the area of the same polygon with every SPA relaxed ($q = 0$), so
    /// the metric is 0 when relaxed and 1 when every tip is at the centre. A tip
    /// pushed past the centre counts as at the centre. Undefined (None) for
    /// fewer than three SPAs, which bound no polygon.
    pub fn area_occlusion(&self, displacements_m: &[f64]) -> Option<f64> {
        if self.n_spas < 3 || displacements_m.len() != self.n_spas {
            return None;
        }
        let radii_m: Vec<f64> = displacements_m
            .iter()
            .map(|&q| (self.lumen_radius_m - q).clamp(0.0, f64::INFINITY))
            .collect();
        let relaxed = vec![self.lumen_radius_m; self.n_spas];
        let area = |radii: &[f64]| -> f64 {
            // Polygon with vertices on rays at the SPA angles: sum of triangle fans.
            (0..self.n_spas)
                .map(|i| {
                    let j = (i + 1) % self.n_spas;
                    let wedge_rad = self.spa_angle_rad(j) - self.spa_angle_rad(i);
                    let wedge_rad = wedge_rad.rem_euclid(2.0 * PI);
                    0.5 * radii[i] * radii[j] * wedge_rad.sin()
                })
                .sum()
        };
        Some(1.0 - area(&radii_m) / area(&relaxed))
    }
}

/// The largest count [`max_spas_that_fit`] answers: past it the tip width is
/// not a physical one (a typo such as `1e-300`).
pub const FIT_COUNT_MAX: f64 = 1e9;

/// How many SPAs of tip width `tip_width_m` fit side by side at occlusion `occlusion`.
///
/// At occlusion $\varepsilon$ the tips lie on a circle of diameter
/// $D_c = 2R_0(1-\varepsilon)$ and each tip is a chord of width $w$ of it, so
/// $n_{max} = \lfloor \pi / \arcsin(w / D_c) \rfloor$. When the tip is wider
/// than $D_c$ only one SPA reaches that deep.
///
/// # Errors
/// [`Error::InvalidParameter`] when the occlusion is outside 0…1, a length is
/// not positive, or the tip so narrow that more than [`FIT_COUNT_MAX`] fit.
///
/// # Examples
/// ```
/// // The paper: five SPAs at 80 % with a 5.8 mm effective tip.
/// assert_eq!(rispa_core::geometry::max_spas_that_fit(0.025, 0.8, 0.0058).unwrap(), 5);
/// ```
pub fn max_spas_that_fit(lumen_radius_m: f64, occlusion: f64, tip_width_m: f64) -> Result<usize> {
    ensure_finite("occlusion", occlusion)?;
    ensure_finite("tip_width_m", tip_width_m)?;
    ensure_finite("lumen_radius_m", lumen_radius_m)?;
    if !(0.0..=1.0).contains(&occlusion) {
        return Err(Error::invalid("occlusion", occlusion, "a ratio in 0..1"));
    }
    if tip_width_m <= 0.0 {
        return Err(Error::invalid(
            "tip_width_m",
            tip_width_m,
            "a positive width (m)",
        ));
    }
    if lumen_radius_m <= 0.0 {
        return Err(Error::invalid(
            "lumen_radius_m",
            lumen_radius_m,
            "a positive radius (m)",
        ));
    }
    let circle_diameter_m = 2.0 * lumen_radius_m * (1.0 - occlusion);
    let ratio = tip_width_m / circle_diameter_m;
    // Also catches Dc = 0 (ratio infinite) at full occlusion.
    if ratio >= 1.0 || ratio.is_nan() {
        return Ok(1);
    }
    // Tiny tolerance so that an exact fit (e.g. w = Dc·sin(π/n)) counts as fitting.
    let count = ((PI / ratio.asin()) * (1.0 + 1e-12)).floor();
    if count > FIT_COUNT_MAX {
        return Err(Error::invalid(
            "tip_width_m",
            tip_width_m,
            format!(
                "a tip width at which at most {FIT_COUNT_MAX:.0} SPAs fit (at least {:.3e} m on a {:.3e} m lumen at this occlusion)",
                circle_diameter_m * (PI / FIT_COUNT_MAX).sin(),
                lumen_radius_m
            ),
        ));
    }
    Ok(count as usize)
}

/// The deepest occlusion at which `n_spas` tips of width `tip_width_m` all fit
/// side by side: the chord criterion of [`max_spas_that_fit`] solved for the
/// occlusion, $\varepsilon_{max} = 1 - w / (2 R_0 \sin(\pi/n))$ (clamped to 0…1);
/// 1 for a single SPA, which has no neighbour.
///
/// # Examples
/// ```
/// // The paper's five SPAs with 5.8 mm tips fit up to about 80 %.
/// let limit = rispa_core::geometry::largest_safe_occlusion(0.025, 5, 0.0058);
/// assert!((limit - 0.8027).abs() < 1e-4);
/// ```
pub fn largest_safe_occlusion(lumen_radius_m: f64, n_spas: usize, tip_width_m: f64) -> f64 {
    if n_spas < 2 {
        return 1.0;
    }
    let half_angle_rad = PI / n_spas as f64;
    (1.0 - tip_width_m / (2.0 * lumen_radius_m * half_angle_rad.sin())).clamp(0.0, 1.0)
}

/// The first pair of neighbouring SPAs whose tips overlap at `occlusions`, if any.
///
/// The rule, for any shape: neighbours i and i+1 overlap when *both* reach
/// deeper than [`largest_safe_occlusion`] — the circle inside which the
/// ring's n chords of width w no longer fit. A single tip deeper than that
/// (up to the centre) has room between neighbours that stay outside it, so
/// the paper's asymmetric full closure (one SPA at 100 %, four at 80 %, the
/// soft tips closing the lumen) is allowed, and a symmetric target is
/// refused exactly when `max_spas_that_fit` says the ring does not fit.
pub fn first_overlap(
    lumen_radius_m: f64,
    tip_width_m: f64,
    occlusions: &[f64],
) -> Option<(usize, usize)> {
    let n = occlusions.len();
    let limit = largest_safe_occlusion(lumen_radius_m, n, tip_width_m);
    let pairs = match n {
        0 | 1 => 0,
        2 => 1,
        _ => n,
    };
    (0..pairs)
        .map(|i| (i, (i + 1) % n))
        .find(|&(i, j)| occlusions[i].min(occlusions[j]) > limit + 1e-12)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_tip_too_narrow_to_be_real_is_refused_not_counted() {
        let error = max_spas_that_fit(0.025, 0.8, 1e-300).unwrap_err();
        assert!(error.to_string().contains("tip_width_m"), "{error}");
        // Just above the bound is answered; the answer is the bound's order.
        let diameter_m = 2.0 * 0.025 * 0.2;
        let narrowest_m = diameter_m * (PI / FIT_COUNT_MAX).sin();
        let count = max_spas_that_fit(0.025, 0.8, narrowest_m * 1.01).unwrap();
        assert!(count as f64 <= FIT_COUNT_MAX && count as f64 > 0.98 * FIT_COUNT_MAX);
    }

    #[test]
    fn spa_zero_on_plus_x_and_angles_72_degrees_apart() {
        let ring = RingGeometry::paper(5);
        let tip = ring.tip_position_m(0, 0.0);
        assert!((tip[0] - 0.025).abs() < 1e-15 && tip[1].abs() < 1e-15);
        let step = ring.spa_angle_rad(1) - ring.spa_angle_rad(0);
        assert!((step.to_degrees() - 72.0).abs() < 1e-12);
    }

    #[test]
    fn occlusion_and_displacement_are_inverse() {
        let ring = RingGeometry::paper(5);
        assert!((ring.displacement_m(0.8) - 0.020).abs() < 1e-15);
        assert!((ring.occlusion(0.020) - 0.8).abs() < 1e-15);
    }

    #[test]
    fn area_occlusion_matches_scaled_polygon() {
        let ring = RingGeometry::paper(5);
        assert_eq!(ring.area_occlusion(&[0.0; 5]), Some(0.0));
        // All tips at radius R0(1-ε): area scales with (1-ε)².
        let q = ring.displacement_m(0.8);
        let area = ring.area_occlusion(&[q; 5]).unwrap();
        assert!((area - (1.0 - 0.2f64.powi(2))).abs() < 1e-12);
        assert_eq!(ring.area_occlusion(&[ring.lumen_radius_m; 5]), Some(1.0));
        assert_eq!(RingGeometry::paper(2).area_occlusion(&[0.0; 2]), None);
    }

    #[test]
    fn five_fit_at_eighty_percent_and_fewer_deeper() {
        assert_eq!(max_spas_that_fit(0.025, 0.8, 0.0058).unwrap(), 5);
        assert!(max_spas_that_fit(0.025, 0.9, 0.0058).unwrap() < 5);
        assert!(max_spas_that_fit(0.025, 0.4, 0.0058).unwrap() > 5);
        assert_eq!(max_spas_that_fit(0.025, 1.0, 0.0058).unwrap(), 1);
        assert!(max_spas_that_fit(0.025, 1.5, 0.0058).is_err());
        assert!(max_spas_that_fit(0.025, 0.5, -1.0).is_err());
    }

    #[test]
    fn the_safe_occlusion_is_where_max_spas_that_fit_changes() {
        // From three SPAs (for two, the tip is as wide as the circle at the limit,
        // where max_spas_that_fit counts one).
        for n in 3..40 {
            let limit = largest_safe_occlusion(0.025, n, 0.0058);
            if limit > 0.0 {
                assert!(max_spas_that_fit(0.025, limit, 0.0058).unwrap() >= n, "{n}");
            }
            if limit + 1e-6 <= 1.0 {
                assert!(
                    max_spas_that_fit(0.025, limit + 1e-6, 0.0058).unwrap() < n,
                    "{n}"
                );
            }
        }
        assert_eq!(largest_safe_occlusion(0.025, 1, 0.0058), 1.0);
    }

    #[test]
    fn neighbours_overlap_only_when_both_reach_past_the_safe_circle() {
        assert_eq!(
            first_overlap(0.025, 0.0058, &[1.0, 0.8, 0.8, 0.8, 0.8]),
            None
        );
        assert_eq!(first_overlap(0.025, 0.0058, &[0.8; 5]), None);
        assert_eq!(first_overlap(0.025, 0.0058, &[1.0; 5]), Some((0, 1)));
        assert_eq!(
            first_overlap(0.025, 0.0058, &[0.5, 0.9, 0.5, 0.9, 0.9]),
            Some((3, 4))
        );
        // Around the ring: SPA 4 and SPA 0 are neighbours.
        assert_eq!(
            first_overlap(0.025, 0.0058, &[0.9, 0.5, 0.5, 0.5, 0.9]),
            Some((4, 0))
        );
        assert_eq!(first_overlap(0.025, 0.0058, &[1.0]), None);
    }

    #[test]
    fn zero_spas_rejected() {
        assert!(RingGeometry::paper(0).validate().is_err());
    }
}
