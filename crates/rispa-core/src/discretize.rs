//! The exact zero-order-hold discretisation of the linear ring, in its structure.
//!
//! Under a sampled controller the pressure is held for one period $h$, so the
//! linear plant $\dot x = Ax + Bu + w$ advances exactly as
//! $$x_{k+1} = A_d x_k + B_d u_k + w_d,\qquad
//! \exp\!\left(\begin{bmatrix}A & B & w\\ 0 & 0 & 0\\ 0 & 0 & 0\end{bmatrix} h\right)
//! = \begin{bmatrix}A_d & B_d & w_d\\ 0 & I & 0\\ 0 & 0 & 1\end{bmatrix}.$$
//! There is no sub-step and no stability limit. [`ExactPlant`] computes the
//! exponential once per distinct block and period, and steps in the model's
//! structure:
//! - decoupled SPAs: one 2-state block per distinct SPA (one in all for
//!   identical SPAs), O(n) per step;
//! - a circulant ring: one real 2-state block per DFT frequency, applied
//!   with FFTs, O(n log n) per step;
//! - otherwise one dense block (O(n²) per step, for at most
//!   [`crate::model::DENSE_MAX_SPAS`] SPAs).
//!
//! Each exponential is checked: nalgebra's scaling-and-squaring Padé
//! exponential of the block is compared with the square of the exponential
//! of half the block, and a disagreement beyond [`EXPM_TOLERANCE`] is an error.

use std::collections::HashMap;
use std::sync::Arc;

use nalgebra::{DMatrix, DVector};
use rustfft::Fft;

use crate::control::{dft, fft_pair, idft_real, Gain};
use crate::error::{ensure_finite, Error, Result};
use crate::model::{laplacian_eigenvalues, PlantStructure, RingModel};

/// Largest relative disagreement allowed between $e^{M}$ and $(e^{M/2})^2$.
pub const EXPM_TOLERANCE: f64 = 1e-9;

/// The discretised block of one SPA or one frequency: state [q, q̇].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ZohBlock {
    /// $A_d$ (row-major).
    pub ad: [[f64; 2]; 2],
    /// $B_d$ (m/Pa, m/(s·Pa)).
    pub bd: [f64; 2],
    /// $w_d$ (m, m/s).
    pub wd: [f64; 2],
}

/// The exponential of the augmented matrix `m`, checked against the square of
/// the exponential of `m/2`.
///
/// # Errors
/// [`Error::NotFinite`] for a non-finite result, [`Error::ResidualTooLarge`]
/// when the two exponentials disagree.
pub fn checked_exp(m: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    let full = m.exp();
    if let Some(bad) = full.iter().find(|v| !v.is_finite()) {
        return Err(Error::NotFinite {
            what: "matrix exponential".into(),
            value: *bad,
        });
    }
    let half = (m * 0.5).exp();
    compare_exponentials(&full, &(&half * &half))?;
    Ok(full)
}

/// Refuses an exponential `full` that differs from `squared` (the square of
/// the half-step exponential) by more than [`EXPM_TOLERANCE`] relative to its
/// Frobenius norm.
fn compare_exponentials(full: &DMatrix<f64>, squared: &DMatrix<f64>) -> Result<()> {
    let scale = full.norm().max(f64::MIN_POSITIVE);
    let disagreement = (squared - full).norm() / scale;
    if disagreement.is_nan() || disagreement > EXPM_TOLERANCE {
        return Err(Error::ResidualTooLarge {
            what: "zero-order-hold matrix exponential".into(),
            residual: disagreement,
            tolerance: EXPM_TOLERANCE,
        });
    }
    Ok(())
}

/// The ZOH block of $\ddot q = -k\,q - c\,\dot q + g\,p + f$ over `period_secs`
/// (k, c, g per unit mass; `drift` f in m/s²).
fn oscillator_block(
    stiffness_per_s2: f64,
    damping_per_s: f64,
    input: f64,
    drift: f64,
    period_secs: f64,
) -> Result<ZohBlock> {
    let h = period_secs;
    #[rustfmt::skip]
    let m = DMatrix::from_row_slice(4, 4, &[
        0.0, h, 0.0, 0.0,
        -stiffness_per_s2 * h, -damping_per_s * h, input * h, drift * h,
        0.0, 0.0, 0.0, 0.0,
        0.0, 0.0, 0.0, 0.0,
    ]);
    let e = checked_exp(&m)?;
    Ok(ZohBlock {
        ad: [[e[(0, 0)], e[(0, 1)]], [e[(1, 0)], e[(1, 1)]]],
        bd: [e[(0, 2)], e[(1, 2)]],
        wd: [e[(0, 3)], e[(1, 3)]],
    })
}

