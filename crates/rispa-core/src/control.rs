//! LQR design for a ring and the set-point controller with its pressure clamp.
//!
//! The control law is $u = u_{ff}(x_d) - K(x - x_d)$, where $K$ is the LQR
//! gain of the linear model and $u_{ff}$ the pressure that produces the
//! reference motion (for a set-point: the pressure that holds it at rest).
//! The result is clamped to the valve range and every clamp is reported
//! ([`ClampTracker`]).
//!
//! # Structure
//! The Bryson weights are the same for every SPA, so the LQR inherits the
//! plant's structure ([`PlantStructure`]):
//! - decoupled SPAs give one 2-state CARE per distinct SPA and a gain that
//!   acts on each SPA alone ([`Gain::PerSpa`]);
//! - a coupled ring of identical SPAs is block-circulant: its Laplacian is
//!   real and symmetric, so the DFT splits the CARE into one real 2-state
//!   CARE per frequency $j$ with the spring $k + k_c\mu_j$
//!   ($\mu_j = 2 - 2\cos(2\pi j/n)$), and the gain is a real symmetric
//!   circulant applied by FFT ([`Gain::Circulant`]);
//! - anything else is solved densely ([`Gain::Dense`]), up to
//!   [`crate::model::DENSE_MAX_SPAS`] SPAs.
//!
//! Every block solve is [`riccati::care`], which checks its residual and the
//! closed loop; the design reports the worst block's relative residual.

use std::collections::HashMap;
use std::sync::Arc;

use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;
use rustfft::{Fft, FftPlanner};
use serde::Serialize;

use crate::error::Result;
use crate::model::{laplacian_eigenvalues, PlantStructure, RingModel};
use crate::params::{LqrWeights, SpaParams};
use crate::riccati;
use crate::units::pa_to_kpa;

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

/// A 1×2 gain on one SPA's (or one frequency's) position and velocity
/// error: (Pa/m, Pa·s/m).
pub type BlockGain = [f64; 2];

/// The LQR gain K ($u = -Kx$), kept in the structure the design found.
#[derive(Debug, Clone, PartialEq)]
pub enum Gain {
    /// SPA i's command depends on its own state only:
    /// $u_i = -(k_q e_{q,i} + k_v e_{v,i})$ with `blocks[index[i]]`.
    PerSpa {
        blocks: Vec<BlockGain>,
        index: Vec<usize>,
    },
    /// A real symmetric block-circulant gain:
    /// $u_i = -\sum_d (k_{q,d}\,e_{q,(i+d)\bmod n} + k_{v,d}\,e_{v,(i+d)\bmod n})$.
    Circulant(CirculantGain),
    /// A dense n × 2n gain.
    Dense(DMatrix<f64>),
}

/// A block-circulant gain: its kernel and its spectrum, with an FFT to apply it.
#[derive(Clone)]
pub struct CirculantGain {
    /// Gain on position error at offset d (Pa/m), d = 0 … n−1.
    pub position_kernel: Vec<f64>,
    /// Gain on velocity error at offset d (Pa·s/m).
    pub velocity_kernel: Vec<f64>,
    /// The per-frequency gains (real, as the kernels are symmetric).
    pub spectrum: Vec<BlockGain>,
    fft: Arc<dyn Fft<f64>>,
    ifft: Arc<dyn Fft<f64>>,
}

impl std::fmt::Debug for CirculantGain {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CirculantGain")
            .field("position_kernel", &self.position_kernel)
            .field("velocity_kernel", &self.velocity_kernel)
            .finish()
    }
}

impl PartialEq for CirculantGain {
    fn eq(&self, other: &Self) -> bool {
        self.spectrum == other.spectrum
    }
}

/// An FFT pair of length `n`.
pub(crate) fn fft_pair(n: usize) -> (Arc<dyn Fft<f64>>, Arc<dyn Fft<f64>>) {
    let mut planner = FftPlanner::<f64>::new();
    (planner.plan_fft_forward(n), planner.plan_fft_inverse(n))
}

/// The DFT of a real vector.
pub(crate) fn dft(fft: &Arc<dyn Fft<f64>>, values: &[f64]) -> Vec<Complex64> {
    let mut buffer: Vec<Complex64> = values.iter().map(|&v| Complex64::new(v, 0.0)).collect();
    fft.process(&mut buffer);
    buffer
}

