//! The static map of each SPA: which gauge pressure holds which occlusion at rest.
//!
//! The model's default is linear, $\varepsilon(p) = q_{rest}/R_0 + g\,p/(k R_0)$
//! ([`StaticMap::Linear`], from the spring of [`crate::params::SpaParams`]).
//! A calibration of a real ring measures it instead, point by point, and it is
//! not linear (the bellows unfold below −10 kPa): [`StaticMap::Calibrated`]
//! holds one monotone piecewise-linear map per SPA ([`PiecewiseMap`]).
//! [`crate::model::RingModel::with_static_map`] puts such a map in the model:
//! the spring force becomes $F_i(q_i) = g_i\,p_i(q_i/R_0)$, so that the
//! feed-forward (the pressure that holds a set-point) and the simulated plant
//! both follow the calibration, while the LQR gain is still designed on the
//! linear model.

use serde::{Deserialize, Serialize};

use crate::error::{ensure_finite, Error, Result};

/// A strictly increasing piecewise-linear map between pressure (Pa) and occlusion.
///
/// Between the points it interpolates linearly; outside them it continues
/// the first or last segment.
///
/// # Examples
/// ```
/// use rispa_core::static_map::PiecewiseMap;
/// let map = PiecewiseMap::new(vec![-80e3, -10e3, 140e3], vec![0.12, 0.42, 1.02])?;
/// assert!((map.occlusion(65e3) - 0.72).abs() < 1e-12);
/// assert!((map.pressure_pa(0.72) - 65e3).abs() < 1e-6);
/// # Ok::<(), rispa_core::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PiecewiseMap {
    pressure_pa: Vec<f64>,
    occlusion: Vec<f64>,
}

impl PiecewiseMap {
    /// The map through the points (`pressure_pa[k]`, `occlusion[k]`).
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] for lists of different lengths or fewer
    /// than two points, [`Error::NotFinite`] for NaN or infinite values,
    /// [`Error::InvalidParameter`] unless both lists strictly increase.
    pub fn new(pressure_pa: Vec<f64>, occlusion: Vec<f64>) -> Result<Self> {
        if pressure_pa.len() != occlusion.len() {
            return Err(Error::dimension(
                "static map occlusions",
                format!("one per pressure ({})", pressure_pa.len()),
                occlusion.len(),
            ));
        }
        if pressure_pa.len() < 2 {
            return Err(Error::dimension(
                "static map points",
                "at least 2",
                pressure_pa.len(),
            ));
        }
        for (k, (&p, &o)) in pressure_pa.iter().zip(&occlusion).enumerate() {
            ensure_finite(&format!("static map pressure_pa[{k}]"), p)?;
            ensure_finite(&format!("static map occlusion[{k}]"), o)?;
        }
        for k in 1..pressure_pa.len() {
            if pressure_pa[k] <= pressure_pa[k - 1] {
                return Err(Error::invalid(
                    format!("static map pressure_pa[{k}]"),
                    pressure_pa[k],
                    format!(
                        "each pressure above the one before it ({} Pa)",
                        pressure_pa[k - 1]
                    ),
                ));
            }
            if occlusion[k] <= occlusion[k - 1] {
                return Err(Error::invalid(
                    format!("static map occlusion[{k}]"),
                    occlusion[k],
                    format!(
                        "each occlusion above the one before it ({}): the map must be strictly increasing",
                        occlusion[k - 1]
                    ),
                ));
            }
        }
        Ok(Self {
            pressure_pa,
            occlusion,
        })
    }

    /// The pressures of the points (Pa).
    pub fn pressures_pa(&self) -> &[f64] {
        &self.pressure_pa
    }

    /// The occlusions of the points.
    pub fn occlusions(&self) -> &[f64] {
        &self.occlusion
    }

    /// The segment (k, k + 1) that covers `x` in `xs`, the end ones outside.
    fn segment(xs: &[f64], x: f64) -> usize {
        // `new` guarantees at least two points.
        xs.partition_point(|&v| v <= x)
            .saturating_sub(1)
            .min(xs.len() - 2)
    }

    fn interpolate(xs: &[f64], ys: &[f64], x: f64) -> f64 {
        let k = Self::segment(xs, x);
        ys[k] + (x - xs[k]) * (ys[k + 1] - ys[k]) / (xs[k + 1] - xs[k])
    }

    /// The occlusion held at rest by `pressure_pa`.
    pub fn occlusion(&self, pressure_pa: f64) -> f64 {
        Self::interpolate(&self.pressure_pa, &self.occlusion, pressure_pa)
    }

    /// The pressure (Pa) that holds `occlusion` at rest.
    pub fn pressure_pa(&self, occlusion: f64) -> f64 {
        Self::interpolate(&self.occlusion, &self.pressure_pa, occlusion)
    }

    /// $dp/d\varepsilon$ at `occlusion` (Pa per unit occlusion).
    pub fn slope_pa(&self, occlusion: f64) -> f64 {
        let k = Self::segment(&self.occlusion, occlusion);
        (self.pressure_pa[k + 1] - self.pressure_pa[k])
            / (self.occlusion[k + 1] - self.occlusion[k])
    }

    /// The steepest $dp/d\varepsilon$ of any segment (Pa per unit occlusion).
    pub fn max_slope_pa(&self) -> f64 {
        (1..self.occlusion.len())
            .map(|k| {
                (self.pressure_pa[k] - self.pressure_pa[k - 1])
                    / (self.occlusion[k] - self.occlusion[k - 1])
            })
            .fold(0.0, f64::max)
    }
}

