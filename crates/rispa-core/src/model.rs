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
//!
//! # Structure
//! Every operation on a model costs O(n) in the number of SPAs: the
//! derivative, the spring forces, the static map and its inverse use the
//! per-SPA parameters and the ring's neighbours directly. The dense matrices
//! (2n × 2n) are built only when asked for ([`RingModel::state_space`]).
//! [`RingModel::structure`] says which structure the plant has — decoupled
//! blocks, a block-circulant ring, or none — so that the LQR design
//! ([`crate::control`]) and the simulation ([`crate::discretize`]) can use it.

use std::sync::OnceLock;

use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;

use crate::error::{Error, Result};
use crate::params::{RingParams, SpaParams};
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

/// How the SPAs of a model interact: what the design and the simulation can exploit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlantStructure {
    /// No coupling: n independent 2-state blocks; `identical` when every SPA
    /// has the same parameters (one block stands for all).
    Decoupled { identical: bool },
    /// Identical SPAs coupled to their neighbours: the model is block-circulant
    /// and the DFT splits it into one 2-state block per frequency.
    CirculantRing,
    /// Coupled SPAs that differ: no structure; dense 2n-state algebra.
    Dense,
}

impl PlantStructure {
    /// A short name for logs and metadata.
    pub fn name(self) -> &'static str {
        match self {
            PlantStructure::Decoupled { identical: true } => "decoupled, identical SPAs",
            PlantStructure::Decoupled { identical: false } => "decoupled SPAs",
            PlantStructure::CirculantRing => "block-circulant coupled ring",
            PlantStructure::Dense => "coupled SPAs without structure (dense)",
        }
    }
}

/// Most SPAs for which a model without structure is handled with dense
/// 2n × 2n algebra (the LQR's Riccati solve grows as n³).
pub const DENSE_MAX_SPAS: usize = 400;

/// Refuses a ring without structure above [`DENSE_MAX_SPAS`] SPAs, saying how
/// to give it one: the one check the LQR design and the exact plant share.
///
/// # Errors
/// [`Error::InvalidParameter`] on `spas`.
pub fn check_dense_size(n_spas: usize) -> Result<()> {
    if n_spas > DENSE_MAX_SPAS {
        return Err(Error::invalid(
            "`spas`",
            n_spas as f64,
            format!(
                "at most {DENSE_MAX_SPAS} SPAs for a coupled ring whose SPAs differ (no structure: dense algebra); give identical SPAs (no fabrication_spread, no spa_override) or no coupling"
            ),
        ));
    }
    Ok(())
}

/// A validated ring and its linear model.
#[derive(Debug, Clone)]
pub struct RingModel {
    params: RingParams,
    /// The constant drift $w$ from the rest displacement (m/s, m/s²).
    drift: DVector<f64>,
    /// The static map of the springs: linear (from the parameters) or calibrated.
    static_map: StaticMap,
    structure: PlantStructure,
    /// The dense matrices, built on first use.
    dense: OnceLock<StateSpace>,
}

/// The SPAs tied to SPA `i` by the soft layer, for a ring of `n` (none, one or two).
pub fn ring_neighbours(i: usize, n: usize) -> impl Iterator<Item = usize> {
    let (left, right) = match n {
        0 | 1 => (None, None),
        2 => (Some(1 - i), None),
        _ => (Some((i + n - 1) % n), Some((i + 1) % n)),
    };
    left.into_iter().chain(right)
}