/// The real part of the inverse DFT (normalised by 1/n).
pub(crate) fn idft_real(ifft: &Arc<dyn Fft<f64>>, mut spectrum: Vec<Complex64>) -> Vec<f64> {
    let n = spectrum.len() as f64;
    ifft.process(&mut spectrum);
    spectrum.into_iter().map(|z| z.re / n).collect()
}

impl CirculantGain {
    /// The gain with per-frequency gains `spectrum`.
    pub(crate) fn new(spectrum: Vec<BlockGain>) -> Self {
        let n = spectrum.len();
        let (fft, ifft) = fft_pair(n);
        let kernel = |k: usize| {
            let values: Vec<Complex64> =
                spectrum.iter().map(|g| Complex64::new(g[k], 0.0)).collect();
            idft_real(&ifft, values)
        };
        CirculantGain {
            position_kernel: kernel(0),
            velocity_kernel: kernel(1),
            spectrum,
            fft,
            ifft,
        }
    }

    fn apply(&self, position_error: &[f64], velocity_error: &[f64]) -> Vec<f64> {
        let eq = dft(&self.fft, position_error);
        let ev = dft(&self.fft, velocity_error);
        let product: Vec<Complex64> = self
            .spectrum
            .iter()
            .zip(eq.iter().zip(&ev))
            .map(|(g, (q, v))| q * g[0] + v * g[1])
            .collect();
        idft_real(&self.ifft, product)
    }
}

impl Gain {
    /// Number of SPAs (rows of K).
    pub fn n_spas(&self) -> usize {
        match self {
            Gain::PerSpa { index, .. } => index.len(),
            Gain::Circulant(c) => c.spectrum.len(),
            Gain::Dense(k) => k.nrows(),
        }
    }

    /// $K e$ for the state error $e = x - x_d$ (length 2n), in O(n) (O(n log n)
    /// for a circulant ring, O(n²) dense).
    pub fn apply(&self, error: &DVector<f64>) -> DVector<f64> {
        let n = self.n_spas();
        match self {
            Gain::PerSpa { blocks, index } => DVector::from_iterator(
                n,
                (0..n).map(|i| {
                    let g = blocks[index[i]];
                    g[0] * error[i] + g[1] * error[n + i]
                }),
            ),
            Gain::Circulant(c) => {
                DVector::from_vec(c.apply(&error.as_slice()[..n], &error.as_slice()[n..]))
            }
            Gain::Dense(k) => k * error,
        }
    }

    /// The dense n × 2n matrix K (O(n²) memory).
    pub fn to_dense(&self) -> DMatrix<f64> {
        let n = self.n_spas();
        match self {
            Gain::PerSpa { blocks, index } => {
                let mut k = DMatrix::zeros(n, 2 * n);
                for i in 0..n {
                    let g = blocks[index[i]];
                    k[(i, i)] = g[0];
                    k[(i, n + i)] = g[1];
                }
                k
            }
            Gain::Circulant(c) => DMatrix::from_fn(n, 2 * n, |i, j| {
                let (kernel, column) = if j < n {
                    (&c.position_kernel, j)
                } else {
                    (&c.velocity_kernel, j - n)
                };
                kernel[(column + n - i) % n]
            }),
            Gain::Dense(k) => k.clone(),
        }
    }

    /// K row by row, for rings of up to `max_spas` SPAs (files and reports
    /// carry the dense gain only where it is small).
    pub fn dense_rows(&self, max_spas: usize) -> Option<Vec<Vec<f64>>> {
        (self.n_spas() <= max_spas).then(|| {
            self.to_dense()
                .row_iter()
                .map(|row| row.iter().copied().collect())
                .collect()
        })
    }

    /// SPA `i`'s gain on its own position (Pa/m) and velocity (Pa·s/m).
    pub fn own(&self, i: usize) -> BlockGain {
        let n = self.n_spas();
        match self {
            Gain::PerSpa { blocks, index } => blocks[index[i]],
            Gain::Circulant(c) => [c.position_kernel[0], c.velocity_kernel[0]],
            Gain::Dense(k) => [k[(i, i)], k[(i, n + i)]],
        }
    }