/// How pressure maps to occlusion at rest, for every SPA of a model.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum StaticMap {
    /// The linear spring of the parameters (the default).
    #[default]
    Linear,
    /// One measured map per SPA, e.g. from a calibration staircase.
    Calibrated {
        /// `maps[i]` is SPA i's.
        maps: Vec<PiecewiseMap>,
    },
}

impl StaticMap {
    /// The calibrated map of SPA `i`, if this is a calibrated map that has one.
    pub fn calibrated(&self, i: usize) -> Option<&PiecewiseMap> {
        match self {
            Self::Linear => None,
            Self::Calibrated { maps } => maps.get(i),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolates_inverts_and_extrapolates() {
        let map = PiecewiseMap::new(vec![0.0, 10.0, 30.0], vec![0.1, 0.3, 0.4]).unwrap();
        assert!((map.occlusion(5.0) - 0.2).abs() < 1e-15);
        assert!((map.occlusion(20.0) - 0.35).abs() < 1e-15);
        assert!((map.occlusion(-10.0) + 0.1).abs() < 1e-15);
        assert!((map.occlusion(50.0) - 0.5).abs() < 1e-15);
        for p in [-5.0, 0.0, 3.0, 10.0, 17.0, 30.0, 44.0] {
            assert!((map.pressure_pa(map.occlusion(p)) - p).abs() < 1e-12, "{p}");
        }
        assert!((map.slope_pa(0.2) - 50.0).abs() < 1e-12);
        assert!((map.slope_pa(0.38) - 200.0).abs() < 1e-12);
        assert!((map.max_slope_pa() - 200.0).abs() < 1e-12);
    }

    #[test]
    fn rejects_bad_points() {
        assert!(PiecewiseMap::new(vec![0.0], vec![0.1]).is_err());
        assert!(PiecewiseMap::new(vec![0.0, 1.0], vec![0.1]).is_err());
        assert!(PiecewiseMap::new(vec![0.0, 1.0], vec![0.2, 0.2]).is_err());
        assert!(PiecewiseMap::new(vec![1.0, 0.0], vec![0.1, 0.2]).is_err());
        assert!(PiecewiseMap::new(vec![0.0, f64::NAN], vec![0.1, 0.2]).is_err());
    }
}