impl RingModel {
    /// Validates `params` and builds the model.
    ///
    /// # Errors
    /// The first invalid parameter, by name.
    pub fn new(params: RingParams) -> Result<Self> {
        params.validate()?;
        let n = params.n_spas();
        let mut drift = DVector::<f64>::zeros(2 * n);
        for (i, spa) in params.spas.iter().enumerate() {
            drift[n + i] = spa.stiffness_n_per_m * spa.rest_displacement_m / spa.mass_kg;
        }
        let identical = params.spas.windows(2).all(|w| w[0] == w[1]);
        let coupled = params.coupling_stiffness_n_per_m > 0.0 && n > 1;
        let structure = match (coupled, identical) {
            (false, _) => PlantStructure::Decoupled { identical },
            (true, true) => PlantStructure::CirculantRing,
            (true, false) => PlantStructure::Dense,
        };
        Ok(RingModel {
            params,
            drift,
            static_map: StaticMap::Linear,
            structure,
            dense: OnceLock::new(),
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

    /// Whether the plant is linear (the springs follow the parameters, not a calibrated map).
    pub fn is_linear(&self) -> bool {
        matches!(self.static_map, StaticMap::Linear)
    }

    /// The structure of the plant.
    pub fn structure(&self) -> PlantStructure {
        self.structure
    }

    /// The parameters the model was built from.
    pub fn params(&self) -> &RingParams {
        &self.params
    }

    /// The parameters of SPA `i`.
    pub fn spa(&self, i: usize) -> &SpaParams {
        &self.params.spas[i]
    }

    /// Number of SPAs.
    pub fn n_spas(&self) -> usize {
        self.params.n_spas()
    }

    /// The neighbour spring (N/m), 0 for a ring without coupling or of one SPA.
    pub fn coupling_stiffness_n_per_m(&self) -> f64 {
        if self.n_spas() > 1 {
            self.params.coupling_stiffness_n_per_m
        } else {
            0.0
        }
    }

    /// Bytes the dense matrices of [`RingModel::state_space`] take.
    pub fn dense_bytes(&self) -> usize {
        let n = self.n_spas();
        // A (2n × 2n), B (2n × n), C (n × 2n), D (n × n).
        (4 * n * n + 2 * n * n + 2 * n * n + n * n) * std::mem::size_of::<f64>()
    }

    /// The linear system (A, B, C, D) in SI units, dense, built on first use
    /// (O(n²) memory: see [`RingModel::dense_bytes`]).
    pub fn state_space(&self) -> &StateSpace {
        self.dense.get_or_init(|| self.build_dense())
    }

    fn build_dense(&self) -> StateSpace {
        let n = self.n_spas();
        let kc = self.coupling_stiffness_n_per_m();
        let mut a = DMatrix::<f64>::zeros(2 * n, 2 * n);
        let mut b = DMatrix::<f64>::zeros(2 * n, n);
        let mut c = DMatrix::<f64>::zeros(n, 2 * n);
        for (i, spa) in self.params.spas.iter().enumerate() {
            a[(i, n + i)] = 1.0;
            let mut diagonal = spa.stiffness_n_per_m;
            for j in ring_neighbours(i, n) {
                diagonal += kc;
                a[(n + i, j)] -= -kc / spa.mass_kg;
            }
            a[(n + i, i)] = -diagonal / spa.mass_kg;
            a[(n + i, n + i)] = -spa.damping_n_s_per_m / spa.mass_kg;
            b[(n + i, i)] = spa.area_m2 / spa.mass_kg;
            c[(i, i)] = 1.0;
        }
        StateSpace {
            a,
            b,
            c,
            d: DMatrix::zeros(n, n),
        }
    }

    /// The constant drift $w$ of $\dot x = Ax + Bu + w$.
    pub fn drift(&self) -> &DVector<f64> {
        &self.drift
    }

    /// $K q$: the linear springs and the coupling at displacement `q` (N), O(n).
    pub fn stiffness_times(&self, displacement_m: &[f64]) -> DVector<f64> {
        let n = self.n_spas();
        let kc = self.coupling_stiffness_n_per_m();
        DVector::from_iterator(
            n,
            (0..n).map(|i| {
                let own = self.params.spas[i].stiffness_n_per_m * displacement_m[i];
                let coupling: f64 = ring_neighbours(i, n)
                    .map(|j| kc * (displacement_m[i] - displacement_m[j]))
                    .sum();
                own + coupling
            }),
        )
    }

    /// The spring force on each SPA at displacement `q` (N):
    /// $Kq - K_d q_{rest}$ for the linear map, $g_i p_i(q_i/R_0)$ for a calibrated one.
    pub fn spring_force_n(&self, displacement_m: &DVector<f64>) -> DVector<f64> {
        let n = self.n_spas();
        let r0 = self.params.geometry.lumen_radius_m;
        match &self.static_map {
            StaticMap::Linear => {
                let mut force = self.stiffness_times(displacement_m.as_slice());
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

    /// The eigenvalues (1/s) of the plant with each SPA's spring at its
    /// stiffest (the largest slope of a calibrated map, at least the linear
    /// stiffness): what an explicit integrator's step must be stable for.
    ///
    /// Computed block by block for decoupled SPAs and frequency by frequency
    /// for a circulant ring, so O(n).
    ///
    /// # Errors
    /// [`Error::NoConvergence`] if the dense eigenvalue iteration (a coupled
    /// ring whose SPAs differ) fails.
    pub fn stiffest_eigenvalues(&self) -> Result<Vec<Complex64>> {
        let n = self.n_spas();
        let r0 = self.params.geometry.lumen_radius_m;
        let stiffest = |i: usize| -> f64 {
            let spa = &self.params.spas[i];
            match &self.static_map {
                StaticMap::Calibrated { maps } => {
                    (spa.area_m2 * maps[i].max_slope_pa() / r0).max(spa.stiffness_n_per_m)
                }
                StaticMap::Linear => spa.stiffness_n_per_m,
            }
        };
        match self.structure {
            PlantStructure::Decoupled { identical } => {
                let blocks = if identical && self.is_linear() { 1 } else { n };
                let mut rates = Vec::with_capacity(2 * n);
                for i in 0..blocks {
                    let spa = &self.params.spas[i];
                    rates.extend(oscillator_eigenvalues(
                        stiffest(i) / spa.mass_kg,
                        spa.damping_n_s_per_m / spa.mass_kg,
                    ));
                }
                Ok(rates)
            }
            PlantStructure::CirculantRing => {
                let spa = &self.params.spas[0];
                let kc = self.coupling_stiffness_n_per_m();
                let mut rates = Vec::with_capacity(2 * n);
                for mu in laplacian_eigenvalues(n) {
                    rates.extend(oscillator_eigenvalues(
                        (spa.stiffness_n_per_m + kc * mu) / spa.mass_kg,
                        spa.damping_n_s_per_m / spa.mass_kg,
                    ));
                }
                Ok(rates)
            }
            PlantStructure::Dense => crate::linalg::eigenvalues(&self.state_space().a),
        }
    }

    /// Right-hand side $\dot x = Ax + Bu + w$ (or its calibrated form), O(n).
    pub fn derivative(&self, x: &DVector<f64>, pressure_pa: &DVector<f64>) -> DVector<f64> {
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
    /// $q = K^{-1}(K_d q_{rest} + G p)$, in O(n) (a cyclic tridiagonal solve
    /// for a coupled ring).
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] when the length is not the SPA count.
    pub fn static_displacement_m(&self, pressure_pa: &DVector<f64>) -> Result<DVector<f64>> {
        let n = self.n_spas();
        if pressure_pa.len() != n {
            return Err(Error::dimension("pressure vector", n, pressure_pa.len()));
        }
        if let StaticMap::Calibrated { maps } = &self.static_map {
            let r0 = self.params.geometry.lumen_radius_m;
            return Ok(DVector::from_iterator(
                n,
                maps.iter()
                    .enumerate()
                    .map(|(i, map)| r0 * map.occlusion(pressure_pa[i])),
            ));
        }
        let force_n: Vec<f64> = self
            .params
            .spas
            .iter()
            .enumerate()
            .map(|(i, spa)| {
                spa.stiffness_n_per_m * spa.rest_displacement_m + spa.area_m2 * pressure_pa[i]
            })
            .collect();
        let kc = self.coupling_stiffness_n_per_m();
        let own: Vec<f64> = self
            .params
            .spas
            .iter()
            .map(|s| s.stiffness_n_per_m)
            .collect();
        Ok(DVector::from_vec(solve_ring_stiffness(&own, kc, &force_n)))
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

/// Eigenvalues of $\ddot q + c\dot q + k q = 0$ as a 2-state system: $(-c \pm \sqrt{c^2 - 4k})/2$.
pub fn oscillator_eigenvalues(stiffness_per_s2: f64, damping_per_s: f64) -> [Complex64; 2] {
    let half = -0.5 * damping_per_s;
    let discriminant = 0.25 * damping_per_s * damping_per_s - stiffness_per_s2;
    if discriminant >= 0.0 {
        let root = discriminant.sqrt();
        // The smaller root by the product rule, for accuracy when c² ≫ 4k.
        let big = half - root;
        let small = if big != 0.0 {
            stiffness_per_s2 / big
        } else {
            0.0
        };
        [Complex64::new(big, 0.0), Complex64::new(small, 0.0)]
    } else {
        let root = (-discriminant).sqrt();
        [Complex64::new(half, root), Complex64::new(half, -root)]
    }
}

/// Eigenvalues of the graph Laplacian of a ring of `n` SPAs, in the order of
/// the DFT frequencies $j = 0 \dots n-1$: $2 - 2\cos(2\pi j/n)$ ($n \ge 3$),
/// $\{0, 2\}$ for two SPAs tied once, $\{0\}$ for one.
pub fn laplacian_eigenvalues(n: usize) -> Vec<f64> {
    match n {
        0 => Vec::new(),
        1 => vec![0.0],
        2 => vec![0.0, 2.0],
        // Frequencies j and n − j share one eigenvalue, bit for bit.
        _ => (0..n)
            .map(|j| {
                let m = j.min(n - j);
                2.0 - 2.0 * (2.0 * std::f64::consts::PI * m as f64 / n as f64).cos()
            })
            .collect(),
    }
}

/// Solves $(K_d + k_c L)\,q = f$ for a ring: diagonal for $k_c = 0$, else the
/// cyclic tridiagonal system by the Thomas algorithm with a Sherman–Morrison
/// correction for the corners. $K$ is symmetric and strictly diagonally
/// dominant (every $k_i > 0$), so no pivoting is needed.
fn solve_ring_stiffness(own_n_per_m: &[f64], kc: f64, force_n: &[f64]) -> Vec<f64> {
    let n = own_n_per_m.len();
    if kc == 0.0 || n == 1 {
        return force_n
            .iter()
            .zip(own_n_per_m)
            .map(|(f, k)| f / k)
            .collect();
    }
    if n == 2 {
        let (a, d) = (own_n_per_m[0] + kc, own_n_per_m[1] + kc);
        let det = a * d - kc * kc;
        return vec![
            (d * force_n[0] + kc * force_n[1]) / det,
            (kc * force_n[0] + a * force_n[1]) / det,
        ];
    }
    let diagonal: Vec<f64> = own_n_per_m.iter().map(|k| k + 2.0 * kc).collect();
    let off = -kc;
    // Sherman–Morrison: K = T + u vᵀ with u = (γ, 0, …, 0, off), v = (1, 0, …, 0, off/γ).
    let gamma = -diagonal[0];
    let mut modified = diagonal.clone();
    modified[0] -= gamma;
    modified[n - 1] -= off * off / gamma;
    let y = thomas(off, &modified, force_n);
    let mut u = vec![0.0; n];
    u[0] = gamma;
    u[n - 1] = off;
    let z = thomas(off, &modified, &u);
    let factor = (y[0] + off * y[n - 1] / gamma) / (1.0 + z[0] + off * z[n - 1] / gamma);
    y.iter().zip(&z).map(|(y, z)| y - factor * z).collect()
}

/// The tridiagonal solve with constant off-diagonal `off` and diagonal `diagonal`.
fn thomas(off: f64, diagonal: &[f64], rhs: &[f64]) -> Vec<f64> {
    let n = diagonal.len();
    let mut c = vec![0.0; n];
    let mut d = vec![0.0; n];
    c[0] = off / diagonal[0];
    d[0] = rhs[0] / diagonal[0];
    for i in 1..n {
        let pivot = diagonal[i] - off * c[i - 1];
        c[i] = off / pivot;
        d[i] = (rhs[i] - off * d[i - 1]) / pivot;
    }
    for i in (0..n - 1).rev() {
        d[i] -= c[i] * d[i + 1];
    }
    d
}

/// Rings for the crate's unit tests.
#[cfg(test)]
pub(crate) mod test_rings {
    use super::*;

    /// `n` SPAs with neighbour spring `kc` (N/m) and a seeded fabrication `spread`.
    pub(crate) fn ring(n: usize, kc: f64, spread: f64) -> RingModel {
        let mut params = RingParams::paper(n)
            .unwrap()
            .with_spread(spread, 3)
            .unwrap();
        params.coupling_stiffness_n_per_m = kc;
        RingModel::new(params).unwrap()
    }
}

#[cfg(test)]
mod tests {
    use super::test_rings::ring as coupled;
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
        for model in [paper(), coupled(5, 50.0, 0.0), coupled(7, 120.0, 0.05)] {
            let n = model.n_spas();
            let p = DVector::from_fn(n, |i, _| -50e3 + 30e3 * i as f64);
            let q = model.static_displacement_m(&p).unwrap();
            let back = model.hold_pressure_pa(&q);
            assert!((back - p).norm() < 1e-6, "{:?}", model.structure());
        }
    }

    #[test]
    fn the_ring_solve_matches_a_dense_cholesky() {
        for (n, kc) in [(2, 80.0), (3, 10.0), (8, 300.0), (33, 1e4)] {
            let model = coupled(n, kc, 0.1);
            let ss = model.state_space();
            // K from the dense A: the lower-left block is −M⁻¹K.
            let k_dense = DMatrix::from_fn(n, n, |i, j| -ss.a[(n + i, j)] * model.spa(i).mass_kg);
            let f = DVector::from_fn(n, |i, _| 1.0 + (i as f64).sin());
            let dense = k_dense.cholesky().unwrap().solve(&f);
            let own: Vec<f64> = (0..n).map(|i| model.spa(i).stiffness_n_per_m).collect();
            let fast = solve_ring_stiffness(&own, kc, f.as_slice());
            let error = (DVector::from_vec(fast) - &dense).norm() / dense.norm();
            assert!(error < 1e-12, "n = {n}: {error:e}");
        }
    }

    #[test]
    fn the_derivative_is_the_dense_model() {
        for model in [
            paper(),
            coupled(2, 40.0, 0.1),
            coupled(6, 90.0, 0.0),
            coupled(9, 70.0, 0.2),
        ] {
            let n = model.n_spas();
            let x = DVector::from_fn(2 * n, |i, _| 1e-3 * ((i * 7 % 5) as f64 - 2.0));
            let p = DVector::from_fn(n, |i, _| 1e4 * (i as f64 - 1.5));
            let ss = model.state_space();
            let dense = &ss.a * &x + &ss.b * &p + model.drift();
            let fast = model.derivative(&x, &p);
            assert!((fast - &dense).norm() <= 1e-12 * dense.norm(), "n = {n}");
        }
    }

    #[test]
    fn structured_eigenvalues_are_the_dense_ones() {
        for model in [
            RingModel::new(RingParams::paper(4).unwrap().with_spread(0.1, 1).unwrap()).unwrap(),
            coupled(6, 500.0, 0.0),
            coupled(2, 500.0, 0.0),
        ] {
            let mut fast: Vec<Complex64> = model.stiffest_eigenvalues().unwrap();
            let mut dense = crate::linalg::eigenvalues(&model.state_space().a).unwrap();
            let key = |z: &Complex64| (z.re, z.im);
            fast.sort_by(|a, b| key(a).partial_cmp(&key(b)).unwrap());
            dense.sort_by(|a, b| key(a).partial_cmp(&key(b)).unwrap());
            assert_eq!(fast.len(), dense.len());
            for (f, d) in fast.iter().zip(&dense) {
                assert!((f - d).norm() <= 1e-8 * d.norm().max(1.0), "{f} vs {d}");
            }
        }
    }

    #[test]
    fn structure_is_recognised() {
        assert_eq!(
            paper().structure(),
            PlantStructure::Decoupled { identical: true }
        );
        assert_eq!(
            coupled(5, 1.0, 0.0).structure(),
            PlantStructure::CirculantRing
        );
        assert_eq!(coupled(5, 1.0, 0.1).structure(), PlantStructure::Dense);
        assert_eq!(
            coupled(5, 0.0, 0.1).structure(),
            PlantStructure::Decoupled { identical: false }
        );
    }

    #[test]
    fn equilibrium_has_zero_derivative() {
        let model = coupled(5, 50.0, 0.0);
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
        // A stiffer spring moves the slow pole out (and the fast one in, a little).
        let linear = paper();
        let slowest = |m: &RingModel| {
            m.stiffest_eigenvalues()
                .unwrap()
                .iter()
                .map(|l| l.norm())
                .fold(f64::INFINITY, f64::min)
        };
        assert!(slowest(&model) > slowest(&linear));
        // The linear model is unchanged by the hook.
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