    /// A compact description for files: the per-SPA gains, the circulant
    /// kernels, or the dense rows.
    pub fn describe(&self) -> GainRecord {
        match self {
            Gain::PerSpa { blocks, index } => GainRecord::PerSpa {
                gains_per_spa: index.iter().map(|&b| blocks[b]).collect(),
            },
            Gain::Circulant(c) => GainRecord::Circulant {
                position_kernel_pa_per_m: c.position_kernel.clone(),
                velocity_kernel_pa_s_per_m: c.velocity_kernel.clone(),
            },
            Gain::Dense(k) => GainRecord::Dense {
                rows: k
                    .row_iter()
                    .map(|row| row.iter().copied().collect())
                    .collect(),
            },
        }
    }
}

/// How a gain is written to a file (see [`Gain::describe`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "structure", rename_all = "snake_case")]
pub enum GainRecord {
    /// `[k_q (Pa/m), k_v (Pa·s/m)]` per SPA.
    PerSpa { gains_per_spa: Vec<BlockGain> },
    /// The first row of each circulant block of K.
    Circulant {
        position_kernel_pa_per_m: Vec<f64>,
        velocity_kernel_pa_s_per_m: Vec<f64>,
    },
    /// K, row by row (Pa/m in the first n columns, Pa·s/m in the rest).
    Dense { rows: Vec<Vec<f64>> },
}

/// How the LQR was solved.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum DesignMethod {
    /// One 2-state CARE per distinct SPA.
    PerSpa,
    /// One 2-state CARE per distinct frequency of the circulant ring.
    PerFrequency,
    /// One dense 2n-state CARE.
    Dense,
}

/// The stabilizing CARE solution of one block (an SPA or a frequency).
#[derive(Debug, Clone)]
pub struct BlockSolution {
    /// X of the block (2 × 2).
    pub x: DMatrix<f64>,
    /// Closed-loop eigenvalues of the block (1/s).
    pub poles: Vec<Complex64>,
    /// The block's relative CARE residual.
    pub relative_residual: f64,
}

/// Most SPAs for which reports and files carry the dense gain (64² entries).
pub const DENSE_GAIN_MAX_SPAS: usize = 64;

/// An LQR design: the weights, the structured gain and its checks.
#[derive(Debug, Clone)]
pub struct LqrDesign {
    /// The Bryson scales the weights come from.
    pub weights: LqrWeights,
    /// State weight of one SPA: diag(1/q_s², 1/v_s²) (1/m², s²/m²).
    pub q_block: [f64; 2],
    /// Input weight of one SPA: 1/p_s² (1/Pa²).
    pub r_block: f64,
    /// The gain.
    pub gain: Gain,
    /// How it was solved.
    pub method: DesignMethod,
    /// Eigenvalues of $A - BK$, all 2n of them (1/s).
    pub closed_loop_poles: Vec<Complex64>,
    /// The largest relative CARE residual over the blocks solved.
    pub relative_residual: f64,
    /// The distinct blocks' solutions, and which block each SPA (or
    /// frequency) uses; the dense solution is one block.
    pub blocks: Vec<BlockSolution>,
    /// For each SPA (per SPA) or frequency (per frequency), its block.
    pub block_index: Vec<usize>,
    /// The dense X (dense design only).
    x_dense: Option<DMatrix<f64>>,
}

/// Solves the 2-state CARE of one oscillator block.
fn block_care(
    stiffness_per_s2: f64,
    damping_per_s: f64,
    input_per_pa_s2: f64,
    q_block: [f64; 2],
    r_block: f64,
) -> Result<(BlockGain, BlockSolution)> {
    let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -stiffness_per_s2, -damping_per_s]);
    let b = DMatrix::from_row_slice(2, 1, &[0.0, input_per_pa_s2]);
    let q = DMatrix::from_diagonal(&DVector::from_row_slice(&q_block));
    let r = DMatrix::from_element(1, 1, r_block);
    let solution = riccati::care(&a, &b, &q, &r, None)?;
    let gain = [solution.gain[(0, 0)], solution.gain[(0, 1)]];
    Ok((
        gain,
        BlockSolution {
            x: solution.x,
            poles: solution.closed_loop_eigenvalues,
            relative_residual: solution.relative_residual,
        },
    ))
}