/// The linear plant, discretised exactly for one period.
#[derive(Clone)]
pub struct ExactPlant {
    period_secs: f64,
    kind: Kind,
}

#[derive(Clone)]
enum Kind {
    PerSpa {
        blocks: Vec<ZohBlock>,
        index: Vec<usize>,
    },
    Circulant {
        /// Per frequency; `wd` of frequency 0 is the per-SPA drift term.
        spectrum: Vec<ZohBlock>,
        /// Distinct exponentials computed (frequencies j and n − j share one).
        distinct: usize,
        drift: [f64; 2],
        fft: Arc<dyn Fft<f64>>,
        ifft: Arc<dyn Fft<f64>>,
    },
    Dense {
        ad: DMatrix<f64>,
        bd: DMatrix<f64>,
        wd: DVector<f64>,
    },
}

/// `[stiffness/m, damping/m, area/m, drift]` of SPA `i` with
/// `extra_stiffness_n_per_m` added to its stiffness: the numbers of its
/// [`oscillator_block`].
fn per_mass(model: &RingModel, i: usize, extra_stiffness_n_per_m: f64) -> [f64; 4] {
    let spa = model.spa(i);
    [
        (spa.stiffness_n_per_m + extra_stiffness_n_per_m) / spa.mass_kg,
        spa.damping_n_s_per_m / spa.mass_kg,
        spa.area_m2 / spa.mass_kg,
        spa.stiffness_n_per_m * spa.rest_displacement_m / spa.mass_kg,
    ]
}

/// A decoupled ring's plant: a block per distinct SPA.
///
/// # Errors
/// The exponential's checks, for the first SPA that fails.
fn per_spa_kind(model: &RingModel, period_secs: f64) -> Result<Kind> {
    let n = model.n_spas();
    let mut seen: HashMap<[u64; 4], usize> = HashMap::new();
    let mut blocks = Vec::new();
    let mut index = Vec::with_capacity(n);
    for i in 0..n {
        let v = per_mass(model, i, 0.0);
        let key = v.map(f64::to_bits);
        let b = match seen.get(&key) {
            Some(&b) => b,
            None => {
                blocks.push(oscillator_block(v[0], v[1], v[2], v[3], period_secs)?);
                seen.insert(key, blocks.len() - 1);
                blocks.len() - 1
            }
        };
        index.push(b);
    }
    Ok(Kind::PerSpa { blocks, index })
}

/// A circulant ring's plant: a block per distinct Laplacian eigenvalue, the
/// drift at frequency 0.
///
/// # Errors
/// The exponential's checks, for the first frequency that fails.
fn circulant_kind(model: &RingModel, period_secs: f64) -> Result<Kind> {
    let n = model.n_spas();
    let kc = model.coupling_stiffness_n_per_m();
    let mut seen: HashMap<u64, ZohBlock> = HashMap::new();
    let mut spectrum = Vec::with_capacity(n);
    for mu in laplacian_eigenvalues(n) {
        let v = per_mass(model, 0, kc * mu);
        let block = match seen.get(&mu.to_bits()) {
            Some(block) => *block,
            None => {
                let block = oscillator_block(v[0], v[1], v[2], 0.0, period_secs)?;
                seen.insert(mu.to_bits(), block);
                block
            }
        };
        spectrum.push(block);
    }
    // The drift is the same on every SPA: it lives at frequency 0.
    let v = per_mass(model, 0, 0.0);
    let zero = oscillator_block(v[0], v[1], v[2], v[3], period_secs)?;
    let (fft, ifft) = fft_pair(n);
    Ok(Kind::Circulant {
        distinct: seen.len(),
        spectrum,
        drift: zero.wd,
        fft,
        ifft,
    })
}

