//! A two-point linear map, the calibration of a DAC code or an ADC voltage to a pressure.

use crate::error::{Error, Result};

/// The straight line through two points $(x_0, y_0)$ and $(x_1, y_1)$:
/// $y = y_0 + (x - x_0)\,(y_1 - y_0)/(x_1 - x_0)$.
///
/// # Examples
/// ```
/// use rispa_hw::LinearMap;
/// // 0 V → −100 kPa, 10 V → +150 kPa (Pa inside).
/// let map = LinearMap::through(0.0, -100e3, 10.0, 150e3)?;
/// assert_eq!(map.apply(4.0), 0.0);
/// assert_eq!(map.invert(0.0), 4.0);
/// # Ok::<(), rispa_hw::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearMap {
    x0: f64,
    y0: f64,
    x1: f64,
    y1: f64,
}

impl LinearMap {
    /// The line through $(x_0, y_0)$ and $(x_1, y_1)$.
    ///
    /// # Errors
    /// [`Error::InvalidSetting`] unless all four are finite, $x_0 \ne x_1$ and
    /// $y_0 \ne y_1$ (the map must be invertible).
    pub fn through(x0: f64, y0: f64, x1: f64, y1: f64) -> Result<Self> {
        let finite = [x0, y0, x1, y1].iter().all(|v| v.is_finite());
        if !finite || x0 == x1 || y0 == y1 {
            return Err(Error::InvalidSetting {
                what: "linear calibration points (x0, y0, x1, y1)",
                value: format!("({x0}, {y0}, {x1}, {y1})"),
                allowed: "finite values with x0 != x1 and y0 != y1",
            });
        }
        Ok(Self { x0, y0, x1, y1 })
    }

    /// $y$ at `x`.
    pub fn apply(&self, x: f64) -> f64 {
        self.y0 + (x - self.x0) * (self.y1 - self.y0) / (self.x1 - self.x0)
    }

    /// $x$ at `y` (the inverse map).
    pub fn invert(&self, y: f64) -> f64 {
        self.x0 + (y - self.y0) * (self.x1 - self.x0) / (self.y1 - self.y0)
    }

    /// The slope $dy/dx$.
    pub fn slope(&self) -> f64 {
        (self.y1 - self.y0) / (self.x1 - self.x0)
    }

    /// The two points, as `((x0, y0), (x1, y1))`.
    pub fn points(&self) -> ((f64, f64), (f64, f64)) {
        ((self.x0, self.y0), (self.x1, self.y1))
    }
}