/// The bit pattern of a block's numbers, to find identical blocks.
fn key(values: [f64; 3]) -> [u64; 3] {
    values.map(f64::to_bits)
}

/// `[stiffness/m (1/s²), damping/m (1/s), area/m (m²/kg)]` of SPA `spa`'s
/// uncoupled oscillator block.
pub(crate) fn spa_block_values(spa: &SpaParams) -> [f64; 3] {
    [
        spa.stiffness_n_per_m / spa.mass_kg,
        spa.damping_n_s_per_m / spa.mass_kg,
        spa.area_m2 / spa.mass_kg,
    ]
}

/// The block values of a ring of SPAs like SPA 0 at the Laplacian eigenvalue
/// `mu`: the coupling adds `mu` times its stiffness.
pub(crate) fn frequency_block_values(model: &RingModel, mu: f64) -> [f64; 3] {
    let spa = model.spa(0);
    let kc = model.coupling_stiffness_n_per_m();
    [
        (spa.stiffness_n_per_m + kc * mu) / spa.mass_kg,
        spa.damping_n_s_per_m / spa.mass_kg,
        spa.area_m2 / spa.mass_kg,
    ]
}

/// A design's gain and solutions before its poles and residual are gathered.
struct Solved {
    gain: Gain,
    method: DesignMethod,
    blocks: Vec<BlockSolution>,
    block_index: Vec<usize>,
    x_dense: Option<DMatrix<f64>>,
}

/// Solves each distinct oscillator block once, in the order first met.
struct BlockSolver {
    q_block: [f64; 2],
    r_block: f64,
    blocks: Vec<BlockSolution>,
    gains: Vec<BlockGain>,
    seen: HashMap<[u64; 3], usize>,
}

impl BlockSolver {
    /// A solver with no blocks yet, for the block weights `q_block`, `r_block`.
    fn new(q_block: [f64; 2], r_block: f64) -> Self {
        BlockSolver {
            q_block,
            r_block,
            blocks: Vec::new(),
            gains: Vec::new(),
            seen: HashMap::new(),
        }
    }

    /// The index of the block of `values`, solving it if it is new.
    ///
    /// # Errors
    /// Whatever the Riccati solver reports.
    fn solve(&mut self, values: [f64; 3]) -> Result<usize> {
        if let Some(&b) = self.seen.get(&key(values)) {
            return Ok(b);
        }
        let (gain, solution) =
            block_care(values[0], values[1], values[2], self.q_block, self.r_block)?;
        self.gains.push(gain);
        self.blocks.push(solution);
        self.seen.insert(key(values), self.blocks.len() - 1);
        Ok(self.blocks.len() - 1)
    }

    /// The per-SPA design of a decoupled ring: a block per distinct SPA.
    ///
    /// # Errors
    /// Whatever the Riccati solver reports, for the first SPA that fails.
    fn per_spa(mut self, model: &RingModel) -> Result<Solved> {
        let block_index = (0..model.n_spas())
            .map(|i| self.solve(spa_block_values(model.spa(i))))
            .collect::<Result<Vec<_>>>()?;
        let gain = Gain::PerSpa {
            blocks: self.gains,
            index: block_index.clone(),
        };
        Ok(Solved {
            gain,
            method: DesignMethod::PerSpa,
            blocks: self.blocks,
            block_index,
            x_dense: None,
        })
    }

    /// The per-frequency design of a circulant ring: a block per distinct
    /// Laplacian eigenvalue.
    ///
    /// # Errors
    /// Whatever the Riccati solver reports, for the first frequency that fails.
    fn per_frequency(mut self, model: &RingModel) -> Result<Solved> {
        let block_index = laplacian_eigenvalues(model.n_spas())
            .into_iter()
            .map(|mu| self.solve(frequency_block_values(model, mu)))
            .collect::<Result<Vec<_>>>()?;
        let spectrum = block_index.iter().map(|&b| self.gains[b]).collect();
        Ok(Solved {
            gain: Gain::Circulant(CirculantGain::new(spectrum)),
            method: DesignMethod::PerFrequency,
            blocks: self.blocks,
            block_index,
            x_dense: None,
        })
    }
}

