//! The linear state-space model of a ring of SPAs.
//!
//! Each SPA obeys
//! $m_i\ddot q_i + c_i\dot q_i + k_i(q_i - q_{rest,i}) + k_c\sum_{j\sim i}(q_i - q_j) = g_i p_i$.
//! With $x = [q; \dot q]$ (m, m/s),
//! $u = p$ (Pa) and $y = q$ (m):
//!
//! $$\dot x = A x + B u + w,\quad A = \begin{bmatrix}0 & I\\ -M^{-1}K & -M^{-1}C\end{bmatrix},\quad
//! B = \begin{bmatrix}0\\ M^{-1}G\end{bmatrix},\quad w = \begin{bmatrix}0\\ M^{-1}K_d q_{rest}\end{bmatrix}$$
//!
//! where $K = K_d + k_c L$ with $K_d = \mathrm{diag}(k_i)$ and $L$ the ring's
//! graph Laplacian. The constant $w$ is what the rest displacement adds.

use nalgebra::{DMatrix, DVector};

use crate::error::{Error, Result};
use crate::params::RingParams;
use crate::static_map::StaticMap;

/// A linear system $\dot x = Ax + Bu$, $y = Cx + Du$.
#[derive(Debug, Clone, PartialEq)]
pub struct StateSpace {
    pub a: DMatrix<f64>,
    pub b: DMatrix<f64>,
    pub c: DMatrix<f64>,
    pub d: DMatrix<f64>,
}

impl StateSpace {
    /// Number of states.
    pub fn nstates(&self) -> usize {
        self.a.nrows()
    }

    /// Number of inputs.
    pub fn ninputs(&self) -> usize {
        self.b.ncols()
    }

    /// Number of outputs.
    pub fn noutputs(&self) -> usize {
        self.c.nrows()
    }
}

/// A validated ring and its linear model.
#[derive(Debug, Clone)]
pub struct RingModel {
    params: RingParams,
    system: StateSpace,
    /// The constant drift $w$ from the rest displacement (m/s, m/s²).
    drift: DVector<f64>,
    /// Total stiffness matrix $K$ (N/m).
    stiffness_n_per_m: DMatrix<f64>,
    /// The static map of the springs: linear (from the parameters) or calibrated.
    static_map: StaticMap,
}

impl RingModel {
    /// Validates `params` and builds the model.
    ///
    /// # Errors
    /// The first invalid parameter, by name.
    pub fn new(params: RingParams) -> Result<Self> {
        params.validate()?;
        let n = params.n_spas();
        let mut stiffness = DMatrix::<f64>::zeros(n, n);
        for (i, spa) in params.spas.iter().enumerate() {
            stiffness[(i, i)] += spa.stiffness_n_per_m;
        }
        let kc = params.coupling_stiffness_n_per_m;
        if kc > 0.0 && n > 1 {
            // Each SPA is tied to its two neighbours (one when n = 2).
            let neighbours: Vec<(usize, usize)> = if n == 2 {
                vec![(0, 1)]
            } else {
                (0..n).map(|i| (i, (i + 1) % n)).collect()
            };
            for (i, j) in neighbours {
                stiffness[(i, i)] += kc;
                stiffness[(j, j)] += kc;
                stiffness[(i, j)] -= kc;
                stiffness[(j, i)] -= kc;
            }
        }
        let mut a = DMatrix::<f64>::zeros(2 * n, 2 * n);
        let mut b = DMatrix::<f64>::zeros(2 * n, n);
        let mut drift = DVector::<f64>::zeros(2 * n);
        for i in 0..n {
            let spa = &params.spas[i];
            a[(i, n + i)] = 1.0;
            for j in 0..n {
                a[(n + i, j)] = -stiffness[(i, j)] / spa.mass_kg;
            }
            a[(n + i, n + i)] = -spa.damping_n_s_per_m / spa.mass_kg;
            b[(n + i, i)] = spa.area_m2 / spa.mass_kg;
            drift[n + i] = spa.stiffness_n_per_m * spa.rest_displacement_m / spa.mass_kg;
        }
        let mut c = DMatrix::<f64>::zeros(n, 2 * n);
        for i in 0..n {
            c[(i, i)] = 1.0;
        }
        let system = StateSpace {
            a,
            b,
            c,
            d: DMatrix::zeros(n, n),
        };
        Ok(RingModel {
            params,
            system,
            drift,
            stiffness_n_per_m: stiffness,
            static_map: StaticMap::Linear,
        })
    }