/// A coupled ring of differing SPAs: one exponential of the whole state space.
///
/// # Errors
/// [`Error::InvalidParameter`] for more than [`crate::model::DENSE_MAX_SPAS`]
/// SPAs, and the exponential's checks.
fn dense_kind(model: &RingModel, period_secs: f64) -> Result<Kind> {
    let n = model.n_spas();
    crate::model::check_dense_size(n)?;
    let ss = model.state_space();
    let mut m = DMatrix::zeros(3 * n + 1, 3 * n + 1);
    m.view_mut((0, 0), (2 * n, 2 * n))
        .copy_from(&(&ss.a * period_secs));
    m.view_mut((0, 2 * n), (2 * n, n))
        .copy_from(&(&ss.b * period_secs));
    m.view_mut((0, 3 * n), (2 * n, 1))
        .copy_from(&(model.drift() * period_secs));
    let e = checked_exp(&m)?;
    Ok(Kind::Dense {
        ad: e.view((0, 0), (2 * n, 2 * n)).into_owned(),
        bd: e.view((0, 2 * n), (2 * n, n)).into_owned(),
        wd: e.view((0, 3 * n), (2 * n, 1)).column(0).into_owned(),
    })
}

impl std::fmt::Debug for ExactPlant {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ExactPlant")
            .field("period_secs", &self.period_secs)
            .field("blocks", &self.block_count())
            .finish()
    }
}

impl ExactPlant {
    /// Discretises the linear model of `model` for `period_secs`.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for a non-positive period or a model with a
    /// calibrated (nonlinear) static map, and the exponential's checks.
    pub fn new(model: &RingModel, period_secs: f64) -> Result<Self> {
        ensure_finite("period_secs", period_secs)?;
        if period_secs <= 0.0 {
            return Err(Error::invalid(
                "period_secs",
                period_secs,
                "a positive period (s)",
            ));
        }
        if !model.is_linear() {
            return Err(Error::invalid(
                "integrator",
                0.0,
                "rk4 for a model with a calibrated static map: the exact discretisation needs the linear model",
            ));
        }
        let kind = match model.structure() {
            PlantStructure::Decoupled { .. } => per_spa_kind(model, period_secs)?,
            PlantStructure::CirculantRing => circulant_kind(model, period_secs)?,
            PlantStructure::Dense => dense_kind(model, period_secs)?,
        };
        Ok(ExactPlant { period_secs, kind })
    }

    /// The period it was discretised for (s).
    pub fn period_secs(&self) -> f64 {
        self.period_secs
    }

    /// How many distinct exponentials were computed.
    pub fn block_count(&self) -> usize {
        match &self.kind {
            Kind::PerSpa { blocks, .. } => blocks.len(),
            Kind::Circulant { distinct, .. } => *distinct,
            Kind::Dense { .. } => 1,
        }
    }

    /// $x \leftarrow A_d x + B_d u + w_d$: one period with the pressures `u` held.
    pub fn step(&self, x: &mut DVector<f64>, pressure_pa: &DVector<f64>) {
        let n = pressure_pa.len();
        match &self.kind {
            Kind::PerSpa { blocks, index } => {
                for i in 0..n {
                    let b = &blocks[index[i]];
                    let (q, v, u) = (x[i], x[n + i], pressure_pa[i]);
                    x[i] = b.ad[0][0] * q + b.ad[0][1] * v + b.bd[0] * u + b.wd[0];
                    x[n + i] = b.ad[1][0] * q + b.ad[1][1] * v + b.bd[1] * u + b.wd[1];
                }
            }
            Kind::Circulant {
                spectrum,
                drift,
                fft,
                ifft,
                ..
            } => {
                let q = dft(fft, &x.as_slice()[..n]);
                let v = dft(fft, &x.as_slice()[n..]);
                let u = dft(fft, pressure_pa.as_slice());
                let mut next_q = Vec::with_capacity(n);
                let mut next_v = Vec::with_capacity(n);
                for (j, b) in spectrum.iter().enumerate() {
                    next_q.push(q[j] * b.ad[0][0] + v[j] * b.ad[0][1] + u[j] * b.bd[0]);
                    next_v.push(q[j] * b.ad[1][0] + v[j] * b.ad[1][1] + u[j] * b.bd[1]);
                }
                let next_q = idft_real(ifft, next_q);
                let next_v = idft_real(ifft, next_v);
                for i in 0..n {
                    x[i] = next_q[i] + drift[0];
                    x[n + i] = next_v[i] + drift[1];
                }
            }
            Kind::Dense { ad, bd, wd } => {
                let next = ad * &*x + bd * pressure_pa + wd;
                x.copy_from(&next);
            }
        }
    }