/// The dense design of a coupled ring whose SPAs differ: one CARE of the
/// whole state space with Bryson's weights.
///
/// # Errors
/// [`Error::InvalidParameter`](crate::Error::InvalidParameter) for more than
/// [`crate::model::DENSE_MAX_SPAS`] SPAs, and
/// whatever the Riccati solver reports.
fn dense_design(model: &RingModel, weights: &LqrWeights) -> Result<Solved> {
    let n = model.n_spas();
    crate::model::check_dense_size(n)?;
    let ss = model.state_space();
    let (q, r) = bryson_weights(n, weights);
    let solution = riccati::care(&ss.a, &ss.b, &q, &r, None)?;
    let blocks = vec![BlockSolution {
        x: DMatrix::zeros(0, 0),
        poles: solution.closed_loop_eigenvalues.clone(),
        relative_residual: solution.relative_residual,
    }];
    Ok(Solved {
        gain: Gain::Dense(solution.gain),
        method: DesignMethod::Dense,
        blocks,
        block_index: vec![0],
        x_dense: Some(solution.x),
    })
}

impl LqrDesign {
    /// Designs the LQR of `model` with the model's own weights, in the
    /// model's structure (see the [module docs](self)).
    ///
    /// # Errors
    /// Whatever the Riccati solver reports (it checks residual and
    /// stability); [`Error::InvalidParameter`](crate::Error::InvalidParameter) for a coupled ring of
    /// differing SPAs larger than [`crate::model::DENSE_MAX_SPAS`].
    pub fn new(model: &RingModel) -> Result<Self> {
        let weights = model.params().weights.clone();
        let q_block = [
            weights.position_scale_m.powi(-2),
            weights.velocity_scale_m_per_s.powi(-2),
        ];
        let r_block = weights.pressure_scale_pa.powi(-2);
        let solved = match model.structure() {
            PlantStructure::Decoupled { .. } => {
                BlockSolver::new(q_block, r_block).per_spa(model)?
            }
            PlantStructure::CirculantRing => {
                BlockSolver::new(q_block, r_block).per_frequency(model)?
            }
            PlantStructure::Dense => dense_design(model, &weights)?,
        };
        let Solved {
            gain,
            method,
            blocks,
            block_index,
            x_dense,
        } = solved;
        let closed_loop_poles = block_index
            .iter()
            .flat_map(|&b| blocks[b].poles.iter().copied())
            .collect();
        let relative_residual = blocks
            .iter()
            .map(|b| b.relative_residual)
            .fold(0.0, f64::max);
        Ok(LqrDesign {
            weights,
            q_block,
            r_block,
            gain,
            method,
            closed_loop_poles,
            relative_residual,
            blocks,
            block_index,
            x_dense,
        })
    }

    /// The gain K, $u = -K x$.
    pub fn gain(&self) -> &Gain {
        &self.gain
    }

    /// Eigenvalues of $A - BK$ (1/s).
    pub fn closed_loop_poles(&self) -> &[Complex64] {
        &self.closed_loop_poles
    }

    /// Every closed-loop pole as `[re, im]` (1/s), as reports and files record them.
    pub fn closed_loop_poles_re_im(&self) -> Vec<[f64; 2]> {
        self.closed_loop_poles
            .iter()
            .map(|p| [p.re, p.im])
            .collect()
    }

    /// The whole gain row by row (Pa/m, Pa·s/m), for rings of up to
    /// [`DENSE_GAIN_MAX_SPAS`] SPAs (as reports and files record it).
    pub fn dense_gain_record(&self) -> Option<Vec<Vec<f64>>> {
        self.gain.dense_rows(DENSE_GAIN_MAX_SPAS)
    }

    /// The dense weights (Q, R) of the design (O(n²) memory).
    pub fn weights_dense(&self, n_spas: usize) -> (DMatrix<f64>, DMatrix<f64>) {
        bryson_weights(n_spas, &self.weights)
    }