    /// This model with the springs replaced by `map` (see [`crate::static_map`]).
    ///
    /// With a calibrated map, SPA i's spring force is $g_i\,p_i(q_i/R_0)$ with
    /// $p_i$ its measured map: [`RingModel::derivative`],
    /// [`RingModel::inverse_dynamics_pa`] (hence the feed-forward) and
    /// [`RingModel::static_displacement_m`] follow it. [`RingModel::state_space`]
    /// stays the linear model, on which the LQR is designed.
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] unless a calibrated map has one entry per
    /// SPA; [`Error::InvalidParameter`] for a calibrated map on a ring with
    /// coupling between SPAs (a calibration measures each SPA alone).
    pub fn with_static_map(mut self, map: StaticMap) -> Result<Self> {
        if let StaticMap::Calibrated { maps } = &map {
            if maps.len() != self.n_spas() {
                return Err(Error::dimension(
                    "calibrated static maps",
                    format!("one per SPA ({})", self.n_spas()),
                    maps.len(),
                ));
            }
            if self.params.coupling_stiffness_n_per_m != 0.0 {
                return Err(Error::invalid(
                    "coupling_stiffness_n_per_m",
                    self.params.coupling_stiffness_n_per_m,
                    "0 with a calibrated static map (each SPA is calibrated alone)",
                ));
            }
        }
        self.static_map = map;
        Ok(self)
    }

    /// The static map of the springs.
    pub fn static_map(&self) -> &StaticMap {
        &self.static_map
    }

    /// The spring force on each SPA at displacement `q` (N), minus nothing:
    /// $Kq - K_d q_{rest}$ for the linear map, $g_i p_i(q_i/R_0)$ for a calibrated one.
    pub fn spring_force_n(&self, displacement_m: &DVector<f64>) -> DVector<f64> {
        let n = self.n_spas();
        let r0 = self.params.geometry.lumen_radius_m;
        match &self.static_map {
            StaticMap::Linear => {
                let mut force = &self.stiffness_n_per_m * displacement_m;
                for (i, spa) in self.params.spas.iter().enumerate() {
                    force[i] -= spa.stiffness_n_per_m * spa.rest_displacement_m;
                }
                force
            }
            StaticMap::Calibrated { maps } => DVector::from_iterator(
                n,
                self.params
                    .spas
                    .iter()
                    .zip(maps)
                    .enumerate()
                    .map(|(i, (spa, map))| spa.area_m2 * map.pressure_pa(displacement_m[i] / r0)),
            ),
        }
    }

    /// The state matrix with each SPA's spring at its stiffest (the largest
    /// slope of a calibrated map, at least the linear stiffness): what an
    /// explicit integrator's step must be stable for.
    pub fn stiffest_state_matrix(&self) -> DMatrix<f64> {
        let mut a = self.system.a.clone();
        if let StaticMap::Calibrated { maps } = &self.static_map {
            let n = self.n_spas();
            let r0 = self.params.geometry.lumen_radius_m;
            for (i, (spa, map)) in self.params.spas.iter().zip(maps).enumerate() {
                let stiffest = (spa.area_m2 * map.max_slope_pa() / r0).max(spa.stiffness_n_per_m);
                a[(n + i, i)] = -stiffest / spa.mass_kg;
            }
        }
        a
    }

    /// The parameters the model was built from.
    pub fn params(&self) -> &RingParams {
        &self.params
    }

    /// Number of SPAs.
    pub fn n_spas(&self) -> usize {
        self.params.n_spas()
    }

    /// The linear system (A, B, C, D) in SI units.
    pub fn state_space(&self) -> &StateSpace {
        &self.system
    }

    /// The constant drift $w$ of $\dot x = Ax + Bu + w$.
    pub fn drift(&self) -> &DVector<f64> {
        &self.drift
    }

    /// Right-hand side $\dot x = Ax + Bu + w$.
    pub fn derivative(&self, x: &DVector<f64>, pressure_pa: &DVector<f64>) -> DVector<f64> {
        if matches!(self.static_map, StaticMap::Linear) {
            return &self.system.a * x + &self.system.b * pressure_pa + &self.drift;
        }
        let n = self.n_spas();
        let spring_n = self.spring_force_n(&x.rows(0, n).into_owned());
        let mut dx = DVector::zeros(2 * n);
        for (i, spa) in self.params.spas.iter().enumerate() {
            dx[i] = x[n + i];
            dx[n + i] =
                (spa.area_m2 * pressure_pa[i] - spa.damping_n_s_per_m * x[n + i] - spring_n[i])
                    / spa.mass_kg;
        }
        dx
    }

    /// The pressures (Pa) that produce displacement, velocity and acceleration
    /// `q`, `q̇`, `q̈`: $p = G^{-1}(M\ddot q + C\dot q + K q - K_d q_{rest})$.
    ///
    /// With zero velocity and acceleration this is the pressure that holds `q` at rest.
    pub fn inverse_dynamics_pa(
        &self,
        displacement_m: &DVector<f64>,
        velocity_m_per_s: &DVector<f64>,
        acceleration_m_per_s2: &DVector<f64>,
    ) -> DVector<f64> {
        let spring_n = self.spring_force_n(displacement_m);
        DVector::from_iterator(
            self.n_spas(),
            self.params.spas.iter().enumerate().map(|(i, spa)| {
                (spa.mass_kg * acceleration_m_per_s2[i]
                    + spa.damping_n_s_per_m * velocity_m_per_s[i]
                    + spring_n[i])
                    / spa.area_m2
            }),
        )
    }

    /// The pressure (Pa) that holds displacement `q` at rest.
    pub fn hold_pressure_pa(&self, displacement_m: &DVector<f64>) -> DVector<f64> {
        let zero = DVector::zeros(self.n_spas());
        self.inverse_dynamics_pa(displacement_m, &zero, &zero)
    }

    /// The static displacement (m) under constant pressures `pressure_pa`:
    /// $q = K^{-1}(K_d q_{rest} + G p)$.
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] when the length is not the SPA count.
    pub fn static_displacement_m(&self, pressure_pa: &DVector<f64>) -> Result<DVector<f64>> {
        if pressure_pa.len() != self.n_spas() {
            return Err(Error::dimension(
                "pressure vector",
                self.n_spas(),
                pressure_pa.len(),
            ));
        }
        if let StaticMap::Calibrated { maps } = &self.static_map {
            let r0 = self.params.geometry.lumen_radius_m;
            return Ok(DVector::from_iterator(
                self.n_spas(),
                maps.iter()
                    .enumerate()
                    .map(|(i, map)| r0 * map.occlusion(pressure_pa[i])),
            ));
        }
        let force_n = DVector::from_iterator(
            self.n_spas(),
            self.params.spas.iter().enumerate().map(|(i, spa)| {
                spa.stiffness_n_per_m * spa.rest_displacement_m + spa.area_m2 * pressure_pa[i]
            }),
        );
        // K is symmetric positive definite (diagonal plus a Laplacian), so Cholesky holds.
        self.stiffness_n_per_m
            .clone()
            .cholesky()
            .map(|chol| chol.solve(&force_n))
            .ok_or_else(|| {
                Error::invalid("stiffness_n_per_m", 0.0, "a positive definite stiffness")
            })
    }

    /// The occlusion range each SPA can hold inside the valve range, as (lowest, highest).
    pub fn holdable_occlusion_range(&self) -> Vec<(f64, f64)> {
        let n = self.n_spas();
        let low = self
            .static_displacement_m(&DVector::from_element(n, self.params.pressure_min_pa))
            .unwrap_or_else(|_| DVector::zeros(n));
        let high = self
            .static_displacement_m(&DVector::from_element(n, self.params.pressure_max_pa))
            .unwrap_or_else(|_| DVector::zeros(n));
        let geometry = &self.params.geometry;
        (0..n)
            .map(|i| (geometry.occlusion(low[i]), geometry.occlusion(high[i])))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::units::kpa_to_pa;

    fn paper() -> RingModel {
        RingModel::new(RingParams::paper(5).unwrap()).unwrap()
    }

    #[test]
    fn static_map_reproduces_the_paper_within_three_percent() {
        let model = paper();
        let r0 = model.params().geometry.lumen_radius_m;
        for (pressure_kpa, occlusion) in [(-80.0, 0.12), (80.0, 0.80), (140.0, 1.00)] {
            let q = model
                .static_displacement_m(&DVector::from_element(5, kpa_to_pa(pressure_kpa)))
                .unwrap();
            let got = q[0] / r0;
            assert!(
                (got - occlusion).abs() <= 0.03,
                "{pressure_kpa} kPa gave {got}"
            );
        }
    }

    #[test]
    fn hold_pressure_inverts_the_static_map() {
        let model = paper();
        let p = DVector::from_vec(vec![-50e3, 0.0, 20e3, 80e3, 140e3]);
        let q = model.static_displacement_m(&p).unwrap();
        let back = model.hold_pressure_pa(&q);
        assert!((back - p).norm() < 1e-6);
    }

    #[test]
    fn equilibrium_has_zero_derivative() {
        let mut params = RingParams::paper(5).unwrap();
        params.coupling_stiffness_n_per_m = 50.0;
        let model = RingModel::new(params).unwrap();
        let p = DVector::from_vec(vec![10e3, 20e3, 30e3, 40e3, 50e3]);
        let q = model.static_displacement_m(&p).unwrap();
        let mut x = DVector::zeros(10);
        x.rows_mut(0, 5).copy_from(&q);
        assert!(model.derivative(&x, &p).norm() < 1e-9);
    }

    #[test]
    fn a_calibrated_map_drives_feedforward_statics_and_dynamics() {
        use crate::static_map::PiecewiseMap;
        let map = PiecewiseMap::new(vec![-80e3, -10e3, 140e3], vec![0.12, 0.36, 1.02]).unwrap();
        let model = paper()
            .with_static_map(StaticMap::Calibrated {
                maps: vec![map.clone(); 5],
            })
            .unwrap();
        let r0 = model.params().geometry.lumen_radius_m;
        // 20 % sits in the steep lower segment of this map.
        let q = DVector::from_element(5, 0.2 * r0);
        let hold = model.hold_pressure_pa(&q);
        assert!((hold[0] - map.pressure_pa(0.2)).abs() < 1e-6, "{}", hold[0]);
        let back = model.static_displacement_m(&hold).unwrap();
        assert!((back - &q).norm() < 1e-12);
        let mut x = DVector::zeros(10);
        x.rows_mut(0, 5).copy_from(&q);
        assert!(model.derivative(&x, &hold).norm() < 1e-9);
        // Stiffer than linear in the steep segment: the step check sees it.
        let a = model.stiffest_state_matrix();
        assert!(a[(5, 0)] < model.state_space().a[(5, 0)]);
        // The linear model is unchanged by the hook.
        let linear = paper();
        assert_eq!(linear.static_map(), &StaticMap::Linear);
        assert!(paper()
            .with_static_map(StaticMap::Calibrated { maps: vec![map; 4] })
            .is_err());
    }

    #[test]
    fn matrices_have_the_documented_shape() {
        let model = paper();
        let ss = model.state_space();
        assert_eq!((ss.nstates(), ss.ninputs(), ss.noutputs()), (10, 5, 5));
        assert_eq!(ss.a[(0, 5)], 1.0);
        let spa = &model.params().spas[0];
        assert!((ss.a[(5, 0)] + spa.stiffness_n_per_m / spa.mass_kg).abs() < 1e-9);
        assert!((ss.b[(5, 0)] - spa.area_m2 / spa.mass_kg).abs() < 1e-15);
    }
}