    /// Spectral radius of the sampled closed loop $A_d - B_d K$ (< 1: stable),
    /// block by block.
    ///
    /// # Errors
    /// [`Error::NoConvergence`] if a dense eigenvalue iteration fails;
    /// [`Error::DimensionMismatch`] if the gain is for another ring.
    pub fn closed_loop_spectral_radius(&self, gain: &Gain) -> Result<f64> {
        let radius_2x2 = |b: &ZohBlock, g: [f64; 2]| -> f64 {
            let m = [
                [b.ad[0][0] - b.bd[0] * g[0], b.ad[0][1] - b.bd[0] * g[1]],
                [b.ad[1][0] - b.bd[1] * g[0], b.ad[1][1] - b.bd[1] * g[1]],
            ];
            let trace = m[0][0] + m[1][1];
            let det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
            let disc = 0.25 * trace * trace - det;
            if disc >= 0.0 {
                let root = disc.sqrt();
                (0.5 * trace).abs() + root
            } else {
                det.max(0.0).sqrt()
            }
        };
        match (&self.kind, gain) {
            (Kind::PerSpa { blocks, index }, Gain::PerSpa { .. }) => {
                let mut seen: HashMap<(usize, [u64; 2]), f64> = HashMap::new();
                let mut radius = 0.0_f64;
                for (i, &b) in index.iter().enumerate() {
                    let g = gain.own(i);
                    let r = *seen
                        .entry((b, g.map(f64::to_bits)))
                        .or_insert_with(|| radius_2x2(&blocks[b], g));
                    radius = radius.max(r);
                }
                Ok(radius)
            }
            (Kind::Circulant { spectrum, .. }, Gain::Circulant(c)) => Ok(spectrum
                .iter()
                .zip(&c.spectrum)
                .map(|(b, g)| radius_2x2(b, *g))
                .fold(0.0, f64::max)),
            (Kind::Dense { ad, bd, .. }, gain) => {
                let k = gain.to_dense();
                if k.ncols() != ad.ncols() {
                    return Err(Error::dimension("gain columns", ad.ncols(), k.ncols()));
                }
                let closed = ad - bd * k;
                Ok(crate::linalg::eigenvalues(&closed)?
                    .iter()
                    .map(|l| l.norm())
                    .fold(0.0, f64::max))
            }
            _ => Err(Error::dimension(
                "gain structure",
                "the plant's structure",
                "another structure",
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::LqrDesign;
    use crate::model::test_rings::ring as model;
    use crate::model::DENSE_MAX_SPAS;

    /// The structured step equals the dense ZOH of the whole ring.
    #[test]
    fn structured_steps_match_the_dense_exponential() {
        for (n, kc, spread) in [
            (5, 0.0, 0.0),
            (6, 0.0, 0.1),
            (7, 200.0, 0.0),
            (2, 50.0, 0.0),
            (4, 80.0, 0.1),
        ] {
            let model = model(n, kc, spread);
            let h = 0.05;
            let fast = ExactPlant::new(&model, h).unwrap();
            let ss = model.state_space();
            let mut b_aug = DMatrix::zeros(2 * n, n + 1);
            b_aug.view_mut((0, 0), (2 * n, n)).copy_from(&ss.b);
            b_aug.set_column(n, model.drift());
            let (ad, bd) = crate::integrate::zoh(&ss.a, &b_aug, h).unwrap();
            let mut x = DVector::from_fn(2 * n, |i, _| 1e-3 * ((i % 3) as f64) + 2e-3);
            let mut y = x.clone();
            for k in 0..40 {
                let u = DVector::from_fn(n, |i, _| 2e4 * ((i + k) as f64).sin());
                fast.step(&mut x, &u);
                let mut ua = DVector::from_element(n + 1, 1.0);
                ua.rows_mut(0, n).copy_from(&u);
                y = &ad * &y + &bd * ua;
                let error = (&x - &y).norm() / y.norm();
                assert!(error < 1e-11, "n = {n}, kc = {kc}, step {k}: {error:e}");
            }
        }
    }

    #[test]
    fn the_sampled_loop_radius_matches_the_dense_one() {
        for (n, kc, spread) in [
            (5, 0.0, 0.0),
            (6, 0.0, 0.1),
            (7, 200.0, 0.0),
            (4, 80.0, 0.1),
        ] {
            let model = model(n, kc, spread);
            let design = LqrDesign::new(&model).unwrap();
            let plant = ExactPlant::new(&model, 0.05).unwrap();
            let fast = plant.closed_loop_spectral_radius(&design.gain).unwrap();
            let dense = dense_radius(&model, &design.gain, 0.05);
            assert!((fast - dense).abs() < 1e-9, "{fast} vs {dense}");
            assert!(fast < 1.0);
        }
    }

    #[test]
    fn identical_spas_need_one_exponential() {
        let plant = ExactPlant::new(&model(10_000, 0.0, 0.0), 0.05).unwrap();
        assert_eq!(plant.block_count(), 1);
    }

    #[test]
    fn a_calibrated_model_is_refused() {
        use crate::static_map::{PiecewiseMap, StaticMap};
        let map = PiecewiseMap::new(vec![-80e3, 140e3], vec![0.1, 1.0]).unwrap();
        let model = model(2, 0.0, 0.0)
            .with_static_map(StaticMap::Calibrated { maps: vec![map; 2] })
            .unwrap();
        let err = ExactPlant::new(&model, 0.05).unwrap_err().to_string();
        assert!(err.contains("rk4"), "{err}");
    }

    #[test]
    fn the_exponential_check_catches_a_wrong_result() {
        // A scalar decay: exact, so it passes; a non-finite block is refused.
        let m = DMatrix::from_element(1, 1, -3.0);
        let e = checked_exp(&m).unwrap();
        assert!((e[(0, 0)] - (-3.0f64).exp()).abs() < 1e-15);
        let bad = DMatrix::from_element(1, 1, f64::NAN);
        assert!(checked_exp(&bad).is_err());
    }

    /// The spectral radius of $A_d - B_d K$ from nalgebra's eigenvalues.
    fn dense_radius(model: &RingModel, gain: &Gain, h: f64) -> f64 {
        let ss = model.state_space();
        let (ad, bd) = crate::integrate::zoh(&ss.a, &ss.b, h).unwrap();
        crate::linalg::eigenvalues(&(ad - bd * gain.to_dense()))
            .unwrap()
            .iter()
            .map(|l| l.norm())
            .fold(0.0, f64::max)
    }

    /// A grid of hand-made per-SPA gains, from unstable to far beyond the
    /// LQR gain, puts the 2 × 2 blocks' eigenvalues on both sides of the
    /// discriminant (complex pairs and real pairs), inside and outside the
    /// unit circle, and with traces of both signs.
    #[test]
    fn the_block_radius_is_right_for_real_and_complex_eigenvalues() {
        let model = model(6, 0.0, 0.1);
        let h = 0.05;
        let plant = ExactPlant::new(&model, h).unwrap();
        let ss = model.state_space();
        let (ad, bd) = crate::integrate::zoh(&ss.a, &ss.b, h).unwrap();
        let (mut complex, mut real, mut outside, mut inside, mut negative_trace) = (0, 0, 0, 0, 0);
        for kq in [-3e7, 0.0, 1.8e6, 1e7, 4e8, 2e9] {
            for kv in [-1e7, -1e5, 0.0, 53.0, 1e5, 1e7] {
                let gain = Gain::PerSpa {
                    blocks: vec![[kq, kv]],
                    index: vec![0; 6],
                };
                let closed = &ad - &bd * gain.to_dense();
                let eigenvalues = crate::linalg::eigenvalues(&closed).unwrap();
                let dense = eigenvalues.iter().map(|l| l.norm()).fold(0.0, f64::max);
                let fast = plant.closed_loop_spectral_radius(&gain).unwrap();
                assert!(
                    (fast - dense).abs() <= 1e-9 * dense.max(1.0),
                    "k = [{kq:e}, {kv:e}]: {fast} vs {dense}"
                );
                if eigenvalues.iter().any(|l| l.im.abs() > 1e-9 * l.norm()) {
                    complex += 1;
                } else {
                    real += 1;
                }
                if dense > 1.0 {
                    outside += 1
                } else {
                    inside += 1
                }
                if closed.trace() < 0.0 {
                    negative_trace += 1;
                }
            }
        }
        assert!(
            complex > 0 && real > 0 && outside > 0 && inside > 0 && negative_trace > 0,
            "complex {complex}, real {real}, outside {outside}, inside {inside}, \
             negative trace {negative_trace}"
        );
    }

    #[test]
    fn a_gain_for_another_ring_is_refused() {
        let decoupled = model(5, 0.0, 0.0);
        let circulant = model(5, 200.0, 0.0);
        let dense = model(4, 80.0, 0.1);
        let circulant_gain = LqrDesign::new(&circulant).unwrap().gain;
        let decoupled_gain = LqrDesign::new(&decoupled).unwrap().gain;
        for (plant, gain) in [
            (&decoupled, &circulant_gain),
            (&circulant, &decoupled_gain),
            (&dense, &decoupled_gain),
        ] {
            let err = ExactPlant::new(plant, 0.05)
                .unwrap()
                .closed_loop_spectral_radius(gain)
                .unwrap_err();
            assert!(matches!(err, Error::DimensionMismatch { .. }), "{err}");
        }
    }

    #[test]
    fn one_exponential_per_distinct_block() {
        let h = 0.05;
        // Decoupled SPAs that differ: one block per distinct parameter set.
        let spread = model(6, 0.0, 0.1);
        let distinct: std::collections::HashSet<[u64; 5]> = (0..6)
            .map(|i| {
                let s = spread.spa(i);
                [
                    s.mass_kg,
                    s.damping_n_s_per_m,
                    s.stiffness_n_per_m,
                    s.area_m2,
                    s.rest_displacement_m,
                ]
                .map(f64::to_bits)
            })
            .collect();
        assert!(distinct.len() > 1);
        let plant = ExactPlant::new(&spread, h).unwrap();
        assert_eq!(plant.block_count(), distinct.len());
        assert_eq!(plant.period_secs(), h);
        // A circulant ring of n SPAs has ⌊n/2⌋ + 1 distinct Laplacian eigenvalues.
        for (n, distinct) in [(7, 4), (8, 5)] {
            let plant = ExactPlant::new(&model(n, 200.0, 0.0), h).unwrap();
            assert_eq!(plant.block_count(), distinct, "n = {n}");
        }
        let dense = ExactPlant::new(&model(4, 80.0, 0.1), h).unwrap();
        assert_eq!(dense.block_count(), 1);
        let shown = format!("{dense:?}");
        assert!(
            shown.contains("period_secs: 0.05") && shown.contains("blocks: 1"),
            "{shown}"
        );
    }

    #[test]
    fn a_period_must_be_positive_and_finite() {
        let ring = model(3, 0.0, 0.0);
        for period_secs in [0.0, -0.05, f64::NAN, f64::INFINITY] {
            let err = ExactPlant::new(&ring, period_secs).unwrap_err().to_string();
            assert!(err.contains("period_secs"), "{period_secs}: {err}");
        }
    }

    #[test]
    fn too_many_differing_coupled_spas_are_refused() {
        let ring = model(DENSE_MAX_SPAS + 1, 80.0, 0.1);
        assert!(matches!(ring.structure(), PlantStructure::Dense));
        let err = ExactPlant::new(&ring, 0.05).unwrap_err().to_string();
        assert!(
            err.contains(&format!("at most {DENSE_MAX_SPAS} SPAs")),
            "{err}"
        );
    }

    /// The comparison of $e^M$ with $(e^{M/2})^2$ refuses a relative
    /// disagreement beyond the tolerance, whatever the scale of the matrix,
    /// and a NaN.
    #[test]
    fn exponentials_that_disagree_are_refused() {
        for scale in [1e-3, 1.0, 1e6] {
            let full = DMatrix::from_row_slice(2, 2, &[1.0, 0.5, 0.0, 2.0]) * scale;
            let norm = full.norm();
            let off_by = |relative: f64| {
                let mut squared = full.clone();
                squared[(0, 1)] += relative * norm;
                compare_exponentials(&full, &squared)
            };
            assert!(off_by(0.0).is_ok());
            assert!(off_by(0.5 * EXPM_TOLERANCE).is_ok(), "scale {scale}");
            let err = off_by(2.0 * EXPM_TOLERANCE).unwrap_err();
            assert!(
                matches!(err, Error::ResidualTooLarge { .. }),
                "scale {scale}: {err}"
            );
        }
        // A disagreement of exactly the tolerance is not beyond it: 1/10⁹ rounds
        // to the same double as the constant.
        let full = DMatrix::from_element(1, 1, 1e9);
        let squared = DMatrix::from_element(1, 1, 1e9 + 1.0);
        assert!(compare_exponentials(&full, &squared).is_ok());
        let full = DMatrix::identity(2, 2);
        let mut squared = full.clone();
        squared[(1, 1)] = f64::NAN;
        assert!(compare_exponentials(&full, &squared).is_err());
        // And the check itself sees the half-step square of a real block.
        let m = DMatrix::from_row_slice(2, 2, &[0.0, 0.05, -40.0, -0.6]);
        let e = checked_exp(&m).unwrap();
        let half = (&m * 0.5).exp();
        assert!((&half * &half - &e).norm() <= EXPM_TOLERANCE * e.norm());
    }
}