    /// The stabilizing solution X of the whole ring's CARE, dense
    /// (2n × 2n, O(n²) memory): assembled from the blocks.
    pub fn x_dense(&self) -> DMatrix<f64> {
        if let Some(x) = &self.x_dense {
            return x.clone();
        }
        let n = self.block_index.len();
        let mut x = DMatrix::zeros(2 * n, 2 * n);
        match self.method {
            DesignMethod::PerSpa => {
                for (i, &b) in self.block_index.iter().enumerate() {
                    let block = &self.blocks[b].x;
                    for (r, c) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
                        x[(r * n + i, c * n + i)] = block[(r, c)];
                    }
                }
            }
            DesignMethod::PerFrequency => {
                let (_, ifft) = fft_pair(n);
                for (r, c) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
                    let spectrum: Vec<Complex64> = self
                        .block_index
                        .iter()
                        .map(|&b| Complex64::new(self.blocks[b].x[(r, c)], 0.0))
                        .collect();
                    let kernel = idft_real(&ifft, spectrum);
                    for i in 0..n {
                        for j in 0..n {
                            x[(r * n + i, c * n + j)] = kernel[(j + n - i) % n];
                        }
                    }
                }
            }
            DesignMethod::Dense => {}
        }
        x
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
    gain: Gain,
    pressure_min_pa: f64,
    pressure_max_pa: f64,
}

impl SetpointController {
    /// A controller with gain `gain` and the valve range of `model`.
    pub fn new(model: &RingModel, gain: Gain) -> Self {
        SetpointController {
            gain,
            pressure_min_pa: model.params().pressure_min_pa,
            pressure_max_pa: model.params().pressure_max_pa,
        }
    }

    /// The gain K.
    pub fn gain(&self) -> &Gain {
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
        self.command_with(&self.gain, x, x_desired, feedforward_pa)
    }

