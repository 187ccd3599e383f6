//! LQR design for a ring and the set-point controller with its pressure clamp.
//!
//! The control law is $u = u_{ff}(x_d) - K(x - x_d)$, where $K$ is the LQR
//! gain of the linear model and $u_{ff}$ the pressure that produces the
//! reference motion (for a set-point: the pressure that holds it at rest).
//! The result is clamped to the valve range and every clamp is reported.

use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;

use crate::error::Result;
use crate::model::RingModel;
use crate::params::LqrWeights;
use crate::riccati::{self, RiccatiSolution};

/// The state and input weights (Q, R) that Bryson's rule gives for `weights`.
pub fn bryson_weights(n_spas: usize, weights: &LqrWeights) -> (DMatrix<f64>, DMatrix<f64>) {
    let mut q = DMatrix::<f64>::zeros(2 * n_spas, 2 * n_spas);
    for i in 0..n_spas {
        q[(i, i)] = weights.position_scale_m.powi(-2);
        q[(n_spas + i, n_spas + i)] = weights.velocity_scale_m_per_s.powi(-2);
    }
    let r = DMatrix::<f64>::identity(n_spas, n_spas) * weights.pressure_scale_pa.powi(-2);
    (q, r)
}

/// An LQR design: the weights, the Riccati solution and the gain.
#[derive(Debug, Clone)]
pub struct LqrDesign {
    /// State weight Q (1/m², 1/(m/s)²).
    pub q: DMatrix<f64>,
    /// Input weight R (1/Pa²).
    pub r: DMatrix<f64>,
    /// The checked CARE solution; `solution.gain` is K (Pa/m, Pa·s/m).
    pub solution: RiccatiSolution,
}

impl LqrDesign {
    /// Designs the LQR of `model` with the model's own weights.
    ///
    /// # Errors
    /// Whatever the Riccati solver reports (it checks residual and stability).
    pub fn new(model: &RingModel) -> Result<Self> {
        let (q, r) = bryson_weights(model.n_spas(), &model.params().weights);
        let ss = model.state_space();
        let solution = riccati::care(&ss.a, &ss.b, &q, &r, None)?;
        Ok(LqrDesign { q, r, solution })
    }

    /// The gain K, $u = -K x$ (Pa/m in the first n columns, Pa·s/m in the rest).
    pub fn gain(&self) -> &DMatrix<f64> {
        &self.solution.gain
    }

    /// Eigenvalues of $A - BK$ (1/s).
    pub fn closed_loop_poles(&self) -> &[Complex64] {
        &self.solution.closed_loop_eigenvalues
    }
}

/// What the controller asked for and what the valves got.
#[derive(Debug, Clone, PartialEq)]
pub struct Command {
    /// The pressure the control law asked for (Pa).
    pub requested_pa: DVector<f64>,
    /// The pressure after the clamp to the valve range (Pa).
    pub applied_pa: DVector<f64>,
    /// Which SPAs were clamped.
    pub clamped: Vec<bool>,
}

/// Feed-forward plus LQR, clamped to the valve range.
#[derive(Debug, Clone)]
pub struct SetpointController {
    gain: DMatrix<f64>,
    pressure_min_pa: f64,
    pressure_max_pa: f64,
}

impl SetpointController {
    /// A controller with gain `gain` and the valve range of `model`.
    pub fn new(model: &RingModel, gain: DMatrix<f64>) -> Self {
        SetpointController {
            gain,
            pressure_min_pa: model.params().pressure_min_pa,
            pressure_max_pa: model.params().pressure_max_pa,
        }
    }

    /// The gain K.
    pub fn gain(&self) -> &DMatrix<f64> {
        &self.gain
    }

    /// The command for state `x` when the reference is state `x_desired` and
    /// the feed-forward pressure is `feedforward_pa`.
    pub fn command(
        &self,
        x: &DVector<f64>,
        x_desired: &DVector<f64>,
        feedforward_pa: &DVector<f64>,
    ) -> Command {
        let requested_pa = feedforward_pa - &self.gain * (x - x_desired);
        let applied_pa = requested_pa.map(|p| p.clamp(self.pressure_min_pa, self.pressure_max_pa));
        let clamped = requested_pa
            .iter()
            .zip(applied_pa.iter())
            .map(|(r, a)| r != a)
            .collect();
        Command {
            requested_pa,
            applied_pa,
            clamped,
        }
    }
}