    /// As [`SetpointController::command`] with the gain `gain` of this tick
    /// (a time-varying or state-dependent controller's, see [`crate::controller`]).
    pub fn command_with(
        &self,
        gain: &Gain,
        x: &DVector<f64>,
        x_desired: &DVector<f64>,
        feedforward_pa: &DVector<f64>,
    ) -> Command {
        let requested_pa = feedforward_pa - gain.apply(&(x - x_desired));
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

/// A change of an SPA's clamp state: it started or stopped being clamped.
#[derive(Debug, Clone, PartialEq)]
pub struct ClampChange {
    /// The SPA.
    pub spa: usize,
    /// True when the clamp starts, false when it is released.
    pub clamped: bool,
    /// What the control law asked for (Pa).
    pub requested_pa: f64,
    /// What the valve got (Pa).
    pub applied_pa: f64,
}

impl ClampChange {
    /// One log line: `clamp: SPA i asked for … kPa, limited to … kPa` or
    /// `clamp released: SPA i back inside the valve range`.
    pub fn message(&self) -> String {
        if self.clamped {
            format!(
                "clamp: SPA {} asked for {:.1} kPa, limited to {:.1} kPa",
                self.spa,
                pa_to_kpa(self.requested_pa),
                pa_to_kpa(self.applied_pa)
            )
        } else {
            format!(
                "clamp released: SPA {} back inside the valve range",
                self.spa
            )
        }
    }
}

/// Follows each SPA's clamp state from command to command and reports the
/// onsets and releases (not every clamped sample).
#[derive(Debug, Clone)]
pub struct ClampTracker {
    clamped: Vec<bool>,
    onsets: usize,
}

impl ClampTracker {
    /// A tracker for `n_spas` SPAs, none clamped.
    pub fn new(n_spas: usize) -> Self {
        ClampTracker {
            clamped: vec![false; n_spas],
            onsets: 0,
        }
    }

    /// The changes that `command` brings.
    pub fn observe(&mut self, command: &Command) -> Vec<ClampChange> {
        let mut changes = Vec::new();
        for (i, was) in self.clamped.iter_mut().enumerate() {
            if command.clamped[i] != *was {
                *was = command.clamped[i];
                if *was {
                    self.onsets += 1;
                }
                changes.push(ClampChange {
                    spa: i,
                    clamped: *was,
                    requested_pa: command.requested_pa[i],
                    applied_pa: command.applied_pa[i],
                });
            }
        }
        changes
    }

    /// How many clamps started so far.
    pub fn onsets(&self) -> usize {
        self.onsets
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::test_rings::ring as model;

    /// The structured design equals the dense CARE of the whole ring.
    #[test]
    fn structured_designs_match_the_dense_riccati_solution() {
        for (n, kc, spread, method) in [
            (5, 0.0, 0.0, DesignMethod::PerSpa),
            (6, 0.0, 0.08, DesignMethod::PerSpa),
            (7, 150.0, 0.0, DesignMethod::PerFrequency),
            (2, 300.0, 0.0, DesignMethod::PerFrequency),
            (8, 4000.0, 0.0, DesignMethod::PerFrequency),
            (5, 150.0, 0.05, DesignMethod::Dense),
        ] {
            let model = model(n, kc, spread);
            let design = LqrDesign::new(&model).unwrap();
            assert_eq!(design.method, method);
            let ss = model.state_space();
            let (q, r) = bryson_weights(n, &model.params().weights);
            let dense = riccati::care(&ss.a, &ss.b, &q, &r, None).unwrap();
            let k = design.gain.to_dense();
            let error = (&k - &dense.gain).amax() / dense.gain.amax();
            assert!(error < 1e-9, "n = {n}, kc = {kc}: gain error {error:e}");
            let x = design.x_dense();
            let error = (&x - &dense.x).amax() / dense.x.amax();
            assert!(error < 1e-9, "n = {n}, kc = {kc}: X error {error:e}");
            // Applying the gain equals the dense product.
            let e = DVector::from_fn(2 * n, |i, _| ((3 * i + 1) % 7) as f64 * 1e-4 - 3e-4);
            let fast = design.gain.apply(&e);
            let slow = &dense.gain * &e;
            assert!((fast - &slow).norm() <= 1e-9 * slow.norm().max(1.0));
            // The poles are those of A − BK, independently computed.
            let closed = &ss.a - &ss.b * &k;
            let mut independent = crate::linalg::eigenvalues(&closed).unwrap();
            let mut poles = design.closed_loop_poles.clone();
            let order =
                |a: &Complex64, b: &Complex64| (a.re, a.im).partial_cmp(&(b.re, b.im)).unwrap();
            independent.sort_by(order);
            poles.sort_by(order);
            for (p, q) in poles.iter().zip(&independent) {
                assert!((p - q).norm() <= 1e-6 * q.norm(), "{p} vs {q}");
            }
        }
    }

    #[test]
    fn identical_spas_are_solved_once() {
        let design = LqrDesign::new(&model(1000, 0.0, 0.0)).unwrap();
        assert_eq!(design.blocks.len(), 1);
        assert_eq!(design.closed_loop_poles.len(), 2000);
        let ring = LqrDesign::new(&model(1000, 100.0, 0.0)).unwrap();
        // Frequencies j and n − j share a block.
        assert_eq!(ring.blocks.len(), 501);
    }

    #[test]
    fn a_large_unstructured_ring_is_refused_in_one_line() {
        let err = LqrDesign::new(&model(crate::model::DENSE_MAX_SPAS + 1, 10.0, 0.05)).unwrap_err();
        let text = err.to_string();
        assert!(
            text.contains("at most 400 SPAs") && !text.contains('\n'),
            "{text}"
        );
    }

    #[test]
    fn clamp_changes_are_onsets_and_releases() {
        let mut tracker = ClampTracker::new(2);
        let command = |clamped: [bool; 2]| Command {
            requested_pa: DVector::from_vec(vec![150e3, 0.0]),
            applied_pa: DVector::from_vec(vec![140e3, 0.0]),
            clamped: clamped.to_vec(),
        };
        assert!(tracker.observe(&command([false, false])).is_empty());
        let on = tracker.observe(&command([true, false]));
        assert_eq!(on.len(), 1);
        assert!(on[0]
            .message()
            .contains("asked for 150.0 kPa, limited to 140.0 kPa"));
        assert!(tracker.observe(&command([true, false])).is_empty());
        let off = tracker.observe(&command([false, false]));
        assert!(!off[0].clamped && off[0].message().starts_with("clamp released: SPA 0"));
        assert_eq!(tracker.onsets(), 1);
    }
}
